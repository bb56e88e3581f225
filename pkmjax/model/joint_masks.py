"""Reading a robot's joint structure whether it is static (joint types, actuated joint
and kinds of :class:`~pkmjax.model.robot.ParallelRobot`) or traced data
(:class:`~pkmjax.model.robot.JointMasks`, :mod:`pkmjax.synthesis.family`)."""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from pkmjax.model.robot import JOINT_KINDS, ParallelRobot

__all__ = ["actuated_values", "joint_kind_masks"]


def actuated_values(robot: ParallelRobot, v, joint_axis: int = -1):
    """Each leg's actuated-joint entry of ``v``, whose axes ``joint_axis - 1`` and
    ``joint_axis`` are legs and joints (e.g. qd (..., m, n) -> (..., m); a Jacobian
    (..., m, n, k) with ``joint_axis=-2`` -> (..., m, k)).  With :attr:`joint_masks` the
    entry is selected by the traced mask (exactly: the other joints' values do not enter,
    even where they are not finite)."""
    v = jnp.asarray(v)
    ax = joint_axis % v.ndim
    if robot.joint_masks is None:
        idx = (slice(None),) * (ax - 1) + (jnp.arange(robot.n_legs), jnp.asarray(robot.actuated))
        return v[idx]
    # a gather at each leg's masked joint: exact, whatever the other joints hold
    act = jnp.argmax(jnp.asarray(robot.joint_masks.actuated) > 0, axis=-1)  # (m,)
    idx = act.reshape(act.shape + (1,) * (v.ndim - ax))
    idx = jnp.broadcast_to(idx, v.shape[:ax] + (1,) + v.shape[ax + 1:])
    return jnp.squeeze(jnp.take_along_axis(v, idx, axis=ax), axis=ax)


def joint_kind_masks(robot: ParallelRobot, dtype=float):
    """(R, P, U, S) masks (m, n) of the joint kinds (:data:`JOINT_KINDS`): numpy arrays of the
    static structure, or jax arrays of the traced :attr:`ParallelRobot.joint_masks`."""
    jm = robot.joint_masks
    if jm is None:
        kinds = np.array([list(k) for k in robot.kinds])
        return tuple((kinds == k).astype(dtype) for k in JOINT_KINDS)
    p, u, s = jm.prismatic, jm.universal, jm.spherical
    return 1.0 - p - u - s, p, u, s
