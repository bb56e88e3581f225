"""The problem API: every objective's physical value against an independent computation,
limits on physical values as masked stages, evosax driving Problem.eval directly.

One fixed valid design (paper robot III, the example design) at Ts = 0.04 s."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import energy_rate

import pkmjax as pk
from pkmjax import paper
from pkmjax.dynamics import unified as D
from pkmjax.model import mass
from pkmjax.synthesis.objectives import OBJECTIVES, limit_band
from pkmjax.synthesis.problem import Problem

TS = 0.04
U = np.asarray(paper.EXAMPLE_DESIGNS["III"])
OBJ = ("energy", "mass", "actuator_force", "actuator_power", "active_velocity", "condition",
       "stress_ratio", "chain_length", "joint_range", "collision_distance")


@pytest.fixture(scope="module")
def case():
    task = pk.task.tasks.make_task(0.0, ts=TS)
    problem = Problem(paper.design_space("III"), task)
    report = problem.evaluate(U, with_trajectory=True)
    assert report.valid, report.stage_name
    robot = paper.robot_from_vector("III", U)
    q = jnp.asarray(report.q)
    qd = pk.kinematics.closure.joint_velocities(robot, q, task.x, task.xd)
    qdd = pk.kinematics.closure.joint_accelerations(robot, q, task.x, task.xd, task.xdd)
    dyn = pk.jit(D.inverse_dynamics)(robot, q, qd, qdd, task.x, task.xd, task.xdd)
    return problem, report, robot, task, q, qd, qdd, dyn


def _periodic_range(a):
    """Range on the circle: 2 pi minus the largest gap between the sorted angles (numpy)."""
    w = np.sort(np.mod(a, 2 * np.pi))
    gaps = np.diff(np.concatenate([w, [w[0] + 2 * np.pi]]))
    return 2 * np.pi - gaps.max()


def test_objectives_equal_independent_computations(case):
    problem, report, robot, task, q, qd, qdd, dyn = case
    v = report.objectives
    assert set(v) == set(OBJ)
    mm = mass.PUBLISHED
    # mass: tubes rho A0 L along every MDH offset, the platform disk and the payload
    R_o, R_i = mm.tube_diameter / 2, mm.tube_diameter / 2 - mm.tube_wall
    A0 = np.pi * (R_o**2 - R_i**2)
    a, al, d = (np.asarray(x)[:, 1:] for x in (robot.dh_a, robot.dh_alpha, robot.dh_d))
    L = np.sqrt(a**2 + d**2)  # |[a, -sin(al) d, cos(al) d]|
    r_plf = float(paper.physical_parameters(paper.robot_spec("III"), U)["r_plf"])
    disk = mm.density * np.pi * (mm.plf_radius_factor * r_plf) ** 2 * mm.plf_thickness
    assert v["mass"] == pytest.approx(mm.density * A0 * L.sum() + disk + mm.payload_mass,
                                      rel=1e-12)
    assert v["chain_length"] == pytest.approx(L.sum(axis=1).max(), rel=1e-12)
    # joint range: revolute joints, periodic range along the trajectory
    qn = np.asarray(q)
    rng = max(_periodic_range(qn[:, i, j]) for i in range(6) for j in range(6))
    assert v["joint_range"] == pytest.approx(rng, rel=1e-9)
    # active velocity: central differences of the joint trajectory (O(dt^2))
    qa = qn[:, np.arange(6), list(robot.actuated)]
    assert v["active_velocity"] == pytest.approx(np.abs(np.gradient(qa, TS, axis=0)).max(),
                                                 rel=2e-2)
    # energy: the drives' power from the rate of the mechanical energy (oracle), trapezoid
    power = np.asarray(energy_rate(robot, q, qd, qdd, task.x, task.xd, task.xdd))
    assert v["energy"] == pytest.approx(np.trapezoid(np.maximum(power, 0), dx=TS), rel=1e-6)
    # actuator forces of the reference inverse dynamics (tested against Pinocchio and the
    # energy balance in test_dynamics); power per drive
    tau = np.asarray(dyn.tau_a)
    np.testing.assert_allclose(np.sum(tau * qa_dot(robot, qd), -1), power, rtol=0,
                               atol=1e-6 * np.abs(power).max())
    assert v["actuator_force"] == pytest.approx(np.abs(tau).max(), rel=1e-9)
    assert v["actuator_power"] == pytest.approx(np.abs(tau * qa_dot(robot, qd)).max(), rel=1e-9)
    # condition number of J^-1 (numpy SVD)
    Jinv = np.asarray(pk.kinematics.closure.inverse_jacobian(robot, q, task.x))
    assert v["condition"] == pytest.approx(np.linalg.cond(Jinv).max(), rel=1e-9)
    # without a collision model (the paper robots' default) nothing is measured: 0
    # (tests/test_collision.py checks it against a brute force where there is one)
    assert v["collision_distance"] == 0.0
    # stress: |f| / A0 + |m| / W at the proximal end of every tube, over the yield strength
    W = np.pi / 4 * (R_o**4 - R_i**4) / R_o
    f = np.linalg.norm(np.asarray(dyn.joint_force), axis=-1)
    m = np.linalg.norm(np.asarray(dyn.joint_moment), axis=-1)
    tube = np.concatenate([L, np.zeros((6, 1))], axis=1) > 0
    assert v["stress_ratio"] == pytest.approx(
        (f / A0 + m / W)[:, tube].max() / mm.yield_strength, rel=1e-9)
    # the normalised value of the selected objective (energy, scale 100 J, eq. 23)
    assert report.normalised == {"energy": pytest.approx(2 / np.pi * np.arctan(v["energy"] / 100))}
    assert report.fitness == pytest.approx(1e3 * report.normalised["energy"], rel=1e-12)


def qa_dot(robot, qd):
    return np.asarray(qd)[:, np.arange(6), list(robot.actuated)]


def test_limits_on_physical_values_are_stages(case):
    problem, report, *_ = case
    task = problem.task
    m = report.objectives["mass"]
    tight = Problem(paper.design_space("III"), task, limits={"mass": 0.5 * m})
    r = tight.evaluate(U)
    i = list(OBJECTIVES).index("mass")
    lo, hi = limit_band(i)
    assert r.stage == 11 + i and r.stage_name == "limit_mass"
    assert 1e3 <= lo <= r.fitness < hi <= 1e4
    # its degree of violation maps into the band: lo + (hi - lo) f_norm(m / limit - 1)
    assert r.fitness == pytest.approx(lo + (hi - lo) * 2 / np.pi * np.arctan(1.0), rel=1e-12)
    loose = Problem(paper.design_space("III"), task, limits={"mass": 2 * m})
    assert loose.evaluate(U).fitness == report.fitness  # satisfied: the objective decides
    # two violated limits: the one earlier in the catalogue decides (the higher band)
    two = Problem(paper.design_space("III"), task, limits={"joint_range": 1e-3, "mass": 0.5 * m})
    assert two.evaluate(U).stage_name == "limit_mass"
    # limits, weights and objectives are traced: one program serves them all
    mixed = Problem(paper.design_space("III"), task, objectives={"energy": 1.0, "mass": 3.0})
    f_mixed = mixed.evaluate(U).fitness
    e, ms = report.objectives["energy"], m
    assert f_mixed == pytest.approx(1e3 * (2 / np.pi * np.arctan(e / 100)
                                           + 3 * 2 / np.pi * np.arctan(ms / 10)) / 4, rel=1e-12)
    K = len(OBJECTIVES)
    with pytest.raises(ValueError, match=rf"objective_limits must have shape \({K},\)"):
        tight.fitness(jnp.asarray(U)[None], task,
                      problem.limits._replace(objective_limits=jnp.ones(2)))


def test_evosax_algorithms_drive_problem_eval(case):
    from evosax.algorithms import CMA_ES, PSO
    problem = case[0]
    calls = []
    orig = problem.fitness

    def counting(pop, *a):
        calls.append(pop.shape)  # trace time only
        return orig(pop, *a)

    problem.fitness = counting
    try:
        for algo_cls in (PSO, CMA_ES):
            key = jax.random.PRNGKey(0)
            algo = algo_cls(8, jnp.zeros(problem.num_dims))
            params = algo.default_params
            pop0 = jax.random.uniform(key, (8, problem.num_dims))
            pstate = problem.init(key)
            f0, pstate, _ = problem.eval(key, pop0, pstate)
            if algo_cls is PSO:
                state = algo.init(key, pop0, f0, params)
            else:
                state = algo.init(key, jnp.full(problem.num_dims, 0.5), params)
            for g in range(3):
                key, k1, k2, k3 = jax.random.split(key, 4)
                pop, state = algo.ask(k1, state, params)
                f, pstate, diag = problem.eval(k2, pop, pstate)
                state, _ = algo.tell(k3, pop, f, state, params)
                assert f.shape == (8,) and bool(jnp.all(jnp.isfinite(f)))
                assert diag.stage.shape == (8,)
            assert int(pstate.counter) == 4
    finally:
        problem.fitness = orig
    assert len(calls) == 1  # one trace: every generation is the same compiled call
