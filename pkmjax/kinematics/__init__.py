"""Kinematics (paper Sec. 2.1): the legs' serial chains (:mod:`~pkmjax.kinematics.legs`), the
full kinematic constraints and their Jacobians (:mod:`~pkmjax.kinematics.closure`), inverse
kinematics at poses (:mod:`~pkmjax.kinematics.ik`) and along trajectories
(:mod:`~pkmjax.kinematics.ik_trajectory`)."""
from pkmjax.kinematics import closure, ik, ik_trajectory, legs  # noqa: F401
