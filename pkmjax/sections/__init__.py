"""Link cross-sections: the tube classes and design modes (:mod:`~pkmjax.sections.space`),
tube design for a fixed motion (:mod:`~pkmjax.sections.tubes`), the differentiable inner
optimum (:mod:`~pkmjax.sections.sensitivity`), standard tubes and materials
(:mod:`~pkmjax.sections.catalogue`)."""
from pkmjax.sections import catalogue, sensitivity, space, tubes  # noqa: F401
