"""The collision model of a design: capsules along the links, base and platform as rings of
capsules, checked for self-collision, against an installation space and against obstacles.

Bodies (all capsules: a segment and a radius):

- every *link* of a leg: the segment between consecutive joint-frame origins
  A_i = p_0, p_1, ..., p_n = B_i (its constant MDH offset; for a prismatic joint the offset
  plus the joint's travel), radius = the tube's outer radius (the mass model's, or
  ``CollisionModel.link_radius``).  Links that are structurally of zero length (fixed zero
  offsets of a revolute joint, e.g. inside a spherical or universal joint) are joints, not
  bodies: their point is the end sphere of the neighbouring capsules, so the joints are the
  spheres of the capsule ends;
- the *base* and the *platform* as rings: capsules between neighbouring coupling points
  A_i - A_i+1 and B_i - B_i+1, radius ``plate_radius`` (default: the link radius).

Pairs checked (:func:`collision_geometry`, a static table built once per structure): every
pair of bodies, except neighbouring links of one leg (they meet at a joint by
construction), a leg's first link and the base ring's capsules at its coupling point A_i,
its last link and the platform ring's at B_i, and capsules of the same ring (one rigid
plate).  Degrees of violation (in m, over the checked samples): self-collision, the sum
over pairs of their largest penetration depth; installation space, the largest distance of
a body (end sphere) outside the space; obstacles, the sum over body-obstacle pairs of the
largest penetration.  Installation spaces are convex, so a capsule lies inside exactly when
both end spheres do.

Geometry of the installation space and obstacles is given in the world frame (m).
"""
from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pkmjax.collision import distance as D
from pkmjax.kinematics.legs import leg_frames_soa, leg_params
from pkmjax.math import soa as S

__all__ = ["CollisionModel", "collision_model", "CollisionGeometry", "collision_geometry",
           "pose_points", "pair_gaps", "CollisionState", "collision_state"]


class CollisionModel(NamedTuple):
    """Settings of the collision stages (static and hashable: part of a design space).

    Attributes:
        link_radius: radius of the link capsules, m; None: the mass model's tube radius.
        plate_radius: radius of the base and platform ring capsules, m; None: link radius.
        clearance: smallest allowed gap between two bodies' surfaces (and to an obstacle or
            the installation space's boundary), m.
        self_collision: check pairs of the robot's own bodies.
        plates: include the base and platform rings as bodies (else legs only).
        installation_box: ((x, y, z)_min, (x, y, z)_max) world frame, m, or None.
        installation_cylinder: (cx, cy, radius, z_min, z_max), vertical axis, m, or None.
        obstacle_boxes: boxes ((x, y, z)_min, (x, y, z)_max) no body may touch.
        obstacle_capsules: capsules ((x, y, z)_0, (x, y, z)_1, radius) no body may touch.
        trajectory_stride: check every k-th trajectory sample (corners: all).
        depth_scale: f_norm scale of the degrees of violation (eq. 23), m.
    """
    link_radius: float | None = None
    plate_radius: float | None = None
    clearance: float = 0.0
    self_collision: bool = True
    plates: bool = True
    installation_box: tuple | None = None
    installation_cylinder: tuple | None = None
    obstacle_boxes: tuple = ()
    obstacle_capsules: tuple = ()
    trajectory_stride: int = 1
    depth_scale: float = 0.1


def _vec3(v, what):
    try:
        out = tuple(float(x) for x in v)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: give three numbers (x, y, z) in m, got {v!r}") from None
    if len(out) != 3 or not all(np.isfinite(out)):
        raise ValueError(f"{what}: give three finite numbers (x, y, z) in m, got {v!r}")
    return out


def _box(b, what):
    try:
        lo, hi = b
    except (TypeError, ValueError):
        raise ValueError(f"{what}: give ((x, y, z)_min, (x, y, z)_max), got {b!r}") from None
    lo, hi = _vec3(lo, what + " min"), _vec3(hi, what + " max")
    if any(l >= h for l, h in zip(lo, hi)):
        raise ValueError(f"{what}: need min < max in x, y and z, got {lo} and {hi}")
    return lo, hi


def _positive(v, what, allow_zero=False):
    v = float(v)
    if not (np.isfinite(v) and (v >= 0 if allow_zero else v > 0)):
        raise ValueError(f"{what} must be a finite number {'>=' if allow_zero else '>'} 0, "
                         f"got {v}")
    return v


def collision_model(**kw) -> CollisionModel:
    """A validated :class:`CollisionModel` (lists, e.g. from a TOML file, become tuples);
    a ValueError naming the field for bad values."""
    unknown = set(kw) - set(CollisionModel._fields)
    if unknown:
        raise ValueError(f"collision: unknown setting(s) {sorted(unknown)}; allowed: "
                         f"{list(CollisionModel._fields)}")
    m = CollisionModel(**kw)
    out = {}
    for k in ("link_radius", "plate_radius"):
        out[k] = None if getattr(m, k) is None else _positive(getattr(m, k), k)
    out["clearance"] = _positive(m.clearance, "clearance", allow_zero=True)
    out["depth_scale"] = _positive(m.depth_scale, "depth_scale")
    if not (isinstance(m.trajectory_stride, (int, np.integer)) and m.trajectory_stride >= 1):
        raise ValueError(f"trajectory_stride must be an int >= 1, got {m.trajectory_stride!r}")
    out["installation_box"] = (None if m.installation_box is None
                               else _box(m.installation_box, "installation_box"))
    if m.installation_cylinder is not None:
        c = tuple(float(x) for x in m.installation_cylinder)
        if len(c) != 5 or not all(np.isfinite(c)) or c[2] <= 0 or c[3] >= c[4]:
            raise ValueError("installation_cylinder: give (cx, cy, radius > 0, z_min < z_max) "
                             f"in m, got {m.installation_cylinder!r}")
        out["installation_cylinder"] = c
    out["obstacle_boxes"] = tuple(_box(b, f"obstacle_boxes[{i}]")
                                  for i, b in enumerate(m.obstacle_boxes))
    caps = []
    for i, c in enumerate(m.obstacle_capsules):
        try:
            p0, p1, r = c
        except (TypeError, ValueError):
            raise ValueError(f"obstacle_capsules[{i}]: give ((x, y, z)_0, (x, y, z)_1, "
                             f"radius), got {c!r}") from None
        caps.append((_vec3(p0, f"obstacle_capsules[{i}] start"),
                     _vec3(p1, f"obstacle_capsules[{i}] end"),
                     _positive(r, f"obstacle_capsules[{i}] radius", allow_zero=True)))
    out["obstacle_capsules"] = tuple(caps)
    return m._replace(**out)


class CollisionGeometry(NamedTuple):
    """The static body and pair table of a structure (numpy; indices into the points of
    :func:`pose_points`, leg-major: point k of leg i is i (n + 1) + k).

    Attributes:
        start, end: (B,) end points of every body.
        radius: (B,) capsule radii, m.
        names: (B,) e.g. "leg 1 link 3", "base A1-A2", "platform B1-B2".
        pair_a, pair_b: (N,) bodies of the self-collision pairs.
        points: (Q,) distinct body end points; point_radius (Q,): their largest radius.
    """
    start: np.ndarray
    end: np.ndarray
    radius: np.ndarray
    names: tuple
    pair_a: np.ndarray
    pair_b: np.ndarray
    points: np.ndarray
    point_radius: np.ndarray
    model: CollisionModel


def _solid_links(space) -> list[int]:
    """0-based joints j whose offset (segment p_j -> p_j+1; the first from A) is a body:
    a non-zero or free MDH length, or a prismatic joint."""
    free = {nm for nm, _, _ in space.free}
    ch = space.chain
    return [j for j in range(ch.n_joints)
            if ch.joint_types[j] == "P" or ch.a[j] != 0 or ch.d[j] != 0
            or f"a{j + 1}" in free or f"d{j + 1}" in free]


@functools.lru_cache(maxsize=64)
def collision_geometry(space, model: CollisionModel | None = None) -> CollisionGeometry:
    """The body and pair table of a design space's structure (cached per structure)."""
    model = (space.collision if model is None else model) or CollisionModel()
    m, n = space.n_legs, space.chain.n_joints
    r_link = model.link_radius or space.mass_model.tube_diameter / 2
    r_plate = model.plate_radius or r_link
    links = _solid_links(space)
    start, end, radius, names, owner = [], [], [], [], []
    for i in range(m):
        for k, j in enumerate(links):
            start.append(i * (n + 1) + j)
            end.append(i * (n + 1) + j + 1)
            radius.append(r_link)
            names.append(f"leg {i + 1} link {j + 1}")
            owner.append(("leg", i, k))
    for ring, kpt, lab in (("base", 0, "A"), ("platform", n, "B")) if model.plates else ():
        for i in range(m):
            i2 = (i + 1) % m
            start.append(i * (n + 1) + kpt)
            end.append(i2 * (n + 1) + kpt)
            radius.append(r_plate)
            names.append(f"{ring} {lab}{i + 1}-{lab}{i2 + 1}")
            owner.append((ring, i, i2))
    last = len(links) - 1
    pairs = []
    for b1 in range(len(start)):
        for b2 in range(b1 + 1, len(start)):
            o1, o2 = owner[b1], owner[b2]
            if o1[0] == o2[0] and o1[0] != "leg":
                continue  # one rigid plate
            if o1[0] == "leg" and o2[0] == "leg":
                if o1[1] == o2[1] and abs(o1[2] - o2[2]) <= 1:
                    continue  # neighbouring links of one leg meet at a joint
            elif o1[0] == "leg" or o2[0] == "leg":
                leg, ring = (o1, o2) if o1[0] == "leg" else (o2, o1)
                at_coupling = leg[1] in ring[1:]
                if at_coupling and ((ring[0] == "base" and leg[2] == 0)
                                    or (ring[0] == "platform" and leg[2] == last)):
                    continue  # the leg's end link meets its plate at the coupling point
            pairs.append((b1, b2))
    pairs = np.asarray(pairs, dtype=np.int32).reshape(-1, 2)
    pts = sorted(set(start) | set(end))
    prad = [max(r for s, e, r in zip(start, end, radius) if p in (s, e)) for p in pts]
    return CollisionGeometry(np.asarray(start), np.asarray(end), np.asarray(radius),
                             tuple(names), pairs[:, 0], pairs[:, 1], np.asarray(pts),
                             np.asarray(prad), model)


def pose_points(robot, q):
    """World coordinates of every leg's points A_i = p_0, p_1 .. p_n (joint-frame origins)
    at joint values q (..., m, n): Vec3 of arrays (..., m (n + 1)), leg-major."""
    frames = leg_frames_soa(leg_params(robot), S.from_last(q))
    lp_base = S.from_last(robot.base_pos)
    batch = q.shape[:-1]  # (..., m)
    cols = [tuple(jnp.broadcast_to(c, batch) for c in lp_base)]
    cols += [tuple(jnp.broadcast_to(c, batch) for c in p) for _, p in frames]
    pts = tuple(jnp.stack([c[k] for c in cols], -1).reshape(q.shape[:-2] + (-1,))
                for k in range(3))
    R0, r0 = S.mat_from_last(robot.world_rot), S.from_last(robot.world_pos)
    return S.vadd(S.mv(R0, pts), r0)


class CollisionState(NamedTuple):
    """Collision quantities of one design over samples (degrees of violation in m, 0 when
    fine).  ``clearance``: the smallest surface distance between checked bodies and to the
    obstacles over the samples (m; negative when they overlap; +inf if nothing is checked)."""
    self_depth: jax.Array
    installation: jax.Array
    obstacle_depth: jax.Array
    clearance: jax.Array


def _rows(v, idx):
    """Rows idx (static) of a Vec3 of (points, N) arrays."""
    return tuple(jnp.take(c, jnp.asarray(idx), axis=0) for c in v)


def _masked_min(v, mask):
    """Smallest value of v (k, N) over the checked samples (mask (N,)), +inf if none."""
    return jnp.min(jnp.where(mask[None], v, jnp.inf), axis=1, initial=jnp.inf)


def pair_gaps(geom: CollisionGeometry, robot, q):
    """Surface distance (m) of every self-collision pair (geom.pair_a, geom.pair_b) at joint
    values q (N, m, n): (pairs, N); negative where the capsules overlap."""
    pts = tuple(c.T for c in pose_points(robot, q))
    a0, a1 = _rows(pts, geom.start[geom.pair_a]), _rows(pts, geom.end[geom.pair_a])
    b0, b1 = _rows(pts, geom.start[geom.pair_b]), _rows(pts, geom.end[geom.pair_b])
    rsum = jnp.asarray(geom.radius[geom.pair_a] + geom.radius[geom.pair_b], q.dtype)
    return D.segment_segment_distance(a0, a1, b0, b1) - rsum[:, None]


def collision_state(geom: CollisionGeometry, robot, q, mask=None) -> CollisionState:
    """:class:`CollisionState` of one design (unbatched robot) at joint values q (N, m, n)
    (corners or trajectory samples), counting only the samples where ``mask`` (N,) is
    true (default: all).  Non-finite q count as not checked.

    The arrays are laid out bodies (or pairs) first, samples last, and every pair is
    reduced over the samples first (its smallest gap): the reductions then run along
    contiguous memory, and one reduction of the distances feeds every result."""
    model = geom.model
    N = q.shape[0]
    mask = jnp.ones((N,), bool) if mask is None else mask
    mask = mask & jnp.all(jnp.isfinite(q), axis=(-2, -1))
    q = jnp.where(jnp.isfinite(q), q, 0.0)
    pts = tuple(c.T for c in pose_points(robot, q))
    c = model.clearance
    zero = jnp.zeros((), q.dtype)
    clear = jnp.full((), jnp.inf, q.dtype)
    depth = lambda gmin: jnp.sum(jnp.maximum(c - jnp.where(jnp.isfinite(gmin), gmin, c), 0.0))
    self_depth = zero
    if model.self_collision and geom.pair_a.size:
        gmin = _masked_min(pair_gaps(geom, robot, q), mask)
        self_depth = depth(gmin)
        clear = jnp.min(gmin)
    installation = zero
    if model.installation_box is not None or model.installation_cylinder is not None:
        p = _rows(pts, geom.points)
        r = jnp.asarray(geom.point_radius, q.dtype)[:, None] + c
        out = jnp.zeros_like(p[0])
        if model.installation_box is not None:
            lo, hi = model.installation_box
            out = jnp.maximum(out, D.point_box_signed_distance(p, lo, hi) + r)
        if model.installation_cylinder is not None:
            cx, cy, rad, z0, z1 = model.installation_cylinder
            out = jnp.maximum(out, D.point_cylinder_signed_distance(p, (cx, cy), rad, (z0, z1))
                              + r)
        installation = jnp.max(jnp.where(mask[None], out, 0.0), initial=0.0)
    obstacle_depth = zero
    if model.obstacle_boxes or model.obstacle_capsules:
        s0, s1 = _rows(pts, geom.start), _rows(pts, geom.end)
        rb = jnp.asarray(geom.radius, q.dtype)[:, None]
        gaps = []
        for lo, hi in model.obstacle_boxes:
            gaps.append(D.segment_box_signed_distance(s0, s1, lo, hi) - rb)
        for p0, p1, ro in model.obstacle_capsules:
            bc = lambda v: tuple(jnp.full_like(s0[0], x) for x in v)
            gaps.append(D.segment_segment_distance(s0, s1, bc(p0), bc(p1)) - rb - ro)
        gmin = _masked_min(jnp.concatenate(gaps, 0), mask)  # (obstacles * B,)
        obstacle_depth = depth(gmin)
        clear = jnp.minimum(clear, jnp.min(gmin))
    return CollisionState(self_depth, installation, obstacle_depth, clear)
