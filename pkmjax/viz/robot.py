"""Matplotlib drawings: a robot in 3D on its trajectory, and the paper's study figures."""
from __future__ import annotations

import numpy as np

from pkmjax.collision.capsules import pose_points
from pkmjax.kinematics.legs import leg_forward_kinematics
from pkmjax.math.rotations import euler_xyz
from pkmjax.model.robot import ParallelRobot


def robot_points(robot: ParallelRobot, q, x):
    """World coordinates for drawing one pose: (legs (m, n+1, 3) from A_i through every joint
    origin, base polygon (m, 3), platform polygon (m, 3)).  q (m, n), x (6,)."""
    R0, r0 = np.asarray(robot.world_rot), np.asarray(robot.world_pos)
    _, pos = leg_forward_kinematics(robot, q)
    pos = np.asarray(pos) @ R0.T + r0
    A = np.asarray(robot.base_pos) @ R0.T + r0
    legs = np.concatenate([A[:, None], pos], axis=1)
    x = np.asarray(x)
    RE = np.asarray(euler_xyz(x[3:]))
    RP = RE @ np.asarray(robot.ee_rot).T
    rP = x[:3] - RP @ np.asarray(robot.ee_pos)
    B = rP + np.asarray(robot.plf_pos) @ RP.T
    return legs, A, B


def draw_robot(ax, robot: ParallelRobot, q, x, trajectory=None, color="C0", title=None):
    """Draw the legs link by link, base and platform as plates through their coupling points,
    on a 3D axis; optionally the trajectory (T, 6)."""
    legs, A, B = robot_points(robot, q, x)
    for leg in legs:
        ax.plot(leg[:, 0], leg[:, 1], leg[:, 2], "-o", color=color, ms=2, lw=1.5)
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    for poly, c in ((A, "k"), (B, color)):  # base and platform as plates
        p = np.vstack([poly, poly[:1]])
        ax.plot(p[:, 0], p[:, 1], p[:, 2], "-", color=c, lw=1)
        ax.add_collection3d(Poly3DCollection([np.asarray(poly)], facecolor=c, alpha=0.15,
                                             edgecolor="none"))
    if trajectory is not None:
        t = np.asarray(trajectory)
        ax.plot(t[:, 0], t[:, 1], t[:, 2], "-", color="C3", lw=0.8)
    pts = np.vstack([legs.reshape(-1, 3), B])
    mid, span = (pts.max(0) + pts.min(0)) / 2, (pts.max(0) - pts.min(0)).max() / 2 + 1e-3
    ax.set_xlim(mid[0] - span, mid[0] + span)
    ax.set_ylim(mid[1] - span, mid[1] + span)
    ax.set_zlim(mid[2] - span, mid[2] + span)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    if title:
        ax.set_title(title, fontsize=9)
    return ax


def draw_capsules(ax, geom, robot: ParallelRobot, q, highlight=None, color="C0"):
    """Draw the collision bodies of :mod:`pkmjax.collision.capsules` at one pose q (m, n): every
    capsule as a line of its diameter (at the axis' scale: radius in points from the axis
    limits, so set the limits first), the pair ``highlight`` (index into geom.pair_a /
    pair_b) in red with the shortest connection between the two segments dashed."""
    pts = np.stack([np.asarray(c) for c in pose_points(robot, np.asarray(q)[None])], -1)[0]
    lim = np.ptp(np.asarray(ax.get_xlim3d()))
    width = lambda r: max(1.0, 2 * r / lim * 72 * ax.figure.get_figwidth() * 0.6)
    hl = set() if highlight is None else {int(geom.pair_a[highlight]),
                                          int(geom.pair_b[highlight])}
    for b, (s, e) in enumerate(zip(geom.start, geom.end)):
        seg = pts[[s, e]]
        c = "C3" if b in hl else ("0.4" if geom.names[b].startswith(("base", "platform"))
                                  else color)
        ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], "-", color=c, lw=width(geom.radius[b]),
                alpha=0.9 if b in hl else 0.45, solid_capstyle="round")
    if highlight is not None:
        a, b = (pts[[geom.start[i], geom.end[i]]] for i in sorted(hl))
        t = np.linspace(0, 1, 401)[:, None]
        pa, pb = a[0] + t * (a[1] - a[0]), b[0] + t * (b[1] - b[0])
        d = np.sum((pa[:, None] - pb[None]) ** 2, -1)
        i, j = np.unravel_index(np.argmin(d), d.shape)
        ax.plot(*np.stack([pa[i], pb[j]]).T, "--", color="C3", lw=1)
    return ax
