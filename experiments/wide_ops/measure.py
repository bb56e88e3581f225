"""Measure one variant of the corner-IK stage in this process (run each in a fresh process):

    python -m experiments.wide_ops.measure --variant base --fusion off --out base.npz
    python -m experiments.wide_ops.measure --variant wide --mm bms --fk unroll --chol unroll ...

Prints one JSON line: StableHLO lines, compile s, run s (median), peak RSS; saves the stage
outputs to --out for the q comparison (compare.py)."""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))


def rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("--variant", choices=("base", "wide", "pad"), default="base")
    p.add_argument("--fusion", choices=("off", "on"), default="off")
    p.add_argument("--mm", default="bms")
    p.add_argument("--fk", default="unroll")
    p.add_argument("--chol", default="unroll")
    p.add_argument("--core", default="wide", help="wide: the wide IK; none: no IK (the periphery)")
    p.add_argument("--swarm", default="reach")
    p.add_argument("--particles", type=int, default=100)
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--out", default=None)
    p.add_argument("--xla", default="{}", help="extra XLA compile options (JSON)")
    a = p.parse_args(argv)
    from experiments.wide_ops.common import case, setup_jax
    jax = setup_jax()
    import numpy as np

    from pkmjax.backend.compile import CPU_COMPILER_OPTIONS
    fit, task, lim, st, U, keys, build = case(a.particles, a.swarm)
    if a.variant == "base":
        from pkmjax.synthesis.swarm import swarm_corners
    elif a.variant == "pad":
        from experiments.wide_ops.pad import swarm_corners
    else:
        from experiments.wide_ops import wide
        wide.OPTS.update(mm=a.mm, fk=a.fk, chol=a.chol, core=a.core)
        swarm_corners = wide.swarm_corners

    def corners(U):  # experiments/bench.py time_stages.corners
        robots, ph = build(U)
        return swarm_corners(robots, task, lim, st, keys, ph["r_base"], ph["r_plf"])

    opts = dict(CPU_COMPILER_OPTIONS) if a.fusion == "off" else {}
    opts = dict(opts, **json.loads(a.xla)) or None
    rss0 = rss_mb()
    t0 = time.perf_counter()
    low = jax.jit(corners, compiler_options=opts).lower(U)
    lower_s = time.perf_counter() - t0
    hlo_lines = low.as_text().count("\n")
    t0, cpu0 = time.perf_counter(), time.process_time()
    c = low.compile()
    compile_s = time.perf_counter() - t0
    compile_cpu_s = time.process_time() - cpu0
    rss_compiled = rss_mb()
    res = c(U)
    jax.block_until_ready(res)
    times = []
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        res = c(U)
        jax.block_until_ready(res)
        times.append(time.perf_counter() - t0)
    from experiments.wide_ops.kernels import kernel_counts
    txt = c.as_text()
    opt_lines = txt.count("\n")
    n_kernels, n_unique = kernel_counts(txt)
    out = dict(variant=a.variant if a.variant in ("base", "pad") else (f"wide mm={a.mm} fk={a.fk} chol={a.chol}" if a.core == "wide" else "no IK core (periphery only)"),
               fusion=a.fusion, swarm=a.swarm, xla=a.xla, stablehlo_lines=hlo_lines, optimised_hlo_lines=opt_lines,
               kernels=n_kernels, unique_kernels=n_unique, compile_cpu_s=round(compile_cpu_s, 2),
               lower_s=round(lower_s, 2), compile_s=round(compile_s, 2),
               run_s_median=round(statistics.median(times), 4), run_s_min=round(min(times), 4),
               rss_before_compile_mb=round(rss0), rss_after_compile_mb=round(rss_compiled),
               peak_rss_mb=round(rss_mb()), loadavg=os.getloadavg()[0])
    if a.out:
        np.savez(a.out, q=np.asarray(res.q), rho=np.asarray(jax.numpy.stack(res.rho, -1)),
                 flags=np.asarray(jax.numpy.stack(res.flags, -1)))
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
