"""From a resolved scenario to the engine's :class:`anic.engine.Model`: the arm (the paper's or a URDF
chain, with gears, rotor inertia, the actual arm's mass scale and payload, the wall's frame), the
motors, the observer, the controller and the reference, validated once by :func:`anic.resolve`.

This module stands above the engine (which knows blocks and pytrees, not TOML) and beside the scenario
code that it reads; the engine imports nothing from :mod:`anic.scenario`.
"""

from __future__ import annotations

from typing import Any

import jax
import numpy as np

from ..control import controller as ctrl
from ..control import observer as obs
from ..control import reference as ref_mod
from ..control.rbf import RBF, diagonal_centers
from ..engine import Model
from ..world import plant as plant_mod
from ..world import sensors as sens
from ..world.contact import Wall
from ..world.motor import MotorParams
from ..world.robots import Planar2
from ..world.robots.base import Armature, Framed, wall_frame
from ..world.robots.pose import PoseTask
from .config import FIXES, ConfigError, is_pose, robot_chain, task_model


def _arr(x):
    # host (NumPy) leaves: building a model is Python work (~1 ms, not ~4 ms with a device array
    # per leaf, which a Monte Carlo study pays per run); jit moves them at the call
    return np.asarray(x, dtype=np.float64)


def _frame(cfg):
    """The wall's frame (``environment.normal`` as its first row), or None for the first task axis."""
    normal = cfg["environment.normal"]
    if not normal:
        return None
    R = wall_frame(normal)
    if np.array_equal(R, np.eye(R.shape[0])):
        return None
    if is_pose(cfg):  # position and rotation vector turn alike
        return np.block([[R, np.zeros((3, 3))], [np.zeros((3, 3)), R]])
    return R


def _arm(cfg, prefix="plant.nominal"):
    """The rigid arm of ``prefix`` (plant.nominal or plant.actual) in the scenario's task coordinates:
    the paper's two-link arm, or the URDF chain (the actual one with ``mass_scale`` and ``payload``),
    with the motors' reflected rotor inertia N² J_m on M's diagonal."""
    chain = robot_chain(cfg)
    armature = np.asarray(cfg[f"{prefix}.gear"]) ** 2 * np.asarray(cfg[f"{prefix}.rotor_inertia"])
    if chain is None:
        r = Planar2(*(_arr(cfg[f"{prefix}.{k}"]) for k in ("m1", "m2", "l1", "l2", "g")))
        return Armature(r, _arr(armature)) if np.any(armature) else r
    if prefix == "plant.actual":
        if cfg["plant.actual.mass_scale"]:
            chain = chain.scaled(cfg["plant.actual.mass_scale"])
        if cfg["plant.actual.payload"]:
            chain = chain.with_payload(cfg["plant.actual.payload"])
    chain = jax.tree_util.tree_map(_arr, chain.with_armature(armature))
    if is_pose(cfg):
        return PoseTask(chain, _arr(task_model(cfg).R_ref))
    return chain


def _robot(cfg, prefix="plant.nominal"):
    """The arm of ``prefix`` as the loop sees it: task coordinates in the wall's frame (:func:`_frame`)."""
    r, R = _arm(cfg, prefix), _frame(cfg)
    return r if R is None else Framed(r, _arr(R))


def _motor(cfg, prefix="plant.nominal"):
    """Motor constants seen from the joint: torque N K_T I, back-EMF N K_B q̇ (N = ``gear``)."""
    N = _arr(cfg[f"{prefix}.gear"])
    L, R, K_B, K_T = (_arr(cfg[f"{prefix}.{k}"]) for k in ("L", "R", "K_B", "K_T"))
    return MotorParams(L, R, N * K_B, N * K_T)


def _wall(cfg):
    return Wall(_arr(cfg["environment.x_e"]), _arr(cfg["environment.K_e"]), _arr(cfg["environment.B_e"]))


def _layer(rho, gain):
    """Boundary-layer width ε = ρ / (gain inside the layer) (D8); 1 for ρ = 0, where the term is 0
    anyway (ε = 0 would make it 0/0 at z = 0)."""
    return rho / gain if rho > 0 else 1.0


def build(cfg: dict[str, Any], *, observer_learn: bool = True, controller_learn: bool = True,
          robust: bool = True, true_states: bool = False) -> Model:
    """Turn a resolved scenario (:func:`anic.scenario.config.resolve`) into a :class:`Model`.

    The keyword flags build ablations of the same loop: ``observer_learn`` /
    ``controller_learn`` False freeze the network weights at zero, ``robust`` False drops
    u_c1 and u_c2, ``true_states`` True feeds the controller the true q̇ and I instead of the
    observer's x̂2, x̂3 (the observer still runs and is recorded). A scenario whose
    ``controller.kind`` names a baseline gets that baseline (:func:`anic.control.baselines.build_baseline`).
    """
    if cfg["controller.kind"] != "anic":
        from ..control.baselines import build_baseline

        if observer_learn and controller_learn and robust and not true_states:
            return build_baseline(cfg, cfg["controller.kind"])
        raise ConfigError("controller.kind", f"the ablation flags of build() apply to the ANIC, not to {cfg['controller.kind']!r}")
    fx = {k: bool(cfg[f"fixes.{k}"]) for k in FIXES}
    n = len(cfg["initial.q"])
    nodes = int(cfg["networks.nodes"])
    lo, hi, width = cfg["networks.center_min"], cfg["networks.center_max"], _arr(cfg["networks.width"])

    def net(n_in):
        return RBF(diagonal_centers(nodes, n_in, lo, hi), width)

    wall = _wall(cfg)
    sensors, actuator = sens.from_config(cfg)
    d = "plant.disturbance"
    plant = plant_mod.PlantParams(
        robot=_robot(cfg, "plant.actual"),
        motor=_motor(cfg, "plant.actual"),
        viscous=_arr(cfg["plant.friction.viscous"]),
        coulomb=_arr(cfg["plant.friction.coulomb"]),
        v_smooth=_arr(cfg["plant.friction.v_smooth"]),
        disturbance=plant_mod.Disturbance(*(_arr(cfg[f"{d}.{k}"]) for k in ("tau_cos", "tau_sin", "tau_freq", "u_cos", "u_sin", "u_freq", "scale"))),
        wall=wall,
        actuator=actuator if actuator.limit_current else None,
    )
    robot0, motor0 = _robot(cfg, "plant.nominal"), _motor(cfg, "plant.nominal")
    gains = cfg["observer.gains"] if fx["observer_gains"] else cfg["observer.gains_printed"]
    observer = obs.ObserverParams(
        robot=robot0, motor=motor0, gains=_arr(gains), k_W=_arr(cfg["observer.k_W"]),
        gamma=_arr(cfg["observer.gamma"]), net=net(3 * n),
        motor_model=fx["observer_motor_model"], update_law=fx["observer_update_law"], learn=observer_learn,
        scaled_inputs=cfg["observer.inputs"] == "scaled",
    )
    c = "controller"
    controller = ctrl.ControllerParams(
        robot=robot0, K_T=motor0.K_T,
        **{k: _arr(cfg[f"{c}.{k}"]) for k in ("Lambda_free", "Lambda_contact", "K_c1", "K_c2", "rho_c1", "rho_c2",
                                              "k_W1", "k_W2", "delta_W1", "delta_W2", "tau_force", "tau_phi", "tau_switch",
                                              "tau_stiffness", "force_integral", "tau_velocity")},
        eps1=_arr(_layer(cfg["controller.rho_c1"], cfg["controller.layer_gain1"])),
        eps2=_arr(_layer(cfg["controller.rho_c2"], cfg["controller.layer_gain2"])),
        net1=net(3 * n), net2=net(6 * n), wall=Wall(wall.x_e, _arr(cfg["controller.K_e_nominal"]), _arr(0.0)),
        w2_sign=fx["w2_sign"], coupling_term=fx["coupling_term"], ref_velocity_contact=fx["ref_velocity_contact"],
        force_ramp=fx["force_ramp"], boundary_layer=fx["boundary_layer"], bumpless_switch=fx["bumpless_switch"],
        stiffness_adaptation=fx["stiffness_adaptation"], learn=controller_learn, robust=robust,
    )
    q0 = _arr(cfg["initial.q"])
    reference = ref_mod.from_config(cfg, _arm(cfg, "plant.actual").fk(q0), _frame(cfg))
    dt = cfg["simulation.dt"]
    return Model(
        plant=plant, observer=observer, controller=controller, reference=reference,
        sensors=sensors, actuator=actuator, q0=q0, dq0=_arr(cfg["initial.dq"]), i0=_arr(cfg["initial.current"]),
        dt=_arr(dt), max_state=_arr(cfg["simulation.max_state"]),
        n_steps=int(round(cfg["simulation.duration"] / dt)), substeps=int(cfg["simulation.substeps"]),
        weights_every=int(cfg["simulation.weights_every"]), n_nodes=nodes, true_states=true_states,
    )


def with_robot(m: Model, actual, nominal=None) -> Model:
    """The same model with another arm: ``actual`` is simulated (the plant), ``nominal`` (default:
    ``actual``) is what the observer and the controller know. Both must follow
    :class:`anic.world.robots.base.RobotModel` with the model's number of joints; they are checked with
    :func:`anic.check_robot` first (an ``AssertionError`` names the failed property), and the
    reference's start point is recomputed from the new forward kinematics."""
    from ..world.robots.base import check_robot

    n = int(np.shape(m.q0)[0])

    def checked(name, r):
        if jax.tree_util.tree_leaves(r) == [r]:
            raise ConfigError(name, f"{type(r).__name__} is not a JAX pytree; decorate its class (and each subclass) "
                                    "with @anic.pytree, so that its parameters are leaves")
        if getattr(r, "n", None) != n:
            raise ConfigError(name, f"the robot has n = {getattr(r, 'n', None)} joints, the model {n}")
        r = jax.tree_util.tree_map(_arr, r)  # float64 leaves, as build makes (a user's model may hold floats)
        check_robot(r, n_samples=4)
        return r

    actual = checked("actual", actual)
    nominal = actual if nominal is None else checked("nominal", nominal)
    X0 = _arr(actual.fk(m.q0))
    R = m.reference.frame
    if R is not None:  # a wall of another normal: the loop works in its frame
        actual, nominal = Framed(actual, R), Framed(nominal, R)
    return m.replace(
        plant=m.plant.replace(robot=actual),
        observer=m.observer.replace(robot=nominal) if hasattr(m.observer, "robot") else m.observer,
        controller=m.controller.replace(robot=nominal) if hasattr(m.controller, "robot") else m.controller,
        reference=m.reference.replace(X0=X0),
    )
