"""What the controller knows of the wall and when it regards an axis as in contact (Eq. 43, D13, D25, D29).

The loop works in the wall's frame: the first task axis is the wall's normal (into the wall), the
others lie along its surface, so only the first axis is ever constrained (Sec. 5.1, Step 3).
"""

from __future__ import annotations

import jax.numpy as jnp

from .._pytree import Pytree, pytree
from .._types import Scalar, TaskVec

__all__ = ["WallModel", "constrained_axes", "update_mode", "update_mode_measured"]


@pytree
class WallModel(Pytree):
    """The wall as a controller is told it: its position ``x_e`` [m] along the normal and its nominal
    stiffness ``K_e`` [N/m]. The plant's actual environment is another object
    (:mod:`anic.world.contact`), which no controller sees."""

    x_e: Scalar
    K_e: Scalar


def constrained_axes(X: TaskVec) -> TaskVec:
    """Mask of the task-space axes the wall constrains (the normal, the first axis, Sec. 5.1 Step 3)."""
    return jnp.zeros_like(X).at[0].set(1.0)


def update_mode(contact, F_e, X_r, wall: WallModel, X=None, dX_r=None, F_d=None):
    """Latched contact mode per axis (our choice; the paper leaves switching open, D13).

    Enter contact on an axis when the measured force is positive and the reference lies
    beyond the wall (F_e > 0 and x_r >= x_e); leave when the reference returns to free
    space (x_r < x_e). Returns ``(contact, entered)`` as 0/1 float arrays.

    With the arm's position ``X`` [m], the reference velocity ``dX_r`` [m/s] and the desired
    force ``F_d`` [N] (D25), the mode also follows the arm: contact is entered only while the
    reference presses ahead of the arm (x_r >= x), or the arm presses harder than asked
    (F_e > F_d) while the reference moves in (ẋ_r >= 0); it is left as soon as the reference
    *withdraws*, moving back out (ẋ_r < 0) behind the arm (x_r < x), or is in free space. An arm
    settling after such an exit, still touching the wall, is behind a withdrawing reference and
    does not re-enter. On a soft wall the arm is pressed F/K_e deep; the
    reference then leaves contact where the arm is, not F/K_e further out, and no position
    error comes back at the exit.
    """
    axes = constrained_axes(X_r)
    beyond = X_r[0] >= wall.x_e
    press = (F_e[0] > 0) & beyond
    out = ~beyond
    if X is not None:
        withdraws = (dX_r[0] < 0) & (X_r[0] < X[0])
        press = press & ((X_r[0] >= X[0]) | ((F_e[0] > F_d[0]) & (dX_r[0] >= 0)))
        out = out | withdraws
    enter = jnp.zeros_like(X_r).at[0].set(jnp.where(press, 1.0, 0.0)) * axes
    leave = jnp.zeros_like(X_r).at[0].set(jnp.where(out, 1.0, 0.0)) * axes
    new = jnp.where(contact > 0.5, 1.0 - leave, enter)
    entered = new * (1.0 - contact)
    return new, entered


def update_mode_measured(contact, F_e, X_r, X, dX_r, low_time, F_on, F_off, t_lost, dt, lead_s=0.0, enter_margin=0.0):
    """The contact mode from what the arm measures (the robust contact law's rule, D29; it replaces the
    rule of :func:`update_mode`, which needs the wall's position).

    Along the normal, with the measured force F_n = F_e[0] [N], the reference x_r, ẋ_r and the arm's x:

        withdraws = ẋ_r < 0 and x_r + ẋ_r τ_w < x   (the reference moves back out, behind the arm
                                                     within τ_w = ``lead_s`` [s])
        enter     = F_n >= F_on and not (ẋ_r < 0 and x_r + ẋ_r τ_w < x + h)   (h = ``enter_margin`` [m]:
                    a withdrawing reference less than h deeper than the arm does not re-enter)
        lost      = F_n < F_off for at least t_lost seconds   (F_off < F_on: hysteresis)
        leave     = withdraws or lost

    ``low_time`` [s] is how long F_n has been below F_off. No wall position is used: a wall nearer or
    farther than told, or a table higher than modelled, is entered when it is touched. Returns
    ``(contact, entered, lost_exit, low_time)``: 0/1 float arrays per axis (``lost_exit`` is 1 on the
    normal at a sample that leaves because the force was lost) and the new ``low_time``.
    """
    axes = constrained_axes(X_r)
    ahead = X_r[0] + dX_r[0] * lead_s
    withdraws = (dX_r[0] < 0) & (ahead < X[0])
    withdrawing = (dX_r[0] < 0) & (ahead < X[0] + enter_margin)
    low = F_e[0] < F_off
    low_time = jnp.where(low, low_time + dt, 0.0)
    lost = low & (low_time >= t_lost - 1e-12)
    enter = (F_e[0] >= F_on) & ~withdrawing
    in_c = contact[0] > 0.5
    now = jnp.where(in_c, ~(withdraws | lost), enter)
    new = axes * jnp.where(now, 1.0, 0.0)
    entered = new * (1.0 - contact)
    lost_exit = axes * jnp.where(in_c & lost & ~withdraws, 1.0, 0.0)
    return new, entered, lost_exit, low_time
