"""Robustness of the optimisers over seeds: a summary table of tilt-sweep runs.

    python -m experiments.optimiser_study \\
        --study pso=studies/paper_tilt_sweep/parts/tilt_0_30 \\
        --study gbest_pso=studies/optimiser_robustness/gbest_pso \\
        --study cmaes=studies/optimiser_robustness/cmaes \\
        --out studies/optimiser_robustness

Each ``--study NAME=DIR`` is a tilt-sweep output directory (``results.csv`` and ``runs/``)
of one optimiser; the runs of each robot and tilt are its repetitions (seeds).  Writes
``summary.csv`` and ``summary.md``: per optimiser, robot and tilt the runs, the valid runs,
the median, best and worst energy of the valid runs, the median / best ratio, and the median
number of evaluations until the swarm held its first valid design; with ``energy_refined_J``
in the results, the medians after gradient refinement too.  Partial studies are fine: the
table says how many runs it is built on.

``--grid`` writes ``grid.md`` too: one table with a row per robot and a column per tilt, each
cell ``valid/runs: median / best`` [J] (README's study table); the studies given are parts of
one study there (each cell from one of them), and with refined energies a second grid of
the refined medians and bests follows.
"""
from __future__ import annotations

import argparse
import csv
from pathlib import Path

from pkmjax.paper.summary import COLUMNS, markdown, summarise, tilt_grid


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.optimiser_study", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--study", action="append", required=True, metavar="NAME=DIR")
    p.add_argument("--out", required=True)
    p.add_argument("--robots", nargs="+", default=None, help="only these robots (I II III IV)")
    p.add_argument("--angles", nargs="+", type=float, default=None, help="only these tilts [deg]")
    p.add_argument("--repetitions", type=int, default=None,
                   help="only the first N repetitions of each cell (the same seeds in every study)")
    p.add_argument("--grid", action="store_true",
                   help="also write grid.md: robots x tilts, the studies taken as parts of one")
    a = p.parse_args(argv)
    studies = {}
    for s in a.study:
        if "=" not in s:
            raise ValueError(f"--study {s!r}: give NAME=DIR")
        k, v = s.split("=", 1)
        if not (Path(v) / "results.csv").exists():
            raise ValueError(f"--study {s!r}: {v}/results.csv does not exist")
        studies[k] = Path(v)
    rows = summarise(studies, a.robots, a.angles, a.repetitions)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "summary.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in COLUMNS})
    (out / "summary.md").write_text(markdown(rows))
    print(markdown(rows))
    if a.grid:
        grid = tilt_grid(rows)
        if any(r.get("median_refined_J") is not None for r in rows):
            grid += ("\nAfter gradient refinement (median / best of the refined valid runs):\n\n"
                     + tilt_grid(rows, "median_refined_J", "best_refined_J"))
        (out / "grid.md").write_text(grid)
        print(grid)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
