"""Figures of a design's collision model: the design drawn with its capsules at the sample
where two bodies come closest (that pair in red), and the smallest gap between any two
checked bodies over the trajectory.

    python -m experiments.collision_figures studies/paper_tilt_sweep/parts/tilt_0_30/runs/III_30_0.json \
        --out studies/collision/figures

The run file is a tilt sweep's (``row.robot``, ``row.nominal_tilt_deg``; the study's
``study.json`` beside ``runs/`` gives the scenario and the sample time).  Writes
``<folders>_<run>_capsules.png`` and ``<folders>_<run>_gap.png`` (the two folders above
``runs/`` name the study).
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from experiments.study_io import init_jax, run_command


def collision_figures(space, task, u, out: Path, stem: str, title: str = ""):
    """The two figures for design u (n,) of ``space`` (with a collision model) on ``task``;
    returns (paths, smallest gap in m, the closest pair's names)."""
    import jax.numpy as jnp
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pkmjax.collision import capsules as C
    from pkmjax.synthesis.problem import Problem
    from pkmjax.viz.robot import draw_capsules, draw_robot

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


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", help="run files (runs/*.json) of a tilt sweep")
    p.add_argument("--out", default="results/collision_figures")
    p.add_argument("--cache-dir", default=os.environ.get("PKMJAX_CACHE", "~/.cache/pkmjax/jax"))
    a = p.parse_args(argv)
    init_jax(a.cache_dir)
    from pkmjax import paper
    from pkmjax.task.tasks import make_task

    for run in map(Path, a.runs):
        if not run.exists():
            raise ValueError(f"{run}: no such run file")
        rec = json.loads(run.read_text())
        study = run.parent.parent / "study.json"
        st = json.loads(study.read_text()) if study.exists() else {}
        robot, tilt = rec["row"]["robot"], float(rec["row"]["nominal_tilt_deg"])
        scenario = st.get("scenario", "paper")
        space = paper.design_space(robot, scenario, collision=True)
        task = make_task(tilt, scenario, ts=st.get("ts", 0.01))
        stem = "_".join(run.parts[-4:-2] + (run.stem,))  # study folders and run: unique
        paths, gap, names = collision_figures(space, task, rec["u"], Path(a.out), stem,
                                              f"robot {robot} ({space.label}), tilt {tilt:g} deg")
        print(f"{run.stem}: smallest gap {gap * 1e3:.1f} mm ({names[0]} / {names[1]}) -> "
              f"{', '.join(map(str, paths))}", flush=True)
    return 0


if __name__ == "__main__":
    run_command(main)
