"""The leg-major trajectory stages (pkmjax.dynamics.legwise, the fitness's hot path) against the
reference composition: trajectory_solution_soa, stage_kinematic_checks, stage_dynamics."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pkmjax as pk
from pkmjax import paper
from pkmjax.dynamics import legwise
from pkmjax.kinematics import ik_trajectory
from pkmjax.math import soa as S
from pkmjax.model import mass
from pkmjax.synthesis import fitness as F
from pkmjax.task.scenario import get_scenario


@pytest.mark.parametrize("name", ["I", "III"])  # prismatic and revolute actuators
def test_legwise_stages_equal_the_reference_composition(name):
    sc = get_scenario("paper")
    st = pk.synthesis.types.FitnessSettings()
    lim = pk.synthesis.settings.default_limits()
    task = pk.task.tasks.make_task(15.0, ts=0.04)
    spec = paper.robot_spec(name)
    u = jnp.asarray(paper.EXAMPLE_DESIGNS[name])
    phys = paper.physical_parameters(spec, u, sc)
    robot = paper.build_robot(spec, phys, sc)
    cs = pk.synthesis.stages.stage_corners(robot, task, lim, st, F.design_key(u), phys["r_base"], phys["r_plf"])
    q_t, its = ik_trajectory.trajectory_scan_soa(robot, task.x, task.xd, task.xdd,
                                                 S.from_last(cs.q[0]), task.dt, st.traj_ik,
                                                 lim.traj_fail_tol)
    # a second trajectory that breaks at sample 7 (non-finite joint value): both paths must
    # flag it there and stay finite (the fitness reads its stage 5 then)
    broken = tuple(c.at[7, 2].set(jnp.nan) if j == 1 else c for j, c in enumerate(q_t))
    section = mass.tube_section(sc.mass_model)

    # two programs, not one: with both paths in one program XLA's CPU runtime may run their
    # two LAPACK SVDs (condition numbers) concurrently, and jaxlib 0.10.2 then hangs
    # (reproduced here 3 of 3 times within 3 calls; BENCHMARKS.md, "Forced CPU devices")
    @pk.backend.compile.jit
    def reference(q_t, its):
        sol = ik_trajectory.trajectory_solution_soa(robot, task.x, task.xd, task.xdd, q_t,
                                                    lim.traj_fail_tol, its)
        return (S.to_last(sol.q), S.to_last(sol.qd), sol.first_failure,
                pk.synthesis.stages.stage_kinematic_checks(robot, task, lim, sol),
                pk.synthesis.stages.stage_dynamics(robot, task, sc.mass_model, sol))

    @pk.backend.compile.jit
    def leg_major(q_t):
        r = legwise.trajectory_stages_legwise(robot, task.x, task.xd, task.xdd, q_t,
                                              lim.traj_fail_tol, section)
        return (r.q, r.qd, r.first_failure,
                pk.synthesis.checks.kinematic_checks(robot, task, lim, r.q, r.qd, r.first_failure),
                pk.synthesis.checks.dynamic_stage(robot, task, sc.mass_model.yield_strength, r.cond, r.sigma,
                                                  r.power, r.drive_power, r.actuator_force,
                                                  r.crossed))

    for q, expect_fail in ((q_t, None), (broken, 7)):
        ref, new = reference(q, its), leg_major(q)
        if expect_fail is None:
            assert int(ref[2]) == task.n_samples, "the example design should track the task"
        else:
            assert int(ref[2]) == expect_fail
        np.testing.assert_array_equal(new[0], ref[0])
        np.testing.assert_array_equal(new[1], ref[1])
        assert int(new[2]) == int(ref[2])
        for a, b in zip(jax.tree.leaves(new[3:]), jax.tree.leaves(ref[3:])):
            assert np.all(np.isfinite(np.asarray(a, float)))
            np.testing.assert_allclose(np.asarray(a, float), np.asarray(b, float), rtol=1e-12,
                                       atol=0)
        ds = new[4]
        if expect_fail is None:
            assert 0 < float(ds.energy) < 1e4 and 1 < float(ds.max_cond) < 1e3
            assert 0 < float(ds.stress_ratio) < 10
        else:  # the NaN reaches the dynamics of every leg (they are coupled) as a huge value
            assert float(ds.energy) == float(ds.stress_ratio) == 1e30
