"""A structural study's files and steps: the task file, the structures of a class, the
screening and the dimensional synthesis of each, their rows.

The task file is a synthesis file (:mod:`pkmjax.io.synthesis_file`) whose ``[robot]`` table
holds only what every structure shares (radii, scale, slide limits, speeds, mass model,
``base_below``); ``[task]``, ``[objectives]`` and ``[limits]`` as there.  Its ``[collision]``
table may only turn the collision stages off (a family has no collision bodies, see
:mod:`pkmjax.synthesis.family`).

Rows (:data:`FIELDS`): one per structure, its name and parts, whether the screening kept
it and why not (a stage's name, or ``actuation_rank``), the synthesis's best design (validity, first violated stage, fitness,
every objective's physical value, the normalised design) and the work spent.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from pkmjax.io.synthesis_file import ConfigError, robot_and_task
from pkmjax.kinematics.mobility import mobility_class
from pkmjax.structures import chains as C
from pkmjax.structures.family import structure_family
from pkmjax.structures.mobility import class_leg_chains
from pkmjax.structures.robots import robot_structures
from pkmjax.structures.space import robot_structure
from pkmjax.structures.sweep import family_problem, synthesise_structures
from pkmjax.structures.types import EnumerationRules
from pkmjax.synthesis.ladder import CROSSING_STAGE
from pkmjax.synthesis.objectives import OBJECTIVES, objective_column

__all__ = ["FAMILY_ROBOT_KEYS", "FIELDS", "SCREEN_OUT", "RANK_DEFICIENT_CONDITION",
           "class_structures", "sample_structures", "family_problems", "screened_out",
           "screen_reason", "structure_row", "run_batch"]

FAMILY_ROBOT_KEYS = {"r_base", "r_plf", "p_scale", "prismatic_limits", "qd_max_revolute",
                     "qd_max_prismatic", "range_revolute_active", "range_revolute_passive",
                     "mass", "base_below"}

# the stages at which a screened structure's best design shows that the structure cannot
# move as its class requires: a lower class's start pose (3) or mobility check (27), a 3T3R
# robot's leg lengths, coupling reach or corner poses (1-3)
SCREEN_OUT = {"3T3R": (1, 2, 3), "lower": (3, 27)}
# a best design that fails the condition stage (9, or its singularity crossing, 28) with a
# condition number above this has
# a singular active Jacobian along the trajectory (float64 rounding puts an exactly
# singular matrix's at about 1e16): the actuation cannot move the platform, reason
# "actuation_rank"
RANK_DEFICIENT_CONDITION = 1e12
CONDITION_STAGES = (9, CROSSING_STAGE)

FIELDS = (["name", "class", "legs", "chain", "short_name", "joints", "base", "platform",
           "actuated", "screened", "screen_stage", "screen_fitness", "valid", "stage_name",
           "fitness"] + [objective_column(n) for n in OBJECTIVES]
          + ["u", "q_start", "evaluations", "wall_s"])


def class_structures(cls: str, joints=None, rules: EnumerationRules = EnumerationRules(),
                     seed: int = 0):
    """Every enumerated structure of a class (:func:`~pkmjax.structures.mobility.class_leg_chains`,
    :func:`~pkmjax.structures.robots.robot_structures`), with ``joints`` (a collection of
    leg lengths) only those."""
    kept, _ = class_leg_chains(cls, rules, seed=seed)
    out = robot_structures(cls, kept, rules)
    if joints is not None:
        out = [s for s in out if s.chain.n_joints in set(joints)]
    return out


def sample_structures(structures, n: int, seed: int = 0):
    """A stratified sample of about ``n`` structures: the same share of every stratum
    (leg length and joint kinds, e.g. 5 joints "RUUUU"), at least one of each, drawn with
    ``seed``, in the order of ``structures``."""
    if n >= len(structures):
        return list(structures)
    rng = np.random.default_rng(seed)
    strata = {}
    for i, s in enumerate(structures):
        strata.setdefault((s.chain.n_joints, C.joint_kinds(s.chain)), []).append(i)
    share = n / len(structures)
    keep = []
    for idx in strata.values():
        k = max(1, int(round(share * len(idx))))
        keep += list(rng.choice(idx, min(k, len(idx)), replace=False))
    return [structures[i] for i in sorted(keep)]


def family_problems(path: Path, cfg: dict, cls: str, joints, rules=EnumerationRules(),
                    ts_override=None):
    """({leg length: family Problem}, settings dict) of a task file (module docstring);
    ConfigError for what a family cannot take."""
    rob = dict(cfg.get("robot", {}))
    bad = sorted(set(rob) - FAMILY_ROBOT_KEYS)
    if bad:
        raise ConfigError(f"{path}: [robot] {', '.join(bad)}: a structural study's structures "
                          f"choose these themselves; the file may set "
                          f"{', '.join(sorted(FAMILY_ROBOT_KEYS))}")
    coll = cfg.get("collision")
    if coll is not None and coll != {"enabled": False}:
        raise ConfigError(f"{path}: [collision]: a structural study has no collision stages "
                          f"(give enabled = false, or leave the table out)")
    cfg = {**cfg, "robot": rob, "collision": {"enabled": False}}
    parsed = robot_and_task(path, cfg, ts_override)
    common = {k: v for k, v in parsed["common"].items() if k != "collision"}
    kw = {k: v for k, v in parsed["kw"].items()}
    c = mobility_class(cls)
    objectives = cfg.get("objectives", {"energy": 1.0})
    limits = cfg.get("limits", {})
    wrap = parsed["wrap"]
    problems = {}
    for n in joints:
        fam = wrap("[robot]", lambda: structure_family(c.name, n, rules, **common, **kw))
        problems[n] = wrap("[objectives]/[limits]", lambda: family_problem(
            fam, parsed["task"], objectives, limits, scenario=parsed["sc"]))
    settings = dict(cls=c.name, joints=sorted(joints), robot=rob, objectives=objectives,
                    limits=limits, ts=parsed["ts"], corners=np.asarray(parsed["corners"]).tolist(),
                    rules=rules._asdict())
    return problems, settings


def screened_out(cls: str, stage: int, condition: float = 0.0) -> bool:
    """Whether a screened structure whose best design fails ``stage`` (with the largest
    condition number ``condition`` along the trajectory) is discarded."""
    return (stage in SCREEN_OUT["3T3R" if cls == "3T3R" else "lower"]
            or (stage in CONDITION_STAGES and condition > RANK_DEFICIENT_CONDITION))


def screen_reason(stage_name: str, stage: int, condition: float) -> str:
    """The screening's reason: the stage's name, ``actuation_rank`` for a condition-stage
    failure of a singular active Jacobian."""
    return ("actuation_rank" if stage in CONDITION_STAGES and condition > RANK_DEFICIENT_CONDITION
            else stage_name)


def structure_row(name: str) -> dict:
    """A row's description of a structure (its name, class, legs, chain, couplings,
    actuated joint 1-based)."""
    s = robot_structure(name)
    return {"name": name, "class": s.mobility, "legs": mobility_class(s.mobility).legs,
            "chain": C.chain_name(s.chain), "short_name": C.short_name(s.chain),
            "joints": s.chain.n_joints, "base": s.base, "platform": s.platform,
            "actuated": s.actuated + 1}


def _result_fields(r) -> dict:
    out = {"valid": r.valid, "stage_name": r.stage_name, "fitness": r.fitness,
           "u": json.dumps([round(float(v), 12) for v in r.u]),
           "q_start": json.dumps(np.round(np.asarray(r.q_start, float), 12).tolist()),
           "evaluations": r.evaluations}
    out.update({objective_column(n): v for n, v in r.objectives.items()})
    return out


def run_batch(problem, names, config, phase: str, batch: int):
    """Rows of one batch of structures (names of one family): ``phase`` "screen" (the row's
    screening columns) or "synthesis" (its result columns)."""
    t0 = time.perf_counter()
    results = synthesise_structures(problem, names, config, batch=batch)
    wall = (time.perf_counter() - t0) / max(len(names), 1)
    rows = []
    for nm, r in zip(names, results):
        if phase == "screen":
            cond = r.objectives["condition"]
            rows.append({"name": nm, "screened": "out" if screened_out(
                problem.mobility, r.stage, cond) else "kept",
                "screen_stage": screen_reason(r.stage_name, r.stage, cond),
                "screen_fitness": r.fitness, "wall_s": round(wall, 3)})
        else:
            rows.append({"name": nm, **_result_fields(r), "wall_s": round(wall, 3)})
    return rows
