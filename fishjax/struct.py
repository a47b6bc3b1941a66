"""Immutable pytree dataclasses: ``dataclass`` and ``field`` as in ``flax.struct``
(same semantics: frozen, ``pytree_node=False`` fields are static metadata, ``.replace``),
without importing flax, whose package import costs ~0.5 s of every process's start."""
from __future__ import annotations

import dataclasses
import functools

import jax


def field(pytree_node: bool = True, *, metadata=None, **kwargs):
    """A dataclass field; ``pytree_node=False`` makes it static (not a leaf)."""
    return dataclasses.field(metadata={**(metadata or {}), "pytree_node": pytree_node}, **kwargs)


def replace(self, **updates):
    """A copy with the given fields replaced (validated like a new object)."""
    return dataclasses.replace(self, **updates)


def dataclass(cls=None, **kwargs):
    """A frozen dataclass registered as a JAX pytree (``flax.struct.dataclass``)."""
    if cls is None:
        return functools.partial(dataclass, **kwargs)
    kwargs.setdefault("frozen", True)
    cls = dataclasses.dataclass(**kwargs)(cls)
    fields = dataclasses.fields(cls)
    jax.tree_util.register_dataclass(cls, [f.name for f in fields if f.metadata.get("pytree_node", True)],
                                     [f.name for f in fields if not f.metadata.get("pytree_node", True)])
    cls.replace = replace
    return cls
