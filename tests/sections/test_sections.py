"""Cross-section design as a mode of the synthesis (DesignSpace.sections): the fitness of
designs with the tubes of pkmjax.sections.tubes (nested) or with tubes among their variables
(joint).  One population of two designs per fitness keeps the compiled programs few."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pkmjax import paper
from pkmjax.sections import tubes as CS
from pkmjax.synthesis import fitness as F
from pkmjax.synthesis import stages
from pkmjax.synthesis.settings import default_limits
from pkmjax.synthesis.types import FitnessSettings
from pkmjax.task.scenario import get_scenario
from pkmjax.task.tasks import make_task

NAME = "III"
PAPER_TUBE = (26.7e-3, 1.67e-3)


@pytest.fixture(scope="module")
def case():
    """Robot III's example design at tilt 0 and a random design, with half the yield
    strength: the example's stress ratio with the paper's tube is ~1.3 (stage 10), the
    random design fails earlier."""
    u = jnp.asarray(paper.EXAMPLE_DESIGNS[NAME])[None]
    rng = np.random.default_rng(3)
    pop = jnp.concatenate([u, jnp.asarray(rng.uniform(0, 1, (1, u.shape[1])))])
    task = make_task(0.0, ts=0.04)
    lim = default_limits()
    # the fixed-tube fitness of 16 designs (the two, repeated): the program of
    # tests/synthesis/test_fitness.py (the yield strength is traced), which the persistent
    # cache then serves
    fixed = F.make_fitness(_weak(paper.design_space(NAME)))(jnp.tile(pop, (8, 1)), task, lim)[1]
    return pop, task, lim, fixed


def _weak(space):
    """The space with half the yield strength of its links' material."""
    mm = space.mass_model
    return space.replace(mass_model=mm._replace(yield_strength=mm.yield_strength / 2))


@pytest.fixture(scope="module")
def nested(case):
    pop, task, weak, _ = case
    space = _weak(paper.design_space(NAME, sections=CS.SectionDesign(CS.single_class(6),
                                                                     objective="mass")))
    return space, F.make_fitness(space)(pop, task, weak)[1]


def test_nested_sections_repair_an_overstressed_design(case, nested):
    _, _, _, fixed = case
    _, d = nested
    assert int(fixed.stage[0]) == 10 and float(fixed.stress_ratio[0]) > 1.0
    assert int(d.stage[0]) == 0 and float(d.stress_ratio[0]) <= 1.0
    D, t = np.asarray(d.tubes[0, 0])
    assert 10e-3 <= D <= 80e-3 and 0.5e-3 <= t <= D / 4
    np.testing.assert_allclose(np.asarray(fixed.tubes[0]), [PAPER_TUBE])
    # the mass is that of the chosen tubes: a wider tube with a thinner wall than the
    # paper's carries the loads with less material
    assert t < PAPER_TUBE[1] and float(d.mass[0]) < float(fixed.mass[0])


def test_designs_failing_earlier_keep_the_scenario_tube(case, nested):
    _, _, _, fixed = case
    _, d = nested
    assert 0 < int(fixed.stage[1]) < 10
    np.testing.assert_allclose(float(d.fitness[1]), float(fixed.fitness[1]), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(d.tubes[1]), [PAPER_TUBE])


def _reference(space, pop, task, lim, tubes=None):
    u = pop[0]
    phys = space.physical(u)
    run = jax.jit(lambda r, t: stages.evaluate_robot(
        r, task, space.mass_model, get_scenario("paper").energy_scale, FitnessSettings(),
        lim, F.design_key(u),
        phys["r_base"], phys["r_plf"], sections=space.sections, tubes=t))
    return run(space.robot(phys), None if tubes is None else space.tubes(phys))


def _assert_equal(ref, d, names=("fitness", "energy", "stress_ratio", "mass")):
    for name in names:
        np.testing.assert_allclose(float(getattr(ref, name)), float(getattr(d, name)[0]),
                                   rtol=1e-9, err_msg=name)


@pytest.mark.slow  # another program of the nested fitness (the reference path): ~100 s
def test_nested_swarm_path_equals_the_reference_path(case, nested):
    """The swarm path's values for the chosen tubes equal evaluate_robot's with the same
    sections, which runs the inverse dynamics of the robot with these tubes sample-major."""
    pop, task, weak, _ = case
    space, d = nested
    ref = _reference(space, pop, task, weak)
    assert int(ref.stage) == int(d.stage[0])
    _assert_equal(ref, d, ("fitness", "energy", "stress_ratio", "mass", "actuator_force"))
    np.testing.assert_allclose(np.asarray(ref.tubes), np.asarray(d.tubes[0]), rtol=1e-9)


@pytest.fixture(scope="module")
def joint(case):
    pop, task, weak, _ = case
    design = CS.SectionDesign(CS.per_joint_classes(6), mode="joint")
    space = _weak(paper.design_space(NAME, sections=design))
    (d0, d1), (t0, t1) = design.space.diameter, design.space.wall
    D, t = PAPER_TUBE
    unit = jnp.asarray([(D - d0) / (d1 - d0), (t - t0) / (min(t1, D / 4) - t0)])
    # the example at the paper's tube and at other tubes
    tubes = jnp.stack([jnp.tile(unit, 6), jnp.asarray([0.4, 0.05] * 6)])
    popj = jnp.concatenate([jnp.concatenate([pop[:1], pop[:1]]), tubes], 1)
    return space, popj, F.make_fitness(space)(popj, task, weak)[1]


def test_joint_mode_at_the_paper_tube_is_the_fixed_fitness(case, joint):
    """Joint cross-section design: two variables per class appended to u; at the paper's
    tube the fitness is the fixed one (another code path: the tube inertia and the stress
    section come from the variables)."""
    pop, _, _, fixed = case
    space, popj, d = joint
    assert space.n_dims == paper.design_space(NAME).n_dims + 12
    assert space.variables[-2:] == ("D_link6", "wall_link6")
    assert int(d.stage[0]) == int(fixed.stage[0]) == 10
    for name in ("fitness", "energy", "stress_ratio", "mass"):
        np.testing.assert_allclose(float(getattr(d, name)[0]), float(getattr(fixed, name)[0]),
                                   rtol=1e-9, err_msg=name)
    np.testing.assert_allclose(np.asarray(d.tubes[0]), np.tile(PAPER_TUBE, (6, 1)), rtol=1e-12)
    D, t = np.asarray(d.tubes[1]).T
    np.testing.assert_allclose(D, 10e-3 + 0.4 * 70e-3, rtol=1e-12)
    assert np.all(t <= D / 4)
    # 38 x 0.875 mm: 102 mm^2 of section against the paper tube's 131 mm^2: lighter
    assert float(d.mass[1]) < float(d.mass[0])


@pytest.mark.slow  # another program (the reference path with joint tubes): ~60 s
def test_joint_swarm_path_equals_the_reference_path(case, joint):
    _, task, weak, _ = case
    space, popj, d = joint
    d2 = jax.tree.map(lambda v: v[1:], d)
    _assert_equal(_reference(space, popj[1:], task, weak, tubes=True), d2)


def test_section_design_validation():
    with pytest.raises(ValueError, match="mode"):
        paper.design_space(NAME, sections=CS.SectionDesign(CS.single_class(6), mode="outer"))
    with pytest.raises(ValueError, match="one class per joint"):
        paper.design_space(NAME, sections=CS.SectionDesign(CS.single_class(5)))
