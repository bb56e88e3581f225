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
in MuJoCo's qpos order (``leg<i>_q<j>``) and the actuator forces (``act<i>``, N or N m) of
pkmjax's inverse dynamics (the feed-forward a controller in MuJoCo would use); with
``--render`` a drawing of the model in MuJoCo's start configuration (``<name>.png``).
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import sys
from pathlib import Path

import numpy as np

from pkmjax.backend.compile import init_jax
from pkmjax.io.cli import run_command


def export_run(space, task, u, out: Path, name: str, tubes=None):
    """MJCF and trajectory CSV of design u (n,) of ``space`` on ``task``; returns
    (xml path, csv path).  ``tubes`` (C, 2) [m]: the link tubes a nested cross-section
    design chose for it (the run's ``tubes_m``)."""
    import jax.numpy as jnp

    from pkmjax.dynamics import unified as Dy
    from pkmjax.io import mjcf as export
    from pkmjax.kinematics import closure as K
    from pkmjax.sections.tubes import with_tubes
    from pkmjax.synthesis.ladder import STAGE_NAMES
    from pkmjax.synthesis.problem import Problem

    nested = space.sections is not None and space.sections.mode == "nested"
    if nested and tubes is None:
        raise ValueError("a design of a nested cross-section design needs its tubes "
                         "(the run's tubes_m)")
    # the trajectory of the ladder without collision stages (the MJCF is of the mechanism);
    # the motion does not depend on the tubes, so a nested design's is that of the space
    # without the inner optimisation, and only its stages from the stress stage on (which
    # the chosen tubes pass) may fail there
    problem = Problem(space.replace(collision=None, sections=None if nested else space.sections),
                      task)
    rep = problem.evaluate(np.asarray(u, float), with_trajectory=True)
    if not rep.valid and not (nested and rep.stage >= STAGE_NAMES.index("stress") + 1):
        print(f"warning: the design is not valid (stage {rep.stage}, {rep.stage_name}); "
              "exporting the part of the trajectory its IK solved", file=sys.stderr)
    T = int(rep.diagnostics.first_failure)
    if T == 0:
        raise ValueError("the design's trajectory IK did not start: nothing to export")
    designed = space.to_robot(jnp.asarray(u, jnp.float64))
    if nested:
        tubes = jnp.asarray(tubes, jnp.float64)
        designed = with_tubes(designed, space.sections.space, tubes, space.mass_model)
    radius = (0.5 * space.mass_model.tube_diameter if tubes is None
              else 0.5 * float(jnp.max(jnp.asarray(tubes)[:, 0])))
    robot = export.exported_robot(designed)
    x, xd, xdd = (np.asarray(v)[:T] for v in (task.x, task.xd, task.xdd))
    q = jnp.asarray(rep.q[:T])
    qd = K.joint_velocities(robot, q, x, xd)
    qdd = K.joint_accelerations(robot, q, x, xd, xdd)
    tau = np.asarray(Dy.inverse_dynamics(robot, q, qd, qdd, x, xd, xdd).tau_a)
    xml = export.write_mjcf(out, designed, np.asarray(q[0]), name=name, tube_radius=radius)
    path = out.with_name(out.stem + "_trajectory.csv")
    header = (["t", "x", "y", "z", "rx", "ry", "rz"]
              + export.joint_names(robot) + export.actuator_names(robot))
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        qn = np.asarray(q).reshape(T, -1)
        for k in range(T):
            w.writerow([f"{k * float(task.dt):.6g}"] + [f"{v:.17g}" for v in
                                                        np.concatenate([x[k], qn[k], tau[k]])])
    return xml, path


def render_start(xml: Path, png: Path, title: str = ""):
    """A matplotlib drawing of the MJCF model in its keyframe ``start``, from MuJoCo's own
    forward kinematics: the capsules (tubes), the body origins (joints) and the platform's
    coupling sites."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import mujoco

    M = mujoco.MjModel.from_xml_path(str(xml))
    D = mujoco.MjData(M)
    mujoco.mj_resetDataKeyframe(M, D, 0)
    mujoco.mj_forward(M, D)
    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d")
    for g in range(M.ngeom):
        if M.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            axis = D.geom_xmat[g].reshape(3, 3)[:, 2] * M.geom_size[g, 1]
            seg = np.stack([D.geom_xpos[g] - axis, D.geom_xpos[g] + axis])
            ax.plot(*seg.T, "-", color="C0", lw=3, solid_capstyle="round")
    pts = D.xpos[1:]
    ax.plot(*pts.T, "o", color="k", ms=2)
    sites = np.asarray([D.site(f"B{k + 1}").xpos for k in range(M.nu)])
    ring = np.vstack([sites, sites[:1]])
    ax.plot(*ring.T, "-", color="C1", lw=1.5)
    ax.plot(*D.site("ee").xpos, "*", color="C3", ms=10)
    allp = np.vstack([pts, sites])
    mid, span = (allp.max(0) + allp.min(0)) / 2, np.ptp(allp, 0).max() / 2 + 1e-3
    for set_lim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid):
        set_lim(c - span, c + span)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title or f"{M.nq} joints, {M.neq} welds (MuJoCo, keyframe start)", fontsize=9)
    fig.savefig(png, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return png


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
    run = Path(a.run)
    if not run.exists():
        raise ValueError(f"{run}: no such run file")
    init_jax(a.cache_dir)
    from pkmjax.task.tasks import make_task

    rec = json.loads(run.read_text())
    study = run.parent.parent / "study.json"
    st = json.loads(study.read_text()) if study.exists() else {}
    if a.space is not None:
        from pkmjax.io import synthesis_file as syn
        problem, settings = syn.build_problem(Path(a.space), syn.load_config(Path(a.space)),
                                              st.get("ts"))
        if list(problem.space.variables) != rec.get("variables"):
            raise ValueError(f"{a.space}: its design space's variables "
                             f"{list(problem.space.variables)} are not the run's "
                             f"{rec.get('variables')}")
        space, task = problem.space, problem.task
        what = f"{space.label}"
    else:
        if "robot" not in rec.get("row", {}):
            raise ValueError(f"{run}: not a tilt sweep's run file; for a synthesis run pass "
                             f"its file with --space")
        robot, tilt = rec["row"]["robot"], float(rec["row"]["nominal_tilt_deg"])
        scenario = st.get("scenario", "paper")
        from pkmjax.paper.sweep import design_space
        space = design_space(robot, dict(st, scenario=scenario))
        task = make_task(tilt, scenario, ts=st.get("ts", 0.01))
        what = f"{space.label}, tilt {tilt:g} deg"
    out = Path(a.out) if a.out else Path("results/export") / f"{run.stem}.xml"
    xml, path = export_run(space, task, rec["u"], out, f"{space.label}_{run.stem}",
                           tubes=rec.get("tubes_m"))
    print(f"wrote {xml} and {path}")
    if a.render:
        png = render_start(xml, xml.with_suffix(".png"), f"{what}: MuJoCo, keyframe start")
        print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    run_command(main)
