"""`anic compare`: every entry runs on the same scenario, and the qualitative findings that
docs/results.md states hold (so the page cannot drift from the code)."""

from __future__ import annotations

import math

import pytest

from anic.cli import main
from anic.scenario.resolve import VARIANTS
from anic.studies.compare import compare, entries

pytestmark = pytest.mark.slow  # every entry of compare, twice

SHORT = {"simulation.duration": 10.0}  # one contact phase, t = 3.7 ... 6.8 s


@pytest.fixture(scope="module")
def case1_all():
    return compare("case1", SHORT)


@pytest.fixture(scope="module")
def payload():
    # the observer network's findings, measured under the 0.5 normal loop: under D28 the payload run fails
    # in contact (docs/paper-deviations.md, D28's negative findings), which is not what these tests are about
    return compare("case1_payload", {**SHORT, **VARIANTS["0.5"]}, only="anic,anic_no_nn,anic_true_states,anic_table1_rate")


def test_every_entry_runs_and_gives_finite_metrics(case1_all):
    assert list(case1_all) == list(entries())  # the ANIC's entries, then every registered controller
    for name, r in case1_all.items():
        m = r.metrics
        for k, v in m.items():
            assert v is None or isinstance(v, (bool, int, list)) or math.isfinite(v), (name, k, v)
        # reverting D2 leaves x̂3 a lumped acceleration: 0.4 m / 50 N errors without D25, and D25's
        # force integral on that broken loop diverges (docs/evidence.md)
        if name not in ("as_printed", "anic_hgo", "revert_observer_motor_model"):
            assert not m["diverged"], name
            assert m["rms_pos_err_free_m"] is not None and m["rms_force_err_contact_N"] is not None, name


def test_the_learning_observer_comes_close_to_the_true_states(case1_all):
    """With D23 the NAO costs at most 3x in tracking against the true q̇ and I (until 0.12 1.5x; D31's integral
    removes the true-state loop's offset as well, 0.44 mm, and what is left is the NAO's estimate: 1.12 mm), and
    with Table 1's rate its velocity bias cost > 2x; in force, under D28, both are within 1.5x of each other (0.21
    against 0.23 N on 50 s; docs/results.md)."""
    a, t = case1_all["anic"].metrics, case1_all["anic_true_states"].metrics
    old = case1_all["anic_table1_rate"].metrics
    assert a["rms_pos_err_free_m"] < 3.0 * t["rms_pos_err_free_m"]
    assert old["rms_pos_err_free_m"] > 2 * t["rms_pos_err_free_m"]
    fa, ft = a["rms_force_err_contact_N"], t["rms_force_err_contact_N"]
    assert fa < 1.5 * ft and ft < 1.5 * fa and fa < 0.5


def test_as_printed_fails(case1_all):
    m = case1_all["as_printed"].metrics
    assert m["diverged"] or m["rms_pos_err_free_m"] > 0.5


def test_networks_with_the_papers_settings_change_nothing(case1_all):
    """Table 1's rate leaves the observer network as inert as no network at all (D23)."""
    a, z = case1_all["anic_table1_rate"].metrics, case1_all["anic_no_nn"].metrics
    for k in ("rms_pos_err_free_m", "rms_force_err_contact_N"):
        assert abs(a[k] - z[k]) <= 0.05 * a[k]


@pytest.mark.parametrize("which", ["case1", "payload"])
def test_a_learning_observer_network_helps(which, case1_all, payload):
    """Scaled inputs and a 100x rate (the default since D23): the observer network earns its place in
    tracking and in the velocity estimate; in force D25 does in contact what it did (before D25:
    1.32 against 0.14 N), so there it no longer matters (0.008 against 0.007 N; docs/results.md)."""
    res = case1_all if which == "case1" else payload
    a, s = res["anic_table1_rate"].metrics, res["anic"].metrics
    assert s["rms_pos_err_free_m"] < 0.5 * a["rms_pos_err_free_m"]
    assert s["rms_force_err_contact_N"] < 1.1 * a["rms_force_err_contact_N"]
    assert s["rms_vel_obs_err_rad_s"] < 0.5 * a["rms_vel_obs_err_rad_s"]


def test_payload_needs_the_network(payload):
    a, z = payload["anic_table1_rate"].metrics, payload["anic_no_nn"].metrics
    assert a["rms_pos_err_free_m"] > 2 * payload["anic"].metrics["rms_pos_err_free_m"]
    assert abs(a["rms_pos_err_free_m"] - z["rms_pos_err_free_m"]) <= 0.05 * a["rms_pos_err_free_m"]


def test_classical_baselines_with_a_current_sensor(case1_all):
    """Impedance/computed torque and hybrid PI (hand-picked gains, measured current) track worse than ANIC
    (until 0.12 within 2x; with D31's integral the ANIC's free-space error fell to a third: 1.1 against ~4 mm),
    with voltages of the same size, and regulate the force 4x worse or more (1.2-1.7 N against 0.21 N on 50 s);
    ANIC's K_c1 = 500 cannot be fed by a model-free high-gain observer (docs/results.md)."""
    a = case1_all["anic"].metrics
    for name in ("impedance_ct", "hybrid_pi", "force_pi"):
        b = case1_all[name].metrics
        assert a["rms_pos_err_free_m"] < b["rms_pos_err_free_m"] < 5.0 * a["rms_pos_err_free_m"]
        assert b["rms_force_err_contact_N"] > 4 * a["rms_force_err_contact_N"]
        assert b["max_abs_voltage_V"] < 3 * a["max_abs_voltage_V"] and a["max_abs_voltage_V"] < 3 * b["max_abs_voltage_V"]
    assert case1_all["anic_hgo"].metrics["diverged"]


def test_stiff_wall_defeats_the_papers_contact_gain_without_d25():
    """Without D25 (in the 0.5 scheme), Λ_x K_e = 0.1 m/(N s) x 20 kN/m = 2000 1/s: the force loop is too
    fast for 1 ms, even with true states; with the default (D28) the same entries regulate the wall."""
    off = compare("case1_stiff_wall", {**SHORT, "controller.force_law": "printed"}, only="anic,anic_true_states")
    for r in off.values():
        assert r.metrics["rms_force_err_contact_N"] > 10.0
    on = compare("case1_stiff_wall", SHORT, only="anic,anic_true_states")
    for r in on.values():
        assert r.metrics["rms_force_err_contact_N"] < 1.0


def test_cli_compare_writes_table_figures_and_run_dirs(tmp_path, capsys):
    out = tmp_path / "cmp"
    rc = main(["compare", "case1", "--only", "anic,anic_no_robust", "--set", "simulation.duration=10.0", "--no-figures", "--out", str(out)])
    assert rc == 0
    md = (out / "comparison.md").read_text()
    assert "| anic |" in md and "| anic_no_robust |" in md
    assert "| rms_pos_err_free_m [m] |" in md and "rms_force_err_contact_N [N]" in md and "| diverged |" in md  # units (issue 31)
    rows = (out / "comparison.csv").read_text().splitlines()
    assert rows[0].startswith("entry,") and len(rows) == 3
    for f in ("overlay_task_error.png", "overlay_contact_force.png", "overlay_voltage.png", "overlay_observer_error.png"):
        assert (out / "figures" / f).stat().st_size > 1000
    assert (out / "anic" / "metrics.json").exists() and (out / "anic_no_robust" / "config.toml").exists()
    assert "progress" not in capsys.readouterr().out


def test_cli_compare_unknown_entry_is_one_line_exit_2(tmp_path, capsys):
    rc = main(["compare", "case1", "--only", "anic,impedance", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "impedance" in err[0]
    assert not (tmp_path / "x").exists()
