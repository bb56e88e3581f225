"""Derivatives of the best tubes: the inner optimum of :mod:`pkmjax.sections.tubes` as a
differentiable function of its section model and of the yield strength.

The barrier iterations of :func:`~pkmjax.sections.tubes.optimise_sections` choose among
candidate steps by ``argmin``, so differentiating through them gives zero; the optimum
itself is a smooth function of the data wherever its active set does not change.  At the
optimum u* (unit coordinates, :func:`~pkmjax.sections.tubes.sections_from_unit`) with the
coordinates at a bound held (set B) and the classes at the stress limit active (set A),
the Karush-Kuhn-Tucker conditions are

    grad_F f(u*, p) + sum_{a in A} lambda_a grad_F r_a(u*, p) = 0     (F: the free coordinates)
    r_a(u*, p) = 1                                                     (a in A)

(f the objective, r_c the stress ratio of class c, p the data: the section model and the
yield strength).  Their implicit derivative (:func:`optimal_sections`, a ``custom_jvp``)

    [ H_FF   G_AF^T ] [du_F ]      [ d/dp grad_F L . dp ]
    [ G_AF   0      ] [dlam ]  = - [ d/dp r_A . dp      ],   du_B = 0,

with L = f + lambda^T r_A, H its Hessian in u and G = d r_A / d u, is solved by the
unrolled LU of :mod:`pkmjax.math.linalg` (rows of fixed coordinates and inactive classes are
identity rows).  The multipliers come from least squares on the stationarity condition.
Everything is exact for the model's values; what it omits is a change of the active set
(a non-differentiable point).
"""
from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from pkmjax.math import linalg
from pkmjax.model import mass as M
from pkmjax.sections import tubes as CS

__all__ = ["optimal_sections", "nested_sections"]


def optimal_sections(model: CS.SectionModel, space: CS.SectionSpace, yield_strength,
                     objective: str = "energy", steps: int = 60, mm: M.MassModel = M.PUBLISHED,
                     peaks: int | None = 8, active_tol: float = 1e-4) -> CS.SectionResult:
    """:func:`~pkmjax.sections.tubes.optimise_sections` with derivatives: its unit
    coordinates, tubes and values carry the implicit derivative of the optimum (module doc)
    with respect to ``model`` and ``yield_strength`` (forward and reverse mode).

    Args:
      active_tol: a class is at the stress limit when its ratio exceeds 1 - active_tol (the
        barrier method ends a few 1e-6 below it).

    Returns:
      :class:`~pkmjax.sections.tubes.SectionResult` (``history`` is not differentiated).
    """
    ys = jnp.asarray(yield_strength, model.dt.dtype)
    stop = jax.lax.stop_gradient  # the iterations are not differentiated (see the module doc)
    res = CS.optimise_sections(stop(model), space, stop(ys), objective, steps=steps, mm=mm,
                               peaks=peaks)
    # the mass model is a static argument of the derivative rule: its yield strength, which
    # may be traced (it is ys here), stays out of it
    const = mm._replace(yield_strength=None)
    u = _optimal_unit(model, ys, res.unit, space, objective, const, float(active_tol))
    sections = CS.sections_from_unit(space, u)
    v = CS.section_values(model, space, sections, ys, mm)
    return CS.SectionResult(sections, v, v.stress_ratio <= 1.0, u, res.history)


def _values(x, model, ys, space, objective, mm):
    C = space.n_classes
    v = CS.section_values(model, space, CS.sections_from_unit(space, x.reshape(C, 2)), ys, mm)
    return (v.energy if objective == "energy" else v.mass), v.class_ratio


@partial(jax.custom_jvp, nondiff_argnums=(3, 4, 5, 6))
def _optimal_unit(model, ys, unit, space, objective, mm, active_tol):
    """The optimum's unit coordinates (C, 2): ``unit`` itself (found by the barrier method);
    the derivative is the JVP rule below."""
    return unit


@_optimal_unit.defjvp
def _optimal_unit_jvp(space, objective, mm, active_tol, primals, tangents):
    model, ys, unit = primals
    dmodel, dys, _ = tangents
    C = space.n_classes
    n = 2 * C
    dt = unit.dtype
    x = unit.reshape(-1)
    f = lambda x_, m_, y_: _values(x_, m_, y_, space, objective, mm)[0]
    r = lambda x_, m_, y_: _values(x_, m_, y_, space, objective, mm)[1]
    gf = jax.grad(f)(x, model, ys)  # (n,)
    G = jax.jacfwd(r)(x, model, ys)  # (C, n)
    ratio = r(x, model, ys)
    active = (ratio > 1.0 - active_tol).astype(dt)  # (C,)
    free = ((x > 0.0) & (x < 1.0)).astype(dt)  # (n,)
    # multipliers by least squares on the free coordinates: (G_F G_F^T) lam = -G_F gf_F
    GF = G * free[None, :] * active[:, None]
    N = GF @ GF.T
    N = N + jnp.diag(1.0 - active + 1e-12 * jnp.max(jnp.abs(jnp.diag(N))) * active)
    lam = _solve(N, -(GF @ (gf * free))) * active
    L = lambda x_, m_, y_: f(x_, m_, y_) + jnp.dot(lam, r(x_, m_, y_))
    gL = jax.grad(L)
    H = jax.hessian(L)(x, model, ys)
    # the data's tangent of the conditions
    _, dgL = jax.jvp(lambda m_, y_: gL(x, m_, y_), (model, ys), (dmodel, dys))
    _, dr = jax.jvp(lambda m_, y_: r(x, m_, y_), (model, ys), (dmodel, dys))
    K = jnp.zeros((n + C, n + C), dt)
    K = K.at[:n, :n].set(H * free[:, None] * free[None, :] + jnp.diag(1.0 - free))
    K = K.at[:n, n:].set((G * active[:, None] * free[None, :]).T)
    K = K.at[n:, :n].set(G * active[:, None] * free[None, :])
    # a tiny negative diagonal on the active rows keeps K regular when an active class's
    # ratio does not depend on any free coordinate (its multiplier is then undetermined)
    eps = 1e-12 * jnp.maximum(jnp.max(jnp.abs(H)), 1e-300)
    K = K.at[n:, n:].set(jnp.diag(1.0 - active - eps * active))
    K = jnp.where(jnp.all(jnp.isfinite(K)), K, jnp.eye(n + C, dtype=dt))
    # linear in the tangents (no tangent-dependent branch), so reverse mode transposes it
    rhs = -jnp.concatenate([dgL * free, dr * active])
    du = _solve(K, rhs)[:n] * free
    return unit, du.reshape(C, 2)

def _solve(A, b):
    """A^-1 b for a small dense A (k, k) by the unrolled LU (no LAPACK call)."""
    k = A.shape[0]
    rows = tuple(tuple(A[i, j] for j in range(k)) for i in range(k))
    return jnp.stack(linalg.solve(rows, tuple(b[i] for i in range(k))))


def nested_sections(model: CS.SectionModel, design: CS.SectionDesign, yield_strength,
                    mm: M.MassModel = M.PUBLISHED) -> CS.SectionResult:
    """The inner optimisation of the nested mode for one design along its motion; its tubes
    and values are differentiable in the design's motion and parameters
    (:func:`optimal_sections`).  model: the design's
    :class:`~pkmjax.sections.tubes.SectionModel` (:func:`~pkmjax.sections.tubes.section_model`,
    ``class_section_model``); yield_strength (Pa)."""
    return optimal_sections(model, design.space, yield_strength, design.objective,
                            steps=design.steps, mm=mm, peaks=design.peaks)
