"""The engine's closed loop compiled to C (``backend="c"``, anic.cengine, issue 32).

The C is generated from the engine's own ``_run`` / ``_run_metrics`` (the plant's RK4, the sensors'
random streams, the drive, the observer, the controller, the reference, the contact), so a preset run
through both gives the same signals and metrics to rounding. The reference is the engine's single
run: a vmapped batch lane rounds differently from it (and the contact loop amplifies that), so the
studies compare per run.
"""

from __future__ import annotations

import shutil

import jax
import numpy as np
import pytest

import anic
from anic import cengine, engine
from anic.cli import main
from anic.scenario.specs import parse_spec
from anic.studies.batch import prepare
from anic.studies.montecarlo import read_rows, run_study

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler on PATH")

#: of each signal's peak over the run: equal to rounding where the loop does not amplify it
SIGNAL_RTOL = 1e-9


SPREAD_FACTOR = 30  # how far past the engine's own 1e-15 spread the C may go on a rounding-amplifying loop
ABS_FLOOR = 1e-10  # [SI] what every signal may differ by absolutely


def _compare_runs(
    name: str, duration: float, signal_rtol: float = SIGNAL_RTOL, metric_rtol: float = 1e-9, sensitive_after: float | None = None
):
    """C against the engine: every signal to ``signal_rtol`` of its peak, the weights, the divergence flag
    and the Monte Carlo loop's metrics. ``sensitive_after`` [s]: a loop that amplifies rounding from then
    on (the JAX engine parts from itself there when q0 moves by 1e-15 relative); after it the C may part
    from the engine by no more than 30x what that perturbation parts the engine from itself (the C rounds
    differently at every sample, not once at q0: 10x held until 0.12, the Panda's current-estimate metric
    reached 16x in 0.13). Every signal is also allowed 1e-10 absolute (SI units): a signal that stays near zero
    (0.13's controller network 2, ~1e-4 V) carries the rounding of what it is computed from."""
    m = anic.build(anic.resolve(name, {"simulation.duration": duration}))
    rc = cengine.simulate(m)
    rj = jax.tree_util.tree_map(np.asarray, engine.simulate(m))
    m_p = m.replace(q0=m.q0 * (1 + 1e-15)) if sensitive_after is not None else None
    rp = jax.tree_util.tree_map(np.asarray, engine.simulate(m_p)) if m_p is not None else None
    t = rj.signals["t"]
    early = t < (sensitive_after if sensitive_after is not None else np.inf)
    assert set(rc.signals) == set(rj.signals)
    for k, want in rj.signals.items():
        got = np.asarray(rc.signals[k])
        assert got.shape == want.shape, k
        peak = np.nanmax(np.abs(want)) if np.isfinite(want).any() else 0.0
        assert np.nanmax(np.abs(got - want)[early], initial=0.0) <= signal_rtol * peak + ABS_FLOOR, (name, k)
        if rp is not None:
            spread = np.nanmax(np.abs(rp.signals[k] - want), initial=0.0)
            assert np.nanmax(np.abs(got - want), initial=0.0) <= SPREAD_FACTOR * spread + signal_rtol * peak + ABS_FLOOR, (name, k)
    if rp is None:
        for k, want in rj.weights.items():
            np.testing.assert_allclose(rc.weights[k], want, rtol=1e-6, atol=1e-9 * (np.max(np.abs(want)) + 1e-300), err_msg=k)
    assert bool(rc.diverged) == bool(rj.diverged)
    # the Monte Carlo loop's online metrics against the engine's single run of the same loop
    got_m = cengine.simulate_metrics_batch([m])
    want_m = jax.jit(engine._run_metrics)(m)
    spread_m = jax.jit(engine._run_metrics)(m_p) if m_p is not None else want_m
    for k, w in want_m.items():
        w = float(w)
        g = float(got_m[k][0])
        if np.isnan(w):
            assert np.isnan(g), k
        else:
            tol = SPREAD_FACTOR * abs(float(spread_m[k]) - w) + metric_rtol * abs(w) + 1e-12
            assert abs(g - w) <= tol, (name, k, g, w)


def test_a_case1_run_in_c_is_the_engines():
    _compare_runs("case1", 3.0)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["case2", "case3", "puma3", "planar3", "puma6"])
def test_every_preset_in_c_is_the_engines(name):
    _compare_runs(name, 2.0)


@pytest.mark.slow
def test_the_panda_in_c_is_the_engines_until_its_loop_amplifies_rounding():
    """The Panda's loop amplifies a perturbation ~10x every 17 samples from ~1.3 s on (measured: q0 moved
    by 1e-15 relative parts the engine's u from itself by 4e-13 V at 1.3 s, 3e-8 V at 1.45 s, 0.2 V at
    1.8 s; docs/performance.md): to 1e-9 before 1.25 s, within the engine's own spread after."""
    _compare_runs("panda", 2.0, sensitive_after=1.25)


@pytest.mark.slow
def test_the_realistic_preset_in_c_with_its_random_streams():
    """Encoder quantisation, force noise (XLA's own erf_inv in the C), a filter and a one-sample delay:
    the quantiser turns rounding into whole counts now and then, so the runs part slowly (measured:
    ~1e-9 of a signal's peak after 5 s); over 2 s they agree to 1e-8 and the noise itself exactly."""
    _compare_runs("case1_realistic", 2.0, signal_rtol=1e-8, metric_rtol=1e-6)


def test_anic_run_and_the_cli_take_the_c_backend(tmp_path, capsys):
    cfg = anic.resolve("case1", {"simulation.duration": 3.0})
    res_c = anic.run(config=cfg, backend="c")
    res_j = anic.run(config=cfg)
    assert res_c.backend == "c" and res_j.backend == "jax"
    assert all(not isinstance(v, str) for v in res_c.metrics.values())  # metrics stay numbers
    for k in ("rms_pos_err_free_m", "rms_vel_obs_err_rad_s", "rms_current_obs_err_A", "max_abs_voltage_V"):
        assert res_c.metrics[k] == pytest.approx(res_j.metrics[k], rel=1e-9), k
    assert main(["run", "case1", "--set", "simulation.duration=1.0", "--backend", "c", "--no-figures", "--out", str(tmp_path / "r")]) == 0
    assert '"backend": "c"' in (tmp_path / "r" / "metrics.json").read_text()
    assert "generating the loop's C" in capsys.readouterr().err  # a 1 s run: a structure not built before
    with pytest.raises(anic.ArgumentError, match="`--backend`"):
        anic.run(config=cfg, backend="cuda")
    with pytest.raises(SystemExit) as exc:
        main(["run", "case1", "--backend", "fortran"])
    assert exc.value.code == 2 and "--backend" in capsys.readouterr().err


def test_a_monte_carlo_study_in_c_gives_each_runs_engine_metrics(tmp_path):
    """Four drawn plants through the C study, each against the engine's single run of its model."""
    ov = {"simulation.duration": 2.0}
    logs: list[str] = []
    summary = run_study("case1", ov, runs=4, out=tmp_path / "mc", batch=2, chunk=4, figures=False, backend="c", log=logs.append)
    assert summary["runs"] == 4
    assert any("the C backend" in line for line in logs)
    rows = {r["run"]: r for r in read_rows(tmp_path / "mc")}
    base = anic.resolve("case1", ov)
    specs = [parse_spec(s) for s in base["montecarlo.perturb"]]
    for i in range(4):
        m = prepare(base, specs, base["montecarlo.seed"], i, base["montecarlo.vary_sensor_seed"]).model
        want = jax.jit(engine._run_metrics)(m)
        got = rows[i]
        shared = [k for k in want if k in got]
        assert "rms_pos_err_free_m" in shared and "max_abs_voltage_V" in shared
        for k in shared:
            w = float(want[k])
            assert (np.isnan(w) and np.isnan(got[k])) or got[k] == pytest.approx(w, rel=1e-9, abs=1e-12), (i, k)
    defn = (tmp_path / "mc" / "manifest.json").read_text()
    assert '"backend": "c"' in defn
    with pytest.raises(anic.StudyDirError, match="backend"):  # resumed with the other backend: refused
        run_study("case1", ov, runs=4, out=tmp_path / "mc", batch=2, chunk=4, figures=False, backend="jax")


def test_the_c_refuses_inputs_of_another_shape_and_a_bad_worker_count(monkeypatch, tmp_path):
    m = anic.build(anic.resolve("case1", {"simulation.duration": 3.0}))
    fn, _ = cengine.program(m, "run")  # built by the first test of this file
    leaves, tree = jax.tree_util.tree_flatten(m)
    k = next(i for i, x in enumerate(leaves) if np.ndim(x) >= 1)
    leaves[k] = np.zeros((*np.shape(leaves[k]), 2))
    with pytest.raises(anic.AnicError, match=f"input array {k} has shape"):
        fn(jax.tree_util.tree_unflatten(tree, leaves))
    monkeypatch.setenv("ANIC_C_WORKERS", "two")
    with pytest.raises(anic.ArgumentError, match="ANIC_C_WORKERS"):
        cengine.workers()
    with pytest.raises(anic.ArgumentError, match="ANIC_C_WORKERS"):  # a study refuses it before writing anything
        run_study("case1", {"simulation.duration": 2.0}, runs=2, out=tmp_path / "mc", figures=False, backend="c")
    assert not (tmp_path / "mc").exists()
    monkeypatch.setenv("ANIC_C_WORKERS", "3")
    assert cengine.workers() == 3


@pytest.mark.slow
def test_a_tuning_in_c_scores_the_candidates_as_the_engine_does(tmp_path):
    """``anic tune --backend c``: the same candidates (same seed) scored within the rounding a vmapped
    JAX lane and a single run part by (~1e-4 of a force metric; module docstring)."""
    from anic.studies import tune as tu

    ov = {"simulation.duration": 6.0, "tune.keys": ["controller.Lambda_free=[0.2, 50]"]}
    kw = dict(population=4, draws=2, heldout=2, figures=False, generations=1)
    s_c = tu.tune("case1", ov, out=tmp_path / "c", backend="c", **kw)
    s_j = tu.tune("case1", ov, out=tmp_path / "j", **kw)
    h_c, h_j = tu.read_history(tmp_path / "c"), tu.read_history(tmp_path / "j")
    assert len(h_c) == len(h_j) == 4
    for a, b in zip(h_c, h_j):
        assert a["objective"] == pytest.approx(b["objective"], rel=1e-3)
    assert s_c["before"]["train"]["objective"] == pytest.approx(s_j["before"]["train"]["objective"], rel=1e-3)
    assert '"backend": "c"' in (tmp_path / "c" / "manifest.json").read_text()
    with pytest.raises(anic.ArgumentError, match="`--backend`"):
        tu.tune("case1", ov, out=tmp_path / "x", backend="gpu", **kw)
    assert not (tmp_path / "x").exists()  # refused before anything is written


@pytest.mark.slow
def test_a_comparison_in_c_gives_the_engines_metrics_per_entry():
    """``anic compare --backend c``: each entry (here the ANIC and a baseline of another structure, each
    compiled to its own C) gives the metrics of its JAX run."""
    from anic.studies.compare import compare

    ov = {"simulation.duration": 3.0}
    got = compare("case1", ov, only="anic,impedance_ct", backend="c")
    want = compare("case1", ov, only="anic,impedance_ct")
    assert set(got) == set(want) == {"anic", "impedance_ct"}
    for name in got:
        assert got[name].backend == "c"
        for k in ("rms_pos_err_free_m", "max_abs_voltage_V", "rms_voltage_step_V"):
            assert got[name].metrics[k] == pytest.approx(want[name].metrics[k], rel=1e-9), (name, k)
