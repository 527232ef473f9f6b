"""Redundant arms: more joints n than task coordinates d (a planar 3-link arm with a 2-D task, a 7-joint
arm with a pose task). The paper's derivation (Sec. 2.2, Eqs. 13, 41-71) assumes a square, invertible
Jacobian; for n > d two things change, the same in the ANIC and in the baselines (docs/paper-deviations.md, D30):

1. **J⁻¹ becomes a damped inverse**: the controllers use the dynamically consistent J̄ (:func:`osc_inverse`),

       J̄ = M₀⁻¹ Jᵀ (J M₀⁻¹ Jᵀ + λ² m̄ I_d)⁻¹,   λ² = λ²_max (1 − w/w₀)² for w < w₀, else 0   (:func:`damping`),

   with w = √det(J Jᵀ) the task's manipulability (Yoshikawa 1985) and the damping rule of Nakamura &
   Hanafusa (1986): exact (J J⁺ = I) away from singular poses, damped near them. Both constants come from
   the nominal arm at q(0) (:func:`pinv_constants`): w₀ = :data:`W0_SHARE` × w(q(0)) and
   λ_max = :data:`LAMBDA_SHARE` × the RMS singular value of J(q(0)).

2. **A null-space posture torque** keeps the n − d redundant directions from drifting
   (:func:`null_space_torque`):

       τ_null = N̄ᵀ (K_null ⟨q_rest − q⟩ − D_null q̇̂),   ⟨·⟩ wrapped to (−π, π],   N̄ᵀ = I − Jᵀ J̄ᵀ,   J̄ = M₀⁻¹ Jᵀ (J M₀⁻¹ Jᵀ)⁻¹,

   the dynamically consistent projection (Khatib 1987) on the nominal inertia M₀: on the nominal arm it
   produces no task acceleration (J M₀⁻¹ τ_null = 0), so the task loop and its Lyapunov argument are
   unchanged; on the actual arm its leak J M⁻¹ τ_null is bounded by the model mismatch times |τ_null|, a
   bounded disturbance of the kind the robust terms and the networks already absorb. D_null =
   2 √(K_null diag M₀(q_rest)) damps each joint's posture critically.

A square arm (n = d) keeps the paper's J⁻¹ and gets no null-space term: nothing changes for it.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from .._pytree import Pytree, pytree
from .._types import Scalar, Vec
from ..world.robots.base import inv, matvec, rmatvec

__all__ = [
    "LAMBDA_SHARE",
    "NULL_BANDWIDTH",
    "W0_SHARE",
    "Posture",
    "null_space_torque",
    "osc_inverse",
    "pinv_constants",
    "posture",
]

#: damping starts where the manipulability falls below this share of its value at q(0) [-]
W0_SHARE = 0.2
#: λ_max, the damping at a singular pose, as a share of J(q(0))'s RMS singular value [-]
LAMBDA_SHARE = 0.1


def pinv_constants(J0) -> tuple[float, float]:
    """``(w₀, λ²_max)`` of the damping rule from the nominal Jacobian J(q(0)) (d, n)."""
    J0 = np.asarray(J0, float)
    w = float(np.sqrt(max(np.linalg.det(J0 @ J0.T), 0.0)))
    rms = float(np.sqrt(np.sum(J0 * J0) / J0.shape[0]))
    return W0_SHARE * w, (LAMBDA_SHARE * rms) ** 2


def damping(J, w0, lambda2_max):
    """λ² of the damping rule (module docstring) at the Jacobian J: 0 while w = √det(J Jᵀ) >= w₀."""
    w = jnp.sqrt(jnp.maximum(jnp.linalg.det(J @ J.T), 0.0))
    return jnp.where(w < w0, lambda2_max * (1.0 - w / jnp.where(w0 > 0, w0, 1.0)) ** 2, 0.0)


def osc_inverse(J, M0, posture: Posture):
    """J̄ = M₀⁻¹ Jᵀ (J M₀⁻¹ Jᵀ + λ² m̄ I_d)⁻¹ (n, d): the dynamically consistent inverse of the operational-space
    form (Khatib 1987) that computed torque uses on a redundant arm, M₀ J̄ = Jᵀ Λ; damped near a singular pose by
    the rule of :func:`damping` (λ² in J's units, times m̄ = mean(diag M₀⁻¹) for those of J M₀⁻¹ Jᵀ)."""
    d = J.shape[0]
    Minv = inv(M0)
    MJt = Minv @ J.T
    lam2 = damping(J, posture.w0, posture.lambda2_max) * jnp.mean(jnp.diag(Minv))
    return MJt @ inv(J @ MJt + lam2 * jnp.eye(d))


def null_space_torque(J, M0, tau0):
    """N̄ᵀ τ₀ = τ₀ − Jᵀ J̄ᵀ τ₀ with J̄ = M₀⁻¹ Jᵀ (J M₀⁻¹ Jᵀ)⁻¹ [N m]: the part of a joint torque τ₀ that
    gives no task acceleration on the nominal arm (module docstring). Zero for a square arm (no null space)."""
    d, n = J.shape
    if d == n:
        return jnp.zeros_like(tau0)
    Minv = inv(M0)
    MJt = Minv @ J.T  # (n, d)
    Lam = inv(J @ MJt)  # the task-space inertia (J M₀⁻¹ Jᵀ)⁻¹ (d, d)
    return tau0 - rmatvec(J, matvec(Lam, matvec(MJt.T, tau0)))


#: the default null-space posture bandwidth: K_null = ω² M₀,ii(q_rest) [rad/s]
NULL_BANDWIDTH = 2.0


@pytree
class Posture(Pytree):
    """What a controller of a redundant arm is told besides the task (module docstring): the posture
    q_rest [rad] its null-space term holds, with stiffness K_null [N m/rad] and damping D_null
    [N m s/rad] per joint, and the damping rule's constants w₀ and λ²_max of :func:`damping`."""

    q_rest: Vec
    K_null: Vec
    D_null: Vec
    w0: Scalar
    lambda2_max: Scalar

    def inverse(self, J, M0):
        """J̄, J's damped dynamically consistent inverse on the nominal inertia M₀ (:func:`osc_inverse`)."""
        return osc_inverse(J, M0, self)

    def torque(self, J, M0, q, dq_hat):
        """τ_null = N̄ᵀ (K_null (q_rest − q) − D_null q̇̂) [N m] (:func:`null_space_torque`)."""
        e = jnp.arctan2(jnp.sin(self.q_rest - q), jnp.cos(self.q_rest - q))  # wrapped: a joint that turns all the way round is home again
        return null_space_torque(J, M0, self.K_null * e - self.D_null * dq_hat)


def posture(robot, q0, q_rest=None, K_null=None) -> Posture | None:
    """The :class:`Posture` of a redundant arm from its nominal model ``robot`` (in the loop's task
    coordinates) and its initial pose q0: ``q_rest`` defaults to q0, ``K_null`` to ω² M₀,ii(q_rest)
    (ω = :data:`NULL_BANDWIDTH`); D_null = 2 √(K_null M₀,ii) (critical per joint). None for a square arm."""
    q0 = np.asarray(q0, float)
    J0 = np.asarray(robot.jacobian(jnp.asarray(q0)))
    if J0.shape[0] >= J0.shape[1]:
        return None
    q_rest = q0 if q_rest is None or len(q_rest) == 0 else np.asarray(q_rest, float)
    m = np.diag(np.asarray(robot.mass(jnp.asarray(q_rest))))
    K = NULL_BANDWIDTH**2 * m if K_null is None or len(K_null) == 0 else np.asarray(K_null, float)
    w0, lam2 = pinv_constants(J0)
    return Posture(jnp.asarray(q_rest), jnp.asarray(K), jnp.asarray(2.0 * np.sqrt(K * m)), jnp.asarray(w0), jnp.asarray(lam2))
