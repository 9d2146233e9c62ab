"""FATController.fmu's component: the FAT law (fat.py) behind the controller contract (component.py)."""

from .component import ControllerComponent, law_variables
from .fat import FATLaw


class FATComponent(ControllerComponent):
    NAME = "FATController"
    LAW = FATLaw
    VARIABLES = law_variables(FATLaw, ("u", "e", "F_hat", "f_hat"))
