"""Gradient refinement of a finished tilt-sweep study's best designs.

    python -m experiments.refine_study studies/paper_tilt_sweep/parts/tilt_0_30 \\
        --steps 20 --out studies/optimiser_robustness/pso_refined

Reads the study directory (``study.json``, ``results.csv``, ``runs/``), polishes the best
design of every valid run with ``--steps`` projected-gradient steps of
:func:`pkmjax.synthesis.refine.make_refiner` on the run's own task (tilt and sample time of the study)
and writes a study directory of the same form to ``--out``: the source rows with
``energy_refined_J``, ``valid_refined`` and ``refine_s`` filled, and per run the refined
design and its energy history.  ``experiments.optimiser_study`` reads the refined columns
(``median_refined_J``, ``best_refined_J``).  Resumable: runs already in ``--out`` are
skipped, so an interrupted refinement continues where it stopped.  Invalid runs are copied
unrefined (refinement starts only from valid designs).  At the end it draws the energy of
the valid runs against the tilt before and after (``fig9_refined_energy_vs_tilt.png``,
:func:`pkmjax.viz.tilt_figures.fig9_refined`).
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from pkmjax.io import study as study_io
from pkmjax.paper.sweep import FIELDS, refine_run, run_key
from pkmjax.task.tasks import make_task

FIGURE = "fig9_refined_energy_vs_tilt.png"  # energy vs tilt before / after, drawn at the end


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.refine_study", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("study", help="a tilt-sweep output directory (study.json, results.csv, runs/)")
    p.add_argument("--out", required=True, help="output directory of the refined study")
    p.add_argument("--steps", type=int, default=20, help="gradient steps per run (default 20)")
    p.add_argument("--robots", nargs="*", default=None, help="only these robots (default all)")
    p.add_argument("--angles", nargs="*", type=float, default=None,
                   help="only these nominal tilts (default all)")
    a = p.parse_args(argv)
    if a.steps < 1:
        p.error(f"--steps must be >= 1, got {a.steps}")
    return a


def main(argv=None) -> int:
    a = parse_args(argv)
    src, out = Path(a.study), Path(a.out)
    if not (src / "study.json").exists() or not (src / "results.csv").exists():
        raise FileNotFoundError(f"{src} is not a tilt-sweep study (no study.json / results.csv)")
    settings = json.loads((src / "study.json").read_text())
    import pkmjax
    pkmjax.backend.compile.cap_cpu_isa()
    import jax
    pkmjax.backend.precision.apply_default()  # float64 unless PKMJAX_PRECISION=float32
    from pkmjax import paper
    from pkmjax.synthesis.refine import make_refiner

    out.mkdir(parents=True, exist_ok=True)
    (out / "runs").mkdir(exist_ok=True)
    study_io.check_study(out, dict(settings, refine=a.steps, refined_from=str(src)))
    rows_src = [r for r in study_io.read_results(src / "results.csv")
                if (a.robots is None or r["robot"] in a.robots)
                and (a.angles is None or float(r["nominal_tilt_deg"]) in a.angles)]
    done = study_io.read_results(out / "results.csv")
    have = {run_key(r["robot"], r["nominal_tilt_deg"], r["repetition"]) for r in done}
    todo = [r for r in rows_src
            if run_key(r["robot"], r["nominal_tilt_deg"], r["repetition"]) not in have]
    print(f"refine study: {len(todo)} of {len(rows_src)} runs to refine ({len(have)} already "
          f"done), {a.steps} steps each -> {out}", flush=True)
    rows, refiners, tasks = list(done), {}, {}
    t_start = time.perf_counter()
    for i, r in enumerate(todo):
        robot, angle = r["robot"], float(r["nominal_tilt_deg"])
        key = run_key(robot, r["nominal_tilt_deg"], r["repetition"])
        record = json.loads((src / "runs" / f"{key}.json").read_text())
        if robot not in refiners:
            refiners[robot] = make_refiner(paper.design_space(robot, settings["scenario"]),
                                           settings["scenario"])
        if angle not in tasks:
            tasks[angle] = make_task(angle, settings["scenario"], ts=settings["ts"])
        row = dict(r, valid=r["valid"] == "True", energy_J=float(r["energy_J"]))
        row, record = refine_run(refiners[robot], tasks[angle], row, record, a.steps)
        study_io.atomic_write(out / "runs" / f"{key}.json", json.dumps(record))
        rows.append({k: str(v) for k, v in row.items()})
        study_io.write_results(out / "results.csv", rows, FIELDS)
        el = time.perf_counter() - t_start
        print(f"[{i + 1}/{len(todo)}] {key}: E {row['energy_J']:.4g} -> "
              f"{float(row['energy_refined_J']):.4g} J | elapsed {el:.0f} s, left "
              f"~{el / (i + 1) * (len(todo) - i - 1):.0f} s", flush=True)
    if rows:
        from pkmjax.viz import tilt_figures as figures
        print("figure:", figures.fig9_refined(figures.load(out), out / FIGURE), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
