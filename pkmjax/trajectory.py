"""Reference trajectories: jerk-limited double-S point-to-point motion (preprocessing, numpy).

Everything here is plain numpy and returns float64 arrays: trajectories are generated once,
before the (JAX) inverse kinematics and dynamics are evaluated on them.

Building blocks
---------------
* :func:`double_s_profile` -- time-optimal rest-to-rest profile of one axis under velocity,
  acceleration and jerk bounds (the 7-segment "double S", Biagiotti & Melchiorri, *Trajectory
  Planning for Automatic Machines and Robots*, Sec. 3.4, specialised to v0 = v1 = 0).
* :func:`synchronised_segment` -- multi-axis rest-to-rest move: every axis gets its own optimal
  profile, then all are stretched in time to the slowest one, and the move is sampled.
* :func:`multipoint_trajectory` -- chain of synchronised segments through corners, with a
  one-sample rest at every intermediate corner.
* :func:`cube_corners` / :func:`reference_trajectory` -- the project's reference scenario: a
  16-edge path on a 0.3 m cube with a growing platform tilt.

Pose convention: ``x = (px, py, pz, a, b, c)``, position plus XYZ Euler angles, rotation
``R = Rx(a) Ry(b) Rz(c)`` (as :func:`pkmjax.robot.euler_xyz`).

Double-S profile (rest to rest, distance h = |D| > 0, bounds vmax, amax, jmax)
-------------------------------------------------------------------------------
The profile is point-symmetric about (T/2, h/2).  The acceleration phase (length Ta) has a
jerk +jmax ramp (Tj), a constant-acceleration stretch alim = jmax Tj (Ta - 2 Tj) and a jerk
-jmax ramp (Tj); it reaches vlim = alim (Ta - Tj) and covers vlim Ta / 2.  Then a cruise at
vlim (Tv) and the mirrored deceleration phase: T = 2 Ta + Tv, h = vlim (Ta + Tv).

Three cases (the time-optimal profile uses the largest feasible peak velocity):

1. vmax reached (h >= vmax Ta(vmax)), with Ta(v) = v/amax + amax/jmax if v jmax >= amax^2
   (amax reached) else 2 sqrt(v/jmax):  Tv = h/vmax - Ta.
2. vmax not reached, amax reached (h >= 2 amax^3 / jmax^2):  Tj = amax/jmax, Tv = 0 and
   h = amax (Ta - Tj) Ta  =>  Ta = (Tj + sqrt(Tj^2 + 4 h / amax)) / 2.
3. neither reached:  Ta = 2 Tj, Tv = 0, h = 2 jmax Tj^3  =>  Tj = (h / (2 jmax))^(1/3),
   T = 4 Tj = (32 h / jmax)^(1/3).

h = 0 gives the empty profile (T = 0).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = [
    "DoubleSProfile", "double_s_profile", "Segment", "synchronised_segment", "Trajectory",
    "multipoint_trajectory", "CUBE_EDGES", "cube_corners", "reference_trajectory",
    "max_tilt_deg", "bounding_box_diagonal",
]


# --------------------------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------------------------

def _positive_scalar(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return v


def _positive_limits(value, name: str, n_axes: int) -> np.ndarray:
    """A scalar or per-axis (n_axes,) limit, positive and finite."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim > 1 or (arr.ndim == 1 and arr.shape[0] not in (1, n_axes)):
        raise ValueError(f"{name} must be a scalar or have shape ({n_axes},), got shape "
                         f"{arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return np.broadcast_to(arr, (n_axes,)).astype(np.float64)


# --------------------------------------------------------------------------------------------
# single-axis double-S profile
# --------------------------------------------------------------------------------------------

class DoubleSProfile(NamedTuple):
    """Rest-to-rest double-S profile from 0 to ``distance`` (signed).

    Fields: ``distance`` (signed displacement D), ``duration`` T, ``t_j`` (jerk-ramp time),
    ``t_a`` (acceleration-phase time, = deceleration-phase time), ``t_v`` (cruise time),
    ``v_peak``, ``a_peak`` (magnitudes reached), ``jerk`` (jmax).

    ``evaluate(t)`` returns ``(q, v, a)`` arrays shaped like ``t`` (displacement from the start,
    velocity, acceleration).  Times are clipped to [0, T]: before 0 the axis rests at 0, after
    T it rests at D.  ``q(T) = D`` exactly.
    """
    distance: float
    duration: float
    t_j: float
    t_a: float
    t_v: float
    v_peak: float
    a_peak: float
    jerk: float

    def evaluate(self, t):
        t = np.asarray(t, dtype=np.float64)
        h = abs(self.distance)
        if h == 0.0 or self.duration == 0.0:
            z = np.zeros_like(t)
            return z, z.copy(), z.copy()
        T, Tj, Ta = self.duration, self.t_j, self.t_a
        j, alim, vlim = self.jerk, self.a_peak, self.v_peak
        t = np.clip(t, 0.0, T)
        # second half by point symmetry: q(t) = h - q(T - t), v(t) = v(T - t), a = -a(T - t)
        late = t > 0.5 * T
        u = np.where(late, T - t, t)  # u in [0, T/2]
        # first half, piecewise on u
        p1 = u < Tj                          # jerk +j
        p2 = (u >= Tj) & (u < Ta - Tj)       # constant acceleration alim
        p3 = (u >= Ta - Tj) & (u < Ta)       # jerk -j
        # (u >= Ta: cruise at vlim)
        du2 = u - Tj
        tau = Ta - u
        q = np.select(
            [p1, p2, p3],
            [j * u ** 3 / 6.0,
             j * Tj ** 3 / 6.0 + 0.5 * j * Tj ** 2 * du2 + 0.5 * alim * du2 ** 2,
             vlim * (u - 0.5 * Ta) + j * tau ** 3 / 6.0],
            default=vlim * (u - 0.5 * Ta))
        v = np.select(
            [p1, p2, p3],
            [0.5 * j * u ** 2, 0.5 * j * Tj ** 2 + alim * du2, vlim - 0.5 * j * tau ** 2],
            default=vlim)
        a = np.select([p1, p2, p3], [j * u, np.full_like(u, alim), j * tau], default=0.0)
        q = np.where(late, h - q, q)
        a = np.where(late, -a, a)
        # exact rest at the end points
        end = t >= T
        q = np.where(end, h, q)
        v = np.where(end | (t <= 0.0), 0.0, v)
        a = np.where(end | (t <= 0.0), 0.0, a)
        s = np.sign(self.distance)
        return s * q, s * v, s * a

    def position(self, t):
        return self.evaluate(t)[0]

    def velocity(self, t):
        return self.evaluate(t)[1]

    def acceleration(self, t):
        return self.evaluate(t)[2]


def double_s_profile(distance, vmax, amax, jmax) -> DoubleSProfile:
    """Time-optimal rest-to-rest jerk-limited (double-S) profile over ``abs(distance)``.

    Start and end velocity and acceleration are zero; |v| <= vmax, |a| <= amax, |j| <= jmax.
    The sign of ``distance`` sets the direction.  ``distance = 0`` gives duration 0.  See the
    module docstring for the three cases.
    """
    try:
        D = float(distance)
    except (TypeError, ValueError):
        raise ValueError(f"distance must be a finite number, got {distance!r}") from None
    if not np.isfinite(D):
        raise ValueError(f"distance must be a finite number, got {distance!r}")
    vmax = _positive_scalar(vmax, "vmax")
    amax = _positive_scalar(amax, "amax")
    jmax = _positive_scalar(jmax, "jmax")
    h = abs(D)
    if h == 0.0:
        return DoubleSProfile(D, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, jmax)

    # acceleration phase needed to reach vmax from rest (time-optimal)
    if vmax * jmax >= amax ** 2:
        Tj_v, Ta_v = amax / jmax, vmax / amax + amax / jmax
    else:
        Tj_v = np.sqrt(vmax / jmax)
        Ta_v = 2.0 * Tj_v
    if h >= vmax * Ta_v:                      # case 1: cruise at vmax
        Tj, Ta, Tv = Tj_v, Ta_v, h / vmax - Ta_v
    elif h >= 2.0 * amax ** 3 / jmax ** 2:    # case 2: amax reached, vmax not
        Tj = amax / jmax
        Ta = 0.5 * (Tj + np.sqrt(Tj ** 2 + 4.0 * h / amax))
        Tv = 0.0
    else:                                     # case 3: neither reached
        Tj = np.cbrt(h / (2.0 * jmax))
        Ta = 2.0 * Tj
        Tv = 0.0
    a_peak = jmax * Tj
    v_peak = a_peak * (Ta - Tj)
    if Tv == 0.0:
        v_peak = min(v_peak, vmax)  # guard against rounding on the case boundary
    a_peak = min(a_peak, amax)
    T = 2.0 * Ta + Tv
    return DoubleSProfile(D, float(T), float(Tj), float(Ta), float(Tv), float(v_peak),
                          float(a_peak), jmax)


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
    vmax = _positive_limits(vmax, "vmax", n_axes)
    amax = _positive_limits(amax, "amax", n_axes)
    jmax = _positive_limits(jmax, "jmax", n_axes)
    ts = _positive_scalar(ts, "ts")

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
    vmax = _positive_limits(vmax, "vmax", 6)
    amax = _positive_limits(amax, "amax", 6)
    jmax = _positive_limits(jmax, "jmax", 6)
    ts = _positive_scalar(ts, "ts")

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
    edge = _positive_scalar(edge, "edge")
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
