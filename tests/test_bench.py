"""The benchmark's quick mode runs and reports every key of its JSON."""
import json
import subprocess
import sys


def test_bench_quick_writes_all_keys(tmp_path):
    out = tmp_path / "bench.json"
    r = subprocess.run([sys.executable, "-m", "experiments.bench", "--quick", "--json", str(out),
                        "--skip", "robots", "scaling_particles", "scaling_samples", "baseline"],
                       capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stderr[-3000:]
    d = json.loads(out.read_text())
    assert list(d) == ["device", "dtype", "n_particles", "n_samples", "compile_s", "generation_s",
                       "evals_per_s", "peak_rss_mb", "stages", "robots", "scaling_particles",
                       "scaling_samples", "baseline_one_at_a_time_s"]
    assert d["dtype"] == "float64" and d["generation_s"] > 0
    assert set(d["stages"]) == {"corner_ik", "trajectory_ik", "kinematic_checks",
                                "dynamics_cut_wrenches_stress"}
