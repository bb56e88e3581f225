"""The stages of one design, composed from the reference kernels (the fitness's reference
path; :mod:`pkmjax.synthesis.swarm` evaluates a swarm with the same definitions, faster)."""
from __future__ import annotations

import jax
import jax.numpy as jnp

from pkmjax.collision.capsules import CollisionGeometry, collision_state
from pkmjax.dynamics import unified as D
from pkmjax.kinematics.ik import pose_ik
from pkmjax.kinematics.ik_trajectory import trajectory_ik_soa
from pkmjax.math import singular
from pkmjax.math import soa as S
from pkmjax.model import mass
from pkmjax.sections import tubes as CS
from pkmjax.sections.sensitivity import nested_sections
from pkmjax.sections.tubes import SectionDesign, joint_tubes, with_tubes
from pkmjax.synthesis.checks import (
    corner_failed,
    dynamic_stage,
    finite_or_inf,
    kinematic_checks,
    range_excess,
    reach_violations,
)
from pkmjax.synthesis.ladder import combine_stages, condition_violation
from pkmjax.synthesis.types import CornerStage, DynamicStage, FitnessSettings, Limits
from pkmjax.task.tasks import Task

__all__ = ["corner_ik", "corner_stage", "stage_corners", "stage_trajectory", "stage_motion",
           "stage_kinematic_checks", "stage_dynamics", "stage_collision_corners",
           "stage_collision_trajectory", "reaches_stress_stage", "stage_sections", "nested_tubes",
           "evaluate_robot"]


def _corner_sweep(solve, failed_of, corners, keys, hopeless):
    """The corner procedure of :func:`corner_ik` for any batch of legs: ``solve(x, q_prev,
    keys_k, first, frozen) -> PoseIKResult`` (q_prev None at the first corner solved),
    ``failed_of(phi) -> flags`` (per design), ``keys`` with a leading corner axis."""
    first = solve(corners[-1], None, keys[-1], True, hopeless)

    def step(carry, inp):
        q_prev, failed = carry
        x, k = inp
        r = solve(x, q_prev, k, False, failed)
        return (r.q, failed | failed_of(r.phi)), (r.q, r.phi)

    init = (first.q, hopeless | failed_of(first.phi))
    _, (qs, phis) = jax.lax.scan(step, init, (corners[:-1][::-1], keys[:-1][::-1]))
    q = jnp.concatenate([qs[::-1], first.q[None]], 0)
    phi = jnp.concatenate([phis[::-1], first.phi[None]], 0)
    return q, phi


def corner_ik(robot, corners, key, st: FitnessSettings, lim: Limits, hopeless=None):
    """IK at the corners, from the last corner backwards, each warm-started from the previous
    solution with random restarts (reference procedure).  Returns (q (K, m, n), phi (K, m, 6)).

    Once a corner has failed (or the design is ``hopeless`` from the geometric checks) the
    remaining corners are not iterated: stage 3 is decided, and a failed design must not keep
    the swarm's batched loop running."""
    hopeless = jnp.zeros((), bool) if hopeless is None else hopeless

    def solve(x, q_prev, k, first, frozen):
        R = st.corner_restarts_first if first else st.corner_restarts
        return pose_ik(robot, x, q_prev, key=k, n_restarts=R, settings=st.corner_ik,
                       frozen=frozen)

    return _corner_sweep(solve, lambda phi: corner_failed(phi, lim), corners,
                         jax.random.split(key, corners.shape[0]), hopeless)



def corner_stage(robot, lim: Limits, rho1, rho2, qc, phic) -> CornerStage:
    """:class:`CornerStage` from the reach violations and the corner IK's q, phi."""
    v3 = corner_failed(phic, lim)
    rho3 = jnp.mean(jnp.abs(phic))
    rho4 = range_excess(robot, qc)
    return CornerStage((rho1, rho2, rho3, rho4), (rho1 > 0, rho2 > 0, v3, rho4 > 0), qc)


def stage_corners(robot, task: Task, lim: Limits, st: FitnessSettings, key, r_base, r_plf):
    """Stages 1-4: leg length, coupling reach, IK at the corners, joint range at the corners."""
    rho1, rho2 = reach_violations(robot, task, r_base, r_plf)
    qc, phic = corner_ik(robot, task.corners, key, st, lim, hopeless=(rho1 > 0) | (rho2 > 0))
    return corner_stage(robot, lim, rho1, rho2, qc, phic)


def stage_trajectory(robot, task: Task, st: FitnessSettings, lim: Limits, q_start):
    """Stage 5 input: IK along the trajectory from the first corner's solution (m, n)."""
    return trajectory_ik_soa(robot, task.x, task.xd, task.xdd, S.from_last(q_start), task.dt,
                             st.traj_ik, lim.traj_fail_tol)


def stage_motion(robot, task: Task, st: FitnessSettings, lim: Limits, key, r_base, r_plf):
    """The motion the dynamics stages see: the corner IK (stages 1-4) and the trajectory IK
    from the first corner's solution.  Returns (:class:`~pkmjax.dynamics.unified.MotionSoA` (T
    samples), :class:`~pkmjax.dynamics.unified.ConstraintFactors`, first failing sample (T: none))."""
    cs = stage_corners(robot, task, lim, st, key, r_base, r_plf)
    sol = stage_trajectory(robot, task, st, lim, cs.q[0])
    return (D.MotionSoA.on_path(sol.q, sol.qd, sol.qdd, task),
            D.ConstraintFactors(sol.ev, sol.factors), sol.first_failure)


def stage_kinematic_checks(robot, task: Task, lim: Limits, sol):
    """Stages 5-8: trajectory IK failure, joint range, active joint velocity, configuration flip."""
    return kinematic_checks(robot, task, lim, S.to_last(sol.q), S.to_last(sol.qd),
                            sol.first_failure)


def stage_dynamics(robot, task: Task, mm: mass.MassModel, sol, section=None):
    """Stages 9-10 and the objective: condition number of J^-1 and whether its determinant
    changes sign between two solved samples (a singularity between them,
    :func:`pkmjax.math.singular.crosses_singularity`), material stress (eq. 29-30)
    from the cut wrenches against the yield strength of the mass model ``mm``, grid energy
    (eq. 19-21).  ``section``: (A0, W) of the tubes, scalars or (n,) per joint (default:
    the mass model's tube)."""
    dyn, _ = D.inverse_dynamics_soa(D.dynamics_model(robot),
                                    D.MotionSoA.on_path(sol.q, sol.qd, sol.qdd, task),
                                    D.ConstraintFactors(sol.ev, sol.factors), with_cond=True)
    A0, W = mass.tube_section(mm) if section is None else section
    jf = jnp.stack([S.to_last(f) for f in dyn.joint_force], -2)  # (T, m, n, 3)
    jm = jnp.stack([S.to_last(f) for f in dyn.joint_moment], -2)
    sigma = jnp.max(finite_or_inf(D.link_stress(jf, jm, A0, W)), axis=0)  # (m, n)
    tau_max = jnp.max(finite_or_inf(jnp.abs(jnp.stack(dyn.tau_a, -1))))
    crossed = singular.crosses_singularity(
        dyn.det_sign_J, jnp.arange(dyn.power.shape[0]) < sol.first_failure)
    return dynamic_stage(robot, task, mm.yield_strength, dyn.cond_J, sigma, dyn.power,
                         dyn.drive_power, tau_max, crossed)


def reaches_stress_stage(flags, ds: DynamicStage, lim: Limits):
    """Whether a design passed every stage before stage 10 (``flags``: the violation flags
    of stages 1-8; stage 9 from its :class:`DynamicStage` ``ds``)."""
    f9, _ = condition_violation(ds.max_cond, ds.crossed, lim.cond_limit)
    return ~jnp.any(jnp.stack([jnp.asarray(f) for f in flags])) & ~f9


def stage_sections(robot, motion: D.MotionSoA, kin: D.ConstraintFactors, task: Task,
                   mm: mass.MassModel, design: SectionDesign, reached):
    """Nested cross-section design (:mod:`pkmjax.sections.tubes`) of a 3T3R design along
    ``motion`` with the constraint factors ``kin``: :func:`nested_tubes`."""
    return nested_tubes(robot, lambda: CS.section_model(robot, motion, kin, design.space,
                                                        task.dt, mm), mm, design, reached)


def nested_tubes(robot, section_model, mm: mass.MassModel, design: SectionDesign, reached):
    """The tubes (C, 2) of the nested inner optimisation for a design that ``reached`` stage
    10 (links of the mass model ``mm``, its material), else the mass model's tube in every
    class (the optimisation is skipped where the program branches, i.e. outside ``vmap``).
    section_model: () -> the design's :class:`~pkmjax.sections.tubes.SectionModel`, built
    in the branch that optimises.  Returns (tubes, the robot with these tubes, their
    (A0, W) per joint)."""
    default = mass.scenario_tubes(mm, design.space.n_classes, robot.dh_a.dtype)
    tubes = jax.lax.cond(
        reached,
        lambda: nested_sections(section_model(), design, mm.yield_strength, mm).sections,
        lambda: default)
    return tubes, with_tubes(robot, design.space, tubes, mm), mass.tube_section(
        mm, *joint_tubes(design.space, tubes))


def stage_collision_corners(geom: CollisionGeometry, robot, q_corners):
    """Stages 21-23 (the first three of COLLISION_STAGES): self-collision, installation space and obstacles at the corners'
    joint values q_corners (K, m, n).  Returns :class:`~pkmjax.collision.capsules.CollisionState`."""
    return collision_state(geom, robot, q_corners)


def stage_collision_trajectory(geom: CollisionGeometry, robot, q, first_failure):
    """Stages 24-26: the collision checks at every ``trajectory_stride``-th sample of the
    joint trajectory q (T, m, n) that the trajectory IK solved (index < first_failure)."""
    k = geom.model.trajectory_stride
    t = jnp.arange(0, q.shape[0], k)
    return collision_state(geom, robot, q[::k], t < first_failure)


def evaluate_robot(robot, task: Task, mm: mass.MassModel, energy_scale, st: FitnessSettings,
                   lim: Limits, key, r_base, r_plf, with_solution: bool = False,
                   collision: CollisionGeometry | None = None,
                   sections: SectionDesign | None = None, tubes=None):
    """All stages for one design (vmap for a swarm) whose links are those of the mass model
    ``mm`` (tube, material), its energy normalised by ``energy_scale`` (J), with the collision stages of
    ``collision`` (:func:`pkmjax.collision.capsules.collision_geometry`) if given and the
    cross-section design ``sections`` if given: nested (:func:`stage_sections`), or joint
    with the design's ``tubes`` (C, 2) (``robot`` must carry their inertia:
    :meth:`pkmjax.synthesis.design.DesignSpace.robot` does).  Returns
    :class:`Diagnostics`, and with ``with_solution`` also the joint trajectory (T, m, n) of
    the trajectory IK."""
    cs = stage_corners(robot, task, lim, st, key, r_base, r_plf)
    sol = stage_trajectory(robot, task, st, lim, cs.q[0])
    ks = stage_kinematic_checks(robot, task, lim, sol)
    section = None
    if sections is not None and sections.mode == "joint":
        if tubes is None:
            raise ValueError("evaluate_robot: a joint cross-section design needs the "
                             "design's tubes (DesignSpace.tubes of its variables)")
        section = mass.tube_section(mm, *joint_tubes(sections.space, tubes))
    ds = stage_dynamics(robot, task, mm, sol, section)
    if sections is not None and sections.mode == "nested":
        reached = reaches_stress_stage(tuple(cs.flags) + tuple(ks.flags), ds, lim)
        tubes, robot, section = stage_sections(
            robot, D.MotionSoA.on_path(sol.q, sol.qd, sol.qdd, task),
            D.ConstraintFactors(sol.ev, sol.factors), task, mm, sections, reached)
        ds = stage_dynamics(robot, task, mm, sol, section)
    coll = None
    if collision is not None:
        coll = (stage_collision_corners(collision, robot, cs.q),
                stage_collision_trajectory(collision, robot, S.to_last(sol.q), sol.first_failure),
                collision.model.depth_scale)
    if tubes is None:
        tubes = mass.scenario_tubes(mm, 1, ds.energy.dtype)
    diag = combine_stages(robot, energy_scale, lim, cs, ks, ds, sol.first_failure, tubes, coll)
    return (diag, S.to_last(sol.q)) if with_solution else diag
