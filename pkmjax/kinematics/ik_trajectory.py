"""Inverse kinematics along a trajectory (Sec. 2.1, eq. 8): a sequential scan over the samples
that predicts each from the previous ones and corrects it with the pose solver of
:mod:`pkmjax.kinematics.ik` (:func:`trajectory_scan_legs`), then one vectorised pass at the solutions for
the constraints, the failure flags and the exact qd (eq. 5) and qdd (eq. 7)
(:func:`trajectory_solution_soa`).  :func:`trajectory_ik` is the array-in, array-out entry.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pkmjax.kinematics import closure as K
from pkmjax.kinematics.ik import IKSettings, _converged, _step_limits, lm_step_soa
from pkmjax.kinematics.legs import LegParams, leg_params
from pkmjax.math import linalg
from pkmjax.math import soa as S
from pkmjax.model.robot import ParallelRobot


class TrajectoryIKResult(NamedTuple):
    """q, qd, qdd (T, m, n); phi_max (T,) largest |Phi| over legs; success (T,);
    first_failure () index of the first failing sample (T if none); iterations (T,)."""
    q: jax.Array
    qd: jax.Array
    qdd: jax.Array
    phi_max: jax.Array
    success: jax.Array
    first_failure: jax.Array
    iterations: jax.Array


class TrajectorySolution(NamedTuple):
    """SoA results of :func:`trajectory_ik_soa` for reuse by the dynamics (batch (T, m))."""
    q: tuple
    qd: tuple
    qdd: tuple
    ev: K.ConstraintEval  # constraints and gradients at the converged q
    factors: tuple  # LU of dPhi/dq at the converged q
    phi_max: jax.Array  # (T,)
    success: jax.Array  # (T,)
    first_failure: jax.Array
    iterations: jax.Array  # (T,) LM iterations after the first Newton step


def trajectory_ik_soa(robot: ParallelRobot, x, xd, xdd, q0, dt, settings: IKSettings,
                      fail_tol: float, exact_qdd: bool = True) -> TrajectorySolution:
    """Trajectory IK, SoA core of :func:`trajectory_ik`: :func:`trajectory_scan_soa` (the
    sequential part) then :func:`trajectory_solution_soa` (one vectorised pass).

    x, xd, xdd (T, 6); q0 SoA (m, n) (batch (m,)); returns the solution with batch (T, m)."""
    q_t, its = trajectory_scan_soa(robot, x, xd, xdd, q0, dt, settings, fail_tol)
    return trajectory_solution_soa(robot, x, xd, xdd, q_t, fail_tol, its, exact_qdd)


def trajectory_scan_soa(robot: ParallelRobot, x, xd, xdd, q0, dt, settings: IKSettings,
                        fail_tol: float):
    """The sequential part of the trajectory IK: ``(q_t, iterations)``, q_t SoA with batch
    (T, m) (leading sample axis), iterations (T,) LM iterations after the first Newton step.

    Kept lean because its per-step cost is paid 1200 times on small arrays: each sample takes
    one Newton step from the prediction of eq. (8) (plus the linear extrapolation of the two
    previous samples' prediction errors), checks the residual, and only stragglers iterate
    further (LM, ``while_loop``).  The prediction uses qd = J~^-1 xd and qdd = J~^-1 xdd from
    the Jacobian at the predicted point (the J~^-1-dot term is dropped there, as in the
    reference)."""
    legs = ScanLegs(leg_params(robot), K.platform_params(robot), _step_limits(robot, settings))
    q_t, its = trajectory_scan_legs(legs, PosePath(x, xd, xdd, dt), q0, settings, fail_tol)
    return q_t, jnp.max(its, axis=-1)


class ScanLegs(NamedTuple):
    """The legs a trajectory scan solves, as one leg axis of any length (the fitness lines up
    the legs of several designs).

    Attributes:
      params: the legs' MDH parameters, :class:`~pkmjax.kinematics.closure.LegParams` (batch (legs,)).
      platform: their couplings, :class:`~pkmjax.kinematics.closure.PlatformParams` (batch (legs,)).
      limits: (largest step, q_min, q_max) per joint, tuples over joints of (legs,)
        (``_step_limits``): rad or m.
    """
    params: LegParams
    platform: K.PlatformParams
    limits: tuple


class PosePath(NamedTuple):
    """Platform poses along a trajectory: x, xd, xdd (T, 6) (position [m], XYZ Euler angles
    [rad], their derivatives) at the sample time dt [s].  A :class:`~pkmjax.task.tasks.Task` has
    these fields too and serves wherever a PosePath is asked for."""
    x: jax.Array
    xd: jax.Array
    xdd: jax.Array
    dt: float


def trajectory_scan_legs(legs: ScanLegs, path: PosePath, q0, settings: IKSettings,
                         fail_tol: float, group: int | None = None):
    """Core of :func:`trajectory_scan_soa` for a leg axis of any length.

    Args:
      legs: the legs, :class:`ScanLegs`; in groups of ``group`` consecutive legs per design
        (None: all legs are one design).  A design whose residual exceeds ``fail_tol``
        somewhere stops iterating from then on, all its legs together.
      path: the poses, :class:`PosePath` (or a Task).
      q0: joint values at the first sample, tuple over joints of (legs,).
      settings: the trajectory IK's :class:`IKSettings`.
      fail_tol: residual above which a sample fails (eq. 2-4 norm, as the reference: 1e-3).

    Returns:
      (q_t SoA batch (T, legs), iterations (T, legs)).
    """
    lp, pp, (step_lim, lo, hi) = legs
    x, xd, xdd, dt = path.x, path.xd, path.xdd, path.dt
    xs_all = tuple(S.from_last(v) for v in (x, xd, xdd))
    zeros = tuple(jnp.zeros_like(c) for c in q0)
    # what depends on the pose only is computed for all samples at once, outside the scan
    plat_all = K.platform_pose_soa(pp, xs_all[0])
    rates = tuple(K.pose_rates_soa(pp, plat_all, v) for v in xs_all[1:])

    def residual_state(q, xk, plat):
        phi = K.constraint_residual_soa(lp, pp, q, xk, plat)
        err = jnp.max(jnp.stack([jnp.abs(p) for p in phi], -1), axis=-1)
        return _converged(phi, settings), jnp.where(jnp.isfinite(err), err, jnp.inf)

    def limited(q, dq):
        """q + dq, the step scaled down to the per-joint limits and q clipped to the box."""
        ratio = None
        for j in range(len(dq)):
            r = jnp.abs(dq[j]) / step_lim[j]
            ratio = r if ratio is None else jnp.maximum(ratio, r)
        scale = jnp.where(jnp.isfinite(ratio), 1.0 / jnp.maximum(ratio, 1.0), 0.0)
        return tuple(jnp.clip(a + jnp.where(jnp.isfinite(d), d * scale, 0.0), l, h)
                     for a, d, l, h in zip(q, dq, lo, hi))

    def step(carry, inp):
        q, qd, qdd, (corr, corr_old), first, dead = carry
        xk, plat, rate_d, rate_dd = inp
        qp = tuple(a + b * dt + 0.5 * c * dt * dt + 2 * e - f  # eq. (8) + error estimate
                   for a, b, c, e, f in zip(q, qd, qdd, corr, corr_old))
        qp = tuple(jnp.where(first, a, b) for a, b in zip(q, qp))
        ev = K.evaluate_constraints_soa(lp, pp, qp, xk, plat)
        fac = linalg.lu_factor(ev.phi_q)
        # one solve for the three right-hand sides (stacked on a leading axis): the Newton
        # step, qd = J~^-1 xd and J~^-1 xdd (eq. 5)
        rd, rdd = K.constraint_rate_soa(ev, plat, rate_d), K.constraint_rate_soa(ev, plat, rate_dd)
        sol = linalg.lu_solve(fac, tuple(-jnp.stack(jnp.broadcast_arrays(a, b, c))
                                         for a, b, c in zip(ev.phi, rd, rdd)))
        q1 = limited(qp, tuple(v[0] for v in sol))
        qd1, qdd1 = tuple(v[1] for v in sol), tuple(v[2] for v in sol)
        conv1, err1 = residual_state(q1, xk, plat)

        # Stragglers iterate (LM) until converged or max_iter.  A design that has already
        # failed earlier on the trajectory no longer iterates: its fitness is decided, and one
        # failing design must not make every later sample of the whole batch run max_iter.
        def cond(c):
            return (c[4] < settings.max_iter) & ~jnp.all(c[1] | dead)

        def body(c):
            qq, conv, err, its, k = c
            evk = K.evaluate_constraints_soa(lp, pp, qq, xk, plat)
            d = lm_step_soa(evk, step_lim, settings)
            active = ~(conv | dead)
            qn = tuple(jnp.where(active, jnp.clip(a + b, l, h), a) for a, b, l, h in zip(qq, d, lo, hi))
            convn, errn = residual_state(qn, xk, plat)
            return qn, convn, errn, its + active.astype(jnp.int32), k + 1

        q2, _, err2, its, _ = jax.lax.while_loop(
            cond, body, (q1, conv1, err1, jnp.zeros(conv1.shape, jnp.int32), jnp.int32(0)))
        dead = dead | design_any(err2 > fail_tol)
        fin = lambda new, old: tuple(jnp.where(jnp.isfinite(a), a, b) for a, b in zip(new, old))
        q2, qd1, qdd1 = fin(q2, q), fin(qd1, zeros), fin(qdd1, zeros)
        # The error of the plain prediction (mostly the dropped J~^-1-dot term) varies
        # smoothly along the trajectory, so the last two samples' errors extrapolate it
        # linearly to the next one, and far fewer samples need more than the one Newton step
        # (BENCHMARKS.md, "Trajectory IK").
        err_pred = tuple(a - b + 2 * e - f for a, b, e, f in zip(q2, qp, corr, corr_old))
        corr_new = tuple(jnp.where(first | ~jnp.isfinite(e), 0.0, e) for e in err_pred)
        return (q2, qd1, qdd1, (corr_new, corr), jnp.array(False), dead), (q2, its)

    def design_any(flags):  # any over the legs of each design, broadcast back to its legs
        if group is None:
            return jnp.any(flags)
        g = jnp.any(flags.reshape(flags.shape[:-1] + (-1, group)), axis=-1)
        return jnp.repeat(g, group, axis=-1)

    dead0 = jnp.array(False) if group is None else jnp.zeros(q0[0].shape, bool)
    init = (q0, zeros, zeros, (zeros, zeros), jnp.array(True), dead0)
    _, (q_t, its) = jax.lax.scan(step, init, (xs_all[0], plat_all) + rates)
    return q_t, its


def trajectory_solution_soa(robot: ParallelRobot, x, xd, xdd, q_t, fail_tol: float, its,
                            exact_qdd: bool = True) -> TrajectorySolution:
    """One vectorised pass over all samples at the scan's solutions q_t (SoA, batch (T, m)):
    the constraints there, failure flags (largest residual > ``fail_tol`` or a non-finite
    value), the exact qd (eq. 5) and qdd (eq. 7)."""
    lp, pp = leg_params(robot), K.platform_params(robot)
    xs_all = tuple(S.from_last(v) for v in (x, xd, xdd))
    plat_all = K.platform_pose_soa(pp, xs_all[0])
    ev = K.evaluate_constraints_soa(lp, pp, q_t, xs_all[0], plat_all)
    fac = linalg.lu_factor(ev.phi_q)
    qd = K.joint_velocities_soa(fac, ev.phi_x, xs_all[1])
    if exact_qdd:
        h = K.constraint_second_derivative_soa(lp, pp, q_t, qd, xs_all[0], xs_all[1], ev)
    else:
        h = tuple(jnp.zeros_like(p) for p in ev.phi)
    qdd = K.joint_accelerations_soa(fac, ev.phi_x, xs_all[2], h)
    phi_abs = jnp.max(jnp.stack([jnp.abs(p) for p in ev.phi], -1), axis=(-2, -1))
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(jnp.stack(v, -1)), axis=(-2, -1))
                                for v in (q_t, qd, qdd)]), axis=0)
    phi_max, ok, first_fail = failure_flags(phi_abs, finite, fail_tol)
    return TrajectorySolution(zero_non_finite(q_t), zero_non_finite(qd), zero_non_finite(qdd),
                              ev, fac, phi_max, ok, first_fail, its)


def failure_flags(phi_abs, finite, fail_tol: float):
    """Which samples of a trajectory fail: phi_abs (T,) largest constraint residual over the
    legs, finite (T,) whether every joint value is finite.  Returns (phi_max (T,) with
    non-finite residuals as 1e6, ok (T,), first failing sample () or T if none)."""
    phi_max = jnp.where(jnp.isfinite(phi_abs), phi_abs, 1e6)
    ok = (phi_max <= fail_tol) & finite
    return phi_max, ok, jnp.where(jnp.all(ok), ok.shape[-1], jnp.argmin(ok))


def zero_non_finite(v: tuple) -> tuple:
    """The SoA tuple v with non-finite entries replaced by 0 (what later stages read)."""
    return tuple(jnp.where(jnp.isfinite(a), a, 0.0) for a in v)


def trajectory_ik(robot: ParallelRobot, x, xd, xdd, q0, dt,
                  settings: IKSettings = IKSettings(max_iter=20, tol_trans=1e-9, tol_rot=1e-9),
                  fail_tol: float = 1e-3) -> TrajectoryIKResult:
    """IK along a trajectory x, xd, xdd (T, 6) sampled at ``dt``, from q0 (m, n) near x[0].

    Each sample starts from the prediction of eq. (8), q_k + qd_k dt + qdd_k dt^2/2 (plus an
    extrapolation of the previous samples' prediction errors), and
    iterates to the ``settings`` tolerances; qd and qdd follow from eq. (5) and (7) (exact,
    including the J~^-1-dot term) at the solution.  A sample fails if its largest residual
    exceeds ``fail_tol`` (1e-3 in the reference) or a value is not finite.
    """
    dtype = robot.dh_a.dtype
    x, xd, xdd = (jnp.asarray(v, dtype) for v in (x, xd, xdd))
    if x.ndim != 2 or x.shape[-1] != 6 or x.shape != xd.shape or x.shape != xdd.shape:
        raise ValueError(f"trajectory x, xd, xdd must all have shape (T, 6); got {x.shape}, "
                         f"{xd.shape}, {xdd.shape}")
    if x.shape[0] < 2:
        raise ValueError(f"a trajectory needs at least two samples, got {x.shape[0]}")
    sol = trajectory_ik_soa(robot, x, xd, xdd, S.from_last(jnp.asarray(q0, dtype)), dt,
                            settings, fail_tol)
    return TrajectoryIKResult(S.to_last(sol.q), S.to_last(sol.qd), S.to_last(sol.qdd),
                              sol.phi_max, sol.success, sol.first_failure, sol.iterations)
