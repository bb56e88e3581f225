"""Summaries of tilt-sweep studies (``experiments.optimiser_study``): per robot and tilt, the
share of valid runs, the median and best energy and how many evaluations the first valid
design took, over every study given (e.g. one per optimiser)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pkmjax.io.study import read_results
from pkmjax.paper.sweep import ROBOT_KEYS
from pkmjax.synthesis.types import VALID_BELOW

__all__ = ["COLUMNS", "evaluations_to_first_valid", "summarise", "markdown", "tilt_grid"]

# the columns of a summary row
COLUMNS = ["optimiser", "robot", "tilt_deg", "runs", "valid_runs", "median_J", "best_J",
           "worst_J", "median_over_best", "median_evals_to_first_valid", "median_refined_J",
           "best_refined_J"]


def evaluations_to_first_valid(record: dict, particles: int):
    """Evaluations until the best-so-far fitness first fell below 1e3 (None if never)."""
    h = np.asarray(record["history_best"])
    hit = np.nonzero(h < VALID_BELOW)[0]
    return None if hit.size == 0 else int((hit[0] + 1) * particles)


def summarise(studies: dict[str, Path], robots=None, angles=None, repetitions=None) -> list[dict]:
    """The table's rows, per study, robot and tilt; only the given robots, nominal tilts [deg]
    and the first ``repetitions`` repetitions when given (e.g. to compare on the same seeds)."""
    out = []
    for name, d in studies.items():
        settings = json.loads((d / "study.json").read_text())
        # the designs evaluated per generation (every swarm's)
        P = settings["particles"] * settings.get("swarms", 1)
        rows = [r for r in read_results(d / "results.csv")
                if (robots is None or r["robot"] in robots)
                and (angles is None or float(r["nominal_tilt_deg"]) in angles)
                and (repetitions is None or int(r["repetition"]) < repetitions)]
        groups = {}
        for r in rows:
            groups.setdefault((r["robot"], float(r["nominal_tilt_deg"])), []).append(r)
        for (robot, tilt), rs in sorted(groups.items(),
                                        key=lambda kv: (ROBOT_KEYS.index(kv[0][0]),
                                                        kv[0][1])):
            valid = [r for r in rs if r["valid"] in ("True", "true", "1")]
            e = np.array([float(r["energy_J"]) for r in valid])
            evals = []
            for r in rs:
                key = f"{robot}_{tilt:g}_{int(r['repetition'])}"
                rec = json.loads((d / "runs" / f"{key}.json").read_text())
                evals.append(evaluations_to_first_valid(rec, P))
            hit = [v for v in evals if v is not None]
            refined = np.array([float(r["energy_refined_J"]) for r in valid
                                if r.get("energy_refined_J") not in (None, "")])
            row = dict(optimiser=name, robot=robot, tilt_deg=tilt, runs=len(rs),
                       valid_runs=len(valid))
            if e.size:
                row.update(median_J=float(np.median(e)), best_J=float(e.min()),
                           worst_J=float(e.max()),
                           median_over_best=float(np.median(e) / e.min()))
            if hit:
                row["median_evals_to_first_valid"] = float(np.median(hit))
            if refined.size:
                row.update(median_refined_J=float(np.median(refined)),
                           best_refined_J=float(refined.min()))
            out.append(row)
    return out


def markdown(rows: list[dict]) -> str:
    def fmt(v, digits=4):
        if v is None or v == "":
            return "-"
        return f"{v:.{digits}g}" if isinstance(v, float) else str(v)
    head = ("| optimiser | robot | tilt | valid / runs | median E [J] | best | worst | "
            "median / best | evals to first valid | median refined | best refined |")
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        lines.append(f"| {r['optimiser']} | {r['robot']} | {r['tilt_deg']:g} | "
                     f"{r['valid_runs']} / {r['runs']} | {fmt(r.get('median_J'))} | "
                     f"{fmt(r.get('best_J'))} | {fmt(r.get('worst_J'))} | "
                     f"{fmt(r.get('median_over_best'), 3)} | "
                     f"{fmt(r.get('median_evals_to_first_valid'))} | "
                     f"{fmt(r.get('median_refined_J'))} | {fmt(r.get('best_refined_J'))} |")
    return "\n".join(lines) + "\n"


def tilt_grid(rows: list[dict], median="median_J", best="best_J") -> str:
    """Markdown grid of summary rows: a row per robot, a column per tilt, cells
    ``valid/runs: median / best`` (``-`` where no run is valid, empty where none ran).  The
    rows may come from several studies holding different cells (the parts of one study);
    a cell in two of them is an error."""
    cells = {}
    for r in rows:
        key = (r["robot"], r["tilt_deg"])
        if key in cells:
            raise ValueError(f"robot {key[0]} at tilt {key[1]:g} appears in two studies "
                             f"({cells[key]['optimiser']}, {r['optimiser']}): a grid shows one")
        cells[key] = r
    robots = sorted({k[0] for k in cells}, key=ROBOT_KEYS.index)
    tilts = sorted({k[1] for k in cells})
    lines = ["| robot | " + " | ".join(f"{t:g}" for t in tilts) + " |",
             "|---|" + "---|" * len(tilts)]
    for rob in robots:
        out = []
        for t in tilts:
            r = cells.get((rob, t))
            if r is None:
                out.append("")
            elif r.get(median) is None:
                out.append(f"{r['valid_runs']}/{r['runs']}: -")
            else:
                out.append(f"{r['valid_runs']}/{r['runs']}: {r[median]:.1f} / {r[best]:.1f}")
        lines.append(f"| {rob} | " + " | ".join(out) + " |")
    return "\n".join(lines) + "\n"
