"""Inverse dynamics (paper Sec. 2.2-2.5): the legs' RNEA (:mod:`~pkmjax.dynamics.rnea`), the
unified inverse dynamics with cut wrenches, stress, energy and condition number
(:mod:`~pkmjax.dynamics.unified`), its regressor form (:mod:`~pkmjax.dynamics.regressor`),
the leg-major trajectory stages (:mod:`~pkmjax.dynamics.legwise`) and the actuator forces of
lower-mobility robots (:mod:`~pkmjax.dynamics.mobility`)."""
from pkmjax.dynamics import legwise, mobility, regressor, rnea, unified  # noqa: F401
