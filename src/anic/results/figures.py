"""The paper's figure set for one run (Sec. 5.2, Figs. 1-7 / 8-14 / 15-21), with matplotlib.

:func:`make_figures` takes the recorded signals and network weights of one
:func:`anic.engine.simulate` run plus its resolved scenario and writes seven figures:

=====  ====================  =========================================================
 n+0   ``positions``         (a) x, (b) y of the end-effector: desired, observed, actual
 n+1   ``position_errors``   X_r - X_hat (observed) and X_r - X (actual), x and y
 n+2   ``velocity_errors``   dX_r - dX_hat (observed) and dX_r - dX (actual), x and y
 n+3   ``current_errors``    observer current estimation error i - i_hat, joints 1, 2
 n+4   ``force``             (a) F_d, F_e (and F_ref) in x, (b) F_d - F_e; contact shaded
 n+5   ``workspace``         y over x of X_r and X with the wall x = x_e
 n+6   ``weights``           every element of W_o, W1, W2 over time
=====  ====================  =========================================================

plus one figure the paper does not show, ``voltages`` (file ``voltages.png``, no paper number): each
armature voltage u_j(t) applied, with the actuator's ±limit (``actuator.voltage_limit``) or, without
one, the plausibility bound ``simulation.voltage_plausible`` past which a run does not regulate, and
its chatter (the RMS of |u_k − u_(k−1)| after 1 s, the metric ``rms_voltage_step_V``) in the title.
The min/max decimation keeps a chattering voltage's envelope visible.

n is ``first_figure`` (1 for Case 1, 8 for Case 2, 15 for Case 3). Samples after a
divergence are NaN: the time axes end shortly after the divergence (10 % of the time to it more),
a dotted vertical line marks it and the suptitle says when it happened.
Long signals are decimated for plotting by keeping each block's minimum and maximum, so
peaks and chattering envelopes survive. Only the Agg backend is used; every figure is
closed after it is saved.
"""

from __future__ import annotations

import pathlib

import matplotlib

matplotlib.use("Agg", force=False)

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..scenario.schema import variant_name  # noqa: E402
from ..world.robots.base import wall_frame  # noqa: E402

_LETTERS = "abcdefghij"

__all__ = [
    "make_figures",
    "build_figures",
    "FIGURE_NAMES",
    "VOLTAGE_FIGURE",
    "variant_name",
    "divergence_time",
    "decimate",
    "voltage_chatter",
]

#: File-name stems of the seven figures, in the paper's order.
FIGURE_NAMES: tuple[str, ...] = (
    "positions",
    "position_errors",
    "velocity_errors",
    "current_errors",
    "force",
    "workspace",
    "weights",
)

#: File-name stem of the voltage figure (not one of the paper's, so not numbered).
VOLTAGE_FIGURE = "voltages"

#: Maximum number of points drawn per line (min/max decimation above this).
MAX_POINTS = 5000

_C_DES, _C_OBS, _C_ACT, _C_REF = "k", "tab:blue", "tab:red", "tab:green"
_CONTACT_COLOR = "0.85"


# --------------------------------------------------------------------------- helpers


def divergence_time(sig: dict[str, np.ndarray]) -> float | None:
    """Time of the first sample whose joint position is NaN, or None if the run stayed finite."""
    q = np.asarray(sig["q"])
    bad = ~np.isfinite(q.reshape(q.shape[0], -1)).all(axis=1)
    if not bad.any():
        return None
    return float(np.asarray(sig["t"])[int(np.argmax(bad))])


def decimate(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Reduce a line (t, y) to at most about ``max_points`` points, keeping each block's min and max.

    NaNs are kept where a block is all NaN (so a line still ends at a divergence); the
    first and last samples are always kept.
    """
    t = np.asarray(t)
    y = np.asarray(y, dtype=float)
    n = y.shape[0]
    if n <= max_points:
        return t, y
    nb = max(max_points // 2 - 1, 1)
    bs = n // nb
    m = nb * bs
    blk = y[:m].reshape(nb, bs)
    nan = np.isnan(blk)
    lo = np.argmin(np.where(nan, np.inf, blk), axis=1)
    hi = np.argmax(np.where(nan, -np.inf, blk), axis=1)
    start = np.arange(nb) * bs
    extra = [0, n - 1]
    if m < n:  # the remainder after the last full block
        tail = y[m:]
        if np.isfinite(tail).any():
            extra += [m + int(np.nanargmin(tail)), m + int(np.nanargmax(tail))]
    idx = np.concatenate([start + lo, start + hi, extra])
    idx = np.unique(idx)  # sorted, duplicates (flat blocks) removed
    return t[idx], y[idx]


def _stride(n: int, max_points: int = MAX_POINTS) -> np.ndarray:
    """Indices of a simple stride through n samples, last sample included."""
    step = max(1, int(np.ceil(n / max_points)))
    idx = np.arange(0, n, step)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


def _line(ax, t, y, **kw):
    ax.plot(*decimate(t, y), **kw)


def _intervals(mask: np.ndarray, t: np.ndarray) -> list[tuple[float, float]]:
    """[start, end) time intervals where ``mask`` is True (end = next sample's time)."""
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return []
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1)  # exclusive sample index
    dt = float(t[1] - t[0]) if t.shape[0] > 1 else 0.0
    t_end = np.append(t, t[-1] + dt)
    return [(float(t[s]), float(t_end[e])) for s, e in zip(starts, ends)]


def _shade(ax, spans: list[tuple[float, float]], label: str | None = None):
    """Shade time spans over the full height of ``ax`` (one collection, however many spans)."""
    if not spans:
        return
    verts = [[(a, 0.0), (b, 0.0), (b, 1.0), (a, 1.0)] for a, b in spans]
    pc = PolyCollection(
        verts, facecolors=_CONTACT_COLOR, edgecolors="none", alpha=0.6, transform=ax.get_xaxis_transform(), zorder=0, label=label
    )
    ax.add_collection(pc, autolim=False)


def _finish_time_axes(axes, t: np.ndarray, t_div: float | None, xlabel: bool = True):
    t0, t1 = float(t[0]), float(t[-1])
    if t_div is not None:  # a diverged run: the axes end shortly after the divergence, not 50 s later
        t1 = min(t1, t_div + 0.1 * (t_div - t0) + 2 * float(t[1] - t[0] if len(t) > 1 else 0.0))
    for ax in axes:
        ax.set_xlim(t0, t1 if t1 > t0 else t0 + 1.0)
        ax.grid(True, lw=0.4, alpha=0.5)
        if t_div is not None:
            ax.axvline(t_div, color="0.3", ls=":", lw=1.0)
    if xlabel:
        axes[-1].set_xlabel("time (s)")


def _suptitle(fig: Figure, num: int, what: str, case: str, variant: str, t_div: float | None):
    s = f"Fig. {num}: {what} — {case}, {variant}"
    if t_div is not None:
        s += f" (diverged at t = {t_div:.3f} s)"
    fig.suptitle(s, fontsize=11)


def _save(fig: Figure, path: pathlib.Path, dpi: int) -> pathlib.Path:
    try:
        fig.savefig(path, dpi=dpi)
    finally:
        plt.close(fig)
    return path


def _new(nrows: int, *, height: float = 2.6, sharex: bool = True):
    fig, axes = plt.subplots(nrows, 1, figsize=(8.0, 0.9 + height * nrows), sharex=sharex, squeeze=False, layout="constrained")
    return fig, list(axes[:, 0])


# --------------------------------------------------------------------------- figures


def _fig_positions(sig, ctx):
    t = sig["t"]
    names = ctx["axes"]
    fig, axes = _new(len(names))
    for j, (ax, ax_name) in enumerate(zip(axes, names)):
        _line(ax, t, sig["X_r"][:, j], color=_C_DES, lw=1.6, label=f"desired ${ax_name}_r$")
        _line(ax, t, sig["X_hat"][:, j], color=_C_OBS, lw=1.0, ls="--", label=f"observed $\\hat{{{ax_name}}}$")
        _line(ax, t, sig["X"][:, j], color=_C_ACT, lw=0.9, label=f"actual ${ax_name}$")
        ax.set_ylabel(f"{ax_name} ({'rad' if ax_name.startswith('r') else 'm'})")
        ax.set_title(f"({_LETTERS[j]}) position tracking in the {ax_name} direction", fontsize=10)
        ax.legend(loc="upper right", fontsize=8)
    if ctx["x_e"] is not None:
        axes[0].axhline(ctx["x_e"], color="0.5", lw=0.8, ls="-.", label="wall $x_e$")
        axes[0].legend(loc="upper right", fontsize=8)
    _finish_time_axes(axes, t, ctx["t_div"])
    return fig, "end-effector positions"


def _fig_errors(sig, ctx, ref, obs, act, unit, quantity, sym):
    t = sig["t"]
    names = ctx["axes"]
    fig, axes = _new(len(names))
    for j, (ax, ax_name) in enumerate(zip(axes, names)):
        e_obs = sig[ref][:, j] - sig[obs][:, j]
        e_act = sig[ref][:, j] - sig[act][:, j]
        _line(ax, t, e_obs, color=_C_OBS, lw=1.0, ls="--", label=f"observed {sym[0]}")
        _line(ax, t, e_act, color=_C_ACT, lw=0.9, label=f"actual {sym[1]}")
        ax.axhline(0.0, color="0.5", lw=0.5)
        ax.set_ylabel(f"{ax_name} error ({unit.replace('m', 'rad', 1) if ax_name.startswith('r') else unit})")
        ax.set_title(f"({_LETTERS[j]}) {quantity} errors in the {ax_name} direction", fontsize=10)
        ax.legend(loc="best", fontsize=8)
    _finish_time_axes(axes, t, ctx["t_div"])
    return fig, f"{quantity} errors"


def _fig_position_errors(sig, ctx):
    return _fig_errors(sig, ctx, "X_r", "X_hat", "X", "m", "position", ("$X_r - \\hat{X}$", "$X_r - X$"))


def _fig_velocity_errors(sig, ctx):
    return _fig_errors(sig, ctx, "dX_r", "dX_hat", "dX", "m/s", "velocity", ("$\\dot{X}_r - \\dot{\\hat{X}}$", "$\\dot{X}_r - \\dot{X}$"))


def _fig_current_errors(sig, ctx):
    t = sig["t"]
    fig, axes = _new(sig["i"].shape[1])
    for j, ax in enumerate(axes):
        e = sig["i"][:, j] - sig["i_hat"][:, j]
        _line(ax, t, e, color=_C_OBS, lw=0.9, label=f"current estimation error $I_{j + 1} - \\hat{{I}}_{j + 1}$")
        ax.axhline(0.0, color="0.5", lw=0.5)
        ax.set_ylabel(f"joint {j + 1} (A)")
        ax.set_title(f"({_LETTERS[j]}) current estimation error I − Î of joint {j + 1}", fontsize=10)
        ax.legend(loc="upper right", fontsize=8)
    if not ctx["motor_model"]:
        axes[0].text(
            0.01,
            0.97,
            "note: as printed, x̂3 is a lumped acceleration, not a current",
            transform=axes[0].transAxes,
            va="top",
            fontsize=8,
            color="0.3",
        )
    _finish_time_axes(axes, t, ctx["t_div"])
    return fig, "armature current estimation errors"


def _fig_force(sig, ctx):
    t = sig["t"]
    fig, axes = _new(2)
    spans = _intervals(np.nan_to_num(sig["contact"][:, 0]) == 1, t)
    a, b = axes
    _shade(a, spans, label=f"contact ({ctx['axes'][0]})")
    _shade(b, spans)
    _line(a, t, sig["F_d"][:, 0], color=_C_DES, lw=1.6, label="desired $F_d$")
    _line(a, t, sig["F_e"][:, 0], color=_C_ACT, lw=0.9, label="contact force $F_e$")
    _line(a, t, sig["F_ref"][:, 0], color=_C_REF, lw=0.7, ls="--", label="controller $F_{ref}$")
    a.set_ylabel(f"$F$ along {ctx['axes'][0]} (N)")
    a.set_title(f"(a) force on the end-effector in the {ctx['axes'][0]} direction", fontsize=10)
    a.legend(loc="lower right", fontsize=8)
    in_contact = np.nan_to_num(sig["contact"][:, 0]) == 1
    f_err = np.where(in_contact, sig["F_d"][:, 0] - sig["F_e"][:, 0], np.nan)
    _line(b, t, f_err, color=_C_ACT, lw=0.9, label="$F_d - F_e$ (contact mode only)")
    b.axhline(0.0, color="0.5", lw=0.5)
    b.set_ylabel("force error (N)")
    b.set_title(f"(b) force error in the {ctx['axes'][0]} direction, while in contact", fontsize=10)
    b.legend(loc="upper right", fontsize=8)
    _finish_time_axes(axes, t, ctx["t_div"])
    return fig, "contact force"


def voltage_chatter(t: np.ndarray, u: np.ndarray, t_from: float = 1.0) -> np.ndarray:
    """Per joint, the RMS of |u_k − u_(k−1)| over the samples with t >= ``t_from`` [V] (NaN samples,
    after a divergence, left out): the chatter the metric ``rms_voltage_step_V`` reports for all joints."""
    du = np.diff(u, axis=0)[t[1:] >= t_from]
    ok = np.isfinite(du).all(axis=1)
    return np.sqrt(np.mean(du[ok] ** 2, axis=0)) if ok.any() else np.full(u.shape[1], np.nan)


def _fig_voltages(sig, ctx):
    t, u = sig["t"], sig["u"]
    fig, axes = _new(u.shape[1], height=2.2)
    chatter = voltage_chatter(t, u)
    limit, plausible = ctx["voltage_limit"], ctx["voltage_plausible"]
    for j, ax in enumerate(axes):
        _line(ax, t, u[:, j], color=_C_ACT, lw=0.7, label=f"$u_{j + 1}$ applied")
        if limit > 0:
            for sgn in (1, -1):
                ax.axhline(sgn * limit, color="0.3", lw=0.8, ls="--", label=f"actuator limit ±{limit:g} V" if sgn > 0 else None)
        elif plausible > 0:
            for sgn in (1, -1):
                ax.axhline(
                    sgn * plausible,
                    color="0.5",
                    lw=0.8,
                    ls=":",
                    label=f"plausibility bound ±{plausible:g} V (no limit set)" if sgn > 0 else None,
                )
        ax.set_ylabel(f"joint {j + 1} (V)")
        ax.set_title(
            f"({_LETTERS[j % len(_LETTERS)]}) armature voltage of joint {j + 1}: chatter {chatter[j]:.3g} V (RMS step, t ≥ 1 s)",
            fontsize=10,
        )
        # the voltage after the first second sets the scale (what the bounds judge; a start transient of
        # hundreds of volts or a ±1 kV bound would flatten chatter of a volt): the start's peak is written
        later = np.isfinite(u[:, j]) & (t >= 1.0) if t[-1] > 2.0 else np.isfinite(u[:, j])
        if later.any():
            lo, hi = float(u[later, j].min()), float(u[later, j].max())
            pad = 0.08 * max(hi - lo, 1e-6)
            ax.set_ylim(lo - pad, hi + pad)
            early = np.isfinite(u[:, j]) & ~later
            if early.any() and (u[early, j].max() > hi + pad or u[early, j].min() < lo - pad):
                peak = float(np.abs(u[early, j]).max())
                ax.text(
                    0.01, 0.95, f"t < 1 s: peak |u| {peak:.4g} V (off scale)", transform=ax.transAxes, va="top", fontsize=8, color="0.3"
                )
        ax.legend(loc="upper right", fontsize=8)
    _finish_time_axes(axes, t, ctx["t_div"])
    return fig, "armature voltages"


def _fig_workspace(sig, ctx):
    if sig["X"].shape[1] != 2:
        return _fig_workspace_3d(sig, ctx)
    fig, axes = _new(1, height=5.6, sharex=False)
    ax = axes[0]
    n = sig["t"].shape[0]
    idx = _stride(n)
    Xr, X = sig["X_r"][idx] @ ctx["frame"], sig["X"][idx] @ ctx["frame"]  # task coordinates
    ax.plot(Xr[:, 0], Xr[:, 1], color=_C_DES, lw=1.6, label="desired $X_r$")
    ax.plot(X[:, 0], X[:, 1], color=_C_ACT, lw=0.9, label="actual $X$")
    ok = np.isfinite(X).all(axis=1)
    if ok.any():
        x0 = X[np.argmax(ok)]
        ax.plot(*x0, "o", color=_C_ACT, ms=4, label="start")
        if ctx["t_div"] is not None:
            x_last = X[len(ok) - 1 - int(np.argmax(ok[::-1]))]
            ax.plot(*x_last, "x", color=_C_ACT, ms=7, label="last finite sample")
    if ctx["x_e"] is not None and np.array_equal(ctx["wall"], np.eye(2)):
        ax.axvline(ctx["x_e"], color="0.4", lw=1.4, ls="-.", label=f"wall $x_e$ = {ctx['x_e']:g} m")
    elif ctx["x_e"] is not None:
        nv = ctx["wall"][0]
        c = ctx["x_e"] * nv
        tang = np.array([-nv[1], nv[0]])
        lim = np.nanmax(np.abs(np.concatenate([Xr, X]))) if np.isfinite(X).any() else 2.0
        seg = np.stack([c - 2 * lim * tang, c + 2 * lim * tang])
        ax.plot(seg[:, 0], seg[:, 1], color="0.4", lw=1.4, ls="-.", label=f"wall $n \\cdot X = x_e$ = {ctx['x_e']:g} m")
        ax.set_xlim(*ax.get_xlim())
        ax.set_ylim(*ax.get_ylim())
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.legend(loc="best", fontsize=8)
    ax.set_title("position tracking of the end-effector", fontsize=10)
    return fig, "workspace path"


def _axis_names(d: int, framed: bool) -> list[str]:
    """Names of the recorded task axes: x, y(, z), or the wall frame's n, t1, t2 when it is turned;
    a pose task adds the rotation-vector components r<name>."""
    pos = ["n", "t1", "t2"] if framed else ["x", "y", "z"]
    if d == 6:
        return pos + ["r" + a for a in pos]
    return pos[:d] if d <= 3 else [f"axis {k + 1}" for k in range(d)]


def _fig_workspace_3d(sig, ctx):
    """The path of a spatial arm in 3-D, task coordinates, with the wall plane."""
    fig = plt.figure(figsize=(7.0, 6.5), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    idx = _stride(sig["t"].shape[0])
    R = ctx["frame"]
    Xr, X = sig["X_r"][idx][:, :3] @ R[:3, :3], sig["X"][idx][:, :3] @ R[:3, :3]
    ax.plot(*Xr.T, color=_C_DES, lw=1.6, label="desired $X_r$")
    ax.plot(*X.T, color=_C_ACT, lw=0.9, label="actual $X$")
    ok = np.isfinite(X).all(axis=1)
    pts = [Xr[np.isfinite(Xr).all(axis=1)], X[ok]]
    if ok.any():
        ax.plot(*X[np.argmax(ok)], "o", color=_C_ACT, ms=4, label="start")
    if ctx["x_e"] is not None and ok.any():
        nv, u, v = ctx["wall"][0, :3], ctx["wall"][1, :3], ctx["wall"][2, :3]
        P = np.concatenate([Xr[np.isfinite(Xr).all(axis=1)], X[ok]])
        c = P.mean(axis=0)
        c = c - (c @ nv - ctx["x_e"]) * nv
        r = max(float(np.max(np.linalg.norm(P - c, axis=1))), 0.05)
        a, b = np.meshgrid(np.linspace(-r, r, 2), np.linspace(-r, r, 2))
        W = c[None, None, :] + a[..., None] * u + b[..., None] * v
        ax.plot_surface(W[..., 0], W[..., 1], W[..., 2], color="0.6", alpha=0.25)
        pts.append(W.reshape(-1, 3))
        ax.plot([], [], color="0.6", lw=6, alpha=0.4, label=f"wall $n \\cdot X = x_e$ = {ctx['x_e']:g} m")
    P = np.concatenate(pts) if any(len(p) for p in pts) else np.zeros((1, 3))
    mid, half = (P.max(axis=0) + P.min(axis=0)) / 2, max(float(np.max(P.max(axis=0) - P.min(axis=0))) / 2, 1e-3)
    for j, name in enumerate("xyz"):  # equal axes: a metre is as long along x, y and z (a circle looks round)
        getattr(ax, f"set_{name}lim")(mid[j] - half, mid[j] + half)
        getattr(ax, f"set_{name}label")(f"{name} (m)")
    ax.set_box_aspect((1.0, 1.0, 1.0))
    ax.legend(loc="best", fontsize=8)
    ax.set_title("position tracking of the end-effector (task coordinates)", fontsize=10)
    return fig, "workspace path"


#: how the paper's weights are labelled (others: by their name)
_WEIGHT_LABELS = {"W_o": "$\\hat{W}_o$", "W1": "$\\hat{W}_1$", "W2": "$\\hat{W}_2$"}


def _fig_weights(weights, ctx, t_sig):
    keys = [k for k in weights if k != "t"]  # the blocks' own weights (Controller/Observer.weights): none for a baseline
    fig, axes = _new(max(1, len(keys)))
    tw = np.asarray(weights["t"])
    if not keys:
        axes[0].text(
            0.5, 0.5, "this run's controller and observer have no network weights", ha="center", va="center", transform=axes[0].transAxes
        )
    for ax, key in zip(axes, keys):
        lab = _WEIGHT_LABELS.get(key, key)
        w = np.asarray(weights[key], dtype=float)
        w2d = w.reshape(w.shape[0], -1)
        if ctx["t_div"] is not None:  # the engine freezes the states at a divergence: hide the frozen tail
            w2d = np.where((tw > ctx["t_div"])[:, None], np.nan, w2d)
        if w2d.shape[0] > MAX_POINTS:
            idx = _stride(w2d.shape[0])
            tt, w2d = tw[idx], w2d[idx]
        else:
            tt = tw
        ax.plot(tt, w2d, lw=0.5)
        ax.set_ylabel(f"{lab} (-)")
        ax.set_title(f"{key}: {w2d.shape[1]} elements ({' × '.join(map(str, w.shape[1:]))})", fontsize=10)
    _finish_time_axes(axes, t_sig, ctx["t_div"])
    return fig, "weights of the neural networks"


# --------------------------------------------------------------------------- public


def build_figures(sig: dict, weights: dict, cfg: dict, *, case: str = "case1", first_figure: int = 1):
    """The paper's seven figures of one run and the voltage figure, as open matplotlib figures: a list
    of ``(file stem, Figure)`` with stems ``fig{NN}_{name}`` and, last, :data:`VOLTAGE_FIGURE`. :func:`make_figures` saves and closes
    them; the tests read the plotted data back from their artists. The caller closes them."""
    sig = {k: np.asarray(v, dtype=float) for k, v in sig.items()}
    weights = {k: np.asarray(v, dtype=float) for k, v in weights.items()}
    t_div = divergence_time(sig)
    variant = variant_name(cfg)
    x_e = cfg.get("environment.x_e")
    d = sig["X"].shape[1]
    told = cfg.get("controller.normal_nominal", cfg.get("environment.normal")) or []  # the frame the signals are in
    frame = wall_frame(told) if told else np.eye(d)
    framed = not np.array_equal(frame, np.eye(d))
    normal = cfg.get("environment.normal") or []  # the actual wall's
    wall = wall_frame(normal) if normal else np.eye(d)
    ctx = {
        # the task axes as recorded: the wall's frame (n = its normal, t1, t2 along it) if it is turned
        "axes": _axis_names(d, framed),
        "frame": frame,
        "wall": wall,
        "t_div": t_div,
        "x_e": None if x_e is None else float(x_e),
        "motor_model": bool(cfg.get("fixes.observer_motor_model", True)),
        "voltage_limit": float(cfg.get("actuator.voltage_limit", 0.0) or 0.0),  # 0: none
        "voltage_plausible": float(cfg.get("simulation.voltage_plausible", 0.0) or 0.0),
    }
    builders = (
        lambda: _fig_positions(sig, ctx),
        lambda: _fig_position_errors(sig, ctx),
        lambda: _fig_velocity_errors(sig, ctx),
        lambda: _fig_current_errors(sig, ctx),
        lambda: _fig_force(sig, ctx),
        lambda: _fig_workspace(sig, ctx),
        lambda: _fig_weights(weights, ctx, sig["t"]),
    )
    figs = []
    before = set(plt.get_fignums())
    try:
        for k, (name, build) in enumerate(zip(FIGURE_NAMES, builders)):
            num = first_figure + k
            fig, what = build()
            _suptitle(fig, num, what, case, variant, t_div)
            figs.append((f"fig{num:02d}_{name}", fig))
        fig, what = _fig_voltages(sig, ctx)
        fig.suptitle(f"{what} — {case}, {variant}" + (f" (diverged at t = {t_div:.3f} s)" if t_div is not None else ""), fontsize=11)
        figs.append((VOLTAGE_FIGURE, fig))
    except BaseException:
        for n in set(plt.get_fignums()) - before:  # no half-built figure left open
            plt.close(n)
        raise
    return figs


def make_figures(
    sig: dict, weights: dict, cfg: dict, out_dir, *, case: str = "case1", first_figure: int = 1, fmt: str = "png", dpi: int = 110
) -> list[pathlib.Path]:
    """Write the paper's seven figures of one run and ``voltages.{fmt}`` into ``out_dir``; return their paths.

    ``sig`` and ``weights`` are the first two results of :func:`anic.engine.simulate`
    (JAX or NumPy arrays), ``cfg`` the resolved scenario. Files are named
    ``fig{NN}_{name}.{fmt}`` with NN = ``first_figure`` ... ``first_figure + 6`` (the
    paper's figure numbers: Case 1 -> 1-7, Case 2 -> 8-14, Case 3 -> 15-21).
    """
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs = build_figures(sig, weights, cfg, case=case, first_figure=first_figure)
    paths = []
    try:
        for stem, fig in figs:
            paths.append(_save(fig, out / f"{stem}.{fmt}", dpi))
    finally:
        for _, fig in figs:
            plt.close(fig)
    return paths
