"""C from JAX: any jitted step written out as C99 source (:mod:`.emit`), compiled and loaded
(:mod:`.cbuild`). The controller's export (``anic export``) is :mod:`anic.export`; this floor knows
nothing of controllers: it walks a jaxpr."""

from .cbuild import CompileError, compile_shared, compiler
from .emit import CFunction, UnsupportedPrimitive, emit_function, emit_source

__all__ = ["CFunction", "CompileError", "UnsupportedPrimitive", "compile_shared", "compiler", "emit_function", "emit_source"]
