"""Structure as data: a family's robot and fitness equal those of each structure's own
design space and program, for structures of every class drawn from the enumeration."""
import jax.numpy as jnp
import numpy as np
import pytest

from pkmjax.kinematics.mobility import mobility_class
from pkmjax.model.joint_masks import actuated_values
from pkmjax.structures import chains as C
from pkmjax.structures import robots as RB
from pkmjax.structures.family import family_design, structure_code, structure_family
from pkmjax.structures.space import design_space
from pkmjax.synthesis import mobility as SM
from pkmjax.synthesis.fitness import make_fitness
from pkmjax.task import tasks
from pkmjax.task import trajectory as TR

ROBOT_FIELDS = ("dh_alpha", "dh_a", "dh_theta", "dh_d", "dh_offset", "base_pos", "base_rot",
                "plf_pos", "plf_rot", "ee_pos", "world_pos", "q_min", "q_max", "qd_max",
                "range_max", "link_mass", "link_com", "link_inertia", "plf_mass", "plf_com",
                "plf_inertia", "gravity")
DELTA = "3T0R_3_R-Rpa-Ro-Rpa-Ro_G2_P5_A1"
# the placement a synthesis file gives the pick-and-place cycle (world_pos, Lref)
DELTA_KW = dict(p_scale=None, r_base=(0.1, 0.4), r_plf=(0.03, 0.12),
                world_pos=(0.1525, 0.0, 0.5021365999391794), reference_length=0.3060228749619871)


@pytest.mark.parametrize("cls", ["2T1R", "3T0R", "3T1R", "3T2R", "3T3R"])
def test_a_familys_robot_is_the_structures_robot(cls):
    """Structures drawn from every leg length of the class (enumerated chains, with the
    class's couplings and actuation candidates): the family's
    robot at the structure's design has the same DH table, couplings, limits and inertia,
    bit for bit, and the same joint types and actuation as masks."""
    rng = np.random.default_rng(7)
    kw = dict(p_scale=None) if cls != "3T3R" else {}
    lo, hi = mobility_class(cls).joints
    for n in range(lo, hi + 1):
        chains = C.enumerate_chains(n)
        chains = [chains[i] for i in rng.choice(len(chains), min(24, len(chains)), False)]
        group = RB.robot_structures(cls, chains)
        fam = structure_family(cls, n, **kw)
        for i in rng.choice(len(group), min(6, len(group)), replace=False):
            s = group[i]
            own = design_space(s, collision=None, **kw)
            u = jnp.asarray(rng.uniform(size=own.n_dims))
            a, b = own.to_robot(u), fam.to_robot(family_design(fam, s, u))
            for f in ROBOT_FIELDS:
                np.testing.assert_array_equal(np.asarray(getattr(a, f)), np.asarray(getattr(b, f)),
                                              err_msg=f"{RB.robot_name(s)} {f}")
            np.testing.assert_array_equal(a.prismatic, np.asarray(b.prismatic))
            np.testing.assert_array_equal(a.actuated_mask, np.asarray(b.actuated_mask))
            qd = rng.normal(size=(a.n_legs, a.n_joints))
            np.testing.assert_array_equal(np.asarray(actuated_values(a, qd)),
                                          np.asarray(actuated_values(b, qd)))


def test_a_family_refuses_what_is_not_its_own():
    fam = structure_family("3T0R", 5, p_scale=None)
    with pytest.raises(ValueError, match="not a structure of"):
        structure_code(fam, "3T3R_6_R-Ro-Po-Rp-Ro-Ro_G1_P1_A3")
    with pytest.raises(ValueError, match="has 4 design variables"):
        family_design(fam, DELTA, jnp.zeros(3))
    with pytest.raises(ValueError, match="collision model"):
        structure_family("3T0R", 5, collision=dict(self_collision=True))
    with pytest.raises(ValueError, match="choose"):
        structure_family("3T0R", 5, actuated=1)


def _compare(own_diag, fam_diag, rows, valid):
    """Fitness and stage of every design to 1e-12, every diagnostic of the valid ones."""
    f0, f1 = np.asarray(own_diag.fitness), np.asarray(fam_diag.fitness)[rows]
    np.testing.assert_allclose(f1, f0, rtol=1e-12)
    np.testing.assert_array_equal(np.asarray(fam_diag.stage)[rows], np.asarray(own_diag.stage))
    for f in own_diag._fields:
        x, y = np.asarray(getattr(own_diag, f)), np.asarray(getattr(fam_diag, f))[rows]
        np.testing.assert_allclose(y[valid], x[valid], rtol=1e-12, atol=1e-12, err_msg=f)


def test_the_3t0r_family_fitness_is_the_structures_fitness():
    """The Delta's own class fitness and the 3T0R five-joint family's, in one call with a
    structure with a slide (a linear joint in the middle of the leg): equal fitness, stage
    and, for the valid designs, every diagnostic (to 1e-12; the designs include three
    valid ones from a short swarm of the Delta)."""
    task = tasks.make_task(corners=TR.pick_and_place_corners(), ts=0.04)
    own = design_space(DELTA, collision=None, **DELTA_KW)
    # three valid designs (normalised radii, then arm and forearm in m) and a random one
    given = np.array([[0.9057, 0.7098, 0.5213, 0.7237], [0.2531, 0.7769, 0.3237, 0.7661],
                      [0.3486, 0.6794, 0.1641, 0.4640]])
    u = np.concatenate([given[:, :2], (given[:, 2:] + 1) / 2], 1)
    u = jnp.asarray(np.concatenate([u, np.random.default_rng(1).uniform(size=(1, 4))]))
    f_own, d_own = SM.class_fitness(own, task)(u)
    fam = structure_family("3T0R", 5, **DELTA_KW)
    other = "3T0R_3_R-Rxa-Ppat-Rxad-Ro_G9_P8_A3"
    v = jnp.asarray(np.random.default_rng(2).uniform(size=(4, design_space(
        other, collision=None, **DELTA_KW).n_dims)))
    U = jnp.concatenate([family_design(fam, DELTA, u), family_design(fam, other, v)])
    f_fam, d_fam = SM.class_fitness(fam, task)(U)
    valid = np.asarray(d_own.stage) == 0
    assert valid[:3].all()
    _compare(d_own, d_fam, slice(0, 4), valid)
    assert np.all(np.isfinite(np.asarray(f_fam)))


def test_the_3t3r_family_fitness_is_the_structures_fitness():
    """The 6-UPS (a slide as its third joint) by its own 3T3R fitness and by the
    six-joint family's, in one call with 6-RUS designs: equal fitness and stage."""
    task = tasks.make_task(30.0, ts=0.04)
    ups, rus = "3T3R_6_R-Ro-Po-Rp-Ro-Ro_G1_P1_A3", "3T3R_6_R-Rxad-Ro-Rxad-Ro-Ro_G1_P1_A1"
    own = design_space(ups, collision=None)
    rng = np.random.default_rng(0)
    u = jnp.asarray(rng.uniform(size=(4, own.n_dims)))
    f_own, d_own = make_fitness(own, task)(u)
    fam = structure_family("3T3R", 6)
    v = jnp.asarray(rng.uniform(size=(4, design_space(rus, collision=None).n_dims)))
    U = jnp.concatenate([family_design(fam, ups, u), family_design(fam, rus, v)])
    f_fam, d_fam = make_fitness(fam, task)(U)
    _compare(d_own, d_fam, slice(0, 4), np.asarray(d_own.stage) == 0)
    # the designs reach the trajectory stages (not all stopped at the start pose)
    assert np.any(np.asarray(d_own.stage) > 5)
