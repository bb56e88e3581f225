"""The task: jerk-limited point-to-point profiles (:mod:`~pkmjax.task.double_s`), reference
trajectories (:mod:`~pkmjax.task.trajectory`), scenarios (:mod:`~pkmjax.task.scenario`) and the
synthesis task (:mod:`~pkmjax.task.tasks`)."""
from pkmjax.task import double_s, scenario, tasks, trajectory  # noqa: F401
