"""Physical checks of a resolved scenario that need the robot model (workspace, singularities).

Called once, at the end, by :func:`anic.scenario.resolve.resolve`; raises :class:`anic.ConfigError`
naming the key to change, its value and a fix. The path is sampled through the loop's own
reference (:func:`anic.control.reference.sample` of the model's :class:`~anic.control.reference.Reference`),
not a copy of it. The rules:

**Initial pose** (key ``initial.q``). det J(q) = l1 l2 sin q2 for the two-link arm, so the
pose is singular at q2 = 0 or pi. We require |det J(q(0))| >= 0.05 l1 l2, i.e.
|sin q2(0)| >= :data:`SINGULAR_SIN`, for the actual arm (the simulated one) and for the
nominal model, whose Jacobian the controller inverts.

**Reference path** (key ``reference.circle.amplitude`` for a circle, ``reference.lemniscate.offset``
for a lemniscate). X_r(t) is sampled over [0, duration] by the loop's reference (with the optional
smooth start from the actual X(0)); a periodic part longer than one period is sampled over one
period, :data:`SAMPLES_PER_TURN` points. The controller
tracks X_r with the nominal model, so every point the arm is asked to reach must lie in the
nominal workspace with a margin, away from the singular boundary circles:

    |l1 - l2| + MARGIN  <=  |X|  <=  l1 + l2 - MARGIN            (MARGIN = 0.02 m)

A path that passes within the margin of either circle goes (near) through a singular
configuration and is rejected too. In contact the arm does not follow x_r beyond the wall:
it is held at the wall, pressed in by the static penetration F/K_e. So the point checked is
X = (min(x_r, x_e + F_max / K_e), y_r) with F_max = max(F_d + |amplitude|, 0): the part of the
path beyond the wall must be reachable only after this clipping (for another contact model: the depth at which it holds F_max,
:meth:`anic.world.contact.Environment.static_penetration`). Which key is named:

* ``environment.x_e`` if the unclipped point is reachable but the wall-clipped one is not
  (the wall holds the arm outside its workspace);
* ``reference.smooth_start`` if the point is in the smooth-start blend and the path itself
  is reachable there;
* ``reference.circle.phase`` for a circle whose amplitude alone would fit (a true circle of
  radius A, phases pi/2 apart, is inside the bounds) but whose phases flatten it into an
  ellipse that leaves them;
* otherwise ``reference.circle.amplitude`` / ``reference.lemniscate.offset``.

**Sizes** that pass the per-key checks but would make the compiled run fail or exhaust
memory later: ``simulation.substeps`` <= 1000 (the substeps are unrolled), padded samples
ceil(n/B) B <= 5e7 and stored weights <= 2e8 numbers (``simulation.weights_every``),
``networks.nodes`` <= 10000, ``actuator.delay_samples`` <= 10000 and < the number of samples, and every
integer key fits in 64 bits (so that ``to_toml`` -> ``resolve`` round-trips).
"""

from __future__ import annotations

import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._setup import configure
from ..control.reference import Reference, sample
from ..errors import ConfigError
from ..world.robots.base import task_error
from .arm import task_dim, task_model
from .blocks import environment
from .parts import arm, reference
from .schema import SCHEMA

__all__ = ["check_scenario", "MARGIN", "SINGULAR_SIN", "SAMPLES_PER_TURN"]

#: Distance [m] the reference must keep from the boundary circles of the workspace.
MARGIN = 0.02
#: Smallest |sin q2(0)| = |det J| / (l1 l2) accepted for the initial pose.
SINGULAR_SIN = 0.05
#: Samples of one period of the path (chord error < 2 pi 1.6 / 4000 = 2.5 mm for Cases 1-2).
SAMPLES_PER_TURN = 4001
#: Cap on the samples of the smooth-start blend.
_MAX_BLEND_SAMPLES = 200_000

MAX_SUBSTEPS = 1000
MAX_SAMPLES = 5e7  # the same cap as config._check_consistency on duration/dt
MAX_NODES = 10_000
MAX_DELAY = 10_000
MAX_WEIGHT_NUMBERS = 2e8
_INT64_MAX = 2**63 - 1
_TWO_PI = 2.0 * math.pi


def check_scenario(cfg: dict[str, Any]) -> None:
    """Check sizes, the initial pose and the reference path against the robot's workspace."""
    _check_sizes(cfg)
    if cfg["robot.urdf"]:
        _check_chain(cfg)
        return
    _check_initial_pose(cfg)
    _check_reference(cfg)


def _normal(cfg: dict[str, Any]) -> np.ndarray:
    """The wall's unit normal in task coordinates (default: the first task axis)."""
    d = task_dim(cfg)
    v = np.zeros(d)
    given = cfg["environment.normal"] or [1.0]
    v[: len(given)] = given  # a pose task: the normal of the position coordinates
    return v / np.linalg.norm(v)


def _x_wall(cfg: dict[str, Any]) -> float:
    """Where the arm is held along the normal when pressing the largest desired force F_max."""
    F_max = max(cfg["force.F_d"] + abs(cfg["force.amplitude"]), 0.0)
    # along the actual wall's own normal: its turn against the loop's frame changes no penetration (and needs the scene)
    return cfg["environment.x_e"] + environment(cfg, turned=False).static_penetration(F_max)


def _held_at_wall(cfg: dict[str, Any], P: np.ndarray) -> np.ndarray:
    """Where the arm is asked to be: points beyond the wall (pressed in to the depth that holds F_max)
    moved back onto it along its normal."""
    x_wall = _x_wall(cfg)
    nv = _normal(cfg)
    p = P @ nv
    return P - np.maximum(p - x_wall, 0.0)[:, None] * nv[None, :]


# --------------------------------------------------------------------------- a URDF arm

#: Smallest σ_min(J)/σ_max(J) accepted at the initial pose and along the path of a URDF arm.
CHAIN_CONDITION = 0.02
#: Largest distance [m] between the path and the arm's reach found by inverse kinematics.
CHAIN_REACH_TOL = 1e-3
#: Path points checked by inverse kinematics.
CHAIN_SAMPLES = 400


def _ik_along(model, q0, X):
    """Damped least-squares inverse kinematics that follows the points X (k, d) from q0: per point
    :data:`_IK_ITERATIONS` Newton steps (warm-started at the previous point's solution). Returns the
    miss |E| [m or rad] and σ_min(J)/σ_max(J) at every point. One compiled scan (per arm structure)."""

    def point(q, x):
        def newton(_, q):
            E = task_error(model, x, model.fk(q))
            J = model.jacobian(q)
            return q + J.T @ jnp.linalg.solve(J @ J.T + 1e-4 * jnp.eye(J.shape[0]), jnp.clip(E, -0.1, 0.1))

        q = jax.lax.fori_loop(0, _IK_ITERATIONS, newton, q)
        sv = jnp.linalg.svd(model.jacobian(q), compute_uv=False)
        miss = jnp.linalg.norm(task_error(model, x, model.fk(q)))
        return q, (miss, sv[-1] / sv[0])

    return jax.lax.scan(point, q0, X)[1]


_IK_ITERATIONS = 8
_IK = None


def _check_chain(cfg: dict[str, Any]) -> None:
    """A URDF arm (no closed-form workspace): the initial pose must be well conditioned, and every
    sampled path point (held at the wall) reachable by damped least-squares inverse kinematics that
    follows the path from q(0), through poses whose Jacobian stays conditioned."""
    global _IK
    configure()
    chain = task_model(cfg)
    assert chain is not None  # a URDF scenario
    if _IK is None:
        _IK = jax.jit(_ik_along)
    q = np.asarray(cfg["initial.q"], float)

    def cond(J):
        sv = np.linalg.svd(J, compute_uv=False)
        return sv[-1] / sv[0] if sv[0] > 0 else 0.0

    X0, J0 = np.asarray(chain.fk(q)), np.asarray(chain.jacobian(q))
    if not cond(J0) >= CHAIN_CONDITION:
        raise ConfigError(
            "initial.q",
            f"q(0) = {np.round(q, 6).tolist()} rad is (near) a singular pose of the arm: "
            f"σ_min(J)/σ_max(J) = {cond(J0):.3g} < {CHAIN_CONDITION}; choose a pose away from singularities",
        )
    ref = reference(cfg, X0)  # the path exactly as the loop will see it
    T = cfg["simulation.duration"]
    t = np.linspace(0.0, T, CHAIN_SAMPLES)
    X = _held_at_wall(cfg, _sample(ref, t))
    path_key = {
        "circle": "reference.circle.amplitude",
        "lemniscate": "reference.lemniscate.offset",
        "plane_circle": "reference.plane_circle.center",
        "csv": "reference.csv.file",
    }[cfg["reference.path"]]
    if not np.all(np.isfinite(X)):
        raise ConfigError(path_key, f"the reference path is not finite when sampled over [0, {T:g}] s")
    miss, conds = (np.asarray(a) for a in _IK(chain, q, X))
    bad = (miss > CHAIN_REACH_TOL) | (conds < CHAIN_CONDITION) | ~np.isfinite(miss)
    if bad.any():
        i = int(np.argmax(bad))
        why = (
            f"{1000 * miss[i]:.3g} mm beyond the arm's reach (inverse kinematics from q(0) along the path)"
            if not miss[i] <= CHAIN_REACH_TOL
            else f"reached only near a singular pose (σ_min/σ_max = {conds[i]:.3g} < {CHAIN_CONDITION})"
        )
        raise ConfigError(
            path_key,
            f"the reference leaves the workspace of the nominal arm: at t = {t[i]:.4g} s X_r = "
            f"({', '.join(f'{x:.4g}' for x in X[i])}) m (held at the wall) is {why}; "
            f"move or shrink the path, got {cfg[path_key]!r}",
        )


# --------------------------------------------------------------------------- sizes


def _check_sizes(cfg: dict[str, Any]) -> None:
    for key, f in SCHEMA.items():
        if isinstance(f.default, int) and not isinstance(f.default, bool) and key in cfg and abs(cfg[key]) > _INT64_MAX:
            raise ConfigError(key, f"must fit in a 64-bit integer (<= {_INT64_MAX}), got {cfg[key]!r}")
    n = int(round(cfg["simulation.duration"] / cfg["simulation.dt"]))
    sub = cfg["simulation.substeps"]
    if sub > MAX_SUBSTEPS:
        raise ConfigError(
            "simulation.substeps",
            f"must be <= {MAX_SUBSTEPS} (the substeps are unrolled in the compiled step); use a smaller simulation.dt instead, got {sub!r}",
        )
    B = cfg["simulation.weights_every"]
    blocks = -(-n // B)
    if blocks * B > MAX_SAMPLES:
        raise ConfigError(
            "simulation.weights_every",
            f"pads the run to {blocks * B:.3g} samples (max {MAX_SAMPLES:.0e}); use at most the number of samples ({n}), got {B!r}",
        )
    nodes = cfg["networks.nodes"]
    if nodes > MAX_NODES:
        raise ConfigError("networks.nodes", f"must be <= {MAX_NODES} (Table 1 uses 20), got {nodes!r}")
    n_joints = len(cfg["initial.q"])
    stored = (blocks + 1) * nodes * 5 * n_joints  # W_o (3n) + W1 (n) + W2 (n) columns per stored block
    if stored > MAX_WEIGHT_NUMBERS:
        raise ConfigError(
            "simulation.weights_every",
            f"stores {stored:.3g} weight values (max {MAX_WEIGHT_NUMBERS:.0e}); store them less often (a larger value), got {B!r}",
        )
    d = cfg.get("actuator.delay_samples", 0)
    if d > MAX_DELAY:
        raise ConfigError(
            "actuator.delay_samples",
            f"must be <= {MAX_DELAY} (the queue of delayed voltages is carried and shifted every sample), got {d!r}",
        )
    if d >= n:
        raise ConfigError("actuator.delay_samples", f"must be < the number of samples ({n}): no control would ever be applied, got {d!r}")


# --------------------------------------------------------------------------- initial pose


def _jacobian(l1: float, l2: float, q) -> np.ndarray:
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    return np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])


def _check_initial_pose(cfg: dict[str, Any]) -> None:
    q = cfg["initial.q"]
    for model in ("actual", "nominal"):
        l1, l2 = cfg[f"plant.{model}.l1"], cfg[f"plant.{model}.l2"]
        det = float(np.linalg.det(_jacobian(l1, l2, q)))
        rel = abs(det) / (l1 * l2)  # = |sin q2|
        if not rel >= SINGULAR_SIN:
            raise ConfigError(
                "initial.q",
                f"q2(0) = {q[1]:.6g} rad is (near) a singular pose of the {model} arm: "
                f"|det J| = l1 l2 |sin q2| = {abs(det):.3g} < {SINGULAR_SIN} l1 l2 (q2 = 0 or pi is singular); "
                f"choose q2 with |sin q2| >= {SINGULAR_SIN}, e.g. q2 = 1.0472 (pi/3), got {q!r}",
            )


# --------------------------------------------------------------------------- reference path


def _rate(cfg: dict[str, Any]) -> tuple[float, str]:
    """(ds/dt, its key): the rate of the path's phase s, which is periodic in 2 pi."""
    if cfg["reference.path"] == "circle":
        return cfg["reference.circle.omega"], "reference.circle.omega"
    return 1.0 / cfg["reference.lemniscate.time_scale"], "reference.lemniscate.time_scale"


_SAMPLE = None


def _sample(ref: Reference, t: np.ndarray) -> np.ndarray:
    """X_r(t) of the loop's reference at the times ``t`` [s] (one compiled call per path type)."""
    global _SAMPLE
    if _SAMPLE is None:
        configure()
        _SAMPLE = jax.jit(sample)
    return np.asarray(_SAMPLE(ref, np.asarray(t, np.float64)))


def _times(cfg: dict[str, Any]):
    """Times t to check: the smooth-start blend densely, then one period of the path's phase; and
    the mask of the blend's samples."""
    rate, _ = _rate(cfg)
    T, Ts = cfg["simulation.duration"], cfg["reference.smooth_start"]
    ts, blend = [], []
    if Ts > 0:  # the quintic blend from X(0) over [0, Ts] (reference._raw)
        Tb = min(Ts, T)
        want = abs(rate) * Tb / _TWO_PI * 512  # 512 samples per turn of the path
        nb = _MAX_BLEND_SAMPLES if not want < _MAX_BLEND_SAMPLES else max(2001, math.ceil(want) + 1)
        ts.append(np.linspace(0.0, Tb, nb))
        blend.append(np.ones(nb, bool))
    if Ts < T:  # the path itself over [Ts, T]: at most one period of its phase s = rate t
        s0, span = rate * Ts, rate * (T - Ts)
        if not math.isfinite(span) or abs(span) >= _TWO_PI:
            s = np.linspace(0.0, _TWO_PI, SAMPLES_PER_TURN)
            # time of the first visit of phase s after Ts
            with np.errstate(all="ignore"):
                t = Ts + np.mod(np.sign(rate) * (s - s0), _TWO_PI) / abs(rate)
            if not np.all(np.isfinite(t)):
                t = np.full_like(s, Ts)
        else:
            t = np.linspace(Ts, T, SAMPLES_PER_TURN)
        ts.append(t)
        blend.append(np.zeros(len(t), bool))
    return np.concatenate(ts), np.concatenate(blend)


def _samples(cfg: dict[str, Any]):
    """Times t, path points X_r(t), the path at t without the blend, and the blend mask."""
    t, blend = _times(cfg)
    # the smooth start blends from the actual arm's X(0); without one, X0 is not used
    X0 = np.asarray(arm(cfg, "plant.actual").fk(np.asarray(cfg["initial.q"], float))) if blend.any() else np.zeros(2)
    ref = reference(cfg, X0)
    X = _sample(ref, t)
    raw = _sample(ref.replace(smooth_start=np.float64(0.0)), t) if blend.any() else X
    return t, X, raw, blend


def _check_reference(cfg: dict[str, Any]) -> None:
    l1, l2 = cfg["plant.nominal.l1"], cfg["plant.nominal.l2"]
    lo, hi = abs(l1 - l2) + MARGIN, l1 + l2 - MARGIN
    circle = cfg["reference.path"] == "circle"
    path_key = "reference.circle.amplitude" if circle else "reference.lemniscate.offset"
    x_wall = _x_wall(cfg)
    with np.errstate(all="ignore"):
        t, X, raw, blend = _samples(cfg)
        if not np.all(np.isfinite(X)):
            _, rate_key = _rate(cfg)
            raise ConfigError(
                rate_key, f"the reference path is not finite when sampled over [0, {cfg['simulation.duration']:g}] s; got {cfg[rate_key]!r}"
            )

        def held(P):  # where the arm is asked to be: held at the wall in contact
            return _held_at_wall(cfg, P)

        def ok(P):
            r = np.hypot(P[:, 0], P[:, 1])
            return (r >= lo) & (r <= hi)

        good = ok(held(X))
        if lo > hi:
            good[:] = False
        if good.all():
            return
        i = int(np.argmin(good))
        key = path_key
        r = float(np.hypot(*held(X[i : i + 1])[0]))
        beyond = X[i] @ _normal(cfg) > x_wall
        if beyond and ok(X[i : i + 1])[0]:
            key = "environment.x_e"
            fix = "move the wall so that the arm, held at it, stays in its workspace"
        elif blend[i] and ok(held(raw[i : i + 1]))[0]:
            key = "reference.smooth_start"
            fix = "the blend from X(0) to the path cuts through the singular region; change initial.q or the blend time"
        elif circle:
            A, (p1, p2) = cfg["reference.circle.amplitude"], cfg["reference.circle.phase"]
            if lo <= A <= hi:  # a true circle of this amplitude fits: the phases flatten it into an ellipse
                key = "reference.circle.phase"
                fix = f"phases {p1:.4g}, {p2:.4g} make an ellipse of semi-axes up to {A * math.sqrt(1 + abs(math.cos(p2 - p1))):.4g} m and down to {A * math.sqrt(1 - abs(math.cos(p2 - p1))):.4g} m; use phases pi/2 apart for a circle of radius A (Cases 1-2: -pi/6, pi/3)"
            elif r > hi:
                fix = f"use an amplitude below about {A * hi / r:.3g} m (Cases 1-2: 1.6)"
            else:
                fix = f"use an amplitude above {lo:.3g} m (Cases 1-2: 1.6)"
        else:
            fix = "move the centre so that the whole lemniscate stays inside the reach (Case 3: [0.25, 0.8])"
    at_wall = f", held at the wall x = {x_wall:.4g} m," if beyond else ""
    raise ConfigError(
        key,
        f"the reference leaves the workspace of the nominal arm: at t = {t[i]:.4g} s X_r = ({X[i, 0]:.4g}, {X[i, 1]:.4g}) m"
        f"{at_wall} is {r:.6g} m from the base, outside [{lo:.4g}, {hi:.4g}] m "
        f"(|l1 - l2| to l1 + l2, less a {MARGIN} m margin from the singular boundary); {fix}; got {cfg[key]!r}",
    )
