"""The practitioner's baselines of :mod:`anic.control.baselines` on Case 1 (10 s: one contact phase,
t ≈ 3.7–6.8 s), run through the unchanged engine.

Bounds are ours, set with a margin of about 1.5× over what the default gains give on this
10-s run (measured: ImpedanceCT 4.0 mm / 1.30 N RMS / 3.2 N max / 95 V; HybridPI
4.7 mm / 1.17 N / 3.2 N / 45 V; both under 1.3 V RMS voltage change per sample).

The ANIC fed by the HGO is *not* a working pairing with the paper's gains: it leaves the
bounded region at t ≈ 0.8 s (K_c1 = 500 N s/m asks for a velocity loop of hundreds of rad/s,
which only the model-based NAO's lag-free estimate supports). The test pins that, and checks
that with K_c1 lowered to 10 N s/m it runs and regulates, with looser bounds.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import anic
from anic.control import baselines as B
from anic.control.blocks import ControlInputs, ObserverInputs

DURATION = 10.0


def kind(cfg, name):
    """The model of ``controller.kind = name`` on the scenario ``cfg``."""
    return anic.build({**cfg, "controller.kind": name})


def blocks(cfg, name):
    m = kind(cfg, name)
    return m.controller, m.observer


def _metrics(m):
    sig, weights, diverged, t_div, _ = anic.simulate(m)
    s = {k: np.asarray(v) for k, v in sig.items()}
    met = anic.compute_metrics(s, bool(diverged), float(t_div))
    return met, s, {k: np.asarray(v) for k, v in weights.items()}


def _finite(met):
    return all(v is None or isinstance(v, (bool, int, list)) or math.isfinite(v) for v in met.values())


@pytest.fixture(scope="module")
def cfg10():
    return anic.resolve("case1", {"simulation.duration": DURATION})


@pytest.fixture(scope="module")
def runs(cfg10):
    return {name: _metrics(kind(cfg10, name)) for name in ("impedance_ct", "hybrid_pi")}


# (name, free-space RMS position error [m], RMS force error [N], max force error [N], max |u| [V])
BOUNDS = [
    ("impedance_ct", 0.006, 2.0, 5.0, 200.0),
    ("hybrid_pi", 0.007, 2.0, 5.0, 200.0),
]


@pytest.mark.parametrize("name, pos, force, force_max, volt", BOUNDS)
def test_baseline_tracks_and_regulates_case1(runs, name, pos, force, force_max, volt):
    met, s, _ = runs[name]
    assert not met["diverged"] and _finite(met)
    assert met["contact_entries"] == 1
    assert 2.8 <= met["contact_time_s"] <= 3.4
    assert met["rms_pos_err_free_m"] <= pos
    assert met["rms_force_err_contact_N"] <= force
    assert met["max_abs_force_err_contact_N"] <= force_max
    assert met["rms_pos_err_t_contact_m"] <= 0.004  # y still follows the path along the wall
    assert met["peak_contact_force_N"] <= 70.0  # entry overshoot of at most 20 N
    assert met["max_abs_voltage_V"] <= volt
    assert met["rms_voltage_step_V"] <= 3.0  # no chatter
    assert met["rms_vel_obs_err_rad_s"] <= 0.15  # the HGO's lag only
    # the free-space error after the initial transient is millimetres everywhere, not just on average
    free = (s["contact"][:, 0] < 0.5) & (s["t"] >= 2.0) & (s["t"] < 3.6)
    assert np.max(np.linalg.norm(s["X_r"][free] - s["X"][free], axis=1)) <= 0.01


@pytest.mark.parametrize("name", ["impedance_ct", "hybrid_pi"])
def test_baseline_blocks_keep_the_engine_interface(runs, cfg10, name):
    ctrl, obs = blocks(cfg10, name)
    assert isinstance(ctrl, anic.Controller) and isinstance(obs, anic.Observer)
    n = 2
    cs = ctrl.init(n)
    os_ = obs.init(jnp.asarray(cfg10["initial.q"]))
    z = jnp.zeros(n)
    est = obs.estimate(os_)
    _, u, out = ctrl.step(cs, ControlInputs(X_r=z + 1.0, dX_r=z, F_d=z.at[0].set(50.0), q=est.q, dq_hat=z, i_hat=z, F_e=z, dt=1e-3))
    assert set(out) == {"contact", "F_ref", *type(ctrl).SIGNALS} and u.shape == (n,)
    _, o = obs.step(os_, ObserverInputs(q=est.q, u=u, F_e=z, dt=1e-3))
    assert o == {}
    # no networks: no weights are recorded, no network metric is reported, no padded signal is recorded
    met, s, weights = runs[name]
    assert set(weights) == {"t"} and met["max_abs_nn1_N"] is None and met["max_abs_nn2_V"] is None
    assert "nn1" not in s and "z1" not in s and "I_ref" in s


def test_impedance_force_does_not_need_the_wall_stiffness(cfg10):
    """Gains designed for K_e = 1600 N/m on the 2000 N/m wall: the force still settles at F_d."""
    wrong = dict(cfg10, **{"environment.K_e": 1600.0})
    ctrl, obs = blocks(wrong, "impedance_ct")
    ctrl = ctrl.replace(wall=blocks(cfg10, "impedance_ct")[0].wall)  # only the gains are designed for the wrong K_e
    met, _, _ = _metrics(kind(cfg10, "impedance_ct").replace(controller=ctrl, observer=obs))
    assert not met["diverged"]
    assert met["rms_force_err_contact_N"] <= 2.5


def test_anic_with_hgo_diverges_with_the_papers_gains(cfg10):
    met, _, _ = _metrics(kind(cfg10, "anic_hgo"))
    assert met["diverged"] and met["diverged_at_s"] < 2.0


def test_anic_with_hgo_runs_with_a_lower_velocity_gain(cfg10):
    """K_c1 = 10 N s/m (instead of 500): bounded, tracks to ~2 cm and regulates to ~5 N
    (measured 17 mm, 4.7 N RMS, 10.5 N max, 31 V on this 10-s run). The force integral of D25 needs
    k_I below K_c1/m_x (the contact loop's Routh bound): with K_c1 = 10 it is switched off (at
    k_I = 20 1/s this run reaches 97 N RMS; docs/paper-deviations.md, D25)."""
    cfg = dict(cfg10, **{"controller.K_c1": [10.0, 10.0], "controller.force_integral": 0.0})
    met, _, _ = _metrics(kind(cfg, "anic_hgo"))
    assert not met["diverged"] and _finite(met)
    assert met["contact_entries"] == 1
    assert met["rms_pos_err_free_m"] <= 0.03
    assert met["rms_force_err_contact_N"] <= 7.0
    assert met["max_abs_force_err_contact_N"] <= 16.0
    assert met["max_abs_voltage_V"] <= 200.0


def _run_observer(obs, q_fn, u_fn, plant_motor, n_steps, dt, q0):
    """Drive the observer with the samples q(t_k) and an exact armature I' = (u - R I - K_B q')/L."""

    def body(carry, k):
        s, i = carry
        t = k * dt
        q, dq = jax.jvp(q_fn, (t,), (jnp.ones_like(t),))
        u = u_fn(t)
        s2, _ = obs.step(s, ObserverInputs(q=q, u=u, F_e=jnp.zeros(2), dt=dt))
        # the current is the exact solution of the armature ODE over one sample (u, q' ~ constant)
        a = jnp.exp(-plant_motor.R * dt / plant_motor.L)
        i_inf = (u - plant_motor.K_B * dq) / plant_motor.R
        i2 = i_inf + (i - i_inf) * a
        return (s2, i2), (s.x2 - dq, s.x3 - i, dq)

    s0 = obs.init(q0)
    (_, _), (e2, e3, dq) = jax.lax.scan(body, (s0, jnp.zeros(2)), jnp.arange(n_steps))
    return np.asarray(e2), np.asarray(e3)


def test_hgo_converges_on_an_exact_model(cfg10):
    """Constant velocity and constant voltage, motor = nominal model: x̂2 → q̇ and x̂3 → I
    (errors below 1e-6 of their initial size after 0.5 s); a sinusoid leaves only the lag
    x̃2 ≈ (a1 ε / a2) q̈, bounded here by its steady-state amplitude."""
    _, obs = blocks(cfg10, "impedance_ct")
    dt = 1e-3
    q0 = jnp.asarray(cfg10["initial.q"])
    v = jnp.array([0.5, -0.8])
    e2, e3 = _run_observer(obs, lambda t: q0 + v * t, lambda t: jnp.array([12.0, -7.0]), obs.motor, 1000, dt, q0)
    k = 500
    assert np.max(np.abs(e2[k:])) <= 1e-6 * np.max(np.abs(e2[0]))
    assert np.max(np.abs(e3[k:])) <= 1e-6 * 5.0  # I is a few A here
    # sinusoid q = A sin(w t): steady lag amplitude ≈ a1 ε A w² / a2 (the estimate's ω ≪ 1/ε)
    A, w = 0.3, 2.0
    e2s, _ = _run_observer(obs, lambda t: q0 + A * jnp.sin(w * t), lambda t: jnp.zeros(2), obs.motor, 3000, dt, q0)
    lag = float(obs.a1 * obs.eps / obs.a2) * A * w**2
    assert np.max(np.abs(e2s[1000:])) <= 1.2 * lag + 1e-3


def test_baselines_design_keys_set_the_gains_and_default_to_the_documented_constants():
    """The baselines.* keys (tuned by `anic tune`) reach every gain through the pole placement; their
    defaults are the module's documented constants, so the hand designs are unchanged."""
    from anic.scenario.schema import SCHEMA

    assert SCHEMA["baselines.force_pole"].default == B.IMPEDANCE_FORCE_POLE == B.HYBRID_FORCE_POLE
    assert SCHEMA["baselines.current_bandwidth"].default == B.CURRENT_BANDWIDTH
    assert SCHEMA["baselines.hgo_pole"].default == pytest.approx(1 / B.HGO_EPS)
    assert SCHEMA["baselines.lambda_ref"].default == B.HYBRID_LAMBDA_REF
    cfg = anic.resolve("case1")
    imp, hgo = blocks(cfg, "impedance_ct")
    pf, K_e = 15.0, 2000.0
    assert np.allclose(imp.M_d, K_e / (3 * pf**2)) and np.allclose(imp.K_d, 3 * 10.0**2 * imp.M_d)  # pole 0 -> Lambda_free = 10
    assert float(hgo.eps) == pytest.approx(1 / 60)
    c2 = anic.resolve(
        "case1",
        {
            "baselines.pole": 4.0,
            "baselines.force_pole": 30.0,
            "baselines.current_bandwidth": 600.0,
            "baselines.hgo_pole": 120.0,
            "baselines.lambda_ref": 0.8,
        },
    )
    imp2, hgo2 = blocks(c2, "impedance_ct")
    assert np.allclose(imp2.M_d, K_e / (3 * 30.0**2)) and np.allclose(imp2.K_d, 3 * 4.0**2 * imp2.M_d)
    assert np.allclose(imp2.K_fi, 10.0) and float(hgo2.eps) == pytest.approx(1 / 120)
    m = anic.resolve("case1")
    assert np.allclose(imp2.K_pI, 2 * 600 * m["plant.nominal.L"][0] - m["plant.nominal.R"][0])
    hyb2, _ = blocks(c2, "hybrid_pi")
    w2 = K_e / 0.8
    assert np.allclose(hyb2.K_pf, 3 * 30.0**2 / w2 - 1) and np.allclose(hyb2.k_p, 3 * 4.0**2)


def test_controller_kind_builds_the_baseline_for_run():
    """controller.kind (written by anic tune into a tuned baseline's scenario) makes build() and so
    anic run / montecarlo / tune use that closed loop; compare still names its entries itself."""
    from anic.studies.compare import ENTRIES, entries

    cfg = anic.resolve("case1", {"controller.kind": "hybrid_pi", "simulation.duration": 0.01})
    m = anic.build(cfg)
    assert isinstance(m.controller, B.HybridPI) and isinstance(m.observer, B.HighGainObserver) and m.measured_current
    assert isinstance(anic.build({**cfg, "controller.kind": "anic_hgo"}).observer, B.HighGainObserver)
    with pytest.raises(anic.ConfigError, match="ablation"):
        anic.build(cfg, robust=False)
    c, m_anic = ENTRIES["anic"].make({**cfg, "controller.kind": "anic"})
    assert not isinstance(m_anic.controller, B.HybridPI)
    with pytest.raises(anic.ConfigError, match="controller.kind"):
        anic.resolve("case1", {"controller.kind": "pid"})
    # every registered controller is an entry of compare, under its name
    assert set(anic.CONTROLLERS) - {"anic"} <= set(entries()) and "anic" in ENTRIES
