"""Leg-chain enumeration against an independent brute force, the isomorphism rules against
the forward kinematics of both tables, the known structures, and the numerical DoF check
against chains whose degrees of freedom are known in closed form."""
import itertools

import numpy as np
import pytest

from pkmjax.model import lower_mobility as LM
from pkmjax.model.couplings import PAIRWISE
from pkmjax.model.robot import LegChain
from pkmjax.structures import chains as C
from pkmjax.structures import mobility as M
from pkmjax.structures import robots as RB
from pkmjax.structures.types import (
    ANGLES,
    LENGTHS,
    ChainStructure,
    EnumerationRules,
    JointStructure,
)
from pkmjax.synthesis.chains import LEG_CATALOGUE

ALL = EnumerationRules(zero_lengths="all")


# ---------------------------------------------------------------- an independent canonical form

def _normal_form(types, entries):
    """The test's own reduction of a table (types: str, entries: list of [alpha, a, theta,
    d] per joint) to the representative of its mechanism, written from the module
    docstring's rules (not from canonical()): conventions first, then merge offsets
    towards the platform until nothing moves; None for coaxial revolute joints."""
    e = [list(x) for x in entries]
    n = len(types)
    for k in range(n):                    # the joint variables carry no structure
        e[k][2 if types[k] == "R" else 3] = "0"
    moved = True
    while moved:
        old = [tuple(x) for x in e]
        e[0][0] = e[0][1] = "0"
        if types[0] == "R":
            e[0][3] = "0"
        if types[-1] == "R":
            e[-1][3] = "0"
        else:
            e[-1][2] = "0"
        for k in range(1, n):
            al, a = e[k][0], e[k][1]
            if al == "0" and a == "0" and types[k - 1] == types[k] == "R":
                return None
            if al == "0":                 # parallel: an offset slides to joint k
                if types[k - 1] == "R" and e[k - 1][3] == "free":
                    e[k - 1][3] = "0"
                    if types[k] == "R":
                        e[k][3] = "free"
                if types[k - 1] == "P" and types[k] == "R":
                    e[k][3] = "0"
            if types[k - 1] == "P":
                th = e[k - 1][2]
                if th != "0" and types[k] == "R" and al == "0" and a == "0":
                    e[k - 1][2] = th = "0"
                if e[k - 1][1] == "free" and (th == "0" or al == "90"):
                    e[k - 1][1] = "0"
                    if th in ("0", "free"):
                        e[k][1] = "free"
                    if th in ("90", "free") and types[k] == "R":
                        e[k][3] = "free"
        moved = [tuple(x) for x in e] != old
    return types, tuple(tuple(x) for x in e)


def _as_key(chain):
    return chain.types, tuple(tuple(j[1:]) for j in chain.joints)


def test_the_enumeration_equals_a_brute_force_over_every_three_joint_table():
    """Every table of three R/P joints over the full structural sets (alpha, theta in {0,
    90, free}, a, d in {0, free}, at every joint, the conventions' entries too), reduced by
    the test's own normal form: the same set as the enumeration (all zero lengths)."""
    full = list(itertools.product(ANGLES, LENGTHS, ANGLES, LENGTHS))
    brute = set()
    for types in itertools.product("RP", repeat=3):
        if types.count("P") > 1:
            continue
        types = "".join(types)
        for entries in itertools.product(full, repeat=3):
            nf = _normal_form(types, entries)
            if nf is None:
                continue
            chain = ChainStructure(tuple(JointStructure(t, *x) for t, x in zip(types, nf[1])))
            if C.actuation_candidates(chain, ALL):
                brute.add(nf)
    enumerated = C.enumerate_chains(3, ALL)
    assert len({_as_key(c) for c in enumerated}) == len(enumerated)   # no duplicate
    assert {_as_key(c) for c in enumerated} == brute
    assert len(brute) > 100
    assert all(C.is_canonical(c) for c in enumerated)


def test_joint_mode_keeps_the_zero_lengths_of_universal_and_spherical_joints_only():
    every = {n: set(C.enumerate_chains(n, ALL)) for n in (3, 4)}
    for n in (3, 4):
        joints = C.enumerate_chains(n)
        assert set(joints) <= every[n] and len(joints) < len(every[n])
        for c in joints:
            kinds = C.joint_kinds(c)
            for k, j in enumerate(c.joints):
                for col in ("a", "d"):
                    if getattr(j, col) != "0" or (col == "d" and j.type == "P"):
                        continue
                    freed = ChainStructure(c.joints[:k] + (j._replace(**{col: "free"}),)
                                           + c.joints[k + 1:])
                    if C.canonical(freed) == freed:   # zero by choice: inside a U or S
                        assert k > 0 and kinds[k] in "US" and kinds[k - 1] == kinds[k], \
                            C.chain_name(c)


# ---------------------------------------------------------------- the rules, by kinematics

def _fk(types, alpha, a, theta, d, q):
    """4x4 pose of the last frame (Khalil's MDH: Rx(alpha) Tx(a) Rz(theta) Tz(d))."""
    T = np.eye(4)
    for t, al, aa, th, dd, qq in zip(types, alpha, a, theta, d, q):
        th, dd = (th + qq, dd) if t == "R" else (th, dd + qq)
        ca, sa, ct, st = np.cos(al), np.sin(al), np.cos(th), np.sin(th)
        T = T @ np.array([[ct, -st, 0, aa], [ca * st, ca * ct, -sa, -sa * dd],
                          [sa * st, sa * ct, ca, ca * dd], [0, 0, 0, 1]])
    return T


@pytest.mark.parametrize("case", ["parallel_offset", "slide_normal_theta0",
                                  "slide_normal_theta90", "slide_normal_theta_free",
                                  "cylindrical_turn"])
def test_each_isomorphism_rule_is_an_identity_of_the_forward_kinematics(case):
    """A table and the one canonical() maps it to describe the same motion: equal poses of
    the last frame for random joint values, with the moved entry's value (and a joint
    offset) carried over as the rule says."""
    rng = np.random.default_rng(1)
    c, s, th0 = 0.37, 0.21, 0.6
    h = np.pi / 2
    if case == "parallel_offset":           # d of joint 2 slides to joint 3 (alpha_3 = 0)
        types = "RRRR"
        one = dict(alpha=(0, h, 0, 0.7), a=(0, 0.3, 0.4, 0.2), theta=(0,) * 4, d=(0, c, s, 0))
        two = dict(alpha=(0, h, 0, 0.7), a=(0, 0.3, 0.4, 0.2), theta=(0,) * 4, d=(0, 0, s + c, 0))
        shift = np.zeros(4)
    elif case.startswith("slide_normal"):   # the normal before a slide moves past it
        types = "RPRR"
        th = {"slide_normal_theta0": 0.0, "slide_normal_theta90": h,
              "slide_normal_theta_free": th0}[case]
        al3 = 0.8 if case == "slide_normal_theta0" else h
        one = dict(alpha=(0, h, al3, 0.5), a=(0, c, 0.25, 0.3), theta=(0, th, 0, 0),
                   d=(0, 0, 0.15, 0))
        # Tx(c) Rz(th) Tz(q) = Rz(th) Tz(q) T(v), v = c (cos th, -sin th, 0); after Rx(al3)
        # v has c cos(th) along x (into a_3) and, where al3 = 90, c sin(th) along z (d_3)
        two = dict(alpha=(0, h, al3, 0.5), a=(0, 0, 0.25 + c * np.cos(th), 0.3),
                   theta=(0, th, 0, 0), d=(0, 0, 0.15 + c * np.sin(th), 0))
        shift = np.zeros(4)
    else:                                   # a slide's turn about the next revolute axis
        types = "PRRR"
        one = dict(alpha=(0, 0, 0.9, h), a=(0, 0, 0.3, 0.2), theta=(th0, 0, 0, 0), d=(0,) * 4)
        two = dict(alpha=(0, 0, 0.9, h), a=(0, 0, 0.3, 0.2), theta=(0, 0, 0, 0), d=(0,) * 4)
        shift = np.array([0, th0, 0, 0])
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 4)
        if "P" in types:
            q[types.index("P")] = rng.uniform(0.2, 1)
        np.testing.assert_allclose(_fk(types, **one, q=q), _fk(types, **two, q=q + shift),
                                   atol=1e-12)
    # and canonical() names the first table's structure as the second's
    free = lambda t: ChainStructure(tuple(JointStructure(ty, *(
        "0" if abs(np.sin(v)) < 1e-12 else ("90" if abs(np.cos(v)) < 1e-12 else "free")
        if col in ("alpha", "theta") else ("free" if abs(v) > 1e-12 else "0")
        for col, v in zip(("alpha", "a", "theta", "d"), vals)))
        for ty, *vals in zip(types, t["alpha"], t["a"], t["theta"], t["d"])))
    assert C.canonical(free(one)) == C.canonical(free(two))


def test_isomorphic_numeric_chains_collapse_to_one_structure():
    """The Delta's leg with its elbow offset written at the elbow's first axis or at its
    partner (parallel axes): one structure; coaxial revolute joints: no structure."""
    leg = LM.delta_leg()
    # d_2 (alpha_3 = 90) is a dimension of its own; d_3 and d_4 across the parallel pair
    # (alpha_4 = 0) are one
    assert C.structure_of(leg.replace(d=(0, 0.05, 0, 0, 0))) != C.structure_of(leg)
    d3 = C.structure_of(leg.replace(d=(0, 0, 0.05, 0, 0)))
    d4 = C.structure_of(leg.replace(d=(0, 0, 0, 0.05, 0)))
    assert d3 == d4 and d3 != C.structure_of(leg)
    assert C.structure_of(leg.replace(a=(0, 0.3, 0, 0, 0))) is None  # elbow axes 3, 4 coaxial


# ---------------------------------------------------------------- names and known structures

def _known():
    out = [(name, e.chain, e.free, e.chain.kinds) for name, e in LEG_CATALOGUE.items()]
    tripteron = LegChain("PRRR", ("P", "R", "R", "R"), alpha=(0,) * 4, a=(0, 0, 0.4, 0.35),
                         theta=(0,) * 4, d=(0,) * 4)
    out.append(("Tripteron", tripteron, (), "PRRR"))
    return out


def test_the_known_leg_chains_are_found_with_their_joint_kinds():
    """The paper's four chains, 6-RUS, 6-PUS, 6-UPS, the Delta's R-U-U, Tsai's U-P-U, the
    planar legs, the 4-RRRRR, the 5-RPUR and the Tripteron's P-RRR: each is a chain of the
    enumeration with every zero length (exactly) and a special case of one in the default
    mode, with the joint kinds the catalogue gives it and its actuated joint admissible."""
    tables = {n: set(C.enumerate_chains(n, ALL)) for n in (3, 4, 5, 6)}
    general = {n: C.enumerate_chains(n) for n in (3, 4, 5, 6)}
    for name, chain, free, kinds in _known():
        s = C.structure_of(chain, free)
        assert s in tables[s.n_joints], name
        if name == "RRRRR":   # the catalogue marks none, the structure's joints 3, 4 meet
            kinds = "RRUUR"   # at a right angle: a universal joint
        assert C.joint_kinds(s) == kinds, name
        assert any(C.generalises(g, s) and C.joint_kinds(g) == kinds
                   for g in general[s.n_joints]), name
        if name in LEG_CATALOGUE:
            assert LEG_CATALOGUE[name].actuated in C.actuation_candidates(s), name
    ups = C.structure_of(LEG_CATALOGUE["UPS"].chain)
    assert C.chain_name(ups) == "R-Ro-Po-Rp-Ro-Ro" and C.short_name(ups) == "UPS"
    assert C.short_name(C.structure_of(LM.delta_leg())) == "RUU"


def test_names_read_back_and_bad_names_are_refused():
    for c in C.enumerate_chains(4, ALL):
        assert C.parse_chain_name(C.chain_name(c)) == c
    for bad in ("", "X", "R-R", "R-Rpz", "R-Rpa-P-"):
        with pytest.raises(ValueError, match="leg-chain name"):
            C.parse_chain_name(bad)


def test_a_leg_chain_of_a_structure_has_its_values_and_refuses_missing_ones():
    s = C.parse_chain_name("R-Rpad-Ro-Rpa-Ro")
    assert C.free_entries(s) == ("a2", "d2", "a4")
    leg = C.leg_chain(s, dict(a2=0.3, d2=0.02, a4=0.5))
    assert leg.kinds == "RUUUU" and leg.a == (0, 0.3, 0, 0.5, 0) and leg.d[1] == 0.02
    np.testing.assert_allclose(leg.alpha, (0, 0, np.pi / 2, 0, np.pi / 2))
    assert C.structure_of(leg) == s
    with pytest.raises(ValueError, match="a4"):
        C.leg_chain(s, dict(a2=0.3, d2=0.0))
    with pytest.raises(ValueError, match="1 to 6"):
        C.enumerate_chains(7)
    with pytest.raises(ValueError, match="zero_lengths"):
        C.enumerate_chains(3, EnumerationRules(zero_lengths="some"))


# ---------------------------------------------------------------- the numerical DoF check

def test_leg_mobility_of_chains_with_known_degrees_of_freedom():
    """Closed-form DoF: a planar 3R (rank 3, one axis, planar), a spherical wrist measured at
    its centre (three rotations, no translation), a spatial elbow arm R-Ro-Roa (3
    translations), four parallel revolute axes (rank 3 of 4), the Delta leg (rank 5, the end
    moves in 3 directions)."""
    names = ["R-Rpa-Rpa", "R-Ro-Ro", "R-Ro-Rpa"]
    mob = M.leg_mobility([C.parse_chain_name(n) for n in names])
    assert mob.rank.tolist() == [3, 3, 3]
    assert mob.rotations.tolist() == [1, 3, 2]
    # the end lies on the last axis, so the elbow arm's last joint only turns it
    assert mob.translations.tolist() == [2, 0, 2]
    assert mob.planar.tolist() == [True, False, False]
    arm = M.leg_mobility([C.parse_chain_name("R-Ro-Rpa-Roa")])    # the end off axis 3
    assert (arm.rank[0], arm.rotations[0], arm.translations[0]) == (4, 3, 3)
    four = M.leg_mobility([C.parse_chain_name("R-Rpa-Rpa-Rpa"), C.parse_chain_name("P-Ro-Rpa-Rpa"),
                           C.parse_chain_name("P-Rp-Rpa-Rpa")])
    # a slide in the plane of three parallel axes adds nothing; along them, the third direction
    assert four.rank.tolist() == [3, 3, 4] and four.translations.tolist() == [2, 2, 3]
    delta = M.leg_mobility([C.structure_of(LM.delta_leg())])
    assert (delta.rank[0], delta.translations[0]) == (5, 3)
    with pytest.raises(ValueError, match="one length"):
        M.leg_mobility([C.parse_chain_name("R-Rpa-Rpa"), C.parse_chain_name("R-Rpa")])


def test_class_leg_chains_keep_the_class_legs_and_name_why_others_fail():
    """2T1R: exactly the planar three-joint chains (the planar 3-RRR's and 3-RPR's legs among
    them); 3T2R: the 5-RPUR's leg kept, every kept chain of rank 5 moving its end in three
    directions; the rejections counted by reason."""
    planar, why = M.class_leg_chains("2T1R")
    names = {C.chain_name(c) for c in planar}
    assert "R-Rpa-Rpa" in names and all(c.n_joints == 3 for c in planar)
    assert any(C.generalises(c, C.structure_of(LM.rpr_leg())) for c in planar)
    assert why["not planar"] > 0
    five, why5 = M.class_leg_chains("3T2R")
    rpur = C.structure_of(LM.rpur_leg())
    assert any(C.generalises(c, rpur) and C.joint_kinds(c) == "RPUUR" for c in five)
    assert any(k.startswith("spans") for k in why5)
    mob = M.leg_mobility(five)
    assert (mob.rank == 5).all() and (mob.translations == 3).all()


# ---------------------------------------------------------------- symmetric robots

def test_the_known_robots_are_structures_of_their_classes():
    """The paper's four robots (their couplings G8/P3 and G1/P1, actuated joint 1), the 6-RUS
    and 6-UPS, the Delta (G2/P5), the planar 3-RRR and 3-RPR (G1/P1), the 4-RRRRR (G3/P1)
    and the 5-RPUR (G9/P8, its slide): each one of the structures of its class built on its
    own leg chain, under a name that reads back."""
    from pkmjax.paper import ROBOTS

    known = [(spec.key, "3T3R", LEG_CATALOGUE[key], spec.base, spec.platform)
             for key, spec in zip(("PRRS", "PRRRRR", "RRRS", "RRRRRR"), ROBOTS.values())]
    known += [(k, e.mobility, e, e.base, e.platform) for k, e in LEG_CATALOGUE.items()
              if k in ("RUS", "UPS", "RUU", "RRR", "RPR", "RRRRR", "RPUR")]
    for name, cls, entry, base, plf in known:
        s = C.structure_of(entry.chain, entry.free)
        robot = RB.RobotStructure(cls, s, base, plf, entry.actuated)
        assert robot in RB.robot_structures(cls, [s]), name
        assert RB.parse_robot_name(RB.robot_name(robot)) == robot
    delta = RB.RobotStructure("3T0R", C.structure_of(LM.delta_leg()), "G2", "P5", 0)
    assert RB.robot_name(delta) == "3T0R_3_R-Rpa-Ro-Rpa-Ro_G2_P5_A1"


def test_class_couplings_follow_the_class_filters_and_spherical_ends():
    assert RB.class_couplings("2T1R") == (("G1", "P1"),)
    for cls in ("3T0R", "3T1R"):
        pairs = RB.class_couplings(cls)
        assert not any(b in PAIRWISE or p in PAIRWISE for b, p in pairs)
        assert len(pairs) == 5 * 5                       # G1-G4, G9 x P1, P2, P5, P6, P8
    assert {b for b, _ in RB.class_couplings("3T2R")} == {"G1", "G2", "G3", "G4", "G9"}
    assert {p for _, p in RB.class_couplings("3T2R")} == {"P1", "P5", "P6", "P8"}
    assert len(RB.class_couplings("3T3R")) == 9 * 7
    ups = C.structure_of(LEG_CATALOGUE["UPS"].chain)     # ends in a spherical joint
    assert {p for _, p in RB.class_couplings("3T3R", ups)} == {"P1", "P3"}
    sps = C.parse_chain_name("R-Ro-Ro-Pp-Ro-Ro")          # starts with one (S-P-U)
    assert {b for b, _ in RB.class_couplings("3T3R", sps)} == {"G1", "G5"}
    # the count is chains x admitted pairs x actuated joints
    chains = C.enumerate_chains(4)[:40]
    expected = sum(len(RB.class_couplings("3T1R", c)) * len(C.actuation_candidates(c))
                   for c in chains)
    assert len(RB.robot_structures("3T1R", chains)) == expected


def test_bad_robot_names_are_refused():
    for bad, match in (("3T0R_3_R-Rpa-Ro-Rpa-Ro_G2_P5", "expected"),
                       ("3T0R_4_R-Rpa-Ro-Rpa-Ro_G2_P5_A1", "3 legs"),
                       ("3T0R_3_R-Rpa-Ro-Rpa-Ro_G0_P5_A1", "coupling"),
                       ("4T0R_3_R-Rpa-Ro-Rpa-Ro_G2_P5_A1", "mobility class")):
        with pytest.raises(ValueError, match=match):
            RB.parse_robot_name(bad)


def test_the_counting_command_writes_its_tables(tmp_path):
    """`python -m experiments.structure_counts --classes 2T1R`: the row's numbers are the
    library's, every kept chain listed with its actuation."""
    import csv

    from experiments import structure_counts

    assert structure_counts.main(["--classes", "2T1R", "--out", str(tmp_path)]) == 0
    row = next(csv.DictReader(open(tmp_path / "counts.csv")))
    kept, _ = M.class_leg_chains("2T1R")
    assert int(row["chains"]) == len(kept)
    assert int(row["actuated_robots"]) == len(RB.robot_structures("2T1R", kept))
    listed = list(csv.DictReader(open(tmp_path / "chains_2T1R.csv")))
    assert [r["name"] for r in listed] == [C.chain_name(c) for c in kept]
    assert "| 2T1R | joints |" in (tmp_path / "counts.md").read_text()
