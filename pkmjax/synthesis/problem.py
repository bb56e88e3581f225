"""A synthesis problem in evosax's shape: design space + task + objectives + limits.

:class:`Problem` evaluates a whole population in one jitted call
(``eval(key, population, state) -> (fitness, state, diagnostics)``, as an evosax problem), so
any evosax algorithm, or :func:`pkmjax.optim.optimise.run`, drives it; :meth:`Problem.evaluate`
reports everything about one design.

Example (a 6-RUS robot on the paper's cube task)::

    import pkmjax as pk

    space = pk.DesignSpace.create("RUS", base="G1", platform="P1", reference_length=0.52,
                                  world_pos=(0.65, 0.35, -0.514))
    problem = pk.Problem(space, pk.make_task(0.0), objectives="energy", limits={"mass": 15.0})
    result = problem.run(pk.OptimiserConfig(population_size=100, generations=30))
    report = problem.evaluate(result.best_x)
    print(report.valid, report.objectives, report.physical)
"""
from __future__ import annotations

import dataclasses
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from pkmjax.backend import precision
from pkmjax.backend.compile import jit
from pkmjax.optim import anchored, optimise
from pkmjax.optim import multiobjective as mo
from pkmjax.optim.config import OptimiserConfig
from pkmjax.sections import catalogue as TC
from pkmjax.sections import tubes as CS
from pkmjax.synthesis import free_rotation as FR
from pkmjax.synthesis import mobility as SM
from pkmjax.synthesis import stages
from pkmjax.synthesis.design import DesignSpace
from pkmjax.synthesis.fitness import Fitness, check_space, design_key, make_design_evaluator
from pkmjax.synthesis.ladder import STAGE_NAMES
from pkmjax.synthesis.objectives import OBJECTIVES, normalised, objective, objective_values
from pkmjax.synthesis.settings import default_limits
from pkmjax.synthesis.types import VALID_BELOW, Diagnostics, FitnessSettings
from pkmjax.task.scenario import Scenario, get_scenario
from pkmjax.task.tasks import Task, make_task

__all__ = ["Problem", "ProblemState", "Report"]


class ProblemState(NamedTuple):
    """evosax-style problem state: the number of populations evaluated."""
    counter: jax.Array


class Report(NamedTuple):
    """Everything about one design (:meth:`Problem.evaluate`).

    Attributes:
        u: (n,) normalised design.
        physical: dict of physical parameters (m, rad).
        fitness: hierarchical fitness (< 1e3: valid).
        valid: bool.
        stage: first violated stage (0: none) and its name (``stage_name``).
        objectives: dict name -> physical value of every objective of the catalogue.
        normalised: dict name -> f_norm of the selected objectives (the fitness's terms).
        diagnostics: :class:`pkmjax.synthesis.fitness.Diagnostics` (numpy).
        q: (T, m, n) joint trajectory of the trajectory IK, or None.
    """
    u: np.ndarray
    physical: dict
    fitness: float
    valid: bool
    stage: int
    stage_name: str
    objectives: dict
    normalised: dict
    diagnostics: Any
    q: np.ndarray | None


class Problem:
    """A synthesis problem.

    Args:
        space: a :class:`~pkmjax.synthesis.design.DesignSpace` (the paper robots:
            :func:`pkmjax.paper.design_space`).
        task: :class:`pkmjax.synthesis.fitness.Task` (default: the scenario's cube at tilt 0).
        objectives: a name, a sequence of names (equal weights) or a dict name -> weight
            (:data:`pkmjax.synthesis.objectives.OBJECTIVES`).
        limits: dict objective name -> largest allowed physical value (e.g. ``{"mass": 15}``).
        scenario: the scenario of the default task and of the energy's scale.
        settings: :class:`pkmjax.synthesis.fitness.FitnessSettings` (solver numerics,
            chunking; ``free_rotation``: the rotation about the tool axis moved per design
            in the null space, :mod:`pkmjax.synthesis.free_rotation`), or for a lower-mobility space (``space.mobility`` 2T1R, 3T0R, 3T1R,
            3T2R: :mod:`pkmjax.synthesis.mobility`, a task of its class required)
            :class:`~pkmjax.synthesis.mobility.ClassSettings`; default: the kind's default.

    The problem computes in float64 unless ``PKMJAX_PRECISION=float32``
    (:mod:`pkmjax.backend.precision`; ``precision``: the one in effect).
    """

    def __init__(self, space: DesignSpace, task: Task | None = None,
                 objectives="energy", limits: dict | None = None,
                 scenario: Scenario | str = "paper", settings=None):
        self.precision = precision.apply_default()
        self.scenario = get_scenario(scenario)
        self.mobility = getattr(space, "mobility", "3T3R")
        self.space = check_space(space) if self.mobility == "3T3R" else SM.class_space(space)
        # validates the names, weights and values (ValueError naming the known objectives)
        self.limits = default_limits(objectives, limits)
        self.objective_names = tuple(n for n, w in zip(OBJECTIVES, self.limits.objective_weights)
                                     if w > 0)
        self.limit_names = tuple(n for n, v in zip(OBJECTIVES, self.limits.objective_limits)
                                 if np.isfinite(v))
        if self.mobility != "3T3R":
            SM.check_class_objectives(self.objective_names + self.limit_names,
                                      "objective/limit", self.space)
        needs = [n for n in self.objective_names + self.limit_names
                 if n == "collision_distance"]
        if needs and self.space.collision is None:
            raise ValueError(f"objective/limit {needs[0]!r} needs a collision model: the design "
                             f"space {self.space.name} has none (paper robots: "
                             f"pkmjax.paper.design_space(name, collision=True))")
        if self.mobility == "3T3R":
            self.settings = FitnessSettings() if settings is None else settings
            make = make_design_evaluator
        else:
            self.settings = SM.ClassSettings() if settings is None else settings
            make = SM.class_evaluator
        if task is None and self.mobility != "3T3R":
            raise ValueError(f"a {self.mobility} problem needs a task of its class (e.g. "
                             f"pkmjax.task.trajectory.pick_and_place_corners)")
        self.task = make_task(0.0, self.scenario) if task is None else task
        self._evaluate = make(self.space, self.scenario, self.settings, with_solution=False)
        # one design's evaluation always returns the joint trajectory as well: one compiled
        # program serves evaluate() with and without it
        self._evaluate_q = make(self.space, self.scenario, self.settings, with_solution=True)

        self.fitness = Fitness(self._evaluate, self.task, self.limits)
        """``fitness(pop (P, n), task=None, limits=None) -> (fitness (P,), Diagnostics)``:
        the function :func:`pkmjax.optim.optimise.run` minimises (task and limits traced)."""

    @property
    def num_dims(self) -> int:
        return self.space.n_dims

    n_dims = num_dims

    stage_names = STAGE_NAMES

    def init(self, key: jax.Array) -> ProblemState:
        del key
        return ProblemState(jnp.asarray(0, jnp.int32))

    def sample(self, key: jax.Array) -> jax.Array:
        """A uniform design (n,) in [0, 1]^n."""
        return jax.random.uniform(key, (self.num_dims,), jnp.result_type(float))

    @partial(jit, static_argnames=("self",))
    def eval(self, key: jax.Array, population: jax.Array, state: ProblemState):
        """Fitness (P,) of a population (P, n) in [0, 1]^n (points outside are clipped, NaN
        become 0.5), the new state, and the :class:`~pkmjax.synthesis.fitness.Diagnostics` (P,)."""
        del key
        f, diag = self.fitness(population)
        return f, ProblemState(state.counter + 1), diag

    def objective_values(self, diag: Diagnostics) -> jax.Array:
        """(..., k) physical values of the selected objectives (the vector a multi-objective
        optimiser minimises)."""
        return objective_values(diag, self.objective_names)

    def objective_scales(self) -> np.ndarray:
        """(k,) f_norm scales of the selected objectives (the scenario's energy scale)."""
        return np.asarray([self.scenario.energy_scale if n == "energy" else objective(n).scale
                           for n in self.objective_names])

    @property
    def multi_objective_fitness(self):
        """``fitness(pop (P, n), task, limits) -> (objectives (P, k), violation (P,),
        Diagnostics)`` for :func:`pkmjax.optim.multiobjective.run_mo`: the normalised values
        f_norm(value / scale) (eq. 23) of the selected objectives, in [0, 1), which order
        designs as their physical values do; the violation is 0 for a valid design and its
        hierarchical fitness (>= 1e3, larger the earlier its stage fails) otherwise, so
        constrained domination ranks invalid designs by how far they got.  Invalid designs'
        objectives are set to 0 (they are never compared)."""
        if getattr(self, "_mo_fitness", None) is None:
            scales = self.objective_scales()
            names = self.objective_names

            def fitness(pop, task, limits):
                diag = self._evaluate(pop, task, limits)
                valid = diag.fitness < VALID_BELOW
                f = jnp.stack([normalised(objective(n), objective(n).value(diag), s)
                               for n, s in zip(names, scales)], -1)
                return (jnp.where(valid[:, None], f, 0.0),
                        jnp.where(valid, 0.0, diag.fitness), diag)

            self._mo_fitness = fitness
        return self._mo_fitness

    def run_pareto(self, config, callback=None, initial=None):
        """Minimise the selected objectives jointly: with an
        :class:`~pkmjax.optim.anchored.AnchoredConfig` (what ``experiments.pareto`` uses by
        default) a PSO per anchored objective and then the multi-objective phase from the
        designs they found (:func:`pkmjax.optim.anchored.run_anchored`: an
        :class:`~pkmjax.optim.anchored.AnchoredResult`); with an
        :class:`~pkmjax.optim.multiobjective.MOConfig` NSGA-II or MOPSO alone from uniform
        designs (:func:`pkmjax.optim.multiobjective.run_mo`: an MOResult).  A reference point
        of 1 per objective by default, the supremum of the normalised values.  The front is
        ``result.archive.x[result.archive.mask]``, each member's Diagnostics in
        ``result.archive.aux``; ``initial``: designs (d, n) to start from (every phase's
        generation 0).  ``callback(gen, record, state)`` after every generation (an anchored
        run: ``callback(phase, gen, record, state)``, phase the objective's index or
        ``"pareto"``)."""
        k = len(self.objective_names)
        if k < 2:
            raise ValueError("a Pareto search needs at least two objectives, got "
                             f"{self.objective_names}; pass e.g. objectives=('energy', 'mass')")
        m = config.mo if isinstance(config, anchored.AnchoredConfig) else config
        if m.reference_point is None:
            m = dataclasses.replace(m, reference_point=(1.0,) * k)
        args = dict(callback=callback, fitness_args=(self.task, self.limits), initial=initial)
        if isinstance(config, anchored.AnchoredConfig):
            return anchored.run_anchored(self.multi_objective_fitness, self.num_dims, k,
                                         dataclasses.replace(config, mo=m), **args)
        return mo.run_mo(self.multi_objective_fitness, self.num_dims, k, m, **args)

    def run(self, config: OptimiserConfig | mo.MOConfig = OptimiserConfig(),
            callback=None, initial=None):
        """Minimise with the optimiser of ``config``: the fitness with
        :func:`pkmjax.optim.optimise.run` for an :class:`~pkmjax.optim.config.OptimiserConfig`
        (PSO, CMA-ES: an :class:`~pkmjax.optim.optimise.OptimiserResult`), the selected
        objectives jointly with :meth:`run_pareto` for an
        :class:`~pkmjax.optim.multiobjective.MOConfig` (NSGA-II, MOPSO: an
        :class:`~pkmjax.optim.multiobjective.MOResult`) or an
        :class:`~pkmjax.optim.anchored.AnchoredConfig`.  Both run one jitted call per
        generation in the same driver (:func:`pkmjax.optim.driver.drive`), sharded over the
        config's ``devices``; ``callback(gen, record, state)`` after every generation;
        ``initial``: designs (d, n) in [0, 1]^n to start from (d <= the population size),
        e.g. the best designs of earlier runs."""
        if isinstance(config, (mo.MOConfig, anchored.AnchoredConfig)):
            return self.run_pareto(config, callback, initial)
        return optimise.run(self.fitness, self.num_dims, config, callback=callback,
                            fitness_args=(self.task, self.limits), initial=initial)

    def evaluate(self, design, task: Task | None = None, with_trajectory: bool = False) -> Report:
        """Every diagnostic of one design u (n,) (and its joint trajectory on request)."""
        u = jnp.asarray(design, jnp.result_type(float))
        if u.shape != (self.num_dims,):
            raise ValueError(f"design must have shape ({self.num_dims},) for {self.space.name} "
                             f"({', '.join(self.space.variables)}), got {u.shape}")
        task = self.task if task is None else task
        diag, q = self._evaluate_q(u[None], task, self.limits)
        q = np.asarray(q[0]) if with_trajectory else None
        return self._report(u, jax.tree.map(lambda v: np.asarray(v[0]), diag), q)

    def report(self, result: optimise.OptimiserResult) -> Report:
        """The :class:`Report` of a run's best design from the diagnostics the swarm computed
        for it (``result.best_aux``): equal to ``evaluate(result.best_x)`` on the problem's
        task, without compiling the evaluator for one design."""
        u = jnp.asarray(result.best_x, jnp.result_type(float))
        return self._report(u, jax.tree.map(np.asarray, result.best_aux), None)

    def design_task(self, design) -> Task:
        """The task design u (n,) runs: the problem's task, or, with a free tool rotation
        (``FitnessSettings.free_rotation``), that task with the design's own null-space
        motion of the rotation about the tool axis (:mod:`pkmjax.synthesis.free_rotation`),
        the task its fitness is the 3T3R fitness of; for a 3T1R or 2T1R problem with
        ``ClassSettings.free_rotation`` likewise (:mod:`pkmjax.synthesis.mobility`)."""
        if self.settings.free_rotation is None:
            return self.task
        u = jnp.asarray(design, jnp.result_type(float))
        if u.shape != (self.num_dims,):
            raise ValueError(f"design must have shape ({self.num_dims},) for {self.space.name}, "
                             f"got {u.shape}")
        if getattr(self, "_design_task", None) is None:
            space, st = self.space, self.settings

            def arrays(u, task, lim):
                if self.mobility == "3T3R":
                    t = FR.design_task(space, st, u, design_key(u, st.seed), task, lim)[2]
                else:
                    t = SM.class_design_task(space, st, u, task, lim)
                return t.corners, t.x, t.xd, t.xdd
            self._design_task = jit(arrays)
        corners, x, xd, xdd = self._design_task(u, self.task, self.limits)
        return self.task._replace(corners=corners, x=x, xd=xd, xdd=xdd)

    def motion(self, design, task: Task | None = None):
        """The robot of design u (n,) and its motion on ``task`` as the dynamics stages see
        it (:func:`pkmjax.synthesis.stages.stage_motion`): (robot, :class:`~pkmjax.dynamics.unified.MotionSoA`
        (T samples), :class:`~pkmjax.dynamics.unified.ConstraintFactors`), the input of
        :mod:`pkmjax.sections.tubes` and :mod:`pkmjax.dynamics.regressor`.  (The motion as a
        differentiable function of the design is :func:`pkmjax.synthesis.sensitivity.design_motion`.)

        Raises:
          ValueError: if the design's trajectory IK fails (it has no complete motion).
        """
        u = jnp.asarray(design, jnp.result_type(float))
        if u.shape != (self.num_dims,):
            raise ValueError(f"design must have shape ({self.num_dims},) for {self.space.name}, "
                             f"got {u.shape}")
        task = self.design_task(u) if task is None else task
        self._only_3t3r("motion")
        phys = self.space.physical(u)
        robot = self.space.robot(phys)
        if getattr(self, "_motion", None) is None:
            self._motion = jit(partial(stages.stage_motion, st=self.settings))
        motion, kin, first_failure = self._motion(
            robot, task, lim=self.limits, key=design_key(u, self.settings.seed),
            r_base=phys["r_base"], r_plf=phys["r_plf"])
        if int(first_failure) < task.n_samples:
            raise ValueError(f"the design's trajectory IK fails at sample {int(first_failure)} "
                             f"of {task.n_samples}: it has no complete motion")
        return robot, motion, kin

    def choose_tubes(self, design, materials=("aluminium",), sizes=TC.METRIC_TUBES,
                     objective: str = "energy", section_space: CS.SectionSpace | None = None,
                     task: Task | None = None) -> TC.TubeChoice:
        """The best link tubes of one design u (n,) for its motion on ``task``: per material
        the continuous optimum and, with ``sizes``, the best catalogue tubes
        (:func:`pkmjax.sections.catalogue.choose_tubes`).  ``section_space``: the tube classes
        and bounds (default: the design space's cross-section design, else one tube for all
        links in the default bounds).  The kinematic stages do not depend on the tubes, so a
        valid design stays valid with admissible tubes unless a limit on the mass, forces or
        energy binds (check with a joint-mode design space).

        Raises:
          ValueError: if the design's trajectory IK fails (it has no motion to size).
        """
        task = self.design_task(design) if task is None else task
        robot, motion, kin = self.motion(design, task)
        n = self.space.chain.n_joints
        if section_space is None:
            section_space = (self.space.sections.space if self.space.sections is not None
                             else CS.single_class(n))
        return TC.choose_tubes(robot, motion, kin, section_space.validate(n), task.dt,
                               materials, objective, sizes, self.space.mass_model)

    def _only_3t3r(self, what: str):
        if self.mobility != "3T3R":
            raise ValueError(f"{what} is the 3T3R stages' motion (structure of arrays, the "
                             f"section optimisation's input): not available for "
                             f"{self.mobility} robots yet")

    def _report(self, u, diag, q) -> Report:
        values = {n: float(o.value(diag)) for n, o in OBJECTIVES.items()}
        norm = {n: float(normalised(objective(n), values[n], scale))
                for n, scale in zip(self.objective_names, self.objective_scales())}
        stage = int(diag.stage)
        phys = {k: float(v) for k, v in self.space.physical(u).items()}
        return Report(np.asarray(u), phys, float(diag.fitness), float(diag.fitness) < VALID_BELOW,
                      stage, "valid" if stage == 0 else self.stage_names[stage - 1], values,
                      norm, diag, q)

