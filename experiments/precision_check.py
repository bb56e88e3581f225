"""Float32 against float64: the verdicts and objectives of the paper study's designs.

    python -m experiments.precision_check --out studies/precision

Evaluates, per paper robot and nominal tilt (default 0 and 30 deg, the study's sample time),
the example design and the best design of every run of the committed tilt sweep
(``studies/paper_tilt_sweep/runs``), all rounded to float32, once in float64 and once in a
child process with ``PKMJAX_PRECISION=float32``; writes ``precision.csv`` (one row per
design: both verdicts, stages, fitness and energies) and ``summary.md`` (agreement per robot).
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

STUDY = Path("studies/paper_tilt_sweep")


def designs(study: Path, robot: str, tilt: float):
    """(names, u rows) of a robot at a tilt: the example design, then the runs' bests."""
    from pkmjax import paper
    names, rows = ["example"], [paper.EXAMPLE_DESIGNS[robot]]
    for path in sorted((study / "runs").glob(f"{robot}_{tilt:g}_*.json")):
        names.append(path.stem)
        rows.append(json.loads(path.read_text())["u"])
    return names, rows


def evaluate(study: Path, robots, tilts, ts: float) -> list[dict]:
    """Every design's verdict in this process's precision."""
    import numpy as np

    import pkmjax as pk
    from pkmjax import paper
    out = []
    for robot in robots:
        problem = pk.Problem(paper.design_space(robot))
        for tilt in tilts:
            names, rows = designs(study, robot, tilt)
            u = np.asarray(np.asarray(rows, np.float32), np.result_type(float))
            t0 = time.time()
            fit, diag = problem.fitness(u, pk.make_task(tilt, ts=ts))
            fit = np.asarray(fit)
            for i, name in enumerate(names):
                out.append(dict(robot=robot, tilt=tilt, design=name, fitness=float(fit[i]),
                                stage=int(diag.stage[i]), energy=float(diag.energy[i]),
                                max_cond=float(diag.max_cond[i])))
            print(f"{problem.precision} {robot} tilt {tilt:g}: {len(names)} designs, "
                  f"{time.time() - t0:.0f} s", file=sys.stderr, flush=True)
    return out


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.precision_check", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True)
    p.add_argument("--study", default=str(STUDY))
    p.add_argument("--robots", nargs="*", default=["I", "II", "III", "IV"])
    p.add_argument("--tilts", nargs="*", type=float, default=[0.0, 30.0])
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    study = Path(a.study)
    ts = json.loads((study / "study.json").read_text())["ts"]
    import pkmjax
    pkmjax.backend.compile.cap_cpu_isa()
    pkmjax.backend.precision.apply_default()  # the child: PKMJAX_PRECISION=float32
    if a.child:
        print(json.dumps(evaluate(study, a.robots, a.tilts, ts)))
        return
    child = subprocess.Popen([sys.executable, "-m", "experiments.precision_check", "--child",
                              "--out", a.out, "--study", a.study, "--robots", *a.robots,
                              "--tilts", *map(str, a.tilts)], stdout=subprocess.PIPE,
                             text=True, env=dict(os.environ, PKMJAX_PRECISION="float32"))
    r64 = evaluate(study, a.robots, a.tilts, ts)
    stdout, _ = child.communicate()
    if child.returncode != 0:
        raise SystemExit(f"the float32 child failed (exit {child.returncode})")
    r32 = json.loads(stdout.strip().splitlines()[-1])
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for x, y in zip(r64, r32):
        valid64, valid32 = x["fitness"] < 1e3, y["fitness"] < 1e3
        rows.append(dict(robot=x["robot"], tilt=x["tilt"], design=x["design"],
                         valid_f64=valid64, valid_f32=valid32, stage_f64=x["stage"],
                         stage_f32=y["stage"], fitness_f64=x["fitness"],
                         fitness_f32=y["fitness"], energy_f64=x["energy"],
                         energy_f32=y["energy"], same_verdict=valid64 == valid32
                         and x["stage"] == y["stage"]))
    with open(out / "precision.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = ["| robot | designs | same verdict | valid f64 | valid f32 | largest energy diff "
             "(both valid, relative) |", "|---|---|---|---|---|---|"]
    for robot in a.robots:
        rr = [r for r in rows if r["robot"] == robot]
        both = [abs(r["energy_f32"] / r["energy_f64"] - 1) for r in rr
                if r["valid_f64"] and r["valid_f32"]]
        lines.append(f"| {robot} | {len(rr)} | {sum(r['same_verdict'] for r in rr)} | "
                     f"{sum(r['valid_f64'] for r in rr)} | {sum(r['valid_f32'] for r in rr)} | "
                     f"{max(both):.1e} |" if both else "| - |")
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
