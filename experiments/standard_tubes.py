"""Standard tubes and materials for the best designs of a tilt sweep.

    python -m experiments.standard_tubes studies/cross_sections/nested \
        --materials aluminium steel-S355 --out studies/cross_sections/standard_tubes.csv

For every valid run of the study (``runs/*.json`` beside ``study.json``) and every material:
the continuous optimum of the link tubes for the run's design along its motion
(:func:`pkmjax.sections.tubes.optimise_sections`, the study's tube classes and objective)
and the best tubes of the catalogue (:func:`pkmjax.sections.catalogue.round_sections`), with
energy [J], stress ratio and moving mass [kg] of each.  A study with fixed tubes is sized
with one tube class for all links.  One CSV row per run and material.
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from pkmjax.backend.compile import init_jax
from pkmjax.io.cli import run_command
from pkmjax.io.study import write_results

FIELDS = ("robot", "nominal_tilt_deg", "repetition", "mode", "material", "run_energy_J",
          "run_tubes_mm", "D_mm", "t_mm", "energy_J", "stress_ratio", "mass_kg",
          "std_D_mm", "std_t_mm", "std_energy_J", "std_stress_ratio", "std_mass_kg",
          "std_feasible")


def _mm(a):
    return ";".join(f"{1e3 * float(v):.3f}" for v in a)


def size_run(rec: dict, settings: dict, materials, log=print) -> list[dict]:
    """The rows of one run record (a valid design) for every material."""
    from pkmjax.paper.sweep import design_space
    from pkmjax.synthesis.problem import Problem
    from pkmjax.task.tasks import make_task

    row = rec["row"]
    space = design_space(row["robot"], settings)
    task = make_task(float(row["nominal_tilt_deg"]), settings["scenario"],
                     ts=settings.get("ts", 0.01))
    objective = (settings.get("sections") or {}).get("objective", "energy")
    problem = Problem(space, task, scenario=settings["scenario"])
    choice = problem.choose_tubes(rec["u"], materials=materials, objective=objective)
    rows = []
    for name in choice.continuous:
        c, s = choice.continuous[name], choice.standard[name]
        rows.append(dict(
            robot=row["robot"], nominal_tilt_deg=row["nominal_tilt_deg"],
            repetition=row["repetition"], mode=(settings.get("sections") or {}).get(
                "mode", "fixed"), material=name, run_energy_J=row["energy_J"],
            run_tubes_mm=";".join(_mm(t) for t in rec.get("tubes_m", [])),
            D_mm=_mm(c.sections[:, 0]), t_mm=_mm(c.sections[:, 1]),
            energy_J=float(c.values.energy), stress_ratio=float(c.values.stress_ratio),
            mass_kg=float(c.values.mass), std_D_mm=_mm(s.sections[:, 0]),
            std_t_mm=_mm(s.sections[:, 1]), std_energy_J=float(s.values.energy),
            std_stress_ratio=float(s.values.stress_ratio), std_mass_kg=float(s.values.mass),
            std_feasible=bool(s.feasible)))
        log(f"  {name:<17} continuous D {rows[-1]['D_mm']} t {rows[-1]['t_mm']} mm: "
            f"{rows[-1]['energy_J']:.2f} J | standard D {rows[-1]['std_D_mm']} t "
            f"{rows[-1]['std_t_mm']} mm: {rows[-1]['std_energy_J']:.2f} J, ratio "
            f"{rows[-1]['std_stress_ratio']:.3f}")
    return rows


def main(argv=None):
    from pkmjax.sections import catalogue as TC
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("study", help="a tilt sweep's output directory (study.json, runs/)")
    p.add_argument("--materials", nargs="+", default=["aluminium"], choices=list(TC.MATERIALS),
                   help="tube materials to compare (pkmjax.sections.catalogue.MATERIALS)")
    p.add_argument("--out", help="CSV to write (default: <study>/standard_tubes.csv)")
    p.add_argument("--cache-dir", default=os.environ.get("PKMJAX_CACHE", "~/.cache/pkmjax/jax"))
    a = p.parse_args(argv)
    study = Path(a.study)
    if not (study / "study.json").exists():
        raise ValueError(f"{study}: no study.json (not a tilt sweep's output directory)")
    init_jax(a.cache_dir)
    from pkmjax.synthesis.types import VALID_BELOW
    settings = json.loads((study / "study.json").read_text())
    runs = sorted((study / "runs").glob("*.json"))
    rows = []
    for i, f in enumerate(runs):
        rec = json.loads(f.read_text())
        if not rec["row"].get("valid", rec["row"]["best_fitness"] < VALID_BELOW):
            print(f"[{i + 1}/{len(runs)}] {f.stem}: not valid, skipped", flush=True)
            continue
        print(f"[{i + 1}/{len(runs)}] {f.stem}: {rec['row']['energy_J']:.2f} J", flush=True)
        rows += size_run(rec, settings, tuple(a.materials),
                         log=lambda s: print(s, flush=True))
    out = Path(a.out) if a.out else study / "standard_tubes.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    write_results(out, rows, list(FIELDS))
    print(f"wrote {out} ({len(rows)} rows)")
    return 0


if __name__ == "__main__":
    run_command(main)
