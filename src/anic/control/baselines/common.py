"""What the baselines share: computed torque on the nominal model, the PI current loop, the reference
acceleration and the ANIC's contact mode and force reference (docs in :mod:`anic.control.baselines`)."""

from __future__ import annotations

import jax.numpy as jnp

from ..._pytree import Pytree, pytree
from ..._types import Scalar, TaskVec, Vec
from ...world.motor import MotorParams
from ...world.robots.base import inv
from ..contact_mode import WallModel, update_mode
from ..redundancy import Posture, osc_inverse

#: Inner current-loop bandwidth ω_I [rad/s] (critically damped pair; K_pI = 2 ω_I L0 − R0, K_iI = ω_I² L0).
CURRENT_BANDWIDTH = 300.0


@pytree
class BaselineState(Pytree):
    """The state hybrid_pi and force_pi share: the mode and the force reference's offset, the position
    and force integrals, the current loop's integral and what the reference acceleration needs."""

    contact: TaskVec  # 0/1 per task axis
    f_offset: TaskVec  # F_ref − F_d [N]
    i_pos: TaskVec  # position integral term [m/s²]
    i_force: TaskVec  # force integral term [N]
    i_cur: Vec  # current-loop integral [V]
    dX_prev: TaskVec  # Ẋ_r at the previous sample [m/s]
    started: Scalar  # 0 before the first sample, then 1

    @classmethod
    def zeros(cls, d: int, n: int, **extra):
        """The state before the first sample, for ``d`` task coordinates and ``n`` joints (``extra``: a
        subclass's own fields)."""
        z, zn = jnp.zeros(d), jnp.zeros(n)
        return cls(contact=z, f_offset=z, i_pos=z, i_force=z, i_cur=zn, dX_prev=z, started=jnp.zeros(()), **extra)


def current_gains(motor: MotorParams, bandwidth: float = CURRENT_BANDWIDTH):
    """(K_pI [V/A], K_iI [V/(A s)]) placing the nominal current loop at a double pole −bandwidth."""
    return 2.0 * bandwidth * motor.L - motor.R, bandwidth**2 * motor.L


def computed_torque(robot, q, dq_hat, a, F_ff, posture: Posture | None = None):
    """τ = M0 J⁻¹(a − J̇ x̂2) + C0 x̂2 + G0 + Jᵀ F_ff [N m] on the nominal model. On a redundant arm
    (``posture``, D30) the operational-space form: J⁻¹ becomes the dynamically consistent inverse
    J̄ = M0⁻¹ Jᵀ Λ (M0 J̄ = Jᵀ Λ, Λ the task-space inertia; :func:`anic.control.redundancy.osc_inverse`) and
    the null-space posture torque N̄ᵀ τ_null is added, which gives no task acceleration on the nominal arm."""
    J = robot.jacobian(q)
    M = robot.mass(q)
    b = a - robot.jacobian_dot(q, dq_hat) @ dq_hat
    v = inv(J) @ b if posture is None else osc_inverse(J, M, posture) @ b
    tau = M @ v + robot.coriolis(q, dq_hat) @ dq_hat + robot.gravity(q) + J.T @ F_ff
    return tau if posture is None else tau + posture.torque(J, M, q, dq_hat)


def current_loop(motor: MotorParams, K_p, K_i, integ, I_ref, I, dq_hat, dt):
    """PI current loop with feedforward: returns ``(u [V], new integral [V])``.

    u = R0 I_ref + K_B0 x̂2 + K_pI (I_ref − I) + ∫K_iI (I_ref − I) dt (integral by explicit Euler)."""
    e = I_ref - I
    u = motor.R * I_ref + motor.K_B * dq_hat + K_p * e + integ
    return u, integ + dt * K_i * e


def reference_accel(dX_r, dX_prev, started, dt):
    return jnp.where(started > 0.5, (dX_r - dX_prev) / dt, 0.0)


def force_reference(s_contact, s_offset, F_e, F_d, X_r, wall: WallModel, tau_force, dt):
    """Mode and force reference as the ANIC's: ``(contact, entered, F_ref, next offset)``."""
    contact, entered = update_mode(s_contact, F_e, X_r, wall)
    offset = jnp.where(entered > 0.5, F_e - F_d, s_offset)
    return contact, entered, F_d + offset, offset * jnp.exp(-dt / tau_force)
