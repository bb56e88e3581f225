"""Export a design to MuJoCo's MJCF: every leg a kinematic tree, loops closed by welds.

The model (:func:`to_mjcf`):

- a static body ``base`` at the robot base frame 0 in the world (``world_pos``,
  ``world_rot``);
- leg i (1-based) as bodies ``leg{i}_link{j}``, j = 1..n: body j is the MDH frame j of the
  leg at joint value 0 relative to frame j-1 (the first relative to the base coupling frame
  A_i), i.e. position (a_j, -sin(alpha_j) d_j, cos(alpha_j) d_j) and orientation
  Rx(alpha_j) Rz(theta_j) (plus the joint's offset), with joint ``leg{i}_q{j}`` (hinge or
  slide) along its z axis; so MuJoCo's qpos of every joint equals pkmjax's q;
- body j's inertia is pkmjax's link j (mass, centre of mass and inertia in frame j), the
  last bodies of legs 2..m each with a share of the platform's (:func:`exported_robot`);
  the links' tubes as capsules from the frame origin along the constant offset to frame
  j + 1;
- the platform ``platform`` as a child of leg 1's last body (frame n of leg 1 is the coupling
  frame B_1), with the platform's and payload's inertia and a site ``ee`` at the
  end-effector frame E; the other legs are closed by ``weld`` equality constraints between
  their last body and the platform at the coupling frame B_i (six equations per leg, the
  closure of pkmjax's constraints, eq. 4);
- the controller, three actuators on the actuated joint of every leg: ``act{i}`` a motor
  (the feed-forward force or torque, N or N m), ``kp{i}`` a position servo and ``kv{i}`` a
  velocity servo; so ``ctrl = [tau_ff (m), q_ref (m), qd_ref (m)]`` gives each actuated
  joint ``tau_ff + kp (q_ref - q) + kv (qd_ref - qd)`` (:func:`pd_gains`: gains from the
  joint's reflected inertia and a bandwidth; the drives' apparent inertia where they are
  strongly coupled);
- the keyframe ``start`` with ``q_start`` (m, n); gravity from the robot (world frame).

Solver settings that keep the loops closed: the implicit-in-velocity integrator
(``implicitfast``, so the velocity servos are integrated implicitly), Newton's method to a
tolerance of 1e-12, stiff welds (time constant two steps, the least MuJoCo allows; damping
ratio 0.7, stiffer than critical damping yet stable at the step: 0.5, the step's deadbeat
limit, diverges for robot IV; impedance 0.9999).

Masses: MuJoCo's welds need every moving body to carry a physical mass; with bodies of
1e-9 kg the mass matrix's condition number reaches 1e13 and the welds' rotation rows turn
soft.  Joint bodies carry the joint housings of the mass model
(:func:`pkmjax.model.mass.joint_housings`; the export of a design adds the default housings
where the synthesis's mass model has none, :mod:`pkmjax.io.design_export`); a body still
lighter than :data:`MASS_FLOOR` gets that floor (a sphere of :data:`INERTIA_FLOOR`), with a
warning, and :func:`exported_robot` is pkmjax's robot with the same values, for
comparisons.  Contacts are off: this is a model of the mechanism, not of its environment.
"""
from __future__ import annotations

import warnings
from pathlib import Path
from typing import NamedTuple
from xml.sax.saxutils import quoteattr

import jax.numpy as jnp
import numpy as np

from pkmjax.dynamics.mobility import actuator_inertia as class_actuator_inertia
from pkmjax.dynamics.unified import actuator_inertia
from pkmjax.kinematics.closure import platform_pose
from pkmjax.kinematics.mobility import mobility_class
from pkmjax.model.robot import ParallelRobot

__all__ = ["MASS_FLOOR", "INERTIA_FLOOR", "TIMESTEP", "BANDWIDTH_HZ", "COUPLING_LIMIT",
           "PDGains", "pd_gains",
           "exported_robot", "light_bodies", "to_mjcf", "write_mjcf", "joint_names",
           "actuator_names"]

# the lightest body the export writes (kg) and its inertia (kg m^2: a solid sphere of 50 g
# and 25 mm radius): with these, the loops of the paper's robots stay closed at a time step
# of 1 ms
MASS_FLOOR = 0.05
INERTIA_FLOOR = 0.4 * MASS_FLOOR * 0.025**2
# MuJoCo's time step (s): its soft welds drift with the speed, by about dt^3 (along the
# paper's cube path 2e-7 at 0.25 ms, 1e-5 to 5e-5 at 1 ms, where the tracking is still
# within 0.5 mm); at this step the loops stay closed to 1e-6
TIMESTEP = 2.5e-4
# the PD loop's bandwidth (Hz): far below the welds' (1 / (2 dt) = 500 Hz at 1 ms), and the
# feed-forward carries the motion (20 Hz destabilises robot III at 1 ms)
BANDWIDTH_HZ = 10.0
# the drives' coupling M_a,ii (M_a^-1)_ii above which the PD gains come from their apparent
# inertia (pd_gains): the paper's robots and the 3T3R examples reach 1.5-21 and track with
# the diagonal gains (with the apparent ones, up to 21 times softer, robot II and the
# 6-UPS, 6-RUS and 6-PUS examples do not); near-singular 5-RPUR designs reach 280-2100,
# where the diagonal gains (kp up to 1e9 N/m) open the welds at 0.25 and at 1 ms and the
# apparent ones track
COUPLING_LIMIT = 100.0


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


def light_bodies(robot: ParallelRobot, mass_floor: float = MASS_FLOOR) -> list[str]:
    """Names of the leg bodies (``leg{i}_link{j}``) lighter than ``mass_floor`` (kg)."""
    m = np.asarray(robot.link_mass, float)
    return [f"leg{i + 1}_link{j + 1}" for i, j in np.argwhere(m < mass_floor)]


def _combine(m1, c1, I1, m2, c2, I2):
    """Two rigid parts as one body: mass, centre of mass, inertia about it (one frame)."""
    m = m1 + m2
    c = (m1 * c1 + m2 * c2) / m

    def shift(mk, d):
        return mk * (d @ d * np.eye(3) - np.outer(d, d))

    return m, c, I1 + shift(m1, c1 - c) + I2 + shift(m2, c2 - c)


def exported_robot(robot: ParallelRobot, mass_floor: float = MASS_FLOOR,
                   inertia_floor: float = INERTIA_FLOOR) -> ParallelRobot:
    """The robot with the inertia the MJCF carries, the same rigid mechanism as pkmjax's:

    - a link lighter than ``mass_floor`` (kg) gets that mass, its centre of mass at the joint
      frame's origin and the inertia ``inertia_floor`` (kg m^2) about every axis;
    - the platform's inertia (with the payload) is shared equally by the platform and the
      last bodies of legs 2..m, which the welds hold rigidly to it: pkmjax's actuator forces
      are unchanged, the welds' multipliers are this robot's cut wrenches, and no weld pulls
      on a body lighter than a share of the platform (a light body there makes the weld's
      rotation rows compliant: MuJoCo scales a constraint's softness with the inverse
      inertia of its bodies)."""
    lm = np.array(robot.link_mass, float)
    lc = np.array(robot.link_com, float)
    li = np.array(robot.link_inertia, float)
    small = lm < mass_floor
    lm = np.where(small, mass_floor, lm)
    li = np.where(small[..., None, None], np.eye(3) * inertia_floor, li)
    lc = np.where(small[..., None], 0.0, lc)
    m = robot.n_legs
    share = float(robot.plf_mass) / m
    c_P, I_P = np.asarray(robot.plf_com, float), np.asarray(robot.plf_inertia, float) / m
    plf_pos, plf_rot = np.asarray(robot.plf_pos, float), np.asarray(robot.plf_rot, float)
    for i in range(1, m):
        R = plf_rot[i]  # B_i in P
        lm[i, -1], lc[i, -1], li[i, -1] = _combine(
            lm[i, -1], lc[i, -1], li[i, -1], share, R.T @ (c_P - plf_pos[i]), R.T @ I_P @ R)
    return robot.replace(link_mass=jnp.asarray(lm), link_inertia=jnp.asarray(li),
                         link_com=jnp.asarray(lc), plf_mass=jnp.asarray(share),
                         plf_inertia=jnp.asarray(I_P))


class PDGains(NamedTuple):
    """Gains of the PD loop on the actuated joints: kp (m,) (N m/rad or N/m) and kv (m,)
    (N m s/rad or N s/m)."""
    kp: np.ndarray
    kv: np.ndarray


def pd_gains(robot: ParallelRobot, q, x=None, bandwidth_hz: float = BANDWIDTH_HZ,
             damping: float = 1.0, cls: str | None = None) -> PDGains:
    """PD gains for the actuated joints from their reflected inertia
    (:func:`pkmjax.dynamics.unified.actuator_inertia` M_a at q (m, n), platform pose x (6,),
    default the pose leg 1 places; for a lower-mobility ``cls``,
    :func:`pkmjax.dynamics.mobility.actuator_inertia`): kp = d_i w^2 and
    kv = 2 damping d_i w with w = 2 pi ``bandwidth_hz`` and d_i = M_a,ii, so every joint
    alone is a second-order loop of that bandwidth and damping ratio.

    Where the drives are strongly coupled, kappa_i = M_a,ii (M_a^-1)_ii above
    :data:`COUPLING_LIMIT` for some drive (kappa_i >= 1, equal for a drive that moves
    alone), d_i is the apparent inertia 1 / (M_a^-1)_ii instead, what drive i feels while
    the others exert no force: M_a^-1 K_p then has the diagonal w^2, so no mode of the
    closed loop is faster than sqrt(m) w, where the diagonal gains put the fastest at
    w sqrt(lambda_max(M_a^-1 diag M_a)) and pull the welds open."""
    if bandwidth_hz <= 0 or damping <= 0:
        raise ValueError(f"bandwidth_hz and damping must be positive, got {bandwidth_hz}, "
                         f"{damping}")
    q = jnp.asarray(q, jnp.float64)
    x = platform_pose(robot, q) if x is None else jnp.asarray(x, jnp.float64)
    if cls is None or mobility_class(cls).name == "3T3R":
        Ma = actuator_inertia(robot, q, x)
    else:
        Ma = class_actuator_inertia(robot, q, x, cls)
    Ma = np.asarray(Ma)
    if not np.all(np.isfinite(Ma)):
        raise ValueError("the actuated joints' inertia is not finite at the start "
                         "configuration (a singular pose?)")
    d = np.abs(np.diag(Ma))
    inv_diag = np.abs(np.diag(np.linalg.inv(0.5 * (Ma + Ma.T))))
    if np.max(d * inv_diag) > COUPLING_LIMIT:
        d = 1.0 / inv_diag
    w = 2 * np.pi * bandwidth_hz
    return PDGains(d * w**2, 2 * damping * d * w)


def joint_names(robot: ParallelRobot):
    """Names of the joints in MuJoCo's qpos order: leg by leg, joint by joint."""
    return [f"leg{i + 1}_q{j + 1}" for i in range(robot.n_legs) for j in range(robot.n_joints)]


def actuator_names(robot: ParallelRobot):
    """The feed-forward motors' names (the first m actuators; then ``kp{i}``, ``kv{i}``)."""
    return [f"act{i + 1}" for i in range(robot.n_legs)]


def _inertial(mass, com, inertia):
    I = np.asarray(inertia, float)
    I = (I + I.T) / 2
    return (f'<inertial pos="{_f(com)}" mass="{float(mass):.17g}" fullinertia="'
            f'{_f([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}"/>')


def to_mjcf(robot: ParallelRobot, q_start, *, name: str = "pkmjax_robot",
            tube_radius: float | None = 0.01335, timestep: float = TIMESTEP,
            gains: PDGains | None = None, cls: str | None = None) -> str:
    """MJCF (a string) of ``robot`` (unbatched) with the start configuration ``q_start``
    (m, n) as keyframe ``start``; see the module docstring for the model.

    Args:
        robot: the design (e.g. ``DesignSpace.to_robot(u)``).
        q_start: (m, n) joint values of a closed configuration (rad, m).
        tube_radius: capsule radius of the link tubes (m); None: no geoms.
        timestep: MuJoCo's integration time step (s); the welds are stiff (time constant
            two steps, impedance 0.9999), so that the loops stay closed in simulation.
        gains: the PD loop's gains; default :func:`pd_gains` at ``q_start``.
        cls: the robot's mobility class (:mod:`pkmjax.kinematics.mobility`; default
            3T3R); it enters the default gains only: the welds close every leg on all six
            rows, as pkmjax's constraints do for every class.

    Returns:
        The MJCF text; ``mujoco.MjModel.from_xml_string`` loads it.  Bodies lighter than
        :data:`MASS_FLOOR` get the floor, with a warning (:func:`exported_robot`)."""
    m, n = robot.n_legs, robot.n_joints
    q_start = np.asarray(q_start, float)
    if q_start.shape != (m, n):
        raise ValueError(f"q_start must have shape (m, n) = ({m}, {n}), got {q_start.shape}")
    if not np.all(np.isfinite(q_start)):
        raise ValueError("q_start must be finite")
    if not timestep > 0:
        raise ValueError(f"timestep must be positive, got {timestep}")
    light = light_bodies(robot)
    if light:
        names = ", ".join(light[:4]) + (", ..." if len(light) > 4 else "")
        warnings.warn(f"{len(light)} bodies ({names}) are lighter than {MASS_FLOOR} kg in "
                      f"pkmjax's model; the MJCF gives them {MASS_FLOOR} kg (MuJoCo's loops "
                      "need physical masses), so its dynamics are those of "
                      "exported_robot(robot); joint housings in the mass model "
                      "(pkmjax.model.mass) avoid the difference", stacklevel=2)
    r = exported_robot(robot)
    if gains is None:
        gains = pd_gains(r, q_start, cls=cls)
    kp, kv = (np.broadcast_to(np.asarray(g, float), (m,)) for g in gains)
    if not (np.all(kp >= 0) and np.all(kv >= 0) and np.all(np.isfinite(kp + kv))):
        raise ValueError(f"gains must be finite and non-negative, got kp {kp}, kv {kv}")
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
           'integrator="implicitfast" solver="Newton" iterations="100" tolerance="1e-12">',
           '    <flag contact="disable"/>', "  </option>",
           '  <visual><headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/></visual>',
           "  <worldbody>",
           f'    <body name="base" pos="{_f(r.world_pos)}" quat="{_f(_quat(r.world_rot))}">']
    welds = []
    for i in range(m):
        depth = 0
        for j in range(n):
            s = pris[i, j] > 0
            # the body's pose at the start configuration, with the joint's reference value
            # there (ref = q_start): MuJoCo computes its constraint scaling at qpos0 = ref,
            # so at a closed configuration, and qpos stays pkmjax's q
            q0 = q_start[i, j]
            dj = d[i, j] + (off[i, j] + q0 if s else 0.0)
            pos = np.array([a[i, j], -np.sin(al[i, j]) * dj, np.cos(al[i, j]) * dj])
            R = _rotx(al[i, j]) @ _rotz(th[i, j] + (0.0 if s else off[i, j] + q0))
            if j == 0:
                pos, R = base_pos[i] + base_rot[i] @ pos, base_rot[i] @ R
            ind = "  " * (3 + depth)
            out.append(f'{ind}<body name="leg{i + 1}_link{j + 1}" pos="{_f(pos)}" '
                       f'quat="{_f(_quat(R))}">')
            # no joint limits: the synthesis checked the ranges, and limit forces would
            # enter the dynamics
            out.append(f'{ind}  <joint name="leg{i + 1}_q{j + 1}" type='
                       f'"{"slide" if s else "hinge"}" axis="0 0 1" ref="{q0:.17g}"/>')
            out.append(f"{ind}  " + _inertial(lm[i, j], lc[i, j], li[i, j]))
            if tube_radius:  # the joint (geoms are visual: no mass, no contacts)
                out.append(f'{ind}  <geom type="sphere" size="{1.5 * tube_radius:.17g}" '
                           'rgba="0.6 0.6 0.6 1"/>')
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
            if tube_radius:
                rad = float(np.linalg.norm(plf_pos[:, :2], axis=1).max())
                out.append(f'{ind}  <geom type="cylinder" size="{rad:.17g} {tube_radius:.17g}" '
                           'rgba="0.8 0.5 0.3 0.8"/>')
            out.append(f'{ind}  <site name="ee" pos="{_f(r.ee_pos)}" '
                       f'quat="{_f(_quat(r.ee_rot))}" size="0.01"/>')
            for k in range(m):
                out.append(f'{ind}  <site name="B{k + 1}" pos="{_f(plf_pos[k])}" '
                           f'quat="{_f(_quat(plf_rot[k]))}" size="0.005"/>')
            out.append(f"{ind}</body>")
        else:
            # the platform's (body2's) orientation in leg i's frame n (body1): the inverse
            # of B_i's in P; MuJoCo takes relpose's position as the weld point on body1 (its
            # origin B_i) once an anchor on body2 is given
            Rp = plf_rot[i].T
            # the weld point is B_i (anchor in the platform frame): its force rows are the cut
            # force there and its moment rows the cut moment about B_i, small where the leg
            # ends in a spherical joint, so the rotation rows' compliance does not move the
            # platform by the lever arm B_i - P
            welds.append(f'    <weld name="close{i + 1}" body1="leg{i + 1}_link{n}" '
                         f'body2="platform" anchor="{_f(plf_pos[i])}" '
                         f'relpose="0 0 0 '
                         f'{_f(_quat(Rp))}" solref="{2 * timestep:.17g} 0.7" '
                         'solimp="0.9999 0.9999 0.001 0.5 2"/>')
        for k in range(depth - 1, -1, -1):
            out.append("  " * (3 + k) + "</body>")
    out += ["    </body>", "  </worldbody>", "  <equality>"] + welds + ["  </equality>",
                                                                        "  <actuator>"]
    joints = [f"leg{i + 1}_q{j + 1}" for i, j in enumerate(r.actuated)]
    for i, jn in enumerate(joints):
        out.append(f'    <motor name="act{i + 1}" joint="{jn}" gear="1"/>')
    for i, jn in enumerate(joints):
        out.append(f'    <position name="kp{i + 1}" joint="{jn}" kp="{kp[i]:.17g}"/>')
    for i, jn in enumerate(joints):
        out.append(f'    <velocity name="kv{i + 1}" joint="{jn}" kv="{kv[i]:.17g}"/>')
    out += ["  </actuator>", "  <keyframe>",
            f'    <key name="start" qpos="{_f(q_start)}"/>', "  </keyframe>", "</mujoco>"]
    return "\n".join(out) + "\n"


def write_mjcf(path, robot: ParallelRobot, q_start, **kw) -> Path:
    """:func:`to_mjcf` written to ``path``; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(to_mjcf(robot, q_start, **kw))
    return path
