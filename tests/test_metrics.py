"""Metric definitions: the numpy version (run directories) and the in-loop version
(Monte Carlo) must agree on the same run, including windows and divergence."""

from __future__ import annotations

import numpy as np
import pytest

import anic
from anic.engine import simulate_metrics_batch, stack
from anic.metrics import ONLINE_KEYS, contact_windows
from conftest import cached_run


@pytest.mark.parametrize("overrides", [
    {"simulation.duration": 10.0},
    {"simulation.duration": 10.0, "actuator.voltage_limit": 48.0},
    {"simulation.duration": 10.0, "actuator.delay_samples": 1},  # diverges at t = 0.19 s
])
def test_online_metrics_equal_the_recorded_ones(overrides):
    r = cached_run("case1", overrides)
    batch = simulate_metrics_batch(stack([anic.build(r.config)]))
    for k in ONLINE_KEYS:
        a, b = r.metrics[k], float(np.asarray(batch[k])[0])
        if a is None:
            assert np.isnan(b), k
        else:
            assert b == pytest.approx(a, rel=1e-9, abs=1e-12), k
    assert bool(np.asarray(batch["diverged"])[0]) == r.metrics["diverged"]


def test_contact_windows_start_half_a_second_after_each_entry():
    t = np.arange(0, 5, 0.001)
    c = ((t > 1) & (t < 2)) | (t > 3)
    w, entries = contact_windows(t, c.astype(float))
    np.testing.assert_allclose(entries, [1.001, 3.001], atol=1e-9)
    assert not w[(t > 1) & (t < 1.5)].any() and w[(t > 1.502) & (t < 2)].all()
    assert not w[(t > 2) & (t < 3.5)].any() and w[t > 3.502].all()
