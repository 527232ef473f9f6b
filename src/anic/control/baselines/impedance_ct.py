"""Cartesian impedance control by computed torque with a PI current loop (a baseline of ``anic compare``)."""

from __future__ import annotations

from typing import ClassVar

import jax.numpy as jnp

from ..._pytree import Pytree, pytree
from ..._types import Scalar, TaskVec, Vec
from ...world.motor import MotorParams
from ...world.robots.base import RobotModel, task_error
from ..blocks import ControlInputs, Controller
from ..contact_mode import WallModel
from ..redundancy import Posture
from .common import computed_torque, current_gains, current_loop, force_reference, reference_accel

#: ImpedanceCT: pole p_f [rad/s] of the contact (force) loop, a triple pole of
#: s³ + (D_c/M_d) s² + (K_e/M_d) s + K_fi K_e/M_d; it fixes M_d = K_e/(3 p_f²), D_c = 3 p_f M_d, K_fi = p_f/3.
IMPEDANCE_FORCE_POLE = 15.0


@pytree
class ImpedanceState(Pytree):
    contact: TaskVec  # 0/1 per task axis
    f_offset: TaskVec  # F_ref − F_d [N]
    i_task: TaskVec  # task-space integral term [N]: ∫K_I e dt (free) or ∫K_fi (F_ref − F_e) dt (contact)
    i_cur: Vec  # current-loop integral [V]
    dX_prev: TaskVec  # Ẋ_r at the previous sample [m/s]
    started: Scalar  # 0 before the first sample, then 1


@pytree
class ImpedanceCT(Controller):
    """Cartesian impedance control (Hogan 1985) by computed torque on the nominal model.

    Target impedance per task axis, e = X_c − X, ė = Ẋ_c − J x̂2, in free space (X_c = X_r):

        M_d ë + D_d ė + K_d e + K_I ∫e dt = F_e                                    [N]

    (the wall pushes the arm along −x, i.e. e = x_r − x grows: the arm yields with K_d),

    and, along the constrained axis in contact (x, contact mode 1), the force-tracking form of
    Seraji & Colbaugh (1997) / Jung, Hsia & Bonitz (2004): zero target stiffness, zero reference
    velocity and acceleration, driven by the force error, with the integral as the adaptive
    reference term:

        M_d ẍ + D_c ẋ = (F_ref − F_e) + K_fi ∫(F_ref − F_e) dt                      [N]

    Its steady state is F_e = F_ref exactly, whatever x_e and K_e are (K_e enters only the gain
    design); e.g. shifting the set-point to x_e + F_d/K_e instead would turn every millimetre of
    position error into K_e · 1 mm = 2 N of force error. Realised as the task acceleration

        a = Ẍ_c + M_d⁻¹ [D ė + (1 − c) K_d e + i_task + c (F_ref − F_e) − (1 − c) F_e]
        i_task' = (1 − c) K_I e + c K_fi (F_ref − F_e)       (one integral in N per axis:
                                                              bumpless at entry and exit)

    (c = contact mode, D = D_d or D_c), then τ = computed torque with F_ff = F_e (the measured
    wall force is cancelled, the target impedance re-inserts it), I_ref = τ/K_T0 and the PI
    current loop (module docstring).

    How the gains were chosen: with the wall F_e = K_e (x − x_e) the contact loop is
    s³ + (D_c/M_d) s² + (K_e/M_d) s + K_fi K_e/M_d; a triple pole at −p_f gives
    M_d = K_e/(3 p_f²), D_c = 3 p_f M_d, K_fi = p_f/3. Free space: M_d s³ + D_d s² + K_d s + K_I
    with a triple pole at −p gives D_d = 3 p M_d, K_d = 3 p² M_d, K_I = p³ M_d. Defaults
    p = Λ_free = 10 rad/s, p_f = :data:`IMPEDANCE_FORCE_POLE` = 15 rad/s, K_e = 2000 N/m:
    M_d = 2.96 kg, D_c = 133 N s/m, K_fi = 5 1/s; D_d = 88.9 N s/m, K_d = 889 N/m,
    K_I = 2960 N/(m s). (A finer search over M_d, D_c, K_fi on Case 1 gained < 10 %.)
    """

    robot: RobotModel  # nominal robot
    motor: MotorParams  # nominal motor
    wall: WallModel  # x_e for the mode rule (K_e is not used by the law)
    M_d: TaskVec  # apparent mass [kg] (d,)
    D_d: TaskVec  # damping in free space [N s/m] (d,)
    K_d: TaskVec  # stiffness in free space [N/m] (d,)
    K_I: TaskVec  # integral gain in free space [N/(m s)] (d,)
    D_c: TaskVec  # damping along a constrained axis in contact [N s/m] (d,)
    K_fi: TaskVec  # force-integral gain in contact [1/s] (d,)
    K_pI: Vec  # current loop P gain [V/A] (n,)
    K_iI: Vec  # current loop I gain [V/(A s)] (n,)
    tau_force: Scalar  # force-reference ramp [s]
    posture: Posture | None = None  # a redundant arm's null-space posture (D30); None: square

    SIGNALS: ClassVar[dict[str, tuple[str, str]]] = {"I_ref": ("A", "current reference of the inner loop, τ / K_T0")}

    @classmethod
    def design(cls, robot, motor: MotorParams, wall: WallModel, *, pole, force_pole, K_e, current_bandwidth, tau_force) -> ImpedanceCT:
        """The gains of the class docstring from the free-space triple pole ``pole`` [rad/s] (per axis),
        the contact triple pole ``force_pole`` [rad/s] for a wall of stiffness ``K_e`` [N/m], and the
        current loop at ``current_bandwidth`` [rad/s] on the nominal ``motor``."""
        ones = jnp.ones(jnp.shape(pole))
        p, pf = pole, force_pole
        M_d = K_e / (3.0 * pf**2) * ones
        K_pI, K_iI = current_gains(motor, current_bandwidth)
        return cls(
            robot=robot,
            motor=motor,
            wall=wall,
            M_d=M_d,
            D_d=3.0 * p * M_d,
            K_d=3.0 * p**2 * M_d,
            K_I=p**3 * M_d,
            D_c=3.0 * pf * M_d,
            K_fi=pf / 3.0 * ones,
            K_pI=K_pI,
            K_iI=K_iI,
            tau_force=tau_force,
        )

    def init(self, n: int) -> ImpedanceState:
        z = jnp.zeros(self.M_d.shape[0])  # task coordinates d
        return ImpedanceState(contact=z, f_offset=z, i_task=z, i_cur=jnp.zeros(n), dX_prev=z, started=jnp.zeros(()))

    def step(self, state: ImpedanceState, inputs: ControlInputs):
        s, i = state, inputs
        r = self.robot
        c, _, F_ref, offset_next = force_reference(s.contact, s.f_offset, i.F_e, i.F_d, i.X_r, self.wall, self.tau_force, i.dt)
        free = 1.0 - c
        ddX_r = reference_accel(i.dX_r, s.dX_prev, s.started, i.dt)
        X = r.fk(i.q)
        dXh = r.jacobian(i.q) @ i.dq_hat
        e = task_error(r, i.X_r, X)
        de = free * i.dX_r - dXh
        e_f = F_ref - i.F_e
        D = free * self.D_d + c * self.D_c
        a = free * ddX_r + (D * de + free * self.K_d * e + s.i_task + c * e_f - free * i.F_e) / self.M_d
        tau = computed_torque(r, i.q, i.dq_hat, a, i.F_e, self.posture)
        I_ref = tau / self.motor.K_T
        u, i_cur = current_loop(self.motor, self.K_pI, self.K_iI, s.i_cur, I_ref, i.i_hat, i.dq_hat, i.dt)
        i_task = s.i_task + i.dt * (free * self.K_I * e + c * self.K_fi * e_f)
        new = ImpedanceState(contact=c, f_offset=offset_next, i_task=i_task, i_cur=i_cur, dX_prev=i.dX_r, started=jnp.ones(()))
        return new, u, {"contact": c, "F_ref": F_ref, "I_ref": I_ref}
