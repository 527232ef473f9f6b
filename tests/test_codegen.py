"""anic.codegen: a jaxpr written out as C99 computes what XLA computes (docs/realtime.md).

Each function below exercises one family of primitives the emitter writes (element-wise with NumPy
broadcasting, integers and booleans, reductions, contractions, run-time gathers and scatters, sorting,
LU and triangular solves, a run-time ``cond``, the moves that become views or copies); the C result
must equal ``jax.jit``'s to rounding. A primitive the emitter does not know is an error naming it.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import anic
from anic.codegen import UnsupportedPrimitive, emit_function
from anic.codegen.cbuild import CallableC, compile_shared
from anic.codegen.emit import emit_source

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler on PATH")

anic.configure()
RNG = np.random.default_rng(7)
X = RNG.normal(size=(3, 4))
V = RNG.normal(size=4)
A = RNG.normal(size=(4, 4)) + 4 * np.eye(4)
IDX = np.array([2, 0, 3], dtype=np.int32)


def _elementwise(x, v):
    y = jnp.sin(x) * v + jnp.exp(-(x**2)) - jnp.sqrt(jnp.abs(x)) / (1.0 + v**-2)
    z = jnp.maximum(x, 0.1 * v) + jnp.minimum(x, -v) + jnp.clip(x, -0.5, 0.5) + jnp.arctan2(x, v) + jnp.tanh(x) + jnp.log1p(jnp.abs(x))
    return y + z, x[:, :1] * x  # (3, 1) broadcast against (3, 4)


def _integers(x, i):
    k = (x * 10).astype(jnp.int32)
    b = (x > 0) & ~(x > 1.0) | (k % 3 == 0)
    return k // 2 + i[0], jnp.where(b, x, -x), jnp.sign(k), jnp.argmax(x, axis=1), b.any(), jnp.isfinite(x / x).all()


def _reductions(x):
    return x.sum(), x.sum(axis=0), x.max(axis=1), x.min(), jnp.prod(x[0]), jnp.cumsum(x, axis=1), jnp.linalg.norm(x, axis=1)


def _contractions(x, a):
    b = jnp.stack([a, a.T])
    return a @ a.T, x @ a, jnp.einsum("bij,bjk->bik", b, b), jnp.outer(x[0], x[1]), jnp.tensordot(x, x, axes=([1], [1]))


def _indexing(x, v, i):
    return (
        v[i],  # a run-time gather
        x[:, i],
        v.at[i[0]].set(9.0),  # a scatter
        v.at[i].add(1.0),
        jax.lax.dynamic_slice(x, (i[1], i[0] - 1), (2, 2)),  # clamped start
        jax.lax.dynamic_update_slice(x, jnp.ones((1, 2)), (i[0], i[2])),
        jnp.take(v, i + 10, mode="clip"),
        jnp.sort(v),
        jnp.argsort(-v),
        v.at[i + 2].get(mode="fill", fill_value=-7.0),  # out of bounds: the fill value
        v.at[i + 2].set(5.0),  # out of bounds: dropped
    )


def _linear_algebra(a, v):
    lower = jnp.tril(a)
    return (
        jnp.linalg.solve(a, v),
        jnp.linalg.solve(a, jnp.eye(4)),
        jax.scipy.linalg.solve_triangular(lower, v, lower=True),
        jax.scipy.linalg.solve_triangular(lower, a, lower=True, trans=1),
        jax.lax.linalg.triangular_solve(jnp.triu(a), a, left_side=False, lower=False),
        jnp.linalg.inv(a),
        jnp.linalg.det(a),
        jnp.linalg.solve(a[jnp.array([2, 0, 3, 1])], v),
        *jax.lax.linalg.lu(a[jnp.array([2, 0, 3, 1])] - 3.0),  # the factors, the pivots, the permutation
    )


def _control_flow(x, v):
    def branch(k):
        return lambda y: y * (k + 1.0)

    r = jax.lax.cond(v[0] > 0, lambda y: jnp.cos(y), lambda y: y**3, x)
    s = jax.lax.switch(jnp.argmax(v), [branch(k) for k in range(4)], v)
    return r, s


def _moves(x, v):
    return (
        x.T,
        x[::-1, 1:3],
        jnp.concatenate([v, x[1], v[:2]]),
        jnp.pad(x, ((1, 0), (0, 2)), constant_values=-1.0),
        jnp.broadcast_to(v, (2, 4)),
        jnp.reshape(x, (4, 3))[1],
        jnp.split(v, 2)[1],
        x[1:2].squeeze(),
        jnp.tile(v[:2], 3),
    )


def _random_and_loops(key_data, v):
    key = jax.random.wrap_key_data(key_data)
    k1, k2 = jax.random.split(jax.random.fold_in(key, 7))

    def body(c, x):
        c = c * 0.9 + jnp.sin(x)
        return c, c.sum()

    c, ys = jax.lax.scan(body, v, jnp.stack([v, 2 * v, -v]))
    c2, ys2 = jax.lax.scan(lambda c, x: (c[::-1] + x, c[0]), v, v, reverse=True)
    bits = jax.random.bits(k2, (3,), jnp.uint32)
    u = (bits >> 3) ^ (bits << 5)  # uint32 wrap-around
    return (
        jax.random.normal(k1, (5,)),
        jax.random.uniform(k2, (2, 3)),
        jax.lax.erf_inv(jnp.array([-0.999999, -0.3, 0.0, 0.5, 0.9999999999])),
        c,
        ys,
        c2,
        ys2,
        bits,
        u,
        jnp.round(v * 3.3),
        jnp.round(jnp.array([0.5, 1.5, -2.5]), 0),
    )


CASES = {
    "random_and_loops": (_random_and_loops, (np.array([0, 42], dtype=np.uint32), V)),
    "elementwise": (_elementwise, (X, V)),
    "integers": (_integers, (X, IDX)),
    "reductions": (_reductions, (X,)),
    "contractions": (_contractions, (X, A)),
    "indexing": (_indexing, (X, V, IDX)),
    "linear_algebra": (_linear_algebra, (A, V)),
    "control_flow": (_control_flow, (X, V)),
    "control_flow_other_branch": (_control_flow, (X, -V)),
    "moves": (_moves, (X, V)),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_c_computes_what_xla_computes(case):
    fun, args = CASES[case]
    fn = emit_function(fun, *args, name=f"t_{case}")
    got = jax.tree_util.tree_leaves(CallableC(fn)(*args))
    want = jax.tree_util.tree_leaves(jax.jit(fun)(*args))
    assert len(got) == len(want)
    for g, w in zip(got, want):
        w = np.asarray(w)
        assert g.shape == w.shape and g.dtype == w.dtype, (case, g.shape, w.shape, g.dtype, w.dtype)
        if w.dtype.kind == "f":
            np.testing.assert_allclose(g, w, rtol=1e-12, atol=1e-12 * max(1.0, float(np.max(np.abs(w)))), err_msg=case)
        else:
            np.testing.assert_array_equal(g, w, err_msg=case)


@jax.jit
def _kin(q, k):
    """A sub-program large enough to share (>= SHARE_MIN_EQNS): a chain, an integer and a boolean."""
    c, s = jnp.cos(q), jnp.sin(q)
    x = q
    for j in range(8):
        x = c * x - s * jnp.roll(x, 1) + 0.1 * j
    return x, k + 1, x > 0, q  # the last: an input passed through


@jax.jit
def _dyn(q, k):
    a, k1, b, q_ = _kin(q, k)  # a shared call inside a shared function
    a2, _, _, _ = _kin(a, k1)
    return jnp.where(b, a2, -a2) + q_, k1


def _shared_calls(q, k):
    y1, k1 = _dyn(q, k)
    y2, _ = _dyn(2 * q, k1)
    y3, _ = _dyn(q, k)  # the same call on the same values: made once
    y4, _ = _dyn(jnp.ones(4), k)  # a constant argument: inlined
    c, ys = jax.lax.scan(lambda c, x: (_dyn(c, k)[0] * 0.5 + x, _kin(c, k)[2]), q, jnp.stack([q, -q]))
    return y1, y2, y3, y4, k1, c, ys


def test_a_sub_program_called_from_several_places_is_one_shared_function():
    """``share=True``: each jitted sub-program with several call sites is written once (nested, inside
    a loop, with integer and boolean values) and computes what the inlined C and XLA compute."""
    k = np.array([3], dtype=np.int32)
    inline = emit_function(_shared_calls, V, k, name="t_inline")
    fn = emit_function(_shared_calls, V, k, name="t_shared", share=True)
    assert fn.source.count("static void t_shared_f") == 2  # _dyn and _kin, once each
    # the top: _dyn twice (the repeat reuses the first, the constant one is inlined), the loop: _dyn and _kin,
    # inside _dyn: _kin twice
    assert fn.primitives["call"] == 2 + 2 + 2
    assert len(fn.source) < 0.7 * len(inline.source)
    got = jax.tree_util.tree_leaves(CallableC(fn)(V, k))
    for g, i, w in zip(got, jax.tree_util.tree_leaves(CallableC(inline)(V, k)), jax.tree_util.tree_leaves(jax.jit(_shared_calls)(V, k))):
        np.testing.assert_array_equal(g, i)  # the same operations in the same order
        np.testing.assert_allclose(g, np.asarray(w), rtol=1e-12, atol=1e-12)


def test_an_operation_repeated_on_the_same_values_is_computed_once():
    """Common subexpressions (the arm's sin q in fk, J, M and the bias): one statement per distinct
    operation on the same values; a different operand or parameter is its own statement."""

    def f(x, v):
        a = jnp.sin(x) * jnp.sin(x) + jnp.sin(2 * x)
        b = jax.jit(lambda y: jnp.cos(y).sum(axis=0))(x) + jax.jit(lambda y: jnp.cos(y).sum(axis=0))(x) + jnp.cos(x).sum(axis=1)[0]
        return a, b

    fn = emit_function(f, X, V, name="t_cse")
    assert fn.primitives["sin"] == 2 and fn.primitives["cos"] == 1 and fn.primitives["reduce_sum"] == 2
    for g, w in zip(jax.tree_util.tree_leaves(CallableC(fn)(X, V)), jax.tree_util.tree_leaves(jax.jit(f)(X, V))):
        np.testing.assert_allclose(g, np.asarray(w), rtol=1e-13, atol=1e-13)


def test_a_state_updated_in_place_reads_every_input_first():
    """The generated function writes its outputs after reading every input, so a caller may pass the
    same buffer as input and output (the controller's state); a passed-through input too."""

    def f(x, y):
        return y, x + y  # out0 is input 1 passed through, out1 reads input 0

    fn = emit_function(f, V, V, name="t_swap")
    cf = CallableC(fn).cfun
    a, b = V.copy(), 2 * V.copy()
    D, Int = np.zeros(max(fn.n_double, 1)), np.zeros(max(fn.n_int, 1), np.int64)
    cf(*[ctypes.c_void_p(z.ctypes.data) for z in (a, b, a, b, D, Int)])  # out0 -> a (input 0), out1 -> b (input 1)
    np.testing.assert_array_equal(a, 2 * V)
    np.testing.assert_array_equal(b, 3 * V)


def test_work_arrays_are_reused_once_a_value_is_dead():
    """Storage is first fit over live values: a long chain needs the room of a few links, not all."""

    def chain(v):
        for _ in range(50):
            v = jnp.sin(v) + 1.0
        return v

    fn = emit_function(chain, V, name="t_chain")
    assert fn.n_double <= 3 * V.size
    np.testing.assert_allclose(CallableC(fn)(V), jax.jit(chain)(V), rtol=1e-13)


@pytest.mark.parametrize(
    "fun, name",
    [
        (lambda v: jax.lax.while_loop(lambda c: c[0] < 3.0, lambda c: c + 1.0, v), "while"),
        (lambda v: jax.lax.top_k(v, 2)[0], "top_k"),
    ],
)
def test_an_unknown_primitive_is_an_error_naming_it(fun, name):
    with pytest.raises(UnsupportedPrimitive) as e:
        emit_function(fun, V)
    assert f"`{name}`" in str(e.value) and e.value.primitive == name


def test_a_float32_value_is_refused_with_the_fix():
    with pytest.raises(anic.AnicError, match="float32"):
        emit_function(lambda v: v.astype(jnp.float32) * 2, V)


def test_the_generated_source_is_strict_c99_without_heap_or_threads(tmp_path):
    """``-std=c99 -pedantic -Wall -Wextra -Werror`` and no allocation or thread symbol in the object."""
    fn = emit_function(_linear_algebra, A, V, name="t_la")
    src = tmp_path / "la.c"
    src.write_text(emit_source([fn]))
    obj = tmp_path / "la.o"
    cc = shutil.which("cc") or shutil.which("gcc")
    subprocess.run([cc, "-std=c99", "-pedantic", "-O2", "-Wall", "-Wextra", "-Werror", "-c", str(src), "-o", str(obj)], check=True)
    undefined = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout.split()
    assert not {"malloc", "calloc", "realloc", "free"} & set(undefined)
    assert not [s for s in undefined if s.startswith("pthread")]
    assert compile_shared(emit_source([fn]), name="t_la").exists()
