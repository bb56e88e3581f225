"""Task redundancy inside the batched 3T3R fitness (pkmjax.synthesis.free_rotation), on the
example file examples/6-UPS-3T2R.toml (the 6-UPS on the cube with tool axes tilted by 15 deg,
the rotation about the tool axis free): the swarm's verdicts equal those of the composition
-- each design's own null-space motion (Problem.design_task), then the shared-task swarm
fitness on that task -- to 1e-12; the rotation moves only for designs that reach the
trajectory, and the condition criterion lowers the condition number against the fixed
rotation (and avoids a singularity the fixed rotation passes); a singularity between two
samples fails the ladder (against the closed-form Stewart Jacobian); the synthesis file's free_rotation entry, its errors, and the refiner's refusal.
For the lower classes that control the rotation about z, on tasks that leave it free: a
3T1R robot's (examples/4-RRRRR.toml) class criterion's exact gradient against central
differences with the IK re-solved, and a planar 3-RRR's (2T1R) class fitness against the
composition."""
from pathlib import Path

import jax
import numpy as np
import pytest

from pkmjax.io import synthesis_file as sf
from pkmjax.kinematics import ik
from pkmjax.synthesis.ladder import CROSSING_STAGE, STAGE_NAMES, stage_range
from pkmjax.synthesis.refine import make_refiner
from pkmjax.synthesis.types import FitnessSettings
from pkmjax.task import redundancy as RD

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "6-UPS-3T2R.toml"
# at tilt 15: a design valid with its null-space rotation (with the task's rotation it
# passes a singularity), one whose trajectory IK fails (stage 5: the flow runs, then stops
# driving where its pose IK fails) and one that fails the corner IK (stage 3: decided before
# the flow, which leaves the task's rotation)
DESIGNS = np.array([[0.2, 0.2, 0.2],
                    [0.05, 0.6, 0.05],
                    [0.3, 0.8, 0.2]])
# valid with the task's rotation (the best design of a fixed-rotation PSO run at Ts 0.04)
FIXED_VALID = np.array([[0.028916340341999348, 0.5779603554966479, 0.03007027574681272]])


def _problem(cfg):
    # at Ts 0.04 (320 samples) instead of the file's 0.01: the properties do not need more
    return sf.build_problem(EXAMPLE, cfg, 0.04)[0]


@pytest.fixture(scope="module")
def case():
    cfg = sf.load_config(EXAMPLE)
    free = _problem(cfg)
    fixed = _problem(sf.with_free_rotation(cfg, "fixed"))
    diag = jax.tree.map(np.asarray, free.fitness.evaluate(DESIGNS, free.task, free.limits))
    tasks = [free.design_task(u) for u in DESIGNS]
    return free, fixed, diag, tasks


def test_swarm_verdicts_equal_the_design_task_composition(case):
    free, fixed, diag, tasks = case
    assert free.settings.free_rotation.criterion == "condition"
    assert fixed.settings.free_rotation is None
    np.testing.assert_array_equal(diag.stage, [0, 5, 3])
    for i, t in enumerate(tasks):
        ref = jax.tree.map(np.asarray, fixed.fitness.evaluate(DESIGNS[i:i + 1], t, fixed.limits))
        names = ("fitness", "stage", "mass", "q_start")
        if diag.stage[i] > 4:  # the shared-task swarm reports no trajectory values before
            names += ("energy", "max_cond", "stress_ratio", "first_failure", "actuator_force",
                      "collision_distance", "range_trajectory")
        for name in names:
            np.testing.assert_allclose(getattr(diag, name)[i], getattr(ref, name)[0],
                                       rtol=1e-12, atol=1e-12, err_msg=f"design {i}: {name}")


def test_the_rotation_moves_where_the_trajectory_is_reached_and_lowers_the_condition(case):
    free, fixed, diag, tasks = case
    x0 = np.asarray(free.task.x)
    for i, t in enumerate(tasks):
        x = np.asarray(t.x)
        np.testing.assert_array_equal(x[:, :5], x0[:, :5])  # the prescribed coordinates
        np.testing.assert_array_equal(np.asarray(t.corners), x[np.asarray(t.corner_index)])
        moved = np.ptp(x[:, 5] - x0[:, 5])
        if diag.stage[i] == 3:  # decided at the corners: the task's rotation
            assert moved == 0.0
        else:
            assert moved > 0.05, f"design {i}: the rotation moved by {moved} rad only"
    nominal = jax.tree.map(np.asarray, fixed.fitness.evaluate(DESIGNS[:1], fixed.task,
                                                              fixed.limits))
    # the flow goes down the condition number's gradient: the largest value falls, and the
    # design that passes a singularity with the task's rotation avoids it with its own
    assert nominal.stage[0] == CROSSING_STAGE and diag.stage[0] == 0
    assert diag.max_cond[0] < 0.97 * nominal.max_cond[0], (diag.max_cond[0],
                                                           nominal.max_cond[0])


# a design whose path on the tilt-30 cube passes a parallel singularity between two samples
# at Ts 0.04 with the task's rotation, while every sample's condition number stays below 300
# (the seed-1 design of studies/task_redundancy/synthesis_6ups_tilt30_ts001/condition)
CROSSING = np.array([[0.6481069356358136, 1.0, 0.5705739829594286]])


def _ups_det_sign(robot, x):
    """sign det(J^-1) of a 6-UPS at the poses x (T, 6) in closed form, no IK: the leg
    lengths' rates are u_i . (v + w x (B_i - r_E)) with u_i the unit leg vector from the base
    point A_i to the platform point B_i, and w = T(phi) phi' for XYZ Euler angles; so J^-1 =
    [u_i^T, ((B_i - r_E) x u_i)^T T] row by row (every leg's length counted the same way, so
    the sign convention of the prismatic joints cancels in the six rows)."""
    R0, p0 = np.asarray(robot.world_rot), np.asarray(robot.world_pos)
    A = p0 + np.asarray(robot.base_pos) @ R0.T  # (6, 3) in the world
    out = []
    for xi in x:
        a, b, c = xi[3:]
        Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
        Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
        Rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
        RP = Rx @ Ry @ Rz @ np.asarray(robot.ee_rot).T
        rP = xi[:3] - RP @ np.asarray(robot.ee_pos)
        B = rP + np.asarray(robot.plf_pos) @ RP.T
        u = (B - A) / np.linalg.norm(B - A, axis=1, keepdims=True)
        T = np.array([[1, 0, np.sin(b)], [0, np.cos(a), -np.sin(a) * np.cos(b)],
                      [0, np.sin(a), np.cos(a) * np.cos(b)]])
        out.append(np.sign(np.linalg.det(np.hstack([u, np.cross(B - xi[:3], u) @ T]))))
    return np.array(out)


def test_a_singularity_between_samples_fails_the_condition_stage(case):
    """The sign of det(J^-1) from the dynamics' LU, checked between neighbouring samples: a
    6-UPS whose platform passes a singularity between two samples, every sample well
    conditioned, fails as stage 28 (singularity_crossing) at the top of stage 9's band; a
    valid design's path keeps its sign.  The oracle: the closed-form Stewart Jacobian."""
    free, fixed, diag, tasks = case
    cfg = sf.with_free_rotation(sf.load_config(EXAMPLE), "fixed")
    cfg["task"]["tilt_deg"] = 30.0
    tilt30 = _problem(cfg).task  # the same shapes: the fixed fitness's program
    cap_rho = np.log(1e300)
    for u, task, crosses in ((CROSSING, tilt30, True), (FIXED_VALID, fixed.task, False)):
        x = np.asarray(task.x)
        sign = _ups_det_sign(fixed.space.to_robot(u[0]), x)
        assert np.all(np.abs(sign) == 1)
        assert (np.count_nonzero(np.diff(sign)) > 0) == crosses
        d = jax.tree.map(np.asarray, fixed.fitness.evaluate(u, task, fixed.limits))
        if not crosses:
            assert d.stage[0] == 0
            continue
        assert d.stage[0] == CROSSING_STAGE and STAGE_NAMES[CROSSING_STAGE - 1] == "singularity_crossing"
        assert d.first_failure[0] == x.shape[0] and d.max_cond[0] < 300
        # stage 9's band (1e5, 1e6), f_norm = 2/pi atan(rho / 20) (eq. 23), rho shifted by
        # ln(1e300): above every design that fails at its samples only
        assert stage_range(CROSSING_STAGE) == stage_range(9) == (1e5, 1e6)
        band = lambda rho: 1e5 + 9e5 * 2 / np.pi * np.arctan(rho / 20.0)
        np.testing.assert_allclose(d.fitness[0], band(cap_rho + np.log(d.max_cond[0])),
                                   rtol=1e-12)
        assert band(cap_rho) < d.fitness[0] < 1e6


def test_synthesis_file_entries_and_errors(tmp_path):
    cfg = sf.load_config(EXAMPLE)
    table = cfg["task"]["free_rotation"]
    assert _problem(cfg).settings.free_rotation == RD.RedundancySettings(**table)
    p = _problem(sf.with_free_rotation(cfg, "joint_range"))
    assert p.settings.free_rotation == RD.RedundancySettings(**dict(table,
                                                                    criterion="joint_range"))
    settings = sf.build_problem(EXAMPLE, cfg, 0.04)[1]
    assert settings["free_rotation"] == dict(table)
    assert "free_rotation" not in sf.build_problem(EXAMPLE, sf.with_free_rotation(cfg, "fixed"),
                                                   0.04)[1]
    bad = [({"criterion": "speed"}, "unknown criterion 'speed'"),
           ({"criterion": "condition", "gain": 1.0}, r"unknown key\(s\) \['gain'\]"),
           ({"criterion": "condition", "max_rate": 0.0}, "max_rate > 0"),
           (3, "free_rotation must be 'fixed'")]
    for value, message in bad:
        with pytest.raises(sf.ConfigError, match=message):
            _problem(sf.with_free_rotation(cfg, value))
    delta = sf.load_config(REPO / "examples" / "delta.toml")
    delta["task"] = dict(delta.get("task", {}), free_rotation="condition")
    with pytest.raises(sf.ConfigError, match="robot that controls it: 3T3R, 3T1R or 2T1R robots, not 3T0R"):
        sf.build_problem(REPO / "examples" / "delta.toml", delta)


def test_refinement_refuses_a_free_rotation():
    space = _problem(sf.load_config(EXAMPLE)).space
    with pytest.raises(ValueError, match="free tool rotation"):
        make_refiner(space, settings=FitnessSettings(free_rotation=RD.RedundancySettings()))


# a Schoenflies robot (3T1R) on the pick-and-place cycle without a prescribed turn: the
# rotation about z is redundant (examples/4-RRRRR.toml; a design of its committed study)
SCHOENFLIES = REPO / "examples" / "4-RRRRR.toml"
SCHOENFLIES_DESIGN = np.array([[0.12698001, 0.01014116, 0.63179442, 0.8153161, 1.0]])
# a planar 3-RRR (2T1R) on the square without a prescribed turn (examples/planar_3rrr.toml,
# a design of its committed study): the class fitness's composition check on the smallest
# class programs
PLANAR = REPO / "examples" / "planar_3rrr.toml"
PLANAR_DESIGN = np.array([[0.49090012, 0.0, 0.5445074, 0.05974316]])


def _without_turn(path, mode):
    cfg = sf.load_config(path)
    cfg["task"]["rotation_deg"] = 0.0
    return sf.build_problem(path, sf.with_free_rotation(cfg, mode), 0.04)[0]


@pytest.fixture(scope="module")
def schoenflies():
    return _without_turn(SCHOENFLIES, "condition")


@pytest.fixture(scope="module")
def planar():
    return _without_turn(PLANAR, "condition"), _without_turn(PLANAR, "fixed")


def test_class_criterion_gradient_equals_central_differences(schoenflies):
    free = schoenflies
    robot = free.space.to_robot(SCHOENFLIES_DESIGN[0])
    tight = ik.IKSettings(max_iter=60, tol_trans=1e-13, tol_rot=1e-13)
    x = free.task.x[10]
    q = ik.pose_ik(robot, x, None, key=jax.random.PRNGKey(0), n_restarts=8, settings=tight).q
    assert float(jax.numpy.max(jax.numpy.abs(ik.pose_ik(robot, x, q, settings=tight).phi))) < 1e-10
    for name in RD.CRITERIA:
        _, g = RD.criterion_gradient(robot, q, x, name, "3T1R")
        h, hs = 1e-6, []
        for s in (1, -1):
            xs = x.at[5].add(s * h)
            qs = ik.pose_ik(robot, xs, q, settings=tight).q
            hs.append(float(RD.criterion(robot, qs, xs, name, "3T1R")))
        fd = (hs[0] - hs[1]) / (2 * h)
        assert abs(fd) > 1e-3, name  # not trivially 0 = 0
        np.testing.assert_allclose(float(g), fd, rtol=1e-5, err_msg=name)


def test_class_fitness_with_free_rotation_equals_the_composition(planar):
    free, fixed = planar
    assert free.settings.free_rotation.criterion == "condition"
    d = jax.tree.map(np.asarray, free.fitness.evaluate(PLANAR_DESIGN, free.task, free.limits))
    t = free.design_task(PLANAR_DESIGN[0])
    x, x0 = np.asarray(t.x), np.asarray(free.task.x)
    np.testing.assert_array_equal(x[:, :5], x0[:, :5])
    assert np.ptp(x[:, 5] - x0[:, 5]) > 0.1  # the rotation moved
    ref = jax.tree.map(np.asarray, fixed.fitness.evaluate(PLANAR_DESIGN, t, fixed.limits))
    assert int(d.stage[0]) == 0 and int(d.first_failure[0]) == t.n_samples
    for name in ("fitness", "stage", "energy", "max_cond", "mass", "first_failure",
                 "actuator_force", "q_start", "range_trajectory"):
        np.testing.assert_allclose(getattr(d, name)[0], getattr(ref, name)[0], rtol=1e-12,
                                   atol=1e-12, err_msg=name)


def test_a_class_without_a_redundant_rotation_is_refused():
    for cls in ("3T0R", "3T2R"):
        with pytest.raises(ValueError, match=f"not {cls}"):
            RD.redundant_class(cls)
    assert RD.redundant_class("3T3R") is None
    assert RD.redundant_class("3T1R").name == "3T1R"


# a planar 3-RRR whose platform passes a singularity between two samples of the square at
# Ts 0.04, every sample's condition number below 140 (found by a random search)
PLANAR_CROSSING = np.array([[0.4961446812931869, 0.7990027925904307, 0.2631760625764509,
                             0.14022047838405616]])


def _planar_rrr_det_sign(robot, q, x):
    """sign det(J^-1) of a planar 3-RRR with actuated base joints along the joint trajectory q
    (T, 3, 3) at the poses x (T, 6), in closed form from the joint positions: the platform
    joint C_i moves with the base joint's rate along k x (E_i - A_i) across the distal link
    n_i = C_i - E_i, so theta_1' n_i . (k x (E_i - A_i)) = n_i . (v + phi' z x (C_i - P))."""
    from pkmjax.kinematics.legs import leg_forward_kinematics
    rot, pos = (np.asarray(v) for v in leg_forward_kinematics(robot, jax.numpy.asarray(q)))
    R0, p0 = np.asarray(robot.world_rot), np.asarray(robot.world_pos)
    pos = p0 + pos @ R0.T  # (T, 3 legs, 3 joints, 3) in the world
    k = rot[..., 0, :, 2] @ R0.T  # the base joints' axes (T, 3, 3)
    A, E, C = pos[..., 0, :], pos[..., 1, :], pos[..., 2, :]
    n = C - E
    P = np.broadcast_to(x[:, None, :3], C.shape)
    z = np.broadcast_to(np.array([0.0, 0.0, 1.0]), C.shape)
    num = np.stack([n[..., 0], n[..., 1], np.sum(n * np.cross(z, C - P), -1)], -1)
    den = np.sum(n * np.cross(k, E - A), -1)  # (T, 3)
    return np.sign(np.linalg.det(num)) * np.prod(np.sign(den), -1)


def test_a_class_robot_passing_a_singularity_between_samples_fails_the_condition_stage(planar):
    """The class fitness's crossing check (MobilityCheck.det_sign between solved samples)
    against the closed-form Jacobian of the planar 3-RRR along the trajectory the IK found:
    the crossing design fails as stage 28 with well-conditioned samples, and the committed
    design's verdict agrees with the oracle too."""
    _, fixed = planar
    robot = fixed.space.to_robot(PLANAR_CROSSING[0])
    assert robot.actuated == (0, 0, 0)
    x = np.asarray(fixed.task.x)
    for u in (PLANAR_CROSSING, PLANAR_DESIGN):
        rep = fixed.evaluate(u[0], with_trajectory=True)
        assert int(rep.diagnostics.first_failure) == x.shape[0]
        sign = _planar_rrr_det_sign(fixed.space.to_robot(u[0]), rep.q, x)
        assert np.all(np.abs(sign) == 1)
        crosses = np.count_nonzero(np.diff(sign)) > 0
        d = jax.tree.map(np.asarray, fixed.fitness.evaluate(u, fixed.task, fixed.limits))
        assert (int(d.stage[0]) == CROSSING_STAGE) == crosses, (u, d.stage)
        if u is PLANAR_CROSSING:
            assert crosses and d.max_cond[0] < 140
