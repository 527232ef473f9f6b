"""Animation of a run (anic.results.animate, ``anic run --animate``): the GIF, its frames, and that what is
drawn is the arm's forward kinematics, the wall's frame undone."""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np
import pytest
from PIL import Image

import anic
import anic.results.animate as an
from anic.world.robots.base import Framed, wall_frame
from conftest import SHORT_DURATION, cached_run, call_cli

PUMA3 = Path(anic.__file__).parent / "world" / "robots" / "data" / "puma560_3.urdf"


@pytest.fixture(scope="module")
def short_run():
    return cached_run("case1", {"simulation.duration": SHORT_DURATION})


@pytest.fixture(autouse=True)
def _no_persistent_cache(monkeypatch):
    monkeypatch.setenv("ANIC_CACHE_DIR", "off")


def _gif_frames(path):
    with Image.open(path) as im:
        assert im.format == "GIF"
        durations = []
        for k in range(im.n_frames):
            im.seek(k)
            durations.append(im.info["duration"])
        return im.n_frames, im.size, durations


# --------------------------------------------------------------------------- frame sampling


def test_frames_are_even_in_time_real_time_when_short_capped_when_long():
    t = np.arange(50_000) * 1e-3  # a 50 s run at dt = 1 ms
    idx = an.frame_indices(t, fps=20, duration_s=None, max_frames=200)
    assert len(idx) == 200 and idx[0] == 0 and idx[-1] == len(t) - 1
    assert np.ptp(np.diff(idx)) <= 1  # evenly spaced (to one sample)
    t2 = t[:2000]  # 2 s: real time, 20 fps
    assert len(an.frame_indices(t2, 20, None, 200)) == 40
    assert len(an.frame_indices(t2, 20, 1.0, 200)) == 20  # duration_s = the played length
    assert len(an.frame_indices(np.arange(5) * 0.1, 20, None, 200)) == 5  # never more frames than samples


# --------------------------------------------------------------------------- the planar arm (a real run)


@pytest.mark.slow
def test_gif_written_with_the_expected_frames(short_run, tmp_path):
    path = an.animate(short_run, path=tmp_path / "sub" / "case1.gif")
    assert path == tmp_path / "sub" / "case1.gif" and path.is_file()
    n, size, durations = _gif_frames(path)
    assert n == round(SHORT_DURATION * 20)  # real time at 20 fps
    assert size == (512, 576)  # 6.4 x 7.2 in at 80 dpi
    assert set(durations) == {50}  # ms per frame
    # a path as second argument; fewer frames with max_frames, played faster
    path2 = an.animate(short_run, tmp_path / "b.gif", fps=10, max_frames=7)
    assert _gif_frames(path2)[0] == 7 and set(_gif_frames(path2)[2]) == {100}


def test_planar_arm_drawn_is_the_forward_kinematics(short_run):
    sc = an.scene(short_run)
    assert not sc.spatial and sc.n_frames == 40
    robot = short_run.model.plant.robot
    arm = an.base_arm(robot)
    sig = short_run.signals
    images = []
    for k in (0, 17, sc.n_frames - 1):
        images.append(sc.render(k))
        i = sc.indices[k]
        assert sig["t"][i] == pytest.approx(k * (SHORT_DURATION - 1e-3) / (sc.n_frames - 1), abs=1e-3)
        q = sig["q"][i]
        x, y = sc.arm.get_data()
        pts = np.column_stack([x, y])
        assert pts.shape == (3, 2)
        np.testing.assert_allclose(pts[0], [0.0, 0.0])
        np.testing.assert_allclose(pts[1], float(arm.l1) * np.array([np.cos(q[0]), np.sin(q[0])]), atol=1e-12)
        np.testing.assert_allclose(pts[2], np.asarray(jax.jit(robot.fk)(q)), atol=1e-12)
        np.testing.assert_allclose(pts[2], sig["X"][i], atol=1e-12)  # case1: no wall frame
        np.testing.assert_allclose(np.column_stack(sc.ref_marker.get_data())[0], sig["X_r"][i])
        np.testing.assert_allclose(sc.cursor.get_xdata(), [sig["t"][i]] * 2)
        assert f"{sig['t'][i]:7.3f} s" in sc.label.get_text()
    assert images[0].shape == (576, 512, 4) and images[0].dtype == np.uint8
    assert not np.array_equal(images[0], images[1])


def test_signals_in_the_wall_frame_are_drawn_in_base_coordinates(short_run):
    """A wall of another normal: task signals are recorded in its frame, the scene rotates them back,
    and the arm (under a Framed wrapper) is drawn by its own kinematics; the force arrow points along n."""
    normal = [0.6, 0.8]
    R = wall_frame(normal)
    sig = dict(short_run.signals)
    X_base = sig["X"]
    sig["X"], sig["X_r"] = X_base @ R.T, sig["X_r"] @ R.T  # rows: X_wall = R X_base
    F = np.zeros_like(X_base)
    F[:, 0] = np.linspace(0.0, 40.0, len(F))  # along the normal, growing
    sig["F_e"] = F
    cfg = {**short_run.config, "environment.normal": normal, "controller.normal_nominal": normal, "environment.x_e": 1.0}
    robot = Framed(short_run.model.plant.robot, R)
    sc = an.scene(sig, cfg, robot=robot, force_scale=0.01)
    np.testing.assert_allclose(sc.X, X_base, atol=1e-12)
    k = sc.n_frames - 1
    sc.render(k)
    i = sc.indices[k]
    tip = np.column_stack(sc.arm.get_data())[-1]
    np.testing.assert_allclose(tip, X_base[i], atol=1e-12)
    arrow = np.column_stack(sc.force_arrow.get_data())
    np.testing.assert_allclose(arrow[0], X_base[i], atol=1e-12)
    np.testing.assert_allclose(arrow[1] - arrow[0], 0.01 * F[i, 0] * np.array(normal), atol=1e-12)
    assert "|F_e| =   40.0 N" in sc.label.get_text() and "1 cm/N" in sc.label.get_text()
    sc.render(0)  # no force: no arrow
    assert len(sc.force_arrow.get_xdata()) == 0


# --------------------------------------------------------------------------- a spatial arm (synthetic signals)


@pytest.fixture(scope="module")
def puma_signals():
    chain = anic.load_robot(PUMA3, "tool0")
    R = wall_frame([0.0, 0.0, -1.0])
    t = np.arange(100) * 0.02
    q = np.array([0.3562, -0.1953, -2.9463]) + 0.2 * np.sin(np.outer(t, [1.0, 2.0, 3.0]))
    X_base = np.asarray(jax.vmap(chain.fk)(q))
    F = np.zeros_like(X_base)
    F[t > 1.0, 0] = 20.0
    sig = {"t": t, "q": q, "X": X_base @ R.T, "X_r": (X_base + 0.01) @ R.T, "F_e": F, "F_d": np.full_like(F, 20.0)}
    cfg = {"environment.normal": [0.0, 0.0, -1.0], "environment.x_e": -0.08}
    return chain, R, sig, cfg, X_base


def test_spatial_arm_drawn_is_the_chain_kinematics(puma_signals):
    chain, R, sig, cfg, X_base = puma_signals
    sc = an.scene(sig, cfg, robot=Framed(chain, R), fps=20, force_scale=0.005)
    assert sc.spatial and sc.ax.name == "3d" and sc.n_frames == 40
    for k in (0, sc.n_frames - 1):
        img = sc.render(k)
        assert img.shape == (576, 512, 4)
        i = sc.indices[k]
        pts = np.column_stack(sc.arm.get_data_3d())
        _, origins = chain.frames(sig["q"][i])
        assert pts.shape == (chain.n + 2, 3)
        np.testing.assert_allclose(pts[0], 0.0)
        np.testing.assert_allclose(pts[1:-1], np.asarray(origins), atol=1e-12)
        np.testing.assert_allclose(pts[-1], np.asarray(chain.fk(sig["q"][i])), atol=1e-12)
        np.testing.assert_allclose(pts[-1], X_base[i], atol=1e-12)
    # at the end the arm presses the table (F_e along n = -z): the arrow points down, 0.5 cm/N
    arrow = np.column_stack(sc.force_arrow.get_data_3d())
    np.testing.assert_allclose(arrow[1] - arrow[0], [0.0, 0.0, -0.1], atol=1e-12)


def test_spatial_gif(puma_signals, tmp_path):
    chain, R, sig, cfg, _ = puma_signals
    p = an.animate(sig, cfg, tmp_path / "puma.gif", robot=Framed(chain, R), max_frames=5)
    assert _gif_frames(p)[0] == 5


# --------------------------------------------------------------------------- bad paths


@pytest.mark.parametrize("name", ["a.png", "anim", "x.gif.txt"])
def test_bad_suffix_is_a_one_line_value_error(name, short_run, tmp_path):
    with pytest.raises(ValueError, match=r"\.gif or an \.mp4") as e:
        an.animate(short_run, path=tmp_path / name)
    assert "\n" not in str(e.value)
    assert not (tmp_path / name).exists()


def test_mp4_without_ffmpeg(monkeypatch, tmp_path):
    monkeypatch.setattr(an, "ffmpeg_available", lambda: False)
    with pytest.raises(ValueError, match="ffmpeg"):
        an.check_path(tmp_path / "a.mp4")
    assert an.check_path(tmp_path / "A.GIF") == tmp_path / "A.GIF"


@pytest.mark.skipif(not an.ffmpeg_available(), reason="no ffmpeg on PATH")
def test_mp4_with_ffmpeg(short_run, tmp_path):
    p = an.animate(short_run, path=tmp_path / "a.mp4", max_frames=5)
    assert p.stat().st_size > 0


# --------------------------------------------------------------------------- the command


@pytest.mark.parametrize("value,text", [("anim.png", ".gif or an .mp4"), ("anim.mp4", "ffmpeg")])
def test_cli_bad_animate_path_exit_2_one_line_nothing_written(value, text, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(an, "ffmpeg_available", lambda: False)
    out = tmp_path / "run"
    rc, stdout, stderr = call_cli(["run", "case1", "--set", f"simulation.duration={SHORT_DURATION}", "--out", str(out), "--animate", value])
    assert rc == 2 and stdout == ""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("anic: error:") and "--animate" in lines[0] and text in lines[0]
    assert list(tmp_path.iterdir()) == []  # checked before the run


@pytest.mark.slow
def test_cli_run_animate_writes_animation_gif(tmp_path):
    out = tmp_path / "run"
    rc, stdout, stderr = call_cli(
        ["run", "case1", "--set", f"simulation.duration={SHORT_DURATION}", "--no-figures", "--out", str(out), "--animate"]
    )
    assert rc == 0, stderr
    assert _gif_frames(out / "animation.gif")[0] == round(SHORT_DURATION * 20)
    assert "animation.gif" in stderr
