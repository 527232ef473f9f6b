"""The environment block: a contact model of the surface the end effector touches.

The loop works in the wall's frame (the first task coordinate is the surface normal, pointing into
the environment; :class:`anic.world.robots.base.Framed`), so a model sees the end effector's task
position ``X`` (d,) [m] and velocity ``dX`` (d,) [m/s] in that frame and returns the force the arm
exerts on the environment, ``F_e`` (d,) [N]; the environment pushes back with −F_e, which enters the
arm as −Jᵀ F_e (Eq. 7). The plant, the sensors, the energy balance, the figures and the MuJoCo twin
reach the contact only through these methods.

To add a contact model: subclass :class:`Environment` in a file of this package, decorate it with
:func:`anic.pytree`, and register it (with its scenario keys) in :mod:`anic.scenario.blocks`; the
plant's energy-balance test then covers it (docs/architecture.md).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import jax.numpy as jnp
import numpy as np

from ..._pytree import Pytree
from ..._types import Scalar, TaskVec

__all__ = ["Environment", "normal_and_friction", "surface_friction", "tangential_axes"]


def tangential_axes(X: TaskVec) -> np.ndarray:
    """Mask of the position coordinates along the surface: all but the normal (the first), the
    orientation of a pose task (coordinates 3..5) left out. A constant of the task's size (no kernel
    in the compiled loop)."""
    d = X.shape[0]
    mask = np.zeros(d)
    mask[1 : 3 if d == 6 else d] = 1.0
    return mask


def normal_and_friction(F_n: Scalar, mu: Scalar, v_smooth: Scalar, X: TaskVec, dX: TaskVec) -> TaskVec:
    """The force (d,) [N] of a normal force F_n on the first axis plus its :func:`surface_friction`
    along the surface: what every contact model of this package returns from ``force``."""
    e_n = np.zeros(X.shape[0])
    e_n[0] = 1.0
    return e_n * F_n + surface_friction(mu, v_smooth, F_n, X, dX)


def surface_friction(mu: Scalar, v_smooth: Scalar, F_n, X: TaskVec, dX: TaskVec) -> TaskVec:
    """Coulomb friction along the surface, the force the arm exerts on it: F_t = μ F_n s(|v_t|) v_t/|v_t|
    [N] with v_t the sliding velocity (the tangential part of Ẋ) and s(v) = tanh(v / v_smooth), the
    joints' smooth sign (:func:`anic.world.plant.friction`); the surface pushes back with −F_t, against
    the sliding. It only dissipates: F_t · v_t = μ F_n |v_t| tanh(|v_t| / v_smooth) >= 0."""
    mask = tangential_axes(X)
    vt = mask * dX
    s2 = sum((dX[i] * dX[i] for i in np.flatnonzero(mask)), jnp.zeros_like(dX[0]))  # scalar terms: one fused kernel
    speed = jnp.sqrt(jnp.where(s2 > 0, s2, 1.0))  # a finite derivative at v_t = 0
    return jnp.where(s2 > 0, mu * F_n * jnp.tanh(speed / v_smooth) / speed, 0.0) * vt


class Environment(Pytree, ABC):
    """A contact model in the wall's frame. Subclasses are frozen pytrees with a field ``x_e``, the
    surface's position along the normal [m] (contact where ``X[0] > x_e``)."""

    x_e: Scalar

    def penetration(self, X: TaskVec) -> Scalar:
        """p = x − x_e [m]: how far the end effector is past the surface (negative: in front of it)."""
        return X[0] - self.x_e

    @abstractmethod
    def force(self, X: TaskVec, dX: TaskVec) -> TaskVec:
        """F_e (d,) [N], the force the arm exerts on the environment at task position ``X`` and velocity ``dX``."""

    @abstractmethod
    def energy(self, X: TaskVec) -> Scalar:
        """The energy stored in the contact [J] (0 out of contact)."""

    @abstractmethod
    def dissipation(self, X: TaskVec, dX: TaskVec) -> Scalar:
        """The power the contact dissipates [W]: F_e · Ẋ − dE/dt, ≥ 0 for a passive model."""

    @abstractmethod
    def static_penetration(self, F: float) -> float:
        """The depth p [m] at which the environment holds a static normal force F [N] (F >= 0); used to
        check that a path pressed against the wall stays reachable."""

    @abstractmethod
    def stiffness_at(self, F: float) -> float:
        """dF_n/dp [N/m] where the environment holds a static normal force F [N] > 0: the linear stiffness
        a controller is told by default (``controller.K_e_nominal`` unset)."""
