"""Uniform draws equal across precisions (pkmjax.math.random) and the design keys of float32
designs (pkmjax.synthesis.fitness.design_hash)."""
import jax
import jax.numpy as jnp
import numpy as np

from pkmjax.math import random as rnd
from pkmjax.synthesis import fitness as F


def test_float32_draws_are_float64_draws_rounded():
    """float64: jax.random.uniform itself; float32: the same draws to float32 rounding,
    unlike jax.random.uniform's float32 draws (other bits); in [0, 1)."""
    key = jax.random.PRNGKey(11)
    ref = np.asarray(jax.random.uniform(key, (7, 300), jnp.float64))
    np.testing.assert_array_equal(np.asarray(rnd.uniform(key, (7, 300), jnp.float64)), ref)
    u32 = jax.jit(lambda k: rnd.uniform(k, (7, 300), jnp.float32))(key)
    assert u32.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(u32, np.float64), ref, rtol=0, atol=6e-8)
    assert np.all((np.asarray(u32) >= 0) & (np.asarray(u32) < 1))
    plain = np.asarray(jax.random.uniform(key, (7, 300), jnp.float32), np.float64)
    assert np.max(np.abs(plain - ref)) > 0.1  # the problem this module solves
    # typed keys too
    typed = jax.random.key(11)
    np.testing.assert_allclose(np.asarray(rnd.uniform(typed, (7, 300), jnp.float32)),
                               u32, rtol=0, atol=0)


def test_float32_design_gets_the_float64_key_of_its_value():
    """design_hash of a float32 design equals the float64 hash of the same value, exactly,
    including ties of the 1e-12 quantisation (u = odd / 8192: u * 1e12 ends in .5) and the
    box's ends; a float32 design differing in one bit gets another key."""
    rng = np.random.default_rng(3)
    u = rng.uniform(size=(64, 12)).astype(np.float32)
    u[0, :4] = [0.0, 1.0, 1 / 8192, 3 / 8192]
    u[1] = (np.arange(1, 24, 2)[:12] / 8192).astype(np.float32)
    u[2] = rng.uniform(size=12).astype(np.float32) ** 12  # small values, large shifts
    h32 = jax.jit(jax.vmap(F.design_hash))(jnp.asarray(u))
    h64 = jax.jit(jax.vmap(F.design_hash))(jnp.asarray(u, jnp.float64))
    np.testing.assert_array_equal(np.asarray(h32), np.asarray(h64))
    # the quantisation itself, against numpy's float64
    lo, hi = jax.jit(F._quantised_words_f32)(jnp.asarray(u.ravel()))
    q = np.round(u.ravel().astype(np.float64) * 1e12)
    np.testing.assert_array_equal(np.asarray(lo), np.mod(q, 2.0**31).astype(np.uint32))
    np.testing.assert_array_equal(np.asarray(hi), np.floor(q / 2.0**31).astype(np.uint32))
    v = u[5].copy()
    v[3] = np.nextafter(v[3], np.float32(1))
    assert int(F.design_hash(jnp.asarray(v))) != int(h32[5])
