"""Joint housings in the mass model (:func:`pkmjax.model.mass.joint_housings`): their shares
per joint kind, the links' inertia with them against the sum of the parts at the joint
frame's origin, the paper's models without them, the kinds a leg chain declares."""
import jax.numpy as jnp
import numpy as np
import pytest

from pkmjax import paper
from pkmjax.dynamics.regressor import origin_parameters
from pkmjax.model import mass as M
from pkmjax.model import robot as R
from pkmjax.synthesis.chains import LEG_CATALOGUE

HOUSED = M.MassModel(revolute_joint_mass=0.4, universal_joint_mass=0.6,
                     spherical_joint_mass=0.9, prismatic_joint_mass=1.5, joint_radius=0.03)


@pytest.mark.parametrize("chain, kinds, shares", [
    ("RUS", "RUUSSS", [0.4, 0.3, 0.3, 0.3, 0.3, 0.3]),
    ("PUS", "PUUSSS", [1.5, 0.3, 0.3, 0.3, 0.3, 0.3]),
    ("UPS", "UUPSSS", [0.3, 0.3, 1.5, 0.3, 0.3, 0.3]),
    ("RRRS", "RRRSSS", [0.4, 0.4, 0.4, 0.3, 0.3, 0.3]),
    ("PRRRRR", "PRRRRR", [1.5, 0.4, 0.4, 0.4, 0.4, 0.4]),
])
def test_housing_shares_per_joint_kind(chain, kinds, shares):
    """Each catalogue chain declares its universal and spherical joints; a revolute joint's
    housing sits on its body, a U's is split over two bodies, an S's over three, and a leg
    carries the sum of its joints' housings."""
    entry = LEG_CATALOGUE[chain]
    assert entry.chain.kinds == kinds
    robot = R.make_robot(entry.chain, R.frames_from_list(np.eye(3)[[0, 1, 2, 0, 1, 2]]),
                         R.frames_from_list(np.eye(3)[[0, 1, 2, 0, 1, 2]] * 0.1),
                         actuated=entry.actuated)
    h = M.joint_housings(robot, HOUSED)
    np.testing.assert_allclose(h, np.tile(shares, (6, 1)))
    n_u, n_s = kinds.count("U") // 2, kinds.count("S") // 3
    want = (kinds.count("R") * 0.4 + n_u * 0.6 + n_s * 0.9 + kinds.count("P") * 1.5)
    np.testing.assert_allclose(h.sum(1), want)


def test_link_inertia_is_the_sum_of_tube_and_housing_at_the_origin():
    """The links' inertial parameters about the joint frame's origin (mass, first moment,
    inertia: additive there) are the tube's plus a solid sphere's at the origin; the link
    inertia combines them about the common centre of mass."""
    space = paper.design_space("III").replace(mass_model=HOUSED)
    robot = space.to_robot(jnp.asarray(paper.EXAMPLE_DESIGNS["III"]))
    got = origin_parameters(robot.link_mass, robot.link_com, robot.link_inertia)
    tm, tc, ti = M.tube_inertia(robot, HOUSED)
    h = jnp.asarray(M.joint_housings(robot, HOUSED))
    sphere = (0.4 * h * HOUSED.joint_radius**2)[..., None, None] * jnp.eye(3)
    want = (origin_parameters(tm, tc, ti)
            + origin_parameters(h, jnp.zeros_like(tc), sphere))
    np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(float(M.total_moving_mass(robot)),
                               float(jnp.sum(tm) + h.sum() + robot.plf_mass), rtol=1e-12)
    # every body of a housed robot is heavier than the export's floor
    assert float(robot.link_mass.min()) >= 0.1


def test_paper_models_have_no_housings():
    """The paper's mass models carry no joint housings: its robots' links are the tubes
    alone, bit for bit."""
    for mm in (M.PUBLISHED, M.PAPER_TEXT):
        assert not M.has_housings(mm)
    robot = paper.design_space("III").to_robot(jnp.asarray(paper.EXAMPLE_DESIGNS["III"]))
    tm, tc, ti = M.tube_inertia(robot, M.PUBLISHED)
    for a, b in ((robot.link_mass, tm), (robot.link_com, tc), (robot.link_inertia, ti)):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    assert M.has_housings(M.with_default_housings(M.PUBLISHED))
    assert M.with_default_housings(HOUSED) is HOUSED


@pytest.mark.parametrize("kinds, match", [("RUSSSS", "two"), ("RRRSS", "one letter"),
                                          ("PRRSSS", "prismatic"), ("RXRSSS", "one letter")])
def test_bad_joint_kinds_are_refused(kinds, match):
    with pytest.raises(ValueError, match=match):
        R.LegChain("bad", tuple("RRRRRR"), (0,) * 6, (0,) * 6, (0,) * 6, (0,) * 6, kinds=kinds)
