"""Baselines a practitioner would use instead of the ANIC: a high-gain observer and three
model-based force/position controllers with an inner PI current loop.

All four are blocks of the engine's interface (:class:`anic.control.blocks.Controller`,
:class:`~anic.control.blocks.Observer`), one file each, so the same closed loop runs them unchanged;
``controller.kind = "impedance_ct"`` (or ``"hybrid_pi"``, ``"force_pi"``, ``"anic_hgo"``: the ANIC fed by the HGO)
builds them from a scenario (their registrations are in :mod:`anic.scenario.blocks`)::

    m = anic.build(anic.resolve("case1", {"controller.kind": "impedance_ct"}))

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

*Contact mode* and *force reference* are the ANIC's: impedance_ct and hybrid_pi the latched rule on
the told wall position (:func:`anic.control.contact_mode.update_mode`), force_pi D29's rule on the
measured force (:func:`~anic.control.contact_mode.update_mode_measured`); F_ref = F_d + (F_e − F_d)|entry e^{−(t − t_entry)/τ_F} with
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

from .common import CURRENT_BANDWIDTH, BaselineState, computed_torque, current_gains, current_loop
from .force_pi import FORCE_PI_KPF, FORCE_PI_ZETA, ForcePI, ForcePIState
from .hgo import HGO_A1, HGO_A2, HGO_EPS, HGOState, HighGainObserver
from .hybrid_pi import HYBRID_FORCE_POLE, HYBRID_LAMBDA_REF, HybridPI, HybridState
from .impedance_ct import IMPEDANCE_FORCE_POLE, ImpedanceCT, ImpedanceState

__all__ = [
    "CURRENT_BANDWIDTH",
    "FORCE_PI_KPF",
    "FORCE_PI_ZETA",
    "HGO_A1",
    "HGO_A2",
    "HGO_EPS",
    "HYBRID_FORCE_POLE",
    "HYBRID_LAMBDA_REF",
    "IMPEDANCE_FORCE_POLE",
    "BaselineState",
    "ForcePI",
    "ForcePIState",
    "HGOState",
    "HighGainObserver",
    "HybridPI",
    "HybridState",
    "ImpedanceCT",
    "ImpedanceState",
    "computed_torque",
    "current_gains",
    "current_loop",
]
