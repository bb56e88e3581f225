"""The inverse dynamics as a linear map of the inertial parameters (regressor form).

For a fixed motion (joint and platform trajectories), the actuator forces, the cut wrenches
of every joint and the drive power of the unified inverse dynamics (eq. 9-19) are linear in
the inertial parameters of the bodies when these are written about the joint origins
(Khalil & Dombre, "Modeling, Identification and Control of Robots", ch. 12):

    pi = [m, h_x, h_y, h_z, I_xx, I_xy, I_xz, I_yy, I_yz, I_zz]

with m the mass, h = m c the first moment (c: centre of mass) and I the inertia about the
origin of the body's frame (joint frame j for link j of a leg, P for the platform).  So

    y(pi) = Y pi,        y in {tau_a, joint forces, joint moments, power}

and a new set of inertial parameters costs one small product per sample, not a new
Newton-Euler pass: the basis of link cross-section design (:mod:`pkmjax.sections.tubes`).

The columns of Y are directional derivatives (``jax.jvp``) of the inverse dynamics of
:func:`pkmjax.dynamics.unified.inverse_dynamics_soa` (or, for the lower mobility classes, of
:func:`pkmjax.dynamics.mobility.inverse_dynamics`, whose least-norm cut wrenches are linear in
pi too) with respect to pi, taken at a reference point with positive masses; because the map
is linear, they are exact (to rounding) at every pi.  Nothing here re-derives the dynamics:
every column calls the one implementation.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pkmjax.dynamics import mobility as DM
from pkmjax.dynamics import unified as D
from pkmjax.math import soa as S
from pkmjax.model.robot import ParallelRobot

__all__ = ["N_PARAMS", "LinearDynamics", "origin_parameters", "com_parameters",
           "robot_parameters", "with_parameters", "linear_dynamics", "class_linear_dynamics",
           "columns_of", "dynamics_columns",
           "inertial_regressor", "apply_columns"]

N_PARAMS = 10  # inertial parameters per body: m, h (3), I about the frame origin (6)
_SYM = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))  # order of the six inertia entries


class LinearDynamics(NamedTuple):
    """The quantities of the inverse dynamics that are linear in the inertial parameters.

    tau_a (..., m): actuator force/torque of each leg [N or N m] (eq. 13)
    joint_force, joint_moment (..., m, n, 3): cut wrench of every joint, frame 0 (eq. 18)
    power (...): DC-link power tau_a^T qd_a [W] (eq. 19)
    A leading column axis where these are columns of a regressor."""
    tau_a: jax.Array
    joint_force: jax.Array
    joint_moment: jax.Array
    power: jax.Array


def origin_parameters(mass, com, inertia):
    """Inertial parameters about the frame origin: mass (...), centre of mass (..., 3) and
    inertia about the centre of mass (..., 3, 3) -> pi (..., 10) (parallel-axis theorem)."""
    mass = jnp.asarray(mass)
    com = jnp.asarray(com)
    h = mass[..., None] * com
    cc = jnp.sum(com**2, -1)[..., None, None] * jnp.eye(3, dtype=com.dtype) \
        - com[..., :, None] * com[..., None, :]
    I_o = jnp.asarray(inertia) + mass[..., None, None] * cc
    six = jnp.stack([I_o[..., i, j] for i, j in _SYM], -1)
    return jnp.concatenate([mass[..., None], h, six], -1)


def com_parameters(pi):
    """Inverse of :func:`origin_parameters`: pi (..., 10) -> (mass, com, inertia about the
    centre of mass).  A body of zero mass gets its centre of mass at the origin (its h must
    be zero then)."""
    mass, h = pi[..., 0], pi[..., 1:4]
    safe = jnp.where(mass != 0, mass, 1.0)
    com = jnp.where((mass != 0)[..., None], h / safe[..., None], 0.0)
    rows = {(i, j): pi[..., 4 + k] for k, (i, j) in enumerate(_SYM)}
    I_o = jnp.stack([jnp.stack([rows[(min(i, j), max(i, j))] for j in range(3)], -1)
                     for i in range(3)], -2)
    cc = jnp.sum(com**2, -1)[..., None, None] * jnp.eye(3, dtype=pi.dtype) \
        - com[..., :, None] * com[..., None, :]
    return mass, com, I_o - mass[..., None, None] * cc


def robot_parameters(robot: ParallelRobot):
    """The robot's inertial parameters: (links (m, n, 10), platform (10,))."""
    return (origin_parameters(robot.link_mass, robot.link_com, robot.link_inertia),
            origin_parameters(robot.plf_mass, robot.plf_com, robot.plf_inertia))


def with_parameters(robot: ParallelRobot, links, platform) -> ParallelRobot:
    """``robot`` with the inertial parameters links (m, n, 10) and platform (10,)."""
    lm, lc, li = com_parameters(links)
    pm, pc, pi_ = com_parameters(platform)
    return robot.replace(link_mass=lm, link_com=lc, link_inertia=li, plf_mass=pm, plf_com=pc,
                         plf_inertia=pi_)


def linear_dynamics(robot: ParallelRobot, motion: D.MotionSoA, kin: D.ConstraintFactors,
                    links, platform) -> LinearDynamics:
    """The inverse dynamics of ``robot`` with the inertial parameters links (m, n, 10) and
    platform (10,) along ``motion`` (batch (...)), with the constraint factors ``kin`` of
    that motion (:func:`pkmjax.dynamics.unified.constraint_factors`)."""
    r = with_parameters(robot, links, platform)
    d, _ = D.inverse_dynamics_soa(D.dynamics_model(r), motion, kin)
    stack = lambda vs: jnp.stack([S.to_last(v) for v in vs], axis=-2)
    return LinearDynamics(jnp.stack(d.tau_a, -1), stack(d.joint_force), stack(d.joint_moment),
                          d.power)


def class_linear_dynamics(robot: ParallelRobot, motion: tuple, cls, links,
                          platform) -> LinearDynamics:
    """:func:`linear_dynamics` of a lower-mobility robot (:func:`pkmjax.dynamics.mobility.
    inverse_dynamics`): motion = (q, qd, qdd (..., m, n), x, xd, xdd (..., 6)) of a closed,
    admissible motion of the class ``cls``."""
    d = DM.inverse_dynamics(with_parameters(robot, links, platform), *motion, cls)
    return LinearDynamics(d.tau_a, d.joint_force, d.joint_moment, d.power)


def _reference_point(robot: ParallelRobot):
    """A point with positive masses where the map is differentiated (any point gives the
    same derivative, as the map is linear; positive masses keep h / m finite)."""
    m, n = robot.n_legs, robot.n_joints
    dt = robot.dh_a.dtype
    unit = jnp.asarray([1.0, 0, 0, 0, 1.0, 0, 0, 1.0, 0, 1.0], dt)
    return jnp.broadcast_to(unit, (m, n, N_PARAMS)), unit


def columns_of(linear, robot: ParallelRobot, link_dirs, platform_dirs) -> LinearDynamics:
    """Regressor columns of a linear map ``linear(links (m, n, 10), platform (10,)) ->``
    :class:`LinearDynamics` along k directions link_dirs (k, m, n, 10), platform_dirs
    (k, 10): a leading axis k, column c being the map at (link_dirs[c], platform_dirs[c])."""
    links0, plf0 = _reference_point(robot)
    col = lambda dl, dp: jax.jvp(linear, (links0, plf0), (dl, dp))[1]
    return jax.vmap(col)(jnp.asarray(link_dirs, links0.dtype),
                         jnp.asarray(platform_dirs, links0.dtype))


def dynamics_columns(robot: ParallelRobot, motion: D.MotionSoA, kin: D.ConstraintFactors,
                     link_dirs, platform_dirs) -> LinearDynamics:
    """Regressor columns along k directions of the inertial parameters: link_dirs
    (k, m, n, 10), platform_dirs (k, 10) -> :class:`LinearDynamics` with a leading axis k,
    column c being the dynamics of the parameters (link_dirs[c], platform_dirs[c])."""
    return columns_of(lambda links, plf: linear_dynamics(robot, motion, kin, links, plf),
                      robot, link_dirs, platform_dirs)


def inertial_regressor(robot: ParallelRobot, motion: D.MotionSoA,
                       kin: D.ConstraintFactors | None = None) -> LinearDynamics:
    """The full regressor Y: columns for every parameter of every link (leg-major, (m n 10)
    of them) and then the platform's 10, i.e. ``y = apply_columns(Y, pi)`` with
    ``pi = concat(links.reshape(-1), platform)``."""
    kin = D.constraint_factors(D.dynamics_model(robot), motion) if kin is None else kin
    m, n = robot.n_legs, robot.n_joints
    k_links = m * n * N_PARAMS
    eye = jnp.eye(k_links + N_PARAMS, dtype=robot.dh_a.dtype)
    return dynamics_columns(robot, motion, kin, eye[:, :k_links].reshape(-1, m, n, N_PARAMS),
                            eye[:, k_links:])


def apply_columns(columns: LinearDynamics, theta, offset: LinearDynamics | None = None):
    """offset + sum_c theta[c] columns[c]: the dynamics at the parameter combination theta
    (k,) of the columns (k, ...)."""
    out = jax.tree.map(lambda Y: jnp.tensordot(theta, Y, axes=(0, 0)), columns)
    if offset is None:
        return out
    return jax.tree.map(jnp.add, offset, out)
