"""The hierarchical ladder as a table (paper Sec. 3.1-3.4, SCENARIO "Fitness ladder").

The first violated stage decides the fitness: each stage maps its degree of violation rho
into its own band with f_norm(rho) = 2/pi atan(rho / rho_scale) (eq. 23):

  stage                                  band           rho (scale)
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
  11-19 limits on physical values        1e3  - 1e4     value / limit - 1 (1), one band each
  -  objective (energy, eq. 26)          0    - 1e3     weighted f_norm(value / scale)

With a collision model (:mod:`pkmjax.collision.capsules`; design spaces have one by default, the
paper's robots only on request) the ladder has six more stages at the reference toolbox's
positions, and the bands of stages 4 and 8 are shared with them (:func:`ladder_rows`):

  4  joint range violated at corners     10^8.75 - 1e9
  21 self-collision at the corners       10^8.5 - 10^8.75   summed penetration depth
  22 outside the installation space      10^8.25 - 10^8.5   largest distance outside
  23 obstacle touched at the corners     1e8 - 10^8.25      summed penetration depth
  8  configuration flip                  2.5e6 - 3e6
  24 self-collision along the trajectory 2e6 - 2.5e6        (as 21-23, every
  25 installation space, trajectory      1.5e6 - 2e6         ``trajectory_stride``-th
  26 obstacles along the trajectory      1e6 - 1.5e6         sample)

Robots of lower mobility (:mod:`pkmjax.synthesis.mobility`: 2T1R, 3T0R, 3T1R, 3T2R) have
no leg-length, reach or flip stage; after the start pose they check their class's
mobility on the samples the trajectory IK solved, then the trajectory itself
(:func:`class_ladder_rows`), in the band of stage 5: a structure without the class's
mobility is named so even where its IK also fails later on the path.

  27 mobility lost (solved samples)      10^7.5 - 1e8       share of them without it
  5  IK fails along the trajectory       1e7 - 10^7.5       linear in 1 - k_err/n_t

then joint ranges (6) and the active joints' speed (7) as above, with a collision model
stages 24-26 along the trajectory (the start pose is its first sample, so there are no
corner collision stages), the condition number (9) and the link stress (10).

Stage 9 also fails where det(J^-1) changes sign between two solved samples: the path passes
a singularity between them (:func:`pkmjax.math.singular.crosses_singularity`), however
well-conditioned the samples are.  Such a design is named stage 28, "singularity_crossing",
and takes the top of stage 9's band, behind every design that fails at its samples only:
rho = ln(cap) + ln(max cond), cap = :func:`pkmjax.math.singular.condition_cap` (1e300 in
float64), so the samples' condition number still orders the crossing designs
(:func:`condition_violation`).

The collision stages' rho are in m, scaled by ``CollisionModel.depth_scale``.  Stage
numbers (``Diagnostics.stage``, :data:`STAGE_NAMES`) are the same in both ladders.

No NaN or inf reaches the optimiser: every rho is sanitised before it is normalised.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from pkmjax.math import singular
from pkmjax.model import mass
from pkmjax.synthesis.checks import joint_ranges
from pkmjax.synthesis.objectives import (
    OBJECTIVES,
    f_norm,
    limit_band,
    limit_stages,
    scalar_objective,
)
from pkmjax.synthesis.types import CornerStage, Diagnostics, DynamicStage, KinematicStage, Limits

__all__ = ["Stage", "LADDER", "STAGES", "STAGE_RANGES", "STAGE_SCALES", "STAGE_NAMES",
           "COLLISION_STAGES", "MOBILITY_STAGE", "CROSSING_STAGE", "condition_violation",
           "name_crossing", "ladder_rows", "class_ladder_rows",
           "stage_range", "combine_stages"]


class Stage(NamedTuple):
    """A row of the ladder: name, fitness band [lo, hi), f_norm scale of its degree of
    violation (None: the value is already a fraction in [0, 1), mapped linearly)."""
    name: str
    lo: float
    hi: float
    scale: float | None


LADDER = (
    Stage("leg_length", 1e11, 1e12, 1.0),
    Stage("coupling_reach", 1e10, 1e11, 1.0),
    Stage("ik_corners", 1e9, 1e10, 0.9e6 / 35),
    Stage("range_corners", 1e8, 1e9, 0.3),
    Stage("ik_trajectory", 1e7, 1e8, None),
    Stage("range_trajectory", 5e6, 1e7, 0.3),
    Stage("joint_velocity", 3e6, 5e6, 1.0),
    Stage("config_flip", 1e6, 3e6, None),
    Stage("condition", 1e5, 1e6, 20.0),  # of ln(max cond)
    Stage("stress", 1e4, 1e5, 1.0),
)
STAGES = tuple(s.name for s in LADDER)
STAGE_RANGES = tuple((s.lo, s.hi) for s in LADDER)  # the objective lives in [0, 1e3)
STAGE_SCALES = tuple(s.scale for s in LADDER)


# stages 11..10+K: the limits on the physical values of the objectives (catalogue order),
# then the collision stages
COLLISION_STAGES = ("self_collision_corners", "installation_corners", "obstacles_corners",
                    "self_collision_trajectory", "installation_trajectory",
                    "obstacles_trajectory")
STAGE_NAMES = (STAGES + tuple(f"limit_{name}" for name in OBJECTIVES) + COLLISION_STAGES
               + ("mobility", "singularity_crossing"))
_FIRST_COLLISION = len(STAGES) + len(OBJECTIVES) + 1  # stage number of COLLISION_STAGES[0]
MOBILITY_STAGE = STAGE_NAMES.index("mobility") + 1  # stage number of the lower-mobility check
CROSSING_STAGE = STAGE_NAMES.index("singularity_crossing") + 1  # in stage 9's band


def condition_violation(max_cond, crossed, cond_limit):
    """Stage 9's (flag, rho): the samples' largest condition number max_cond () above
    ``cond_limit``, or the path crossing a singularity between samples (``crossed`` ()
    bool), which adds ln(cap) to rho = ln(max_cond): the crossing designs lie above every
    other value of the band, ordered by their samples' condition numbers."""
    cap = singular.condition_cap(jnp.result_type(max_cond))
    rho = jnp.log(max_cond) + jnp.where(crossed, jnp.log(jnp.asarray(cap, max_cond.dtype)), 0.0)
    return (max_cond > cond_limit) | crossed, rho


def name_crossing(stage, crossed):
    """The stage number a design reports: :data:`CROSSING_STAGE` where it fails stage 9 by
    crossing a singularity, else ``stage``."""
    return jnp.where((stage == 9) & crossed, CROSSING_STAGE, stage)


def class_ladder_rows(collision: bool = False) -> tuple:
    """The stages of a lower-mobility robot, in the order they are checked: (stage number,
    lo, hi, scale) as :func:`ladder_rows`: the start pose's IK (3), the class's mobility
    (:data:`MOBILITY_STAGE`, upper half of stage 5's band), the trajectory's IK (5, lower
    half), the joint ranges (6), the active joints' speed (7), with ``collision`` the
    trajectory's collision stages (self-collision, installation space, obstacles in the 3T3R
    ladder's bands; the trajectory starts at the start pose, so it is the class's only
    collision check), the condition number (9) and the link stress (10)."""
    rows = {i + 1: (i + 1, s.lo, s.hi, s.scale) for i, s in enumerate(LADDER)}
    split = 10.0 ** 7.5
    c = _FIRST_COLLISION
    traj = ((c + 3, 2e6, 2.5e6, 1.0), (c + 4, 1.5e6, 2e6, 1.0),
            (c + 5, 1e6, 1.5e6, 1.0)) if collision else ()
    return (rows[3], (MOBILITY_STAGE, split, 1e8, None), (5, 1e7, split, None), rows[6],
            rows[7]) + traj + (rows[9], rows[10])


def ladder_rows(collision: bool = False) -> tuple:
    """The ladder's stages before the limits, in the order they are checked: (stage
    number, lo, hi, scale) (:class:`Stage`'s band and scale; scale None: linear)."""
    rows = [(i + 1, s.lo, s.hi, s.scale) for i, s in enumerate(LADDER)]
    if not collision:
        return tuple(rows)
    c = _FIRST_COLLISION
    band = lambda e0, e1: (10.0 ** e0, 10.0 ** e1)
    corner = [(4, *band(8.75, 9), 0.3), (c, *band(8.5, 8.75), 1.0),
              (c + 1, *band(8.25, 8.5), 1.0), (c + 2, *band(8, 8.25), 1.0)]
    traj = [(8, 2.5e6, 3e6, None), (c + 3, 2e6, 2.5e6, 1.0), (c + 4, 1.5e6, 2e6, 1.0),
            (c + 5, 1e6, 1.5e6, 1.0)]
    return tuple(rows[:3] + corner + rows[4:7] + traj + rows[8:])


def stage_range(stage: int, collision: bool = False) -> tuple:
    """(lo, hi) fitness band of stage number ``stage`` (1-based, :data:`STAGE_NAMES`) in the
    ladder with or without the collision stages; the limit stages' bands are
    :func:`pkmjax.synthesis.objectives.limit_band`."""
    if stage == CROSSING_STAGE:
        stage = 9
    for s, lo, hi, _ in ladder_rows(collision):
        if s == stage:
            return lo, hi
    if len(STAGES) < stage < _FIRST_COLLISION:
        return limit_band(stage - len(STAGES) - 1)
    raise ValueError(f"stage {stage} is not in the ladder "
                     f"{'with' if collision else 'without'} collision stages")



def first_violated(flags, values, objective, ids):
    """Fitness of the first violated stage (flags in order), else the objective; and that
    stage's number (``ids``, in the flags' order), else 0."""
    out = objective
    for f, v in reversed(list(zip(flags, values))):
        out = jnp.where(f, v, out)
    stage = jnp.int32(0)
    for i, f in reversed(list(zip(ids, flags))):
        stage = jnp.where(f, i, stage)
    return out, stage


def band_value(lo, hi, scale, rho):
    frac = rho if scale is None else f_norm(rho, scale)
    return lo + (hi - lo) * frac


def combine_stages(robot, energy_scale, lim: Limits, cs: CornerStage, ks: KinematicStage,
                   ds: DynamicStage, first_failure, tubes, collision=None) -> Diagnostics:
    """Masked hierarchy: the fitness of the first violated stage (the ten stages, with the
    collision stages where ``collision`` = (corner :class:`~pkmjax.collision.capsules.CollisionState`,
    trajectory CollisionState, depth scale) is given, then the limits on physical values),
    else the scalar objective (the paper's: energy, normalised by ``energy_scale`` J).
    ``tubes`` (C, 2): the link tubes (outer diameter, wall; m)."""
    f9, rho9 = condition_violation(ds.max_cond, ds.crossed, lim.cond_limit)
    rhos = list(cs.rho) + [ks.frac5, ks.rho6, ks.rho7, ks.frac8, rho9, ds.stress_ratio - 1.0]
    flags = list(cs.flags) + list(ks.flags) + [f9, ds.stress_ratio > 1.0]
    by_stage = {i + 1: (f, r) for i, (f, r) in enumerate(zip(flags, rhos))}
    distance = jnp.zeros((), ds.energy.dtype)
    if collision is not None:
        cc, ct, scale = collision
        c = _FIRST_COLLISION
        for k, st in enumerate((cc, ct)):
            for j, v in enumerate((st.self_depth, st.installation, st.obstacle_depth)):
                by_stage[c + 3 * k + j] = (v > 0, v / scale)
        # the trajectory's distances count where its IK ran (first_failure > 0 samples)
        distance = jnp.where(first_failure > 0, jnp.minimum(cc.clearance, ct.clearance),
                             cc.clearance)
        distance = jnp.where(jnp.isfinite(distance), distance, 0.0)
    rows = ladder_rows(collision is not None)
    flags = [by_stage[s][0] for s, *_ in rows]
    values = [band_value(lo, hi, scale, by_stage[s][1]) for s, lo, hi, scale in rows]
    revolute = jnp.asarray(1.0 - robot.prismatic, ks.ranges.dtype)
    diag = Diagnostics(fitness=None, stage=None, energy=ds.energy,
                       energy_drives=ds.energy_drives, max_cond=ds.max_cond,
                       stress_ratio=ds.stress_ratio, mass=mass.total_moving_mass(robot),
                       first_failure=first_failure, q_start=cs.q[0],
                       range_corners=joint_ranges(robot, cs.q), range_trajectory=ks.ranges,
                       actuator_force=ds.actuator_force, actuator_power=ds.actuator_power,
                       active_velocity=ks.active_velocity,
                       chain_length=jnp.max(jnp.sum(mass.tube_lengths(robot), -1)),
                       joint_range=jnp.max(revolute * ks.ranges),
                       collision_distance=distance,
                       tubes=jnp.asarray(tubes, ds.energy.dtype))
    lim_flags, lim_values = limit_stages(diag, lim.objective_limits)
    ids = [s for s, *_ in rows] + [len(STAGES) + 1 + i for i in range(len(lim_flags))]
    fitness, stage = first_violated(flags + lim_flags, values + lim_values,
                             scalar_objective(diag, lim.objective_weights, energy_scale),
                             ids)
    return diag._replace(fitness=fitness, stage=name_crossing(stage, ds.crossed))
