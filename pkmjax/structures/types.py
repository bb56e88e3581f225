"""Data types of structural synthesis: the structure of a leg chain (its joint types and which
modified-DH entries are zero, a right angle or free) and the rules its enumeration follows.

A structure says what kind of mechanism a leg is, not its dimensions: "the second axis is
perpendicular to the first and meets it" (alpha_2 = 90, a_2 = 0), "the third axis is parallel
to the second at some distance" (alpha_3 = 0, a_3 free).  The dimensions, the entries that are
free, are what dimensional synthesis chooses.  MDH convention of :mod:`pkmjax.model.robot`:
``T_{j-1,j} = Rx(alpha_j) Tx(a_j) Rz(theta_j) Tz(d_j)``, frame 0 the base coupling frame.
"""
from __future__ import annotations

from typing import NamedTuple

__all__ = ["ANGLES", "LENGTHS", "JointStructure", "ChainStructure", "EnumerationRules"]

ANGLES = ("0", "90", "free")
"""Structural values of an angle entry (alpha, and theta of a prismatic joint): 0 (parallel
axes; 180 degrees is the same structure with the next joint's variable negated), 90 (a right
angle; -90 likewise) or free (a general angle, a design variable)."""
LENGTHS = ("0", "free")
"""Structural values of a length entry (a, and d of a revolute joint): 0 or free."""


class JointStructure(NamedTuple):
    """Joint j of a leg chain: its type and the structural values of its MDH entries.

    Attributes:
      type: "R" (revolute) or "P" (prismatic).
      alpha: angle between this joint's axis z_j and the previous one z_{j-1} about their
        common normal x_{j-1} (:data:`ANGLES`).
      a: length of that common normal (:data:`LENGTHS`): 0 where the axes meet.
      theta: a prismatic joint's turn of x_j about its axis (:data:`ANGLES`); "0" for a
        revolute joint, whose theta is the joint variable.
      d: a revolute joint's offset along its axis (:data:`LENGTHS`); "0" for a prismatic
        joint, whose d is the joint variable.
    """
    type: str
    alpha: str = "0"
    a: str = "0"
    theta: str = "0"
    d: str = "0"


class ChainStructure(NamedTuple):
    """The structure of a serial leg chain: one :class:`JointStructure` per joint, from the base.

    Names and derived properties are functions of :mod:`pkmjax.structures.chains`
    (:func:`~pkmjax.structures.chains.chain_name`, :func:`~pkmjax.structures.chains.joint_kinds`).
    """
    joints: tuple

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def types(self) -> str:
        """The joint types, e.g. ``"RRPRRR"``."""
        return "".join(j.type for j in self.joints)


class EnumerationRules(NamedTuple):
    """What an enumerated leg chain may be (the reference toolbox's rules as defaults).

    Attributes:
      max_prismatic: most prismatic joints per chain; a chain's prismatic joint is its
        actuated one.
      prismatic_within: the actuated prismatic joint is one of the first this many joints.
      revolute_within: in a chain without a prismatic joint, the actuated revolute joint is
        one of the first this many joints, and no part of a universal or spherical joint.
      zero_lengths: where a length (a, or d of a revolute joint) may be 0 by choice:
        ``"joints"`` only inside a universal or spherical joint (the reference's general
        chains, whose lengths are free, and their variants with U and S joints), ``"all"``
        anywhere (every special case of the general chains).  Where the conventions or
        the isomorphism rules fix a length at 0 it is 0 in both.
    """
    max_prismatic: int = 1
    prismatic_within: int = 3
    revolute_within: int = 2
    zero_lengths: str = "joints"
