"""Explicit force control: a PI on the force error with the desired force fed forward along the wall
normal, computed-torque position control along the surface, a PI current loop (a baseline)."""

from __future__ import annotations

from typing import ClassVar

import jax.numpy as jnp

from ..._pytree import pytree
from ..._types import Scalar, TaskVec, Vec
from ...world.motor import MotorParams
from ...world.robots.base import RobotModel, task_error
from ..blocks import ControlInputs, Controller
from ..contact_mode import update_mode_measured
from ..redundancy import Posture
from .common import BaselineState, computed_torque, current_gains, current_loop, reference_accel

#: ForcePI: damping ratio of the arm-on-wall mode on the nominal wall, which sets D_n = 2 ζ sqrt(K_e,nom Λ_ref).
FORCE_PI_ZETA = 1.0
#: ForcePI: proportional force gain K_pf [N/N], in (−1, 0] (Volpe & Khosla 1993): 0 oscillated at 8 Hz on the
#: nominal wall (the HGO's lag at the arm-on-wall mode of 35 rad/s turns the damping into stiffness); −0.5 lowers
#: the mode to 25 rad/s and passes half the measured force through, a phase lead the sampled loop needs.
FORCE_PI_KPF = -0.5


@pytree
class ForcePIState(BaselineState):
    low_time: Scalar  # how long the normal force has been below F_off [s]


@pytree
class ForcePI(Controller):
    """Explicit force control along the wall normal, the scheme practitioners run (libfranka's force
    example is a PI on the force error with the desired force fed forward, torques through Jᵀ),
    computed-torque position control on the nominal model along the surface, a PI current loop, the
    HGO's velocity.

    With c the contact mode per axis from the measured force (D29's rule,
    :func:`anic.control.contact_mode.update_mode_measured`: no wall position is used),
    S = diag(1 − c), e = X_r − X, ė = Ẋ_r − J x̂2, e_f = F_ref − F_e:

        a = S (Ẍ_r + k_v ė + k_p e + i_pos),                          i_pos' = S k_i e             [m/s²]
        F = S F_e + (I − S)(F_ref + K_pf e_f + i_force − D_n J x̂2),    i_force' = (I − S) K_if e_f  [N]
        τ = M0 J⁻¹(a − J̇ x̂2) + C0 x̂2 + G0 + Jᵀ F                                                  [N m]

    The measured force is fed forward along the surface only (the wall's friction, as hybrid_pi);
    along the normal it enters only through e_f: what of the measured force passes into the push is
    −K_pf, so a contact whose force follows the push (MuJoCo's soft constraint, d → 1) closes a loop
    of gain d |K_pf| < 1.

    How the gains were chosen (nominal values only, never the actual wall): the arm-on-wall loop on the
    nominal spring K_e,nom (``controller.K_e_nominal``) with the apparent mass Λ_ref
    (``baselines.lambda_ref``) is Λ_ref s³ + D_n s² + (1 + K_pf) K_e,nom s + K_if K_e,nom. K_pf =
    :data:`FORCE_PI_KPF` = −0.5; D_n = 2 ζ sqrt(K_e,nom Λ_ref) with ζ = :data:`FORCE_PI_ZETA` = 1
    (113 N s/m on Case 1) but at most Λ_ref ω_HGO / 2 = 48 N s/m (the damping closes over the HGO's
    lagging velocity; ζ = 0.42 on the nominal wall); K_if = half its Routh bound, D_n (1 + K_pf) /
    (2 Λ_ref) = 7.5 1/s. The free axes as hybrid_pi, (s + p)³ with p = Λ_free. The gains are fixed:
    against a wall far from the nominal one it is slow (soft: the force moves at K_e / D_n) or lightly
    damped (stiff).
    """

    robot: RobotModel
    motor: MotorParams
    k_p: TaskVec  # [1/s²] (d,)
    k_v: TaskVec  # [1/s] (d,)
    k_i: TaskVec  # [1/s³] (d,)
    D_n: TaskVec  # [N s/m] (d,)
    K_pf: TaskVec  # [N/N] (d,)
    K_if: TaskVec  # [1/s] (d,)
    K_pI: Vec  # [V/A]
    K_iI: Vec  # [V/(A s)]
    tau_force: Scalar  # [s]
    F_on: Scalar  # [N]
    F_off: Scalar  # [N]
    t_lost: Scalar  # [s]
    posture: Posture | None = None  # a redundant arm's null-space posture (D30); None: square

    SIGNALS: ClassVar[dict[str, tuple[str, str]]] = {"I_ref": ("A", "current reference of the inner loop, τ / K_T0")}

    @classmethod
    def design(
        cls,
        robot,
        motor: MotorParams,
        *,
        pole,
        K_e,
        lambda_ref,
        hgo_pole,
        current_bandwidth,
        tau_force,
        F_on,
        F_off,
        t_lost,
        zeta: float = FORCE_PI_ZETA,
        K_pf: float = FORCE_PI_KPF,
    ) -> ForcePI:
        """The gains of the class docstring: the free axes from the triple pole ``pole`` [rad/s] (per
        axis); the normal from the told stiffness ``K_e`` [N/m] at the apparent mass ``lambda_ref`` [kg],
        the damping held at ``lambda_ref hgo_pole / 2``; the current loop at ``current_bandwidth`` [rad/s]."""
        ones = jnp.ones(jnp.shape(pole))
        p = pole
        D_n = jnp.minimum(2.0 * zeta * jnp.sqrt(K_e * lambda_ref), 0.5 * lambda_ref * hgo_pole)
        K_pI, K_iI = current_gains(motor, current_bandwidth)
        return cls(
            robot=robot,
            motor=motor,
            k_p=3.0 * p**2,
            k_v=3.0 * p,
            k_i=p**3,
            D_n=D_n * ones,
            K_pf=K_pf * ones,
            K_if=D_n * (1.0 + K_pf) / (2.0 * lambda_ref) * ones,
            K_pI=K_pI,
            K_iI=K_iI,
            tau_force=tau_force,
            F_on=F_on,
            F_off=F_off,
            t_lost=t_lost,
        )

    def init(self, n: int) -> ForcePIState:
        return ForcePIState.zeros(self.k_p.shape[0], n, low_time=jnp.zeros(()))  # task coordinates d, joints n

    def step(self, state: ForcePIState, inputs: ControlInputs):
        s, i = state, inputs
        r = self.robot
        J = r.jacobian(i.q)
        X = r.fk(i.q)
        dXh = J @ i.dq_hat
        c, entered, _, low_time = update_mode_measured(
            s.contact, i.F_e, i.X_r, X, i.dX_r, s.low_time, self.F_on, self.F_off, self.t_lost, i.dt
        )
        offset = jnp.where(entered > 0.5, i.F_e - i.F_d, s.f_offset)
        F_ref = i.F_d + offset
        S = 1.0 - c
        ddX_r = reference_accel(i.dX_r, s.dX_prev, s.started, i.dt)
        e = task_error(r, i.X_r, X)
        de = i.dX_r - dXh
        e_f = F_ref - i.F_e
        i_force = jnp.where(entered > 0.5, 0.0, s.i_force)
        a = S * (ddX_r + self.k_v * de + self.k_p * e + s.i_pos)
        F = S * i.F_e + c * (F_ref + self.K_pf * e_f + i_force - self.D_n * dXh)
        tau = computed_torque(r, i.q, i.dq_hat, a, F, self.posture)
        I_ref = tau / self.motor.K_T
        u, i_cur = current_loop(self.motor, self.K_pI, self.K_iI, s.i_cur, I_ref, i.i_hat, i.dq_hat, i.dt)
        new = ForcePIState(
            contact=c,
            f_offset=offset * jnp.exp(-i.dt / self.tau_force),
            i_pos=s.i_pos + i.dt * S * self.k_i * e,
            i_force=i_force + i.dt * c * self.K_if * e_f,
            i_cur=i_cur,
            dX_prev=i.dX_r,
            started=jnp.ones(()),
            low_time=low_time,
        )
        return new, u, {"contact": c, "F_ref": F_ref, "I_ref": I_ref}
