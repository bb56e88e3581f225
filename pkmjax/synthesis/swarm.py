"""A swarm in one batched call: stages 1-4 for every design, the trajectory stages only for
the designs that passed them, packed into chunks inside ``lax.while_loop``s.

Execution choices (chunk sizes, the leg-major layout of :mod:`pkmjax.dynamics.legwise`) change the
speed, never the results: they equal :func:`pkmjax.synthesis.stages.evaluate_robot` per design.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from pkmjax.collision.capsules import collision_geometry
from pkmjax.dynamics import unified as D
from pkmjax.dynamics.legwise import (
    joint_trajectory,
    sample_major_motion,
    trajectory_dynamics_legwise,
    trajectory_solution_legwise,
)
from pkmjax.dynamics.legwise import trajectory_stages_legwise as legwise_stages
from pkmjax.kinematics import closure as K
from pkmjax.kinematics.ik import IKSettings, _step_limits, pose_ik_soa, random_joint_values
from pkmjax.kinematics.ik_trajectory import ScanLegs, trajectory_scan_legs
from pkmjax.kinematics.legs import leg_params
from pkmjax.math import soa as S
from pkmjax.model import mass
from pkmjax.sections.tubes import joint_tubes, with_tubes
from pkmjax.synthesis.checks import corner_failed, dynamic_stage, kinematic_checks, reach_violations
from pkmjax.synthesis.design import DesignSpace
from pkmjax.synthesis.ladder import combine_stages
from pkmjax.synthesis.stages import (
    _corner_sweep,
    corner_stage,
    reaches_stress_stage,
    stage_collision_corners,
    stage_collision_trajectory,
    stage_sections,
)
from pkmjax.synthesis.types import FitnessSettings, Limits
from pkmjax.task.scenario import Scenario
from pkmjax.task.tasks import Task

__all__ = ["trajectory_chunk_size", "scan_chunk_size", "scan_chunk_wide_size",
           "scan_chunk_plan", "SCAN_WIDE_MAX", "swarm_legs", "swarm_corner_ik",
           "swarm_corners", "evaluate_swarm"]


def _sanitise_design(u):
    """Non-finite entries -> 0.5, then clipped into the box [0, 1]."""
    return jnp.clip(jnp.where(jnp.isfinite(u), u, 0.5), 0.0, 1.0)


def _chunk(n_designs: int, k, name: str, cpu_default: int) -> int:
    """k validated and capped at n_designs; k None: cpu_default on the CPU, else n_designs."""
    if k is None:
        k = cpu_default if jax.default_backend() == "cpu" else n_designs
    if not (isinstance(k, (int, np.integer)) and not isinstance(k, bool) and k >= 1):
        raise ValueError(f"{name} must be None or an int >= 1, got {k!r}")
    return int(min(k, n_designs))


def trajectory_chunk_size(n_designs: int, settings: FitnessSettings) -> int:
    """Designs per batched call of the vectorised trajectory stages (solution pass of the
    trajectory IK, kinematic checks, dynamics): ``settings.trajectory_chunk``, or 1 on the CPU
    and P on other backends (parallel hardware wants width).  On the CPU their cost is linear
    in the designs and one design per call is the cheapest per design (BENCHMARKS.md,
    "Packed trajectory stages"); it also wastes nothing on padding."""
    return _chunk(n_designs, settings.trajectory_chunk, "trajectory_chunk", 1)


def scan_chunk_size(n_designs: int, settings: FitnessSettings) -> int:
    """Designs per batched call of the sequential trajectory IK scan: ``settings.scan_chunk``,
    or ceil(P / 6) on the CPU and P elsewhere.  A scan call costs a fixed part (its T steps of
    small operations) plus a part per design, about four designs' worth together on the CPU
    (BENCHMARKS.md, "Packed trajectory stages"), so it wants wider calls than the vectorised
    stages."""
    return _chunk(n_designs, settings.scan_chunk, "scan_chunk", -(-n_designs // 6))


# Widest default wide scan call (designs).  Doubling a chunk of more than ~34 designs saves
# little of the call's fixed part, while its run-time buffers (the pose-dependent arrays of
# every leg and sample, the joint trajectories) grow with the width (BENCHMARKS.md,
# "Packed trajectory stages").
SCAN_WIDE_MAX = 68


def scan_chunk_wide_size(n_designs: int, settings: FitnessSettings) -> int:
    """Designs per wide call of the trajectory IK scan (:func:`scan_chunk_plan`):
    ``settings.scan_chunk_wide``, or on the CPU 2 :func:`scan_chunk_size` (at most P) where
    that is at most :data:`SCAN_WIDE_MAX`, else (and on other backends)
    :func:`scan_chunk_size`.  A value <= the scan chunk turns wide calls off."""
    K = scan_chunk_size(n_designs, settings)
    default = min(2 * K, n_designs) if 2 * K <= SCAN_WIDE_MAX else K
    return max(K, _chunk(n_designs, settings.scan_chunk_wide, "scan_chunk_wide", default))


def scan_chunk_plan(n_alive, K: int, K_wide: int):
    """(wide calls, narrow calls) of the trajectory IK scan for n_alive designs: wide calls
    of K_wide designs first, then calls of K.  A scan call costs a fixed part (its T steps of
    small operations) plus a part per design, so with K_wide = 2 K a remainder of more than K
    designs takes one wide call instead of two narrow ones.  n_alive may be traced;
    K_wide <= K: narrow calls only."""
    if K_wide <= K:
        return n_alive * 0, (n_alive + K - 1) // K
    n_wide = n_alive // K_wide
    rem = n_alive - n_wide * K_wide
    extra = rem > K
    return n_wide + extra, jnp.where(extra, 0, (rem + K - 1) // K)


def _zero_buffers(template, P):
    """Zeros of ``template``'s shapes (leading axis K) with leading axis P."""
    return jax.tree.map(lambda t: jnp.zeros((P,) + t.shape[1:], t.dtype), template)


def _packed_loop(run, n_chunks, first, n_alive, order, P, K, buffers):
    """Run ``run(idx (K,)) -> pytree with leading axis K`` on ``n_chunks`` chunks of K of the
    alive designs ``order[:n_alive]``, from position ``first`` on (a ``while_loop``),
    scattering each result into ``buffers`` (leading axis P)."""
    def body(carry):
        i, buf = carry
        slot = first + i * K + jnp.arange(K)
        idx = order[jnp.minimum(slot, P - 1)]
        # slots past the last alive design repeat one; their results are dropped (index P)
        target = jnp.where(slot < n_alive, idx, P)
        out = run(idx)
        buf = jax.tree.map(lambda b, o: b.at[target].set(o, mode="drop"), buf, out)
        return i + 1, buf

    return jax.lax.while_loop(lambda c: c[0] < n_chunks, body, (jnp.int32(0), buffers))[1]


def swarm_legs(robots, ik_settings: IKSettings):
    """:class:`~pkmjax.kinematics.ik_trajectory.ScanLegs` (leg parameters, platform parameters, IK step limits) of
    a batch of designs (robots: batched pytree (P,)) with their P * m legs as one leg axis
    (design by design, m consecutive legs each; per-design values repeated for each leg)."""
    P, m = robots.dh_a.shape[0], robots.n_legs

    def flat(v):  # (P,) or (P, m) -> (P * m,)
        v = v.reshape(v.shape + (1,) * (2 - v.ndim))
        return jnp.broadcast_to(v, (P, m)).reshape(P * m)

    per_design = (jax.vmap(leg_params)(robots), jax.vmap(K.platform_params)(robots),
                  jax.vmap(lambda r: _step_limits(r, ik_settings))(robots))
    return ScanLegs(*jax.tree.map(flat, per_design))


def swarm_corner_ik(robots, corners, keys, st: FitnessSettings, lim: Limits, hopeless):
    """:func:`corner_ik` of every design of a swarm (robots: a batched pytree (P,), keys
    (P, 2), hopeless (P,)) with the swarm's P * m legs as one leg axis.  Under ``vmap`` over
    designs the IK's arrays are (P, starts, m), legs minor; here (starts, P * m), which XLA's
    unfused CPU kernels process faster per element (BENCHMARKS.md, "Array layout").  The
    legs are independent and converged ones are frozen, so the results equal those of
    :func:`corner_ik` per design.  Returns q (P, K, m, n), phi (P, K, m, 6)."""
    P, m, n = hopeless.shape[0], robots.n_legs, robots.n_joints
    dtype = robots.dh_a.dtype
    lp, pp, limits = swarm_legs(robots, st.corner_ik)
    pris = (jnp.asarray(np.tile(robots.prismatic, (P, 1)), dtype) if robots.joint_masks is None
            else robots.prismatic.reshape(P * m, n).astype(dtype))  # (P m, n)
    to_legs = lambda d: jnp.repeat(d, m)  # per design (P,) -> per leg
    per_design = lambda v: v.reshape((P, m) + v.shape[1:])

    def solve(x, q_prev, k, first, frozen):
        R = st.corner_restarts_first if first else st.corner_restarts
        q0 = jnp.zeros((P * m, n), dtype) if q_prev is None else q_prev
        # the same random starts as pose_ik draws per design from its key
        qr = jax.vmap(lambda r, kk: random_joint_values(r, kk, (R,)))(robots, k)  # (P, R, m, n)
        qr = jnp.moveaxis(qr, 0, 1).reshape(R, P * m, n)
        starts = jnp.concatenate([q0[None], qr], 0) if R > 0 else q0[None]
        return pose_ik_soa(lp, pp, limits, pris, starts, jnp.asarray(x, dtype), st.corner_ik,
                           to_legs(frozen))

    failed_of = lambda phi: jax.vmap(lambda p: corner_failed(p, lim))(per_design(phi))
    keys_k = jnp.moveaxis(jax.vmap(lambda k: jax.random.split(k, corners.shape[0]))(keys), 0, 1)
    q, phi = _corner_sweep(solve, failed_of, corners, keys_k, hopeless)  # (K, P * m, ...)
    back = lambda v: jnp.moveaxis(v.reshape((v.shape[0], P, m) + v.shape[2:]), 1, 0)
    return back(q), back(phi)


def swarm_corners(robots, task: Task, lim: Limits, st: FitnessSettings, keys, r_base, r_plf):
    """:func:`stage_corners` of a swarm (batched robots, keys (P, 2), r_base, r_plf (P,)),
    the corner IK on the swarm's legs as one axis (:func:`swarm_corner_ik`)."""
    rho1, rho2 = jax.vmap(lambda r, a, b: reach_violations(r, task, a, b))(robots, r_base, r_plf)
    qc, phic = swarm_corner_ik(robots, task.corners, keys, st, lim, (rho1 > 0) | (rho2 > 0))
    return jax.vmap(lambda r, a, b, q, p: corner_stage(r, lim, a, b, q, p))(
        robots, rho1, rho2, qc, phic)


def evaluate_swarm(space: DesignSpace, sc: Scenario, st: FitnessSettings, pop, keys, task: Task,
                   lim: Limits, with_solution: bool = False):
    """All stages for a swarm of designs pop (P, n) of ``space`` with IK keys (P, 2).

    Stages 1-4 run for every design.  The trajectory stages (IK along the trajectory,
    kinematic checks, dynamics: most of the cost) run only for the designs that passed
    stages 1-4 -- in the paper's swarms 70-98 % fail there, and their fitness is already
    decided by the masked ladder.  Those designs are packed (alive first, stable order) and
    evaluated chunk by chunk in ``lax.while_loop``s whose trip counts are the numbers of chunks
    needed, so the whole swarm is still one batched, jittable call: first the sequential
    trajectory IK scan (wide chunks then chunks of :func:`scan_chunk_size`, as
    :func:`scan_chunk_plan`; its joint trajectories kept in a (P, T, m, n) buffer), then the vectorised stages (chunks of :func:`trajectory_chunk_size`),
    leg-major (:func:`pkmjax.dynamics.legwise.trajectory_stages_legwise`).
    Results equal those of :func:`evaluate_robot` per design; for designs that failed stages
    1-4 the trajectory diagnostics are not computed and read 0 (energy, max_cond,
    stress_ratio, first_failure, range_trajectory).

    Returns Diagnostics (P,), and with ``with_solution`` the joint trajectories q (P, T, m, n)
    (zeros for designs not run)."""
    P = pop.shape[0]

    def build(u):
        phys = space.physical(_sanitise_design(u))
        return space.robot(phys), phys

    robots, phys = jax.vmap(build)(pop)
    cs = swarm_corners(robots, task, lim, st, keys, phys["r_base"], phys["r_plf"])
    alive = ~(cs.flags[0] | cs.flags[1] | cs.flags[2] | cs.flags[3])  # (P,)
    # the geometry is that of the structure (the robot limits, traced here, do not enter it)
    geom = None if space.collision is None else collision_geometry(space.structure())
    if geom is not None:
        # the corner collision stages come before the trajectory: designs failing them are
        # decided there and skip the trajectory stages like those failing stages 1-4
        cc = jax.vmap(lambda r, q: stage_collision_corners(geom, r, q))(robots, cs.q)
        alive = alive & (cc.self_depth <= 0) & (cc.installation <= 0) & (cc.obstacle_depth <= 0)
    n_alive = jnp.sum(alive.astype(jnp.int32))
    order = jnp.argsort(~alive, stable=True)  # alive designs first
    pick = lambda idx: jax.tree.map(lambda v: v[idx], robots)

    m, n = robots.n_legs, robots.n_joints

    # jitted (inlined into the caller's program) so that the eval_shape of the buffers'
    # template and the call in the loop body share one trace: tracing is a large part of the
    # generation step's compile time (BENCHMARKS.md, "Compile time")
    @jax.jit
    def scan_chunk(idx):
        # the chunk's designs as one axis of legs (as swarm_corner_ik): arrays (k m,), not
        # (k, m) with the 6 legs minor; a failing design stops iterating on its own
        q0 = S.from_last(cs.q[idx, 0].reshape(-1, n))
        q_t, _ = trajectory_scan_legs(swarm_legs(pick(idx), st.traj_ik), task, q0, st.traj_ik,
                                      lim.traj_fail_tol, group=m)
        return jnp.moveaxis(S.to_last(q_t).reshape(-1, idx.shape[0], m, n), 1, 0)

    Ks, Kw = scan_chunk_size(P, st), scan_chunk_wide_size(P, st)
    n_wide, n_narrow = scan_chunk_plan(n_alive, Ks, Kw)
    q_all = _zero_buffers(jax.eval_shape(scan_chunk, jnp.zeros((Ks,), order.dtype)), P)
    if Kw > Ks:
        q_all = _packed_loop(scan_chunk, n_wide, 0, n_alive, order, P, Kw, q_all)
    q_all = _packed_loop(scan_chunk, n_narrow, n_wide * Kw, n_alive, order, P, Ks, q_all)

    mm = space.mass_model  # the links' tube and material
    section = mass.tube_section(mm)

    # the cross-section design (pkmjax.sections.tubes): None (the scenario's tube), nested
    # (tubes chosen per design for its motion) or joint (tubes among the design variables)
    design = space.sections
    C = 1 if design is None else design.space.n_classes
    default_tubes = mass.scenario_tubes(mm, C, pop.dtype)
    joint = design is not None and design.mode == "joint"
    tubes_all = (jax.vmap(space.tubes)(phys) if joint
                 else jnp.broadcast_to(default_tubes, (P, C, 2)))

    def vectorised_stages(robot, q_t, tubes):
        # leg-major (pkmjax.dynamics.legwise): the same results as stage_trajectory's solution pass,
        # stage_kinematic_checks and stage_dynamics, ~1.5x faster on the CPU
        if design is None or joint:
            sec = section if design is None else mass.tube_section(
                mm, *joint_tubes(design.space, tubes))
            r = legwise_stages(robot, task.x, task.xd, task.xdd, S.from_last(q_t),
                               lim.traj_fail_tol, sec)
            q, qd, ff = r.q, r.qd, r.first_failure
            ks = kinematic_checks(robot, task, lim, q, qd, ff)
            ds = dynamic_stage(robot, task, mm.yield_strength, r.cond, r.sigma, r.power,
                               r.drive_power, r.actuator_force, r.crossed)
        else:
            ks, ds, q, ff, tubes = nested_stages(robot, q_t)
        if geom is None:
            return ks, ds, ff, tubes
        return ks, ds, ff, tubes, stage_collision_trajectory(geom, robot, q, ff)

    def nested_stages(robot, q_t):
        # as stages.evaluate_robot with sections: the fixed tube's dynamics decide stages
        # 5-9; a design that reaches stage 10 gets its tubes and their dynamics
        x, xd, xdd = task.x, task.xd, task.xdd
        sol = trajectory_solution_legwise(robot, x, xd, xdd, S.from_last(q_t), lim.traj_fail_tol)
        cond, sigma, power, drive_power, tau_max, crossed = trajectory_dynamics_legwise(
            robot, x, xd, xdd, sol, section)
        q, qd = joint_trajectory(sol.q), joint_trajectory(sol.qd)
        ks = kinematic_checks(robot, task, lim, q, qd, sol.first_failure)
        ds0 = dynamic_stage(robot, task, mm.yield_strength, cond, sigma, power, drive_power,
                            tau_max, crossed)
        reached = reaches_stress_stage(ks.flags, ds0, lim)
        motion = sample_major_motion(sol, x, xd, xdd)

        def with_sections():
            kin = D.constraint_factors(D.dynamics_model(robot), motion)
            tubes, robot2, section2 = stage_sections(robot, motion, kin, task, mm, design,
                                                     True)
            _, *rest, _ = trajectory_dynamics_legwise(robot2, x, xd, xdd, sol, section2,
                                                      with_cond=False)
            return (tubes, *rest)

        tubes, sigma, power, drive_power, tau_max = jax.lax.cond(
            reached, with_sections,
            lambda: (default_tubes, sigma, power, drive_power, tau_max))
        ds = dynamic_stage(robot, task, mm.yield_strength, cond, sigma, power, drive_power,
                           tau_max, crossed)
        return ks, ds, q, sol.first_failure, tubes

    @jax.jit  # one trace for the template and the loop body, as scan_chunk
    def stages_chunk(idx):
        if design is not None and not joint and idx.shape[0] == 1:
            # one design unbatched, so that lax.cond skips the inner optimisation of a
            # design that fails before stage 10 (under vmap both branches would run)
            out = vectorised_stages(jax.tree.map(lambda v: v[0], pick(idx)), q_all[idx[0]],
                                    tubes_all[idx[0]])
            return jax.tree.map(lambda v: v[None], out)
        return jax.vmap(vectorised_stages)(pick(idx), q_all[idx], tubes_all[idx])

    Kc = trajectory_chunk_size(P, st)
    # designs not run keep the zero buffers: no violated trajectory stage flag, first_failure 0
    # (no sample solved); their fitness comes from stages 1-4
    out = _packed_loop(
        stages_chunk, (n_alive + Kc - 1) // Kc, 0, n_alive, order, P, Kc,
        _zero_buffers(jax.eval_shape(stages_chunk, jnp.zeros((Kc,), order.dtype)), P))
    ks, ds, first_failure, tubes = out[:4]
    # designs not run hold zero tubes: they have the scenario's (joint: their own)
    tubes = jnp.where(tubes[..., :1] > 0, tubes, tubes_all)
    if design is not None and not joint:
        robots = jax.vmap(lambda r, t: with_tubes(r, design.space, t, mm))(robots, tubes)
    if geom is None:
        diag = jax.vmap(lambda r, c, k, d, ff, t: combine_stages(
            r, sc.energy_scale, lim, c, k, d, ff, t))(robots, cs, ks, ds, first_failure, tubes)
    else:
        ct = out[4]
        scale = geom.model.depth_scale
        diag = jax.vmap(lambda r, c, k, d, ff, t, c1, c2: combine_stages(
            r, sc.energy_scale, lim, c, k, d, ff, t, (c1, c2, scale)))(
                robots, cs, ks, ds, first_failure, tubes, cc, ct)
    if not with_solution:
        return diag
    return diag, jnp.where(jnp.isfinite(q_all), q_all, 0.0)
