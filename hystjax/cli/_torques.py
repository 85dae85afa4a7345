"""The surface-torque flags that ``simulate``, ``sweep`` and ``calibrate`` share: solar radiation
pressure, the aerodynamic torque and the solar activity that sets the air's density
(:mod:`hystjax.solar_pressure`, :mod:`hystjax.aerodynamics`, :mod:`hystjax.atmosphere`), put
into a preset's ``"run"`` settings."""

from __future__ import annotations


def add_torque_arguments(parser) -> None:
    """Register --solar-pressure/--no-solar-pressure, --aero/--no-aero and --solar-flux."""
    import argparse

    parser.add_argument("--solar-pressure", action=argparse.BooleanOptionalAction, default=None,
                        help="add (or, with --no-solar-pressure, leave out) the "
                        "solar-radiation-pressure torque on the preset's facets, with the "
                        "Earth's shadow (default: the preset's; quetzal1 and low3u have facets)")
    parser.add_argument("--aero", action=argparse.BooleanOptionalAction, default=None,
                        help="add (or, with --no-aero, leave out) the aerodynamic torque of "
                        "free-molecular flow on the preset's facets, the air turning with the "
                        "Earth (default: the preset's)")
    parser.add_argument("--solar-flux", metavar="F107",
                        help="solar activity for the air's density: F10.7 in sfu, 65 to 250, or "
                        "low (65), moderate (140), high (250) (default: the preset's, else "
                        "moderate)")


def apply_torque_options(args, preset: dict) -> str | None:
    """Put --[no-]solar-pressure, --[no-]aero and --solar-flux into ``preset["run"]``; the one-line
    message naming the flag when the preset cannot take them, else None."""
    from ..atmosphere import check_activity

    run_cfg = preset["run"]
    for flag, on, key in (("--solar-pressure", args.solar_pressure, "solar_pressure"),
                          ("--aero", args.aero, "aerodynamic")):
        if on is None:
            continue
        if on and "facets" not in preset["spacecraft"]:
            return (f"{flag}: the {preset['name']} preset has no facets (its outer surface); "
                    "quetzal1 and low3u have")
        run_cfg[key] = bool(on)
    if args.solar_flux is not None:
        value = args.solar_flux
        try:
            value = float(value)
        except ValueError:
            pass
        try:
            run_cfg["solar_flux_sfu"] = check_activity(value)
        except ValueError as exc:
            return f"--solar-flux {args.solar_flux}: {str(exc).split(': ', 1)[1]}"
    return None


def torque_label(config) -> str:
    """', solar pressure, aero (F10.7 140)' for the surface torques a run has, '' for none."""
    parts = []
    if config.solar_pressure:
        parts.append("solar pressure")
    if config.aerodynamic:
        parts.append(f"aero (F10.7 {config.solar_flux_sfu:g})")
    return "".join(", " + p for p in parts)
