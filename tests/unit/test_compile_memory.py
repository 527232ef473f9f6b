"""Compiled programs against Linux's memory-map limit (anic._setup.release_compiled).

XLA:CPU links each kernel of a compiled program into mappings of its own; JAX and the engine keep every
program, so a process that compiles ~100 shapes reaches ``vm.max_map_count`` and the next compile
segfaults (the full suite did, at ~460 tests). The guard in :func:`anic.configure` drops the caches
past ``MAP_SHARE`` of the limit; these tests pin that it does, that it gives the mappings back, that
the re-compiled program computes the same numbers, and that it stays quiet otherwise.
"""

import jax
import numpy as np
import pytest

import anic
from anic import _setup, engine

pytestmark = pytest.mark.skipif(_setup.map_count() is None or _setup._map_limit() is None, reason="Linux only")


def _model(duration_s):
    return anic.build(anic.resolve("case1", {"simulation.duration": duration_s}))


def _compile_something(k):
    jax.jit(lambda x: x * k + 1.0)(np.float64(k))  # a fresh tiny program: one compile


def _q(out):
    return np.asarray(out[0]["q"])


def test_compiled_programs_hold_mappings_and_the_guard_gives_them_back(monkeypatch, capfd):
    anic.configure()
    m = _model(0.037)  # a shape no other test compiles
    before = _setup.map_count()
    first = engine.simulate(m)
    fn, fresh = engine.compiled(m)
    held = _setup.map_count()
    assert held - before > 100, "a run program is expected to hold hundreds of mappings (the guard's premise)"
    assert fresh and engine._COMPILED
    _compile_something(3.0)  # a compile since configure()'s last look
    held = _setup.map_count()

    monkeypatch.setattr(_setup, "MAP_SHARE", (held - 50) / _setup._map_limit())
    released = _setup.released
    anic.configure()  # what every entry point calls first: it looks, and drops
    assert _setup.released == released + 1
    assert not engine._COMPILED, "the engine's own cache of compiled programs is dropped with JAX's"
    assert "vm.max_map_count" in capfd.readouterr().err  # said, not silent
    again = engine.simulate(m)  # compiled anew, the same numbers
    np.testing.assert_array_equal(_q(again), _q(first))
    del fn
    monkeypatch.setattr(_setup, "MAP_SHARE", 1.0)
    _setup.release_compiled(force=True)
    assert _setup.map_count() < held - 100, "dropping the caches returns the program's mappings"


def test_the_guard_looks_only_after_a_compile_and_only_past_its_share(monkeypatch):
    anic.configure()
    _setup.release_compiled(force=True)
    released = _setup.released
    monkeypatch.setattr(_setup, "MAP_SHARE", 0.0)  # any look would drop
    anic.configure()  # nothing compiled since the last look: no look
    assert _setup.released == released
    monkeypatch.setattr(_setup, "MAP_SHARE", 0.99)
    _compile_something(5.0)
    anic.configure()  # a look, far below the share: nothing dropped
    assert _setup.released == released
    _compile_something(7.0)
    monkeypatch.setattr(_setup, "MAP_SHARE", 0.0)
    anic.configure()
    assert _setup.released == released + 1
