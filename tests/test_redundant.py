"""Redundant arms (issue 20, point 1; D30, anic.control.redundancy): more joints than task coordinates.

The algebra is checked on the planar3 preset's nominal arm at random poses (J J̄ = I, no task acceleration
from the null-space torque, the damping rule at a singular pose), the scenario layer on its sizes (task
keys per task coordinate, joint keys per joint, a task larger than the arm refused), and the closed loop on
planar3 itself: within Case 1's bounds, and clearly worse without the null-space posture term."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("pinocchio", reason="pin (Pinocchio) not installed (pip install -e '.[test]')")

import anic  # noqa: E402
from anic.control.redundancy import damping, null_space_torque, osc_inverse, posture  # noqa: E402
from anic.errors import ConfigError  # noqa: E402
from anic.scenario.parts import nominal  # noqa: E402
from anic.scenario.resolve import resolve  # noqa: E402

DURATION = 50.0  # Case 1's whole run: the self-motion left alone drifts late (after ~20 s)


@pytest.fixture(scope="module")
def nom():
    return nominal(resolve("planar3", {"simulation.duration": 2.0}))


def test_the_dynamically_consistent_inverse_and_the_null_space_projection(nom):
    r, post = nom.robot, nom.posture
    assert post is not None and post.q_rest.shape == (3,)
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = jnp.asarray(rng.uniform(-2.5, 2.5, 3))
        J, M = r.jacobian(q), r.mass(q)
        if float(damping(J, post.w0, post.lambda2_max)) > 0:
            continue  # near a singular pose: damped, checked below
        Jb = osc_inverse(J, M, post)
        np.testing.assert_allclose(J @ Jb, np.eye(2), atol=1e-10)  # a right inverse
        np.testing.assert_allclose(M @ Jb, J.T @ jnp.linalg.inv(J @ jnp.linalg.inv(M) @ J.T), rtol=1e-9, atol=1e-9)  # M J̄ = Jᵀ Λ
        tau = jnp.asarray(rng.normal(size=3))
        t_null = null_space_torque(J, M, tau)
        np.testing.assert_allclose(J @ jnp.linalg.solve(M, t_null), 0.0, atol=1e-10)  # no task acceleration
        assert float(jnp.linalg.norm(t_null)) > 1e-3  # and not zero: one direction of self-motion
        np.testing.assert_allclose(null_space_torque(J, M, t_null), t_null, atol=1e-10)  # a projection


def test_the_damping_rule_acts_only_near_a_singular_pose(nom):
    r, post = nom.robot, nom.posture
    stretched = jnp.array([0.3, 0.0, 0.0])  # all links in a line: the task Jacobian loses rank
    J = r.jacobian(stretched)
    lam2 = float(damping(J, post.w0, post.lambda2_max))
    assert lam2 == pytest.approx(float(post.lambda2_max), rel=1e-6)  # full damping at w = 0
    Jb = osc_inverse(J, r.mass(stretched), post)
    assert np.all(np.isfinite(Jb)) and float(jnp.abs(Jb).max()) < 1e3
    assert float(damping(r.jacobian(post.q_rest), post.w0, post.lambda2_max)) == 0.0  # none at the start pose


def test_a_square_arm_has_no_posture_term():
    m = anic.build(resolve("case1", {"simulation.duration": 2.0}))
    assert m.controller.posture is None
    for kind in ("impedance_ct", "hybrid_pi", "force_pi"):
        assert anic.build(resolve("case1", {"simulation.duration": 2.0, "controller.kind": kind})).controller.posture is None
    assert posture(nominal(resolve("case1", {"simulation.duration": 2.0})).robot, [1.0, 0.5]) is None


def test_the_sizes_of_a_redundant_scenario():
    cfg = resolve("planar3", {"controller.K_c1": 120.0, "simulation.duration": 2.0})
    assert cfg["controller.K_c1"] == [120.0, 120.0]  # one number: every task coordinate (2)
    cfg = resolve("planar3", {"controller.K_c2": 4.0, "simulation.duration": 2.0})
    assert cfg["controller.K_c2"] == [4.0, 4.0, 4.0]  # one number: every joint (3)
    with pytest.raises(ConfigError, match=r"controller.Lambda_free.*2 numbers, one per task coordinate"):
        resolve("planar3", {"controller.Lambda_free": [10.0, 10.0, 10.0]})
    with pytest.raises(ConfigError, match=r"controller.q_rest.*3 numbers"):
        resolve("planar3", {"controller.q_rest": [0.1, 0.2]})
    with pytest.raises(ConfigError, match=r"robot.task_axes.*3 coordinates.*only 2 joints"):
        resolve("light_arm", {"robot.task_axes": ["x", "y", "z"]})
    with pytest.raises(ConfigError, match=r"fixes.coupling_term.*square Jacobian"):
        anic.build(resolve("planar3", {"fixes.coupling_term": False, "simulation.duration": 2.0}))


@pytest.fixture(scope="module")
def runs():  # two 50 s runs of one compiled shape (~20 s)
    out = {}
    for name, extra in (("default", {}), ("no_null", {"controller.K_null": [0.0, 0.0, 0.0]})):
        out[name] = anic.run("planar3", {"simulation.duration": DURATION, **extra}).metrics
    return out


@pytest.mark.slow
def test_planar3_meets_case1s_bounds(runs):
    m = runs["default"]
    assert not m["diverged"] and not m["not_regulating"] and m["contact_entries"] >= 1
    assert m["rms_pos_err_free_m"] <= 0.010 and m["rms_force_err_contact_N"] <= 1.0
    assert m["max_abs_voltage_V"] <= 300.0 and m["rms_voltage_step_V"] <= 2.0


@pytest.mark.slow
def test_without_the_null_space_term_the_loop_is_worse(runs):
    """The redundancy left to drift (K_null = 0) costs the bounds: the self-motion the task loop does not
    see flips the elbows on the third pass (measured over 50 s: 6.4 -> 11.8 mm, 0.15 -> 3.1 N)."""
    a, b = runs["default"], runs["no_null"]
    assert b["rms_force_err_contact_N"] > 5.0 * a["rms_force_err_contact_N"] and b["rms_force_err_contact_N"] > 1.5
    assert b["rms_pos_err_free_m"] > 1.4 * a["rms_pos_err_free_m"]


def test_compare_on_a_redundant_arm_reports_the_square_only_entries(tmp_path):
    res = anic.compare("planar3", {"simulation.duration": 2.0}, only="anic,as_printed,impedance_ct", out=tmp_path / "c", figures=False)
    assert set(res) == {"anic", "impedance_ct"}
    text = (tmp_path / "c" / "comparison.md").read_text()
    assert "Not applicable to this scenario" in text and "`as_printed`: `fixes.coupling_term`" in text
    assert not res["impedance_ct"].metrics["diverged"]


def test_montecarlo_and_tune_on_a_redundant_arm(tmp_path):
    """Both studies draw and run the redundant arm's plants (5 s: to the first contact): every Monte Carlo
    draw valid and within the default criterion; the tuner's start evaluated on valid, regulated draws."""
    summary = anic.run_study("planar3", {"simulation.duration": 5.0}, runs=4, out=tmp_path / "mc", figures=False)
    assert summary["runs"] == 4 and summary["success"]["count"] == 4
    res = anic.tune(
        "planar3", {"simulation.duration": 5.0}, out=tmp_path / "t", generations=1, population=4, draws=2, heldout=2, figures=False
    )
    # the scenario's gains on 2 + 2 draws, 4 candidates on 2, and the best on the 2 held-out ones if it beat them
    assert res["generations"] == 1 and res["runs"] == 4 + 8 + (2 if res["best"]["overrides"] else 0)
    before = res["before"]["heldout"]
    assert before["invalid"] == 0 and before["diverged"] == 0 and before["objective"] < 10.0


def test_the_realtime_controller_of_a_redundant_arm_reproduces_the_simulation():
    """RealtimeController on planar3: q per joint (3) and F_e per task axis (2) in, 3 voltages out, the same as
    the simulated loop's when fed its recorded measurements (no noise or delay in the preset)."""
    cfg = resolve("planar3", {"simulation.duration": 0.3})
    ctrl = anic.RealtimeController(cfg)
    sig = {k: np.asarray(v) for k, v in anic.simulate(anic.build(cfg))[0].items()}
    us = np.array([ctrl.step(sig["q"][k], sig["F_meas"][k]) for k in range(sig["t"].size)])
    assert us.shape == (300, 3) and ctrl.healthy
    np.testing.assert_allclose(us, sig["u"], rtol=1e-6, atol=1e-6 * np.abs(sig["u"]).max())
    with pytest.raises(anic.ArgumentError, match=r"F_e.*expected 2 values \(one per task axis\)"):
        ctrl.step(sig["q"][0], np.zeros(3))


def test_the_posture_torque_pulls_toward_q_rest_and_damps_self_motion(nom):
    """The null-space term's signs without a closed loop: displaced along the self-motion (the null space
    of J at q_rest), the torque does positive work toward q_rest; moving along it, the damping opposes."""
    r, post = nom.robot, nom.posture
    q_rest = post.q_rest
    J, M = r.jacobian(q_rest), r.mass(q_rest)
    _, _, Vt = np.linalg.svd(np.asarray(J))
    v = jnp.asarray(Vt[-1])  # the self-motion direction (J v = 0)
    for s in (0.05, -0.05):
        q = q_rest + s * v
        tau = post.torque(r.jacobian(q), r.mass(q), q, jnp.zeros(3))
        assert float(tau @ (q_rest - q)) > 0.0
    tau = post.torque(J, M, q_rest, 0.1 * v)
    assert float(tau @ v) < 0.0
