"""Rank the structures of a mobility class for a task: screening, then a dimensional
synthesis of every structure that passed, one compiled program per leg length.

    python -m experiments.structures --class 3T0R --task examples/structures_3T0R.toml --out DIR
    python -m experiments.structures --class 3T2R --task FILE --out DIR --sample 200
    python -m experiments.structures --class 3T0R --task FILE --out DIR --shard 0/4
    python -m experiments.structures --class 3T0R --task FILE --out DIR --merge

The structures are the class's enumeration (:mod:`pkmjax.structures`; ``--joints`` limits
the leg lengths, ``--sample N`` takes a stratified sample, ``--include`` adds named ones,
``--structures`` names them all).
Each structure gets its own particle swarm; ``--batch`` swarms run as one batched call of
the family's fitness (:mod:`pkmjax.structures.sweep`).  The screening (``--screen G``
generations of the same swarms) discards a structure whose best design cannot even be
assembled, moves outside the class or has a singular actuation
(``pkmjax.io.structure_study.screened_out``), the reason recorded; the
synthesis (``--budget P G``, default the file's ``[optimiser]``) optimises the rest for the
file's objectives and limits.

Writes into ``--out``: ``study.json`` (the settings), ``screen.csv`` and ``synthesis.csv``
(rows as they finish: a run stopped at any point continues where it stopped, started again
with the same options), ``results.csv`` (one row per structure, ranked: valid first, by
fitness), ``summary.md`` (counts per reason, the top ten), ``ranking.png`` and
``best_designs.png``.  ``--jobs N`` runs N batches at a time in worker processes;
``--shard I/N`` runs every N-th batch into ``OUT/shard_I_of_N`` and ``--merge`` joins the
parts.
"""
from __future__ import annotations

import argparse
import csv
import io
import os
from pathlib import Path

from pkmjax.io.cli import run_command
from pkmjax.io.study import check_study, read_results, write_results

_WORKER: dict = {}


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.structures", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--class", dest="cls", required=True, help="2T1R, 3T0R, 3T1R, 3T2R or 3T3R")
    p.add_argument("--task", required=True, help="task file (a synthesis file's [task], "
                   "[objectives], [limits] and shared [robot] settings)")
    p.add_argument("--out", required=True)
    p.add_argument("--joints", nargs="+", type=int, default=None, help="leg lengths")
    p.add_argument("--structures", nargs="+", default=None, metavar="NAME")
    p.add_argument("--sample", type=int, default=None, metavar="N",
                   help="a stratified sample of about N structures")
    p.add_argument("--include", nargs="+", default=(), metavar="NAME",
                   help="structures added to the enumeration's (or the sample's), e.g. "
                        "known robots to rank among the others")
    p.add_argument("--screen", type=int, default=2, metavar="G",
                   help="generations of the screening swarms (default 2); their particles "
                        "are the synthesis's, so both run one compiled program")
    p.add_argument("--budget", nargs=2, type=int, default=None, metavar=("P", "G"),
                   help="the synthesis's particles and generations (default the file's)")
    p.add_argument("--no-synthesis", action="store_true", help="screen only")
    p.add_argument("--batch", type=int, default=8, help="structures per batched call")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--ts", type=float, default=None, help="trajectory sample time in s")
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--shard", default=None, metavar="I/N")
    p.add_argument("--merge", action="store_true")
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--cache-dir", default=os.environ.get("PKMJAX_CACHE", "~/.cache/pkmjax/jax"))
    a = p.parse_args(argv)
    if a.shard is not None:
        try:
            i, n = (int(v) for v in a.shard.split("/"))
        except ValueError:
            raise ValueError(f"--shard must look like I/N, e.g. 0/4, got {a.shard!r}") from None
        if n < 1 or not 0 <= i < n:
            raise ValueError(f"--shard {a.shard}: need N >= 1 and 0 <= I < N")
        a.shard = (i, n)
    if a.shard and a.merge:
        raise ValueError("--shard and --merge exclude each other")
    if a.batch < 1 or a.jobs < 1 or a.screen < 0:
        raise ValueError("--batch, --jobs and --screen need positive values")
    return a


def _setup(task: str, cls: str, joints, ts):
    from pkmjax.io import structure_study as SS
    from pkmjax.io.synthesis_file import load_config, optimiser_settings
    path = Path(task)
    cfg = load_config(path)
    problems, settings = SS.family_problems(path, cfg, cls, joints, ts_override=ts)
    return problems, settings, optimiser_settings(path, cfg)


def _worker_init(task, cls, joints, ts):
    _WORKER["problems"] = _setup(task, cls, joints, ts)[0]


def _worker_run(phase, n, names, P, G, seed, batch):
    from pkmjax.io.structure_study import run_batch
    from pkmjax.optim.config import OptimiserConfig
    cfg = OptimiserConfig(population_size=P, generations=G, seed=seed)
    return run_batch(_WORKER["problems"][n], names, cfg, phase, batch)


def _batches(names, batch):
    """Batches of one leg length each, in the order of ``names``."""
    from pkmjax.structures.space import robot_structure
    by_n = {}
    for nm in names:
        by_n.setdefault(robot_structure(nm).chain.n_joints, []).append(nm)
    return [(n, group[i:i + batch]) for n, group in sorted(by_n.items())
            for i in range(0, len(group), batch)]


def _phase(out, phase, names, a, P, G, fields):
    """Run the batches of ``names`` not yet in OUT/<phase>.csv; rows written per batch."""
    from pkmjax.io.workers import run_pool
    file = out / f"{phase}.csv"
    rows = _complete_rows(file, fields)
    done = {r["name"] for r in rows}
    todo = [nm for nm in names if nm not in done]
    batches = _batches(todo, a.batch)
    print(f"{phase}: {len(names)} structures, {len(done)} done, {len(batches)} batch(es) of "
          f"up to {a.batch}, swarms of {P} x {G + 1}", flush=True)
    total = len(names)

    def store(item, new):
        new = [{k: str(v) for k, v in r.items()} for r in new]
        rows.extend(new)
        _append_rows(file, new, fields)
        wall = sum(float(r["wall_s"]) for r in new)
        print(f"[{phase} {len(rows)}/{total}] {len(new)} structures of {item[1]} joints in "
              f"{wall:.1f} s", flush=True)

    items = [(phase, n, names_, P, G, a.seed, a.batch) for n, names_ in batches]
    if a.jobs > 1 and len(items) > 1:
        run_pool(items, a.jobs, _worker_init, (a.task, a.cls, a.joints, a.ts), _worker_run,
                 store, a.cache_dir)
    else:
        for it in items:
            store(it, _worker_run(*it))
    return rows


def _complete_rows(file: Path, fields):
    """The rows of a phase's file; a last row cut short by a kill (its last column empty)
    is dropped and the file rewritten without it, so that appending goes on cleanly."""
    rows = read_results(file)
    if rows and rows[-1].get(fields[-1]) in (None, ""):
        rows = rows[:-1]
        write_results(file, rows, fields)
    return rows


def _append_rows(file: Path, rows, fields):
    """Append rows (one write, synced): a study's file grows by a batch at a time instead of
    being rewritten, which a class of tens of thousands of structures needs."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields)
    if not file.exists():
        w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k, "") for k in fields})
    with open(file, "a") as f:
        f.write(buf.getvalue())
        f.flush()
        os.fsync(f.fileno())


def _merge(out: Path, fields):
    parts = sorted(out.glob("shard_*_of_*"))
    if not parts:
        raise ValueError(f"no parts {out}/shard_I_of_N to merge")
    for phase in ("screen", "synthesis"):
        rows, seen = [], set()
        for p in parts:
            for r in read_results(p / f"{phase}.csv"):
                if r["name"] not in seen:
                    seen.add(r["name"])
                    rows.append(r)
        write_results(out / f"{phase}.csv", rows, fields)
    print(f"merged {len(parts)} parts into {out}", flush=True)


def main(argv=None):
    a = parse_args(argv)
    from pkmjax.backend.compile import init_jax
    init_jax(a.cache_dir, jobs=a.jobs)
    from pkmjax.io import structure_study as SS
    from pkmjax.kinematics.mobility import mobility_class
    from pkmjax.structures.robots import robot_name
    from pkmjax.structures.space import robot_structure

    c = mobility_class(a.cls)
    joints = tuple(a.joints or range(c.joints[0], c.joints[1] + 1))
    a.joints = joints
    problems, settings, opt = _setup(a.task, c.name, joints, a.ts)
    _WORKER["problems"] = problems  # the batches of --jobs 1 run in this process
    if a.structures:
        names = [robot_name(robot_structure(nm)) for nm in a.structures]
        bad = [nm for nm in names if robot_structure(nm).chain.n_joints not in joints]
        if bad:
            raise ValueError(f"structures {bad} have leg lengths outside --joints {joints}")
    else:
        structures = SS.class_structures(c.name, joints)
        if a.sample:
            structures = SS.sample_structures(structures, a.sample, a.seed)
        names = [robot_name(s) for s in structures]
    extra = [robot_name(robot_structure(nm)) for nm in a.include]
    names += [nm for nm in extra if nm not in names]
    P, G = a.budget or (opt["particles"], opt["generations"])
    settings.update(structures=len(names), sample=a.sample, screen=[P, a.screen],
                    budget=[P, G], seed=a.seed, batch=a.batch,
                    named=sorted(a.structures) if a.structures else None,
                    include=sorted(extra) or None)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    fields = SS.FIELDS
    if a.merge:
        check_study(out, settings)
        _merge(out, fields)
    else:
        if a.shard:
            i, n = a.shard
            batches = _batches(names, a.batch)
            names = [nm for k, (_, group) in enumerate(batches) if k % n == i for nm in group]
            out = out / f"shard_{i}_of_{n}"
            out.mkdir(exist_ok=True)
        check_study(out, settings)
        print(f"{c.name}, leg lengths {list(joints)}: {len(names)} structures -> {out}",
              flush=True)
        screen = _phase(out, "screen", names, a, P, a.screen, fields)
        kept = {r["name"] for r in screen if r["screened"] == "kept"}
        if not a.no_synthesis:
            _phase(out, "synthesis", [nm for nm in names if nm in kept], a, P, G, fields)
    rows = _joined(out, fields)
    write_results(out / "results.csv", rows, fields)
    (out / "summary.md").write_text(_summary(rows, settings))
    if not a.no_figures and rows:
        from pkmjax.viz.structures import best_designs_figure, ranking_figure
        print("figures:", ranking_figure(out, rows),
              best_designs_figure(out, rows, problems), flush=True)
    print(f"results: {out / 'results.csv'}", flush=True)
    return 0


def _joined(out: Path, fields):
    from pkmjax.io import structure_study as SS
    screen = {r["name"]: r for r in read_results(out / "screen.csv")}
    synth = {r["name"]: r for r in read_results(out / "synthesis.csv")}
    rows = []
    for nm, r in screen.items():
        given = lambda d: {k: v for k, v in d.items() if v != "" and k != "wall_s"}
        row = {**SS.structure_row(nm), **given(r), **given(synth.get(nm, {}))}
        row["wall_s"] = round(float(r["wall_s"]) + float(synth.get(nm, {}).get("wall_s", 0)), 3)
        rows.append(row)
    rows.sort(key=lambda r: (str(r.get("valid")) != "True", float(r.get("fitness") or 1e30)))
    return rows


def _summary(rows, settings) -> str:
    from collections import Counter
    out = [f"# {settings['cls']} structures, leg lengths {settings['joints']}", "",
           f"{len(rows)} structures screened (swarms of {settings['screen'][0]} x "
           f"{settings['screen'][1] + 1}); synthesis swarms of {settings['budget'][0]} x "
           f"{settings['budget'][1] + 1}.", "", "| screening | structures |", "|---|---|"]
    for k, v in Counter((r["screened"], r["screen_stage"]) for r in rows).most_common():
        out.append(f"| {k[0]} ({k[1]}) | {v} |")
    valid = [r for r in rows if str(r.get("valid")) == "True"]
    out += ["", f"{len(valid)} valid after the synthesis.", "",
            "| rank | structure | short | fitness | energy (J) | mass (kg) | condition |",
            "|---|---|---|---|---|---|---|"]
    for k, r in enumerate(valid[:10], 1):
        out.append(f"| {k} | {r['name']} | {r['short_name']} | {float(r['fitness']):.4g} | "
                   f"{float(r['energy_J']):.4g} | {float(r['mass_kg']):.4g} | "
                   f"{float(r['condition']):.4g} |")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    run_command(main)
