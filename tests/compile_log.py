"""An inventory of the suite's XLA compilations, per test (opt-in, for tuning the suite's time).

``PKMJAX_COMPILE_LOG=path make test`` (or pytest) appends one JSON line per compilation that
goes through the persistent cache: the test, the program's name and cache key, whether it
was a hit (loaded) or a miss (compiled), and for a miss the backend compile time.  Tests that
compile programs of the same name under different keys are the candidates for sharing one
shape; ``python tests/compile_log.py path`` summarises a log.
"""
import json
import logging
import os
import sys
import time

_MISS = "PERSISTENT COMPILATION CACHE MISS for"
_HIT = "Persistent compilation cache hit for"


class CompileLog(logging.Handler):
    """Collects the cache hit/miss messages of ``jax._src.compiler`` and the backend compile
    durations; ``test`` is the node id of the running test (set by the pytest hooks)."""

    def __init__(self, path):
        super().__init__(logging.DEBUG)
        self.path, self.test, self.pending = path, "<collection>", None

    def emit(self, record):
        msg = record.getMessage()
        for marker, hit in ((_MISS, False), (_HIT, True)):
            if msg.startswith(marker):
                name, key = record.args[0], record.args[1]
                self._flush()
                self.pending = dict(test=self.test, name=name, key=key[-16:], hit=hit,
                                    compile_s=None, t=round(time.time(), 1), pid=os.getpid())
                if hit:
                    self._flush()

    def compile_duration(self, event, seconds, **_):
        if event == "/jax/core/compile/backend_compile_duration" and self.pending is not None:
            self.pending["compile_s"] = round(seconds, 2)
            self._flush()

    def _flush(self):
        if self.pending is not None:
            with open(self.path, "a") as f:
                f.write(json.dumps(self.pending) + "\n")
            self.pending = None


def install(path):
    """Starts logging to ``path``; returns the handler (its ``test`` is set per test)."""
    import jax
    handler = CompileLog(path)
    logger = logging.getLogger("jax._src.compiler")
    logger.setLevel(logging.DEBUG)
    logger.addHandler(handler)
    jax.monitoring.register_event_duration_secs_listener(handler.compile_duration)
    return handler


def summarise(path):
    """Prints the misses by program name: count, distinct keys, compile seconds, and the
    tests that compiled each name under more than one key."""
    rows = [json.loads(line) for line in open(path)]
    by_name = {}
    for r in rows:
        if not r["hit"]:
            by_name.setdefault(r["name"], []).append(r)
    total = sum(r["compile_s"] or 0.0 for v in by_name.values() for r in v)
    hits = sum(r["hit"] for r in rows)
    print(f"{len(rows)} cache lookups, {hits} hits, {len(rows) - hits} misses, "
          f"{total:.0f} s compiling")
    for name, v in sorted(by_name.items(), key=lambda kv: -sum(r["compile_s"] or 0 for r in kv[1])):
        secs = sum(r["compile_s"] or 0.0 for r in v)
        print(f"{secs:8.0f} s  {len(v):4d} misses  {name}")
        if secs > 60:
            for r in sorted(v, key=lambda r: -(r["compile_s"] or 0))[:12]:
                print(f"          {r['compile_s'] or 0:6.1f} s  {r['key']}  {r['test']}")


if __name__ == "__main__":
    summarise(sys.argv[1])
