"""Multi-objective particle swarm (MOPSO, Coello Coello, Pulido, Lechuga 2004), in pure JAX.

- An external archive holds the non-dominated points found (constrained domination,
  :mod:`pkmjax.optim.pareto`); objective space is cut into an adaptive grid of ``divisions`` cells
  per objective spanning the archive's current extent.
- Every particle follows a leader from the archive, drawn with probability proportional to
  1 / n_c^2 for a member of a cell holding n_c members (the paper's roulette over cells with
  fitness 10 / n_c, then a uniform member of the chosen cell), which spreads the swarm along
  sparsely covered parts of the front:
  ``v = w v + c1 r1 (p - x) + c2 r2 (leader - x)`` (components clipped to
  ``max_velocity``), ``x = x + v``; a component leaving the box is set to the bound and its
  velocity to zero.  The paper reverses that velocity instead, which throws particles back
  off a bound where the optimum lies on it (ZDT1's g is minimal at x_i = 0): there the
  reversal ends at 47-55 % of the true front's hypervolume, the absorbing bound at 96 %
  (ZDT1, 30 variables, 100 x 200, seeds 0 and 1).
- Mutation: each variable with probability ``mutation_prob`` (1/n) gets a polynomial
  mutation (:func:`pkmjax.optim.nsga2.polynomial_mutation`) whose share of the swarm decays as
  (1 - t / T)^(1 / mutation_decay) over the run (the paper's shrinking mutation range).
- The personal best is replaced when the new point dominates it, kept when it dominates the
  new point, and replaced with probability 1/2 when neither dominates.
- Where more points are non-dominated than the archive holds, those with the smallest
  crowding distance are dropped (:func:`pkmjax.optim.pareto.archive_update`; on three objectives
  better SPEA2's nearest-neighbour truncation, ``truncation="spread"``).  The paper drops
  members of the most crowded grid cells; on the two-objective ZDT1 and ZDT2 (30 variables,
  100 x 200, seeds 0-2) the crowding distance keeps a better spread: 97-98 % of the true
  front's hypervolume against 95-97 % with grid counts.

Written like an evosax algorithm with traced :class:`Params` and a :class:`State` pytree.
Shapes: ``P`` particles, ``n`` variables (unit box), ``k`` objectives, ``A`` archive slots.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pkmjax.optim.nsga2 import polynomial_mutation
from pkmjax.optim.pareto import Archive, archive_init, archive_update, dominance_matrix

__all__ = ["Params", "State", "MOPSO", "grid_counts"]


class Params(NamedTuple):
    """Traced settings (the reference toolbox's MOPSO: inertia 0.4, c1 = c2 = 2, 20 grid
    divisions, mutation rate 1/n).

    Attributes:
        inertia, c1, c2: () velocity update weights.
        mutation_prob: () probability per variable of a mutation.
        mutation_eta: () polynomial mutation distribution index (20).
        mutation_decay: () exponent rate of the decaying mutated share (0.5: (1 - t/T)^2).
        generations: () T, the run's number of generations (for the decay).
        max_velocity: () largest |velocity| component, as a share of the box's width.
    """

    inertia: jax.Array
    c1: jax.Array
    c2: jax.Array
    mutation_prob: jax.Array
    mutation_eta: jax.Array
    mutation_decay: jax.Array
    generations: jax.Array
    max_velocity: jax.Array


class State(NamedTuple):
    """Attributes: x, velocity (P, n); best_x (P, n), best_f (P, k), best_v (P,) personal
    bests; archive (:class:`pkmjax.optim.pareto.Archive`); generation () int32."""

    x: jax.Array
    velocity: jax.Array
    best_x: jax.Array
    best_f: jax.Array
    best_v: jax.Array
    archive: Archive
    generation: jax.Array


def grid_counts(f, mask, divisions: int):
    """(N,) number of points in use sharing each point's cell of the adaptive grid (cells of
    the bounding box of the points in use, ``divisions`` per objective); 0 where not in use."""
    inf = jnp.asarray(jnp.inf, f.dtype)
    lo = jnp.min(jnp.where(mask[:, None], f, inf), axis=0)
    hi = jnp.max(jnp.where(mask[:, None], f, -inf), axis=0)
    span = jnp.where(hi > lo, hi - lo, 1.0)
    cell = jnp.clip(jnp.floor((f - lo) / span * divisions), 0, divisions - 1).astype(jnp.int32)
    same = jnp.all(cell[:, None, :] == cell[None, :, :], axis=-1) & mask[None, :]
    return jnp.where(mask, jnp.sum(same, axis=1), 0)


class MOPSO:
    """MOPSO on the unit box [0, 1]^n.

    Args:
        population_size: P >= 2.
        num_dims: n.
        archive_size: A (default P).
        divisions: grid cells per objective (20).
        truncation: how a full archive drops points (:func:`pkmjax.optim.pareto.archive_update`).
    """

    def __init__(self, population_size: int, num_dims: int, archive_size: int | None = None,
                 divisions: int = 20, truncation: str = "crowding"):
        if population_size < 2:
            raise ValueError(f"MOPSO needs population_size >= 2, got {population_size}")
        self.population_size = int(population_size)
        self.num_dims = int(num_dims)
        self.archive_size = int(archive_size or population_size)
        self.divisions = int(divisions)
        self.truncation = truncation

    def default_params(self, generations) -> Params:
        """Params for a run of ``generations`` generations (an int or a traced ())."""
        f = jnp.result_type(float)
        return Params(jnp.asarray(0.4, f), jnp.asarray(2.0, f), jnp.asarray(2.0, f),
                      jnp.asarray(1.0 / self.num_dims, f), jnp.asarray(20.0, f),
                      jnp.asarray(0.5, f), jnp.asarray(generations, f), jnp.asarray(1.0, f))

    def init(self, key, x, f, v, params: Params) -> State:
        """State from an evaluated initial swarm x (P, n), f (P, k), v (P,); velocities 0."""
        del key, params
        arch = archive_init(self.archive_size, x.shape[1], f.shape[1], x.dtype)
        arch = archive_update(arch, x, f, v, truncation=self.truncation)
        return State(x, jnp.zeros_like(x), x, f, v, arch, jnp.asarray(0, jnp.int32))

    def ask(self, key, state: State, params: Params):
        """(x (P, n), state with the moved swarm)."""
        P, n = state.x.shape
        k_l, k_r1, k_r2, k_m, k_share = jax.random.split(key, 5)
        arch = state.archive
        counts = grid_counts(arch.f, arch.mask, self.divisions).astype(state.x.dtype)
        logits = jnp.where(arch.mask, -2.0 * jnp.log(jnp.maximum(counts, 1.0)), -jnp.inf)
        leader = arch.x[jax.random.categorical(k_l, logits, shape=(P,))]
        r1 = jax.random.uniform(k_r1, (P, n), state.x.dtype)
        r2 = jax.random.uniform(k_r2, (P, n), state.x.dtype)
        vel = (params.inertia * state.velocity + params.c1 * r1 * (state.best_x - state.x)
               + params.c2 * r2 * (leader - state.x))
        vel = jnp.clip(vel, -params.max_velocity, params.max_velocity)
        x = state.x + vel
        out = (x < 0.0) | (x > 1.0)
        x, vel = jnp.clip(x, 0.0, 1.0), jnp.where(out, 0.0, vel)
        t = state.generation.astype(x.dtype)
        share = jnp.maximum(1.0 - t / params.generations, 0.0) ** (1.0 / params.mutation_decay)
        mutate = jax.random.uniform(k_share, (P, 1), x.dtype) < share
        x = jnp.where(mutate, polynomial_mutation(k_m, x, params.mutation_eta,
                                                  params.mutation_prob), x)
        return x, state._replace(x=x, velocity=vel)

    def tell(self, key, x, f, v, state: State, params: Params) -> State:
        """Personal bests and archive from the evaluated swarm x (P, n), f (P, k), v (P,)."""
        del params
        P = x.shape[0]
        pair_f = jnp.stack([f, state.best_f], axis=1)  # (P, 2, k): new, old
        pair_v = jnp.stack([v, state.best_v], axis=1)
        d = jax.vmap(dominance_matrix)(pair_f, pair_v)  # (P, 2, 2)
        new_wins, old_wins = d[:, 0, 1], d[:, 1, 0]
        coin = jax.random.uniform(key, (P,), x.dtype) < 0.5
        take = new_wins | (~old_wins & coin)
        best_x = jnp.where(take[:, None], x, state.best_x)
        best_f = jnp.where(take[:, None], f, state.best_f)
        best_v = jnp.where(take, v, state.best_v)
        arch = archive_update(state.archive, x, f, v, truncation=self.truncation)
        return State(x, state.velocity, best_x, best_f, best_v, arch, state.generation + 1)
