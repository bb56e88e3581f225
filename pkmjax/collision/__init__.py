"""Collisions: distances between capsules, boxes and cylinders (:mod:`~pkmjax.collision.distance`)
and the capsule model of a design (:mod:`~pkmjax.collision.capsules`)."""
from pkmjax.collision import capsules, distance  # noqa: F401
