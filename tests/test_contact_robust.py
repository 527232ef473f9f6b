"""Issue 19's headline rows: the default scheme (D28, D29) on walls it is not told, Case 1, 50 s.

Every run tells the controller the paper's wall (x_e = 1.3 m, K_e = 2000 N/m) whatever the plant's is.
Bounds are the issue's (force RMS in contact <= 1 N, max |u| after 1 s <= 300 V, free space <= 2.5 mm);
the measured values (docs/contact.md) sit well inside them, and the 0.5 scheme fails the damped and the
misplaced rows (so that reverting D28 is caught)."""

from __future__ import annotations

import numpy as np
import pytest

from anic.scenario.resolve import VARIANTS
from conftest import cached_run

TOLD = {"controller.x_e_nominal": 1.3, "controller.K_e_nominal": 2000.0}
V05 = VARIANTS["0.5"]

#: (name, environment, measured force RMS [N] under the default, whether the 0.5 scheme fails it)
HEADLINE = [
    ("damped B_e=150", {"environment.B_e": 150.0}, 0.49, True),  # 0.45 until 0.12
    ("soft 200 N/m", {"environment.K_e": 200.0}, 0.46, False),
    ("stiff 100 kN/m damped", {"environment.K_e": 1e5, "environment.B_e": 50.0}, 0.10, False),
    (
        "hunt_crossley damped",
        {"environment.model": "hunt_crossley", "environment.exponent": 1.5, "environment.K_e": 6.89e3, "environment.B_e": 6.89e3},
        None,
        True,
    ),
    ("friction mu=0.3", {"environment.mu": 0.3}, None, False),
    ("stiff wall 3 cm nearer", {"environment.K_e": 1e5, "environment.x_e": 1.27}, 0.10, None),
]


def _ok(m):
    return (
        not m["diverged"]
        and m["rms_force_err_contact_N"] is not None
        and m["rms_force_err_contact_N"] <= 1.0
        and m["max_abs_voltage_V"] <= 300.0
    )


#: the quick subset runs the first row (the damped wall that 0.5 failed); the others are marked slow
ROWS = [pytest.param(*h, id=h[0], marks=() if i == 0 else pytest.mark.slow) for i, h in enumerate(HEADLINE)]


@pytest.mark.parametrize("name, env, measured, old_fails", ROWS)
def test_the_default_regulates_walls_it_is_not_told(name, env, measured, old_fails):
    m = cached_run("case1", {**TOLD, **env}).metrics
    assert not m["diverged"] and not m["not_regulating"], m["regulation_problems"]
    assert m["rms_force_err_contact_N"] <= 1.0
    if measured is not None:  # margin: within 1.5x of what docs/contact.md shows
        assert m["rms_force_err_contact_N"] <= 1.5 * measured
    assert m["max_abs_voltage_V"] <= 300.0
    assert m["rms_pos_err_free_m"] <= 0.0025
    assert m["contact_entries"] == 3


@pytest.mark.slow
@pytest.mark.parametrize("name, env", [(h[0], h[1]) for h in HEADLINE if h[3]], ids=[h[0] for h in HEADLINE if h[3]])
def test_the_05_scheme_fails_the_damped_walls(name, env):
    """The negative control: the same rows under the 0.5 scheme (its proportional force gain of 90 N/N,
    D28) exceed the bounds by far."""
    m = cached_run("case1", {**TOLD, **V05, **env}).metrics
    assert not _ok(m)
    assert m["diverged"] or m["rms_force_err_contact_N"] > 10.0


@pytest.mark.slow
def test_the_stiffness_estimate_needs_no_wall_position():
    """D28a: told a wall 3 cm farther than it is, the touch-point fit still finds the plant's stiffness
    (the 0.5 scheme's estimate, from the penetration past the told x_e, is off)."""
    r = cached_run("case1", {**TOLD, "environment.K_e": 1e5, "environment.x_e": 1.27})
    assert r.metrics["rms_force_err_contact_N"] <= 0.2


def _passes_over_the_edge(r):
    s = r.signals
    t, X, dX = s["t"], s["X"], s["dX"]
    off = np.flatnonzero((X[:-1, 1] >= 0.0) & (X[1:, 1] < 0.0) & (X[:-1, 0] > 1.3)) + 1
    out = []
    for k in off:
        w = (t >= t[k]) & (t < t[k] + 1.0)
        out.append((float(np.nanmax(X[w, 0]) - X[k, 0]), float(np.nanmax(dX[w, 0]))))
    return out


@pytest.mark.slow
def test_a_wall_that_ends_does_not_run_away():
    """D29: the wall ends at y = 0 (environment.edge_t1) while the reference is still 30 cm past it. The
    default creeps past the edge (<= 6 cm within 1 s, <= 0.2 m/s: the guarded approach, 5 cm/s, plus
    the contact's release) and stays near 300 V (0.12: 292 V; 0.13, with D31: 308 V, at the
    second crossing); the 0.5 scheme shoots 33 cm at ~9 m/s with kilovolts."""
    new = cached_run("case1", {"environment.edge_t1": [0.0]})
    old = cached_run("case1", {**V05, "environment.edge_t1": [0.0]})
    passes = _passes_over_the_edge(new)
    assert len(passes) == 3 and not new.metrics["diverged"]
    assert all(past <= 0.06 and v <= 0.2 for past, v in passes), passes
    assert new.metrics["max_abs_voltage_V"] <= 320.0
    assert all(past > 0.2 and v > 3.0 for past, v in _passes_over_the_edge(old))
    assert old.metrics["not_regulating"]  # and says so
