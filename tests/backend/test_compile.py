"""pkmjax.jit: XLA fusion off on the CPU (see pkmjax/compile.py), same numbers as jax.jit."""
import gc
import os
import re
import subprocess
import sys
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import map_count, random_chain

import pkmjax as pk
from pkmjax.backend import compile as C
from pkmjax.backend.compile import _cpu_flags, cap_cpu_isa
from pkmjax.kinematics import closure as K
from pkmjax.math import soa as S
from pkmjax.synthesis.sensitivity import newton_polish


@pytest.fixture(scope="module")
def problem():
    # a generator of its own: the session's rng fixture would give another problem for every
    # order in which the test files run (and the round-off bound below holds for this one)
    rng = np.random.default_rng(2020)
    chain = random_chain(rng)
    robot = pk.model.robot.make_robot(chain, pk.model.couplings.base_circular(0.5), pk.model.couplings.platform_circular(0.2))
    q = jnp.asarray(rng.uniform(-1, 1, (40, 6, 6)))
    x = jnp.asarray(np.c_[rng.normal(0, 0.1, (40, 3)) + [0, 0, 0.6], rng.normal(0, 0.2, (40, 3))])
    # two Newton steps on the constraints: a long unrolled elementwise DAG like the kernels
    f = lambda q, x: S.to_last(newton_polish(pk.kinematics.legs.leg_params(robot), K.platform_params(robot),
                                             S.from_last(q), S.from_last(x), steps=2)[0])
    f.robot = robot
    return f, q, x


def test_cpu_programs_compile_without_fusion(problem, monkeypatch):
    f, q, x = problem
    assert jax.default_backend() == "cpu"
    opts = C.compiler_options()
    assert opts["xla_disable_hlo_passes"] == "fusion"
    # multi-op fusions are "%fused_computation..."; without the pass XLA's CPU thunk runtime
    # still wraps every single op in a kernel ("%wrapped_<op>_computation")
    n_fusions = lambda j: len(re.findall(r"^%fused_computation", j.lower(q, x).compile().as_text(),
                                         re.M))
    assert n_fusions(jax.jit(f)) > 0  # the check below can fail: XLA fuses this program by default
    assert n_fusions(C.jit(f)) == 0
    monkeypatch.setenv("PKMJAX_XLA_FUSION", "1")
    assert C.compiler_options() == {}
    assert n_fusions(C.jit(f)) > 0


def test_same_numbers_as_jax_jit(problem):
    f, q, x = problem
    a, b = C.jit(f)(q, x), jax.jit(f)(q, x)
    ok = np.isfinite(np.asarray(b))
    assert ok.mean() > 0.5
    # the programs differ only in how XLA groups and orders the floating-point operations;
    # the two Newton solves from random q amplify that round-off by each element's
    # sensitivity to q (kappa: its change per unit relative change of q, 1e2 typically and
    # up to 1e8 for the worst conditioned samples): every element lies within what a
    # relative perturbation of q by 1e-11 (about 1e5 ulps) changes it, and the elements of
    # well-conditioned samples agree to round-off
    a, b = np.asarray(a), np.asarray(b)
    h = 1e-9
    sign = np.where(np.random.default_rng(1).random(q.shape) < 0.5, -1.0, 1.0)
    kappa = np.abs(np.asarray(jax.jit(f)(q * (1 + h * sign), x)) - b) / h
    assert np.all(np.abs(a - b)[ok] <= 1e-11 * kappa[ok] + 1e-12)
    well = ok & (kappa < 1e3)
    assert well.mean() > 0.5
    np.testing.assert_allclose(a[well], b[well], rtol=1e-10, atol=1e-10)
    # the constraint residual itself (no solve) agrees to round-off
    lp, pp = pk.kinematics.legs.leg_params(f.robot), K.platform_params(f.robot)
    res = lambda q, x: jnp.stack(K.constraint_residual_soa(lp, pp, S.from_last(q), S.from_last(x)), -1)
    np.testing.assert_allclose(C.jit(res)(q, x), jax.jit(res)(q, x), rtol=1e-12, atol=1e-13)


def test_decorator_forms_and_static_arguments():
    @C.jit
    def square(v):
        return v * v

    @partial(C.jit, static_argnames=("power",))
    def pw(v, power):
        return v ** power

    v = jnp.arange(3.0)
    np.testing.assert_array_equal(square(v), v * v)
    np.testing.assert_array_equal(pw(v, power=3), v ** 3)
    assert square.__name__ == "square"
    with pytest.raises(TypeError, match="compiler_options"):
        C.jit(square, compiler_options={})


def test_optimiser_step_with_and_without_fusion_agree():
    """OptimiserConfig.xla_fusion picks the compiled program, not the numbers."""
    from pkmjax.optim import optimise

    def sphere(pop):
        return jnp.sum((pop - 0.3) ** 2, axis=-1), {}

    runs = {f: optimise.run_scan(sphere, 3, pk.optim.config.OptimiserConfig(
        population_size=8, generations=3, seed=1, xla_fusion=f)) for f in (False, True)}
    np.testing.assert_allclose(np.asarray(runs[False].best_x), np.asarray(runs[True].best_x),
                               rtol=1e-12)
    with pytest.raises(ValueError, match="xla_fusion"):
        pk.optim.config.OptimiserConfig(xla_fusion="yes")


def test_usable_under_other_transformations():
    """A pk.jit function called under grad, vmap or an outer jit is a nested jit (JAX refuses
    compiler options there): it must still work and give jax.jit's numbers."""
    f = C.jit(lambda v: jnp.sum(jnp.sin(v) * v))
    v = jnp.linspace(0.0, 1.0, 5)
    expect = jnp.sin(v) + v * jnp.cos(v)
    np.testing.assert_allclose(jax.grad(f)(v), expect, rtol=1e-12)
    np.testing.assert_allclose(jax.jit(jax.grad(f))(v), expect, rtol=1e-12)
    np.testing.assert_allclose(C.jit(lambda w: jax.grad(f)(w))(v), expect, rtol=1e-12)
    np.testing.assert_allclose(jax.vmap(f)(jnp.stack([v, 2 * v])),
                               [f(v), f(2 * v)], rtol=1e-12)


def _cpuinfo(tmp_path, flags):
    p = tmp_path / "cpuinfo"
    p.write_text(f"processor\t: 0\nmodel name\t: test\nflags\t\t: {flags}\n\n")
    return str(p)


def test_cpu_isa_capped_at_avx2_only_on_avx512_hosts(tmp_path):
    avx512 = _cpuinfo(tmp_path, "fpu sse2 avx avx2 fma avx512f avx512bw")
    env = {"XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    assert cap_cpu_isa(env, avx512) == "--xla_cpu_max_isa=AVX2"
    assert env["XLA_FLAGS"] == "--xla_force_host_platform_device_count=2 --xla_cpu_max_isa=AVX2"
    # idempotent: the flag is there now
    assert cap_cpu_isa(env, avx512) is None
    assert env["XLA_FLAGS"].count("xla_cpu_max_isa") == 1
    env = {}
    assert cap_cpu_isa(env, avx512) == "--xla_cpu_max_isa=AVX2"
    assert env == {"XLA_FLAGS": "--xla_cpu_max_isa=AVX2"}
    # no AVX-512, or no cpuinfo at all: XLA's choice stays
    env = {}
    assert cap_cpu_isa(env, _cpuinfo(tmp_path, "fpu sse2 avx avx2 fma")) is None
    assert cap_cpu_isa(env, str(tmp_path / "missing")) is None
    assert env == {}


def test_cpu_isa_not_capped_with_a_jaxlib_that_lacks_the_flag(tmp_path, monkeypatch):
    # an XLA that does not know a flag in XLA_FLAGS aborts the process
    avx512 = _cpuinfo(tmp_path, "avx2 avx512f")
    monkeypatch.setattr(C, "_jaxlib_version", lambda: (0, 4, 30))
    env = {}
    assert cap_cpu_isa(env, avx512) is None and env == {}
    monkeypatch.setattr(C, "_jaxlib_version", lambda: (0, 4, 34))
    assert cap_cpu_isa(env, avx512) == "--xla_cpu_max_isa=AVX2"


def test_cpu_isa_user_choice_wins(tmp_path):
    avx512 = _cpuinfo(tmp_path, "avx2 avx512f")
    env = {"XLA_FLAGS": "--xla_cpu_max_isa=AVX512"}
    assert cap_cpu_isa(env, avx512) is None
    assert env == {"XLA_FLAGS": "--xla_cpu_max_isa=AVX512"}
    env = {"PKMJAX_CPU_MAX_ISA": "native"}
    assert cap_cpu_isa(env, avx512) is None and "XLA_FLAGS" not in env
    env = {"PKMJAX_CPU_MAX_ISA": "SSE4_2"}
    assert cap_cpu_isa(env, _cpuinfo(tmp_path, "avx2")) == "--xla_cpu_max_isa=SSE4_2"
    assert env["XLA_FLAGS"] == "--xla_cpu_max_isa=SSE4_2"


def test_importing_pkmjax_changes_no_environment_variable():
    """`import pkmjax` leaves os.environ alone; the explicit cap_cpu_isa() call (conftest
    makes it, as the command-line tools do) sets the cap on AVX-512 hosts."""
    code = ("import os; before = dict(os.environ); import pkmjax; "
            "assert dict(os.environ) == before, set(os.environ.items()) ^ set(before.items())")
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    subprocess.run([sys.executable, "-c", code], check=True, env=env)
    if "avx512f" in _cpu_flags("/proc/cpuinfo") and "PKMJAX_CPU_MAX_ISA" not in os.environ:
        assert "--xla_cpu_max_isa=" in os.environ.get("XLA_FLAGS", "")


def test_ynn_option_opt_in_where_xla_accepts_it(monkeypatch):
    """The YNNPACK option is off by default; PKMJAX_XLA_YNN=1 adds it on the CPU only if this
    XLA compiles with it; an option XLA does not know is detected, not passed on."""
    assert not C.xla_accepts({"xla_no_such_option_pkmjax": "1"})
    key = next(iter(C.CPU_YNN_OPTIONS))
    monkeypatch.delenv("PKMJAX_XLA_YNN", raising=False)
    assert key not in C.compiler_options()
    monkeypatch.setenv("PKMJAX_XLA_YNN", "1")
    assert (key in C.compiler_options()) == C.xla_accepts(C.CPU_YNN_OPTIONS)
    assert C.compiler_options()["xla_disable_hlo_passes"] == "fusion"


def test_use_cpu_cores_forces_one_device_per_core(monkeypatch):
    """cores // jobs devices through XLA_FLAGS; an existing device count and
    PKMJAX_CPU_DEVICES win; one device adds nothing; bad values raise."""
    from pkmjax.backend import compile as C
    monkeypatch.setattr(C, "cpu_cores", lambda: 4)
    env = {"XLA_FLAGS": "--xla_cpu_max_isa=AVX2"}
    assert C.use_cpu_cores(1, env) == 4
    assert env["XLA_FLAGS"] == (
        "--xla_cpu_max_isa=AVX2 --xla_force_host_platform_device_count=4 "
        "--xla_cpu_collective_call_terminate_timeout_seconds=604800 "
        "--xla_cpu_collective_timeout_seconds=604800")  # shards may arrive minutes apart
    assert C.use_cpu_cores(1, env) is None  # already set
    env = {}
    assert C.use_cpu_cores(2, env) == 2 and "device_count=2" in env["XLA_FLAGS"]
    env = {}
    assert C.use_cpu_cores(4, env) == 1 and env == {}  # one device: nothing to force
    env = {"PKMJAX_CPU_DEVICES": "3"}
    assert C.use_cpu_cores(1, env) == 3 and "device_count=3" in env["XLA_FLAGS"]
    for bad in ("two", "0"):
        with pytest.raises(ValueError, match="PKMJAX_CPU_DEVICES"):
            C.use_cpu_cores(1, {"PKMJAX_CPU_DEVICES": bad})


def test_auto_devices_shard_only_over_several_cpu_devices():
    """devices='auto' (the optimiser's default) is unsharded on this one-device test process;
    None and ints pass through."""
    from pkmjax.backend.sharding import resolve_devices
    expected = jax.local_device_count() if jax.local_device_count() > 1 else None
    assert resolve_devices("auto") == expected
    assert resolve_devices(None) is None and resolve_devices(3) == 3


def test_import_starts_no_backend():
    """`import pkmjax` (and its modules' imports: evosax, optax) computes nothing, so that
    cap_cpu_isa and use_cpu_cores called after it still reach XLA."""
    code = ("import pkmjax, pkmjax.optim.optimise, pkmjax.synthesis.fitness\n"
            "from pkmjax.backend.compile import _backends_initialised, use_cpu_cores\n"
            "assert not _backends_initialised()\n"
            "import os; os.environ['PKMJAX_CPU_DEVICES'] = '2'; use_cpu_cores()\n"
            "import jax; assert len(jax.devices()) == 2, jax.devices()\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300, env={k: v for k, v in os.environ.items() if k != "XLA_FLAGS"})
    assert r.returncode == 0, r.stderr[-2000:]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/maps")
def test_cleared_caches_free_the_programs_memory_mappings():
    """Each executable holds memory mappings until JAX's caches drop it (conftest.py frees
    the programs after every module so that a test worker stays far below
    vm.max_map_count)."""
    jax.block_until_ready(jnp.ones(1))
    before = map_count()
    fs = [jax.jit(lambda x, k=k: jnp.sin(x) * k + jnp.cos(x * k)) for k in range(40)]
    for f in fs:
        jax.block_until_ready(f(jnp.ones(3)))
    grown = map_count()
    assert grown >= before + 40
    jax.clear_caches()  # fs still refers to the jitted functions: their programs go anyway
    gc.collect()
    assert map_count() <= before + (grown - before) // 4
