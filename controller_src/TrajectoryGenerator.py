"""TrajectoryGenerator: FMI 2.0 co-simulation facade over pztctl.reference_component.TrajectoryComponent.

Outputs x_ref, v_ref, a_ref at the communication point t are the reference at t - t_start, where
t_start is the experiment's start time.  No inputs.  Parameters select the cubic moves of eqs (16)-(19)
(kind = 0: waypoints[1..n_waypoints], speed, dwell) or a sinusoid (kind = 1: amplitude, frequency,
cycles, offset, dwell).  The FMI layer is fmu_common/facade.py; the trajectories pztctl/trajectory.py.
"""

from fmu_common.facade import Facade, keep_namespace
from pztctl.reference_component import TrajectoryComponent

keep_namespace(globals())

OUTPUT_DEPENDENCIES = {"x_ref": [], "v_ref": [], "a_ref": [], "moving": []}


class TrajectoryGenerator(Facade):
    author = "pztsim"
    description = "Reference trajectories of the paper: cubic point-to-point moves (eqs 16-19) and sinusoids"
    COMPONENT = TrajectoryComponent

    def do_step(self, current_time, step_size):
        # defined here on purpose: pythonfmu 0.7 needs a function of the slave class's own (facade.py)
        return super().do_step(current_time, step_size)
