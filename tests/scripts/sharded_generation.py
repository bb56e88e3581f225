"""Run by tests/test_sharding.py in a subprocess with 4 forced host devices: one generation
sharded over the devices vs unsharded, for swarm sizes 8 (divisible) and 6 (padded).

The fitness uses real pkmjax kernels but compiles in seconds: robot III built from the
design vector, its full constraint residual at the first cube corner for a design-dependent
joint guess, and a fixed-point iteration in a while_loop whose trip count differs per design
(so each device iterating its own block of the swarm is exercised).  Also whether
``optimise.compile_generation`` (a study's background compile) builds the program the run
executes (``same_program``), and a multi-objective run (NSGA-II) sharded vs unsharded.
Prints one JSON line."""
import json

import jax
import jax.numpy as jnp
import numpy as np

import pkmjax as pk
from pkmjax import paper
from pkmjax.optim import optimise
from pkmjax.optim.generation import _STEP, _static_args
from pkmjax.task.trajectory import cube_corners

assert len(jax.devices()) == 4, jax.devices()
spec = paper.robot_spec("III")
x0 = jnp.asarray(cube_corners(0.0)[0])


def fitness(pop):
    def one(u):
        robot = paper.robot_from_vector("III", u)
        q = jnp.broadcast_to(jnp.pi * (u[:6] - 0.5), (6, 6))
        phi = pk.kinematics.closure.constraints(robot, q, x0)

        def body(c):
            z, k = c
            return jnp.cos(z) * u[0] + 0.5 * u[1], k + 1

        z, k = jax.lax.while_loop(lambda c: (jnp.abs(jnp.cos(c[0]) * u[0] + 0.5 * u[1] - c[0]) > 1e-13)
                                  & (c[1] < 200), body, (jnp.zeros(()), jnp.int32(0)))
        return jnp.mean(jnp.abs(phi)) + z, k

    f, its = jax.vmap(one)(pop)
    return f, {"iterations": its}


out = {}
for P in (8, 6):
    res = {}
    for devices in (None, 4):
        cfg = pk.optim.config.OptimiserConfig("pso", population_size=P, generations=1, seed=5,
                                 devices=devices)
        n = len(spec.variables)
        state, rec0 = optimise.make_init(fitness, cfg, n)()
        # the executable the step runs on this state vs the one compile_generation builds
        run_text = _STEP[cfg.xla_fusion].lower(state, (), **_static_args(fitness, cfg, n)) \
            .compile().as_text()
        same_program = optimise.compile_generation(fitness, cfg, n).as_text() == run_text
        state, rec1 = optimise.make_generation_step(fitness, cfg, len(spec.variables))(state)
        res[str(devices)] = dict(
            fitness0=np.asarray(rec0.fitness).tolist(), fitness1=np.asarray(rec1.fitness).tolist(),
            population1=np.asarray(rec1.population).tolist(),
            next_position=np.asarray(state.es_state.position).tolist(),
            next_velocity=np.asarray(state.es_state.velocity).tolist(),
            iterations=np.asarray(rec1.aux["iterations"]).tolist(),
            best=float(state.best_fitness), same_program=same_program,
            sharding=str(getattr(rec1.fitness, "sharding", None)))
    out[str(P)] = res

def two_objectives(pop):
    """The same kernels as two objectives and a violation (NSGA-II through the driver)."""
    f, aux = fitness(pop)
    return jnp.stack([f, jnp.sum((pop - 0.3) ** 2, 1)], 1), jnp.maximum(f - 1.0, 0.0), aux


for P in (8, 6):
    res = {}
    for devices in (None, 4):
        cfg = pk.MOConfig("nsga2", population_size=P, generations=2, seed=5, devices=devices,
                          reference_point=(10.0, 10.0))
        r = pk.optim.multiobjective.run_mo(two_objectives, len(spec.variables), 2, cfg)
        res[str(devices)] = dict(
            hypervolume=np.asarray(r.history.hypervolume).tolist(),
            archive_f=np.asarray(r.archive.f).tolist(), mask=np.asarray(r.archive.mask).tolist(),
            iterations=np.asarray(r.archive.aux["iterations"]).tolist())
    out["mo" + str(P)] = res
print("RESULT " + json.dumps(out))
