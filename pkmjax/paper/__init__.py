"""The paper's four robots and their optimisation parameters (Sec. 3.2, Sec. 4.1, SCENARIO.md).

Each robot is a :class:`~pkmjax.synthesis.design.DesignSpace` (:func:`design_space`): a normalised
vector ``u`` in [0, 1]^n maps to named physical values with the published bounds
(:func:`physical_parameters`) and to a :class:`~pkmjax.model.robot.ParallelRobot` with the tube
mass model (:func:`build_robot`).  Both are pure jnp functions, so a swarm of designs maps
with ``vmap``.

Variables (robot I: 16, II: 19, III: 12, IV: 15):
  p_scale                     [1e-3 Lref, 3 Lref]   multiplies every DH length and the
                                                    prismatic limits
  r_base, r_plf               [1, 2] m, [0.3, 1] m  absolute (as in the published runs)
  base_pair, plf_pair (I, II) [0.2, 0.8]            times r_base / r_plf (pair distance)
  alpha_pyr (I, II)           [pi/4, 3 pi/4]        pyramid elevation of the base joints
  theta1 (I, II)              [-pi, pi]
  alpha2, alpha3, alpha4      [-pi, pi]
  a2, a3, a4, d2, d3, d4      [-1, 1] times p_scale
  a5, d5, a6 (II, IV)         [-1, 1] times p_scale
Every variable acts on the robot (the reference code left base_pair and alpha_pyr unused).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pkmjax.backend.messages import suggest
from pkmjax.collision.capsules import CollisionModel
from pkmjax.model import robot as R
from pkmjax.synthesis.design import DesignSpace
from pkmjax.task.scenario import Scenario, get_scenario
from pkmjax.task.trajectory import bounding_box_diagonal, cube_corners

PI = np.pi


class RobotSpec(NamedTuple):
    key: str  # I..IV
    name: str  # reference name
    label: str  # 6-PRRS etc.
    leg: str  # leg chain name
    base: str  # G1 or G8
    platform: str  # P1 or P3
    variables: tuple


_COMMON = ("alpha2", "alpha3", "alpha4", "a2", "a3", "a4", "d2", "d3", "d4")
ROBOTS = {
    "I": RobotSpec("I", "P6PRRRRR6V2G8P3A1", "6-PRRS", "S6PRRRRR6V2", "G8", "P3",
                   ("p_scale", "r_base", "r_plf", "base_pair", "alpha_pyr", "plf_pair", "theta1")
                   + _COMMON),
    "II": RobotSpec("II", "P6PRRRRR6G8P3A1", "6-PRRRRR", "S6PRRRRR6", "G8", "P3",
                    ("p_scale", "r_base", "r_plf", "base_pair", "alpha_pyr", "plf_pair", "theta1")
                    + _COMMON + ("a5", "d5", "a6")),
    "III": RobotSpec("III", "P6RRRRRR10V3G1P1A1", "6-RRRS", "S6RRRRRR10V3", "G1", "P1",
                     ("p_scale", "r_base", "r_plf") + _COMMON),
    "IV": RobotSpec("IV", "P6RRRRRR10G1P1A1", "6-RRRRRR", "S6RRRRRR10", "G1", "P1",
                    ("p_scale", "r_base", "r_plf") + _COMMON + ("a5", "d5", "a6")),
}
# the design-space catalogue's chain of each robot (pkmjax.synthesis.chains.LEG_CATALOGUE)
_CHAIN = {"I": "PRRS", "II": "PRRRRR", "III": "RRRS", "IV": "RRRRRR"}
ALIASES = {s.name: k for k, s in ROBOTS.items()} | {s.label: k for k, s in ROBOTS.items()}


def robot_spec(name: str) -> RobotSpec:
    """Look up a paper robot by key (I..IV), reference name or label."""
    key = name if name in ROBOTS else ALIASES.get(name)
    if key is None:
        raise ValueError("robot: " + suggest(name, list(ROBOTS) + list(ALIASES)))
    return ROBOTS[key]


def reference_length(scenario: Scenario) -> float:
    """Lref: diagonal of the task's bounding box (0.52 m for the published cube)."""
    return bounding_box_diagonal(cube_corners(0.0, scenario.cube_start, scenario.cube_edge))


def base_position(scenario: Scenario) -> np.ndarray:
    """Robot base frame in the world: centred under the task, base_below_task * Lref below the
    centre of its bounding box."""
    c = cube_corners(0.0, scenario.cube_start, scenario.cube_edge)[:, :3]
    mid = (c.min(0) + c.max(0)) / 2
    return mid - np.array([0.0, 0.0, scenario.base_below_task * reference_length(scenario)])


def bounds(spec: RobotSpec, scenario: Scenario):
    """(lo, hi) arrays of the physical values each normalised variable maps to (lengths of the
    DH table in units of p_scale, pair distances relative to the radius)."""
    return design_space(spec.key, scenario).bounds


def design_space(name: str, scenario: Scenario | str = "paper",
                 collision=None, sections=None) -> DesignSpace:
    """The :class:`~pkmjax.synthesis.design.DesignSpace` of paper robot ``name`` (key I..IV, reference
    name or label) under a scenario: its mass model, reference length, base position and
    limits.  ``collision``: None (the published ladder, no collision stages), True (the
    default :class:`~pkmjax.collision.capsules.CollisionModel`), or a model or dict of its fields.
    ``sections``: a :class:`~pkmjax.sections.tubes.SectionDesign` (nested cross-section
    design) or None (the scenario's tube, as published)."""
    if collision is True:
        collision = CollisionModel()
    spec = robot_spec(name)
    sc = get_scenario(scenario)
    return DesignSpace.create(
        _CHAIN[spec.key], base=spec.base, platform=spec.platform, name=spec.key,
        label=spec.label, p_scale=(1e-3, 3.0), r_base=(1.0, 2.0), r_plf=(0.3, 1.0),
        reference_length=reference_length(sc), mass_model=sc.mass_model,
        world_pos=tuple(base_position(sc)), gravity=sc.gravity,
        prismatic_limits=sc.prismatic_limits_lref, qd_max_revolute=sc.qd_max_revolute,
        qd_max_prismatic=sc.qd_max_prismatic, range_revolute_active=sc.range_revolute_active,
        range_revolute_passive=sc.range_revolute_passive, collision=collision or None,
        sections=sections)


def _space(spec, scenario) -> DesignSpace:
    return spec if isinstance(spec, DesignSpace) else design_space(spec.key, scenario)


def physical_parameters(spec: RobotSpec | DesignSpace, u,
                        scenario: Scenario | str = "paper") -> dict:
    """Normalised u (..., n) -> dict of physical values (lengths in m, angles in rad) of a
    paper robot (its :class:`RobotSpec`, or any design space)."""
    return _space(spec, scenario).physical(u)


def build_robot(spec: RobotSpec | DesignSpace, phys: dict,
                scenario: Scenario | str = "paper") -> R.ParallelRobot:
    """Robot of one design from physical parameters (unbatched; vmap for a swarm)."""
    return _space(spec, scenario).robot(phys)


def robot_from_vector(name: str, u, scenario: Scenario | str = "paper") -> R.ParallelRobot:
    """Convenience: paper robot ``name`` at normalised design ``u`` (n,)."""
    return design_space(name, scenario).to_robot(u)


# Example designs (normalised vectors) found by pkmjax's own PSO on the "paper" scenario at
# nominal tilt 0 (``experiments.tilt_sweep``; see the notes in each entry).  They are starting
# points for demos, notebooks and tests -- inputs, not reference results.
EXAMPLE_DESIGNS = {
    # quick sweep (16 x 4, Ts 0.04, before restart keys were hashed from u): valid then, E ~ 111 J
    "I": [0.6379675040083271, 0.7892360753167883, 0.0553862509221192, 0.10976616007444567,
          0.33134396119317167, 0.8981548185412909, 0.4583707357069436, 0.5253199303653916,
          0.4588198153936245, 0.7625350502827055, 0.753087902129251, 0.8395920141099795,
          0.42824514926865254, 0.9031421993258969, 0.40494490019550033, 0.8370778410512042],
    # PSO 100 x 30, Ts 0.01, tilt 0, seed 0 (tilt_sweep report run): valid, E ~ 103 J, max cond
    # ~ 189, stress ratio ~ 0.22 (also valid at Ts 0.04: E ~ 102 J)
    "II": [0.2979450080490881, 0.4765983560439482, 0.0, 0.2339329384277322, 0.5280147345472742,
           0.27256492357994805, 0.9720650169428635, 0.3132139523610273, 0.6533878161539876,
           0.22863278636007742, 0.3514561247117501, 0.01774809050922544, 0.9812157635592617,
           0.8040241949111276, 0.3016124034339928, 0.014859832139555818, 0.34523306977310786,
           0.8533657932474565, 0.013534172723516251],
    # PSO 48 x 20, Ts 0.04, seed 1, with the session-6 corner IK (mu 0.3, 20 iterations):
    # valid, E ~ 90 J, max cond ~ 18, stress ratio ~ 0.66.  (The previous entry, found with the
    # mu = 1 corner IK, lands on another assembly mode of leg 3 with the new IK: stage 9.)
    "III": [0.8479881979661911, 0.9251982291742725, 0.0, 0.6223935104231989, 0.0,
            0.79458565794487, 0.33010873671316077, 0.9323080156031691, 0.0, 0.5750331121412671,
            0.07439111895594519, 0.0],
    # PSO 48 x 20, Ts 0.02, seed 2: valid, E ~ 137 J, max cond ~ 60, stress ratio ~ 0.64
    "IV": [0.6606113315426307, 0.8861969322396238, 0.12911859968100595, 0.4007691102682024,
           0.41377914847101965, 0.7732428195536782, 0.0, 1.0, 0.36651062464404693,
           0.23953399058617797, 0.4914020901216005, 0.0, 0.3752641239525782,
           0.6333015595919054, 0.33276109591119857],
}
