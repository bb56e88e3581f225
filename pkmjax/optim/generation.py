"""One generation of :mod:`pkmjax.optim.optimise` as a jitted pure function of a pytree state: the
carry (:class:`OptimiserState`) and the record (:class:`GenerationRecord`), the evosax
algorithm of a config, evaluation and sanitising of the fitness, best-so-far bookkeeping, the
state before generation 0 (:func:`_fresh_state`), and the compiled step and scan of steps
(:data:`_STEP`, :data:`_SCAN`) that :mod:`pkmjax.optim.optimise`'s drivers call."""
from __future__ import annotations

import dataclasses
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pkmjax.backend.compile import jit
from pkmjax.backend.sharding import (
    FitnessFn,
    fitness_on_devices,
    replicated,
    resolve_devices,
)
from pkmjax.optim import driver
from pkmjax.optim.config import FAILED_FITNESS, OptimiserConfig, _is_int
from pkmjax.optim.pso import AdaptivePSO

__all__ = ["OptimiserState", "GenerationRecord", "initial_designs"]


class OptimiserState(NamedTuple):
    """Carry of one generation step (a pytree).

    Attributes:
        es_state: evosax state of the underlying PSO / CMA-ES.
        key: PRNG key for the next generation.
        best_x: (n,) best point found so far (always inside the box).
        best_fitness: () its (sanitised) fitness.
        best_aux: aux pytree of that point (per-particle leading axis removed), or None.
        generation: () int32, index of the last completed generation (0 after init).
        fresh: () bool, True before generation 0 has been evaluated.
        initial: (k P, n) designs that generation 0 evaluates in place of its uniform draw
            where ``seeded`` (e.g. earlier runs' best designs; :func:`initial_designs`).
        seeded: (k P,) bool, which rows of generation 0 are ``initial`` rows.
    """

    es_state: Any
    key: jax.Array
    best_x: jax.Array
    best_fitness: jax.Array
    best_aux: Any
    generation: jax.Array
    fresh: jax.Array
    initial: jax.Array
    seeded: jax.Array


class GenerationRecord(NamedTuple):
    """What one generation evaluated (stacked over generations in :class:`OptimiserResult`).

    Attributes:
        generation: () int32.
        population: (P, n) evaluated points (clipped into the box).
        fitness: (P,) raw fitness as returned by ``fitness_fn`` (may hold NaN / inf, so
            failures stay visible in histograms; the optimiser saw :data:`FAILED_FITNESS`).
        aux: per-particle aux pytree, leading axis P (or None).
        best_fitness: () best sanitised fitness so far, this generation included.
    """

    generation: jax.Array
    population: jax.Array
    fitness: jax.Array
    aux: Any
    best_fitness: jax.Array


# ----------------------------------------------------------------------------------------------
# building blocks


def _check_n_dims(n_dims) -> int:
    if not _is_int(n_dims) or n_dims < 1:
        raise ValueError(f"n_dims must be an int >= 1, got {n_dims!r}")
    return int(n_dims)


def _dtype():
    # The package default float (float64 once pkmjax has enabled x64).
    return jnp.result_type(float)


def _make_algorithm(config: OptimiserConfig, n_dims: int):
    """evosax algorithm object and its params for ``config``."""
    # imported here: evosax creates arrays when imported, which starts JAX's backends, and
    # `import pkmjax` must not (XLA_FLAGS set after it, e.g. by cap_cpu_isa, would not count)
    from evosax.algorithms import CMA_ES, PSO
    dummy = jnp.zeros((n_dims,), _dtype())
    if config.method == "pso":
        algo = AdaptivePSO(config.population_size, n_dims)
        f = _dtype()
        params = algo.default_params._replace(
            inertia_min=jnp.asarray(config.inertia_range[0], f),
            inertia_max=jnp.asarray(config.inertia_range[1], f),
            min_neighbors_fraction=jnp.asarray(config.min_neighbors_fraction, f))
        if config.cognitive_coeff is not None:
            params = params._replace(self_weight=jnp.asarray(config.cognitive_coeff, f))
        if config.social_coeff is not None:
            params = params._replace(social_weight=jnp.asarray(config.social_coeff, f))
    elif config.method == "gbest_pso":
        algo = PSO(config.population_size, dummy)
        params = algo.default_params
        overrides = {k: getattr(config, k) for k in ("inertia_coeff", "cognitive_coeff",
                                                     "social_coeff")
                     if getattr(config, k) is not None}
        params = params.replace(**overrides)
    else:
        algo = CMA_ES(config.population_size, dummy)
        # evosax's default std_init is 1.0, i.e. the whole box; the unit-box default here is 0.3.
        params = algo.default_params.replace(std_init=jnp.asarray(config.init_std, _dtype()))
    return algo, params


def _evaluate(fitness_fn: FitnessFn, population: jax.Array, fitness_args=(), devices=None):
    """Evaluate and sanitise: returns (raw (P,), safe (P,), aux)."""
    out = fitness_on_devices(fitness_fn, devices)(population, *fitness_args)
    if not (isinstance(out, tuple) and len(out) == 2):
        raise TypeError("fitness_fn must return a tuple (fitness (P,), aux)")
    raw, aux = out
    raw = jnp.asarray(raw)
    P = population.shape[0]
    if raw.shape != (P,):
        raise ValueError(f"fitness_fn returned fitness of shape {raw.shape}, expected ({P},)")
    raw = raw.astype(population.dtype)
    for leaf in jax.tree.leaves(aux):
        if jnp.ndim(leaf) < 1 or jnp.shape(leaf)[0] != P:
            raise ValueError(f"every aux leaf needs leading axis P={P}, got shape "
                             f"{jnp.shape(leaf)}")
    # NaN and +-inf are evaluation failures: evosax only maps NaN to "worst" (and only in some
    # places), and a -inf would otherwise become an unbeatable best.
    safe = jnp.where(jnp.isfinite(raw), raw, jnp.asarray(FAILED_FITNESS, raw.dtype))
    return raw, safe, aux


def _into_box(population: jax.Array) -> jax.Array:
    # NaN would survive jnp.clip; the centre is an arbitrary but in-box stand-in.
    population = jnp.where(jnp.isnan(population), 0.5, population)
    return jnp.clip(population, 0.0, 1.0)


def _best_of(population, safe, aux):
    idx = jnp.argmin(safe)  # first minimum: deterministic tie-break
    return population[idx], safe[idx], jax.tree.map(lambda a: a[idx], aux)


def _update_best(state_best, population, safe, aux):
    best_x, best_f, best_aux = state_best
    x, f, a = _best_of(population, safe, aux)
    better = f < best_f  # strict: keep the earliest of equal bests
    return (jnp.where(better, x, best_x), jnp.where(better, f, best_f),
            jax.tree.map(lambda new, old: jnp.where(better, new, old), a, best_aux))


class _ByIdentity:
    """Hashable-by-identity stand-in for an unhashable callable (used as a static jit arg)."""

    __slots__ = ("fn",)

    def __init__(self, fn):
        self.fn = fn

    def __call__(self, *args):
        return self.fn(*args)


def _static_args(fitness_fn, config: OptimiserConfig, n_dims) -> dict:
    """Static jit arguments: the compiled code depends on these only.

    The seed and the number of generations are normalised away, so runs that differ only in
    those (e.g. a multi-seed study with the same ``fitness_fn`` object) share one compilation.
    """
    if not isinstance(config, OptimiserConfig):
        raise TypeError(f"config must be an OptimiserConfig, got {type(config).__name__}")
    try:
        hash(fitness_fn)
    except TypeError:
        fitness_fn = _ByIdentity(fitness_fn)
    return dict(fitness_fn=fitness_fn, config=dataclasses.replace(config, seed=0, generations=1),
                n_dims=_check_n_dims(n_dims))


def _aux_template(fitness_fn, config, n_dims, fitness_args):
    """Shapes of the aux pytree of one particle (no evaluation: abstract tracing only)."""
    pop = jax.ShapeDtypeStruct((config.swarms * config.population_size, n_dims), _dtype())
    out = jax.eval_shape(lambda p, a: _evaluate(fitness_fn, p, a, config.devices), pop,
                         fitness_args)
    return jax.tree.map(lambda leaf: jnp.zeros(leaf.shape[1:], leaf.dtype), out[2])


def initial_designs(config: OptimiserConfig, n_dims: int, designs=None):
    """The designs generation 0 starts from, as the state holds them.

    Args:
        config: :class:`OptimiserConfig` (population size P, number of swarms k).
        n_dims: n.
        designs: None, or (d, n) points in [0, 1]^n with d <= P: they take the first d rows of
            every swarm's generation 0, the other rows are drawn uniformly as without them.

    Returns:
        ``(initial (k P, n), seeded (k P,) bool)`` numpy arrays (zeros and all False for None).
    """
    P, k = config.population_size, config.swarms
    initial = np.zeros((k * P, n_dims), np.dtype(_dtype()))
    seeded = np.zeros(k * P, bool)
    if designs is None:
        return initial, seeded
    d = driver.initial_designs(designs, n_dims, P, initial.dtype)
    for s in range(k):
        initial[s * P:s * P + len(d)] = d
        seeded[s * P:s * P + len(d)] = True
    return initial, seeded


@partial(jit, static_argnames=("fitness_fn", "config", "n_dims"))
def _fresh_state(seed, fitness_args, initial=None, *, fitness_fn, config, n_dims):
    """State before generation 0 (nothing evaluated).  Generation 0 is then run by the very same
    compiled step as every later generation, so the fitness is compiled once.  ``initial``:
    the pair of :func:`initial_designs` (None: no designs given)."""
    algo, params = _make_algorithm(config, n_dims)
    P = config.population_size
    key = jax.random.PRNGKey(seed)
    key, k_init = jax.random.split(key)
    dummy = jnp.full((P, n_dims), 0.5, _dtype())
    if config.method in ("pso", "gbest_pso"):
        # personal bests at +inf: the first tell replaces all of them (= PSO's own init)
        init = lambda k: algo.init(k, dummy, jnp.full((P,), jnp.inf, _dtype()), params)
    else:
        init = lambda k: algo.init(k, jnp.full((n_dims,), config.init_mean, _dtype()), params)
    es_state = _per_swarm(config, init, k_init)
    # evosax initialises some leaves weakly typed (e.g. CMA-ES best_solution), while tell
    # returns them strongly typed; a changing carry type would retrace the step (and break
    # lax.scan), so strengthen every leaf now.
    es_state = jax.tree.map(lambda a: jnp.asarray(a, dtype=jnp.result_type(a)), es_state)
    aux0 = _aux_template(fitness_fn, config, n_dims, fitness_args)
    if initial is None:
        initial = (jnp.zeros((config.swarms * P, n_dims), _dtype()),
                   jnp.zeros(config.swarms * P, bool))
    return replicated(OptimiserState(es_state, key, jnp.full((n_dims,), 0.5, _dtype()),
                                     jnp.asarray(jnp.inf, _dtype()), aux0,
                                     jnp.asarray(-1, jnp.int32), jnp.asarray(True),
                                     jnp.asarray(initial[0], _dtype()),
                                     jnp.asarray(initial[1], bool)),
                      resolve_devices(config.devices))


def _per_swarm(config: OptimiserConfig, fn, key, *args):
    """``fn(key, *args)`` for one swarm; for k swarms vmapped over k keys and the leading
    axis k of ``args`` (states, populations, fitness)."""
    if config.swarms == 1:
        return fn(key, *args)
    return jax.vmap(fn)(jax.random.split(key, config.swarms), *args)


def _by_swarm(config: OptimiserConfig, a):
    """(k P, ...) -> (k, P, ...) for k > 1 swarms; unchanged for one."""
    return a if config.swarms == 1 else a.reshape((config.swarms, -1) + a.shape[1:])


def _flat(config: OptimiserConfig, a):
    return a if config.swarms == 1 else a.reshape((-1,) + a.shape[2:])


def _step_impl(state: OptimiserState, fitness_args=(), *, fitness_fn, config, n_dims):
    algo, params = _make_algorithm(config, n_dims)
    fresh = state.fresh
    key, k_ask, k_tell, k_pop = jax.random.split(state.key, 4)
    asked, es_asked = _per_swarm(config, lambda k, s: algo.ask(k, s, params), k_ask,
                                 state.es_state)
    asked = _flat(config, asked)
    uniform = jax.random.uniform(k_pop, asked.shape, _dtype())
    uniform = jnp.where(state.seeded[:, None], state.initial, uniform)
    population = jnp.where(fresh, uniform, _into_box(asked))
    if config.method == "gbest_pso":
        # evosax PSO knows no bounds.  The clipped position is what we tell it; the velocity
        # component that carried the particle out is turned back into the box (damped),
        # otherwise the swarm piles up exactly on the bound and stalls there.
        hit = _by_swarm(config, population != asked)
        velocity = jnp.where(hit, -config.pso_wall_reflection * es_asked.velocity,
                             es_asked.velocity)
        # only reachable with divergent user coefficients: keep inf/NaN out of the state
        velocity = jnp.where(jnp.isfinite(velocity) & ~fresh, velocity, 0.0)
        es_asked = es_asked.replace(velocity=velocity)
    raw, safe, aux = _evaluate(fitness_fn, population, fitness_args, config.devices)
    pop_k, safe_k = _by_swarm(config, population), _by_swarm(config, safe)
    es_told, _ = _per_swarm(config, lambda k, x, f, s: algo.tell(k, x, f, s, params), k_tell,
                            pop_k, safe_k, es_asked)
    if config.method == "pso":
        # generation 0 is MATLAB's initialisation: personal bests, initial velocities, no
        # adaptation step
        es_init = _per_swarm(config, lambda k, x, f: algo.init(k, x, f, params), k_tell,
                             pop_k, safe_k)
        es_told = jax.tree.map(lambda a, b: jnp.where(fresh, a, b), es_init, es_told)
    elif config.method == "cmaes":
        # generation 0 of CMA-ES only seeds the best-so-far; the distribution stays at its init
        es_told = jax.tree.map(lambda new, old: jnp.where(fresh, old, new), es_told, state.es_state)
    best_x, best_f, best_aux = _update_best(
        (state.best_x, state.best_fitness, state.best_aux), population, safe, aux)
    gen = state.generation + 1
    new_state = replicated(OptimiserState(es_told, key, best_x, best_f, best_aux, gen,
                                          jnp.asarray(False), state.initial, state.seeded),
                           resolve_devices(config.devices))
    return new_state, GenerationRecord(gen, population, raw, aux, best_f)


def _scan_impl(state: OptimiserState, fitness_args=(), *, fitness_fn, config, n_dims, length):
    def body(s, _):
        return _step_impl(s, fitness_args, fitness_fn=fitness_fn, config=config, n_dims=n_dims)

    return jax.lax.scan(body, state, None, length=length)


# one compiled program per generation step (or scan of steps), with or without XLA's fusion
# (OptimiserConfig.xla_fusion)
_STEP = {f: jit(_step_impl, fusion=f, static_argnames=("fitness_fn", "config", "n_dims"))
         for f in (False, True)}
_SCAN = {f: jit(_scan_impl, fusion=f, static_argnames=("fitness_fn", "config", "n_dims", "length"))
         for f in (False, True)}
