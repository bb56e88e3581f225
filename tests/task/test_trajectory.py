"""Tests of pkmjax.task.trajectory against independent derivations.

Reference durations are derived here in two ways that do not share code with the module:
closed forms for the four limiting cases (worked out in the comments), and a bisection on the
peak velocity of the symmetric rest-to-rest profile (``_reference_duration``).
"""
import math

import numpy as np
import pytest

from pkmjax.task.double_s import double_s_profile
from pkmjax.task.trajectory import (
    CUBE_EDGES,
    bounding_box_diagonal,
    cube_corners,
    max_tilt_deg,
    multipoint_trajectory,
    reference_trajectory,
    synchronised_segment,
)

VMAX, AMAX, JMAX, TS = 1.0, 3.0, 30.0, 0.01
REL = 1e-9  # "tiny tolerance" on the bounds


def _reference_duration(h, vmax, amax, jmax):
    """Minimum rest-to-rest time, derived independently via the peak velocity vp.

    Going 0 -> vp as fast as possible under (amax, jmax) takes
        Ta(vp) = 2 sqrt(vp / jmax)        if vp <= amax^2 / jmax (jerk up, jerk down),
        Ta(vp) = vp / amax + amax / jmax  otherwise (ramp, plateau at amax, ramp),
    and covers vp Ta / 2 (the velocity curve is point-symmetric about (Ta/2, vp/2)).  Going
    0 -> vp -> 0 covers d(vp) = vp Ta(vp), increasing in vp.  If d(vmax) <= h, cruise at vmax
    for (h - d(vmax)) / vmax; otherwise vp solves d(vp) = h (bisection) and there is no cruise.
    T = 2 Ta(vp) + cruise.
    """
    def ta(v):
        return 2.0 * math.sqrt(v / jmax) if v <= amax ** 2 / jmax else v / amax + amax / jmax

    if h == 0.0:
        return 0.0
    if vmax * ta(vmax) <= h:
        return 2.0 * ta(vmax) + (h - vmax * ta(vmax)) / vmax
    lo, hi = 0.0, vmax
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid * ta(mid) < h:
            lo = mid
        else:
            hi = mid
    return 2.0 * ta(0.5 * (lo + hi))


def _dense(prof, n=4001):
    t = np.linspace(0.0, prof.duration, n)
    q, v, a = prof.evaluate(t)
    return t, q, v, a


# ------------------------------------------------------------------------------------------
# single-axis profile
# ------------------------------------------------------------------------------------------

def test_duration_neither_limit_reached():
    # Jerk +j for Tj, -j for Tj (accel), then mirrored: peak a = j Tj, peak v = j Tj^2.
    # The accelerating half covers (v_peak / 2) * 2 Tj = j Tj^3, so h = 2 j Tj^3,
    # Tj = (h / (2 j))^(1/3) and T = 4 Tj = 4 (h / (2 j))^(1/3) = 2 (4 h / j)^(1/3).
    h = 0.001
    T_hand = 2.0 * (4.0 * h / JMAX) ** (1.0 / 3.0)
    assert JMAX * (T_hand / 4) < AMAX and JMAX * (T_hand / 4) ** 2 < VMAX  # case check
    prof = double_s_profile(h, VMAX, AMAX, JMAX)
    assert prof.duration == pytest.approx(T_hand, rel=1e-12)
    assert prof.duration == pytest.approx(_reference_duration(h, VMAX, AMAX, JMAX), rel=1e-9)


def test_duration_amax_reached_vmax_not():
    # Tj = a/j; accelerate during Ta to vp = a (Ta - Tj), no cruise.  The distance is
    # h = vp * Ta (each half covers vp Ta / 2), so a Ta^2 - a Tj Ta - h = 0 and
    # Ta = (Tj + sqrt(Tj^2 + 4 h / a)) / 2, T = 2 Ta.  Cube edge: h = 0.3 -> T = 0.7403 s.
    h = 0.3
    Tj = AMAX / JMAX
    Ta = 0.5 * (Tj + math.sqrt(Tj ** 2 + 4 * h / AMAX))
    assert Ta >= 2 * Tj and AMAX * (Ta - Tj) < VMAX  # case check
    prof = double_s_profile(h, VMAX, AMAX, JMAX)
    assert prof.duration == pytest.approx(2 * Ta, rel=1e-12)
    assert prof.duration == pytest.approx(_reference_duration(h, VMAX, AMAX, JMAX), rel=1e-9)
    assert prof.a_peak == pytest.approx(AMAX)
    print(f"cube edge duration: {prof.duration:.6f} s")


def test_duration_vmax_and_amax_reached():
    # Ta = Tj + vmax / a with Tj = a / j (ramp, plateau, ramp).  Accel and decel cover
    # vmax Ta together, the cruise covers vmax Tv, so h = vmax (Ta + Tv) and
    # T = 2 Ta + Tv = h / vmax + Ta = h / vmax + vmax / a + a / j.
    h = 2.0
    T_hand = h / VMAX + VMAX / AMAX + AMAX / JMAX
    prof = double_s_profile(-h, VMAX, AMAX, JMAX)
    assert prof.duration == pytest.approx(T_hand, rel=1e-12)
    assert prof.v_peak == pytest.approx(VMAX) and prof.a_peak == pytest.approx(AMAX)


def test_duration_vmax_reached_amax_not():
    # vmax j < a^2: reaching vmax needs only the two jerk ramps, vmax = j Tj^2, Ta = 2 Tj,
    # and as above T = h / vmax + Ta = h / vmax + 2 sqrt(vmax / j).
    vmax, amax, jmax, h = 0.1, 3.0, 30.0, 1.0
    assert vmax * jmax < amax ** 2
    prof = double_s_profile(h, vmax, amax, jmax)
    assert prof.duration == pytest.approx(h / vmax + 2 * math.sqrt(vmax / jmax), rel=1e-12)
    assert prof.a_peak == pytest.approx(math.sqrt(vmax * jmax))


def test_zero_distance():
    prof = double_s_profile(0.0, VMAX, AMAX, JMAX)
    assert prof.duration == 0.0
    q, v, a = prof.evaluate(np.array([0.0, 0.5]))
    assert np.all(q == 0) and np.all(v == 0) and np.all(a == 0)


@pytest.mark.parametrize("seed", range(4))
def test_random_profiles_bounds_and_duration(seed):
    rng = np.random.default_rng(seed)
    for _ in range(25):
        D = rng.choice([-1, 1]) * 10 ** rng.uniform(-4, 1)
        vmax, amax, jmax = 10 ** rng.uniform(-1, 1), 10 ** rng.uniform(-1, 1.5), \
            10 ** rng.uniform(0, 2.5)
        prof = double_s_profile(D, vmax, amax, jmax)
        assert prof.duration == pytest.approx(_reference_duration(abs(D), vmax, amax, jmax),
                                              rel=1e-7)
        t, q, v, a = _dense(prof)
        assert np.max(np.abs(v)) <= vmax * (1 + REL)
        assert np.max(np.abs(a)) <= amax * (1 + REL)
        # jerk: slope of a between samples
        assert np.max(np.abs(np.diff(a) / np.diff(t))) <= jmax * (1 + 1e-6)
        # rest to rest, exact end points, monotone in the direction of D
        assert q[0] == 0.0 and q[-1] == D
        assert v[0] == v[-1] == a[0] == a[-1] == 0.0
        assert np.all(np.sign(D) * np.diff(q) >= -1e-15 * abs(D))
        # reported peaks agree with the samples and respect the bounds
        assert np.max(np.abs(v)) <= prof.v_peak * (1 + REL)
        assert np.max(np.abs(a)) <= prof.a_peak * (1 + REL)
        assert prof.v_peak <= vmax * (1 + REL) and prof.a_peak <= amax * (1 + REL)


def test_profile_derivatives_consistent():
    # v and a must be the derivatives of q: central differences on a fine grid.
    prof = double_s_profile(0.3, VMAX, AMAX, JMAX)
    h = 1e-4
    t = np.linspace(h, prof.duration - h, 997)
    q_p, v_p, _ = prof.evaluate(t + h)
    q_m, v_m, _ = prof.evaluate(t - h)
    _, v, a = prof.evaluate(t)
    # |FD(q) - v| <= j h^2 / 6 ; |FD(v) - a| <= j h / 2
    assert np.max(np.abs((q_p - q_m) / (2 * h) - v)) <= JMAX * h ** 2 / 6 + 1e-10
    assert np.max(np.abs((v_p - v_m) / (2 * h) - a)) <= JMAX * h / 2 + 1e-10


# ------------------------------------------------------------------------------------------
# synchronised segment
# ------------------------------------------------------------------------------------------

def test_synchronised_segment():
    p0 = np.array([0.5, 0.5, 0.0, 0.0, 0.1, 0.0])
    p1 = np.array([0.8, 0.45, -0.1, 0.2, 0.1, -0.05])  # axis 4 does not move
    seg = synchronised_segment(p0, p1, VMAX, AMAX, JMAX, TS)
    D = p1 - p0
    Ti = np.array([_reference_duration(abs(d), VMAX, AMAX, JMAX) for d in D])
    np.testing.assert_allclose(seg.axis_durations, Ti, rtol=1e-9)
    assert seg.slowest_duration == pytest.approx(Ti.max())
    n = seg.x.shape[0] - 1
    # sampled duration: slowest axis rounded up to a whole number of samples
    assert n == math.ceil(Ti.max() / TS - 1e-9)
    assert seg.duration == pytest.approx(n * TS)
    np.testing.assert_allclose(seg.t, np.arange(n + 1) * TS)
    moving = D != 0
    # every moving axis leaves p0 at the first step and arrives only at the last sample
    assert np.all(seg.x[1, moving] != p0[moving])
    assert np.all(np.abs(seg.x[:-1, moving] - p1[moving]) > 0)
    np.testing.assert_array_equal(seg.x[0], p0)
    np.testing.assert_array_equal(seg.x[-1], p1)
    np.testing.assert_array_equal(seg.x[:, ~moving], np.broadcast_to(p0[~moving], (n + 1, 1)))
    # same duration for all axes: each (point-symmetric) profile spans exactly [0, n ts], so
    # its velocity is symmetric about the middle sample and its acceleration antisymmetric
    np.testing.assert_allclose(seg.xd, seg.xd[::-1], atol=1e-12)
    np.testing.assert_allclose(seg.xdd, -seg.xdd[::-1], atol=1e-12)
    # stretched profiles: velocity scaled by T_i/T_s, acceleration by (T_i/T_s)^2
    for i in np.flatnonzero(moving):
        r = Ti[i] / seg.duration
        ref = double_s_profile(D[i], VMAX, AMAX, JMAX)
        np.testing.assert_allclose(np.max(np.abs(seg.xd[:, i])), ref.v_peak * r, rtol=1e-2)
    assert np.max(np.abs(seg.xd)) <= VMAX * (1 + REL)
    assert np.max(np.abs(seg.xdd)) <= AMAX * (1 + REL)


def test_synchronised_segment_no_motion():
    p = np.full(6, 0.25)
    seg = synchronised_segment(p, p, VMAX, AMAX, JMAX, TS)
    assert seg.x.shape == (1, 6) and seg.duration == 0.0
    np.testing.assert_array_equal(seg.x[0], p)


# ------------------------------------------------------------------------------------------
# multipoint / reference trajectory
# ------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def ref45():
    return reference_trajectory(45.0, ts=TS)


def test_trajectory_finite_differences(ref45):
    tr = ref45
    # The concatenation is one C^1-in-acceleration function of time with |jerk| <= jmax
    # (stretching only lowers the jerk; rests have zero jerk), so by Taylor's theorem
    #   |(x[i+1] - x[i-1]) / (2 ts) - xd[i]|        <= jmax ts^2 / 6,
    #   |(x[i+1] - 2 x[i] + x[i-1]) / ts^2 - xdd[i]| <= jmax ts / 3,
    # and the second difference is exact where the jerk is constant over [t-ts, t+ts].
    x, xd, xdd = tr.x, tr.xd, tr.xdd
    fd_v = (x[2:] - x[:-2]) / (2 * TS)
    fd_a = (x[2:] - 2 * x[1:-1] + x[:-2]) / TS ** 2
    err_v = np.abs(fd_v - xd[1:-1])
    err_a = np.abs(fd_a - xdd[1:-1])
    assert np.max(err_v) <= JMAX * TS ** 2 / 6 * (1 + 1e-6) + 1e-9
    assert np.max(err_a) <= JMAX * TS / 3 * (1 + 1e-6) + 1e-7
    # exactness away from jerk switches: most samples match to round-off
    assert np.mean(err_a < 1e-6) > 0.8
    np.testing.assert_allclose(np.diff(tr.t), TS)
    assert tr.t[0] == 0.0


def test_trajectory_rests_at_corners(ref45):
    tr = ref45
    corners = cube_corners(45.0)
    assert tr.corner_index.shape == (17,)
    np.testing.assert_array_equal(tr.x[tr.corner_index], corners)
    np.testing.assert_array_equal(tr.xd[tr.corner_index], 0.0)
    np.testing.assert_array_equal(tr.xdd[tr.corner_index], 0.0)
    assert tr.corner_index[0] == 0 and tr.corner_index[-1] == len(tr.t) - 1
    # one-sample pause: the sample after each intermediate corner is the same corner at rest
    after = tr.corner_index[1:-1] + 1
    np.testing.assert_array_equal(tr.x[after], corners[1:-1])
    np.testing.assert_array_equal(tr.xd[after], 0.0)
    np.testing.assert_array_equal(tr.xdd[after], 0.0)
    # ... and then it moves on
    assert np.all(np.any(tr.x[after + 1] != corners[1:-1], axis=1))
    assert np.max(np.abs(tr.xd)) <= VMAX * (1 + REL)
    assert np.max(np.abs(tr.xdd)) <= AMAX * (1 + REL)


def test_cube_corners_geometry():
    c = cube_corners(0.0)
    assert c.shape == (17, 6)
    np.testing.assert_allclose(c.min(axis=0)[:3], [0.5, 0.2, -0.3], atol=1e-12)
    np.testing.assert_allclose(c.max(axis=0)[:3], [0.8, 0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(c[0, :3], [0.5, 0.5, 0.0])
    # each edge has length 0.3 along one axis, in the specified order
    d = np.diff(c[:, :3], axis=0)
    expected = {"+x": [1, 0, 0], "-x": [-1, 0, 0], "+y": [0, 1, 0], "-y": [0, -1, 0],
                "+z": [0, 0, 1], "-z": [0, 0, -1]}
    order = "+x -y -x -z +z +y -z +x +z -z -y +z -z -x +y +z".split()
    np.testing.assert_allclose(d, 0.3 * np.array([expected[o] for o in order]), atol=1e-12)
    np.testing.assert_array_equal(CUBE_EDGES, [expected[o] for o in order])
    np.testing.assert_array_equal(c[:, 3:], 0.0)
    assert bounding_box_diagonal(c) == pytest.approx(math.sqrt(3) * 0.3)
    assert bounding_box_diagonal(c) == pytest.approx(0.52, abs=0.001)


def test_cube_corners_orientation():
    max_deg = 30.0
    c = cube_corners(max_deg)
    step = 2 * math.radians(max_deg) / 17
    ax, ay = 0.0, 0.0
    for k in range(1, 18):  # 1-based corner number, loop-built independently
        if k >= 2:
            if k % 2 == 0:
                ax += step
            else:
                ay += step
        np.testing.assert_allclose(c[k - 1, 3:], [ax, ay, 0.0], atol=1e-14)
    assert ax == pytest.approx(16 / 17 * math.radians(max_deg))


def test_reference_sample_count_and_edge_duration():
    tr = reference_trajectory(0.0, ts=TS)
    # each of the 16 edges: n = ceil(T_edge / ts) intervals, plus one pause sample per
    # intermediate corner and the initial sample: N = 16 n + 15 + 1
    T_edge = _reference_duration(0.3, VMAX, AMAX, JMAX)
    n = math.ceil(T_edge / TS)
    print(f"edge duration {T_edge:.4f} s, {n} intervals/edge, total samples {len(tr.t)}, "
          f"total time {tr.t[-1]:.2f} s")
    assert 0.70 < T_edge < 0.78
    np.testing.assert_array_equal(np.diff(tr.corner_index), [n] + [n + 1] * 15)
    assert len(tr.t) == 16 * n + 16
    assert 1100 <= len(tr.t) <= 1300
    assert 11.0 < tr.t[-1] < 13.0
    assert tr.x.shape == tr.xd.shape == tr.xdd.shape == (len(tr.t), 6)
    assert tr.x.dtype == np.float64


def _tilt_via_rotation(x):
    """Independent tilt: build Rx(a) Ry(b) Rz(c) explicitly, angle of its z column to world z."""
    out = []
    for a, b, c in x[:, 3:6]:
        rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
        ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
        rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
        z = (rx @ ry @ rz)[:, 2]
        out.append(math.degrees(math.acos(np.clip(z[2] / np.linalg.norm(z), -1, 1))))
    return max(out)


@pytest.mark.parametrize("nominal", [0, 10, 20, 30, 45, 60, 75, 90])
def test_max_tilt(nominal):
    tr = reference_trajectory(nominal, ts=0.05)  # coarse sampling keeps this fast
    tilt = max_tilt_deg(tr.x)
    print(f"nominal {nominal} deg -> max tilt {tilt:.3f} deg")
    assert tilt == pytest.approx(_tilt_via_rotation(tr.x), abs=1e-7)
    # angles grow monotonically along the path, so the maximum is at the final corner, where
    # a = b = 16/17 nominal and cos(tilt) = cos(a) cos(b)
    a = math.radians(nominal) * 16 / 17
    assert tilt == pytest.approx(math.degrees(math.acos(math.cos(a) ** 2)), abs=1e-9)
    # the project's table: 0, 13, 26, 39, 57, 72, 84, 90 (rounded)
    table = {0: 0, 10: 13, 20: 26, 30: 39, 45: 57, 60: 72, 75: 84, 90: 90}
    assert abs(tilt - table[nominal]) < 0.75


# ------------------------------------------------------------------------------------------
# validation
# ------------------------------------------------------------------------------------------

def test_validation_errors():
    good = cube_corners(0.0)
    with pytest.raises(ValueError, match="at least two corners"):
        multipoint_trajectory(good[:1])
    bad = good.copy()
    bad[3, 2] = np.nan
    with pytest.raises(ValueError, match="finite"):
        multipoint_trajectory(bad)
    bad[3, 2] = np.inf
    with pytest.raises(ValueError, match="finite"):
        multipoint_trajectory(bad)
    with pytest.raises(ValueError, match=r"shape \(K, 6\)"):
        multipoint_trajectory(good[:, :5])
    with pytest.raises(ValueError, match=r"shape \(K, 6\)"):
        multipoint_trajectory(good[0])
    for kw in ({"vmax": 0.0}, {"amax": -1.0}, {"jmax": np.inf}, {"ts": 0.0}, {"ts": -0.01},
               {"vmax": np.nan}):
        name = next(iter(kw))
        with pytest.raises(ValueError, match=name):
            multipoint_trajectory(good, **kw)
    with pytest.raises(ValueError, match=r"\[0, 90\]"):
        cube_corners(-1.0)
    with pytest.raises(ValueError, match=r"\[0, 90\]"):
        cube_corners(90.5)
    with pytest.raises(ValueError, match="vmax"):
        double_s_profile(1.0, 0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="distance"):
        double_s_profile(np.nan, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="same length"):
        synchronised_segment(np.zeros(6), np.zeros(5), 1.0, 1.0, 1.0, 0.01)


# ------------------------------------------------------------- tasks of lower-mobility robots

def test_pick_and_place_cycle_is_25_305_25_mm_and_back():
    from pkmjax.task.trajectory import pick_and_place_corners
    c = pick_and_place_corners(start=(0.1, -0.2, -0.5), direction_deg=90.0, rotation_deg=30.0)
    assert c.shape == (7, 6)
    steps = np.diff(c[:, :3], axis=0)
    np.testing.assert_allclose(steps, [[0, 0, 0.025], [0, 0.305, 0], [0, 0, -0.025],
                                       [0, 0, 0.025], [0, -0.305, 0], [0, 0, -0.025]],
                               atol=1e-15)
    np.testing.assert_allclose(c[0], c[-1])
    np.testing.assert_allclose(np.rad2deg(c[:, 5]), [0, 0, 30, 30, 30, 0, 0])
    assert np.all(c[:, 3:5] == 0)
    with pytest.raises(ValueError, match="start must be a finite 3-vector"):
        pick_and_place_corners(start=(0, 0))
    with pytest.raises(ValueError, match="across"):
        pick_and_place_corners(across=-1)


def test_planar_path_stays_in_the_plane():
    from pkmjax.task.trajectory import multipoint_trajectory, planar_corners
    c = planar_corners(start=(0.5, 0.25), edge=0.1, rotation_deg=15.0)
    assert c.shape == (5, 6) and np.all(c[:, 2:5] == 0)
    np.testing.assert_allclose(np.abs(np.diff(c[:, :2], axis=0)).sum(1), 0.1)
    np.testing.assert_allclose(np.rad2deg(c[:, 5]), [0, 15, -15, 15, 0])
    tr = multipoint_trajectory(c, ts=0.01)
    assert np.all(tr.x[:, 2:5] == 0) and np.all(tr.xd[:, 2:5] == 0)
    with pytest.raises(ValueError, match="finite 2-vector"):
        planar_corners(start=(0, 0, 0))
