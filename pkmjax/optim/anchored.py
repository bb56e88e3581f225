"""Pareto search anchored at the single-objective optima: a PSO per anchored objective, then
NSGA-II or MOPSO from the non-dominated designs those swarms evaluated.

A multi-objective optimiser started from uniform designs spends its budget on the whole
front at once and, on a robot's hierarchical fitness, ends far from each objective's own
optimum (the paper robots' energy-mass fronts at 100 x 30 NSGA-II: energies 20-45 % above a
PSO run's at the same budget).  The anchored strategy spends a share of the same budget on
a PSO (:class:`pkmjax.optim.pso.AdaptivePSO`, the paper's optimiser) per anchored objective,
each on that objective alone under the same constraints, keeps every design those swarms
evaluate in a Pareto archive (all objectives are computed for every design anyway), and
starts the multi-objective phase from that archive: the front's ends are the PSO optima,
the multi-objective phase fills the front between them.

Budget: P (G + 1) evaluations in all, as ``MOConfig(population_size=P, generations=G)``;
a PSO phase of P (G_a + 1) per anchor, the multi-objective phase the rest (its generation 0
evaluates the seeds).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pkmjax.optim import multiobjective as mo
from pkmjax.optim import optimise
from pkmjax.optim.config import OptimiserConfig
from pkmjax.optim.pareto import archive_init, archive_update

__all__ = ["AnchoredConfig", "AnchoredResult", "run_anchored", "scalarised", "anchor_budget"]


@dataclass(frozen=True)
class AnchoredConfig:
    """Settings of an anchored Pareto search (validated; hashable).

    Attributes:
        mo: the multi-objective phase's :class:`~pkmjax.optim.multiobjective.MOConfig`; its
            ``population_size`` P and ``generations`` G set the whole budget, P (G + 1)
            evaluations, and its seed, devices and fusion setting every phase's.
        anchor_share: share of the budget the PSO phases spend together, in (0, 1).
        anchors: indices of the objectives that get a PSO phase (default: the first, the
            objective a study is about; ``"all"`` for every objective).
        violation_scale: the scalar fitness of a valid design is ``violation_scale`` times
            its objective (:func:`scalarised`): with a robot's normalised objectives in
            [0, 1) and violations >= 1e3
            (:attr:`pkmjax.synthesis.problem.Problem.multi_objective_fitness`) it is the
            hierarchical single-objective fitness.
    """

    mo: mo.MOConfig = mo.MOConfig()
    anchor_share: float = 0.8
    anchors: tuple | str = (0,)
    violation_scale: float = 1e3

    def __post_init__(self):
        if not isinstance(self.mo, mo.MOConfig):
            raise TypeError(f"mo must be an MOConfig, got {type(self.mo).__name__}")
        if not (isinstance(self.anchor_share, (int, float)) and 0 < self.anchor_share < 1):
            raise ValueError(f"anchor_share must be in (0, 1), got {self.anchor_share!r}")
        if self.anchors != "all":
            a = tuple(self.anchors) if isinstance(self.anchors, (tuple, list)) else None
            if not a or not all(isinstance(i, int) and i >= 0 for i in a) or len(set(a)) < len(a):
                raise ValueError("anchors must be 'all' or distinct objective indices >= 0, "
                                 f"got {self.anchors!r}")
            object.__setattr__(self, "anchors", a)

    def anchor_indices(self, n_objectives: int) -> tuple:
        """The anchored objectives' indices for ``n_objectives`` objectives."""
        a = tuple(range(n_objectives)) if self.anchors == "all" else self.anchors
        if max(a) >= n_objectives:
            raise ValueError(f"anchors {a} name objectives beyond the {n_objectives} selected")
        return a


def anchor_budget(config: AnchoredConfig, n_objectives: int) -> tuple[int, int]:
    """(G_a, G_mo): generations after generation 0 of each PSO phase and of the
    multi-objective phase, so that all phases together evaluate P (G + 1) designs."""
    n_a = len(config.anchor_indices(n_objectives))
    total = config.mo.generations + 1           # in units of P evaluations
    per_anchor = int(config.anchor_share * total) // n_a
    g_mo = total - n_a * per_anchor - 1
    if per_anchor < 2 or g_mo < 1:
        raise ValueError(f"{config.mo.generations} generations are too few for {n_a} PSO "
                         f"phases of share {config.anchor_share} and a multi-objective phase")
    return per_anchor - 1, g_mo


def scalarised(mo_fitness: Callable, index: int, violation_scale: float = 1e3) -> Callable:
    """The single-objective fitness of objective ``index`` of a multi-objective fitness
    ``(P, n, *args) -> (f (P, k), violation (P,), aux)``: the violation where it is > 0,
    ``violation_scale * f[:, index]`` otherwise; its aux is ``(f, violation, aux)`` so that
    every evaluated design's objectives reach the archive."""
    def fitness(pop, *args):
        f, v, aux = mo_fitness(pop, *args)
        return jnp.where(v > 0, v, violation_scale * f[:, index]), (f, v, aux)

    return fitness


class AnchoredResult(NamedTuple):
    """Outcome of :func:`run_anchored`: ``front`` the multi-objective phase's
    :class:`~pkmjax.optim.multiobjective.MOResult` (its archive is the front), ``anchors``
    the PSO phases' :class:`~pkmjax.optim.optimise.OptimiserResult` per anchored objective
    (their aux ``(f, violation, aux)``), ``seeds`` (d, n) the designs the multi-objective
    phase started from, ``n_evaluations`` of all phases."""

    front: mo.MOResult
    anchors: dict
    seeds: np.ndarray
    n_evaluations: int

    # the front's fields, so that code reading an MOResult reads this too
    archive = property(lambda self: self.front.archive)
    history = property(lambda self: self.front.history)
    wall_times = property(lambda self: self.front.wall_times)
    final_state = property(lambda self: self.front.final_state)


_SCALARISED: dict = {}
# one jitted archive update for every run (a wrapper per call would trace it again)
_archive_update = jax.jit(archive_update, static_argnames="truncation")


def _scalarised_cached(mo_fitness, index, scale):
    # one wrapper object per (fitness, objective): the same object reuses its compiled step
    key = (id(mo_fitness), index, scale)
    if key not in _SCALARISED or _SCALARISED[key][0] is not mo_fitness:
        _SCALARISED[key] = (mo_fitness, scalarised(mo_fitness, index, scale))
    return _SCALARISED[key][1]


def _seeds(front, anchors, size: int) -> np.ndarray:
    """Up to ``size`` distinct designs: the PSO phases' non-dominated ones ``front`` (d, n),
    then their best designs by scalar fitness, alternating between the phases."""
    ranked = []
    for r in anchors:
        x = np.asarray(r.populations).reshape(-1, front.shape[1])
        ranked.append(x[np.argsort(np.asarray(r.fitness).reshape(-1), kind="stable")])
    order = np.stack(ranked, 1).reshape(-1, front.shape[1])  # best of each, then next, ...
    both = np.concatenate([front, order])
    _, first = np.unique(both, axis=0, return_index=True)
    return both[np.sort(first)][:size]


def run_anchored(fitness_fn: Callable, n_dims: int, n_objectives: int,
                 config: AnchoredConfig = AnchoredConfig(), callback=None, fitness_args=(),
                 initial=None) -> AnchoredResult:
    """Anchored Pareto search (module docstring) of ``fitness_fn`` ``(P, n, *fitness_args)
    -> ((P, k), (P,), aux)`` over [0, 1]^n.

    Args:
        config: :class:`AnchoredConfig`.
        callback: ``callback(phase, gen, record, state)`` after every generation; phase is
            the anchored objective's index or ``"pareto"``.
        initial: optional designs (d, n) every PSO phase starts from.

    Returns:
        :class:`AnchoredResult`.
    """
    m = config.mo
    g_a, g_mo = anchor_budget(config, n_objectives)
    P = m.population_size
    arch = archive_init(P, n_dims, n_objectives, jnp.result_type(float))
    trunc = mo.truncation_of(m, n_objectives)
    anchors = {}
    for i in config.anchor_indices(n_objectives):
        pso = OptimiserConfig("pso", population_size=P, generations=g_a, seed=m.seed,
                              devices=m.devices, xla_fusion=m.xla_fusion)
        cb = None if callback is None else (lambda g, r, s, i=i: callback(i, g, r, s))
        res = optimise.run(_scalarised_cached(fitness_fn, i, config.violation_scale), n_dims,
                           pso, callback=cb, fitness_args=fitness_args, initial=initial)
        f, v = res.aux[0], res.aux[1]
        for g in range(res.populations.shape[0]):
            arch = _archive_update(arch, res.populations[g], f[g], v[g], truncation=trunc)
        anchors[i] = res
    seeds = _seeds(np.asarray(arch.x)[np.asarray(arch.mask)], anchors.values(), P)
    mo_config = dataclasses.replace(m, generations=g_mo)
    cb = None if callback is None else (lambda g, r, s: callback("pareto", g, r, s))
    front = mo.run_mo(fitness_fn, n_dims, n_objectives, mo_config, callback=cb,
                      fitness_args=fitness_args, initial=seeds)
    n_eval = sum(r.n_evaluations for r in anchors.values()) + front.n_evaluations
    return AnchoredResult(front, anchors, seeds, n_eval)
