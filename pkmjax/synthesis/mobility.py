"""Dimensional synthesis of lower-mobility robots (2T1R, 3T0R, 3T1R): a design space of a
few physical parameters, the hierarchical fitness of the class, and the paper's optimiser.

The fitness of one design (vmapped over the swarm: one batched call per generation):

1. the start pose's IK with random restarts (stage 3: mean |Phi| of the failed legs);
2. the class's trajectory IK (:func:`pkmjax.kinematics.mobility_ik.trajectory_ik`) and the
   mobility check at every sample it solved (:func:`pkmjax.kinematics.mobility.mobility_check`:
   assembled, the held coordinates blocked, no parasitic velocity; stage
   :data:`~pkmjax.synthesis.ladder.MOBILITY_STAGE`, "mobility", checked first), then the
   trajectory IK's own stage 5;
4. joint ranges (stage 6) and the active joints' speed (stage 7) along the trajectory;
5. the condition number of J^-1 (stage 9, limit 1e3), then the user's limits on physical
   values (``ClassSettings.limits``, the paper's stages 11-19);
6. valid designs: the grid energy of the actuator forces
   (:func:`pkmjax.dynamics.mobility.inverse_dynamics`, eq. 19-21) normalised as the paper's
   objective (eq. 23, 26).

The bands are the paper's (:func:`~pkmjax.synthesis.ladder.class_ladder_rows`).  Every design
is evaluated through every stage (masked, no early exit); the restarts of a design are seeded
from its vector u (:func:`~pkmjax.synthesis.fitness.design_key`), so the fitness is a pure
function of u.  The example spaces: :func:`delta_space` (3T0R pick-and-place),
:func:`schoenflies_space` (3T1R pick-and-place with a turn), :func:`rpur_space` (3T2R:
the paper's cube with tilted tool axes, the rotation about the tool axis free) and
:func:`planar_rpr_space` (2T1R).
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pkmjax.backend import precision
from pkmjax.dynamics import mobility as DM
from pkmjax.dynamics.unified import grid_energy
from pkmjax.kinematics import mobility as MB
from pkmjax.kinematics import mobility_ik as MIK
from pkmjax.kinematics.ik import IKSettings
from pkmjax.model import lower_mobility as LM
from pkmjax.model import mass
from pkmjax.synthesis.checks import range_excess
from pkmjax.synthesis.fitness import design_key
from pkmjax.synthesis.ladder import (
    MOBILITY_STAGE,
    STAGES,
    band_value,
    class_ladder_rows,
    first_violated,
)
from pkmjax.synthesis.objectives import OBJECTIVES, VALID_BELOW, f_norm, limit_band
from pkmjax.task.scenario import get_scenario
from pkmjax.task.tasks import Task

__all__ = ["ClassSpace", "ClassSettings", "ClassDiagnostics", "CLASS_LIMITS", "limit_rows",
           "class_fitness",
           "delta_space", "planar_rpr_space", "schoenflies_space", "rpur_space"]


class ClassSpace(NamedTuple):
    """A lower-mobility design space.

    Attributes:
      name: what it is called in reports.
      cls: the mobility class (name, :data:`pkmjax.kinematics.mobility.CLASSES`).
      names: the design parameters' names (with units).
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

    @property
    def n_dims(self) -> int:
        return len(self.names)

    def physical(self, u):
        """u (..., d) in [0, 1] -> physical parameters (..., d)."""
        lo, hi = (jnp.asarray(v, jnp.asarray(u).dtype) for v in (self.lower, self.upper))
        return lo + jnp.asarray(u) * (hi - lo)


class ClassSettings(NamedTuple):
    """Settings of :func:`class_fitness`.

    Attributes:
      n_restarts: random starts of the start pose's IK per leg.
      start_ik, trajectory_ik: the pose and trajectory IK's settings.
      fail_tol: largest |Phi| of a solved sample (m, rad; the reference's 1e-3).
      cond_limit: largest condition number of J^-1 (stage 9).
      energy_scale: J, the objective's f_norm scale.
      seed: the restarts' seed (with each design's hash).
      limits: ((name, largest value), ...) on the physical values of :data:`CLASS_LIMITS`
        (e.g. ``(("actuator_force", 50.0),)``): the paper's limit stages, after stage 9.
    """
    n_restarts: int = 8
    start_ik: IKSettings = IKSettings(max_iter=50, tol_trans=1e-10, tol_rot=1e-10)
    trajectory_ik: IKSettings = IKSettings(max_iter=30, tol_trans=1e-10, tol_rot=1e-10)
    fail_tol: float = 1e-3
    cond_limit: float = 1e3
    energy_scale: float = 100.0
    seed: int = 0
    limits: tuple = ()


CLASS_LIMITS = ("energy", "mass", "actuator_force", "condition")
"""The physical values a lower-mobility synthesis can limit (names of
:data:`pkmjax.synthesis.objectives.OBJECTIVES`, their units there)."""


def limit_rows(values: dict, limits: tuple):
    """The limit stages of ``limits`` ((name, largest value), ...) on ``values`` (name ->
    physical value): (flags, fitness values, stage numbers), in the catalogue's order with
    its bands (:func:`~pkmjax.synthesis.objectives.limit_band`, stage 11 + catalogue index),
    the violation value / limit - 1 normalised as the paper's (eq. 23, scale 1)."""
    names = list(OBJECTIVES)
    flags, out, ids = [], [], []
    for name, limit in sorted(limits, key=lambda nl: names.index(nl[0])):
        i = names.index(name)
        lo, hi = limit_band(i)
        rho = values[name] / limit - 1.0
        flags.append(rho > 0)
        out.append(band_value(lo, hi, 1.0, jnp.where(jnp.isfinite(rho), rho, 1e6)))
        ids.append(len(STAGES) + 1 + i)
    return flags, out, ids


def _check_limits(limits) -> tuple:
    try:
        pairs = tuple((str(n), float(v)) for n, v in limits)
    except (TypeError, ValueError):
        raise ValueError(f"limits must be (name, largest value) pairs, got {limits!r}") from None
    for name, value in pairs:
        if name not in CLASS_LIMITS:
            raise ValueError(f"limit {name!r}: a lower-mobility synthesis limits "
                             f"{', '.join(CLASS_LIMITS)}")
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"limit {name!r} must be a positive number, got {value}")
    if len({n for n, _ in pairs}) != len(pairs):
        raise ValueError(f"limits name a value twice: {[n for n, _ in pairs]}")
    return pairs


class ClassDiagnostics(NamedTuple):
    """Per design: fitness, stage (0 valid, else the first violated stage's number,
    :data:`~pkmjax.synthesis.ladder.STAGE_NAMES`), energy (J), max_cond, mass (kg, moving),
    actuator_force (largest |tau_a|, N or N m), first_failure (sample index, T if none),
    mobility_ok (share of the solved samples passing the mobility check), active_velocity
    (largest |qd_a| / qd_max)."""
    fitness: jax.Array
    stage: jax.Array
    energy: jax.Array
    max_cond: jax.Array
    mass: jax.Array
    actuator_force: jax.Array
    first_failure: jax.Array
    mobility_ok: jax.Array
    active_velocity: jax.Array


def _evaluate_one(space: ClassSpace, task: Task, settings: ClassSettings, u) -> ClassDiagnostics:
    cls = MB.mobility_class(space.cls)
    robot = space.build(space.physical(u))
    T = task.x.shape[0]
    start = MIK.pose_ik(robot, task.x[0], None, cls, key=design_key(u, settings.seed),
                        n_restarts=settings.n_restarts, settings=settings.start_ik)
    start_err = jnp.max(jnp.abs(start.phi), -1)  # (m,)
    start_failed = jnp.any(start_err > settings.fail_tol)
    tr = MIK.trajectory_ik(robot, task, start.q, cls, settings.trajectory_ik,
                           settings.fail_tol, x0=start.x)
    traj_failed = tr.first_failure < T
    check = MB.mobility_check(robot, tr.q, tr.x, cls)
    ran = jnp.arange(T) < tr.first_failure  # the samples the IK solved
    lost = ran & ~check.mobile
    n_ran = jnp.maximum(jnp.sum(ran), 1)
    rho6 = range_excess(robot, tr.q)
    act = (jnp.arange(robot.n_legs), jnp.asarray(robot.actuated))
    qd_a = jnp.abs(tr.qd[:, act[0], act[1]]) / robot.qd_max[act]
    rho7 = jnp.max(qd_a) - 1.0
    cond = jnp.max(jnp.where(jnp.isfinite(check.cond), check.cond, 1e300))
    dyn = DM.inverse_dynamics(robot, tr.q, tr.qd, tr.qdd, tr.x, tr.xd, tr.xdd, cls)
    energy = grid_energy(dyn.power, task.dt)
    finite = jnp.isfinite(energy)
    energy = jnp.where(finite, energy, jnp.inf)
    by_stage = {
        3: (start_failed, jnp.mean(jnp.where(start_err > settings.fail_tol, start_err, 0.0))),
        5: (traj_failed, 1.0 - tr.first_failure / T),
        MOBILITY_STAGE: (jnp.any(lost), jnp.sum(lost) / (n_ran + 1)),  # below 1: in band
        6: (rho6 > 0, rho6),
        7: (rho7 > 0, rho7),
        9: (cond > settings.cond_limit, jnp.log(cond)),
    }
    rows = class_ladder_rows()
    flags = [by_stage[s][0] for s, *_ in rows]
    values = [band_value(lo, hi, scale, jnp.where(jnp.isfinite(by_stage[s][1]),
                                                  by_stage[s][1], 1e6))
              for s, lo, hi, scale in rows]
    moving_mass = mass.total_moving_mass(robot)
    force = jnp.max(jnp.abs(dyn.tau_a))
    lf, lv, lids = limit_rows({"energy": energy, "mass": moving_mass, "actuator_force": force,
                               "condition": cond}, settings.limits)
    objective = VALID_BELOW * f_norm(energy, settings.energy_scale)
    fitness, stage = first_violated(flags + lf, values + lv, objective,
                                    [s for s, *_ in rows] + lids)
    return ClassDiagnostics(fitness, stage, energy, cond, moving_mass, force, tr.first_failure,
                            1.0 - jnp.sum(lost) / n_ran,
                            jnp.max(qd_a))


def class_fitness(space: ClassSpace, task: Task, settings: ClassSettings = ClassSettings()):
    """The swarm fitness of a lower-mobility design space on a task.

    Returns:
      fitness_fn: u (P, d) in [0, 1]^d -> (fitness (P,), :class:`ClassDiagnostics` (P,)), for
      :func:`pkmjax.optim.optimise.run` (one batched call per generation).

    Raises:
      ValueError: for an unknown class, a robot of the space that does not fit it, or a limit
        on a value not in :data:`CLASS_LIMITS` or not positive.
    """
    precision.apply_default()
    settings = settings._replace(limits=_check_limits(settings.limits))
    cls = MB.mobility_class(space.cls)
    probe = space.build(space.physical(jnp.full(space.n_dims, 0.5)))
    MB.check_robot(probe, cls)
    if probe.n_legs != cls.dof:
        raise ValueError(f"{space.name}: {cls.name} needs one actuated leg per DoF "
                         f"({cls.dof}), the robot has {probe.n_legs} legs")

    def fitness_fn(u):
        d = jax.vmap(lambda v: _evaluate_one(space, task, settings, v))(u)
        return d.fitness, d

    return fitness_fn


# ------------------------------------------------------------------------- example spaces

def _scenario_limits(robot):
    """The paper scenario's joint limits (:class:`pkmjax.task.scenario.Scenario`): ranges of
    the active revolute joints 1.5 pi, of the passive ones 2 pi; speeds 8 rad/s and 5 m/s."""
    sc = get_scenario("paper")
    act = np.zeros((robot.n_legs, robot.n_joints), bool)
    act[np.arange(robot.n_legs), np.asarray(robot.actuated)] = True
    rng = np.where(act, sc.range_revolute_active, sc.range_revolute_passive)
    pris = np.asarray(robot.prismatic) > 0
    qd = np.where(pris, sc.qd_max_prismatic, sc.qd_max_revolute)
    return robot.replace(range_max=jnp.asarray(rng), qd_max=jnp.asarray(qd))


def delta_space(r_base=(0.1, 0.4), r_platform=(0.03, 0.12), upper_arm=(0.15, 0.6),
                forearm=(0.3, 1.0), height=(0.3, 1.2)) -> ClassSpace:
    """The Delta robot (3-RUU, :func:`pkmjax.model.lower_mobility.delta_ruu`) over its base
    and platform radii, arm and forearm lengths, and the base's height above the task's
    frame (m; the base sits centred above the world origin).  Links are the paper's tubes
    (:data:`pkmjax.model.mass.PUBLISHED`), the platform its disk with payload."""
    template = _scenario_limits(LM.delta_ruu())
    radial, _ = LM.star_frames([0.0, 2 * np.pi / 3, 4 * np.pi / 3])

    def build(p):
        rb, rp, l1, l2, h = (p[i] for i in range(5))
        a = jnp.zeros((3, 5), p.dtype).at[:, 1].set(l1).at[:, 3].set(l2)
        robot = template.replace(dh_a=a, base_pos=rb * jnp.asarray(radial, p.dtype),
                                 plf_pos=rp * jnp.asarray(radial, p.dtype),
                                 world_pos=jnp.stack([0 * h, 0 * h, h]))
        return mass.with_mass_model(robot, rp)

    return ClassSpace("Delta 3-RUU", "3T0R",
                      ("r_base_m", "r_platform_m", "upper_arm_m", "forearm_m", "height_m"),
                      tuple(float(v[0]) for v in (r_base, r_platform, upper_arm, forearm,
                                                  height)),
                      tuple(float(v[1]) for v in (r_base, r_platform, upper_arm, forearm,
                                                  height)), build)


def planar_rpr_space(r_base=(0.3, 1.0), r_platform=(0.05, 0.3), twist=(-1.0, 1.0),
                     stroke=(0.05, 2.0)) -> ClassSpace:
    """The planar 3-RPR (:func:`pkmjax.model.lower_mobility.planar_rpr`) with base and
    platform points on circles (radii in m) at 90, 210 and 330 deg, the platform's points
    turned by ``twist`` rad; the legs' strokes ``stroke`` (m)."""
    ang = np.deg2rad([90.0, 210.0, 330.0])
    template = _scenario_limits(LM.planar_rpr(np.stack([np.cos(ang), np.sin(ang)], -1),
                                              0.2 * np.stack([np.cos(ang), np.sin(ang)], -1),
                                              stroke))

    def build(p):
        rb, rp, tw = p[0], p[1], p[2]
        z = jnp.zeros(3, p.dtype)
        base = rb * jnp.stack([jnp.cos(ang), jnp.sin(ang), z], -1)
        plf = rp * jnp.stack([jnp.cos(ang + tw), jnp.sin(ang + tw), z], -1)
        robot = template.replace(base_pos=base.astype(p.dtype), plf_pos=plf.astype(p.dtype))
        return mass.with_mass_model(robot, rp)

    return ClassSpace("planar 3-RPR", "2T1R", ("r_base_m", "r_platform_m", "twist_rad"),
                      (float(r_base[0]), float(r_platform[0]), float(twist[0])),
                      (float(r_base[1]), float(r_platform[1]), float(twist[1])), build)


def schoenflies_space(r_base=(0.2, 0.8), r_platform=(0.05, 0.25), l1=(0.2, 0.6),
                      l2=(0.2, 0.6), depth=(0.2, 1.0)) -> ClassSpace:
    """The four-legged 3T1R robot with vertical axes
    (:func:`pkmjax.model.lower_mobility.schoenflies_prrr_rrpr`) over its base and platform
    radii, the arms' two link lengths (also the centre leg's planar chain), and the base's
    depth below the task's frame (m)."""
    template = _scenario_limits(LM.schoenflies_prrr_rrpr())
    ang = np.deg2rad([90.0, 210.0, 330.0])
    ring = np.stack([np.cos(ang), np.sin(ang), 0 * ang], -1)
    base_ring = np.concatenate([[[0.0, -1.0, 0.0]], ring])  # the slide beside the path
    plf_ring = np.concatenate([np.zeros((1, 3)), ring])

    def build(p):
        rb, rp, a1, a2, h = (p[i] for i in range(5))
        z = jnp.zeros((), p.dtype)
        a = jnp.stack([jnp.stack([z, z, a1, a2])] + [jnp.stack([z, a1, a2, z])] * 3)
        robot = template.replace(dh_a=a, base_pos=rb * jnp.asarray(base_ring, p.dtype),
                                 plf_pos=rp * jnp.asarray(plf_ring, p.dtype),
                                 world_pos=jnp.stack([z, z, -h]))
        return mass.with_mass_model(robot, rp)

    bounds = (r_base, r_platform, l1, l2, depth)
    return ClassSpace("Schoenflies 1-PRRR 3-RRPR", "3T1R",
                      ("r_base_m", "r_platform_m", "l1_m", "l2_m", "depth_m"),
                      tuple(float(v[0]) for v in bounds), tuple(float(v[1]) for v in bounds),
                      build)


def rpur_space(r_base=(0.2, 0.8), r_platform=(0.1, 0.6), link=(0.2, 0.8),
               depth=(0.2, 1.2)) -> ClassSpace:
    """The 5-RPUR (3T2R, :func:`pkmjax.model.lower_mobility.rpur_3t2r`) over its base and
    platform radii, the link between its U and platform R, and the base's depth below the
    task's first corner (m; the base centred under it)."""
    template = _scenario_limits(LM.rpur_3t2r())
    psi = np.arange(5) * 2 * np.pi / 5
    ring = np.stack([np.cos(psi), np.sin(psi), 0 * psi], -1)

    def build(p):
        rb, rp, link, h = (p[i] for i in range(4))
        a = jnp.zeros((5, 5), p.dtype).at[:, 4].set(link)
        ring_ = jnp.asarray(ring, p.dtype)
        robot = template.replace(dh_a=a, base_pos=rb * ring_, plf_pos=rp * ring_,
                                 world_pos=jnp.stack([0 * h, 0 * h, -h]))
        return mass.with_mass_model(robot, rp)

    bounds = (r_base, r_platform, link, depth)
    return ClassSpace("5-RPUR", "3T2R", ("r_base_m", "r_platform_m", "link_m", "depth_m"),
                      tuple(float(v[0]) for v in bounds), tuple(float(v[1]) for v in bounds),
                      build)
