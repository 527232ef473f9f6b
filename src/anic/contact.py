"""The environment (a stiff wall along x) and the free/contact mode logic of Eq. (43)."""

from __future__ import annotations

import jax.numpy as jnp

from ._pytree import pytree


@pytree
class Wall:
    """Wall x >= x_e [m] of stiffness K_e [N/m] (Sec. 5.1, Step 1). Only x is constrained."""

    x_e: float
    K_e: float


def wall_force(wall: Wall, X):
    """Contact force on the environment F_e = [K_e (x - x_e), 0] for x >= x_e, else 0 (N).

    F_e enters the arm as -J^T F_e (Eq. 7), i.e. the wall pushes back along -x.
    """
    pen = jnp.maximum(X[0] - wall.x_e, 0.0)
    return jnp.zeros_like(X).at[0].set(wall.K_e * pen)


def constrained_axes(X):
    """Mask of the task-space axes the wall constrains (x only, Sec. 5.1 Step 3)."""
    return jnp.zeros_like(X).at[0].set(1.0)


def update_mode(contact, F_e, X_r, wall: Wall):
    """Latched contact mode per axis (our choice; the paper leaves switching open).

    Enter contact on an axis when the measured force is positive and the reference lies
    beyond the wall (F_e > 0 and x_r >= x_e); leave when the reference returns to free
    space (x_r < x_e). Returns ``(contact, entered)`` as 0/1 float arrays.
    """
    axes = constrained_axes(X_r)
    beyond = X_r[0] >= wall.x_e
    enter = jnp.zeros_like(X_r).at[0].set(jnp.where((F_e[0] > 0) & beyond, 1.0, 0.0)) * axes
    leave = jnp.zeros_like(X_r).at[0].set(jnp.where(beyond, 0.0, 1.0)) * axes
    new = jnp.where(contact > 0.5, 1.0 - leave, enter)
    entered = new * (1.0 - contact)
    return new, entered
