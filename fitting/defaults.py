"""How the simulator's embedded reference-curve tables (``hystjax/data/*.json``) are made.

Both are fitted tables, made by this package's own tools from data it ships, and both are
SYNTHETIC (no measurement of a real rod survives; see :mod:`fitting.surrogate`):

* ``surrogate-aem4750`` -- the GE 1964 report's process (section 4.3.1) run on the surrogate
  Allegheny-Ludlum-like 8 kG data set ``fitting/data/surrogate-al-8kg.csv``: the demagnetisation
  correction with the report's D_M = 1.5e-5 Oe/G (eq. 1), the 11-curve pipeline
  (:func:`fitting.ge1964.build_table`, degree 7, with its monotonic constraint and its
  constraint that the major loop does not cross itself), then the eq. 6
  stretch with the report's flux factor F = 1.15 and C from the printed parabola of eq. 3 at
  1.15 x the fitted tip, as the report did (8 -> 9.2 kG). The default for the ``nwl`` preset.
* ``datasheet-hymu80-rod-95x1mm`` -- the datasheet path (:func:`fitting.datasheet.rod_table`)
  for a 95 mm x 1 mm HyMu-80 rod (:data:`fitting.datasheet.HYMU80`, l/d = 95, exact prolate
  spheroid demagnetisation), apparent tip at 0.6 Oe (above the 0.5 Oe a LEO rod sees). The
  default for the ``quetzal1`` preset.

``python tools/make_embedded_curves.py`` rewrites the files and prints what
:func:`hystjax.check_curves` finds in them (nothing);
``tests/test_presets_and_simulate_cli.py::test_embedded_tables_are_what_the_fitting_tools_make``
checks that the shipped files equal what this module makes and pass that check.
"""

from __future__ import annotations

import importlib.resources

from hystjax import ReferenceCurves

from . import datasheet, ge1964, readers

__all__ = ["EMBEDDED", "hymu80_rod_table", "surrogate_aem4750_table"]

SURROGATE_CSV = "fitting/data/surrogate-al-8kg.csv"
#: The report's flux stretch (section 4.3.1.2: 8 -> 9.2 kG).
REPORT_FLUX_FACTOR = 1.15
#: Apparent tip field of the HyMu-80 rod table, Oe.
HYMU_TIP_OE = 0.6
HYMU_LENGTH_M = 95e-3
HYMU_DIAMETER_M = 1e-3


def surrogate_aem4750_table() -> tuple[ReferenceCurves, str]:
    """The report's pipeline and stretch on the shipped surrogate 8 kG set: (table in Oe and G,
    provenance text)."""
    source = importlib.resources.files("fitting") / "data" / "surrogate-al-8kg.csv"
    with importlib.resources.as_file(source) as path:
        loops = readers.read_long_csv(path)
    major = loops.major_ascending()
    h_tip_i, b_tip = float(major.h_oe[-1]), float(major.b_g[-1])
    table = ge1964.build_table(major, loops.ascending(), h_tip_oe=h_tip_i, b_tip_g=b_tip,
                               d_m=ge1964.D_M_REPORT)
    factors = ge1964.stretch_factors(REPORT_FLUX_FACTOR, b_tip_kg=b_tip / 1000.0,
                                     h_tip_oe=float(table.h_tip))
    stretched = ge1964.stretch(table, factors.flux_factor, factors.c)
    text = ge1964.provenance_text(
        f"{SURROGATE_CSV} (SYNTHETIC: a Preisach model of annealed 48 % Ni-Fe whose loop tips "
        "follow the report's Table 4-1, fitting.surrogate; not a measurement), ring-sample H_i "
        "in Oe, B in G", d_m=ge1964.D_M_REPORT, stretch=factors,
        extra="made by fitting.defaults.surrogate_aem4750_table (tools/make_embedded_curves.py); "
        "stands in for the report's lost AEM 4750 table")
    return stretched, text


def hymu80_rod_table() -> tuple[ReferenceCurves, str]:
    """The datasheet-path table of a 95 mm x 1 mm HyMu-80 rod at a 0.6 Oe tip: (table, provenance)."""
    table, info = datasheet.rod_table(**datasheet.HYMU80, length_m=HYMU_LENGTH_M,
                                      diameter_m=HYMU_DIAMETER_M, h_tip_oe=HYMU_TIP_OE)
    m = datasheet.HYMU80
    text = (
        "fitting.datasheet.rod_table (SYNTHETIC: the datasheet path, not a measurement): HyMu-80 "
        f"B_s = {m['b_sat_g']:g} G, B_r = {m['b_rem_g']:g} G, H_c = {m['h_c_oe']:.5g} Oe "
        "(vendor values as quoted by Gerhardt & Palo, SmallSat 2010, recalled, unverified); "
        f"rod {HYMU_LENGTH_M * 1e3:g} mm x {HYMU_DIAMETER_M * 1e3:g} mm, l/d = {info.l_over_d:g}, "
        f"D_M = {info.d_m:.4g} Oe/G (prolate spheroid); apparent tip {info.h_tip_oe:.4g} Oe, "
        f"{info.b_tip_g:.1f} G; Preisach material model solved to the datasheet B_r, H_c; "
        "reversal curves fitted by the GE 1964 pipeline (fitting.ge1964.build_table, degree 7, "
        "monotonic, major loop not crossing itself) with D_M applied; made by fitting.defaults.hymu80_rod_table "
        "(tools/make_embedded_curves.py)")
    return table, text


#: Embedded table name -> the function that makes it.
EMBEDDED = {
    "surrogate-aem4750": surrogate_aem4750_table,
    "datasheet-hymu80-rod-95x1mm": hymu80_rod_table,
}
