"""A synthesised design as MuJoCo files: its MJCF model (:mod:`pkmjax.io.mjcf`) and its
trajectory with pkmjax's actuator forces as CSV (``experiments.export``)."""
from __future__ import annotations

import csv
import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from pkmjax.dynamics import mobility as DM
from pkmjax.dynamics import unified as Dy
from pkmjax.io import mjcf as export
from pkmjax.kinematics import closure as K
from pkmjax.kinematics import mobility_ik as MIK
from pkmjax.model import mass as Ms
from pkmjax.sections.tubes import with_tubes
from pkmjax.synthesis.ladder import STAGE_NAMES, STAGES
from pkmjax.synthesis.objectives import OBJECTIVES
from pkmjax.synthesis.problem import Problem

__all__ = ["exported_design", "export_design"]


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


def export_design(space, task, u, out: Path, name: str, tubes=None,
                  timestep: float = export.TIMESTEP,
                  bandwidth_hz: float | None = None):
    """MJCF and trajectory CSV of design u (n,) of ``space`` on ``task``; returns
    (xml path, csv path).  ``tubes`` (C, 2) [m]: the link tubes a nested cross-section
    design chose for it (the run's ``tubes_m``); ``timestep`` (s) MuJoCo's step and
    ``bandwidth_hz`` the PD loop's (:func:`pkmjax.io.mjcf.pd_gains`).  The CSV holds time
    (s), the platform pose (m, rad), every joint's value (MuJoCo's qpos order), the actuated
    joints' velocities and the actuator forces of the exported robot
    (:func:`exported_design`); for a lower-mobility space those of its class
    (:mod:`pkmjax.kinematics.mobility_ik`, :mod:`pkmjax.dynamics.mobility`)."""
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
    after_stress = range(STAGE_NAMES.index("stress") + 1, len(STAGES) + len(OBJECTIVES) + 1)
    if not rep.valid and not (nested and rep.stage in after_stress):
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
    cls = getattr(space, "mobility", "3T3R")
    if cls == "3T3R":
        x, xd, xdd = (np.asarray(v)[:T] for v in (task.x, task.xd, task.xdd))
        q = jnp.asarray(rep.q[:T])
        qd = K.joint_velocities(robot, q, x, xd)
        qdd = K.joint_accelerations(robot, q, x, xd, xdd)
        tau = np.asarray(Dy.inverse_dynamics(robot, q, qd, qdd, x, xd, xdd).tau_a)
    else:
        # the class's motion from the synthesis's start configuration: x carries the free
        # coordinates as the structure moves them (3T2R), from the pose leg 1 places
        q0 = jnp.asarray(rep.q[0])
        tr = MIK.trajectory_ik(robot, task, q0, cls, x0=K.platform_pose(robot, q0))
        x, xd, xdd = (np.asarray(v)[:T] for v in (tr.x, tr.xd, tr.xdd))
        q, qd, qdd = (v[:T] for v in (tr.q, tr.qd, tr.qdd))
        tau = np.asarray(DM.inverse_dynamics(robot, q, qd, qdd, x, xd, xdd, cls).tau_a)
    kw = {} if bandwidth_hz is None else dict(bandwidth_hz=bandwidth_hz)
    gains = export.pd_gains(robot, q[0], x[0], cls=cls, **kw)
    xml = export.write_mjcf(out, designed, np.asarray(q[0]), name=name, tube_radius=radius,
                            gains=gains, timestep=timestep, cls=cls)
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
