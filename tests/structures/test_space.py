"""The design space of an enumerated structure: the same mechanism as the catalogue's design
space of that robot (frame origins and joint axes of every leg along random motions), its
refusals, and the synthesis file's ``structure`` key."""
import jax.numpy as jnp
import numpy as np
import pytest

from pkmjax.io import synthesis_file as SF
from pkmjax.kinematics.legs import leg_forward_kinematics
from pkmjax.structures import chains as C
from pkmjax.structures import robots as RB
from pkmjax.structures.space import design_space
from pkmjax.synthesis.chains import LEG_CATALOGUE
from pkmjax.synthesis.design import DesignSpace


def _same_mechanism(r1, r2, rng):
    """Every leg's frame origins equal and joint axes on the same lines, for random joint
    values of r1 and r2's values for the same motion: a joint angle (theta + q) or slide
    (d + q) negated after every axis that r2 turns the other way (alpha differing by pi),
    each joint's constant offset carried into its variable."""
    al1, al2 = np.asarray(r1.dh_alpha), np.asarray(r2.dh_alpha)
    flip = np.cumprod(np.sign(np.round(np.cos(al1 - al2), 12)), -1)
    np.testing.assert_allclose(np.abs(flip), 1.0)
    pris = np.asarray(r1.prismatic) > 0
    c1 = np.where(pris, np.asarray(r1.dh_d), np.asarray(r1.dh_theta))
    c2 = np.where(pris, np.asarray(r2.dh_d), np.asarray(r2.dh_theta))
    for _ in range(4):
        q = rng.uniform(-1.5, 1.5, (r1.n_legs, r1.n_joints))
        q2 = flip * (q + c1) - c2
        R1, p1 = (np.asarray(v) for v in leg_forward_kinematics(r1, jnp.asarray(q)))
        R2, p2 = (np.asarray(v) for v in leg_forward_kinematics(r2, jnp.asarray(q2)))
        np.testing.assert_allclose(p1, p2, atol=1e-12)
        np.testing.assert_allclose(np.sum(R1[..., :, 2] * R2[..., :, 2], -1), flip, atol=1e-12)
        np.testing.assert_allclose(R1[..., :, 0], R2[..., :, 0], atol=1e-12)   # the normals


@pytest.mark.parametrize("key", ["RUU", "RPUR", "UPS", "RRRS", "RUS"])
def test_a_structures_space_builds_the_catalogue_robot(key):
    """The catalogue's chain as an enumerated structure (its couplings, actuated joint and
    free entries): the same variables, and at the same design vector the same mechanism."""
    e = LEG_CATALOGUE[key]
    s = RB.RobotStructure(e.mobility, C.structure_of(e.chain, e.free), e.base, e.platform,
                          e.actuated)
    kw = dict(p_scale=None) if e.mobility != "3T3R" else {}
    cat = DesignSpace.create(key, **kw)
    free = [f for f in cat.free]
    mine = design_space(RB.robot_name(s), free=free, **kw)
    assert mine.variables == cat.variables
    assert (mine.mobility, mine.base, mine.platform, mine.actuated) == \
        (cat.mobility, cat.base, cat.platform, cat.actuated)
    rng = np.random.default_rng(0)
    for _ in range(2):
        u = jnp.asarray(rng.uniform(0, 1, cat.n_dims))
        _same_mechanism(cat.to_robot(u), mine.to_robot(u), rng)


def test_a_structures_space_refuses_what_contradicts_the_structure():
    name = "3T0R_3_R-Rpa-Ro-Rpa-Ro_G2_P5_A1"
    with pytest.raises(ValueError, match="base 'G2'"):
        design_space(name, base="G1")
    with pytest.raises(ValueError, match="free entries"):
        design_space(name, free=["a2"])
    with pytest.raises(ValueError, match="expected CLASS_LEGS"):
        design_space("RUU")
    space = design_space(name, free=[("a2", 0.15, 0.6), ("a4", 0.3, 1.0)], p_scale=None)
    assert space.name == name and space.variables == ("r_base", "r_plf", "a2", "a4")


def test_a_synthesis_file_takes_a_structure(tmp_path):
    path = tmp_path / "delta.toml"
    path.write_text('[robot]\nstructure = "3T0R_3_R-Rpa-Ro-Rpa-Ro_G2_P5_A1"\n'
                    'p_scale = "none"\nr_base = [0.1, 0.4]\nr_plf = [0.03, 0.12]\n'
                    'free = [["a2", 0.15, 0.6], ["a4", 0.3, 1.0]]\nbase_below = -1.6\n'
                    '[task]\npath = "pick_and_place"\nts = 0.01\n')
    problem, settings = SF.build_problem(path, SF.load_config(path))
    assert problem.space.mobility == "3T0R" and problem.space.base == "G2"
    assert settings["variables"] == ["r_base", "r_plf", "a2", "a4"]
    both = path.read_text().replace("[robot]\n", '[robot]\nchain = "RUU"\n')
    path.write_text(both)
    with pytest.raises(SF.ConfigError, match="a chain and a structure"):
        SF.build_problem(path, SF.load_config(path))
    path.write_text('[robot]\nstructure = "3T0R_3_R-Rpa"\n')
    with pytest.raises(SF.ConfigError, match=r"\[robot\] structure"):
        SF.build_problem(path, SF.load_config(path))
    # what the structure brings is not listed as a default of the file
    path.write_text('[robot]\nstructure = "3T0R_3_R-Rpa-Ro-Rpa-Ro_G2_P5_A1"\n'
                    '[task]\npath = "pick_and_place"\n')
    _, settings = SF.build_problem(path, SF.load_config(path))
    listed = "\n".join(settings["defaults"])
    assert "[robot] base =" not in listed and "[robot] actuated =" not in listed
    assert "[robot] r_base" in listed
