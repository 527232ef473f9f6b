"""A run that misses its task says so (issue 29, point 5): ``not_regulating`` (metrics.json, stderr,
exit status 4) when the force error RMS in contact exceeds ``simulation.force_err_fraction`` (0.2) of
the desired force or the free-space position error RMS exceeds ``simulation.position_err_max``
(0.05 m); the real-time controller's health rule the same over its running windows. Healthy runs
stay quiet: Case 1 and a drive of 8 V (a force error of ~12 % of F_d)."""

from __future__ import annotations

import json

import jax
import numpy as np
import pytest

import anic
from anic.metrics import Failure
from conftest import cached_run, call_cli

FAIR = {"actuator.voltage_limit": 8.0}  # weak but enough: 6 N in contact (12 % of F_d), 2.3 mm in free space


@pytest.mark.slow
def test_healthy_runs_are_quiet_and_their_errors_are_inside_the_bounds():
    for ov in ({}, FAIR):
        m = cached_run("case1", ov).metrics
        assert not m["not_regulating"], (ov, m["regulation_problems"])
        assert m["rms_pos_err_free_m"] < 0.2 * anic.SCHEMA["simulation.position_err_max"].default
    fair = cached_run("case1", FAIR).metrics
    share = fair["rms_force_err_contact_N"] / fair["mean_abs_F_d_contact_N"]
    assert 0.08 < share < 0.2 * 0.8, share  # a real but tolerable error, with margin to the rule


@pytest.mark.slow
def test_a_drive_too_weak_for_the_task_is_loud_on_both_rules(tmp_path):
    out = tmp_path / "weak"
    rc, _, err = call_cli(["run", "case1", "--set", "actuator.voltage_limit=4", "--no-figures", "--out", str(out)])
    assert rc == 4, err
    assert "NOT REGULATE" in err and "simulation.force_err_fraction" in err and "simulation.position_err_max" in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["not_regulating"] and not m["diverged"] and len(m["regulation_problems"]) == 2, m["regulation_problems"]
    assert m["rms_pos_err_free_m"] > 0.2 and m["rms_force_err_contact_N"] > 0.4 * m["mean_abs_F_d_contact_N"]
    # the bounds are the scenario's: loosened past the run's errors, the same run is quiet
    rc, _, err = call_cli(
        [
            "run",
            "case1",
            "--set",
            "actuator.voltage_limit=4",
            "--set",
            "simulation.force_err_fraction=0.9",
            "--set",
            "simulation.position_err_max=1.0",
            "--no-figures",
            "--out",
            str(tmp_path / "loose"),
        ]
    )
    assert rc == 0 and "NOT REGULATE" not in err, err


@pytest.mark.slow
def test_the_unknown_payload_under_the_robust_law_is_loud():
    """0.9.0's case1_payload (the robust law with its fixed normal gain): 39 N and 78 mm, now a failure."""
    m = cached_run("case1_payload", {"controller.force_law": "robust"}).metrics
    assert m["not_regulating"] and m["rms_force_err_contact_N"] > 10.0, m["regulation_problems"]


# --------------------------------------------------------------------------- the real-time rule


def _replay(cfg, q_of, F_of):
    """A RealtimeController fed a simulated run's measurements, changed by ``q_of(k, q)`` and ``F_of(k, F)``."""
    sig = jax.tree_util.tree_map(np.asarray, anic.simulate(anic.build(cfg))[0])
    ctrl = anic.RealtimeController(cfg)
    for k in range(len(sig["q"])):
        ctrl.step(q_of(k, sig["q"][k]), F_of(k, sig["F_meas"][k]))
        if not ctrl.healthy:
            break
    return ctrl


@pytest.mark.parametrize("scale, lost", [(1.25, True), (1.15, False)])
def test_the_realtime_force_rule_flags_a_force_a_fifth_off(scale, lost):
    """Case 1's measurements replayed, the force read ``scale`` times too large from 4.0 s on (in contact
    from ~3.7 s): an error of 25 % of F_d stops the loop by the force rule once its window (from 0.5 s
    after the entry) holds 0.5 s; 15 % does not."""
    cfg = anic.resolve("case1", {"simulation.duration": 5.0})
    ctrl = _replay(cfg, lambda k, q: q, lambda k, F: F * (scale if k >= 4000 else 1.0))
    assert ctrl.healthy is not lost, ctrl.problem
    if lost:
        assert ctrl.failure == Failure.FORCE_LOST and "force_err_fraction = 0.2" in ctrl.problem
        assert 4.1 < ctrl.failed_at * ctrl.dt < 4.8


@pytest.mark.parametrize("offset, lost", [(0.06, True), (0.02, False)])
def test_the_realtime_position_rule_flags_an_arm_far_off_its_path(offset, lost):
    """Case 1's measurements replayed, joint 1 read up to ``offset`` rad off (0.2 rad/s from 2 s on: a step
    would trip the voltage rule first; the tip ~1.6 m from the base: ~100 mm or ~30 mm off the path, in free
    space until ~3.7 s): the position rule stops the first once its window (from t = 2 s) holds 1 s; the
    second stays inside 50 mm."""
    cfg = anic.resolve("case1", {"simulation.duration": 5.0})
    ctrl = _replay(cfg, lambda k, q: q + np.array([min(offset, 0.2 * max(k * 1e-3 - 2.0, 0.0)), 0.0]), lambda k, F: F)
    assert ctrl.healthy is not lost, ctrl.problem
    if lost:
        assert ctrl.failure == Failure.POSITION_LOST and "position_err_max = 0.05 m" in ctrl.problem
        assert 2.95 < ctrl.failed_at * ctrl.dt < 3.7
