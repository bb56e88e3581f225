"""Files: the MuJoCo export (:mod:`~pkmjax.io.mjcf`, a design with its trajectory:
:mod:`~pkmjax.io.design_export`), MuJoCo's checks of it (:mod:`~pkmjax.io.mujoco_check`) and
its simulation with the exported controller (:mod:`~pkmjax.io.simulate`),
synthesis files (:mod:`~pkmjax.io.synthesis_file`), study files (:mod:`~pkmjax.io.study`),
worker processes (:mod:`~pkmjax.io.workers`) and the command lines' exit
(:mod:`~pkmjax.io.cli`)."""
from pkmjax.io import (  # noqa: F401
    cli,
    design_export,
    mjcf,
    mujoco_check,
    simulate,
    study,
    synthesis_file,
    workers,
)
