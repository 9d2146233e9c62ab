"""PZTStage: FMI 2.0 co-simulation facade over pztstage_model.component.StageComponent.

The FMI layer is fmu_common/facade.py; the variables and the step are in pztstage_model/component.py;
the physics in pztstage_model/model.py (docs/plant.md).  Plant outputs depend on the state only: no
direct feedthrough (OUTPUT_DEPENDENCIES below, read by `pztsim build`).
"""

from fmu_common.facade import Facade, keep_namespace
from pztstage_model.component import StageComponent

keep_namespace(globals())

# output -> inputs it depends on directly (read by `pztsim build`, literal only)
OUTPUT_DEPENDENCIES = {"x": [], "x_true": [], "v": [], "F_friction": [], "z": [], "substeps": []}


class PZTStage(Facade):
    author = "pztsim"
    description = ("Piezoelectric friction-drive stage (Nanomotion HR2/HR4) with LuGre friction; "
                   "internal adaptive Dormand-Prince 5(4) integration over each communication step")
    COMPONENT = StageComponent

    def do_step(self, current_time, step_size):
        # defined here on purpose: pythonfmu 0.7 needs a function of the slave class's own (facade.py)
        return super().do_step(current_time, step_size)
