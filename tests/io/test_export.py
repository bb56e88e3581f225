"""MJCF export checked in MuJoCo: loop closure and platform pose at pkmjax's IK solutions,
actuator forces and cut forces from MuJoCo's own mass matrix, bias forces and equality
constraint Jacobian, the actuators' reflected inertia, the mass floor (forward simulation:
test_simulate.py).  The MuJoCo
side of each check is in experiments/mujoco_check.py (which reports the same numbers)."""
import numpy as np
import pytest
from conftest import paper_run_file

from pkmjax import paper
from pkmjax.io import mjcf as export
from pkmjax.task.tasks import make_task

mujoco = pytest.importorskip("mujoco")
from experiments import mujoco_check as mc  # noqa
from pkmjax.io import mujoco_check as mj  # noqa: E402


@pytest.fixture(scope="module", params=list(mc.ROBOTS))
def case(request):
    """A robot, its corner poses and pkmjax's IK solutions there (converged legs only)."""
    robot = mc.example_robot(request.param)
    x, q = mj.corner_solutions(robot, make_task(0.0).corners)
    assert len(q) >= 4, f"robot {request.param}: IK converged at {len(q)} corners only"
    return request.param, robot, x, q


def test_exported_model_loads_and_closes_at_pkmjax_ik(case):
    name, robot, x, q = case
    xml = export.to_mjcf(robot, q[0], name=name)
    M = mujoco.MjModel.from_xml_string(xml)
    D = mujoco.MjData(M)
    m, n = robot.n_legs, robot.n_joints
    assert (M.nq, M.nv, M.nu, M.neq) == (m * n, m * n, 3 * m, m - 1)
    assert [M.joint(k).name for k in range(M.njnt)] == export.joint_names(robot)
    mujoco.mj_resetDataKeyframe(M, D, 0)
    np.testing.assert_allclose(D.qpos, q[0].ravel(), atol=0)
    mujoco.mj_forward(M, D)
    assert (D.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY).sum() == 6 * (m - 1)
    residual, position, rotation = mj.closure_errors(M, x, q)
    assert residual < 1e-9 and position < 1e-9 and rotation < 1e-9


def test_inverse_dynamics_from_mujoco_quantities(case):
    """M qacc + bias = B tau_a + J_eq^T lambda solved for (tau_a, lambda) with MuJoCo's
    mass matrix, bias forces and weld Jacobian, at pkmjax's q, qd, qdd of every joint
    (random platform twists and accelerations at the corners): tau_a equals pkmjax's
    (eq. 13), lambda's force part pkmjax's coupling forces w_B (eq. 16), and its moment
    part, as generalised forces, pkmjax's cut moments moved to the weld anchor."""
    _, robot, x, q = case
    M = mujoco.MjModel.from_xml_string(export.to_mjcf(robot, q[0]))
    rng = np.random.default_rng(0)
    xd = rng.normal(size=x.shape) * np.array([0.3, 0.3, 0.3, 0.5, 0.5, 0.5])
    xdd = rng.normal(size=x.shape) * np.array([2, 2, 2, 3, 3, 3.0])
    e_tau, e_force, e_moment = mj.inverse_dynamics_errors(M, export.exported_robot(robot), x,
                                                          q, xd, xdd)
    assert e_tau < 1e-8 and e_force < 1e-8 and e_moment < 1e-8


def test_platform_shares_on_the_welded_bodies_leave_the_forces_unchanged(case):
    """The export's robot shares the platform's inertia with the bodies the welds hold
    rigidly to it: the same rigid mechanism, so pkmjax's actuator forces are those of the
    robot as synthesised (random twists and accelerations at the corners)."""
    from pkmjax.dynamics import unified as Dy
    from pkmjax.kinematics import closure as K
    _, robot, x, q = case
    assert not export.light_bodies(robot)  # housed: no floor applies
    shared = export.exported_robot(robot)
    rng = np.random.default_rng(1)
    xd = rng.normal(size=x.shape) * 0.3
    xdd = rng.normal(size=x.shape) * 2.0
    qd = K.joint_velocities(robot, q, x, xd)
    qdd = K.joint_accelerations(robot, q, x, xd, xdd)
    want = np.asarray(Dy.inverse_dynamics(robot, q, qd, qdd, x, xd, xdd).tau_a)
    got = np.asarray(Dy.inverse_dynamics(shared, q, qd, qdd, x, xd, xdd).tau_a)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10 * np.abs(want).max())
    assert float(shared.plf_mass) == pytest.approx(float(robot.plf_mass) / robot.n_legs)


def test_export_rejects_bad_start(case):
    _, robot, _, q = case
    with pytest.raises(ValueError, match="shape"):
        export.to_mjcf(robot, q[0][:, :2])
    with pytest.raises(ValueError, match="finite"):
        export.to_mjcf(robot, np.full(q[0].shape, np.nan))


def test_actuator_inertia_is_mujocos_reduced_mass_matrix(case):
    """pkmjax's actuator-space inertia (the PD gains' basis) equals G^T M G from MuJoCo's
    mass matrix, with G (nv, m) the joint velocities of unit actuated velocities solved from
    MuJoCo's weld Jacobian (an independent route: no pkmjax dynamics)."""
    import jax.numpy as jnp

    from pkmjax.dynamics.unified import actuator_inertia
    _, robot, x, q = case
    M = mujoco.MjModel.from_xml_string(export.to_mjcf(robot, q[0]))
    D = mujoco.MjData(M)
    D.qpos[:] = q[0].ravel()
    mujoco.mj_forward(M, D)
    J = D.efc_J.reshape(-1, M.nv)[D.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY]
    act = np.array([M.jnt_dofadr[M.actuator(i).trnid[0]] for i in range(robot.n_legs)])
    pas = np.setdiff1d(np.arange(M.nv), act)
    G = np.zeros((M.nv, len(act)))
    G[act] = np.eye(len(act))
    G[pas] = np.linalg.solve(J[:, pas], -J[:, act])
    Ma = np.asarray(actuator_inertia(export.exported_robot(robot), jnp.asarray(q[0]),
                                     jnp.asarray(x[0])))
    want = G.T @ mj.full_mass_matrix(M, D) @ G
    np.testing.assert_allclose(Ma, want, rtol=1e-8, atol=1e-10 * np.abs(want).max())


def test_platform_pose_of_every_leg_is_the_ik_pose(case):
    """Forward kinematics of any one leg at pkmjax's IK solutions gives the pose they were
    solved for (the pose :func:`pkmjax.io.mjcf.pd_gains` uses by default)."""
    import jax.numpy as jnp

    from pkmjax.kinematics.closure import platform_pose
    _, robot, x, q = case
    for leg in (0, robot.n_legs - 1):
        np.testing.assert_allclose(np.asarray(platform_pose(robot, jnp.asarray(q), leg)), x,
                                   atol=1e-9)


def test_light_bodies_get_the_floor_with_a_warning():
    """A robot without joint housings: the export warns and writes MASS_FLOOR on every body
    pkmjax models lighter, and exported_robot carries the same masses."""
    robot = paper.robot_from_vector("III", paper.EXAMPLE_DESIGNS["III"])
    light = export.light_bodies(robot)
    assert len(light) == 2 * robot.n_legs + robot.n_legs  # S-joint bodies 4, 5, and body 6
    x, q = mj.corner_solutions(robot, make_task(0.0).corners[:1])
    with pytest.warns(UserWarning, match="lighter than"):
        M = mujoco.MjModel.from_xml_string(export.to_mjcf(robot, q[0]))
    # the last bodies of legs 2..m also carry a share of the platform
    n = robot.n_joints
    inner = [b for b in light if not (b.endswith(f"_link{n}") and not b.startswith("leg1_"))]
    ids = [mujoco.mj_name2id(M, mujoco.mjtObj.mjOBJ_BODY, b) for b in inner]
    assert len(ids) == 2 * robot.n_legs + 1
    np.testing.assert_allclose(M.body_mass[ids], export.MASS_FLOOR)
    np.testing.assert_allclose(np.asarray(export.exported_robot(robot).link_mass).min(),
                               export.MASS_FLOOR)
    moving = [b for b in range(M.nbody) if M.body(b).name.startswith(("leg", "platform"))]
    assert M.body_mass[moving].min() >= export.MASS_FLOOR - 1e-15
    with pytest.raises(ValueError, match="timestep"):
        export.to_mjcf(robot, q[0], timestep=0.0)
    with pytest.raises(ValueError, match="gains"):
        export.to_mjcf(robot, q[0], gains=export.PDGains(-np.ones(6), np.ones(6)))


def test_export_cli_writes_mjcf_trajectory_and_rendering(tmp_path):
    """The command line on a tilt sweep's run file: the MJCF loads with the trajectory's
    first sample as keyframe, and the CSV holds time, pose, every joint and the actuator
    forces of every sample."""
    import csv
    import json

    from experiments import export as ex
    run = paper_run_file(tmp_path)
    study = run.parent.parent
    out = tmp_path / "iii.xml"
    assert ex.main([str(run), "--out", str(out), "--render", "--cache-dir", ""]) == 0
    M = mujoco.MjModel.from_xml_path(str(out))
    rows = list(csv.reader(open(tmp_path / "iii_trajectory.csv")))
    assert rows[0][:7] == ["t", "x", "y", "z", "rx", "ry", "rz"]
    m = M.nu // 3  # a feed-forward motor, a position and a velocity servo per leg
    assert len(rows[0]) == 1 + 6 + M.nq + 2 * m
    assert [M.actuator(i).name for i in range(M.nu)] == (
        [f"act{i + 1}" for i in range(m)] + [f"kp{i + 1}" for i in range(m)]
        + [f"kv{i + 1}" for i in range(m)])
    task = make_task(0.0, ts=0.04)
    assert len(rows) - 1 == task.n_samples
    np.testing.assert_allclose(np.asarray(rows[1][7:7 + M.nq], float), M.key_qpos[0])
    assert (tmp_path / "iii.png").stat().st_size > 10_000
    with pytest.raises(ValueError, match="--space"):
        bad = study / "runs" / "rep_0.json"
        bad.write_text(json.dumps(dict(u=[0.5], variables=["r_base"])))
        ex.main([str(bad), "--cache-dir", ""])


def test_export_cli_carries_a_nested_runs_tubes(tmp_path):
    """A run of a nested cross-section study: the MJCF's link bodies carry the mass of the
    run's tubes (pkmjax.model.mass's tube model, independent of the exporter) and its capsules
    their radius; the actuator forces in the CSV are those of the robot with these tubes."""
    import csv
    import json

    import jax.numpy as jnp

    from experiments import export as ex
    from pkmjax.dynamics import unified as Dy
    from pkmjax.kinematics import closure as K
    from pkmjax.model import mass as Ms
    study = tmp_path / "study"
    (study / "runs").mkdir(parents=True)
    (study / "study.json").write_text(json.dumps(dict(
        scenario="paper", ts=0.04,
        sections=dict(mode="nested", classes="single", objective="energy"))))
    D, t = 18e-3, 0.5e-3
    u = list(paper.EXAMPLE_DESIGNS["III"])
    run = study / "runs" / "III_0_0.json"
    run.write_text(json.dumps(dict(row=dict(robot="III", nominal_tilt_deg=0.0), u=u,
                                   tubes_m=[[D, t]])))
    out = tmp_path / "nested.xml"
    assert ex.main([str(run), "--out", str(out), "--cache-dir", ""]) == 0
    M = mujoco.MjModel.from_xml_path(str(out))
    robot = paper.design_space("III").to_robot(jnp.asarray(u))
    A0, _ = Ms.tube_section(Ms.PUBLISHED, D, t)
    L = np.asarray(Ms.tube_lengths(robot))
    # the export adds the default joint housings (the paper's mass model has none)
    housing = Ms.joint_housings(robot, Ms.MassModel())
    # the last bodies of legs 2..m carry a share of the platform (as the platform body does)
    share = float(robot.plf_mass) / robot.n_legs
    assert M.body_mass[mujoco.mj_name2id(M, mujoco.mjtObj.mjOBJ_BODY, "platform")] == \
        pytest.approx(share, rel=1e-12)
    for i in range(robot.n_legs):
        for j in range(robot.n_joints):
            b = mujoco.mj_name2id(M, mujoco.mjtObj.mjOBJ_BODY, f"leg{i + 1}_link{j + 1}")
            extra = share if (i > 0 and j == robot.n_joints - 1) else 0.0
            np.testing.assert_allclose(M.body_mass[b], Ms.PUBLISHED.density * float(A0)
                                       * L[i, j] + housing[i, j] + extra, rtol=1e-12)
    caps = M.geom_type == mujoco.mjtGeom.mjGEOM_CAPSULE
    np.testing.assert_allclose(M.geom_size[caps, 0], D / 2, rtol=1e-12)
    rows = list(csv.reader(open(tmp_path / "nested_trajectory.csv")))
    k, nq = 3, M.nq
    q = np.asarray(rows[1 + k][7:7 + nq], float).reshape(robot.n_legs, robot.n_joints)
    task = make_task(0.0, ts=0.04)
    from pkmjax.sections.tubes import single_class, with_tubes
    tubed = with_tubes(robot, single_class(robot.n_joints), jnp.asarray([[D, t]]),
                       Ms.MassModel())  # the paper's tube material with the default housings
    x, xd, xdd = task.x[k], task.xd[k], task.xdd[k]
    qd = K.joint_velocities(tubed, q, x, xd)
    tau = Dy.inverse_dynamics(tubed, q, qd, K.joint_accelerations(tubed, q, x, xd, xdd),
                              x, xd, xdd).tau_a
    m = robot.n_legs
    np.testing.assert_allclose(np.asarray(rows[1 + k][7 + nq + m:], float), np.asarray(tau),
                               rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(np.asarray(rows[1 + k][7 + nq:7 + nq + m], float),
                               np.asarray(qd)[np.arange(m), list(robot.actuated)], rtol=1e-9)
