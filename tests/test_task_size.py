"""One notion of the task's size (issue 31, point 1): the metrics of the batched, in-loop path
(``simulate_metrics_batch``: Monte Carlo, tuning) are those of a run on every preset and on a user's
own 7-joint pose arm — the same metrics present (NaN in the batch where the run has None), the same
numbers. The pose/spatial decision is the task's (d and its kind), never the joint count n: a 7-joint
pose task (d = 6 < n) once lost its orientation metric in every batched path, planar3 (d = 2 < n = 3)
gained a t2 error of 0."""

from __future__ import annotations

import numpy as np
import pytest

import _user_arm7
import anic
from anic import metrics
from anic.engine import simulate_metrics_batch, stack

DURATION = 2.5  # s: the free-space window starts at 2 s
#: relative tolerance of the numbers: two differently compiled programs. On a redundant pose arm the
#: switching terms (rho z/|z|) amplify the rounding: measured on panda 1.3 % on rms_voltage_step_V,
#: <= 0.1 % on every other metric; the others agree to < 1e-5. What this test is about is which
#: metrics exist; tests/test_metrics.py pins the numbers to 1e-6 on case1.
REL = {"panda": 0.05, "arm7": 0.05}


def _check(r, rel=1e-5):
    batch = simulate_metrics_batch(stack([anic.build(r.config)]))
    for k in metrics.ONLINE_KEYS:
        a, b = r.metrics[k], float(np.asarray(batch[k])[0])
        if a is None:
            assert np.isnan(b), f"{k}: the run has none, the batch {b}"
        else:
            assert b == pytest.approx(a, rel=rel, abs=1e-9), k
    assert bool(np.asarray(batch["diverged"])[0]) == r.metrics["diverged"]


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["case1", "planar3", "puma3", "puma6", "panda"])
def test_the_batch_has_the_metrics_of_a_run_on_every_preset(preset):
    r = anic.run(preset, {"simulation.duration": DURATION})
    d = len(r.config["controller.Lambda_free"])
    assert (r.metrics["rms_orient_err_free_rad"] is not None) == (d == 6)
    assert (r.metrics["rms_pos_err_t2_free_m"] is not None) == (d >= 3)
    _check(r, REL.get(preset, 1e-5))


@pytest.mark.slow
def test_the_batch_has_the_metrics_of_a_run_on_an_own_7_joint_pose_arm(tmp_path):
    r = anic.run("puma3", {**_user_arm7.keys(tmp_path / "arm7.urdf"), "simulation.duration": DURATION})
    assert r.metrics["rms_orient_err_free_rad"] is not None and not r.metrics["not_regulating"]
    _check(r, REL["arm7"])


@pytest.mark.parametrize("d, kind", [(1, (1, False, False)), (2, (2, False, False)), (3, (3, False, True)), (6, (3, True, True))])
def test_task_kind_is_the_tasks(d, kind):
    assert metrics.task_kind(d) == kind
