"""Robustness: one test per validation message, property-based finiteness of the IK (with
honest success flags); the fitness's finiteness property is in test_fitness.py."""
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import random_chain
from hypothesis import given, settings
from hypothesis import strategies as st

import pkmjax as pk
from pkmjax import paper
from pkmjax.io.study import check_study
from pkmjax.model import leg_chains as LC
from pkmjax.model import robot as R
from pkmjax.task.trajectory import cube_corners, multipoint_trajectory

# ----------------------------------------------------------------------------- messages

def test_unknown_joint_type():
    with pytest.raises(ValueError, match=r"unknown joint type\(s\) \['S'\].*'R' \(revolute\)"):
        R.LegChain("bad", ("R", "S", "R"), (0,) * 3, (0,) * 3, (0,) * 3, (0,) * 3)


def test_dh_table_of_wrong_shape():
    with pytest.raises(ValueError, match=r"DH column 'a' has 2 entries but the chain has 3 joints"):
        R.LegChain("bad", ("R", "R", "R"), (0,) * 3, (0,) * 2, (0,) * 3, (0,) * 3)


def _ups_parts():
    base = pk.model.couplings.base_circular(1.0)
    plf = pk.model.couplings.platform_circular(0.5)
    return LC.LEG_CHAINS["UPS"](), base, plf


def test_actuated_index_out_of_range():
    leg, base, plf = _ups_parts()
    with pytest.raises(ValueError, match=r"actuated joint index 6 of leg 0 is out of range 0..5"):
        R.make_robot(leg, base, plf, actuated=6)
    with pytest.raises(ValueError, match=r"actuated needs one joint index per leg \(6\), got 2"):
        R.make_robot(leg, base, plf, actuated=(2, 2))


def test_non_finite_or_inverted_joint_limits():
    leg, base, plf = _ups_parts()
    q_min = np.full((6, 6), -np.pi)
    q_min[3, 2] = np.nan
    with pytest.raises(ValueError, match=r"q_min must be finite, got nan at leg 3, joint 2"):
        R.make_robot(leg, base, plf, actuated=2, q_min=q_min)
    with pytest.raises(ValueError, match=r"inverted or empty at leg 0, joint 0: q_min 1.0 >= q_max -1.0"):
        R.make_robot(leg, base, plf, actuated=2, q_min=1.0, q_max=-1.0)
    with pytest.raises(ValueError, match=r"q_max must be a scalar or broadcast to \(m, n\) = \(6, 6\)"):
        R.make_robot(leg, base, plf, actuated=2, q_max=np.ones(4))
    with pytest.raises(ValueError, match="qd_max must be positive"):
        R.make_robot(leg, base, plf, actuated=2, qd_max=0.0)


def test_empty_or_single_point_trajectories():
    one = cube_corners(0.0)[:1]
    with pytest.raises(ValueError, match="at least two corners, got 1"):
        multipoint_trajectory(one, 1.0, 1.0, 1.0, 0.01)
    with pytest.raises(ValueError, match="at least two corners, got 0"):
        pk.task.tasks.make_task(corners=np.zeros((0, 6)))
    robot = paper.robot_from_vector("III", paper.EXAMPLE_DESIGNS["III"])
    x = jnp.zeros((1, 6))
    with pytest.raises(ValueError, match="at least two samples, got 1"):
        pk.kinematics.ik_trajectory.trajectory_ik(robot, x, x, x, jnp.zeros((6, 6)), 0.01)


def test_tilt_angle_out_of_range(tmp_path):
    with pytest.raises(ValueError, match=r"max_angle_deg must be in \[0, 90\] degrees, got 95"):
        cube_corners(95.0)
    from experiments import tilt_sweep as ts
    a = ts.parse_args(["--angles", "0", "-5", "--out", str(tmp_path)])
    with pytest.raises(ValueError, match=r"tilt angle -5.0 is out of range.*\[0, 90\]"):
        ts.validate(a)


def test_swarm_below_optimiser_minimum():
    with pytest.raises(ValueError, match=r"population_size=3 is too small for 'cmaes'.*>= 4"):
        pk.optim.config.OptimiserConfig("cmaes", population_size=3)
    with pytest.raises(ValueError, match=r"population_size=1 is too small for 'pso'.*>= 2"):
        pk.optim.config.OptimiserConfig("pso", population_size=1)


def test_unknown_robot_name_suggests():
    with pytest.raises(ValueError, match=r"'6-RRRSS'.*Did you mean '6-RRRS'"):
        paper.robot_spec("6-RRRSS")
    from pkmjax.task.scenario import get_scenario
    with pytest.raises(ValueError, match=r"Did you mean 'paper-text'"):
        get_scenario("paper_txt")


def test_output_directory_of_a_different_study(tmp_path):
    from experiments import tilt_sweep as ts
    a = ts.parse_args(["--quick", "--out", str(tmp_path)])
    ts.validate(a)
    check_study(tmp_path, ts.study_settings(a))
    check_study(tmp_path, ts.study_settings(a))  # same study: fine (resume)
    b = ts.parse_args(["--quick", "--particles", "8", "--out", str(tmp_path)])
    ts.validate(b)
    with pytest.raises(ValueError, match=r"holds results of a different study \(differs in "
                                         rf"particles: {ts.QUICK['particles']} there vs 8 now\)"):
        check_study(tmp_path, ts.study_settings(b))


def test_shard_option_and_refine_steps(tmp_path):
    from experiments import tilt_sweep as ts
    for bad in ("3/2", "1", "a/b", "0/0"):
        a = ts.parse_args(["--shard", bad, "--out", str(tmp_path)])
        with pytest.raises(ValueError, match="--shard"):
            ts.validate(a)
    a = ts.parse_args(["--refine", "-1", "--out", str(tmp_path)])
    with pytest.raises(ValueError, match="--refine must be >= 0"):
        ts.validate(a)


# ----------------------------------------------------------------------------- properties

# (the finiteness property of the fitness for any vector lives in test_fitness.py, next to
# the fitness program it shares)


_ik_jit = pk.jit(lambda robot, x, q0: pk.kinematics.ik.pose_ik(robot, x, q0, settings=pk.kinematics.ik.IKSettings(max_iter=25)))


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), types=st.sampled_from(["RRRRRR", "PRRRRR"]),
       scale=st.sampled_from([1e-6, 1.0, 1e3]))
def test_ik_outputs_finite_and_flags_honest(seed, types, scale):
    """Random leg chains (lengths scaled down to nearly zero or up), random poses: q and phi
    are finite, and the success flag agrees with an independent evaluation of the constraints
    at the returned q."""
    rng = np.random.default_rng(seed)
    chain = random_chain(rng, types)
    chain = chain.replace(a=tuple(scale * v for v in chain.a), d=tuple(scale * v for v in chain.d))
    base = pk.model.couplings.base_circular(scale * rng.uniform(0.1, 2.0))
    plf = pk.model.couplings.platform_circular(scale * rng.uniform(0.05, 1.0))
    robot = R.make_robot(chain, base, plf, actuated=0)
    x = jnp.asarray(np.concatenate([scale * rng.normal(0, 1, 3), rng.uniform(-1, 1, 3)]))
    q0 = jnp.asarray(rng.uniform(-np.pi, np.pi, (6, 6)))
    r = _ik_jit(robot, x, q0)
    assert bool(jnp.all(jnp.isfinite(r.q))) and bool(jnp.all(jnp.isfinite(r.phi)))
    err = np.max(np.abs(np.nan_to_num(np.asarray(pk.kinematics.closure.constraints(robot, r.q, x)), nan=1.0)), -1)
    tol = pk.kinematics.ik.IKSettings().tol_trans  # == tol_rot
    success = np.asarray(r.success)
    assert np.all(err[success] <= tol * 1.001 + 1e-15)
    assert np.all(err[~success] > tol * 0.999)


def test_figures_without_any_valid_run(tmp_path):
    """Fig. 9/10 of a study in which no run is valid yet: drawn, not a crash of the sweep."""
    from pkmjax.viz import tilt_figures as figures
    rows = [dict(robot="III", label="6-RRRS", nominal_tilt_deg=0.0, energy_J=0.0, valid=False)]
    path = figures._vs_tilt(rows, "energy_J", "E [J]", tmp_path / "fig9.png")
    assert path.exists()


def test_importing_figures_keeps_the_matplotlib_backend():
    """A notebook that imports the figure modules keeps its own (inline) backend."""
    import subprocess
    import sys
    code = ("import matplotlib; matplotlib.use('svg'); import pkmjax.viz.tilt_figures, "
            "pkmjax.viz.pareto_figures, pkmjax.viz.collision_figures, pkmjax.viz.synthesis, "
            "pkmjax.viz.mujoco_model; "
            "b = matplotlib.get_backend(); assert b == 'svg', b")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=str(__import__("pathlib").Path(__file__).resolve().parents[1]))
    assert r.returncode == 0, r.stderr[-2000:]


def test_inverse_jacobian_of_a_batch_of_samples():
    robot = paper.robot_from_vector("III", paper.EXAMPLE_DESIGNS["III"])
    rng = np.random.default_rng(0)
    q = jnp.asarray(rng.uniform(-1, 1, (3, 6, 6)))
    x = jnp.asarray(rng.uniform(-0.1, 0.1, (3, 6)))
    batch = pk.kinematics.closure.inverse_jacobian(robot, q, x)
    assert batch.shape == (3, 6, 6)
    for t in range(3):
        Jt = pk.kinematics.closure.full_inverse_jacobian(robot, q[t], x[t])
        np.testing.assert_allclose(np.asarray(batch[t]), np.asarray(Jt[np.arange(6), 0, :]), rtol=1e-12, atol=1e-14)
