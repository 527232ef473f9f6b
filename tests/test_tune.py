"""Gain tuning (anic.studies.tune, ``anic tune``): the search space and objective, a search that must
find a gain, the outputs, resume and reproducibility, and bad input.

Every simulating test uses 6 s of Case 1 (a free-space window from 2 s and a settled contact from
~4.2 s) and the same batch shape (population 4 x 2 draws = 8 lanes), so the batched loop is
compiled once in this process."""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest

import anic
from anic.errors import ConfigError, StudyDirError
from anic.scenario.resolve import resolve
from anic.scenario.specs import parse_dimension
from anic.studies import tune as tu
from conftest import call_cli

SCENARIO = {"simulation.duration": 6.0}
TINY = dict(population=4, draws=2, heldout=2, figures=False)


# --------------------------------------------------------------------------- search space


@pytest.mark.parametrize(
    "text, problem",
    [
        ("controller.K_c1", "expected KEY=[lo, hi]"),
        ("controller.K_c1=[10]", "expected KEY=[lo, hi]"),
        ("controller.K_c1=[10, 1]", "lo < hi"),
        ("controller.K_c1*=[0, 10]", "factor's bounds must be > 0"),
        ("controller.K_c1=[a, 10]", "must be numbers"),
        ("controller.K_cl=[1, 10]", "did you mean"),  # a near miss is named
        ("simulation.dt=[1e-4, 1e-3]", "number of samples"),
        ("networks.nodes=[5, 40]", "int"),
        ("tune.quantile=[0.5, 0.9]", "define the search"),
        ("controller.rho_c1[0]=[1, 10]", "holds one number, it has no elements to index"),
    ],
)
def test_bad_dimensions_are_refused_naming_the_entry(text, problem):
    with pytest.raises(ConfigError) as e:
        tu.parse_dimension(text)
    assert problem in str(e.value) and "\n" not in str(e.value)


def test_unit_box_maps_to_the_bounds_on_a_log_scale():
    d = tu.parse_dimension("controller.K_c1*=[0.1, 10]")
    assert d.factor and d.log and d.index is None
    assert d.from_unit(0.0) == pytest.approx(0.1) and d.from_unit(1.0) == pytest.approx(10.0)
    assert d.from_unit(0.5) == pytest.approx(1.0)  # the geometric mean
    assert d.to_unit(1.0) == pytest.approx(0.5) and d.to_unit(1e6) == 1.0  # clipped
    lin = tu.parse_dimension("plant.friction.v_smooth=[-1, 1]")
    assert not lin.log and lin.from_unit(0.75) == pytest.approx(0.5) and lin.to_unit(0.5) == pytest.approx(0.75)


def test_candidate_keys_factor_element_and_value():
    cfg = resolve("puma3")
    dims = [
        tu.parse_dimension(t)
        for t in ("controller.Lambda_contact*=[0.1, 10]", "controller.K_c1[1]=[100, 10000]", "controller.rho_c2=[1, 100]")
    ]
    u = np.array([dims[0].to_unit(2.0), dims[1].to_unit(500.0), dims[2].to_unit(7.0)])
    ov = tu.candidate_overrides(dims, cfg, u)
    # a factor keeps the per-axis units of a mixed key (m/(N s) on the normal, 1/s along the table)
    assert ov["controller.Lambda_contact"] == pytest.approx([2 * x for x in cfg["controller.Lambda_contact"]])
    assert ov["controller.K_c1"] == pytest.approx([cfg["controller.K_c1"][0], 500.0, cfg["controller.K_c1"][2]])
    assert ov["controller.rho_c2"] == pytest.approx(7.0)
    assert all(tu.start(d, cfg) == pytest.approx(x) for d, x in zip(dims, (1.0, 2000.0, 2.0)))


def test_default_sets_leave_out_switched_off_terms_and_fit_each_controller():
    keys, notes = tu.default_keys(resolve("case1_realistic"))  # tau_velocity = 0 there
    assert not any(k.startswith("controller.tau_velocity") for k in keys) and any("tau_velocity" in n for n in notes)
    assert any(k.startswith("observer.gains") for k in keys)
    for kind in ("impedance_ct", "hybrid_pi", "anic_hgo"):
        keys, _ = tu.default_keys(resolve("case1", {"controller.kind": kind}))
        assert "baselines.hgo_pole=[15, 400]" in keys and not any(k.startswith("observer.") for k in keys)
        assert (kind == "anic_hgo") == any(k.startswith("controller.K_c1") for k in keys)
    # every default dimension is a valid entry and contains the scenario's own setting
    cfg = resolve("case1")
    for texts in (e.tune for _, e in anic.CONTROLLERS.items()):
        for t in texts:
            d = tu.parse_dimension(t)
            assert d.lo <= tu.start(d, {**cfg, "controller.Lambda_free": [10.0, 10.0]}) <= d.hi, t


# --------------------------------------------------------------------------- objective


def _row(status="ok", **kw):
    from anic.metrics import ONLINE_KEYS

    r = {k: 0.0 for k in ONLINE_KEYS}
    r.update(status=status, diverged=status == "diverged", diverged_at_s=math.nan, voltage_excess=0.0)
    r.update(kw)
    return r


def test_score_weights_scales_and_penalties():
    cfg = resolve("case1")  # success thresholds 0.02 m, 2.5 N
    w = tu.parse_weights(["rms_pos_err_free_m=1", "rms_force_err_contact_N=2", "rms_voltage_step_V=0.5"])
    s = tu.score(_row(rms_pos_err_free_m=0.01, rms_force_err_contact_N=1.25, rms_voltage_step_V=2.0), cfg, w, pose=False)
    assert s == pytest.approx(0.5 + 1.0 + 1.0)
    P = cfg["tune.divergence_penalty"]
    early, late = (tu.score(_row("diverged", diverged_at_s=t), cfg, w, False) for t in (0.1, 40.0))
    assert P < late < early <= 2 * P  # diverging later is better, and worse than any finished run
    assert tu.score(_row(rms_force_err_contact_N=math.nan), cfg, w, False) == P  # no contact window: cannot pass
    assert tu.score(_row("invalid"), cfg, w, False) == P
    # the orientation term counts in a pose task only
    wo = tu.parse_weights(["rms_pos_err_free_m=1", "rms_orient_err_free_rad=1"])
    assert tu.score(_row(rms_orient_err_free_rad=math.nan), cfg, wo, pose=False) == 0.0
    assert tu.score(_row(rms_orient_err_free_rad=0.02), cfg, wo, pose=True) == pytest.approx(2.0)
    assert tu.aggregate(np.arange(11.0), 0.9) == pytest.approx(9.0)


def test_voltage_excess_counts_above_the_limit():
    cfg = resolve("case1", {"tune.voltage_limit": 50.0})
    assert tu.voltage_excess(_row(max_abs_voltage_V=75.0), cfg) == pytest.approx(0.5)
    assert tu.voltage_excess(_row(max_abs_voltage_V=40.0), cfg) == 0.0
    assert tu.voltage_excess(_row(max_abs_voltage_V=75.0), resolve("case1")) == 0.0  # no limit known: no term
    sat = resolve("case1_realistic")  # the actuator's 48 V: the saturated fraction counts
    assert tu.voltage_excess(_row(max_abs_voltage_V=48.0, saturated_fraction=0.25), sat) == pytest.approx(0.25)


@pytest.mark.parametrize(
    "terms, problem",
    [
        (["rms_pos_err=1"], "did you mean 'rms_pos_err_free_m'"),
        (["rms_pos_err_x_free_m=1"], "did you mean 'rms_pos_err_n_free_m'"),  # 0.5's name points to its new one
        (["rms_pos_err_free_m"], "METRIC=WEIGHT"),
        (["rms_pos_err_free_m=-1"], ">= 0"),
        (["rms_pos_err_free_m=x"], "number"),
        (["rms_pos_err_free_m=0"], "weight > 0"),
    ],
)
def test_bad_weights_are_refused(terms, problem):
    with pytest.raises(ConfigError) as e:
        resolve("case1", {"tune.weights": terms})
    assert problem in str(e.value) and "tune.weights" in str(e.value)


# --------------------------------------------------------------------------- searches


@pytest.fixture(scope="module")
def detuned(tmp_path_factory):
    """Case 1 with Λ in free space detuned 20x down (0.5 1/s: the arm lags the circle by ~2 cm); the
    search may move Λ_free only. 3 generations."""
    out = tmp_path_factory.mktemp("tune") / "detuned"
    ov = {**SCENARIO, "controller.Lambda_free": [0.5, 0.5], "tune.keys": ["controller.Lambda_free=[0.2, 50]"], "tune.sigma": 0.3}
    s = tu.tune("case1", ov, out=out, generations=4, **TINY)
    return out, ov, s


def test_a_detuned_gain_is_found_again(detuned):
    """The search must raise Λ_free: the objective falls well below the detuned scenario's, and the gain
    it picks is far above 0.5 1/s (a search that maximised, or did not apply the candidate, fails)."""
    out, ov, s = detuned
    before, after = s["before"]["train"], s["after"]["train"]
    assert after["objective"] < 0.5 * before["objective"]
    assert after["rms_pos_err_free_m_p90"] < 0.5 * before["rms_pos_err_free_m_p90"]
    k = s["best"]["overrides"]["controller.Lambda_free"]
    assert k[0] == k[1] and k[0] > 3.0
    hist = tu.read_history(out)
    assert len(hist) == 4 * 4 and min(h["objective"] for h in hist) == pytest.approx(after["objective"])
    # the population moves toward the good gains (a search that climbed would drift away from them)
    med = [np.median([h["objective"] for h in hist if h["generation"] == g]) for g in (1, 4)]
    assert med[1] < 0.7 * med[0], med


def test_outputs_tuned_toml_runs_the_best_candidate(detuned, tmp_path):
    out, ov, s = detuned
    for name in ("tuned.toml", "report.md", "history.parquet", "tune.json", "manifest.json", "state.npz"):
        assert (out / name).is_file(), name
    cfg = resolve(out / "tuned.toml")
    want = resolve("case1", {**ov, **s["best"]["overrides"], "tune.population": 4, "tune.draws": 2, "tune.heldout": 2})
    assert cfg == want  # base = case1 + --set keys + the tuning's settings + tuned keys
    assert tomllib.loads((out / "tuned.toml").read_text())["base"] == "case1"
    js = json.loads((out / "tune.json").read_text())
    assert js["after"]["train"]["objective"] == pytest.approx(s["after"]["train"]["objective"])
    rep = (out / "report.md").read_text()
    assert "held-out" in rep and "`controller.Lambda_free`" in rep and "Wilson" in rep
    # the report's success counts are those of the criterion on the stored rows
    st = tu.read_state(out)
    assert len(st["best_heldout"]) == 2 and s["after"]["heldout"]["runs"] == 2
    # the held-out plants are other draws than the training ones
    key = "rms_pos_err_free_m"
    assert {r[key] for r in st["base_heldout"]}.isdisjoint({r[key] for r in st["base_train"]})
    assert {r[key] for r in st["best_heldout"]}.isdisjoint({r[key] for r in st["best"]["rows"]})


def test_same_seed_same_result_and_resume_goes_on(detuned, tmp_path):
    """2 generations, then a second invocation to 3, gives the 3-generation search exactly."""
    out0, ov, s0 = detuned
    out = tmp_path / "resumed"
    tu.tune("case1", ov, out=out, generations=2, **TINY)
    logs = []
    s = tu.tune("case1", ov, out=out, generations=4, log=logs.append, **TINY)
    assert any("resuming" in x for x in logs)
    assert s["best"]["overrides"] == s0["best"]["overrides"]
    assert s["after"]["train"]["objective"] == s0["after"]["train"]["objective"]
    assert [h["objective"] for h in tu.read_history(out)] == [h["objective"] for h in tu.read_history(out0)]
    # a different definition in the same directory is refused
    with pytest.raises(StudyDirError, match="different tuning"):
        tu.tune("case1", ov, out=out, generations=4, **{**TINY, "draws": 3})


def test_the_state_is_data_and_resumes_bit_for_bit(detuned, tmp_path):
    """issue 31, point 5: DIR/state.npz holds numbers and JSON only (np.load refuses pickled objects: it
    loads with allow_pickle=False), and the optimiser it puts back is the saved one bit for bit."""
    out, ov, s = detuned
    assert not (out / "state.pkl").exists()
    with np.load(out / "state.npz", allow_pickle=False) as z:
        assert all(z[k].dtype != object for k in z.files)
    st = tu.read_state(out)
    opt = tu._load_opt(st["opt"])
    again = tu.read_state(out)["opt"]
    for k, v in again["attrs"].items():
        a = getattr(opt, k)
        assert type(a) is type(v) and (v is None or np.array_equal(a, v, equal_nan=np.asarray(v).dtype.kind == "f")), k
    assert [h["objective"] for h in st["history"]] == [h["objective"] for h in tu.read_history(out)]
    assert isinstance(st["final_for"], tuple)
    # a tuple, a numpy scalar and NaN come back as they went
    from anic.studies import store

    tree = {"t": (1, 2.5), "f": np.float32(0.1), "nan": math.nan, "a": np.arange(3, dtype=np.uint32)}
    (tmp_path / "x.npz").write_bytes(store.dump_data(tree))
    back = store.load_data(tmp_path / "x.npz")
    assert back["t"] == (1, 2.5) and back["f"].dtype == np.float32 and back["f"] == np.float32(0.1) and math.isnan(back["nan"])
    assert back["a"].dtype == np.uint32 and back["a"].tolist() == [0, 1, 2]
    with pytest.raises(TypeError):
        store.dump_data({"o": object()})


def test_no_pickle_load_in_the_package():
    """Nothing anic reads back from a directory is executable: no pickle (or dill, or allow_pickle=True) load in src/anic."""
    from pathlib import Path

    root = Path(anic.__file__).parent
    bad = [
        f"{p.relative_to(root)}:{i}"
        for p in root.rglob("*.py")
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if any(s in line for s in ("pickle.load", "pickle.Unpickler", "dill.load", "allow_pickle=True", "import pickle", "cloudpickle"))
    ]
    assert not bad, bad


def test_nothing_better_keeps_the_scenario(tmp_path):
    """A space that holds only worse gains (Λ_free far below the paper's 10 1/s): tuned.toml keeps the scenario's
    gains and says so; the incumbent is never worse than the start."""
    out = tmp_path / "worse"
    s = tu.tune("case1", {**SCENARIO, "tune.keys": ["controller.Lambda_free=[0.2, 0.5]"]}, out=out, generations=1, **TINY)
    assert s["best"]["overrides"] == {} and s["after"]["train"] == s["before"]["train"]
    assert "holds them unchanged" in (out / "tuned.toml").read_text()
    assert resolve(out / "tuned.toml")["controller.Lambda_free"] == [10.0, 10.0]


def test_a_time_budget_stops_before_the_next_generation_would_overrun(tmp_path, monkeypatch):
    """--minutes: on a clock that advances 1 s per reading, the base evaluation and the first generation
    leave 5 s spent of a 6 s budget; a second generation (1 s) and the held-out call (1 s) would not fit."""
    import types

    clock = iter(range(10**6))
    monkeypatch.setattr(tu, "time", types.SimpleNamespace(perf_counter=lambda: float(next(clock))))
    ov = {**SCENARIO, "tune.keys": ["controller.Lambda_free*=[0.5, 2]"]}
    assert tu.tune("case1", ov, out=tmp_path / "m", minutes=0.1, **TINY)["generations"] == 1
    assert tu.tune("case1", ov, out=tmp_path / "n", minutes=0.2, **TINY)["generations"] == 3


# --------------------------------------------------------------------------- the command


@pytest.mark.parametrize(
    "argv, text",
    [
        (["tune", "case1", "--minutes", "0"], "--minutes"),
        (["tune", "case1", "--generations", "0"], "--generations"),
        (["tune", "case1", "--minutes", "1", "--generations", "2"], "not allowed with"),
        (["tune", "case1", "--controller", "pid"], "--controller"),
        (["tune", "case1", "--set", "tune.keys=['controller.K_c1=[5]']"], "tune.keys"),
        (["tune", "case1", "--set", "tune.population=1"], "tune.population"),
        (["tune", "case1", "--population", "3", "--draws", "3", "--devices", "2"], "--devices"),
        # issue 31: an objective term the task has not (case1: planar, no t2) names the metric
        (
            ["tune", "case1", "--devices", "1", "--set", "tune.weights=['rms_pos_err_t2_free_m=1']"],
            "rms_pos_err_t2_free_m is not a metric of this task",
        ),
        (
            ["tune", "case1", "--devices", "1", "--set", "tune.weights=['rms_orient_err_free_rad=1']"],
            "rms_orient_err_free_rad is not a metric",
        ),
    ],
)
def test_bad_input_one_line_exit_2(argv, text, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = call_cli(argv + ["--out", str(tmp_path / "o")])
    assert rc == 2 and out == "" and len(err.strip().splitlines()) == 1 and text in err, err
    assert not (tmp_path / "o").exists()


def test_a_tuning_that_measures_nothing_stops_naming_the_metric(tmp_path, monkeypatch):
    """issue 31: the wall out of reach, so no run has a contact window: the scenario's own gains score the
    penalty on every draw; the command stops with one line naming the metric, exit 2, nothing written."""
    monkeypatch.chdir(tmp_path)
    argv = ["tune", "case1", "--set", "simulation.duration=6.0", "--set", "environment.x_e=5.0", "--population", "4"]
    argv += ["--draws", "2", "--heldout", "2", "--generations", "1", "--devices", "1", "--no-figures", "--out", str(tmp_path / "o")]
    rc, out, err = call_cli(argv)
    err = err.strip().splitlines()[-1]  # after the progress lines: the error, one line
    assert rc == 2 and err.startswith("anic: error: `tune.weights`"), err
    assert "rms_force_err_contact_N is empty in every run of the scenario's own gains" in err and "penalty" in err, err
    assert not (tmp_path / "o").exists()


def test_candidates_or_held_out_draws_that_measure_nothing_are_found():
    """The rule behind the stop, on rows: a weighted metric NaN in every simulated row (diverged and invalid
    rows have no metrics and do not count); one row with a number is enough; orientation skipped off a pose task."""
    nan, w = math.nan, {"rms_pos_err_free_m": 1.0, "rms_force_err_contact_N": 1.0, "rms_orient_err_free_rad": 1.0}
    ok = lambda f: {"status": "ok", "rms_pos_err_free_m": 0.01, "rms_force_err_contact_N": f, "rms_orient_err_free_rad": nan}  # noqa: E731
    div = {"status": "diverged", "rms_pos_err_free_m": nan, "rms_force_err_contact_N": nan, "rms_orient_err_free_rad": nan}
    assert tu._unmeasured([ok(nan), ok(nan), div], w, pose=False) == "rms_force_err_contact_N"
    assert tu._unmeasured([ok(nan), ok(0.3)], w, pose=False) is None
    assert tu._unmeasured([ok(0.3)], w, pose=True) == "rms_orient_err_free_rad"
    assert tu._unmeasured([div], w, pose=False) is None  # nothing simulated to judge: the divergence rule scores it
    with pytest.raises(ConfigError, match="rms_force_err_contact_N is empty in every run of generation 3"):
        tu._check_measures([ok(nan)], w, False, "generation 3's 4 candidates", 1000.0)


def test_the_command_writes_a_tuning_that_anic_run_takes(tmp_path, monkeypatch):
    monkeypatch.setenv("ANIC_CACHE_DIR", "off")
    out = tmp_path / "t"
    argv = [
        "tune",
        "case1",
        "--set",
        "simulation.duration=6.0",
        "--set",
        "tune.keys=['controller.Lambda_free*=[0.5, 2]']",
        "--generations",
        "1",
        "--population",
        "4",
        "--draws",
        "2",
        "--heldout",
        "2",
        "--devices",
        "1",
        "--out",
        str(out),
    ]
    rc, stdout, err = call_cli(argv)
    assert rc == 0, err
    assert stdout.startswith("# anic tune: anic") and "ETA" in err  # the report; plain progress lines (not a terminal)
    assert (out / "convergence.png").stat().st_size > 5000
    rc, stdout, err = call_cli(["run", str(out / "tuned.toml"), "--out", str(tmp_path / "run"), "--no-figures"])
    assert rc == 0, err
    assert json.loads(stdout)["rms_pos_err_free_m"] < 0.02
    # without --out: out/tune_<scenario>_<controller> in the current directory
    monkeypatch.chdir(tmp_path)
    rc, _, err = call_cli([a for a in argv if a not in ("--out", str(out))] + ["--controller", "anic", "--no-figures"])
    assert rc == 0, err
    assert (tmp_path / "out" / "tune_case1_anic" / "tuned.toml").is_file()


@pytest.mark.slow
def test_sigkill_mid_search_then_resume_equals_uninterrupted(detuned, tmp_path):
    """A real ``kill -9`` of ``python -m anic.cli tune`` once a generation is saved; the rerun goes on
    from the saved state and ends with the uninterrupted in-process search's candidates."""
    import os
    import signal
    import subprocess
    import sys
    import time

    _, ov, _ = detuned
    G = 8
    out = tmp_path / "k"
    sets = [f"--set={k}={json.dumps(v)}" for k, v in ov.items()]
    argv = [
        sys.executable,
        "-m",
        "anic.cli",
        "tune",
        "case1",
        *sets,
        "--generations",
        str(G),
        "--population",
        "4",
        "--draws",
        "2",
        "--heldout",
        "2",
        "--devices",
        "1",
        "--no-figures",
        "--out",
        str(out),
    ]
    env = {**os.environ, "ANIC_CACHE_DIR": str(tmp_path / "cache")}
    p = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    t0 = time.monotonic()
    while True:
        assert p.poll() is None, p.stderr.read().decode()
        assert time.monotonic() - t0 < 180, "no generation saved"
        try:
            if tu.read_state(out)["generation"] >= 1:
                break
        except (OSError, ValueError, KeyError):
            pass
        time.sleep(0.002)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    p.stderr.close()
    done = tu.read_state(out)["generation"]
    assert 1 <= done < G and not (out / "report.md").exists(), "the kill came after the search had finished"
    r = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"resuming {out} after generation {done}" in r.stderr
    ref = tu.tune("case1", ov, out=tmp_path / "u", generations=G, **TINY)
    assert [h["objective"] for h in tu.read_history(out)] == [h["objective"] for h in tu.read_history(tmp_path / "u")]
    assert json.loads((out / "tune.json").read_text())["best"]["overrides"] == ref["best"]["overrides"]


# --------------------------------------------------------------------------- the light arm (issue 12's "done when")


@pytest.mark.slow
def test_the_light_arm_diverges_with_the_papers_gains_and_runs_with_the_tuned_ones():
    """light_arm: the paper's gains diverge within 0.1 s; the gains `anic tune light_arm --minutes 10`
    found (docs/tuned/light_arm_anic/tuned.toml, base = the preset) run its 50 s within 10 mm / 1.5 N."""
    from pathlib import Path

    import anic

    assert anic.run("light_arm", {"simulation.duration": 0.3}).metrics["diverged_at_s"] < 0.1
    tuned = Path(__file__).resolve().parents[1] / "docs" / "tuned" / "light_arm_anic" / "tuned.toml"
    m = anic.run(tuned).metrics
    assert not m["diverged"] and m["contact_entries"] >= 3
    assert m["rms_pos_err_free_m"] <= 0.01 and m["rms_force_err_contact_N"] <= 1.5


def test_the_default_space_leaves_out_what_the_contact_law_does_not_read():
    """A gain of another contact law is a dimension the runs cannot feel: under the default law (robust) the
    stiffness law's force integral is not tuned, under the stiffness law it is, and the printed law reads
    neither it nor the contact velocity's tau_velocity; each omission is said in the notes."""
    from anic.studies.tune import default_keys

    def space(law):
        keys, notes = default_keys(resolve("case1", {"controller.force_law": law}))
        return {parse_dimension(k).key for k in keys}, notes

    robust, notes = space("robust")
    assert "controller.force_integral" not in robust and "controller.tau_velocity" in robust
    assert any("controller.force_integral is not read by the contact law 'robust'" in n for n in notes)
    stiffness, _ = space("stiffness")
    assert {"controller.force_integral", "controller.tau_velocity"} <= stiffness
    printed, _ = space("printed")
    assert not {"controller.force_integral", "controller.tau_velocity"} & printed and "controller.K_c1" in printed
