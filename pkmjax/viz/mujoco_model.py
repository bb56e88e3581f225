"""MuJoCo's view of an exported model drawn with matplotlib (``experiments.export
--render``).  ``mujoco`` is an optional dependency (the ``mujoco`` extra), imported where it
is used."""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

__all__ = ["render_start", "plot_simulation", "render_video", "plot_tracking_vs_condition"]


def render_start(xml: Path, png: Path, title: str = ""):
    """A matplotlib drawing of the MJCF model in its keyframe ``start``, from MuJoCo's own
    forward kinematics: the capsules (tubes), the body origins (joints) and the platform's
    coupling sites."""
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
    sites = np.asarray([D.site(k).xpos for k in range(M.nsite)
                        if M.site(k).name.startswith("B")])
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


def plot_simulation(sim, ref, png: Path, title: str = ""):
    """The simulation of :func:`pkmjax.io.simulate.simulate` over time: the platform's
    position and rotation error, the loops' residual, and MuJoCo's actuator forces (feed-
    forward plus PD, solid) over pkmjax's (dashed)."""
    fig, ax = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    ax[0].plot(sim.t, 1e3 * sim.position_error)
    ax[0].set_ylabel("position error [mm]")
    ax[1].plot(sim.t, sim.rotation_error, color="C1")
    ax[1].set_ylabel("rotation error [deg]")
    ax[2].semilogy(sim.t, np.maximum(sim.loop_residual, 1e-16), color="C2")
    ax[2].set_ylabel("loop residual [m, rad]")
    for i in range(ref.tau.shape[1]):
        ax[3].plot(sim.t, sim.tau[:, i], color=f"C{i}", lw=1)
        ax[3].plot(sim.t, ref.tau[:, i], color=f"C{i}", lw=1, ls="--")
    ax[3].set_ylabel("actuator force [N, N m]")
    ax[3].set_xlabel("t [s]")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(title or "MuJoCo simulation with the exported controller", fontsize=10)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return png


def render_video(M, qpos, dt: float, gif: Path, fps: int = 25, size=(360, 480)):
    """A GIF of the configurations ``qpos`` (T, nq) at step ``dt`` (s), ``fps`` frames per
    second, rendered by MuJoCo's offscreen renderer (needs an OpenGL context, e.g.
    ``MUJOCO_GL=egl``; a RuntimeError or mujoco.FatalError where there is none); the camera
    looks at the platform from a fixed distance."""
    import mujoco
    from PIL import Image

    D = mujoco.MjData(M)
    renderer = mujoco.Renderer(M, *size)
    cam = mujoco.MjvCamera()
    every = max(1, int(round(1 / (fps * dt))))
    frames = []
    for k in range(0, len(qpos), every):
        if not np.isfinite(qpos[k]).all():
            break
        D.qpos[:] = qpos[k]
        mujoco.mj_forward(M, D)
        if not frames:
            cam.lookat[:] = D.body("platform").xpos
            cam.distance = 1.6 * max(float(np.ptp(D.xpos[1:], 0).max()), 0.2)
            cam.azimuth, cam.elevation = 135.0, -20.0
        renderer.update_scene(D, cam)
        frames.append(Image.fromarray(renderer.render()))
    renderer.close()
    frames[0].save(gif, save_all=True, append_images=frames[1:], duration=1000 // fps, loop=0)
    return gif


def plot_tracking_vs_condition(rows, png: Path, tolerance_mm: float = 1.0):
    """The simulated platform position error over the condition number of designs (rows
    of ``experiments.simulation_study``: robot, condition, position_mm), one colour per
    robot, the tracking tolerance as a line; a simulation that diverged as a cross at the
    top."""
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    top = 1e4
    for k, rob in enumerate(sorted({r["robot"] for r in rows})):
        sel = [r for r in rows if r["robot"] == rob]
        cond = np.array([float(r["condition"]) for r in sel])
        err = np.array([float(r["position_mm"]) for r in sel])
        ok = np.isfinite(err)
        ax.loglog(cond[ok], np.maximum(err[ok], 1e-4), "o", color=f"C{k}", label=rob,
                  alpha=0.8)
        ax.loglog(cond[~ok], np.full((~ok).sum(), top), "x", color=f"C{k}", ms=9, mew=2)
    ax.text(0.02, 0.97, "x: diverged", transform=ax.transAxes, va="top", fontsize=8)
    ax.axhline(tolerance_mm, color="k", ls="--", lw=1, label=f"{tolerance_mm:g} mm")
    ax.set_xlabel("condition number of J^-1 along the path")
    ax.set_ylabel("largest platform position error in MuJoCo [mm]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)
    return png
