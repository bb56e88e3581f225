"""Sharded swarm evaluation (jax.sharding) gives the unsharded results, single- and
multi-objective: checked in a subprocess with 4 forced host devices, for a swarm size that
divides the device count (8) and one that needs padding (6)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pkmjax.backend.sharding import swarm_mesh
from pkmjax.optim.config import OptimiserConfig
from pkmjax.optim.multiobjective import MOConfig

SCRIPT = Path(__file__).parents[1] / "scripts" / "sharded_generation.py"


@pytest.fixture(scope="module")
def sharded_results():
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4",
               JAX_PLATFORMS="cpu")
    p = subprocess.run([sys.executable, str(SCRIPT)], env=env, capture_output=True, text=True,
                       timeout=1200)
    assert p.returncode == 0, p.stderr[-3000:]
    line = [l for l in p.stdout.splitlines() if l.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


@pytest.mark.parametrize("P", ["8", "6"])
def test_sharded_generation_equals_unsharded(sharded_results, P):
    ref, sh = sharded_results[P]["None"], sharded_results[P]["4"]
    assert "NamedSharding" in sh["sharding"] or P == "6"  # 6: padded, then sliced back
    # per-design results may differ in the last bit (other fusion per device), not more
    for k in ("fitness0", "fitness1"):
        np.testing.assert_allclose(sh[k], ref[k], rtol=1e-12, atol=1e-15)
    assert sh["iterations"] == ref["iterations"]
    for k in ("population1", "next_position", "next_velocity"):
        np.testing.assert_allclose(sh[k], ref[k], rtol=0, atol=1e-12)
    assert abs(sh["best"] - ref["best"]) <= 1e-15
    assert len(ref["fitness1"]) == int(P)


@pytest.mark.parametrize("P", ["8", "6"])
@pytest.mark.parametrize("devices", ["None", "4"])
def test_compile_generation_builds_the_program_the_run_executes(sharded_results, P, devices):
    """A study compiles the next robot's program ahead (``compile_generation``) into the
    persistent cache; that is only of use if it is the program the run then executes (the
    same executable, sharded over the mesh where the run is)."""
    assert sharded_results[P][devices]["same_program"]


@pytest.mark.parametrize("P", ["8", "6"])
def test_sharded_multi_objective_run_equals_unsharded(sharded_results, P):
    """The multi-objective runs shard their evaluations over the devices too (the one
    driver): the same fronts, archives and hypervolumes."""
    ref, sh = sharded_results["mo" + P]["None"], sharded_results["mo" + P]["4"]
    assert sh["mask"] == ref["mask"] and sh["iterations"] == ref["iterations"]
    np.testing.assert_allclose(sh["archive_f"], ref["archive_f"], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(sh["hypervolume"], ref["hypervolume"], rtol=1e-12)


def test_devices_validation():
    with pytest.raises(ValueError, match="devices must be .auto., None or an int >= 1"):
        OptimiserConfig(devices=0)
    with pytest.raises(ValueError, match="devices must be .auto., None or an int >= 1"):
        MOConfig(devices=0)
    with pytest.raises(ValueError, match="only 1 devices are visible.*force_host_platform"):
        swarm_mesh(64)
