"""Small-matrix algebra over a batch axis: structure-of-arrays vectors and matrices
(:mod:`~pkmjax.math.soa`), the unrolled LU (:mod:`~pkmjax.math.linalg`), rotations
(:mod:`~pkmjax.math.rotations`), singular values by one-sided Jacobi
(:mod:`~pkmjax.math.singular`) and uniform draws equal across precisions
(:mod:`~pkmjax.math.random`)."""
from pkmjax.math import linalg, random, rotations, singular, soa  # noqa: F401
