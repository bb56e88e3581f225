"""Synthesise any parallel robot described in a small TOML or JSON file
(:mod:`pkmjax.io.synthesis_file` reads it).

    python -m experiments.synthesise examples/6-RUS.toml
    python -m experiments.synthesise examples/6-UPS.toml --repetitions 3 --out results/ups
    python -m experiments.synthesise examples/6-RUS.toml --particles 30 --generations 10
    python -m experiments.synthesise examples/6-UPS.toml --repetitions 4 --jobs 2

The file (see ``examples/``) has the tables ``[robot]`` (leg chain from the catalogue or
``[robot.chain]`` with an MDH table, couplings, free entries and bounds, mass model),
``[task]`` (tilt angle or corner poses, sample time), ``[objectives]`` (name = weight),
``[limits]`` (name = largest physical value), ``[optimiser]`` and ``[collision]`` (the
fields of :class:`pkmjax.collision.capsules.CollisionModel`, e.g. ``clearance``,
``installation_box``, ``obstacle_capsules``; ``enabled = false`` turns the collision
stages off; without the table: self-collision checks with the tubes' radius).  Every
malformed entry
stops with an error naming the file, the key and what is allowed.

Writes into ``--out`` (default ``results/synthesise/<file stem>``): ``study.json`` (the
settings), ``results.csv`` (one row per repetition: fitness, validity, stage, every
objective's physical value in a column named with its unit, e.g. ``energy_J``),
``runs/rep_<k>.json`` (best design: normalised and physical parameters with their units,
diagnostics, history) and ``convergence.png``.  The defaults the file relies on are printed
once at the start.  Finished repetitions are kept:
started again with the same file and ``--out`` it continues where it stopped.  ``--jobs N``
runs N repetitions at a time in worker processes (:mod:`pkmjax.io.workers`); the
files and every repetition's numbers are those of ``--jobs 1``.
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from pkmjax.backend.compile import init_jax
from pkmjax.io.cli import run_command
from pkmjax.io.study import atomic_write, check_study, read_results, write_results
from pkmjax.io.synthesis_file import (
    _worker_init,
    _worker_run,
    build_problem,
    load_config,
    one_repetition,
    optimiser_settings,
    result_fields,
    with_free_rotation,
)
from pkmjax.io.workers import auto_jobs, parse_jobs, run_pool
from pkmjax.synthesis.objectives import OBJECTIVES, objective_column
from pkmjax.viz.synthesis import convergence_figure

# results.csv columns of studies written before the objective columns carried their units
LEGACY_COLUMNS = {n: objective_column(n) for n in OBJECTIVES}


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.synthesise", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("config", help="TOML or JSON file (see examples/)")
    p.add_argument("--out", default=None)
    p.add_argument("--optimiser", default=None, help="pso, gbest_pso or cmaes")
    p.add_argument("--particles", type=int, default=None)
    p.add_argument("--generations", type=int, default=None)
    p.add_argument("--repetitions", type=int, default=None)
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--ts", type=float, default=None, help="trajectory sample time in s")
    p.add_argument("--free-rotation", default=None, metavar="MODE",
                   help="the [task] free_rotation mode: 'fixed' or a criterion (condition, "
                        "joint_range), the file's gains kept")
    p.add_argument("--jobs", default="1", metavar="N",
                   help="repetitions run side by side in N worker processes, each on cores / N "
                        "CPU devices; 'auto': one per core, as memory allows (default 1)")
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--cache-dir", default=os.environ.get("PKMJAX_CACHE", "~/.cache/pkmjax/jax"),
                   help="JAX persistent compilation cache ('' to disable)")
    return p.parse_args(argv)



def main(argv=None):
    a = parse_args(argv)
    path = Path(a.config)
    cfg = with_free_rotation(load_config(path), a.free_rotation)
    jobs = parse_jobs(a.jobs)
    opt = optimiser_settings(path, cfg, dict(method=a.optimiser, particles=a.particles,
                                             generations=a.generations, seed=a.seed,
                                             repetitions=a.repetitions))
    out = Path(a.out or f"results/synthesise/{path.stem}")
    rows = [{LEGACY_COLUMNS.get(k, k): v for k, v in r.items()}
            for r in read_results(out / "results.csv")]
    done = {int(r["repetition"]) for r in rows}
    todo = [rep for rep in range(opt["repetitions"]) if rep not in done]
    if jobs == "auto":
        jobs = auto_jobs(len(todo))
    # one CPU device per core (the generation is sharded over them), cores / jobs per process
    init_jax(a.cache_dir, jobs=jobs)

    problem, settings = build_problem(path, cfg, a.ts)
    defaults = settings.pop("defaults")
    settings["optimiser"] = opt
    (out / "runs").mkdir(parents=True, exist_ok=True)
    check_study(out, settings)
    fields = result_fields()
    if defaults:
        print(f"{path} leaves to their defaults:\n  " + "\n  ".join(defaults), flush=True)
    print(problem.space.describe(), flush=True)
    lims = {n: float(v) for n, v in zip(OBJECTIVES, problem.limits.objective_limits)
            if n in problem.limit_names}
    print(f"objectives {problem.objective_names}, limits {lims}"
          f"; {problem.task.n_samples} samples; {opt['repetitions']} repetition(s), "
          f"{len(done)} done -> {out}", flush=True)
    if "free_rotation" in settings:
        print(f"free tool rotation, per design in the null space: {settings['free_rotation']}",
              flush=True)

    def store(rep, row, record):
        atomic_write(out / "runs" / f"rep_{rep}.json", json.dumps(record))
        rows.append({k: str(v) for k, v in row.items()})
        rows.sort(key=lambda r: int(r["repetition"]))
        write_results(out / "results.csv", rows, fields)
        print(f"[{len(rows)}/{opt['repetitions']}] repetition {rep}: fitness "
              f"{row['best_fitness']:.4g} ({'valid' if row['valid'] else row['stage_name']}), "
              + ", ".join(f"{n} {row[objective_column(n)]:.4g} {OBJECTIVES[n].unit}"
                          for n in problem.objective_names + problem.limit_names)
              + f", {row['wall_s']:.1f} s", flush=True)

    if jobs > 1 and len(todo) > 1:
        print(f"running {min(jobs, len(todo))} repetitions at a time in worker processes",
              flush=True)
        run_pool([(rep,) for rep in todo], jobs, _worker_init,
                 (str(path), a.ts, opt, a.free_rotation),
                 _worker_run, lambda item, result: store(item[0], *result), a.cache_dir)
    else:
        for rep in todo:
            store(rep, *one_repetition(problem, opt, rep))
    if not a.no_figures:
        print("figure:", convergence_figure(out), flush=True)
    return 0


if __name__ == "__main__":
    run_command(main)
