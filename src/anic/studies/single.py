"""One run of a scenario, end to end: resolve, build, simulate, metrics (:func:`run`, ``anic run``)."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import numpy as np

from .. import cengine
from ..engine import Model, compiled
from ..errors import ArgumentError
from ..metrics import compute, health_config
from ..results.rundir import RunResult
from ..scenario.build import build
from ..scenario.resolve import resolve

__all__ = ["run"]


def run(
    source: str | Path | None = "case1",
    overrides: dict[str, Any] | None = None,
    variant: str | None = None,
    *,
    config: dict[str, Any] | None = None,
    model: Model | None = None,
    log: Callable[[str], None] | None = None,
    backend: str = "jax",
    **ablation,
) -> RunResult:
    """Resolve a scenario, simulate it and compute its metrics.

    ``source`` is a preset name or a TOML path; ``overrides`` dotted keys; ``variant``
    ``corrected``/``as_printed``. Pass ``config`` (an already resolved scenario) instead
    to skip resolution, and ``model`` (built from that config, possibly with other blocks,
    e.g. a baseline controller) to skip building. Extra keywords (``true_states``,
    ``observer_learn``, ``controller_learn``, ``robust``) are passed to :func:`anic.build`.
    ``backend``: ``"jax"`` (the engine compiled by XLA, the reference) or ``"c"`` (the same loop
    generated as C, :mod:`anic.cengine`: equal to rounding, docs/performance.md).
    Raises :class:`anic.ConfigError` on bad input.
    """
    check_backend(backend)
    cfg = config if config is not None else resolve(source, overrides, variant)
    say = log or (lambda s: None)
    m = model if model is not None else build(cfg, **ablation)
    if backend == "c" and not cengine.cached(m, "run"):
        say("generating the loop's C and compiling it (once per model structure; an arm takes up to a minute or two)")
    t0 = time.perf_counter()
    fn, fresh = compiled(m) if backend == "jax" else cengine.program(m, "run")
    t_compile = time.perf_counter() - t0
    if fresh:
        say(f"compiled in {t_compile:.2f} s")
    say(f"simulating {cfg['simulation.duration']:g} s at dt = {cfg['simulation.dt']:g} s ({m.n_steps} samples)")
    t0 = time.perf_counter()
    sig, weights, div, t_div, _ = jax.block_until_ready(fn(m))
    wall = time.perf_counter() - t0
    sig = {k: np.asarray(v) for k, v in sig.items()}
    weights = {k: np.asarray(v) for k, v in weights.items()}
    metrics = compute(sig, bool(div), float(t_div), **health_config(cfg))
    metrics["wall_time_s"] = wall
    metrics["compile_time_s"] = t_compile if fresh else 0.0
    return RunResult(cfg, sig, weights, metrics, m, backend)


def check_backend(backend: str) -> str:
    """``backend`` if it is one of :data:`anic.cengine.BACKENDS`, else an :class:`ArgumentError`."""
    if backend not in cengine.BACKENDS:
        raise ArgumentError("--backend", f"expected one of {', '.join(cengine.BACKENDS)}, got {backend!r}")
    return backend
