"""Inverse dynamics of robots with fewer than six platform DoF (classes 2T1R, 3T0R, 3T1R,
3T2R).

The paper's projection (eq. 12-13) written on the class's k coordinates x_c
(:mod:`pkmjax.kinematics.mobility`): every leg's free-chain joint forces tau_i (RNEA, eq. 14)
and the platform's generalised force tau_P (eq. 9, on all six x) do virtual work along the
motions the structure admits, where qd_i = J~^-1_i xd_c and xd = T xd_c (T: the class's
columns of the identity, plus the free coordinates' rates F xd_c for 3T2R), so

    tau_c = sum_i (J~^-1_i)^T tau_i + T^T tau_P,        (J^-1)^T tau_a = tau_c

with J^-1 (k x k) the actuated rows of J~^-1 (eq. 6): one actuated joint per leg and as many
legs as DoF.  For k = 6 this is :func:`pkmjax.dynamics.unified.inverse_dynamics`'s tau_a.

Coupling (cut) wrenches (eq. 16-18).  The wrench w_i (6,) of the platform on leg i at its
coupling point B_i satisfies the leg's joint equations J_i^T w_i = tau_i - e_a tau_a,i
(n_i < 6 equations, J_i the leg's geometric Jacobian at B_i) and, with the other legs', the
platform's Newton-Euler equations sum_i A_i w_i = -(F, M_E) (A_i: the wrench at B_i moved
to the end-effector point E; :func:`pkmjax.dynamics.unified.platform_wrench_soa`).  The
joint equations fix w_i's part in range(J_i); the rest, the leg's constraint wrench
z_i = P_i w_i (P_i = 1 - J_i (J_i^T J_i)^-1 J_i^T), is carried by the structure.  Where the
legs' constraint wrenches are independent (a Delta's or Tsai's 3-UPU's three couples) the
platform equations fix them; most lower-mobility structures are overconstrained (a planar
robot's nine out-of-plane components for three equations), and then rigid-body statics
leave a family of solutions: this module returns the one of least sum_i |w_i|^2 (forces
in N, moments in N m about B_i), z_i = P_i A_i^T lambda with G lambda = r,
G = sum_i A_i P_i A_i^T (6 x 6, rank 6 - k).  That is the distribution of equally
compliant constraint directions, an approximation of the elastic one, which depends on the
links' and joints' stiffness; ``equilibrium`` reports the platform equations' residual
(round-off where the structure has its class's mobility).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pkmjax.dynamics.rnea import gravity_base, leg_inertia, rnea_soa
from pkmjax.dynamics.unified import (
    actuated_mask_soa,
    joint_cut_wrenches_soa,
    platform_wrench_soa,
)
from pkmjax.kinematics import legs as LK
from pkmjax.kinematics import mobility as MB
from pkmjax.math import linalg
from pkmjax.math import soa as S
from pkmjax.model.joint_masks import actuated_values
from pkmjax.model.robot import ParallelRobot

__all__ = ["ReducedDynamics", "inverse_dynamics", "static_actuator_forces", "actuator_inertia"]


class ReducedDynamics(NamedTuple):
    """Inverse dynamics of a lower-mobility robot at a batch of samples (...).

    tau_a (..., m): actuator force / torque of each leg's actuated joint (N or N m)
    tau_c (..., k): generalised force on the class's coordinates (eq. 12 reduced)
    tau_legs (..., m, n): joint forces of the free leg chains (eq. 14)
    power (...): DC-link power tau_a^T qd_a (eq. 19), W
    drive_power (..., m): tau_a * qd_a per drive, W
    w_B (..., m, 6): coupling wrench (force N, moment N m about the coupling point) of the
      platform on each leg, frame 0 (eq. 16; the least-norm one of an overconstrained
      structure, see the module's text)
    joint_force, joint_moment (..., m, n, 3): total cut wrench of every joint, frame 0,
      moment about the joint origin (eq. 17-18)
    equilibrium (...): largest component of the platform's Newton-Euler residual with these
      wrenches (N or N m)
    """
    tau_a: jax.Array
    tau_c: jax.Array
    tau_legs: jax.Array
    power: jax.Array
    drive_power: jax.Array
    w_B: jax.Array
    joint_force: jax.Array
    joint_moment: jax.Array
    equilibrium: jax.Array


def inverse_dynamics(robot: ParallelRobot, q, qd, qdd, x, xd, xdd,
                     cls: str | MB.MobilityClass) -> ReducedDynamics:
    """Actuator forces and cut wrenches along a motion of a lower-mobility robot (eq. 9-19
    on x_c).

    Args:
      robot: a robot of the class (:func:`pkmjax.kinematics.mobility.check_robot`), with as
        many legs as the class has DoF and one actuated joint per leg.
      q, qd, qdd: (..., m, n) joint positions, velocities, accelerations (rad or m, /s, /s^2)
        of a closed, admissible motion (e.g. from
        :func:`~pkmjax.kinematics.mobility.joint_velocities` and ``joint_accelerations``).
      x, xd, xdd: (..., 6) platform pose (m, XYZ Euler angles rad) and its derivatives; the
        entries outside the class's coordinates are the held values or, free, the structure's
        (``pose_ik(...).x``); their rates are not read
        (:func:`~pkmjax.kinematics.mobility.platform_rates` gives them).
      cls: the mobility class.

    Returns:
      :class:`ReducedDynamics`.

    Raises:
      ValueError: if the robot does not fit the class or has another number of legs than DoF.
    """
    c = MB.check_robot(robot, cls)
    if robot.n_legs != c.dof:
        raise ValueError(f"the actuator forces need one actuated leg per DoF: {c.name} has "
                         f"{c.dof} DoF, the robot {robot.n_legs} legs")
    q, qd, qdd, x, xd, xdd = (jnp.asarray(v) for v in (q, qd, qdd, x, xd, xdd))
    # the held coordinates do not move; the free ones move as the structure makes them
    xd, xdd = MB.platform_rates(robot, q, x, xd, xdd, c)
    Jt, F = MB.inverse_jacobians(robot, q, x, c)  # (..., m, n, k), (..., f, k)
    lp = LK.leg_params(robot)
    frames = LK.leg_frames_soa(lp, S.from_last(q))
    tau, forces, moments = rnea_soa(lp, leg_inertia(robot), frames, S.from_last(qd),
                                    S.from_last(qdd), gravity_base(robot))
    tau_legs = S.to_last(tau)
    xs, xds, xdds = S.from_last(x), S.from_last(xd), S.from_last(xdd)
    F_P, M_P, T = platform_wrench_soa(robot, xs, xds, xdds, robot.gravity)
    tau_P = S.to_last(F_P + S.mtv(T, M_P))  # eq. 9 on all six x
    tau_c = jnp.einsum("...mjk,...mj->...k", Jt, tau_legs) + tau_P[..., list(c.coordinates)]
    if c.free:  # virtual work of the free coordinates: xd_f = F xd_c
        tau_c = tau_c + jnp.einsum("...fk,...f->...k", F, tau_P[..., list(c.free)])
    Jinv = MB.actuated_rows(robot, Jt)  # (..., m, k)
    # (J^-1)^T tau_a = tau_c by the unrolled LU: no LAPACK call, whose kernels block in
    # programs sharded over several CPU devices
    tau_a = S.to_last(linalg.lu_solve_transpose(linalg.lu_factor(S.mat_from_last(Jinv)),
                                                S.from_last(tau_c)))
    qd_a = actuated_values(robot, qd)
    drive_power = tau_a * qd_a
    fB, mB, jf, jm, eq = _cut_wrenches(robot, lp, frames, tau, forces, moments, tau_a,
                                       xs[:3], (F_P, M_P))
    stack = lambda vs: jnp.stack([S.to_last(v) for v in vs], axis=-2)
    return ReducedDynamics(tau_a, tau_c, tau_legs, jnp.sum(drive_power, -1), drive_power,
                           S.to_last(fB + mB), stack(jf), stack(jm), eq)


def _apply_A(r, w):
    """A w: the wrench w = (f, m) (6-tuple) at a point r away from E moved to E:
    (f, m + r x f)."""
    return w[:3] + S.vadd(w[3:], S.vcross(r, w[:3]))


def _apply_At(r, t):
    """A^T t: the twist t = (v, omega) at E seen at the point E + r: (v + omega x r, omega)."""
    return S.vadd(t[:3], S.vcross(t[3:], r)) + t[3:]


def _cut_wrenches(robot, lp, frames, tau, forces, moments, tau_a, pE_world, wrench):
    """The coupling wrenches of the least norm (module text) and the joints' cut wrenches.
    frames, tau, forces, moments: the legs' (batch (..., m)); tau_a (..., m); pE_world:
    the point E (Vec3 (...), world); wrench: the platform's (F, M_E) (world).  Returns
    (fB, mB Vec3 (..., m), joint forces and moments (lists over joints), the residual (...))."""
    n = len(frames)
    dtype = tau_a.dtype
    Jv, Jw = LK.geometric_jacobian_soa(lp, frames)
    cols = [tuple(Jv[j]) + tuple(Jw[j]) for j in range(n)]  # J_i's columns, at B_i
    L = linalg.cholesky_factor(tuple(tuple(sum(cols[i][r] * cols[j][r] for r in range(6))
                                           for j in range(n)) for i in range(n)))
    e_act = actuated_mask_soa(robot, dtype)
    y = linalg.cholesky_solve_factored(L, tuple(tau[j] - e_act[j] * tau_a for j in range(n)))
    w_p = tuple(sum(cols[j][r] * y[j] for j in range(n)) for r in range(6))  # in range(J_i)
    # P_i = 1 - J_i H^-1 J_i^T, symmetric: the projector onto the leg's constraint wrenches
    K = [linalg.cholesky_solve_factored(L, tuple(cols[j][r] for j in range(n)))
         for r in range(6)]
    P = [[None] * 6 for _ in range(6)]
    for r in range(6):
        for s in range(r, 6):
            v = -sum(cols[j][r] * K[s][j] for j in range(n))
            P[r][s] = P[s][r] = v + 1.0 if r == s else v
    # the legs' points and the platform's equations in frame 0 (x and gravity are world's)
    R0 = S.mat_from_last(robot.world_rot)
    to0 = lambda v: S.mtv(R0, v)
    pE = tuple(c[..., None] for c in to0(S.vsub(pE_world, S.from_last(robot.world_pos))))
    rB = S.vsub(frames[-1][1], pE)
    b = tuple(-c[..., None] for c in to0(wrench[0]) + to0(wrench[1]))  # sum_i A_i w_i = b
    legsum = lambda v: tuple(jnp.sum(c, -1) for c in v)
    rhs = tuple(bi[..., 0] - si for bi, si in zip(b, legsum(_apply_A(rB, w_p))))
    # G = sum_i A_i P_i A_i^T = sum_i A_i (A_i P_i)^T (P_i symmetric)
    AP = [_apply_A(rB, tuple(P[r][k] for r in range(6))) for k in range(6)]  # columns of A P
    G = [legsum(_apply_A(rB, tuple(AP[k][r] for k in range(6)))) for r in range(6)]
    # G has rank 6 - k and rhs lies in its range: the Cholesky factor of G + shift 1 and
    # two refinement steps give its solution (the null space's part does not reach z); the
    # shift's floor, from the legs' lever arms, keeps legs without constraint wrenches (six
    # joints: G = 0) finite
    eps = max(1e-10, 64 * float(jnp.finfo(dtype).eps))
    arms = jnp.sum(1.0 + sum(c * c for c in rB), -1)
    shift = eps * (sum(G[r][r] for r in range(6)) + arms)
    Lg = linalg.cholesky_factor(tuple(tuple(G[r][s] + (shift if r == s else 0.0)
                                            for s in range(6)) for r in range(6)))
    lam = linalg.cholesky_solve_factored(Lg, rhs)
    for _ in range(2):
        res = tuple(rhs[r] - sum(G[r][s] * lam[s] for s in range(6)) for r in range(6))
        lam = tuple(a + d for a, d in zip(lam, linalg.cholesky_solve_factored(Lg, res)))
    t = _apply_At(rB, tuple(c[..., None] for c in lam))
    w = tuple(w_p[r] + sum(P[r][s] * t[s] for s in range(6)) for r in range(6))
    eq = jnp.max(jnp.abs(jnp.stack([si - bi[..., 0] for si, bi in
                                    zip(legsum(_apply_A(rB, w)), b)], -1)), -1)
    fB, mB = w[:3], w[3:]
    jf, jm = joint_cut_wrenches_soa(frames, forces, moments, fB, mB)
    return fB, mB, jf, jm, eq


def static_actuator_forces(robot: ParallelRobot, q, x, cls: str | MB.MobilityClass):
    """The actuator forces that hold the robot at rest against gravity: (..., m).
    :func:`inverse_dynamics` with zero velocities and accelerations."""
    z6 = jnp.zeros_like(jnp.asarray(x))
    zq = jnp.zeros_like(jnp.asarray(q))
    return inverse_dynamics(robot, q, zq, zq, x, z6, z6, cls).tau_a


def actuator_inertia(robot: ParallelRobot, q, x, cls: str | MB.MobilityClass):
    """The inertia the actuated joints feel at one pose: M_a (m, m) with tau_a = M_a qdd_a at
    rest without gravity (the class's J^-T M_c J^-1); its columns are the inverse dynamics of
    unit actuated accelerations, xdd_c = J e_k.  q (m, n) closed at x (6,); for controller
    gains and analysis, not for the hot path (the lower-mobility counterpart of
    :func:`pkmjax.dynamics.unified.actuator_inertia`)."""
    c = MB.check_robot(robot, cls)
    q, x = jnp.asarray(q), jnp.asarray(x)
    rest = robot.replace(gravity=jnp.zeros_like(robot.gravity))
    Jinv = MB.actuated_inverse_jacobian(rest, q, x, c)  # (m, k): qd_a = J^-1 xd_c
    cols = jnp.linalg.solve(Jinv, jnp.eye(robot.n_legs, dtype=q.dtype))  # (k, m)
    coords = jnp.asarray(c.coordinates)
    zero = jnp.zeros_like(x)

    def column(xdd_c):
        xdd = zero.at[coords].set(xdd_c)
        _, qdd, _, xdd = MB.class_motion(rest, q, x, zero, xdd, c)
        return inverse_dynamics(rest, q, jnp.zeros_like(q), qdd, x, zero, xdd, c).tau_a

    return jax.vmap(column, in_axes=1, out_axes=1)(cols)
