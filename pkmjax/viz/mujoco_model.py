"""MuJoCo's view of an exported model drawn with matplotlib (``experiments.export
--render``).  ``mujoco`` is an optional dependency (the ``mujoco`` extra), imported where it
is used."""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

__all__ = ["render_start"]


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
