"""Fitness with masked hierarchical constraints (paper Sec. 3.1-3.4, SCENARIO "Fitness ladder").

Every design runs every stage (no early abort, so a whole swarm is one batched call); masks
pick the fitness of the first violated stage.  Each stage maps its degree of violation rho
into its own range with f_norm(rho) = 2/pi atan(rho / rho_scale) (eq. 23):

  stage                                  range          rho (scale)
  1  legs too short                      1e11 - 1e12    (|r_base - r_plf| - l_max)/l_max (1)
  2  coupling point out of reach         1e10 - 1e11    missing length / l_max (1)
  3  IK fails at a corner                1e9  - 1e10    mean |Phi| over corners (0.9e6/35)
  4  joint range violated at corners     1e8  - 1e9     worst relative excess (0.3)
  5  IK fails along the trajectory       1e7  - 1e8     linear in 1 - k_err/n_t
  6  joint range along the trajectory    5e6  - 1e7     worst relative excess (0.3)
  7  active joint too fast               3e6  - 5e6     max(qd/qd_max) - 1 (1)
  8  configuration flip                  1e6  - 3e6     linear in 1 - k_flip/n_t
  9  condition number > 1e3              1e5  - 1e6     ln(max cond) (20)
  10 material stress above yield         1e4  - 1e5     k_stress - 1 (1)
  -  objective: energy (eq. 26)          0    - 1e3     E_grid / 100 J (1)

No NaN or inf reaches the optimiser: every rho is sanitised before it is normalised.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import dynamics as D
from . import kinematics as K
from . import mass, paper
from . import soa as S
from .ik import IKSettings, pose_ik, trajectory_ik_soa
from .scenario import Scenario, get_scenario
from .trajectory import Trajectory, cube_corners, multipoint_trajectory

STAGES = ("leg_length", "coupling_reach", "ik_corners", "range_corners", "ik_trajectory",
          "range_trajectory", "joint_velocity", "config_flip", "condition", "stress")
# (lo, hi) of every stage; the objective lives in [0, 1e3)
STAGE_RANGES = ((1e11, 1e12), (1e10, 1e11), (1e9, 1e10), (1e8, 1e9), (1e7, 1e8), (5e6, 1e7),
                (3e6, 5e6), (1e6, 3e6), (1e5, 1e6), (1e4, 1e5))
VALID_BELOW = 1e3


def f_norm(rho, scale=1.0):
    """Eq. (23): 2/pi atan(rho / scale), saturating in [0, 1) for rho >= 0; NaN -> 1-."""
    r = jnp.where(jnp.isfinite(rho), rho, 1e300) / scale
    return 2.0 / jnp.pi * jnp.arctan(jnp.clip(r, 0.0, 1e300))


class Task(NamedTuple):
    """The synthesis task: corner poses (K, 6) and the sampled trajectory through them."""
    corners: jax.Array
    x: jax.Array
    xd: jax.Array
    xdd: jax.Array
    dt: float
    corner_index: jax.Array

    @property
    def n_samples(self):
        return self.x.shape[0]


def make_task(max_angle_deg=0.0, scenario: Scenario | str = "paper", ts=None, corners=None) -> Task:
    """Task of a scenario at a nominal tilt angle (or from user-given corners (K, 6))."""
    sc = get_scenario(scenario)
    ts = sc.ts if ts is None else ts
    if corners is None:
        corners = cube_corners(max_angle_deg, sc.cube_start, sc.cube_edge)
    tr: Trajectory = multipoint_trajectory(corners, sc.vmax, sc.amax, sc.jmax, ts)
    return Task(jnp.asarray(corners), jnp.asarray(tr.x), jnp.asarray(tr.xd), jnp.asarray(tr.xdd),
                float(ts), jnp.asarray(tr.corner_index))


class FitnessSettings(NamedTuple):
    corner_ik: IKSettings = IKSettings(max_iter=40, tol_trans=1e-9, tol_rot=1e-9)
    corner_restarts_first: int = 6  # random starts at the first corner solved (the last one)
    corner_restarts: int = 1  # random starts at the following corners (besides the warm start)
    corner_tol_trans: float = 1e-4
    corner_tol_rot: float = 1e-3
    traj_ik: IKSettings = IKSettings(max_iter=12, tol_trans=1e-9, tol_rot=1e-9)
    traj_fail_tol: float = 1e-3
    flip_rel: float = 0.5
    flip_ignore: float = 0.1
    cond_limit: float = 1e3
    seed: int = 0


class Diagnostics(NamedTuple):
    """Per-design diagnostics returned alongside the fitness (all finite)."""
    fitness: jax.Array
    stage: jax.Array  # 1..10 = first violated stage, 0 = valid
    energy: jax.Array  # E_grid, J (DC link)
    energy_drives: jax.Array  # without the DC-link assumption
    max_cond: jax.Array
    stress_ratio: jax.Array
    mass: jax.Array
    first_failure: jax.Array  # first failing trajectory sample (n_t if none)
    max_tilt: jax.Array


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


def range_excess(robot, q, sc: Scenario):
    """Worst relative joint-range excess of q (N, m, n) over samples N; <= 0 when fine."""
    pris = jnp.asarray(robot.prismatic, dtype=q.dtype)
    act = jnp.asarray(robot.actuated_mask, dtype=q.dtype)
    rng_rev = periodic_range(q, axis=0)
    lim_rev = act * sc.range_revolute_active + (1 - act) * sc.range_revolute_passive
    ex_rev = (rng_rev - lim_rev) / lim_rev
    span = jnp.maximum(robot.q_max - robot.q_min, 1e-12)
    ex_pris = jnp.maximum(jnp.max(q, 0) - robot.q_max, robot.q_min - jnp.min(q, 0)) / span
    ex = jnp.where(pris > 0, ex_pris, ex_rev)
    return jnp.max(jnp.where(jnp.isfinite(ex), ex, 1e6))


def _ladder(flags, values, objective):
    """Fitness of the first violated stage (flags in order), else the objective."""
    out = objective
    for f, v in reversed(list(zip(flags, values))):
        out = jnp.where(f, v, out)
    stage = jnp.int32(0)
    for i, f in reversed(list(enumerate(flags))):
        stage = jnp.where(f, i + 1, stage)
    return out, stage


def _stage_value(i, frac):
    lo, hi = STAGE_RANGES[i]
    return lo + (hi - lo) * frac


def corner_ik(robot, corners, key, st: FitnessSettings):
    """IK at the corners, from the last corner backwards, each warm-started from the previous
    solution with random restarts (reference procedure).  Returns (q (K, m, n), phi (K, m, 6))."""
    K_ = corners.shape[0]
    keys = jax.random.split(key, K_)
    first = pose_ik(robot, corners[-1], None, key=keys[-1],
                    n_restarts=st.corner_restarts_first, settings=st.corner_ik)

    def step(q_prev, inp):
        x, k = inp
        r = pose_ik(robot, x, q_prev, key=k, n_restarts=st.corner_restarts, settings=st.corner_ik)
        return r.q, (r.q, r.phi)

    _, (qs, phis) = jax.lax.scan(step, first.q, (corners[:-1][::-1], keys[:-1][::-1]))
    q = jnp.concatenate([qs[::-1], first.q[None]], 0)
    phi = jnp.concatenate([phis[::-1], first.phi[None]], 0)
    return q, phi


def evaluate_robot(robot, task: Task, sc: Scenario, st: FitnessSettings, key, r_base, r_plf):
    """All stages for one design (vmap for a swarm).  Returns :class:`Diagnostics`."""
    dtype = robot.dh_a.dtype
    mm = sc.mass_model
    l_max = jnp.maximum(jnp.min(leg_reach_max(robot)), 1e-12)
    # 1: legs too short to bridge base and platform radii
    rho1 = (jnp.abs(r_base - r_plf) - l_max) / l_max
    v1 = rho1 > 0
    # 2: coupling points out of reach at a corner
    lp, pp = K.leg_params(robot), K.platform_params(robot)
    plat = K.platform_pose_soa(pp, S.from_last(task.corners))
    dist = S.vnorm(S.vsub(plat.rB, lp.base_pos))  # (K, m)
    missing = jnp.max(dist - leg_reach_max(robot)[None, :])
    rho2 = missing / l_max
    v2 = rho2 > 0
    # 3: IK at the corners
    kc, _ = jax.random.split(key)
    qc, phic = corner_ik(robot, task.corners, kc, st)
    et = jnp.max(jnp.abs(phic[..., :3]), -1)
    er = jnp.max(jnp.abs(phic[..., 3:]), -1)
    v3 = jnp.any((et > st.corner_tol_trans) | (er > st.corner_tol_rot))
    rho3 = jnp.mean(jnp.abs(phic))
    # 4: joint range at the corners
    rho4 = range_excess(robot, qc, sc)
    v4 = rho4 > 0
    # 5: IK along the trajectory, started from the first corner's solution
    sol = trajectory_ik_soa(robot, task.x, task.xd, task.xdd, S.from_last(qc[0]), task.dt,
                            st.traj_ik, st.traj_fail_tol)
    tr_q, tr_qd = S.to_last(sol.q), S.to_last(sol.qd)
    tr = sol
    n_t = task.x.shape[0]
    v5 = tr.first_failure < n_t
    frac5 = 1.0 - tr.first_failure.astype(dtype) / n_t
    # 6: joint range along the trajectory
    rho6 = range_excess(robot, tr_q, sc)
    v6 = rho6 > 0
    # 7: active joint velocity
    act = jnp.asarray(robot.actuated_mask, dtype=dtype)
    qd_ratio = jnp.max(act * jnp.abs(tr_qd) / robot.qd_max)
    rho7 = qd_ratio - 1.0
    v7 = rho7 > 0
    # 8: configuration flip: finite-difference qd against J~^-1 xd (interior samples)
    qd_fd = (tr_q[2:] - tr_q[:-2]) / (2 * task.dt)
    qd_j = tr_qd[1:-1]
    scale = jnp.max(jnp.abs(tr_qd), axis=0)
    considered = jnp.abs(qd_j) >= st.flip_ignore * scale
    rel = jnp.abs(qd_fd - qd_j) / jnp.maximum(jnp.abs(qd_j), 1e-12)
    flip_t = jnp.any(considered & (rel > st.flip_rel), axis=(-2, -1))
    k_flip = jnp.where(jnp.any(flip_t), jnp.argmax(flip_t) + 1, n_t)
    v8 = k_flip < n_t
    frac8 = 1.0 - k_flip.astype(dtype) / n_t
    # 9, 10 and the objective: dynamics, condition number, stress, energy
    li = D.leg_inertia(robot)
    xs, xds, xdds = (S.from_last(v) for v in (task.x, task.xd, task.xdd))
    dyn, _ = D.inverse_dynamics_soa(robot, lp, pp, li, sol.q, sol.qd, sol.qdd, xs, xds, xdds,
                                    ev=sol.ev, fac=sol.factors, with_cond=True)
    max_cond = jnp.max(dyn.cond_J)
    v9 = max_cond > st.cond_limit
    A0, W = mass.tube_section(mm)
    jf = jnp.stack([S.to_last(f) for f in dyn.joint_force], -2)  # (T, m, n, 3)
    jm = jnp.stack([S.to_last(f) for f in dyn.joint_moment], -2)
    sigma = jnp.max(D.link_stress(jf, jm, A0, W), axis=0)  # (m, n)
    has_tube = (mass.tube_lengths(robot) > 0).astype(dtype)
    k_stress = jnp.max(has_tube * sigma) / mm.yield_strength
    v10 = k_stress > 1.0
    energy = D.grid_energy(dyn.power, task.dt)
    energy_drives = D.drive_energy(dyn.drive_power, task.dt)
    clean = lambda v, big=1e30: jnp.where(jnp.isfinite(v), v, big)
    energy, energy_drives, max_cond, k_stress = (clean(v) for v in
                                                 (energy, energy_drives, max_cond, k_stress))
    objective = VALID_BELOW * f_norm(energy, sc.energy_scale)
    values = [
        _stage_value(0, f_norm(rho1)), _stage_value(1, f_norm(rho2)),
        _stage_value(2, f_norm(rho3, 0.9e6 / 35)), _stage_value(3, f_norm(rho4, 0.3)),
        _stage_value(4, frac5), _stage_value(5, f_norm(rho6, 0.3)),
        _stage_value(6, f_norm(rho7)), _stage_value(7, frac8),
        _stage_value(8, f_norm(jnp.log(max_cond), 20.0)), _stage_value(9, f_norm(k_stress - 1.0)),
    ]
    flags = [v1, v2, v3, v4, v5, v6, v7, v8, v9, v10]
    fitness, stage = _ladder(flags, values, objective)
    return Diagnostics(fitness=fitness, stage=stage, energy=energy, energy_drives=energy_drives,
                       max_cond=max_cond, stress_ratio=k_stress, mass=mass.total_moving_mass(robot),
                       first_failure=tr.first_failure, max_tilt=jnp.zeros((), dtype))


def make_fitness(robot_name: str, task: Task, scenario: Scenario | str = "paper",
                 settings: FitnessSettings = FitnessSettings()):
    """Batched fitness of a paper robot: ``f(u (P, n)) -> (fitness (P,), Diagnostics)``.

    The design's random IK restarts are seeded from ``settings.seed`` and the design vector's
    index in the swarm, so a fitness value is a deterministic function of (u, position)."""
    spec = paper.robot_spec(robot_name)
    sc = get_scenario(scenario)

    def one(u, key):
        u = jnp.clip(jnp.where(jnp.isfinite(u), u, 0.5), 0.0, 1.0)
        phys = paper.physical_parameters(spec, u, sc)
        robot = paper.build_robot(spec, phys, sc)
        return evaluate_robot(robot, task, sc, settings, key, phys["r_base"], phys["r_plf"])

    def fitness(pop):
        pop = jnp.asarray(pop)
        keys = jax.random.split(jax.random.PRNGKey(settings.seed), pop.shape[0])
        diag = jax.vmap(one)(pop, keys)
        return diag.fitness, diag

    fitness.spec = spec
    fitness.n_dims = len(spec.variables)
    return fitness
