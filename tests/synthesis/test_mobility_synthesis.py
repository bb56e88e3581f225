"""Synthesis of lower-mobility robots (pkmjax.synthesis.mobility): the paper's swarm finds
valid Delta designs on the pick-and-place cycle, whose energy equals the grid energy of an
independent power (the rate of the links' kinetic and potential energy, conftest's oracle);
an unreachable design fails the start pose's IK stage; a structure without the class's
mobility fails the named mobility stage."""
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import energy_rate

from pkmjax.backend.compile import jit
from pkmjax.dynamics.unified import grid_energy
from pkmjax.kinematics import mobility_ik as MIK
from pkmjax.kinematics.ik import pose_ik
from pkmjax.model import lower_mobility as LM
from pkmjax.model import mass
from pkmjax.optim import optimise as O
from pkmjax.synthesis import mobility as SM
from pkmjax.synthesis.fitness import design_key
from pkmjax.synthesis.ladder import MOBILITY_STAGE, STAGE_NAMES, class_ladder_rows
from pkmjax.task import tasks
from pkmjax.task.trajectory import pick_and_place_corners


@pytest.fixture(scope="module")
def delta_run():
    space = SM.delta_space()
    task = tasks.make_task(corners=pick_and_place_corners(start=(-0.1525, 0.0, 0.0)), ts=0.04)
    fitness = SM.class_fitness(space, task)
    # generation 0 evaluates an unreachable design first: the shortest arms, the highest base
    unreachable = [0.5, 0.5, 0.0, 0.0, 1.0]
    res = O.run(fitness, space.n_dims, O.OptimiserConfig(population_size=8, generations=2,
                                                         seed=3), initial=[unreachable])
    return space, task, res


def test_swarm_finds_valid_delta_designs_with_the_oracles_energy(delta_run):
    space, task, res = delta_run
    stage = np.asarray(res.aux.stage)
    assert int(res.best_aux.stage) == 0 and (stage == 0).sum() >= 4
    assert float(res.best_fitness) < 1e3
    # the best design re-evaluated outside the fitness, its power from the energy oracle
    u = jnp.asarray(res.best_x)
    robot = space.build(space.physical(u))
    start = pose_ik(robot, task.x[0], None, key=design_key(u), n_restarts=8,
                    settings=SM.ClassSettings().start_ik)
    tr = MIK.trajectory_ik(robot, task, start.q, "3T0R")
    assert int(tr.first_failure) == task.n_samples
    power = energy_rate(robot, tr.q, tr.qd, tr.qdd, task.x, task.xd, task.xdd)
    want = float(grid_energy(power, task.dt))
    assert want > 1.0
    np.testing.assert_allclose(float(res.best_aux.energy), want, rtol=1e-7)
    assert float(res.best_aux.mass) == pytest.approx(float(mass.total_moving_mass(robot)))


def test_unreachable_delta_fails_the_start_pose_stage(delta_run):
    _, _, res = delta_run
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
    fit, diag = jit(SM.class_fitness(space, task))(jnp.asarray([[0.0], [1.0]]))
    assert STAGE_NAMES[int(diag.stage[0]) - 1] == "mobility"
    assert int(diag.stage[0]) == MOBILITY_STAGE
    assert 10**7.5 <= float(fit[0]) < 1e8
    assert int(diag.first_failure[0]) == task.n_samples  # it did assemble along the task
    assert int(diag.stage[1]) == 0 and float(diag.mobility_ok[1]) == 1.0


def test_class_spaces_refuse_robots_of_another_class():
    with pytest.raises(ValueError, match="a 3T1R robot has 4 legs, this one 3"):
        SM.class_fitness(SM.delta_space()._replace(cls="3T1R"),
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
    fit, diag = jit(SM.class_fitness(space, task))(jnp.asarray([[0.5]]))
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


def test_limits_on_physical_values_take_the_papers_limit_bands():
    """ClassSettings.limits: a value above its limit lands in that limit's band (stage
    11 + catalogue index, value / limit - 1 normalised), below it no stage; limits on
    unknown or stage-owned values, or not positive, are refused."""
    from pkmjax.synthesis.objectives import OBJECTIVES, f_norm, limit_band
    values = {"energy": jnp.asarray(3.0), "actuator_force": jnp.asarray(120.0)}
    flags, vals, ids = SM.limit_rows(values, (("actuator_force", 50.0), ("energy", 5.0)))
    i = list(OBJECTIVES).index("actuator_force")
    assert ids == [11, 11 + i]  # catalogue order: energy first
    assert [bool(f) for f in flags] == [False, True]
    lo, hi = limit_band(i)
    assert float(vals[1]) == pytest.approx(lo + (hi - lo) * float(f_norm(120.0 / 50.0 - 1.0)))
    assert STAGE_NAMES[ids[1] - 1] == "limit_actuator_force"
    task = tasks.make_task(corners=pick_and_place_corners(), ts=0.1)
    for limits, msg in (((("stress_ratio", 1.0),), "limits energy, mass, actuator_force"),
                        ((("mass", -1.0),), "must be a positive number"),
                        ((("mass", 1.0), ("mass", 2.0)), "name a value twice"),
                        (("mass",), "pairs")):
        with pytest.raises(ValueError, match=msg):
            SM.class_fitness(SM.delta_space(), task, SM.ClassSettings(limits=limits))
