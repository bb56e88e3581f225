"""Figures (matplotlib; ``import pkmjax.viz``, the top level does not import it): a robot in
3D (:mod:`~pkmjax.viz.robot`), the tilt study's figures (:mod:`~pkmjax.viz.tilt_figures`),
Pareto fronts (:mod:`~pkmjax.viz.pareto_figures`), collision models
(:mod:`~pkmjax.viz.collision_figures`), a synthesis study's convergence
(:mod:`~pkmjax.viz.synthesis`), a structural study's ranking (:mod:`~pkmjax.viz.structures`) and MuJoCo's view of an export
(:mod:`~pkmjax.viz.mujoco_model`).
None of them switches matplotlib's backend."""
from pkmjax.viz import (  # noqa: F401
    collision_figures,
    mujoco_model,
    pareto_figures,
    robot,
    structures,
    synthesis,
    tilt_figures,
)
