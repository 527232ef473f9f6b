"""The built-in blocks and how a scenario builds them: one registration each (:mod:`anic.scenario.registry`).

A factory gets :class:`~anic.scenario.parts.Nominal` (what every block is told: the nominal arm and
motors, the wall as told, n, dt) and the scenario keys its registration declares in ``reads``.

To add a controller, write its block (a subclass of :class:`anic.control.blocks.Controller`) in one
file and register it here (or from your own code)::

    CONTROLLERS.register(ControllerEntry(
        name="my_pd", doc="a joint PD", observer="hgo", measured_current=True,
        reads=("my_pd.",), fields={"my_pd.gain": Field(50.0, "V/rad", "the PD gain", positive)},
        make=lambda nom, keys: MyPD(nom.robot, keys["my_pd.gain"])))

after which ``controller.kind = "my_pd"`` works in ``run``, ``compare``, ``montecarlo`` and ``tune``
(docs/architecture.md has the worked example the tests run).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax.numpy as jnp

from ..control.baselines import ForcePI, HighGainObserver, HybridPI, ImpedanceCT
from ..control.controller import ANIC
from ..control.laws import PrintedLaw, RobustLaw, StiffnessLaw
from ..control.observer import NAO
from ..errors import ConfigError
from ..world.contact import Edged, Environment, HuntCrossley, KelvinVoigt
from .parts import Nominal, Scene, arr, layer, rbf, scene, tilted
from .registry import (
    CONTROLLERS,
    ENVIRONMENTS,
    FORCE_LAWS,
    OBSERVERS,
    ControllerEntry,
    EnvironmentEntry,
    ForceLawEntry,
    Keys,
    ObserverEntry,
)
from .schema import FIXES, Field, nonnegative, per_axis, per_joint, positive

__all__ = ["controller", "environment", "free_pole", "observer"]


# --------------------------------------------------------------------------- the NAO and the ANIC (the paper)


def from_keys(cls: type, keys: Keys, **given: Any) -> Any:
    """``cls(**given, **params)``: every other field of the block class ``cls`` from the scenario key
    ``controller.<field name>`` (a block's field takes its key's last segment as its name; the default
    lives in the key's :class:`~anic.scenario.schema.Field` only)."""
    params = {f.name: arr(keys[k]) for f in dataclasses.fields(cls) if f.name not in given and (k := f"controller.{f.name}") in keys}
    return cls(**given, **params)


#: The ANIC's own keys (what every controller is told, controller.kind, design and *_nominal, stays in the schema)
_ANIC_FIELDS = {
    "controller.force_law": Field(
        "robust",
        "-",
        "the ANIC's contact law, its normal-force channel (anic.scenario.registry.FORCE_LAWS, docs/architecture.md): robust "
        "(D28/D29: a bounded force gain, a damping scheduled on a wall fit, the mode from the measured force), stiffness "
        "(D25, the 0.5 release: Lambda_x scaled by a stiffness estimate, a force integral) or printed (Eq. 44 with the mode of D13)",
        None,
        FORCE_LAWS.names,
    ),
    "controller.Lambda_free": per_axis([10.0, 10.0], "1/s", "Lambda in free space (Eq. 42, Step 3)", positive),
    "controller.Lambda_contact": per_axis(
        [0.1, 10.0],
        "m/(N s) on x, 1/s on y",
        "Lambda in contact (Eq. 42, Step 3); the stiffness law scales Lambda_x by K_e_nominal / K_e_hat (D25), the robust law "
        "keeps it along the wall only",
        positive,
    ),
    "controller.K_c1": per_axis([500.0, 500.0], "N s/m", "K_c1 in the virtual control alpha (Eq. 50)", positive),
    "controller.K_c2": per_joint([15.0, 15.0], "V/A", "K_c2 in the voltage law (Eq. 64)", positive),
    "controller.rho_c1": Field(20.0, "N", "robust gain rho_c1 (Eq. 55)", nonnegative),
    "controller.rho_c2": Field(20.0, "V", "robust gain rho_c2 (Eq. 70)", nonnegative),
    "controller.layer_gain1": Field(
        400.0,
        "N s/m",
        "gain of u_c1 inside its boundary layer, rho_c1/eps1 (fixes.boundary_layer, D8): eps1 = rho_c1 / layer_gain1",
        positive,
    ),
    "controller.layer_gain2": Field(
        20.0, "V/A", "gain of u_c2 inside its boundary layer, rho_c2/eps2 (fixes.boundary_layer, D8): eps2 = rho_c2 / layer_gain2", positive
    ),
    "controller.k_W1": Field(0.2, "-", "learning rate of W1 (Eq. 56, Table 1)", nonnegative),
    "controller.k_W2": Field(0.15, "-", "learning rate of W2 (Eq. 71, Table 1)", nonnegative),
    "controller.delta_W1": Field(
        1.0,
        "-",
        "leakage delta_W1 (Eq. 56; not given in the paper; D16): |W1| <= sqrt(N) sup|z1| / delta_W1, forgetting time "
        "1/(k_W1 delta_W1) (0.12: 0.01)",
        nonnegative,
    ),
    "controller.delta_W2": Field(
        1.0,
        "-",
        "leakage delta_W2 (Eq. 71; not given in the paper; D16): |W2| <= sqrt(N) sup|z2| / delta_W2, forgetting time "
        "1/(k_W2 delta_W2) (0.12: 0.01)",
        nonnegative,
    ),
    "controller.tau_force": Field(
        0.05, "s", "decay time of the force-reference offset after contact entry (fixes.force_ramp; the robust law has its own)", positive
    ),
    "controller.tau_phi": Field(0.01, "s", "filter time constant of the derivative inside phi_alpha (Eq. 62)", positive),
    "controller.tau_switch": Field(
        0.02, "s", "fade time of the reference velocity and the exit position error at a mode switch (fixes.bumpless_switch, D24)", positive
    ),
    "controller.position_integral": Field(
        0.25,
        "-",
        "kappa_I: integral action on z1 along the axes not in contact, z1 += kappa_I Lambda_free^2 int E* dt (ours, D31: removes "
        "the constant offset a model error such as gravity leaves; 1/4 places both error poles at -Lambda/2); 0: none",
        nonnegative,
    ),
    "controller.integral_band": Field(
        0.01,
        "m (rad on orientation axes)",
        "the position integral (controller.position_integral, D31) grows only while |E*| is within this band along the axis "
        "(conditional integration: no wind-up in a start transient or a lost contact)",
        positive,
    ),
    "controller.tau_stiffness": Field(
        0.05,
        "s",
        "the stiffness and robust laws: averaging time of the wall-stiffness estimate (D25) and of the touch-point wall fit (D28)",
        positive,
    ),
    "controller.tau_velocity": Field(
        0.005,
        "s",
        "the stiffness and robust laws: in contact along the wall normal, the velocity in z1 is J x_hat2 corrected toward the finite "
        "difference of the measured position, low-passed with this time constant (0 = off; D25)",
        nonnegative,
    ),
}

_STIFFNESS_FIELDS = {
    "controller.force_integral": Field(
        20.0,
        "1/s",
        "the stiffness law: integral gain of the force error in contact, z1_x = -x_dot + Lambda_x (e_f + k_I int e_f) (D25)",
        nonnegative,
    ),
}

_in_unit = lambda v: None if 0.0 <= v <= 1.0 else "must be in [0, 1]"
_ROBUST_FIELDS = {
    "controller.force_gain": Field(
        1.8,
        "N/N",
        "the robust law: G, the proportional force gain along the normal; P_f = G - force_feedthrough is the net one (D28)",
        nonnegative,
    ),
    "controller.force_feedthrough": Field(
        1.0,
        "-",
        "the robust law: share c of the measured normal force fed forward in alpha (1 - c: of F_ref; the paper's 1, Eq. 50)",
        _in_unit,
    ),
    "controller.damping_ratio": Field(
        0.45,
        "-",
        "the robust law: damping ratio of the arm-on-wall mode, K_n = clip(2 zeta sqrt((1 + P_f) K_e_hat m_n) - beta (1 + P_f) B_e_hat, "
        "K_contact, K_c1) (D28b); 0: K_n = K_contact",
        nonnegative,
    ),
    "controller.damping_credit": Field(
        0.5, "-", "the robust law: share beta of the wall's own estimated damping credited against K_n (D28b)", nonnegative
    ),
    "controller.K_contact": Field(10.0, "N s/m", "the robust law: the lower bound of K_n, the normal damping in contact (D28b)", positive),
    "controller.integral_ratio": Field(
        0.3,
        "-",
        "the robust law: the force integral's gain as this share of its Routh bound, G k_f = kappa K_n (1 + P_f) / m_n (D28c); "
        "0: k_f = contact_integral",
        nonnegative,
    ),
    "controller.contact_integral": Field(10.0, "1/s", "the robust law: k_f when controller.integral_ratio = 0", nonnegative),
    "controller.force_rate_ff": Field(
        1.0, "-", "the robust law: share of dF_d/dt / K_e_hat fed forward as the normal reference velocity in contact (D28d)", nonnegative
    ),
    "controller.tau_force_ramp": Field(
        0.1, "s", "the robust law: decay time of the force-reference offset after an entry (controller.tau_force otherwise)", positive
    ),
    "controller.force_taps": Field(
        3,
        "samples",
        "the robust law: the normal force loop reads the binomial mean of the latest 1, 2 or 3 measured normal forces (1: F_e; "
        "2: (F_k + F_k-1)/2; 3: (F_k + 2 F_k-1 + F_k-2)/4): from 2 no gain at the Nyquist frequency (D28f)",
        lambda v: None if v in (1, 2, 3) else "must be 1, 2 or 3",
    ),
    "controller.push_following": Field(
        1.0,
        "-",
        "the robust law: share of the estimated push feedthrough g_hat (the share of a push step the measured force shows one sample "
        "later) that raises the normal damping, K_n = min(K_sched (1 + P_f g)/(1 - g), K_c1) (D28g); 0: off",
        _in_unit,
    ),
    "controller.contact_force_on": Field(
        5.0, "N", "the robust law and force_pi: contact is entered at a measured normal force >= this (D29)", positive
    ),
    "controller.contact_force_off": Field(
        1.0, "N", "the robust law and force_pi: contact is lost when the measured normal force stays below this ... (D29)", nonnegative
    ),
    "controller.contact_lost_time": Field(0.1, "s", "the robust law and force_pi: ... for this long (D29)", nonnegative),
    "controller.search_speed": Field(
        0.05,
        "m/s",
        "the robust law: speed of the guarded approach while the force is lost, and of the normal reference's cap after a loss (D29)",
        nonnegative,
    ),
    "controller.withdraw_lead": Field(
        0.02,
        "s",
        "the robust law: the reference withdraws once it will be behind the arm within this time, x_r + v_r tau_w < x (D29 since "
        "0.13; 0: the sign of x_r - x, as until 0.12)",
        nonnegative,
    ),
}

FORCE_LAWS.register(
    ForceLawEntry(
        name="robust",
        doc="the robust contact law (D28, D29; the default)",
        make=lambda keys: from_keys(RobustLaw, keys),
        reads=(*_ROBUST_FIELDS, "controller.tau_stiffness", "controller.tau_velocity"),
        fields=_ROBUST_FIELDS,
    )
)
FORCE_LAWS.register(
    ForceLawEntry(
        name="stiffness",
        doc="the 0.5 release's contact law: Lambda_x scaled by a stiffness estimate, a force integral, the mode following the arm (D25)",
        make=lambda keys: from_keys(StiffnessLaw, keys),
        reads=(*_STIFFNESS_FIELDS, "controller.tau_stiffness", "controller.tau_velocity"),
        fields=_STIFFNESS_FIELDS,
    )
)
FORCE_LAWS.register(
    ForceLawEntry(
        name="printed",
        doc="Eq. (44)'s contact law as printed, with the mode latched on the told wall (D13)",
        make=lambda keys: PrintedLaw(),
        reads=(),
    )
)


def _fix(keys: Keys, name: str) -> bool:
    return bool(keys[f"fixes.{name}"])


def _anic(nom: Nominal, keys: Keys, *, controller_learn: bool = True, robust: bool = True) -> ANIC:
    n, d = nom.n, len(keys["controller.Lambda_free"])  # joints, task coordinates (d < n: a redundant arm)
    if nom.posture is not None and not _fix(keys, "coupling_term"):
        raise ConfigError(
            "fixes.coupling_term",
            f"the printed coupling term J⁻ᵀ ẑ1 (Eq. 64, D5) needs a square Jacobian; this arm has {n} joints for {d} task "
            "coordinates (a redundant arm, D30): keep fixes.coupling_term = true",
        )
    law = FORCE_LAWS[keys["controller.force_law"]]
    return from_keys(
        ANIC,
        keys,
        robot=nom.robot,
        K_T=nom.motor.K_T,
        eps1=arr(layer(keys["controller.rho_c1"], keys["controller.layer_gain1"])),
        eps2=arr(layer(keys["controller.rho_c2"], keys["controller.layer_gain2"])),
        net1=rbf(keys, 3 * d),
        net2=rbf(keys, 3 * n + 3 * d),
        wall=nom.wall,
        weight_share=arr(0.0),  # set from the start pose by the build (ANIC.at_pose)
        law=law.make(keys.view(law.reads, f"contact law {law.name!r}")),
        posture=nom.posture,
        **{
            k: _fix(keys, k)
            for k in ("w2_sign", "coupling_term", "ref_velocity_contact", "force_ramp", "boundary_layer", "bumpless_switch")
        },
        learn=controller_learn,
        robust=robust,
    )


def _nao(nom: Nominal, keys: Keys, *, observer_learn: bool = True) -> NAO:
    gains = keys["observer.gains"] if _fix(keys, "observer_gains") else keys["observer.gains_printed"]
    return NAO(
        robot=nom.robot,
        motor=nom.motor,
        gains=arr(gains),
        k_W=arr(keys["observer.k_W"]),
        gamma=arr(keys["observer.gamma"]),
        net=rbf(keys, 3 * nom.n),
        motor_model=_fix(keys, "observer_motor_model"),
        update_law=_fix(keys, "observer_update_law"),
        learn=observer_learn,
        scaled_inputs=keys["observer.inputs"] == "scaled",
    )


_ANIC_READS = (*_ANIC_FIELDS, "networks.", *(f"fixes.{k}" for k in FIXES if not k.startswith("observer_")))
_NAO_READS = ("observer.", "networks.", "fixes.observer_gains", "fixes.observer_motor_model", "fixes.observer_update_law")

#: default search space of the ANIC's gains (``anic tune``, docs/tuning.md)
_ANIC_TUNE = (
    "controller.K_c1*=[0.1, 10]",
    "controller.K_c2*=[0.1, 10]",
    "controller.Lambda_free*=[0.2, 5]",
    "controller.Lambda_contact*=[0.2, 5]",
    "controller.rho_c1*=[0.1, 10]",
    "controller.rho_c2*=[0.1, 10]",
    "controller.layer_gain1*=[0.1, 10]",
    "controller.layer_gain2*=[0.1, 10]",
    "controller.k_W1*=[0.1, 10]",
    "controller.k_W2*=[0.1, 10]",
    "controller.force_integral*=[0.1, 10]",
    "controller.tau_velocity*=[0.2, 5]",
)
_NAO_TUNE = ("observer.gains*=[0.3, 3]", "observer.k_W*=[0.1, 10]")
_HGO_TUNE = ("baselines.hgo_pole=[15, 400]",)
_BASELINE_TUNE_FREE = ("baselines.pole=[2, 60]", "baselines.current_bandwidth=[50, 2000]", *_HGO_TUNE)
_BASELINE_TUNE = ("baselines.pole=[2, 60]", "baselines.force_pole=[3, 60]", "baselines.current_bandwidth=[50, 2000]", *_HGO_TUNE)

OBSERVERS.register(ObserverEntry(name="nao", doc="the neuro-adaptive observer (Eqs. 25-34)", make=_nao, reads=_NAO_READS, tune=_NAO_TUNE))
CONTROLLERS.register(
    ControllerEntry(
        name="anic",
        doc="corrected NAO + ANIC (default)",
        make=_anic,
        reads=_ANIC_READS,
        observer="nao",
        tune=_ANIC_TUNE + _NAO_TUNE,
        fields=_ANIC_FIELDS,
    )
)


# --------------------------------------------------------------------------- the baselines (anic.control.baselines)


def _hgo(nom: Nominal, keys: Keys) -> HighGainObserver:
    """The high-gain observer: a double pole at −``baselines.hgo_pole`` (a1 = 2, a2 = 1, ε = 1/pole)."""
    return HighGainObserver(robot=nom.robot, motor=nom.motor, a1=arr(2.0), a2=arr(1.0), eps=arr(1.0 / keys["baselines.hgo_pole"]))


def free_pole(cfg: Any, pole=None):
    """The baselines' free-space pole [rad/s] per axis: ``pole``, else ``baselines.pole``, else
    ``controller.Lambda_free`` (so that both schemes ask for the same tracking bandwidth)."""
    if pole is None:
        pole = cfg["baselines.pole"] or cfg["controller.Lambda_free"]
    return arr(pole) * jnp.ones(len(cfg["controller.Lambda_free"]))  # one per task coordinate


def _impedance_ct(nom: Nominal, keys: Keys) -> ImpedanceCT:
    return ImpedanceCT.design(
        nom.robot,
        nom.motor,
        nom.wall,
        pole=free_pole(keys),
        force_pole=arr(keys["baselines.force_pole"]),
        K_e=nom.wall.K_e,
        current_bandwidth=keys["baselines.current_bandwidth"],
        tau_force=arr(keys["controller.tau_force"]),
    ).replace(posture=nom.posture)


def _hybrid_pi(nom: Nominal, keys: Keys) -> HybridPI:
    return HybridPI.design(
        nom.robot,
        nom.motor,
        nom.wall,
        pole=free_pole(keys),
        force_pole=arr(keys["baselines.force_pole"]),
        lambda_ref=arr(keys["baselines.lambda_ref"]),
        K_e=nom.wall.K_e,
        current_bandwidth=keys["baselines.current_bandwidth"],
        tau_force=arr(keys["controller.tau_force"]),
    ).replace(posture=nom.posture)


def _force_pi(nom: Nominal, keys: Keys) -> ForcePI:
    return ForcePI.design(
        nom.robot,
        nom.motor,
        pole=free_pole(keys),
        K_e=nom.wall.K_e,
        lambda_ref=arr(keys["baselines.lambda_ref"]),
        hgo_pole=arr(keys["baselines.hgo_pole"]),
        current_bandwidth=keys["baselines.current_bandwidth"],
        tau_force=arr(keys["controller.tau_force"]),
        F_on=arr(keys["controller.contact_force_on"]),
        F_off=arr(keys["controller.contact_force_off"]),
        t_lost=arr(keys["controller.contact_lost_time"]),
    ).replace(posture=nom.posture)


_BASELINE_READS = ("baselines.", "controller.Lambda_free", "controller.tau_force", "initial.q")
_FORCE_PI_READS = (*_BASELINE_READS, "controller.contact_force_on", "controller.contact_force_off", "controller.contact_lost_time")

OBSERVERS.register(
    ObserverEntry(
        name="hgo",
        doc="a linear high-gain observer (double pole at -baselines.hgo_pole)",
        make=_hgo,
        reads=("baselines.hgo_pole",),
        tune=_HGO_TUNE,
    )
)
CONTROLLERS.register(
    ControllerEntry(
        name="anic_hgo",
        doc="ANIC with a linear high-gain observer instead of the NAO",
        make=_anic,
        reads=_ANIC_READS,
        observer="hgo",
        tune=_ANIC_TUNE + _HGO_TUNE,
    )
)
CONTROLLERS.register(
    ControllerEntry(
        name="impedance_ct",
        doc="Hogan impedance + computed torque, PI current loop, HGO velocity",
        make=_impedance_ct,
        reads=_BASELINE_READS,
        observer="hgo",
        measured_current=True,
        tune=_BASELINE_TUNE,
    )
)
CONTROLLERS.register(
    ControllerEntry(
        name="hybrid_pi",
        doc="hybrid position/force control, PI force loop, PI current loop, HGO velocity",
        make=_hybrid_pi,
        reads=_BASELINE_READS,
        observer="hgo",
        measured_current=True,
        tune=_BASELINE_TUNE + ("baselines.lambda_ref=[0.2, 20]",),
    )
)
CONTROLLERS.register(
    ControllerEntry(
        name="force_pi",
        doc="explicit force control: PI on the force error with F_d feed-forward, computed torque along the surface, PI current loop, HGO velocity",
        make=_force_pi,
        reads=_FORCE_PI_READS,
        observer="hgo",
        measured_current=True,
        tune=_BASELINE_TUNE_FREE + ("baselines.lambda_ref=[0.2, 20]",),
    )
)


# --------------------------------------------------------------------------- environments (anic.world.contact)


_SURFACE = ("environment.x_e", "environment.K_e", "environment.B_e", "environment.mu", "environment.v_smooth")


def _surface(keys: Keys) -> dict:
    return {k.rpartition(".")[2]: arr(keys[k]) for k in _SURFACE}


def _kelvin_voigt(keys: Keys) -> KelvinVoigt:
    return KelvinVoigt(**_surface(keys))


def _hunt_crossley(keys: Keys) -> HuntCrossley:
    return HuntCrossley(**_surface(keys), exponent=arr(keys["environment.exponent"]))


ENVIRONMENTS.register(
    EnvironmentEntry(
        name="kelvin_voigt",
        doc="a spring with a damper along the normal: F = max(K_e p + B_e p_dot, 0)",
        make=_kelvin_voigt,
        reads=_SURFACE,
    )
)
ENVIRONMENTS.register(
    EnvironmentEntry(
        name="hunt_crossley",
        doc="a Hunt-Crossley wall: F = max(K_e p^n + B_e p^n p_dot, 0), K_e in N/m^n",
        make=_hunt_crossley,
        reads=(*_SURFACE, "environment.exponent"),
        fields={
            "environment.exponent": Field(
                1.5,
                "-",
                "hunt_crossley: the exponent n of F = K_e p^n + B_e p^n p_dot (1.5: Hertz); K_e in N/m^n, B_e in N s/m^(n+1)",
                positive,
            )
        },
    )
)


# --------------------------------------------------------------------------- building from a scenario


def environment(cfg: Any, turned: bool = True, sc: Scene | None = None) -> Environment:
    """The actual environment block of a resolved scenario (``environment.model``), cut off where the
    surface ends when ``environment.edge_t1`` is set (:class:`~anic.world.contact.Edged`), turned against
    the loop's frame when ``environment.normal`` is not ``controller.normal_nominal``
    (:func:`~anic.scenario.parts.tilted`; ``turned=False``: in its own frame, e.g. for its stiffness;
    ``sc``: the scene, if the caller has made it)."""
    entry = ENVIRONMENTS[cfg["environment.model"]]
    env = entry.make(Keys(cfg, entry.reads, f"environment model {entry.name!r}"))
    if cfg["environment.edge_t1"]:
        env = Edged(env, arr(cfg["environment.edge_t1"][0]), arr(cfg["environment.edge_width"]))
    return tilted(env, scene(cfg) if sc is None else sc) if turned else env


def controller(cfg: Any, nom: Nominal, **ablation):
    """``(controller block, observer block, controller entry)`` of ``controller.kind``, from what they
    are told (``nom``) and their declared keys. ``ablation``: the ANIC's build flags
    (``controller_learn``, ``robust``, ``observer_learn``), for the paper's blocks only."""
    entry = CONTROLLERS[cfg["controller.kind"]]
    obs_entry = OBSERVERS[entry.observer]
    c_flags = {k: v for k, v in ablation.items() if k in ("controller_learn", "robust")}
    o_flags = {k: v for k, v in ablation.items() if k == "observer_learn"}
    ctrl = entry.make(nom, Keys(cfg, entry.reads, f"controller {entry.name!r}"), **c_flags)
    obs = obs_entry.make(nom, Keys(cfg, obs_entry.reads, f"observer {obs_entry.name!r}"), **o_flags)
    return ctrl, obs, entry


def observer(cfg: Any, nom: Nominal, name: str):
    """The observer block ``name`` of :data:`~anic.scenario.registry.OBSERVERS` for a resolved scenario."""
    entry = OBSERVERS[name]
    return entry.make(nom, Keys(cfg, entry.reads, f"observer {entry.name!r}"))
