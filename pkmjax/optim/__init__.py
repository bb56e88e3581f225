"""Optimisers over the unit box, one jitted call per generation: the MATLAB-style PSO
(:mod:`~pkmjax.optim.pso`), NSGA-II (:mod:`~pkmjax.optim.nsga2`), MOPSO
(:mod:`~pkmjax.optim.mopso`; SMPSO by default), Pareto tools (:mod:`~pkmjax.optim.pareto`),
analytic multi-objective test problems (:mod:`~pkmjax.optim.mo_problems`), the single- and
multi-objective drivers (:mod:`~pkmjax.optim.optimise`, :mod:`~pkmjax.optim.multiobjective`,
:mod:`~pkmjax.optim.generation`), the anchored Pareto search (:mod:`~pkmjax.optim.anchored`)
and their settings (:mod:`~pkmjax.optim.config`)."""
from pkmjax.optim import (  # noqa: F401
    anchored,
    config,
    generation,
    mo_problems,
    mopso,
    multiobjective,
    nsga2,
    optimise,
    pareto,
    pso,
)
