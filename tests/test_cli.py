"""The ``anic`` command: exit codes, one-line errors, ``presets``, ``config`` and a short ``run``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import anic
from anic import metrics as metrics_mod
from anic.engine import SIGNALS
from anic.scenario.resolve import resolve
from anic.scenario.schema import FIXES, PRESETS, SCHEMA
from conftest import SHORT_DURATION, call_cli

METRIC_KEYS = [
    "rms_pos_err_free_m",
    "rms_force_err_contact_N",
    "max_abs_force_err_contact_N",
    "rms_pos_err_t_contact_m",
    "peak_contact_force_N",
    "contact_time_s",
    "rms_vel_obs_err_rad_s",
    "rms_current_obs_err_A",
    "max_abs_voltage_V",
    "max_abs_current_A",
    "diverged",
    "diverged_at_s",
    "wall_time_s",
    "compile_time_s",
]


_call = call_cli


@pytest.fixture(autouse=True)
def _no_persistent_cache(monkeypatch):
    monkeypatch.setenv("ANIC_CACHE_DIR", "off")


# --------------------------------------------------------------------------- bad input

# argv (with OUT standing for an output directory) -> text that the one error line must contain
BAD_ARGS = {
    "unknown_key": (["config", "case1", "--set", "simulation.duratoin=2"], "simulation.duratoin"),
    "did_you_mean": (["config", "case1", "--set", "environment.xe=1.2"], "environment.x_e"),
    "negative_mass": (["config", "case1", "--set", "plant.actual.m1=-1"], "plant.actual.m1"),
    "string_for_float": (["config", "case2", "--set", "environment.K_e=stiff"], "environment.K_e"),
    "wrong_length": (["run", "case1", "--set", "initial.q=[1.0]", "--out", "OUT"], "initial.q"),
    "nan": (["run", "case1", "--set", "environment.x_e=nan", "--out", "OUT"], "environment.x_e"),
    "zero_dt": (["run", "case1", "--set", "simulation.dt=0", "--out", "OUT"], "simulation.dt"),
    "dt_above_duration": (
        ["run", "case1", "--set", "simulation.duration=0.1", "--set", "simulation.dt=0.5", "--out", "OUT"],
        "simulation.dt",
    ),
    "missing_equals": (["run", "case1", "--set", "environment.x_e", "--out", "OUT"], "environment.x_e"),
    "unknown_preset": (["run", "case7", "--out", "OUT"], "case7"),
    "bad_variant": (["run", "case1", "--variant", "printed", "--out", "OUT"], "--variant"),
    "no_scenario": (["run"], "scenario"),
    "no_command": ([], "command"),
}


@pytest.mark.parametrize("name", list(BAD_ARGS))
def test_bad_input_one_line_exit_2_nothing_written(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a default out/ would appear here
    argv, text = BAD_ARGS[name]
    out_dir = tmp_path / "run_out"
    argv = [str(out_dir) if a == "OUT" else a for a in argv]
    rc, out, err = _call(argv)
    assert rc == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert text in lines[0] and lines[0].startswith("anic: error:")
    assert "Traceback" not in err
    assert not out_dir.exists()
    assert list(tmp_path.iterdir()) == []


def test_bad_input_via_subprocess(tmp_path):
    """The real process: one stderr line naming the key, status 2, no traceback, no output dir."""
    out_dir = tmp_path / "o"
    env = {**os.environ, "ANIC_CACHE_DIR": "off"}
    p = subprocess.run(
        [sys.executable, "-m", "anic.cli", "run", "case1", "--set", "environment.K_e=-5", "--out", str(out_dir)],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=120,
    )
    assert p.returncode == 2
    assert p.stdout == ""
    assert len(p.stderr.strip().splitlines()) == 1 and "environment.K_e" in p.stderr
    assert "Traceback" not in p.stderr
    assert not out_dir.exists()


def test_entry_point_script(tmp_path):
    """The installed ``anic`` script (pyproject [project.scripts]) lists the presets."""
    script = Path(sys.executable).with_name("anic")
    if not script.exists():
        pytest.skip("no anic script next to the interpreter")
    p = subprocess.run([str(script), "presets"], capture_output=True, text=True, timeout=120, env={**os.environ, "ANIC_CACHE_DIR": "off"})
    assert p.returncode == 0, p.stderr
    assert [line.split()[0] for line in p.stdout.splitlines()] == list(PRESETS)


# --------------------------------------------------------------------------- presets, config


def test_presets_lists_the_paper_cases_and_the_realistic_one():
    rc, out, err = _call(["presets"])
    assert rc == 0 and err == ""
    names = [line.split()[0] for line in out.splitlines() if line.strip()]
    assert names[:3] == ["case1", "case2", "case3"] and "case1_realistic" in names
    assert names == list(PRESETS) and all(len(line.split()) > 3 for line in out.splitlines())


def test_config_prints_parseable_full_toml():
    rc, out, err = _call(["config", "case2"])
    assert rc == 0 and err == ""
    data = tomllib.loads(out)
    assert data["force"]["amplitude"] == 20.0
    assert data["anic_version"] == anic.__version__
    assert data["environment"]["x_e"] == resolve("case2")["environment.x_e"]
    n_values = sum(1 for line in out.splitlines() if " = " in line and not line.startswith("anic_version"))
    assert n_values == len(SCHEMA)


def test_config_applies_set_and_variant():
    rc, out, _ = _call(["config", "case1", "--variant", "as_printed", "--set", "environment.x_e=1.2", "--set", "reference.path=lemniscate"])
    assert rc == 0
    data = tomllib.loads(out)
    assert data["environment"]["x_e"] == 1.2 and data["reference"]["path"] == "lemniscate"
    assert set(data["fixes"]) == set(FIXES) and not any(data["fixes"].values())


def test_config_of_a_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('base = "case3"\n[force]\nF_d = 40.0\n')
    rc, out, _ = _call(["config", str(p)])
    assert rc == 0
    data = tomllib.loads(out)
    assert data["force"]["F_d"] == 40.0 and data["reference"]["path"] == "lemniscate"


# --------------------------------------------------------------------------- a short run

RUN_SET = f"simulation.duration={SHORT_DURATION}"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "case1_short"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ANIC_CACHE_DIR", "off")
        rc, stdout, stderr = _call(["run", "case1", "--set", RUN_SET, "--no-figures", "--csv", "--out", str(out)])
    return dict(rc=rc, stdout=stdout, stderr=stderr, out=out)


def test_run_exits_0_and_writes_the_run_directory(run_dir):
    assert run_dir["rc"] == 0, run_dir["stderr"]
    out = run_dir["out"]
    for f in ("metrics.json", "config.toml", "timeseries.csv", "timeseries.parquet", "weights.npz"):  # the CSV: --csv
        assert (out / f).is_file(), f
    assert not (out / "timeseries.npz").exists()  # the time series once (issue 31)
    assert not (out / "figures").exists()  # --no-figures
    assert "Traceback" not in run_dir["stderr"]
    # stdout is a JSON summary that agrees with metrics.json
    summary = json.loads(run_dir["stdout"])
    m = json.loads((out / "metrics.json").read_text())
    assert summary and all(m[k] == v for k, v in summary.items())


def test_run_metrics_json(run_dir):
    m = json.loads((run_dir["out"] / "metrics.json").read_text())
    missing = [k for k in METRIC_KEYS if k not in m]
    assert not missing
    assert m["diverged"] is False and m["diverged_at_s"] is None
    assert m["wall_time_s"] > 0 and m["compile_time_s"] >= 0
    for k in ("rms_vel_obs_err_rad_s", "rms_current_obs_err_A", "max_abs_voltage_V", "max_abs_current_A"):
        assert isinstance(m[k], float) and np.isfinite(m[k]) and m[k] >= 0, k
    # the metrics are those of the written time series (stored as float32: 7 significant digits)
    d = anic.read_run(run_dir["out"])["signals"]
    late = d["t"] >= metrics_mod.OBSERVER_AFTER_S
    np.testing.assert_allclose(m["max_abs_voltage_V"], np.abs(d["u"][late]).max(), rtol=1e-7)
    np.testing.assert_allclose(m["max_abs_current_A"], np.abs(d["i"][late]).max(), rtol=1e-7)
    np.testing.assert_allclose(m["peak_contact_force_N"], np.abs(d["F_e"][:, 0]).max(), rtol=1e-7, atol=0)
    np.testing.assert_allclose(m["contact_time_s"], np.sum(d["contact"][:, 0] > 0.5) * 0.001, rtol=1e-12)
    e = d["dq"][late] - d["dq_hat"][late]
    np.testing.assert_allclose(m["rms_vel_obs_err_rad_s"], np.sqrt(np.mean(np.sum(e**2, axis=1))), rtol=1e-5)
    if m["contact_time_s"] < metrics_mod.CONTACT_SETTLE_S:  # no settled contact window
        assert m["rms_force_err_contact_N"] is None and m["rms_pos_err_t_contact_m"] is None


def test_run_config_toml_re_resolves(run_dir):
    path = run_dir["out"] / "config.toml"
    data = tomllib.loads(path.read_text())
    assert data["anic_version"] == anic.__version__
    assert resolve(path) == resolve("case1", {"simulation.duration": SHORT_DURATION})


def test_run_timeseries(run_dir):
    out = run_dir["out"]
    n = int(round(SHORT_DURATION / 0.001))
    with open(out / "timeseries.csv") as f:
        header = f.readline().strip().split(",")
    # per joint _1, _2; per task axis the wall's frame: normal n, tangent t1 (the controller's z1, nn1 too)
    assert header[0] == "t" and {"q_1", "q_2", "F_e_n", "u_2", "i_hat_1", "X_r_t1", "z1_n", "nn1_t1", "z2_2"} <= set(header)
    assert not {"X_1", "F_e_1", "z1_1"} & set(header)
    assert len(header) == len(set(header))
    table = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    assert table.shape == (n, len(header))
    np.testing.assert_allclose(table[:, 0], np.arange(n) * 0.001, atol=1e-12)
    back = anic.read_run(out)
    d = back["signals"]
    assert set(SIGNALS) <= set(d) and {"W1", "W2", "t"} <= set(back["weights"])
    for name in SIGNALS:
        assert d[name].shape[0] == n, name
    # the CSV columns (10 significant digits) are the Parquet file's (float32: 7), and the Parquet file is
    # columnar with those very column names, readable without anic
    import pyarrow.parquet as pq

    pt = pq.read_table(out / "timeseries.parquet")
    assert pt.column_names == header and pt.column("t").type == "double" and pt.column("q_1").type == "float"
    col = {h: j for j, h in enumerate(header)}
    for name, suffixes in (("q", "12"), ("u", "12"), ("dq_hat", "12"), ("F_e", ("n", "t1")), ("X", ("n", "t1"))):
        for k, suffix in enumerate(suffixes):
            np.testing.assert_allclose(table[:, col[f"{name}_{suffix}"]], d[name][:, k], rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(d["t"], table[:, 0], rtol=0, atol=1e-12)
    assert np.all(np.isfinite(d["q"]))


def test_run_divergence_exits_3(tmp_path):
    """A divergence bound below |q(0)| stops the run at once: exit 3, data still written.
    (Same duration as the other run, so no recompilation.)"""
    out = tmp_path / "div"
    rc, _, err = _call(["run", "case1", "--set", RUN_SET, "--set", "simulation.max_state=0.001", "--no-figures", "--out", str(out)])
    assert rc == 3, err
    assert "DIVERGED" in err and "Traceback" not in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["diverged"] is True and m["diverged_at_s"] == 0.0


def test_run_that_does_not_regulate_exits_4_and_says_why(tmp_path):
    """A run that stays finite but commands more than simulation.voltage_plausible after 1 s (here a bound
    of 1 V under the 1.4 V of Case 1's second second): exit 4, the reason on stderr and in metrics.json (issue 19)."""
    out = tmp_path / "nr"
    rc, _, err = _call(["run", "case1", "--set", RUN_SET, "--set", "simulation.voltage_plausible=1", "--no-figures", "--out", str(out)])
    assert rc == 4, err
    assert "NOT REGULATE" in err and "voltage_plausible = 1 V" in err and "Traceback" not in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["not_regulating"] is True and not m["diverged"] and any("voltage_plausible" in p for p in m["regulation_problems"])


# --------------------------------------------------------------------------- --out and the study commands' exit status


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "case1", "--set", "simulation.duration=2.0", "--no-figures"],
        ["compare", "case1", "--only", "anic", "--set", "simulation.duration=2.0", "--no-figures"],
        ["montecarlo", "case1", "--runs", "2", "--batch", "2", "--devices", "1", "--set", "simulation.duration=2.0", "--no-figures"],
    ],
)
def test_out_naming_an_existing_file_is_one_line_exit_2(argv, tmp_path):
    f = tmp_path / "taken"
    f.write_text("not a directory\n")
    rc, out, err = _call([*argv, "--out", str(f)])
    lines = err.strip().splitlines()
    assert rc == 2 and out == "" and len(lines) == 1, err
    assert lines[0].startswith("anic: error: `--out`") and "exists and is not a directory" in lines[0]
    assert f.read_text() == "not a directory\n" and sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


@pytest.mark.slow
def test_compare_exits_0_when_some_entries_diverge(tmp_path):
    """A comparison is a result even when an entry diverges (the ANIC with the HGO does, at t = 0.52 s):
    exit 0, the count on stderr, the diverged column in the table (documented in the CLI's help)."""
    out = tmp_path / "cmp"
    rc, _, err = _call(
        ["compare", "case1", "--only", "anic,anic_hgo", "--set", "simulation.duration=2.0", "--no-figures", "--out", str(out)]
    )
    assert rc == 0, err
    assert "1 of 2 entries diverged" in err
    m = {name: json.loads((out / name / "metrics.json").read_text()) for name in ("anic", "anic_hgo")}
    assert m["anic"]["diverged"] is False and m["anic_hgo"]["diverged"] is True


@pytest.mark.slow
def test_montecarlo_exits_0_when_some_runs_diverge(tmp_path):
    """A study whose runs partly diverge still completes: exit 0, the divergences in summary.json."""
    out = tmp_path / "mc"
    rc, _, err = _call(
        [
            "montecarlo",
            "case1",
            "--runs",
            "4",
            "--batch",
            "2",
            "--devices",
            "1",
            "--set",
            "simulation.duration=2.0",
            "--set",
            "montecarlo.perturb=[]",
            "--perturb",
            "simulation.max_state=uniform(1, 3000)",
            "--no-figures",
            "--out",
            str(out),
        ]
    )
    assert rc == 0, err
    s = json.loads((out / "summary.json").read_text())
    assert 0 < s["status"]["diverged"] < 4, s["status"]
