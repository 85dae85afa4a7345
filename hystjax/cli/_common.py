"""What every ``hystjax`` command shares: the one-line error report and the image types a plot
may be written as."""

from __future__ import annotations

import sys
from pathlib import Path


def fail(message: str) -> int:
    """Print ``hystjax: error: <message>`` on stderr and return the exit status 2 (bad input:
    a one-line message naming the file, field or value and what is wrong, never a traceback)."""
    print(f"hystjax: error: {message}", file=sys.stderr)
    return 2


def plot_formats() -> set[str]:
    """The image types (file suffixes) matplotlib can write."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    return set(FigureCanvasAgg.get_supported_filetypes())


def plot_problem(flag: str, plot) -> str | None:
    """What is wrong with ``FLAG PATH`` for a plot (no such folder, a folder, an image type
    matplotlib cannot write), as a one-line message; None when nothing is."""
    if not Path(plot).resolve().parent.is_dir() or Path(plot).is_dir():
        return f"{flag} {plot}: not a file in an existing folder"
    suffix = Path(plot).suffix.lower().lstrip(".")
    if suffix not in plot_formats():
        return (f"{flag} {plot}: unknown image type {suffix!r}; use one of "
                + ", ".join(sorted(plot_formats())))
    return None
