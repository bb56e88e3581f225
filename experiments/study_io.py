"""Files of a study directory: atomic writes, the settings check, the results table."""
from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path


def atomic_write(path: Path, text: str):
    """Write ``text`` to ``path`` via a temporary file and a rename (never half a file)."""
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def check_study(out: Path, settings: dict):
    """Write ``out/study.json``, or check that the one there holds the same settings."""
    meta = out / "study.json"
    if meta.exists():
        old = json.loads(meta.read_text())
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


def init_jax(cache_dir: str | None, jobs: int = 1):
    """The command-line tools' JAX setup, before the first computation: the CPU instruction
    set cap (:func:`pkmjax.cap_cpu_isa`), one CPU device per core for each of ``jobs``
    processes (:func:`pkmjax.compile.use_cpu_cores`; the optimiser shards its generations
    over them), float64 and the persistent compilation cache in ``cache_dir`` (None or ''
    for none)."""
    import os

    import pkmjax
    from pkmjax.compile import use_cpu_cores
    pkmjax.cap_cpu_isa()
    use_cpu_cores(jobs)
    import jax
    jax.config.update("jax_enable_x64", True)
    if cache_dir:
        jax.config.update("jax_compilation_cache_dir", os.path.expanduser(cache_dir))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 2.0)


def run_command(main) -> None:
    """Exit with main()'s status; a ValueError (bad input) prints ``error: ...`` and exits 2."""
    import sys
    try:
        sys.exit(main())
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
