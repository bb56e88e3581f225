"""The leg-chain catalogue of design spaces: ready chains with their actuated joint and the
MDH entries that are free by default (the paper's four chains, 6-RUS, 6-PUS, 6-UPS, and the
lower-mobility legs of the Delta, Tsai's 3-UPU, the planar 3-RRR and 3-RPR and the 5-RPUR,
with their class and couplings), by the names
:meth:`pkmjax.synthesis.design.DesignSpace.create` and the synthesis files accept."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pkmjax.model import leg_chains as LC
from pkmjax.model import lower_mobility as LM
from pkmjax.model import robot as R

__all__ = ["ChainEntry", "LEG_CATALOGUE", "DH_COLUMNS", "LENGTH_COLUMNS", "parse_entry", "free_entries"]

PI = np.pi


class ChainEntry(NamedTuple):
    """A leg chain of the catalogue: its MDH table (fixed values), actuated joint (0-based),
    the entries that are free by default with their bounds, and the mobility class and
    base and platform couplings (:mod:`pkmjax.model.couplings`) a design space of it takes
    by default."""
    chain: R.LegChain
    actuated: int
    free: tuple
    description: str
    mobility: str = "3T3R"
    base: str = "G1"
    platform: str = "P1"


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
    # lower mobility: the legs of pkmjax.model.lower_mobility's robots (their oracles), on
    # the couplings that give each its class
    "RUU": ChainEntry(LM.delta_leg(), 0, (("a2", 0.05, 1.0), ("a4", 0.05, 1.0)),
                      "Delta leg (3T0R): actuated crank R, elbow U, platform U (the "
                      "parallelogram as two parallel U joints)", "3T0R", "G2", "P5"),
    "UPU": ChainEntry(LM.upu_leg(), 2, (),
                      "Tsai's translational leg (3T0R): U, actuated prismatic leg, U",
                      "3T0R", "G2", "P5"),
    "RRR": ChainEntry(R.LegChain("RRR", ("R",) * 3, alpha=(0.0,) * 3, a=(0.0, 0.5, 0.5),
                                 theta=(0.0,) * 3, d=(0.0,) * 3), 0,
                      (("a2", 0.05, 1.0), ("a3", 0.05, 1.0)),
                      "planar leg (2T1R): actuated base R, elbow R, platform R",
                      "2T1R", "G1", "P1"),
    "RPR": ChainEntry(LM.rpr_leg(), 1, (),
                      "planar leg (2T1R): base R, actuated prismatic leg, platform R",
                      "2T1R", "G1", "P1"),
    "RRRRR": ChainEntry(R.LegChain("RRRRR", ("R",) * 5, alpha=(0.0, 0.0, 0.0, -PI / 2, 0.0),
                                   a=(0.0, 0.3, 0.4, 0.0, 0.1), theta=(0.0,) * 5,
                                   d=(0.0,) * 5), 0,
                        (("a2", 0.05, 1.0), ("a3", 0.05, 1.0), ("a5", 0.0, 0.5)),
                        "3T1R leg: actuated crank and two more R about a radial axis, then "
                        "two R about the vertical (their axes stay vertical while the "
                        "platform only turns about z)", "3T1R", "G3", "P1"),
    "RPUR": ChainEntry(LM.rpur_leg(), 1, (("a5", 0.05, 1.0),),
                       "3T2R leg: base R, actuated prismatic joint, U, platform R (the "
                       "5-RPUR)", "3T2R", "G9", "P8"),
}
