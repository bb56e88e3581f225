"""Inverse kinematics of lower-mobility robots (:mod:`pkmjax.kinematics.mobility`) at poses
and along trajectories.

Held classes (2T1R, 3T0R, 3T1R) need nothing new at a pose: the pose IK's damped least
squares on the six rows of every leg (:func:`pkmjax.kinematics.ik.pose_ik`) solves legs of
any joint count at the pose with the held coordinates at their values.  A class with a free
coordinate (3T2R: the rotation about the tool axis, x[5]) is solved in two steps: the legs
at the pose's given x[5] (restarts per leg, least squares: legs that cannot reach that
rotation stop at their closest configuration), then Gauss-Newton on all legs and x[5]
together, the free coordinate eliminated per step (the Schur complement of
:mod:`~pkmjax.kinematics.mobility`), so that all six rows of every leg vanish.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pkmjax.kinematics import ik
from pkmjax.kinematics import mobility as MB
from pkmjax.kinematics.ik_trajectory import PosePath, failure_flags
from pkmjax.math import soa as S
from pkmjax.model.robot import ParallelRobot

__all__ = ["ClassPoseIK", "ClassTrajectory", "pose_ik", "trajectory_ik"]


class ClassPoseIK(NamedTuple):
    """q (..., m, n); x (..., 6) the pose with the free coordinates solved (the input pose
    for held classes); phi (..., m, 6) the residual there; success (..., m) per leg."""
    q: jax.Array
    x: jax.Array
    phi: jax.Array
    success: jax.Array


class ClassTrajectory(NamedTuple):
    """IK along a trajectory: q, qd, qdd (T, m, n); x, xd, xdd (T, 6) the platform's motion
    with the free coordinates as the structure moves them; phi_max (T,); success (T,);
    first_failure () (T if none); iterations (T,)."""
    q: jax.Array
    qd: jax.Array
    qdd: jax.Array
    x: jax.Array
    xd: jax.Array
    xdd: jax.Array
    phi_max: jax.Array
    success: jax.Array
    first_failure: jax.Array
    iterations: jax.Array


def _coupled(robot: ParallelRobot, c: MB.MobilityClass, q, x, settings: ik.IKSettings,
             max_iter: int, frozen=None):
    """Gauss-Newton on (q, x[free]) from (q, x): steps scaled to the IK's per-joint limits
    and 0.5 rad on the free coordinate; stops when every leg converged (the IK's
    tolerances) or after ``max_iter`` steps; ``frozen`` (bool ()): not iterated.  Returns
    (q, x, phi (..., m, 6), iterations)."""
    step_lim, lo, hi = ik._step_limits(robot, settings)
    lim = jnp.stack(step_lim, -1)  # (m, n)
    lo, hi = jnp.stack(lo, -1), jnp.stack(hi, -1)
    f = c.free[0]

    def phi_of(q, x):
        return S.to_last(MB._evaluate(robot, q, x).phi)  # (..., m, 6)

    stop = jnp.zeros((), bool) if frozen is None else jnp.asarray(frozen, bool)

    def done(q, x):
        return stop | jnp.all(ik._converged(S.from_last(phi_of(q, x)), settings))

    def body(state):
        q, x, k = state
        ev = MB._evaluate(robot, q, x)
        dq, (s,) = MB._solve_class(ev, tuple(-p for p in ev.phi), c)
        dq, s = S.to_last(dq), s[..., 0]  # (..., m, n), (...)
        ratio = jnp.maximum(jnp.max(jnp.abs(dq) / lim, axis=(-2, -1)), jnp.abs(s) / 0.5)
        scale = jnp.where(jnp.isfinite(ratio), 1.0 / jnp.maximum(ratio, 1.0), 0.0)
        qn = jnp.clip(q + jnp.where(jnp.isfinite(dq), dq, 0.0) * scale[..., None, None], lo, hi)
        xn = x.at[..., f].add(jnp.where(jnp.isfinite(s), s, 0.0) * scale)
        return qn, xn, k + 1

    q, x, k = jax.lax.while_loop(lambda st: (st[2] < max_iter) & ~done(st[0], st[1]), body,
                                 (q, x, jnp.int32(0)))
    return q, x, phi_of(q, x), k


def pose_ik(robot: ParallelRobot, x, q0, cls: str | MB.MobilityClass, key=None,
            n_restarts: int = 0, settings: ik.IKSettings = ik.IKSettings(),
            coupled_iter: int = 30) -> ClassPoseIK:
    """IK at poses x (..., 6) for a robot of the class.

    Args:
      x: (..., 6) poses; for 3T2R, x[..., 5] is the start of the free rotation.
      q0: (..., m, n) initial joint values (None: zeros); key, n_restarts: random starts
        per leg (:func:`pkmjax.kinematics.ik.pose_ik`).
      cls: the mobility class.
      coupled_iter: the largest number of joint Gauss-Newton steps on the legs and the free
        coordinate (classes with one).

    Returns:
      :class:`ClassPoseIK`.
    """
    c = MB.check_robot(robot, cls)
    x = jnp.asarray(x, robot.dh_a.dtype)
    r = ik.pose_ik(robot, x, q0, key=key, n_restarts=n_restarts, settings=settings)
    if not c.free:
        return ClassPoseIK(r.q, x, r.phi, r.success)
    q, xs, phi, _ = _coupled(robot, c, r.q, x, settings, coupled_iter)
    q = ik._wrap(q, jnp.asarray(robot.prismatic, q.dtype))
    return ClassPoseIK(q, xs, phi, ik._converged(S.from_last(phi), settings))


def trajectory_ik(robot: ParallelRobot, path: PosePath, q0, cls: str | MB.MobilityClass,
                  settings: ik.IKSettings = ik.IKSettings(max_iter=30, tol_trans=1e-10,
                                                          tol_rot=1e-10),
                  fail_tol: float = 1e-3, x0=None, frozen=None) -> ClassTrajectory:
    """IK along a trajectory for a robot of the class: a lean scan over the samples, each
    solved from the linear extrapolation of the two previous solutions (revolute steps taken
    modulo 2 pi, since the pose IK wraps angles; the free coordinate likewise), by the pose
    IK's damped least squares per leg (held classes) or the coupled Gauss-Newton on the legs
    and the free coordinate; then one vectorised pass for the exact qd, qdd and the platform's rates
    (eq. 5, 7 on the class's coordinates: :func:`~pkmjax.kinematics.mobility.class_motion`).
    After the first failing sample (largest |Phi| above ``fail_tol`` or not finite) the IK
    no longer iterates: the samples up to it, ``first_failure`` and every result of a
    trajectory without failure are what they are without this, and under ``vmap`` a failed
    design does not keep the swarm's loop at its iteration limit for the rest of the path.

    Args:
      robot: a robot of the class.
      path: x, xd, xdd (T, 6) at dt (a :class:`~pkmjax.task.tasks.Task` serves); the
        coordinates the class holds keep their values in x, the free ones start from x0.
      q0: (m, n) joint values of the first sample (e.g. from :func:`pose_ik`).
      fail_tol: largest |Phi| of a successful sample (the reference's 1e-3).
      x0: (6,) the first sample's pose with its free coordinates solved (``pose_ik(...).x``);
        default ``path.x[0]``.
      frozen: bool (): the trajectory is not iterated at all (e.g. its start pose failed:
        the design is decided before this stage); default False.

    Returns:
      :class:`ClassTrajectory`.
    """
    c = MB.check_robot(robot, cls)
    dtype = robot.dh_a.dtype
    x, xd, xdd = (jnp.asarray(v, dtype) for v in (path.x, path.xd, path.xdd))
    if x.ndim != 2 or x.shape[-1] != 6 or x.shape != xd.shape or x.shape != xdd.shape:
        raise ValueError(f"trajectory x, xd, xdd must all have shape (T, 6); got {x.shape}, "
                         f"{xd.shape}, {xdd.shape}")
    q0 = jnp.asarray(q0, dtype)
    revolute = 1.0 - jnp.asarray(robot.prismatic, dtype)
    free = jnp.asarray([k in c.free for k in range(6)], dtype)
    xf0 = (x[0] if x0 is None else jnp.asarray(x0, dtype)) * free
    wrap = lambda d: jnp.arctan2(jnp.sin(d), jnp.cos(d))

    def step(carry, xk):
        q, q_prev, xf, xf_prev, failed = carry
        d = q - q_prev
        d = jnp.where(revolute > 0, wrap(d), d)
        xs = xk * (1 - free) + (xf + wrap(xf - xf_prev)) * free
        if c.free:
            qn, xs, phi, its = _coupled(robot, c, q + d, xs, settings, settings.max_iter,
                                        failed)
            qn = ik._wrap(qn, 1.0 - revolute)
        else:
            r = ik.pose_ik(robot, xs, q + d, settings=settings, frozen=failed)
            qn, phi, its = r.q, r.phi, jnp.max(r.iterations)
        phi_abs = jnp.max(jnp.abs(phi))
        failed = failed | ~(phi_abs <= fail_tol)  # NaN fails too
        return (qn, q, xs * free, xf, failed), (qn, xs, phi_abs, its)

    failed0 = jnp.zeros((), bool) if frozen is None else jnp.asarray(frozen, bool)
    _, (q, xs, phi_abs, its) = jax.lax.scan(step, (q0, q0, xf0, xf0, failed0), x)
    qd, qdd, xdf, xddf = MB.class_motion(robot, q, xs, xd, xdd, c)
    finite = jnp.all(jnp.isfinite(jnp.stack([q, qd, qdd])), axis=(0, 2, 3))
    phi_max, ok, first = failure_flags(phi_abs, finite, fail_tol)
    clean = lambda v: jnp.where(jnp.isfinite(v), v, 0.0)
    return ClassTrajectory(clean(q), clean(qd), clean(qdd), xs, clean(xdf), clean(xddf),
                           phi_max, ok, first, its)
