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
from pkmjax.paper.standard_tubes import FIELDS, size_run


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
