"""The floor: three empty pythonfmu FMUs stepped by the master with the closed loop's own calls.

``bench_floor`` compiles a scenario's closed loop (default: FAT on scenarios/x_cubic_5mms.toml: trajectory,
controller, plant), writes one *empty* pythonfmu slave per component (the same inputs and outputs, by name,
as the real FMU; a do_step that does nothing), builds them with ``pythonfmu build --no-external-tool`` in a
temporary folder and runs the same ``System`` through the same master (pztsim/master.py) on them: every
fmi2SetReal, fmi2GetReal and fmi2DoStep of the real loop, in the same order, with nothing behind them.
That is what any co-simulation of three pythonfmu FMUs through fmpy pays per step before any model runs;
``pztsim bench`` prints every figure as a ratio to it, measured in the same run.

    python -m benchmarks.floor [--scenario FILE] [--label LABEL] [--repeats N] [--fmu-dir DIR]
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

from pztsim.errors import BuildError
from pztsim.fmu.build import ROOT

from ._args import parser, positive_int

DEFAULT_SCENARIO = ROOT / "scenarios" / "x_cubic_5mms.toml"

EMPTY_TEMPLATE = textwrap.dedent('''
    """Empty stand-in for {fmu}: its inputs and outputs by name, no model behind them (pztsim bench's floor)."""
    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


    class {cls}(Fmi2Slave):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            for name in {inputs!r}:
                setattr(self, name, 0.0)
                self.register_variable(Real(name, causality=Fmi2Causality.input))
            for name in {outputs!r}:
                setattr(self, name, 0.0)
                self.register_variable(Real(name, causality=Fmi2Causality.output,
                                            variability=Fmi2Variability.continuous))

        def do_step(self, current_time, step_size):
            return True
''')


def empty_slave(cls: str, fmu: str, inputs, outputs) -> str:
    """The source of an empty pythonfmu slave class ``cls`` with these Real inputs and outputs."""
    return EMPTY_TEMPLATE.format(cls=cls, fmu=fmu, inputs=tuple(inputs), outputs=tuple(outputs))


def build_empty_fmus(specs: dict, out_dir: Path) -> dict:
    """{class name: (inputs, outputs)} -> {class name: the built .fmu}, built side by side (pythonfmu)."""
    out_dir = Path(out_dir)
    procs = {}
    for cls, (ins, outs) in specs.items():
        script = out_dir / f"{cls}.py"
        script.write_text(empty_slave(cls, cls, ins, outs))
        cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(out_dir), "--no-external-tool"]
        procs[cls] = subprocess.Popen(cmd, cwd=out_dir, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    paths = {}
    for cls, proc in procs.items():
        text, _ = proc.communicate()
        fmu = out_dir / f"{cls}.fmu"
        if proc.returncode != 0 or not fmu.exists():
            raise BuildError(f"{cls}: pythonfmu build failed:\n{text}".rstrip())
        paths[cls] = fmu
    return paths


class Floor:
    """The closed loop of ``label`` on empty FMUs: ``run()`` steps it once and returns the seconds per step."""

    def __init__(self, fmu_dir: Path, scenario=DEFAULT_SCENARIO, label: str = "fat", steps: int | None = None):
        from pztsim.runner import prepare
        from pztsim.scenario import load_scenario

        scn = load_scenario(scenario) if not hasattr(scenario, "controllers") else scenario
        prep = prepare([scn.only(label)], fmu_dir)[0]
        system = prep.system(label)
        if steps is not None:
            system = dataclasses.replace(system, n_steps=steps)
        specs, self.classes = {}, {}
        reals = prep.instances(system)
        for c in system.components:
            real = reals[c.name]
            cls = f"Empty{c.role.capitalize()}"
            specs[cls] = (real.names("input"), real.names("output"))
            self.classes[c.name] = cls
        # the empty FMUs take no parameters: the loop's calls are the same, only initialization differs
        self.system = dataclasses.replace(system, components=tuple(dataclasses.replace(c, parameters={})
                                                                   for c in system.components))
        self._tmp = tempfile.TemporaryDirectory(prefix="pztsim_floor_")
        self.paths = build_empty_fmus(specs, Path(self._tmp.name))

    def run(self) -> float:
        """One run of the loop on fresh instances of the empty FMUs: seconds per step (stepping loop only)."""
        from pztsim.fmi import FmuInstance, load_fmu
        from pztsim.master import run_system

        instances = {c.name: FmuInstance(load_fmu(self.paths[self.classes[c.name]]), c.name)
                     for c in self.system.components}
        _, stepped = run_system(self.system, instances)
        return stepped.wall_s / stepped.steps

    def close(self):
        self._tmp.cleanup()


def bench_floor(fmu_dir: Path, scenario=DEFAULT_SCENARIO, label: str = "fat", repeats: int = 3) -> dict:
    """The floor per step (best of ``repeats`` runs) of the scenario's closed loop on empty FMUs."""
    floor = Floor(fmu_dir, scenario, label)
    try:
        best = min(floor.run() for _ in range(repeats))
    finally:
        floor.close()
    return {"scenario": floor.system.name, "controller": label, "steps": floor.system.n_steps,
            "components": len(floor.system.components), "floor_us": best * 1e6}


def format_floor(r: dict) -> str:
    return (f"floor: {r['components']} empty pythonfmu FMUs with the calls of {r['scenario']} / {r['controller']}"
            f" ({r['steps']} steps): {r['floor_us']:.1f} us/step = 1x (every figure below is a ratio to it)")


def main(argv=None) -> int:
    ap = parser(__doc__)
    ap.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, help="a scenario file")
    ap.add_argument("--label", default="fat", help="the [[controller]] label whose loop is copied (default: fat)")
    ap.add_argument("--repeats", type=positive_int, default=3, help="runs (the best counts)")
    a = ap.parse_args(argv)
    print(format_floor(bench_floor(a.fmu_dir, a.scenario, a.label, a.repeats)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
