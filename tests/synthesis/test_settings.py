"""One owner per setting: every argument of ``DesignSpace.create`` and every key of the
synthesis file changes what it should (the robot, the variables, the robot limits, the task,
the objective, the optimiser), and nothing reads a second copy.  The evaluation-level
consequences of the robot limits (stages 6, 7 and 10 follow the design space) are tested in
test_fitness.py, where they share the fitness's compiled program; these tests compile
nothing."""
import textwrap

import jax
import numpy as np
import pytest

from pkmjax.io import synthesis_file as synthesise
from pkmjax.model import mass
from pkmjax.sections import tubes as CS
from pkmjax.synthesis.design import DesignSpace

BASE = dict(chain="PUS", base="G4", platform="P3", reference_length=0.52,
            world_pos=(0.65, 0.35, -0.514))


def _summary(space: DesignSpace):
    """Everything a space decides, as comparable numpy values: its variables and bounds,
    the robot at u = 0.4 (every array of the pytree and its static structure), the robot
    limits, the collision model and the names."""
    robot = space.to_robot(np.full(space.n_dims, 0.4))
    arrays = {k: np.asarray(v) for k, v in vars(robot).items()
              if k not in ("joint_types", "actuated")}
    return dict(variables=space.variables, bounds=np.concatenate(space.bounds),
                joint_types=robot.joint_types, actuated=robot.actuated, limits=space.limits,
                collision=space.collision, name=(space.name, space.label), **arrays)


def _differs(a, b):
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.shape(a) != np.shape(b) or not np.array_equal(a, b)
    return a != b


# argument -> (changed value, the parts of the summary it must change)
SPACE_ARGS = {
    "chain": ("UPS", ["joint_types"]),
    "free": (("alpha2", "a2"), ["variables"]),
    "actuated": (1, ["actuated"]),
    "base": ("G1", ["base_rot"]),
    "platform": ("P1", ["plf_pos"]),
    "r_base": ((1.2, 1.8), ["bounds", "base_pos"]),
    "r_plf": ((0.4, 0.9), ["bounds", "plf_pos"]),
    "base_parameters": (((np.pi / 3, np.pi / 2),), ["bounds", "base_rot"]),
    "platform_parameters": (((0.3, 0.5),), ["bounds", "plf_pos"]),
    "p_scale": ((0.5, 2.0), ["bounds", "dh_a"]),
    "reference_length": (1.0, ["bounds", "dh_a"]),
    "mass_model": (mass.MassModel(density=7850.0), ["link_mass"]),
    "world_pos": ((0.0, 0.0, -1.0), ["world_pos"]),
    "gravity": ((0.0, 0.0, -1.62), ["gravity"]),
    "prismatic_limits": ((-0.2, 50.0), ["q_min", "q_max"]),
    "qd_max_revolute": (0.8, ["qd_max", "limits"]),
    "qd_max_prismatic": (0.5, ["qd_max", "limits"]),
    "range_revolute_active": (np.pi, ["limits"]),  # the actuated joint is prismatic here
    "range_revolute_passive": (np.pi, ["range_max", "limits"]),
    "collision": (None, ["collision"]),
    "sections": (CS.SectionDesign(CS.single_class(6), mode="joint"), ["variables"]),
    "name": ("mine", ["name"]),
    "label": ("my 6-PUS", ["name"]),
}


def test_every_argument_of_design_space_create_is_covered():
    import inspect
    args = [p for p in inspect.signature(DesignSpace.create).parameters if p != "cls"]
    # n_legs and mobility: the class's structure (below)
    assert sorted(args) == sorted(list(SPACE_ARGS) + ["n_legs", "mobility"])


def test_mobility_owns_the_class_and_its_default_leg_count():
    """A chain fits several classes (a planar three-joint chain fits 2T1R and 3T0R): the
    argument chooses the class, the class the number of legs and the fitness."""
    from pkmjax.synthesis.problem import Problem
    from pkmjax.task.tasks import make_task
    from pkmjax.task.trajectory import planar_corners
    default, other = DesignSpace.create("RRR"), DesignSpace.create("RRR", mobility="3T0R")
    assert (default.mobility, other.mobility) == ("2T1R", "3T0R")
    assert default.n_legs == other.n_legs == 3
    assert DesignSpace.create("RRRRR", mobility="3T1R").n_legs == 4
    task = make_task(corners=planar_corners(), ts=0.1)
    assert Problem(other, task).mobility == "3T0R"
    assert Problem(other, task)._evaluate.space.mobility == "3T0R"


@pytest.mark.parametrize("arg", sorted(SPACE_ARGS))
def test_each_design_space_argument_changes_what_it_owns(arg):
    value, owned = SPACE_ARGS[arg]
    before = _summary(DesignSpace.create(**BASE))
    after = _summary(DesignSpace.create(**(BASE | {arg: value})))
    for part in owned:
        assert _differs(before[part], after[part]), (arg, part)


def test_the_robot_limits_reach_the_robot():
    space = DesignSpace.create(**BASE, qd_max_revolute=0.8, qd_max_prismatic=0.5,
                               range_revolute_passive=np.pi)
    robot = space.to_robot(np.full(space.n_dims, 0.4))
    pris = robot.prismatic > 0
    np.testing.assert_array_equal(np.asarray(robot.qd_max), np.where(pris, 0.5, 0.8))
    np.testing.assert_array_equal(np.asarray(robot.range_max)[~pris], np.pi)
    # the limits round-trip, also as traced values (the evaluator passes them so)
    lim = space.limits
    assert space.structure().with_limits(lim) == space
    traced = jax.jit(lambda l: space.structure().with_limits(l).to_robot(
        np.full(space.n_dims, 0.4)).qd_max)(lim)
    np.testing.assert_array_equal(np.asarray(traced), np.asarray(robot.qd_max))


def test_unsupported_leg_counts_and_chain_lengths_are_errors():
    from pkmjax.model.robot import LegChain
    for n_legs in (3, 4, 8):
        with pytest.raises(ValueError, match="6 legs"):
            DesignSpace.create(**BASE | {"n_legs": n_legs})
    five = LegChain("RRRRR", tuple("RRRRR"), (0.0,) * 5, (0.1,) * 5, (0.0,) * 5, (0.0,) * 5)
    with pytest.raises(ValueError, match="5 joints"):
        DesignSpace.create(five, reference_length=0.52)


@pytest.mark.parametrize("arg,value", [("qd_max_revolute", 0.0), ("qd_max_prismatic", -1.0),
                                       ("range_revolute_active", 7.0),
                                       ("range_revolute_passive", 0.0)])
def test_bad_robot_limits_are_errors(arg, value):
    with pytest.raises(ValueError, match=arg):
        DesignSpace.create(**BASE, **{arg: value})


# --------------------------------------------------------------------- the synthesis file

FILE = """\
[robot]
chain = "PUS"
{robot}
[task]
{task}
[objectives]
energy = 1.0
{objectives}
[limits]
{limits}
[optimiser]
{optimiser}
[collision]
{collision}
"""
# keys that need another key beside them (in the file with and without the key)
CONTEXT = {("robot", "base_parameters"): 'base = "G4"',
           ("robot", "platform_parameters"): 'platform = "P3"',
           **{("task", k): 'path = "pick_and_place"'
              for k in ("start", "up", "across", "direction_deg", "rotation_deg")}}

# section -> key -> (value as TOML, how to read it from (problem, settings, optimiser))
FILE_KEYS = {
    "robot": {
        "name": ('"mine"', lambda p, s, o: p.space.name),
        "label": ('"x"', lambda p, s, o: p.space.label),
        "actuated": ("1", lambda p, s, o: p.space.actuated),
        "base": ('"G2"', lambda p, s, o: p.space.base),
        "platform": ('"P3"', lambda p, s, o: p.space.platform),
        "free": ('["alpha2", "a2"]', lambda p, s, o: p.space.variables),
        "r_base": ("[1.2, 1.8]", lambda p, s, o: p.space.r_base),
        "r_plf": ("[0.4, 0.9]", lambda p, s, o: p.space.r_plf),
        "base_parameters": ("[[1.0, 1.5]]", lambda p, s, o: p.space.base_parameters),
        "platform_parameters": ("[[0.3, 0.5]]", lambda p, s, o: p.space.platform_parameters),
        "p_scale": ("[0.5, 2.0]", lambda p, s, o: p.space.p_scale),
        "prismatic_limits": ("[-0.2, 50.0]", lambda p, s, o: p.space.prismatic_limits),
        "qd_max_revolute": ("0.8", lambda p, s, o: p.space.limits.qd_max_revolute),
        "qd_max_prismatic": ("0.5", lambda p, s, o: p.space.limits.qd_max_prismatic),
        "range_revolute_active": ("3.0", lambda p, s, o: p.space.limits.range_revolute_active),
        "range_revolute_passive": ("3.0",
                                   lambda p, s, o: p.space.limits.range_revolute_passive),
        "base_below": ("1.0", lambda p, s, o: p.space.world_pos),
    },
    "robot.mass": {k: (repr(float(v) * 1.5), (lambda k: lambda p, s, o: getattr(
        p.space.mass_model, k))(k)) for k, v in mass.MassModel()._asdict().items()},
    "task": {
        "tilt_deg": ("20", lambda p, s, o: np.asarray(p.task.corners).tolist()),
        "ts": ("0.05", lambda p, s, o: p.task.dt),
        "scenario": ('"paper-text"', lambda p, s, o: np.asarray(p.task.corners).tolist()),
        "corners": ("[[0.5, 0.5, 0.0, 0, 0, 0], [0.6, 0.5, 0.0, 0, 0, 0]]",
                    lambda p, s, o: np.asarray(p.task.corners).tolist()),
        "path": ('"pick_and_place"', lambda p, s, o: np.asarray(p.task.corners).tolist()),
        "edge": ("0.2", lambda p, s, o: np.asarray(p.task.corners).tolist()),
        "free_rotation": ('"joint_range"', lambda p, s, o: p.settings.free_rotation),
        **{k: (v, lambda p, s, o: np.asarray(p.task.corners).tolist()) for k, v in
           (("start", "[0.1, 0.0, 0.0]"), ("up", "0.05"), ("across", "0.2"),
            ("direction_deg", "30"), ("rotation_deg", "10"))},
    },
    "objectives": {"mass": ("0.5", lambda p, s, o: np.asarray(p.limits.objective_weights))},
    "limits": {"mass": ("15.0", lambda p, s, o: np.asarray(p.limits.objective_limits))},
    "optimiser": {k: (v, (lambda k: lambda p, s, o: o[k])(k)) for k, v in
                  (("method", '"cmaes"'), ("particles", "20"), ("generations", "3"),
                   ("seed", "4"), ("repetitions", "2"))},
    "collision": {"enabled": ("false", lambda p, s, o: p.space.collision),
                  "clearance": ("0.01", lambda p, s, o: p.space.collision.clearance)},
}


def _load(tmp_path, section="", line="", context=""):
    parts = dict(robot="", task="", objectives="", limits="", optimiser="", collision="")
    if section == "robot.mass":
        text = FILE.format(**parts) + f"\n[robot.mass]\n{line}\n"
    else:
        if section:
            parts[section] = "\n".join(v for v in (context, line) if v)
        text = FILE.format(**parts)
    path = tmp_path / "space.toml"
    path.write_text(textwrap.dedent(text))
    cfg = synthesise.load_config(path)
    problem, settings = synthesise.build_problem(path, cfg)
    opt = synthesise.optimiser_settings(path, cfg)
    return problem, settings, opt


@pytest.mark.parametrize("section,key", [(s, k) for s, keys in FILE_KEYS.items()
                                         for k in keys])
def test_each_synthesis_file_key_changes_what_it_owns(tmp_path, section, key):
    value, read = FILE_KEYS[section][key]
    context = CONTEXT.get((section, key), "")
    base = _load(tmp_path, section, "", context)
    changed = _load(tmp_path, section, f"{key} = {value}", context)
    assert repr(read(*base)) != repr(read(*changed)), (section, key)


def test_every_robot_key_of_the_synthesis_file_is_covered():
    # chain and structure (tests/structures/test_space.py) exclude each other
    assert sorted(synthesise.ROBOT_KEYS - {"chain", "structure", "mass", "n_legs",
                                           "mobility"}) == sorted(
        FILE_KEYS["robot"])
    assert sorted(synthesise.TASK_KEYS) == sorted(FILE_KEYS["task"])
    assert sorted(synthesise.OPTIMISER_KEYS) == sorted(FILE_KEYS["optimiser"])


def test_a_chain_table_declares_its_joint_kinds_and_housings_follow(tmp_path):
    """[robot.chain] kinds marks the universal and spherical joints; with housings in
    [robot.mass] each joint body carries its share (a U's half, an S's third)."""
    path = tmp_path / "chain.toml"
    path.write_text(textwrap.dedent("""\
        [robot]
        base = "G1"
        platform = "P1"
        free = ["a2", "d2", "a4"]
        [robot.chain]
        joints = "RRRRRR"
        alpha = [0.0, 0.0, 1.5707963267948966, 0.0, 1.5707963267948966, 1.5707963267948966]
        kinds = "RUUSSS"
        [robot.mass]
        revolute_joint_mass = 0.5
        universal_joint_mass = 0.4
        spherical_joint_mass = 0.9
        """))
    problem, _ = synthesise.build_problem(path, synthesise.load_config(path))
    robot = problem.space.to_robot(np.full(problem.space.n_dims, 0.5))
    assert robot.kinds == ("RUUSSS",) * 6
    np.testing.assert_allclose(mass.joint_housings(robot, problem.space.mass_model)[0],
                               [0.5, 0.2, 0.2, 0.3, 0.3, 0.3])
    path.write_text(path.read_text().replace('kinds = "RUUSSS"', 'kinds = "RUSSSS"'))
    with pytest.raises(synthesise.ConfigError, match="universal joint is two"):
        synthesise.build_problem(path, synthesise.load_config(path))


def test_a_file_without_a_chain_is_an_error_and_defaults_are_listed(tmp_path):
    path = tmp_path / "nochain.toml"
    path.write_text('[robot]\nlabel = "mine"\n')
    with pytest.raises(synthesise.ConfigError, match="chain is missing"):
        synthesise.build_problem(path, synthesise.load_config(path))
    problem, settings, _ = _load(tmp_path)
    text = "\n".join(settings["defaults"])
    for key in ("[robot] r_base = (1.0, 2.0)", "[robot] qd_max_revolute = 8.0",
                "[robot] base = 'G1'", "[task] ts = 0.01 s", "[optimiser] particles = 100"):
        assert key in text, key
    assert "[robot] chain" not in text and "[objectives]" not in text


def test_the_file_key_mobility_chooses_the_class(tmp_path):
    path = tmp_path / "planar.toml"
    for line, want in (("", "2T1R"), ('mobility = "3T0R"', "3T0R")):
        path.write_text(f'[robot]\nchain = "RRR"\n{line}\n[task]\npath = "planar"\n')
        problem, settings = synthesise.build_problem(path, synthesise.load_config(path))
        assert problem.space.mobility == settings["mobility"] == want
        # self-collision checks by default except for the planar class (links in layers)
        assert (problem.space.collision is None) == (want == "2T1R")
        assert settings["path"] == "planar"
