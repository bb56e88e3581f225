"""One run of the paper's tilt sweep: its key and seed, the design space and optimiser it
uses, the run itself (:func:`one_run`), its gradient refinement (:func:`refine_run`), the
background compiles that overlap a sweep's runs and the runs in worker processes
(:func:`run_in_workers`).  ``experiments.tilt_sweep`` (the command line) and
``experiments.refine_study`` call these, so a run is the same wherever it runs."""
from __future__ import annotations

import json
import os
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import jax
import numpy as np

from pkmjax import paper
from pkmjax.io import study as study_io
from pkmjax.io.study import atomic_write, check_study, read_results, write_results
from pkmjax.io.workers import interleave_by_robot, run_pool
from pkmjax.optim import optimise
from pkmjax.optim.config import OptimiserConfig
from pkmjax.sections import tubes as CS
from pkmjax.synthesis import fitness as F
from pkmjax.synthesis.refine import make_refiner
from pkmjax.synthesis.types import VALID_BELOW
from pkmjax.task.tasks import make_task
from pkmjax.task.trajectory import max_tilt_deg

__all__ = ["ROBOT_KEYS", "FIELDS", "section_design", "design_space", "run_key",
           "run_seed", "all_runs", "refine_run", "optimiser_config", "BackgroundCompiler",
           "seed_designs", "one_run", "run_in_workers", "SUBSET_KEYS",
           "merge_studies"]

ROBOT_KEYS = ("I", "II", "III", "IV")
# the columns of a study's results.csv, one row per run
FIELDS = ["robot", "label", "nominal_tilt_deg", "max_tilt_deg", "repetition", "seed", "optimiser",
          "best_fitness", "valid", "stage", "energy_J", "energy_drives_J", "max_cond",
          "stress_ratio", "mass_kg", "valid_share", "evaluations", "wall_s", "cpu_s",
          "energy_refined_J", "valid_refined", "refine_s"]


def section_design(settings: dict):
    """The study's :class:`pkmjax.sections.tubes.SectionDesign`, or None (fixed tubes)."""
    sec = settings.get("sections")
    if sec is None:
        return None
    make = CS.single_class if sec["classes"] == "single" else CS.per_joint_classes

    def design(n_joints):
        return CS.SectionDesign(make(n_joints), mode=sec["mode"], objective=sec["objective"])
    return design


def design_space(robot: str, settings: dict):
    """The design space of paper robot ``robot`` under the study's settings."""
    space = paper.design_space(robot, settings["scenario"], collision=settings.get("collision"))
    design = section_design(settings)
    if design is None:
        return space
    return space.replace(sections=design(space.chain.n_joints).validate(space.chain.n_joints))


def run_key(robot, angle, rep):
    return f"{robot}_{float(angle):g}_{int(rep)}"


def run_seed(base, robot, angle, rep):
    return (base * 1_000_003 + ROBOT_KEYS.index(robot) * 10_007 + int(round(angle * 10)) * 101
            + rep) % (2**31)


def all_runs(settings):
    return [(r, float(a), k) for r in settings["robots"] for a in settings["angles"]
            for k in range(settings["repetitions"])]


def refine_run(refiner, task, row, record, steps):
    """Polish the run's best design with gradient steps; adds the refined columns."""
    if not row["valid"]:
        row.update(energy_refined_J=row["energy_J"], valid_refined=False, refine_s=0.0)
        return row, record
    res = refiner(np.asarray(record["u"])[None], task, steps)
    row.update(energy_refined_J=float(res.energy[0]), valid_refined=bool(res.valid[0]),
               refine_s=round(res.wall_s, 3))
    record.update(u_refined=res.u[0].tolist(), refine_accepted=int(res.accepted[0]),
                  refine_jacobians=int(res.jacobians),
                  refine_history_energy=res.history_energy[:, 0].tolist())
    print(f"  refined: E {res.energy_start[0]:.4g} -> {res.energy[0]:.4g} J "
          f"({int(res.accepted[0])}/{steps} steps accepted, {int(res.jacobians)} Jacobians, "
          f"{res.wall_s:.1f} s)", flush=True)
    return row, record


def optimiser_config(settings, seed):
    return OptimiserConfig(method=settings["optimiser"], population_size=settings["particles"],
                           generations=settings["generations"], seed=seed,
                           swarms=settings.get("swarms", 1))


class BackgroundCompiler:
    """Compiles the generation programs of the robots after the first in a worker thread,
    into JAX's persistent compilation cache, while the main thread compiles and runs the first
    robot: the compilations overlap the runs (whose generations leave cores idle between
    their kernels and in their sequential scans).  The main thread waits for a robot's
    compile before its first run, which then loads the program from the cache
    (``compile_generation`` builds the run's own program, sharded like it).  Off without a
    cache directory or with fewer than two robots to run here (none when worker processes
    run them); a failed background compile only costs the time it took."""

    def __init__(self, fitnesses, tasks, todo, settings, cache_on: bool):
        self.futures = {}
        # the robots this process runs (none when worker processes ran them)
        robots = [rob for rob in fitnesses if any(r[0] == rob for r in todo)]
        self.pool = None
        if not cache_on or len(robots) < 2:
            return
        self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="pkmjax-compile")
        for rob in robots[1:]:
            shapes = {}  # one compile per distinct trajectory length
            for (r, angle, _) in todo:
                if r == rob:
                    shapes.setdefault(tasks[angle].n_samples, tasks[angle])
            self.futures[rob] = self.pool.submit(self._compile, fitnesses[rob], list(shapes.values()),
                                                 settings)
        print(f"compiling the programs of robots {', '.join(robots[1:])} in the background",
              flush=True)

    @staticmethod
    def _compile(fitness, tasks, settings):
        t0 = time.perf_counter()
        for task in tasks:
            optimise.compile_generation(fitness, optimiser_config(settings, 0), fitness.n_dims,
                                        (task,))
        return time.perf_counter() - t0

    def wait(self, robot):
        fut = self.futures.pop(robot, None)
        if fut is None:
            return
        t0 = time.perf_counter()
        try:
            took = fut.result()
            print(f"robot {robot}: program compiled in the background ({took:.0f} s, waited "
                  f"{time.perf_counter() - t0:.0f} s)", flush=True)
        except Exception as e:  # the run compiles it itself
            print(f"robot {robot}: background compile failed ({e!r}); compiling now", flush=True)

    def close(self):
        if self.pool is not None:
            self.pool.shutdown(wait=False, cancel_futures=True)


def seed_designs(settings, robot, angle, n_dims):
    """The designs a run's generation 0 starts from (``--seed-from``), or None."""
    seed = settings.get("seed_from")
    if not seed:
        return None
    limit = max(1, int(seed["share"] * settings["particles"]))
    d = study_io.best_designs(seed["studies"], robot, n_dims, limit=limit,
                              other_than=angle if seed["other_tilts"] else None)
    return d if len(d) else None


def one_run(fitness, task, robot, angle, rep, settings, log=print):
    """Optimise one (robot, tilt, repetition); returns (csv row, run record)."""
    seed = run_seed(settings["seed"], robot, angle, rep)
    cfg = optimiser_config(settings, seed)
    t0, c0 = time.perf_counter(), time.process_time()
    every = max(1, settings["generations"] // 5)
    initial = seed_designs(settings, robot, angle, fitness.n_dims)
    if initial is not None:
        log(f"robot {robot} tilt {angle:g} rep {rep}: generation 0 starts from {len(initial)} "
            "designs of earlier runs")
    res = optimise.run(fitness, fitness.n_dims, cfg, fitness_args=(task,), initial=initial,
                       callback=optimise.progress_printer(settings["generations"], every=every))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    d = jax.tree.map(np.asarray, res.best_aux)
    fit_all = np.asarray(res.fitness)
    spec = fitness.space
    phys = {k: float(v) for k, v in spec.physical(res.best_x).items()}
    row = dict(robot=robot, label=spec.label, nominal_tilt_deg=float(angle),
               max_tilt_deg=round(float(max_tilt_deg(np.asarray(task.x))), 3),
               repetition=rep, seed=seed, optimiser=settings["optimiser"],
               best_fitness=float(res.best_fitness), valid=bool(res.best_fitness < VALID_BELOW),
               stage=int(d.stage), energy_J=float(d.energy), energy_drives_J=float(d.energy_drives),
               max_cond=float(d.max_cond), stress_ratio=float(d.stress_ratio), mass_kg=float(d.mass),
               valid_share=float(np.mean(fit_all < VALID_BELOW)), evaluations=int(res.n_evaluations),
               wall_s=round(wall, 3), cpu_s=round(cpu, 3))
    record = dict(row=row, variables=list(spec.variables), u=np.asarray(res.best_x).tolist(),
                  seeded_designs=0 if initial is None else len(initial),
                  physical=phys, q_start=np.asarray(d.q_start).tolist(),
                  history_best=np.asarray(res.history_best).tolist(),
                  fitness_first=fit_all[0].tolist(), fitness_last=fit_all[-1].tolist(),
                  stages_last=np.asarray(res.aux.stage[-1]).tolist(),
                  tubes_m=np.asarray(d.tubes).tolist())
    return row, record


_WORKER: dict = {}


def _init_sweep(settings: dict, refine_steps: int):
    _WORKER.update(settings=settings, refine=refine_steps, fitness={}, task={}, refiner={})


def _run_sweep(robot: str, angle: float, rep: int):
    """One run in a worker: (row, record) as :func:`one_run`."""
    st = _WORKER["settings"]
    if robot not in _WORKER["fitness"]:
        _WORKER["fitness"][robot] = F.make_fitness(design_space(robot, st), None,
                                                   st["scenario"])
    if angle not in _WORKER["task"]:
        _WORKER["task"][angle] = make_task(angle, st["scenario"], ts=st["ts"])
    fitness, task = _WORKER["fitness"][robot], _WORKER["task"][angle]
    row, record = one_run(fitness, task, robot, angle, rep, st,
                          log=lambda *m: print(f"[worker {os.getpid()}]", *m, flush=True))
    if _WORKER["refine"]:
        if robot not in _WORKER["refiner"]:
            _WORKER["refiner"][robot] = make_refiner(paper.design_space(robot, st["scenario"]),
                                                     st["scenario"])
        row, record = refine_run(_WORKER["refiner"][robot], task, row, record,
                                 _WORKER["refine"])
    return row, record


def run_in_workers(todo, jobs: int, settings: dict, cache_dir: str, refine_steps: int,
                   on_result):
    """The tilt sweep's runs ``todo`` [(robot, angle, rep), ...] in ``jobs`` worker
    processes (interleaved by robot), calling ``on_result(robot, angle, rep, row, record)``
    in this process as each run finishes (in completion order)."""
    run_pool(interleave_by_robot(todo), jobs, _init_sweep, (settings, refine_steps),
             _run_sweep, lambda item, result: on_result(*item, *result), cache_dir)


# settings in which a sub-study may differ from the study it is part of (--merge-from)
SUBSET_KEYS = ("robots", "angles", "repetitions")


def merge_studies(out: Path, settings: dict, parts=None):
    """Combine parts into out: every run of the study exactly once.  ``parts`` None: the
    shards out/shard_I_of_N (same settings); else the given study directories, whose
    settings may differ from the study's in :data:`SUBSET_KEYS` only (a run's seed depends
    on its robot, angle and repetition alone, so a run of a sub-study is that run)."""
    if parts is None:
        parts = sorted(out.glob("shard_*_of_*"))
        if not parts:
            raise ValueError(f"--merge: no parts shard_I_of_N in {out}; run them with --shard I/N first")
        counts = {int(p.name.split("_of_")[1]) for p in parts}
        if len(counts) != 1:
            raise ValueError(f"--merge: parts of different splits in {out}: "
                             + ", ".join(p.name for p in parts))
        n = counts.pop()
        have = {int(p.name.split("_")[1]) for p in parts}
        if have != set(range(n)):
            raise ValueError(f"--merge: parts {sorted(set(range(n)) - have)} of {n} are missing in {out}")
        ignore = ()
    else:
        parts = [Path(p) for p in parts]
        for p in parts:
            if not (p / "study.json").exists():
                raise ValueError(f"--merge-from: {p} is not a study directory (no study.json)")
        ignore = SUBSET_KEYS
    n = len(parts)
    rows, source = {}, {}
    for p in parts:
        meta = json.loads((p / "study.json").read_text())
        meta.pop("shard", None)
        same = lambda d: {k: v for k, v in d.items() if k not in ignore}
        if same(meta) != same(settings):
            diff = sorted(k for k in set(meta) | set(settings)
                          if k not in ignore and meta.get(k) != settings.get(k))
            raise ValueError(f"--merge: {p} holds a different study than the options given "
                             f"(differs in {', '.join(diff)})")
        for r in read_results(p / "results.csv"):
            key = run_key(r["robot"], r["nominal_tilt_deg"], r["repetition"])
            if key in rows:
                raise ValueError(f"--merge: run {key} appears in both {source[key]} and {p}")
            rows[key], source[key] = r, p
    keys = [run_key(*r) for r in all_runs(settings)]
    if ignore:  # sub-studies may hold more runs than this study needs (e.g. more repetitions)
        rows = {k: v for k, v in rows.items() if k in set(keys)}
    missing = [k for k in keys if k not in rows]
    if missing:
        raise ValueError(f"--merge: {len(missing)} runs not finished yet: {', '.join(missing[:10])}"
                         + (" ..." if len(missing) > 10 else "") + "; rerun those parts")
    extra = sorted(set(rows) - set(keys))
    if extra:
        raise ValueError(f"--merge: runs that are not part of this study: {', '.join(extra)}")
    (out / "runs").mkdir(parents=True, exist_ok=True)
    for k in keys:
        src = source[k] / "runs" / f"{k}.json"
        atomic_write(out / "runs" / f"{k}.json", src.read_text())
    check_study(out, settings)
    write_results(out / "results.csv", [rows[k] for k in keys], FIELDS)
    print(f"merged {len(keys)} runs from {n} parts into {out}", flush=True)
    return out
