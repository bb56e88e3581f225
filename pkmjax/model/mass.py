"""Mass model of the paper's robots (SCENARIO "Mass model"): thin-walled tubes, platform disk,
spherical payload.  Pure functions of the robot's DH parameters, so they run inside ``jit``
and follow the design through the optimisation.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from pkmjax.model.robot import ParallelRobot


class MassModel(NamedTuple):
    """Material and geometry constants (SI units).

    ``plf_radius_factor``: disk radius / coupling radius (0.5 in the published runs: the code
    used the coupling radius as a diameter; 1.0 in the paper's text)."""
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


PUBLISHED = MassModel()
PAPER_TEXT = MassModel(tube_diameter=13e-3, tube_wall=0.8e-3, plf_radius_factor=1.0)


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
    """Robot with tube links and disk platform + payload (``r_plf``: platform coupling radius)."""
    lm, lc, li = tube_inertia(robot, mm)
    pm, pc, pi_ = platform_inertia(r_plf, mm)
    return robot.replace(link_mass=lm, link_com=lc, link_inertia=li,
                         plf_mass=pm, plf_com=pc, plf_inertia=pi_)


def total_moving_mass(robot: ParallelRobot):
    """Sum of link masses of all legs plus platform and payload, (...)."""
    return jnp.sum(robot.link_mass, axis=(-2, -1)) + robot.plf_mass
