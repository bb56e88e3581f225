"""Gradient refinement of valid designs (swarm optima) with optax, keeping them valid.

Each step, for a batch of B designs at once (one jitted call for the gradients, one for the
check):

1. gradient of the barrier objective at the current (valid) design u, through the IK by
   implicit differentiation (:mod:`pkmjax.synthesis.sensitivity`)::

       J(u) = E_grid(u) / E_scale - mu * sum_i ln(-g_i(u))

   with the constraint margins g_i < 0 (joint range, active joint velocity, condition
   number, stress);
2. an optax update (Adam by default) scaled by a per-design trust factor, projected onto the
   box [0, 1]^n;
3. the full hierarchical fitness of the proposal (corner IK with restarts, trajectory IK,
   every stage): the step is accepted only if the proposal is valid and has a lower fitness
   (= lower energy); otherwise the design, its IK branch and its optimiser state stay, and
   its trust factor halves (so the next try is a shorter step along the same direction).

Designs that are invalid at the start are returned unchanged.

A rejected step leaves a design, its branch and its optimiser state as they were, so the next
proposal needs the same gradient with only a halved trust factor: the refiner computes the
Jacobian (most of a step's cost) again only after a step that some design of the batch
accepted, which gives the same iterates as recomputing it every step.
"""
from __future__ import annotations

import functools
import time
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from pkmjax.backend.compile import jit
from pkmjax.synthesis.design import DesignSpace
from pkmjax.synthesis.fitness import check_space, make_design_evaluator
from pkmjax.synthesis.sensitivity import DesignMetrics, design_motion, margins, motion_metrics
from pkmjax.synthesis.settings import default_limits
from pkmjax.synthesis.types import VALID_BELOW, Diagnostics, FitnessSettings, Limits
from pkmjax.task.scenario import Scenario, get_scenario
from pkmjax.task.tasks import Task

__all__ = ["RefineState", "RefineResult", "barrier_objective", "make_refiner", "refine"]


class RefineState(NamedTuple):
    """Batch state (leading axis B)."""
    u: jax.Array  # (B, n)
    q: jax.Array  # (B, T, m, n) trajectory IK solution of u (its branch)
    fitness: jax.Array  # (B,)
    diag: Diagnostics
    opt_state: optax.OptState
    trust: jax.Array  # (B,) step scale in (0, 1]
    accepted: jax.Array  # (B,) accepted steps so far


class RefineResult(NamedTuple):
    u: np.ndarray  # (B, n) refined designs
    u_start: np.ndarray
    energy_start: np.ndarray  # (B,) E_grid of the start designs, J
    energy: np.ndarray  # (B,) after refinement
    valid_start: np.ndarray
    valid: np.ndarray
    fitness_start: np.ndarray
    fitness: np.ndarray
    diag: Diagnostics  # full diagnostics of the refined designs
    accepted: np.ndarray  # (B,) accepted steps
    history_energy: np.ndarray  # (steps + 1, B) energy of the current design after each step
    wall_s: float
    jacobians: int  # metrics Jacobians computed (1 + steps after which a design moved, at most)


def barrier_objective(metrics: DesignMetrics, energy_scale: float, mu: float):
    """E / E_scale - mu sum ln(-g) (the objective whose gradient the refiner follows): finite
    for feasible designs; an infeasible margin (which an accepted design never has) is
    floored so that its gradient still pushes back."""
    g = margins(metrics)
    return metrics.energy / energy_scale - mu * jnp.sum(jnp.log(jnp.maximum(-g, 1e-12)))


def make_refiner(space: DesignSpace, scenario: Scenario | str = "paper",
                 settings: FitnessSettings = FitnessSettings(),
                 optimizer: optax.GradientTransformation | None = None,
                 mu: float = 1e-3, newton_steps: int = 3):
    """Build ``refine(u0 (B, n), task, steps, limits=None, callback=None) -> RefineResult``
    for a design space (the paper robots: :func:`pkmjax.paper.design_space`).  The jitted pieces live in the returned
    closure, so calling it again
    (other designs, other tasks of the same shapes) does not recompile; refiners are shared
    per (design space, scenario, settings, optimizer, mu, newton_steps), so building the same
    refiner twice does not trace and compile its programs again either.

    optimizer: an optax transformation in the normalised design space (default
    ``optax.adam(0.01)``: about 1 % of each variable's range per step); mu: barrier weight."""
    sc = get_scenario(scenario)
    if settings.free_rotation is not None:
        raise ValueError("gradient refinement differentiates the fitness on one task shared "
                         "by the designs: it does not take a free tool rotation "
                         "(FitnessSettings.free_rotation); refine on the task as given")
    return _refiner(check_space(space), sc, settings, optimizer, float(mu),
                    int(newton_steps))


@functools.lru_cache(maxsize=32)
def _refiner(spec: DesignSpace, sc: Scenario, settings: FitnessSettings,
             optimizer: optax.GradientTransformation | None, mu: float, newton_steps: int):
    opt = optax.adam(0.01) if optimizer is None else optimizer
    evaluate = make_design_evaluator(spec, sc, settings)  # jitted inside, shared

    # Forward mode (n <= 19 tangents), compiled as two programs: kinematics (implicit IK,
    # qd, qdd) and dynamics + metrics.  One program for both made XLA's CPU compiler use
    # more than 17 GB; the halves compile separately in a fraction of that.
    basis = lambda u: jnp.eye(u.shape[-1], dtype=u.dtype)

    @jit
    def _motion_jvp(u, q, task):
        def one(ub, qb):
            f = lambda uu: design_motion(spec, uu, task, qb, newton_steps)
            return jax.vmap(lambda v: jax.jvp(f, (ub,), (v,)), out_axes=(None, 0))(basis(ub))
        return jax.vmap(one)(u, q)

    @jit
    def _metrics_jvp(motion, dmotion, task, lim):
        def one(mo, dmo):
            f = lambda m_: motion_metrics(m_, task, lim, spec.mass_model)
            return jax.vmap(lambda t: jax.jvp(f, (mo,), (t,)), out_axes=(None, 0))(dmo)
        return jax.vmap(one)(motion, dmotion)

    def metrics_jacobian(u, q, task, lim):
        """(DesignMetrics (B,), d[energy, margins]/du (B, 5, n)) at designs u (B, n) with
        joint trajectories q (B, T, m, n) on their branches.  Non-finite derivative entries
        (possible only at degenerate, invalid designs) are returned as 0."""
        motion, dmotion = _motion_jvp(u, q, task)
        dmotion = dmotion._replace(residual=jnp.zeros_like(dmotion.residual))
        m, dm = _metrics_jvp(motion, dmotion, task, lim)
        vec = lambda mm: jnp.concatenate([mm.energy[..., None], jnp.moveaxis(margins(mm), 0, -1)], -1)
        jac = jnp.swapaxes(vec(dm), -1, -2)  # (B, n, 5) -> (B, 5, n)
        return m, jnp.where(jnp.isfinite(jac), jac, 0.0)

    @jit
    def _step_direction(state: RefineState, m, jac):
        g_m = margins(m)  # (4, B)
        # gradient of the barrier objective by the chain rule: d(-mu ln(-g))/du = -mu g'/g
        w = -mu / jnp.minimum(g_m, -1e-12)
        g = jac[:, 0, :] / sc.energy_scale + jnp.einsum("kb,bkn->bn", w, jac[:, 1:, :])
        g = jnp.where(jnp.isfinite(g), g, 0.0)
        updates, opt_new = jax.vmap(opt.update)(g, state.opt_state, state.u)
        u_new = jnp.clip(state.u + state.trust[:, None] * updates, 0.0, 1.0)
        return u_new, opt_new

    @jit
    def decide(state: RefineState, u_new, opt_new, diag_new: Diagnostics, q_new):
        ok = (state.diag.stage == 0) & (diag_new.stage == 0) & (diag_new.fitness < state.fitness)
        sel = lambda a, b: jnp.where(ok.reshape(ok.shape + (1,) * (a.ndim - 1)), a, b)
        return RefineState(
            u=sel(u_new, state.u), q=sel(q_new, state.q),
            fitness=sel(diag_new.fitness, state.fitness),
            diag=jax.tree.map(sel, diag_new, state.diag),
            opt_state=jax.tree.map(sel, opt_new, state.opt_state),
            trust=jnp.where(ok, jnp.minimum(1.0, state.trust * 1.5), state.trust * 0.5),
            accepted=state.accepted + ok.astype(jnp.int32))

    def refine(u0, task: Task, steps: int, limits: Limits | None = None,
               callback: Callable[[int, RefineState], None] | None = None,
               reuse_jacobian: bool = True) -> RefineResult:
        """Refine designs u0 (B, n) (or (n,)) in the normalised design space on ``task`` for
        ``steps`` steps; ``callback(k, state)`` after each step.  ``reuse_jacobian=False``
        recomputes the Jacobian every step (the same iterates, slower; for checking)."""
        u0 = jnp.asarray(u0, dtype=jnp.result_type(float))
        if u0.ndim == 1:
            u0 = u0[None]
        if u0.ndim != 2 or u0.shape[-1] != len(spec.variables):
            raise ValueError(f"designs must have shape (B, {len(spec.variables)}) for robot "
                             f"{spec.name} ({spec.label}), got {tuple(u0.shape)}")
        if not bool(jnp.all(jnp.isfinite(u0))):
            raise ValueError("designs contain non-finite values")
        if int(steps) < 0:
            raise ValueError(f"steps must be >= 0, got {steps}")
        lim = default_limits() if limits is None else limits
        t0 = time.perf_counter()
        u0 = jnp.clip(u0, 0.0, 1.0)
        diag0, q0 = evaluate(u0, task, lim)
        state = RefineState(u0, q0, diag0.fitness, diag0, jax.vmap(opt.init)(u0),
                            jnp.ones(u0.shape[0], u0.dtype), jnp.zeros(u0.shape[0], jnp.int32))
        hist = [np.asarray(diag0.energy)]
        jac_at_state, n_jac = None, 0  # (metrics, Jacobian) at state.u, state.q
        for k in range(int(steps)):
            if jac_at_state is None:
                jac_at_state, n_jac = metrics_jacobian(state.u, state.q, task, lim), n_jac + 1
            u_new, opt_new = _step_direction(state, *jac_at_state)
            diag_new, q_new = evaluate(u_new, task, lim)
            accepted_before = state.accepted
            state = decide(state, u_new, opt_new, diag_new, q_new)
            if not reuse_jacobian or bool(jnp.any(state.accepted != accepted_before)):
                jac_at_state = None
            hist.append(np.asarray(state.diag.energy))
            if callback is not None:
                callback(k + 1, state)
        d = jax.tree.map(np.asarray, state.diag)
        return RefineResult(
            u=np.asarray(state.u), u_start=np.asarray(u0), energy_start=np.asarray(diag0.energy),
            energy=d.energy, valid_start=np.asarray(diag0.fitness) < VALID_BELOW,
            valid=d.fitness < VALID_BELOW, fitness_start=np.asarray(diag0.fitness),
            fitness=d.fitness, diag=d, accepted=np.asarray(state.accepted),
            history_energy=np.stack(hist), wall_s=time.perf_counter() - t0, jacobians=n_jac)

    refine.spec = spec
    refine.scenario = sc
    refine.evaluate = evaluate
    refine.metrics_jacobian = metrics_jacobian
    return refine


def refine(space: DesignSpace, u0, task: Task, steps: int = 20,
           scenario: Scenario | str = "paper",
           settings: FitnessSettings = FitnessSettings(), optimizer=None, mu: float = 1e-3,
           limits: Limits | None = None) -> RefineResult:
    """One-shot convenience around :func:`make_refiner` (the refiner is built once per
    settings and reused by later calls)."""
    return make_refiner(space, scenario, settings, optimizer, mu)(u0, task, steps, limits)
