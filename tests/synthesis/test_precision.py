"""The working precision (pkmjax.backend.precision): importing pkmjax switches nothing, the
entry points default to float64, PKMJAX_PRECISION=float32 runs the fitness in float32 with
finite values and float64's verdicts."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import pkmjax as pk
from pkmjax import paper
from pkmjax.backend import precision

RUN_SLOW = os.environ.get("RUN_SLOW") == "1"


def _python(code: str, **env):
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=dict(os.environ, **env), timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout.strip().splitlines()[-1]


def test_import_switches_nothing_and_entry_points_default_to_float64():
    code = ("import jax, pkmjax as pk; a = jax.config.jax_enable_x64; "
            "t = pk.make_task(0.0); print(a, jax.config.jax_enable_x64, t.x.dtype)")
    assert _python(code, PKMJAX_PRECISION="") == "False True float64"
    assert _python(code, PKMJAX_PRECISION="float32") == "False False float32"
    code = ("import jax, pkmjax as pk; sp = pk.paper.design_space('I'); "
            "print(jax.config.jax_enable_x64, sp.to_robot([0.5] * sp.n_dims).dh_a.dtype)")
    assert _python(code, PKMJAX_PRECISION="") == "True float64"
    assert _python(code, PKMJAX_PRECISION="float32") == "False float32"


def test_precision_setting_is_validated():
    assert precision.default_precision({}) == "float64"
    assert precision.default_precision({"PKMJAX_PRECISION": " Float32 "}) == "float32"
    with pytest.raises(ValueError, match="PKMJAX_PRECISION='half': use one of float64, float32"):
        precision.default_precision({"PKMJAX_PRECISION": "half"})


_EVALUATE = """
import json, sys
import numpy as np
import pkmjax as pk
from pkmjax import paper
out = {}
for name in sys.argv[1:]:
    u = np.asarray(paper.EXAMPLE_DESIGNS[name], np.float32)
    r = pk.Problem(paper.design_space(name)).evaluate(u)
    out[name] = dict(valid=bool(r.valid), stage=int(r.stage), fitness=float(r.fitness),
                     dtype=str(r.diagnostics.energy.dtype), objectives=r.objectives)
print(json.dumps(out))
"""


def _float32_reports(names):
    out = subprocess.run([sys.executable, "-c", _EVALUATE, *names], capture_output=True,
                         text=True, env=dict(os.environ, PKMJAX_PRECISION="float32"),
                         timeout=1500)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("names", [("I",), pytest.param(
    ("II",), marks=pytest.mark.skipif(not RUN_SLOW, reason="RUN_SLOW=1: a second robot"))])
def test_float32_fitness_has_float64_verdicts(names):
    """The paper's example designs (rounded to float32, evaluated in both precisions): the
    same verdict and stage, finite values, every objective within 1e-4 relative."""
    f32 = _float32_reports(names)
    for name in names:
        u = np.asarray(np.asarray(paper.EXAMPLE_DESIGNS[name], np.float32), np.float64)
        r64 = pk.Problem(paper.design_space(name)).evaluate(u)
        r32 = f32[name]
        assert r32["dtype"] == "float32"
        assert (r32["valid"], r32["stage"]) == (bool(r64.valid), int(r64.stage)), name
        for k, v in r64.objectives.items():
            assert np.isfinite(r32["objectives"][k])
            np.testing.assert_allclose(r32["objectives"][k], v, rtol=1e-4, atol=1e-6,
                                       err_msg=f"{name} {k}")
        np.testing.assert_allclose(r32["fitness"], float(r64.fitness), rtol=1e-5)
