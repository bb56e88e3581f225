"""Kinematics (paper Sec. 2.1): the legs' serial chains (:mod:`~pkmjax.kinematics.legs`), the
full kinematic constraints and their Jacobians (:mod:`~pkmjax.kinematics.closure`), inverse
kinematics at poses (:mod:`~pkmjax.kinematics.ik`) and along trajectories
(:mod:`~pkmjax.kinematics.ik_trajectory`), and the mobility classes with their differential
kinematics on fewer than six platform coordinates (:mod:`~pkmjax.kinematics.mobility`) and
their IK (:mod:`~pkmjax.kinematics.mobility_ik`)."""
from pkmjax.kinematics import closure, ik, ik_trajectory, legs, mobility, mobility_ik  # noqa: F401
