"""Mobility classes and the differential kinematics of robots with fewer than six platform DoF.

A robot of class 2T1R, 3T0R or 3T1R moves its platform in k < 6 coordinates of x (position +
XYZ Euler angles) and holds the others where its structure keeps them (a Delta's platform
keeps its orientation).  Its legs may have fewer than six joints, so a leg's constraint
Jacobian Phi_q,i (6 x n) is not square.  Along an admissible motion the full constraints
still hold (Phi = 0 on all six rows), so per leg

    Phi_q,i qd_i = -Phi_x,i[:, c] xd_c      (c: the class's coordinates)

is consistent, and its least-squares solution is the exact joint velocity:

    J~^-1_i = -(Phi_q,i^T Phi_q,i)^-1 Phi_q,i^T Phi_x,i[:, c]      (n x k)

(with n = 6 and k = 6 this is eq. 5's -Phi_q^-1 Phi_x).  The residual of that least-squares
problem is what the leg cannot follow: zero for every class direction when the leg has the
class's mobility at this configuration, so it is the velocity-level mobility measure
(:func:`mobility_residual`).  Classes with task redundancy (3T2R: the rotation about the tool
axis is free, the reciprocal Euler residual) are not covered here yet.

The facts per class (coordinates, legs, joints per leg) follow the reference toolboxes
(Schappler et al. 2019, MDPI Robotics 8(3):68; the robsynth structural-synthesis toolbox).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pkmjax.backend.messages import suggest
from pkmjax.kinematics.closure import (
    _x_soa,
    constraint_second_derivative_soa,
    evaluate_constraints_soa,
    platform_params,
)
from pkmjax.kinematics.ik import IKSettings, pose_ik
from pkmjax.kinematics.ik_trajectory import PosePath, TrajectoryIKResult, failure_flags
from pkmjax.kinematics.legs import _q_soa, leg_params
from pkmjax.math import linalg, singular
from pkmjax.math import soa as S
from pkmjax.model.robot import ParallelRobot

__all__ = ["MobilityClass", "CLASSES", "mobility_class", "check_robot",
           "reduced_inverse_jacobian", "actuated_inverse_jacobian", "joint_velocities",
           "joint_accelerations", "mobility_residual", "MobilityCheck", "mobility_check",
           "MOBILITY_TOL", "trajectory_ik"]

class MobilityClass(NamedTuple):
    """A mobility class: its name, the indices of x (0-5: position, XYZ Euler angles) the
    platform moves in, the number of legs and the allowed joints per leg (min, max)."""
    name: str
    coordinates: tuple
    legs: int
    joints: tuple

    @property
    def dof(self) -> int:
        return len(self.coordinates)


CLASSES = {
    "2T1R": MobilityClass("2T1R", (0, 1, 5), 3, (3, 3)),
    "3T0R": MobilityClass("3T0R", (0, 1, 2), 3, (3, 5)),
    "3T1R": MobilityClass("3T1R", (0, 1, 2, 5), 4, (4, 5)),
    "3T3R": MobilityClass("3T3R", (0, 1, 2, 3, 4, 5), 6, (6, 6)),
}


def mobility_class(name: str | MobilityClass) -> MobilityClass:
    """The class of that name (or the class itself).

    Raises:
      ValueError: for an unknown name (3T2R: not yet), naming the known classes.
    """
    if isinstance(name, MobilityClass):
        return name
    if name not in CLASSES:
        extra = " (3T2R, with task redundancy, is not available yet)" if name == "3T2R" else ""
        raise ValueError("mobility class: " + suggest(str(name), CLASSES) + extra)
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


def _least_squares(ev, cls: MobilityClass):
    """Per class direction e (a coordinate c of x): the least-squares joint velocities dq
    (n-tuple) of Phi_q dq = -Phi_x[:, c] and the residual Phi_q dq + Phi_x[:, c] (6-tuple),
    each array over the batch and leg axes."""
    Jq, Jx = ev.phi_q, ev.phi_x
    n = len(Jq[0])
    cols, res = [], []
    for c in cls.coordinates:
        dq = _solve_legs(ev, tuple(-Jx[r][c] for r in range(6)))
        cols.append(dq)
        res.append(tuple(sum(Jq[r][j] * dq[j] for j in range(n)) + Jx[r][c] for r in range(6)))
    return cols, res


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
    c = check_robot(robot, cls)
    cols, _ = _least_squares(_evaluate(robot, q, x), c)
    n = robot.n_joints
    return jnp.stack([jnp.stack([cols[k][j] for k in range(c.dof)], -1) for j in range(n)], -2)


def actuated_inverse_jacobian(robot: ParallelRobot, q, x, cls: str | MobilityClass):
    """J^-1 = P_a J~^-1 (eq. 6) on the class's coordinates: (..., m, k), qd_a = J^-1 xd_c."""
    Jt = reduced_inverse_jacobian(robot, q, x, cls)
    return Jt[..., jnp.arange(robot.n_legs), jnp.asarray(robot.actuated), :]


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
    _, res = _least_squares(_evaluate(robot, q, x), d)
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
    """xd with the coordinates the class holds set to zero (they do not move)."""
    keep = jnp.asarray([k in c.coordinates for k in range(6)], jnp.asarray(xd).dtype)
    return jnp.asarray(xd) * keep


def _velocities(ev, xds):
    """Least-squares qd (n-tuple) of Phi_q qd = -Phi_x xd (xd: 6-tuple of (...), per pose)."""
    xl = S.against_legs(xds)
    return _solve_legs(ev, tuple(-sum(ev.phi_x[r][k] * xl[k] for k in range(6))
                                 for r in range(6)))


def joint_velocities(robot: ParallelRobot, q, x, xd, cls: str | MobilityClass):
    """qd = J~^-1 xd_c (eq. 5 on the class's coordinates): (..., m, n).

    Args:
      q: (..., m, n) closed configuration at x (..., 6); xd: (..., 6) platform velocity (m/s,
        XYZ Euler-angle rates rad/s); its entries outside the class's coordinates are ignored
        (the structure holds them).
    """
    c = check_robot(robot, cls)
    return S.to_last(_velocities(_evaluate(robot, q, x), S.from_last(_held(xd, c))))


def joint_accelerations(robot: ParallelRobot, q, x, xd, xdd, cls: str | MobilityClass):
    """qdd = J~^-1 xdd_c + (d/dt J~^-1) xd_c (eq. 7 on the class's coordinates): (..., m, n),
    from Phi_q qdd = -(Phi_x xdd + h) with h = (dPhi_q/dt) qd + (dPhi_x/dt) xd (exact)."""
    c = check_robot(robot, cls)
    lp, pp = leg_params(robot), platform_params(robot)
    qs, xs = _q_soa(robot, q), _x_soa(x)
    ev = evaluate_constraints_soa(lp, pp, qs, xs)
    xds, xdds = S.from_last(_held(xd, c)), S.from_last(_held(xdd, c))
    h = constraint_second_derivative_soa(lp, pp, qs, _velocities(ev, xds), xs, xds, ev)
    xl = S.against_legs(xdds)
    rhs = tuple(-(sum(ev.phi_x[r][k] * xl[k] for k in range(6)) + h[r]) for r in range(6))
    return S.to_last(_solve_legs(ev, rhs))


MOBILITY_TOL = {"phi": 1e-6, "phi_dot": 1e-6, "held": 1e-6, "cond": 1e3}
"""Defaults of :func:`mobility_check`: the largest constraint residual |Phi| (m, rad), the
largest parasitic velocity |Phi_dot| per unit platform speed (m/s, rad/s per m/s or rad/s of
xd), the smallest singular value that blocks the held coordinates, and the largest condition
number of J^-1 (the paper's stage-9 limit)."""


class MobilityCheck(NamedTuple):
    """Whether a robot has its class's mobility at a batch of samples (...).

    phi (...): the largest |Phi| over legs and all six rows: the pose is assembled with the
      coordinates the class holds where it is ~0.
    phi_dot (...): the largest |Phi_q qd + Phi_x xd| of the least-squares joint velocities,
      divided by |xd|: the parasitic motion the legs impose on the class's motion (~0 where
      every leg follows it).
    held (...): the smallest singular value of the legs' joint residuals for unit velocities
      in the coordinates the class holds (the stacked least-squares residuals of every leg):
      ~0 where the legs together let the platform move in a held direction, i.e. the
      structure has more DoF than its class (inf for 3T3R, which holds none).
    cond (...): the condition number of J^-1 (k x k): full rank where finite and small.
    mobile (...): phi and phi_dot within their tolerances, held above its: the structure
      has its class's mobility here (whatever its actuation).
    ok (...): mobile, and cond within its tolerance.
    """
    phi: object
    phi_dot: object
    held: object
    cond: object
    mobile: object
    ok: object


def mobility_check(robot: ParallelRobot, q, x, xd, cls: str | MobilityClass,
                   tol: dict | None = None) -> MobilityCheck:
    """The mobility check (a named stage where a structure lacks its class's mobility): along
    the samples the full six-dimensional constraints hold, the legs follow the platform's
    motion without parasitic velocity, and the actuated Jacobian keeps full rank.

    Args:
      robot: a robot of the class with one actuated joint per DoF.
      q: (..., m, n) joint values from the IK at x; x, xd: (..., 6) pose and velocity (the
        entries the class holds are ignored in xd).
      tol: overrides of :data:`MOBILITY_TOL` (keys ``phi``, ``phi_dot``, ``cond``).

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
    phi = jnp.max(jnp.stack([jnp.max(jnp.abs(r), -1) for r in ev.phi]), 0)
    xds = S.from_last(_held(xd, c))
    qd = _velocities(ev, xds)
    xl = S.against_legs(xds)
    res = [sum(ev.phi_q[r][j] * qd[j] for j in range(len(qd)))
           + sum(ev.phi_x[r][k] * xl[k] for k in range(6)) for r in range(6)]
    speed = jnp.sqrt(sum(v * v for v in xds))
    phi_dot = jnp.max(jnp.stack([jnp.max(jnp.abs(r), -1) for r in res]), 0) / jnp.maximum(
        speed, jnp.finfo(speed.dtype).tiny)
    held_dirs = tuple(k for k in range(6) if k not in c.coordinates)
    if held_dirs:
        _, hres = _least_squares(ev, c._replace(coordinates=held_dirs))
        # columns: one held direction each; rows: every leg's six residual rows
        N = jnp.stack([jnp.concatenate([S.to_last(r) for r in res_h], -1) for res_h in hres],
                      -1)  # (..., m, 6, h)
        N = N.reshape(*N.shape[:-3], -1, len(held_dirs))
        held = jnp.sqrt(jnp.maximum(jnp.linalg.eigvalsh(jnp.swapaxes(N, -1, -2) @ N)[..., 0],
                                    0.0))
    else:
        held = jnp.full(phi.shape, jnp.inf, phi.dtype)
    Jinv = actuated_inverse_jacobian(robot, q, x, c)  # (..., m, k)
    cond = singular.condition_number_soa(S.mat_from_last(Jinv))
    mobile = (phi <= t["phi"]) & (phi_dot <= t["phi_dot"]) & (held >= t["held"])
    return MobilityCheck(phi, phi_dot, held, cond, mobile, mobile & (cond <= t["cond"]))


def trajectory_ik(robot: ParallelRobot, path: PosePath, q0, cls: str | MobilityClass,
                  settings: IKSettings = IKSettings(max_iter=30, tol_trans=1e-10,
                                                    tol_rot=1e-10),
                  fail_tol: float = 1e-3) -> TrajectoryIKResult:
    """IK along a trajectory for a robot of the class: a lean scan over the samples, each
    solved by the pose IK's damped least squares on the six rows of every leg, started from
    the linear extrapolation of the two previous solutions (revolute steps taken modulo
    2 pi, since the pose IK wraps angles); then one vectorised pass for the exact qd and qdd
    of the class (eq. 5, 7 on its coordinates: :func:`joint_velocities`,
    :func:`joint_accelerations`).

    Args:
      robot: a robot of the class.
      path: x, xd, xdd (T, 6) at dt (a :class:`~pkmjax.task.tasks.Task` serves); the
        coordinates the class holds keep their values in x, their rates are ignored.
      q0: (m, n) joint values of the first sample (e.g. from :func:`~pkmjax.kinematics.ik.pose_ik`).
      fail_tol: largest |Phi| of a successful sample (the reference's 1e-3).

    Returns:
      :class:`~pkmjax.kinematics.ik_trajectory.TrajectoryIKResult` (q, qd, qdd (T, m, n), ...).
    """
    c = check_robot(robot, cls)
    dtype = robot.dh_a.dtype
    x, xd, xdd = (jnp.asarray(v, dtype) for v in (path.x, path.xd, path.xdd))
    if x.ndim != 2 or x.shape[-1] != 6 or x.shape != xd.shape or x.shape != xdd.shape:
        raise ValueError(f"trajectory x, xd, xdd must all have shape (T, 6); got {x.shape}, "
                         f"{xd.shape}, {xdd.shape}")
    q0 = jnp.asarray(q0, dtype)
    revolute = 1.0 - jnp.asarray(robot.prismatic, dtype)

    def step(carry, xk):
        q, q_prev = carry
        d = q - q_prev
        d = jnp.where(revolute > 0, jnp.arctan2(jnp.sin(d), jnp.cos(d)), d)
        r = pose_ik(robot, xk, q + d, settings=settings)
        return (r.q, q), (r.q, jnp.max(jnp.abs(r.phi)), jnp.max(r.iterations))

    _, (q, phi_abs, its) = jax.lax.scan(step, (q0, q0), x)
    qd = joint_velocities(robot, q, x, xd, c)
    qdd = joint_accelerations(robot, q, x, xd, xdd, c)
    finite = jnp.all(jnp.isfinite(jnp.stack([q, qd, qdd])), axis=(0, 2, 3))
    phi_max, ok, first = failure_flags(phi_abs, finite, fail_tol)
    clean = lambda v: jnp.where(jnp.isfinite(v), v, 0.0)
    return TrajectoryIKResult(clean(q), clean(qd), clean(qdd), phi_max, ok, first, its)
