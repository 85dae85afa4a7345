"""Test-rig recordings turned into B-H loops: reading a rig's oscilloscope files and turning drive
current and pickup EMF into a cycle-averaged loop (:class:`RigLoop`).

H in Oe (applied field), B in G; a rig's resistor in ohm, its coil's turns per metre, voltages in V.
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from pathlib import Path

import numpy as np

from hystjax import units

from ..readers import (
    B_SATURATION_MAX_G,
    LoopDataWarning,
    LoopFileError,
    LoopSet,
    _loopset,
    _number,
    _read_text,
)

#: Vacuum permeability, T m / A.
MU0 = 4.0e-7 * math.pi

#: A rig channel's sample is a single-sample outlier (:func:`read_rig_recording`) when it lies
#: more than this many robust standard deviations of the channel's sample-to-sample differences
#: off the line through its neighbours (the USST-RADSAT recordings reach 11 at the pickup EMF's
#: peaks; a number cut from millivolts to volts reaches hundreds).
OUTLIER_FACTOR = 50.0
#: Series resistor Rx (ohm) of each folder of the USST-RADSAT rig recordings, from the folders'
#: readme files (Initial_Data: 456 ohm; 2021-11-26: 178.2; 2021-11-27: 45.9; 2021-11-29: 9.9).
USST_RX_OHM = {
    "Initial_Data": 456.0,
    "data-2021-11-26": 178.2,
    "data-2021-11-27": 45.9,
    "data-2021-11-29": 9.9,
}


@dataclasses.dataclass(frozen=True)
class RigLoop:
    """One rig recording turned into a cycle-averaged B-H loop.

    ``h_oe``, ``b_g``: the folded cycle, one value per phase bin, starting at the phase where
    the drive's fundamental is at its minimum (the start of the ascending branch), so the cycle
    runs ascending, then descending. H in Oe. B in G is ``B_total - air_flux * mu0 H`` where
    B_total = (pickup flux) / (N2 pi r^2) is the flux density averaged over the area pi r^2
    (the rod's cross-section when r is the rod's radius), with the integration constant chosen
    so that B averages to zero over the cycle (a symmetric loop).

    Attributes beside the loop: the drive ``frequency_hz`` used, ``n_cycles`` whole cycles
    averaged, ``pickup_sign`` used, ``air_flux`` subtracted, the fitted integration drift
    ``drift_g_per_s`` (before its removal), and ``closure``: |B(end) - B(start)| of the folded
    cycle as a fraction of its B range.
    """

    source: str
    h_oe: np.ndarray
    b_g: np.ndarray
    i_max: int
    frequency_hz: float
    n_cycles: int
    pickup_sign: int
    air_flux: float
    drift_g_per_s: float
    closure: float

    @property
    def ascending_branch(self) -> tuple[np.ndarray, np.ndarray]:
        """(H, B) from the minimum to the maximum of the drive."""
        s = slice(0, self.i_max + 1)
        return self.h_oe[s], self.b_g[s]

    @property
    def descending_branch(self) -> tuple[np.ndarray, np.ndarray]:
        """(H, B) from the maximum back to the minimum of the drive (the first bin closes it)."""
        idx = np.r_[self.i_max:len(self.h_oe), 0]
        return self.h_oe[idx], self.b_g[idx]

    @property
    def h_amplitude_oe(self) -> float:
        return 0.5 * float(np.ptp(self.h_oe))

    def _zero(self, x, y) -> float:
        """x where y crosses zero along a branch (linear interpolation, first crossing)."""
        s = np.flatnonzero(np.sign(y[:-1]) != np.sign(y[1:]))
        if not len(s):
            return math.nan
        i = s[0]
        return float(x[i] - y[i] * (x[i + 1] - x[i]) / (y[i + 1] - y[i]))

    @property
    def coercivity_oe(self) -> float:
        """Half the H width of the loop at B = 0 (positive for a dissipative loop), Oe."""
        return 0.5 * (self._zero(*self.ascending_branch) - self._zero(*self.descending_branch))

    @property
    def remanence_g(self) -> float:
        """Half the B height of the loop at H = 0 (positive for a dissipative loop), G."""
        b_desc = self._zero(*self.descending_branch[::-1])
        b_asc = self._zero(*self.ascending_branch[::-1])
        return 0.5 * (b_desc - b_asc)

    @property
    def area_g_oe(self) -> float:
        """The loop integral of H dB over the cycle, G Oe (positive when dissipative; divide by
        4 pi for erg/cm^3, multiply by 1e-4 * 1000 / (4 pi) for J/m^3)."""
        h = np.r_[self.h_oe, self.h_oe[0]]
        b = np.r_[self.b_g, self.b_g[0]]
        return float(np.sum(0.5 * (h[1:] + h[:-1]) * np.diff(b)))

    def loopset(self, *, b_tol: float = 0.02, name: str = "rig") -> LoopSet:
        """The two branches as a cleaned :class:`LoopSet` (major-ascending, major-descending)."""
        (ha, ba), (hd, bd) = self.ascending_branch, self.descending_branch
        curves = [(f"{name} ascending", "major-ascending", ha, ba, None),
                  (f"{name} descending", "major-descending", hd, bd, None)]
        return _loopset(curves, self.source, "Oe", "G", b_tol)


def usst_rx_ohm(path: str | os.PathLike) -> float:
    """Rx of the USST-RADSAT recording at ``path``, by its folder's name (:data:`USST_RX_OHM`)."""
    folder = Path(path).parent.name
    try:
        return USST_RX_OHM[folder]
    except KeyError:
        raise LoopFileError(f"{path}: Rx of folder {folder!r} unknown: pass rx_ohm=") from None


def _sine_fit_residual(t, x, f):
    w = 2 * math.pi * f
    a = np.column_stack([np.cos(w * t), np.sin(w * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(a, x, rcond=None)
    return float(np.sum((a @ coef - x) ** 2)), coef


def estimate_frequency(t: np.ndarray, x: np.ndarray) -> float:
    """The frequency (Hz) of the sinusoid in ``x(t)``: the peak of a zero-padded FFT, refined by
    a least-squares sine fit (golden-section search on the frequency). Works on records holding
    about one cycle, where FFT bins alone are too coarse."""
    dt = float(np.median(np.diff(t)))
    x = x - x.mean()
    n = len(x)
    nfft = 16 * int(2 ** math.ceil(math.log2(n)))
    spec = np.abs(np.fft.rfft(x * np.hanning(n), nfft))
    freqs = np.fft.rfftfreq(nfft, dt)
    f0 = freqs[1 + int(np.argmax(spec[1:]))]
    span = t[-1] - t[0] + dt
    lo, hi = max(f0 - 1.0 / span, 0.25 * f0), f0 + 1.0 / span
    g = (math.sqrt(5) - 1) / 2
    c, d = hi - g * (hi - lo), lo + g * (hi - lo)
    fc, fd = _sine_fit_residual(t, x, c)[0], _sine_fit_residual(t, x, d)[0]
    for _ in range(60):
        if fc < fd:
            hi, d, fd = d, c, fc
            c = hi - g * (hi - lo)
            fc = _sine_fit_residual(t, x, c)[0]
        else:
            lo, c, fc = c, d, fd
            d = lo + g * (hi - lo)
            fd = _sine_fit_residual(t, x, d)[0]
    return 0.5 * (lo + hi)


def single_sample_outliers(v: np.ndarray, factor: float = OUTLIER_FACTOR) -> list[tuple[int, float]]:
    """Single-sample outliers of a uniformly sampled signal ``v`` (any unit): ``(index, score)``
    pairs, worst first.

    A sample's deviation is its distance from the line through its two neighbours (at the ends,
    from the line through the next two samples, extrapolated); its score is that deviation over
    a robust standard deviation of the sample-to-sample differences, 1.4826 times their median
    absolute deviation (at least the smallest non-zero difference, the quantisation step). A
    sample scoring above ``factor`` is an outlier; it is then replaced by its line and the search
    repeated (at most ``len(v) // 10`` outliers), so two outliers side by side are both found. A
    smooth signal's deviation is a fraction of its sample-to-sample difference, and noise scores
    a few; a value many times the signal's step (a cell cut from ``-5.0E-03`` to ``-5.0``)
    scores hundreds.
    """
    v = np.array(v, dtype=float)
    if v.size < 5:
        return []
    d = np.diff(v)
    step = np.abs(d[d != 0])
    if not step.size:
        return []
    scale = max(1.4826 * float(np.median(np.abs(d - np.median(d)))), float(step.min()))
    found: list[tuple[int, float]] = []
    for _ in range(v.size // 10):
        line = np.empty_like(v)
        line[1:-1] = 0.5 * (v[:-2] + v[2:])
        line[0] = 2.0 * v[1] - v[2]
        line[-1] = 2.0 * v[-2] - v[-3]
        dev = np.abs(v - line)
        i = int(np.argmax(dev))
        if not dev[i] > factor * scale:
            break
        found.append((i, float(dev[i] / scale)))
        v[i] = line[i]
    return found


def read_rig_recording(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read one oscilloscope CSV of the rig: ``(t [s], V1 [V], V2 [V])``.

    Two header lines, ``x-axis,1,2`` and ``second,Volt,Volt``, then three numbers a row. A
    recording that stops early (rows with blank cells to the end of the file, as some scope
    exports do) is cut at the first blank row.

    Single-sample outliers of V1 or V2 (:func:`single_sample_outliers`, e.g. a last row cut from
    ``-5.0E-03`` to ``-5.0``, a thousand times the signal) are dropped, each with a
    :class:`LoopDataWarning` naming the line, the channel and the value: a first or last row is
    removed (the record is one sample shorter), an interior sample is replaced by linear
    interpolation between the nearest good samples (so the time step stays uniform). More than
    1 % of a channel's samples outlying is refused: the record is not one clean recording.

    Raises:
        LoopFileError: wrong header, non-numeric cell, numbers after blank rows, fewer than 3
            rows, time not increasing with a uniform step, more than 1 % outliers in a channel.
    """
    name, text = _read_text(path)
    lines = text.splitlines()
    expect = (["x-axis", "1", "2"], ["second", "volt", "volt"])
    for k in range(2):
        got = [c.strip().lower() for c in lines[k].split(",")] if k < len(lines) else []
        if got != expect[k]:
            raise LoopFileError(f"{name}: line {k + 1}: wrong header {lines[k] if k < len(lines) else ''!r}"
                                f" (expected {','.join(expect[k])!r}, case-insensitive)")
    data = []
    stopped_at = None
    for lineno, line in enumerate(lines[2:], start=3):
        cells = [c.strip() for c in line.split(",")]
        if not line.strip() or any(not c for c in cells):
            stopped_at = stopped_at or lineno
            continue
        if stopped_at is not None:
            raise LoopFileError(f"{name}: line {lineno}: numbers after the blank row at line "
                                f"{stopped_at}")
        if len(cells) != 3:
            raise LoopFileError(f"{name}: line {lineno}: {len(cells)} cells, expected 3")
        data.append([_number(c, name, f"line {lineno}") for c in cells])
    if len(data) < 3:
        raise LoopFileError(f"{name}: only {len(data)} rows of numbers: too short to contain a "
                            "whole cycle")
    arr = np.array(data)
    dt = np.diff(arr[:, 0])
    step = float(np.median(dt))
    if not (step > 0 and np.all(np.abs(dt - step) <= 0.01 * step)):
        raise LoopFileError(f"{name}: time column is not increasing with a uniform step")
    n = len(arr)
    drop = set()
    for ch in (1, 2):
        found = single_sample_outliers(arr[:, ch])
        if len(found) > 0.01 * n:
            raise LoopFileError(f"{name}: CH{ch}: {len(found)} single-sample outliers (more than "
                                f"1 % of {n} samples), the first at line {min(found)[0] + 3}: not "
                                "one clean recording")
        bad = sorted(i for i, _ in found)
        for i, score in found:
            drop.update({i} & {0, n - 1})
            warnings.warn(f"{name}: line {i + 3}, CH{ch}: {arr[i, ch]:g} V lies {score:.0f} times "
                          "the channel's typical sample-to-sample change off its neighbours (a cut "
                          "or corrupted number?): "
                          + ("row dropped" if i in (0, n - 1) else "replaced by the line between "
                             "its neighbours"), LoopDataWarning, stacklevel=2)
        if bad:
            good = np.setdiff1d(np.arange(n), bad)
            arr[bad, ch] = np.interp(bad, good, arr[good, ch])
    if drop:
        arr = np.delete(arr, sorted(drop), axis=0)
    return arr[:, 0], arr[:, 1], arr[:, 2]


def rig_loop(t, v1, v2, *, rx_ohm: float, turns_per_m: float = 1.0e4,
             pickup_turns: float = 2929.0, pickup_radius_m: float = 0.5e-3,
             frequency_hz: float | None = None, air_flux: float = 0.0,
             pickup_sign: int | str = "auto", detrend: bool = True, n_bins: int | None = None,
             source: str = "recording") -> RigLoop:
    """Turn one rig recording (t [s], V1, V2 [V]) into a cycle-averaged B-H loop.

    Physics: H = n V1 / Rx (A/m); B_total = sign / (N2 pi r^2) * integral V2 dt (T), with
    ``sign`` = -1 by Lenz's law when the pickup is wired as the rig's readme describes.

    Steps: (1) the drive frequency is ``frequency_hz`` or estimated from V1
    (:func:`estimate_frequency`); (2) the record is cut to its K whole cycles (a shortfall of
    up to 2 % of a period is accepted for records that hold one cycle); (3) the means of V1
    and of V2 over those cycles are removed (offsets); (4) V2 is integrated (trapezoids);
    (5) integration drift: a straight line fitted to the means of B over each cycle is
    subtracted (with one cycle only its mean) -- unlike a least-squares line through B itself,
    this leaves a periodic signal untouched. After step (3) the integral already returns to
    its start over the K cycles, so (5) only acts on drift that is uneven in time (an offset
    that changes during the record); it removes no curvature, and ``detrend=False`` skips it;
    (6) ``pickup_sign="auto"`` picks the sign that
    makes B rise with H (mu > 0, true of air and of any rod), an int forces it; (7)
    ``air_flux * mu0 H`` is subtracted from B (0: B_total as measured; 1: B_total - mu0 H, the
    intrinsic induction mu0 M when the pickup hugs the rod; a no-rod run gives the rig's own
    factor, :func:`air_flux_factor`); (8) H and B are averaged in ``n_bins`` phase bins of the
    drive period (default: one bin per sample of a period, at most 200) and the cycle is
    started at the minimum of the drive's fundamental. The ascending branch is where the
    fundamental of the cycle-averaged H rises, the descending where it falls.

    Raises:
        LoopFileError: V1 or V2 constant; the record does not hold a whole cycle; the loop's B
            amplitude less its H amplitude (B - mu0 H, G - Oe) exceeds
            :data:`B_SATURATION_MAX_G` (2.45 T), which no soft magnetic material reaches:
            swapped channels or a wrong calibration.
    """
    t, v1, v2 = (np.asarray(a, dtype=float) for a in (t, v1, v2))
    for ch, v, what in ((1, v1, "drive resistor voltage: no drive field"),
                        (2, v2, "pickup EMF: no flux-density swing")):
        if not np.ptp(v) > 0:
            raise LoopFileError(f"{source}: CH{ch} is constant at {v[0]:g} V (the {what})")
    dt = float(np.median(np.diff(t)))
    f = float(frequency_hz) if frequency_hz is not None else estimate_frequency(t, v1)
    period = 1.0 / f
    span = t[-1] - t[0] + dt
    k = math.floor(span / period + 0.02)
    if k < 1 or period < 4 * dt:
        raise LoopFileError(f"{source}: too short to contain a whole cycle ({span:.4g} s "
                            f"recorded, drive period {period:.4g} s)")
    m = (t - t[0]) < k * period - 0.5 * dt
    t, v1, v2 = t[m], v1[m], v2[m]
    rel = t - t[0]

    h_am = turns_per_m * (v1 - v1.mean()) / rx_ohm
    e = v2 - v2.mean()
    flux = np.concatenate([[0.0], np.cumsum(0.5 * (e[1:] + e[:-1]) * np.diff(t))])
    b_t = flux / (pickup_turns * math.pi * pickup_radius_m**2)

    cyc = np.minimum((rel / period).astype(int), k - 1)
    means = np.array([b_t[cyc == j].mean() for j in range(k)])
    centres = np.array([rel[cyc == j].mean() for j in range(k)])
    slope = np.polyfit(centres, means, 1)[0] if k >= 2 else 0.0
    if detrend:
        b_t = b_t - slope * rel
    b_t = b_t - b_t.mean()

    if pickup_sign == "auto":
        sign = 1 if np.dot(h_am - h_am.mean(), b_t) >= 0 else -1
    elif pickup_sign in (1, -1):
        sign = int(pickup_sign)
    else:
        raise ValueError(f"pickup_sign must be 'auto', 1 or -1, not {pickup_sign!r}")
    b_t = sign * b_t - air_flux * MU0 * h_am
    # drift in G/s, as B reads after the sign choice (the drift removed when detrend is True)
    drift = float(units.b_to_g(sign * slope, "T"))

    per_cycle = round(period / dt)
    nb = n_bins or max(8, min(200, per_cycle))
    phase = (rel / period) % 1.0
    bins = np.minimum((phase * nb).astype(int), nb - 1)
    count = np.bincount(bins, minlength=nb)
    ok = count > 0
    h_f = np.bincount(bins, h_am, nb)[ok] / count[ok]
    b_f = np.bincount(bins, b_t, nb)[ok] / count[ok]
    ph = (np.arange(nb)[ok] + 0.5) / nb

    # fundamental of the folded H: H ~ c + a cos(2 pi ph) + b sin(2 pi ph) = c + R cos(2 pi (ph - ph0))
    a = 2 * np.mean(h_f * np.cos(2 * np.pi * ph))
    b = 2 * np.mean(h_f * np.sin(2 * np.pi * ph))
    ph0 = math.atan2(b, a) / (2 * math.pi)  # phase of the maximum
    ph_min = (ph0 + 0.5) % 1.0
    rot = (ph - ph_min) % 1.0
    order = np.argsort(rot, kind="stable")
    h_f, b_f, rot = h_f[order], b_f[order], rot[order]
    i_max = int(np.searchsorted(rot, 0.5))
    i_max = min(max(i_max, 1), len(rot) - 2)
    if abs(rot[i_max - 1] - 0.5) < abs(rot[i_max] - 0.5):
        i_max -= 1

    h_oe = units.h_to_oe(h_f, "A/m")
    b_g = units.b_to_g(b_f, "T")
    b_amp, h_amp = 0.5 * float(np.ptp(b_g)), 0.5 * float(np.ptp(h_oe))
    if b_amp - h_amp > B_SATURATION_MAX_G:
        raise LoopFileError(f"{source}: B swings by +-{b_amp / 1e4:.4g} T at an H amplitude of "
                            f"{h_amp:.4g} Oe, beyond the saturation of any soft magnetic material "
                            f"({B_SATURATION_MAX_G / 1e4:.2f} T, iron-cobalt): are CH1 (drive "
                            "resistor voltage) and CH2 (pickup EMF) swapped, or Rx, the pickup's "
                            "turns or radius wrong?")
    closure = float(abs(b_g[-1] - b_g[0]) / np.ptp(b_g)) if np.ptp(b_g) > 0 else 0.0
    return RigLoop(source, h_oe, b_g, i_max, f, k, sign, float(air_flux), drift, closure)


def read_rig_csv(path: str | os.PathLike, *, rx_ohm: float | None = None, **kwargs) -> RigLoop:
    """Read one USST-RADSAT rig recording and turn it into a loop (:func:`rig_loop`).

    ``rx_ohm`` defaults to the folder's series resistor (:func:`usst_rx_ohm`); the other
    defaults are the rig's readme: n = 1900 turns / 0.19 m = 1e4 /m, N2 = 2929, r = 0.5 mm. Use
    ``read_rig_csv(...).loopset()`` for the branches as a :class:`LoopSet`.
    """
    t, v1, v2 = read_rig_recording(path)
    if rx_ohm is None:
        rx_ohm = usst_rx_ohm(path)
    return rig_loop(t, v1, v2, rx_ohm=rx_ohm, source=str(path), **kwargs)


def air_flux_factor(no_rod: RigLoop) -> float:
    """The multiple of mu0 H that a no-rod loop's B is: its least-squares slope dB/d(mu0 H).
    1 when the pickup's area is pi r^2; larger when the pickup coil encloses air beside the rod.
    Pass it as ``air_flux=`` (built with ``air_flux=0``) to remove the air flux from rod runs."""
    h_t = MU0 * units.h_from_oe(no_rod.h_oe, "A/m")
    b_t = units.b_from_g(no_rod.b_g, "T")
    h_t = h_t - h_t.mean()
    return float(np.dot(h_t, b_t - b_t.mean()) / np.dot(h_t, h_t)) + no_rod.air_flux
