"""The engine's named records: a run's State, the loop's LoopCarry and the Run that simulate returns
(NamedTuples: named fields, and they unpack as the tuples they replaced), and the one stack."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

import anic
from anic import engine


def test_a_run_is_named_and_unpacks_as_before():
    m = anic.build(anic.resolve("case1", {"simulation.duration": 0.2, "simulation.weights_every": 30}))
    run = engine.simulate(m)
    assert isinstance(run, engine.Run)
    sig, weights, diverged, t_div, final = run
    assert sig is run.signals and weights is run.weights and final is run.final
    assert not bool(run.diverged) and np.isnan(float(run.diverged_at_s))
    assert set(sig) == set(engine.signal_table(m))  # the record's layout (from eval_shape) names every signal
    assert all(np.shape(sig[k])[0] == m.n_steps for k in sig) and np.shape(sig["contact"]) == (m.n_steps, 2)
    assert np.shape(weights["t"]) == (-(-m.n_steps // 30) + 1,)
    assert set(final) == {"plant", "observer", "controller"}


def test_the_state_and_the_carry_are_named():
    m = anic.build(anic.resolve("case1", {"simulation.duration": 0.01}))
    s = engine.init_state(m)
    ps, os_, cs, aux = s
    assert (s.plant, s.observer, s.controller, s.aux) == (ps, os_, cs, aux)
    c = engine._carry0(m)
    assert int(c.k) == 0 and c.state.plant is not None and not bool(c.diverged) and np.isnan(float(c.t_div))


def test_diverged_is_named_in_the_run():
    m = anic.build(anic.resolve("case1", {"simulation.duration": 0.05, "simulation.max_state": 5.0}))
    run = engine.simulate(m)
    assert bool(run.diverged) and float(run.diverged_at_s) == 0.0 and np.isnan(np.asarray(run.signals["u"])).all()


def test_stack_is_numpy_and_the_same_as_stacking_device_arrays():
    ms = [anic.build(anic.resolve("case1", {"simulation.duration": 0.01, "environment.K_e": k})) for k in (1500.0, 3000.0)]
    st = engine.stack(ms)
    dev = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *ms)
    assert jax.tree_util.tree_structure(st) == jax.tree_util.tree_structure(dev)
    for a, b in zip(jax.tree_util.tree_leaves(st), jax.tree_util.tree_leaves(dev)):
        assert isinstance(a, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, np.asarray(b))
