"""Collision model: distances against closed forms and brute force, the collision stages of
the ladder on a constructed 6-UPS, the collision distance objective."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pkmjax import paper
from pkmjax.collision import capsules as C
from pkmjax.collision import distance as D
from pkmjax.math.rotations import euler_xyz
from pkmjax.synthesis import design
from pkmjax.synthesis.fitness import make_design_evaluator
from pkmjax.synthesis.ladder import COLLISION_STAGES, STAGE_NAMES, ladder_rows, stage_range
from pkmjax.synthesis.problem import Problem
from pkmjax.task.tasks import make_task, placement
from pkmjax.task.trajectory import cube_corners

V = lambda a: tuple(jnp.asarray(a, jnp.float64)[..., k] for k in range(3))


# ----------------------------------------------------------------------------- references

def _point_seg_np(p, a, b):
    d = b - a
    dd = d @ d
    t = 0.0 if dd == 0 else np.clip((p - a) @ d / dd, 0, 1)
    return np.linalg.norm(p - a - t * d)


def _golden(h, lo=0.0, hi=1.0, n=200):
    g = (np.sqrt(5) - 1) / 2
    a, b = lo, hi
    for _ in range(n):
        c, e = b - g * (b - a), a + g * (b - a)
        if h(c) <= h(e):
            b = e
        else:
            a = c
    return min(h(lo), h(hi), h((a + b) / 2))


def _seg_seg_ref(p1, q1, p2, q2):
    """Independent reference: the distance from p(s) to segment 2 is convex in s (distance
    to a convex set along a line), minimised by a 200-step golden-section search with the
    exact point-segment distance inside."""
    return _golden(lambda s: _point_seg_np(p1 + s * (q1 - p1), p2, q2))


def _seg_seg_dense(p1, q1, p2, q2, n=2001):
    s = np.linspace(0, 1, n)[:, None]
    a = p1 + s * (q1 - p1)
    b = p2 + s * (q2 - p2)
    return np.sqrt(np.min(np.sum((a[:, None] - b[None]) ** 2, -1)))


def _box_sdf_np(p, lo, hi):
    if np.all((p >= lo) & (p <= hi)):
        return -np.min(np.minimum(p - lo, hi - p))
    return np.linalg.norm(p - np.clip(p, lo, hi))


def _dist(p1, q1, p2, q2):
    return float(D.segment_segment_distance(V(p1), V(q1), V(p2), V(q2)))


# ----------------------------------------------------------------------------- distances

@pytest.mark.parametrize("case,expected", [
    # parallel, overlapping: the offset
    (([0, 0, 0], [1, 0, 0], [0.3, 0.2, 0], [1.4, 0.2, 0]), 0.2),
    # parallel, collinear, apart: the gap between the ends
    (([0, 0, 0], [1, 0, 0], [1.5, 0, 0], [2.5, 0, 0]), 0.5),
    # anti-parallel, shifted in two directions: end to end
    (([0, 0, 0], [1, 0, 0], [3, 0.3, 0.4], [2, 0.3, 0.4]), np.hypot(1.0, 0.5)),
    # crossing
    (([-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0]), 0.0),
    # touching at an end point
    (([0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 1, 1]), 0.0),
    # skew, perpendicular, common perpendicular inside both
    (([-1, 0, 0], [1, 0, 0], [0, -1, 0.7], [0, 1, 0.7]), 0.7),
    # zero-length first / second / both
    (([0.5, 0.3, 0], [0.5, 0.3, 0], [0, 0, 0], [1, 0, 0]), 0.3),
    (([0, 0, 0], [1, 0, 0], [2, 0, 0], [2, 0, 0]), 1.0),
    (([0, 0, 0], [0, 0, 0], [0, 3, 4], [0, 3, 4]), 5.0),
])
def test_segment_distance_closed_forms(case, expected):
    p1, q1, p2, q2 = (np.asarray(c, float) for c in case)
    assert abs(_dist(p1, q1, p2, q2) - expected) < 1e-12
    assert abs(_dist(p2, q2, p1, q1) - expected) < 1e-12  # symmetric
    assert abs(_dist(q1, p1, q2, p2) - expected) < 1e-12  # orientation-free


def test_segment_distance_random_and_nearly_parallel_vs_brute_force():
    rng = np.random.default_rng(0)
    cases = [rng.normal(size=(4, 3)) for _ in range(60)]
    for k in range(30):  # nearly parallel pairs, angles 1e-3 .. 1e-12
        p1, d, off = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3) * 0.1
        tilt = rng.normal(size=3) * 10.0 ** (-3 - k % 10)
        p2 = p1 + off + rng.normal() * d
        cases.append(np.stack([p1, p1 + d, p2, p2 + d * rng.uniform(0.5, 2) + tilt]))
    P = np.stack(cases)
    got = np.asarray(D.segment_segment_distance(*(V(P[:, i]) for i in range(4))))
    ref = np.array([_seg_seg_ref(*c) for c in cases])
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    for c, g in zip(cases[:10], got[:10]):  # dense sampling: an upper bound, close above
        dense = _seg_seg_dense(*c)
        assert g <= dense + 1e-12 and dense - g < 2e-3


def test_segment_distance_gradient_vs_finite_differences():
    rng = np.random.default_rng(1)
    f = lambda x: D.segment_segment_distance(*(V(x[3 * i:3 * i + 3]) for i in range(4)))
    grad = jax.grad(f)
    checked = 0
    for _ in range(20):
        x = rng.normal(size=12)
        g = np.asarray(grad(jnp.asarray(x)))
        fd = np.array([(f(x + e) - f(x - e)) / 2e-6 for e in np.eye(12) * 1e-6])
        if float(f(x)) > 1e-3:  # away from the non-smooth set at contact
            np.testing.assert_allclose(g, fd, atol=1e-6)
            checked += 1
    assert checked >= 15
    # finite (zero) gradients at contact and for degenerate segments
    for x in ([-1, 0, 0, 1, 0, 0, 0, -1, 0, 0, 1, 0], [0, 0, 0] * 4, [0, 0, 0, 0, 0, 0, 1, 0, 0, 1, 0, 0]):
        assert np.all(np.isfinite(np.asarray(grad(jnp.asarray(x, float)))))


def test_point_segment_and_box_distances_vs_numpy():
    rng = np.random.default_rng(2)
    lo, hi = np.array([-0.5, -0.2, 0.0]), np.array([0.5, 0.3, 1.0])
    pts = rng.normal(size=(200, 3)) * 0.6 + np.array([0, 0, 0.5])
    got = np.asarray(D.point_box_signed_distance(V(pts), tuple(lo), tuple(hi)))
    ref = np.array([_box_sdf_np(p, lo, hi) for p in pts])
    np.testing.assert_allclose(got, ref, atol=1e-12)
    a, b = rng.normal(size=(2, 50, 3))
    sq, _ = D.point_segment_distance_sq(V(pts[:50]), V(a), V(b))
    ref = np.array([_point_seg_np(p, x, y) for p, x, y in zip(pts[:50], a, b)])
    np.testing.assert_allclose(np.sqrt(np.asarray(sq)), ref, atol=1e-12)
    # cylinder: radial and axial closed forms
    cyl = lambda p: float(D.point_cylinder_signed_distance(V(p), (1.0, 2.0), 0.5, (0.0, 2.0)))
    assert abs(cyl([1.0, 3.0, 1.0]) - 0.5) < 1e-12  # 1 m from the axis
    assert abs(cyl([1.0, 2.0, 3.0]) - 1.0) < 1e-12  # above the top
    assert abs(cyl([1.0, 2.1, 1.0]) + 0.4) < 1e-12  # inside, 0.4 from the mantle
    assert abs(cyl([1.8, 2.0, 2.4]) - np.hypot(0.3, 0.4)) < 1e-12  # beyond the rim


def test_segment_box_distance_vs_dense_sampling():
    rng = np.random.default_rng(3)
    lo, hi = np.array([-0.5, -0.2, 0.0]), np.array([0.5, 0.3, 1.0])
    p, q = rng.normal(size=(2, 60, 3)) * 0.8 + np.array([0, 0, 0.5])
    got = np.asarray(D.segment_box_signed_distance(V(p), V(q), tuple(lo), tuple(hi)))
    t = np.linspace(0, 1, 2001)
    for k in range(60):
        h = lambda s: _box_sdf_np(p[k] + s * (q[k] - p[k]), lo, hi)
        dense = min(h(s) for s in t)
        assert got[k] <= dense + 1e-12  # never above a sampled value
        assert abs(got[k] - _golden(h)) < 1e-8  # the convex minimum, 200-step reference


# ----------------------------------------------------------------------------- model

def test_collision_model_validation_and_defaults():
    m = C.collision_model(installation_box=[[0, 0, 0], [1, 1, 1]],
                          obstacle_capsules=[[[0, 0, 0], [1, 0, 0], 0.1]])
    assert m.installation_box == ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    hash(m)  # static: part of a design space
    for bad in (dict(installation_box=[[0, 0, 0], [1, -1, 1]]), dict(clearance=-1.0),
                dict(trajectory_stride=0), dict(obstacle_capsules=[[[0, 0], [1, 0, 0], 1]]),
                dict(installation_cylinder=(0, 0, -1, 0, 1)), dict(radius=1.0)):
        with pytest.raises(ValueError):
            C.collision_model(**bad)
    assert design.DesignSpace.create("RUS").collision == C.CollisionModel()
    assert paper.design_space("III").collision is None
    assert paper.design_space("III", collision=True).collision == C.CollisionModel()
    # the paper ladder is the published one; the collision ladder adds six stages in order
    assert [r[0] for r in ladder_rows(False)] == list(range(1, 11))
    rows = ladder_rows(True)
    names = [STAGE_NAMES[r[0] - 1] for r in rows]
    assert names.index("range_corners") + 1 == names.index("self_collision_corners")
    assert names.index("obstacles_corners") + 1 == names.index("ik_trajectory")
    assert names.index("config_flip") + 1 == names.index("self_collision_trajectory")
    assert names.index("obstacles_trajectory") + 1 == names.index("condition")
    bands = [(lo, hi) for _, lo, hi, _ in rows]
    assert all(b[0][0] == b[1][1] for b in zip(bands, bands[1:]))  # contiguous, descending
    assert set(COLLISION_STAGES) <= set(names)


def test_pair_table_excludes_bodies_that_touch_by_construction():
    space = paper.design_space("III", collision=True)
    g = C.collision_geometry(space)
    pairs = {(g.names[a], g.names[b]) for a, b in zip(g.pair_a, g.pair_b)}
    # RRRS: joint 1 at A (zero offset), links 2-4 are bodies, the spherical joint is a point
    assert [n for n in g.names if n.startswith("leg 1 ")] == [
        "leg 1 link 2", "leg 1 link 3", "leg 1 link 4"]
    assert ("leg 1 link 2", "leg 1 link 3") not in pairs  # neighbours meet at joint 3
    assert ("leg 1 link 2", "leg 1 link 4") in pairs
    assert ("leg 1 link 2", "base A1-A2") not in pairs  # leg 1 starts at A1
    assert ("leg 2 link 2", "base A1-A2") not in pairs
    assert ("leg 3 link 2", "base A1-A2") in pairs
    assert ("leg 1 link 4", "platform B1-B2") not in pairs  # leg 1 ends at B1
    assert ("leg 1 link 3", "platform B1-B2") in pairs
    assert not any(a.startswith("base") and b.startswith("base") for a, b in pairs)
    assert ("leg 1 link 2", "leg 2 link 2") in pairs
    legs_only = C.collision_geometry(space, C.CollisionModel(plates=False))
    assert len(legs_only.names) == 18 and len(legs_only.pair_a) == len(
        [p for p in pairs if p[0].startswith("leg") and p[1].startswith("leg")])


def test_degenerate_design_collision_state_is_finite():
    """All free lengths zero (u = 0.5 maps them to 0): every link a point, all joints of a
    leg coincident; distances, stages and gradients stay finite."""
    space = paper.design_space("III", collision=C.CollisionModel(
        installation_box=((-5, -5, -5), (5, 5, 5)), obstacle_capsules=(((0, 0, 0), (0, 0, 1), 0.1),)))
    g = C.collision_geometry(space)
    u = np.full(space.n_dims, 0.5)
    q = jax.random.normal(jax.random.PRNGKey(0), (5, 6, 6))
    st = C.collision_state(g, space.to_robot(u), q)
    assert all(np.isfinite(np.asarray(v)) for v in st[:3])
    grad = jax.grad(lambda u: sum(C.collision_state(g, space.to_robot(u), q)[:3]))(jnp.asarray(u))
    assert np.all(np.isfinite(np.asarray(grad)))
    qn = q.at[2].set(jnp.nan)
    st2 = C.collision_state(g, space.to_robot(u), qn)
    assert all(np.isfinite(np.asarray(v)) for v in st2[:3])


# ----------------------------------------------------------------------------- stages

R_LINK = 26.7e-3 / 2
D_BOX, D_OBS = 0.004, 0.006


@pytest.fixture(scope="module")
def ups():
    """A 6-UPS (base joints in pairs) with an installation box and a point obstacle built
    around four designs: B (pair distance 0: the legs of a pair start at one point), A
    (large base: a base joint 4 mm outside the box), C (an obstacle 6 mm inside leg 1's
    capsule at its base joint), D (clear of all)."""
    corners = cube_corners(0.0, (0.5, 0.5, 0.0), 0.3)
    Lref, wp = placement(corners)
    task = make_task(0.0, ts=0.04, corners=corners)
    kw = dict(base="G6", platform="P1", r_base=(0.3, 1.5), r_plf=(0.1, 0.6),
              base_parameters=[(0.0, 0.8)], p_scale=None, prismatic_limits=(0.3, 4.0),
              reference_length=Lref, world_pos=tuple(wp))
    designs = {"B": [0.18, 0.0, 0.0], "A": [0.9, 0.0, 0.9], "C": [0.18, 0.0, 0.9],
               "D": [0.4, 0.0, 0.9]}
    plain = design.DesignSpace.create("UPS", **kw)

    def base_points(u):
        r = plain.to_robot(jnp.asarray(u))
        return np.asarray(r.base_pos) @ np.asarray(r.world_rot).T + np.asarray(r.world_pos)

    xmax = base_points(designs["A"])[:, 0].max() + R_LINK - D_BOX
    # below leg 1's base joint A1 (the link goes up from A1, so A1 is its closest point;
    # the thin base ring's capsules through A1 stay clear)
    obstacle = base_points(designs["C"])[0] - np.array([0, 0, R_LINK - D_OBS])
    model = C.collision_model(plate_radius=0.002,
                              installation_box=((-10, -10, -10), (xmax, 10, 10)),
                              obstacle_capsules=((tuple(obstacle), tuple(obstacle), 0.0),))
    space = design.DesignSpace.create("UPS", collision=model, **kw)
    evaluate = make_design_evaluator(space, with_solution=True)
    problem = Problem(space, task)
    diag, q = evaluate(np.asarray(list(designs.values())), task, problem.limits)
    out = {k: (jax.tree.map(lambda v: np.asarray(v[i]), diag), np.asarray(q[i]))
           for i, k in enumerate(designs)}
    return space, out, task


def _rho(diag, scale=0.1):
    lo, hi = stage_range(int(diag.stage), collision=True)
    frac = (float(diag.fitness) - lo) / (hi - lo)
    return scale * np.tan(frac * np.pi / 2)


def test_constructed_self_collision_lands_in_its_stage(ups):
    _, out, _ = ups
    diag_b, diag_d = out["B"][0], out["D"][0]
    assert STAGE_NAMES[int(diag_b.stage) - 1] == "self_collision_corners"
    lo, hi = stage_range(int(diag_b.stage), collision=True)
    assert lo <= diag_b.fitness < hi
    # the legs of each of the three pairs start at one point: their capsules overlap by
    # 2 r, and each leg touches the base ring's capsule that starts at its partner's (equal)
    # coupling point, by r + r_plate
    assert abs(_rho(diag_b) - (3 * 2 * R_LINK + 6 * (R_LINK + 0.002))) < 1e-9
    assert int(diag_d.stage) == 0 and diag_d.fitness < 1e3  # legs apart: valid


def test_installation_space_and_obstacle_rho(ups):
    _, out, _ = ups
    a, c = out["A"][0], out["C"][0]
    assert STAGE_NAMES[int(a.stage) - 1] == "installation_corners"
    assert abs(_rho(a) - D_BOX) < 1e-9
    assert STAGE_NAMES[int(c.stage) - 1] == "obstacles_corners"
    assert abs(_rho(c) - D_OBS) < 1e-9


def test_collision_distance_vs_dense_sampling(ups):
    """The valid design's collision distance against an independent brute force: the
    legs' straight links A_i -> B_i at every trajectory sample, sampled densely, and the
    base and platform rings (thin), all pairs the table checks, and the point obstacle;
    the closest candidates then by the exact reference distance."""
    space, out, task = ups
    diag, q = out["D"]
    robot = space.to_robot(jnp.asarray([0.4, 0.0, 0.9]))
    R0, r0 = np.asarray(robot.world_rot), np.asarray(robot.world_pos)
    A = np.asarray(robot.base_pos) @ R0.T + r0
    # the legs are straight: B_i from the platform poses alone (corners and samples), no IK
    poses = np.concatenate([np.asarray(task.corners), np.asarray(task.x)])
    B = []
    for x in poses:
        RP = np.asarray(euler_xyz(jnp.asarray(x[3:]))) @ np.asarray(robot.ee_rot).T
        B.append(x[:3] - RP @ np.asarray(robot.ee_pos) + np.asarray(robot.plf_pos) @ RP.T)
    B = np.asarray(B)  # (K + T, m, 3)
    s = np.linspace(0, 1, 51)[:, None]
    cand = []  # (coarse gap, segments, radii) over every sample and checked pair
    for t in range(len(B)):
        segs = [(A[i], B[t, i], R_LINK) for i in range(6)]
        rings = [(A[i], A[(i + 1) % 6], 0.002) for i in range(6)] + \
                [(B[t, i], B[t, (i + 1) % 6], 0.002) for i in range(6)]
        for i in range(6):
            others = [(j, segs[j]) for j in range(i + 1, 6)] + [
                (6 + k, r) for k, r in enumerate(rings)
                if not (i in (k % 6, (k + 1) % 6))]  # leg i meets the rings at A_i, B_i
            a = segs[i][0] + s * (segs[i][1] - segs[i][0])
            for _, (p0, p1, r) in others:
                b = p0 + s * (p1 - p0)
                d = np.sqrt(np.min(np.sum((a[:, None] - b[None]) ** 2, -1)))
                cand.append((d - R_LINK - r, segs[i][:2] + (p0, p1), R_LINK + r))
        obstacle = np.asarray(space.collision.obstacle_capsules[0][0])
        for p0, p1, r in segs + rings:  # every body against the point obstacle
            cand.append((_point_seg_np(obstacle, p0, p1) - r, (p0, p1, obstacle, obstacle), r))
        for p0, p1, _ in rings[:6]:  # base ring against platform ring
            a = p0 + s * (p1 - p0)
            for p2, p3, _ in rings[6:]:
                b = p2 + s * (p3 - p2)
                d = np.sqrt(np.min(np.sum((a[:, None] - b[None]) ** 2, -1)))
                cand.append((d - 0.004, (p0, p1, p2, p3), 0.004))
    cand.sort(key=lambda c: c[0])
    exact = min(_seg_seg_ref(*c[1]) - c[2] for c in cand[:30])
    got = float(diag.collision_distance)
    assert got > 0
    assert abs(got - exact) < 1e-9


def test_collision_distance_objective_needs_a_model():
    with pytest.raises(ValueError, match="collision model"):
        Problem(paper.design_space("III"), objectives="collision_distance")
