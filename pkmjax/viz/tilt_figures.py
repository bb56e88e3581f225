"""Figures of the tilt study from a sweep's output directory (the paper's Fig. 5, 6, 8, 9, 10)."""
from __future__ import annotations

import csv
import json
from pathlib import Path

# No matplotlib.use() here: the figures are written with savefig and closed, which works on
# any backend (headless machines fall back to Agg by themselves), and importing this module
# from a notebook must not switch the notebook's inline backend off.
import matplotlib.pyplot as plt
import numpy as np

from pkmjax import paper
from pkmjax.task.tasks import make_task
from pkmjax.viz.robot import draw_robot

MARKERS = {"I": "o", "II": "s", "III": "^", "IV": "D"}
COLORS = {"I": "C0", "II": "C1", "III": "C2", "IV": "C3"}


def load(out: Path):
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k in ("nominal_tilt_deg", "max_tilt_deg", "best_fitness", "energy_J", "max_cond",
                  "stress_ratio", "mass_kg", "valid_share", "wall_s"):
            r[k] = float(r[k]) if r[k] != "" else float("nan")  # a column not filled
        if r.get("energy_refined_J"):  # refined studies (refine_study, --refine)
            r["energy_refined_J"] = float(r["energy_refined_J"])
        r["valid"] = r["valid"] in ("True", "true", "1")
    return rows


ROBOT_ORDER = ["I", "II", "III", "IV"]


def _robots(rows):
    return sorted({r["robot"] for r in rows},
                  key=lambda k: ROBOT_ORDER.index(k) if k in ROBOT_ORDER else len(ROBOT_ORDER))


def plot_vs_tilt(rows, key, ylabel, ax=None, log=True):
    """One quantity of the valid runs against the nominal tilt (the paper's Fig. 9 and 10).

    The tilt axis is categorical: one slot per angle present in ``rows``, labelled with the
    angle in degrees, the robots side by side within a slot (as in the paper's figure), every
    valid repetition as a marker and each robot's median as a bar.  Any subset of angles (one
    angle included) thus gets an axis that holds exactly its data.

    Args:
      rows: results rows (:func:`load`).
      key: the column to plot (e.g. ``"energy_J"``).
      ylabel: the axis label, with unit.
      ax: an axes to draw into (default: a new figure).
      log: a logarithmic value axis when there is data to draw.

    Returns:
      The axes.
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    angles = sorted({r["nominal_tilt_deg"] for r in rows})
    slot = {a: i for i, a in enumerate(angles)}
    robots = _robots(rows)
    width = 0.8 / max(len(robots), 1)
    for i, rob in enumerate(robots):
        mine = [r for r in rows if r["robot"] == rob]
        label = f"{rob} {mine[0]['label']}"
        n_valid = sum(r["valid"] for r in mine)
        offset = (i - (len(robots) - 1) / 2) * width
        pts = np.array([(slot[r["nominal_tilt_deg"]] + offset, r[key]) for r in mine
                        if r["valid"]]).reshape(-1, 2)
        ax.scatter(pts[:, 0], pts[:, 1], marker=MARKERS.get(rob, "o"), color=COLORS.get(rob),
                   s=14, alpha=0.6, label=f"{label} ({n_valid}/{len(mine)} valid)")
        for a in angles:
            v = [r[key] for r in mine if r["valid"] and r["nominal_tilt_deg"] == a]
            if v:
                x0 = slot[a] + offset
                ax.plot([x0 - 0.4 * width, x0 + 0.4 * width], [np.median(v)] * 2,
                        color=COLORS.get(rob), lw=2.5)
    any_valid = any(r["valid"] and r[key] > 0 for r in rows)
    if log and any_valid:  # a log axis with no data point cannot be drawn
        ax.set_yscale("log")
    if not any_valid:
        ax.text(0.5, 0.5, "no valid run yet", transform=ax.transAxes, ha="center")
    ax.set_xticks(range(len(angles)), [f"{a:g}" for a in angles])
    ax.set_xlim(-0.5, len(angles) - 0.5)
    ax.set_xlabel("nominal tilt angle [deg] (bars: median of the valid runs)")
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", axis="y", alpha=0.3)
    ax.legend(fontsize=7)
    return ax


def _vs_tilt(rows, key, ylabel, path, log=True):
    ax = plot_vs_tilt(rows, key, ylabel, log=log)
    fig = ax.figure
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def fig9_refined(rows, path):
    """Energy of the valid runs against the tilt before and after gradient refinement: two
    panels (:func:`plot_vs_tilt` of ``energy_J`` and ``energy_refined_J``) on one energy axis.

    Args:
      rows: results rows with ``energy_refined_J`` (:func:`load` of a refined study).
      path: the image file to write.

    Returns:
      path.
    """
    if any(r["valid"] and not isinstance(r.get("energy_refined_J"), float) for r in rows):
        raise ValueError("fig9_refined: every valid run needs energy_refined_J (a refined study)")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, key, title in zip(axes, ("energy_J", "energy_refined_J"),
                              ("swarm optimum", "after gradient refinement")):
        plot_vs_tilt(rows, key, "energy E_grid [J]", ax=ax)
        ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def fig8(rows, path):
    fig, ax = plt.subplots(figsize=(6, 4))
    for rob in _robots(rows):
        pts = [(r["max_cond"], r["stress_ratio"]) for r in rows if r["robot"] == rob and r["valid"]]
        if pts:
            c, s = np.array(pts).T
            ax.scatter(c, s, marker=MARKERS.get(rob, "o"), color=COLORS.get(rob), label=rob)
    ax.set_xscale("log")
    ax.set_xlabel("max condition number of J")
    ax.set_ylabel("material stress / yield")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def fig6(out: Path, rows, path):
    """Histogram of log10 fitness: first vs last generation of one run (robot III if present)."""
    prefer = [r for r in rows if r["robot"] == "III"] or rows
    r = min(prefer, key=lambda r: r["best_fitness"])
    key = f"{r['robot']}_{float(r['nominal_tilt_deg']):g}_{int(r['repetition'])}"
    rec = json.loads((out / "runs" / f"{key}.json").read_text())
    first = np.log10(np.maximum(np.asarray(rec["fitness_first"], float), 1e-3))
    last = np.log10(np.maximum(np.asarray(rec["fitness_last"], float), 1e-3))
    fig, ax = plt.subplots(figsize=(6, 4))
    bins = np.arange(-1, 13.5, 0.5)
    ax.hist([last, first], bins=bins, stacked=True, color=["C0", "C2"],
            label=["last generation", "first generation"])
    ax.set_xlabel("log10 fitness (valid < 3; each decade above is one constraint stage)")
    ax.set_ylabel("particles")
    ax.set_title(f"robot {r['robot']} ({r['label']}), tilt {r['nominal_tilt_deg']:g} deg", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def fig5(out: Path, rows, settings, path):
    """Each robot's best design (lowest fitness over the study) drawn at the trajectory start."""
    robots = _robots(rows)
    fig = plt.figure(figsize=(5 * min(len(robots), 2), 4.5 * ((len(robots) + 1) // 2)))
    for i, rob in enumerate(robots):
        r = min((r for r in rows if r["robot"] == rob), key=lambda r: r["best_fitness"])
        key = f"{rob}_{float(r['nominal_tilt_deg']):g}_{int(r['repetition'])}"
        rec = json.loads((out / "runs" / f"{key}.json").read_text())
        robot = paper.robot_from_vector(rob, np.asarray(rec["u"]), settings["scenario"])
        task = make_task(float(r["nominal_tilt_deg"]), settings["scenario"], ts=settings["ts"])
        ax = fig.add_subplot((len(robots) + 1) // 2, min(len(robots), 2), i + 1, projection="3d")
        state = "valid" if r["valid"] else f"stage {r['stage']}"
        draw_robot(ax, robot, np.asarray(rec["q_start"]), np.asarray(task.x[0]), task.x,
                   color=COLORS.get(rob, "C0"),
                   title=f"{rob} {r['label']}: {state}, E = {r['energy_J']:.3g} J, tilt {r['nominal_tilt_deg']:g}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def make_all(out, settings):
    out = Path(out)
    rows = load(out)
    return [
        _vs_tilt(rows, "energy_J", "energy E_grid [J]", out / "fig9_energy_vs_tilt.png"),
        _vs_tilt(rows, "max_cond", "max condition number of J", out / "fig10_condition_vs_tilt.png"),
        fig8(rows, out / "fig8_stress_vs_condition.png"),
        fig6(out, rows, out / "fig6_fitness_histogram.png"),
        fig5(out, rows, settings, out / "fig5_best_designs.png"),
    ]
