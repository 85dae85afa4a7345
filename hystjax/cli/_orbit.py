"""The element-set flags that ``simulate``, ``sweep`` and ``calibrate`` share: ``--tle`` and
``--omm`` fly an element set by SGP4 (:mod:`hystjax.sgp4`) instead of the preset's Keplerian
orbit, put into the preset's ``"orbit"`` as plain numbers."""

from __future__ import annotations


def add_orbit_arguments(parser) -> None:
    """Register --tle and --omm (one or the other)."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--tle", metavar="FILE", help="fly the orbit of this two-line element set "
                       "(the first in the file) by SGP4, from its epoch, instead of the preset's")
    group.add_argument("--omm", metavar="FILE", help="the same from an orbit mean-elements "
                       "message (CCSDS OMM in JSON, CSV or XML, as CelesTrak writes it)")


def apply_orbit_options(args, preset: dict) -> str | None:
    """Replace ``preset["orbit"]`` by the element set of --tle or --omm (the run then starts at
    its epoch, and t counts from it); the one-line message naming the flag and the file when it
    cannot be read, else None."""
    if not (args.tle or args.omm):
        return None
    from .. import sgp4
    from ..orbit import days_to_datetime

    flag, path = ("--tle", args.tle) if args.tle else ("--omm", args.omm)
    try:
        elements, name = sgp4.read(path, "tle" if args.tle else "omm")
    except sgp4.ElementSetError as exc:
        return f"{flag} {exc}"
    preset["orbit"] = {
        "sgp4": sgp4.to_dict(elements),
        "model": "SGP4 (near-Earth; TEME taken as ECI)",
        "element_set": str(path),
        "object_name": name,
        "epoch_utc": days_to_datetime(float(elements.epoch)).isoformat(),
        "t_counts_from": "the element set's epoch",
    }
    return None


def orbit_label(preset: dict) -> str:
    """' in the orbit of NAME (SGP4)' for an element-set orbit, '' otherwise (plot titles)."""
    o = preset["orbit"]
    if "sgp4" not in o:
        return ""
    return f" in the orbit of {o.get('object_name') or 'the element set'} (SGP4)"
