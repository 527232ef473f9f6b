"""Many drawn models, one compiled call: what every study of many runs shares.

A *draw* is run i of a scenario's perturbation set (:func:`anic.scenario.specs.sample_run`): its
overrides depend on (seed, i) only. :func:`prepare` turns a draw into a model (resolve, the limit
rule, build, the sensor flags a perturbed key needs) or the one-line reason why it cannot be built
(an *invalid* draw, recorded, never resampled). :func:`simulate` runs a fixed layout of lanes in calls
of exactly W lanes of :func:`anic.engine.simulate_metrics_batch` (the engine of ``anic run``; metrics
accumulated inside the loop), split over D devices, and returns one row per lane.

XLA's CPU code for a vmapped batch is not bitwise the same for every batch size or lane (vectorised
lanes and remainder lanes round differently, and contact switching amplifies a last-bit difference to
~1e-3), so a study fixes the width and each run's lane; the other lanes of a call do not affect it.

One rule for bad draws (:func:`check_draws`): a study whose probed draws are all invalid stops
before anything is written, naming the key and the fix; one with some invalid draws says how many.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .. import cengine
from ..control.reference import position_velocity
from ..engine import Model, simulate_metrics_batch, stack
from ..errors import ArgumentError, ConfigError
from ..metrics import ONLINE_KEYS
from ..scenario.build import build
from ..scenario.resolve import resolve
from ..scenario.specs import Spec, sample_run

__all__ = [
    "Draw",
    "check_draws",
    "force_flags",
    "invalid_row",
    "limit_problem",
    "mesh",
    "prepare",
    "reference_depth",
    "result_row",
    "simulate",
    "structure",
]

#: Keys whose zero value switches a static flag off in the sensors (:func:`anic.scenario.parts.sensors`).
#: When one is perturbed, the flag is forced on for every run: a noise of std 0 adds exactly 0, a filter
#: with tau 0 has gain 1 (passes the force through, up to rounding), so the result is the same.
_NOISE_KEYS = ("sensors.q_noise_std", "sensors.force_noise_std")
_FILTER_KEYS = ("sensors.force_filter_tau",)
#: Limits for which 0 means "none": forcing the flag on would turn a 0 into a limit of 0 V / 0 A,
#: so a perturbed limit must stay > 0; a run that samples 0 is recorded as invalid.
_LIMIT_KEYS = ("actuator.voltage_limit", "actuator.current_limit")


@dataclass(frozen=True)
class Draw:
    """A prepared draw: its sampled parameter values, its model (None if it is invalid) and why not."""

    params: dict[str, float]
    model: Model | None
    error: ConfigError | None = None

    @property
    def reason(self) -> str:
        return "" if self.error is None else str(self.error)


#: the reference is checked every REFERENCE_CHECK_EVERY samples by :func:`reference_depth`
REFERENCE_CHECK_EVERY = 10


@jax.jit
def _reference_depth(m: Model):
    t = jnp.arange(0, m.n_steps, REFERENCE_CHECK_EVERY) * m.dt
    X_r = jax.vmap(lambda s: position_velocity(m.reference, s)[0])(t)
    return jnp.max(jax.vmap(m.plant.environment.penetration)(X_r))


def reference_depth(m: Model) -> float:
    """How far the reference goes past the *actual* surface, at its deepest [m] (every 10th sample):
    max_t p(X_r(t)), p the plant's penetration along the actual wall's normal. A study reads it to say
    when a drawn wall is out of the reference's reach (the run then asks for no contact at all); no
    controller sees it."""
    return float(_reference_depth(m))


def limit_problem(cfg: Mapping[str, Any], overrides: Mapping[str, Any]) -> ConfigError | None:
    """Why a drawn run cannot join the batch (None if it can): a perturbed limit drawn as 0."""
    for key in _LIMIT_KEYS:
        if key in overrides and not cfg[key] > 0:
            return ConfigError(
                key,
                f"sampled {cfg[key]:g}; 0 means no limit, which would change the compiled structure, so a perturbed limit must stay > 0",
            )
    return None


def force_flags(m: Model, keys: set[str]) -> Model:
    """The model with the sensor flags forced on that a perturbed noise or filter key needs (see _NOISE_KEYS)."""
    if keys & set(_NOISE_KEYS) and not m.sensors.noisy:
        m = m.replace(sensors=m.sensors.replace(noisy=True))
    if keys & set(_FILTER_KEYS) and not m.sensors.filtered:
        m = m.replace(sensors=m.sensors.replace(filtered=True))
    return m


def prepare(
    base: Mapping[str, Any],
    specs: list[Spec],
    seed: int,
    i: int,
    vary_sensor_seed: bool = False,
    overrides: Mapping[str, Any] | None = None,
) -> Draw:
    """Draw run i of ``specs`` on ``base`` (plus ``overrides``, a tuning candidate's keys) and build it."""
    scenario = {**base, **(overrides or {})}
    drawn, params = sample_run(scenario, specs, seed, i, vary_sensor_seed) if specs else ({}, {})
    try:
        cfg = resolve(None, {**scenario, **drawn})
        why = limit_problem(cfg, drawn)
        if why is not None:
            return Draw(params, None, why)
        return Draw(params, force_flags(build(cfg), set(drawn)))
    except ConfigError as e:
        return Draw(params, None, e)


def check_draws(draws: list[Draw], what: str, say: Callable[[str], None], fix: str) -> None:
    """The rule for invalid draws: all of ``draws`` invalid -> :class:`ConfigError` naming the first
    one's key (nothing has been written yet); some -> a line for ``say`` with the count and the most
    common reason."""
    bad = [d for d in draws if d.model is None]
    if not bad:
        return
    reasons: dict[str, int] = {}
    for d in bad:
        reasons[d.reason] = reasons.get(d.reason, 0) + 1
    common = max(reasons, key=lambda r: reasons[r])
    if len(bad) == len(draws):
        first = bad[0].error
        assert first is not None
        raise ConfigError(
            first.key, f"every one of the {len(draws)} {what} is invalid, so nothing would be simulated: {first.problem}; {fix}"
        )
    say(f"{len(bad)} of {len(draws)} {what} are invalid (recorded, not simulated); most often: {common}")


def structure(m: Model):
    """The static structure of a model: its tree and its leaves' shapes (what one compiled call fixes)."""
    leaves, tree = jax.tree_util.tree_flatten(m)
    return tree, tuple(np.shape(x) for x in leaves)


def mesh(devices: int) -> Mesh | None:
    """A 1-D mesh over the first ``devices`` local devices (None for one device)."""
    if devices <= 1:
        return None
    have = jax.local_devices()
    if len(have) < devices:
        raise ArgumentError(
            "--devices",
            f"{devices} devices requested but this process has {len(have)}; on CPU start it with "
            f"XLA_FLAGS=--xla_force_host_platform_device_count={devices} (the anic command sets it itself)",
        )
    return Mesh(np.array(have[:devices]), ("lanes",))


def _call(models: list[Model], mesh_: Mesh | None) -> dict[str, np.ndarray]:
    """One call of :func:`anic.engine.simulate_metrics_batch` on ``models`` (one lane each, stacked in
    NumPy), split along the lanes over ``mesh_``'s devices if given; the metrics as NumPy arrays."""
    batch = stack(models)
    if mesh_ is not None:
        batch = jax.device_put(batch, NamedSharding(mesh_, PartitionSpec("lanes")))
    return {name: np.asarray(v) for name, v in simulate_metrics_batch(batch).items()}


def simulate(
    lanes: list[Model | None], width: int, mesh_: Mesh | None = None, key: str = "montecarlo.perturb", backend: str = "jax"
) -> list[dict[str, Any] | None]:
    """Simulate a layout of lanes (None: a lane whose row is not wanted, filled with another model) in
    consecutive calls of exactly ``width`` lanes per device (``width`` x D in all; the last call is
    filled up too). A call whose lanes are all None is skipped. Returns one row (:func:`result_row`)
    per lane, None for the None lanes. A lane whose compiled structure differs from the others is a
    :class:`ConfigError` naming ``key`` (the perturbation set, or the tuned keys). ``backend="c"``:
    the lanes given run one by one in the C loop (:func:`anic.cengine.simulate_metrics_batch`, one
    thread per core; no filler lanes, and a lane's result does not depend on its neighbours)."""
    D = 1 if mesh_ is None else int(mesh_.devices.size)
    per_call = width * D
    present = [m for m in lanes if m is not None]
    if not present:
        return [None] * len(lanes)
    ref = structure(present[0])
    for i, m in enumerate(lanes):
        if m is not None and structure(m) != ref:
            raise ConfigError(
                key,
                f"lane {i}: a drawn or tuned value changes the compiled structure of the loop "
                "(it switches a term, a sensor model or a limit on or off, e.g. a value of 0); "
                "keep perturbed and tuned values away from 0",
            )
    rows: list[dict[str, Any] | None] = [None] * len(lanes)
    if backend == "c":
        where = [i for i, m in enumerate(lanes) if m is not None]
        out = cengine.simulate_metrics_batch([lanes[i] for i in where])  # type: ignore[misc]
        for pos, i in enumerate(where):
            rows[i] = result_row(out, pos)
        return rows
    for s in range(0, len(lanes), per_call):
        part = lanes[s : s + per_call]
        if all(m is None for m in part):
            continue
        filler = next(m for m in part if m is not None)
        models = [m if m is not None else filler for m in part] + [filler] * (per_call - len(part))
        out = _call(models, mesh_)
        for pos, m in enumerate(part):
            if m is not None:
                rows[s + pos] = result_row(out, pos)
    return rows


def result_row(out: Mapping[str, np.ndarray], pos: int) -> dict[str, Any]:
    """Status, error, divergence and metrics of lane ``pos`` of a batched result."""
    div = bool(out["diverged"][pos])
    return {
        "status": "diverged" if div else "ok",
        "error": "",
        "diverged": div,
        "diverged_at_s": float(out["diverged_at_s"][pos]) if div else math.nan,
        **{k: float(out[k][pos]) for k in ONLINE_KEYS},
    }


def invalid_row(err: str) -> dict[str, Any]:
    """The row of a run that could not be built (``err`` says why): NaN metrics."""
    return {"status": "invalid", "error": err, "diverged": False, "diverged_at_s": math.nan, **{k: math.nan for k in ONLINE_KEYS}}
