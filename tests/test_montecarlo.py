"""Monte Carlo studies (anic.studies.montecarlo, ``anic montecarlo``): spec parsing, per-run draws, chunking
invariance, outputs, invalid samples, resume after a real SIGKILL, and a Dask LocalCluster.

Every simulating test uses the same short scenario and batch width W = 2, so the batched metrics
loop is compiled once in this process (and once more for the noise-flag test, whose static
structure differs)."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from anic.errors import ArgumentError, ConfigError, StudyDirError
from anic.metrics import ONLINE_KEYS
from anic.scenario import specs as sp
from anic.scenario.resolve import resolve
from anic.studies import batch
from anic.studies import montecarlo as mc
from conftest import call_cli

#: 3 s of Case 1 with the wall at x = 0.6 m: a free-space window (t >= 2 s) and a settled contact;
#: without case1's declared perturbation set, so that each test states the perturbations it uses.
SCENARIO = {"simulation.duration": 3.0, "environment.x_e": 0.6, "montecarlo.perturb": []}
SETS = [f"--set={k}={v}" for k, v in SCENARIO.items()]
PERTURB = ["plant.actual.m1*=uniform(-0.3, 0.3)", "initial.q+=normal(0, 0.02, -0.05, 0.05)", "environment.K_e*=uniform(-0.3, 0.3)"]
W = 2
PARAMS = ("plant.actual.m1", "initial.q[0]", "initial.q[1]", "environment.K_e")


def _study(out, runs=6, chunk=2, perturb=PERTURB, overrides=None, **kw):
    kw.setdefault("figures", False)
    return mc.run_study(
        "case1", {**SCENARIO, **(overrides or {})}, runs=runs, out=out, perturb=perturb, chunk=chunk, batch=kw.pop("batch", W), **kw
    )


def _csv(out) -> str:
    return (Path(out) / "runs.csv").read_text()


_call = call_cli


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """6 runs in chunks of 2: the uninterrupted in-process study the others are compared with."""
    out = tmp_path_factory.mktemp("mc") / "ref"
    summary = _study(out, figures=True)
    return out, summary


#: the same study in free space (the wall out of reach): no contact switching, so differently
#: compiled programs (noise path, two devices) must agree to rounding, not to a chaotic 1e-3
FREE = {"environment.x_e": 5.0}


@pytest.fixture(scope="module")
def free_reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("mc") / "free"
    _study(out, overrides=FREE)
    return out


def _agree(a, b, rel):
    """Rows a and b hold the same draws and statuses and metrics equal to ``rel``."""
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        assert {k: ra[k] for k in PARAMS} == {k: rb[k] for k in PARAMS} and ra["status"] == rb["status"]
        for k in ONLINE_KEYS:
            assert rb[k] == pytest.approx(ra[k], rel=rel, abs=1e-15, nan_ok=True), k


# --------------------------------------------------------------------------- specs and draws


@pytest.mark.parametrize(
    "text,key,index,op,dist,args",
    [
        ("plant.actual.m1*=uniform(-0.3,0.3)", "plant.actual.m1", None, "*=", "uniform", (-0.3, 0.3)),
        (" plant.actual.K_T += normal(0, 0.1) ", "plant.actual.K_T", None, "+=", "normal", (0.0, 0.1)),
        ("initial.q[1]=normal(1.0, 0.1, 0.9, 1.2)", "initial.q", 1, "=", "normal", (1.0, 0.1, 0.9, 1.2)),
        ("sensors.force_noise_std=uniform(0, 1e-1)", "sensors.force_noise_std", None, "=", "uniform", (0.0, 0.1)),
    ],
)
def test_parse_spec_accepts_the_documented_forms(text, key, index, op, dist, args):
    s = sp.parse_spec(text)
    assert (s.key, s.index, s.op, s.dist, s.args) == (key, index, op, dist, args)


@pytest.mark.parametrize(
    "text,needle",
    [
        ("plant.actual.m1", "expected KEY*=DIST"),
        ("plant.actual.m1*=gauss(0,1)", "unknown distribution"),
        ("plant.actual.m1*=uniform(0.3,-0.3)", "lo < hi"),
        ("plant.actual.m1*=uniform(0)", "takes 2 arguments"),
        ("plant.actual.m1*=normal(0,1,2)", "2 arguments (mean, std) or 4"),
        ("plant.actual.m1*=normal(0,-1)", "std > 0"),
        ("plant.actual.m1*=normal(0,1,50,60)", "move the bounds"),
        ("plant.actual.m1*=uniform(a,1)", "must be numbers"),
        ("plant.actual.m1*=uniform(nan,1)", "finite"),
        ("plant.actual.m3*=uniform(0,1)", "did you mean `plant.actual.m2`"),
        ("simulation.duration*=uniform(0,1)", "number of samples"),
        ("networks.nodes=uniform(1,2)", "only number and number-list keys"),
        ("reference.path=uniform(1,2)", "only number and number-list keys"),
        ("montecarlo.success_pos_m=uniform(1,2)", "define the study"),
        ("observer.gains[3]+=uniform(0,1)", "0..2"),
        ("plant.actual.m1[0]+=uniform(0,1)", "no elements"),
    ],
)
def test_bad_spec_is_a_config_error_naming_the_spec(text, needle):
    with pytest.raises(ConfigError) as e:
        sp.parse_spec(text)
    assert e.value.key == text and needle in str(e.value)
    assert "\n" not in str(e.value)


def test_draws_depend_only_on_seed_run_and_spec():
    base = resolve("case1", SCENARIO)
    specs = [sp.parse_spec(s) for s in PERTURB]
    a = [sp.sample_run(base, specs, 7, i)[1] for i in range(5)]
    b = [sp.sample_run(base, specs, 7, i)[1] for i in reversed(range(5))][::-1]
    assert a == b  # independent of order and of the other runs
    assert sp.sample_run(base, specs, 8, 0)[1] != a[0]
    # adding a spec leaves the draws of the others unchanged
    more = sp.sample_run(base, specs + [sp.parse_spec("plant.actual.m2*=uniform(-0.1, 0.1)")], 7, 3)[1]
    assert {k: v for k, v in more.items() if k != "plant.actual.m2"} == a[3]
    # semantics: relative error, additive offset (per element, independent, truncated), set
    q0 = base["initial.q"]
    for p in a:
        assert 1.2 * 0.7 <= p["plant.actual.m1"] <= 1.2 * 1.3
        assert all(abs(p[f"initial.q[{j}]"] - q0[j]) <= 0.05 for j in range(2))
        assert p["initial.q[0]"] - q0[0] != p["initial.q[1]"] - q0[1]
    s = sp.parse_spec("environment.K_e=normal(2000, 500, 1900, 2000)")
    x = s.draw(np.random.default_rng(0), 2000)
    assert x.min() >= 1900 and x.max() <= 2000 and 1940 < x.mean() < 1960  # exact truncation, no pile-up at the bounds
    assert np.mean(x == 1900) == 0 and np.mean(x == 2000) == 0


def test_success_criterion_and_nan_windows():
    row = {"status": "ok", "rms_pos_err_free_m": 0.02, "rms_force_err_contact_N": 2.5}
    assert mc.success_of(row, 0.02, 2.5)  # thresholds are inclusive
    assert not mc.success_of({**row, "rms_pos_err_free_m": 0.0201}, 0.02, 2.5)
    assert not mc.success_of({**row, "rms_force_err_contact_N": math.nan}, 0.02, 2.5)  # empty window fails
    assert not mc.success_of({**row, "status": "diverged"}, 0.02, 2.5)
    assert not mc.success_of({**row, "status": "invalid"}, 0.02, 2.5)


# --------------------------------------------------------------------------- studies


@pytest.mark.slow
def test_chunking_does_not_change_any_row(reference, tmp_path):
    ref, _ = reference
    for chunk in (3, 6):
        _study(tmp_path / f"c{chunk}", chunk=chunk)
        assert _csv(tmp_path / f"c{chunk}") == _csv(ref), chunk


@pytest.mark.slow
def test_rows_are_those_of_engine_stack_and_simulate_metrics_batch(reference):
    """The chunk runner is ``simulate_metrics_batch(stack([build(cfg_i), ...]))``: the same numbers."""
    from anic.engine import simulate_metrics_batch, stack

    ref, _ = reference
    base = resolve("case1", SCENARIO)
    study = {"base": base, "perturb": PERTURB, "seed": 0, "runs": 6, "chunk": 2, "batch": W, "vary_sensor_seed": False}
    specs = [sp.parse_spec(p) for p in PERTURB]
    cfgs = [resolve(None, {**base, **sp.sample_run(base, specs, 0, i)[0]}) for i in (2, 3)]
    from anic import build

    out = simulate_metrics_batch(stack([build(c) for c in cfgs]))
    rows = mc.read_rows(ref)[2:4]
    for j, r in enumerate(rows):
        for k in ONLINE_KEYS:
            assert float(out[k][j]) == r[k] or (math.isnan(r[k]) and math.isnan(float(out[k][j]))), k
    again = json.dumps(mc.run_chunk(study, 1))  # NaN is written as NaN: compare the text
    assert again == json.dumps(json.loads((ref / "chunks" / "chunk-00001.json").read_text())["rows"])


def test_outputs(reference):
    out, summary = reference
    rows = mc.read_rows(out)
    assert [r["run"] for r in rows] == list(range(6))
    cols = set(rows[0])
    assert {"run", "success", "status", "diverged", "diverged_at_s", "error", *ONLINE_KEYS} <= cols
    assert {"plant.actual.m1", "initial.q[0]", "initial.q[1]", "environment.K_e"} <= cols
    with open(out / "runs.csv") as f:
        table = list(csv.DictReader(f))
    assert len(table) == 6 and float(table[2]["plant.actual.m1"]) == rows[2]["plant.actual.m1"]
    assert float(table[4]["rms_force_err_contact_N"]) == rows[4]["rms_force_err_contact_N"]
    for r in rows:  # this short scenario has both windows and regulates force
        assert r["status"] == "ok" and math.isfinite(r["rms_pos_err_free_m"]) and math.isfinite(r["rms_force_err_contact_N"])
        assert r["success"] == (r["rms_pos_err_free_m"] <= 0.02 and r["rms_force_err_contact_N"] <= 2.5)
    js = json.loads((out / "summary.json").read_text())
    assert js["success"]["count"] == sum(r["success"] for r in rows) and js["runs"] == 6
    m = js["metrics"]["rms_force_err_contact_N"]
    v = [r["rms_force_err_contact_N"] for r in rows]
    assert m["n"] == 6 and m["max"] == max(v) and m["median"] == pytest.approx(float(np.median(v)))
    assert "Success rate" in (out / "summary.md").read_text()
    # config.toml: the resolved base, version, perturbations and seed; it resolves back to the base
    cfg_text = (out / "config.toml").read_text()
    data = tomllib.loads(cfg_text)
    assert data["anic_version"] and data["montecarlo"]["perturb"] == PERTURB and data["montecarlo"]["seed"] == 0
    assert resolve(out / "config.toml") == resolve("case1", {**SCENARIO, "montecarlo.perturb": PERTURB})
    man = json.loads((out / "manifest.json").read_text())["definition"]
    assert (man["runs"], man["chunk"], man["batch"], man["seed"], man["perturb"]) == (6, 2, W, 0, PERTURB)
    figs = sorted(p.name for p in (out / "figures").iterdir())
    assert "ecdf_rms_pos_err_free_m.png" in figs and "ecdf_rms_force_err_contact_N.png" in figs
    assert {"scatter_plant.actual.m1.png", "scatter_initial.q_0.png", "scatter_initial.q_1.png", "scatter_environment.K_e.png"} <= set(figs)
    assert sorted(p.name for p in (out / "chunks").iterdir()) == [f"chunk-0000{c}.json" for c in range(3)]


def test_invalid_samples_are_recorded_not_resampled(reference, tmp_path):
    ref, _ = reference
    # m1 + U(-2.4, 0): about half of the runs get a negative mass
    logs = []
    _study(tmp_path / "bad", perturb=[*PERTURB, "plant.actual.m1+=uniform(-2.4, 0)"], log=logs.append)
    rows = mc.read_rows(tmp_path / "bad")
    bad = [r for r in rows if r["status"] == "invalid"]
    good = [r for r in rows if r["status"] == "ok"]
    assert bad and good and len(bad) + len(good) == 6
    for r in bad:
        assert r["plant.actual.m1"] <= 0 and "`plant.actual.m1`" in r["error"] and not r["success"]
        assert all(math.isnan(r[k]) for k in ONLINE_KEYS)
    js = json.loads((tmp_path / "bad" / "summary.json").read_text())
    assert js["status"]["invalid"] == len(bad) and js["failure_reasons"]["invalid"] == len(bad)
    # said where a user sees it: the log (stderr of the command) counts them, before and after the study
    said = [m for m in logs if "invalid" in m and f"of {len(rows)} draws are invalid" in m]
    assert said and "`plant.actual.m1`" in said[-1], logs
    # a divergence bound of 1-2 (SI) is left within the first second: diverged runs, recorded with the time
    _study(tmp_path / "div", perturb=[*PERTURB, "simulation.max_state=uniform(1, 2)"])
    rows = mc.read_rows(tmp_path / "div")
    assert all(r["status"] == "diverged" and r["diverged"] and 0 <= r["diverged_at_s"] < 1.0 and not r["success"] for r in rows)
    js = json.loads((tmp_path / "div" / "summary.json").read_text())
    assert js["status"]["diverged"] == 6 and js["success"]["count"] == 0 and js["metrics"]["diverged_at_s"]["n"] == 6
    # a perturbed limit that samples 0 ("no limit") would change the compiled structure: every draw is
    # invalid, so the study stops before it starts, naming the key and the fix, and writes nothing
    with pytest.raises(ConfigError) as e:
        _study(tmp_path / "lim", runs=2, perturb=["actuator.voltage_limit*=uniform(-0.1, 0.1)"])
    assert e.value.key == "actuator.voltage_limit" and "every one of the 2" in str(e.value) and "fix the perturbation set" in str(e.value)
    assert not (tmp_path / "lim").exists()


@pytest.mark.slow
def test_perturbed_noise_key_forces_the_flag_on_without_changing_results(free_reference, tmp_path):
    # base std 0: a relative error keeps it 0, but the noise flag is forced on for every run;
    # noise of std 0 adds exactly 0, so every metric equals the reference's, to rounding (the program
    # with the noise path is compiled, so fused and contracted, differently). In free space, where
    # nothing amplifies rounding, that is 1e-9.
    _study(tmp_path / "n", perturb=[*PERTURB, "sensors.force_noise_std*=uniform(-0.5, 0.5)"], overrides=FREE)
    a, b = mc.read_rows(free_reference), mc.read_rows(tmp_path / "n")
    assert all(rb["sensors.force_noise_std"] == 0.0 for rb in b)
    _agree(a, b, rel=1e-9)
    base = resolve("case1", SCENARIO)
    study = {
        "base": base,
        "perturb": ["sensors.force_noise_std=uniform(0, 0.5)"],
        "seed": 0,
        "runs": 1,
        "chunk": 1,
        "batch": 1,
        "vary_sensor_seed": False,
    }
    d = batch.prepare(study["base"], [sp.parse_spec(s) for s in study["perturb"]], 0, 0)
    assert d.error is None and d.model.sensors.noisy


def test_file_perturbations_are_extended_by_the_cli_and_a_study_needs_one(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('base = "case1"\n[montecarlo]\nperturb = ["plant.actual.m1*=uniform(-0.3, 0.3)"]\nseed = 5\n')
    assert resolve(f)["montecarlo.perturb"] == ["plant.actual.m1*=uniform(-0.3, 0.3)"] and resolve(f)["montecarlo.seed"] == 5
    rc, _, err = _call(["montecarlo", str(tmp_path / "none.toml"), "--runs", "2"])
    assert rc == 2 and err.count("\n") == 1
    rc, _, err = _call(["montecarlo", "case1", "--runs", "2", "--out", str(tmp_path / "o"), "--set", "montecarlo.perturb=[]"])
    assert rc == 2 and "at least one perturbation" in err and err.count("\n") == 1
    rc, _, err = _call(["montecarlo", "case1", "--runs", "2", "--out", str(tmp_path / "o"), "--perturb", "plant.actual.m1*=gauss(0,1)"])
    assert rc == 2 and "`plant.actual.m1*=gauss(0,1)`" in err and err.count("\n") == 1
    f2 = tmp_path / "bad.toml"
    f2.write_text('[montecarlo]\nperturb = ["plant.actual.m1*=uniform(1)"]\n')
    rc, _, err = _call(["montecarlo", str(f2), "--runs", "2", "--out", str(tmp_path / "o")])
    assert rc == 2 and "`montecarlo.perturb`" in err and "uniform(1)" in err
    assert not (tmp_path / "o").exists()
    # the file's perturbation comes first, the CLI's is added
    rc, out, err = _call(
        [
            "montecarlo",
            str(f),
            "--runs",
            "2",
            "--batch",
            "2",
            "--chunk",
            "2",
            "--devices",
            "1",
            "--out",
            str(tmp_path / "s"),
            "--no-figures",
            *SETS[:2],
            "--perturb",
            "environment.K_e*=uniform(-0.1, 0.1)",
        ]
    )
    assert rc == 0, err
    man = json.loads((tmp_path / "s" / "manifest.json").read_text())["definition"]
    assert man["perturb"] == ["plant.actual.m1*=uniform(-0.3, 0.3)", "environment.K_e*=uniform(-0.1, 0.1)"] and man["seed"] == 5
    assert "ETA" in err and "Success rate" in out


@pytest.mark.slow
def test_the_paper_cases_declare_a_default_perturbation_set(tmp_path):
    """`anic montecarlo case1 --runs N` needs no --perturb: case1 (and case2, case3, built on it) declare
    a set; each declared parameter becomes a column of runs.csv, sampled within its stated range."""
    declared = resolve("case1")["montecarlo.perturb"]
    assert len(declared) >= 5 and all(resolve(c)["montecarlo.perturb"] == declared for c in ("case2", "case3"))
    assert resolve("case1")["force.amplitude"] == 0.0 and resolve("case2")["force.amplitude"] == 20.0  # still Case 1 and 2
    rc, out, err = _call(
        [
            "montecarlo",
            "case1",
            "--runs",
            "2",
            "--batch",
            "2",
            "--chunk",
            "2",
            "--devices",
            "1",
            "--out",
            str(tmp_path / "d"),
            "--no-figures",
            "--set",
            "simulation.duration=0.5",
        ]
    )
    assert rc == 0, err
    man = json.loads((tmp_path / "d" / "manifest.json").read_text())["definition"]
    assert man["perturb"] == declared and "Success rate" in out
    header = _csv(tmp_path / "d").splitlines()[0].split(",")
    assert "plant.actual.m1" in header and "environment.K_e" in header
    m1 = [float(r["plant.actual.m1"]) for r in mc.read_rows(tmp_path / "d")]
    assert all(1.2 * 0.7 <= v <= 1.2 * 1.3 for v in m1) and m1[0] != m1[1]


def test_resume_skips_finished_chunks_and_refuses_another_study(reference, tmp_path):
    ref, _ = reference
    out = tmp_path / "r"
    _study(out)
    (out / "chunks" / "chunk-00001.json").unlink()
    before = (out / "chunks" / "chunk-00000.json").stat().st_mtime_ns
    logs = []
    _study(out, log=logs.append)
    assert any("2 of 3 chunks already done" in s for s in logs)
    assert (out / "chunks" / "chunk-00000.json").stat().st_mtime_ns == before
    assert _csv(out) == _csv(ref)
    for kw in ({"seed": 1}, {"runs": 7}, {"chunk": 3}, {"perturb": PERTURB[:2]}, {"overrides": {"environment.K_e": 2100.0}}):
        with pytest.raises(StudyDirError) as e:
            _study(out, **kw)
        assert e.value.path == str(out) and "--out" in str(e.value) and "different study" in str(e.value)
    # success thresholds are not part of the definition: the summary is simply recomputed
    s = _study(out, overrides={"montecarlo.success_force_N": 1e-6})  # below any run
    assert s["success"]["count"] == 0 and s["failure_reasons"]["force_above_threshold"] == 6
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "metrics.json").write_text("{}")
    with pytest.raises(StudyDirError, match="no manifest.json"):
        _study(tmp_path / "x")


@pytest.mark.slow
def test_sigkill_mid_study_then_resume_equals_uninterrupted(tmp_path):
    """A real ``kill -9`` of ``python -m anic.cli montecarlo`` after its first chunk file appears."""
    runs, chunk = 40, 2
    out = tmp_path / "k"
    argv = [
        sys.executable,
        "-m",
        "anic.cli",
        "montecarlo",
        "case1",
        "--runs",
        str(runs),
        "--chunk",
        str(chunk),
        "--batch",
        str(W),
        "--devices",
        "1",
        "--out",
        str(out),
        "--no-figures",
        *SETS,
        *[f"--perturb={p}" for p in PERTURB],
    ]
    env = {**os.environ, "ANIC_CACHE_DIR": str(tmp_path / "cache")}  # the rerun loads the compiled loop from here
    p = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    first = out / "chunks" / "chunk-00000.json"
    t0 = time.monotonic()
    while not first.exists():
        assert p.poll() is None, p.stderr.read().decode()
        assert time.monotonic() - t0 < 120, "no chunk written"
        time.sleep(0.002)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    p.stderr.close()
    assert p.returncode == -signal.SIGKILL
    done = sorted((out / "chunks").glob("chunk-*.json"))
    assert 1 <= len(done) < runs // chunk, "the kill came after the study had finished"
    assert not (out / "runs.parquet").exists()
    saved = {q.name: q.read_bytes() for q in done}
    for q in done:  # every file there is a complete chunk
        assert len(json.loads(q.read_text())["rows"]) == chunk
    r = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"{len(done)} of {runs // chunk} chunks already done" in r.stderr
    assert all((out / "chunks" / n).read_bytes() == b for n, b in saved.items())  # finished chunks untouched
    _study(tmp_path / "u", runs=runs, chunk=8)  # uninterrupted, in-process, other chunking
    assert _csv(out) == _csv(tmp_path / "u")


@pytest.mark.slow
@pytest.mark.parametrize("processes", [False, True], ids=["thread-worker", "process-worker"])
def test_dask_local_cluster_gives_the_in_process_rows(reference, tmp_path, processes):
    """Chunks as tasks on a loopback-only LocalCluster (TCP on 127.0.0.1; the task and its rows are
    serialised); the rows equal the in-process study's. The process worker compiles the loop itself."""
    distributed = pytest.importorskip("dask.distributed")
    ref, _ = reference
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=processes, host="127.0.0.1", protocol="tcp://", dashboard_address=None
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        logs = []
        _study(tmp_path / "d", scheduler=cluster.scheduler_address, log=logs.append)
    assert _csv(tmp_path / "d") == _csv(ref)
    assert any("ETA" in s for s in logs)
    if not processes:
        with pytest.raises(ArgumentError) as e:
            _study(tmp_path / "d2", scheduler="tcp://127.0.0.1:1", scheduler_timeout=1.0)
        assert e.value.name == "--scheduler" and "cannot connect" in str(e.value)


@pytest.mark.slow
def test_two_host_devices(free_reference, tmp_path):
    """``--devices 2`` (XLA_FLAGS=--xla_force_host_platform_device_count=2, set by the command): two groups
    of W lanes per call, one per device. Chunking still changes nothing; the draws are those of one
    device, and the metrics agree with it to rounding (the sharded program rounds differently in
    rare lanes, which is why the device count is part of the study definition; in free space
    nothing amplifies that, so 1e-9)."""
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"} | {"ANIC_CACHE_DIR": str(tmp_path / "cache")}
    sets = [*SETS, *[f"--set={k}={v}" for k, v in FREE.items()]]
    for chunk in (4, 2):
        argv = [
            sys.executable,
            "-m",
            "anic.cli",
            "montecarlo",
            "case1",
            "--runs",
            "6",
            "--chunk",
            str(chunk),
            "--batch",
            str(W),
            "--devices",
            "2",
            "--out",
            str(tmp_path / f"dev{chunk}"),
            "--no-figures",
            *sets,
            *[f"--perturb={p}" for p in PERTURB],
        ]
        r = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        assert "2 devices" in r.stderr
    assert _csv(tmp_path / "dev4") == _csv(tmp_path / "dev2")
    _agree(mc.read_rows(free_reference), mc.read_rows(tmp_path / "dev4"), rel=1e-9)
    with pytest.raises(ArgumentError) as e:  # this process has one CPU device
        _study(tmp_path / "dev1", devices=2)
    assert e.value.name == "--devices" and "xla_force_host_platform_device_count=2" in str(e.value)


def test_a_study_says_when_the_reference_stays_short_of_the_drawn_wall(reference, free_reference, tmp_path):
    """reference_depth_m: how deep the reference goes past the actual (drawn) wall; a run whose reference never
    reaches the depth at which that wall holds controller.contact_force_on asks for no contact, and the study says
    so (summary, summary.md, a line for the log); the draws that press the wall are not flagged."""
    near = mc.read_rows(reference[0])
    assert all(r["reference_reaches_wall"] and r["reference_depth_m"] > 0.05 for r in near)
    far = mc.read_rows(free_reference)
    assert all(not r["reference_reaches_wall"] and r["reference_depth_m"] < -1.0 for r in far)
    # the depth follows each run's drawn wall: x_e moved by dx moves the depth by -dx
    lines: list[str] = []
    s = _study(tmp_path / "s", runs=2, chunk=2, perturb=["environment.x_e+=uniform(0.0, 0.1)"], log=lines.append)
    rows = mc.read_rows(tmp_path / "s")
    for r in rows:
        assert r["reference_depth_m"] == pytest.approx(near[0]["reference_depth_m"] - (r["environment.x_e"] - 0.6), abs=2e-3)
    assert s["reference_short_of_wall"]["runs"] == 0 and not any("SHORT OF THE DRAWN WALL" in line for line in lines)
    # a metric the task has not by design (case1: no orientation, no t2) is never reported empty
    assert s["empty_metrics"] == [] and not any("EMPTY" in line for line in lines)
    lines.clear()
    s = _study(tmp_path / "f", runs=2, chunk=2, perturb=["environment.K_e*=uniform(-0.1, 0.1)"], overrides=FREE, log=lines.append)
    assert s["reference_short_of_wall"]["runs"] == 2 and any(
        "2 of 2 runs the reference stays SHORT OF THE DRAWN WALL" in line for line in lines
    )
    assert "ask for no contact" in (tmp_path / "f" / "summary.md").read_text()
    # a study that measured nothing in contact says so (issue 31): the summary, summary.md, one log line per metric
    assert "rms_force_err_contact_N" in s["empty_metrics"] and "rms_pos_err_free_m" not in s["empty_metrics"]
    assert any(line.startswith("montecarlo: rms_force_err_contact_N is EMPTY in every run") for line in lines)
    assert "Empty in every run" in (tmp_path / "f" / "summary.md").read_text()
