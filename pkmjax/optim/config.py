"""Settings of :mod:`pkmjax.optim.optimise`: :class:`OptimiserConfig` (validated on construction),
the supported methods and their smallest populations, the fitness value that stands in for a
failed evaluation, and the type of a fitness function."""
from __future__ import annotations

import difflib
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["OptimiserConfig", "FAILED_FITNESS", "METHODS", "MIN_POPULATION"]

#: Value that replaces non-finite fitness before it reaches evosax. Finite (so rank-based and
#: arithmetic updates stay well defined) and representable in float32.
FAILED_FITNESS = 1e30

#: Supported methods and their smallest sensible population.  CMA-ES with P < 4 has a single
#: elite, so evosax's rank-mu learning rate c_mu is exactly 0 (the covariance only learns from
#: the rank-one path) — degenerate, hence refused.
MIN_POPULATION = {"pso": 2, "gbest_pso": 2, "cmaes": 4}
METHODS = tuple(MIN_POPULATION)

@dataclass(frozen=True)
class OptimiserConfig:
    """Optimiser settings (validated on construction; hashable).

    Attributes:
        method: ``"pso"`` (MATLAB particleswarm, :class:`pkmjax.optim.pso.AdaptivePSO`),
            ``"gbest_pso"`` (evosax global-best PSO) or ``"cmaes"`` (evosax CMA-ES).
        population_size: P, particles / samples per generation (PSO >= 2, CMA-ES >= 4).
        generations: G >= 1 generations after generation 0; P*(G+1) evaluations in total.
        seed: PRNG seed; the same config gives a bitwise identical result.
        inertia_coeff: ``gbest_pso`` inertia w; ``None`` keeps evosax's 0.75.
        cognitive_coeff, social_coeff: self and social weights of both PSOs (c1, c2); ``None``
            keeps the method's default (``pso``: 1.49, 1.49; ``gbest_pso``: 1.5, 2.0).
        inertia_range: ``pso`` bounds of the adaptive inertia, (0.1, 1.1) as MATLAB.
        min_neighbors_fraction: ``pso`` smallest neighbourhood as a share of the swarm (0.25).
        init_std: CMA-ES initial step size in unit-box coordinates.
        init_mean: CMA-ES initial mean (every coordinate), the box centre by default.
        pso_wall_reflection: ``gbest_pso`` bound handling (``pso`` sets the position to the
            bound and the velocity component to zero, as MATLAB). A velocity component whose step was clipped
            at a bound becomes ``-pso_wall_reflection * v`` (0: absorbing wall, 1: elastic).
            Plain clipping with kept or zeroed velocity lets whole coordinates of the swarm
            collapse exactly onto a bound and stall there; a damped reflection avoids that.
        devices: ``"auto"`` (default) shards the swarm over every local device when
            those are CPU devices and more than one (the command-line tools force one per
            core, :func:`pkmjax.backend.compile.use_cpu_cores`), else uses the default device;
            ``None`` always evaluates the swarm on the default device; an int k shards the
            swarm axis of every fitness evaluation over the first k devices of
            ``jax.devices()`` (a 1-D ``Mesh`` with axis ``"swarm"``, ``shard_map`` with
            ``NamedSharding`` inputs).  A population that k does not divide is padded with
            copies of its first particle, and the padding is dropped before ``tell``, so
            results equal the unsharded ones (bit for bit on the CPU).  Under
            ``jax.distributed.initialize`` the devices are those of every process.
        swarms: k >= 1 independent swarms (or CMA-ES instances) of ``population_size``
            each, advanced together: every generation evaluates all k P points in one batched
            fitness call, and the best over all swarms is the result (a restart strategy
            that costs no extra calls: on an accelerator the k P designs share one launch).
            Swarm j's points are rows j P .. (j + 1) P - 1 of each generation's population.
        xla_fusion: compile the generation step with XLA's fusion pass.  Default ``False``
            (:func:`pkmjax.jit`): on the CPU the full-size generation then compiles in about
            half the time, runs faster and needs less memory (BENCHMARKS.md, "Fusion off on
            the CPU"); ``True`` is plain ``jax.jit``.
    """

    method: str = "pso"
    population_size: int = 100
    generations: int = 30
    seed: int = 0
    inertia_coeff: float | None = None
    cognitive_coeff: float | None = None
    social_coeff: float | None = None
    inertia_range: tuple[float, float] = (0.1, 1.1)
    min_neighbors_fraction: float = 0.25
    init_std: float = 0.3
    init_mean: float = 0.5
    pso_wall_reflection: float = 0.5
    devices: int | str | None = "auto"
    swarms: int = 1
    xla_fusion: bool = False

    def __post_init__(self):
        if not isinstance(self.method, str) or self.method not in MIN_POPULATION:
            hint = ""
            if isinstance(self.method, str):
                close = difflib.get_close_matches(self.method.lower().replace("-", "").replace("_", ""),
                                                  METHODS, n=1, cutoff=0.5)
                if close:
                    hint = f"; did you mean {close[0]!r}?"
            raise ValueError(f"unknown optimiser method {self.method!r}{hint} "
                             f"(choose one of {', '.join(map(repr, METHODS))})")
        if not _is_int(self.population_size):
            raise TypeError(f"population_size must be an int, got {self.population_size!r}")
        p_min = MIN_POPULATION[self.method]
        if self.population_size < p_min:
            raise ValueError(f"population_size={self.population_size} is too small for "
                             f"{self.method!r}: it needs population_size >= {p_min}")
        if not _is_int(self.generations):
            raise TypeError(f"generations must be an int, got {self.generations!r}")
        if self.generations < 1:
            raise ValueError(f"generations must be >= 1, got {self.generations}")
        if not _is_int(self.seed):
            raise TypeError(f"seed must be an int, got {self.seed!r}")
        if not 0 <= self.seed < 2**32:
            raise ValueError(f"seed must lie in [0, 2**32), got {self.seed}")
        for name in ("inertia_coeff", "cognitive_coeff", "social_coeff"):
            v = getattr(self, name)
            if v is not None and not _is_finite_real(v):
                raise ValueError(f"{name} must be a finite number or None, got {v!r}")
        w = self.inertia_range
        if not (isinstance(w, tuple) and len(w) == 2 and all(_is_finite_real(x) for x in w)
                and 0.0 <= w[0] <= w[1]):
            raise ValueError(f"inertia_range must be a tuple (low, high) with 0 <= low <= high, "
                             f"got {w!r}")
        if not (_is_finite_real(self.min_neighbors_fraction)
                and 0.0 < self.min_neighbors_fraction <= 1.0):
            raise ValueError(f"min_neighbors_fraction must lie in (0, 1], "
                             f"got {self.min_neighbors_fraction!r}")
        if not (_is_finite_real(self.init_std) and self.init_std > 0):
            raise ValueError(f"init_std must be a finite number > 0, got {self.init_std!r}")
        if not (_is_finite_real(self.init_mean) and 0.0 <= self.init_mean <= 1.0):
            raise ValueError(f"init_mean must lie in [0, 1], got {self.init_mean!r}")
        if not (_is_finite_real(self.pso_wall_reflection)
                and 0.0 <= self.pso_wall_reflection <= 1.0):
            raise ValueError(f"pso_wall_reflection must lie in [0, 1], "
                             f"got {self.pso_wall_reflection!r}")
        if not (self.devices is None or self.devices == "auto"
                or (_is_int(self.devices) and self.devices >= 1)):
            raise ValueError(f"devices must be 'auto', None or an int >= 1, got "
                             f"{self.devices!r}")
        if not (_is_int(self.swarms) and self.swarms >= 1):
            raise ValueError(f"swarms must be an int >= 1, got {self.swarms!r}")
        if not isinstance(self.xla_fusion, bool):
            raise ValueError(f"xla_fusion must be True or False, got {self.xla_fusion!r}")


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def _is_finite_real(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) \
        and math.isfinite(v)
