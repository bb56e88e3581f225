"""The swarm axis of a fitness evaluation over several devices: :func:`swarm_mesh` (a 1-D
``Mesh`` with axis ``"swarm"``) and :func:`sharded_fitness` (``shard_map`` over it, with padding
for a population the devices do not divide); :class:`pkmjax.optim.optimise.OptimiserConfig`
``devices`` turns it on."""
from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import NamedSharding
from jax.sharding import PartitionSpec as PS

__all__ = ["FitnessFn", "fitness_on_devices", "swarm_mesh", "sharded_fitness", "resolve_devices", "replicated", "replicated_shapes"]


def resolve_devices(devices):
    """The device count of an :class:`~pkmjax.optim.optimise.OptimiserConfig` ``devices`` value:
    ``"auto"`` -> every local device if they are CPU devices and more than one, else None;
    None and ints unchanged."""
    if devices != "auto":
        return devices
    n = jax.local_device_count()
    return n if n > 1 and jax.devices()[0].platform == "cpu" else None


# a fitness function: population (P, n) -> (fitness (P,), auxiliary pytree with leading P)
FitnessFn = Callable[[jax.Array], tuple[jax.Array, Any]]


def swarm_mesh(n_devices: int):
    """1-D device mesh with axis ``"swarm"`` over the first ``n_devices`` of ``jax.devices()``."""
    devs = jax.devices()
    if n_devices > len(devs):
        raise ValueError(f"devices={n_devices} but only {len(devs)} devices are visible "
                         f"({devs[0].platform}); on CPU, XLA_FLAGS="
                         f"--xla_force_host_platform_device_count={n_devices} fakes more")
    return jax.sharding.Mesh(np.array(devs[:n_devices]), ("swarm",))


def sharded_fitness(fitness_fn: FitnessFn, n_devices: int) -> FitnessFn:
    """``fitness_fn`` evaluated with its population axis split over ``n_devices`` devices
    (any output pytree whose leaves lead with the population axis).

    Each device evaluates its block of the (padded) swarm independently (``shard_map``: no
    communication inside the fitness, so per-design ``while_loop``s do not synchronise across
    devices); the padding rows (copies of particle 0) are removed from the outputs."""
    mesh = swarm_mesh(n_devices)

    def f(population, *args):
        P = population.shape[0]
        pad = (-P) % n_devices
        if pad:
            population = jnp.concatenate(
                [population, jnp.broadcast_to(population[:1], (pad,) + population.shape[1:])])
        population = jax.lax.with_sharding_constraint(population, NamedSharding(mesh, PS("swarm")))
        args = jax.lax.with_sharding_constraint(args, NamedSharding(mesh, PS()))
        body = jax.shard_map(lambda pop, a: fitness_fn(pop, *a), mesh=mesh,
                             in_specs=(PS("swarm"), PS()), out_specs=PS("swarm"), check_vma=False)
        # every output leaf has the population axis first (fitness and aux, or objectives,
        # violation and aux): the padding rows go
        return jax.tree.map(lambda v: v[:P], body(population, args))

    return f


def fitness_on_devices(fitness_fn: FitnessFn, devices) -> FitnessFn:
    """``fitness_fn`` sharded over the devices of an optimiser config's ``devices`` value
    (:func:`resolve_devices`), or ``fitness_fn`` itself for None or one device."""
    n = resolve_devices(devices)
    return sharded_fitness(fitness_fn, n) if n is not None and n > 1 else fitness_fn


def _replicated_sharding(n_devices):
    """The sharding of an array replicated on every device of the swarm mesh."""
    return NamedSharding(swarm_mesh(n_devices), PS())


def replicated(tree, n_devices):
    """``tree`` (inside ``jit``) constrained to be replicated over the swarm mesh of
    ``n_devices``, or unchanged for None or 1.  The optimiser state leaves every compiled
    step with this sharding, and the fresh state too, so the step sees the same input
    shardings in every generation and compiles once (a single-device first state and a
    mesh-sharded second one would compile the step twice)."""
    if n_devices is None or n_devices <= 1:
        return tree
    return jax.lax.with_sharding_constraint(tree, _replicated_sharding(n_devices))


def replicated_shapes(shapes, n_devices):
    """The ``jax.ShapeDtypeStruct`` tree ``shapes`` with the sharding :func:`replicated` gives
    (replicated over the swarm mesh of ``n_devices``; unchanged for None or 1): lowering a
    step for these shapes gives the program that the step's real inputs (whose shardings
    :func:`replicated` fixed) run, and so the same persistent-cache entry."""
    if n_devices is None or n_devices <= 1:
        return shapes
    sharding = _replicated_sharding(n_devices)
    return jax.tree.map(lambda s: jax.ShapeDtypeStruct(s.shape, s.dtype, sharding=sharding),
                        shapes)
