"""Inverse dynamics (paper Sec. 2.2-2.5): the legs' RNEA (:mod:`~pkmjax.dynamics.rnea`), the
unified inverse dynamics with cut wrenches, stress, energy and condition number
(:mod:`~pkmjax.dynamics.unified`), its regressor form (:mod:`~pkmjax.dynamics.regressor`) and
the leg-major trajectory stages (:mod:`~pkmjax.dynamics.legwise`)."""
from pkmjax.dynamics import legwise, regressor, rnea, unified  # noqa: F401
