"""Execution: how pkmjax compiles (:mod:`~pkmjax.backend.compile`: ``jit`` with XLA options
per backend, CPU cores as devices), the swarm axis over devices (:mod:`~pkmjax.backend.sharding`)
error messages (:mod:`~pkmjax.backend.messages`) and the working precision
(:mod:`~pkmjax.backend.precision`: float64 unless ``PKMJAX_PRECISION=float32``)."""
from pkmjax.backend import compile, messages, precision, sharding  # noqa: F401
