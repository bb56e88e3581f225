"""Objectives of the synthesis and limits on their physical values.

Every objective is a physical quantity of an evaluated design, read from its
:class:`pkmjax.synthesis.fitness.Diagnostics` (one definition each, here), to be minimised:

  name              unit            value
  energy            J               E_grid, the grid energy of the trajectory (eq. 19-21)
  mass              kg              moving mass: leg links, platform and payload
  actuator_force    N or N m        largest |actuator force/torque| along the trajectory
  actuator_power    W               largest |mechanical power| of one drive
  active_velocity   m/s or rad/s    largest |velocity| of an actuated joint
  condition         -               largest condition number of J^-1 (eq. 6)
  stress_ratio      -               largest link stress / yield strength (eq. 29-30)
  chain_length      m               summed link lengths of a leg (the longest leg)
  joint_range       rad             largest range of a revolute joint along the trajectory
  collision_distance m              smallest gap between bodies (and to obstacles) along
                                    the trajectory, *maximised* (needs a collision model)

Its normalised value for the fitness is f_norm(value / scale) (eq. 23) in [0, 1)
(1 - f_norm(value / scale) for a maximised objective, :func:`normalised`); the
scalar objective of a single-objective run is the weighted mean of the normalised values
times 1e3 (the paper's objective band [0, 1e3)).  Every objective can also be a *limit* on
its physical value (e.g. ``mass <= 15``; for a maximised one a lower bound,
``collision_distance >= 0.01``): a masked stage right before the objective, in its
own band of [1e3, 1e4) (:func:`limit_band`).  Weights and limits are traced data
(:class:`pkmjax.synthesis.fitness.Limits` ``objective_weights``, ``objective_limits``), so changing
the objectives or the limits recompiles nothing: one program serves every choice.
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import jax.numpy as jnp
import numpy as np

from pkmjax.backend.messages import suggest
from pkmjax.synthesis.types import VALID_BELOW

__all__ = ["Objective", "OBJECTIVES", "objective", "objective_column", "objective_values", "objective_weights",
           "objective_limits", "limit_band", "normalised", "scalar_objective", "limit_stages"]


class Objective(NamedTuple):
    """Attributes: name, unit, scale (f_norm scale of the normalised value, in the unit),
    description, value(diag) -> physical value (...), maximise (larger is better)."""
    name: str
    unit: str
    scale: float
    description: str
    value: Callable
    maximise: bool = False


OBJECTIVES = {o.name: o for o in (
    Objective("energy", "J", 100.0, "grid energy of the trajectory (eq. 19-21)",
              lambda d: d.energy),
    Objective("mass", "kg", 10.0, "moving mass: leg links, platform, payload",
              lambda d: d.mass),
    Objective("actuator_force", "N or N m", 100.0, "largest |actuator force or torque|",
              lambda d: d.actuator_force),
    Objective("actuator_power", "W", 100.0, "largest |mechanical power| of one drive",
              lambda d: d.actuator_power),
    Objective("active_velocity", "m/s or rad/s", 1.0, "largest |velocity| of an actuated joint",
              lambda d: d.active_velocity),
    Objective("condition", "-", 100.0, "largest condition number of J^-1",
              lambda d: d.max_cond),
    Objective("stress_ratio", "-", 1.0, "largest link stress / yield strength",
              lambda d: d.stress_ratio),
    Objective("chain_length", "m", 1.0, "summed link lengths of the longest leg",
              lambda d: d.chain_length),
    Objective("joint_range", "rad", np.pi, "largest range of a revolute joint",
              lambda d: d.joint_range),
    Objective("collision_distance", "m", 0.05,
              "smallest gap between bodies along the trajectory (maximised)",
              lambda d: d.collision_distance, maximise=True),
)}


def f_norm(rho, scale=1.0):
    """Eq. (23): 2/pi atan(rho / scale), saturating in [0, 1) for rho >= 0; NaN -> 1-."""
    rho = jnp.asarray(rho, jnp.result_type(rho, float))
    info = jnp.finfo(rho.dtype)
    r = jnp.where(jnp.isfinite(rho), rho, info.max) / scale
    # clipping at 1e12 (float64; 8e5 in float32) keeps the value strictly below 1: atan of
    # anything larger rounds to pi/2 in that precision
    return 2.0 / jnp.pi * jnp.arctan(jnp.clip(r, 0.0, min(1e12, 0.1 / float(info.eps))))


def objective_column(name: str) -> str:
    """The column name of objective ``name``'s physical value in a results table: the name
    and its unit (``energy_J``, ``actuator_force_N_or_Nm``, ``condition``: no unit)."""
    unit = objective(name).unit
    if unit == "-":
        return name
    slug = unit.replace(" or ", "_or_").replace("/", "_").replace(" ", "")
    return f"{name}_{slug}"


def normalised(obj: Objective, value, scale=None):
    """The normalised value of an objective in [0, 1], smaller is better (eq. 23):
    f_norm(value / scale), or 1 - f_norm(value / scale) for a maximised objective (values
    <= 0 map to 1).  ``scale`` overrides the objective's."""
    s = obj.scale if scale is None else scale
    return 1.0 - f_norm(value, s) if obj.maximise else f_norm(value, s)


def objective(name: str) -> Objective:
    """The objective ``name``; a ValueError naming the known ones otherwise."""
    if name not in OBJECTIVES:
        raise ValueError("objective: " + suggest(name, OBJECTIVES))
    return OBJECTIVES[name]


def objective_values(diag, names=None) -> jnp.ndarray:
    """Physical values of the objectives ``names`` (default: all of :data:`OBJECTIVES`, in
    order), stacked on a last axis (..., k)."""
    names = tuple(OBJECTIVES) if names is None else names
    return jnp.stack([objective(n).value(diag) for n in names], -1)


def objective_weights(objectives="energy") -> np.ndarray:
    """(K,) weights over :data:`OBJECTIVES` from a name, a sequence of names (equal weights)
    or a dict name -> weight > 0; unknown names and bad weights raise a ValueError."""
    if isinstance(objectives, str):
        objectives = {objectives: 1.0}
    elif not isinstance(objectives, dict):
        objectives = {n: 1.0 for n in objectives}
    if not objectives:
        raise ValueError("objectives: give at least one (e.g. 'energy')")
    w = np.zeros(len(OBJECTIVES))
    names = list(OBJECTIVES)
    for n, v in objectives.items():
        objective(n)
        if not (isinstance(v, (int, float, np.number)) and not isinstance(v, bool)
                and np.isfinite(v) and v > 0):
            raise ValueError(f"objective {n!r}: weight must be a number > 0, got {v!r}")
        w[names.index(n)] = float(v)
    return w


def objective_limits(limits=None) -> np.ndarray:
    """(K,) largest allowed physical values over :data:`OBJECTIVES` (smallest for a
    maximised objective; inf: no limit) from a dict name -> value > 0 (physical units);
    unknown names and bad values raise."""
    out = np.full(len(OBJECTIVES), np.inf)
    names = list(OBJECTIVES)
    for n, v in dict(limits or {}).items():
        o = objective(n)
        if not (isinstance(v, (int, float, np.number)) and not isinstance(v, bool)
                and np.isfinite(v) and v > 0):
            raise ValueError(f"limit {n!r}: give a finite number > 0 (physical units, "
                             f"{o.unit}), got {v!r}")
        out[names.index(n)] = float(v)
    return out


def limit_band(i: int):
    """(lo, hi) fitness band of the limit stage of objective i (catalogue order): the decade
    [1e3, 1e4) split in K equal log-steps, the first objective highest."""
    K = len(OBJECTIVES)
    return 1e3 * 10 ** ((K - 1 - i) / K), 1e3 * 10 ** ((K - i) / K)


def scalar_objective(diag, weights, energy_scale=None):
    """() scalar objective in [0, 1e3): 1e3 times the weighted mean of the normalised values
    f_norm(value / scale) (eq. 23); ``weights`` (K,) traced, ``energy_scale`` overrides the
    energy's scale (the scenario's)."""
    total, terms = 0.0, []
    for i, obj in enumerate(OBJECTIVES.values()):
        s = energy_scale if obj.name == "energy" and energy_scale is not None else obj.scale
        terms.append(normalised(obj, obj.value(diag), s))
        total = total + weights[i] * terms[-1]
    # energy alone (the paper's objective) in the paper's form: XLA folds its constants
    # differently from the weighted mean's, 1 ulp apart, and the optimiser's comparisons
    # would see that
    energy_only = (weights[0] > 0) & jnp.all(weights[1:] == 0)
    return jnp.where(energy_only, VALID_BELOW * terms[0],
                     VALID_BELOW * (total / jnp.sum(weights)))


def limit_stages(diag, limits):
    """(flags, values) of the K limit stages (catalogue order); ``limits`` (K,) traced, inf
    where an objective is not limited.  Degree of violation value / limit - 1 (scale 1);
    for a maximised objective (a lower bound) (limit - value) / limit."""
    flags, values = [], []
    for i, obj in enumerate(OBJECTIVES.values()):
        lo, hi = limit_band(i)
        v, lim = obj.value(diag), limits[i]
        if obj.maximise:
            flags.append(jnp.isfinite(lim) & (v < lim))
            rho = (lim - v) / jnp.where(jnp.isfinite(lim), lim, 1.0)
        else:
            flags.append(v > lim)
            rho = v / lim - 1.0
        values.append(lo + (hi - lo) * f_norm(rho))
    return flags, values
