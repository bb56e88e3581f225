"""The leg chains of the paper's robots and of the Gough-Stewart platform, in modified DH
form with their structural values (the reference toolbox's names: S6PRRRRR6 for robot II,
S6PRRRRR6V2 for robot I, S6RRRRRR10 for robot IV, S6RRRRRR10V3 for robot III); the design
catalogue built on them is :data:`pkmjax.synthesis.chains.LEG_CATALOGUE`."""
from __future__ import annotations

import numpy as np

from pkmjax.model.robot import LegChain

__all__ = ["leg_S6PRRRRR6", "leg_S6PRRRRR6V2", "leg_S6RRRRRR10", "leg_S6RRRRRR10V3", "leg_UPS",
           "LEG_CHAINS"]


def _chain(name, types, alpha=None, a=None, theta=None, d=None, kinds=None):
    n = len(types)
    z = (0.0,) * n
    return LegChain(name, tuple(types), tuple(alpha or z), tuple(a or z), tuple(theta or z),
                    tuple(d or z), kinds=kinds)


def leg_S6PRRRRR6(theta1=0.0, alpha=(0, 0, 0, 0), a=(0, 0, 0, 0, 0), d=(0, 0, 0, 0)):
    """Robot II leg: P (alpha1 = 0, a1 = 0, theta1 free, d1 = q1) then five R, alpha5 = alpha6 = pi/2.

    alpha = (alpha2, alpha3, alpha4, -), a = (a2, a3, a4, a5, a6), d = (d2, d3, d4, d5)."""
    al = (0.0, alpha[0], alpha[1], alpha[2], np.pi / 2, np.pi / 2)
    aa = (0.0, a[0], a[1], a[2], a[3], a[4])
    dd = (0.0, d[0], d[1], d[2], d[3], 0.0)
    return _chain("S6PRRRRR6", "PRRRRR", al, aa, (theta1, 0, 0, 0, 0, 0), dd)


def leg_S6PRRRRR6V2(theta1=0.0, alpha=(0, 0, 0), a=(0, 0, 0), d=(0, 0, 0)):
    """Robot I leg (6-PRRS): as S6PRRRRR6 with a5 = d5 = a6 = d6 = 0 (joints 4-6 spherical)."""
    c = leg_S6PRRRRR6(theta1, tuple(alpha) + (0,), tuple(a) + (0, 0), tuple(d) + (0,))
    return c.replace(name="S6PRRRRR6V2", kinds="PRRSSS")


def leg_S6RRRRRR10(alpha=(0, 0, 0), a=(0, 0, 0, 0, 0), d=(0, 0, 0, 0)):
    """Robot IV leg: six R, alpha1 = a1 = d1 = 0, alpha5 = alpha6 = pi/2."""
    al = (0.0, alpha[0], alpha[1], alpha[2], np.pi / 2, np.pi / 2)
    aa = (0.0, a[0], a[1], a[2], a[3], a[4])
    dd = (0.0, d[0], d[1], d[2], d[3], 0.0)
    return _chain("S6RRRRRR10", "RRRRRR", al, aa, None, dd)


def leg_S6RRRRRR10V3(alpha=(0, 0, 0), a=(0, 0, 0), d=(0, 0, 0)):
    """Robot III leg (6-RRRS): as S6RRRRRR10 with a5 = d5 = a6 = d6 = 0."""
    c = leg_S6RRRRRR10(alpha, tuple(a) + (0, 0), tuple(d) + (0,))
    return c.replace(name="S6RRRRRR10V3", kinds="RRRSSS")


def leg_UPS():
    """Gough-Stewart leg: universal joint (two R), prismatic leg, spherical joint (three R).

    Joint 3 (prismatic) moves frame 3 along the leg axis z3, so q3 is the leg length from the
    universal-joint centre to the spherical-joint centre."""
    al = (0.0, np.pi / 2, np.pi / 2, 0.0, np.pi / 2, np.pi / 2)
    th = (0.0, np.pi / 2, 0.0, 0.0, np.pi / 2, np.pi / 2)
    return _chain("UPS", "RRPRRR", al, None, th, None, kinds="UUPSSS")


LEG_CHAINS = {
    "S6PRRRRR6": leg_S6PRRRRR6,
    "S6PRRRRR6V2": leg_S6PRRRRR6V2,
    "S6RRRRRR10": leg_S6RRRRRR10,
    "S6RRRRRR10V3": leg_S6RRRRRR10V3,
    "UPS": leg_UPS,
}
