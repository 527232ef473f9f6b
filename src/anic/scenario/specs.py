"""The scenario's mini-languages, on one parser of ``KEY[j] OP REST``: Monte Carlo perturbations
(``montecarlo.perturb``, docs/montecarlo.md), tuning dimensions (``tune.keys``) and objective
weights (``tune.weights``, docs/tuning.md), and the per-run draws of a study.

Perturbations (:func:`parse_spec`)::

    KEY*=DIST    relative error: value * (1 + sample)
    KEY+=DIST    additive offset: value + sample
    KEY=DIST     set: sample
    DIST         uniform(lo, hi) | normal(mean, std) | normal(mean, std, lo, hi)

``normal(mean, std, lo, hi)`` is truncated exactly to [lo, hi] (the distribution rejection
sampling gives, drawn here by the inverse CDF: no clipping, no mass piled up at lo or hi).

Tuning dimensions (:func:`parse_dimension`)::

    KEY=[lo, hi]     the value (every element of a list key)
    KEY*=[lo, hi]    a factor on the scenario's value (lo > 0)

searched on a log scale when lo > 0. In both, a list-valued key (one value per joint) takes every
element (an independent draw each) and ``KEY[j]`` element j only (0-based); several entries on one
key apply in order.

Run i draws its j-th spec from ``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i, j)))``
(:func:`sample_run`), so its parameters depend on (seed, i, j) only: the same whatever the
chunking, the order of the runs or the other specs.
"""

from __future__ import annotations

import difflib
import math
import re
import statistics
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..metrics import ONLINE_KEYS, RENAMED
from .schema import SCHEMA, unknown

__all__ = [
    "OBJECTIVE_METRICS",
    "Dimension",
    "Spec",
    "Target",
    "parameter_columns",
    "parse_dimension",
    "parse_spec",
    "parse_target",
    "parse_weights",
    "perturbable",
    "sample_run",
]

#: Keys that fix the number of samples (a static size of the compiled loop): never perturbed or tuned.
_STATIC_SIZE_KEYS = ("simulation.duration", "simulation.dt")

_TARGET_RE = re.compile(r"^\s*(?P<key>[A-Za-z_][A-Za-z0-9_.]*)\s*(?:\[\s*(?P<idx>[^\]]*)\])?\s*(?P<op>\*=|\+=|=)\s*(?P<rest>.*?)\s*$")
_DIST_RE = re.compile(r"^(?P<dist>[A-Za-z_]\w*)\s*\((?P<args>[^()]*)\)$")
_BOUNDS_RE = re.compile(r"^\[\s*(?P<lo>[^,\]]+),\s*(?P<hi>[^,\]]+)\]$")
_DISTS = {"uniform": (2,), "normal": (2, 4)}
_SYNTAX = "expected KEY*=DIST, KEY+=DIST or KEY=DIST with DIST uniform(lo, hi), normal(mean, std) or normal(mean, std, lo, hi)"
_DIM_SYNTAX = "expected KEY=[lo, hi], KEY[j]=[lo, hi] or KEY*=[lo, hi] (a factor on the scenario's value)"

#: Metrics a tuning objective may weigh: those accumulated in the loop, and voltage_excess.
OBJECTIVE_METRICS = (*ONLINE_KEYS, "voltage_excess")


# --------------------------------------------------------------------------- the common part


def perturbable(key: str) -> str | None:
    """None if ``key`` may be perturbed or tuned, else why not (float or float-list scenario keys only)."""
    if key not in SCHEMA:
        return unknown(key).problem  # the scenario's own message (a near miss, or a renamed key)
    f, d = SCHEMA[key], SCHEMA[key].default
    if key.startswith("montecarlo."):
        return "the montecarlo.* keys define the study, they cannot be perturbed"
    if key in _STATIC_SIZE_KEYS:
        return "sets the number of samples, which all runs of a study share; it cannot be perturbed"
    if isinstance(d, bool) or isinstance(d, int) or isinstance(d, str) or (isinstance(d, list) and f.items != "number"):
        return f"only number and number-list keys can be perturbed, this one holds {type(d).__name__} values"
    return None


@dataclass(frozen=True)
class Target:
    """The ``KEY[idx] OP`` part of an entry and the ``REST`` after the operator."""

    text: str
    key: str
    index: int | None
    op: str
    rest: str


def parse_target(text: Any, ops: tuple[str, ...], syntax: str) -> Target:
    """Parse ``KEY[idx] OP REST`` with OP one of ``ops``; check that KEY is a perturbable key and idx an
    element of it. Raises :class:`ConfigError` whose key is the whole entry."""
    if not isinstance(text, str):
        raise ConfigError(repr(text), f"an entry must be a string; {syntax}")
    m = _TARGET_RE.match(text)
    if not m or m["op"] not in ops:
        raise ConfigError(text, syntax)
    key = m["key"]
    why = perturbable(key)
    if why:
        raise ConfigError(text, f"`{key}`: {why}")
    index = None
    if m["idx"] is not None:
        raw = m["idx"].strip()
        default = SCHEMA[key].default
        if not isinstance(default, list):
            raise ConfigError(text, f"`{key}` holds one number, it has no elements to index")
        sized_by_arm = SCHEMA[key].per_joint or not default  # its length is the arm's, checked against the scenario
        if not raw.isdigit() or (int(raw) >= len(default) and not sized_by_arm):
            raise ConfigError(text, f"element index must be an integer in 0..{len(default) - 1} (0-based), got {raw!r}")
        index = int(raw)
    return Target(text.strip(), key, index, m["op"], m["rest"])


def _number(text: str, raw: str, what: str) -> float:
    try:
        x = float(raw)
    except ValueError:
        raise ConfigError(text, f"{what} must be numbers, got {raw.strip()!r}") from None
    if not math.isfinite(x):
        raise ConfigError(text, f"{what} must be finite, got {raw.strip()!r}")
    return x


def _elements(key: str, index: int | None, base: Mapping[str, Any], text: str) -> list[int | None]:
    """The elements of ``base[key]`` an entry changes (None: the key holds one number)."""
    v = base[key]
    if not isinstance(v, list):
        return [None]
    if index is not None and index >= len(v):
        raise ConfigError(text, f"element index {index} is out of range: the scenario's `{key}` has {len(v)} elements (0-based)")
    return list(range(len(v))) if index is None else [index]


# --------------------------------------------------------------------------- perturbations


@dataclass(frozen=True)
class Spec:
    """One parsed perturbation ``KEY[idx] OP DIST(args)``."""

    text: str
    key: str
    index: int | None
    op: str  # "*=", "+=" or "="
    dist: str  # "uniform" or "normal"
    args: tuple[float, ...]

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n independent samples of the distribution."""
        if self.dist == "uniform":
            return rng.uniform(self.args[0], self.args[1], size=n)
        mean, std = self.args[:2]
        if len(self.args) == 2:
            return rng.normal(mean, std, size=n)
        lo, hi = self.args[2:]
        nd = statistics.NormalDist(mean, std)
        a, b = nd.cdf(lo), nd.cdf(hi)
        u = rng.uniform(a, b, size=n)
        tiny = 1e-300
        return np.array([min(max(nd.inv_cdf(min(max(p, tiny), 1.0 - 1e-16)), lo), hi) for p in u])

    def apply(self, value: float, sample: float) -> float:
        if self.op == "*=":
            return float(value * (1.0 + sample))
        if self.op == "+=":
            return float(value + sample)
        return float(sample)


def parse_spec(text: Any) -> Spec:
    """Parse one perturbation; raises :class:`ConfigError` naming the spec."""
    t = parse_target(text, ("*=", "+=", "="), _SYNTAX)
    m = _DIST_RE.match(t.rest)
    if not m:
        raise ConfigError(text, _SYNTAX)
    dist = m["dist"]
    if dist not in _DISTS:
        raise ConfigError(text, f"unknown distribution {dist!r}; expected uniform(lo, hi), normal(mean, std) or normal(mean, std, lo, hi)")
    parts = [p.strip() for p in m["args"].split(",")] if m["args"].strip() else []
    if len(parts) not in _DISTS[dist]:
        want = "2 arguments (lo, hi)" if dist == "uniform" else "2 arguments (mean, std) or 4 (mean, std, lo, hi)"
        raise ConfigError(text, f"{dist} takes {want}, got {len(parts)}")
    args = [_number(text, p, f"{dist} arguments") for p in parts]
    if dist == "uniform" and not args[0] < args[1]:
        raise ConfigError(text, f"uniform(lo, hi) needs lo < hi, got lo = {args[0]:g}, hi = {args[1]:g}")
    if dist == "normal":
        if not args[1] > 0:
            raise ConfigError(text, f"normal(mean, std) needs std > 0, got {args[1]:g}")
        if len(args) == 4:
            lo, hi = args[2:]
            if not lo < hi:
                raise ConfigError(text, f"normal(mean, std, lo, hi) needs lo < hi, got lo = {lo:g}, hi = {hi:g}")
            nd = statistics.NormalDist(args[0], args[1])
            mass = nd.cdf(hi) - nd.cdf(lo)
            if not mass > 1e-9:
                raise ConfigError(
                    text, f"[{lo:g}, {hi:g}] holds {mass:.2g} of normal({args[0]:g}, {args[1]:g}); move the bounds nearer the mean"
                )
    return Spec(t.text, t.key, t.index, t.op, dist, tuple(args))


def _columns(spec: Spec, base: Mapping[str, Any]) -> list[tuple[str, int | None]]:
    """(column name, element index or None) of the values a spec changes."""
    return [(spec.key if e is None else f"{spec.key}[{e}]", e) for e in _elements(spec.key, spec.index, base, spec.text)]


def parameter_columns(specs: list[Spec], base: Mapping[str, Any]) -> list[str]:
    """Names of the sampled-parameter columns, in order of first appearance."""
    out: list[str] = []
    for s in specs:
        for name, _ in _columns(s, base):
            if name not in out:
                out.append(name)
    return out


def _rng(seed: int, *key: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


def sample_run(base: Mapping[str, Any], specs: list[Spec], seed: int, i: int, vary_sensor_seed: bool = False) -> tuple[dict, dict]:
    """Overrides of run i and its sampled parameter values ``{column: value}``; they depend on
    (seed, i) and the specs only. Spec j of run i draws from ``SeedSequence(seed, spawn_key=(i, j))``."""
    values: dict[str, Any] = {}
    for j, s in enumerate(specs):
        rng = _rng(seed, i, j)
        cur = values.get(s.key, base[s.key])
        cols = _columns(s, base)
        draws = s.draw(rng, len(cols))
        if isinstance(cur, list):
            cur = list(cur)
            for (_, e), d in zip(cols, draws):
                assert e is not None  # a list key's columns are its elements
                cur[e] = s.apply(cur[e], float(d))
        else:
            cur = s.apply(cur, float(draws[0]))
        values[s.key] = cur
    params = {}
    for s in specs:
        for name, e in _columns(s, base):
            params[name] = float(values[s.key] if e is None else values[s.key][e])
    overrides = dict(values)
    if vary_sensor_seed:
        overrides["sensors.seed"] = int(_rng(seed, i).integers(0, 2**31 - 1))
        params["sensors.seed"] = float(overrides["sensors.seed"])
    return overrides, params


# --------------------------------------------------------------------------- tuning dimensions and weights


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

    def elements(self, base: Mapping[str, Any]) -> list[int | None]:
        """The elements of the scenario's value this dimension sets (None: a single number)."""
        return _elements(self.key, self.index, base, self.text)


def parse_dimension(text: Any) -> Dimension:
    """Parse one ``tune.keys`` entry; raises :class:`ConfigError` naming it."""
    t = parse_target(text, ("*=", "="), _DIM_SYNTAX)
    if t.key.startswith("tune."):
        raise ConfigError(text, f"`{t.key}`: the tune.* keys define the search, they cannot be tuned")
    m = _BOUNDS_RE.match(t.rest)
    if not m:
        raise ConfigError(text, _DIM_SYNTAX)
    lo, hi = (_number(text, m[k], "bounds") for k in ("lo", "hi"))
    if not lo < hi:
        raise ConfigError(text, f"bounds must be finite with lo < hi, got [{lo:g}, {hi:g}]")
    factor = t.op == "*="
    if factor and lo <= 0:
        raise ConfigError(text, f"a factor's bounds must be > 0 (searched on a log scale), got [{lo:g}, {hi:g}]")
    return Dimension(t.text, t.key, t.index, factor, lo, hi)


def parse_weights(terms: Iterable[str]) -> dict[str, float]:
    """``METRIC=WEIGHT`` strings -> {metric: weight}; raises :class:`ConfigError` naming ``tune.weights``."""
    out: dict[str, float] = {}
    for t in terms:
        name, sep, w = str(t).partition("=")
        name = name.strip()
        if not sep or name not in OBJECTIVE_METRICS:
            hint = [RENAMED[name]] if name in RENAMED else difflib.get_close_matches(name, OBJECTIVE_METRICS, n=1)
            raise ConfigError(
                "tune.weights",
                f"bad term {t!r}: expected METRIC=WEIGHT with METRIC one of metrics.json's"
                + (f" (did you mean {hint[0]!r}?)" if hint else f" ({', '.join(OBJECTIVE_METRICS)})"),
            )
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
