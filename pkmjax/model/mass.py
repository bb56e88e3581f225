"""Mass model of the robots: thin-walled tubes, joint housings, platform disk, spherical
payload (the paper's, SCENARIO "Mass model", has no joint housings).  Pure functions of the
robot's DH parameters, so they run inside ``jit`` and follow the design through the
optimisation.

Joint housings (:func:`joint_housings`): every joint body carries the housing of the joint
that moves it, a solid sphere of radius ``joint_radius`` centred at the joint frame's origin
(on the joint axis): a revolute joint's housing on its body, a universal joint's split over
its two bodies, a spherical joint's over its three (the last one rigid with the platform),
a prismatic joint's carriage on its body.  The defaults of :class:`MassModel` are rounded
masses of catalogue parts for the paper's robot size (tubes of 26.7 mm, a 3 kg payload):
a revolute joint of two deep-groove ball bearings (bore 20 mm) in an aluminium housing
0.3 kg, a universal joint and a spherical joint (ball joint or spherical plain bearing with
its housing) 0.3 kg each, the carriage of a size-20 profile rail guide with its slider plate
1.0 kg.  They are assumptions to be replaced by the parts a builder chooses
(``[robot.mass]`` in a synthesis file).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pkmjax.model.joint_masks import joint_kind_masks
from pkmjax.model.robot import JOINT_KINDS, ParallelRobot


class MassModel(NamedTuple):
    """Material and geometry constants (SI units).

    ``plf_radius_factor``: disk radius / coupling radius (0.5 in the published runs: the code
    used the coupling radius as a diameter; 1.0 in the paper's text).
    ``*_joint_mass`` (kg) and ``joint_radius`` (m): the joint housings (module docstring);
    zero in the paper's models (:data:`PUBLISHED`, :data:`PAPER_TEXT`)."""
    density: float = 2700.0
    yield_strength: float = 300e6
    youngs_modulus: float = 72e9
    shear_modulus: float = 27e9
    tube_diameter: float = 26.7e-3
    tube_wall: float = 1.67e-3
    plf_thickness: float = 10e-3
    plf_radius_factor: float = 0.5
    payload_mass: float = 3.0
    payload_radius: float = 0.06
    revolute_joint_mass: float = 0.3
    universal_joint_mass: float = 0.3
    spherical_joint_mass: float = 0.3
    prismatic_joint_mass: float = 1.0
    joint_radius: float = 0.025


HOUSING_FIELDS = ("revolute_joint_mass", "universal_joint_mass", "spherical_joint_mass",
                  "prismatic_joint_mass")
NO_HOUSINGS = dict.fromkeys(HOUSING_FIELDS, 0.0)
PUBLISHED = MassModel(**NO_HOUSINGS)
PAPER_TEXT = MassModel(tube_diameter=13e-3, tube_wall=0.8e-3, plf_radius_factor=1.0,
                       **NO_HOUSINGS)


def has_housings(mm: MassModel) -> bool:
    return any(getattr(mm, f) > 0 for f in HOUSING_FIELDS)


def with_default_housings(mm: MassModel) -> MassModel:
    """``mm`` with the default joint housings of :class:`MassModel` where it has none."""
    if has_housings(mm):
        return mm
    return mm._replace(**{f: getattr(MassModel(), f) for f in HOUSING_FIELDS + ("joint_radius",)})


def tube_section(mm: MassModel, diameter=None, wall=None):
    """(A0, W): cross-section area and section modulus of the tube (eq. 29), of the mass
    model's tube or of tubes of outer ``diameter`` and ``wall`` (arrays, e.g. per joint)."""
    R = (mm.tube_diameter if diameter is None else diameter) / 2
    ri = R - (mm.tube_wall if wall is None else wall)
    A0 = jnp.pi * (R**2 - ri**2)
    W = jnp.pi / 4 * (R**4 - ri**4) / R
    return A0, W


def scenario_tubes(mm: MassModel, n_classes: int = 1, dtype=None):
    """(n_classes, 2): the mass model's tube (outer diameter, wall) [m] in every link class,
    the tubes of a design without cross-section design (:mod:`pkmjax.sections.tubes`)."""
    return jnp.tile(jnp.asarray([[mm.tube_diameter, mm.tube_wall]], dtype), (n_classes, 1))


def link_offsets(robot: ParallelRobot):
    """Constant offset from joint frame j to j+1 in frame j: [a_{j+1}, 0, 0] + rotx(alpha_{j+1})
    [0, 0, d_{j+1}], shape (..., m, n, 3); zero for the last joint (its body is the platform's)."""
    a, al, d = robot.dh_a[..., 1:], robot.dh_alpha[..., 1:], robot.dh_d[..., 1:]
    off = jnp.stack([a, -jnp.sin(al) * d, jnp.cos(al) * d], -1)
    return jnp.concatenate([off, jnp.zeros_like(off[..., :1, :])], axis=-2)


def tube_lengths(robot: ParallelRobot):
    """(..., m, n) length of the tube of each moving link (0 for the platform-side last body)."""
    off = link_offsets(robot)
    return jnp.sqrt(jnp.sum(off**2, -1) + 1e-30) * (jnp.sum(off**2, -1) > 0)


def tube_inertia(robot: ParallelRobot, mm: MassModel = PUBLISHED, diameter=None, wall=None):
    """Inertial parameters of the leg links as tubes: mass (..., m, n), centre of mass
    (..., m, n, 3) in the joint frame, inertia about the centre of mass (..., m, n, 3, 3).
    The tubes are the mass model's, or of outer ``diameter`` and ``wall`` (arrays that
    broadcast to (..., m, n), e.g. (n,) per joint)."""
    off = link_offsets(robot)
    L2 = jnp.sum(off**2, -1)
    L = jnp.sqrt(L2 + 1e-30)
    R = (mm.tube_diameter if diameter is None else jnp.asarray(diameter)) / 2
    ri = R - (mm.tube_wall if wall is None else jnp.asarray(wall))
    A0 = jnp.pi * (R**2 - ri**2)
    mass = mm.density * A0 * L * (L2 > 0)
    u = off / L[..., None]
    I_axial = mass / 2 * (R**2 + ri**2)
    I_trans = mass / 4 * (R**2 + ri**2 + L2 / 3)
    uu = u[..., :, None] * u[..., None, :]
    eye = jnp.eye(3, dtype=off.dtype)
    inertia = I_trans[..., None, None] * (eye - uu) + I_axial[..., None, None] * uu
    return mass, off / 2, inertia


def joint_housings(robot: ParallelRobot, mm: MassModel):
    """(m, n) housing mass on each joint body (kg), from the static joint kinds
    (:attr:`ParallelRobot.kinds`): a revolute joint's whole, half a universal joint's, a
    third of a spherical joint's, a prismatic carriage's whole.  A numpy array for a mass
    model of numbers, a jax array where its values are traced (a mass model passed to
    ``jit`` as an argument)."""
    share = {"R": mm.revolute_joint_mass, "U": mm.universal_joint_mass / 2,
             "S": mm.spherical_joint_mass / 3, "P": mm.prismatic_joint_mass}
    if robot.joint_masks is not None:  # the kinds as traced masks: each kind's share
        return sum(jnp.where(k > 0, jnp.asarray(share[name], k.dtype), 0.0)
                   for name, k in zip(JOINT_KINDS, joint_kind_masks(robot, robot.dh_a.dtype)))
    rows = [[share[k] for k in leg] for leg in robot.kinds]
    if any(isinstance(v, jax.core.Tracer) for v in share.values()):
        return jnp.stack([jnp.stack([jnp.asarray(v) for v in row]) for row in rows])
    return np.array(rows, dtype=float)


def _shift(mass, d):
    """Parallel-axis term m (|d|^2 E - d d^T), (..., 3, 3)."""
    eye = jnp.eye(3, dtype=d.dtype)
    return mass[..., None, None] * (jnp.sum(d * d, -1)[..., None, None] * eye
                                    - d[..., :, None] * d[..., None, :])


def link_inertia(robot: ParallelRobot, mm: MassModel = PUBLISHED, diameter=None, wall=None):
    """Inertial parameters of the leg links, tubes (:func:`tube_inertia`) plus joint housings
    (:func:`joint_housings`, solid spheres of radius ``joint_radius`` at the joint frames'
    origins): mass (..., m, n), centre of mass (..., m, n, 3) in the joint frame, inertia
    about the centre of mass (..., m, n, 3, 3)."""
    lm, lc, li = tube_inertia(robot, mm, diameter, wall)
    housing = joint_housings(robot, mm)
    if isinstance(housing, np.ndarray) and not housing.any():
        return lm, lc, li  # the paper's models: the tubes' operations only
    hm = jnp.asarray(housing, lm.dtype)
    total = lm + hm
    # the housing sits at the frame origin, so the centre of mass moves towards it
    com = lc * jnp.where(total > 0, lm / jnp.where(total > 0, total, 1), 0)[..., None]
    sphere = (0.4 * hm * mm.joint_radius**2)[..., None, None] * jnp.eye(3, dtype=lm.dtype)
    inertia = li + _shift(lm, lc - com) + sphere + _shift(hm + 0 * lm, -com)
    return total, com, inertia


def platform_inertia(r_plf, mm: MassModel = PUBLISHED):
    """Platform disk (radius plf_radius_factor * r_plf, centred at P) plus solid-sphere payload
    at P: (mass, com (3,), inertia (3, 3)) in P."""
    Rd = mm.plf_radius_factor * jnp.asarray(r_plf)
    m_disk = mm.density * jnp.pi * Rd**2 * mm.plf_thickness
    Jzz = m_disk * Rd**2 / 2
    Jxx = Jzz / 2  # as in the reference model (thin disk)
    Js = 2 / 5 * mm.payload_mass * mm.payload_radius**2
    inertia = jnp.diag(jnp.stack([Jxx + Js, Jxx + Js, Jzz + Js]))
    return m_disk + mm.payload_mass, jnp.zeros(3, dtype=inertia.dtype), inertia


def with_mass_model(robot: ParallelRobot, r_plf, mm: MassModel = PUBLISHED) -> ParallelRobot:
    """Robot with tube links and joint housings (:func:`link_inertia`) and disk platform +
    payload (``r_plf``: platform coupling radius)."""
    lm, lc, li = link_inertia(robot, mm)
    pm, pc, pi_ = platform_inertia(r_plf, mm)
    return robot.replace(link_mass=lm, link_com=lc, link_inertia=li,
                         plf_mass=pm, plf_com=pc, plf_inertia=pi_)


def total_moving_mass(robot: ParallelRobot):
    """Sum of link masses of all legs plus platform and payload, (...)."""
    return jnp.sum(robot.link_mass, axis=(-2, -1)) + robot.plf_mass
