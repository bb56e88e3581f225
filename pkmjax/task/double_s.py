"""The time-optimal jerk-limited rest-to-rest profile of one axis ("double S", Biagiotti &
Melchiorri, *Trajectory Planning for Automatic Machines and Robots*, Sec. 3.4, specialised to
v0 = v1 = 0); plain numpy, float64.  :mod:`pkmjax.task.trajectory` builds multi-axis moves on it.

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

__all__ = ["DoubleSProfile", "double_s_profile"]


# --------------------------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------------------------

def positive_scalar(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return v


def positive_limits(value, name: str, n_axes: int) -> np.ndarray:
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
    vmax = positive_scalar(vmax, "vmax")
    amax = positive_scalar(amax, "amax")
    jmax = positive_scalar(jmax, "jmax")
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
