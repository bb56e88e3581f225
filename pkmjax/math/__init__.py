"""Small-matrix algebra over a batch axis: structure-of-arrays vectors and matrices
(:mod:`~pkmjax.math.soa`), the unrolled LU (:mod:`~pkmjax.math.linalg`), rotations
(:mod:`~pkmjax.math.rotations`) and singular values by one-sided Jacobi
(:mod:`~pkmjax.math.singular`)."""
from pkmjax.math import linalg, rotations, singular, soa  # noqa: F401
