"""``hystjax check``: a reference-curve table validated, its unphysical branches reported.

    hystjax check CURVES.json
"""

from __future__ import annotations


def add_parser(sub):
    """Register the ``check`` subcommand on an argparse subparsers object."""
    c = sub.add_parser(
        "check",
        help="validate a reference-curve table and report unphysical branches",
        description="Validate CURVES.json and report branches that are not monotonic, curves "
        "out of order, and a curve 1 that misses the tip.",
    )
    c.add_argument("curves", metavar="CURVES.json")
    return c


def run(args) -> int:
    """Run ``hystjax check``; returns the exit status."""
    from ..curves import check_curves, read_curves_file

    doc = read_curves_file(args.curves)
    findings = check_curves(doc.curves)
    k, n = doc.curves.coefficients.shape
    print(f"{args.curves}: {k} curves of degree {n - 1}, tip {float(doc.curves.h_tip):.6g} Oe, "
          f"{float(doc.curves.b_tip):.6g} G")
    for line in findings:
        print(f"{args.curves}: {line}")
    if not findings:
        print(f"{args.curves}: every branch is monotonic and ordered over its usable range, and "
              "the major loop does not cross itself")
    return 0
