"""Closed-loop behaviour of the corrected and the printed scheme on the paper's cases.

Bounds are those of docs/results.md (the corrected defaults since 0.3: D8, D23, D24).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from anic import FIXES
from anic.scenario.resolve import VARIANTS
from conftest import cached_run


def finite_metrics(m):
    return all(v is None or isinstance(v, (bool, int, list)) or math.isfinite(v) for v in m.values())


#: the bounds of docs/results.md (issue 10), 50 s runs; the force bound holds with D28's bounded loop gain
#: (0.21 N on Case 1, 0.007 N under the 0.5 scheme, whose loop gain of 90 N/N fails on damped walls)
BOUNDS = {"case1": (0.004, 0.25), "case2": (0.0045, 0.25), "case3": (0.0045, 0.30)}


@pytest.mark.parametrize(
    "case, peak_range, entries, contact_time",
    [
        ("case1", (45.0, 60.0), 3, (8.0, 10.0)),
        ("case2", (60.0, 75.0), 3, (8.0, 10.0)),
        # Case 3 starts 0.29 m from its path and touches the wall in the first 0.1 s: 67 N under the 0.5
        # scheme, 101 N under D28 (whose F_ref ramp starts at the measured force, D7); the force-measured
        # mode rule (D29) counts that touch as an entry of its own (it left the wall at 0.12 s), so 3 entries
        ("case3", (45.0, 105.0), 3, (7.0, 12.0)),
    ],
)
def test_corrected_cases_meet_the_bounds(case, peak_range, entries, contact_time):
    m = cached_run(case).metrics
    pos_bound, force_bound = BOUNDS[case]
    assert not m["diverged"] and finite_metrics(m)
    assert m["rms_pos_err_free_m"] <= pos_bound
    assert m["rms_force_err_contact_N"] <= force_bound
    assert m["max_abs_force_err_contact_N"] <= 6 * force_bound
    assert m["rms_pos_err_t_contact_m"] <= 0.006  # position is still tracked along the wall
    assert peak_range[0] <= m["peak_contact_force_N"] <= peak_range[1]
    assert m["contact_entries"] == entries  # the circle passes the wall x >= 1.3 m three times in 50 s
    assert contact_time[0] <= m["contact_time_s"] <= contact_time[1]


@pytest.mark.parametrize("case", ["case1", "case2", "case3"])
def test_no_chatter_and_no_switching_peaks(case):
    """D8 (the boundary layer set by its gain) and D24 (bumpless switches): RMS voltage change per
    sample <= 15 V and max |u| after the first second <= 300 V."""
    m = cached_run(case).metrics
    assert m["rms_voltage_step_V"] <= 15.0
    assert m["max_abs_voltage_V"] <= 300.0


def test_force_follows_time_varying_reference_case2():
    """In contact, F_e follows 50 + 20 sin(2t): correlation with F_d near 1."""
    s = cached_run("case2").signals
    from anic.metrics import contact_windows

    w, _ = contact_windows(s["t"], s["contact"][:, 0])
    c = np.corrcoef(s["F_d"][w, 0], s["F_e"][w, 0])[0, 1]
    assert c > 0.98


def test_as_printed_fails_as_the_notes_describe():
    """Printed literally: metre-scale position error, kilovolt inputs, no force regulation."""
    m = cached_run("case1", variant="as_printed").metrics
    ok = cached_run("case1").metrics
    assert m["diverged"] or m["rms_pos_err_free_m"] > 0.5
    assert m["max_abs_voltage_V"] > 1e4
    assert m["rms_vel_obs_err_rad_s"] > 10 * ok["rms_vel_obs_err_rad_s"]
    # never reaches regulated contact: no contact phase, or a force error of tens of N
    assert m["contact_time_s"] == 0.0 or (m["rms_force_err_contact_N"] or 0) > 10.0


def test_controller_compensates_the_wall_in_contact():
    """While in contact the end-effector sits at the wall plus F/K_e, not at x_r."""
    r = cached_run("case1")
    s, x_e, K_e = r.signals, r.config["environment.x_e"], r.config["environment.K_e"]
    from anic.metrics import contact_windows

    w, _ = contact_windows(s["t"], s["contact"][:, 0])
    pen = s["X"][w, 0] - x_e
    np.testing.assert_allclose(pen, s["F_e"][w, 0] / K_e, atol=1e-12)
    assert abs(np.median(pen) - 50.0 / K_e) < 2e-3
    assert np.all(s["X_r"][w, 0] >= x_e)


SHORT = {"simulation.duration": 10.0}  # one contact phase (t = 3.7 ... 6.8 s)


@pytest.mark.slow
@pytest.mark.parametrize(
    "fix, metric, factor",
    [
        ("observer_gains", "rms_vel_obs_err_rad_s", 3.0),
        ("observer_update_law", "rms_pos_err_free_m", 2.0),  # with the learning observer (D23) the law matters
        ("observer_motor_model", "rms_current_obs_err_A", 10.0),
        ("ref_velocity_contact", "rms_force_err_contact_N", 1.5),
        ("force_ramp", "max_abs_voltage_V", 3.0),
        ("boundary_layer", "rms_voltage_step_V", 3.0),
        ("bumpless_switch", "max_abs_voltage_V", 3.0),
    ],
)
def test_reverting_a_fix_degrades_what_it_fixes(fix, metric, factor):
    """Evidence for docs/paper-deviations.md: each correction that matters, reverted alone."""
    base = cached_run("case1", SHORT).metrics
    rev = cached_run("case1", {**SHORT, f"fixes.{fix}": False}).metrics
    assert rev["diverged"] or rev[metric] > factor * base[metric]


@pytest.mark.slow
def test_the_stiffness_law_beats_the_printed_one_on_the_papers_wall():
    """D25 against Eq. 44 as printed (the contact law its flag replaced until 0.9): the force integral
    matters also on the paper's wall (the 0.5 scheme's own comparison)."""
    base = cached_run("case1", {**SHORT, "controller.force_law": "stiffness"}).metrics
    printed = cached_run("case1", {**SHORT, "controller.force_law": "printed"}).metrics
    assert printed["diverged"] or printed["rms_force_err_contact_N"] > 2.0 * base["rms_force_err_contact_N"]


@pytest.mark.slow
@pytest.mark.parametrize("fix", ["w2_sign", "coupling_term"])
def test_fixes_that_do_not_matter_with_the_papers_gains(fix):
    """Negative finding kept visible: with the paper's learning rates the controller networks barely
    move, so the sign correction of the W2 law and the coupling term change little."""
    base = cached_run("case1", SHORT).metrics
    rev = cached_run("case1", {**SHORT, f"fixes.{fix}": False}).metrics
    assert not rev["diverged"]
    # under D28's lower-gain normal loop the coupling term K_T J^-1 z1 moves the force error by 13 %
    # (0.21 -> 0.24 N; under the 0.5 scheme < 5 %): it matters a little, in contact only
    tol = {"rms_pos_err_free_m": 0.05, "rms_force_err_contact_N": 0.2 if fix == "coupling_term" else 0.05}
    for k, rel in tol.items():
        assert abs(rev[k] - base[k]) <= rel * base[k]


def test_networks_barely_contribute_with_the_papers_gains():
    m = cached_run("case1").metrics
    assert m["max_abs_nn1_N"] < 2.0  # vs K_c1 r and F_e of tens of N
    assert m["max_abs_nn2_V"] < 1.0


@pytest.mark.slow
def test_results_are_converged_in_the_sample_period():
    """Halving dt (control and observer sampling, plant step) changes the metrics by < 3 %, or by
    < 1 mN for the force error, which D25 brought to ~7 mN (measured 6.8 against 7.3 mN)."""
    a = cached_run("case1", SHORT).metrics
    b = cached_run("case1", {**SHORT, "simulation.dt": 0.0005}).metrics
    floor = {"rms_force_err_contact_N": 1e-3}
    for k in ("rms_pos_err_free_m", "rms_force_err_contact_N", "rms_vel_obs_err_rad_s"):
        assert abs(a[k] - b[k]) <= max(0.03 * a[k], floor.get(k, 0.0)), k


def test_all_fixes_are_listed_in_the_deviations_page():
    from pathlib import Path

    page = (Path(__file__).parents[1] / "docs" / "paper-deviations.md").read_text()
    for fix in FIXES:
        assert f"`fixes.{fix}`" in page, fix


# --------------------------------------------------------------------------- every adaptive law in closed loop


def _run_built(source, overrides, **build_flags):
    """A 20 s run of ``source`` with the engine's ablation flags (anic.build)."""
    from anic import build, resolve, run

    cfg = resolve(source, {"simulation.duration": 20.0, **overrides})
    return run(config=cfg, model=build(cfg, **build_flags))


def _z2_rms(r):
    s = r.signals
    late = s["t"] >= 1.0
    return float(np.sqrt(np.mean(np.sum(s["z2"][late] ** 2, axis=1))))


def test_the_observer_network_learns_an_unknown_payload():
    """W_o (Eqs. 25, 34 with D3, D23): on the payload preset (2 kg unknown, link masses ±50 %) the
    learning network removes the velocity-estimate bias that the law switched off leaves. Measured
    with the 0.5 normal loop: under D28 the payload run fails in contact (the next test), which is
    not what this one is about."""
    old_loop = {"controller.force_law": "stiffness"}
    on = _run_built("case1_payload", old_loop).metrics
    off = _run_built("case1_payload", old_loop, observer_learn=False).metrics
    assert on["rms_vel_obs_err_rad_s"] < 0.25 * off["rms_vel_obs_err_rad_s"]
    assert on["rms_pos_err_free_m"] < 0.25 * off["rms_pos_err_free_m"]


@pytest.mark.xfail(
    strict=True, reason="negative finding of D28 (docs/paper-deviations.md): the unknown payload breaks the bounded normal loop"
)
def test_the_payload_preset_regulates_force_under_the_robust_loop():
    """case1_payload (2 kg unknown, link masses ±50 %) under the default D28/D29: 36-39 N RMS force error,
    9 entries (0.007 N under the 0.5 scheme); with the true q̇ and I it is 0.6 N, so the NAO's model error in
    the lower-gain loop is the cause. Kept as a strict xfail: when it passes, update the docs."""
    m = _run_built("case1_payload", {}).metrics
    assert m["rms_force_err_contact_N"] <= 1.0


#: W1 at 100x Table 1's rate with a tenth of K_c1, fed the true states, without the position integral (D31)
#: (so that only W1 can remove the payload's gravity): the setting in which the controller network has something to learn
W1_LEARNS = {
    "controller.K_c1": [50.0, 50.0],
    "controller.k_W1": 20.0,
    "controller.k_W2": 0.0,
    "controller.position_integral": 0.0,
    "controller.delta_W1": 0.01,  # 0.12's leakage: room to hold a constant output (the default's 1 forgets in 0.05 s at this rate)
}


def test_controller_network_1_learns_an_unknown_payload():
    """W1 (Eq. 56): the payload's weight becomes Ŵ1ᵀφ1 (~20 N) and the free-space error falls 4x;
    with the law switched off (rate 0) it stays."""
    on = _run_built("case1_payload", W1_LEARNS, true_states=True).metrics
    off = _run_built("case1_payload", {**W1_LEARNS, "controller.k_W1": 0.0}, true_states=True).metrics
    assert on["max_abs_nn1_N"] > 10.0 and off["max_abs_nn1_N"] == 0.0
    assert on["rms_pos_err_free_m"] < 0.3 * off["rms_pos_err_free_m"]


#: W2 at 100x Table 1's rate against a motor the controller misjudges (R and K_B 1.5-2x the nominal)
#: with a weak current loop (K_c2 = 2 V/A), true states: what W2 can learn is the voltage mismatch
W2_LEARNS = {
    "controller.K_c2": [2.0, 2.0],
    "plant.actual.R": [3.2, 3.2],
    "plant.actual.K_B": [1.5, 1.5],
    "controller.k_W2": 15.0,
    "controller.delta_W2": 0.01,  # 0.12's leakage, as W1_LEARNS
}


@pytest.mark.slow
def test_controller_network_2_learns_a_motor_mismatch():
    """W2 (Eq. 71 with D4): the current-tracking error ẑ2 falls by a quarter against the law switched
    off; with the printed sign of the law (D4 reverted) it grows instead."""
    on = _run_built("case1", W2_LEARNS, true_states=True)
    off = _run_built("case1", {**W2_LEARNS, "controller.k_W2": 0.0}, true_states=True)
    printed = _run_built("case1", {**W2_LEARNS, "fixes.w2_sign": False}, true_states=True)
    assert on.metrics["max_abs_nn2_V"] > 5.0
    assert _z2_rms(on) < 0.85 * _z2_rms(off)
    assert _z2_rms(printed) > 1.2 * _z2_rms(off)


#: the 0.5 scheme (D25's normal channel and D13/D25's mode rule); D28/D29 replace both by default
V05 = VARIANTS["0.5"]

#: D25 (within the 0.5 scheme) on walls the controller is not told about (controller.K_e_nominal = 2000 N/m), 50 s:
#: (x_e [m], K_e [N/m], force RMS bound [N]); measured 0.039, 0.007, 0.017, 0.065, 0.16, 0.30 N at
#: x_e = 1.3 m and 0.45 N at 100 kN/m, x_e = 1.5 m (docs/results.md); issue 10 asks <= 1 N.
STIFFNESS_BOUNDS = [
    (1.3, 200.0, 0.1),
    (1.3, 2000.0, 0.05),
    (1.3, 5000.0, 0.1),
    (1.3, 20000.0, 0.2),
    (1.3, 50000.0, 0.4),
    (1.3, 100000.0, 0.6),
    (1.5, 100000.0, 0.8),
    (0.9, 200.0, 0.1),
]


@pytest.mark.slow
@pytest.mark.parametrize("x_e, K_e, force_bound", STIFFNESS_BOUNDS)
def test_any_wall_stiffness_is_regulated(x_e, K_e, force_bound):
    """D25: the contact gain follows the estimated stiffness, the force error is integrated, the
    velocity estimate is corrected toward the measurement and the mode follows the arm; free-space
    tracking keeps the bound of Case 1 on every wall. The 0.5 scheme: the default's rows are in
    test_contact_robust.py and docs/contact.md."""
    # told the paper's 2 kN/m (controller.K_e_nominal defaults to environment.K_e as written, --set included);
    # D25 is told the wall's position, as in 0.5 (D28 is not: test_contact_robust.py)
    m = cached_run("case1", {**V05, "controller.K_e_nominal": 2000.0, "environment.K_e": K_e, "environment.x_e": x_e}).metrics
    assert not m["diverged"] and finite_metrics(m)
    assert m["rms_force_err_contact_N"] <= force_bound
    assert m["rms_pos_err_free_m"] <= 0.003
    assert m["max_abs_voltage_V"] <= 300.0 and m["rms_voltage_step_V"] <= 15.0
    assert 3 <= m["contact_entries"] <= 4


@pytest.mark.slow
@pytest.mark.parametrize("K_e", [200.0, 20000.0])
def test_without_d25_soft_and_stiff_walls_fail(K_e):
    """The evidence of D25: with the fix off, a 200 N/m wall costs the free-space bound (the exit
    comes 25 cm inside the wall) and a 20 kN/m wall the force loop (70 N RMS)."""
    m = cached_run("case1", {"controller.force_law": "printed", "controller.K_e_nominal": 2000.0, "environment.K_e": K_e}).metrics
    if K_e < 2000.0:
        assert m["rms_pos_err_free_m"] > 0.01
    else:
        assert m["rms_force_err_contact_N"] > 10.0
