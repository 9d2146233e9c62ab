"""The plant's generated inner loop (plant_src/pztstage_model/inline.py) against the same loop calling the tested
closure ``_fast_rhs``: the same states, bit for bit, at every step, in every branch of the right-hand side and of
the integrator (reversals, stops, v_max, saturation, drift, ripple, velocity-dependent sigma1, F_ext)."""

import math

import pytest

from pztstage_model import inline
from pztstage_model import model as model_module
from pztstage_model.model import PZTStageModel
from pztstage_model.presets import PRESETS

from test_plant_model import RHS_CASES, stick_slip_command

CALLING = "{k}x, {k}v, {k}z = self._fast_rhs(d)({args})\n"  # the readable form: a call per evaluation


class CallingModel(PZTStageModel):
    _integrate = inline.compile_loop(dict(vars(model_module), exp=math.exp, sin=math.sin, nan=math.nan),
                                     body=CALLING)


CASES = {**RHS_CASES, "y-preset": dict(PRESETS["y"], u_=2.4), "stops": dict(x_min=-2e-3, x_max=2e-3, u_=2.0)}


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_the_generated_loop_gives_the_calling_loop_s_floats(case):
    opts = dict(CASES[case])
    gain = opts.pop("u_", 1.0)
    F_ext = opts.pop("F_ext_", 0.0)
    models = [cls(**opts) for cls in (PZTStageModel, CallingModel)]
    traces = []
    for m in models:
        m.F_ext = F_ext
        trace = []
        for k in range(1600):  # 4 s at 400 Hz: sticks, breaks away, slides and reverses
            m.u = gain * stick_slip_command(k * 0.0025)
            m.step(0.0025)
            trace.append((m.t, m.x, m.v, m.z, m.n_substeps, m.at_stop, m.h_next))
        traces.append(trace)
    assert traces[0] == traces[1]
    assert models[0].n_substeps > 1600 and max(abs(s[2]) for s in traces[0]) > 1e-3  # it integrated and slid
    if case == "stops":
        assert models[0].stop_events > 0


def test_expand_writes_the_body_at_the_line_s_indentation():
    src = inline.expand("def f():\n    RHS(k9; 1, 2, 3, 4)\n", body="{k}x = ({args})\n{k}y = 0\n")
    assert src == "def f():\n    k9x = (1, 2, 3, 4)\n    k9y = 0\n"


def test_expand_writes_the_shared_pieces_and_binds_the_arguments_one_by_one():
    src = inline.expand("def f():\n    while True:\n        ACCEPT\n    SETUP\n", body="")
    assert "\n        self.n_substeps += 1\n" in src and "\n            continue\n" in src  # ACCEPT, indented
    assert "\n    d = self._direction(v, z)\n" in src  # SETUP
    src = inline.expand("def f():\n    RHS(k2; t + a, g(x, 1), v, z)\n")
    assert src.startswith("def f():\n    t_ = t + a\n    x_ = g(x, 1)\n    v_ = v\n    z_ = z\n")
    with pytest.raises(ValueError, match="without t_, x_, v_, z_"):  # bound one by one: x_ would be the new one
        inline.expand("def f():\n    RHS(k2; t, x_ + 1.0, v, z)\n")
    with pytest.raises(ValueError, match="four arguments"):
        inline.expand("def f():\n    RHS(k2; t, x, v)\n")
