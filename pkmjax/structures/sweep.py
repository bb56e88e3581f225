"""Dimensional synthesis of many structures at once: one particle swarm per structure, a
batch of structures per call, one compiled program per family.

:func:`synthesise_structures` runs the optimiser's ``swarms`` mode
(:class:`~pkmjax.optim.config.OptimiserConfig`): ``batch`` independent swarms of P particles,
one per structure, each generation one batched call of the family's fitness
(:mod:`pkmjax.synthesis.family`) on the batch's B x P designs.  The structures' codes are a
traced argument, so every batch of every sweep of a family (with the same P, B and task
shapes) runs the same compiled program.  Each swarm searches the family's own-design width
D; a structure's variables are its first d <= D, the rest do not enter its robot or its
seed.

The same routine screens (a short budget: which structures can move as the class requires
at all; the first violated stage of the best design is the reason a structure is discarded)
and ranks (the study's budget for the structures that passed).
"""
from __future__ import annotations

import dataclasses
import time
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from pkmjax.optim import optimise
from pkmjax.optim.config import OptimiserConfig
from pkmjax.structures.family import structure_code
from pkmjax.structures.robots import RobotStructure, robot_name
from pkmjax.structures.space import robot_structure
from pkmjax.synthesis.family import FamilySpace
from pkmjax.synthesis.objectives import OBJECTIVES
from pkmjax.synthesis.problem import Problem

__all__ = ["StructureResult", "family_problem", "synthesise_structures", "stage_label"]


class StructureResult(NamedTuple):
    """The outcome of one structure's swarm.

    Attributes:
      name: the structure's name (:func:`~pkmjax.structures.robots.robot_name`).
      fitness: the best fitness found (below 1e3: valid).
      valid: whether that design passes every stage.
      stage, stage_name: its first violated stage (0, "valid" if none).
      objectives: name -> physical value of every objective of the catalogue
        (:data:`~pkmjax.synthesis.objectives.OBJECTIVES`) at the best design.
      u: the best design's own normalised variables (d,), in the order of the structure's
        :func:`~pkmjax.structures.space.design_space`.
      evaluations: designs evaluated for this structure.
      q_start: (m, n) the best design's joint values at the start pose.
    """
    name: str
    fitness: float
    valid: bool
    stage: int
    stage_name: str
    objectives: dict
    u: np.ndarray
    evaluations: int
    q_start: np.ndarray


def family_problem(family: FamilySpace, task, objectives="energy", limits=None,
                   scenario="paper", settings=None) -> Problem:
    """The :class:`~pkmjax.synthesis.problem.Problem` of a family (its objectives, limits,
    scenario and fitness numerics validated as for one structure)."""
    return Problem(family, task, objectives, limits, scenario=scenario, settings=settings)


_FITNESS: dict = {}


def _fitness_fn(problem: Problem):
    """The swarm fitness ``(pop (B P, D), codes (B P, C), task, limits) -> (fitness, diag)``
    of a family problem: one function object per problem, so that the optimiser's compiled
    generation (cached on it) serves every batch."""
    key = id(problem)
    if key not in _FITNESS:
        family, evaluate = problem.space, problem._evaluate

        def fitness(pop, codes, task, limits):
            diag = evaluate(family.design(codes, pop), task, limits)
            return diag.fitness, diag

        _FITNESS.clear()  # one live sweep at a time; the previous one's programs are freed
        _FITNESS[key] = (problem, fitness)
    return _FITNESS[key][1]


def stage_label(problem: Problem, stage: int) -> str:
    """The name of a stage number of the problem's ladder ("valid" for 0); a lower class's
    stage 3 is its start pose's IK (the 3T3R ladder's corner IK)."""
    if stage == 0:
        return "valid"
    if stage == 3 and problem.mobility != "3T3R":
        return "ik_start_pose"
    names = problem.stage_names
    return names[stage - 1] if stage <= len(names) else f"stage {stage}"


def _own_size(family: FamilySpace, code) -> int:
    return int(family.own_size(jnp.asarray(code)))


def synthesise_structures(problem: Problem, structures, config: OptimiserConfig,
                          batch: int = 8, callback=None):
    """Optimise every structure with its own swarm, ``batch`` swarms per batched call.

    Args:
      problem: a family problem (:func:`family_problem`).
      structures: :class:`~pkmjax.structures.robots.RobotStructure` or names of the
        family's structures.
      config: the swarm of each structure (``population_size`` P, ``generations`` G,
        ``seed``, method "pso" or "gbest_pso"); its ``swarms`` is set to ``batch`` and
        its ``devices`` to None (the default device).
      batch: structures per call B (the last batch is filled with repeats of its last
        structure, whose results are dropped, so the program's shapes stay the same).
      callback: optional ``callback(done, total, results_of_batch, seconds)`` after
        each batch (progress, incremental writing).

    Returns:
      a list of :class:`StructureResult`, in the order of ``structures``.

    Raises:
      ValueError: for a structure not of the family, a batch < 1 or an optimiser without
        independent swarms (CMA-ES).
    """
    family = problem.space
    if not isinstance(family, FamilySpace):
        raise ValueError("synthesise_structures needs a family problem (family_problem)")
    if not (isinstance(batch, int) and batch >= 1):
        raise ValueError(f"batch must be an int >= 1, got {batch!r}")
    if config.method not in ("pso", "gbest_pso"):
        raise ValueError(f"one swarm per structure needs a particle swarm, not {config.method!r}")
    structures = [robot_structure(s) for s in structures]
    codes = np.stack([structure_code(family, s) for s in structures]) if structures else None
    # the codes are per row of the population, which the swarm's sharding over devices
    # would split without them: one device per sweep (run sweeps side by side for more)
    cfg = dataclasses.replace(config, swarms=batch, devices=None)
    fitness = _fitness_fn(problem)
    D, P, G = family.own_width, cfg.population_size, cfg.generations
    out = []
    for start in range(0, len(structures), batch):
        t0 = time.perf_counter()
        idx = list(range(start, min(start + batch, len(structures))))
        rows = idx + [idx[-1]] * (batch - len(idx))
        code_rows = jnp.asarray(np.repeat(codes[rows], P, axis=0))
        res = optimise.run(fitness, D, cfg, fitness_args=(code_rows, problem.task,
                                                          problem.limits))
        results = [_best_of_swarm(problem, structures[i], codes[i], res, b, P, G)
                   for b, i in enumerate(idx)]
        out.extend(results)
        if callback is not None:
            callback(len(out), len(structures), results, time.perf_counter() - t0)
    return out


def _best_of_swarm(problem: Problem, s: RobotStructure, code, res, b: int, P: int, G: int):
    """The best design of swarm b over all its generations."""
    f = np.asarray(res.fitness)[:, b * P:(b + 1) * P]  # (G + 1, P)
    g, p = np.unravel_index(int(np.argmin(f)), f.shape)
    row = b * P + p
    diag = type(res.aux)(*(np.asarray(v)[g, row] for v in res.aux))
    stage = int(diag.stage)
    d = _own_size(problem.space, code)
    return StructureResult(
        name=robot_name(s), fitness=float(f[g, p]), valid=bool(stage == 0 and f[g, p] < 1e3),
        stage=stage, stage_name=stage_label(problem, stage),
        objectives={n: float(o.value(diag)) for n, o in OBJECTIVES.items()},
        u=np.asarray(res.populations)[g, row, :d], evaluations=P * (G + 1),
        q_start=np.asarray(diag.q_start))
