"""Another arm plugged into the same engine: ``anic.with_robot`` (docs: README "Your own arm")."""

from __future__ import annotations

import jax.numpy as jnp
import pytest

import anic
from anic import Planar2, pytree


@pytree
class RodArm(Planar2):
    """Two uniform rods about z: mass m_i [kg], length l_i [m], centre of mass at l_i / 2,
    inertia m_i l_i^2 / 12 about it (the paper's arm has point masses at the link tips). Same
    kinematics as Planar2, so only the dynamics are new."""

    def mass(self, q):
        m1, m2, l1, l2 = self.m1, self.m2, self.l1, self.l2
        c2 = jnp.cos(q[1])
        I1, I2 = m1 * l1**2 / 12, m2 * l2**2 / 12
        a = m1 * (l1 / 2) ** 2 + I1 + m2 * (l1**2 + (l2 / 2) ** 2 + l1 * l2 * c2) + I2
        b = m2 * ((l2 / 2) ** 2 + l1 * l2 / 2 * c2) + I2
        d = m2 * (l2 / 2) ** 2 + I2 + 0.0 * c2
        return jnp.array([[a, b], [b, d]])

    def coriolis(self, q, dq):
        h = self.m2 * self.l1 * self.l2 / 2 * jnp.sin(q[1])
        return jnp.array([[-h * dq[1], -h * (dq[0] + dq[1])], [h * dq[0], 0.0 * h]])

    def gravity(self, q):
        c1, c12 = jnp.cos(q[0]), jnp.cos(q[0] + q[1])
        m1, m2, l1, l2, g = self.m1, self.m2, self.l1, self.l2, self.g
        return jnp.array([(m1 / 2 + m2) * l1 * g * c1 + m2 * l2 / 2 * g * c12, m2 * l2 / 2 * g * c12])

    def potential(self, q):
        m1, m2, l1, l2, g = self.m1, self.m2, self.l1, self.l2, self.g
        return (m1 / 2 + m2) * g * l1 * jnp.sin(q[0]) + m2 * g * l2 / 2 * jnp.sin(q[0] + q[1])


@pytest.fixture(scope="module")
def case1():
    cfg = anic.resolve("case1", {"simulation.duration": 15.0})
    return cfg, anic.build(cfg)


@pytest.mark.slow
def test_an_arm_of_uniform_rods_runs_the_paper_scheme(case1):
    """3 kg rods (nominal) against 3.6 / 3.3 kg (actual): the corrected scheme with the paper's gains
    tracks the circle and regulates the force on an arm whose dynamics differ from the paper's."""
    cfg, m = case1
    anic.check_robot(RodArm(3.0, 3.0, 1.0, 1.0, 9.81))
    m2 = anic.with_robot(m, RodArm(3.6, 3.3, 1.0, 1.0, 9.81), RodArm(3.0, 3.0, 1.0, 1.0, 9.81))
    assert isinstance(m2.plant.robot, RodArm) and isinstance(m2.controller.robot, RodArm)
    # the subclass changes the dynamics, so the point-mass closed form is not used for it
    q, dq, tau = jnp.array([0.3, 1.1]), jnp.array([0.7, -1.2]), jnp.array([2.0, -1.0])
    r = m2.plant.robot
    assert jnp.allclose(r.forward_dynamics(q, dq, tau), jnp.linalg.solve(r.mass(q), tau - r.coriolis(q, dq) @ dq - r.gravity(q)))
    res = anic.run(config=cfg, model=m2)
    met = res.metrics
    assert not met["diverged"] and met["contact_time_s"] > 2.0
    assert met["rms_pos_err_free_m"] < 0.02 and met["rms_force_err_contact_N"] < 2.0
    # it is not the paper's arm: the same scenario with Planar2 needs other currents (the free-space error is no
    # witness since 0.13: D31's integral brings both arms to 1.05 mm)
    assert met["max_abs_current_A"] > 1.1 * anic.run(config=cfg, model=m).metrics["max_abs_current_A"]


@pytest.mark.slow
def test_the_papers_gains_do_not_carry_over_to_a_light_arm(case1):
    """Negative finding: with a third of the paper arm's inertia (1 kg rods) the same gains diverge
    within 0.1 s at 1 ms sampling; the run says so instead of crashing."""
    cfg, m = case1
    res = anic.run(config=cfg, model=anic.with_robot(m, RodArm(1.2, 1.1, 1.0, 1.0, 9.81), RodArm(1.0, 1.0, 1.0, 1.0, 9.81)))
    assert res.metrics["diverged"] and res.metrics["diverged_at_s"] < 0.1


@pytree
class OneJoint(RodArm):
    n = 1


@pytree
class SlippedJacobian(RodArm):
    def jacobian(self, q):
        return super().jacobian(q) * 1.01


def test_with_robot_checks_the_arm_first(case1):
    _, m = case1
    with pytest.raises(anic.ArgumentError, match="`actual`.*n = 1"):
        anic.with_robot(m, OneJoint(1.0, 1.0, 1.0, 1.0, 9.81))
    with pytest.raises(anic.RobotModelError, match="jacobian"):
        anic.with_robot(m, RodArm(3.0, 3.0, 1.0, 1.0, 9.81), SlippedJacobian(3.0, 3.0, 1.0, 1.0, 9.81))

    class NotAPytree(RodArm):  # a subclass without the decorator
        pass

    with pytest.raises(anic.ArgumentError, match="`nominal`.*not a JAX pytree"):
        anic.with_robot(m, RodArm(3.0, 3.0, 1.0, 1.0, 9.81), NotAPytree(3.0, 3.0, 1.0, 1.0, 9.81))
