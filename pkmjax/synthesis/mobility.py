"""Dimensional synthesis of lower-mobility robots (2T1R, 3T0R, 3T1R, 3T2R): the hierarchical
fitness of the class over a design space, evaluated for a whole swarm in one batched call.

The design space is a :class:`~pkmjax.synthesis.design.DesignSpace` of a lower class
(``DesignSpace.create("RUU")``: a chain of the catalogue with its class and couplings) or a
:class:`ClassSpace` (a few physical parameters -> a traced robot, for structures a symmetric
space does not describe, e.g. legs of different chains).  The fitness of one design
(vmapped over the swarm; masked, no early exit):

1. the start pose's IK with random restarts (stage 3: mean |Phi| of the failed legs); with
   ``ClassSettings.free_rotation`` (3T1R, 2T1R robots on a task that leaves the rotation
   about z free) the design's own null-space motion of that rotation from there
   (:func:`pkmjax.task.redundancy.free_rotation_task`), the task every later step runs on;
2. the class's trajectory IK (:func:`pkmjax.kinematics.mobility_ik.trajectory_ik`) and the
   mobility check at every sample it solved (:func:`pkmjax.kinematics.mobility.mobility_check`:
   assembled, the held coordinates blocked, no parasitic velocity; stage
   :data:`~pkmjax.synthesis.ladder.MOBILITY_STAGE`, "mobility", checked first), then the
   trajectory IK's own stage 5;
3. joint ranges (stage 6) and the active joints' speed (stage 7) along the trajectory;
   where the space has a collision model (``DesignSpace.create(..., collision=...)``), the
   collision stages at every ``trajectory_stride``-th sample the IK solved
   (:func:`pkmjax.collision.capsules.collision_state`: self-collision, installation space,
   obstacles; the trajectory starts at the start pose, so it is the only check);
4. the condition number of J^-1 (stage 9, ``Limits.cond_limit``), the link stress from the
   cut wrenches (stage 10, eq. 29-30: the least-norm share of an overconstrained structure,
   :mod:`pkmjax.dynamics.mobility`; the yield strength of the space's mass model; the
   tubes of its cross-section design, nested or joint, else the mass model's tube; the
   paper's for a :class:`ClassSpace`), then the limits on physical values (the paper's
   stages 11-19, ``Limits.objective_limits``);
5. valid designs: the scalar objective of the selected objectives
   (:func:`~pkmjax.synthesis.objectives.scalar_objective`; the paper's: the grid energy of
   the actuator forces, :func:`pkmjax.dynamics.mobility.inverse_dynamics`, eq. 19-21, 23, 26).

The result is the 3T3R fitness's :class:`~pkmjax.synthesis.types.Diagnostics`, so that
:class:`~pkmjax.synthesis.problem.Problem`, the optimisers, the Pareto search and the
synthesis files serve every class.  ``collision_distance`` is the smallest clearance with a
collision model, 0 without one.  The bands are the paper's
(:func:`~pkmjax.synthesis.ladder.class_ladder_rows`); the restarts of a design are seeded
from its vector u (:func:`~pkmjax.synthesis.fitness.design_key`), so the fitness is a pure
function of (u, task, limits).  Example spaces:
:mod:`pkmjax.synthesis.class_spaces`.
"""
from __future__ import annotations

import functools
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pkmjax.backend import precision
from pkmjax.backend.compile import jit
from pkmjax.collision.capsules import CollisionGeometry, collision_geometry, collision_state
from pkmjax.dynamics import mobility as DM
from pkmjax.dynamics.unified import drive_energy, grid_energy, link_stress
from pkmjax.kinematics import mobility as MB
from pkmjax.kinematics import mobility_ik as MIK
from pkmjax.kinematics.ik import IKSettings
from pkmjax.math import singular
from pkmjax.model import mass
from pkmjax.model.joint_masks import actuated_values
from pkmjax.sections import tubes as CS
from pkmjax.sections.tubes import joint_tubes
from pkmjax.synthesis.checks import finite_or_inf, joint_ranges, range_excess, stress_ratio
from pkmjax.synthesis.design import DesignSpace
from pkmjax.synthesis.family import FamilySpace
from pkmjax.synthesis.fitness import Fitness, design_key, seed_design
from pkmjax.synthesis.ladder import (
    MOBILITY_STAGE,
    STAGE_NAMES,
    STAGES,
    band_value,
    class_ladder_rows,
    condition_violation,
    first_violated,
    name_crossing,
)
from pkmjax.synthesis.objectives import OBJECTIVES, limit_stages, scalar_objective
from pkmjax.synthesis.settings import default_limits
from pkmjax.synthesis.stages import nested_tubes
from pkmjax.synthesis.types import Diagnostics, Limits
from pkmjax.task.redundancy import RedundancySettings, free_rotation_task, redundant_class
from pkmjax.task.scenario import Scenario, get_scenario
from pkmjax.task.tasks import Task

__all__ = ["ClassSpace", "ClassSettings", "check_class_objectives",
           "class_space", "check_class_settings", "class_design_task", "ClassEvaluator",
           "class_evaluator", "class_fitness"]


class ClassSpace(NamedTuple):
    """A lower-mobility design space of a few physical parameters.

    Attributes:
      name: what it is called in reports.
      cls: the mobility class (name, :data:`pkmjax.kinematics.mobility.CLASSES`).
      names: the design parameters' names, each ending in its unit (``_m``, ``_rad``).
      lower, upper: their bounds (d,) in physical units; u in [0, 1]^d maps linearly.
      build: (d,) physical parameters (traced) -> :class:`~pkmjax.model.robot.ParallelRobot`
        with inertia and limits.
    """
    name: str
    cls: str
    names: tuple
    lower: tuple
    upper: tuple
    build: Callable

    # the attributes a Problem reads from a design space
    mobility = property(lambda self: self.cls)
    label = property(lambda self: self.name)
    variables = property(lambda self: tuple(self.names))
    collision = None  # no collision model: its bodies need a symmetric chain's structure
    sections = None

    @property
    def n_dims(self) -> int:
        return len(self.names)

    def values(self, u):
        """u (..., d) in [0, 1] -> physical parameters (..., d)."""
        lo, hi = (jnp.asarray(v, jnp.asarray(u).dtype) for v in (self.lower, self.upper))
        return lo + jnp.asarray(u) * (hi - lo)

    def physical(self, u) -> dict:
        """u (..., d) -> dict name -> physical value (...)."""
        v = self.values(u)
        return {n: v[..., i] for i, n in enumerate(self.names)}

    def to_robot(self, u):
        """The robot of normalised design u (d,): traced, vmappable."""
        return self.build(self.values(u))

    def physical_units(self) -> dict:
        """The unit of each parameter: the suffix of its name (``r_base_m`` -> m)."""
        return {n: n.rsplit("_", 1)[-1] if "_" in n else "-" for n in self.names}

    def describe(self) -> str:
        lines = [f"{self.name} ({self.cls}): {self.n_dims} variables"]
        lines += [f"  {n:<14} [{lo:.4g}, {hi:.4g}]" for n, lo, hi in
                  zip(self.names, self.lower, self.upper)]
        return "\n".join(lines)


class ClassSettings(NamedTuple):
    """Numerics of the class fitness (static, part of the compiled program); its thresholds
    are the :class:`~pkmjax.synthesis.types.Limits` (``traj_fail_tol``: largest |Phi| of a
    solved start pose and sample, the reference's 1e-3; ``cond_limit``).

    Attributes:
      n_restarts: random starts of the start pose's IK per leg.
      start_ik, trajectory_ik: the pose and trajectory IK's settings.
      seed: the restarts' seed (with each design's hash).
      free_rotation: None (the task's rotation about z as given), or the null-space motion
        of that rotation per design for a class that controls it (3T1R, 2T1R on a task that
        leaves it free; :mod:`pkmjax.task.redundancy`), from the start pose's configuration.
    """
    n_restarts: int = 8
    start_ik: IKSettings = IKSettings(max_iter=50, tol_trans=1e-10, tol_rot=1e-10)
    trajectory_ik: IKSettings = IKSettings(max_iter=30, tol_trans=1e-10, tol_rot=1e-10)
    seed: int = 0
    free_rotation: RedundancySettings | None = None


def check_class_objectives(names, what: str, space=None):
    """ValueError if ``names`` (objectives and limits, already checked against the
    catalogue by :func:`~pkmjax.synthesis.settings.default_limits`) ask for the collision
    distance of a ``space`` without a collision model."""
    if space is not None and "collision_distance" in names and space.collision is None:
        raise ValueError(f"{what} 'collision_distance' needs a collision model: the design "
                         f"space {space.name} has none (DesignSpace.create(..., "
                         f"collision=...) or a [collision] table)")


def class_space(space):
    """``space`` if it is a lower-mobility :class:`~pkmjax.synthesis.design.DesignSpace` or a
    :class:`ClassSpace` whose robots fit their class, else a ValueError / TypeError."""
    if isinstance(space, (DesignSpace, FamilySpace)):
        if space.mobility == "3T3R":
            raise ValueError(f"{space.name} is a 3T3R design space: use "
                             f"pkmjax.synthesis.fitness.make_fitness")
    elif not isinstance(space, ClassSpace):
        raise TypeError(f"expected a lower-mobility DesignSpace or a ClassSpace, got {space!r}")
    cls = MB.mobility_class(space.mobility)
    probe = space.to_robot(jnp.full(space.n_dims, 0.5, jnp.result_type(float)))
    MB.check_robot(probe, cls)
    return space


def check_class_settings(space, settings: ClassSettings) -> ClassSettings:
    """``settings`` after checking that a free rotation fits the space's class (ValueError
    otherwise, e.g. for a 3T0R or 3T2R robot)."""
    if settings.free_rotation is not None:
        redundant_class(space.mobility)
        settings.free_rotation.validate()
    return settings


def _clean(v):
    return jnp.where(jnp.isfinite(v), v, 1e30)


def _start(space, settings: ClassSettings, u, task: Task, lim: Limits):
    """(class, robot, start pose IK, its largest residual per leg (m,), failed, the design's
    task: with ``settings.free_rotation`` its own null-space motion of x[5])."""
    cls = MB.mobility_class(space.mobility)
    robot = space.to_robot(u)
    tol = lim.traj_fail_tol
    start = MIK.pose_ik(robot, task.x[0], None, cls, key=design_key(seed_design(space, u),
                                                                    settings.seed),
                        n_restarts=settings.n_restarts, settings=settings.start_ik)
    start_err = jnp.max(jnp.abs(start.phi), -1)  # (m,)
    start_failed = jnp.any(start_err > tol)
    if settings.free_rotation is not None:
        fr = free_rotation_task(robot, task, start.q, settings.free_rotation,
                                frozen=start_failed, fail_tol=tol, cls=cls)
        task = fr.task._replace(dt=task.dt)
    return cls, robot, start, start_err, start_failed, task


def class_design_task(space, settings: ClassSettings, u, task: Task, lim: Limits) -> Task:
    """The task design u (n,) runs (:class:`ClassSettings` ``free_rotation``: with its own
    rotation about z); its x, xd, xdd and corners are arrays (jittable)."""
    return _start(space, settings, u, task, lim)[-1]


def _dynamics(space, robot, tr, cls, task: Task, u, ran, reached):
    """The inverse dynamics along the solved trajectory ``tr`` with the design's tubes:
    the mass model's in every link, a joint-mode design's own (its robot carries their
    inertia), or with nested design the inner optimisation's for a design that ``reached``
    the stress stage (:func:`pkmjax.synthesis.stages.nested_tubes`).  Returns (the robot
    with its tubes, :class:`~pkmjax.dynamics.mobility.ReducedDynamics`, the stress ratio
    over the samples ``ran`` (T,), the tubes (C, 2))."""
    mm = getattr(space, "mass_model", mass.PUBLISHED)
    motion = (tr.q, tr.qd, tr.qdd, tr.x, tr.xd, tr.xdd)
    design = space.sections
    if design is not None and design.mode == "nested":
        tubes, robot, section = nested_tubes(
            robot, lambda: CS.class_section_model(robot, motion, cls, design.space, task.dt,
                                                  mm), mm, design, reached)
    elif design is not None:
        tubes = space.tubes(space.physical(u))
        section = mass.tube_section(mm, *joint_tubes(design.space, tubes))
    else:
        tubes, section = mass.scenario_tubes(mm, 1, tr.q.dtype), mass.tube_section(mm)
    dyn = DM.inverse_dynamics(robot, *motion, cls)
    sigma = finite_or_inf(link_stress(dyn.joint_force, dyn.joint_moment, *section))  # (T, m, n)
    sigma = jnp.max(jnp.where(ran[:, None, None], sigma, 0.0), axis=0)
    return robot, dyn, _clean(stress_ratio(robot, sigma, mm.yield_strength)), tubes


def _evaluate_one(space, sc: Scenario, settings: ClassSettings, u, task: Task,
                  lim: Limits, with_solution: bool, geom: CollisionGeometry | None):
    cls, robot, start, start_err, start_failed, task = _start(space, settings, u, task, lim)
    T = task.x.shape[0]
    tol = lim.traj_fail_tol
    tr = MIK.trajectory_ik(robot, task, start.q, cls, settings.trajectory_ik, tol,
                           x0=start.x, frozen=start_failed)
    traj_failed = tr.first_failure < T
    check = MB.mobility_check(robot, tr.q, tr.x, cls)
    ran = jnp.arange(T) < tr.first_failure  # the samples the IK solved
    lost = ran & ~check.mobile
    n_ran = jnp.maximum(jnp.sum(ran), 1)
    rho6 = range_excess(robot, tr.q)
    qd_a = jnp.abs(actuated_values(robot, tr.qd))
    rho7 = jnp.max(qd_a / actuated_values(robot, robot.qd_max)) - 1.0
    cond = jnp.max(jnp.where(jnp.isfinite(check.cond), check.cond, 1e300))
    crossed = singular.crosses_singularity(check.det_sign, ran)
    by_stage = {
        3: (start_failed, jnp.mean(jnp.where(start_err > tol, start_err, 0.0))),
        5: (traj_failed, 1.0 - tr.first_failure / T),
        MOBILITY_STAGE: (jnp.any(lost), jnp.sum(lost) / (n_ran + 1)),  # below 1: in band
        6: (rho6 > 0, rho6),
        7: (rho7 > 0, rho7),
        9: condition_violation(cond, crossed, lim.cond_limit),
    }
    distance = jnp.zeros((), rho6.dtype)
    if geom is not None:
        k = geom.model.trajectory_stride
        coll = collision_state(geom, robot, tr.q[::k], ran[::k])
        c = STAGE_NAMES.index("self_collision_trajectory") + 1  # its stage number
        for j, v in enumerate((coll.self_depth, coll.installation, coll.obstacle_depth)):
            by_stage[c + j] = (v > 0, v / geom.model.depth_scale)
        distance = jnp.where(jnp.isfinite(coll.clearance), coll.clearance, 0.0)
    rows = class_ladder_rows(geom is not None)
    # the stages before the stress stage are kinematic: whether a design reaches it decides
    # the nested cross-section design's inner optimisation
    reached = ~jnp.any(jnp.stack([by_stage[s][0] for s, *_ in rows if s != 10]))
    robot, dyn, ratio, tubes = _dynamics(space, robot, tr, cls, task, u, ran, reached)
    by_stage[10] = (ratio > 1.0, ratio - 1.0)
    flags = [by_stage[s][0] for s, *_ in rows]
    values = [band_value(lo, hi, scale, jnp.where(jnp.isfinite(by_stage[s][1]),
                                                  by_stage[s][1], 1e6))
              for s, lo, hi, scale in rows]
    ranges = joint_ranges(robot, tr.q)
    revolute = jnp.asarray(1.0 - robot.prismatic, ranges.dtype)
    diag = Diagnostics(
        fitness=None, stage=None, energy=_clean(grid_energy(dyn.power, task.dt)),
        energy_drives=_clean(drive_energy(dyn.drive_power, task.dt)),
        max_cond=_clean(cond), stress_ratio=ratio, mass=mass.total_moving_mass(robot),
        first_failure=tr.first_failure, q_start=start.q, range_corners=ranges,
        range_trajectory=ranges, actuator_force=_clean(jnp.max(jnp.abs(dyn.tau_a))),
        actuator_power=_clean(jnp.max(jnp.abs(dyn.drive_power))),
        active_velocity=_clean(jnp.max(qd_a)),
        chain_length=jnp.max(jnp.sum(mass.tube_lengths(robot), -1)),
        joint_range=jnp.max(revolute * ranges), collision_distance=distance,
        tubes=jnp.asarray(tubes, ranges.dtype))
    lf, lv = limit_stages(diag, lim.objective_limits)
    ids = [s for s, *_ in rows] + [len(STAGES) + 1 + i for i in range(len(lf))]
    fitness, stage = first_violated(flags + lf, values + lv,
                                    scalar_objective(diag, lim.objective_weights,
                                                     sc.energy_scale), ids)
    diag = diag._replace(fitness=fitness, stage=name_crossing(stage, crossed))
    return (diag, tr.q) if with_solution else diag


class ClassEvaluator:
    """``evaluate(pop (P, n), task, limits) -> Diagnostics (P,)`` (and the joint trajectories
    (P, T, m, n) with ``with_solution``) of a lower-mobility design space: one jitted,
    vmapped call (:func:`class_evaluator`).

    Attributes:
        space, scenario (its energy scale), settings (:class:`ClassSettings`), with_solution.
    """

    def __init__(self, space, scenario: Scenario, settings: ClassSettings,
                 with_solution: bool):
        self.space, self.scenario, self.settings = space, scenario, settings
        self.with_solution = with_solution
        self._core = _class_core(space, scenario, settings, with_solution)

    @property
    def n_dims(self) -> int:
        return self.space.n_dims

    def __call__(self, pop, task: Task, limits: Limits):
        pop = jnp.asarray(pop)
        if pop.ndim != 2 or pop.shape[-1] != self.n_dims:
            raise ValueError(f"population must have shape (P, {self.n_dims}) for "
                             f"{self.space.name}, got {pop.shape}")
        return self._core(pop, task, limits)


@functools.lru_cache(maxsize=32)
def _class_core(space, sc: Scenario, settings: ClassSettings, with_solution: bool):
    geom = None if space.collision is None else collision_geometry(space)

    @jit
    def swarm(pop, task: Task, limits: Limits):
        # points outside [0, 1] are clipped and NaN become 0.5, as in the 3T3R fitness
        pop = jnp.clip(jnp.where(jnp.isnan(pop), 0.5, pop), 0.0, 1.0)
        return jax.vmap(lambda u: _evaluate_one(space, sc, settings, u, task, limits,
                                                with_solution, geom))(pop)
    return swarm


def class_evaluator(space, scenario: Scenario | str = "paper",
                    settings: ClassSettings = ClassSettings(),
                    with_solution: bool = False) -> ClassEvaluator:
    """The batched evaluation of a lower-mobility design space (a
    :class:`~pkmjax.synthesis.design.DesignSpace` of a lower class or a :class:`ClassSpace`):
    a :class:`ClassEvaluator`.  ``scenario``: its energy scale.  Compiled programs are shared
    per (space, scenario, settings, with_solution); tasks and limits are traced.

    Raises:
      ValueError: for a 3T3R space or a robot that does not fit its class.
    """
    precision.apply_default()
    space = class_space(space)
    return ClassEvaluator(space, get_scenario(scenario), check_class_settings(space, settings),
                          bool(with_solution))


def class_fitness(space, task: Task | None = None, settings: ClassSettings = ClassSettings(),
                  objectives="energy", limits: dict | None = None,
                  scenario: Scenario | str = "paper") -> Fitness:
    """The swarm fitness of a lower-mobility design space: ``f(u (P, d), task=None,
    limits=None) -> (fitness (P,), Diagnostics (P,))`` for
    :func:`pkmjax.optim.optimise.run` (one batched call per generation).  ``objectives``
    (names or name -> weight) and ``limits`` (name -> largest physical value) from
    :data:`CLASS_OBJECTIVES`, as :class:`~pkmjax.synthesis.problem.Problem` takes them.

    Raises:
      ValueError: for an unknown class, a robot of the space that does not fit it, or an
        objective or limit the class fitness does not compute or that is malformed.
    """
    lim = default_limits(objectives, limits)
    names = [n for n, w, v in zip(OBJECTIVES, lim.objective_weights, lim.objective_limits)
             if w > 0 or np.isfinite(v)]
    check_class_objectives(names, "objective/limit", space)
    return Fitness(class_evaluator(space, scenario, settings), task, lim)
