"""A reference-curve table from test-rig recordings of a rod's major loop, judged by how its
traced loops match the measured loops of other runs.

A rig such as the USST-RADSAT one (``../shared/data/usst-rod-loops``, read by
:func:`fitting.rig.read_rig_csv`) drives the rod with a sinusoidal coil field and records one
symmetric loop: only the major loop, in the *applied* field (the rod's demagnetisation is
already inside it: the loop is the rod's apparent loop, eq. 1 with the rod's own D_M). The
GE table also needs reversal curves, which the rig does not record. This module therefore:

1. identifies a phenomenological Preisach model (:class:`fitting.surrogate.PreisachModel`:
   log-normal x Gaussian hysteron density plus a reversible tanh term; six parameters) *in the
   applied field*, by least squares on both measured branches, with the loop's tip at the
   measured field amplitude (:func:`fit_loop_model`);
2. generates from it the major ascending branch and four first-order reversal curves
   (:data:`fitting.surrogate.ASCENDING_BEGIN_FRACTIONS`), and fits the table with the GE
   pipeline (:func:`fitting.ge1964.build_table`, no further demagnetisation) (:func:`rig_table`);
3. judges the table on other recordings (:func:`predict_loop`): the steady symmetric loop the
   tracer settles on when the field cycles at that recording's amplitude, against the measured
   loop, both with B centred on zero (the rig's integration constant is unknown).

The Preisach model in the applied field is an assumption (the demagnetising shear of a Preisach
material is not exactly a Preisach model); the reversal curves are the model's, not measured.

Units: H in Oe (applied field), B in G.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
from scipy.optimize import least_squares

from hystjax import ReferenceCurves

from ..ge1964 import build_table
from ..readers import Branch, LoopDataWarning
from ..surrogate import ASCENDING_BEGIN_FRACTIONS, PreisachModel, PreisachParams, _resample
from .recordings import RigLoop

__all__ = ["AMPLITUDE_TOLERANCE", "LoopModelFit", "LoopPrediction", "fit_loop_model",
           "predict_loop", "rig_table"]

#: How far (a fraction of the table's tip field) a measured loop's amplitude may exceed the tip
#: in :func:`predict_loop`, which then clips the field to the tip with a warning. Recordings at
#: one drive setting scatter by a few tenths of a percent (the USST-RADSAT 1 Hz runs
#: scope_153..158: amplitudes 3.909 to 3.921 Oe, peaks 3.913 to 3.939 Oe), so a table fitted to
#: some of them has a tip that the others pass slightly; 5 % leaves room for noisier rigs while
#: refusing a loop from another drive setting.
AMPLITUDE_TOLERANCE = 0.05


@dataclasses.dataclass(frozen=True)
class LoopModelFit:
    """A Preisach model identified from one measured symmetric loop.

    Attributes:
        params: the model (applied field, Oe; G).
        h_tip_oe: the loop's tip field (the recording's field amplitude), Oe.
        b_tip_g: the model's tip flux density there, G.
        rms_g, max_g: RMS and max |B_model - B_measured| over both branches, G.
        coercivity_oe, remanence_g: of the model's loop (measured ones are on the RigLoop).
    """

    params: PreisachParams
    h_tip_oe: float
    b_tip_g: float
    rms_g: float
    max_g: float
    coercivity_oe: float
    remanence_g: float


def _branches(loop):
    if isinstance(loop, RigLoop):
        (ha, ba), (hd, bd) = loop.ascending_branch, loop.descending_branch
    else:
        ha, ba, hd, bd = (np.asarray(x, dtype=float) for x in loop)
    if ha.size < 8 or hd.size < 8:
        raise ValueError("a loop needs at least 8 samples on each branch")
    return ha, ba, hd, bd


def _as_list(loops):
    if isinstance(loops, RigLoop) or (isinstance(loops, tuple) and len(loops) == 4
                                      and not isinstance(loops[0], RigLoop)):
        return [loops]
    loops = list(loops)
    if not loops:
        raise ValueError("no loops given")
    return loops


def fit_loop_model(loops, *, h_tip_oe: float | None = None) -> LoopModelFit:
    """Identify the six Preisach parameters from measured symmetric loops.

    Args:
        loops: a :class:`fitting.rig.RigLoop`, or ``(h_up, b_up, h_down, b_down)`` arrays
            (Oe, G) of the ascending (from -H_tip) and descending (from +H_tip) branches, or a
            list of either (repeated recordings, or several amplitudes): all are fitted at once,
            each as the model's symmetric loop at its own amplitude.
        h_tip_oe: the tip field of the returned model's loop, Oe (default: the largest
            amplitude).

    Returns:
        :class:`LoopModelFit`. Least squares in the logarithms of (w_irr, H_c median, sigma_ln,
        sigma_u, mu_i - 1, B_s - w_irr), residuals B_model - B_measured at every sample.
    """
    data = []
    for loop in _as_list(loops):
        ha, ba, hd, bd = _branches(loop)
        amp = float(max(np.max(np.abs(ha)), np.max(np.abs(hd))))
        if not amp > 0:
            raise ValueError("a loop has no field amplitude")
        data.append((amp, ha, ba, hd, bd))
    h_m = float(h_tip_oe) if h_tip_oe is not None else max(d[0] for d in data)
    amp, ha, ba, hd, bd = max(data, key=lambda d: d[0])
    b_max = float(max(np.max(np.abs(ba)), np.max(np.abs(bd))))
    if not b_max > 0:
        raise ValueError("a loop has no flux-density swing (B is zero throughout)")
    # starting point from the largest loop's own Hc, Br and tip
    asc_zero = np.interp(0.0, ba, ha) if np.all(np.diff(ba) > 0) else 0.1 * amp
    hc0 = max(abs(float(asc_zero)), 1e-3 * amp)
    br0 = max(abs(float(np.interp(0.0, hd[::-1], bd[::-1]))), 1e-3 * b_max)
    slope = b_max / amp

    def params(q):
        w = math.exp(q[0])
        return PreisachParams(w_irr_g=w, hc_median_oe=math.exp(q[1]), sigma_ln=math.exp(q[2]),
                              sigma_u_oe=math.exp(q[3]), mu_i=1.0 + math.exp(q[4]),
                              b_s_g=w + math.exp(q[5]))

    def residuals(q):
        m = PreisachModel(params(q))
        return np.concatenate([np.concatenate([m.major_ascending(np.clip(ha, -a, a), a) - ba,
                                               m.major_descending(np.clip(hd, -a, a), a) - bd])
                               for a, ha, ba, hd, bd in data])

    # bounds keep the model physical: hysterons within the loop's field range, masses of the
    # order of the loop's flux density
    lo = np.log([1e-3 * b_max, 1e-4 * amp, 0.05, 1e-4 * amp, 1e-3, 1e-3 * b_max])
    hi = np.log([10.0 * b_max, amp, 3.0, amp, 1e7, 100.0 * b_max])
    q0 = np.clip(np.log([max(br0, 0.2 * b_max), hc0, 0.5, hc0, max(slope, 2.0), b_max]), lo + 1e-9, hi - 1e-9)
    sol = least_squares(residuals, q0, bounds=(lo, hi), xtol=1e-10, ftol=1e-10, max_nfev=400)
    p = params(sol.x)
    m = PreisachModel(p)
    r = residuals(sol.x)
    return LoopModelFit(params=p, h_tip_oe=h_m, b_tip_g=float(m.tip(h_m)),
                        rms_g=float(np.sqrt(np.mean(r**2))), max_g=float(np.max(np.abs(r))),
                        coercivity_oe=m.coercivity(h_m), remanence_g=m.remanence(h_m))


def rig_table(loops, *, degree: int = 7, n_major: int = 81, n_curve: int = 61,
              h_tip_oe: float | None = None) -> tuple[ReferenceCurves, LoopModelFit]:
    """The GE table of a rod from its measured major loop (see the module docstring).

    Args:
        loops: as in :func:`fit_loop_model` (applied field in Oe, B in G).
        degree: polynomial degree.
        n_major, n_curve: samples generated per branch.
        h_tip_oe: tip field, Oe (default: the loop's amplitude).

    Returns:
        ``(table, LoopModelFit)``; the table's tip is the loop's amplitude and the model's B there.
    """
    fit = fit_loop_model(loops, h_tip_oe=h_tip_oe)
    m, h_m, b_m = PreisachModel(fit.params), fit.h_tip_oe, fit.b_tip_g
    h, b = _resample(lambda x: m.major_ascending(x, h_m), -h_m, h_m, n_major)
    branches = [Branch("model major-ascending", "major-ascending", h, b)]
    for frac in ASCENDING_BEGIN_FRACTIONS:
        h_r = m.field_on_descending(frac * b_m, h_m)
        h, b = _resample(lambda x, h_r=h_r: m.ascending_reversal(x, h_r, h_m), h_r, h_m, n_curve)
        branches.append(Branch(f"model ascending-B{frac:+.2f}", "ascending", h, b))
    table = build_table(branches[0], branches[1:], degree=degree, h_tip_oe=h_m, b_tip_g=b_m)
    return table, fit


@dataclasses.dataclass(frozen=True)
class LoopPrediction:
    """A traced steady loop against a measured one (both with B centred on zero).

    Attributes:
        h_amplitude_oe: the measured loop's amplitude, Oe.
        rms_g, max_g: RMS and max |B_traced - B_measured| over the cycle, G.
        b_range_g: the measured loop's peak-to-peak B, G.
        area_ratio: traced loop area / measured loop area (the energy per cycle: the damping).
        coercivity_oe, remanence_g: measured (Hc, Br).
        traced_coercivity_oe, traced_remanence_g: of the traced loop.
        h_oe, b_measured_g, b_traced_g: the cycle.
    """

    h_amplitude_oe: float
    rms_g: float
    max_g: float
    b_range_g: float
    area_ratio: float
    coercivity_oe: float
    remanence_g: float
    traced_coercivity_oe: float
    traced_remanence_g: float
    h_oe: np.ndarray
    b_measured_g: np.ndarray
    b_traced_g: np.ndarray


def predict_loop(table: ReferenceCurves, measured: RigLoop, *, cycles: int = 4) -> LoopPrediction:
    """Trace the field of a measured symmetric loop through ``table`` until the loop is steady
    (``cycles`` cycles, starting on the major loop at the negative peak) and compare its last
    cycle with the measured loop, B centred on zero in both.

    The tracer resets to the major loop beyond the table's tip, so the field traced is the
    measured one (Oe) clipped to [-H_tip, H_tip], with a :class:`fitting.readers.LoopDataWarning`
    when the measured peak passes the tip; a loop whose amplitude (half its peak-to-peak field)
    exceeds the tip by more than :data:`AMPLITUDE_TOLERANCE` (5 %) is refused. The returned
    ``h_oe`` is the measured field, unclipped.

    Raises:
        ValueError: the measured amplitude exceeds the tip by more than the tolerance.
    """
    import hystjax

    h = np.asarray(measured.h_oe, dtype=float)
    h_tip = float(table.h_tip)
    over = measured.h_amplitude_oe / h_tip - 1.0
    if over > AMPLITUDE_TOLERANCE:
        raise ValueError(f"{measured.source}: amplitude {measured.h_amplitude_oe:.4g} Oe exceeds the "
                         f"table's tip {h_tip:.4g} Oe by {100 * over:.3g} %, more than the "
                         f"{100 * AMPLITUDE_TOLERANCE:g} % that is clipped to the tip")
    if np.max(np.abs(h)) > h_tip:
        warnings.warn(f"{measured.source}: peak field {np.max(np.abs(h)):.4g} Oe (amplitude "
                      f"{measured.h_amplitude_oe:.4g} Oe) exceeds the table's tip {h_tip:.4g} Oe: "
                      f"the field is clipped to +-{h_tip:.4g} Oe for tracing", LoopDataWarning,
                      stacklevel=2)
    # the folded cycle starts at the drive's minimum: repeat it
    path = np.tile(np.clip(h, -h_tip, h_tip), cycles)
    traced = np.asarray(hystjax.trace(table, path, initial_increment=1.0).b)[-h.size:]
    b_meas = np.asarray(measured.b_g, dtype=float)
    traced = traced - traced.mean()
    b_meas = b_meas - b_meas.mean()
    err = traced - b_meas
    as_traced = dataclasses.replace(measured, b_g=traced)  # the loop numbers of RigLoop
    return LoopPrediction(
        h_amplitude_oe=measured.h_amplitude_oe, rms_g=float(np.sqrt(np.mean(err**2))),
        max_g=float(np.max(np.abs(err))), b_range_g=float(np.ptp(b_meas)),
        area_ratio=as_traced.area_g_oe / measured.area_g_oe, coercivity_oe=measured.coercivity_oe,
        remanence_g=measured.remanence_g, traced_coercivity_oe=as_traced.coercivity_oe,
        traced_remanence_g=as_traced.remanence_g, h_oe=h, b_measured_g=b_meas, b_traced_g=traced)
