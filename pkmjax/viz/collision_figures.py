"""Figures of a design's collision model (``experiments.collision_figures``): the design
drawn with its capsules at the sample where two bodies come closest (that pair in red), and
the smallest gap between any two checked bodies over the trajectory."""
from __future__ import annotations

from pathlib import Path

import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

from pkmjax.collision import capsules as C
from pkmjax.synthesis.problem import Problem
from pkmjax.viz.robot import draw_capsules, draw_robot

__all__ = ["collision_figures"]


def collision_figures(space, task, u, out: Path, stem: str, title: str = ""):
    """The two figures for design u (n,) of ``space`` (with a collision model) on ``task``;
    returns (paths, smallest gap in m, the closest pair's names)."""

    # the joint trajectory from the ladder without the collision stages: a colliding design
    # stops at them, and its whole trajectory is what the figures show
    problem = Problem(space.replace(collision=None), task)
    rep = problem.evaluate(np.asarray(u, float), with_trajectory=True)
    robot = space.to_robot(jnp.asarray(u, jnp.float64))
    geom = C.collision_geometry(space)
    q = rep.q
    n_ok = int(rep.diagnostics.first_failure)
    if n_ok == 0:  # the trajectory did not run (the design failed at the corners)
        q, n_ok = np.asarray(rep.diagnostics.q_start)[None], 1
    gaps = np.asarray(C.pair_gaps(geom, robot, jnp.asarray(q[:n_ok])))  # (pairs, N)
    k_pair, k_t = np.unravel_index(np.argmin(gaps), gaps.shape)
    names = (geom.names[geom.pair_a[k_pair]], geom.names[geom.pair_b[k_pair]])
    out.mkdir(parents=True, exist_ok=True)

    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d")
    x = np.asarray(task.x)[k_t] if len(q) > 1 else np.asarray(task.corners)[0]
    draw_robot(ax, robot, q[k_t], x, trajectory=np.asarray(task.x), color="0.6")
    draw_capsules(ax, geom, robot, q[k_t], highlight=k_pair)
    ax.set_title(f"{title}\nclosest: {names[0]} / {names[1]}, gap "
                 f"{gaps[k_pair, k_t] * 1e3:.1f} mm (t = {k_t * float(task.dt):.2f} s)",
                 fontsize=9)
    p1 = out / f"{stem}_capsules.png"
    fig.savefig(p1, dpi=120, bbox_inches="tight")
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 3.2))
    t = np.arange(gaps.shape[1]) * float(task.dt)
    ax.plot(t, gaps.min(0) * 1e3, "-", color="C0", lw=1)
    ax.axhline(0.0, color="C3", lw=0.8)
    ax.set_xlabel("time along the trajectory [s]")
    ax.set_ylabel("smallest gap between bodies [mm]")
    ax.set_title(f"{title}: smallest gap {gaps.min() * 1e3:.1f} mm", fontsize=9)
    ax.grid(alpha=0.3)
    p2 = out / f"{stem}_gap.png"
    fig.savefig(p2, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return (p1, p2), float(gaps.min()), names
