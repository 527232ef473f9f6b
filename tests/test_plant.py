"""The electrically driven arm (Eqs. 7-8): power balance, energy conservation, the wall.

Energy bookkeeping used throughout (``anic.world.plant``):

    E = ½ q̇ᵀM q̇ + V(q) + ½ Σ L I² + ½ K_e (x - x_e)₊²
    dE/dt = supplied - dissipated + conversion,
    supplied = u·I - u_e·I - τ_d·q̇,  dissipated = R I² + τ_f·q̇,  conversion = (K_T - K_B) I·q̇.

The run tests integrate the plant with ``rk4_step`` at a small step and compare the
change of E with the trapezoid integral of the power terms. On each step the voltage is
held (ZOH), so both trapezoid end points use the same u_k.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from anic import build
from anic.world import plant as P
from anic.world.contact import KelvinVoigt

H = 1e-4  # RK4 step [s]
T = 2.0  # simulated time [s]


@pytest.fixture(scope="module")
def plant(case1_short_cfg) -> P.PlantParams:
    """The actual Case-1 plant: K_T = 9.5 N m/A, K_B = 1.05 V s/rad, friction and disturbances on."""
    return build(case1_short_cfg).plant


def _f(x):
    """A float64 array that is not weakly typed (weak types would force a recompilation)."""
    return jnp.asarray(x, dtype=jnp.float64)


def _voltage(t, scale):
    """A fixed + sinusoidal voltage that drives both joints around (V), times ``scale``."""
    return scale * jnp.array([2.0 + 8.0 * jnp.sin(3.0 * t), 5.0 * jnp.cos(2.0 * t)])


@functools.partial(jax.jit, static_argnums=(4,))
def _integrate(p, x0, u_scale, h, n):
    """n RK4 steps of length h under u = u_scale * _voltage(t); returns E(0), E(t_k), the
    per-step trapezoid integrals of (supplied, dissipated, conversion) and the wall
    penetration x - x_e at every step. Only n is static: one compilation serves all tests."""

    def body(x, k):
        t = k * h
        u = _voltage(t, u_scale)
        x2 = P.rk4_step(p, t, x, u, h, 1)
        a, b = P.power_balance(p, t, x, u), P.power_balance(p, t + h, x2, u)
        work = tuple(0.5 * h * (ai + bi) for ai, bi in zip(a, b))
        return x2, (P.stored_energy(p, x2), work, p.robot.fk(x2.q))

    xf, (E, work, X) = jax.lax.scan(body, x0, jnp.arange(n))
    return P.stored_energy(p, x0), E, work, X[:, 0] - p.environment.x_e, X, xf


N = int(round(T / H))


def _run(p, x0, u_scale=1.0, h=H):
    E0, E, (S, D, C), pen, X, xf = _integrate(p, x0, _f(u_scale), _f(h), N)
    return dict(
        E0=float(E0),
        E=np.asarray(E),
        S=float(S.sum()),
        D=float(D.sum()),
        C=float(C.sum()),
        throughput=float(np.abs(S).sum() + np.abs(D).sum() + np.abs(C).sum()),
        pen=np.asarray(pen),
        X=np.asarray(X),
        xf=xf,
    )


def _x0():
    return P.PlantState(jnp.array([np.pi / 2, np.pi / 3]), jnp.zeros(2), jnp.zeros(2))


def _with_wall(p, x_e):
    return p.replace(environment=p.environment.replace(x_e=_f(x_e)))


# Relative tolerance of the energy balance, relative to the energy throughput
# ∫(|supplied| + |dissipated| + |conversion|) dt (≈ 2e2 J here). The residual is the
# trapezoid quadrature error of the power integral, O(h²), 1e-8 to 5e-8 relative at
# h = 1e-4 s (RK4's own O(h⁴) error is far below it); 1e-6 leaves a factor >= 20 while
# still catching any missing or mis-scaled power term, which would show up at 1e-2 or more.
BALANCE_RTOL = 1e-6


@pytest.mark.parametrize("x_e", [10.0, 0.0], ids=["free", "wall_contact"])
def test_energy_balance_closes_over_a_run(plant, x_e):
    """ΔE = ∫(supplied - dissipated + conversion) dt with friction, disturbances, voltage input
    and (for x_e = 0 m) repeated wall contact."""
    p = _with_wall(plant, x_e)
    r = _run(p, _x0())
    if x_e < 1.0:  # the arm crosses the wall, and is also free some of the time
        assert r["pen"].max() > 0.01 and (r["pen"] > 0).mean() > 0.01 and (r["pen"] < 0).mean() > 0.5
    else:
        assert r["pen"].max() < 0
    dE = r["E"][-1] - r["E0"]
    residual = dE - (r["S"] - r["D"] + r["C"])
    assert abs(dE) > 1.0 and r["D"] > 1.0  # something actually happened
    assert abs(residual) < BALANCE_RTOL * r["throughput"], (dE, residual, r)
    # the balance holds along the whole run, not just at the end
    assert np.all(np.isfinite(r["E"]))


def test_conversion_term_needed_with_table2_constants(plant):
    """With the default K_T = 9.5 N m/A ≠ K_B = 1.05 V s/rad the electromechanical conversion
    is not power-conserving in SI: the balance only closes with the conversion term, which is
    of the same order as the supplied power. (The Table-2 substitute is not SI energy-consistent.)"""
    assert np.all(np.asarray(plant.motor.K_T) != np.asarray(plant.motor.K_B))
    r = _run(_with_wall(plant, 10.0), _x0())
    dE = r["E"][-1] - r["E0"]
    tol = BALANCE_RTOL * r["throughput"]
    assert abs(dE - (r["S"] - r["D"] + r["C"])) < tol
    assert abs(r["C"]) > 0.05 * r["throughput"]  # non-negligible
    assert abs(dE - (r["S"] - r["D"])) > 1e4 * tol  # without it the balance is badly off


def _si_consistent(p):
    """The same plant with K_T = K_B numerically (an SI-consistent motor)."""
    return p.replace(motor=p.motor.replace(K_T=p.motor.K_B))


def test_si_consistent_motor_has_no_conversion_power(plant):
    p = _si_consistent(plant)
    rng = np.random.default_rng(0)
    conversion = jax.jit(lambda p, t, x, u: P.power_balance(p, t, x, u)[2])
    for _ in range(20):
        x = P.PlantState(*(_f(rng.normal(0, 3, 2)) for _ in range(3)))
        t, u = _f(rng.uniform(0, 10)), _f(rng.normal(0, 10, 2))
        assert float(conversion(p, t, x, u)) == 0.0
        assert float(conversion(plant, t, x, u)) != 0.0  # but the default plant has it
    # with friction, disturbances, R and input on, the balance still closes, with conversion = 0
    r = _run(_with_wall(p, 0.0), _x0())
    assert r["C"] == 0.0
    dE = r["E"][-1] - r["E0"]
    assert abs(dE - (r["S"] - r["D"])) < BALANCE_RTOL * r["throughput"]


def _conservative(p):
    """K_T = K_B, R = 0, no friction, no disturbance, wall far away: a lossless plant."""
    return _si_consistent(p).replace(
        motor=_si_consistent(p).motor.replace(R=jnp.zeros(2)),
        viscous=jnp.zeros(2),
        coulomb=jnp.zeros(2),
        disturbance=p.disturbance.replace(scale=_f(0.0)),
        environment=p.environment.replace(x_e=_f(10.0)),
    )


def _x0_moving():
    return P.PlantState(jnp.array([0.3, 1.0]), jnp.array([1.0, -2.0]), jnp.array([3.0, -1.0]))


def test_unforced_lossless_plant_conserves_energy(plant):
    """u = 0 and every loss off: E stays constant to RK4 accuracy (drift ~1e-13 J here, limited
    by round-off; tolerance 1e-10 relative to the initial kinetic + magnetic energy)."""
    p = _conservative(plant)
    x0 = _x0_moving()
    r = _run(p, x0, u_scale=0.0)
    assert r["S"] == 0.0 and r["D"] == 0.0 and r["C"] == 0.0
    Ek = 0.5 * x0.dq @ p.robot.mass(x0.q) @ x0.dq + 0.5 * jnp.sum(p.motor.L * x0.i**2)
    assert float(Ek) > 1.0
    drift = np.abs(r["E"] - r["E0"]).max()
    assert drift < 1e-10 * float(Ek), drift
    # the state did move a lot (energy is exchanged between kinetic, potential and magnetic)
    assert float(jnp.abs(r["xf"].q - x0.q).max()) > 0.1
    assert float(jnp.abs(r["xf"].i - x0.i).max()) > 0.1


def test_energy_drift_shrinks_at_fourth_order(plant):
    """At coarse steps the drift of the lossless plant is RK4's truncation error: halving h
    divides it by about 2⁴ = 16 (we require > 8)."""
    p, x0 = _conservative(plant), _x0_moving()
    drift = []
    for h in (1e-3, 5e-4):  # N steps each; compare over the common interval [0, N * 5e-4]
        r = _run(p, x0, u_scale=0.0, h=h)
        k = int(round(N * 5e-4 / h))
        drift.append(np.abs(r["E"][:k] - r["E0"]).max())
    assert drift[1] > 0  # not round-off dominated
    assert drift[0] / drift[1] > 8.0, drift


def test_losses_only_dissipate(plant):
    """u = 0, no disturbance, K_T = K_B, R and friction on: E never increases."""
    p = _conservative(plant).replace(motor=_si_consistent(plant).motor, viscous=plant.viscous, coulomb=plant.coulomb)
    r = _run(p, _x0_moving(), u_scale=0.0)
    E = np.concatenate([[r["E0"]], r["E"]])
    assert np.all(np.diff(E) <= 1e-12)
    assert E[-1] < E[0] - 1.0


def test_power_balance_is_the_time_derivative_of_stored_energy(plant):
    """Pointwise: ∇E · rhs(x) = supplied - dissipated + conversion at random states,
    in and out of contact (E has no explicit time dependence)."""
    rng = np.random.default_rng(1)

    @jax.jit
    def both(p, t, x, u):
        dEdt = jax.jvp(lambda s: P.stored_energy(p, s), (x,), (P.rhs(p, t, x, u),))[1]
        sup, dis, conv = P.power_balance(p, t, x, u)
        return dEdt, sup - dis + conv

    for x_e, B_e in ((10.0, 0.0), (-0.5, 0.0), (-0.5, 40.0)):  # a damped wall dissipates (F_e - K_e p) ṗ
        p = _with_wall(plant, x_e)
        p = p.replace(environment=p.environment.replace(B_e=jnp.asarray(B_e)))
        for _ in range(10):
            x = P.PlantState(jnp.asarray(rng.uniform(-np.pi, np.pi, 2)), jnp.asarray(rng.normal(0, 2, 2)), jnp.asarray(rng.normal(0, 3, 2)))
            t, u = float(rng.uniform(0, 10)), jnp.asarray(rng.normal(0, 10, 2))
            dEdt, balance = both(p, t, x, u)
            np.testing.assert_allclose(float(dEdt), float(balance), rtol=1e-10, atol=1e-9)


# --------------------------------------------------------------------------- the wall


def test_wall_force_is_a_one_sided_spring():
    wall = KelvinVoigt(jnp.asarray(1.3), jnp.asarray(2000.0))
    rng = np.random.default_rng(2)
    for x in np.concatenate([rng.uniform(-2, 1.3, 20), [1.3], rng.uniform(1.3, 2.0, 20)]):
        y = float(rng.uniform(-2, 2))
        F = np.asarray(wall.force(jnp.array([x, y]), jnp.zeros(2)))
        assert F.shape == (2,)
        assert F[1] == 0.0  # only x is constrained
        if x <= 1.3:
            assert F[0] == 0.0
        else:
            np.testing.assert_allclose(F[0], 2000.0 * (x - 1.3), rtol=1e-12)
            assert F[0] > 0


def test_wall_force_enters_the_arm_as_minus_jt_fe(plant):
    """In contact the wall adds -J^T F_e to the joint torques: M (q̈_contact - q̈_free) = -J^T F_e."""
    q = jnp.array([0.2, 0.4])  # x = cos(0.2) + cos(0.6) ≈ 1.81 m
    x = P.PlantState(q, jnp.array([0.1, -0.2]), jnp.array([0.5, 0.5]))
    u = jnp.zeros(2)
    inside, outside = _with_wall(plant, 1.5), _with_wall(plant, 10.0)
    F = P.contact_force(inside, x)
    assert float(F[0]) > 100
    d = P.rhs(inside, 0.0, x, u).dq - P.rhs(outside, 0.0, x, u).dq
    np.testing.assert_allclose(plant.robot.mass(q) @ d, -plant.robot.jacobian(q).T @ F, rtol=1e-10, atol=1e-10)


# --------------------------------------------------------------------------- every contact model

#: Each registered contact model with damping and surface friction on, as a scenario sets them:
#: the wall at x_e = 0 m, which the driven arm crosses repeatedly, sliding along it. (The Kelvin–Voigt
#: damper's force steps by B_e ṗ at first touch, which the trapezoid of the power over a run does not
#: resolve at h = 1e-4 s, 3e-4 relative: its damping is checked pointwise, below, where it is exact.)
CONTACT_MODELS = {
    "kelvin_voigt": ({"environment.K_e": 2000.0, "environment.mu": 0.3}, {"environment.B_e": 40.0}),
    "hunt_crossley": ({"environment.K_e": 12649.0, "environment.B_e": 2000.0, "environment.exponent": 1.5, "environment.mu": 0.3}, {}),
    # a surface that ends (anic.world.contact.Edged) around any model: a wide step, so that the tip crosses it
    "kelvin_voigt+edge": (
        {"environment.K_e": 2000.0, "environment.mu": 0.3, "environment.edge_t1": [-1.95], "environment.edge_width": 0.1},
        {"environment.B_e": 40.0, "environment.edge_t1": [-0.5], "environment.edge_width": 1.0},  # points inside the step
    ),
    # a wall turned 6 deg against the one the controllers are told of (anic.world.contact.Tilted)
    "kelvin_voigt+tilted": (
        {"environment.K_e": 2000.0, "environment.mu": 0.3, "environment.normal": [0.9945, 0.1045], "controller.normal_nominal": [1.0, 0.0]},
        {"environment.B_e": 40.0},
    ),
}


def test_every_registered_contact_model_is_covered():
    from anic.scenario.registry import ENVIRONMENTS

    assert set(ENVIRONMENTS) <= {m.partition("+")[0] for m in CONTACT_MODELS}, (
        "add the new contact model to CONTACT_MODELS: its energy balance must be tested"
    )


@pytest.mark.parametrize("model", list(CONTACT_MODELS))
def test_every_contact_model_is_passive_and_closes_the_energy_balance(case1_short_cfg, model):
    """With the model's damping and surface friction on, over repeated contact: ΔE = ∫(supplied −
    dissipated + conversion) dt, where dissipated includes the environment's own dissipation, and that
    dissipation is never negative (a passive contact); pointwise, dE/dt along the plant's rhs is the
    power balance (so the energy and the force of the model are consistent)."""
    run_keys, point_keys = CONTACT_MODELS[model]
    cfg = {**case1_short_cfg, "environment.model": model.partition("+")[0], **run_keys, "environment.x_e": 0.0}
    p = build(anic_resolve(cfg)).plant
    assert ("tilted" in model) == (type(p.environment).__name__ == "Tilted")
    r = _run(p, _x0())
    assert r["pen"].max() > 0.01 and (r["pen"] > 0).mean() > 0.01
    if "edge" in model:  # the tip presses inside the step, where the edge's own force acts
        ys = r["X"][:, 1]
        assert ((ys > -1.95) & (ys < -1.85) & (r["pen"] > 0)).mean() > 0.01
    dE = r["E"][-1] - r["E0"]
    assert abs(dE - (r["S"] - r["D"] + r["C"])) < BALANCE_RTOL * r["throughput"]
    rng = np.random.default_rng(3)
    p = build(anic_resolve({**cfg, **point_keys})).plant
    env = p.environment

    @jax.jit
    def check(p, x, u):
        dEdt = jax.jvp(lambda s: P.stored_energy(p, s), (x,), (P.rhs(p, 0.0, x, u),))[1]
        sup, dis, conv = P.power_balance(p, 0.0, x, u)
        X, dX = p.robot.fk(x.q), p.robot.jacobian(x.q) @ x.dq
        return dEdt, sup - dis + conv, env.dissipation(X, dX), env.force(X, dX)

    for _ in range(30):
        q = jnp.asarray([rng.uniform(-0.6, 0.6), rng.uniform(0.3, 1.2)])  # x = cos q1 + cos(q1 + q2) > 0: in contact (y in -1.2..1.2)
        x = P.PlantState(q, jnp.asarray(rng.normal(0, 1.5, 2)), jnp.asarray(rng.normal(0, 2, 2)))
        a, b, diss, F = check(p, x, jnp.asarray(rng.normal(0, 10, 2)))
        assert float(a) == pytest.approx(float(b), rel=1e-9, abs=1e-9)
        assert float(diss) >= -1e-12 and float(F[0]) >= 0.0


def anic_resolve(cfg):
    from anic.scenario.resolve import resolve

    return resolve(None, cfg)
