"""anic: observer-based adaptive neural impedance control of electrically driven robot manipulators.

The public API (everything the ``anic`` command does is available from here):

- scenarios: :func:`resolve`, :func:`load_scenario`, :data:`SCHEMA`, :data:`FIXES`, :class:`ConfigError`
- numerics: :func:`build`, :func:`simulate`, :func:`simulate_batch`, :func:`stack`, :data:`SIGNALS`
- runs: :func:`run`, :func:`write_run`, :func:`read_run`, :class:`RunResult`, :func:`compute_metrics`
- gains: :func:`tune` (CMA-ES over scenario keys, robust over Monte Carlo draws; ``anic tune``)
- robots: :class:`Planar2`, :func:`load_robot` (an n-joint chain from a URDF, needs ``pin``),
  :func:`check_robot`, :func:`with_robot` (another arm in the same engine), :func:`pytree` /
  :func:`static` (the frozen-dataclass decorator its parameters need)
- a 1 kHz loop on a real arm: :class:`RealtimeController` (``reset``, ``step(q, F_e) -> u``); the
  same loop against MuJoCo: :mod:`anic.world.twin` (needs ``anic[mujoco]``)
"""

from importlib.metadata import PackageNotFoundError as _NotFound, version as _version

try:  # one source of truth: pyproject.toml's version, as installed
    __version__ = _version("anic")
except _NotFound:  # a source tree on sys.path without installation
    __version__ = "0+unknown"

import os as _os


def _xla_defaults() -> None:
    """XLA:CPU reads this when JAX starts its CPU client (so it acts only if nothing has run yet):
    the default scheduler orders the loop's ~100-350 tiny kernels per sample for concurrency across
    threads, whose hand-offs cost more than the kernels. The sequential order makes a 50 s run and a
    real-time update ~1.6x faster, with bit-identical results (docs/performance.md). Only for the
    jaxlib line it was verified with (an unknown flag aborts XLA); ANIC_XLA_DEFAULTS=0 leaves
    XLA_FLAGS alone. Put first: XLA stops reading at a token it does not know."""
    flags = _os.environ.get("XLA_FLAGS", "")
    if _os.environ.get("ANIC_XLA_DEFAULTS", "1") == "0" or "concurrency_optimized_scheduler" in flags:
        return
    try:
        major, minor = (int(x) for x in _version("jaxlib").split(".")[:2])
    except (_NotFound, ValueError):
        return
    if (major, minor) == (0, 10):
        _os.environ["XLA_FLAGS"] = ("--xla_cpu_enable_concurrency_optimized_scheduler=false " + flags).strip()


_xla_defaults()

from .scenario.config import FIXES as FIXES, PRESETS as PRESETS, SCHEMA as SCHEMA
from .scenario.config import ConfigError as ConfigError, load_scenario as load_scenario, resolve as resolve, to_toml as to_toml
from .engine import SIGNALS as SIGNALS, Model as Model, simulate as simulate
from .engine import simulate_batch as simulate_batch, stack as stack
from .scenario.build import build as build, with_robot as with_robot
from .realtime import RealtimeController as RealtimeController
from .metrics import METRICS as METRICS, compute as compute_metrics
from ._pytree import pytree as pytree, static as static
from .world.robots import Planar2 as Planar2, check_robot as check_robot
from .world.robots.chain import Chain as Chain, load_robot as load_robot
from .scenario.rundir import RunResult as RunResult, run as run, read as read_run, write as write_run
from .studies.tune import tune as tune
