"""The tube classes of a cross-section design and how a synthesis chooses them: the design
space of the tubes (:class:`SectionSpace`: which links share a tube, the bounds of outer
diameter and wall), the map from unit coordinates to admissible tubes, the mode of the
synthesis (:class:`SectionDesign`, a :class:`~pkmjax.synthesis.design.DesignSpace` field)
and a robot with given tubes.  The section model and its optimisation:
:mod:`pkmjax.sections.tubes`.
"""
from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from pkmjax.model import mass as M
from pkmjax.model.robot import ParallelRobot

__all__ = ["SectionSpace", "per_joint_classes", "single_class", "tube_properties",
           "sections_from_unit", "SectionDesign", "joint_tubes", "with_tubes"]


class SectionSpace(NamedTuple):
    """Which links share a tube and the admissible tubes (SI units).

    Attributes:
      link_class: per joint index j of the legs, the class of link j (0 .. C-1); every leg's
        link j is in the same class.
      class_names: a name per class.
      diameter: (lowest, highest) outer diameter D [m].
      wall: (thinnest, thickest) wall t [m]; besides, t <= D / 4 (wall at most half the
        radius), so the thinnest wall must fit the smallest diameter.
      safety_factor: the stress limit is yield_strength / safety_factor.
    """
    link_class: tuple
    class_names: tuple
    diameter: tuple = (10e-3, 80e-3)
    wall: tuple = (0.5e-3, 8e-3)
    safety_factor: float = 1.0

    @property
    def n_classes(self) -> int:
        return len(self.class_names)

    def validate(self, n_joints: int) -> "SectionSpace":
        if len(self.link_class) != n_joints:
            raise ValueError(f"link_class needs one class per joint ({n_joints}), got "
                             f"{len(self.link_class)}")
        if sorted(set(self.link_class)) != list(range(self.n_classes)):
            raise ValueError(f"link_class must use every class 0..{self.n_classes - 1}, got "
                             f"{self.link_class}")
        (d0, d1), (t0, t1) = self.diameter, self.wall
        if not (0 < d0 <= d1 and 0 < t0 <= t1 and t0 <= d0 / 4):
            raise ValueError(f"bounds need 0 < D_min <= D_max, 0 < t_min <= t_max and t_min "
                             f"<= D_min / 4, got diameter {self.diameter}, wall {self.wall}")
        if not self.safety_factor >= 1.0:
            raise ValueError(f"safety_factor must be >= 1, got {self.safety_factor}")
        return self


def per_joint_classes(n_joints: int, **bounds) -> SectionSpace:
    """A class per joint index of the legs (link j of every leg shares a tube)."""
    return SectionSpace(tuple(range(n_joints)), tuple(f"link{j + 1}" for j in range(n_joints)),
                        **bounds).validate(n_joints)


def single_class(n_joints: int, **bounds) -> SectionSpace:
    """One tube for every link (the paper's choice, with the tube as a variable)."""
    return SectionSpace((0,) * n_joints, ("tube",), **bounds).validate(n_joints)


def tube_properties(D, t):
    """Area A0, section modulus W (eq. 29) and s = R^2 + r_i^2 of tubes of outer diameter D
    and wall t (any shape)."""
    A0, W = M.tube_section(M.PUBLISHED, D, t)  # the mass model's constants are not used
    return A0, W, (D / 2) ** 2 + (D / 2 - t) ** 2


def sections_from_unit(space: SectionSpace, u):
    """Tubes (C, 2) = (D, t) per class from unit coordinates u (C, 2) in [0, 1]: D spans its
    bounds, t spans [t_min, min(t_max, D / 4)] (so every u is an admissible tube)."""
    (d0, d1), (t0, t1) = space.diameter, space.wall
    u = jnp.clip(u, 0.0, 1.0)
    Dm = d0 + u[..., 0] * (d1 - d0)
    tm = t0 + u[..., 1] * (jnp.minimum(t1, Dm / 4) - t0)
    return jnp.stack([Dm, tm], -1)


class SectionDesign(NamedTuple):
    """How a synthesis chooses the link tubes (a :class:`~pkmjax.synthesis.design.DesignSpace` field).

    Attributes:
      space: the tube classes and bounds (:class:`SectionSpace`).
      mode: 'nested': every design that reaches the stress stage (stage 10) gets the tubes
        of :func:`optimise_sections` for its motion, and its stages 10 onwards, objective
        and limits are those of the robot with these tubes; 'joint': each class's outer
        diameter and wall are variables of the design (appended to its vector), optimised
        by the outer optimiser with the rest.
      objective: what the inner optimisation minimises, 'energy' or 'mass' (nested).
      steps: its barrier steps (nested).
      peaks: the peak samples per link and criterion it works on, or None for every
        sample (nested; :func:`optimise_sections`).
    """
    space: SectionSpace
    mode: str = "nested"
    objective: str = "energy"
    steps: int = 60
    peaks: int | None = 8

    def validate(self, n_joints: int) -> "SectionDesign":
        if self.mode not in ("nested", "joint"):
            raise ValueError(f"SectionDesign.mode must be 'nested' or 'joint', got "
                             f"{self.mode!r}")
        if self.objective not in ("energy", "mass"):
            raise ValueError(f"SectionDesign.objective must be 'energy' or 'mass', got "
                             f"{self.objective!r}")
        if not (isinstance(self.steps, int) and self.steps >= 1):
            raise ValueError(f"SectionDesign.steps must be an int >= 1, got {self.steps!r}")
        if self.peaks is not None and not (isinstance(self.peaks, int) and self.peaks >= 1):
            raise ValueError(f"SectionDesign.peaks must be None or an int >= 1, got "
                             f"{self.peaks!r}")
        self.space.validate(n_joints)
        return self


def joint_tubes(space: SectionSpace, tubes):
    """Per joint index: (diameter (n,), wall (n,)) [m] of the class tubes (C, 2)."""
    cls = jnp.asarray(space.link_class)
    return tubes[cls, 0], tubes[cls, 1]


def with_tubes(robot: ParallelRobot, space: SectionSpace, tubes,
               mm: M.MassModel = M.PUBLISHED) -> ParallelRobot:
    """``robot`` with its links' inertia those of the tubes (C, 2) of their classes (and the
    mass model's joint housings, :func:`pkmjax.model.mass.link_inertia`)."""
    lm, lc, li = M.link_inertia(robot, mm, *joint_tubes(space, tubes))
    return robot.replace(link_mass=lm, link_com=lc, link_inertia=li)


