"""Files of a study directory: atomic writes, the settings check, the results table, the
best designs of earlier runs."""
from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import numpy as np

__all__ = ["atomic_write", "check_study", "read_results", "write_results", "best_designs"]


def atomic_write(path: Path, text: str):
    """Write ``text`` to ``path`` via a temporary file and a rename (never half a file)."""
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def check_study(out: Path, settings: dict):
    """Write ``out/study.json``, or check that the one there holds the same settings (as
    JSON holds them: tuples are lists there, so the settings are compared after a round
    trip through JSON)."""
    meta = out / "study.json"
    if meta.exists():
        old = json.loads(meta.read_text())
        settings = json.loads(json.dumps(settings))
        if old != settings:
            diff = {k: (old.get(k), settings.get(k)) for k in set(old) | set(settings)
                    if old.get(k) != settings.get(k)}
            raise ValueError(
                f"output directory {out} holds results of a different study (differs in "
                + ", ".join(f"{k}: {o!r} there vs {n!r} now" for k, (o, n) in sorted(diff.items()))
                + "); choose another --out or delete it")
    else:
        atomic_write(meta, json.dumps(settings, indent=1))


def read_results(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path) as f:
        return list(csv.DictReader(f))


def write_results(path: Path, rows: list[dict], fields: list[str]):
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields)
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k, "") for k in fields})
    atomic_write(path, buf.getvalue())


def best_designs(studies, robot: str, n_dims: int, tilt=None, other_than=None, limit=None):
    """The valid best designs (d, n) in [0, 1]^n of one paper robot in tilt-sweep study
    directories (their ``runs/<robot>_<tilt>_<rep>.json``); with ``limit``, the ones of
    lowest fitness.

    Args:
        studies: a study directory or a list of them.
        robot: paper robot key (I, II, III, IV).
        n_dims: n; runs of another design space (other length of ``u``) are skipped.
        tilt: only runs at this nominal tilt [deg] (None: every tilt).
        other_than: leave out runs at this nominal tilt [deg] (None: leave out none).
        limit: at most this many designs (those of lowest fitness).

    Returns:
        (d, n) array, in the order of the studies and their run files.
    """
    studies = [studies] if isinstance(studies, (str, Path)) else list(studies)
    found = []
    for study in studies:
        for p in sorted(Path(study, "runs").glob(f"{robot}_*.json")):
            rec = json.loads(p.read_text())
            row = rec["row"]
            angle = float(row["nominal_tilt_deg"])
            if (row.get("valid") not in (True, "True") or len(rec["u"]) != n_dims
                    or (tilt is not None and angle != float(tilt))
                    or (other_than is not None and angle == float(other_than))):
                continue
            found.append((float(row["best_fitness"]), len(found), rec["u"]))
    kept = sorted(sorted(found)[:limit], key=lambda t: t[1])
    return np.asarray([u for _, _, u in kept], float).reshape(-1, n_dims)
