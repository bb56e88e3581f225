"""Leg-major evaluation of the vectorised trajectory stages (the fitness's hot path).

The SoA kernels take any batch shape that ends in the leg axis m, so along a trajectory
their arrays are (T, m): XLA lays them out with the 6 legs as the minor dimension.  On the
CPU, where pkmjax compiles without XLA's fusion pass (:mod:`pkmjax.backend.compile`) and every
elementwise operation is its own loop over memory, such a loop is much slower than one over a
long minor axis (BENCHMARKS.md, "Array layout").  Here everything that concerns one leg runs
under ``vmap`` over the legs, and for one leg its T samples are the kernels' leg axis: the
leg's parameters (shape (1,)) broadcast over them and the poses come in aligned with them
(``x_aligned``, :func:`pkmjax.math.soa.against_legs`).  So its arrays are (m, T), samples minor,
with no trailing unit axis (which XLA's loops handle worse: BENCHMARKS.md, "Array layout");
only the coupling of the legs (tau_x, J^-1, actuator forces, the condition number) runs per
sample.  The kernels are the same as in
:func:`pkmjax.kinematics.ik_trajectory.trajectory_solution_soa` and :func:`pkmjax.dynamics.unified.inverse_dynamics_soa`,
so the results equal theirs (the fitness tests compare the two paths).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pkmjax.dynamics import unified as D
from pkmjax.dynamics.rnea import gravity_base, leg_inertia
from pkmjax.kinematics import closure as K
from pkmjax.kinematics.ik_trajectory import failure_flags, zero_non_finite
from pkmjax.kinematics.legs import leg_params
from pkmjax.math import linalg, singular
from pkmjax.math import soa as S


class LegwiseSolution(NamedTuple):
    """Solution pass of the trajectory IK, leg-major: per-leg values have shape (m, T)."""
    q: tuple  # over joints; non-finite values -> 0
    qd: tuple
    qdd: tuple
    ev: K.ConstraintEval  # at the scan's (unclean) q
    factors: tuple  # LU of dPhi/dq
    first_failure: jax.Array  # () first sample whose residual exceeds fail_tol (T if none)


class LegwiseStages(NamedTuple):
    """Results of :func:`trajectory_stages_legwise` for one design."""
    q: jax.Array  # (T, m, n) joint trajectory, non-finite values -> 0
    qd: jax.Array  # (T, m, n)
    first_failure: jax.Array  # () first sample whose residual exceeds fail_tol (T if none)
    cond: jax.Array  # (T,) condition number of J^-1
    sigma: jax.Array  # (m, n) largest link stress along the trajectory (eq. 29)
    power: jax.Array  # (T,) DC-link power (eq. 19)
    drive_power: jax.Array  # (T, m)
    actuator_force: jax.Array  # () largest |actuator force/torque| (non-finite: inf)
    crossed: jax.Array  # () bool: det(J^-1) changes sign between two solved samples


def _one_leg(tree):
    """A leg's slice under vmap (scalars) as parameters of shape (1,), which broadcast over
    the leg's samples."""
    return jax.tree.map(lambda v: v[None], tree)


def _legs_last(tree):
    """Outputs of the vmap over legs (m, T) -> (T, m)."""
    return jax.tree.map(lambda v: v.T, tree)


def _legs(robot):
    """Everything per leg, every leaf (m,): leg parameters, platform coupling, inertia,
    actuated-joint masks."""
    lp, pp, li = leg_params(robot), K.platform_params(robot), leg_inertia(robot)
    return lp, pp.plf_pos, pp.plf_rot, li, D.actuated_mask_soa(robot, robot.dh_a.dtype)


def trajectory_solution_legwise(robot, x, xd, xdd, q_t, fail_tol) -> LegwiseSolution:
    """As :func:`pkmjax.kinematics.ik_trajectory.trajectory_solution_soa` (constraints at the scan's solutions,
    failure flags, exact qd (eq. 5) and qdd (eq. 7)), leg-major.  x, xd, xdd (T, 6); q_t SoA
    tuple over joints of (T, m) (the scan's joint trajectory)."""
    pp = K.platform_params(robot)
    xs = tuple(S.from_last(v) for v in (x, xd, xdd))  # 6-tuples of (T,)

    def solve_leg(leg, q_leg):
        lp1, plf_pos, plf_rot, _, _ = _one_leg(leg)
        pp1 = pp._replace(plf_pos=plf_pos, plf_rot=plf_rot)
        q = tuple(q_leg)  # (T,): the samples are the leg axis
        plat = K.platform_pose_soa(pp1, xs[0], x_aligned=True)
        ev = K.evaluate_constraints_soa(lp1, pp1, q, xs[0], plat)
        fac = linalg.lu_factor(ev.phi_q)
        qd = K.joint_velocities_soa(fac, ev.phi_x, xs[1], x_aligned=True)
        h = K.constraint_second_derivative_soa(lp1, pp1, q, qd, xs[0], xs[1], ev, plat,
                                               x_aligned=True)
        qdd = K.joint_accelerations_soa(fac, ev.phi_x, xs[2], h, x_aligned=True)
        phi_abs = jnp.max(jnp.stack([jnp.abs(p) for p in ev.phi], -1), axis=-1)  # (T,)
        finite = jnp.all(jnp.stack([jnp.isfinite(c) for v in (q, qd, qdd) for c in v], -1),
                         axis=-1)
        return (zero_non_finite(q), zero_non_finite(qd), zero_non_finite(qdd), ev, fac,
                phi_abs, finite)

    q, qd, qdd, ev, fac, phi_abs, finite = jax.vmap(solve_leg)(_legs(robot),
                                                               tuple(c.T for c in q_t))
    _, _, first_fail = failure_flags(jnp.max(phi_abs, axis=0), jnp.all(finite, axis=0),
                                     fail_tol)
    return LegwiseSolution(q, qd, qdd, ev, fac, first_fail)


def trajectory_dynamics_legwise(robot, x, xd, xdd, sol: LegwiseSolution, section,
                                with_cond: bool = True):
    """Inverse dynamics, cut wrenches and link stress along the trajectory (as
    :func:`pkmjax.synthesis.fitness.stage_dynamics`), leg-major.  section: (A0, W) of the link tubes
    (:func:`pkmjax.model.mass.tube_section`).  Returns (cond (T,) of J^-1, sigma (m, n) largest link
    stress (eq. 29), power (T,) DC-link power (eq. 19), drive_power (T, m), largest
    |actuator force| (), whether det(J^-1) changes sign between two solved samples: a
    singularity between them, :func:`pkmjax.math.singular.crosses_singularity`); cond is
    None without ``with_cond``."""
    xs = tuple(S.from_last(v) for v in (x, xd, xdd))
    g0 = gravity_base(robot)

    def leg_part(leg, ev, fac, qd, qdd):
        lp1, _, _, li1, e1 = _one_leg(leg)
        return D.leg_dynamics_soa(lp1, li1, ev, fac, qd, qdd, g0, e1)

    legs = _legs(robot)
    leg_dyn = jax.vmap(leg_part)(legs, sol.ev, sol.factors, sol.qd, sol.qdd)
    # per sample over the legs (eq. 12-13)
    tau_P = D.platform_generalised_force_soa(robot, xs[0], xs[1], xs[2], robot.gravity)
    tau_a, _, Jinv, det_sign = D.actuator_forces_soa(_legs_last(leg_dyn.legs_x),
                                                     _legs_last(leg_dyn.jrow), tau_P)
    tau_a = jnp.stack(tau_a, axis=0)  # (m, T)

    def wrench_leg(ev_leg, leg_leg, tau_a_leg):
        _, _, jf, jm = D.cut_wrenches_soa(ev_leg, leg_leg, tau_a_leg)
        n = len(jf)
        A0, W = (jnp.broadcast_to(v, (n,)) for v in section)
        # eq. (29) at the proximal end of every link, largest along the trajectory
        # (non-finite stresses count as infinite, as in pkmjax.synthesis.fitness.stage_dynamics)
        stress = lambda f, mo, a, w: D.link_stress(jnp.stack(f, -1), jnp.stack(mo, -1), a, w)
        return jnp.stack([jnp.max(jnp.where(jnp.isfinite(s), s, jnp.inf))
                          for s in map(stress, jf, jm, A0, W)])

    sigma = jax.vmap(wrench_leg)(sol.ev, leg_dyn, tau_a)  # (m, n)
    qd_a = sum(e[:, None] * v for e, v in zip(legs[4], sol.qd))  # (m, T)
    drive_power = (tau_a * qd_a).T  # (T, m)
    tau_max = jnp.max(jnp.where(jnp.isfinite(tau_a), jnp.abs(tau_a), jnp.inf))
    cond = singular.condition_number_soa(Jinv) if with_cond else None
    crossed = singular.crosses_singularity(det_sign,
                                           jnp.arange(det_sign.shape[0]) < sol.first_failure)
    return cond, sigma, jnp.sum(drive_power, axis=-1), drive_power, tau_max, crossed


def sample_major_motion(sol: LegwiseSolution, x, xd, xdd) -> D.MotionSoA:
    """The solution's motion with the samples first (tuples over joints of (T, m)), as the
    sample-major kernels (:func:`pkmjax.dynamics.unified.inverse_dynamics_soa`) take it."""
    t = lambda v: tuple(c.T for c in v)
    return D.MotionSoA(t(sol.q), t(sol.qd), t(sol.qdd),
                       *(S.from_last(v) for v in (x, xd, xdd)))


def joint_trajectory(v):
    """Leg-major joint values (over joints of (m, T)) -> (T, m, n)."""
    return jnp.stack([c.T for c in v], -1)


def trajectory_stages_legwise(robot, x, xd, xdd, q_t, fail_tol, section) -> LegwiseStages:
    """:func:`trajectory_solution_legwise` then :func:`trajectory_dynamics_legwise`."""
    sol = trajectory_solution_legwise(robot, x, xd, xdd, q_t, fail_tol)
    cond, sigma, power, drive_power, tau_max, crossed = trajectory_dynamics_legwise(
        robot, x, xd, xdd, sol, section)
    return LegwiseStages(joint_trajectory(sol.q), joint_trajectory(sol.qd), sol.first_failure,
                         cond, sigma, power, drive_power, tau_max, crossed)
