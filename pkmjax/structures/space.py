"""The design space of an enumerated robot structure: any structure of
:mod:`pkmjax.structures.robots`, by itself or by its name, as a
:class:`~pkmjax.synthesis.design.DesignSpace` that :class:`~pkmjax.synthesis.problem.Problem`,
the optimisers and the synthesis files take (``[robot] structure = "..."``).

The space's variables are the structure's free MDH entries
(:func:`pkmjax.structures.chains.free_entries`, with the catalogue's default bounds: angles
in [-pi, pi], lengths in [-1, 1] times p_scale) and the couplings' radii and parameters; its
class, couplings and actuated joint are the structure's.  Each space is its own compiled
program (the structure is static in it).
"""
from __future__ import annotations

from pkmjax.structures import chains as C
from pkmjax.structures.robots import RobotStructure, parse_robot_name, robot_name
from pkmjax.synthesis.design import DesignSpace

__all__ = ["robot_structure", "design_space"]


def robot_structure(structure: RobotStructure | str) -> RobotStructure:
    """The structure itself, or the one its name (:func:`~pkmjax.structures.robots.robot_name`)
    names."""
    if isinstance(structure, RobotStructure):
        return structure
    if isinstance(structure, str):
        return parse_robot_name(structure)
    raise TypeError(f"expected a RobotStructure or its name, got {structure!r}")


def design_space(structure: RobotStructure | str, **kwargs) -> DesignSpace:
    """A design space of the robot structure.

    Args:
      structure: a :class:`~pkmjax.structures.robots.RobotStructure` or its name, e.g.
        ``"3T0R_3_R-Rpa-Ro-Rpa-Ro_G2_P5_A1"``.
      **kwargs: further :meth:`DesignSpace.create` arguments (``r_base``, ``r_plf``,
        ``p_scale``, ``free`` bounds, ``collision``, ...); ``mobility``, ``base``,
        ``platform`` and ``actuated`` are the structure's and may only repeat them.

    Returns:
      a validated :class:`DesignSpace`.

    Example:
      >>> space = design_space("3T0R_3_R-Rpa-Ro-Rpa-Ro_G2_P5_A1", p_scale=None,
      ...                      free=[("a2", 0.15, 0.6), ("a4", 0.3, 1.0)])
    """
    s = robot_structure(structure)
    own = dict(mobility=s.mobility, base=s.base, platform=s.platform, actuated=s.actuated)
    for k, v in own.items():
        if k in kwargs and kwargs[k] != v:
            raise ValueError(f"structure {robot_name(s)} has {k} {v!r}; got {kwargs[k]!r}")
        kwargs.pop(k, None)
    free = C.free_entries(s.chain)
    given = kwargs.pop("free", None)
    if given is not None:
        names = {f if isinstance(f, str) else f[0] for f in given}
        if names != set(free):
            raise ValueError(f"structure {robot_name(s)}: free {sorted(names)} must be the "
                             f"structure's free entries {list(free)} (bounds may change; "
                             f"another set of free entries is another structure)")
        free = given
    chain = C.leg_chain(s.chain, {e: 0.0 for e in C.free_entries(s.chain)})
    kwargs.setdefault("name", robot_name(s))
    kwargs.setdefault("label", f"{C.short_name(s.chain)} ({C.chain_name(s.chain)})")
    return DesignSpace.create(chain, free=free, **own, **kwargs)

