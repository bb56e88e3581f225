"""experiments.optimiser_study on a hand-made study directory: medians, best, worst, the
ratio, evaluations to the first valid design and the refined columns, computed by hand."""
import csv
import json

import numpy as np
import pytest

from experiments import optimiser_study as osd
from pkmjax.io import study as study_io
from pkmjax.paper.summary import summarise
from pkmjax.paper.sweep import FIELDS


def _study(path, energies, valid, refined=None, particles=10, swarms=None, robot="III",
           tilt=30.0):
    (path / "runs").mkdir(parents=True)
    settings = dict(particles=particles) if swarms is None else dict(particles=particles,
                                                                     swarms=swarms)
    (path / "study.json").write_text(json.dumps(settings))
    rows = []
    for k, (e, ok) in enumerate(zip(energies, valid)):
        row = dict(robot=robot, nominal_tilt_deg=str(tilt), repetition=str(k), valid=str(ok),
                   energy_J=str(e))
        if refined is not None:
            row["energy_refined_J"] = str(refined[k])
        rows.append(row)
        # best-so-far fitness per generation: valid (< 1e3) from generation k + 1 on
        hist = [1e5] * (k + 1) + [500.0] * 3 if ok else [1e5] * 5
        (path / "runs" / f"{robot}_{tilt:g}_{k}.json").write_text(json.dumps(dict(history_best=hist)))
    study_io.write_results(path / "results.csv", rows, FIELDS)


def test_summary_of_a_hand_made_study(tmp_path):
    e = [90.0, 80.0, 120.0, 100.0, 1e30]
    _study(tmp_path / "a", e, [True, True, True, True, False], refined=[85, 79, 110, 99, 1e30])
    _study(tmp_path / "b", [70.0, 75.0], [True, True])
    assert osd.main(["--study", f"a={tmp_path / 'a'}", "--study", f"b={tmp_path / 'b'}",
                     "--out", str(tmp_path / "out")]) == 0
    with open(tmp_path / "out" / "summary.csv") as f:
        rows = {r["optimiser"]: r for r in csv.DictReader(f)}
    a, b = rows["a"], rows["b"]
    assert (a["runs"], a["valid_runs"]) == ("5", "4")
    assert float(a["median_J"]) == pytest.approx(95.0)  # median of 80, 90, 100, 120
    assert (float(a["best_J"]), float(a["worst_J"])) == (80.0, 120.0)
    assert float(a["median_over_best"]) == pytest.approx(95.0 / 80.0)
    # valid from generation k + 1 (0-based index k + 1) for run k: (k + 2) * 10 evaluations
    assert float(a["median_evals_to_first_valid"]) == np.median([20, 30, 40, 50])
    assert float(a["median_refined_J"]) == pytest.approx(92.0)  # median of 79, 85, 99, 110
    assert float(a["best_refined_J"]) == 79.0
    assert b["median_refined_J"] == "" and float(b["median_J"]) == 72.5  # 72.5 / 70 = 1.036
    md = (tmp_path / "out" / "summary.md").read_text()
    assert "| a | III | 30 | 4 / 5 | 95 | 80 | 120 | 1.19 | 35 | 92 | 79 |" in md
    assert "| b | III | 30 | 2 / 2 | 72.5 | 70 | 75 | 1.04 | 25 | - | - |" in md


def test_bad_study_arguments(tmp_path):
    with pytest.raises(ValueError, match="give NAME=DIR"):
        osd.main(["--study", str(tmp_path), "--out", str(tmp_path / "o")])
    with pytest.raises(ValueError, match="results.csv does not exist"):
        osd.main(["--study", f"x={tmp_path}", "--out", str(tmp_path / "o")])


def test_filters_and_evaluations_of_several_swarms(tmp_path):
    """--repetitions N keeps the first N seeds of each cell (to compare studies on the same
    seeds), --robots / --angles other cells out; k swarms evaluate k P designs a generation."""
    _study(tmp_path / "a", [90.0, 80.0, 120.0, 100.0], [True] * 4, swarms=4)
    assert osd.main(["--study", f"a={tmp_path / 'a'}", "--out", str(tmp_path / "out"),
                     "--repetitions", "2"]) == 0
    with open(tmp_path / "out" / "summary.csv") as f:
        (a,) = list(csv.DictReader(f))
    assert (a["runs"], float(a["median_J"]), float(a["best_J"])) == ("2", 85.0, 80.0)
    # runs 0 and 1 valid from generation 1 and 2: 2 and 3 generations of 4 x 10 designs
    assert float(a["median_evals_to_first_valid"]) == np.median([80, 120])
    assert summarise({"a": tmp_path / "a"}, robots=["II"]) == []
    assert summarise({"a": tmp_path / "a"}, angles=[0.0]) == []
    assert len(summarise({"a": tmp_path / "a"}, robots=["III"], angles=[30.0])) == 1


def test_grid_of_robots_and_tilts_from_parts_of_a_study(tmp_path):
    """--grid: the studies are parts of one study (here robot III at 30 deg in one, robot I at
    0 and 45 deg in two more); each cell 'valid/runs: median / best', '-' for a cell without a
    valid run, empty where none ran; refined grid after it; a cell in two parts is an error."""
    _study(tmp_path / "a", [90.0, 80.0, 120.0, 100.0, 1e30], [True, True, True, True, False],
           refined=[85, 79, 110, 99, 1e30])
    _study(tmp_path / "b", [70.0, 75.0], [True, True], robot="I", tilt=0.0)
    _study(tmp_path / "c", [1e30], [False], robot="I", tilt=45.0)
    args = ["--study", f"a={tmp_path / 'a'}", "--study", f"b={tmp_path / 'b'}",
            "--study", f"c={tmp_path / 'c'}", "--out", str(tmp_path / "out"), "--grid"]
    assert osd.main(args) == 0
    grid = (tmp_path / "out" / "grid.md").read_text().split("\n")
    assert grid[0] == "| robot | 0 | 30 | 45 |"
    assert grid[2] == "| I | 2/2: 72.5 / 70.0 |  | 0/1: - |"
    assert grid[3] == "| III |  | 4/5: 95.0 / 80.0 |  |"
    # refined grid: robot III's refined median of 79, 85, 99, 110 and best 79
    assert "| III |  | 4/5: 92.0 / 79.0 |  |" in grid[grid.index("| robot | 0 | 30 | 45 |", 1):]
    _study(tmp_path / "d", [60.0], [True], robot="I", tilt=0.0)
    with pytest.raises(ValueError, match="robot I at tilt 0 appears in two studies"):
        osd.main(args + ["--study", f"d={tmp_path / 'd'}"])
