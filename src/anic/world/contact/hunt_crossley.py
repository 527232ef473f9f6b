"""A Hunt–Crossley wall: a nonlinear spring with a damper that grows with the penetration (Hunt &
Crossley, J. Appl. Mech. 42, 1975; Marhefka & Orin, IEEE T-SMC-A 29, 1999)."""

from __future__ import annotations

import jax.numpy as jnp

from ..._pytree import pytree
from ..._types import Scalar, TaskVec
from .base import Environment, normal_and_friction

__all__ = ["HuntCrossley"]


@pytree
class HuntCrossley(Environment):
    """Wall n·X >= x_e [m] with the force law, in the wall's frame (normal = first task axis),

        F_n = max(K_e pⁿ + B_e pⁿ ṗ, 0)  for p = x − x_e > 0, else 0                 [N]
        F_t = μ F_n tanh(|v_t| / v_s) v_t / |v_t|   along the surface (:func:`surface_friction`)

    with n = ``exponent`` (1.5 for a Hertzian contact of a sphere), K_e in N/mⁿ and B_e in N s/m⁽ⁿ⁺¹⁾:
    the damping vanishes at first touch, so the force is continuous there (unlike Kelvin–Voigt's
    step of B_e ṗ). Stored energy K_e pⁿ⁺¹/(n + 1); dissipated power (F_n − K_e pⁿ) ṗ + F_t·v_t ≥ 0.
    """

    x_e: Scalar
    K_e: Scalar  # [N/m^n]
    B_e: Scalar = 0.0  # [N s/m^(n+1)]
    exponent: Scalar = 1.5
    mu: Scalar = 0.0
    v_smooth: Scalar = 0.01  # [m/s]

    def _pn(self, X: TaskVec):
        pen = X[0] - self.x_e
        p = jnp.maximum(pen, 0.0)
        return pen, p, jnp.where(pen > 0, jnp.where(pen > 0, p, 1.0) ** self.exponent, 0.0)

    def force(self, X: TaskVec, dX: TaskVec) -> TaskVec:
        pen, _, pn = self._pn(X)
        f = jnp.where(pen > 0, jnp.maximum(self.K_e * pn + self.B_e * pn * dX[0], 0.0), 0.0)
        return normal_and_friction(f, self.mu, self.v_smooth, X, dX)

    def energy(self, X: TaskVec) -> Scalar:
        _, p, pn = self._pn(X)
        return self.K_e * pn * p / (self.exponent + 1.0)

    def dissipation(self, X: TaskVec, dX: TaskVec) -> Scalar:
        _, _, pn = self._pn(X)
        F = self.force(X, dX)
        return (F[0] - self.K_e * pn) * dX[0] + F[1:] @ dX[1:]

    def static_penetration(self, F: float) -> float:
        return (F / float(self.K_e)) ** (1.0 / float(self.exponent))

    def stiffness_at(self, F: float) -> float:
        n = float(self.exponent)
        return n * F / self.static_penetration(F)  # d(K pⁿ)/dp = n K pⁿ⁻¹ = n F / p
