"""The leg-chain catalogue of design spaces: ready chains with their actuated joint and the
MDH entries that are free by default (the paper's four chains, 6-RUS, 6-PUS, 6-UPS), by the
names :meth:`pkmjax.synthesis.design.DesignSpace.create` and the synthesis files accept."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pkmjax.model import leg_chains as LC
from pkmjax.model import robot as R

__all__ = ["ChainEntry", "LEG_CATALOGUE", "DH_COLUMNS", "LENGTH_COLUMNS", "parse_entry", "free_entries"]

PI = np.pi


class ChainEntry(NamedTuple):
    """A leg chain of the catalogue: its MDH table (fixed values), actuated joint (0-based),
    and the entries that are free by default with their bounds."""
    chain: R.LegChain
    actuated: int
    free: tuple
    description: str


_ANG, _LEN = (-PI, PI), (-1.0, 1.0)


DH_COLUMNS = ("alpha", "a", "theta", "d")
LENGTH_COLUMNS = ("a", "d")


def parse_entry(name: str):
    """('a', 3) for 'a3': MDH column and 1-based joint number; a ValueError otherwise."""
    for col in sorted(DH_COLUMNS, key=len, reverse=True):
        if name.startswith(col) and name[len(col):].isdigit():
            return col, int(name[len(col):])
    raise ValueError(f"free MDH entry {name!r}: expected a column ({', '.join(DH_COLUMNS)}) "
                     f"followed by a 1-based joint number, e.g. 'a2' or 'alpha3'")


def free_entries(*names):
    """(name, lo, hi) of free MDH entries with the default bounds: angles [-pi, pi], lengths
    [-1, 1] (in units of p_scale)."""
    return tuple((n, *(_ANG if n.startswith(("alpha", "theta")) else _LEN)) for n in names)


_PAPER = ("alpha2", "alpha3", "alpha4", "a2", "a3", "a4", "d2", "d3", "d4")
_U = dict(alpha=(0.0, 0.0, PI / 2, 0.0, PI / 2, PI / 2))  # joints 2 and 3 form a U joint
LEG_CATALOGUE = {
    "PRRS": ChainEntry(LC.leg_S6PRRRRR6V2(), 0, free_entries("theta1", *_PAPER),
                       "paper robot I: P, three R, spherical joint (4-6)"),
    "PRRRRR": ChainEntry(LC.leg_S6PRRRRR6(), 0, free_entries("theta1", *_PAPER, "a5", "d5", "a6"),
                         "paper robot II: P and five R"),
    "RRRS": ChainEntry(LC.leg_S6RRRRRR10V3(), 0, free_entries(*_PAPER),
                       "paper robot III: three R, spherical joint (4-6)"),
    "RRRRRR": ChainEntry(LC.leg_S6RRRRRR10(), 0, free_entries(*_PAPER, "a5", "d5", "a6"),
                         "paper robot IV: six R"),
    "RUS": ChainEntry(LC.leg_S6RRRRRR10V3().replace(name="RUS", kinds="RUUSSS", **_U), 0,
                      free_entries("alpha2", "a2", "d2", "alpha4", "a4", "d4"),
                      "actuated crank R, universal joint (2-3), spherical joint (4-6)"),
    "PUS": ChainEntry(LC.leg_S6PRRRRR6V2().replace(name="PUS", kinds="PUUSSS", **_U), 0,
                      free_entries("theta1", "alpha2", "a2", "d2", "alpha4", "a4", "d4"),
                      "actuated linear guide P, universal joint (2-3), spherical joint (4-6)"),
    "UPS": ChainEntry(LC.leg_UPS(), 2, (),
                      "Gough-Stewart leg: universal joint, actuated prismatic leg, spherical"),
}
