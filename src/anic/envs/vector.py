"""``ContactVectorEnv``: B ``anic/Contact-v0`` environments stepped in one compiled call.

::

    envs = gymnasium.make_vec("anic/Contact-v0", num_envs=1024, vectorization_mode="vector_entry_point",
                              scenario="case1", randomize=True)
    obs, info = envs.reset(seed=0)                     # obs["q"].shape == (1024, 2)
    obs, rewards, terminated, truncated, info = envs.step(actions)   # actions: (1024, 2) [V]

Each lane is :mod:`anic.envs.core` under ``jax.vmap``: the same functions as :class:`ContactEnv`, so
lane j of a batch equals a single environment given the same plant and actions (tests/test_gym.py).
Autoreset is Gymnasium's default ``next-step`` mode: the step after a lane terminated or truncated
resets that lane (its observation is the reset one, reward 0, not done). With ``randomize=True``,
:meth:`reset` draws one Monte Carlo plant per lane (runs i_j of the scenario's ``montecarlo.perturb``
set, the i_j drawn from the seeded generator, or ``options={"draws": [...]}``); an autoreset lane
starts again on its own plant. ``residual=True`` is :class:`ResidualANIC`'s mode for every lane.
docs/performance.md measures the steps per second at B = 1, 64 and 1024.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .._setup import configure
from ..engine import stack
from ..errors import ArgumentError
from .contact import ContactEnv, _numpy

__all__ = ["ContactVectorEnv"]


def _compile(fns, batched_model: bool):
    """(reset, step) of B lanes: the single environment's pure flat functions (:class:`ContactEnv`'s
    ``_Compiled``) under ``vmap``, over one packed model or one per lane. ``step`` takes each lane's reset
    state and observation too (fixed between resets), for the next-step autoreset."""
    m_axis = 0 if batched_model else None

    def one_step(p, x, a, x0, obs0):
        x2, obs, r, term, trunc, u, _, terms = fns.step_flat(p, x, a)
        was = fns.unravel_state(x).done  # next-step autoreset: a lane that ended last step starts again now
        keep = lambda fresh, stepped: jnp.where(was, fresh, stepped)
        return keep(x0, x2), jax.tree_util.tree_map(keep, obs0, obs), keep(0.0, r), term & ~was, trunc & ~was, u, keep(0.0, terms)

    reset = jax.jit(jax.vmap(fns.reset_flat))  # over rows of packed models (one row when every lane has the same)
    step = jax.jit(jax.vmap(one_step, in_axes=(m_axis, 0, 0, 0, 0)))
    return reset, step


def _pack_lanes(fns, models, task):
    """The stacked models of the lanes, packed one row each."""
    return jax.vmap(lambda mm: fns.pack(mm, task))(models)


class ContactVectorEnv(VectorEnv):
    """``num_envs`` environments of one scenario (module docstring); the arguments are :class:`ContactEnv`'s."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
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
        if not (isinstance(num_envs, int | np.integer) and num_envs >= 1):
            raise ArgumentError("num_envs", f"must be a whole number >= 1, got {num_envs!r}")
        # one single environment holds the scenario, its checks, the spaces and the draws
        self.single = ContactEnv(
            scenario,
            overrides,
            variant=variant,
            randomize=randomize,
            estimates=estimates,
            residual=residual,
            reward_scale=reward_scale,
            residual_bound=residual_bound,
            **keys,
        )
        self.num_envs = int(num_envs)
        self.cfg, self.task, self.n, self.dt = self.single.cfg, self.single.task, self.single.n, self.single.dt
        self.randomize = bool(randomize)
        self.single_action_space = self.single.action_space
        self.single_observation_space = self.single.observation_space
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        fns = self.single._fns
        self._reset_fn, self._step_fn = _compile(fns, self.randomize)
        self.models = self.single.model  # stacked draws after reset() under randomize
        self._p = None if self.randomize else fns.pack(self.models, self.task)
        self._start: tuple | None = None  # each lane's reset state and observation (the autoreset's)
        self.draws: list[int] | None = None
        self._state: Any = None
        self._k = np.zeros(self.num_envs, np.int64)  # each lane's sample index (info["t"])
        self._ended = np.zeros(self.num_envs, bool)  # lanes that ended last step (they reset at this one)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(seed)
        options = options or {}
        unknown = set(options) - {"draws"}
        if unknown:
            raise ArgumentError(
                "options", f"unknown option(s) {sorted(unknown)}; the vector environment takes 'draws' (Monte Carlo run indices)"
            )
        if self.randomize:
            draws = options.get("draws")
            if draws is None:
                draws = [int(x) for x in self.np_random.integers(0, 2**31 - 1, self.num_envs)]
            elif len(draws) != self.num_envs:
                raise ArgumentError("options", f"'draws' needs {self.num_envs} run indices (one per lane), got {len(draws)}")
            picked = [self.single._draw(int(i)) for i in draws]
            self.draws = [i for i, _ in picked]
            self.models = stack([m for _, m in picked])
            self._p = _pack_lanes(self.single._fns, self.models, self.task)
        elif "draws" in options:
            raise ArgumentError("options", "'draws' picks Monte Carlo plants: make the environment with randomize=True")
        self._state, obs = self._reset_fn(self._p) if self.randomize else self._reset_batch()
        self._start = (self._state, obs)
        self._k[:], self._ended[:] = 0, False
        return _numpy(obs), self._info({"t": np.zeros(self.num_envs)})

    def _info(self, info: dict) -> dict:
        """``info`` with each lane's ``draw`` (the Monte Carlo run; -1 and mask False without randomize)
        and Gymnasium's ``_key`` masks."""
        every = np.ones(self.num_envs, bool)
        draw = np.asarray(self.draws if self.draws is not None else [-1] * self.num_envs, np.int64)
        out = {**info, "draw": draw}
        for k in list(out):
            out[f"_{k}"] = every if k != "draw" or self.draws is not None else ~every
        return out

    def _reset_batch(self):
        """The reset of every lane on the one model (no draws): the single lane's reset, repeated."""
        assert self._p is not None  # packed at construction when there are no draws
        x, obs = self._reset_fn(self._p[None])
        rep = lambda a: np.repeat(np.asarray(a), self.num_envs, axis=0)
        return jnp.asarray(rep(x)), {k: jnp.asarray(rep(v)) for k, v in obs.items()}

    def step(self, actions):
        if self._start is None:
            raise ArgumentError("step", "call reset() first")
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, self.n):
            raise ArgumentError(
                "actions", f"expected shape ({self.num_envs}, {self.n}): armature voltages [V] per lane and joint, got {a.shape}"
            )
        if not np.isfinite(a).all():
            raise ArgumentError(
                "actions", "must be finite; lanes with NaN or inf: " + str(np.flatnonzero(~np.isfinite(a).all(axis=1)).tolist())
            )
        b = self.single.action_bound
        a = np.clip(a, -b, b)  # the documented box (the residual's, too)
        self._state, obs, r, term, trunc, u, terms = self._step_fn(self._p, self._state, a, *self._start)
        # the time of the sample each lane acted at: 0 in a lane that autoresets now (its reset sample)
        self._k = np.where(self._ended, 0, self._k)
        t = self._k * self.dt
        term, trunc = np.asarray(term), np.asarray(trunc)
        self._k = np.where(self._ended, 0, self._k + 1)
        self._ended = term | trunc
        info = self._info({"t": t, "u": np.asarray(u), "reward_terms": np.asarray(terms)})
        return _numpy(obs), np.asarray(r), term, trunc, info
