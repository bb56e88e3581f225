"""pkmjax: dimensional synthesis of parallel robots in JAX.

Importing pkmjax enables float64 (``jax_enable_x64``), the default of every entry point; the
kernels are dtype-generic, so a robot cast with :func:`pkmjax.robot.astype` to float32 runs in
float32 (e.g. on accelerators).  It changes no environment variable.  On AVX-512 hosts, call
:func:`pkmjax.cap_cpu_isa` before the first JAX computation (the command-line tools do): it
caps XLA's CPU instruction set at AVX2, where XLA's AVX-512 elementwise loops run about 2x
slower.
"""
from .compile import cap_cpu_isa, jit

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

from . import (  # noqa: E402
    soa, linalg, singular, leg_kinematics, kinematics, ik, ik_trajectory, mass, leg_dynamics, dynamics,
    regressor, cross_section, section_sensitivity, tube_catalogue,
)
from .robot import (  # noqa: E402
    LegChain, ParallelRobot, make_robot, with_inertia, stack_robots, index_robot, astype,
    base_circular, base_pairwise_pyramid, platform_circular, platform_pairwise, frames_from_list,
    euler_xyz, LEG_CHAINS,
)
from .kinematics import (  # noqa: E402
    leg_forward_kinematics, leg_geometric_jacobian, constraints, constraint_jacobians,
    full_inverse_jacobian, inverse_jacobian, joint_velocities, joint_accelerations,
    inverse_jacobian_dot_xd,
)
from .ik import IKSettings, pose_ik  # noqa: E402
from .ik_trajectory import trajectory_ik  # noqa: E402

__version__ = "0.1.0"

from .design import DesignSpace, LEG_CATALOGUE  # noqa: E402
from .objectives import OBJECTIVES  # noqa: E402
from .fitness import Task, make_task, FitnessSettings, default_limits  # noqa: E402
from .problem import Problem, Report  # noqa: E402
from . import couplings, distance, collision, export, multiobjective, optimise, pareto  # noqa: E402
from .collision import CollisionModel  # noqa: E402

__all__ = [
    # configuration
    "cap_cpu_isa", "jit",
    # modules, in pipeline order
    "soa", "linalg", "singular", "leg_kinematics", "kinematics", "ik", "ik_trajectory", "mass", "leg_dynamics",
    "dynamics", "regressor", "cross_section", "section_sensitivity", "tube_catalogue", "couplings", "distance", "collision", "export", "optimise", "pareto", "multiobjective",
    # the robot model
    "LegChain", "ParallelRobot", "make_robot", "with_inertia", "stack_robots", "index_robot",
    "astype", "base_circular", "base_pairwise_pyramid", "platform_circular",
    "platform_pairwise", "frames_from_list", "euler_xyz", "LEG_CHAINS",
    # kinematics and inverse kinematics
    "leg_forward_kinematics", "leg_geometric_jacobian", "constraints", "constraint_jacobians",
    "full_inverse_jacobian", "inverse_jacobian", "joint_velocities", "joint_accelerations",
    "inverse_jacobian_dot_xd", "IKSettings", "pose_ik", "trajectory_ik",
    # synthesis
    "DesignSpace", "LEG_CATALOGUE", "OBJECTIVES", "Task", "make_task", "FitnessSettings",
    "default_limits", "Problem", "Report", "CollisionModel",
]
