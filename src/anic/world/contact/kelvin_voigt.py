"""A Kelvin–Voigt wall: a spring with a damper along the normal (Sec. 5.1, Step 1; the damping and the
surface friction are ours)."""

from __future__ import annotations

import jax.numpy as jnp

from ..._pytree import pytree
from ..._types import Scalar, TaskVec
from .base import Environment, normal_and_friction

__all__ = ["KelvinVoigt"]


@pytree
class KelvinVoigt(Environment):
    """Wall n·X >= x_e [m] of stiffness K_e [N/m] (Sec. 5.1, Step 1), damping B_e [N s/m]
    (``environment.B_e``; 0 in the paper) and surface friction μ (``environment.mu``; 0 in the paper),
    in the wall's frame (the normal is the first task axis):

        F_n = max(K_e p + B_e ṗ, 0)  for p = x − x_e > 0, else 0                    [N]
        F_t = μ F_n tanh(|v_t| / v_s) v_t / |v_t|   along the surface (:func:`surface_friction`)

    The clip at 0 is a wall that pushes but never pulls (a contact leaving faster than it springs
    back). Stored energy ½ K_e p² (p > 0); dissipated power (F_n − K_e p) ṗ + F_t·v_t ≥ 0: B_e ṗ²
    while the damper acts, K_e p (−ṗ) ≥ 0 where the clip holds the force at 0 on the way out, and
    the friction.
    """

    x_e: Scalar
    K_e: Scalar
    B_e: Scalar = 0.0
    mu: Scalar = 0.0
    v_smooth: Scalar = 0.01  # [m/s]

    def force(self, X: TaskVec, dX: TaskVec) -> TaskVec:
        pen = X[0] - self.x_e
        f = jnp.where(pen > 0, jnp.maximum(self.K_e * pen + self.B_e * dX[0], 0.0), 0.0)
        return normal_and_friction(f, self.mu, self.v_smooth, X, dX)

    def energy(self, X: TaskVec) -> Scalar:
        pen = jnp.maximum(X[0] - self.x_e, 0.0)
        return 0.5 * self.K_e * pen**2

    def dissipation(self, X: TaskVec, dX: TaskVec) -> Scalar:
        spring = self.K_e * jnp.maximum(X[0] - self.x_e, 0.0)
        F = self.force(X, dX)
        return (F[0] - spring) * dX[0] + F[1:] @ dX[1:]

    def static_penetration(self, F: float) -> float:
        return F / float(self.K_e)

    def stiffness_at(self, F: float) -> float:
        return float(self.K_e)
