"""Singularity crossings of a tilt-sweep study's valid best designs: the sign of det(J^-1)
along each run's trajectory (its study's sample time).  A platform that passes a parallel
singularity between two samples changes the sign of det(J^-1) there without a large
condition number at either; the ladder rejects such designs (stage 28,
``singularity_crossing``), so this audit is for studies computed before it did.

    python -m experiments.singularity_audit studies/paper_tilt_sweep/parts/tilt_0_30 \\
        --out results/singularity_audit.csv

Writes one row per valid run: robot, tilt, repetition, stage, energy, the largest condition
number at the samples, and the number of sign changes of det(J^-1) with the first sample
pair where one occurs.
"""
from __future__ import annotations

import argparse
import csv
import os
from pathlib import Path

from pkmjax.backend.compile import init_jax
from pkmjax.io.cli import run_command


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.singularity_audit",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("study", help="a tilt sweep's output directory (results.csv, runs/)")
    p.add_argument("--robots", nargs="*", default=None)
    p.add_argument("--tilts", nargs="*", type=float, default=None)
    p.add_argument("--out", default="results/singularity_audit.csv")
    p.add_argument("--cache-dir", default=os.environ.get("PKMJAX_CACHE", "~/.cache/pkmjax/jax"))
    a = p.parse_args(argv)
    init_jax(a.cache_dir)
    import jax
    import jax.numpy as jnp
    import numpy as np

    from pkmjax.io.study import read_results
    from pkmjax.kinematics import closure as K
    from pkmjax.paper.run_files import load_run
    from pkmjax.synthesis.problem import Problem

    study = Path(a.study)
    rows = [r for r in read_results(study / "results.csv") if r["valid"] == "True"
            and (a.robots is None or r["robot"] in a.robots)
            and (a.tilts is None or float(r["nominal_tilt_deg"]) in a.tilts)]
    if not rows:
        raise SystemExit(f"{study}: no valid runs of the robots and tilts asked for")
    problems, out = {}, []
    for r in rows:
        tilt = float(r["nominal_tilt_deg"])
        run = study / "runs" / f"{r['robot']}_{tilt:g}_{r['repetition']}.json"
        d = load_run(run)
        key = (r["robot"], tilt)
        if key not in problems:
            problems[key] = Problem(d.space, d.task)
        rep = problems[key].evaluate(np.asarray(d.u), with_trajectory=True)
        robot = d.space.to_robot(jnp.asarray(d.u))
        inv = jax.jit(jax.vmap(lambda q, x: K.inverse_jacobian(robot, q, x)))
        det = np.asarray(jnp.linalg.det(inv(jnp.asarray(rep.q), d.task.x)))
        changes = np.nonzero(np.diff(np.sign(det)) != 0)[0]
        out.append(dict(robot=r["robot"], tilt_deg=tilt, repetition=r["repetition"],
                        stage=rep.stage, energy_J=rep.objectives["energy"],
                        max_cond=rep.objectives["condition"], det_sign_changes=len(changes),
                        first_change_after_sample=int(changes[0]) if len(changes) else ""))
        print(", ".join(f"{k} {v}" for k, v in out[-1].items()), flush=True)
    dest = Path(a.out)
    dest.parent.mkdir(parents=True, exist_ok=True)
    with open(dest, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(out[0]))
        w.writeheader()
        w.writerows(out)
    crossing = sum(o["det_sign_changes"] > 0 for o in out)
    print(f"{crossing} of {len(out)} valid designs cross a singularity between samples; "
          f"wrote {dest}")
    return 0


if __name__ == "__main__":
    run_command(main)
