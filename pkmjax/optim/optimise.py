"""Box-constrained black-box minimisation over the unit box [0, 1]^n (PSO / CMA-ES).

Methods: ``"pso"`` (default), the particle swarm of MATLAB's ``particleswarm`` that produced
the paper's published runs (adaptive random neighbourhoods and inertia, :mod:`pkmjax.optim.pso`);
``"gbest_pso"``, evosax's global-best PSO; ``"cmaes"``, evosax's CMA-ES.

A small pure-functional wrapper around the algorithms: the whole generation (ask, clip to the
box, evaluate, sanitise, tell, best-so-far bookkeeping) is one jitted function of a pytree
state, so it can be driven either from a Python loop (:func:`run`, with a progress callback)
or as a single :func:`jax.lax.scan` (:func:`run_scan`); both give bitwise identical results.

Design parameters are expected to be mapped to [0, 1]^n by the caller; the wrapper guarantees
that ``fitness_fn`` never sees a point outside that box and never feeds a non-finite fitness
to the optimiser.

The jitted pieces are cached on the ``fitness_fn`` object and the config (seed and number
of generations excluded), so repeated runs, e.g. over seeds, compile once.

Shapes: ``P`` = population size, ``n`` = number of design variables, ``G`` = generations
(after generation 0, the evaluated uniform initial population).

This module holds the result type and the drivers; the settings live in
:mod:`pkmjax.optim.config`, the jitted generation in :mod:`pkmjax.optim.generation` and the
multi-device evaluation in :mod:`pkmjax.backend.sharding`, and every name of those is importable from
here too.
"""
from __future__ import annotations

import sys
import time
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pkmjax.backend.sharding import (
    FitnessFn,
    replicated_shapes,
    resolve_devices,
)
from pkmjax.optim.config import (
    OptimiserConfig,
)
from pkmjax.optim.driver import drive
from pkmjax.optim.generation import (
    _SCAN,
    _STEP,
    GenerationRecord,
    OptimiserState,
    _fresh_state,
    _static_args,
    initial_designs,
)

__all__ = ["OptimiserResult", "make_init", "make_generation_step", "compile_generation", "run",
           "run_scan", "progress_printer"]


class OptimiserResult(NamedTuple):
    """Outcome of :func:`run` / :func:`run_scan`.

    Attributes:
        best_x: (n,) best point found.
        best_fitness: () its fitness (sanitised: :data:`FAILED_FITNESS` if nothing succeeded).
        best_aux: aux pytree of the best point (leading axis removed), or None.
        history_best: (G+1,) best fitness so far after each generation.
        populations: (G+1, P, n) evaluated points ((G+1, k P, n) for k swarms).
        fitness: (G+1, P) raw fitness of those points.
        aux: aux stacked, leading axes (G+1, P).
        n_evaluations: k P (G+1).
        wall_times: (G+1,) seconds per generation (numpy) for :func:`run`, None for
            :func:`run_scan`.  Generations 0 and 1 include compilation.
        wall_time_total: seconds for the whole optimisation, compilation included.
        final_state: the last :class:`OptimiserState` (e.g. to continue with more steps).
        config: the :class:`OptimiserConfig` used.
    """

    best_x: jax.Array
    best_fitness: jax.Array
    best_aux: Any
    history_best: jax.Array
    populations: jax.Array
    fitness: jax.Array
    aux: Any
    n_evaluations: int
    wall_times: np.ndarray | None
    wall_time_total: float
    final_state: OptimiserState
    config: OptimiserConfig


# ----------------------------------------------------------------------------------------------
# building blocks


def make_init(fitness_fn: FitnessFn, config: OptimiserConfig, n_dims: int, fitness_args=(),
              initial=None):
    """Generation 0 as ``init() -> (OptimiserState, GenerationRecord)``.

    Evaluates a seeded uniform population (P, n) in the box with the same compiled step as
    every later generation; ``initial`` (d, n) designs in the box (d <= P), if given, take the
    first d rows of every swarm (:func:`initial_designs`; the program does not depend on d).
    PSO is initialised from it (its personal bests); CMA-ES starts at ``config.init_mean``
    with ``config.init_std`` and uses the population only for the best-so-far / history.
    """
    static = _static_args(fitness_fn, config, n_dims)
    seed = jnp.asarray(config.seed, jnp.uint32)
    rows = None if initial is None else initial_designs(config, n_dims, initial)

    def init():
        state = _fresh_state(seed, fitness_args, rows, **static)
        return _STEP[config.xla_fusion](state, fitness_args, **static)

    return init


def make_generation_step(fitness_fn: FitnessFn, config: OptimiserConfig, n_dims: int,
                         fitness_args=()):
    """One generation as a jitted pure ``step(state) -> (state, record)``.

    ask -> clip into [0, 1]^n -> ``fitness_fn`` -> non-finite to :data:`FAILED_FITNESS` ->
    tell (with the clipped population, so evosax's state describes the points actually
    evaluated) -> best-so-far update.  For PSO, velocity components that were clipped are
    reflected and damped (``config.pso_wall_reflection``) so particles do not keep pushing
    against, or get stuck on, the bound.

    The compiled step is cached on (``fitness_fn`` object, config without seed/generations,
    n_dims): pass the same function object to reuse it.

    Args:
        fitness_fn: jittable ``(P, n, *fitness_args) -> ((P,), aux)``; aux a pytree with
            leading axis P or None.
        config: :class:`OptimiserConfig`.
        n_dims: n.
        fitness_args: pytree of arrays passed to ``fitness_fn`` as traced arguments (e.g. the
            task), so one compilation serves all values of the same shapes.

    Returns:
        ``step(OptimiserState) -> (OptimiserState, GenerationRecord)``.
    """
    static = _static_args(fitness_fn, config, n_dims)
    return lambda state: _STEP[config.xla_fusion](state, fitness_args, **static)


def compile_generation(fitness_fn: FitnessFn, config: OptimiserConfig, n_dims: int,
                       fitness_args=()):
    """Compile the program of one generation (the step :func:`make_init`,
    :func:`make_generation_step` and :func:`run` call) for these shapes, without running it.

    Returns the compiled executable, ``compiled(state, fitness_args) -> (state, record)``.  Its
    use is the side effect: with JAX's persistent compilation cache on
    (``jax_compilation_cache_dir``), a later :func:`run` with the same shapes loads the program
    instead of compiling it.  The state's shapes carry the sharding of the real state (over
    the swarm mesh with ``config.devices``), else the program compiled here would be another
    one than the run's: a single-device program where the run's is sharded."""
    static = _static_args(fitness_fn, config, n_dims)
    seed = jnp.asarray(config.seed, jnp.uint32)
    state = replicated_shapes(
        jax.eval_shape(lambda s, a: _fresh_state(s, a, **static), seed, fitness_args),
        resolve_devices(config.devices))
    return _STEP[config.xla_fusion].lower(state, fitness_args, **static).compile()


def _result(state, records: GenerationRecord, config, wall_times, wall_total) -> OptimiserResult:
    return OptimiserResult(
        best_x=state.best_x, best_fitness=state.best_fitness, best_aux=state.best_aux,
        history_best=records.best_fitness, populations=records.population,
        fitness=records.fitness, aux=records.aux,
        n_evaluations=config.swarms * config.population_size * (config.generations + 1),
        wall_times=wall_times, wall_time_total=wall_total, final_state=state, config=config)


# ----------------------------------------------------------------------------------------------
# drivers


def run(fitness_fn: FitnessFn, n_dims: int, config: OptimiserConfig = OptimiserConfig(),
        callback: Callable[[int, GenerationRecord, OptimiserState], Any] | None = None,
        fitness_args=(), initial=None) -> OptimiserResult:
    """Minimise ``fitness_fn`` over [0, 1]^n: generation 0 plus ``config.generations`` steps.

    One jitted call per generation from the driver's loop (:func:`pkmjax.optim.driver.drive`),
    so ``callback(gen, record, state)`` is called after every generation (gen = 0..G), e.g.
    :func:`progress_printer`.

    Args:
        fitness_fn: jittable ``(P, n) -> (fitness (P,), aux)``.
        n_dims: n.
        config: :class:`OptimiserConfig`.
        callback: optional ``callback(gen: int, record: GenerationRecord, state)``.
        fitness_args: pytree of arrays passed to ``fitness_fn`` (traced).
        initial: optional (d, n) designs in [0, 1]^n, d <= P, that generation 0 evaluates in
            its first d rows (of every swarm), e.g. earlier runs' best designs.

    Returns:
        :class:`OptimiserResult` with per-generation ``wall_times`` (G+1,).

    Example:
        >>> res = run(lambda x: (jnp.sum((x - 0.3) ** 2, axis=1), None), 2,
        ...           OptimiserConfig(population_size=8, generations=5),
        ...           initial=[[0.3, 0.3]])
        >>> float(res.best_fitness)
        0.0
    """
    init = make_init(fitness_fn, config, n_dims, fitness_args, initial)
    step = make_generation_step(fitness_fn, config, n_dims, fitness_args)
    run_ = drive(init, step, config.generations, callback)
    return _result(run_.state, run_.records, config, run_.wall_times, run_.wall_total)


def run_scan(fitness_fn: FitnessFn, n_dims: int,
             config: OptimiserConfig = OptimiserConfig(), fitness_args=(),
             initial=None) -> OptimiserResult:
    """Same as :func:`run` (bitwise identical result) with the G steps in one ``lax.scan``.

    No callback and no per-generation timing (``wall_times`` is None).
    """
    init = make_init(fitness_fn, config, n_dims, fitness_args, initial)
    static = _static_args(fitness_fn, config, n_dims)
    t_start = time.perf_counter()
    # generation 0 through the very same jitted step as run()
    state, record0 = init()
    state, records = _SCAN[config.xla_fusion](state, fitness_args, length=config.generations,
                                              **static)
    records = jax.tree.map(lambda a, b: jnp.concatenate([a[None], b]), record0, records)
    jax.block_until_ready((state, records))
    return _result(state, records, config, None, time.perf_counter() - t_start)


def progress_printer(generations: int, every: int = 1, stream=None):
    """A ``callback`` for :func:`run` printing ``gen g/G  best f  elapsed  ETA`` lines.

    Elapsed time counts from the creation of the printer.  The ETA extrapolates the mean time per generation since generation 1 finished (so the
    compilation in generations 0 and 1 does not inflate it).
    """
    t = {"start": time.perf_counter()}

    def callback(gen, record, state):
        now = time.perf_counter()
        if gen == 1:
            t["ref"] = now
        if gen % every and gen != generations:
            return
        elapsed = now - t["start"]
        if gen >= 2:
            eta = f"{(now - t['ref']) / (gen - 1) * (generations - gen):.1f}s"
        else:
            eta = "?"
        print(f"gen {gen:>{len(str(generations))}}/{generations}  "
              f"best {float(record.best_fitness):.6g}  elapsed {elapsed:.1f}s  eta {eta}",
              file=stream if stream is not None else sys.stderr, flush=True)

    return callback
