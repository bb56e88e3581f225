"""Optimisers over the unit box, one jitted call per generation: the MATLAB-style PSO
(:mod:`~pkmjax.optim.pso`), NSGA-II (:mod:`~pkmjax.optim.nsga2`), MOPSO
(:mod:`~pkmjax.optim.mopso`), Pareto tools (:mod:`~pkmjax.optim.pareto`), the single- and
multi-objective drivers (:mod:`~pkmjax.optim.optimise`, :mod:`~pkmjax.optim.multiobjective`,
:mod:`~pkmjax.optim.generation`), the anchored Pareto search (:mod:`~pkmjax.optim.anchored`)
and their settings (:mod:`~pkmjax.optim.config`)."""
from pkmjax.optim import (  # noqa: F401
    anchored,
    config,
    generation,
    mopso,
    multiobjective,
    nsga2,
    optimise,
    pareto,
    pso,
)
