"""D31 (issue 29, point 2): the constant free-space offset a model error leaves (gravity the nominal
model misses) is learned away by the position integral, κ_I Λ² ∫E* in ẑ1, and by nothing else: with
``controller.position_integral = 0`` (0.12 and earlier) the offset stays over the whole run."""

from __future__ import annotations

import numpy as np
import pytest

import anic
from anic.metrics import task_kind
from conftest import cached_run

OFF = {"controller.position_integral": 0.0}


def late_mean_offset(r, after_s=25.0):
    """|mean of X_r - X| per position axis [m] over the free-space samples after ``after_s``."""
    s = r.signals
    t = np.asarray(s["t"])
    free = (np.asarray(s["contact"]) < 0.5).all(axis=1) & (t >= after_s)
    E = np.asarray(s["X_r"]) - np.asarray(s["X"])
    P = task_kind(E.shape[1])[0]
    return np.abs(E[free, :P].mean(axis=0))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["case1", "panda"])
def test_the_integral_removes_the_constant_offset_and_only_it_does(name):
    on, off = cached_run(name), cached_run(name, OFF)
    got, before = late_mean_offset(on), late_mean_offset(off)
    assert np.all(got <= 0.3e-3), got  # every task axis, the last 25 s of 50
    assert before.max() > 1.5e-3, before  # 0.12: 1.7 mm (case1, along gravity) and 3.9 mm (panda, the table normal)
    assert on.metrics["rms_pos_err_free_m"] < 0.7 * off.metrics["rms_pos_err_free_m"]  # and the RMS falls with it
    assert not on.metrics["not_regulating"], on.metrics["regulation_problems"]


def test_the_integral_is_a_design_rule_not_a_gain_per_scenario():
    """κ_I = 1/4 of Λ² for every preset (both error poles at -Λ/2) and a band of 10 mm; the variants that
    reproduce the paper and the releases before 0.13 have none."""
    for name in ("case1", "puma3", "panda"):
        c = anic.build(anic.resolve(name)).controller
        assert float(c.position_integral) == 0.25 and float(c.integral_band) == 0.01, name
    shares = {name: float(anic.build(anic.resolve(name)).controller.weight_share) for name in ("case1", "puma3", "panda")}
    assert shares["case1"] < 1e-9 and shares["puma3"] > 0.99 and shares["panda"] > 0.98, shares  # a wall beside, tables under
    for variant in ("as_printed", "0.5", "0.2"):
        assert float(anic.build(anic.resolve("case1", variant=variant)).controller.position_integral) == 0.0


@pytest.mark.slow
def test_precise_tracking_does_not_make_the_mode_chatter_on_a_soft_wall():
    """A 200 N/m wall (docs/contact.md's softest): with the integral the arm follows a withdrawing reference to
    within microns while the wall still pushes 12 N; D29's withdraw test then read the sign of that micron and
    the mode chattered (6 entries, 221 V). With the lead of 0.13 (controller.withdraw_lead = 20 ms) the run keeps Case 1's 3 entries."""
    m = cached_run("case1", {"environment.K_e": 200.0}).metrics
    assert m["contact_entries"] == 3 and m["max_abs_voltage_V"] < 60.0, m
    assert m["rms_force_err_contact_N"] < 1.0 and not m["not_regulating"]
