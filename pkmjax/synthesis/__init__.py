"""Dimensional synthesis: its data types (:mod:`~pkmjax.synthesis.types`), design spaces
(:mod:`~pkmjax.synthesis.design`; every structure of a class as one: :mod:`~pkmjax.synthesis.family`) and their leg-chain catalogue (:mod:`~pkmjax.synthesis.chains`), settings (:mod:`~pkmjax.synthesis.settings`), the checks,
objectives and ladder of the hierarchical fitness (:mod:`~pkmjax.synthesis.checks`,
:mod:`~pkmjax.synthesis.objectives`, :mod:`~pkmjax.synthesis.ladder`), the stages of one design
and of a swarm (:mod:`~pkmjax.synthesis.stages`, :mod:`~pkmjax.synthesis.swarm`; each design on
its own task with a free tool rotation: :mod:`~pkmjax.synthesis.free_rotation`), the batched
fitness (:mod:`~pkmjax.synthesis.fitness`), the problem (:mod:`~pkmjax.synthesis.problem`),
exact design gradients (:mod:`~pkmjax.synthesis.sensitivity`) and gradient refinement
(:mod:`~pkmjax.synthesis.refine`)."""
from pkmjax.synthesis import (  # noqa: F401
    chains,
    checks,
    design,
    family,
    fitness,
    free_rotation,
    ladder,
    objectives,
    problem,
    refine,
    sensitivity,
    settings,
    stages,
    swarm,
    types,
)
