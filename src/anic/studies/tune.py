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
- **Evaluation.** The P x K runs of a generation are one call of
  :func:`anic.engine.simulate_metrics_batch` of exactly W = P K lanes (the engine of ``anic run``),
  run (candidate c, draw i) in lane c K + i; the base and the result are evaluated in calls of the
  same width, so there is one compiled shape and the same seed gives the same result.
- **Resume.** After every generation the whole search state (CMA-ES, history, incumbent) is written
  atomically to ``DIR/state.pkl``; a rerun with the same ``--out`` and definition goes on from there.
  ``--generations G`` counts generations in all; ``--minutes M`` is the budget of one invocation.
"""

from __future__ import annotations

import json
import math
import pickle
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from .. import __version__
from ..metrics import ONLINE_KEYS
from ..scenario.config import PRESETS, SCHEMA, ConfigError, resolve, to_toml
from .perturb import parse_spec, perturbable, sample_run

__all__ = ["Dimension", "parse_dimension", "parse_weights", "default_keys", "tune", "DEFAULT_KEYS", "SCALES", "HELDOUT_OFFSET"]

#: Held-out draw j is Monte Carlo run HELDOUT_OFFSET + j (training draws are runs 0..K-1).
HELDOUT_OFFSET = 10**6

_ANIC_CONTROLLER = ["controller.K_c1*=[0.1, 10]", "controller.K_c2*=[0.1, 10]", "controller.Lambda_free*=[0.2, 5]",
                    "controller.Lambda_contact*=[0.2, 5]", "controller.rho_c1*=[0.1, 10]", "controller.rho_c2*=[0.1, 10]",
                    "controller.layer_gain1*=[0.1, 10]", "controller.layer_gain2*=[0.1, 10]", "controller.k_W1*=[0.1, 10]",
                    "controller.k_W2*=[0.1, 10]", "controller.force_integral*=[0.1, 10]", "controller.tau_velocity*=[0.2, 5]"]
_NAO = ["observer.gains*=[0.3, 3]", "observer.k_W*=[0.1, 10]"]
_BASELINE = ["baselines.pole=[2, 60]", "baselines.force_pole=[3, 60]", "baselines.current_bandwidth=[50, 2000]",
             "baselines.hgo_pole=[15, 400]"]

#: The search space when ``tune.keys`` is empty, per ``controller.kind``. Factor dimensions on a key
#: whose scenario value is 0 (a term switched off) are left out: a factor cannot switch it on.
DEFAULT_KEYS: dict[str, list[str]] = {
    "anic": _ANIC_CONTROLLER + _NAO,
    "anic_hgo": _ANIC_CONTROLLER + ["baselines.hgo_pole=[15, 400]"],
    "impedance_ct": _BASELINE,
    "hybrid_pi": _BASELINE + ["baselines.lambda_ref=[0.2, 20]"],
}

#: Scale s_k of each objective term (a metric divided by it is dimensionless): the success
#: thresholds of ``anic montecarlo`` for position and force, 0.01 rad for orientation, 1 unit else.
SCALES = {"rms_pos_err_free_m": "montecarlo.success_pos_m", "rms_force_err_contact_N": "montecarlo.success_force_N",
          "rms_orient_err_free_rad": 0.01}
#: Metrics an objective may weigh: those accumulated in the loop, and voltage_excess.
OBJECTIVE_METRICS = (*ONLINE_KEYS, "voltage_excess")

_DIM_RE = re.compile(r"^\s*(?P<key>[A-Za-z_][A-Za-z0-9_.]*)\s*(?:\[\s*(?P<idx>[^\]]*)\])?\s*(?P<op>\*=|=)"
                     r"\s*\[\s*(?P<lo>[^,\]]+),\s*(?P<hi>[^,\]]+)\]\s*$")
_DIM_SYNTAX = "expected KEY=[lo, hi], KEY[j]=[lo, hi] or KEY*=[lo, hi] (a factor on the scenario's value)"


# --------------------------------------------------------------------------- search space


@dataclass(frozen=True)
class Dimension:
    """One search dimension: ``KEY[idx] OP [lo, hi]`` (``factor``: OP is ``*=``)."""

    text: str
    key: str
    index: int | None
    factor: bool
    lo: float
    hi: float

    @property
    def log(self) -> bool:
        return self.lo > 0

    def from_unit(self, u: float) -> float:
        """The value (or factor) at u in [0, 1]."""
        u = min(max(float(u), 0.0), 1.0)
        if self.log:
            return float(math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo))))
        return float(self.lo + u * (self.hi - self.lo))

    def to_unit(self, x: float) -> float:
        """The position of value (or factor) x in [0, 1] (clipped to the bounds)."""
        x = min(max(float(x), self.lo), self.hi)
        if self.log:
            return (math.log(x) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))
        return (x - self.lo) / (self.hi - self.lo)

    def start(self, cfg: dict) -> float:
        """The scenario's own setting as a value (or factor 1) of this dimension."""
        if self.factor:
            return 1.0
        v = cfg[self.key]
        if self.key == "baselines.pole":  # 0 means controller.Lambda_free: the baselines' own rule
            from ..control.baselines import free_pole

            v = [float(x) for x in free_pole(cfg)]
        if isinstance(v, list):
            v = v[self.index] if self.index is not None else float(np.mean(v))
        return float(v)


def parse_dimension(text: str) -> Dimension:
    """Parse one ``tune.keys`` entry; raises :class:`ConfigError` naming it."""
    if not isinstance(text, str):
        raise ConfigError(repr(text), f"a tune key must be a string; {_DIM_SYNTAX}")
    m = _DIM_RE.match(text)
    if not m:
        raise ConfigError(text, _DIM_SYNTAX)
    key = m["key"]
    why = perturbable(key)
    if why is None and key.startswith("tune."):
        why = "the tune.* keys define the search, they cannot be tuned"
    if why:
        raise ConfigError(text, f"`{key}`: {why}")
    index = None
    if m["idx"] is not None:
        raw = m["idx"].strip()
        if not isinstance(SCHEMA[key].default, list) or not raw.isdigit():
            raise ConfigError(text, f"`{key}[{raw}]`: an element index needs a list key and an integer >= 0")
        index = int(raw)
    try:
        lo, hi = float(m["lo"]), float(m["hi"])
    except ValueError:
        raise ConfigError(text, f"bounds must be numbers, got [{m['lo'].strip()}, {m['hi'].strip()}]") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ConfigError(text, f"bounds must be finite with lo < hi, got [{lo:g}, {hi:g}]")
    factor = m["op"] == "*="
    if factor and lo <= 0:
        raise ConfigError(text, f"a factor's bounds must be > 0 (searched on a log scale), got [{lo:g}, {hi:g}]")
    return Dimension(text.strip(), key, index, factor, lo, hi)


def parse_weights(terms: Iterable[str]) -> dict[str, float]:
    """``METRIC=WEIGHT`` strings -> {metric: weight}; raises :class:`ConfigError`."""
    out: dict[str, float] = {}
    for t in terms:
        name, sep, w = str(t).partition("=")
        name = name.strip()
        if not sep or name not in OBJECTIVE_METRICS:
            import difflib

            hint = difflib.get_close_matches(name, OBJECTIVE_METRICS, n=1)
            raise ConfigError("tune.weights", f"bad term {t!r}: expected METRIC=WEIGHT with METRIC one of metrics.json's"
                                              + (f" (did you mean {hint[0]!r}?)" if hint else f" ({', '.join(OBJECTIVE_METRICS)})"))
        try:
            wv = float(w)
        except ValueError:
            raise ConfigError("tune.weights", f"bad term {t!r}: the weight must be a number") from None
        if not (wv >= 0 and math.isfinite(wv)):
            raise ConfigError("tune.weights", f"bad term {t!r}: the weight must be >= 0")
        out[name] = wv
    if not any(out.values()):
        raise ConfigError("tune.weights", "needs at least one term with a weight > 0, e.g. rms_pos_err_free_m=1")
    return out


def default_keys(cfg: dict) -> tuple[list[str], list[str]]:
    """(the default dimensions of ``cfg``'s controller, the notes on what was left out)."""
    keys, notes = [], []
    for text in DEFAULT_KEYS[cfg["controller.kind"]]:
        d = parse_dimension(text)
        v = cfg[d.key]
        if d.factor and all(x == 0 for x in np.atleast_1d(v)):
            notes.append(f"{d.key} is 0 in the scenario (switched off): not tuned")
            continue
        keys.append(text)
    return keys, notes


def _dimensions(cfg: dict) -> tuple[list[Dimension], list[str]]:
    texts, notes = (list(cfg["tune.keys"]), []) if cfg["tune.keys"] else default_keys(cfg)
    dims = [parse_dimension(t) for t in texts]
    for d in dims:
        v = cfg[d.key]
        if d.index is not None and d.index >= len(v):
            raise ConfigError(d.text, f"element index {d.index} is out of range: the scenario's `{d.key}` has {len(v)} elements (0-based)")
        if not d.factor and not d.lo <= d.start(cfg) <= d.hi:
            notes.append(f"`{d.text}`: the scenario's value {d.start(cfg):g} is outside the bounds; the search starts at the nearer bound")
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
            for j in (range(len(cur)) if d.index is None else [d.index]):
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


# --------------------------------------------------------------------------- evaluation


class _Evaluator:
    """Builds and simulates runs (candidate overrides, draw) in calls of exactly W lanes."""

    def __init__(self, base: dict, width: int, devices: int = 1):
        self.base, self.W, self.D = base, width, devices
        self.specs = [parse_spec(s) for s in base["montecarlo.perturb"]]

    def _model(self, cand: dict, draw: int):
        from .montecarlo import _force_flags, _limit_problem
        from ..scenario.build import build

        base = {**self.base, **cand}
        over = sample_run(base, self.specs, base["tune.seed"], draw, base["montecarlo.vary_sensor_seed"])[0] if self.specs else {}
        try:
            cfg = resolve(None, {**base, **over})
        except ConfigError as e:
            return None, str(e)
        why = _limit_problem(cfg, over)
        if why:
            return None, why
        try:
            m = build(cfg)
        except ConfigError as e:
            return None, str(e)
        return _force_flags(m, set(over)), ""

    def run(self, jobs: list[tuple[dict, int]]) -> list[dict]:
        """One row (status, metrics) per job, in order."""
        from .montecarlo import _mesh, _structure, invalid_row, result_row, simulate_lanes

        built = [self._model(c, i) for c, i in jobs]
        idx = [j for j, (m, _) in enumerate(built) if m is not None]
        rows = [invalid_row(err) for _, err in built]
        if idx:
            filler = built[idx[0]][0]
            ref, mesh = _structure(filler), _mesh(self.D)
            if any(_structure(built[j][0]) != ref for j in idx):
                raise ConfigError(self.base["controller.kind"], "a candidate changes the compiled structure of the loop (a tuned key "
                                                               "switches a term on or off); bound it away from 0 or leave it out of tune.keys")
            for s in range(0, len(idx), self.W):  # calls of exactly W lanes, split over the D devices (W % D == 0)
                part = idx[s:s + self.W]
                out = simulate_lanes([built[j][0] for j in part] + [filler] * (self.W - len(part)), mesh)
                for pos, j in enumerate(part):
                    rows[j] = result_row(out, pos)
        for r in rows:
            r["voltage_excess"] = voltage_excess(r, self.base)
        return rows


# --------------------------------------------------------------------------- the search


def _rows_stats(rows: list[dict], cfg: dict, weights: dict, pose: bool, q: float) -> dict:
    """Objective and summary numbers of a set of runs (one candidate over its draws)."""
    from .montecarlo import _wilson, success_of

    sc = np.array([score(r, cfg, weights, pose) for r in rows])
    ok = [r for r in rows if r["status"] == "ok"]
    succ = sum(success_of(r, cfg["montecarlo.success_pos_m"], cfg["montecarlo.success_force_N"]) for r in rows)
    lo, hi = _wilson(succ, len(rows))

    def pct(key, p):
        v = [r[key] for r in ok if r[key] == r[key]]
        return float(np.percentile(v, p)) if v else math.nan

    out = {"objective": aggregate(sc, q), "runs": len(rows), "success": int(succ), "success_rate": succ / len(rows) if rows else math.nan,
           "wilson95": [lo, hi], "diverged": sum(r["status"] == "diverged" for r in rows),
           "invalid": sum(r["status"] == "invalid" for r in rows)}
    for key in ("rms_pos_err_free_m", "rms_force_err_contact_N", "rms_orient_err_free_rad", "max_abs_voltage_V", "rms_voltage_step_V", "voltage_excess"):
        out[f"{key}_p50"], out[f"{key}_p90"], out[f"{key}_max"] = pct(key, 50), pct(key, 90), pct(key, 100)
    return out


def _definition(base: dict, dims: list[Dimension], weights: dict, K: int, M: int, P: int, devices: int) -> dict:
    from .montecarlo import config_digest

    digest = config_digest(base, "tune.")
    return {"anic_version": __version__, "controller": base["controller.kind"], "keys": [d.text for d in dims],
            "weights": weights, "quantile": base["tune.quantile"], "draws": K, "heldout": M, "population": P,
            "sigma": base["tune.sigma"], "seed": base["tune.seed"], "divergence_penalty": base["tune.divergence_penalty"],
            "voltage_limit": base["tune.voltage_limit"], "devices": devices, "base_config_sha256": digest}


def _check_out(out: Path, definition: dict) -> dict | None:
    """Create or check DIR; the saved state if it resumes a tuning with the same definition."""
    from .montecarlo import check_dir

    if not check_dir(out, definition, "tuning", "tuning", ["controller", "keys", "draws", "population", "seed", "base_config_sha256"]):
        return None
    try:
        with open(out / "state.pkl", "rb") as f:
            state = pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError):
        return None
    state["opt"] = _load_opt(state["opt"])
    return state


def _save_state(out: Path, state: dict) -> None:
    """Write the search state atomically. The CMA-ES library's own pickling drops its random generator
    (it makes a fresh, unseeded one on loading) and re-symmetrises the covariance (a last-bit change),
    so the object's attributes are stored as they are, with the generator's state, and put back by
    :func:`_load_opt`: a resumed search draws exactly what the uninterrupted one would (a test checks it)."""
    from .montecarlo import _atomic_write

    opt = state["opt"]
    attrs = {k: v for k, v in opt.__dict__.items() if k != "_rng"}
    saved = {**state, "opt": {"class": type(opt), "attrs": attrs, "rng": opt._rng.get_state()}}
    _atomic_write(out / "state.pkl", pickle.dumps(saved))


def _load_opt(saved: dict):
    opt = saved["class"].__new__(saved["class"])
    opt.__dict__.update(saved["attrs"])
    opt._rng = np.random.RandomState()
    opt._rng.set_state(saved["rng"])
    return opt


def tune(source: str | Path | None = "case1", overrides: dict | None = None, *, out: str | Path,
         controller: str | None = None, minutes: float | None = None, generations: int | None = None,
         population: int | None = None, draws: int | None = None, heldout: int | None = None, seed: int | None = None,
         devices: int = 1, figures: bool = True, log: Callable[[str], None] | None = None, progress: bool | None = None) -> dict:
    """Tune (or resume tuning) the gains of ``source`` into ``out``; returns the summary (tune.json).

    ``controller`` sets ``controller.kind``; ``population``, ``draws``, ``heldout`` and ``seed`` the
    ``tune.*`` keys of the same names. The search stops after ``generations`` generations in all or
    when ``minutes`` of this invocation are spent, whichever comes first (neither: 10 minutes).
    Writes ``tuned.toml``, ``report.md``, ``convergence.png``, ``history.parquet``, ``tune.json``.
    Raises :class:`ConfigError` on bad input."""
    from cmaes import CMA

    from ..scenario.config import is_pose
    from .montecarlo import _atomic_write, _jax_version, _mesh
    from .progress import Progress

    say = log or (lambda s: None)
    ov = dict(overrides or {})
    for key, v in (("controller.kind", controller), ("tune.population", population), ("tune.draws", draws),
                   ("tune.heldout", heldout), ("tune.seed", seed)):
        if v is not None:
            ov[key] = v
    base = resolve(source, ov)
    if minutes is not None and (isinstance(minutes, bool) or not isinstance(minutes, (int, float)) or not minutes > 0):
        raise ConfigError("--minutes", f"must be > 0, got {minutes!r}")
    if generations is not None and (isinstance(generations, bool) or not isinstance(generations, int) or generations < 1):
        raise ConfigError("--generations", f"must be an integer >= 1, got {generations!r}")
    if minutes is None and generations is None:
        minutes = 10.0
    if devices > 1:
        _mesh(devices)
    dims, notes = _dimensions(base)
    if not dims:
        raise ConfigError("tune.keys", "nothing to tune: the default set is empty for this scenario; name the keys, e.g. tune.keys = ['controller.K_c1*=[0.1, 10]']")
    weights = parse_weights(base["tune.weights"])
    pose = is_pose(base)
    P, K, M = base["tune.population"], base["tune.draws"], base["tune.heldout"]
    if not base["montecarlo.perturb"]:
        notes.append("no montecarlo.perturb in the scenario: every draw is the nominal plant (K = 1, no held-out draws)")
        K, M = 1, 0
    for n in notes:
        say(f"tune: note: {n}")
    W = P * K
    if W % devices:
        raise ConfigError("--devices", f"the {W} lanes of a generation (population {P} x {K} draws) do not split over {devices} devices; "
                                       "choose a population or draws that make P K a multiple of it")
    definition = _definition(base, dims, weights, K, M, P, devices)
    out = Path(out)
    state = _check_out(out, definition)
    out.mkdir(parents=True, exist_ok=True)
    if state is None:
        _atomic_write(out / "manifest.json", json.dumps({"definition": definition, "jax_version": _jax_version()}, indent=2) + "\n")
    ev = _Evaluator(base, W, devices)
    stats = lambda rows: _rows_stats(rows, base, weights, pose, base["tune.quantile"])  # noqa: E731
    u0 = np.array([d.to_unit(d.start(base)) for d in dims])
    pad = len(dims) == 1  # the CMA-ES library needs two dimensions: a second one that nothing reads
    t_start = time.perf_counter()
    if state is None:
        say(f"tune: {base['controller.kind']} on {source}: {len(dims)} dimensions, population {P}, {K} training draws, "
            f"{M} held-out draws, {W} runs of {base['simulation.duration']:g} s per generation")
        t0 = time.perf_counter()
        rows = ev.run([({}, i) for i in range(K)] + [({}, HELDOUT_OFFSET + j) for j in range(M)])
        state = {"generation": 0, "history": [], "wall_s": 0.0, "runs": len(rows),
                 "opt": CMA(mean=np.append(u0, 0.5) if pad else u0, sigma=base["tune.sigma"],
                            bounds=np.array([[0.0, 1.0]] * (len(dims) + pad)), seed=base["tune.seed"], population_size=P),
                 "base_train": rows[:K], "base_heldout": rows[K:],
                 "best": {"generation": 0, "candidate": -1, "u": u0, "overrides": {}, "rows": rows[:K], "objective": stats(rows[:K])["objective"]}}
        state["wall_s"] += time.perf_counter() - t0
        _save_state(out, state)
        say(f"tune: the scenario's own gains: objective {state['best']['objective']:.4g} (p{100 * base['tune.quantile']:g} over {K} draws)")
    else:
        say(f"tune: resuming {out} after generation {state['generation']} (best objective {state['best']['objective']:.4g})")
    opt = state["opt"]
    budget = minutes * 60.0 if minutes is not None else math.inf
    gen_times: list[float] = []
    bar = Progress(total=(generations - state["generation"]) if generations else None, desc="tune", unit="gen", log=say,
                   enabled=progress, budget_s=budget if generations is None else None)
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
            cands = [candidate_overrides(dims, base, x[:len(dims)]) for x in sols]
            rows = ev.run([(c, i) for c in cands for i in range(K)])
            objs = []
            for c in range(P):
                st = stats(rows[c * K:(c + 1) * K])
                objs.append(st["objective"])
                hist = {"generation": g, "candidate": c, **{f"{k}": v for k, v in st.items() if k != "wilson95"},
                        **{d.text: d.from_unit(x) for d, x in zip(dims, sols[c])}}
                state["history"].append(hist)
                if st["objective"] < state["best"]["objective"]:
                    state["best"] = {"generation": g, "candidate": c, "u": np.array(sols[c][:len(dims)]), "overrides": cands[c],
                                     "rows": rows[c * K:(c + 1) * K], "objective": st["objective"]}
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
        state["best_heldout"] = held
        state["final_for"] = (state["generation"], best["generation"], best["candidate"])
        state["wall_s"] += time.perf_counter() - t0
        state["runs"] += len(held) if best["overrides"] else 0
        _save_state(out, state)
    summary = _write_outputs(out, source, ov, base, dims, weights, definition, state, stats, figures)
    say(f"tune: objective {summary['before']['train']['objective']:.4g} -> {summary['after']['train']['objective']:.4g} on the training draws; "
        f"held-out success {summary['before']['heldout']['success']}/{M} -> {summary['after']['heldout']['success']}/{M}; wrote {out}/")
    return summary


# --------------------------------------------------------------------------- outputs


def _base_line(source, out: Path) -> str | None:
    if source is None:
        return None
    if str(source) in PRESETS:
        return str(source)
    import os

    return os.path.relpath(Path(source).resolve(), out.resolve())


def _fmt(x, unit: str = "") -> str:
    if x is None or (isinstance(x, float) and x != x):
        return "–"
    if isinstance(x, float):
        s = f"{x:.3g}" if (x == 0 or 1e-3 <= abs(x) < 1e4) else f"{x:.2e}"
        return f"{s} {unit}".strip()
    return str(x)


def _value_text(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
    return f"{v:.4g}"


def _write_outputs(out: Path, source, ov: dict, base: dict, dims: list[Dimension], weights: dict, definition: dict,
                   state: dict, stats, figures: bool) -> dict:
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    from .montecarlo import _atomic_write, _json_default

    best = state["best"]
    K, M = definition["draws"], definition["heldout"]
    summary = {
        "anic_version": __version__, "definition": definition, "generations": state["generation"], "runs": state["runs"],
        "wall_s": state["wall_s"], "best": {"generation": best["generation"], "candidate": best["candidate"], "overrides": best["overrides"]},
        "before": {"train": stats(state["base_train"]), "heldout": stats(state["base_heldout"]) if M else None},
        "after": {"train": stats(best["rows"]), "heldout": stats(state["best_heldout"]) if M else None},
        "criterion": {"success_pos_m": base["montecarlo.success_pos_m"], "success_force_N": base["montecarlo.success_force_N"]},
    }
    # tuned.toml: the scenario (a preset name or a path relative to DIR) plus --set keys plus the tuned keys
    keys = {**ov, "controller.kind": base["controller.kind"], **best["overrides"]}
    head = [f"# anic tune ({__version__}): {base['controller.kind']} on {source}, seed {base['tune.seed']}, "
            f"{state['generation']} generations x {definition['population']} candidates x {K} draws.",
            f"# Objective (p{100 * base['tune.quantile']:g} over the training draws): {summary['before']['train']['objective']:.4g} "
            f"(the scenario's gains) -> {summary['after']['train']['objective']:.4g}. Report: report.md.",
            "# Run it: anic run tuned.toml (montecarlo, compare and tune take it too)."]
    if not best["overrides"]:
        head.append("# No candidate beat the scenario's own gains: this file holds them unchanged.")
    b = _base_line(source, out)  # None: a scenario given as keys only, written out whole
    body = f'base = "{b}"\n\n' + to_toml(keys, comments=False) if b else to_toml({**base, **keys}, comments=False)
    _atomic_write(out / "tuned.toml", "\n".join(head) + "\n" + body)
    # history.parquet: one row per candidate
    hist = state["history"]
    if hist:
        cols = {k: [h.get(k, math.nan) for h in hist] for k in hist[0]}
        types = {"generation": pa.int64(), "candidate": pa.int64(), "runs": pa.int64(), "success": pa.int64(),
                 "diverged": pa.int64(), "invalid": pa.int64()}
        table = pa.table({k: pa.array(v, type=types.get(k, pa.float64())) for k, v in cols.items()})
    else:
        table = pa.table({"generation": pa.array([], pa.int64()), "objective": pa.array([], pa.float64())})
    table = table.replace_schema_metadata({"anic": json.dumps({"anic_version": __version__, "definition": definition})})
    buf = io.BytesIO()
    pq.write_table(table, buf)
    _atomic_write(out / "history.parquet", buf.getvalue())
    _atomic_write(out / "tune.json", json.dumps(_no_nan(summary), indent=2, allow_nan=False, default=_json_default) + "\n")
    _atomic_write(out / "report.md", report_markdown(summary, dims, base))
    if figures:
        fig = convergence_figure(hist, summary["before"]["train"]["objective"], definition)
        fig.savefig(out / "convergence.png", dpi=100)
    return summary


def _no_nan(x):
    """NaN (an empty metric window) as JSON null."""
    if isinstance(x, dict):
        return {k: _no_nan(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_no_nan(v) for v in x]
    if isinstance(x, (float, np.floating)) and x != x:
        return None
    return x


def report_markdown(s: dict, dims: list[Dimension], base: dict) -> str:
    from ..scenario.config import is_pose

    d = s["definition"]
    crit = s["criterion"]
    q = f"p{100 * d['quantile']:g}"
    rows = [("objective (" + q + " of the run scores)", "objective", ""), ("success", None, ""),
            ("diverged", "diverged", ""), ("position RMS, p50 / p90", "rms_pos_err_free_m", "m"),
            ("force RMS, p50 / p90", "rms_force_err_contact_N", "N"), ("max abs(u), p50 / p90", "max_abs_voltage_V", "V"),
            ("chatter (RMS voltage step), p50 / p90", "rms_voltage_step_V", "V")]
    if any(x == x for x in (s["before"]["train"]["rms_orient_err_free_rad_p50"], s["after"]["train"]["rms_orient_err_free_rad_p50"])):
        rows.insert(5, ("orientation RMS, p50 / p90", "rms_orient_err_free_rad", "rad"))
    sets = [("before", "train"), ("after", "train")] + ([("before", "heldout"), ("after", "heldout")] if d["heldout"] else [])

    def cell(st, key, unit):
        if st is None:
            return "–"
        if key is None:
            lo, hi = st["wilson95"]
            return f"{st['success']}/{st['runs']} ({100 * st['success_rate']:.0f} %, 95 % CI {100 * lo:.0f}–{100 * hi:.0f} %)"
        if key in ("objective", "diverged"):
            return _fmt(float(st[key])) if key == "objective" else str(st[key])
        return f"{_fmt(st[key + '_p50'], unit)} / {_fmt(st[key + '_p90'], unit)}"

    head = "| | " + " | ".join(f"{w} ({'training' if t == 'train' else 'held-out'}, {d['draws'] if t == 'train' else d['heldout']} draws)"
                               for w, t in sets) + " |"
    lines = [f"# anic tune: {d['controller']} ({s['generations']} generations, {s['runs']} runs, {s['wall_s'] / 60:.1f} min)", "",
             f"anic {s['anic_version']}; seed {d['seed']}; population {d['population']}; {d['draws']} training draws "
             f"(Monte Carlo runs 0..{d['draws'] - 1}), {d['heldout']} held-out draws (runs {HELDOUT_OFFSET}.., never seen while tuning). "
             f"Objective: the {q} over the draws of the run score "
             + " + ".join(f"{w:g} · {k}" + (f" / {base[SCALES[k]] if isinstance(SCALES.get(k), str) else SCALES[k]:g}" if k in SCALES else "")
                          for k, w in d["weights"].items() if w and (k != "rms_orient_err_free_rad" or is_pose(base)))
             + f"; a diverged run scores {d['divergence_penalty']:g}·(2 − t_div/T). Success: not diverged, position RMS ≤ "
               f"{crit['success_pos_m']:g} m and force RMS ≤ {crit['success_force_N']:g} N (Wilson 95 % intervals).", "",
             head, "|---|" + "---:|" * len(sets)]
    for label, key, unit in rows:
        lines.append(f"| {label} | " + " | ".join(cell(s[w][t], key, unit) for w, t in sets) + " |")
    best = s["best"]
    lines += ["", "## Tuned keys", ""]
    if not best["overrides"]:
        lines.append("No candidate beat the scenario's own gains on the training draws: tuned.toml holds them unchanged.")
    else:
        lines += [f"Best candidate: generation {best['generation']}, candidate {best['candidate']}.", "",
                  "| key | scenario | tuned | search range |", "|---|---|---|---|"]
        for key, v in best["overrides"].items():
            rng = ", ".join(f"`{dm.text}`" for dm in dims if dm.key == key)
            lines.append(f"| `{key}` | {_value_text(base[key])} | {_value_text(v)} | {rng} |")
    after_h, before_h = s["after"]["heldout"], s["before"]["heldout"]
    if after_h is not None and after_h["success"] < before_h["success"]:
        lines += ["", f"**Negative finding:** the tuned gains succeed on fewer held-out draws ({after_h['success']}) than the scenario's "
                      f"({before_h['success']}): they fit the {d['draws']} training draws, not the perturbation set."]
    lines += ["", "Files: tuned.toml (run it with `anic run tuned.toml`), history.parquet (every candidate), convergence.png, tune.json."]
    return "\n".join(lines) + "\n"


def convergence_figure(hist: list[dict], base_objective: float, definition: dict):
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.5, 3.8))
    ax = fig.add_subplot()
    if hist:
        g = np.array([h["generation"] for h in hist])
        f = np.array([h["objective"] for h in hist])
        gens = np.unique(g)
        ax.scatter(g, f, s=6, color="0.6", label="candidates")
        ax.plot(gens, [np.median(f[g == k]) for k in gens], color="tab:blue", lw=1, label="generation median")
        best = np.minimum.accumulate(np.minimum([f[g == k].min() for k in gens], base_objective))
        ax.step(gens, best, where="post", color="tab:green", lw=2, label="best so far")
    ax.axhline(base_objective, color="k", ls="--", lw=1, label="the scenario's gains")
    ax.set_yscale("log")
    ax.set_xlabel("generation")
    ax.set_ylabel(f"objective (p{100 * definition['quantile']:g} over {definition['draws']} draws)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(f"anic tune: {definition['controller']}, population {definition['population']}", fontsize=9)
    fig.tight_layout()
    return fig


def read_history(out: str | Path) -> list[dict]:
    """The rows of ``DIR/history.parquet`` (one per candidate) as dicts."""
    import pyarrow.parquet as pq

    return pq.read_table(Path(out) / "history.parquet").to_pylist()
