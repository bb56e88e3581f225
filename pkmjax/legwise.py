"""Leg-major evaluation of the vectorised trajectory stages (the fitness's hot path).

The SoA kernels take any batch shape that ends in the leg axis m, so along a trajectory
their arrays are (T, m): XLA lays them out with the 6 legs as the minor dimension.  On the
CPU, where pkmjax compiles without XLA's fusion pass (:mod:`pkmjax.compile`) and every
elementwise operation is its own loop over memory, such a loop costs about 1.7x one over a
long minor axis (BENCHMARKS.md, session 8).  Here everything that concerns one leg runs
under ``vmap`` over the legs on one-leg views of the robot (m = 1), so its arrays are
(m, T, 1), samples minor; only the coupling of the legs (tau_x, J^-1, actuator forces, the
condition number) runs per sample.  The kernels are the same as in
:func:`pkmjax.ik.trajectory_solution_soa` and :func:`pkmjax.dynamics.inverse_dynamics_soa`,
so the results equal theirs (the fitness tests compare the two paths).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import dynamics as D
from . import kinematics as K
from . import linalg
from . import soa as S


class LegwiseStages(NamedTuple):
    """Results of :func:`trajectory_stages_legwise` for one design."""
    q: jax.Array  # (T, m, n) joint trajectory, non-finite values -> 0
    qd: jax.Array  # (T, m, n)
    first_failure: jax.Array  # () first sample whose residual exceeds fail_tol (T if none)
    cond: jax.Array  # (T,) condition number of J^-1
    sigma: jax.Array  # (m, n) largest link stress along the trajectory (eq. 29)
    power: jax.Array  # (T,) DC-link power (eq. 19)
    drive_power: jax.Array  # (T, m)


def _one_leg(tree):
    """A leg's slice under vmap (scalars) as a one-leg batch (1,)."""
    return jax.tree.map(lambda v: v[None], tree)


def _samples(tree):
    """A leg's per-sample slice (T,) as a one-leg batch (T, 1)."""
    return jax.tree.map(lambda v: v[:, None], tree)


def _legs_last(tree):
    """Outputs of the vmap over legs (m, T, 1) -> (T, m)."""
    return jax.tree.map(lambda v: v[..., 0].T, tree)


def trajectory_stages_legwise(robot, x, xd, xdd, q_t, fail_tol, section) -> LegwiseStages:
    """Solution pass of the trajectory IK (as :func:`pkmjax.ik.trajectory_solution_soa`:
    constraints at the scan's solutions, failure flags, exact qd and qdd), inverse dynamics,
    cut wrenches and link stress (as :func:`pkmjax.fitness.stage_dynamics`), leg-major.

    x, xd, xdd (T, 6); q_t SoA tuple over joints of (T, m) (the scan's joint trajectory);
    section: (A0, W) of the link tubes (:func:`pkmjax.mass.tube_section`)."""
    dtype = robot.dh_a.dtype
    lp, pp, li = K.leg_params(robot), K.platform_params(robot), D.leg_inertia(robot)
    e_act = D.actuated_mask_soa(robot, dtype)
    g0 = D.gravity_base(robot)
    xs = tuple(S.from_last(v) for v in (x, xd, xdd))  # 6-tuples of (T,)
    legs = (lp, pp.plf_pos, pp.plf_rot, li, e_act)  # every leaf (m,)
    T = x.shape[0]

    def solve_leg(leg, q_leg):
        lp1, plf_pos, plf_rot, li1, e1 = _one_leg(leg)
        pp1 = pp._replace(plf_pos=plf_pos, plf_rot=plf_rot)
        q = _samples(q_leg)
        plat = K.platform_pose_soa(pp1, xs[0])
        ev = K.evaluate_constraints_soa(lp1, pp1, q, xs[0], plat)
        fac = linalg.lu_factor(ev.phi_q)
        qd = K.joint_velocities_soa(fac, ev.phi_x, xs[1])
        h = K.constraint_second_derivative_soa(lp1, pp1, q, qd, xs[0], xs[1], ev)
        qdd = K.joint_accelerations_soa(fac, ev.phi_x, xs[2], h)
        phi_abs = jnp.max(jnp.stack([jnp.abs(p) for p in ev.phi], -1), axis=-1)  # (T, 1)
        finite = jnp.all(jnp.stack([jnp.isfinite(c) for v in (q, qd, qdd) for c in v], -1),
                         axis=-1)
        clean = lambda v: tuple(jnp.where(jnp.isfinite(a), a, 0.0) for a in v)
        q, qd, qdd = clean(q), clean(qd), clean(qdd)
        leg_dyn = D.leg_dynamics_soa(lp1, li1, ev, fac, qd, qdd, g0, e1)
        return q, qd, phi_abs, finite, ev, leg_dyn

    q, qd, phi_abs, finite, ev, leg_dyn = jax.vmap(solve_leg)(legs, tuple(c.T for c in q_t))
    # per sample over the legs (eq. 12-13)
    tau_P = D.platform_generalised_force_soa(robot, xs[0], xs[1], xs[2], robot.gravity)
    tau_a, _, Jinv = D.actuator_forces_soa(_legs_last(leg_dyn.legs_x), _legs_last(leg_dyn.jrow),
                                           tau_P)
    tau_a = jnp.stack(tau_a, axis=0)[..., None]  # (m, T, 1)

    def wrench_leg(ev_leg, leg_leg, tau_a_leg):
        _, _, jf, jm = D.cut_wrenches_soa(ev_leg, leg_leg, tau_a_leg)
        A0, W = section
        # eq. (29) at the proximal end of every link, largest along the trajectory
        # (non-finite stresses count as infinite, as in pkmjax.fitness.stage_dynamics)
        stress = lambda f, mo: D.link_stress(jnp.stack(f, -1), jnp.stack(mo, -1), A0, W)
        return jnp.stack([jnp.max(jnp.where(jnp.isfinite(s), s, jnp.inf))
                          for s in map(stress, jf, jm)])

    sigma = jax.vmap(wrench_leg)(ev, leg_dyn, tau_a)  # (m, n)
    qd_a = sum(e[:, None, None] * v for e, v in zip(e_act, qd))  # (m, T, 1)
    drive_power = (tau_a * qd_a)[..., 0].T  # (T, m)
    phi_max = jnp.max(phi_abs[..., 0], axis=0)
    phi_max = jnp.where(jnp.isfinite(phi_max), phi_max, 1e6)
    ok = (phi_max <= fail_tol) & jnp.all(finite[..., 0], axis=0)
    first_fail = jnp.where(jnp.all(ok), T, jnp.argmin(ok))
    to_tmn = lambda v: jnp.stack([c[..., 0].T for c in v], -1)  # (m, T, 1) over joints -> (T, m, n)
    return LegwiseStages(to_tmn(q), to_tmn(qd), first_fail, D.condition_number_soa(Jinv),
                         sigma, jnp.sum(drive_power, axis=-1), drive_power)
