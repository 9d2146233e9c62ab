"""The back end of studies (sweeps, scorecards): "auto", the project's components as plain classes and a user's
controller FMU through fmpy, gives bit for bit the samples and metrics of the all-FMU run (pztsim/runner.py)."""

from pathlib import Path

import numpy as np
import pytest

import pztsim
from pztsim.errors import UserError

from test_master import FRICTIONLESS, loop_scenario

SCN = Path(__file__).resolve().parents[1] / "scenarios"


def _same(a, b):
    assert set(a.runs) == set(b.runs)
    for label in a.runs:
        ra, rb = a.runs[label], b.runs[label]
        assert ra.data.dtype.names == rb.data.dtype.names
        for name in ra.data.dtype.names:
            np.testing.assert_array_equal(ra.data[name], rb.data[name], err_msg=f"{label}: {name}")
        ma = {k: v for k, v in ra.metrics.items() if k != "wall_s"}
        mb = {k: v for k, v in rb.metrics.items() if k != "wall_s"}
        assert ma == mb, label


@pytest.mark.fmu
@pytest.mark.parametrize("name, label, stop", [("x_cubic_5mms", "fat", 0.75), ("xy_circle_1mm_0p5hz", "fat", 0.3)],
                         ids=["one axis", "two axes"])
def test_auto_is_the_fmu_run_bit_for_bit_with_project_controllers(project_fmus, name, label, stop):
    scn = pztsim.load_scenario(SCN / f"{name}.toml").only(label)
    scn = scn.with_overrides(run={"stop": stop})
    _same(pztsim.run(scn, fmu_dir=project_fmus, backend="auto"), pztsim.run(scn, fmu_dir=project_fmus))


@pytest.mark.fmu
def test_auto_runs_a_user_fmu_through_fmpy_beside_plain_components(tmp_path, project_fmus, pgain_fmu):
    path = loop_scenario(tmp_path, pgain_fmu, plant=dict(FRICTIONLESS, M=0.1425), stop=0.4, Kp=200.0)
    auto = pztsim.run(path, fmu_dir=project_fmus, backend="auto")
    assert np.abs(auto.runs["controller"].data["x_true"]).max() > 1e-4  # it moved
    _same(auto, pztsim.run(path, fmu_dir=project_fmus))
    with pytest.raises(UserError, match="plain back end runs project controllers only"):
        pztsim.run(path, fmu_dir=project_fmus, backend="plain")


def test_auto_does_not_need_the_project_fmus(tmp_path):
    """No FMU is built or read when every component is the project's."""
    scn = pztsim.load_scenario(SCN / "x_cubic_5mms.toml").only("pid-paper").with_overrides(run={"stop": 0.05})
    res = pztsim.run(scn, fmu_dir=tmp_path / "none", backend="auto")
    assert len(res.runs["pid-paper"].data) > 10 and not (tmp_path / "none").exists()
