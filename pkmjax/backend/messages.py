"""Error messages that name what is known: ``suggest`` for an unknown name."""
from __future__ import annotations

import difflib

__all__ = ["suggest"]


def suggest(name: str, choices) -> str:
    """``"unknown name 'x'. Did you mean ...? Known: ..."``: the close matches among
    ``choices`` (an iterable of names) and all of them, for a ValueError's message."""
    close = difflib.get_close_matches(name, list(choices), n=3, cutoff=0.4)
    hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    return f"unknown name {name!r}.{hint} Known: {', '.join(sorted(choices))}."
