"""Frozen dataclasses registered as JAX pytrees (parameters and states).

Fields marked ``static()`` are compile-time constants (flags, sizes); all other fields
are array leaves, so a parameter set can be traced, batched with ``vmap`` or
differentiated without recompiling for new numbers.
"""

from __future__ import annotations

import dataclasses

import jax


def static(default=dataclasses.MISSING):
    """A dataclass field that is part of the pytree structure, not a leaf."""
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata={"static": True})
    return dataclasses.field(default=default, metadata={"static": True})


def pytree(cls):
    """Make ``cls`` a frozen dataclass and register it as a JAX pytree."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    fields = dataclasses.fields(cls)
    data = [f.name for f in fields if not f.metadata.get("static")]
    meta = [f.name for f in fields if f.metadata.get("static")]
    jax.tree_util.register_dataclass(cls, data_fields=data, meta_fields=meta)
    cls.replace = lambda self, **kw: dataclasses.replace(self, **kw)
    return cls
