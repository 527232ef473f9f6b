"""Adaptive neural impedance controller (ANIC), Eqs. (41)-(71), one sample as a row of named stages.

Per sample, from the measured q [rad] and F_e [N], the observer's x̂2 [rad/s] and x̂3 [A],
and the reference X_r [m], Ẋ_r [m/s], F_d [N]::

    kinematics        X = fk(q), J, Jx̂2, J⁻¹ (a redundant arm's J̄)
    mode              contact per task axis, the reference the arm follows     (the contact law)
    force_reference   F_ref, E* = e - e_off (free) or F_ref - F_e (contact)    (43)
    sliding           ẑ1 = r̂ = Ė̂ + Λ E*, its gain K1, the force fed forward     (44)  (the contact law)
    position_integral ẑ1 += κ_I Λ² ∫E* dt along the axes tracking a position     (ours, D31)
    virtual_control   α = K_T⁻¹ Jᵀ [K1 ẑ1 + Ŵ1ᵀφ1(χ̂1) + F_e + u_c1],  u_c1 = ρ1 ẑ1/‖ẑ1‖   (50), (55)
    voltage           ẑ2 = x̂3 - α,  u = c(ẑ1) - K_c2 ẑ2 + Ŵ2ᵀφ2(χ̂2) + u_c2,  u_c2 = -ρ2 ẑ2/‖ẑ2‖  (64), (70)
    adapt             Ŵ1' = k_W1 [φ1 ẑ1ᵀ - δ1 Ŵ1],  Ŵ2' = ± k_W2 [φ2 ẑ2ᵀ ∓ δ2 Ŵ2]   (56), (71)

with χ̂1 = (X, J x̂2, E*), χ̂2 = (q, x̂2, X, J x̂2, E*, φ_α) (Table 1) and
φ_α = K_T⁻¹ Jᵀ d/dt(K1 ẑ1 + Ŵ1ᵀφ1 + F_e) (Eq. 62) from a filtered finite difference. Each stage is a
function ``(p, s, r) -> r`` over the per-sample record :class:`Sample`, which it extends by name.

The normal-force channel is a block of its own, the **contact law** (:class:`ContactLaw`, chosen by
``controller.force_law``): it decides the mode, writes the sliding variable ẑ1 and keeps its own
estimates. Three are registered (anic.control.laws): ``printed`` (Eq. 44 with the latched mode
of D13), ``stiffness`` (the 0.5 release: Λ_x scaled by a stiffness estimate, a force integral, the
mode following the arm; D25) and ``robust`` (the default: a bounded force gain with a damping
scheduled on a wall fit, the mode from the measured force; D28, D29).

What the paper printed and what is corrected here (each a static flag of :class:`ANIC`, the
scenario's ``fixes.*``, docs/paper-deviations.md): the coupling term c(ẑ1) = K_T J⁻¹ ẑ1 instead of
the printed J⁻ᵀ ẑ1 (D5); the sign of the Ŵ2 law, Ŵ2' = -k_W2[φ2 ẑ2ᵀ + δ2 Ŵ2] instead of
+k_W2[φ2 ẑ2ᵀ - δ2 Ŵ2] (D4); robust terms with a boundary layer ε = ρ/(gain inside the layer) instead
of a pure sign (D8); Ẋ_r = 0 along constrained axes in contact; a force reference
F_ref = F_d + (F_e - F_d)|_entry e^{-(t - t_entry)/τ_F} instead of E*_x jumping to F_d - F_e at the
entry (D7); and bumpless switches (D24): at an entry the reference velocity along the axis fades
out, Ẋ_ref = b Ẋ_r, at an exit it fades in, Ẋ_ref = (1 - b) Ẋ_r, with b = e^{-(t - t_switch)/τ_s},
and the position error at the exit fades out of E*, e_off = (X_r - X)|_exit b (τ_s = ``tau_switch``).
All adaptive laws are integrated with explicit Euler at the control period.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from .._pytree import Pytree, pytree, static
from .._types import Mat, Scalar, TaskVec, Vec, Weights
from ..world.robots.base import RobotModel, inv, matvec, norm, rmatvec, task_error
from .blocks import ControlInputs, Controller
from .contact_mode import WallModel
from .rbf import RBF, features, output
from .redundancy import Posture

__all__ = ["ANIC", "ContactLaw", "ControllerState", "Sample", "init", "robust_term", "step"]

#: the position integral (D31) grows only while the measured normal force is below this [N]: a wall that pushes
#: back before the contact law enters (a soft wall below F_on) is not a model error to integrate
INTEGRAL_FREE_FORCE_N = 1.0


# --------------------------------------------------------------------------- the per-sample record


@pytree
class Sample(Pytree):
    """What one control sample computes, stage by stage (task quantities (d,) in the wall's frame,
    joint quantities (n,); the groups' comments give units). Each stage fills its group by name
    (``.replace``); a field is None until its stage has run."""

    i: ControlInputs  # what the sample received
    # kinematics: X [m], J (d, n), Jx̂2 [m/s], J⁻¹ or a redundant arm's J̄ (n, d), the nominal M0 (redundant arms)
    X: TaskVec
    J: Mat
    dXh: TaskVec
    Jinv: Mat
    M0: Any = None  # (n, n) [kg m²], or None
    # mode (the law): the reference the arm follows [m, m/s] (a law may cap it), contact and entered (0/1 per axis)
    X_r: Any = None
    dX_r: Any = None
    contact: Any = None
    entered: Any = None
    # force reference: in_c, the force-reference offset F_ref - F_d [N], F_ref, the fades, E*, Ẋ_ref
    in_c: Any = None
    offset: Any = None
    F_ref: Any = None
    blend: Any = None
    x_off: Any = None
    E_star: Any = None
    dX_ref: Any = None
    # sliding (the law): ẑ1 [m/s], its gain K1 [N s/m], the force fed forward in α [N], the ẑ1 that u_c1
    # sees, the task velocity ẑ1 used [m/s], the wall stiffness the law assumes [N/m]
    z1: Any = None
    K1: Any = None
    F_fed: Any = None
    z1_robust: Any = None
    dXc: Any = None
    K_hat: Any = None
    # position integral: ∫E* dt [m s], grown in free space only; held in contact, its normal part fed forward (D31)
    e_int: Any = None
    # virtual control: network 1, u_c1 [N], the push K1 ẑ1 + Ŵ1ᵀφ1 + F_fed [N], α [A], its filtered rate, φ_α [A/s]
    phi1: Any = None
    nn1: Any = None
    u_c1: Any = None
    push: Any = None
    alpha: Any = None
    ds: Any = None
    phi_alpha: Any = None
    # voltage: ẑ2 [A], network 2, u_c2 [V], u [V]
    z2: Any = None
    phi2: Any = None
    nn2: Any = None
    u_c2: Any = None
    u: Any = None


# --------------------------------------------------------------------------- the contact law's interface


class ContactLaw(Pytree, ABC):
    """The normal-force channel of the ANIC: a frozen pytree of its own parameters, with its own state.

    Per sample the ANIC calls, in this order (``p`` the ANIC, ``s`` its state, ``ls = s.law`` this law's
    state, ``r`` the :class:`Sample` so far; none of them is changed)::

        ls, r = law.mode(p, s, ls, r)      # sets r.X_r, r.dX_r, r.contact, r.entered
        ...                                # the ANIC's force_reference stage: r.in_c, r.F_ref, r.E_star, r.dX_ref
        ls, r = law.sliding(p, s, ls, r)   # sets r.z1, r.K1, r.F_fed, r.z1_robust, r.dXc, r.K_hat
        ...                                # virtual control, voltage, adaptation
        ls = law.update(p, s, ls, r)       # the law's estimates after the sample

    :attr:`SIGNALS` names outputs the law adds to the ANIC's record (the values :meth:`outputs` returns);
    :meth:`ramp_time` is the decay time of the force reference's offset after an entry (Eq. 43, D7).
    Registered in :mod:`anic.scenario.blocks` (``FORCE_LAWS``) with its scenario keys; docs/architecture.md
    has a worked example."""

    SIGNALS: ClassVar[dict[str, tuple[str, str]]] = {}
    TASK_SIGNALS: ClassVar[frozenset[str]] = frozenset()

    @abstractmethod
    def init(self, d: int) -> Any:
        """The law's state at the first sample, for ``d`` task coordinates."""

    @abstractmethod
    def mode(self, p: ANIC, s: ControllerState, ls: Any, r: Sample) -> tuple[Any, Sample]:
        """Which axes are in contact and what reference the arm follows: ``(ls, r)`` with
        ``X_r``, ``dX_r``, ``contact``, ``entered`` set."""

    @abstractmethod
    def sliding(self, p: ANIC, s: ControllerState, ls: Any, r: Sample) -> tuple[Any, Sample]:
        """The sliding variable: ``(ls, r)`` with ``z1``, ``K1``, ``F_fed``, ``z1_robust``, ``dXc``, ``K_hat`` set."""

    @abstractmethod
    def update(self, p: ANIC, s: ControllerState, ls: Any, r: Sample) -> Any:
        """The law's state after the sample, from the complete record."""

    def ramp_time(self, p: ANIC) -> Scalar:
        """τ_F [s] of the force reference's offset (Eq. 43, D7): the ANIC's ``tau_force`` unless the law has its own."""
        return p.tau_force

    def outputs(self, ls: Any, r: Sample) -> dict[str, Any]:
        """The values of :attr:`SIGNALS` at this sample (none by default)."""
        return {}


# --------------------------------------------------------------------------- the controller block


@pytree
class ANIC(Controller):
    """The adaptive neural impedance controller (module docstring) as a controller block of the engine.
    Each gain's default and unit live in its scenario key (``controller.<name>``, ``anic config``)."""

    robot: RobotModel  # nominal robot model
    K_T: Vec  # nominal torque constants (n,) [N m/A]
    Lambda_free: TaskVec  # Λ in free space [1/s]
    Lambda_contact: TaskVec  # Λ in contact [m/(N s)] on the normal, [1/s] along the wall
    K_c1: TaskVec  # [N s/m]
    K_c2: Vec  # [V/A]
    rho_c1: Scalar  # [N]
    rho_c2: Scalar  # [V]
    eps1: Scalar  # u_c1's boundary layer ρ1 / layer_gain1 [m/s]
    eps2: Scalar  # u_c2's boundary layer ρ2 / layer_gain2 [A]
    k_W1: Scalar
    k_W2: Scalar
    delta_W1: Scalar
    delta_W2: Scalar
    tau_force: Scalar  # [s]
    tau_phi: Scalar  # [s]
    tau_switch: Scalar  # [s]
    position_integral: Scalar  # κ_I [-]: the integral gain of ẑ1 as a share of Λ² (D31; 0: none)
    integral_band: Scalar  # [m; rad on orientation axes] the integral grows only while |E*| is within it (D31)
    weight_share: Scalar  # [-] the normal's share of the weight at the start pose (D31; :meth:`at_pose` sets it)
    net1: RBF
    net2: RBF
    wall: WallModel  # what the controller is told of the wall: its nominal position x_e and stiffness K_e (never the actual ones)
    law: ContactLaw  # the normal-force channel (controller.force_law)
    posture: Posture | None  # a redundant arm's (n > d) null-space posture and J̄ damping (D30); None: square
    w2_sign: bool = static()
    coupling_term: bool = static()
    ref_velocity_contact: bool = static()
    force_ramp: bool = static()
    boundary_layer: bool = static()
    bumpless_switch: bool = static()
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

    def signals(self) -> dict[str, tuple[str, str]]:
        """The ANIC's outputs and its contact law's (a law may not reuse an ANIC signal's name)."""
        own, law = type(self).SIGNALS, type(self.law).SIGNALS
        clash = set(own) & set(law)
        if clash:
            raise ValueError(f"{type(self.law).__name__} records {sorted(clash)}, names the ANIC already records; rename them")
        return {**own, **law}

    def task_signals(self) -> frozenset[str]:
        return type(self).TASK_SIGNALS | type(self.law).TASK_SIGNALS

    def init(self, n: int) -> ControllerState:
        return init(self, n)

    def step(self, state: ControllerState, inputs: ControlInputs):
        """One sample (:func:`step`): ``(new state, u [V], outputs)``."""
        return step(self, state, inputs)

    def weights(self, state: ControllerState) -> dict:
        return {"W1": state.W1, "W2": state.W2}

    def at_pose(self, q0) -> ANIC:
        """The parameters derived once from the start pose ``q0`` [rad] (the build calls it): D31's weight share."""
        return self.replace(weight_share=jnp.asarray(weight_share(self.robot, q0), jnp.float64))


@pytree
class ControllerState(Pytree):
    """The ANIC's state between samples; the contact law keeps its own in ``law``."""

    W1: Weights  # (N, d)
    W2: Weights  # (N, n)
    contact: TaskVec  # 0/1 per task axis
    f_offset: TaskVec  # F_ref - F_d [N]
    s_prev: TaskVec  # the push K1 ẑ1 + Ŵ1ᵀφ1 + F_fed at the previous sample [N]
    ds: TaskVec  # its filtered time derivative [N/s]
    started: Scalar  # 0 before the first sample, then 1
    x_offset: TaskVec  # the position error at the latest exit, fading [m] (fixes.bumpless_switch)
    blend: TaskVec  # share of the left mode's reference velocity, 1 at a switch, fading (fixes.bumpless_switch)
    e_int: TaskVec  # ∫E* dt along the axes not in contact [m s; rad s on a pose task's orientation] (D31)
    law: Any  # the contact law's state (ContactLaw.init)


def init(p: ANIC, n: int) -> ControllerState:
    """The state at the first sample: weights 0 (Table 1), free-space mode, no history."""
    nodes = p.net1.centers.shape[0]
    d = p.Lambda_free.shape[0]  # task coordinates (= n but on a redundant arm)
    z = jnp.zeros(d)
    return ControllerState(
        W1=jnp.zeros((nodes, d)),
        W2=jnp.zeros((nodes, n)),
        contact=z,
        f_offset=z,
        s_prev=z,
        ds=z,
        started=jnp.zeros(()),
        x_offset=z,
        blend=z,
        e_int=z,
        law=p.law.init(d),
    )


def robust_term(rho, z, eps, boundary_layer: bool):
    """ρ z/‖z‖ (Eqs. 55, 70; 0 at z = 0) or, with a boundary layer, ρ z/max(‖z‖, ε)."""
    nz = norm(z)
    if boundary_layer:
        return rho * z / jnp.maximum(nz, eps)
    return jnp.where(nz > 0, rho * z / jnp.where(nz > 0, nz, 1.0), 0.0)


# --------------------------------------------------------------------------- the stages


def kinematics(p: ANIC, i: ControlInputs) -> Sample:
    """X = fk(q), J(q) (computed once, behind a barrier, not inside each consumer: docs/performance.md),
    Jx̂2 (Eq. 44's velocity) and J⁻¹ for the coupling term, or on a redundant arm the dynamically
    consistent J̄ on the nominal M0 (D30)."""
    r = p.robot
    X, J = jax.lax.optimization_barrier((r.fk(i.q), r.jacobian(i.q)))
    M0 = None if p.posture is None else r.mass(i.q)
    Jinv = inv(J) if p.posture is None else p.posture.inverse(J, M0)
    return Sample(i=i, X=X, J=J, dXh=matvec(J, i.dq_hat), Jinv=Jinv, M0=M0)


def force_reference(p: ANIC, s: ControllerState, r: Sample) -> Sample:
    """Eq. (43): the error E* the sliding variable regulates, the position error E - e_off in free space
    and the force error F_ref - F_e in contact. F_ref starts at the measured force at an entry and decays
    to F_d (D7: the printed E* jumps to F_d - F_e). With bumpless switches (D24) the reference velocity of
    the mode just left fades out over τ_s, Ẋ_ref = b Ẋ_r (contact) or (1 - b) Ẋ_r (free), and the
    position error at an exit fades out of E*; Ẋ_ref is Ẋ_r as printed."""
    i = r.i
    offset = jnp.where(r.entered > 0.5, i.F_e - i.F_d, s.f_offset) if p.force_ramp else jnp.zeros_like(i.F_d)
    F_ref = i.F_d + offset
    in_c = r.contact > 0.5
    E = task_error(p.robot, r.X_r, r.X)
    if p.bumpless_switch:
        left = s.contact * (1.0 - r.contact)
        blend = jnp.where((r.entered + left) > 0.5, 1.0, s.blend)
        x_off = jnp.where(left > 0.5, E, s.x_offset)
    else:
        blend = x_off = jnp.zeros_like(E)
    E_star = jnp.where(in_c, F_ref - i.F_e, E - x_off)
    dX_ref = jnp.where(in_c, blend * r.dX_r, (1.0 - blend) * r.dX_r) if p.ref_velocity_contact else r.dX_r
    return r.replace(in_c=in_c, offset=offset, F_ref=F_ref, blend=blend, x_off=x_off, E_star=E_star, dX_ref=dX_ref)


def weight_share(robot: RobotModel, q) -> float:
    """|cos| of the angle between the wall normal (the first task axis) and the nominal arm's weight at the
    tip at the pose ``q``, J⁺ᵀG(q) (its position part): 1 on a table under the arm, 0 on Case 1's vertical
    wall at its start pose (D31). Evaluated once, at the scenario's start pose (:meth:`ANIC.at_pose`)."""
    J = np.asarray(robot.jacobian(q))
    F_g = np.linalg.pinv(J).T @ np.asarray(robot.gravity(q))  # the task force the weight makes
    F_g = F_g[: 3 if F_g.shape[0] == 6 else F_g.shape[0]]
    return float(abs(F_g[0]) / max(float(np.linalg.norm(F_g)), 1e-9))


def position_integral(p: ANIC, s: ControllerState, r: Sample) -> Sample:
    """Integral action on the sliding variable (ours, D31; not in the paper): along every axis not in
    contact, ẑ1 += κ_I Λ_free² ∫E* dt. Under a constant force the model misses (gravity, a payload) the error
    then obeys s² + Λ s + κ_I Λ² → 0: no steady offset; κ_I = 1/4 puts both roots at −Λ/2.

    Conditional integration (each condition's reason, measured, in docs/paper-deviations.md D31): the
    integral grows only while every axis is in free mode, the measured normal force is below
    :data:`INTEGRAL_FREE_FORCE_N` and |E*| is within ``integral_band``; otherwise it is held. The robust
    term u_c1 sees the same addition. Along a contact's normal, where the contact law's ẑ1 is a force law,
    the force K_c1 κ_I Λ² ∫E* it added there is fed forward in α instead, times ``weight_share`` (the
    normal's share of the weight at the start pose: on a table that force is the arm's unmodelled weight)."""
    free = ~r.in_c
    untouched = jnp.abs(r.i.F_e[0]) < INTEGRAL_FREE_FORCE_N  # nothing pushes back along the normal
    grow = jnp.all(free) & untouched & (jnp.abs(r.E_star) <= p.integral_band)  # conditional integration: no wind-up
    e_int = jnp.where(grow, s.e_int + r.i.dt * r.E_star, s.e_int)
    v_int = p.position_integral * p.Lambda_free * p.Lambda_free * e_int  # [m/s]: in free space K_c1 v_int is the force it adds
    add = jnp.where(free, v_int, 0.0)
    # along a contact's normal: that force, held and fed forward, for the share of the normal along the weight
    held = jnp.where(free, 0.0, p.K_c1 * v_int * p.weight_share)
    return r.replace(z1=r.z1 + add, z1_robust=r.z1_robust + add, F_fed=r.F_fed + held, e_int=e_int)


def virtual_control(p: ANIC, s: ControllerState, r: Sample) -> Sample:
    """Eq. (50): α = K_T⁻¹ Jᵀ (K1 ẑ1 + Ŵ1ᵀφ1 + F_fed + u_c1), network 1 on χ̂1 = (X, Jx̂2, E*), the robust
    term u_c1 of Eq. (55) on the ẑ1 the law exposes to it; on a redundant arm the null-space posture
    torque is added as a current (D30). φ_α (Eq. 62) is Jᵀ of the push's filtered finite difference
    (τ_φ), 0 at the first sample."""
    i = r.i
    phi1 = features(p.net1, jnp.concatenate([r.X, r.dXh, r.E_star]))
    nn1 = output(s.W1, phi1)
    u_c1 = robust_term(p.rho_c1, r.z1_robust, p.eps1, p.boundary_layer) if p.robust else jnp.zeros_like(r.z1)
    push = r.K1 * r.z1 + nn1 + r.F_fed
    alpha = rmatvec(r.J, push + u_c1) / p.K_T
    if p.posture is not None:
        alpha = alpha + p.posture.torque(r.J, r.M0, i.q, i.dq_hat) / p.K_T
    ds = jnp.where(s.started > 0.5, s.ds + (i.dt / p.tau_phi) * ((push - s.s_prev) / i.dt - s.ds), 0.0)
    phi_alpha = rmatvec(r.J, ds) / p.K_T
    return r.replace(phi1=phi1, nn1=nn1, u_c1=u_c1, push=push, alpha=alpha, ds=ds, phi_alpha=phi_alpha)


def voltage(p: ANIC, s: ControllerState, r: Sample) -> Sample:
    """Eqs. (64), (70): ẑ2 = x̂3 - α, u = c(ẑ1) - K_c2 ẑ2 + Ŵ2ᵀφ2 + u_c2 with network 2 on
    χ̂2 = (q, x̂2, X, Jx̂2, E*, φ_α) and the coupling term c(ẑ1) = K_T J⁻¹ ẑ1 (D5; printed: J⁻ᵀ ẑ1)."""
    i = r.i
    z2 = i.i_hat - r.alpha
    phi2 = features(p.net2, jnp.concatenate([i.q, i.dq_hat, r.X, r.dXh, r.E_star, r.phi_alpha]))
    nn2 = output(s.W2, phi2)
    coupling = p.K_T * matvec(r.Jinv, r.z1) if p.coupling_term else rmatvec(r.Jinv, r.z1)
    u_c2 = -robust_term(p.rho_c2, z2, p.eps2, p.boundary_layer) if p.robust else jnp.zeros_like(z2)
    u = coupling - p.K_c2 * z2 + nn2 + u_c2
    return r.replace(z2=z2, phi2=phi2, nn2=nn2, u_c2=u_c2, u=u)


def adapt(p: ANIC, s: ControllerState, r: Sample) -> tuple[Weights, Weights]:
    """Eqs. (56), (71) by explicit Euler: Ŵ1 += dt k_W1 (φ1 ẑ1ᵀ - δ1 Ŵ1) and Ŵ2 += -dt k_W2 (φ2 ẑ2ᵀ + δ2 Ŵ2),
    the sign the Lyapunov derivation needs (D4; printed: +k_W2 (φ2 ẑ2ᵀ - δ2 Ŵ2)). Frozen without learning."""
    if not p.learn:
        return s.W1, s.W2
    dW1 = p.k_W1 * (jnp.outer(r.phi1, r.z1) - p.delta_W1 * s.W1)
    if p.w2_sign:
        dW2 = -p.k_W2 * (jnp.outer(r.phi2, r.z2) + p.delta_W2 * s.W2)
    else:
        dW2 = p.k_W2 * (jnp.outer(r.phi2, r.z2) - p.delta_W2 * s.W2)
    dt = r.i.dt
    return s.W1 + dt * dW1, s.W2 + dt * dW2


def step(p: ANIC, s: ControllerState, i: ControlInputs):
    """One control sample: ``(new state, u [V], outputs)``, the stages of the module docstring."""
    law = p.law
    r = kinematics(p, i)
    ls, r = law.mode(p, s, s.law, r)
    r = force_reference(p, s, r)
    ls, r = law.sliding(p, s, ls, r)
    r = position_integral(p, s, r)
    r = virtual_control(p, s, r)
    r = voltage(p, s, r)
    W1, W2 = adapt(p, s, r)
    ls = law.update(p, s, ls, r)
    decay = jnp.exp(-i.dt / p.tau_switch)
    new = ControllerState(
        W1=W1,
        W2=W2,
        contact=r.contact,
        f_offset=r.offset * jnp.exp(-i.dt / law.ramp_time(p)),
        s_prev=r.push,
        ds=r.ds,
        started=jnp.ones(()),
        x_offset=r.x_off * decay,
        blend=r.blend * decay,
        e_int=r.e_int,
        law=ls,
    )
    return new, r.u, outputs(r, law.outputs(ls, r))


def outputs(r: Sample, own: dict[str, Any]) -> dict[str, Any]:
    """What the sample reports: the engine's core (contact, F_ref), the ANIC's SIGNALS, the law's and
    what the tests read (E*, K̂_e, the robust terms)."""
    names = ("z1", "z2", "alpha", "contact", "F_ref", "E_star", "K_hat", "nn1", "nn2", "phi_alpha", "u_c1", "u_c2")
    return {**{k: getattr(r, k) for k in names}, **own}
