"""Actuator forces of lower-mobility robots (pkmjax.dynamics.mobility) against independent
derivations: the power balance (drive power = rate of kinetic + potential energy, the energy
from link velocities by forward kinematics: conftest.energy_rate), statics by virtual work
from IK solutions alone (no Jacobian, no RNEA), and the 3T3R case equal to the unified
inverse dynamics (eq. 9-13)."""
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
