"""Design gradients through the IK (implicit differentiation) against central finite
differences, and gradient refinement of a PSO optimum under the full hierarchical fitness.

The default suite checks robot III (directional derivatives along random directions, and the
refinement); the column-by-column check of all four robots is ``slow`` (``make test-slow``,
a few minutes of compilation per robot on a 2-core machine).  The implicit-differentiation
core at one pose is tested in test_sensitivity.py."""
import jax.numpy as jnp
import numpy as np
import pytest

from pkmjax import paper
from pkmjax.synthesis.refine import make_refiner
from pkmjax.synthesis.settings import default_limits
from pkmjax.task.tasks import make_task

_REFINERS = {}


def refiner(name):
    if name not in _REFINERS:
        _REFINERS[name] = make_refiner(paper.design_space(name))
    return _REFINERS[name]


@pytest.fixture(scope="module")
def task():
    return make_task(0.0, ts=0.04)


@pytest.fixture(scope="module")
def lim():
    return default_limits()


def _vec(m):
    return np.array([m.energy[0], m.range_excess[0], m.velocity_excess[0], m.log_cond_excess[0],
                     m.stress_excess[0]])


NAMES = ["III", "I", "II", "IV"]


def _valid_start(name, task, lim):
    ref = refiner(name)
    u = jnp.asarray(paper.EXAMPLE_DESIGNS[name])[None]
    diag, q = ref.evaluate(u, task, lim)
    assert int(diag.stage[0]) == 0, f"design of robot {name} is not valid (stage {diag.stage})"
    return ref, u, diag, q


def test_directional_derivatives_match_central_differences(lim):
    """Robot III: J v against central differences along 3 random directions v (J wrong in any
    column shows up in a random direction with probability 1).

    On a tilted task: at tilt 0 the legs of a pair mirror each other on the x and z edges, so
    the largest active-joint velocity can be attained by two legs at once -- a kink of the max
    where J is one one-sided derivative and the central difference their mean (seen for the
    session-6 example design: 0.85 vs 1.01).  A tilt breaks that symmetry."""
    task = make_task(15.0, ts=0.04)
    ref, u, diag, q = _valid_start("III", task, lim)
    m, J = ref.metrics_jacobian(u, q, task, lim)
    np.testing.assert_allclose(float(m.energy[0]), float(diag.energy[0]), rtol=1e-8)
    J = np.asarray(J[0])
    rng = np.random.default_rng(7)
    h = 1e-6
    for _ in range(3):
        v = rng.normal(size=u.shape[1])
        v /= np.linalg.norm(v)
        e = jnp.asarray(h * v)[None]
        fd = (_vec(ref.metrics_jacobian(u + e, q, task, lim)[0])
              - _vec(ref.metrics_jacobian(u - e, q, task, lim)[0])) / (2 * h)
        jv = J @ v
        for k, label in enumerate(("energy", "range", "velocity", "log cond", "stress")):
            err = abs(jv[k] - fd[k]) / max(abs(fd[k]), 1e-3 * np.linalg.norm(J[k]))
            assert err <= 1e-5, f"{label}: relative directional-derivative error {err:.2e}"


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_gradients_match_central_differences(name, task, lim):
    ref, u, diag, q = _valid_start(name, task, lim)
    m, J = ref.metrics_jacobian(u, q, task, lim)
    # the differentiable path computes the same quantities as the fitness (different code for
    # the condition number: Rayleigh quotients vs SVD)
    np.testing.assert_allclose(float(m.energy[0]), float(diag.energy[0]), rtol=1e-8)
    np.testing.assert_allclose(float(m.max_cond[0]), float(diag.max_cond[0]), rtol=1e-7)
    np.testing.assert_allclose(float(m.stress_ratio[0]), float(diag.stress_ratio[0]), rtol=1e-8)
    assert float(m.residual[0]) < 1e-12
    J = np.asarray(J[0])
    n = u.shape[1]
    h = 1e-6
    fd = np.zeros((5, n))
    for i in range(n):
        e = jnp.zeros_like(u).at[0, i].set(h)
        fp = _vec(ref.metrics_jacobian(u + e, q, task, lim)[0])
        fm = _vec(ref.metrics_jacobian(u - e, q, task, lim)[0])
        fd[:, i] = (fp - fm) / (2 * h)
    for k, label in enumerate(("energy", "range", "velocity", "log cond", "stress")):
        err = np.linalg.norm(J[k] - fd[k]) / np.linalg.norm(fd[k])
        assert err <= 1e-5, f"{label}: relative gradient error {err:.2e}"


def test_refinement_lowers_energy_of_pso_optimum_and_stays_valid(task, lim):
    """EXAMPLE_DESIGNS['III'] is a PSO optimum (pkmjax PSO, 48 x 20, this task)."""
    ref = refiner("III")
    u0 = jnp.asarray(paper.EXAMPLE_DESIGNS["III"])[None]
    r = ref(u0, task, steps=6)
    assert bool(r.valid_start[0]) and bool(r.valid[0])
    assert r.accepted[0] >= 1
    assert r.energy[0] < r.energy_start[0] * (1 - 1e-4), (r.energy_start, r.energy)
    # energy never increases along accepted steps
    assert np.all(np.diff(r.history_energy[:, 0]) <= 0)
    # an independent re-evaluation of the refined design with the full fitness agrees
    diag, _ = ref.evaluate(jnp.asarray(r.u), task, lim)
    assert int(diag.stage[0]) == 0
    np.testing.assert_allclose(float(diag.energy[0]), r.energy[0], rtol=1e-12)
    assert np.all((r.u >= 0) & (r.u <= 1))
    # the Jacobian is reused after rejected steps: the same iterates as recomputing it
    # every step, with at most one Jacobian per accepted step (+1 at the start); this
    # design's first steps are rejected, so the reuse runs (fewer than 6 Jacobians)
    full = ref(u0, task, steps=6, reuse_jacobian=False)
    assert full.jacobians == 6 and r.jacobians <= 1 + int(r.accepted[0]) and r.jacobians < 6
    np.testing.assert_array_equal(r.u, full.u)
    np.testing.assert_array_equal(r.history_energy, full.history_energy)


def test_invalid_designs_are_returned_unchanged(task):
    ref = refiner("III")
    u0 = np.zeros((1, 12))  # p_scale at its lower bound: legs far too short (stage 1)
    r = ref(u0, task, steps=1)
    assert not r.valid_start[0] and r.accepted[0] == 0
    np.testing.assert_array_equal(r.u[0], u0[0])
    with pytest.raises(ValueError, match=r"designs must have shape \(B, 12\)"):
        ref(np.zeros((1, 5)), task, 1)
    with pytest.raises(ValueError, match="non-finite"):
        ref(np.full((1, 12), np.nan), task, 1)


def test_refine_study_refines_valid_runs_and_resumes(task, lim, tmp_path, capsys):
    """experiments.refine_study on a study directory of two runs (robot III, tilt 0, Ts 0.04,
    6 steps: the programs and the case of the test above): the valid run's refined energy is what the refiner gives, the
    invalid run is copied unrefined, and a second call has nothing left to do."""
    import json

    from experiments import refine_study
    from pkmjax.io import study as study_io
    from pkmjax.paper.sweep import FIELDS
    src = tmp_path / "study"
    (src / "runs").mkdir(parents=True)
    (src / "study.json").write_text(json.dumps(dict(
        robots=["III"], angles=[0.0], repetitions=2, optimiser="pso", particles=4,
        generations=1, ts=0.04, scenario="paper", seed=0)))
    diag, _ = refiner("III").evaluate(jnp.asarray(paper.EXAMPLE_DESIGNS["III"])[None], task, lim)
    rows = [dict(robot="III", nominal_tilt_deg="0.0", repetition=str(k), valid=str(k == 0),
                 energy_J=str(float(diag.energy[0]) if k == 0 else 1e30)) for k in range(2)]
    study_io.write_results(src / "results.csv", rows, FIELDS)
    for k, u in enumerate((paper.EXAMPLE_DESIGNS["III"], np.zeros(12))):
        (src / "runs" / f"III_0_{k}.json").write_text(json.dumps(dict(u=list(map(float, u)))))
    out = tmp_path / "refined"
    assert refine_study.main([str(src), "--out", str(out), "--steps", "6"]) == 0
    got = {r["repetition"]: r for r in study_io.read_results(out / "results.csv")}
    expect = refiner("III")(np.asarray(paper.EXAMPLE_DESIGNS["III"])[None], task, 6)
    assert float(got["0"]["energy_refined_J"]) == pytest.approx(float(expect.energy[0]),
                                                                rel=1e-12)
    assert float(got["0"]["energy_refined_J"]) < float(got["0"]["energy_J"])
    assert got["0"]["valid_refined"] == "True"
    assert got["1"]["valid_refined"] == "False" and got["1"]["energy_refined_J"] == "1e+30"
    assert (out / refine_study.FIGURE).stat().st_size > 0
    run0 = json.loads((out / "runs" / "III_0_0.json").read_text())
    assert len(run0["u_refined"]) == 12 and len(run0["refine_history_energy"]) == 7
    capsys.readouterr()
    assert refine_study.main([str(src), "--out", str(out), "--steps", "6"]) == 0
    assert "0 of 2 runs to refine (2 already done)" in capsys.readouterr().out
    with pytest.raises(ValueError, match="different study"):
        refine_study.main([str(src), "--out", str(out), "--steps", "3"])
