"""Reference trajectories: jerk-limited double-S point-to-point motion (preprocessing, numpy).

Everything here is plain numpy and returns float64 arrays: trajectories are generated once,
before the (JAX) inverse kinematics and dynamics are evaluated on them.

Building blocks
---------------
* :func:`~pkmjax.task.double_s.double_s_profile` (:mod:`pkmjax.task.double_s`, re-exported here) --
  time-optimal rest-to-rest profile of one axis under velocity, acceleration and jerk bounds
  (the 7-segment "double S", Biagiotti & Melchiorri, *Trajectory Planning for Automatic
  Machines and Robots*, Sec. 3.4, specialised to v0 = v1 = 0).
* :func:`synchronised_segment` -- multi-axis rest-to-rest move: every axis gets its own optimal
  profile, then all are stretched in time to the slowest one, and the move is sampled.
* :func:`multipoint_trajectory` -- chain of synchronised segments through corners, with a
  one-sample rest at every intermediate corner.
* :func:`cube_corners` / :func:`reference_trajectory` -- the project's reference scenario: a
  16-edge path on a 0.3 m cube with a growing platform tilt.

Pose convention: ``x = (px, py, pz, a, b, c)``, position plus XYZ Euler angles, rotation
``R = Rx(a) Ry(b) Rz(c)`` (as :func:`pkmjax.model.robot.euler_xyz`).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pkmjax.task.double_s import double_s_profile, positive_limits, positive_scalar

__all__ = ["Segment", "synchronised_segment", "Trajectory", "multipoint_trajectory",
           "CUBE_EDGES", "cube_corners", "reference_trajectory", "max_tilt_deg",
           "bounding_box_diagonal"]


# --------------------------------------------------------------------------------------------
# multi-axis synchronised segment
# --------------------------------------------------------------------------------------------

class Segment(NamedTuple):
    """A sampled synchronised rest-to-rest move.

    ``t (n+1,)`` = 0, ts, ..., n ts (relative to the segment start); ``x, xd, xdd (n+1, n_axes)``;
    ``duration`` = n ts (the sampled duration, see :func:`synchronised_segment`);
    ``slowest_duration`` = max_i T_i; ``axis_durations (n_axes,)`` = each axis's own optimal
    duration T_i.
    """
    t: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray
    duration: float
    slowest_duration: float
    axis_durations: np.ndarray


def _n_samples(T: float, ts: float) -> int:
    """Number of sample intervals n = ceil(T / ts), robust to round-off (T = 3 ts -> 3)."""
    if T <= 0.0:
        return 0
    return int(np.ceil(T / ts * (1.0 - 1e-12)))


def synchronised_segment(p0, p1, vmax, amax, jmax, ts) -> Segment:
    """Synchronised, sampled rest-to-rest move from ``p0`` to ``p1`` (vectors of n_axes).

    Each axis i gets its own time-optimal double-S profile (duration T_i, displacement
    D_i = p1_i - p0_i).  Limits may be scalars or per-axis arrays.

    Synchronisation and sampling: the slowest duration T = max_i T_i is rounded *up* to a whole
    number of samples, T_s = n ts with n = ceil(T / ts), and every axis is stretched to T_s:
    ``x_i(t) = p0_i + q_i(t T_i / T_s)``, so ``xd_i`` scales by T_i / T_s and ``xdd_i`` by
    (T_i / T_s)^2 (and the jerk by the cube).  As T_s >= T_i the bounds still hold; the move is
    at most one sample slower than the slowest axis allows.  All axes therefore start at t = 0
    and arrive together at the last sample t = n ts, which is set exactly to ``p1`` with zero
    velocity and acceleration.  If p0 == p1 the segment is the single sample ``p0`` (n = 0).
    """
    p0 = np.asarray(p0, dtype=np.float64)
    p1 = np.asarray(p1, dtype=np.float64)
    if p0.ndim != 1 or p0.shape != p1.shape:
        raise ValueError(f"p0 and p1 must be vectors of the same length, got shapes {p0.shape} "
                         f"and {p1.shape}")
    if not (np.all(np.isfinite(p0)) and np.all(np.isfinite(p1))):
        raise ValueError("p0 and p1 must be finite")
    n_axes = p0.shape[0]
    vmax = positive_limits(vmax, "vmax", n_axes)
    amax = positive_limits(amax, "amax", n_axes)
    jmax = positive_limits(jmax, "jmax", n_axes)
    ts = positive_scalar(ts, "ts")

    profiles = [double_s_profile(p1[i] - p0[i], vmax[i], amax[i], jmax[i])
                for i in range(n_axes)]
    Ti = np.array([p.duration for p in profiles], dtype=np.float64)
    T = float(Ti.max()) if n_axes else 0.0
    n = _n_samples(T, ts)
    Ts = n * ts
    t = np.arange(n + 1, dtype=np.float64) * ts
    x = np.empty((n + 1, n_axes))
    xd = np.zeros((n + 1, n_axes))
    xdd = np.zeros((n + 1, n_axes))
    for i, prof in enumerate(profiles):
        if prof.duration == 0.0:
            x[:, i] = p0[i]
            continue
        r = prof.duration / Ts
        q, v, a = prof.evaluate(t * r)
        x[:, i] = p0[i] + q
        xd[:, i] = v * r
        xdd[:, i] = a * r * r
    x[-1] = p1
    xd[-1] = 0.0
    xdd[-1] = 0.0
    return Segment(t, x, xd, xdd, float(Ts), T, Ti)


# --------------------------------------------------------------------------------------------
# multipoint trajectory
# --------------------------------------------------------------------------------------------

class Trajectory(NamedTuple):
    """Sampled trajectory: ``t (N,)``, poses ``x (N, 6)``, ``xd``, ``xdd (N, 6)``, and
    ``corner_index (K,)``: the sample index at which each corner is reached (at rest)."""
    t: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray
    corner_index: np.ndarray


def _validate_corners(corners) -> np.ndarray:
    try:
        c = np.asarray(corners, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("corners must be a numeric array of shape (K, 6)") from None
    if c.ndim != 2 or c.shape[1] != 6:
        raise ValueError(f"corners must have shape (K, 6) (position + XYZ Euler angles), got "
                         f"shape {c.shape}")
    if c.shape[0] < 2:
        raise ValueError(f"a trajectory needs at least two corners, got {c.shape[0]}")
    if not np.all(np.isfinite(c)):
        bad = np.argwhere(~np.isfinite(c))[0]
        raise ValueError(f"corners must be finite, got {c[tuple(bad)]} at index {tuple(bad)}")
    return c


def multipoint_trajectory(corners, vmax=1.0, amax=3.0, jmax=30.0, ts=0.01) -> Trajectory:
    """Rest-to-rest synchronised double-S segments through ``corners (K, 6)``, sampled at ts.

    Segment k (corner k -> k+1) is :func:`synchronised_segment` (n_k + 1 samples, both ends
    included).  Segments are concatenated whole, so every intermediate corner appears in two
    consecutive samples: the arrival sample (``corner_index[k]``) and the first sample of the
    next segment -- a pause of one sample period at rest.  Hence ``t = arange(N) ts`` with
    N = sum_k n_k + K - 1, ``corner_index[0] = 0`` and
    ``corner_index[k] = n_1 + ... + n_k + (k - 1)``.  Limits may be scalars or (6,) arrays.
    """
    c = _validate_corners(corners)
    vmax = positive_limits(vmax, "vmax", 6)
    amax = positive_limits(amax, "amax", 6)
    jmax = positive_limits(jmax, "jmax", 6)
    ts = positive_scalar(ts, "ts")

    xs, xds, xdds = [], [], []
    corner_index = [0]
    count = 0
    for k in range(c.shape[0] - 1):
        seg = synchronised_segment(c[k], c[k + 1], vmax, amax, jmax, ts)
        xs.append(seg.x)
        xds.append(seg.xd)
        xdds.append(seg.xdd)
        count += seg.x.shape[0]
        corner_index.append(count - 1)
    x = np.concatenate(xs, axis=0)
    xd = np.concatenate(xds, axis=0)
    xdd = np.concatenate(xdds, axis=0)
    t = np.arange(x.shape[0], dtype=np.float64) * ts
    return Trajectory(t, x, xd, xdd, np.asarray(corner_index, dtype=np.int64))


# --------------------------------------------------------------------------------------------
# reference scenario
# --------------------------------------------------------------------------------------------

#: unit displacement of each of the 16 cube edges, in order
CUBE_EDGES = np.array([
    [1, 0, 0], [0, -1, 0], [-1, 0, 0], [0, 0, -1], [0, 0, 1], [0, 1, 0], [0, 0, -1], [1, 0, 0],
    [0, 0, 1], [0, 0, -1], [0, -1, 0], [0, 0, 1], [0, 0, -1], [-1, 0, 0], [0, 1, 0], [0, 0, 1],
], dtype=np.float64)


def cube_corners(max_angle_deg, start=(0.5, 0.5, 0.0), edge=0.3) -> np.ndarray:
    """The 17 corners (17, 6) of the reference cube path.

    Positions: ``start``, then the 16 edges of :data:`CUBE_EDGES` scaled by ``edge`` (the path
    returns to ``start``).  Orientation (XYZ Euler, rad): zero at corner 1; for corners
    k = 2..17 (1-based) the step 2 max_angle / 17 is added cumulatively to the X angle when k is
    even and to the Y angle when k is odd (so the final corner has X = Y = 16/17 max_angle).
    ``max_angle_deg`` must lie in [0, 90].
    """
    try:
        ang = float(max_angle_deg)
    except (TypeError, ValueError):
        raise ValueError(f"max_angle_deg must be a number in [0, 90] degrees, got "
                         f"{max_angle_deg!r}") from None
    if not np.isfinite(ang) or ang < 0.0 or ang > 90.0:
        raise ValueError(f"max_angle_deg must be in [0, 90] degrees, got {max_angle_deg!r}")
    edge = positive_scalar(edge, "edge")
    start = np.asarray(start, dtype=np.float64)
    if start.shape != (3,) or not np.all(np.isfinite(start)):
        raise ValueError(f"start must be a finite 3-vector, got {start!r}")

    n = CUBE_EDGES.shape[0] + 1
    out = np.zeros((n, 6))
    out[0, :3] = start
    out[1:, :3] = start + edge * np.cumsum(CUBE_EDGES, axis=0)
    step = 2.0 * np.deg2rad(ang) / n
    k = np.arange(1, n + 1)  # 1-based corner number
    out[:, 3] = step * np.cumsum((k >= 2) & (k % 2 == 0))
    out[:, 4] = step * np.cumsum((k >= 2) & (k % 2 == 1))
    return out


def pick_and_place_corners(start=(0.0, 0.0, 0.0), up=0.025, across=0.305,
                           direction_deg=0.0, rotation_deg=0.0) -> np.ndarray:
    """The pick-and-place cycle of lower-mobility robots (3T0R, 3T1R): from ``start`` (m) up
    by ``up``, across by ``across`` in the horizontal ``direction_deg`` (from the x axis),
    down by ``up``, and back the same way: 7 corners (7, 6).  ``rotation_deg``: the rotation
    about z at the place pose (3T1R; 0 for a Delta's constant orientation), undone on the way
    back.  The defaults are the industry's 25 mm / 305 mm / 25 mm cycle."""
    up, across = positive_scalar(up, "up"), positive_scalar(across, "across")
    start = np.asarray(start, dtype=np.float64)
    if start.shape != (3,) or not np.all(np.isfinite(start)):
        raise ValueError(f"start must be a finite 3-vector, got {start!r}")
    d = np.deg2rad(float(direction_deg))
    a = np.array([np.cos(d), np.sin(d), 0.0]) * across
    u = np.array([0.0, 0.0, up])
    pos = [start, start + u, start + u + a, start + a, start + u + a, start + u, start]
    rot = np.deg2rad(float(rotation_deg)) * np.array([0, 0, 1, 1, 1, 0, 0], dtype=float)
    out = np.zeros((7, 6))
    out[:, :3] = pos
    out[:, 5] = rot
    return out


def planar_corners(start=(0.0, 0.0), edge=0.2, rotation_deg=20.0) -> np.ndarray:
    """A planar path for 2T1R robots: the square of side ``edge`` (m) from ``start`` in the
    x-y plane, turning the platform about z by +-``rotation_deg`` on alternate corners, back
    to the start: 5 corners (5, 6) with z and the tilt angles zero."""
    edge = positive_scalar(edge, "edge")
    start = np.asarray(start, dtype=np.float64)
    if start.shape != (2,) or not np.all(np.isfinite(start)):
        raise ValueError(f"start must be a finite 2-vector (x, y), got {start!r}")
    out = np.zeros((5, 6))
    out[:, :2] = start + edge * np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]])
    out[:, 5] = np.deg2rad(float(rotation_deg)) * np.array([0, 1, -1, 1, 0])
    return out


def reference_trajectory(max_angle_deg=0.0, ts=0.01, edge=0.3) -> Trajectory:
    """The reference scenario: cube path with tilt ``max_angle_deg``, vmax = 1, amax = 3,
    jmax = 30 (SI units, same for positions and angles), sampled at ``ts``.

    At ts = 0.01 each 0.3 m edge takes 0.7404 s (amax reached, vmax not) -> 75 samples, and the
    whole trajectory has 16 * 75 + 16 = 1216 samples (12.15 s)."""
    return multipoint_trajectory(cube_corners(max_angle_deg, edge=edge), 1.0, 3.0, 30.0, ts)


def max_tilt_deg(x) -> float:
    """Largest angle (deg) between the platform z axis -- third column of Rx(a) Ry(b) Rz(c),
    i.e. (sin b, -sin a cos b, cos a cos b) -- and the world z axis, over poses ``x (..., 6)``."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 0 or x.shape[-1] != 6:
        raise ValueError(f"x must end in 6 (position + XYZ Euler angles), got shape {x.shape}")
    cos_tilt = np.cos(x[..., 3]) * np.cos(x[..., 4])
    return float(np.degrees(np.max(np.arccos(np.clip(cos_tilt, -1.0, 1.0)))))


def bounding_box_diagonal(corners) -> float:
    """Length of the diagonal of the axis-aligned bounding box of the corner positions
    (first three columns of ``corners (K, >=3)``); sqrt(3) edge for the cube path."""
    c = np.asarray(corners, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] < 3 or c.shape[0] < 1:
        raise ValueError(f"corners must have shape (K, >=3), got shape {c.shape}")
    p = c[:, :3]
    return float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))
