"""FATController: FMI 2.0 co-simulation facade over pztctl.fat.FATLaw (the paper's adaptive FAT).

The FMI layer is fmu_common/facade.py; variables and timing: pztctl/component.py; the control law:
pztctl/fat.py; docs/controllers.md.  u, e and F_hat answer the inputs at the same communication point
(direct feedthrough); f_hat = W'Z depends on the states, the time and, for the directional basis
(basis = 1, the default), on v_ref: Z contains the direction d(t) of the planned motion, which follows
sgn(v_ref) at the same communication point once |v_ref| > v_dir (basis = 0, the paper's time-only law,
has no such dependency, but the declaration is per FMU, so it is declared).
"""

from fmu_common.facade import Facade, keep_namespace
from pztctl.fat_component import FATComponent

keep_namespace(globals())

# output -> inputs it depends on directly (read by `pztsim build`, literal only)
OUTPUT_DEPENDENCIES = {
    "u": ["x_meas", "x_ref", "v_ref", "a_ref"],
    "e": ["x_meas", "x_ref"],
    "F_hat": ["x_meas", "x_ref", "v_ref"],
    "f_hat": ["v_ref"],
}


class FATController(Facade):
    author = "pztsim"
    description = ("Adaptive functional-approximation (FAT) position controller with a Karnopp-modified LuGre "
                   "friction estimate, sampled (compute at t_k, advance over [t_k, t_k + h])")
    COMPONENT = FATComponent

    def do_step(self, current_time, step_size):
        # defined here on purpose: pythonfmu 0.7 needs a function of the slave class's own (facade.py)
        return super().do_step(current_time, step_size)
