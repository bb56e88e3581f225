"""Structural synthesis: the structures of leg chains (:mod:`~pkmjax.structures.types`),
their enumeration, canonical form and names (:mod:`~pkmjax.structures.chains`) and the
numerical check of the degrees of freedom a leg gives its platform
(:mod:`~pkmjax.structures.mobility`)."""
from pkmjax.structures import chains, types  # noqa: F401
