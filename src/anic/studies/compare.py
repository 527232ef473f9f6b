"""Closed loops compared on the *same* scenario (plant, disturbances, reference): ``anic compare``.

Every entry is a way to build a :class:`anic.engine.Model` from the resolved scenario; all
entries run through the same engine. Entries (stable names, used in the table):

- ``anic``: corrected NAO + ANIC (the default);
- ``anic_true_states``: the same controller fed the true q̇ and I;
- ``anic_no_nn``: all network weights frozen at zero (controller and observer); ``anic_no_observer_nn``,
  ``anic_no_controller_nn``: only the observer's, only the controller's (what each contributes);
- ``anic_no_integral``: without the position integral of D31 (0.12's loop);
- ``anic_no_robust``: robust terms u_c1, u_c2 off;
- ``anic_table1_rate``: the observer network with Table 1's raw inputs and rate 0.2, the default
  before D23 (where the networks matter, docs/results.md);
- ``as_printed``: every correction reverted;
- ``revert_<fix>``: exactly one correction of docs/paper-deviations.md reverted;
- ``law_<name>``: the ANIC with another registered contact law (``law_stiffness``: the 0.5 release's,
  D25; ``law_printed``: Eq. 44's with the latched mode of D13);
- every other registered controller (:data:`anic.scenario.registry.CONTROLLERS`), under its name:
  ``anic_hgo`` (ANIC with a linear high-gain observer in place of the NAO), ``impedance_ct`` (Hogan
  impedance + computed torque on the nominal model, PI current loop, velocity from a high-gain
  observer, measured current), ``hybrid_pi`` (Raibert–Craig hybrid position/force control, PI force
  loop, same inner loop), and any registered later.

The baselines are in :mod:`anic.control.baselines`; the table and the overlay figures in
:mod:`anic.results.compare_report`.
"""

from __future__ import annotations

import difflib
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..engine import Model
from ..errors import ArgumentError, ConfigError
from ..results.compare_report import overlay_figures, tables
from ..results.rundir import RunResult, write
from ..scenario.build import build
from ..scenario.registry import CONTROLLERS, FORCE_LAWS
from ..scenario.resolve import NO_INTEGRAL, TABLE1_OBSERVER, apply_overrides, resolve, variant_overrides
from ..scenario.schema import FIXES
from .single import run
from .store import atomic_write

__all__ = ["ENTRIES", "Entry", "compare", "entries", "select"]


@dataclass(frozen=True)
class Entry:
    doc: str
    make: Callable[[dict[str, Any]], tuple[dict[str, Any], Model]]


def _plain(**kw):
    return lambda cfg: (cfg, build(cfg, **kw))


def _with(overrides):
    def make(cfg):
        c = apply_overrides(cfg, overrides)
        return c, build(c)

    return make


def _kind(name):
    return _with({"controller.kind": name})


#: The ANIC and its ablations (the paper's loop with one thing changed).
ENTRIES: dict[str, Entry] = {
    "anic": Entry("corrected NAO + ANIC (default)", _plain()),
    "anic_true_states": Entry("ANIC fed the true joint velocity and current", _plain(true_states=True)),
    "anic_no_nn": Entry("all network weights frozen at zero", _plain(observer_learn=False, controller_learn=False)),
    "anic_no_observer_nn": Entry("the observer network frozen at zero (the controller's learn)", _plain(observer_learn=False)),
    "anic_no_controller_nn": Entry("the controller networks W1, W2 frozen at zero (the observer's learns)", _plain(controller_learn=False)),
    "anic_no_integral": Entry("without the position integral of D31 (controller.position_integral = 0, as 0.12)", _with(NO_INTEGRAL)),
    "anic_no_robust": Entry("robust terms u_c1, u_c2 off", _plain(robust=False)),
    "anic_table1_rate": Entry(
        "observer network with Table 1's raw inputs and rate k_Wo = 0.2 (the default before D23)", _with(TABLE1_OBSERVER)
    ),
    "as_printed": Entry("every equation as printed", _with(variant_overrides("as_printed"))),
    **{f"revert_{k}": Entry(f"only fixes.{k} reverted", _with({f"fixes.{k}": False})) for k in FIXES},
}


def _laws() -> dict[str, Entry]:
    """``law_<name>``: the ANIC with another registered contact law (the default's entry is ``anic``)."""
    default = "robust"
    return {
        f"law_{name}": Entry(f"contact law {name}: {e.doc}", _with({"controller.force_law": name}))
        for name, e in FORCE_LAWS.items()
        if name != default
    }


def entries() -> dict[str, Entry]:
    """Every entry: the ANIC's (:data:`ENTRIES`), then every other registered controller."""
    return {**ENTRIES, **_laws(), **{name: Entry(e.doc, _kind(name)) for name, e in CONTROLLERS.items() if name != "anic"}}


def select(only: str | list[str] | None) -> list[str]:
    """Entry names from a comma-separated ``--only`` value (None: all)."""
    known = entries()
    if only is None:
        return list(known)
    names = [s.strip() for s in only.split(",")] if isinstance(only, str) else list(only)
    for n in names:
        if n not in known:
            hint = difflib.get_close_matches(n, known, n=1)
            raise ArgumentError(
                "--only", f"unknown entry {n!r}" + (f" (did you mean {hint[0]!r}?)" if hint else f"; entries: {', '.join(known)}")
            )
    return names


def compare(
    source: str | Path = "case1",
    overrides: dict[str, Any] | None = None,
    *,
    only=None,
    out: str | Path | None = None,
    figures: bool = True,
    case: str | None = None,
    title: str | None = None,
    log: Callable[[str], None] | None = None,
    backend: str = "jax",
) -> dict[str, RunResult]:
    """Run the selected entries on one scenario; write DIR/<entry>/ run directories,
    ``comparison.md``, ``comparison.csv`` and overlay figures if ``out`` is given. The entries' figures are
    titled ``case`` (a preset's name), else ``title``, else the scenario file's name. ``backend``: the
    engine of every entry's run (:func:`anic.run`)."""
    say = log or (lambda s: None)
    title = Path(str(source)).stem if title is None else title
    names = select(only)
    known = entries()
    # every entry is named: a scenario's controller.kind (a tuned baseline's) does not pick one here
    cfg = {**resolve(source, overrides), "controller.kind": "anic"}
    results: dict[str, RunResult] = {}
    skipped: dict[str, str] = {}
    t_all = time.perf_counter()
    for i, name in enumerate(names, 1):
        t0 = time.perf_counter()
        try:
            c, m = known[name].make(cfg)
        except ConfigError as e:  # an entry that does not apply to this scenario (e.g. a square-J equation on a redundant arm)
            skipped[name] = str(e)
            say(f"[{i}/{len(names)}] {name}: not applicable here: {e}")
            continue
        res = run(config=c, model=m, backend=backend)
        results[name] = res
        if out is not None:
            write(res, Path(out) / name, figures=figures, case=case, name=title)
        el = time.perf_counter() - t0
        eta = (time.perf_counter() - t_all) / i * (len(names) - i)
        flag = "  DIVERGED" if res.metrics["diverged"] else ("  NOT REGULATING" if res.metrics["not_regulating"] else "")
        say(f"[{i}/{len(names)}] {name}: {el:.1f} s (ETA {eta:.0f} s){flag}")
    if out is not None:
        Path(out).mkdir(parents=True, exist_ok=True)
        for name, text in tables(results, {n: known[n].doc for n in results}, source=str(source), skipped=skipped).items():
            atomic_write(Path(out) / name, text)
        overlay_figures(results, Path(out), cfg)
    return results
