"""Robots outside the paper, defined through the design-space API, synthesised end to end by
the PSO on the cube task: a 6-UPS hexapod and a 6-RUS robot.  The best design's energy is
checked against the power balance of the energy oracle (independent of the dynamics code),
and the synthesis CLI runs on the example files, resumes, and rejects malformed entries."""
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import energy_rate

import pkmjax as pk
from experiments import synthesise as syn
from pkmjax.io import synthesis_file as sf
from pkmjax.io.study import read_results
from pkmjax.synthesis.design import DesignSpace
from pkmjax.synthesis.problem import Problem

TS = 0.04
REPO = Path(__file__).resolve().parents[2]
TASK = pk.task.tasks.make_task(0.0, ts=TS)
LREF, WORLD = pk.task.tasks.placement(TASK.corners)

SPACES = {
    "6-UPS": DesignSpace.create("UPS", base="G6", platform="P1", p_scale=None,
                                r_base=(0.3, 1.5), r_plf=(0.1, 0.6),
                                base_parameters=((0.1, 0.8),), prismatic_limits=(0.3, 4.0),
                                reference_length=LREF, world_pos=tuple(WORLD), label="6-UPS"),
    # without the collision stages: at this small budget the swarm finds no collision-free
    # 6-RUS (at 100 x 30 it does: studies/synthesis/6-RUS_collision); this file checks the
    # pipeline and the energy, tests/test_collision.py the collision stages
    "6-RUS": DesignSpace.create("RUS", base="G1", platform="P1", reference_length=LREF,
                                world_pos=tuple(WORLD), label="6-RUS", collision=None),
}
BUDGET = dict(population_size=40, generations=12)


@pytest.fixture(scope="module", params=sorted(SPACES))
def synthesis(request):
    problem = Problem(SPACES[request.param], TASK, objectives="energy")
    res = problem.run(pk.optim.config.OptimiserConfig(seed=1, **BUDGET))
    return request.param, problem, res


def test_finds_a_valid_design(synthesis):
    name, problem, res = synthesis
    d = res.best_aux  # the diagnostics of the best design, as the swarm evaluated it
    print(f"{name}: fitness {float(res.best_fitness):.4g} (stage {int(d.stage)}), energy "
          f"{float(d.energy):.4g} J, mass {float(d.mass):.4g} kg")
    assert float(res.best_fitness) < pk.synthesis.types.VALID_BELOW and int(d.stage) == 0, \
        f"{name}: best design fails stage {problem.stage_names[int(d.stage) - 1]}"


_traj_ik = pk.jit(pk.kinematics.ik_trajectory.trajectory_ik, static_argnums=(5,))


def test_best_energy_equals_the_energy_balance(synthesis):
    """The joint trajectory from the best design's first-corner solution (public trajectory
    IK), the drives' power from the rate of the energy oracle, integrated in numpy."""
    name, problem, res = synthesis
    robot = problem.space.to_robot(jnp.asarray(res.best_x))
    tr = _traj_ik(robot, TASK.x, TASK.xd, TASK.xdd, jnp.asarray(res.best_aux.q_start), TASK.dt)
    assert int(tr.first_failure) == TASK.n_samples
    power = np.asarray(energy_rate(robot, tr.q, tr.qd, tr.qdd, TASK.x, TASK.xd, TASK.xdd))
    e = np.trapezoid(np.maximum(power, 0.0), dx=TS)
    assert float(res.best_aux.energy) == pytest.approx(e, rel=1e-6)
    rep = problem.report(res)  # the report a run prints and stores, from the same diagnostics
    assert rep.valid and rep.objectives["energy"] == pytest.approx(e, rel=1e-6)


def test_cli_runs_resumes_and_reports(tmp_path):
    out = tmp_path / "rus"
    # the example file without its collision stages: the program of the synthesis fixture's
    # 6-RUS (40 designs, Ts 0.04), which the persistent cache then serves
    text = (REPO / "examples" / "6-RUS.toml").read_text()
    text = text[:text.index("[collision]")] + "[collision]\nenabled = false\n"
    (tmp_path / "6-RUS.toml").write_text(text)
    cache = jax.config.jax_compilation_cache_dir or ""
    args = [str(tmp_path / "6-RUS.toml"), "--particles", "40", "--generations", "1",
            "--ts", str(TS), "--no-figures", "--cache-dir", cache, "--repetitions", "2"]
    assert syn.main(args + ["--out", str(out)]) == 0
    rows = read_results(out / "results.csv")
    assert [r["repetition"] for r in rows] == ["0", "1"]
    assert all(float(r["energy_J"]) >= 0 and r["stage_name"] for r in rows)
    rec = json.loads((out / "runs" / "rep_0.json").read_text())
    assert set(rec["physical"]) >= {"r_base", "r_plf", "a2", "d4"}
    # started again with the same file and options it resumes: nothing left to run (the
    # settings, tuples among them, compare equal to those study.json holds)
    before = (out / "results.csv").read_text()
    assert syn.main(args + ["--out", str(out)]) == 0
    assert (out / "results.csv").read_text() == before
    with pytest.raises(ValueError, match="different study .differs in optimiser"):
        syn.main(args + ["--out", str(out), "--seed", "5"])
    # the same study with --jobs 2 (two worker processes): the same files and numbers
    out2 = tmp_path / "rus_jobs2"
    assert syn.main(args + ["--out", str(out2), "--jobs", "2"]) == 0

    def comparable(path):
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in read_results(path)]
    assert comparable(out2 / "results.csv") == comparable(out / "results.csv")
    for rep in (0, 1):
        a, b = (json.loads((o / "runs" / f"rep_{rep}.json").read_text()) for o in (out, out2))
        assert a["u"] == b["u"] and a["fitness_last"] == b["fitness_last"]
    with pytest.raises(ValueError, match="--jobs must be >= 1"):
        syn.main(args + ["--out", str(out2), "--jobs", "0"])


@pytest.mark.parametrize("text, match", [
    ("[robot]\nchain = 'RUSS'\n", r"bad\.toml: \[robot\]: leg chain: unknown name 'RUSS'"),
    ("[robot]\nchain = 'RUS'\ncolour = 1\n", r"\[robot\] unknown key\(s\) \['colour'\]"),
    ("[robot]\nlabel = 'x'\n", r"\[robot\] chain is missing"),
    ("[robot]\nchain = 'RUS'\nn_legs = 3\n", r"n_legs=3: a 3T3R robot has 6 legs"),
    ("[robot]\nchain = 'RUS'\nbase = 'G10'\n", r"\[robot\]: base coupling: unknown name 'G10'"),
    ("[robot]\nchain = 'RUU'\nn_legs = 4\n", r"\[robot\]: n_legs=4: a 3T0R robot has 3 legs"),
    ("[robot]\nchain = 'RUS'\nmobility = '3T1R'\n", r"the legs of a 3T1R robot have 4 to 5"),
    ("[robot]\nchain = 'RUU'\n[task]\npath = 'pick_and_place'\n[limits]\n"
     "collision_distance = 0.01\n[collision]\nenabled = false\n",
     r"limit 'collision_distance' needs a collision model: the design space 3-RUU has none"),
    ("[robot]\nchain = 'RUU'\n[collision]\nclearance = -0.01\n",
     r"\[collision\]: clearance must be a finite number >= 0"),
    ("[robot]\nchain = 'RUU'\n[task]\npath = 'pick_and_place'\n[objectives]\nstiffness = 1\n",
     r"\[objectives\]"),
    ("[robot]\nchain = 'RUU'\n[task]\npath = 'pick_and_place'\ntilt_deg = 10\n",
     r"\[task\] tilt_deg do\(es\) not apply to the path 'pick_and_place'"),
    ("[robot]\nchain = 'RUU'\n[task]\npath = 'circle'\n", r"\[task\] path 'circle': one of cube"),
    ("[robot]\nchain = 'RRR'\n[task]\npath = 'planar'\nstart = [0, 0, 0]\n",
     r"\[task\] path 'planar': start must be a finite 2-vector"),
    ("[robot]\nchain = 'RUS'\nfree = ['a9']\n", r"free entry 'a9': the chain"),
    ("[robot]\nchain = 'RUS'\n[objectives]\nenrgy = 1\n", r"objective: unknown name 'enrgy'"),
    ("[robot]\nchain = 'RUS'\n[task]\ntilt_deg = 120\n", r"\[task\] tilt_deg must lie in \[0, 90\]"),
    ("[robot]\nchain = 'RUS'\n[task]\ncorners = [[1, 2, 3]]\n", r"\[task\] corners must be a list"),
    ("[robot]\nchain = 'RUS'\n[optimiser]\nmethod = 'newton'\n", r"\[optimiser\]: unknown optimiser method"),
    ("[robto]\n", r"unknown table\(s\) \['robto'\]"),
    ("[robot\n", r"cannot parse"),
])
def test_cli_errors_name_file_key_and_fix(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(sf.ConfigError, match=match):
        cfg = sf.load_config(path)
        sf.build_problem(path, cfg)
        sf.optimiser_settings(path, cfg)
