"""Pareto dominance with constraints, non-dominated ranks, crowding, a fixed-size archive and
the quality indicators of a front (hypervolume, IGD), in pure JAX.

Every objective is minimised.  A point carries its objective vector f (k,) and a constraint
violation v >= 0 (0: feasible).  Deb's constrained domination (Deb et al. 2002, NSGA-II,
Sec. VI) orders points as: a feasible point dominates every infeasible one; of two infeasible
points the one with the smaller violation dominates; of two feasible points, a dominates b
when a is nowhere worse and somewhere better (Pareto dominance).  For a synthesis the
violation is the hierarchical ladder's fitness of an invalid design (how far it got), so
infeasible designs are ranked by their stage.

Sets are fixed-size arrays with a boolean ``mask`` of the entries in use, so nothing changes
shape (and nothing recompiles) as a front grows.  All pairwise operations are O(N^2) on N
points: N is a population plus an archive, a few hundred.

Shapes: ``N`` points, ``k`` objectives, ``n`` design variables, ``A`` archive slots.
"""
from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

__all__ = [
    "dominance_matrix", "pareto_ranks", "crowding_distance", "Archive", "archive_init",
    "archive_update", "hypervolume", "igd", "first_front",
]


def dominance_matrix(f, v=None, mask=None):
    """D[i, j] = point i dominates point j under constrained domination.

    Args:
        f: (N, k) objective values.
        v: (N,) constraint violations (>= 0, 0 feasible); None: every point feasible.
        mask: (N,) bool, points in use; None: all.  A masked-out point dominates nothing and is
            dominated by nothing.

    Returns:
        (N, N) bool.
    """
    f = jnp.asarray(f)
    N = f.shape[0]
    v = jnp.zeros((N,), f.dtype) if v is None else jnp.asarray(v, f.dtype)
    mask = jnp.ones((N,), bool) if mask is None else jnp.asarray(mask, bool)
    le = jnp.all(f[:, None, :] <= f[None, :, :], axis=-1)
    lt = jnp.any(f[:, None, :] < f[None, :, :], axis=-1)
    feas = v <= 0
    fi, fj = feas[:, None], feas[None, :]
    d = jnp.where(fi & fj, le & lt,
                  jnp.where(fi & ~fj, True,
                            jnp.where(~fi & ~fj, v[:, None] < v[None, :], False)))
    return d & mask[:, None] & mask[None, :]


def pareto_ranks(f, v=None, mask=None):
    """Non-dominated rank of every point (0: the first front), by repeatedly peeling off the
    points no remaining point dominates (the fronts of Deb's fast non-dominated sort).

    Args: as :func:`dominance_matrix`.

    Returns:
        (N,) int32 ranks; masked-out points get N.
    """
    f = jnp.asarray(f)
    N = f.shape[0]
    mask = jnp.ones((N,), bool) if mask is None else jnp.asarray(mask, bool)
    d = dominance_matrix(f, v, mask)

    def cond(carry):
        return jnp.any(carry[1])

    def body(carry):
        rank, remaining, r = carry
        dominated = jnp.any(d & remaining[:, None], axis=0)
        front = remaining & ~dominated
        return jnp.where(front, r, rank), remaining & ~front, r + 1

    rank0 = jnp.full((N,), N, jnp.int32)
    rank, _, _ = jax.lax.while_loop(cond, body, (rank0, mask, jnp.asarray(0, jnp.int32)))
    return rank


def crowding_distance(f, rank, mask=None):
    """NSGA-II crowding distance of every point within its front (Deb et al. 2002, Sec. III-B):
    the sum over objectives of the gap between its two neighbours along that objective,
    divided by the front's range of it; the extreme points of a front get +inf.

    Args:
        f: (N, k) objective values.
        rank: (N,) int front of every point (:func:`pareto_ranks`).
        mask: (N,) bool, points in use; masked-out points get 0.

    Returns:
        (N,) crowding distances.
    """
    f = jnp.asarray(f)
    N, k = f.shape
    mask = jnp.ones((N,), bool) if mask is None else jnp.asarray(mask, bool)
    same = (rank[:, None] == rank[None, :]) & mask[None, :]
    inf = jnp.asarray(jnp.inf, f.dtype)
    dist = jnp.zeros((N,), f.dtype)
    for m in range(k):
        fm = f[:, m]
        fmax = jnp.max(jnp.where(same, fm[None, :], -inf), axis=1)
        fmin = jnp.min(jnp.where(same, fm[None, :], inf), axis=1)
        span = fmax - fmin
        order = jnp.lexsort((fm, jnp.where(mask, rank, N)))
        rs, fs = rank[order], fm[order]
        prev_same = jnp.concatenate([jnp.array([False]), rs[1:] == rs[:-1]])
        next_same = jnp.concatenate([rs[1:] == rs[:-1], jnp.array([False])])
        gap = jnp.concatenate([fs[1:], fs[-1:]]) - jnp.concatenate([fs[:1], fs[:-1]])
        inner = prev_same & next_same
        span_s = span[order]
        contrib = jnp.where(inner, jnp.where(span_s > 0, gap / jnp.where(span_s > 0, span_s, 1.0),
                                             0.0), inf)
        dist = dist + jnp.zeros((N,), f.dtype).at[order].set(contrib)
    return jnp.where(mask, dist, 0.0)


def first_front(f, v=None, mask=None):
    """(N,) bool: the points in use that no point dominates (rank 0)."""
    mask = jnp.ones((jnp.shape(f)[0],), bool) if mask is None else jnp.asarray(mask, bool)
    return mask & ~jnp.any(dominance_matrix(f, v, mask), axis=0)


class Archive(NamedTuple):
    """A fixed-size set of mutually non-dominated points (a pytree).

    Attributes:
        x: (A, n) design points.
        f: (A, k) their objective values.
        v: (A,) their constraint violations.
        mask: (A,) bool, slots in use.
        aux: None, or a pytree of per-point data (leading axis A) kept with the points (e.g.
            a design's diagnostics).
    """

    x: jax.Array
    f: jax.Array
    v: jax.Array
    mask: jax.Array
    aux: Any = None


def archive_init(size: int, n_dims: int, n_objectives: int, dtype=None, aux=None) -> Archive:
    """An empty archive of ``size`` slots; ``aux``: None or a pytree of one point's data
    (shapes and dtypes; stored as zeros with a leading axis of ``size``)."""
    dtype = jnp.result_type(float) if dtype is None else dtype
    aux = jax.tree.map(lambda a: jnp.zeros((size,) + tuple(a.shape), a.dtype), aux)
    return Archive(jnp.zeros((size, n_dims), dtype), jnp.full((size, n_objectives), jnp.inf, dtype),
                   jnp.full((size,), jnp.inf, dtype), jnp.zeros((size,), bool), aux)


def _duplicates(f, mask):
    """(N,) bool: points whose objective vector equals that of an earlier point in use."""
    N = f.shape[0]
    eq = jnp.all(f[:, None, :] == f[None, :, :], axis=-1) & mask[None, :]
    earlier = jnp.arange(N)[None, :] < jnp.arange(N)[:, None]
    return jnp.any(eq & earlier, axis=1)


def archive_update(archive: Archive, x, f, v, crowding=None, aux=None) -> Archive:
    """Merge points into the archive: keep the non-dominated points of archive + new ones
    (constrained domination, objective-space duplicates dropped), and where more than A remain,
    the A least crowded.

    Args:
        archive: the current :class:`Archive` (A slots).
        x: (P, n) new points; f: (P, k) their objectives; v: (P,) their violations.
        crowding: optional ``crowding(f (N, k), mask (N,)) -> (N,)`` density where larger means
            more crowded (MOPSO's grid counts); default: minus the crowding distance.
        aux: the new points' data (leading axis P) where the archive keeps ``aux``.

    Returns:
        The updated :class:`Archive`; a feasible point is never displaced by an infeasible
        one (an infeasible point enters only while no feasible point exists).
    """
    A = archive.mask.shape[0]
    xs = jnp.concatenate([archive.x, jnp.asarray(x, archive.x.dtype)])
    fs = jnp.concatenate([archive.f, jnp.asarray(f, archive.f.dtype)])
    vs = jnp.concatenate([archive.v, jnp.asarray(v, archive.v.dtype)])
    ok = jnp.all(jnp.isfinite(fs), axis=1) & jnp.isfinite(vs)
    mask = jnp.concatenate([archive.mask, jnp.ones((xs.shape[0] - A,), bool)]) & ok
    mask = mask & ~_duplicates(fs, mask)
    keep = first_front(fs, vs, mask)
    if crowding is None:
        density = -crowding_distance(fs, jnp.where(keep, 0, 1), keep)
    else:
        density = crowding(fs, keep)
    # kept points first, least crowded first; ties keep the earlier (archive) entry
    order = jnp.lexsort((density, ~keep))[:A]
    kept_aux = None
    if archive.aux is not None:
        if aux is None:
            raise ValueError("this archive keeps aux: pass the new points' aux")
        kept_aux = jax.tree.map(lambda a, b: jnp.concatenate([a, b.astype(a.dtype)])[order],
                                archive.aux, aux)
    return Archive(xs[order], fs[order], vs[order], keep[order], kept_aux)


def _hv2(f, ref, mask):
    """Exact 2-D hypervolume of the points in use (those not below ref contribute nothing)."""
    inside = mask & jnp.all(f < ref, axis=1)
    g = jnp.where(inside[:, None], f, ref)
    order = jnp.argsort(g[:, 0])
    g = g[order]
    best_f2 = jax.lax.cummin(g[:, 1])
    x_next = jnp.concatenate([g[1:, 0], ref[:1]])
    return jnp.sum((x_next - g[:, 0]) * (ref[1] - best_f2))


def hypervolume(f, ref, mask=None):
    """Exact hypervolume dominated by the points in use and bounded by the reference point.

    Args:
        f: (N, k) objective values, k = 2 or 3 (minimised).
        ref: (k,) reference point; points not strictly below it in every objective add nothing.
        mask: (N,) bool, points in use; None: all.

    Returns:
        () the hypervolume (a sweep over the first objective for k = 2; for k = 3 the sum of
        2-D slices between consecutive values of the third objective).
    """
    f = jnp.asarray(f)
    N, k = f.shape
    ref = jnp.asarray(ref, f.dtype)
    mask = jnp.ones((N,), bool) if mask is None else jnp.asarray(mask, bool)
    if ref.shape != (k,):
        raise ValueError(f"ref must have shape ({k},), got {ref.shape}")
    if k == 2:
        return _hv2(f, ref, mask)
    if k != 3:
        raise ValueError(f"exact hypervolume is implemented for 2 or 3 objectives, got {k}")
    inside = mask & jnp.all(f < ref, axis=1)
    z = jnp.where(inside, f[:, 2], ref[2])
    order = jnp.argsort(z)
    fz, zs, ins = f[order], z[order], inside[order]
    z_next = jnp.concatenate([zs[1:], ref[2:]])
    upto = jnp.arange(N)[None, :] <= jnp.arange(N)[:, None]  # slice i holds points 0..i
    areas = jax.vmap(lambda m: _hv2(fz[:, :2], ref[:2], m & ins))(upto)
    return jnp.sum((z_next - zs) * areas)


def igd(f, reference_front, mask=None):
    """Inverted generational distance: the mean over the reference front's points of the
    Euclidean distance to the nearest point in use.

    Args:
        f: (N, k) objective values; reference_front: (R, k); mask: (N,) bool or None.

    Returns:
        () IGD (inf when no point is in use).
    """
    f = jnp.asarray(f)
    z = jnp.asarray(reference_front, f.dtype)
    mask = jnp.ones((f.shape[0],), bool) if mask is None else jnp.asarray(mask, bool)
    d = jnp.sqrt(jnp.sum((z[:, None, :] - f[None, :, :]) ** 2, axis=-1))
    d = jnp.where(mask[None, :], d, jnp.inf)
    return jnp.mean(jnp.min(d, axis=1))
