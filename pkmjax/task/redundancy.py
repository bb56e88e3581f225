"""Task redundancy: a robot on a task that leaves the rotation about the tool axis free.

A five-axis task (the paper's cube with tilted tool axes) prescribes the position and the tool
axis; the rotation about that axis, x[5] (the last XYZ Euler angle, which turns the end
effector about its own z axis), is free.  A six-DoF robot then has one redundant coordinate;
so has a 3T1R (Schoenflies) robot on a 3T0R task (pick and place without a prescribed
rotation) and a 2T1R robot on a task that prescribes only the position (``cls``: the robot's
class, :func:`redundant_class`).  Two modes:

- **fixed**: x[5] as the task gives it;
- **optimised**: x[5] = x_task[5] + delta(t), delta moved along the trajectory in the null
  space of the task (it changes no prescribed coordinate) down the gradient of a criterion h
  (:data:`CRITERIA`): the condition number of the manipulator Jacobian, or the distance to
  the joint limits.  delta follows a damped second-order flow,

      delta'' = -stiffness dh/dx5 - damping delta',    |delta'| <= max_rate,

  from rest at delta = 0, integrated at the task's step (semi-implicit Euler on the step's
  rates r_k: delta_k+1 = delta_k + dt r_k+1); the task carries the centred rate
  (r_k + r_k+1) / 2 and the acceleration (r_k+1 - r_k) / dt, the central first and second
  differences of delta, so that x5, its rate and acceleration are one motion to second
  order, as the ladder's flip check (central differences of q against J~^-1 xd) compares
  them; the trajectory IK keeps it smooth;
  dh/dx5 = dh/dx[5] + sum_q dh/dq J~^-1[:, 5] along the IK solution (eq. 5), exact.

:func:`free_rotation_task` returns a :class:`~pkmjax.task.tasks.Task` whose x[5] is the
optimised one: every 3T3R stage (trajectory IK, inverse dynamics, cut wrenches, energy, the
synthesis's ladder) then runs on it unchanged.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pkmjax.kinematics import closure as K
from pkmjax.kinematics import mobility as MB
from pkmjax.kinematics.ik import IKSettings, pose_ik
from pkmjax.model.robot import ParallelRobot
from pkmjax.task.tasks import Task

__all__ = ["CRITERIA", "RedundancySettings", "redundant_class", "criterion", "criterion_gradient",
           "FreeRotation", "free_rotation_task", "resample_rotation"]

CRITERIA = ("condition", "joint_range")


class RedundancySettings(NamedTuple):
    """The null-space motion of the free rotation (see the module doc).

    criterion: one of :data:`CRITERIA`.
    stiffness: gain on the criterion's gradient (1/s^2 per unit of dh/dx5).
    damping: on the rate (1/s; 2 sqrt(stiffness) is critical for a unit-curvature h).
    max_rate: the largest |delta'| (rad/s).
    (The three numbers may be traced: one compiled program serves every gain.)
    ik: the pose IK at every sample (warm-started from the previous one).
    """
    criterion: str = "condition"
    stiffness: float = 100.0
    damping: float = 20.0
    max_rate: float = 1.0
    ik: IKSettings = IKSettings(max_iter=20, tol_trans=1e-11, tol_rot=1e-11)

    def validate(self):
        if self.criterion not in CRITERIA:
            raise ValueError(f"unknown criterion {self.criterion!r}; choose one of {CRITERIA}")
        values = (self.stiffness, self.damping, self.max_rate)
        if all(isinstance(v, (int, float)) for v in values) and not (
                self.stiffness >= 0 and self.damping >= 0 and self.max_rate > 0):
            raise ValueError("stiffness and damping must be >= 0 and max_rate > 0, got "
                             f"{self.stiffness}, {self.damping}, {self.max_rate}")
        return self


def redundant_class(cls) -> MB.MobilityClass | None:
    """The mobility class whose rotation about z (x[5]) the flow moves: None for a 3T3R
    robot, else a class that controls x[5] and holds no free coordinate (2T1R, 3T1R: a
    planar or Schoenflies robot on a task that leaves the rotation free).

    Raises:
      ValueError: for a class without x[5] among its coordinates or with a free coordinate
        (3T0R; 3T2R, whose structure moves the rotation itself).
    """
    if cls is None:
        return None
    c = MB.mobility_class(cls)
    if c.name == "3T3R":
        return None
    if 5 not in c.coordinates or c.free:
        raise ValueError(f"task redundancy moves the rotation about z of a robot that "
                         f"controls it: 3T3R, 3T1R or 2T1R robots, not {c.name}")
    return c


def _inverse_jacobian(robot, q, x, cls):
    """J^-1 (k x k) on the robot's coordinates (3T3R: eq. 6; a class: its reduced one)."""
    if cls is None:
        return K.inverse_jacobian(robot, q, x)
    return MB.actuated_inverse_jacobian(robot, q, x, cls)


def _rotation_column(robot, q, x, cls):
    """dq/dx5 (m, n) along the closed configuration: the x[5] column of J~^-1 (eq. 5)."""
    if cls is None:
        return K.full_inverse_jacobian(robot, q, x)[..., 5]
    return MB.reduced_inverse_jacobian(robot, q, x, cls)[..., cls.coordinates.index(5)]


def criterion(robot: ParallelRobot, q, x, name: str = "condition", cls=None):
    """The criterion h at a closed configuration q (m, n) at x (6,): ``"condition"``, the
    log of the condition number of J^-1 (eq. 6, the synthesis's stage-7 quantity; a lower
    mobility class ``cls``: its reduced J^-1); ``"joint_range"``, sum over the joints of
    ((q - centre) / half range)^2 (0 at the centres, the number of joints at the limits)."""
    if name == "condition":
        c = redundant_class(cls)
        s = jnp.linalg.svd(_inverse_jacobian(robot, q, x, c), compute_uv=False)
        return jnp.log(s[0] / s[-1])
    if name == "joint_range":
        lo, hi = jnp.asarray(robot.q_min), jnp.asarray(robot.q_max)
        return jnp.sum(((q - (lo + hi) / 2) / ((hi - lo) / 2)) ** 2)
    raise ValueError(f"unknown criterion {name!r}; choose one of {CRITERIA}")


def criterion_gradient(robot: ParallelRobot, q, x, name: str = "condition", cls=None):
    """dh/dx5 along the closed configuration (the IK re-solved as x[5] changes): the partial
    derivative in x[5] plus dh/dq . dq/dx5, dq/dx5 the x[5] column of J~^-1 (eq. 5; of the
    class ``cls``'s reduced one for a lower-mobility robot).  Returns (h, dh/dx5), scalars."""
    c = redundant_class(cls)
    h, (gq, gx) = jax.value_and_grad(lambda q_, x_: criterion(robot, q_, x_, name, c),
                                     argnums=(0, 1))(q, x)
    dq = _rotation_column(robot, q, x, c)  # (m, n)
    return h, gx[5] + jnp.sum(gq * dq)


class FreeRotation(NamedTuple):
    """The optimised free rotation along the task (T samples).

    task: the task with x[5], xd[5], xdd[5] replaced.
    q: (T, m, n) the pose IK's solutions along it (a warm-started sequence).
    criterion: (T,) h at every sample.
    residual: (T,) largest |Phi| of the pose IK (m, rad).
    """
    task: Task
    q: jax.Array
    criterion: jax.Array
    residual: jax.Array


def free_rotation_task(robot: ParallelRobot, task: Task, q0,
                       settings: RedundancySettings = RedundancySettings(), frozen=None,
                       fail_tol=None, cls=None) -> FreeRotation:
    """The task with its free rotation x[5] optimised for ``settings.criterion`` along the
    trajectory (see the module doc); stiffness 0 returns the task's x[5] (the fixed mode).

    Args:
      robot: a six-legged 3T3R robot, or with ``cls`` a robot of that lower class that
        controls x[5] (:func:`redundant_class`: 3T1R, 2T1R; its legs solved by the same
        damped least squares on all six rows, the criterion on its reduced Jacobian).
      task: the task; its x[5] is the nominal tool rotation.
      q0: (m, n) a closed configuration at task.x[0] (e.g. the fitness's start).
      settings: :class:`RedundancySettings`.
      frozen: bool (): the pose IK does not iterate and delta stays 0 (a design decided
        before this pass, e.g. at its corners); default False.
      fail_tol: with a value, from the first sample whose pose-IK residual exceeds it (or is
        not finite) on, the IK no longer iterates and the criterion no longer drives delta
        (its rate decays by the damping alone), so that a failed design neither holds a
        batched loop at its iteration limit nor turns the task into NaN; default None (the
        flow follows every sample).

    Returns:
      :class:`FreeRotation`.  Under ``jax.jit`` the task is traced, so the returned task's
      ``dt`` is an array: ``result.task._replace(dt=task.dt)`` gives back the float the
      trajectory IK takes as a static argument.
    """
    st = settings.validate()
    c = redundant_class(cls)
    dt = task.dt
    dtype = task.x.dtype

    def step(carry, xk):
        delta, rate, q, stop = carry
        x = xk.at[5].add(delta)
        sol = pose_ik(robot, x, q, settings=st.ik, frozen=stop)
        h, g = criterion_gradient(robot, sol.q, x, st.criterion, c)
        res = jnp.max(jnp.abs(sol.phi))
        if fail_tol is not None:
            stop = stop | ~(res <= fail_tol)
            g = jnp.where(stop | ~jnp.isfinite(g), 0.0, g)
        acc = -st.stiffness * g - st.damping * rate
        new_rate = jnp.clip(rate + dt * acc, -st.max_rate, st.max_rate)
        acc = (new_rate - rate) / dt  # the acceleration the clipped rate implies
        # the centred rate: the central difference of delta (the step's rate lags it by
        # dt acc / 2, which the flip check would see as a joint-rate mismatch)
        out = (delta, 0.5 * (rate + new_rate), acc, sol.q, h, res)
        return (delta + dt * new_rate, new_rate, sol.q, stop), out

    zero = jnp.zeros((), dtype)
    frozen = jnp.zeros((), bool) if frozen is None else jnp.asarray(frozen, bool)
    init = (zero, zero, jnp.asarray(q0, dtype), frozen)
    _, (delta, rate, acc, q, h, res) = jax.lax.scan(step, init, task.x)
    # a frozen design keeps the task's rotation
    delta, rate, acc = (jnp.where(frozen, 0.0, v) for v in (delta, rate, acc))
    # the corners (the synthesis's start poses) at the rotation the path has there
    corners = task.corners.at[:, 5].add(delta[jnp.asarray(task.corner_index)])
    new = task._replace(corners=corners, x=task.x.at[:, 5].add(delta),
                        xd=task.xd.at[:, 5].add(rate), xdd=task.xdd.at[:, 5].add(acc))
    return FreeRotation(new, q, h, res)


def resample_rotation(moved: Task, nominal: Task, fine: Task) -> Task:
    """The free rotation of ``moved`` (a task of :func:`free_rotation_task` at its step) on
    the samples of ``fine`` (the same corners at another step, e.g. a simulator's): the
    offset delta = moved - nominal in x[5] with its rate and acceleration, interpolated by
    quintic Hermite segments between the coarse samples (position, rate and acceleration
    equal the coarse samples' at every knot), added to ``fine``.  The segments of the two
    paths last different times (each is rounded up to whole samples, with a pause of one
    sample at every corner), so fine time t maps to coarse time tau(t) piecewise linearly
    between the corners' arrival samples: the offset reaches each corner with the path, its
    rate is delta'(tau) tau' (a jump of the few per cent tau' changes by at the corners) and
    its acceleration delta''(tau) tau'^2.  The flow itself is not re-integrated at the fine
    step, since its discrete motion depends on the step.  Host-side (numpy).

    Returns:
      ``fine`` with x[5], xd[5], xdd[5] and the corners' rotation moved."""
    dc, df = float(moved.dt), float(fine.dt)
    d = np.asarray(moved.x)[:, 5] - np.asarray(nominal.x)[:, 5]
    v = np.asarray(moved.xd)[:, 5] - np.asarray(nominal.xd)[:, 5]
    a = np.asarray(moved.xdd)[:, 5] - np.asarray(nominal.xdd)[:, 5]
    n = d.shape[0]
    ci_c, ci_f = np.asarray(nominal.corner_index), np.asarray(fine.corner_index)
    if ci_c.shape != ci_f.shape:
        raise ValueError(f"resample_rotation: the tasks have {ci_c.size} and {ci_f.size} "
                         f"corners; they must share their corners")
    tf = np.arange(fine.x.shape[0]) * df
    tau = np.interp(tf, ci_f * df, ci_c * dc)
    slope = np.diff(ci_c * dc) / np.maximum(np.diff(ci_f * df), df)
    k_seg = np.clip(np.searchsorted(ci_f, np.arange(fine.x.shape[0]), side="right") - 1, 0,
                    slope.size - 1)
    dtau = slope[k_seg]
    tau = np.minimum(tau, (n - 1) * dc)
    k = np.minimum((tau / dc).astype(int), n - 2)
    s = tau / dc - k  # in [0, 1]
    h = dc
    # quintic Hermite basis on [0, 1] for value, first and second derivative at both ends
    p0, p1 = d[k], d[k + 1]
    m0, m1 = v[k] * h, v[k + 1] * h
    c0, c1 = a[k] * h * h, a[k + 1] * h * h
    coef = [p0, m0, c0 / 2,
            10 * (p1 - p0) - 6 * m0 - 4 * m1 - 1.5 * c0 + 0.5 * c1,
            -15 * (p1 - p0) + 8 * m0 + 7 * m1 + 1.5 * c0 - c1,
            6 * (p1 - p0) - 3 * (m0 + m1) - 0.5 * (c0 - c1)]
    val = sum(c * s**i for i, c in enumerate(coef))
    rate = sum(i * c * s**(i - 1) for i, c in enumerate(coef) if i >= 1) / h * dtau
    acc = sum(i * (i - 1) * c * s**(i - 2) for i, c in enumerate(coef) if i >= 2) / h**2 * dtau**2
    dtype = fine.x.dtype
    x = jnp.asarray(fine.x).at[:, 5].add(jnp.asarray(val, dtype))
    corners = jnp.asarray(fine.corners).at[:, 5].add(jnp.asarray(val[ci_f], dtype))
    return fine._replace(corners=corners, x=x,
                         xd=jnp.asarray(fine.xd).at[:, 5].add(jnp.asarray(rate, dtype)),
                         xdd=jnp.asarray(fine.xdd).at[:, 5].add(jnp.asarray(acc, dtype)))
