"""Figures of a structural study (:mod:`experiments.structures`): the ranking of the valid
structures and their best designs drawn at the start pose."""
from __future__ import annotations

import json
from pathlib import Path

import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

from pkmjax.structures.family import family_design
from pkmjax.viz.robot import draw_robot

__all__ = ["ranking_figure", "best_designs_figure"]


def _valid(rows):
    return [r for r in rows if str(r.get("valid")) == "True"]


def ranking_figure(out: Path, rows, top: int = 25) -> Path:
    """``out/ranking.png``: the best fitness of the ``top`` valid structures (bars, best at
    the top, coloured by leg length) and how many structures each screening reason
    discarded."""
    valid = _valid(rows)[:top]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, max(3.0, 0.28 * len(valid) + 1.5)),
                                 gridspec_kw=dict(width_ratios=(3, 1)))
    if valid:
        f = np.array([float(r["fitness"]) for r in valid])
        colors = [f"C{int(r['joints']) % 10}" for r in valid]
        y = np.arange(len(valid))[::-1]
        ax.barh(y, f, color=colors)
        ax.set_yticks(y, [r["name"] for r in valid], fontsize=6)
        ax.set_xlabel("best fitness (the objective; below 1e3: valid)")
        ax.set_title(f"{len(_valid(rows))} valid of {len(rows)} structures (top {len(valid)})",
                     fontsize=9)
    else:
        ax.text(0.5, 0.5, "no valid structure", ha="center", transform=ax.transAxes)
    reasons = {}
    for r in rows:
        key = "kept" if r["screened"] == "kept" else r["screen_stage"]
        reasons[key] = reasons.get(key, 0) + 1
    names = sorted(reasons, key=reasons.get)
    bx.barh(range(len(names)), [reasons[k] for k in names], color="0.5")
    bx.set_yticks(range(len(names)), names, fontsize=7)
    bx.set_xlabel("structures")
    bx.set_title("screening", fontsize=9)
    fig.tight_layout()
    path = Path(out) / "ranking.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def best_designs_figure(out: Path, rows, problems, k: int = 3) -> Path:
    """``out/best_designs.png``: the ``k`` best valid structures' designs at the start pose
    (legs from the joint values of the run; the platform drawn at the task's first pose),
    with the task's path.  ``problems``: leg length -> the study's family problem."""
    valid = _valid(rows)[:k]
    fig = plt.figure(figsize=(4.2 * max(len(valid), 1), 4.2))
    for i, r in enumerate(valid):
        problem = problems[int(r["joints"])]
        u = jnp.asarray(json.loads(r["u"]))
        robot = problem.space.to_robot(family_design(problem.space, r["name"], u))
        ax = fig.add_subplot(1, len(valid), i + 1, projection="3d")
        x = np.asarray(problem.task.x)
        draw_robot(ax, robot, jnp.asarray(json.loads(r["q_start"])), x[0], trajectory=x,
                   title=f"{i + 1}. {r['short_name']} {r['base']}/{r['platform']}\n"
                         f"{float(r['energy_J']):.3g} J, {float(r['mass_kg']):.3g} kg")
    if not valid:
        fig.text(0.5, 0.5, "no valid structure", ha="center")
    fig.tight_layout()
    path = Path(out) / "best_designs.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
