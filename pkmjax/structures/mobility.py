"""The degrees of freedom a leg chain gives its platform, checked numerically, and the leg
chains of a mobility class.

A leg of a parallel robot must let its end (the platform coupling point) follow the
class's motions: in a spatial class the end moves in every direction, so the velocity rows
J_v of the leg's Jacobian have rank 3; a leg with as many joints as the class has DoF moves
the platform by itself, so its twists are the class's motions (3T0R: no rotation, 3T1R: one
axis of rotation; the reference's end-effector codes 111000 and 111001); a planar leg
(2T1R) moves in one plane (every angular part along the plane's normal, every linear part
in the plane).  Longer legs are checked only for the translations, as in the reference
(its mask 111000): which rotations the legs together remove depends on the configurations
the assembled robot reaches (a Delta leg R-U-U has two pure translations at a random
configuration and three where its wrist axis is parallel to its crank), which is the
robot's mobility stage (:mod:`pkmjax.kinematics.mobility`).

The check evaluates the leg's geometric Jacobian J (6 x n, :func:`pkmjax.kinematics.legs.
geometric_jacobian_soa`, the kinematics' one definition) for random values of the free
entries and random joint values: many chains of one length in one batched call, as the
legs of one array.  At a generic configuration, with rank(.) the numerical rank
(singular values above ``tol`` times the largest):
  - rank J = n: no joint is redundant (n <= 6);
  - translations = rank J_v: the directions the end point moves in;
  - rotations = rank J_omega;
  - planar: rank J_omega = 1 and J_v orthogonal to that axis.
The largest values over ``samples`` random configurations count (a degenerate draw only
lowers a rank).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pkmjax.backend import precision
from pkmjax.kinematics import legs as KL
from pkmjax.kinematics.mobility import mobility_class
from pkmjax.structures import chains as C
from pkmjax.structures.types import ChainStructure, EnumerationRules

__all__ = ["LegMobility", "leg_mobility", "admits_class", "class_leg_chains", "RANK_TOL"]

RANK_TOL = {"float64": 1e-8, "float32": 1e-4}
"""Relative tolerance of the numerical ranks per precision (singular values below it times
the largest are zero): random generic values keep the nonzero ones far above it; float32's
is the reference toolbox's (about 1e-4)."""


class LegMobility(NamedTuple):
    """Numerical degrees of freedom of leg chains, one entry per chain (arrays (K,)).

    Attributes:
      rank: rank of the leg's geometric Jacobian (6 x n).
      rotations: rank of its angular rows.
      translations: rank of its velocity rows (the directions its end point moves in).
      planar: whether its twists are the motions of one plane.
    """
    rank: np.ndarray
    rotations: np.ndarray
    translations: np.ndarray
    planar: np.ndarray


def _values(chains, rng):
    """MDH arrays (K, n) with random generic free values: angles of 0.3-1.3 rad either way,
    lengths 0.2-1.0 either way."""
    K, n = len(chains), chains[0].n_joints
    cols = {c: np.zeros((K, n)) for c in ("alpha", "a", "theta", "d")}
    sign = lambda: rng.choice([-1.0, 1.0], size=(K, n))
    draws = {"alpha": sign() * rng.uniform(0.3, 1.3, (K, n)),
             "theta": sign() * rng.uniform(0.3, 1.3, (K, n)),
             "a": sign() * rng.uniform(0.2, 1.0, (K, n)),
             "d": sign() * rng.uniform(0.2, 1.0, (K, n))}
    for i, c in enumerate(chains):
        for j, js in enumerate(c.joints):
            for col in cols:
                v = getattr(js, col)
                cols[col][i, j] = draws[col][i, j] if v == "free" else (
                    np.pi / 2 if v == "90" else 0.0)
    pris = np.array([[js.type == "P" for js in c.joints] for c in chains], dtype=float)
    return cols, pris


@jax.jit
def _jacobians(alpha, a, theta, d, pris, q):
    """Geometric Jacobians (S, K, 6, n) of K chains at S configurations q (S, K, n)."""
    K, n = alpha.shape
    eye = jnp.eye(3, dtype=alpha.dtype)
    lp = KL.LegParams(
        ca=tuple(jnp.cos(alpha[:, j]) for j in range(n)),
        sa=tuple(jnp.sin(alpha[:, j]) for j in range(n)),
        a=tuple(a[:, j] for j in range(n)), theta=tuple(theta[:, j] for j in range(n)),
        d=tuple(d[:, j] for j in range(n)), offset=tuple(0 * a[:, j] for j in range(n)),
        prismatic=tuple(pris[:, j] for j in range(n)),
        base_pos=tuple(jnp.zeros(K, alpha.dtype) for _ in range(3)),
        base_rot=tuple(tuple(jnp.full(K, eye[r, c]) for c in range(3)) for r in range(3)))
    frames = KL.leg_frames_soa(lp, tuple(q[..., j] for j in range(n)))
    Jv, Jw = KL.geometric_jacobian_soa(lp, frames)
    cols = [jnp.stack([jnp.broadcast_to(c, q.shape[:-1]) for c in v + w], -1)
            for v, w in zip(Jv, Jw)]
    return jnp.stack(cols, -1)


def _rank(M, tol):
    s = np.linalg.svd(M, compute_uv=False)
    return (s > tol * np.maximum(s[..., :1], 1e-300)).sum(-1)


def leg_mobility(chains, samples: int = 3, seed: int = 0, tol: float | None = None) -> LegMobility:
    """The numerical degrees of freedom of leg chains of one length (module docstring).

    Args:
      chains: a sequence of K :class:`ChainStructure` with equal numbers of joints.
      samples: random configurations per chain.
      seed: of the random free values and joint values.
      tol: relative rank tolerance (default :data:`RANK_TOL` of the working precision,
        :func:`pkmjax.backend.precision.apply_default`).

    Returns:
      a :class:`LegMobility` of arrays (K,).
    """
    tol = RANK_TOL[precision.apply_default()] if tol is None else tol
    chains = list(chains)
    if not chains:
        raise ValueError("leg_mobility needs at least one chain")
    n = chains[0].n_joints
    if any(c.n_joints != n for c in chains):
        raise ValueError("leg_mobility takes chains of one length; group them by n_joints")
    rng = np.random.default_rng(seed)
    cols, pris = _values(chains, rng)
    K = len(chains)
    q = np.where(pris > 0, rng.uniform(0.3, 1.0, (samples, K, n)),
                 rng.uniform(-np.pi, np.pi, (samples, K, n)))
    J = np.asarray(_jacobians(*(jnp.asarray(cols[c]) for c in ("alpha", "a", "theta", "d")),
                              jnp.asarray(pris), jnp.asarray(q)))
    scale = np.maximum(np.abs(J).max(axis=(-2, -1), keepdims=True), 1e-300)
    J = J / scale
    rank = _rank(J, tol)
    rot = _rank(J[..., 3:, :], tol)
    trans = _rank(J[..., :3, :], tol)
    # planar: one rotation axis u, and every linear part orthogonal to it
    _, _, vt = np.linalg.svd(np.swapaxes(J[..., 3:, :], -1, -2))
    u = vt[..., 0, :]                                        # (S, K, 3) the angular axis
    off_plane = np.abs(np.einsum("skc,skcn->skn", u, J[..., :3, :])).max(-1)
    planar = (rot == 1) & (off_plane < 1e3 * tol)
    return LegMobility(rank=rank.max(0), rotations=rot.max(0),
                       translations=trans.max(0), planar=planar.all(0))


def admits_class(chain: ChainStructure, mob: LegMobility, i: int, cls: str) -> str | None:
    """Why chain ``i`` of ``mob`` cannot be a leg of class ``cls``, or None where it can:
    its joint count is the class's, it has full rank, and it spans the class's motions at
    its end (module docstring)."""
    c = mobility_class(cls)
    n = chain.n_joints
    lo, hi = c.joints
    if not lo <= n <= hi:
        return f"{n} joints ({c.name}: {lo} to {hi})"
    if mob.rank[i] < n:
        return f"rank {mob.rank[i]} < {n} joints (a redundant joint)"
    if c.name == "2T1R":
        return None if mob.planar[i] else "not planar"
    if mob.translations[i] < 3:
        return f"spans {mob.translations[i]} of 3 translations"
    if mob.rank[i] < c.dof:
        return f"rank {mob.rank[i]} < {c.dof} DoF of {c.name}"
    if n == c.dof and mob.rotations[i] != c.dof - 3 and c.name in ("3T0R", "3T1R"):
        return f"turns about {mob.rotations[i]} axes ({c.name} legs of {n} joints: {c.dof - 3})"
    return None


def class_leg_chains(cls: str, rules: EnumerationRules = EnumerationRules(), seed: int = 0):
    """The enumerated leg chains of a class that pass the numerical check.

    Args:
      cls: a mobility class name (:data:`pkmjax.kinematics.mobility.CLASSES`).
      rules: the enumeration's rules.
      seed: of the check's random values.

    Returns:
      (kept, rejected): a list of :class:`ChainStructure` and a dict reason -> count.
    """
    c = mobility_class(cls)
    kept, rejected = [], {}
    for n in range(c.joints[0], c.joints[1] + 1):
        chains = C.enumerate_chains(n, rules)
        mob = leg_mobility(chains, seed=seed)
        for i, ch in enumerate(chains):
            why = admits_class(ch, mob, i, c.name)
            if why is None:
                kept.append(ch)
            else:
                key = why.split(" (")[0] if "joints (" in why else why
                rejected[key] = rejected.get(key, 0) + 1
    return kept, rejected
