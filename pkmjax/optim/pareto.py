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
import numpy as np

__all__ = [
    "dominance_matrix", "pareto_ranks", "crowding_distance", "Archive", "archive_init",
    "archive_update", "spread_selection", "TRUNCATIONS", "hypervolume", "igd", "first_front",
    "knee_index",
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


def spread_selection(f, mask, size: int):
    """(N,) bool: ``size`` of the points in use, spread evenly over their front (all of them
    when there are no more).

    SPEA2's truncation (Zitzler, Laumanns, Thiele 2001, Sec. 3.2): repeatedly drop the point
    closest to its nearest neighbour among those left (of the two points of the closest pair,
    the one closer to its second-nearest neighbour), in objectives scaled by the points'
    range; the point with the smallest value of each objective is never dropped.  On three
    objectives it spreads a front far more evenly than the crowding distance, whose
    per-objective gaps leave holes and clusters on a surface.

    Args:
        f: (N, k) objective values; mask: (N,) bool, points in use; size: points to keep.

    Returns:
        (N,) bool, a subset of ``mask``.
    """
    f = jnp.asarray(f)
    N = f.shape[0]
    inf = jnp.asarray(jnp.inf, f.dtype)
    lo = jnp.min(jnp.where(mask[:, None], f, inf), axis=0)
    hi = jnp.max(jnp.where(mask[:, None], f, -inf), axis=0)
    g = (f - lo) / jnp.where(hi > lo, hi - lo, 1.0)
    g = jnp.where(mask[:, None], g, 0.0)
    dist = jnp.sqrt(jnp.sum((g[:, None, :] - g[None, :, :]) ** 2, axis=-1))
    dist = jnp.where(jnp.eye(N, dtype=bool), inf, dist)
    idx = jnp.arange(N)
    extreme = jnp.argmin(jnp.where(mask[:, None], f, inf), axis=0)  # (k,)
    protected = jnp.any(idx[:, None] == extreme[None, :], axis=1)
    big = jnp.finfo(f.dtype).max

    def two_nearest(rows, alive):
        """Index of the nearest and distances to the nearest and second-nearest point left,
        for the rows (R, N) of the distance matrix."""
        d = jnp.where(alive[None, :], rows, inf)
        nearest = jnp.argmin(d, axis=1)
        d1 = jnp.min(d, axis=1)
        others = jnp.where(idx[None, :] == nearest[:, None], inf, d)
        return nearest, jnp.argmin(others, axis=1), d1, jnp.min(others, axis=1)

    def cond(carry):
        return jnp.sum(carry[0]) > size

    def body(carry):
        alive, nearest, second, d1, d2 = carry
        score = jnp.where(alive & ~protected, d1, inf)
        closest = jnp.min(score)
        candidate = jnp.where(jnp.isfinite(closest), score <= closest, alive)
        # candidates get finite keys (d2 capped), so the argmin picks one even when d2 = inf
        victim = jnp.argmin(jnp.where(candidate, jnp.minimum(d2, big), inf))
        alive = alive.at[victim].set(False)
        # only the points whose nearest or second-nearest was the victim need new neighbours:
        # a few rows, all of them only when many points shared that neighbour
        stale = alive & ((nearest == victim) | (second == victim))
        few = 8

        def some_rows(_):
            rows = jnp.nonzero(stale, size=few, fill_value=N)[0]
            got = two_nearest(dist[jnp.minimum(rows, N - 1)], alive)
            return tuple(a.at[rows].set(b, mode="drop")
                         for a, b in zip((nearest, second, d1, d2), got))

        def all_rows(_):
            return two_nearest(dist, alive)

        fixed = jax.lax.cond(jnp.sum(stale) <= few, some_rows, all_rows, None)
        return (alive, *fixed)

    alive = jnp.asarray(mask, bool)
    return jax.lax.while_loop(cond, body, (alive, *two_nearest(dist, alive)))[0]


TRUNCATIONS = ("crowding", "spread")


def archive_update(archive: Archive, x, f, v, aux=None, truncation: str = "crowding") -> Archive:
    """Merge points into the archive: keep the non-dominated points of archive + new ones
    (constrained domination, objective-space duplicates dropped), and where more than A remain,
    A of them chosen by ``truncation``.

    Args:
        archive: the current :class:`Archive` (A slots).
        x: (P, n) new points; f: (P, k) their objectives; v: (P,) their violations.
        aux: the new points' data (leading axis P) where the archive keeps ``aux``.
        truncation: ``"crowding"``: the A of largest crowding distance (NSGA-II's density,
            cheap; suits two objectives); ``"spread"``: :func:`spread_selection` (SPEA2's
            nearest-neighbour truncation; suits three objectives).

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
    if truncation == "crowding":
        density = -crowding_distance(fs, jnp.where(keep, 0, 1), keep)
    elif truncation == "spread":
        chosen = spread_selection(fs, keep, A)
        density = jnp.where(chosen, 0.0, 1.0)
        keep = chosen
    else:
        raise ValueError(f"unknown truncation {truncation!r} (choose one of {TRUNCATIONS})")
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
        2-D slices between consecutive values of the third objective, O(N^2)).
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
    # one order along f0 for every slice: a point outside a slice gets f1 = ref1, so it adds
    # no height to the slice's staircase, and no slice needs a sort of its own (O(N^2))
    by_x = jnp.argsort(jnp.where(inside, f[:, 0], ref[0]))
    xs = jnp.where(inside[by_x], f[by_x, 0], ref[0])
    width = jnp.concatenate([xs[1:], ref[:1]]) - xs
    z = jnp.where(inside, f[:, 2], ref[2])
    by_z = jnp.argsort(z)
    z_rank = jnp.zeros((N,), jnp.int32).at[by_z].set(jnp.arange(N, dtype=jnp.int32))
    zs = z[by_z]
    thickness = jnp.concatenate([zs[1:], ref[2:]]) - zs
    # slice i (between the i-th and next z) holds the points of z rank <= i
    member = inside[by_x][None, :] & (z_rank[by_x][None, :] <= jnp.arange(N)[:, None])
    height = ref[1] - jax.lax.cummin(jnp.where(member, f[by_x, 1][None, :], ref[1]), axis=1)
    return jnp.sum(thickness * jnp.sum(width[None, :] * height, axis=1))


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


def knee_index(values):
    """Index of the knee of a front (n, k): the point nearest the ideal point after scaling
    every objective to [0, 1] over the front."""
    v = np.asarray(values, float)
    span = np.where(v.max(0) > v.min(0), v.max(0) - v.min(0), 1.0)
    return int(np.argmin(np.linalg.norm((v - v.min(0)) / span, axis=1)))
