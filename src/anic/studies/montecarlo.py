"""Monte Carlo robustness studies: N perturbed runs of one scenario, batched, resumable, distributable.

A *study* is a base scenario (resolved as for ``anic run``), a list of perturbations, a seed,
a number of runs N, a chunk size K and a batch width W. Run i draws its j-th perturbation from
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i, j)))``, so its parameters depend
on (seed, i, j) only. Runs are simulated by :func:`anic.engine.simulate_metrics_batch` (the
engine of ``anic run``; the metrics are accumulated inside the loop) in calls of exactly W
lanes, run i always in lane ``i % W`` of the call that covers runs ``[W floor(i/W), ...)``.
XLA's CPU code for a vmapped batch is not bitwise the same for every batch size or lane
(vectorised lanes and remainder lanes round differently, and contact switching amplifies a
last-bit difference to ~1e-3), so fixing (W, lane) is what makes a run's result independent
of how the study is chunked, resumed or distributed; the other lanes of a call (other runs or
fillers) do not affect it.

Work is done and saved in chunks of K runs (chunk c = runs ``[cK, min((c+1)K, N))``): each
finished chunk is written atomically (temporary file, then ``os.replace``) to
``DIR/chunks/chunk-NNNNN.json``. ``DIR/manifest.json`` holds the study definition; a rerun
with the same ``--out`` skips the finished chunks and refuses a different definition. With a
Dask scheduler address the chunks run as tasks (:func:`run_chunk`) on the cluster and the
client writes each chunk file as its task finishes.

The perturbation specs and the per-run draws live in :mod:`anic.studies.perturb` (re-exported here).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import time
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from .. import __version__
from ..scenario.config import ConfigError, resolve, to_toml
from .perturb import Spec, parameter_columns, parse_spec, perturbable, sample_run  # noqa: F401  (re-exported)
from ..metrics import METRICS, ONLINE_KEYS

__all__ = ["Spec", "parse_spec", "perturbable", "sample_run", "run_chunk", "run_study", "summarize", "success_of",
           "DEFAULT_CHUNK", "DEFAULT_BATCH", "MAIN_METRICS"]

DEFAULT_CHUNK = 64
DEFAULT_BATCH = 32

#: Keys whose zero value switches a static flag off in :func:`anic.world.sensors.from_config`. When one
#: is perturbed, the flag is forced on for every run: a noise of std 0 adds exactly 0, a filter
#: with tau 0 has gain 1 (passes the force through, up to rounding), so the result is the same.
_NOISE_KEYS = ("sensors.q_noise_std", "sensors.force_noise_std")
_FILTER_KEYS = ("sensors.force_filter_tau",)
#: Limits for which 0 means "none": forcing the flag on would turn a 0 into a limit of 0 V / 0 A,
#: so a perturbed limit must stay > 0; a run that samples 0 is recorded as invalid.
_LIMIT_KEYS = ("actuator.voltage_limit", "actuator.current_limit")

#: Metrics drawn as ECDFs (the two of the success criterion first).
MAIN_METRICS = ("rms_pos_err_free_m", "rms_force_err_contact_N", "max_abs_force_err_contact_N",
                "rms_vel_obs_err_rad_s", "max_abs_voltage_V", "peak_contact_force_N")


# --------------------------------------------------------------------------- one chunk (also the Dask task)


def config_digest(cfg: dict, skip_prefix: str) -> str:
    """SHA-256 of the scenario without the keys of the study itself (``montecarlo.``, ``tune.``)."""
    scenario = {k: v for k, v in cfg.items() if not k.startswith(skip_prefix)}
    return hashlib.sha256(to_toml(scenario, comments=False).encode()).hexdigest()


def _definition(base: dict, specs: list[str], seed: int, runs: int, chunk: int, batch: int, vary: bool, devices: int = 1) -> dict:
    digest = config_digest(base, "montecarlo.")
    return {"anic_version": __version__, "seed": seed, "runs": runs, "chunk": chunk, "batch": batch, "devices": devices,
            "perturb": list(specs), "vary_sensor_seed": vary, "base_config_sha256": digest}


def _definition_hash(defn: dict) -> str:
    return hashlib.sha256(json.dumps(defn, sort_keys=True).encode()).hexdigest()[:16]


def n_chunks(study: dict) -> int:
    return -(-study["runs"] // study["chunk"])


def chunk_runs(study: dict, c: int) -> range:
    K = study["chunk"]
    return range(c * K, min((c + 1) * K, study["runs"]))


def _prepare(study: dict, specs: list[Spec], i: int):
    """(params, model or None, error) of run i."""
    from ..scenario.build import build

    base = study["base"]
    overrides, params = sample_run(base, specs, study["seed"], i, study["vary_sensor_seed"])
    try:
        cfg = resolve(None, {**base, **overrides})
    except ConfigError as e:
        return params, None, str(e)
    why = _limit_problem(cfg, overrides)
    if why:
        return params, None, why
    return params, _force_flags(build(cfg), set(overrides)), ""


def _limit_problem(cfg: dict, overrides: dict) -> str:
    """Why a drawn run cannot join the batch ('' if it can): a perturbed limit drawn as 0."""
    for key in _LIMIT_KEYS:
        if key in overrides and not cfg[key] > 0:
            return f"`{key}`: sampled {cfg[key]:g}; 0 means no limit, which would change the compiled structure, so a perturbed limit must stay > 0"
    return ""


def _force_flags(m, keys: set):
    """The model with the sensor flags forced on that a perturbed noise or filter key needs (see _NOISE_KEYS)."""
    if keys & set(_NOISE_KEYS) and not m.sensors.noisy:
        m = m.replace(sensors=m.sensors.replace(noisy=True))
    if keys & set(_FILTER_KEYS) and not m.sensors.filtered:
        m = m.replace(sensors=m.sensors.replace(filtered=True))
    return m


def _structure(m):
    import jax

    leaves, tree = jax.tree_util.tree_flatten(m)
    return tree, tuple(np.shape(x) for x in leaves)


def _stack(models: list) -> Any:
    """:func:`anic.engine.stack` done in NumPy: the same leaves, dtypes and structure (the compiled call
    and its results are the same, a test checks it), 20x faster than stacking device arrays leaf by leaf."""
    import jax

    return jax.tree_util.tree_map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *models)


def _mesh(devices: int):
    """A 1-D mesh over the first ``devices`` local devices (None for one device)."""
    if devices <= 1:
        return None
    import jax
    from jax.sharding import Mesh

    have = jax.local_devices()
    if len(have) < devices:
        raise ConfigError("--devices", f"{devices} devices requested but this process has {len(have)}; on CPU start it with "
                                       f"XLA_FLAGS=--xla_force_host_platform_device_count={devices} (the anic command sets it itself)")
    return Mesh(np.array(have[:devices]), ("lanes",))


def run_chunk(study: dict, c: int) -> list[dict]:
    """Build and simulate chunk ``c`` of ``study``; returns one row (a plain dict) per run.

    ``study`` is the dict made by :func:`run_study` (base scenario, specs, seed, runs, chunk,
    batch, devices). This is the whole task a Dask worker runs; it is a pure function of its
    arguments. Runs are grouped by ``i // W``: a group is one compiled batch of W lanes, run i
    in lane ``i % W`` (the other lanes: other runs of the chunk or fillers). One call simulates
    up to ``devices`` groups, stacked and sharded along the batch axis so that each device runs
    one group. The sharded program rounds differently from the one-device program in rare
    lanes (last bits), so the number of devices is part of the study definition."""
    specs = [parse_spec(s) for s in study["perturb"]]
    W, D = study["batch"], study.get("devices", 1)
    mesh = _mesh(D)
    prepared = {i: _prepare(study, specs, i) for i in chunk_runs(study, c)}
    groups = [g for g in sorted({i // W for i in prepared}) if any(prepared.get(i, (0, None))[1] is not None
                                                                   for i in range(g * W, (g + 1) * W))]
    results: dict[int, dict] = {}
    for k in range(0, len(groups), D):
        call = groups[k:k + D]
        idx = [i for g in call for i in range(g * W, (g + 1) * W)]
        lanes = [prepared[i][1] if i in prepared else None for i in idx]
        filler = next(m for m in lanes if m is not None)
        ref = _structure(filler)
        for i, m in zip(idx, lanes):
            if m is not None and _structure(m) != ref:
                raise RuntimeError(f"run {i} has a different compiled structure from the other runs; a perturbed key "
                                   "changes a static flag that montecarlo does not force (a bug: please report it)")
        models = [m if m is not None else filler for m in lanes] + [filler] * (W * (D - len(call)) if mesh else 0)
        out = simulate_lanes(models, mesh)
        for pos, (i, m) in enumerate(zip(idx, lanes)):
            if m is not None:
                results[i] = result_row(out, pos)
    return [{"run": i, **(results[i] if i in results else invalid_row(err)), "params": params}
            for i, (params, m, err) in prepared.items()]


def simulate_lanes(models: list, mesh=None) -> dict[str, np.ndarray]:
    """One call of :func:`anic.engine.simulate_metrics_batch` on ``models`` (one lane each, stacked in
    NumPy), split along the lanes over ``mesh``'s devices if given; the metrics as NumPy arrays."""
    import jax

    from ..engine import simulate_metrics_batch

    batch = _stack(models)
    if mesh is not None:
        from jax.sharding import NamedSharding, PartitionSpec

        batch = jax.device_put(batch, NamedSharding(mesh, PartitionSpec("lanes")))
    return {name: np.asarray(v) for name, v in simulate_metrics_batch(batch).items()}


def result_row(out: dict[str, np.ndarray], pos: int) -> dict[str, Any]:
    """Status, error, divergence and metrics of lane ``pos`` of a :func:`simulate_lanes` result."""
    div = bool(out["diverged"][pos])
    return {"status": "diverged" if div else "ok", "error": "", "diverged": div,
            "diverged_at_s": float(out["diverged_at_s"][pos]) if div else math.nan, **{k: float(out[k][pos]) for k in ONLINE_KEYS}}


def invalid_row(err: str) -> dict[str, Any]:
    """The row of a run that could not be built (``err`` says why): NaN metrics."""
    return {"status": "invalid", "error": err, "diverged": False, "diverged_at_s": math.nan, **{k: math.nan for k in ONLINE_KEYS}}


# --------------------------------------------------------------------------- success and summary


def success_of(row: dict, pos_m: float, force_N: float) -> bool:
    """Not diverged (and valid) and both RMS errors at or below their thresholds; an empty window
    (NaN metric: no free-space or no settled-contact samples) fails, since it cannot be verified."""
    p, f = row["rms_pos_err_free_m"], row["rms_force_err_contact_N"]
    return row["status"] == "ok" and p == p and f == f and p <= pos_m and f <= force_N


def _wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


def _stats(values: Iterable[float]) -> dict:
    a = np.asarray([v for v in values if v == v], dtype=float)
    if a.size == 0:
        return {"n": 0, "median": None, "p95": None, "max": None}
    return {"n": int(a.size), "median": float(np.median(a)), "p95": float(np.percentile(a, 95)), "max": float(a.max())}


def summarize(rows: list[dict], definition: dict, pos_m: float, force_N: float, param_cols: list[str]) -> dict:
    """summary.json content: success rate, failure reasons, median / p95 / max of every metric."""
    n = len(rows)
    succ = [success_of(r, pos_m, force_N) for r in rows]
    k = int(sum(succ))
    ok = [r for r in rows if r["status"] == "ok"]
    status = {s: sum(r["status"] == s for r in rows) for s in ("ok", "diverged", "invalid")}
    reasons = {
        "invalid": status["invalid"],
        "diverged": status["diverged"],
        "no_free_space_window": sum(r["rms_pos_err_free_m"] != r["rms_pos_err_free_m"] for r in ok),
        "position_above_threshold": sum(r["rms_pos_err_free_m"] > pos_m for r in ok),
        "no_contact_window": sum(r["rms_force_err_contact_N"] != r["rms_force_err_contact_N"] for r in ok),
        "force_above_threshold": sum(r["rms_force_err_contact_N"] > force_N for r in ok),
    }
    lo, hi = _wilson(k, n)
    metrics = {}
    for key in ONLINE_KEYS:
        metrics[key] = {"unit": METRICS[key][0], **_stats(r[key] for r in ok)}
    metrics["diverged_at_s"] = {"unit": "s", **_stats(r["diverged_at_s"] for r in rows if r["status"] == "diverged")}
    params = {c: {"min": min(v), "median": float(np.median(v)), "max": max(v)} if v else None
              for c in param_cols for v in [[r["params"][c] for r in rows]]}
    invalid_reasons: dict[str, int] = {}
    for r in rows:
        if r["status"] == "invalid":
            invalid_reasons[r["error"]] = invalid_reasons.get(r["error"], 0) + 1
    return {
        "anic_version": __version__,
        "definition": definition,
        "criterion": {
            "text": f"success = simulated (valid sample) and not diverged and rms_pos_err_free_m <= {pos_m:g} m "
                    f"and rms_force_err_contact_N <= {force_N:g} N; a metric whose window is empty (NaN) fails",
            "success_pos_m": pos_m, "success_force_N": force_N,
        },
        "runs": n,
        "success": {"count": k, "rate": k / n if n else math.nan, "wilson95": [lo, hi],
                    "rate_among_valid": k / (n - status["invalid"]) if n - status["invalid"] else None},
        "status": status,
        "failure_reasons": reasons,
        "invalid_reasons": invalid_reasons,
        "metrics_over": "runs with status ok (valid, not diverged); NaN (empty window) values left out, n says how many are left",
        "metrics": metrics,
        "parameters": params,
    }


def _fmt(x) -> str:
    if x is None:
        return "–"
    if isinstance(x, float) and (x == 0 or 1e-3 <= abs(x) < 1e5):
        return f"{x:.4g}"
    return f"{x:.3e}" if isinstance(x, float) else str(x)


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
        "| status | runs |", "|---|---:|",
        *[f"| {k} | {v} |" for k, v in s["status"].items()],
        "",
        "| failure reason (not exclusive) | runs |", "|---|---:|",
        *[f"| {k.replace('_', ' ')} | {v} |" for k, v in s["failure_reasons"].items()],
        "",
        f"Metrics over {s['metrics_over']}:",
        "",
        "| metric | unit | n | median | p95 | max |", "|---|---|---:|---:|---:|---:|",
        *[f"| {k} | {m['unit']} | {m['n']} | {_fmt(m['median'])} | {_fmt(m['p95'])} | {_fmt(m['max'])} |"
          for k, m in s["metrics"].items()],
    ]
    if s["invalid_reasons"]:
        lines += ["", "Invalid samples (recorded, not resampled):", "",
                  *[f"- {v} × {k}" for k, v in sorted(s["invalid_reasons"].items(), key=lambda kv: -kv[1])[:10]]]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- files


def _atomic_write(path: Path, data: bytes | str) -> None:
    """Write ``path`` so that it is either absent/old or complete: temporary file, fsync, os.replace."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data.encode() if isinstance(data, str) else data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    try:
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:  # pragma: no cover - a file system without directory fsync
        pass


def _chunk_path(out: Path, c: int) -> Path:
    return out / "chunks" / f"chunk-{c:05d}.json"


def _read_chunk(path: Path, defn_hash: str, runs: range) -> list[dict] | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if data.get("definition") != defn_hash or [r["run"] for r in data.get("rows", [])] != list(runs):
        return None
    return data["rows"]


def _write_chunk(out: Path, c: int, defn_hash: str, rows: list[dict]) -> None:
    text = json.dumps({"chunk": c, "definition": defn_hash, "rows": rows})  # NaN written as NaN (Python's json reads it back)
    _atomic_write(_chunk_path(out, c), text)


def _columns_of(param_cols: list[str]) -> list[str]:
    return ["run", "success", "status", "diverged", "diverged_at_s", *ONLINE_KEYS, *param_cols, "error"]


def _table_values(rows: list[dict], succ: list[bool], param_cols: list[str]) -> dict[str, list]:
    cols: dict[str, list] = {c: [] for c in _columns_of(param_cols)}
    for r, s in zip(rows, succ):
        for c in cols:
            if c == "success":
                cols[c].append(bool(s))
            elif c in r:
                cols[c].append(r[c])
            else:
                cols[c].append(r["params"].get(c, math.nan))
    return cols


def _write_tables(out: Path, rows: list[dict], succ: list[bool], param_cols: list[str], meta: dict) -> None:
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = _table_values(rows, succ, param_cols)
    types = {"run": pa.int64(), "success": pa.bool_(), "status": pa.string(), "diverged": pa.bool_(), "error": pa.string()}
    arrays = {c: pa.array(v, type=types.get(c, pa.float64())) for c, v in cols.items()}
    table = pa.table(arrays).replace_schema_metadata({"anic": json.dumps(meta)})
    buf = io.BytesIO()
    pq.write_table(table, buf)
    _atomic_write(out / "runs.parquet", buf.getvalue())

    def cell(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return "" if v != v else repr(v)
        if isinstance(v, str):
            return '"' + v.replace('"', '""') + '"' if any(ch in v for ch in ',"\n') else v
        return str(v)

    names = list(cols)
    lines = [",".join(names)]
    for k in range(len(rows)):
        lines.append(",".join(cell(cols[c][k]) for c in names))
    _atomic_write(out / "runs.csv", "\n".join(lines) + "\n")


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
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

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
                ax.scatter(div, [1.0] * len(div), transform=ax.get_xaxis_transform(), marker="x", color="k", s=18, label="diverged", clip_on=False)
            ax.axhline(thresholds[key], color="k", ls="--", lw=1)
            ax.set_xlabel(col)
            ax.set_ylabel(f"{key} [{METRICS[key][0]}]")
            ax.grid(alpha=0.3)
            if k == 0:
                ax.legend(fontsize=8)
        n_bad = {s: sum(r["status"] == s for r in rows) for s in ("diverged", "invalid")}
        fig.suptitle(f"{len(rows)} runs: {sum(succ)} successes, {n_bad['diverged']} diverged, {n_bad['invalid']} invalid samples (not drawn)",
                     fontsize=9)
        fig.tight_layout()
        figs.append((f"scatter_{_safe_name(col)}.png", fig))
    return figs


# --------------------------------------------------------------------------- the study


class _Progress:
    """Chunks done: a progress bar in a terminal, else one line per chunk (:class:`anic.studies.progress.Progress`)."""

    def __init__(self, total: int, done: int, log: Callable[[str], None], enabled: bool | None = None):
        from .progress import Progress

        self.failed = 0
        self.bar = Progress(total, "montecarlo", "runs", log, initial=done, enabled=enabled)

    def update(self, rows: list[dict], c: int, n_chunks: int) -> None:
        self.failed += sum(r["status"] != "ok" for r in rows)
        self.bar.update(len(rows), f"chunk {c + 1}/{n_chunks} done ({self.failed} invalid or diverged so far)")

    def close(self) -> None:
        self.bar.close()


def _check_out(out: Path, definition: dict) -> bool:
    """Create or check the study directory; True if it resumes an existing study."""
    order = ["runs", "seed", "perturb", "chunk", "batch", "devices", "vary_sensor_seed", "base_config_sha256", "anic_version"]
    return check_dir(out, definition, "study", "Monte Carlo study", order)


def check_dir(out: Path, definition: dict, kind: str, long_name: str, order: list[str] = ()) -> bool:
    """Check a resumable output directory (a Monte Carlo study, a tuning): True if ``out`` holds
    ``manifest.json`` with the same definition (resume), False if it is absent or empty (start);
    :class:`ConfigError` naming the first differing item (in ``order``) otherwise."""
    if out.exists() and not out.is_dir():
        raise ConfigError("--out", f"{str(out)!r} exists and is not a directory")
    man = out / "manifest.json"
    if man.exists():
        try:
            old = json.loads(man.read_text())["definition"]
        except (OSError, ValueError, KeyError, TypeError):
            raise ConfigError("--out", f"{str(man)!r} is unreadable; delete {str(out)!r} or use another --out") from None
        order = list(order)
        keys = sorted(set(old) | set(definition), key=lambda k: (order.index(k) if k in order else len(order), k))
        diff = [k for k in keys if old.get(k) != definition.get(k)]
        if diff:
            k = diff[0]
            what = ("the base scenario differs" if k == "base_config_sha256"
                    else f"{k}: {old.get(k)!r} there, {definition.get(k)!r} now")
            raise ConfigError("--out", f"{str(out)!r} holds a different {kind} ({what}"
                                       f"{'; also ' + ', '.join(diff[1:]) if diff[1:] else ''}); use another --out or delete it to start over")
        return True
    if out.exists() and any(out.iterdir()):
        raise ConfigError("--out", f"{str(out)!r} is not empty and holds no {long_name} (no manifest.json); use another --out")
    return False


def _connect(address: str, timeout: float):
    try:
        from dask.distributed import Client
    except ImportError:
        raise ConfigError("--scheduler", "needs Dask: pip install 'anic[dask]' (dask[distributed])") from None
    try:
        return Client(address, timeout=f"{timeout}s", set_as_default=False)
    except Exception as e:  # noqa: BLE001 - any connection failure is a bad address for the user
        raise ConfigError("--scheduler", f"cannot connect to the Dask scheduler {address!r}: {type(e).__name__}: {e}") from None


def run_study(source: str | Path | None = "case1", overrides: dict | None = None, *, runs: int, out: str | Path,
              perturb: Iterable[str] = (), seed: int | None = None, chunk: int = DEFAULT_CHUNK, batch: int = DEFAULT_BATCH,
              variant: str | None = None, scheduler: str | None = None, figures: bool = True, devices: int = 1,
              scheduler_timeout: float = 20.0, log: Callable[[str], None] | None = None, progress: bool | None = None) -> dict:
    """Run (or resume) a Monte Carlo study into ``out`` and return its summary (summary.json).

    The base scenario is ``resolve(source, overrides, variant)``; its ``montecarlo.perturb``
    list is extended by ``perturb``; ``seed`` overrides ``montecarlo.seed``. Raises
    :class:`ConfigError` on bad input (a bad spec, no perturbation, a different study in ``out``).
    ``progress``: a progress bar on stderr (None: when stderr is a terminal; else ``log`` gets a line per chunk)."""
    say = log or (lambda s: None)
    ov = dict(overrides or {})
    if seed is not None:
        ov["montecarlo.seed"] = seed
    base = resolve(source, ov, variant)
    specs_text = [*base["montecarlo.perturb"], *perturb]
    specs = [parse_spec(s) for s in specs_text]
    if not specs:
        raise ConfigError("--perturb", "a study needs at least one perturbation, e.g. --perturb 'plant.actual.m1*=uniform(-0.3, 0.3)' "
                                       "or montecarlo.perturb = [...] in the scenario file (docs/montecarlo.md)")
    for name, v in (("--runs", runs), ("--chunk", chunk), ("--batch", batch), ("--devices", devices)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ConfigError(name, f"must be an integer >= 1, got {v!r}")
    W = min(batch, runs)
    if chunk % W and chunk < runs:
        say(f"montecarlo: note: --chunk {chunk} is not a multiple of the batch width {W}: some lanes of each call are idle")
    if devices > 1 and chunk < W * devices and runs > chunk:
        say(f"montecarlo: note: a chunk of {chunk} runs fills {-(-chunk // W)} of the {devices} devices; use --chunk {W * devices} (or a multiple)")
    if devices > 1 and scheduler is None:
        _mesh(devices)  # fail before anything is written
    for s in specs:
        if s.op == "*=" and all(x == 0 for x in np.atleast_1d(base[s.key])):
            say(f"montecarlo: note: `{s.text}`: the base value of {s.key} is 0, a relative error leaves it 0")
    seed_ = base["montecarlo.seed"]
    vary = base["montecarlo.vary_sensor_seed"]
    base["montecarlo.perturb"] = [s.text for s in specs]
    definition = _definition(base, [s.text for s in specs], seed_, runs, chunk, W, vary, devices)
    dhash = _definition_hash(definition)
    out = Path(out)
    resumed = _check_out(out, definition)
    client = _connect(scheduler, scheduler_timeout) if scheduler else None
    try:
        (out / "chunks").mkdir(parents=True, exist_ok=True)
        for tmp in (out / "chunks").glob(".*.tmp*"):  # left by a killed writer; never a finished chunk
            tmp.unlink(missing_ok=True)
        if not resumed:
            _atomic_write(out / "manifest.json", json.dumps({"definition": definition, "definition_hash": dhash,
                                                             "jax_version": _jax_version()}, indent=2) + "\n")
        header = (f"# anic montecarlo study: {runs} runs, seed {seed_}, chunk {chunk}, batch {W}.\n"
                  f"# Rerun: anic montecarlo config.toml --runs {runs} --chunk {chunk} --batch {W} --out DIR\n")
        _atomic_write(out / "config.toml", header + to_toml(base, version=__version__))
        study = {"base": base, "perturb": [s.text for s in specs], "seed": seed_, "runs": runs, "chunk": chunk,
                 "batch": W, "vary_sensor_seed": vary, "devices": devices}
        nc = n_chunks(study)
        rows_of: dict[int, list[dict]] = {}
        for c in range(nc):
            r = _read_chunk(_chunk_path(out, c), dhash, chunk_runs(study, c))
            if r is not None:
                rows_of[c] = r
        todo = [c for c in range(nc) if c not in rows_of]
        if resumed:
            say(f"montecarlo: resuming {out}: {len(rows_of)} of {nc} chunks already done")
        say(f"montecarlo: {runs} runs x {base['simulation.duration']:g} s in {nc} chunks of {chunk} "
            f"(batch width {W}{f', {devices} devices' if devices > 1 else ''}{', on ' + scheduler if scheduler else ''}); {len(todo)} chunks to run")
        prog = _Progress(runs, sum(len(v) for v in rows_of.values()), say, progress)
        t0 = time.perf_counter()
        if client is None:
            for c in todo:
                rows = run_chunk(study, c)
                _write_chunk(out, c, dhash, rows)
                rows_of[c] = rows
                prog.update(rows, c, nc)
        elif todo:
            from dask.distributed import as_completed

            with client.as_current():
                fut = {client.submit(run_chunk, study, c, pure=False, key=f"anic-mc-{dhash}-{c}"): c for c in todo}
                for f in as_completed(list(fut)):
                    c = fut[f]
                    rows = f.result()
                    _write_chunk(out, c, dhash, rows)
                    rows_of[c] = rows
                    prog.update(rows, c, nc)
        wall = time.perf_counter() - t0
        prog.close()
    finally:
        if client is not None:
            client.close()
    rows = [r for c in range(nc) for r in rows_of[c]]
    return _finish(out, rows, base, specs, definition, wall, len(todo), figures, say)


def _jax_version() -> str:
    import jax

    return jax.__version__


def _finish(out: Path, rows, base, specs, definition, wall, n_run_chunks, figures, say) -> dict:
    pos_m, force_N = base["montecarlo.success_pos_m"], base["montecarlo.success_force_N"]
    param_cols = parameter_columns(specs, base)
    if definition["vary_sensor_seed"]:
        param_cols.append("sensors.seed")
    succ = [success_of(r, pos_m, force_N) for r in rows]
    summary = summarize(rows, definition, pos_m, force_N, param_cols)
    steps = definition["runs"] * int(round(base["simulation.duration"] / base["simulation.dt"]))
    summary["timing"] = {"this_invocation_wall_s": wall, "chunks_run_now": n_run_chunks,
                         "note": "wall time of this invocation only (resumed chunks not included)"}
    meta = {"anic_version": __version__, "definition": definition, "success_criterion": summary["criterion"]["text"],
            "units": {k: METRICS[k][0] for k in (*ONLINE_KEYS, "diverged", "diverged_at_s")}, "run_steps": steps}
    _write_tables(out, rows, succ, param_cols, meta)
    _atomic_write(out / "summary.json", json.dumps(summary, indent=2, allow_nan=False, default=_json_default) + "\n")
    _atomic_write(out / "summary.md", summary_markdown(summary))
    if figures:
        paths = make_figures(out / "figures", rows, succ, param_cols, pos_m, force_N)
        say(f"montecarlo: wrote {len(paths)} figures to {out / 'figures'}")
    return summary


def _json_default(x):  # pragma: no cover - numpy scalars that slipped through
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    raise TypeError(type(x).__name__)


def read_rows(out: str | Path) -> list[dict]:
    """The rows of ``DIR/runs.parquet`` as dicts (column -> value)."""
    import pyarrow.parquet as pq

    return pq.read_table(Path(out) / "runs.parquet").to_pylist()
