"""Frozen-dataclass pytrees: array fields are leaves, fields marked static are aux data."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np


def static_field(**kwargs):
    """A dataclass field that is part of the pytree structure, not a leaf.

    Changing a static field retraces a jitted function; changing a leaf does not.
    """
    return dataclasses.field(metadata={"static": True}, **kwargs)


def pytree_dataclass(cls):
    """Make ``cls`` a frozen dataclass registered as a JAX pytree."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    fields = dataclasses.fields(cls)
    data = [f.name for f in fields if not f.metadata.get("static", False)]
    meta = [f.name for f in fields if f.metadata.get("static", False)]
    return jax.tree_util.register_dataclass(cls, data_fields=data, meta_fields=meta)


def as_array(x, dtype=None) -> jax.Array:
    """``jnp.asarray`` without its compilation: JAX 0.10 stages ``jnp.asarray`` of a
    concrete value through a jitted copy, one compilation per shape (~20 ms each, a tenth
    of a warm CLI run); ``jax.device_put`` of a NumPy array compiles nothing. A tracer is
    returned through ``jnp.asarray``."""
    if isinstance(x, jax.core.Tracer):
        return jax.numpy.asarray(x, dtype=dtype)
    return jax.device_put(np.asarray(x, dtype=dtype))
