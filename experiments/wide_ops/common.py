"""The bench's corner-IK stage case (experiments/bench.py, time_stages.corners), rebuilt here
so that a variant can swap the IK core.  Robot III, tilt 30, Ts 0.01, 100 particles."""
from __future__ import annotations

import numpy as np


def setup_jax():
    import pkmjax
    from pkmjax.backend.compile import use_cpu_cores
    pkmjax.backend.compile.cap_cpu_isa()
    use_cpu_cores()  # as the bench's default path (the stage programs still run on one device)
    import jax
    jax.config.update("jax_enable_x64", True)
    return jax


def case(P=100, swarm="reach"):
    """(fit, task, lim, st, U, keys, build).  swarm 'random': uniform U (the bench's
    fallback); 'reach': P designs drawn from a uniform pool that pass stages 1-2 (so every
    design's corner IK iterates, closer to the converged swarms the bench times)."""
    import jax
    import jax.numpy as jnp

    from pkmjax.paper.sweep import design_space
    from pkmjax.synthesis import fitness as F
    from pkmjax.synthesis.checks import reach_violations
    from pkmjax.synthesis.settings import default_limits
    from pkmjax.synthesis.types import FitnessSettings
    from pkmjax.task.tasks import make_task
    task = make_task(30.0, ts=0.01)
    space = design_space("III", dict(scenario="paper", sections=None))
    fit = F.make_fitness(space, settings=FitnessSettings())
    spec, st = fit.space, fit.settings
    lim = default_limits()

    def build(U):
        phys = jax.vmap(spec.physical)(U)
        return jax.vmap(spec.robot)(phys), phys

    if swarm == "random":
        U = jax.random.uniform(jax.random.PRNGKey(1), (P, fit.n_dims))
    else:
        pool = jax.random.uniform(jax.random.PRNGKey(1), (20 * P, fit.n_dims))
        robots, ph = jax.jit(build)(pool)
        r1, r2 = jax.jit(jax.vmap(lambda r, a, b: reach_violations(r, task, a, b)))(
            robots, ph["r_base"], ph["r_plf"])
        ok = np.nonzero(np.asarray((r1 <= 0) & (r2 <= 0)))[0]
        if ok.size < P:
            raise RuntimeError(f"only {ok.size} reach-feasible designs in the pool")
        U = pool[ok[:P]]
    keys = jax.vmap(lambda u: F.design_key(u, st.seed))(U)
    return fit, task, lim, st, U, keys, build
