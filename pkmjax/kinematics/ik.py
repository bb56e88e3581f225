"""Inverse kinematics on the full constraints at poses (Sec. 2.1); along trajectories (eq. 8)
in :mod:`pkmjax.kinematics.ik_trajectory`.

Every leg is solved independently (dPhi/dq is block diagonal) by a damped Newton /
Levenberg-Marquardt iteration

    (Phi_q^T Phi_q + lambda I) dq = -Phi_q^T Phi,   lambda = mu |Phi|^2 + lambda_0,

whose damping vanishes quadratically at a solution (so the last steps are Newton steps) and
keeps singular Jacobians finite.  The step is scaled down uniformly so that no revolute
joint moves more than ``max_step_rev`` and no prismatic joint more than a fraction of the
leg's size per iteration.  All legs, poses and designs of a batch iterate together in one
``lax.while_loop`` with per-element convergence masks; the loop ends when all converged or
at ``max_iter``.  Outputs are always finite: failure is reported through flags.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pkmjax.kinematics import closure as K
from pkmjax.kinematics.legs import leg_params
from pkmjax.math import linalg
from pkmjax.math import random as rnd
from pkmjax.math import soa as S
from pkmjax.model.robot import ParallelRobot


class IKSettings(NamedTuple):
    max_iter: int = 50
    tol_trans: float = 1e-10  # m, max abs translational residual
    tol_rot: float = 1e-10  # rad
    mu: float = 1.0
    lambda0: float = 1e-12
    max_step_rev: float = 0.5  # rad per iteration
    max_step_pris: float = 0.25  # fraction of the leg reach per iteration


class PoseIKResult(NamedTuple):
    """q (..., m, n), phi (..., m, 6), success (..., m) per leg, iterations (..., m)."""
    q: jax.Array
    phi: jax.Array
    success: jax.Array
    iterations: jax.Array

    @property
    def pose_success(self):
        """(...,): all legs of the pose converged."""
        return jnp.all(self.success, axis=-1)


def leg_reach(robot: ParallelRobot):
    """Sum of the constant link offsets of each leg, (m,): a length scale for step limits."""
    return jnp.sum(jnp.sqrt(robot.dh_a**2 + robot.dh_d**2), axis=-1)


def leg_scale(robot: ParallelRobot):
    """Length scale of each leg for the prismatic steps and starts, (m,): its reach plus its
    base point's distance from the base origin, at least a tenth of the largest leg's (a leg
    at the origin without DH lengths, e.g. a planar 3-RPR's, would otherwise not move)."""
    s = leg_reach(robot) + jnp.sqrt(jnp.sum(robot.base_pos**2, -1))
    return jnp.maximum(s, 0.1 * jnp.max(s, axis=-1, keepdims=True))


def _step_limits(robot: ParallelRobot, settings: IKSettings):
    reach = leg_scale(robot) + 1e-3
    pris = jnp.asarray(robot.prismatic, dtype=robot.dh_a.dtype)
    lim = pris * settings.max_step_pris * reach[:, None] + (1 - pris) * settings.max_step_rev
    # prismatic joints are projected onto their limits (keeps e.g. a leg length positive);
    # revolute joints are periodic and left free
    big = jnp.asarray(jnp.finfo(robot.dh_a.dtype).max / 4, robot.dh_a.dtype)
    lo = jnp.where(pris > 0, robot.q_min, -big)
    hi = jnp.where(pris > 0, robot.q_max, big)
    cols = lambda v: tuple(v[:, j] for j in range(robot.n_joints))
    return cols(lim), cols(lo), cols(hi)


# The tolerances never go below this many units of the working precision's epsilon: a
# float32 residual of a metre-sized robot rounds at about 1e-7 m, so a 1e-9 m tolerance
# would let no start converge and the choice among the starts would fall to chance.  In
# float64 the floor (1.4e-14) lies far below every tolerance in use.
TOLERANCE_FLOOR_EPS = 64


def _converged(phi, s: IKSettings):
    et = jnp.maximum(jnp.maximum(jnp.abs(phi[0]), jnp.abs(phi[1])), jnp.abs(phi[2]))
    er = jnp.maximum(jnp.maximum(jnp.abs(phi[3]), jnp.abs(phi[4])), jnp.abs(phi[5]))
    floor = TOLERANCE_FLOOR_EPS * float(jnp.finfo(et.dtype).eps)
    ok = (et <= max(s.tol_trans, floor)) & (er <= max(s.tol_rot, floor))
    return ok & jnp.isfinite(et) & jnp.isfinite(er)


def lm_step_soa(ev: K.ConstraintEval, limits, s: IKSettings):
    """One damped Newton step dq (tuple over joints) from an evaluation of the constraints."""
    Jq, phi = ev.phi_q, ev.phi
    n = len(Jq[0])
    norm2 = sum(p * p for p in phi)
    lam = s.mu * norm2 + s.lambda0
    A = tuple(tuple(sum(Jq[k][i] * Jq[k][j] for k in range(6)) + (lam if i == j else 0.0)
                    for j in range(n)) for i in range(n))
    g = tuple(-sum(Jq[k][i] * phi[k] for k in range(6)) for i in range(n))
    dq = linalg.cholesky_solve(A, g)
    ratio = None
    for j in range(n):
        r = jnp.abs(dq[j]) / limits[j]
        ratio = r if ratio is None else jnp.maximum(ratio, r)
    scale = 1.0 / jnp.maximum(ratio, 1.0)
    scale = jnp.where(jnp.isfinite(scale), scale, 0.0)
    return tuple(jnp.where(jnp.isfinite(d), d * scale, 0.0) for d in dq)


def solve_soa(lp, pp, q0, x, limits, s: IKSettings, frozen=None, starts_axis: bool = False):
    """Batched LM solve.  q0: tuple over joints of (..., m); x: 6-tuple of (...,);
    limits: (step limits, lower, upper) tuples over joints of (m,) from ``_step_limits``.

    ``frozen`` (bool, broadcastable to (..., m)): elements that are not iterated (their
    result is q0).  ``starts_axis``: the leading batch axis enumerates alternative starts of
    the same problem, of which the caller keeps the first converged one; a start then stops
    iterating as soon as an earlier start of the same element has converged (it can no longer
    be chosen, so the chosen solution is the same as with every start iterating to the end).

    Returns (q, ev, converged (..., m), iterations (..., m))."""
    ev0 = K.evaluate_constraints_soa(lp, pp, q0, x)
    conv0 = _converged(ev0.phi, s)
    it0 = jnp.zeros(conv0.shape, jnp.int32)
    stopped = jnp.zeros(conv0.shape, bool) if frozen is None else \
        jnp.broadcast_to(jnp.asarray(frozen, bool), conv0.shape)

    def done(conv):
        d = conv | stopped
        if starts_axis:
            c = conv.astype(jnp.int32)
            d = d | ((jnp.cumsum(c, axis=0) - c) > 0)  # an earlier start has converged
        return d

    def cond(c):
        _, _, conv, _, k = c
        return (k < s.max_iter) & ~jnp.all(done(conv))

    def body(c):
        q, ev, conv, its, k = c
        step_lim, lo, hi = limits
        dq = lm_step_soa(ev, step_lim, s)
        fixed = done(conv)
        qn = tuple(jnp.where(fixed, qj, jnp.clip(qj + dj, l, h))
                   for qj, dj, l, h in zip(q, dq, lo, hi))
        evn = K.evaluate_constraints_soa(lp, pp, qn, x)
        # a converged element does not move, so it stays converged
        convn = conv | (_converged(evn.phi, s) & ~fixed)
        return qn, evn, convn, its + (~fixed).astype(jnp.int32), k + 1

    q, ev, conv, its, _ = jax.lax.while_loop(cond, body, (q0, ev0, conv0, it0, jnp.int32(0)))
    return q, ev, conv, its


def _wrap(q, pris):
    """Revolute joint values into (-pi, pi]."""
    return q - (1 - pris) * 2 * jnp.pi * jnp.round(q / (2 * jnp.pi))


def random_joint_values(robot: ParallelRobot, key, shape):
    """Uniform joint values within the limits, shape (*shape, m, n).  Prismatic joints are
    drawn from [q_min, q_min + 2 scale] (:func:`leg_scale`) where the upper limit is much
    larger."""
    pris = jnp.asarray(robot.prismatic, dtype=robot.dh_a.dtype)
    reach = leg_scale(robot)[:, None]
    lo = jnp.maximum(robot.q_min, -jnp.pi * (1 - pris) - 1e9 * pris)
    hi = jnp.minimum(robot.q_max, jnp.pi * (1 - pris) + pris * (robot.q_min + 2 * reach))
    # the same draws in every precision, so float32 starts land in float64's assembly modes
    u = rnd.uniform(key, tuple(shape) + lo.shape, lo.dtype)
    return lo + u * (hi - lo)


def pose_ik(robot: ParallelRobot, x, q0=None, key=None, n_restarts: int = 0,
            settings: IKSettings = IKSettings(), frozen=None) -> PoseIKResult:
    """IK at poses x (..., 6) from initial values q0 (..., m, n) (default: zeros).

    With ``n_restarts`` > 0 and a ``key``, each leg is additionally started from that many
    random joint values; per leg the first converged start is kept (the given q0 first),
    otherwise the start with the smallest residual.  A start stops iterating once an earlier
    start of its leg has converged (it could no longer be chosen).  Revolute results are
    wrapped to (-pi, pi].  ``frozen`` (bool, broadcastable to the pose batch): poses that are
    not iterated (their result is the best of the starts as given).
    """
    x = jnp.asarray(x, dtype=robot.dh_a.dtype)
    batch = x.shape[:-1]
    m, n = robot.n_legs, robot.n_joints
    if q0 is None:
        q0 = jnp.zeros(batch + (m, n), x.dtype)
    q0 = jnp.broadcast_to(jnp.asarray(q0, x.dtype), batch + (m, n))
    if n_restarts > 0:
        if key is None:
            raise ValueError("pose_ik with n_restarts > 0 needs a jax.random key")
        qr = random_joint_values(robot, key, (n_restarts,) + batch)
        starts = jnp.concatenate([q0[None], qr], axis=0)
    else:
        starts = q0[None]
    if frozen is not None:
        frozen = jnp.asarray(frozen)[..., None]  # broadcast over legs
    return pose_ik_soa(leg_params(robot), K.platform_params(robot),
                       _step_limits(robot, settings), jnp.asarray(robot.prismatic, x.dtype),
                       starts, x, settings, frozen)


def pose_ik_soa(lp, pp, limits, prismatic, starts, x, settings: IKSettings,
                frozen=None) -> PoseIKResult:
    """Core of :func:`pose_ik` on leg parameters: lp, pp, limits (``_step_limits``) and
    prismatic (m, n) for a leg axis of any length m (the fitness passes a whole swarm's legs
    as one axis), starts (S, ..., m, n) (the first start first), x (..., 6), frozen
    broadcastable to (..., m)."""
    xs = jnp.broadcast_to(x, (starts.shape[0],) + x.shape)
    q, ev, conv, its = solve_soa(lp, pp, S.from_last(starts), S.from_last(xs), limits,
                                 settings, frozen, starts_axis=True)
    qa = S.to_last(q)
    phi = S.to_last(ev.phi)
    err = jnp.max(jnp.abs(phi), axis=-1)
    err = jnp.where(jnp.isfinite(err), err, jnp.inf)
    # choose per leg: the first converged start (q0 first), else the smallest residual
    R = starts.shape[0]
    order = jnp.arange(R, dtype=err.dtype).reshape((R,) + (1,) * (err.ndim - 1))
    score = jnp.where(conv, order - R, err)
    best = jnp.argmin(score, axis=0)
    take = lambda v: jnp.take_along_axis(v, best[None, ..., None], axis=0)[0]
    q_best = _wrap(take(qa), prismatic)
    q_best = jnp.where(jnp.isfinite(q_best), q_best, 0.0)
    phi_best = take(phi)
    phi_best = jnp.where(jnp.isfinite(phi_best), phi_best, 1e6)
    conv_best = jnp.take_along_axis(conv, best[None], axis=0)[0]
    its_best = jnp.take_along_axis(its, best[None], axis=0)[0]
    return PoseIKResult(q_best, phi_best, conv_best, its_best)
