"""Standard tubes for the runs of a tilt-sweep study (``experiments.standard_tubes``): per
valid run and material, the continuous optimum and the best catalogue tubes
(:meth:`pkmjax.synthesis.problem.Problem.choose_tubes`)."""
from __future__ import annotations

from pkmjax.paper.sweep import design_space
from pkmjax.synthesis.problem import Problem
from pkmjax.task.tasks import make_task

__all__ = ["FIELDS", "size_run"]

# the columns of standard_tubes.csv (lengths in mm, several tubes separated by ';')
FIELDS = ("robot", "nominal_tilt_deg", "repetition", "mode", "material", "run_energy_J",
          "run_tubes_mm", "D_mm", "t_mm", "energy_J", "stress_ratio", "mass_kg",
          "std_D_mm", "std_t_mm", "std_energy_J", "std_stress_ratio", "std_mass_kg",
          "std_feasible")


def _mm(a):
    return ";".join(f"{1e3 * float(v):.3f}" for v in a)


def size_run(rec: dict, settings: dict, materials, log=print) -> list[dict]:
    """The rows of one run record (a valid design) for every material."""

    row = rec["row"]
    space = design_space(row["robot"], settings)
    task = make_task(float(row["nominal_tilt_deg"]), settings["scenario"],
                     ts=settings.get("ts", 0.01))
    objective = (settings.get("sections") or {}).get("objective", "energy")
    problem = Problem(space, task, scenario=settings["scenario"])
    choice = problem.choose_tubes(rec["u"], materials=materials, objective=objective)
    rows = []
    for name in choice.continuous:
        c, s = choice.continuous[name], choice.standard[name]
        rows.append(dict(
            robot=row["robot"], nominal_tilt_deg=row["nominal_tilt_deg"],
            repetition=row["repetition"], mode=(settings.get("sections") or {}).get(
                "mode", "fixed"), material=name, run_energy_J=row["energy_J"],
            run_tubes_mm=";".join(_mm(t) for t in rec.get("tubes_m", [])),
            D_mm=_mm(c.sections[:, 0]), t_mm=_mm(c.sections[:, 1]),
            energy_J=float(c.values.energy), stress_ratio=float(c.values.stress_ratio),
            mass_kg=float(c.values.mass), std_D_mm=_mm(s.sections[:, 0]),
            std_t_mm=_mm(s.sections[:, 1]), std_energy_J=float(s.values.energy),
            std_stress_ratio=float(s.values.stress_ratio), std_mass_kg=float(s.values.mass),
            std_feasible=bool(s.feasible)))
        log(f"  {name:<17} continuous D {rows[-1]['D_mm']} t {rows[-1]['t_mm']} mm: "
            f"{rows[-1]['energy_J']:.2f} J | standard D {rows[-1]['std_D_mm']} t "
            f"{rows[-1]['std_t_mm']} mm: {rows[-1]['std_energy_J']:.2f} J, ratio "
            f"{rows[-1]['std_stress_ratio']:.3f}")
    return rows
