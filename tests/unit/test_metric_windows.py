"""The metrics of ``metrics.json`` on synthetic signals whose every window holds a known error:
the offline (``metrics.compute``) and the in-loop (``metrics.online_*``) forms against values
computed by hand, and the windows pinned to docs/metrics.md."""

from __future__ import annotations

import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from anic import metrics

DOCS = pathlib.Path(__file__).resolve().parents[2] / "docs" / "metrics.md"
DT = 0.05
LIMIT = 48.0


def test_windows_are_those_of_docs_metrics_md():
    text = DOCS.read_text()
    assert "samples with the controller in free mode on every axis and t ≥ 2 s" in text
    assert "samples in contact mode at least 0.5 s after the latest contact entry" in text
    assert "**observer and actuator**: t ≥ 1 s" in text
    assert (metrics.FREE_AFTER_S, metrics.CONTACT_SETTLE_S, metrics.OBSERVER_AFTER_S) == (2.0, 0.5, 1.0)
    for key in metrics.METRICS:
        assert f"`{key}`" in text or key.rsplit("_", 2)[0] in text, key


def synthetic():
    """6 s at 50 ms. Errors: huge before the windows open, known constants inside them.

    contact (x) on [3.0, 4.5) s and again on [5.0, 5.3) s (too short to settle); free elsewhere."""
    t = np.round(np.arange(0, 6.0, DT), 10)
    n = t.size
    c = (((t >= 3.0) & (t < 4.5)) | ((t >= 5.0) & (t < 5.3))).astype(float)
    contact = np.stack([c, np.zeros(n)], 1)
    E = np.where((t < 2.0)[:, None], [5.0, -5.0], [0.003, -0.004])  # free window: |E| = 5 mm
    E[t == 2.0] = [0.03, -0.04]  # the window's first sample (t >= 2 s, inclusive)
    E[c > 0.5] = [0.0, 0.002]  # along the wall: y error 2 mm
    X = np.stack([np.full(n, 1.0), np.full(n, 0.5)], 1)
    settle = (t >= 3.5) & (t < 4.5)
    F_d = np.stack([np.full(n, 50.0), np.zeros(n)], 1)
    F_e = np.zeros((n, 2))
    F_e[c > 0.5, 0] = 40.0  # unsettled: 10 N error
    F_e[settle, 0] = 50.0 - np.where(np.arange(n)[settle] % 2 == 0, 0.3, -0.3)  # settled: ±0.3 N
    F_e[t == 4.0, 0] = 49.0  # the largest settled error: 1 N
    F_e[t == 3.5, 0] = 50.5  # the window's first sample (0.5 s after the entry, inclusive)
    late = t >= 1.0
    dq = np.full((n, 2), 0.5)
    dq_hat = dq - np.where(late[:, None], [0.03, 0.04], [7.0, 7.0])  # |e| = 0.05 rad/s after 1 s
    dq_hat[t == 1.0] = dq[t == 1.0] - [0.3, 0.4]  # the window's first sample (t >= 1 s, inclusive)
    i = np.full((n, 2), 2.0)
    i_hat = i - np.where(late[:, None], [1.2, 1.6], [9.0, 9.0])  # |e| = 2 A after 1 s
    u = np.tile([10.0, -20.0], (n, 1))
    u[t == 0.5] = [900.0, -900.0]  # before the window: neither the max nor a counted step
    u[t == 2.5] = [LIMIT, 3.0]  # one saturated sample, a step of 38 V there and back
    i_act = i.copy()
    i_act[t == 0.5] = [80.0, 0.0]  # before the window: not the max
    i_act[t == 2.0] = [-6.0, 2.0]
    i_hat[t == 2.0] = i_act[t == 2.0] - [1.2, 1.6]
    nn1 = np.full((n, 2), 0.1)
    nn1[3] = [-0.7, 0.0]
    nn2 = np.full((n, 2), -0.2)
    return dict(
        t=t,
        q=np.zeros((n, 2)),
        X_r=X + E,
        X=X,
        contact=contact,
        F_d=F_d,
        F_e=F_e,
        dq=dq,
        dq_hat=dq_hat,
        i=i_act,
        i_hat=i_hat,
        u=u,
        nn1=nn1,
        nn2=nn2,
    )


def expected():
    t = np.round(np.arange(0, 6.0, DT), 10)
    n_late = int(np.sum(t >= 1.0))
    n_free = int(np.sum((t >= 2.0) & ~((t >= 3.0) & (t < 4.5)) & ~((t >= 5.0) & (t < 5.3))))
    return {
        "rms_pos_err_free_m": np.sqrt(((n_free - 1) * 0.005**2 + 0.05**2) / n_free),
        "rms_pos_err_n_free_m": np.sqrt(((n_free - 1) * 0.003**2 + 0.03**2) / n_free),
        "rms_pos_err_t1_free_m": np.sqrt(((n_free - 1) * 0.004**2 + 0.04**2) / n_free),
        "rms_force_err_contact_N": np.sqrt((18 * 0.09 + 1.0 + 0.25) / 20),
        "max_abs_force_err_contact_N": 1.0,
        "rms_pos_err_t_contact_m": 0.002,
        "peak_contact_force_N": 50.5,
        "contact_time_s": 36 * DT,
        "contact_entries": 2,
        "rms_vel_obs_err_rad_s": np.sqrt(((n_late - 1) * 0.05**2 + 0.5**2) / n_late),
        "rms_current_obs_err_A": 2.0,
        "max_abs_voltage_V": LIMIT,
        "max_abs_current_A": 6.0,
        "rms_voltage_step_V": np.sqrt(2 * (38.0**2 + 23.0**2) / n_late),
        "saturated_fraction": 1 / n_late,
        "max_abs_nn1_N": 0.7,
        "max_abs_nn2_V": 0.2,
        "mean_abs_F_d_contact_N": 50.0,
    }


def test_offline_metrics_on_synthetic_signals():
    got = metrics.compute(synthetic(), voltage_limit=LIMIT)
    for k, v in expected().items():
        assert got[k] == pytest.approx(v, rel=1e-9), k
    assert got["diverged"] is False and got["diverged_at_s"] is None
    assert got["rms_pos_err_t2_free_m"] is None  # a planar task has one tangential axis
    assert got["not_regulating"] is False and got["regulation_problems"] == []
    assert metrics.compute(synthetic())["saturated_fraction"] == 0.0  # no limit: never saturated


@pytest.mark.parametrize(
    "change, why",
    [
        (dict(rms_force_err_contact_N=10.1), "force error RMS in contact, 10.1 N, exceeds 0.2 of the desired force 50 N"),
        (dict(rms_pos_err_free_m=0.0501), "free-space position error RMS, 50.1 mm, exceeds simulation.position_err_max = 50 mm"),
        (dict(max_abs_voltage_V=1200.0), "commanded 1.2e+03 V, beyond simulation.voltage_plausible = 1000 V"),
        (dict(diverged=True, diverged_at_s=0.09), "diverged at t = 0.090 s"),
    ],
)
def test_regulation_problems_say_why(change, why):
    """The rule of ``not_regulating`` at each boundary: a force error RMS above a fifth of the desired
    force, a free-space position error RMS above 50 mm, a voltage beyond the plausible one (only without
    an actuator limit), a divergence."""
    ok = dict(rms_force_err_contact_N=10.0, mean_abs_F_d_contact_N=50.0, rms_pos_err_free_m=0.05, max_abs_voltage_V=1000.0, diverged=False)
    assert metrics.regulation_problems(ok, 1000.0) == []  # at the boundaries: still regulating (> is the rule)
    got = metrics.regulation_problems({**ok, **change}, 1000.0)
    assert len(got) == 1 and why in got[0], got
    if "max_abs_voltage_V" in change:  # with an actuator limit the voltage is bounded by it, not judged
        assert metrics.regulation_problems({**ok, **change}, 1000.0, voltage_limit=48.0) == []


def _online(sig, limit):
    n = sig["t"].shape[0]
    recs = {k: jnp.asarray(v) for k, v in sig.items() if k != "t"}
    valid = jnp.asarray(np.isfinite(sig["q"]).all(axis=1))

    def body(acc, x):
        rec, t, ok = x
        if limit is None:
            return metrics.online_update(acc, rec, t, ok), None
        return metrics.online_update(acc, rec, t, ok, limit), None

    acc, _ = jax.lax.scan(body, metrics.online_init(2), (recs, jnp.asarray(sig["t"]), valid), length=n)
    return {k: float(v) for k, v in metrics.online_finalize(acc, DT).items()}


def test_online_metrics_on_synthetic_signals():
    got = _online(synthetic(), LIMIT)
    for k, v in expected().items():
        assert got[k] == pytest.approx(v, rel=1e-9), k
    assert _online(synthetic(), 0.0)["saturated_fraction"] == 0.0
    assert _online(synthetic(), None)["saturated_fraction"] == 0.0  # online_update's default: no limit
    # a limit of 1 V (every |u| >= 1 V after 1 s): both forms count every late sample
    assert _online(synthetic(), 1.0)["saturated_fraction"] == metrics.compute(synthetic(), voltage_limit=1.0)["saturated_fraction"] == 1.0


def test_a_run_shorter_than_every_window():
    sig = {k: v[:16] for k, v in synthetic().items()}  # 0.8 s: no free, contact or late window
    off, on = metrics.compute(sig, voltage_limit=LIMIT), _online(sig, LIMIT)
    for k in metrics.ONLINE_KEYS:
        if k in ("saturated_fraction", "contact_time_s", "contact_entries", "peak_contact_force_N", "max_abs_nn1_N", "max_abs_nn2_V"):
            continue
        assert off[k] is None and np.isnan(on[k]), k
    assert off["saturated_fraction"] == on["saturated_fraction"] == 0.0
    assert off["contact_time_s"] == on["contact_time_s"] == 0.0 and off["contact_entries"] == on["contact_entries"] == 0


def test_samples_after_a_divergence_are_left_out_and_empty_windows_are_none():
    sig = synthetic()
    t = sig["t"]
    bad = t >= 1.5  # diverged before the free-space and contact windows open
    for k in ("q", "X", "F_e", "u", "dq", "dq_hat", "i", "i_hat", "nn1", "nn2"):
        sig[k] = np.where(bad[:, None], np.nan, sig[k])
    sig["q"] = np.where(bad[:, None], np.nan, 0.0)
    got = metrics.compute(sig, diverged=True, diverged_at_s=1.5)
    assert got["rms_pos_err_free_m"] is None and got["rms_force_err_contact_N"] is None
    assert got["contact_time_s"] == 0.0 and got["diverged"] is True and got["diverged_at_s"] == 1.5
    n = int(np.sum((t >= 1.0) & (t < 1.5)))
    assert got["rms_vel_obs_err_rad_s"] == pytest.approx(np.sqrt(((n - 1) * 0.05**2 + 0.5**2) / n))  # 1.0 <= t < 1.5 only
    # in the loop the states are held after a divergence (finite records, flagged invalid)
    held = {k: (np.where(bad[:, None], 1e6, v) if k not in ("t", "q") else v) for k, v in sig.items()}
    on = _online(held, 0.0)
    assert np.isnan(on["rms_pos_err_free_m"]) and np.isnan(on["rms_force_err_contact_N"])
    assert got["max_abs_force_err_contact_N"] is None and np.isnan(on["max_abs_force_err_contact_N"])
    assert on["rms_vel_obs_err_rad_s"] == pytest.approx(got["rms_vel_obs_err_rad_s"])
    assert on["contact_time_s"] == 0.0


def test_divergence_time_is_reported_only_for_a_diverged_run():
    sig = synthetic()
    assert metrics.compute(sig, diverged=False, diverged_at_s=1.5)["diverged_at_s"] is None
    assert metrics.compute(sig, diverged=True, diverged_at_s=float("nan"))["diverged_at_s"] is None
    assert metrics.compute(sig, diverged=True, diverged_at_s=None)["diverged_at_s"] is None
    assert metrics.compute(sig, diverged=True, diverged_at_s=2.25)["diverged_at_s"] == 2.25


def test_a_run_that_starts_in_contact_enters_at_its_first_sample():
    sig = synthetic()
    sig["contact"] = np.zeros_like(sig["contact"])
    sig["contact"][:30, 0] = 1.0  # 0 ... 1.45 s
    off, on = metrics.compute(sig), _online(sig, 0.0)
    assert off["contact_entries"] == on["contact_entries"] == 1
    assert off["rms_force_err_contact_N"] is not None and on["rms_force_err_contact_N"] == pytest.approx(off["rms_force_err_contact_N"])
    assert off["contact_time_s"] == pytest.approx(30 * DT)


def test_windows_of_a_single_sample():
    """A window holding one sample is a valid window (RMS and max of that sample)."""
    sig = {k: v[:41] for k, v in synthetic().items()}  # 0 ... 2.0 s: the free window is the sample at 2.0 s
    off, on = metrics.compute(sig), _online(sig, 0.0)
    assert off["rms_pos_err_free_m"] == pytest.approx(0.05) and on["rms_pos_err_free_m"] == pytest.approx(0.05)
    sig = {k: v[:71] for k, v in synthetic().items()}  # 0 ... 3.5 s: the contact window is the sample at 3.5 s
    sig["u"][-1] = [LIMIT, 0.0]  # and saturated there
    off, on = metrics.compute(sig, voltage_limit=LIMIT), _online(sig, LIMIT)
    for k in ("rms_force_err_contact_N", "max_abs_force_err_contact_N"):
        assert off[k] == pytest.approx(0.5) and on[k] == pytest.approx(0.5), k
    sig = {k: v[:21] for k, v in synthetic().items()}  # 0 ... 1.0 s: one late sample
    sig["u"][-1] = [LIMIT, 0.0]
    off, on = metrics.compute(sig, voltage_limit=LIMIT), _online(sig, LIMIT)
    assert off["saturated_fraction"] == on["saturated_fraction"] == 1.0
    assert off["max_abs_voltage_V"] == on["max_abs_voltage_V"] == LIMIT


def test_runs_of_one_and_two_samples():
    sig = {k: v[:2] for k, v in synthetic().items()}
    sig["contact"][:, 0] = 1.0
    assert metrics.compute(sig)["contact_time_s"] == pytest.approx(2 * DT)
    one = {k: v[:1] for k, v in sig.items()}
    assert metrics.compute(one)["contact_time_s"] == 0.0  # one sample: no sample period to count
