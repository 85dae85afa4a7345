"""fitting: from measured B-H loops to hystjax reference-curve tables.

Done so far (issue #4, in progress):

* :mod:`fitting.readers` -- readers with one-line errors for the long CSV (``curve, kind, H, B``),
  WebPlotDigitizer's multi-dataset export and raw test-rig recordings (drive-resistor voltage and
  pickup EMF, turned into cycle-averaged loops with offset and drift removal), and deterministic
  cleaning of digitized points with a report of what was dropped.
* :mod:`fitting.ge1964` -- the GE report's pipeline (section 4.3.1, Appendix II): demagnetisation
  correction, translated constrained least squares (QR in a scaled variable; the normal
  equations for comparison), the 11-curve table with interpolated even curves, extrapolation and
  the horizontal top curve, the magnetization-curve parabola of Table 4-1, the stretch factors of
  eqs. 3-6, and the per-curve residual report.

* :mod:`fitting.surrogate` -- the surrogate Allegheny-Ludlum-like 8 kG data set (a Preisach
  model of annealed 48 % Ni-Fe whose loop tips follow Table 4-1), shipped as
  ``fitting/data/surrogate-al-8kg.csv``; ``python -m fitting.surrogate OUT.csv`` regenerates it.

* :mod:`fitting.joint` -- beyond the report: a joint fit of all coefficients (and optionally the
  eq. 6 stretch factors) with optax, through the differentiable tracing model itself, so that the
  traced B of the measured field histories matches the data; penalties keep the branches
  monotonic, ending on the tip and ordered.

* :mod:`fitting.datasheet` -- the datasheet path: from a rod material's (Bs, Br, Hc) and the rod's
  length and diameter, the apparent (demagnetisation-sheared) loop and its reversal curves are
  synthesised with the Preisach model and fitted with the report's pipeline.

Still to come: the embedded default table fitted to the surrogate, the notebook, and ``hystjax
fit`` for rig recordings and datasheets.
"""

from . import datasheet, ge1964, joint, readers, surrogate
from .ge1964 import (
    build_table,
    demag_correct,
    fit_translated,
    magnetization_parabola,
    residual_report,
    stretch,
    stretch_factors,
)
from .readers import (
    Branch,
    CleaningReport,
    LoopFileError,
    LoopSet,
    read_long_csv,
    read_rig_csv,
    read_wpd_csv,
)

__all__ = [
    "Branch",
    "CleaningReport",
    "LoopFileError",
    "LoopSet",
    "build_table",
    "datasheet",
    "demag_correct",
    "fit_translated",
    "ge1964",
    "joint",
    "magnetization_parabola",
    "read_long_csv",
    "read_rig_csv",
    "read_wpd_csv",
    "readers",
    "residual_report",
    "stretch",
    "stretch_factors",
    "surrogate",
]

# issue #5: damping calibration against an observed envelope (fitting.calibrate)
from . import calibrate

__all__ += ["calibrate"]
