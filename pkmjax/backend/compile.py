"""How pkmjax compiles: ``jax.jit`` with XLA options chosen per backend.

pkmjax's kernels are long unrolled elementwise DAGs (structure-of-arrays kinematics, unrolled
LU, forward-mode derivatives of both).  On the CPU, XLA's instruction fusion turns such a DAG
into a few enormous loop fusions, duplicating shared subexpressions into each, and LLVM then
spends minutes and gigabytes optimising them.  Without the fusion pass (BENCHMARKS.md,
"Fusion off on the CPU") the design-derivative programs of :mod:`pkmjax.synthesis.refine` compile at
all instead of running out of memory, the batched fitness compiles in about half the time,
and at run time the unfused programs are as fast or faster, with less memory.  So on the CPU pkmjax compiles with ``xla_disable_hlo_passes=fusion`` (the optimiser
too, unless ``OptimiserConfig(xla_fusion=True)``); on GPUs/TPUs, where fusion is what makes
elementwise code fast, XLA's defaults always stay.

``PKMJAX_XLA_FUSION=1`` in the environment keeps XLA's default pipeline on every backend (for
A/B comparisons: run ``python -m experiments.bench`` with and without it).

``PKMJAX_XLA_YNN=1`` (opt-in) has XLA run elementwise operations on the CPU through YNNPACK
(``xla_cpu_experimental_ynn_fusion_type=LIBRARY_FUSION_TYPE_ELTWISE``, where this jaxlib
accepts it).  XLA's own loops for them (jaxlib 0.10.2) keep every vector of a loop iteration
in a stack slot allocated inside the loop; YNNPACK's kernels run chains of elementwise
operations several times faster, with bit-identical fitness values (BENCHMARKS.md,
"YNNPACK").  It is not the default because the option is
experimental in XLA and fails at run time on some programs: the design-derivative programs
of :mod:`pkmjax.synthesis.refine` stop with "Instruction with unsupported layout in YNN fusion" (an
array with a non-default layout).  YNNPACK also handles arrays with a trailing unit axis
badly, which is why :mod:`pkmjax.dynamics.legwise` keeps its arrays (m, T), and on some hosts it
makes the trajectory scan slower.

On hosts with AVX-512, :func:`cap_cpu_isa` (called by the command-line tools, and by any
program before its first JAX computation) caps the instruction set of XLA's CPU code at
AVX2 (``--xla_cpu_max_isa=AVX2`` appended to ``XLA_FLAGS``); importing pkmjax changes no
environment variable.  The reason is a code-generation defect of XLA's CPU emitters in
jaxlib 0.10.2 (BENCHMARKS.md, "The AVX2 cap"): with AVX-512 the elementwise loop of a flat
array moves every 8-double vector through the stack as two 32-byte stores and one 64-byte
load, which the CPU cannot forward, so each vector waits for the store to retire.  Capped
at AVX2 the same loop uses one register width throughout and runs about twice as fast, with
the same fitness.  The flag only counts if it is set before XLA reads ``XLA_FLAGS``
(at the first computation), so call it before computing anything with JAX;
``PKMJAX_CPU_MAX_ISA=native`` keeps XLA's choice, any other value (``AVX``, ``AVX512``, ...)
is passed on as the cap.
"""
from __future__ import annotations

import functools
import os
import warnings

import jax

from pkmjax.backend import precision

__all__ = ["CPU_COMPILER_OPTIONS", "CPU_YNN_OPTIONS", "compiler_options", "xla_accepts", "jit",
           "cap_cpu_isa", "cpu_cores", "use_cpu_cores", "init_jax"]

CPU_COMPILER_OPTIONS = {"xla_disable_hlo_passes": "fusion"}
# elementwise operations through YNNPACK (opt-in, module doc); added only where XLA accepts it
CPU_YNN_OPTIONS = {"xla_cpu_experimental_ynn_fusion_type": "LIBRARY_FUSION_TYPE_ELTWISE"}


def _cpu_flags(cpuinfo: str) -> set:
    try:
        with open(cpuinfo) as f:
            for line in f:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def cap_cpu_isa(environ=None, cpuinfo: str = "/proc/cpuinfo") -> str | None:
    """Append ``--xla_cpu_max_isa=AVX2`` to ``XLA_FLAGS`` in ``environ`` (default
    ``os.environ``) if the host has AVX-512 (``avx512f`` in ``cpuinfo``'s flags) and neither
    ``XLA_FLAGS`` nor ``PKMJAX_CPU_MAX_ISA`` already decide the instruction set (see the
    module doc for why).  ``PKMJAX_CPU_MAX_ISA=native`` disables the cap; another value is
    used as the cap on any host.  Returns the flag added, or None.

    Nothing is added with a jaxlib older than 0.4.34: XLA gained the flag in autumn 2024, and
    an XLA that does not know a flag in ``XLA_FLAGS`` aborts the process."""
    environ = os.environ if environ is None else environ
    flags = environ.get("XLA_FLAGS", "")
    if "xla_cpu_max_isa" in flags or _jaxlib_version() < (0, 4, 34):
        return None
    isa = environ.get("PKMJAX_CPU_MAX_ISA", "").strip()
    if isa.lower() == "native":
        return None
    if not isa:
        if "avx512f" not in _cpu_flags(cpuinfo):
            return None
        isa = "AVX2"
    flag = f"--xla_cpu_max_isa={isa}"
    environ["XLA_FLAGS"] = f"{flags} {flag}".strip()
    if environ is os.environ and _backends_initialised():
        warnings.warn(f"cap_cpu_isa was called after JAX's first computation, so XLA has "
                      f"already read XLA_FLAGS and ignores {flag} (elementwise CPU code then "
                      f"runs up to ~2x slower on AVX-512 hosts); call it first, or start "
                      f"Python with XLA_FLAGS={flag}",
                      RuntimeWarning, stacklevel=2)
    return flag


def cpu_cores() -> int:
    """The CPU cores this process may run on (its affinity mask)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def use_cpu_cores(jobs: int = 1, environ=None) -> int | None:
    """Give XLA one CPU device per core (``--xla_force_host_platform_device_count``, appended
    to ``XLA_FLAGS`` in ``environ``, default ``os.environ``), ``cores // jobs`` of them for
    each of ``jobs`` processes, so that the optimiser's default ``devices="auto"`` shards
    every generation over the cores.  Measured on 2 cores (BENCHMARKS.md, "Forced CPU
    devices"): the generation of the main bench row runs 1.29x faster sharded over two
    devices than on one.  Like :func:`cap_cpu_isa` it only counts before JAX's first
    computation: after it (a command's ``main()`` called from Python) nothing is changed.
    Nothing is added either when ``XLA_FLAGS`` already sets the device count, and
    ``PKMJAX_CPU_DEVICES`` in the environment replaces ``cores // jobs`` (``1``: one
    device).  Returns the device count set, or None."""
    environ = os.environ if environ is None else environ
    flags = environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" in flags:
        return None
    wanted = environ.get("PKMJAX_CPU_DEVICES", "").strip()
    try:
        n = int(wanted) if wanted else max(1, cpu_cores() // max(1, int(jobs)))
    except ValueError:
        raise ValueError(f"PKMJAX_CPU_DEVICES must be a whole number, got {wanted!r}") from None
    if n < 1:
        raise ValueError(f"PKMJAX_CPU_DEVICES must be >= 1, got {n}")
    if n == 1:
        return 1
    if environ is os.environ and _backends_initialised():
        return None  # too late for this process (e.g. a command's main() called in Python)
    # XLA's CPU collectives abort the process when one device reaches a collective more
    # than 40 s after another; the shards of a generation may differ that much (the nested
    # cross-section design runs only for the designs that reach stage 10, a loaded host),
    # so the wait is limited to a week instead
    wait = " ".join(f"--{f}=604800" for f in _COLLECTIVE_TIMEOUTS if f not in flags)
    environ["XLA_FLAGS"] = (f"{flags} --xla_force_host_platform_device_count={n} "
                            f"{wait}").strip()
    return n


_COLLECTIVE_TIMEOUTS = ("xla_cpu_collective_call_terminate_timeout_seconds",
                        "xla_cpu_collective_timeout_seconds")


def _jaxlib_version() -> tuple:
    from importlib.metadata import PackageNotFoundError, version
    try:
        parts = version("jaxlib").split(".")[:3]
        return tuple(int("".join(ch for ch in p if ch.isdigit()) or 0) for p in parts)
    except (PackageNotFoundError, ValueError):
        return (0,)


def _backends_initialised() -> bool:
    try:
        from jax._src import xla_bridge
        return bool(xla_bridge.backends_are_initialized())
    except Exception:  # a private API: if it moves, say nothing rather than fail
        return False


def compiler_options(backend: str | None = None, fusion: bool = False) -> dict:
    """XLA compiler options pkmjax uses for programs on ``backend`` (default: JAX's default
    backend); empty where XLA's defaults are kept (``fusion=True``, other backends, or
    ``PKMJAX_XLA_FUSION=1``)."""
    if fusion or os.environ.get("PKMJAX_XLA_FUSION", "") not in ("", "0"):
        return {}
    backend = backend or jax.default_backend()
    if backend != "cpu":
        return {}
    opts = dict(CPU_COMPILER_OPTIONS)
    if os.environ.get("PKMJAX_XLA_YNN", "") == "1" and xla_accepts(CPU_YNN_OPTIONS, "cpu"):
        opts.update(CPU_YNN_OPTIONS)
    return opts


@functools.lru_cache(maxsize=None)
def _accepts(items: tuple, backend: str) -> bool:
    try:
        v = jax.device_put(jax.numpy.zeros(2), jax.local_devices(backend=backend)[0])
        jax.jit(lambda v: v + 1, compiler_options=dict(items)).lower(v).compile()
        return True
    except Exception:  # an option this XLA does not know: it rejects the compilation
        return False


def xla_accepts(options: dict, backend: str = "cpu") -> bool:
    """Whether XLA on ``backend`` compiles a trivial program with these compiler options
    (options are version-specific; one XLA does not know makes every compilation fail).
    Cached per option set."""
    return _accepts(tuple(sorted(options.items())), backend)


class _LazyJit:
    """``jax.jit(fun, compiler_options=compiler_options(), **kwargs)``, built at the first
    call rather than at import (so that importing pkmjax does not initialise JAX's backends
    and a user can still pick the platform), one per backend and option setting."""

    def __init__(self, fun, kwargs, fusion):
        self._fun, self._kwargs, self._fusion, self._jitted = fun, kwargs, fusion, {}
        functools.update_wrapper(self, fun)

    def _get(self, nested=False):
        # JAX accepts compiler options only on a top-level jit; called under another
        # transformation (grad, vmap, an outer jit) this is a nested jit, compiled as part of
        # the outer program with the outer program's options
        opts = {} if nested else compiler_options(fusion=self._fusion)
        key = (jax.default_backend(), tuple(sorted(opts.items())))
        if key not in self._jitted:
            self._jitted[key] = jax.jit(self._fun, compiler_options=opts or None, **self._kwargs)
        return self._jitted[key]

    def __call__(self, *args, **kwargs):
        nested = any(isinstance(a, jax.core.Tracer) for a in jax.tree.leaves((args, kwargs)))
        return self._get(nested)(*args, **kwargs)

    def __get__(self, obj, objtype=None):
        # as a method decorator: bind the instance as the first (e.g. static "self") argument
        return self if obj is None else functools.partial(self.__call__, obj)

    def lower(self, *args, **kwargs):
        return self._get().lower(*args, **kwargs)

    def eval_shape(self, *args, **kwargs):
        return self._get().eval_shape(*args, **kwargs)


def jit(fun=None, *, fusion: bool = False, **kwargs):
    """``jax.jit`` with pkmjax's compiler options (see the module doc); use it like
    ``jax.jit``, also as a decorator (``@jit`` or ``@partial(jit, static_argnames=...)``).

    fusion: keep XLA's fusion pass on the CPU too (``jax.jit`` behaviour; for the
    optimiser's generation step see :class:`pkmjax.optim.optimise.OptimiserConfig` ``xla_fusion``).
    The returned callable supports ``__call__``, ``lower`` and ``eval_shape``."""
    if "compiler_options" in kwargs:
        raise TypeError("pkmjax.jit chooses compiler_options itself; use jax.jit to set them")
    if fun is None:
        return lambda f: _LazyJit(f, kwargs, fusion)
    return _LazyJit(fun, kwargs, fusion)


def init_jax(cache_dir: str | None, jobs: int = 1):
    """The command-line tools' JAX setup, before the first computation: the CPU instruction
    set cap (:func:`pkmjax.cap_cpu_isa`), one CPU device per core for each of ``jobs``
    processes (:func:`use_cpu_cores`; the optimiser shards its generations
    over them), the default precision (float64 unless ``PKMJAX_PRECISION=float32``:
    :mod:`pkmjax.backend.precision`) and the persistent compilation cache in ``cache_dir``
    (None or '' for none)."""
    cap_cpu_isa()
    use_cpu_cores(jobs)
    precision.apply_default()
    if cache_dir:
        jax.config.update("jax_compilation_cache_dir", os.path.expanduser(cache_dir))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 2.0)
