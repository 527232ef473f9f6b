"""The report's interactive traces: a diverged run's are cut at the divergence, long ones thinned to a
stated stride (anic.report; the pages themselves are tested in a browser, tests/test_report.py)."""

from __future__ import annotations

import numpy as np
import pytest

from anic import report


def _run_dir(tmp_path, n, diverge_at=None):
    t = np.arange(n) * 1e-3
    sig = {k: np.ones((n, 2)) for k in ("X_r", "F_e", "F_d", "u")}
    sig["X"] = np.zeros((n, 2))
    if diverge_at is not None:
        for a in sig.values():
            a[diverge_at:] = np.nan
    np.savez(tmp_path / "timeseries.npz", t=t, **sig)
    return tmp_path


def test_a_diverged_runs_traces_end_at_the_divergence(tmp_path):
    tr = report._run_traces(_run_dir(tmp_path, 1000, diverge_at=67))
    v = tr["voltage"][0]
    y = v["y"]
    assert v["x0"] + v["dx"] * (len(y) - 1) <= 0.068 and len(y) <= 68  # not 1 s of NaN after 0.067 s
    assert np.isfinite(y[:67]).all()


def test_long_signals_are_thinned_to_the_stated_stride(tmp_path):
    tr = report._run_traces(_run_dir(tmp_path, 50_000))
    k = tr["stride"][0]["k"]
    f = tr["force"][0]
    assert k == 10 and len(f["y"]) == 5_000 <= report.MAX_POINTS and f["dx"] == pytest.approx(0.01) and f["x0"] == 0.0


def test_a_runs_animation_is_embedded(tmp_path):
    """``anic run --animate`` writes animation.gif beside the run: its page carries it as a data URI."""
    from PIL import Image

    d = _run_dir(tmp_path, 100)
    (d / "metrics.json").write_text('{"diverged": false, "not_regulating": false}')
    frames = [Image.new("RGB", (8, 8), c) for c in ("red", "blue")]
    frames[0].save(d / "animation.gif", save_all=True, append_images=frames[1:])
    page = report.write_report(d).read_text()
    assert "data:image/gif;base64," in page and "<h2>Animation</h2>" in page
    (d / "animation.gif").unlink()
    assert "<h2>Animation</h2>" not in report.write_report(d).read_text()
