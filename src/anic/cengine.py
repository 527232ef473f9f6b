"""The engine's closed loop compiled to C: ``backend="c"`` of :func:`anic.run` and the studies.

Not a second model: :func:`anic.engine._run` (a whole run, its records) and
:func:`anic.engine._run_metrics` (the Monte Carlo loop's online metrics) — the functions XLA compiles
for the ``jax`` backend — are traced with the model as their input and written out as C by
:mod:`anic.codegen` (the time scans become C loops; the plant's RK4, the sensors' random streams, the
drive, the observer, the controller, the reference and the contact model are the jaxpr's own
operations), compiled with the machine's C compiler and called through ctypes. One program serves
every model of one structure (tree and leaf shapes: what ``anic.engine.compiled`` keys on), so a Monte
Carlo study compiles once; a batch runs its models in threads, one per core (ctypes releases the GIL).

Equal to the engine to rounding: XLA and C order a sum differently and evaluate ``sin``/``log1p`` with
other polynomials; ``erf_inv`` (the sensors' Gaussian noise) is XLA's own expansion
(:mod:`anic.codegen.xla_expand`). Where a loop amplifies rounding (a quantiser, saturation), the two
part slowly (tests/test_cengine.py says how far). The gradient path (``anic tune``'s refinement,
``core.rollout``) stays on JAX.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import jax
import numpy as np

from ._setup import configure
from .codegen.cbuild import CallableC
from .codegen.emit import emit_function
from .engine import Model, Run, _run, _run_metrics
from .errors import ArgumentError

__all__ = ["BACKENDS", "cached", "program", "simulate", "simulate_metrics_batch", "workers"]

#: the engines a run or a study can use
BACKENDS = ("jax", "c")
#: -march=native: the shared object is built and used on this machine (never shipped)
_FLAGS = ("-march=native",)
_PROGRAMS: dict[Any, CallableC] = {}
_LOCK = threading.Lock()


def _key(kind: str, m: Model):
    leaves, tree = jax.tree_util.tree_flatten(m)
    return kind, tree, tuple((np.shape(x), np.dtype(getattr(x, "dtype", np.float64)).str) for x in leaves)


def cached(m: Model, kind: str = "run") -> bool:
    """Whether :func:`program` has ``m``'s structure compiled in this process already."""
    return _key(kind, m) in _PROGRAMS


def program(m: Model, kind: str = "run") -> tuple[CallableC, bool]:
    """``(callable, fresh)``: the C of ``_run`` (``kind="run"``) or ``_run_metrics`` (``"metrics"``)
    for ``m``'s structure, generated and compiled now or taken from the cache (in this process; the
    shared object also from the disk cache of :mod:`anic.codegen.cbuild`)."""
    configure()
    key = _key(kind, m)
    with _LOCK:
        if key in _PROGRAMS:
            return _PROGRAMS[key], False
        fun = _run if kind == "run" else _run_metrics
        fn = emit_function(fun, m, name=f"anic_{kind}", packed=True, share=True)
        _PROGRAMS[key] = CallableC(fn, extra_flags=_FLAGS)
        return _PROGRAMS[key], True


def simulate(m: Model) -> Run:
    """:func:`anic.engine.simulate` in C: the same :class:`~anic.engine.Run` (NumPy arrays)."""
    fn, _ = program(m, "run")
    return Run(*fn(m))


def workers() -> int:
    """Threads a batch uses: ``$ANIC_C_WORKERS`` or the machine's cores."""
    env = os.environ.get("ANIC_C_WORKERS", "").strip()
    if not env:
        return max(1, os.cpu_count() or 1)
    if not env.isdigit() or int(env) < 1:
        raise ArgumentError("ANIC_C_WORKERS", f"must be an integer >= 1, got {env!r}; unset it to use every core")
    return int(env)


def simulate_metrics_batch(models: list[Model], n_workers: int | None = None) -> dict[str, np.ndarray]:
    """:func:`anic.engine.simulate_metrics_batch` in C, over a list of models of one structure:
    a dict of arrays of shape (B,), the models run ``n_workers`` at a time (default :func:`workers`)."""
    if not models:
        return {}
    fn, _ = program(models[0], "metrics")
    n = min(n_workers or workers(), len(models))
    if n == 1:
        rows = [fn(m) for m in models]
    else:
        with ThreadPoolExecutor(max_workers=n) as pool:
            rows = list(pool.map(fn, models))
    return {k: np.stack([np.asarray(r[k]) for r in rows]) for k in rows[0]}
