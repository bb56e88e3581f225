"""Synthesis of lower-mobility robots (pkmjax.synthesis.mobility): the Delta of
``examples/delta.toml`` (a DesignSpace of the catalogue chain RUU) as a Problem: the paper's
swarm finds valid designs on the pick-and-place cycle, whose energy equals the grid energy of
an independent power (the rate of the links' kinetic and potential energy, conftest's
oracle); an unreachable design fails the start pose's IK stage; limits on physical values
take their bands; a structure without the class's mobility fails the named mobility
stage; the synthesis command line runs the example file."""
import dataclasses
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from conftest import energy_rate

from pkmjax.dynamics.unified import grid_energy
from pkmjax.io import synthesis_file as sf
from pkmjax.kinematics import mobility_ik as MIK
from pkmjax.model import lower_mobility as LM
from pkmjax.model import mass
from pkmjax.optim import optimise as O
from pkmjax.synthesis import class_spaces as CSP
from pkmjax.synthesis import mobility as SM
from pkmjax.synthesis.fitness import design_key
from pkmjax.synthesis.ladder import MOBILITY_STAGE, STAGE_NAMES, class_ladder_rows
from pkmjax.synthesis.objectives import OBJECTIVES, f_norm, limit_band
from pkmjax.synthesis.settings import default_limits
from pkmjax.task import tasks
from pkmjax.task.trajectory import pick_and_place_corners

DELTA = Path(__file__).resolve().parents[2] / "examples" / "delta.toml"
TS = 0.04  # the tests' sample time (the file's is 0.01)


@pytest.fixture(scope="module")
def delta_run():
    problem, _ = sf.build_problem(DELTA, sf.load_config(DELTA), ts_override=TS)
    # generation 0 evaluates an unreachable design first: the shortest arms
    unreachable = [0.5, 0.5, 0.0, 0.0]
    res = problem.run(O.OptimiserConfig(population_size=8, generations=2, seed=3),
                      initial=[unreachable])
    return problem, res


def test_swarm_finds_valid_delta_designs_with_the_oracles_energy(delta_run):
    problem, res = delta_run
    space, task = problem.space, problem.task
    assert space.mobility == "3T0R" and (space.base, space.platform) == ("G2", "P5")
    stage = np.asarray(res.aux.stage)
    assert int(res.best_aux.stage) == 0 and (stage == 0).sum() >= 4
    assert float(res.best_fitness) < 1e3
    # the best design re-evaluated outside the fitness, its power from the energy oracle
    u = jnp.asarray(res.best_x)
    robot = space.to_robot(u)
    start = MIK.pose_ik(robot, task.x[0], None, "3T0R", key=design_key(u), n_restarts=8,
                        settings=SM.ClassSettings().start_ik)
    tr = MIK.trajectory_ik(robot, task, start.q, "3T0R")
    assert int(tr.first_failure) == task.n_samples
    power = energy_rate(robot, tr.q, tr.qd, tr.qdd, task.x, task.xd, task.xdd)
    want = float(grid_energy(power, task.dt))
    assert want > 1.0
    np.testing.assert_allclose(float(res.best_aux.energy), want, rtol=1e-7)
    assert float(res.best_aux.mass) == pytest.approx(float(mass.total_moving_mass(robot)))
    report = problem.report(res)
    assert report.valid and report.objectives["energy"] == pytest.approx(want, rel=1e-7)
    assert set(report.physical) == {"r_base", "r_plf", "a2", "a4"}
    # what needs the 3T3R dynamics says so
    with pytest.raises(ValueError, match="not available for 3T0R robots yet"):
        problem.motion(res.best_x)
    from pkmjax.synthesis.refine import make_refiner
    with pytest.raises(ValueError, match="3T0R design space: the 3T3R fitness and refinement"):
        make_refiner(space)


def test_limits_on_physical_values_take_the_papers_limit_bands(delta_run):
    """A limit below the best design's actuator torque puts it in that limit's band (stage
    11 + catalogue index, value / limit - 1 normalised), traced: the same program; limits
    on values the class fitness does not compute, or not positive, are refused."""
    problem, res = delta_run
    force = float(res.best_aux.actuator_force)
    lim = default_limits("energy", {"actuator_force": force / 2})
    # two rows: the shape of the collision test's call, so that both share one program
    fit, diag = problem.fitness(jnp.stack([jnp.asarray(res.best_x)] * 2), limits=lim)
    i = list(OBJECTIVES).index("actuator_force")
    assert STAGE_NAMES[int(diag.stage[0]) - 1] == "limit_actuator_force"
    lo, hi = limit_band(i)
    assert float(fit[0]) == pytest.approx(lo + (hi - lo) * float(f_norm(1.0)), rel=1e-9)
    # the link stress from the class's cut wrenches: computed, and a limit on it binds
    ratio = float(res.best_aux.stress_ratio)
    assert 1e-4 < ratio < 1.0
    fit, diag = problem.fitness(jnp.stack([jnp.asarray(res.best_x)] * 2),
                                limits=default_limits("energy", {"stress_ratio": ratio / 2}))
    assert STAGE_NAMES[int(diag.stage[0]) - 1] == "limit_stress_ratio"
    task = problem.task
    no_collision = dataclasses.replace(problem.space, collision=None)
    for space, limits, msg in (
            (problem.space, {"stiffness": 1.0}, "unknown"),
            (no_collision, {"collision_distance": 0.01},
             "'collision_distance' needs a collision model: the design space Delta 3-RUU"),
            (problem.space, {"mass": -1.0}, "limit 'mass': give a finite number > 0")):
        with pytest.raises(ValueError, match=msg):
            SM.class_fitness(space, task, limits=limits)


def _tube_space(problem, **design):
    """The Delta's space with a cross-section design of one tube class (10-50 mm, walls
    0.5-5 mm); equal spaces share one compiled program."""
    from pkmjax.sections import tubes as CS
    sp = CS.single_class(5, diameter=(10e-3, 50e-3), wall=(0.5e-3, 5e-3))
    return dataclasses.replace(problem.space, **{k: v for k, v in design.items()
                                                  if k != "mode" and k != "steps"},
                               sections=CS.SectionDesign(sp, mode=design.get("mode", "joint"),
                                                         steps=design.get("steps", 60)))


def _unit_tube(space, D, t):
    """The joint mode's unit coordinates of the tube (D, t) [m]."""
    (d0, d1), (t0, t1) = space.sections.space.diameter, space.sections.space.wall
    return [(D - d0) / (d1 - d0), (t - t0) / (min(t1, D / 4) - t0)]


def test_joint_mode_tubes_of_a_delta_set_its_inertia_and_stress(delta_run):
    """Joint cross-section design for a lower class: two tube variables appended to u; at
    the mass model's tube the fitness, energy, stress and mass are the fixed space's (the
    tube inertia and the stress section come from the variables: another code path), a
    thin-walled narrow tube is lighter and more stressed."""
    problem, res = delta_run
    space = _tube_space(problem)
    assert space.variables[-2:] == ("D_tube", "wall_tube")
    mm = space.mass_model
    u = np.asarray(res.best_x)
    pop = jnp.asarray([[*u, *_unit_tube(space, mm.tube_diameter, mm.tube_wall)],
                       [*u, 0.0, 0.0]])
    _, d = SM.class_fitness(space, problem.task)(pop)
    _, fixed = problem.fitness(jnp.stack([jnp.asarray(u)] * 2))
    for name in ("fitness", "energy", "stress_ratio", "mass"):
        np.testing.assert_allclose(float(getattr(d, name)[0]), float(getattr(fixed, name)[0]),
                                   rtol=1e-9, err_msg=name)
    np.testing.assert_allclose(np.asarray(d.tubes[0]), [[mm.tube_diameter, mm.tube_wall]],
                               rtol=1e-12)
    np.testing.assert_allclose(np.asarray(d.tubes[1]), [[10e-3, 0.5e-3]], rtol=1e-12)
    # 10 x 0.5 mm: 15 mm^2 of section against 131 mm^2, a twentieth of the section modulus
    assert float(d.mass[1]) < float(d.mass[0])
    assert float(d.stress_ratio[1]) > 5 * float(d.stress_ratio[0]) > 0


def test_nested_tubes_repair_an_overstressed_delta(delta_run):
    """Nested cross-section design for a lower class: with a material of a third of the
    stress the mass model's tube carries (so that tube fails the stress stage by 3x), the
    inner optimisation (on the class's regressor, pkmjax.sections.tubes.class_section_model)
    finds heavier tubes within the bounds at the stress limit; the same tubes as the joint
    mode's variables (the inverse dynamics of the robot with them, no regressor) give the
    same energy and mass, and the same stress relative to the yield strength."""
    problem, res = delta_run
    u = jnp.asarray(res.best_x)
    mm = problem.space.mass_model
    factor = float(res.best_aux.stress_ratio) / 3
    nested = _tube_space(problem, mode="nested", steps=30,
                         mass_model=mm._replace(yield_strength=mm.yield_strength * factor))
    _, d = SM.class_fitness(nested, problem.task)(jnp.stack([u, u]))
    assert int(d.stage[0]) == 0 and 0.9 < float(d.stress_ratio[0]) <= 1.0 + 1e-9
    (D, t), = np.asarray(d.tubes[0])
    assert 10e-3 <= D <= 50e-3 and 0.5e-3 <= t <= min(5e-3, D / 4)
    assert float(d.mass[0]) > float(res.best_aux.mass)
    joint = _tube_space(problem)
    _, dj = SM.class_fitness(joint, problem.task)(
        jnp.asarray([[*u, *_unit_tube(joint, D, t)], [*u, 0.0, 0.0]]))
    for name in ("energy", "mass"):
        np.testing.assert_allclose(float(getattr(dj, name)[0]), float(getattr(d, name)[0]),
                                   rtol=1e-9, err_msg=name)
    np.testing.assert_allclose(float(dj.stress_ratio[0]) / factor, float(d.stress_ratio[0]),
                               rtol=1e-9)


def test_delta_collision_stages_find_crossing_arms_and_the_conveyor(delta_run):
    """The Delta file checks self-collision (the default) and a conveyor box whose top lies
    15 mm below the lowest surface of the platform's capsules (the fixture's program).  Two
    designs in one call:

    - a short base radius with long upper arms (the best design of this swarm without
      collision stages): the upper arms of legs 2 and 3, mirror images about the plane
      y = 0 (the task keeps y = 0), point inwards across that plane at some samples, so
      they meet there and their smallest gap is minus the two radii: stage
      'self_collision_trajectory';
    - the middle of the space: no pair closer than 5 cm, so valid with the conveyor's gap
      as its clearance (15 mm); on the cycle lowered by 20 mm (a traced task: the same
      program) stage 'obstacles_trajectory' by the closed-form depth from the task alone
      (the platform points r(t) + b_i less the tube radius at the cycle's lowest sample:
      the three ring capsules and the three forearms that end there each count once),
      clearance -5 mm."""
    problem, _ = delta_run
    from pkmjax.collision.capsules import pose_points
    task = problem.task
    radius = 0.0267 / 2  # the paper mass model's tube (the file sets no mass model)
    u_cross = jnp.asarray([0.0, 0.19315897, 0.27702233, 0.0])
    u_mid = jnp.full(4, 0.5)
    np.testing.assert_array_equal(np.asarray(task.x[:, [1, 3, 4, 5]]), 0.0)  # y = 0, level

    def trajectory(u):
        robot = problem.space.to_robot(u)
        start = MIK.pose_ik(robot, task.x[0], None, "3T0R", key=design_key(u), n_restarts=8,
                            settings=SM.ClassSettings().start_ik)
        return robot, pose_points(robot, MIK.trajectory_ik(robot, task, start.q, "3T0R").q)

    # the crossing design's upper arm of leg 2 (points 1 -> 2) crosses y = 0 at some
    # samples, where it meets its mirror image (distance 0)
    _, pts = trajectory(u_cross)
    y = np.asarray(pts[1]).reshape(-1, 3, 6)
    assert np.all(y[:, 1, 1] > 0) and np.any(y[:, 1, 2] < 0)
    np.testing.assert_allclose(y[:, 2], -y[:, 1], atol=1e-9)  # leg 3 mirrors leg 2
    # the middle design: the platform points' heights (x is in the world frame) on the
    # cycle lowered by 20 mm
    robot, pts = trajectory(u_mid)
    (lo_box, hi_box), = problem.space.collision.obstacle_boxes
    z_b = np.asarray(task.x[:, 2])[:, None] + np.asarray(robot.plf_pos)[None, :, 2]
    assert hi_box[2] == pytest.approx(z_b.min() - radius - 0.015, abs=1e-12)
    z_low = z_b.min(0) - 0.02  # (legs,) each platform point's lowest height, m
    ring = np.minimum(z_low, np.roll(z_low, -1))  # capsule B_i - B_i+1
    want = sum(max(hi_box[2] - (z - radius), 0.0) for z in np.concatenate([z_low, ring]))
    assert want == pytest.approx(6 * 0.005, rel=1e-6)  # the points lie in one plane
    # its other bodies stay above the box: the base, the cranks and the elbows lie higher
    z = np.asarray(pts[2]).reshape(-1, 3, 6)
    assert np.all(z[:, :, :-2].min(-1) > z_b + 0.05)

    pop = jnp.stack([u_cross, u_mid])
    lowered = task._replace(corners=task.corners.at[:, 2].add(-0.02),
                            x=task.x.at[:, 2].add(-0.02))
    out = []
    for t in (task, lowered):
        fit, diag = problem.fitness(pop, task=t)
        out.append((np.asarray(fit), [STAGE_NAMES[s - 1] if s else "valid"
                                      for s in np.asarray(diag.stage)],
                    np.asarray(diag.collision_distance)))
    (fit, stage, clear), (fit_low, stage_low, clear_low) = out
    assert stage == ["self_collision_trajectory", "valid"]
    assert stage_low == ["self_collision_trajectory", "obstacles_trajectory"]
    assert 2e6 <= fit[0] < 2.5e6  # the 3T3R ladder's band of the trajectory's self-collision
    assert clear[0] == pytest.approx(-2 * radius, abs=1e-9)
    assert clear_low[0] == pytest.approx(-2 * radius, abs=1e-9)
    assert clear[1] == pytest.approx(0.015, abs=1e-9)
    lo, hi = 1e6, 1.5e6  # and of its obstacles
    assert fit_low[1] == pytest.approx(lo + (hi - lo) * float(f_norm(want / 0.1, 1.0)),
                                       rel=1e-9)
    assert clear_low[1] == pytest.approx(-0.005, abs=1e-9)


def test_trajectory_ik_stops_iterating_after_the_first_failure(delta_run):
    """The cycle pushed out of reach in its second half (z lowered by up to 1 m): the class
    trajectory IK fails at a sample k and iterates no further sample; the samples up to k
    are those of the same IK on the path cut after k (the scan is causal, so freezing
    changes nothing before the failure); a frozen trajectory iterates nowhere."""
    problem, res = delta_run
    task = problem.task
    T = task.n_samples
    drop = jnp.clip(jnp.linspace(-1.0, 1.0, T), 0.0, None)  # 0 for the first half
    far = task._replace(x=task.x.at[:, 2].add(-drop))
    robot = problem.space.to_robot(jnp.asarray(res.best_x))
    q0 = jnp.asarray(res.best_aux.q_start)
    tr = MIK.trajectory_ik(robot, far, q0, "3T0R")
    k = int(tr.first_failure)
    assert T // 2 < k < T - 1
    its = np.asarray(tr.iterations)
    assert its[k] > 0 and np.all(its[k + 1:] == 0)
    cut = MIK.trajectory_ik(robot, far._replace(x=far.x[:k + 1], xd=far.xd[:k + 1],
                                                xdd=far.xdd[:k + 1]), q0, "3T0R")
    assert int(cut.first_failure) == k
    np.testing.assert_array_equal(np.asarray(cut.q[:k]), np.asarray(tr.q[:k]))
    np.testing.assert_array_equal(np.asarray(cut.iterations), its[:k + 1])
    frozen = MIK.trajectory_ik(robot, task, q0, "3T0R", frozen=True)
    assert np.all(np.asarray(frozen.iterations) == 0)


def test_unreachable_delta_fails_the_start_pose_stage(delta_run):
    _, res = delta_run
    assert STAGE_NAMES[int(res.aux.stage[0, 0]) - 1] == "ik_corners"
    lo, hi = class_ladder_rows()[0][1:3]
    assert lo <= float(res.fitness[0, 0]) < hi


def test_structure_without_the_class_mobility_fails_the_mobility_stage():
    """Tsai's 3-UPU with every leg's joint frames alike keeps two platform rotations
    (kinematics test): it assembles and tracks the task, then fails stage 'mobility'; the
    same space with Tsai's frames passes it."""
    azimuth = np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3])
    np.testing.assert_allclose(  # the traced frames below are star_frames'
        np.stack([np.stack([np.cos(azimuth), np.sin(azimuth), 0 * azimuth], -1),
                  np.tile([0.0, 0.0, -1.0], (3, 1)),
                  np.stack([-np.sin(azimuth), np.cos(azimuth), 0 * azimuth], -1)], -1),
        LM.star_frames(azimuth)[1], atol=1e-15)
    template = LM.tsai_upu()

    def build(p):
        phi = p[0] * jnp.asarray(azimuth, p.dtype)  # 0: every leg's frames leg 1's; 1: Tsai's
        c, s, z = jnp.cos(phi), jnp.sin(phi), 0 * phi
        # x radial, z tangential, y = z x x (pkmjax.model.lower_mobility.star_frames)
        R = jnp.stack([jnp.stack([c, s, z], -1), jnp.stack([z, z, -1 + z], -1),
                       jnp.stack([-s, c, z], -1)], -1)
        robot = template.replace(base_rot=R, plf_rot=R,
                                 world_pos=jnp.asarray([0.0, 0.0, 0.6], p.dtype))
        return mass.with_mass_model(robot, 0.2)

    space = SM.ClassSpace("3-UPU frames", "3T0R", ("spread",), (0.0,), (1.0,), build)
    task = tasks.make_task(corners=pick_and_place_corners(start=(-0.05, 0.0, 0.0),
                                                          across=0.1), ts=0.1)
    fit, diag = SM.class_fitness(space, task)(jnp.asarray([[0.0], [1.0]]))
    assert STAGE_NAMES[int(diag.stage[0]) - 1] == "mobility"
    assert int(diag.stage[0]) == MOBILITY_STAGE
    assert 10**7.5 <= float(fit[0]) < 1e8
    assert int(diag.first_failure[0]) == task.n_samples  # it did assemble along the task
    assert int(diag.stage[1]) == 0


def test_class_spaces_refuse_robots_of_another_class():
    with pytest.raises(ValueError, match="a 3T1R robot has 4 legs, this one 3"):
        SM.class_fitness(CSP.delta_space()._replace(cls="3T1R"),
                         tasks.make_task(corners=pick_and_place_corners(), ts=0.1))


def test_5upu_fails_the_mobility_stage():
    """On a 3T2R task (the pick-and-place cycle: translations, the tool axis vertical, its
    rotation free) the 5-UPU assembles at the start but its legs cannot follow the class's
    tilts: stage 'mobility'.  (That the 5-RPUR keeps its mobility is checked by the
    kinematics tests; a second program here would double this test's compile time.)"""
    task = tasks.make_task(corners=pick_and_place_corners(start=(-0.05, 0.0, 0.0),
                                                          across=0.1), ts=0.1)
    template = LM.upu_5()

    def build(p):
        return mass.with_mass_model(template.replace(
            world_pos=jnp.stack([0 * p[0], 0 * p[0], -p[0]])), 0.3)

    space = SM.ClassSpace("5-UPU", "3T2R", ("depth_m",), (0.6,), (0.6,), build)
    fit, diag = SM.class_fitness(space, task)(jnp.asarray([[0.5]]))
    assert int(diag.stage[0]) == MOBILITY_STAGE, STAGE_NAMES[int(diag.stage[0]) - 1]
    assert 10**7.5 <= float(fit[0]) < 1e8


def test_class_synthesis_command_line_checks_its_arguments_and_builds_its_tasks(capsys):
    """experiments.class_synthesis: bad numbers stop with argparse's error naming the option;
    every space's task moves only in its class's coordinates (the rpur cube centred over the
    base, its edge as asked)."""
    from experiments import class_synthesis as CS
    for argv, option in ((["delta", "--particles", "1"], "--particles"),
                         (["rpur", "--edge", "-0.1"], "--edge"), (["delta", "--ts", "0"], "--ts"),
                         (["hexapod"], "invalid choice")):
        with pytest.raises(SystemExit):
            CS.parse_args(argv)
        assert option in capsys.readouterr().err
    assert CS.parse_args(["schoenflies"]).generations == 20
    for name in CS.SPACES:  # each task moves only in its class's coordinates (and free ones)
        space, task = CS.space_and_task(name, 0.1, 15.0, 0.2)
        c = SM.MB.mobility_class(space.cls)
        held = [k for k in range(6) if k not in c.coordinates + c.free]
        x = np.asarray(task.x)
        assert task.dt == 0.1 and np.all(x[:, held] == x[0, held]), name
        assert np.ptp(x[:, list(c.coordinates)], axis=0).max() > 0.05, name
    _, task = CS.space_and_task("rpur", 0.1, 15.0, 0.2)
    c = np.asarray(task.corners)
    np.testing.assert_allclose((c[:, :2].max(0) + c[:, :2].min(0)) / 2, 0.0, atol=0.2 / 17)
    np.testing.assert_allclose(c[:, :3].max(0) - c[:, :3].min(0), 0.2, rtol=1e-12)


def test_synthesis_command_line_runs_the_delta_file(delta_run, tmp_path, capsys):
    """``python -m experiments.synthesise examples/delta.toml`` (in process, at the tests'
    sample time: the fixture's program): a valid design, its row and run record with the
    class, the physical parameters in m, its collision model; its collision figures; its
    MuJoCo export."""
    import json

    from experiments import synthesise as syn
    from pkmjax.io.study import read_results
    out = tmp_path / "delta"
    assert syn.main([str(DELTA), "--particles", "8", "--generations", "1", "--ts", str(TS),
                     "--out", str(out), "--no-figures"]) == 0
    row = read_results(out / "results.csv")[0]
    assert row["valid"] == "True" and float(row["energy_J"]) > 1.0
    study = json.loads((out / "study.json").read_text())
    assert study["mobility"] == "3T0R" and study["path"] == "pick_and_place"
    assert study["collision"]["self_collision"] and study["collision"]["obstacle_boxes"]
    rec = json.loads((out / "runs" / "rep_0.json").read_text())
    assert rec["physical_units"] == {"r_base": "m", "r_plf": "m", "a2": "m", "a4": "m"}
    # the run's collision figures (its whole trajectory, without the collision stages): the
    # smallest gap of the robot's own bodies they find, or the conveyor's 15 mm where that
    # is smaller, is the clearance the fitness reported
    from experiments import collision_figures as cf
    figs = tmp_path / "figures"
    assert cf.main([str(out / "runs" / "rep_0.json"), "--space", str(DELTA),
                    "--out", str(figs)]) == 0
    pngs = sorted(p.name for p in figs.glob("*.png"))  # named by the two folders above runs/
    assert [n.split("delta_")[-1] for n in pngs] == ["rep_0_capsules.png", "rep_0_gap.png"]
    gap_mm = float(capsys.readouterr().out.split("smallest gap ")[-1].split(" mm")[0])
    assert min(gap_mm, 15.0) == pytest.approx(1e3 * float(row["collision_distance_m"]),
                                              abs=0.05)
    # the run exported as experiments.export does for any class: the MJCF's loops close at
    # the trajectory the CSV holds (MuJoCo's welds at pkmjax's joint values), its forces
    # those of the class's inverse dynamics (finite, not all zero)
    mujoco = pytest.importorskip("mujoco")
    import csv

    from experiments import export as ex
    from pkmjax.io import mujoco_check
    xml = tmp_path / "delta.xml"
    assert ex.main([str(out / "runs" / "rep_0.json"), "--space", str(DELTA),
                    "--out", str(xml)]) == 0
    M = mujoco.MjModel.from_xml_path(str(xml))
    with open(tmp_path / "delta_trajectory.csv") as f:
        rows = list(csv.reader(f))
    head, data = rows[0], np.asarray(rows[1:], float)
    qcols = [i for i, h in enumerate(head) if "_q" in h and "_qd" not in h]
    assert len(qcols) == M.nq == 15 and len(data) == problem_samples(out)
    x, q = data[::10, 1:7], data[::10][:, qcols].reshape(-1, 3, 5)
    weld, pos, rot = mujoco_check.closure_errors(M, x, q)
    assert weld < 1e-9 and pos < 1e-9 and rot < 1e-9
    tau = data[:, [i for i, h in enumerate(head) if h.startswith("act")]]
    assert tau.shape[1] == 3 and np.all(np.isfinite(tau)) and np.abs(tau).max() > 0.1


def problem_samples(out):
    import json
    study = json.loads((out / "study.json").read_text())
    return tasks.make_task(corners=np.asarray(study["corners"]), ts=study["ts"]).n_samples
