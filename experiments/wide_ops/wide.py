"""Wide-op prototype of the corner IK core (issue #48 item 1).

Representation: a 3-vector is one array (3, *B), a 3x3 matrix (3, 3, *B), a leg Jacobian
(6, n, *B), the joint values (n, *B); the batch B = (starts, legs) is trailing and long.
Products are one broadcast multiply + one sum over a leading axis (``mm='bms'``) or
``jnp.einsum`` (``mm='einsum'``).  The leg FK is unrolled over joints (``fk='unroll'``) or a
``lax.scan`` over joints (``fk='scan'``); the Cholesky factorisation of the damped normal
equations is unrolled right-looking with whole-block updates (``chol='unroll'``) or a
``lax.fori_loop`` over masked full-size updates (``chol='fori'``).

Only what the corner IK needs: Phi, dPhi/dq and the LM step of pkmjax.kinematics.ik (same
formulas, same step limits, masks and start selection); the platform pose of the corner is
computed once per solve (it depends on x only).
"""
from __future__ import annotations

import numpy as np
import jax
import jax.numpy as jnp

from pkmjax.kinematics import closure as K
from pkmjax.math import soa as S

OPTS = dict(mm="bms", fk="unroll", chol="unroll", core="wide")


# ----------------------------------------------------------------------------- algebra

def mm(A, B):
    """(i, k, *b) x (k, j, *b) -> (i, j, *b)."""
    if OPTS["mm"] == "einsum":
        return jnp.einsum("ik...,kj...->ij...", A, B)
    return jnp.sum(A[:, :, None] * B[None, :, :], axis=1)


def mtm(A, B):
    """A^T B: (k, i, *b) x (k, j, *b) -> (i, j, *b)."""
    if OPTS["mm"] == "einsum":
        return jnp.einsum("ki...,kj...->ij...", A, B)
    return jnp.sum(A[:, :, None] * B[:, None, :], axis=0)


def cross(a, b):
    """Cross product over the leading axis of (3, *b) arrays."""
    p = lambda v: jnp.concatenate([v[1:], v[:1]], 0)  # (y, z, x)
    q = lambda v: jnp.concatenate([v[2:], v[:2]], 0)  # (z, x, y)
    return p(a) * q(b) - q(a) * p(b)


def wide(t):
    """SoA tuple (nested) -> stacked array, components leading."""
    if isinstance(t, tuple) and isinstance(t[0], tuple):
        return jnp.stack([wide(r) for r in t], 0)
    return jnp.stack(jnp.broadcast_arrays(*t), 0)


def against(v, nb):
    """Append nb unit axes... no: insert unit axes so that (c..., L) broadcasts against
    (c..., S, L): the legs' parameters (…, L) against the batch (S, L)."""
    return v.reshape(v.shape[:-1] + (1,) * nb + v.shape[-1:])


# ----------------------------------------------------------------------------- kinematics

class WLegs:
    """Leg parameters as wide arrays: joint fields (n, 1.., L), base (3, 1.., L), (3, 3, 1.., L)."""

    def __init__(self, lp, nb):
        st = lambda t: against(jnp.stack(t, 0), nb)
        self.ca, self.sa, self.a = st(lp.ca), st(lp.sa), st(lp.a)
        self.theta, self.d, self.offset = st(lp.theta), st(lp.d), st(lp.offset)
        self.revolute_only = all(s is None for s in lp.prismatic)
        if not self.revolute_only:
            z = jnp.zeros_like(lp.ca[0])
            self.pris = st(tuple(z if s is None else s for s in lp.prismatic))
        self.base_pos = against(wide(lp.base_pos), nb)
        self.base_rot = against(wide(lp.base_rot), nb)
        self.n = len(lp.ca)


def joint_values(W: WLegs, q):
    """cos, sin of theta_j and d_j for all joints: (n, *B) each."""
    if W.revolute_only:
        th = W.theta + (q + W.offset)
        return jnp.cos(th), jnp.sin(th), W.d + 0 * q
    qv = q + W.offset
    th = W.theta + (1.0 - W.pris) * qv
    return jnp.cos(th), jnp.sin(th), W.d + W.pris * qv


def _fk_step(R, p, ca, sa, a, ct, st, dj):
    """One modified-DH joint: columns of R Rx(alpha) then Rz(theta) (as legs.leg_frames_soa)."""
    c0, c1, c2 = R[:, 0], R[:, 1], R[:, 2]
    b1 = ca * c1 + sa * c2
    b2 = ca * c2 - sa * c1
    p = p + a * c0 + dj * b2
    n0 = ct * c0 + st * b1
    n1 = ct * b1 - st * c0
    return jnp.stack([n0, n1, b2], 1), p


def leg_frames(W: WLegs, q):
    """Rotations (n, 3, 3, *B) and origins (n, 3, *B) of the joint frames in frame 0."""
    ct, st, dj = joint_values(W, q)
    bshape = q.shape[1:]
    R = jnp.broadcast_to(W.base_rot, (3, 3) + bshape)
    p = jnp.broadcast_to(W.base_pos, (3,) + bshape)
    if OPTS["fk"] == "scan":
        def body(c, xs):
            Rn, pn = _fk_step(*c, *xs)
            return (Rn, pn), (Rn, pn)
        ca = jnp.broadcast_to(W.ca, q.shape)
        sa = jnp.broadcast_to(W.sa, q.shape)
        a = jnp.broadcast_to(W.a, q.shape)
        _, (Rs, ps) = jax.lax.scan(body, (R, p), (ca, sa, a, ct, st, dj))
        return Rs, ps
    Rs, ps = [], []
    for j in range(W.n):
        R, p = _fk_step(R, p, W.ca[j], W.sa[j], W.a[j], ct[j], st[j], dj[j])
        Rs.append(R)
        ps.append(p)
    return jnp.stack(Rs, 0), jnp.stack(ps, 0)


def rot_to_euler_xyz(M):
    b = jnp.arcsin(jnp.clip(M[0, 2], -1.0, 1.0))
    a = jnp.arctan2(-M[1, 2], M[2, 2])
    c = jnp.arctan2(-M[0, 1], M[0, 0])
    return jnp.stack([a, b, c], 0)


def euler_rate_inv(phi, eps=1e-12):
    """T(phi)^-1 (soa.euler_xyz_rate_matrix_inv) as (3, 3, *B)."""
    ca, sa = jnp.cos(phi[0]), jnp.sin(phi[0])
    cb, sb = jnp.cos(phi[1]), jnp.sin(phi[1])
    cb = jnp.where(jnp.abs(cb) < eps, jnp.where(cb < 0, -eps, eps), cb)
    o, z = jnp.ones_like(ca), jnp.zeros_like(ca)
    return jnp.stack([jnp.stack([o, sa * sb / cb, -ca * sb / cb]),
                      jnp.stack([z, ca, sa]),
                      jnp.stack([z, -sa / cb, ca / cb])])


def constraints(W: WLegs, plat, q):
    """(phi (6, *B), Jq (6, n, *B)) at q (n, *B); plat = (rB (3, *B), RB (3, 3, *B))."""
    rB, RB = plat
    Rs, ps = leg_frames(W, q)
    RE, pE = Rs[-1], ps[-1]
    phit = pE - rB
    phir = rot_to_euler_xyz(mtm(RB, RE))
    Z = jnp.moveaxis(Rs[:, :, 2], 0, 1)  # (3, n, *B) joint axes
    P = jnp.moveaxis(ps, 0, 1)
    lin = cross(Z, pE[:, None] - P)
    if W.revolute_only:
        Jv, Jw = lin, Z
    else:
        s = W.pris[None]
        Jv = (1.0 - s) * lin + s * Z
        Jw = (1.0 - s) * Z
    A = mm(euler_rate_inv(phir), jnp.swapaxes(RB, 0, 1))  # T(phi)^-1 R_B^T
    Jq = jnp.concatenate([Jv, mm(A, Jw)], 0)
    return jnp.concatenate([phit, phir], 0), Jq


# ----------------------------------------------------------------------------- LM step

def _cholesky_solve_unrolled(A, g, tiny=1e-300):
    """Right-looking Cholesky of A (n, n, *B) with forward substitution fused in, then back
    substitution; the same operations per entry and in the same order as
    linalg.cholesky_solve for the factor and the forward pass."""
    n = A.shape[0]
    W, r = A, g
    Ls, ds, ys = [], [], []
    for k in range(n):
        d = jnp.sqrt(jnp.maximum(W[0, 0], tiny))
        c = W[1:, 0] * (1.0 / d)  # column k of L below the diagonal
        y = r[0] / d
        ds.append(d)
        ys.append(y)
        Ls.append(c)
        if k < n - 1:
            W = W[1:, 1:] - c[:, None] * c[None, :]
            r = r[1:] - c * y
    # back substitution L^T x = y
    x = [None] * n
    for i in reversed(range(n)):
        s = ys[i]
        for k in range(i + 1, n):
            s = s - Ls[i][k - i - 1] * x[k]
        x[i] = s / ds[i]
    return jnp.stack(x, 0)


def _cholesky_solve_fori(A, g, tiny=1e-300):
    """The same right-looking elimination as a fori_loop over full-size masked updates."""
    n = A.shape[0]
    idx = jnp.arange(n)
    bdim = (1,) * (A.ndim - 2)

    def fwd(k, c):
        W, r, L, dvec, y = c
        d = jnp.sqrt(jnp.maximum(W[k, k], tiny))
        below = (idx > k).reshape((n,) + bdim)
        col = jnp.where(below, W[:, k] * (1.0 / d), 0.0)
        yk = r[k] / d
        W = W - col[:, None] * col[None, :]
        r = r - col * yk
        L = L.at[:, k].set(col)
        return W, r, L, dvec.at[k].set(d), y.at[k].set(yk)

    z = jnp.zeros_like(g)
    _, _, L, dvec, y = jax.lax.fori_loop(0, n, fwd, (A, g, jnp.zeros_like(A), z, z))

    def bwd(t, x):
        i = n - 1 - t
        s = y[i] - jnp.sum(L[:, i] * x, 0)  # x[k] = 0 for k <= i
        return x.at[i].set(s / dvec[i])

    return jax.lax.fori_loop(0, n, bwd, z)


def lm_step(phi, Jq, step_lim, s):
    norm2 = jnp.sum(phi * phi, 0)
    lam = s.mu * norm2 + s.lambda0
    n = Jq.shape[1]
    A = mtm(Jq, Jq) + lam * jnp.eye(n, dtype=phi.dtype).reshape((n, n) + (1,) * (phi.ndim - 1))
    g = -jnp.sum(Jq * phi[:, None], 0)
    solve = _cholesky_solve_fori if OPTS["chol"] == "fori" else _cholesky_solve_unrolled
    dq = solve(A, g)
    ratio = jnp.max(jnp.abs(dq) / step_lim, 0)
    scale = 1.0 / jnp.maximum(ratio, 1.0)
    scale = jnp.where(jnp.isfinite(scale), scale, 0.0)
    return jnp.where(jnp.isfinite(dq), dq * scale, 0.0)


def converged(phi, s):
    et = jnp.max(jnp.abs(phi[:3]), 0)
    er = jnp.max(jnp.abs(phi[3:]), 0)
    return (et <= s.tol_trans) & (er <= s.tol_rot) & jnp.isfinite(et) & jnp.isfinite(er)


def solve(lp, pp, q0, x, limits, s, frozen=None):
    """ik.solve_soa(starts_axis=True) in wide form.  q0 (n, S, L), x 6-tuple of (S,)."""
    nb = q0.ndim - 2  # batch axes besides the legs
    if OPTS["core"] == "none":  # no IK at all: what the stage costs around its solver
        z = jnp.zeros(q0.shape[1:], bool)
        return q0, jnp.zeros((6,) + q0.shape[1:], q0.dtype) + q0[0], z, z.astype(jnp.int32)
    W = WLegs(lp, nb)
    plat = K.platform_pose_soa(pp, x)
    plat = (wide(plat.rB), wide(plat.RB))
    plat = tuple(jnp.broadcast_to(v, v.shape[:-2] + q0.shape[1:]) for v in plat)
    step_lim, lo, hi = (against(jnp.stack(t, 0), nb) for t in limits)
    phi0, J0 = constraints(W, plat, q0)
    conv0 = converged(phi0, s)
    it0 = jnp.zeros(conv0.shape, jnp.int32)
    stopped = jnp.zeros(conv0.shape, bool) if frozen is None else \
        jnp.broadcast_to(jnp.asarray(frozen, bool), conv0.shape)

    def done(conv):
        c = conv.astype(jnp.int32)
        return conv | stopped | ((jnp.cumsum(c, axis=0) - c) > 0)

    def cond(c):
        return (c[-1] < s.max_iter) & ~jnp.all(done(c[3]))

    def body(c):
        q, phi, Jq, conv, its, k = c
        dq = lm_step(phi, Jq, step_lim, s)
        fixed = done(conv)
        qn = jnp.where(fixed, q, jnp.clip(q + dq, lo, hi))
        phin, Jn = constraints(W, plat, qn)
        convn = conv | (converged(phin, s) & ~fixed)
        return qn, phin, Jn, convn, its + (~fixed).astype(jnp.int32), k + 1

    q, phi, _, conv, its, _ = jax.lax.while_loop(
        cond, body, (q0, phi0, J0, conv0, it0, jnp.int32(0)))
    return q, phi, conv, its


def pose_ik(lp, pp, limits, prismatic, starts, x, settings, frozen=None):
    """ik.pose_ik_soa with the wide solver: starts (S, ..., m, n) -> PoseIKResult."""
    from pkmjax.kinematics.ik import PoseIKResult, _wrap
    xs = jnp.broadcast_to(x, (starts.shape[0],) + x.shape)
    q, phi, conv, its = solve(lp, pp, jnp.moveaxis(starts, -1, 0), S.from_last(xs), limits,
                              settings, frozen)
    qa = jnp.moveaxis(q, 0, -1)
    phi = jnp.moveaxis(phi, 0, -1)
    err = jnp.max(jnp.abs(phi), axis=-1)
    err = jnp.where(jnp.isfinite(err), err, jnp.inf)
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


def swarm_corner_ik(robots, corners, keys, st, lim, hopeless):
    """pkmjax.synthesis.swarm.swarm_corner_ik with the wide pose IK."""
    from pkmjax.kinematics.ik import random_joint_values
    from pkmjax.synthesis.checks import corner_failed
    from pkmjax.synthesis.stages import _corner_sweep
    from pkmjax.synthesis.swarm import swarm_legs
    P, m, n = hopeless.shape[0], robots.n_legs, robots.n_joints
    dtype = robots.dh_a.dtype
    lp, pp, limits = swarm_legs(robots, st.corner_ik)
    pris = jnp.asarray(np.tile(robots.prismatic, (P, 1)), dtype)
    to_legs = lambda d: jnp.repeat(d, m)
    per_design = lambda v: v.reshape((P, m) + v.shape[1:])

    def solve_(x, q_prev, k, first, frozen):
        R = st.corner_restarts_first if first else st.corner_restarts
        q0 = jnp.zeros((P * m, n), dtype) if q_prev is None else q_prev
        qr = jax.vmap(lambda r, kk: random_joint_values(r, kk, (R,)))(robots, k)
        qr = jnp.moveaxis(qr, 0, 1).reshape(R, P * m, n)
        starts = jnp.concatenate([q0[None], qr], 0) if R > 0 else q0[None]
        return pose_ik(lp, pp, limits, pris, starts, jnp.asarray(x, dtype), st.corner_ik,
                       to_legs(frozen))

    failed_of = lambda phi: jax.vmap(lambda p: corner_failed(p, lim))(per_design(phi))
    keys_k = jnp.moveaxis(jax.vmap(lambda k: jax.random.split(k, corners.shape[0]))(keys), 0, 1)
    q, phi = _corner_sweep(solve_, failed_of, corners, keys_k, hopeless)
    back = lambda v: jnp.moveaxis(v.reshape((v.shape[0], P, m) + v.shape[2:]), 1, 0)
    return back(q), back(phi)


def swarm_corners(robots, task, lim, st, keys, r_base, r_plf):
    """pkmjax.synthesis.swarm.swarm_corners with the wide corner IK."""
    from pkmjax.synthesis.checks import reach_violations
    from pkmjax.synthesis.stages import corner_stage
    rho1, rho2 = jax.vmap(lambda r, a, b: reach_violations(r, task, a, b))(robots, r_base, r_plf)
    qc, phic = swarm_corner_ik(robots, task.corners, keys, st, lim, (rho1 > 0) | (rho2 > 0))
    return jax.vmap(lambda r, a, b, q, p: corner_stage(r, lim, a, b, q, p))(
        robots, rho1, rho2, qc, phic)
