"""Structural synthesis: the structures of leg chains (:mod:`~pkmjax.structures.types`),
their enumeration, canonical form and names (:mod:`~pkmjax.structures.chains`) and the
numerical check of the degrees of freedom a leg gives its platform
(:mod:`~pkmjax.structures.mobility`) and the symmetric robots built on them
(:mod:`~pkmjax.structures.robots`), each a design space of its own
(:mod:`~pkmjax.structures.space`) or a code in its class's family, one design space for
every structure of a class and leg length (:mod:`~pkmjax.structures.family`), and the
synthesis of many structures at once (:mod:`~pkmjax.structures.sweep`)."""
from pkmjax.structures import chains, family, mobility, robots, space, sweep, types  # noqa: F401
