"""``anic/Contact-v0``: a Gymnasium environment of an electrically driven arm pressing on a wall.

::

    import anic, gymnasium
    env = gymnasium.make("anic/Contact-v0", scenario="case1", **{"simulation.duration": 10.0})
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

- **Scenario**: any preset, TOML file (an own arm's included) or resolved scenario, with dotted
  overrides (``overrides={...}`` or keyword arguments with dotted names, as above).
- **Action**: the armature voltages u [V], one per joint, a Box of ±``actuator.voltage_limit``, or of
  ±``simulation.voltage_plausible`` (1000 V by default: beyond it a run does not regulate) when the
  scenario sets no limit; an action outside the box is clipped to it. With :class:`anic.envs.ResidualANIC`
  the action is added to the scenario's controller's voltage (zero action = that controller exactly).
- **Observation**: a dict of what a real arm measures and the task asks, in the scenario's task
  coordinates: ``q`` [rad] (measured: the scenario's encoder noise and quantisation), ``F_e`` [N] (the
  force sensor: noise, filter), the reference ``X_r`` [m], ``dX_r`` [m/s] and the desired force ``F_d``
  [N]; with ``estimates=True`` also the observer's ``q_hat``, ``dq_hat`` [rad/s] and ``i_hat`` [A].
  ``gymnasium.wrappers.FlattenObservation`` makes it one vector.
- **Reward**: the per-sample form of ``anic tune``'s objective with the scenario's ``tune.weights``
  (:mod:`anic.envs.core`; docs/gym.md).
- **Episode**: ``simulation.duration`` at ``simulation.dt`` (``truncated`` at its end); ``terminated``
  on divergence. The drive's delay and limits are the scenario's.
- **Randomisation**: ``randomize=True`` draws the plant of each episode from the scenario's
  ``montecarlo.perturb`` set: run i of ``anic montecarlo`` (seed ``montecarlo.seed``), i drawn from the
  generator :meth:`reset` seeds; ``reset(options={"draw": i})`` picks run i (a study's worst run, say).

The numerics are :mod:`anic.envs.core` compiled once per model structure (a drawn plant reuses it).
"""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Any

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces
from jax.flatten_util import ravel_pytree

from .._setup import configure
from ..errors import ArgumentError, ConfigError
from ..metrics import position_axes
from ..results.tune_report import SCALES
from ..scenario.arm import is_pose, task_dim
from ..scenario.build import build
from ..scenario.resolve import resolve
from ..scenario.schema import SCHEMA
from ..scenario.specs import parse_spec, parse_weights
from ..studies.batch import prepare
from . import core

__all__ = ["ContactEnv", "task_of"]

#: the tuner's objective terms that have a per-sample form (core.Task's weights)
REWARD_TERMS = {
    "rms_pos_err_free_m": "w_pos",
    "rms_orient_err_free_rad": "w_orient",
    "rms_force_err_contact_N": "w_force",
    "voltage_excess": "w_volt",
    "rms_voltage_step_V": "w_chatter",
}
#: how many Monte Carlo runs a reset tries before it gives up on a perturbation set of invalid draws
MAX_REDRAWS = 100


#: the environment's own arguments (besides the scenario's dotted keys), for the did-you-mean of a misspelt one
ENV_ARGUMENTS = ("scenario", "overrides", "variant", "randomize", "estimates", "residual", "reward_scale", "residual_bound")
#: the default box of a residual action: this share of the environment's action bound (docs/gym.md)
RESIDUAL_SHARE = 0.1


def task_of(cfg: dict, reward_scale: float = 1.0) -> core.Task:
    """The reward's constants and the action bound of a resolved scenario (:class:`anic.envs.core.Task`)."""
    if isinstance(reward_scale, bool) or not isinstance(reward_scale, int | float) or not (reward_scale > 0 and np.isfinite(reward_scale)):
        raise ArgumentError("reward_scale", f"must be a positive number, got {reward_scale!r}")
    weights = parse_weights(cfg["tune.weights"])
    other = [k for k, w in weights.items() if w and k not in REWARD_TERMS]
    if other:
        raise ConfigError(
            "tune.weights",
            f"{', '.join(other)} has no per-sample form for the environment's reward; it has {', '.join(REWARD_TERMS)} "
            "(give the others weight 0)",
        )
    w = {attr: weights.get(key, 0.0) for key, attr in REWARD_TERMS.items()}
    if not is_pose(cfg):
        w["w_orient"] = 0.0
    limit = float(cfg["actuator.voltage_limit"])
    bound = limit if limit > 0 else float(cfg["simulation.voltage_plausible"])
    if not bound > 0:
        raise ConfigError(
            "simulation.voltage_plausible", "is 0 and no actuator.voltage_limit is set: the action box needs a bound, set either"
        )
    f = lambda x: jnp.asarray(float(x), jnp.float64)
    return core.Task(
        F_on=f(cfg["controller.contact_force_on"]),
        F_off=f(cfg["controller.contact_force_off"]),
        t_lost=f(cfg["controller.contact_lost_time"]),
        s_pos=f(cfg["montecarlo.success_pos_m"]),
        s_force=f(cfg["montecarlo.success_force_N"]),
        s_orient=f(SCALES["rms_orient_err_free_rad"]),
        w_pos=f(w["w_pos"]),
        w_orient=f(w["w_orient"]),
        w_force=f(w["w_force"]),
        w_volt=f(w["w_volt"]),
        w_chatter=f(w["w_chatter"]),
        v_lim=f(cfg["tune.voltage_limit"] or cfg["actuator.voltage_limit"]),
        u_bound=f(bound),
        penalty=f(cfg["tune.divergence_penalty"]),
        duration=f(cfg["simulation.duration"]),
        reward_scale=f(reward_scale),
        n_pos=position_axes(task_dim(cfg)),
    )


def scenario_of(scenario: str | Path | dict, overrides: dict | None, keys: dict, variant: str | None) -> dict:
    """The resolved scenario of the environment's arguments (``overrides`` and dotted keyword keys together).
    An undotted keyword (not an argument of the environment, and no scenario key is undotted) is an
    :class:`anic.ArgumentError` naming the nearest argument or scenario key (``randomise`` -> ``randomize``);
    a dotted one that is no scenario key is :func:`resolve`'s one-line error, with its own suggestion."""
    for k in keys:
        if "." not in k:  # every scenario key is dotted: an undotted keyword is a (misspelt) argument; dotted ones resolve() checks
            tails = {key.rpartition(".")[2]: key for key in SCHEMA}  # `duration` -> `simulation.duration`
            near = difflib.get_close_matches(k, [*ENV_ARGUMENTS, *tails], n=1, cutoff=0.7)
            near = [tails.get(x, x) if x not in ENV_ARGUMENTS else x for x in near]
            raise ArgumentError(
                k,
                "is neither an argument of the environment nor a scenario key"
                + (
                    f" (did you mean {near[0]!r}?)" if near else f"; the arguments are {', '.join(ENV_ARGUMENTS)}, and dotted scenario keys"
                ),
            )
    both = {**(overrides or {}), **keys}
    if isinstance(scenario, dict):
        return resolve(None, {**scenario, **both}) if both else scenario
    return resolve(scenario, both, variant)


class _Compiled:
    """The core's functions compiled once per (model structure, flags). The model, the task and the
    state travel as one flat vector each (``ravel_pytree``): a call passes three arrays, not hundreds
    of leaves, and a drawn plant of the same structure reuses the compiled code. ``reset_flat`` and
    ``step_flat`` are the pure functions (the vectorised environment maps them over lanes), ``reset``
    and ``step`` their compiled forms."""

    def __init__(self, m, task: core.Task, residual: bool, estimates: bool):
        _, unravel_p = ravel_pytree((m, task))
        _, unravel_s = ravel_pytree(core.reset(m))
        self.pack = lambda m_, task_: ravel_pytree((m_, task_))[0]
        self.unravel_state = unravel_s

        def reset_flat(p):
            m_, _ = unravel_p(p)
            s = core.reset(m_)
            return ravel_pytree(s)[0], core.observe(m_, s, estimates)

        def step_flat(p, x, a):
            m_, task_ = unravel_p(p)
            s2, r, term, trunc, u, u_model, terms = core.step(m_, task_, unravel_s(x), a, residual)
            return ravel_pytree(s2)[0], core.observe(m_, s2, estimates), r, term, trunc, u, u_model, terms

        self.reset_flat, self.step_flat = reset_flat, step_flat
        self.reset = jax.jit(reset_flat)
        self.step = jax.jit(step_flat)


def observation_space(n: int, d: int, estimates: bool) -> spaces.Dict:
    box = lambda size: spaces.Box(-np.inf, np.inf, (size,), np.float64)
    parts: dict[str, spaces.Space] = dict(q=box(n), F_e=box(d), X_r=box(d), dX_r=box(d), F_d=box(d))
    if estimates:
        parts.update(q_hat=box(n), dq_hat=box(n), i_hat=box(n))
    return spaces.Dict(parts)


class ContactEnv(gymnasium.Env):
    """The arm of a scenario, driven by voltages, one control period per :meth:`step` (module docstring).

    Attributes: ``cfg`` (the resolved scenario), ``model`` (the :class:`anic.Model` of the current
    episode: a Monte Carlo draw under ``randomize``), ``task`` (the reward's constants), ``n`` joints,
    ``d`` task coordinates, ``dt`` [s], ``frame`` (the told wall's frame, rows n, t1, t2 in task
    coordinates; None when it is the task's own axes), ``draw`` (the episode's Monte Carlo run, or None).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        scenario: str | Path | dict = "case1",
        overrides: dict[str, Any] | None = None,
        *,
        variant: str | None = None,
        randomize: bool = False,
        estimates: bool = False,
        residual: bool = False,
        reward_scale: float = 1.0,
        residual_bound: float | None = None,
        **keys: Any,
    ):
        configure()
        self.cfg = scenario_of(scenario, overrides, keys, variant)
        self.randomize = bool(randomize)
        self.estimates = bool(estimates)
        self._specs = [parse_spec(s) for s in self.cfg["montecarlo.perturb"]] if randomize else []
        if randomize and not self._specs:
            raise ArgumentError(
                "randomize", "the scenario has no montecarlo.perturb set to draw plants from; add one or pass randomize=False"
            )
        self.model = self._draw(0)[1] if randomize else build(self.cfg)  # a draw's structure: every draw shares it
        self.task = task_of(self.cfg, reward_scale)
        m = self.model
        self.n = int(np.shape(m.q0)[0])
        self.d = int(np.shape(m.reference.X0)[0])
        self.dt = float(m.dt)
        self.n_steps = int(m.n_steps)
        self.frame = None if m.reference.frame is None else np.asarray(m.reference.frame)
        self.observation_space = observation_space(self.n, self.d, self.estimates)
        self._residual = bool(residual)
        self._set_box(residual_bound)
        self._fns = _Compiled(self.model, self.task, self._residual, self.estimates)
        self._p = self._fns.pack(self.model, self.task)
        self._state = None
        self._k, self._done = 0, False
        self.draw: int | None = None

    # ------------------------------------------------------------------ the residual mode (ResidualANIC)
    @property
    def residual(self) -> bool:
        """True when the action is added to the scenario's controller's voltage (:class:`ResidualANIC`)."""
        return self._residual

    def set_residual(self, on: bool, bound: float | None = None) -> None:
        """Switch the residual mode; ``bound`` [V]: the residual action's box (default
        :data:`RESIDUAL_SHARE` of the action bound)."""
        if bool(on) != self._residual:
            self._residual = bool(on)
            self._fns = _Compiled(self.model, self.task, self._residual, self.estimates)
            self._state = None
        self._set_box(bound)

    def _set_box(self, residual_bound: float | None) -> None:
        """The action box: ±the action bound (``task.u_bound``), or in the residual mode ±``residual_bound``
        (default ``RESIDUAL_SHARE`` of it: a correction to the controller's voltage, not a second controller)."""
        b = float(self.task.u_bound)
        if self._residual:
            b = RESIDUAL_SHARE * b if residual_bound is None else residual_bound
            if isinstance(b, bool) or not isinstance(b, int | float) or not (b > 0 and np.isfinite(b)):
                raise ArgumentError("residual_bound", f"must be a positive number of volts, got {residual_bound!r}")
        elif residual_bound is not None:
            raise ArgumentError("residual_bound", "bounds a residual action: make the environment with residual=True")
        self.action_bound = float(b)  # [V]: the box is ±this (the residual's in the residual mode)
        self.action_space = spaces.Box(-float(b), float(b), (self.n,), np.float64)

    # ------------------------------------------------------------------ draws
    def _draw(self, i: int):
        """(run index, model) of Monte Carlo run i of the scenario's perturbation set, or the next valid one."""
        for j in range(i, i + MAX_REDRAWS):
            d = prepare(self.cfg, self._specs, int(self.cfg["montecarlo.seed"]), j, bool(self.cfg["montecarlo.vary_sensor_seed"]))
            if d.model is not None:
                return j, d.model
        raise ConfigError("montecarlo.perturb", f"runs {i} to {i + MAX_REDRAWS - 1} are all invalid draws (first: {d.reason})")

    # ------------------------------------------------------------------ the Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - {"draw"}
        if unknown:
            raise ArgumentError("options", f"unknown option(s) {sorted(unknown)}; the environment takes 'draw' (a Monte Carlo run index)")
        if "draw" in options and not self.randomize:
            raise ArgumentError("options", "'draw' picks a Monte Carlo plant: make the environment with randomize=True")
        if self.randomize:
            i = options.get("draw")
            if i is None:
                i = int(self.np_random.integers(0, 2**31 - 1))
            elif not (isinstance(i, int | np.integer) and i >= 0):
                raise ArgumentError("options", f"'draw' must be a run index >= 0, got {i!r}")
            self.draw, self.model = self._draw(int(i))
            self._p = self._fns.pack(self.model, self.task)
        self._state, obs = self._fns.reset(self._p)
        self._k, self._done = 0, False
        return _numpy(obs), {"t": 0.0, "draw": self.draw}

    def step(self, action):
        if self._state is None:
            raise ArgumentError("step", "call reset() first")
        if self._done:
            raise ArgumentError("step", "the episode has ended (terminated or truncated): call reset()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.n,):
            raise ArgumentError("action", f"expected {self.n} armature voltages [V] (one per joint), got shape {a.shape}")
        if not np.isfinite(a).all():
            raise ArgumentError("action", f"must be finite, got {a.tolist()}")
        a = np.clip(a, -self.action_bound, self.action_bound)  # the documented box (the residual's, too)
        s, obs, r, term, trunc, u, u_model, terms = self._fns.step(self._p, self._state, a)
        self._state = s
        t = self._k * self.dt
        self._k += 1
        term, trunc = bool(term), bool(trunc)
        self._done = term or trunc
        info = {"t": t, "u": np.asarray(u), "draw": self.draw, "reward_terms": dict(zip(core.REWARD_TERMS, np.asarray(terms).tolist()))}
        if self._residual:
            info["u_model"] = np.asarray(u_model)
        if term:
            info["diverged_at_s"] = t
        return _numpy(obs), float(r), term, trunc, info

    @property
    def state(self) -> core.EnvState | None:
        """The current :class:`anic.envs.core.EnvState` (JAX arrays), None before :meth:`reset`."""
        return None if self._state is None else self._fns.unravel_state(self._state)


def _numpy(obs: dict) -> dict:
    return {k: np.asarray(v) for k, v in obs.items()}
