"""The robot: leg chains in modified DH form and the :class:`~pkmjax.model.robot.ParallelRobot`
pytree (:mod:`~pkmjax.model.robot`), the paper's leg chains (:mod:`~pkmjax.model.leg_chains`), base and platform couplings
(:mod:`~pkmjax.model.couplings`), the tube mass model (:mod:`~pkmjax.model.mass`), lower-mobility robots with closed forms
(:mod:`~pkmjax.model.lower_mobility`)."""
from pkmjax.model import couplings, joint_masks, leg_chains, lower_mobility, mass, robot  # noqa: F401
