"""The EDRM's right-hand side (Eqs. 7-8), friction, disturbances, the motor, RK4 and the power terms,
at fixed states against NumPy written from the equations (not from anic's functions)."""

from __future__ import annotations

import numpy as np
import pytest
from _hand import coriolis, fk, gravity, jac, mass, np_tree, robot_dict

import anic
from anic.world import drive
from anic.world import motor as motor_mod
from anic.world import plant as plant_mod


@pytest.fixture(scope="module")
def plant():
    return anic.build(anic.resolve("case3")).plant  # Case 3: the larger, nonzero disturbances


def hand_rhs(p, t, q, dq, i, u, i_max=None):
    P = np_tree(p)
    rd = robot_dict(p.robot)
    X = fk(rd, q)
    F = np.array([P["environment"]["K_e"] * max(X[0] - P["environment"]["x_e"], 0.0), 0.0])
    d = P["disturbance"]
    tau_d = d["scale"] * (d["tau_cos"] * np.cos(d["tau_freq"] * t) + d["tau_sin"] * np.sin(d["tau_freq"] * t))
    u_e = d["scale"] * (d["u_cos"] * np.cos(d["u_freq"] * t) + d["u_sin"] * np.sin(d["u_freq"] * t))
    tau_f = P["viscous"] * dq + P["coulomb"] * np.tanh(dq / P["v_smooth"])
    m = P["motor"]
    tau = m["K_T"] * i - tau_f - tau_d - jac(rd, q).T @ F
    ddq = np.linalg.solve(mass(rd, q), tau - coriolis(rd, q, dq) @ dq - gravity(rd, q))
    di = (u - m["R"] * i - m["K_B"] * dq - u_e) / m["L"]
    if i_max is not None:
        di = np.where((np.abs(i) >= i_max) & (di * i > 0), 0.0, di)
    return dq, ddq, di


# a state in contact (x > x_e = 1.3 m), moving, with currents: every term of Eqs. (7)-(8) is active
Q = np.array([0.25, 0.45])
DQ = np.array([0.7, -0.004])  # joint 2 inside the Coulomb smoothing band (|q̇| < v_smooth)
I = np.array([2.5, -1.1])
U = np.array([30.0, -8.0])
T = 0.37


def test_state_is_in_contact_and_disturbed(plant):
    X = fk(robot_dict(plant.robot), Q)
    assert X[0] > float(plant.environment.x_e) + 0.1
    assert float(plant.disturbance.scale) > 0


def test_rhs_equals_eqs_7_and_8(plant):
    d = plant_mod.rhs(plant, T, plant_mod.PlantState(Q, DQ, I), U)
    dq, ddq, di = hand_rhs(plant, T, Q, DQ, I, U)
    np.testing.assert_allclose(np.asarray(d.q), dq, rtol=1e-14)
    np.testing.assert_allclose(np.asarray(d.dq), ddq, rtol=1e-10)
    np.testing.assert_allclose(np.asarray(d.i), di, rtol=1e-10)


def test_each_term_moves_the_rhs(plant):
    """Friction, τ_d, u_e and the wall each change the rates (so none can silently drop out)."""
    base = plant_mod.rhs(plant, T, plant_mod.PlantState(Q, DQ, I), U)
    no_dist = plant.replace(disturbance=plant.disturbance.replace(scale=np.asarray(0.0)))
    no_fric = plant.replace(viscous=np.zeros(2), coulomb=np.zeros(2))
    no_wall = plant.replace(environment=plant.environment.replace(K_e=np.asarray(0.0)))
    for p, which in ((no_dist, ("dq", "i")), (no_fric, ("dq",)), (no_wall, ("dq",))):
        d = plant_mod.rhs(p, T, plant_mod.PlantState(Q, DQ, I), U)
        hand = hand_rhs(p, T, Q, DQ, I, U)
        for k, h in zip(("q", "dq", "i"), hand):
            np.testing.assert_allclose(np.asarray(getattr(d, k)), h, rtol=1e-10)
        for k in which:
            assert np.max(np.abs(np.asarray(getattr(d, k)) - np.asarray(getattr(base, k)))) > 1e-3, k


def test_friction_and_disturbances_by_value(plant):
    P = np_tree(plant)
    f = np.asarray(plant_mod.friction(plant, DQ))
    np.testing.assert_allclose(f, P["viscous"] * DQ + P["coulomb"] * np.tanh(DQ / 0.01), rtol=1e-14)
    # paper Sec. 5.2, Case 3: τ_d = [-5 cos 2t, 5 sin t] N m, u_e = [-2 cos 3t, sin 2t] V
    np.testing.assert_allclose(np.asarray(plant.disturbance.tau(T)), [-5 * np.cos(2 * T), 5 * np.sin(T)], rtol=1e-14)
    np.testing.assert_allclose(np.asarray(plant.disturbance.voltage(T)), [-2 * np.cos(3 * T), np.sin(2 * T)], rtol=1e-14)
    # paper Sec. 5.2: viscous [3, 1] N m s/rad, Coulomb [0.8, 1.1] N m
    np.testing.assert_allclose(P["viscous"], [3.0, 1.0])
    np.testing.assert_allclose(P["coulomb"], [0.8, 1.1])


def test_motor_current_rate_and_torque():
    m = motor_mod.MotorParams(np.array([0.02, 0.03]), np.array([1.5, 2.0]), np.array([0.9, 1.1]), np.array([8.0, 12.0]))
    i, dq, u, u_e = np.array([2.0, -1.0]), np.array([0.5, 0.3]), np.array([10.0, -4.0]), np.array([0.7, -0.2])
    np.testing.assert_allclose(
        np.asarray(motor_mod.current_rate(m, i, dq, u, u_e)), [(10 - 3.0 - 0.45 - 0.7) / 0.02, (-4 + 2.0 - 0.33 + 0.2) / 0.03], rtol=1e-14
    )
    np.testing.assert_allclose(np.asarray(motor_mod.current_rate(m, i, dq, u)), [(10 - 3.0 - 0.45) / 0.02, (-4 + 2.0 - 0.33) / 0.03])
    np.testing.assert_allclose(np.asarray(motor_mod.torque(m, i)), [16.0, -12.0])


def _hand_rk4(p, t, x, u, dt, substeps, i_max=None):
    h = dt / substeps
    q, dq, i = x
    for k in range(substeps):
        tk = t + k * h
        f = lambda tt, a, b, c: hand_rhs(p, tt, a, b, c, u, i_max)
        k1 = f(tk, q, dq, i)
        k2 = f(tk + h / 2, *(s + h / 2 * r for s, r in zip((q, dq, i), k1)))
        k3 = f(tk + h / 2, *(s + h / 2 * r for s, r in zip((q, dq, i), k2)))
        k4 = f(tk + h, *(s + h * r for s, r in zip((q, dq, i), k3)))
        q, dq, i = (s + h / 6 * (a + 2 * b + 2 * c + d) for s, a, b, c, d in zip((q, dq, i), k1, k2, k3, k4))
    return q, dq, i


@pytest.mark.parametrize("substeps", [None, 1, 3])
def test_rk4_step_equals_the_classic_scheme(plant, substeps):
    if substeps is None:  # the default: one step per control period
        x, substeps = plant_mod.rk4_step(plant, T, plant_mod.PlantState(Q, DQ, I), U, 1e-3), 1
    else:
        x = plant_mod.rk4_step(plant, T, plant_mod.PlantState(Q, DQ, I), U, 1e-3, substeps)
    want = _hand_rk4(plant, T, (Q, DQ, I), U, 1e-3, substeps)
    for k, w in zip(("q", "dq", "i"), want):
        np.testing.assert_allclose(np.asarray(getattr(x, k)), w, rtol=1e-12, atol=1e-15)


def test_current_limit_stops_the_current_growing_beyond_the_limit(plant):
    act = drive.ActuatorParams(np.asarray(0.0), np.asarray(2.0), limit_current=True)
    p = plant.replace(actuator=act)
    i = np.array([2.0, -1.1])  # joint 1 at the limit and pushed further, joint 2 inside it
    for u in (np.array([300.0, -8.0]), np.array([-300.0, 80.0])):
        d = plant_mod.rhs(p, T, plant_mod.PlantState(Q, DQ, i), u)
        np.testing.assert_allclose(np.asarray(d.i), hand_rhs(p, T, Q, DQ, i, u, i_max=2.0)[2], rtol=1e-10)
    d = plant_mod.rhs(p, T, plant_mod.PlantState(Q, DQ, i), np.array([300.0, -8.0]))
    assert float(d.i[0]) == 0.0 and float(d.i[1]) != 0.0
    d = plant_mod.rhs(p, T, plant_mod.PlantState(Q, DQ, i), np.array([-300.0, -8.0]))
    assert float(d.i[0]) < 0.0  # driven back inside: allowed
    ineg = np.array([-2.5, 0.0])
    d = plant_mod.rhs(p, T, plant_mod.PlantState(Q, DQ, ineg), np.array([-300.0, 0.0]))
    assert float(d.i[0]) == 0.0  # beyond -I_max and pushed further negative
    assert np.asarray(drive.limit_current_rate(act.replace(limit_current=False), i, np.array([5.0, 5.0]))).tolist() == [5.0, 5.0]


def test_rk4_step_holds_the_current_within_the_limit(plant):
    """A step that starts below I_max ends at most at I_max (the rate rule alone overshoots)."""
    act = drive.ActuatorParams(np.asarray(0.0), np.asarray(2.0), limit_current=True)
    p = plant.replace(actuator=act)
    x0 = plant_mod.PlantState(Q, DQ, np.array([1.5, -1.5]))
    u = np.array([900.0, -900.0])  # di/dt ~ ±3e4 A/s: one unlimited step would end near ±30 A
    free = plant_mod.rk4_step(plant, T, x0, u, 1e-3)
    assert np.all(np.abs(np.asarray(free.i)) > 10.0)
    x = plant_mod.rk4_step(p, T, x0, u, 1e-3, 2)
    np.testing.assert_array_equal(np.asarray(x.i), [2.0, -2.0])
    inside = plant_mod.rk4_step(p, T, x0, np.array([5.0, -5.0]), 1e-3)  # staying below the limit: untouched
    want = _hand_rk4(plant, T, (Q, DQ, np.array([1.5, -1.5])), np.array([5.0, -5.0]), 1e-3, 1)
    assert np.all(np.abs(want[2]) < 2.0)
    np.testing.assert_allclose(np.asarray(inside.i), want[2], rtol=1e-12)
    np.testing.assert_array_equal(np.asarray(drive.clamp_current(None, np.array([9.0]))), [9.0])


def test_stored_energy_away_from_the_wall_has_no_wall_term(plant):
    rd = robot_dict(plant.robot)
    q = np.array([2.2, 0.9])  # x = -1.0 m, far from the wall at 1.3 m
    assert fk(rd, q)[0] < float(plant.environment.x_e) - 2.0
    x = plant_mod.PlantState(q, DQ, I)
    V = (rd["m1"] + rd["m2"]) * rd["g"] * rd["l1"] * np.sin(q[0]) + rd["m2"] * rd["g"] * rd["l2"] * np.sin(q[0] + q[1])
    E = 0.5 * DQ @ mass(rd, q) @ DQ + V + 0.5 * np.sum(np_tree(plant)["motor"]["L"] * I**2)
    assert float(plant_mod.stored_energy(plant, x)) == pytest.approx(E, rel=1e-12)


def test_stored_energy_and_power_terms(plant):
    P = np_tree(plant)
    rd = robot_dict(plant.robot)
    x = plant_mod.PlantState(Q, DQ, I)
    pen = fk(rd, Q)[0] - P["environment"]["x_e"]
    V = (rd["m1"] + rd["m2"]) * rd["g"] * rd["l1"] * np.sin(Q[0]) + rd["m2"] * rd["g"] * rd["l2"] * np.sin(Q[0] + Q[1])
    E = 0.5 * DQ @ mass(rd, Q) @ DQ + V + 0.5 * np.sum(P["motor"]["L"] * I**2) + 0.5 * P["environment"]["K_e"] * pen**2
    assert float(plant_mod.stored_energy(plant, x)) == pytest.approx(E, rel=1e-12)
    sup, dis, conv = plant_mod.power_balance(plant, T, x, U)
    d = P["disturbance"]
    tau_d = d["scale"] * (d["tau_cos"] * np.cos(d["tau_freq"] * T) + d["tau_sin"] * np.sin(d["tau_freq"] * T))
    u_e = d["scale"] * (d["u_cos"] * np.cos(d["u_freq"] * T) + d["u_sin"] * np.sin(d["u_freq"] * T))
    assert float(sup) == pytest.approx(U @ I - u_e @ I - tau_d @ DQ, rel=1e-12)
    tau_f = P["viscous"] * DQ + P["coulomb"] * np.tanh(DQ / P["v_smooth"])
    assert float(dis) == pytest.approx(np.sum(P["motor"]["R"] * I**2) + tau_f @ DQ, rel=1e-12)
    assert float(conv) == pytest.approx(np.sum((P["motor"]["K_T"] - P["motor"]["K_B"]) * I * DQ), rel=1e-12)


@pytest.mark.parametrize("inside", [True, False])
def test_a_damped_wall_dissipates_its_damping_power(plant, inside):
    """With B_e > 0 the wall's non-conservative part (F_e - K_e p) ẋ counts as dissipated, in
    contact; off the wall nothing is added (F_e = 0 and no spring)."""
    P = np_tree(plant)
    rd = robot_dict(plant.robot)
    q = Q if inside else np.array([2.2, 0.9])
    damped = plant.replace(environment=plant.environment.replace(B_e=np.asarray(35.0)))
    x = plant_mod.PlantState(q, DQ, I)
    X, dX = fk(rd, q), jac(rd, q) @ DQ
    pen = X[0] - P["environment"]["x_e"]
    assert (pen > 0) == inside and abs(dX[0]) > 0.05 and abs(dX[1]) > 0.05
    F = max(P["environment"]["K_e"] * pen + 35.0 * dX[0], 0.0) if inside else 0.0
    tau_f = P["viscous"] * DQ + P["coulomb"] * np.tanh(DQ / P["v_smooth"])
    wall = (F - P["environment"]["K_e"] * pen) * dX[0] if inside else 0.0
    _, dis, _ = plant_mod.power_balance(damped, T, x, U)
    assert float(dis) == pytest.approx(np.sum(P["motor"]["R"] * I**2) + tau_f @ DQ + wall, rel=1e-12)
    assert (abs(wall) > 1.0) == inside
