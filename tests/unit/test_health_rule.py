"""The health rule, once, by value (anic.metrics: Failure, bounded, voltage_implausible, force_lost,
failure), and its three users: the loop's divergence (engine._healthy), regulation_problems and the
real-time controller's failure codes."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.flatten_util import ravel_pytree

import anic
from anic import engine, metrics
from anic.metrics import Failure, bounded, failure, force_lost, position_lost, voltage_implausible


def test_failure_codes_are_pinned():
    assert [(f.name, int(f)) for f in Failure] == [("NONE", 0), ("DIVERGED", 1), ("VOLTAGE", 2), ("FORCE_LOST", 3), ("POSITION_LOST", 4)]


def test_bounded_flags_a_non_finite_state_and_a_value_beyond_the_bound():
    state = {"a": jnp.zeros(2), "b": jnp.ones(3)}
    ok = [jnp.array([1.0, -2.0]), jnp.array([10.0])]
    assert bool(bounded(state, ok, 10.0))  # |10| <= 10: at the bound is inside
    assert not bool(bounded({"a": jnp.zeros(2), "b": jnp.array([1.0, jnp.nan, 1.0])}, ok, 10.0))  # a NaN in any leaf
    assert not bool(bounded({"a": jnp.array([jnp.inf, 0.0]), "b": jnp.ones(3)}, ok, 10.0))
    assert not bool(bounded(state, [jnp.array([1.0, -10.5])], 10.0))  # |u| beyond the bound, either sign
    assert not bool(bounded(state, [jnp.array([10.5])], 10.0))
    assert not bool(bounded(state, [jnp.array([jnp.nan])], 10.0))  # a NaN value fails the bound too
    flat = ravel_pytree(state)[0]  # the same state packed into one vector: the same verdicts
    assert bool(bounded(flat, ok, 10.0)) and not bool(bounded(flat.at[3].set(jnp.nan), ok, 10.0))


def test_voltage_rule_flags_a_kilovolt_only_on_an_unlimited_drive_with_the_rule_on():
    assert voltage_implausible(1000.0, 100.0, False)
    assert not voltage_implausible(50.0, 100.0, False)
    assert not voltage_implausible(100.0, 100.0, False)  # at the bound: plausible
    assert not voltage_implausible(1000.0, 100.0, True)  # a limited drive: not judged by it
    assert not voltage_implausible(1000.0, 0.0, False)  # 0: the rule is off
    np.testing.assert_array_equal(voltage_implausible(np.array([1000.0, 5.0]), 100.0, False), [True, False])
    np.testing.assert_array_equal(np.asarray(voltage_implausible(jnp.abs(jnp.array([-1000.0, 5.0])), 100.0, False)), [True, False])


def test_force_rule_flags_an_error_above_a_fifth_of_the_force():
    assert metrics.FORCE_ERR_FRACTION == 0.2 == anic.SCHEMA["simulation.force_err_fraction"].default
    assert force_lost(10.5, 50.0)  # 21 % of F_d
    assert not force_lost(6.0, 50.0)  # 12 %: an 8 V drive's Case 1
    assert not force_lost(10.0, 50.0)  # at the bound: regulated
    assert force_lost(3.0, 2.0, 1.0) and not force_lost(2.0, 2.0, 1.0)  # fraction 1: the error larger than the force (0.9)
    assert not force_lost(1e9, 2.0, 0.0)  # 0: the rule is off
    np.testing.assert_array_equal(np.asarray(force_lost(jnp.array([3.0, 1.0]), 10.0)), [True, False])


def test_position_rule_flags_a_free_space_error_beyond_its_bound():
    assert metrics.POSITION_ERR_MAX_M == 0.05 == anic.SCHEMA["simulation.position_err_max"].default
    assert position_lost(0.078) and not position_lost(0.0023) and not position_lost(0.05)
    assert position_lost(0.006, 0.005) and not position_lost(1.0, 0.0)  # the bound set; 0: off
    np.testing.assert_array_equal(np.asarray(position_lost(jnp.array([0.06, 0.01]))), [True, False])


@pytest.mark.parametrize(
    "healthy, voltage, force, want",
    [
        (False, True, True, Failure.DIVERGED),  # divergence first
        (True, True, True, Failure.VOLTAGE),
        (True, False, True, Failure.FORCE_LOST),
        (True, False, False, Failure.NONE),
    ],
)
def test_failure_takes_the_first_rule_that_applies(healthy, voltage, force, want):
    assert int(failure(jnp.asarray(healthy), jnp.asarray(voltage), jnp.asarray(force))) == want
    if want != Failure.NONE:  # the position rule comes last
        assert int(failure(jnp.asarray(healthy), jnp.asarray(voltage), jnp.asarray(force), jnp.asarray(True))) == want
    else:
        assert int(failure(jnp.asarray(healthy), jnp.asarray(voltage), jnp.asarray(force), jnp.asarray(True))) == Failure.POSITION_LOST


def test_regulation_problems_use_the_rule():
    run = {"diverged": False, "rms_force_err_contact_N": 1.0, "mean_abs_F_d_contact_N": 20.0, "max_abs_voltage_V": 1000.0}
    assert metrics.regulation_problems(run) == []  # the voltage rule off (voltage_plausible 0)
    (why,) = metrics.regulation_problems(run, voltage_plausible=100.0)
    assert "1e+03 V" in why and "voltage_plausible = 100 V" in why
    assert metrics.regulation_problems(run, voltage_plausible=100.0, voltage_limit=48.0) == []
    lost = dict(run, rms_force_err_contact_N=4.5)  # 22.5 % of F_d
    (why,) = metrics.regulation_problems(lost)
    assert why.startswith("its force error RMS in contact, 4.5 N, exceeds 0.2 of the desired force 20 N")
    assert metrics.regulation_problems(lost, force_err_fraction=0.25) == []
    far = dict(run, rms_pos_err_free_m=0.078)
    (why,) = metrics.regulation_problems(far)
    assert "78 mm" in why and "simulation.position_err_max = 50 mm" in why
    assert metrics.regulation_problems(far, position_err_max=0.1) == [] == metrics.regulation_problems(dict(run, rms_pos_err_free_m=0.0023))
    assert metrics.regulation_problems(dict(run, diverged=True, diverged_at_s=1.5)) == ["it diverged at t = 1.500 s"]


def test_the_loops_divergence_rule_is_bounded_on_the_state_the_estimate_and_u():
    m = anic.build(anic.resolve("case1", {"simulation.duration": 0.01}))
    ps, os_, cs, aux = state = engine.init_state(m)
    u = jnp.zeros(2)
    big = float(m.max_state) * 2
    assert bool(engine._healthy(m, state, u)) and bool(engine._healthy(m, state, u, flat=ravel_pytree(state)[0]))
    assert not bool(engine._healthy(m, state, u.at[1].set(big)))  # u beyond simulation.max_state
    assert not bool(engine._healthy(m, state._replace(plant=ps.replace(dq=jnp.asarray(ps.dq).at[0].set(-big))), u))  # a physical state
    leaves, tree = jax.tree_util.tree_flatten(cs)
    bad_cs = jax.tree_util.tree_unflatten(tree, [jnp.full_like(x, jnp.nan) if i == 0 else x for i, x in enumerate(leaves)])
    assert not bool(engine._healthy(m, state._replace(controller=bad_cs), u))  # any state non-finite
