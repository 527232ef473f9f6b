"""Baselines a practitioner would use instead of the ANIC: a high-gain observer and two
model-based force/position controllers with an inner PI current loop.

All three are blocks of the engine's interface (``init``/``step``, see :mod:`anic.engine`),
so the same closed loop runs them unchanged::

    ctrl, obs = impedance_ct(cfg)
    m = anic.build(cfg).replace(controller=ctrl, observer=obs, measured_current=True)

or :func:`build_baseline` (``"anic_hgo"``, ``"impedance_ct"``, ``"hybrid_pi"``).

Common parts (n joints = n task axes, X = P(q), J = J(q), all SI units)
-----------------------------------------------------------------------

*Velocity.* The controllers use the observer's x̂2 [rad/s] (Ẋ̂ = J x̂2) and, with
``measured_current=True``, the measured armature current I [A] (a current sensor, which
every motor drive has). They use the *nominal* plant (``plant.nominal.*``) only.

*Computed torque* on the nominal model, for a commanded task acceleration a [m/s²] and a
task force F_ff [N] fed forward:

    τ = M0(q) J⁻¹ (a − J̇(q, x̂2) x̂2) + C0(q, x̂2) x̂2 + G0(q) + Jᵀ F_ff        [N m]

*Inner PI current loop* (per motor), I_ref = τ / K_T0 [A], e_I = I_ref − I (I measured):

    u = R0 I_ref + K_B0 x̂2 + K_pI e_I + K_iI ∫ e_I dt                         [V]

With the nominal motor, L İ = u − R I − K_B q̇ gives L ë_I + (R0 + K_pI) ė_I + K_iI e_I = 0
for a constant I_ref: a critically damped pair at −ω_I for K_pI = 2 ω_I L0 − R0,
K_iI = ω_I² L0. ω_I = :data:`CURRENT_BANDWIDTH` = 300 rad/s: 5× the observer poles and 20–30×
the outer loops, and ω_I dt = 0.3 keeps the sampled loop well damped at dt = 1 ms (the
deadbeat limit of the sampled proportional loop is K_pI ≈ 27 V/A; we use 13.4 V/A). The
integral removes the offsets from the R, K_B mismatch, u_e and the velocity-estimate error.

*Contact mode* and *force reference* are the ANIC's (same latched rule,
:func:`anic.world.contact.update_mode`; F_ref = F_d + (F_e − F_d)|entry e^{−(t − t_entry)/τ_F} with
τ_F = ``controller.tau_force``), so the comparison differs only in the control law.

*Reference acceleration.* The engine supplies X_r and Ẋ_r; Ẍ_r is their backward difference
(Ẋ_r(t_k) − Ẋ_r(t_(k−1)))/dt, 0 at the first sample (Ẋ_r is smooth, so this is exact to O(dt)).

How the gains were chosen
-------------------------

Outer loops (both controllers, free axes): a PID on the computed-torque double integrator,
s³ + k_v s² + k_p s + k_i = (s + p)³, with p = ``controller.Lambda_free`` (10 rad/s, the
pole of the ANIC's sliding variable r = ė + Λ e, so both schemes ask for the same tracking
bandwidth). The integral term is needed: the nominal model misses gravity (m 10–20 % off),
K_T (5 %), friction (3 N m s/rad, 1 N m) and τ_d (2 N m), i.e. task accelerations of a few
m/s², which a PD at p = 10 rad/s would leave as 10–50 mm of error.

Contact loops are placed the same way, on the wall model F_e = K_e (x − x_e) with the
scenario's K_e, at a triple pole −p_f (see each class). p_f is limited by the HGO: its
velocity estimate lags q̇ by 2 atan(ω/60) (≈ 28° at 15 rad/s), and while the arm slides
along the wall the lag x̃2 ≈ (2/60 s) q̈ is a task-velocity bias of ~0.01 m/s that the contact
damping turns into a force error. On Case 1 (10 s, HGO at −60) the RMS force error is
near p_f = 15 rad/s (ImpedanceCT: 2.2 / 1.3 / 1.0 / 1.2 N at p_f = 12 / 15 / 18 / 20 with
peaks of 4.5 / 3.2 / 3.7 / 4.4 N; HybridPI: 1.9 / 1.2 / 1.8 / 3.4 N) and at p_f = 25 rad/s
both lose contact (21 N and 51 N RMS); with the true q̇ the same controllers reach 0.2–0.3 N
at p_f = 30 rad/s. We take p_f = 15 for both, well inside the edge.

The HGO's double pole at −60 rad/s has the same first injection gain as the NAO's triple pole
at −40 rad/s (g1 = 120 1/s) and a smaller second one (3600 against 4800 1/s²), so it is not
more noise-sensitive than the NAO; the comparison of observers is fair at dt = 1 ms.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp

from .._pytree import pytree
from ..world.contact import Wall, update_mode
from ..scenario.build import _arr, _motor, _robot, _wall, build
from ..world.motor import MotorParams
from ..world.robots.base import inv, task_error

# --- module-level default gains (documented; see the module docstring) -------------------

#: HGO time-scale ε [s]: error poles at the roots of s² + (a1/ε) s + a2/ε², i.e. a double pole at −1/ε = −60 rad/s.
HGO_EPS = 1.0 / 60.0
#: HGO coefficient a1 [-] (s² + a1 s + a2 = (s + 1)² in the ε-scaled time).
HGO_A1 = 2.0
#: HGO coefficient a2 [-].
HGO_A2 = 1.0

#: Inner current-loop bandwidth ω_I [rad/s] (critically damped pair; K_pI = 2 ω_I L0 − R0, K_iI = ω_I² L0).
CURRENT_BANDWIDTH = 300.0

#: ImpedanceCT: pole p_f [rad/s] of the contact (force) loop, a triple pole of
#: s³ + (D_c/M_d) s² + (K_e/M_d) s + K_fi K_e/M_d; it fixes M_d = K_e/(3 p_f²), D_c = 3 p_f M_d, K_fi = p_f/3.
IMPEDANCE_FORCE_POLE = 15.0

#: HybridPI: triple pole p_f [rad/s] of the force loop at the apparent mass HYBRID_LAMBDA_REF; sets K_pf, K_vf, K_if.
HYBRID_FORCE_POLE = 15.0
#: HybridPI: apparent mass [kg] along x used for the force-gain design (Λ0_xx = 1.1–2.1 kg along the wall in Case 1).
HYBRID_LAMBDA_REF = 1.6


# --- small helpers -----------------------------------------------------------------------------

def current_gains(motor: MotorParams, bandwidth: float = CURRENT_BANDWIDTH):
    """(K_pI [V/A], K_iI [V/(A s)]) placing the nominal current loop at a double pole −bandwidth."""
    return 2.0 * bandwidth * motor.L - motor.R, bandwidth**2 * motor.L


def computed_torque(robot, q, dq_hat, a, F_ff):
    """τ = M0 J⁻¹(a − J̇ x̂2) + C0 x̂2 + G0 + Jᵀ F_ff [N m] on the nominal model."""
    J = robot.jacobian(q)
    v = inv(J) @ (a - robot.jacobian_dot(q, dq_hat) @ dq_hat)
    return robot.mass(q) @ v + robot.coriolis(q, dq_hat) @ dq_hat + robot.gravity(q) + J.T @ F_ff


def current_loop(motor: MotorParams, K_p, K_i, integ, I_ref, I, dq_hat, dt):
    """PI current loop with feedforward: returns ``(u [V], new integral [V])``.

    u = R0 I_ref + K_B0 x̂2 + K_pI (I_ref − I) + ∫K_iI (I_ref − I) dt (integral by explicit Euler)."""
    e = I_ref - I
    u = motor.R * I_ref + motor.K_B * dq_hat + K_p * e + integ
    return u, integ + dt * K_i * e


def _reference_accel(dX_r, dX_prev, started, dt):
    return jnp.where(started > 0.5, (dX_r - dX_prev) / dt, 0.0)


def _force_reference(s_contact, s_offset, F_e, F_d, X_r, wall, tau_force, dt):
    """Mode and force reference as the ANIC's: ``(contact, entered, F_ref, next offset)``."""
    contact, entered = update_mode(s_contact, F_e, X_r, wall)
    offset = jnp.where(entered > 0.5, F_e - F_d, s_offset)
    return contact, entered, F_d + offset, offset * jnp.exp(-dt / tau_force)


def _out(n, *, z1, z2, alpha, contact, F_ref, E_star):
    z = jnp.zeros(n)
    return dict(z1=z1, z2=z2, alpha=alpha, contact=contact, F_ref=F_ref, E_star=E_star,
                nn1=z, nn2=z, phi_alpha=z, u_c1=z, u_c2=z)


# --- 1. high-gain observer ---------------------------------------------------------------------

@pytree
class HGOState:
    x1: object  # x̂1 [rad]
    x2: object  # x̂2 [rad/s]
    x3: object  # x̂3 [A], open-loop nominal current model
    W: object  # (n_nodes, 3n) zeros: there is no network; kept because the engine records W


@pytree
class HighGainObserver:
    """Linear high-gain observer (Khalil) for q̇, plus an open-loop current model.

    Per joint, with ỹ = q − x̂1 (q measured) and u the applied voltage:

        x̂1' = x̂2 + (a1/ε) ỹ                         [rad/s]
        x̂2' = (a2/ε²) ỹ                              [rad/s²]
        L0 x̂3' = u − R0 x̂3 − K_B0 x̂2                 [V]   (nominal armature, open loop)

    The estimation error obeys x̃1'' + (a1/ε) x̃1' + (a2/ε²) x̃1 = q̈, so x̃ → 0 for constant
    velocity and x̃2 → a1 ε q̈ / a2 (= 0.033 s · q̈ with the defaults) for constant acceleration;
    no model enters the velocity channel, so unlike the NAO it has no model bias, only lag.
    x̂3 is only as good as the nominal R0, K_B0 (and ignores u_e): the baselines use a current
    sensor instead (``measured_current=True``); the ANIC+HGO pairing uses x̂3.

    Gains: a1 = 2, a2 = 1, ε = 1/60 s, i.e. a double pole at −60 rad/s with the NAO's first
    injection gain g1 = a1/ε = 120 1/s (module docstring). Explicit Euler at dt: the sampled
    error poles are the double root z = 1 − dt/ε = 0.94 (e^{−0.062}; the exact one is
    e^{−0.060}). The current model's pole −R0/L0 = −64 rad/s is sampled at 1 − 0.064.
    ``step`` returns zeros(3n) as the "network output".
    """

    robot: object  # nominal robot (only for the engine's X̂ = P0(x̂1) record)
    motor: MotorParams  # nominal motor parameters
    a1: object
    a2: object
    eps: object

    def init(self, q0, n_nodes: int) -> HGOState:
        """x̂1(0) = q(0) (measured), x̂2(0) = 0 rad/s, x̂3(0) = 0 A, as the NAO (D11)."""
        n = q0.shape[0]
        z = jnp.zeros(n)
        return HGOState(q0, z, z, jnp.zeros((n_nodes, 3 * n)))

    def step(self, s: HGOState, q, u, F_e, dt):
        m = self.motor
        y = q - s.x1
        d1 = s.x2 + (self.a1 / self.eps) * y
        d2 = (self.a2 / self.eps**2) * y
        d3 = (u - m.R * s.x3 - m.K_B * s.x2) / m.L
        new = HGOState(s.x1 + dt * d1, s.x2 + dt * d2, s.x3 + dt * d3, s.W)
        return new, jnp.zeros(3 * q.shape[0])


def hgo(cfg: dict[str, Any], *, eps: float | None = None, a1: float = HGO_A1, a2: float = HGO_A2) -> HighGainObserver:
    """The high-gain observer with the scenario's nominal plant (``plant.nominal.*``); ``eps`` [s]
    defaults to 1 / ``baselines.hgo_pole`` (60 rad/s: :data:`HGO_EPS`)."""
    eps = 1.0 / cfg["baselines.hgo_pole"] if eps is None else eps
    return HighGainObserver(robot=_robot(cfg), motor=_motor(cfg), a1=_arr(a1), a2=_arr(a2), eps=_arr(eps))


def free_pole(cfg: dict[str, Any], pole=None):
    """The free-space pole [rad/s] per axis: ``pole``, else ``baselines.pole``, else ``controller.Lambda_free``."""
    if pole is None:
        pole = cfg["baselines.pole"] or cfg["controller.Lambda_free"]
    return _arr(pole) * jnp.ones(len(cfg["initial.q"]))


# --- 2. impedance control with computed torque ---------------------------------------------------

@pytree
class ImpedanceState:
    W1: object  # (n_nodes, n) zeros (no network; the engine records W1, W2)
    W2: object
    contact: object  # 0/1 per task axis
    f_offset: object  # F_ref − F_d [N]
    i_task: object  # task-space integral term [N]: ∫K_I e dt (free) or ∫K_fi (F_ref − F_e) dt (contact)
    i_cur: object  # current-loop integral [V]
    dX_prev: object  # Ẋ_r at the previous sample [m/s]
    started: object  # 0 before the first sample, then 1


@pytree
class ImpedanceCT:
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

    robot: object  # nominal robot
    motor: MotorParams  # nominal motor
    wall: Wall  # x_e for the mode rule (K_e is not used by the law)
    M_d: object  # apparent mass [kg] (n,)
    D_d: object  # damping in free space [N s/m] (n,)
    K_d: object  # stiffness in free space [N/m] (n,)
    K_I: object  # integral gain in free space [N/(m s)] (n,)
    D_c: object  # damping along a constrained axis in contact [N s/m] (n,)
    K_fi: object  # force-integral gain in contact [1/s] (n,)
    K_pI: object  # current loop P gain [V/A] (n,)
    K_iI: object  # current loop I gain [V/(A s)] (n,)
    tau_force: float  # force-reference ramp [s]

    def init(self, n: int, n_nodes: int) -> ImpedanceState:
        z = jnp.zeros(n)
        return ImpedanceState(jnp.zeros((n_nodes, n)), jnp.zeros((n_nodes, n)), z, z, z, z, z, jnp.zeros(()))

    def step(self, s: ImpedanceState, X_r, dX_r, F_d, q, x2h, x3h, F_e, dt):
        r = self.robot
        n = q.shape[0]
        c, _, F_ref, offset_next = _force_reference(s.contact, s.f_offset, F_e, F_d, X_r, self.wall, self.tau_force, dt)
        free = 1.0 - c
        ddX_r = _reference_accel(dX_r, s.dX_prev, s.started, dt)
        X = r.fk(q)
        dXh = r.jacobian(q) @ x2h
        e = task_error(self.robot, X_r, X)
        de = free * dX_r - dXh
        e_f = F_ref - F_e
        D = free * self.D_d + c * self.D_c
        a = free * ddX_r + (D * de + free * self.K_d * e + s.i_task + c * e_f - free * F_e) / self.M_d
        tau = computed_torque(r, q, x2h, a, F_e)
        I_ref = tau / self.motor.K_T
        u, i_cur = current_loop(self.motor, self.K_pI, self.K_iI, s.i_cur, I_ref, x3h, x2h, dt)
        i_task = s.i_task + dt * (free * self.K_I * e + c * self.K_fi * e_f)
        new = ImpedanceState(s.W1, s.W2, c, offset_next, i_task, i_cur, dX_r, jnp.ones(()))
        out = _out(n, z1=de, z2=x3h - I_ref, alpha=I_ref, contact=c, F_ref=F_ref, E_star=jnp.where(c > 0.5, e_f, e))
        return new, u, out


def impedance_ct(cfg: dict[str, Any], *, pole=None, force_pole: float | None = None,
                 current_bandwidth: float | None = None):
    """``(ImpedanceCT, HighGainObserver)`` for a resolved scenario.

    ``pole`` [rad/s] (free-space triple pole, per axis; default ``baselines.pole``, whose 0 means
    ``controller.Lambda_free``), ``force_pole`` [rad/s] (contact triple pole; default
    ``baselines.force_pole``, 15 = :data:`IMPEDANCE_FORCE_POLE`) and the scenario's
    ``environment.K_e`` set the impedance (class docstring); the nominal motor and
    ``current_bandwidth`` (default ``baselines.current_bandwidth``) the current loop."""
    motor = _motor(cfg)
    ones = jnp.ones(len(cfg["initial.q"]))
    p = free_pole(cfg, pole)
    pf = _arr(cfg["baselines.force_pole"] if force_pole is None else force_pole)
    current_bandwidth = cfg["baselines.current_bandwidth"] if current_bandwidth is None else current_bandwidth
    K_e = _arr(cfg["environment.K_e"])
    M_d = K_e / (3.0 * pf**2) * ones
    K_pI, K_iI = current_gains(motor, current_bandwidth)
    ctrl = ImpedanceCT(
        robot=_robot(cfg), motor=motor, wall=_wall(cfg), M_d=M_d,
        D_d=3.0 * p * M_d, K_d=3.0 * p**2 * M_d, K_I=p**3 * M_d,
        D_c=3.0 * pf * M_d, K_fi=pf / 3.0 * ones,
        K_pI=K_pI, K_iI=K_iI, tau_force=_arr(cfg["controller.tau_force"]),
    )
    return ctrl, hgo(cfg)


# --- 3. hybrid position/force control ---------------------------------------------------------

@pytree
class HybridState:
    W1: object  # (n_nodes, n) zeros
    W2: object
    contact: object  # 0/1 per task axis
    f_offset: object  # F_ref − F_d [N]
    i_pos: object  # position integral term [m/s²]
    i_force: object  # force integral term [N]
    i_cur: object  # current-loop integral [V]
    dX_prev: object  # Ẋ_r at the previous sample [m/s]
    started: object


@pytree
class HybridPI:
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

    robot: object
    motor: MotorParams
    wall: Wall
    k_p: object  # [1/s²] (n,)
    k_v: object  # [1/s] (n,)
    k_i: object  # [1/s³] (n,)
    K_pf: object  # [N/N] (n,)
    K_if: object  # [1/s] (n,)
    K_vf: object  # [1/s] (n,)
    K_pI: object  # [V/A]
    K_iI: object  # [V/(A s)]
    tau_force: float

    def init(self, n: int, n_nodes: int) -> HybridState:
        z = jnp.zeros(n)
        return HybridState(jnp.zeros((n_nodes, n)), jnp.zeros((n_nodes, n)), z, z, z, z, z, z, jnp.zeros(()))

    def step(self, s: HybridState, X_r, dX_r, F_d, q, x2h, x3h, F_e, dt):
        r = self.robot
        n = q.shape[0]
        c, entered, F_ref, offset_next = _force_reference(s.contact, s.f_offset, F_e, F_d, X_r, self.wall, self.tau_force, dt)
        left = s.contact * (1.0 - c)
        S = 1.0 - c
        J = r.jacobian(q)
        Jinv = inv(J)
        Lam = jnp.diag(Jinv.T @ r.mass(q) @ Jinv)
        i_force = jnp.where(entered > 0.5, Lam * s.i_pos, s.i_force)
        i_pos = jnp.where(left > 0.5, s.i_force / Lam, s.i_pos)
        ddX_r = _reference_accel(dX_r, s.dX_prev, s.started, dt)
        X = r.fk(q)
        dXh = J @ x2h
        e = task_error(self.robot, X_r, X)
        de = dX_r - dXh
        e_f = F_ref - F_e
        a_p = ddX_r + self.k_v * de + self.k_p * e + i_pos
        F_cmd = F_ref + self.K_pf * e_f + i_force
        a = S * a_p - c * self.K_vf * dXh
        tau = computed_torque(r, q, x2h, a, S * F_e + c * F_cmd)
        I_ref = tau / self.motor.K_T
        u, i_cur = current_loop(self.motor, self.K_pI, self.K_iI, s.i_cur, I_ref, x3h, x2h, dt)
        new = HybridState(s.W1, s.W2, c, offset_next, i_pos + dt * S * self.k_i * e,
                          i_force + dt * c * self.K_if * e_f, i_cur, dX_r, jnp.ones(()))
        out = _out(n, z1=S * de - c * dXh, z2=x3h - I_ref, alpha=I_ref, contact=c, F_ref=F_ref,
                   E_star=jnp.where(c > 0.5, e_f, e))
        return new, u, out


def hybrid_pi(cfg: dict[str, Any], *, pole=None, force_pole: float | None = None,
              lambda_ref: float | None = None, current_bandwidth: float | None = None):
    """``(HybridPI, HighGainObserver)`` for a resolved scenario (gains: class docstring).

    ``pole`` [rad/s]: free-axis triple pole (default ``baselines.pole``, 0 = ``controller.Lambda_free``);
    ``force_pole`` [rad/s]: force-loop triple pole (default ``baselines.force_pole``, 15 =
    :data:`HYBRID_FORCE_POLE`) for the apparent mass ``lambda_ref`` [kg] (default
    ``baselines.lambda_ref``, 1.6 = :data:`HYBRID_LAMBDA_REF`) against the scenario's
    ``environment.K_e``, which fixes K_pf = 3 p_f² Λ_ref/K_e − 1, K_vf = 3 p_f and
    K_if = p_f³ Λ_ref/K_e."""
    motor = _motor(cfg)
    ones = jnp.ones(len(cfg["initial.q"]))
    p = free_pole(cfg, pole)
    lambda_ref = cfg["baselines.lambda_ref"] if lambda_ref is None else lambda_ref
    current_bandwidth = cfg["baselines.current_bandwidth"] if current_bandwidth is None else current_bandwidth
    w2 = _arr(cfg["environment.K_e"]) / _arr(lambda_ref)
    pf = _arr(cfg["baselines.force_pole"] if force_pole is None else force_pole)
    K_pI, K_iI = current_gains(motor, current_bandwidth)
    ctrl = HybridPI(
        robot=_robot(cfg), motor=motor, wall=_wall(cfg),
        k_p=3.0 * p**2, k_v=3.0 * p, k_i=p**3,
        K_pf=(3.0 * pf**2 / w2 - 1.0) * ones, K_if=pf**3 / w2 * ones, K_vf=3.0 * pf * ones,
        K_pI=K_pI, K_iI=K_iI, tau_force=_arr(cfg["controller.tau_force"]),
    )
    return ctrl, hgo(cfg)


# --- convenience -----------------------------------------------------------------------------

#: Names accepted by :func:`build_baseline`.
BASELINES = ("anic_hgo", "impedance_ct", "hybrid_pi")


def build_baseline(cfg: dict[str, Any], name: str):
    """An :class:`anic.engine.Model` for a baseline: ``anic_hgo`` (the ANIC fed by the HGO's x̂2
    and x̂3), ``impedance_ct`` or ``hybrid_pi`` (HGO velocity, measured current).

    Note: with the paper's gains ``anic_hgo`` leaves the bounded region at t ≈ 0.8 s on Case 1
    (with or without a current sensor): K_c1 = 500 N s/m asks for a velocity loop of hundreds of
    rad/s, which the model-free HGO's lagging estimate cannot close; it runs with
    ``controller.K_c1 = [10, 10]`` (tests/test_baselines.py)."""
    m = build({**cfg, "controller.kind": "anic"})
    if name == "anic_hgo":
        return m.replace(observer=hgo(cfg))
    if name == "impedance_ct":
        c, o = impedance_ct(cfg)
    elif name == "hybrid_pi":
        c, o = hybrid_pi(cfg)
    else:
        raise ValueError(f"unknown baseline {name!r}; expected one of {', '.join(BASELINES)}")
    return m.replace(controller=c, observer=o, measured_current=True)
