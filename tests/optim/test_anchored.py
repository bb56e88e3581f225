"""The anchored Pareto search (:mod:`pkmjax.optim.anchored`) on a constrained analytic
problem: its budget, its scalar fitness, and a front whose end is the PSO's optimum."""
import jax.numpy as jnp
import numpy as np
import pytest

from pkmjax.optim import anchored as A
from pkmjax.optim import multiobjective as mo
from pkmjax.optim import optimise
from pkmjax.optim.config import OptimiserConfig

N = 8


def constrained_zdt1(x):
    """ZDT1 on 8 variables, feasible only where g <= 1.5 (a uniform point has g ~ 5.5); the
    violation is >= 1e3 as a robot's hierarchical fitness, objectives in [0, 1.1) where
    feasible."""
    f1 = x[:, 0]
    g = 1.0 + 9.0 * jnp.mean(x[:, 1:], axis=1)
    f = jnp.stack([f1, g * (1.0 - jnp.sqrt(f1 / g))], 1)
    v = jnp.where(g > 1.5, 1e3 + g, 0.0)
    return jnp.where(v[:, None] > 0, 0.0, f), v, None


MO = mo.MOConfig("nsga2", 40, 14, seed=3, reference_point=(1.1, 1.1), xla_fusion=True)


def test_budget_and_bad_settings():
    cfg = A.AnchoredConfig(MO, 0.6)
    assert A.anchor_budget(cfg, 2) == (8, 5)            # 9 + 6 = 15 generations of 40
    both = A.AnchoredConfig(MO, 0.6, anchors="all")
    assert A.anchor_budget(both, 2) == (3, 6)           # 4 + 4 + 7 = 15
    assert both.anchor_indices(3) == (0, 1, 2)
    with pytest.raises(ValueError, match="anchor_share"):
        A.AnchoredConfig(MO, 1.0)
    with pytest.raises(ValueError, match="anchors"):
        A.AnchoredConfig(MO, anchors=(0, 0))
    with pytest.raises(ValueError, match="beyond"):
        A.AnchoredConfig(MO, anchors=(2,)).anchor_indices(2)
    with pytest.raises(ValueError, match="too few"):
        A.anchor_budget(A.AnchoredConfig(mo.MOConfig(generations=2)), 2)
    with pytest.raises(TypeError, match="MOConfig"):
        A.AnchoredConfig(OptimiserConfig())


def test_scalarised_fitness_is_the_hierarchical_one():
    x = jnp.asarray(np.random.default_rng(0).uniform(size=(64, N)))
    x = x.at[:32, 1:].multiply(0.05)                    # half of them feasible
    fit, (f, v, _) = A.scalarised(constrained_zdt1, 1)(x)
    f0, v0, _ = constrained_zdt1(x)
    assert 0 < int((v0 == 0).sum()) < 64
    np.testing.assert_array_equal(np.asarray(fit), np.where(v0 > 0, v0, 1e3 * f0[:, 1]))
    np.testing.assert_array_equal(np.asarray(f), np.asarray(f0))


def test_front_reaches_the_pso_optimum_within_the_budget():
    """The front's f1 end is at least as good as the PSO phase's best design (the archive
    keeps it), every design is feasible, all phases together evaluate P (G + 1) designs,
    and the plain NSGA-II run of the same budget from uniform designs ends no better at f2's
    end than the anchored front (f2 is the anchored objective)."""
    cfg = A.AnchoredConfig(MO, 0.6, anchors=(1,))
    res = A.run_anchored(constrained_zdt1, N, 2, cfg)
    assert res.n_evaluations == MO.population_size * (MO.generations + 1)
    arch = res.archive
    front = np.asarray(arch.mask) & (np.asarray(arch.v) <= 0)
    f = np.asarray(arch.f)[front]
    assert len(f) >= 10
    pso = res.anchors[1]
    assert pso.n_evaluations == 40 * 9
    assert f[:, 1].min() <= float(pso.best_fitness) / 1e3 + 1e-15
    # the PSO phase is a plain PSO run of its length: the same designs, the same best
    alone = optimise.run(A.scalarised(constrained_zdt1, 1), N,
                         OptimiserConfig("pso", 40, 8, seed=3, xla_fusion=True))
    assert float(alone.best_fitness) == float(pso.best_fitness)
    plain = mo.run_mo(constrained_zdt1, N, 2, MO)
    pf = np.asarray(plain.archive.f)[np.asarray(plain.archive.mask)
                                     & (np.asarray(plain.archive.v) <= 0)]
    assert len(pf) == 0 or f[:, 1].min() <= pf[:, 1].min()
