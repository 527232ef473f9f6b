"""``ResidualANIC``: the agent's action is added to the scenario's controller's voltage.

::

    env = anic.envs.ResidualANIC(gymnasium.make("anic/Contact-v0", scenario="case1"))
    obs, info = env.reset(seed=0)
    obs, r, term, trunc, info = env.step(np.zeros(2))   # zero action: the ANIC exactly

The controller block of the scenario (the NAO + ANIC by default, or the baseline ``controller.kind``
names) runs inside the environment's compiled step on the same measurements the agent sees, and the
applied voltage u = clip(u_controller + action) is what the observer is fed and the plant receives,
as a residual policy on a real drive would be. ``info["u_model"]`` is the controller's part.
"""

from __future__ import annotations

import gymnasium
import numpy as np

from ..errors import ArgumentError
from .contact import ContactEnv

__all__ = ["ResidualANIC"]


class ResidualANIC(gymnasium.Wrapper):
    """Wrap an ``anic/Contact-v0`` environment so that its action is a residual voltage [V] on top of
    the scenario's controller. ``bound`` [V] sets the residual's box ±bound (default: 10 % of the
    environment's action bound, :data:`anic.envs.contact.RESIDUAL_SHARE`: ±100 V on Case 1, whose bound
    is simulation.voltage_plausible = 1000 V, ±4.8 V at a ±48 V drive); an action outside it is clipped to
    it, and the applied voltage u_controller + residual to the environment's bound and the drive's limit."""

    def __init__(self, env: gymnasium.Env, bound: float | None = None):
        base = env.unwrapped
        if not isinstance(base, ContactEnv):
            raise ArgumentError("env", f"ResidualANIC wraps an anic/Contact-v0 environment, got {type(base).__name__}")
        super().__init__(env)
        if bound is not None and (
            isinstance(bound, bool) or not isinstance(bound, int | float | np.floating) or not (bound > 0 and np.isfinite(bound))
        ):
            raise ArgumentError("bound", f"must be a positive number of volts, got {bound!r}")
        base.set_residual(True, None if bound is None else float(bound))
        self.action_space = base.action_space
