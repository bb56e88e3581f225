"""Base and platform couplings: where the legs start (frames A_i) and end (points B_i).

Every coupling is a pure jnp function of its parameters returning ``(pos (m, 3), rot (m, 3,
3))`` in the robot base frame 0 (base) or the platform frame P (platform), so it runs inside
a vmapped design mapping.  The types follow the families of the reference toolbox (Schappler
et al.): the coupling points lie on a circle (``circular``) or in pairs on a circle
(``pairwise``), and the first joint axis (the z axis of A_i) is vertical, tangential,
radial or tilted towards the centre (``conical``, by the elevation ``alpha_pyr``):

  base  G1 circle, vertical       G2 circle, tangential     G3 circle, radial
        G4 circle, conical        G5 pairs, vertical        G6 pairs, tangential
        G7 pairs, radial          G8 pairs, conical (pyramid; the paper's robots I, II)
        G9 circle, all first axes parallel in the base plane (along the base's y axis)
  platform  P1 circle             P2 circle, conical        P3 pairs     P4 pairs, conical
            P5 circle, tangential P6 circle, radial         P8 circle, all axes parallel
                                                               in the platform plane (x_P)

G1-G9 carry the reference's numbers.  The platform types P1-P4 are numbered by pkmjax
(circle and pairs, with frames like the platform's or conical); P5, P6 and P8 are the
reference's platform methods 2, 3 and 8 (circle with tangential and radial last axes, all
last axes parallel in the platform plane), which lower-mobility legs need:
a Delta's leg keeps its crank's tangential direction up to the platform (G2 with P5), a
5-RPUR's legs end on parallel axes (G9 with P8).

Angles: leg i of a circle sits at beta_i = 2 pi (i - 1) / m; pair k of a pairwise coupling
at gamma_k = 2 pi (k - 1) / (m / 2), its legs 2k-1, 2k at -d_pair / 2, +d_pair / 2 along
the tangent.  Every base frame is rotz(pi/2 + angle) (x tangential, y pointing inwards)
followed by the axis turn of its type: none (vertical), roty(pi/2) (z tangential),
rotx(-pi/2) (z radial, pointing inwards), rotx(-alpha_pyr) (conical; alpha_pyr = 0 is
vertical, pi/2 radial); G9's frames are all alike: z along the base's y axis, x along
its z axis.  Platform frames of P1 and P3 are oriented like P; P2 and P4 are
turned like a conical base (the first axis of a spherical coupling joint then points to the
platform centre); P5 and P6 are turned like G2 and G3 (z tangential, z radial inwards);
P8's frames are all alike: z along the platform's x axis, x along its y axis.

:data:`BASE_COUPLINGS` and :data:`PLATFORM_COUPLINGS` list each type with its parameters:
the radius (absolute, m), a pair distance (relative to the radius) and the elevation (rad).
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import jax.numpy as jnp
import numpy as np

from pkmjax.backend.messages import suggest
from pkmjax.math.rotations import rotx, roty, rotz

__all__ = [
    "base_circular", "base_pairwise_pyramid", "platform_circular", "platform_pairwise",
    "base_coupling", "platform_coupling", "CouplingType", "BASE_COUPLINGS",
    "PLATFORM_COUPLINGS", "PAIRWISE",
]

PI = np.pi


def _circle(r, m):
    beta = 2 * jnp.pi * jnp.arange(m) / m
    r = jnp.asarray(r)
    pos = jnp.stack([r * jnp.cos(beta), r * jnp.sin(beta), jnp.zeros_like(beta) * r], -1)
    return pos, beta


def _pairwise_points(r, d_pair, n_pairs):
    """Pair midpoints on a circle of radius r at 2 pi (k-1)/n_pairs, the two points of pair k at
    -d_pair/2 (leg 2k-1) and +d_pair/2 (leg 2k) tangentially.  Returns (pos, gamma)."""
    gamma = jnp.repeat(2 * jnp.pi * jnp.arange(n_pairs) / n_pairs, 2)
    sign = jnp.tile(jnp.array([-1.0, 1.0]), n_pairs)
    r, dp = jnp.asarray(r), jnp.asarray(d_pair)
    radial = jnp.stack([jnp.cos(gamma), jnp.sin(gamma), 0 * gamma], -1)
    tangent = jnp.stack([-jnp.sin(gamma), jnp.cos(gamma), 0 * gamma], -1)
    return r * radial + (sign * dp / 2)[:, None] * tangent, gamma


def _turn(angle, axis: str, alpha_pyr=None):
    """rotz(pi/2 + angle) followed by the axis turn of the coupling type."""
    R = rotz(jnp.pi / 2 + angle)
    if axis == "vertical":
        return R
    if axis == "tangential":
        return R @ roty(jnp.full_like(angle, jnp.pi / 2))
    if axis == "radial":
        return R @ rotx(jnp.full_like(angle, -jnp.pi / 2))
    return R @ rotx(-jnp.asarray(alpha_pyr) * jnp.ones_like(angle))  # conical


def base_circular(r_base, m: int = 6):
    """G1: A_i on a circle of radius r_base at beta_i = 2 pi (i-1)/m, first joint axis vertical.

    Returns (pos (m, 3), rot (m, 3, 3))."""
    pos, beta = _circle(r_base, m)
    return pos, rotz(jnp.pi / 2 + beta)


def base_pairwise_pyramid(r_base, d_pair, alpha_pyr, n_pairs: int = 3):
    """G8: pair midpoints on the circle at 2 pi (k-1)/n_pairs, legs at -+d_pair/2 tangentially,
    orientation rotz(pi/2 + gamma_k) rotx(-alpha_pyr) (first joint axes tilted).

    ``d_pair`` is the absolute pair distance.  Returns (pos (2 n_pairs, 3), rot)."""
    pos, gamma = _pairwise_points(r_base, d_pair, n_pairs)
    rot = rotz(jnp.pi / 2 + gamma) @ rotx(-jnp.asarray(alpha_pyr) * jnp.ones_like(gamma))
    return pos, rot


def platform_circular(r_plf, m: int = 6):
    """P1: B_i on a circle of radius r_plf at 2 pi (i-1)/m, frames oriented like the platform."""
    beta = 2 * jnp.pi * jnp.arange(m) / m
    r = jnp.asarray(r_plf)
    pos = jnp.stack([r * jnp.cos(beta), r * jnp.sin(beta), 0 * beta * r], -1)
    return pos, jnp.broadcast_to(jnp.eye(3), (m, 3, 3)) + 0 * r


def platform_pairwise(r_plf, d_pair, n_pairs: int = 3):
    """P3: pair midpoints on radius r_plf at 2 pi (k-1)/n_pairs (the angles of the G8 base pairs),
    points at -+d_pair/2 tangentially.  ``d_pair`` is absolute."""
    pos, _ = _pairwise_points(r_plf, d_pair, n_pairs)
    return pos, jnp.broadcast_to(jnp.eye(3), (2 * n_pairs, 3, 3)) + 0 * jnp.asarray(r_plf)


class CouplingType(NamedTuple):
    """A coupling type of the catalogue.

    Attributes:
        name: "G1".."G9" or "P1".."P6", "P8".
        description: one line.
        parameters: names of its parameters besides the radius, in order
            (``pair`` distance relative to the radius, ``alpha_pyr`` elevation in rad).
        bounds: default (lo, hi) of each parameter of ``parameters``.
        frames: ``frames(radius, *parameters, m) -> (pos (m, 3), rot (m, 3, 3))`` with
            absolute values (the pair distance in m).
    """

    name: str
    description: str
    parameters: tuple
    bounds: tuple
    frames: Callable


def _base(axis, pairwise):
    def frames(r, *p, m=6):
        if pairwise:
            pos, angle = _pairwise_points(r, p[0], m // 2)
            rest = p[1:]
        else:
            pos, angle = _circle(r, m)
            rest = p
        return pos, _turn(angle, axis, rest[0] if rest else None)
    return frames


def _parallel(columns):
    """Frames all alike, their axes the given columns of the identity (x, y, z)."""
    e = np.eye(3)
    rot = np.stack([e[i] for i in columns], -1)

    def frames(r, m=6):
        pos, _ = _circle(r, m)
        return pos, jnp.broadcast_to(jnp.asarray(rot), (m, 3, 3)) + 0 * jnp.asarray(r)
    return frames


def _platform_axis(axis):
    """Platform frames turned like the base frames of ``axis`` (tangential, radial)."""
    def frames(r, m=6):
        pos, angle = _circle(r, m)
        return pos, _turn(angle, axis)
    return frames


def _platform(pairwise, conical):
    def frames(r, *p, m=6):
        if pairwise:
            pos, angle = _pairwise_points(r, p[0], m // 2)
            rest = p[1:]
        else:
            pos, angle = _circle(r, m)
            rest = p
        if conical:
            return pos, _turn(angle, "conical", rest[0])
        return pos, jnp.broadcast_to(jnp.eye(3), (m, 3, 3)) + 0 * jnp.asarray(r)
    return frames


_PAIR = ((0.2, 0.8),)
_ELEV = ((PI / 4, 3 * PI / 4),)
BASE_COUPLINGS = {
    "G1": CouplingType("G1", "circle, first axes vertical", (), (),
                       lambda r, m=6: base_circular(r, m)),
    "G2": CouplingType("G2", "circle, first axes tangential", (), (), _base("tangential", False)),
    "G3": CouplingType("G3", "circle, first axes radial (inwards)", (), (),
                       _base("radial", False)),
    "G4": CouplingType("G4", "circle, first axes tilted inwards by alpha_pyr (cone)",
                       ("alpha_pyr",), _ELEV, _base("conical", False)),
    "G5": CouplingType("G5", "pairs, first axes vertical", ("pair",), _PAIR,
                       _base("vertical", True)),
    "G6": CouplingType("G6", "pairs, first axes tangential", ("pair",), _PAIR,
                       _base("tangential", True)),
    "G7": CouplingType("G7", "pairs, first axes radial (inwards)", ("pair",), _PAIR,
                       _base("radial", True)),
    "G8": CouplingType("G8", "pairs, first axes tilted inwards by alpha_pyr (pyramid)",
                       ("pair", "alpha_pyr"), _PAIR + _ELEV,
                       lambda r, d, a, m=6: base_pairwise_pyramid(r, d, a, m // 2)),
    "G9": CouplingType("G9", "circle, first axes parallel in the base plane (along y)", (),
                       (), _parallel((2, 0, 1))),
}
PLATFORM_COUPLINGS = {
    "P1": CouplingType("P1", "circle, frames like the platform", (), (),
                       lambda r, m=6: platform_circular(r, m)),
    "P2": CouplingType("P2", "circle, frames turned inwards by alpha_pyr", ("alpha_pyr",),
                       _ELEV, _platform(False, True)),
    "P3": CouplingType("P3", "pairs, frames like the platform", ("pair",), _PAIR,
                       lambda r, d, m=6: platform_pairwise(r, d, m // 2)),
    "P4": CouplingType("P4", "pairs, frames turned inwards by alpha_pyr",
                       ("pair", "alpha_pyr"), _PAIR + _ELEV, _platform(True, True)),
    "P5": CouplingType("P5", "circle, last axes tangential", (), (),
                       _platform_axis("tangential")),
    "P6": CouplingType("P6", "circle, last axes radial (inwards)", (), (),
                       _platform_axis("radial")),
    "P8": CouplingType("P8", "circle, last axes parallel in the platform plane (along x_P)",
                       (), (), _parallel((1, 2, 0))),
}

PAIRWISE = ("G5", "G6", "G7", "G8", "P3", "P4")
"""The pairwise types: they need an even number of legs."""


def _lookup(table, name, what):
    if name not in table:
        raise ValueError(f"{what} coupling: " + suggest(name, table))
    return table[name]


def base_coupling(name: str) -> CouplingType:
    """The base coupling type ``name`` ("G1".."G9"); a clear error for unknown names."""
    return _lookup(BASE_COUPLINGS, name, "base")


def platform_coupling(name: str) -> CouplingType:
    """The platform coupling type ``name`` ("P1".."P6", "P8"); a clear error for unknown
    names."""
    return _lookup(PLATFORM_COUPLINGS, name, "platform")
