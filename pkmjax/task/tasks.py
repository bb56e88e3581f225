"""The synthesis task: corner poses and the sampled trajectory through them (Sec. 4.1)."""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pkmjax.backend import precision
from pkmjax.task.scenario import Scenario, get_scenario
from pkmjax.task.trajectory import (
    Trajectory,
    bounding_box_diagonal,
    cube_corners,
    multipoint_trajectory,
)

__all__ = ["Task", "make_task", "placement"]


class Task(NamedTuple):
    """The synthesis task: corner poses (K, 6) and the sampled trajectory through them."""
    corners: jax.Array
    x: jax.Array
    xd: jax.Array
    xdd: jax.Array
    dt: float
    corner_index: jax.Array

    @property
    def n_samples(self):
        return self.x.shape[0]


def make_task(max_angle_deg=0.0, scenario: Scenario | str = "paper", ts=None, corners=None) -> Task:
    """Task of a scenario at a nominal tilt angle (or from user-given corners (K, 6))."""
    precision.apply_default()
    sc = get_scenario(scenario)
    ts = sc.ts if ts is None else ts
    if corners is None:
        corners = cube_corners(max_angle_deg, sc.cube_start, sc.cube_edge)
    tr: Trajectory = multipoint_trajectory(corners, sc.vmax, sc.amax, sc.jmax, ts)
    return Task(jnp.asarray(corners), jnp.asarray(tr.x), jnp.asarray(tr.xd), jnp.asarray(tr.xdd),
                float(ts), jnp.asarray(tr.corner_index))


def placement(corners, below: float = 0.7):
    """(Lref, world_pos (3,)) for a task with corner poses (K, >= 3): Lref is the diagonal of
    the corners' bounding box (m), and the robot base sits centred under the box, ``below``
    Lref under its centre (the paper's placement, 0.7 Lref)."""
    c = np.asarray(corners, dtype=np.float64)[:, :3]
    Lref = bounding_box_diagonal(c)
    mid = (c.min(0) + c.max(0)) / 2
    return Lref, mid - np.array([0.0, 0.0, below * Lref])
