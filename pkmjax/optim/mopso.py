"""Multi-objective particle swarms in pure JAX: SMPSO (Nebro et al. 2009, the default) and the
MOPSO of Coello Coello, Pulido and Lechuga (2004, ``variant="coello"``).

Both keep an external archive of the non-dominated points found (constrained domination,
:mod:`pkmjax.optim.pareto`) and move every particle towards its personal best p and a leader
from the archive: ``v = chi (w v + c1 r1 (p - x) + c2 r2 (leader - x))``, each component
clipped to ``max_velocity``, ``x = x + v``; a component leaving the box is set to the bound
and its velocity multiplied by ``bound_velocity``.  A share of the swarm then gets a
polynomial mutation (:func:`pkmjax.optim.nsga2.polynomial_mutation`, each variable with
probability 1/n).  Where more points are non-dominated than the archive holds, those of the
smallest crowding distance are dropped (:func:`pkmjax.optim.pareto.archive_update`; on three
objectives better SPEA2's nearest-neighbour truncation, ``truncation="spread"``).

SMPSO ("speed-constrained"):

- c1, c2 drawn per particle and generation in [1.5, 2.5], r1, r2 in [0, 1] per particle,
  inertia 0.1, and the paper's constriction factor chi = 2 / (2 - phi - sqrt(phi^2 - 4 phi))
  for phi = c1 + c2 > 4 (1 otherwise; :func:`constriction`): negative there, so about half
  the particles step away from their personal best and leader, which keeps the swarm from
  settling on a local front; |v| <= half the box's width per variable; a particle reaching
  a bound turns back (``bound_velocity`` -1).
- The leader of each particle is the member of larger crowding distance of two drawn from
  the archive (binary tournament).
- A sixth of the particles (drawn anew every generation) are mutated, for the whole run.
- The personal best is replaced unless it dominates the new point.

Coello's MOPSO (the reference toolbox's settings: inertia 0.4, c1 = c2 = 2, r1, r2 per
variable, 20 grid divisions):

- The leader is drawn with probability proportional to 1 / n_c^2 for a member of an adaptive
  grid cell (``divisions`` cells per objective over the archive's extent) holding n_c members
  (the paper's roulette over cells with fitness 10 / n_c, then a uniform member of the cell).
- Velocities are clipped to the box's width; a component leaving the box stops there
  (velocity 0).  The paper reverses it instead, which throws particles back off a bound where
  the optimum lies on it (ZDT1's g is minimal at x_i = 0): there the reversal ends at 47-55 %
  of the true front's hypervolume, the absorbing bound at 96 % (ZDT1, 30 variables, 100 x 200,
  seeds 0 and 1).
- The mutated share of the swarm decays as (1 - t / T)^2 over the run (the paper's
  shrinking mutation range).
- The personal best is replaced when the new point dominates it, kept when it dominates the
  new point, and replaced with probability 1/2 when neither dominates.

Why SMPSO is the default: Coello's MOPSO ends on a local front of a multimodal problem, SMPSO
converges there and matches or beats it elsewhere.  Median over seeds 0-2 of the archive's
share of the true front's hypervolume, 100 particles x 200 generations, 100 archive slots
(``experiments/mo_benchmark.py``, ``studies/pareto/test_problems``):

==========  =====  =====  =====  =====  ======  ======
variant     ZDT1   ZDT2   ZDT4   ZDT6   DTLZ1   DTLZ2
==========  =====  =====  =====  =====  ======  ======
SMPSO       99.1   98.7   99.1   99.1   93.6    87.1
Coello      97.8   97.2   0      99.2   0       70.9
==========  =====  =====  =====  =====  ======  ======

(0: no archive point inside the reference box.)  Two of SMPSO's details carry its ZDT4 result:
the constriction factor's sign as the paper writes it (:func:`constriction`; with Clerc's
positive factor the swarm ends on a local ZDT4 front, hypervolume 0, seeds 0 and 1) and r1,
r2 per particle (per variable: 87 % on ZDT4, and 91 % instead of 95 % on DTLZ2 with 800
archive slots, seed 0).  On an interior optimum with a large archive SMPSO converges less
tightly than Coello's MOPSO with weights (0.4, 1, 1): DTLZ2 with 800 slots 94.5-95.0 %
(seeds 0-2) against 96.8 % (seed 0).

Written like an evosax algorithm with traced :class:`Params` and a :class:`State` pytree.
Shapes: ``P`` particles, ``n`` variables (unit box), ``k`` objectives, ``A`` archive slots.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pkmjax.optim.nsga2 import polynomial_mutation
from pkmjax.optim.pareto import (
    Archive,
    archive_init,
    archive_update,
    crowding_distance,
    dominance_matrix,
)

__all__ = ["Params", "State", "MOPSO", "VARIANTS", "grid_counts", "constriction"]

VARIANTS = ("smpso", "coello")


class Params(NamedTuple):
    """Traced settings (:meth:`MOPSO.default_params` gives each variant's).

    Attributes:
        inertia: () w.
        c1_min, c1_max, c2_min, c2_max: () ranges of the acceleration weights c1, c2, drawn
            per particle and generation (equal ends: a fixed weight).
        mutation_prob: () probability per variable of a mutation (1/n).
        mutation_eta: () polynomial mutation distribution index (20).
        mutation_share: () share of the swarm mutated at the start of the run.
        mutation_power: () the share decays as (1 - t / T)^power (0: constant).
        generations: () T, the run's number of generations (for the decay).
        max_velocity: () largest |velocity| component, as a share of the box's width.
        bound_velocity: () factor on the velocity of a component that reaches a bound.
        best_coin: () probability that the personal best is replaced where neither it nor
            the new point dominates the other.
    """

    inertia: jax.Array
    c1_min: jax.Array
    c1_max: jax.Array
    c2_min: jax.Array
    c2_max: jax.Array
    mutation_prob: jax.Array
    mutation_eta: jax.Array
    mutation_share: jax.Array
    mutation_power: jax.Array
    generations: jax.Array
    max_velocity: jax.Array
    bound_velocity: jax.Array
    best_coin: jax.Array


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


def constriction(phi):
    """SMPSO's constriction factor, the paper's formula 2 / (2 - phi - sqrt(phi^2 - 4 phi))
    for phi > 4 (1 for phi <= 4): negative there (-0.38 at phi = 5), unlike Clerc and
    Kennedy's factor, its absolute value (see the module's docstring for why the sign is
    kept)."""
    root = jnp.sqrt(jnp.maximum(phi * phi - 4.0 * phi, 0.0))
    return jnp.where(phi > 4.0, 2.0 / (2.0 - phi - root), 1.0)


class MOPSO:
    """A multi-objective particle swarm on the unit box [0, 1]^n.

    Args:
        population_size: P >= 2.
        num_dims: n.
        archive_size: A (default P).
        divisions: Coello's grid cells per objective (20).
        truncation: how a full archive drops points (:func:`pkmjax.optim.pareto.archive_update`).
        variant: ``"smpso"`` (default) or ``"coello"``: the leader selection, r1 and r2 per
            particle or per variable, and :meth:`default_params`.
    """

    def __init__(self, population_size: int, num_dims: int, archive_size: int | None = None,
                 divisions: int = 20, truncation: str = "crowding", variant: str = "smpso"):
        if population_size < 2:
            raise ValueError(f"MOPSO needs population_size >= 2, got {population_size}")
        if variant not in VARIANTS:
            raise ValueError(f"unknown MOPSO variant {variant!r} (choose one of {VARIANTS})")
        self.population_size = int(population_size)
        self.num_dims = int(num_dims)
        self.archive_size = int(archive_size or population_size)
        self.divisions = int(divisions)
        self.truncation = truncation
        self.variant = variant

    def default_params(self, generations) -> Params:
        """The variant's Params for a run of ``generations`` generations (an int or a traced
        ())."""
        if self.variant == "smpso":
            values = (0.1, 1.5, 2.5, 1.5, 2.5, 1.0 / self.num_dims, 20.0, 1.0 / 6.0, 0.0,
                      generations, 0.5, -1.0, 1.0)
        else:
            values = (0.4, 2.0, 2.0, 2.0, 2.0, 1.0 / self.num_dims, 20.0, 1.0, 2.0,
                      generations, 1.0, 0.0, 0.5)
        f = jnp.result_type(float)
        return Params(*(jnp.asarray(c, f) for c in values))

    def init(self, key, x, f, v, params: Params) -> State:
        """State from an evaluated initial swarm x (P, n), f (P, k), v (P,); velocities 0."""
        del key, params
        arch = archive_init(self.archive_size, x.shape[1], f.shape[1], x.dtype)
        arch = archive_update(arch, x, f, v, truncation=self.truncation)
        return State(x, jnp.zeros_like(x), x, f, v, arch, jnp.asarray(0, jnp.int32))

    def _leaders(self, key, arch: Archive, P: int):
        """(P,) archive indices of the particles' leaders."""
        if self.variant == "coello":
            counts = grid_counts(arch.f, arch.mask, self.divisions).astype(arch.f.dtype)
            logits = jnp.where(arch.mask, -2.0 * jnp.log(jnp.maximum(counts, 1.0)), -jnp.inf)
            return jax.random.categorical(key, logits, shape=(P,))
        crowd = crowding_distance(arch.f, jnp.zeros(arch.mask.shape, jnp.int32), arch.mask)
        uniform = jnp.where(arch.mask, 0.0, -jnp.inf)
        a, b = jax.random.categorical(key, uniform, shape=(2, P))
        return jnp.where(crowd[a] >= crowd[b], a, b)

    def ask(self, key, state: State, params: Params):
        """(x (P, n), state with the moved swarm)."""
        P, n = state.x.shape
        dt = state.x.dtype
        k_l, k_r, k_c, k_m, k_share = jax.random.split(key, 5)
        leader = state.archive.x[self._leaders(k_l, state.archive, P)]
        r1, r2 = jax.random.uniform(k_r, (2, P, n if self.variant == "coello" else 1), dt)
        u1, u2 = jax.random.uniform(k_c, (2, P, 1), dt)
        c1 = params.c1_min + (params.c1_max - params.c1_min) * u1
        c2 = params.c2_min + (params.c2_max - params.c2_min) * u2
        vel = constriction(c1 + c2) * (params.inertia * state.velocity
                                       + c1 * r1 * (state.best_x - state.x)
                                       + c2 * r2 * (leader - state.x))
        vel = jnp.clip(vel, -params.max_velocity, params.max_velocity)
        x = state.x + vel
        out = (x < 0.0) | (x > 1.0)
        x, vel = jnp.clip(x, 0.0, 1.0), jnp.where(out, params.bound_velocity * vel, vel)
        t = state.generation.astype(dt)
        share = params.mutation_share * jnp.maximum(1.0 - t / params.generations,
                                                    0.0) ** params.mutation_power
        mutate = jax.random.uniform(k_share, (P, 1), dt) < share
        x = jnp.where(mutate, polynomial_mutation(k_m, x, params.mutation_eta,
                                                  params.mutation_prob), x)
        return x, state._replace(x=x, velocity=vel)

    def tell(self, key, x, f, v, state: State, params: Params) -> State:
        """Personal bests and archive from the evaluated swarm x (P, n), f (P, k), v (P,)."""
        P = x.shape[0]
        pair_f = jnp.stack([f, state.best_f], axis=1)  # (P, 2, k): new, old
        pair_v = jnp.stack([v, state.best_v], axis=1)
        d = jax.vmap(dominance_matrix)(pair_f, pair_v)  # (P, 2, 2)
        new_wins, old_wins = d[:, 0, 1], d[:, 1, 0]
        coin = jax.random.uniform(key, (P,), x.dtype) < params.best_coin
        take = new_wins | (~old_wins & coin)
        best_x = jnp.where(take[:, None], x, state.best_x)
        best_f = jnp.where(take[:, None], f, state.best_f)
        best_v = jnp.where(take, v, state.best_v)
        arch = archive_update(state.archive, x, f, v, truncation=self.truncation)
        return State(x, state.velocity, best_x, best_f, best_v, arch, state.generation + 1)
