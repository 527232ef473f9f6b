"""The report of a comparison: comparison.csv / .md / .json and the overlay figures."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg", force=False)

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..metrics import METRICS  # noqa: E402
from .figures import decimate  # noqa: E402
from .rundir import RunResult  # noqa: E402
from .tables import fmt  # noqa: E402

__all__ = ["OVERLAYS", "TABLE_METRICS", "overlay_figures", "tables"]

#: columns of the comparison table (metrics.json keys)
TABLE_METRICS = [k for k in METRICS if k not in ("diverged_at_s",)] + ["diverged_at_s", "wall_time_s"]


def _fmt(v):
    return fmt(v, 4, sci_below=0.0, sci_above=float("inf"), none="")


def _with_unit(key: str) -> str:
    """A column head of comparison.md: the metric and its unit (docs/metrics.md), e.g. ``rms_pos_err_free_m [m]``."""
    unit = METRICS.get(key, ("-",))[0]
    return key if unit in ("-", "") else f"{key} [{unit}]"


def tables(
    results: Mapping[str, RunResult], docs: Mapping[str, str], source: str = "", skipped: Mapping[str, str] | None = None
) -> dict[str, str]:
    """The texts of comparison.csv (every metric), comparison.md (the main ones, what each entry
    is: ``docs``, and the entries ``skipped`` as not applicable, with why) and comparison.json, by file name."""
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(["entry", *TABLE_METRICS])
    for name, r in results.items():
        w.writerow([name, *(r.metrics.get(k) for k in TABLE_METRICS)])
    cols = [
        "rms_pos_err_free_m",
        "rms_force_err_contact_N",
        "max_abs_force_err_contact_N",
        "peak_contact_force_N",
        "rms_vel_obs_err_rad_s",
        "rms_current_obs_err_A",
        "max_abs_voltage_V",
        "rms_voltage_step_V",
        "diverged",
        "not_regulating",
    ]
    lines = [
        f"# Comparison on `{source}`",
        "",
        "All entries: same plant, disturbances and reference; metrics of docs/metrics.md (full set in comparison.csv).",
        "",
        "| entry | " + " | ".join(_with_unit(k) for k in cols) + " |",
        "|---|" + "---|" * len(cols),
    ]
    for name, r in results.items():
        lines.append(f"| {name} | " + " | ".join(_fmt(r.metrics.get(k)) for k in cols) + " |")
    lines += ["", "Entries:", ""] + [f"- `{n}`: {docs[n]}" for n in results]
    if skipped:
        lines += ["", "Not applicable to this scenario (not run):", ""] + [f"- `{n}`: {why}" for n, why in skipped.items()]
    return {
        "comparison.csv": buf.getvalue(),
        "comparison.md": "\n".join(lines) + "\n",
        "comparison.json": json.dumps({n: r.metrics for n, r in results.items()}, indent=1) + "\n",
    }


#: The overlay figures: (file name, y label, the plotted series of a run's signals, y scale).
OVERLAYS = [
    ("overlay_task_error.png", "task-space position error |X_r - X| (m)", lambda s: np.linalg.norm(s["X_r"] - s["X"], axis=1), "log"),
    ("overlay_contact_force.png", "contact force F_e,x (N)", lambda s: s["F_e"][:, 0], "linear"),
    ("overlay_voltage.png", "voltage |u| (V)", lambda s: np.linalg.norm(s["u"], axis=1), "log"),
    (
        "overlay_observer_error.png",
        "velocity-estimate error |q̇ - x̂2| (rad/s)",
        lambda s: np.linalg.norm(s["dq"] - s["dq_hat"], axis=1),
        "log",
    ),
]


def overlay_figures(results: dict[str, RunResult], out: Path, cfg: dict[str, Any]) -> list[Path]:
    """One figure per quantity (task-space error, contact force, voltage, observer error), a line per entry."""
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
