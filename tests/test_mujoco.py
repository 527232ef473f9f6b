"""The plant (Eqs. 7-8) checked against an independent MuJoCo model of the same arm.

The MJCF twin is generated from the Case-1 *actual* plant parameters by
``anic.twin`` (mapping: arm in the world x-z plane, gravity -z, hinge axes -y,
point masses at the tips, viscous friction as joint damping). Coulomb friction (ours is
tanh-smoothed, MuJoCo's is a constraint), the disturbances and the wall are switched off;
everything else, including K_T = 9.5 ≠ K_B = 1.05, is the Case-1 plant (with an ideal drive: no
current limits).

Tolerances. Both sides integrate the same ODE with classic RK4 at the same step h = 1 ms and
the same zero-order-held voltage, so their truncation errors are identical and cancel; what
is left is round-off (measured ≈ 3e-12 over 3 s) plus the 1e-12 kg m² rotational inertia
MuJoCo needs on each point mass (relative 1e-12 in M). We assert 1e-9 (rad, rad/s, A):
300x above that floor, and ~100x *below* our RK4 global error at 1 ms (≈ 8e-8 A against 20
substeps), so any modelling difference as large as the integrator's own error would fail.
The static checks (M, bias forces, kinematics, state derivatives) are exact up to round-off
and use 1e-12 (relative to the largest entry).

MuJoCo's own ``dcmotor`` is checked separately: its continuous-time model matches ours
exactly (after the current scaling of ``anic.twin.current_scale``), but under RK4 MuJoCo 4.0.1 updates
the current with the exponential (filterexact) formula applied to the RK4-averaged İ, a
first-order-in-h defect; we assert that the trajectory difference shrinks ~10x for a 10x
smaller MuJoCo step (and is small), which pins the difference on that update, not on our
plant. See docs/mujoco-check.md.
"""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco", reason="mujoco not installed (pip install -e '.[test]')")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

import anic  # noqa: E402
from anic.twin import MujocoArm, build, closed_loop, current_callback, current_scale  # noqa: E402
from anic.world.plant import PlantState, rhs, rk4_step  # noqa: E402

#: the MuJoCo twin: compiled MuJoCo models and whole closed loops (the full suite and CI run them)
pytestmark = pytest.mark.slow

jax.config.update("jax_enable_x64", True)

DT = 1e-3  #: ZOH period and integration step, s
N = 3000  #: 3 s
Q0 = np.array([np.pi / 2, np.pi / 3])  #: Case-1 initial joint angles, rad
TOL_TRAJ = 1e-9  #: rad, rad/s, A (see module docstring)
TOL_STATIC = 1e-12  #: relative
EPS = 1e-12  #: MuJoCo point-mass rotational inertia, kg m^2


@pytest.fixture(scope="module")
def plant():
    p = anic.build(anic.resolve("case1")).plant
    p = p.replace(
        coulomb=jnp.zeros(2),
        disturbance=p.disturbance.replace(scale=0.0),
        environment=p.environment.replace(K_e=0.0),
    )
    if getattr(p, "actuator", None) is not None:  # an ideal drive: no current(-rate) limits
        p = p.replace(actuator=None)
    return p


def voltages():
    """u(t_k) = [8 sin 2t + 3, -5 cos 3t] V at t_k = k DT, held for DT."""
    t = np.arange(N) * DT
    return t, np.stack([8 * np.sin(2 * t) + 3, -5 * np.cos(3 * t)], axis=1)


@pytest.fixture(scope="module")
def ours(plant):
    """Our plant driven by :func:`voltages`: (q, q̇, I) after each step, shapes (N, 2)."""
    t, U = voltages()

    @jax.jit
    def sim(t, U):
        def step(x, tu):
            x = rk4_step(plant, tu[0], x, tu[1], DT, 1)
            return x, (x.q, x.dq, x.i)

        x0 = PlantState(jnp.asarray(Q0), jnp.zeros(2), jnp.zeros(2))
        return jax.lax.scan(step, x0, (jnp.asarray(t), jnp.asarray(U)))[1]

    return [np.asarray(a) for a in sim(t, U)]


class _ActDyn:
    """Install the armature-current callback for ``motor="user"`` models, restore on exit."""

    def __init__(self, p, motor):
        self.cb = current_callback(p) if motor == "user" else None

    def __enter__(self):
        self.old = mujoco.get_mjcb_act_dyn()
        mujoco.set_mjcb_act_dyn(self.cb)

    def __exit__(self, *exc):
        mujoco.set_mjcb_act_dyn(self.old)


def simulate_mujoco(p, motor, substeps=1):
    """MuJoCo driven by :func:`voltages`, ``substeps`` mj_step per DT: (q, q̇, I), shapes (N, 2)."""
    m = build(p, motor, DT / substeps, EPS, wall=False)
    d = mujoco.MjData(m)
    c = current_scale(p, motor)
    d.qpos[:] = Q0
    out = np.zeros((3, N, 2))
    _, U = voltages()
    with _ActDyn(p, motor):
        for k in range(N):
            d.ctrl[:] = U[k]
            for _ in range(substeps):
                mujoco.mj_step(m, d)
            out[0, k], out[1, k], out[2, k] = d.qpos, d.qvel, d.act / c
    return out


def _full_mass(m, d):
    M = np.zeros((m.nv, m.nv))
    try:
        mujoco.mj_fullM(m, d, M)  # MuJoCo >= 4
    except TypeError:
        mujoco.mj_fullM(m, M, d.qM)  # MuJoCo 3.x
    return M


def _states(seed=0, n=8):
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, (n, 2)), rng.uniform(-5, 5, (n, 2)), rng.uniform(-4, 4, (n, 2)), rng.uniform(-10, 10, (n, 2))


def _close(a, b, tol=TOL_STATIC):
    a, b = np.asarray(a), np.asarray(b)
    np.testing.assert_allclose(a, b, rtol=0, atol=tol * max(1.0, np.abs(b).max()))


def test_kinematics_mass_matrix_and_bias(plant):
    """Point-mass positions = fk, mj_fullM = M(q) (+ the eps inertia), qfrc_bias = C q̇ + G."""
    r = plant.robot
    m = build(plant, "user", DT, EPS, wall=False)
    d = mujoco.MjData(m)
    eps_M = EPS * np.array([[2.0, 1.0], [1.0, 1.0]])  # rotational inertia of both bodies about -y
    for q, dq, _, _ in zip(*_states()):
        d.qpos[:], d.qvel[:] = q, dq
        mujoco.mj_forward(m, d)
        tip = d.xipos[m.body("link2").id]
        _close(tip[[0, 2]], r.fk(jnp.asarray(q)))
        assert abs(tip[1]) < 1e-15
        _close(d.xipos[m.body("link1").id][[0, 2]], [r.l1 * np.cos(q[0]), r.l1 * np.sin(q[0])])
        _close(_full_mass(m, d) - eps_M, r.mass(jnp.asarray(q)))
        _close(d.qfrc_bias, r.coriolis(jnp.asarray(q), jnp.asarray(dq)) @ dq + r.gravity(jnp.asarray(q)))
        _close(d.qfrc_passive, -np.asarray(plant.viscous) * dq)


@pytest.mark.parametrize("motor", ["user", "dcmotor"])
def test_state_derivative(plant, motor):
    """mj_forward's qacc and İ (act_dot / c) equal our ``rhs`` at random states and voltages."""
    m = build(plant, motor, DT, EPS, wall=False)
    d = mujoco.MjData(m)
    c = current_scale(plant, motor)
    with _ActDyn(plant, motor):
        for q, dq, i, u in zip(*_states(1)):
            d.qpos[:], d.qvel[:], d.act[:], d.ctrl[:] = q, dq, i * c, u
            mujoco.mj_forward(m, d)
            f = rhs(plant, 0.0, PlantState(jnp.asarray(q), jnp.asarray(dq), jnp.asarray(i)), jnp.asarray(u))
            _close(d.qfrc_actuator, np.asarray(plant.motor.K_T) * i)
            _close(d.qacc, f.dq, 1e-10)  # M^-1 of a matrix with entries ~5: a few ulps x cond(M)
            _close(d.act_dot / c, f.i)


def test_trajectory_matches_mujoco(plant, ours):
    """3 s under the voltage sequence, MuJoCo (user-dynamics current) vs ours, every 1 ms."""
    theirs = simulate_mujoco(plant, "user")
    for name, a, b in zip(("q", "dq", "I"), ours, theirs):
        err = np.abs(a - b).max()
        assert err < TOL_TRAJ, f"{name}: max |ours - MuJoCo| = {err:.3e} >= {TOL_TRAJ:g}"
    # the run is not trivial: q1 moves ~9 rad (1.5 turns), currents of amperes
    assert np.abs(ours[0] - Q0).max() > 1.0 and np.abs(ours[2]).max() > 1.0


def test_dcmotor_difference_is_first_order_in_h(plant, ours):
    """MuJoCo's dcmotor vs ours: the gap is MuJoCo's O(h) current update, shrinking with its step."""
    errs = []
    for sub in (1, 10):
        theirs = simulate_mujoco(plant, "dcmotor", sub)
        errs.append(max(np.abs(a - b).max() for a, b in zip(ours, theirs)))
    e1, e10 = errs
    assert e1 < 0.1, f"dcmotor at 1 ms: {e1:.3e}"
    # first order: 10x smaller step -> ~10x smaller gap (our own RK4 error, ~1e-7, is negligible);
    # the TOL_TRAJ term lets the test pass should a future MuJoCo integrate dcmotor as plain RK4.
    assert e10 < 0.15 * e1 + TOL_TRAJ, f"dcmotor gap {e1:.3e} (1 ms) -> {e10:.3e} (0.1 ms)"


# --- the packaged twin with everything on: friction, disturbances, the wall (anic.twin) -------------


def test_full_twin_matches_the_plant_open_loop():
    """With Coulomb friction, τ_d and u_e on, MuJoCo's arm and ``plant.rk4_step`` agree at 1e-9 for
    0.5 s of arbitrary voltages (free space)."""
    arm = MujocoArm("case1")
    try:
        p = arm.plant
        x = PlantState(jnp.asarray(arm.q), jnp.asarray(arm.dq), jnp.asarray(arm.current))
        for k in range(500):
            u = np.array([5.0 * np.sin(0.01 * k) + 2.0, -3.0 * np.cos(0.02 * k)])
            x = rk4_step(p, k * DT, x, jnp.asarray(u), DT)
            arm.step(u)
        assert np.abs(arm.q - np.asarray(x.q)).max() < TOL_TRAJ
        assert np.abs(arm.dq - np.asarray(x.dq)).max() < TOL_TRAJ
        assert np.abs(arm.current - np.asarray(x.i)).max() < TOL_TRAJ
    finally:
        arm.close()


@pytest.mark.parametrize("K_e, B_e", [(2000.0, 0.0), (20000.0, 30.0)])
def test_twin_wall_has_the_scenarios_stiffness_and_damping(K_e, B_e):
    """Static: the tip held at 5-20 mm past x_e reads F_e = K_e p along +x (into the wall); moving
    into it at ṗ, K_e p + B_e ṗ. Within 2 % (MuJoCo's contact is solved, not evaluated)."""
    arm = MujocoArm("case1", {"environment.K_e": K_e, "environment.B_e": B_e})
    try:
        mj, m, d = arm._mj, arm.model, arm.data
        for q in ([0.35, 0.55], [0.30, 0.62], [0.25, 0.75]):
            d.qpos[:] = q
            d.qvel[:] = 0.0
            mj.mj_forward(m, d)
            p = arm.tip()[0] - 1.3
            F = arm.contact_force()
            assert 0.0 < p < 0.5 and F[0] == pytest.approx(K_e * p, rel=0.02) and abs(F[1]) < 1e-6 * F[0]
            d.qvel[:] = [-0.1, 0.05]  # the tip moves along the wall's normal at ṗ
            mj.mj_forward(m, d)
            J = np.asarray(arm.plant.robot.jacobian(jnp.asarray(q)))
            pdot = (J @ d.qvel)[0]
            assert arm.contact_force()[0] == pytest.approx(K_e * p + B_e * pdot, rel=0.02)
    finally:
        arm.close()


@pytest.mark.slow
def test_closed_loop_against_mujoco_contact():
    """RealtimeController at 1 kHz against MuJoCo's own contact (impedance d = 0.001, the spring
    limit): 8 s of Case 1 (one contact) give the metrics of ``anic run`` within 2 % (the 20 s run of
    docs/mujoco-check.md: 2.32 / 2.32 mm, 6.74 / 6.74 mN), and the loop is healthy."""
    ov = {"simulation.duration": 8.0}
    r = closed_loop("case1", ov, impedance=0.001)
    run = anic.run("case1", ov)
    m, ref = r["metrics"], run.metrics
    assert not m["diverged"] and m["contact_entries"] == ref["contact_entries"] == 1
    for k in ("rms_pos_err_free_m", "rms_force_err_contact_N", "rms_vel_obs_err_rad_s"):
        assert m[k] == pytest.approx(ref[k], rel=0.02), k
    np.testing.assert_allclose(r["signals"]["X"][:3000], run.signals["X"][:3000], atol=1e-6)


def test_a_contact_whose_force_follows_the_push_is_regulated_by_d28f_and_d28g():
    """MuJoCo's soft constraint passes the push into the measured force (f ≈ d P + (1 − d) K δ). 0.6.0's D28 rang
    at the Nyquist frequency there (9 N on the default contact, 17 N at d = 0.9 over 50 s); with the force read
    through the binomial mean (D28f) and the damping floor raised by the estimated feedthrough (D28g) it regulates
    (docs/contact.md). 10 s of Case 1 (one contact), told the paper's wall; without them it fails."""
    from anic.twin import TwinContact

    c = TwinContact(impedance=0.9)  # (the default contact is regulated alike: docs/contact.md's table)
    told = {"simulation.duration": 10.0, "controller.x_e_nominal": 1.3, "controller.K_e_nominal": 2000.0}
    new = closed_loop("case1", told, contact=c)["metrics"]
    old = closed_loop("case1", {**told, "controller.force_taps": 1, "controller.push_following": 0.0}, contact=c)["metrics"]
    assert not new["stopped"] and new["rms_force_err_contact_N"] < 1.0 and new["max_abs_voltage_V"] < 300.0, new
    assert old["rms_force_err_contact_N"] > 3.0, old
