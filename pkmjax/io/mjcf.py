"""Export a design to MuJoCo's MJCF: every leg a kinematic tree, loops closed by welds.

The model (:func:`to_mjcf`):

- a static body ``base`` at the robot base frame 0 in the world (``world_pos``,
  ``world_rot``);
- leg i (1-based) as bodies ``leg{i}_link{j}``, j = 1..n: body j is the MDH frame j of the
  leg at joint value 0 relative to frame j-1 (the first relative to the base coupling frame
  A_i), i.e. position (a_j, -sin(alpha_j) d_j, cos(alpha_j) d_j) and orientation
  Rx(alpha_j) Rz(theta_j) (plus the joint's offset), with joint ``leg{i}_q{j}`` (hinge or
  slide) along its z axis; so MuJoCo's qpos of every joint equals pkmjax's q;
- body j's inertia is pkmjax's link j (mass, centre of mass and inertia in frame j); the
  links' tubes as capsules from the frame origin along the constant offset to frame j + 1;
- the platform ``platform`` as a child of leg 1's last body (frame n of leg 1 is the coupling
  frame B_1), with the platform's and payload's inertia and a site ``ee`` at the
  end-effector frame E; the other legs are closed by ``weld`` equality constraints between
  their last body and the platform at the coupling frame B_i (six equations per leg, the
  closure of pkmjax's constraints, eq. 4);
- a motor on the actuated joint of every leg (``act{i}``, force or torque in N or N m);
- the keyframe ``start`` with ``q_start`` (m, n); gravity from the robot (world frame).

MuJoCo needs positive masses and inertias on moving bodies; bodies that pkmjax models
massless (joints inside a spherical or universal joint, prismatic legs) get ``min_mass``
and ``min_inertia`` (:func:`exported_robot` gives the robot with the same values, for
comparisons).  Contacts are off: this is a model of the mechanism, not of its environment.
"""
from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import jax.numpy as jnp
import numpy as np

from pkmjax.model.robot import ParallelRobot

__all__ = ["exported_robot", "to_mjcf", "write_mjcf", "joint_names", "actuator_names"]


def _rotx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rotz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _quat(R):
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, float)
    t = np.trace(R)
    if t > 0:
        w = np.sqrt(1 + t) / 2
        q = [w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
             (R[1, 0] - R[0, 1]) / (4 * w)]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        r = np.sqrt(1 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0] * 4
        q[0] = (R[k, j] - R[j, k]) / (2 * r)
        q[1 + i] = r / 2
        q[1 + j] = (R[j, i] + R[i, j]) / (2 * r)
        q[1 + k] = (R[k, i] + R[i, k]) / (2 * r)
    q = np.asarray(q)
    return q / np.linalg.norm(q)


def _f(v):
    return " ".join(f"{float(x):.17g}" for x in np.ravel(v))


def exported_robot(robot: ParallelRobot, min_mass: float = 1e-9,
                   min_inertia: float = 1e-12) -> ParallelRobot:
    """The robot with the inertia the MJCF carries: link masses at least ``min_mass`` (kg)
    and inertias at least ``min_inertia`` (kg m^2) on the diagonal where pkmjax has none."""
    m = np.asarray(robot.link_mass, float)
    inertia = np.asarray(robot.link_inertia, float).copy()
    small = m < min_mass
    mass = np.where(small, min_mass, m)
    eye = np.eye(3) * min_inertia
    inertia = np.where(small[..., None, None], eye, inertia)
    com = np.where(small[..., None], 0.0, np.asarray(robot.link_com, float))
    return robot.replace(link_mass=jnp.asarray(mass), link_inertia=jnp.asarray(inertia),
                         link_com=jnp.asarray(com))


def joint_names(robot: ParallelRobot):
    """Names of the joints in MuJoCo's qpos order: leg by leg, joint by joint."""
    return [f"leg{i + 1}_q{j + 1}" for i in range(robot.n_legs) for j in range(robot.n_joints)]


def actuator_names(robot: ParallelRobot):
    return [f"act{i + 1}" for i in range(robot.n_legs)]


def _inertial(mass, com, inertia):
    I = np.asarray(inertia, float)
    I = (I + I.T) / 2
    return (f'<inertial pos="{_f(com)}" mass="{float(mass):.17g}" fullinertia="'
            f'{_f([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}"/>')


def to_mjcf(robot: ParallelRobot, q_start, *, name: str = "pkmjax_robot",
            tube_radius: float | None = 0.01335, timestep: float = 1e-3,
            min_mass: float = 1e-9, min_inertia: float = 1e-12) -> str:
    """MJCF (a string) of ``robot`` (unbatched) with the start configuration ``q_start``
    (m, n) as keyframe ``start``; see the module docstring for the model.

    Args:
        robot: the design (e.g. ``DesignSpace.to_robot(u)``).
        q_start: (m, n) joint values of a closed configuration (rad, m).
        tube_radius: capsule radius of the link tubes (m); None: no geoms.
        timestep: MuJoCo's integration time step (s); the welds are stiff (time constant
            two steps, impedance 0.9999), so that the loops stay closed in simulation.
        min_mass, min_inertia: see :func:`exported_robot`.

    Returns:
        The MJCF text; ``mujoco.MjModel.from_xml_string`` loads it."""
    r = exported_robot(robot, min_mass, min_inertia)
    m, n = r.n_legs, r.n_joints
    q_start = np.asarray(q_start, float)
    if q_start.shape != (m, n):
        raise ValueError(f"q_start must have shape (m, n) = ({m}, {n}), got {q_start.shape}")
    if not np.all(np.isfinite(q_start)):
        raise ValueError("q_start must be finite")
    arr = lambda v: np.asarray(v, float)
    al, a, th, d, off = (arr(getattr(r, k)) for k in
                         ("dh_alpha", "dh_a", "dh_theta", "dh_d", "dh_offset"))
    pris = r.prismatic
    base_pos, base_rot = arr(r.base_pos), arr(r.base_rot)
    plf_pos, plf_rot = arr(r.plf_pos), arr(r.plf_rot)
    lm, lc, li = arr(r.link_mass), arr(r.link_com), arr(r.link_inertia)
    out = [f"<mujoco model={quoteattr(name)}>",
           '  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>',
           f'  <option timestep="{timestep:.17g}" gravity="{_f(r.gravity)}" '
           'integrator="implicitfast">', '    <flag contact="disable"/>', "  </option>",
           "  <worldbody>",
           f'    <body name="base" pos="{_f(r.world_pos)}" quat="{_f(_quat(r.world_rot))}">']
    welds = []
    for i in range(m):
        depth = 0
        for j in range(n):
            s = pris[i, j] > 0
            dj = d[i, j] + (off[i, j] if s else 0.0)
            pos = np.array([a[i, j], -np.sin(al[i, j]) * dj, np.cos(al[i, j]) * dj])
            R = _rotx(al[i, j]) @ _rotz(th[i, j] + (0.0 if s else off[i, j]))
            if j == 0:
                pos, R = base_pos[i] + base_rot[i] @ pos, base_rot[i] @ R
            ind = "  " * (3 + depth)
            out.append(f'{ind}<body name="leg{i + 1}_link{j + 1}" pos="{_f(pos)}" '
                       f'quat="{_f(_quat(R))}">')
            # no joint limits: the synthesis checked the ranges, and limit forces would
            # enter the dynamics
            out.append(f'{ind}  <joint name="leg{i + 1}_q{j + 1}" type='
                       f'"{"slide" if s else "hinge"}" axis="0 0 1"/>')
            out.append(f"{ind}  " + _inertial(lm[i, j], lc[i, j], li[i, j]))
            if tube_radius and j + 1 < n:
                nxt = np.array([a[i, j + 1], -np.sin(al[i, j + 1]) * d[i, j + 1],
                                np.cos(al[i, j + 1]) * d[i, j + 1]])
                if np.linalg.norm(nxt) > 0:
                    out.append(f'{ind}  <geom type="capsule" fromto="0 0 0 {_f(nxt)}" '
                               f'size="{tube_radius:.17g}" rgba="0.3 0.5 0.8 1"/>')
            depth += 1
        ind = "  " * (3 + depth)
        if i == 0:
            # platform frame P in the coupling frame B_1 (= leg 1's frame n)
            Rp = plf_rot[0].T
            pp = -Rp @ plf_pos[0]
            out.append(f'{ind}<body name="platform" pos="{_f(pp)}" quat="{_f(_quat(Rp))}">')
            out.append(f"{ind}  " + _inertial(r.plf_mass, r.plf_com, r.plf_inertia))
            out.append(f'{ind}  <site name="ee" pos="{_f(r.ee_pos)}" '
                       f'quat="{_f(_quat(r.ee_rot))}" size="0.01"/>')
            for k in range(m):
                out.append(f'{ind}  <site name="B{k + 1}" pos="{_f(plf_pos[k])}" '
                           f'quat="{_f(_quat(plf_rot[k]))}" size="0.005"/>')
            out.append(f"{ind}</body>")
        else:
            # the platform (body2) in leg i's frame n (body1): the inverse of B_i in P
            Rp = plf_rot[i].T
            # body1's origin is B_i: the weld's force multipliers are the cut force there
            welds.append(f'    <weld name="close{i + 1}" body1="leg{i + 1}_link{n}" '
                         f'body2="platform" relpose="{_f(-Rp @ plf_pos[i])} '
                         f'{_f(_quat(Rp))}" solref="{2 * timestep:.17g} 1" '
                         'solimp="0.9999 0.9999 0.001 0.5 2"/>')
        for k in range(depth - 1, -1, -1):
            out.append("  " * (3 + k) + "</body>")
    out += ["    </body>", "  </worldbody>", "  <equality>"] + welds + ["  </equality>",
                                                                        "  <actuator>"]
    for i, j in enumerate(r.actuated):
        out.append(f'    <motor name="act{i + 1}" joint="leg{i + 1}_q{j + 1}" gear="1"/>')
    out += ["  </actuator>", "  <keyframe>",
            f'    <key name="start" qpos="{_f(q_start)}"/>', "  </keyframe>", "</mujoco>"]
    return "\n".join(out) + "\n"


def write_mjcf(path, robot: ParallelRobot, q_start, **kw) -> Path:
    """:func:`to_mjcf` written to ``path``; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(to_mjcf(robot, q_start, **kw))
    return path
