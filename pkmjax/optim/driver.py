"""The one optimiser driver: the generation loop of every run, single- or multi-objective.

A run is a pair of jitted programs, ``init() -> (state, record)`` (generation 0) and
``step(state) -> (state, record)`` (every later generation); :func:`drive` calls them from a
Python loop, one call per generation, times each generation (blocking until its results are
ready, so the timing measures it and not the dispatch), calls ``callback(gen, record,
state)`` after it and stacks the records.  :func:`pkmjax.optim.optimise.run` (PSO, CMA-ES)
and :func:`pkmjax.optim.multiobjective.run_mo` (NSGA-II, MOPSO) build their programs and
hand them to it; :func:`initial_designs` is the one check of the designs a run starts from.
"""
from __future__ import annotations

import time
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["Drive", "drive", "initial_designs"]


class Drive(NamedTuple):
    """What :func:`drive` returns.

    Attributes:
        state: the last generation's state.
        records: the per-generation records stacked along a leading axis (G + 1).
        wall_times: (G + 1,) seconds of each generation.
        wall_total: seconds of the whole loop.
    """
    state: Any
    records: Any
    wall_times: np.ndarray
    wall_total: float


def drive(init: Callable[[], tuple], step: Callable[[Any], tuple], generations: int,
          callback: Callable[[int, Any, Any], Any] | None = None) -> Drive:
    """Run generation 0 (``init()``) and ``generations`` further ones (``step(state)``).

    Args:
        init: ``() -> (state, record)``.
        step: ``state -> (state, record)``.
        generations: G >= 0 after generation 0.
        callback: optional ``callback(gen, record, state)`` after every generation
            (gen = 0..G), e.g. :func:`pkmjax.optim.optimise.progress_printer`.

    Returns:
        :class:`Drive`.
    """
    times, records = [], []
    t_start = time.perf_counter()
    state = None
    for gen in range(int(generations) + 1):
        t0 = time.perf_counter()
        state, record = init() if gen == 0 else step(state)
        jax.block_until_ready((state, record))
        times.append(time.perf_counter() - t0)
        records.append(record)
        if callback is not None:
            callback(gen, record, state)
    wall_total = time.perf_counter() - t_start
    stacked = jax.tree.map(lambda *xs: jnp.stack(xs), *records)
    return Drive(state, stacked, np.asarray(times), wall_total)


def initial_designs(designs, n_dims: int, population_size: int, dtype) -> np.ndarray:
    """The designs (d, n) a run starts from, checked: d <= P rows in the unit box [0, 1]^n.

    Args:
        designs: (d, n) array-like (a single design (n,) is one row).
        n_dims: n.  population_size: P.  dtype: the run's float dtype.

    Raises:
        ValueError: on another shape, more rows than P, or values outside [0, 1] or not finite.
    """
    d = np.atleast_2d(np.asarray(designs, dtype))
    if d.ndim != 2 or d.shape[1] != n_dims or len(d) > population_size:
        raise ValueError(f"initial designs must have shape (d, {n_dims}) with d <= the "
                         f"population size {population_size}, got {np.shape(designs)}")
    if not np.all(np.isfinite(d)) or (d.size and (d.min() < 0 or d.max() > 1)):
        raise ValueError("initial designs must be finite and lie in [0, 1] (the unit box)")
    return d
