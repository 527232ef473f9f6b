"""The built-in blocks and how a scenario builds them: one registration each (:mod:`anic.scenario.registry`).

A factory gets :class:`~anic.scenario.parts.Nominal` (what every block is told: the nominal arm and
motors, the wall as told, n, dt) and the scenario keys its registration declares in ``reads``.

To add a controller, write its block (a subclass of :class:`anic.control.blocks.Controller`) in one
file and register it here (or from your own code)::

    CONTROLLERS.register(ControllerEntry(
        name="my_pd", doc="a joint PD", observer="hgo", measured_current=True,
        reads=("my_pd.",), fields={"my_pd.gain": Field(50.0, "V/rad", "the PD gain", _pos)},
        make=lambda nom, keys: MyPD(nom.robot, keys["my_pd.gain"])))

after which ``controller.kind = "my_pd"`` works in ``run``, ``compare``, ``montecarlo`` and ``tune``
(docs/architecture.md has the worked example the tests run).
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp

from ..control.baselines import ForcePI, HighGainObserver, HybridPI, ImpedanceCT
from ..control.controller import ANIC
from ..control.observer import NAO
from ..errors import ConfigError
from ..world.contact import Edged, Environment, HuntCrossley, KelvinVoigt, Tilted
from .parts import Nominal, arr, layer, rbf, wall_rotation
from .registry import CONTROLLERS, ENVIRONMENTS, OBSERVERS, ControllerEntry, EnvironmentEntry, Keys, ObserverEntry
from .schema import FIXES, Field, _pos

__all__ = ["controller", "environment", "free_pole", "observer"]


# --------------------------------------------------------------------------- the NAO and the ANIC (the paper)

_ANIC_KEYS = (
    "Lambda_free",
    "Lambda_contact",
    "K_c1",
    "K_c2",
    "rho_c1",
    "rho_c2",
    "k_W1",
    "k_W2",
    "delta_W1",
    "delta_W2",
    "tau_force",
    "tau_phi",
    "tau_switch",
    "tau_stiffness",
    "force_integral",
    "tau_velocity",
    "force_gain",
    "force_feedthrough",
    "damping_ratio",
    "damping_credit",
    "K_contact",
    "integral_ratio",
    "contact_integral",
    "force_rate_ff",
    "tau_force_ramp",
    "force_taps",
    "push_following",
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
    c = "controller"
    return ANIC(
        robot=nom.robot,
        K_T=nom.motor.K_T,
        **{k: arr(keys[f"{c}.{k}"]) for k in _ANIC_KEYS},
        eps1=arr(layer(keys["controller.rho_c1"], keys["controller.layer_gain1"])),
        eps2=arr(layer(keys["controller.rho_c2"], keys["controller.layer_gain2"])),
        net1=rbf(keys, 3 * d),
        net2=rbf(keys, 3 * n + 3 * d),
        wall=nom.wall,
        posture=nom.posture,
        F_on=arr(keys["controller.contact_force_on"]),
        F_off=arr(keys["controller.contact_force_off"]),
        t_lost=arr(keys["controller.contact_lost_time"]),
        v_search=arr(keys["controller.search_speed"]),
        w2_sign=_fix(keys, "w2_sign"),
        coupling_term=_fix(keys, "coupling_term"),
        ref_velocity_contact=_fix(keys, "ref_velocity_contact"),
        force_ramp=_fix(keys, "force_ramp"),
        boundary_layer=_fix(keys, "boundary_layer"),
        bumpless_switch=_fix(keys, "bumpless_switch"),
        stiffness_adaptation=_fix(keys, "stiffness_adaptation"),
        robust_force_loop=_fix(keys, "robust_force_loop"),
        force_mode_rule=_fix(keys, "force_mode_rule"),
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


_ANIC_READS = ("controller.", "networks.", *(f"fixes.{k}" for k in FIXES if not k.startswith("observer_")))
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
        name="anic", doc="corrected NAO + ANIC (default)", make=_anic, reads=_ANIC_READS, observer="nao", tune=_ANIC_TUNE + _NAO_TUNE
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
                _pos,
            )
        },
    )
)


# --------------------------------------------------------------------------- building from a scenario


def environment(cfg: Any, turned: bool = True) -> Environment:
    """The actual environment block of a resolved scenario (``environment.model``), cut off where the
    surface ends when ``environment.edge_t1`` is set (:class:`~anic.world.contact.Edged`), turned against
    the loop's frame when ``environment.normal`` is not ``controller.normal_nominal``
    (:class:`~anic.world.contact.Tilted`; ``turned=False``: in its own frame, e.g. for its stiffness)."""
    entry = ENVIRONMENTS[cfg["environment.model"]]
    env = entry.make(Keys(cfg, entry.reads, f"environment model {entry.name!r}"))
    if cfg["environment.edge_t1"]:
        env = Edged(env, arr(cfg["environment.edge_t1"][0]), arr(cfg["environment.edge_width"]))
    R = wall_rotation(cfg) if turned else None
    if R is not None:  # the wall turned against the one the controllers are told of (the loop's frame)
        env = Tilted(env, arr(R))
    return env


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
