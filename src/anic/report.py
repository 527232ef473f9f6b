"""``anic report DIR``: one self-contained HTML page for a run, a comparison, a study or a tuning.

The page holds the headline metrics with their units and bounds, the directory's figures (PNG,
embedded as data URIs), zoomable time series or convergence plots drawn from the recorded data
(Plotly, its JavaScript inlined once per page), the resolved scenario (config.toml or tuned.toml), the
package version and the seed. It makes no network request: no CDN, no fonts, no server; links point
only at files beside it (a comparison's entries' own pages, written with it).

What kind of directory it is, is read from its files: ``comparison.json`` (``anic compare``),
``summary.json`` (``anic montecarlo``), ``tune.json`` (``anic tune``), ``metrics.json`` +
``timeseries.parquet`` (``anic run``). Every metric value in a table also sits in the cell's
``data-value`` attribute, exactly as the directory's JSON holds it (tests/test_report.py reads them in
Chromium and compares).
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
import shlex
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from ._version import __version__
from .errors import ArgumentError
from .metrics import METRICS
from .results.rundir import has_timeseries, load_signals
from .results.tables import fmt
from .scenario.resolve import _flatten, resolve
from .scenario.specs import parse_spec, sample_run
from .studies.montecarlo import read_rows
from .studies.tune import read_history

__all__ = ["KINDS", "kind_of", "write_report"]

KINDS = ("run", "compare", "study", "tuning")
#: the most samples a trace of an interactive plot holds (longer signals are shown every k-th sample, said on the page)
MAX_POINTS = 5_000
#: colours of a figure as the page embeds it (a palette PNG: a quarter of the RGBA file's bytes; the file keeps its own)
PAGE_COLOURS = 64
#: the worst runs of a study listed with their rerun command
WORST = 10

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2rem auto;max-width:72rem;color:#222;padding:0 1rem}
h1{font-size:1.5rem}h2{font-size:1.2rem;margin-top:2rem;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:.5rem 0;display:block;overflow-x:auto;max-width:100%}td,th{padding:.25rem .6rem;border-bottom:1px solid #eee;text-align:left}
td.value{text-align:right;white-space:nowrap;font-variant-numeric:tabular-nums}.bad{color:#b00020;font-weight:600}.good{color:#1b5e20}
figure{margin:1rem 0}figure img{max-width:100%;border:1px solid #eee}figcaption{font-size:.9rem;color:#555}
pre{background:#f6f6f6;padding:.8rem;overflow:auto;font-size:.8rem}code{background:#f3f3f3;padding:0 .2rem}
code.rerun{display:block;white-space:pre-wrap;overflow-wrap:anywhere;font-size:.8rem}
.meta{color:#555}.plot{width:100%;height:420px}.banner{padding:.6rem 1rem;border-radius:4px;margin:1rem 0}
.banner.bad{background:#fdecea}.banner.good{background:#e8f5e9}
"""


# --------------------------------------------------------------------------- what kind of directory


def kind_of(path: str | Path) -> str:
    """``run``, ``compare``, ``study`` or ``tuning``, from the files of ``path``; :class:`ArgumentError` if none."""
    p = Path(path)
    if not p.is_dir():
        raise ArgumentError("DIR", f"{str(p)!r} is not a directory; give a directory written by anic run, compare, montecarlo or tune")
    if (p / "comparison.json").is_file():
        return "compare"
    if (p / "summary.json").is_file():
        return "study"
    if (p / "tune.json").is_file():
        return "tuning"
    if (p / "metrics.json").is_file() and has_timeseries(p):
        return "run"
    raise ArgumentError(
        "DIR",
        f"{str(p)!r} holds none of comparison.json, summary.json, tune.json or metrics.json + timeseries.parquet: "
        "it is not a directory of anic run, compare, montecarlo or tune",
    )


# --------------------------------------------------------------------------- pieces of a page


def _e(x: Any) -> str:
    return html.escape(str(x))


def _num(x: Any) -> str:
    """A value as the JSON holds it, for ``data-value``."""
    return _e(json.dumps(x))


def _cell(key: str, value: Any, unit: str = "") -> str:
    return f'<td class="value" data-key="{_e(key)}" data-value="{_num(value)}">{_e(fmt(value, 4, unit))}</td>'


def _page_png(path: Path) -> bytes:
    """The PNG of ``path`` as a page embeds it: a :data:`PAGE_COLOURS`-colour palette image (line plots on
    white lose nothing visible; the run's own figure file is untouched), or the file itself if that is smaller."""
    from PIL import Image  # the figures' library (matplotlib's dependency): only when a page is drawn

    raw = path.read_bytes()
    try:
        with Image.open(path) as im:
            q = im.convert("RGB").quantize(colors=PAGE_COLOURS, method=Image.Quantize.MEDIANCUT)
        buf = io.BytesIO()
        q.save(buf, "PNG", optimize=True)
    except (OSError, ValueError):
        return raw
    return buf.getvalue() if len(buf.getvalue()) < len(raw) else raw


def _img(path: Path, caption: str | None = None) -> str:
    data = base64.b64encode(_page_png(path)).decode("ascii")
    cap = caption or path.stem.replace("_", " ")
    return f'<figure><img alt="{_e(cap)}" src="data:image/png;base64,{data}"><figcaption>{_e(cap)}</figcaption></figure>'


def _figures(folder: Path, title: str = "Figures") -> str:
    pngs = sorted(folder.glob("*.png")) if folder.is_dir() else []
    if not pngs:
        return ""
    return f"<h2>{_e(title)}</h2>" + "".join(_img(p) for p in pngs)


def _animation(path: Path) -> str:
    """A run's ``animation.gif`` (``anic run --animate``), embedded; an MP4 is linked (it would not fit a page)."""
    gif, mp4 = path / "animation.gif", path / "animation.mp4"
    if gif.is_file():
        data = base64.b64encode(gif.read_bytes()).decode("ascii")
        return f"<h2>Animation</h2><figure><img alt='animation' src='data:image/gif;base64,{data}'><figcaption>animation.gif</figcaption></figure>"
    if mp4.is_file():
        return "<h2>Animation</h2><p><a href='animation.mp4'>animation.mp4</a> (beside this page)</p>"
    return ""


def _pre(title: str, path: Path) -> str:
    if not path.is_file():
        return ""
    return f"<h2>{_e(title)}</h2><details><summary>{_e(path.name)}</summary><pre>{_e(path.read_text())}</pre></details>"


#: the file a comparison's pages share Plotly's JavaScript in (written once, beside comparison.md)
PLOTLY_JS = "plotly.min.js"


class _Plots:
    """Interactive plots of a page (Plotly): the library's JavaScript once, a div and a JSON spec per plot.
    ``js``: True embeds the library (a page that stands alone), a relative path loads it from that file (a
    comparison's pages share one copy, :data:`PLOTLY_JS`)."""

    def __init__(self, js: bool | str = True) -> None:
        self.parts: list[str] = []
        self.js = js

    def add(self, title: str, traces: list[dict], x_title: str, y_title: str, log_y: bool = False, note: str = "") -> None:
        import plotly.graph_objects as go  # the report's library: only when a page is drawn

        fig = go.Figure()
        for t in traces:
            fig.add_trace(go.Scatter(**{"mode": "lines", **t}))
        fig.update_layout(
            title=title,
            xaxis_title=x_title,
            yaxis_title=y_title,
            yaxis_type="log" if log_y else "linear",
            margin=dict(l=60, r=20, t=50, b=50),
            height=420,
            template="plotly_white",
        )
        js = self.js if not self.parts else False
        div = fig.to_html(full_html=False, include_plotlyjs=js, config={"displaylogo": False, "responsive": True})
        self.parts.append(f'<div class="plot-wrap">{div}</div>' + (f'<p class="meta">{_e(note)}</p>' if note else ""))

    def html(self, heading: str = "Interactive plots") -> str:
        if not self.parts:
            return ""
        return f"<h2>{_e(heading)}</h2><p class='meta'>Drag to zoom, double-click to reset; the legend toggles traces.</p>" + "".join(
            self.parts
        )


def _stride(n: int) -> int:
    return max(1, math.ceil(n / MAX_POINTS))


def _page(title: str, meta: list[tuple[str, Any]], body: str) -> str:
    info = " · ".join(f"{_e(k)} <b>{_e(v)}</b>" for k, v in meta if v is not None and v != "")
    return (
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>"
        f"<meta name='viewport' content='width=device-width,initial-scale=1'><title>{_e(title)}</title><style>{_CSS}</style></head>"
        f"<body><h1>{_e(title)}</h1><p class='meta'>{info}</p>{body}"
        f"<p class='meta'>Written by anic {_e(__version__)} (<code>anic report</code>); self-contained: no network requests.</p></body></html>"
    )


def _config(path: Path) -> dict:
    return tomllib.loads(path.read_text()) if path.is_file() else {}


# --------------------------------------------------------------------------- a run

#: the headline metrics of a run page, in this order
RUN_KEYS = (
    "rms_pos_err_free_m",
    "rms_orient_err_free_rad",
    "rms_force_err_contact_N",
    "max_abs_force_err_contact_N",
    "peak_contact_force_N",
    "contact_time_s",
    "rms_vel_obs_err_rad_s",
    "rms_current_obs_err_A",
    "max_abs_voltage_V",
    "rms_voltage_step_V",
    "saturated_fraction",
)


def _bounds(cfg: dict) -> dict[str, float]:
    """The bound a headline metric is held to: the studies' success thresholds, the voltage rule."""
    b: dict[str, float] = {}
    if "montecarlo.success_pos_m" in cfg:
        b["rms_pos_err_free_m"] = cfg["montecarlo.success_pos_m"]
    if "montecarlo.success_force_N" in cfg:
        b["rms_force_err_contact_N"] = cfg["montecarlo.success_force_N"]
    lim = cfg.get("actuator.voltage_limit") or cfg.get("simulation.voltage_plausible")
    if lim:
        b["max_abs_voltage_V"] = lim
    return b


def _metrics_table(m: dict, cfg: dict, keys=RUN_KEYS) -> str:
    bounds = _bounds(cfg)
    rows = []
    for k in keys:
        if k not in m:
            continue
        unit, doc = METRICS.get(k, ("", ""))
        v = m[k]
        b = bounds.get(k)
        verdict = ""
        if b is not None and isinstance(v, int | float) and v == v:
            ok = v <= b * (1 + 1e-12)
            verdict = f"<td class='{'good' if ok else 'bad'}'>{'within' if ok else 'BEYOND'} {_e(fmt(b, 4, unit))}</td>"
        else:
            verdict = "<td></td>"
        rows.append(f"<tr><th>{_e(k)}</th>{_cell(k, v, unit)}{verdict}<td class='meta'>{_e(doc)}</td></tr>")
    return "<table class='metrics'><tr><th>metric</th><th>value</th><th>bound</th><th>what</th></tr>" + "".join(rows) + "</table>"


def _status(m: dict) -> str:
    if m.get("diverged"):
        return f"<div class='banner bad' id='status'>The run DIVERGED at t = {_e(fmt(m.get('diverged_at_s'), 4, 's'))}.</div>"
    if m.get("not_regulating"):
        why = "; ".join(m.get("regulation_problems") or [])
        return f"<div class='banner bad' id='status'>The run did NOT REGULATE: {_e(why)}.</div>"
    return "<div class='banner good' id='status'>The run regulated: no divergence, no regulation problem.</div>"


def _run_traces(path: Path, name: str = "") -> dict[str, list[dict]]:
    """Traces of a run directory's signals (every k-th sample beyond MAX_POINTS): task error, normal force, voltages."""
    z = load_signals(path, ["t", "u", "X_r", "X", "F_e", "F_d"])
    t = z["t"]
    ok = np.flatnonzero(np.isfinite(z["u"]).all(axis=1))
    end = int(ok[-1]) + 2 if len(ok) else 1  # a diverged run: cut at the divergence (its samples after it are NaN)
    t = t[:end]
    k = _stride(len(t))
    sl = slice(0, end, k)
    t = t[sl]
    err = np.linalg.norm(z["X_r"][sl] - z["X"][sl], axis=1)
    F, Fd, u = z["F_e"][sl, 0], z["F_d"][sl, 0], z["u"][sl]
    pre = f"{name}: " if name else ""
    # y as float32 (Plotly writes typed arrays in base64: 5.3 characters a sample, NaN a gap), x as x0 + i dx
    fin = lambda a: np.asarray(a, np.float32)  # noqa: E731
    dx = float(t[1] - t[0]) if len(t) > 1 else 1.0
    tt = dict(x0=float(t[0]) if len(t) else 0.0, dx=dx)
    return {
        "error": [dict(**tt, y=fin(np.maximum(err, 1e-12)), name=f"{pre}|X_r − X|")],
        "force": [dict(**tt, y=fin(F), name=f"{pre}F_e,n")]
        + ([] if name else [dict(**tt, y=fin(Fd), name="F_d,n", line=dict(dash="dash"))]),
        "voltage": [dict(**tt, y=fin(u[:, j]), name=f"{pre}u_{j + 1}") for j in range(u.shape[1])],
        "stride": [dict(k=k)],
    }


def _run_page(path: Path, js: bool | str = True) -> str:
    m = json.loads((path / "metrics.json").read_text())
    cfg = _flatten(_config(path / "config.toml"))
    tr = _run_traces(path)
    k = tr["stride"][0]["k"]
    note = f"every {k}th sample of the time series" if k > 1 else "every sample of the time series"
    plots = _Plots(js)
    plots.add("Task-space position error", tr["error"], "t (s)", "|X_r − X| (m)", log_y=True, note=note)
    plots.add("Contact force along the wall's normal", tr["force"], "t (s)", "F (N)", note=note)
    lim = cfg.get("actuator.voltage_limit") or 0
    plots.add("Armature voltages" + (f" (limit ±{lim:g} V)" if lim else ""), tr["voltage"], "t (s)", "u (V)", note=note)
    body = _status(m) + "<h2>Headline metrics</h2>" + _metrics_table(m, cfg) + plots.html() + _animation(path) + _figures(path / "figures")
    body += _pre("Resolved scenario", path / "config.toml")
    meta = [
        ("run of", m.get("variant")),
        ("scenario", cfg.get("name")),
        ("anic", m.get("anic_version")),
        ("sensor seed", cfg.get("sensors.seed")),
    ]
    return _page(f"anic run: {path.name}", meta, body)


# --------------------------------------------------------------------------- a comparison

COMPARE_KEYS = ("rms_pos_err_free_m", "rms_force_err_contact_N", "max_abs_force_err_contact_N", "max_abs_voltage_V", "rms_voltage_step_V")


def _compare_page(path: Path, js: bool | str = True) -> str:
    res = json.loads((path / "comparison.json").read_text())
    names = list(res)
    cfg = _flatten(_config(path / names[0] / "config.toml")) if names and (path / names[0] / "config.toml").is_file() else {}
    head = "".join(f"<th>{_e(k)} ({_e(METRICS.get(k, ('',))[0])})</th>" for k in COMPARE_KEYS)
    rows = []
    for n in names:
        m = res[n]
        flag = (
            " <span class='bad'>diverged</span>"
            if m.get("diverged")
            else (" <span class='bad'>not regulating</span>" if m.get("not_regulating") else "")
        )
        link = f"<a href='{_e(n)}/report.html'>{_e(n)}</a>" if has_timeseries(path / n) else _e(n)
        rows.append(
            f"<tr><th>{link}{flag}</th>" + "".join(_cell(f"{n}.{k}", m.get(k), METRICS.get(k, ("",))[0]) for k in COMPARE_KEYS) + "</tr>"
        )
    table = f"<table class='metrics'><tr><th>entry</th>{head}</tr>{''.join(rows)}</table>"
    plots = _Plots(js)
    runs = [n for n in names if has_timeseries(path / n)]
    if runs:
        trs = {n: _run_traces(path / n, n) for n in runs}
        k = trs[runs[0]]["stride"][0]["k"]
        note = f"every {k}th sample" if k > 1 else ""
        plots.add("Task-space position error", [t for n in runs for t in trs[n]["error"]], "t (s)", "|X_r − X| (m)", log_y=True, note=note)
        plots.add("Contact force along the wall's normal", [t for n in runs for t in trs[n]["force"]], "t (s)", "F_e,n (N)", note=note)
    body = (
        "<h2>Entries on the same scenario</h2>"
        + table
        + plots.html()
        + _figures(path / "figures", "Overlays")
        + _pre("comparison.md", path / "comparison.md")
    )
    meta = [("entries", len(names)), ("scenario", cfg.get("name")), ("anic", __version__)]
    return _page(f"anic compare: {path.name}", meta, body)


# --------------------------------------------------------------------------- a Monte Carlo study


def rerun_overrides(study_dir: str | Path, run: int) -> dict[str, Any]:
    """The ``--set`` keys that rerun run ``run`` of a study alone on its ``config.toml``: its drawn values
    (the sampler of ``anic montecarlo``, from the study's seed and perturbation set)."""
    return _drawn(Path(study_dir), [run])[0]


def _drawn(p: Path, runs: list[int]) -> list[dict[str, Any]]:
    """The drawn keys of each of ``runs`` of the study in ``p`` (its scenario resolved once)."""
    cfg = resolve(p / "config.toml")
    specs = [parse_spec(s) for s in cfg["montecarlo.perturb"]]
    d = json.loads((p / "summary.json").read_text()).get("definition", {})
    seed, vary = int(d.get("seed", cfg["montecarlo.seed"])), bool(d.get("vary_sensor_seed", False))
    return [sample_run(cfg, specs, seed, int(i), vary)[0] for i in runs]


def _set_args(over: dict[str, Any]) -> str:
    parts = []
    for k, v in over.items():
        val = json.dumps(v) if isinstance(v, list) else repr(v) if isinstance(v, str) else f"{v:.17g}" if isinstance(v, float) else str(v)
        parts.append(f"--set {k}={val.replace(' ', '')}")
    return " ".join(parts)


def _rel(rel: str, name: str) -> str:
    """``name`` in the study's directory, as a path relative to the page's (POSIX separators, shell-quoted if needed)."""
    return shlex.quote(name if rel in ("", ".") else f"{Path(rel).as_posix()}/{name}")


def _study_page(path: Path, rel: str = ".") -> str:
    s = json.loads((path / "summary.json").read_text())
    succ = s["success"]
    lo, hi = succ["wilson95"]
    pos_m, force_N = s["criterion"]["success_pos_m"], s["criterion"]["success_force_N"]
    good = succ["rate"] == succ["rate"] and succ["rate"] >= 0.95
    head = (
        f"<div class='banner {'good' if good else 'bad'}' id='status'>Success {succ['count']} of {s['runs']} runs = "
        f"<span data-key='success.rate' data-value='{_num(succ['rate'])}'>{_e(fmt(100 * succ['rate'], 3))} %</span>, "
        f"Wilson 95 % interval {_e(fmt(100 * lo, 3))}–{_e(fmt(100 * hi, 3))} %.</div>"
        f"<p>{_e(s['criterion']['text'])}</p>"
    )
    st = s["status"]
    head += "<table class='metrics'>" + "".join(f"<tr><th>{_e(k)}</th>{_cell('status.' + k, v)}</tr>" for k, v in st.items())
    head += "".join(f"<tr><th>{_e(k)}</th>{_cell('failure_reasons.' + k, v)}</tr>" for k, v in s["failure_reasons"].items() if k not in st)
    head += "</table>"
    mt = "<table class='metrics'><tr><th>metric</th><th>median</th><th>p95</th><th>max</th><th>n</th></tr>"
    for k in ("rms_pos_err_free_m", "rms_force_err_contact_N", "max_abs_force_err_contact_N", "max_abs_voltage_V", "rms_voltage_step_V"):
        d = s["metrics"].get(k)
        if not d:
            continue
        mt += (
            f"<tr><th>{_e(k)}</th>"
            + "".join(_cell(f"metrics.{k}.{q}", d.get(q), d.get("unit", "")) for q in ("median", "p95", "max", "n"))
            + "</tr>"
        )
    mt += "</table>"
    # the worst runs: failures first, then by the larger of the two errors over their thresholds
    rows = read_rows(path)

    def badness(r):
        if r["status"] == "invalid":
            return (-1.0, 0.0)
        if r["status"] == "diverged":
            return (3.0, 0.0)
        e = [r["rms_pos_err_free_m"] / pos_m, r["rms_force_err_contact_N"] / force_N]
        e = [x if x == x else 2.0 for x in e]  # an empty window fails, as the criterion says
        return (1.0 if max(e) > 1 else 0.0, max(e))

    worst = sorted((r for r in rows if r["status"] != "invalid"), key=badness, reverse=True)[:WORST]
    wt = "<table class='metrics' id='worst'><tr><th>run</th><th>status</th><th>position RMS</th><th>force RMS</th><th>rerun it</th></tr>"
    overrides = _drawn(path, [r["run"] for r in worst]) if worst else []
    for r, over in zip(worst, overrides):
        # relative to the page's directory (``rel``: the study's directory from there), so it holds once the page is sent
        cmd = f"anic run {_rel(rel, 'config.toml')} {_set_args(over)} --out {_rel(rel, 'run_' + str(r['run']))}"
        i = r["run"]
        wt += (
            f"<tr><th>{i}</th><td>{_e(r['status'])}</td>{_cell(f'run{i}.pos', r['rms_pos_err_free_m'], 'm')}"
            f"{_cell(f'run{i}.force', r['rms_force_err_contact_N'], 'N')}<td><code class='rerun'>{_e(cmd)}</code></td></tr>"
        )
    wt += "</table>"
    plots = _Plots()
    ok = [r for r in rows if r["status"] == "ok"]
    for key, thr, unit in (("rms_pos_err_free_m", pos_m, "m"), ("rms_force_err_contact_N", force_N, "N")):
        v = np.sort([r[key] for r in ok if r[key] == r[key]])
        if len(v):
            y = (np.arange(1, len(v) + 1) / len(v)).tolist()
            plots.add(
                f"ECDF of {key}",
                [
                    dict(x=v.tolist(), y=y, name=key, line=dict(shape="hv")),
                    dict(x=[thr, thr], y=[0, 1], name="success threshold", line=dict(dash="dash")),
                ],
                f"{key} ({unit})",
                "share of runs ≤ x",
            )
    body = head + "<h2>Metrics over the runs (status ok)</h2>" + mt + f"<h2>The {len(worst)} worst runs</h2>" + wt
    body += (
        "<p class='meta'>Each command reruns that draw alone (its sampled values as --set keys on the study's config.toml), "
        "run from the directory this page is in (paths relative to it).</p>"
    )
    body += plots.html("ECDFs") + _figures(path / "figures") + _pre("Resolved base scenario", path / "config.toml")
    d = s.get("definition", {})
    meta = [("runs", s["runs"]), ("seed", d.get("seed")), ("anic", s.get("anic_version"))]
    return _page(f"anic montecarlo: {path.name}", meta, body)


# --------------------------------------------------------------------------- a tuning

TUNE_KEYS = (
    "objective",
    "success_rate",
    "rms_pos_err_free_m_p90",
    "rms_force_err_contact_N_p90",
    "max_abs_voltage_V_max",
    "rms_voltage_step_V_p90",
)


def _tuning_page(path: Path) -> str:
    s = json.loads((path / "tune.json").read_text())
    sets = [(w, when) for when in ("train", "heldout") for w in ("before", "after") if s[w].get(when)]
    head = "".join(f"<th>{_e(w)} ({_e(when)})</th>" for w, when in sets)
    rows = ""
    for k in TUNE_KEYS:
        rows += f"<tr><th>{_e(k)}</th>" + "".join(_cell(f"{w}.{when}.{k}", s[w][when].get(k)) for w, when in sets) + "</tr>"
    table = f"<table class='metrics'><tr><th></th>{head}</tr>{rows}</table>"
    best = s["best"]
    over = "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>" for k, v in best["overrides"].items())
    body = f"<h2>Before and after</h2>{table}<p>Best candidate: generation {best['generation']}, candidate {best['candidate']}.</p>" + (
        f"<h2>Tuned keys</h2><table>{over}</table>" if over else "<p class='bad'>No candidate beat the scenario's own gains.</p>"
    )
    plots = _Plots()
    hist = _history(path)
    if hist:
        g = [h["generation"] for h in hist]
        y = [h["objective"] for h in hist]
        base = s["before"]["train"]["objective"]  # the incumbent starts at the scenario's own gains
        run_best = np.minimum(np.minimum.accumulate(np.where(np.isfinite(y), y, np.inf)), base).tolist()
        plots.add(
            "Convergence",
            [
                dict(x=g, y=y, name="candidates", mode="markers"),
                dict(x=g, y=[v if math.isfinite(v) else None for v in run_best], name="best so far"),
                dict(x=[min(g), max(g)], y=[s["before"]["train"]["objective"]] * 2, name="the scenario's gains", line=dict(dash="dash")),
            ],
            "generation",
            "objective",
            log_y=True,
        )
    body += plots.html() + _figures(path, "Figures") + _pre("tuned.toml", path / "tuned.toml") + _pre("report.md", path / "report.md")
    d = s.get("definition", {})
    meta = [
        ("generations", s.get("generations")),
        ("seed", d.get("seed")),
        ("controller", d.get("controller")),
        ("anic", s.get("anic_version")),
    ]
    return _page(f"anic tune: {path.name}", meta, body)


def _history(path: Path) -> list[dict]:
    return read_history(path) if (path / "history.parquet").is_file() else []


# --------------------------------------------------------------------------- the entry point

_PAGES = {"run": _run_page, "compare": _compare_page, "study": _study_page, "tuning": _tuning_page}


def write_report(path: str | Path, out: str | Path | None = None) -> Path:
    """Write the HTML page of the result directory ``path`` (default ``path/report.html``); returns its path.
    A comparison also gets one page per entry (``path/<entry>/report.html``), which its page links to; its
    pages share one copy of Plotly's JavaScript (``path/plotly.min.js``) instead of carrying 4.8 MB each, so
    they open from the comparison's directory as a whole (still no network request)."""
    p = Path(path)
    kind = kind_of(p)
    target = Path(out) if out is not None else p / "report.html"
    if kind == "compare":
        import plotly.offline  # the report's library: only when a page is drawn

        js = p / PLOTLY_JS
        js.write_text(plotly.offline.get_plotlyjs(), encoding="utf-8")
        for n in json.loads((p / "comparison.json").read_text()):
            if has_timeseries(p / n):
                (p / n / "report.html").write_text(_run_page(p / n, js=f"../{PLOTLY_JS}"), encoding="utf-8")
        page = _compare_page(p, js=os.path.relpath(js.resolve(), target.resolve().parent))
    elif kind == "study":
        page = _study_page(p, os.path.relpath(p.resolve(), target.resolve().parent))
    else:
        page = _PAGES[kind](p)
    target.write_text(page, encoding="utf-8")
    return target
