"""Serial-chain kinematics of the legs of a parallel robot (paper Sec. 2.1): the modified-DH
joint transforms, the joint frames in the base frame and the geometric Jacobian of every leg.

Two layers, as in :mod:`pkmjax.kinematics.closure` (which builds the closed-loop constraints on them):

* ``*_soa`` kernels on structure-of-arrays values (:mod:`pkmjax.math.soa`) whose batch shape ends in
  the leg axis ``m``: the hot paths of the IK, the dynamics and the fitness.
* :func:`leg_forward_kinematics` and :func:`leg_geometric_jacobian` on conventional arrays,
  ``q (..., m, n)``, for users and tests.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from pkmjax.math import soa as S
from pkmjax.model.robot import ParallelRobot


class LegParams(NamedTuple):
    """Per-joint SoA parameters of all legs: each field is a tuple over joints j of arrays (m,).

    ``prismatic[j]`` is None where joint j is revolute in every leg (the robot's static
    structure), else the (m,) mask, 1.0 for prismatic legs: the kernels then leave out the
    prismatic terms of revolute joints at trace time instead of multiplying them by zero
    (:func:`joint_kind_mix`)."""
    ca: tuple
    sa: tuple
    a: tuple
    theta: tuple
    d: tuple
    offset: tuple
    prismatic: tuple
    base_pos: tuple  # Vec3 of (m,)
    base_rot: tuple  # Mat3 of (m,)


def leg_params(robot: ParallelRobot) -> LegParams:
    """The robot's leg parameters as :class:`LegParams` (fields (m,) per joint)."""
    n = robot.n_joints
    cols = lambda arr: tuple(arr[..., j] for j in range(n))
    # the joints that may be prismatic: the static structure's, or with the structure as
    # data (joint_masks) those its static joint types mark "P"
    may_slide = np.array([[t == "P" for t in leg] for leg in robot.joint_types]).any(0)
    pris = jnp.asarray(robot.prismatic, dtype=robot.dh_a.dtype)
    prismatic = tuple(pris[..., j] if may_slide[j] else None for j in range(n))
    return LegParams(
        ca=cols(jnp.cos(robot.dh_alpha)), sa=cols(jnp.sin(robot.dh_alpha)),
        a=cols(robot.dh_a), theta=cols(robot.dh_theta), d=cols(robot.dh_d),
        offset=cols(robot.dh_offset), prismatic=prismatic,
        base_pos=S.from_last(robot.base_pos), base_rot=S.mat_from_last(robot.base_rot))




def joint_kind_mix(s, revolute, prismatic):
    """``(1 - s) revolute + s prismatic`` for the prismatic mask s of a joint
    (``LegParams.prismatic[j]``); just ``revolute`` where s is None (revolute in every leg).
    Either term may be None for zero."""
    if s is None:
        return revolute
    if prismatic is None:
        return (1.0 - s) * revolute
    if revolute is None:
        return s * prismatic
    return (1.0 - s) * revolute + s * prismatic


def _joint_values(lp: LegParams, j: int, qj):
    """cos and sin of the DH angle theta_j and the DH offset d_j of joint j at value qj
    (a revolute joint turns theta, a prismatic one slides d)."""
    s = lp.prismatic[j]
    if s is None:  # revolute in every leg
        th = lp.theta[j] + (qj + lp.offset[j])
        return jnp.cos(th), jnp.sin(th), lp.d[j]
    qv = qj + lp.offset[j]
    th = lp.theta[j] + (1.0 - s) * qv
    return jnp.cos(th), jnp.sin(th), lp.d[j] + s * qv


def joint_transforms_soa(lp: LegParams, q):
    """Relative transforms T_{j-1,j}: list over joints of (R Mat3, p Vec3) in frame j-1.

    q: tuple over joints of arrays (..., m)."""
    out = []
    for j, qj in enumerate(q):
        ct, st, dj = _joint_values(lp, j, qj)
        dj = jnp.broadcast_to(dj, jnp.broadcast_shapes(jnp.shape(dj), jnp.shape(ct)))
        R = S.rotx_rotz(lp.ca[j], lp.sa[j], ct, st)
        p = (lp.a[j] + 0 * dj, -lp.sa[j] * dj, lp.ca[j] * dj)
        out.append((R, p))
    return out


def leg_frames_soa(lp: LegParams, q):
    """Joint frames j = 1..n of every leg in the robot base frame 0: list of (R, p).
    An origin that does not depend on q (joint 1's, where joint 1 is revolute in every leg)
    keeps the parameters' shape (m,) instead of q's batch shape; it broadcasts.

    R_j = R_{j-1} Rx(alpha_j) Rz(theta_j) and p_j = p_{j-1} + R_{j-1} (a_j, -sa_j d_j, ca_j d_j)
    (modified DH, :func:`joint_transforms_soa`), written column by column: the columns of
    R_{j-1} Rx(alpha_j) are (c0, ca c1 + sa c2, -sa c1 + ca c2), then Rz(theta_j) mixes the
    first two, and p_j = p_{j-1} + a_j c0 + d_j (-sa c1 + ca c2).  About 48 elementwise
    operations per joint instead of 74 for the generic 3x3 products: the FK is on every IK
    iteration and every trajectory sample, where XLA's per-operation cost dominates."""
    R, p = lp.base_rot, lp.base_pos
    c0, c1, c2 = S.col(R, 0), S.col(R, 1), S.col(R, 2)
    frames = []
    for j, qj in enumerate(q):
        ct, st, dj = _joint_values(lp, j, qj)
        ca, sa = lp.ca[j], lp.sa[j]
        b1 = tuple(ca * u + sa * v for u, v in zip(c1, c2))
        b2 = tuple(ca * v - sa * u for u, v in zip(c1, c2))
        p = tuple(pk + lp.a[j] * u + dj * w for pk, u, w in zip(p, c0, b2))
        c0, c1, c2 = (tuple(ct * u + st * v for u, v in zip(c0, b1)),
                      tuple(ct * v - st * u for u, v in zip(c0, b1)), b2)
        R = tuple((c0[k], c1[k], c2[k]) for k in range(3))
        frames.append((R, p))
    return frames


def geometric_jacobian_soa(lp: LegParams, frames, point=None):
    """Geometric Jacobian (frame 0) of the leg at ``point`` (default: origin of the last frame).

    Returns (Jv, Jw): tuples over joints of Vec3 columns."""
    pE = frames[-1][1] if point is None else point
    Jv, Jw = [], []
    for j, (R, p) in enumerate(frames):
        z = S.col(R, 2)
        s = lp.prismatic[j]
        lin = S.vcross(z, S.vsub(pE, p))
        Jv.append(tuple(joint_kind_mix(s, lin[k], z[k]) for k in range(3)))
        Jw.append(tuple(joint_kind_mix(s, z[k], None) for k in range(3)))
    return Jv, Jw


# ----------------------------------------------------------------------------- public API

def _q_soa(robot, q):
    q = jnp.asarray(q)
    if q.shape[-2:] != (robot.n_legs, robot.n_joints):
        raise ValueError(f"q must end in shape (m, n) = ({robot.n_legs}, {robot.n_joints}), got {q.shape}")
    return S.from_last(q)


def leg_forward_kinematics(robot: ParallelRobot, q):
    """Joint frames of every leg in the robot base frame 0.

    q (..., m, n) -> (rot (..., m, n, 3, 3), pos (..., m, n, 3))."""
    frames = leg_frames_soa(leg_params(robot), _q_soa(robot, q))
    rot = jnp.stack([S.mat_to_last(R) for R, _ in frames], axis=-3)
    # a frame origin that does not move with q (joint 1's, for a revolute joint 1) has only
    # the leg axis: broadcast it to the batch
    batch = jnp.shape(frames[-1][0][0][0])
    pos = jnp.stack([S.to_last(tuple(jnp.broadcast_to(c, batch) for c in p))
                     for _, p in frames], axis=-2)
    return rot, pos


def leg_geometric_jacobian(robot: ParallelRobot, q):
    """Geometric Jacobian of each leg at its end frame origin, frame 0.

    q (..., m, n) -> (..., m, 6, n) with rows (v; omega)."""
    lp = leg_params(robot)
    frames = leg_frames_soa(lp, _q_soa(robot, q))
    Jv, Jw = geometric_jacobian_soa(lp, frames)
    cols = [jnp.concatenate([S.to_last(v), S.to_last(w)], -1) for v, w in zip(Jv, Jw)]
    return jnp.stack(cols, axis=-1)
