"""NSGA-II (Deb, Pratap, Agarwal, Meyarivan 2002) with constrained domination, in pure JAX.

One generation: binary crowded tournaments pick P parents (lower rank wins, then the larger
crowding distance), simulated binary crossover (SBX, bounded form of Deb's reference code)
and polynomial mutation make P offspring; parents and offspring together are ranked
(:func:`pkmjax.optim.pareto.pareto_ranks`, constrained domination) and the best P by (rank,
crowding distance) survive.

Written like an evosax algorithm: ``init(key, x, f, v, params) -> state``, ``ask(key, state,
params) -> x_offspring``, ``tell(key, x, f, v, state, params) -> state`` with traced
:class:`Params` and a :class:`State` pytree.  Shapes: ``P`` population, ``n`` variables (the
unit box), ``k`` objectives.

Example:
    >>> algo = NSGA2(population_size=100, num_dims=30)
    >>> state = algo.init(key, x0, f0, v0, algo.default_params)
    >>> x = algo.ask(key_ask, state, algo.default_params)
    >>> state = algo.tell(key_tell, x, f(x), v(x), state, algo.default_params)
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pkmjax.optim.pareto import crowding_distance, pareto_ranks

__all__ = ["Params", "State", "NSGA2", "sbx_crossover", "polynomial_mutation"]


class Params(NamedTuple):
    """Traced settings (defaults as Deb's reference code and pymoo's NSGA-II).

    Attributes:
        crossover_prob: () probability that a parent pair is recombined (0.9).
        crossover_eta: () SBX distribution index (15).
        crossover_var_prob: () probability per variable of a recombined pair (0.5).
        mutation_eta: () polynomial mutation distribution index (20).
        mutation_prob: () probability per variable of a mutation (1/n).
    """

    crossover_prob: jax.Array
    crossover_eta: jax.Array
    crossover_var_prob: jax.Array
    mutation_eta: jax.Array
    mutation_prob: jax.Array


class State(NamedTuple):
    """Attributes: x (P, n) population, f (P, k) objectives, v (P,) violations, rank (P,),
    crowding (P,), generation () int32."""

    x: jax.Array
    f: jax.Array
    v: jax.Array
    rank: jax.Array
    crowding: jax.Array
    generation: jax.Array


def sbx_crossover(key, a, b, eta, var_prob):
    """Bounded simulated binary crossover of parent rows a, b (..., n) in [0, 1]: two children.
    Each variable is recombined with probability ``var_prob`` where the parents differ, and
    the children are swapped per variable with probability 1/2."""
    k_u, k_var, k_swap = jax.random.split(key, 3)
    u = jax.random.uniform(k_u, a.shape, a.dtype)
    y1, y2 = jnp.minimum(a, b), jnp.maximum(a, b)
    diff = y2 - y1
    safe = jnp.where(diff > 1e-14, diff, 1.0)

    def betaq(beta):
        alpha = 2.0 - beta ** (-(eta + 1.0))
        lo = (u * alpha) ** (1.0 / (eta + 1.0))
        hi = (1.0 / jnp.maximum(2.0 - u * alpha, 1e-300)) ** (1.0 / (eta + 1.0))
        return jnp.where(u <= 1.0 / alpha, lo, hi)

    c1 = 0.5 * (y1 + y2 - betaq(1.0 + 2.0 * y1 / safe) * diff)
    c2 = 0.5 * (y1 + y2 + betaq(1.0 + 2.0 * (1.0 - y2) / safe) * diff)
    c1, c2 = jnp.clip(c1, 0.0, 1.0), jnp.clip(c2, 0.0, 1.0)
    cross = (jax.random.uniform(k_var, a.shape, a.dtype) < var_prob) & (diff > 1e-14)
    c1, c2 = jnp.where(cross, c1, a), jnp.where(cross, c2, b)
    swap = jax.random.uniform(k_swap, a.shape, a.dtype) < 0.5
    return jnp.where(swap, c2, c1), jnp.where(swap, c1, c2)


def polynomial_mutation(key, x, eta, prob):
    """Bounded polynomial mutation (Deb's reference code) of x (..., n) in [0, 1], each
    variable with probability ``prob``."""
    k_u, k_m = jax.random.split(key)
    u = jax.random.uniform(k_u, x.shape, x.dtype)
    p = 1.0 / (eta + 1.0)
    xy_lo = (1.0 - x) ** (eta + 1.0)  # 1 - delta1, delta1 = x
    xy_hi = x ** (eta + 1.0)  # 1 - delta2, delta2 = 1 - x
    dq_lo = (2.0 * u + (1.0 - 2.0 * u) * xy_lo) ** p - 1.0
    dq_hi = 1.0 - (2.0 * (1.0 - u) + 2.0 * (u - 0.5) * xy_hi) ** p
    y = jnp.clip(x + jnp.where(u <= 0.5, dq_lo, dq_hi), 0.0, 1.0)
    return jnp.where(jax.random.uniform(k_m, x.shape, x.dtype) < prob, y, x)


def _survivors(x, f, v, P):
    rank = pareto_ranks(f, v)
    crowd = crowding_distance(f, rank)
    order = jnp.lexsort((-crowd, rank))[:P]
    return x[order], f[order], v[order], rank[order], crowd[order]


class NSGA2:
    """NSGA-II on the unit box [0, 1]^n.

    Args:
        population_size: P >= 4, even or odd (the last pair's second child is dropped).
        num_dims: n.
    """

    def __init__(self, population_size: int, num_dims: int):
        if population_size < 4:
            raise ValueError(f"NSGA-II needs population_size >= 4, got {population_size}")
        self.population_size = int(population_size)
        self.num_dims = int(num_dims)

    @property
    def default_params(self) -> Params:
        f = jnp.result_type(float)
        return Params(jnp.asarray(0.9, f), jnp.asarray(15.0, f), jnp.asarray(0.5, f),
                      jnp.asarray(20.0, f), jnp.asarray(1.0 / self.num_dims, f))

    def init(self, key, x, f, v, params: Params) -> State:
        """State from an evaluated initial population x (P, n), f (P, k), v (P,)."""
        del key, params
        rank = pareto_ranks(f, v)
        return State(x, f, v, rank, crowding_distance(f, rank), jnp.asarray(0, jnp.int32))

    def ask(self, key, state: State, params: Params):
        """(P, n) offspring: crowded binary tournaments, SBX, polynomial mutation."""
        P = state.x.shape[0]
        half = (P + 1) // 2
        k_t, k_c, k_pc, k_m = jax.random.split(key, 4)
        cand = jax.random.randint(k_t, (2 * half, 2), 0, P)
        i, j = cand[:, 0], cand[:, 1]
        better_i = (state.rank[i] < state.rank[j]) | (
            (state.rank[i] == state.rank[j]) & (state.crowding[i] >= state.crowding[j]))
        parents = state.x[jnp.where(better_i, i, j)]
        a, b = parents[:half], parents[half:]
        c1, c2 = sbx_crossover(k_c, a, b, params.crossover_eta, params.crossover_var_prob)
        pair = jax.random.uniform(k_pc, (half, 1), state.x.dtype) < params.crossover_prob
        c1, c2 = jnp.where(pair, c1, a), jnp.where(pair, c2, b)
        children = jnp.concatenate([c1, c2])[:P]
        return polynomial_mutation(k_m, children, params.mutation_eta, params.mutation_prob)

    def tell(self, key, x, f, v, state: State, params: Params) -> State:
        """Survivor selection from parents + evaluated offspring x (P, n), f (P, k), v (P,)."""
        del key, params
        P = state.x.shape[0]
        xs, fs, vs, rank, crowd = _survivors(jnp.concatenate([state.x, x]),
                                             jnp.concatenate([state.f, f]),
                                             jnp.concatenate([state.v, v]), P)
        return State(xs, fs, vs, rank, crowd, state.generation + 1)
