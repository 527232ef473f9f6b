"""make_figures: the paper's seven non-empty PNGs with its numbering and voltages.png, also for a diverged run."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from anic import build, simulate  # noqa: E402
from anic.results.figures import FIGURE_NAMES, decimate, divergence_time, make_figures, variant_name  # noqa: E402
from anic.scenario.resolve import resolve  # noqa: E402

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _run(cfg):
    sig, weights, diverged, t_div, _ = simulate(build(cfg))
    sig = {k: np.asarray(v) for k, v in sig.items()}
    weights = {k: np.asarray(v) for k, v in weights.items()}
    return sig, weights, bool(diverged), float(t_div)


@pytest.fixture(scope="module")
def short_run():
    cfg = resolve("case1", {"simulation.duration": 2.0})
    sig, weights, diverged, _ = _run(cfg)
    assert not diverged
    return sig, weights, cfg


def _check_files(paths, out_dir, first):
    expected = [out_dir / f"fig{first + k:02d}_{name}.png" for k, name in enumerate(FIGURE_NAMES)] + [out_dir / "voltages.png"]
    assert [p.name for p in paths] == [p.name for p in expected]
    assert sorted(p.name for p in out_dir.iterdir()) == sorted(p.name for p in expected)
    for p in paths:
        assert p.is_file() and p.stat().st_size > 1000
        assert p.read_bytes()[:8] == PNG_MAGIC


def test_make_figures_writes_the_papers_seven_pngs_and_the_voltages(short_run, tmp_path):
    sig, weights, cfg = short_run
    out = tmp_path / "new" / "dir"  # created by make_figures
    paths = make_figures(sig, weights, cfg, out, case="Case 1")
    _check_files(paths, out, 1)
    assert [p.name for p in paths][:2] == ["fig01_positions.png", "fig02_position_errors.png"]
    assert plt.get_fignums() == []  # every figure closed


def test_numbering_follows_first_figure(short_run, tmp_path):
    sig, weights, cfg = short_run
    paths = make_figures(sig, weights, cfg, tmp_path, case="Case 3", first_figure=15, dpi=50)
    _check_files(paths, tmp_path, 15)
    assert paths[-2].name == "fig21_weights.png" and paths[-1].name == "voltages.png"


@pytest.mark.slow
def test_diverged_run(tmp_path):
    cfg = resolve("case1", {"simulation.duration": 1.0}, variant="as_printed")
    sig, weights, diverged, t_div = _run(cfg)
    if not diverged:  # fake a divergence: NaN from the middle on, as the engine records it
        n = sig["t"].shape[0]
        sig = {k: (v if k == "t" else v.astype(float).copy()) for k, v in sig.items()}
        for k, v in sig.items():
            if k != "t":
                v[n // 2 :] = np.nan
        t_div = float(sig["t"][n // 2])
    assert divergence_time(sig) == pytest.approx(t_div)
    assert variant_name(cfg) == "as_printed"
    paths = make_figures(sig, weights, cfg, tmp_path, case="Case 1", dpi=50)
    _check_files(paths, tmp_path, 1)
    assert plt.get_fignums() == []


def test_helpers():
    cfg = resolve("case1")
    assert variant_name(cfg) == "corrected"
    cfg["fixes.w2_sign"] = False
    assert variant_name(cfg) == "custom"
    t = np.linspace(0.0, 1.0, 50001)
    y = np.sin(40 * t)
    y[123] = 5.0  # a single-sample spike must survive decimation
    td, yd = decimate(t, y, 5000)
    assert len(td) <= 5002 and np.all(np.diff(td) > 0)
    assert yd.max() == 5.0 and td[0] == 0.0 and td[-1] == 1.0
    assert divergence_time({"t": t, "q": np.zeros((t.size, 2))}) is None


def test_a_diverged_run_is_drawn_up_to_its_divergence():
    """The time axes of a diverged run end shortly after the divergence (not 50 s around 0.09 s of data),
    and its animation has frames up to the divergence only (issue 20)."""
    from anic.results.figures import build_figures

    cfg = resolve("case1")
    t = np.arange(0, 50.0, 0.001)
    n, k = t.size, 90  # diverged at 0.09 s
    sig = {
        name: np.zeros((n, 2))
        for name in (
            "q",
            "dq",
            "i",
            "q_hat",
            "dq_hat",
            "i_hat",
            "X",
            "dX",
            "X_hat",
            "dX_hat",
            "X_r",
            "dX_r",
            "F_e",
            "F_meas",
            "F_d",
            "F_ref",
            "u",
            "contact",
        )
    }
    sig["t"] = t
    for name, v in sig.items():
        if name != "t":
            v[k:] = np.nan
    figs = build_figures(sig, {"t": np.array([0.0, 0.05])}, cfg)
    try:
        for stem, fig in figs:
            for ax in fig.axes:
                if ax.get_xlabel() == "time (s)":
                    assert ax.get_xlim()[1] < 0.2, (stem, ax.get_xlim())
    finally:
        for _, fig in figs:
            plt.close(fig)
    from anic.results.animate import Scene

    sc = Scene(sig, cfg)
    assert sc.t[-1] < 0.09 and sc.n_frames >= 1 and np.all(np.isfinite(sc.points))


def test_the_figures_of_a_toml_scenario_are_titled_by_its_file(tmp_path, monkeypatch, capsys):
    """issue 31: `anic run my_arm.toml` titles its figures "my_arm", not "scenario"."""
    from anic.cli import main
    from anic.results import figures

    seen = {}
    monkeypatch.setattr(figures, "make_figures", lambda *a, **k: seen.update(k) or [])
    path = tmp_path / "my_arm.toml"
    path.write_text('base = "case1"\n[simulation]\nduration = 2.0\n')
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) in (0, 4)
    assert seen["case"] == "my_arm"


def test_the_entries_of_a_comparison_of_a_toml_scenario_are_titled_by_its_file(tmp_path, monkeypatch):
    """... and so are the run figures of each `anic compare my_arm.toml` entry."""
    from anic.cli import main
    from anic.results import figures

    seen = []
    monkeypatch.setattr(figures, "make_figures", lambda *a, **k: seen.append(k["case"]) or [])
    path = tmp_path / "my_arm.toml"
    path.write_text('base = "case1"\n[simulation]\nduration = 2.0\n')
    assert main(["compare", str(path), "--only", "anic,anic_no_robust", "--out", str(tmp_path / "c")]) == 0
    assert seen == ["my_arm", "my_arm"]
