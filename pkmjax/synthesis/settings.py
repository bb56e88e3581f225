"""Settings of the fitness, grouped by lifetime.

- :class:`Limits`: the thresholds of the ladder (IK tolerances, flip detection, condition
  number) and the objective weights and limits on physical values: traced data (changing
  one recompiles nothing).  The robot's own limits are not here: joint ranges, speed limits
  and the material belong to the design space (:class:`pkmjax.synthesis.design.DesignSpace`), which
  writes them into the robot (``range_max``, ``qd_max``) and its mass model;
- :class:`FitnessSettings`: solver numerics (IK iterations, restarts) and execution (chunk
  sizes of the batched trajectory stages): static, part of the compiled program.
"""
from __future__ import annotations

import jax.numpy as jnp

from pkmjax.synthesis.objectives import objective_limits, objective_weights
from pkmjax.synthesis.types import FitnessSettings, Limits

__all__ = ["default_limits"]



def default_limits(settings: "FitnessSettings" = None, objectives="energy",
                   limits: dict | None = None) -> Limits:
    """The thresholds of ``settings``, the weights of ``objectives`` (a name, names or a dict
    name -> weight) and the ``limits`` (dict name -> largest physical value) over
    :data:`pkmjax.synthesis.objectives.OBJECTIVES`."""
    st = FitnessSettings() if settings is None else settings
    f = jnp.result_type(float)
    return Limits(st.corner_tol_trans, st.corner_tol_rot, st.traj_fail_tol,
                  st.flip_rel, st.flip_ignore, st.cond_limit,
                  jnp.asarray(objective_weights(objectives), f),
                  jnp.asarray(objective_limits(limits), f))
