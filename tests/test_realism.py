"""Realism options (sensors.py): limits, quantisation, noise, filter, delay; the realistic preset;
determinism (same scenario and seed -> bit-identical outputs)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

import anic
from anic.scenario import parts
from anic.scenario.resolve import VARIANTS, resolve
from anic.world import sensors
from conftest import cached_run

#: realism options end to end, many compiled variants (the full suite and CI run them)
pytestmark = pytest.mark.slow

LIMITS = {"actuator.voltage_limit": 48.0, "sensors.encoder_counts": 65536, "sensors.force_noise_std": 0.5, "actuator.delay_samples": 1}


def test_measure_quantises_adds_seeded_noise_and_filters():
    sp = parts.sensors(
        resolve(
            "case1",
            {"sensors.encoder_counts": 1024, "sensors.q_noise_std": 1e-3, "sensors.force_noise_std": 0.5, "sensors.force_filter_tau": 0.01},
        )
    )
    q, F = jnp.array([0.3, -1.2]), jnp.array([50.0, 0.0])
    qm, Fm, Ff = sensors.measure(sp, jnp.zeros(2), 7, q, F, 1e-3)
    step = 2 * np.pi / 1024
    np.testing.assert_allclose(np.asarray(qm) / step, np.round(np.asarray(qm) / step), atol=1e-9)
    assert np.all(np.abs(np.asarray(qm - q)) < step / 2 + 5e-3)
    # same sample index -> same noise; another index -> other noise
    qm2, Fm2, _ = sensors.measure(sp, jnp.zeros(2), 7, q, F, 1e-3)
    assert np.array_equal(qm, qm2) and np.array_equal(Fm, Fm2)
    _, Fm3, _ = sensors.measure(sp, jnp.zeros(2), 8, q, F, 1e-3)
    assert not np.array_equal(Fm, Fm3)
    # first-order filter: one step from 0 moves by 1 - exp(-dt/tau) of the way
    a = 1 - np.exp(-0.1)
    assert abs(float(Fm[1]) - float(Ff[1])) < 1e-12 and abs(float(Fm[0]) / 50.0 - a) < 0.05


#: the 0.2 release's defaults: Table 1's observer network settings, abrupt mode switches


def test_voltage_limit_alone_broke_force_regulation_with_the_02_settings():
    """The prototype's finding, reproduced with the 0.2 settings: at +-48 V the force is lost."""
    m = cached_run("case1", {**VARIANTS["0.2"], "actuator.voltage_limit": 48.0}).metrics
    ok = cached_run("case1").metrics
    assert m["max_abs_voltage_V"] <= 48.0 + 1e-9
    assert m["peak_contact_force_N"] > 100.0
    assert m["rms_force_err_contact_N"] > 10 * ok["rms_force_err_contact_N"]


def test_the_defaults_regulate_within_48_volts():
    """With D23-D25 the loop needs no more than +-48 V after its first samples but for a few samples
    at the contact entries (peak 61 V): the limit alone changes nothing measurable (it clips the
    transient at t = 0 and those samples)."""
    m = cached_run("case1", {"actuator.voltage_limit": 48.0}).metrics
    ok = cached_run("case1").metrics
    assert m["saturated_fraction"] < 1e-3
    for k in ("rms_pos_err_free_m", "rms_force_err_contact_N"):
        assert m[k] == pytest.approx(ok[k], rel=0.05), k


def test_one_sample_delay_alone_diverges_and_keeps_its_data():
    r = cached_run("case1", {"actuator.delay_samples": 1})
    m, s = r.metrics, r.signals
    assert m["diverged"] and m["diverged_at_s"] < 1.0
    before = s["t"] < m["diverged_at_s"]
    assert np.isfinite(s["q"][before]).all() and np.isnan(s["q"][~before]).all()


def test_delay_shifts_the_applied_voltage_by_one_sample():
    a = cached_run("case1", {"simulation.duration": 2.0, "actuator.delay_samples": 1, "simulation.max_state": 1e9}).signals
    assert np.all(a["u"][0] == 0.0)  # nothing applied before the first computed voltage


@pytest.mark.parametrize("seed", [0, 1])
def test_realistic_preset_meets_its_bounds(seed):
    """docs/realism.md: under all four limits at once the redesigned loop keeps regulating."""
    m = cached_run("case1_realistic", {"sensors.seed": seed}).metrics
    assert not m["diverged"]
    assert m["max_abs_voltage_V"] <= 48.0 + 1e-9
    assert m["rms_pos_err_free_m"] <= 0.010
    assert m["rms_force_err_contact_N"] <= 2.5
    assert m["max_abs_force_err_contact_N"] <= 5.0
    assert m["peak_contact_force_N"] <= 55.0
    assert m["saturated_fraction"] <= 0.01
    assert m["contact_entries"] == 3


def test_paper_gains_fail_under_the_same_limits():
    """docs/realism.md: with Case 1's gains under all four limits the voltage stays at the limit (97 %
    of the samples under D28, 98 % under the 0.5 scheme, which also loses the force: 124 N RMS)."""
    m = cached_run("case1", LIMITS).metrics
    assert m["diverged"] or (m["saturated_fraction"] > 0.5 and m["max_abs_force_err_contact_N"] > 5.0)


def test_same_scenario_and_seed_give_bit_identical_outputs():
    ov = {"simulation.duration": 2.0, "sensors.q_noise_std": 1e-4, "sensors.force_noise_std": 0.5, "sensors.seed": 3}
    a = anic.run("case1", ov)
    anic.engine._COMPILED.clear()  # a fresh compilation too
    b = anic.run("case1", ov)
    for k in a.signals:
        assert np.array_equal(a.signals[k], b.signals[k], equal_nan=True), k
    for k in a.weights:
        assert np.array_equal(a.weights[k], b.weights[k]), k
    c = anic.run("case1", {**ov, "sensors.seed": 4})
    assert not np.array_equal(a.signals["F_meas"], c.signals["F_meas"])


def test_current_limit_is_simulated_and_effective():
    """``actuator.current_limit``: the drive stops |I| growing past I_max (inside the plant's RHS, so
    RK4 may overshoot by one step's worth, here < 1 %); without it the same run draws far more."""
    free = cached_run("case1", {"simulation.duration": 2.0}).signals
    lim = cached_run("case1", {"simulation.duration": 2.0, "actuator.current_limit": 4.0})
    assert np.max(np.abs(free["i"])) > 8.0  # the limit is binding in this run
    i = lim.signals["i"]
    assert np.max(np.abs(i)) <= 4.0 * 1.01
    assert np.mean(np.abs(i) >= 4.0 * 0.999) > 0.01  # and it is reached, not avoided
    assert not lim.metrics["diverged"]
