"""Figures of a Pareto study (``experiments.pareto``): the robots' fronts overlaid per tilt,
and each run's extreme designs and knee point drawn at the trajectory start."""
from __future__ import annotations

import json
from itertools import combinations
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from pkmjax.optim.pareto import knee_index
from pkmjax.synthesis.objectives import OBJECTIVES
from pkmjax.viz.robot import draw_robot


def _runs(out: Path):
    return [json.loads(p.read_text()) for p in sorted((out / "runs").glob("*.json"))]


def _axis_label(name):
    return f"{name} [{OBJECTIVES[name].unit}]"


def front_figure(runs, tilt, path: Path) -> Path:
    """The fronts of every robot at one tilt (the 2-D projections of a 3-D front)."""
    names = runs[0]["objectives"]
    pairs = list(combinations(range(len(names)), 2))
    fig, axes = plt.subplots(1, len(pairs), figsize=(5.2 * len(pairs), 4.2), squeeze=False)
    for ax, (i, j) in zip(axes[0], pairs):
        for c, rec in enumerate(runs):
            pts = np.asarray([[r[names[i]], r[names[j]]] for r in rec["front"]])
            if len(pts) == 0:
                continue
            pts = pts[np.argsort(pts[:, 0])]
            ax.plot(pts[:, 0], pts[:, 1], "o-" if len(names) == 2 else "o", ms=3, lw=1,
                    color=f"C{c}", label=f"{rec['robot']} ({len(pts)})")
        ax.set_xlabel(_axis_label(names[i]))
        ax.set_ylabel(_axis_label(names[j]))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    where = "its task" if tilt is None else f"tilt {tilt:g} deg"
    fig.suptitle(f"valid Pareto fronts, {where}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def designs_figure(rec, prob, path: Path) -> Path | None:
    """A run's extreme designs (best in each objective) and its knee point, drawn."""
    front, names = rec["front"], rec["objectives"]
    if not front:
        return None
    values = np.asarray([[r[n] for n in names] for r in front])
    picks = {f"min {n}": int(np.argmin(values[:, k])) for k, n in enumerate(names)}
    picks["knee"] = knee_index(values)
    u_keys = sorted((k for k in front[0] if k.startswith("u") and k[1:].isdigit()),
                    key=lambda k: int(k[1:]))
    x = np.asarray(prob.task.x)
    fig = plt.figure(figsize=(4.6 * len(picks), 4.4))
    for c, (what, i) in enumerate(picks.items()):
        u = np.asarray([front[i][k] for k in u_keys])
        robot = prob.space.to_robot(u)
        ax = fig.add_subplot(1, len(picks), c + 1, projection="3d")
        title = f"{what}: " + ", ".join(f"{n} {front[i][n]:.3g}" for n in names)
        draw_robot(ax, robot, np.asarray(rec["q_start"][i]), x[0], x, color=f"C{c}",
                   title=title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def make_all(out, todo):
    """Every figure of the study in ``out``; ``todo``: [(robot, tilt, Problem)]."""
    out = Path(out)
    runs = _runs(out)
    problems = {(r, t): p for r, t, p in todo}
    paths = []
    for tilt in dict.fromkeys(r["tilt"] for r in runs):
        sel = [r for r in runs if r["tilt"] == tilt]
        name = "task" if tilt is None else f"{tilt:g}"
        paths.append(front_figure(sel, tilt, out / f"front_tilt{name}.png"))
        for rec in sel:
            prob = problems.get((rec["robot"], tilt))
            if prob is not None:
                p = designs_figure(rec, prob, out / f"designs_{rec['robot']}_tilt{name}.png")
                if p is not None:
                    paths.append(p)
    return paths
