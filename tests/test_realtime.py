"""anic.RealtimeController: one observer + controller update per call, as a 1 kHz loop uses it."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import anic
from anic.world import plant as plant_mod

DURATION = 0.4  # s: 400 samples, through the first second's transient


@pytest.fixture(scope="module")
def loop():
    cfg = anic.resolve("case1", {"simulation.duration": DURATION})
    return cfg, anic.RealtimeController(cfg)


def test_driving_the_plant_from_python_reproduces_the_simulation(loop):
    """The controller called sample by sample, with the plant stepped outside it, gives the voltages
    of :func:`anic.simulate` (the same functions, compiled separately: equal to rounding)."""
    cfg, ctrl = loop
    m = anic.build(cfg)
    sig = jax.tree_util.tree_map(np.asarray, anic.simulate(m)[0])
    rk4 = jax.jit(lambda ps, t, u: plant_mod.rk4_step(m.plant, t, ps, u, m.dt, m.substeps))
    force = jax.jit(lambda q: m.plant.environment.force(m.plant.robot.fk(q), jnp.zeros(2)))
    ctrl.reset()
    ps = plant_mod.PlantState(m.q0, m.dq0, m.i0)
    us = []
    for k in range(m.n_steps):
        u = ctrl.step(np.asarray(ps.q), np.asarray(force(ps.q)))
        us.append(u)
        ps = rk4(ps, k * m.dt, u)
    us = np.array(us)
    assert ctrl.k == m.n_steps
    assert np.max(np.abs(us - sig["u"])) <= 1e-6 * np.max(np.abs(sig["u"]))
    assert np.allclose(np.asarray(ctrl.state[0].x2), np.asarray(anic.simulate(m)[4]["observer"].x2), rtol=1e-6, atol=1e-9)


def test_reset_restarts_the_sample_clock_and_the_state(loop):
    _, ctrl = loop
    ctrl.reset()
    q = np.asarray(ctrl.model.q0)
    first = [ctrl.step(q, [0.0, 0.0]) for _ in range(3)]
    ctrl.reset()
    again = [ctrl.step(q, [0.0, 0.0]) for _ in range(3)]
    assert ctrl.k == 3 and all(np.array_equal(a, b) for a, b in zip(first, again))
    assert not np.array_equal(first[0], first[2])  # the reference moves and the observer evolves


@pytest.mark.parametrize(
    "args, key", [(([0.1], [0.0, 0.0]), "q"), (([0.1, 0.2], [0.0, np.nan]), "F_e"), (([0.1, 0.2, 0.3], [0.0, 0.0]), "q")]
)
def test_bad_measurements_name_the_argument(loop, args, key):
    _, ctrl = loop
    with pytest.raises(anic.ArgumentError) as e:
        ctrl.step(*args)
    assert f"`{key}`" in str(e.value)


def test_info_is_what_the_simulation_used(loop):
    """Per step: the reference, the force reference and the contact mode of the simulation's sample."""
    cfg, ctrl = loop
    m = anic.build(cfg)
    sig = jax.tree_util.tree_map(np.asarray, anic.simulate(m)[0])
    ctrl.reset()
    assert ctrl.info is None
    rk4 = jax.jit(lambda ps, t, u: plant_mod.rk4_step(m.plant, t, ps, u, m.dt, m.substeps))
    force = jax.jit(lambda q: m.plant.environment.force(m.plant.robot.fk(q), jnp.zeros(2)))
    ps = plant_mod.PlantState(m.q0, m.dq0, m.i0)
    for k in range(50):
        u = ctrl.step(np.asarray(ps.q), np.asarray(force(ps.q)))
        info = ctrl.info
        for name in ("X_r", "dX_r", "F_d", "F_ref", "contact"):
            np.testing.assert_allclose(info[name], sig[name][k], rtol=1e-9, atol=1e-12, err_msg=name)
        assert info["healthy"] is True
        ps = rk4(ps, k * m.dt, u)


def test_divergence_is_latched_and_the_voltage_is_safe():
    """A bound below the first voltage: the first sample already counts as diverged; from then on
    0 V, ``healthy`` False, until reset."""
    ctrl = anic.RealtimeController("case1", {"simulation.duration": DURATION, "simulation.max_state": 5.0})
    q = np.asarray(ctrl.model.q0)
    u = ctrl.step(q, [0.0, 0.0])
    assert not ctrl.healthy and ctrl.failed_at == 0 and np.all(u == 0.0) and ctrl.failure == anic.metrics.Failure.DIVERGED
    assert np.all(ctrl.step(q, [0.0, 0.0]) == 0.0) and ctrl.info["healthy"] is False
    ctrl.reset()
    assert ctrl.healthy and ctrl.failed_at is None and ctrl.failure == anic.metrics.Failure.NONE


def test_voltage_never_exceeds_the_configured_limit():
    ctrl = anic.RealtimeController("case1", {"simulation.duration": DURATION, "actuator.voltage_limit": 5.0})
    q = np.asarray(ctrl.model.q0)
    us = [ctrl.step(q + 0.01 * k, [0.0, 0.0]) for k in range(20)]
    assert max(np.max(np.abs(u)) for u in us) == 5.0 and ctrl.healthy


def _drive(ctrl, m, n):
    """Drive ``ctrl`` against the simulated plant of ``m`` for ``n`` samples; the voltages it returned."""
    rk4 = jax.jit(lambda ps, t, u: plant_mod.rk4_step(m.plant, t, ps, u, m.dt, m.substeps))
    force = jax.jit(lambda q, dq: plant_mod.contact_force(m.plant, plant_mod.PlantState(q, dq, dq)))
    ctrl.reset()
    ps = plant_mod.PlantState(m.q0, m.dq0, m.i0)
    us = []
    for k in range(n):
        u = ctrl.step(np.asarray(ps.q), np.asarray(force(ps.q, ps.dq)))
        us.append(u)
        ps = rk4(ps, k * m.dt, u)
    return np.array(us)


def test_the_voltage_rule_is_the_runs_after_the_first_second():
    """simulation.voltage_plausible (no actuator limit): as the run's max_abs_voltage_V, judged from
    t = 1 s on. Case 1 commands ~890 V in its first samples and 1.4 V from 1 s to 1.5 s: with the bound
    at 60 V the start does not trip it; with 1 V the first sample after 1 s above it does, and the
    controller says so and holds 0 V."""
    cfg = anic.resolve("case1", {"simulation.duration": 1.5, "simulation.voltage_plausible": 60.0})
    m = anic.build(cfg)
    ctrl = anic.RealtimeController(cfg)
    us = _drive(ctrl, m, m.n_steps)
    assert np.abs(us[:50]).max() > 60.0 and ctrl.healthy  # the start transient is not judged
    low = anic.RealtimeController("case1", {"simulation.duration": 1.5, "simulation.voltage_plausible": 1.0})
    us = _drive(low, m, m.n_steps)
    assert not low.healthy and low.failed_at is not None and low.failed_at * m.dt >= 1.0
    assert "voltage_plausible = 1 V" in low.problem and low.failure == anic.metrics.Failure.VOLTAGE
    assert np.all(us[low.failed_at :] == 0.0)


@pytest.mark.slow
def test_the_force_rule_stops_a_loop_that_does_not_regulate():
    """The 0.5 scheme on a damped wall (B_e = 150 N s/m, D28) commands kilovolts in contact: the health
    rule stops it there, while the default runs the same wall to the end healthy."""
    keys = {"simulation.duration": 5.0, "environment.B_e": 150.0}
    old = anic.resolve("case1", {**keys, "controller.force_law": "stiffness"})
    ctrl = anic.RealtimeController(old)
    _drive(ctrl, anic.build(old), 5000)
    assert not ctrl.healthy and ctrl.failed_at * ctrl.dt > 3.0  # after the first contact at ~3.7 s
    assert ctrl.failure == anic.metrics.Failure.VOLTAGE, ctrl.problem  # the kilovolts trip the voltage rule first
    new = anic.resolve("case1", keys)
    ok = anic.RealtimeController(new)
    _drive(ok, anic.build(new), 5000)
    assert ok.healthy


def test_the_force_rule_stops_a_loop_whose_force_error_exceeds_the_force():
    """The simulation's q and F_e replayed, the force read 5 times too large from 4.2 s on (in contact
    since ~3.7 s): the force error's running RMS exceeds F_d, and the force rule (not the voltage rule)
    stops the loop once it has been 1 s in contact."""
    cfg = anic.resolve("case1", {"simulation.duration": 5.0})
    sig = jax.tree_util.tree_map(np.asarray, anic.simulate(anic.build(cfg))[0])
    ctrl = anic.RealtimeController(cfg)
    for k in range(5000):
        ctrl.step(sig["q"][k], sig["F_e"][k] * (5.0 if k > 4200 else 1.0))
    assert not ctrl.healthy and ctrl.failure == anic.metrics.Failure.FORCE_LOST, ctrl.problem
    assert 4.6 < ctrl.failed_at * ctrl.dt < 4.8 and "force error" in ctrl.problem


def test_a_baseline_takes_the_measured_current_and_reproduces_the_simulation():
    """A controller built for a current sensor (a baseline: model.measured_current) gets the armature
    currents in ``step``, as the simulation loop hands it the plant's I: the same voltages."""
    cfg = anic.resolve("case1", {"simulation.duration": DURATION, "controller.kind": "hybrid_pi"})
    m = anic.build(cfg)
    assert m.measured_current
    sig = jax.tree_util.tree_map(np.asarray, anic.simulate(m)[0])
    ctrl = anic.RealtimeController(cfg)
    rk4 = jax.jit(lambda ps, t, u: plant_mod.rk4_step(m.plant, t, ps, u, m.dt, m.substeps))
    force = jax.jit(lambda q: m.plant.environment.force(m.plant.robot.fk(q), jnp.zeros(2)))
    ps = plant_mod.PlantState(m.q0, m.dq0, m.i0)
    us = []
    for k in range(m.n_steps):
        us.append(ctrl.step(np.asarray(ps.q), np.asarray(force(ps.q)), np.asarray(ps.i)))
        ps = rk4(ps, k * m.dt, us[-1])
    assert np.max(np.abs(np.array(us) - sig["u"])) <= 1e-6 * np.max(np.abs(sig["u"]))
    q = np.asarray(m.q0)
    with pytest.raises(anic.ArgumentError, match="current"):
        ctrl.step(q, [0.0, 0.0])  # the sensor's reading is required
    with pytest.raises(anic.ArgumentError, match="current"):
        anic.RealtimeController("case1", {"simulation.duration": DURATION}).step(q, [0.0, 0.0], [0.0, 0.0])  # the NAO takes none
