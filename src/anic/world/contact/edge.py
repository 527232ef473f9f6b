"""A surface that ends: any contact model, cut off smoothly along the first tangent of the wall's frame
(a table's edge, a gap): what a controller does when the force is lost while its reference is still past
the wall is then a run of its own (docs/contact.md)."""

from __future__ import annotations

import jax.numpy as jnp

from ..._pytree import pytree
from ..._types import Scalar, TaskVec
from .base import Environment

__all__ = ["Edged"]


@pytree
class Edged(Environment):
    """``inner`` where the surface exists, t1 >= ``t1_min`` [m] (t1 = X[1], the first tangent), reached
    over a smooth C¹ step of width ``width`` [m]:

        s(t1) = 3u² − 2u³,  u = clip((t1 − t1_min) / width, 0, 1)
        V = s(t1) V_inner(X)                                   stored energy [J]
        F = s(t1) F_inner(X, Ẋ) + V_inner(X) s'(t1) e_t1      [N]

    The second term is −∂V/∂t1 seen from the wall: the edge pushes a pressing tip off the end, so the
    normal spring's energy is not created or lost there. Passive: F·Ẋ − dV/dt = s (F_inner·Ẋ −
    dV_inner/dt) = s D_inner >= 0."""

    inner: Environment
    t1_min: Scalar  # [m]
    width: Scalar = 0.005  # [m]

    @property
    def x_e(self) -> Scalar:  # type: ignore[override]
        return self.inner.x_e

    def _step(self, X: TaskVec):
        u = jnp.clip((X[1] - self.t1_min) / self.width, 0.0, 1.0)
        return u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / self.width

    def force(self, X: TaskVec, dX: TaskVec) -> TaskVec:
        s, ds = self._step(X)
        return s * self.inner.force(X, dX) + jnp.zeros_like(X).at[1].set(self.inner.energy(X) * ds)

    def energy(self, X: TaskVec) -> Scalar:
        return self._step(X)[0] * self.inner.energy(X)

    def dissipation(self, X: TaskVec, dX: TaskVec) -> Scalar:
        return self._step(X)[0] * self.inner.dissipation(X, dX)

    def static_penetration(self, F: float) -> float:
        return self.inner.static_penetration(F)

    def stiffness_at(self, F: float) -> float:
        return self.inner.stiffness_at(F)
