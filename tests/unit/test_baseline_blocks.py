"""The baselines (anic.control.baselines): the gains their docstrings state, and one sample of each block
(HGO, computed torque, PI current loop, ImpedanceCT, HybridPI) against the documented equations."""

from __future__ import annotations

import numpy as np
import pytest
from _hand import coriolis, fk, gravity, jac, jac_dot, mass, np_tree, robot_dict

import anic
from anic.control import baselines as bl
from anic.control.baselines.common import reference_accel
from anic.control.blocks import ControlInputs, ObserverInputs
from anic.scenario import parts

DT = 1e-3


@pytest.fixture(scope="module")
def cfg():
    return anic.resolve("case1")


def blocks(cfg, kind):
    """(controller, observer) of ``controller.kind = kind`` built from the scenario."""
    m = anic.build({**cfg, "controller.kind": kind})
    return m.controller, m.observer


def step(c, s, X_r, dX_r, F_d, q, x2, x3, F_e):
    return c.step(s, ControlInputs(X_r=X_r, dX_r=dX_r, F_d=F_d, q=q, dq_hat=x2, i_hat=x3, F_e=F_e, dt=DT))


def test_gains_are_the_documented_numbers(cfg):
    imp, hgo = blocks(cfg, "impedance_ct")
    hyb, _ = blocks(cfg, "hybrid_pi")
    # current loop: K_pI = 2 ω_I L0 - R0 = 13.4 V/A, K_iI = ω_I² L0 = 2250 V/(A s) at ω_I = 300 rad/s
    assert bl.CURRENT_BANDWIDTH == 300.0
    np.testing.assert_allclose(np.asarray(imp.K_pI), [13.4, 13.4], rtol=1e-12)
    np.testing.assert_allclose(np.asarray(imp.K_iI), [2250.0, 2250.0], rtol=1e-12)
    np.testing.assert_allclose(np.asarray(hyb.K_pI), [13.4, 13.4], rtol=1e-12)
    # ImpedanceCT: M_d = 2.96 kg, D_c = 133 N s/m, K_fi = 5 1/s, D_d = 88.9 N s/m, K_d = 889 N/m, K_I = 2960 N/(m s)
    P = np_tree(imp)
    np.testing.assert_allclose(P["M_d"], 2000 / 675, rtol=1e-12)
    assert P["M_d"][0] == pytest.approx(2.96, abs=0.005) and P["D_c"][0] == pytest.approx(133, abs=0.5)
    assert P["K_fi"][0] == pytest.approx(5.0) and P["D_d"][0] == pytest.approx(88.9, abs=0.05)
    assert P["K_d"][0] == pytest.approx(889, abs=0.5) and P["K_I"][0] == pytest.approx(2960, abs=5)
    # HybridPI: k_v = 30, k_p = 300, k_i = 1000; K_pf = -0.46, K_vf = 45 1/s, K_if = 2.7 1/s
    H = np_tree(hyb)
    np.testing.assert_allclose([H["k_v"][0], H["k_p"][0], H["k_i"][0]], [30.0, 300.0, 1000.0])
    np.testing.assert_allclose([H["K_pf"][0], H["K_vf"][0], H["K_if"][0]], [-0.46, 45.0, 2.7], rtol=1e-12)
    # HGO: s² + (a1/ε) s + a2/ε² = (s + 60)²
    G = np_tree(hgo)
    np.testing.assert_allclose(np.roots([1.0, G["a1"] / G["eps"], G["a2"] / G["eps"] ** 2]), [-60.0, -60.0], rtol=1e-6)
    assert (bl.HGO_A1, bl.HGO_A2, bl.IMPEDANCE_FORCE_POLE, bl.HYBRID_FORCE_POLE, bl.HYBRID_LAMBDA_REF) == (2.0, 1.0, 15.0, 15.0, 1.6)


def test_hgo_step(cfg):
    _, o = blocks(cfg, "impedance_ct")
    P = np_tree(o)
    s = bl.HGOState(np.array([1.0, 0.5]), np.array([0.2, -0.1]), np.array([1.0, 2.0]))
    q, u = np.array([1.01, 0.48]), np.array([20.0, -5.0])
    new, h = o.step(s, ObserverInputs(q=q, u=u, F_e=np.zeros(2), dt=DT))
    y = q - np.array([1.0, 0.5])
    m = P["motor"]
    np.testing.assert_allclose(np.asarray(new.x1), [1.0, 0.5] + DT * (np.array([0.2, -0.1]) + 2 * 60 * y), rtol=1e-13)
    np.testing.assert_allclose(np.asarray(new.x2), [0.2, -0.1] + DT * 3600 * y, rtol=1e-12)
    np.testing.assert_allclose(
        np.asarray(new.x3), [1, 2] + DT * (u - m["R"] * [1, 2] - m["K_B"] * np.array([0.2, -0.1])) / m["L"], rtol=1e-13
    )
    assert h == {} and o.weights(new) == {}  # no network: nothing to record
    est = o.estimate(new)
    assert np.array_equal(np.asarray(est.dq), np.asarray(new.x2)) and np.array_equal(np.asarray(est.i), np.asarray(new.x3))
    s0 = o.init(np.array([0.3, 0.4]))
    assert np.asarray(s0.x1).tolist() == [0.3, 0.4] and not np.any(np.asarray(s0.x2)) and not np.any(np.asarray(s0.x3))


def test_computed_torque_and_current_loop(cfg):
    r = anic.build(cfg).controller.robot
    rd = robot_dict(r)
    q, dq, a, F = np.array([0.6, 1.1]), np.array([0.3, -0.4]), np.array([0.5, -1.5]), np.array([30.0, -4.0])
    J = jac(rd, q)
    want = mass(rd, q) @ np.linalg.solve(J, a - jac_dot(rd, q, dq) @ dq) + coriolis(rd, q, dq) @ dq + gravity(rd, q) + J.T @ F
    np.testing.assert_allclose(np.asarray(bl.computed_torque(r, q, dq, a, F)), want, rtol=1e-8)
    m = parts.motor(cfg)
    K_p, K_i = bl.current_gains(m)
    I_ref, I, integ = np.array([2.0, -1.0]), np.array([1.5, -0.2]), np.array([0.3, 0.1])
    u, integ2 = bl.current_loop(m, K_p, K_i, integ, I_ref, I, dq, DT)
    e = I_ref - I
    np.testing.assert_allclose(np.asarray(u), 1.6 * I_ref + 1.0 * dq + 13.4 * e + integ, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(integ2), integ + DT * 2250.0 * e, rtol=1e-12)


def _inputs(cfg, contact):
    rd = robot_dict(anic.build(cfg).controller.robot)
    q = np.array([0.35, 0.55]) if contact else np.array([1.2, 0.9])
    X = fk(rd, q)
    X_r = np.array([cfg["environment.x_e"] + 0.02, X[1] + 0.003]) if contact else X + [0.004, -0.003]
    # in free space a force is measured too (first touch, before the mode switches): the law must cancel it
    return (
        X_r,
        np.array([0.2, -0.15]),
        np.array([50.0, 0.0]),
        q,
        np.array([0.3, -0.2]),
        np.array([1.5, -0.7]),
        np.array([47.0, 0.0]) if contact else np.array([5.0, 1.0]),
    )


I_CUR = np.array([0.4, -0.3])  # the current loop's integral [V] in the test states


def _hand_inner_loop(P, rd, q, x2, x3, a, F_ff):
    """Computed torque on the nominal model, I_ref = τ/K_T0 and the PI current loop with
    feedforward (module docstring of anic.control.baselines): returns (I_ref, u)."""
    J = jac(rd, q)
    tau = mass(rd, q) @ np.linalg.solve(J, a - jac_dot(rd, q, x2) @ x2) + coriolis(rd, q, x2) @ x2 + gravity(rd, q) + J.T @ F_ff
    I_ref = tau / P["motor"]["K_T"]
    return I_ref, P["motor"]["R"] * I_ref + P["motor"]["K_B"] * x2 + P["K_pI"] * (I_ref - x3) + I_CUR


@pytest.mark.parametrize("contact", [False, True])
def test_impedance_ct_step(cfg, contact):
    c, _ = blocks(cfg, "impedance_ct")
    P = np_tree(c)
    rd = robot_dict(c.robot)
    X_r, dX_r, F_d, q, x2, x3, F_e = _inputs(cfg, contact)
    s = bl.ImpedanceState(
        np.array([float(contact), 0.0]),
        np.array([-2.0, 0.0]),
        np.array([3.0, -1.0]),
        np.array([0.4, -0.3]),
        np.array([0.19, -0.16]),
        np.array(1.0),
    )
    new, u, out = step(c, s, X_r, dX_r, F_d, q, x2, x3, F_e)
    cm = np.array([float(contact), 0.0])
    free = 1 - cm
    F_ref = F_d + np.array([-2.0, 0.0])
    e, de, e_f = X_r - fk(rd, q), free * dX_r - jac(rd, q) @ x2, F_ref - F_e
    ddX = (dX_r - np.array([0.19, -0.16])) / DT
    D = free * P["D_d"] + cm * P["D_c"]
    a = free * ddX + (D * de + free * P["K_d"] * e + np.array([3.0, -1.0]) + cm * e_f - free * F_e) / P["M_d"]
    I_ref, want_u = _hand_inner_loop(P, rd, q, x2, x3, a, F_e)
    np.testing.assert_allclose(np.asarray(u), want_u, rtol=1e-7)
    np.testing.assert_allclose(np.asarray(new.i_task), [3.0, -1.0] + DT * (free * P["K_I"] * e + cm * P["K_fi"] * e_f), rtol=1e-10)
    np.testing.assert_allclose(np.asarray(new.i_cur), [0.4, -0.3] + DT * P["K_iI"] * (I_ref - x3), rtol=1e-7)
    np.testing.assert_allclose(np.asarray(new.f_offset), np.array([-2.0, 0.0]) * np.exp(-DT / 0.05), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(new.dX_prev), dX_r)
    np.testing.assert_allclose(np.asarray(out["F_ref"]), F_ref)
    np.testing.assert_allclose(np.asarray(out["I_ref"]), I_ref, rtol=1e-7)
    assert set(out) == {"contact", "F_ref", "I_ref"} and set(type(c).SIGNALS) == {"I_ref"}
    assert np.asarray(out["contact"]).tolist() == cm.tolist() and c.weights(new) == {}
    assert np.asarray(new.contact).tolist() == cm.tolist()


@pytest.mark.parametrize("contact", [False, True])
def test_hybrid_pi_step(cfg, contact):
    c, _ = blocks(cfg, "hybrid_pi")
    P = np_tree(c)
    rd = robot_dict(c.robot)
    X_r, dX_r, F_d, q, x2, x3, F_e = _inputs(cfg, contact)
    ip, iF = np.array([0.5, -0.2]), np.array([4.0, 0.0])
    s = bl.HybridState(
        np.array([float(contact), 0.0]), np.array([-2.0, 0.0]), ip, iF, np.array([0.4, -0.3]), np.array([0.19, -0.16]), np.array(1.0)
    )
    new, u, out = step(c, s, X_r, dX_r, F_d, q, x2, x3, F_e)
    cm = np.array([float(contact), 0.0])
    S = 1 - cm
    J = jac(rd, q)
    F_ref = F_d + np.array([-2.0, 0.0])
    e, de, e_f = X_r - fk(rd, q), dX_r - J @ x2, F_ref - F_e
    ddX = (dX_r - np.array([0.19, -0.16])) / DT
    a_p = ddX + P["k_v"] * de + P["k_p"] * e + ip
    F_cmd = F_ref + P["K_pf"] * e_f + iF
    a = S * a_p - cm * P["K_vf"] * (J @ x2)
    I_ref, want_u = _hand_inner_loop(P, rd, q, x2, x3, a, S * F_e + cm * F_cmd)
    np.testing.assert_allclose(np.asarray(u), want_u, rtol=1e-7)
    np.testing.assert_allclose(np.asarray(new.i_pos), ip + DT * S * P["k_i"] * e, rtol=1e-10)
    np.testing.assert_allclose(np.asarray(new.i_force), iF + DT * cm * P["K_if"] * e_f, rtol=1e-10)
    np.testing.assert_allclose(np.asarray(new.i_cur), [0.4, -0.3] + DT * P["K_iI"] * (I_ref - x3), rtol=1e-7)
    np.testing.assert_allclose(np.asarray(out["I_ref"]), I_ref, rtol=1e-7)
    np.testing.assert_allclose(np.asarray(out["F_ref"]), F_ref)
    np.testing.assert_allclose(np.asarray(new.f_offset), np.array([-2.0, 0.0]) * np.exp(-DT / 0.05), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(new.dX_prev), dX_r)


def test_hybrid_pi_transfers_its_integrals_at_the_mode_switches(cfg):
    c, _ = blocks(cfg, "hybrid_pi")
    rd = robot_dict(c.robot)
    X_r, dX_r, F_d, q, x2, x3, _ = _inputs(cfg, True)
    J = jac(rd, q)
    Jinv = np.linalg.inv(J)
    Lam = np.diag(Jinv.T @ mass(rd, q) @ Jinv)  # Λ0 = J^-T M0 J^-1
    ip, iF = np.array([0.5, -0.2]), np.array([4.0, 1.0])
    s = bl.HybridState(np.zeros(2), np.zeros(2), ip, iF, np.zeros(2), dX_r, np.array(1.0))
    new, _, _ = step(c, s, X_r, dX_r, F_d, q, x2, x3, np.array([12.0, 0.0]))  # entry
    np.testing.assert_allclose(np.asarray(new.i_force)[0], Lam[0] * ip[0] + DT * float(c.K_if[0]) * 0.0, rtol=1e-9)
    s = s.replace(contact=np.array([1.0, 0.0]))
    X_out = X_r - np.array([0.05, 0.0])  # the reference left the wall
    new, _, _ = step(c, s, X_out, dX_r, F_d, q, x2, x3, np.array([12.0, 0.0]))
    e = X_out - fk(rd, q)
    np.testing.assert_allclose(np.asarray(new.i_pos), [iF[0] / Lam[0], ip[1]] + DT * np.asarray(c.k_i) * e, rtol=1e-9)


@pytest.mark.parametrize("kind", ["impedance_ct", "hybrid_pi"])
def test_gains_are_per_axis_and_designed_from_keyword_values(cfg, kind):
    c, _ = blocks(cfg, kind)
    for name, v in np_tree(c).items():
        if name not in ("robot", "motor", "wall", "tau_force", "posture"):  # posture: None on a square arm
            assert np.shape(v) == (2,), (kind, name)
    cls = type(c)
    with pytest.raises(TypeError):  # the design values are keyword-only
        cls.design(c.robot, c.motor, c.wall, 10.0)
    # a scalar pole per axis: the same gains as the scenario's Λ_free = [10, 10]
    kw = dict(force_pole=15.0, K_e=2000.0, current_bandwidth=300.0, tau_force=0.05, **({"lambda_ref": 1.6} if kind == "hybrid_pi" else {}))
    d = cls.design(c.robot, c.motor, c.wall, pole=np.array([10.0, 10.0]), **kw)
    for name, v in np_tree(d).items():
        if name not in ("robot", "motor", "wall"):
            np.testing.assert_allclose(np.asarray(v, float), np.asarray(np_tree(c)[name], float), rtol=1e-12, err_msg=name)


def test_the_registry_builds_each_baseline(cfg):
    m = anic.build({**cfg, "controller.kind": "impedance_ct"})
    assert isinstance(m.controller, bl.ImpedanceCT) and isinstance(m.observer, bl.HighGainObserver) and m.measured_current
    m = anic.build({**cfg, "controller.kind": "hybrid_pi"})
    assert isinstance(m.controller, bl.HybridPI) and m.measured_current
    m = anic.build({**cfg, "controller.kind": "anic_hgo"})
    assert isinstance(m.observer, bl.HighGainObserver) and not m.measured_current
    with pytest.raises(anic.ConfigError, match="unknown controller 'hybird_pi' .did you mean 'hybrid_pi'"):
        anic.CONTROLLERS["hybird_pi"]


def test_reference_acceleration_is_zero_at_the_first_sample():
    dX, prev = np.array([0.3, -0.2]), np.array([0.1, 0.1])
    np.testing.assert_array_equal(np.asarray(reference_accel(dX, prev, np.array(0.0), DT)), [0.0, 0.0])
    np.testing.assert_allclose(np.asarray(reference_accel(dX, prev, np.array(1.0), DT)), (dX - prev) / DT)
