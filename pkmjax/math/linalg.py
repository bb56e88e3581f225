"""Unrolled elementwise linear algebra for batches of small systems (structure of arrays).

A matrix is a tuple of row tuples of arrays (see :mod:`pkmjax.math.soa`); the batch lives in
the arrays.  The factorisations never divide by zero: a pivot whose magnitude falls
below ``tiny`` is replaced by ``+-tiny`` and reported through the returned ``min_pivot``,
so a singular system yields large but finite numbers plus an honest flag.
"""
from __future__ import annotations

import jax.numpy as jnp


def _guard(p, tiny):
    return jnp.where(jnp.abs(p) < tiny, jnp.where(p < 0, -tiny, tiny), p)


def lu_factor(A, tiny=1e-300):
    """LU factorisation with partial pivoting, P A = L U.

    Args:
      A: n x n nested tuple of arrays (batch shape ``B``).
    Returns:
      (lu, swaps, min_pivot): ``lu`` holds L (unit lower, below the diagonal) and U;
      ``swaps[k][r]`` is a boolean array telling whether rows k and r were exchanged at
      step k (applied in order r = k+1..n-1); ``min_pivot`` (shape ``B``) is the smallest
      |U_kk| before guarding, a singularity indicator.
    """
    n = len(A)
    M = [list(row) for row in A]
    swaps = []
    min_piv = None
    for k in range(n):
        step = []
        # Pairwise tournament down the column: rows are swapped elementwise with where(),
        # which keeps the batch free of gathers.
        for r in range(k + 1, n):
            s = jnp.abs(M[r][k]) > jnp.abs(M[k][k])
            step.append(s)
            for j in range(n):
                mk, mr = M[k][j], M[r][j]
                M[k][j] = jnp.where(s, mr, mk)
                M[r][j] = jnp.where(s, mk, mr)
        swaps.append(step)
        piv = M[k][k]
        min_piv = jnp.abs(piv) if min_piv is None else jnp.minimum(min_piv, jnp.abs(piv))
        piv = _guard(piv, tiny)
        M[k][k] = piv
        inv = 1.0 / piv
        for r in range(k + 1, n):
            f = M[r][k] * inv
            M[r][k] = f
            for j in range(k + 1, n):
                M[r][j] = M[r][j] - f * M[k][j]
    return tuple(tuple(row) for row in M), swaps, min_piv


def _permute(b, swaps):
    b = list(b)
    n = len(b)
    for k in range(n):
        for idx, r in enumerate(range(k + 1, n)):
            s = swaps[k][idx]
            bk, br = b[k], b[r]
            b[k] = jnp.where(s, br, bk)
            b[r] = jnp.where(s, bk, br)
    return b


def _unpermute(b, swaps):
    b = list(b)
    n = len(b)
    for k in reversed(range(n)):
        for idx, r in reversed(list(enumerate(range(k + 1, n)))):
            s = swaps[k][idx]
            bk, br = b[k], b[r]
            b[k] = jnp.where(s, br, bk)
            b[r] = jnp.where(s, bk, br)
    return b


def lu_det_sign(factors):
    """Sign of det(A) (+1 or -1, batch shape ``B``) given ``lu_factor(A)``: the product of
    U's diagonal signs times (-1) per row exchange.  A pivot that ``lu_factor`` guarded keeps
    its sign (an exact zero counts as +), so the sign of a singular matrix is arbitrary;
    its ``min_pivot`` tells."""
    lu, swaps, _ = factors
    sign = jnp.sign(lu[0][0])
    for k in range(1, len(lu)):
        sign = sign * jnp.sign(lu[k][k])
    for step in swaps:
        for s in step:
            sign = jnp.where(s, -sign, sign)
    return sign


def lu_solve(factors, b):
    """Solve A y = b given ``lu_factor(A)``; ``b`` is a tuple of n arrays."""
    lu, swaps, _ = factors
    n = len(lu)
    y = _permute(b, swaps)
    for i in range(n):  # forward substitution with unit L
        for j in range(i):
            y[i] = y[i] - lu[i][j] * y[j]
    for i in reversed(range(n)):  # back substitution with U
        for j in range(i + 1, n):
            y[i] = y[i] - lu[i][j] * y[j]
        y[i] = y[i] / lu[i][i]
    return tuple(y)


def lu_solve_transpose(factors, c):
    """Solve A^T y = c given ``lu_factor(A)`` (P A = L U  =>  A^T = U^T L^T P)."""
    lu, swaps, _ = factors
    n = len(lu)
    z = list(c)
    for i in range(n):  # U^T z = c (lower triangular)
        for j in range(i):
            z[i] = z[i] - lu[j][i] * z[j]
        z[i] = z[i] / lu[i][i]
    for i in reversed(range(n)):  # L^T w = z (unit upper triangular)
        for j in range(i + 1, n):
            z[i] = z[i] - lu[j][i] * z[j]
    return tuple(_unpermute(z, swaps))


def solve(A, b):
    """Convenience: y = A^-1 b by LU with partial pivoting."""
    return lu_solve(lu_factor(A), b)


def cholesky_factor(A, tiny=1e-300):
    """Unrolled Cholesky factorisation A = L L^T of a symmetric positive definite A (n x n
    nested tuple of arrays): L as a lower-triangular nested list (None above the diagonal).
    Non-positive diagonal entries (round-off on a singular matrix) are floored at ``tiny``."""
    n = len(A)
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        s = A[j][j]
        for k in range(j):
            s = s - L[j][k] * L[j][k]
        d = jnp.sqrt(jnp.maximum(s, tiny))
        L[j][j] = d
        inv = 1.0 / d
        for i in range(j + 1, n):
            s = A[i][j]
            for k in range(j):
                s = s - L[i][k] * L[j][k]
            L[i][j] = s * inv
    return L


def cholesky_solve_factored(L, b):
    """y = A^-1 b from the factor L of :func:`cholesky_factor` (b: n-tuple of arrays)."""
    n = len(L)
    y = list(b)
    for i in range(n):
        for k in range(i):
            y[i] = y[i] - L[i][k] * y[k]
        y[i] = y[i] / L[i][i]
    for i in reversed(range(n)):
        for k in range(i + 1, n):
            y[i] = y[i] - L[k][i] * y[k]
        y[i] = y[i] / L[i][i]
    return tuple(y)


def cholesky_solve(A, b, tiny=1e-300):
    """Solve A y = b for symmetric positive definite A by an unrolled Cholesky factorisation
    (:func:`cholesky_factor`, :func:`cholesky_solve_factored`)."""
    return cholesky_solve_factored(cholesky_factor(A, tiny), b)


def matvec(A, x):
    return tuple(sum(A[i][k] * x[k] for k in range(len(x))) for i in range(len(A)))


def matTvec(A, x):
    return tuple(sum(A[k][i] * x[k] for k in range(len(x))) for i in range(len(A[0])))
