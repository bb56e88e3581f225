"""Simulate an exported design in MuJoCo along its trajectory, with the model's controller.

    python -m experiments.simulate studies/paper_tilt_sweep/parts/tilt_0_30/runs/III_0_0.json \
        --out results/simulate
    python -m experiments.simulate studies/synthesis/6-RUS/runs/rep_0.json \
        --space examples/6-RUS.toml --video

Exports the design as ``experiments.export`` does (MJCF with feed-forward motors and a PD
loop, :mod:`pkmjax.io.mjcf`; trajectory CSV), then steps MuJoCo at ``--dt`` (default the
export's 0.25 ms; at 1 ms the tracking holds, the loops drift to about 1e-5) from the
model's keyframe along the trajectory resampled at that step (pkmjax's trajectory IK and
inverse dynamics: the feed-forward of every step, :mod:`pkmjax.io.simulate`).  Reports the
largest platform position and orientation error, the loops' largest residual, how much the
PD loop added to pkmjax's forces, the agreement of MuJoCo's inverse dynamics with pkmjax's
along the trajectory and the design's condition number (stage 9); a design that misses the
tolerances (:data:`pkmjax.io.simulate.TOLERANCES`) is reported with its condition number.
Writes ``<name>_simulation.csv`` (per step: errors, residual, MuJoCo's and pkmjax's forces),
``<name>_simulation.png``, ``<name>_simulation.json`` and, with ``--video``, a GIF rendered
by MuJoCo's offscreen renderer (``MUJOCO_GL=egl``).
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from pkmjax.backend.compile import init_jax
from pkmjax.io.cli import run_command


def simulate_run(run: Path, space_file=None, dt: float = 2.5e-4,
                 out: Path = Path("results/simulate"),
                 video: bool = False, bandwidth_hz: float | None = None) -> dict:
    """Export, simulate and report one run file; returns the summary (also written)."""
    import jax.numpy as jnp
    import mujoco

    from pkmjax.dynamics import unified as Dy
    from pkmjax.io import mjcf, mujoco_check, simulate
    from pkmjax.io.design_export import export_design, exported_design
    from pkmjax.kinematics import closure as K
    from pkmjax.kinematics import mobility as MB
    from pkmjax.paper.run_files import load_run
    from pkmjax.viz import mujoco_model

    t0 = time.perf_counter()
    d = load_run(run, space_file)                       # the study's sample time
    d_dt = load_run(run, space_file, ts=dt)             # the same task at MuJoCo's step
    out.mkdir(parents=True, exist_ok=True)
    xml, _ = export_design(d.space, d.task, d.u, out / f"{d.label}.xml", d.label, tubes=d.tubes,
                           timestep=dt, bandwidth_hz=bandwidth_hz)
    M = mujoco.MjModel.from_xml_path(str(xml))
    designed, _ = exported_design(d.space, d.u, d.tubes if d.space.sections is not None
                                  and d.space.sections.mode == "nested" else None)
    robot = mjcf.exported_robot(designed)
    q0 = M.key_qpos[0].reshape(robot.n_legs, robot.n_joints)
    cls = d.space.mobility
    ref = simulate.reference(robot, d_dt.task, q0, cls, x_start=K.platform_pose(robot, q0))
    sim = simulate.simulate(M, ref)
    row = dict(run=str(run), robot=d.what, mobility=cls, dt=dt, samples=len(ref.x),
               **sim.summary(ref))
    k = np.linspace(0, len(ref.x) - 1, 40).astype(int)
    if cls == "3T3R":
        row["force_agreement"] = float(mujoco_check.inverse_dynamics_errors(
            M, robot, ref.x[k], ref.q[k], ref.xd[k], ref.xdd[k])[0])
        cond = np.asarray(Dy.condition_number(K.inverse_jacobian(robot, jnp.asarray(ref.q),
                                                                 jnp.asarray(ref.x))))
    else:  # virtual work on the loops' admissible motions (overconstrained loops too)
        row["force_agreement"] = float(mujoco_check.actuator_force_error(
            M, ref.q[k], ref.qd[k], ref.qdd[k], ref.tau[k]))
        cond = np.asarray(MB.mobility_check(robot, jnp.asarray(ref.q), jnp.asarray(ref.x),
                                            cls).cond)
    row["condition"] = float(cond.max())
    row["cond_limit"] = float(d.limits.cond_limit)
    row["within_tolerances"] = bool(sim.within())
    row["tolerances"] = simulate.tolerances(dt)
    row["residual_tolerance"] = row["tolerances"]["loop_residual"]
    row["total_s"] = time.perf_counter() - t0
    base = out / f"{d.label}_simulation"
    with open(base.with_suffix(".csv"), "w", newline="") as f:
        w = csv.writer(f)
        m = ref.tau.shape[1]
        w.writerow(["t", "position_error_m", "rotation_error_deg", "loop_residual"]
                   + [f"tau_mujoco{i + 1}" for i in range(m)]
                   + [f"tau_pkmjax{i + 1}" for i in range(m)])
        for i in range(len(ref.x)):
            w.writerow([f"{sim.t[i]:.6g}"] + [f"{v:.9g}" for v in np.concatenate(
                [[sim.position_error[i], sim.rotation_error[i], sim.loop_residual[i]],
                 sim.tau[i], ref.tau[i]])])
    mujoco_model.plot_simulation(sim, ref, base.with_suffix(".png"), d.what)
    if video:
        try:
            row["video"] = str(mujoco_model.render_video(M, sim.qpos, ref.dt,
                                                         base.with_suffix(".gif")))
        except Exception as e:  # no OpenGL context: MuJoCo's renderer is unavailable
            row["video"] = f"not rendered: {type(e).__name__}: {e}"
    base.with_suffix(".json").write_text(json.dumps(row, indent=1) + "\n")
    return row


def report(row: dict) -> str:
    lines = [f"{row['robot']}: dt {row['dt']:g} s, {row['samples']} steps, "
             f"simulation {row['wall_s']:.1f} s",
             f"  platform error {row['position_mm']:.3g} mm, {row['rotation_deg']:.3g} deg; "
             f"loop residual {row['loop_residual']:.2g}",
             f"  PD added up to {100 * row['force_deviation']:.3g} % of pkmjax's forces; "
             f"MuJoCo's inverse dynamics = pkmjax's to {row['force_agreement']:.1g} (relative)",
             f"  condition number {row['condition']:.4g} (limit {row['cond_limit']:.4g})"]
    if not row["within_tolerances"]:
        lim = dict(row.get("tolerances") or {}) or dict(
            position_m=1e-3, rotation_deg=0.2, loop_residual=row.get("residual_tolerance", 1e-6))
        over = [f"{name} {v:.2g} > {tol:.2g}" for name, v, tol in (
            ("platform error (mm)", row["position_mm"], 1e3 * lim["position_m"]),
            ("rotation error (deg)", row["rotation_deg"], lim["rotation_deg"]),
            ("loop residual", row["loop_residual"], lim["loop_residual"])) if v > tol]
        lines.append("  NOT within the tolerances: " + ", ".join(over) + "; the design's "
                     f"condition number is {row['condition']:.4g}, "
                     f"{row['condition'] / row['cond_limit']:.0%} of the stage's limit"
                     + (" (near a singularity)" if row["condition"] > 0.1 * row["cond_limit"]
                        else ""))
    if "video" in row:
        lines.append(f"  video: {row['video']}")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", help="a run file (runs/*.json) of a tilt sweep or a synthesis")
    p.add_argument("--space", default=None, metavar="FILE",
                   help="the synthesis file (TOML/JSON) of a synthesis run file")
    p.add_argument("--dt", type=float, default=None,
                   help="MuJoCo's time step in s (default pkmjax.io.mjcf.TIMESTEP, 0.25 ms)")
    p.add_argument("--bandwidth", type=float, default=None,
                   help="the PD loop's bandwidth in Hz (default pkmjax.io.mjcf.BANDWIDTH_HZ)")
    p.add_argument("--out", default="results/simulate")
    p.add_argument("--video", action="store_true", help="also render a GIF (MuJoCo, EGL)")
    p.add_argument("--cache-dir", default=os.environ.get("PKMJAX_CACHE", "~/.cache/pkmjax/jax"))
    a = p.parse_args(argv)
    if a.dt is None:
        from pkmjax.io.mjcf import TIMESTEP
        a.dt = TIMESTEP
    if not a.dt > 0:
        raise ValueError(f"--dt must be positive, got {a.dt}")
    if a.video:
        os.environ.setdefault("MUJOCO_GL", "egl")
    init_jax(a.cache_dir)
    row = simulate_run(Path(a.run), a.space and Path(a.space), a.dt, Path(a.out), a.video,
                       a.bandwidth)
    print(report(row))
    print(f"wrote {Path(a.out)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    run_command(main)
