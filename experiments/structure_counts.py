"""Count the leg chains and symmetric robot structures of every mobility class, beside the
reference toolbox's database, and list the chains each class keeps.

    python -m experiments.structure_counts --out studies/structures/counts
    python -m experiments.structure_counts --zero-lengths all --out DIR

Per class and zero-length mode (:class:`pkmjax.structures.types.EnumerationRules`): the
chains enumerated per number of joints, those the numerical DoF check keeps (and why the
others fail), the kinematic structures (chain x couplings) and the actuated robots (x
actuated joint).  Writes ``counts.csv``, ``counts.md`` (the table with the reference's
numbers) and ``chains_<class>.csv`` (every kept chain: name, short name, joint kinds,
actuation candidates, free entries).
"""
from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

from pkmjax.io.cli import run_command

# the reference's database (robsynth-parroblib, its list and actuation files):
# kinematic structures, leg chains, actuated robots
REFERENCE = {"2T1R": (7, 7, 14), "3T0R": (774, 127, 921), "3T1R": (338, 115, 421),
             "3T2R": (54, 29, 70), "3T3R": (14672, 283, 15874)}
CLASSES = tuple(REFERENCE)


def count(cls: str, zero_lengths: str, seed: int = 0) -> tuple[dict, list]:
    """The counts of one class (a row) and its kept chains."""
    from pkmjax.kinematics.mobility import mobility_class
    from pkmjax.structures import chains as C
    from pkmjax.structures import mobility as M
    from pkmjax.structures import robots as RB
    from pkmjax.structures.types import EnumerationRules

    rules = EnumerationRules(zero_lengths=zero_lengths)
    t0 = time.perf_counter()
    lo, hi = mobility_class(cls).joints
    enumerated = {n: len(C.enumerate_chains(n, rules)) for n in range(lo, hi + 1)}
    kept, rejected = M.class_leg_chains(cls, rules, seed=seed)
    robots = RB.robot_structures(cls, kept, rules)
    kinematic = len({(r.chain, r.base, r.platform) for r in robots})
    ref = REFERENCE[cls]
    row = dict(mobility=cls, zero_lengths=zero_lengths,
               enumerated=sum(enumerated.values()),
               enumerated_per_joints=" ".join(f"{n}:{k}" for n, k in enumerated.items()),
               chains=len(kept),
               chains_per_joints=" ".join(
                   f"{n}:{sum(c.n_joints == n for c in kept)}" for n in enumerated),
               rejected="; ".join(f"{k}: {v}" for k, v in sorted(rejected.items())),
               kinematic_structures=kinematic, actuated_robots=len(robots),
               reference_chains=ref[1], reference_kinematic=ref[0], reference_actuated=ref[2],
               wall_s=round(time.perf_counter() - t0, 1))
    return row, kept


def table(rows) -> str:
    head = ("| class | zero lengths | chains enumerated | chains kept (per joints) | "
            "kinematic structures | actuated robots | reference: chains / kinematic / "
            "actuated | wall |")
    lines = [head, "|" + "---|" * 8]
    for r in rows:
        lines.append(f"| {r['mobility']} | {r['zero_lengths']} | {r['enumerated']} | "
                     f"{r['chains']} ({r['chains_per_joints']}) | {r['kinematic_structures']} | "
                     f"{r['actuated_robots']} | {r['reference_chains']} / "
                     f"{r['reference_kinematic']} / {r['reference_actuated']} | "
                     f"{r['wall_s']} s |")
    return "\n".join(lines)


def write_chains(path: Path, chains) -> None:
    from pkmjax.structures import chains as C
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["name", "short_name", "joint_kinds", "actuation_candidates", "free_entries"])
        for c in chains:
            w.writerow([C.chain_name(c), C.short_name(c), C.joint_kinds(c),
                         " ".join(str(k + 1) for k in C.actuation_candidates(c)),
                         " ".join(C.free_entries(c))])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.structure_counts",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, help="folder for counts.csv, counts.md, chains_*.csv")
    p.add_argument("--classes", nargs="+", default=list(CLASSES), choices=CLASSES)
    p.add_argument("--zero-lengths", nargs="+", default=["joints"], choices=["joints", "all"],
                   help="the enumeration's zero-length modes (EnumerationRules.zero_lengths)")
    p.add_argument("--seed", type=int, default=0, help="of the DoF check's random values")
    a = p.parse_args(argv)
    from pkmjax.backend import precision
    precision.apply_default()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for mode in a.zero_lengths:
        for cls in a.classes:
            row, kept = count(cls, mode, a.seed)
            rows.append(row)
            print(f"{cls} ({mode}): {row['chains']} chains of {row['enumerated']}, "
                  f"{row['kinematic_structures']} kinematic structures, "
                  f"{row['actuated_robots']} actuated robots ({row['wall_s']} s)", flush=True)
            if mode == a.zero_lengths[0]:
                write_chains(out / f"chains_{cls}.csv", kept)
    with open(out / "counts.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (out / "counts.md").write_text(table(rows) + "\n")
    print(table(rows))
    return 0


if __name__ == "__main__":
    run_command(main)
