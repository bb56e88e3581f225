"""pkmjax: dimensional synthesis of parallel robots in JAX.

Importing pkmjax changes no JAX setting and no environment variable.  Float64 is the default
of every entry point: building a robot, design space, task or :class:`Problem`, and the
command-line tools, switch ``jax_enable_x64`` on unless ``PKMJAX_PRECISION=float32``
(:mod:`pkmjax.backend.precision`; :func:`enable_float64` switches it on explicitly).  The
kernels are dtype-generic, so with ``PKMJAX_PRECISION=float32`` everything runs in float32
(e.g. on accelerators).  On AVX-512
hosts, call :func:`pkmjax.cap_cpu_isa` before the first JAX computation (the command-line
tools do): it caps XLA's CPU instruction set at AVX2, where XLA's AVX-512 elementwise loops
run about 2x slower.

The subpackages follow the layers, each importing only those below it (``tests/test_layers.py``):

- :mod:`pkmjax.backend` (compilation, devices, messages) and :mod:`pkmjax.math`
  (structure-of-arrays algebra, unrolled LU, rotations, singular values);
- :mod:`pkmjax.model`: the robot (leg chains, couplings, mass model);
- :mod:`pkmjax.kinematics`: leg kinematics, the full kinematic constraints, pose and
  trajectory IK;
- :mod:`pkmjax.dynamics` (RNEA, unified inverse dynamics, regressor) and
  :mod:`pkmjax.collision` (capsules, distances);
- :mod:`pkmjax.sections`: link tubes (cross-section design, catalogue, materials);
- :mod:`pkmjax.task`: trajectories, tasks, scenarios;
- :mod:`pkmjax.synthesis`: design spaces, the fitness ladder, objectives, problems,
  gradient refinement;
- :mod:`pkmjax.optim`: PSO, CMA-ES, NSGA-II, MOPSO and their driver (needs only backend);
- :mod:`pkmjax.io` (MJCF export, synthesis files, study files), :mod:`pkmjax.structures`
  (leg-chain and robot structures of every class), :mod:`pkmjax.paper` (the paper's four
  robots, the tilt sweep) and :mod:`pkmjax.viz` (figures) on top.

The top level holds the names of the workflow; everything else has one path, in its module.
"""
from pkmjax import (  # noqa: E402
    backend,
    collision,
    dynamics,
    io,
    kinematics,
    math,
    model,
    optim,
    paper,
    sections,
    structures,
    synthesis,
    task,
)
from pkmjax.backend.compile import cap_cpu_isa, jit
from pkmjax.backend.precision import enable_float64
from pkmjax.collision.capsules import CollisionModel  # noqa: E402
from pkmjax.io.mjcf import to_mjcf, write_mjcf  # noqa: E402
from pkmjax.model.robot import LegChain, ParallelRobot, make_robot  # noqa: E402
from pkmjax.optim.anchored import AnchoredConfig  # noqa: E402
from pkmjax.optim.config import OptimiserConfig  # noqa: E402
from pkmjax.optim.multiobjective import MOConfig  # noqa: E402
from pkmjax.synthesis.design import DesignSpace  # noqa: E402
from pkmjax.synthesis.problem import Problem, Report  # noqa: E402
from pkmjax.synthesis.types import FitnessSettings  # noqa: E402
from pkmjax.task.tasks import Task, make_task  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    # compilation
    "cap_cpu_isa", "jit", "enable_float64",
    # the subpackages, in layer order (pkmjax.viz, which imports matplotlib, on request)
    "backend", "math", "model", "kinematics", "dynamics", "collision", "sections", "task",
    "synthesis", "optim", "io", "structures", "paper",
    # the workflow
    "LegChain", "ParallelRobot", "make_robot", "CollisionModel", "Task", "make_task",
    "FitnessSettings", "DesignSpace", "Problem", "Report", "OptimiserConfig", "MOConfig",
    "AnchoredConfig",
    "to_mjcf", "write_mjcf",
]
