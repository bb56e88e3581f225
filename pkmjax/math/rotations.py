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


def euler_xyz_angles(R):
    """The XYZ Euler angles (a, b, c) of rotation matrices R (..., 3, 3) -> (..., 3), b in
    [-pi/2, pi/2] (the inverse of :func:`euler_xyz` away from b = +-pi/2)."""
    R = jnp.asarray(R)
    a = jnp.arctan2(-R[..., 1, 2], R[..., 2, 2])
    b = jnp.arcsin(jnp.clip(R[..., 0, 2], -1.0, 1.0))
    c = jnp.arctan2(-R[..., 0, 1], R[..., 0, 0])
    return jnp.stack([a, b, c], -1)
