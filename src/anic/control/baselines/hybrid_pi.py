"""Hybrid position/force control with a PI force loop, computed torque and a PI current loop (a baseline)."""

from __future__ import annotations

from typing import ClassVar

import jax.numpy as jnp

from ..._pytree import pytree
from ..._types import Scalar, TaskVec, Vec
from ...world.motor import MotorParams
from ...world.robots.base import RobotModel, inv, task_error
from ..blocks import ControlInputs, Controller
from ..contact_mode import WallModel
from ..redundancy import Posture
from .common import BaselineState, computed_torque, current_gains, current_loop, force_reference, reference_accel

#: HybridPI: triple pole p_f [rad/s] of the force loop at the apparent mass HYBRID_LAMBDA_REF; sets K_pf, K_vf, K_if.
HYBRID_FORCE_POLE = 15.0
#: HybridPI: apparent mass [kg] along x used for the force-gain design (Λ0_xx = 1.1–2.1 kg along the wall in Case 1).
HYBRID_LAMBDA_REF = 1.6


@pytree
class HybridState(BaselineState):
    """HybridPI's state: the shared fields of :class:`~anic.control.baselines.common.BaselineState` only."""


@pytree
class HybridPI(Controller):
    """Hybrid position/force control (Raibert & Craig 1981) in task space, computed torque on the
    nominal model, explicit PI force loop on the constrained axis.

    Selection S = diag(1 − c) (c = contact mode per axis: x is force-controlled in contact, y
    always position-controlled). With e = X_r − X, ė = Ẋ_r − J x̂2, e_f = F_ref − F_e:

        a_p = Ẍ_r + k_v ė + k_p e + i_pos,      i_pos' = S k_i e                 [m/s²]
        F_cmd = F_ref + K_pf e_f + i_force,     i_force' = (I − S) K_if e_f       [N]
        a = S a_p − (I − S) K_vf Ẋ̂                 (active damping on the force axis)
        τ = M0 J⁻¹(a − J̇ x̂2) + C0 x̂2 + G0 + Jᵀ[S F_e + (I − S) F_cmd]             [N m]

    then I_ref = τ/K_T0 and the PI current loop (module docstring). The inertia-weighted a
    decouples the axes (the y loop does not see the x force channel through Λ0's off-diagonal);
    along x in contact Λ ẍ = −Λ0 K_vf ẋ + F_cmd − F_e, so F_e → F_ref at rest. The integrals are
    transferred at the mode switches (i_force ← Λ0_xx i_pos at entry, i_pos ← i_force/Λ0_xx at
    exit, Λ0 = J⁻ᵀ M0 J⁻¹) so that the model-error compensation they hold is not lost.

    How the gains were chosen: position axes as the impedance controller, (s + p)³ with
    p = Λ_free = 10 rad/s: k_v = 3p, k_p = 3p², k_i = p³. Force axis, with ω_e² = K_e/Λ_x
    (Λ_x the apparent mass along x): s³ + K_vf s² + ω_e²(1 + K_pf) s + ω_e² K_if. The stiff wall
    alone puts the arm-on-wall mode at ω_e = 31–43 rad/s (Λ0_xx = 1.1–2.1 kg along the wall in
    Case 1), too close to the HGO (its lag ruins the active damping: K_pf ≈ 0, p_f = 20 rad/s,
    triples the force error, and p_f = 25 rad/s loses contact). A triple pole at −p_f for Λ_x = :data:`HYBRID_LAMBDA_REF` = 1.6 kg gives
    K_pf = 3 p_f²/ω_e² − 1, K_vf = 3 p_f, K_if = p_f³/ω_e²; with p_f = :data:`HYBRID_FORCE_POLE`
    = 15 rad/s: K_pf = −0.46, K_vf = 45 1/s, K_if = 2.7 1/s. A proportional gain in (−1, 0)
    means F_cmd = (1 + K_pf) F_ref − K_pf F_e + …, a partial feedforward of the measured force
    that lowers the loop gain of the stiff contact (explicit force control with −1 < K_pf < 0
    is discussed by Volpe & Khosla, 1993); the steady state is still F_e = F_ref.
    Routh: stable for every Λ_x since K_vf (1 + K_pf) > K_if.
    """

    robot: RobotModel
    motor: MotorParams
    wall: WallModel
    k_p: TaskVec  # [1/s²] (d,)
    k_v: TaskVec  # [1/s] (d,)
    k_i: TaskVec  # [1/s³] (d,)
    K_pf: TaskVec  # [N/N] (d,)
    K_if: TaskVec  # [1/s] (d,)
    K_vf: TaskVec  # [1/s] (d,)
    K_pI: Vec  # [V/A]
    K_iI: Vec  # [V/(A s)]
    tau_force: Scalar
    posture: Posture | None = None  # a redundant arm's null-space posture (D30); None: square

    SIGNALS: ClassVar[dict[str, tuple[str, str]]] = {"I_ref": ("A", "current reference of the inner loop, τ / K_T0")}

    @classmethod
    def design(
        cls, robot, motor: MotorParams, wall: WallModel, *, pole, force_pole, lambda_ref, K_e, current_bandwidth, tau_force
    ) -> HybridPI:
        """The gains of the class docstring: position axes from the free-space triple pole ``pole`` [rad/s]
        (per axis); the force axis from the triple pole ``force_pole`` [rad/s] at the apparent mass
        ``lambda_ref`` [kg] against a wall of stiffness ``K_e`` [N/m]: K_pf = 3 p_f² Λ_ref/K_e − 1,
        K_vf = 3 p_f, K_if = p_f³ Λ_ref/K_e; the current loop at ``current_bandwidth`` [rad/s]."""
        ones = jnp.ones(jnp.shape(pole))
        p, pf = pole, force_pole
        w2 = K_e / lambda_ref
        K_pI, K_iI = current_gains(motor, current_bandwidth)
        return cls(
            robot=robot,
            motor=motor,
            wall=wall,
            k_p=3.0 * p**2,
            k_v=3.0 * p,
            k_i=p**3,
            K_pf=(3.0 * pf**2 / w2 - 1.0) * ones,
            K_if=pf**3 / w2 * ones,
            K_vf=3.0 * pf * ones,
            K_pI=K_pI,
            K_iI=K_iI,
            tau_force=tau_force,
        )

    def init(self, n: int) -> HybridState:
        return HybridState.zeros(self.k_p.shape[0], n)  # task coordinates d, joints n

    def step(self, state: HybridState, inputs: ControlInputs):
        s, i = state, inputs
        r = self.robot
        c, entered, F_ref, offset_next = force_reference(s.contact, s.f_offset, i.F_e, i.F_d, i.X_r, self.wall, self.tau_force, i.dt)
        left = s.contact * (1.0 - c)
        S = 1.0 - c
        J = r.jacobian(i.q)
        if self.posture is None:
            Jinv = inv(J)
            Lam = jnp.diag(Jinv.T @ r.mass(i.q) @ Jinv)
        else:  # a redundant arm: the task-space inertia (J M0⁻¹ Jᵀ)⁻¹ (D30)
            Lam = jnp.diag(inv(J @ inv(r.mass(i.q)) @ J.T))
        i_force = jnp.where(entered > 0.5, Lam * s.i_pos, s.i_force)
        i_pos = jnp.where(left > 0.5, s.i_force / Lam, s.i_pos)
        ddX_r = reference_accel(i.dX_r, s.dX_prev, s.started, i.dt)
        X = r.fk(i.q)
        dXh = J @ i.dq_hat
        e = task_error(r, i.X_r, X)
        de = i.dX_r - dXh
        e_f = F_ref - i.F_e
        a_p = ddX_r + self.k_v * de + self.k_p * e + i_pos
        F_cmd = F_ref + self.K_pf * e_f + i_force
        a = S * a_p - c * self.K_vf * dXh
        tau = computed_torque(r, i.q, i.dq_hat, a, S * i.F_e + c * F_cmd, self.posture)
        I_ref = tau / self.motor.K_T
        u, i_cur = current_loop(self.motor, self.K_pI, self.K_iI, s.i_cur, I_ref, i.i_hat, i.dq_hat, i.dt)
        new = HybridState(
            contact=c,
            f_offset=offset_next,
            i_pos=i_pos + i.dt * S * self.k_i * e,
            i_force=i_force + i.dt * c * self.K_if * e_f,
            i_cur=i_cur,
            dX_prev=i.dX_r,
            started=jnp.ones(()),
        )
        return new, u, {"contact": c, "F_ref": F_ref, "I_ref": I_ref}
