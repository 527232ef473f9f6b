"""What a controller is told of the wall, apart from what the wall is (issue 19, point 1): the
controllers read ``controller.x_e_nominal`` and ``controller.K_e_nominal``, which default to the
scenario's wall as written, never the actual or a drawn environment."""

from __future__ import annotations

import jax
import numpy as np
import pytest

import anic
from anic.scenario.registry import CONTROLLERS, FORCE_LAWS, OBSERVERS
from anic.scenario.resolve import resolve

#: the actual environment changed in every way a scenario or a Monte Carlo draw can change it
OTHER_WALL = {
    "environment.x_e": 1.27,
    "environment.K_e": 3500.0,
    "environment.B_e": 120.0,
    "environment.mu": 0.3,
    "environment.model": "hunt_crossley",
    "environment.exponent": 1.4,
    "environment.normal": [0.9988, 0.05],  # a wall turned 2.9 deg: the loop still works in the told frame
}


def _leaves(tree):
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(tree)]


@pytest.mark.parametrize("kind", list(CONTROLLERS))
def test_two_environments_give_the_same_controller_and_observer(kind):
    a = resolve("case1", {"controller.kind": kind})
    b = resolve(None, {**a, **OTHER_WALL})  # as a Monte Carlo draw: the written scenario, its environment drawn
    ma, mb = anic.build(a), anic.build(b)
    for block in ("controller", "observer"):
        la, lb = _leaves(getattr(ma, block)), _leaves(getattr(mb, block))
        assert len(la) == len(lb) and all(np.array_equal(x, y) for x, y in zip(la, lb)), (kind, block)
    assert not all(np.array_equal(x, y) for x, y in zip(_leaves(ma.plant), _leaves(mb.plant)))  # the plants differ


def test_no_registration_reads_the_actual_plant_or_environment():
    for reg in (CONTROLLERS, OBSERVERS, FORCE_LAWS):
        for name, entry in reg.items():
            bad = [r for r in entry.reads if r.startswith(("environment.", "plant.actual."))]
            assert not bad, f"{name} reads {bad}: a controller is told the nominal plant only"


def test_the_told_wall_defaults_to_the_wall_as_written():
    cfg = resolve("case1", {"environment.x_e": 1.33, "environment.K_e": 5000.0})
    assert cfg["controller.x_e_nominal"] == 1.33 and cfg["controller.K_e_nominal"] == 5000.0
    m = anic.build(cfg)
    assert float(m.controller.wall.x_e) == 1.33 and float(m.controller.wall.K_e) == 5000.0
    # set explicitly, it stays, whatever the wall
    cfg = resolve("case1", {"environment.x_e": 1.33, "controller.x_e_nominal": 1.30})
    assert float(anic.build(cfg).controller.wall.x_e) == 1.30 and float(anic.build(cfg).plant.environment.x_e) == 1.33
    # a Hunt-Crossley wall: the told stiffness is its tangent where it holds F_d (n F_d / p)
    K = 50.0 / 0.025**1.5
    cfg = resolve("case1", {"environment.model": "hunt_crossley", "environment.K_e": K})
    assert cfg["controller.K_e_nominal"] == pytest.approx(1.5 * 50.0 / 0.025, rel=1e-9)


def test_a_monte_carlo_draw_moves_the_wall_not_what_the_controllers_are_told(tmp_path):
    from anic.scenario.specs import parse_spec
    from anic.studies.batch import prepare

    base = resolve("case1")
    specs = [parse_spec(s) for s in ("environment.x_e+=uniform(0.02, 0.03)", "environment.K_e*=uniform(0.4, 0.5)")]
    d = prepare(base, specs, 0, 3)
    assert float(d.model.plant.environment.x_e) > 1.32 and float(d.model.plant.environment.K_e) > 2700.0
    assert float(d.model.controller.wall.x_e) == 1.3 and float(d.model.controller.wall.K_e) == 2000.0


def test_a_wall_normal_is_a_direction_stored_at_unit_length():
    """A non-unit environment.normal is scaled to unit length by resolve, visibly: the resolved scenario
    (config.toml, `anic config`) holds the unit vector the loop uses (issue 20: not silently)."""
    cfg = resolve("case1", {"environment.normal": [3.0, 4.0]})
    assert cfg["environment.normal"] == pytest.approx([0.6, 0.8], rel=1e-15)
    from anic.scenario.resolve import to_toml

    assert "normal = [0.6, 0.8]" in to_toml(cfg) and resolve("case1", {"environment.normal": [0.6, 0.8]})["environment.normal"] == [
        0.6,
        0.8,
    ]


def test_a_drawn_wall_normal_turns_the_wall_not_the_frame_the_controllers_work_in():
    """A Monte Carlo draw of environment.normal (puma3's set tilts the table) turns the plant's wall
    (anic.world.contact.Tilted); the loop's frame, the reference and every controller stay the told ones
    (controller.normal_nominal, the normal as written)."""
    from anic.scenario.specs import parse_spec
    from anic.studies.batch import prepare

    base = resolve("puma3")
    assert base["controller.normal_nominal"] == [0.0, 0.0, -1.0]
    d = prepare(base, [parse_spec("environment.normal[0]+=uniform(0.04, 0.05)")], 0, 1)
    m0, m1 = anic.build(base), d.model
    for block in ("controller", "observer", "reference"):
        assert all(np.array_equal(x, y) for x, y in zip(_leaves(getattr(m0, block)), _leaves(getattr(m1, block)))), block
    env = m1.plant.environment
    assert type(env).__name__ == "Tilted" and type(m0.plant.environment).__name__ == "KelvinVoigt"
    from anic.world.robots.base import wall_frame

    n_act = np.asarray(env.rotation)[0] @ wall_frame([0.0, 0.0, -1.0])  # the actual normal, in base coordinates
    x = d.params["environment.normal[0]"]
    np.testing.assert_allclose(n_act, np.array([x, 0.0, -1.0]) / np.hypot(x, 1.0), atol=1e-12)
    # the actual wall presses along its own normal: seen from the told frame, the force has a tangential part
    X = np.asarray(m1.plant.robot.fk(m1.q0)) + np.array([0.1, 0.0, 0.0])
    F = np.asarray(env.force(X, np.zeros(3)))
    assert F[0] > 0 and abs(F[1]) > 0.03 * F[0]
