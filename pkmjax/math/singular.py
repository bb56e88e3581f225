"""Singular values of batches of small matrices without LAPACK: one-sided Jacobi.

The condition number of stage 9 is taken of every sample's 6 x 6 J^-1, about a hundred
thousand matrices per generation.  LAPACK's batched SVD does this well, but on jaxlib's CPU
runtime two LAPACK SVDs executing at the same time (two devices, two branches of one
program, two threads) can hang for good, which rules out sharding a generation over forced
CPU devices (BENCHMARKS.md, "Forced CPU devices").  This module needs no LAPACK call.

Method (Hestenes' one-sided Jacobi): rotate pairs of columns of A until every pair is
orthogonal; then A V = U diag(sigma) with the column norms as the singular values.  Working
on A itself, not on A^T A, keeps the small singular values to high relative accuracy, so a
condition number of 1e12 is still resolved.  The pairs are swept in round-robin order: every
round rotates the disjoint pairs (0, 1), (2, 3), ... and then permutes the columns, so that
``k - 1`` rounds (k even) visit every pair once.  The loop body is one sweep (k (k - 1) / 2
rotations of column arrays over the batch axis); a ``while_loop`` over sweeps stops when a
sweep found every pair of every matrix of the batch orthogonal to ``tol`` (quadratic
convergence: 4-6 sweeps for 6 x 6 in float64), at the latest after ``max_sweeps``.

Cost (BENCHMARKS.md, "Condition number without LAPACK"): on the CPU with XLA's fusion off a
6 x 6 matrix takes about 1.5x LAPACK's time, since every array operation of the sweep goes
through memory; what it buys is a generation that runs on several devices at once.

A matrix is a tuple of row tuples of arrays (:mod:`pkmjax.math.soa`); the batch lives in the
arrays and may have any shape.  Everything stays finite for finite input: zero columns and
exactly orthogonal pairs are not rotated, a singular matrix gives a zero singular value.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["round_robin", "condition_cap", "singular_values_soa", "condition_number_soa",
           "condition_number_smooth_soa", "crosses_singularity", "CONDITION_METHODS"]


def round_robin(k: int):
    """The round-robin schedule of ``k`` columns (k even): the column permutation ``perm``
    applied after each round (new position p holds the old position perm[p]), such that
    rotating the position pairs (0, 1), (2, 3), ... in k - 1 consecutive rounds meets every
    pair of columns exactly once (the circle method: position 0 fixed, the others shift)."""
    if k < 2 or k % 2:
        raise ValueError(f"round_robin needs an even number of columns >= 2, got {k}")
    # circle method on "seats": top row seats 0..h-1, bottom row h..k-1 reversed;
    # position 2i holds top seat i, position 2i+1 the bottom seat facing it
    h = k // 2
    seat_of_pos = [s for i in range(h) for s in (i, k - 1 - i)]
    pos_of_seat = {s: p for p, s in enumerate(seat_of_pos)}
    # one step of the circle: seat 0 stays, every other seat s moves to s + 1 (k-1 -> 1)
    nxt = lambda s: s if s == 0 else (1 if s == k - 1 else s + 1)
    return tuple(pos_of_seat[next(t for t in range(k) if nxt(t) == s)] for s in seat_of_pos)


def _rotation(alpha, beta, gamma):
    """(c, s, t) of the Jacobi rotation that makes two columns with squared norms alpha,
    beta and inner product gamma orthogonal: t = tan(theta) = 2 gamma / (d + sign(d) r),
    d = beta - alpha, r = sqrt(d^2 + 4 gamma^2) (the smaller angle; 45 deg for d = 0; no
    rotation for gamma = d = 0)."""
    d, g2 = beta - alpha, gamma + gamma
    den = d + jnp.copysign(jnp.sqrt(d * d + g2 * g2), d)
    zero = den == 0
    t = jnp.where(zero, 0.0, g2 / jnp.where(zero, 1.0, den))
    c = jax.lax.rsqrt(1.0 + t * t)
    return c, c * t, t


def _jacobi(A, with_vectors: bool, tol=None, max_sweeps: int = 12):
    """(U, V): A V = U with orthogonal columns, U a tuple of k column arrays (rows, ...) and,
    with ``with_vectors``, V a tuple of k column arrays (k, ...), else None.

    Columns are arrays (rows, ...) rather than tuples of rows: a rotation is then a handful
    of array operations, which matters where XLA's fusion is off (pkmjax.backend.compile)."""
    rows, k = len(A), len(A[0])
    if rows < k:
        raise ValueError(f"one-sided Jacobi needs rows >= columns, got a {rows} x {k} matrix; "
                         "pass its transpose")
    dtype = jnp.result_type(A[0][0])
    # relative off-diagonals below sqrt(eps) change the singular values by less than eps
    # (the error is quadratic in them), and the sweep that finds them reduces them further
    tol = jnp.sqrt(jnp.finfo(dtype).eps) if tol is None else tol
    tol2 = tol * tol
    U = [jnp.stack([A[r][c] for r in range(rows)]) for c in range(k)]
    V = None
    if with_vectors:
        eye = [jnp.full_like(A[0][0], float(r == c)) for r in range(k) for c in range(k)]
        V = [jnp.stack([eye[r * k + c] for r in range(k)]) for c in range(k)]
    # odd k: a zero padding column at position 0, which the circle method never moves; its
    # pairs are skipped (a "bye")
    pad = k % 2
    if pad:
        U = [jnp.zeros_like(U[0])] + U
        V = None if V is None else [jnp.zeros_like(V[0])] + V
    kk = len(U)
    perm = round_robin(kk)
    dot = lambda p, q: jnp.sum(p * q, axis=0)

    def body(c):
        i, U, V, _ = c
        U, V = list(U), None if V is None else list(V)
        N = [dot(u, u) for u in U]  # squared column norms, updated by the rotations
        rotated = jnp.zeros(N[0].shape, bool)  # a pair not yet orthogonal to tol (per matrix)
        for _ in range(kk - 1):  # one sweep: the loop carry is read and written once
            for p in range(2 * pad, kk, 2):
                q = p + 1
                gamma = dot(U[p], U[q])
                cs, sn, t = _rotation(N[p], N[q], gamma)
                rotated = rotated | (gamma * gamma > tol2 * (N[p] * N[q]))
                cs_, sn_ = cs[None], sn[None]
                U[p], U[q] = cs_ * U[p] - sn_ * U[q], sn_ * U[p] + cs_ * U[q]
                if V is not None:
                    V[p], V[q] = cs_ * V[p] - sn_ * V[q], sn_ * V[p] + cs_ * V[q]
                tg = t * gamma
                N[p], N[q] = N[p] - tg, N[q] + tg
            U, N = [U[perm[j]] for j in range(kk)], [N[perm[j]] for j in range(kk)]
            V = None if V is None else [V[perm[j]] for j in range(kk)]
        # converged: no pair of any matrix had |gamma| > tol sqrt(alpha beta) in this sweep
        # (NaN compares False: a non-finite matrix neither holds the batch back nor ends it)
        return i + 1, tuple(U), None if V is None else tuple(V), ~jnp.any(rotated)

    init = (jnp.zeros((), jnp.int32), tuple(U), None if V is None else tuple(V),
            jnp.zeros((), bool))
    _, U, V, _ = jax.lax.while_loop(lambda c: (~c[3]) & (c[0] < max_sweeps), body, init)
    return U[pad:], None if V is None else V[pad:]


def singular_values_soa(A, tol=None, max_sweeps: int = 12):
    """Singular values of the rows x k matrices A (nested row tuples, rows >= k).

    Args:
      A: tuple of ``rows`` tuples of ``k`` arrays, batch shape (...).
      tol: convergence threshold on |a_p . a_q| / (|a_p| |a_q|) over all column pairs
        (default sqrt(eps) of the dtype: the singular values' error is quadratic in it).
      max_sweeps: the most sweeps over all pairs.

    Returns:
      tuple of k arrays (...): the singular values, unsorted.
    """
    U, _ = _jacobi(A, False, tol, max_sweeps)
    return tuple(jnp.sqrt(jnp.sum(u * u, axis=0)) for u in U)


def _extremes(sq):
    smax, smin = sq[0], sq[0]
    for s in sq[1:]:
        smax, smin = jnp.maximum(smax, s), jnp.minimum(smin, s)
    return smax, smin


def condition_cap(dtype) -> float:
    """The value standing for an infinite condition number: 1e300 in float64, a large
    finite number in lower precision."""
    return min(1e300, float(jnp.finfo(dtype).max) * 1e-8)


def _ratio(lmax, lmin):
    """sqrt(lmax / lmin) of squared singular values, in [1, cap], finite."""
    cap = condition_cap(jnp.result_type(lmax))
    smin = jnp.sqrt(jnp.maximum(lmin, 0.0))
    c = jnp.sqrt(lmax) / jnp.where(smin > 0, smin, 1.0)
    return jnp.where(jnp.isfinite(c) & (smin > 0), jnp.clip(c, 1.0, cap), cap)


def _oriented(A):
    rows, k = len(A), len(A[0])
    return A if rows >= k else tuple(tuple(A[r][c] for r in range(rows)) for c in range(k))


CONDITION_METHODS = ("auto", "jacobi", "svd")


def condition_number_soa(A, tol=None, max_sweeps: int = 12, method: str = "auto"):
    """2-norm condition number sigma_max / sigma_min of the matrices A (nested row tuples,
    batch (...)), in [1, 1e300]: singular (and non-finite) matrices give 1e300
    (:func:`condition_cap` below float64).  For the
    stage decision cond > 1e3 and the ladder's value above it; not differentiable (use
    :func:`condition_number_smooth_soa`).

    ``method``: ``"jacobi"`` (this module's, no LAPACK), ``"svd"`` (``jnp.linalg.svd``:
    cuSOLVER's batched SVD on a GPU) or ``"auto"``: Jacobi on the CPU, where LAPACK's SVD
    rules out several devices (module doc), the library SVD on other backends."""
    if method not in CONDITION_METHODS:
        raise ValueError(f"method {method!r}: use one of {', '.join(CONDITION_METHODS)}")
    if method == "svd" or (method == "auto" and jax.default_backend() != "cpu"):
        M = jnp.stack([jnp.stack(jnp.broadcast_arrays(*row), -1) for row in A], -2)
        s = jnp.linalg.svd(M, compute_uv=False)  # (..., min(r, k)), descending
        return _ratio(s[..., 0] ** 2, s[..., -1] ** 2)
    U, _ = _jacobi(_oriented(A), False, tol, max_sweeps)
    return _ratio(*_extremes([jnp.sum(u * u, axis=0) for u in U]))


def crosses_singularity(det_sign, solved=None):
    """Whether a path of square matrices sampled along its first axis passes a singularity
    between two samples: the sign of the determinant, det_sign (T, ...), changes between
    neighbouring samples, so det passes zero between them however well-conditioned the
    samples are.  ``solved`` (T, ...) bool: only pairs of solved samples count (default:
    all).  Returns (...) bool."""
    flip = det_sign[1:] * det_sign[:-1] < 0
    if solved is not None:
        flip = flip & solved[1:] & solved[:-1]
    return jnp.any(flip, axis=0)


def condition_number_smooth_soa(A, tiny=None, tol=None, max_sweeps: int = 12):
    """cond_2 of the matrices A (nested row tuples, batch (...)) with a gradient that stays
    finite when singular values repeat (symmetric robots at symmetric poses have pairs).

    The extreme squared singular values are Rayleigh quotients |A v|^2 at the right singular
    vectors v of a stopped-gradient Jacobi SVD: their derivative is exact for simple
    extreme values (Hellmann-Feynman) and a valid one-sided derivative for repeated ones,
    and no 1/(s_i^2 - s_j^2) term of the SVD's derivative appears."""
    A = _oriented(A)
    if tiny is None:  # 1e-300 in float64, the smallest normal number in lower precision
        tiny = max(1e-300, float(jnp.finfo(jnp.result_type(A[0][0])).tiny))
    U, V = _jacobi(jax.lax.stop_gradient(A), True, tol, max_sweeps)
    sq = [jnp.sum(u * u, axis=0) for u in U]
    lmax_s, lmin_s = _extremes(sq)
    # the columns holding the largest and the smallest value (first of ties), as weights
    pick = lambda target: _first_match(sq, target)
    wmax, wmin = pick(lmax_s), pick(lmin_s)
    rows, k = len(A), len(A[0])
    v_of = lambda w: tuple(sum(wi * V[i][r] for i, wi in enumerate(w)) for r in range(k))
    # (V[i] is column i as an array (k, ...): V[i][r] its entry r)
    Av2 = lambda v: sum(sum(A[r][c] * v[c] for c in range(k)) ** 2 for r in range(rows))
    lmax, lmin = Av2(v_of(wmax)), Av2(v_of(wmin))
    return jnp.sqrt(jnp.maximum(lmax, tiny) / jnp.maximum(lmin, tiny * 1e-8 + lmax * 1e-300))


def _first_match(values, target):
    """One-hot weights (tuple of arrays) of the first entry of ``values`` equal to target."""
    found = jnp.zeros(jnp.shape(target), bool)
    out = []
    for v in values:
        hit = (v == target) & ~found
        out.append(hit.astype(jnp.result_type(v)))
        found = found | hit
    return tuple(out)
