"""The data types of the synthesis layer (a leaf: the other synthesis modules import it, it
imports none of them): the fitness's settings and thresholds, the robot limits a design
space owns, the stage results and the per-design :class:`Diagnostics`."""
from __future__ import annotations

from typing import NamedTuple

import jax

from pkmjax.kinematics.ik import IKSettings
from pkmjax.task.redundancy import RedundancySettings

__all__ = ["VALID_BELOW", "FitnessSettings", "Limits", "RobotLimits", "CornerStage",
           "KinematicStage", "DynamicStage", "Diagnostics"]

# fitness values below this are valid designs: the objective's band [0, 1e3) (eq. 23)
VALID_BELOW = 1e3


class FitnessSettings(NamedTuple):
    """Numerics of the fitness (IK iterations and restarts, the restarts' seed) and its
    execution (chunk sizes of the batched trajectory stages): static, part of the compiled
    program.  The ladder's thresholds are :class:`Limits`."""
    # damping mu = 0.3 |Phi|^2 converges in about half the iterations of mu = 1: 20 of them
    # solve at least as many first-corner legs (BENCHMARKS.md, "Corner IK")
    corner_ik: IKSettings = IKSettings(max_iter=20, tol_trans=1e-9, tol_rot=1e-9, mu=0.3)
    corner_restarts_first: int = 6  # random starts at the first corner solved (the last one)
    corner_restarts: int = 1  # random starts at the following corners (besides the warm start)
    traj_ik: IKSettings = IKSettings(max_iter=4, tol_trans=1e-9, tol_rot=1e-9)
    seed: int = 0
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
    # task redundancy: None, the task's rotation about the tool axis as given; else its
    # null-space motion per design (pkmjax.task.redundancy), inside the batched fitness
    # (pkmjax.synthesis.free_rotation)
    free_rotation: RedundancySettings | None = None


class Limits(NamedTuple):
    """The ladder's thresholds and the objective's weights and limits, passed as traced data
    (changing one does not recompile); the one place they are set.  Build with
    :func:`pkmjax.synthesis.settings.default_limits` (weights and limits by objective name),
    change a threshold with ``_replace``.

    Attributes:
        corner_tol_trans, corner_tol_rot: largest constraint residual of a solved corner
            pose (m, rad; stage 3).
        traj_fail_tol: largest residual of a solved trajectory sample (stage 5).
        flip_rel, flip_ignore: configuration-flip detection (stage 8): relative deviation
            of finite-difference from Jacobian joint rates, ignoring rates below
            ``flip_ignore`` times a joint's largest rate.
        cond_limit: largest condition number of J^-1 (stage 9).
        objective_weights: (K,) weights of the scalar objective over
            :data:`pkmjax.synthesis.objectives.OBJECTIVES`.
        objective_limits: (K,) largest physical values (inf: no limit).
    """
    corner_tol_trans: float = 1e-4
    corner_tol_rot: float = 1e-3
    traj_fail_tol: float = 1e-3
    flip_rel: float = 0.5
    flip_ignore: float = 0.1
    cond_limit: float = 1e3
    objective_weights: jax.Array = None
    objective_limits: jax.Array = None


class RobotLimits(NamedTuple):
    """The robot's own limits, owned by its :class:`DesignSpace`: the evaluator passes them
    as traced data, so that changing one does not recompile (:meth:`DesignSpace.limits`).

    Attributes:
        qd_max_revolute, qd_max_prismatic: speed limits of the actuated joints (rad/s, m/s;
            stage 7).
        range_revolute_active, range_revolute_passive: largest range of motion of the
            actuated and of the passive revolute joints along the trajectory (rad; stage 6).
        yield_strength: of the links' material (Pa; stage 10), the mass model's.
    """
    qd_max_revolute: float
    qd_max_prismatic: float
    range_revolute_active: float
    range_revolute_passive: float
    yield_strength: float


class CornerStage(NamedTuple):
    rho: tuple  # degrees of violation of stages 1-4
    flags: tuple
    q: jax.Array  # (K, m, n) corner solutions


class KinematicStage(NamedTuple):
    ranges: jax.Array  # (m, n) joint ranges along the trajectory
    active_velocity: jax.Array  # () largest |qd| of an actuated joint
    frac5: jax.Array
    rho6: jax.Array
    rho7: jax.Array
    frac8: jax.Array
    flags: tuple


class DynamicStage(NamedTuple):
    max_cond: jax.Array  # the samples' largest condition number of J^-1
    crossed: jax.Array  # bool: det(J^-1) changes sign between two solved samples
    stress_ratio: jax.Array
    energy: jax.Array
    energy_drives: jax.Array
    actuator_force: jax.Array
    actuator_power: jax.Array


class Diagnostics(NamedTuple):
    """Per-design diagnostics returned alongside the fitness (all finite)."""
    fitness: jax.Array
    stage: jax.Array  # first violated stage (1-based, STAGE_NAMES), 0 = valid
    energy: jax.Array  # E_grid, J (DC link)
    energy_drives: jax.Array  # without the DC-link assumption
    max_cond: jax.Array
    stress_ratio: jax.Array
    mass: jax.Array
    first_failure: jax.Array  # first failing trajectory sample (n_t if none)
    q_start: jax.Array  # (m, n) joint values at the first corner (for drawing the design)
    range_corners: jax.Array  # (m, n) joint ranges over the corners (periodic for R joints)
    range_trajectory: jax.Array  # (m, n) joint ranges along the trajectory
    actuator_force: jax.Array  # largest |actuator force/torque| along the trajectory, N (N m)
    actuator_power: jax.Array  # largest |power| of one drive along the trajectory, W
    active_velocity: jax.Array  # largest |qd| of an actuated joint, m/s (rad/s)
    chain_length: jax.Array  # summed link lengths of the longest leg, m
    joint_range: jax.Array  # largest range of a revolute joint along the trajectory, rad
    # smallest gap between checked bodies (and obstacles) over the corners and the
    # trajectory, m (negative: overlap); 0 without a collision model
    collision_distance: jax.Array
    # (C, 2) outer diameter and wall [m] of each link class's tube: the mass model's tube
    # (C = 1), or those the nested cross-section design chose (pkmjax.sections.tubes)
    tubes: jax.Array
