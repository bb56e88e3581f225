"""Figures (matplotlib): a robot drawn in 3D (:mod:`~pkmjax.viz.robot`)."""
from pkmjax.viz import robot  # noqa: F401
