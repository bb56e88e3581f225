"""Settings of the fitness, grouped by lifetime (the types: :mod:`pkmjax.synthesis.types`).

- :class:`~pkmjax.synthesis.types.Limits`: the ladder's thresholds (IK tolerances, flip
  detection, condition number) and the objective's weights and limits on physical values:
  traced data (changing one recompiles nothing), built here by objective name.  The robot's
  own limits are not there: joint ranges, speed limits and the material belong to the design
  space (:class:`pkmjax.synthesis.design.DesignSpace`), which writes them into the robot
  (``range_max``, ``qd_max``) and its mass model;
- :class:`~pkmjax.synthesis.types.FitnessSettings`: solver numerics (IK iterations, restarts)
  and execution (chunk sizes of the batched trajectory stages): static, part of the compiled
  program.
"""
from __future__ import annotations

import jax.numpy as jnp

from pkmjax.synthesis.objectives import objective_limits, objective_weights
from pkmjax.synthesis.types import Limits

__all__ = ["default_limits"]


def default_limits(objectives="energy", limits: dict | None = None) -> Limits:
    """The ladder's default thresholds with the weights of ``objectives`` (a name, names or a
    dict name -> weight) and the ``limits`` (dict name -> largest physical value) over
    :data:`pkmjax.synthesis.objectives.OBJECTIVES`.

    Example:
        >>> lim = default_limits(("energy", "mass"), {"mass": 15.0})
        >>> strict = lim._replace(cond_limit=500.0)  # another threshold: no recompilation
    """
    f = jnp.result_type(float)
    return Limits(objective_weights=jnp.asarray(objective_weights(objectives), f),
                  objective_limits=jnp.asarray(objective_limits(limits), f))
