"""Monte Carlo robustness studies: N perturbed runs of one scenario, batched, resumable, distributable.

A *study* is a base scenario (resolved as for ``anic run``), a list of perturbations, a seed,
a number of runs N, a chunk size K and a batch width W. Run i draws its j-th perturbation from
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i, j)))``, so its parameters depend
on (seed, i, j) only. Runs are simulated by :func:`anic.studies.batch.simulate` (the
engine of ``anic run``; the metrics are accumulated inside the loop) in calls of exactly W
lanes, run i always in lane ``i % W`` of the call that covers runs ``[W floor(i/W), ...)``:
fixing (W, lane) is what makes a run's result independent of how the study is chunked,
resumed or distributed (:mod:`anic.studies.batch`).

Work is done and saved in chunks of K runs (chunk c = runs ``[cK, min((c+1)K, N))``): each
finished chunk is written atomically (temporary file, then ``os.replace``) to
``DIR/chunks/chunk-NNNNN.json``. ``DIR/manifest.json`` holds the study definition; a rerun
with the same ``--out`` skips the finished chunks and refuses a different definition. With a
Dask scheduler address the chunks run as tasks (:func:`run_chunk`) on the cluster and the
client writes each chunk file as its task finishes.

Before anything is written, every spec is parsed and the draws of the first chunk are built: a
study whose draws are all invalid stops there (:func:`anic.studies.batch.check_draws`).
The perturbation specs and the per-run draws live in :mod:`anic.scenario.specs`, the summary's
Markdown and figures in :mod:`anic.results.montecarlo_report`.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from .. import cengine
from .._version import __version__
from ..errors import ArgumentError
from ..metrics import METRICS, ONLINE_KEYS, empty_window_hint, health_config, regulation_problems, task_lacks
from ..results.montecarlo_report import make_figures, summary_markdown
from ..scenario.arm import task_dim
from ..scenario.resolve import resolve, to_toml
from ..scenario.specs import Spec, parameter_columns, parse_spec
from .batch import Draw, check_draws, invalid_row, mesh, prepare, reference_depth, simulate
from .progress import Progress
from .single import check_backend
from .store import atomic_write, check_dir, config_digest, jax_version, json_default, read_parquet, wilson, write_parquet

__all__ = ["DEFAULT_BATCH", "DEFAULT_CHUNK", "read_rows", "run_chunk", "run_study", "success_of", "summarize"]

DEFAULT_CHUNK = 64
DEFAULT_BATCH = 32


# --------------------------------------------------------------------------- the definition and its chunks


def _definition(
    base: dict, specs: list[str], seed: int, runs: int, chunk: int, batch: int, vary: bool, devices: int = 1, backend: str = "jax"
) -> dict:
    digest = config_digest(base, "montecarlo.")
    return {
        "backend": backend,
        "anic_version": __version__,
        "seed": seed,
        "runs": runs,
        "chunk": chunk,
        "batch": batch,
        "devices": devices,
        "perturb": list(specs),
        "vary_sensor_seed": vary,
        "base_config_sha256": digest,
    }


def _definition_hash(defn: dict) -> str:
    return hashlib.sha256(json.dumps(defn, sort_keys=True).encode()).hexdigest()[:16]


def n_chunks(study: dict) -> int:
    return -(-study["runs"] // study["chunk"])


def chunk_runs(study: dict, c: int) -> range:
    K = study["chunk"]
    return range(c * K, min((c + 1) * K, study["runs"]))


def _draw(study: dict, specs: list[Spec], i: int) -> Draw:
    return prepare(study["base"], specs, study["seed"], i, study["vary_sensor_seed"])


def run_chunk(study: dict, c: int, draws: dict[int, Draw] | None = None) -> list[dict]:
    """Build and simulate chunk ``c`` of ``study``; returns one row (a plain dict) per run.

    ``study`` is the dict made by :func:`run_study` (base scenario, specs, seed, runs, chunk,
    batch, devices). This is the whole task a Dask worker runs; it is a pure function of its
    arguments. Runs are grouped by ``i // W``: a group is one compiled batch of W lanes, run i
    in lane ``i % W`` (the other lanes: other runs of the chunk or fillers). One call simulates
    up to ``devices`` groups, stacked and sharded along the batch axis so that each device runs
    one group. The sharded program rounds differently from the one-device program in rare
    lanes (last bits), so the number of devices is part of the study definition."""
    specs = [parse_spec(s) for s in study["perturb"]]
    W = study["batch"]
    if draws is None:  # (``draws``: the chunk's runs already prepared, e.g. by the check before a study)
        draws = {i: _draw(study, specs, i) for i in chunk_runs(study, c)}
    groups = sorted({i // W for i, d in draws.items() if d.model is not None})
    lanes = [draws[i].model if i in draws else None for g in groups for i in range(g * W, (g + 1) * W)]
    backend = study.get("backend", "jax")
    rows = simulate(lanes, W, mesh(study.get("devices", 1)) if backend == "jax" else None, backend=backend)
    by_run = {i: row for i, row in zip((i for g in groups for i in range(g * W, (g + 1) * W)), rows) if row is not None}
    F_on = float(study["base"]["controller.contact_force_on"])
    return [
        {"run": i, **(by_run[i] if i in by_run else invalid_row(d.reason)), **_reach(d, F_on), "params": d.params} for i, d in draws.items()
    ]


def _reach(d: Draw, F_on: float) -> dict:
    """``reference_depth_m`` (:func:`anic.studies.batch.reference_depth`) and ``reference_reaches_wall``: whether
    the reference goes past the drawn wall at least as deep as that wall holds the contact threshold F_on
    (``controller.contact_force_on``) statically: a run whose reference stays short of it asks for a contact
    no force-triggered mode rule sees, and its force is not verified (no contact window)."""
    if d.model is None:
        return {"reference_depth_m": math.nan, "reference_reaches_wall": False}
    depth = reference_depth(d.model)
    return {"reference_depth_m": depth, "reference_reaches_wall": bool(depth >= d.model.plant.environment.static_penetration(F_on))}


# --------------------------------------------------------------------------- success and summary


def success_of(row: dict, pos_m: float, force_N: float) -> bool:
    """Not diverged (and valid) and both RMS errors at or below their thresholds; an empty window
    (NaN metric: no free-space or no settled-contact samples) fails, since it cannot be verified."""
    p, f = row["rms_pos_err_free_m"], row["rms_force_err_contact_N"]
    return row["status"] == "ok" and p == p and f == f and p <= pos_m and f <= force_N


def _stats(values: Iterable[float]) -> dict:
    a = np.asarray([v for v in values if v == v], dtype=float)
    if a.size == 0:
        return {"n": 0, "median": None, "p95": None, "max": None}
    return {"n": int(a.size), "median": float(np.median(a)), "p95": float(np.percentile(a, 95)), "max": float(a.max())}


def summarize(
    rows: list[dict],
    definition: dict,
    pos_m: float,
    force_N: float,
    param_cols: list[str],
    *,
    health: dict | None = None,
    absent: Iterable[str] = (),
) -> dict:
    """summary.json content: success rate, failure reasons, median / p95 / max of every metric.
    ``not_regulating`` counts the runs that did not diverge but do not regulate
    (:func:`anic.metrics.regulation_problems` with the scenario's bounds ``health``,
    :func:`anic.metrics.health_config`; None: the defaults). ``empty_metrics``
    lists the metrics empty in every run with status ok, but for those in ``absent`` (which the
    task or controller has not by design: :func:`_absent_by_design`)."""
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
        "not_regulating": sum(bool(regulation_problems(r, **(health or {}))) for r in ok),
    }
    short = [r for r in rows if r["status"] != "invalid" and not r.get("reference_reaches_wall", True)]
    lo, hi = wilson(k, n)
    metrics = {}
    for key in ONLINE_KEYS:
        metrics[key] = {"unit": METRICS[key][0], **_stats(r[key] for r in ok)}
    metrics["diverged_at_s"] = {"unit": "s", **_stats(r["diverged_at_s"] for r in rows if r["status"] == "diverged")}
    absent = set(absent)
    empty = [k for k in ONLINE_KEYS if ok and k not in absent and metrics[k]["n"] == 0]
    params = {
        c: {"min": min(v), "median": float(np.median(v)), "max": max(v)} if v else None
        for c in param_cols
        for v in [[r["params"][c] for r in rows]]
    }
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
            "success_pos_m": pos_m,
            "success_force_N": force_N,
        },
        "runs": n,
        "success": {
            "count": k,
            "rate": k / n if n else math.nan,
            "wilson95": [lo, hi],
            "rate_among_valid": k / (n - status["invalid"]) if n - status["invalid"] else None,
        },
        "status": status,
        "failure_reasons": reasons,
        "reference_short_of_wall": {
            "runs": len(short),
            "succeeded": sum(success_of(r, pos_m, force_N) for r in short),
            "text": "runs whose reference never goes past the drawn wall as deep as that wall holds controller.contact_force_on: "
            "they ask for no contact a force-triggered mode rule can see (reference_depth_m, reference_reaches_wall in runs.parquet)",
        },
        "invalid_reasons": invalid_reasons,
        "metrics_over": "runs with status ok (valid, not diverged); NaN (empty window) values left out, n says how many are left",
        "metrics": metrics,
        "empty_metrics": empty,
        "parameters": params,
    }


# --------------------------------------------------------------------------- files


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
    atomic_write(_chunk_path(out, c), text)


def _columns_of(param_cols: list[str]) -> list[str]:
    return [
        "run",
        "success",
        "status",
        "diverged",
        "diverged_at_s",
        *ONLINE_KEYS,
        "reference_depth_m",
        "reference_reaches_wall",
        *param_cols,
        "error",
    ]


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


def _cell(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if v != v else repr(v)
    if isinstance(v, str):
        return '"' + v.replace('"', '""') + '"' if any(ch in v for ch in ',"\n') else v
    return str(v)


def _write_tables(out: Path, rows: list[dict], succ: list[bool], param_cols: list[str], meta: dict) -> None:
    cols = _table_values(rows, succ, param_cols)
    types = {"run": pa.int64(), "success": pa.bool_(), "status": pa.string(), "diverged": pa.bool_(), "error": pa.string()}
    write_parquet(out / "runs.parquet", cols, types, meta)
    names = list(cols)
    lines = [",".join(names)] + [",".join(_cell(cols[c][k]) for c in names) for k in range(len(rows))]
    atomic_write(out / "runs.csv", "\n".join(lines) + "\n")


# --------------------------------------------------------------------------- the study


class _Progress:
    """Chunks done: a progress bar in a terminal, else one line per chunk (:class:`anic.studies.progress.Progress`)."""

    def __init__(self, total: int, done: int, log: Callable[[str], None], enabled: bool | None = None):
        self.failed = 0
        self.bar = Progress(total, "montecarlo", "runs", log, initial=done, enabled=enabled)

    def update(self, rows: list[dict], c: int, n_chunks: int) -> None:
        self.failed += sum(r["status"] != "ok" for r in rows)
        self.bar.update(len(rows), f"chunk {c + 1}/{n_chunks} done ({self.failed} invalid or diverged so far)")

    def close(self) -> None:
        self.bar.close()


def _check_out(out: Path, definition: dict) -> bool:
    """Create or check the study directory; True if it resumes an existing study."""
    order = ["runs", "seed", "perturb", "chunk", "batch", "devices", "backend", "vary_sensor_seed", "base_config_sha256", "anic_version"]
    return check_dir(out, definition, "study", "Monte Carlo study", order)


def _connect(address: str, timeout: float):
    try:
        from dask.distributed import Client  # the optional extra
    except ImportError:
        raise ArgumentError("--scheduler", "needs Dask: pip install 'anic[dask]' (dask[distributed])") from None
    try:
        return Client(address, timeout=f"{timeout}s", set_as_default=False)
    except Exception as e:  # noqa: BLE001 - any connection failure is a bad address for the user
        raise ArgumentError("--scheduler", f"cannot connect to the Dask scheduler {address!r}: {type(e).__name__}: {e}") from None


def run_study(
    source: str | Path | None = "case1",
    overrides: dict | None = None,
    *,
    runs: int,
    out: str | Path,
    perturb: Iterable[str] = (),
    seed: int | None = None,
    chunk: int = DEFAULT_CHUNK,
    batch: int = DEFAULT_BATCH,
    variant: str | None = None,
    scheduler: str | None = None,
    figures: bool = True,
    devices: int = 1,
    scheduler_timeout: float = 20.0,
    log: Callable[[str], None] | None = None,
    progress: bool | None = None,
    backend: str = "jax",
) -> dict:
    """Run (or resume) a Monte Carlo study into ``out`` and return its summary (summary.json).

    The base scenario is ``resolve(source, overrides, variant)``; its ``montecarlo.perturb``
    list is extended by ``perturb``; ``seed`` overrides ``montecarlo.seed``. Raises
    :class:`anic.ConfigError` on a bad scenario or spec (or draws that are all invalid), :class:`anic.ArgumentError`
    on a bad argument, :class:`anic.StudyDirError` for an ``out`` that holds something else; nothing is
    written before these checks.
    ``progress``: a progress bar on stderr (None: when stderr is a terminal; else ``log`` gets a line per chunk).
    ``backend``: ``"jax"`` (batches of ``batch`` lanes under vmap, over ``devices``) or ``"c"`` (every run
    alone in the C loop, a thread per core; ``batch`` and ``devices`` then only group the work). Part of
    the study's definition: the two round differently (a vmapped lane and a single run part in the last bits)."""
    say = log or (lambda s: None)
    check_backend(backend)
    threads = cengine.workers() if backend == "c" else 0  # a bad $ANIC_C_WORKERS: refused before anything is written
    ov = dict(overrides or {})
    if seed is not None:
        ov["montecarlo.seed"] = seed
    base = resolve(source, ov, variant)
    specs_text = [*base["montecarlo.perturb"], *perturb]
    specs = [parse_spec(s) for s in specs_text]
    if not specs:
        raise ArgumentError(
            "--perturb",
            "a study needs at least one perturbation, e.g. --perturb 'plant.actual.m1*=uniform(-0.3, 0.3)' "
            "or montecarlo.perturb = [...] in the scenario file (docs/montecarlo.md)",
        )
    for name, v in (("--runs", runs), ("--chunk", chunk), ("--batch", batch), ("--devices", devices)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ArgumentError(name, f"must be an integer >= 1, got {v!r}")
    W = min(batch, runs)
    if chunk % W and chunk < runs:
        say(f"montecarlo: note: --chunk {chunk} is not a multiple of the batch width {W}: some lanes of each call are idle")
    if devices > 1 and chunk < W * devices and runs > chunk:
        say(
            f"montecarlo: note: a chunk of {chunk} runs fills {-(-chunk // W)} of the {devices} devices; use --chunk {W * devices} (or a multiple)"
        )
    if devices > 1 and scheduler is None:
        mesh(devices)  # fail before anything is written
    for s in specs:
        if s.op == "*=" and all(x == 0 for x in np.atleast_1d(base[s.key])):
            say(f"montecarlo: note: `{s.text}`: the base value of {s.key} is 0, a relative error leaves it 0")
    seed_ = base["montecarlo.seed"]
    vary = base["montecarlo.vary_sensor_seed"]
    base["montecarlo.perturb"] = [s.text for s in specs]
    parameter_columns(specs, base)  # an element index beyond the scenario's list: refused before anything is written
    study = {
        "base": base,
        "perturb": [s.text for s in specs],
        "seed": seed_,
        "runs": runs,
        "chunk": chunk,
        "batch": W,
        "vary_sensor_seed": vary,
        "devices": devices,
        "backend": backend,
    }
    # the rule for invalid draws, before anything is written: the draws of the first chunk
    first = {i: _draw(study, specs, i) for i in chunk_runs(study, 0)}
    check_draws(
        list(first.values()),
        "drawn plants of the first chunk",
        lambda m: say(f"montecarlo: {m}"),
        "fix the perturbation set (montecarlo.perturb / --perturb) so that its draws fit this scenario",
    )
    definition = _definition(base, [s.text for s in specs], seed_, runs, chunk, W, vary, devices, backend)
    dhash = _definition_hash(definition)
    out = Path(out)
    resumed = _check_out(out, definition)
    client = _connect(scheduler, scheduler_timeout) if scheduler else None
    try:
        (out / "chunks").mkdir(parents=True, exist_ok=True)
        for tmp in (out / "chunks").glob(".*.tmp*"):  # left by a killed writer; never a finished chunk
            tmp.unlink(missing_ok=True)
        if not resumed:
            atomic_write(
                out / "manifest.json",
                json.dumps({"definition": definition, "definition_hash": dhash, "jax_version": jax_version()}, indent=2) + "\n",
            )
        header = (
            f"# anic montecarlo study: {runs} runs, seed {seed_}, chunk {chunk}, batch {W}.\n"
            f"# Rerun: anic montecarlo config.toml --runs {runs} --chunk {chunk} --batch {W} --out DIR\n"
        )
        atomic_write(out / "config.toml", header + to_toml(base, version=__version__))
        nc = n_chunks(study)
        rows_of: dict[int, list[dict]] = {}
        for c in range(nc):
            r = _read_chunk(_chunk_path(out, c), dhash, chunk_runs(study, c))
            if r is not None:
                rows_of[c] = r
        todo = [c for c in range(nc) if c not in rows_of]
        if resumed:
            say(f"montecarlo: resuming {out}: {len(rows_of)} of {nc} chunks already done")
        say(
            f"montecarlo: {runs} runs x {base['simulation.duration']:g} s in {nc} chunks of {chunk} "
            f"(batch width {W}{f', {devices} devices' if devices > 1 else ''}{', on ' + scheduler if scheduler else ''}); {len(todo)} chunks to run"
        )
        if backend == "c" and todo:
            say(
                f"montecarlo: the C backend, {threads} threads; the first chunk generates and compiles the loop's C (once per model structure)"
            )
        prog = _Progress(runs, sum(len(v) for v in rows_of.values()), say, progress)
        t0 = time.perf_counter()
        if client is None:
            for c in todo:
                rows = run_chunk(study, c, first if c == 0 else None)
                _write_chunk(out, c, dhash, rows)
                rows_of[c] = rows
                prog.update(rows, c, nc)
        elif todo:
            from dask.distributed import as_completed  # the optional extra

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


def _absent_by_design(base: dict) -> frozenset[str]:
    """Metrics a run of ``base`` has not by construction: those of its task (metrics.task_lacks) and,
    for a controller other than the ANIC, its networks' outputs."""
    nets = {"max_abs_nn1_N", "max_abs_nn2_V"} if base["controller.kind"] != "anic" else set()
    return task_lacks(task_dim(base)) | nets


def _finish(out: Path, rows, base, specs, definition, wall, n_run_chunks, figures, say) -> dict:
    pos_m, force_N = base["montecarlo.success_pos_m"], base["montecarlo.success_force_N"]
    param_cols = parameter_columns(specs, base)
    if definition["vary_sensor_seed"]:
        param_cols.append("sensors.seed")
    succ = [success_of(r, pos_m, force_N) for r in rows]
    summary = summarize(
        rows,
        definition,
        pos_m,
        force_N,
        param_cols,
        health=health_config(base),
        absent=_absent_by_design(base),
    )
    steps = definition["runs"] * int(round(base["simulation.duration"] / base["simulation.dt"]))
    summary["timing"] = {
        "this_invocation_wall_s": wall,
        "chunks_run_now": n_run_chunks,
        "note": "wall time of this invocation only (resumed chunks not included)",
    }
    meta = {
        "anic_version": __version__,
        "definition": definition,
        "success_criterion": summary["criterion"]["text"],
        "units": {k: METRICS[k][0] for k in (*ONLINE_KEYS, "diverged", "diverged_at_s")},
        "run_steps": steps,
    }
    _write_tables(out, rows, succ, param_cols, meta)
    atomic_write(out / "summary.json", json.dumps(summary, indent=2, allow_nan=False, default=json_default) + "\n")
    atomic_write(out / "summary.md", summary_markdown(summary))
    for k in summary["empty_metrics"]:
        say(f"montecarlo: {k} is EMPTY in every run ({empty_window_hint(k)}): the summary has no number for it")
    nr = summary["failure_reasons"]["not_regulating"]
    if nr:
        say(
            f"montecarlo: {nr} of {len(rows)} runs did not diverge but do NOT REGULATE (a force error above "
            "simulation.force_err_fraction of the desired force, a free-space error above simulation.position_err_max, "
            "or an implausible voltage; summary.md's failure reasons)"
        )
    short = summary["reference_short_of_wall"]["runs"]
    if short:
        say(
            f"montecarlo: in {short} of {len(rows)} runs the reference stays SHORT OF THE DRAWN WALL (less deep past it than "
            "the wall holds controller.contact_force_on): those runs ask for no contact, and fail when the criterion needs one; "
            "narrow the environment draws or take the reference deeper (runs.parquet: reference_depth_m)"
        )
    bad = summary["status"]["invalid"]
    if bad:
        common = max(summary["invalid_reasons"], key=summary["invalid_reasons"].get)
        say(f"montecarlo: {bad} of {len(rows)} draws are invalid (recorded, not simulated; summary.md lists why); most often: {common}")
    if figures:
        paths = make_figures(out / "figures", rows, succ, param_cols, pos_m, force_N)
        say(f"montecarlo: wrote {len(paths)} figures to {out / 'figures'}")
    return summary


def read_rows(out: str | Path) -> list[dict]:
    """The rows of ``DIR/runs.parquet`` as dicts (column -> value)."""
    return read_parquet(Path(out) / "runs.parquet")
