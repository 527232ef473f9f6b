"""Gains designed from the model: ``controller.design = "auto"`` (issue 20, point 3; anic.scenario.design).

The rules are pinned as behaviour (what a change of the model does to each gain), the precedence of
written keys and of a base's gains written for another arm, the record in ``anic config``, and the
claim itself: every arm's first 50 s run with nothing but its model, within 10 mm / 1.5 N.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pinocchio", reason="pin (Pinocchio) not installed (pip install -e '.[test]')")

import anic  # noqa: E402
from _user_arm import keys as user_keys  # noqa: E402
from _user_arm import place  # noqa: E402
from anic.errors import ConfigError  # noqa: E402
from anic.scenario import design as D  # noqa: E402
from anic.scenario.resolve import load_scenario, resolve, to_toml  # noqa: E402


@pytest.fixture(scope="module")
def user(tmp_path_factory):
    """The user-trial arm as its user writes it: a file with ``base = "puma3"``, its own URDF, no gain."""
    d = tmp_path_factory.mktemp("user_arm")
    ks = place(user_keys(d / "user_arm.urdf"))
    lines = ['base = "puma3"']
    for k, v in ks.items():
        lines.append(f"{k!s} = {v!r}".replace("'", '"'))
    path = d / "user_arm.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


#: what the design sets: a preset without these is its arm with the design in place of its hand gains
DESIGNED_KEYS = (*D.DESIGNED, "controller.design")


def _bare(preset):
    """A preset's arm with the design in place of its hand-designed gains. The gains the design does not
    set stay as the preset writes them: the PUMA's force gain G = 6, tuned against its joint friction (with
    the default G = 1.8 the PUMA's table sees 2.1 N RMS, over this test's 1.5 N: the design has no rule for
    the force gain, a limit said in docs/own-arm.md). A scenario of *another* arm on such a base gets neither
    (arm_gains(), test_a_new_arm_gets_every_gain_from_its_model_not_from_its_base)."""
    return {k: v for k, v in load_scenario(preset).items() if k not in DESIGNED_KEYS}


def test_a_new_arm_gets_every_gain_from_its_model_not_from_its_base(user):
    cfg = resolve(user, {"simulation.duration": 1.0})
    assert cfg["controller.design"] == "auto"  # puma3's "manual" was written for the PUMA, not this arm
    assert cfg["controller.designed"] == list(D.DESIGNED)
    puma = resolve("puma3")
    assert cfg["controller.K_c1"] != puma["controller.K_c1"] and cfg["controller.K_c2"] != puma["controller.K_c2"]
    # nor the PUMA's hand-tuned force gain (a gain of the ANIC's contact law, written for the PUMA's friction)
    assert puma["controller.force_gain"] == 6.0 and cfg["controller.force_gain"] == anic.SCHEMA["controller.force_gain"].default
    # the rules, from the model the controller is told
    dt, L, R = cfg["simulation.dt"], np.array(cfg["plant.nominal.L"]), np.array(cfg["plant.nominal.R"])
    m = D.apparent_masses(cfg)
    w_v = D.CURRENT_POLE_DT / dt / D.SEPARATION
    close = {"rtol": 1e-3}  # the design rounds to four digits
    np.testing.assert_allclose(np.array(cfg["controller.K_c1"]) / m, w_v, **close)
    np.testing.assert_allclose((R + np.array(cfg["controller.K_c2"]) + cfg["controller.layer_gain2"]) / L * dt, D.CURRENT_POLE_DT, **close)
    np.testing.assert_allclose(cfg["controller.Lambda_free"], w_v / D.POSITION_SEPARATION, **close)
    normal = anic.SCHEMA["controller.Lambda_contact"].default[0]  # the force loop's, kept
    np.testing.assert_allclose(cfg["controller.Lambda_contact"], [normal] + [w_v / D.POSITION_SEPARATION] * 2, **close)
    assert cfg["controller.layer_gain1"] == pytest.approx(w_v * m.min(), rel=1e-3)
    assert cfg["baselines.lambda_ref"] == pytest.approx(m[0], rel=1e-3)
    g1, g2, g3 = cfg["observer.gains"]
    w_o = g3 ** (1 / 3)
    assert (g1, g2) == pytest.approx((3 * w_o, 3 * w_o**2)) and w_o == pytest.approx(D.OMEGA_O)


def test_the_apparent_mass_is_what_the_arm_answers_a_push_with(user):
    """m_k = F / a_k: push the nominal arm at rest along task axis k (through Jᵀ) and read its acceleration
    from its forward dynamics (a different code path from the design's J M⁻¹ Jᵀ)."""
    from anic.scenario.parts import nominal
    from anic.world.robots.base import forward_dynamics

    cfg = resolve(user, {"simulation.duration": 1.0})
    r = nominal(cfg).robot
    q = np.asarray(cfg["initial.q"])
    J = np.asarray(r.jacobian(q))
    zero = np.zeros_like(q)
    rest = np.asarray(forward_dynamics(r, q, zero, zero))  # gravity alone
    for k, m_k in enumerate(D.apparent_masses(cfg)):
        F = np.zeros(J.shape[0])
        F[k] = 10.0  # N
        ddq = np.asarray(forward_dynamics(r, q, zero, J.T @ F)) - rest
        assert 10.0 / (J @ ddq)[k] == pytest.approx(m_k, rel=1e-9)


def test_what_0_7_ran_on_this_arm_diverges_and_the_design_does_not(user):
    """0.7 gave this arm its base's gains, puma3's hand design: it diverges within 0.1 s (the issue's
    first run diverged at 0.09 s). The design's first 0.5 s run does not (and stays below 100 V)."""
    puma = {k: v for k, v in load_scenario("puma3").items() if k in DESIGNED_KEYS}
    m = anic.run(user, {"simulation.duration": 0.5, **puma}).metrics
    assert m["diverged"] and m["diverged_at_s"] < 0.1
    r = anic.run(user, {"simulation.duration": 0.5})
    assert not r.metrics["diverged"] and np.abs(np.asarray(r.signals["u"])).max() < 100.0


def test_each_rule_follows_the_model(user):
    base = resolve(user, {"simulation.duration": 1.0})
    heavy = resolve(user, {"simulation.duration": 1.0, "plant.nominal.rotor_inertia": [400e-6] * 3})
    assert all(h > b for h, b in zip(heavy["controller.K_c1"], base["controller.K_c1"], strict=True))  # more inertia: more gain
    assert heavy["controller.K_c2"] == base["controller.K_c2"]  # the current loop knows no inertia
    fast = resolve(user, {"simulation.duration": 1.0, "simulation.dt": 5e-4})
    np.testing.assert_allclose(fast["controller.K_c1"], 2 * np.array(base["controller.K_c1"]), rtol=1e-3)  # twice the sample rate
    assert all(f > b for f, b in zip(fast["controller.K_c2"], base["controller.K_c2"], strict=True))
    slow_motor = resolve(user, {"simulation.duration": 1.0, "plant.nominal.L": [8e-3] * 3})
    assert all(s > b for s, b in zip(slow_motor["controller.K_c2"], base["controller.K_c2"], strict=True))
    # a motor too fast for the sample period: the current loop's gain stays at its floor, not below
    low = resolve(user, {"simulation.duration": 1.0, "plant.nominal.L": [1e-3] * 3})
    assert low["controller.K_c2"] == [D.K_C2_MIN] * 3


def test_written_keys_win_and_a_base_of_the_same_arm_keeps_its_gains(user, tmp_path):
    cfg = resolve(user, {"simulation.duration": 1.0, "controller.K_c1": 900.0, "controller.design": "auto"})
    assert cfg["controller.K_c1"] == [900.0] * 3 and "controller.K_c1" not in cfg["controller.designed"]
    assert "controller.K_c2" in cfg["controller.designed"]
    gains = {
        "controller.K_c1": 900.0,
        "controller.K_c2": 3.0,
        "controller.Lambda_free": 10.0,
        "controller.Lambda_contact": [0.1, 10.0, 10.0],
    }
    manual = resolve(user, {"simulation.duration": 1.0, "controller.design": "manual", **gains})
    assert manual["controller.designed"] == [] and manual["controller.rho_c1"] == anic.SCHEMA["controller.rho_c1"].default
    # without the design a 3-joint arm must size the per-joint gains itself (the schema's are the paper arm's)
    with pytest.raises(ConfigError, match=r"must have 3 numbers, one per"):
        resolve(user, {"simulation.duration": 1.0, "controller.design": "manual", "controller.K_c1": 900.0})
    # a scenario on puma3 that keeps the PUMA keeps its hand gains
    same = tmp_path / "same.toml"
    same.write_text('base = "puma3"\n[force]\nF_d = 15.0\n')
    kept = resolve(same)
    assert kept["controller.design"] == "manual" and kept["controller.K_c1"] == resolve("puma3")["controller.K_c1"]
    assert kept["controller.force_gain"] == 6.0


def test_a_urdf_arm_without_a_base_is_told_what_to_give(tmp_path):
    """A URDF scenario of 3 joints that writes no motors stops on the first per-joint default (the paper's two
    motors) with a line that says so and what to do."""
    urdf = Path(anic.__file__).parent / "world" / "robots" / "data" / "puma560_3.urdf"
    f = tmp_path / "bare.toml"
    f.write_text(f'[robot]\nurdf = "{urdf}"\nend_effector = "tool0"\n')
    with pytest.raises(ConfigError) as e:
        resolve(f)
    msg = str(e.value)
    assert "must have 3 numbers" in msg and "two-link arm" in msg and "base = " in msg and "\n" not in msg


def test_the_papers_arm_keeps_table1_unless_asked():
    cfg = resolve("case1")
    assert cfg["controller.design"] == "manual" and cfg["controller.designed"] == []
    assert cfg["controller.K_c1"] == [500.0, 500.0]
    auto = resolve("case1", {"controller.design": "auto"})
    assert auto["controller.designed"] == list(D.DESIGNED)
    assert auto["controller.K_c1"] == pytest.approx(list(150.0 * D.apparent_masses(auto)), rel=1e-3)


def test_config_marks_the_designed_keys_and_a_saved_scenario_reproduces_them(user, tmp_path):
    cfg = resolve(user, {"simulation.duration": 1.0})
    text = to_toml(cfg)
    k_c1 = next(line for line in text.splitlines() if line.startswith("K_c1 = "))
    assert "DESIGNED" in k_c1
    assert "DESIGNED" not in next(line for line in text.splitlines() if line.startswith("force_gain = "))
    saved = tmp_path / "saved.toml"
    saved.write_text(text)
    again = resolve(saved)
    assert again == cfg  # every value, and the record of what was designed


def test_anic_tune_starts_from_the_design(user):
    from anic.scenario.specs import parse_dimension
    from anic.studies.tune import start

    cfg = resolve(user, {"simulation.duration": 1.0})
    d = parse_dimension("controller.K_c1*=[0.1, 10]")
    assert start(d, cfg) == 1.0  # a factor on the scenario's value: the search's centre is the designed gain


# --------------------------------------------------------------------------- the claim: first runs


def _first_run(source, overrides):
    m = anic.run(source, {"simulation.duration": 50.0, **overrides}).metrics
    return m


@pytest.mark.slow
@pytest.mark.parametrize("arm", ["user", "light_arm", "puma3", "puma6", "panda"])
def test_every_arm_runs_its_first_50_s_on_the_design_alone(arm, user):
    """No gain written: the user-trial arm as its user wrote it, and each preset's arm without its hand gains.
    Bounds of issue 20: no divergence, free-space position RMS within 10 mm, force RMS in contact within 1.5 N."""
    if arm == "user":
        m = _first_run(user, {})
    else:
        m = _first_run(None, {**_bare(arm), "controller.design": "auto"})
    assert not m["diverged"] and not m["not_regulating"] and m["contact_entries"] >= 1, m
    assert m["rms_pos_err_free_m"] <= 0.010 and m["rms_force_err_contact_N"] <= 1.5, m
    if m["rms_orient_err_free_rad"] is not None:
        assert m["rms_orient_err_free_rad"] <= math.radians(2.0), m
    assert m["max_abs_voltage_V"] <= 300.0, m
