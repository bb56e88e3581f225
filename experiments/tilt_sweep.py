"""The paper's study (Sec. 4.4): the four robots over a sweep of nominal tilt angles.

    python -m experiments.tilt_sweep                 # the published study (4 x 8 x 10 runs)
    python -m experiments.tilt_sweep --quick         # a few minutes, every output file
    python -m experiments.tilt_sweep --robots III --angles 0 30 --repetitions 1
    python -m experiments.tilt_sweep --quick --refine 20      # + gradient refinement
    python -m experiments.tilt_sweep --shard 0/4 ...          # part 0 of 4 (e.g. a Slurm array)
    python -m experiments.tilt_sweep --merge ...              # combine the parts (same options)
    python -m experiments.tilt_sweep --jobs 2                 # two runs at a time (2 cores)
    python -m experiments.tilt_sweep --jobs auto              # one run per core (make run)
    python -m experiments.tilt_sweep --seed-from OLD_STUDY ...  # start from earlier best designs

Writes into ``--out``: ``study.json`` (the settings), ``results.csv`` (one row per run),
``runs/<robot>_<tilt>_<rep>.json`` (best design, diagnostics, first/last generation
fitness) and the figures ``fig9_energy_vs_tilt.png``, ``fig10_condition_vs_tilt.png``,
``fig8_stress_vs_condition.png``, ``fig6_fitness_histogram.png``, ``fig5_best_designs.png``.
Every finished run is written atomically before the next starts, so an interrupted sweep
continues where it stopped when started again with the same output directory.

``--shard I/N`` runs every N-th run of the study starting at run I (runs are ordered robot,
angle, repetition) into ``--out/shard_I_of_N``; ``--merge`` with the same study options
checks that the N parts hold every run exactly once and writes the combined ``results.csv``,
``runs/`` and figures into ``--out``.

``--jobs N`` runs N whole runs at a time in worker processes (:mod:`pkmjax.io.workers`),
cores / N CPU devices each; this process still writes every file, in the same form and
order, and a run's numbers are those of ``--jobs 1``.  ``--jobs auto`` takes one worker per
core (at most one per run, as many as the available memory holds): on 2 cores the quick
study ran 1.85x faster than with ``--jobs 1`` from a cold compilation cache, a study of 8
paper runs 1.53x.

``--seed-from DIR ...`` starts every run's swarm from the valid best designs of the same
robot in earlier studies (at most ``--seed-share`` of the particles, the best first; the rest
drawn uniformly as without), ``--seed-other-tilts`` from those found at other tilts only.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from pkmjax.io.study import atomic_write, check_study, read_results, write_results
from pkmjax.optim.config import OptimiserConfig
from pkmjax.paper.sweep import (
    FIELDS,
    ROBOT_KEYS,
    BackgroundCompiler,
    all_runs,
    design_space,
    merge_studies,
    one_run,
    refine_run,
    run_key,
)
from pkmjax.task.tasks import make_task

DEFAULT_ANGLES = (0, 10, 20, 30, 45, 60, 75, 90)
# The quick study (make run): every robot at tilt 0 with nearly the paper's swarm budget on a
# coarser trajectory, which finds a valid design for each of the four robots in about five
# and a half minutes from a cold compilation cache on 2 cores with --jobs auto (robot IV, the
# hardest, needs about 20 generations; tests/test_sweep.py checks that every robot's run is
# valid).
QUICK = dict(robots=list(ROBOT_KEYS), angles=[0.0], repetitions=1, particles=100,
             generations=25, ts=0.04)


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.tilt_sweep", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robots", nargs="+", default=None,
                   help="paper robots (I II III IV, labels like 6-RRRS or reference names)")
    p.add_argument("--angles", nargs="+", type=float, default=None,
                   help="nominal tilt angles in degrees, each in [0, 90]")
    p.add_argument("--repetitions", type=int, default=None)
    p.add_argument("--optimiser", default="pso",
                   help="pso (MATLAB particleswarm, the paper's), gbest_pso (evosax) or cmaes")
    p.add_argument("--particles", type=int, default=None, help="swarm / population size")
    p.add_argument("--swarms", type=int, default=1,
                   help="independent swarms per run, evaluated together (best of all)")
    p.add_argument("--generations", type=int, default=None)
    p.add_argument("--ts", type=float, default=None, help="trajectory sample time in s")
    p.add_argument("--collision", action="store_true",
                   help="add the collision stages (self-collision of capsules along the links, "
                        "pkmjax.collision.capsules) to the published ladder")
    p.add_argument("--sections", choices=("fixed", "nested", "joint"), default="fixed",
                   help="link tubes: fixed (the scenario's tube, as published), nested (every "
                        "design reaching the stress stage gets its best tubes, "
                        "pkmjax.sections.tubes) or joint (the tubes are design variables)")
    p.add_argument("--section-classes", choices=("single", "per-joint"), default="single",
                   help="nested or joint sections: one tube for all links, or one per joint")
    p.add_argument("--section-objective", choices=("energy", "mass"), default="energy",
                   help="what the nested cross-section design minimises")
    p.add_argument("--scenario", default="paper", help="paper (default) or paper-text")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--seed-from", nargs="+", default=None, metavar="DIR",
                   help="start each run's swarm from the valid best designs of the same robot "
                        "in these tilt-sweep studies (at most --seed-share of the particles, "
                        "the lowest fitness first; the rest drawn uniformly as without)")
    p.add_argument("--seed-share", type=float, default=0.5,
                   help="with --seed-from: the largest share of the swarm the designs take")
    p.add_argument("--seed-other-tilts", action="store_true",
                   help="with --seed-from: only designs found at other nominal tilts than the "
                        "run's own")
    p.add_argument("--out", default=None, help="output directory (default results/tilt_sweep[_quick])")
    p.add_argument("--quick", action="store_true",
                   help="small study for a smoke run: " + ", ".join(f"{k}={v}" for k, v in QUICK.items()))
    p.add_argument("--refine", type=int, default=0, metavar="STEPS",
                   help="refine each run's best design with STEPS gradient steps (pkmjax.synthesis.refine)")
    p.add_argument("--shard", default=None, metavar="I/N",
                   help="run only part I of N (0 <= I < N) into OUT/shard_I_of_N")
    p.add_argument("--merge-from", nargs="+", default=None, metavar="DIR",
                   help="combine sub-studies (tilt-sweep output directories with the same "
                        "settings for other robots, angles or repetitions) into OUT")
    p.add_argument("--merge", action="store_true",
                   help="combine the parts OUT/shard_*_of_N of this study into OUT")
    p.add_argument("--jobs", default="1", metavar="N",
                   help="run N optimisation runs at a time, each in its own worker process "
                        "(default 1: runs one after the other in this process); 'auto': one "
                        "per core, at most one per run and as many as the memory holds")
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--cache-dir", default=os.environ.get("PKMJAX_CACHE", "~/.cache/pkmjax/jax"),
                   help="JAX persistent compilation cache ('' to disable)")
    a = p.parse_args(argv)
    base = QUICK if a.quick else dict(robots=list(ROBOT_KEYS), angles=list(DEFAULT_ANGLES),
                                      repetitions=10, particles=100, generations=30, ts=0.01)
    for k, v in base.items():
        if getattr(a, k) is None:
            setattr(a, k, v)
    if a.out is None:
        a.out = "results/tilt_sweep_quick" if a.quick else "results/tilt_sweep"
    return a


def validate(a):
    from pkmjax import paper
    from pkmjax.task.scenario import get_scenario
    a.robots = [paper.robot_spec(r).key for r in a.robots]  # raises with close matches
    get_scenario(a.scenario)
    for ang in a.angles:
        if not 0.0 <= ang <= 90.0:
            raise ValueError(f"tilt angle {ang} is out of range: nominal tilt angles must lie in [0, 90] degrees")
    if a.repetitions < 1:
        raise ValueError(f"--repetitions must be >= 1, got {a.repetitions}")
    if a.ts <= 0:
        raise ValueError(f"--ts must be positive, got {a.ts}")
    if a.refine < 0:
        raise ValueError(f"--refine must be >= 0 steps, got {a.refine}")
    from pkmjax.io.workers import auto_jobs, parse_jobs
    a.jobs = parse_jobs(a.jobs)
    if a.jobs == "auto":
        a.jobs = auto_jobs(len(a.robots) * len(a.angles) * a.repetitions)
    if not 0.0 < a.seed_share <= 1.0:
        raise ValueError(f"--seed-share must lie in (0, 1], got {a.seed_share}")
    for d in a.seed_from or ():
        if not (Path(d) / "runs").is_dir():
            raise ValueError(f"--seed-from {d}: not a tilt-sweep study (no runs/ directory)")
    if a.refine and a.collision:
        raise ValueError("--refine does not include the collision stages yet: leave out "
                         "--refine or --collision")
    if a.refine and a.sections != "fixed":
        raise ValueError("--refine does not include the nested cross-section design yet: "
                         "leave out --refine or --sections nested")
    a.shard_index = None
    if a.shard is not None:
        a.shard_index, a.shard_count = parse_shard(a.shard)
        if a.merge or a.merge_from:
            raise ValueError("--shard and --merge exclude each other: run the parts with "
                             "--shard I/N, then merge them once with --merge")
    # raises for unknown optimisers and too small swarms, with the method's minimum
    OptimiserConfig(method=a.optimiser, population_size=a.particles,
                    generations=a.generations, seed=0, swarms=a.swarms)


def parse_shard(text: str):
    """'I/N' -> (I, N) with 0 <= I < N."""
    try:
        i, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise ValueError(f"--shard must look like I/N, e.g. 0/4, got {text!r}") from None
    if n < 1 or not 0 <= i < n:
        raise ValueError(f"--shard {text}: need N >= 1 and 0 <= I < N")
    return i, n


def study_settings(a) -> dict:
    s = dict(robots=a.robots, angles=[float(x) for x in a.angles], repetitions=a.repetitions,
             optimiser=a.optimiser, particles=a.particles, generations=a.generations,
             ts=a.ts, scenario=a.scenario, seed=a.seed)
    # only when used, so that studies written before these options existed still match
    if a.refine:
        s["refine"] = a.refine
    if a.swarms != 1:
        s["swarms"] = a.swarms
    if a.collision:
        s["collision"] = True
    if a.seed_from:
        s["seed_from"] = dict(studies=[str(d) for d in a.seed_from], share=a.seed_share,
                              other_tilts=a.seed_other_tilts)
    if a.sections != "fixed":
        s["sections"] = dict(mode=a.sections, classes=a.section_classes,
                             objective=a.section_objective)
    return s



def main(argv=None):
    a = parse_args(argv)
    validate(a)
    from pkmjax.backend.compile import init_jax
    # one CPU device per core (the generation is sharded over them), cores / jobs per process
    init_jax(a.cache_dir, jobs=a.jobs)
    from pkmjax.synthesis import fitness as F

    settings = study_settings(a)
    study_out = Path(a.out)
    if a.merge or a.merge_from:
        merge_studies(study_out, settings, a.merge_from)
        if not a.no_figures:
            from pkmjax.viz import tilt_figures as figures
            paths = figures.make_all(study_out, settings)
            print("figures:", ", ".join(str(p) for p in paths), flush=True)
        return 0
    runs = all_runs(settings)
    out = study_out
    meta = settings
    if a.shard_index is not None:
        runs = runs[a.shard_index::a.shard_count]
        out = study_out / f"shard_{a.shard_index}_of_{a.shard_count}"
        meta = dict(settings, shard=[a.shard_index, a.shard_count])
    (out / "runs").mkdir(parents=True, exist_ok=True)
    check_study(out, meta)
    results_path = out / "results.csv"
    rows = read_results(results_path)
    done = {run_key(r["robot"], r["nominal_tilt_deg"], r["repetition"]) for r in rows}
    todo = [r for r in runs if run_key(*r) not in done]
    total = len(runs)
    print(f"tilt sweep: {total} runs ({total - len(todo)} already done) -> {out}", flush=True)
    t_start = time.perf_counter()
    n_new = 0
    best = {}
    order = [rob for rob in settings["robots"] if any(r[0] == rob for r in todo)]
    fitnesses = {rob: F.make_fitness(design_space(rob, settings), None, settings["scenario"])
                 for rob in order}
    tasks = {}
    for (rob, angle, _) in todo:
        if angle not in tasks:
            tasks[angle] = make_task(angle, settings["scenario"], ts=settings["ts"])
    position = {run_key(*r): i for i, r in enumerate(runs)}

    def store(robot, angle, rep, row, record):
        nonlocal n_new
        key = run_key(robot, angle, rep)
        atomic_write(out / "runs" / f"{key}.json", json.dumps(record))
        rows.append({k: str(v) for k, v in row.items()})
        # the study's order (robot, angle, repetition), whichever process finished first
        rows.sort(key=lambda r: position.get(
            run_key(r["robot"], r["nominal_tilt_deg"], r["repetition"]), len(position)))
        write_results(results_path, rows, FIELDS)
        n_new += 1
        el = time.perf_counter() - t_start
        left = len(todo) - n_new
        eta = el / n_new * left
        b = best.get(robot)
        if row["valid"] and (b is None or row["energy_J"] < b):
            best[robot] = row["energy_J"]
        print(f"[{total - left}/{total}] robot {robot} tilt {angle:g} rep {rep}: "
              f"fitness {row['best_fitness']:.4g} ({'valid' if row['valid'] else 'stage ' + str(row['stage'])}), "
              f"E {row['energy_J']:.4g} J, {row['wall_s']:.1f} s | best valid E so far "
              f"{best.get(robot, float('nan')):.4g} J | elapsed {el:.0f} s, left ~{eta:.0f} s",
              flush=True)

    if a.jobs > 1 and todo:
        from pkmjax.paper.sweep import run_in_workers
        print(f"running {min(a.jobs, len(todo))} runs at a time in worker processes", flush=True)
        run_in_workers(todo, a.jobs, settings, a.cache_dir, a.refine, store)
        todo_serial = []
    else:
        todo_serial = todo
    background = BackgroundCompiler(fitnesses, tasks, todo_serial, settings, bool(a.cache_dir))
    try:
        for robot in order if todo_serial else []:
            mine = [r for r in todo if r[0] == robot]
            background.wait(robot)
            fitness = fitnesses[robot]
            refiner = None
            if a.refine:
                from pkmjax import paper
                from pkmjax.synthesis.refine import make_refiner
                refiner = make_refiner(paper.design_space(robot, settings["scenario"]),
                                       settings["scenario"])
            for (_, angle, rep) in mine:
                row, record = one_run(fitness, tasks[angle], robot, angle, rep, settings)
                if refiner is not None:
                    row, record = refine_run(refiner, tasks[angle], row, record, a.refine)
                store(robot, angle, rep, row, record)
    finally:
        background.close()
    if not a.no_figures and a.shard_index is None:
        from pkmjax.viz import tilt_figures as figures
        paths = figures.make_all(out, settings)
        print("figures:", ", ".join(str(p) for p in paths), flush=True)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
