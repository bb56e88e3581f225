"""The tilt sweep as a study: shards merged equal the unsharded study, and a sweep killed with
SIGKILL at a random moment and restarted finishes with every run exactly once and the same
results as an uninterrupted one (same seed, same machine: identical numbers).

All runs share one small study (robot III, tilt 0, 3 repetitions, 1 generation) with the
swarm and trajectory shapes of the quick study (``--quick``: 100 particles, Ts 0.04) and one
persistent compilation cache, so only the first sweep compiles robot III; the quick study
(``make test-slow``) then compiles the other three robots and must find a valid design for
every robot."""
import csv
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from experiments import tilt_sweep as ts
from pkmjax.paper import sweep as sweep_run

STUDY = ["--robots", "III", "--angles", "0", "--repetitions", "3",
         "--particles", str(ts.QUICK["particles"]), "--generations", "1",
         "--ts", str(ts.QUICK["ts"]), "--no-figures"]
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    """The suite's persistent compilation cache (conftest.py), else a fresh one: notebook 03's
    smoke run has this study's shapes and loads its generation program from there."""
    import jax
    return jax.config.jax_compilation_cache_dir or str(tmp_path_factory.mktemp("jax_cache"))


def _children(pid):
    """The child processes of pid (Linux /proc)."""
    try:
        return [int(c) for t in Path(f"/proc/{pid}/task").iterdir()
                for c in (t / "children").read_text().split()]
    except OSError:
        return []


def _alive(pid):
    """pid exists and is not a zombie."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def _comparable(rows):
    """Rows keyed by run, without the wall-clock columns."""
    out = {}
    for r in rows:
        key = sweep_run.run_key(r["robot"], r["nominal_tilt_deg"], r["repetition"])
        assert key not in out, f"run {key} appears twice"
        out[key] = {k: v for k, v in r.items() if k not in ("wall_s", "cpu_s", "refine_s")}
    return out


@pytest.fixture(scope="module")
def reference(tmp_path_factory, cache_dir):
    out = tmp_path_factory.mktemp("reference")
    assert ts.main(STUDY + ["--out", str(out), "--cache-dir", cache_dir]) == 0
    return out


def test_reference_study_complete(reference):
    rows = _rows(reference / "results.csv")
    assert len(rows) == 3 and len(_comparable(rows)) == 3
    for r in rows:
        assert (reference / "runs" / f"{sweep_run.run_key(r['robot'], r['nominal_tilt_deg'], r['repetition'])}.json").exists()


def test_two_shards_merged_equal_unsharded(reference, tmp_path, cache_dir):
    out = tmp_path / "study"
    for part in ("0/2", "1/2"):
        assert ts.main(STUDY + ["--out", str(out), "--shard", part, "--cache-dir", cache_dir]) == 0
    parts = [_rows(out / f"shard_{i}_of_2" / "results.csv") for i in range(2)]
    assert sorted(len(p) for p in parts) == [1, 2]  # disjoint parts: runs 0, 2 and run 1
    assert ts.main(STUDY + ["--out", str(out), "--merge"]) == 0
    assert _comparable(_rows(out / "results.csv")) == _comparable(_rows(reference / "results.csv"))
    for key in _comparable(_rows(reference / "results.csv")):
        a = json.loads((out / "runs" / f"{key}.json").read_text())
        b = json.loads((reference / "runs" / f"{key}.json").read_text())
        assert a["u"] == b["u"]


def test_merge_refuses_incomplete_or_foreign_parts(tmp_path, cache_dir):
    out = tmp_path / "study"
    with pytest.raises(ValueError, match="no parts shard_I_of_N"):
        ts.main(STUDY + ["--out", str(out), "--merge"])
    assert ts.main(STUDY + ["--out", str(out), "--shard", "0/2", "--cache-dir", cache_dir]) == 0
    with pytest.raises(ValueError, match=r"parts \[1\] of 2 are missing"):
        ts.main(STUDY + ["--out", str(out), "--merge"])
    # a part that claims to be shard 1 of another study (another swarm size)
    (out / "shard_1_of_2").mkdir()
    (out / "shard_1_of_2" / "study.json").write_text(
        json.dumps(dict(json.loads((out / "shard_0_of_2" / "study.json").read_text()),
                        particles=6, shard=[1, 2])))
    with pytest.raises(ValueError, match="holds a different study"):
        ts.main(STUDY + ["--out", str(out), "--merge"])


def test_jobs_two_equal_jobs_one(reference, tmp_path, cache_dir):
    """--jobs 2 (two worker processes): the same files, rows in the study's order, and the
    same numbers as the single-process reference."""
    out = tmp_path / "jobs2"
    assert ts.main(STUDY + ["--out", str(out), "--jobs", "2", "--cache-dir", cache_dir]) == 0
    rows, ref = _rows(out / "results.csv"), _rows(reference / "results.csv")
    assert _comparable(rows) == _comparable(ref)
    assert [r["repetition"] for r in rows] == [r["repetition"] for r in ref]
    for key in _comparable(ref):
        a = json.loads((out / "runs" / f"{key}.json").read_text())
        b = json.loads((reference / "runs" / f"{key}.json").read_text())
        assert a["u"] == b["u"] and a["fitness_last"] == b["fitness_last"]
    with pytest.raises(ValueError, match="--jobs must be >= 1"):
        ts.main(STUDY + ["--out", str(out), "--jobs", "0"])


def test_interleave_by_robot():
    from pkmjax.io.workers import interleave_by_robot
    runs = [("I", 0, 0), ("I", 0, 1), ("II", 0, 0), ("III", 0, 0), ("III", 30, 0)]
    assert interleave_by_robot(runs) == [("I", 0, 0), ("II", 0, 0), ("III", 0, 0),
                                         ("I", 0, 1), ("III", 30, 0)]


def test_jobs_auto_takes_cores_runs_and_memory_into_account(tmp_path):
    from pkmjax.io.workers import WORKER_MEMORY_GB, auto_jobs, parse_jobs
    assert auto_jobs(240, cores=2, memory_gb=20.0) == 2
    assert auto_jobs(1, cores=2, memory_gb=20.0) == 1  # one run: no second worker
    assert auto_jobs(240, cores=1, memory_gb=20.0) == 1
    assert auto_jobs(240, cores=16, memory_gb=20.0) == int(20.0 // WORKER_MEMORY_GB)
    assert auto_jobs(240, cores=8, memory_gb=1.0) == 1  # never fewer than one
    # the host's memory from its meminfo; unreadable: the cores alone decide
    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal:       16777216 kB\nMemAvailable:    8388608 kB\n")
    assert auto_jobs(240, cores=4, meminfo=str(meminfo)) == int(8.0 // WORKER_MEMORY_GB)
    assert auto_jobs(240, cores=4, meminfo=str(tmp_path / "missing")) == 4
    assert parse_jobs("auto") == "auto" and parse_jobs(" AUTO ") == "auto"
    assert parse_jobs("3") == 3
    for bad, msg in (("x", "whole number >= 1 or 'auto'"), ("0", ">= 1"), ("-2", ">= 1")):
        with pytest.raises(ValueError, match=msg):
            parse_jobs(bad)


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_sigkill_at_random_moment_then_resume(reference, tmp_path, cache_dir, jobs):
    """Kill the sweep process (SIGKILL) at a random moment inside the study, restart it with
    the same output directory, and compare with the uninterrupted reference; with --jobs 2
    the workers die with the killed parent."""
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "experiments.tilt_sweep"] + STUDY + [
        "--out", str(out), "--cache-dir", cache_dir, "--jobs", jobs]
    ref_rows = _rows(reference / "results.csv")
    per_run = min(float(r["wall_s"]) for r in ref_rows)  # run 0 includes compilation
    rng = random.Random(int(os.environ.get("PKMJAX_KILL_SEED", time.time_ns() % 2**32)))
    after_rows = rng.randrange(0, len(ref_rows))  # kill during run after_rows + 1 ...
    extra = rng.uniform(0.0, 1.2 * per_run)  # ... at a random time into it
    print(f"kill after {after_rows} finished runs + {extra:.2f} s")
    p = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                         text=True)
    deadline = time.time() + 900
    while time.time() < deadline and p.poll() is None:
        n = len(_rows(out / "results.csv")) if (out / "results.csv").exists() else 0
        if n >= after_rows:
            break
        time.sleep(0.05)
    time.sleep(extra)
    killed = p.poll() is None
    workers = _children(p.pid)
    if killed:
        os.kill(p.pid, signal.SIGKILL)
    p.wait(timeout=60)
    deadline = time.time() + 30
    while time.time() < deadline and any(map(_alive, workers)):
        time.sleep(0.1)
    assert not any(map(_alive, workers)), "a worker outlived the killed study"
    n_before = len(_rows(out / "results.csv")) if (out / "results.csv").exists() else 0
    assert n_before <= len(ref_rows)
    # the interrupted state is intact: a parseable csv, no temporary file left as results
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert f"({n_before} already done)" in r.stdout
    rows = _rows(out / "results.csv")
    assert _comparable(rows) == _comparable(ref_rows)
    assert killed or n_before == len(ref_rows)


def test_merge_from_sub_studies(reference, tmp_path, cache_dir):
    """A study assembled from a sub-study with more repetitions: its runs are those runs."""
    small = [a if a != "3" else "2" for a in STUDY]  # --repetitions 2
    out = tmp_path / "assembled"
    assert ts.main(small + ["--out", str(out), "--cache-dir", cache_dir,
                            "--merge-from", str(reference)]) == 0
    ref = _comparable(_rows(reference / "results.csv"))
    got = _comparable(_rows(out / "results.csv"))
    assert len(got) == 2 and all(got[k] == ref[k] for k in got)
    other = [a if a != str(ts.QUICK["particles"]) else "6" for a in small]  # another study
    with pytest.raises(ValueError, match="differs in particles"):
        ts.main(other + ["--out", str(tmp_path / "x"), "--cache-dir", cache_dir,
                         "--merge-from", str(reference)])



def test_seed_from_starts_every_run_from_the_earlier_best(reference, tmp_path, cache_dir):
    """--seed-from: every run's generation 0 evaluates the seed study's design, so no run ends
    worse than that design (the reference runs' best, which other reference runs did not
    reach); the seeding is part of the study's settings; a directory that is not a study is
    refused before anything runs."""
    recs = [json.loads(p.read_text()) for p in sorted((reference / "runs").glob("*.json"))]
    best = min(recs, key=lambda r: r["row"]["best_fitness"])
    f_best = best["row"]["best_fitness"]
    assert max(r["row"]["best_fitness"] for r in recs) > f_best  # else the test shows nothing
    seeds = tmp_path / "seeds"
    (seeds / "runs").mkdir(parents=True)
    # --seed-from takes valid designs only; this one-generation design stands in for one
    rec = dict(best, row=dict(best["row"], valid=True))
    (seeds / "runs" / "III_0_0.json").write_text(json.dumps(rec))
    out = tmp_path / "seeded"
    assert ts.main(STUDY + ["--out", str(out), "--cache-dir", cache_dir,
                            "--seed-from", str(seeds)]) == 0
    for p in sorted((out / "runs").glob("*.json")):
        r = json.loads(p.read_text())
        assert r["seeded_designs"] == 1
        assert r["row"]["best_fitness"] <= f_best * (1 + 1e-9) + 1e-9
    assert json.loads((out / "study.json").read_text())["seed_from"] == dict(
        studies=[str(seeds)], share=0.5, other_tilts=False)
    with pytest.raises(ValueError, match="not a tilt-sweep study"):
        ts.main(STUDY + ["--out", str(tmp_path / "x"), "--seed-from", str(tmp_path / "none")])
    # leaving out the run's own tilt leaves no design here: the runs start unseeded
    assert sweep_run.seed_designs(dict(seed_from=dict(studies=[str(seeds)], share=0.5, other_tilts=True),
                                       particles=100), "III", 0.0, len(best["u"])) is None


@pytest.mark.slow  # three more generation programs: about 12 minutes of a 2-core suite
def test_quick_study_finds_a_valid_design_for_every_robot(reference, tmp_path, cache_dir):
    """``make run``'s study (``--quick``): every robot at every quick tilt ends valid."""
    out = tmp_path / "quick"
    assert ts.main(["--quick", "--out", str(out), "--cache-dir", cache_dir, "--no-figures"]) == 0
    rows = _rows(out / "results.csv")
    assert {r["robot"] for r in rows} == set(sweep_run.ROBOT_KEYS)
    assert len(rows) == len(sweep_run.ROBOT_KEYS) * len(ts.QUICK["angles"])
    bad = [(r["robot"], r["nominal_tilt_deg"], r["stage"]) for r in rows if r["valid"] != "True"]
    assert not bad, f"runs without a valid design (robot, tilt, stage): {bad}"


def test_swarms_option_reaches_the_optimiser_config():
    """--swarms k: recorded in the study settings (absent for 1, so older studies match) and
    passed to every run's OptimiserConfig; invalid values stop before any compilation."""
    from experiments import tilt_sweep as T
    a = T.parse_args(["--robots", "III", "--angles", "0", "--swarms", "4", "--out", "unused"])
    T.validate(a)
    s = T.study_settings(a)
    assert s["swarms"] == 4 and sweep_run.optimiser_config(s, 7).swarms == 4
    one = T.parse_args(["--robots", "III", "--angles", "0", "--out", "unused"])
    assert "swarms" not in T.study_settings(one)
    with pytest.raises(ValueError, match="swarms must be an int >= 1"):
        T.validate(T.parse_args(["--robots", "III", "--swarms", "0", "--out", "unused"]))


def test_background_compiler_only_for_robots_this_process_runs():
    """With --jobs N the workers run every robot: the main process compiles nothing."""
    assert sweep_run.BackgroundCompiler({"I": None, "II": None}, {}, [], {}, True).pool is None
    one = sweep_run.BackgroundCompiler({"I": None, "II": None}, {}, [("I", 0.0, 0)], {}, True)
    assert one.pool is None and one.futures == {}
