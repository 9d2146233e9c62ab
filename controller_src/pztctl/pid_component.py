"""PIDController.fmu's component: the model-based PID law (pid.py) behind the controller contract."""

from .component import ControllerComponent, law_variables
from .pid import PIDLaw


class PIDComponent(ControllerComponent):
    NAME = "PIDController"
    LAW = PIDLaw
    VARIABLES = law_variables(PIDLaw, ("u", "e", "F_hat"))
