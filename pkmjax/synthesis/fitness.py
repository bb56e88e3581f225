"""The fitness of a design space: ``make_fitness`` -> f(u (P, n)) -> (fitness (P,), Diagnostics).

A whole swarm is one batched, jitted call with masked hierarchical constraints (the ladder:
:mod:`pkmjax.synthesis.ladder`), no early abort.  The pieces, in pipeline order: the task
(:mod:`pkmjax.task.tasks`), the settings (:mod:`pkmjax.synthesis.settings`), the checks
(:mod:`pkmjax.synthesis.checks`), the stages of one design (:mod:`pkmjax.synthesis.stages`) and of a swarm
(:mod:`pkmjax.synthesis.swarm`).  Their names are re-exported here.
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from pkmjax.backend.compile import jit
from pkmjax.synthesis.design import DesignSpace
from pkmjax.synthesis.family import FamilySpace
from pkmjax.synthesis.free_rotation import evaluate_swarm_free_rotation
from pkmjax.synthesis.objectives import OBJECTIVES
from pkmjax.synthesis.settings import default_limits
from pkmjax.synthesis.swarm import (
    _sanitise_design,
    evaluate_swarm,
    scan_chunk_size,
    scan_chunk_wide_size,
    trajectory_chunk_size,
)
from pkmjax.synthesis.types import FitnessSettings, Limits, RobotLimits
from pkmjax.task.scenario import Scenario, get_scenario
from pkmjax.task.tasks import Task


def _quantised_words_f32(u):
    """(lo, hi) uint32 words of round(u * 1e12) = lo + 2**31 hi for float32 u in [0, 1],
    computed exactly in 32-bit integers: the float64 quantisation of the same value (u * 1e12
    is exact in float64 for a float32 u: 24 + 28 bits), so a float32 design gets the key of
    the float64 design of the same value."""
    bits = jax.lax.bitcast_convert_type(u, jnp.uint32)
    expo = (bits >> 23) & 0xFF
    mant = (bits & 0x7FFFFF) | 0x800000
    # u * 1e12 = mant * 5**12 * 2**(expo - 150 + 12); shift = 138 - expo >= 11 for u <= 1
    shift = (jnp.int32(138) - expo.astype(jnp.int32)).astype(jnp.uint32)
    c_hi, c_lo = jnp.uint32(5**12 >> 16), jnp.uint32(5**12 & 0xFFFF)
    m_hi, m_lo = mant >> 16, mant & 0xFFFF
    mid = m_hi * c_lo + m_lo * c_hi  # < 2**29
    low = m_lo * c_lo
    p_lo = low + (mid << 16)
    p_hi = m_hi * c_hi + (mid >> 16) + (p_lo < low).astype(jnp.uint32)
    # round half to even of (p_hi, p_lo) / 2**shift, shift in [11, 63] (larger: 0)
    small = shift < 32
    s_small = jnp.where(small, shift, 1)
    s_big = jnp.where(small, 32, jnp.minimum(shift, 63)) - 32
    r_lo = jnp.where(small, (p_lo >> s_small) | (p_hi << (32 - s_small)), p_hi >> s_big)
    r_hi = jnp.where(small, p_hi >> s_small, 0)
    # the bits shifted out: the half bit and whether any lower bit is set
    k = jnp.minimum(shift, 63) - 1  # position of the half bit
    half = jnp.where(k < 32, (p_lo >> jnp.minimum(k, 31)) & 1,
                     (p_hi >> (jnp.maximum(k, 32) - 32)) & 1)
    below_lo = jnp.where(k < 32, p_lo & ((jnp.uint32(1) << jnp.minimum(k, 31)) - 1), p_lo)
    below_hi = jnp.where(k < 32, 0, p_hi & ((jnp.uint32(1) << (jnp.maximum(k, 32) - 32)) - 1))
    sticky = (below_lo | below_hi) != 0
    up = (half == 1) & (sticky | ((r_lo & 1) == 1))
    q_lo = r_lo + up.astype(jnp.uint32)
    q_hi = r_hi + (q_lo < r_lo).astype(jnp.uint32)
    zero = (expo == 0) | (shift > 63)
    q_lo, q_hi = jnp.where(zero, 0, q_lo), jnp.where(zero, 0, q_hi)
    return q_lo & 0x7FFFFFFF, (q_hi << 1) | (q_lo >> 31)


def design_hash(u):
    """uint32 hash of a design vector (its values quantised to 1e-12), for seeding its IK
    restarts: equal designs get equal keys wherever they sit in a swarm, and a float32
    design the key of the float64 design of the same value."""
    if u.dtype == jnp.float32:
        lo, hi = _quantised_words_f32(_sanitise_design(u))
    else:
        q = jnp.round(_sanitise_design(u) * 1e12)
        lo = jnp.mod(q, 2.0**31).astype(jnp.uint32)
        hi = jnp.floor(q / 2.0**31).astype(jnp.uint32)
    primes = jnp.asarray([2654435761, 2246822519, 3266489917, 668265263, 374761393],
                         jnp.uint32)
    w = primes[jnp.arange(u.shape[-1]) % primes.shape[0]]
    h = jnp.sum(lo * w + hi * (w ^ jnp.uint32(0x9E3779B9)), dtype=jnp.uint32)
    return h ^ (h >> 15)


def design_key(u, seed: int = 0):
    """The PRNG key the fitness uses for design u's IK restarts."""
    return jax.random.fold_in(jax.random.PRNGKey(seed), design_hash(jnp.asarray(u)))


def seed_design(space, u):
    """The part of design u that seeds its IK restarts (:func:`design_key`): u itself, or
    a structure family's own design (:meth:`~pkmjax.synthesis.family.FamilySpace.seed_design`)."""
    return space.seed_design(u) if isinstance(space, FamilySpace) else u


def check_space(space) -> DesignSpace:
    """``space`` if it is a 3T3R :class:`~pkmjax.synthesis.design.DesignSpace` (or
    :class:`~pkmjax.synthesis.family.FamilySpace`), else a TypeError that says how to get
    one (a ValueError for a lower class's space)."""
    if isinstance(space, (DesignSpace, FamilySpace)):
        if space.mobility != "3T3R":
            raise ValueError(f"{space.name} is a {space.mobility} design space: the 3T3R "
                             f"fitness and refinement do not apply (pkmjax.Problem evaluates "
                             f"it with pkmjax.synthesis.mobility)")
        return space
    hint = (f"; for a paper robot: pkmjax.paper.design_space({space!r})"
            if isinstance(space, str) else "")
    raise TypeError(f"expected a DesignSpace, got {space!r}{hint}")


def make_design_evaluator(space: DesignSpace, scenario: Scenario | str = "paper",
                          settings: FitnessSettings = FitnessSettings(),
                          with_solution: bool = True):
    """Batched evaluation of designs: ``evaluate(pop (P, n), task, limits) ->
    (Diagnostics, q (P, T, m, n))`` (only Diagnostics with ``with_solution=False``).

    ``space``: any :class:`~pkmjax.synthesis.design.DesignSpace` (the paper robots:
    :func:`pkmjax.paper.design_space`); ``scenario``: its energy scale.
    The core of :func:`make_fitness` (see :func:`evaluate_swarm`); the joint trajectories are
    what gradient refinement (:mod:`pkmjax.synthesis.refine`) differentiates around.  Compiled
    programs are shared per (design space structure, scenario, settings, with_solution):
    objectives, limits, tasks and the space's robot limits (:attr:`DesignSpace.limits`:
    speeds, joint ranges, yield strength) are traced arguments, so one program serves
    them all."""
    return DesignEvaluator(check_space(space), get_scenario(scenario), settings,
                           bool(with_solution))


class DesignEvaluator:
    """``evaluate(pop (P, n), task, limits) -> Diagnostics (P,)`` (and the joint trajectories
    (P, T, m, n) with ``with_solution``) of a design space's designs: the batched, jitted
    call of :func:`make_design_evaluator`.

    Attributes:
        space: the :class:`~pkmjax.synthesis.design.DesignSpace`.
        scenario: the :class:`~pkmjax.task.scenario.Scenario` (its energy scale).
        settings: the :class:`~pkmjax.synthesis.types.FitnessSettings`.
        with_solution: whether the joint trajectories are returned too.
    """

    def __init__(self, space: DesignSpace, scenario: Scenario, settings: FitnessSettings,
                 with_solution: bool):
        self.space, self.scenario, self.settings = space, scenario, settings
        self.with_solution = with_solution
        self._core = _design_evaluator(space.structure(), scenario, settings, with_solution)
        self._robot_limits = space.limits

    @property
    def n_dims(self) -> int:
        return self.space.n_dims

    def __call__(self, pop, task: Task, limits: Limits):
        pop = jnp.asarray(pop)
        space = self.space
        if pop.ndim != 2 or pop.shape[-1] != space.n_dims:
            raise ValueError(f"population must have shape (P, {space.n_dims}) for robot "
                             f"{space.name} ({space.label}), got {pop.shape}")
        K = len(OBJECTIVES)
        for name in ("objective_weights", "objective_limits"):
            if jnp.shape(getattr(limits, name)) != (K,):
                raise ValueError(f"limits.{name} must have shape ({K},) (one entry per "
                                 f"objective of pkmjax.synthesis.objectives.OBJECTIVES), got "
                                 f"{jnp.shape(getattr(limits, name))}; build Limits with "
                                 f"default_limits")
        return self._core(pop, task, limits, self._robot_limits)


@functools.lru_cache(maxsize=64)
def _design_evaluator(structure: DesignSpace, sc: Scenario, settings: FitnessSettings,
                      with_solution: bool):
    # validate early
    trajectory_chunk_size(1, settings), scan_chunk_size(1, settings)
    scan_chunk_wide_size(1, settings)
    if settings.free_rotation is not None:
        settings.free_rotation.validate()

    # A jitted core, created once per evaluator: traced again with the same shapes (the
    # optimiser traces the fitness for its state template and then for the generation step)
    # it is not re-traced, and tracing is a large part of the compile time (BENCHMARKS.md,
    # "Compile time").  Called inside another jit it is inlined into that program.  The
    # robot's limits are arguments: spaces that differ only in them share the program.
    # with a free tool rotation every design has its own task (pkmjax.synthesis.free_rotation)
    evaluate = evaluate_swarm if settings.free_rotation is None else evaluate_swarm_free_rotation

    @jit
    def swarm(pop, task: Task, limits: Limits, robot_limits: RobotLimits):
        keys = jax.vmap(lambda u: design_key(seed_design(structure, u), settings.seed))(pop)
        return evaluate(structure.with_limits(robot_limits), sc, settings, pop, keys, task,
                        limits, with_solution)

    return swarm


def make_fitness(space: DesignSpace, task: Task | None = None,
                 scenario: Scenario | str = "paper",
                 settings: FitnessSettings = FitnessSettings()):
    """Batched fitness of a design space: ``f(u (P, n), task=None,
    limits=None) -> (fitness (P,), Diagnostics)``.  The objective (weights) and the limits
    on physical values come with ``limits`` (:func:`default_limits`: energy, none).

    ``task`` may be passed per call (it is a pytree of arrays, so under ``jit`` one
    compilation serves every task of the same shapes, e.g. all tilt angles); otherwise the
    task given here is used; ``limits`` (:class:`~pkmjax.synthesis.types.Limits`, traced too)
    overrides the ladder's thresholds.  The random IK restarts of a design are seeded from
    ``settings.seed`` and a hash of its vector u, so the fitness is a pure function of
    (u, task, limits), whatever the design's position in the swarm."""
    return Fitness(make_design_evaluator(space, scenario, settings, with_solution=False),
                   task, default_limits())


class Fitness:
    """``fitness(pop (P, n), task=None, limits=None) -> (fitness (P,), Diagnostics)``: the
    function an optimiser minimises (:func:`make_fitness`; :func:`pkmjax.optim.optimise.run`
    passes task and limits as traced arguments).

    Attributes:
        evaluate: the :class:`DesignEvaluator` behind it.
        task: the default :class:`~pkmjax.task.tasks.Task` (None: every call passes one).
        limits: the default :class:`~pkmjax.synthesis.types.Limits`.
    """

    def __init__(self, evaluate: DesignEvaluator, task: Task | None, limits: Limits):
        self.evaluate, self.task, self.limits = evaluate, task, limits

    space = property(lambda self: self.evaluate.space)
    scenario = property(lambda self: self.evaluate.scenario)
    settings = property(lambda self: self.evaluate.settings)
    n_dims = property(lambda self: self.evaluate.n_dims)

    def __call__(self, pop, task: Task | None = None, limits: Limits | None = None):
        task = self.task if task is None else task
        if task is None:
            raise ValueError("no task: pass one to make_fitness or to the fitness call")
        diag = self.evaluate(pop, task, self.limits if limits is None else limits)
        return diag.fitness, diag
