"""The hierarchical fitness: stage ranges, designs that violate each stage in turn, finiteness
(also property-based, for any vector), packed vs every-stage evaluation, and a tiny
deterministic PSO."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pkmjax as pk
from pkmjax import paper
from pkmjax.optim import optimise
from pkmjax.synthesis import fitness as F
from pkmjax.task.trajectory import cube_corners


# the reference cube at tilt 0, sampled at Ts = 0.04 (keeps run times small)
@pytest.fixture(scope="module")
def task():
    return pk.task.tasks.make_task(0.0, ts=0.04)


# a shortened trajectory for the tiny PSO: the first two cube edges
SHORT_CORNERS = cube_corners(0.0)[:3]


@pytest.fixture(scope="module")
def fit3(task):
    f = F.make_fitness(paper.design_space("III"), task)
    return f, f


def test_f_norm_saturates_below_one():
    rho = jnp.array([0.0, 1e-6, 1.0, 1e6, 1e300, jnp.inf, jnp.nan])
    v = pk.synthesis.objectives.f_norm(rho)
    assert bool(jnp.all((v >= 0) & (v < 1)))
    assert float(v[0]) == 0.0 and np.all(np.diff(np.asarray(v[:6])) >= 0)


@given(st.floats(min_value=0, max_value=1e308, allow_nan=False), st.floats(min_value=1e-6, max_value=1e6))
@settings(max_examples=200, deadline=None)
def test_f_norm_property(rho, scale):
    v = float(pk.synthesis.objectives.f_norm(jnp.asarray(rho), scale))
    assert 0.0 <= v < 1.0


def test_stage_ranges_never_overlap():
    ranges = list(pk.synthesis.ladder.STAGE_RANGES) + [(0.0, pk.synthesis.types.VALID_BELOW)]
    for (lo1, hi1), (lo2, hi2) in zip(ranges[:-1], ranges[1:]):
        assert lo1 < hi1 and lo2 < hi2
        assert hi2 <= lo1  # the later stage lies entirely below the earlier one
    # a stage value with f_norm < 1 never reaches the stage's upper end (except the linear
    # stages 5 and 8, whose top is reached only for a failure at sample 0)
    for stage in pk.synthesis.ladder.LADDER:
        frac = float(pk.synthesis.objectives.f_norm(jnp.asarray(1e300))) if stage.scale else 1.0
        top = stage.lo + (stage.hi - stage.lo) * frac
        assert stage.lo < top < stage.hi or (stage.scale is None and top <= stage.hi)


def _stage(fit, u, task, space_changes=None, **limit_changes):
    """Fitness of design u (evaluated in a swarm of 16 copies, the shape the other tests use,
    so the compiled fitness is shared); ``space_changes``: fields of robot III's design
    space to change (its robot limits: the same compiled program)."""
    f, fj = fit
    lim = pk.synthesis.settings.default_limits()._replace(**limit_changes)
    if space_changes:
        f = F.make_fitness(paper.design_space("III").replace(**space_changes), task)
    val, d = f(jnp.tile(jnp.asarray(u)[None], (16, 1)), task, lim)
    return float(val[0]), int(d.stage[0]), jax.tree.map(lambda a: a[0], d)


def _in_range(value, stage):
    lo, hi = pk.synthesis.ladder.STAGE_RANGES[stage - 1]
    return lo <= value <= hi


def test_valid_design_and_its_objective(fit3, task):
    u = paper.EXAMPLE_DESIGNS["III"]
    val, stage, d = _stage(fit3, u, task)
    assert stage == 0 and val < pk.synthesis.types.VALID_BELOW
    np.testing.assert_allclose(val, 1e3 * 2 / np.pi * np.arctan(float(d.energy) / 100.0), rtol=1e-12)


def test_geometric_stages_by_construction(fit3, task):
    spec = paper.robot_spec("III")
    lo, hi = paper.bounds(spec, pk.task.scenario.get_scenario("paper"))
    norm = lambda phys: (np.asarray(phys) - lo) / (hi - lo)
    # 1: tiny robot, legs cannot bridge |r_base - r_plf| = 1.7 m
    u1 = norm([1e-3 * 0.52, 2.0, 0.3, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1, 0.0, 0.0, 0.0])
    val, stage, _ = _stage(fit3, u1, task)
    assert stage == 1 and _in_range(val, 1)
    # 2: legs (0.75 m) bridge the radii difference (0.7 m) but not the height to the task
    u2 = norm([0.5, 1.0, 0.3, 1.0, 1.0, 1.0, 0.5, 0.5, 0.5, 0.0, 0.0, 0.0])
    val, stage, _ = _stage(fit3, u2, task)
    assert stage == 2 and _in_range(val, 2)
    # 3: long enough, but all joint axes parallel (alpha = 0): a planar chain cannot leave the
    # base plane, so every corner IK fails
    u3 = norm([1.0, 1.0, 0.3, 0.0, 0.0, 0.0, 0.7, 0.7, 0.7, 0.0, 0.0, 0.0])
    val, stage, _ = _stage(fit3, u3, task)
    assert stage == 3 and _in_range(val, 3)


_ALU = paper.design_space("III").mass_model


@pytest.mark.parametrize("stage,space_changes,changes", [
    (4, dict(range_revolute_active=1e-6), {}),     # any motion of the active joint exceeds it
    (5, {}, dict(traj_fail_tol=1e-300)),           # no residual is that small
    (7, dict(qd_max_revolute=1e-6), {}),
    (8, {}, dict(flip_rel=1e-300)),                # any FD mismatch counts as a flip
    (9, {}, dict(cond_limit=1.0)),
    (10, dict(mass_model=_ALU._replace(yield_strength=1.0)), {}),
])
def test_each_later_stage_by_construction(fit3, task, stage, space_changes, changes):
    val, got, _ = _stage(fit3, paper.EXAMPLE_DESIGNS["III"], task, space_changes, **changes)
    assert got == stage and _in_range(val, stage)


def test_the_design_spaces_speed_limit_and_material_decide_stages_7_and_10(fit3, task):
    """The robot's limits belong to its design space: a design valid at the default speed
    limit fails stage 7 at a tenth of it, and the stress margin of stage 10 follows the
    yield strength of the space's material (same stresses, ratio scaled by 300 / 355 MPa
    for steel S355's yield; a twentieth of aluminium's yield fails stage 10).  These spaces
    differ from robot III's only in their robot limits, so they share its program."""
    u = paper.EXAMPLE_DESIGNS["III"]
    space = paper.design_space("III")
    _, stage, d = _stage(fit3, u, task)
    assert stage == 0
    speed = float(d.active_velocity)
    assert speed > 0.1 * space.qd_max_revolute, "the example must move fast enough to fail"
    _, stage, _ = _stage(fit3, u, task, dict(qd_max_revolute=space.qd_max_revolute / 10))
    assert stage == 7
    steel = pk.sections.catalogue.MATERIALS["steel-S355"].yield_strength
    mm = space.mass_model
    _, stage, ds = _stage(fit3, u, task, dict(mass_model=mm._replace(yield_strength=steel)))
    assert stage == 0
    np.testing.assert_allclose(float(ds.stress_ratio),
                               float(d.stress_ratio) * mm.yield_strength / steel, rtol=1e-12)
    np.testing.assert_allclose(float(ds.energy), float(d.energy), rtol=1e-14)
    assert float(d.stress_ratio) * 20 > 1
    _, stage, _ = _stage(fit3, u, task,
                         dict(mass_model=mm._replace(yield_strength=mm.yield_strength / 20)))
    assert stage == 10


def test_trajectory_range_stage(fit3, task):
    # With rest-to-rest straight edges the joint extremes tend to sit at the corners, so the
    # corner check is given only the first two corners (the second repeated, to keep the
    # compiled shapes) while the trajectory still runs the whole cube.  A passive range limit
    # between the largest corner range and the largest trajectory range then passes stage 4
    # and violates stage 6.
    c = np.asarray(task.corners)
    sub = task._replace(corners=jnp.asarray(np.concatenate([c[:1], np.repeat(c[1:2], len(c) - 1, 0)])))
    u = paper.EXAMPLE_DESIGNS["III"]
    _, stage, d = _stage(fit3, u, sub)
    assert stage == 0 or stage > 6  # the corner chain differs, later stages may now fail
    passive = np.asarray(paper.robot_from_vector("III", u).actuated_mask) == 0
    r_corner = float(np.max(np.asarray(d.range_corners)[passive]))
    r_traj = float(np.max(np.asarray(d.range_trajectory)[passive]))
    assert r_traj > r_corner + 1e-3
    val, got, _ = _stage(fit3, u, sub, dict(range_revolute_passive=(r_corner + r_traj) / 2))
    assert got == 6 and _in_range(val, 6)


def test_fitness_finite_for_random_vectors_and_box_corners(fit3, task):
    rng = np.random.default_rng(0)
    n = 12
    corners = np.array([np.zeros(n), np.ones(n), np.arange(n) % 2, 1 - np.arange(n) % 2]
                       + [rng.integers(0, 2, n) for _ in range(4)], float)
    U = np.concatenate([corners, rng.uniform(size=(8, n))])
    assert U.shape == (16, n)
    _, fj = fit3
    val, d = fj(jnp.asarray(U), task, pk.synthesis.settings.default_limits())
    for leaf in jax.tree.leaves(d):
        assert bool(jnp.all(jnp.isfinite(leaf)))
    assert bool(jnp.all(val > 0))


@pytest.mark.slow  # the same properties run in CI through test_synthesis (a valid design by PSO)
def test_tiny_pso_finds_a_valid_design_deterministically(fit3):  # and test_sweep (same seed, same numbers)
    f, _ = fit3
    short = pk.task.tasks.make_task(corners=SHORT_CORNERS, ts=0.04)
    cfg = pk.optim.config.OptimiserConfig(population_size=32, generations=12, seed=3)
    r1 = optimise.run(f, f.n_dims, cfg, fitness_args=(short,))
    r2 = optimise.run(f, f.n_dims, cfg, fitness_args=(short,))
    assert float(r1.best_fitness) < pk.synthesis.types.VALID_BELOW
    np.testing.assert_array_equal(np.asarray(r1.best_x), np.asarray(r2.best_x))
    assert float(r1.best_fitness) == float(r2.best_fitness)


def test_packed_trajectory_stages_equal_every_design_running_every_stage(fit3, task):
    """The fitness runs the trajectory stages only for designs that passed stages 1-4, packed
    into chunks (scan: ceil(16 / 6) = 3 designs per chunk, vectorised stages: 1 design per call,
    so several chunks of each, the last scan chunk padded); the reference is the plain
    per-design pipeline (evaluate_robot: every stage for every design) vmapped over the same
    swarm."""
    f, fj = fit3
    spec, sc, st = f.space, f.scenario, f.settings
    assert pk.synthesis.swarm.scan_chunk_size(16, st) == 3 and pk.synthesis.swarm.trajectory_chunk_size(16, st) == 1
    lim = pk.synthesis.settings.default_limits()
    rng = np.random.default_rng(0)
    u0 = np.asarray(paper.EXAMPLE_DESIGNS["III"])
    pop = np.clip(u0 + rng.normal(0, 0.05, (16, u0.size)), 0, 1)
    pop[0], pop[-1] = u0, rng.uniform(size=u0.size)
    keys = jax.vmap(lambda u: F.design_key(u, st.seed))(jnp.asarray(pop))

    def every_stage(pop, keys, task, lim):
        def one(u, k):
            phys = paper.physical_parameters(spec, pk.synthesis.swarm._sanitise_design(u), sc)
            robot = paper.build_robot(spec, phys, sc)
            return pk.synthesis.stages.evaluate_robot(robot, task, spec.mass_model, sc.energy_scale, st, lim, k,
                                                      phys["r_base"], phys["r_plf"])
        return jax.vmap(one)(pop, keys)

    dense = pk.jit(every_stage)(pop, keys, task, lim)
    _, packed = fj(jnp.asarray(pop), task, lim)
    ran = ~np.isin(np.asarray(dense.stage), [1, 2, 3, 4])
    assert 4 < ran.sum() < 16, f"the swarm should mix surviving and failing designs: {dense.stage}"
    np.testing.assert_array_equal(np.asarray(packed.stage), np.asarray(dense.stage))
    np.testing.assert_allclose(np.asarray(packed.fitness), np.asarray(dense.fitness), rtol=1e-12)
    for name in ("energy", "max_cond", "stress_ratio", "first_failure", "range_trajectory"):
        np.testing.assert_allclose(np.asarray(getattr(packed, name))[ran],
                                   np.asarray(getattr(dense, name))[ran], rtol=1e-10,
                                   err_msg=name)
        assert np.all(np.asarray(getattr(packed, name))[~ran] == 0), name
    assert ran.sum() % 3 != 0, "the last scan chunk should be padded"
    # the scan took both wide (6 designs) and narrow (3) calls
    assert pk.synthesis.swarm.scan_chunk_wide_size(16, st) == 6
    assert all(int(c) > 0 for c in pk.synthesis.swarm.scan_chunk_plan(int(ran.sum()), 3, 6)), ran.sum()
    with pytest.raises(ValueError, match="trajectory_chunk"):
        F.make_fitness(paper.design_space("III"), settings=pk.synthesis.types.FitnessSettings(trajectory_chunk=0))
    with pytest.raises(ValueError, match="scan_chunk"):
        F.make_fitness(paper.design_space("III"), settings=pk.synthesis.types.FitnessSettings(scan_chunk=2.5))


def test_scan_chunk_plan_covers_the_designs_at_least_cost():
    """Wide calls then narrow ones: every alive design gets a slot, and with K_wide = 2 K the
    plan has the least cost under the cost model of a scan call (fixed part F plus v per
    design), by brute force over all combinations, for small and large fixed parts."""
    for K in (1, 3, 17):
        for n in range(0, 8 * K + 1):
            for F_over_v in (0.1, K, 10.0 * K):
                cost = lambda a, b: a * (F_over_v + 2 * K) + b * (F_over_v + K)
                a, b = (int(c) for c in pk.synthesis.swarm.scan_chunk_plan(n, K, 2 * K))
                assert a * 2 * K + b * K >= n
                best = min(cost(i, j) for i in range(n + 1) for j in range(n + 1)
                           if i * 2 * K + j * K >= n)
                assert cost(a, b) <= best + 1e-9, (K, n, F_over_v, a, b)
        for Kw in (K, K + 1, 3 * K):  # other widths: every design still gets a slot
            for n in range(0, 8 * K + 1):
                a, b = (int(c) for c in pk.synthesis.swarm.scan_chunk_plan(n, K, Kw))
                assert (a * Kw if Kw > K else 0) + b * K >= n and (Kw > K or a == 0)
    st16 = pk.synthesis.types.FitnessSettings()
    assert pk.synthesis.swarm.scan_chunk_wide_size(100, st16) == 34 and pk.synthesis.swarm.scan_chunk_size(100, st16) == 17
    assert pk.synthesis.swarm.scan_chunk_wide_size(3, st16) == 2  # capped at P
    assert pk.synthesis.swarm.scan_chunk_wide_size(204, st16) == 68 and pk.synthesis.swarm.scan_chunk_wide_size(400, st16) == 67
    assert pk.synthesis.swarm.scan_chunk_wide_size(400, pk.synthesis.types.FitnessSettings(scan_chunk_wide=100)) == 100
    assert pk.synthesis.swarm.scan_chunk_wide_size(100, pk.synthesis.types.FitnessSettings(scan_chunk_wide=5)) == 17  # off
    with pytest.raises(ValueError, match="scan_chunk_wide"):
        pk.synthesis.swarm.scan_chunk_wide_size(100, pk.synthesis.types.FitnessSettings(scan_chunk_wide=0))


unit = st.one_of(st.sampled_from([0.0, 1.0]), st.floats(0.0, 1.0),
                 st.sampled_from([np.nan, np.inf, -np.inf, -3.0, 7.0]))


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fitness_and_diagnostics_finite_for_any_vector(fit3, task, data):
    """Any swarm, with NaN, inf and out-of-box entries too: finite fitness and diagnostics,
    stage and fitness consistent (same program as the other fitness tests)."""
    _, fj = fit3
    U = np.array(data.draw(st.lists(st.lists(unit, min_size=12, max_size=12), min_size=16,
                                    max_size=16)), float)
    val, d = fj(jnp.asarray(U), task, pk.synthesis.settings.default_limits())
    for name, leaf in d._asdict().items():
        assert bool(jnp.all(jnp.isfinite(leaf))), name
    assert bool(jnp.all(val > 0)) and bool(jnp.all(val < 1e12))
    # stage and fitness agree: valid designs below 1e3, stage k inside its range
    for v, s in zip(np.asarray(val), np.asarray(d.stage)):
        if s == 0:
            assert v < pk.synthesis.types.VALID_BELOW
        else:
            lo, hi = pk.synthesis.ladder.stage_range(int(s))  # 28: stage 9's band
            assert lo <= v < hi
