"""A surface turned against the frame the controllers work in: any contact model, seen through a rotation
(a table drawn a few degrees off the one the controllers are told of, ``environment.normal`` against
``controller.normal_nominal``): the plant touches the turned surface while every controller still works in the
frame it was told of, since no controller reads the actual or a drawn wall."""

from __future__ import annotations

from ..._pytree import pytree
from ..._types import Scalar, TaskMat, TaskVec
from .base import Environment

__all__ = ["Tilted"]


@pytree
class Tilted(Environment):
    """``inner`` in the wall's own frame, the loop's task coordinates X (the told wall's frame) turned into
    it by the orthonormal ``rotation`` R = R_wall R_toldᵀ (d x d; for a pose task it turns the position
    coordinates only):

        X_w = R X,  Ẋ_w = R Ẋ,   F = Rᵀ F_inner(X_w, Ẋ_w)   [N],   V = V_inner(X_w)   [J]

    A rotation keeps the power: F·Ẋ = F_inner·Ẋ_w, so the model is passive when ``inner`` is, and its
    dissipation is ``inner``'s. The measured force F has a tangential part in the told frame, sin θ of the
    normal force for a tilt θ."""

    inner: Environment
    rotation: TaskMat  # (d, d)

    @property
    def x_e(self) -> Scalar:  # type: ignore[override]
        return self.inner.x_e

    def penetration(self, X: TaskVec) -> Scalar:
        return self.inner.penetration(self.rotation @ X)

    def force(self, X: TaskVec, dX: TaskVec) -> TaskVec:
        return self.rotation.T @ self.inner.force(self.rotation @ X, self.rotation @ dX)

    def energy(self, X: TaskVec) -> Scalar:
        return self.inner.energy(self.rotation @ X)

    def dissipation(self, X: TaskVec, dX: TaskVec) -> Scalar:
        return self.inner.dissipation(self.rotation @ X, self.rotation @ dX)

    def static_penetration(self, F: float) -> float:
        return self.inner.static_penetration(F)

    def stiffness_at(self, F: float) -> float:
        return self.inner.stiffness_at(F)
