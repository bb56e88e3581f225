"""Synthesis files: a parallel robot, its task, objectives, limits, optimiser and collision
model in a small TOML or JSON file (``experiments.synthesise``; examples in ``examples/``).

Tables: ``[robot]`` (leg chain from the catalogue or ``[robot.chain]`` with an MDH table,
or ``structure``, the name of an enumerated robot structure, :mod:`pkmjax.structures`,
its mobility class (3T3R, or 2T1R, 3T0R, 3T1R, 3T2R: :mod:`pkmjax.synthesis.mobility`),
couplings, free entries and bounds, the robot's limits, ``[robot.mass]`` for the mass model),
``[task]`` (scenario, path: the cube at a tilt angle, the pick-and-place cycle or a planar
square, :data:`PATHS`; or corner poses; sample time; ``free_rotation``: the rotation about
the tool axis as given, ``"fixed"``, or moved per design in the null space for a criterion:
3T3R robots, :mod:`pkmjax.synthesis.free_rotation`; 3T1R and 2T1R robots,
:mod:`pkmjax.synthesis.mobility`), ``[objectives]`` (name = weight), ``[limits]`` (name = largest physical value), ``[optimiser]`` and ``[collision]`` (the
fields of :class:`pkmjax.collision.capsules.CollisionModel`; ``enabled = false`` turns the
collision stages off).  Every malformed entry is a :class:`ConfigError` naming the file, the
key and what is allowed; :func:`defaults_used` lists what the file leaves to defaults.
"""
from __future__ import annotations

import json
import time
import tomllib
from pathlib import Path

import numpy as np

from pkmjax.collision.capsules import collision_model
from pkmjax.model import mass
from pkmjax.model import robot as R
from pkmjax.optim import optimise
from pkmjax.optim.config import OptimiserConfig
from pkmjax.structures.space import design_space
from pkmjax.synthesis import chains, design
from pkmjax.synthesis.mobility import ClassSettings
from pkmjax.synthesis.objectives import OBJECTIVES, objective_column
from pkmjax.synthesis.problem import Problem
from pkmjax.synthesis.types import FitnessSettings
from pkmjax.task import redundancy as RD
from pkmjax.task.scenario import get_scenario
from pkmjax.task.tasks import make_task, placement
from pkmjax.task.trajectory import cube_corners, pick_and_place_corners, planar_corners

__all__ = ["ConfigError", "TABLES", "ROBOT_KEYS", "CHAIN_KEYS", "PATHS", "TASK_KEYS",
           "OPTIMISER_KEYS",
           "FREE_ROTATION_KEYS", "with_free_rotation", "OPTIMISER_DEFAULTS", "load_config",
           "build_problem", "robot_and_task", "defaults_used",
           "optimiser_settings", "FIELDS_BASE", "result_fields", "repetition_seed",
           "one_repetition"]


TABLES = {"robot", "task", "objectives", "limits", "optimiser", "collision"}


ROBOT_KEYS = {"name", "label", "chain", "structure", "mobility", "actuated", "free", "base", "platform",
              "r_base",
              "r_plf", "base_parameters", "platform_parameters", "p_scale", "n_legs", "mass",
              "prismatic_limits", "qd_max_revolute", "qd_max_prismatic",
              "range_revolute_active", "range_revolute_passive", "base_below"}


CHAIN_KEYS = {"name", "joints", "alpha", "a", "theta", "d", "offset", "kinds"}


# the task's path and the keys each path takes (besides scenario, ts, corners)
PATHS = {"cube": ("tilt_deg", "edge"),
         "pick_and_place": ("start", "up", "across", "direction_deg", "rotation_deg"),
         "planar": ("start", "edge", "rotation_deg")}
TASK_KEYS = ({"scenario", "ts", "corners", "path", "free_rotation"}
             | {k for v in PATHS.values() for k in v})
# [task] free_rotation: "fixed", a criterion name, or a table of RedundancySettings' numbers
FREE_ROTATION_KEYS = {"criterion", "stiffness", "damping", "max_rate"}


OPTIMISER_KEYS = {"method", "particles", "generations", "seed", "repetitions"}
OPTIMISER_DEFAULTS = dict(method="pso", particles=100, generations=30, seed=0, repetitions=1)


class ConfigError(ValueError):
    """A malformed entry of a synthesis file."""


def load_config(path: Path) -> dict:
    """The file's tables as a dict (TOML or JSON by extension)."""
    if not path.exists():
        raise ConfigError(f"{path}: no such file")
    text = path.read_text()
    try:
        if path.suffix == ".json":
            cfg = json.loads(text)
        else:
            cfg = tomllib.loads(text)
    except Exception as e:  # noqa: BLE001  (both parsers' errors carry the position)
        raise ConfigError(f"{path}: cannot parse: {e}") from None
    unknown = set(cfg) - TABLES
    if unknown:
        raise ConfigError(f"{path}: unknown table(s) {sorted(unknown)}; allowed: "
                          f"{sorted(TABLES)}")
    if "robot" not in cfg:
        raise ConfigError(f"{path}: the table [robot] is missing")
    return cfg


def _check_keys(path, table, d, allowed):
    if not isinstance(d, dict):
        raise ConfigError(f"{path}: [{table}] must be a table")
    bad = set(d) - allowed
    if bad:
        raise ConfigError(f"{path}: [{table}] unknown key(s) {sorted(bad)}; allowed: "
                          f"{sorted(allowed)}")


def robot_and_task(path: Path, cfg: dict, ts_override=None) -> dict:
    """What a synthesis file says about the robot's settings and the task, parsed and
    checked (ConfigError for malformed entries): ``sc`` (scenario), ``ts``, ``corners``,
    ``tilt``, ``task``, ``common`` (reference length, world pose, gravity, mass model,
    collision model for :meth:`DesignSpace.create`), ``kw`` (the [robot] table's design-space
    keys), ``chain`` and ``structure`` (as given), ``wrap`` (runs a call, turning its
    ValueError into a ConfigError naming the file and a place)."""
    rob = cfg["robot"]
    _check_keys(path, "robot", rob, ROBOT_KEYS)
    task_cfg = cfg.get("task", {})
    _check_keys(path, "task", task_cfg, TASK_KEYS)

    def wrap(where, fn):
        try:
            return fn()
        except (ValueError, TypeError) as e:
            raise ConfigError(f"{path}: {where}: {e}") from None

    sc = wrap("[task] scenario", lambda: get_scenario(task_cfg.get("scenario", "paper")))
    ts = float(ts_override if ts_override is not None else task_cfg.get("ts", sc.ts))
    if not ts > 0:
        raise ConfigError(f"{path}: [task] ts must be > 0 s, got {ts}")
    corners, tilt = _task_corners(path, task_cfg, sc, wrap)
    task = wrap("[task]", lambda: make_task(0.0, sc, ts=ts, corners=corners))
    Lref, world_pos = placement(corners, float(rob.get("base_below", sc.base_below_task)))
    chain = rob.get("chain")
    structure = rob.get("structure")
    if structure is not None and not isinstance(structure, str):
        raise ConfigError(f"{path}: [robot] structure must be a structure's name, got "
                          f"{structure!r}")
    if isinstance(chain, dict):
        _check_keys(path, "robot.chain", chain, CHAIN_KEYS)
        joints = chain.get("joints")
        if not isinstance(joints, str):
            raise ConfigError(f"{path}: [robot.chain] joints must be a string of R and P, e.g. "
                              f"'RRRRRR'")
        n = len(joints)
        cols = {k: chain.get(k, [0.0] * n) for k in ("alpha", "a", "theta", "d")}
        chain = wrap("[robot.chain]", lambda: R.LegChain(
            chain.get("name", "custom"), tuple(joints), *(tuple(map(float, cols[k]))
                                                          for k in ("alpha", "a", "theta", "d")),
            tuple(map(float, chain["offset"])) if "offset" in chain else None,
            chain.get("kinds")))
    mm = sc.mass_model
    if "mass" in rob:
        m_cfg = rob["mass"]
        _check_keys(path, "robot.mass", m_cfg, set(mass.MassModel._fields))
        mm = mm._replace(**{k: float(v) for k, v in m_cfg.items()})
    kw = {k: rob[k] for k in ("free", "actuated", "base", "platform", "r_base", "r_plf",
                              "base_parameters", "platform_parameters", "n_legs",
                               "prismatic_limits", "qd_max_revolute", "qd_max_prismatic",
                               "range_revolute_active", "range_revolute_passive",
                               "name", "label") if k in rob}
    if "free" in kw:
        kw["free"] = [f if isinstance(f, str) else tuple(f) for f in kw["free"]]
    if "p_scale" in rob:
        kw["p_scale"] = None if rob["p_scale"] in ("none", "None", False) else rob["p_scale"]
    coll = dict(cfg.get("collision", {}))
    if not isinstance(cfg.get("collision", {}), dict):
        raise ConfigError(f"{path}: [collision] must be a table")
    enabled = coll.pop("enabled", True)
    if not isinstance(enabled, bool):
        raise ConfigError(f"{path}: [collision] enabled must be true or false")
    coll = wrap("[collision]", lambda: collision_model(**coll)) if enabled else None
    if "collision" not in cfg:
        coll = "default"  # the design space's default for the structure's class
    if "mobility" in rob:
        kw["mobility"] = rob["mobility"]
    common = dict(reference_length=Lref, world_pos=tuple(world_pos), gravity=sc.gravity,
                  mass_model=mm, collision=coll)
    return dict(sc=sc, ts=ts, corners=corners, tilt=tilt, task=task, common=common, kw=kw,
                chain=chain, structure=structure, wrap=wrap)


def build_problem(path: Path, cfg: dict, ts_override=None):
    """(Problem, settings dict) from a parsed file; ConfigError for malformed entries."""
    rob = cfg["robot"]
    if "chain" not in rob and "structure" not in rob:
        raise ConfigError(f"{path}: [robot] chain is missing: a catalogue name "
                          f"({', '.join(chains.LEG_CATALOGUE)}), a [robot.chain] table, or "
                          f"instead a structure (an enumerated robot structure's name, e.g. "
                          f"'3T0R_3_R-Rpa-Ro-Rpa-Ro_G2_P5_A1')")
    if "chain" in rob and "structure" in rob:
        raise ConfigError(f"{path}: [robot] has a chain and a structure: give one of them")
    parsed = robot_and_task(path, cfg, ts_override)
    sc, ts, corners, tilt, task = (parsed[k] for k in ("sc", "ts", "corners", "tilt", "task"))
    common, kw, chain, structure, wrap = (parsed[k] for k in ("common", "kw", "chain",
                                                              "structure", "wrap"))
    task_cfg = cfg.get("task", {})
    if structure is not None:
        space = wrap("[robot] structure", lambda: design_space(structure, **common, **kw))
    else:
        space = wrap("[robot]", lambda: design.DesignSpace.create(chain, **common, **kw))
    objectives = cfg.get("objectives", {"energy": 1.0})
    limits = cfg.get("limits", {})
    free = _free_rotation(path, task_cfg, space, wrap)
    numerics = None if free is None else (
        FitnessSettings(free_rotation=free) if space.mobility == "3T3R"
        else ClassSettings(free_rotation=free))
    problem = wrap("[objectives]/[limits]", lambda: Problem(space, task, objectives, limits,
                                                            scenario=sc, settings=numerics))
    defaults = defaults_used(cfg, space, sc, ts, tilt)
    settings = dict(robot=space.label, variables=list(space.variables), objectives=objectives,
                    limits=limits, scenario=sc.name, ts=ts, tilt_deg=tilt,
                    corners=np.asarray(corners).tolist(),
                    collision=None if space.collision is None else {
                        k: v for k, v in space.collision._asdict().items()},
                    defaults=defaults)
    # the class and the path only where they are not the 3T3R cube's, so that a study
    # written before they existed resumes with the same settings
    if space.mobility != "3T3R":
        settings["mobility"] = space.mobility
    if task_cfg.get("path", "cube") != "cube":
        settings["path"] = task_cfg["path"]
    if free is not None:
        settings["free_rotation"] = {k: v for k, v in free._asdict().items() if k != "ik"}
    return problem, settings


def with_free_rotation(cfg: dict, mode) -> dict:
    """The parsed file ``cfg`` with its [task] free_rotation replaced by ``mode``: None
    (unchanged), ``"fixed"``, a criterion name (the file's gains kept) or a table (as a
    study's ``free_rotation`` setting records it)."""
    if mode is None:
        return cfg
    task = dict(cfg.get("task", {}))
    table = task.get("free_rotation")
    if isinstance(mode, str) and mode != "fixed" and isinstance(table, dict):
        mode = dict(table, criterion=mode)
    task["free_rotation"] = mode
    return dict(cfg, task=task)


def _free_rotation(path, task_cfg: dict, space, wrap):
    """The [task] free_rotation entry as RedundancySettings (None: the rotation as the task
    gives it): ``"fixed"``, a criterion (:data:`pkmjax.task.redundancy.CRITERIA`), or a table
    with ``criterion`` and the flow's ``stiffness``, ``damping``, ``max_rate``."""
    v = task_cfg.get("free_rotation", "fixed")
    if v == "fixed":
        return None
    if isinstance(v, str):
        v = {"criterion": v}
    if not isinstance(v, dict):
        raise ConfigError(f"{path}: [task] free_rotation must be 'fixed', one of "
                          f"{', '.join(RD.CRITERIA)} or a table of "
                          f"{', '.join(sorted(FREE_ROTATION_KEYS))}")
    _check_keys(path, "task.free_rotation", v, FREE_ROTATION_KEYS)
    wrap("[task] free_rotation", lambda: RD.redundant_class(space.mobility))
    nums = {k: wrap(f"[task.free_rotation] {k}", lambda k=k: float(v[k]))
            for k in FREE_ROTATION_KEYS - {"criterion"} if k in v}
    return wrap("[task] free_rotation", lambda: RD.RedundancySettings(
        v.get("criterion", "condition"), **nums).validate())


def _task_corners(path, task_cfg: dict, sc, wrap):
    """(corners (K, 6), tilt in deg or None) of the [task] table: explicit ``corners``, or
    the ``path`` (:data:`PATHS`: the scenario's cube at ``tilt_deg``, the pick-and-place
    cycle, the planar square) with its keys."""
    name = task_cfg.get("path", "cube")
    if name not in PATHS:
        raise ConfigError(f"{path}: [task] path {name!r}: one of {', '.join(PATHS)}")
    others = sorted(k for k in task_cfg if k in TASK_KEYS - {
        "scenario", "ts", "corners", "path", "free_rotation"} - set(PATHS[name]))
    if others:
        raise ConfigError(f"{path}: [task] {', '.join(others)} do(es) not apply to the path "
                          f"{name!r} (its keys: {', '.join(PATHS[name])})")
    if "corners" in task_cfg:
        corners = wrap("[task] corners", lambda: np.asarray(task_cfg["corners"], dtype=float))
        if corners.ndim != 2 or corners.shape[1] != 6 or len(corners) < 2:
            raise ConfigError(f"{path}: [task] corners must be a list of >= 2 poses "
                              f"[x, y, z, rx, ry, rz] (m, rad), got shape {corners.shape}")
        return corners, None
    if name == "cube":
        tilt = wrap("[task] tilt_deg", lambda: float(task_cfg.get("tilt_deg", 0.0)))
        if not 0 <= tilt <= 90:
            raise ConfigError(f"{path}: [task] tilt_deg must lie in [0, 90], got {tilt}")
        edge = task_cfg.get("edge", sc.cube_edge)
        return wrap("[task] edge", lambda: cube_corners(tilt, sc.cube_start, edge)), tilt
    keys = {k: task_cfg[k] for k in PATHS[name] if k in task_cfg}
    fn = pick_and_place_corners if name == "pick_and_place" else planar_corners
    return wrap(f"[task] path {name!r}", lambda: fn(**keys)), None


def defaults_used(cfg: dict, space, sc, ts, tilt) -> list[str]:
    """``key = value`` of every setting the file leaves to its default (as the design space,
    the scenario and the task took it), for the command line to print once at the start."""
    rob, task, out = cfg["robot"], cfg.get("task", {}), []
    robot_defaults = dict(
        actuated=space.actuated, free=[e[0] for e in space.free], base=space.base,
        platform=space.platform, r_base=space.r_base, r_plf=space.r_plf,
        base_parameters=space.base_parameters, platform_parameters=space.platform_parameters,
        p_scale=space.p_scale, n_legs=space.n_legs, prismatic_limits=space.prismatic_limits,
        qd_max_revolute=space.qd_max_revolute, qd_max_prismatic=space.qd_max_prismatic,
        range_revolute_active=round(space.range_revolute_active, 6),
        range_revolute_passive=round(space.range_revolute_passive, 6),
        base_below=sc.base_below_task)
    # a structure brings its couplings, actuated joint, free entries and class
    own = ("actuated", "base", "platform", "free", "mobility") if "structure" in rob else ()
    out += [f"[robot] {k} = {v!r}" for k, v in robot_defaults.items()
            if k not in rob and k not in own]
    if "mass" not in rob:
        out.append(f"[robot.mass] the scenario {sc.name!r}'s: {dict(sc.mass_model._asdict())}")
    if "scenario" not in task:
        out.append(f"[task] scenario = {sc.name!r}")
    if "ts" not in task:
        out.append(f"[task] ts = {ts} s")
    if "corners" not in task and "path" not in task:
        out.append("[task] path = 'cube'")
    if "corners" not in task and task.get("path", "cube") == "cube" and "tilt_deg" not in task:
        out.append(f"[task] tilt_deg = {tilt}")
    if "mobility" not in rob and not own:
        out.append(f"[robot] mobility = {space.mobility!r}")
    if space.mobility in ("3T3R", "3T1R", "2T1R") and "free_rotation" not in task:
        out.append("[task] free_rotation = 'fixed' (the rotation about the tool axis as the "
                   "task gives it)")
    if "objectives" not in cfg:
        out.append("[objectives] energy = 1.0")
    if "collision" not in cfg and space.collision is not None:
        out.append("[collision] the default CollisionModel (self-collision checks with the "
                   "tubes' radius)")
    elif "collision" not in cfg:
        out.append(f"[collision] none (the default for {space.mobility} robots, whose links "
                   f"lie in layers: add a [collision] table for collision stages)")
    oc = cfg.get("optimiser", {})
    out += [f"[optimiser] {k} = {v!r}" for k, v in OPTIMISER_DEFAULTS.items() if k not in oc]
    return out


def optimiser_settings(path, cfg, overrides: dict | None = None) -> dict:
    """The optimiser settings of the file's [optimiser] table (defaults: PSO, 100 particles,
    30 generations, seed 0, one repetition), with ``overrides`` (e.g. the command line's;
    None values are ignored) on top; ConfigError for bad values."""
    o = dict(OPTIMISER_DEFAULTS)
    oc = cfg.get("optimiser", {})
    _check_keys(path, "optimiser", oc, OPTIMISER_KEYS)
    o.update(oc)
    o.update({k: v for k, v in (overrides or {}).items() if v is not None})
    unknown = set(o) - OPTIMISER_KEYS
    if unknown:
        raise ValueError(f"unknown optimiser setting(s) {sorted(unknown)}")
    if not (isinstance(o["repetitions"], int) and o["repetitions"] >= 1):
        raise ConfigError(f"{path}: [optimiser] repetitions must be an int >= 1")
    try:
        OptimiserConfig(method=o["method"], population_size=o["particles"],
                        generations=o["generations"], seed=o["seed"])
    except (ValueError, TypeError) as e:
        raise ConfigError(f"{path}: [optimiser]: {e}") from None
    return o


FIELDS_BASE = ["repetition", "seed", "optimiser", "best_fitness", "valid", "stage",
               "stage_name", "valid_share", "evaluations", "wall_s"]


def result_fields() -> list[str]:
    """The columns of a synthesis study's results.csv: the run's, then every objective's
    physical value with its unit in the name (:func:`~pkmjax.synthesis.objectives.objective_column`)."""
    return FIELDS_BASE + [objective_column(n) for n in OBJECTIVES]


def repetition_seed(opt: dict, rep: int) -> int:
    return (opt["seed"] * 1_000_003 + rep) % 2**31


def one_repetition(problem, opt: dict, rep: int):
    """Optimise repetition ``rep`` of ``problem`` with the optimiser settings ``opt`` (as
    :func:`optimiser_settings`); returns (csv row, run record)."""
    seed = repetition_seed(opt, rep)
    cfg_o = OptimiserConfig(method=opt["method"], population_size=opt["particles"],
                            generations=opt["generations"], seed=seed)
    t0 = time.perf_counter()
    every = max(1, opt["generations"] // 5)
    res = problem.run(cfg_o, optimise.progress_printer(opt["generations"], every=every))
    wall = time.perf_counter() - t0
    rep_ = problem.report(res)
    fit_all = np.asarray(res.fitness)
    row = dict(repetition=rep, seed=seed, optimiser=opt["method"],
               best_fitness=float(res.best_fitness), valid=rep_.valid, stage=rep_.stage,
               stage_name=rep_.stage_name, valid_share=float(np.mean(fit_all < 1e3)),
               evaluations=int(res.n_evaluations), wall_s=round(wall, 3),
               **{objective_column(n): v for n, v in rep_.objectives.items()})
    record = dict(row=row, variables=list(problem.space.variables),
                  u=np.asarray(res.best_x).tolist(), physical=rep_.physical,
                  physical_units=problem.space.physical_units(),
                  normalised=rep_.normalised,
                  q_start=np.asarray(rep_.diagnostics.q_start).tolist(),
                  history_best=np.asarray(res.history_best).tolist(),
                  fitness_first=fit_all[0].tolist(), fitness_last=fit_all[-1].tolist())
    return row, record


_WORKER: dict = {}


def _worker_init(config: str, ts_override, opt: dict, free_rotation=None):
    """A ``--jobs`` worker builds the problem from the file once (:func:`pkmjax.io.workers.run_pool`)."""
    path = Path(config)
    cfg = with_free_rotation(load_config(path), free_rotation)
    _WORKER.update(problem=build_problem(path, cfg, ts_override)[0], opt=opt)


def _worker_run(rep: int):
    return one_repetition(_WORKER["problem"], _WORKER["opt"], rep)
