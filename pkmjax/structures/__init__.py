"""Structural synthesis: the structures of leg chains (:mod:`~pkmjax.structures.types`),
their enumeration, canonical form and names (:mod:`~pkmjax.structures.chains`) and the
numerical check of the degrees of freedom a leg gives its platform
(:mod:`~pkmjax.structures.mobility`) and the symmetric robots built on them
(:mod:`~pkmjax.structures.robots`), each a design space of its own
(:mod:`~pkmjax.structures.space`)."""
from pkmjax.structures import chains, mobility, robots, space, types  # noqa: F401
