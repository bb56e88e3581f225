"""Screening and ranking structures: the 5-UPU is screened out (no 3T2R mobility, Huang &
Li 2002) and the 5-RPUR kept; the command line resumes after SIGKILL with no row lost or
duplicated."""
import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from pkmjax.io import synthesis_file as SF
from pkmjax.io.structure_study import screened_out
from pkmjax.optim.config import OptimiserConfig
from pkmjax.structures.family import structure_family
from pkmjax.structures.sweep import family_problem, synthesise_structures

ROOT = Path(__file__).resolve().parents[2]
RPUR = "3T2R_5_R-Po-Ro-Ro-Rpa_G9_P8_A2"
# 5-UPU legs (a universal joint, the actuated slide, a universal joint) with the RPUR's
# couplings: three arrangements of the slide and the second universal joint
UPU = ("3T2R_5_R-Ro-Pp-Rpa-Ro_G9_P8_A3", "3T2R_5_R-Ro-Pp-Rxad-Ro_G9_P8_A3",
       "3T2R_5_R-Ro-Po-Road-Ro_G9_P8_A3")


def test_the_screening_drops_the_5upu_and_keeps_the_5rpur():
    """One batched sweep of the 3T2R five-joint family on the 5-RPUR example's task (a
    8 x 7 swarm each): every 5-UPU's best design moves outside the class (the mobility
    stage), so it is screened out with that reason; the 5-RPUR's best design is valid."""
    path = ROOT / "examples" / "5-RPUR.toml"
    example, _ = SF.build_problem(path, SF.load_config(path))
    sp = example.space
    fam = structure_family("3T2R", 5, p_scale=None, r_base=sp.r_base, r_plf=sp.r_plf,
                           world_pos=sp.world_pos, reference_length=sp.reference_length,
                           prismatic_limits=sp.prismatic_limits)
    problem = family_problem(fam, example.task, limits=dict(condition=200.0))
    out = synthesise_structures(problem, (RPUR,) + UPU,
                                OptimiserConfig(population_size=8, generations=6, seed=0),
                                batch=4)
    by_name = {r.name: r for r in out}
    assert by_name[RPUR].valid and not screened_out("3T2R", by_name[RPUR].stage)
    for nm in UPU:
        r = by_name[nm]
        assert screened_out("3T2R", r.stage) and r.stage_name == "mobility", (nm, r.stage_name)


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_the_command_line_resumes_after_sigkill(tmp_path):
    """The 2T1R class (seven structures) in batches of two: killed (SIGKILL) after its first
    batch is written, then started again, the study holds every structure once in the
    screening, the synthesis and the results table."""
    out = tmp_path / "study"
    cmd = [sys.executable, "-m", "experiments.structures", "--class", "2T1R", "--task",
           str(ROOT / "examples" / "structures" / "2T1R_planar.toml"), "--out", str(out),
           "--screen", "1", "--budget", "8", "2", "--batch", "2", "--no-figures"]
    env = dict(os.environ)
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    screen = out / "screen.csv"
    t0 = time.time()
    while time.time() - t0 < 600 and proc.poll() is None:
        if screen.exists() and len(_rows(screen)) >= 2:
            break
        time.sleep(0.2)
    assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    first = {r["name"] for r in _rows(screen)}
    assert 2 <= len(first) < 7
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    names = [r["name"] for r in _rows(screen)]
    assert len(names) == len(set(names)) == 7 and first <= set(names)
    kept = {r["name"] for r in _rows(screen) if r["screened"] == "kept"}
    synth = [r["name"] for r in _rows(out / "synthesis.csv")] if kept else []
    assert sorted(synth) == sorted(kept)
    results = _rows(out / "results.csv")
    assert sorted(r["name"] for r in results) == sorted(names)
    assert f"{len(first)} done" in done.stdout


def test_a_row_cut_short_by_a_kill_is_dropped_and_appending_goes_on(tmp_path):
    """The phase files grow by appending; a last line cut short (a kill during the write)
    is dropped when the study starts again, and the next rows follow cleanly."""
    from experiments.structures import _append_rows, _complete_rows
    from pkmjax.io.structure_study import FIELDS
    file = tmp_path / "screen.csv"
    _append_rows(file, [{"name": "a", "screened": "kept", "wall_s": "1.0"}], FIELDS)
    with open(file, "a") as f:
        f.write("b,3T0R,3")  # half a row
    assert [r["name"] for r in _complete_rows(file, FIELDS)] == ["a"]
    _append_rows(file, [{"name": "c", "screened": "out", "wall_s": "2.0"}], FIELDS)
    assert [(r["name"], r["wall_s"]) for r in _rows(file)] == [("a", "1.0"), ("c", "2.0")]


def test_the_screening_rule_names_a_singular_actuation():
    """A best design failing the condition stage with a singular active Jacobian (its
    condition number at float64's rounding level) is screened out as ``actuation_rank``;
    a merely ill-conditioned one is kept for the synthesis."""
    from pkmjax.io.structure_study import screen_reason
    assert screened_out("3T0R", 9, 1.4e15) and screen_reason("condition", 9, 1.4e15) == \
        "actuation_rank"
    assert not screened_out("3T0R", 9, 5e3) and screen_reason("condition", 9, 5e3) == "condition"
    assert screened_out("3T2R", 28, 2e26) and not screened_out("3T2R", 28, 3e3)  # a crossing
    assert screened_out("3T3R", 3) and not screened_out("3T3R", 5)
    assert screened_out("3T2R", 27) and not screened_out("3T2R", 10)
