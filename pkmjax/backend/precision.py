"""The working precision: float64 by default, float32 on request, never switched at import.

JAX computes in float32 unless ``jax_enable_x64`` is on, a process-wide setting.  Importing
pkmjax leaves it as it is, so a user's own float32 JAX program keeps its precision.  The
entry points that build pkmjax's data (:func:`pkmjax.make_robot`,
:meth:`pkmjax.DesignSpace.create`, :func:`pkmjax.make_task`, :class:`pkmjax.Problem` and the
command-line tools) call :func:`apply_default`, which switches float64 on unless the
environment variable ``PKMJAX_PRECISION`` is ``float32``.  :func:`enable_float64` switches it
on explicitly (e.g. before calling the kernels directly).

The kernels are dtype-generic: with ``PKMJAX_PRECISION=float32`` (and ``jax_enable_x64``
off) every array is float32, the IK's tolerances are floored at the precision's resolution
(:data:`pkmjax.kinematics.ik.TOLERANCE_FLOOR_EPS`), and the random restarts and design keys
are float64's (:mod:`pkmjax.math.random`, :func:`pkmjax.synthesis.fitness.design_hash`).
"""
from __future__ import annotations

import os

import jax

__all__ = ["ENV", "PRECISIONS", "default_precision", "enable_float64", "apply_default"]

ENV = "PKMJAX_PRECISION"
PRECISIONS = ("float64", "float32")


def default_precision(environ=None) -> str:
    """The precision the entry points use: ``PKMJAX_PRECISION`` in ``environ`` (default
    ``os.environ``), ``float64`` when unset.

    Raises:
      ValueError: for any other value than ``float64`` or ``float32``.
    """
    environ = os.environ if environ is None else environ
    value = environ.get(ENV, "").strip().lower() or "float64"
    if value not in PRECISIONS:
        raise ValueError(f"{ENV}={environ.get(ENV)!r}: use one of {', '.join(PRECISIONS)}")
    return value


def enable_float64() -> None:
    """Switch JAX to float64 (``jax_enable_x64``) for the whole process."""
    jax.config.update("jax_enable_x64", True)


def apply_default(environ=None) -> str:
    """Switch float64 on where it is the default precision (see the module doc) and it is not
    on yet; returns the precision in effect (``float64`` or ``float32``)."""
    if default_precision(environ) == "float64" and not jax.config.jax_enable_x64:
        enable_float64()
    return "float64" if jax.config.jax_enable_x64 else "float32"
