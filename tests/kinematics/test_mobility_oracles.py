"""Lower-mobility robots on the full kinematic constraints, against closed forms.

The pose IK solves every leg by damped least squares on its six constraint rows, so legs of
fewer than six joints need no special case when the platform's other coordinates are held
where the structure keeps them: a Delta robot (3T0R, legs R-U-U with the parallelogram as
two parallel U joints, orientation constant) and a planar 3-RPR (2T1R, rows z, rot x, rot y
structurally zero).  The oracles: R. L. Williams II, "The Delta Parallel Robot: Kinematics
Solutions" (per leg A cos(theta) + B sin(theta) = C), and the certified 3-RPR example of
INRIA's ALIAS library (two assembly modes with the same leg lengths).
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import gimbal_tool_rotation

from pkmjax.kinematics import ik
from pkmjax.kinematics import mobility as MB
from pkmjax.kinematics import mobility_ik as MIK
from pkmjax.model import lower_mobility as LM

TIGHT = ik.IKSettings(max_iter=80, tol_trans=1e-12, tol_rot=1e-12)

# Delta: base radius, platform radius, upper arm, forearm (the reference toolbox's example)
RB, RP, L_UP, L_FORE = 0.2, 0.15, 0.3, 0.5
PHI = np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3])


def delta_robot():
    """3-RUU (pkmjax.model.lower_mobility.delta_ruu): actuated crank about the tangential
    axis (x0 radial, y0 down), elbow U, forearm, platform U mirrored."""
    return LM.delta_ruu(RB, RP, L_UP, L_FORE)


def williams(p):
    """Both crank angles (rad, below the horizontal) per leg, or None if unreachable."""
    out = []
    for phi in PHI:
        c, s = np.cos(phi), np.sin(phi)
        x, y, z = c * p[0] + s * p[1], -s * p[0] + c * p[1], p[2]
        a = x + RP - RB
        A, B, C = -2 * a * L_UP, 2 * z * L_UP, L_FORE**2 - a**2 - y**2 - z**2 - L_UP**2
        disc = A * A + B * B - C * C
        if disc < 0:
            return None
        out.append([2 * np.arctan((B + sg * np.sqrt(disc)) / (C + A)) for sg in (1, -1)])
    return np.asarray(out)  # (legs, 2 branches)


_delta_ik = jax.jit(lambda robot, x, q0: ik.pose_ik(robot, x, q0, settings=TIGHT))


def test_delta_crank_angles_equal_the_closed_form():
    """At random reachable points every converged leg's crank angle is one of the two
    closed-form roots to 1e-10; started near each root, both roots are found."""
    robot = delta_robot()
    rng = np.random.default_rng(0)
    wrap = lambda v: (v + np.pi) % (2 * np.pi) - np.pi
    checked, found = 0, np.zeros(2, int)
    while checked < 8:
        p = rng.uniform([-0.15, -0.15, -0.6], [0.15, 0.15, -0.3])
        th = williams(p)
        if th is None:
            continue
        for branch in (0, 1):
            q0 = np.zeros((3, 5))
            q0[:, 0] = th[:, branch] + 0.05  # near the root, the passive joints at zero
            r = _delta_ik(robot, jnp.asarray([*p, 0.0, 0.0, 0.0]), jnp.asarray(q0))
            assert np.all(np.asarray(r.success)), (p, branch)
            err = np.abs(wrap(np.asarray(r.q)[:, :1] - th))  # (legs, 2 roots)
            assert np.all(err.min(axis=1) < 1e-10), (p, err)
            found += np.bincount(err.argmin(axis=1), minlength=2)
        checked += 1
    assert np.all(found > 0)


def test_delta_unreachable_point_is_reported_with_finite_values():
    robot = delta_robot()
    p = np.array([0.0, 0.0, -0.95])  # below upper arm + forearm
    assert williams(p) is None
    r = _delta_ik(robot, jnp.asarray([*p, 0.0, 0.0, 0.0]), jnp.zeros((3, 5)))
    assert not np.any(np.asarray(r.success))
    assert np.all(np.isfinite(np.asarray(r.q))) and np.all(np.isfinite(np.asarray(r.phi)))


# the certified 3-RPR (ALIAS): base and platform points (leg 1 at the base origin)
RPR_SHIFT = np.zeros(3)
RPR_A = np.array([[0, 0, 0], [10, 0, 0], [3, 10, 0.0]]) + RPR_SHIFT
RPR_B = np.array([[0, 0, 0], [4, 0, 0], [2, 2, 0.0]])


def rpr_robot():
    """Planar 3-RPR: R about z, P along the leg (in the plane), R about z."""
    return LM.planar_rpr(RPR_A, RPR_B)


@pytest.mark.parametrize("pose", [(5.0, 5.0, 0.0), (3.369707132, 6.216516219, -0.8067834380)])
def test_planar_3rpr_certified_assemblies_give_the_certified_leg_lengths(pose):
    """ALIAS's example: base (0,0), (10,0), (3,10), platform (0,0), (4,0), (2,2); both poses
    have squared leg lengths 50, 26, 25 (given to ten digits).  Leg 1 sits at the base
    origin without DH lengths: its prismatic steps and starts take their scale from the
    other legs (pkmjax.kinematics.ik.leg_scale)."""
    robot = rpr_robot()
    x = jnp.asarray([pose[0] + RPR_SHIFT[0], pose[1] + RPR_SHIFT[1], 0.0, 0.0, 0.0, pose[2]])
    r = ik.pose_ik(robot, x, None, key=jax.random.PRNGKey(0), n_restarts=8, settings=TIGHT)
    assert np.all(np.asarray(r.success))
    np.testing.assert_allclose(np.asarray(r.q)[:, 1] ** 2, [50.0, 26.0, 25.0], rtol=5e-9)


# ------------------------------------------------------------ differential kinematics per class

def test_delta_inverse_jacobian_equals_the_closed_forms_derivative():
    """J^-1 (3 x 3, pkmjax.kinematics.mobility, least squares on the six rows of each
    5-joint leg) equals the central finite difference of Williams' crank angles, and every
    leg follows every translation (mobility residual ~0) but not a rotation."""
    from pkmjax.kinematics import mobility as MB
    robot = delta_robot()
    p = np.array([0.04, -0.05, -0.45])
    th = williams(p)
    q0 = np.zeros((3, 5))
    q0[:, 0] = th[:, 0] + 0.05
    x = jnp.asarray([*p, 0.0, 0.0, 0.0])
    r = _delta_ik(robot, x, jnp.asarray(q0))
    assert np.all(np.asarray(r.success))
    root = np.argmin(np.abs(np.asarray(r.q)[:, :1] - th), axis=1)  # the branch per leg
    Jinv = np.asarray(MB.actuated_inverse_jacobian(robot, r.q, x, "3T0R"))
    h = 1e-6
    fd = np.zeros((3, 3))
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        legs = np.arange(3)
        fd[:, k] = (williams(p + e)[legs, root] - williams(p - e)[legs, root]) / (2 * h)
    np.testing.assert_allclose(Jinv, fd, rtol=1e-7, atol=1e-8)
    res = np.asarray(MB.mobility_residual(robot, r.q, x, "3T0R"))
    assert res.shape == (3, 3) and res.max() < 1e-12
    rot = np.asarray(MB.mobility_residual(robot, r.q, x, "3T0R", directions=(5,)))
    assert rot.min() > 1e-2  # no leg can turn the platform about z


def test_planar_3rpr_inverse_jacobian_equals_the_closed_form():
    """d rho_i / d(x, y, phi) = (u_i, (R'(phi) b_i) . u_i) with u_i the unit leg vector."""
    from pkmjax.kinematics import mobility as MB
    robot = rpr_robot()
    p, phi = np.array([5.5, 4.0]) + RPR_SHIFT[:2], 0.3
    x = jnp.asarray([p[0], p[1], 0.0, 0.0, 0.0, phi])
    r = ik.pose_ik(robot, x, None, key=jax.random.PRNGKey(0), n_restarts=8, settings=TIGHT)
    assert np.all(np.asarray(r.success))
    Jinv = np.asarray(MB.actuated_inverse_jacobian(robot, r.q, x, "2T1R"))
    c, s = np.cos(phi), np.sin(phi)
    Rm, dR = np.array([[c, -s], [s, c]]), np.array([[-s, -c], [c, -s]])
    want = []
    for a, b in zip(RPR_A[:, :2], RPR_B[:, :2]):
        v = p + Rm @ b - a
        u = v / np.linalg.norm(v)
        want.append([u[0], u[1], (dR @ b) @ u])
    np.testing.assert_allclose(Jinv, np.asarray(want), rtol=1e-10, atol=1e-12)


def test_six_joint_legs_give_eq_5s_inverse_jacobian():
    """For a 3T3R robot the least-squares form is eq. 5's -Phi_q^-1 Phi_x
    (closure.full_inverse_jacobian)."""
    from pkmjax import paper
    from pkmjax.kinematics import closure as K
    from pkmjax.kinematics import mobility as MB
    robot = paper.robot_from_vector("III", jnp.asarray(paper.EXAMPLE_DESIGNS["III"]))
    x = jnp.asarray([0.75, 0.45, 0.25, 0.1, -0.05, 0.2])
    r = ik.pose_ik(robot, x, None, key=jax.random.PRNGKey(2), n_restarts=6, settings=TIGHT)
    assert np.all(np.asarray(r.success))
    np.testing.assert_allclose(np.asarray(MB.reduced_inverse_jacobian(robot, r.q, x, "3T3R")),
                               np.asarray(K.full_inverse_jacobian(robot, r.q, x)),
                               rtol=1e-9, atol=1e-10)


def test_mobility_classes_name_what_they_allow():
    from pkmjax.kinematics import mobility as MB
    with pytest.raises(ValueError,
                       match=r"unknown name '3T4R'.*Known: 2T1R, 3T0R, 3T1R, 3T2R, 3T3R"):
        MB.mobility_class("3T4R")
    with pytest.raises(ValueError, match="a 3T1R robot has 4 legs, this one 3"):
        MB.check_robot(delta_robot(), "3T1R")
    with pytest.raises(ValueError, match="a 2T1R robot's legs have 3 joints, these 5"):
        MB.check_robot(delta_robot(), "2T1R")
    assert MB.check_robot(delta_robot(), "3T0R").dof == 3


def test_delta_joint_velocities_and_accelerations_equal_finite_differences():
    """Along p(t) = p0 + a sin(w t): the crank rates and accelerations equal the central
    differences of Williams' closed form, the passive joints' those of the IK solutions."""
    from pkmjax.kinematics import mobility as MB
    robot = delta_robot()
    p0, amp, w = np.array([0.02, -0.01, -0.45]), np.array([0.05, 0.04, 0.03]), 2.0
    pos = lambda t: p0 + amp * np.sin(w * t)
    t, h = 0.3, 1e-4
    th0 = williams(pos(t))
    q0 = np.zeros((3, 5))
    q0[:, 0] = th0[:, 0] + 0.05
    sol = {}
    q_prev = jnp.asarray(q0)
    for s in (0, -1, 1):  # warm-started: the same assembly at t - h and t + h
        r = _delta_ik(robot, jnp.asarray([*pos(t + s * h), 0.0, 0.0, 0.0]), q_prev)
        assert np.all(np.asarray(r.success))
        sol[s] = np.asarray(r.q)
        q_prev = r.q
    x = jnp.asarray([*pos(t), 0.0, 0.0, 0.0])
    xd = jnp.asarray([*(amp * w * np.cos(w * t)), 0.0, 0.0, 0.0])
    xdd = jnp.asarray([*(-amp * w**2 * np.sin(w * t)), 0.0, 0.0, 0.0])
    qd = np.asarray(MB.joint_velocities(robot, sol[0], x, xd, "3T0R"))
    qdd = np.asarray(MB.joint_accelerations(robot, sol[0], x, xd, xdd, "3T0R"))
    np.testing.assert_allclose(qd, (sol[1] - sol[-1]) / (2 * h), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(qdd, (sol[1] - 2 * sol[0] + sol[-1]) / h**2, rtol=1e-4, atol=1e-4)
    root = np.argmin(np.abs(sol[0][:, :1] - th0), axis=1)
    legs = np.arange(3)
    crank = lambda tt: williams(pos(tt))[legs, root]
    hh = 1e-3
    np.testing.assert_allclose(qd[:, 0], (crank(t + hh) - crank(t - hh)) / (2 * hh), rtol=1e-5)
    np.testing.assert_allclose(qdd[:, 0], (crank(t + hh) - 2 * crank(t) + crank(t - hh)) / hh**2,
                               rtol=1e-4, atol=1e-5)


def test_orthogonal_tripteron_has_the_identity_as_inverse_jacobian():
    """3-PRRR with orthogonal guides (the Tripteron): each leg a prismatic joint along e_i
    and a planar RRR chain with axes along e_i; q_a,i = p_i + const, so J^-1 = I and the
    condition number is 1 at every pose; the legs follow translations, not rotations."""
    from pkmjax.kinematics import mobility as MB
    robot = LM.tripteron_prrr(l1=0.4, l2=0.35, offset=0.05)
    rng = np.random.default_rng(5)
    for _ in range(4):
        p = rng.uniform([0.35, 0.35, 0.35], [0.6, 0.6, 0.6])
        x = jnp.asarray([*p, 0.0, 0.0, 0.0])
        r = ik.pose_ik(robot, x, None, key=jax.random.PRNGKey(1), n_restarts=8, settings=TIGHT)
        assert np.all(np.asarray(r.success)), p
        np.testing.assert_allclose(np.asarray(r.q)[:, 0], p + 0.05 + 0.2, atol=1e-10)
        Jinv = np.asarray(MB.actuated_inverse_jacobian(robot, r.q, x, "3T0R"))
        np.testing.assert_allclose(Jinv, np.eye(3), atol=1e-10)
        assert np.linalg.cond(Jinv) < 1 + 1e-9
        assert np.asarray(MB.mobility_residual(robot, r.q, x, "3T0R")).max() < 1e-12
        rot_res = np.asarray(MB.mobility_residual(robot, r.q, x, "3T0R", directions=(3, 4, 5)))
        assert np.all(rot_res.max(axis=0) > 1e-2)  # every rotation is blocked by some leg


def test_translational_3upu_leg_lengths_and_jacobian_rows():
    """Tsai's 3-UPU (U axes: base first parallel to platform last, the inner two parallel):
    the actuated prismatic joint is the leg length |p + b_i - a_i| (up to the sign of its
    axis) and the row of J^-1 the unit leg vector (same sign); translations only."""
    from pkmjax.kinematics import mobility as MB
    robot = LM.tsai_upu(r_base=0.5, r_platform=0.2, stroke=3.0)
    radial, _ = LM.star_frames(PHI)
    A, B = 0.5 * radial, 0.2 * radial
    rng = np.random.default_rng(7)
    for _ in range(3):
        p = rng.uniform([-0.1, -0.1, -0.8], [0.1, 0.1, -0.4])
        x = jnp.asarray([*p, 0.0, 0.0, 0.0])
        r = ik.pose_ik(robot, x, None, key=jax.random.PRNGKey(0), n_restarts=12, settings=TIGHT)
        assert np.all(np.asarray(r.success)), p
        v = p + B - A
        rho = np.asarray(r.q)[:, 2]
        np.testing.assert_allclose(np.abs(rho), np.linalg.norm(v, axis=1), rtol=1e-12)
        Jinv = np.asarray(MB.actuated_inverse_jacobian(robot, r.q, x, "3T0R"))
        u = v / np.linalg.norm(v, axis=1)[:, None]
        np.testing.assert_allclose(Jinv, np.sign(rho)[:, None] * u, atol=1e-10)
        assert np.asarray(MB.mobility_residual(robot, r.q, x, "3T0R")).max() < 1e-12


# ------------------------------------------------------------------------- the mobility check

def _check_at(robot, cls, x, n_restarts=12):
    from pkmjax.kinematics import mobility as MB
    x = jnp.asarray(x)
    r = ik.pose_ik(robot, x, None, key=jax.random.PRNGKey(0), n_restarts=n_restarts,
                   settings=TIGHT)
    return r, MB.mobility_check(robot, r.q, x, cls)


def test_mobility_check_passes_the_classes_structures():
    """Delta and Tsai's 3-UPU (3T0R) and the planar 3-RPR (2T1R): assembled, no parasitic
    velocity, the held coordinates blocked, J^-1 of full rank."""
    cases = [(delta_robot(), "3T0R", [0.04, -0.05, -0.45, 0, 0, 0]),
             (LM.tsai_upu(), "3T0R", [0.05, -0.03, -0.6, 0, 0, 0]),
             (rpr_robot(), "2T1R", [5.5, 4.0, 0, 0, 0, 0.3])]
    for robot, cls, x in cases:
        r, c = _check_at(robot, cls, x)
        assert np.all(np.asarray(r.success))
        assert bool(c.ok), (cls, c)
        assert float(c.phi) < 1e-10 and float(c.phi_dot) < 1e-10
        assert float(c.held) > 0.1 and float(c.cond) < 1e2


def test_mobility_check_fails_structures_without_the_class_mobility():
    """(a) Tsai's 3-UPU with the three legs' joint axes alike (every base frame that of leg 1):
    each leg blocks the rotation about the normal of its U axes, identical legs block the same
    one, so the platform keeps two rotations: it assembles at the held orientation and follows
    translations, but the held coordinates are not blocked (held ~ 0).  (b) A Delta whose
    platform U joints are turned 0.3 rad about the vertical cannot keep the orientation: no
    assembly at it (phi large)."""
    from pkmjax.kinematics import mobility as MB
    good = LM.tsai_upu()
    alike = good.replace(base_rot=jnp.broadcast_to(good.base_rot[0], good.base_rot.shape),
                         plf_rot=jnp.broadcast_to(good.plf_rot[0], good.plf_rot.shape))
    x = [0.05, -0.03, -0.6, 0, 0, 0]
    r, c = _check_at(alike, "3T0R", x, 24)
    assert np.all(np.asarray(r.success)) and float(c.phi) < 1e-10
    assert float(c.phi_dot) < 1e-10 and float(c.held) < 1e-10 and not bool(c.ok)
    c_, s_ = np.cos(0.3), np.sin(0.3)
    Rz = jnp.asarray([[c_, -s_, 0], [s_, c_, 0], [0, 0, 1]])
    turned = delta_robot().replace(plf_rot=Rz @ delta_robot().plf_rot)
    _, c = _check_at(turned, "3T0R", [0.04, -0.05, -0.45, 0, 0, 0], 24)
    assert float(c.phi) > 1e-2 and not bool(c.ok)
    with pytest.raises(ValueError, match=r"unknown \['speed'\]; use phi, phi_dot, held, cond"):
        MB.mobility_check(good, r.q, jnp.asarray(x), "3T0R", tol={"speed": 1})


def test_delta_trajectory_ik_follows_the_closed_form_along_a_pick_and_place_cycle():
    """The class's trajectory IK along the 25 / 305 / 25 mm cycle: at every sample the crank
    angles are Williams' roots of one branch per leg (to 1e-9 rad), and the crank rates equal
    the chain rule through the closed form, d theta/dp . xd (central differences)."""
    from pkmjax.task import tasks
    from pkmjax.task.trajectory import pick_and_place_corners
    robot = delta_robot()
    task = tasks.make_task(corners=pick_and_place_corners(start=(-0.1525, 0.0, -0.55)), ts=0.02)
    x0 = task.x[0]
    th = williams(np.asarray(x0[:3]))
    q0 = np.zeros((3, 5))
    q0[:, 0] = th[:, 0] + 0.05
    start = _delta_ik(robot, x0, jnp.asarray(q0))
    tr = MIK.trajectory_ik(robot, task, start.q, "3T0R")
    assert int(tr.first_failure) == task.n_samples
    x, xd = np.asarray(task.x), np.asarray(task.xd)
    closed = np.stack([williams(p) for p in x[:, :3]])  # (T, 3 legs, 2 roots)
    crank = np.asarray(tr.q)[:, :, 0]
    root = np.argmin(np.abs(crank[0][:, None] - closed[0]), axis=1)
    legs = np.arange(3)
    np.testing.assert_allclose(crank, closed[:, legs, root], atol=1e-9)
    h = 1e-6
    grad = np.stack([(np.stack([williams(p + h * e)[legs, root] for p in x[:, :3]])
                      - np.stack([williams(p - h * e)[legs, root] for p in x[:, :3]])) / (2 * h)
                     for e in np.eye(3)], -1)  # (T, 3 legs, 3)
    np.testing.assert_allclose(np.asarray(tr.qd)[:, :, 0], np.einsum("tlk,tk->tl", grad,
                                                                    xd[:, :3]), atol=1e-7)


# ------------------------------------------------------------------- 3T1R: vertical axes

def _schoenflies_shoulders(robot, pose):
    """Both closed-form shoulder angles of the arm legs 2-4 of
    pkmjax.model.lower_mobility.schoenflies_prrr_rrpr: the platform point b (pose (x, y, z,
    phi)) seen from the shoulder is a planar two-link arm's target,
    cos(elbow) = (d^2 - l1^2 - l2^2) / (2 l1 l2), shoulder = atan2(b) -+ atan2(l2 s, l1 + l2 c)."""
    l1, l2 = float(robot.dh_a[1, 1]), float(robot.dh_a[1, 2])
    p, phi = np.asarray(pose[:3]), pose[3]
    Rz = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    out = []
    for i in range(1, 4):
        v = p[:2] + Rz @ np.asarray(robot.plf_pos[i, :2]) - np.asarray(robot.base_pos[i, :2])
        c = (v @ v - l1**2 - l2**2) / (2 * l1 * l2)
        out.append([np.arctan2(v[1], v[0]) - np.arctan2(l2 * sg * np.sqrt(1 - c * c), l1 + l2 * c)
                    for sg in (1, -1)])
    return np.asarray(out)  # (3 arm legs, 2 branches)


def test_schoenflies_3t1r_ik_and_inverse_jacobian_equal_the_closed_forms():
    """Leg 1's slide is the height; the arms' shoulders are elbow-IK roots; J^-1 (4 x 4, on
    x, y, z, phi) equals the central differences of the closed forms; the robot passes the
    mobility check and a 3T3R reading of it is refused (legs of 4 joints)."""
    from pkmjax.kinematics import mobility as MB
    robot = LM.schoenflies_prrr_rrpr()
    pose = np.array([0.05, -0.04, 0.4, 0.3])
    x = jnp.asarray([*pose[:3], 0.0, 0.0, pose[3]])
    r = ik.pose_ik(robot, x, None, key=jax.random.PRNGKey(0), n_restarts=12, settings=TIGHT)
    assert np.all(np.asarray(r.success))
    q = np.asarray(r.q)
    assert q[0, 0] == pytest.approx(0.4, abs=1e-12)
    closed = _schoenflies_shoulders(robot, pose)
    wrap = lambda a: (a + np.pi) % (2 * np.pi) - np.pi
    err = np.abs(wrap(q[1:, 0][:, None] - closed))
    root = np.argmin(err, axis=1)
    assert err.min(axis=1).max() < 1e-10
    Jinv = np.asarray(MB.actuated_inverse_jacobian(robot, r.q, x, "3T1R"))
    h = 1e-6
    fd = np.zeros((4, 4))
    fd[0, 2] = 1.0
    for k in range(4):
        e = np.zeros(4)
        e[k] = h
        up, dn = _schoenflies_shoulders(robot, pose + e), _schoenflies_shoulders(robot, pose - e)
        fd[1:, k] = wrap(up[np.arange(3), root] - dn[np.arange(3), root]) / (2 * h)
    np.testing.assert_allclose(Jinv, fd, rtol=1e-7, atol=1e-8)
    c = MB.mobility_check(robot, r.q, x, "3T1R")
    assert bool(c.ok) and float(c.held) > 0.1
    with pytest.raises(ValueError, match="a 3T3R robot has 6 legs, this one 4"):
        MB.check_robot(robot, "3T3R")


# ----------------------------------------------------- 3T2R: the free rotation about the tool

_ik_3t2r = jax.jit(lambda robot, x, q0: MIK.pose_ik(robot, x, q0, "3T2R", settings=TIGHT))


def test_5rpur_free_rotation_equals_the_gimbal_closed_form():
    """At random tilted poses the coupled IK closes all six rows of every leg, with the free
    rotation about the tool axis equal to the gimbal's closed form (1e-10 rad); J^-1 (5 x 5)
    and d gamma/d x_c equal central differences of re-solved IK poses; the robot passes the
    mobility check."""
    from pkmjax.kinematics import mobility as MB
    robot = LM.rpur_3t2r()
    rng = np.random.default_rng(3)
    for _ in range(3):
        x = np.r_[rng.uniform(-0.05, 0.05, 2), rng.uniform(0.55, 0.65),
                  rng.uniform(0.1, 0.25, 2) * rng.choice([-1, 1], 2), 0.0]
        r = MIK.pose_ik(robot, jnp.asarray(x), None, "3T2R", key=jax.random.PRNGKey(0),
                        n_restarts=24, settings=TIGHT)
        assert np.all(np.asarray(r.success)) and float(jnp.max(jnp.abs(r.phi))) < 1e-11
        assert float(r.x[5]) == pytest.approx(gimbal_tool_rotation(x[3], x[4]), abs=1e-10)
        Jinv = np.asarray(MB.actuated_inverse_jacobian(robot, r.q, r.x, "3T2R"))
        F = np.asarray(MB.free_rate_jacobian(robot, r.q, r.x, "3T2R"))
        h = 1e-6
        fd, fg = np.zeros((5, 5)), np.zeros(5)
        for k in range(5):
            sol = [_ik_3t2r(robot, r.x.at[k].add(s * h), r.q) for s in (1, -1)]
            assert all(np.all(np.asarray(v.success)) for v in sol)
            fd[:, k] = (np.asarray(sol[0].q)[:, 1] - np.asarray(sol[1].q)[:, 1]) / (2 * h)
            fg[k] = (float(sol[0].x[5]) - float(sol[1].x[5])) / (2 * h)
        np.testing.assert_allclose(Jinv, fd, rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(F[0], fg, atol=1e-8)
        c = MB.mobility_check(robot, r.q, r.x, "3T2R")
        assert bool(c.ok) and float(c.phi_dot) < 1e-10


def test_5upu_lacks_3t2r_mobility():
    """Huang and Li (2002): the 5-UPU is no 3T2R robot.  Where it assembles (the home pose),
    its legs cannot follow the class's motions (parasitic velocity); at a tilted pose it does
    not assemble with any rotation about the tool axis."""
    from pkmjax.kinematics import mobility as MB
    robot = LM.upu_5()
    for x, assembles in (([0.0, 0.0, 0.6, 0, 0, 0], True), ([0.03, -0.02, 0.6, 0.15, -0.1, 0],
                                                             False)):
        r = MIK.pose_ik(robot, jnp.asarray(x), None, "3T2R", key=jax.random.PRNGKey(0),
                        n_restarts=24, settings=TIGHT)
        c = MB.mobility_check(robot, r.q, r.x, "3T2R")
        assert not bool(c.mobile)
        if assembles:
            assert np.all(np.asarray(r.success)) and float(c.phi) < 1e-10
            assert float(c.phi_dot) > 1e-2
        else:
            assert float(c.phi) > 1e-2


# ------------------------------------------------------------ linear Delta and planar 3-RRR

def _linear_delta(r_base=0.3, r_plf=0.1, bar=0.4, z_plf=-0.3):
    """A linear Delta (3-PUU, the parallelogram as two parallel U joints): vertical slides at
    the base points (actuated; theta_1 = 90 deg turns x_1 inwards, so the first U axis is
    tangential), a U, the bar, a U at the platform point.  The platform frames are the legs'
    end frames at a home pose (platform at (0, 0, z_plf), each bar in its leg's vertical
    plane), so the constant orientation holds there.  Returns (robot, home q (3, 5),
    base points (3, 3), platform points (3, 3))."""
    from pkmjax.kinematics.legs import leg_forward_kinematics
    from pkmjax.model.couplings import base_circular
    from pkmjax.model.robot import LegChain, make_robot

    leg = LegChain("PUU", ("P", "R", "R", "R", "R"), alpha=(0, np.pi / 2, np.pi / 2, 0, np.pi / 2),
                   a=(0, 0, 0, bar, 0), theta=(np.pi / 2, 0, 0, 0, 0), d=(0,) * 5,
                   kinds="PUUUU")
    A, RA = (np.asarray(v) for v in base_circular(r_base, 3))
    b = np.asarray(base_circular(r_plf, 3)[0])
    drop = np.sqrt(bar**2 - (r_base - r_plf) ** 2)       # the bar's height at home
    eye = np.tile(np.eye(3), (3, 1, 1))
    probe = make_robot(leg, (A, RA), (b, eye), actuated=0)
    q_home = np.zeros((3, 5))
    q_home[:, 0] = z_plf + drop                          # carriage above the platform point
    # turn the first U axis (tangential) until the bar (along x_3, inwards at 0) points
    # at the platform point: down by atan(drop / (r_base - r_plf))
    q_home[:, 1] = -np.arctan2(drop, r_base - r_plf)
    R, p = (np.asarray(v) for v in leg_forward_kinematics(probe, jnp.asarray(q_home)))
    target = b + np.array([0.0, 0.0, z_plf])
    if not np.allclose(p[:, -1], target, atol=1e-12):  # the other sense of the turn
        q_home[:, 1] *= -1
        R, p = (np.asarray(v) for v in leg_forward_kinematics(probe, jnp.asarray(q_home)))
    np.testing.assert_allclose(p[:, -1], target, atol=1e-12)
    robot = make_robot(leg, (A, RA), (b, R[:, -1]), actuated=0,
                       q_min=np.tile([-2.0, -np.pi, -np.pi, -np.pi, -np.pi], (3, 1)),
                       q_max=np.tile([2.0, np.pi, np.pi, np.pi, np.pi], (3, 1)))
    return robot, q_home, A, b


def test_linear_delta_slides_equal_the_closed_form():
    """MOBILITY's linear Delta: q_i = z + b_iz - a_iz + sqrt(l^2 - (x + b_ix - a_ix)^2 -
    (y + b_iy - a_iy)^2) for carriages above the platform points (the slide measured up
    from the base point), at random platform positions with the orientation held; and the
    3T0R mobility check passes there."""
    bar = 0.4
    robot, q_home, A, b = _linear_delta(bar=bar)
    solve = jax.jit(lambda x, q0: MIK.pose_ik(robot, x, q0, "3T0R", settings=TIGHT))
    rng = np.random.default_rng(3)
    for _ in range(6):
        p = np.array([0.0, 0.0, -0.3]) + rng.uniform(-0.06, 0.06, 3)
        x = jnp.asarray([*p, 0.0, 0.0, 0.0])
        r = solve(x, jnp.asarray(q_home))
        assert np.all(np.asarray(r.success)), p
        rel = p + b - A
        closed = rel[:, 2] + np.sqrt(bar**2 - rel[:, 0] ** 2 - rel[:, 1] ** 2)
        np.testing.assert_allclose(np.asarray(r.q)[:, 0], closed, atol=1e-10)
        mc = MB.mobility_check(robot, r.q, r.x, "3T0R")
        assert bool(mc.mobile), (float(mc.phi), float(mc.phi_dot), float(mc.held))


def test_planar_3rrr_joint_angles_equal_the_two_link_closed_form():
    """Planar 3-RRR (links l1, l2, all axes along z): per leg the platform point P_i = p +
    R(phi) b_i seen from the base point A_i is a two-link arm's target, d = |P_i - A_i|,
    theta_1 = atan2(P_i - A_i) +- acos((l1^2 + d^2 - l2^2) / (2 l1 d)); the IK's first joint
    is one of the two roots, and its joint sum the platform's turn, at random poses."""
    from pkmjax.model.robot import LegChain, make_robot

    l1, l2 = 0.35, 0.3
    leg = LegChain("RRR", ("R", "R", "R"), alpha=(0, 0, 0), a=(0, l1, l2), theta=(0,) * 3,
                   d=(0,) * 3)
    beta = 2 * np.pi * np.arange(3) / 3
    A = 0.5 * np.stack([np.cos(beta), np.sin(beta), 0 * beta], -1)
    b = 0.12 * np.stack([np.cos(beta), np.sin(beta), 0 * beta], -1)
    eye = np.tile(np.eye(3), (3, 1, 1))
    robot = make_robot(leg, (A, eye), (b, eye), actuated=0)
    rng = np.random.default_rng(4)
    wrap = lambda v: (v + np.pi) % (2 * np.pi) - np.pi
    for _ in range(6):
        px, py, phi = rng.uniform(-0.08, 0.08), rng.uniform(-0.08, 0.08), rng.uniform(-0.3, 0.3)
        c, s = np.cos(phi), np.sin(phi)
        P = np.array([px, py, 0.0]) + b @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
        v = P - A
        dist = np.hypot(v[:, 0], v[:, 1])
        psi = np.arctan2(v[:, 1], v[:, 0])
        gamma = np.arccos((l1**2 + dist**2 - l2**2) / (2 * l1 * dist))
        roots = np.stack([psi + gamma, psi - gamma], -1)
        x = jnp.asarray([px, py, 0.0, 0.0, 0.0, phi])
        r = ik.pose_ik(robot, x, None, key=jax.random.PRNGKey(1), n_restarts=8, settings=TIGHT)
        assert np.all(np.asarray(r.success))
        q = np.asarray(r.q)
        err = np.abs(wrap(q[:, :1] - roots)).min(-1)
        assert np.all(err < 1e-10), err
        np.testing.assert_allclose(wrap(q.sum(-1) - phi), 0.0, atol=1e-10)
