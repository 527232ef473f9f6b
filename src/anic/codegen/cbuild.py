"""Compile generated C with the machine's C compiler and load it (ctypes), cached by content.

The cache lives in ``$ANIC_CACHE_DIR/c`` (default ``~/.cache/anic/c``; ``ANIC_CACHE_DIR=off`` puts it
in a temporary directory of the process): a shared object is named by the SHA-256 of its source and
the compiler's flags, so the same scenario compiles once per machine.
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import jax
import numpy as np

from ..errors import AnicError
from .emit import emit_source

__all__ = ["CFLAGS", "CompileError", "cache_dir", "compile_shared", "compiler", "load", "CallableC"]

#: the flags every build uses: C99, warnings are errors, no FMA contraction (the C's rounding stays
#: that of the operations written), position-independent for a shared object
CFLAGS = ("-std=c99", "-O3", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off", "-fno-math-errno")


class CompileError(AnicError):
    """No C compiler, or the generated source did not compile (the compiler's message is kept)."""


def compiler() -> str | None:
    """The C compiler: ``$CC`` if set, else ``cc``, ``gcc`` or ``clang`` on PATH; None if none is."""
    cc = os.environ.get("CC")
    if cc:
        return shutil.which(cc)
    for c in ("cc", "gcc", "clang"):
        path = shutil.which(c)
        if path:
            return path
    return None


_TMP: list[str] = []


def cache_dir() -> Path:
    root = os.environ.get("ANIC_CACHE_DIR")
    if root == "off":
        if not _TMP:
            _TMP.append(tempfile.mkdtemp(prefix="anic-c-"))
            atexit.register(shutil.rmtree, _TMP[0], True)
        return Path(_TMP[0])
    base = Path(root) if root else Path.home() / ".cache" / "anic"
    d = base / "c"
    d.mkdir(parents=True, exist_ok=True)
    return d


def compile_shared(source: str, name: str = "anic", extra_flags: tuple[str, ...] = ()) -> Path:
    """The shared object of ``source`` (compiled now, or found in the cache)."""
    cc = compiler()
    if cc is None:
        raise CompileError("no C compiler found (looked for $CC, cc, gcc, clang): install one, e.g. `apt-get install gcc`")
    flags = (*CFLAGS, "-fPIC", "-shared", *extra_flags)
    key = hashlib.sha256((source + "\0" + " ".join(flags) + "\0" + cc).encode()).hexdigest()[:24]
    out = cache_dir() / f"{name}-{key}.so"
    if out.exists():
        return out
    src = out.with_suffix(".c")
    src.write_text(source)
    tmp = out.with_suffix(f".{os.getpid()}.tmp")
    proc = subprocess.run([cc, *flags, "-o", str(tmp), str(src), "-lm"], capture_output=True, text=True)
    if proc.returncode != 0:
        msg = (proc.stderr or proc.stdout).strip().splitlines()
        raise CompileError(f"{cc} failed on {src}: " + " | ".join(msg[:5]))
    os.replace(tmp, out)
    return out


def load(path: Path) -> ctypes.CDLL:
    return ctypes.CDLL(str(path))


class CallableC:
    """A generated function (:class:`~anic.codegen.emit.CFunction`) compiled and callable from Python
    with the pytrees it was emitted for: ``CallableC(fn)(*args)`` returns the result pytree (numpy).
    Each call allocates its own work arrays, and ctypes releases the GIL while the C runs: calls from
    several threads run in parallel. A real-time caller uses the generated header instead."""

    def __init__(self, fn, source: str | None = None, extra_flags: tuple[str, ...] = ()):
        from_source = source if source is not None else emit_source([fn])
        self.fn = fn
        self.lib = load(compile_shared(from_source, name=fn.name, extra_flags=extra_flags))
        self.cfun = getattr(self.lib, fn.name)
        self.cfun.restype = None

    def __call__(self, *args):
        leaves = jax.tree_util.tree_leaves(args)
        if len(leaves) != len(self.fn.inputs):
            raise AnicError(f"{self.fn.name}: expected {len(self.fn.inputs)} input arrays, got {len(leaves)}")
        ins = [
            np.ascontiguousarray(np.asarray(x), dtype=np.float64 if dt.kind == "f" else np.int64)
            for x, (_, dt) in zip(leaves, self.fn.inputs)
        ]
        for k, (x, (shape, _)) in enumerate(zip(leaves, self.fn.inputs)):
            if np.shape(x) != tuple(shape):  # the C indexes with the shapes it was emitted for
                raise AnicError(f"{self.fn.name}: input array {k} has shape {np.shape(x)}, the C was emitted for {tuple(shape)}")
        outs = [np.empty(shape, dtype=np.float64 if dt.kind == "f" else np.int64) for shape, dt in self.fn.outputs]
        D, Int = np.empty(max(self.fn.n_double, 1)), np.empty(max(self.fn.n_int, 1), dtype=np.int64)
        if self.fn.packed:
            a_in = (ctypes.c_void_p * max(len(ins), 1))(*[a.ctypes.data for a in ins])
            a_out = (ctypes.c_void_p * max(len(outs), 1))(*[a.ctypes.data for a in outs])
            self.cfun(a_in, a_out, ctypes.c_void_p(D.ctypes.data), ctypes.c_void_p(Int.ctypes.data))
        else:
            self.cfun(*[ctypes.c_void_p(a.ctypes.data) for a in (*ins, *outs, D, Int)])
        res = [o.astype(dt) if dt.kind != "f" else o for o, (_, dt) in zip(outs, self.fn.outputs)]
        return jax.tree_util.tree_unflatten(self.fn.out_tree, res)
