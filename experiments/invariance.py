"""Invariance swarms: the paper robots' Diagnostics on fixed swarms, to show that a change of
the code leaves their results bit for bit as they were.

    python -m experiments.invariance results/before.npz          # evaluate and save
    python -m experiments.invariance results/after.npz --compare results/before.npz

For each paper robot (I-IV) and nominal tilt (0, 30 deg; Ts 0.04 s), two swarms of 16 designs
are evaluated in one batched call each: 16 uniform random designs (most fail a geometric or
corner stage) and the robot's example design with 15 perturbations of it (sigma 0.02: valid
designs and the trajectory, dynamics and stress stages).  Every array of every swarm's
Diagnostics is saved; ``--compare`` reports the arrays that differ from an earlier file.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from pkmjax.backend.compile import init_jax
from pkmjax.io.cli import run_command

ROBOTS = ("I", "II", "III", "IV")
TILTS = (0.0, 30.0)


def swarms(n_dims: int, example) -> dict:
    """The two swarms (16, n) of a robot: uniform, and its example design with perturbations."""
    import jax
    uniform = np.asarray(jax.random.uniform(jax.random.PRNGKey(7), (16, n_dims)))
    u0 = np.asarray(example)
    near = np.clip(u0 + np.random.default_rng(5).normal(0, 0.02, (16, u0.size)), 0, 1)
    near[0] = u0
    return {"uniform": uniform, "near": near}


def evaluate(log=print) -> dict:
    """name -> array of every Diagnostics field of every swarm (``<robot>_<tilt>_<swarm>_<field>``)."""
    import jax

    import pkmjax as pk
    from pkmjax import paper
    out = {}
    for name in ROBOTS:
        for tilt in TILTS:
            problem = pk.Problem(paper.design_space(name), pk.make_task(tilt, ts=0.04))
            state = problem.init(jax.random.PRNGKey(0))
            for tag, pop in swarms(problem.n_dims, paper.EXAMPLE_DESIGNS[name]).items():
                _, _, diag = problem.eval(jax.random.PRNGKey(0), pop, state)
                for k, v in diag._asdict().items():
                    out[f"{name}_{int(tilt)}_{tag}_{k}"] = np.asarray(v)
                log(f"robot {name} tilt {tilt:g} {tag}: stages {np.asarray(diag.stage).tolist()}")
    return out


def compare(new: dict, old: dict) -> list[str]:
    """The names of the arrays that are missing or differ (shape, dtype or any bit)."""
    bad = sorted(set(new) ^ set(old))
    for k in sorted(set(new) & set(old)):
        a, b = np.asarray(new[k]), np.asarray(old[k])
        if a.shape != b.shape or a.dtype != b.dtype or not np.array_equal(a, b, equal_nan=True):
            bad.append(k)
    return bad


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.invariance",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("out", help="the .npz file to write")
    p.add_argument("--compare", default=None, metavar="NPZ", help="an earlier file to compare with")
    p.add_argument("--cache-dir", default=os.environ.get("PKMJAX_CACHE", "~/.cache/pkmjax/jax"))
    a = p.parse_args(argv)
    if a.compare and not Path(a.compare).exists():
        raise ValueError(f"{a.compare}: no such file")
    init_jax(a.cache_dir)
    arrays = evaluate(lambda m: print(m, flush=True))
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    np.savez(a.out, **arrays)
    print(f"wrote {a.out} ({len(arrays)} arrays)")
    if a.compare:
        with np.load(a.compare) as old:
            bad = compare(arrays, dict(old))
        print(f"{len(arrays) - len(bad)} of {len(arrays)} arrays bit-identical to {a.compare}"
              + (f"; differ: {', '.join(bad[:20])}" if bad else ""))
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    run_command(main)
