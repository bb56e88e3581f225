"""Distances between the primitives of the collision model, in structure-of-arrays form.

Points and segment end points are 3-vectors as tuples of arrays (:mod:`pkmjax.math.soa`) with any
common batch shape (pairs, samples, designs), so a whole swarm's distances are elementwise
algebra over one batch.  Every function is finite for every finite input, degenerate
segments (zero length) and parallel segments included, and differentiable almost
everywhere (the non-smooth set: where the closest points jump or a clamp switches, and a
zero distance, where the gradient is set to 0).

Units: whatever the inputs' (pkmjax uses m).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from pkmjax.math import soa as S

__all__ = ["safe_norm", "point_segment_distance_sq", "segment_segment_distance_sq",
           "segment_segment_distance", "point_box_signed_distance",
           "point_cylinder_signed_distance", "segment_box_signed_distance"]


def safe_norm(v):
    """|v| with gradient 0 (instead of NaN) at v = 0.  v: Vec3 or a tuple of components."""
    sq = sum(c * c for c in v)
    pos = sq > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


def _ratio01(num, den):
    """num / den clamped to [0, 1]; 0 where den <= 0 (a degenerate segment)."""
    ok = den > 0
    return jnp.where(ok, jnp.clip(num / jnp.where(ok, den, 1.0), 0.0, 1.0), 0.0)


def point_segment_distance_sq(p, a, b):
    """Squared distance from point p to the segment a-b, and the segment parameter t in
    [0, 1] of the closest point a + t (b - a).  All Vec3 of one batch shape."""
    d = S.vsub(b, a)
    t = _ratio01(S.vdot(S.vsub(p, a), d), S.vdot(d, d))
    e = S.vsub(p, S.vadd(a, S.vscale(t, d)))
    return S.vdot(e, e), t


def _points_sq(p1, d1, s, p2, d2, t):
    e = S.vsub(S.vadd(p1, S.vscale(s, d1)), S.vadd(p2, S.vscale(t, d2)))
    return S.vdot(e, e)


def segment_segment_distance_sq(p1, q1, p2, q2):
    """Squared distance between the segments p1-q1 and p2-q2 (Vec3 of one batch shape).

    The closest points minimise a convex quadratic in the segment parameters (s, t) over
    [0, 1]^2.  Its minimum lies either at the lines' common perpendicular with both feet
    inside the segments, or with one end point on one segment: the result is the minimum
    over these candidates -- the solution of the 2x2 normal equations, clamped as in
    Ericson's "Real-Time Collision Detection" (5.1.9), and the four end-point to segment
    distances.  The end-point candidates keep the result exact to rounding for (nearly)
    parallel segments, where the normal equations are ill-conditioned; an inaccurate
    interior candidate is still a pair of points on the segments, so it can only
    overestimate, and near a true interior minimum its error is of second order."""
    d1, d2, r = S.vsub(q1, p1), S.vsub(q2, p2), S.vsub(p1, p2)
    a, e, b = S.vdot(d1, d1), S.vdot(d2, d2), S.vdot(d1, d2)
    c, f = S.vdot(d1, r), S.vdot(d2, r)
    s = _ratio01(b * f - c * e, a * e - b * b)  # 0 for parallel or degenerate segments
    t = (b * s + f) / jnp.where(e > 0, e, 1.0) * (e > 0)
    t_c = jnp.clip(t, 0.0, 1.0)
    # s again for the clamped t (and for a point-like second segment, whose t is 0)
    s = jnp.where((t == t_c) & (e > 0), s, _ratio01(b * t_c - c, a))
    best = _points_sq(p1, d1, s, p2, d2, t_c)
    for pt, (a0, a1) in ((p1, (p2, q2)), (q1, (p2, q2)), (p2, (p1, q1)), (q2, (p1, q1))):
        best = jnp.minimum(best, point_segment_distance_sq(pt, a0, a1)[0])
    return best


def segment_segment_distance(p1, q1, p2, q2):
    """Distance between the segments p1-q1 and p2-q2 (see
    :func:`segment_segment_distance_sq`); gradient 0 where they touch or cross."""
    sq = segment_segment_distance_sq(p1, q1, p2, q2)
    pos = sq > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


def point_box_signed_distance(p, lo, hi):
    """Signed distance from p to the axis-aligned box [lo, hi] (Vec3 each, lo <= hi):
    > 0 outside (the Euclidean distance), < 0 inside (minus the distance to the surface)."""
    q = tuple(jnp.abs(pk - (l + h) / 2) - (h - l) / 2 for pk, l, h in zip(p, lo, hi))
    outside = safe_norm(tuple(jnp.maximum(qk, 0.0) for qk in q))
    return outside + jnp.minimum(jnp.maximum(jnp.maximum(q[0], q[1]), q[2]), 0.0)


def point_cylinder_signed_distance(p, centre_xy, radius, z_range):
    """Signed distance from p to the solid cylinder with vertical axis through centre_xy
    (cx, cy), the given radius and z in z_range (z_min, z_max); sign as
    :func:`point_box_signed_distance`."""
    dr = safe_norm((p[0] - centre_xy[0], p[1] - centre_xy[1])) - radius
    z_mid, z_half = (z_range[0] + z_range[1]) / 2, (z_range[1] - z_range[0]) / 2
    dz = jnp.abs(p[2] - z_mid) - z_half
    outside = safe_norm((jnp.maximum(dr, 0.0), jnp.maximum(dz, 0.0)))
    return outside + jnp.minimum(jnp.maximum(dr, dz), 0.0)


# golden-section steps of segment_box_signed_distance: the bracket shrinks to 0.618^n of the
# segment, 4e-9 of it for n = 40
BOX_SEARCH_STEPS = 40


def segment_box_signed_distance(p, q, lo, hi, steps: int = BOX_SEARCH_STEPS):
    """Smallest signed distance (:func:`point_box_signed_distance`) from the points of the
    segment p-q to the box [lo, hi].  The signed distance to a convex set is a convex
    function of the point, so along the segment it has one minimum: a golden-section
    search of ``steps`` steps brackets it (to 0.618^steps of the segment's length), and the
    result is the smallest of the end points and the bracket's best point, so it never
    exceeds the true end-point values; its error is at most the bracket width times the
    slope (< 1 along the segment's length)."""
    d = S.vsub(q, p)
    at = lambda t: point_box_signed_distance(S.vadd(p, S.vscale(t, d)), lo, hi)
    g = (jnp.sqrt(5.0) - 1) / 2
    zero = jnp.zeros_like(sum(d))
    a, b = zero, zero + 1.0
    c, e = b - g * (b - a), a + g * (b - a)
    fc, fe = at(c), at(e)

    def step(_, st):
        a, b, c, e, fc, fe = st
        left = fc <= fe  # the minimum lies in [a, e]
        a, b = jnp.where(left, a, c), jnp.where(left, e, b)
        c_new = jnp.where(left, b - g * (b - a), e)
        e_new = jnp.where(left, c, a + g * (b - a))
        f_new = at(jnp.where(left, c_new, e_new))
        fc, fe = jnp.where(left, f_new, fe), jnp.where(left, fc, f_new)
        return a, b, c_new, e_new, fc, fe

    a, b, c, e, fc, fe = jax.lax.fori_loop(0, steps, step, (a, b, c, e, fc, fe))
    return jnp.minimum(jnp.minimum(at(zero), at(zero + 1.0)), jnp.minimum(fc, fe))
