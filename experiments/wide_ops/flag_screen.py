"""Screen XLA CPU options on a compile-bound micro program: 100 chains of slice, multiply,
add, reduce on arrays of 100 different lengths (every kernel unique, ~400 unique kernels).
One fresh process per option:  python flag_screen.py '{"xla_cpu_optimize_for_size": true}'"""
import json, os, sys, time
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
from experiments.wide_ops.common import setup_jax
jax = setup_jax()
import jax.numpy as jnp
from pkmjax.backend.compile import CPU_COMPILER_OPTIONS

extra = json.loads(sys.argv[1]) if len(sys.argv) > 1 else {}
N, K = 600, 100
x = jnp.linspace(0.1, 1, N)

def f(x):
    acc = 0.0
    for i in range(K):
        acc = acc + jnp.sum(jnp.sin(x[: N - i]) * 1.0001 + 0.5)
    return acc

opts = dict(CPU_COMPILER_OPTIONS, **extra)
low = jax.jit(f, compiler_options=opts).lower(x)
t0 = time.perf_counter()
try:
    c = low.compile()
except Exception as e:
    print(json.dumps(dict(opts=extra, error=str(e)[:200]))); sys.exit()
dt = time.perf_counter() - t0
r = c(x); jax.block_until_ready(r)
t0 = time.perf_counter()
for _ in range(50): r = c(x)
jax.block_until_ready(r)
print(json.dumps(dict(opts=extra, compile_s=round(dt, 2), run_ms=round(1e3 * (time.perf_counter() - t0) / 50, 3),
                      value=float(r), load=os.getloadavg()[0])))
