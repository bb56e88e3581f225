"""Verify exported designs in MuJoCo: loop closure, inverse dynamics and forward tracking.

    python -m experiments.mujoco_check --robots I II III IV 6-UPS --out studies/export

For every robot (the paper robots' example designs, and a 6-UPS), at pkmjax's IK solutions
of the cube's corners: the welds' largest residual and the end-effector site's pose error
(:func:`closure_errors`); the actuator forces and weld forces solved from MuJoCo's mass
matrix, bias forces and weld Jacobian against pkmjax's (:func:`inverse_dynamics_errors`);
and the platform's tracking error in MuJoCo's forward simulation of the cube path with
the export's controller (pkmjax's actuator forces as feed-forward plus the PD loop, at a
1 ms step; :func:`tracking`).  Writes ``mujoco_check.csv``.  ``tests/test_export.py`` asserts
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
    tracking,
)

ROBOTS = ("I", "II", "III", "IV", "6-UPS", "6-RUS", "6-PUS")
# designs of the synthesis files in examples/ (the synthesis studies' best runs,
# studies/synthesis/<name>/runs/rep_0.json); "6-PUS-cond592": the 6-PUS without a condition
# limit, condition number 592 (studies/synthesis/6-PUS_no_condition_limit)
SYNTHESISED = {
    "6-RUS": ("examples/6-RUS.toml", [
        1.0, 0.458132039405, 0.0, 1.0, 0.175638956796, 0.508806333145, 0.243599628135,
        0.338214548619, 0.66587145544]),
    "6-PUS": ("examples/6-PUS.toml", [
        0.916728763564, 0.852012236119, 0.091604573406, 0.377490090295, 0.699849896817,
        0.361271502343, 0.89854662423, 0.419570889465, 0.516584488848, 1.0, 0.801952822364,
        0.657975263896]),
    "6-PUS-cond592": ("examples/6-PUS.toml", [
        0.91020609996, 1.0, 0.0, 0.369407719884, 0.718111793599, 1.0, 0.722638495676,
        0.531202567252, 0.49533772593, 0.865618265138, 0.85828351262, 0.547048197365]),
}


def example_robot(name: str):
    """A paper robot's example design, a 6-UPS hexapod (base joints in pairs) or a design of
    :data:`SYNTHESISED`, with joint housings (the default ones of
    :class:`pkmjax.model.mass.MassModel` where the mass model has none)."""
    import jax.numpy as jnp

    from pkmjax import paper
    from pkmjax.model import mass
    from pkmjax.synthesis import design
    from pkmjax.task.tasks import placement
    from pkmjax.task.trajectory import cube_corners
    if name in SYNTHESISED:
        from pkmjax.io import synthesis_file as syn
        path, u = SYNTHESISED[name]
        path = Path(__file__).resolve().parent.parent / path
        space = syn.build_problem(path, syn.load_config(path))[0].space
        space = space.replace(mass_model=mass.with_default_housings(space.mass_model))
        return space.to_robot(jnp.asarray(u))
    if name != "6-UPS":
        space = paper.design_space(name)
        space = space.replace(mass_model=mass.with_default_housings(space.mass_model))
        return space.to_robot(jnp.asarray(paper.EXAMPLE_DESIGNS[name]))
    Lref, wp = placement(cube_corners(0.0, (0.5, 0.5, 0.0), 0.3))
    space = design.DesignSpace.create(
        "UPS", base="G6", platform="P1", r_base=(0.3, 1.5), r_plf=(0.1, 0.6),
        base_parameters=[(0.1, 0.8)], p_scale=None, prismatic_limits=(0.3, 4.0),
        reference_length=Lref, world_pos=tuple(wp), mass_model=mass.MassModel())
    return space.to_robot(jnp.asarray([0.3, 0.2, 0.7]))



def check(name: str, with_tracking: bool = True, dt: float = 1e-3) -> dict:
    """Every check of one robot (:data:`ROBOTS`) as a dict of the largest errors, with the
    simulation's wall time and the condition number along the path."""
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
    if with_tracking:
        try:
            import jax.numpy as jnp

            from pkmjax.dynamics.unified import condition_number
            from pkmjax.kinematics.closure import inverse_jacobian
            sim, ref, _ = tracking(robot, dt=dt)
            cond = condition_number(inverse_jacobian(export.exported_robot(robot),
                                                     jnp.asarray(ref.q), jnp.asarray(ref.x)))
            row.update(sim.summary(ref), condition=float(np.max(cond)), dt=ref.dt,
                       note="" if sim.within() else "not within the tolerances")
        except ValueError as e:  # no trajectory to track
            row.update(note=str(e))
    return row


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robots", nargs="+", default=list(ROBOTS),
                   choices=list(ROBOTS) + [k for k in SYNTHESISED if k not in ROBOTS])
    p.add_argument("--no-tracking", action="store_true")
    p.add_argument("--dt", type=float, default=1e-3, help="MuJoCo's step of the tracking (s)")
    p.add_argument("--out", default="results/mujoco_check")
    p.add_argument("--cache-dir", default="")
    a = p.parse_args(argv)
    init_jax(a.cache_dir)
    rows = []
    for name in a.robots:
        rows.append(check(name, not a.no_tracking, a.dt))
        print(", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
                        for k, v in rows[-1].items()), flush=True)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    name = "mujoco_check.csv" if a.dt == 1e-3 else f"mujoco_check_dt{a.dt:g}.csv"
    with open(out / name, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {out / name}")
    return 0


if __name__ == "__main__":
    run_command(main)
