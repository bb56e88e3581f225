"""Summary and drawings of the lower-mobility example syntheses (``examples/*.toml`` of each
class, run by ``experiments.synthesise``).

    for f in delta planar_3rrr 4-RRRRR 5-RPUR; do
        python -m experiments.synthesise examples/$f.toml --repetitions 3 \\
            --out studies/mobility/examples/$f
    done
    python -m experiments.class_examples studies/mobility/examples
    python -m experiments.class_examples --time 50       # the fitness's speed per file

Writes ``summary.md`` (per example: class, valid repetitions, the best design's energy, moving
mass, condition number and largest actuator force, the median energy of the valid ones, the
wall time per repetition) and ``designs.png`` (each best design drawn at its start pose with
the task's path) into the folder.  ``--time P``: instead, each example file's fitness of P
uniform random designs (seed 0) at the file's sample time: the first call (compilation and
one run) and the best of two further calls, with the stage counts (BENCHMARKS.md,
"Lower-mobility fitness").
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from pkmjax.io.cli import run_command

EXAMPLES = ("delta", "planar_3rrr", "4-RRRRR", "5-RPUR")


def summarise(folder: Path, examples=EXAMPLES, files: Path = Path("examples")) -> list[dict]:
    """One row per example folder found under ``folder`` (its results.csv and best run)."""
    from pkmjax.io.study import read_results
    rows = []
    for name in examples:
        out = folder / name
        if not (out / "results.csv").exists():
            continue
        res = read_results(out / "results.csv")
        study = json.loads((out / "study.json").read_text())
        valid = [r for r in res if r["valid"] == "True"]
        best = min(res, key=lambda r: float(r["best_fitness"]))
        rec = json.loads((out / "runs" / f"rep_{best['repetition']}.json").read_text())
        rows.append(dict(
            name=name, file=str(files / f"{name}.toml"), robot=study["robot"],
            mobility=study.get("mobility", "3T3R"), path=study.get("path", "cube"),
            ts=study["ts"], repetitions=len(res), valid=len(valid),
            best_stage=best["stage_name"], energy_J=float(best["energy_J"]),
            mass_kg=float(best["mass_kg"]), condition=float(best["condition"]),
            actuator_force=float(best["actuator_force_N_or_Nm"]),
            stress_ratio=float(best.get("stress_ratio", "nan")),
            clearance_m=(float(best["collision_distance_m"]) if study.get("collision")
                         else None),
            median_energy_J=(float(np.median([float(r["energy_J"]) for r in valid]))
                             if valid else None),
            wall_s=float(np.mean([float(r["wall_s"]) for r in res])),
            physical=rec["physical"], u=rec["u"], q_start=rec["q_start"],
            particles=study["optimiser"]["particles"],
            generations=study["optimiser"]["generations"]))
    return rows


def table(rows) -> str:
    head = ("| example | class | task | valid | best energy | moving mass | max cond | "
            "max actuator force (N or N m) | stress / yield | clearance | "
            "median energy (valid) | wall per repetition |")
    lines = [head, "|" + "---|" * 12]
    for r in rows:
        med = "-" if r["median_energy_J"] is None else f"{r['median_energy_J']:.3f} J"
        clear = ("no checks" if r.get("clearance_m") is None
                 else f"{1e3 * r['clearance_m']:.1f} mm")
        lines.append(f"| `{r['file']}` ({r['robot']}) | {r['mobility']} | {r['path']}, "
                     f"Ts {r['ts']:g} s | {r['valid']} / {r['repetitions']} | "
                     f"{r['energy_J']:.3f} J | {r['mass_kg']:.2f} kg | {r['condition']:.1f} | "
                     f"{r['actuator_force']:.1f} | {r.get('stress_ratio', float('nan')):.3f} | "
                     f"{clear} | {med} | {r['wall_s']:.0f} s |")
    return "\n".join(lines)


def designs_figure(rows, path: Path, files: Path = Path("examples")) -> Path:
    """Each example's best design at its start pose, with the task's path."""
    import jax.numpy as jnp
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pkmjax.io import synthesis_file as sf
    from pkmjax.kinematics.closure import platform_pose
    from pkmjax.viz.robot import draw_robot
    fig = plt.figure(figsize=(4 * len(rows), 4.2))
    for k, r in enumerate(rows):
        f = Path(r["file"])
        problem, _ = sf.build_problem(f, sf.load_config(f), r["ts"])
        robot = problem.space.to_robot(jnp.asarray(r["u"]))
        q = jnp.asarray(r["q_start"])
        ax = fig.add_subplot(1, len(rows), k + 1, projection="3d")
        draw_robot(ax, robot, q, platform_pose(robot, q), trajectory=problem.task.x,
                   title=f"{r['robot']} ({r['mobility']})\n{r['energy_J']:.2f} J, "
                         f"cond {r['condition']:.0f}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def time_fitness(particles: int, examples=EXAMPLES, files: Path = Path("examples")) -> list:
    """Per example file: (name, samples, first call s, best of two calls s, stage counts) of
    its problem's fitness on ``particles`` uniform random designs (seed 0)."""
    import time

    import jax
    import jax.numpy as jnp

    from pkmjax.io import synthesis_file as sf
    out = []
    for name in examples:
        f = files / f"{name}.toml"
        problem, _ = sf.build_problem(f, sf.load_config(f))
        pop = jnp.asarray(np.random.default_rng(0).uniform(size=(particles,
                                                                  problem.space.n_dims)))
        runs = []
        for _ in range(3):
            t0 = time.perf_counter()
            _, diag = jax.block_until_ready(problem.fitness(pop))
            runs.append(time.perf_counter() - t0)
        stages = np.unique(np.asarray(diag.stage), return_counts=True)
        out.append((name, problem.task.n_samples, runs[0], min(runs[1:]),
                    dict(zip(stages[0].tolist(), stages[1].tolist()))))
        print(f"{name}: {problem.task.n_samples} samples, first call {runs[0]:.1f} s, "
              f"run {min(runs[1:]):.3f} s for {particles} designs, stages {out[-1][-1]}",
              flush=True)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.class_examples",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("folder", nargs="?", default="studies/mobility/examples")
    p.add_argument("--time", type=int, default=None, metavar="P",
                   help="time each example file's fitness on P random designs instead")
    p.add_argument("--cache-dir", default="~/.cache/pkmjax/jax")
    a = p.parse_args(argv)
    if a.time is not None and a.time < 1:
        p.error(f"--time must be >= 1, got {a.time}")
    from pkmjax.backend.compile import init_jax
    init_jax(a.cache_dir)
    if a.time is not None:
        time_fitness(a.time)
        return 0
    folder = Path(a.folder)
    rows = summarise(folder)
    if not rows:
        raise SystemExit(f"{folder}: no example study (results.csv) found")
    (folder / "summary.md").write_text(table(rows) + "\n")
    (folder / "summary.json").write_text(json.dumps(
        [{k: v for k, v in r.items() if k not in ("u", "q_start")} for r in rows],
        indent=1) + "\n")
    print(table(rows))
    print("figure:", designs_figure(rows, folder / "designs.png"))
    return 0


if __name__ == "__main__":
    run_command(main)
