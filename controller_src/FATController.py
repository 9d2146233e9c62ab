"""FATController: FMI 2.0 co-simulation facade over pztctl.fat.FATLaw (the paper's adaptive FAT).

Variables, timing and error handling: pztctl/slave.py; the control law: pztctl/fat.py;
docs/controllers.md.  u, e and F_hat answer the inputs at the same communication point (direct
feedthrough); f_hat = W'Z depends on the states, the time and, for the directional basis (basis = 1,
the default), on v_ref: Z contains the direction d(t) of the planned motion, which follows sgn(v_ref) at
the same communication point once |v_ref| > v_dir (basis = 0, the paper's time-only law, has no such
dependency, but the declaration is per FMU, so it is declared).
"""

import sys

from pztctl.fat import FATLaw
from pztctl.slave import ControllerSlave

# pythonfmu 0.7 re-executes this script on every fmi2Instantiate and releases one reference to its
# namespace too many; one extra reference per execution keeps the namespace alive (docs/other_tools.md)
sys.modules[__name__].__dict__.setdefault("_pythonfmu_refs", []).append(globals())

# output -> inputs it depends on directly (read by `pztsim build`, literal only)
OUTPUT_DEPENDENCIES = {
    "u": ["x_meas", "x_ref", "v_ref", "a_ref"],
    "e": ["x_meas", "x_ref"],
    "F_hat": ["x_meas", "x_ref", "v_ref"],
    "f_hat": ["v_ref"],
}


class FATController(ControllerSlave):
    author = "pztsim"
    description = ("Adaptive functional-approximation (FAT) position controller with a Karnopp-modified LuGre "
                   "friction estimate, sampled (compute at t_k, advance over [t_k, t_k + h])")
    LAW = FATLaw
    OUTPUT_NAMES = ("u", "e", "F_hat", "f_hat")

    def do_step(self, current_time, step_size):
        # Kept in this module on purpose: with pythonfmu 0.7 a slave class that defines no function of its
        # own crashes (segfault in fmi2Instantiate) the second time it is instantiated in one process
        # (tests/test_controller_fmus.py::test_reinstantiation_in_one_process).
        return super().do_step(current_time, step_size)
