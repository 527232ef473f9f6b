"""A finished run (:class:`RunResult`) and its run directory: writing and reading it.

A run directory holds ``metrics.json``, ``config.toml`` (the full resolved scenario and
the package version), ``timeseries.parquet`` (the recorded signals, once: one column per signal
component, units in ``signals.json`` and in the file's metadata), ``weights.npz`` (the network
weights every ``weights_every`` samples), ``figures/``, and ``timeseries.csv`` (the same columns as
text) only when asked for (``write(..., csv=True)``, ``anic run --csv``).

The time series is stored columnar and compressed (Parquet: zstd over byte-stream-split floats, readable
by pandas, polars, DuckDB or pyarrow without anic), its samples as float32 (7 significant digits: 0.06 µm on
a 1 m position, 1e-7 of a voltage's peak; ``t`` in float64): the metrics are computed from the float64
signals before they are written. docs/performance.md gives the sizes and why. A directory of anic <= 0.9
(``timeseries.npz``) is still read.
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .._version import __version__
from ..engine import Model, signal_table, task_axis_names, task_signals
from ..metrics import METRICS
from ..scenario.resolve import to_toml
from ..scenario.schema import variant_name

__all__ = ["RunResult", "columns", "has_timeseries", "load_signals", "read", "write"]

TIMESERIES = "timeseries.parquet"
WEIGHTS = "weights.npz"
_OLD = "timeseries.npz"  # anic <= 0.9: signals and weights in one npz


@dataclass
class RunResult:
    """A finished run: the resolved scenario, recorded signals, weights and metrics."""

    config: dict[str, Any]
    signals: dict[str, np.ndarray]
    weights: dict[str, np.ndarray]
    metrics: dict[str, Any]
    model: Model = field(repr=False)
    backend: str = "jax"  # the engine that ran it (anic.run's backend); written to metrics.json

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
    csv: bool = False,
    name: str | None = None,
) -> Path:
    """Write ``result`` into the run directory ``out`` (created); returns its path. With
    ``animation`` (a .gif or .mp4 path), also an animation of the run there (:func:`anic.scenario.animate.animate`);
    with ``csv``, also ``timeseries.csv`` (the Parquet file's columns as text, 10 significant digits).
    The figures are titled ``case`` (a preset's name), else ``name`` (a TOML file's stem), else "scenario"."""
    say = log or (lambda s: None)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    metrics = {"anic_version": __version__, "variant": result.variant, "backend": result.backend, **result.metrics}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    (out / "metrics_units.json").write_text(
        json.dumps({k: {"unit": u, "description": d} for k, (u, d) in METRICS.items()}, indent=2) + "\n"
    )
    (out / "config.toml").write_text(to_toml(result.config, version=__version__))
    table_ = signal_table(result.model)
    names, table, meta = columns(result.signals, table_, task_signals(result.model))
    if csv:
        np.savetxt(out / "timeseries.csv", table, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
    (out / "signals.json").write_text(json.dumps(meta, indent=2) + "\n")
    _write_parquet(out / TIMESERIES, result.signals, table_, names, table, meta)
    w: dict[str, Any] = {k: np.asarray(v, np.float64 if k == "t" else np.float32) for k, v in result.weights.items()}
    np.savez_compressed(out / WEIGHTS, **w)
    for old in (_OLD, "timeseries.csv") if not csv else (_OLD,):  # a rerun into the same directory leaves no stale copy
        (out / old).unlink(missing_ok=True)
    if figures:  # matplotlib only when figures are drawn (0.3 s of import)
        from .figures import make_figures

        first = {"case1": 1, "case2": 8, "case3": 15}.get(case or "", 1)
        paths = make_figures(
            result.signals, result.weights, result.config, out / "figures", case=case or name or "scenario", first_figure=first
        )
        say(f"wrote {len(paths)} figures to {out / 'figures'}")
    if animation is not None:  # matplotlib only when an animation is drawn
        from .animate import animate

        animate(result, path=animation, log=say)
    return out


def _write_parquet(path: Path, sig: dict, table_: dict, names: list[str], table: np.ndarray, meta: dict) -> None:
    """The signals' columns (``columns``) as one Parquet table: float32 but ``t`` (float64), zstd over
    byte-stream-split values; the metadata maps each signal to its columns (:func:`load_signals`)."""
    groups: dict[str, list[str]] = {}
    i = 0
    for name in table_:  # columns() lays them out in this order, one column or one per component
        a = np.asarray(sig[name])
        k = 1 if a.ndim == 1 else a.shape[1]
        groups[name], i = names[i : i + k], i + k
    cols = {c: pa.array(table[:, j].astype(np.float64 if c == "t" else np.float32)) for j, c in enumerate(names)}
    schema_meta = {b"anic": json.dumps({"anic_version": __version__, "signals": groups, "units": meta}).encode()}
    tab = pa.table(cols).replace_schema_metadata(schema_meta)
    pq.write_table(
        tab,
        path,
        compression="zstd",
        use_dictionary=False,
        column_encoding={c: "BYTE_STREAM_SPLIT" for c in names},
    )


def has_timeseries(path: str | Path) -> bool:
    """Whether ``path`` holds a run's time series (this version's or anic <= 0.9's)."""
    p = Path(path)
    return (p / TIMESERIES).is_file() or (p / _OLD).is_file()


def load_signals(path: str | Path, names: list[str] | None = None) -> dict[str, np.ndarray]:
    """The recorded signals of the run directory ``path`` (all, or ``names``), as float64 arrays of their
    recorded shapes (samples, or samples x components)."""
    p = Path(path)
    if not (p / TIMESERIES).is_file() and (p / _OLD).is_file():
        with np.load(p / _OLD) as z:
            return {k: z[k] for k in z.files if not k.startswith("weights_") and (names is None or k in names)}
    pf = pq.ParquetFile(p / TIMESERIES)
    groups = json.loads(pf.schema_arrow.metadata[b"anic"])["signals"]
    want = list(groups) if names is None else [n for n in names if n in groups]
    tab = pf.read(columns=[c for n in want for c in groups[n]])
    out = {}
    for n in want:
        cols = [tab.column(c).to_numpy().astype(np.float64) for c in groups[n]]
        out[n] = cols[0] if groups[n] == [n] else np.column_stack(cols)
    return out


def read(path: str | Path) -> dict[str, Any]:
    """Read a run directory back: ``{"metrics", "config", "signals", "weights"}``."""
    path = Path(path)
    signals = load_signals(path)
    if (path / WEIGHTS).is_file():
        with np.load(path / WEIGHTS) as w:
            weights = {k: w[k].astype(np.float64) for k in w.files}
    else:
        with np.load(path / _OLD) as z:
            weights = {k[len("weights_") :]: z[k] for k in z.files if k.startswith("weights_")}
    return {
        "metrics": json.loads((path / "metrics.json").read_text()),
        "config": tomllib.loads((path / "config.toml").read_text()),
        "signals": signals,
        "weights": weights,
    }
