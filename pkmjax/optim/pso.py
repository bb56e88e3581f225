"""Particle swarm with adaptive random neighbourhoods and adaptive inertia (MATLAB particleswarm).

The algorithm of MATLAB's ``particleswarm`` (Global Optimization Toolbox, "Particle Swarm
Optimization Algorithm"), the optimiser behind the paper's published runs:

- initial positions uniform within the bounds; initial velocities uniform in [-r, r] with
  r = upper - lower (the initial span);
- every particle i follows the best personal best g of a random neighbourhood of N particles
  (itself and N - 1 others drawn without replacement):
  ``v = W v + y1 u1 (p - x) + y2 u2 (g - x)`` with u1, u2 ~ U(0, 1)^n, then ``x = x + v``;
- a component that leaves the box is set to the bound and its velocity to zero;
- after each generation: if the best value found so far decreased, the stall counter c
  becomes max(0, c - 1) and N resets to minN = max(2, floor(P * MinNeighborsFraction));
  otherwise c = c + 1 and N = min(N + minN, P).  Then the inertia doubles if c < 2 and
  halves if c > 5, clipped to ``inertia_range``; W starts at max(inertia_range).

The inertia rule runs every generation, after the counter update: a stalling swarm (c > 5)
contracts by halving W, an improving one (c < 2) expands.  Applied only after improvements,
W would stay at its start value 1.1 through a stall, where the velocity recursion with
W > 1 diverges and the swarm never contracts (seen on a 10-D sphere: no improvement in
1000 generations).

Written like an evosax algorithm: ``init(key, population, fitness, params) -> state``,
``ask(key, state, params) -> (population, state)``, ``tell(key, population, fitness, state,
params) -> (state, metrics)``, with traced :class:`Params` and a :class:`State` pytree.

Shapes: ``P`` particles, ``n`` variables.

Example:
    >>> pso = AdaptivePSO(population_size=100, num_dims=12)
    >>> params = pso.default_params
    >>> state = pso.init(key, x0, f(x0), params)                  # x0 uniform in the box
    >>> x, state = pso.ask(key_ask, state, params)
    >>> state, _ = pso.tell(key_tell, x, f(x), state, params)
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

__all__ = ["Params", "State", "AdaptivePSO"]


class Params(NamedTuple):
    """Traced settings (MATLAB option names in brackets).

    Attributes:
        inertia_min, inertia_max: () bounds of the inertia W [InertiaRange = [0.1, 1.1]].
        self_weight: () y1 [SelfAdjustmentWeight = 1.49].
        social_weight: () y2 [SocialAdjustmentWeight = 1.49].
        min_neighbors_fraction: () [MinNeighborsFraction = 0.25].
        lower, upper: (n,) or () box bounds (the unit box by default).
    """

    inertia_min: jax.Array
    inertia_max: jax.Array
    self_weight: jax.Array
    social_weight: jax.Array
    min_neighbors_fraction: jax.Array
    lower: jax.Array
    upper: jax.Array


class State(NamedTuple):
    """Swarm state (a pytree).

    Attributes:
        position: (P, n) current positions x.
        velocity: (P, n) velocities v.
        best_position: (P, n) personal best positions p.
        best_fitness: (P,) their fitness.
        best_value: () b, the best fitness found so far (= min of best_fitness).
        neighborhood_size: () int32 N, particles in a neighbourhood (the particle included).
        inertia: () W.
        stall_counter: () int32 c.
        generation_counter: () int32, tells since init.
    """

    position: jax.Array
    velocity: jax.Array
    best_position: jax.Array
    best_fitness: jax.Array
    best_value: jax.Array
    neighborhood_size: jax.Array
    inertia: jax.Array
    stall_counter: jax.Array
    generation_counter: jax.Array


class AdaptivePSO:
    """MATLAB-style particle swarm over a box (see the module docstring).

    Args:
        population_size: P >= 2.
        num_dims: n >= 1.
    """

    def __init__(self, population_size: int, num_dims: int):
        if population_size < 2:
            raise ValueError(f"AdaptivePSO needs population_size >= 2, got {population_size}")
        self.population_size = int(population_size)
        self.num_dims = int(num_dims)

    @property
    def default_params(self) -> Params:
        f = jnp.result_type(float)
        return Params(*(jnp.asarray(v, f) for v in (0.1, 1.1, 1.49, 1.49, 0.25, 0.0, 1.0)))

    def min_neighborhood_size(self, params: Params) -> jax.Array:
        """() int32 minN = max(2, floor(P * min_neighbors_fraction)), at most P."""
        n = jnp.floor(self.population_size * params.min_neighbors_fraction).astype(jnp.int32)
        return jnp.clip(n, 2, self.population_size)

    def init(self, key: jax.Array, population: jax.Array, fitness: jax.Array,
             params: Params) -> State:
        """State from the evaluated initial population (P, n) and its fitness (P,).

        The personal bests are the initial points; velocities are drawn uniformly in
        [-(upper - lower), upper - lower]."""
        span = jnp.broadcast_to(params.upper - params.lower, population.shape)
        velocity = span * jax.random.uniform(key, population.shape, population.dtype,
                                             -1.0, 1.0)
        fitness = jnp.where(jnp.isnan(fitness), jnp.inf, fitness)
        return State(position=population, velocity=velocity, best_position=population,
                     best_fitness=fitness, best_value=jnp.min(fitness),
                     neighborhood_size=self.min_neighborhood_size(params),
                     inertia=jnp.asarray(params.inertia_max, population.dtype),
                     stall_counter=jnp.asarray(0, jnp.int32),
                     generation_counter=jnp.asarray(0, jnp.int32))

    def neighborhood_best(self, key: jax.Array, state: State) -> jax.Array:
        """(P,) int32 index of the best personal best in each particle's random neighbourhood:
        the particle itself and N - 1 others drawn without replacement."""
        P = self.population_size
        scores = jax.random.uniform(key, (P, P))
        # the particle itself ranks first; the N smallest scores form the neighbourhood
        scores = jnp.where(jnp.eye(P, dtype=bool), -1.0, scores)
        kth = jnp.take_along_axis(jnp.sort(scores, axis=1),
                                  jnp.broadcast_to(state.neighborhood_size - 1, (P, 1)), axis=1)
        member = scores <= kth
        return jnp.argmin(jnp.where(member, state.best_fitness[None, :], jnp.inf), axis=1)

    def ask(self, key: jax.Array, state: State, params: Params) -> tuple[jax.Array, State]:
        """New positions (P, n) inside the box, and the state with their velocities."""
        k_nb, k_self, k_social = jax.random.split(key, 3)
        x, p = state.position, state.best_position
        g = p[self.neighborhood_best(k_nb, state)]
        u1 = jax.random.uniform(k_self, x.shape, x.dtype)
        u2 = jax.random.uniform(k_social, x.shape, x.dtype)
        v = (state.inertia * state.velocity + params.self_weight * u1 * (p - x)
             + params.social_weight * u2 * (g - x))
        v = jnp.where(jnp.isfinite(v), v, state.velocity)
        x_new = x + v
        lower = jnp.broadcast_to(params.lower, x.shape)
        upper = jnp.broadcast_to(params.upper, x.shape)
        out = (x_new < lower) | (x_new > upper)
        x_new = jnp.clip(x_new, lower, upper)
        # a clipped component moved out of the box, so its velocity points outwards
        v = jnp.where(out, 0.0, v)
        return x_new, state._replace(position=x_new, velocity=v)

    def tell(self, key: jax.Array, population: jax.Array, fitness: jax.Array, state: State,
             params: Params) -> tuple[State, dict]:
        """Personal bests, then the adaptation of N, W and c (``key`` is unused)."""
        del key
        fitness = jnp.where(jnp.isnan(fitness), jnp.inf, fitness)
        better = fitness < state.best_fitness
        best_fitness = jnp.where(better, fitness, state.best_fitness)
        best_position = jnp.where(better[:, None], population, state.best_position)
        best_value = jnp.min(best_fitness)
        improved = best_value < state.best_value
        min_n = self.min_neighborhood_size(params)
        c = jnp.where(improved, jnp.maximum(state.stall_counter - 1, 0), state.stall_counter + 1)
        w = jnp.where(c < 2, 2.0 * state.inertia,
                      jnp.where(c > 5, 0.5 * state.inertia, state.inertia))
        new = state._replace(
            position=population, best_position=best_position, best_fitness=best_fitness,
            best_value=jnp.minimum(best_value, state.best_value),
            neighborhood_size=jnp.where(
                improved, min_n, jnp.minimum(state.neighborhood_size + min_n,
                                             self.population_size)).astype(jnp.int32),
            inertia=jnp.clip(w, params.inertia_min, params.inertia_max).astype(state.inertia.dtype),
            stall_counter=c.astype(jnp.int32),
            generation_counter=state.generation_counter + 1)
        return new, {"best_value": new.best_value, "improved": improved}
