"""Task-space reference paths and force profiles (Sec. 5.2, Eqs. 87-88).

Velocities are exact time derivatives obtained by forward-mode autodiff of the path, so
no hand-written derivative (Eq. 88 carries a mislabelled line) can drift from it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ._pytree import pytree, static


@pytree
class Reference:
    """Path parameters; ``path`` selects ``circle`` (Cases 1-2) or ``lemniscate`` (Case 3)."""

    amplitude: float
    omega: float
    phase: object
    lem_scale: float
    lem_time_scale: float
    lem_offset: object
    X0: object  # initial end-effector position (for the optional smooth start)
    smooth_start: float
    F_d: float
    F_amp: float
    F_omega: float
    path: str = static("circle")


def circle(ref: Reference, t):
    """Cases 1-2: $X_r = 1.6[\\sin(0.4t - \\pi/6), \\sin(0.4t + \\pi/3)]^T$ m."""
    return ref.amplitude * jnp.sin(ref.omega * t + ref.phase)


def lemniscate(ref: Reference, t):
    """Case 3, Eq. (87) reconstructed: s = t/(2π),
    $X_{r1} = \\sqrt2 \\cos s/(\\sin^2 s + 1) + x_0$, $X_{r2} = \\sqrt2 \\sin s \\cos s/(\\sin^2 s + 1) + y_0$.
    """
    s = t / ref.lem_time_scale
    den = jnp.sin(s) ** 2 + 1.0
    return ref.lem_scale * jnp.array([jnp.cos(s), jnp.sin(s) * jnp.cos(s)]) / den + ref.lem_offset


def _raw(ref: Reference, t):
    X = circle(ref, t) if ref.path == "circle" else lemniscate(ref, t)
    T = ref.smooth_start
    # optional quintic blend from the initial pose: X = X0 + b(t/T)(X_path - X0)
    tau = jnp.clip(t / jnp.maximum(T, 1e-12), 0.0, 1.0)
    b = jnp.where(T > 0, tau**3 * (10 - 15 * tau + 6 * tau**2), 1.0)
    return ref.X0 + b * (X - ref.X0)


def position_velocity(ref: Reference, t):
    """X_r(t) [m] and Ẋ_r(t) [m/s]."""
    return jax.jvp(lambda s: _raw(ref, s), (t,), (jnp.ones_like(t),))


def desired_force(ref: Reference, t, n: int = 2):
    """F_d(t) [N]: $[F_0 + A\\sin(\\omega t), 0]^T$ (50 N in Case 1; 50 + 20 sin 2t in Cases 2-3)."""
    return jnp.zeros(n).at[0].set(ref.F_d + ref.F_amp * jnp.sin(ref.F_omega * t))
