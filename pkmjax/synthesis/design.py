"""Design spaces: a normalised design vector u in [0, 1]^n -> a :class:`ParallelRobot`.

A :class:`DesignSpace` fixes the structure of a parallel robot (leg chain, actuated joint,
couplings, number of legs, mass model, limits) and names the dimensions that the synthesis
varies, with their bounds.  Its variables, in order:

- ``p_scale`` (unless ``p_scale=None``): the length scale, bounds in units of the reference
  length Lref (the diagonal of the task's bounding box).  It multiplies every free DH length
  and the prismatic joint limits (paper Sec. 3.2);
- ``r_base``, ``r_plf``: the coupling radii, absolute (m);
- the base coupling's parameters (``base_pair`` relative to ``r_base``, ``alpha_pyr`` in
  rad), then the platform's (``plf_pair`` relative to ``r_plf``, ``plf_alpha`` in rad);
- the free MDH entries of the leg chain, named by column and joint number (1-based):
  ``alpha2``, ``a3``, ``theta1``, ``d4``.  Angles are absolute (rad); lengths (``a``, ``d``)
  are in units of p_scale (so in m where ``p_scale=None``).

Every leg uses the same chain with the same values.  :func:`DesignSpace.to_robot` is pure jnp
and vmappable; the paper's four robots are four instances (:mod:`pkmjax.paper`), and
:data:`pkmjax.synthesis.chains.LEG_CATALOGUE` holds ready chains with their usual free
entries (the paper's chains, 6-UPS, 6-RUS, 6-PUS, and lower-mobility legs with their class).
The space's ``mobility`` class (3T3R by default; 2T1R, 3T0R, 3T1R, 3T2R with one leg per
platform DoF) decides the fitness :class:`~pkmjax.synthesis.problem.Problem` evaluates it
with (:mod:`pkmjax.synthesis.fitness`, :mod:`pkmjax.synthesis.mobility`).

Example:
    >>> space = DesignSpace.create("RUS", base="G1", platform="P1", free=(
    ...     ("a2", -1, 1), ("d2", -1, 1), ("alpha2", -3.14, 3.14), ("a4", -1, 1), ("d4", -1, 1)),
    ...     reference_length=0.52, world_pos=(0.65, 0.35, -0.514))
    >>> robot = space.to_robot(jnp.full(space.n_dims, 0.5))
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from pkmjax.backend import precision
from pkmjax.backend.messages import suggest
from pkmjax.collision.capsules import CollisionModel, collision_model
from pkmjax.model import mass as M
from pkmjax.model import robot as R
from pkmjax.model.couplings import base_coupling, platform_coupling
from pkmjax.sections.tubes import SectionDesign, sections_from_unit, with_tubes
from pkmjax.synthesis.chains import DH_COLUMNS, LEG_CATALOGUE, LENGTH_COLUMNS, parse_entry
from pkmjax.synthesis.design_input import check_structure, free_variables, pair
from pkmjax.synthesis.types import RobotLimits

__all__ = ["DesignSpace"]

PI = np.pi


@dataclass(frozen=True)
class DesignSpace:
    """The structure of a parallel robot and the dimensions a synthesis varies (hashable, so
    it can be a static argument of ``jit``).  Build it with :meth:`create`.

    Attributes:
        name: short key (e.g. "III", "6-RUS").
        label: display name (e.g. "6-RRRS").
        chain: the leg chain; its MDH values are those of the fixed entries.
        actuated: actuated joint of every leg (0-based).
        free: ((entry, lo, hi), ...) free MDH entries (lengths in units of p_scale).
        base, platform: coupling types (:mod:`pkmjax.model.couplings`).
        r_base, r_plf: (lo, hi) coupling radii, m.
        base_parameters, platform_parameters: (lo, hi) of each coupling parameter.
        p_scale: (lo, hi) in units of ``reference_length``, or None (lengths in m, scale 1).
        reference_length: Lref, m.
        n_legs: m.
        mass_model: :class:`pkmjax.model.mass.MassModel` (tubes, platform disk, payload).
        world_pos: robot base frame in the world (m); gravity: (3,) m/s^2.
        prismatic_limits: (lo, hi) of prismatic joints, in units of Lref * p_scale.
        qd_max_revolute, qd_max_prismatic: speed limits of the actuated joints (rad/s,
            m/s; stage 7).
        range_revolute_active, range_revolute_passive: largest range of motion of the
            actuated and of the passive revolute joints along the trajectory (rad, up to
            2 pi; stage 6).
        collision: :class:`pkmjax.collision.capsules.CollisionModel` of the collision stages
            (self-collision, installation space, obstacles), or None: the published
            ladder without them.
        sections: :class:`pkmjax.sections.tubes.SectionDesign`: the link tubes chosen per
            design by the nested cross-section optimisation (mode 'nested') or as design
            variables D_<class>, wall_<class> (mode 'joint'), or None: the mass model's
            tube.
        mobility: the platform's mobility class (:data:`pkmjax.kinematics.mobility.CLASSES`):
            "3T3R" (six legs of six joints, the paper's fitness) or a lower class (2T1R,
            3T0R, 3T1R, 3T2R: one leg per platform DoF, the class's fitness,
            :mod:`pkmjax.synthesis.mobility`).
    """

    name: str
    label: str
    chain: R.LegChain
    actuated: int
    free: tuple
    base: str
    platform: str
    r_base: tuple
    r_plf: tuple
    base_parameters: tuple
    platform_parameters: tuple
    p_scale: tuple | None
    reference_length: float
    n_legs: int
    mass_model: M.MassModel
    world_pos: tuple
    gravity: tuple
    prismatic_limits: tuple
    qd_max_revolute: float
    qd_max_prismatic: float
    range_revolute_active: float = 1.5 * PI
    range_revolute_passive: float = 2 * PI
    collision: CollisionModel | None = None
    sections: SectionDesign | None = None
    mobility: str = "3T3R"

    @classmethod
    def create(cls, chain="RRRS", *, free=None, actuated=None, base=None, platform=None,
               r_base=(1.0, 2.0), r_plf=(0.3, 1.0), base_parameters=None,
               platform_parameters=None, p_scale=(1e-3, 3.0), reference_length=1.0,
               n_legs=None, mass_model=M.PUBLISHED, world_pos=(0.0, 0.0, 0.0),
               gravity=(0.0, 0.0, -9.81), prismatic_limits=(-0.5, 100.0),
               qd_max_revolute=8.0, qd_max_prismatic=5.0, range_revolute_active=1.5 * PI,
               range_revolute_passive=2 * PI, collision="default",
               sections=None, mobility=None, name=None, label=None):
        """A validated design space.

        Args:
            chain: a :data:`~pkmjax.synthesis.chains.LEG_CATALOGUE` key or a :class:`pkmjax.model.robot.LegChain`.
            free: free MDH entries as names (catalogue bounds: angles [-pi, pi], lengths
                [-1, 1] p_scale) or (name, lo, hi) triples; default: the catalogue's.
            actuated: actuated joint (0-based); default: the catalogue's, else 0.
            base, platform: coupling type names (:mod:`pkmjax.model.couplings`); default:
                the catalogue's, else G1 and P1.
            mobility: the mobility class; default: the catalogue's, else "3T3R".
            n_legs: default the class's (six for 3T3R).
            base_parameters, platform_parameters: bounds of the coupling parameters (in the
                order of the type's ``parameters``); default: the catalogue's.
            collision: a :class:`~pkmjax.collision.capsules.CollisionModel`, a dict of its fields,
                or None (no collision stages); default: self-collision checks with the
                tubes' radius, except for planar robots (2T1R: links in layers).
            Other arguments: see the class attributes.
        """
        precision.apply_default()
        if isinstance(chain, str):
            if chain not in LEG_CATALOGUE:
                raise ValueError("leg chain: " + suggest(chain, LEG_CATALOGUE)
                                 + " Or pass a pkmjax.model.robot.LegChain.")
            entry = LEG_CATALOGUE[chain]
            leg, default_free, default_act = entry.chain, entry.free, entry.actuated
            defaults = (entry.mobility, entry.base, entry.platform)
        elif isinstance(chain, R.LegChain):
            leg, default_free, default_act = chain, (), 0
            defaults = ("3T3R", "G1", "P1")
        else:
            raise TypeError(f"chain must be a catalogue name or a LegChain, got {chain!r}")
        mobility = defaults[0] if mobility is None else mobility
        base = defaults[1] if base is None else base
        platform = defaults[2] if platform is None else platform
        n = leg.n_joints
        act = default_act if actuated is None else actuated
        if not (isinstance(act, (int, np.integer)) and 0 <= act < n):
            raise ValueError(f"actuated joint {act!r} is out of range 0..{n - 1} "
                             f"(0-based index into the {n} joints {''.join(leg.joint_types)})")
        entries = free_variables(leg, default_free if free is None else free)
        bt, pt = base_coupling(base), platform_coupling(platform)

        def params(given, ctype, what):
            if given is None:
                return tuple(ctype.bounds)
            given = tuple(given)
            if len(given) != len(ctype.parameters):
                raise ValueError(f"{what} coupling {ctype.name} has {len(ctype.parameters)} "
                                 f"parameter(s) {ctype.parameters}; got {len(given)} bounds")
            return tuple(pair(b, f"{what} coupling {ctype.name} {p}")
                         for b, p in zip(given, ctype.parameters))

        mc, n_legs, collision = check_structure(leg, mobility, n_legs, base, platform,
                                                collision)
        for nm, v in (("qd_max_revolute", qd_max_revolute),
                      ("qd_max_prismatic", qd_max_prismatic)):
            if not (np.isfinite(float(v)) and float(v) > 0):
                raise ValueError(f"{nm} must be a positive speed, got {v!r}")
        for nm, v in (("range_revolute_active", range_revolute_active),
                      ("range_revolute_passive", range_revolute_passive)):
            if not (0 < float(v) <= 2 * PI):
                raise ValueError(f"{nm} must be in (0, 2 pi] rad, got {v!r}")
        lab = label or f"{n_legs}-{leg.name}"
        return cls(name=name or lab, label=lab, chain=leg, actuated=int(act),
                   free=tuple(entries), base=base, platform=platform,
                   r_base=pair(r_base, "r_base"), r_plf=pair(r_plf, "r_plf"),
                   base_parameters=params(base_parameters, bt, "base"),
                   platform_parameters=params(platform_parameters, pt, "platform"),
                   p_scale=None if p_scale is None else pair(p_scale, "p_scale"),
                   reference_length=float(reference_length), n_legs=int(n_legs),
                   mass_model=mass_model, world_pos=tuple(float(v) for v in world_pos),
                   gravity=tuple(float(v) for v in gravity),
                   prismatic_limits=pair(prismatic_limits, "prismatic_limits"),
                   qd_max_revolute=float(qd_max_revolute),
                   qd_max_prismatic=float(qd_max_prismatic),
                   range_revolute_active=float(range_revolute_active),
                   range_revolute_passive=float(range_revolute_passive),
                   collision=(None if collision is None else collision_model(
                       **(collision if isinstance(collision, dict) else collision._asdict()))),
                   sections=None if sections is None else sections.validate(n),
                   mobility=mc.name)

    def replace(self, **kw) -> "DesignSpace":
        return dataclasses.replace(self, **kw)

    @property
    def limits(self) -> RobotLimits:
        """The robot's own limits (speeds, joint ranges, the material's yield strength)."""
        return RobotLimits(self.qd_max_revolute, self.qd_max_prismatic,
                           self.range_revolute_active, self.range_revolute_passive,
                           self.mass_model.yield_strength)

    def with_limits(self, limits: RobotLimits) -> "DesignSpace":
        """This space with other robot limits; their values may be traced (inside ``jit``,
        where the space is a constant of the program and its limits are its arguments)."""
        return dataclasses.replace(
            self, qd_max_revolute=limits.qd_max_revolute,
            qd_max_prismatic=limits.qd_max_prismatic,
            range_revolute_active=limits.range_revolute_active,
            range_revolute_passive=limits.range_revolute_passive,
            mass_model=self.mass_model._replace(yield_strength=limits.yield_strength))

    def structure(self) -> "DesignSpace":
        """This space with its robot limits set to neutral values: the key of the compiled
        programs that take the limits as arguments (spaces that differ only in their
        limits share one program)."""
        return self.with_limits(RobotLimits(1.0, 1.0, 2 * PI, 2 * PI, 1.0))

    # -------------------------------------------------------------------- variables

    def _coupling_variables(self):
        """(name, kind, lo, hi) of the coupling variables after the radii."""
        out = []
        names = {"pair": "base_pair", "alpha_pyr": "alpha_pyr"}
        for p, (lo, hi) in zip(base_coupling(self.base).parameters, self.base_parameters):
            out.append((names[p], "base_" + p, lo, hi))
        names = {"pair": "plf_pair", "alpha_pyr": "plf_alpha"}
        for p, (lo, hi) in zip(platform_coupling(self.platform).parameters,
                               self.platform_parameters):
            out.append((names[p], "plf_" + p, lo, hi))
        return out

    def _table(self):
        """(name, lo, hi) of every variable in order (physical bounds before scaling)."""
        Lref = self.reference_length
        rows = []
        if self.p_scale is not None:
            rows.append(("p_scale", self.p_scale[0] * Lref, self.p_scale[1] * Lref))
        rows += [("r_base", *self.r_base), ("r_plf", *self.r_plf)]
        rows += [(nm, lo, hi) for nm, _, lo, hi in self._coupling_variables()]
        rows += list(self.free)
        if self.sections is not None and self.sections.mode == "joint":
            # the tubes as variables: outer diameter in m, the wall as the fraction of its
            # admissible range (pkmjax.sections.tubes.sections_from_unit)
            sp = self.sections.space
            for nm in sp.class_names:
                rows += [(f"D_{nm}", *sp.diameter), (f"wall_{nm}", 0.0, 1.0)]
        return rows

    @property
    def variables(self) -> tuple:
        """Names of the n design variables, in the order of u."""
        return tuple(r[0] for r in self._table())

    @property
    def n_dims(self) -> int:
        return len(self._table())

    @property
    def bounds(self):
        """(lo (n,), hi (n,)) numpy arrays of the unscaled physical values u maps to."""
        t = self._table()
        return np.array([r[1] for r in t]), np.array([r[2] for r in t])

    def physical(self, u) -> dict:
        """Normalised u (..., n) -> dict of physical values: lengths in m (free lengths times
        p_scale, pair distances times their radius), angles in rad."""
        u = jnp.asarray(u)
        if u.shape[-1] != self.n_dims:
            raise ValueError(f"design space {self.name} ({self.label}) has {self.n_dims} "
                             f"variables {self.variables}, got a vector of length {u.shape[-1]}")
        lo, hi = self.bounds
        v = lo + u * (hi - lo)
        raw = {name: v[..., i] for i, name in enumerate(self.variables)}
        out = dict(raw)
        scale = raw.get("p_scale")
        for nm, _, _ in self.free:
            if parse_entry(nm)[0] in LENGTH_COLUMNS and scale is not None:
                out[nm] = raw[nm] * scale
        for nm, radius in (("base_pair", "r_base"), ("plf_pair", "r_plf")):
            if nm in raw:
                out[nm] = raw[nm] * raw[radius]
        return out

    # -------------------------------------------------------------------- the robot

    def robot(self, phys: dict) -> R.ParallelRobot:
        """The robot of physical parameters ``phys`` (unbatched; vmap for a swarm)."""
        n, m = self.chain.n_joints, self.n_legs
        f = jnp.result_type(float)
        cols = []
        for col in DH_COLUMNS:
            default = getattr(self.chain, col)
            cols.append(jnp.asarray(jnp.stack(
                [phys[f"{col}{j + 1}"] + 0.0 if f"{col}{j + 1}" in phys
                 else jnp.asarray(default[j]) for j in range(n)]), dtype=f))
        al, a, th, d = cols
        bt, pt = base_coupling(self.base), platform_coupling(self.platform)
        bvals = [phys["base_pair"] if p == "pair" else phys["alpha_pyr"] for p in bt.parameters]
        pvals = [phys["plf_pair"] if p == "pair" else phys["plf_alpha"] for p in pt.parameters]
        base = bt.frames(phys["r_base"], *bvals, m=m)
        plf = pt.frames(phys["r_plf"], *pvals, m=m)
        Lref = self.reference_length
        pris = np.array([t == "P" for t in self.chain.joint_types], dtype=float)
        ps = jnp.asarray(phys.get("p_scale", 1.0))
        lo_p, hi_p = self.prismatic_limits
        q_min = (1 - pris) * (-PI) + pris * lo_p * Lref * ps
        q_max = (1 - pris) * PI + pris * hi_p * Lref * ps
        qd_max = (1 - pris) * self.qd_max_revolute + pris * self.qd_max_prismatic
        act = np.zeros(n)
        act[self.actuated] = 1.0
        range_max = act * self.range_revolute_active + (1 - act) * self.range_revolute_passive
        robot = R.make_robot(self.chain, base, plf, actuated=self.actuated,
                             world_pos=np.asarray(self.world_pos), gravity=self.gravity)
        tile = lambda v: jnp.broadcast_to(v, (m, n))
        robot = robot.replace(dh_alpha=tile(al), dh_a=tile(a), dh_d=tile(d), dh_theta=tile(th),
                              q_min=tile(q_min), q_max=tile(q_max),
                              qd_max=tile(jnp.asarray(qd_max)),
                              range_max=tile(jnp.asarray(range_max)))
        robot = M.with_mass_model(robot, phys["r_plf"], self.mass_model)
        tubes = self.tubes(phys)
        if tubes is None:
            return robot
        return with_tubes(robot, self.sections.space, tubes, self.mass_model)

    def tubes(self, phys: dict):
        """The tubes (C, 2) (outer diameter, wall; m) that the design variables ``phys``
        choose (joint cross-section design), else None."""
        if self.sections is None or self.sections.mode != "joint":
            return None
        sp = self.sections.space
        (d0, d1) = sp.diameter
        unit = jnp.stack([jnp.stack([(phys[f"D_{nm}"] - d0) / (d1 - d0), phys[f"wall_{nm}"]])
                          for nm in sp.class_names])
        return sections_from_unit(sp, unit)

    def to_robot(self, u) -> R.ParallelRobot:
        """The robot of normalised design u (n,): pure jnp, vmappable."""
        return self.robot(self.physical(u))

    def _unit(self, nm: str) -> tuple:
        """(unit of the bound, unit of the physical value) of variable ``nm``."""
        if nm in dict((e[0], 0) for e in self.free) and parse_entry(nm)[0] in LENGTH_COLUMNS \
                and self.p_scale is not None:
            return "x p_scale", "m"
        if nm.endswith("_pair"):
            return f"x {'r_base' if nm.startswith('base') else 'r_plf'}", "m"
        if nm.startswith(("alpha", "theta", "plf_alpha")):
            return "rad", "rad"
        if nm.startswith("wall_"):
            return "x admissible wall range", "-"
        return "m", "m"

    def physical_units(self) -> dict:
        """The unit of every value of :meth:`physical` (lengths and pair distances in m,
        angles in rad; the bounds of some are relative: :meth:`describe`)."""
        return {nm: self._unit(nm)[1] for nm in self.variables}

    def describe(self) -> str:
        """A table of the variables: name, bounds and their unit, and the unit of the
        physical value (:meth:`physical`, run records) where the bound is relative."""
        lines = [f"{self.label} ({self.mobility}): {self.n_legs} x "
                 f"{''.join(self.chain.joint_types)} (actuated joint {self.actuated + 1}), "
                 f"base {self.base}, platform {self.platform}; {self.n_dims} variables"]
        for nm, lo, hi in self._table():
            bound, value = self._unit(nm)
            note = f" (physical value in {value})" if bound.startswith("x ") else ""
            lines.append(f"  {nm:<10} [{lo:.4g}, {hi:.4g}] {bound}{note}")
        return "\n".join(lines)
