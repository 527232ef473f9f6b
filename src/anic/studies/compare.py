"""Closed loops compared on the *same* scenario (plant, disturbances, reference): ``anic compare``.

Every entry is a way to build a :class:`anic.engine.Model` from the resolved scenario; all
entries run through the same engine. Entries (stable names, used in the table):

- ``anic``: corrected NAO + ANIC (the default);
- ``anic_true_states``: the same controller fed the true q̇ and I;
- ``anic_no_nn``: all network weights frozen at zero (controller and observer);
- ``anic_no_robust``: robust terms u_c1, u_c2 off;
- ``anic_table1_rate``: the observer network with Table 1's raw inputs and rate 0.2, the default
  before D23 (where the networks matter, docs/results.md);
- ``as_printed``: every correction reverted;
- ``revert_<fix>``: exactly one correction of docs/paper-deviations.md reverted;
- ``anic_hgo``: ANIC with a linear high-gain observer in place of the NAO;
- ``impedance_ct``: Hogan impedance + computed torque on the nominal model, PI current loop,
  velocity from a high-gain observer, measured current;
- ``hybrid_pi``: Raibert–Craig hybrid position/force control, PI force loop, same inner loop.

The baselines are in :mod:`anic.control.baselines`.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..scenario.config import FIXES, TABLE1_OBSERVER, ConfigError, apply_overrides, resolve
from ..engine import Model
from ..scenario.build import build
from ..metrics import METRICS
from ..scenario.rundir import RunResult, run, write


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


def _baseline(name):
    def make(cfg):
        from ..control.baselines import build_baseline

        return cfg, build_baseline(cfg, name)

    return make


ENTRIES: dict[str, Entry] = {
    "anic": Entry("corrected NAO + ANIC (default)", _plain()),
    "anic_true_states": Entry("ANIC fed the true joint velocity and current", _plain(true_states=True)),
    "anic_no_nn": Entry("all network weights frozen at zero", _plain(observer_learn=False, controller_learn=False)),
    "anic_no_robust": Entry("robust terms u_c1, u_c2 off", _plain(robust=False)),
    "anic_table1_rate": Entry("observer network with Table 1's raw inputs and rate k_Wo = 0.2 (the default before D23)",
                              _with(TABLE1_OBSERVER)),
    "as_printed": Entry("every equation as printed", _with({f"fixes.{k}": False for k in FIXES})),
    **{f"revert_{k}": Entry(f"only fixes.{k} reverted", _with({f"fixes.{k}": False})) for k in FIXES},
    "anic_hgo": Entry("ANIC with a linear high-gain observer instead of the NAO", _baseline("anic_hgo")),
    "impedance_ct": Entry("Hogan impedance + computed torque, PI current loop, HGO velocity", _baseline("impedance_ct")),
    "hybrid_pi": Entry("hybrid position/force control, PI force loop, PI current loop, HGO velocity", _baseline("hybrid_pi")),
}

#: columns of the comparison table (metrics.json keys)
TABLE_METRICS = [k for k in METRICS if k not in ("diverged_at_s",)] + ["diverged_at_s", "wall_time_s"]


def select(only: str | list[str] | None) -> list[str]:
    """Entry names from a comma-separated ``--only`` value (None: all)."""
    if only is None:
        return list(ENTRIES)
    names = [s.strip() for s in only.split(",")] if isinstance(only, str) else list(only)
    for n in names:
        if n not in ENTRIES:
            import difflib

            hint = difflib.get_close_matches(n, ENTRIES, n=1)
            raise ConfigError("--only", f"unknown entry {n!r}" + (f" (did you mean {hint[0]!r}?)" if hint else f"; entries: {', '.join(ENTRIES)}"))
    return names


def compare(source: str | Path = "case1", overrides: dict[str, Any] | None = None, *, only=None,
            out: str | Path | None = None, figures: bool = True, case: str | None = None,
            log: Callable[[str], None] | None = None) -> dict[str, RunResult]:
    """Run the selected entries on one scenario; write DIR/<entry>/ run directories,
    ``comparison.md``, ``comparison.csv`` and overlay figures if ``out`` is given."""
    say = log or (lambda s: None)
    names = select(only)
    # every entry is named: a scenario's controller.kind (a tuned baseline's) does not pick one here
    cfg = {**resolve(source, overrides), "controller.kind": "anic"}
    results: dict[str, RunResult] = {}
    t_all = time.perf_counter()
    for i, name in enumerate(names, 1):
        t0 = time.perf_counter()
        c, m = ENTRIES[name].make(cfg)
        res = run(config=c, model=m)
        results[name] = res
        if out is not None:
            write(res, Path(out) / name, figures=figures, case=case)
        el = time.perf_counter() - t0
        eta = (time.perf_counter() - t_all) / i * (len(names) - i)
        flag = "  DIVERGED" if res.metrics["diverged"] else ""
        say(f"[{i}/{len(names)}] {name}: {el:.1f} s (ETA {eta:.0f} s){flag}")
    if out is not None:
        write_table(results, out, source=str(source))
        overlay_figures(results, Path(out), cfg)
    return results


def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    return f"{v:.4g}"


def write_table(results: dict[str, RunResult], out: str | Path, source: str = "") -> None:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "comparison.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["entry", *TABLE_METRICS])
        for name, r in results.items():
            w.writerow([name, *(r.metrics.get(k) for k in TABLE_METRICS)])
    cols = ["rms_pos_err_free_m", "rms_force_err_contact_N", "max_abs_force_err_contact_N", "peak_contact_force_N",
            "rms_vel_obs_err_rad_s", "rms_current_obs_err_A", "max_abs_voltage_V", "rms_voltage_step_V", "diverged"]
    lines = [f"# Comparison on `{source}`", "", "All entries: same plant, disturbances and reference; metrics of docs/metrics.md "
             "(full set in comparison.csv).", "", "| entry | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for name, r in results.items():
        lines.append(f"| {name} | " + " | ".join(_fmt(r.metrics.get(k)) for k in cols) + " |")
    lines += ["", "Entries:", ""] + [f"- `{n}`: {ENTRIES[n].doc}" for n in results]
    (out / "comparison.md").write_text("\n".join(lines) + "\n")
    (out / "comparison.json").write_text(json.dumps({n: r.metrics for n, r in results.items()}, indent=1) + "\n")


#: The overlay figures: (file name, y label, the plotted series of a run's signals, y scale).
OVERLAYS = [
    ("overlay_task_error.png", "task-space position error |X_r - X| (m)", lambda s: np.linalg.norm(s["X_r"] - s["X"], axis=1), "log"),
    ("overlay_contact_force.png", "contact force F_e,x (N)", lambda s: s["F_e"][:, 0], "linear"),
    ("overlay_voltage.png", "voltage |u| (V)", lambda s: np.linalg.norm(s["u"], axis=1), "log"),
    ("overlay_observer_error.png", "velocity-estimate error |q̇ - x̂2| (rad/s)", lambda s: np.linalg.norm(s["dq"] - s["dq_hat"], axis=1), "log"),
]


def overlay_figures(results: dict[str, RunResult], out: Path, cfg: dict[str, Any]) -> list[Path]:
    """One figure per quantity (task-space error, contact force, voltage, observer error), a line per entry."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..scenario.figures import decimate

    out = Path(out) / "figures"
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for fname, label, f, scale in OVERLAYS:
        fig, ax = plt.subplots(figsize=(10, 5))
        for i, (name, r) in enumerate(results.items()):
            s = r.signals
            t, y = decimate(s["t"], f(s), 4000)
            ax.plot(t, y, lw=0.8, label=name, color=plt.cm.tab20(i % 20))
        ax.set_yscale(scale)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2, loc="best")
        fig.tight_layout()
        p = out / fname
        fig.savefig(p, dpi=100)
        plt.close(fig)
        paths.append(p)
    return paths
