"""Dimensional synthesis of a lower-mobility robot (:mod:`pkmjax.synthesis.mobility`): the
paper's particle swarm on the class's hierarchical fitness, one batched call per generation.

    python -m experiments.class_synthesis delta --out studies/mobility/delta
    python -m experiments.class_synthesis planar_rpr --particles 30 --generations 10
    python -m experiments.class_synthesis delta --limit actuator_force=50

Spaces: ``delta`` (3T0R, the 25 / 305 / 25 mm pick-and-place cycle, start 152.5 mm left of
the base's axis), ``schoenflies`` (3T1R, the same cycle turning the platform by 30 deg about
z at the place pose), ``rpur`` (3T2R, the 5-RPUR on the paper's cube path, tilt ``--tilt``
deg (default 15) and edge ``--edge`` m (default 0.3), the rotation about the tool axis free:
the corners' third Euler angle only starts the IK) and ``planar_rpr`` (2T1R, a 0.2 m square
turning the platform by +-20 deg).
Writes ``result.json`` into ``--out``: the best design (normalised and physical, with names
and units), its diagnostics (stage, energy J, condition number, moving mass kg, largest
actuator force), the share of valid designs per generation, the wall times (generation 0
includes compilation) and the settings.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

SPACES = ("delta", "schoenflies", "rpur", "planar_rpr")


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.class_synthesis", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("space", choices=SPACES)
    p.add_argument("--particles", type=int, default=50)
    p.add_argument("--generations", type=int, default=20)
    p.add_argument("--ts", type=float, default=None,
                   help="sample time (s); default 0.01 (delta, schoenflies, rpur), "
                        "0.02 (planar_rpr)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--limit", action="append", default=[], metavar="NAME=VALUE",
                   help="a largest physical value (pkmjax.synthesis.mobility."
                        "CLASS_OBJECTIVES, in their units: energy J, mass kg, actuator_force "
                        "N or N m, condition, ...); repeatable")
    p.add_argument("--tilt", type=float, default=15.0, help="rpur: the cube's tilt (deg)")
    p.add_argument("--edge", type=float, default=0.3,
                   help="rpur: the cube's edge (m; 0.3 the paper's)")
    p.add_argument("--out", default=None, help="folder (default results/class_synthesis/SPACE)")
    p.add_argument("--cache-dir", default="~/.cache/pkmjax-jax")
    a = p.parse_args(argv)
    if a.particles < 2 or a.generations < 1:
        p.error("--particles must be >= 2 and --generations >= 1")
    if a.ts is not None and not a.ts > 0:
        p.error("--ts must be positive")
    if not a.edge > 0:
        p.error("--edge must be positive")
    limits = []
    for item in a.limit:
        name, _, value = item.partition("=")
        try:
            limits.append((name.strip(), float(value)))
        except ValueError:
            p.error(f"--limit {item!r}: use NAME=VALUE, e.g. actuator_force=50")
    a.limits = tuple(limits)
    return a


def space_and_task(name: str, ts: float | None, tilt: float = 15.0, edge: float = 0.3):
    """The example space and its task (:func:`pkmjax.task.trajectory.pick_and_place_corners`,
    :func:`~pkmjax.task.trajectory.planar_corners`)."""
    from pkmjax.synthesis import class_spaces as EX
    from pkmjax.task import tasks
    from pkmjax.task import trajectory as TR
    if name == "delta":
        corners = TR.pick_and_place_corners(start=(-0.1525, 0.0, 0.0))
        return EX.delta_space(), tasks.make_task(corners=corners, ts=ts or 0.01)
    if name == "rpur":
        corners = TR.cube_corners(tilt, start=(0.0, 0.0, 0.0), edge=edge)
        corners[:, :3] -= corners[:, :3].mean(0) * [1, 1, 0]  # centred over the base
        return EX.rpur_space(), tasks.make_task(corners=corners, ts=ts or 0.01)
    if name == "schoenflies":
        corners = TR.pick_and_place_corners(start=(-0.1525, 0.0, 0.0), rotation_deg=30.0)
        return EX.schoenflies_space(), tasks.make_task(corners=corners, ts=ts or 0.01)
    corners = TR.planar_corners(start=(-0.1, -0.1))
    return EX.planar_rpr_space(), tasks.make_task(corners=corners, ts=ts or 0.02)


def main(argv=None):
    a = parse_args(argv)
    from pkmjax.backend.compile import init_jax
    init_jax(a.cache_dir)
    import jax.numpy as jnp

    from pkmjax.optim import optimise as O
    from pkmjax.synthesis import mobility as SM
    from pkmjax.synthesis.ladder import STAGE_NAMES

    space, task = space_and_task(a.space, a.ts, a.tilt, a.edge)
    try:
        fitness = SM.class_fitness(space, task, limits=dict(a.limits))
    except ValueError as e:
        raise SystemExit(f"python -m experiments.class_synthesis: {e}") from None
    config = O.OptimiserConfig(population_size=a.particles, generations=a.generations,
                               seed=a.seed)
    print(f"{space.name} ({space.cls}): {a.particles} x {a.generations}, "
          f"{task.n_samples} samples, dt {task.dt} s", flush=True)
    t0 = time.perf_counter()
    res = O.run(fitness, space.n_dims, config,
                callback=O.progress_printer(a.generations, every=max(1, a.generations // 10)))
    wall = time.perf_counter() - t0
    best = res.best_aux
    stage = int(best.stage)
    valid_share = np.mean(np.asarray(res.aux.stage) == 0, axis=1)
    phys = np.asarray(space.values(jnp.asarray(res.best_x)))
    out = {
        "space": space.name, "class": space.cls, "particles": a.particles,
        "generations": a.generations, "seed": a.seed, "tilt_deg": a.tilt, "edge_m": a.edge,
        "limits": dict(a.limits),
        "n_samples": int(task.n_samples),
        "dt": task.dt, "corners": np.asarray(task.corners).tolist(),
        "best_u": np.asarray(res.best_x).tolist(),
        "best_physical": dict(zip(space.names, phys.tolist())),
        "fitness": float(res.best_fitness), "stage": stage,
        "stage_name": "valid" if stage == 0 else STAGE_NAMES[stage - 1],
        "energy_J": float(best.energy), "max_cond": float(best.max_cond),
        "moving_mass_kg": float(best.mass), "actuator_force": float(best.actuator_force),
        "active_velocity": float(best.active_velocity),
        "valid_share_per_generation": valid_share.tolist(),
        "wall_s": wall, "wall_per_generation_s": np.asarray(res.wall_times).tolist(),
    }
    folder = Path(a.out or f"results/class_synthesis/{a.space}")
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "result.json").write_text(json.dumps(out, indent=1) + "\n")
    print(f"best: {out['stage_name']}, energy {out['energy_J']:.3f} J, cond "
          f"{out['max_cond']:.2f}, mass {out['moving_mass_kg']:.3f} kg, {wall:.1f} s; "
          f"{folder / 'result.json'}")
    return out


if __name__ == "__main__":
    main()
