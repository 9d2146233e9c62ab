"""PathGenerator: FMI 2.0 co-simulation facade over pztctl.reference_component.PathComponent (the X-Y table's paths).

Outputs x_ref, vx_ref, ax_ref, y_ref, vy_ref, ay_ref at the communication point t: the reference of both
axes at t - t_start, for a circle (kind = 0) or a polyline of cubic segments (kind = 1), pztctl/path.py.
No inputs.  The FMI layer is fmu_common/facade.py.
"""

from fmu_common.facade import Facade, keep_namespace
from pztctl.reference_component import PathComponent

keep_namespace(globals())

OUTPUT_DEPENDENCIES = {"x_ref": [], "vx_ref": [], "ax_ref": [], "y_ref": [], "vy_ref": [], "ay_ref": [], "moving": []}


class PathGenerator(Facade):
    author = "pztsim"
    description = "Two-axis reference paths of the X-Y table: a circle, or a polyline of cubic segments (eqs 16-19)"
    COMPONENT = PathComponent

    def do_step(self, current_time, step_size):
        # defined here on purpose: pythonfmu 0.7 needs a function of the slave class's own (facade.py)
        return super().do_step(current_time, step_size)
