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

import jax.numpy as jnp

from .._pytree import Pytree, pytree, static
from .._types import Scalar, TaskVec, Vec, Weights
from ..world.robots.base import RobotModel, inv, norm, task_error
from .blocks import ControlInputs, Controller
from .contact_mode import WallModel, constrained_axes, update_mode
from .rbf import RBF, features, output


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
    wall: WallModel  # the controller's knowledge of the wall: its position x_e and the nominal stiffness K_e
    w2_sign: bool = static(default=True)
    coupling_term: bool = static(default=True)
    ref_velocity_contact: bool = static(default=True)
    force_ramp: bool = static(default=True)
    boundary_layer: bool = static(default=True)
    bumpless_switch: bool = static(default=True)
    stiffness_adaptation: bool = static(default=True)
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


def init(p: ANIC, n: int) -> ControllerState:
    """The state at the first sample: weights 0 (Table 1), free-space mode, no history."""
    nodes = p.net1.centers.shape[0]
    z = jnp.zeros(n)
    return ControllerState(jnp.zeros((nodes, n)), jnp.zeros((nodes, n)), z, z, z, z, jnp.zeros(()), z, z, z, z, z, z, z)


#: prior weight of the nominal stiffness in the estimate, as a squared penetration [m^2]
K_PRIOR = 1e-10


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
    X = r.fk(q)
    J = r.jacobian(q)
    Jinv = inv(J)
    dXh = J @ x2h

    if p.stiffness_adaptation:
        K_hat = stiffness_estimate(p, s)
        scale = jnp.minimum(p.wall.K_e / K_hat, 1.0)  # only ever lowered: a softer wall keeps Λ_x
        contact, entered = update_mode(s.contact, F_e, X_r, p.wall, X, dX_r, F_d)
    else:
        K_hat = jnp.full_like(F_d, p.wall.K_e)
        scale = jnp.ones_like(F_d)
        contact, entered = update_mode(s.contact, F_e, X_r, p.wall)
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
    f_int = jnp.where(in_c & (entered < 0.5), s.f_int + dt * (F_ref - F_e), 0.0) if p.stiffness_adaptation else s.f_int
    Lam = jnp.where(in_c, p.Lambda_contact * scale, p.Lambda_free)
    dX_ref = jnp.where(in_c, blend * dX_r, (1.0 - blend) * dX_r) if p.ref_velocity_contact else dX_r
    if p.stiffness_adaptation:
        dXc, v_corr = _contact_velocity(p, s, X, dXh, in_c, dt)
    else:
        dXc, v_corr = dXh, s.v_corr
    z1 = (dX_ref - dXc) + Lam * (E_star + jnp.where(in_c, p.force_integral * f_int, 0.0))

    phi1 = features(p.net1, jnp.concatenate([X, dXh, E_star]))
    nn1 = output(s.W1, phi1)
    u_c1 = robust_term(p.rho_c1, z1, p.eps1, p.boundary_layer) if p.robust else jnp.zeros_like(z1)
    s_val = p.K_c1 * z1 + nn1 + F_e
    alpha = (J.T @ (s_val + u_c1)) / p.K_T
    ds = jnp.where(s.started > 0.5, s.ds + (dt / p.tau_phi) * ((s_val - s.s_prev) / dt - s.ds), 0.0)
    phi_alpha = (J.T @ ds) / p.K_T

    z2 = x3h - alpha
    phi2 = features(p.net2, jnp.concatenate([q, x2h, X, dXh, E_star, phi_alpha]))
    nn2 = output(s.W2, phi2)
    coupling = p.K_T * (Jinv @ z1) if p.coupling_term else Jinv.T @ z1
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

    k_num, k_den = _stiffness_update(p, s, X, F_e, dt)
    new = ControllerState(
        s.W1 + dt * dW1,
        s.W2 + dt * dW2,
        contact,
        offset * jnp.exp(-dt / p.tau_force),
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
