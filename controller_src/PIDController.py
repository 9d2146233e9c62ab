"""PIDController: FMI 2.0 co-simulation facade over pztctl.pid.PIDLaw (the paper's model-based PID).

The FMI layer is fmu_common/facade.py; variables and timing: pztctl/component.py; the control law:
pztctl/pid.py; docs/controllers.md.  friction_model: 0 none, 1 LuGre, 2 Karnopp-modified LuGre (eq 8).
"""

from fmu_common.facade import Facade, keep_namespace
from pztctl.pid_component import PIDComponent

keep_namespace(globals())

# output -> inputs it depends on directly (read by `pztsim build`, literal only)
OUTPUT_DEPENDENCIES = {
    "u": ["x_meas", "x_ref", "v_ref"],
    "e": ["x_meas", "x_ref"],
    "F_hat": ["x_meas", "x_ref", "v_ref"],
}


class PIDController(Facade):
    author = "pztsim"
    description = ("Model-based PID position controller (eq 7) with none / LuGre / Karnopp-modified LuGre "
                   "friction compensation, sampled (compute at t_k, advance over [t_k, t_k + h])")
    COMPONENT = PIDComponent

    def do_step(self, current_time, step_size):
        # defined here on purpose: pythonfmu 0.7 needs a function of the slave class's own (facade.py)
        return super().do_step(current_time, step_size)
