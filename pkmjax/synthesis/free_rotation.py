"""The 3T3R fitness on a task whose rotation about the tool axis is free (task redundancy),
for a whole swarm in one batched call.

A six-DoF robot on a five-axis task (3T2R: the tool axis prescribed, the rotation about it,
x[5], free) has one redundant coordinate.  With ``FitnessSettings.free_rotation`` set
(:class:`~pkmjax.task.redundancy.RedundancySettings`: the criterion and the gains of the
null-space motion), every design of the swarm gets its own task: per design (vmapped)

1. the corner stages 1-4 on the task as given (:func:`~pkmjax.synthesis.stages.stage_corners`):
   the first corner's configuration, where the path starts with the task's rotation;
2. the null-space motion of x[5] from that configuration
   (:func:`pkmjax.task.redundancy.free_rotation_task`: a damped flow down the criterion's
   exact gradient along the trajectory; a design that failed step 1 keeps the task's rotation
   and is not iterated, and the flow stops driving at the first sample its pose IK fails);
3. the full hierarchical fitness of the 3T3R reference path on that design's task
   (:func:`~pkmjax.synthesis.stages.evaluate_robot`: corners at the rotation the path has
   there, trajectory IK, kinematic checks, dynamics, cut wrenches and stress, collisions and
   cross-sections as the design space has them, energy).

So the verdict of a design is the 3T3R fitness of the task its own null-space motion gives:
equal to :func:`free_rotation_task` followed by :func:`~pkmjax.synthesis.fitness.make_fitness`
on that task (tested to 1e-12).  What it costs: the corner IK runs twice (on the given and on
the moved task), and the swarm's designs run the per-design path under ``vmap`` (no packing of
the designs that passed stages 1-4, as :func:`~pkmjax.synthesis.swarm.evaluate_swarm` does on
a shared task).  :func:`design_task` returns one design's task (``Problem.design_task``:
figures, the MuJoCo export, a design's report).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from pkmjax.collision.capsules import collision_geometry
from pkmjax.synthesis.design import DesignSpace
from pkmjax.synthesis.stages import evaluate_robot, stage_corners
from pkmjax.synthesis.swarm import _sanitise_design
from pkmjax.synthesis.types import FitnessSettings, Limits
from pkmjax.task.redundancy import free_rotation_task
from pkmjax.task.scenario import Scenario
from pkmjax.task.tasks import Task

__all__ = ["design_task", "evaluate_swarm_free_rotation"]


def _decided(cs) -> jax.Array:
    """Whether stages 1-4 decided the design (bool ())."""
    return cs.flags[0] | cs.flags[1] | cs.flags[2] | cs.flags[3]


def design_task(space: DesignSpace, st: FitnessSettings, u, key, task: Task, lim: Limits):
    """One design's task with its free rotation moved (steps 1-2 of the module doc).

    Args:
      space: a 3T3R design space; st: settings with ``free_rotation`` set.
      u: (n,) normalised design; key: its IK key (:func:`~pkmjax.synthesis.fitness.design_key`).
      task: the task (its x[5] is the nominal tool rotation); lim: the ladder's thresholds.

    Returns:
      (robot, physical parameters, the design's :class:`~pkmjax.task.tasks.Task` (``dt`` the
      given task's)).
    """
    if st.free_rotation is None:
        raise ValueError("design_task: FitnessSettings.free_rotation is None (the task's "
                         "rotation is fixed)")
    phys = space.physical(_sanitise_design(u))
    robot = space.robot(phys)
    cs = stage_corners(robot, task, lim, st, key, phys["r_base"], phys["r_plf"])
    fr = free_rotation_task(robot, task, cs.q[0], st.free_rotation, frozen=_decided(cs),
                            fail_tol=lim.traj_fail_tol)
    return robot, phys, fr.task._replace(dt=task.dt)


def evaluate_swarm_free_rotation(space: DesignSpace, sc: Scenario, st: FitnessSettings, pop,
                                 keys, task: Task, lim: Limits, with_solution: bool = False):
    """All stages for a swarm pop (P, n) with IK keys (P, 2), every design on its own task
    (the module doc).  Returns Diagnostics (P,), and with ``with_solution`` the joint
    trajectories q (P, T, m, n) (non-finite values as 0, as
    :func:`~pkmjax.synthesis.swarm.evaluate_swarm`).  Fitness and stage are those of
    :func:`~pkmjax.synthesis.swarm.evaluate_swarm` on each design's task; a design that
    fails stages 1-4 carries the trajectory values :func:`evaluate_robot` computes for it
    (the shared-task swarm skips them and reports 0)."""
    geom = None if space.collision is None else collision_geometry(space.structure())
    design = space.sections
    joint = design is not None and design.mode == "joint"

    def one(u, key):
        robot, phys, t = design_task(space, st, u, key, task, lim)
        out = evaluate_robot(robot, t, space.mass_model, sc.energy_scale, st, lim, key,
                             phys["r_base"], phys["r_plf"], with_solution, geom, design,
                             space.tubes(phys) if joint else None)
        if not with_solution:
            return out
        diag, q = out
        return diag, jnp.where(jnp.isfinite(q), q, 0.0)

    return jax.vmap(one)(pop, keys)

