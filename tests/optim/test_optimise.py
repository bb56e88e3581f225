"""Tests of pkmjax.optim.optimise on toy fitness functions in [0, 1]^5 (small P and G: seconds)."""
import contextlib
import io

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pkmjax.optim.config import FAILED_FITNESS, OptimiserConfig
from pkmjax.optim.generation import _fresh_state, _make_algorithm, _static_args
from pkmjax.optim.optimise import (
    compile_generation,
    make_generation_step,
    make_init,
    progress_printer,
    run,
    run_scan,
)

N = 5
CENTRE = jnp.array([0.3, 0.7, 0.2, 0.6, 0.45])
METHODS = ("pso", "gbest_pso", "cmaes")
SMALL = dict(population_size=24, generations=40, seed=3)


def violation(x):
    """(P,) how far each point lies outside [0, 1]^n (0 inside)."""
    return jnp.max(jnp.maximum(jnp.maximum(-x, x - 1.0), 0.0), axis=1)


def sphere(x):
    """Shifted sphere, optimum 0 at CENTRE (inside the box); aux records box violations."""
    return jnp.sum((x - CENTRE) ** 2, axis=1), {"violation": violation(x), "x0": x[:, 0]}


def _assert_same(a, b):
    la, lb = jax.tree.leaves(a), jax.tree.leaves(b)
    assert jax.tree.structure(a) == jax.tree.structure(b)
    for x, y in zip(la, lb):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def _comparable(r):
    return (r.best_x, r.best_fitness, r.best_aux, r.history_best, r.populations, r.fitness,
            r.aux, r.final_state)


class _Recorder:
    """Callback collecting (gen, best so far, state.generation) and printing progress."""

    def __init__(self, generations):
        self.seen = []
        self.printer = progress_printer(generations, every=10)

    def __call__(self, gen, record, state):
        self.seen.append((gen, float(record.best_fitness), int(state.generation)))
        self.printer(gen, record, state)


@pytest.fixture(scope="module", params=METHODS)
def sphere_run(request):
    """(config, run, run_scan, second run with callback, callback recorder, its stderr)."""
    cfg = OptimiserConfig(method=request.param, **SMALL)
    res, res_scan = run(sphere, N, cfg), run_scan(sphere, N, cfg)
    rec = _Recorder(cfg.generations)
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        again = run(sphere, N, cfg, callback=rec)
    return cfg, res, res_scan, again, rec, err.getvalue()


def test_improves_and_converges(sphere_run):
    cfg, res, *_ = sphere_run
    hist = np.asarray(res.history_best)
    assert hist.shape == (cfg.generations + 1,)
    assert np.all(np.diff(hist) <= 0), "best-so-far must be monotone"
    assert hist[-1] < 0.1 * hist[0]
    assert float(res.best_fitness) < 2e-3
    np.testing.assert_allclose(np.asarray(res.best_x), np.asarray(CENTRE), atol=0.05)
    assert float(res.best_fitness) == hist[-1]
    # best_aux belongs to best_x
    assert float(res.best_aux["x0"]) == float(res.best_x[0])


def test_shapes_and_evaluation_count(sphere_run):
    cfg, res, *_ = sphere_run
    P, G = cfg.population_size, cfg.generations
    assert res.n_evaluations == P * (G + 1)
    assert res.populations.shape == (G + 1, P, N)
    assert res.fitness.shape == (G + 1, P)
    assert res.aux["violation"].shape == (G + 1, P)
    assert res.best_x.shape == (N,) and res.best_fitness.shape == ()
    assert res.wall_times.shape == (G + 1,) and np.all(res.wall_times > 0)
    assert int(res.final_state.generation) == G
    # history is the running minimum of the recorded fitness
    np.testing.assert_array_equal(np.minimum.accumulate(np.min(res.fitness, axis=1)),
                                  res.history_best)


def test_never_leaves_box(sphere_run):
    _, res, *_ = sphere_run
    assert float(jnp.max(res.aux["violation"])) == 0.0
    assert float(jnp.min(res.populations)) >= 0.0 and float(jnp.max(res.populations)) <= 1.0


def test_run_equals_run_scan(sphere_run):
    _, res, res_scan, *_ = sphere_run
    _assert_same(_comparable(res), _comparable(res_scan))
    assert res_scan.wall_times is None and res_scan.n_evaluations == res.n_evaluations


def test_reproducible(sphere_run):
    _, res, _, again, *_ = sphere_run
    _assert_same(_comparable(res), _comparable(again))


def test_callback_and_progress(sphere_run):
    cfg, res, _, _, rec, err = sphere_run
    assert [g for g, _, _ in rec.seen] == list(range(cfg.generations + 1))
    assert all(g == sg for g, _, sg in rec.seen)
    np.testing.assert_array_equal([b for _, b, _ in rec.seen], res.history_best)
    lines = err.strip().splitlines()
    G = cfg.generations
    assert len(lines) == len([g for g in range(G + 1) if g % 10 == 0 or g == G])
    assert lines[-1].startswith(f"gen {cfg.generations}/{cfg.generations}")
    assert "best" in lines[-1] and "eta" in lines[-1]


def hard_sphere(x):
    """Optimum outside the box (constrained optimum CORNER_OPT) and failures on parts of it:
    NaN for x0 < 0.3, +inf for x1 > 0.7, -inf for x2 > 0.8; aux = box violation."""
    c = jnp.array([1.3, -0.4, 0.5, 1.1, 0.2])
    f = jnp.sum((x - c) ** 2, axis=1)
    f = jnp.where(x[:, 0] < 0.3, jnp.nan, f)
    f = jnp.where(x[:, 1] > 0.7, jnp.inf, f)
    f = jnp.where(x[:, 2] > 0.8, -jnp.inf, f)
    return f, violation(x)


CORNER_OPT = np.array([1.0, 0.0, 0.5, 1.0, 0.2])


def test_clipping_and_non_finite(sphere_run):
    method = sphere_run[0].method
    cfg = OptimiserConfig(method=method, population_size=SMALL["population_size"],
                          generations=SMALL["generations"], seed=1)
    res = run(hard_sphere, N, cfg)
    # the fitness never saw a point outside the box ...
    assert float(jnp.max(res.aux)) == 0.0
    # ... although the bounds were hit, i.e. clipping was exercised
    assert bool(jnp.any(res.populations == 1.0)) and bool(jnp.any(res.populations == 0.0))
    np.testing.assert_allclose(np.asarray(res.best_x), CORNER_OPT, atol=0.05)

    # failures happened and stay visible in the recorded (raw) fitness ...
    raw = np.asarray(res.fitness)
    assert np.isnan(raw).any() and np.isposinf(raw).any() and np.isneginf(raw).any()
    # ... but never became the best, and the optimiser state stayed finite
    assert np.all(np.isfinite(res.history_best)) and float(res.history_best[0]) < FAILED_FITNESS
    es = res.final_state.es_state
    assert all(np.all(np.isfinite(np.asarray(leaf))) for leaf in jax.tree.leaves(es)
               if jnp.issubdtype(jnp.result_type(leaf), jnp.floating))

    if method == "pso":
        # the swarm holds the clipped positions, and clipped components lost their velocity
        last, v = np.asarray(res.populations[-1]), np.asarray(es.velocity)
        np.testing.assert_array_equal(np.asarray(es.position), last)
        assert ((last == 0.0) | (last == 1.0)).any()
        assert np.all(v[(last == 0.0) | (last == 1.0)] == 0.0)
    elif method == "gbest_pso":
        # evosax was told the clipped positions ...
        np.testing.assert_array_equal(np.asarray(es.population), np.asarray(res.populations[-1]))
        # ... and velocity components that hit a bound were turned back into the box
        last, v = np.asarray(res.populations[-1]), np.asarray(es.velocity)
        assert ((last == 0.0) | (last == 1.0)).any()
        assert np.all(v[last == 0.0] >= 0.0) and np.all(v[last == 1.0] <= 0.0)
    else:
        # the CMA-ES mean is a convex combination of told (clipped) points: stays in the box
        assert np.all((np.asarray(es.mean) >= 0) & (np.asarray(es.mean) <= 1))

    # a different seed draws a different initial swarm (same P as the sphere fixture)
    assert not np.array_equal(np.asarray(res.populations[0]),
                              np.asarray(sphere_run[1].populations[0]))


def test_all_failed_keeps_sentinel_and_compiles_once():
    traces = []

    def all_nan(x):
        traces.append(x.shape)  # runs at trace time only
        return jnp.full(x.shape[0], jnp.nan), None

    res = run(all_nan, N, OptimiserConfig(method="pso", population_size=4, generations=2))
    np.testing.assert_array_equal(res.history_best, FAILED_FITNESS)
    assert np.all((np.asarray(res.best_x) >= 0) & (np.asarray(res.best_x) <= 1))
    n_traces = len(traces)  # init + step
    # another seed / generation count reuses the compiled init and step
    res2 = run(all_nan, N, OptimiserConfig(method="pso", population_size=4, generations=3,
                                           seed=7))
    assert len(traces) == n_traces and res2.n_evaluations == 4 * 4


def test_validation_errors():
    d = OptimiserConfig()  # the reference setting: 100 particles, 30 generations
    assert (d.method, d.population_size, d.generations, d.init_std, d.init_mean) == \
        ("pso", 100, 30, 0.3, 0.5)
    assert d.population_size * (d.generations + 1) == 3100
    with pytest.raises(ValueError, match=r"unknown optimiser method 'psoo'.*did you mean 'pso'"):
        OptimiserConfig(method="psoo")
    with pytest.raises(ValueError, match=r"did you mean 'cmaes'"):
        OptimiserConfig(method="CMA-ES")
    with pytest.raises(ValueError, match=r"unknown optimiser method"):
        OptimiserConfig(method="newton")
    with pytest.raises(ValueError, match=r"'pso'.*population_size >= 2"):
        OptimiserConfig(method="pso", population_size=1)
    with pytest.raises(ValueError, match=r"'cmaes'.*population_size >= 4"):
        OptimiserConfig(method="cmaes", population_size=3)
    OptimiserConfig(method="cmaes", population_size=4)
    OptimiserConfig(method="pso", population_size=2)
    with pytest.raises(ValueError, match=r"generations must be >= 1"):
        OptimiserConfig(generations=0)
    with pytest.raises(TypeError, match=r"population_size must be an int"):
        OptimiserConfig(population_size=10.0)
    with pytest.raises(ValueError, match=r"init_std"):
        OptimiserConfig(method="cmaes", init_std=0.0)
    with pytest.raises(ValueError, match=r"init_mean"):
        OptimiserConfig(method="cmaes", init_mean=1.5)
    with pytest.raises(ValueError, match=r"inertia_coeff"):
        OptimiserConfig(inertia_coeff=float("nan"))
    with pytest.raises(ValueError, match=r"inertia_range"):
        OptimiserConfig(inertia_range=(1.1, 0.1))
    with pytest.raises(ValueError, match=r"min_neighbors_fraction"):
        OptimiserConfig(min_neighbors_fraction=0.0)
    with pytest.raises(ValueError, match=r"pso_wall_reflection"):
        OptimiserConfig(pso_wall_reflection=-0.1)
    with pytest.raises(ValueError, match=r"seed"):
        OptimiserConfig(seed=-1)
    with pytest.raises(ValueError, match=r"n_dims"):
        make_generation_step(sphere, OptimiserConfig(), 0)


def test_bad_fitness_shape():
    cfg = OptimiserConfig(population_size=4, generations=1)
    with pytest.raises(ValueError, match=r"expected \(4,\)"):
        make_init(lambda x: (jnp.sum(x), None), cfg, N)()
    with pytest.raises(ValueError, match=r"leading axis P=4"):
        make_init(lambda x: (jnp.sum(x, axis=1), jnp.zeros(3)), cfg, N)()

    class Unhashable:  # e.g. a callable dataclass with eq=True: still accepted
        __hash__ = None

        def __call__(self, x):
            return jnp.sum(x), None

    with pytest.raises(ValueError, match=r"expected \(4,\)"):
        make_init(Unhashable(), cfg, N)()


def test_pso_coefficients_are_passed():
    _, p = _make_algorithm(OptimiserConfig(method="gbest_pso", inertia_coeff=0.1,
                                           social_coeff=0.2), N)
    assert (p.inertia_coeff, p.cognitive_coeff, p.social_coeff) == (0.1, 1.5, 0.2)
    _, p = _make_algorithm(OptimiserConfig(method="pso"), N)  # MATLAB's defaults
    assert [float(v) for v in (p.inertia_min, p.inertia_max, p.self_weight, p.social_weight,
                               p.min_neighbors_fraction)] == [0.1, 1.1, 1.49, 1.49, 0.25]
    _, p = _make_algorithm(OptimiserConfig(method="pso", cognitive_coeff=1.2, social_coeff=0.8,
                                           inertia_range=(0.2, 0.9),
                                           min_neighbors_fraction=0.5), N)
    assert [float(v) for v in (p.inertia_min, p.inertia_max, p.self_weight, p.social_weight,
                               p.min_neighbors_fraction)] == [0.2, 0.9, 1.2, 0.8, 0.5]
    _, p = _make_algorithm(OptimiserConfig(method="cmaes", init_std=0.05), N)
    assert float(p.std_init) == 0.05


def test_compile_generation_builds_the_program_generation_zero_runs():
    """compile_generation (ahead of time, no evaluation) gives the executable that make_init's
    generation 0 and every later step run: same outputs from the same state."""
    cfg = OptimiserConfig(method="pso", population_size=6, generations=2, seed=4)
    compiled = compile_generation(sphere, cfg, N)
    fresh = _fresh_state(jnp.asarray(cfg.seed, jnp.uint32), (), **_static_args(sphere, cfg, N))
    _assert_same(compiled(fresh, ()), make_init(sphere, cfg, N)())
    with pytest.raises(TypeError):  # shapes other than the compiled ones
        compiled(fresh, (jnp.zeros(3),))


def _sphere_swarm1_garbage(x):
    """The sphere for the first 24 rows (swarm 0), a different function for the rest."""
    f, aux = sphere(x)
    other = jnp.sum(jnp.cos(7.0 * x), axis=1)
    return jnp.where(jnp.arange(x.shape[0]) < SMALL["population_size"], f, other), aux


@pytest.mark.parametrize("method", METHODS)
def test_independent_swarms_in_one_call(method):
    """k swarms: one batched evaluation of k P points per generation; each swarm's search
    depends on its own points only; the result is the best over all swarms."""
    cfg = OptimiserConfig(method=method, swarms=3, **SMALL)
    P, G = SMALL["population_size"], SMALL["generations"]
    calls = []

    def counted(x):
        calls.append(x.shape)
        return sphere(x)

    a = run(counted, N, cfg)
    assert set(calls) == {(3 * P, N)}  # traced once, for the whole batch
    assert a.populations.shape == (G + 1, 3 * P, N) and a.n_evaluations == 3 * P * (G + 1)
    fit = np.asarray(a.fitness)
    assert float(a.best_fitness) == fit.min()
    # swarm 0 runs the same search when the other swarms see another function
    b = run(_sphere_swarm1_garbage, N, cfg)
    np.testing.assert_array_equal(np.asarray(a.populations[:, :P]),
                                  np.asarray(b.populations[:, :P]))
    assert not np.array_equal(np.asarray(a.populations[:, P:]), np.asarray(b.populations[:, P:]))
    # the swarms differ from one another, and each converges on the sphere
    pops = np.asarray(a.populations[0]).reshape(3, P, N)
    assert not np.array_equal(pops[0], pops[1])
    best_per_swarm = fit[1:].reshape(G, 3, P).min(axis=(0, 2))
    assert np.all(best_per_swarm < 1e-2), best_per_swarm
    with pytest.raises(ValueError, match="swarms must be an int >= 1"):
        OptimiserConfig(swarms=0)


@pytest.mark.parametrize("method", METHODS)
def test_initial_designs_take_the_first_rows_of_generation_zero(method):
    """Given designs replace the first d rows of every swarm's generation 0 and nothing else:
    the other rows are the unseeded run's uniform draw, and a design at the optimum is the
    best from generation 0 on.  Without designs (None or d = 0) the run is bit for bit the
    unseeded one."""
    cfg = OptimiserConfig(method=method, swarms=2, **dict(SMALL, generations=3))
    P = SMALL["population_size"]
    plain = run(sphere, N, cfg)
    _assert_same(_comparable(run(sphere, N, cfg, initial=np.zeros((0, N)))), _comparable(plain))
    designs = np.stack([np.asarray(CENTRE), np.full(N, 0.9)])
    seeded = run(sphere, N, cfg, initial=designs)
    pop0, pop0_plain = np.asarray(seeded.populations[0]), np.asarray(plain.populations[0])
    for s in range(2):
        np.testing.assert_array_equal(pop0[s * P:s * P + 2], designs)
        np.testing.assert_array_equal(pop0[s * P + 2:(s + 1) * P], pop0_plain[s * P + 2:(s + 1) * P])
    assert float(seeded.history_best[0]) == 0.0 and float(seeded.best_fitness) == 0.0
    assert float(plain.history_best[0]) > 0.0


def test_initial_designs_are_checked_and_share_the_compiled_step():
    cfg = OptimiserConfig(method="pso", **dict(SMALL, generations=1))
    for bad, msg in ((np.zeros((2, N + 1)), "shape"), (np.zeros((SMALL["population_size"] + 1, N)), "shape"),
                     (np.full((1, N), 1.5), r"\[0, 1\]"), (np.full((1, N), np.nan), "finite")):
        with pytest.raises(ValueError, match=msg):
            run(sphere, N, cfg, initial=bad)
    from pkmjax.optim.generation import _STEP
    run(sphere, N, cfg)
    size = _STEP[cfg.xla_fusion]._get()._cache_size()
    run(sphere, N, cfg, initial=np.full((3, N), 0.5))
    assert _STEP[cfg.xla_fusion]._get()._cache_size() == size  # the seeded run compiled nothing new
