"""A multi-objective synthesis of a paper robot (energy vs moving mass) and the Pareto CLI.

Robot III at tilt 0, Ts = 0.04 s, NSGA-II with 100 designs, generation 0 holding the paper's
example design (valid there, :mod:`tests.test_problem`), so the front is valid from the start."""
import json

import jax
import numpy as np
import pytest

from pkmjax import paper
from pkmjax.optim.multiobjective import MOConfig
from pkmjax.synthesis.objectives import f_norm
from pkmjax.synthesis.problem import Problem
from pkmjax.task.tasks import make_task

TS = 0.04
U = np.asarray(paper.EXAMPLE_DESIGNS["III"])
CFG = MOConfig("nsga2", 100, 2, seed=0)


@pytest.fixture(scope="module")
def problem():
    return Problem(paper.design_space("III"), make_task(0.0, ts=TS), objectives=("energy", "mass"))


def test_robot_front_is_valid_non_dominated_and_reproducible(problem):
    a = problem.run_pareto(CFG, initial=U[None])
    b = problem.run_pareto(CFG, initial=U[None])
    arch = jax.tree.map(np.asarray, a.archive)
    front = arch.mask & (arch.v <= 0)
    assert front.sum() >= 1
    diag = jax.tree.map(lambda x: x[front], arch.aux)
    assert np.all(diag.fitness < 1e3) and np.all(diag.stage == 0)
    phys = np.stack([diag.energy, diag.mass], 1)
    # non-dominated in the physical values (numpy, independent of pkmjax.optim.pareto)
    le = np.all(phys[:, None] <= phys[None], -1) & np.any(phys[:, None] < phys[None], -1)
    assert not le.any()
    # the optimised values are f_norm of the physical ones (eq. 23)
    scales = problem.objective_scales()
    np.testing.assert_allclose(arch.f[front], np.asarray(f_norm(phys, scales)), rtol=1e-13)
    # the example design is in generation 0 and valid: nothing in the front is worse in both
    e0 = (float(a.history.objectives[0, 0, 0]), float(a.history.objectives[0, 0, 1]))
    assert float(a.history.violation[0, 0]) == 0.0
    assert np.all((arch.f[front][:, 0] <= e0[0]) | (arch.f[front][:, 1] <= e0[1]))
    for x, y in zip(jax.tree.leaves(a.archive), jax.tree.leaves(b.archive)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_anchored_front_reaches_a_pso_run_of_the_same_budget(problem):
    """The default strategy (a PSO on the energy for 80 % of the budget, then NSGA-II from
    its designs): with 100 x 9 evaluations from the example design, the front's energy end
    is no worse than a PSO run on the energy alone of the same 1000 evaluations and seed,
    the front is valid, and all phases together evaluate 1000 designs."""
    from pkmjax.optim import anchored as A
    from pkmjax.optim import optimise
    from pkmjax.optim.config import OptimiserConfig

    cfg = A.AnchoredConfig(MOConfig("nsga2", 100, 9, seed=0))
    res = problem.run_pareto(cfg, initial=U[None])
    assert res.n_evaluations == 1000 and A.anchor_budget(cfg, 2) == (7, 1)
    arch = jax.tree.map(np.asarray, res.archive)
    front = arch.mask & (arch.v <= 0)
    assert front.sum() >= 1 and np.all(arch.aux.stage[front] == 0)
    e_front = arch.aux.energy[front].min()
    fit = A._scalarised_cached(problem.multi_objective_fitness, 0, 1e3)
    pso = optimise.run(fit, problem.num_dims, OptimiserConfig("pso", 100, 9, seed=0),
                       fitness_args=(problem.task, problem.limits), initial=U[None])
    e_pso = float(pso.best_aux[2].energy)
    print("anchored front's energy end", e_front, "PSO", e_pso)
    assert e_front <= e_pso


def test_pareto_cli_writes_front_history_figures_and_resumes(tmp_path, capsys):
    from experiments import pareto
    out = tmp_path / "p"
    argv = ["--robots", "III", "--tilts", "0", "--particles", "100", "--generations", "2",
            "--strategy", "plain",
            "--ts", str(TS), "--seed-example", "--out", str(out), "--cache-dir",
            jax.config.jax_compilation_cache_dir or ""]
    with pytest.raises(SystemExit):   # the default anchored strategy needs 10 generations
        pareto.main([a for a in argv if a not in ("--strategy", "plain")])
    assert "too few" in capsys.readouterr().err
    assert pareto.main(argv) == 0
    rows = list(__import__("csv").DictReader(open(out / "pareto.csv")))
    assert rows and all(r["robot"] == "III" and r["stage"] == "0" for r in rows)
    assert {"energy", "mass", "u0"} <= set(rows[0])
    hist = list(__import__("csv").DictReader(open(out / "history.csv")))
    assert [int(h["generation"]) for h in hist] == [0, 1, 2]
    assert (out / "front_tilt0.png").stat().st_size > 0
    assert (out / "designs_III_tilt0.png").stat().st_size > 0
    rec = json.loads((out / "runs" / "III_0.json").read_text())
    assert len(rec["q_start"]) == len(rec["front"]) == len(rows)
    capsys.readouterr()
    assert pareto.main(argv) == 0
    assert "III_0: done" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        pareto.main(["--robots", "III", "--objectives", "energy", "--out", str(out)])


def test_pareto_cli_builds_design_space_files():
    """--space FILE: the file's design space, task and limits with the CLI's objectives."""
    from pathlib import Path

    from experiments import pareto
    f = Path(__file__).resolve().parents[2] / "examples" / "6-RUS.toml"
    a = pareto.parse_args(["--space", str(f), "--objectives", "energy", "actuator_force",
                           "--ts", "0.04"])
    assert a.robots is None
    [(key, tilt, prob)] = pareto.problems(a)
    assert key == "6-RUS" and tilt == 0.0 and prob.space.label == "6-RUS"
    assert prob.objective_names == ("energy", "actuator_force")
    assert np.isclose(float(prob.task.dt), 0.04)
    with pytest.raises(SystemExit):
        pareto.parse_args(["--robots", "V"])


def test_best_designs_of_tilt_sweep_studies(tmp_path):
    """--seed-from (pareto and tilt_sweep): the valid best designs of a robot's runs, by tilt,
    leaving a tilt out, the lowest fitness first when limited, in run-file order."""
    from pkmjax.io.study import best_designs
    runs = tmp_path / "runs"
    runs.mkdir()

    def put(name, tilt, valid, fitness, u):
        row = {"valid": valid, "nominal_tilt_deg": tilt, "best_fitness": fitness}
        (runs / f"{name}.json").write_text(json.dumps({"row": row, "u": u}))

    put("III_30_0", 30.0, True, 500.0, [0.1, 0.2])
    put("III_30_1", 30.0, False, 1e4, [0.3, 0.4])
    put("III_30_2", 30.0, True, 400.0, [0.5, 0.6])
    put("III_0_0", 0.0, True, 300.0, [0.9, 0.9])
    put("III_10_0", 10.0, True, 450.0, [0.7, 0.7, 0.7])  # another design space: skipped
    np.testing.assert_array_equal(best_designs(tmp_path, "III", 2, tilt=30.0),
                                  [[0.1, 0.2], [0.5, 0.6]])
    assert best_designs(tmp_path, "II", 2, tilt=30.0).shape == (0, 2)
    # every tilt, files in name order: III_0_0, III_30_0, III_30_2
    np.testing.assert_array_equal(best_designs([tmp_path], "III", 2),
                                  [[0.9, 0.9], [0.1, 0.2], [0.5, 0.6]])
    np.testing.assert_array_equal(best_designs(tmp_path, "III", 2, other_than=0.0),
                                  [[0.1, 0.2], [0.5, 0.6]])
    np.testing.assert_array_equal(best_designs(tmp_path, "III", 2, limit=2),
                                  [[0.9, 0.9], [0.5, 0.6]])
