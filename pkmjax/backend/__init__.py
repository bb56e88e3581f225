"""Execution: how pkmjax compiles (:mod:`~pkmjax.backend.compile`: ``jit`` with XLA options
per backend, CPU cores as devices), the swarm axis over devices (:mod:`~pkmjax.backend.sharding`)
and error messages (:mod:`~pkmjax.backend.messages`)."""
from pkmjax.backend import compile, messages, sharding  # noqa: F401
