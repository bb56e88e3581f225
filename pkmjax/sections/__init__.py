"""Link cross-sections: tube design for a fixed motion (:mod:`~pkmjax.sections.tubes`), the
differentiable inner optimum (:mod:`~pkmjax.sections.sensitivity`), standard tubes and
materials (:mod:`~pkmjax.sections.catalogue`)."""
from pkmjax.sections import catalogue, sensitivity, tubes  # noqa: F401
