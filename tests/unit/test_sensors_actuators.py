"""Sensors and actuator limits (anic.world.sensors, anic.world.drive, docs/realism.md) by value: encoder, seeded noise,
force filter, voltage clip, current limit, the delay queue, and the flags from the scenario keys."""

from __future__ import annotations

import jax
import numpy as np
import pytest

import anic
from anic import engine
from anic.scenario import parts
from anic.world import drive
from anic.world import sensors as sens


def _cfg(**kw):
    return anic.resolve("case1", {f"sensors.{k}" if not k.startswith("actuator") else k.replace("__", "."): v for k, v in kw.items()})


def _from_config(cfg):
    return parts.sensors(cfg), parts.actuator(cfg)


def test_from_config_sets_sizes_and_flags():
    sp, ap = _from_config(
        _cfg(
            encoder_counts=4096,
            q_noise_std=1e-4,
            force_noise_std=0.0,
            force_filter_tau=0.02,
            seed=7,
            actuator__voltage_limit=48.0,
            actuator__delay_samples=3,
        )
    )
    assert float(sp.encoder_step) == pytest.approx(2 * np.pi / 4096, rel=1e-15)
    assert (sp.quantise, sp.noisy, sp.filtered) == (True, True, True)
    assert (ap.limit_voltage, ap.limit_current, ap.delay_samples) == (True, False, 3)
    assert float(ap.voltage_limit) == 48.0
    np.testing.assert_array_equal(np.asarray(sp.seed), np.asarray(jax.random.key_data(jax.random.PRNGKey(7))))
    sp, ap = _from_config(_cfg())
    assert (sp.quantise, sp.noisy, sp.filtered, ap.limit_voltage, ap.limit_current, ap.delay_samples) == (False,) * 5 + (0,)
    sp, _ = _from_config(_cfg(force_noise_std=0.5))
    assert sp.noisy and not sp.quantise


def test_measure_by_value():
    sp, _ = _from_config(_cfg(encoder_counts=1000, q_noise_std=0.01, force_noise_std=0.5, force_filter_tau=0.02, seed=3))
    q, F, dt, k = np.array([0.123456, -1.0]), np.array([40.0, 0.0]), 1e-3, 17
    qm, Fm, Ff = sens.measure(sp, np.array([30.0, 0.0]), k, q, F, dt)
    key = jax.random.fold_in(jax.random.wrap_key_data(sp.seed), k)
    kq, kf = jax.random.split(key)
    nq = 0.01 * np.asarray(jax.random.normal(kq, (2,)))
    nF = 0.5 * np.asarray(jax.random.normal(kf, (2,)))
    step = 2 * np.pi / 1000
    np.testing.assert_allclose(np.asarray(qm), np.round((q + nq) / step) * step, rtol=1e-14)
    a = 1 - np.exp(-dt / 0.02)
    np.testing.assert_allclose(np.asarray(Ff), 30.0 * np.array([1, 0]) + a * (F + nF - [30.0, 0.0]), rtol=1e-13)
    np.testing.assert_allclose(np.asarray(Fm), np.asarray(Ff))
    # the same seed and sample give the same noise; another sample another
    again = sens.measure(sp, np.array([30.0, 0.0]), k, q, F, dt)[0]
    other = sens.measure(sp, np.array([30.0, 0.0]), k + 1, q, F, dt)[0]
    assert np.array_equal(np.asarray(again), np.asarray(qm)) and not np.array_equal(np.asarray(other), np.asarray(qm))
    ideal, _ = _from_config(_cfg())
    qi, Fi, _ = sens.measure(ideal, np.zeros(2), k, q, F, dt)
    assert np.array_equal(np.asarray(qi), q) and np.array_equal(np.asarray(Fi), F)


def test_voltage_limit_clips_symmetrically():
    _, ap = _from_config(_cfg(actuator__voltage_limit=48.0))
    np.testing.assert_array_equal(np.asarray(drive.saturate(ap, np.array([60.0, -50.0]))), [48.0, -48.0])
    np.testing.assert_array_equal(np.asarray(drive.saturate(ap, np.array([47.0, -3.0]))), [47.0, -3.0])
    _, off = _from_config(_cfg())
    np.testing.assert_array_equal(np.asarray(drive.saturate(off, np.array([600.0, -500.0]))), [600.0, -500.0])


@pytest.mark.parametrize("d", [1, 3])
def test_a_delay_of_d_samples_applies_the_voltage_computed_d_samples_before(d):
    """Through engine.control_step: u applied at sample k is the command of sample k - d (0 before)."""
    m = anic.build(anic.resolve("case1", {"simulation.duration": 0.01, "actuator.delay_samples": d}))
    state = engine.init_state(m)
    applied, commanded = [], []
    for k in range(8):
        # the commanded voltage of sample k given the delayed loop's own state
        _, u_cmd, _ = engine.update(m, k, state[1], state[2], state[0].q, np.zeros(2))
        commanded.append(np.asarray(u_cmd))
        *state, u, _ = engine.control_step(m, k, *state)
        applied.append(np.asarray(u))
    assert np.asarray(state[3]["u_queue"]).shape == (d, 2)
    for k in range(8):
        want = commanded[k - d] if k >= d else np.zeros(2)
        np.testing.assert_allclose(applied[k], want, rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(commanded[0])) > 1.0  # the commands are not trivially zero


def test_small_limits_and_counts_switch_the_options_on():
    sp, ap = _from_config(_cfg(encoder_counts=1, actuator__voltage_limit=0.5, actuator__current_limit=0.5))
    assert sp.quantise and ap.limit_voltage and ap.limit_current
    assert float(sp.encoder_step) == pytest.approx(2 * np.pi)


def test_params_made_by_hand_are_ideal_by_default():
    import dataclasses

    d = {f.name: f.default for c in (sens.SensorParams, drive.ActuatorParams) for f in dataclasses.fields(c) if f.metadata.get("static")}
    assert d == dict(quantise=False, noisy=False, filtered=False, delay_samples=0, limit_voltage=False, limit_current=False)


@pytest.mark.parametrize(
    "i, di, want",
    [
        (2.0, 0.1, 0.0),  # at the limit, pushed (however gently) further: stopped
        (-2.0, -0.1, 0.0),
        (2.5, 300.0, 0.0),
        (2.0, -0.1, -0.1),  # at the limit, pulled back inside: free
        (-2.0, 0.1, 0.1),
        (1.99, 300.0, 300.0),  # inside the limit: free
    ],
)
def test_current_rate_rule(i, di, want):
    ap = drive.ActuatorParams(np.asarray(0.0), np.asarray(2.0), limit_current=True)
    assert float(drive.limit_current_rate(ap, np.array([i]), np.array([di]))[0]) == want
