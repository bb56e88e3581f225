"""Mobility classes and the differential kinematics of robots with fewer than six platform DoF.

A robot of class 2T1R, 3T0R, 3T1R or 3T2R moves its platform in k < 6 coordinates x_c of x
(position + XYZ Euler angles).  The other coordinates are either held where the structure
keeps them (a Delta's orientation) or, for 3T2R, free: the rotation about the tool axis
(x[5], the last XYZ Euler angle: R e_z does not depend on it) is whatever the structure
gives, an output of the kinematics.  Legs may have fewer than six joints, so a leg's
constraint Jacobian Phi_q,i (6 x n) is not square.  Along an admissible motion the full
constraints still hold (Phi = 0 on all six rows), so

    Phi_q,i qd_i = -Phi_x,i[:, c] xd_c - Phi_x,i[:, f] xd_f      (c: class, f: free)

is consistent, and its least-squares solution is the exact motion: per leg for the held
classes (J~^-1_i = -(Phi_q,i^T Phi_q,i)^-1 Phi_q,i^T Phi_x,i[:, c], n x k; with n = k = 6
eq. 5's -Phi_q^-1 Phi_x), and for 3T2R with the free rate xd_f shared by all legs, found by
eliminating every leg's joints (a Schur complement of one unknown).  This is the same
system as the reference's reciprocal-Euler formulation (leading leg without a_z, followers
against it) written in the free coordinate: the solution is the same motion.  The residual of
the least-squares problem is what the legs cannot follow: zero for every class direction
where the structure has the class's mobility, the velocity-level mobility measure
(:func:`mobility_residual`, :func:`mobility_check`).

The facts per class (coordinates, legs, joints per leg) follow the reference toolboxes
(Schappler et al. 2019, MDPI Robotics 8(3):68; the robsynth structural-synthesis toolbox).
"""
from __future__ import annotations

import functools
from typing import NamedTuple

import jax.numpy as jnp

from pkmjax.backend.messages import suggest
from pkmjax.kinematics.closure import (
    _x_soa,
    constraint_second_derivative_soa,
    evaluate_constraints_soa,
    platform_params,
)
from pkmjax.kinematics.legs import _q_soa, leg_params
from pkmjax.math import linalg, singular
from pkmjax.math import soa as S
from pkmjax.model.joint_masks import actuated_values
from pkmjax.model.robot import ParallelRobot

__all__ = ["MobilityClass", "CLASSES", "mobility_class", "check_robot",
           "reduced_inverse_jacobian", "actuated_inverse_jacobian", "joint_velocities",
           "joint_accelerations", "class_motion", "platform_rates", "inverse_jacobians",
           "free_rate_jacobian", "actuated_rows", "mobility_residual",
           "MobilityCheck", "mobility_check", "MOBILITY_TOL"]


class MobilityClass(NamedTuple):
    """A mobility class: its name, the indices of x (0-5: position, XYZ Euler angles) the
    platform moves in, the number of legs, the allowed joints per leg (min, max), and the
    free coordinates (outputs of the kinematics: 3T2R's rotation about the tool axis)."""
    name: str
    coordinates: tuple
    legs: int
    joints: tuple
    free: tuple = ()

    @property
    def dof(self) -> int:
        return len(self.coordinates)


CLASSES = {
    "2T1R": MobilityClass("2T1R", (0, 1, 5), 3, (3, 3)),
    "3T0R": MobilityClass("3T0R", (0, 1, 2), 3, (3, 5)),
    "3T1R": MobilityClass("3T1R", (0, 1, 2, 5), 4, (4, 5)),
    "3T2R": MobilityClass("3T2R", (0, 1, 2, 3, 4), 5, (5, 5), free=(5,)),
    "3T3R": MobilityClass("3T3R", (0, 1, 2, 3, 4, 5), 6, (6, 6)),
}


def mobility_class(name: str | MobilityClass) -> MobilityClass:
    """The class of that name (or the class itself).

    Raises:
      ValueError: for an unknown name, naming the known classes.
    """
    if isinstance(name, MobilityClass):
        return name
    if name not in CLASSES:
        raise ValueError("mobility class: " + suggest(str(name), CLASSES))
    return CLASSES[name]


def check_robot(robot: ParallelRobot, cls: str | MobilityClass) -> MobilityClass:
    """The class, after checking that the robot has its number of legs and joints per leg.

    Raises:
      ValueError: naming what the class allows.
    """
    c = mobility_class(cls)
    lo, hi = c.joints
    joints = f"{lo}" if lo == hi else f"{lo} to {hi}"
    if robot.n_legs != c.legs:
        raise ValueError(f"a {c.name} robot has {c.legs} legs, this one {robot.n_legs}")
    if not lo <= robot.n_joints <= hi:
        raise ValueError(f"a {c.name} robot's legs have {joints} joints, these "
                         f"{robot.n_joints}")
    return c


def _solve_class(ev, rhs, c: MobilityClass):
    """The least-squares motion of Phi_q dq + Phi_x[:, f] s = rhs (rhs: 6-tuple over the
    batch and leg axes): per leg, with the free coordinate's value s shared by the legs
    (eliminated: the legs' residuals rv + s rg are minimised over s).  Returns (dq n-tuple,
    s as a tuple over the free coordinates of (..., 1), empty without them)."""
    dq = _solve_legs(ev, rhs)
    if not c.free:
        return dq, ()
    if len(c.free) != 1:
        raise ValueError(f"{c.name}: one free coordinate is supported, not {c.free}")
    g = tuple(-ev.phi_x[r][c.free[0]] for r in range(6))
    dg = _solve_legs(ev, g)
    rv, rg = _residual(ev, dq, rhs), _residual(ev, dg, g)
    num = sum(jnp.sum(a * b, -1, keepdims=True) for a, b in zip(rg, rv))
    den = sum(jnp.sum(a * a, -1, keepdims=True) for a in rg)
    tiny = jnp.finfo(den.dtype).tiny
    s = -num / jnp.where(den > tiny, den, tiny)
    return tuple(a + s * b for a, b in zip(dq, dg)), (s,)


def _residual(ev, dq, rhs):
    """rhs - Phi_q dq (6-tuple)."""
    return tuple(rhs[r] - sum(ev.phi_q[r][j] * dq[j] for j in range(len(dq)))
                 for r in range(6))


def _least_squares(ev, cls: MobilityClass):
    """Per class direction e (a coordinate c of x): the least-squares joint velocities dq
    (n-tuple) of Phi_q dq = -Phi_x[:, c] (- Phi_x[:, f] s for the free coordinates), the
    residual (6-tuple) and the free rates s (tuple of (..., 1)), each over the batch and leg
    axes."""
    cols, res, frees = [], [], []
    for c in cls.coordinates:
        rhs = tuple(-ev.phi_x[r][c] for r in range(6))
        dq, s = _solve_class(ev, rhs, cls)
        if s:
            rhs = tuple(rhs[r] - ev.phi_x[r][cls.free[0]] * s[0] for r in range(6))
        cols.append(dq)
        res.append(tuple(-v for v in _residual(ev, dq, rhs)))
        frees.append(s)
    return cols, res, frees


def _evaluate(robot, q, x):
    return evaluate_constraints_soa(leg_params(robot), platform_params(robot),
                                    _q_soa(robot, q), _x_soa(x))


def reduced_inverse_jacobian(robot: ParallelRobot, q, x, cls: str | MobilityClass):
    """J~^-1 on the class's coordinates: qd = J~^-1 xd_c.

    Args:
      robot: a robot of the class (:func:`check_robot`).
      q: (..., m, n) joint values of a closed configuration at x.
      x: (..., 6) platform pose (position m, XYZ Euler angles rad).
      cls: the mobility class (name or :class:`MobilityClass`).

    Returns:
      (..., m, n, k) with k the class's DoF, columns in the order of ``cls.coordinates``.
    """
    return inverse_jacobians(robot, q, x, cls)[0]


def inverse_jacobians(robot: ParallelRobot, q, x, cls: str | MobilityClass):
    """J~^-1 (..., m, n, k) (:func:`reduced_inverse_jacobian`) and d xd_f / d xd_c
    (..., len(free), k) (:func:`free_rate_jacobian`) from one least-squares solve."""
    c = check_robot(robot, cls)
    Jt, F, _ = _jacobians(_evaluate(robot, q, x), c)
    return Jt, F


def _jacobians(ev, c: MobilityClass):
    """(J~^-1 (..., m, n, k), d xd_f / d xd_c (..., f, k), the residuals of
    :func:`_least_squares`) at a constraint evaluation."""
    cols, res, frees = _least_squares(ev, c)
    n = len(ev.phi_q[0])
    Jt = jnp.stack([jnp.stack(jnp.broadcast_arrays(*[cols[k][j] for k in range(c.dof)]), -1)
                    for j in range(n)], -2)
    batch = Jt.shape[:-3]
    F = jnp.stack([jnp.stack([jnp.broadcast_to(s[i][..., 0], batch) for s in frees], -1)
                   for i in range(len(c.free))], -2) if c.free else \
        jnp.zeros(batch + (0, c.dof), Jt.dtype)
    return Jt, F, res


def actuated_rows(robot: ParallelRobot, Jt):
    """J^-1 = P_a J~^-1 (eq. 6): each leg's actuated row of J~^-1 (..., m, n, k)."""
    return actuated_values(robot, Jt, joint_axis=-2)


def actuated_inverse_jacobian(robot: ParallelRobot, q, x, cls: str | MobilityClass):
    """J^-1 = P_a J~^-1 (eq. 6) on the class's coordinates: (..., m, k), qd_a = J^-1 xd_c."""
    return actuated_rows(robot, reduced_inverse_jacobian(robot, q, x, cls))


def mobility_residual(robot: ParallelRobot, q, x, cls: str | MobilityClass,
                      directions=None):
    """How far each leg is from following unit platform velocities: the largest
    |Phi_q qd + Phi_x e| (six rows) of the least-squares joint velocities, per leg and
    direction.

    Args:
      directions: indices of x (default: the class's coordinates); a leg has the class's
        mobility at (q, x) where its residuals over the class's coordinates vanish.

    Returns:
      (..., m, len(directions)).
    """
    c = check_robot(robot, cls)
    d = c._replace(coordinates=tuple(c.coordinates if directions is None else directions))
    _, res, _ = _least_squares(_evaluate(robot, q, x), d)
    out = [S.to_last(r) for r in res]  # each (..., m, 6)
    return jnp.stack([jnp.max(jnp.abs(r), axis=-1) for r in out], -1)


def _solve_legs(ev, rhs):
    """Least squares per leg: dq with Phi_q^T Phi_q dq = Phi_q^T rhs (rhs: 6-tuple)."""
    Jq = ev.phi_q
    n = len(Jq[0])
    A = tuple(tuple(sum(Jq[r][i] * Jq[r][j] for r in range(6)) for j in range(n))
              for i in range(n))
    return linalg.cholesky_solve(A, tuple(sum(Jq[r][i] * rhs[r] for r in range(6))
                                          for i in range(n)))


def _held(xd, c: MobilityClass):
    """xd with every coordinate outside the class's set to zero: the held ones do not move,
    the free ones are solved for."""
    keep = jnp.asarray([k in c.coordinates for k in range(6)], jnp.asarray(xd).dtype)
    return jnp.asarray(xd) * keep


def _with_free(xds, s, c: MobilityClass):
    """The 6-tuple xds with the free coordinates' values s ((..., 1) per free coordinate)."""
    out = list(xds)
    for f, v in zip(c.free, s):
        out[f] = v[..., 0]
    return tuple(out)


def _rates(ev, xds, c: MobilityClass):
    """Least-squares qd (n-tuple) of Phi_q qd = -Phi_x xd, xd (6-tuple of (...) per pose)
    on the class's coordinates; and xd with the free rates filled in."""
    xl = S.against_legs(xds)
    rhs = tuple(-sum(ev.phi_x[r][k] * xl[k] for k in range(6)) for r in range(6))
    qd, s = _solve_class(ev, rhs, c)
    return qd, _with_free(xds, s, c)


def _motion(robot, q, x, xd, xdd, c: MobilityClass):
    """(ev, qd, qdd, xd, xdd) SoA: the exact joint motion and the platform rates with the
    free coordinates' filled in (eq. 5, 7: Phi_q qdd = -(Phi_x xdd + h), h =
    (dPhi_q/dt) qd + (dPhi_x/dt) xd)."""
    lp, pp = leg_params(robot), platform_params(robot)
    qs, xs = _q_soa(robot, q), _x_soa(x)
    ev = evaluate_constraints_soa(lp, pp, qs, xs)
    qd, xds = _rates(ev, S.from_last(_held(xd, c)), c)
    h = constraint_second_derivative_soa(lp, pp, qs, qd, xs, xds, ev)
    xdds = S.from_last(_held(xdd, c))
    xl = S.against_legs(xdds)
    rhs = tuple(-(sum(ev.phi_x[r][k] * xl[k] for k in range(6)) + h[r]) for r in range(6))
    qdd, s = _solve_class(ev, rhs, c)
    return ev, qd, qdd, xds, _with_free(xdds, s, c)


def joint_velocities(robot: ParallelRobot, q, x, xd, cls: str | MobilityClass):
    """qd = J~^-1 xd_c (eq. 5 on the class's coordinates): (..., m, n).

    Args:
      q: (..., m, n) closed configuration at x (..., 6); xd: (..., 6) platform velocity (m/s,
        XYZ Euler-angle rates rad/s); its entries outside the class's coordinates are ignored
        (the structure holds them or, free, gives them: :func:`platform_rates`).
    """
    c = check_robot(robot, cls)
    qd, _ = _rates(_evaluate(robot, q, x), S.from_last(_held(xd, c)), c)
    return S.to_last(qd)


def class_motion(robot: ParallelRobot, q, x, xd, xdd, cls: str | MobilityClass):
    """The whole motion at once: qd, qdd (..., m, n) (eq. 5, 7 on the class's coordinates)
    and the platform's velocity and acceleration xd, xdd (..., 6) with the held coordinates
    zero and the free ones filled in (:func:`platform_rates`)."""
    c = check_robot(robot, cls)
    _, qd, qdd, xds, xdds = _motion(robot, q, x, xd, xdd, c)
    return tuple(S.to_last(v) for v in (qd, qdd, xds, xdds))


def joint_accelerations(robot: ParallelRobot, q, x, xd, xdd, cls: str | MobilityClass):
    """qdd = J~^-1 xdd_c + (d/dt J~^-1) xd_c (eq. 7 on the class's coordinates): (..., m, n),
    from Phi_q qdd = -(Phi_x xdd + h) with h = (dPhi_q/dt) qd + (dPhi_x/dt) xd (exact)."""
    return class_motion(robot, q, x, xd, xdd, cls)[1]


def platform_rates(robot: ParallelRobot, q, x, xd, xdd, cls: str | MobilityClass):
    """The platform's velocity and acceleration (..., 6) each: the class's coordinates as
    given, the held ones zero, the free ones (3T2R: the rotation about the tool axis) as the
    structure moves them."""
    return class_motion(robot, q, x, xd, xdd, cls)[2:]


def free_rate_jacobian(robot: ParallelRobot, q, x, cls: str | MobilityClass):
    """d xd_f / d xd_c: (..., len(free), k), zero-sized without free coordinates."""
    return inverse_jacobians(robot, q, x, cls)[1]


MOBILITY_TOL = {"phi": 1e-6, "phi_dot": 1e-6, "held": 1e-6, "cond": 1e3}
"""Defaults of :func:`mobility_check`: the largest constraint residual |Phi| (m, rad), the
largest parasitic velocity |Phi_dot| of a unit velocity of a class coordinate (m/s, rad/s
per m/s or rad/s), the smallest singular value that blocks the held coordinates, and the
largest condition number of J^-1 (the paper's stage-9 limit)."""


class MobilityCheck(NamedTuple):
    """Whether a robot has its class's mobility at a batch of samples (...).

    phi (...): the largest |Phi| over legs and all six rows: the pose is assembled with the
      coordinates the class holds where it is ~0.
    phi_dot (...): the largest |Phi_q qd + Phi_x e| of the least-squares joint velocities
      for unit velocities e of the class's coordinates: the parasitic motion the legs
      impose on the class's motions (~0 where every leg follows each of them).
    held (...): the smallest singular value of the legs' joint residuals for unit velocities
      in the coordinates the class holds (the stacked least-squares residuals of every leg):
      ~0 where the legs together let the platform move in a held direction, i.e. the
      structure has more DoF than its class (inf for 3T3R, which holds none).
    cond (...): the condition number of J^-1 (k x k): full rank where finite and small.
    mobile (...): phi and phi_dot within their tolerances, held above its: the structure
      has its class's mobility here (whatever its actuation).
    ok (...): mobile, and cond within its tolerance.
    det_sign (...): the sign of det(J^-1), +-1: a change between neighbouring samples of a
      path means a singularity between them
      (:func:`pkmjax.math.singular.crosses_singularity`).
    """
    phi: object
    phi_dot: object
    held: object
    cond: object
    mobile: object
    ok: object
    det_sign: object


def mobility_check(robot: ParallelRobot, q, x, cls: str | MobilityClass,
                   tol: dict | None = None) -> MobilityCheck:
    """The mobility check (a named stage where a structure lacks its class's mobility): at
    the samples the full six-dimensional constraints hold, the legs follow every direction
    of the class's coordinates without parasitic velocity, the legs together block the held
    coordinates, and the actuated Jacobian keeps full rank.  Structural: it tests every
    class direction, not only the motion a task asks for.

    Args:
      robot: a robot of the class with one actuated joint per DoF.
      q: (..., m, n) joint values from the IK at x (..., 6) (for 3T2R the pose with its free
        coordinate solved, :func:`pkmjax.kinematics.mobility_ik.pose_ik`).
      tol: overrides of :data:`MOBILITY_TOL` (keys ``phi``, ``phi_dot``, ``held``, ``cond``).

    Returns:
      :class:`MobilityCheck`.
    """
    c = check_robot(robot, cls)
    bad = set(tol or {}) - set(MOBILITY_TOL)
    if bad:
        raise ValueError(f"mobility_check tolerances: unknown {sorted(bad)}; use "
                         f"{', '.join(MOBILITY_TOL)}")
    t = {**MOBILITY_TOL, **(tol or {})}
    if robot.n_legs != c.dof:
        raise ValueError(f"the rank check needs one actuated leg per DoF: {c.name} has "
                         f"{c.dof} DoF, the robot {robot.n_legs} legs")
    ev = _evaluate(robot, q, x)
    worst = lambda rows: jnp.max(jnp.stack([jnp.max(jnp.abs(r), -1)
                                            for r in jnp.broadcast_arrays(*rows)]), 0)
    phi = worst(ev.phi)
    Jt, _, res = _jacobians(ev, c)
    phi_dot = functools.reduce(jnp.maximum, [worst(r) for r in res])
    held_dirs = tuple(k for k in range(6) if k not in c.coordinates + c.free)
    if held_dirs:
        _, hres, _ = _least_squares(ev, c._replace(coordinates=held_dirs))
        # columns: one held direction each; rows: every leg's six residual rows.  The
        # singular values without LAPACK: its kernels block in programs sharded over
        # several CPU devices (pkmjax.math.singular)
        res_b = [jnp.broadcast_arrays(*r) for r in hres]
        m = res_b[0][0].shape[-1]
        rows = tuple(tuple(r[row][..., i] for r in res_b) for i in range(m) for row in range(6))
        held = functools.reduce(jnp.minimum, singular.singular_values_soa(rows))
    else:
        held = jnp.full(phi.shape, jnp.inf, phi.dtype)
    J = S.mat_from_last(actuated_rows(robot, Jt))
    cond = singular.condition_number_soa(J)
    mobile = (phi <= t["phi"]) & (phi_dot <= t["phi_dot"]) & (held >= t["held"])
    return MobilityCheck(phi, phi_dot, held, cond, mobile, mobile & (cond <= t["cond"]),
                         linalg.lu_det_sign(linalg.lu_factor(J)))
