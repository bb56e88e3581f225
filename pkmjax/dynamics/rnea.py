"""Inverse dynamics of the free leg chains (paper Sec. 2.2, eq. 14): the recursive
Newton-Euler algorithm (RNEA) of every leg, cut open at its coupling joint, with the wrench
transmitted through every joint.  :mod:`pkmjax.dynamics.unified` projects these onto the platform
coordinates; this module's names are re-exported there.

All vectors are in the robot base frame 0; the joint wrench of joint j is the force / moment
(about the joint origin) that body j-1 exerts on body j.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from pkmjax.kinematics import legs as LK
from pkmjax.math import soa as S
from pkmjax.model.robot import ParallelRobot


class LegInertia(NamedTuple):
    mass: tuple  # over joints: (m,)
    com: tuple  # over joints: Vec3 (m,) in the joint frame
    inertia: tuple  # over joints: Mat3 (m,) about the com, joint frame


def leg_inertia(robot: ParallelRobot) -> LegInertia:
    n = robot.n_joints
    return LegInertia(
        mass=tuple(robot.link_mass[..., j] for j in range(n)),
        com=tuple(S.from_last(robot.link_com[..., j, :]) for j in range(n)),
        inertia=tuple(S.mat_from_last(robot.link_inertia[..., j, :, :]) for j in range(n)))


class LegMotion(NamedTuple):
    """Per-joint kinematic quantities of the forward pass (frame 0), lists over joints."""
    omega: list
    alpha: list
    acc: list  # origin acceleration, gravity included as base acceleration -g
    com: list  # centre of mass positions
    com_acc: list


def rnea_soa(lp: LK.LegParams, li: LegInertia, frames, qd, qdd, g0):
    """Recursive Newton-Euler for all legs (batch (..., m)).

    frames: joint frames (R, p) in frame 0; qd, qdd: tuples over joints; g0: gravity Vec3 in
    frame 0 (pass zeros to drop gravity).  Returns (tau tuple over joints, forces, moments)
    where forces[j], moments[j] are the wrench body j-1 exerts on body j, moment about the
    origin of joint frame j, for the free chain (no coupling wrench).
    """
    n = len(frames)
    like = frames[0][0][0][0]  # a rotation entry: it has q's batch shape (origins may not)
    z = jnp.zeros_like(like)
    w = (z, z, z)
    dw = (z, z, z)
    acc = tuple(-gi + z for gi in g0)
    p_prev = lp.base_pos
    F, N, C = [], [], []
    for j in range(n):
        R, p = frames[j]
        zj = S.col(R, 2)
        s = lp.prismatic[j]
        r = S.vsub(p, p_prev)
        # origin acceleration: moves with body j-1, plus the prismatic slide
        acc = S.vadd(acc, S.vadd(S.vcross(dw, r), S.vcross(w, S.vcross(w, r))))
        wz = S.vcross(w, zj)
        if s is not None:  # a prismatic joint in some leg (LK.LegParams)
            acc = tuple(acc[k] + s * (qdd[j] * zj[k] + 2 * qd[j] * wz[k]) for k in range(3))
        mix = lambda v: LK.joint_kind_mix(s, v, None)
        dw = tuple(dw[k] + mix(qdd[j] * zj[k] + qd[j] * wz[k]) for k in range(3))
        w = tuple(w[k] + mix(qd[j] * zj[k]) for k in range(3))
        c = S.mv(R, li.com[j])
        ac = S.vadd(acc, S.vadd(S.vcross(dw, c), S.vcross(w, S.vcross(w, c))))
        m = li.mass[j]
        I0 = S.mm(R, S.mm(li.inertia[j], S.mT(R)))
        F.append(S.vscale(m, ac))
        N.append(S.vadd(S.mv(I0, dw), S.vcross(w, S.mv(I0, w))))
        C.append(c)
        p_prev = p
    forces, moments = [None] * n, [None] * n
    f_next, n_next, p_next = (z, z, z), (z, z, z), frames[-1][1]
    tau = [None] * n
    for j in reversed(range(n)):
        R, p = frames[j]
        f = S.vadd(F[j], f_next)
        mom = S.vadd(S.vadd(N[j], S.vcross(C[j], F[j])),
                     S.vadd(n_next, S.vcross(S.vsub(p_next, p), f_next)))
        forces[j], moments[j] = f, mom
        zj = S.col(R, 2)
        s = lp.prismatic[j]
        tau[j] = LK.joint_kind_mix(s, S.vdot(zj, mom), None if s is None else S.vdot(zj, f))
        f_next, n_next, p_next = f, mom, p
    return tuple(tau), forces, moments


def gravity_base(robot: ParallelRobot):
    """Gravity as a Vec3 in the robot base frame 0."""
    return S.mtv(S.mat_from_last(robot.world_rot), S.from_last(robot.gravity))


# ----------------------------------------------------------------------------- public API

def leg_rnea(robot: ParallelRobot, q, qd, qdd, gravity=True):
    """RNEA of the free leg chains: q, qd, qdd (..., m, n) -> (tau (..., m, n),
    joint_force (..., m, n, 3), joint_moment (..., m, n, 3)), frame 0, moments about the
    joint origins."""
    lp = LK.leg_params(robot)
    qs, qds, qdds = (S.from_last(jnp.asarray(v)) for v in (q, qd, qdd))
    frames = LK.leg_frames_soa(lp, qs)
    g0 = gravity_base(robot)
    if not gravity:
        g0 = tuple(0 * c for c in g0)
    tau, f, mo = rnea_soa(lp, leg_inertia(robot), frames, qds, qdds, g0)
    stack = lambda vs: jnp.stack([S.to_last(v) for v in vs], axis=-2)
    return S.to_last(tau), stack(f), stack(mo)
