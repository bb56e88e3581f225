"""Structure-of-arrays algebra for small vectors and matrices.

Why: on XLA CPU, ``vmap`` over 3x3 / 4x4 matrix products and ``jnp.linalg.solve`` on
6x6 systems is several times slower than the same algebra written elementwise over the
batch axis (``BENCHMARKS.md``).  Every kernel of pkmjax therefore represents

- a 3-vector as a tuple ``(x, y, z)`` of arrays with one common batch shape,
- a 3x3 matrix as a tuple of three row tuples ``((r00, r01, r02), (r10, ...), ...)``,
- an ``r x c`` matrix as a tuple of ``r`` row tuples of ``c`` arrays,

and Python unrolls the (tiny, static) loops over components at trace time, so XLA sees
long chains of fusable elementwise operations over the batch.  Everything here is
dtype-generic and broadcasts like ``jnp`` arithmetic.
"""
from __future__ import annotations

import jax.numpy as jnp

# ----------------------------------------------------------------------------- 3-vectors

def vadd(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def vsub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def vscale(s, a):
    return (s * a[0], s * a[1], s * a[2])


def vdot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def vcross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def vnorm(a, eps=0.0):
    """Euclidean norm; ``eps`` > 0 keeps the gradient finite at zero."""
    return jnp.sqrt(vdot(a, a) + eps)


def against_legs(v, aligned: bool = False):
    """Per-pose values (a tuple of arrays (...,)) broadcast against a trailing leg axis:
    (..., 1).  ``aligned``: their batch already ends in the leg axis (e.g. one leg's samples
    used as the leg axis, :mod:`pkmjax.dynamics.legwise`), so they are returned as they are."""
    return tuple(v) if aligned else tuple(c[..., None] for c in v)


def from_last(x, k=None):
    """Split the last axis of an array into a tuple of arrays (AoS -> SoA)."""
    k = x.shape[-1] if k is None else k
    return tuple(x[..., i] for i in range(k))


def to_last(v):
    """Stack a tuple of arrays along a new last axis (SoA -> AoS)."""
    return jnp.stack(jnp.broadcast_arrays(*v), axis=-1)


def mat_from_last(m):
    """(..., r, c) array -> nested row tuples."""
    return tuple(tuple(m[..., i, j] for j in range(m.shape[-1])) for i in range(m.shape[-2]))


def mat_to_last(m):
    """Nested row tuples -> (..., r, c) array."""
    return jnp.stack([to_last(row) for row in m], axis=-2)


# ----------------------------------------------------------------------------- 3x3 matrices

def mT(R):
    return tuple(tuple(R[j][i] for j in range(len(R))) for i in range(len(R[0])))


def mv(R, v):
    return tuple(sum(R[i][k] * v[k] for k in range(len(v))) for i in range(len(R)))


def mtv(R, v):
    """R^T v."""
    return tuple(sum(R[k][i] * v[k] for k in range(len(v))) for i in range(len(R[0])))


def mm(A, B):
    return tuple(tuple(sum(A[i][k] * B[k][j] for k in range(len(B))) for j in range(len(B[0])))
                 for i in range(len(A)))


def mtm(A, B):
    """A^T B."""
    return tuple(tuple(sum(A[k][i] * B[k][j] for k in range(len(B))) for j in range(len(B[0])))
                 for i in range(len(A[0])))


def col(R, j):
    return tuple(R[i][j] for i in range(len(R)))


def skew(v):
    z = jnp.zeros_like(v[0])
    return ((z, -v[2], v[1]), (v[2], z, -v[0]), (-v[1], v[0], z))


def rotx_cs(c, s):
    o, z = jnp.ones_like(c), jnp.zeros_like(c)
    return ((o, z, z), (z, c, -s), (z, s, c))


def roty_cs(c, s):
    o, z = jnp.ones_like(c), jnp.zeros_like(c)
    return ((c, z, s), (z, o, z), (-s, z, c))


def rotz_cs(c, s):
    o, z = jnp.ones_like(c), jnp.zeros_like(c)
    return ((c, -s, z), (s, c, z), (z, z, o))


def rotx_rotz(ca, sa, ct, st):
    """Rx(alpha) Rz(theta) written out (the rotation of one modified-DH transform)."""
    z = jnp.zeros_like(ct * ca)
    return ((ct, -st, z + 0 * ca), (ca * st, ca * ct, -sa + z), (sa * st, sa * ct, ca + z))


# ----------------------------------------------------------------------------- Euler XYZ

def euler_xyz_to_rot(phi):
    """R = Rx(a) Ry(b) Rz(c) for phi = (a, b, c)."""
    ca, sa = jnp.cos(phi[0]), jnp.sin(phi[0])
    cb, sb = jnp.cos(phi[1]), jnp.sin(phi[1])
    cc, sc = jnp.cos(phi[2]), jnp.sin(phi[2])
    return ((cb * cc, -cb * sc, sb),
            (ca * sc + sa * sb * cc, ca * cc - sa * sb * sc, -sa * cb),
            (sa * sc - ca * sb * cc, sa * cc + ca * sb * sc, ca * cb))


def rot_to_euler_xyz(R):
    """XYZ Euler angles (a, b, c) of R = Rx(a) Ry(b) Rz(c), b in [-pi/2, pi/2].

    The argument of arcsin is clipped so that rounding never produces NaN; near the
    gimbal lock (|b| = pi/2) the angles a and c are not unique but stay finite.
    """
    b = jnp.arcsin(jnp.clip(R[0][2], -1.0, 1.0))
    a = jnp.arctan2(-R[1][2], R[2][2])
    c = jnp.arctan2(-R[0][1], R[0][0])
    return (a, b, c)


def euler_xyz_rate_matrix(phi):
    """T(phi) with omega = T(phi) phi_dot (omega in the fixed frame) for XYZ Euler angles."""
    ca, sa = jnp.cos(phi[0]), jnp.sin(phi[0])
    cb, sb = jnp.cos(phi[1]), jnp.sin(phi[1])
    o, z = jnp.ones_like(ca), jnp.zeros_like(ca)
    return ((o, z, sb + z), (z, ca, -sa * cb), (z, sa, ca * cb))


def euler_xyz_rate_matrix_inv(phi, eps=1e-12):
    """T(phi)^-1 in closed form; det T = cos(b).  |cos b| is floored at ``eps`` (gimbal lock)."""
    ca, sa = jnp.cos(phi[0]), jnp.sin(phi[0])
    cb, sb = jnp.cos(phi[1]), jnp.sin(phi[1])
    cb = jnp.where(jnp.abs(cb) < eps, jnp.where(cb < 0, -eps, eps), cb)
    o, z = jnp.ones_like(ca), jnp.zeros_like(ca)
    return ((o, sa * sb / cb, -ca * sb / cb), (z, ca, sa), (z, -sa / cb, ca / cb))
