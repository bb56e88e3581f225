"""Uniform random numbers that are the same draws in every precision.

``jax.random.uniform`` builds a float64 draw from 64 random bits and a float32 draw from 32
other bits, so the same key gives unrelated values in the two precisions.  The IK's random
restarts decide which assembly mode a leg lands in, so a float32 fitness would judge a
different robot than the float64 one.  :func:`uniform` returns float64's draws in every
precision: in float64 it is ``jax.random.uniform`` itself; otherwise it recomputes the two
32-bit words of each 64-bit draw (Threefry-2x32 on the key and a 64-bit counter, as JAX's
partitionable Threefry does) and rounds the float64 value to the requested precision.
"""
from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from jax.extend.random import threefry2x32_p

__all__ = ["uniform"]


def _same_as_float64_possible(key) -> bool:
    impl = jax.random.key_impl(key) if jnp.issubdtype(key.dtype, jax.dtypes.prng_key) else None
    threefry = impl is None or "threefry" in str(impl)
    return threefry and bool(jax.config.jax_threefry_partitionable)


def uniform(key: jax.Array, shape: tuple, dtype) -> jax.Array:
    """Uniform values in [0, 1) of ``shape``: float64's draws of ``key``, rounded to ``dtype``.

    Args:
      key: a JAX PRNG key (raw ``PRNGKey`` or typed Threefry key).
      shape: the output shape (fewer than 2**32 elements).
      dtype: a floating dtype.

    Returns:
      (*shape) array of ``dtype``: equal to ``jax.random.uniform(key, shape, float64)`` in
      float64 (the same program), its rounding otherwise.  Where JAX's Threefry is not the
      partitionable one, or the key another generator's, the plain ``jax.random.uniform`` of
      ``dtype``.
    """
    dtype = jnp.dtype(dtype)
    if dtype == jnp.float64 or not _same_as_float64_possible(key):
        return jax.random.uniform(key, shape, dtype)
    n = math.prod(shape)
    if n >= 2**32:
        raise ValueError(f"uniform draws at most 2**32 - 1 values, got shape {shape}")
    data = jax.random.key_data(key)
    k1 = jnp.broadcast_to(data[..., 0], shape)
    k2 = jnp.broadcast_to(data[..., 1], shape)
    counter_lo = jax.lax.iota(jnp.uint32, n).reshape(shape)
    hi, lo = threefry2x32_p.bind(k1, k2, jnp.zeros(shape, jnp.uint32), counter_lo)
    # float64's mantissa: the high word and the top 20 bits of the low word
    u = hi.astype(dtype) * 2.0**-32 + (lo >> 12).astype(dtype) * 2.0**-52
    # rounding may reach 1.0; keep the half-open interval
    return jnp.minimum(u, jnp.asarray(1.0, dtype) - jnp.finfo(dtype).epsneg)
