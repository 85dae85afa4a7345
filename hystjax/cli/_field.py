"""The geomagnetic-field flags that ``simulate``, ``sweep`` and ``calibrate`` share: the field
model, the IGRF degree, a user's Gauss-coefficient file or dipole and the Earth held still
(:mod:`hystjax.environment`), put into a preset's ``"run"`` settings."""

from __future__ import annotations

import math
from pathlib import Path


def add_field_arguments(parser) -> None:
    """Register --field, --field-degree, --gauss-file, --dipole-gauss and --no-earth-rotation."""
    parser.add_argument("--field", choices=["dipole", "axial-dipole", "igrf"],
                        help="geomagnetic field model: IGRF's tilted centred dipole, its axial (g10) "
                        "term alone, or IGRF-14 in full (default: the preset's)")
    parser.add_argument("--field-degree", type=int, metavar="N",
                        help="IGRF expansion to degree N, 1 to 13 (with --field igrf; default 13)")
    parser.add_argument("--gauss-file", metavar="FILE",
                        help="fly these Gauss coefficients (an IAGA SHC file, as IGRF and CHAOS "
                        "are distributed, or hystjax-igrf/1 JSON) instead of the packaged IGRF-14 "
                        "(with --field igrf)")
    parser.add_argument("--dipole-gauss", metavar="G10,G11,H11",
                        help="fly a centred dipole of these Gauss coefficients (nT), constant in "
                        "time, instead of IGRF's (with the dipole field)")
    parser.add_argument("--no-earth-rotation", action="store_true",
                        help="hold the Earth-fixed frame at its epoch orientation (for comparisons "
                        "with tools that keep the planet frame inertial)")


def apply_field_options(args, run_cfg: dict) -> str | None:
    """Put --field, --field-degree, --gauss-file, --dipole-gauss and --no-earth-rotation into the
    run settings; the one-line message naming the flag when they do not fit the field, else
    None."""
    from ..environment import MAX_DEGREE, check_field
    from ..shc import GaussFileError

    if args.field is not None:
        run_cfg["field"] = args.field
    if args.field_degree is not None:
        if not 1 <= args.field_degree <= MAX_DEGREE:
            return f"--field-degree {args.field_degree}: must be from 1 to {MAX_DEGREE} (IGRF-14's degrees)"
        if run_cfg["field"] != "igrf":
            return (f"--field-degree {args.field_degree}: applies to --field igrf only (the field "
                    f"is {run_cfg['field']!r})")
        run_cfg["field_degree"] = args.field_degree
    if args.gauss_file is not None:
        if run_cfg["field"] != "igrf":
            return (f"--gauss-file {args.gauss_file}: applies to --field igrf only (the field is "
                    f"{run_cfg['field']!r})")
        run_cfg["field_file"] = args.gauss_file
    if args.dipole_gauss is not None:
        try:
            gauss = tuple(float(v) for v in args.dipole_gauss.split(","))
        except ValueError:
            gauss = ()
        if run_cfg["field"] != "dipole":
            return (f"--dipole-gauss {args.dipole_gauss}: applies to --field dipole only (the "
                    f"field is {run_cfg['field']!r})")
        if len(gauss) != 3 or not all(math.isfinite(g) for g in gauss) or not any(gauss):
            return (f"--dipole-gauss {args.dipole_gauss!r}: give three finite numbers G10,G11,H11 "
                    "in nT, not all zero (e.g. -29350,-1410,4545)")
        run_cfg["dipole_gauss_nT"] = list(gauss)
    if args.no_earth_rotation:
        run_cfg["earth_rotation"] = False
    gauss = run_cfg.get("dipole_gauss_nT")
    try:
        check_field(run_cfg["field"], run_cfg.get("field_degree"),
                    None if gauss is None else tuple(float(g) for g in gauss),
                    run_cfg.get("field_file"))
    except GaussFileError as exc:
        return f"--gauss-file {exc}"
    except ValueError as exc:
        flag = "--field-degree" if "degree" in str(exc) else "--field"
        return f"{flag}: {exc}"
    return None



def field_label(config) -> str:
    """The field settings in a few words, for plot titles: e.g. "igrf (degree 5) field,
    Earth held"."""
    if config.field_file is not None:
        degree = "" if config.field_degree is None else f", degree {config.field_degree}"
        label = f"{Path(config.field_file).name} ({config.field}{degree}) field"
    elif config.field == "igrf" and config.field_degree is not None:
        label = f"igrf (degree {config.field_degree}) field"
    elif config.dipole_gauss_nT is not None:
        g10, g11, h11 = config.dipole_gauss_nT
        label = f"dipole (g10 {g10:g}, g11 {g11:g}, h11 {h11:g} nT) field"
    else:
        label = f"{config.field} field"
    return label if config.earth_rotation else label + ", Earth held"
