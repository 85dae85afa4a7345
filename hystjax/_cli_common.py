"""What every ``hystjax`` command shares: the one-line error report."""

from __future__ import annotations

import sys


def fail(message: str) -> int:
    """Print ``hystjax: error: <message>`` on stderr and return the exit status 2 (bad input:
    a one-line message naming the file, field or value and what is wrong, never a traceback)."""
    print(f"hystjax: error: {message}", file=sys.stderr)
    return 2
