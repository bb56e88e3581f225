"""Actuator forces and cut wrenches of lower-mobility robots (pkmjax.dynamics.mobility)
against independent derivations: the power balance (drive power = rate of kinetic +
potential energy, the energy from link velocities by forward kinematics:
conftest.energy_rate), statics by virtual work from IK solutions alone (no Jacobian, no
RNEA), the 3T3R case equal to the unified inverse dynamics (eq. 9-18), and the coupling
wrenches of massless legs from the platform's Newton-Euler equations written in the test:
Tsai's 3-UPU (determinate: axial forces and the couples normal to the U axes), the planar
3-RPR (in-plane two-force legs; out of plane overconstrained, the least-norm share by
numpy's least squares)."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import energy_rate, gimbal_tool_rotation

from pkmjax.dynamics import mobility as DM
from pkmjax.kinematics import ik
from pkmjax.kinematics import mobility as MB
from pkmjax.kinematics.legs import leg_forward_kinematics
from pkmjax.math.rotations import euler_xyz
from pkmjax.model import lower_mobility as LM

TIGHT = ik.IKSettings(max_iter=80, tol_trans=1e-12, tol_rot=1e-12)
_ik = jax.jit(lambda robot, x, q0: ik.pose_ik(robot, x, q0, settings=TIGHT))


def _start(robot, x, n_restarts=12):
    r = ik.pose_ik(robot, jnp.asarray(x), None, key=jax.random.PRNGKey(0),
                   n_restarts=n_restarts, settings=TIGHT)
    assert np.all(np.asarray(r.success))
    return r.q


def _path(robot, cls, x0, amp, w=2.0, n=9):
    """IK along x(t) = x0 + amp sin(w t), t in [0, 1.5] (warm-started: one assembly mode),
    with exact qd, qdd from the class's differential kinematics."""
    t = np.linspace(0.0, 1.5, n)[:, None]
    x0, amp = np.asarray(x0, float), np.asarray(amp, float)
    x, xd, xdd = x0 + amp * np.sin(w * t), amp * w * np.cos(w * t), -amp * w**2 * np.sin(w * t)
    q, qs = _start(robot, x[0]), []
    for k in range(n):
        r = _ik(robot, jnp.asarray(x[k]), q)
        assert np.all(np.asarray(r.success)), k
        q = r.q
        qs.append(q)
    q = jnp.stack(qs)
    x, xd, xdd = (jnp.asarray(v) for v in (x, xd, xdd))
    return (q, MB.joint_velocities(robot, q, x, xd, cls),
            MB.joint_accelerations(robot, q, x, xd, xdd, cls), x, xd, xdd)


CASES = {
    "delta 3T0R": (lambda: LM.with_uniform_links(LM.delta_ruu()), "3T0R",
                   [0.02, -0.01, -0.45, 0, 0, 0], [0.05, 0.04, 0.03, 0, 0, 0]),
    "3-UPU 3T0R": (lambda: LM.with_uniform_links(LM.tsai_upu(), seed=1), "3T0R",
                   [0.05, -0.03, -0.6, 0, 0, 0], [0.06, 0.05, 0.08, 0, 0, 0]),
    "3-RPR 2T1R": (lambda: LM.with_uniform_links(
        LM.planar_rpr([[0, 0], [1.0, 0], [0.3, 1.0]], [[0, 0], [0.4, 0], [0.2, 0.2]]), seed=2),
        "2T1R", [0.55, 0.4, 0, 0, 0, 0.3], [0.05, 0.04, 0, 0, 0, 0.2]),
    "vertical-axes 3T1R": (lambda: LM.with_uniform_links(LM.schoenflies_prrr_rrpr(), seed=3),
                           "3T1R", [0.05, -0.04, 0.4, 0, 0, 0.3], [0.05, 0.04, 0.06, 0, 0, 0.3]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_power_balance_of_lower_mobility_robots(case):
    """sum tau_a qd_a = dE/dt along a sinusoidal path, every link and the platform with mass
    and rotated inertia (with_uniform_links), gravity on."""
    make, cls, x0, amp = CASES[case]
    robot = make()
    q, qd, qdd, x, xd, xdd = _path(robot, cls, x0, amp)
    d = DM.inverse_dynamics(robot, q, qd, qdd, x, xd, xdd, cls)
    dE = energy_rate(robot, q, qd, qdd, x, xd, xdd)
    k = MB.mobility_class(cls).dof
    assert d.tau_a.shape == (9, k) and d.tau_c.shape == (9, k)
    assert float(jnp.max(jnp.abs(d.power))) > 0.1  # the check is not trivially 0 = 0
    np.testing.assert_allclose(np.asarray(d.power), np.asarray(dE), rtol=0,
                               atol=1e-9 * float(jnp.max(jnp.abs(dE))))


@pytest.mark.parametrize("case", ["delta 3T0R", "3-UPU 3T0R", "vertical-axes 3T1R"])
def test_statics_by_virtual_work_from_ik_solutions(case):
    """At rest, tau_a . dq_a = dV for every admissible displacement: with central differences
    of the IK's actuated joints and of the potential energy over steps +-h e_k of each class
    coordinate, tau_a solves (Delta q_a)^T tau_a = Delta V: no Jacobian, no RNEA."""
    make, cls, x0, _ = CASES[case]
    robot = make()
    c = MB.mobility_class(cls)
    x0 = jnp.asarray(x0, float)
    q0 = _start(robot, x0)
    g = robot.gravity

    def potential(q, x):
        Rl, pl = leg_forward_kinematics(robot, q)
        com = pl + jnp.einsum("mnij,mnj->mni", Rl, robot.link_com)
        V = -jnp.sum(robot.link_mass * (com @ g))
        RP = euler_xyz(x[3:]) @ robot.ee_rot.T
        cP = x[:3] - RP @ robot.ee_pos + RP @ robot.plf_com
        return V - robot.plf_mass * (g @ cP)

    h = 1e-5
    dqa, dV = [], []
    act = (np.arange(robot.n_legs), np.asarray(robot.actuated))
    for k in c.coordinates:
        e = jnp.zeros(6).at[k].set(h)
        sol = [_ik(robot, x0 + s * e, q0) for s in (1, -1)]
        assert all(np.all(np.asarray(r.success)) for r in sol)
        dqa.append(np.asarray(sol[0].q)[act] - np.asarray(sol[1].q)[act])
        dV.append(float(potential(sol[0].q, x0 + e) - potential(sol[1].q, x0 - e)))
    want = np.linalg.solve(np.asarray(dqa), np.asarray(dV))
    got = np.asarray(DM.static_actuator_forces(robot, q0, x0, cls))
    assert np.abs(want).max() > 1.0
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-8)


def test_six_dof_class_equals_the_unified_inverse_dynamics():
    """3T3R on the reduced path: robot III's actuator forces equal eq. 13's."""
    from pkmjax import paper
    from pkmjax.dynamics import unified as D
    from pkmjax.kinematics import closure as K
    from pkmjax.model import mass
    robot = paper.robot_from_vector("III", jnp.asarray(paper.EXAMPLE_DESIGNS["III"]))
    robot = mass.with_mass_model(robot, 0.1)
    x = jnp.asarray([0.75, 0.45, 0.25, 0.1, -0.05, 0.2])
    xd = jnp.asarray([0.1, -0.2, 0.05, 0.3, -0.1, 0.2])
    xdd = jnp.asarray([1.0, 0.5, -0.3, 0.2, 0.4, -0.6])
    q = _start(robot, x, 6)
    qd, qdd = K.joint_velocities(robot, q, x, xd), K.joint_accelerations(robot, q, x, xd, xdd)
    want = D.inverse_dynamics(robot, q, qd, qdd, x, xd, xdd)
    got = DM.inverse_dynamics(robot, q, qd, qdd, x, xd, xdd, "3T3R")
    np.testing.assert_allclose(np.asarray(got.tau_a), np.asarray(want.tau_a), rtol=1e-9,
                               atol=1e-9)
    np.testing.assert_allclose(float(got.power), float(want.power), rtol=1e-9, atol=1e-9)
    # six-joint legs carry no constraint wrench: w_B is the legs' J^-T (tau - tau_a e_a)
    scale = float(jnp.max(jnp.abs(want.w_B)))
    for name in ("w_B", "joint_force", "joint_moment"):
        np.testing.assert_allclose(np.asarray(getattr(got, name)),
                                   np.asarray(getattr(want, name)), rtol=0,
                                   atol=1e-9 * scale, err_msg=name)


def test_robots_that_do_not_fit_are_refused():
    robot = LM.delta_ruu()
    z = jnp.zeros((3, 5))
    with pytest.raises(ValueError, match="a 3T1R robot has 4 legs, this one 3"):
        DM.inverse_dynamics(robot, z, z, z, jnp.zeros(6), jnp.zeros(6), jnp.zeros(6), "3T1R")


def test_power_balance_of_the_3t2r_robot_along_its_trajectory_ik():
    """The 5-RPUR along x(t) = x0 + amp sin(w t) in its five coordinates: the trajectory IK's
    free rotation follows the gimbal's closed form (and its rate the closed form's central
    difference), and the drive power equals the energy oracle's rate with that rotation."""
    from pkmjax.kinematics import mobility_ik as MIK
    from pkmjax.kinematics.ik_trajectory import PosePath
    robot = LM.with_uniform_links(LM.rpur_3t2r(), seed=4)
    dt = 0.01
    t = np.arange(0.0, 1.0 + dt / 2, dt)[:, None]
    x0 = np.array([0.0, 0.0, 0.6, 0.15, -0.12, 0.0])
    amp, w = np.array([0.04, -0.03, 0.05, 0.08, 0.06, 0.0]), 2.0
    path = PosePath(*(jnp.asarray(v) for v in (x0 + amp * np.sin(w * t),
                                               amp * w * np.cos(w * t),
                                               -amp * w**2 * np.sin(w * t))), dt)
    start = MIK.pose_ik(robot, path.x[0], None, "3T2R", key=jax.random.PRNGKey(0),
                        n_restarts=24, settings=TIGHT)
    assert np.all(np.asarray(start.success))
    tr = jax.jit(lambda r, p, q0, x0: MIK.trajectory_ik(r, p, q0, "3T2R", x0=x0))(
        robot, path, start.q, start.x)
    assert int(tr.first_failure) == t.shape[0]
    gimbal = lambda tt: np.asarray([gimbal_tool_rotation(*(x0[3:5] + amp[3:5] * np.sin(w * s)))
                                    for s in np.ravel(tt)])
    np.testing.assert_allclose(np.asarray(tr.x[:, 5]), gimbal(t), atol=1e-9)
    h = 1e-5
    np.testing.assert_allclose(np.asarray(tr.xd[:, 5]), (gimbal(t + h) - gimbal(t - h)) / (2 * h),
                               atol=1e-6)
    d = DM.inverse_dynamics(robot, tr.q, tr.qd, tr.qdd, tr.x, tr.xd, tr.xdd, "3T2R")
    dE = energy_rate(robot, tr.q, tr.qd, tr.qdd, tr.x, tr.xd, tr.xdd)
    assert d.tau_a.shape == (t.shape[0], 5) and float(jnp.max(jnp.abs(d.power))) > 0.1
    np.testing.assert_allclose(np.asarray(d.power), np.asarray(dE), rtol=0,
                               atol=1e-8 * float(jnp.max(jnp.abs(dE))))
    # the five legs' constraint couples balance the platform about the one blocked axis
    assert float(jnp.max(d.equilibrium)) < 1e-10 * float(jnp.max(jnp.abs(d.w_B)))



@pytest.mark.parametrize("case, acting", [("delta 3T0R", ()), ("vertical-axes 3T1R", ("zz",))])
def test_only_the_classes_platform_inertia_acts(case, acting):
    """The reference's list of platform inertial parameters that act per class: with the
    orientation held (3T0R) no entry of the platform's inertia tensor changes the actuator
    forces; with a rotation about z only (3T1R) only I_zz does."""
    make, cls, x0, amp = CASES[case]
    robot = make()
    q, qd, qdd, x, xd, xdd = _path(robot, cls, x0, amp, n=5)
    base = DM.inverse_dynamics(robot, q, qd, qdd, x, xd, xdd, cls).tau_a
    scale = float(jnp.max(jnp.abs(base)))
    entries = {"xx": (0, 0), "xy": (0, 1), "xz": (0, 2), "yy": (1, 1), "yz": (1, 2), "zz": (2, 2)}
    for name, (i, j) in entries.items():
        dI = jnp.zeros((3, 3)).at[i, j].set(0.05).at[j, i].set(0.05)
        tau = DM.inverse_dynamics(robot.replace(plf_inertia=robot.plf_inertia + dI),
                                  q, qd, qdd, x, xd, xdd, cls).tau_a
        change = float(jnp.max(jnp.abs(tau - base)))
        if name in acting:
            assert change > 1e-4 * scale, name
        else:
            assert change < 1e-12 * scale, (name, change)


# ------------------------------------------------------------------- coupling (cut) wrenches

def _massless_legs(robot, plf_mass=3.0, plf_com=(0.03, -0.02, 0.0),
                   plf_inertia=(0.02, 0.03, 0.05)):
    """Legs without mass or inertia, a platform of ``plf_mass`` kg with its centre of mass at
    ``plf_com`` (m, platform frame) and a diagonal inertia tensor (kg m^2)."""
    from pkmjax.model.robot import with_inertia
    m, n = robot.n_legs, robot.n_joints
    return with_inertia(robot, np.zeros((m, n)), np.zeros((m, n, 3)), np.zeros((m, n, 3, 3)),
                        plf_mass, np.asarray(plf_com), np.diag(plf_inertia))


def _platform_load(robot, x, xd, xdd):
    """The platform's required wrench (F, M_E) about E for a rotation about z only (the
    oracle's Newton-Euler, world frame = base frame): F = m (a_c - g), M_E = I_zz theta''
    e_z + l x F with l the E -> com offset."""
    th, w, al = float(x[5]), float(xd[5]), float(xdd[5])
    c, s = np.cos(th), np.sin(th)
    l = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ np.asarray(robot.plf_com)
    a_c = np.asarray(xdd[:3]) + np.cross([0, 0, al], l) - w**2 * l
    F = float(robot.plf_mass) * (a_c - np.asarray(robot.gravity))
    M = np.array([0, 0, float(robot.plf_inertia[2, 2]) * al]) + np.cross(l, F)
    return F, M


def test_determinate_3upu_coupling_wrenches_equal_the_closed_form():
    """Tsai's 3-UPU with massless legs, the platform accelerating: each leg carries a force
    s_i u_i along its line (the actuated slide) and a couple c_i n_i normal to both U axes,
    n_i = u_i - (t_i . u_i) t_i (t_i: the base U's tangential first axis); the platform's six
    equations sum_i (s_i u_i, c_i n_i + r_i x s_i u_i) = -(F, M_E) fix the six unknowns."""
    robot = _massless_legs(LM.tsai_upu())
    radial, rot = LM.star_frames(np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3]))
    A, b, t = 0.5 * radial, 0.2 * radial, rot[:, :, 2]
    for p, acc in (([0.05, -0.03, -0.6], [0.0, 0.0, 0.0]), ([-0.04, 0.06, -0.5], [1.5, -2.0, 3.0])):
        x = jnp.asarray([*p, 0, 0, 0.0])
        xdd = jnp.asarray([*acc, 0, 0, 0.0])
        q = _start(robot, x)
        d = DM.inverse_dynamics(robot, q, 0 * q, 0 * q, x, 0 * x, xdd, "3T0R")
        F, M = _platform_load(robot, x, 0 * x, xdd)
        B = np.asarray(p) + b
        u = (B - A) / np.linalg.norm(B - A, axis=1)[:, None]
        n = u - np.sum(u * t, 1)[:, None] * t
        n /= np.linalg.norm(n, axis=1)[:, None]
        r = B - np.asarray(p)
        C = np.zeros((6, 6))
        C[:3, :3] = u.T
        C[3:, :3] = np.cross(r, u).T
        C[3:, 3:] = n.T
        sc = np.linalg.solve(C, -np.concatenate([F, M]))
        want = np.concatenate([sc[:3, None] * u, sc[3:, None] * n], 1)
        np.testing.assert_allclose(np.asarray(d.w_B), want, rtol=0, atol=1e-9)
        np.testing.assert_allclose(np.abs(np.asarray(d.tau_a)), np.abs(sc[:3]), rtol=1e-10)
        assert np.abs(sc[3:]).max() > 0.1 and float(d.equilibrium) < 1e-10


def test_overconstrained_planar_3rpr_shares_the_out_of_plane_load_by_least_norm():
    """The planar 3-RPR with massless legs, gravity normal to its plane, the platform moving
    in the plane: in the plane each leg is a two-force member (force s_i u_i along it, no
    moment), fixed by the platform's three in-plane equations; out of the plane nine
    components (f_z, m_x, m_y per leg) meet three equations, and the module's share is the
    least-norm one: numpy's least squares of those equations."""
    robot = _massless_legs(LM.planar_rpr([[0, 0], [1.0, 0], [0.3, 1.0]],
                                         [[0, 0], [0.4, 0], [0.2, 0.2]]))
    Apts = np.array([[0, 0, 0], [1.0, 0, 0], [0.3, 1.0, 0]])
    bpts = np.array([[0, 0, 0], [0.4, 0, 0], [0.2, 0.2, 0]])
    x = jnp.asarray([0.35, 0.3, 0, 0, 0, 0.25])
    xd = jnp.asarray([0.2, -0.1, 0, 0, 0, 0.8])
    xdd = jnp.asarray([1.0, 2.0, 0, 0, 0, -3.0])
    q = _start(robot, x)
    d = DM.inverse_dynamics(robot, q, 0 * q, 0 * q, x, xd, xdd, "2T1R")
    F, M = _platform_load(robot, x, xd, xdd)
    c, s = np.cos(0.25), np.sin(0.25)
    r = bpts @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]).T
    B = np.asarray(x[:3]) + r
    u = (B - Apts) / np.linalg.norm(B - Apts, axis=1)[:, None]
    s_in = np.linalg.solve(np.stack([u[:, 0], u[:, 1], np.cross(r, u)[:, 2]]),
                           -np.array([F[0], F[1], M[2]]))
    # out of plane: sum f_z = -F_z, sum (m_x + r_y f_z) = -M_x, sum (m_y - r_x f_z) = -M_y
    C = np.zeros((3, 9))
    for i in range(3):
        C[:, 3 * i:3 * i + 3] = [[1, 0, 0], [r[i, 1], 1, 0], [-r[i, 0], 0, 1]]
    v = np.linalg.lstsq(C, -np.array([F[2], M[0], M[1]]), rcond=None)[0].reshape(3, 3)
    want = np.zeros((3, 6))
    want[:, :2] = s_in[:, None] * u[:, :2]
    want[:, 2], want[:, 3], want[:, 4] = v[:, 0], v[:, 1], v[:, 2]
    np.testing.assert_allclose(np.asarray(d.w_B), want, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.abs(np.asarray(d.tau_a)), np.abs(s_in), rtol=1e-10)
    assert np.abs(v).max() > 1.0 and np.abs(s_in).max() > 0.1


@pytest.mark.parametrize("case", list(CASES))
def test_cut_wrenches_balance_the_platform_and_load_only_the_drives(case):
    """With massive legs along a path: the coupling wrenches satisfy the platform's
    equations (residual at round-off), and every joint's cut wrench along its own axis is
    zero for a passive joint and the actuator force for the actuated one (moment for R,
    force for P; eq. 17-18)."""
    make, cls, x0, amp = CASES[case]
    robot = make()
    q, qd, qdd, x, xd, xdd = _path(robot, cls, x0, amp, n=5)
    d = DM.inverse_dynamics(robot, q, qd, qdd, x, xd, xdd, cls)
    scale = float(jnp.max(jnp.abs(d.w_B)))
    assert scale > 1.0 and float(jnp.max(d.equilibrium)) < 1e-11 * scale
    R, _ = leg_forward_kinematics(robot, q)
    z = np.asarray(R[..., :, 2])
    along = np.where(np.asarray(robot.prismatic) > 0,
                     np.einsum("tmnk,tmnk->tmn", np.asarray(d.joint_force), z),
                     np.einsum("tmnk,tmnk->tmn", np.asarray(d.joint_moment), z))
    act = np.asarray(robot.actuated_mask)
    np.testing.assert_allclose(along * (1 - act), 0.0, atol=1e-11 * scale)
    np.testing.assert_allclose(np.sum(along * act, -1), np.asarray(d.tau_a), rtol=0,
                               atol=1e-11 * scale)


def test_class_dynamics_are_linear_in_the_inertial_parameters():
    """The basis of cross-section design for the classes (pkmjax.dynamics.regressor):
    actuator forces, cut wrenches (the least-norm share included) and power of a Delta are
    linear in the links' and platform's inertial parameters about their frame origins:
    the dynamics at pi_1 + 2 pi_2 equal those at pi_1 plus twice those at pi_2, and the
    regressor columns (jvp at another point) reproduce the dynamics at random pi."""
    from pkmjax.dynamics import regressor as RG
    make, cls, x0, amp = CASES["delta 3T0R"]
    robot = make()
    motion = _path(robot, cls, x0, amp, n=4)
    rng = np.random.default_rng(5)
    m, n = robot.n_legs, robot.n_joints

    def draw():
        return (RG.origin_parameters(rng.uniform(0.5, 2.0, (m, n)), rng.uniform(-0.1, 0.1, (m, n, 3)),
                                     0.01 * np.eye(3) * rng.uniform(1, 2, (m, n, 1, 1))),
                RG.origin_parameters(rng.uniform(0.5, 2.0), rng.uniform(-0.05, 0.05, 3),
                                     0.02 * np.eye(3)))

    (l1, p1), (l2, p2) = draw(), draw()
    f = lambda lk, pk: RG.class_linear_dynamics(robot, motion, cls, lk, pk)
    a, b, ab = f(l1, p1), f(l2, p2), f(l1 + 2 * l2, p1 + 2 * p2)
    cols = RG.columns_of(f, robot, jnp.stack([l1, l2]), jnp.stack([p1, p2]))
    for name in ("tau_a", "joint_force", "joint_moment", "power"):
        want = np.asarray(getattr(a, name)) + 2 * np.asarray(getattr(b, name))
        scale = np.abs(want).max()
        assert scale > 1.0, name
        np.testing.assert_allclose(np.asarray(getattr(ab, name)), want, rtol=0,
                                   atol=1e-10 * scale, err_msg=name)
        np.testing.assert_allclose(np.asarray(getattr(cols, name)[1]),
                                   np.asarray(getattr(b, name)), rtol=0,
                                   atol=1e-10 * scale, err_msg=name)
