"""Tracking in MuJoCo beside the condition number, for the designs of a tilt sweep.

    python -m experiments.simulation_study studies/paper_tilt_sweep \
        --out studies/paper_tilt_sweep/simulation

For every robot and tilt of the study, its best valid design (lowest energy) and its
valid design with the largest condition number: the export with the default joint housings
(:func:`pkmjax.io.design_export.exported_design`) simulated at ``--dt`` with the model's
controller from the run's start configuration (:mod:`pkmjax.io.simulate`).  Appends one row
per design to ``simulation.csv`` as it goes (a rerun skips the designs done) and draws
``tracking_vs_condition.png``.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import time
import warnings
from pathlib import Path

import numpy as np

from pkmjax.backend.compile import init_jax
from pkmjax.io.cli import run_command

FIELDS = ["robot", "nominal_tilt_deg", "repetition", "selected", "energy_J", "max_cond",
          "condition", "position_mm", "rotation_deg", "loop_residual", "force_deviation",
          "within_tolerances", "dt", "wall_s", "note"]


def select(study: Path, tilts=None) -> list[tuple[str, dict]]:
    """(selection, results row) of the best and the worst-conditioned valid run of every
    robot and tilt (of ``tilts``, deg, default all)."""
    rows = [r for r in csv.DictReader(open(study / "results.csv")) if r["valid"] == "True"
            and (tilts is None or float(r["nominal_tilt_deg"]) in tilts)]
    out = []
    for key in sorted({(r["robot"], float(r["nominal_tilt_deg"])) for r in rows}):
        cell = [r for r in rows if (r["robot"], float(r["nominal_tilt_deg"])) == key]
        best = min(cell, key=lambda r: float(r["energy_J"]))
        worst = max(cell, key=lambda r: float(r["max_cond"]))
        out.append(("best", best))
        if worst is not best:
            out.append(("largest condition", worst))
    return out


def simulate_design(run: Path, dt: float) -> dict:
    """The tracking of one run file's design (see the module docstring)."""
    import jax.numpy as jnp
    import mujoco

    from pkmjax.dynamics.unified import condition_number
    from pkmjax.io import mjcf, mujoco_check
    from pkmjax.io import simulate as SIM
    from pkmjax.io.design_export import exported_design
    from pkmjax.kinematics.closure import inverse_jacobian
    from pkmjax.paper.run_files import load_run

    d = load_run(run, ts=dt)
    robot = mjcf.exported_robot(exported_design(d.space, d.u)[0])
    rec = json.loads(run.read_text())
    note = ""
    try:
        ref = SIM.reference(robot, d.task, np.asarray(rec["q_start"]))
    except ValueError as e:  # at the finer step the IK may leave the run's branch
        note = f"the run's start: {e}; the corner sweep's"
        ref = SIM.reference(robot, d.task, mujoco_check.start_configuration(robot, d.task))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        M = mujoco.MjModel.from_xml_string(mjcf.to_mjcf(robot, ref.q[0], timestep=dt))
    sim = SIM.simulate(M, ref)
    cond = condition_number(inverse_jacobian(robot, jnp.asarray(ref.q), jnp.asarray(ref.x)))
    return dict(sim.summary(ref), condition=float(np.max(cond)), dt=dt,
                within_tolerances=bool(sim.within()), note=note)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("study", help="a merged tilt sweep (results.csv, runs/, study.json)")
    p.add_argument("--out", default="results/simulation_study")
    p.add_argument("--dt", type=float, default=1e-3)
    p.add_argument("--tilts", type=float, nargs="+", default=None, help="default: all")
    p.add_argument("--cache-dir", default=os.environ.get("PKMJAX_CACHE", "~/.cache/pkmjax/jax"))
    a = p.parse_args(argv)
    init_jax(a.cache_dir)
    study, out = Path(a.study), Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "simulation.csv"
    done = ({(r["robot"], r["nominal_tilt_deg"], r["repetition"])
             for r in csv.DictReader(open(path))} if path.exists() else set())
    todo = select(study, a.tilts)
    for k, (sel, r) in enumerate(todo):
        key = (r["robot"], str(float(r["nominal_tilt_deg"])), r["repetition"])
        if key in done:
            continue
        t0 = time.perf_counter()
        tilt = int(float(r["nominal_tilt_deg"]))
        run = study / "runs" / f"{r['robot']}_{tilt}_{r['repetition']}.json"
        res = simulate_design(run, a.dt)
        row = dict(robot=r["robot"], nominal_tilt_deg=key[1], repetition=r["repetition"],
                   selected=sel, energy_J=r["energy_J"], max_cond=r["max_cond"], **res)
        row["wall_s"] = time.perf_counter() - t0
        new = not path.exists()
        with open(path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=FIELDS, extrasaction="ignore")
            if new:
                w.writeheader()
            w.writerow(row)
        print(f"[{k + 1}/{len(todo)}] {run.name} ({sel}): condition {row['condition']:.4g}, "
              f"{row['position_mm']:.3g} mm, {row['rotation_deg']:.3g} deg, residual "
              f"{row['loop_residual']:.2g}, {row['wall_s']:.0f} s", flush=True)
    from pkmjax.viz.mujoco_model import plot_tracking_vs_condition
    rows = list(csv.DictReader(open(path)))
    print(f"wrote {path} and {plot_tracking_vs_condition(rows, out / 'tracking_vs_condition.png')}")
    return 0


if __name__ == "__main__":
    run_command(main)
