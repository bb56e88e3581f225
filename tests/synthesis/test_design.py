"""Design spaces and couplings: geometry of every coupling type against closed forms, the
variable mapping, and clear errors for bad input."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pkmjax import paper
from pkmjax.kinematics.mobility import CLASSES
from pkmjax.model import couplings as C
from pkmjax.synthesis.chains import LEG_CATALOGUE
from pkmjax.synthesis.design import DesignSpace
from pkmjax.synthesis.objectives import objective_weights
from pkmjax.synthesis.problem import Problem

R0, D, ALPHA = 1.3, 0.4, 0.7


def _frames(table, name, r=R0):
    ct = table[name]
    vals = [D if p == "pair" else ALPHA for p in ct.parameters]
    return [np.asarray(v) for v in ct.frames(r, *vals)]


@pytest.mark.parametrize("name", sorted(C.BASE_COUPLINGS))
def test_base_couplings_closed_form(name):
    pos, rot = _frames(C.BASE_COUPLINGS, name)
    assert pos.shape == (6, 3) and rot.shape == (6, 3, 3)
    np.testing.assert_allclose(rot @ np.swapaxes(rot, 1, 2), np.broadcast_to(np.eye(3), rot.shape),
                               atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-14)
    pairwise = "pair" in C.BASE_COUPLINGS[name].parameters
    if pairwise:
        # pair k: midpoint on the circle at 120 k deg, the two points D apart tangentially
        mid = (pos[0::2] + pos[1::2]) / 2
        ang = 2 * np.pi * np.arange(3) / 3
        np.testing.assert_allclose(mid, R0 * np.stack([np.cos(ang), np.sin(ang), 0 * ang], -1),
                                   atol=1e-14)
        np.testing.assert_allclose(np.linalg.norm(pos[1::2] - pos[0::2], axis=1), D, atol=1e-14)
        angle = np.repeat(ang, 2)
    else:
        angle = 2 * np.pi * np.arange(6) / 6
        np.testing.assert_allclose(np.linalg.norm(pos, axis=1), R0, atol=1e-14)
        np.testing.assert_allclose(np.arctan2(pos[:, 1], pos[:, 0]) % (2 * np.pi), angle,
                                   atol=1e-12)
    radial_in = -np.stack([np.cos(angle), np.sin(angle), 0 * angle], -1)
    tangent = np.stack([-np.sin(angle), np.cos(angle), 0 * angle], -1)
    z = rot[:, :, 2]  # first joint axis in the base frame
    kind = C.BASE_COUPLINGS[name].description
    if "parallel" in kind:  # G9: every first axis along the base's y axis, x vertical
        expect = np.broadcast_to([0.0, 1.0, 0.0], z.shape)
        np.testing.assert_allclose(rot[:, :, 0], np.broadcast_to([0.0, 0.0, 1.0], z.shape),
                                   atol=1e-15)
    elif "vertical" in kind:
        expect = np.broadcast_to([0.0, 0.0, 1.0], z.shape)
    elif "tangential" in kind:
        expect = tangent
    elif "radial" in kind:
        expect = radial_in
    else:  # tilted inwards by alpha_pyr from the vertical
        expect = np.cos(ALPHA) * np.array([0.0, 0.0, 1.0]) + np.sin(ALPHA) * radial_in
    np.testing.assert_allclose(z, expect, atol=1e-14)


@pytest.mark.parametrize("name", sorted(C.PLATFORM_COUPLINGS))
def test_platform_couplings_closed_form(name):
    pos, rot = _frames(C.PLATFORM_COUPLINGS, name, r=0.4)
    params = C.PLATFORM_COUPLINGS[name].parameters
    if "pair" in params:
        np.testing.assert_allclose(np.linalg.norm(pos[1::2] - pos[0::2], axis=1), D, atol=1e-14)
        np.testing.assert_allclose(np.linalg.norm((pos[0::2] + pos[1::2]) / 2, axis=1), 0.4,
                                   atol=1e-14)
    else:
        np.testing.assert_allclose(np.linalg.norm(pos, axis=1), 0.4, atol=1e-14)
    kind = C.PLATFORM_COUPLINGS[name].description
    angle = 2 * np.pi * np.arange(6) / 6
    z = rot[:, :, 2]  # last joint axis in the platform frame
    np.testing.assert_allclose(rot @ np.swapaxes(rot, 1, 2), np.broadcast_to(np.eye(3), rot.shape),
                               atol=1e-14)
    if "alpha_pyr" in params:
        np.testing.assert_allclose(rot[:, 2, 2], np.cos(ALPHA), atol=1e-14)
    elif "tangential" in kind:  # P5: the frames of G2 (the reference's platform method 2)
        np.testing.assert_allclose(z, np.stack([-np.sin(angle), np.cos(angle), 0 * angle], -1),
                                   atol=1e-14)
        np.testing.assert_allclose(rot, _frames(C.BASE_COUPLINGS, "G2", r=0.4)[1], atol=1e-15)
    elif "radial" in kind:  # P6: the frames of G3
        np.testing.assert_allclose(z, -np.stack([np.cos(angle), np.sin(angle), 0 * angle], -1),
                                   atol=1e-14)
        np.testing.assert_allclose(rot, _frames(C.BASE_COUPLINGS, "G3", r=0.4)[1], atol=1e-15)
    elif "parallel" in kind:  # P8: every last axis along x_P, x along y_P
        np.testing.assert_allclose(z, np.broadcast_to([1.0, 0.0, 0.0], z.shape), atol=1e-15)
        np.testing.assert_allclose(rot[:, :, 0], np.broadcast_to([0.0, 1.0, 0.0], z.shape),
                                   atol=1e-15)
    else:
        np.testing.assert_allclose(rot, np.broadcast_to(np.eye(3), rot.shape), atol=1e-15)


def test_variables_and_mapping_follow_the_declaration():
    space = DesignSpace.create("RUS", base="G8", platform="P4", reference_length=0.5,
                               free=("alpha2", ("a2", 0.1, 0.9), "d4"))
    assert space.variables == ("p_scale", "r_base", "r_plf", "base_pair", "alpha_pyr",
                               "plf_pair", "plf_alpha", "alpha2", "a2", "d4")
    u = jnp.linspace(0.1, 0.9, space.n_dims)
    phys = space.physical(u)
    lo, hi = space.bounds
    raw = lo + np.asarray(u) * (hi - lo)
    ps = raw[0]
    assert lo[0] == pytest.approx(1e-3 * 0.5) and hi[0] == pytest.approx(3 * 0.5)
    assert float(phys["a2"]) == pytest.approx(raw[8] * ps)  # lengths times p_scale
    assert float(phys["d4"]) == pytest.approx(raw[9] * ps)
    assert float(phys["alpha2"]) == pytest.approx(raw[7])  # angles absolute
    assert float(phys["base_pair"]) == pytest.approx(raw[3] * raw[1])  # times r_base
    assert float(phys["plf_pair"]) == pytest.approx(raw[5] * raw[2])
    robot = space.to_robot(u)
    np.testing.assert_allclose(robot.dh_a[:, 1], float(phys["a2"]))
    np.testing.assert_allclose(robot.dh_alpha[:, 2], np.pi / 2)  # the U joint stays fixed
    np.testing.assert_allclose(robot.dh_d[:, 3], float(phys["d4"]))
    # vmappable: a batch of designs maps to a batched robot
    batch = jax.vmap(space.to_robot)(jnp.stack([u, 1 - u]))
    assert batch.dh_a.shape == (2, 6, 6)
    # without p_scale, lengths are metres
    ups = DesignSpace.create("UPS", base="G5", p_scale=None, reference_length=0.5)
    assert ups.variables == ("r_base", "r_plf", "base_pair")
    assert ups.to_robot(jnp.full(3, 0.5)).actuated == (2,) * 6


def test_every_catalogue_chain_builds():
    for name, entry in LEG_CATALOGUE.items():
        space = DesignSpace.create(name, reference_length=0.52)
        robot = space.to_robot(jnp.full(space.n_dims, 0.5))
        assert robot.n_joints == entry.chain.n_joints
        assert set(robot.actuated) == {entry.actuated}
        assert space.mobility == entry.mobility and robot.n_legs == CLASSES[entry.mobility].legs
        assert (space.base, space.platform) == (entry.base, entry.platform)
        # self-collision checks by default, except for planar robots (links in layers)
        assert (space.collision is None) == (entry.mobility == "2T1R")


def test_paper_robots_are_design_space_instances():
    for key in ("I", "II", "III", "IV"):
        space = paper.design_space(key)
        assert space.variables == paper.robot_spec(key).variables
        assert space.label == paper.robot_spec(key).label


@pytest.mark.parametrize("kwargs, match", [
    (dict(base="G10"), r"base coupling: unknown name 'G10'.*Known: G1, G2"),
    (dict(platform="P7"), r"platform coupling: unknown name 'P7'"),
    (dict(n_legs=3), r"n_legs=3: a 3T3R robot has 6 legs"),
    (dict(mobility="3T5R"), r"mobility class: unknown name '3T5R'.*3T0R"),
    (dict(mobility="3T0R"), r"'RUS' has 6 joints: the legs of a 3T0R robot have 3 to 5"),
    (dict(chain="RUU", n_legs=4), r"n_legs=4: a 3T0R robot has 3 legs"),
    (dict(chain="RPUR", base="G5"), r"G5 places the legs in pairs: it needs an even number"),
    (dict(chain="RUU", collision={"trajectory_stride": 0}), r"trajectory_stride must be"),
    (dict(chain="RRR", mobility="3T0R", n_legs=3, base="G1"), None),
    (dict(chain="RUSS"), r"leg chain: unknown name 'RUSS'.*Did you mean 'RUS'"),
    (dict(free=("a7",)), r"free entry 'a7': the chain 'RUS' has joints 1..6"),
    (dict(free=("b2",)), r"free MDH entry 'b2': expected a column"),
    (dict(free=(("a2", 1.0),)), r"free entry.*triple \(name, lo, hi\)"),
    (dict(free=(("a2", 1.0, -1.0),)), r"lo <= hi"),
    (dict(r_base=(1.0, 2.0, 3.0)), r"r_base: bounds must be a pair"),
    (dict(base="G8", base_parameters=((0.2, 0.8),)), r"G8 has 2 parameter"),
    (dict(actuated=6), r"actuated joint 6 is out of range 0..5"),
    (dict(free=("a2", "a2")), r"given twice: a2"),
])
def test_bad_design_space_input(kwargs, match):
    kw = dict(chain="RUS") | kwargs
    if match is None:  # a valid combination (a planar chain in a 3T0R space): no error
        assert DesignSpace.create(**kw).mobility == "3T0R"
        return
    with pytest.raises(ValueError, match=match):
        DesignSpace.create(**kw)


def test_bad_objective_input():
    with pytest.raises(ValueError, match=r"objective: unknown name 'enrgy'.*Did you mean 'energy'"):
        objective_weights("enrgy")
    with pytest.raises(ValueError, match=r"weight must be a number > 0"):
        objective_weights({"energy": -1.0})
    with pytest.raises(ValueError, match=r"objective: unknown name 'enrgy'"):
        Problem(paper.design_space("III"), objectives={"enrgy": 1.0})
    with pytest.raises(ValueError, match=r"objective: unknown name 'masss'"):
        Problem(paper.design_space("III"), limits={"masss": 10.0})
    with pytest.raises(ValueError, match=r"limit 'mass': give a finite number > 0"):
        Problem(paper.design_space("III"), limits={"mass": float("nan")})
    with pytest.raises(ValueError, match=r"design must have shape \(12,\)"):
        Problem(paper.design_space("III")).evaluate(np.zeros(5))
