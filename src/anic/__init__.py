"""anic: observer-based adaptive neural impedance control of electrically driven robot manipulators.

The public API (everything the ``anic`` command does is available from here; docs/architecture.md
draws the package):

- scenarios: :func:`resolve`, :func:`load_scenario`, :func:`to_toml`, :data:`SCHEMA`, :data:`FIXES`,
  :data:`PRESETS`; the registries of blocks :data:`CONTROLLERS`, :data:`OBSERVERS`, :data:`ENVIRONMENTS`,
  :data:`FORCE_LAWS` (the ANIC's contact laws, ``controller.force_law``)
- numerics: :func:`build`, :func:`simulate`, :func:`simulate_batch`, :func:`stack`, :class:`Model`,
  :data:`SIGNALS`, :func:`signal_table`
- runs and studies: :func:`run`, :func:`write_run`, :func:`read_run`, :class:`RunResult`,
  :func:`compute_metrics`, :func:`compare`, :func:`run_study` (Monte Carlo), :func:`tune` (CMA-ES),
  :func:`write_report` (one self-contained HTML page of any result directory, ``anic report``)
- blocks to build on: :class:`Controller`, :class:`Observer` (with :class:`ControlInputs`,
  :class:`ObserverInputs`, :class:`Estimate`), :class:`Environment`, :class:`ContactLaw` (the ANIC's
  normal-force channel); :func:`pytree` / :func:`static`
  (the frozen-dataclass decorator their parameters need)
- robots: :class:`Planar2`, :class:`Chain`, :func:`load_robot` (an n-joint chain from a URDF, needs
  ``anic[urdf]``), :func:`check_robot`, :func:`with_robot` (another arm in the same engine)
- a 1 kHz loop on a real arm: :class:`RealtimeController` (``reset``, ``step(q, F_e) -> u``;
  ``backend="c"`` runs the generated C), :func:`export_c` (that sample as C99 source, a C++ wrapper,
  a benchmark: ``anic export``); the same loop against MuJoCo: :mod:`anic.twin` (needs ``anic[mujoco]``)
- errors: :class:`AnicError` and its kinds :class:`ConfigError`, :class:`ArgumentError`,
  :class:`RobotModelError`, :class:`StudyDirError`
- Gymnasium environments (``anic[gym]``): :mod:`anic.envs`, an attribute of ``anic`` (imported on
  first use, so ``anic.envs.ResidualANIC`` works after a plain ``import anic``); ``import anic``
  registers ``anic/Contact-v0`` for ``gymnasium.make`` when Gymnasium is installed
- :func:`configure`: float64 and the XLA:CPU flag, which the entry points above set on first use;
  ``import anic`` itself changes nothing in the process.
"""

import importlib as _importlib

from ._pytree import pytree as pytree
from ._pytree import static as static
from ._registration import register_gym as _register_gym
from ._setup import configure as configure
from ._version import __version__ as __version__
from .control.blocks import ControlInputs as ControlInputs
from .control.blocks import Controller as Controller
from .control.blocks import Estimate as Estimate
from .control.blocks import Observer as Observer
from .control.blocks import ObserverInputs as ObserverInputs
from .control.controller import ContactLaw as ContactLaw
from .engine import SIGNALS as SIGNALS
from .engine import Model as Model
from .engine import signal_table as signal_table
from .engine import simulate as simulate
from .engine import simulate_batch as simulate_batch
from .engine import stack as stack
from .errors import AnicError as AnicError
from .errors import ArgumentError as ArgumentError
from .errors import ConfigError as ConfigError
from .errors import RobotModelError as RobotModelError
from .errors import StudyDirError as StudyDirError
from .export import export_c as export_c
from .metrics import METRICS as METRICS
from .metrics import compute as compute_metrics
from .realtime import RealtimeController as RealtimeController
from .report import write_report as write_report
from .results.rundir import RunResult as RunResult
from .results.rundir import read as read_run
from .results.rundir import write as write_run
from .scenario.build import build as build
from .scenario.build import with_robot as with_robot
from .scenario.registry import CONTROLLERS as CONTROLLERS
from .scenario.registry import ENVIRONMENTS as ENVIRONMENTS
from .scenario.registry import FORCE_LAWS as FORCE_LAWS
from .scenario.registry import OBSERVERS as OBSERVERS
from .scenario.resolve import load_scenario as load_scenario
from .scenario.resolve import resolve as resolve
from .scenario.resolve import to_toml as to_toml
from .scenario.schema import FIXES as FIXES
from .scenario.schema import PRESETS as PRESETS
from .scenario.schema import SCHEMA as SCHEMA
from .studies.compare import compare as compare
from .studies.montecarlo import run_study as run_study
from .studies.single import run as run
from .studies.tune import tune as tune
from .world.contact import Environment as Environment
from .world.robots import Planar2 as Planar2
from .world.robots import check_robot as check_robot
from .world.robots.chain import Chain as Chain
from .world.robots.chain import load_robot as load_robot

_register_gym()  # anic/Contact-v0 for gymnasium.make, when Gymnasium is installed (anic.envs)


def __getattr__(name: str):
    """``anic.envs`` on first use (PEP 562): importing it imports Gymnasium, which ``import anic`` does not."""
    if name == "envs":
        try:
            return _importlib.import_module(".envs", __name__)
        except ModuleNotFoundError as e:
            if e.name != "gymnasium":
                raise
            raise AttributeError("anic.envs needs Gymnasium: pip install 'anic[gym]'") from e
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "CONTROLLERS",
    "ENVIRONMENTS",
    "FIXES",
    "FORCE_LAWS",
    "METRICS",
    "OBSERVERS",
    "PRESETS",
    "SCHEMA",
    "SIGNALS",
    "AnicError",
    "ArgumentError",
    "Chain",
    "ConfigError",
    "ContactLaw",
    "ControlInputs",
    "Controller",
    "Environment",
    "Estimate",
    "Model",
    "Observer",
    "ObserverInputs",
    "Planar2",
    "RealtimeController",
    "RobotModelError",
    "RunResult",
    "StudyDirError",
    "__version__",
    "build",
    "check_robot",
    "compare",
    "compute_metrics",
    "configure",
    "export_c",
    "load_robot",
    "load_scenario",
    "pytree",
    "read_run",
    "resolve",
    "run",
    "run_study",
    "signal_table",
    "simulate",
    "simulate_batch",
    "stack",
    "static",
    "to_toml",
    "tune",
    "with_robot",
    "write_report",
    "write_run",
]
