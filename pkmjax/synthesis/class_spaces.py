"""Example design spaces of lower-mobility robots (:class:`~pkmjax.synthesis.mobility.ClassSpace`):
the Delta (3T0R, with the base's height as a variable), the four-legged Schoenflies robot
(3T1R, legs of two chains), the 5-RPUR (3T2R) and the planar 3-RPR (2T1R), each over a few
physical parameters, with the paper scenario's joint limits and mass model.  Symmetric
structures can also be written as a :class:`~pkmjax.synthesis.design.DesignSpace` of a
catalogue chain (``DesignSpace.create("RUU")``)."""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from pkmjax.model import lower_mobility as LM
from pkmjax.model import mass
from pkmjax.synthesis.mobility import ClassSpace
from pkmjax.task.scenario import get_scenario

__all__ = ["delta_space", "planar_rpr_space", "schoenflies_space", "rpur_space"]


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
