"""Parallel-robot model: leg chains of modified-DH links, base and platform couplings.

A :class:`ParallelRobot` is a pytree.  Its *static* part (joint types per leg, the actuated
joint of every leg) decides the shape of the computation; its *array* part
(DH parameters, coupling frames, limits, inertial parameters) may carry leading batch
axes, so a whole swarm of designs is one pytree that ``jax.vmap`` maps over.

Conventions (Khalil's modified DH, as in the paper, ref. [17]):
  ``T_{j-1,j} = Rx(alpha_j) Tx(a_j) Rz(theta_j) Tz(d_j)``; a revolute joint adds
  ``q_j + offset_j`` to ``theta_j``, a prismatic one to ``d_j``.  Frame 0 of leg i is the
  base coupling frame A_i (given in the robot base frame 0); the leg's end frame E_i is its
  last joint frame.  The platform pose ``x`` (position + XYZ Euler angles, world frame) is the
  pose of the end-effector frame E, which sits in the platform frame P at ``ee_pos, ee_rot``.
  Platform coupling frames B_i are given in P.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pkmjax.backend import precision
from pkmjax.math.rotations import euler_xyz

JOINT_TYPES = ("R", "P")
# what a joint is part of: a revolute joint alone (R), a prismatic joint (P), one of the two
# revolute joints of a universal joint (U) or of the three of a spherical joint (S)
JOINT_KINDS = ("R", "P", "U", "S")
_GROUP_SIZE = {"U": 2, "S": 3}


def _static(**kw):
    return field(metadata=dict(static=True), **kw)


class JointMasks(NamedTuple):
    """The joint structure as data (:attr:`ParallelRobot.joint_masks`): 0/1 float arrays
    (m, n), traced like the DH values, so that one compiled program serves robots of
    different joint types and actuation (:mod:`pkmjax.structures.family`).

    Attributes:
      prismatic: 1 for prismatic joints.
      actuated: 1 for each leg's actuated joint (one per leg).
      universal: 1 for the two revolute joints of a universal joint.
      spherical: 1 for the three revolute joints of a spherical joint.
    """
    prismatic: jax.Array
    actuated: jax.Array
    universal: jax.Array
    spherical: jax.Array


@dataclass(frozen=True)
class LegChain:
    """One serial leg chain: joint types and default modified-DH values (all length n).

    ``kinds`` (a string of n letters, :data:`JOINT_KINDS`) says which revolute joints form
    universal (``UU``) and spherical (``SSS``) joints, e.g. ``"RUUSSS"`` for a 6-RUS leg; the
    mass model puts a joint housing on each joint's body by its kind
    (:func:`pkmjax.model.mass.joint_housings`).  Default: the joint types (every revolute
    joint on its own)."""

    name: str
    joint_types: tuple[str, ...]
    alpha: tuple[float, ...]
    a: tuple[float, ...]
    theta: tuple[float, ...]
    d: tuple[float, ...]
    offset: tuple[float, ...] | None = None
    kinds: str | None = None

    def __post_init__(self):
        n = len(self.joint_types)
        if n == 0:
            raise ValueError(f"leg chain {self.name!r} has no joints")
        bad = [t for t in self.joint_types if t not in JOINT_TYPES]
        if bad:
            raise ValueError(
                f"leg chain {self.name!r}: unknown joint type(s) {bad}; use 'R' (revolute) or "
                "'P' (prismatic); a spherical joint is three 'R' with intersecting axes")
        for nm in ("alpha", "a", "theta", "d") + (("offset",) if self.offset is not None else ()):
            v = getattr(self, nm)
            if len(v) != n:
                raise ValueError(
                    f"leg chain {self.name!r}: DH column {nm!r} has {len(v)} entries but the "
                    f"chain has {n} joints ({''.join(self.joint_types)}); give one value per joint")
        if self.offset is None:
            object.__setattr__(self, "offset", (0.0,) * n)
        if self.kinds is None:
            object.__setattr__(self, "kinds", "".join(self.joint_types))
        _check_kinds(self.name, self.joint_types, self.kinds)

    @property
    def n_joints(self) -> int:
        return len(self.joint_types)

    def dh_table(self) -> np.ndarray:
        """(n, 4) array of alpha, a, theta, d."""
        return np.array([self.alpha, self.a, self.theta, self.d], dtype=float).T

    def replace(self, **kw) -> "LegChain":
        return dataclasses.replace(self, **kw)


def _check_kinds(name, types, kinds):
    """Joint kinds: one letter per joint, P exactly on prismatic joints, U and S in complete
    groups of two and three consecutive revolute joints."""
    if len(kinds) != len(types) or any(k not in JOINT_KINDS for k in kinds):
        raise ValueError(f"leg chain {name!r}: kinds {kinds!r} must have one letter per joint "
                         f"({len(types)}) out of {', '.join(JOINT_KINDS)}")
    if any((k == "P") != (t == "P") for k, t in zip(kinds, types)):
        raise ValueError(f"leg chain {name!r}: kinds {kinds!r} must mark exactly the "
                         f"prismatic joints of {''.join(types)} with P")
    j = 0
    while j < len(kinds):
        size = _GROUP_SIZE.get(kinds[j], 1)
        if kinds[j:j + size] != kinds[j] * size:
            raise ValueError(f"leg chain {name!r}: kinds {kinds!r}: a universal joint is two "
                             "consecutive revolute joints (UU), a spherical one three (SSS)")
        j += size


@jax.tree_util.register_dataclass
@dataclass
class ParallelRobot:
    """A parallel robot with ``m`` legs of ``n`` joints each.  Array shapes (unbatched):

    dh_alpha, dh_a, dh_theta, dh_d, dh_offset: (m, n)
    base_pos (m, 3), base_rot (m, 3, 3): base coupling frames A_i in the robot base frame 0
    plf_pos (m, 3), plf_rot (m, 3, 3): platform coupling frames B_i in the platform frame P
    ee_pos (3,), ee_rot (3, 3): end-effector frame E in P
    world_pos (3,), world_rot (3, 3): robot base frame 0 in the world
    q_min, q_max, qd_max: (m, n) joint limits (rad or m, rad/s or m/s)
    range_max: (m, n) largest range of motion of each revolute joint along a trajectory
        (rad, up to 2 pi: a full turn; stage 6), e.g. what its cables or its encoder allow
    link_mass (m, n), link_com (m, n, 3), link_inertia (m, n, 3, 3): body j of leg i is
        attached to joint frame j (centre of mass and inertia about it, in that frame)
    plf_mass (), plf_com (3,), plf_inertia (3, 3): platform + payload, in P
    gravity (3,): in the world frame
    joint_kinds (static): per leg a string of :data:`JOINT_KINDS` (:class:`LegChain`)
    joint_masks: None (the joint structure is the static ``joint_types``, ``actuated`` and
        ``joint_kinds``), or :class:`JointMasks` (m, n): the structure as traced data.  The
        static ``joint_types`` then mark with "P" the joints that may be prismatic in some
        robot of the program (the kernels leave out the prismatic terms of the others),
        and ``actuated`` is None: read the structure through :attr:`prismatic`,
        :attr:`actuated_mask` and :mod:`pkmjax.model.joint_masks`.
    """

    joint_types: tuple[tuple[str, ...], ...] = _static()
    actuated: tuple[int, ...] = _static()
    dh_alpha: jax.Array = None
    dh_a: jax.Array = None
    dh_theta: jax.Array = None
    dh_d: jax.Array = None
    dh_offset: jax.Array = None
    base_pos: jax.Array = None
    base_rot: jax.Array = None
    plf_pos: jax.Array = None
    plf_rot: jax.Array = None
    ee_pos: jax.Array = None
    ee_rot: jax.Array = None
    world_pos: jax.Array = None
    world_rot: jax.Array = None
    q_min: jax.Array = None
    q_max: jax.Array = None
    qd_max: jax.Array = None
    range_max: jax.Array = None
    link_mass: jax.Array = None
    link_com: jax.Array = None
    link_inertia: jax.Array = None
    plf_mass: jax.Array = None
    plf_com: jax.Array = None
    plf_inertia: jax.Array = None
    gravity: jax.Array = None
    joint_kinds: tuple[str, ...] | None = _static(default=None)
    joint_masks: JointMasks | None = None

    @property
    def n_legs(self) -> int:
        return len(self.joint_types)

    @property
    def n_joints(self) -> int:
        return len(self.joint_types[0])

    @property
    def prismatic(self):
        """(m, n) float mask, 1 for prismatic joints: a numpy constant of the static
        structure, or the traced :attr:`joint_masks`' (a jax array)."""
        if self.joint_masks is not None:
            return self.joint_masks.prismatic
        return np.array([[t == "P" for t in leg] for leg in self.joint_types], dtype=float)

    @property
    def kinds(self) -> tuple[str, ...]:
        """Per leg the joint kinds (:data:`JOINT_KINDS`); the joint types where none are set.
        Static only: with :attr:`joint_masks` use
        :func:`pkmjax.model.joint_masks.joint_kind_masks`."""
        if self.joint_masks is not None:
            raise ValueError("this robot's joint structure is data (joint_masks): use "
                             "pkmjax.model.joint_masks.joint_kind_masks")
        return self.joint_kinds or tuple("".join(t) for t in self.joint_types)

    @property
    def actuated_mask(self):
        """(m, n) float mask of the actuated joints (numpy, or the traced
        :attr:`joint_masks`')."""
        if self.joint_masks is not None:
            return self.joint_masks.actuated
        m = np.zeros((self.n_legs, self.n_joints))
        m[np.arange(self.n_legs), list(self.actuated)] = 1.0
        return m

    def replace(self, **kw) -> "ParallelRobot":
        return dataclasses.replace(self, **kw)


# ----------------------------------------------------------------------------- frames

def frames_from_list(positions, rotations=None):
    """General couplings: user-given positions (m, 3) and optional rotations (m, 3, 3) or
    XYZ Euler angles (m, 3)."""
    pos = jnp.asarray(positions, dtype=float)
    if pos.ndim != 2 or pos.shape[-1] != 3:
        raise ValueError(f"coupling positions must have shape (m, 3), got {pos.shape}")
    if rotations is None:
        rot = jnp.broadcast_to(jnp.eye(3), (pos.shape[0], 3, 3))
    else:
        rot = jnp.asarray(rotations, dtype=float)
        if rot.shape == (pos.shape[0], 3):
            rot = euler_xyz(rot)
        if rot.shape != (pos.shape[0], 3, 3):
            raise ValueError(f"coupling rotations must be (m, 3, 3) or Euler (m, 3), got {rot.shape}")
    return pos, rot


# ----------------------------------------------------------------------------- assembly

def _check_limits(qmin, qmax, qdm, rng, m, n):
    """Joint limits: broadcastable to (m, n), finite, q_min < q_max, qd_max > 0, range_max in
    (0, 2 pi] (skipped for traced values, e.g. inside a vmapped design mapping)."""
    vals = {"q_min": qmin, "q_max": qmax, "qd_max": qdm, "range_max": rng}
    if any(isinstance(v, jax.core.Tracer) for v in vals.values()):
        return
    arr = {}
    # 2 pi rounded to the input's precision (float32's is above float64's 2 pi) still counts
    dtypes = [np.asarray(v).dtype for v in vals.values()]
    rtol = max([1e-12] + [4 * float(np.finfo(d).eps) for d in dtypes if d.kind == "f"])
    for k, v in vals.items():
        try:
            arr[k] = np.broadcast_to(np.asarray(v, dtype=float), (m, n))
        except ValueError:
            raise ValueError(f"{k} must be a scalar or broadcast to (m, n) = ({m}, {n}) "
                             f"(legs, joints), got shape {np.shape(v)}") from None
        bad = ~np.isfinite(arr[k])
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise ValueError(f"{k} must be finite, got {arr[k][i, j]} at leg {i}, joint {j}; "
                             "revolute joints without limits use -pi / pi")
    inv = arr["q_min"] >= arr["q_max"]
    if inv.any():
        i, j = np.argwhere(inv)[0]
        raise ValueError(f"joint limits are inverted or empty at leg {i}, joint {j}: q_min "
                         f"{arr['q_min'][i, j]} >= q_max {arr['q_max'][i, j]}; swap them")
    if (arr["qd_max"] <= 0).any():
        i, j = np.argwhere(arr["qd_max"] <= 0)[0]
        raise ValueError(f"qd_max must be positive, got {arr['qd_max'][i, j]} at leg {i}, joint {j}")
    bad = (arr["range_max"] <= 0) | (arr["range_max"] > 2 * np.pi * (1 + rtol))
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise ValueError(f"range_max must be in (0, 2 pi] rad, got {arr['range_max'][i, j]} at "
                         f"leg {i}, joint {j}")


def make_robot(
    legs,
    base,
    platform,
    *,
    actuated=0,
    ee_pos=(0.0, 0.0, 0.0),
    ee_rot=None,
    world_pos=(0.0, 0.0, 0.0),
    world_rot=None,
    q_min=None,
    q_max=None,
    qd_max=None,
    range_max=None,
    gravity=(0.0, 0.0, -9.81),
    dtype=None,
):
    """Assemble a :class:`ParallelRobot`.

    Args:
      legs: one :class:`LegChain` (used for every leg) or a list of m chains with equal joint
        counts (joint types may differ).
      base: (pos (m, 3), rot (m, 3, 3)) base coupling frames, e.g. from :func:`base_circular`.
      platform: (pos (m, 3), rot (m, 3, 3)) platform coupling frames in P.
      actuated: joint index actuated in every leg, or one index per leg.
      q_min, q_max, qd_max: (m, n) limits; defaults: revolute +-pi, prismatic [-1, 10] m, 10.
      range_max: (m, n) largest range of motion of the revolute joints along a trajectory
        (rad, in (0, 2 pi]); default 2 pi (no limit).
    Inertial parameters are zero; set them with :func:`pkmjax.model.mass.with_mass_model` or
    :func:`with_inertia`.
    """
    if not any(isinstance(b, jax.core.Tracer) for b in (*base, *platform)):
        precision.apply_default()  # an entry point (not inside a traced design mapping)
    base_pos, base_rot = (jnp.asarray(b) for b in base)
    plf_pos, plf_rot = (jnp.asarray(b) for b in platform)
    m = base_pos.shape[0]
    if isinstance(legs, LegChain):
        legs = [legs] * m
    legs = list(legs)
    if len(legs) != m:
        raise ValueError(f"{len(legs)} leg chains given but the base has {m} coupling frames")
    if plf_pos.shape[0] != m:
        raise ValueError(f"the platform has {plf_pos.shape[0]} coupling frames, the base {m}")
    n = legs[0].n_joints
    if any(l.n_joints != n for l in legs):
        raise ValueError("all legs must have the same number of joints "
                         f"(got {[l.n_joints for l in legs]}); pad a shorter chain is not supported")
    act = (actuated,) * m if np.isscalar(actuated) else tuple(int(a) for a in actuated)
    if len(act) != m:
        raise ValueError(f"actuated needs one joint index per leg ({m}), got {len(act)}")
    for i, a in enumerate(act):
        if not 0 <= a < n:
            raise ValueError(f"actuated joint index {a} of leg {i} is out of range 0..{n - 1}")
    f = lambda key: jnp.asarray(np.array([getattr(l, key) for l in legs], dtype=float))
    types = tuple(tuple(l.joint_types) for l in legs)
    pris = np.array([[t == "P" for t in leg] for leg in types], dtype=float)
    qmin = jnp.asarray(q_min) if q_min is not None else jnp.asarray(np.where(pris > 0, -1.0, -np.pi))
    qmax = jnp.asarray(q_max) if q_max is not None else jnp.asarray(np.where(pris > 0, 10.0, np.pi))
    qdm = jnp.asarray(qd_max) if qd_max is not None else jnp.full((m, n), 10.0)
    rng = jnp.asarray(range_max) if range_max is not None else jnp.full((m, n), 2 * np.pi)
    _check_limits(qmin, qmax, qdm, rng, m, n)
    robot = ParallelRobot(
        joint_types=types, actuated=act,
        dh_alpha=f("alpha"), dh_a=f("a"), dh_theta=f("theta"), dh_d=f("d"), dh_offset=f("offset"),
        base_pos=base_pos, base_rot=base_rot, plf_pos=plf_pos, plf_rot=plf_rot,
        ee_pos=jnp.asarray(ee_pos, dtype=float),
        ee_rot=jnp.eye(3) if ee_rot is None else jnp.asarray(ee_rot, dtype=float),
        world_pos=jnp.asarray(world_pos, dtype=float),
        world_rot=jnp.eye(3) if world_rot is None else jnp.asarray(world_rot, dtype=float),
        q_min=jnp.broadcast_to(qmin, (m, n)), q_max=jnp.broadcast_to(qmax, (m, n)),
        qd_max=jnp.broadcast_to(qdm, (m, n)), range_max=jnp.broadcast_to(rng, (m, n)),
        link_mass=jnp.zeros((m, n)), link_com=jnp.zeros((m, n, 3)),
        link_inertia=jnp.zeros((m, n, 3, 3)),
        plf_mass=jnp.zeros(()), plf_com=jnp.zeros(3), plf_inertia=jnp.zeros((3, 3)),
        gravity=jnp.asarray(gravity, dtype=float),
        joint_kinds=tuple(l.kinds for l in legs),
    )
    if dtype is not None:
        robot = astype(robot, dtype)
    return robot


def with_inertia(robot: ParallelRobot, link_mass, link_com, link_inertia,
                 plf_mass, plf_com, plf_inertia) -> ParallelRobot:
    """Explicit inertial parameters: per link (m, n), (m, n, 3), (m, n, 3, 3) in the joint
    frame (inertia about the centre of mass); platform incl. payload in P."""
    m, n = robot.n_legs, robot.n_joints
    shp = {"link_mass": (m, n), "link_com": (m, n, 3), "link_inertia": (m, n, 3, 3),
           "plf_mass": (), "plf_com": (3,), "plf_inertia": (3, 3)}
    vals = dict(link_mass=link_mass, link_com=link_com, link_inertia=link_inertia,
                plf_mass=plf_mass, plf_com=plf_com, plf_inertia=plf_inertia)
    out = {}
    for k, v in vals.items():
        v = jnp.asarray(v, dtype=robot.dh_a.dtype)
        if v.shape[-len(shp[k]):] != shp[k] if shp[k] else False:
            raise ValueError(f"{k} must end in shape {shp[k]}, got {v.shape}")
        out[k] = v
    return robot.replace(**out)


def astype(robot: ParallelRobot, dtype) -> ParallelRobot:
    """Cast every floating array of the robot to ``dtype`` (e.g. float32 on accelerators)."""
    return jax.tree_util.tree_map(lambda v: jnp.asarray(v, dtype=dtype), robot)


def stack_robots(robots) -> ParallelRobot:
    """Stack designs of the same structure into one batched pytree (leading design axis)."""
    return jax.tree_util.tree_map(lambda *v: jnp.stack(v), *robots)


def index_robot(robot: ParallelRobot, i) -> ParallelRobot:
    return jax.tree_util.tree_map(lambda v: v[i], robot)
