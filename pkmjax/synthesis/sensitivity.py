"""Design sensitivities: exact gradients of a design's energy and constraint margins.

The joint trajectory q(t; p) of a design is defined implicitly by the full kinematic
constraints Phi(q, x; p) = 0 (eq. 2-4) at every sample.  Differentiating the Newton / LM
iterations that find it would be wrong (they stop at a tolerance) and expensive; instead
:func:`solved_joints` carries the implicit function theorem

    dq = -Phi_q^-1 (Phi_p dp + Phi_x dx)                               (IFT on eq. 4)

as a custom JVP rule (reverse mode transposes it), with Phi_q factorised per leg and sample
as everywhere else (the blocks are 6 x n per leg).  Everything downstream of q (qd from
eq. 5, qdd from eq. 7, the unified inverse dynamics, energy, stress, condition number) is
plain differentiable jnp code.

:func:`design_metrics` evaluates, for a paper robot at a normalised design u, the objective
E_grid and the margins of the constraints a valid design must keep (negative = satisfied):

  range_excess      worst relative joint-range excess along the trajectory (stage 6)
  velocity_excess   max |qd_a| / qd_max - 1 of the active joints (stage 7)
  log_cond_excess   ln(max cond J^-1) - ln(cond_limit) (stage 9)
  stress_excess     max sigma / sigma_yield - 1 (stage 10)

It needs a joint trajectory on the design's branch (e.g. from the fitness evaluation,
:func:`pkmjax.synthesis.fitness.make_design_evaluator`); it polishes it with a few Newton steps at u,
so a guess from a nearby design also works (``residual`` reports how well it converged).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pkmjax.dynamics import unified as D
from pkmjax.kinematics import closure as K
from pkmjax.kinematics.legs import LegParams, leg_params
from pkmjax.math import linalg, singular
from pkmjax.math import soa as S
from pkmjax.model import mass
from pkmjax.synthesis.checks import range_excess, stress_ratio, velocity_excess
from pkmjax.synthesis.design import DesignSpace

__all__ = ["solved_joints", "newton_polish", "condition_number_smooth", "DesignMetrics",
           "DesignMotion", "design_motion", "motion_metrics", "design_metrics", "margins"]


@jax.custom_jvp
def solved_joints(lp: LegParams, pp: K.PlatformParams, x, q):
    """Identity on q (a root of Phi(., x) for the parameters lp, pp), whose derivative is the
    implicit function theorem's: q is treated as a function of (lp, pp, x), not as an input.

    q: tuple over joints of (..., m); x: 6-tuple of (...)."""
    return q


@solved_joints.defjvp
def _solved_joints_jvp(primals, tangents):
    lp, pp, x, q = primals
    dlp, dpp, dx, _ = tangents  # the tangent of q is ignored on purpose: q is the root
    ev = K.evaluate_constraints_soa(lp, pp, q, x)
    fac = linalg.lu_factor(ev.phi_q)
    _, dphi = jax.jvp(lambda a, b, c: K.constraint_residual_soa(a, b, q, c),
                      (lp, pp, x), (dlp, dpp, dx))
    dq = linalg.lu_solve(fac, tuple(-d for d in dphi))
    return q, dq


def newton_polish(lp, pp, q, x, steps: int = 3):
    """``steps`` plain Newton steps q <- q - Phi_q^-1 Phi (no damping: q must already be in
    the quadratic basin, e.g. a trajectory IK solution at a nearby design).  Non-finite
    steps are dropped.  Returns (q, max |Phi| after the last step per sample (...))."""
    for _ in range(steps):
        ev = K.evaluate_constraints_soa(lp, pp, q, x)
        dq = linalg.lu_solve(linalg.lu_factor(ev.phi_q), tuple(-p for p in ev.phi))
        q = tuple(a + jnp.where(jnp.isfinite(d), d, 0.0) for a, d in zip(q, dq))
    phi = K.constraint_residual_soa(lp, pp, q, x)
    res = jnp.max(jnp.stack([jnp.abs(p) for p in phi], -1), axis=(-2, -1))
    return q, jnp.where(jnp.isfinite(res), res, 1e6)


def condition_number_smooth(A, tiny=None):
    """cond_2 of (..., k, k) matrices with a gradient that stays finite when singular values
    repeat (symmetric robots at symmetric poses have pairs of them): the extreme squared
    singular values as Rayleigh quotients at the singular vectors of a stopped-gradient
    one-sided Jacobi SVD, without LAPACK (:func:`pkmjax.math.singular.condition_number_smooth_soa`)."""
    return singular.condition_number_smooth_soa(S.mat_from_last(A), tiny)


class DesignMetrics(NamedTuple):
    """Differentiable quantities of one design (scalars); margins <= 0 are satisfied."""
    energy: jax.Array  # E_grid, J (eq. 19-21)
    range_excess: jax.Array
    velocity_excess: jax.Array
    log_cond_excess: jax.Array
    stress_excess: jax.Array
    max_cond: jax.Array
    stress_ratio: jax.Array
    residual: jax.Array  # max |Phi| over the trajectory after polishing (not differentiated)


def margins(m: DesignMetrics) -> jax.Array:
    """(4,) constraint margins of :class:`DesignMetrics` (negative = satisfied)."""
    return jnp.stack([m.range_excess, m.velocity_excess, m.log_cond_excess, m.stress_excess])


class DesignMotion(NamedTuple):
    """The robot of a design and its joint motion along the task, SoA (tuples over joints of
    (T, m) arrays): the interface between the two halves of :func:`design_metrics`."""
    robot: object
    q: tuple
    qd: tuple
    qdd: tuple
    residual: jax.Array  # max |Phi| after polishing (not differentiated)


def design_motion(space: DesignSpace, u, task, q_guess,
                  newton_steps: int = 3) -> DesignMotion:
    """Robot of design u (n,) of ``space`` and its joint motion: q by polishing
    ``q_guess`` (T, m, n) and the implicit function theorem (:func:`solved_joints`), qd
    (eq. 5), qdd (eq. 7, exact)."""
    robot = space.to_robot(u)
    lp, pp = leg_params(robot), K.platform_params(robot)
    xs, xds, xdds = (S.from_last(v) for v in (task.x, task.xd, task.xdd))
    stop = jax.lax.stop_gradient
    q0, residual = newton_polish(stop(lp), stop(pp), S.from_last(stop(q_guess)), stop(xs),
                                 newton_steps)
    q = solved_joints(lp, pp, xs, q0)
    ev = K.evaluate_constraints_soa(lp, pp, q, xs)
    fac = linalg.lu_factor(ev.phi_q)
    qd = K.joint_velocities_soa(fac, ev.phi_x, xds)
    h = K.constraint_second_derivative_soa(lp, pp, q, qd, xs, xds, ev)
    qdd = K.joint_accelerations_soa(fac, ev.phi_x, xdds, h)
    return DesignMotion(robot, q, qd, qdd, jnp.max(residual))


def motion_metrics(motion: DesignMotion, task, limits, mm: mass.MassModel):
    """:class:`DesignMetrics` of a design's motion: unified inverse dynamics (eq. 9-18),
    E_grid (eq. 19-21), stress (eq. 29-30) in the tubes of the mass model ``mm`` against its
    yield strength, condition number, joint ranges and velocities (the robot's limits)."""
    robot, q, qd, qdd = motion.robot, motion.q, motion.qd, motion.qdd
    dyn, Jinv = D.inverse_dynamics_soa(D.dynamics_model(robot),
                                       D.MotionSoA.on_path(q, qd, qdd, task))
    energy = D.grid_energy(dyn.power, task.dt)
    q_l, qd_l = S.to_last(q), S.to_last(qd)
    rho6 = range_excess(robot, q_l)
    # |qd| smoothed at 0 so that passive joints at rest do not produce a 0/0 subgradient
    rho7, _ = velocity_excess(robot, qd_l, smooth=1e-30)
    max_cond = jnp.max(condition_number_smooth(S.mat_to_last(Jinv)))
    A0, W = mass.tube_section(mm)
    jf = jnp.stack([S.to_last(f) for f in dyn.joint_force], -2)
    jm = jnp.stack([S.to_last(f) for f in dyn.joint_moment], -2)
    sigma = jnp.max(D.link_stress(jf, jm, A0, W), axis=0)
    ratio = stress_ratio(robot, sigma, mm.yield_strength)
    return DesignMetrics(energy, rho6, rho7, jnp.log(max_cond) - jnp.log(limits.cond_limit),
                         ratio - 1.0, max_cond, ratio, motion.residual)


def design_metrics(space: DesignSpace, u, task, q_guess, limits, newton_steps: int = 3):
    """Energy and constraint margins of design u (n,) of ``space`` (as :func:`design_motion`).

    task: :class:`pkmjax.synthesis.fitness.Task` (x, xd, xdd (T, 6), dt); q_guess (T, m, n): a joint
    trajectory on the design's branch; limits: :class:`pkmjax.synthesis.fitness.Limits`.
    Returns (:class:`DesignMetrics`, q (T, m, n) polished).  Differentiable in u (and in the
    task's poses) with gradients through the IK by implicit differentiation."""
    motion = design_motion(space, u, task, q_guess, newton_steps)
    return motion_metrics(motion, task, limits, space.mass_model), S.to_last(motion.q)
