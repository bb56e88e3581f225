"""What structure as data costs and what a structural sweep runs at (BENCHMARKS.md,
"Structural sweeps").

    python -m experiments.structures_bench --out studies/bench/structures

Rows (JSON, one device, float64, the 3T0R pick-and-place task of
``examples/structures/3T0R_pick_and_place.toml`` at ``--ts``):

- ``own`` and ``family``: the Delta (``3T0R_3_R-Rpa-Ro-Rpa-Ro_G2_P5_A1``) optimised by its
  own program (``Problem.run``) and as the only swarm of the 3T0R five-joint family
  (:func:`pkmjax.structures.sweep.synthesise_structures`), the same particles and
  generations: compile time (first generation) and the median generation after it;
- ``sweep``: ``--structures`` structures of the family in batches of ``--batch`` swarms:
  structures screened per minute (``--screen`` generations) and synthesised per hour
  (``--generations``), after the first batch (compilation);
- ``compilations``: backend compilations over 1 s during the sweep (the goal: one per
  class and leg length).
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from pkmjax.io.cli import run_command

DELTA = "3T0R_3_R-Rpa-Ro-Rpa-Ro_G2_P5_A1"
TASK = Path(__file__).resolve().parents[1] / "examples" / "structures" / "3T0R_pick_and_place.toml"


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.structures_bench",
                                description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="results/structures_bench")
    p.add_argument("--ts", type=float, default=0.02)
    p.add_argument("--particles", type=int, default=16)
    p.add_argument("--generations", type=int, default=10)
    p.add_argument("--screen", type=int, default=2)
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--structures", type=int, default=32)
    p.add_argument("--cache-dir", default="", help="JAX persistent cache (default: none, so "
                   "compile times are compile times)")
    return p.parse_args(argv)


def main(argv=None):
    a = parse_args(argv)
    from pkmjax.backend.compile import init_jax
    init_jax(a.cache_dir or None)
    import jax
    import numpy as np

    from pkmjax.io import structure_study as SS
    from pkmjax.io.synthesis_file import load_config
    from pkmjax.optim.config import OptimiserConfig
    from pkmjax.structures.robots import robot_name
    from pkmjax.structures.space import design_space
    from pkmjax.structures.sweep import synthesise_structures
    from pkmjax.synthesis.problem import Problem

    compiles = []
    jax.monitoring.register_event_duration_secs_listener(
        lambda event, secs, **kw: compiles.append(secs)
        if event == "/jax/core/compile/backend_compile_duration" else None)
    problems, _ = SS.family_problems(TASK, load_config(TASK), "3T0R", (5,), ts_override=a.ts)
    family_problem = problems[5]
    cfg = OptimiserConfig(population_size=a.particles, generations=a.generations, seed=0,
                          devices=None)
    rows = {}

    # the Delta by its own program: the family's shared settings, its own space
    t = family_problem.space.template
    own_space = design_space(DELTA, collision=None, p_scale=t.p_scale, r_base=t.r_base,
                             r_plf=t.r_plf, reference_length=t.reference_length,
                             world_pos=t.world_pos)
    own = Problem(own_space, family_problem.task)
    res = own.run(cfg)
    w = np.asarray(res.wall_times)
    rows["own"] = dict(compile_s=round(float(w[0]), 2),
                       generation_s=round(float(np.median(w[2:])), 4),
                       best_fitness=float(res.best_fitness))
    print("own", rows["own"], flush=True)

    times = []
    t0 = time.perf_counter()

    def on_batch(done, total, results, seconds):
        times.append(seconds)
    synthesise_structures(family_problem, [DELTA], cfg, batch=1, callback=on_batch)
    first = time.perf_counter() - t0
    synthesise_structures(family_problem, [DELTA], cfg, batch=1, callback=on_batch)
    rows["family"] = dict(compile_and_run_s=round(first, 2),
                          run_s=round(times[-1], 3),
                          generation_s=round(times[-1] / (a.generations + 1), 4))
    print("family", rows["family"], flush=True)

    structures = SS.sample_structures(SS.class_structures("3T0R", (5,)), a.structures, seed=0)
    names = [robot_name(s) for s in structures][:a.structures]
    n_before = len(compiles)
    big_before = sum(c > 1.0 for c in compiles)
    sweep = {}
    for phase, G in (("screen", a.screen), ("synthesis", a.generations)):
        c = OptimiserConfig(population_size=a.particles, generations=G, seed=0, devices=None)
        batch_times = []
        synthesise_structures(family_problem, names, c, batch=a.batch,
                              callback=lambda d, n, r, s: batch_times.append(s))
        steady = batch_times[1:] or batch_times
        per_structure = float(np.mean(steady)) / a.batch
        sweep[phase] = dict(batches=len(batch_times), first_batch_s=round(batch_times[0], 2),
                            per_structure_s=round(per_structure, 3),
                            per_minute=round(60 / per_structure, 1),
                            per_hour=round(3600 / per_structure, 1))
        print(phase, sweep[phase], flush=True)
    rows["sweep"] = dict(structures=len(names), batch=a.batch, particles=a.particles,
                         **sweep)
    rows["compilations"] = dict(during_sweep=len(compiles) - n_before,
                                over_1s=sum(c > 1.0 for c in compiles) - big_before,
                                largest_s=round(max(compiles[n_before:] or [0.0]), 1))
    print("compilations", rows["compilations"], flush=True)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows["settings"] = dict(vars(a), host_cores=os.cpu_count(), jax=jax.__version__,
                            date=time.strftime("%Y-%m-%d"))
    (out / "structures_bench.json").write_text(json.dumps(rows, indent=1))
    print("->", out / "structures_bench.json", flush=True)
    return 0


if __name__ == "__main__":
    run_command(main)
