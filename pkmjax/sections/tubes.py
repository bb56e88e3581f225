"""Link cross-section design: tube diameters and walls chosen by gradients for a fixed motion.

The paper fixes every link's tube (26.7 x 1.67 mm aluminium, SCENARIO "Mass model") and
rejects designs whose stress exceeds the yield strength (stage 10, eq. 29-30).  Here the
tubes of every link class (e.g. each joint index of the legs, or all links) get their own
outer diameter D and wall t, and for a design whose motion is known the best tubes follow
from a small optimisation that needs no new inverse dynamics: a tube link's inertial
parameters are linear in its cross-section area A0 = pi (R^2 - r_i^2) and in
A0 s with s = R^2 + r_i^2 (:func:`pkmjax.model.mass.tube_inertia`),

    mass = rho L A0,   c = offset / 2,
    I_c = rho L A0 L^2/12 (1 - u u^T) + rho L A0 s ((1 - u u^T)/4 + u u^T / 2),

so by :mod:`pkmjax.dynamics.regressor` every quantity of the dynamics is

    y(D, t) = y_0 + sum_c A0_c Y_A,c + A0_c s_c Y_S,c                           (*)

with y_0 the platform's share.  :func:`section_model` computes y_0 and the 2 C columns of (*)
once per design (2 C + 1 evaluations of the inverse dynamics); :func:`section_values` then
gives the energy (eq. 20-21), the stress ratio (eq. 29-30, with each class's A0 and section
modulus W) and the moving mass for any tubes, and :func:`optimise_sections` minimises the
energy or the mass under the stress limit by a log-barrier method with batched line
searches in the box of admissible tubes.  All of it is pure and batched by ``vmap`` over designs.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from pkmjax.dynamics import regressor as RG
from pkmjax.dynamics import unified as D
from pkmjax.math import linalg
from pkmjax.model import mass as M
from pkmjax.model.robot import ParallelRobot
from pkmjax.sections.space import (  # noqa: F401  (part of this module's interface)
    SectionDesign,
    SectionSpace,
    joint_tubes,
    per_joint_classes,
    sections_from_unit,
    single_class,
    tube_properties,
    with_tubes,
)

__all__ = ["SectionDesign", "SectionSpace", "per_joint_classes", "single_class", "tube_properties",
           "class_section_model", "section_model_of",
           "sections_from_unit", "tube_directions", "SectionModel", "section_model",
           "SectionValues", "section_values", "SectionResult", "peak_samples", "at_samples",
           "optimise_sections",
           "joint_tubes", "with_tubes"]


def tube_directions(robot: ParallelRobot, space: SectionSpace, mm: M.MassModel = M.PUBLISHED):
    """The inertial-parameter directions of (*): (2 C, m, n, 10), rows 2c and 2c + 1 the
    links of class c per unit A0 and per unit A0 s (the platform's share is not in them)."""
    off = M.link_offsets(robot)  # (m, n, 3)
    L2 = jnp.sum(off**2, -1)
    L = jnp.sqrt(L2 + 1e-30) * (L2 > 0)
    u = off / jnp.where(L > 0, L, 1.0)[..., None]
    eye = jnp.eye(3, dtype=off.dtype)
    perp = eye - u[..., :, None] * u[..., None, :]
    rl = mm.density * L
    area = RG.origin_parameters(rl, off / 2, (rl * L2 / 12)[..., None, None] * perp)
    spread = RG.origin_parameters(jnp.zeros_like(rl), jnp.zeros_like(off),
                                  rl[..., None, None] * (perp / 4 + (eye - perp) / 2))
    cls = jnp.asarray(space.link_class)
    rows = []
    for c in range(space.n_classes):
        sel = (cls == c).astype(off.dtype)[None, :, None]
        rows += [area * sel, spread * sel]
    return jnp.stack(rows)


class SectionModel(NamedTuple):
    """(*) for one design along its motion: ``offset`` the platform's share and ``columns``
    (2 C, ...) the tubes' (:class:`~pkmjax.dynamics.regressor.LinearDynamics`); ``lengths`` (m, n)
    the tube lengths [m], ``plf_mass`` [kg] the moving mass that the tubes do not change
    (platform, payload, joint housings), ``dt`` [s] the sample time."""
    offset: RG.LinearDynamics
    columns: RG.LinearDynamics
    lengths: jax.Array
    plf_mass: jax.Array
    dt: jax.Array


def section_model(robot: ParallelRobot, motion: D.MotionSoA, kin: D.ConstraintFactors,
                  space: SectionSpace, dt, mm: M.MassModel = M.PUBLISHED) -> SectionModel:
    """:class:`SectionModel` of ``robot`` along ``motion`` (T samples) with the constraint
    factors ``kin`` of that motion."""
    return section_model_of(robot, lambda links, plf: RG.linear_dynamics(robot, motion, kin,
                                                                         links, plf),
                            space, dt, mm)


def class_section_model(robot: ParallelRobot, motion: tuple, cls, space: SectionSpace, dt,
                        mm: M.MassModel = M.PUBLISHED) -> SectionModel:
    """:class:`SectionModel` of a lower-mobility robot of class ``cls`` along motion = (q, qd,
    qdd (T, m, n), x, xd, xdd (T, 6)) (:func:`pkmjax.dynamics.regressor.class_linear_dynamics`)."""
    return section_model_of(robot, lambda links, plf: RG.class_linear_dynamics(
        robot, motion, cls, links, plf), space, dt, mm)


def section_model_of(robot: ParallelRobot, linear, space: SectionSpace, dt,
                     mm: M.MassModel = M.PUBLISHED) -> SectionModel:
    """:class:`SectionModel` from the robot's dynamics along its motion as a linear map of
    the inertial parameters, ``linear(links (m, n, 10), platform (10,))`` ->
    :class:`~pkmjax.dynamics.regressor.LinearDynamics`."""
    space.validate(robot.n_joints)
    links, plf = RG.robot_parameters(robot)
    housing = M.joint_housings(robot, mm)
    # the housings (spheres at the joint frames' origins) do not depend on the tubes
    housing = jnp.asarray(housing, plf.dtype)
    h_links = RG.origin_parameters(
        housing, jnp.zeros(links.shape[:-1] + (3,), plf.dtype),
        (0.4 * housing * mm.joint_radius**2)[..., None, None] * jnp.eye(3, dtype=plf.dtype))
    offset = linear(h_links, plf)
    dirs = tube_directions(robot, space, mm)
    cols = RG.columns_of(linear, robot, dirs, jnp.zeros(dirs.shape[:1] + plf.shape, plf.dtype))
    return SectionModel(offset, cols, M.tube_lengths(robot), robot.plf_mass + housing.sum(),
                        jnp.asarray(dt, plf.dtype))


class SectionValues(NamedTuple):
    """What a choice of tubes gives along the fixed motion: energy E_grid [J] (eq. 20-21),
    stress ratio (largest link stress over the stress limit, eq. 29-30; <= 1 is admissible),
    moving mass [kg], the largest stress per link (m, n) [Pa] and the stress ratio of each
    class's links (C,)."""
    energy: jax.Array
    stress_ratio: jax.Array
    mass: jax.Array
    stress: jax.Array
    class_ratio: jax.Array


def _dynamics_with(model: SectionModel, space: SectionSpace, sections):
    """(*) at tubes ``sections`` (C, 2): the dynamics and each joint index's A0 and W (n,)
    (broadcast over the legs)."""
    A0, W, s = tube_properties(sections[:, 0], sections[:, 1])
    y = RG.apply_columns(model.columns, jnp.stack([A0, A0 * s], -1).reshape(-1), model.offset)
    cls = jnp.asarray(space.link_class)
    return y, A0[cls], W[cls]


def section_values(model: SectionModel, space: SectionSpace, sections, yield_strength,
                   mm: M.MassModel = M.PUBLISHED) -> SectionValues:
    """:class:`SectionValues` of tubes ``sections`` (C, 2) = (D, t) [m] per class."""
    y, A_j, W_j = _dynamics_with(model, space, sections)
    cls = jnp.asarray(space.link_class)
    sigma = jnp.max(D.link_stress(y.joint_force, y.joint_moment, A_j, W_j), axis=0)  # (m, n)
    sigma = jnp.where(model.lengths > 0, sigma, 0.0)
    limit = yield_strength / space.safety_factor
    mass = mm.density * jnp.sum(model.lengths * A_j) + model.plf_mass
    onehot = (cls[:, None] == jnp.arange(space.n_classes)).astype(sigma.dtype)  # (n, C)
    class_ratio = jnp.max(sigma[..., None] * onehot, axis=(0, 1)) / limit
    return SectionValues(D.grid_energy(y.power, model.dt), jnp.max(sigma) / limit, mass, sigma,
                         class_ratio)


class SectionResult(NamedTuple):
    """The best admissible tubes found: sections (C, 2) = (D, t) [m], their
    :class:`SectionValues`, ``feasible`` (stress ratio <= 1 reached), the unit coordinates
    (C, 2) and the objective per step (steps,)."""
    sections: jax.Array
    values: SectionValues
    feasible: jax.Array
    unit: jax.Array
    history: jax.Array


def peak_samples(model: SectionModel, space: SectionSpace, sections, k: int):
    """Sample indices (3 k, m, n): per link, the k samples of its largest stress, force norm
    and moment norm with tubes ``sections`` (C, 2) [m].  A link's stress |f|/A0 + |m|/W
    is a positive combination of the two norms, so for any tube its peak lies where one of
    them is large; the forces change with the tubes' inertia too, hence the recomputation at
    the tubes of interest (:func:`optimise_sections`)."""
    y, A_j, W_j = _dynamics_with(model, space, sections)
    fn = jnp.sqrt(jnp.sum(y.joint_force**2, -1))  # (T, m, n)
    mn = jnp.sqrt(jnp.sum(y.joint_moment**2, -1))
    crit = jnp.stack([D.link_stress(y.joint_force, y.joint_moment, A_j, W_j), fn, mn])
    k = min(int(k), crit.shape[1])
    _, idx = jax.lax.top_k(jnp.moveaxis(crit, 1, -1), k)  # (3, m, n, k)
    return jnp.moveaxis(idx, -1, 1).reshape((3 * k,) + crit.shape[2:])


def at_samples(model: SectionModel, idx) -> SectionModel:
    """``model`` with each link's cut wrenches at its samples ``idx`` (K, m, n) only (the
    power, and so the energy, keeps every sample)."""
    def pick(Y, axis):
        i = jnp.expand_dims(idx, tuple(range(axis)))[..., None]
        return jnp.take_along_axis(Y, i, axis=axis)

    def reduce(ld, axis):
        return ld._replace(joint_force=pick(ld.joint_force, axis),
                           joint_moment=pick(ld.joint_moment, axis))
    return model._replace(offset=reduce(model.offset, 0), columns=reduce(model.columns, 1))


def optimise_sections(model: SectionModel, space: SectionSpace, yield_strength,
                      objective: str = "energy", steps: int = 60, barrier: float = 1e-2,
                      barrier_decay: float = 0.8, u0=None, mm: M.MassModel = M.PUBLISHED,
                      peaks: int | None = 8) -> SectionResult:
    """Minimise ``objective`` ('energy' or 'mass') over the tubes under the stress limit.

    A log-barrier method in the unit box of :func:`sections_from_unit`: every step tries
    damped Newton directions (Levenberg shifts 1e-6 .. 1e2 of the Hessian, coordinates held
    at an active bound) and the steepest descent, each at 12 step lengths 2^0 .. 2^-11 (all
    evaluated at once: each is a small product with the regressor columns), and moves to the
    best of them (or stays) by

        score(u) = objective(u) / objective(u0) - mu sum_c ln(1 - r_c(u))   (all r_c < 1)
        score(u) = 1e6 + stress ratio(u)                                    (otherwise)

    (r_c: the stress ratio of class c's links, one barrier each); mu shrinks by
    ``barrier_decay`` per step from ``barrier``.  The score never increases, so an
    infeasible start first descends the stress ratio, and once feasible the iterates stay
    feasible and approach the limit as mu falls (the barrier's gap to the constrained
    optimum is about mu in units of the start's objective).  Starts at u0 (C, 2) (default:
    the widest tube with the thickest wall, the strongest admissible one).

    The stress limit binds at a link's few peak samples, so with ``peaks`` = k the method
    runs twice on the cut wrenches of 3 k samples per link (:func:`peak_samples`): those of
    the start's tubes, then those and the ones of the first result's tubes (both runs from
    u0).  The energy always sums every sample, and the returned values are those of the
    whole motion; ``peaks`` None runs once on every sample.

    Returns:
      :class:`SectionResult`; with no feasible iterate, the one of the smallest stress ratio
      (``feasible`` False).
    """
    if objective not in ("energy", "mass"):
        raise ValueError(f"objective must be 'energy' or 'mass', got {objective!r}")
    if peaks is not None and not (isinstance(peaks, int) and peaks >= 1):
        raise ValueError(f"peaks must be None or an int >= 1, got {peaks!r}")
    dt = model.dt.dtype
    u0 = jnp.ones((space.n_classes, 2), dt) if u0 is None else jnp.asarray(u0, dt)
    run = lambda m: _barrier_method(m, space, yield_strength, objective, steps, barrier,
                                    barrier_decay, u0, mm)
    if peaks is None:
        u, hist = run(model)
    else:
        first = peak_samples(model, space, sections_from_unit(space, u0), peaks)
        u, _ = run(at_samples(model, first))
        both = jnp.concatenate(
            [first, peak_samples(model, space, sections_from_unit(space, u), peaks)])
        u, hist = run(at_samples(model, both))
    v = section_values(model, space, sections_from_unit(space, u), yield_strength, mm)
    return SectionResult(sections_from_unit(space, u), v, v.stress_ratio <= 1.0, u, hist)


def _barrier_method(model, space, yield_strength, objective, steps, barrier, barrier_decay,
                    u0, mm):
    """The iteration of :func:`optimise_sections`: (final unit tubes (C, 2), objective per
    step (steps,))."""
    C = space.n_classes
    dt = model.dt.dtype

    def values(u):
        return section_values(model, space, sections_from_unit(space, u), yield_strength, mm)

    def obj(v):
        return v.energy if objective == "energy" else v.mass

    ref = jnp.maximum(obj(values(u0)), 1e-12)

    def score(u, mu):
        v = values(u)
        feasible = v.stress_ratio < 1.0
        slack = jnp.where(feasible, 1.0 - v.class_ratio, 1.0)
        return jnp.where(feasible, obj(v) / ref - mu * jnp.sum(jnp.log(slack)),
                         1e6 + v.stress_ratio)

    lengths = 2.0 ** -jnp.arange(12, dtype=dt)
    damping = 10.0 ** jnp.arange(-6.0, 3.0, 2.0, dtype=dt)  # Levenberg shifts of the Hessian
    n = 2 * C

    def step(carry, _):
        u, mu = carry
        f = lambda x: score(x.reshape(C, 2), mu)
        x = u.reshape(-1)
        g = jax.grad(f)(x)
        H = jax.hessian(f)(x)
        # coordinates at a bound with the gradient pushing outwards stay there
        held = ((x <= 0.0) & (g > 0)) | ((x >= 1.0) & (g < 0))
        g = jnp.where(held, 0.0, g)
        keep = ~held[:, None] & ~held[None, :]
        H = jnp.where(keep, H, jnp.eye(n, dtype=dt))
        scale = jnp.maximum(jnp.max(jnp.abs(jnp.diag(H))), 1e-30)
        # one unrolled LU per shift (pkmjax.math.linalg: no LAPACK call, see pkmjax.math.singular)
        shifted = H[None] + (damping * scale)[:, None, None] * jnp.eye(n, dtype=dt)
        rows = tuple(tuple(shifted[:, i, j] for j in range(n)) for i in range(n))
        newton = jnp.stack(linalg.solve(rows, tuple(-g[i] + 0 * damping for i in range(n))),
                           -1)  # (5, n)
        steepest = -g / jnp.maximum(jnp.max(jnp.abs(g)), 1e-300)
        dirs = jnp.concatenate([newton, steepest[None]])
        dirs = jnp.where(jnp.isfinite(dirs), dirs, 0.0)
        trial = jnp.clip(x + lengths[:, None, None] * dirs[None], 0.0, 1.0).reshape(-1, n)
        cand = jnp.concatenate([x[None], trial])
        s = jax.vmap(f)(cand)
        s = jnp.where(jnp.isfinite(s), s, jnp.inf)
        u = cand[jnp.argmin(s)].reshape(C, 2)
        return (u, mu * barrier_decay), obj(values(u))

    (u, _), hist = jax.lax.scan(step, (u0, jnp.asarray(barrier, dt)), jnp.arange(steps))
    return u, hist
