"""Gains by search: CMA-ES over declared scenario keys, robust over Monte Carlo draws (``anic tune``).

A *tuning* is a base scenario (resolved as for ``anic run``), a controller (``controller.kind``),
a search space of D dimensions (``tune.keys``, or the controller's default set :data:`DEFAULT_KEYS`),
an objective (``tune.weights``, ``tune.quantile``), K training draws and M held-out draws of the
scenario's ``montecarlo.perturb`` plants, a population P and a seed (docs/tuning.md).

- **Search space.** Dimension ``KEY=[lo, hi]`` sets the key (every element of a list key) to a value
  in [lo, hi]; ``KEY[j]=[lo, hi]`` element j; ``KEY*=[lo, hi]`` multiplies the scenario's value by a
  factor in [lo, hi]. A bound pair with lo > 0 is searched on a log scale. CMA-ES works in the unit
  box [0, 1]^D (the bounds map to its faces), starting at the scenario's own values.
- **Objective.** Run r scores S_r = sum_k w_k m_k / s_k over the metrics of ``metrics.json`` (the
  scales s_k: :data:`SCALES`, the success thresholds for position and force), plus the derived
  ``voltage_excess`` (``max(0, max|u|/V_lim - 1)`` + the saturated fraction). A diverged run scores
  P_div (2 - t_div/T), an empty window or a failed build P_div. A candidate's objective is the
  ``tune.quantile`` (p90) of its K scores; the draws are the same for every candidate.
- **Draws.** Training draw i (0 <= i < K) is run i of ``anic montecarlo`` with seed ``tune.seed``;
  held-out draw j is run 10^6 + j of the same seed: another stream, never seen while tuning.
- **Evaluation.** The P x K runs of a generation are one call of :func:`anic.studies.batch.simulate`
  of exactly W = P K lanes (the engine of ``anic run``), run (candidate c, draw i) in lane c K + i;
  the base and the result are evaluated in calls of the same width, so there is one compiled shape
  and the same seed gives the same result. Before anything is written, the scenario's own gains are
  built on the K training draws: if every one is invalid the tuning stops there
  (:func:`anic.studies.batch.check_draws`).
- **Resume.** After every generation the whole search state (CMA-ES, history, incumbent) is written
  atomically to ``DIR/state.npz`` (numbers and JSON, no pickle: :func:`store.dump_data`); a rerun with the same ``--out`` and definition goes on from there.
  ``--generations G`` counts generations in all; ``--minutes M`` is the budget of one invocation.

The search space and weights are parsed by :mod:`anic.scenario.specs`, the default space comes from
the controller's registration (:data:`anic.scenario.registry.CONTROLLERS`), report.md and
convergence.png from :mod:`anic.results.tune_report`.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from cmaes import CMA

from .. import cengine
from .._version import __version__
from ..errors import ArgumentError, ConfigError
from ..metrics import empty_window_hint, task_lacks
from ..results.tune_report import HELDOUT_OFFSET, SCALES, convergence_figure, report_markdown
from ..scenario.arm import is_pose, task_dim
from ..scenario.blocks import free_pole
from ..scenario.registry import CONTROLLERS, FORCE_LAWS
from ..scenario.resolve import resolve, to_toml
from ..scenario.schema import PRESETS, SCHEMA
from ..scenario.specs import Dimension, parse_dimension, parse_spec, parse_weights
from .batch import Draw, check_draws, invalid_row, mesh, prepare, simulate
from .montecarlo import success_of
from .progress import Progress
from .single import check_backend
from .store import (
    atomic_write,
    check_dir,
    config_digest,
    dump_data,
    jax_version,
    json_default,
    load_data,
    no_nan,
    read_parquet,
    wilson,
    write_parquet,
)

__all__ = ["HELDOUT_OFFSET", "SCALES", "candidate_overrides", "default_keys", "read_history", "score", "tune"]


# --------------------------------------------------------------------------- search space


def start(d: Dimension, cfg: dict) -> float:
    """The scenario's own setting as a value (or factor 1) of dimension ``d``."""
    if d.factor:
        return 1.0
    v = cfg[d.key]
    if d.key == "baselines.pole":  # 0 means controller.Lambda_free: the baselines' own rule
        v = [float(x) for x in free_pole(cfg)]
    if isinstance(v, list):
        v = v[d.index] if d.index is not None else float(np.mean(v))
    return float(v)


def default_keys(cfg: dict) -> tuple[list[str], list[str]]:
    """(the default dimensions of ``cfg``'s controller, from its registration; the notes on what was left out)."""
    keys, notes = [], []
    entry = CONTROLLERS[cfg["controller.kind"]]
    law = FORCE_LAWS[cfg["controller.force_law"]] if "controller.force_law" in entry.reads else None
    laws_keys = {k for _, e in FORCE_LAWS.items() for k in (*e.fields, *e.reads)}
    for text in entry.tune:
        d = parse_dimension(text)
        v = cfg[d.key]
        if d.factor and all(x == 0 for x in np.atleast_1d(v)):
            notes.append(f"{d.key} is 0 in the scenario (switched off): not tuned")
            continue
        if law is not None and d.key in laws_keys and d.key not in law.reads:
            notes.append(f"{d.key} is not read by the contact law {law.name!r} (controller.force_law): not tuned")
            continue
        keys.append(text)
    return keys, notes


def _dimensions(cfg: dict) -> tuple[list[Dimension], list[str]]:
    texts, notes = (list(cfg["tune.keys"]), []) if cfg["tune.keys"] else default_keys(cfg)
    dims = [parse_dimension(t) for t in texts]
    for d in dims:
        d.elements(cfg)  # an element index beyond the scenario's list
        if not d.factor and not d.lo <= start(d, cfg) <= d.hi:
            notes.append(f"`{d.text}`: the scenario's value {start(d, cfg):g} is outside the bounds; the search starts at the nearer bound")
    return dims, notes


def candidate_overrides(dims: list[Dimension], cfg: dict, u: np.ndarray) -> dict[str, Any]:
    """The scenario keys of the candidate at ``u`` (a point of the unit box)."""
    vals: dict[str, Any] = {}
    for d, ui in zip(dims, u):
        x = d.from_unit(ui)
        cur = vals.get(d.key, cfg[d.key])
        base = cfg[d.key]
        if isinstance(cur, list):
            cur = list(cur)
            for j in range(len(cur)) if d.index is None else [d.index]:
                cur[j] = float(base[j] * x) if d.factor else x
        else:
            cur = float(base * x) if d.factor else x
        vals[d.key] = cur
    return vals


# --------------------------------------------------------------------------- objective


def _voltage_limit(cfg: dict) -> float:
    return cfg["tune.voltage_limit"] or cfg["actuator.voltage_limit"]


def score(row: dict, cfg: dict, weights: dict[str, float], pose: bool) -> float:
    """S_r of one run (module docstring)."""
    P, T = cfg["tune.divergence_penalty"], cfg["simulation.duration"]
    if row["status"] == "invalid":
        return P
    if row["status"] == "diverged":
        t = row["diverged_at_s"]
        return P * (2.0 - (t / T if t == t else 0.0))
    s = 0.0
    for k, w in weights.items():
        if not w or (k == "rms_orient_err_free_rad" and not pose):
            continue
        v = row[k]
        if v != v:
            return P
        sc = SCALES.get(k, 1.0)
        s += w * v / (cfg[sc] if isinstance(sc, str) else sc)
    return float(s)


def voltage_excess(row: dict, cfg: dict) -> float:
    lim = _voltage_limit(cfg)
    if not lim or row["status"] != "ok":
        return math.nan if row["status"] != "ok" else 0.0
    return max(0.0, row["max_abs_voltage_V"] / lim - 1.0) + row["saturated_fraction"]


def aggregate(scores: np.ndarray, q: float) -> float:
    return float(np.quantile(np.asarray(scores, float), q))


def _check_weights_of_task(base: dict, weights: dict[str, float]) -> None:
    """A weighted term the task has not (an orientation error of a position task, t2 of a planar one)
    is refused naming it; the default objective's orientation term is dropped for a position task."""
    default = weights == parse_weights(SCHEMA["tune.weights"].default)
    d = task_dim(base)
    for k, w in weights.items():
        if w and k in task_lacks(d) and not (default and k == "rms_orient_err_free_rad"):
            raise ConfigError(
                "tune.weights",
                f"{k} is not a metric of this task ({d} task coordinates: robot.task_axes), so every run would score "
                f"the penalty; drop the term {k}={w:g}",
            )


def _unmeasured(rows: list[dict], weights: dict[str, float], pose: bool) -> str | None:
    """A weighted metric that is empty (NaN) in every simulated, not diverged row, if any: every such
    row then scores the penalty, and the others score at least it."""
    ok = [r for r in rows if r["status"] == "ok"]
    for k, w in weights.items():
        if w and ok and not (k == "rms_orient_err_free_rad" and not pose) and all(r[k] != r[k] for r in ok):
            return k
    return None


def _check_measures(rows: list[dict], weights: dict[str, float], pose: bool, what: str, penalty: float) -> None:
    """Stop (:class:`ConfigError` on ``tune.weights``, one line) when ``rows`` measure nothing: a
    weighted metric empty in every run, so every run scores the penalty and no candidate can move."""
    k = _unmeasured(rows, weights, pose)
    if k is not None:
        raise ConfigError(
            "tune.weights",
            f"{k} is empty in every run of {what} ({empty_window_hint(k)}): each scores the penalty {penalty:g}, "
            "the tuning would measure nothing; change the scenario or drop the term",
        )


# --------------------------------------------------------------------------- evaluation


class _Evaluator:
    """Builds runs (candidate overrides, draw) and simulates them in calls of exactly W lanes."""

    def __init__(self, base: dict, width: int, devices: int = 1, backend: str = "jax"):
        self.base, self.W, self.D, self.backend = base, width, devices, backend
        self.specs = [parse_spec(s) for s in base["montecarlo.perturb"]]

    def build(self, jobs: list[tuple[dict, int]]) -> list[Draw]:
        b = self.base
        return [prepare(b, self.specs, b["tune.seed"], i, b["montecarlo.vary_sensor_seed"], cand) for cand, i in jobs]

    def simulate(self, built: list[Draw]) -> list[dict]:
        """One row (status, metrics) per built job, in order: the valid ones packed into calls of W lanes
        (split over the D devices, W % D == 0)."""
        idx = [j for j, d in enumerate(built) if d.model is not None]
        rows = [invalid_row(d.reason) for d in built]
        jx = self.backend == "jax"
        out = simulate([built[j].model for j in idx], self.W // self.D, mesh(self.D) if jx else None, key="tune.keys", backend=self.backend)
        for j, r in zip(idx, out):
            assert r is not None  # every lane passed is a model
            rows[j] = r
        for r in rows:
            r["voltage_excess"] = voltage_excess(r, self.base)
        return rows

    def run(self, jobs: list[tuple[dict, int]]) -> list[dict]:
        return self.simulate(self.build(jobs))


# --------------------------------------------------------------------------- the search


def _rows_stats(rows: list[dict], cfg: dict, weights: dict, pose: bool, q: float) -> dict:
    """Objective and summary numbers of a set of runs (one candidate over its draws)."""
    sc = np.array([score(r, cfg, weights, pose) for r in rows])
    ok = [r for r in rows if r["status"] == "ok"]
    succ = sum(success_of(r, cfg["montecarlo.success_pos_m"], cfg["montecarlo.success_force_N"]) for r in rows)
    lo, hi = wilson(succ, len(rows))

    def pct(key, p):
        v = [r[key] for r in ok if r[key] == r[key]]
        return float(np.percentile(v, p)) if v else math.nan

    out = {
        "objective": aggregate(sc, q),
        "runs": len(rows),
        "success": int(succ),
        "success_rate": succ / len(rows) if rows else math.nan,
        "wilson95": [lo, hi],
        "diverged": sum(r["status"] == "diverged" for r in rows),
        "invalid": sum(r["status"] == "invalid" for r in rows),
    }
    for key in (
        "rms_pos_err_free_m",
        "rms_force_err_contact_N",
        "rms_orient_err_free_rad",
        "max_abs_voltage_V",
        "rms_voltage_step_V",
        "voltage_excess",
    ):
        out[f"{key}_p50"], out[f"{key}_p90"], out[f"{key}_max"] = pct(key, 50), pct(key, 90), pct(key, 100)
    return out


def _definition(base: dict, dims: list[Dimension], weights: dict, K: int, M: int, P: int, devices: int, backend: str = "jax") -> dict:
    digest = config_digest(base, "tune.")
    return {
        "backend": backend,
        "anic_version": __version__,
        "controller": base["controller.kind"],
        "keys": [d.text for d in dims],
        "weights": weights,
        "quantile": base["tune.quantile"],
        "draws": K,
        "heldout": M,
        "population": P,
        "sigma": base["tune.sigma"],
        "seed": base["tune.seed"],
        "divergence_penalty": base["tune.divergence_penalty"],
        "voltage_limit": base["tune.voltage_limit"],
        "devices": devices,
        "base_config_sha256": digest,
    }


#: the search state in DIR: numbers and JSON (store.dump_data), never pickle
STATE_FILE = "state.npz"


def read_state(out: str | Path) -> dict:
    """The saved search state of the tuning in ``out`` (the optimiser as its attributes: ``opt`` =
    {"attrs": ..., "rng": ...}); raises ``OSError`` / ``ValueError`` / ``KeyError`` on a missing or bad file."""
    state = load_data(Path(out) / STATE_FILE)
    if not isinstance(state, dict) or not isinstance(state.get("opt"), dict):
        raise ValueError(f"{out}/{STATE_FILE} is not a tuning state")
    return state


def _check_out(out: Path, definition: dict) -> dict | None:
    """Create or check DIR; the saved state if it resumes a tuning with the same definition."""
    if not check_dir(out, definition, "tuning", "tuning", ["controller", "keys", "draws", "population", "seed", "base_config_sha256"]):
        return None
    try:
        state = read_state(out)
        state["opt"] = _load_opt(state["opt"])
    except (OSError, ValueError, KeyError, TypeError, EOFError):
        return None
    return state


def _save_state(out: Path, state: dict) -> None:
    """Write the search state atomically, as numbers and JSON (``state.npz``, :func:`store.dump_data`;
    nothing read back is executable). The CMA-ES object is stored as its attributes (numbers and
    arrays) with its random generator's state, and put back by :func:`_load_opt` bit for bit: a
    resumed search draws exactly what the uninterrupted one would (a test checks it)."""
    opt = state["opt"]
    attrs = {k: v for k, v in opt.__dict__.items() if k != "_rng"}
    saved = {**state, "opt": {"attrs": attrs, "rng": opt._rng.get_state()}}
    atomic_write(out / STATE_FILE, dump_data(saved))


def _load_opt(saved: dict) -> CMA:
    opt = CMA.__new__(CMA)
    opt.__dict__.update(saved["attrs"])
    opt._rng = np.random.RandomState()
    opt._rng.set_state(saved["rng"])
    return opt


def tune(
    source: str | Path | None = "case1",
    overrides: dict | None = None,
    *,
    out: str | Path,
    controller: str | None = None,
    minutes: float | None = None,
    generations: int | None = None,
    population: int | None = None,
    draws: int | None = None,
    heldout: int | None = None,
    seed: int | None = None,
    devices: int = 1,
    figures: bool = True,
    log: Callable[[str], None] | None = None,
    progress: bool | None = None,
    backend: str = "jax",
) -> dict:
    """Tune (or resume tuning) the gains of ``source`` into ``out``; returns the summary (tune.json).

    ``controller`` sets ``controller.kind``; ``population``, ``draws``, ``heldout`` and ``seed`` the
    ``tune.*`` keys of the same names. The search stops after ``generations`` generations in all or
    when ``minutes`` of this invocation are spent, whichever comes first (neither: 10 minutes).
    Writes ``tuned.toml``, ``report.md``, ``convergence.png``, ``history.parquet``, ``tune.json``.
    Raises :class:`anic.ConfigError` on a bad scenario (or training draws that are all invalid),
    :class:`anic.ArgumentError` on a bad argument, :class:`anic.StudyDirError` for an ``out`` that
    holds something else; nothing is written before these checks."""
    say = log or (lambda s: None)
    ov = dict(overrides or {})
    for key, v in (
        ("controller.kind", controller),
        ("tune.population", population),
        ("tune.draws", draws),
        ("tune.heldout", heldout),
        ("tune.seed", seed),
    ):
        if v is not None:
            ov[key] = v
    base = resolve(source, ov)
    if minutes is not None and (isinstance(minutes, bool) or not isinstance(minutes, (int, float)) or not minutes > 0):
        raise ArgumentError("--minutes", f"must be > 0, got {minutes!r}")
    if generations is not None and (isinstance(generations, bool) or not isinstance(generations, int) or generations < 1):
        raise ArgumentError("--generations", f"must be an integer >= 1, got {generations!r}")
    if minutes is None and generations is None:
        minutes = 10.0
    if devices > 1:
        mesh(devices)
    dims, notes = _dimensions(base)
    if not dims:
        raise ConfigError(
            "tune.keys",
            "nothing to tune: the default set is empty for this scenario; name the keys, e.g. tune.keys = ['controller.K_c1*=[0.1, 10]']",
        )
    weights = parse_weights(base["tune.weights"])
    _check_weights_of_task(base, weights)
    pose = is_pose(base)
    P, K, M = base["tune.population"], base["tune.draws"], base["tune.heldout"]
    if not base["montecarlo.perturb"]:
        notes.append("no montecarlo.perturb in the scenario: every draw is the nominal plant (K = 1, no held-out draws)")
        K, M = 1, 0
    for n in notes:
        say(f"tune: note: {n}")
    W = P * K
    if W % devices:
        raise ArgumentError(
            "--devices",
            f"the {W} lanes of a generation (population {P} x {K} draws) do not split over {devices} devices; "
            "choose a population or draws that make P K a multiple of it",
        )
    check_backend(backend)
    if backend == "c":
        cengine.workers()  # a bad $ANIC_C_WORKERS: refused before anything is written
    definition = _definition(base, dims, weights, K, M, P, devices, backend)
    out = Path(out)
    state = _check_out(out, definition)
    ev = _Evaluator(base, W, devices, backend)
    base_jobs: list[tuple[dict, int]] = [({}, i) for i in range(K)] + [({}, HELDOUT_OFFSET + j) for j in range(M)]
    penalty = base["tune.divergence_penalty"]
    stats = lambda rows: _rows_stats(rows, base, weights, pose, base["tune.quantile"])  # noqa: E731
    u0 = np.array([d.to_unit(start(d, base)) for d in dims])
    pad = len(dims) == 1  # the CMA-ES library needs two dimensions: a second one that nothing reads
    t_start = time.perf_counter()
    if state is None:  # the rules for invalid draws and for a scenario that measures nothing, before anything is written
        base_built = ev.build(base_jobs)
        check_draws(
            base_built[:K],
            "training draws of the scenario's own gains",
            lambda m: say(f"tune: {m}"),
            "fix the perturbation set (montecarlo.perturb) so that its draws fit this scenario",
        )
        say(
            f"tune: {base['controller.kind']} on {source}: {len(dims)} dimensions, population {P}, {K} training draws, "
            f"{M} held-out draws, {W} runs of {base['simulation.duration']:g} s per generation"
        )
        t0 = time.perf_counter()
        rows = ev.simulate(base_built)
        _check_measures(rows[:K], weights, pose, "the scenario's own gains on the training draws", penalty)
        _check_measures(rows[K:], weights, pose, "the scenario's own gains on the held-out draws", penalty)
    out.mkdir(parents=True, exist_ok=True)
    if state is None:
        atomic_write(out / "manifest.json", json.dumps({"definition": definition, "jax_version": jax_version()}, indent=2) + "\n")
        state = {
            "generation": 0,
            "history": [],
            "wall_s": 0.0,
            "runs": len(rows),
            "opt": CMA(
                mean=np.append(u0, 0.5) if pad else u0,
                sigma=base["tune.sigma"],
                bounds=np.array([[0.0, 1.0]] * (len(dims) + pad)),
                seed=base["tune.seed"],
                population_size=P,
            ),
            "base_train": rows[:K],
            "base_heldout": rows[K:],
            "best": {
                "generation": 0,
                "candidate": -1,
                "u": u0,
                "overrides": {},
                "rows": rows[:K],
                "objective": stats(rows[:K])["objective"],
            },
        }
        state["wall_s"] += time.perf_counter() - t0
        _save_state(out, state)
        say(f"tune: the scenario's own gains: objective {state['best']['objective']:.4g} (p{100 * base['tune.quantile']:g} over {K} draws)")
    else:
        say(f"tune: resuming {out} after generation {state['generation']} (best objective {state['best']['objective']:.4g})")
    opt = state["opt"]
    budget = minutes * 60.0 if minutes is not None else math.inf
    gen_times: list[float] = []
    bar = Progress(
        total=(generations - state["generation"]) if generations else None,
        desc="tune",
        unit="gen",
        log=say,
        enabled=progress,
        budget_s=budget if generations is None else None,
    )
    try:
        while True:
            if generations is not None and state["generation"] >= generations:
                break
            # one more generation and the held-out evaluation (one call of the same width) must fit
            if gen_times and time.perf_counter() - t_start + 2.0 * float(np.mean(gen_times)) > budget:
                break
            t0 = time.perf_counter()
            g = state["generation"] + 1
            sols = [opt.ask() for _ in range(P)]
            cands = [candidate_overrides(dims, base, x[: len(dims)]) for x in sols]
            rows = ev.run([(c, i) for c in cands for i in range(K)])
            _check_measures(rows, weights, pose, f"generation {g}'s {P} candidates", penalty)
            objs = []
            for c in range(P):
                st = stats(rows[c * K : (c + 1) * K])
                objs.append(st["objective"])
                hist = {
                    "generation": g,
                    "candidate": c,
                    **{f"{k}": v for k, v in st.items() if k != "wilson95"},
                    **{d.text: d.from_unit(x) for d, x in zip(dims, sols[c])},
                }
                state["history"].append(hist)
                if st["objective"] < state["best"]["objective"]:
                    state["best"] = {
                        "generation": g,
                        "candidate": c,
                        "u": np.array(sols[c][: len(dims)]),
                        "overrides": cands[c],
                        "rows": rows[c * K : (c + 1) * K],
                        "objective": st["objective"],
                    }
            opt.tell([(x, f) for x, f in zip(sols, objs)])
            dt_g = time.perf_counter() - t0
            gen_times.append(dt_g)
            state["generation"], state["wall_s"], state["runs"] = g, state["wall_s"] + dt_g, state["runs"] + len(rows)
            _save_state(out, state)
            bar.update(1, f"generation {g}: best {min(objs):.4g}, best so far {state['best']['objective']:.4g}")
    finally:
        bar.close()
    # the result on the training and held-out draws (the training rows are those it was chosen by)
    if state.get("final_for") != (state["generation"], state["best"]["generation"], state["best"]["candidate"]):
        best = state["best"]
        t0 = time.perf_counter()
        held = ev.run([(best["overrides"], HELDOUT_OFFSET + j) for j in range(M)]) if best["overrides"] else state["base_heldout"]
        _check_measures(held, weights, pose, "the best candidate on the held-out draws", penalty)
        state["best_heldout"] = held
        state["final_for"] = (state["generation"], best["generation"], best["candidate"])
        state["wall_s"] += time.perf_counter() - t0
        state["runs"] += len(held) if best["overrides"] else 0
        _save_state(out, state)
    summary = _write_outputs(out, source, ov, base, dims, weights, definition, state, stats, figures)
    say(
        f"tune: objective {summary['before']['train']['objective']:.4g} -> {summary['after']['train']['objective']:.4g} on the training draws; "
        f"held-out success {summary['before']['heldout']['success']}/{M} -> {summary['after']['heldout']['success']}/{M}; wrote {out}/"
    )
    return summary


# --------------------------------------------------------------------------- outputs


def _base_line(source, out: Path) -> str | None:
    if source is None:
        return None
    if str(source) in PRESETS:
        return str(source)
    return os.path.relpath(Path(source).resolve(), out.resolve())


def _write_outputs(
    out: Path, source, ov: dict, base: dict, dims: list[Dimension], weights: dict, definition: dict, state: dict, stats, figures: bool
) -> dict:
    best = state["best"]
    K, M = definition["draws"], definition["heldout"]
    summary = {
        "anic_version": __version__,
        "definition": definition,
        "generations": state["generation"],
        "runs": state["runs"],
        "wall_s": state["wall_s"],
        "best": {"generation": best["generation"], "candidate": best["candidate"], "overrides": best["overrides"]},
        "before": {"train": stats(state["base_train"]), "heldout": stats(state["base_heldout"]) if M else None},
        "after": {"train": stats(best["rows"]), "heldout": stats(state["best_heldout"]) if M else None},
        "criterion": {"success_pos_m": base["montecarlo.success_pos_m"], "success_force_N": base["montecarlo.success_force_N"]},
    }
    # tuned.toml: the scenario (a preset name or a path relative to DIR) plus --set keys plus the tuned keys
    keys = {**ov, "controller.kind": base["controller.kind"], **best["overrides"]}
    head = [
        f"# anic tune ({__version__}): {base['controller.kind']} on {source}, seed {base['tune.seed']}, "
        f"{state['generation']} generations x {definition['population']} candidates x {K} draws.",
        f"# Objective (p{100 * base['tune.quantile']:g} over the training draws): {summary['before']['train']['objective']:.4g} "
        f"(the scenario's gains) -> {summary['after']['train']['objective']:.4g}. Report: report.md.",
        "# Run it: anic run tuned.toml (montecarlo, compare and tune take it too).",
    ]
    if not best["overrides"]:
        head.append("# No candidate beat the scenario's own gains: this file holds them unchanged.")
    b = _base_line(source, out)  # None: a scenario given as keys only, written out whole
    body = f'base = "{b}"\n\n' + to_toml(keys, comments=False) if b else to_toml({**base, **keys}, comments=False)
    atomic_write(out / "tuned.toml", "\n".join(head) + "\n" + body)
    # history.parquet: one row per candidate
    hist = state["history"]
    cols = {k: [h.get(k, math.nan) for h in hist] for k in hist[0]} if hist else {"generation": [], "objective": []}
    types = {
        "generation": pa.int64(),
        "candidate": pa.int64(),
        "runs": pa.int64(),
        "success": pa.int64(),
        "diverged": pa.int64(),
        "invalid": pa.int64(),
    }
    write_parquet(out / "history.parquet", cols, types, {"anic_version": __version__, "definition": definition})
    atomic_write(out / "tune.json", json.dumps(no_nan(summary), indent=2, allow_nan=False, default=json_default) + "\n")
    atomic_write(out / "report.md", report_markdown(summary, dims, base))
    if figures:
        fig = convergence_figure(hist, summary["before"]["train"]["objective"], definition)
        fig.savefig(out / "convergence.png", dpi=100)
    return summary


def read_history(out: str | Path) -> list[dict]:
    """The rows of ``DIR/history.parquet`` (one per candidate) as dicts."""
    return read_parquet(Path(out) / "history.parquet")
