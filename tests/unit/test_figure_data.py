"""The paper's figures (anic.results.figures) plot what their titles and legends say: every line is read
back from the artists and compared with the signal it claims to show, on synthetic signals in
which every signal differs from every other (so a swapped or wrong signal cannot pass)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from anic.engine import SIGNALS  # noqa: E402
from anic.results.figures import FIGURE_NAMES, build_figures  # noqa: E402
from anic.scenario.resolve import resolve  # noqa: E402

CFG = resolve("case1")


def synthetic(n=2000, dt=1e-3, seed=0):
    rng = np.random.default_rng(seed)
    sig = {k: rng.standard_normal((n, 2)) for k in SIGNALS if k != "t"}
    sig["t"] = np.arange(n) * dt
    c = np.zeros(n)
    c[n // 4 : n // 2] = 1.0
    c[3 * n // 4 :] = 1.0
    sig["contact"] = np.stack([c, np.zeros(n)], 1)
    weights = {"t": np.arange(0, n + 1, 50) * dt}
    for k, shape in (("W_o", (20, 6)), ("W1", (20, 2)), ("W2", (20, 2))):
        weights[k] = rng.standard_normal((weights["t"].size,) + shape)
    return sig, weights


@pytest.fixture(scope="module")
def figures():
    sig, weights = synthetic()
    figs = dict(build_figures(sig, weights, CFG, case="Case 1"))
    yield sig, weights, figs
    for f in figs.values():
        plt.close(f)


def _lines(ax):
    return {ln.get_label(): ln for ln in ax.get_lines()}


def _same(line, t, y):
    """The line's points are samples (t_k, y_k) of the signal (decimation keeps a subset)."""
    x, v = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
    k = np.rint(x / (t[1] - t[0])).astype(int)
    np.testing.assert_allclose(x, t[k], atol=1e-12)
    np.testing.assert_array_equal(v, y[k])
    return k


def test_figure_names_and_numbers(figures):
    _, _, figs = figures
    assert list(figs) == [f"fig{i + 1:02d}_{n}" for i, n in enumerate(FIGURE_NAMES)] + ["voltages"]
    sig, w = synthetic()
    stems = [s for s, f in build_figures(sig, w, CFG, first_figure=15)]
    assert stems[0] == "fig15_positions" and stems[-2:] == ["fig21_weights", "voltages"]
    plt.close("all")


def test_positions(figures):
    sig, _, figs = figures
    t = sig["t"]
    for j, ax in enumerate(figs["fig01_positions"].axes):
        a = "xy"[j]
        ls = _lines(ax)
        assert len(_same(ls[f"desired ${a}_r$"], t, sig["X_r"][:, j])) == t.size
        _same(ls[f"observed $\\hat{{{a}}}$"], t, sig["X_hat"][:, j])
        _same(ls[f"actual ${a}$"], t, sig["X"][:, j])
    assert np.all(np.asarray(_lines(figs["fig01_positions"].axes[0])["wall $x_e$"].get_ydata()) == 1.3)


@pytest.mark.parametrize(
    "stem, ref, obs, act",
    [
        ("fig02_position_errors", "X_r", "X_hat", "X"),
        ("fig03_velocity_errors", "dX_r", "dX_hat", "dX"),
    ],
)
def test_error_figures_show_ref_minus_observed_and_ref_minus_actual(figures, stem, ref, obs, act):
    sig, _, figs = figures
    t = sig["t"]
    for j, ax in enumerate(figs[stem].axes):
        ls = [ln for ln in ax.get_lines() if ln.get_label().startswith(("observed", "actual"))]
        by = {ln.get_label().split()[0]: ln for ln in ls}
        _same(by["observed"], t, sig[ref][:, j] - sig[obs][:, j])
        _same(by["actual"], t, sig[ref][:, j] - sig[act][:, j])


def test_current_errors(figures):
    sig, _, figs = figures
    for j, ax in enumerate(figs["fig04_current_errors"].axes):
        (line,) = [ln for ln in ax.get_lines() if "current estimation error" in ln.get_label()]
        _same(line, sig["t"], sig["i"][:, j] - sig["i_hat"][:, j])


def test_force(figures):
    sig, _, figs = figures
    t = sig["t"]
    a, b = figs["fig05_force"].axes
    ls = _lines(a)
    _same(ls["desired $F_d$"], t, sig["F_d"][:, 0])
    _same(ls["contact force $F_e$"], t, sig["F_e"][:, 0])
    _same(ls["controller $F_{ref}$"], t, sig["F_ref"][:, 0])
    in_c = sig["contact"][:, 0] == 1
    err = np.where(in_c, sig["F_d"][:, 0] - sig["F_e"][:, 0], np.nan)
    line = _lines(b)["$F_d - F_e$ (contact mode only)"]
    x, v = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
    k = np.rint(x / 1e-3).astype(int)
    np.testing.assert_array_equal(v, err[k])
    # the shaded spans are the contact intervals
    xs = sorted({round(float(v), 9) for coll in a.collections for p in coll.get_paths() for v in p.vertices[:, 0]})
    assert xs == [0.5, 1.0, 1.5, 2.0]


def test_workspace(figures):
    sig, _, figs = figures
    (ax,) = figs["fig06_workspace"].axes
    ls = _lines(ax)
    np.testing.assert_array_equal(ls["desired $X_r$"].get_xydata(), sig["X_r"])
    np.testing.assert_array_equal(ls["actual $X$"].get_xydata(), sig["X"])
    assert np.all(np.asarray(ls["wall $x_e$ = 1.3 m"].get_xdata()) == 1.3)
    np.testing.assert_array_equal(np.ravel(ls["start"].get_xydata()), sig["X"][0])


def test_weights(figures):
    _, w, figs = figures
    for ax, key in zip(figs["fig07_weights"].axes, ("W_o", "W1", "W2")):
        lines = ax.get_lines()
        flat = w[key].reshape(w[key].shape[0], -1)
        assert len(lines) == flat.shape[1]
        for j, ln in enumerate(lines):
            np.testing.assert_array_equal(ln.get_xdata(), w["t"])
            np.testing.assert_array_equal(ln.get_ydata(), flat[:, j])


def test_voltages_show_each_applied_voltage_its_limit_and_its_chatter(figures):
    sig, w, figs = figures
    t, u = sig["t"], sig["u"]
    axes = figs["voltages"].axes
    assert len(axes) == u.shape[1] == 2
    for j, ax in enumerate(axes):
        ls = _lines(ax)
        _same(ls[f"$u_{j + 1}$ applied"], t, u[:, j])
        # no actuator limit in case1: the plausibility bound, both signs
        (bound,) = [ln for lab, ln in ls.items() if lab.startswith("plausibility bound")]
        ys = sorted(float(ln.get_ydata()[0]) for ln in ax.get_lines() if ln.get_linestyle() == ":")
        assert ys == [-CFG["simulation.voltage_plausible"], CFG["simulation.voltage_plausible"]]
        rms = np.sqrt(np.mean(np.diff(u[:, j])[t[1:] >= 1.0] ** 2))  # the chatter: RMS step after 1 s
        assert f"chatter {rms:.3g} V" in ax.get_title()
    # the scale is the voltage after 1 s, not the bound (a 1 kV bound would flatten the signal)
    assert axes[0].get_ylim()[1] < 10.0


def test_a_voltage_limit_is_drawn_where_it_is():
    sig, w = synthetic()
    cfg = dict(CFG, **{"actuator.voltage_limit": 1.5})
    figs = dict(build_figures(sig, w, cfg))
    try:
        for ax in figs["voltages"].axes:
            dashed = sorted(float(ln.get_ydata()[0]) for ln in ax.get_lines() if ln.get_linestyle() == "--")
            assert dashed == [-1.5, 1.5]
            assert "actuator limit ±1.5 V" in _lines(ax)
    finally:
        for f in figs.values():
            plt.close(f)


def test_long_signals_are_decimated_to_their_own_samples():
    sig, w = synthetic(n=20000)
    figs = dict(build_figures(sig, w, CFG))
    try:
        (ax, _) = figs["fig02_position_errors"].axes
        by = {ln.get_label().split()[0]: ln for ln in ax.get_lines() if ln.get_label().startswith(("observed", "actual"))}
        k = _same(by["actual"], sig["t"], sig["X_r"][:, 0] - sig["X"][:, 0])
        assert 1000 < len(k) <= 5002
        e = sig["X_r"][:, 0] - sig["X"][:, 0]
        assert e.max() in np.asarray(by["actual"].get_ydata()) and e.min() in np.asarray(by["actual"].get_ydata())
    finally:
        for f in figs.values():
            plt.close(f)


def test_comparison_overlays_plot_the_named_quantities():
    from anic.results.compare_report import OVERLAYS

    sig, _ = synthetic()
    want = {
        "overlay_task_error.png": np.sqrt(np.sum((sig["X_r"] - sig["X"]) ** 2, axis=1)),
        "overlay_contact_force.png": sig["F_e"][:, 0],
        "overlay_voltage.png": np.sqrt(np.sum(sig["u"] ** 2, axis=1)),
        "overlay_observer_error.png": np.sqrt(np.sum((sig["dq"] - sig["dq_hat"]) ** 2, axis=1)),
    }
    assert [o[0] for o in OVERLAYS] == list(want)
    for name, _, f, _ in OVERLAYS:
        np.testing.assert_allclose(f(sig), want[name], rtol=1e-14, err_msg=name)


def test_monte_carlo_figures_plot_ecdfs_and_parameter_scatters():
    from anic.results import montecarlo_report as mc

    rng = np.random.default_rng(1)
    rows = []
    for i in range(40):
        status = "diverged" if i in (3, 7) else ("invalid" if i == 9 else "ok")
        r = {k: float(rng.uniform(0.001, 0.03)) if status == "ok" else float("nan") for k in mc.MAIN_METRICS}
        r.update(run=i, status=status, params={"plant.actual.m1": float(rng.uniform(1, 2))})
        rows.append(r)
    succ = [r["status"] == "ok" and r["rms_pos_err_free_m"] <= 0.02 for r in rows]
    figs = dict(mc.build_figures(rows, succ, ["plant.actual.m1"], 0.02, 0.02))
    ok = [r for r in rows if r["status"] == "ok"]
    for key in mc.MAIN_METRICS:
        (line,) = [ln for ln in figs[f"ecdf_{key}.png"].axes[0].get_lines() if ln.get_linestyle() != "--"]
        v = np.sort([r[key] for r in ok])
        np.testing.assert_array_equal(np.asarray(line.get_xdata())[1:], v)
        np.testing.assert_allclose(np.asarray(line.get_ydata()), np.arange(0, v.size + 1) / len(rows))  # of all runs
    ax = figs["scatter_plant.actual.m1.png"].axes[0]
    green, red, div = ax.collections[:3]
    pts = lambda s: [
        (r["params"]["plant.actual.m1"], r["rms_pos_err_free_m"]) for r, q in zip(rows, succ) if q == s and r["status"] == "ok"
    ]
    np.testing.assert_array_equal(green.get_offsets(), pts(True))
    np.testing.assert_array_equal(red.get_offsets(), pts(False))
    np.testing.assert_array_equal(
        np.asarray(div.get_offsets())[:, 0], [rows[3]["params"]["plant.actual.m1"], rows[7]["params"]["plant.actual.m1"]]
    )
