"""Which designs of a finished tilt sweep self-collide: every run's best design evaluated
again with the collision stages on (:mod:`pkmjax.collision.capsules`, default model: capsules of the
tubes' radius along the links, base and platform rings).

    python -m experiments.collision_audit studies/paper_tilt_sweep/parts/tilt_0_30 \
        --out studies/collision/audit_tilt_0_30

Writes ``audit.csv``: one row per run (robot, tilt, repetition, energy without collision
stages, the stage with them -- 0: still valid, ``self_collision_corners``: the capsules
overlap at a corner of the cube, ``self_collision_trajectory``: along the path -- the
collision distance of the valid ones) and prints a table per robot.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
from pathlib import Path

import numpy as np

from pkmjax.backend.compile import init_jax
from pkmjax.io.cli import run_command


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("study", help="a tilt sweep's output directory (runs/*.json)")
    p.add_argument("--out", default=None, help="output directory (default: STUDY/collision)")
    p.add_argument("--no-plates", action="store_true",
                   help="legs only: leave the base and platform rings out of the model")
    p.add_argument("--cache-dir", default=os.environ.get("PKMJAX_CACHE", "~/.cache/pkmjax/jax"))
    a = p.parse_args(argv)
    study = Path(a.study)
    runs = sorted((study / "runs").glob("*.json"))
    if not runs:
        raise ValueError(f"{study}: no run files (runs/*.json)")
    out = Path(a.out) if a.out else study / "collision"
    out.mkdir(parents=True, exist_ok=True)

    init_jax(a.cache_dir)
    from pkmjax import paper
    from pkmjax.collision.capsules import CollisionModel
    from pkmjax.synthesis.fitness import make_fitness
    from pkmjax.synthesis.ladder import STAGE_NAMES
    from pkmjax.task.tasks import make_task

    settings = json.loads((study / "study.json").read_text()) \
        if (study / "study.json").exists() else {}
    scenario, ts = settings.get("scenario", "paper"), settings.get("ts", 0.01)
    records = [json.loads(r.read_text()) for r in runs]
    groups = {}
    for rec in records:
        row = rec["row"]
        groups.setdefault((row["robot"], float(row["nominal_tilt_deg"])), []).append(rec)
    rows = []
    for (robot, tilt), recs in sorted(groups.items()):
        model = CollisionModel(plates=not a.no_plates)
        fitness = make_fitness(paper.design_space(robot, scenario, collision=model), None,
                               scenario)
        task = make_task(tilt, scenario, ts=ts)
        u = np.asarray([r["u"] for r in recs])
        _, diag = fitness(u, task)
        for k, rec in enumerate(recs):
            row, stage = rec["row"], int(diag.stage[k])
            rows.append(dict(robot=robot, nominal_tilt_deg=tilt,
                             repetition=int(row["repetition"]),
                             valid_without=str(row["valid"]) == "True",
                             energy_without_J=float(row["energy_J"]), stage_with=stage,
                             stage_name="valid" if stage == 0 else STAGE_NAMES[stage - 1],
                             collision_distance_m=float(diag.collision_distance[k])
                             if stage == 0 else ""))
        print(f"robot {robot} tilt {tilt:g}: " + ", ".join(
            r["stage_name"] for r in rows[-len(recs):]), flush=True)
    with open(out / "audit.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print("\nvalid designs without collision stages that self-collide:")
    for robot in sorted({r["robot"] for r in rows}):
        mine = [r for r in rows if r["robot"] == robot and r["valid_without"]]
        hit = [r for r in mine if r["stage_name"].startswith("self_collision")]
        corner = sum(r["stage_name"] == "self_collision_corners" for r in hit)
        print(f"  robot {robot}: {len(hit)}/{len(mine)} ({corner} at a corner, "
              f"{len(hit) - corner} along the trajectory)")
    print(f"wrote {out / 'audit.csv'}")
    return 0


if __name__ == "__main__":
    run_command(main)
