"""Regressor form of the inverse dynamics (pkmjax.regressor) against the full inverse
dynamics of pkmjax.dynamics, and link cross-section design (pkmjax.cross_section)."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pkmjax as pk
from pkmjax import dynamics as D, fitness as F
from pkmjax import regressor as RG
from conftest import UPS_HOME, random_inertia, ups_robot


@pytest.fixture(scope="module")
def ups_motion():
    robot = ups_robot().replace(world_pos=jnp.array([0.65, 0.35, -1.2]))
    task = F.make_task(10.0, ts=0.04)
    q0 = pk.pose_ik(robot, task.x[0], UPS_HOME, key=jax.random.PRNGKey(0), n_restarts=4).q
    tr = pk.jit(pk.trajectory_ik, static_argnums=(5,))(robot, task.x, task.xd, task.xdd, q0,
                                                       task.dt)
    assert int(tr.first_failure) == task.n_samples
    k = np.arange(0, task.n_samples, 7)  # a subset of samples keeps the full regressor small
    motion = (tr.q[k], tr.qd[k], tr.qdd[k], task.x[k], task.xd[k], task.xdd[k])
    return robot, motion


def test_parameters_round_trip(rng):
    mass, com, inertia = random_inertia(rng, 6, 6)
    back = RG.com_parameters(RG.origin_parameters(mass, com, inertia))
    for a, b in zip(back, (mass, com, inertia)):
        np.testing.assert_allclose(np.asarray(a), b, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("seed", [1, 2])
def test_regressor_equals_inverse_dynamics(ups_motion, seed):
    """Y pi equals the inverse dynamics of a robot with random inertial parameters pi (the
    regressor is taken at the robot's own parameters and never sees the random ones)."""
    robot, motion = ups_motion
    ms = D.MotionSoA.from_arrays(*motion)
    Y = pk.jit(RG.inertial_regressor)(robot, ms)
    rng = np.random.default_rng(seed)
    lm, lc, li = random_inertia(rng, 6, 6)
    A = rng.normal(0, 0.3, (3, 3))
    other = pk.with_inertia(robot, lm, lc, li, rng.uniform(1, 5), rng.normal(0, 0.05, 3),
                            A @ A.T + 0.05 * np.eye(3))
    links, plf = RG.robot_parameters(other)
    y = RG.apply_columns(Y, jnp.concatenate([links.reshape(-1), plf]))
    full = pk.jit(D.inverse_dynamics)(other, *motion)
    for got, want in ((y.tau_a, full.tau_a), (y.joint_force, full.joint_force),
                      (y.joint_moment, full.joint_moment), (y.power, full.power)):
        scale = float(jnp.max(jnp.abs(want)))
        err = float(jnp.max(jnp.abs(got - want))) / scale
        assert scale > 1e-3 and err <= 1e-10, err


# ------------------------------------------------------------------ cross-section design

from pkmjax import cross_section as CS, mass as M, paper, stages  # noqa: E402


@pytest.fixture(scope="module")
def section_case():
    """Robot III's example design at tilt 0 (valid, stress ratio ~0.66 with the paper's
    tube), its motion, and its section models for one tube class and one per joint."""
    name = "III"
    space = paper.design_space(name, "paper")
    u = jnp.asarray(paper.EXAMPLE_DESIGNS[name])
    task = F.make_task(0.0, ts=0.04)
    st = F.FitnessSettings()
    lim = F.default_limits("paper", st)
    _, diag = F.make_fitness(name)(u[None], task)
    phys = space.physical(u)
    robot = space.robot(phys)
    classes = (CS.single_class(robot.n_joints), CS.per_joint_classes(robot.n_joints))

    @pk.jit
    def models(robot, task):
        cs = stages.stage_corners(robot, task, lim, st, F.design_key(u), phys["r_base"],
                                  phys["r_plf"])
        sol = stages.stage_trajectory(robot, task, st, lim, cs.q[0])
        ms = D.MotionSoA.on_path(sol.q, sol.qd, sol.qdd, task)
        kin = D.ConstraintFactors(sol.ev, sol.factors)
        return tuple(CS.section_model(robot, ms, kin, c, task.dt) for c in classes)

    return diag, lim, classes, models(robot, task)


def test_sections_of_the_paper_tube_reproduce_the_fitness(section_case):
    """(*) at the scenario's tube gives the fitness's energy, stress ratio and mass."""
    diag, lim, classes, models = section_case
    assert int(diag.stage[0]) == 0
    mm = M.PUBLISHED
    for space, model in zip(classes, models):
        tube = jnp.tile(jnp.asarray([mm.tube_diameter, mm.tube_wall]), (space.n_classes, 1))
        v = CS.section_values(model, space, tube, lim.yield_strength)
        for got, want in ((v.energy, diag.energy[0]), (v.stress_ratio, diag.stress_ratio[0]),
                          (v.mass, diag.mass[0])):
            np.testing.assert_allclose(float(got), float(want), rtol=1e-10)


def _grid_best(model, space, lim, objective, n=121):
    g = jnp.stack(jnp.meshgrid(jnp.linspace(0, 1, n), jnp.linspace(0, 1, n), indexing="ij"),
                  -1).reshape(-1, 1, 2)
    # a row of the grid at a time: all n^2 tubes at once would hold n^2 copies of the cut
    # wrenches of every sample (gigabytes)
    vals = jax.jit(lambda g: jax.lax.map(lambda uu: CS.section_values(
        model, space, CS.sections_from_unit(space, uu), lim.yield_strength), g,
        batch_size=n))(g)
    o = vals.energy if objective == "energy" else vals.mass
    return float(jnp.min(jnp.where(vals.stress_ratio <= 1.0, o, jnp.inf)))


@pytest.mark.parametrize("objective", ["energy", "mass"])
def test_inner_optimum_is_feasible_local_and_beats_a_grid(section_case, objective):
    diag, lim, classes, models = section_case
    space, model = classes[0], models[0]
    r = jax.jit(lambda m: CS.optimise_sections(m, space, lim.yield_strength, objective))(model)
    val = lambda v: float(v.energy if objective == "energy" else v.mass)
    assert bool(r.feasible) and float(r.values.stress_ratio) <= 1.0
    best = val(r.values)
    assert best <= _grid_best(model, space, lim, objective) * (1 + 1e-9)
    # finite differences: no feasible neighbour in the box is better
    for i in range(2):
        for s in (-1, 1):
            uu = jnp.clip(r.unit.at[0, i].add(s * 1e-3), 0.0, 1.0)
            v = CS.section_values(model, space, CS.sections_from_unit(space, uu),
                                  lim.yield_strength)
            if float(v.stress_ratio) <= 1.0:
                assert val(v) >= best * (1 - 1e-9), (i, s)
    # the paper's tube is heavier than needed here: the optimum saves energy and mass
    assert best < float(
        (diag.energy if objective == "energy" else diag.mass)[0])


def test_inner_optimisation_repairs_an_overstressed_design(section_case):
    """With half the yield strength the paper's tube fails stage 10 (ratio ~1.3); the inner
    optimisation finds admissible tubes, for one class and for one class per joint."""
    diag, lim, classes, models = section_case
    weak = lim.yield_strength / 2
    assert float(diag.stress_ratio[0]) * 2 > 1.0
    for space, model in zip(classes, models):
        r = jax.jit(lambda m: CS.optimise_sections(m, space, weak, "mass"))(model)
        assert bool(r.feasible) and float(r.values.stress_ratio) <= 1.0
        assert np.all(np.asarray(r.sections[:, 1]) <= np.asarray(r.sections[:, 0]) / 4 + 1e-15)
    # one tube per joint is at least as light as one tube for all
    r1 = jax.jit(lambda m: CS.optimise_sections(m, classes[0], weak, "mass"))(models[0])
    r6 = jax.jit(lambda m: CS.optimise_sections(m, classes[1], weak, "mass"))(models[1])
    assert float(r6.values.mass) <= float(r1.values.mass) * (1 + 1e-6)
    # working on each link's peak samples finds what working on every sample finds
    full = jax.jit(lambda m: CS.optimise_sections(m, classes[0], weak, "mass",
                                                  peaks=None))(models[0])
    np.testing.assert_allclose(np.asarray(r1.sections), np.asarray(full.sections), rtol=1e-9)


def test_peak_samples_hold_every_links_peak(section_case):
    """The cut wrenches at the peak samples of some tubes give those tubes' stress of every
    link exactly, and the energy of every sample."""
    diag, lim, classes, models = section_case
    space, model = classes[1], models[1]
    tubes = CS.sections_from_unit(space, jnp.asarray(
        np.random.default_rng(3).uniform(0, 1, (space.n_classes, 2))))
    idx = CS.peak_samples(model, space, tubes, 2)
    T, m, n = model.offset.joint_force.shape[:3]
    assert idx.shape == (6, m, n) and int(idx.min()) >= 0 and int(idx.max()) < T
    full = CS.section_values(model, space, tubes, lim.yield_strength)
    few = CS.section_values(CS.at_samples(model, idx), space, tubes, lim.yield_strength)
    np.testing.assert_allclose(np.asarray(few.stress), np.asarray(full.stress), rtol=1e-14)
    assert float(few.energy) == float(full.energy)


def test_section_space_validation():
    with pytest.raises(ValueError, match="one class per joint"):
        CS.SectionSpace((0, 0), ("tube",)).validate(6)
    with pytest.raises(ValueError, match="t_min"):
        CS.single_class(6, diameter=(1e-3, 2e-3), wall=(1e-3, 2e-3))
