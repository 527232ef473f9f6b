"""Frozen dataclasses registered as JAX pytrees (parameters and states).

Fields marked ``static()`` are compile-time constants (flags, sizes); all other fields
are array leaves, so a parameter set can be traced, batched with ``vmap`` or
differentiated without recompiling for new numbers. ``x.replace(name=value)`` makes a copy
with fields changed (the instance itself is immutable).
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar, dataclass_transform

import jax

__all__ = ["Pytree", "one_kernel", "pytree", "static"]

T = TypeVar("T")


def static(default: Any = dataclasses.MISSING) -> Any:
    """A dataclass field that is part of the pytree structure, not a leaf."""
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata={"static": True})
    return dataclasses.field(default=default, metadata={"static": True})


class Pytree:
    """Base of anic's pytree classes: a typed :meth:`replace` (the decorator :func:`pytree` makes the
    class a frozen dataclass and registers it; a class decorated without this base gets ``replace`` too)."""

    def replace(self: T, **changes: Any) -> T:
        """A copy with the named fields changed."""
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


@dataclass_transform(frozen_default=True, field_specifiers=(dataclasses.field, static))
def pytree(cls: type[T]) -> type[T]:
    """Make ``cls`` a frozen dataclass and register it as a JAX pytree."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    fields = dataclasses.fields(cls)  # type: ignore[arg-type]
    data = [f.name for f in fields if not f.metadata.get("static")]
    meta = [f.name for f in fields if f.metadata.get("static")]
    jax.tree_util.register_dataclass(cls, data_fields=data, meta_fields=meta)
    if not hasattr(cls, "replace"):
        cls.replace = lambda self, **kw: dataclasses.replace(self, **kw)  # type: ignore[attr-defined]
    return cls


def one_kernel(*arrays):
    """The arrays (of one shape), computed together: stacked behind an optimisation barrier, XLA:CPU
    evaluates them in one kernel, once, where it would otherwise give each its own kernel or recompute
    them inside every consumer (a layout choice, the values are the same; on CPU the loop's cost is its
    number and size of kernels, docs/performance.md)."""
    v = jax.lax.optimization_barrier(jax.numpy.stack(arrays))
    return tuple(v[i] for i in range(len(arrays)))
