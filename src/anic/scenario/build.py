"""From a resolved scenario to the engine's :class:`anic.engine.Model`: the plant (the arm, the motors,
friction, disturbances, the environment block), what the controller and observer are told
(:class:`~anic.scenario.parts.Nominal`), the blocks of ``controller.kind`` from the registries, the
reference, the sensors and the drive. The engine imports nothing from :mod:`anic.scenario`.
"""

from __future__ import annotations

from typing import Any

import jax
import numpy as np

from .._setup import configure
from ..engine import Model, signal_table
from ..errors import ArgumentError, ConfigError
from ..world import plant as plant_mod
from ..world.robots.base import Framed, check_robot
from .blocks import controller, environment
from .parts import actuator, arm, arr, disturbance, framed, motor, nominal, reference, scene, sensors

__all__ = ["build", "with_robot"]


def build(
    cfg: dict[str, Any], *, observer_learn: bool = True, controller_learn: bool = True, robust: bool = True, true_states: bool = False
) -> Model:
    """Turn a resolved scenario (:func:`anic.resolve`) into a :class:`Model`.

    The closed loop is ``controller.kind``'s (:data:`anic.scenario.registry.CONTROLLERS`: the NAO +
    ANIC by default, or a baseline). The keyword flags build ablations of the paper's loop:
    ``observer_learn`` / ``controller_learn`` False freeze the network weights at zero, ``robust``
    False drops u_c1 and u_c2, ``true_states`` True feeds the controller the true q̇ and I instead of
    the observer's x̂2, x̂3 (the observer still runs and is recorded).
    """
    configure()
    flags = dict(observer_learn=observer_learn, controller_learn=controller_learn, robust=robust)
    ablated = not all(flags.values()) or true_states
    if ablated and cfg["controller.kind"] != "anic":
        raise ConfigError("controller.kind", f"the ablation flags of build() apply to the ANIC, not to {cfg['controller.kind']!r}")
    sc = scene(cfg)  # the arm's chain, n, d and the walls' frames, once for every piece below
    act = actuator(cfg)
    actual = arm(cfg, "plant.actual", sc)
    plant = plant_mod.PlantParams(
        robot=framed(actual, sc),
        motor=motor(cfg, "plant.actual"),
        viscous=arr(cfg["plant.friction.viscous"]),
        coulomb=arr(cfg["plant.friction.coulomb"]),
        v_smooth=arr(cfg["plant.friction.v_smooth"]),
        disturbance=disturbance(cfg),
        environment=environment(cfg, sc=sc),
        actuator=act if act.limit_current else None,
    )
    ctrl, obs, entry = controller(cfg, nominal(cfg, sc), **(flags if cfg["controller.kind"] == "anic" else {}))
    q0 = arr(cfg["initial.q"])
    dt = cfg["simulation.dt"]
    m = Model(
        plant=plant,
        observer=obs,
        controller=ctrl,
        reference=reference(cfg, actual.fk(q0), sc.told),
        sensors=sensors(cfg),
        actuator=act,
        q0=q0,
        dq0=arr(cfg["initial.dq"]),
        i0=arr(cfg["initial.current"]),
        dt=arr(dt),
        max_state=arr(cfg["simulation.max_state"]),
        voltage_plausible=arr(cfg["simulation.voltage_plausible"]),
        force_err_fraction=arr(cfg["simulation.force_err_fraction"]),
        position_err_max=arr(cfg["simulation.position_err_max"]),
        n_steps=int(round(cfg["simulation.duration"] / dt)),
        substeps=int(cfg["simulation.substeps"]),
        weights_every=int(cfg["simulation.weights_every"]),
        true_states=true_states,
        measured_current=entry.measured_current,
    )
    signal_table(m)  # a block output that reuses a recorded name fails here, not inside the trace
    return at_pose(m)


def at_pose(m: Model) -> Model:
    """``m`` with its controller's parameters derived from the start pose (:meth:`Controller.at_pose`)."""
    return m.replace(controller=m.controller.at_pose(m.q0))


def with_robot(m: Model, actual, nominal=None) -> Model:
    """The same model with another arm: ``actual`` is simulated (the plant), ``nominal`` (default:
    ``actual``) is what the observer and the controller know. Both must follow
    :class:`anic.world.robots.base.RobotModel` with the model's number of joints; they are checked with
    :func:`anic.check_robot` first (a :class:`anic.RobotModelError` names the failed property), and the
    reference's start point is recomputed from the new forward kinematics."""
    n = int(np.shape(m.q0)[0])

    def checked(name, r):
        if jax.tree_util.tree_leaves(r) == [r]:
            raise ArgumentError(
                name,
                f"{type(r).__name__} is not a JAX pytree; decorate its class (and each subclass) "
                "with @anic.pytree, so that its parameters are leaves",
            )
        if getattr(r, "n", None) != n:
            raise ArgumentError(name, f"the robot has n = {getattr(r, 'n', None)} joints, the model {n}")
        r = jax.tree_util.tree_map(arr, r)  # float64 leaves, as build makes (a user's model may hold floats)
        check_robot(r, n_samples=4)
        return r

    actual = checked("actual", actual)
    nominal = actual if nominal is None else checked("nominal", nominal)
    X0 = arr(actual.fk(m.q0))
    R = m.reference.frame
    if R is not None:  # a wall of another normal: the loop works in its frame
        actual, nominal = Framed(actual, R), Framed(nominal, R)
    return at_pose(
        m.replace(
            plant=m.plant.replace(robot=actual),
            observer=m.observer.replace(robot=nominal) if hasattr(m.observer, "robot") else m.observer,
            controller=m.controller.replace(robot=nominal) if hasattr(m.controller, "robot") else m.controller,
            reference=m.reference.replace(X0=X0),
        )
    )
