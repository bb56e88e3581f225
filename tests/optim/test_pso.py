"""pkmjax.optim.pso (MATLAB particleswarm): standard functions and the documented update rules."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pkmjax.optim.config import OptimiserConfig
from pkmjax.optim.optimise import run, run_scan
from pkmjax.optim.pso import AdaptivePSO

N_DIMS = 10


def _box(lo, hi):
    return lambda u: lo + (hi - lo) * u


def sphere(u):
    x = _box(-5.12, 5.12)(u) - 1.0  # optimum 0 at x = 1, inside the box
    return jnp.sum(x ** 2, axis=1), None


def rosenbrock(u):
    x = _box(-2.048, 2.048)(u)  # optimum 0 at x = 1
    return jnp.sum(100.0 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1.0 - x[:, :-1]) ** 2, axis=1), None


def rastrigin(u):
    x = _box(-5.12, 5.12)(u)  # optimum 0 at x = 0; local minima near every integer point
    return 10.0 * x.shape[1] + jnp.sum(x ** 2 - 10.0 * jnp.cos(2 * jnp.pi * x), axis=1), None


def _best(f, generations, seeds):
    return np.array([float(run_scan(f, N_DIMS, OptimiserConfig(
        population_size=100, generations=generations, seed=s)).best_fitness) for s in seeds])


def test_sphere_reaches_its_optimum():
    assert np.all(_best(sphere, 200, range(3)) < 1e-10)


def test_rosenbrock_reaches_its_valley_floor():
    # random points have f ~ 1e3-1e4; the narrow valley is approached slowly by any PSO
    assert np.all(_best(rosenbrock, 1000, range(3)) < 1.0)


def test_rastrigin_reaches_a_low_basin():
    # 10-D Rastrigin has ~1e10 local minima (f ~ 1 per coordinate off 0); random points have
    # f ~ 180.  A PSO of 100 particles ends in a basin a few integer steps from the optimum.
    best = _best(rastrigin, 1000, range(3))
    assert np.all(best < 13.0) and best.min() < 5.0


# ------------------------------------------------------------------------------------------
# the update rules, step by step on constructed states

P = 20
ALGO = AdaptivePSO(P, 3)
PARAMS = ALGO.default_params
MIN_N = 5  # max(2, floor(20 * 0.25))


def _state(**kw):
    x = jnp.linspace(0.1, 0.9, P * 3).reshape(P, 3)
    s = ALGO.init(jax.random.PRNGKey(0), x, jnp.arange(P, dtype=float) + 10.0, PARAMS)
    return s._replace(**{k: jnp.asarray(v, getattr(s, k).dtype) for k, v in kw.items()})


def test_init_follows_the_documented_initialisation():
    x = jax.random.uniform(jax.random.PRNGKey(1), (P, 3))
    f = jnp.arange(P, dtype=float)[::-1]
    s = ALGO.init(jax.random.PRNGKey(2), x, f, PARAMS)
    assert int(ALGO.min_neighborhood_size(PARAMS)) == MIN_N
    assert int(s.neighborhood_size) == MIN_N and float(s.inertia) == 1.1
    assert int(s.stall_counter) == 0 and float(s.best_value) == 0.0
    np.testing.assert_array_equal(s.best_position, x)
    v = np.asarray(s.velocity)  # uniform in [-span, span] = [-1, 1]
    assert np.all(np.abs(v) <= 1.0) and v.min() < -0.5 and v.max() > 0.5


def _tell(state, fitness):
    return ALGO.tell(jax.random.PRNGKey(0), state.position, jnp.asarray(fitness, float), state,
                     PARAMS)[0]


def test_improving_generation_resets_neighbourhood_and_counts_down():
    s = _state(stall_counter=4, inertia=0.4, neighborhood_size=15)
    f = jnp.arange(P, dtype=float) + 10.0
    s1 = _tell(s, f.at[3].set(5.0))  # particle 3 beats the best value 10
    assert float(s1.best_value) == 5.0 and float(s1.best_fitness[3]) == 5.0
    assert int(s1.stall_counter) == 3 and int(s1.neighborhood_size) == MIN_N
    assert float(s1.inertia) == 0.4  # 2 <= c <= 5: unchanged
    s2 = _tell(s1._replace(stall_counter=jnp.asarray(2, jnp.int32)), f.at[3].set(4.0))
    assert int(s2.stall_counter) == 1 and float(s2.inertia) == 0.8  # c < 2: doubled
    s3 = _tell(s2, f.at[3].set(3.0))
    assert int(s3.stall_counter) == 0 and float(s3.inertia) == 1.1  # doubled, clipped to max


def test_stalling_generations_grow_the_neighbourhood_and_shrink_the_inertia():
    s = _state(stall_counter=4, inertia=0.8, neighborhood_size=MIN_N)
    worse = jnp.full((P,), 100.0)
    sizes, inertias, counters = [], [], []
    for _ in range(6):
        s = _tell(s, worse)
        sizes.append(int(s.neighborhood_size))
        inertias.append(float(s.inertia))
        counters.append(int(s.stall_counter))
    assert counters == [5, 6, 7, 8, 9, 10]
    assert sizes == [10, 15, 20, 20, 20, 20]  # + minN per stall, at most the swarm
    assert inertias == [0.8, 0.4, 0.2, 0.1, 0.1, 0.1]  # halved while c > 5, clipped at min
    # personal bests are kept where the new points are worse, taken where strictly better
    np.testing.assert_array_equal(s.best_fitness, jnp.arange(P, dtype=float) + 10.0)
    eq = _tell(s, jnp.arange(P, dtype=float) + 10.0)  # equal is not better: still a stall
    assert int(eq.stall_counter) == 11


def test_neighbourhood_is_the_particle_and_random_others():
    s = _state()
    f = np.asarray(s.best_fitness)  # particle 0 is the best, P - 1 the worst
    full = ALGO.neighborhood_best(jax.random.PRNGKey(3), s._replace(
        neighborhood_size=jnp.asarray(P, jnp.int32)))
    np.testing.assert_array_equal(full, np.zeros(P))  # N = P: everyone follows the global best
    keys = jax.random.split(jax.random.PRNGKey(4), 4000)
    picks = np.asarray(jax.vmap(lambda k: ALGO.neighborhood_best(k, s))(keys))  # N = minN
    assert np.all(picks[:, 0] == 0)  # the best particle's neighbourhood contains itself
    # every pick is at least as good as the particle itself, never the particle when a
    # better one is drawn; the worst particle sees particle 0 with probability (N-1)/(P-1)
    assert np.all(f[picks] <= f[None, :])
    share = np.mean(picks[:, P - 1] == 0)
    assert abs(share - (MIN_N - 1) / (P - 1)) < 0.03
    # the N - 1 others are distinct: the worst particle keeps itself only if all of them are
    # worse, which never happens, and the second-best particle 1 is picked exactly when 0 is
    # not drawn but 1 is: (1 - a) * b with a = (N-1)/(P-1), b = (N-1)/(P-2)
    assert np.all(picks[:, P - 1] != P - 1)
    a, b = (MIN_N - 1) / (P - 1), (MIN_N - 1) / (P - 2)
    assert abs(np.mean(picks[:, P - 1] == 1) - (1 - a) * b) < 0.03


def test_ask_moves_by_the_documented_velocity_and_enforces_the_box():
    s = _state(inertia=0.5)
    # everyone at the same point, its personal best: p - x = g - x = 0, so v = W v exactly
    s = s._replace(position=jnp.full((P, 3), 0.3))
    same = s._replace(best_position=s.position)
    x, s1 = ALGO.ask(jax.random.PRNGKey(5), same, PARAMS)
    v = 0.5 * np.asarray(s.velocity)
    inside = (np.asarray(s.position) + v >= 0) & (np.asarray(s.position) + v <= 1)
    np.testing.assert_allclose(np.asarray(s1.velocity)[inside], v[inside], rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.asarray(x)[inside], (np.asarray(s.position) + v)[inside],
                               atol=1e-15)
    # components that left the box sit on the bound with zero velocity
    assert (~inside).any()
    xo, vo = np.asarray(x)[~inside], np.asarray(s1.velocity)[~inside]
    assert np.all((xo == 0.0) | (xo == 1.0)) and np.all(vo == 0.0)
    # with W = 0 every step lies in the box spanned by y1 (p - x) and y2 (g - x)
    zero_w = s._replace(inertia=jnp.asarray(0.0), position=jnp.full((P, 3), 0.5),
                        best_position=jnp.full((P, 3), 0.5).at[:, 0].set(0.6))
    x, _ = ALGO.ask(jax.random.PRNGKey(6), zero_w, PARAMS)
    step = np.asarray(x) - 0.5
    assert np.all(step[:, 1:] == 0.0)
    assert np.all((step[:, 0] >= 0) & (step[:, 0] <= (1.49 + 1.49) * 0.1 + 1e-15))
    assert step[:, 0].max() > 1.49 * 0.1  # both terms contribute


def test_same_seed_same_result_and_one_program_per_generation():
    traces = []

    def counted(u):
        traces.append(u.shape)  # trace time only
        return sphere(u)

    cfg = OptimiserConfig(population_size=30, generations=6, seed=11)
    a = run(counted, N_DIMS, cfg)
    n = len(traces)
    b = run(counted, N_DIMS, cfg)
    assert len(traces) == n  # the second run reuses the compiled generation step
    np.testing.assert_array_equal(a.populations, b.populations)
    np.testing.assert_array_equal(a.history_best, b.history_best)
    c = run(counted, N_DIMS, OptimiserConfig(population_size=30, generations=6, seed=12))
    assert not np.array_equal(a.populations, c.populations)
    # the generation step is one jitted call: it lowers to a single XLA program
    from pkmjax.optim.generation import _STEP, _fresh_state, _static_args
    static = _static_args(counted, cfg, N_DIMS)
    state = _fresh_state(jnp.asarray(11, jnp.uint32), (), **static)
    assert _STEP[False].lower(state, (), **static).compile() is not None


@pytest.mark.parametrize("bad", [dict(population_size=1)])
def test_bad_population(bad):
    with pytest.raises(ValueError, match="population_size >= 2"):
        AdaptivePSO(bad["population_size"], 3)
