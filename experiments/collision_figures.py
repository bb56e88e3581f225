"""Figures of a design's collision model: the design drawn with its capsules at the sample
where two bodies come closest (that pair in red), and the smallest gap between any two
checked bodies over the trajectory.

    python -m experiments.collision_figures studies/paper_tilt_sweep/parts/tilt_0_30/runs/III_30_0.json \
        --out studies/collision/figures
    python -m experiments.collision_figures studies/mobility/examples/4-RRRRR/runs/rep_0.json \
        --space examples/4-RRRRR.toml

The run file is a tilt sweep's (``row.robot``, ``row.nominal_tilt_deg``; the study's
``study.json`` beside ``runs/`` gives the scenario and the sample time) or, with
``--space``, a synthesis run's of any mobility class (``experiments.synthesise``).  A space
without a collision model is drawn with the default one (self-collision, the tubes'
radius).  Writes ``<folders>_<run>_capsules.png`` and ``<folders>_<run>_gap.png`` (the two
folders above ``runs/`` name the study).
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

from pkmjax.backend.compile import init_jax
from pkmjax.io.cli import run_command
from pkmjax.viz.collision_figures import collision_figures


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", help="run files (runs/*.json) of a tilt sweep, or of "
                                           "a synthesis with --space")
    p.add_argument("--space", default=None, metavar="FILE",
                   help="the synthesis file (TOML/JSON) the runs were made from")
    p.add_argument("--out", default="results/collision_figures")
    p.add_argument("--cache-dir", default=os.environ.get("PKMJAX_CACHE", "~/.cache/pkmjax/jax"))
    a = p.parse_args(argv)
    init_jax(a.cache_dir)
    from pkmjax.collision.capsules import CollisionModel
    from pkmjax.paper.run_files import load_run

    for run in map(Path, a.runs):
        d = load_run(run, a.space and Path(a.space))
        space = d.space if d.space.collision is not None else d.space.replace(
            collision=CollisionModel())
        stem = "_".join(run.parts[-4:-2] + (run.stem,))  # study folders and run: unique
        paths, gap, names = collision_figures(space, d.task, d.u, Path(a.out), stem, d.what)
        print(f"{run.stem}: smallest gap {gap * 1e3:.1f} mm ({names[0]} / {names[1]}) -> "
              f"{', '.join(map(str, paths))}", flush=True)
    return 0


if __name__ == "__main__":
    run_command(main)
