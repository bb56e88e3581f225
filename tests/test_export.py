"""MJCF export checked in MuJoCo: loop closure and platform pose at pkmjax's IK solutions,
actuator forces and cut forces from MuJoCo's own mass matrix, bias forces and equality
constraint Jacobian."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pkmjax import design, export, paper
from pkmjax import dynamics as Dy
from pkmjax import kinematics as K
from pkmjax.fitness import make_task, placement
from pkmjax.ik import IKSettings, pose_ik
from pkmjax.robot import euler_xyz
from pkmjax.trajectory import cube_corners

mujoco = pytest.importorskip("mujoco")


def _ups_robot():
    corners = cube_corners(0.0, (0.5, 0.5, 0.0), 0.3)
    Lref, wp = placement(corners)
    space = design.DesignSpace.create(
        "UPS", base="G6", platform="P1", r_base=(0.3, 1.5), r_plf=(0.1, 0.6),
        base_parameters=[(0.1, 0.8)], p_scale=None, prismatic_limits=(0.3, 4.0),
        reference_length=Lref, world_pos=tuple(wp))
    return space.to_robot(jnp.asarray([0.3, 0.2, 0.7]))


ROBOTS = {"I": None, "II": None, "III": None, "IV": None, "6-UPS": None}


def _robot(name):
    if name == "6-UPS":
        return _ups_robot()
    return paper.robot_from_vector(name, paper.EXAMPLE_DESIGNS[name])


def _full_mass_matrix(M, D):
    Mf = np.zeros((M.nv, M.nv))
    try:
        mujoco.mj_fullM(M, D, Mf)  # mujoco >= 4
    except TypeError:
        mujoco.mj_fullM(M, Mf, D.qM)
    return Mf


@pytest.fixture(scope="module", params=list(ROBOTS))
def case(request):
    """A robot, its corner poses and pkmjax's IK solutions there (converged legs only)."""
    robot = _robot(request.param)
    task = make_task(0.0)
    x = jnp.asarray(task.corners)
    res = pose_ik(robot, x, key=jax.random.PRNGKey(0), n_restarts=12,
                  settings=IKSettings(max_iter=60, tol_trans=1e-12, tol_rot=1e-12))
    q, phi = np.asarray(res.q), np.asarray(res.phi)
    ok = np.all(np.abs(phi) < 1e-10, axis=(-2, -1))
    assert ok.sum() >= 4, f"robot {request.param}: IK converged at {ok.sum()} corners only"
    return request.param, robot, np.asarray(x)[ok], q[ok]


def test_exported_model_loads_and_closes_at_pkmjax_ik(case):
    name, robot, x, q = case
    xml = export.to_mjcf(robot, q[0], name=name)
    M = mujoco.MjModel.from_xml_string(xml)
    D = mujoco.MjData(M)
    m, n = robot.n_legs, robot.n_joints
    assert (M.nq, M.nv, M.nu, M.neq) == (m * n, m * n, m, m - 1)
    assert [M.joint(k).name for k in range(M.njnt)] == export.joint_names(robot)
    mujoco.mj_resetDataKeyframe(M, D, 0)
    np.testing.assert_allclose(D.qpos, q[0].ravel(), atol=0)
    for xk, qk in zip(x, q):
        D.qpos[:] = qk.ravel()
        mujoco.mj_forward(M, D)
        eq = D.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        assert eq.sum() == 6 * (m - 1)
        assert np.abs(D.efc_pos[eq]).max() < 1e-9
        np.testing.assert_allclose(D.site("ee").xpos, xk[:3], atol=1e-9)
        R = np.asarray(euler_xyz(jnp.asarray(xk[3:])))
        np.testing.assert_allclose(D.site("ee").xmat.reshape(3, 3), R, atol=1e-9)


def test_inverse_dynamics_from_mujoco_quantities(case):
    """M qacc + bias = B tau_a + J_eq^T lambda solved for (tau_a, lambda) with MuJoCo's
    mass matrix, bias forces and weld Jacobian, at pkmjax's q, qd, qdd of every joint
    (random platform twists and accelerations at the corners): tau_a equals pkmjax's
    (eq. 13), lambda's force part pkmjax's coupling forces w_B (eq. 16)."""
    name, robot, x, q = case
    robot_e = export.exported_robot(robot)
    M = mujoco.MjModel.from_xml_string(export.to_mjcf(robot, q[0]))
    D = mujoco.MjData(M)
    m, nv = robot.n_legs, M.nv
    rng = np.random.default_rng(0)
    xd = rng.normal(size=x.shape) * np.array([0.3, 0.3, 0.3, 0.5, 0.5, 0.5])
    xdd = rng.normal(size=x.shape) * np.array([2, 2, 2, 3, 3, 3.0])
    qj = jnp.asarray(q)
    qd = np.asarray(K.joint_velocities(robot_e, qj, x, xd))
    qdd = np.asarray(K.joint_accelerations(robot_e, qj, x, xd, xdd))
    ref = Dy.inverse_dynamics(robot_e, qj, qd, qdd, x, xd, xdd)
    tau, wB = np.asarray(ref.tau_a), np.asarray(ref.w_B)
    B = np.zeros((nv, m))
    for i in range(m):
        B[M.jnt_dofadr[M.actuator(i).trnid[0]], i] = 1.0
    R0 = np.asarray(robot.world_rot)
    for k in range(len(q)):
        D.qpos[:], D.qvel[:] = q[k].ravel(), qd[k].ravel()
        mujoco.mj_forward(M, D)
        eq = D.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        J = D.efc_J.reshape(-1, nv)[eq]
        A = np.hstack([B, J.T])
        rhs = _full_mass_matrix(M, D) @ qdd[k].ravel() + D.qfrc_bias
        sol = np.linalg.solve(A, rhs)
        np.testing.assert_allclose(sol[:m], tau[k], rtol=1e-8, atol=1e-8 * np.abs(tau[k]).max())
        lam = sol[m:].reshape(m - 1, 6)
        force = wB[k, 1:, :3] @ R0.T  # frame 0 -> world
        np.testing.assert_allclose(lam[:, :3], force, atol=1e-8 * np.abs(force).max())


def test_export_rejects_bad_start(case):
    _, robot, _, q = case
    with pytest.raises(ValueError, match="shape"):
        export.to_mjcf(robot, q[0][:, :2])
    with pytest.raises(ValueError, match="finite"):
        export.to_mjcf(robot, np.full(q[0].shape, np.nan))


def _rot_xyz(phi):
    """XYZ-Euler rotation (numpy), the task's orientation convention."""
    a, b, c = phi
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    Rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return Rx @ Ry @ Rz


def test_forward_tracking_with_feed_forward():
    """Robot III on the cube path in MuJoCo's forward simulation: pkmjax's actuator forces
    as feed-forward plus a PD loop on the actuated joints (kp 2000 N m/rad, kd 60 N m s/rad,
    time step 1e-4 s, welds with a time constant of two steps) track the platform pose
    within 1 mm and 0.1 deg; the same PD loop without the feed-forward does measurably
    worse.  Bodies pkmjax models massless carry 1 g here, in both models."""
    from pkmjax.ik_trajectory import trajectory_ik
    robot = paper.robot_from_vector("III", paper.EXAMPLE_DESIGNS["III"])
    kw = dict(min_mass=1e-3, min_inertia=1e-6)
    robot_e = export.exported_robot(robot, **kw)
    task = make_task(0.0, ts=0.005)
    x, xd, xdd = (np.asarray(v) for v in (task.x, task.xd, task.xdd))
    q0 = pose_ik(robot_e, jnp.asarray(x[0]), key=jax.random.PRNGKey(0), n_restarts=12,
                 settings=IKSettings(max_iter=60, tol_trans=1e-12, tol_rot=1e-12)).q
    tr = trajectory_ik(robot_e, x, xd, xdd, q0, float(task.dt))
    assert int(tr.first_failure) == len(x)
    q, qd = np.asarray(tr.q).reshape(len(x), -1), np.asarray(tr.qd).reshape(len(x), -1)
    tau = np.asarray(Dy.inverse_dynamics(robot_e, tr.q, tr.qd, tr.qdd, x, xd, xdd).tau_a)
    dt = 1e-4
    M = mujoco.MjModel.from_xml_string(export.to_mjcf(robot, q[0].reshape(6, 6), timestep=dt,
                                                      **kw))
    act = [M.jnt_dofadr[M.actuator(i).trnid[0]] for i in range(M.nu)]
    Ts, steps = float(task.dt), int(round((len(x) - 1) * float(task.dt) / dt))

    def simulate(feed_forward, kp=2000.0, kd=60.0):
        D = mujoco.MjData(M)
        D.qpos[:], D.qvel[:] = q[0], qd[0]
        e_pos = e_rot = 0.0
        for k in range(steps):
            s = k * dt / Ts
            i = min(int(s), len(x) - 2)
            w = s - i
            qr, qdr = (1 - w) * q[i] + w * q[i + 1], (1 - w) * qd[i] + w * qd[i + 1]
            ff = (1 - w) * tau[i] + w * tau[i + 1] if feed_forward else 0.0
            D.ctrl[:] = ff + kp * (qr[act] - D.qpos[act]) + kd * (qdr[act] - D.qvel[act])
            mujoco.mj_step(M, D)
            if (k + 1) % 10 == 0:  # the pose at the end of the step
                s = (k + 1) * dt / Ts
                i = min(int(s), len(x) - 2)
                w = s - i
                xr = (1 - w) * x[i] + w * x[i + 1]
                e_pos = max(e_pos, np.linalg.norm(D.site("ee").xpos - xr[:3]))
                R = _rot_xyz(xr[3:]).T @ D.site("ee").xmat.reshape(3, 3)
                e_rot = max(e_rot, np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))
        return e_pos, e_rot

    with_ff, without = simulate(True), simulate(False)
    print(f"tracking error with feed-forward {with_ff[0] * 1e3:.3f} mm, {with_ff[1]:.4f} deg; "
          f"PD only {without[0] * 1e3:.3f} mm, {without[1]:.4f} deg")
    assert with_ff[0] < 1e-3 and with_ff[1] < 0.1
    assert without[0] > 3 * with_ff[0]
