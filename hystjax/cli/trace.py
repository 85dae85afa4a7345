"""``hystjax trace``: a rod's flux density traced through a field history from a CSV.

    hystjax trace MODEL.json FIELD.csv [-o OUT.csv] [--initial-direction up|down]
                  [--capacity N] [--plot PLOT.png]
"""

from __future__ import annotations

import sys
from pathlib import Path

from ._common import fail, plot_formats


def add_parser(sub):
    """Register the ``trace`` subcommand on an argparse subparsers object."""
    p = sub.add_parser(
        "trace",
        help="trace a rod's flux density for a field history",
        description="Trace B for the field history in FIELD.csv (column H, in the curves' H "
        "unit, one row per accepted step) and write H,B,depth (B in the curves' B unit). MODEL.json "
        "is a reference-curve table or a hystjax-rod-model/1 file.",
    )
    p.add_argument("curves", metavar="MODEL.json",
                   help="rod model: a reference-curve table or a hystjax-rod-model/1 file")
    p.add_argument("field", metavar="FIELD.csv", help="CSV with a column H")
    p.add_argument("-o", "--output", metavar="OUT.csv", help="output CSV (default: stdout)")
    p.add_argument(
        "--initial-direction",
        choices=["up", "down"],
        help="branch of the major loop at the first row (default: from the first change in H)",
    )
    p.add_argument(
        "--capacity", type=int, default=None, help="reversal stack capacity per rod (default 128)"
    )
    p.add_argument("--plot", metavar="PLOT.png", help="also write a B-H plot")
    return p


def run(args) -> int:
    """Run ``hystjax trace``; returns the exit status."""
    import jax.numpy as jnp
    import numpy as np

    from .. import rodmodel, units
    from ..fieldio import columns_csv_text, read_field_csv, write_columns_csv
    from ..hysteresis import DEFAULT_CAPACITY
    from ..modelfile import read_model_file
    from ..tracing import health_messages, trace

    capacity = DEFAULT_CAPACITY if args.capacity is None else args.capacity
    if capacity < 4:
        return fail(f"--capacity must be at least 4, got {capacity}")
    for path, what in ((args.output, "-o"), (args.plot, "--plot")):
        if not path:
            continue
        if not Path(path).resolve().parent.is_dir():
            return fail(f"{what} {path}: folder does not exist")
        if Path(path).is_dir():
            return fail(f"{what} {path}: is a folder, expected a file name")
    if args.plot:
        formats = plot_formats()
        suffix = Path(args.plot).suffix.lower().lstrip(".")
        if suffix not in formats:
            return fail(f"--plot {args.plot}: unknown image type {suffix!r}; use one of "
                        + ", ".join(sorted(formats)))
    doc = read_model_file(args.curves)
    fields = read_field_csv(args.field, "H", min_rows=2)
    fields_oe = units.h_to_oe(fields, doc.h_unit)
    increment = {"up": 1.0, "down": -1.0, None: None}[args.initial_direction]
    result = trace(doc.model, jnp.asarray(fields_oe), initial_increment=increment, capacity=capacity)
    b = units.b_from_g(np.asarray(result.b), doc.b_unit)
    depth = np.asarray(result.depth)
    if not np.all(np.isfinite(b)):
        hint = (f"; check the table with 'hystjax check {args.curves}'"
                if rodmodel.name_of(doc.model) == "ge1964" else "")
        print(f"hystjax: error: {args.curves}: traced B is not finite{hint}", file=sys.stderr)
        return 1
    columns = {"H": fields, "B": b, "depth": depth}
    from .. import __version__

    provenance = {"written_by": f"hystjax {__version__} trace", "curves": args.curves,
                  "curves_provenance": doc.provenance, "field": args.field,
                  "units": f"H in {doc.h_unit}, B in {doc.b_unit}"}
    if args.output:
        write_columns_csv(args.output, columns, provenance)
    else:
        sys.stdout.write(columns_csv_text(columns, provenance))
    if args.plot:
        _plot_trace(args.plot, fields, b, depth, doc.h_unit, doc.b_unit, args.curves)
    for message in health_messages(result.final, name=str(args.field)):
        print(f"hystjax: warning: {message}", file=sys.stderr)
    return 0


def _plot_trace(path, h, b, depth, h_unit, b_unit, title):
    from ..plots import new_figure, save_figure

    fig, (ax_loop, ax_time) = new_figure(1, 2, figsize=(11, 4.5))
    ax_loop.plot(h, b, lw=1.0)
    ax_loop.set_xlabel(f"H [{h_unit}]")
    ax_loop.set_ylabel(f"B [{b_unit}]")
    ax_loop.set_title(f"traced B-H ({Path(title).name})")
    ax_loop.grid(alpha=0.3)
    steps = range(len(h))
    ax_time.plot(steps, b, lw=1.0, label=f"B [{b_unit}]")
    ax_time.set_xlabel("accepted step")
    ax_time.set_ylabel(f"B [{b_unit}]")
    ax_time.grid(alpha=0.3)
    twin = ax_time.twinx()
    twin.step(steps, depth, where="post", color="tab:red", lw=0.8, label="stack depth J")
    twin.set_ylabel("stack depth J", color="tab:red")
    ax_time.set_title("flux density and reversal-stack depth")
    save_figure(fig, path)
