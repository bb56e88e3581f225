"""Compile-time micro-benchmarks of single operation kinds on CPU, fusion off: k copies of one
op pattern in a chain, compile time per kernel.  python micro.py"""
import os, sys, time
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
from experiments.wide_ops.common import setup_jax
jax = setup_jax()
import jax.numpy as jnp
from pkmjax.backend.compile import CPU_COMPILER_OPTIONS

from experiments.wide_ops.kernels import kernel_counts
def kernels(c):
    return kernel_counts(c.as_text())

def t(name, f, *args, fusion=False):
    opts = None if fusion else dict(CPU_COMPILER_OPTIONS)
    low = jax.jit(f, compiler_options=opts).lower(*args)
    t0 = time.perf_counter(); c = low.compile(); dt = time.perf_counter() - t0
    k, u = kernels(c)
    r = c(*args); jax.block_until_ready(r)
    t0 = time.perf_counter()
    for _ in range(20): r = c(*args)
    jax.block_until_ready(r); rt = (time.perf_counter() - t0) / 20
    print(f"{name:28s} compile {dt:6.2f} s  kernels {k:5d}  distinct {u:4d}  ms per distinct kernel {1e3*dt/max(u,1):6.2f}  run {1e3*rt:7.3f} ms", flush=True)

N = 7 * 48
K = 200
x = jnp.linspace(0.1, 1, N); X3 = jnp.stack([x, x + 1, x + 2]); M = jnp.stack([X3, X3 * 2, X3 * 3])
def chain_mul(x):
    for i in range(K): x = x * 1.0001 + 0.5
    return x
def chain_mul3(X):
    for i in range(K): X = X * 1.0001 + 0.5
    return X
def chain_reduce(M):
    for i in range(K // 2): M = M + jnp.sum(M, 0)[None] * 1e-3
    return M
def chain_bcast_mm(M):
    for i in range(K // 4): M = jnp.sum(M[:, :, None] * M[None, :, :], 1) * 0.3
    return M
def chain_slice_concat(X):
    for i in range(K // 3): X = jnp.concatenate([X[1:], X[:1]], 0) * 1.0001
    return X
def chain_stack(X):
    for i in range(K // 2): X = jnp.stack([X[0] * 1.0001, X[1], X[2]])
    return X
t("elementwise (N,)", chain_mul, x)
t("elementwise (3,N)", chain_mul3, X3)
t("reduce over axis0 (3,3,N) + add", chain_reduce, M)
t("bms 3x3 product", chain_bcast_mm, M)
t("slice+concat (3,N)", chain_slice_concat, X3)
t("slice+stack (3,N)", chain_stack, X3)

def chain_unique(x):  # every multiply/add on its own length: no two kernels alike
    acc = 0.0
    for i in range(K // 2):
        acc = acc + jnp.sum(x[: N - i] * 1.0001 + 0.5)
    return acc
def chain_same(x):  # the same, every kernel on the full length
    acc = 0.0
    for i in range(K // 2):
        acc = acc + jnp.sum(x * (1.0001 + i) + 0.5)
    return acc
t("unique-shape kernels", chain_unique, x)
t("same-shape kernels", chain_same, x)
