"""The checks of a design space's declaration (:meth:`pkmjax.synthesis.design.DesignSpace.create`):
bounds, free MDH entries, and the structure against its mobility class.  Every failure is a
ValueError that names the argument and what is allowed."""
from __future__ import annotations

import numpy as np

from pkmjax.collision.capsules import CollisionModel
from pkmjax.kinematics.mobility import MobilityClass, mobility_class
from pkmjax.model import robot as R
from pkmjax.model.couplings import PAIRWISE
from pkmjax.synthesis.chains import free_entries, parse_entry

__all__ = ["pair", "free_variables", "check_structure"]


def pair(v, what):
    """(lo, hi) floats of a bounds pair, finite with lo <= hi; a ValueError naming ``what``."""
    try:
        lo, hi = (float(x) for x in v)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: bounds must be a pair (lo, hi) of numbers, got {v!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
        raise ValueError(f"{what}: bounds must be finite with lo <= hi, got ({lo}, {hi})")
    return lo, hi


def free_variables(leg: R.LegChain, free) -> list:
    """[(name, lo, hi), ...] of the free MDH entries ``free`` (names with the catalogue's
    default bounds, or (name, lo, hi) triples) of the chain ``leg``."""
    n = leg.n_joints
    entries = []
    for f in free:
        if isinstance(f, str):
            nm, lo, hi = free_entries(f)[0]
        else:
            try:
                nm, lo, hi = f
            except (TypeError, ValueError):
                raise ValueError(f"free entry {f!r}: give a name like 'a2' or a triple "
                                 f"(name, lo, hi)") from None
            lo, hi = pair((lo, hi), f"free entry {nm!r}")
        _, j = parse_entry(nm)
        if not 1 <= j <= n:
            raise ValueError(f"free entry {nm!r}: the chain {leg.name!r} has joints 1..{n}")
        entries.append((nm, float(lo), float(hi)))
    names = [e[0] for e in entries]
    dup = sorted({x for x in names if names.count(x) > 1})
    if dup:
        raise ValueError(f"free entries given twice: {', '.join(dup)}")
    return entries


def check_structure(leg: R.LegChain, mobility: str, n_legs, base: str, platform: str,
                    collision) -> tuple[MobilityClass, int, object]:
    """(class, number of legs, collision model) of a structure after checking it against
    its mobility class: one leg per platform DoF with the class's joints per leg, pairwise
    couplings only for an even number of legs.  ``n_legs`` None: the class's; ``collision``
    "default": the self-collision checks, except for the planar class 2T1R."""
    n = leg.n_joints
    mc = mobility_class(mobility)
    n_legs = mc.legs if n_legs is None else n_legs
    # one actuated joint per leg drives the platform's DoF: as many legs as the class
    # has DoF, each with the class's joints (3T3R: six legs of six joints, so that the
    # paper's fitness solves square systems, eq. 2-4)
    lo_j, hi_j = mc.joints
    joints = f"{lo_j}" if lo_j == hi_j else f"{lo_j} to {hi_j}"
    if n_legs != mc.legs:
        raise ValueError(f"n_legs={n_legs}: a {mc.name} robot has {mc.legs} legs (one "
                         f"actuated joint each for the platform's {mc.legs} DoF)")
    if not lo_j <= n <= hi_j:
        raise ValueError(f"the leg chain {leg.name!r} has {n} joints: the legs of a "
                         f"{mc.name} robot have {joints} joints")
    for nm in (base, platform):
        if nm in PAIRWISE and n_legs % 2:
            raise ValueError(f"coupling {nm} places the legs in pairs: it needs an even "
                             f"number of legs, a {mc.name} robot has {n_legs}")
    if isinstance(collision, str) and collision == "default":
        # a planar robot's links lie in layers above one another, so links that cross in
        # the plane do not meet: no checks unless a model is given
        collision = None if mc.name == "2T1R" else CollisionModel()
    return mc, n_legs, collision
