"""The ANIC's contact laws: the normal-force channel, one file each (the interface is
:class:`anic.control.controller.ContactLaw`; ``controller.force_law`` selects one, registered in
:mod:`anic.scenario.blocks`):

- :class:`PrintedLaw` (``printed``): Eq. (44) with Λ_contact, the latched mode of D13;
- :class:`StiffnessLaw` (``stiffness``, the 0.5 release): Λ_x scaled by a stiffness estimate, a force
  integral, the contact velocity corrected toward the measured position, the mode following the arm (D25);
- :class:`RobustLaw` (``robust``, the default): a bounded proportional force gain, a damping scheduled on
  a wall fit from the touch point, a force integral inside its Routh bound, the mode from the measured
  force (D28, D29).
"""

from .printed import PrintedLaw
from .robust import RobustLaw
from .stiffness import StiffnessLaw

__all__ = ["PrintedLaw", "RobustLaw", "StiffnessLaw"]
