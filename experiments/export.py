"""Export a synthesised design to MuJoCo: the MJCF model and its trajectory as CSV.

    python -m experiments.export studies/paper_tilt_sweep/parts/tilt_0_30/runs/III_0_0.json \
        --out results/export/III_0_0.xml

The run file is a tilt sweep's (``row.robot``, ``row.nominal_tilt_deg``, ``u``; the study's
``study.json`` beside ``runs/`` gives the scenario and the sample time) or, with
``--space FILE``, a synthesis run's (``experiments.synthesise``: ``runs/rep_<k>.json`` and
the TOML/JSON file it was made from)::

    python -m experiments.export studies/synthesis/6-RUS/runs/rep_0.json \
        --space examples/6-RUS.toml --out results/export/6-RUS.xml
  Writes the MJCF
(:func:`pkmjax.io.mjcf.to_mjcf`, keyframe ``start`` at the trajectory's first sample) and,
beside it, ``<name>_trajectory.csv``: time (s), platform pose x (m, rad), every joint's value
in MuJoCo's qpos order (``leg<i>_q<j>``), the actuated joints' velocities (``leg<i>_qd<j>``)
and the actuator forces (``act<i>``, N or N m) of pkmjax's inverse dynamics: the model's
controller input ``ctrl = [act, q_ref, qd_ref]`` (``experiments.simulate`` runs it); with
``--render`` a drawing of the model in MuJoCo's start configuration (``<name>.png``).
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

from pkmjax.backend.compile import init_jax
from pkmjax.io.cli import run_command
from pkmjax.io.design_export import export_design
from pkmjax.paper.run_files import load_run
from pkmjax.viz.mujoco_model import render_start


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", help="a tilt sweep's run file (runs/*.json)")
    p.add_argument("--out", default=None, help="the MJCF file (default results/export/<run>.xml)")
    p.add_argument("--space", default=None, metavar="FILE",
                   help="the synthesis file (TOML/JSON) of a synthesis run file")
    p.add_argument("--render", action="store_true",
                   help="also draw the model in its start configuration from MuJoCo "
                        "(<name>.png; needs mujoco)")
    p.add_argument("--cache-dir", default=os.environ.get("PKMJAX_CACHE", "~/.cache/pkmjax/jax"))
    a = p.parse_args(argv)
    init_jax(a.cache_dir)
    d = load_run(Path(a.run), a.space and Path(a.space))
    out = Path(a.out) if a.out else Path("results/export") / f"{Path(a.run).stem}.xml"
    xml, path = export_design(d.space, d.task, d.u, out, d.label, tubes=d.tubes)
    print(f"wrote {xml} and {path}")
    if a.render:
        png = render_start(xml, xml.with_suffix(".png"), f"{d.what}: MuJoCo, keyframe start")
        print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    run_command(main)
