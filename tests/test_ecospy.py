"""ecospy (Ecos, from PyPI) as a tested third-party host of the exported loops (issue 29).

ecospy is a fixed-step Jacobi master that forms time as a running sum of its steps (t += h): before the
reference generators evaluated on the step grid it gave 6.70 um on the x_cubic_5mms FAT loop where pztsim
gives 1.97 um.  It reads the archive's parameter sets and applies the one named at init (the export names
every set "pztsim", pztsim/ssp/export.py).  It runs in a subprocess (`pztsim run-ssp --with ecospy`): it
loads the pythonfmu FMUs into its own process, as libcosim does (tests/test_interop.py).
"""

import numpy as np
import pytest

from conftest import ROOT, run_ssp_cli
from pztsim.cli import main
from pztsim.master import run_system
from pztsim.runner import prepare
from pztsim.ssp.run import read_ssp_info

pytest.importorskip("ecospy", reason="ecospy (pip) and libtbb12 (apt) are in the test setup (.ci/run)")
pytestmark = pytest.mark.fmu


# x_cubic_5mms_jacobi: the committed Jacobi case (its FAT row keeps Table 1's feedback, which holds a step of delay;
# the feedthrough files' tuned rows ring in a delaying host, docs/controllers.md 4.13); the sine's rows are the tuned
@pytest.mark.parametrize("case, label", [("x_cubic_5mms_jacobi", "fat"), ("x_cubic_5mms_jacobi", "pid-karnopp"),
                                         ("x_sine_1mm_0p5hz", "fat"), ("x_sine_1mm_0p5hz", "pid-karnopp")])
def test_ecospy_gives_the_jacobi_masters_result(case, label, project_fmus, tmp_path):
    scn_path = ROOT / "scenarios" / f"{case}.toml"
    ssp = tmp_path / f"{case}_{label}.ssp"
    assert main(["export-ssp", str(scn_path), "--label", label, "--out", str(ssp), "--fmu-dir", str(project_fmus)]) == 0
    info = read_ssp_info(ssp)
    params = [f"trajectory.{k}" for k in info.parameters["trajectory"]] + ["plant.M", "plant.x0"]
    theirs = run_ssp_cli(ssp, ["trajectory.x_ref", "plant.x", *params], tmp_path / "ecospy.csv", tool="ecospy")
    for name in params:  # the archive's parameters are applied, not the FMUs' defaults
        element, var = name.split(".", 1)
        assert theirs[name][0] == float(info.parameters[element][var][1]), name

    prep = prepare([scn_path], project_fmus, build=False)[0]
    system = prep.system(label, coupling="jacobi")
    trace, _ = run_system(system, prep.instances(system))
    assert len(theirs["time"]) == len(trace.column("time"))
    assert np.max(np.abs(theirs["time"] - trace.column("time"))) < 1e-9  # a running sum: off the grid by ulps
    ours = np.max(np.abs(trace.column("x_ref") - trace.column("x")))
    got = np.max(np.abs(theirs["trajectory.x_ref"] - theirs["plant.x"]))
    assert ours > 5e-7  # a real error to compare, not the encoder's 0.1 um
    assert got == pytest.approx(ours, rel=0.02)
