"""Verify exported designs in MuJoCo: loop closure, inverse dynamics and forward tracking.

    python -m experiments.mujoco_check --robots I II III IV 6-UPS --out studies/export

For every robot (the paper robots' example designs, and a 6-UPS), at pkmjax's IK solutions
of the cube's corners: the welds' largest residual and the end-effector site's pose error
(:func:`closure_errors`); the actuator forces and weld forces solved from MuJoCo's mass
matrix, bias forces and weld Jacobian against pkmjax's (:func:`inverse_dynamics_errors`);
and the platform's tracking error in MuJoCo's forward simulation of the cube path with
pkmjax's actuator forces as feed-forward plus a PD loop, and with the PD loop alone
(:func:`tracking_errors`).  Writes ``mujoco_check.csv``.  ``tests/test_export.py`` asserts
the same quantities.
"""
from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from pkmjax.backend.compile import init_jax
from pkmjax.io.cli import run_command
from pkmjax.io.mujoco_check import (
    closure_errors,
    corner_solutions,
    inverse_dynamics_errors,
    tracking_errors,
)

ROBOTS = ("I", "II", "III", "IV", "6-UPS")


def example_robot(name: str):
    """A paper robot's example design, or a 6-UPS hexapod (base joints in pairs)."""
    import jax.numpy as jnp

    from pkmjax import paper
    from pkmjax.synthesis import design
    from pkmjax.task.tasks import placement
    from pkmjax.task.trajectory import cube_corners
    if name != "6-UPS":
        return paper.robot_from_vector(name, paper.EXAMPLE_DESIGNS[name])
    Lref, wp = placement(cube_corners(0.0, (0.5, 0.5, 0.0), 0.3))
    space = design.DesignSpace.create(
        "UPS", base="G6", platform="P1", r_base=(0.3, 1.5), r_plf=(0.1, 0.6),
        base_parameters=[(0.1, 0.8)], p_scale=None, prismatic_limits=(0.3, 4.0),
        reference_length=Lref, world_pos=tuple(wp))
    return space.to_robot(jnp.asarray([0.3, 0.2, 0.7]))



def check(name: str, tracking: bool = True) -> dict:
    """Every check of one robot (:data:`ROBOTS`) as a dict of the largest errors."""
    import mujoco

    from pkmjax.io import mjcf as export
    from pkmjax.task.tasks import make_task
    robot = example_robot(name)
    x, q = corner_solutions(robot, make_task(0.0).corners)
    M = mujoco.MjModel.from_xml_string(export.to_mjcf(robot, q[0]))
    res, pos, rot = closure_errors(M, x, q)
    rng = np.random.default_rng(0)
    xd = rng.normal(size=x.shape) * np.array([0.3, 0.3, 0.3, 0.5, 0.5, 0.5])
    xdd = rng.normal(size=x.shape) * np.array([2, 2, 2, 3, 3, 3.0])
    e_tau, e_force, e_moment = inverse_dynamics_errors(M, export.exported_robot(robot), x, q,
                                                       xd, xdd)
    row = dict(robot=name, corners=len(q), weld_residual=res, site_position_m=pos,
               site_rotation=rot, tau_rel=e_tau, weld_force_rel=e_force,
               weld_moment_rel=e_moment)
    if tracking:
        try:
            (p1, r1), (p0, r0) = tracking_errors(robot)
            note = ""
        except ValueError as e:  # no trajectory to track
            (p1, r1), (p0, r0), note = (np.nan, np.nan), (np.nan, np.nan), str(e)
        row.update(track_ff_mm=p1 * 1e3, track_ff_deg=r1, track_pd_mm=p0 * 1e3,
                   track_pd_deg=r0, note=note)
    return row


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=ROBOTS)
    p.add_argument("--no-tracking", action="store_true")
    p.add_argument("--out", default="results/mujoco_check")
    p.add_argument("--cache-dir", default="")
    a = p.parse_args(argv)
    init_jax(a.cache_dir)
    rows = []
    for name in a.robots:
        rows.append(check(name, not a.no_tracking))
        print(", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
                        for k, v in rows[-1].items()), flush=True)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "mujoco_check.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {out / 'mujoco_check.csv'}")
    return 0


if __name__ == "__main__":
    run_command(main)
