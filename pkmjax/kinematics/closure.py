"""Full kinematic constraints of a parallel robot and their Jacobians (paper Sec. 2.1, eq. 2-7).

The legs' serial-chain kinematics (frames, geometric Jacobians) live in
:mod:`pkmjax.kinematics.legs`; their names are re-exported here.  Two layers:

* ``*_soa`` kernels work on structure-of-arrays values (tuples of arrays, see
  :mod:`pkmjax.math.soa`) whose batch shape ends in the leg axis ``m``.  They are what the IK,
  the dynamics and the fitness call on their hot paths.
* Public functions take conventional arrays (components in the last axes), for users and
  tests.  Shapes: ``q (..., m, n)``, ``x (..., 6)`` (position + XYZ Euler angles of the
  end-effector frame in the world), ``Phi (..., m, 6)``.

Constraints per leg i (eq. 2-4), expressed in the robot base frame 0:
  Phi_t,i = r_E_i(q_i) - r_B_i(x)                     (translation, eq. 2)
  Phi_r,i = phi_XYZ(R_B_i(x)^T R_E_i(q_i))             (rotation, eq. 3)
Analytic gradients (derived from omega = T(phi) phi_dot for XYZ Euler angles):
  dPhi_t/dq = J_v (linear rows of the leg's geometric Jacobian at E_i)
  dPhi_r/dq = T(Phi_r)^-1 R_B^T J_w
  dPhi_t/dx = [-R0^T,  R0^T [r_B - r_E(x)]x T(x_r)]
  dPhi_r/dx = [0,  -T(Phi_r)^-1 R_B^T R0^T T(x_r)]
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from pkmjax.kinematics.legs import (
    _q_soa,
    geometric_jacobian_soa,
    joint_kind_mix,
    leg_forward_kinematics,
    leg_frames_soa,
    leg_params,
)
from pkmjax.math import linalg
from pkmjax.math import soa as S
from pkmjax.math.rotations import euler_xyz_angles
from pkmjax.model.joint_masks import actuated_values
from pkmjax.model.robot import ParallelRobot


class PlatformParams(NamedTuple):
    plf_pos: tuple  # Vec3 (m,): B_i in P
    plf_rot: tuple  # Mat3 (m,)
    ee_pos: tuple  # Vec3 scalar
    ee_rot: tuple  # Mat3 scalar
    world_pos: tuple
    world_rot: tuple


def platform_params(robot: ParallelRobot) -> PlatformParams:
    return PlatformParams(
        plf_pos=S.from_last(robot.plf_pos), plf_rot=S.mat_from_last(robot.plf_rot),
        ee_pos=S.from_last(robot.ee_pos), ee_rot=S.mat_from_last(robot.ee_rot),
        world_pos=S.from_last(robot.world_pos), world_rot=S.mat_from_last(robot.world_rot))


# ----------------------------------------------------------------------------- platform

class PlatformPose(NamedTuple):
    """Platform quantities of one pose, SoA, in frame 0 unless noted.  Shapes (..., m)."""
    rB: tuple  # coupling point positions r_B_i
    RB: tuple  # coupling frame rotations R_B_i
    T: tuple  # Euler rate matrix T(x_r) (world frame)
    R0T_rBE: tuple  # R0^T (r_B - r_E(x)) in frame 0 (lever arm of the coupling point)


def platform_pose_soa(pp: PlatformParams, x, x_aligned: bool = False):
    """x: tuple of six arrays (...,) -> :class:`PlatformPose` broadcast against the leg axis.
    ``x_aligned``: x's arrays already have the legs' batch shape (see
    :func:`pkmjax.math.soa.against_legs`)."""
    xt = S.against_legs(x[:3], x_aligned)
    xr = S.against_legs(x[3:], x_aligned)
    RE = S.euler_xyz_to_rot(xr)
    RP = S.mm(RE, S.mT(pp.ee_rot))
    rP = S.vsub(xt, S.mv(RP, pp.ee_pos))
    R0T = S.mT(pp.world_rot)
    rB_w = S.vadd(rP, S.mv(RP, pp.plf_pos))
    RB_w = S.mm(RP, pp.plf_rot)
    rB = S.mv(R0T, S.vsub(rB_w, pp.world_pos))
    RB = S.mm(R0T, RB_w)
    T = S.euler_xyz_rate_matrix(xr)
    lever = S.mv(R0T, S.vsub(rB_w, xt))
    return PlatformPose(rB, RB, T, lever)


# ----------------------------------------------------------------------------- constraints

class ConstraintEval(NamedTuple):
    """Everything one evaluation of the constraints at (q, x) yields, SoA, batch (..., m)."""
    phi: tuple  # 6 arrays: (Phi_t, Phi_r)
    phi_q: tuple  # 6 x n nested tuple
    phi_x: tuple  # 6 x 6 nested tuple
    frames: list  # joint frames (R, p) in frame 0
    rot_map: tuple  # 3 x 3: T(Phi_r)^-1 R_B^T, maps frame-0 angular velocities to Phi_r rates


def constraint_residual_soa(lp, pp, q, x, plat: PlatformPose | None = None):
    """Phi (eq. 4) for every leg: tuple of 6 arrays (..., m).  ``plat``: the platform pose of x
    if already computed (it depends on x only)."""
    frames = leg_frames_soa(lp, q)
    plat = platform_pose_soa(pp, x) if plat is None else plat
    RE, pE = frames[-1]
    phit = S.vsub(pE, plat.rB)
    phir = S.rot_to_euler_xyz(S.mtm(plat.RB, RE))
    return phit + phir


def evaluate_constraints_soa(lp, pp, q, x, plat: PlatformPose | None = None) -> ConstraintEval:
    """Phi, dPhi/dq (block of one leg) and dPhi/dx at (q, x); analytic, see module doc.
    ``plat``: the platform pose of x if already computed."""
    frames = leg_frames_soa(lp, q)
    plat = platform_pose_soa(pp, x) if plat is None else plat
    RE, pE = frames[-1]
    phit = S.vsub(pE, plat.rB)
    phir = S.rot_to_euler_xyz(S.mtm(plat.RB, RE))
    Jv, Jw = geometric_jacobian_soa(lp, frames)
    Tinv = S.euler_xyz_rate_matrix_inv(phir)
    A = S.mm(Tinv, S.mT(plat.RB))  # T(phi)^-1 R_B^T (frame 0)
    n = len(q)
    rows_q = [tuple(Jv[j][k] for j in range(n)) for k in range(3)]
    Jw_rot = [S.mv(A, Jw[j]) for j in range(n)]
    rows_q += [tuple(Jw_rot[j][k] for j in range(n)) for k in range(3)]
    # dPhi/dx
    R0T = S.mT(pp.world_rot)
    z = jnp.zeros_like(phit[0])
    neg_R0T = tuple(tuple(-R0T[i][k] + z for k in range(3)) for i in range(3))
    lev_T = S.mm(S.skew(plat.R0T_rBE), S.mm(R0T, plat.T))  # [R0^T l]x R0^T T
    rot_x = S.mm(A, S.mm(R0T, plat.T))
    rows_x = [neg_R0T[i] + tuple(lev_T[i][k] + z for k in range(3)) for i in range(3)]
    rows_x += [(z, z, z) + tuple(-rot_x[i][k] + z for k in range(3)) for i in range(3)]
    return ConstraintEval(phit + phir, tuple(rows_q), tuple(rows_x), frames, A)


def constraint_second_derivative_soa(lp, pp, q, qd, x, xd, ev: ConstraintEval | None = None,
                                     plat: PlatformPose | None = None, x_aligned: bool = False):
    """h = d^2/ds^2 Phi(q + s qd, x + s xd) at s = 0, i.e. (dPhi_q/dt) qd + (dPhi_x/dt) xd.

    Gives the term J~^-1-dot xd of eq. (7) as -Phi_q^-1 h (see
    :func:`joint_accelerations_soa`).  Analytic, from one forward recursion over the joint
    frames with zero joint and pose accelerations (the velocity-product terms of the leg and
    the platform):

      leg:  w_j = w_{j-1} + qd_j z_j (R),  dw_j = dw_{j-1} + qd_j w_{j-1} x z_j (R),
            a_j = a_{j-1} + dw_{j-1} x r_j + w_{j-1} x (w_{j-1} x r_j) + 2 qd_j w_{j-1} x z_j (P)
            with r_j = p_j - p_{j-1};  the end point E is the last frame's origin;
      platform (frame 0): w_B = R0^T T(x_r) xd_r,  dw_B = R0^T Tdot xd_r,
            a_B = dw_B x l + w_B x (w_B x l),  l = R0^T (r_B - r_E(x));
      h_t = a_E - a_B;
      h_r = T(Phi_r)^-1 (R_B^T (dw_E - dw_B - w_B x w_E) - Tdot(Phi_r) phidot_r),
            phidot_r = T(Phi_r)^-1 R_B^T (w_E - w_B)   (from d/dt R_B^T R_E, eq. 3).

    ``ev``: an evaluation of the constraints at (q, x) to reuse (frames and Phi_r); ``plat``:
    the platform pose of x; ``x_aligned`` as in :func:`platform_pose_soa`.  About 3x cheaper
    than forward-over-forward autodiff of the residual, which the tests compare it with."""
    if plat is None:
        plat = platform_pose_soa(pp, x, x_aligned)
    if ev is None:
        ev = evaluate_constraints_soa(lp, pp, q, x, plat)
    zero = jnp.zeros_like(ev.phi[0])
    w = dw = a = (zero, zero, zero)
    p_prev = lp.base_pos
    for j, (R, p) in enumerate(ev.frames):
        z = S.col(R, 2)
        s = lp.prismatic[j]
        r = S.vsub(p, p_prev)
        wz = S.vcross(w, z)
        wr = S.vcross(w, r)
        a = tuple(a[k] + c1 + c2 if s is None else a[k] + c1 + c2 + 2.0 * s * qd[j] * c3
                  for k, (c1, c2, c3) in enumerate(zip(S.vcross(dw, r), S.vcross(w, wr), wz)))
        dw = tuple(dw[k] + joint_kind_mix(s, qd[j] * wz[k], None) for k in range(3))
        w = tuple(w[k] + joint_kind_mix(s, qd[j] * z[k], None) for k in range(3))
        p_prev = p
    # platform: w = T(x_r) xd_r in the world frame, rotated into frame 0
    xr = S.against_legs(x[3:], x_aligned)
    xdr = S.against_legs(xd[3:], x_aligned)
    R0 = pp.world_rot
    w_B = S.mtv(R0, S.mv(plat.T, xdr))
    dw_B = S.mtv(R0, S.mv(_euler_rate_matrix_dot(xr, xdr), xdr))
    lev = plat.R0T_rBE
    a_B = S.vadd(S.vcross(dw_B, lev), S.vcross(w_B, S.vcross(w_B, lev)))
    h_t = S.vsub(a, a_B)
    phi_r = ev.phi[3:]
    Tinv = S.euler_xyz_rate_matrix_inv(phi_r)
    phid = S.mv(Tinv, S.mtv(plat.RB, S.vsub(w, w_B)))
    wdot_rel = S.mtv(plat.RB, S.vsub(S.vsub(dw, dw_B), S.vcross(w_B, w)))
    h_r = S.mv(Tinv, S.vsub(wdot_rel, S.mv(_euler_rate_matrix_dot(phi_r, phid), phid)))
    return h_t + h_r


def _euler_rate_matrix_dot(phi, phid):
    """d/dt T(phi) for XYZ Euler angles (:func:`pkmjax.math.soa.euler_xyz_rate_matrix`)."""
    ca, sa = jnp.cos(phi[0]), jnp.sin(phi[0])
    cb, sb = jnp.cos(phi[1]), jnp.sin(phi[1])
    da, db = phid[0], phid[1]
    z = jnp.zeros_like(ca * da)
    return ((z, z, cb * db),
            (z, -sa * da, -ca * cb * da + sa * sb * db),
            (z, ca * da, -sa * cb * da - ca * sb * db))


class PoseRates(NamedTuple):
    """Frame-0 rates of a pose velocity (depend on x and xd only), SoA (..., 1) or (..., m):
    ``lin`` = R0^T xd_t, ``ang`` = R0^T T(x_r) xd_r (the platform's angular velocity)."""
    lin: tuple
    ang: tuple


def pose_rates_soa(pp: PlatformParams, plat: PlatformPose, xd) -> PoseRates:
    """:class:`PoseRates` of the pose velocity (or acceleration) xd: 6-tuple of (...,)."""
    R0 = pp.world_rot
    lin = S.mtv(R0, S.against_legs(xd[:3]))
    ang = S.mtv(R0, S.mv(plat.T, S.against_legs(xd[3:])))
    return PoseRates(lin, ang)


def constraint_rate_soa(ev: ConstraintEval, plat: PlatformPose, rates: PoseRates):
    """dPhi/dx xd from precomputed pose rates, without forming dPhi/dx (module doc):
    (-R0^T xd_t + l x w, -T(Phi_r)^-1 R_B^T w) with w = ``rates.ang``, l = R0^T (r_B - r_E)."""
    lw = S.vcross(plat.R0T_rBE, rates.ang)
    rot = S.mv(ev.rot_map, rates.ang)
    return tuple(b - a for a, b in zip(rates.lin, lw)) + tuple(-r for r in rot)


def joint_velocities_soa(factors, phi_x, xd, x_aligned: bool = False):
    """qd = J~^-1 xd = -Phi_q^-1 Phi_x xd (eq. 5), per leg (``x_aligned``: see
    :func:`platform_pose_soa`)."""
    rhs = linalg.matvec(phi_x, S.against_legs(xd, x_aligned))
    return tuple(-v for v in linalg.lu_solve(factors, rhs))


def joint_accelerations_soa(factors, phi_x, xdd, h, x_aligned: bool = False):
    """qdd = J~^-1 xdd + J~^-1-dot xd = -Phi_q^-1 (Phi_x xdd + h) (eq. 7), per leg
    (``x_aligned``: see :func:`platform_pose_soa`)."""
    rhs = linalg.matvec(phi_x, S.against_legs(xdd, x_aligned))
    rhs = tuple(r + hh for r, hh in zip(rhs, h))
    return tuple(-v for v in linalg.lu_solve(factors, rhs))


def inverse_jacobian_rows_soa(factors, phi_x):
    """J~_i^-1 = -Phi_q,i^-1 Phi_x,i for one leg (n x 6 nested tuple)."""
    n = len(factors[0])
    cols = []
    for k in range(6):
        c = linalg.lu_solve(factors, tuple(phi_x[i][k] for i in range(6)))
        cols.append(tuple(-v for v in c))
    return tuple(tuple(cols[k][j] for k in range(6)) for j in range(n))


def actuated_inverse_jacobian_soa(factors, phi_x, e_act):
    """Row of J^-1 (eq. 6) belonging to each leg's actuated joint: -(Phi_q^-T e_a)^T Phi_x.

    e_act: tuple over joints of (m,) 0/1 masks selecting the actuated joint."""
    w = linalg.lu_solve_transpose(factors, e_act)
    return tuple(-sum(w[i] * phi_x[i][k] for i in range(6)) for k in range(6))


# ----------------------------------------------------------------------------- public API

def _x_soa(x):
    x = jnp.asarray(x)
    if x.shape[-1] != 6:
        raise ValueError(f"platform pose x must end in 6 (position + XYZ Euler), got {x.shape}")
    return S.from_last(x)


def constraints(robot: ParallelRobot, q, x):
    """Phi(q, x) (eq. 2-4): q (..., m, n), x (..., 6) -> (..., m, 6)."""
    phi = constraint_residual_soa(leg_params(robot), platform_params(robot), _q_soa(robot, q),
                                  _x_soa(x))
    return S.to_last(phi)


def constraint_jacobians(robot: ParallelRobot, q, x):
    """(dPhi/dq per leg (..., m, 6, n), dPhi/dx (..., m, 6, 6)).  dPhi/dq of the whole robot is
    block diagonal with these blocks."""
    ev = evaluate_constraints_soa(leg_params(robot), platform_params(robot), _q_soa(robot, q),
                                  _x_soa(x))
    return S.mat_to_last(ev.phi_q), S.mat_to_last(ev.phi_x)


def full_inverse_jacobian(robot: ParallelRobot, q, x):
    """J~^-1 = -(dPhi/dq)^-1 dPhi/dx (eq. 5): (..., m, n, 6); rows stacked per leg."""
    ev = evaluate_constraints_soa(leg_params(robot), platform_params(robot), _q_soa(robot, q),
                                  _x_soa(x))
    return S.mat_to_last(inverse_jacobian_rows_soa(linalg.lu_factor(ev.phi_q), ev.phi_x))


def inverse_jacobian(robot: ParallelRobot, q, x):
    """Analytic inverse Jacobian J^-1 = P_a J~^-1 (eq. 6): (..., m, 6), qd_a = J^-1 xd."""
    Jt = full_inverse_jacobian(robot, q, x)
    return actuated_values(robot, Jt, joint_axis=-2)  # any batch shape (...)


def joint_velocities(robot: ParallelRobot, q, x, xd):
    """qd = J~^-1 xd: (..., m, n)."""
    return jnp.einsum("...mjk,...k->...mj", full_inverse_jacobian(robot, q, x), jnp.asarray(xd))


def joint_accelerations(robot: ParallelRobot, q, x, xd, xdd):
    """qdd = J~^-1 xdd + (d/dt J~^-1) xd (eq. 7), exact: (..., m, n)."""
    lp, pp = leg_params(robot), platform_params(robot)
    qs, xs = _q_soa(robot, q), _x_soa(x)
    ev = evaluate_constraints_soa(lp, pp, qs, xs)
    fac = linalg.lu_factor(ev.phi_q)
    qd = joint_velocities_soa(fac, ev.phi_x, _x_soa(xd))
    h = constraint_second_derivative_soa(lp, pp, qs, qd, xs, _x_soa(xd), ev)
    return S.to_last(joint_accelerations_soa(fac, ev.phi_x, _x_soa(xdd), h))


def inverse_jacobian_dot_xd(robot: ParallelRobot, q, x, xd):
    """(d/dt J~^-1) xd along (qd = J~^-1 xd, xd): (..., m, n); the second term of eq. (7)."""
    return joint_accelerations(robot, q, x, xd, jnp.zeros_like(jnp.asarray(xd)))


def platform_pose(robot: ParallelRobot, q, leg: int = 0):
    """The platform pose x (..., 6) (end-effector frame E in the world: position m, XYZ
    Euler angles rad) that leg ``leg``'s joint values q (..., m, n) place: its end frame is
    the coupling frame B_leg (forward kinematics of one leg; at a closed configuration every
    leg gives the same pose)."""
    rot, pos = leg_forward_kinematics(robot, q)
    R_B, p_B = rot[..., leg, -1, :, :], pos[..., leg, -1, :]
    R_P = R_B @ jnp.swapaxes(robot.plf_rot[..., leg, :, :], -1, -2)
    p_P = p_B - jnp.einsum("...ij,...j->...i", R_P, robot.plf_pos[..., leg, :])
    R0, p0 = robot.world_rot, robot.world_pos
    R_E = R0 @ R_P @ robot.ee_rot
    p_E = p0 + jnp.einsum("...ij,...j->...i", R0, p_P
                          + jnp.einsum("...ij,...j->...i", R_P, robot.ee_pos))
    return jnp.concatenate([p_E, euler_xyz_angles(R_E)], -1)
