"""Settings of the fitness, grouped by lifetime.

- :class:`Limits`: the thresholds of the ladder (IK tolerances, flip detection, condition
  number) and the objective weights and limits on physical values: traced data (changing
  one recompiles nothing).  The robot's own limits are not here: joint ranges, speed limits
  and the material belong to the design space (:class:`pkmjax.design.DesignSpace`), which
  writes them into the robot (``range_max``, ``qd_max``) and its mass model;
- :class:`FitnessSettings`: solver numerics (IK iterations, restarts) and execution (chunk
  sizes of the batched trajectory stages): static, part of the compiled program.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .ik import IKSettings
from .objectives import objective_limits, objective_weights

__all__ = ["FitnessSettings", "Limits", "default_limits"]


class FitnessSettings(NamedTuple):
    # damping mu = 0.3 |Phi|^2 converges in about half the iterations of mu = 1: 20 of them
    # solve at least as many first-corner legs (BENCHMARKS.md, "Corner IK")
    corner_ik: IKSettings = IKSettings(max_iter=20, tol_trans=1e-9, tol_rot=1e-9, mu=0.3)
    corner_restarts_first: int = 6  # random starts at the first corner solved (the last one)
    corner_restarts: int = 1  # random starts at the following corners (besides the warm start)
    traj_ik: IKSettings = IKSettings(max_iter=4, tol_trans=1e-9, tol_rot=1e-9)
    seed: int = 0
    # defaults of the thresholds in :class:`Limits`
    corner_tol_trans: float = 1e-4
    corner_tol_rot: float = 1e-3
    traj_fail_tol: float = 1e-3
    flip_rel: float = 0.5
    flip_ignore: float = 0.1
    cond_limit: float = 1e3
    # designs per batched call of the vectorised trajectory stages (solution pass, kinematic
    # checks, dynamics; see :func:`evaluate_swarm`); None: 1 on the CPU, P elsewhere
    trajectory_chunk: int | None = None
    # designs per batched call of the sequential trajectory IK scan; None: ceil(P / 6) on the
    # CPU, P elsewhere
    scan_chunk: int | None = None
    # width of the wider scan calls that take the alive designs first (see scan_chunk_plan);
    # None: 2 scan_chunk on the CPU (at most P) up to SCAN_WIDE_MAX designs, else off;
    # <= scan_chunk: off
    scan_chunk_wide: int | None = None


class Limits(NamedTuple):
    """Constraint thresholds of the ladder, passed as traced data (changing one does not
    recompile).  Build with :func:`default_limits`.

    Attributes:
        corner_tol_trans, corner_tol_rot: largest constraint residual of a solved corner
            pose (m, rad; stage 3).
        traj_fail_tol: largest residual of a solved trajectory sample (stage 5).
        flip_rel, flip_ignore: configuration-flip detection (stage 8): relative deviation
            of finite-difference from Jacobian joint rates, ignoring rates below
            ``flip_ignore`` times a joint's largest rate.
        cond_limit: largest condition number of J^-1 (stage 9).
    """
    corner_tol_trans: float
    corner_tol_rot: float
    traj_fail_tol: float
    flip_rel: float
    flip_ignore: float
    cond_limit: float
    objective_weights: jax.Array  # (K,) weights of the scalar objective over OBJECTIVES
    objective_limits: jax.Array  # (K,) largest physical values (inf: no limit)


def default_limits(settings: "FitnessSettings" = None, objectives="energy",
                   limits: dict | None = None) -> Limits:
    """The thresholds of ``settings``, the weights of ``objectives`` (a name, names or a dict
    name -> weight) and the ``limits`` (dict name -> largest physical value) over
    :data:`pkmjax.objectives.OBJECTIVES`."""
    st = FitnessSettings() if settings is None else settings
    f = jnp.result_type(float)
    return Limits(st.corner_tol_trans, st.corner_tol_rot, st.traj_fail_tol,
                  st.flip_rel, st.flip_ignore, st.cond_limit,
                  jnp.asarray(objective_weights(objectives), f),
                  jnp.asarray(objective_limits(limits), f))
