"""Analytic multi-objective test problems on the unit box, in the form
:func:`pkmjax.optim.multiobjective.run_mo` takes, with their true fronts' hypervolumes.

ZDT1, ZDT2, ZDT4 and ZDT6 (Zitzler, Deb, Thiele 2000) and DTLZ1, DTLZ2 (Deb, Thiele,
Laumanns, Zitzler 2002) as pymoo defines them (``pymoo.problems.get_problem(name)``), each
variable mapped from [0, 1] to the problem's box.  ZDT4 (x2..x10 in [-5, 5], 21^9 local
fronts from Rastrigin's g), ZDT6 (a non-uniform density along a concave front) and DTLZ1
(11^5 local fronts) are multimodal.

Every problem's reference point is 1.1 times its true front's nadir point; the true
hypervolumes are integrated by hand:

- ZDT1, ZDT4 (f2 = 1 - sqrt(f1), f1 in [0, 1]): 0.1 + 2/3 + 0.11.
- ZDT2 (f2 = 1 - f1^2): 0.1 + 1/3 + 0.11.
- ZDT6 (f2 = 1 - f1^2 for f1 in [a, 1], a = 0.2807753191, the least f1 = 1 - exp(-4 x1)
  sin^6(6 pi x1)): int_a^1 (0.1 + f1^2) df1 + 0.11.
- DTLZ1 (the simplex sum f = 0.5, reference 0.55 each): 0.55^3 - 0.5^3 / 6.
- DTLZ2 (the unit sphere's octant, reference 1.1 each): 1.1^3 - pi / 6.
"""
from __future__ import annotations

import math
from typing import Callable, NamedTuple

import jax.numpy as jnp

__all__ = ["Problem", "PROBLEMS", "zdt1", "zdt2", "zdt4", "zdt6", "dtlz1", "dtlz2"]


def _ok(x):
    return jnp.zeros(x.shape[0], x.dtype)


def _zdt(f1, g, h):
    return jnp.stack([f1, g * h], 1)


def zdt1(x):
    f1 = x[:, 0]
    g = 1.0 + 9.0 * jnp.mean(x[:, 1:], axis=1)
    return _zdt(f1, g, 1.0 - jnp.sqrt(f1 / g)), _ok(x), None


def zdt2(x):
    f1 = x[:, 0]
    g = 1.0 + 9.0 * jnp.mean(x[:, 1:], axis=1)
    return _zdt(f1, g, 1.0 - (f1 / g) ** 2), _ok(x), None


def zdt4(x):
    f1, y = x[:, 0], 10.0 * x[:, 1:] - 5.0  # x2..xn in [-5, 5]
    g = 1.0 + 10.0 * y.shape[1] + jnp.sum(y * y - 10.0 * jnp.cos(4.0 * jnp.pi * y), axis=1)
    return _zdt(f1, g, 1.0 - jnp.sqrt(f1 / g)), _ok(x), None


def zdt6(x):
    f1 = 1.0 - jnp.exp(-4.0 * x[:, 0]) * jnp.sin(6.0 * jnp.pi * x[:, 0]) ** 6
    g = 1.0 + 9.0 * jnp.mean(x[:, 1:], axis=1) ** 0.25
    return _zdt(f1, g, 1.0 - (f1 / g) ** 2), _ok(x), None


def dtlz1(x):
    y = x[:, 2:] - 0.5
    g = 100.0 * (y.shape[1] + jnp.sum(y * y - jnp.cos(20.0 * jnp.pi * y), axis=1))
    a, b = x[:, 0], x[:, 1]
    f = 0.5 * (1.0 + g)[:, None] * jnp.stack([a * b, a * (1.0 - b), 1.0 - a], 1)
    return f, _ok(x), None


def dtlz2(x):
    g = jnp.sum((x[:, 2:] - 0.5) ** 2, axis=1)
    a, b = x[:, 0] * jnp.pi / 2, x[:, 1] * jnp.pi / 2
    f = (1.0 + g)[:, None] * jnp.stack([jnp.cos(a) * jnp.cos(b), jnp.cos(a) * jnp.sin(b),
                                        jnp.sin(a)], 1)
    return f, _ok(x), None


class Problem(NamedTuple):
    """fitness (run_mo's form), n_dims, n_objectives, reference_point, hv_true (the true
    front's hypervolume against it), pymoo (name and keyword arguments of pymoo's
    ``get_problem``)."""

    fitness: Callable
    n_dims: int
    n_objectives: int
    reference_point: tuple
    hv_true: float
    pymoo: tuple


_A6 = 0.2807753191
PROBLEMS = {
    "zdt1": Problem(zdt1, 30, 2, (1.1, 1.1), 0.1 + 2 / 3 + 0.11, ("zdt1", dict(n_var=30))),
    "zdt2": Problem(zdt2, 30, 2, (1.1, 1.1), 0.1 + 1 / 3 + 0.11, ("zdt2", dict(n_var=30))),
    "zdt4": Problem(zdt4, 10, 2, (1.1, 1.1), 0.1 + 2 / 3 + 0.11, ("zdt4", dict(n_var=10))),
    "zdt6": Problem(zdt6, 10, 2, (1.1, 1.1), 0.1 * (1 - _A6) + (1 - _A6**3) / 3 + 0.11,
                    ("zdt6", dict(n_var=10))),
    "dtlz1": Problem(dtlz1, 7, 3, (0.55,) * 3, 0.55**3 - 0.5**3 / 6,
                     ("dtlz1", dict(n_var=7, n_obj=3))),
    "dtlz2": Problem(dtlz2, 12, 3, (1.1,) * 3, 1.1**3 - math.pi / 6,
                     ("dtlz2", dict(n_var=12, n_obj=3))),
}
