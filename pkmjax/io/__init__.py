"""Files: the MuJoCo export (:mod:`~pkmjax.io.mjcf`)."""
from pkmjax.io import mjcf  # noqa: F401
