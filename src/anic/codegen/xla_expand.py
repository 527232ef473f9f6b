"""Element-wise primitives that XLA expands itself (``erf_inv``): their C taken from XLA's expansion.

C99 has no inverse error function, and an accurate one differs from XLA's: XLA evaluates Giles'
piecewise polynomial (errors up to ~3e-13 relative), and a closed loop with a quantiser turns a
1e-13 change of a noise sample into 1e-8 of a metric. So the C evaluates what XLA evaluates: the
installed XLA compiles ``jax.lax.erf_inv`` on a float64 vector, and the optimised HLO of that one
element-wise fusion (constants, compares, selects, Horner steps) is translated instruction by
instruction into a scalar C function. If the HLO has another shape than one fusion of the
operations below, :func:`scalar_function` raises :class:`~anic.codegen.emit.UnsupportedPrimitive`.
"""

from __future__ import annotations

import functools
import re

import jax
import numpy as np

from .._setup import configure
from ..errors import UnsupportedPrimitive

__all__ = ["scalar_function"]

_BINARY = {"add": "+", "subtract": "-", "multiply": "*", "divide": "/", "and": "&&", "or": "||"}
_UNARY = {
    "abs": "fabs({0})",
    "negate": "(-{0})",
    "sqrt": "sqrt({0})",
    "rsqrt": "(1.0 / sqrt({0}))",
    "log": "log({0})",
    "log-plus-one": "log1p({0})",
    "exponential": "exp({0})",
    "exponential-minus-one": "expm1({0})",
    "floor": "floor({0})",
    "ceil": "ceil({0})",
    "not": "(!{0})",
    "tanh": "tanh({0})",
}
_COMPARE = {"EQ": "==", "NE": "!=", "LT": "<", "LE": "<=", "GT": ">", "GE": ">="}
_LINE = re.compile(r"^(ROOT\s+)?%(\S+)\s*=\s*(\S+)\s+([a-z\-]+)\((.*?)\)(.*)$")


def _literal(text: str) -> str:
    v = float(text)
    if np.isnan(v):
        return "NAN"
    if np.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    return v.hex() if v != 0 else "0.0"


@functools.cache
def scalar_function(primitive_name: str, c_name: str) -> str:
    """C99 ``static double c_name(double x)``: XLA's expansion of the element-wise ``jax.lax`` function
    ``primitive_name`` (``"erf_inv"``) on float64."""
    fun = getattr(jax.lax, primitive_name)
    configure()  # float64
    hlo = jax.jit(fun).lower(np.zeros(3)).compile().as_text() or ""
    body = _fused_body(hlo)
    names: dict[str, str] = {}
    lines = []
    root = None
    for raw in body:
        line = re.sub(r", metadata=\{.*?\}", "", raw.strip())
        m = _LINE.match(line)
        if not m:
            continue
        is_root, name, typ, op, args, rest = m.groups()
        var = "v_" + re.sub(r"\W", "_", name)
        expr: str | None
        ctype = "int" if typ.startswith("pred") else "double"
        refs = [names.get(a.strip().lstrip("%")) for a in args.split(",") if a.strip().startswith("%")]
        if op == "parameter":
            expr = "x"
        elif op == "constant":
            expr = _literal(args)
        elif op in ("broadcast", "copy", "bitcast", "reshape"):
            expr = refs[0]
        elif op in _UNARY:
            expr = _UNARY[op].format(refs[0])
        elif op in _BINARY:
            expr = f"({refs[0]} {_BINARY[op]} {refs[1]})"
        elif op == "compare":
            d = re.search(r"direction=(\w+)", rest)
            expr = f"({refs[0]} {_COMPARE[d.group(1)]} {refs[1]})" if d else None
        elif op == "select":
            expr = f"({refs[0]} ? {refs[1]} : {refs[2]})"
        elif op in ("maximum", "minimum"):
            expr = f"anic_f{'max' if op == 'maximum' else 'min'}({refs[0]}, {refs[1]})"
        else:
            expr = None
        if expr is None or any(r is None for r in refs):
            raise _unsupported(primitive_name, f"XLA's expansion uses `{op}`")
        names[name] = var
        lines.append(f"  const {ctype} {var} = {expr};")
        if is_root:
            root = var
    if root is None:
        raise _unsupported(primitive_name, "no ROOT in XLA's expansion")
    src = "\n".join(lines)
    return f"/* XLA's own expansion of jax.lax.{primitive_name} (float64), translated from its optimised HLO */\nstatic double {c_name}(double x) {{\n{src}\n  return {root};\n}}\n"


def _fused_body(hlo: str) -> list[str]:
    """The lines of the one fused computation (or of the entry, when nothing was fused)."""
    blocks = re.findall(r"\n(%?[\w.\-]+ \([^\n]*\) -> [^\n]*\{\n)(.*?)\n\}", hlo, flags=re.S)
    fused = [b for head, b in blocks if "fused" in head or "fusion" in head]
    if len(fused) == 1:
        return fused[0].splitlines()
    entry = [b for head, b in blocks if head.startswith("ENTRY") or "main" in head]
    if len(fused) == 0 and entry:
        return entry[0].splitlines()
    raise _unsupported("erf_inv", f"XLA's expansion is {len(fused)} fused computations, not one")


def _unsupported(name: str, problem: str) -> UnsupportedPrimitive:
    return UnsupportedPrimitive(name, problem)
