"""The constraint checks of the ladder: one definition of each degree of violation.

Each function returns a margin or degree of violation rho (> 0 when violated) or the
physical value it is computed from; :mod:`pkmjax.synthesis.ladder` maps them into the stage bands and
:mod:`pkmjax.synthesis.sensitivity` differentiates the same definitions.
"""
from __future__ import annotations

import jax.numpy as jnp

from pkmjax.dynamics import unified as D
from pkmjax.kinematics import closure as K
from pkmjax.kinematics.legs import leg_params
from pkmjax.math import soa as S
from pkmjax.model import mass
from pkmjax.synthesis.types import DynamicStage, KinematicStage, Limits
from pkmjax.task.tasks import Task

__all__ = ["leg_reach_max", "periodic_range", "joint_ranges", "range_excess", "corner_failed",
           "reach_violations", "kinematic_checks", "velocity_excess", "stress_ratio",
           "finite_or_inf", "dynamic_stage"]


def leg_reach_max(robot):
    """Maximal reach of each leg (m,): sum of the link offsets, prismatic joints at full travel."""
    pris = jnp.asarray(robot.prismatic, dtype=robot.dh_a.dtype)
    travel = jnp.maximum(jnp.abs(robot.q_min), jnp.abs(robot.q_max))
    d = jnp.abs(robot.dh_d) + pris * travel
    return jnp.sum(jnp.sqrt(robot.dh_a**2 + d**2), -1)


def periodic_range(q, axis=0):
    """Range of angles on the circle: 2 pi minus the largest gap between sorted values."""
    w = jnp.mod(q, 2 * jnp.pi)
    s = jnp.sort(w, axis=axis)
    gaps = jnp.diff(s, axis=axis)
    wrap = 2 * jnp.pi - (jnp.take(s, -1, axis=axis) - jnp.take(s, 0, axis=axis))
    return 2 * jnp.pi - jnp.maximum(jnp.max(gaps, axis=axis), wrap)


def joint_ranges(robot, q):
    """(m, n) range of every joint over the samples of q (N, m, n): periodic for revolute
    joints, max - min for prismatic ones."""
    pris = jnp.asarray(robot.prismatic, dtype=q.dtype)
    return jnp.where(pris > 0, jnp.max(q, 0) - jnp.min(q, 0), periodic_range(q, axis=0))


def range_excess(robot, q):
    """Worst relative joint-range excess of q (N, m, n) over samples N (stage 6); <= 0 when
    fine.  Revolute joints: periodic range over ``robot.range_max``; prismatic joints: the
    excess over [q_min, q_max] relative to that span."""
    pris = jnp.asarray(robot.prismatic, dtype=q.dtype)
    rng_rev = periodic_range(q, axis=0)
    lim_rev = robot.range_max
    ex_rev = (rng_rev - lim_rev) / lim_rev
    span = jnp.maximum(robot.q_max - robot.q_min, 1e-12)
    ex_pris = jnp.maximum(jnp.max(q, 0) - robot.q_max, robot.q_min - jnp.min(q, 0)) / span
    ex = jnp.where(pris > 0, ex_pris, ex_rev)
    return jnp.max(jnp.where(jnp.isfinite(ex), ex, 1e6))


def corner_failed(phi, lim: Limits):
    et = jnp.max(jnp.abs(phi[..., :3]), -1)
    er = jnp.max(jnp.abs(phi[..., 3:]), -1)
    return jnp.any((et > lim.corner_tol_trans) | (er > lim.corner_tol_rot))


def reach_violations(robot, task: Task, r_base, r_plf):
    """rho of stages 1-2: leg length and coupling reach (> 0 when violated)."""
    l_max = jnp.maximum(jnp.min(leg_reach_max(robot)), 1e-12)
    rho1 = (jnp.abs(r_base - r_plf) - l_max) / l_max
    lp, pp = leg_params(robot), K.platform_params(robot)
    plat = K.platform_pose_soa(pp, S.from_last(task.corners))
    dist = S.vnorm(S.vsub(plat.rB, lp.base_pos))  # (K, m)
    rho2 = jnp.max(dist - leg_reach_max(robot)[None, :]) / l_max
    return rho1, rho2



def kinematic_checks(robot, task: Task, lim: Limits, q, qd, first_failure):
    """Core of :func:`stage_kinematic_checks` on q, qd (T, m, n)."""
    dtype = robot.dh_a.dtype
    n_t = task.x.shape[0]
    frac5 = 1.0 - first_failure.astype(dtype) / n_t
    rho6 = range_excess(robot, q)
    rho7, active_velocity = velocity_excess(robot, qd)
    # configuration flip: finite-difference qd against J~^-1 xd (interior samples)
    qd_fd = (q[2:] - q[:-2]) / (2 * task.dt)
    qd_j = qd[1:-1]
    scale = jnp.max(jnp.abs(qd), axis=0)
    considered = jnp.abs(qd_j) >= lim.flip_ignore * scale
    rel = jnp.abs(qd_fd - qd_j) / jnp.maximum(jnp.abs(qd_j), 1e-12)
    flip_t = jnp.any(considered & (rel > lim.flip_rel), axis=(-2, -1))
    k_flip = jnp.where(jnp.any(flip_t), jnp.argmax(flip_t) + 1, n_t)
    frac8 = 1.0 - k_flip.astype(dtype) / n_t
    flags = (first_failure < n_t, rho6 > 0, rho7 > 0, k_flip < n_t)
    return KinematicStage(joint_ranges(robot, q), active_velocity, frac5, rho6, rho7, frac8,
                          flags)


def velocity_excess(robot, qd, smooth: float | None = None):
    """(rho7, largest |qd|) of the actuated joints over qd (..., m, n): rho7 = max(|qd| /
    qd_max) - 1 with the robot's speed limits ``robot.qd_max`` (stage 7; > 0 when too
    fast).  ``smooth`` > 0 replaces |qd| by sqrt(qd^2 + smooth), whose gradient stays finite
    at qd = 0 (:mod:`pkmjax.synthesis.sensitivity`)."""
    dtype = qd.dtype
    act = jnp.asarray(robot.actuated_mask, dtype=dtype)
    qd_max = robot.qd_max
    speed = jnp.abs(qd) if smooth is None else jnp.sqrt(qd**2 + smooth)
    return jnp.max(act * speed / qd_max) - 1.0, jnp.max(act * speed)


def stress_ratio(robot, sigma, yield_strength):
    """Largest link stress over the yield strength (stage 10, eq. 30) from the largest
    stress of every link sigma (m, n) (eq. 29); links without a tube carry none."""
    has_tube = (mass.tube_lengths(robot) > 0).astype(sigma.dtype)
    return jnp.max(has_tube * sigma) / yield_strength



def finite_or_inf(v):
    """Non-finite values -> +inf, before a max reduction: XLA's max reductions on the CPU
    may drop a NaN (whether one does depends on the array layout), so a NaN stress would
    vanish from one evaluation path and not from another."""
    return jnp.where(jnp.isfinite(v), v, jnp.inf)


def dynamic_stage(robot, task: Task, yield_strength, cond, sigma, power, drive_power,
                  tau_max, crossed):
    """:class:`DynamicStage` from the condition numbers cond (T,), the largest link stresses
    sigma (m, n) (Pa) against the links' ``yield_strength`` (Pa, of the design space's mass
    model), the DC-link power (T,), the drives' powers (T, m), the largest |actuator
    force| tau_max () and whether the path crosses a singularity between samples
    (``crossed`` (), :func:`pkmjax.math.singular.crosses_singularity`); all finite."""
    clean = lambda v: jnp.where(jnp.isfinite(v), v, 1e30)
    return DynamicStage(clean(jnp.max(cond)), jnp.asarray(crossed),
                        clean(stress_ratio(robot, sigma, yield_strength)),
                        clean(D.grid_energy(power, task.dt)),
                        clean(D.drive_energy(drive_power, task.dt)),
                        clean(tau_max), clean(jnp.max(finite_or_inf(jnp.abs(drive_power)))))
