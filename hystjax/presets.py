"""Presets: complete simulation set-ups as plain data (nested dicts of numbers and strings), easy
to copy, print and edit. Every key carries its unit; every number the sources do not give is
listed under ``"assumed"`` with the reason for its value.

    import copy, hystjax.presets as presets
    p = copy.deepcopy(presets.PRESETS["nwl"])
    p["orbit"]["perigee_km"] = 500.0
    params, config, initial, run = presets.build(p)
"""

from __future__ import annotations

import copy
import importlib.resources
import math
from typing import NamedTuple

import jax.numpy as jnp

from . import design, rodmodel, sgp4, surface
from .curves import CurvesFile, ReferenceCurves, read_curves_file
from .orbit import Orbit
from .simulator import SimConfig, SimParams, SimState, Spacecraft, initial_state

INCH = 0.0254  # m

#: Reference-curve tables embedded in the package (hystjax/data/NAME.json).
#: Both are fitted by the fitting package to SYNTHETIC data (fitting/defaults.py says how;
#: tools/make_embedded_curves.py rewrites them); each file's provenance says what it is.
EMBEDDED_CURVES = ("surrogate-aem4750", "datasheet-hymu80-rod-95x1mm")


def embedded_curves_file(name: str) -> CurvesFile:
    """An embedded reference-curve file by name (see :data:`EMBEDDED_CURVES`): the table with its
    units and provenance."""
    if name not in EMBEDDED_CURVES:
        raise ValueError(f"unknown embedded curves {name!r}: expected one of {', '.join(EMBEDDED_CURVES)}")
    path = importlib.resources.files("hystjax") / "data" / f"{name}.json"
    with importlib.resources.as_file(path) as p:
        return read_curves_file(p)


def embedded_curves(name: str) -> ReferenceCurves:
    """An embedded reference-curve table by name (see :data:`EMBEDDED_CURVES`), in Oe and G."""
    return embedded_curves_file(name).curves


def _nwl_inertia():
    """Assumed NWL-like gravity-gradient vehicle: a 45 kg central body (sphere of 0.30 m
    radius) and a 30.5 m (100 ft) boom of 0.05 kg/m along +X carrying a 4.5 kg (10 lb) tip
    mass. The inertia about the centre of mass follows from these (rigid, straight boom)."""
    m_body, r_body = 45.0, 0.30
    boom_len, boom_lin = 30.48, 0.05
    m_tip = 4.54
    m_boom = boom_len * boom_lin
    m_tot = m_body + m_boom + m_tip
    x_cm = (m_boom * boom_len / 2 + m_tip * boom_len) / m_tot
    i_axial = 0.4 * m_body * r_body**2
    i_trans = (0.4 * m_body * r_body**2 + m_body * x_cm**2
               + m_boom * (boom_len**2 / 12 + (boom_len / 2 - x_cm) ** 2)
               + m_tip * (boom_len - x_cm) ** 2)
    return [[i_axial, 0.0, 0.0], [0.0, i_trans, 0.0], [0.0, 0.0, i_trans]]


_GE_ROD = {"length_in": 60.0, "diameter_in": 0.11, "pole_factor": design.GE_POLE_FACTOR}

NWL = {
    "name": "nwl",
    "description": (
        "The GE 1964 report's hysteresis-rod damper on a gravity-gradient satellite for the U.S. "
        "Naval Weapons Laboratory: two 60 in x 0.11 in rods along Y and two along Z (section 3.3: "
        "80.067e-6 ft lb per Oe kG per pair), boom along X. Vehicle and orbit are assumed (the "
        "report gives neither), chosen to match its statements: boom along X, perigee where the "
        "field reaches about 0.55 Oe."
    ),
    "orbit": {
        "apogee_km": 1100.0,
        "perigee_km": 250.0,
        "inclination_deg": 89.0,
        "raan_deg": 0.0,
        "arg_perigee_deg": 90.0,
        "true_anomaly_deg": 0.0,
        "epoch_utc": "1964-07-01T00:00:00",
    },
    "spacecraft": {
        "inertia_kg_m2": _nwl_inertia(),
        "residual_moment_A_m2": [0.0, 0.0, 0.0],
        "rods": [
            dict(_GE_ROD, axis_body=[0.0, 1.0, 0.0]),
            dict(_GE_ROD, axis_body=[0.0, 1.0, 0.0]),
            dict(_GE_ROD, axis_body=[0.0, 0.0, 1.0]),
            dict(_GE_ROD, axis_body=[0.0, 0.0, 1.0]),
        ],
        "curves": "surrogate-aem4750",
    },
    "initial": {"roll_deg": 20.0, "pitch_deg": 30.0, "yaw_deg": 0.0, "rates_orbital_deg_s": [0.0, 0.0, 0.0]},
    "run": {"orbits": 200.0, "dt_s": 10.0, "steps_per_save": 6, "field": "dipole", "rod_update": "stage"},
    "assumed": {
        "orbit.apogee_km/perigee_km": "assumed 250 x 1100 km: with the 1964 field the dipole reaches "
        "0.55 Oe at perigee over the north pole (IGRF: 0.53 Oe), the report's 'about 0.55 "
        "oersteds' at perigee (section 4.3.1.2)",
        "orbit.inclination_deg": "assumed 89 deg: the NWL navigation satellites flew near-polar orbits",
        "orbit.raan_deg/arg_perigee_deg/true_anomaly_deg": "assumed: perigee over the north pole, "
        "start at perigee",
        "orbit.epoch_utc": "assumed mid-1964, the year of the report",
        "spacecraft.inertia_kg_m2": "assumed vehicle: 45 kg sphere of 0.30 m radius, 100 ft boom of "
        "0.05 kg/m with a 10 lb tip mass along +X",
        "spacecraft.residual_moment_A_m2": "the report: the NWL satellite's fixed moments are negligible",
        "spacecraft.rods.pole_factor": "from the report (0.73, section 3.3)",
        "spacecraft.curves": "the GE report's pipeline and 1.15 stretch (section 4.3.1) fitted to the "
        "SYNTHETIC surrogate 8 kG AEM 4750 data set (the report's curves are lost): tip 0.598 Oe, "
        "9231 G, like the report's 0.5924 Oe, 9200 G",
        "initial": "assumed release: 20 deg roll, 30 deg pitch, at rest in the orbital frame",
        "run.orbits": "200 orbits: long enough to show the rods capture the boom (the largest "
        "off-vertical angle per orbit falls from 36 deg to about 5 deg)",
        "run.rod_update": "stage, not the 1964 'report' coupling, which is first order in dt and "
        "biases the damping: over 5 orbits at dt 10 s 'report' takes 5.3 % more energy out of the "
        "libration than a converged run (stage at dt 0.625 s), 'stage' 0.017 % "
        "(benchmarks/study_rod_coupling.py); select 'report' to reproduce the report's scheme",
    },
}

#: Quetzal-1's 95 mm x 1 mm HyMu-80 rod (Alvarez et al. 2023), with the GE report's pole factor.
_HYMU_ROD = {"length_in": 95e-3 / INCH, "diameter_in": 1e-3 / INCH, "pole_factor": design.GE_POLE_FACTOR}

QUETZAL1 = {
    "name": "quetzal1",
    "description": (
        "A 1U CubeSat with passive magnetic attitude control like Quetzal-1 (Universidad del "
        "Valle de Guatemala, deployed from the ISS on 2020-04-28): a 0.74 A m^2 permanent magnet "
        "along +Z and two 95 mm x 1 mm HyMu-80 rods along X and Y (Alvarez et al., J. Small "
        "Satellites 12(2), 2023)."
    ),
    "orbit": {
        "apogee_km": 410.0,
        "perigee_km": 400.0,
        "inclination_deg": 51.6,
        "raan_deg": 0.0,
        "arg_perigee_deg": 0.0,
        "true_anomaly_deg": 0.0,
        "epoch_utc": "2020-04-28T12:00:00",
    },
    "spacecraft": {
        "inertia_kg_m2": [[1.9e-3, 0.0, 0.0], [0.0, 1.9e-3, 0.0], [0.0, 0.0, 1.7e-3]],
        "residual_moment_A_m2": [0.0, 0.0, 0.74],
        "rods": [{"axis_body": [1.0, 0.0, 0.0], **_HYMU_ROD}, {"axis_body": [0.0, 1.0, 0.0], **_HYMU_ROD}],
        "curves": "datasheet-hymu80-rod-95x1mm",
        "facets": {"box_m": [0.1, 0.1, 0.1135], "offset_m": [0.0, 0.0, 0.0], "specular": 0.1,
                   "diffuse": 0.2},
    },
    "initial": {"roll_deg": 0.0, "pitch_deg": 0.0, "yaw_deg": 0.0, "rates_orbital_deg_s": [25.0, -25.0, 25.0]},
    "run": {"orbits": 2.0, "dt_s": 0.5, "steps_per_save": 20, "field": "dipole", "rod_update": "stage"},
    "assumed": {
        "orbit": "assumed 400 x 410 km at 51.6 deg, the ISS orbit at deployment",
        "spacecraft.inertia_kg_m2": "assumed: a 1.2 kg 1U cube (10 cm sides) with the mass slightly "
        "concentrated along Z",
        "spacecraft.rods.pole_factor": "assumed equal to the GE report's 0.73 (which is for l/d = 545 rods)",
        "spacecraft.facets": "assumed: the CubeSat standard's 1U box, 10 x 10 x 11.35 cm, centred on "
        "the centre of mass; 10 % specular and 20 % diffuse reflection, a mix of solar cells and "
        "anodised aluminium; full accommodation of the air with re-emission at 0.1 of the incident "
        "speed (drag coefficient 2.2 at normal incidence); the centre of mass at the box's centre "
        "makes both surface torques zero (the solar-pressure and aerodynamic torques, off by "
        "default)",
        "spacecraft.curves": "datasheet-path table (fitting.datasheet) of a 95 x 1 mm HyMu-80 rod from "
        "recalled vendor values (Bs 7.4 kG, Br 3.5 kG, Hc 0.012 Oe), tip 0.6 Oe: SYNTHETIC, not a "
        "measurement of Quetzal-1's rods",
        "initial": "assumed: 25 deg/s on each axis, the tumble reported after deployment",
        "run.rod_update": "stage, not the 1964 'report' coupling: at a 25 deg/s tumble the rods' "
        "field turns by 12 deg per 0.5 s step, and the report scheme's one-step lag of B adds "
        "spurious dissipation: after a week with the rods' moment scaled by 0.547 the X rate "
        "envelope is 3.6 deg/s at dt 0.5 s and 9.3 deg/s at 0.25 s with 'report', 20.1 and "
        "20.2 deg/s with 'stage' (converged)",
    },
}


def _box_inertia(mass_kg, size_m):
    """Principal inertia (kg m^2) of a uniform box of ``mass_kg`` (kg) and edges ``size_m`` (m)."""
    a, b, c = size_m
    return [[mass_kg * (b * b + c * c) / 12.0, 0.0, 0.0], [0.0, mass_kg * (a * a + c * c) / 12.0, 0.0],
            [0.0, 0.0, mass_kg * (a * a + b * b) / 12.0]]


_3U_BOX_M = [0.1, 0.1, 0.3405]

LOW3U = {
    "name": "low3u",
    "description": (
        "A 3U CubeSat with a small permanent magnet along its long axis (+Z) and two HyMu-80 rods, "
        "low in its orbital decay at 200 km, where the air's torque on its centre of pressure, "
        "5 cm behind the centre of mass, outweighs the magnet's: the satellite flies +Z into the "
        "air stream like a weathervane instead of following the field (the regime TNS-0 #2 "
        "reached in its last month). Judged by the angle between +Z and the air-relative "
        "velocity; at 400 km the same satellite follows the field."
    ),
    "orbit": {
        "apogee_km": 205.0,
        "perigee_km": 200.0,
        "inclination_deg": 51.6,
        "raan_deg": 0.0,
        "arg_perigee_deg": 0.0,
        "true_anomaly_deg": 0.0,
        "epoch_utc": "2024-01-01T00:00:00",
    },
    "spacecraft": {
        "inertia_kg_m2": _box_inertia(4.0, _3U_BOX_M),
        "residual_moment_A_m2": [0.0, 0.0, 0.1],
        "rods": [{"axis_body": [1.0, 0.0, 0.0], **_HYMU_ROD}, {"axis_body": [0.0, 1.0, 0.0], **_HYMU_ROD}],
        "curves": "datasheet-hymu80-rod-95x1mm",
        "facets": {"box_m": _3U_BOX_M, "offset_m": [0.0, 0.0, -0.05], "specular": 0.1,
                   "diffuse": 0.2},
    },
    "initial": {"roll_deg": 0.0, "pitch_deg": 0.0, "yaw_deg": -90.0,
                "rates_orbital_deg_s": [0.5, 0.0, 0.0]},
    "run": {"orbits": 3.0, "dt_s": 1.0, "steps_per_save": 10, "field": "dipole",
            "rod_update": "stage", "aerodynamic": True, "solar_pressure": True,
            "solar_flux_sfu": 140.0, "metric": "ram", "ram_axis_body": [0.0, 0.0, 1.0]},
    "assumed": {
        "orbit": "assumed 200 x 205 km at 51.6 deg: an ISS-deployed CubeSat late in its decay",
        "orbit.epoch_utc": "assumed 2024-01-01, inside IGRF-14's definitive span",
        "spacecraft.inertia_kg_m2": "assumed: a uniform 4 kg box of the CubeSat standard's 3U "
        "size, 10 x 10 x 34.05 cm",
        "spacecraft.residual_moment_A_m2": "assumed 0.1 A m^2 along +Z: a small magnet of a "
        "passive magnetic 3U (a 1U such as Quetzal-1 carries 0.74 A m^2)",
        "spacecraft.rods": "assumed: Quetzal-1's pair of 95 x 1 mm HyMu-80 rods along X and Y, "
        "pole factor the GE report's 0.73",
        "spacecraft.curves": "datasheet-path table of a 95 x 1 mm HyMu-80 rod (see quetzal1): "
        "SYNTHETIC",
        "spacecraft.facets": "assumed: the 3U box with its centre 5 cm behind the centre of mass "
        "along -Z (the CubeSat standard allows 7 cm along Z), so the air's torque turns +Z into "
        "the air stream; 10 % specular and 20 % diffuse reflection; full accommodation, "
        "re-emission at 0.1 of the incident speed (drag coefficient 2.2 at normal incidence)",
        "initial": "assumed release: +Z into the air stream (yaw -90 deg in the orbital frame) "
        "with 0.5 deg/s about X",
        "run.solar_flux_sfu": "assumed 140 sfu (ECSS-E-ST-10-04C's moderate activity): "
        "NRLMSIS 2.1's mean density at 200 km is 2.5e-10 kg/m^3 there",
        "run.metric": "ram: the largest angle per orbit between +Z and the velocity relative to "
        "the air turning with the Earth",
    },
}

#: A fixed moment above this (A m^2) makes a preset magnet-stabilised (judged by its body rate).
MAGNET_THRESHOLD_A_M2 = 0.05


#: The attitude metrics a preset may name in ``run.metric``.
METRICS = ("off_vertical", "rate", "ram")


def metric(preset: dict) -> str:
    """What judges a preset's attitude: its ``run.metric`` when it names one ("ram": the angle
    between ``run.ram_axis_body`` and the air-relative velocity); otherwise "rate" for a
    magnet-stabilised one (a fixed moment above :data:`MAGNET_THRESHOLD_A_M2`: its body rates
    and the magnet's angle from the field), "off_vertical" for a gravity-gradient one (its
    boom's angle from the local vertical)."""
    named = preset.get("run", {}).get("metric")
    if named is not None:
        if named not in METRICS:
            raise ValueError(f"run.metric: expected one of {', '.join(METRICS)}, got {named!r}")
        if named == "ram":
            ram_axis(preset)
        return named
    moment = [float(x) for x in preset["spacecraft"]["residual_moment_A_m2"]]
    return "rate" if math.sqrt(sum(x * x for x in moment)) > MAGNET_THRESHOLD_A_M2 else "off_vertical"


def ram_axis(preset: dict) -> list[float]:
    """The body axis (unit, body axes) a "ram" preset flies into the air stream:
    ``run.ram_axis_body``, normalised."""
    axis = preset.get("run", {}).get("ram_axis_body")
    try:
        v = [float(x) for x in axis]
        norm = math.sqrt(sum(x * x for x in v))
    except (TypeError, ValueError):
        norm, v = 0.0, []
    if len(v) != 3 or not (norm > 0 and math.isfinite(norm)):
        raise ValueError(f"run.ram_axis_body: expected three numbers, not all zero, got {axis!r}")
    return [x / norm for x in v]


#: The presets by name.
PRESETS = {"nwl": NWL, "quetzal1": QUETZAL1, "low3u": LOW3U}


def get(name: str) -> dict:
    """A deep copy of a preset, safe to edit."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}: expected one of {', '.join(PRESETS)}")
    return copy.deepcopy(PRESETS[name])


class Scenario(NamedTuple):
    """A preset made ready to simulate (:func:`build`).

    Attributes:
        params: the trainable arrays (:class:`hystjax.SimParams`, SI).
        config: the static settings (:class:`hystjax.SimConfig`).
        initial: the keyword arguments of :func:`hystjax.simulator.initial_state` (rad, rad/s).
        run: the preset's run settings (orbits, dt_s, steps_per_save, ...), as in the preset.
    """

    params: SimParams
    config: SimConfig
    initial: dict
    run: dict

    def initial_state(self) -> SimState:
        """The state at t = 0 from ``initial`` (:func:`hystjax.simulator.initial_state`)."""
        return initial_state(self.params, self.config, **self.initial)


def build(preset: dict, *, rod_model: rodmodel.Model | None = None) -> Scenario:
    """Turn a preset into a :class:`Scenario`: ``params``, ``config``, ``initial``, ``run``.

    ``rod_model`` (a GE table or any :mod:`hystjax.rodmodel` model) replaces the preset's table.
    An ``"orbit"`` holding ``"sgp4"`` (the plain numbers of :func:`hystjax.sgp4.to_dict`) is an
    element set flown by SGP4 instead of the Keplerian orbit of the other keys.
    """
    o, s, ini, run = preset["orbit"], preset["spacecraft"], preset["initial"], preset["run"]
    if "sgp4" in o:  # an element set flown by SGP4 (hystjax.sgp4.to_dict)
        orbit = sgp4.from_dict(o["sgp4"])
    else:
        orbit = Orbit.from_altitudes(
            o["apogee_km"], o["perigee_km"], o["inclination_deg"], raan_deg=o["raan_deg"],
            arg_perigee_deg=o["arg_perigee_deg"], true_anomaly_deg=o["true_anomaly_deg"],
            epoch=o["epoch_utc"],
        )
    rods = s["rods"]
    axes = jnp.asarray([r["axis_body"] for r in rods], dtype=float).reshape(-1, 3)
    axes = axes / jnp.linalg.norm(axes, axis=1, keepdims=True)
    per_gauss = jnp.asarray(
        [design.rod_moment_per_gauss(r["length_in"] * INCH, r["diameter_in"] * INCH, r["pole_factor"])
         for r in rods], dtype=float)
    if rod_model is None:
        rod_model = embedded_curves(s["curves"])
    spacecraft = Spacecraft(
        inertia=jnp.asarray(s["inertia_kg_m2"], dtype=float),
        residual_moment=jnp.asarray(s["residual_moment_A_m2"], dtype=float),
        rod_axes=axes,
        rod_moment_per_gauss=per_gauss,
        rod_model=rod_model,
        facets=None if "facets" not in s else surface.box(
            s["facets"]["box_m"], specular=s["facets"]["specular"],
            diffuse=s["facets"]["diffuse"], offset_m=s["facets"]["offset_m"]),
    )
    gauss = run.get("dipole_gauss_nT")
    config = SimConfig(dt=float(run["dt_s"]), steps_per_save=int(run["steps_per_save"]),
                       field=run["field"], rod_update=run["rod_update"],
                       field_degree=run.get("field_degree"),
                       field_file=run.get("field_file"),
                       dipole_gauss_nT=None if gauss is None else tuple(float(g) for g in gauss),
                       earth_rotation=bool(run.get("earth_rotation", True)),
                       solar_pressure=bool(run.get("solar_pressure", False)),
                       aerodynamic=bool(run.get("aerodynamic", False)),
                       solar_flux_sfu=float(run.get("solar_flux_sfu", SimConfig.solar_flux_sfu)))
    deg = math.pi / 180.0
    initial = {
        "roll": ini["roll_deg"] * deg,
        "pitch": ini["pitch_deg"] * deg,
        "yaw": ini["yaw_deg"] * deg,
        "rates_orbital": jnp.asarray(ini["rates_orbital_deg_s"], dtype=float) * deg,
    }
    return Scenario(SimParams(spacecraft=spacecraft, orbit=orbit), config, initial, dict(run))
