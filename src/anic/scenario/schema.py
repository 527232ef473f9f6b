"""The scenario schema: every key, its default (the paper's Case 1), unit, one-line description
and field check, and the per-key type coercion.

A scenario is a flat mapping of dotted keys (``plant.actual.m1``) to values. Every key that exists
is declared once, in :data:`SCHEMA` (the built-in blocks' own keys are declared by their
registrations, :mod:`anic.scenario.blocks`, and join it there). This module holds data and the
checks of single fields only; reading TOML, overrides and the checks across keys are
:mod:`anic.scenario.resolve`, the physical checks :mod:`anic.scenario.validate`.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError
from ..metrics import FORCE_ERR_FRACTION, POSITION_ERR_MAX_M
from .registry import CONTROLLERS, ENVIRONMENTS, FORCE_LAWS, OBSERVERS, ControllerEntry, EnvironmentEntry, ForceLawEntry, ObserverEntry

__all__ = [
    "FIXES",
    "PRESETS",
    "RENAMED",
    "SCHEMA",
    "TWO_LINK_KEYS",
    "PATH_KEYS",
    "Each",
    "Field",
    "coerce",
    "expand",
    "nonnegative",
    "per_axis",
    "per_joint",
    "positive",
    "unknown",
    "variant_name",
]


@dataclass(frozen=True)
class Field:
    """One scenario key: default value, unit, description and an optional check."""

    default: Any
    unit: str
    doc: str
    check: Callable[[Any], str | None] | None = None
    #: the allowed values of a string key: a tuple, or a function returning one (a registry's names)
    choices: tuple[str, ...] | Callable[[], tuple[str, ...]] | None = None
    #: element type of a list-valued key: ``"number"`` (the default) or ``"string"``
    items: str = "number"
    #: a list sized by the arm: one number per joint, or with ``per_axis`` one per task coordinate (the
    #: same count but on a redundant arm); its length is checked by :func:`anic.scenario.resolve.resolve`
    per_joint: bool = False
    #: one number per task coordinate (d of them; n = d but on a redundant arm, anic.control.redundancy)
    per_axis: bool = False

    def allowed(self) -> tuple[str, ...] | None:
        """The allowed values of a string key (None: any)."""
        return self.choices() if callable(self.choices) else self.choices


def positive(v):
    vals = v if isinstance(v, list) else [v]
    return None if all(x > 0 for x in vals) else "must be > 0"


def nonnegative(v):
    vals = v if isinstance(v, list) else [v]
    return None if all(x >= 0 for x in vals) else "must be >= 0"


def _len(n):
    def check(v):
        return None if len(v) == n else f"must be a list of {n} numbers, got {len(v)}"

    return check


def _all(*checks):
    def check(v):
        for c in checks:
            msg = c(v)
            if msg:
                return msg
        return None

    return check


def _pos_int(v):
    return None if v >= 1 else "must be an integer >= 1"


_PI = math.pi
#: the keys of the paper's two-link arm (Sec. 5), which a URDF robot (``robot.urdf``) replaces
TWO_LINK_KEYS = ("m1", "m2", "l1", "l2", "g")


def per_joint(default, unit, doc, check=None) -> Field:
    return Field(default, unit, doc, check, per_joint=True)


def per_axis(default, unit, doc, check=None) -> Field:
    return Field(default, unit, doc, check, per_joint=True, per_axis=True)


def _plant_block(prefix: str, m1, m2, L, R, KB, KT, what: str) -> dict[str, Field]:
    two = " (the paper's two-link arm; not with robot.urdf)"
    return {
        f"{prefix}.m1": Field(m1, "kg", f"{what} mass of link 1 (point mass at its tip, Sec. 5){two}", positive),
        f"{prefix}.m2": Field(m2, "kg", f"{what} mass of link 2 (point mass at its tip, Sec. 5){two}", positive),
        f"{prefix}.l1": Field(1.0, "m", f"{what} length of link 1{two}", positive),
        f"{prefix}.l2": Field(1.0, "m", f"{what} length of link 2{two}", positive),
        f"{prefix}.g": Field(9.81, "m/s^2", f"{what} gravitational acceleration{two}; a URDF robot uses robot.gravity", nonnegative),
        f"{prefix}.L": per_joint([L, L], "H", f"{what} armature inductance per motor, Eq. (8)", positive),
        f"{prefix}.R": per_joint([R, R], "Ohm", f"{what} armature resistance per motor, Eq. (8)", positive),
        f"{prefix}.K_B": per_joint(
            [KB, KB], "V s/rad", f"{what} back-EMF constant per motor (motor side: the joint sees K_B gear q_dot), Eq. (8)", positive
        ),
        f"{prefix}.K_T": per_joint(
            [KT, KT], "N m/A", f"{what} torque constant per motor (motor side: the joint gets gear K_T I), Eq. (7)", positive
        ),
        f"{prefix}.gear": per_joint(
            [1.0, 1.0], "-", f"{what} gear ratio N per joint (motor turns per joint turn; 1 in the paper)", positive
        ),
        f"{prefix}.rotor_inertia": per_joint(
            [0.0, 0.0], "kg m^2", f"{what} rotor inertia J_m per motor; N^2 J_m is added to M's diagonal (0 in the paper)", nonnegative
        ),
    }


#: Names of the corrections to the printed equations; each is a boolean key ``fixes.NAME``.
#: ``--variant as_printed`` sets them all to false (and ``controller.force_law = "printed"``). The contact
#: law, which the 0.5 to 0.9 releases switched with the flags fixes.stiffness_adaptation, robust_force_loop and
#: force_mode_rule, is a block of its own since 0.10 (``controller.force_law``). See docs/paper-deviations.md.
FIXES: dict[str, str] = {
    "observer_gains": "observer gain G with a triple pole at -40 (g = 120, 4800, 64000) instead of the printed G = 120 I blocks (Step 2, Sec. 5.1)",
    "observer_motor_model": "observer uses the nominal motor model so that x3_hat estimates the armature current (Eq. 17)",
    "observer_update_law": "observer weight law in the gradient form of Abdollahi et al. (2006) with stabilising leakage (Eq. 34)",
    "w2_sign": "Lyapunov-consistent sign of the W2 adaptive law (Eqs. 68, 71)",
    "coupling_term": "coupling term K_T J^-1 z1 in the voltage law instead of J^-T z1 (Eq. 64)",
    "ref_velocity_contact": "reference velocity set to zero along constrained axes in contact (Eqs. 42-44)",
    "force_ramp": "force reference starts from the measured force at contact entry and decays to F_d (Eq. 43)",
    "boundary_layer": "robust terms z/max(|z|, eps) instead of z/|z| (Eqs. 55, 70)",
    "bumpless_switch": "at a contact entry or exit the reference velocity of the mode left fades out over controller.tau_switch, and at an exit so does the position error (Eq. 43)",
}

#: Keys of earlier releases that were replaced: old key -> the message that says what to use.
_LAW = (
    "replaced in 0.10 by `controller.force_law`, the contact law as a block of its own (robust: D28/D29, the default; "
    "stiffness: D25, the 0.5 scheme; printed: Eq. 44 with the mode of D13): "
)
RENAMED = {
    "controller.eps1": "replaced in 0.3 by `controller.layer_gain1` (N s/m): eps1 = rho_c1 / layer_gain1; 0.05 m/s at rho_c1 = 20 N is layer_gain1 = 400",
    "controller.eps2": "replaced in 0.3 by `controller.layer_gain2` (V/A): eps2 = rho_c2 / layer_gain2; 1 A at rho_c2 = 20 V is layer_gain2 = 20",
    "fixes.robust_force_loop": _LAW
    + 'fixes.robust_force_loop = false with fixes.force_mode_rule = false was controller.force_law = "stiffness" (or --variant 0.5)',
    "fixes.force_mode_rule": _LAW
    + "the mode rule belongs to the law: D29's is robust's, D25's is stiffness's (controller.force_law = \"stiffness\" was both flags false)",
    "fixes.stiffness_adaptation": _LAW
    + 'with fixes.robust_force_loop = false, fixes.stiffness_adaptation = false was controller.force_law = "printed"; under the robust law it changed nothing',
}

SCHEMA: dict[str, Field] = {
    # --- simulation -------------------------------------------------------------------
    "simulation.duration": Field(50.0, "s", "simulated time", positive),
    "simulation.dt": Field(0.001, "s", "control sample period (zero-order hold on the voltage)", positive),
    "simulation.substeps": Field(1, "-", "RK4 substeps of the plant per control period", _pos_int),
    "simulation.weights_every": Field(50, "samples", "store the network weights every this many control samples", _pos_int),
    "simulation.max_state": Field(1.0e6, "SI", "divergence bound: any |state| or |u| above it stops the run", positive),
    "simulation.voltage_plausible": Field(
        1000.0,
        "V",
        "without an actuator limit, a |u| above this after 1 s marks the run as not regulating (metrics.json, stderr, exit status 4; "
        "RealtimeController.healthy)",
        positive,
    ),
    "simulation.force_err_fraction": Field(
        FORCE_ERR_FRACTION,
        "-",
        "a force error RMS in contact (0.5 s after an entry) above this share of the desired force's mean |F_d| marks the run as "
        "not regulating (metrics.json, stderr, exit status 4; RealtimeController.healthy over its latest ~2 s in contact); 0: off",
        nonnegative,
    ),
    "simulation.position_err_max": Field(
        POSITION_ERR_MAX_M,
        "m",
        "a free-space position error RMS (t >= 2 s) above this marks the run as not regulating (metrics.json, stderr, exit status 4; "
        "RealtimeController.healthy over its latest ~2 s in free space); 0: off",
        nonnegative,
    ),
    # --- robot (an arm of your own from a URDF; empty: the paper's two-link arm) ------------
    "robot.urdf": Field(
        "",
        "-",
        "robot description (URDF) of the arm, relative to the scenario file; empty: the paper's two-link arm (plant.*.m1, m2, l1, l2, g)",
        None,
    ),
    "robot.end_effector": Field("", "-", "the URDF link or frame whose origin is the task point X (with robot.urdf)", None),
    "robot.task_axes": Field(
        [],
        "-",
        'task coordinates of the end-effector origin, e.g. ["x", "y"] for a planar arm, or ["x", "y", "z", "rx", "ry", "rz"] for the pose of a 6-joint arm (orientation as a rotation vector from the initial one); empty: x, y, z (with robot.urdf)',
        None,
        items="string",
    ),
    "robot.gravity": Field([0.0, 0.0, -9.81], "m/s^2", "gravity in the URDF's base frame (with robot.urdf)", _len(3)),
    # --- plant: nominal (known to observer and controller) and actual (simulated) -----
    **_plant_block("plant.nominal", 1.0, 1.0, 0.025, 1.6, 1.0, 10.0, "nominal"),
    **_plant_block("plant.actual", 1.2, 1.1, 0.0275, 1.76, 1.05, 9.5, "actual"),
    "plant.actual.mass_scale": Field(
        [], "-", "with robot.urdf: factor on the mass and inertia of each moving link of the actual arm (empty: all 1)", positive
    ),
    "plant.actual.payload": Field(
        0.0, "kg", "with robot.urdf: a point mass at the end-effector origin of the actual arm (unknown to the controller)", nonnegative
    ),
    "plant.friction.viscous": per_joint([3.0, 1.0], "N m s/rad", "viscous friction per joint, joint side (tau_f, Sec. 5.2)", nonnegative),
    "plant.friction.coulomb": per_joint([0.8, 1.1], "N m", "Coulomb friction per joint, joint side (tau_f, Sec. 5.2)", nonnegative),
    "plant.friction.v_smooth": Field(0.01, "rad/s", "sign(v) is simulated as tanh(v / v_smooth)", positive),
    "plant.disturbance.tau_cos": per_joint([-2.0, 0.0], "N m", "torque disturbance: tau_d = a cos(w t) + b sin(w t), a per joint"),
    "plant.disturbance.tau_sin": per_joint([0.0, 2.0], "N m", "torque disturbance: b per joint"),
    "plant.disturbance.tau_freq": per_joint([2.0, 1.0], "rad/s", "torque disturbance: w per joint"),
    "plant.disturbance.u_cos": per_joint([-0.7, 0.0], "V", "voltage disturbance: u_e = a cos(w t) + b sin(w t), a per motor"),
    "plant.disturbance.u_sin": per_joint([0.0, 0.5], "V", "voltage disturbance: b per motor"),
    "plant.disturbance.u_freq": per_joint([3.0, 2.0], "rad/s", "voltage disturbance: w per motor"),
    "plant.disturbance.scale": Field(1.0, "-", "common factor on tau_d and u_e", nonnegative),
    # --- environment ------------------------------------------------------------------
    "environment.model": Field(
        "kelvin_voigt",
        "-",
        "the contact model of the wall (a registered one, anic.scenario.registry.ENVIRONMENTS): kelvin_voigt (a spring with a damper) or hunt_crossley",
        None,
        ENVIRONMENTS.names,
    ),
    "environment.x_e": Field(
        1.3,
        "m",
        "wall position along its normal (the paper's x); F_e = K_e (normal . X - x_e) for normal . X >= x_e (Step 1); the controllers are told controller.x_e_nominal",
        None,
    ),
    "environment.normal": Field(
        [],
        "-",
        "normal of the wall plane, pointing into the wall, in task coordinates (empty: the first task axis, the paper's x); "
        "a direction: resolve scales it to unit length (config.toml holds the unit vector); force is regulated along it, position along the plane",
        None,
    ),
    "environment.K_e": Field(2000.0, "N/m", "wall stiffness (Step 1); the controllers are told controller.K_e_nominal", positive),
    "environment.B_e": Field(
        0.0, "N s/m", "wall damping: F_e = max(K_e p + B_e p_dot, 0) for penetration p > 0 (ours; 0 in the paper)", nonnegative
    ),
    "environment.mu": Field(
        0.0,
        "-",
        "Coulomb friction along the surface, mu F_n tanh(|v_t|/v_smooth) against the sliding velocity v_t (ours; 0 in the paper)",
        nonnegative,
    ),
    "environment.v_smooth": Field(0.01, "m/s", "sign(v_t) of the surface friction is simulated as tanh(|v_t| / v_smooth)", positive),
    "environment.edge_t1": Field(
        [],
        "m",
        "a surface that ends: it exists for t1 >= this (t1 the first tangent of the wall's frame, the paper's y), reached over "
        "environment.edge_width (anic.world.contact.Edged); empty: it does not end",
        lambda v: None if len(v) <= 1 else "must be empty or one number",
    ),
    "environment.edge_width": Field(0.005, "m", "width of the smooth step at the surface's end (environment.edge_t1)", positive),
    # --- reference --------------------------------------------------------------------
    "reference.path": Field(
        "circle",
        "-",
        "task-space path: circle (Cases 1-2: one sine per task axis), lemniscate (Case 3, Eq. 87), plane_circle (a circle in any plane) or csv (a file)",
        None,
        ("circle", "lemniscate", "plane_circle", "csv"),
    ),
    "reference.circle.amplitude": Field(1.6, "m", "X_r = A [sin(w t + p1), sin(w t + p2)]", positive),
    "reference.circle.omega": Field(0.4, "rad/s", "circle angular rate w", None),
    "reference.circle.phase": per_axis([-_PI / 6, _PI / 3], "rad", "circle phases p1, p2"),
    "reference.lemniscate.scale": Field(math.sqrt(2.0), "m", "lemniscate half-width a in X_r1 = a cos s / (sin^2 s + 1) + x0", positive),
    "reference.lemniscate.time_scale": Field(2 * _PI, "s/rad", "s = t / time_scale (the paper's t / (2 pi))", positive),
    "reference.lemniscate.offset": per_axis(
        [0.25, 0.8], "m", "lemniscate centre (x0, y0); lost with Eq. 87, our choice (docs/paper-deviations.md)"
    ),
    "reference.plane_circle.center": Field([], "m", "centre of the circle, one number per task axis (path = plane_circle)", None),
    "reference.plane_circle.radius": Field(0.1, "m", "radius of the circle (path = plane_circle)", positive),
    "reference.plane_circle.normal": Field(
        [0.0, 0.0, 1.0], "-", "normal of the circle's plane in 3-D task coordinates (ignored for a 2-D task; path = plane_circle)", _len(3)
    ),
    "reference.plane_circle.omega": Field(0.4, "rad/s", "angular rate along the circle (path = plane_circle)", None),
    "reference.plane_circle.phase": Field(0.0, "rad", "angle on the circle at t = 0 (path = plane_circle)", None),
    "reference.csv.file": Field(
        "",
        "-",
        "CSV file, relative to the scenario file: a header line, then rows t [s], one position [m] per task axis, optionally F_d [N]; a natural cubic spline through the rows, held before the first and after the last (path = csv)",
        None,
    ),
    "reference.smooth_start": Field(0.0, "s", "if > 0, blend X_r from the initial end-effector position over this time", nonnegative),
    # --- force reference --------------------------------------------------------------
    "force.F_d": Field(50.0, "N", "desired contact force along the wall normal: F_d = F_d + amplitude sin(omega t)", None),
    "force.amplitude": Field(0.0, "N", "amplitude of the time-varying part of F_d (20 in Cases 2-3)", None),
    "force.omega": Field(2.0, "rad/s", "rate of the time-varying part of F_d", None),
    # --- initial conditions -------------------------------------------------------------
    "initial.q": per_joint([_PI / 2, _PI / 3], "rad", "initial joint positions q(0)"),
    "initial.dq": per_joint([0.0, 0.0], "rad/s", "initial joint velocities"),
    "initial.current": per_joint([0.0, 0.0], "A", "initial armature currents"),
    # --- RBF networks (Table 1) ---------------------------------------------------------
    "networks.nodes": Field(20, "-", "neurons per network (Table 1)", _pos_int),
    "networks.center_min": Field(-5.0, "-", "centres c_j = c 1, c evenly spaced in [center_min, center_max] (Table 1)", None),
    "networks.center_max": Field(5.0, "-", "upper end of the centre range", None),
    "networks.width": Field(5.0, "-", "Gaussian width delta (Eq. 2, Table 1)", positive),
    # --- observer (Sec. 3, Step 2) --------------------------------------------------------
    "observer.gains": Field(
        [120.0, 4800.0, 64000.0], "1/s, 1/s^2, 1/s^3", "output-injection gains g1, g2, g3 per joint (G of Eq. 27)", _all(_len(3), positive)
    ),
    "observer.gains_printed": Field(
        [120.0, 120.0, 120.0], "1/s, 1/s^2, 1/s^3", "the paper's G (used when fixes.observer_gains = false)", _all(_len(3), positive)
    ),
    "observer.k_W": Field(
        20.0, "-", "observer learning rate k_Wo in the g3^2-normalised law (D3, D23; Table 1's 0.2 is the as_printed value)", nonnegative
    ),
    "observer.gamma": Field(0.05, "-", "observer e-modification gain gamma (Eq. 34)", nonnegative),
    "observer.inputs": Field(
        "scaled",
        "-",
        "network input: scaled (angles wrapped to ±pi and divided by pi, velocities / 2 rad/s, currents / 10 A; D23) or raw (x1, x̂2, x̂3) as in Table 1",
        None,
        ("raw", "scaled"),
    ),
    # --- controller (Sec. 4, Steps 3-4) ---------------------------------------------------
    "controller.kind": Field(
        "anic",
        "-",
        "the closed loop that run, montecarlo and tune build: the NAO + ANIC (anic) or a baseline of anic compare "
        "(anic_hgo, impedance_ct, hybrid_pi, force_pi; their gains: the baselines.* keys); any registered controller "
        "(anic.scenario.registry.CONTROLLERS)",
        None,
        CONTROLLERS.names,
    ),
    "controller.design": Field(
        "manual",
        "-",
        "where the gains come from (default: auto on a URDF arm, manual on the paper's two-link arm): auto = designed from the nominal model (K_c1, K_c2, rho_c1, rho_c2, the boundary "
        "layers, Lambda, the observer's poles, baselines.lambda_ref; anic.scenario.design, docs/own-arm.md) for every one "
        "of those keys the scenario does not set; manual = "
        "the schema's defaults (the paper's Table 1) for the keys not set. Gains a base scenario wrote for another arm "
        "(another robot.urdf) are not inherited",
        None,
        ("auto", "manual"),
    ),
    "controller.designed": Field(
        [],
        "-",
        "written by resolve, read by nobody: the keys controller.design = auto computed (a saved scenario's list is kept, less the keys --set overrides)",
        lambda v: None if all(k in SCHEMA for k in v) else "must list scenario keys (it is written by resolve)",
        items="string",
    ),
    "controller.q_rest": Field(
        [],
        "rad",
        "a redundant arm (more joints than task coordinates, D30): the posture its null-space term holds, one number per joint; "
        "empty: initial.q (unused on a square arm)",
        None,
    ),
    "controller.K_null": Field(
        [],
        "N m/rad",
        "a redundant arm (D30): the null-space posture stiffness per joint, damped critically; empty: (2 rad/s)^2 times the "
        "nominal joint inertia M0_ii(q_rest) (unused on a square arm)",
        nonnegative,
    ),
    "controller.K_e_nominal": Field(
        2000.0,
        "N/m",
        "the wall stiffness every controller is told (the plant's is environment.K_e); when the scenario does not set it, "
        "environment.K_e as written (before any Monte Carlo draw); the start of the ANIC's estimate (D25)",
        positive,
    ),
    "controller.x_e_nominal": Field(
        1.3,
        "m",
        "the wall position every controller is told (the plant's is environment.x_e); when the scenario does not set it, "
        "environment.x_e as written (before any Monte Carlo draw)",
        None,
    ),
    "controller.normal_nominal": Field(
        [],
        "-",
        "the wall normal every controller is told, and the frame the loop works in (n, t1, t2; the plant's wall is "
        "environment.normal); when the scenario does not set it, environment.normal as written (before any Monte Carlo draw); "
        "empty: the first task axis; stored at unit length",
        None,
    ),
    # --- actuators and sensors (realism options; all off in the paper's presets) ---------
    "actuator.voltage_limit": Field(0.0, "V", "saturate each armature voltage to +-limit (0 = unlimited)", nonnegative),
    "actuator.current_limit": Field(0.0, "A", "drive current limit: the voltage is cut back so |I| <= limit (0 = unlimited)", nonnegative),
    "actuator.delay_samples": Field(
        0, "samples", "control delay: u computed at t_k is applied at t_(k+d) (0 or more)", lambda v: None if v >= 0 else "must be >= 0"
    ),
    "sensors.encoder_counts": Field(
        0, "counts/turn", "quantise measured q to 2 pi / counts (0 = ideal)", lambda v: None if v >= 0 else "must be >= 0"
    ),
    "sensors.q_noise_std": Field(0.0, "rad", "std of Gaussian noise on measured q", nonnegative),
    "sensors.force_noise_std": Field(0.0, "N", "std of Gaussian noise on measured F_e", nonnegative),
    "sensors.force_filter_tau": Field(0.0, "s", "first-order low-pass on measured F_e (0 = none)", nonnegative),
    "sensors.seed": Field(0, "-", "seed of the sensor noise (same seed, same noise)", lambda v: None if v >= 0 else "must be >= 0"),
    # --- corrections ------------------------------------------------------------------
    **{f"fixes.{k}": Field(True, "-", v) for k, v in FIXES.items()},
    # --- the baselines' design parameters (``anic.control.baselines``; their gains follow from these) ---
    "baselines.pole": Field(
        0.0, "rad/s", "impedance_ct, hybrid_pi: free-space triple pole p of every task axis (0 = controller.Lambda_free)", nonnegative
    ),
    "baselines.force_pole": Field(15.0, "rad/s", "impedance_ct, hybrid_pi: triple pole p_f of the force loop in contact", positive),
    "baselines.current_bandwidth": Field(
        300.0, "rad/s", "impedance_ct, hybrid_pi: double pole of the PI current loop on the nominal motor", positive
    ),
    "baselines.hgo_pole": Field(60.0, "rad/s", "anic_hgo, impedance_ct, hybrid_pi: double pole 1/eps of the high-gain observer", positive),
    "baselines.lambda_ref": Field(
        1.6, "kg", "hybrid_pi: apparent mass along the wall normal for which the force gains are designed", positive
    ),
    # --- gain tuning (``anic tune``, docs/tuning.md; ignored by ``anic run``) ---
    "tune.keys": Field(
        [],
        "-",
        "what to tune, one search dimension each: KEY=[lo, hi] (the value; every element of a list key), "
        "KEY[j]=[lo, hi] (element j), KEY*=[lo, hi] (a factor on the scenario's value); log scale if lo > 0; "
        "empty: the controller's default set (docs/tuning.md)",
        None,
        items="string",
    ),
    "tune.weights": Field(
        ["rms_pos_err_free_m=1", "rms_force_err_contact_N=1", "rms_orient_err_free_rad=1", "voltage_excess=1", "rms_voltage_step_V=0.1"],
        "-",
        "objective terms METRIC=WEIGHT: a run scores the sum of weight * metric / scale (scales in docs/tuning.md)",
        None,
        items="string",
    ),
    "tune.quantile": Field(
        0.9,
        "-",
        "the objective of a candidate is this quantile of its runs' scores over the training draws",
        lambda v: None if 0 <= v <= 1 else "must be in [0, 1]",
    ),
    "tune.draws": Field(8, "-", "training draws K: plants from montecarlo.perturb, the same for every candidate", _pos_int),
    "tune.heldout": Field(
        64, "-", "held-out draws M for the report (never seen while tuning)", lambda v: None if v >= 0 else "must be >= 0"
    ),
    "tune.population": Field(
        16, "-", "CMA-ES population (candidates per generation)", lambda v: None if v >= 2 else "must be an integer >= 2"
    ),
    "tune.sigma": Field(
        0.2,
        "-",
        "initial CMA-ES step size in the unit box of the search space (the bounds map to [0, 1])",
        lambda v: None if 0 < v <= 1 else "must be in (0, 1]",
    ),
    "tune.seed": Field(0, "-", "seed of the search (CMA-ES samples) and of the draws", lambda v: None if v >= 0 else "must be >= 0"),
    "tune.divergence_penalty": Field(
        1000.0,
        "-",
        "score of a diverged run at t = T (rising to twice this for a divergence at t = 0); an empty metric window scores this",
        positive,
    ),
    "tune.voltage_limit": Field(
        0.0,
        "V",
        "for the voltage_excess term: voltages above this count (0 = actuator.voltage_limit; the term is 0 if both are 0)",
        nonnegative,
    ),
    # --- Monte Carlo studies (``anic montecarlo``, docs/montecarlo.md; ignored by ``anic run``) ---
    "montecarlo.perturb": Field(
        [],
        "-",
        "perturbations KEY*=DIST, KEY+=DIST or KEY=DIST, DIST uniform(lo, hi) or normal(mean, std[, lo, hi]); --perturb adds to them",
        None,
        items="string",
    ),
    "montecarlo.seed": Field(
        0,
        "-",
        "seed of the study: the j-th perturbation of run i draws from numpy SeedSequence(seed, spawn_key=(i, j))",
        lambda v: None if v >= 0 else "must be >= 0",
    ),
    "montecarlo.success_pos_m": Field(0.02, "m", "success needs rms_pos_err_free_m <= this (and no divergence)", positive),
    "montecarlo.success_force_N": Field(2.5, "N", "success needs rms_force_err_contact_N <= this (and no divergence)", positive),
    "montecarlo.vary_sensor_seed": Field(
        False, "-", "give run i its own sensors.seed (drawn from SeedSequence(seed, spawn_key=(i,))) instead of the scenario's"
    ),
}


#: The presets (``presets/*.toml``), in the order ``anic presets`` lists them.
PRESETS = (
    "case1",
    "case2",
    "case3",
    "case1_realistic",
    "case1_payload",
    "case1_stiff_wall",
    "case1_soft_wall",
    "light_arm",
    "planar3",
    "puma3",
    "puma6",
    "panda",
)

#: Keys that hold a file path; in a scenario file they are relative to the file's folder.
PATH_KEYS = ("robot.urdf", "reference.csv.file")


def _declare(entry: ControllerEntry | ObserverEntry | EnvironmentEntry | ForceLawEntry) -> None:
    """A registration's own keys join the schema (a key is declared once)."""
    taken = [key for key in entry.fields if key in SCHEMA]
    if taken:
        raise ValueError(f"{entry.name}: the keys {taken} are already declared")
    for key, f in entry.fields.items():
        if not isinstance(f, Field):
            raise TypeError(f"{entry.name}: {key!r} must be declared as a Field, got {type(f).__name__}")
        SCHEMA[key] = f


def _undeclare(entry: ControllerEntry | ObserverEntry | EnvironmentEntry | ForceLawEntry) -> None:
    for key in entry.fields:
        SCHEMA.pop(key, None)


for _registry in (CONTROLLERS, OBSERVERS, ENVIRONMENTS, FORCE_LAWS):
    _registry.on_register(_declare, _undeclare)


def variant_name(cfg: dict[str, Any]) -> str:
    """``corrected`` (every ``fixes.*`` true and the default contact law), ``as_printed`` (all false and
    the printed law) or ``custom``."""
    on = [bool(cfg[f"fixes.{k}"]) for k in FIXES]
    law = cfg.get("controller.force_law")
    if all(on) and law == SCHEMA["controller.force_law"].default:
        return "corrected"
    return "as_printed" if not any(on) and law == "printed" else "custom"


def unknown(key: str) -> ConfigError:
    """The error for a key that is not in the schema: a renamed key's message, or a near miss."""
    if key in RENAMED:
        return ConfigError(key, RENAMED[key])
    hint = difflib.get_close_matches(key, SCHEMA.keys(), n=1, cutoff=0.6)
    extra = f" (did you mean `{hint[0]}`?)" if hint else "; `anic config case1` lists every key"
    return ConfigError(key, f"unknown key{extra}")


class Each(float):
    """A per-joint key given one number: that number for every joint (:func:`expand`)."""


def expand(cfg: dict[str, Any], n: int, d: int | None = None) -> None:
    """Replace every per-joint value given as one number (:class:`Each`) by a list of ``n`` of it
    (``d`` of it for a per-task-axis key; d = n unless given)."""
    for key, v in cfg.items():
        if isinstance(v, Each):
            axis = key in SCHEMA and SCHEMA[key].per_axis
            cfg[key] = [float(v)] * (n if d is None or not axis else d)


def coerce(key: str, value: Any) -> Any:
    """Check the type of ``value`` against the key's default and its field check; return it normalised."""
    field = SCHEMA[key]
    d = field.default
    out: Any

    def number(x, what):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise ConfigError(key, f"expected {what}, got {x!r} ({type(x).__name__})")
        try:
            out = float(x)
        except OverflowError:  # an int beyond the float range
            raise ConfigError(key, f"must be finite, got an integer of {len(str(abs(x)))} digits") from None
        if not math.isfinite(out):
            raise ConfigError(key, f"must be finite, got {x!r}")
        return out

    if isinstance(d, bool):
        if not isinstance(value, bool):
            raise ConfigError(key, f"expected true or false, got {value!r}")
        out = value
    elif isinstance(d, int):
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise ConfigError(key, f"expected an integer, got {value!r}")
        out = value
    elif isinstance(d, float):
        out = number(value, "a number")
    elif isinstance(d, str):
        if not isinstance(value, str):
            raise ConfigError(key, f"expected a string, got {value!r}")
        allowed = field.allowed()
        if allowed is not None and value not in allowed:
            hint = difflib.get_close_matches(value, allowed, n=1, cutoff=0.6)
            raise ConfigError(
                key, f"must be one of {', '.join(allowed)}; got {value!r}" + (f" (did you mean {hint[0]!r}?)" if hint else "")
            )
        out = value
    elif isinstance(d, list) and field.items == "string":
        if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
            raise ConfigError(key, f'expected a list of strings like ["plant.actual.m1*=uniform(-0.3, 0.3)"], got {value!r}')
        out = list(value)
    elif isinstance(d, list) and field.per_joint and not isinstance(value, list):
        out = Each(number(value, "a number (the same for every joint) or a list of numbers, one per joint"))
    elif isinstance(d, list):
        if not isinstance(value, list):
            raise ConfigError(key, f"expected a list of numbers{', one per joint' if field.per_joint else ''}, got {value!r}")
        out = [number(x, "a list of numbers") for x in value]
    else:  # pragma: no cover - schema bug
        raise TypeError(key)
    if field.check is not None:
        msg = field.check(out)
        if msg:
            raise ConfigError(key, f"{msg}, got {value!r}")
    return out
