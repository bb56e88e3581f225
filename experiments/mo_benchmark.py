"""The multi-objective optimisers on analytic test problems against pymoo's NSGA-II.

    python -m experiments.mo_benchmark --out studies/pareto/test_problems

Per problem of :mod:`pkmjax.optim.mo_problems` (ZDT1, ZDT2, ZDT4, ZDT6, DTLZ1, DTLZ2) and
method -- our NSGA-II, our MOPSO (default variant, SMPSO), our MOPSO's reference variant
(Coello's) and pymoo's NSGA-II -- the hypervolume of the final front against the problem's
reference point (1.1 x the true nadir point), over seeds 0, 1, 2 at the same budget
(population 100, generation 0 plus 199: 20 000 evaluations).  Every front holds at most 100
points: our archive has P slots, pymoo's front is its final population's first front
(``res.opt``).  Writes ``results.csv`` (one row per run) and ``summary.md`` (per problem and
method the median hypervolume, its share of the true front's and of pymoo's median, and the
median wall time: ours compile in the first seed's run, so their median is a compiled
run's).  ``--from-csv`` rewrites ``summary.md`` from an existing ``results.csv``.
"""
from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

METHODS = ("nsga2", "mopso", "mopso_coello", "pymoo_nsga2")
LABELS = {"nsga2": "NSGA-II (ours)", "mopso": "MOPSO, SMPSO (ours, default)",
          "mopso_coello": "MOPSO, Coello (ours, reference)", "pymoo_nsga2": "NSGA-II (pymoo)"}


def run_one(name, method, seed, population=100, generations=199, **overrides):
    """(front (m, k) objectives, wall seconds) of one run."""
    from pkmjax.optim import multiobjective as mo
    from pkmjax.optim.mo_problems import PROBLEMS

    p = PROBLEMS[name]
    t0 = time.perf_counter()
    if method == "pymoo_nsga2":
        from pymoo.algorithms.moo.nsga2 import NSGA2
        from pymoo.optimize import minimize
        from pymoo.problems import get_problem

        problem = get_problem(p.pymoo[0], **p.pymoo[1])
        r = minimize(problem, NSGA2(pop_size=population), ("n_gen", generations + 1),
                     seed=seed, verbose=False)
        return np.asarray(r.opt.get("F")), time.perf_counter() - t0
    kw = dict(method="mopso" if method.startswith("mopso") else "nsga2",
              population_size=population, generations=generations, seed=seed,
              reference_point=p.reference_point, xla_fusion=True)
    if method == "mopso_coello":
        kw["mopso_variant"] = "coello"
    kw.update(overrides)
    res = mo.run_mo(p.fitness, p.n_dims, p.n_objectives, mo.MOConfig(**kw))
    front = np.asarray(res.archive.f)[np.asarray(res.archive.mask)]
    return front, time.perf_counter() - t0


def hypervolume(front, ref):
    import moocore

    ref = np.asarray(ref, float)
    inside = front[np.all(front < ref, axis=1)]
    return float(moocore.hypervolume(inside, ref=ref)) if len(inside) else 0.0


def summarise(rows, problems, methods):
    """Per problem and method: median hypervolume, its share of the true and of pymoo's
    median hypervolume, median wall time."""
    from pkmjax.optim.mo_problems import PROBLEMS

    out = []
    for name in problems:
        med = {m: float(np.median([r["hypervolume"] for r in rows
                                   if r["problem"] == name and r["method"] == m]))
               for m in methods}
        for m in methods:
            runs = [r for r in rows if r["problem"] == name and r["method"] == m]
            base = med.get("pymoo_nsga2")
            out.append(dict(problem=name, method=m, seeds=len(runs), hv_median=med[m],
                            of_true=med[m] / PROBLEMS[name].hv_true,
                            of_pymoo=med[m] / base if base else float("nan"),
                            hv_min=min(r["hypervolume"] for r in runs),
                            wall_s_median=float(np.median([r["wall_s"] for r in runs]))))
    return out


def markdown(summary):
    lines = ["| problem | method | median HV | of true front | of pymoo NSGA-II | worst HV "
             "| median wall [s] |", "|---|---|---:|---:|---:|---:|---:|"]
    for s in summary:
        # pymoo's median hypervolume may be 0 (no point inside the reference box)
        share = (f"{100 * s['of_pymoo']:.1f} %" if np.isfinite(s["of_pymoo"])
                 else "n/a (pymoo's is 0)")
        lines.append(f"| {s['problem'].upper()} | {LABELS.get(s['method'], s['method'])} "
                     f"| {s['hv_median']:.4f} | {100 * s['of_true']:.1f} % | {share} "
                     f"| {s['hv_min']:.4f} | {s['wall_s_median']:.1f} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m experiments.mo_benchmark", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--problems", nargs="+",
                    default=["zdt1", "zdt2", "zdt4", "zdt6", "dtlz1", "dtlz2"])
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--from-csv", action="store_true",
                    help="only rewrite summary.md from OUT/results.csv")
    a = ap.parse_args(argv)
    out = Path(a.out)
    if a.from_csv:
        with open(out / "results.csv") as f:
            rows = [{k: (v if k in ("problem", "method") else float(v)) for k, v in r.items()}
                    for r in csv.DictReader(f)]
        problems = list(dict.fromkeys(r["problem"] for r in rows))
        methods = list(dict.fromkeys(r["method"] for r in rows))
        (out / "summary.md").write_text(markdown(summarise(rows, problems, methods)))
        return

    import pkmjax

    pkmjax.cap_cpu_isa()
    import jax

    pkmjax.backend.precision.apply_default()  # float64 unless PKMJAX_PRECISION=float32
    from pkmjax.optim.mo_problems import PROBLEMS

    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in a.problems:
        for m in a.methods:
            for seed in range(a.seeds):
                front, wall = run_one(name, m, seed)
                hv = hypervolume(front, PROBLEMS[name].reference_point)
                rows.append(dict(problem=name, method=m, seed=seed, hypervolume=hv,
                                 of_true=hv / PROBLEMS[name].hv_true, points=len(front),
                                 wall_s=wall))
                print(f"{name} {m} seed {seed}: hv {hv:.4f} "
                      f"({100 * hv / PROBLEMS[name].hv_true:.1f} % of true) {wall:.1f} s",
                      flush=True)
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    table = markdown(summarise(rows, a.problems, a.methods))
    (out / "summary.md").write_text(table)
    print(table)


if __name__ == "__main__":
    main()
