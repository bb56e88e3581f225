"""Distinct static slices vs one dynamic-slice kernel: 60 components of a (60, N) array taken
out and combined (as soa.from_last does for every SoA input).  Fresh process per mode:
python slice_micro.py static|dynamic"""
import json, os, sys, time
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
from experiments.wide_ops.common import setup_jax
jax = setup_jax()
import jax.numpy as jnp
from pkmjax.backend.compile import CPU_COMPILER_OPTIONS
from experiments.wide_ops.kernels import kernel_counts

mode = sys.argv[1]
C, N = 60, 4200
X = jnp.linspace(0.1, 1, C * N).reshape(C, N)

def f(X):
    if mode == "static":
        comps = [X[i] for i in range(C)]
    else:  # indices the compiler cannot see: one dynamic-slice kernel for every component
        idx = jax.lax.optimization_barrier(jnp.arange(C))
        comps = [jax.lax.dynamic_index_in_dim(X, idx[i], 0, keepdims=False) for i in range(C)]
    acc = comps[0]
    for c in comps[1:]:
        acc = acc * 0.999 + c
    return acc

low = jax.jit(f, compiler_options=dict(CPU_COMPILER_OPTIONS)).lower(X)
t0, c0 = time.perf_counter(), time.process_time()
c = low.compile()
dt, dc = time.perf_counter() - t0, time.process_time() - c0
k, u = kernel_counts(c.as_text())
r = c(X); jax.block_until_ready(r)
t0 = time.perf_counter()
for _ in range(50): r = c(X)
jax.block_until_ready(r)
print(json.dumps(dict(mode=mode, compile_s=round(dt, 2), compile_cpu_s=round(dc, 2), kernels=k, unique=u,
                      run_ms=round(1e3 * (time.perf_counter() - t0) / 50, 3), check=float(r.sum()),
                      load=os.getloadavg()[0])))
