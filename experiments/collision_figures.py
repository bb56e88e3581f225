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

from pkmjax.backend.compile import init_jax
from pkmjax.io.cli import run_command
from pkmjax.viz.collision_figures import collision_figures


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
