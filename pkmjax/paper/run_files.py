"""The run files of the command lines read back: a tilt sweep's (``runs/<robot>_<tilt>_<k>.json``
beside its ``study.json``) or a synthesis's (``experiments.synthesise``, with the file it was
made from), as the design space, task and design vector they hold (``experiments.export``,
``experiments.simulate``)."""
from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

from pkmjax.io import synthesis_file as syn
from pkmjax.paper.sweep import design_space
from pkmjax.synthesis.settings import default_limits
from pkmjax.task.redundancy import resample_rotation
from pkmjax.task.tasks import make_task

__all__ = ["RunDesign", "load_run"]


class RunDesign(NamedTuple):
    """A run file's design: its space, task, design vector u (n,), the tubes a nested
    cross-section design chose (C, 2) or None, a label, a description and the problem's
    :class:`~pkmjax.synthesis.types.Limits`."""
    space: object
    task: object
    u: list
    tubes: list | None
    label: str
    what: str
    limits: object


def load_run(run: Path, space_file: Path | None = None, ts: float | None = None) -> RunDesign:
    """The design of a tilt sweep's run file (``row.robot``, ``row.nominal_tilt_deg``,
    ``u``; the ``study.json`` beside ``runs/`` gives the scenario and the sample time) or,
    with ``space_file``, of a synthesis run's (``experiments.synthesise``); the task sampled
    at ``ts`` (s; default the study's)."""
    run = Path(run)
    if not run.exists():
        raise ValueError(f"{run}: no such run file")
    rec = json.loads(run.read_text())
    study = run.parent.parent / "study.json"
    st = json.loads(study.read_text()) if study.exists() else {}
    if space_file is not None:
        cfg = syn.load_config(Path(space_file))
        if st:  # the study's free-rotation mode (a command line may have overridden the file's)
            cfg = syn.with_free_rotation(cfg, st.get("free_rotation", "fixed"))
        problem, _ = syn.build_problem(Path(space_file), cfg,
                                       ts if ts is not None else st.get("ts"))
        if list(problem.space.variables) != rec.get("variables"):
            raise ValueError(f"{space_file}: its design space's variables "
                             f"{list(problem.space.variables)} are not the run's "
                             f"{rec.get('variables')}")
        space, task, what = problem.space, problem.task, problem.space.label
        if problem.settings.free_rotation is not None:
            task = _design_task(problem, space_file, cfg, st, rec["u"], ts)
        limits = problem.limits
    else:
        if "robot" not in rec.get("row", {}):
            raise ValueError(f"{run}: not a tilt sweep's run file; for a synthesis run pass "
                             f"its file with --space")
        robot, tilt = rec["row"]["robot"], float(rec["row"]["nominal_tilt_deg"])
        scenario = st.get("scenario", "paper")
        space = design_space(robot, dict(st, scenario=scenario))
        task = make_task(tilt, scenario, ts=ts if ts is not None else st.get("ts", 0.01))
        what = f"{space.label}, tilt {tilt:g} deg"
        limits = default_limits()
    # the label names files: no spaces in it
    label = f"{space.label}_{run.stem}".replace(" ", "_")
    return RunDesign(space, task, rec["u"], rec.get("tubes_m"), label,
                     what, limits)


def _design_task(problem, space_file, cfg, st, u, ts):
    """A free-rotation design's task (pkmjax.synthesis.free_rotation) at ``ts``: the rotation
    its synthesis computed at the study's step, resampled onto ``ts`` where that differs
    (:func:`pkmjax.task.redundancy.resample_rotation`: the flow's discrete motion depends on
    its step, so it is not integrated again at a simulator's)."""
    ts_run = st.get("ts", problem.task.dt)
    if ts is None or abs(float(ts) - float(ts_run)) <= 1e-12:
        return problem.design_task(u)
    coarse, _ = syn.build_problem(Path(space_file), cfg, ts_run)
    return resample_rotation(coarse.design_task(u), coarse.task, problem.task)
