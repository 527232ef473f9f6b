"""ANIC, one control sample (Eqs. 41-71, corrections D4, D5, D7, D8, D13-D15, D24, D25), at fixed states.

Every quantity of ``controller.step`` is compared with a NumPy evaluation of the equations
(tests/unit/_hand.py for the arm): E*, ẑ1, α, φ_α, ẑ2, the coupling term, u, the robust terms,
the W1 / W2 updates, the force reference at contact entry and its decay, the wall-stiffness
estimate, the scaled contact gain and the force integral (D25), and each printed
variant a ``fixes.*`` flag selects. No simulation: these run in milliseconds."""

from __future__ import annotations

import numpy as np
import pytest
from _hand import boundary_layer, fk, jac, np_tree, rbf, robot_dict

import anic
from anic.control import controller as ctrl
from anic.control.blocks import ControlInputs
from anic.control.laws import PrintedLaw
from anic.control.laws.stiffness import StiffnessState

DT = 1e-3


@pytest.fixture(scope="module")
def params():
    """Case 1's controller with the 0.5 release's contact law (D25, ``controller.force_law = "stiffness"``):
    the hand model below writes those equations, and with ``stiffness=False`` the printed law's; the robust
    law (D28, D29) that replaces them by default is tested in test_force_loop.py. D31's weight share is set to
    0.6 (Case 1's start pose has 0: its wall is beside the arm) so that the held feed-forward is exercised."""
    return anic.build(anic.resolve("case1", {"controller.force_law": "stiffness"})).controller.replace(weight_share=np.array(0.6))


def _step(p, s, X_r, dX_r, F_d, q, x2h, x3h, F_e):
    """``controller.step`` on the inputs as the engine hands them over (:class:`ControlInputs`)."""
    return ctrl.step(p, s, ControlInputs(X_r=X_r, dX_r=dX_r, F_d=F_d, q=q, dq_hat=x2h, i_hat=x3h, F_e=F_e, dt=DT))


def _printed(p):
    """The same controller with the printed contact law (what fixes.stiffness_adaptation = false selected until 0.9)."""
    return p.replace(law=PrintedLaw())


def _flat(tree):
    """The ANIC's state as one dict: its own fields and its contact law's."""
    d = np_tree(tree)
    law = d.pop("law", {})
    return {**d, **(law if isinstance(law, dict) else {})}


def _state(p, rng, contact=(0.0, 0.0), started=1.0, K_hat=5000.0):
    """A state mid-run: weights, a force offset, a derivative estimate, fades, a stiffness estimate
    K̂_e = K_hat (running means of a 10 mm press), 0.04 N s of force integral, and the previous
    position 12 µm off the contact pose of :func:`_contact_inputs` with a 5 mm/s velocity correction."""
    W1 = 0.8 * rng.standard_normal((20, 2))
    W2 = 0.8 * rng.standard_normal((20, 2))
    pen2 = np.array([1e-4, 0.0])
    X_prev = fk(robot_dict(p.robot), np.array([0.35, 0.55])) - np.array([1.2e-5, -0.4e-5])
    law = (
        StiffnessState(k_num=K_hat * pen2, k_den=pen2, f_int=np.array([0.04, 0.0]), X_prev=X_prev, v_corr=np.array([0.005, 0.0]))
        if not isinstance(p.law, PrintedLaw)
        else ()
    )
    return ctrl.ControllerState(
        W1=W1,
        W2=W2,
        contact=np.array(contact),
        f_offset=np.array([1.7, 0.0]),
        s_prev=np.array([3.0, -2.0]),
        ds=np.array([2.0, -1.5]),
        started=np.array(started),
        x_offset=np.array([0.004, 0.0]),
        blend=np.array([0.3, 0.0]),
        e_int=np.array([2.0e-4, -1.5e-4]),
        law=law,
    )


def _settled(p, s, inputs, **flags):
    """``s`` with s_prev near this sample's K_c1 ẑ1 + Ŵ1ᵀφ1 + F_e, so that φ_α stays inside the centres'
    range and network 2 is not switched off (its φ2 underflows for |φ_α| of hundreds)."""
    P = np_tree(p)
    _, _, o = hand_step(p, s, *inputs, **flags)
    s_val = P["K_c1"] * o["z1"] + o["nn1"] + inputs[6]
    return s.replace(s_prev=s_val - np.array([0.002, -0.001]))


def hand_step(
    p,
    s,
    X_r,
    dX_r,
    F_d,
    q,
    x2h,
    x3h,
    F_e,
    *,
    coupling_term=True,
    w2_sign=True,
    boundary=True,
    ref_velocity_contact=True,
    force_ramp=True,
    bumpless=True,
    stiffness=True,
    learn=True,
    robust=True,
):
    """The ANIC sample written from the paper's equations (with our corrections where flagged)."""
    P, S = {**np_tree(p), **np_tree(p.law)}, _flat(s)
    rd = robot_dict(p.robot)
    X, J = fk(rd, q), jac(rd, q)
    dXh = J @ x2h
    x_e = P["wall"]["x_e"]
    K_nom = P["wall"]["K_e"]
    # D25: K̂_e from the running means of F_e p and p² (prior weight 1e-10 m² on the nominal K_e)
    K_hat = (S["k_num"] + 1e-10 * K_nom) / (S["k_den"] + 1e-10) if stiffness else np.full(2, K_nom)
    scale = np.minimum(K_nom / K_hat, 1.0)
    # contact mode (D13): enter on F_e > 0 with x_r >= x_e, leave when x_r < x_e; y never constrained;
    # D25: leave when the reference withdraws (moves out, behind the arm); enter while it presses ahead of
    # the arm, or while the arm presses harder than F_d and the reference moves in
    was = S["contact"][0] > 0.5
    beyond = X_r[0] >= x_e
    withdraws = stiffness and dX_r[0] < 0 and X_r[0] < X[0]
    enter = beyond and F_e[0] > 0 and (not stiffness or X_r[0] >= X[0] or (F_e[0] > F_d[0] and dX_r[0] >= 0))
    leave = (not beyond) or withdraws
    now = (not leave) if was else enter
    contact = np.array([1.0 if now else 0.0, 0.0])
    entered = now and not was
    offset = (F_e - F_d if entered else S["f_offset"]) if force_ramp else np.zeros(2)
    F_ref = F_d + offset
    E = X_r - X
    left = was and not now
    if bumpless:  # D24: at a switch the left mode's reference velocity, and at an exit the position error, fade out
        blend = np.array([1.0, 0.0]) if (entered or left) else S["blend"]
        e_off = np.array([E[0], 0.0]) if left else S["x_offset"]
    else:
        blend, e_off = np.zeros(2), np.zeros(2)
    E_star = np.where(contact > 0.5, F_ref - F_e, E - e_off)  # Eq. (43)
    # D25: the force integral since the entry, and Λ_x scaled by K_e,nom / K̂_e in contact
    f_int = (np.where(contact > 0.5, S["f_int"] + DT * (F_ref - F_e), 0.0) if not entered else np.zeros(2)) if stiffness else np.zeros(2)
    Lam = np.where(contact > 0.5, P["Lambda_contact"] * scale, P["Lambda_free"])
    dX_ref = np.where(contact > 0.5, blend * dX_r, (1 - blend) * dX_r) if ref_velocity_contact else dX_r
    # D25: along x in contact (and in contact before), Jx̂2 corrected toward the finite difference of X
    if stiffness and contact[0] > 0.5 and was:
        a = DT / P["tau_velocity"]
        corr = np.array([S["v_corr"][0] + a * ((X[0] - S["X_prev"][0]) / DT - dXh[0] - S["v_corr"][0]), 0.0])
    else:
        corr = np.zeros(2)
    dXc = dXh + (corr if stiffness else 0.0)
    k_I = P["force_integral"] if stiffness else 0.0  # the printed law has no force integral
    z1 = dX_ref - dXc + Lam * (E_star + np.where(contact > 0.5, k_I * f_int, 0.0))  # Eq. (44), D25
    # D31: the position integral along the axes not in contact, grown only in free space (every axis free, no normal
    # force) while |E*| is inside the band
    free = contact < 0.5
    untouched = abs(F_e[0]) < ctrl.INTEGRAL_FREE_FORCE_N
    e_int = np.where(free & free.all() & untouched & (np.abs(E_star) <= P["integral_band"]), S["e_int"] + DT * E_star, S["e_int"])
    v_int = P["position_integral"] * P["Lambda_free"] ** 2 * e_int
    z1 = z1 + np.where(free, v_int, 0.0)
    F_held = np.where(free, 0.0, P["K_c1"] * v_int * P["weight_share"])  # in contact: the force it held, fed forward
    centers1, centers2, width = P["net1"]["centers"], P["net2"]["centers"], P["net1"]["width"]
    phi1 = rbf(np.concatenate([X, dXh, E_star]), centers1, width)
    nn1 = S["W1"].T @ phi1
    if not robust:
        u_c1 = np.zeros(2)
    elif boundary:
        u_c1 = boundary_layer(P["rho_c1"], z1, P["eps1"])
    else:
        u_c1 = P["rho_c1"] * z1 / np.linalg.norm(z1)  # Eq. (55)
    s_val = P["K_c1"] * z1 + nn1 + F_e + F_held
    alpha = J.T @ (s_val + u_c1) / P["K_T"]  # Eq. (50)
    ds = S["ds"] + DT / P["tau_phi"] * ((s_val - S["s_prev"]) / DT - S["ds"]) if S["started"] > 0.5 else np.zeros(2)
    phi_alpha = J.T @ ds / P["K_T"]  # Eq. (62), filtered difference (D15)
    z2 = x3h - alpha
    phi2 = rbf(np.concatenate([q, x2h, X, dXh, E_star, phi_alpha]), centers2, P["net2"]["width"])
    nn2 = S["W2"].T @ phi2
    coupling = P["K_T"] * np.linalg.solve(J, z1) if coupling_term else np.linalg.solve(J.T, z1)  # Eq. (64), D5
    if not robust:
        u_c2 = np.zeros(2)
    elif boundary:
        u_c2 = -boundary_layer(P["rho_c2"], z2, P["eps2"])
    else:
        u_c2 = -P["rho_c2"] * z2 / np.linalg.norm(z2)  # Eq. (70)
    u = coupling - P["K_c2"] * z2 + nn2 + u_c2  # Eq. (64)
    if learn:
        dW1 = P["k_W1"] * (np.outer(phi1, z1) - P["delta_W1"] * S["W1"])  # Eq. (56)
        if w2_sign:  # D4
            dW2 = -P["k_W2"] * (np.outer(phi2, z2) + P["delta_W2"] * S["W2"])
        else:  # Eq. (71) as printed
            dW2 = P["k_W2"] * (np.outer(phi2, z2) - P["delta_W2"] * S["W2"])
    else:
        dW1, dW2 = np.zeros_like(S["W1"]), np.zeros_like(S["W2"])
    # D25: the running means move only while the tip presses the wall (F_e > 0, p > 0)
    pen = np.array([X[0] - x_e, 0.0])
    pressing = (F_e > 0) & (pen > 0)
    if stiffness:
        a = DT / P["tau_stiffness"]
        k_num = np.where(pressing, S["k_num"] + a * (F_e * pen - S["k_num"]), S["k_num"])
        k_den = np.where(pressing, S["k_den"] + a * (pen**2 - S["k_den"]), S["k_den"])
    new = dict(
        W1=S["W1"] + DT * dW1,
        W2=S["W2"] + DT * dW2,
        contact=contact,
        f_offset=offset * np.exp(-DT / P["tau_force"]),
        s_prev=s_val,
        ds=ds,
        started=1.0,
        x_offset=e_off * np.exp(-DT / P["tau_switch"]),
        blend=blend * np.exp(-DT / P["tau_switch"]),
        e_int=e_int,
    )
    if stiffness:  # the printed law keeps no state
        new.update(k_num=k_num, k_den=k_den, f_int=f_int, X_prev=X, v_corr=corr)
    out = dict(
        z1=z1,
        z2=z2,
        alpha=alpha,
        contact=contact,
        F_ref=F_ref,
        E_star=E_star,
        nn1=nn1,
        nn2=nn2,
        phi_alpha=phi_alpha,
        u_c1=u_c1,
        u_c2=u_c2,
        K_hat=K_hat,
    )
    return new, u, out


def _check(p, s, inputs, **flags):
    new, u, out = _step(p, s, *inputs)
    h_new, h_u, h_out = hand_step(p, s, *inputs, **flags)
    np.testing.assert_allclose(np.asarray(u), h_u, rtol=1e-9, atol=1e-9)
    for k, v in h_out.items():
        np.testing.assert_allclose(np.asarray(out[k]), v, rtol=1e-9, atol=1e-12, err_msg=k)
    got = _flat(new)
    assert set(got) == set(h_new)  # nothing in the state the equations do not have
    for k, v in h_new.items():
        np.testing.assert_allclose(got[k], v, rtol=1e-9, atol=1e-12, err_msg=k)
    return h_out


def _free_inputs(p, scale=1.0):
    rd = robot_dict(p.robot)
    q = np.array([1.2, 0.9])
    X_r = fk(rd, q) + scale * np.array([0.004, -0.003])
    return (X_r, scale * np.array([0.05, 0.1]), np.array([50.0, 0.0]), q, scale * np.array([0.3, -0.2]), np.array([1.5, -0.7]), np.zeros(2))


def _contact_inputs(p, F_e_x=47.0):
    """The reference beyond the wall and 2 mm ahead of the tip, which presses it."""
    rd = robot_dict(p.robot)
    x_e = float(np.asarray(p.wall.x_e))
    q = np.array([0.35, 0.55])
    X = fk(rd, q)
    assert X[0] > x_e
    X_r = np.array([X[0] + 0.002, X[1] + 0.003])
    return (X_r, np.array([0.2, -0.15]), np.array([50.0, 0.0]), q, np.array([0.04, -0.03]), np.array([2.5, -1.2]), np.array([F_e_x, 0.0]))


def test_free_space_sample_outside_the_boundary_layer(params):
    s = _state(params, np.random.default_rng(1))
    s = _settled(params, s, _free_inputs(params))
    out = _check(params, s, _free_inputs(params))
    assert np.linalg.norm(out["z1"]) > float(params.eps1) and np.linalg.norm(out["z2"]) > float(params.eps2)
    assert np.all(np.abs(out["nn1"]) > 1e-3) and np.all(np.abs(out["nn2"]) > 1e-3)  # the networks contribute
    assert np.all(np.abs(out["phi_alpha"]) > 1e-3)


def test_free_space_sample_inside_the_boundary_layer(params):
    s = _state(params, np.random.default_rng(2))
    s = s.replace(s_prev=np.zeros(2), ds=np.zeros(2))
    inputs = list(_free_inputs(params, scale=0.05))
    # pick x̂3 near α so that ||ẑ2|| < ε2: α from the hand model, then offset by 0.3 A
    _, _, o = hand_step(params, s, *inputs)
    inputs[5] = inputs[5] - o["z2"] + np.array([0.3, -0.2])
    out = _check(params, s, tuple(inputs))
    assert np.linalg.norm(out["z1"]) < float(params.eps1) and np.linalg.norm(out["z2"]) < float(params.eps2)


def test_first_sample_has_no_derivative_estimate(params):
    s = _state(params, np.random.default_rng(3), started=0.0)
    out = _check(params, s, _free_inputs(params))
    assert np.all(out["phi_alpha"] == 0.0)


def test_sample_in_contact_uses_the_force_error_and_drops_the_reference_velocity(params):
    s = _state(params, np.random.default_rng(4), contact=(1.0, 0.0))
    inputs = _contact_inputs(params)
    out = _check(params, s, inputs)
    F_ref = inputs[2] + np.asarray(s.f_offset)
    assert out["E_star"][0] == pytest.approx(F_ref[0] - inputs[6][0])
    assert out["contact"][0] == 1.0 and out["contact"][1] == 0.0


def test_contact_entry_starts_the_force_reference_at_the_measured_force(params):
    s = _state(params, np.random.default_rng(5)).replace(f_offset=np.zeros(2))
    inputs = _contact_inputs(params, F_e_x=12.0)
    out = _check(params, s, inputs)
    assert out["contact"][0] == 1.0
    assert out["F_ref"][0] == pytest.approx(12.0) and out["E_star"][0] == pytest.approx(0.0)


def test_force_reference_decays_to_the_desired_force_with_tau_force(params):
    """F_ref = F_d + (F_e - F_d)|entry exp(-(t - t_entry)/τ_F), τ_F = 0.05 s (D7; without D25, whose
    estimate would learn this test's inconsistent 10 N at 0.26 m as a soft wall)."""
    params = _printed(params)
    s = _state(params, np.random.default_rng(6)).replace(f_offset=np.zeros(2))
    inputs = _contact_inputs(params, F_e_x=10.0)
    s, _, out = _step(params, s, *inputs)
    assert float(out["F_ref"][0]) == pytest.approx(10.0)
    tau = 0.05
    assert float(params.tau_force) == tau
    for k in range(1, 101):
        s, _, out = _step(params, s, *inputs)
        if k in (1, 50, 100):
            assert float(out["F_ref"][0]) == pytest.approx(50.0 - 40.0 * np.exp(-k * DT / tau), rel=1e-12)
    assert float(out["F_ref"][0]) == pytest.approx(50.0 - 40.0 * np.exp(-2.0), rel=1e-12)  # 100 samples = 2 τ


def test_leaving_the_wall_returns_to_position_tracking(params):
    s = _state(params, np.random.default_rng(7), contact=(1.0, 0.0))
    X_r, dX_r, F_d, q, x2h, x3h, F_e = _contact_inputs(params)
    X_r = X_r.copy()
    X_r[0] = float(np.asarray(params.wall.x_e)) - 0.01
    out = _check(params, s, (X_r, dX_r, F_d, q, x2h, x3h, F_e))
    assert out["contact"][0] == 0.0


@pytest.mark.parametrize(
    "flag, hand_flag",
    [
        ("coupling_term", "coupling_term"),  # D5: J^-T ẑ1 as printed
        ("w2_sign", "w2_sign"),  # D4: + k_W2 [φ2 ẑ2^T - δ2 Ŵ2] as printed
        ("boundary_layer", "boundary"),  # D8: pure ρ z/||z||
        ("ref_velocity_contact", "ref_velocity_contact"),  # D14: Ẋ_r kept in contact
        ("force_ramp", "force_ramp"),  # D7: E*_x jumps to F_d - F_e
        ("bumpless_switch", "bumpless"),  # D24: the reference velocity and the exit error jump
        ("law", "stiffness"),  # the printed contact law: Λ_x fixed, no force integral, the mode rule of D13
        ("learn", "learn"),  # networks frozen (ablation)
        ("robust", "robust"),  # no u_c1, u_c2 (ablation)
    ],
)
def test_each_printed_or_ablated_variant(params, flag, hand_flag):
    p = _printed(params) if flag == "law" else params.replace(**{flag: False})
    for j, (contact, inputs) in enumerate(
        (((0.0, 0.0), _free_inputs(params)), ((1.0, 0.0), _contact_inputs(params)), ((0.0, 0.0), _contact_inputs(params, F_e_x=12.0)))
    ):
        s = _settled(p, _state(p, np.random.default_rng(8), contact=contact), inputs, **{hand_flag: False})
        out = _check(p, s, inputs, **{hand_flag: False})
        assert j > 0 or flag == "learn" or np.all(np.abs(out["nn2"]) > 1e-3)  # network 2 is not switched off


def test_pure_sign_robust_term_is_zero_at_zero():
    assert np.all(np.asarray(ctrl.robust_term(20.0, np.zeros(2), 0.05, False)) == 0.0)
    np.testing.assert_allclose(np.asarray(ctrl.robust_term(20.0, np.array([3.0, -4.0]), 0.05, False)), [12.0, -16.0])
    np.testing.assert_allclose(np.asarray(ctrl.robust_term(20.0, np.array([0.003, -0.004]), 0.05, True)), [1.2, -1.6])


def test_switches_fade_the_reference_velocity_and_the_exit_error(params):
    """D24: after an entry Ẋ_ref,x = e^{-t/τ_s} ẋ_r; after an exit Ẋ_ref,x = (1 - e^{-t/τ_s}) ẋ_r and
    E*_x = e_x - e_x|exit e^{-t/τ_s}, so ẑ1 does not jump; τ_s = 0.02 s (docs/parameters.md)."""
    assert float(params.tau_switch) == 0.02
    s = _state(params, np.random.default_rng(9)).replace(blend=np.zeros(2), x_offset=np.zeros(2), e_int=np.zeros(2))
    X_r, dX_r, F_d, q, x2h, x3h, _ = _contact_inputs(params)
    s, _, out = _step(params, s, X_r, dX_r, F_d, q, x2h, x3h, np.array([12.0, 0.0]))  # entry
    assert float(out["contact"][0]) == 1.0 and float(s.blend[0]) == pytest.approx(np.exp(-DT / 0.02))
    for _ in range(1, 11):
        s, _, out = _step(params, s, X_r, dX_r, F_d, q, x2h, x3h, np.array([12.0, 0.0]))
    assert float(s.blend[0]) == pytest.approx(np.exp(-11 * DT / 0.02), rel=1e-12)
    X_out = np.array([float(np.asarray(params.wall.x_e)) - 0.01, X_r[1]])  # the reference leaves the wall: exit
    e_exit = X_out[0] - fk(robot_dict(params.robot), q)[0]
    s, _, out = _step(params, s, X_out, dX_r, F_d, q, x2h, x3h, np.array([12.0, 0.0]))
    assert float(out["contact"][0]) == 0.0 and float(out["E_star"][0]) == pytest.approx(0.0, abs=1e-15)
    assert float(s.x_offset[0]) == pytest.approx(e_exit * np.exp(-DT / 0.02), rel=1e-12)
    dXh = jac(robot_dict(params.robot), q) @ x2h
    assert float(out["z1"][0]) == pytest.approx(-dXh[0], rel=1e-12)  # neither ẋ_r nor the exit error at once
    s, _, out = _step(params, s, X_out, dX_r, F_d, q, x2h, x3h, np.array([12.0, 0.0]))
    b = np.exp(-DT / 0.02)
    assert float(out["E_star"][0]) == pytest.approx(e_exit * (1 - b), rel=1e-9)
    # D31: one sample of ∫E* (held in contact: 0 before), grown only inside the band (here |E*| = 13 mm: outside)
    E_x = e_exit * (1 - b)
    integral = float(params.position_integral) * 100.0 * DT * E_x if abs(E_x) <= float(params.integral_band) else 0.0
    assert float(out["z1"][0]) == pytest.approx((1 - b) * dX_r[0] - dXh[0] + 10.0 * e_exit * (1 - b) + integral, rel=1e-9)


def test_init_is_zero_weights_free_mode(params):
    s = ctrl.init(params, 2)
    assert np.asarray(s.W1).shape == (20, 2) and np.asarray(s.W2).shape == (20, 2)
    flat = _flat(s)
    assert set(flat) == {
        "W1",
        "W2",
        "contact",
        "f_offset",
        "s_prev",
        "ds",
        "started",
        "x_offset",
        "blend",
        "e_int",
        "k_num",
        "k_den",
        "f_int",
        "X_prev",
        "v_corr",
    }
    for leaf in flat.values():
        assert np.all(np.asarray(leaf) == 0.0)
    s2 = params.init(2)
    assert np.asarray(s2.W1).shape == (20, 2)
    assert set(params.weights(s2)) == {"W1", "W2"}  # what the engine records


def test_the_block_interface_reports_what_the_engine_records(params):
    """``ANIC.step(state, ControlInputs)``, what the engine calls, returns the core outputs and every SIGNAL."""
    s = _state(params, np.random.default_rng(4))
    X_r, dX_r, F_d, q, x2h, x3h, F_e = _free_inputs(params)
    got = params.step(s, ControlInputs(X_r=X_r, dX_r=dX_r, F_d=F_d, q=q, dq_hat=x2h, i_hat=x3h, F_e=F_e, dt=DT))
    want = _step(params, s, X_r, dX_r, F_d, q, x2h, x3h, F_e)
    np.testing.assert_array_equal(np.asarray(got[1]), np.asarray(want[1]))
    assert set(params.signals()) <= set(got[2]) and {"contact", "F_ref"} <= set(got[2])


def test_one_default_per_parameter():
    """A gain's default lives in its scenario key only (issue 28): the ANIC's and the contact laws' fields have
    none but the build ablations (learning, robust terms), and each law's field is its key's last segment."""
    import dataclasses

    from anic.control.laws import RobustLaw, StiffnessLaw
    from anic.scenario.schema import SCHEMA

    defaulted = {f.name for f in dataclasses.fields(ctrl.ANIC) if f.default is not dataclasses.MISSING}
    assert defaulted == {"learn", "robust"}
    for law in (RobustLaw, StiffnessLaw):
        names = [f.name for f in dataclasses.fields(law)]
        assert all(f.default is dataclasses.MISSING for f in dataclasses.fields(law)), law
        assert all(f"controller.{n}" in SCHEMA for n in names), law


def test_robust_terms_have_finite_gradients_at_zero():
    """The engine is differentiated (tuning): the pure-sign term's z = 0 branch must not put a NaN
    into the gradient (0/0 in the unselected branch of a where would)."""
    import jax

    for bl in (False, True):
        g = jax.jacobian(lambda z: ctrl.robust_term(20.0, z, 0.05, bl))(np.zeros(2))
        assert np.all(np.isfinite(np.asarray(g))), bl


def _press(p, K, F_e_x=None):
    """Contact inputs with a force consistent with a wall of stiffness K [N/m] at the tip's penetration."""
    X_r, dX_r, F_d, q, x2h, x3h, _ = _contact_inputs(p)
    pen = fk(robot_dict(p.robot), q)[0] - float(np.asarray(p.wall.x_e))
    return (X_r, dX_r, F_d, q, x2h, x3h, np.array([K * pen if F_e_x is None else F_e_x, 0.0])), pen


def test_stiffness_estimate_learns_the_pressed_wall_and_holds_it_off_the_wall(params):
    """D25: K̂_e starts at controller.K_e_nominal, becomes F_e/p of the wall pressed (running means with
    τ_K = 50 ms) and is held while the tip is off the wall."""
    assert float(params.law.tau_stiffness) == 0.05 and float(params.wall.K_e) == 2000.0
    s = params.init(2)
    inputs, pen = _press(params, 800.0)
    _, _, out = _step(params, s, *inputs)
    assert float(out["K_hat"][0]) == pytest.approx(2000.0)
    for _ in range(400):  # 8 τ_K
        s, _, out = _step(params, s, *inputs)
    assert float(out["K_hat"][0]) == pytest.approx(800.0, rel=1e-6)
    assert float(params.law.estimate(params, s.law)[0]) == pytest.approx(800.0, rel=1e-6)
    X_r, dX_r, F_d, q, x2h, x3h, F_e = _free_inputs(params)
    s2, _, _ = _step(params, s, X_r, dX_r, F_d, q, x2h, x3h, F_e)  # off the wall: no force
    assert float(s2.law.k_num[0]) == float(s.law.k_num[0]) and float(s2.law.k_den[0]) == float(s.law.k_den[0])


def test_stiffness_estimate_learns_only_while_pressing(params):
    """The running means move only while F_e > 0 and p > 0: a small positive force past the wall
    counts; no force past the wall, a force with the tip off the wall (p < 0, or p = 0 exactly) do
    not."""
    X_r, dX_r, F_d, q, x2h, x3h, _ = _contact_inputs(params)
    x = float(fk(robot_dict(params.robot), q)[0])
    s = _state(params, np.random.default_rng(17))  # running means of an earlier press

    def moved(p, F):
        s2, _, _ = _step(p, s, X_r, dX_r, F_d, q, x2h, x3h, np.array([F, 0.0]))
        return float(s2.law.k_den[0]) != float(s.law.k_den[0]) or float(s2.law.k_num[0]) != float(s.law.k_num[0])

    at_face = params.replace(wall=params.wall.replace(x_e=np.asarray(x)))  # p = 0 exactly
    beyond = params.replace(wall=params.wall.replace(x_e=np.asarray(x + 0.01)))  # p < 0
    assert moved(params, 0.5) and not moved(params, 0.0)
    assert not moved(at_face, 5.0) and not moved(beyond, 5.0)


@pytest.mark.parametrize("K_hat", [200.0, 2000.0, 100000.0])
def test_contact_gain_scales_with_the_estimated_stiffness(params, K_hat):
    """D25: in contact ẑ1,x = b ẋ_r - ẋ̂ + Λ_x min(1, K_e,nom / K̂_e) (e_f + k_I ∫e_f): on a stiffer
    wall the force loop's rate Λ_x K_e stays Λ_x K_e,nom = 200 1/s; on a softer one Λ_x is kept."""
    s = _state(params, np.random.default_rng(11), contact=(1.0, 0.0), K_hat=K_hat)
    inputs = _contact_inputs(params)
    out = _check(params, s, inputs)
    dXh = jac(robot_dict(params.robot), inputs[3]) @ inputs[4]
    e_f = float(out["E_star"][0])
    f_int = float(s.law.f_int[0]) + DT * e_f
    K_est = float(out["K_hat"][0])
    assert K_est == pytest.approx(K_hat, rel=1e-4)  # the prior's weight is 1e-10 m² against p² = 1e-4 m²
    X = fk(robot_dict(params.robot), inputs[3])
    corr = 0.005 + (DT / 0.005) * ((X[0] - float(s.law.X_prev[0])) / DT - dXh[0] - 0.005)  # τ_v = 5 ms
    expect = float(s.blend[0]) * inputs[1][0] - (dXh[0] + corr) + 0.1 * min(2000.0 / K_est, 1.0) * (e_f + 20.0 * f_int)
    assert float(out["z1"][0]) == pytest.approx(expect, rel=1e-9)


def test_the_mode_follows_the_arm(params):
    """D25: contact is left when the reference, moving back out, is behind the arm (x_e < x_r < x),
    not only when it is in free space; it is entered while the reference presses ahead of the arm, or
    while the arm, ahead of it, presses harder than F_d and the reference moves in. Without D25 (D13)
    the exit waits for x_r < x_e and the entry needs only F_e > 0 beyond the wall."""
    X_r, dX_r, F_d, q, x2h, x3h, F_e = _contact_inputs(params)
    X = fk(robot_dict(params.robot), q)
    behind = np.array([X[0] - 0.003, X_r[1]])
    assert behind[0] > float(np.asarray(params.wall.x_e))
    out_v, in_v = np.array([-0.2, 0.1]), np.array([0.2, 0.1])
    rng = np.random.default_rng(12)
    for p, d25 in ((params, True), (_printed(params), False)):
        flag = {} if d25 else {"stiffness": False}

        def mode(contact, X_r, dX_r, F_e=F_e, p=p, flag=flag):
            return _check(p, _state(p, rng, contact=contact), (X_r, dX_r, F_d, q, x2h, x3h, F_e), **flag)["contact"][0]

        assert mode((1.0, 0.0), behind, out_v) == (0.0 if d25 else 1.0)  # withdraws: leaves
        assert mode((1.0, 0.0), behind, in_v) == 1.0
        assert mode((0.0, 0.0), X_r, out_v) == 1.0  # ahead of the arm: enters
        assert mode((0.0, 0.0), behind, in_v) == (0.0 if d25 else 1.0)  # behind, 47 N < F_d: waits
        assert mode((0.0, 0.0), behind, in_v, np.array([60.0, 0.0])) == 1.0  # behind, 60 N > F_d, moving in
        assert mode((0.0, 0.0), behind, out_v, np.array([60.0, 0.0])) == (0.0 if d25 else 1.0)


def test_force_integral_starts_at_entry_and_accumulates_in_contact(params):
    """D25: ∫e_f restarts at 0 at each entry and sums e_f dt while in contact; free space clears it."""
    assert float(params.law.force_integral) == 20.0
    s = _state(params, np.random.default_rng(13), contact=(0.0, 0.0))
    inputs, _ = _press(params, 5000.0)
    s, _, out = _step(params, s, *inputs)  # entry: F_ref = F_e, e_f = 0
    assert float(out["contact"][0]) == 1.0 and float(s.law.f_int[0]) == 0.0
    total = 0.0
    for _ in range(5):
        s, _, out = _step(params, s, *inputs)
        total += DT * float(out["E_star"][0])
    assert float(s.law.f_int[0]) == pytest.approx(total, rel=1e-12) and total != 0.0
    s, _, _ = _step(params, s, *_free_inputs(params))
    assert float(s.law.f_int[0]) == 0.0


def test_contact_velocity_follows_the_measured_position_below_its_corner(params):
    """D25: in contact, along x, ẑ1 uses Jx̂2 + c with c' = ((x_k - x_(k-1))/dt - Jx̂2 - c)/τ_v,
    τ_v = 5 ms: an observer biased by 0.2 m/s on an arm moving at 1 cm/s gives ẑ1 the measured
    1 cm/s after a few τ_v (and 0 in free space, or with τ_v = 0, or without D25)."""
    assert float(params.law.tau_velocity) == 0.005
    rd = robot_dict(params.robot)
    X_r, dX_r, F_d, q, _, x3h, F_e = _contact_inputs(params)
    J = jac(rd, q)
    v_true = np.array([0.01, 0.0])
    x2h = np.linalg.solve(J, v_true + np.array([0.2, 0.0]))  # Jx̂2 = v + 0.2 m/s along x
    results = {}
    off = params.replace(law=params.law.replace(tau_velocity=np.asarray(0.0)))
    for name, p in (("on", params), ("off", off), ("no D25", _printed(params))):
        d25 = name != "no D25"
        s = _state(p, np.random.default_rng(15), contact=(1.0, 0.0)).replace(f_offset=np.zeros(2))
        if d25:
            s = s.replace(law=s.law.replace(v_corr=np.zeros(2), X_prev=fk(rd, q) - v_true * DT))
        qk = q.copy()
        for _ in range(40):  # 8 τ_v; the arm moves at v_true (q follows through J^-1)
            s2, _, out = _step(p, s, X_r, np.zeros(2), F_d, qk, x2h, x3h, F_e)
            X_now = fk(rd, qk)
            qk = qk + np.linalg.solve(jac(rd, qk), v_true) * DT
            s = s2
        integral = float(p.law.force_integral) * float(s.law.f_int[0]) if d25 else 0.0
        results[name] = float(out["z1"][0]) - float(p.Lambda_contact[0]) * min(2000.0 / float(out["K_hat"][0]), 1.0) * (
            float(out["E_star"][0]) + integral
        )
        assert not d25 or np.allclose(np.asarray(s.law.X_prev), X_now)
    assert results["on"] == pytest.approx(-0.01, abs=2e-4)  # -ẋ seen as the measured 1 cm/s
    assert results["off"] == pytest.approx(-0.21, abs=2e-3) and results["no D25"] == pytest.approx(-0.21, abs=2e-3)
    s = _state(params, np.random.default_rng(16), contact=(0.0, 0.0))
    s2, _, _ = _step(params, s, *_free_inputs(params))
    assert np.all(np.asarray(s2.law.v_corr) == 0.0)  # free space: no correction
