"""Symmetric parallel-robot structures: a leg chain, its base and platform couplings and its
actuated joint, alike in every leg, with as many legs as the class has DoF.

**Couplings per class** (the reference's filters, in pkmjax's coupling names,
:mod:`pkmjax.model.couplings`; the reference's platform types P1, P2, P3, P8, P9 are
pkmjax's P1, P5, P6, P8, P2):
  - 2T1R: G1 with P1 only (the plane is the base's);
  - 3T0R, 3T1R: no pairwise coupling;
  - 3T2R: G1-G4 or G9 with P1, P5, P6 or P8;
  - 3T3R: every type; the pairwise ones (G5-G8, P3, P4) need the six legs' even number.
**Spherical ends** make the axis of a coupling irrelevant: a leg that starts with a
spherical joint takes only G1 (and the pairwise G5), one that ends with one only P1 (and P3),
so structures that differ only there are counted once.

**Names** (:func:`robot_name`, read back by :func:`parse_robot_name`): the class, the number
of legs, the chain's name (:func:`pkmjax.structures.chains.chain_name`), the couplings and
the 1-based actuated joint, joined by ``_``: the Delta is ``3T0R_3_R-Rpa-Ro-Rpa-Ro_G2_P5_A1``.
"""
from __future__ import annotations

from typing import NamedTuple

from pkmjax.kinematics.mobility import mobility_class
from pkmjax.model.couplings import BASE_COUPLINGS, PAIRWISE, PLATFORM_COUPLINGS
from pkmjax.structures import chains as C
from pkmjax.structures.types import ChainStructure, EnumerationRules

__all__ = ["RobotStructure", "class_couplings", "robot_structures", "robot_name",
           "parse_robot_name"]


class RobotStructure(NamedTuple):
    """A symmetric parallel robot's structure.

    Attributes:
      mobility: the class name ("2T1R", ..., "3T3R").
      chain: every leg's :class:`ChainStructure`.
      base: the base coupling type ("G1".."G9").
      platform: the platform coupling type ("P1".."P6", "P8").
      actuated: the actuated joint of every leg (0-based).
    """
    mobility: str
    chain: ChainStructure
    base: str
    platform: str
    actuated: int


_CLASS_COUPLINGS = {
    "2T1R": (("G1",), ("P1",)),
    "3T0R": (None, None),
    "3T1R": (None, None),
    "3T2R": (("G1", "G2", "G3", "G4", "G9"), ("P1", "P5", "P6", "P8")),
    "3T3R": (None, None),
}


def class_couplings(cls: str, chain: ChainStructure | None = None):
    """The (base, platform) coupling pairs a class admits (module docstring), for ``chain``
    where given (its spherical ends)."""
    c = mobility_class(cls)
    bases, plfs = _CLASS_COUPLINGS[c.name]
    bases = tuple(BASE_COUPLINGS) if bases is None else bases
    plfs = tuple(PLATFORM_COUPLINGS) if plfs is None else plfs
    if c.legs % 2 or c.name in ("3T0R", "3T1R"):
        bases = tuple(b for b in bases if b not in PAIRWISE)
        plfs = tuple(p for p in plfs if p not in PAIRWISE)
    if chain is not None:
        kinds = C.joint_kinds(chain)
        if kinds.startswith("SSS"):
            bases = tuple(b for b in bases if b in ("G1", "G5"))
        if kinds.endswith("SSS"):
            plfs = tuple(p for p in plfs if p in ("P1", "P3"))
    return tuple((b, p) for b in bases for p in plfs)


def robot_structures(cls: str, chains, rules: EnumerationRules = EnumerationRules()):
    """Every symmetric robot structure of a class on the given leg chains: each chain with
    each coupling pair :func:`class_couplings` admits and each actuated joint
    :func:`pkmjax.structures.chains.actuation_candidates` allows.

    Args:
      cls: a class name.
      chains: leg chains of the class (e.g. :func:`pkmjax.structures.mobility.class_leg_chains`).
      rules: the enumeration's rules (the actuated joint's).

    Returns:
      a list of :class:`RobotStructure`.
    """
    c = mobility_class(cls)
    return [RobotStructure(c.name, ch, b, p, a) for ch in chains
            for b, p in class_couplings(c.name, ch) for a in C.actuation_candidates(ch, rules)]


def robot_name(robot: RobotStructure) -> str:
    """The readable, reversible name (module docstring)."""
    legs = mobility_class(robot.mobility).legs
    return (f"{robot.mobility}_{legs}_{C.chain_name(robot.chain)}_{robot.base}_"
            f"{robot.platform}_A{robot.actuated + 1}")


def parse_robot_name(name: str) -> RobotStructure:
    """The structure a :func:`robot_name` names; a ValueError saying the form otherwise."""
    parts = name.split("_")
    form = ("expected CLASS_LEGS_CHAIN_BASE_PLATFORM_A<joint>, e.g. "
            "3T0R_3_R-Rpa-Ro-Rpa-Ro_G2_P5_A1")
    if len(parts) != 6 or not parts[5].startswith("A") or not parts[5][1:].isdigit():
        raise ValueError(f"robot name {name!r}: {form}")
    cls, legs, chain, base, plf, act = parts
    c = mobility_class(cls)
    if legs != str(c.legs):
        raise ValueError(f"robot name {name!r}: a {c.name} robot has {c.legs} legs, not {legs}")
    if base not in BASE_COUPLINGS or plf not in PLATFORM_COUPLINGS:
        raise ValueError(f"robot name {name!r}: unknown coupling {base!r} or {plf!r}; {form}")
    return RobotStructure(c.name, C.parse_chain_name(chain), base, plf, int(act[1:]) - 1)
