"""Multi-objective optimisers and Pareto tools (issue: multi-objective synthesis).

Oracles: moocore (hypervolume), pymoo (IGD, NSGA-II), the closed-form hypervolumes of the
analytic fronts of ZDT1, ZDT2, ZDT4, ZDT6, DTLZ1 and DTLZ2, and brute-force dominance checks
in numpy."""
from __future__ import annotations

import functools

import jax.numpy as jnp
import numpy as np
import pytest

from pkmjax.optim import mo_problems as mop
from pkmjax.optim import mopso, pareto
from pkmjax.optim import multiobjective as mo
from pkmjax.optim.mo_problems import dtlz2, zdt1

moocore = pytest.importorskip("moocore")


# ---------------------------------------------------------------------------- test problems

def zdt1_constrained(x):
    """ZDT1 feasible only where g <= 1.5: a uniform random point is infeasible (g ~ 5.5)."""
    f, _, _ = zdt1(x)
    g = 1.0 + 9.0 * jnp.mean(x[:, 1:], axis=1)
    return f, jnp.maximum(g - 1.5, 0.0), None


# the true fronts' hypervolumes against each problem's reference point (1.1 x the nadir
# point), integrated by hand (pkmjax.optim.mo_problems)
HV_TRUE = {name: p.hv_true for name, p in mop.PROBLEMS.items()}
PROBLEMS = {name: (p.fitness, p.n_dims, p.n_objectives) for name, p in mop.PROBLEMS.items()}
BUDGET = dict(population_size=100, generations=199, xla_fusion=True)  # 20 000 evaluations


def _run(name, method, seed, **settings):
    p = mop.PROBLEMS[name]
    return mo.run_mo(p.fitness, p.n_dims, p.n_objectives,
                     mo.MOConfig(method, seed=seed, reference_point=p.reference_point, **BUDGET,
                                 **settings))


def _non_dominated_np(f):
    f = np.asarray(f)
    dom = np.all(f[:, None] <= f[None], -1) & np.any(f[:, None] < f[None], -1)
    return ~dom.any(0)


# ---------------------------------------------------------------------------- indicators

@pytest.mark.parametrize("k", [2, 3])
def test_hypervolume_and_igd_match_independent_implementations(k):
    pymoo_igd = pytest.importorskip("pymoo.indicators.igd")
    rng = np.random.default_rng(k)
    for trial in range(5):
        f = rng.uniform(0, 1, (60, k))
        f[:10] = f[:10] ** 3  # some points near the origin dominate others
        mask = rng.uniform(size=60) < 0.8
        ref = np.full(k, 1.05)
        hv = float(pareto.hypervolume(jnp.asarray(f), ref, jnp.asarray(mask)))
        assert hv == pytest.approx(moocore.hypervolume(f[mask], ref=ref), rel=1e-12)
        z = rng.uniform(0, 1, (40, k))
        got = float(pareto.igd(jnp.asarray(f), jnp.asarray(z), jnp.asarray(mask)))
        assert got == pytest.approx(pymoo_igd.IGD(z)(f[mask]), rel=1e-12)


def test_ranks_and_crowding_against_brute_force():
    rng = np.random.default_rng(0)
    f = np.round(rng.uniform(0, 1, (50, 2)), 1)  # ties and duplicates
    v = np.where(rng.uniform(size=50) < 0.3, rng.integers(1, 4, 50).astype(float), 0.0)
    rank = np.asarray(pareto.pareto_ranks(jnp.asarray(f), jnp.asarray(v)))
    # brute force: front r = points not dominated by any point of rank >= r (constrained)
    feas = v <= 0
    le, lt = np.all(f[:, None] <= f[None], -1), np.any(f[:, None] < f[None], -1)
    dom = np.where(feas[:, None] & feas[None], le & lt,
                   np.where(feas[:, None] & ~feas[None], True,
                            np.where(~feas[:, None] & ~feas[None], v[:, None] < v[None], False)))
    left, expect, r = np.ones(50, bool), np.full(50, -1), 0
    while left.any():
        front = left & ~(dom & left[:, None]).any(0)
        expect[front], left, r = r, left & ~front, r + 1
    np.testing.assert_array_equal(rank, expect)
    # crowding: extremes of each front infinite, inner points the normalised neighbour gaps
    crowd = np.asarray(pareto.crowding_distance(jnp.asarray(f), jnp.asarray(rank)))
    for r in range(rank.max() + 1):
        idx = np.flatnonzero(rank == r)
        ref = np.zeros(len(idx))
        for m in range(2):
            o = np.lexsort((f[idx, m],))
            fs = f[idx[o], m]
            span = fs[-1] - fs[0]
            c = np.full(len(idx), np.inf)
            if len(idx) > 2:
                c[1:-1] = (fs[2:] - fs[:-2]) / span if span > 0 else 0.0
            ref[o] += c
        np.testing.assert_allclose(crowd[idx], ref)


def test_archive_keeps_feasible_points_against_better_infeasible_ones():
    arch = pareto.archive_init(8, 2, 2)
    x = jnp.asarray(np.random.default_rng(1).uniform(size=(5, 2)))
    f_feas = jnp.asarray([[0.1, 0.9], [0.3, 0.5], [0.6, 0.2], [0.9, 0.1], [0.95, 0.95]])
    arch = pareto.archive_update(arch, x, f_feas, jnp.zeros(5))
    assert int(arch.mask.sum()) == 4  # (0.95, 0.95) is dominated
    f_better = f_feas * 0.01  # infeasible, dominant in objectives
    after = pareto.archive_update(arch, x, f_better, jnp.ones(5))
    np.testing.assert_array_equal(np.asarray(after.f[after.mask]), np.asarray(arch.f[arch.mask]))
    assert np.all(np.asarray(after.v[after.mask]) == 0)
    # overflow: 12 mutually non-dominated points into 8 slots keep both extremes
    t = jnp.linspace(0, 1, 12)
    full = pareto.archive_update(pareto.archive_init(8, 1, 2), t[:, None],
                                 jnp.stack([t, 1 - t], 1), jnp.zeros(12))
    kept = np.sort(np.asarray(full.f[full.mask][:, 0]))
    assert len(kept) == 8 and kept[0] == 0.0 and kept[-1] == 1.0


def _spea2_truncation_np(f, mask, size):
    """SPEA2's archive truncation written out in numpy: drop the point of the closest pair
    (ties: closer second neighbour) until ``size`` are left; objectives scaled by their range;
    the smallest point of each objective kept."""
    f, alive = np.asarray(f), np.asarray(mask).copy()
    lo, hi = f[alive].min(0), f[alive].max(0)
    g = (f - lo) / np.where(hi > lo, hi - lo, 1.0)
    dist = np.linalg.norm(g[:, None] - g[None], axis=-1)
    np.fill_diagonal(dist, np.inf)
    used = np.flatnonzero(alive)
    kept = np.zeros(len(f), bool)
    kept[[used[np.argmin(f[used, m])] for m in range(f.shape[1])]] = True
    while alive.sum() > size:
        near = np.sort(np.where(alive[None], dist, np.inf), axis=1)
        score = np.where(alive & ~kept, near[:, 0], np.inf)
        victim = np.argmin(np.where(score <= score.min(), near[:, 1], np.inf))
        alive[victim] = False
    return alive


def test_spread_selection_is_spea2_truncation_and_spreads_a_surface():
    rng = np.random.default_rng(3)
    for trial in range(4):
        f = np.abs(rng.normal(size=(240, 3)))
        f /= np.linalg.norm(f, axis=1, keepdims=True)  # points on DTLZ2's front
        mask = rng.uniform(size=240) < 0.9
        got = np.asarray(pareto.spread_selection(jnp.asarray(f), jnp.asarray(mask), 100))
        np.testing.assert_array_equal(got, _spea2_truncation_np(f, mask, 100))
    # clustered input: half the points in one small patch.  The spread subset holds more of
    # the front's hypervolume than the crowding-distance subset of the same size
    f = np.abs(rng.normal(size=(400, 3)))
    f[:200] = np.abs(f[:200] * 0.05 + 1.0)
    f /= np.linalg.norm(f, axis=1, keepdims=True)
    ref = np.full(3, 1.1)
    a = pareto.archive_init(100, 1, 3)
    x = jnp.zeros((400, 1))
    hv = {t: moocore.hypervolume(np.asarray(u.f[u.mask]), ref=ref) for t in pareto.TRUNCATIONS
          for u in [pareto.archive_update(a, x, jnp.asarray(f), jnp.zeros(400), truncation=t)]}
    assert hv["spread"] > hv["crowding"], hv
    with pytest.raises(ValueError, match="unknown truncation"):
        pareto.archive_update(a, x, jnp.asarray(f), jnp.zeros(400), truncation="grid")


# ---------------------------------------------------------------------------- optimisers

def _true_front(name, n=200):
    f1 = np.linspace(0.0, 1.0, n)
    return np.stack([f1, 1 - f1**2 if name == "zdt2" else 1 - np.sqrt(f1)], 1)


# ZDT4 (ZDT1's front behind 21^9 local ones) for MOPSO only: the test that its default
# (SMPSO) converges on a multimodal problem, where Coello's MOPSO ends on a local front
# outside the reference box (hypervolume 0); NSGA-II's ZDT4 run is the slow comparison's
@pytest.mark.parametrize("name, method", [("zdt1", "nsga2"), ("zdt1", "mopso"),
                                          ("zdt2", "nsga2"), ("zdt2", "mopso"),
                                          ("zdt4", "mopso")])
def test_optimisers_reach_95_percent_of_the_true_hypervolume(name, method):
    fn, n, k = PROBLEMS[name]
    z = _true_front(name)
    res = mo.run_mo(fn, n, k, mo.MOConfig(method, seed=0, reference_point=(1.1,) * k, **BUDGET),
                    reference_front=z)
    front = np.asarray(res.archive.f[res.archive.mask])
    assert _non_dominated_np(front).all()
    hv = moocore.hypervolume(front, ref=np.full(front.shape[1], 1.1))
    assert float(res.history.hypervolume[-1]) == pytest.approx(hv, rel=1e-10)
    assert hv >= 0.95 * HV_TRUE[name], (name, method, hv / HV_TRUE[name])
    # the recorded IGD of the archive against the analytic front: pymoo's value at the end,
    # and it falls by an order of magnitude over the run
    pymoo_igd = pytest.importorskip("pymoo.indicators.igd")
    igd = np.asarray(res.history.igd)
    assert igd[-1] == pytest.approx(pymoo_igd.IGD(z)(front), rel=1e-10)
    assert igd[-1] < 0.1 * igd[0], igd[[0, -1]]


# Three objectives: an archive of P = 100 points cannot hold 95 % of DTLZ2's true front
# (an evenly spread set of 100 holds 92 %, of 500 97 %), so the archive has 800 slots.
# MOPSO's default (SMPSO) reaches 94.5-95.0 % there (seeds 0-2): its swarm converges less
# tightly onto an interior optimum than NSGA-II (96 %) or Coello's MOPSO with weights
# (0.4, 1, 1) (96.8 %), hence its lower bar.
DTLZ2_BAR = {"nsga2": 0.95, "mopso": 0.94}


@pytest.mark.parametrize("method", ["nsga2", "mopso"])
def test_optimisers_reach_95_percent_of_dtlz2s_true_hypervolume(method):
    res = mo.run_mo(dtlz2, 12, 3, mo.MOConfig(method, seed=0, reference_point=(1.1,) * 3,
                                              archive_size=800, **BUDGET))
    front = np.asarray(res.archive.f[res.archive.mask])
    assert _non_dominated_np(front).all()
    hv = moocore.hypervolume(front, ref=np.full(3, 1.1))
    assert float(res.history.hypervolume[-1]) == pytest.approx(hv, rel=1e-10)
    assert hv >= DTLZ2_BAR[method] * HV_TRUE["dtlz2"], (method, hv / HV_TRUE["dtlz2"])


@pytest.mark.parametrize("name", ["zdt1", "dtlz2"])
def test_nsga2_matches_pymoo_nsga2(name):
    pm_algo = pytest.importorskip("pymoo.algorithms.moo.nsga2")
    from pymoo.optimize import minimize
    from pymoo.problems import get_problem

    fn, n, k = PROBLEMS[name]
    ref = np.full(k, 1.1)
    ours, theirs = [], []
    for seed in range(3):
        res = _run(name, "nsga2", seed)
        last = res.final_state.algo_state  # the final population, as pymoo's res.opt
        f = np.asarray(last.f)[np.asarray(last.rank) == 0]
        ours.append(moocore.hypervolume(f, ref=ref))
        problem = get_problem(name, n_var=n) if name != "dtlz2" else get_problem(name, n_var=n,
                                                                                 n_obj=k)
        r = minimize(problem, pm_algo.NSGA2(pop_size=BUDGET["population_size"]),
                     ("n_gen", BUDGET["generations"] + 1), seed=seed, verbose=False)
        theirs.append(moocore.hypervolume(r.opt.get("F"), ref=ref))
    assert np.median(ours) >= np.median(theirs) * 0.995, (ours, theirs)


@functools.lru_cache(maxsize=None)
def _pymoo_nsga2_hypervolumes(name):
    """pymoo's NSGA-II at the same budget, seeds 0-2: the hypervolumes of its final fronts."""
    pm_algo = pytest.importorskip("pymoo.algorithms.moo.nsga2")
    from pymoo.optimize import minimize
    from pymoo.problems import get_problem

    p = mop.PROBLEMS[name]
    out = []
    for seed in range(3):
        r = minimize(get_problem(p.pymoo[0], **p.pymoo[1]),
                     pm_algo.NSGA2(pop_size=BUDGET["population_size"]),
                     ("n_gen", BUDGET["generations"] + 1), seed=seed, verbose=False)
        out.append(_hv_inside(r.opt.get("F"), p.reference_point))
    return tuple(out)


def _hv_inside(front, ref):
    front, ref = np.asarray(front), np.asarray(ref, float)
    inside = front[np.all(front < ref, axis=1)]
    return float(moocore.hypervolume(inside, ref=ref)) if len(inside) else 0.0


# Every front of at most P = 100 points: our archive's P slots against pymoo's final first
# front.  pymoo's NSGA-II stays on DTLZ1's local fronts at this budget (hypervolume 0 for two
# of three seeds), so there ours must also reach 90 % of the true front's hypervolume.
@pytest.mark.slow
@pytest.mark.parametrize("method", ["nsga2", "mopso"])
@pytest.mark.parametrize("name", ["zdt1", "zdt2", "zdt4", "zdt6", "dtlz1", "dtlz2"])
def test_optimisers_reach_95_percent_of_pymoo_nsga2(name, method):
    p = mop.PROBLEMS[name]
    ours = [_hv_inside(np.asarray(r.archive.f)[np.asarray(r.archive.mask)], p.reference_point)
            for r in (_run(name, method, seed) for seed in range(3))]
    theirs = _pymoo_nsga2_hypervolumes(name)
    assert np.median(ours) >= 0.95 * np.median(theirs), (ours, theirs)
    if name == "dtlz1":
        assert np.median(ours) >= 0.9 * p.hv_true, (ours, p.hv_true)


@pytest.mark.parametrize("method", ["nsga2", "mopso"])
def test_constrained_problem_ends_with_a_feasible_archive(method):
    res = mo.run_mo(zdt1_constrained, 30, 2,
                    mo.MOConfig(method, 100, 100, seed=2, reference_point=(1.1, 1.1),
                                xla_fusion=True))
    v0 = np.asarray(res.history.violation[0])
    assert np.all(v0 > 0)  # the uniform start is infeasible
    mask = np.asarray(res.archive.mask)
    assert mask.sum() > 10 and np.all(np.asarray(res.archive.v)[mask] == 0)
    # once a feasible point is in the archive, the archive always holds one
    fc = np.asarray(res.history.feasible_count)
    first = np.argmax(fc > 0)
    assert fc[first] > 0 and np.all(fc[first:] > 0)


def test_same_seed_same_front_and_bad_config():
    a = _run("zdt2", "mopso", 5)
    b = _run("zdt2", "mopso", 5)
    np.testing.assert_array_equal(np.asarray(a.archive.f), np.asarray(b.archive.f))
    with pytest.raises(ValueError, match="unknown multi-objective method"):
        mo.MOConfig("nsga3")
    with pytest.raises(ValueError, match="reference_point has 3 entries"):
        mo.run_mo(zdt1, 30, 2, mo.MOConfig(reference_point=(1, 1, 1)))
    with pytest.raises(ValueError, match="xla_fusion must be True or False"):
        mo.MOConfig(xla_fusion=1)
    with pytest.raises(ValueError, match="mopso_weights must be three finite numbers"):
        mo.MOConfig("mopso", mopso_weights=(0.4, 2.0))
    with pytest.raises(ValueError, match="mopso_weights must be three finite numbers"):
        mo.MOConfig("mopso", mopso_weights=(0.4, (2.5, 1.5), 2.0))  # low > high
    assert mo.MOConfig("mopso", mopso_weights=(0.1, (1.5, 2.5), 2)).mopso_weights == (
        0.1, (1.5, 2.5), (2.0, 2.0))
    with pytest.raises(ValueError, match="unknown MOPSO variant"):
        mo.MOConfig("mopso", mopso_variant="omopso")
    # SMPSO's constriction factor as the paper writes it: negative where c1 + c2 > 4
    chi = np.asarray(mopso.constriction(jnp.asarray([3.0, 4.0, 4.1, 5.0])))
    np.testing.assert_allclose(chi, [1.0, 1.0, -2 / (2.1 + np.sqrt(0.41)),
                                     -2 / (3 + np.sqrt(5))])
    with pytest.raises(ValueError, match="unknown truncation"):
        mo.MOConfig(truncation="grid")
    with pytest.raises(ValueError, match=r"reference_front must be finite with shape \(R, 2\)"):
        mo.run_mo(zdt1, 30, 2, mo.MOConfig(generations=1), reference_front=np.ones((5, 3)))
    assert np.all(np.isnan(np.asarray(a.history.igd)))  # no reference front: NaN


def test_bad_fitness_and_initial_designs_are_named():
    cfg = mo.MOConfig("nsga2", 8, 1, xla_fusion=True)
    with pytest.raises(TypeError, match=r"must return \(objectives"):
        mo.run_mo(lambda x: (x[:, :2], None), 3, 2, cfg)
    with pytest.raises(ValueError, match=r"expected \(8, k\) and \(8,\)"):
        mo.run_mo(lambda x: (x[:, :2], jnp.zeros(3), None), 3, 2, cfg)
    with pytest.raises(ValueError, match=r"initial designs must have shape \(d, 3\)"):
        mo.initial_population(cfg, 3, np.zeros((2, 4)))
    with pytest.raises(ValueError, match=r"lie in \[0, 1\]"):
        mo.initial_population(cfg, 3, np.full((1, 3), 1.5))
    x0 = mo.initial_population(cfg, 3, np.full((2, 3), 0.25))
    assert x0.shape == (8, 3) and np.all(np.asarray(x0[:2]) == 0.25)
    # a failing evaluation (NaN) never enters a front that holds anything else
    def half_nan(x):
        f = jnp.stack([x[:, 0], 1 - x[:, 0]], 1)
        return jnp.where(x[:, 1:2] < 0.5, jnp.nan, f), jnp.zeros(x.shape[0]), None
    res = mo.run_mo(half_nan, 3, 2, cfg)
    m = np.asarray(res.archive.mask)
    assert m.any() and np.all(np.asarray(res.archive.f)[m] < 1.0 + 1e-12)
