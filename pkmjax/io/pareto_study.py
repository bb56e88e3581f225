"""Files of a Pareto study (``experiments.pareto``): a run's key, the rows of its valid front
(objectives, normalised and physical design), and the study's pareto.csv and history.csv
collected from its run files."""
from __future__ import annotations

import json
from pathlib import Path

import jax
import numpy as np

from pkmjax.io.study import read_results, write_results
from pkmjax.synthesis.objectives import OBJECTIVES

__all__ = ["run_key", "front_rows", "collect"]


def run_key(robot, tilt):
    return f"{robot}_{'task' if tilt is None else f'{float(tilt):g}'}"


def front_rows(robot, tilt, prob, res, optimiser):
    """pareto.csv rows of a run's valid front, sorted by the first objective."""

    arch = jax.tree.map(np.asarray, res.archive)
    idx = np.flatnonzero(arch.mask & (arch.v <= 0))
    rows = []
    for i in idx:
        diag = jax.tree.map(lambda a: a[i], arch.aux)
        row = dict(robot=robot, label=prob.space.label, tilt_deg="" if tilt is None else tilt,
                   optimiser=optimiser, stage=int(diag.stage), fitness=float(diag.fitness))
        row.update({n: float(o.value(diag)) for n, o in OBJECTIVES.items()})
        row.update({f"u{j}": float(v) for j, v in enumerate(arch.x[i])})
        row.update({k: float(v) for k, v in prob.space.physical(arch.x[i]).items()})
        row["_q_start"] = np.asarray(diag.q_start).tolist()  # for the drawings, not the CSV
        rows.append(row)
    first = prob.objective_names[0]
    return sorted(rows, key=lambda r: r[first])


def collect(out: Path):
    """pareto.csv and history.csv from the finished runs."""
    front, hist = [], []
    for p in sorted((out / "runs").glob("*.json")):
        rec = json.loads(p.read_text())
        front += rec["front"]
        hist += rec["history"]
    fields = list(dict.fromkeys(k for r in front for k in r))
    write_results(out / "pareto.csv", front, fields)
    write_results(out / "history.csv", hist, list(hist[0]) if hist else ["robot"])
    return read_results(out / "pareto.csv")
