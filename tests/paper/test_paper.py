"""Parameter mapping of the paper's robots (Sec. 3.2) and the sweep's input validation."""
import jax
import numpy as np
import pytest

from pkmjax import paper
from pkmjax.io.study import check_study
from pkmjax.model.couplings import base_pairwise_pyramid, platform_circular, platform_pairwise
from pkmjax.task.scenario import get_scenario


@pytest.mark.parametrize("name,n", [("I", 16), ("II", 19), ("III", 12), ("IV", 15)])
def test_variable_counts_and_every_variable_acts(name, n):
    spec = paper.robot_spec(name)
    assert len(spec.variables) == n
    u0 = np.full(n, 0.3)  # (0.5 would map every DH length to 0, where p_scale has no effect)
    base = jax.tree.leaves(paper.robot_from_vector(name, u0))
    for i, var in enumerate(spec.variables):
        u = u0.copy()
        u[i] = 0.8
        leaves = jax.tree.leaves(paper.robot_from_vector(name, u))
        changed = any(not np.allclose(a, b) for a, b in zip(base, leaves))
        assert changed, f"variable {var} of robot {name} does not act on the robot"


def test_bounds_map_to_published_ranges():
    spec = paper.robot_spec("I")
    sc = get_scenario("paper")
    lo = paper.physical_parameters(spec, np.zeros(16), sc)
    hi = paper.physical_parameters(spec, np.ones(16), sc)
    Lref = paper.reference_length(sc)
    np.testing.assert_allclose(Lref, np.sqrt(3) * 0.3)
    np.testing.assert_allclose([lo["p_scale"], hi["p_scale"]], [1e-3 * Lref, 3 * Lref])
    np.testing.assert_allclose([lo["r_base"], hi["r_base"], lo["r_plf"], hi["r_plf"]], [1, 2, 0.3, 1])
    np.testing.assert_allclose([lo["alpha_pyr"], hi["alpha_pyr"]], [np.pi / 4, 3 * np.pi / 4])
    np.testing.assert_allclose(hi["base_pair"], 0.8 * hi["r_base"])
    np.testing.assert_allclose(hi["a2"], 1.0 * hi["p_scale"])
    np.testing.assert_allclose(paper.base_position(sc), [0.65, 0.35, -0.15 - 0.7 * Lref])


def test_unknown_robot_suggests_close_match():
    with pytest.raises(ValueError, match="Did you mean 'III'"):
        paper.robot_spec("IIII")


def test_sweep_rejects_bad_input(tmp_path):
    from experiments import tilt_sweep as ts
    a = ts.parse_args(["--robots", "6-RRRS", "--angles", "95", "--out", str(tmp_path)])
    with pytest.raises(ValueError, match=r"must lie in \[0, 90\]"):
        ts.validate(a)
    a = ts.parse_args(["--particles", "1", "--out", str(tmp_path)])
    with pytest.raises(ValueError, match="pso"):
        ts.validate(a)
    check_study(tmp_path, {"robots": ["III"]})
    with pytest.raises(ValueError, match="different study"):
        check_study(tmp_path, {"robots": ["I"]})


def test_coupling_geometry():
    pos, rot = base_pairwise_pyramid(1.5, 0.4, 0.9)
    pos, rot = np.asarray(pos), np.asarray(rot)
    for k in range(3):
        a, b = pos[2 * k], pos[2 * k + 1]
        np.testing.assert_allclose(np.linalg.norm(b - a), 0.4)
        np.testing.assert_allclose(np.linalg.norm((a + b) / 2), 1.5)
        g = 2 * np.pi * k / 3
        np.testing.assert_allclose((a + b) / 2, 1.5 * np.array([np.cos(g), np.sin(g), 0]), atol=1e-12)
        # first joint axis tilted by the pyramid elevation from the vertical
        np.testing.assert_allclose(rot[2 * k][:, 2] @ [0, 0, 1], np.cos(0.9))
    p1, _ = platform_circular(0.5)
    np.testing.assert_allclose(np.linalg.norm(np.asarray(p1), axis=1), 0.5)
    p3, _ = platform_pairwise(0.5, 0.2)
    np.testing.assert_allclose(np.linalg.norm(np.asarray(p3)[1] - np.asarray(p3)[0]), 0.2)
