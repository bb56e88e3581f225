"""What every command line of ``experiments`` shares: the exit status and the error message
of bad input."""
from __future__ import annotations

import sys

__all__ = ["run_command"]


def run_command(main) -> None:
    """Exit with main()'s status; a ValueError (bad input) prints ``error: ...`` and exits 2."""
    try:
        sys.exit(main())
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
