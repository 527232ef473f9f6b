"""The pieces of a model read from a resolved scenario: the arms, the motors, the wall's frame, the
reference, the sensors and the drive, and :class:`Nominal`, what every controller and observer is told.

:class:`Scene` is the scenario's geometry resolved once (the arm's chain, n, d, the told and the actual
wall's frames); the builder makes it first and hands it to every piece (each piece makes its own from
``cfg`` when called alone).

Leaves are host (NumPy float64) arrays: building a model is Python work (~1 ms, not ~4 ms with a
device array per leaf, which a Monte Carlo study pays per run); jit moves them at the call.
Together with :mod:`anic.scenario.blocks` and :mod:`anic.scenario.build` this is the only code that
reads scenario keys to make the pytrees of :mod:`anic.world` and :mod:`anic.control`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import jax
import numpy as np

from ..control.contact_mode import WallModel
from ..control.rbf import RBF, diagonal_centers
from ..control.redundancy import Posture, posture
from ..control.reference import Reference, natural_spline, plane_basis
from ..errors import ConfigError
from ..world.contact import Tilted
from ..world.drive import ActuatorParams
from ..world.motor import MotorParams
from ..world.plant import Disturbance
from ..world.robots.base import Armature, Framed, wall_frame
from ..world.robots.chain import Chain
from ..world.robots.planar2 import Planar2
from ..world.robots.pose import PoseTask
from ..world.sensors import SensorParams
from .arm import chain_task_dim, is_pose, reference_orientation, robot_chain, task_dim

__all__ = [
    "Nominal",
    "Scene",
    "actuator",
    "arm",
    "arr",
    "disturbance",
    "frame",
    "wall_rotation",
    "layer",
    "motor",
    "nominal",
    "rbf",
    "read_csv",
    "reference",
    "robot",
    "scene",
    "sensors",
    "tilted",
]

Cfg = Mapping[str, Any]


def arr(x: Any) -> np.ndarray:
    """A host float64 array (a model leaf)."""
    return np.asarray(x, dtype=np.float64)


def frame(cfg: Cfg, key: str = "controller.normal_nominal") -> np.ndarray | None:
    """The frame the loop works in: the told wall's (``controller.normal_nominal`` as its first row), or None
    for the first task axis. ``key="environment.normal"``: the actual wall's frame."""
    return _frame(cfg[key], is_pose(cfg))


def _frame(normal, pose: bool) -> np.ndarray | None:
    """:func:`frame` of the wall normal ``normal`` (``pose``: a pose task's 6 coordinates)."""
    if not normal:
        return None
    R = wall_frame(normal)
    if np.array_equal(R, np.eye(R.shape[0])):
        return None
    if pose:  # position and rotation vector turn alike
        return np.block([[R, np.zeros((3, 3))], [np.zeros((3, 3)), R]])
    return R


def wall_rotation(cfg: Cfg) -> np.ndarray | None:
    """R = R_wall R_toldᵀ: the actual wall's frame seen from the loop's (:func:`frame`), or None when the
    actual wall is the told one (:class:`anic.world.contact.Tilted`)."""
    return _rotation(frame(cfg), frame(cfg, "environment.normal"), task_dim(cfg))


def _rotation(told: np.ndarray | None, wall: np.ndarray | None, d: int) -> np.ndarray | None:
    """:func:`wall_rotation` from the two frames and the number of task coordinates ``d``."""
    if told is None and wall is None:
        return None
    R = (np.eye(d) if wall is None else wall) @ (np.eye(d) if told is None else told).T
    return None if np.allclose(R, np.eye(d), rtol=0.0, atol=1e-15) else R


@dataclass(frozen=True)
class Scene:
    """The scenario's geometry, resolved once per build and handed to every piece."""

    chain: Chain | None  # the nominal URDF chain (:func:`anic.scenario.arm.robot_chain`), None for the paper's arm
    pose: bool  # a pose task (d = 6: position and rotation vector)
    n: int  # joints (``initial.q``)
    d: int  # task coordinates
    R_ref: np.ndarray | None  # a pose task's reference orientation (the initial pose's), else None
    told: np.ndarray | None  # the loop's frame, the told wall's (:func:`frame`); None: the task axes
    actual: np.ndarray | None  # the actual wall's frame (``environment.normal``); None: the task axes
    wall_rotation: np.ndarray | None  # the actual wall seen from the loop's frame (:func:`wall_rotation`)


def scene(cfg: Cfg) -> Scene:
    """The :class:`Scene` of a resolved scenario (the URDF, if any, is loaded here, once)."""
    chain, pose = robot_chain(cfg), is_pose(cfg)
    d = chain_task_dim(chain, pose)
    told, actual = _frame(cfg["controller.normal_nominal"], pose), _frame(cfg["environment.normal"], pose)
    return Scene(
        chain=chain,
        pose=pose,
        n=len(cfg["initial.q"]),
        d=d,
        R_ref=reference_orientation(chain, cfg["initial.q"]) if chain is not None and pose else None,
        told=told,
        actual=actual,
        wall_rotation=_rotation(told, actual, d),
    )


def tilted(env, sc: Scene):
    """The environment block ``env`` turned against the loop's frame when the actual wall is not the told
    one (:class:`~anic.world.contact.Tilted`), else ``env``."""
    return env if sc.wall_rotation is None else Tilted(env, arr(sc.wall_rotation))


def arm(cfg: Cfg, prefix: str = "plant.nominal", sc: Scene | None = None):
    """The rigid arm of ``prefix`` (plant.nominal or plant.actual) in the scenario's task coordinates:
    the paper's two-link arm, or the URDF chain (the actual one with ``mass_scale`` and ``payload``),
    with the motors' reflected rotor inertia N² J_m on M's diagonal (``sc``: the scene, if made)."""
    sc = scene(cfg) if sc is None else sc
    chain = sc.chain
    armature = np.asarray(cfg[f"{prefix}.gear"]) ** 2 * np.asarray(cfg[f"{prefix}.rotor_inertia"])
    if chain is None:
        r = Planar2(**{k: arr(cfg[f"{prefix}.{k}"]) for k in ("m1", "m2", "l1", "l2", "g")})
        return Armature(r, arr(armature)) if np.any(armature) else r
    if prefix == "plant.actual":
        if cfg["plant.actual.mass_scale"]:
            chain = chain.scaled(cfg["plant.actual.mass_scale"])
        if cfg["plant.actual.payload"]:
            chain = chain.with_payload(cfg["plant.actual.payload"])
    chain = jax.tree_util.tree_map(arr, chain.with_armature(armature))
    if sc.pose:
        assert sc.R_ref is not None
        return PoseTask(chain, arr(sc.R_ref))
    return chain


def robot(cfg: Cfg, prefix: str = "plant.nominal", sc: Scene | None = None):
    """The arm of ``prefix`` as the loop sees it: task coordinates in the wall's frame (:func:`frame`)."""
    sc = scene(cfg) if sc is None else sc
    return framed(arm(cfg, prefix, sc), sc)


def framed(r, sc: Scene):
    """The arm ``r`` (task coordinates) in the loop's frame, the told wall's (:class:`Scene`'s ``told``)."""
    return r if sc.told is None else Framed(r, arr(sc.told))


def motor(cfg: Cfg, prefix: str = "plant.nominal") -> MotorParams:
    """Motor constants seen from the joint: torque N K_T I, back-EMF N K_B q̇ (N = ``gear``)."""
    N = arr(cfg[f"{prefix}.gear"])
    L, R, K_B, K_T = (arr(cfg[f"{prefix}.{k}"]) for k in ("L", "R", "K_B", "K_T"))
    return MotorParams(L, R, N * K_B, N * K_T)


def disturbance(cfg: Cfg) -> Disturbance:
    d = "plant.disturbance"
    return Disturbance(*(arr(cfg[f"{d}.{k}"]) for k in ("tau_cos", "tau_sin", "tau_freq", "u_cos", "u_sin", "u_freq", "scale")))


def layer(rho: float, gain: float) -> float:
    """Boundary-layer width ε = ρ / (gain inside the layer) (D8); 1 for ρ = 0, where the term is 0
    anyway (ε = 0 would make it 0/0 at z = 0)."""
    return rho / gain if rho > 0 else 1.0


def rbf(cfg: Cfg, n_inputs: int) -> RBF:
    """A network of ``networks.nodes`` Gaussians with Table 1's diagonal centres over ``n_inputs`` inputs."""
    nodes = int(cfg["networks.nodes"])
    return RBF(diagonal_centers(nodes, n_inputs, cfg["networks.center_min"], cfg["networks.center_max"]), arr(cfg["networks.width"]))


def sensors(cfg: Cfg) -> SensorParams:
    counts = int(cfg["sensors.encoder_counts"])
    return SensorParams(
        encoder_step=arr(2 * np.pi / counts if counts else 0.0),
        q_noise_std=arr(cfg["sensors.q_noise_std"]),
        force_noise_std=arr(cfg["sensors.force_noise_std"]),
        force_filter_tau=arr(cfg["sensors.force_filter_tau"]),
        seed=np.asarray(jax.random.key_data(jax.random.PRNGKey(int(cfg["sensors.seed"])))),
        quantise=counts > 0,
        noisy=cfg["sensors.q_noise_std"] > 0 or cfg["sensors.force_noise_std"] > 0,
        filtered=cfg["sensors.force_filter_tau"] > 0,
    )


def actuator(cfg: Cfg) -> ActuatorParams:
    return ActuatorParams(
        voltage_limit=arr(cfg["actuator.voltage_limit"]),
        current_limit=arr(cfg["actuator.current_limit"]),
        delay_samples=int(cfg["actuator.delay_samples"]),
        limit_voltage=cfg["actuator.voltage_limit"] > 0,
        limit_current=cfg["actuator.current_limit"] > 0,
    )


# --------------------------------------------------------------------------- the reference


def read_csv(path: str, d: int):
    """Read a trajectory file: a header line, then rows ``t, X_1..X_d[, F_d]`` (s, m, N), times
    strictly increasing. Returns ``(t, X, F or None)``; raises ConfigError naming
    ``reference.csv.file`` and the line."""
    key = "reference.csv.file"
    if not path:
        raise ConfigError(key, "reference.path = csv needs a file: set reference.csv.file")
    try:
        with open(path) as f:
            lines = f.read().splitlines()
    except OSError as e:
        raise ConfigError(key, f"cannot read {path!r}: {e.strerror}") from None
    rows: list[list[float]] = []
    for k, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        try:
            vals = [float(x) for x in line.split(",")]
        except ValueError:
            raise ConfigError(key, f"{path}, line {k}: not a row of numbers: {line[:60]!r}") from None
        if len(vals) not in (d + 1, d + 2):
            raise ConfigError(
                key, f"{path}, line {k}: expected {d + 1} numbers (t and {d} positions) or {d + 2} (and F_d), got {len(vals)}"
            )
        if rows and len(vals) != len(rows[0]):
            raise ConfigError(key, f"{path}, line {k}: {len(vals)} numbers where line 2 has {len(rows[0])}")
        if not all(np.isfinite(vals)):
            raise ConfigError(key, f"{path}, line {k}: not finite")
        rows.append(vals)
    if len(rows) < 2:
        raise ConfigError(key, f"{path}: needs at least 2 rows after the header, got {len(rows)}")
    a = np.asarray(rows)
    if not np.all(np.diff(a[:, 0]) > 0):
        k = int(np.argmin(np.diff(a[:, 0]) > 0))
        raise ConfigError(key, f"{path}: times must increase strictly; row {k + 2} has t = {a[k, 0]:g}, the next {a[k + 1, 0]:g}")
    return a[:, 0], a[:, 1 : d + 1], (a[:, d + 1] if a.shape[1] == d + 2 else None)


def reference(cfg: Cfg, X0, frame_: np.ndarray | None = None) -> Reference:
    """The reference of a resolved scenario; ``X0`` [m] is the actual arm's start point in task
    coordinates, ``frame_`` the wall's frame (or None)."""
    path = cfg["reference.path"]
    d = int(np.shape(X0)[0])  # task coordinates
    extra: dict[str, Any] = {}
    if path == "plane_circle":
        c = np.zeros(d)
        c[: len(cfg["reference.plane_circle.center"])] = cfg["reference.plane_circle.center"]  # a pose task: 3 -> orientation 0
        extra = dict(
            center=arr(c),
            radius=arr(cfg["reference.plane_circle.radius"]),
            plane=arr(plane_basis(cfg["reference.plane_circle.normal"], d)),
            pc_omega=arr(cfg["reference.plane_circle.omega"]),
            pc_phase=arr(cfg["reference.plane_circle.phase"]),
        )
    elif path == "csv":
        t, X, F = read_csv(cfg["reference.csv.file"], d)
        extra = dict(csv_t=arr(t), csv_coef=arr(natural_spline(t, X)), csv_force=None if F is None else arr(natural_spline(t, F)))
    return Reference(
        amplitude=arr(cfg["reference.circle.amplitude"]),
        omega=arr(cfg["reference.circle.omega"]),
        phase=arr(cfg["reference.circle.phase"]),
        lem_scale=arr(cfg["reference.lemniscate.scale"]),
        lem_time_scale=arr(cfg["reference.lemniscate.time_scale"]),
        lem_offset=arr(cfg["reference.lemniscate.offset"]),
        X0=arr(X0),
        smooth_start=arr(cfg["reference.smooth_start"]),
        F_d=arr(cfg["force.F_d"]),
        F_amp=arr(cfg["force.amplitude"]),
        F_omega=arr(cfg["force.omega"]),
        path=path,
        frame=None if frame_ is None else arr(frame_),
        **extra,
    )


# --------------------------------------------------------------------------- what the blocks are told


@dataclass(frozen=True)
class Nominal:
    """What every controller and observer is told of the plant: the nominal arm in the wall's frame
    (``robot``), the nominal motors seen from the joints (``motor``), the wall as the controller knows
    it (``wall``: its position and nominal stiffness), the number of joints ``n`` and the sample
    period ``dt`` [s]. Never the actual (simulated) plant or environment."""

    robot: Any
    motor: MotorParams
    wall: WallModel
    n: int
    dt: float
    posture: Posture | None = None  # a redundant arm's null-space posture and J⁺ damping (D30); None for a square arm


def nominal(cfg: Cfg, sc: Scene | None = None) -> Nominal:
    """The :class:`Nominal` view of a resolved scenario (``plant.nominal.*``, the wall as told:
    ``controller.x_e_nominal``, ``controller.K_e_nominal``; ``sc``: the scene, if made)."""
    sc = scene(cfg) if sc is None else sc
    arm = robot(cfg, "plant.nominal", sc)
    return Nominal(
        robot=arm,
        motor=motor(cfg, "plant.nominal"),
        wall=WallModel(arr(cfg["controller.x_e_nominal"]), arr(cfg["controller.K_e_nominal"])),
        n=sc.n,
        dt=float(cfg["simulation.dt"]),
        posture=posture(arm, cfg["initial.q"], cfg["controller.q_rest"], cfg["controller.K_null"]) if sc.d < sc.n else None,
    )
