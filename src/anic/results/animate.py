"""Animation of a run: the arm, the wall, the reference path and the contact force.

:func:`animate` writes a GIF (with Pillow, as matplotlib's ``PillowWriter`` does) or an MP4
(matplotlib's ``FFMpegWriter``, ``ffmpeg`` on PATH) of a finished run; ``anic run SCENARIO --animate
[PATH]`` calls it. One frame shows

* the arm as the polyline of its joint origins, base to end effector (the paper's two-link arm in
  the plane; a URDF chain in space, or in the plane of its two task axes);
* the wall: the line (2-D) or a translucent square patch (3-D) n·X = x_e, n = ``environment.normal``
  (the first task axis when empty), the contact side n·X > x_e shaded in 2-D;
* the reference path X_r as a faint curve with a marker at the current time, and the end
  effector's path so far;
* the contact force F_e (on the environment, along n) as an arrow from the end effector, at a fixed
  scale (``force_scale`` m/N, printed in the label with the force's value);
* below, F_e and F_d along n against time, drawn up to the current time.

Everything is drawn in the base frame: the task signals, recorded in the wall's frame when
``environment.normal`` is set, are rotated back (X_base = Rᵀ X, R = :func:`anic.world.robots.base.wall_frame`).

Frames are sampled evenly in simulated time: ``round(fps * duration_s)`` of them (at most
``max_frames``), ``duration_s`` defaulting to the simulated span, so a short run plays in real time
and a long one faster (a 50 s run at 20 fps and 200 frames: 10 s, 5x; the label shows the factor).
Per frame only the artists' data change (:meth:`Scene.draw`); for a GIF only they are drawn again,
over the static background rendered once (:meth:`Scene.render`, ~10 ms a frame).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib import animation as mpl_animation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..scenario.build import build
from ..world.robots.base import Wrapper, wall_frame
from ..world.robots.chain import Chain
from ..world.robots.planar2 import Planar2

#: file suffixes :func:`animate` writes
SUFFIXES = (".gif", ".mp4")


def ffmpeg_available() -> bool:
    """Whether matplotlib finds ``ffmpeg`` (``rcParams["animation.ffmpeg_path"]``) for MP4 output."""
    return mpl_animation.writers.is_available("ffmpeg")


def check_path(path: str | os.PathLike) -> Path:
    """``path`` as a :class:`Path` if :func:`animate` can write it, else a one-line ``ValueError``:
    a suffix other than .gif / .mp4, or .mp4 without ffmpeg."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in SUFFIXES:
        raise ValueError(
            f"{str(p)!r}: an animation is a .gif or an .mp4 file, not {repr(p.suffix) if p.suffix else 'a name without a suffix'}"
        )
    if suffix == ".mp4" and not ffmpeg_available():
        raise ValueError(f"{str(p)!r}: writing .mp4 needs ffmpeg on PATH, which is not found; use a .gif path")
    return p


# --------------------------------------------------------------------------- the arm's geometry


def base_arm(robot):
    """The arm under the :class:`~anic.world.robots.base.Wrapper` models (Framed, Armature, PoseTask:
    their kinematics are the wrapped arm's, Framed's rotated into the wall's frame)."""
    while isinstance(robot, Wrapper):
        robot = robot.robot
    return robot


def _chain_points_one(chain, q):
    Rs, ps = chain.frames(q)  # world rotations and origins of the joint frames
    ee = ps[-1] + Rs[-1] @ jnp.asarray(chain.p_ee)
    return jnp.concatenate([jnp.zeros((1, 3), ps.dtype), ps, ee[None]], axis=0)


_chain_points = jax.jit(jax.vmap(_chain_points_one, in_axes=(None, 0)))


def arm_points(robot, q) -> np.ndarray:
    """The arm's polyline in base task coordinates: (T, P, d) for joint positions ``q`` (T, n)
    ((P, d) for one (n,)). The paper's two-link arm: base, elbow l1 (cos q1, sin q1), tip P(q).
    A chain: the root, the joint origins, the end-effector origin, in its ``task_axes``
    components. Another model: its tip fk(q) only (P = 1)."""
    arm = base_arm(robot)
    q = np.asarray(q, dtype=np.float64)
    one = q.ndim == 1
    q = np.atleast_2d(q)
    if isinstance(arm, Planar2):
        l1, l2 = float(arm.l1), float(arm.l2)
        elbow = l1 * np.stack([np.cos(q[:, 0]), np.sin(q[:, 0])], axis=-1)
        tip = elbow + l2 * np.stack([np.cos(q[:, 0] + q[:, 1]), np.sin(q[:, 0] + q[:, 1])], axis=-1)
        pts = np.stack([np.zeros_like(elbow), elbow, tip], axis=1)
    elif isinstance(arm, Chain):
        pts = np.asarray(_chain_points(arm, jnp.asarray(q)))[..., list(arm.task_axes)]
    else:
        pts = np.asarray(jax.vmap(arm.fk)(jnp.asarray(q)))[:, None, :]
    return pts[0] if one else pts


def _axis_names(robot, d: int) -> list[str]:
    arm = base_arm(robot)
    if isinstance(arm, Chain):
        return ["xyz"[a] for a in arm.task_axes]
    return ["x", "y", "z"][:d] if d <= 3 else [f"X{k + 1}" for k in range(d)]


def wall_geometry(cfg: Mapping[str, Any], d: int) -> tuple[np.ndarray, np.ndarray, float]:
    """(R, W, x_e): the frame the signals are recorded in (the told wall's, ``controller.normal_nominal``;
    d x d, identity when empty), the actual wall's frame W (``environment.normal``, first row its unit
    normal n) and its offset: the wall is n·X = x_e in base task coordinates."""

    def of(normal) -> np.ndarray:
        return np.asarray(wall_frame(normal) if len(normal) else np.eye(d), dtype=np.float64)

    told = cfg.get("controller.normal_nominal", cfg["environment.normal"])  # (a scenario saved before 0.7)
    return of(told), of(cfg["environment.normal"]), float(cfg["environment.x_e"])


def frame_indices(t: np.ndarray, fps: float, duration_s: float | None, max_frames: int) -> np.ndarray:
    """Sample indices of the frames, evenly spaced in time: ``round(fps * duration_s)`` of them
    (``duration_s`` default: the simulated span), at least 1, at most ``max_frames`` and len(t)."""
    t = np.asarray(t)
    span = float(t[-1] - t[0] + (t[1] - t[0] if len(t) > 1 else 0.0))
    dur = span if duration_s is None else float(duration_s)
    n = int(min(max_frames, len(t), max(1, round(dur * fps))))
    return np.round(np.linspace(0, len(t) - 1, n)).astype(int)


def _nice_scale(target: float) -> float:
    """The largest of 1, 2, 5 x 10^k not above ``target`` (> 0)."""
    k = np.floor(np.log10(target))
    for m in (5.0, 2.0, 1.0):
        if m * 10**k <= target:
            return float(m * 10**k)
    return float(10**k)


def _scale_label(s: float) -> str:
    return f"{s * 100:g} cm/N" if s >= 1e-3 else f"{s * 1000:g} mm/N"


# --------------------------------------------------------------------------- the scene


class Scene:
    """The figure of an animation and its per-frame update (:meth:`draw`).

    ``signals``: a run's recorded signals (``t``, ``q``, ``X``, ``X_r``, ``F_e``, ``F_d``, task
    signals in the wall's frame); ``cfg``: its resolved scenario; ``robot``: the arm
    (``anic.build(cfg).plant.robot`` when None). Attributes: ``fig``, ``ax`` (the arm's axes, 3-D
    for a spatial arm), ``ax_force``, ``spatial``, ``indices`` (sample index of each frame),
    ``points`` (the arm polylines of the frames, (F, P, d), base coordinates), ``frame`` (the wall
    frame R), ``force_scale`` [m/N], ``speed`` (simulated seconds per played second) and the
    artists ``arm``, ``ref_marker``, ``tip_trail``, ``force_arrow``, ``label``, ``force_line``,
    ``cursor``.
    """

    def __init__(
        self,
        signals: Mapping[str, np.ndarray],
        cfg: Mapping[str, Any],
        robot=None,
        *,
        fps: float = 20,
        duration_s: float | None = None,
        max_frames: int = 200,
        force_scale: float | None = None,
        dpi: float = 80,
        figsize: tuple[float, float] = (6.4, 7.2),
    ):
        if not fps > 0:
            raise ValueError(f"fps must be > 0, got {fps!r}")
        if int(max_frames) < 1:
            raise ValueError(f"max_frames must be >= 1, got {max_frames!r}")
        if duration_s is not None and not duration_s > 0:
            raise ValueError(f"duration_s must be > 0, got {duration_s!r}")
        if robot is None:
            robot = build(dict(cfg)).plant.robot
        self.robot = robot
        t = np.asarray(signals["t"], dtype=np.float64)
        q = np.asarray(signals["q"], dtype=np.float64)
        # a diverged run: frames up to the divergence only (the recorded samples after it are NaN)
        finite = np.isfinite(q.reshape(len(q), -1)).all(axis=1)
        end = len(t) if finite.all() else max(1, int(np.argmin(finite)))
        signals = {k: (np.asarray(v)[:end] if np.ndim(v) and len(v) == len(t) else v) for k, v in signals.items()}
        t, q = t[:end], q[:end]
        d = np.shape(signals["X"])[1]
        if d < 2:
            raise ValueError(f"an animation needs a task space of 2 or 3 coordinates, this run has {d}")
        d = P = 3 if d == 6 else d  # a pose task: its position coordinates are drawn
        self.frame, W, self.x_e = wall_geometry(cfg, P)
        R = self.frame
        # task signals back in base coordinates: X_base = R^T X_wall, i.e. rows X_wall @ R
        self.t = t
        self.X = np.asarray(signals["X"], dtype=np.float64)[:, :P] @ R
        self.X_r = np.asarray(signals["X_r"], dtype=np.float64)[:, :P] @ R
        self.F = np.asarray(signals["F_e"], dtype=np.float64)[:, :P] @ R
        self.F_n = np.asarray(signals["F_e"], dtype=np.float64)[:, 0]
        self.F_d = np.asarray(signals["F_d"], dtype=np.float64)[:, 0]
        self.indices = frame_indices(t, fps, duration_s, int(max_frames))
        self.n_frames = len(self.indices)
        span = float(t[-1] - t[0] + (t[1] - t[0] if len(t) > 1 else 0.0))
        self.speed = span / (self.n_frames / fps)
        self.points = arm_points(robot, q[self.indices])
        self.spatial = self.points.shape[-1] == 3
        dd = self.points.shape[-1]
        if dd != d:
            raise ValueError(f"the arm's polyline has {dd} coordinates, the task {d}")

        # the scene's extent: arm, paths, base and the nearest point of the wall; a cube (square) around it
        cloud = np.concatenate([self.points.reshape(-1, d), self.X, self.X_r, np.zeros((1, d))])
        lo, hi = np.nanmin(cloud, axis=0), np.nanmax(cloud, axis=0)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            lo, hi = -np.ones(d), np.ones(d)
        center = (lo + hi) / 2
        on_wall = center - (center @ W[0] - self.x_e) * W[0]
        lo, hi = np.minimum(lo, on_wall), np.maximum(hi, on_wall)
        center = (lo + hi) / 2
        size = float(np.max(hi - lo)) or 1.0
        self.size = size
        Fmax = float(np.nanmax(np.linalg.norm(self.F, axis=1))) if np.any(np.isfinite(self.F)) else 0.0
        if force_scale is None:
            force_scale = _nice_scale(0.3 * size / Fmax) if Fmax > 0 else 0.01
        self.force_scale = float(force_scale)
        heads = self.X + self.force_scale * self.F  # the arrows' heads in the scene too
        if np.any(np.isfinite(heads)):
            lo, hi = np.fmin(lo, np.nanmin(heads, axis=0)), np.fmax(hi, np.nanmax(heads, axis=0))
            center, size = (lo + hi) / 2, float(np.max(hi - lo)) or 1.0
            self.size = size
        half = 0.55 * size
        lims = [(c - half, c + half) for c in center]

        fig = Figure(figsize=figsize, dpi=dpi)
        FigureCanvasAgg(fig)
        gs = fig.add_gridspec(2, 1, height_ratios=[4, 1], hspace=0.3, left=0.12, right=0.96, top=0.93, bottom=0.08)
        ax: Any = fig.add_subplot(gs[0], projection="3d" if self.spatial else None)  # an Axes3D in space
        names = _axis_names(robot, d)
        n_vec = W[0]
        stride = max(1, int(np.ceil(len(t) / 2000)))  # the static and trailing curves: <= 2000 points
        self._dec = np.arange(0, len(t), stride)
        Xr_d = self.X_r[self._dec]
        if self.spatial:
            ax.set_xlim(*lims[0]), ax.set_ylim(*lims[1]), ax.set_zlim(*lims[2])
            ax.set_box_aspect((1, 1, 1))
            ax.set_xlabel(f"{names[0]} [m]"), ax.set_ylabel(f"{names[1]} [m]"), ax.set_zlabel(f"{names[2]} [m]")
            from mpl_toolkits.mplot3d.art3d import Poly3DCollection

            # a patch of the wall around the reference path's shadow on it, half again as wide
            tan = Xr_d @ W[1:].T
            tan = tan[np.all(np.isfinite(tan), axis=1)] if np.any(np.isfinite(tan)) else (center @ W[1:].T)[None]
            t_lo, t_hi = tan.min(axis=0), tan.max(axis=0)
            hw = 0.75 * (t_hi - t_lo) + 0.05 * size
            c = self.x_e * n_vec + ((t_lo + t_hi) / 2) @ W[1:]
            u, v = W[1] * hw[0], W[2] * hw[1]
            patch = Poly3DCollection(
                [[c - u - v, c + u - v, c + u + v, c - u + v]], facecolor="0.6", edgecolor="0.4", alpha=0.25, linewidths=0.8, label="wall"
            )
            ax.add_collection3d(patch)
            ax.plot(*Xr_d.T, color="C0", alpha=0.35, lw=1, label="reference $X_r$")
            (self.tip_trail,) = ax.plot([], [], [], color="C1", lw=1, label="end effector")
            (self.arm,) = ax.plot([], [], [], "-o", color="k", lw=3, ms=4, label="arm")
            (self.ref_marker,) = ax.plot([], [], [], "x", color="C0", ms=8, mew=2)
            (self.force_arrow,) = ax.plot([], [], [], color="C3", lw=2, label="$F_e$")
            ax.plot([0], [0], [0], "s", color="k", ms=6)
            self.label = ax.text2D(0.02, 0.98, "", transform=ax.transAxes, va="top", family="monospace", fontsize=9)
        else:
            ax.set_xlim(*lims[0]), ax.set_ylim(*lims[1])
            ax.set_aspect("equal")
            ax.set_xlabel(f"{names[0]} [m]"), ax.set_ylabel(f"{names[1]} [m]")
            tan = np.array([-n_vec[1], n_vec[0]])
            p0, L = self.x_e * n_vec, 10 * size
            inside = np.array([p0 - L * tan, p0 + L * tan, p0 + L * tan + L * n_vec, p0 - L * tan + L * n_vec])
            ax.fill(inside[:, 0], inside[:, 1], color="0.85", zorder=0, label="wall")
            ax.plot(*np.stack([p0 - L * tan, p0 + L * tan]).T, color="0.4", lw=1.5, zorder=1)
            ax.set_xlim(*lims[0]), ax.set_ylim(*lims[1])  # fill/plot above may widen them
            ax.plot(*Xr_d.T, color="C0", alpha=0.35, lw=1, label="reference $X_r$")
            (self.tip_trail,) = ax.plot([], [], color="C1", lw=1, label="end effector")
            (self.arm,) = ax.plot([], [], "-o", color="k", lw=3, ms=5, label="arm", zorder=3)
            (self.ref_marker,) = ax.plot([], [], "x", color="C0", ms=8, mew=2, zorder=4)
            (self.force_arrow,) = ax.plot([], [], color="C3", lw=2, label="$F_e$", zorder=4)
            ax.plot([0], [0], "s", color="k", ms=7, zorder=3)
            self.label = ax.text(0.02, 0.98, "", transform=ax.transAxes, va="top", family="monospace", fontsize=9)
        ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=5, fontsize=7, frameon=False)
        axf = fig.add_subplot(gs[1])
        axf.plot(t[self._dec], self.F_d[self._dec], "--", color="0.4", lw=1, label="$F_d$")
        (self.force_line,) = axf.plot([], [], color="C3", lw=1.2, label="$F_e$")
        self.cursor = axf.axvline(t[0], color="k", lw=0.8)
        axf.set_xlim(t[0], t[-1])
        fmax = np.nanmax(np.abs(np.concatenate([self.F_n, self.F_d, [1.0]])))
        axf.set_ylim(min(-0.05 * fmax, float(np.nanmin(np.concatenate([self.F_n, [0.0]])))), 1.15 * fmax)
        axf.set_xlabel("t [s]"), axf.set_ylabel("force along n [N]")
        axf.legend(loc="upper left", fontsize=7, ncol=2)
        self.fig, self.ax, self.ax_force = fig, ax, axf
        self.artists = [self.arm, self.ref_marker, self.tip_trail, self.force_arrow, self.label, self.force_line, self.cursor]
        self._background = None

    def _set(self, line, pts):
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, self.points.shape[-1])
        if self.spatial:
            line.set_data_3d(pts[:, 0], pts[:, 1], pts[:, 2])
        else:
            line.set_data(pts[:, 0], pts[:, 1])

    def _arrow(self, tip, F) -> np.ndarray:
        """tip -> head -> wing -> head -> wing: a polyline arrow of the force F [N] from ``tip``."""
        mag = float(np.linalg.norm(F))
        if not (np.isfinite(mag) and mag > 0 and np.all(np.isfinite(tip))):
            return np.zeros((0, len(tip)))
        vec = self.force_scale * F
        head = tip + vec
        u = vec / np.linalg.norm(vec)
        e = np.eye(len(u))[int(np.argmin(np.abs(u)))]  # the axis least parallel to u
        w = e - (e @ u) * u
        w /= np.linalg.norm(w)
        h = min(0.04 * self.size, 0.4 * float(np.linalg.norm(vec)))
        return np.stack([tip, head, head - h * u + 0.5 * h * w, head, head - h * u - 0.5 * h * w])

    def draw(self, k: int) -> list:
        """Set the artists to frame ``k`` (sample ``indices[k]``); returns the changed artists."""
        i = int(self.indices[k])
        self._set(self.arm, self.points[k])
        self._set(self.ref_marker, self.X_r[i])
        j = int(np.searchsorted(self._dec, i, side="right"))
        self._set(self.tip_trail, np.concatenate([self.X[self._dec[:j]], self.X[i][None]]))
        F = self.F[i]
        self._set(self.force_arrow, self._arrow(self.X[i], F))
        mag = float(np.linalg.norm(F))
        speed = "" if abs(self.speed - 1) < 1e-6 else f"  ({self.speed:.3g}x)"
        self.label.set_text(f"t = {self.t[i]:7.3f} s{speed}\n|F_e| = {mag:6.1f} N  (arrow {_scale_label(self.force_scale)})")
        self.force_line.set_data(np.append(self.t[self._dec[:j]], self.t[i]), np.append(self.F_n[self._dec[:j]], self.F_n[i]))
        self.cursor.set_xdata([self.t[i], self.t[i]])
        return self.artists

    def render(self, k: int) -> np.ndarray:
        """Frame ``k`` as an (H, W, 4) uint8 RGBA image: :meth:`draw`, then only the changed artists
        are drawn over the static background (axes, wall, reference path), rendered once (blitting).
        After the first call the changing artists are ``animated`` (a plain ``fig.savefig`` leaves
        them out)."""
        canvas: Any = self.fig.canvas  # FigureCanvasAgg
        if self._background is None:
            for a in self.artists:
                a.set_animated(True)
            canvas.draw()
            self._background = canvas.copy_from_bbox(self.fig.bbox)
        canvas.restore_region(self._background)
        for a in sorted(self.draw(k), key=lambda a: a.get_zorder()):
            a.axes.draw_artist(a)
        return np.array(canvas.buffer_rgba())


def _write_gif(sc: Scene, path: Path, fps: float) -> None:
    """The frames of ``sc`` (:meth:`Scene.render`) as a looping GIF, as matplotlib's ``PillowWriter``
    writes one, but with one palette for all frames (from the first and the last frame, which
    between them show every colour at its largest): no flicker, a smaller file, and ~5x faster
    than quantising each frame on its own."""
    from PIL import Image

    def rgb(k):
        return Image.fromarray(sc.render(k)[..., :3])

    last = sc.render(sc.n_frames - 1)[..., :3]
    first = sc.render(0)[..., :3]
    both = Image.fromarray(np.concatenate([first, last], axis=0))
    palette = both.quantize(colors=255, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    frames = [Image.fromarray(first).quantize(palette=palette, dither=Image.Dither.NONE)]
    frames += [rgb(k).quantize(palette=palette, dither=Image.Dither.NONE) for k in range(1, sc.n_frames)]
    frames[0].save(path, format="GIF", save_all=True, append_images=frames[1:], duration=int(round(1000 / fps)), loop=0)


def _signals_cfg_robot(result_or_signals, cfg, robot):
    if hasattr(result_or_signals, "signals"):  # a RunResult
        sig = result_or_signals.signals
        cfg = result_or_signals.config if cfg is None else cfg
        if robot is None and getattr(result_or_signals, "model", None) is not None:
            robot = result_or_signals.model.plant.robot
    else:
        sig = result_or_signals
    if cfg is None:
        raise ValueError("animate needs the run's resolved scenario (cfg) with a signals dict")
    return sig, cfg, robot


def scene(result_or_signals, cfg: Mapping[str, Any] | None = None, *, robot=None, **options) -> Scene:
    """The :class:`Scene` of a :class:`~anic.scenario.rundir.RunResult` (or of a signals dict and its ``cfg``)."""
    sig, cfg, robot = _signals_cfg_robot(result_or_signals, cfg, robot)
    return Scene(sig, cfg, robot, **options)


def animate(
    result_or_signals,
    cfg: Mapping[str, Any] | str | os.PathLike | None = None,
    path: str | os.PathLike = "animation.gif",
    *,
    fps: float = 20,
    duration_s: float | None = None,
    max_frames: int = 200,
    force_scale: float | None = None,
    dpi: float = 80,
    robot=None,
    log: Callable[[str], None] | None = None,
) -> Path:
    """Write an animation of a run to ``path`` (.gif with Pillow, .mp4 with ffmpeg); returns the path.

    ``result_or_signals``: a :class:`~anic.scenario.rundir.RunResult` (``cfg`` then defaults to its
    ``config``) or a dict of recorded signals with its resolved scenario ``cfg``; ``animate(result,
    "run.gif")`` also works (a str/path as second argument is the path). ``fps``: frames per played
    second; ``duration_s``: played length [s] (default: the simulated span, i.e. real time),
    capped by ``max_frames`` (the run is then played faster); ``force_scale``: arrow length per
    newton [m/N] (default: a 1-2-5 value so that the largest force spans about 30 % of the scene);
    ``dpi``: pixels per inch of the 6.4 x 7.2 in figure; ``robot``: the arm to draw (default: the
    result's plant arm, else ``anic.build(cfg).plant.robot``). Raises a one-line ``ValueError``
    for a bad path (:func:`check_path`) or option.
    """
    if isinstance(cfg, (str, os.PathLike)):
        cfg, path = None, cfg  # type: ignore[assignment]  # animate(result, path)
    path = check_path(path)
    sc = scene(result_or_signals, cfg, robot=robot, fps=fps, duration_s=duration_s, max_frames=max_frames, force_scale=force_scale, dpi=dpi)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        _write_gif(sc, path, fps)
    else:
        from matplotlib.animation import FFMpegWriter

        writer = FFMpegWriter(fps=fps)  # type: ignore[arg-type]  # a float rate is passed to ffmpeg as given
        with writer.saving(sc.fig, str(path), dpi):
            for k in range(sc.n_frames):
                sc.draw(k)
                writer.grab_frame()  # a full redraw per frame (the writer may resize the figure)
    if log:
        log(f"wrote {path} ({sc.n_frames} frames at {fps:g} fps, {sc.speed:.3g}x)")
    return path
