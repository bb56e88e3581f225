"""Enumerated robot structures as data of one compiled program: the
:class:`~pkmjax.synthesis.family.FamilySpace` of a class and leg length, and each
structure's code in it.

``structure_family("3T0R", 5)`` is one design space for every 3T0R structure with five
joints per leg: its couplings are all the class admits (:func:`~pkmjax.structures.robots.class_couplings`),
its slides may sit where the enumeration rules allow one, so the family, and its
compiled fitness, depend only on the class, the leg length, the rules and the shared
settings, never on which structures a sweep holds.  :func:`structure_code` is a structure's
code in it, :func:`family_design` a structure's own design (the
:func:`~pkmjax.structures.space.design_space` variables) as a family design vector::

    family = structure_family("3T0R", 5, p_scale=None, r_base=(0.1, 0.4))
    codes = np.stack([structure_code(family, s) for s in structures])
    fitness = class_fitness(family, task)           # one program for all of them
    f, diag = fitness(family.design(codes[k], u_own))
"""
from __future__ import annotations

import numpy as np

from pkmjax.kinematics.mobility import mobility_class
from pkmjax.model.couplings import base_coupling, platform_coupling
from pkmjax.structures import chains as C
from pkmjax.structures.robots import RobotStructure, class_couplings, robot_name
from pkmjax.structures.space import robot_structure
from pkmjax.structures.types import EnumerationRules
from pkmjax.synthesis.chains import DH_COLUMNS
from pkmjax.synthesis.family import FamilySpace

__all__ = ["structure_family", "structure_code", "family_design"]


def structure_family(cls: str, n_joints: int, rules: EnumerationRules = EnumerationRules(),
                     **settings) -> FamilySpace:
    """The family of every ``cls`` structure with ``n_joints`` joints per leg.

    Args:
      cls: the class name.
      n_joints: joints per leg.
      rules: the enumeration rules (where a slide may be: ``prismatic_within``).
      **settings: the shared design-space settings (:meth:`FamilySpace.create`), as
        :func:`~pkmjax.structures.space.design_space` takes them.
    """
    c = mobility_class(cls)
    pairs = class_couplings(c.name)
    bases = tuple(dict.fromkeys(b for b, _ in pairs))
    plfs = tuple(dict.fromkeys(p for _, p in pairs))
    may_slide = tuple(j < rules.prismatic_within and rules.max_prismatic > 0
                      for j in range(n_joints))
    return FamilySpace.create(c.name, n_joints, bases, plfs, may_slide, **settings)


def structure_code(family: FamilySpace, structure: RobotStructure | str) -> np.ndarray:
    """The code (C,) of a structure (or its name) in the family: a ValueError where the
    structure is not one of the family's (class, leg length, couplings, slides)."""
    s = robot_structure(structure)
    name = robot_name(s)
    ch, n = s.chain, family.n_joints
    if s.mobility != family.mobility or ch.n_joints != n:
        raise ValueError(f"{name} is not a structure of the {family.label}")
    if s.base not in family.base_types or s.platform not in family.platform_types:
        raise ValueError(f"{name}: the {family.label} has no coupling {s.base} / {s.platform}")
    types = ch.types
    for j, t in enumerate(types):
        if t == "P" and not family.may_slide[j]:
            raise ValueError(f"{name}: joint {j + 1} slides, which the {family.label} "
                             f"leaves out (prismatic joints: {family.may_slide})")
    kinds = C.joint_kinds(ch)
    flag = lambda cond: np.array([float(v) for v in cond])
    free = [getattr(j, col) == "free" for j in ch.joints for col in DH_COLUMNS]
    right = [getattr(j, col) == "90" for j in ch.joints for col in DH_COLUMNS]
    parts = [flag(t == "P" for t in types), flag(j == s.actuated for j in range(n)),
             flag(k == "U" for k in kinds), flag(k == "S" for k in kinds),
             flag(free), flag(right),
             flag(b == s.base for b in family.base_types),
             flag(p == s.platform for p in family.platform_types)]
    return np.concatenate(parts)


def family_design(family: FamilySpace, structure: RobotStructure | str, u_own):
    """The family design vector (..., n_dims) of a structure's own normalised design
    u_own (..., d) (:func:`~pkmjax.structures.space.design_space`'s variables; a
    ValueError where d is not that space's size)."""
    s = robot_structure(structure)
    d = (int(family.template.p_scale is not None) + 2 + len(base_coupling(s.base).parameters)
         + len(platform_coupling(s.platform).parameters) + len(C.free_entries(s.chain)))
    if np.shape(u_own)[-1] != d:
        raise ValueError(f"{robot_name(s)} has {d} design variables, got {np.shape(u_own)[-1]}")
    return family.design(structure_code(family, s), u_own)

