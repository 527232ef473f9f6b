"""Contact models (environment blocks): the interface and its implementations."""

from .base import Environment as Environment
from .hunt_crossley import HuntCrossley as HuntCrossley
from .kelvin_voigt import KelvinVoigt as KelvinVoigt

__all__ = ["Environment", "HuntCrossley", "KelvinVoigt"]
