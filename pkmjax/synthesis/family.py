"""Structure as data: one design space, and so one compiled program, for every robot
structure of one mobility class and number of joints per leg.

A :class:`DesignSpace` fixes a structure (joint types, structural MDH values, couplings,
actuated joint) as constants of its program, so a structural sweep over hundreds of
structures would compile hundreds of programs.  A :class:`FamilySpace` takes the structure
as part of the design vector instead::

    u = [own (D,) | code (C,)]

- ``own``: the structure's own design vector (:attr:`DesignSpace.variables` of the
  structure's space, in its order), padded with zeros to the family's width D (the most
  variables any structure of the family has: p_scale, the radii, four coupling parameters,
  three free MDH entries per joint);
- ``code``: the :class:`StructureCode` flags (0 or 1) of the structure: its joint types,
  actuated joint, universal and spherical joints, which MDH entries are free and which of
  the fixed ones are right angles, and one-hot base and platform coupling types.

The robot of ``u`` is the one the structure's :class:`DesignSpace` builds from ``own``,
value for value (the same operations on the same numbers; the joint types enter through
:class:`~pkmjax.model.robot.JointMasks`, the couplings by exact selection), and its IK
restarts are seeded from ``own`` alone (:meth:`FamilySpace.seed_design`), so the family's
fitness equals the structure's own program's.  The optimisers see the code as fixed
columns: :meth:`FamilySpace.design` builds u from a structure's code and own design.

Every structure of a family has the catalogue's bounds (free angles in [-pi, pi], free
lengths in [-1, 1] p_scale, each coupling type's parameter bounds) and the family's shared
radii, scale and limits: a structure's own :class:`DesignSpace` with other bounds is
another program.

Encoding a structure (a leg chain's structural values, its couplings) is the structures
layer's (:func:`pkmjax.structures.family.structure_code`); this module only decodes.
Collision models and designed tubes need a structure's static bodies and are not offered.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from pkmjax.model import mass as M
from pkmjax.model import robot as R
from pkmjax.model.couplings import base_coupling, platform_coupling
from pkmjax.synthesis.chains import DH_COLUMNS, LENGTH_COLUMNS, free_entries
from pkmjax.synthesis.design import DesignSpace
from pkmjax.synthesis.types import RobotLimits

__all__ = ["StructureCode", "FamilySpace", "family_width"]

PI = np.pi
MAX_COUPLING_PARAMETERS = 2  # per coupling (G8, P4: pair distance and elevation)


class StructureCode(NamedTuple):
    """A structure as 0/1 flags (the code part of a :class:`FamilySpace` design vector).

    Attributes:
      prismatic, actuated, universal, spherical: (n,) per joint of the leg chain
        (:class:`~pkmjax.model.robot.JointMasks`).
      free: (4 n,) per MDH entry, joint-major (alpha, a, theta, d of joint 1, then joint
        2, ...): 1 where the entry is a design variable.
      right: (4 n,) 1 where a fixed angle entry is a right angle (else it is 0).
      base, platform: one-hot over the family's base and platform coupling types.
    """
    prismatic: object
    actuated: object
    universal: object
    spherical: object
    free: object
    right: object
    base: object
    platform: object


def family_width(n_joints: int, p_scale: bool = True) -> int:
    """The own-design width D of a family: p_scale (if any), the two radii, two parameters
    per coupling and three MDH entries per joint (alpha, a and d of a revolute joint, alpha,
    a and theta of a prismatic one)."""
    return int(p_scale) + 2 + 2 * MAX_COUPLING_PARAMETERS + 3 * n_joints


@dataclass(frozen=True)
class FamilySpace:
    """Every structure of one class and number of joints per leg as one design space
    (module docstring).  Hashable: the key of one compiled program per family.

    Attributes:
      template: a :class:`DesignSpace` holding the settings every structure shares (class,
        legs, radii and scale bounds, reference length, mass model, limits, world pose);
        its own chain and couplings are not used.
      base_types, platform_types: the coupling types the code's one-hots choose among.
      may_slide: (n,) bools: the joints that may be prismatic in some structure (the
        kernels leave the prismatic terms of the others out).
    """

    template: DesignSpace
    base_types: tuple
    platform_types: tuple
    may_slide: tuple

    @classmethod
    def create(cls, mobility: str, n_joints: int, base_types, platform_types,
               may_slide=None, **settings) -> "FamilySpace":
        """A family of ``mobility`` robots with ``n_joints`` joints per leg.

        Args:
          mobility: the class name.
          n_joints: joints per leg.
          base_types, platform_types: coupling type names (:mod:`pkmjax.model.couplings`).
          may_slide: (n,) bools, default all True.
          **settings: the shared :meth:`DesignSpace.create` settings (``r_base``,
            ``r_plf``, ``p_scale``, ``reference_length``, ``mass_model``, ``world_pos``,
            speed and range limits, ...); the structure's own keys (``free``,
            ``actuated``, ``base``, ``platform``) and collision models or designed tubes
            are refused.
        """
        own = {"free", "actuated", "base", "platform", "chain"}
        bad = sorted(own & set(settings))
        if bad:
            raise ValueError(f"a family's structures choose {bad} themselves")
        if settings.pop("collision", None) is not None or settings.get("sections"):
            raise ValueError("a structure family has no collision model or designed tubes "
                             "(their bodies are a structure's own): use the structure's "
                             "DesignSpace for those")
        base_types, platform_types = tuple(base_types), tuple(platform_types)
        for b in base_types:
            base_coupling(b)
        for p in platform_types:
            platform_coupling(p)
        if not base_types or not platform_types:
            raise ValueError("a family needs at least one base and one platform coupling type")
        n = int(n_joints)
        may_slide = (True,) * n if may_slide is None else tuple(bool(v) for v in may_slide)
        if len(may_slide) != n:
            raise ValueError(f"may_slide needs one entry per joint ({n}), got {len(may_slide)}")
        chain = R.LegChain("family", tuple("P" if s else "R" for s in may_slide),
                           (0.0,) * n, (0.0,) * n, (0.0,) * n, (0.0,) * n)
        template = DesignSpace.create(chain, free=(), actuated=0, base="G1", platform="P1",
                                      mobility=mobility, collision=None, **settings)
        label = f"{template.mobility} {n}-joint family"
        template = template.replace(name=label, label=label)
        return cls(template, base_types, platform_types, may_slide)

    # ------------------------------------------------------------ what a Problem reads
    name = property(lambda self: self.template.name)
    label = property(lambda self: self.template.label)
    mobility = property(lambda self: self.template.mobility)
    n_legs = property(lambda self: self.template.n_legs)
    mass_model = property(lambda self: self.template.mass_model)
    limits = property(lambda self: self.template.limits)
    collision = None
    sections = None

    @property
    def n_joints(self) -> int:
        return len(self.may_slide)

    @property
    def chain(self) -> R.LegChain:
        """The template's placeholder chain (its joint count and which joints may slide)."""
        return self.template.chain

    def with_limits(self, limits: RobotLimits) -> "FamilySpace":
        return dataclasses.replace(self, template=self.template.with_limits(limits))

    def structure(self) -> "FamilySpace":
        return dataclasses.replace(self, template=self.template.structure())

    @property
    def own_width(self) -> int:
        """D: the width of the own part of u."""
        return family_width(self.n_joints, self.template.p_scale is not None)

    @property
    def code_width(self) -> int:
        n = self.n_joints
        return 12 * n + len(self.base_types) + len(self.platform_types)

    @property
    def n_dims(self) -> int:
        return self.own_width + self.code_width

    @property
    def variables(self) -> tuple:
        n = self.n_joints
        code = ([f"prismatic{j + 1}" for j in range(n)] + [f"actuated{j + 1}" for j in range(n)]
                + [f"universal{j + 1}" for j in range(n)]
                + [f"spherical{j + 1}" for j in range(n)]
                + [f"free_{c}{j + 1}" for j in range(n) for c in DH_COLUMNS]
                + [f"right_{c}{j + 1}" for j in range(n) for c in DH_COLUMNS]
                + [f"base_{b}" for b in self.base_types]
                + [f"platform_{p}" for p in self.platform_types])
        return tuple(f"own{i + 1}" for i in range(self.own_width)) + tuple(code)

    # ------------------------------------------------------------ design vectors
    def own_size(self, code):
        """The number of variables (traced) of the structure of a code (C,): p_scale (if
        any), the two radii, its couplings' parameters, its free MDH entries."""
        c = self.decode(code)
        counts = lambda types, lookup: jnp.asarray([len(lookup(t).parameters) for t in types])
        return (int(self.template.p_scale is not None) + 2
                + jnp.sum(c.base * counts(self.base_types, base_coupling))
                + jnp.sum(c.platform * counts(self.platform_types, platform_coupling))
                + jnp.sum(c.free)).astype(jnp.int32)

    def seed_design(self, u):
        """The part of u (n_dims,) that seeds a design's IK restarts: its own design with the
        padding set to zero (zeros leave the design hash unchanged, so it equals the
        structure's own program's, whatever an optimiser wrote into the padding)."""
        own = u[..., :self.own_width]
        keep = jnp.arange(self.own_width) < self.own_size(u[..., self.own_width:])
        return jnp.where(keep, own, 0.0)

    def design(self, code, own):
        """The family design vector (..., n_dims) of a structure's code (C,) (or (..., C))
        and own normalised design (..., d) with d <= D (padded with zeros)."""
        own = jnp.asarray(own)
        d = own.shape[-1]
        if d > self.own_width:
            raise ValueError(f"an own design of {d} variables does not fit the family's "
                             f"{self.own_width}")
        code = jnp.asarray(code, own.dtype)
        if code.shape[-1] != self.code_width:
            raise ValueError(f"a structure code of this family has {self.code_width} "
                             f"entries, got {code.shape[-1]}")
        batch = own.shape[:-1]
        pad = jnp.zeros(batch + (self.own_width - d,), own.dtype)
        return jnp.concatenate([own, pad, jnp.broadcast_to(code, batch + code.shape[-1:])], -1)

    def decode(self, code) -> StructureCode:
        """The :class:`StructureCode` of a code vector (C,): flags as 0.0 / 1.0 (> 0.5)."""
        n, B = self.n_joints, len(self.base_types)
        flags = (jnp.asarray(code) > 0.5).astype(jnp.result_type(float))
        cuts = np.cumsum([n, n, n, n, 4 * n, 4 * n, B])
        parts = jnp.split(flags, cuts, axis=-1)
        return StructureCode(*parts)

    # ------------------------------------------------------------ the robot
    def physical(self, u) -> dict:
        """u (n_dims,) -> the physical values of the structure's variables: ``p_scale``,
        ``r_base``, ``r_plf`` (m), ``base_params``, ``platform_params`` (one (2,) row per
        coupling type of the family: its parameters, pair distances in m, angles in rad),
        ``dh`` (4, n) the leg's MDH table (alpha, a, theta, d; rad and m) and ``code``
        (:class:`StructureCode`).  Unbatched (vmap for a swarm)."""
        u = jnp.asarray(u)
        if u.shape != (self.n_dims,):
            raise ValueError(f"a design of {self.label} has shape ({self.n_dims},), got {u.shape}")
        own, c = u[:self.own_width], self.decode(u[self.own_width:])
        t = self.template
        Lref = t.reference_length
        val = lambda slot, lo, hi: lo + own[slot] * (hi - lo)
        out, k = {"code": c}, 0
        if t.p_scale is not None:
            out["p_scale"] = val(0, t.p_scale[0] * Lref, t.p_scale[1] * Lref)
            k = 1
        out["r_base"], out["r_plf"] = val(k, *t.r_base), val(k + 1, *t.r_plf)
        k += 2

        def params(types, lookup, first, radius):
            # each type's parameters from the slots after `first`, with its own bounds
            rows = []
            for name in types:
                ct = lookup(name)
                row = [val(first + i, lo, hi) * (out[radius] if p == "pair" else 1.0)
                       for i, (p, (lo, hi)) in enumerate(zip(ct.parameters, ct.bounds))]
                rows.append(jnp.stack(row + [jnp.zeros(())] * (2 - len(row))))
            counts = jnp.asarray([len(lookup(nm).parameters) for nm in types], own.dtype)
            return jnp.stack(rows), counts

        out["base_params"], nb = params(self.base_types, base_coupling, k, "r_base")
        nb = jnp.sum(c.base * nb)
        out["platform_params"], npl = params(self.platform_types, platform_coupling,
                                             k + nb.astype(jnp.int32), "r_plf")
        npl = jnp.sum(c.platform * npl)
        # the free MDH entries in order (joint-major), after the coupling parameters
        first = k + (nb + npl).astype(jnp.int32)
        slots = jnp.clip(first + jnp.cumsum(c.free).astype(jnp.int32) - 1, 0, self.own_width - 1)
        n = self.n_joints
        rows = []
        for e in range(4 * n):
            col = DH_COLUMNS[e % 4]
            (nm, lo, hi), = free_entries(f"{col}{e // 4 + 1}")
            v = val(slots[e], lo, hi)
            if col in LENGTH_COLUMNS and "p_scale" in out:
                v = v * out["p_scale"]
            fixed = jnp.where(c.right[e] > 0, PI / 2, 0.0) if col not in LENGTH_COLUMNS \
                else jnp.zeros(())
            rows.append(jnp.where(c.free[e] > 0, v + 0.0, fixed))
        out["dh"] = jnp.stack(rows).reshape(n, 4).T
        return out

    def robot(self, phys: dict) -> R.ParallelRobot:
        """The robot of :meth:`physical`'s values (unbatched): the structure's DesignSpace's
        robot, with its joint structure as :class:`~pkmjax.model.robot.JointMasks`."""
        t, c = self.template, phys["code"]
        n, m = self.n_joints, t.n_legs

        def pick(weights, frames):
            # exact selection (no arithmetic): the chosen type's frames, bit for bit
            out = frames[-1]
            for w, f in zip(weights[:-1][::-1], frames[:-1][::-1]):
                out = tuple(jnp.where(w > 0, a, b) for a, b in zip(f, out))
            return out

        base = pick(c.base, [base_coupling(b).frames(phys["r_base"], *p[:len(
            base_coupling(b).parameters)], m=m) for b, p in zip(self.base_types,
                                                                 phys["base_params"])])
        plf = pick(c.platform, [platform_coupling(q).frames(phys["r_plf"], *p[:len(
            platform_coupling(q).parameters)], m=m) for q, p in zip(self.platform_types,
                                                                    phys["platform_params"])])
        Lref = t.reference_length
        pris, act = c.prismatic, c.actuated
        ps = jnp.asarray(phys.get("p_scale", 1.0))
        lo_p, hi_p = t.prismatic_limits
        q_min = (1 - pris) * (-PI) + pris * lo_p * Lref * ps
        q_max = (1 - pris) * PI + pris * hi_p * Lref * ps
        qd_max = (1 - pris) * t.qd_max_revolute + pris * t.qd_max_prismatic
        range_max = act * t.range_revolute_active + (1 - act) * t.range_revolute_passive
        robot = R.make_robot(t.chain, base, plf, actuated=0, world_pos=np.asarray(t.world_pos),
                             gravity=t.gravity)
        tile = lambda v: jnp.broadcast_to(v, (m, n))
        al, a, th, d = phys["dh"]
        masks = R.JointMasks(*(tile(v) for v in (pris, act, c.universal, c.spherical)))
        robot = robot.replace(dh_alpha=tile(al), dh_a=tile(a), dh_d=tile(d), dh_theta=tile(th),
                              q_min=tile(q_min), q_max=tile(q_max), qd_max=tile(qd_max),
                              range_max=tile(range_max), actuated=None, joint_masks=masks)
        return M.with_mass_model(robot, phys["r_plf"], t.mass_model)

    def tubes(self, phys: dict):
        return None

    def to_robot(self, u) -> R.ParallelRobot:
        """The robot of the family design u (n_dims,): pure jnp, vmappable."""
        return self.robot(self.physical(u))

    def describe(self) -> str:
        return (f"{self.label}: own designs of up to {self.own_width} variables and a "
                f"structure code of {self.code_width} flags (base {', '.join(self.base_types)}; "
                f"platform {', '.join(self.platform_types)})")
