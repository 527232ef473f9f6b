"""What more than one contact law uses: the task velocity ẑ1 reads in contact (D25)."""

from __future__ import annotations

import jax.numpy as jnp

from ..contact_mode import constrained_axes

#: prior weight of the told stiffness K_e,nom in a law's stiffness estimate, as a squared penetration (D25, D28a) [m²]
K_PRIOR = 1e-10


def contact_velocity(tau_velocity, X_prev, v_corr, contact_prev, X, dXh, in_c, dt):
    """The task velocity ẑ1 uses in contact along the constrained axes: Jx̂2 plus a correction toward the
    finite difference of the measured position, low-passed with τ_v = ``tau_velocity`` (a complementary
    filter: the observer above 1/(2π τ_v), the measurement below). Against a wall the arm barely moves and
    the observer's error ε_v acts as a force error ε_v / Λ_x,eff; the correction removes its slow part (D25).
    τ_v = 0 switches it off; it restarts at every entry (``contact_prev``: the mode of the previous sample).
    Returns ``(velocity [m/s], correction [m/s])``."""
    axes = (constrained_axes(X) > 0.5) & in_c
    v_fd = (X - X_prev) / dt
    a = jnp.where(tau_velocity > 0, dt / jnp.where(tau_velocity > 0, tau_velocity, 1.0), 0.0)
    corr = jnp.where(axes & (contact_prev > 0.5), v_corr + a * ((v_fd - dXh) - v_corr), 0.0)
    return dXh + corr, corr
