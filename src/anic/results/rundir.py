"""A finished run (:class:`RunResult`) and its run directory: writing and reading it.

A run directory holds ``metrics.json``, ``config.toml`` (the full resolved scenario and
the package version), ``timeseries.csv`` (one column per signal component, units in
``signals.json``), ``timeseries.npz`` (the same arrays, plus the network weights) and
``figures/``.
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..engine import Model, signal_table, task_axis_names, task_signals
from ..metrics import METRICS
from ..scenario.resolve import to_toml
from ..scenario.schema import variant_name

__all__ = ["RunResult", "columns", "read", "write"]


@dataclass
class RunResult:
    """A finished run: the resolved scenario, recorded signals, weights and metrics."""

    config: dict[str, Any]
    signals: dict[str, np.ndarray]
    weights: dict[str, np.ndarray]
    metrics: dict[str, Any]
    model: Model = field(repr=False)

    @property
    def variant(self) -> str:
        return variant_name(self.config)


def columns(
    sig: dict[str, np.ndarray], table: dict[str, tuple[str, str]], task: frozenset[str] = frozenset()
) -> tuple[list[str], np.ndarray, dict[str, dict[str, str]]]:
    """Flatten signals into table columns: ``name`` for a scalar signal, ``name_n, name_t1, ...``
    for one in ``task`` (per task axis, :func:`anic.engine.task_axis_names`), ``name_1, name_2, ...``
    for one per joint (``table``: name -> (unit, description), :func:`anic.engine.signal_table`;
    ``task``: :func:`anic.engine.task_signals`)."""
    names, cols, meta = [], [], {}
    for name, (unit, doc) in table.items():
        a = sig[name]
        if a.ndim == 1:
            names.append(name)
            cols.append(a)
            meta[name] = {"unit": unit, "description": doc}
            continue
        if name in task:
            suffixes, what = task_axis_names(a.shape[1]), "axis"
        else:
            suffixes, what = [str(j + 1) for j in range(a.shape[1])], "joint"
        for j, suffix in enumerate(suffixes):
            col = f"{name}_{suffix}"
            names.append(col)
            cols.append(a[:, j])
            meta[col] = {"unit": unit, "description": f"{doc}, {what} {suffix}"}
    return names, np.column_stack(cols), meta


def write(
    result: RunResult,
    out: str | Path,
    *,
    figures: bool = True,
    case: str | None = None,
    log: Callable[[str], None] | None = None,
    animation: str | Path | None = None,
) -> Path:
    """Write ``result`` into the run directory ``out`` (created); returns its path. With
    ``animation`` (a .gif or .mp4 path), also an animation of the run there (:func:`anic.scenario.animate.animate`)."""
    say = log or (lambda s: None)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    metrics = {"anic_version": __version__, "variant": result.variant, **result.metrics}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    (out / "metrics_units.json").write_text(
        json.dumps({k: {"unit": u, "description": d} for k, (u, d) in METRICS.items()}, indent=2) + "\n"
    )
    (out / "config.toml").write_text(to_toml(result.config, version=__version__))
    names, table, meta = columns(result.signals, signal_table(result.model), task_signals(result.model))
    np.savetxt(out / "timeseries.csv", table, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
    (out / "signals.json").write_text(json.dumps(meta, indent=2) + "\n")
    arrays: dict[str, Any] = {**result.signals, **{f"weights_{k}": v for k, v in result.weights.items()}}
    np.savez_compressed(out / "timeseries.npz", **arrays)
    if figures:  # matplotlib only when figures are drawn (0.3 s of import)
        from .figures import make_figures

        first = {"case1": 1, "case2": 8, "case3": 15}.get(case or "", 1)
        paths = make_figures(result.signals, result.weights, result.config, out / "figures", case=case or "scenario", first_figure=first)
        say(f"wrote {len(paths)} figures to {out / 'figures'}")
    if animation is not None:  # matplotlib only when an animation is drawn
        from .animate import animate

        animate(result, path=animation, log=say)
    return out


def read(path: str | Path) -> dict[str, Any]:
    """Read a run directory back: ``{"metrics", "config", "signals", "weights"}``."""
    path = Path(path)
    data = np.load(path / "timeseries.npz")
    signals = {k: data[k] for k in data.files if not k.startswith("weights_")}
    weights = {k[len("weights_") :]: data[k] for k in data.files if k.startswith("weights_")}
    return {
        "metrics": json.loads((path / "metrics.json").read_text()),
        "config": tomllib.loads((path / "config.toml").read_text()),
        "signals": signals,
        "weights": weights,
    }
