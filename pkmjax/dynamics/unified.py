"""Unified inverse dynamics of the parallel robot (paper Sec. 2.2-2.5, eq. 9-21).

Subsystems (Do Thanh et al., ref. [19]): every leg chain cut open at its coupling joint, and
the platform.  Leg dynamics come from the recursive Newton-Euler algorithm (RNEA,
:mod:`pkmjax.dynamics.rnea`, re-exported here), which also yields the wrench transmitted
through every joint (eq. 14); the platform's from Newton-Euler in its minimal coordinates x.  The implicit projection (eq. 12-13)

    tau_x = sum_i J~_i^-T tau_i + tau_P,        J^-T tau_a = tau_x

needs no assembled mass matrix: J~_i^-T tau_i = -Phi_x,i^T (Phi_q,i^-T tau_i) is one
transposed solve per leg with the LU factors the kinematics already has.  The cut wrench at
the coupling point (eq. 16), w_B,i = J_i^-T (tau_i - tau_m,i), reuses the same solve because
the leg's geometric Jacobian is J_i = diag(1, A^-1) Phi_q,i with A = T(Phi_r)^-1 R_B^T.

All vectors are in the robot base frame 0.  Wrench convention: ``w_B`` is the wrench the
platform exerts ON leg i at its coupling point; the joint wrench of joint j is the force /
moment (about the joint origin) that body j-1 exerts on body j.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pkmjax.dynamics.rnea import (
    LegInertia,
    gravity_base,
    leg_inertia,
    leg_rnea,
    rnea_soa,
)
from pkmjax.kinematics import closure as K
from pkmjax.kinematics.legs import LegParams, leg_params
from pkmjax.math import linalg, singular
from pkmjax.math import soa as S
from pkmjax.model.robot import ParallelRobot


def platform_wrench_soa(robot: ParallelRobot, x, xd, xdd, g_world):
    """The wrench (F, M_E) the platform + payload needs for its motion (Newton-Euler):
    F = m (a_c - g), M_E = N_c + l x F about the end-effector point E, world frame; with the
    Euler-rate matrix T (omega = T xd_r).  x, xd, xdd: 6-tuples of arrays (...) (position m,
    XYZ Euler angles rad); g_world: gravity (3,) m/s^2.  Returns (F, M_E, T): Vec3s (N,
    N m) and the 3 x 3 nested tuple."""
    xr, xdr, xddr = x[3:], xd[3:], xdd[3:]
    RE = S.euler_xyz_to_rot(xr)
    ee_rot = S.mat_from_last(robot.ee_rot)
    RP = S.mm(RE, S.mT(ee_rot))
    rPE = S.mv(RP, S.from_last(robot.ee_pos))
    l = S.vsub(S.mv(RP, S.from_last(robot.plf_com)), rPE)  # E -> com
    T = S.euler_xyz_rate_matrix(xr)
    ca, sa = jnp.cos(xr[0]), jnp.sin(xr[0])
    cb, sb = jnp.cos(xr[1]), jnp.sin(xr[1])
    da, db = xdr[0], xdr[1]
    z = jnp.zeros_like(ca)
    Td = ((z, z, cb * db), (z, -sa * da, -ca * cb * da + sa * sb * db),
          (z, ca * da, -sa * cb * da - ca * sb * db))
    w = S.mv(T, xdr)
    dw = S.vadd(S.mv(T, xddr), S.mv(Td, xdr))
    a_c = S.vadd(xdd[:3], S.vadd(S.vcross(dw, l), S.vcross(w, S.vcross(w, l))))
    g = S.from_last(g_world)
    m = robot.plf_mass
    F = S.vscale(m, S.vsub(a_c, g))
    I_w = S.mm(RP, S.mm(S.mat_from_last(robot.plf_inertia), S.mT(RP)))
    Nc = S.vadd(S.mv(I_w, dw), S.vcross(w, S.mv(I_w, w)))
    M_E = S.vadd(Nc, S.vcross(l, F))
    return F, M_E, T


def platform_generalised_force_soa(robot: ParallelRobot, x, xd, xdd, g_world):
    """tau_P = M_P xdd + c_P + g_P of platform + payload in the coordinates x (eq. 9).

    Newton-Euler of the rigid body E/P (:func:`platform_wrench_soa`), mapped by virtual
    work: delta r = delta x_t + delta theta x l, delta theta = T(x_r) delta x_r  =>
    tau_P = [F; T^T (N_c + l x F)] (world frame).  Returns a 6-tuple of arrays (...)."""
    F, M_E, T = platform_wrench_soa(robot, x, xd, xdd, g_world)
    return F + S.mtv(T, M_E)


class DynamicsResult(NamedTuple):
    """Inverse dynamics at a batch of samples (...).  Frame 0 except tau_x (x coordinates).

    tau_a (..., m): actuator force/torque of each leg's actuated joint (eq. 13)
    tau_x (..., 6): generalised force in x (eq. 12)
    tau_legs (..., m, n): joint forces of the free leg chains (eq. 14)
    w_B (..., m, 6): coupling wrench (force, moment) of the platform on each leg (eq. 16)
    joint_force, joint_moment (..., m, n, 3): total cut wrench of every joint (eq. 18)
    power (...): DC-link power tau_a^T qd_a (eq. 19)
    drive_power (..., m): tau_a * qd_a per drive
    """
    tau_a: jax.Array
    tau_x: jax.Array
    tau_legs: jax.Array
    w_B: jax.Array
    joint_force: jax.Array
    joint_moment: jax.Array
    power: jax.Array
    drive_power: jax.Array


class DynamicsSoA(NamedTuple):
    """SoA core results, batch (..., m) per leg or (...) per sample."""
    tau_a: tuple  # unused container for symmetry
    tau_x: tuple
    tau_legs: tuple
    w_B: tuple
    joint_force: list
    joint_moment: list
    drive_power: jax.Array
    power: jax.Array
    cond_J: jax.Array | None
    det_sign_J: jax.Array  # sign of det(J^-1), +-1 (a change along a path: a singularity)


class LegDynamics(NamedTuple):
    """Per-leg terms of the inverse dynamics, SoA, batch (..., m): what needs no other leg."""
    tau: tuple  # joint forces of the free chain (eq. 14), over joints
    forces: list  # free-chain joint wrenches (see :func:`rnea_soa`)
    moments: list
    y_tau: tuple  # Phi_q^-T tau
    y_act: tuple  # Phi_q^-T e_a
    legs_x: tuple  # J~^-T tau = -Phi_x^T y_tau, the leg's share of tau_x (6)
    jrow: tuple  # the leg's row of J^-1 (eq. 6), -Phi_x^T y_act (6)


def leg_dynamics_soa(lp, li, ev: K.ConstraintEval, fac, qd, qdd, g0, e_act) -> LegDynamics:
    """RNEA of the free chain and its projection onto x (eq. 12, 14), one transposed solve per
    leg with the LU factors ``fac`` of Phi_q.  e_act: tuple over joints of 0/1 arrays (m,)
    selecting the actuated joint; g0: gravity Vec3 in frame 0."""
    tau, forces, moments = rnea_soa(lp, li, ev.frames, qd, qdd, g0)
    # J~_i^-T tau_i = -Phi_x^T y,  y = Phi_q^-T tau_i
    y_tau = linalg.lu_solve_transpose(fac, tau)
    y_act = linalg.lu_solve_transpose(fac, e_act)
    legs_x = tuple(-sum(y_tau[i] * ev.phi_x[i][k] for i in range(6)) for k in range(6))
    jrow = tuple(-sum(y_act[i] * ev.phi_x[i][k] for i in range(6)) for k in range(6))
    return LegDynamics(tau, forces, moments, y_tau, y_act, legs_x, jrow)


def actuator_forces_soa(legs_x, jrow, tau_P):
    """The coupling of the legs (eq. 12-13): tau_x = sum_i J~_i^-T tau_i + tau_P, and
    J^-T tau_a = tau_x.  legs_x, jrow: 6-tuples of (..., m) (leg axis last, m = 6);
    tau_P: 6-tuple of (...).  Returns (tau_a tuple over legs of (...), tau_x, J^-1 as an
    m x 6 nested tuple of (...), the sign of det(J^-1) (...), +-1)."""
    m = legs_x[0].shape[-1]
    tau_x = tuple(jnp.sum(legs_x[k], axis=-1) + tau_P[k] for k in range(6))
    # J^-1: row i = actuated row of leg i (eq. 6); solve (J^-1)^T tau_a = tau_x (eq. 13)
    Jinv = tuple(tuple(jrow[k][..., i] for k in range(6)) for i in range(m))
    fac = linalg.lu_factor(Jinv)
    tau_a = linalg.lu_solve_transpose(fac, tau_x)
    return tau_a, tau_x, Jinv, linalg.lu_det_sign(fac)


def cut_wrenches_soa(ev: K.ConstraintEval, leg: LegDynamics, tau_a):
    """Coupling wrench w_B (eq. 16) and the total cut wrench of every joint (eq. 17-18), given
    each leg's actuator force tau_a (..., m).  Returns (f_B, m_B, joint forces, joint moments),
    Vec3s / lists over joints of Vec3 (..., m)."""
    # y = Phi_q^-T (tau_i - tau_a e_a);  w_B = (y_t, A^T y_r), A = T(Phi_r)^-1 R_B^T = ev.rot_map
    y_B = tuple(yt - tau_a * ya for yt, ya in zip(leg.y_tau, leg.y_act))
    fB = y_B[:3]
    mB = S.mtv(ev.rot_map, y_B[3:6])
    jf, jm = joint_cut_wrenches_soa(ev.frames, leg.forces, leg.moments, fB, mB)
    return fB, mB, jf, jm


def joint_cut_wrenches_soa(frames, forces, moments, fB, mB):
    """The total cut wrench of every joint (eq. 17-18): the free chain's joint wrench minus
    the coupling wrench (fB, mB) of the platform on the leg at its end point, transported
    to the joint origin.  frames: the leg's joint frames (R, p); forces, moments: the free
    chain's joint wrenches (:func:`rnea_soa`), lists over joints of Vec3 (..., m); fB, mB:
    Vec3 (..., m).  Returns (joint forces, joint moments), lists over joints of Vec3."""
    pE = frames[-1][1]
    jf, jm = [], []
    for (R, pj), f, mo in zip(frames, forces, moments):
        jf.append(S.vsub(f, fB))
        jm.append(S.vsub(mo, S.vadd(mB, S.vcross(S.vsub(pE, pj), fB))))
    return jf, jm


def actuated_mask_soa(robot: ParallelRobot, dtype):
    """Tuple over joints of 0/1 arrays (m,) selecting each leg's actuated joint."""
    return tuple(jnp.asarray(robot.actuated_mask[:, j], dtype=dtype) for j in range(robot.n_joints))


class DynamicsModel(NamedTuple):
    """The constants of the inverse dynamics in the kernels' structure-of-arrays form (the
    role of Pinocchio's ``Model``), built once per robot by :func:`dynamics_model`.

    Attributes:
      robot: the :class:`~pkmjax.model.robot.ParallelRobot` (gravity, platform inertia, actuation).
      legs: its legs' MDH parameters, :class:`~pkmjax.kinematics.closure.LegParams` (batch (m,)).
      platform: its couplings, :class:`~pkmjax.kinematics.closure.PlatformParams`.
      inertia: its links' mass, centre of mass and inertia, :class:`LegInertia` (batch (m,)).
    """
    robot: ParallelRobot
    legs: LegParams
    platform: K.PlatformParams
    inertia: LegInertia


def dynamics_model(robot: ParallelRobot) -> DynamicsModel:
    """The :class:`DynamicsModel` of ``robot``."""
    return DynamicsModel(robot, leg_params(robot), K.platform_params(robot), leg_inertia(robot))


class MotionSoA(NamedTuple):
    """Joint and platform motion at a batch of samples, structure of arrays.

    Attributes:
      q, qd, qdd: joint positions [rad or m], velocities and accelerations: tuples over the n
        joints of arrays (..., m).
      x, xd, xdd: platform pose (position [m], XYZ Euler angles [rad]), its time derivatives:
        tuples of 6 arrays (...).
    """
    q: tuple
    qd: tuple
    qdd: tuple
    x: tuple
    xd: tuple
    xdd: tuple

    @classmethod
    def from_arrays(cls, q, qd, qdd, x, xd, xdd) -> "MotionSoA":
        """From arrays q, qd, qdd (..., m, n) and x, xd, xdd (..., 6)."""
        return cls(*(S.from_last(jnp.asarray(v)) for v in (q, qd, qdd, x, xd, xdd)))

    @classmethod
    def on_path(cls, q, qd, qdd, path) -> "MotionSoA":
        """From joint motion q, qd, qdd (SoA tuples over the joints of (T, m)) along a pose
        path: anything with arrays x, xd, xdd (T, 6), e.g. a fitness Task or a PosePath."""
        return cls(q, qd, qdd, *(S.from_last(jnp.asarray(v)) for v in (path.x, path.xd, path.xdd)))


class ConstraintFactors(NamedTuple):
    """What the kinematics computed at the motion's samples and the dynamics reuses (the role
    of Pinocchio's ``Data`` here): the constraint evaluation at (q, x) and the LU factors of
    Phi_q (see :func:`pkmjax.math.linalg.lu_factor`)."""
    ev: K.ConstraintEval
    factors: tuple


def constraint_factors(model: DynamicsModel, motion: MotionSoA) -> ConstraintFactors:
    """Evaluate the kinematic constraints (eq. 1-4) at the motion's (q, x) and factor Phi_q."""
    ev = K.evaluate_constraints_soa(model.legs, model.platform, motion.q, motion.x)
    return ConstraintFactors(ev, linalg.lu_factor(ev.phi_q))


def inverse_dynamics_soa(model: DynamicsModel, motion: MotionSoA,
                         kin: ConstraintFactors | None = None, with_cond=False):
    """Core of :func:`inverse_dynamics` on structure-of-arrays values (eq. 9-18, 19-20).

    Composes :func:`leg_dynamics_soa` (per leg), :func:`actuator_forces_soa` (the coupling)
    and :func:`cut_wrenches_soa` (per leg).

    Args:
      model: the robot's :class:`DynamicsModel`.
      motion: the samples, :class:`MotionSoA` (batch (...)).
      kin: the constraint evaluation and LU factors of Phi_q at the samples if the caller has
        them (the trajectory IK does); computed here otherwise.
      with_cond: also compute the condition number of J^-1 (stage 9).

    Returns:
      (:class:`DynamicsSoA`, J^-1 as an m x 6 nested tuple of arrays (...)).
    """
    robot, q, qd, qdd = model.robot, motion.q, motion.qd, motion.qdd
    ev, fac = kin if kin is not None else constraint_factors(model, motion)
    e_act = actuated_mask_soa(robot, q[0].dtype)
    leg = leg_dynamics_soa(model.legs, model.inertia, ev, fac, qd, qdd, gravity_base(robot),
                           e_act)
    tau_P = platform_generalised_force_soa(robot, motion.x, motion.xd, motion.xdd, robot.gravity)
    tau_a_list, tau_x, Jinv, det_sign = actuator_forces_soa(leg.legs_x, leg.jrow, tau_P)
    tau_a = jnp.stack(tau_a_list, axis=-1)  # (..., m)
    fB, mB, jf, jm = cut_wrenches_soa(ev, leg, tau_a)
    qd_a = sum(e * v for e, v in zip(e_act, qd))
    drive_power = tau_a * qd_a
    power = jnp.sum(drive_power, axis=-1)
    cond = None
    if with_cond:
        cond = singular.condition_number_soa(Jinv)
    return DynamicsSoA(tau_a_list, tau_x, leg.tau, fB + mB, jf, jm, drive_power, power, cond,
                       det_sign), Jinv


# ----------------------------------------------------------------------------- public API

def condition_number(A):
    """2-norm condition number of square matrices A (..., k, k), e.g. J^-1 (..., m, 6) of a
    trajectory (stage 9), by one-sided Jacobi (:func:`pkmjax.math.singular.condition_number_soa`:
    no LAPACK call, so programs that evaluate it may run on several devices or threads at
    once; singular matrices give 1e300, not inf)."""
    return singular.condition_number_soa(S.mat_from_last(jnp.asarray(A)))


def inverse_dynamics(robot: ParallelRobot, q, qd, qdd, x, xd, xdd) -> DynamicsResult:
    """Implicit inverse dynamics (eq. 9-18) at samples: q, qd, qdd (..., m, n); x, xd, xdd
    (..., 6).  See :class:`DynamicsResult`."""
    d, _ = inverse_dynamics_soa(dynamics_model(robot), MotionSoA.from_arrays(q, qd, qdd, x, xd, xdd))
    stack = lambda vs: jnp.stack([S.to_last(v) for v in vs], axis=-2)
    return DynamicsResult(
        tau_a=jnp.stack(d.tau_a, -1), tau_x=S.to_last(d.tau_x), tau_legs=S.to_last(d.tau_legs),
        w_B=S.to_last(d.w_B), joint_force=stack(d.joint_force), joint_moment=stack(d.joint_moment),
        power=d.power, drive_power=d.drive_power)


def explicit_dynamics(robot: ParallelRobot, q, qd, x, xd):
    """Explicit terms in platform coordinates (eq. 11-12) at one sample: q, qd (m, n), x, xd (6,)
    -> (M (6, 6), c (6,), g (6,)) with tau_x = M xdd + c + g.

    Built from the leg mass matrices (RNEA columns) and J~^-1; for analysis (conditioning,
    eigenfrequencies), not for the hot path."""
    q, qd, x, xd = (jnp.asarray(v) for v in (q, qd, x, xd))
    m, n = robot.n_legs, robot.n_joints
    Jt = K.full_inverse_jacobian(robot, q, x)  # (m, n, 6)
    Jdot_xd = K.inverse_jacobian_dot_xd(robot, q, x, xd)  # (m, n)
    eye = jnp.eye(n, dtype=q.dtype)
    zero = jnp.zeros_like(q)

    def leg_tau(qd_, qdd_, grav):
        return leg_rnea(robot, q, qd_, qdd_, gravity=grav)[0]

    # M_i e_k: RNEA without velocity and gravity, unit acceleration of joint k in every leg
    Mcols = jax.vmap(lambda e: leg_tau(zero, jnp.broadcast_to(e, (m, n)), False))(eye)  # (n, m, n)
    M_legs = jnp.transpose(Mcols, (1, 2, 0))  # (m, n, n)
    c_legs = leg_tau(qd, zero, False)
    g_legs = leg_tau(zero, zero, True)
    plat = lambda xdd_, xd_, grav: S.to_last(platform_generalised_force_soa(
        robot, S.from_last(x), S.from_last(xd_), S.from_last(xdd_),
        robot.gravity if grav else jnp.zeros(3, q.dtype)))
    z6 = jnp.zeros(6, q.dtype)
    M_P = jax.jacfwd(lambda a: plat(a, z6, False))(z6)
    c_P = plat(z6, xd, False)
    g_P = plat(z6, z6, True)
    M = jnp.einsum("mja,mjk,mkb->ab", Jt, M_legs, Jt) + M_P
    c = jnp.einsum("mja,mjk,mk->a", Jt, M_legs, Jdot_xd) + jnp.einsum("mja,mj->a", Jt, c_legs) + c_P
    g = jnp.einsum("mja,mj->a", Jt, g_legs) + g_P
    return M, c, g


def actuator_inertia(robot: ParallelRobot, q, x):
    """The inertia the actuated joints feel at one pose: M_a (m, m) (kg, kg m^2 or kg m for
    mixed joints) with tau_a = M_a qdd_a at rest without gravity, i.e. J^-T M_x J (eq. 6, 11)
    for J^-1 the actuated rows of the inverse Jacobian; its columns are the inverse dynamics
    (eq. 9-18) of unit actuated accelerations.  q (m, n) closed at x (6,); needs m = 6.  For
    analysis and controller gains, not for the hot path."""
    q, x = jnp.asarray(q), jnp.asarray(x)
    rest = robot.replace(gravity=jnp.zeros_like(robot.gravity))
    xdd = jnp.linalg.solve(K.inverse_jacobian(rest, q, x), jnp.eye(robot.n_legs, dtype=q.dtype))
    zero = jnp.zeros_like(x)

    def column(xdd_k):
        qdd = K.joint_accelerations(rest, q, x, zero, xdd_k)
        return inverse_dynamics(rest, q, jnp.zeros_like(q), qdd, x, zero, xdd_k).tau_a

    return jax.vmap(column, in_axes=1, out_axes=1)(xdd)


def grid_energy(power, dt):
    """E_grid = integral of max(P, 0) dt (eq. 20-21), trapezoidal rule over the last axis."""
    p = jnp.maximum(power, 0.0)
    return dt * (jnp.sum(p, -1) - 0.5 * (p[..., 0] + p[..., -1]))


def drive_energy(drive_power, dt):
    """Energy without the common DC link: sum over drives of their positive power,
    drive_power (..., T, m) -> (...)."""
    p = jnp.maximum(drive_power, 0.0)
    e = dt * (jnp.sum(p, -2) - 0.5 * (p[..., 0, :] + p[..., -1, :]))
    return jnp.sum(e, -1)


def link_stress(joint_force, joint_moment, A0, W):
    """sigma = |f|/A0 + |m|/W of the cut wrench at the proximal end of every link (eq. 29),
    (..., m, n, 3) -> (..., m, n).  The norms are smoothed at zero to keep gradients finite."""
    fn = jnp.sqrt(jnp.sum(joint_force**2, -1) + 1e-30)
    mn = jnp.sqrt(jnp.sum(joint_moment**2, -1) + 1e-30)
    return fn / A0 + mn / W
