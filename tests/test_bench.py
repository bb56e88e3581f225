"""The benchmark's quick mode runs and reports every key of its JSON.

It runs with the swarm and trajectory shapes of test_sweep.py's study (robot III, tilt 0,
100 particles, Ts 0.04) and the suite's persistent compilation cache, but its programs are
not the study's: its generation compiles again after the study's run (also with
``--devices 1``), and its stage programs are its own (BENCHMARKS.md, "The test suite")."""
import json
import os
import subprocess
import sys

import jax


def test_bench_quick_writes_all_keys(tmp_path):
    out = tmp_path / "bench.json"
    env = dict(os.environ)
    if jax.config.jax_compilation_cache_dir:
        env["JAX_COMPILATION_CACHE_DIR"] = jax.config.jax_compilation_cache_dir
        env["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = str(
            jax.config.jax_persistent_cache_min_compile_time_secs)
    r = subprocess.run([sys.executable, "-m", "experiments.bench", "--quick", "--json", str(out),
                        "--robot", "III", "--tilt", "0", "--particles", "100", "--ts", "0.04",
                        "--skip", "robots", "scaling_particles", "scaling_samples", "baseline",
                        "first_generation"],
                       capture_output=True, text=True, timeout=1200, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    d = json.loads(out.read_text())
    assert list(d) == ["device", "sections", "free_rotation", "dtype", "n_particles",
                       "n_samples", "compile_s",
                       "first_generation_s", "generation_s", "evals_per_s", "run", "peak_rss_mb", "stages", "robots",
                       "scaling_particles", "scaling_samples", "baseline_one_at_a_time_s"]
    assert d["dtype"] == "float64" and d["generation_s"] > 0 and d["n_particles"] == 100
    assert d["free_rotation"] is None  # the shared task, as the stage rows time it
    assert d["run"] == {}  # the run row is off in quick mode
    assert d["first_generation_s"] is None  # skipped: it compiles a program of its own
    assert set(d["stages"]) == {"corner_ik", "trajectory_ik", "kinematic_checks",
                                "dynamics_cut_wrenches_stress"}
