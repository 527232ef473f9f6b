"""The robust force loop (D28, ``fixes.robust_force_loop``), the mode rule from the measured force (D29,
``fixes.force_mode_rule``) and the contact models of issue 19 (Hunt-Crossley, surface friction, a surface
that ends), one sample at a time against NumPy oracles written from the equations of
docs/paper-deviations.md. No simulation."""

from __future__ import annotations

import numpy as np
import pytest
from _hand import fk, jac, mass, np_tree, robot_dict

import anic
from anic.control import contact_mode
from anic.control import controller as ctrl
from anic.control.blocks import ControlInputs
from anic.control.laws import robust
from anic.world.contact import Edged, HuntCrossley, KelvinVoigt, Tilted

DT = 1e-3
#: the fields of the ANIC's own state; the others belong to its contact law's (``state.law``)
CORE = {"W1", "W2", "contact", "f_offset", "s_prev", "ds", "started", "x_offset", "blend"}


@pytest.fixture(scope="module")
def params():
    return anic.build(anic.resolve("case1")).controller


def _with(s, **kw):
    """``s`` with fields replaced, each in the ANIC's state or in its contact law's."""
    law = {k: v for k, v in kw.items() if k not in CORE}
    return s.replace(law=s.law.replace(**law), **{k: v for k, v in kw.items() if k in CORE})


def _step(p, s, X_r, dX_r, F_d, q, x2h, x3h, F_e):
    return ctrl.step(p, s, ControlInputs(X_r=X_r, dX_r=dX_r, F_d=F_d, q=q, dq_hat=x2h, i_hat=x3h, F_e=F_e, dt=DT))


def _flat(s):
    d = np_tree(s)
    return {**d, **d.pop("law")}


def _contact_state(p, *, K=3000.0, B=40.0, I=4.0, x_s=1.31, F_s=0.5):
    """A state in contact along the normal for a while: running means of a wall K Δx + B v (Δx = 12 and 10 mm,
    v = 50 and -40 mm/s: two samples' spread, so that the fit is determined), a force integral I [N], the touch
    point x_s."""
    s = p.init(2)
    dx = np.array([0.012, 0.010])
    v = np.array([0.05, -0.04])
    dF = K * dx + B * v
    stats = np.array([np.mean(dx * dx), np.mean(dx * v), np.mean(v * v), np.mean(dx * dF), np.mean(v * dF)])
    return _with(
        s,
        contact=np.array([1.0, 0.0]),
        started=np.array(1.0),
        f_int=np.array([I, 0.0]),
        x_s=np.array(x_s),
        F_s=np.array(F_s),
        wall_stats=stats,
        F_d_prev=np.array(49.0),
        f_offset=np.array([-3.0, 0.0]),
        X_prev=np.array([1.32, 0.5]),
        v_corr=np.zeros(2),
    )


def test_the_wall_fit_recovers_stiffness_and_damping(params):
    K, B = params.law.wall_estimate(params, _contact_state(params, K=3000.0, B=40.0).law)
    assert float(K) == pytest.approx(3000.0, rel=1e-4) and float(B) == pytest.approx(40.0, rel=1e-3)
    # without data the prior: the told stiffness, no damping; a falling secant is held at the floor
    K0, B0 = params.law.wall_estimate(params, params.init(2).law)
    assert float(K0) == pytest.approx(2000.0) and float(B0) == 0.0
    Kf, _ = params.law.wall_estimate(params, _contact_state(params, K=-500.0, B=0.0).law)
    assert float(Kf) == pytest.approx(robust.K_HAT_FLOOR * 2000.0)


def _inputs(p, F_e_n=47.0):
    rd = robot_dict(p.robot)
    q = np.array([0.35, 0.55])
    X = fk(rd, q)
    X_r = np.array([X[0] + 0.002, X[1] + 0.003])
    return (X_r, np.array([0.2, -0.15]), np.array([50.0, 0.0]), q, np.array([0.04, -0.03]), np.array([2.5, -1.2]), np.array([F_e_n, 0.0]))


def _hand_normal(p, s, X_r, dX_r, F_d, q, x2h, x3h, F_e):
    """ẑ1,n, K_n, the integral I and the fed force of D28 (contact held, not entered), from the equations."""
    P, S = {**np_tree(p), **np_tree(p.law)}, _flat(s)
    rd = robot_dict(p.robot)
    J = jac(rd, q)
    dXh = J @ x2h
    m_n = 1.0 / (J @ np.linalg.solve(mass(rd, q), J.T))[0, 0]
    xx, xv, vv, xF, vF = S["wall_stats"]  # (D28a) with its priors
    A = np.array([[xx + 1e-10, xv], [xv, vv + 1e-6]])
    K_w, B_w = np.linalg.solve(A, [xF + 1e-10 * P["wall"]["K_e"], vF])
    K_w, B_w = max(K_w, 0.05 * P["wall"]["K_e"]), max(B_w, 0.0)
    G, c, zeta, beta, kappa = P["force_gain"], P["force_feedthrough"], P["damping_ratio"], P["damping_credit"], P["integral_ratio"]
    g = 1.0 + G - c
    fp, pp, _, mF, mP = S["push_stats"]  # (D28g) the push feedthrough and the raised floor
    g_hat = min(P["push_following"] * np.clip((fp - mF * mP) / (pp - mP * mP + robust.PUSH_PRIOR), 0.0, 1.0), robust.G_HAT_MAX)
    K_floor = min(P["K_contact"] * (1 + (g - 1) * g_hat) / (1 - g_hat), P["K_c1"][0])
    K_n = np.clip(2 * zeta * np.sqrt(g * K_w * m_n) - beta * g * B_w, K_floor, P["K_c1"][0])  # (D28b)
    F_ref = F_d[0] + S["f_offset"][0]
    F1, F2 = S["F_prev"]
    F_n = (F_e[0] + 2 * F1 + F2) / 4  # (D28f) the binomial mean of three samples
    e_f = F_ref - F_n
    w = np.clip(F_e[0] / P["contact_force_on"], 0.0, 1.0)  # the raw force: a loss is not delayed
    I = S["f_int"][0] + DT * kappa * K_n * g / m_n * w * e_f  # (D28c)
    v_ff = P["force_rate_ff"] * (F_d[0] - S["F_d_prev"]) / DT / K_w
    return dict(
        K_n=K_n,
        I=I,
        z1=w * (v_ff - dXh[0] + (G * e_f + I) / K_n) + (1 - w) * (P["search_speed"] - dXh[0]),  # (D28d)
        fed=c * F_n + (1 - c) * F_ref,  # (D28e)
    )


@pytest.mark.parametrize(
    "F_e_n, F_prev, push",
    [
        (47.0, (47.0, 47.0), (0.0, 0.0)),  # pressing, a steady force
        (47.0, (51.0, 44.0), (0.0, 0.0)),  # pressing, the three-sample mean differs from the sample (D28f)
        (47.0, (47.0, 47.0), (0.9, 1.0)),  # pressing on a contact whose force follows the push, g = 0.9 (D28g)
        (2.0, (2.0, 2.0), (0.0, 0.0)),  # a weak force (the guard fades in)
        (0.0, (0.0, 0.0), (0.0, 0.0)),  # none
    ],
)
def test_the_normal_channel_in_contact(params, F_e_n, F_prev, push):
    """ẑ1,n = w (Ḟ_d/K̂ − ẋ + (G e_f + I)/K_n) + (1 − w)(v_search − ẋ), w = min(F_e/F_on, 1), K_n scheduled on
    the wall fit; α's normal force K_n ẑ1,n + c F_e + (1 − c) F_ref, no robust term along the normal."""
    X_r, dX_r, F_d, q, x2h, x3h, F_e = _inputs(params, F_e_n)
    rd = robot_dict(params.robot)
    dXh = jac(rd, q) @ x2h
    s = _with(
        _contact_state(params),
        X_prev=fk(rd, q) - DT * dXh,  # the finite difference equals Jx̂2: no velocity correction
        F_prev=np.array(F_prev),
        push_stats=np.array([push[0], push[1], 0.0, 0.0, 0.0]),  # cov(δF, δP) = push[0], var δP = push[1]
    )
    h = _hand_normal(params, s, X_r, dX_r, F_d, q, x2h, x3h, F_e)
    new, u, out = _step(params, s, X_r, dX_r, F_d, q, x2h, x3h, F_e)
    assert float(out["contact"][0]) == 1.0  # held: lost only after t_lost below F_off
    np.testing.assert_allclose(float(out["z1"][0]), h["z1"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(float(np.asarray(new.law.f_int)[0]), h["I"], rtol=1e-12)
    assert float(out["u_c1"][0]) == 0.0
    P = np_tree(params)
    J = jac(rd, q)
    F_task = np.array(
        [
            h["K_n"] * h["z1"] + float(out["nn1"][0]) + h["fed"],
            P["K_c1"][1] * float(out["z1"][1]) + float(out["nn1"][1]) + F_e[1] + float(out["u_c1"][1]),
        ]
    )
    np.testing.assert_allclose(np.asarray(out["alpha"]), J.T @ F_task / P["K_T"], rtol=1e-9)


def test_the_integral_is_bumpless_under_the_schedule(params):
    """I is held in newtons: a new wall estimate changes K_n, not the force the integral holds."""
    X_r, dX_r, F_d, q, x2h, x3h, F_e = _inputs(params)
    rd = robot_dict(params.robot)
    dXh = jac(rd, q) @ x2h
    outs = []
    for K in (500.0, 50000.0):
        s = _with(_contact_state(params, K=K, I=4.0), X_prev=fk(rd, q) - DT * dXh, F_prev=np.array([F_e[0], F_e[0]]))
        outs.append(_hand_normal(params, s, X_r, dX_r, F_d, q, x2h, x3h, F_e))
        new, _, _ = _step(params, s, X_r, dX_r, F_d, q, x2h, x3h, F_e)
        assert float(np.asarray(new.law.f_int)[0]) == pytest.approx(outs[-1]["I"], rel=1e-12)
    assert outs[0]["K_n"] < 0.2 * outs[1]["K_n"]
    assert abs(outs[0]["I"] - outs[1]["I"]) < 0.01  # the same held force, up to one sample's increment


def test_the_force_mean_has_no_gain_at_nyquist_and_restarts_at_an_entry(params):
    """D28f: (F_k + 2 F_(k-1) + F_(k-2))/4 of a sample-to-sample alternation is its mean; at an entry (and the first
    sample) the history restarts at the entry's force, so that e_f = F_ref - F̄ starts at 0 as the offset makes it."""
    s = _with(_contact_state(params), F_prev=np.array([40.0, 60.0]))
    mean, hist = params.law.force_mean(s, s.law, np.array([60.0, 0.0]), np.zeros(2))
    assert float(mean) == pytest.approx(50.0) and np.asarray(hist).tolist() == [60.0, 40.0]
    mean, hist = params.law.force_mean(s, s.law, np.array([173.0, 0.0]), np.array([1.0, 0.0]))
    assert float(mean) == pytest.approx(173.0) and np.asarray(hist).tolist() == [173.0, 173.0]
    for taps, want in ((1, 60.0), (2, 50.0)):
        m, _ = params.law.replace(force_taps=np.asarray(float(taps))).force_mean(s, s.law, np.array([60.0, 0.0]), np.zeros(2))
        assert float(m) == pytest.approx(want)


@pytest.mark.parametrize("d", [0.0, 0.5, 0.9])
def test_the_push_feedthrough_estimate(params, d):
    """D28g: ĝ = cov(δF_k, δP_(k-1)) / var(δP) recovers d where the force follows the push within a sample
    (F_k = d P_(k-1) + a spring's slow force), and a common ramp of force and push (an entry's) reads as 0."""
    rng = np.random.default_rng(3)
    s = _with(_contact_state(params), push_stats=np.zeros(5), F_prev=np.array([50.0, 50.0]), s_prev=np.array([50.0, 0.0]))
    F_prev, P_prev = 50.0, 50.0
    for k in range(2000):
        P = 50.0 + 0.01 * k + rng.standard_normal()  # the push: a ramp and a sample-to-sample spread
        F = d * P_prev + (1 - d) * (50.0 + 0.01 * k)  # the force one sample later
        s = _with(
            s,
            push_stats=params.law.push_stats(s, s.law, np.array([F, 0.0]), np.array([True, False]), np.zeros(2), DT),
            F_prev=np.array([F, F_prev]),
            s_prev=np.array([P, 0.0]),
        )
        F_prev, P_prev = F, P
    assert float(params.law.push_feedthrough(s.law)) == pytest.approx(d, abs=0.05)


def test_the_stiffness_law_is_the_05_scheme():
    """With the 0.5 release's law the normal channel is Eq. (44) with D25's Λ scaling: K_c1 on the normal and the
    robust term along it (the robust law has none there, test_the_normal_channel_in_contact)."""
    old = anic.build(anic.resolve("case1", {"controller.force_law": "stiffness"})).controller
    X_r, dX_r, F_d, q, x2h, x3h, F_e = _inputs(old)
    s = old.init(2).replace(contact=np.array([1.0, 0.0]), started=np.array(1.0))
    _, _, out = _step(old, s, X_r, dX_r, F_d, q, x2h, x3h, F_e)
    assert float(out["contact"][0]) == 1.0 and float(out["u_c1"][0]) != 0.0


# --------------------------------------------------------------------------- D29: the measured mode rule

# (mode before, F_n, x_r, ẋ_r, x, low_time before) -> (mode after, entered, lost_exit); F_on = 5, F_off = 1, t_lost = 0.1
RULES = [
    (0, 6.0, 1.29, 0.1, 1.31, 0.0, 1, 1, 0),  # touched with the reference still outside: enter (D13 would not)
    (0, 6.0, 1.35, -0.1, 1.31, 0.0, 1, 1, 0),  # moving out but ahead of the arm: enter
    (0, 6.0, 1.30, -0.1, 1.31, 0.0, 0, 0, 0),  # the reference withdraws behind the arm: no re-entry
    (0, 4.0, 1.35, 0.1, 1.31, 0.0, 0, 0, 0),  # below F_on: stay free
    (1, 3.0, 1.35, 0.1, 1.31, 0.0, 1, 0, 0),  # between F_off and F_on: stay (hysteresis)
    (1, 0.5, 1.35, 0.1, 1.31, 0.05, 1, 0, 0),  # below F_off for 51 ms: stay
    (1, 0.5, 1.35, 0.1, 1.31, 0.0995, 0, 0, 1),  # 100.5 ms below F_off: lost
    (1, 40.0, 1.30, -0.1, 1.31, 0.0, 0, 0, 0),  # the reference withdraws: leave (not a loss)
    (1, 40.0, 1.30, 0.1, 1.31, 0.0, 1, 0, 0),  # behind the arm but moving in: stay
]


@pytest.mark.parametrize("before, F, x_r, v_r, x, low, after, entered, lost", RULES)
def test_the_measured_mode_rule(before, F, x_r, v_r, x, low, after, entered, lost):
    mode, ent, lo, low2 = contact_mode.update_mode_measured(
        np.array([float(before), 0.0]),
        np.array([F, 0.0]),
        np.array([x_r, 0.5]),
        np.array([x, 0.5]),
        np.array([v_r, 0.2]),
        np.array(low),
        5.0,
        1.0,
        0.1,
        DT,
    )
    assert np.asarray(mode).tolist() == [after, 0.0]
    assert np.asarray(ent).tolist() == [entered, 0.0] and np.asarray(lo).tolist() == [lost, 0.0]
    assert float(low2) == (pytest.approx(low + DT) if F < 1.0 else 0.0)


@pytest.mark.parametrize("margin, x_arm, after", [(0.0, 1.3600, 1.0), (0.0025, 1.3600, 0.0), (0.0025, 1.3560, 1.0)])
def test_a_withdrawing_reference_re_enters_only_deeper_than_the_margin(margin, x_arm, after):
    """D29 since 0.13: the reference withdraws at 6.5 mm/s (the Panda leaving its table), 1 mm deeper than the arm,
    the wall still pushing 19 N: without a margin that 1 mm re-enters (the mode chattered every 90 ms); with
    h = F_on / K_e,nom = 2.5 mm it does not, and a reference 5 mm deeper than the arm does."""
    mode, _, _, _ = contact_mode.update_mode_measured(
        np.array([0.0, 0.0]),
        np.array([19.0, 0.0]),
        np.array([1.3610, 0.5]),
        np.array([x_arm, 0.5]),
        np.array([-0.0065, 0.2]),
        np.array(0.0),
        5.0,
        1.0,
        0.1,
        DT,
        0.02,
        margin,
    )
    assert float(np.asarray(mode)[0]) == after


@pytest.mark.parametrize("lead_s, after", [(0.0, 1.0), (0.02, 0.0)])
def test_a_withdrawing_reference_level_with_the_arm_does_not_re_enter(lead_s, after):
    """D29 with the lead of 0.13: the reference withdraws at 0.33 m/s, 1 mm deeper than the arm (an arm that
    tracks it exactly, the position integral of D31, on a soft wall still pushing 12 N): without a lead the
    sign of that 1 mm decides and the mode chattered (entry and exit 15 ms apart, 221 V on a 200 N/m wall); with
    the lead τ_w = 20 ms (``controller.withdraw_lead``, 6.6 mm of travel) the reference counts as withdrawing and
    the arm stays free."""
    mode, _, _, _ = contact_mode.update_mode_measured(
        np.array([0.0, 0.0]),
        np.array([12.0, 0.0]),
        np.array([1.3610, 0.5]),
        np.array([1.3600, 0.5]),
        np.array([-0.33, 0.2]),
        np.array(0.0),
        5.0,
        1.0,
        0.1,
        DT,
        lead_s,
    )
    assert float(np.asarray(mode)[0]) == after
    assert float(anic.build(anic.resolve("case1")).controller.law.withdraw_lead) == 0.02  # the lead the robust law passes


def test_a_loss_caps_the_normal_reference_where_the_arm_is(params):
    """After a lost exit the normal reference is min(x_r, x_cap), the cap moving in at v_search, then dropped."""
    X_r, dX_r, F_d, q, x2h, x3h, _ = _inputs(params)
    X = fk(robot_dict(params.robot), q)
    s = _with(
        params.init(2),
        contact=np.array([1.0, 0.0]),
        started=np.array(1.0),
        low_time=np.array(0.2),
        X_prev=X,
        x_s=np.array(X[0]),
        F_s=np.array(0.0),
    )
    X_far = np.array([X[0] + 0.2, X[1]])  # the reference 20 cm past the arm: the wall ended
    s, _, out = _step(params, s, X_far, dX_r, F_d, q, x2h, x3h, np.zeros(2))
    assert float(out["contact"][0]) == 0.0 and float(s.law.x_cap) == pytest.approx(X[0])
    s, _, out = _step(params, s, X_far, dX_r, F_d, q, x2h, x3h, np.zeros(2))
    assert float(s.law.x_cap) == pytest.approx(X[0] + 0.05 * DT)
    assert abs(float(out["E_star"][0])) < 1e-3  # the position error the loop sees is the capped one, not the 20 cm
    s, _, out = _step(params, s, np.array([X[0] - 0.01, X[1]]), dX_r, F_d, q, x2h, x3h, np.zeros(2))
    assert float(s.law.x_cap) == robust.NO_CAP  # the reference came back behind the cap


def test_the_touch_point_is_where_the_force_last_was_below_F_off(params):
    X_r, dX_r, F_d, q, x2h, x3h, _ = _inputs(params)
    X = fk(robot_dict(params.robot), q)
    s = params.init(2)
    s, _, _ = _step(params, s, X_r, dX_r, F_d, q, x2h, x3h, np.array([0.4, 0.0]))
    assert float(s.law.x_s) == pytest.approx(X[0]) and float(s.law.F_s) == pytest.approx(0.4)
    s2, _, _ = _step(params, _with(s, x_s=np.array(1.0)), X_r, dX_r, F_d, q, x2h, x3h, np.array([30.0, 0.0]))
    assert float(s2.law.x_s) == 1.0  # held while pressing


# --------------------------------------------------------------------------- the contact models of issue 19


@pytest.mark.parametrize(
    "x, xdot, F", [(1.2, 0.5, 0.0), (1.31, 0.0, 1e4 * 0.01**1.5), (1.31, 0.2, 1e4 * 0.01**1.5 * (1 + 0.5 * 0.2)), (1.31, -3.0, 0.0)]
)
def test_hunt_crossley(x, xdot, F):
    """F = K pⁿ + B pⁿ ṗ, clipped at 0 (n = 1.5, K = 1e4 N/m^1.5, B = 0.5 K); told stiffness n F / p."""
    w = HuntCrossley(np.asarray(1.3), np.asarray(1e4), np.asarray(5e3), np.asarray(1.5))
    np.testing.assert_allclose(np.asarray(w.force(np.array([x, 0.7]), np.array([xdot, 0.0]))), [F, 0.0], rtol=1e-12, atol=1e-12)
    p50 = (50.0 / 1e4) ** (1 / 1.5)
    assert w.static_penetration(50.0) == pytest.approx(p50) and w.stiffness_at(50.0) == pytest.approx(1.5 * 1e4 * p50**0.5)


def test_friction_opposes_the_sliding_velocity_with_mu_times_the_normal_force():
    w = KelvinVoigt(np.asarray(1.3), np.asarray(2000.0), mu=np.asarray(0.3), v_smooth=np.asarray(0.01))
    for vy in (0.5, -0.5, 0.002):
        F = np.asarray(w.force(np.array([1.32, 0.7]), np.array([0.0, vy])))
        assert F[0] == pytest.approx(40.0)
        assert F[1] == pytest.approx(0.3 * 40.0 * np.tanh(vy / 0.01), rel=1e-9)  # on the surface, along the sliding
    assert np.asarray(w.force(np.array([1.32, 0.7]), np.zeros(2)))[1] == 0.0  # no sliding: no friction


def test_a_surface_that_ends_is_the_gradient_of_its_energy():
    """Past t1_min the surface is gone; across its edge the force is the gradient of V = K p²/2 s(t1)."""
    w = Edged(KelvinVoigt(np.asarray(1.3), np.asarray(2000.0)), np.asarray(0.0), np.asarray(0.01))
    assert np.all(np.asarray(w.force(np.array([1.32, -0.02]), np.zeros(2))) == 0.0)
    np.testing.assert_allclose(np.asarray(w.force(np.array([1.32, 0.02]), np.zeros(2))), [40.0, 0.0])
    X = np.array([1.32, 0.004])
    h = 1e-7
    grad = [(float(w.energy(X + h * e)) - float(w.energy(X - h * e))) / (2 * h) for e in np.eye(2)]
    np.testing.assert_allclose(np.asarray(w.force(X, np.zeros(2))), grad, rtol=1e-6)


def test_a_tilted_wall_is_the_inner_wall_turned():
    """Tilted: the force is the inner wall's in its own frame, turned back (F = Rᵀ F_w(R X, R Ẋ)); it presses along
    the actual normal, so the told frame sees a tangential part sin θ F_n; the power is the inner wall's."""
    th = 0.05
    R = np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]])  # the actual normal (cos θ, sin θ) in the told frame
    kv = KelvinVoigt(np.asarray(1.3), np.asarray(2000.0), B_e=np.asarray(50.0))
    w = Tilted(kv, R)
    X, dX = np.array([1.32, 0.4]), np.array([0.03, -0.2])
    Xw = R @ X
    F = np.asarray(w.force(X, dX))
    Fn = 2000.0 * (Xw[0] - 1.3) + 50.0 * (R @ dX)[0]
    np.testing.assert_allclose(F, Fn * R[0], rtol=1e-12)  # along the actual normal, seen in the told frame
    assert F[1] == pytest.approx(np.sin(th) * Fn, rel=1e-12) and float(w.penetration(X)) == pytest.approx(Xw[0] - 1.3)
    assert float(F @ dX) == pytest.approx(float(np.asarray(kv.force(Xw, R @ dX)) @ (R @ dX)), rel=1e-12)
    assert float(w.energy(X)) == pytest.approx(0.5 * 2000.0 * (Xw[0] - 1.3) ** 2, rel=1e-12)


def test_a_sample_updates_the_push_statistics_from_the_previous_samples(params):
    """D28g through the whole step: δF_k = F_k − F_(k−1) with the force measured one sample *before* (not the
    history this sample writes), δP_(k−1) = P_(k−1) − P_(k−2), both from the state the sample starts in."""
    X_r, dX_r, F_d, q, x2h, x3h, F_e = _inputs(params, 47.0)
    s = _with(_contact_state(params), F_prev=np.array([40.0, 30.0]), s_prev=np.array([52.0, 0.0]))
    s = _with(s, push_stats=np.array([0.1, 0.2, 49.0, 0.3, 0.4]))
    new, _, _ = _step(params, s, X_r, dX_r, F_d, q, x2h, x3h, F_e)
    a = DT / float(params.law.tau_stiffness)
    dF, dP = 47.0 - 40.0, 52.0 - 49.0
    old = np.array([0.1, 0.2, 49.0, 0.3, 0.4])
    want = old + a * (np.array([dF * dP, dP * dP, 52.0, dF, dP]) - old)
    want[2] = 52.0
    np.testing.assert_allclose(np.asarray(new.law.push_stats), want, rtol=1e-12)
    assert np.asarray(new.law.F_prev).tolist() == [47.0, 40.0]
    # and the sample's F_d and X are kept for the next one's force-rate feed-forward and finite difference
    assert float(new.law.F_d_prev) == F_d[0] and np.allclose(np.asarray(new.law.X_prev), fk(robot_dict(params.robot), q), rtol=0, atol=0)


def test_the_force_reference_ramps_with_the_laws_own_time_constant(params):
    """After an entry the offset F_ref − F_d = (F_e − F_d)|entry decays with the robust law's tau_force_ramp (0.1 s),
    not the ANIC's tau_force (0.05 s, the other laws')."""
    assert float(params.law.tau_force_ramp) == 0.1 and float(params.tau_force) == 0.05
    X_r, dX_r, F_d, q, x2h, x3h, _ = _inputs(params)
    s = _with(params.init(2), started=np.array(1.0))
    new, _, out = _step(params, s, X_r, dX_r, F_d, q, x2h, x3h, np.array([12.0, 0.0]))
    assert float(out["contact"][0]) == 1.0 and float(out["F_ref"][0]) == pytest.approx(12.0)
    assert float(new.f_offset[0]) == pytest.approx((12.0 - 50.0) * np.exp(-DT / 0.1), rel=1e-12)
