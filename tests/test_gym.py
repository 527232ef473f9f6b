"""anic/Contact-v0 (anic.envs): tested as its users test it (Gymnasium's checker, equivalence with
``anic run``, seeding, random policies, bad actions) and against the engine's own numbers."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import anic  # noqa: E402  (registers anic/Contact-v0)
from anic.envs import ContactEnv, ContactVectorEnv, ResidualANIC  # noqa: E402
from anic.metrics import CONTACT_SETTLE_S, FREE_AFTER_S, OBSERVER_AFTER_S  # noqa: E402

SHORT = {"simulation.duration": 5.0}  # s: through the first contact of Case 1 (the reference meets the wall at 3.7 s)
#: sensors and drive as a real arm has them: noise, force filter, a 1-sample delay, a voltage limit (the
#: encoder's quantisation is tested apart: 1e-16 apart, two compiled programs can round a q to neighbouring counts)
REAL = {
    **SHORT,
    "sensors.q_noise_std": 1e-5,
    "sensors.force_noise_std": 0.05,
    "sensors.force_filter_tau": 0.002,
    "actuator.delay_samples": 1,
    "actuator.voltage_limit": 300.0,
}


def _signals(cfg):
    return jax.tree_util.tree_map(np.asarray, anic.simulate(anic.build(cfg))[0])


def _episode(env, policy, seed=0):
    obs, info = env.reset(seed=seed)
    rec = {"obs": [obs], "u": [], "r": [], "info": []}
    done = False
    while not done:
        obs, r, term, trunc, info = env.step(policy(obs))
        rec["obs"].append(obs)
        rec["u"].append(info["u"])
        rec["r"].append(r)
        rec["info"].append(info)
        done = term or trunc
    rec["terminated"], rec["truncated"] = term, trunc
    return rec


@pytest.fixture(scope="module")
def short_env():
    return ContactEnv("case1", **SHORT)


def test_make_registers_the_id_and_gymnasiums_checker_passes():
    env = gymnasium.make("anic/Contact-v0", scenario="case1", **{"simulation.duration": 0.2})
    assert env.spec.id == "anic/Contact-v0" and isinstance(env.unwrapped, ContactEnv)
    from gymnasium.utils.env_checker import check_env

    check_env(env.unwrapped, skip_render_check=True)  # raises on any failed check
    residual = ResidualANIC(gymnasium.make("anic/Contact-v0", scenario="case1", **{"simulation.duration": 0.2}))
    check_env(residual.unwrapped, skip_render_check=True)


def test_driving_it_with_the_realtime_controller_reproduces_anic_run(short_env):
    """The environment stepped with RealtimeController's voltages (from the observations only) gives
    ``anic run``'s voltages, positions and measured forces to 1e-9 of their scale."""
    cfg = anic.resolve("case1", SHORT)
    sig = _signals(cfg)
    ctrl = anic.RealtimeController(cfg)
    ctrl.reset()
    rec = _episode(short_env, lambda o: ctrl.step(o["q"], o["F_e"]))
    assert rec["truncated"] and not rec["terminated"] and len(rec["u"]) == short_env.n_steps
    u = np.array(rec["u"])
    q = np.array([o["q"] for o in rec["obs"][:-1]])
    F = np.array([o["F_e"] for o in rec["obs"][:-1]])
    X_r = np.array([o["X_r"] for o in rec["obs"][:-1]])
    assert np.max(np.abs(u - sig["u"])) <= 1e-9 * np.max(np.abs(sig["u"]))
    assert np.max(np.abs(q - sig["q"])) <= 1e-9
    assert np.max(sig["F_meas"][:, 0]) > 5.0  # the run reached the wall
    assert np.max(np.abs(F - sig["F_meas"])) <= 1e-9 * np.max(np.abs(sig["F_meas"]))
    np.testing.assert_allclose(X_r, sig["X_r"], rtol=0, atol=1e-12)


def test_the_return_is_the_per_sample_form_of_the_tuners_objective(short_env):
    """The episode's return, recomputed with numpy from ``anic run``'s signals by the documented formula,
    with the windows of the run's own metrics (the ANIC's recorded contact mode: the reward's rule is its D29 rule)."""
    cfg = anic.resolve("case1", SHORT)
    sig = _signals(cfg)
    env = ResidualANIC(ContactEnv("case1", **SHORT))
    rec = _episode(env, lambda o: np.zeros(2))
    t, N = sig["t"], len(sig["t"])
    inside = sig["contact"][:, 0] > 0.5
    entry = np.maximum.accumulate(np.where(inside & ~np.r_[False, inside[:-1]], t, -np.inf))
    free = (sig["contact"] < 0.5).all(axis=1) & (t >= FREE_AFTER_S)
    settled = inside & (t - entry >= CONTACT_SETTLE_S)
    late = t >= OBSERVER_AFTER_S
    du2 = np.r_[0.0, np.sum(np.diff(sig["u"], axis=0) ** 2, axis=1)]
    e2 = np.sum((sig["X_r"] - sig["X"]) ** 2, axis=1)
    f2 = (sig["F_d"][:, 0] - sig["F_e"][:, 0]) ** 2
    cost = free * e2 / cfg["montecarlo.success_pos_m"] ** 2 + settled * f2 / cfg["montecarlo.success_force_N"] ** 2 + 0.1 * late * du2
    assert settled.sum() > 500 and free.sum() > 1000
    np.testing.assert_allclose(np.array(rec["r"]), -cost / N, rtol=1e-7, atol=1e-15)
    terms = {k: np.array([i["reward_terms"][k] for i in rec["info"]]) for k in anic.envs.core.REWARD_TERMS}
    np.testing.assert_allclose(terms["force"], -1.0 * settled * f2 / cfg["montecarlo.success_force_N"] ** 2 / N, rtol=1e-7, atol=1e-15)
    np.testing.assert_allclose(terms["chatter"], -0.1 * late * du2 / N, rtol=1e-7, atol=1e-15)
    assert np.all(terms["orientation"] == 0) and np.all(terms["voltage_excess"] == 0)  # a 2-D task; no voltage limit
    np.testing.assert_allclose(sum(terms.values()), rec["r"], rtol=1e-12, atol=1e-18)
    # the ANIC does far better than holding the motors at 0 V
    zero = _episode(short_env, lambda o: np.zeros(2))
    assert sum(zero["r"]) < 100 * sum(rec["r"]) < 0


def test_residual_zero_action_is_the_controller_with_real_sensors_and_drive():
    """ResidualANIC with zero action gives ``anic run``'s voltages with noise, quantisation, the force
    filter, a delay and a voltage limit on: the sensor and drive models are the engine's; the
    controller's part of the voltage is in info. The encoder: observed q on its counts."""
    cfg = anic.resolve("case1", REAL)
    sig = _signals(cfg)
    env = ResidualANIC(gymnasium.make("anic/Contact-v0", scenario="case1", **REAL))
    rec = _episode(env, lambda o: np.zeros(2))
    u = np.array(rec["u"])
    assert np.max(np.abs(u - sig["u"])) <= 1e-9 * np.max(np.abs(sig["u"]))
    F = np.array([o["F_e"] for o in rec["obs"][:-1]])
    assert np.max(np.abs(F - sig["F_meas"])) <= 1e-9 * np.max(np.abs(sig["F_meas"]))
    assert np.std(np.diff(F[:3000, 1])) > 0  # the noise is there
    # the voltage-excess term counts the saturated samples after the first second (at the limit, none beyond it)
    t = np.arange(len(u)) * 1e-3
    sat = (t >= 1.0) & np.any(np.abs(u) >= 300.0 * (1 - 1e-9), axis=1)
    assert sat.sum() > 10
    excess = np.array([i["reward_terms"]["voltage_excess"] for i in rec["info"]])
    np.testing.assert_allclose(excess, -1.0 * sat / len(u), rtol=1e-12, atol=1e-18)
    # the delay: the applied voltage is the controller's of the sample before
    u_model = np.array([i["u_model"] for i in rec["info"]])
    np.testing.assert_allclose(u[1:], np.clip(u_model[:-1], -300, 300), rtol=0, atol=1e-12)
    # a residual adds to the controller's voltage
    env.reset(seed=0)
    _, _, _, _, info0 = env.step(np.zeros(2))
    env.reset(seed=0)
    _, _, _, _, info1 = env.step(np.array([0.5, -0.25]))
    np.testing.assert_allclose(info1["u_model"], info0["u_model"], rtol=0, atol=0)  # the delay holds 0 V at sample 0
    assert np.array_equal(info1["u"], np.zeros(2))
    _, _, _, _, info2 = env.step(np.array([0.5, -0.25]))
    np.testing.assert_allclose(info2["u"], np.clip(info1["u_model"] + [0.5, -0.25], -300, 300), rtol=0, atol=1e-12)
    # the encoder: the observed q lies on its counts, within half a count of the arm's q
    enc = ContactEnv("case1", **{"simulation.duration": 0.2, "sensors.encoder_counts": 4096})
    step = 2 * np.pi / 4096
    o, _ = enc.reset(seed=0)
    for _ in range(100):
        o, *_ = enc.step(np.array([3.0, -2.0]))
    q = np.asarray(enc.state.plant.q)
    np.testing.assert_allclose(o["q"] / step, np.round(o["q"] / step), rtol=0, atol=1e-9)
    assert np.all(np.abs(o["q"] - q) <= step / 2 + 1e-12) and np.any(o["q"] != q)


def test_seeded_randomisation_draws_one_monte_carlo_plant_per_episode():
    env = ContactEnv("case1", randomize=True, **{"simulation.duration": 0.3})
    a = [env.reset(seed=3)[0]["q"] for _ in range(1)] + [None]
    draw3, m3 = env.draw, env.model
    a[1] = env.reset(seed=3)[0]["q"]
    assert env.draw == draw3 and np.array_equal(a[0], a[1])  # the same seed, the same plant and start
    np.testing.assert_array_equal(np.asarray(env.model.plant.motor.R), np.asarray(m3.plant.motor.R))
    env.reset(seed=4)
    assert env.draw != draw3 and not np.array_equal(np.asarray(env.model.plant.motor.R), np.asarray(m3.plant.motor.R))
    # a chosen draw is run i of `anic montecarlo` (the same sampler)
    from anic.scenario.specs import parse_spec
    from anic.studies.batch import prepare

    env.reset(options={"draw": 17})
    cfg = env.cfg
    mc = prepare(cfg, [parse_spec(s) for s in cfg["montecarlo.perturb"]], cfg["montecarlo.seed"], 17).model
    np.testing.assert_array_equal(np.asarray(env.model.plant.motor.R), np.asarray(mc.plant.motor.R))
    np.testing.assert_array_equal(np.asarray(env.model.q0), np.asarray(mc.q0))
    with pytest.raises(anic.ArgumentError, match="draw"):
        ContactEnv("case1", **{"simulation.duration": 0.3}).reset(options={"draw": 1})


def test_random_policies_run_whole_episodes_and_divergence_ends_one():
    env = gymnasium.make("anic/Contact-v0", scenario="case1", **{"simulation.duration": 0.5})
    env.action_space.seed(0)
    for seed in range(2):
        rec = _episode(env, lambda o: env.action_space.sample(), seed=seed)
        assert rec["terminated"] or rec["truncated"]
        assert np.all(np.isfinite(rec["r"])) and all(np.all(np.isfinite(o["q"])) for o in rec["obs"])
    # 1000 V held on both motors drives the arm beyond simulation.max_state: terminated, with the tuner's penalty
    env = ContactEnv("case1", **{"simulation.duration": 5.0, "simulation.max_state": 50.0})
    rec = _episode(env, lambda o: np.full(2, 1000.0))
    assert rec["terminated"] and not rec["truncated"] and len(rec["r"]) < env.n_steps
    t = rec["info"][-1]["diverged_at_s"]
    assert rec["r"][-1] < -1000.0 * (2 - t / 5.0) * 0.999
    assert all(np.all(np.isfinite(v)) for v in rec["obs"][-1].values())  # the states are held, not NaN
    with pytest.raises(anic.ArgumentError, match="reset"):
        env.step(np.zeros(2))


@pytest.mark.parametrize(
    "action, match", [(np.zeros(3), "expected 2 armature voltages"), (np.array([0.0, np.nan]), "finite"), ([[1.0, 2.0]], "shape")]
)
def test_bad_actions_are_refused_by_name(short_env, action, match):
    short_env.reset(seed=0)
    with pytest.raises(anic.ArgumentError, match=match) as e:
        short_env.step(action)
    assert "`action`" in str(e.value)


def test_out_of_box_actions_are_clipped_to_the_documented_bound():
    env = ContactEnv("case1", **{"simulation.duration": 0.1})
    assert env.action_space.high.tolist() == [1000.0, 1000.0]  # simulation.voltage_plausible: no actuator limit is set
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([5000.0, -1e6]))
    assert info["u"].tolist() == [1000.0, -1000.0]
    limited = ContactEnv("case1", **{"simulation.duration": 0.1, "actuator.voltage_limit": 24.0})
    assert limited.action_space.high.tolist() == [24.0, 24.0]


def test_anic_envs_is_an_attribute_after_a_plain_import():
    """issue 31: docs/gym.md's ``anic.envs.ResidualANIC(...)`` as the first use; ``import anic`` alone does not import it."""
    import subprocess
    import sys

    code = "import sys, anic\nassert 'anic.envs' not in sys.modules\nprint(anic.envs.ResidualANIC.__name__)\n"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.stdout.strip() == "ResidualANIC", out.stderr[-2000:]
    with pytest.raises(AttributeError):
        anic.no_such_thing  # noqa: B018


def test_a_short_episode_is_judged_and_doing_nothing_is_worse_than_regulating():
    """issue 31: in a 2 s episode (the metrics' windows start at 1-2 s) the free and late windows start at
    T/2, so 0 V while the arm falls scores far below the ANIC, and no reward is earned before T/2."""
    from anic.envs import core

    keys = {"simulation.duration": 2.0}
    assert [float(x) for x in core.window_starts(2.0)] == [1.0, 1.0]
    assert [float(x) for x in core.window_starts(50.0)] == [FREE_AFTER_S, OBSERVER_AFTER_S]
    zero = _episode(ContactEnv("case1", **keys), lambda obs: np.zeros(2))
    anic_ = _episode(ResidualANIC(ContactEnv("case1", **keys)), lambda obs: np.zeros(2))
    t = np.array([i["t"] for i in zero["info"]])
    for rec in (zero, anic_):
        r = np.array(rec["r"])
        assert not r[t < 1.0].any() and rec["truncated"]
    R0, R1 = sum(zero["r"]), sum(anic_["r"])
    assert R0 < 100 * R1 < 0, (R0, R1)  # doing nothing: two orders of magnitude worse than regulating


def test_the_reward_scale_multiplies_every_reward():
    keys = {"simulation.duration": 0.3}
    a = _episode(ContactEnv("case1", **keys), lambda obs: np.full(2, 5.0))
    b = _episode(ContactEnv("case1", reward_scale=1000.0, **keys), lambda obs: np.full(2, 5.0))
    assert any(a["r"]) and np.allclose(np.array(b["r"]), 1000.0 * np.array(a["r"]), rtol=1e-12, atol=0)
    with pytest.raises(anic.ArgumentError, match="reward_scale"):
        ContactEnv("case1", reward_scale=0.0, **keys)


def test_a_misspelt_argument_is_named_with_the_nearest():
    with pytest.raises(anic.ArgumentError, match="did you mean 'randomize'") as e:
        gymnasium.make("anic/Contact-v0", scenario="case1", randomise=True)
    assert "`randomise`" in str(e.value)
    with pytest.raises(anic.ArgumentError, match="did you mean 'simulation.duration'"):
        ContactEnv("case1", duration=1.0)  # an undotted scenario key's name: the dotted key is named
    with pytest.raises(anic.ConfigError, match="did you mean `simulation.duration`"):
        ContactEnv("case1", **{"simulation.duraton": 1.0})  # a dotted key: the scenario's own check
    with pytest.raises(anic.ArgumentError, match="did you mean 'residual_bound'"):
        ContactVectorEnv(2, "case1", residual_bond=5.0)


def test_the_residual_box_is_a_tenth_of_the_bound_or_the_given_one_and_clips():
    keys = {"simulation.duration": 0.1}
    res = ResidualANIC(ContactEnv("case1", **keys))
    assert res.action_space.high.tolist() == [100.0, 100.0]  # 10 % of simulation.voltage_plausible = 1000 V
    res.reset(seed=0)
    _, _, _, _, info = res.step(np.array([500.0, -500.0]))  # clipped to the residual box
    np.testing.assert_allclose(info["u"], info["u_model"] + np.array([100.0, -100.0]), rtol=0, atol=1e-9)
    five = ResidualANIC(ContactEnv("case1", **keys), bound=5.0)
    assert five.action_space.high.tolist() == [5.0, 5.0]
    assert ContactEnv("case1", residual=True, residual_bound=2.0, **keys).action_space.high.tolist() == [2.0, 2.0]
    with pytest.raises(anic.ArgumentError, match="residual=True"):
        ContactEnv("case1", residual_bound=2.0, **keys)
    with pytest.raises(anic.ArgumentError, match="bound"):
        ResidualANIC(ContactEnv("case1", **keys), bound=-1.0)


def test_a_reward_term_without_a_per_sample_form_is_refused():
    with pytest.raises(anic.ConfigError, match="max_abs_force_err_contact_N has no per-sample form"):
        ContactEnv("case1", **{"simulation.duration": 0.1, "tune.weights": ["rms_pos_err_free_m=1", "max_abs_force_err_contact_N=1"]})


def test_the_vector_env_steps_lanes_as_single_environments_and_autoresets():
    """Lane j of a batch equals a single environment on the same Monte Carlo plant with the same
    actions; a lane whose episode ended starts again at the next step (Gymnasium's next-step mode)."""
    keys = {"simulation.duration": 0.05}
    envs = gymnasium.make_vec(
        "anic/Contact-v0", num_envs=3, vectorization_mode="vector_entry_point", scenario="case1", randomize=True, **keys
    )
    assert isinstance(envs.unwrapped, ContactVectorEnv)
    obs, _ = envs.reset(options={"draws": [5, 9, 11]})
    single = ContactEnv("case1", randomize=True, **keys)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-20, 20, (50, 3, 2))
    lane_obs, lane_r = [obs], []
    for k in range(50):
        o, r, term, trunc, info = envs.step(actions[k])
        lane_obs.append(o)
        lane_r.append(r)
        assert trunc.tolist() == [k == 49] * 3 and not term.any()
        # each lane's time and plant, as a single environment's info has them (issue 31)
        np.testing.assert_allclose(info["t"], [k * 0.001] * 3, rtol=0, atol=1e-12)
        assert info["draw"].tolist() == [5, 9, 11] and info["_t"].all() and info["_draw"].all()
    for j, draw in enumerate([5, 9, 11]):
        o, _ = single.reset(options={"draw": draw})
        np.testing.assert_array_equal(o["q"], lane_obs[0]["q"][j])
        for k in range(50):
            o, r, *_ = single.step(actions[k, j])
            np.testing.assert_allclose(o["q"], lane_obs[k + 1]["q"][j], rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(r, lane_r[k][j], rtol=1e-12, atol=1e-18)
    o, r, term, trunc, info = envs.step(np.zeros((3, 2)))  # the step after the end: reset observation, reward 0
    np.testing.assert_array_equal(o["q"], lane_obs[0]["q"])
    assert r.tolist() == [0.0] * 3 and not (term | trunc).any()
    assert info["t"].tolist() == [0.0] * 3  # the reset sample's time
    _, _, _, _, info = envs.step(np.zeros((3, 2)))
    np.testing.assert_allclose(info["t"], [0.0] * 3, atol=1e-12)  # the first step of the new episode acts at t = 0
    # without draws every lane runs the scenario's own plant
    plain = ContactVectorEnv(2, "case1", keys)
    o2, info = plain.reset(seed=0)
    assert info["draw"].tolist() == [-1, -1] and not info["_draw"].any() and info["t"].tolist() == [0.0, 0.0]
    o1, _ = ContactEnv("case1", **keys).reset(seed=0)
    assert all(np.array_equal(o2[k][j], o1[k]) for k in o1 for j in range(2))
    with pytest.raises(anic.ArgumentError, match="randomize=True"):
        plain.reset(options={"draws": [1, 2]})
    with pytest.raises(anic.ArgumentError, match="expected shape \\(3, 2\\)"):
        envs.step(np.zeros(2))
    with pytest.raises(anic.ArgumentError, match="lanes with NaN"):
        envs.step(np.array([[0.0, 0.0], [np.nan, 0.0], [0.0, 0.0]]))


@pytest.mark.slow
def test_the_cma_es_residual_example_runs_and_scores_the_anic_as_a_single_environment_does(tmp_path):
    """examples/residual_cmaes.py with a small budget: its held-out ANIC returns are those of a single
    ResidualANIC environment on the same Monte Carlo plants, and its result is never worse than the ANIC on
    the training plants (the search starts from theta = 0 and keeps the best)."""
    import runpy

    example = runpy.run_path(str(Path(__file__).resolve().parents[1] / "examples" / "residual_cmaes.py"))
    out = example["main"](
        ["--duration", "4.5", "--generations", "1", "--population", "2", "--train", "1", "--heldout", "2", "--out", str(tmp_path)]
    )
    assert json.loads((tmp_path / "result.json").read_text())["theta"] == out["theta"]
    assert out["train_return"]["anic+residual"] >= out["train_return"]["anic"]
    env = ResidualANIC(ContactEnv("case1", randomize=True, **{"simulation.duration": 4.5}))
    for j, expected in enumerate(out["heldout_return"]["anic"]):
        env.reset(options={"draw": 10**6 + j})
        total, done = 0.0, False
        while not done:
            _, r, term, trunc, _ = env.step(np.zeros(2))
            total += r
            done = term or trunc
        assert total == pytest.approx(expected, rel=1e-9)


@pytest.mark.slow
def test_an_own_arm_on_a_turned_table_reproduces_anic_run():
    """puma3 (a URDF arm, 3 joints, a table whose normal is not a task axis): the observations are in the
    task's coordinates, so RealtimeController takes them as a sensor's, and the loop is ``anic run``'s."""
    pytest.importorskip("pinocchio")
    keys = {"simulation.duration": 0.5}
    cfg = anic.resolve("puma3", keys)
    sig = _signals(cfg)
    env = ContactEnv("puma3", **keys)
    assert env.frame is not None and env.n == 3 and env.d == 3
    ctrl = anic.RealtimeController(cfg)
    ctrl.reset()
    rec = _episode(env, lambda o: ctrl.step(o["q"], o["F_e"]))
    u = np.array(rec["u"])
    assert np.max(np.abs(u - sig["u"])) <= 1e-9 * np.max(np.abs(sig["u"]))
    X_r = np.array([o["X_r"] for o in rec["obs"][:-1]])
    np.testing.assert_allclose(X_r @ env.frame.T, sig["X_r"], rtol=0, atol=1e-12)  # the task's coordinates turned into the wall's frame


@pytest.mark.slow
def test_a_whole_episode_in_one_scan_is_the_environments_and_its_gradient_is_right():
    """anic.envs.core.rollout: the rewards of ResidualANIC's steps, and jax.grad of the return of a linear
    force-error residual through the plant, observer and controller equal to central differences."""
    import jax.numpy as jnp

    from anic.envs import core

    keys = {"simulation.duration": 4.5}  # into contact: every reward term but the orientation's is active
    env = ResidualANIC(ContactEnv("case1", **keys))
    m, task = env.unwrapped.model, env.unwrapped.task
    policy = lambda th, o: th[:2] * (o["F_d"][0] - o["F_e"][0]) + th[2:]
    ret = jax.jit(lambda th: core.rollout(m, task, policy, th, residual=True)[0].sum())
    rec = _episode(env, lambda o: np.zeros(2))
    rewards, ended = core.rollout(m, task, policy, jnp.zeros(4), residual=True)
    assert not bool(ended)
    np.testing.assert_allclose(np.asarray(rewards), rec["r"], rtol=1e-7, atol=1e-15)  # two compiled programs, into contact
    # the orientation term reads the task coordinates past the position ones (a pose task's rotation vector):
    # declaring t1 an "orientation" axis, weighted to its scale, must give the same rewards
    as_orient = task.replace(n_pos=1, w_orient=task.w_pos * (task.s_orient / task.s_pos) ** 2)
    np.testing.assert_allclose(
        np.asarray(core.rollout(m, as_orient, policy, jnp.zeros(4), residual=True)[0]), np.asarray(rewards), rtol=1e-12, atol=1e-18
    )
    g = np.asarray(jax.grad(ret)(jnp.zeros(4)))
    assert np.all(np.abs(g) > 0)
    for i in range(4):
        e = np.zeros(4)
        e[i] = 1e-4
        fd = (float(ret(jnp.asarray(e))) - float(ret(jnp.asarray(-e)))) / 2e-4
        assert g[i] == pytest.approx(fd, rel=1e-5), i
