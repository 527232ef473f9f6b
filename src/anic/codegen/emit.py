"""A jaxpr written out as one C99 function: generated from the step JAX runs, never ported by hand.

:func:`emit_function` traces a Python function (as :func:`jax.jit` would) and walks its jaxpr:

1. **flatten** — nested calls (``jit``, ``custom_jvp_call``, ``custom_vjp_call``, ``remat``, the
   ``solve`` of ``custom_linear_solve``) are inlined; a ``cond`` whose index is known at trace time
   (``platform_index``: this is the CPU) is its branch, one with a run-time index computes every
   branch and selects (the step is pure); every equation whose inputs are all constants is
   evaluated once, here, with JAX itself (``iota``, index arithmetic); unread results are dropped.
2. **views** — an equation that only moves elements (reshape, squeeze, slice, split, transpose,
   broadcast, concatenate, pad, a gather at constant indices, ...) is evaluated on element *codes*
   (JAX runs it on ``arange``) to learn which input element each output element is; a contiguous
   run of one input becomes an alias (no code), anything else a copy.
3. **storage** — every other value gets a slot in one of two work arrays the caller owns
   (``double`` for floating values, ``int64_t`` for integers and booleans), reused once the value
   is dead (first fit); constants become ``static const`` tables (hexadecimal float literals: the
   values are exact).
4. **C** — one loop (or one statement) per equation; the element-wise operations are C99's
   (``<math.h>``), with XLA's NaN-propagating ``max``/``min`` and saturating float→int conversion.

What the C does is what XLA does up to floating-point rounding: the order of a sum, the
polynomial of a transcendental function, FMA contraction (the build files pass
``-ffp-contract=off``). A primitive the emitter does not know raises :class:`UnsupportedPrimitive`
naming it. The generated function takes ``const double *`` / ``const int64_t *`` inputs and
``double *`` / ``int64_t *`` outputs in the order of the flattened pytrees (booleans as 0/1 in
``int64_t``), then the two work arrays; it allocates nothing, calls nothing but ``<math.h>``, and
touches no global state.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass, field
from typing import Any

import jax
import numpy as np
from jax._src import core as jcore
from jax._src.random import prng as _prng
from jax._src.random.threefry2x32 import _threefry2x32_lowering

from ..errors import UnsupportedPrimitive
from .xla_expand import scalar_function

__all__ = ["CFunction", "UnsupportedPrimitive", "emit_function", "emit_source"]


# ----------------------------------------------------------------------------------------- values


def _pool(dtype) -> str:
    dt = np.dtype(dtype)
    if dt == np.float64:
        return "d"
    if dt.kind in "iub":
        return "i"
    raise UnsupportedPrimitive(f"dtype {dt}", "the emitter writes float64, integer and boolean values only (enable x64)")


@dataclass(eq=False)
class Val:
    """One array value of the flattened program: where it lives and its shape."""

    shape: tuple
    dtype: Any
    const: np.ndarray | None = None  # the value, when known at trace time
    base: Val | None = None  # a view: the storage of ``base`` from element ``offset`` on
    offset: int = 0
    slot: int | None = None  # own storage: offset in its pool
    arg: str | None = None  # an input of the function: the C name of its pointer
    last_use: int = -1
    dyn: tuple = ()  # a view inside a scan: (C loop variable, stride) terms added to ``offset``

    @property
    def size(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64))

    @property
    def pool(self) -> str:
        return _pool(self.dtype)

    def root(self) -> Val:
        v = self
        while v.base is not None:
            v = v.base
        return v

    def root_offset(self) -> int:
        v, off = self, 0
        while v.base is not None:
            off += v.offset
            v = v.base
        return off

    def dyn_offset(self) -> str:
        """The run-time part of the offset into the root (loop variables of enclosing scans)."""
        v, terms = self, []
        while v.base is not None:
            terms += [f"{var} * {stride}" for var, stride in v.dyn]
            v = v.base
        return " + ".join(terms)


@dataclass
class Eqn:
    prim: str
    ins: list  # of Val
    outs: list  # of Val
    params: dict
    primitive: Any = None


@dataclass
class CFunction:
    """One generated function: ``source`` (its static tables and its body), ``declaration`` (the
    prototype), the shapes and dtypes of its inputs and outputs, and the sizes of the two work arrays
    (``n_double`` doubles, ``n_int`` int64_t) the caller passes."""

    name: str
    declaration: str
    source: str
    inputs: list  # (shape, dtype) per flattened input
    outputs: list  # (shape, dtype) per flattened output
    n_double: int
    n_int: int
    in_tree: Any = None
    out_tree: Any = None
    primitives: dict = field(default_factory=dict)  # count per primitive in the flattened program
    packed: bool = False  # the pointers passed in two arrays (emit_function)


# ---------------------------------------------------------------------------------------- flatten

_CALLS = {"jit": "jaxpr", "pjit": "jaxpr", "closed_call": "call_jaxpr", "core_call": "call_jaxpr", "remat": "jaxpr", "checkpoint": "jaxpr"}
_CUSTOM = {"custom_jvp_call": "call_jaxpr", "custom_vjp_call": "call_jaxpr", "custom_vjp_call_jaxpr": "fun_jaxpr"}
#: equations that only pass their input(s) through
_IDENTITY = {"optimization_barrier", "copy", "copy_p", "stop_gradient", "reduce_precision"}
#: equations that only move elements (views or copies), learned by running them on element codes
_MOVES = {
    "reshape",
    "squeeze",
    "expand_dims",
    "broadcast_in_dim",
    "transpose",
    "slice",
    "rev",
    "concatenate",
    "pad",
    "split",
    "stack",
    "tile",
    "remap",  # internal: a move given by its element map (layout operations on PRNG keys)
}


def _jaxpr_of(p):
    """(jaxpr, consts) of a ClosedJaxpr or an open Jaxpr."""
    if hasattr(p, "jaxpr") and hasattr(p, "consts"):
        return p.jaxpr, list(p.consts)
    return p, []


class _Shared:
    """Sub-programs emitted once as ``static`` C functions and called (``emit_function(share=True)``):
    a ``jit`` whose jaxpr has at least two call sites and :data:`SHARE_MIN_EQNS` equations (an arm's
    forward dynamics, called by each RK4 stage; its kinematics, called by fk, J, M and the bias).
    The arithmetic is the same in the same order (only where it lives changes); the C shrinks by the
    copies, and so does its compile time."""

    def __init__(self, prefix: str, closed):
        self.prefix = prefix
        self.uses: dict[int, int] = {}
        self.sizes: dict[int, int] = {}
        self.functions: dict[int, CFunction] = {}
        self.order: list[CFunction] = []  # callees before their callers
        self._count(closed.jaxpr)

    def _count(self, jaxpr) -> int:
        n = 0
        for e in jaxpr.eqns:
            n += 1
            if e.primitive.name in ("jit", "pjit"):
                self.uses[id(e.params["jaxpr"])] = self.uses.get(id(e.params["jaxpr"]), 0) + 1
            for v in e.params.values():
                for sub in v if isinstance(v, (tuple, list)) else (v,):
                    j = getattr(sub, "jaxpr", sub)
                    if hasattr(j, "eqns"):
                        k = self._count(j)
                        self.sizes[id(sub)] = k
                        n += k
        return n

    def wants(self, closed) -> bool:
        return self.uses.get(id(closed), 0) >= 2 and self.sizes.get(id(closed), 0) >= SHARE_MIN_EQNS

    def function(self, closed) -> CFunction:
        if id(closed) not in self.functions:
            name = f"{self.prefix}_f{len(self.functions)}"
            self.functions[id(closed)] = None  # type: ignore[assignment]  # the name is taken
            fn = _emit_closed(closed, name, shared=self, static=True)
            self.functions[id(closed)] = fn
            self.order.append(fn)
        return self.functions[id(closed)]


#: the smallest sub-program (equations, nested ones included) that ``share=True`` emits as a function
SHARE_MIN_EQNS = 30


class _Program:
    def __init__(self, shared: _Shared | None = None):
        self.eqns: list[Eqn] = []
        self.shared = shared
        self.calls: dict = {}  # (operation or callee, input ids) -> (inputs, outputs): repeated on the same values, made once

    # the values of one jaxpr, with its inputs bound to ``args`` (Vals)
    def inline(self, jaxpr, consts, args) -> list:
        env: dict = {}

        def read(a):
            if isinstance(a, jcore.Literal):
                return _constant(np.asarray(a.val, dtype=a.aval.dtype))  # type: ignore[attr-defined]
            return env[a]

        for v, c in zip(jaxpr.constvars, consts):
            env[v] = _constant(np.asarray(c))
        for v, a in zip(jaxpr.invars, args):
            env[v] = a
        for e in jaxpr.eqns:
            ins = [read(a) for a in e.invars]
            outs = self.equation(e, ins)
            for v, o in zip(e.outvars, outs):
                if not isinstance(v, jcore.DropVar):
                    env[v] = o
        return [read(a) for a in jaxpr.outvars]

    def equation(self, e, ins) -> list:
        name = e.primitive.name
        avals = [v.aval for v in e.outvars]
        if name in ("jit", "pjit") and self.shared is not None and self.shared.wants(e.params["jaxpr"]):
            if not any(x.const is not None for x in ins):  # a constant argument: inlined, to fold
                return self.call(e.params["jaxpr"], ins)
        if name in _CALLS or name in _CUSTOM:
            key = _CALLS.get(name) or _CUSTOM[name]
            sub, consts = _jaxpr_of(e.params[key])
            return self.inline(sub, consts, ins)
        if name in _IDENTITY:
            return list(ins)
        if name == "custom_linear_solve":
            n = e.params["const_lengths"]
            skip = n.matvec + n.vecmat
            solve_consts = ins[skip : skip + n.solve]
            b = ins[skip + n.solve + n.transpose_solve :]
            sub, consts = _jaxpr_of(e.params["jaxprs"].solve)
            return self.inline(sub, consts, [*solve_consts, *b])
        if name == "platform_index":
            return [_constant(np.asarray(_platform_index(e.params["platforms"]), dtype=avals[0].dtype))]
        if name == "cond":
            index, ops = ins[0], ins[1:]
            branches = e.params["branches"]
            if index.const is not None:
                k = int(np.clip(index.const, 0, len(branches) - 1))
                sub, consts = _jaxpr_of(branches[k])
                return self.inline(sub, consts, ops)
            results = []
            for b in branches:
                sub, consts = _jaxpr_of(b)
                results.append(self.inline(sub, consts, ops))
            idx = self.add(
                "clamp", [_constant(np.asarray(0, index.dtype)), index, _constant(np.asarray(len(branches) - 1, index.dtype))], [index], {}
            )
            return [self.add("select_n", [idx[0], *outs], [outs[0]], {})[0] for outs in zip(*results)]
        if name == "while":
            raise UnsupportedPrimitive(
                name, "a loop of a data-dependent trip count is not emitted; use lax.scan or lax.fori_loop with a fixed count"
            )
        if name == "scan":
            return self.scan(e, ins)
        if name in ("random_wrap", "random_unwrap"):  # a key is its data (uint32[..., 2] for threefry)
            return list(ins)
        if name in _RANDOM:
            return self.inline_traced(_RANDOM[name](e), ins)
        if name == "threefry2x32":
            return self.inline_traced(functools.partial(_threefry2x32_lowering, use_rolled_loops=False), ins)
        if any(_is_key(a) for a in avals):
            return self.key_move(e, ins)
        outs = [Val(tuple(a.shape), a.dtype) for a in avals]
        out_size = sum(int(np.prod(a.shape, dtype=np.int64)) for a in avals)
        in_size = sum(x.size for x in ins)
        small = out_size <= 1024 or out_size <= 4 * in_size  # a broadcast or iota of 10^5 elements stays code, not a table
        if small and all(x.const is not None for x in ins) and name not in ("rng_bit_generator", "random_bits"):
            vals = e.primitive.bind(*[x.const for x in ins], **e.params)
            vals = vals if e.primitive.multiple_results else [vals]
            return [_constant(np.asarray(v)) for v in vals]
        key = _cse_key(name, ins, e.params)
        if key is not None and key in self.calls:  # the same operation on the same values: computed once
            return self.calls[key][1]
        self.eqns.append(Eqn(name, ins, outs, dict(e.params), e.primitive))
        if key is not None:
            self.calls[key] = (ins, outs)  # the inputs held: their ids stay theirs
        return outs

    def key_move(self, e, ins) -> list:
        """A layout operation on PRNG keys (slicing the keys of a split, ...): the same move of whole
        keys on their data (each key is its trailing ``uint32[2]``)."""
        name = e.primitive.name
        if name not in _MOVES:
            raise UnsupportedPrimitive(name, "on PRNG keys (only layout operations on keys are emitted)")
        logical = [np.arange(int(np.prod(v.aval.shape, dtype=np.int64)), dtype=np.int64).reshape(v.aval.shape) for v in e.invars]
        starts = np.cumsum([0] + [a.size for a in logical])
        codes = [a + s0 for a, s0 in zip(logical, starts)]
        params = dict(e.params)
        if name == "broadcast_in_dim":
            params["sharding"] = None
        vals = e.primitive.bind(*codes, **params)
        vals = vals if e.primitive.multiple_results else [vals]
        width = int(ins[0].size // max(logical[0].size, 1))  # the data of one key
        maps, outs = [], []
        for v, m in zip(e.outvars, vals):
            m = np.asarray(m).reshape(-1)
            maps.append((m[:, None] * width + np.arange(width)[None, :]).reshape(-1))
            phys = jcore.physical_aval(v.aval)
            outs.append(Val(tuple(phys.shape), phys.dtype))
        self.eqns.append(Eqn("remap", ins, outs, {"maps": maps}))
        return outs

    def inline_traced(self, fun, ins) -> list:
        """Inline ``fun`` (a JAX-traceable function of arrays) traced at the shapes of ``ins``."""
        closed = jax.make_jaxpr(fun)(*[jax.ShapeDtypeStruct(x.shape, x.dtype) for x in ins])
        out = self.inline(closed.jaxpr, closed.consts, ins)
        return out

    def scan(self, e, ins) -> list:
        """``lax.scan``: a C loop. The final carry's storage is the loop's carry; each iteration reads
        its slice of ``xs`` through a view at the loop variable's offset and writes its slice of ``ys``."""
        p = e.params
        nc, nk, length = int(p["num_consts"]), int(p["num_carry"]), int(p["length"])
        consts, xs = ins[:nc], ins[nc + nk :]
        outs = [Val(tuple(v.aval.shape), v.aval.dtype) for v in e.outvars]
        carry = outs[:nk]
        var = f"k{len(_LOOP_IDS)}"
        _LOOP_IDS.append(var)
        slices = []
        for x in xs:
            step = int(np.prod(x.shape[1:], dtype=np.int64))
            slices.append(Val(tuple(x.shape[1:]), x.dtype, base=x, dyn=((var, step),)))
        body = _Program(self.shared)
        sub, sub_consts = _jaxpr_of(p["jaxpr"])
        body_outs = body.inline(sub, sub_consts, [*consts, *carry, *slices])
        eqns = _dead_code(body.eqns, body_outs)
        self.eqns.append(
            Eqn(
                "scan",
                ins,
                outs,
                dict(length=length, reverse=bool(p["reverse"]), num_consts=nc, num_carry=nk, body=eqns, body_outs=body_outs, var=var),
            )
        )
        return outs

    def call(self, closed, ins) -> list:
        """A call of the shared function of ``closed``: its outputs, and its work arrays as two scratch
        values that live for the call only."""
        assert self.shared is not None
        key = (id(closed), tuple(id(x) for x in ins))
        if key in self.calls:
            return self.calls[key][1]
        fn = self.shared.function(closed)
        outs = [Val(tuple(v.aval.shape), v.aval.dtype) for v in closed.jaxpr.outvars]
        scratch = [Val((max(fn.n_double, 1),), np.dtype(np.float64)), Val((max(fn.n_int, 1),), np.dtype(np.int64))]
        self.eqns.append(Eqn("call", ins, outs + scratch, {"fn": fn}))
        self.calls[key] = (ins, outs)
        return outs

    def add(self, prim, ins, like, params) -> list:
        outs = [Val(tuple(v.shape), v.dtype) for v in like]
        self.eqns.append(Eqn(prim, ins, outs, params))
        return outs


_SIMPLE = (bool, int, float, str, type(None), np.dtype, np.generic)


def _cse_key(name: str, ins: list, params: dict):
    """What identifies an equation for common-subexpression elimination (the arm's sin q, cos q,
    evaluated by fk, J, M and the bias alike): the primitive, its parameters and the identity of its
    input values; None where a parameter is not a plain value (a jaxpr, an array) or the primitive
    draws random numbers."""
    if name in ("rng_bit_generator", "random_bits", "remap", "rng_uniform"):
        return None
    items: list[tuple[str, Any]] = []
    for k, v in sorted(params.items()):
        if isinstance(v, tuple) and all(
            isinstance(x, _SIMPLE) or (isinstance(x, tuple) and all(isinstance(y, _SIMPLE) for y in x)) for x in v
        ):
            items.append((k, v))
        elif isinstance(v, _SIMPLE) or type(v).__name__ in (
            "GatherDimensionNumbers",
            "ScatterDimensionNumbers",
            "GatherScatterMode",
            "RoundingMethod",
            "Precision",
            "DotAlgorithmPreset",
        ):
            items.append((k, repr(v)))
        else:
            return None
    return (name, tuple(id(x) for x in ins), tuple(items))


#: the loop variables handed out (unique names for nested and successive scans of one emission)
_LOOP_IDS: list[str] = []


def _random_impl(e):
    """The implementation of a key-array primitive on the keys' data (what JAX lowers it to)."""
    impl = e.invars[0].aval.dtype._impl
    name, p = e.primitive.name, e.params
    ndim = len(e.invars[0].aval.shape)
    if name == "random_bits":
        return lambda keys: _prng.random_bits_impl_base(impl, keys, ndim, bit_width=p["bit_width"], shape=p["shape"])
    if name == "random_split":
        return lambda keys: _prng.random_split_impl_base(impl, keys, ndim, shape=p["shape"])
    if name == "random_fold_in":
        return lambda keys, msgs: _prng.random_fold_in_impl_base(impl, keys, msgs, e.invars[0].aval.shape)
    raise UnsupportedPrimitive(name)


_RANDOM = {"random_bits": _random_impl, "random_split": _random_impl, "random_fold_in": _random_impl}


def _constant(a: np.ndarray) -> Val:
    return Val(tuple(a.shape), a.dtype, const=a)


def _platform_index(platforms) -> int:
    for i, p in enumerate(platforms):
        if p is not None and "cpu" in p:
            return i
    for i, p in enumerate(platforms):
        if p is None:
            return i
    raise UnsupportedPrimitive("platform_index", f"no branch for the CPU among {platforms}")


def _dead_code(eqns: list[Eqn], outputs: list[Val]) -> list[Eqn]:
    live = {id(v) for v in outputs}
    kept = []
    for e in reversed(eqns):
        if any(id(o) in live for o in e.outs):
            kept.append(e)
            live.update(id(x) for x in e.ins)
    return kept[::-1]


# ------------------------------------------------------------------------------------------ views


def _is_key(aval) -> bool:
    return jax.dtypes.issubdtype(aval.dtype, jax.dtypes.prng_key)


def _element_map(e: Eqn):
    """For a move equation: per output, the int64 array of source codes (input j's element i has code
    base_j + i), learned by running the primitive on the codes; -1 marks a fill value."""
    if e.prim == "remap":
        return e.params["maps"]
    codes, base = [], 0
    for x in e.ins:
        codes.append(np.arange(base, base + x.size, dtype=np.int64).reshape(x.shape))
        base += x.size
    params = dict(e.params)
    if e.prim == "broadcast_in_dim":
        params["sharding"] = None
    vals = e.primitive.bind(*codes, **params)
    vals = vals if e.primitive.multiple_results else [vals]
    return [np.asarray(v).reshape(-1) for v in vals]


def _as_view(e: Eqn, maps) -> bool:
    """Make each output of a move equation a view of its input where it is one contiguous run of it
    in order (and of the same pool); True if all outputs became views."""
    starts = np.cumsum([0] + [x.size for x in e.ins])
    views: list[tuple[Val, int] | None] = []
    for out, m in zip(e.outs, maps):
        if out.size == 0:
            views.append(None)
            continue
        j = int(np.searchsorted(starts, m[0], side="right") - 1)
        src = e.ins[j]
        off = int(m[0] - starts[j])
        if src.const is not None or src.pool != out.pool or not np.array_equal(m, np.arange(m[0], m[0] + out.size)):
            return False
        if off + out.size > src.size:
            return False
        views.append((src, off))
    for out, v in zip(e.outs, views):
        if v is not None:
            out.base, out.offset = v
    return True


# ------------------------------------------------------------------------------------------------ C


def _lit(x, dtype) -> str:
    dt = np.dtype(dtype)
    if dt.kind == "f":
        f = float(x)
        if math.isnan(f):
            return "NAN"
        if math.isinf(f):
            return "INFINITY" if f > 0 else "(-INFINITY)"
        return f.hex() if f != 0 else ("-0.0" if math.copysign(1, f) < 0 else "0.0")
    v = int(x)
    if v == -(2**63):
        return "INT64_MIN"
    return f"INT64_C({v})"


_UNARY_F = {
    "neg": "(-{0})",
    "abs": "fabs({0})",
    "sqrt": "sqrt({0})",
    "rsqrt": "(1.0 / sqrt({0}))",
    "cbrt": "cbrt({0})",
    "exp": "exp({0})",
    "exp2": "exp2({0})",
    "expm1": "expm1({0})",
    "log": "log({0})",
    "log1p": "log1p({0})",
    "sin": "sin({0})",
    "cos": "cos({0})",
    "tan": "tan({0})",
    "asin": "asin({0})",
    "acos": "acos({0})",
    "atan": "atan({0})",
    "sinh": "sinh({0})",
    "cosh": "cosh({0})",
    "tanh": "tanh({0})",
    "asinh": "asinh({0})",
    "acosh": "acosh({0})",
    "atanh": "atanh({0})",
    "erf": "erf({0})",
    "erfc": "erfc({0})",
    "lgamma": "lgamma({0})",
    "floor": "floor({0})",
    "ceil": "ceil({0})",
    "logistic": "(1.0 / (1.0 + exp(-({0}))))",
    "sign": "anic_signf({0})",
    "square": "({0} * {0})",
    "is_finite": "(isfinite({0}) ? 1 : 0)",
    "erf_inv": "anic_erfinv({0})",
}
_UNARY_I = {"neg": "(-{0})", "abs": "({0} < 0 ? -{0} : {0})", "sign": "(({0} > 0) - ({0} < 0))", "square": "({0} * {0})"}
_BINARY = {
    "add": "({0} + {1})",
    "add_any": "({0} + {1})",
    "sub": "({0} - {1})",
    "mul": "({0} * {1})",
    "div": "({0} / {1})",
    "eq": "({0} == {1})",
    "ne": "({0} != {1})",
    "lt": "({0} < {1})",
    "le": "({0} <= {1})",
    "gt": "({0} > {1})",
    "ge": "({0} >= {1})",
}
_BINARY_F = {
    "max": "anic_fmax({0}, {1})",
    "min": "anic_fmin({0}, {1})",
    "pow": "pow({0}, {1})",
    "atan2": "atan2({0}, {1})",
    "rem": "fmod({0}, {1})",
    "nextafter": "nextafter({0}, {1})",
}
_BINARY_I = {
    "max": "({0} > {1} ? {0} : {1})",
    "min": "({0} < {1} ? {0} : {1})",
    "rem": "({0} % {1})",
    "and": "({0} & {1})",
    "or": "({0} | {1})",
    "xor": "({0} ^ {1})",
    "shift_left": "({0} << {1})",
    "shift_right_arithmetic": "({0} >> {1})",
}

_HELPERS = """\
static inline double anic_fmax(double a, double b) { return (a != a || a > b) ? a : b; }
static inline double anic_fmin(double a, double b) { return (a != a || a < b) ? a : b; }
static inline double anic_signf(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : x); }
static inline int64_t anic_f2i(double x, double lo, double hi) { return x != x ? 0 : (x <= lo ? (int64_t)lo : (x >= hi ? (int64_t)hi : (int64_t)x)); }
static inline double anic_bits2d(int64_t b) { union { uint64_t u; double d; } c; c.u = (uint64_t)b; return c.d; }
static inline int64_t anic_d2bits(double x) { union { uint64_t u; double d; } c; c.d = x; return (int64_t)c.u; }
"""


#: the inverse error function where XLA's expansion cannot be read (:mod:`.xla_expand`): accurate to
#: rounding, so within ~3e-13 of XLA's own polynomial
_ERFINV_NEWTON = """\
/* the inverse error function: Winitzki's approximation refined by Newton's method on C99's erf/erfc */
static double anic_erfinv(double y) {
  if (!(y > -1.0 && y < 1.0)) return y == 1.0 ? INFINITY : (y == -1.0 ? -INFINITY : NAN);
  if (y == 0.0) return y;
  double a = fabs(y), l = log((1.0 - a) * (1.0 + a)), t = 4.330746750799873 + 0.5 * l;
  double x = sqrt(sqrt(t * t - l / 0.147) - t);
  for (int k = 0; k < 4; k++) {
    double e = a < 0.5 ? erf(x) - a : (1.0 - a) - erfc(x);
    x -= e / (1.1283791670955126 * exp(-x * x));
  }
  return y < 0.0 ? -x : x;
}
"""


def _strides(shape) -> list[int]:
    s, out = 1, []
    for n in reversed(shape):
        out.append(s)
        s *= int(n)
    return out[::-1]


class _Writer:
    """The C text of one function: tables, then the body."""

    def __init__(self, name: str):
        self.name = name
        self.tables: list[str] = []
        self.body: list[str] = []
        self.n_tables = 0
        self.counts: dict[str, int] = {}

    def table(self, values, ctype="int32_t") -> str:
        vals = np.asarray(values).reshape(-1)
        name = f"{self.name}_t{self.n_tables}"
        self.n_tables += 1
        if ctype == "double":
            items = [_lit(v, np.float64) for v in vals]
        else:
            items = [str(int(v)) for v in vals]
        lines = []
        for i in range(0, len(items), 8):
            lines.append("  " + ", ".join(items[i : i + 8]) + ",")
        self.tables.append(f"static const {ctype} {name}[{max(len(items), 1)}] = {{\n" + "\n".join(lines or ["  0"]) + "\n};")
        return name

    def ref(self, v: Val) -> str:
        """A C pointer expression to the first element of ``v``."""
        if v.const is not None:
            if v.size == 1:
                return ""  # scalars are written inline (``at``)
            if not hasattr(v, "_table"):
                v._table = self.table(v.const, "double" if v.pool == "d" else "int64_t")  # type: ignore[attr-defined]
            return v._table  # type: ignore[attr-defined]
        r = v.root()
        off = v.root_offset()
        dyn = v.dyn_offset()
        if r.const is not None:
            if not hasattr(r, "_table"):
                r._table = self.table(r.const, "double" if r.pool == "d" else "int64_t")  # type: ignore[attr-defined]
            start, base = off, r._table  # type: ignore[attr-defined]
        elif r.arg is not None:
            start, base = off, r.arg
        else:
            assert r.slot is not None, "a value used before its storage was assigned"
            start, base = r.slot + off, "D" if r.pool == "d" else "I"
        if not dyn:
            return base if start == 0 and base not in ("D", "I") else f"({base} + {start})"
        return f"({base} + {start} + {dyn})"

    def at(self, v: Val, i: str) -> str:
        """The C expression of element ``i`` of ``v`` (a scalar is broadcast)."""
        if v.const is not None and v.size == 1:
            return _lit(v.const.reshape(-1)[0], v.dtype)
        if v.size == 1:
            return f"{self.ref(v)}[0]"
        return f"{self.ref(v)}[{i}]"

    def elementwise(self, out: Val, operands: list, stmt) -> None:
        """One statement per element of ``out``: ``stmt(operand expressions, output expression)``. An
        operand is a scalar, of ``out``'s shape, or has size-1 axes broadcast (NumPy's rule): then
        the loops run over ``out``'s axes (adjacent axes merged) with a stride of 0 where it broadcasts."""
        O = self.ref(out)
        if all(x.size == 1 or tuple(x.shape) == tuple(out.shape) for x in operands):
            self.loop(out.size, stmt([self.at(x, "j") for x in operands], f"{O}[j]"))
            return
        dims = [int(n) for n in out.shape]
        if any(len(x.shape) != len(dims) for x in operands if x.size > 1):
            raise UnsupportedPrimitive(
                "broadcast", f"operands of ranks {[len(x.shape) for x in operands]} for an output of rank {len(dims)}"
            )
        # per axis: which operands broadcast along it (merge neighbouring axes with the same pattern)
        pat = [tuple(x.size > 1 and int(x.shape[k]) == 1 for x in operands) for k in range(len(dims))]
        groups: list[list[int]] = []
        for k in range(len(dims)):
            if dims[k] == 1:
                continue
            if groups and pat[groups[-1][-1]] == pat[k]:
                groups[-1].append(k)
            else:
                groups.append([k])
        sizes = [int(np.prod([dims[k] for k in g])) for g in groups]
        ostr = [int(np.prod(sizes[i + 1 :])) for i in range(len(sizes))]
        exprs = []
        for x in operands:
            if x.size == 1:
                exprs.append(self.at(x, "0"))
                continue
            xs = _strides(x.shape)
            terms = []
            for i, g in enumerate(groups):
                if int(x.shape[g[-1]]) == 1:
                    continue
                terms.append(f"i{i} * {xs[g[-1]]}" if xs[g[-1]] != 1 else f"i{i}")
            exprs.append(self.at(x, " + ".join(terms) or "0"))
        oidx = " + ".join(f"i{i} * {ostr[i]}" if ostr[i] != 1 else f"i{i}" for i in range(len(groups))) or "0"
        head = " ".join(f"for (int i{i} = 0; i{i} < {n}; i{i}++)" for i, n in enumerate(sizes))
        self.body.append(f"  {head} {stmt(exprs, f'{O}[{oidx}]')}")

    def loop(self, n: int, stmt: str, var: str = "j") -> None:
        if n == 1:
            one = stmt.replace(f"[{var}]", "[0]")
            if re.search(rf"\b{var}\b", one):
                one = f"{{ const int {var} = 0; {one} }}"
            self.body.append("  " + one)
        else:
            self.body.append(f"  for (int {var} = 0; {var} < {n}; {var}++) {stmt}")


def _emit_eqn(w: _Writer, e: Eqn) -> None:
    name = e.prim
    out = e.outs[0]
    fn = _EMITTERS.get(name)
    if fn is not None:
        fn(w, e)
        return
    if name in _MOVES:
        _emit_move(w, e)
        return
    ins = e.ins
    floating = ins and ins[0].pool == "d" and np.dtype(ins[0].dtype).kind == "f"
    if not floating and ins and np.dtype(ins[0].dtype) != np.bool_:
        expr = _int_expr(name, np.dtype(ins[0].dtype), len(ins))
        if expr is not None:
            w.elementwise(out, ins, lambda a, o: f"{o} = {expr.format(*a)};")
            return
    if name == "round" and floating:
        rnd = "round" if int(e.params["rounding_method"]) == 0 else "nearbyint"  # away from zero; to nearest even
        w.elementwise(out, ins, lambda a, o: f"{o} = {rnd}({a[0]});")
        return
    if len(ins) == 1 and (name in (_UNARY_F if floating else _UNARY_I) or name == "not"):
        if name == "not":
            expr = "(!{0})" if np.dtype(ins[0].dtype) == np.bool_ else "(~{0})"
        else:
            expr = (_UNARY_F if floating else _UNARY_I)[name]
        w.elementwise(out, ins, lambda a, o: f"{o} = {expr.format(*a)};")
        return
    if len(ins) == 2 and (name in _BINARY or name in (_BINARY_F if floating else _BINARY_I) or name in ("and", "or", "xor")):
        if name in ("and", "or", "xor") and floating:
            raise UnsupportedPrimitive(name, "on floating values")
        expr = _BINARY.get(name) or (_BINARY_F if floating else _BINARY_I)[name]
        w.elementwise(out, ins, lambda a, o: f"{o} = {expr.format(*a)};")
        return
    raise UnsupportedPrimitive(name, f"inputs {[f'{np.dtype(x.dtype)}{list(x.shape)}' for x in ins]}")


def _int_expr(name: str, dt: np.dtype, n_in: int) -> str | None:
    """The C of an integer operation with the wrap-around of ``dt`` (the values live in ``int64_t``:
    unsigned ones as their bit patterns), or None where the plain expression is right."""
    W = 8 * dt.itemsize
    mask = "" if W == 64 else f" & {hex((1 << W) - 1)}ULL"
    unsigned = dt.kind == "u"
    U = "(uint64_t)"

    def wrap(e: str) -> str:  # the result of unsigned arithmetic, brought back to dt
        if unsigned:
            return f"(int64_t)(({e}){mask})"
        return f"(int64_t)(int{W}_t)({e})" if W < 64 else f"(int64_t)({e})"

    if n_in == 2 and name in ("add", "add_any", "sub", "mul"):
        op = {"add": "+", "add_any": "+", "sub": "-", "mul": "*"}[name]
        return wrap(f"{U}{{0}} {op} {U}{{1}}")
    if n_in == 1 and name == "neg":
        return wrap(f"0 - {U}{{0}}")
    if n_in == 1 and name == "not":
        return wrap(f"~{U}{{0}}")
    if n_in == 2 and name == "shift_left":
        return f"({{1}} < 0 || {{1}} >= {W} ? 0 : {wrap(f'{U}{{0}} << {{1}}')})"
    if n_in == 2 and name == "shift_right_logical":
        return f"({{1}} < 0 || {{1}} >= {W} ? 0 : {wrap(f'(({U}{{0}}){mask}) >> {{1}}')})"
    if n_in == 2 and name == "shift_right_arithmetic" and not unsigned:
        return f"({{1}} < 0 || {{1}} >= {W} ? ({{0}} < 0 ? -1 : 0) : ({{0}} >> {{1}}))"
    if unsigned and W == 64 and n_in == 2:
        cmp = {"lt": "<", "le": "<=", "gt": ">", "ge": ">=", "div": "/", "rem": "%"}
        if name in cmp:
            e_ = f"({U}{{0}} {cmp[name]} {U}{{1}})"
            return f"(int64_t){e_}" if name in ("div", "rem") else e_
        if name in ("max", "min"):
            c = ">" if name == "max" else "<"
            return f"({U}{{0}} {c} {U}{{1}} ? {{0}} : {{1}})"
    return None


def _emit_bitcast(w: _Writer, e: Eqn) -> None:
    x, out = e.ins[0], e.outs[0]
    src, dst = np.dtype(x.dtype), np.dtype(out.dtype)
    if src.itemsize != dst.itemsize or tuple(x.shape) != tuple(out.shape):
        raise UnsupportedPrimitive("bitcast_convert_type", f"{src} -> {dst} (only between types of one width)")
    if dst == np.float64:
        fmt = "anic_bits2d({0})"
    elif src == np.float64:
        fmt = "anic_d2bits({0})"
    else:
        fmt = _convert_expr(np.dtype(np.int64), dst, "{0}")
    w.elementwise(out, [x], lambda a, o: f"{o} = {fmt.format(*a)};")


def _affine(m: np.ndarray, shape: tuple):
    """(base, strides) if the element map ``m`` of an output of ``shape`` is base + sum_k i_k s_k."""
    if len(shape) == 0 or m.size == 0:
        return None
    a = m.reshape(shape)
    base = int(a.reshape(-1)[0])
    strides = []
    for k, n in enumerate(shape):
        idx = [0] * len(shape)
        if n > 1:
            idx[k] = 1
            strides.append(int(a[tuple(idx)]) - base)
        else:
            strides.append(0)
    grid = np.indices(shape).reshape(len(shape), -1)
    if np.array_equal(base + np.tensordot(np.array(strides), grid, axes=1), m):
        return base, strides
    return None


def _nest(shape, strides: list, var: str = "i") -> tuple[str, list[str]]:
    """Nested loops over ``shape`` and, per operand, the index ``sum_d i_d * strides[op][d]``:
    axes of length 1 dropped, neighbouring axes merged where every operand steps through them as one."""
    dims = [(int(n), [int(st[d]) for st in strides]) for d, n in enumerate(shape) if int(n) != 1]
    merged: list[tuple[int, list[int]]] = []
    for n, st in dims:
        if merged and all(so == si * n for so, si in zip(merged[-1][1], st)):
            merged[-1] = (merged[-1][0] * n, st)
        else:
            merged.append((n, st))
    head = " ".join(f"for (int {var}{k} = 0; {var}{k} < {n}; {var}{k}++)" for k, (n, _) in enumerate(merged))
    idx = []
    for op in range(len(strides)):
        terms = [f"{var}{k} * {st[op]}" if st[op] != 1 else f"{var}{k}" for k, (_, st) in enumerate(merged) if st[op]]
        idx.append(" + ".join(terms) or "0")
    return head, idx


def _emit_strided(w: _Writer, o: str, src: str, shape: tuple, base: int, strides: list) -> None:
    """``o[i] = src[base + sum_k i_k s_k]`` over ``shape`` (adjacent axes merged where they can be)."""
    dims: list[tuple[int, int]] = []
    ost: list[tuple[int, int]] = []
    out_str = _strides(shape)
    for n, s_, t in zip(shape, strides, out_str):
        if n == 1:
            continue
        if dims and ost[-1][0] == t * n and dims[-1][1] == s_ * n:  # merge with the previous (outer) axis
            dims[-1] = (dims[-1][0] * n, s_)
            ost[-1] = (t, t)
            continue
        dims.append((n, s_))
        ost.append((t, t))
    head = " ".join(f"for (int i{k} = 0; i{k} < {n}; i{k}++)" for k, (n, _) in enumerate(dims))
    oi = " + ".join(f"i{k} * {t}" for k, (t, _) in enumerate(ost)) or "0"
    si = " + ".join([str(base)] + [f"i{k} * {s_}" for k, (_, s_) in enumerate(dims) if s_]) if dims else str(base)
    w.body.append(f"  {head} {o}[{oi}] = {src.replace('@', si)};" if dims else f"  {o}[0] = {src.replace('@', si)};")


def _emit_move(w: _Writer, e: Eqn) -> None:
    maps = _element_map(e)
    starts = np.cumsum([0] + [x.size for x in e.ins])
    for out, m in zip(e.outs, maps):
        if out.base is not None or out.size == 0:
            continue
        o = w.ref(out)
        if m.size > 64 and m.min() >= 0:
            j = int(np.searchsorted(starts, m[0], side="right") - 1)
            if m.max() < starts[j + 1] and e.ins[j].size > 1:  # all of one input: a strided copy if it is one
                aff = _affine(m - starts[j], tuple(out.shape))
                if aff is not None:
                    _emit_strided(w, o, w.at(e.ins[j], "@"), tuple(out.shape), aff[0], aff[1])
                    continue
        # runs of one input: consecutive (copy) or repeated (broadcast) codes
        k = 0
        runs = []
        while k < len(m):
            j = int(np.searchsorted(starts, m[k], side="right") - 1) if m[k] >= 0 else -1
            step = 1 if k + 1 < len(m) and m[k + 1] == m[k] + 1 else 0
            n = 1
            while k + n < len(m) and m[k + n] == m[k] + n * step and (m[k + n] >= 0) == (m[k] >= 0) and (j < 0 or m[k + n] < starts[j + 1]):
                n += 1
            runs.append((k, n, j, int(m[k] - (starts[j] if j >= 0 else 0)), step))
            k += n
        if len(runs) <= 6:
            for k, n, j, src_off, step in runs:
                src = e.ins[j]
                if n == 1:
                    w.body.append(f"  {o}[{k}] = {w.at(src, str(src_off))};")
                else:
                    idx = f"{src_off} + j" if step else str(src_off)
                    w.body.append(f"  for (int j = 0; j < {n}; j++) {o}[{k} + j] = {w.at(src, idx)};")
            continue
        # scattered: one table of (input, element) per output element
        if len(e.ins) == 1:
            t = w.table(m)
            w.loop(out.size, f"{o}[j] = {w.at(e.ins[0], f'{t}[j]')};")
        else:
            for j, src in enumerate(e.ins):
                sel = np.nonzero((m >= starts[j]) & (m < starts[j + 1]))[0]
                if len(sel) == 0:
                    continue
                if len(sel) == src.size and src.size > 1 and len(src.shape):  # each element once: where does it go?
                    inv = np.full(src.size, -1, dtype=np.int64)
                    inv[m[sel] - starts[j]] = sel
                    aff = _affine(inv, tuple(src.shape)) if (inv >= 0).all() else None
                    if aff is not None:
                        head, (oi, si) = _nest(tuple(src.shape), [aff[1], _strides(src.shape)], "i")
                        w.body.append(f"  {head} {o}[{aff[0]} + {oi}] = {w.at(src, si)};")
                        continue
                td, ts = w.table(sel), w.table(m[sel] - starts[j])
                w.loop(len(sel), f"{o}[{td}[j]] = {w.at(src, f'{ts}[j]')};")


def _convert_expr(src, dst, a: str) -> str:
    if dst.kind == "f":
        return f"(double)(uint64_t){a}" if src.kind == "u" and src.itemsize == 8 else f"(double){a}"
    if dst == np.bool_:
        return f"({a} != 0)"
    if src.kind == "f":  # saturating, NaN -> 0 (XLA's conversion)
        lo, hi = (
            (-9223372036854775808.0, 9223372036854774784.0) if dst.itemsize == 8 else (float(np.iinfo(dst).min), float(np.iinfo(dst).max))
        )
        return f"anic_f2i({a}, {lo!r}, {hi!r})"
    if dst.itemsize < 8:
        return f"(int64_t)({'' if dst.kind == 'i' else 'u'}int{8 * dst.itemsize}_t){a}"
    return a


def _emit_convert(w: _Writer, e: Eqn) -> None:
    x, out = e.ins[0], e.outs[0]
    src, dst = np.dtype(x.dtype), np.dtype(out.dtype)
    w.elementwise(out, [x], lambda a, o: f"{o} = {_convert_expr(src, dst, a[0])};")


def _emit_select(w: _Writer, e: Eqn) -> None:
    def stmt(a, o):
        expr = a[-1]
        for k in range(len(a) - 3, -1, -1):
            expr = f"({a[0]} == {k} ? {a[k + 1]} : {expr})"
        return f"{o} = {expr};"

    w.elementwise(e.outs[0], e.ins, stmt)


def _emit_clamp(w: _Writer, e: Eqn) -> None:
    out = e.outs[0]
    if out.pool == "d":
        w.elementwise(out, e.ins, lambda a, o: f"{o} = anic_fmin(anic_fmax({a[1]}, {a[0]}), {a[2]});")
    else:
        w.elementwise(out, e.ins, lambda a, o: f"{o} = ({a[1]} < {a[0]} ? {a[0]} : ({a[1]} > {a[2]} ? {a[2]} : {a[1]}));")


def _emit_integer_pow(w: _Writer, e: Eqn) -> None:
    x, out = e.ins[0], e.outs[0]
    y = int(e.params["y"])
    ctype = "double" if out.pool == "d" else "int64_t"
    # JAX's own expansion (binary exponentiation), so the products are the same
    lines, acc, base, k, n = [], None, "x", abs(y), 0
    while k > 0:
        if k & 1:
            if acc is None:
                acc = base
            else:
                lines.append(f"{ctype} a{n} = {acc} * {base};")
                acc = f"a{n}"
                n += 1
        k >>= 1
        if k > 0:
            lines.append(f"{ctype} b{n} = {base} * {base};")
            base = f"b{n}"
            n += 1
    one = "1.0" if out.pool == "d" else "1"
    res = one if acc is None else acc
    if y < 0:
        res = f"{one} / {res}"
    body = " ".join(lines)
    w.elementwise(out, [x], lambda a, o: f"{{ {ctype} x = {a[0]}; {body} {o} = {res}; }}")


def _emit_dot(w: _Writer, e: Eqn) -> None:
    lhs, rhs = e.ins
    out = e.outs[0]
    (lc, rc), (lb, rb) = e.params["dimension_numbers"]
    ls, rs = _strides(lhs.shape), _strides(rhs.shape)
    lf = [d for d in range(len(lhs.shape)) if d not in lc and d not in lb]
    rf = [d for d in range(len(rhs.shape)) if d not in rc and d not in rb]
    bshape = [lhs.shape[d] for d in lb]
    lfs, rfs = [lhs.shape[d] for d in lf], [rhs.shape[d] for d in rf]
    cshape = [lhs.shape[d] for d in lc]
    la, ra = [], []
    for idx in np.ndindex(*bshape, *lfs, *rfs):
        b, i, j = idx[: len(lb)], idx[len(lb) : len(lb) + len(lf)], idx[len(lb) + len(lf) :]
        la.append(sum(ls[d] * x for d, x in zip(lb, b)) + sum(ls[d] * x for d, x in zip(lf, i)))
        ra.append(sum(rs[d] * x for d, x in zip(rb, b)) + sum(rs[d] * x for d, x in zip(rf, j)))
    lk = [sum(ls[d] * x for d, x in zip(lc, c)) for c in np.ndindex(*cshape)]
    rk = [sum(rs[d] * x for d, x in zip(rc, c)) for c in np.ndindex(*cshape)]
    ctype = "double" if out.pool == "d" else "int64_t"
    L, R, O = w.ref(lhs) or None, w.ref(rhs) or None, w.ref(out)
    if L is None or R is None:  # a scalar constant operand: materialise
        raise UnsupportedPrimitive("dot_general", "with a scalar constant operand")
    if len(la) * len(lk) <= 64:  # small: straight-line sums
        for o, (oa, ob) in enumerate(zip(la, ra)):
            terms = " + ".join(f"{L}[{oa + p}] * {R}[{ob + q}]" for p, q in zip(lk, rk))
            w.body.append(f"  {O}[{o}] = {terms};")
        return
    # strided loops: the output's axes (batch, lhs free, rhs free), then the contracted ones
    oshape = [*bshape, *lfs, *rfs]
    ost = _strides(oshape)
    l_out = [ls[d] for d in lb] + [ls[d] for d in lf] + [0] * len(rf)
    r_out = [rs[d] for d in rb] + [0] * len(lf) + [rs[d] for d in rf]
    head, (oi, li, ri) = _nest(oshape, [ost, l_out, r_out], "i")
    chead, (lci, rci) = _nest(cshape, [[ls[d] for d in lc], [rs[d] for d in rc]], "c")
    w.body.append(f"  {head} {{ {ctype} s = 0; {chead} s += {L}[{li} + {lci}] * {R}[{ri} + {rci}]; {O}[{oi}] = s; }}")


def _reduce_tables(x: Val, axes):
    st = _strides(x.shape)
    keep = [d for d in range(len(x.shape)) if d not in axes]
    base = [sum(st[d] * i for d, i in zip(keep, idx)) for idx in np.ndindex(*[x.shape[d] for d in keep])]
    red = [sum(st[d] * i for d, i in zip(axes, idx)) for idx in np.ndindex(*[x.shape[d] for d in axes])]
    return base, red


_REDUCE = {
    "reduce_sum": ("{s} + {v}", None),
    "reduce_prod": ("{s} * {v}", None),
    "reduce_max": ("anic_fmax({s}, {v})", "({s} > {v} ? {s} : {v})"),
    "reduce_min": ("anic_fmin({s}, {v})", "({s} < {v} ? {s} : {v})"),
    "reduce_and": (None, "({s} & {v})"),
    "reduce_or": (None, "({s} | {v})"),
    "reduce_xor": (None, "({s} ^ {v})"),
}


def _emit_reduce(w: _Writer, e: Eqn) -> None:
    x, out = e.ins[0], e.outs[0]
    axes = tuple(int(a) for a in e.params["axes"])
    fexpr, iexpr = _REDUCE[e.prim]
    expr = fexpr if x.pool == "d" else (iexpr or fexpr)
    if expr is None:
        raise UnsupportedPrimitive(e.prim, f"on {np.dtype(x.dtype)}")
    base, red = _reduce_tables(x, axes)
    X, O = w.ref(x), w.ref(out)
    if len(red) == 0:  # over an axis of length 0: the reduction's identity
        ident = {"reduce_sum": 0, "reduce_prod": 1, "reduce_and": 1, "reduce_or": 0, "reduce_xor": 0}
        val = ident.get(e.prim, -np.inf if e.prim == "reduce_max" else np.inf)
        w.loop(out.size, f"{O}[j] = {_lit(val, out.dtype)};")
        return
    if x.size == 1 or not X:
        w.loop(out.size, f"{O}[j] = {w.at(x, '0')};")
        return
    if len(base) * len(red) <= 64:
        for o, b in enumerate(base):
            s = f"{X}[{b + red[0]}]"
            for r in red[1:]:
                s = expr.format(s=s, v=f"{X}[{b + r}]")
            w.body.append(f"  {O}[{o}] = {s};")
        return
    ctype = "double" if out.pool == "d" else "int64_t"
    xs = _strides(x.shape)
    keep = [d for d in range(len(x.shape)) if d not in axes]
    kshape = [x.shape[d] for d in keep]
    head, (oi, xi) = _nest(kshape, [_strides(kshape), [xs[d] for d in keep]], "i")
    # the first reduced element starts the sum (as the straight-line form), the rest in row-major order
    rshape = [x.shape[d] for d in axes]
    rhead, (ri,) = _nest(rshape, [[xs[d] for d in axes]], "r")
    # from the reduction's identity (0 + v, 1 * v, max(-inf, v), ... are v exactly)
    ident = {"reduce_sum": 0, "reduce_prod": 1, "reduce_and": 1, "reduce_or": 0, "reduce_xor": 0}
    if out.pool == "i" and e.prim in ("reduce_max", "reduce_min"):
        start = "INT64_MIN" if e.prim == "reduce_max" else "INT64_MAX"
    else:
        start = _lit(ident.get(e.prim, -np.inf if e.prim == "reduce_max" else np.inf), out.dtype)
    w.body.append(f"  {head} {{ {ctype} s = {start}; {rhead} s = {expr.format(s='s', v=f'{X}[{xi} + {ri}]')}; {O}[{oi}] = s; }}")


def _emit_argminmax(w: _Writer, e: Eqn) -> None:
    x, out = e.ins[0], e.outs[0]
    axes = tuple(int(a) for a in e.params["axes"])
    base, red = _reduce_tables(x, axes)
    tb, tr = w.table(base), w.table(red)
    X, O = w.ref(x), w.ref(out)
    better = ">" if e.prim == "argmax" else "<"
    ctype = "double" if x.pool == "d" else "int64_t"
    nan = " || (v != v && b == b)" if x.pool == "d" else ""
    w.body.append(
        f"  for (int j = 0; j < {len(base)}; j++) {{ {ctype} b = {X}[{tb}[j]]; int64_t a = 0; "
        f"for (int k = 1; k < {len(red)}; k++) {{ {ctype} v = {X}[{tb}[j] + {tr}[k]]; if (v {better} b{nan}) {{ b = v; a = k; }} }} {O}[j] = a; }}"
    )


def _emit_cumulative(w: _Writer, e: Eqn) -> None:
    x, out = e.ins[0], e.outs[0]
    axis, reverse = int(e.params["axis"]), bool(e.params["reverse"])
    op = {"cumsum": "{s} + {v}", "cumprod": "{s} * {v}", "cummax": "anic_fmax({s}, {v})", "cummin": "anic_fmin({s}, {v})"}[e.prim]
    if x.pool == "i":
        op = {"cumsum": "{s} + {v}", "cumprod": "{s} * {v}", "cummax": "({s} > {v} ? {s} : {v})", "cummin": "({s} < {v} ? {s} : {v})"}[
            e.prim
        ]
    base, red = _reduce_tables(x, (axis,))
    if reverse:
        red = red[::-1]
    X, O = w.ref(x), w.ref(out)
    for b in base:
        w.body.append(f"  {O}[{b + red[0]}] = {X}[{b + red[0]}];")
        for p, r in zip(red, red[1:]):
            w.body.append(f"  {O}[{b + r}] = {op.format(s=f'{O}[{b + p}]', v=f'{X}[{b + r}]')};")


def _gather_tables(operand_shape, indices_shape, dn, slice_sizes, out_shape):
    """Per output element: its position among the index vectors and its window's flat offset."""
    if dn.operand_batching_dims:
        raise UnsupportedPrimitive("gather", "with operand batching dimensions")
    ost = _strides(operand_shape)
    offset_dims = tuple(dn.offset_dims)
    window_dims = [d for d in range(len(operand_shape)) if d not in dn.collapsed_slice_dims]
    batch_shape = tuple(indices_shape[:-1])
    gpos, base = [], []
    for idx in np.ndindex(*out_shape):
        bidx = [i for d, i in enumerate(idx) if d not in offset_dims]
        widx = [idx[d] for d in offset_dims]
        gpos.append(int(np.ravel_multi_index(bidx, batch_shape)) if batch_shape else 0)
        base.append(sum(ost[d] * i for d, i in zip(window_dims, widx)))
    limits = [int(operand_shape[d]) - int(slice_sizes[d]) for d in dn.start_index_map]
    return gpos, base, [ost[d] for d in dn.start_index_map], limits


def _emit_gather(w: _Writer, e: Eqn) -> None:
    op, ind = e.ins
    out = e.outs[0]
    dn = e.params["dimension_numbers"]
    mode = str(e.params["mode"])
    gpos, base, strides, limits = _gather_tables(op.shape, ind.shape, dn, e.params["slice_sizes"], out.shape)
    K = len(strides)
    fill = "FILL_OR_DROP" in mode
    tg, tb = w.table(gpos), w.table(base)
    lines = [f"int64_t f = {tb}[j]; int oob = 0;"]
    for k, (s, lim) in enumerate(zip(strides, limits)):
        lines.append(f"{{ int64_t s = {w.at(ind, f'{tg}[j] * {K} + {k}')}; ")
        if fill:
            lines.append(f"if (s < 0 || s > {lim}) oob = 1; ")
        else:
            lines.append(f"s = s < 0 ? 0 : (s > {lim} ? {lim} : s); ")
        lines.append(f"f += {s} * s; }}")
    if fill:
        fv = e.params.get("fill_value")
        if fv is None:
            dt = np.dtype(out.dtype)
            fv = np.nan if dt.kind == "f" else (1 if dt == np.bool_ else np.iinfo(dt).min)
        lines.append(f"{w.ref(out)}[j] = oob ? {_lit(fv, out.dtype)} : {w.at(op, 'f')};")
    else:
        lines.append(f"(void)oob; {w.ref(out)}[j] = {w.at(op, 'f')};")
    w.body.append(f"  for (int j = 0; j < {out.size}; j++) {{ {' '.join(lines)} }}")


def _emit_scatter(w: _Writer, e: Eqn) -> None:
    op, ind, upd = e.ins[:3]
    out = e.outs[0]
    dn = e.params["dimension_numbers"]
    if dn.operand_batching_dims:
        raise UnsupportedPrimitive(e.prim, "with operand batching dimensions")
    combine = {
        "scatter": "{v}",
        "scatter-add": "{o} + {v}",
        "scatter_add": "{o} + {v}",
        "scatter-mul": "{o} * {v}",
        "scatter_mul": "{o} * {v}",
    }
    if e.prim not in combine:
        raise UnsupportedPrimitive(e.prim)
    O = w.ref(out)
    w.loop(out.size, f"{O}[j] = {w.at(op, 'j')};")
    ost = _strides(op.shape)
    uwd = tuple(dn.update_window_dims)
    window_dims = [d for d in range(len(op.shape)) if d not in dn.inserted_window_dims]
    wsize = {d: 1 for d in range(len(op.shape))}
    for d, u in zip(window_dims, uwd):
        wsize[d] = int(upd.shape[u])
    batch_shape = tuple(ind.shape[:-1])
    gpos, base = [], []
    for idx in np.ndindex(*upd.shape):
        bidx = [i for d, i in enumerate(idx) if d not in uwd]
        widx = [idx[d] for d in uwd]
        gpos.append(int(np.ravel_multi_index(bidx, batch_shape)) if batch_shape else 0)
        base.append(sum(ost[d] * i for d, i in zip(window_dims, widx)))
    sdims = tuple(dn.scatter_dims_to_operand_dims)
    K = len(sdims)
    clip = "CLIP" in str(e.params["mode"])
    tg, tb = w.table(gpos), w.table(base)
    lines = [f"int64_t f = {tb}[j]; int oob = 0;"]
    for k, d in enumerate(sdims):
        lim = int(op.shape[d]) - wsize[d]
        lines.append(f"{{ int64_t s = {w.at(ind, f'{tg}[j] * {K} + {k}')}; ")
        lines.append(f"s = s < 0 ? 0 : (s > {lim} ? {lim} : s); " if clip else f"if (s < 0 || s > {lim}) oob = 1; ")
        lines.append(f"f += {ost[d]} * s; }}")
    expr = combine[e.prim].format(o=f"{O}[f]", v=w.at(upd, "j"))
    lines.append(f"if (!oob) {O}[f] = {expr};")
    w.body.append(f"  for (int j = 0; j < {upd.size}; j++) {{ {' '.join(lines)} }}")


def _window(w: _Writer, op: Val, window: tuple, starts: list) -> tuple[str, str]:
    """A window of shape ``window`` in ``op`` at run-time ``starts`` clamped into range (XLA's rule):
    the C expression of its first element's offset and the table of its elements' offsets from there."""
    ost = _strides(op.shape)
    rel = [sum(ost[d] * i for d, i in enumerate(idx)) for idx in np.ndindex(*window)]
    parts = []
    for d, s in enumerate(starts):
        lim = int(op.shape[d]) - int(window[d])
        a = w.at(s, "0")
        parts.append(f"({ost[d]} * ((int64_t)({a}) < 0 ? 0 : ((int64_t)({a}) > {lim} ? {lim} : (int64_t)({a}))))")
    return " + ".join(parts) or "0", w.table(rel)


def _emit_dynamic_slice(w: _Writer, e: Eqn) -> None:
    op, out = e.ins[0], e.outs[0]
    f0, tr = _window(w, op, out.shape, e.ins[1:])
    w.body.append(f"  {{ int64_t f0 = {f0}; for (int j = 0; j < {out.size}; j++) {w.ref(out)}[j] = {w.at(op, f'f0 + {tr}[j]')}; }}")


def _emit_dynamic_update_slice(w: _Writer, e: Eqn) -> None:
    op, upd, out = e.ins[0], e.ins[1], e.outs[0]
    O = w.ref(out)
    w.loop(out.size, f"{O}[j] = {w.at(op, 'j')};")
    f0, tr = _window(w, op, upd.shape, e.ins[2:])
    w.body.append(f"  {{ int64_t f0 = {f0}; for (int j = 0; j < {upd.size}; j++) {O}[f0 + {tr}[j]] = {w.at(upd, 'j')}; }}")


def _emit_sort(w: _Writer, e: Eqn) -> None:
    dim, nk = int(e.params["dimension"]), int(e.params["num_keys"])
    x0 = e.ins[0]
    base, red = _reduce_tables(x0, (dim,))
    L = len(red)
    # a stable insertion sort of each row's positions, lexicographic on the keys (NaN last)
    keys = e.ins[:nk]

    def less(a, b):
        terms = []
        for k in keys:
            A, B = w.at(k, f"r + {a}"), w.at(k, f"r + {b}")
            if k.pool == "d":
                terms.append(
                    (f"(({A}) < ({B}) || (({B}) != ({B}) && ({A}) == ({A})))", f"(({A}) == ({B}) || (({A}) != ({A}) && ({B}) != ({B})))")
                )
            else:
                terms.append((f"({A} < {B})", f"({A} == {B})"))
        expr = terms[-1][0]
        for lt, eq in reversed(terms[:-1]):
            expr = f"({lt} || ({eq} && {expr}))"
        return expr

    st = _strides(x0.shape)[dim]
    tb = w.table(base)
    body = [f"int p[{L}]; for (int k = 0; k < {L}; k++) p[k] = k; int64_t r = {tb}[j];"]
    body.append(
        f"for (int k = 1; k < {L}; k++) {{ int c = p[k]; int m = k; while (m > 0 && {less(f'{st} * c', f'{st} * p[m - 1]')}) {{ p[m] = p[m - 1]; m--; }} p[m] = c; }}"
    )
    for x, o in zip(e.ins, e.outs):
        body.append(f"for (int k = 0; k < {L}; k++) {w.ref(o)}[r + {st} * k] = {w.at(x, f'r + {st} * p[k]')};")
    w.body.append(f"  for (int j = 0; j < {len(base)}; j++) {{ {' '.join(body)} }}")


def _emit_lu(w: _Writer, e: Eqn) -> None:
    a = e.ins[0]
    lu, piv, perm = e.outs
    *batch, m, n = a.shape
    if m != n:
        raise UnsupportedPrimitive("lu", f"of a non-square {m}x{n} matrix")
    B = int(np.prod(batch, dtype=np.int64))
    A, LU, P, Q = w.ref(a), w.ref(lu), w.ref(piv), w.ref(perm)
    # partial pivoting (the first largest |a_ij|, as LAPACK's getrf), the multipliers by the pivot's reciprocal
    w.body.append(
        f"  for (int b = 0; b < {B}; b++) {{ double *M = {LU} + b * {n * n}; int64_t *pv = {P} + b * {n}; int64_t *pm = {Q} + b * {n};\n"
        f"    for (int j = 0; j < {n * n}; j++) M[j] = {A}[b * {n * n} + j];\n"
        f"    for (int j = 0; j < {n}; j++) pm[j] = j;\n"
        f"    for (int j = 0; j < {n}; j++) {{\n"
        f"      int p = j; double best = fabs(M[j * {n} + j]);\n"
        f"      for (int i = j + 1; i < {n}; i++) if (fabs(M[i * {n} + j]) > best) {{ best = fabs(M[i * {n} + j]); p = i; }}\n"
        f"      pv[j] = p;\n"
        f"      if (p != j) {{ for (int k = 0; k < {n}; k++) {{ double t = M[j * {n} + k]; M[j * {n} + k] = M[p * {n} + k]; M[p * {n} + k] = t; }} int64_t t = pm[j]; pm[j] = pm[p]; pm[p] = t; }}\n"
        f"      if (M[j * {n} + j] != 0.0) {{ double r = 1.0 / M[j * {n} + j]; for (int i = j + 1; i < {n}; i++) M[i * {n} + j] *= r; }}\n"
        f"      for (int i = j + 1; i < {n}; i++) for (int k = j + 1; k < {n}; k++) M[i * {n} + k] -= M[i * {n} + j] * M[j * {n} + k];\n"
        f"    }}\n  }}"
    )


def _emit_triangular_solve(w: _Writer, e: Eqn) -> None:
    a, b = e.ins
    out = e.outs[0]
    p = e.params
    *batch, m, n = b.shape
    k = a.shape[-1]
    left, lower, trans, unit = bool(p["left_side"]), bool(p["lower"]), bool(p["transpose_a"]), bool(p["unit_diagonal"])
    Bn = int(np.prod(batch, dtype=np.int64))
    A, X = w.ref(a), w.ref(out)
    ab = "" if len(a.shape) == 2 else f" + b * {k * k}"
    # op(a)[r][c]
    T = (lambda r, c: f"Am[({c}) * {k} + ({r})]") if trans else (lambda r, c: f"Am[({r}) * {k} + ({c})]")
    fwd = lower != trans  # op(a) lower triangular: forward substitution
    w.loop(out.size, f"{X}[j] = {w.at(b, 'j')};")
    if Bn == 1 and m * n <= 64:  # small: straight-line substitution, the same order of operations
        t = (lambda r, c: f"{A}[{c * k + r}]") if trans else (lambda r, c: f"{A}[{r * k + c}]")
        if left:
            order, dim = (range(m) if fwd else range(m - 1, -1, -1)), m
            for c in range(n):
                for i in order:
                    ls = range(i) if fwd else range(i + 1, dim)
                    terms = "".join(f" - {t(i, l)} * {X}[{l * n + c}]" for l in ls)
                    rhs = f"({X}[{i * n + c}]{terms})" + ("" if unit else f" / {t(i, i)}")
                    w.body.append(f"  {X}[{i * n + c}] = {rhs};")
        else:
            fwd_r = not fwd
            order = range(n) if fwd_r else range(n - 1, -1, -1)
            for r in range(m):
                for i in order:
                    ls = range(i) if fwd_r else range(i + 1, n)
                    terms = "".join(f" - {X}[{r * n + l}] * {t(l, i)}" for l in ls)
                    rhs = f"({X}[{r * n + i}]{terms})" + ("" if unit else f" / {t(i, i)}")
                    w.body.append(f"  {X}[{r * n + i}] = {rhs};")
        return
    if left:  # op(a) x = b, x and b m x n: column by column
        rng = f"for (int i = 0; i < {m}; i++)" if fwd else f"for (int i = {m} - 1; i >= 0; i--)"
        inner = "for (int l = 0; l < i; l++)" if fwd else f"for (int l = i + 1; l < {m}; l++)"
        div = "" if unit else f" s /= {T('i', 'i')};"
        w.body.append(
            f"  for (int b = 0; b < {Bn}; b++) {{ const double *Am = {A}{ab}; double *Xm = {X} + b * {m * n};\n"
            f"    for (int c = 0; c < {n}; c++) {rng} {{ double s = Xm[i * {n} + c]; {inner} s -= {T('i', 'l')} * Xm[l * {n} + c];{div} Xm[i * {n} + c] = s; }}\n  }}"
        )
    else:  # x op(a) = b: row by row, op(a)^T x^T = b^T
        fwd_r = not fwd
        rng = f"for (int i = 0; i < {n}; i++)" if fwd_r else f"for (int i = {n} - 1; i >= 0; i--)"
        inner = "for (int l = 0; l < i; l++)" if fwd_r else f"for (int l = i + 1; l < {n}; l++)"
        div = "" if unit else f" s /= {T('i', 'i')};"
        w.body.append(
            f"  for (int b = 0; b < {Bn}; b++) {{ const double *Am = {A}{ab}; double *Xm = {X} + b * {m * n};\n"
            f"    for (int r = 0; r < {m}; r++) {rng} {{ double s = Xm[r * {n} + i]; {inner} s -= Xm[r * {n} + l] * {T('l', 'i')};{div} Xm[r * {n} + i] = s; }}\n  }}"
        )


def _emit_iota(w: _Writer, e: Eqn) -> None:
    out = e.outs[0]
    shape, dim = tuple(int(n) for n in e.params["shape"]), int(e.params["dimension"])
    inner = int(np.prod(shape[dim + 1 :], dtype=np.int64))
    w.loop(
        out.size, f"{w.ref(out)}[j] = {_convert_expr(np.dtype(np.int64), np.dtype(out.dtype), f'(int64_t)((j / {inner}) % {shape[dim]})')};"
    )


def _emit_call(w: _Writer, e: Eqn) -> None:
    w.body.append(f"  {e.params['fn'].name}({', '.join(w.ref(x) for x in (*e.ins, *e.outs))});")


_EMITTERS = {
    "call": _emit_call,
    "iota": _emit_iota,
    "convert_element_type": _emit_convert,
    "select_n": _emit_select,
    "clamp": _emit_clamp,
    "integer_pow": _emit_integer_pow,
    "dot_general": _emit_dot,
    **{k: _emit_reduce for k in _REDUCE},
    "argmax": _emit_argminmax,
    "argmin": _emit_argminmax,
    "cumsum": _emit_cumulative,
    "cumprod": _emit_cumulative,
    "cummax": _emit_cumulative,
    "cummin": _emit_cumulative,
    "gather": _emit_gather,
    "scatter": _emit_scatter,
    "scatter-add": _emit_scatter,
    "scatter_add": _emit_scatter,
    "scatter-mul": _emit_scatter,
    "scatter_mul": _emit_scatter,
    "dynamic_slice": _emit_dynamic_slice,
    "dynamic_update_slice": _emit_dynamic_update_slice,
    "sort": _emit_sort,
    "lu": _emit_lu,
    "triangular_solve": _emit_triangular_solve,
    "scan": lambda w, e: _emit_scan(w, e),
    "bitcast_convert_type": _emit_bitcast,
}


# -------------------------------------------------------------------------------------- storage


class _Pool:
    def __init__(self):
        self.free: list[list[int]] = []  # [start, size], sorted
        self.size = 0

    def take(self, n: int) -> int:
        n = max(n, 1)
        for blk in self.free:
            if blk[1] >= n:
                s = blk[0]
                blk[0] += n
                blk[1] -= n
                if blk[1] == 0:
                    self.free.remove(blk)
                return s
        if self.free and self.free[-1][0] + self.free[-1][1] == self.size:  # grow the last free block
            s = self.free.pop()[0]
            self.size = s + n
            return s
        s = self.size
        self.size += n
        return s

    def give(self, s: int, n: int) -> None:
        n = max(n, 1)
        self.free.append([s, n])
        self.free.sort()
        merged: list[list[int]] = []
        for blk in self.free:
            if merged and merged[-1][0] + merged[-1][1] == blk[0]:
                merged[-1][1] += blk[1]
            else:
                merged.append(blk)
        self.free = merged


def _allocate(eqns: list[Eqn], outputs: list[Val], pools: dict | None = None) -> tuple[int, int]:
    """Give every value defined in ``eqns`` that owns storage a slot, first fit, reused after its last
    use; ``outputs`` live to the end. A scan's body is allocated inside the scan's equation (its
    values live while the loop runs), in the same pools."""
    pools = pools if pools is not None else {"d": _Pool(), "i": _Pool()}
    local = {id(o) for e in eqns for o in e.outs if o.base is None and o.const is None and o.arg is None}
    for i, e in enumerate(eqns):
        for x in (*e.ins, *e.outs):
            r = x.root()
            if id(r) in local:
                r.last_use = max(r.last_use, i)
    for v in outputs:
        if id(v.root()) in local:
            v.root().last_use = len(eqns)
    dying: dict[int, list[Val]] = {}
    for i, e in enumerate(eqns):
        for o in e.outs:
            if id(o) in local and o.slot is None:
                o.slot = pools[o.pool].take(o.size)
                dying.setdefault(o.last_use, []).append(o)
        if e.prim == "scan":
            _allocate(e.params["body"], e.params["body_outs"], pools)
        for r in dying.pop(i, []):
            assert r.slot is not None
            pools[r.pool].give(r.slot, r.size)
    for rs in dying.values():  # the outputs: free at the end of a scan's body (nothing at the top)
        for r in rs:
            assert r.slot is not None
            pools[r.pool].give(r.slot, r.size)
    return pools["d"].size, pools["i"].size


def _views(eqns: list[Eqn]) -> None:
    for e in eqns:  # views first, so that storage knows who shares a buffer
        if e.prim in _MOVES and not any(x.const is not None for x in e.ins):
            _as_view(e, _element_map(e))
        if e.prim == "scan":
            _views(e.params["body"])


def _emit_block(w: _Writer, eqns: list[Eqn], counts: dict) -> None:
    for e in eqns:
        counts[e.prim] = counts.get(e.prim, 0) + 1
        n_before = len(w.body)
        _emit_eqn(w, e)
        if len(w.body) > n_before:  # name what each statement computes (for a reader, a profiler)
            shapes = ", ".join("x".join(map(str, o.shape)) or "scalar" for o in e.outs)
            w.body[n_before] += f" /* {e.prim} -> {shapes} */"


def _emit_scan(w: _Writer, e: Eqn) -> None:
    p = e.params
    nc, nk, n, var = p["num_consts"], p["num_carry"], p["length"], p["var"]
    init, carry, ys = e.ins[nc : nc + nk], e.outs[:nk], e.outs[nk:]
    for x, c in zip(init, carry):
        if x.root() is not c.root() and c.size:
            w.loop(c.size, f"{w.ref(c)}[j] = {w.at(x, 'j')};")
    w.body.append(f"  for (int64_t {var}_i = 0; {var}_i < {n}; {var}_i++) {{")
    w.body.append(f"  const int64_t {var} = {f'{n} - 1 - {var}_i' if p['reverse'] else f'{var}_i'}; (void){var};")
    _emit_block(w, p["body"], w.counts)
    outs = p["body_outs"]
    for o, y in zip(outs[nk:], ys):  # ys first: a y may read the carry this iteration started from
        if o.size:
            w.loop(o.size, f"{w.ref(y)}[{var} * {o.size} + j] = {w.at(o, 'j')};")
    # the new carry: staged where it reads another carry's storage (a permutation of the carry)
    roots = {id(c.root()) for c in carry}
    staged = []
    for j, (o, c) in enumerate(zip(outs[:nk], carry)):
        if o.root() is c.root() and o.root_offset() == c.root_offset() and not o.dyn_offset():
            continue
        if id(o.root()) in roots and c.size:
            ctype = "double" if c.pool == "d" else "int64_t"
            w.body.append(f"  {ctype} {var}_s{j}[{c.size}]; for (int j = 0; j < {c.size}; j++) {var}_s{j}[j] = {w.at(o, 'j')};")
            staged.append((j, c))
        elif c.size:
            w.loop(c.size, f"{w.ref(c)}[j] = {w.at(o, 'j')};")
    for j, c in staged:
        w.loop(c.size, f"{w.ref(c)}[j] = {var}_s{j}[j];")
    w.body.append("  }")


# ------------------------------------------------------------------------------------------ entry


def emit_function(fun, *example_args, name: str = "step", static_argnums=(), packed: bool = False, share: bool = False) -> CFunction:
    """C99 source of ``fun`` at the shapes and dtypes of ``example_args`` (pytrees of arrays).

    The function written is ``void name(<inputs>, <outputs>, double *D, int64_t *I)``: one
    ``const double *`` (floating) or ``const int64_t *`` (integer, boolean) pointer per leaf of the
    flattened arguments, then one ``double *`` / ``int64_t *`` per leaf of the flattened result, then
    the caller's work arrays of :attr:`CFunction.n_double` and :attr:`CFunction.n_int` elements.
    Outputs are written after every input has been read, so an output may share memory with an input
    of the same size and type (a state updated in place). ``packed``: the signature is instead
    ``void name(const void *const *args, void *const *res, double *D, int64_t *I)``, the pointers in
    two arrays (a model of hundreds of leaves), and its pointers are ``restrict``: no output may then
    share memory with an input. The work arrays never alias anything. ``share``: a sub-program called from several places is
    written once as a ``static`` function (:class:`_Shared`; the same arithmetic, less C to compile)."""
    closed = jax.make_jaxpr(fun, static_argnums=static_argnums)(*example_args)
    flat_args, in_tree = jax.tree_util.tree_flatten(example_args)
    out_shapes = jax.eval_shape(fun, *example_args)
    _, out_tree = jax.tree_util.tree_flatten(out_shapes)
    shared = _Shared(name, closed) if share else None
    fn = _emit_closed(closed, name, packed=packed, shared=shared)
    fn.in_tree, fn.out_tree = in_tree, out_tree
    if shared is not None and shared.order:
        fn.source = "\n".join(f.source for f in shared.order) + "\n" + fn.source
        for f in shared.order:
            fn.primitives = {k: fn.primitives.get(k, 0) + f.primitives.get(k, 0) for k in {*fn.primitives, *f.primitives}}
    return fn


def _emit_closed(closed, name: str, packed: bool = False, shared: _Shared | None = None, static: bool = False) -> CFunction:
    """The C function of a closed jaxpr (see :func:`emit_function`); ``static``: file-local."""
    prog = _Program(shared)
    ins = []
    for k, v in enumerate(closed.jaxpr.invars):
        x = Val(tuple(v.aval.shape), v.aval.dtype, arg=f"in{k}")
        _pool(x.dtype)
        ins.append(x)
    outs = prog.inline(closed.jaxpr, closed.consts, ins)
    eqns = _dead_code(prog.eqns, outs)
    _views(eqns)
    n_d, n_i = _allocate(eqns, outs)

    w = _Writer(name)
    counts: dict[str, int] = {}
    w.counts = counts
    _emit_block(w, eqns, counts)
    # the outputs, after every input was read
    # restrict: the work arrays never alias anything; a shared (static) function's arguments are disjoint
    # slots of its caller's work; the packed entry's arrays are the caller's own (anic.cengine)
    rs = "restrict " if static else ""
    params = [f"{'const double' if x.pool == 'd' else 'const int64_t'} *{rs}in{k}" for k, x in enumerate(ins)]
    for k, o in enumerate(outs):
        params.append(f"{'double' if o.pool == 'd' else 'int64_t'} *{rs}out{k}")
    copies = []
    for k, o in enumerate(outs):
        if o.size == 0:
            continue
        expr = w.at(o, "j")
        if np.dtype(o.dtype) == np.bool_ and o.const is not None:
            expr = _lit(int(o.const.reshape(-1)[0]), np.int64) if o.size == 1 else expr
        stage = f"out{k}_v"
        ctype = "double" if o.pool == "d" else "int64_t"
        copies.append((k, o, stage, ctype, expr))
    # stage every output in locals/work first: an output pointer may alias an input
    stage_lines, write_lines = [], []
    for k, o, stage, ctype, expr in copies:
        if o.const is None and o.root().arg is not None:  # an input passed through: copy via a stack buffer
            stage_lines.append(f"  {ctype} {stage}[{o.size}]; for (int j = 0; j < {o.size}; j++) {stage}[j] = {expr};")
            write_lines.append(f"  for (int j = 0; j < {o.size}; j++) out{k}[j] = {stage}[j];")
        else:
            write_lines.append(
                f"  for (int j = 0; j < {o.size}; j++) out{k}[j] = {expr};"
                if o.size > 1
                else f"  out{k}[0] = {expr.replace('[j]', '[0]')};"
            )
    params += ["double *restrict D", "int64_t *restrict I"]
    prelude = []
    if packed:
        for k, x in enumerate(ins):
            t = "const double" if x.pool == "d" else "const int64_t"
            prelude.append(f"  {t} *restrict in{k} = ({t} *)args[{k}];")
        for k, o in enumerate(outs):
            t = "double" if o.pool == "d" else "int64_t"
            prelude.append(f"  {t} *restrict out{k} = ({t} *)res[{k}];")
        params = ["const void *const *args", "void *const *res", "double *restrict D", "int64_t *restrict I"]
    decl = f"{'static ' if static else ''}void {name}({', '.join(params)})"
    body = "\n".join(prelude + w.body + stage_lines + write_lines)
    unused = "  " + " ".join(f"(void)in{k};" for k in range(len(ins))) + " (void)D; (void)I;\n"
    used = set(re.findall(rf"\b{name}_t\d+\b", body))
    tables = [t for t in w.tables if re.search(rf"\b({name}_t\d+)\[", t).group(1) in used]  # type: ignore[union-attr]
    if packed:
        body = "\n".join(prelude) + "\n" + unused + "\n".join(w.body + stage_lines + write_lines)
        unused = ""
    source = "\n".join(tables) + ("\n\n" if tables else "") + f"{decl} {{\n{unused}{body}\n}}\n"
    return CFunction(
        name=name,
        declaration=decl + ";",
        source=source,
        inputs=[(x.shape, np.dtype(x.dtype)) for x in ins],
        outputs=[(o.shape, np.dtype(o.dtype)) for o in outs],
        n_double=n_d,
        n_int=n_i,
        packed=packed,
        primitives=counts,
    )


def emit_source(functions: list[CFunction], header: str = "") -> str:
    """One C99 translation unit holding ``functions`` (and their tables), with the helpers they use."""
    parts = [header, "#include <math.h>\n#include <stdint.h>\n", _HELPERS]
    if any("anic_erfinv(" in f.source for f in functions):
        try:
            parts.append(scalar_function("erf_inv", "anic_erfinv"))
        except UnsupportedPrimitive:
            parts.append(_ERFINV_NEWTON)
    parts += [f.source for f in functions]
    return "\n".join(p for p in parts if p)
