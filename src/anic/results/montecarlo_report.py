"""The report of a Monte Carlo study: summary.md and the figures (ECDFs, parameter scatters)."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..metrics import METRICS  # noqa: E402
from .tables import fmt  # noqa: E402

__all__ = ["MAIN_METRICS", "build_figures", "make_figures", "summary_markdown"]

#: Metrics drawn as ECDFs (the two of the success criterion first).
MAIN_METRICS = (
    "rms_pos_err_free_m",
    "rms_force_err_contact_N",
    "max_abs_force_err_contact_N",
    "rms_vel_obs_err_rad_s",
    "max_abs_voltage_V",
    "peak_contact_force_N",
)


def summary_markdown(s: dict) -> str:
    d = s["definition"]
    sc = s["success"]
    lines = [
        f"# Monte Carlo study: {s['runs']} runs, seed {d['seed']}",
        "",
        "Perturbations:",
        "",
        *[f"- `{p}`" for p in d["perturb"]],
        "",
        f"**Success rate: {sc['count']}/{s['runs']} = {100 * sc['rate']:.1f} %** "
        f"(95 % Wilson interval {100 * sc['wilson95'][0]:.1f}–{100 * sc['wilson95'][1]:.1f} %).",
        "",
        f"Criterion: {s['criterion']['text']}.",
        "",
        "| status | runs |",
        "|---|---:|",
        *[f"| {k} | {v} |" for k, v in s["status"].items()],
        "",
        "| failure reason (not exclusive) | runs |",
        "|---|---:|",
        *[f"| {k.replace('_', ' ')} | {v} |" for k, v in s["failure_reasons"].items()],
        "",
        *(
            [
                f"**{r['runs']} runs ask for no contact**: their reference stays short of the drawn wall "
                f"({r['succeeded']} of them succeeded); {r['text']}.",
                "",
            ]
            if (r := s.get("reference_short_of_wall", {})).get("runs")
            else []
        ),
        *(
            [f"**Empty in every run** (no sample in the metric's window; the study measured nothing there): {', '.join(e)}.", ""]
            if (e := s.get("empty_metrics"))
            else []
        ),
        f"Metrics over {s['metrics_over']}:",
        "",
        "| metric | unit | n | median | p95 | max |",
        "|---|---|---:|---:|---:|---:|",
        *[f"| {k} | {m['unit']} | {m['n']} | {fmt(m['median'])} | {fmt(m['p95'])} | {fmt(m['max'])} |" for k, m in s["metrics"].items()],
    ]
    if s["invalid_reasons"]:
        lines += [
            "",
            "Invalid samples (recorded, not resampled):",
            "",
            *[f"- {v} × {k}" for k, v in sorted(s["invalid_reasons"].items(), key=lambda kv: -kv[1])[:10]],
        ]
    return "\n".join(lines) + "\n"


def _safe_name(col: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", col.replace("[", "_").replace("]", ""))


def make_figures(out_dir: Path, rows: list[dict], succ: list[bool], param_cols: list[str], pos_m: float, force_N: float) -> list[Path]:
    """ECDF of each main metric (runs with status ok) and, per sampled parameter, the two
    criterion metrics against it (green: success, red: failure; diverged runs along the top)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in build_figures(rows, succ, param_cols, pos_m, force_N):
        p = out_dir / name
        fig.savefig(p, dpi=100)
        paths.append(p)
    return paths


def build_figures(rows: list[dict], succ: list[bool], param_cols: list[str], pos_m: float, force_N: float) -> list:
    """The figures of :func:`make_figures` as ``(file name, matplotlib Figure)`` pairs (not saved)."""
    ok = [r for r in rows if r["status"] == "ok"]
    figs = []
    thresholds = {"rms_pos_err_free_m": pos_m, "rms_force_err_contact_N": force_N}
    for key in MAIN_METRICS:
        v = np.sort(np.array([r[key] for r in ok if r[key] == r[key]], dtype=float))
        fig = Figure(figsize=(5.5, 3.6))
        ax = fig.add_subplot()
        if v.size:
            ax.step(np.concatenate([[v[0]], v]), np.arange(0, v.size + 1) / len(rows), where="post", color="tab:blue")
        if key in thresholds:
            ax.axvline(thresholds[key], color="k", ls="--", lw=1, label=f"success threshold {thresholds[key]:g}")
            ax.legend(loc="lower right", fontsize=8)
        ax.set_xlabel(f"{key} [{METRICS[key][0]}]")
        ax.set_ylabel("fraction of all runs ≤ x")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.set_title(f"ECDF over {v.size} of {len(rows)} runs (ok, finite)", fontsize=9)
        fig.tight_layout()
        figs.append((f"ecdf_{key}.png", fig))
    for col in param_cols:
        fig = Figure(figsize=(9, 3.6))
        for k, key in enumerate(("rms_pos_err_free_m", "rms_force_err_contact_N")):
            ax = fig.add_subplot(1, 2, k + 1)
            for flag, color, label in ((True, "tab:green", "success"), (False, "tab:red", "failure")):
                pts = [(r["params"][col], r[key]) for r, s in zip(rows, succ) if s == flag and r[key] == r[key]]
                if pts:
                    x, y = zip(*pts)
                    ax.scatter(x, y, s=10, color=color, label=label, alpha=0.7)
            div = [r["params"][col] for r in rows if r["status"] == "diverged"]
            if div:
                ax.scatter(
                    div, [1.0] * len(div), transform=ax.get_xaxis_transform(), marker="x", color="k", s=18, label="diverged", clip_on=False
                )
            ax.axhline(thresholds[key], color="k", ls="--", lw=1)
            ax.set_xlabel(col)
            ax.set_ylabel(f"{key} [{METRICS[key][0]}]")
            ax.grid(alpha=0.3)
            if k == 0:
                ax.legend(fontsize=8)
        n_bad = {s: sum(r["status"] == s for r in rows) for s in ("diverged", "invalid")}
        fig.suptitle(
            f"{len(rows)} runs: {sum(succ)} successes, {n_bad['diverged']} diverged, {n_bad['invalid']} invalid samples (not drawn)",
            fontsize=9,
        )
        fig.tight_layout()
        figs.append((f"scatter_{_safe_name(col)}.png", fig))
    return figs
