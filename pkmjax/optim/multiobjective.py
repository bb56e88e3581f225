"""Multi-objective minimisation over the unit box [0, 1]^n: NSGA-II or MOPSO, one jitted call
per generation (ask, batched evaluation of every objective, tell, archive update, hypervolume).

The fitness is ``fitness_fn(population (P, n), *fitness_args) -> (objectives (P, k),
violation (P,), aux)``: objectives to minimise and a constraint violation >= 0 (0: feasible),
ranked by Deb's constrained domination (:mod:`pkmjax.optim.pareto`).  A non-finite objective or
violation is an evaluation failure: the point gets :data:`FAILED` everywhere, so it never
enters a front that holds anything else.

Both methods keep an external :class:`pkmjax.optim.pareto.Archive` of the non-dominated points
evaluated so far (A slots, default P) with the fitness's aux of each member; its hypervolume
against ``config.reference_point`` (feasible members only) is recorded after every
generation.

Example:
    >>> def zdt1(x):
    ...     f1 = x[:, 0]; g = 1 + 9 * x[:, 1:].mean(1)
    ...     return jnp.stack([f1, g * (1 - jnp.sqrt(f1 / g))], 1), jnp.zeros(len(x)), None
    >>> res = run_mo(zdt1, 30, 2, MOConfig("nsga2", 100, 200, reference_point=(1.1, 1.1)))
    >>> res.archive.f[res.archive.mask]        # the front
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pkmjax.backend.compile import jit
from pkmjax.backend.sharding import fitness_on_devices, replicated, resolve_devices
from pkmjax.optim.driver import drive, initial_designs
from pkmjax.optim.mopso import MOPSO, VARIANTS
from pkmjax.optim.nsga2 import NSGA2
from pkmjax.optim.pareto import TRUNCATIONS, Archive, archive_init, archive_update, hypervolume, igd

__all__ = ["MOConfig", "MOState", "MORecord", "MOResult", "run_mo", "initial_population",
           "truncation_of", "FAILED", "MO_METHODS"]

FAILED = 1e30
MO_METHODS = ("nsga2", "mopso")


@dataclass(frozen=True)
class MOConfig:
    """Settings of a multi-objective run (validated; hashable).

    Attributes:
        method: ``"nsga2"`` or ``"mopso"``.
        population_size: P (NSGA-II >= 4, MOPSO >= 2).
        generations: G >= 1 after generation 0 (a uniform random population); P (G + 1)
            evaluations.
        seed: PRNG seed; the same config gives a bitwise identical result.
        archive_size: A, slots of the external archive (default P).
        reference_point: (k,) hypervolume reference point, or None for no hypervolume
            history (exact for k = 2 and 3).
        divisions: MOPSO's grid cells per objective (20).
        mopso_variant: ``"smpso"`` (default; Nebro et al. 2009) or ``"coello"`` (Coello
            Coello et al. 2004 with the reference toolbox's settings), see
            :mod:`pkmjax.optim.mopso`.  SMPSO converges on multimodal problems where
            Coello's ends on a local front (ZDT4: 99.1 % of the true front's hypervolume
            against 0, DTLZ1: 93.6 % against 0; median of 3 seeds at 100 x 200) and matches
            or beats it on ZDT1, ZDT2, ZDT6 and DTLZ2.
        mopso_weights: MOPSO's (inertia, c1, c2), each of c1 and c2 a number or a (low, high)
            range drawn per particle and generation; None (default) the variant's: SMPSO's
            (0.1, (1.5, 2.5), (1.5, 2.5)), Coello's (0.4, 2.0, 2.0).  Coello's weights sit
            at the edge of the swarm's stability region (c1 + c2 = 4): the oscillation helps
            where the optimum lies on a bound (ZDT1, ZDT2: 97-98 % of the true front's
            hypervolume at 100 x 200) but keeps the swarm off an interior one (DTLZ2, 500
            archive slots: 75-78 %, against 96 % with (0.4, 1.0, 1.0)).
        truncation: how a full archive drops points: ``"crowding"`` (crowding distance),
            ``"spread"`` (SPEA2's nearest-neighbour truncation) or ``"auto"`` (default:
            crowding for two objectives, spread for three, where the crowding distance leaves
            holes in the front).  A three-objective front needs more slots than two: an
            evenly spread set of A points on DTLZ2's octant holds 92 % (A = 100), 95.6 %
            (300) and 96.7 % (500) of the true front's hypervolume.
        xla_fusion: compile the generation with XLA's fusion pass.  ``False`` (default, as
            :class:`pkmjax.optim.config.OptimiserConfig`) suits a robot fitness on the CPU;
            ``True`` compiles a cheap analytic fitness (ZDT, DTLZ) in less than half the
            time and runs it faster.
        devices: the population axis of every evaluation over devices, as
            :class:`~pkmjax.optim.config.OptimiserConfig`'s: ``"auto"`` (default) over every
            local CPU device when there are several, an int k over the first k devices, None
            unsharded.  The result does not depend on it.
    """

    method: str = "nsga2"
    population_size: int = 100
    generations: int = 30
    seed: int = 0
    archive_size: int | None = None
    reference_point: tuple | None = None
    divisions: int = 20
    mopso_variant: str = "smpso"
    mopso_weights: tuple | None = None
    truncation: str = "auto"
    xla_fusion: bool = False
    devices: int | str | None = "auto"

    def __post_init__(self):
        if self.method not in MO_METHODS:
            raise ValueError(f"unknown multi-objective method {self.method!r} (choose one of "
                             f"{', '.join(map(repr, MO_METHODS))})")
        p_min = 4 if self.method == "nsga2" else 2
        for name, low in (("population_size", p_min), ("generations", 1), ("divisions", 1)):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < low:
                raise ValueError(f"{name} must be an int >= {low} for {self.method!r}, got {v!r}")
        if not isinstance(self.seed, int) or not 0 <= self.seed < 2**32:
            raise ValueError(f"seed must be an int in [0, 2**32), got {self.seed!r}")
        if self.archive_size is not None and not (isinstance(self.archive_size, int)
                                                  and self.archive_size >= 1):
            raise ValueError(f"archive_size must be None or an int >= 1, got {self.archive_size!r}")
        if self.reference_point is not None:
            ref = tuple(float(r) for r in self.reference_point)
            if not all(math.isfinite(r) for r in ref) or len(ref) not in (2, 3):
                raise ValueError("reference_point must be 2 or 3 finite numbers, got "
                                 f"{self.reference_point!r}")
            object.__setattr__(self, "reference_point", ref)
        if self.mopso_variant not in VARIANTS:
            raise ValueError(f"unknown MOPSO variant {self.mopso_variant!r} (choose one of "
                             f"{', '.join(map(repr, VARIANTS))})")
        if self.mopso_weights is not None:
            object.__setattr__(self, "mopso_weights", _weights(self.mopso_weights))
        if self.truncation not in ("auto",) + TRUNCATIONS:
            raise ValueError(f"unknown truncation {self.truncation!r} (choose one of 'auto', "
                             f"{', '.join(map(repr, TRUNCATIONS))})")
        if not isinstance(self.xla_fusion, bool):
            raise ValueError(f"xla_fusion must be True or False, got {self.xla_fusion!r}")
        if not (self.devices is None or self.devices == "auto"
                or (isinstance(self.devices, int) and not isinstance(self.devices, bool)
                    and self.devices >= 1)):
            raise ValueError(f"devices must be 'auto', None or an int >= 1, got "
                             f"{self.devices!r}")


def _weights(w):
    """(inertia, (c1_min, c1_max), (c2_min, c2_max)) from the config's mopso_weights."""
    def number(c):
        return (isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c)
                and c >= 0)
    def weight(c):
        if number(c):
            return (float(c), float(c))
        if isinstance(c, (tuple, list)) and len(c) == 2 and all(map(number, c)) and c[0] <= c[1]:
            return (float(c[0]), float(c[1]))
        return None
    w = tuple(w) if isinstance(w, (tuple, list)) else ()
    c = [weight(c) for c in w[1:]]
    if len(w) != 3 or not number(w[0]) or None in c:
        raise ValueError("mopso_weights must be three finite numbers >= 0 (inertia, c1, c2), "
                         f"c1 and c2 optionally (low, high) ranges, got {w!r}")
    return (float(w[0]), *c)


class MOState(NamedTuple):
    """Carry of one generation: algo_state (NSGA-II or MOPSO state), archive, key, generation
    () int32 (0 after generation 0), fresh () bool (before generation 0, which evaluates
    :func:`initial_population`)."""

    algo_state: Any
    archive: Archive
    key: jax.Array
    generation: jax.Array
    fresh: jax.Array


class MORecord(NamedTuple):
    """Per generation: generation, hypervolume () of the archive's feasible members (NaN
    without a reference point), igd () of the archive's feasible members against the
    reference front passed to :func:`run_mo` (NaN without one), archive_count (),
    feasible_count () of the archive, population (P, n), objectives (P, k), violation (P,) as
    evaluated (sanitised)."""

    generation: jax.Array
    hypervolume: jax.Array
    igd: jax.Array
    archive_count: jax.Array
    feasible_count: jax.Array
    population: jax.Array
    objectives: jax.Array
    violation: jax.Array


class MOResult(NamedTuple):
    """Outcome of :func:`run_mo`: archive (the front: ``archive.x[archive.mask]``, ...),
    history (:class:`MORecord` stacked over G + 1 generations), final_state, n_evaluations,
    wall_times (G + 1,) seconds (generation 0 includes compilation), config."""

    archive: Archive
    history: MORecord
    final_state: MOState
    n_evaluations: int
    wall_times: np.ndarray
    config: MOConfig


def truncation_of(config: MOConfig, n_objectives: int) -> str:
    """The archive truncation a run uses (``config.truncation`` with "auto" resolved)."""
    if config.truncation != "auto":
        return config.truncation
    return "crowding" if n_objectives <= 2 else "spread"


def _algorithm(config: MOConfig, n_dims: int, n_obj: int, generations):
    """The algorithm object and its params; ``generations`` () may be traced (MOPSO's
    mutation schedule), so runs of any length share one compiled step."""
    if config.method == "nsga2":
        algo = NSGA2(config.population_size, n_dims)
        return algo, algo.default_params
    algo = MOPSO(config.population_size, n_dims, config.archive_size, config.divisions,
                 truncation_of(config, n_obj), config.mopso_variant)
    params = algo.default_params(generations)
    if config.mopso_weights is None:
        return algo, params
    w, c1, c2 = (jnp.asarray(c, params.inertia.dtype) for c in config.mopso_weights)
    return algo, params._replace(inertia=w, c1_min=c1[0], c1_max=c1[1], c2_min=c2[0],
                                 c2_max=c2[1])


def _sanitise(f, v):
    bad = ~jnp.all(jnp.isfinite(f), axis=1) | ~jnp.isfinite(v)
    return (jnp.where(bad[:, None], FAILED, f).astype(f.dtype),
            jnp.where(bad, FAILED, jnp.maximum(v, 0.0)).astype(f.dtype))


def _evaluate(fitness_fn, population, fitness_args, devices=None):
    out = fitness_on_devices(fitness_fn, devices)(population, *fitness_args)
    if not (isinstance(out, tuple) and len(out) == 3):
        raise TypeError("fitness_fn must return (objectives (P, k), violation (P,), aux)")
    f, v, aux = out
    f, v = jnp.asarray(f, population.dtype), jnp.asarray(v, population.dtype)
    P = population.shape[0]
    if f.ndim != 2 or f.shape[0] != P or v.shape != (P,):
        raise ValueError(f"fitness_fn returned objectives {f.shape} and violation {v.shape}, "
                         f"expected ({P}, k) and ({P},)")
    return (*_sanitise(f, v), aux)


def _fresh(seed, generations, fitness_args, *, fitness_fn, config, n_dims, n_obj):
    algo, params = _algorithm(config, n_dims, n_obj, generations)
    P, dt = config.population_size, jnp.result_type(float)
    key = jax.random.PRNGKey(seed)
    x = jnp.full((P, n_dims), 0.5, dt)
    f = jnp.full((P, n_obj), FAILED, dt)
    v = jnp.full((P,), FAILED, dt)
    aux = jax.eval_shape(lambda p, a: _evaluate(fitness_fn, p, a, config.devices)[2],
                         jax.ShapeDtypeStruct((P, n_dims), dt), fitness_args)
    one = jax.tree.map(lambda leaf: jax.ShapeDtypeStruct(leaf.shape[1:], leaf.dtype), aux)
    arch = archive_init(config.archive_size or P, n_dims, n_obj, dt, one)
    # replicated over the devices like every later state (one compile of the step)
    return replicated(MOState(algo.init(key, x, f, v, params), arch, key,
                              jnp.asarray(-1, jnp.int32), jnp.asarray(True)),
                      resolve_devices(config.devices))


def _step(state: MOState, generations, x0, fitness_args, reference_front, *, fitness_fn, config,
          n_dims, n_obj):
    algo, params = _algorithm(config, n_dims, n_obj, generations)
    key, k_ask, k_tell = jax.random.split(state.key, 3)
    if config.method == "mopso":
        asked, asked_state = algo.ask(k_ask, state.algo_state, params)
    else:
        asked, asked_state = algo.ask(k_ask, state.algo_state, params), state.algo_state
    x = jnp.where(state.fresh, x0, jnp.clip(asked, 0.0, 1.0))
    f, v, aux = _evaluate(fitness_fn, x, fitness_args, config.devices)
    told = algo.tell(k_tell, x, f, v, asked_state, params)
    started = algo.init(k_tell, x, f, v, params)
    algo_state = jax.tree.map(lambda a, b: jnp.where(state.fresh, a, b), started, told)
    # the driver's archive also keeps every member's aux; MOPSO's own archive (its leaders)
    # holds the same points
    archive = archive_update(state.archive, x, f, v, aux=aux,
                             truncation=truncation_of(config, n_obj))
    feasible = archive.mask & (archive.v <= 0)
    if config.reference_point is None:
        hv = jnp.asarray(jnp.nan, x.dtype)
    else:
        hv = hypervolume(archive.f, jnp.asarray(config.reference_point, x.dtype), feasible)
    if reference_front is None:
        distance = jnp.asarray(jnp.nan, x.dtype)
    else:
        distance = igd(archive.f, reference_front, feasible)
    gen = state.generation + 1
    record = MORecord(gen, hv, distance, jnp.sum(archive.mask), jnp.sum(feasible), x, f, v)
    state = replicated(MOState(algo_state, archive, key, gen, jnp.asarray(False)),
                       resolve_devices(config.devices))
    return state, record


_STATIC = ("fitness_fn", "config", "n_dims", "n_obj")
_FRESH = {f: jit(_fresh, fusion=f, static_argnames=_STATIC) for f in (False, True)}
_STEP = {f: jit(_step, fusion=f, static_argnames=_STATIC) for f in (False, True)}


def initial_population(config: MOConfig, n_dims: int, designs=None):
    """Generation 0: (P, n) uniform in the box from the config's seed, its first rows
    replaced by ``designs`` (d, n) (d <= P; e.g. known good designs to start from)."""
    key = jax.random.fold_in(jax.random.PRNGKey(config.seed), 1)
    x0 = np.array(jax.random.uniform(key, (config.population_size, n_dims),
                                     jnp.result_type(float)))
    if designs is not None:
        d = initial_designs(designs, n_dims, config.population_size, x0.dtype)
        x0[:len(d)] = d
    return jnp.asarray(x0)


def run_mo(fitness_fn: Callable, n_dims: int, n_objectives: int, config: MOConfig = MOConfig(),
           callback: Callable[[int, MORecord, MOState], Any] | None = None, fitness_args=(),
           initial=None, reference_front=None) -> MOResult:
    """Minimise ``fitness_fn``'s k objectives over [0, 1]^n: generation 0 (uniform) plus
    ``config.generations`` generations, one jitted call each from the driver's loop
    (:func:`pkmjax.optim.driver.drive`); ``callback(gen, record, state)`` after every
    generation (e.g. progress).

    Args:
        fitness_fn: jittable ``(P, n, *fitness_args) -> ((P, k), (P,), aux)``; the same object
            reuses the compiled step.
        n_dims: n.  n_objectives: k.
        config: :class:`MOConfig`.
        fitness_args: pytree of arrays passed to ``fitness_fn`` as traced arguments.
        initial: optional designs (d, n) that replace the first rows of generation 0
            (:func:`initial_population`).
        reference_front: optional (R, k) points of the true front (e.g. an analytic one): the
            archive's IGD against it is recorded after every generation (``history.igd``).

    Returns:
        :class:`MOResult`.
    """
    if not isinstance(config, MOConfig):
        raise TypeError(f"config must be an MOConfig, got {type(config).__name__}")
    if config.reference_point is not None and len(config.reference_point) != n_objectives:
        raise ValueError(f"reference_point has {len(config.reference_point)} entries for "
                         f"{n_objectives} objectives")
    if reference_front is not None:
        reference_front = jnp.asarray(reference_front, jnp.result_type(float))
        if (reference_front.ndim != 2 or reference_front.shape[1] != n_objectives
                or reference_front.shape[0] < 1
                or not bool(jnp.all(jnp.isfinite(reference_front)))):
            raise ValueError(f"reference_front must be finite with shape (R, {n_objectives}), "
                             f"got {reference_front.shape}")
    static = dict(fitness_fn=fitness_fn, n_dims=int(n_dims), n_obj=int(n_objectives),
                  config=dataclasses.replace(config, seed=0, generations=1))
    total = jnp.asarray(config.generations, jnp.result_type(float))
    state = _FRESH[config.xla_fusion](jnp.asarray(config.seed, jnp.uint32), total, fitness_args,
                                      **static)
    x0 = initial_population(config, n_dims, initial)
    step = lambda s: _STEP[config.xla_fusion](s, total, x0, fitness_args, reference_front,
                                              **static)
    # generation 0 runs through the very same compiled step, from the fresh state
    run_ = drive(lambda: step(state), step, config.generations, callback)
    return MOResult(run_.state.archive, run_.records, run_.state,
                    config.population_size * (config.generations + 1), run_.wall_times, config)
