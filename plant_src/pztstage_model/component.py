"""The PZT stage as a co-simulation component (fmu_common/component.py): what PZTStage.fmu runs.

Inputs u [V] and F_ext [N] are held over each communication step; outputs depend on the state only (no
direct feedthrough).  The physics is ``model.PZTStageModel``; this only maps variables onto it.
"""

import math
from functools import lru_cache, partial

from fmu_common.component import Component, Var, inputs, outputs

from .model import PZTStageModel
from .presets import DEFAULTS, INTEGER_PARAMETERS, PARAMETERS

INPUTS = {"u": ("V", "Driver command voltage"), "F_ext": ("N", "External force on the slide")}
OUTPUTS = {
    "x": ("m", "Encoder reading of the position (quantized)"),
    "x_true": ("m", "True position of the slide"),
    "v": ("m/s", "Velocity of the slide"),
    "F_friction": ("N", "LuGre friction force on the slide (opposes motion)"),
    "z": ("m", "LuGre bristle deflection"),
    "substeps": ("1", "Integrator substeps taken in the last communication step"),
}
# Each output as an expression of the model m = c.model and the component c: what ``_get`` and ``reader``
# give (x the encoder reading, F_friction the LuGre force at the current state, substeps the last count).
READ = {"x": "m.x_meas()", "x_true": "m.x", "v": "m.v", "F_friction": "m.friction_now()", "z": "m.z",
        "substeps": "c._last_substeps"}


@lru_cache(maxsize=64)
def _compiled(names):
    """A function of the component giving the outputs ``names`` (one name: its value; a tuple: a list),
    generated once per names from READ: one lookup of c.model (bound per call, as initialize and set_state
    replace the model), no layer of calls between the loop and the model's attributes."""
    body = READ[names] if isinstance(names, str) else "[" + ", ".join(READ[n] for n in names) + "]"
    namespace = {}
    exec(f"def read(c):\n    m = c.model\n    return {body}\n", namespace)  # noqa: S102 (READ only)
    return namespace["read"]


_GET = {name: _compiled(name) for name in READ}


class StageComponent(Component):
    NAME = "PZTStage"
    VARIABLES = [*inputs(INPUTS), *outputs(OUTPUTS, integer=("substeps",)),
                 *(Var(n, "parameter", "Integer", "", d, "fixed", int(DEFAULTS[n])) if n in INTEGER_PARAMETERS else
                   Var(n, "parameter", "Real", u, d, "fixed", float(DEFAULTS[n])) for n, (u, d) in PARAMETERS.items())]

    def __init__(self, log=None):
        super().__init__(log)
        self.model = PZTStageModel(**self.params)
        self._last_substeps = 0
        self._stop_events = 0

    def _get(self, name):
        return _GET[name](self)

    def reader(self, names):
        """The outputs ``names`` as ``_get`` gives them, in one generated function (READ) made once per
        block of names; a name that is not an output: the base class's (which raises as ``_get`` does)."""
        names = tuple(names)
        if not names or any(n not in READ for n in names):
            return super().reader(names)
        return partial(_compiled(names), self)

    def _initialize(self):
        model = PZTStageModel(**self.params)  # ParameterError (a ValueError) names the parameter
        model.reset(self.t0)
        self.model = model
        self._last_substeps = 0
        self._stop_events = 0

    def _step(self, t, h):
        m = self.model
        drift = m.p["offset_drift_rate"]
        if drift < 0.0 and 1.0 + drift * (t + h) <= 0.0:
            # the friction level (1 + offset_drift_rate t) reaches 0 at t = -1 / rate: the model ends there
            self.log(f"the friction level 1 + offset_drift_rate t reaches 0 at t = {-1.0 / drift!r} s "
                     f"(offset_drift_rate = {drift!r} 1/s): the step to {t + h!r} s refused", "error")
            return False
        m.t = t  # the master's (integer-derived) time, not an accumulated sum of steps
        m.u = self.inputs["u"]
        m.F_ext = self.inputs["F_ext"]
        self._last_substeps = m.step(h)
        if m.stop_events != self._stop_events:
            self._stop_events = m.stop_events
            side = "x_max" if m.at_stop > 0 else "x_min"
            self.log(f"hard stop: the slide hit {side} = {m.p[side]!r} m at t = {m.t!r} s and is held there", "warning")
        if not (math.isfinite(m.x) and math.isfinite(m.v) and math.isfinite(m.z)):
            self.log(f"state became non-finite at t = {m.t!r} s (x={m.x!r}, v={m.v!r}, z={m.z!r})", "error")
            return False
        return True

    def _state(self):
        return {"model": self.model.get_state(), "last_substeps": self._last_substeps,
                "stop_events": self._stop_events}

    def _load(self, state):
        self.model = PZTStageModel(**self.params)
        self.model.set_state(state["model"])
        self._last_substeps = state["last_substeps"]
        self._stop_events = state["stop_events"]
