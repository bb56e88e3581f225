"""Robots of lower mobility with known closed forms: the Delta (3T0R), Tsai's 3-UPU (3T0R),
the orthogonal 3-PRRR Tripteron (3T0R), the planar 3-RPR (2T1R), a four-legged
Schoenflies robot with vertical axes (3T1R), and the five-legged 5-RPUR (3T2R) with the
5-UPU that lacks that mobility.

Each constructor returns a :class:`~pkmjax.model.robot.ParallelRobot` whose legs have fewer
than six joints; its platform coordinates are those of its class
(:mod:`pkmjax.kinematics.mobility`).  Inertial parameters are zero, as from
:func:`~pkmjax.model.robot.make_robot`; :func:`with_uniform_links` gives every link and the
platform simple, documented ones (for dynamics checks, not a mass model).

Geometry and names follow the literature the oracles come from: R. L. Williams II, "The
Delta Parallel Robot: Kinematics Solutions" (2016); L.-W. Tsai, "Kinematics of a
three-DOF platform with three extensible limbs" (1996); Gosselin et al., the Tripteron
(2004); INRIA ALIAS's certified 3-RPR example.
"""
from __future__ import annotations

import numpy as np

from pkmjax.model.robot import LegChain, ParallelRobot, make_robot, with_inertia

__all__ = ["delta_leg", "upu_leg", "rpr_leg", "rpur_leg",
           "delta_ruu", "tsai_upu", "tripteron_prrr", "planar_rpr", "schoenflies_prrr_rrpr",
           "rpur_3t2r", "upu_5", "with_uniform_links", "star_frames"]

_THIRDS = np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3])


def star_frames(azimuth):
    """Coupling frames on a star: x radial, z tangential, y = z x x (down for a horizontal
    star), one per azimuth (rad).  Returns (radial unit vectors (m, 3), rot (m, 3, 3))."""
    phi = np.asarray(azimuth, dtype=float)
    radial = np.stack([np.cos(phi), np.sin(phi), 0 * phi], -1)
    tangent = np.stack([-np.sin(phi), np.cos(phi), 0 * phi], -1)
    return radial, np.stack([radial, np.cross(tangent, radial), tangent], -1)


def delta_leg(upper_arm=0.3, forearm=0.5) -> LegChain:
    """The Delta's R-U-U leg (5 joints, :func:`delta_ruu`): crank, elbow U, forearm, platform
    U; arm lengths in m (MDH a2, a4)."""
    return LegChain("RUU", ("R",) * 5, alpha=(0, 0, np.pi / 2, 0, -np.pi / 2),
                    a=(0, upper_arm, 0, forearm, 0), theta=(0,) * 5, d=(0,) * 5,
                    kinds="RUUUU")


def upu_leg() -> LegChain:
    """Tsai's U-P-U leg (:func:`tsai_upu`): the prismatic joint is joint 2."""
    return LegChain("UPU", ("R", "R", "P", "R", "R"),
                    alpha=(0, np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2), a=(0,) * 5,
                    theta=(0,) * 5, d=(0,) * 5, kinds="UUPUU")


def rpr_leg() -> LegChain:
    """The planar R-P-R leg (:func:`planar_rpr`): R about z, P along the leg, R about z."""
    return LegChain("RPR", ("R", "P", "R"), alpha=(0, -np.pi / 2, np.pi / 2), a=(0, 0, 0),
                    theta=(0, 0, 0), d=(0, 0, 0))


def rpur_leg(link=0.3) -> LegChain:
    """The 5-RPUR's R-P-U-R leg (:func:`rpur_3t2r`); ``link`` (m, MDH a5) between the U and
    the platform R."""
    return LegChain("RPUR", ("R", "P", "R", "R", "R"),
                    alpha=(0, -np.pi / 2, np.pi / 2, np.pi / 2, 0), a=(0, 0, 0, 0, link),
                    theta=(0,) * 5, d=(0,) * 5, kinds="RPUUR")


def delta_ruu(r_base=0.2, r_platform=0.15, upper_arm=0.3, forearm=0.5) -> ParallelRobot:
    """Delta robot, legs R-U-U (5 joints): the actuated crank (joint 0) about the tangential
    axis, the elbow U with its first axis parallel to the crank, the forearm, the platform U
    mirrored, so that the platform keeps the base's orientation: the parallelogram's
    kinematics with one forearm per leg.  Radii and lengths in m; crank angles below the
    horizontal are positive."""
    leg = delta_leg(upper_arm, forearm)
    radial, rot = star_frames(_THIRDS)
    return make_robot(leg, (r_base * radial, rot), (r_platform * radial, rot), actuated=0)


def tsai_upu(r_base=0.5, r_platform=0.2, stroke=3.0) -> ParallelRobot:
    """Tsai's translational 3-UPU: the base U's first axis parallel to the platform U's last,
    the two inner axes parallel; the actuated prismatic joint (joint 2) is the leg length
    (|q| <= stroke, m)."""
    leg = upu_leg()
    radial, rot = star_frames(_THIRDS)
    lim = np.tile([np.pi, np.pi, stroke, np.pi, np.pi], (3, 1))
    return make_robot(leg, (r_base * radial, rot), (r_platform * radial, rot), actuated=2,
                      q_min=-lim, q_max=lim)


def tripteron_prrr(l1=0.4, l2=0.35, offset=0.05) -> ParallelRobot:
    """The orthogonal 3-PRRR (Tripteron): leg i a prismatic joint along e_i (actuated) and a
    planar RRR chain with axes along e_i (links l1, l2 in m); q_a,i = p_i + const, so J^-1 = I."""
    leg = LegChain("PRRR", ("P", "R", "R", "R"), alpha=(0, 0, 0, 0), a=(0, 0, l1, l2),
                   theta=(0, 0, 0, 0), d=(0, 0, 0, 0))
    e = np.eye(3)
    rot = np.stack([np.stack([e[(i + 1) % 3], e[(i + 2) % 3], e[i]], -1) for i in range(3)])
    base = np.stack([-0.2 * e[i] + 0.3 * e[(i + 1) % 3] + 0.25 * e[(i + 2) % 3]
                     for i in range(3)])
    return make_robot(leg, (base, rot), (offset * e, rot), actuated=0,
                      q_min=np.tile([0.0, -np.pi, -np.pi, -np.pi], (3, 1)),
                      q_max=np.tile([2.0, np.pi, np.pi, np.pi], (3, 1)))


def planar_rpr(base_points, platform_points, stroke=(0.1, 20.0)) -> ParallelRobot:
    """Planar 3-RPR in the base's x-y plane: R about z, P along the leg (actuated, joint 1,
    length in ``stroke`` m), R about z.  base_points, platform_points: (3, 2) or (3, 3), m."""
    pts = [np.asarray(p, dtype=float) for p in (base_points, platform_points)]
    pts = [np.concatenate([p, np.zeros((3, 1))], -1) if p.shape[-1] == 2 else p for p in pts]
    leg = rpr_leg()
    eye = np.tile(np.eye(3), (3, 1, 1))
    return make_robot(leg, (pts[0], eye), (pts[1], eye), actuated=1,
                      q_min=np.tile([-np.pi, stroke[0], -np.pi], (3, 1)),
                      q_max=np.tile([np.pi, stroke[1], np.pi], (3, 1)))


def schoenflies_prrr_rrpr(r_base=0.5, r_platform=0.15, l1=0.35, l2=0.35,
                          z_range=(0.05, 2.0)) -> ParallelRobot:
    """A 3T1R (Schoenflies) robot of four 4-joint legs with vertical axes: leg 1, at
    r_base on the base's -y axis (beside a workspace above the centre), a vertical actuated
    slide (P) and a planar RRR chain (links l1, l2, m) to the platform's centre: it sets the
    height and nothing else; legs 2-4, at radius r_base
    (azimuths 90, 210, 330 deg) to platform points at r_platform, a planar two-link arm
    (actuated shoulder R, elbow R, links l1, l2) carrying a vertical passive slide (P) and a
    vertical R at the platform: they set x, y and the rotation about z.  Every axis is
    vertical, so every leg blocks both tilts.  Closed forms: q_1 = z (slide), the shoulder
    angle of the two-link arm to the platform point (planar elbow IK)."""
    slide = LegChain("PRRR", ("P", "R", "R", "R"), alpha=(0,) * 4, a=(0, 0, l1, l2),
                     theta=(0,) * 4, d=(0,) * 4)
    arm = LegChain("RRPR", ("R", "R", "P", "R"), alpha=(0,) * 4, a=(0, l1, l2, 0),
                   theta=(0,) * 4, d=(0,) * 4)
    ang = np.deg2rad([90.0, 210.0, 330.0])
    ring = np.stack([np.cos(ang), np.sin(ang), 0 * ang], -1)
    base = np.concatenate([[[0.0, -r_base, 0.0]], r_base * ring])
    plf = np.concatenate([np.zeros((1, 3)), r_platform * ring])
    eye = np.tile(np.eye(3), (4, 1, 1))
    lo = np.tile([-np.pi] * 4, (4, 1))
    hi = -lo
    lo[0, 0], hi[0, 0] = z_range
    lo[1:, 2], hi[1:, 2] = z_range
    return make_robot([slide, arm, arm, arm], (base, eye), (plf, eye), actuated=0,
                      q_min=lo, q_max=hi)


def _five_legs(r_base, r_platform):
    psi = np.arange(5) * 2 * np.pi / 5
    ring = np.stack([np.cos(psi), np.sin(psi), 0 * psi], -1)
    e = np.eye(3)
    base_rot = np.tile(np.stack([e[2], e[0], e[1]], -1), (5, 1, 1))  # z along world y
    plf_rot = np.tile(np.stack([e[1], e[2], e[0]], -1), (5, 1, 1))  # z along platform x
    return (r_base * ring, base_rot), (r_platform * ring, plf_rot)


def rpur_3t2r(r_base=0.4, r_platform=0.3, link=0.3, stroke=3.0) -> ParallelRobot:
    """The 5-RPUR (3T2R): every leg a base R about the world y axis, the actuated slide
    (joint 1, |q| <= stroke, m), a U whose first axis is parallel to the base R and whose
    second is the platform's x axis, a link of ``link`` m and a platform R about the
    platform's x axis.  Each leg's revolute axes are parallel to y or to x_P, so its
    constraint is a couple along y x x_P, the same for all legs: the platform turns about
    y and then about its own x (R = Ry(b) Rx(a)), and its rotation about the tool axis is
    whatever that gimbal gives (the free coordinate).  Legs i at azimuth 72 i deg; a leg
    reaches its platform point only while the points' y offset stays below ``link``."""
    leg = rpur_leg(link)
    base, plf = _five_legs(r_base, r_platform)
    lim = np.tile([np.pi, stroke, np.pi, np.pi, np.pi], (5, 1))
    return make_robot(leg, base, plf, actuated=1, q_min=-lim, q_max=lim)


def upu_5(r_base=0.4, r_platform=0.3, stroke=3.0) -> ParallelRobot:
    """A 5-UPU with the 5-RPUR's couplings: a base U (first axis world y), the actuated
    slide, a platform U (last axis the platform's x).  Its legs' four revolute axes have no
    common normal, so their constraints are not one couple: it lacks 3T2R mobility (Huang
    and Li 2002), which :func:`pkmjax.kinematics.mobility.mobility_check` reports."""
    leg = LegChain("UPU", ("R", "R", "P", "R", "R"),
                   alpha=(0, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2), a=(0,) * 5,
                   theta=(0,) * 5, d=(0,) * 5, kinds="UUPUU")
    base, plf = _five_legs(r_base, r_platform)
    lim = np.tile([np.pi, np.pi, stroke, np.pi, np.pi], (5, 1))
    return make_robot(leg, base, plf, actuated=2, q_min=-lim, q_max=lim)


def with_uniform_links(robot: ParallelRobot, link_mass=1.0, platform_mass=2.0,
                       seed=0) -> ParallelRobot:
    """The robot with every link of ``link_mass`` kg and the platform of ``platform_mass`` kg,
    centres of mass and inertia tensors drawn (fixed ``seed``) so that no term of the dynamics
    vanishes by symmetry: com within 0.1 m of the joint origin, principal moments
    0.01-0.02 kg m^2 about random axes (physically valid: each below the sum of the others)."""
    rng = np.random.default_rng(seed)
    m, n = robot.n_legs, robot.n_joints

    def inertia(shape):
        d = rng.uniform(0.01, 0.02, (*shape, 3))  # any two sum above the third
        Q, _ = np.linalg.qr(rng.normal(size=(*shape, 3, 3)))
        return Q @ (d[..., :, None] * np.swapaxes(Q, -1, -2))

    return with_inertia(robot, np.full((m, n), link_mass), rng.uniform(-0.1, 0.1, (m, n, 3)),
                        inertia((m, n)), platform_mass, rng.uniform(-0.05, 0.05, 3),
                        inertia(()))
