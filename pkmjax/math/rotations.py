"""Elementary rotations and XYZ Euler angles (pure jnp, any leading batch shape)."""
from __future__ import annotations

import jax.numpy as jnp

__all__ = ["rotx", "roty", "rotz", "euler_xyz"]


def rotx(t):
    c, s = jnp.cos(t), jnp.sin(t)
    o, z = jnp.ones_like(c), jnp.zeros_like(c)
    return jnp.stack([jnp.stack([o, z, z], -1), jnp.stack([z, c, -s], -1),
                      jnp.stack([z, s, c], -1)], -2)


def roty(t):
    c, s = jnp.cos(t), jnp.sin(t)
    o, z = jnp.ones_like(c), jnp.zeros_like(c)
    return jnp.stack([jnp.stack([c, z, s], -1), jnp.stack([z, o, z], -1),
                      jnp.stack([-s, z, c], -1)], -2)


def rotz(t):
    c, s = jnp.cos(t), jnp.sin(t)
    o, z = jnp.ones_like(c), jnp.zeros_like(c)
    return jnp.stack([jnp.stack([c, -s, z], -1), jnp.stack([s, c, z], -1),
                      jnp.stack([z, z, o], -1)], -2)


def euler_xyz(phi):
    """Rotation matrix Rx(a) Ry(b) Rz(c), phi (..., 3) -> (..., 3, 3)."""
    phi = jnp.asarray(phi)
    return rotx(phi[..., 0]) @ roty(phi[..., 1]) @ rotz(phi[..., 2])
