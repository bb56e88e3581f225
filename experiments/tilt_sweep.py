"""The paper's study (Sec. 4.4): the four robots over a sweep of nominal tilt angles.

    python -m experiments.tilt_sweep                 # the published study (4 x 8 x 10 runs)
    python -m experiments.tilt_sweep --quick         # a few minutes, every output file
    python -m experiments.tilt_sweep --robots III --angles 0 30 --repetitions 1

Writes into ``--out``: ``study.json`` (the settings), ``results.csv`` (one row per run),
``runs/<robot>_<tilt>_<rep>.json`` (best design, diagnostics, first/last generation
fitness) and the figures ``fig9_energy_vs_tilt.png``, ``fig10_condition_vs_tilt.png``,
``fig8_stress_vs_condition.png``, ``fig6_fitness_histogram.png``, ``fig5_best_designs.png``.
Every finished run is written atomically before the next starts, so an interrupted sweep
continues where it stopped when started again with the same output directory.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

DEFAULT_ANGLES = (0, 10, 20, 30, 45, 60, 75, 90)
ROBOT_KEYS = ("I", "II", "III", "IV")
FIELDS = ["robot", "label", "nominal_tilt_deg", "max_tilt_deg", "repetition", "seed", "optimiser",
          "best_fitness", "valid", "stage", "energy_J", "energy_drives_J", "max_cond",
          "stress_ratio", "mass_kg", "valid_share", "evaluations", "wall_s"]
QUICK = dict(robots=list(ROBOT_KEYS), angles=[0.0, 30.0], repetitions=1, particles=16,
             generations=4, ts=0.04)


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.tilt_sweep", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robots", nargs="+", default=None,
                   help="paper robots (I II III IV, labels like 6-RRRS or reference names)")
    p.add_argument("--angles", nargs="+", type=float, default=None,
                   help="nominal tilt angles in degrees, each in [0, 90]")
    p.add_argument("--repetitions", type=int, default=None)
    p.add_argument("--optimiser", default="pso", help="pso or cmaes")
    p.add_argument("--particles", type=int, default=None, help="swarm / population size")
    p.add_argument("--generations", type=int, default=None)
    p.add_argument("--ts", type=float, default=None, help="trajectory sample time in s")
    p.add_argument("--scenario", default="paper", help="paper (default) or paper-text")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="output directory (default results/tilt_sweep[_quick])")
    p.add_argument("--quick", action="store_true",
                   help="small study for a smoke run: " + ", ".join(f"{k}={v}" for k, v in QUICK.items()))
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
    from pkmjax import paper, optimise
    from pkmjax.scenario import get_scenario
    a.robots = [paper.robot_spec(r).key for r in a.robots]  # raises with close matches
    get_scenario(a.scenario)
    for ang in a.angles:
        if not 0.0 <= ang <= 90.0:
            raise ValueError(f"tilt angle {ang} is out of range: nominal tilt angles must lie in [0, 90] degrees")
    if a.repetitions < 1:
        raise ValueError(f"--repetitions must be >= 1, got {a.repetitions}")
    if a.ts <= 0:
        raise ValueError(f"--ts must be positive, got {a.ts}")
    # raises for unknown optimisers and too small swarms, with the method's minimum
    optimise.OptimiserConfig(method=a.optimiser, population_size=a.particles,
                             generations=a.generations, seed=0)


def study_settings(a) -> dict:
    return dict(robots=a.robots, angles=[float(x) for x in a.angles], repetitions=a.repetitions,
                optimiser=a.optimiser, particles=a.particles, generations=a.generations,
                ts=a.ts, scenario=a.scenario, seed=a.seed)


def atomic_write(path: Path, text: str):
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def check_study(out: Path, settings: dict):
    meta = out / "study.json"
    if meta.exists():
        old = json.loads(meta.read_text())
        if old != settings:
            diff = {k: (old.get(k), settings.get(k)) for k in set(old) | set(settings)
                    if old.get(k) != settings.get(k)}
            raise ValueError(
                f"output directory {out} holds results of a different study (differs in "
                + ", ".join(f"{k}: {o!r} there vs {n!r} now" for k, (o, n) in sorted(diff.items()))
                + "); choose another --out or delete it")
    else:
        atomic_write(meta, json.dumps(settings, indent=1))


def read_results(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path) as f:
        return list(csv.DictReader(f))


def write_results(path: Path, rows: list[dict]):
    import io
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=FIELDS)
    w.writeheader()
    for r in rows:
        w.writerow({k: r[k] for k in FIELDS})
    atomic_write(path, buf.getvalue())


def run_key(robot, angle, rep):
    return f"{robot}_{float(angle):g}_{int(rep)}"


def run_seed(base, robot, angle, rep):
    return (base * 1_000_003 + ROBOT_KEYS.index(robot) * 10_007 + int(round(angle * 10)) * 101
            + rep) % (2**31)


def all_runs(settings):
    return [(r, float(a), k) for r in settings["robots"] for a in settings["angles"]
            for k in range(settings["repetitions"])]


def one_run(fitness, task, robot, angle, rep, settings, log=print):
    """Optimise one (robot, tilt, repetition); returns (csv row, run record)."""
    import jax
    from pkmjax import optimise, paper
    from pkmjax.fitness import VALID_BELOW
    from pkmjax.trajectory import max_tilt_deg
    seed = run_seed(settings["seed"], robot, angle, rep)
    cfg = optimise.OptimiserConfig(method=settings["optimiser"], population_size=settings["particles"],
                                   generations=settings["generations"], seed=seed)
    t0 = time.perf_counter()
    every = max(1, settings["generations"] // 5)
    res = optimise.run(fitness, fitness.n_dims, cfg, fitness_args=(task,),
                       callback=optimise.progress_printer(settings["generations"], every=every))
    wall = time.perf_counter() - t0
    d = jax.tree.map(np.asarray, res.best_aux)
    fit_all = np.asarray(res.fitness)
    spec = fitness.spec
    phys = {k: float(v) for k, v in paper.physical_parameters(spec, res.best_x, settings["scenario"]).items()}
    row = dict(robot=robot, label=spec.label, nominal_tilt_deg=float(angle),
               max_tilt_deg=round(float(max_tilt_deg(np.asarray(task.x))), 3),
               repetition=rep, seed=seed, optimiser=settings["optimiser"],
               best_fitness=float(res.best_fitness), valid=bool(res.best_fitness < VALID_BELOW),
               stage=int(d.stage), energy_J=float(d.energy), energy_drives_J=float(d.energy_drives),
               max_cond=float(d.max_cond), stress_ratio=float(d.stress_ratio), mass_kg=float(d.mass),
               valid_share=float(np.mean(fit_all < VALID_BELOW)), evaluations=int(res.n_evaluations),
               wall_s=round(wall, 3))
    record = dict(row=row, variables=list(spec.variables), u=np.asarray(res.best_x).tolist(),
                  physical=phys, q_start=np.asarray(d.q_start).tolist(),
                  history_best=np.asarray(res.history_best).tolist(),
                  fitness_first=fit_all[0].tolist(), fitness_last=fit_all[-1].tolist(),
                  stages_last=np.asarray(res.aux.stage[-1]).tolist())
    return row, record


def main(argv=None):
    a = parse_args(argv)
    validate(a)
    import jax
    jax.config.update("jax_enable_x64", True)
    if a.cache_dir:
        jax.config.update("jax_compilation_cache_dir", os.path.expanduser(a.cache_dir))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 2.0)
    from pkmjax import fitness as F

    out = Path(a.out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    settings = study_settings(a)
    check_study(out, settings)
    results_path = out / "results.csv"
    rows = read_results(results_path)
    done = {run_key(r["robot"], r["nominal_tilt_deg"], r["repetition"]) for r in rows}
    todo = [r for r in all_runs(settings) if run_key(*r) not in done]
    total = len(all_runs(settings))
    print(f"tilt sweep: {total} runs ({total - len(todo)} already done) -> {out}", flush=True)
    t_start = time.perf_counter()
    n_new = 0
    best = {}
    for robot in settings["robots"]:
        mine = [r for r in todo if r[0] == robot]
        if not mine:
            continue
        fitness = F.make_fitness(robot, None, settings["scenario"])
        tasks = {}
        for (_, angle, rep) in mine:
            if angle not in tasks:
                tasks[angle] = F.make_task(angle, settings["scenario"], ts=settings["ts"])
            row, record = one_run(fitness, tasks[angle], robot, angle, rep, settings)
            key = run_key(robot, angle, rep)
            atomic_write(out / "runs" / f"{key}.json", json.dumps(record))
            rows.append({k: str(v) for k, v in row.items()})
            write_results(results_path, rows)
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
    if not a.no_figures:
        from experiments import figures
        paths = figures.make_all(out, settings)
        print("figures:", ", ".join(str(p) for p in paths), flush=True)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
