"""Immutable pytree dataclasses: ``dataclass`` and ``field`` as in ``flax.struct``
(same semantics: frozen, ``pytree_node=False`` fields are static metadata, ``.replace``),
without importing flax, whose package import costs ~0.5 s of every process's start."""
from __future__ import annotations

import dataclasses
import functools
import operator
from typing import dataclass_transform

import jax


def field(pytree_node: bool = True, *, metadata=None, **kwargs):
    """A dataclass field; ``pytree_node=False`` makes it static (not a leaf)."""
    return dataclasses.field(metadata={**(metadata or {}), "pytree_node": pytree_node}, **kwargs)


def replace(self, **updates):
    """A copy with the given fields replaced (validated like a new object)."""
    return dataclasses.replace(self, **updates)


def _getter(names):
    """``obj -> tuple of obj.<name> for names`` (``operator.attrgetter``, always a tuple)."""
    if len(names) == 1:
        one = operator.attrgetter(names[0])
        return lambda obj: (one(obj),)
    return operator.attrgetter(*names) if names else (lambda obj: ())


@dataclass_transform(frozen_default=True, field_specifiers=(field, dataclasses.field))  # for type checkers
def dataclass(cls=None, **kwargs):
    """A frozen dataclass registered as a JAX pytree (``flax.struct.dataclass``).

    JAX rebuilds instances (``tree_unflatten``: ``jax.tree.map``, ``jit`` outputs, ``grad``
    cotangents) without calling ``__init__``, so a rebuild never runs the constructor's
    validation -- on a jit's first call and on its cached calls alike (with
    ``register_dataclass`` the cached path rebuilt through ``__init__`` and checked, the
    first call did not). Users' constructions and ``.replace`` are validated as before."""
    if cls is None:
        return functools.partial(dataclass, **kwargs)
    kwargs.setdefault("frozen", True)
    cls = dataclasses.dataclass(**kwargs)(cls)
    fields = dataclasses.fields(cls)
    data = tuple(f.name for f in fields if f.metadata.get("pytree_node", True))
    meta = tuple(f.name for f in fields if not f.metadata.get("pytree_node", True))
    keys = tuple(jax.tree_util.GetAttrKey(name) for name in data)
    get_data, get_meta = _getter(data), _getter(meta)

    def flatten_with_keys(obj):
        return list(zip(keys, get_data(obj))), get_meta(obj)

    def flatten(obj):
        return get_data(obj), get_meta(obj)

    def unflatten(aux, children):
        obj = object.__new__(cls)
        for name, value in zip(meta + data, tuple(aux) + tuple(children)):
            object.__setattr__(obj, name, value)
        return obj

    jax.tree_util.register_pytree_with_keys(cls, flatten_with_keys, unflatten, flatten)
    cls.replace = replace
    return cls
