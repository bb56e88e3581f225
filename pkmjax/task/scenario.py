"""Scenarios: the settings of a synthesis study (task, mass model, limits, solver settings).

``"paper"`` holds the values of the authors' code that produced the published figures (the
default); ``"paper-text"`` the values printed in the paper's text.  Differences (documented in
README.md): cube edge 0.3 m vs 30 mm, tube 26.7/1.67 mm vs 13/0.8 mm, platform disk radius
r_plf/2 vs r_plf.  Base and platform radii are absolute bounds in both (see README).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pkmjax.backend.messages import suggest
from pkmjax.model import mass


class Scenario(NamedTuple):
    name: str = "paper"
    cube_edge: float = 0.3
    cube_start: tuple = (0.5, 0.5, 0.0)
    ts: float = 0.01
    vmax: float = 1.0
    amax: float = 3.0
    jmax: float = 30.0
    base_below_task: float = 0.7  # base frame this many Lref below the task's box centre
    mass_model: mass.MassModel = mass.PUBLISHED
    gravity: tuple = (0.0, 0.0, -9.81)
    range_revolute_passive: float = 2 * np.pi
    range_revolute_active: float = 1.5 * np.pi
    prismatic_limits_lref: tuple = (-0.5, 100.0)  # times Lref times p_scale
    qd_max_revolute: float = 8.0
    qd_max_prismatic: float = 5.0
    energy_scale: float = 100.0  # J, f_norm scale of the objective


SCENARIOS = {
    "paper": Scenario(),
    "paper-text": Scenario(name="paper-text", cube_edge=0.03, mass_model=mass.PAPER_TEXT),
}


def get_scenario(name: str | Scenario) -> Scenario:
    if isinstance(name, Scenario):
        return name
    if name not in SCENARIOS:
        raise ValueError("scenario: " + suggest(name, SCENARIOS))
    return SCENARIOS[name]
