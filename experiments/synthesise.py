"""Synthesise any parallel robot described in a small TOML or JSON file.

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
objective's physical value), ``runs/rep_<k>.json`` (best design: normalised and physical
parameters, diagnostics, history) and ``convergence.png``.  Finished repetitions are kept:
started again with the same file and ``--out`` it continues where it stopped.  ``--jobs N``
runs N repetitions at a time in worker processes (:mod:`experiments.study_workers`); the
files and every repetition's numbers are those of ``--jobs 1``.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from experiments.study_io import atomic_write, check_study, read_results, run_command, write_results
from pkmjax.optim.config import OptimiserConfig

TABLES = {"robot", "task", "objectives", "limits", "optimiser", "collision"}
ROBOT_KEYS = {"name", "label", "chain", "actuated", "free", "base", "platform", "r_base",
              "r_plf", "base_parameters", "platform_parameters", "p_scale", "n_legs", "mass",
              "prismatic_limits", "qd_max_revolute", "qd_max_prismatic",
              "range_revolute_active", "range_revolute_passive", "base_below"}
CHAIN_KEYS = {"name", "joints", "alpha", "a", "theta", "d", "offset"}
TASK_KEYS = {"scenario", "tilt_deg", "ts", "corners"}
OPTIMISER_KEYS = {"method", "particles", "generations", "seed", "repetitions"}


class ConfigError(ValueError):
    """A malformed entry of a synthesis file."""


def load_config(path: Path) -> dict:
    """The file's tables as a dict (TOML or JSON by extension)."""
    if not path.exists():
        raise ConfigError(f"{path}: no such file")
    text = path.read_text()
    try:
        if path.suffix == ".json":
            cfg = json.loads(text)
        else:
            import tomllib
            cfg = tomllib.loads(text)
    except Exception as e:  # noqa: BLE001  (both parsers' errors carry the position)
        raise ConfigError(f"{path}: cannot parse: {e}") from None
    unknown = set(cfg) - TABLES
    if unknown:
        raise ConfigError(f"{path}: unknown table(s) {sorted(unknown)}; allowed: "
                          f"{sorted(TABLES)}")
    if "robot" not in cfg:
        raise ConfigError(f"{path}: the table [robot] is missing")
    return cfg


def _check_keys(path, table, d, allowed):
    if not isinstance(d, dict):
        raise ConfigError(f"{path}: [{table}] must be a table")
    bad = set(d) - allowed
    if bad:
        raise ConfigError(f"{path}: [{table}] unknown key(s) {sorted(bad)}; allowed: "
                          f"{sorted(allowed)}")


def build_problem(path: Path, cfg: dict, ts_override=None):
    """(Problem, settings dict) from a parsed file; ConfigError for malformed entries."""
    import numpy as np

    from pkmjax.model import mass
    from pkmjax.model import robot as R
    from pkmjax.synthesis import design
    from pkmjax.synthesis.problem import Problem
    from pkmjax.task.scenario import get_scenario
    from pkmjax.task.tasks import make_task, placement
    from pkmjax.task.trajectory import cube_corners

    rob = cfg["robot"]
    _check_keys(path, "robot", rob, ROBOT_KEYS)
    task_cfg = cfg.get("task", {})
    _check_keys(path, "task", task_cfg, TASK_KEYS)

    def wrap(where, fn):
        try:
            return fn()
        except (ValueError, TypeError) as e:
            raise ConfigError(f"{path}: {where}: {e}") from None

    sc = wrap("[task] scenario", lambda: get_scenario(task_cfg.get("scenario", "paper")))
    ts = float(ts_override if ts_override is not None else task_cfg.get("ts", sc.ts))
    if not ts > 0:
        raise ConfigError(f"{path}: [task] ts must be > 0 s, got {ts}")
    if "corners" in task_cfg:
        corners = wrap("[task] corners", lambda: np.asarray(task_cfg["corners"], dtype=float))
        if corners.ndim != 2 or corners.shape[1] != 6 or len(corners) < 2:
            raise ConfigError(f"{path}: [task] corners must be a list of >= 2 poses "
                              f"[x, y, z, rx, ry, rz] (m, rad), got shape {corners.shape}")
        tilt = None
    else:
        tilt = wrap("[task] tilt_deg", lambda: float(task_cfg.get("tilt_deg", 0.0)))
        if not 0 <= tilt <= 90:
            raise ConfigError(f"{path}: [task] tilt_deg must lie in [0, 90], got {tilt}")
        corners = cube_corners(tilt, sc.cube_start, sc.cube_edge)
    task = wrap("[task]", lambda: make_task(0.0, sc, ts=ts, corners=corners))
    Lref, world_pos = placement(corners, float(rob.get("base_below", sc.base_below_task)))

    chain = rob.get("chain", "RRRS")
    if isinstance(chain, dict):
        _check_keys(path, "robot.chain", chain, CHAIN_KEYS)
        joints = chain.get("joints")
        if not isinstance(joints, str):
            raise ConfigError(f"{path}: [robot.chain] joints must be a string of R and P, e.g. "
                              f"'RRRRRR'")
        n = len(joints)
        cols = {k: chain.get(k, [0.0] * n) for k in ("alpha", "a", "theta", "d")}
        chain = wrap("[robot.chain]", lambda: R.LegChain(
            chain.get("name", "custom"), tuple(joints), *(tuple(map(float, cols[k]))
                                                           for k in ("alpha", "a", "theta", "d")),
            tuple(map(float, chain["offset"])) if "offset" in chain else None))
    mm = sc.mass_model
    if "mass" in rob:
        m_cfg = rob["mass"]
        _check_keys(path, "robot.mass", m_cfg, set(mass.MassModel._fields))
        mm = mm._replace(**{k: float(v) for k, v in m_cfg.items()})
    kw = {k: rob[k] for k in ("free", "actuated", "base", "platform", "r_base", "r_plf",
                               "base_parameters", "platform_parameters", "n_legs",
                               "prismatic_limits", "qd_max_revolute", "qd_max_prismatic",
                               "range_revolute_active", "range_revolute_passive",
                               "name", "label") if k in rob}
    if "free" in kw:
        kw["free"] = [f if isinstance(f, str) else tuple(f) for f in kw["free"]]
    if "p_scale" in rob:
        kw["p_scale"] = None if rob["p_scale"] in ("none", "None", False) else rob["p_scale"]
    coll = dict(cfg.get("collision", {}))
    if not isinstance(cfg.get("collision", {}), dict):
        raise ConfigError(f"{path}: [collision] must be a table")
    enabled = coll.pop("enabled", True)
    if not isinstance(enabled, bool):
        raise ConfigError(f"{path}: [collision] enabled must be true or false")
    from pkmjax.collision.capsules import collision_model
    coll = wrap("[collision]", lambda: collision_model(**coll)) if enabled else None
    space = wrap("[robot]", lambda: design.DesignSpace.create(
        chain, reference_length=Lref, world_pos=tuple(world_pos), gravity=sc.gravity,
        mass_model=mm, collision=coll, **kw))
    objectives = cfg.get("objectives", {"energy": 1.0})
    limits = cfg.get("limits", {})
    problem = wrap("[objectives]/[limits]", lambda: Problem(space, task, objectives, limits,
                                                            scenario=sc))
    settings = dict(robot=space.label, variables=list(space.variables), objectives=objectives,
                    limits=limits, scenario=sc.name, ts=ts, tilt_deg=tilt,
                    corners=np.asarray(corners).tolist(),
                    collision=None if coll is None else {
                        k: v for k, v in coll._asdict().items()})
    return problem, settings


def optimiser_settings(path, cfg, a):
    o = dict(method="pso", particles=100, generations=30, seed=0, repetitions=1)
    oc = cfg.get("optimiser", {})
    _check_keys(path, "optimiser", oc, OPTIMISER_KEYS)
    o.update(oc)
    for k in ("particles", "generations", "seed", "repetitions"):
        if getattr(a, k) is not None:
            o[k] = getattr(a, k)
    if a.optimiser is not None:
        o["method"] = a.optimiser
    if not (isinstance(o["repetitions"], int) and o["repetitions"] >= 1):
        raise ConfigError(f"{path}: [optimiser] repetitions must be an int >= 1")
    try:
        OptimiserConfig(method=o["method"], population_size=o["particles"],
                                 generations=o["generations"], seed=o["seed"])
    except (ValueError, TypeError) as e:
        raise ConfigError(f"{path}: [optimiser]: {e}") from None
    return o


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
    p.add_argument("--jobs", default="1", metavar="N",
                   help="repetitions run side by side in N worker processes, each on cores / N "
                        "CPU devices; 'auto': one per core, as memory allows (default 1)")
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--cache-dir", default=os.environ.get("PKMJAX_CACHE", "~/.cache/pkmjax/jax"),
                   help="JAX persistent compilation cache ('' to disable)")
    return p.parse_args(argv)


FIELDS_BASE = ["repetition", "seed", "optimiser", "best_fitness", "valid", "stage",
               "stage_name", "valid_share", "evaluations", "wall_s"]


def repetition_seed(opt: dict, rep: int) -> int:
    return (opt["seed"] * 1_000_003 + rep) % 2**31


def one_repetition(problem, opt: dict, rep: int):
    """Optimise repetition ``rep`` of ``problem`` with the optimiser settings ``opt`` (as
    :func:`optimiser_settings`); returns (csv row, run record)."""
    import numpy as np

    from pkmjax.optim import optimise
    seed = repetition_seed(opt, rep)
    cfg_o = OptimiserConfig(method=opt["method"], population_size=opt["particles"],
                                     generations=opt["generations"], seed=seed)
    t0 = time.perf_counter()
    every = max(1, opt["generations"] // 5)
    res = problem.run(cfg_o, optimise.progress_printer(opt["generations"], every=every))
    wall = time.perf_counter() - t0
    rep_ = problem.report(res)
    fit_all = np.asarray(res.fitness)
    row = dict(repetition=rep, seed=seed, optimiser=opt["method"],
               best_fitness=float(res.best_fitness), valid=rep_.valid, stage=rep_.stage,
               stage_name=rep_.stage_name, valid_share=float(np.mean(fit_all < 1e3)),
               evaluations=int(res.n_evaluations), wall_s=round(wall, 3), **rep_.objectives)
    record = dict(row=row, variables=list(problem.space.variables),
                  u=np.asarray(res.best_x).tolist(), physical=rep_.physical,
                  normalised=rep_.normalised,
                  q_start=np.asarray(rep_.diagnostics.q_start).tolist(),
                  history_best=np.asarray(res.history_best).tolist(),
                  fitness_first=fit_all[0].tolist(), fitness_last=fit_all[-1].tolist())
    return row, record


_WORKER: dict = {}


def _worker_init(config: str, ts_override, opt: dict):
    """A ``--jobs`` worker builds the problem from the file once (study_workers.run_pool)."""
    path = Path(config)
    _WORKER.update(problem=build_problem(path, load_config(path), ts_override)[0], opt=opt)


def _worker_run(rep: int):
    return one_repetition(_WORKER["problem"], _WORKER["opt"], rep)


def main(argv=None):
    a = parse_args(argv)
    path = Path(a.config)
    cfg = load_config(path)
    from experiments.study_workers import auto_jobs, parse_jobs
    jobs = parse_jobs(a.jobs)
    opt = optimiser_settings(path, cfg, a)
    from experiments.study_io import init_jax
    out = Path(a.out or f"results/synthesise/{path.stem}")
    rows = read_results(out / "results.csv")
    done = {int(r["repetition"]) for r in rows}
    todo = [rep for rep in range(opt["repetitions"]) if rep not in done]
    if jobs == "auto":
        jobs = auto_jobs(len(todo))
    # one CPU device per core (the generation is sharded over them), cores / jobs per process
    init_jax(a.cache_dir, jobs=jobs)
    from pkmjax.synthesis.objectives import OBJECTIVES

    problem, settings = build_problem(path, cfg, a.ts)
    settings["optimiser"] = opt
    (out / "runs").mkdir(parents=True, exist_ok=True)
    check_study(out, settings)
    fields = FIELDS_BASE + [f"{n}" for n in OBJECTIVES]
    print(problem.space.describe(), flush=True)
    lims = {n: float(v) for n, v in zip(OBJECTIVES, problem.limits.objective_limits)
            if n in problem.limit_names}
    print(f"objectives {problem.objective_names}, limits {lims}"
          f"; {problem.task.n_samples} samples; {opt['repetitions']} repetition(s), "
          f"{len(done)} done -> {out}", flush=True)

    def store(rep, row, record):
        atomic_write(out / "runs" / f"rep_{rep}.json", json.dumps(record))
        rows.append({k: str(v) for k, v in row.items()})
        rows.sort(key=lambda r: int(r["repetition"]))
        write_results(out / "results.csv", rows, fields)
        print(f"[{len(rows)}/{opt['repetitions']}] repetition {rep}: fitness "
              f"{row['best_fitness']:.4g} ({'valid' if row['valid'] else row['stage_name']}), "
              + ", ".join(f"{n} {row[n]:.4g} {OBJECTIVES[n].unit}"
                          for n in problem.objective_names + problem.limit_names)
              + f", {row['wall_s']:.1f} s", flush=True)

    if jobs > 1 and len(todo) > 1:
        from experiments.study_workers import run_pool
        print(f"running {min(jobs, len(todo))} repetitions at a time in worker processes",
              flush=True)
        run_pool([(rep,) for rep in todo], jobs, _worker_init, (str(path), a.ts, opt),
                 _worker_run, lambda item, result: store(item[0], *result), a.cache_dir)
    else:
        for rep in todo:
            store(rep, *one_repetition(problem, opt, rep))
    if not a.no_figures:
        print("figure:", convergence_figure(out), flush=True)
    return 0


def convergence_figure(out: Path) -> Path:
    """Best fitness per generation of every repetition (log scale; valid below 1e3)."""
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    for p in sorted((out / "runs").glob("rep_*.json")):
        h = json.loads(p.read_text())["history_best"]
        ax.semilogy(range(len(h)), h, label=p.stem)
    ax.axhline(1e3, color="k", lw=0.8, ls="--", label="valid below 1e3")
    ax.set_xlabel("generation")
    ax.set_ylabel("best fitness")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "convergence.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


if __name__ == "__main__":
    run_command(main)
