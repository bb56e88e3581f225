"""A synthesised design as MuJoCo files: its MJCF model (:mod:`pkmjax.io.mjcf`) and its
trajectory with pkmjax's actuator forces as CSV (``experiments.export``)."""
from __future__ import annotations

import csv
import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from pkmjax.dynamics import unified as Dy
from pkmjax.io import mjcf as export
from pkmjax.kinematics import closure as K
from pkmjax.sections.tubes import with_tubes
from pkmjax.synthesis.ladder import STAGE_NAMES
from pkmjax.synthesis.problem import Problem

__all__ = ["export_design"]


def export_design(space, task, u, out: Path, name: str, tubes=None):
    """MJCF and trajectory CSV of design u (n,) of ``space`` on ``task``; returns
    (xml path, csv path).  ``tubes`` (C, 2) [m]: the link tubes a nested cross-section
    design chose for it (the run's ``tubes_m``)."""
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
