"""A synthesised design as MuJoCo files: its MJCF model (:mod:`pkmjax.io.mjcf`) and its
trajectory with pkmjax's actuator forces as CSV (``experiments.export``); the run files of
the command lines read back (:func:`load_run`)."""
from __future__ import annotations

import csv
import json
import sys
from pathlib import Path
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from pkmjax.dynamics import unified as Dy
from pkmjax.io import mjcf as export
from pkmjax.kinematics import closure as K
from pkmjax.model import mass as Ms
from pkmjax.sections.tubes import with_tubes
from pkmjax.synthesis.ladder import STAGE_NAMES
from pkmjax.synthesis.problem import Problem
from pkmjax.synthesis.settings import default_limits

__all__ = ["RunDesign", "load_run", "exported_design", "export_design"]


class RunDesign(NamedTuple):
    """A run file's design: its space, task, design vector u (n,), the tubes a nested
    cross-section design chose (C, 2) or None, a label, a description and the problem's
    :class:`~pkmjax.synthesis.types.Limits`."""
    space: object
    task: object
    u: list
    tubes: list | None
    label: str
    what: str
    limits: object


def load_run(run: Path, space_file: Path | None = None, ts: float | None = None) -> RunDesign:
    """The design of a tilt sweep's run file (``row.robot``, ``row.nominal_tilt_deg``,
    ``u``; the ``study.json`` beside ``runs/`` gives the scenario and the sample time) or,
    with ``space_file``, of a synthesis run's (``experiments.synthesise``); the task sampled
    at ``ts`` (s; default the study's)."""
    from pkmjax.task.tasks import make_task

    run = Path(run)
    if not run.exists():
        raise ValueError(f"{run}: no such run file")
    rec = json.loads(run.read_text())
    study = run.parent.parent / "study.json"
    st = json.loads(study.read_text()) if study.exists() else {}
    if space_file is not None:
        from pkmjax.io import synthesis_file as syn
        problem, _ = syn.build_problem(Path(space_file), syn.load_config(Path(space_file)),
                                       ts if ts is not None else st.get("ts"))
        if list(problem.space.variables) != rec.get("variables"):
            raise ValueError(f"{space_file}: its design space's variables "
                             f"{list(problem.space.variables)} are not the run's "
                             f"{rec.get('variables')}")
        space, task, what = problem.space, problem.task, problem.space.label
        limits = problem.limits
    else:
        if "robot" not in rec.get("row", {}):
            raise ValueError(f"{run}: not a tilt sweep's run file; for a synthesis run pass "
                             f"its file with --space")
        robot, tilt = rec["row"]["robot"], float(rec["row"]["nominal_tilt_deg"])
        scenario = st.get("scenario", "paper")
        from pkmjax.paper.sweep import design_space
        space = design_space(robot, dict(st, scenario=scenario))
        task = make_task(tilt, scenario, ts=ts if ts is not None else st.get("ts", 0.01))
        what = f"{space.label}, tilt {tilt:g} deg"
        limits = default_limits()
    return RunDesign(space, task, rec["u"], rec.get("tubes_m"), f"{space.label}_{run.stem}",
                     what, limits)


def exported_design(space, u, tubes=None):
    """(robot, note): the robot of design u (n,) that the export writes, with joint housings
    (the mass model's; :func:`pkmjax.model.mass.with_default_housings` where it has none)
    and a nested design's ``tubes`` (C, 2) [m]; ``note`` says where it differs from the
    synthesis's robot (or is empty)."""
    mm = space.mass_model
    note = ""
    if not Ms.has_housings(mm):
        mm = Ms.with_default_housings(mm)
        note = ("the design space's mass model has no joint housings (as the paper's); the "
                "export adds pkmjax.model.mass.MassModel's defaults (")
    sp = space.replace(mass_model=mm)
    robot = sp.to_robot(jnp.asarray(u, jnp.float64))
    if tubes is not None:
        robot = with_tubes(robot, sp.sections.space, jnp.asarray(tubes, jnp.float64), mm)
    if note:
        added = float(Ms.joint_housings(robot, mm).sum())
        note += (f"{added:.3g} kg on the joint bodies), so its dynamics and the forces "
                 "written with it are not the synthesis's; set the housings in the mass "
                 "model ([robot.mass] of a synthesis file) to synthesise with them")
    return robot, note


def export_design(space, task, u, out: Path, name: str, tubes=None, timestep: float = 1e-3,
                  bandwidth_hz: float | None = None):
    """MJCF and trajectory CSV of design u (n,) of ``space`` on ``task``; returns
    (xml path, csv path).  ``tubes`` (C, 2) [m]: the link tubes a nested cross-section
    design chose for it (the run's ``tubes_m``); ``timestep`` (s) MuJoCo's step and
    ``bandwidth_hz`` the PD loop's (:func:`pkmjax.io.mjcf.pd_gains`).  The CSV holds time
    (s), the platform pose (m, rad), every joint's value (MuJoCo's qpos order), the actuated
    joints' velocities and the actuator forces of the exported robot
    (:func:`exported_design`)."""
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
    designed, note = exported_design(space, u, tubes if nested else None)
    if note:
        print(f"note: {note}", file=sys.stderr)
    radius = (0.5 * space.mass_model.tube_diameter if tubes is None
              else 0.5 * float(jnp.max(jnp.asarray(tubes)[:, 0])))
    robot = export.exported_robot(designed)
    x, xd, xdd = (np.asarray(v)[:T] for v in (task.x, task.xd, task.xdd))
    q = jnp.asarray(rep.q[:T])
    qd = K.joint_velocities(robot, q, x, xd)
    qdd = K.joint_accelerations(robot, q, x, xd, xdd)
    tau = np.asarray(Dy.inverse_dynamics(robot, q, qd, qdd, x, xd, xdd).tau_a)
    gains = export.pd_gains(robot, q[0], x[0], **({} if bandwidth_hz is None
                                                   else dict(bandwidth_hz=bandwidth_hz)))
    xml = export.write_mjcf(out, designed, np.asarray(q[0]), name=name, tube_radius=radius,
                            gains=gains, timestep=timestep)
    path = out.with_name(out.stem + "_trajectory.csv")
    act = [(i, j) for i, j in enumerate(robot.actuated)]
    header = (["t", "x", "y", "z", "rx", "ry", "rz"] + export.joint_names(robot)
              + [f"leg{i + 1}_qd{j + 1}" for i, j in act] + export.actuator_names(robot))
    qd_a = np.asarray(qd)[:, [i for i, _ in act], [j for _, j in act]]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        qn = np.asarray(q).reshape(T, -1)
        for k in range(T):
            w.writerow([f"{k * float(task.dt):.6g}"] + [f"{v:.17g}" for v in np.concatenate(
                [x[k], qn[k], qd_a[k], tau[k]])])
    return xml, path
