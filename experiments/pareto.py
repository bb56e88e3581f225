"""Pareto fronts of parallel robots: two or three objectives at once (NSGA-II or MOPSO).

    python -m experiments.pareto --robots I II III IV --objectives energy mass --tilts 0 30
    python -m experiments.pareto --space examples/6-UPS.toml --objectives energy actuator_force
    python -m experiments.pareto --robots III --particles 40 --generations 5 --ts 0.04 --out /tmp/p

Each (robot, tilt) is one run of :meth:`pkmjax.synthesis.problem.Problem.run_pareto`, by
default anchored (:mod:`pkmjax.optim.anchored`: a PSO on the first objective spends a share
of the budget of ``--particles`` x (``--generations`` + 1) evaluations, the multi-objective
optimiser the rest, starting from the designs the PSO found); ``--strategy plain`` runs the
multi-objective optimiser alone from uniform designs.  The selected
objectives' normalised values f_norm(value / scale) are minimised jointly (designs order as by
their physical values), invalid designs are ranked by their hierarchical stage (constrained
domination), and the hypervolume of the valid archive (reference point 1 per objective) is
recorded after every generation.

Writes into ``--out`` (default ``results/pareto``): ``study.json`` (the settings),
``pareto.csv`` (one row per front point: every objective's physical value, the stage, the
design's normalised and physical parameters), ``history.csv`` (hypervolume, archive size and
wall time per generation), ``runs/<robot>_<tilt>.json`` (one per finished run: started again
with the same settings and ``--out``, the study continues where it stopped) and the figures
``front_tilt<t>.png`` (the robots' fronts overlaid; the 2-D projections of a 3-D front) and
``designs_<robot>_tilt<t>.png`` (the extreme designs and the knee point drawn).
"""
from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import time
from pathlib import Path

from pkmjax.io import study as study_io
from pkmjax.io.pareto_study import collect, front_rows, run_key
from pkmjax.io.study import atomic_write, check_study

PAPER_ROBOTS = ("I", "II", "III", "IV")


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.pareto",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--robots", nargs="+", default=None, help="paper robots (I II III IV)")
    p.add_argument("--space", nargs="+", default=None, metavar="FILE",
                   help="design-space files (TOML/JSON as experiments.synthesise)")
    p.add_argument("--objectives", nargs="+", default=["energy", "mass"],
                   help="two or three objective names (pkmjax.synthesis.objectives.OBJECTIVES)")
    p.add_argument("--tilts", nargs="+", type=float, default=[0.0, 30.0],
                   help="nominal tilts in deg (paper robots; a file's own task otherwise)")
    p.add_argument("--optimiser", default="nsga2", help="nsga2 (default) or mopso")
    p.add_argument("--strategy", default="anchored", choices=["anchored", "plain"],
                   help="anchored (default): a PSO on the first objective spends "
                        "--anchor-share of the budget, the multi-objective phase starts from "
                        "what it found (pkmjax.optim.anchored); plain: the multi-objective "
                        "optimiser alone from uniform designs")
    p.add_argument("--anchor-share", type=float, default=None,
                   help="share of the budget of the anchored strategy's PSO phase "
                        "(default pkmjax.optim.anchored.AnchoredConfig's)")
    p.add_argument("--particles", type=int, default=100)
    p.add_argument("--generations", type=int, default=30)
    p.add_argument("--archive", type=int, default=None, help="archive slots (default: particles)")
    p.add_argument("--truncation", default="auto", choices=["auto", "crowding", "spread"],
                   help="how a full archive drops points (auto: crowding distance for two "
                        "objectives, SPEA2's nearest-neighbour truncation for three)")
    p.add_argument("--mopso-variant", default="smpso", choices=["smpso", "coello"],
                   help="MOPSO's variant (pkmjax.optim.mopso): smpso (default) or coello "
                        "(the reference toolbox's MOPSO)")
    p.add_argument("--mopso-weights", nargs=3, type=float, default=None,
                   metavar=("INERTIA", "C1", "C2"),
                   help="MOPSO's velocity weights (default the variant's: SMPSO's inertia "
                        "0.1 with c1, c2 drawn in [1.5, 2.5], Coello's 0.4 2 2)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--seed-example", action="store_true",
                   help="start generation 0 from the paper robot's example design "
                        "(pkmjax.paper.EXAMPLE_DESIGNS) besides uniform designs")
    p.add_argument("--seed-from", default=None, metavar="STUDY",
                   help="start generation 0 from the valid best designs of a tilt-sweep study "
                        "(its runs/<robot>_<tilt>_<rep>.json) for the same robot and tilt")
    p.add_argument("--ts", type=float, default=None, help="trajectory sample time in s")
    p.add_argument("--out", default="results/pareto")
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--cache-dir", default=os.environ.get("PKMJAX_CACHE", "~/.cache/pkmjax/jax"),
                   help="JAX persistent compilation cache ('' to disable)")
    a = p.parse_args(argv)
    if not a.robots and not a.space:
        a.robots = list(PAPER_ROBOTS)
    bad = [r for r in a.robots or [] if r not in PAPER_ROBOTS]
    if bad:
        p.error(f"unknown paper robot(s) {bad}: choose from {' '.join(PAPER_ROBOTS)} or pass "
                f"--space FILE")
    from pkmjax.optim.multiobjective import MO_METHODS
    from pkmjax.synthesis.objectives import OBJECTIVES
    if a.anchor_share is not None and (a.strategy != "anchored" or not 0 < a.anchor_share < 1):
        p.error(f"--anchor-share needs --strategy anchored and a value in (0, 1), got "
                f"{a.anchor_share}")
    if a.strategy == "anchored":
        from pkmjax.optim.anchored import AnchoredConfig, anchor_budget
        from pkmjax.optim.multiobjective import MOConfig
        share = AnchoredConfig().anchor_share if a.anchor_share is None else a.anchor_share
        try:
            anchor_budget(AnchoredConfig(MOConfig(generations=max(a.generations, 1)), share),
                          len(a.objectives))
        except ValueError as e:
            p.error(f"{e}: pass more --generations or --strategy plain")
    if a.optimiser not in MO_METHODS:
        p.error(f"--optimiser must be one of {', '.join(MO_METHODS)}, got {a.optimiser!r}")
    unknown = [o for o in a.objectives if o not in OBJECTIVES]
    if unknown or not 2 <= len(a.objectives) <= 3 or len(set(a.objectives)) != len(a.objectives):
        p.error(f"--objectives needs two or three distinct names of {', '.join(OBJECTIVES)}; "
                f"got {a.objectives}")
    return a


def problems(a):
    """[(key, tilt, Problem)] of the study (a file's own task: tilt None)."""
    from pkmjax import paper
    from pkmjax.synthesis.problem import Problem
    from pkmjax.task.tasks import make_task
    out = []
    for rob in a.robots or []:
        for t in a.tilts:
            task = make_task(t, ts=a.ts) if a.ts else make_task(t)
            out.append((rob, t, Problem(paper.design_space(rob), task, objectives=tuple(a.objectives))))
    from pkmjax.io.synthesis_file import build_problem, load_config
    for f in a.space or []:
        path = Path(f)
        base, settings = build_problem(path, load_config(path), a.ts)
        prob = Problem(base.space, base.task, tuple(a.objectives),
                       limits=load_config(path).get("limits", {}), scenario=base.scenario)
        out.append((path.stem, settings["tilt_deg"], prob))
    return out



def main(argv=None):
    a = parse_args(argv)
    import pkmjax
    pkmjax.backend.compile.cap_cpu_isa()
    pkmjax.backend.precision.apply_default()  # float64 unless PKMJAX_PRECISION=float32
    import jax
    import numpy as np
    if a.cache_dir:
        jax.config.update("jax_compilation_cache_dir", os.path.expanduser(a.cache_dir))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 2.0)
    from pkmjax.optim.multiobjective import MOConfig

    out = Path(a.out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    settings = dict(robots=a.robots, space=a.space, objectives=a.objectives, tilts=a.tilts,
                    optimiser=a.optimiser, particles=a.particles, generations=a.generations,
                    archive=a.archive, seed=a.seed, ts=a.ts, seed_example=a.seed_example,
                    seed_from=a.seed_from)
    # recorded only where set, so studies written before these options resume unchanged
    if a.truncation != "auto":
        settings["truncation"] = a.truncation
    if a.mopso_weights is not None:
        settings["mopso_weights"] = list(a.mopso_weights)
    if a.optimiser == "mopso":
        settings["mopso_variant"] = a.mopso_variant
    if a.strategy != "plain":
        from pkmjax.optim.anchored import AnchoredConfig
        share = AnchoredConfig().anchor_share if a.anchor_share is None else a.anchor_share
        settings.update(strategy=a.strategy, anchor_share=share)
    check_study(out, settings)
    todo = problems(a)
    print(f"pareto: {len(todo)} run(s), objectives {a.objectives}, {a.optimiser} "
          f"{a.particles} x {a.generations} -> {out}", flush=True)
    for i, (robot, tilt, prob) in enumerate(todo):
        key = run_key(robot, tilt)
        path = out / "runs" / f"{key}.json"
        if path.exists():
            print(f"[{i + 1}/{len(todo)}] {key}: done", flush=True)
            continue
        extra = {} if a.mopso_weights is None else dict(mopso_weights=tuple(a.mopso_weights))
        cfg = MOConfig(a.optimiser, a.particles, a.generations, seed=a.seed + i,
                       archive_size=a.archive, truncation=a.truncation,
                       mopso_variant=a.mopso_variant, **extra)
        if a.strategy == "anchored":
            from pkmjax.optim.anchored import AnchoredConfig, anchor_budget
            cfg = AnchoredConfig(cfg, settings["anchor_share"])
            g_a, g_mo = anchor_budget(cfg, len(a.objectives))
            print(f"  anchored: PSO on {a.objectives[0]} {a.particles} x {g_a}, then "
                  f"{a.optimiser} {a.particles} x {g_mo}", flush=True)
        t0 = time.perf_counter()

        def progress(*args, t0=t0):
            *phase, gen, rec, _ = args
            phase = phase[0] if phase else "pareto"
            if phase != "pareto":
                if gen % 5 == 0:
                    print(f"  PSO ({a.objectives[phase]}) gen {gen}  best fitness "
                          f"{float(rec.best_fitness):.5g}  {time.perf_counter() - t0:.1f} s",
                          flush=True)
            elif gen % 5 == 0:
                print(f"  {a.optimiser} gen {gen}  hypervolume {float(rec.hypervolume):.4f}  "
                      f"valid front {int(rec.feasible_count)}  {time.perf_counter() - t0:.1f} s",
                      flush=True)

        starts = []
        if a.seed_example and robot in PAPER_ROBOTS:
            from pkmjax.paper import EXAMPLE_DESIGNS
            starts.append(np.asarray(EXAMPLE_DESIGNS[robot])[None])
        if a.seed_from and robot in PAPER_ROBOTS:
            starts.append(study_io.best_designs(a.seed_from, robot, prob.num_dims, tilt=tilt))
        initial = np.concatenate(starts)[:a.particles] if starts else None
        if initial is not None:
            print(f"  generation 0 starts from {len(initial)} given design(s)", flush=True)
        res = prob.run_pareto(cfg, callback=progress, initial=initial)
        rows = front_rows(robot, tilt, prob, res, a.optimiser)
        h = jax.tree.map(np.asarray, res.history)
        hist = [dict(robot=robot, tilt_deg="" if tilt is None else tilt, generation=int(g),
                     hypervolume=float(v), archive_count=int(c), feasible_count=int(fc),
                     wall_s=round(float(w), 4))
                for g, v, c, fc, w in zip(h.generation, h.hypervolume, h.archive_count,
                                          h.feasible_count, res.wall_times)]
        q_start = [r.pop("_q_start") for r in rows]
        record = dict(robot=robot, tilt=tilt, objectives=list(prob.objective_names),
                      front=rows, history=hist, q_start=q_start,
                      wall_s=round(time.perf_counter() - t0, 3),
                      evaluations=int(res.n_evaluations))
        if a.strategy == "anchored":
            record["anchors"] = [dict(objective=a.objectives[i], generations=g_a,
                                      best_fitness=float(r.best_fitness),
                                      wall_s=round(float(np.sum(r.wall_times)), 3))
                                 for i, r in res.anchors.items()]
            record["seeds"] = int(len(res.seeds))
        atomic_write(path, json.dumps(record))
        print(f"[{i + 1}/{len(todo)}] {key}: {len(rows)} valid front points, hypervolume "
              f"{hist[-1]['hypervolume']:.4f}, {record['wall_s']:.1f} s", flush=True)
        # every cell compiles programs of its own (robot, trajectory length): release them.
        # Each holds thousands of memory maps of JIT code, and a process that keeps all of
        # them reaches the kernel's map limit (vm.max_map_count, 65530) at the seventh cell
        # of the paper robots' study, which LLVM reports as "Cannot allocate memory"
        del res
        jax.clear_caches()
        gc.collect()
    collect(out)
    if not a.no_figures:
        from pkmjax.viz.pareto_figures import make_all
        for f in make_all(out, todo):
            print("figure:", f, flush=True)
    return 0



if __name__ == "__main__":
    sys.exit(main())
