"""An arm of one's own through the scenario layer (issue 11): the ``[robot]`` table, motors with
gears and rotor inertia, a wall of any normal, and the errors of bad descriptions.

The strongest checks are two identities with the paper's Case 1: its arm written as a URDF gives
Case 1 through the generic path (point 8), and the same URDF with its base turned by θ in the plane,
gravity, path and wall normal turned with it, is the same physical problem: every signal in the
wall's frame must equal Case 1's."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pinocchio", reason="pin (Pinocchio) not installed (pip install -e '.[test]')")

import anic  # noqa: E402
from anic.errors import ConfigError  # noqa: E402
from anic.scenario.resolve import resolve  # noqa: E402

PAPER_ARM = """<robot name="paper_arm">
  <link name="world"/>
  <joint name="q1" type="continuous"><parent link="world"/><child link="link1"/><origin xyz="0 0 0" rpy="0 0 {yaw}"/><axis xyz="0 0 1"/></joint>
  <link name="link1"><inertial><origin xyz="1 0 0"/><mass value="1"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="q2" type="continuous"><parent link="link1"/><child link="link2"/><origin xyz="1 0 0"/><axis xyz="0 0 1"/></joint>
  <link name="link2"><inertial><origin xyz="1 0 0"/><mass value="1"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="tip_joint" type="fixed"><parent link="link2"/><child link="tip"/><origin xyz="1 0 0"/></joint>
  <link name="tip"/>
</robot>"""


def paper_arm_keys(tmp_path, yaw=0.0):
    """Scenario keys for Case 1's arm as a URDF (nominal 1 kg point masses, 1 m links): the actual
    masses 1.2 and 1.1 kg of Case 1 by mass_scale, gravity along -y turned by ``yaw`` with the base."""
    path = tmp_path / f"paper_arm_{yaw:g}.urdf"
    path.write_text(PAPER_ARM.format(yaw=yaw))
    g = 9.81
    return {
        "robot.urdf": str(path),
        "robot.end_effector": "tip",
        "robot.task_axes": ["x", "y"],
        "robot.gravity": [g * math.sin(yaw), -g * math.cos(yaw), 0.0],
        "plant.actual.mass_scale": [1.2, 1.1],
        "controller.design": "manual",  # Table 1's gains, as Case 1 (a URDF arm's default would design them)
    }


def _run(cfg):
    return anic.run(config=cfg)


@pytest.fixture(scope="module")
def case1_5s():
    cfg = resolve("case1", {"simulation.duration": 5.0})
    return cfg, _run(cfg)


@pytest.mark.slow
def test_case1_through_a_urdf_gives_case1(tmp_path, case1_5s):
    """Point 8: the paper's arm as a URDF, through robot.urdf and mass_scale, gives Case 1's signals
    (5 s: free space and the first contact) to 1e-6 of their range."""
    cfg0, ref = case1_5s
    cfg = resolve("case1", {"simulation.duration": 5.0, **paper_arm_keys(tmp_path)})
    gen = _run(cfg)
    assert not gen.metrics["diverged"] and gen.metrics["contact_entries"] == ref.metrics["contact_entries"] == 1
    for k in ("X", "F_e", "u", "i_hat", "dq_hat"):
        a, b = np.asarray(gen.signals[k]), np.asarray(ref.signals[k])
        np.testing.assert_allclose(a, b, atol=1e-6 * np.abs(b).max(), err_msg=k)


@pytest.mark.slow
def test_a_turned_base_wall_and_path_are_the_same_problem(tmp_path, case1_5s):
    """The base turned by θ = 0.7 rad, gravity, the wall's normal (cos θ, sin θ) and the circle's phases
    turned with it: the loop works in the wall's frame, so its signals equal Case 1's. A wrong frame
    (normal, path or force rotated the wrong way) breaks the contact or the tracking."""
    th = 0.7
    cfg0, ref = case1_5s
    phase = [p - th for p in cfg0["reference.circle.phase"]]
    cfg = resolve(
        "case1",
        {
            "simulation.duration": 5.0,
            **paper_arm_keys(tmp_path, yaw=th),
            "environment.normal": [math.cos(th), math.sin(th)],
            "reference.circle.phase": phase,
        },
    )
    R = np.asarray(anic.build(cfg).reference.frame)
    np.testing.assert_allclose(R[0], [math.cos(th), math.sin(th)], atol=1e-15)
    gen = _run(cfg)
    assert gen.metrics["contact_entries"] == 1
    for k in ("X", "X_r", "F_e", "F_d", "u", "contact"):
        a, b = np.asarray(gen.signals[k]), np.asarray(ref.signals[k])
        np.testing.assert_allclose(a, b, atol=1e-6 * max(np.abs(b).max(), 1.0), err_msg=k)
    # the task-space picture: the recorded X is in the wall's frame; R^T X is the turned path
    X_task = np.asarray(gen.signals["X"]) @ R
    np.testing.assert_allclose(np.linalg.norm(X_task, axis=1), np.linalg.norm(np.asarray(ref.signals["X"]), axis=1), atol=1e-6)


def test_gear_and_rotor_inertia_map_to_the_joint():
    """Motor-side constants with a gear N: the joint gets N K_T I, the back-EMF is N K_B q̇, M gains
    N² J_m on its diagonal (the model the loop runs, nominal and actual alike)."""
    N, Jm = [4.0, 2.5], [1e-3, 2e-3]
    base = resolve("case1")
    cfg = resolve(
        "case1",
        {
            f"plant.{s}.{k}": v
            for s in ("nominal", "actual")
            for k, v in (
                ("gear", N),
                ("rotor_inertia", Jm),
                ("K_T", [x / n for x, n in zip(base[f"plant.{s}.K_T"], N)]),
                ("K_B", [x / n for x, n in zip(base[f"plant.{s}.K_B"], N)]),
            )
        },
    )
    m0, m = anic.build(base), anic.build(cfg)
    for a, b in ((m.plant.motor, m0.plant.motor), (m.observer.motor, m0.observer.motor)):
        np.testing.assert_allclose(np.asarray(a.K_T), np.asarray(b.K_T), rtol=1e-15)
        np.testing.assert_allclose(np.asarray(a.K_B), np.asarray(b.K_B), rtol=1e-15)
    q = np.array([0.3, 1.1])
    for r, r0 in ((m.plant.robot, m0.plant.robot), (m.controller.robot, m0.controller.robot)):
        dM = np.asarray(r.mass(q)) - np.asarray(r0.mass(q))
        np.testing.assert_allclose(dM, np.diag(np.square(N) * np.asarray(Jm)), atol=1e-14)
        np.testing.assert_allclose(np.asarray(r.gravity(q)), np.asarray(r0.gravity(q)), atol=1e-14)


def test_per_joint_arrays_must_fit_the_arm(tmp_path):
    keys = paper_arm_keys(tmp_path)
    three = tmp_path / "three.urdf"
    three.write_text(
        PAPER_ARM.format(yaw=0).replace(
            '<link name="tip"/>',
            '<link name="tip"><inertial><mass value="0.5"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>'
            '<joint name="q3" type="revolute"><parent link="tip"/><child link="hand"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
            '<link name="hand"><inertial><origin xyz="0.1 0 0"/><mass value="0.2"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>',
        )
    )
    cases = [
        ({**keys, "robot.task_axes": ["x", "y", "z"]}, "robot.task_axes", "has only 2 joints"),
        ({**keys, "robot.end_effector": "hand", "robot.task_axes": []}, "plant.nominal.L", "must have 3 numbers, one per joint"),
        ({**keys, "robot.urdf": str(tmp_path / "none.urdf")}, "robot.urdf", "not found"),
        ({**keys, "robot.end_effector": "palm"}, "robot.end_effector", "'palm' is not a link or frame"),
        ({**keys, "robot.task_axes": ["x", "w"]}, "robot.task_axes", "task_axes"),
        ({**keys, "plant.actual.mass_scale": [1.0]}, "plant.actual.mass_scale", "2 factors"),
        ({**keys, "plant.actual.m1": 2.0}, "plant.actual.m1", "does not apply with robot.urdf"),
        ({**keys, "plant.nominal.g": 9.7}, "plant.nominal.g", "use robot.gravity"),
        ({**keys, "plant.nominal.gear": [1.0, 1.0, 1.0]}, "plant.nominal.gear", "must have 2 numbers"),
        ({**keys, "environment.normal": [0.0, 0.0]}, "environment.normal", "nonzero"),
        ({"plant.actual.payload": 1.0}, "plant.actual.payload", "applies to a URDF robot"),
        ({"robot.end_effector": "tip"}, "robot.end_effector", "applies to a URDF robot only"),
    ]
    if three.exists():
        cases[1][0]["robot.urdf"] = str(three)  # 3 joints, 2 task axes: a redundant arm, sized per joint
    for over, key, text in cases:
        with pytest.raises(ConfigError) as e:
            resolve("case1", over)
        assert e.value.key == key, (over, str(e.value))
        assert text in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_urdf_path_is_relative_to_the_scenario_file(tmp_path):
    keys = paper_arm_keys(tmp_path)
    sub = tmp_path / "scen"
    sub.mkdir()
    (sub / "arm.toml").write_text(
        'base = "case1"\n[robot]\nurdf = "../paper_arm_0.urdf"\nend_effector = "tip"\ntask_axes = ["x", "y"]\n'
        "gravity = [0.0, -9.81, 0.0]\n[plant.actual]\nmass_scale = [1.2, 1.1]\n"
    )
    cfg = resolve(sub / "arm.toml")
    assert (
        cfg["robot.urdf"] == str((tmp_path / "paper_arm_0.urdf").resolve()) == str(__import__("pathlib").Path(keys["robot.urdf"]).resolve())
    )
    r = anic.build(cfg).plant.robot
    np.testing.assert_allclose(
        np.asarray(r.mass(np.array([0.2, 0.4]))),
        np.asarray(anic.build(resolve("case1")).plant.robot.mass(np.array([0.2, 0.4]))),
        atol=1e-12,
    )


def test_a_path_the_arm_cannot_reach_is_refused(tmp_path):
    """The generic check (inverse kinematics along the path) of a URDF arm names the path's key."""
    keys = paper_arm_keys(tmp_path)
    with pytest.raises(ConfigError) as e:
        resolve("case1", {**keys, "reference.circle.amplitude": 2.5})
    assert e.value.key == "reference.circle.amplitude" and "beyond the arm's reach" in str(e.value)
    with pytest.raises(ConfigError) as e:
        resolve("case1", {**keys, "initial.q": [0.3, 0.0]})
    assert e.value.key == "initial.q" and "singular" in str(e.value)
    resolve("case1", keys)  # Case 1's own path passes


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["puma3", "puma6", "panda"])
def test_arm_presets_meet_their_stated_bounds(preset):
    """docs/own-arm.md §6 and docs/panda.md: over the full 50 s (three passes over the table), with the actual
    arm 10 % heavier, an unknown payload, motor constants off and disturbances on: not diverged, position
    ≤ 10 mm in free space and along the table in contact, force ≤ 1.5 N RMS, orientation ≤ 10 mrad; the
    Panda (7 joints for the 6 of the pose task: redundant, D30) also without chatter (≤ 2 V RMS step)."""
    r = anic.run(preset)
    m = r.metrics
    assert not m["diverged"] and not m["not_regulating"] and m["contact_entries"] == 3 and m["contact_time_s"] > 5.0
    assert m["rms_pos_err_free_m"] <= 0.010 and m["rms_pos_err_t_contact_m"] <= 0.010
    assert m["rms_force_err_contact_N"] <= 1.5 and m["max_abs_voltage_V"] <= 20.0
    if preset in ("puma6", "panda"):
        assert m["rms_orient_err_free_rad"] <= 0.010
    else:
        assert m["rms_orient_err_free_rad"] is None
    if preset == "panda":
        assert m["rms_voltage_step_V"] <= 2.0


@pytest.mark.slow
def test_a_saved_urdf_scenario_runs_again_from_its_config(tmp_path):
    """`anic run puma3` writes config.toml with every key (the URDF as an absolute path, the two-link
    keys at their defaults); running that file gives the same metrics."""
    from anic.cli import main

    assert main(["run", "puma3", "--set", "simulation.duration=3", "--no-figures", "--out", str(tmp_path / "a")]) == 0
    assert main(["run", str(tmp_path / "a" / "config.toml"), "--no-figures", "--out", str(tmp_path / "b")]) == 0
    a = (tmp_path / "a" / "metrics.json").read_text()
    b = (tmp_path / "b" / "metrics.json").read_text()
    import json

    ma, mb = json.loads(a), json.loads(b)
    for k in ("rms_pos_err_free_m", "max_abs_voltage_V", "rms_vel_obs_err_rad_s"):
        assert ma[k] == mb[k], k


@pytest.mark.slow
def test_realtime_controller_on_a_urdf_arm_against_a_turned_wall(tmp_path):
    """RealtimeController takes F_e in task coordinates and turns it into the wall's frame: driven
    sample by sample (the plant stepped outside it, its force turned back to task coordinates), it
    gives the voltages of the compiled loop, through a contact with a wall whose normal is +y."""
    import jax

    from anic.world import plant as plant_mod

    cfg = resolve(
        "case1", {"simulation.duration": 1.0, **paper_arm_keys(tmp_path), "environment.normal": [0.0, 1.0], "environment.x_e": 1.45}
    )
    m = anic.build(cfg)
    R = np.asarray(m.reference.frame)
    np.testing.assert_allclose(R[0], [0.0, 1.0], atol=1e-15)
    sig = jax.tree_util.tree_map(np.asarray, anic.simulate(m)[0])
    assert sig["F_e"][:, 0].max() > 10.0 and np.isfinite(sig["u"]).all()  # it presses the wall
    ctrl = anic.RealtimeController(cfg)
    rk4 = jax.jit(lambda ps, t, u: plant_mod.rk4_step(m.plant, t, ps, u, m.dt, m.substeps))
    force = jax.jit(lambda q, dq: plant_mod.contact_force(m.plant, plant_mod.PlantState(q, dq, dq)))
    ps = plant_mod.PlantState(m.q0, m.dq0, m.i0)
    us = []
    for k in range(m.n_steps):
        F_task = R.T @ np.asarray(force(ps.q, ps.dq))  # what a force sensor in the base frame reads
        u = ctrl.step(np.asarray(ps.q), F_task)
        us.append(u)
        ps = rk4(ps, k * m.dt, u)
    assert np.max(np.abs(np.array(us) - sig["u"])) <= 1e-6 * np.max(np.abs(sig["u"]))


@pytest.mark.slow
def test_figures_of_a_spatial_arm_have_a_panel_per_axis_and_a_3d_path():
    import matplotlib.pyplot as plt

    from anic.results.figures import build_figures

    cfg = resolve("puma3", {"simulation.duration": 0.3})
    r = anic.run(config=cfg)
    figs = dict(build_figures(r.signals, r.weights, cfg, case="puma3"))
    try:
        assert len(figs) == 8  # the paper's seven and the voltages
        by_name = {k.split("_", 1)[-1]: f for k, f in figs.items()}
        assert len(by_name["positions"].axes) == 3 and len(by_name["current_errors"].axes) == 3
        assert len(by_name["voltages"].axes) == 3  # one panel per motor
        titles = [ax.get_title() for ax in by_name["positions"].axes]
        assert all(t.startswith(f"({c})") and "direction" in t for t, c in zip(titles, "abc"))
        assert "t1" in titles[1]  # the table's normal is -z: the axes are the wall frame's n, t1, t2
        ws = by_name["workspace"].axes[0]
        assert ws.name == "3d"
        spans = [np.ptp(getattr(ws, f"get_{a}lim")()) for a in "xyz"]  # equal axes (issue 31)
        assert max(spans) == pytest.approx(min(spans), rel=1e-9) and np.allclose(ws.get_box_aspect(), ws.get_box_aspect()[0])
        X = np.asarray(r.signals["X"]) @ np.asarray(anic.build(cfg).reference.frame)  # back to task coordinates
        xs, ys, zs = ws.lines[1].get_data_3d()
        np.testing.assert_allclose(xs[0], X[0, 0], atol=1e-12)
        np.testing.assert_allclose(zs[0], X[0, 2], atol=1e-12)
    finally:
        for f in figs.values():
            plt.close(f)
