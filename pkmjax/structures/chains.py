"""Leg-chain structures: enumeration, the canonical form of a structure, names, and the
conversions to and from :class:`pkmjax.model.robot.LegChain`.

**What is enumerated.**  Serial chains of n revolute (R) and prismatic (P) joints whose MDH
entries take structural values (:mod:`pkmjax.structures.types`): alpha_j in {0, 90, free},
a_j and a revolute joint's d_j in {0, free}, a prismatic joint's theta_j in {0, 90, free}.
Universal and spherical joints are not separate types: they are revolute joints whose axes
meet at right angles (:func:`joint_kinds` finds them).

**Conventions** (what a parallel robot's couplings place, not the chain):
  - joint 1's axis is the base coupling frame's z axis: alpha_1 = a_1 = 0, and a revolute
    joint 1 has d_1 = 0 (a shift along that axis moves the base coupling point);
  - the platform coupling frame's place along and turn about the last axis are the
    coupling's: d_n = 0 for a revolute, theta_n = 0 for a prismatic last joint.

**Isomorphisms** (two tables, one mechanism; :func:`canonical` maps every table to the one
the enumeration keeps, and each rule is an identity of the transforms):
  - *parallel axes* (alpha_{j+1} = 0): the offset d_j along z_j is the same as one along
    z_{j+1}, so it is written at joint j+1 (d_{j+1}, or the variable of a prismatic joint
    j+1); after a prismatic joint j the offset d_{j+1} is that joint's variable;
  - *a prismatic axis has a direction, no place*: the common normal a_j before a prismatic
    joint j passes through the slide and merges into the next joint's a_{j+1} (theta_j =
    0) or, where alpha_{j+1} = 90, into d_{j+1} (theta_j = 90) or both (theta_j free);
  - *a slide along the next revolute axis* (alpha_{j+1} = a_{j+1} = 0 after a prismatic
    joint j, a cylindrical pair): the slide's turn theta_j is the next joint's variable.
Chains with two coaxial revolute joints (alpha_{j+1} = a_{j+1} = 0) lose a degree of
freedom and are left out; other losses of rank the numerical check of
:mod:`pkmjax.structures.mobility` finds.  Isomorphisms beyond these rules (e.g. through
the symmetry of a spherical joint) are not removed here.

**Names** (:func:`chain_name`, read back by :func:`parse_chain_name`): one token per joint,
joined by ``-``: the joint type, then for joints 2..n the axis relation to the previous
joint ``p`` (parallel), ``o`` (orthogonal) or ``x`` (skew, a free angle), ``a`` where the
axes are a free distance apart, ``d`` where a revolute joint has a free offset along its
axis, and for a prismatic joint its turn ``q`` (a quarter turn) or ``t`` (free).  The
Delta's leg is ``R-Rpa-Ro-Rpa-Ro``: a crank, a parallel elbow axis at the upper arm's
length, its perpendicular partner (a universal joint), and so on.  :func:`short_name` is
the joint kinds' letters (``RUU``).
"""
from __future__ import annotations

import itertools

import numpy as np

from pkmjax.model.robot import LegChain
from pkmjax.structures.types import (
    ANGLES,
    LENGTHS,
    ChainStructure,
    EnumerationRules,
    JointStructure,
)

__all__ = ["enumerate_chains", "canonical", "is_canonical", "generalises", "chain_name", "parse_chain_name",
           "short_name", "joint_kinds", "actuation_candidates", "free_entries", "leg_chain",
           "structure_of"]

_ALPHA_CODE = {"0": "p", "90": "o", "free": "x"}
_THETA_CODE = {"0": "", "90": "q", "free": "t"}


def _joint_choices(type_, first: bool, last: bool):
    """Every (alpha, a, theta, d) a joint of this type and place may take under the
    conventions (module docstring)."""
    alphas, lengths = (("0",), ("0",)) if first else (ANGLES, LENGTHS)
    if type_ == "P":
        return [JointStructure("P", al, a, th, "0")
                for al in alphas for a in lengths for th in (("0",) if last else ANGLES)]
    ds = ("0",) if first or last else LENGTHS
    return [JointStructure("R", al, a, "0", d) for al in alphas for a in lengths for d in ds]


def _pair_allowed(prev: JointStructure, nxt: JointStructure) -> bool:
    """Whether joint j (``prev``) and j+1 (``nxt``) are written as the isomorphism rules
    keep them (module docstring), and are not two coaxial revolute joints."""
    if nxt.alpha == "0":
        if prev.type == "R" and nxt.type == "R" and nxt.a == "0":
            return False                      # coaxial revolute joints
        if prev.type == "R" and prev.d == "free":
            return False                      # the offset belongs to joint j+1
        if prev.type == "P" and nxt.d == "free":
            return False                      # the offset is the slide's variable
    if prev.type == "P":
        if prev.a == "free" and (prev.theta == "0" or nxt.alpha == "90"):
            return False                      # the slide's normal merges into joint j+1
        if prev.theta != "0" and nxt.type == "R" and nxt.alpha == "0" and nxt.a == "0":
            return False                      # the slide's turn is joint j+1's variable
    return True


def enumerate_chains(n_joints: int, rules: EnumerationRules = EnumerationRules()):
    """Every leg-chain structure of ``n_joints`` joints, one per mechanism under the module's
    conventions and isomorphism rules, in a fixed order.

    Built joint by joint from the base; a chain is kept where it has at most
    ``rules.max_prismatic`` prismatic joints, at least one admissible actuated joint
    (:func:`actuation_candidates`) and its zero lengths where ``rules.zero_lengths`` allows
    them.  Whether the chain has the degrees of freedom a class
    needs is :func:`pkmjax.structures.mobility.leg_mobility`'s numerical check.

    Args:
      n_joints: joints per chain, 1 to 6.
      rules: what a chain may be (:class:`EnumerationRules`).

    Returns:
      a list of :class:`ChainStructure`.
    """
    if not 1 <= n_joints <= 6:
        raise ValueError(f"n_joints must be 1 to 6 (a leg of a parallel robot), got {n_joints}")
    if rules.zero_lengths not in ("joints", "all"):
        raise ValueError(f"zero_lengths must be 'joints' or 'all', got {rules.zero_lengths!r}")
    out = []
    for types in itertools.product("RP", repeat=n_joints):
        if types.count("P") > rules.max_prismatic:
            continue
        options = [_joint_choices(t, j == 0, j == n_joints - 1) for j, t in enumerate(types)]

        def extend(prefix, j):
            if j == n_joints:
                c = ChainStructure(tuple(prefix))
                if actuation_candidates(c, rules) and (rules.zero_lengths == "all"
                                                       or _zeros_in_joints(c)):
                    out.append(c)
                return
            for js in options[j]:
                if j == 0 or _pair_allowed(prefix[-1], js):
                    extend(prefix + [js], j + 1)

        extend([], 0)
    return out


def _zeros_in_joints(chain: ChainStructure) -> bool:
    """Whether every length of ``chain`` that is 0 by choice (free would be another
    canonical table) lies inside a universal or spherical joint: the common normal a_j or
    the offset d_j of a group's second or third axis (the reference's U: alpha 90, a = d
    = 0)."""
    kinds = joint_kinds(chain)
    for j, js in enumerate(chain.joints):
        in_group = kinds[j] in "US" and j > 0 and kinds[j - 1] == kinds[j]
        for col in ("a", "d") if js.type == "R" else ("a",):
            if getattr(js, col) != "0":
                continue
            freed = chain.joints[:j] + (js._replace(**{col: "free"}),) + chain.joints[j + 1:]
            if canonical(ChainStructure(freed)) != ChainStructure(freed):
                continue                          # a rule fixes this zero
            if not in_group:
                return False
    return True


def canonical(chain: ChainStructure) -> ChainStructure | None:
    """The table the enumeration keeps for the mechanism ``chain`` describes (the module's
    conventions and isomorphism rules applied until none changes it); None where two revolute
    joints are coaxial.  Takes any structural values, e.g. a free d_1 or alpha_1."""
    js = [list(j) for j in chain.joints]          # type, alpha, a, theta, d
    n = len(js)
    T, AL, A, TH, D = range(5)
    for j in js:
        if j[T] == "R":
            j[TH] = "0"                           # theta of a revolute joint is its variable
        else:
            j[D] = "0"                            # d of a prismatic joint is its variable
    changed = True
    while changed:
        before = [tuple(j) for j in js]
        js[0][AL] = js[0][A] = "0"
        if js[0][T] == "R":
            js[0][D] = "0"
        js[-1][D if js[-1][T] == "R" else TH] = "0"
        for k in range(n - 1):
            p, q = js[k], js[k + 1]
            if q[AL] == "0":
                if p[T] == "R" and q[T] == "R" and q[A] == "0":
                    return None
                if p[T] == "R" and p[D] == "free":
                    p[D] = "0"
                    if q[T] == "R":
                        q[D] = "free"
                if p[T] == "P" and q[T] == "R":
                    q[D] = "0"
            if p[T] == "P":
                if p[TH] != "0" and q[T] == "R" and q[AL] == "0" and q[A] == "0":
                    p[TH] = "0"
                if p[A] == "free":
                    if p[TH] == "0":
                        p[A], q[A] = "0", "free"
                    elif q[AL] == "90":
                        p[A] = "0"
                        if q[T] == "R":
                            q[D] = "free"
                        if p[TH] == "free":
                            q[A] = "free"
        changed = [tuple(j) for j in js] != before
    return ChainStructure(tuple(JointStructure(*j) for j in js))


def generalises(general: ChainStructure, special: ChainStructure) -> bool:
    """Whether ``special`` is a special case of ``general``: the same joint types, and every
    entry equal or free in ``general`` (a variant, as the reference's S6RRRRRR10V3 is of
    S6RRRRRR10)."""
    return general.types == special.types and all(
        g == "free" or g == v for gj, sj in zip(general.joints, special.joints)
        for g, v in zip(gj[1:], sj[1:]))


def is_canonical(chain: ChainStructure) -> bool:
    """Whether ``chain`` is the table :func:`canonical` keeps for its mechanism."""
    return canonical(chain) == chain


def joint_kinds(chain: ChainStructure) -> str:
    """One letter per joint (:data:`pkmjax.model.robot.JOINT_KINDS`): ``S`` for three
    revolute joints whose axes meet in one point at right angles (alpha 90, a 0 for the
    second and third, d 0 for the second), ``U`` for two that meet at a right angle,
    ``R`` and ``P`` otherwise; groups are taken from the base, a spherical one first."""
    js, n, out, k = chain.joints, chain.n_joints, [], 0

    def meets(i):  # joint i's axis meets joint i-1's at a right angle
        return js[i].type == "R" and js[i].alpha == "90" and js[i].a == "0"

    while k < n:
        if js[k].type == "P":
            out.append("P")
            k += 1
        elif k + 2 < n and meets(k + 1) and meets(k + 2) and js[k + 1].d == "0":
            out += "SSS"
            k += 3
        elif k + 1 < n and meets(k + 1):
            out += "UU"
            k += 2
        else:
            out.append("R")
            k += 1
    return "".join(out)


def short_name(chain: ChainStructure) -> str:
    """The joint kinds' letters, a group once: ``RUS``, ``UPS``, ``RUU``."""
    kinds, out, k = joint_kinds(chain), [], 0
    while k < len(kinds):
        out.append(kinds[k])
        k += {"U": 2, "S": 3}.get(kinds[k], 1)
    return "".join(out)


def chain_name(chain: ChainStructure) -> str:
    """The readable, reversible name of a structure (module docstring), e.g. ``R-Ro-Po-Ro-Ro-Ro``."""
    tokens = []
    for k, j in enumerate(chain.joints):
        t = j.type
        if k > 0:
            t += _ALPHA_CODE[j.alpha] + ("a" if j.a == "free" else "")
        if j.type == "R" and j.d == "free":
            t += "d"
        if j.type == "P":
            t += _THETA_CODE[j.theta]
        tokens.append(t)
    return "-".join(tokens)


def parse_chain_name(name: str) -> ChainStructure:
    """The structure a :func:`chain_name` names; a ValueError naming the grammar otherwise."""
    alpha_of = {v: k for k, v in _ALPHA_CODE.items()}
    theta_of = {v: k for k, v in _THETA_CODE.items() if v}
    joints = []
    for k, tok in enumerate(name.split("-")):
        bad = ValueError(f"leg-chain name {name!r}, token {tok!r}: expected R or P, then "
                         "(joints 2..n) p, o or x, an optional a, then d (R) or q/t (P)")
        if not tok or tok[0] not in "RP":
            raise bad
        rest, al, a, th, d = tok[1:], "0", "0", "0", "0"
        if k > 0:
            if not rest or rest[0] not in alpha_of:
                raise bad
            al, rest = alpha_of[rest[0]], rest[1:]
            if rest.startswith("a"):
                a, rest = "free", rest[1:]
        if tok[0] == "R" and rest == "d":
            d, rest = "free", ""
        elif tok[0] == "P" and rest in theta_of:
            th, rest = theta_of[rest], ""
        if rest:
            raise bad
        joints.append(JointStructure(tok[0], al, a, th, d))
    return ChainStructure(tuple(joints))


def actuation_candidates(chain: ChainStructure, rules: EnumerationRules = EnumerationRules()):
    """The 0-based joints that may carry the chain's drive (:class:`EnumerationRules`): its
    prismatic joint where it has one, within the first ``prismatic_within`` joints; else the
    revolute joints among the first ``revolute_within`` that are not part of a universal or
    spherical joint."""
    types, kinds = chain.types, joint_kinds(chain)
    if "P" in types:
        k = types.index("P")
        return (k,) if k < rules.prismatic_within else ()
    return tuple(k for k in range(min(rules.revolute_within, chain.n_joints)) if kinds[k] == "R")


def free_entries(chain: ChainStructure):
    """The MDH entries a design of this structure chooses, by the names design spaces take
    (``"alpha3"``, ``"a2"``, ``"theta1"``, ``"d4"``; 1-based joints)."""
    out = []
    for k, j in enumerate(chain.joints, start=1):
        for col in ("alpha", "a", "theta", "d"):
            if getattr(j, col) == "free":
                out.append(f"{col}{k}")
    return tuple(out)


def leg_chain(chain: ChainStructure, values: dict | None = None, kinds: bool = True) -> LegChain:
    """A :class:`LegChain` of the structure: 0 and 90 as such (rad), each free entry from
    ``values`` (name -> value, :func:`free_entries`' names, m or rad).

    Args:
      chain: the structure.
      values: every free entry's value; a ValueError names the missing ones.
      kinds: mark universal and spherical joints (:func:`joint_kinds`), so the mass model
        puts their housings on them.
    """
    values = dict(values or {})
    missing = [e for e in free_entries(chain) if e not in values]
    if missing:
        raise ValueError(f"leg chain {chain_name(chain)}: no value for the free entries {missing}")
    cols = {c: [] for c in ("alpha", "a", "theta", "d")}
    for k, j in enumerate(chain.joints, start=1):
        for c in cols:
            v = getattr(j, c)
            cols[c].append(float(values[f"{c}{k}"]) if v == "free" else
                           (np.pi / 2 if v == "90" else 0.0))
    return LegChain(chain_name(chain), tuple(chain.types), tuple(cols["alpha"]), tuple(cols["a"]),
                    tuple(cols["theta"]), tuple(cols["d"]),
                    kinds=joint_kinds(chain) if kinds else None)


def _angle_value(v: float, tol: float) -> str:
    s, c = abs(np.sin(v)), abs(np.cos(v))
    return "0" if s < tol else ("90" if c < tol else "free")


def structure_of(chain: LegChain, free=(), tol: float = 1e-9) -> ChainStructure | None:
    """The canonical structure of a leg chain with numeric MDH values: an entry in ``free``
    (names as :func:`free_entries`') or a value that is neither 0 nor a right angle (angles)
    or nonzero (lengths) is free.  None where two revolute joints are coaxial.

    Args:
      chain: a :class:`LegChain`.
      free: the design space's free entries (names or (name, lo, hi) tuples).
      tol: what counts as zero.
    """
    free = {f if isinstance(f, str) else f[0] for f in free}
    joints = []
    for k, t in enumerate(chain.joint_types, start=1):
        e = {}
        for c in ("alpha", "theta"):
            e[c] = "free" if f"{c}{k}" in free else _angle_value(getattr(chain, c)[k - 1], tol)
        for c in ("a", "d"):
            e[c] = "free" if f"{c}{k}" in free or abs(getattr(chain, c)[k - 1]) > tol else "0"
        joints.append(JointStructure(t, e["alpha"], e["a"], e["theta"], e["d"]))
    return canonical(ChainStructure(tuple(joints)))
