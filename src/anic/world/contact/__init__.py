"""Contact models (environment blocks): the interface and its implementations."""

from .base import Environment as Environment
from .edge import Edged as Edged
from .hunt_crossley import HuntCrossley as HuntCrossley
from .kelvin_voigt import KelvinVoigt as KelvinVoigt
from .tilted import Tilted as Tilted

__all__ = ["Edged", "Environment", "HuntCrossley", "KelvinVoigt", "Tilted"]
