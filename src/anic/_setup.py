"""Process-wide settings the engine needs, made by one explicit call: :func:`configure`.

``import anic`` changes nothing in the process. :func:`configure` is called by the ``anic`` command
and by every entry point that computes (``resolve``, ``build``, ``simulate``, ``run``, the studies,
``RealtimeController``, ``load_robot``, ``check_robot``); a user may call it first to choose otherwise.
Each later call also runs the process's one housekeeping rule, :func:`release_compiled`'s guard.
"""

from __future__ import annotations

import gc
import os
import sys
from collections.abc import Callable
from importlib.metadata import PackageNotFoundError, version

import jax

__all__ = ["configure", "release_compiled"]

_DONE = False

# --- compiled programs against the kernel's memory-map limit -----------------------------------------
# XLA:CPU links every kernel of a compiled program into memory of its own: ~3 memory mappings per
# kernel, ~630 for one Case 1 run program, ~1,000-3,000 for an n-joint arm or a batch. JAX keeps every
# program it compiled (and anic's engine its own, ``engine.compiled``) for the life of the process, so a
# process that compiles ~100 shapes (a test suite, a notebook sweeping durations or arms) reaches Linux's
# ``vm.max_map_count`` (65,530 by default), and the next compile dies of a segfault inside XLA, not of
# an error. The guard below counts compiles; after one, :func:`configure` (called by every entry point
# that computes) looks at the process's mappings and, past ``MAP_SHARE`` of the limit, drops every
# cached program: a later run of a dropped shape compiles again (seconds), results are unchanged.
MAP_SHARE = 0.5
_COMPILE_EVENT = "/jax/core/compile/backend_compile_duration"  # a compile, or a load from the persistent cache
_compiles = 0  # programs compiled or loaded so far in this process
_checked = 0  # the value of _compiles at the last look
_release_hooks: list[Callable[[], None]] = []
released = 0  # how many times the guard dropped the caches in this process


def _count_compile(event: str, *_args, **_kwargs) -> None:
    global _compiles
    if event == _COMPILE_EVENT:
        _compiles += 1


def _map_limit() -> int | None:
    try:
        with open("/proc/sys/vm/max_map_count") as f:
            return int(f.read())
    except (OSError, ValueError):  # not Linux: no such limit to watch
        return None


def map_count() -> int | None:
    """Memory mappings this process holds (Linux; ``None`` elsewhere)."""
    try:
        with open("/proc/self/maps", "rb") as f:
            return f.read().count(b"\n")
    except OSError:
        return None


def on_release(hook: Callable[[], None]) -> None:
    """Register ``hook`` to empty a cache of compiled programs when :func:`release_compiled` runs."""
    _release_hooks.append(hook)


def release_compiled(*, force: bool = False) -> bool:
    """Drop every cached compiled program (JAX's and anic's) if the process holds more than
    ``MAP_SHARE`` of ``vm.max_map_count`` memory mappings, or always with ``force``. Looks only
    when something was compiled since the last look. Returns whether it dropped them (and says so
    on stderr). Programs still referenced (a live ``RealtimeController``) stay in memory."""
    global _checked, released
    if not force and _compiles == _checked:
        return False
    _checked = _compiles
    limit, held = _map_limit(), map_count()
    if not force and (limit is None or held is None or held < MAP_SHARE * limit):
        return False
    for hook in _release_hooks:
        hook()
    jax.clear_caches()
    gc.collect()
    released += 1
    if not force:
        print(
            f"anic: {held} memory mappings held of the kernel's limit {limit} (vm.max_map_count), most by "
            f"compiled programs; dropped them all (each shape compiles again on its next run)",
            file=sys.stderr,
        )
    return True


def _xla_defaults() -> None:
    """XLA:CPU reads ``XLA_FLAGS`` when JAX starts its CPU client (so this acts only if nothing has run
    yet): the default scheduler orders the loop's ~100-350 tiny kernels per sample for concurrency
    across threads, whose hand-offs cost more than the kernels. The sequential order makes a 50 s run
    and a real-time update ~1.6x faster, with bit-identical results (docs/performance.md). Only for the
    jaxlib line it was verified with (an unknown flag aborts XLA); ``ANIC_XLA_DEFAULTS=0`` leaves
    XLA_FLAGS alone. Put first: XLA stops reading at a token it does not know."""
    flags = os.environ.get("XLA_FLAGS", "")
    if os.environ.get("ANIC_XLA_DEFAULTS", "1") == "0" or "concurrency_optimized_scheduler" in flags:
        return
    try:
        major, minor = (int(x) for x in version("jaxlib").split(".")[:2])
    except (PackageNotFoundError, ValueError):
        return
    if (major, minor) == (0, 10):
        os.environ["XLA_FLAGS"] = ("--xla_cpu_enable_concurrency_optimized_scheduler=false " + flags).strip()


def configure(*, xla_defaults: bool = True) -> None:
    """Set up JAX for anic, once per process (later calls do nothing):

    - ``jax_enable_x64``: the engine computes in float64 throughout (a 1 ms loop over 50 s of stiff
      contact dynamics; float32 loses the observer's injection terms), so this is always switched on;
    - with ``xla_defaults`` (and ``ANIC_XLA_DEFAULTS`` not ``0``), the XLA:CPU scheduler flag of
      docs/performance.md, which takes effect only if JAX has not started its CPU client yet;
    - a count of compiled programs, so that each later call can run :func:`release_compiled`'s guard
      (the kernel's memory-map limit; see ``MAP_SHARE``).
    """
    global _DONE
    if _DONE:
        release_compiled()
        return
    if xla_defaults:
        _xla_defaults()
    jax.config.update("jax_enable_x64", True)
    jax.monitoring.register_event_duration_secs_listener(_count_compile)
    _DONE = True
