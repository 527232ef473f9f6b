"""Adaptive neural impedance controller (ANIC), Eqs. (41)-(71), as printed and corrected.

Per sample, from the measured q [rad] and F_e [N], the observer's x̂2 [rad/s] and x̂3 [A],
and the reference X_r [m], Ẋ_r [m/s], F_d [N]:

    E = X_r - X,  Ė̂ = Ẋ_r - J x̂2                                          (41), (44)
    E*_i = e_i - e_off,i (free) or e_fi = F_ref,i - F_e,i (contact)       (43)
    ẑ1 = r̂ = Ė̂ + Λ E*                                                     (44)
    α = K_T^-1 J^T [K_c1 ẑ1 + Ŵ1^T φ1(χ̂1) + F_e + u_c1],  u_c1 = ρ1 ẑ1/‖ẑ1‖   (50), (55)
    ẑ2 = x̂3 - α
    u = c(ẑ1) - K_c2 ẑ2 + Ŵ2^T φ2(χ̂2) + u_c2,           u_c2 = -ρ2 ẑ2/‖ẑ2‖  (64), (70)
    Ŵ1' = k_W1 [φ1 ẑ1^T - δ1 Ŵ1]                                          (56)
    Ŵ2' = ± k_W2 [φ2 ẑ2^T ∓ δ2 Ŵ2]                                        (71)

with χ̂1 = (X, J x̂2, E*), χ̂2 = (q, x̂2, X, J x̂2, E*, φ_α) (Table 1) and
φ_α = K_T^-1 J^T d/dt(K_c1 ẑ1 + Ŵ1^T φ1 + F_e) (Eq. 62) from a filtered finite difference.

As printed: c(ẑ1) = J^-T ẑ1, Ŵ2' = +k_W2[φ2 ẑ2^T - δ2 Ŵ2], pure sign robust terms, Ẋ_r kept
in contact and E*_x jumping to F_d - F_e at contact entry. The corrections (each a static
flag, docs/paper-deviations.md): c(ẑ1) = K_T J^-1 ẑ1 (D5), Ŵ2' = -k_W2[φ2 ẑ2^T + δ2 Ŵ2]
(D4), boundary-layer robust terms with ε = ρ/(gain inside the layer) (D8), Ẋ_r = 0 along
constrained axes in contact, and a force
reference F_ref = F_d + (F_e - F_d)|_entry e^{-(t - t_entry)/τ_F}, and bumpless switches (D24): at
an entry the reference velocity along the axis fades out, Ẋ_ref = b Ẋ_r, at an exit it fades in,
Ẋ_ref = (1 - b) Ẋ_r, with b = e^{-(t - t_switch)/τ_s}, and the position error at the exit fades out
of E*, e_off = (X_r - X)|_exit b (τ_s = ``controller.tau_switch``). As printed: e_off = 0, Ẋ_ref
jumps. D25 (``fixes.stiffness_adaptation``), along the constrained axis in contact:

    K̂_e = (⟨F_e p⟩ + w0 K_e,nom) / (⟨p²⟩ + w0),  p = x - x_e           (running means, τ_K)
    ẑ1,x = Ẋ_ref,x - (Jx̂2 + c)_x + Λ_x min(1, K_e,nom/K̂_e) (e_f + k_I ∫e_f)
    c' = ((x_k - x_(k-1))/dt - Jx̂2 - c) / τ_v

and the mode follows the arm (:func:`anic.control.contact_mode.update_mode` with X, Ẋ_r, F_d). All adaptive
laws are integrated with explicit Euler at the control period.
"""

from __future__ import annotations

from typing import ClassVar

import jax
import jax.numpy as jnp

from .._pytree import Pytree, pytree, static
from .._types import Scalar, TaskVec, Vec, Weights
from ..world.robots.base import RobotModel, inv, matvec, norm, rmatvec, task_error
from .blocks import ControlInputs, Controller
from .contact_mode import WallModel, constrained_axes, update_mode, update_mode_measured
from .rbf import RBF, features, output
from .redundancy import Posture


@pytree
class ANIC(Controller):
    """The adaptive neural impedance controller (module docstring) as a controller block of the engine."""

    robot: RobotModel  # nominal robot model
    K_T: Vec  # nominal torque constants (n,) [N m/A]
    Lambda_free: TaskVec  # [1/s]
    Lambda_contact: TaskVec  # [m/(N s)] on the normal, [1/s] along the wall
    K_c1: TaskVec  # [N s/m]
    K_c2: Vec  # [V/A]
    rho_c1: Scalar  # [N]
    rho_c2: Scalar  # [V]
    eps1: Scalar  # [m/s]
    eps2: Scalar  # [A]
    k_W1: Scalar
    k_W2: Scalar
    delta_W1: Scalar
    delta_W2: Scalar
    tau_force: Scalar  # [s]
    tau_phi: Scalar  # [s]
    tau_switch: Scalar  # [s]
    tau_stiffness: Scalar  # [s]
    force_integral: Scalar  # [1/s]
    tau_velocity: Scalar  # [s]
    net1: RBF
    net2: RBF
    wall: WallModel  # what the controller is told of the wall: its nominal position x_e and stiffness K_e (never the actual ones)
    # --- the normal force loop of fixes.robust_force_loop (D28, module docstring) ---------------------------------
    force_gain: Scalar = 1.8  # G: the proportional force gain; P_f = G - c is the net gain of the force error in α [N/N]
    force_feedthrough: Scalar = 1.0  # c: share of the measured F_e fed forward in α along the normal (1 - c: of F_ref) [-]
    damping_ratio: Scalar = 0.45  # ζ_c of the arm-on-wall mode, which schedules K_n (D28b); 0: K_n = K_contact [-]
    damping_credit: Scalar = 0.5  # β: share of the wall's own estimated damping credited against K_n [-]
    K_contact: Scalar = 10.0  # lower bound of K_n (the fixed K_n if ζ_c = 0) [N s/m]
    integral_ratio: Scalar = 0.3  # κ: share of the force integral's Routh bound (D28c); 0: k_f = contact_integral [-]
    contact_integral: Scalar = 10.0  # k_f when κ = 0 [1/s]
    force_rate_ff: Scalar = 1.0  # share of the wall's admittance velocity Ḟ_d / K̂_e fed forward in ẑ1,n [-]
    tau_force_ramp: Scalar = 0.1  # decay time of the force-reference offset after an entry (D7's τ_F under D28) [s]
    push_following: Scalar = 1.0  # share of ĝ (push feedthrough) raising K_n's floor to K_contact (1 + P_f ĝ)/(1 − ĝ) (D28g) [-]
    force_taps: Scalar = 3.0  # the normal loop reads the binomial mean of the latest 1, 2, 3 forces: from 2 none at Nyquist (D28f)
    # --- the mode rule of fixes.force_mode_rule (D29) --------------------------------------------------------------
    F_on: Scalar = 5.0  # enter contact at a measured normal force >= F_on [N]
    F_off: Scalar = 1.0  # the force is lost below F_off [N] ...
    t_lost: Scalar = 0.1  # ... for this long [s]
    v_search: Scalar = 0.05  # speed of the guarded approach while the force is lost, and of the cap after a loss [m/s]
    posture: Posture | None = None  # a redundant arm's (n > d) null-space posture and J⁺ damping (D30); None: square
    w2_sign: bool = static(default=True)
    coupling_term: bool = static(default=True)
    ref_velocity_contact: bool = static(default=True)
    force_ramp: bool = static(default=True)
    boundary_layer: bool = static(default=True)
    bumpless_switch: bool = static(default=True)
    stiffness_adaptation: bool = static(default=True)
    robust_force_loop: bool = static(default=True)
    force_mode_rule: bool = static(default=True)
    learn: bool = static(default=True)
    robust: bool = static(default=True)

    SIGNALS: ClassVar[dict[str, tuple[str, str]]] = {
        "z1": ("m/s", "ẑ1 = r̂, filtered tracking error (Eq. 44)"),
        "z2": ("A", "ẑ2 = x̂3 - α (Eq. 46)"),
        "alpha": ("A", "virtual control α (Eq. 50)"),
        "nn1": ("N", "controller network 1 output Ŵ1^T φ1"),
        "nn2": ("V", "controller network 2 output Ŵ2^T φ2"),
        "phi_alpha": ("A/s", "φ_α (Eq. 62)"),
    }
    TASK_SIGNALS: ClassVar[frozenset[str]] = frozenset({"z1", "nn1"})

    def init(self, n: int) -> ControllerState:
        return init(self, n)

    def step(self, state: ControllerState, inputs: ControlInputs):
        """One sample (:func:`step`): ``(new state, u [V], outputs)``."""
        i = inputs
        return step(self, state, i.X_r, i.dX_r, i.F_d, i.q, i.dq_hat, i.i_hat, i.F_e, i.dt)

    def weights(self, state: ControllerState) -> dict:
        return {"W1": state.W1, "W2": state.W2}


@pytree
class ControllerState(Pytree):
    W1: Weights  # (N, d)
    W2: Weights  # (N, n)
    contact: TaskVec  # 0/1 per task axis
    f_offset: TaskVec  # F_ref - F_d [N]
    s_prev: TaskVec  # K_c1 ẑ1 + Ŵ1^T φ1 + F_e at the previous sample
    ds: TaskVec  # its filtered time derivative
    started: Scalar  # 0 before the first sample, then 1
    x_offset: TaskVec  # the position error at the latest exit, fading [m] (fixes.bumpless_switch)
    blend: TaskVec  # share of the left mode's reference velocity, 1 at a switch, fading (fixes.bumpless_switch)
    k_num: TaskVec  # running mean of F_e pen (N m) while pressing (fixes.stiffness_adaptation)
    k_den: TaskVec  # running mean of pen^2 (m^2)
    f_int: TaskVec  # integral of the force error since the latest entry (N s)
    X_prev: TaskVec  # the measured task position at the previous sample [m]
    v_corr: TaskVec  # low-passed (finite-difference velocity - Jx̂2) along constrained axes in contact [m/s]
    low_time: Scalar  # how long the normal force has been below F_off (fixes.force_mode_rule) [s]
    x_cap: Scalar  # cap on the normal reference after a lost contact, NO_CAP when none (fixes.force_mode_rule) [m]
    x_s: Scalar  # the touch point: normal position at the latest sample with F_e < F_off (fixes.robust_force_loop) [m]
    F_s: Scalar  # the normal force measured there [N]
    F_d_prev: Scalar  # the normal F_d at the previous sample [N]
    wall_stats: Vec  # running means <Δx²>, <Δx v>, <v²>, <Δx ΔF>, <v ΔF> along the normal (fixes.robust_force_loop)
    F_prev: Vec  # (2,) the measured normal F_e one and two samples back [N] (fixes.robust_force_loop, D28f)
    push_stats: Vec  # running means <δF δP>, <δP²>, the previous push P, <δF>, <δP> (δ: sample-to-sample; δP one sample earlier) (D28g)


#: x_cap when no cap is active (a finite sentinel: the engine treats a non-finite state as divergence) [m]
NO_CAP = 1.0e30

#: the touch-point stiffness estimate is held above this share of K_e,nom (D28a: a damped wall the arm
#: leaves pushes less than at the touch point, and the fit would go to 0 or below) [-]
K_HAT_FLOOR = 0.05

#: the penetration from the touch point is floored at this (an encoder step at the tip) in the fit (D28a) [m]
PEN_MIN = 1.0e-4

#: prior weight of B = 0 in the wall's fit, as a squared velocity (1 mm/s) [m²/s²] (D28a)
B_PRIOR = 1.0e-6


def init(p: ANIC, n: int) -> ControllerState:
    """The state at the first sample: weights 0 (Table 1), free-space mode, no history."""
    nodes = p.net1.centers.shape[0]
    d = p.Lambda_free.shape[0]  # task coordinates (= n but on a redundant arm)
    z = jnp.zeros(d)
    s0 = jnp.zeros(())
    return ControllerState(
        jnp.zeros((nodes, d)),
        jnp.zeros((nodes, n)),
        z,
        z,
        z,
        z,
        s0,
        z,
        z,
        z,
        z,
        z,
        z,
        z,
        s0,
        jnp.full((), NO_CAP),
        s0,
        s0,
        s0,
        jnp.zeros(5),
        jnp.zeros(2),
        jnp.zeros(5),
    )


#: prior weight of the nominal stiffness in the estimate, as a squared penetration [m^2]
K_PRIOR = 1e-10


def one_kernel(*arrays):
    """The arrays (of one shape), computed together: stacked behind an optimisation barrier, XLA:CPU
    evaluates them in one kernel, once, where it would otherwise give each its own kernel or recompute
    them inside every consumer (a layout choice, the values are the same; on CPU the loop's cost is its
    number and size of kernels, docs/performance.md)."""
    v = jax.lax.optimization_barrier(jnp.stack(arrays))
    return tuple(v[i] for i in range(len(arrays)))


def stiffness_estimate(p: ANIC, s: ControllerState):
    """K̂_e = (mean(F_e pen) + w0 K_e,nom) / (mean(pen^2) + w0), per task axis [N/m]."""
    return (s.k_num + K_PRIOR * p.wall.K_e) / (s.k_den + K_PRIOR)


def robust_term(rho, z, eps, boundary_layer: bool):
    """ρ z/‖z‖ (Eqs. 55, 70; 0 at z = 0) or, with a boundary layer, ρ z/max(‖z‖, ε)."""
    nz = norm(z)
    if boundary_layer:
        return rho * z / jnp.maximum(nz, eps)
    return jnp.where(nz > 0, rho * z / jnp.where(nz > 0, nz, 1.0), 0.0)


def step(p: ANIC, s: ControllerState, X_r, dX_r, F_d, q, x2h, x3h, F_e, dt):
    """One control sample: returns ``(new_state, u [V], outputs)``."""
    r = p.robot
    X, J = jax.lax.optimization_barrier((r.fk(q), r.jacobian(q)))  # computed once, not in each consumer (one_kernel)
    M0 = None if p.posture is None else r.mass(q)
    Jinv = inv(J) if p.posture is None else p.posture.inverse(J, M0)  # J⁻¹, or a redundant arm's J̄ (D30)
    dXh = matvec(J, x2h)

    low_time, x_cap = s.low_time, s.x_cap
    if p.force_mode_rule:  # D29: the mode from the measured force; after a loss the normal reference is capped
        X_r, dX_r, x_cap = _capped_reference(p, s, X_r, dX_r, dt)
        contact, entered, lost, low_time = update_mode_measured(s.contact, F_e, X_r, X, dX_r, s.low_time, p.F_on, p.F_off, p.t_lost, dt)
        # a loss caps the normal reference where the arm is, from this sample on (the exit error is ~0)
        capped = (lost > 0.5) & (X_r >= X)  # lost is 1 only on the normal
        x_cap = jnp.where(lost[0] > 0.5, X[0], x_cap)
        X_r = jnp.where(capped, X, X_r)
        dX_r = jnp.where(capped, p.v_search, dX_r)
        X_r, dX_r, contact, entered = one_kernel(X_r, dX_r, contact, entered)
    elif p.stiffness_adaptation:
        contact, entered = update_mode(s.contact, F_e, X_r, p.wall, X, dX_r, F_d)
    else:
        contact, entered = update_mode(s.contact, F_e, X_r, p.wall)
    if p.robust_force_loop:  # D28: the wall from its touch point, not from x_e
        K_w, B_w = wall_estimate(p, s)
        K_hat, scale = jnp.full_like(F_d, K_w), jnp.ones_like(F_d)
    elif p.stiffness_adaptation:
        K_hat = stiffness_estimate(p, s)
        scale = jnp.minimum(p.wall.K_e / K_hat, 1.0)  # only ever lowered: a softer wall keeps Λ_x
    else:
        K_hat = jnp.full_like(F_d, p.wall.K_e)
        scale = jnp.ones_like(F_d)
    if p.force_ramp:
        offset = jnp.where(entered > 0.5, F_e - F_d, s.f_offset)
    else:
        offset = jnp.zeros_like(F_d)
    F_ref = F_d + offset
    in_c = contact > 0.5
    E = task_error(r, X_r, X)
    if p.bumpless_switch:
        left = s.contact * (1.0 - contact)
        blend = jnp.where((entered + left) > 0.5, 1.0, s.blend)
        x_off = jnp.where(left > 0.5, E, s.x_offset)
    else:
        blend = x_off = jnp.zeros_like(E)
    E_star = jnp.where(in_c, F_ref - F_e, E - x_off)
    dX_ref = jnp.where(in_c, blend * dX_r, (1.0 - blend) * dX_r) if p.ref_velocity_contact else dX_r
    if p.stiffness_adaptation or p.robust_force_loop:
        dXc, v_corr = _contact_velocity(p, s, X, dXh, in_c, dt)
    else:
        dXc, v_corr = dXh, s.v_corr
    if p.robust_force_loop:
        F_mean, F_hist = force_mean(p, s, F_e, entered)
        g_hat = push_feedthrough(p, s)
        K1, z1, F_fed, f_int = _force_loop(p, s, q, E_star, F_ref, F_d, F_e, F_mean, g_hat, dX_ref, dXc, K_w, B_w, in_c, entered, dt)
        z1_robust = jnp.where(
            in_c, 0.0, z1
        )  # the robust term acts along the free directions only (the normal is the only constrained axis)
    else:
        f_int = jnp.where(in_c & (entered < 0.5), s.f_int + dt * (F_ref - F_e), 0.0) if p.stiffness_adaptation else s.f_int
        F_hist, push = s.F_prev, s.push_stats
        Lam = jnp.where(in_c, p.Lambda_contact * scale, p.Lambda_free)
        z1 = (dX_ref - dXc) + Lam * (E_star + jnp.where(in_c, p.force_integral * f_int, 0.0))
        K1, F_fed, z1_robust = p.K_c1, F_e, z1

    phi1 = features(p.net1, jnp.concatenate([X, dXh, E_star]))
    nn1 = output(s.W1, phi1)
    u_c1 = robust_term(p.rho_c1, z1_robust, p.eps1, p.boundary_layer) if p.robust else jnp.zeros_like(z1)
    s_val = K1 * z1 + nn1 + F_fed
    alpha = rmatvec(J, s_val + u_c1) / p.K_T
    if p.posture is not None:  # a redundant arm: the posture in the null space, as a current (D30)
        alpha = alpha + p.posture.torque(J, M0, q, x2h) / p.K_T
    ds = jnp.where(s.started > 0.5, s.ds + (dt / p.tau_phi) * ((s_val - s.s_prev) / dt - s.ds), 0.0)
    phi_alpha = rmatvec(J, ds) / p.K_T

    z2 = x3h - alpha
    phi2 = features(p.net2, jnp.concatenate([q, x2h, X, dXh, E_star, phi_alpha]))
    nn2 = output(s.W2, phi2)
    coupling = p.K_T * matvec(Jinv, z1) if p.coupling_term else rmatvec(Jinv, z1)
    u_c2 = -robust_term(p.rho_c2, z2, p.eps2, p.boundary_layer) if p.robust else jnp.zeros_like(z2)
    u = coupling - p.K_c2 * z2 + nn2 + u_c2

    if p.learn:
        dW1 = p.k_W1 * (jnp.outer(phi1, z1) - p.delta_W1 * s.W1)
        if p.w2_sign:
            dW2 = -p.k_W2 * (jnp.outer(phi2, z2) + p.delta_W2 * s.W2)
        else:
            dW2 = p.k_W2 * (jnp.outer(phi2, z2) - p.delta_W2 * s.W2)
    else:
        dW1 = jnp.zeros_like(s.W1)
        dW2 = jnp.zeros_like(s.W2)

    if p.robust_force_loop:
        k_num, k_den = s.k_num, s.k_den
        x_s, F_s = _touch_point(p, s, X, F_e)
        stats = _wall_stats_update(p, s, X, dXc, F_e, in_c, dt)
        push = _push_stats_update(p, s, F_e, in_c, entered, dt)
        tau_F = p.tau_force_ramp
    else:
        k_num, k_den = _stiffness_update(p, s, X, F_e, dt)
        x_s, F_s, stats, tau_F = s.x_s, s.F_s, s.wall_stats, p.tau_force
    new = ControllerState(
        s.W1 + dt * dW1,
        s.W2 + dt * dW2,
        contact,
        offset * jnp.exp(-dt / tau_F),
        s_val,
        ds,
        jnp.ones(()),
        x_off * jnp.exp(-dt / p.tau_switch),
        blend * jnp.exp(-dt / p.tau_switch),
        k_num,
        k_den,
        f_int,
        X,
        v_corr,
        low_time,
        x_cap,
        x_s,
        F_s,
        F_d[0],
        stats,
        F_hist,
        push,
    )
    out = dict(
        z1=z1,
        z2=z2,
        alpha=alpha,
        contact=contact,
        F_ref=F_ref,
        E_star=E_star,
        K_hat=K_hat,
        nn1=nn1,
        nn2=nn2,
        phi_alpha=phi_alpha,
        u_c1=u_c1,
        u_c2=u_c2,
    )
    return new, u, out


def force_mean(p: ANIC, s: ControllerState, F_e, entered):
    """D28f: the normal force the loop reads, the binomial mean of the latest ``force_taps`` (1, 2, 3) measured
    normal forces, restarted at the first sample and at an entry (as the force reference's offset is);
    ``(mean [N], the history to keep)``. From two taps it has no gain at the Nyquist frequency, where a contact
    whose force follows the push closes its loop through the current loop's overshoot."""
    fresh = (s.started < 0.5) | (entered[0] > 0.5)
    F0 = F_e[0]
    F1, F2 = (jnp.where(fresh, F0, s.F_prev[i]) for i in (0, 1))
    mean = jnp.where(p.force_taps >= 2.5, 0.25 * (F0 + 2.0 * F1 + F2), jnp.where(p.force_taps >= 1.5, 0.5 * (F0 + F1), F0))
    return mean, jnp.stack([F0, F1])


#: prior weight of ĝ = 0 in the push-feedthrough estimate, as a squared push increment [N²] (D28g)
PUSH_PRIOR = 1.0e-2

#: ĝ is held below this in K_n's push-following factor (1 + P_f ĝ)/(1 − ĝ) [-] (D28g)
G_HAT_MAX = 0.98


def push_feedthrough(p: ANIC, s: ControllerState) -> Scalar:
    """D28g: ĝ in [0, 1], the share of a change of the commanded normal push that the measured force shows one
    sample later, cov(δF_k, δP_(k−1)) / (var δP + PUSH_PRIOR) (covariances: an entry's ramp moves both without any
    feedthrough): ≈ 0 on a spring (its force moves with the position, two integrations of the push away),
    ≈ B_e dt/m_n on a damper, ≈ MuJoCo's impedance d on its soft constraint."""
    fp, pp, _, mF, mP = (s.push_stats[i] for i in range(5))
    return jnp.clip((fp - mF * mP) / (pp - mP * mP + PUSH_PRIOR), 0.0, 1.0)


def _push_stats_update(p: ANIC, s: ControllerState, F_e, in_c, entered, dt):
    """Running means (τ_K) of δF_k δP_(k−1) and δP_(k−1)², δF_k = F_k − F_(k−1) the measured normal force's step
    and δP_(k−1) = P_(k−1) − P_(k−2) the commanded normal push's (P = K_n ẑ1 + Ŵ1ᵀφ1 + fed force, s_prev), while in
    contact and pressing, not at an entry (the push jumps there), and of δF_k and δP_(k−1); held otherwise.
    Slot 2 keeps P_(k−1)."""
    dF = F_e[0] - s.F_prev[0]
    dP = s.s_prev[0] - s.push_stats[2]
    on = in_c[0] & (F_e[0] >= p.F_off) & (s.F_prev[0] >= p.F_off) & (entered[0] < 0.5) & (s.started > 0.5)
    a = dt / p.tau_stiffness
    new = jnp.stack([dF * dP, dP * dP, s.s_prev[0], dF, dP])
    upd = jnp.where(on, s.push_stats + a * (new - s.push_stats), s.push_stats)
    return upd.at[2].set(s.s_prev[0])


def _force_loop(p: ANIC, s: ControllerState, q, E_star, F_ref, F_d, F_e, F_mean, g_hat, dX_ref, dXc, K_w, B_w, in_c, entered, dt):
    """D28 along the wall normal in contact (module docstring): ``(K1, ẑ1, fed force, I)`` with K1 = K_c1
    but K_n on the normal, ẑ1 the sliding variable with the normal force law (D28d), the fed force
    c F_e + (1 - c) F_ref on the normal (F_e elsewhere, D28e) and I the force integral [N] (D28c). Off
    the normal, or free: Eq. (44) with Λ."""
    nc = in_c & (constrained_axes(F_e) > 0.5)
    m_n = normal_mass(p.robot, q)
    gain = 1.0 + p.force_gain - p.force_feedthrough  # 1 + P_f: per K_e and B_e, the stiffness and damping the loop closes over
    # D28g: through a contact whose force follows the push (feedthrough g) the arm's own normal motion sees only
    # (1 − g)/(1 + P_f g) of K_n: the floor K_contact is raised by the inverse, so that the arm keeps that damping
    g = jnp.minimum(p.push_following * g_hat, G_HAT_MAX)
    K_floor = jnp.minimum(p.K_contact * (1.0 + (gain - 1.0) * g) / (1.0 - g), p.K_c1[0])
    K_sched = jnp.clip(2.0 * p.damping_ratio * jnp.sqrt(gain * K_w * m_n) - p.damping_credit * gain * B_w, K_floor, p.K_c1[0])
    K_n = jnp.where(p.damping_ratio > 0, K_sched, p.K_contact)
    Gk = jnp.where(p.integral_ratio > 0, p.integral_ratio * K_n * gain / m_n, p.force_gain * p.contact_integral)
    K_n, Gk = one_kernel(K_n, Gk)
    F_n = jnp.asarray(F_e).at[0].set(F_mean)
    e_f = F_ref - F_n
    w_f = jnp.clip(F_e / p.F_on, 0.0, 1.0)  # 1 while pressing at least F_on, 0 without force (the raw force: a loss is not delayed)
    # the integral in newtons, I = ∫ G k_f w_f e_f dt: bumpless when the schedule moves K_n, held without force
    I = jnp.where(nc & (entered < 0.5), s.f_int + dt * Gk * w_f * e_f, 0.0)
    dF_d = jnp.where(s.started > 0.5, (F_d[0] - s.F_d_prev) / dt, 0.0)
    force_law = dX_ref + p.force_rate_ff * dF_d / K_w - dXc + (p.force_gain * e_f + I) / K_n
    guard = p.v_search - dXc  # a guarded approach while the force is below F_on (a bounce, a gap, the void)
    z1 = jnp.where(nc, w_f * force_law + (1.0 - w_f) * guard, (dX_ref - dXc) + jnp.where(in_c, p.Lambda_contact, p.Lambda_free) * E_star)
    K1 = jnp.where(nc, K_n, p.K_c1)
    F_fed = jnp.where(nc, p.force_feedthrough * F_n + (1.0 - p.force_feedthrough) * F_ref, F_e)
    return K1, z1, F_fed, I


def _capped_reference(p: ANIC, s: ControllerState, X_r, dX_r, dt):
    """After the contact force was lost while the reference is still past the wall (D29), the normal
    reference is x_ref = min(x_r, x_cap), x_cap starting where the arm lost the force and moving in
    at ``v_search`` (a guarded approach: the arm neither chases a reference into the void nor stops
    searching for a wall that comes back); the cap is dropped once x_r is behind it. Returns
    ``(X_ref, Ẋ_ref, new cap)``."""
    cap = s.x_cap + p.v_search * dt
    active = (constrained_axes(X_r) > 0.5) & (X_r > cap)
    return jnp.where(active, cap, X_r), jnp.where(active, p.v_search, dX_r), jnp.where(active[0], cap, NO_CAP)


def normal_mass(robot: RobotModel, q) -> Scalar:
    """m_n = 1 / (J M0⁻¹ Jᵀ)_nn: the nominal arm's apparent mass along the wall normal (the first task axis) [kg]."""
    j = robot.jacobian(q)[0]
    return 1.0 / jnp.sum(j[:, None] * inv(robot.mass(q)) * j[None, :])  # elementwise and a sum: fused, no dot kernels


def _touch_point(p: ANIC, s: ControllerState, X, F_e):
    """The touch point of the wall (D28a): the normal position and force at the latest sample whose
    measured normal force was below F_off, where the arm last touched the surface before pressing;
    held while it presses. ``(x_s, F_s)``."""
    free = F_e[0] < p.F_off
    return jnp.where(free, X[0], s.x_s), jnp.where(free, F_e[0], s.F_s)


def wall_estimate(p: ANIC, s: ControllerState):
    """D28a: ``(K̂_e [N/m], B̂_e [N s/m])`` along the normal from the least-squares fit ΔF = K Δx + B v
    over the running means of :func:`_wall_stats_update`, with weak priors K_e,nom (weight K_PRIOR m²)
    and 0 (weight B_PRIOR m²/s²); K̂_e >= K_HAT_FLOOR K_e,nom, B̂_e >= 0."""
    xx, xv, vv, xF, vF = (s.wall_stats[i] for i in range(5))
    K0 = p.wall.K_e
    a11, a12, a22 = xx + K_PRIOR, xv, vv + B_PRIOR
    b1, b2 = xF + K_PRIOR * K0, vF
    det = a11 * a22 - a12 * a12
    return one_kernel(jnp.maximum((a22 * b1 - a12 * b2) / det, K_HAT_FLOOR * K0), jnp.maximum((a11 * b2 - a12 * b1) / det, 0.0))


def _wall_stats_update(p: ANIC, s: ControllerState, X, v, F_e, in_c, dt):
    """Running means (τ_K) of Δx², Δx v, v², Δx ΔF, v ΔF along the normal, with Δx = x − x_s floored at
    PEN_MIN (pressing at or behind the touch point is a rigid contact), ΔF = F_e − F_s from the touch
    point and v the velocity ẑ1 uses, while in contact and pressing (F_e >= F_off); held otherwise."""
    dx = jnp.maximum(X[0] - s.x_s, PEN_MIN)
    dF = F_e[0] - s.F_s
    vn = v[0]
    on = in_c[0] & (F_e[0] >= p.F_off)
    new = jnp.stack([dx * dx, dx * vn, vn * vn, dx * dF, vn * dF])
    return jnp.where(on, s.wall_stats + (dt / p.tau_stiffness) * (new - s.wall_stats), s.wall_stats)


def _stiffness_update(p: ANIC, s: ControllerState, X, F_e, dt):
    """Running means of F_e pen and pen^2 with time constant τ_K while the arm presses (F_e > 0,
    pen = x - x_e > 0); held otherwise."""
    pen = constrained_axes(X) * (X - p.wall.x_e)
    pressing = (F_e > 0) & (pen > 0)
    a = dt / p.tau_stiffness
    num = jnp.where(pressing, s.k_num + a * (F_e * pen - s.k_num), s.k_num)
    den = jnp.where(pressing, s.k_den + a * (pen * pen - s.k_den), s.k_den)
    return num, den


def _contact_velocity(p: ANIC, s: ControllerState, X, dXh, in_c, dt):
    """The task velocity ẑ1 uses in contact along the constrained axes (D25): Jx̂2 plus a correction
    toward the finite difference of the measured position, low-passed with τ_v = ``tau_velocity``
    (a complementary filter: the observer above 1/(2π τ_v), the measurement below). Against a wall
    the arm barely moves and the observer's error ε_v acts as a force error ε_v / Λ_x,eff; the
    correction removes its slow part. τ_v = 0 switches it off. Returns ``(velocity, correction)``."""
    axes = (constrained_axes(X) > 0.5) & in_c
    v_fd = (X - s.X_prev) / dt
    a = jnp.where(p.tau_velocity > 0, dt / jnp.where(p.tau_velocity > 0, p.tau_velocity, 1.0), 0.0)
    corr = jnp.where(axes & (s.contact > 0.5), s.v_corr + a * ((v_fd - dXh) - s.v_corr), 0.0)  # in contact since the last sample
    return dXh + corr, corr
