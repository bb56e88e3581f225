"""Pareto studies of several seeds against the single-objective study of the same cells.

    python -m experiments.pareto_compare studies/pareto/energy_mass \\
        studies/pareto/energy_mass_seeds/seed1 studies/pareto/energy_mass_seeds/seed2 \\
        --pso studies/paper_tilt_sweep --out studies/pareto/energy_mass_seeds/comparison.md

For every robot and tilt the studies share (``experiments.pareto`` output directories, one
seed each): the single-objective study's median energy of its valid runs, and per seed the
front's number of valid points, its energy end, mass end, hypervolume (last generation) and
wall time; then the median energy end over the seeds against the PSO median, and the size
of the union front (the non-dominated valid points of all seeds together).
"""
from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import numpy as np

from pkmjax.io.study import read_results


def non_dominated(points: np.ndarray) -> np.ndarray:
    """Mask of the non-dominated rows of ``points`` (k, 2), minimised, duplicates kept once."""
    keep = np.ones(len(points), bool)
    for i, p in enumerate(points):
        dominated = np.all(points <= p, axis=1) & np.any(points < p, axis=1)
        same = np.all(points == p, axis=1) & (np.arange(len(points)) < i)
        keep[i] = not (dominated.any() or same.any())
    return keep


def cells(study: Path):
    """(robot, tilt) -> dict of the run: points (k, 2), hv, wall_s."""
    objectives = json.loads((study / "study.json").read_text())["objectives"]
    out = {}
    hist = read_results(study / "history.csv")
    for path in sorted((study / "runs").glob("*.json")):
        rec = json.loads(path.read_text())
        key = (rec["robot"], float(rec["tilt"]))
        pts = np.array([[r[o] for o in objectives] for r in rec["front"]], float).reshape(-1, 2)
        h = [r for r in hist if r["robot"] == key[0] and float(r["tilt_deg"]) == key[1]]
        out[key] = dict(points=pts, hv=float(h[-1]["hypervolume"]) if h else float("nan"),
                        wall_s=float(rec["wall_s"]))
    return objectives, out


def pso_medians(study: Path):
    rows = [r for r in read_results(study / "results.csv") if r["valid"] == "True"]
    med = {}
    for r in rows:
        med.setdefault((r["robot"], float(r["nominal_tilt_deg"])), []).append(float(r["energy_J"]))
    return {k: (statistics.median(v), len(v)) for k, v in med.items()}


def compare(studies, pso: Path) -> str:
    runs = [cells(Path(s)) for s in studies]
    objectives = runs[0][0]
    if objectives[0] != "energy":
        raise SystemExit(f"the first objective must be the energy, got {objectives}")
    med = pso_medians(pso)
    keys = sorted(set.intersection(*(set(c) for _, c in runs)))
    lines = [f"Seeds: {', '.join(str(s) for s in studies)}; single-objective study: {pso}.", "",
             "| robot | tilt | PSO median energy (valid runs) | per seed: points, energy end, "
             f"{objectives[1]} end, HV, wall | median energy end / PSO median | "
             "union front points |", "|---|---|---|---|---|---|"]
    within = 0
    for key in keys:
        per, ends, union = [], [], []
        for _, c in runs:
            r = c[key]
            pts = r["points"]
            union.append(pts)
            if len(pts):
                e, m = pts[:, 0].min(), pts[:, 1].min()
                ends.append(e)
                per.append(f"{len(pts)}, {e:.1f} J, {m:.2f}, {r['hv']:.3f}, {r['wall_s']:.0f} s")
            else:
                per.append("0 valid")
        allp = np.concatenate(union) if union else np.zeros((0, 2))
        n_union = int(non_dominated(allp).sum()) if len(allp) else 0
        m, n = med.get(key, (float("nan"), 0))
        ratio = statistics.median(ends) / m if ends and n else float("nan")
        within += bool(ratio <= 1.05)
        lines.append(f"| {key[0]} | {key[1]:g} | {m:.1f} J ({n}) | {'; '.join(per)} | "
                     f"{ratio:.3f} | {n_union} |")
    lines += ["", f"Median energy end within 5 % of the PSO median (or below it): "
                  f"{within} of {len(keys)} cells."]
    return "\n".join(lines) + "\n"


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.pareto_compare", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("studies", nargs="+", help="experiments.pareto output directories")
    p.add_argument("--pso", default="studies/paper_tilt_sweep",
                   help="the single-objective study (results.csv)")
    p.add_argument("--out", default=None, help="write the table to this markdown file")
    a = p.parse_args(argv)
    text = compare(a.studies, Path(a.pso))
    print(text)
    if a.out:
        Path(a.out).write_text(text)


if __name__ == "__main__":
    main()
