"""Judging a fitted table against the known model that made its data: the surrogate's Preisach model (:mod:`fitting.surrogate`) is the truth, its ring-sample
branches are the training data (demagnetisation-corrected with the report's eq. 1), and the
table's *traced* B is compared with the model's *rod* response
(:meth:`fitting.surrogate.PreisachModel.rod_trace`, H_e = H_i + D_M B solved exactly) on
histories that were never fitted:

* **FORCs across the whole range** -- from the upper tip down the major branch to a reversal and
  back up to the tip, for reversals at B / B_tip = -0.98 ... +0.98 on the descending branch
  (including close to both tips, where the interpolation between curves 1 and 3, and between 9
  and the top, is hardest), none at the four training levels;
* **descending minor branches** -- up the major ascending branch to B / B_tip = -0.9 ... +0.9,
  then down to the lower tip (the report's Figure 4-8 test, at several levels);
* **random histories** -- smooth random fields (a sum of sinusoids with random amplitudes and
  phases, decaying and growing like an attitude history) inside the major loop; 20 by default,
  since a few are too few to judge two tables by (the ranking of two tables on the first 3 can
  be the opposite of their ranking on all 20).

:func:`worst_sample` says where a table's largest error on a group lies and which reference
curves the tracer was interpolating there (eqs. 70-73).

Units: H in Oe (the rod's applied field H_e unless named ``_i``), B in G.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

import hystjax
from hystjax import hysteresis

from . import ge1964, joint
from .surrogate import PreisachModel

__all__ = [
    "FORC_LEVELS",
    "MINOR_LEVELS",
    "LoopArea",
    "WorstSample",
    "holdout_groups",
    "random_history",
    "steady_loop_areas",
    "training_measurements",
    "worst_sample",
]

#: Reversal levels (B / B_tip on the descending major branch) of the held-out FORCs; the
#: training curves begin at -0.95, -0.8, -0.4, +0.4 (fitting.surrogate.ASCENDING_BEGIN_FRACTIONS).
FORC_LEVELS = (-0.98, -0.9, -0.6, -0.2, 0.0, 0.2, 0.6, 0.8, 0.9, 0.98)
#: Levels (B / B_tip on the ascending major branch) where the held-out descending branches start.
MINOR_LEVELS = (-0.9, -0.5, 0.0, 0.5, 0.9)


def training_measurements(loops, d_m: float = ge1964.D_M_REPORT) -> list[joint.Measurement]:
    """The joint fit's training histories from a ring-sample loop set (``fitting.readers``
    ``LoopSet``, H_i in Oe, B in G): the major loop, and each ascending curve as a first-order
    reversal history, all in H_e = H_i + D_M B (eq. 1)."""
    major, down = loops.major_ascending(), loops.major_descending()
    he_up = ge1964.demag_correct(major.h_oe, major.b_g, d_m)
    he_down = ge1964.demag_correct(down.h_oe, down.b_g, d_m)
    h_tip_e = float(he_up[-1])
    out = [joint.major_loop_measurement(he_up, major.b_g, he_down, down.b_g)]
    for curve in loops.ascending():
        h_e = ge1964.demag_correct(curve.h_oe, curve.b_g, d_m)
        out.append(joint.forc_measurement(h_e[0], h_e, curve.b_g, h_tip_e))
    return out


def random_history(rng: np.random.Generator, h_tip_oe: float, n: int, *, cycles: float = 12.0,
                   harmonics: int = 4, fill: float = 0.95) -> np.ndarray:
    """A smooth random applied-field history (Oe) of ``n`` samples inside +-``fill`` H_tip: a sum
    of ``harmonics`` sinusoids of random frequency (up to ``cycles`` cycles over the history),
    amplitude and phase, under a slowly varying random envelope."""
    t = np.linspace(0.0, 1.0, n)
    h = np.zeros(n)
    for _ in range(harmonics):
        f = rng.uniform(1.0, cycles)
        h += rng.uniform(0.3, 1.0) * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
    envelope = 0.4 + 0.6 * np.abs(np.sin(np.pi * (t * rng.uniform(0.5, 1.5) + rng.uniform())))
    h *= envelope
    return fill * h_tip_oe * h / np.max(np.abs(h))


def holdout_groups(model: PreisachModel, *, h_m_oe: float, d_m: float = ge1964.D_M_REPORT,
                   forc_levels=FORC_LEVELS, minor_levels=MINOR_LEVELS, n_random: int = 20,
                   random_samples: int = 600, samples: int = 60, seed: int = 0
                   ) -> dict[str, list[joint.Measurement]]:
    """Held-out measurements made by the known model's rod response.

    Args:
        model: the material model (ring-sample, internal field).
        h_m_oe: internal tip field of the major loop the table was fitted to, Oe.
        d_m: demagnetisation factor of the rod, Oe/G (eq. 1).
        forc_levels, minor_levels: see :data:`FORC_LEVELS`, :data:`MINOR_LEVELS`.
        n_random, random_samples: number and length of the random histories.
        samples: points per branch leg.
        seed: seed of the random histories.

    Returns:
        {"FORCs across the range": [...], "descending minor branches": [...],
        "random histories": [...]} of :class:`fitting.joint.Measurement`; B is the model's rod
        response at every sample (NaN on legs that only drive the history).
    """
    b_m = float(model.tip(h_m_oe))
    h_tip_e = h_m_oe + d_m * b_m
    groups: dict[str, list[joint.Measurement]] = {}

    forcs = []
    for level in forc_levels:
        h_ri = model.field_on_descending(level * b_m, h_m_oe)
        h_r = h_ri + d_m * level * b_m
        down = np.linspace(h_tip_e, h_r, samples)
        up = np.linspace(h_r, h_tip_e, samples)[1:]
        path = np.concatenate([down, up])
        b, _ = model.rod_trace(path, d_m=d_m, h_m=h_m_oe, ascending=False)
        b[: samples - 1] = np.nan
        forcs.append(joint.Measurement(path, b, -1.0, f"FORC from B = {level:+.2f} B_tip"))
    groups["FORCs across the range"] = forcs

    minors = []
    for level in minor_levels:
        h_ai = model.field_on_ascending(level * b_m, h_m_oe)
        h_a = h_ai + d_m * level * b_m
        up = np.linspace(-h_tip_e, h_a, samples)
        down = np.linspace(h_a, -h_tip_e, samples)[1:]
        path = np.concatenate([up, down])
        b, _ = model.rod_trace(path, d_m=d_m, h_m=h_m_oe, ascending=True)
        b[: samples - 1] = np.nan
        minors.append(joint.Measurement(path, b, 1.0, f"descending from B = {level:+.2f} B_tip"))
    groups["descending minor branches"] = minors

    rng = np.random.default_rng(seed)
    randoms = []
    for k in range(n_random):
        path = random_history(rng, h_tip_e, random_samples)
        rising = path[1] > path[0]
        b, _ = model.rod_trace(path, d_m=d_m, h_m=h_m_oe, ascending=bool(rising))
        randoms.append(joint.Measurement(path, b, 1.0 if rising else -1.0, f"random history {k}"))
    groups["random histories"] = randoms
    return groups


@dataclasses.dataclass(frozen=True)
class LoopArea:
    """The steady symmetric loop at one field amplitude: the energy per cycle, the quantity the
    damping depends on (section 3.2 of the report: torque x angle per cycle = V/(4 pi) * area).

    Attributes:
        amplitude_oe: the applied-field amplitude, Oe.
        true_g_oe: the loop integral of H dB of the known model's rod, G Oe.
        traced_g_oe: the same for the table's traced loop, G Oe.
        max_error_g: max |B_traced - B_true| over the cycle, G.
    """

    amplitude_oe: float
    true_g_oe: float
    traced_g_oe: float
    max_error_g: float

    @property
    def ratio(self) -> float:
        """traced / true area."""
        return self.traced_g_oe / self.true_g_oe


def _area(h, b):
    h, b = np.r_[h, h[0]], np.r_[b, b[0]]
    return float(np.sum(0.5 * (h[1:] + h[:-1]) * np.diff(b)))


def steady_loop_areas(table, model: PreisachModel, *, h_m_oe: float, d_m: float = ge1964.D_M_REPORT,
                      fractions=(0.1, 0.2, 0.3, 0.5, 0.7, 0.85, 0.95, 1.0), samples: int = 240,
                      cycles: int = 3) -> list[LoopArea]:
    """Cycle the applied field H_e = -A cos(phase) at amplitudes A = fraction x H_tip (the
    table's tip) for ``cycles`` cycles, starting on the major loop at -A, through the table and
    through the known model's rod (:meth:`PreisachModel.rod_trace`, internal tip ``h_m_oe``,
    ``d_m`` Oe/G), and compare the last cycles' areas."""
    out = []
    h_tip = float(table.h_tip)
    phase = np.linspace(0.0, 2.0 * np.pi, samples, endpoint=False)
    for frac in fractions:
        cycle = -frac * h_tip * np.cos(phase)
        path = np.tile(cycle, cycles)
        truth, _ = model.rod_trace(path, d_m=d_m, h_m=h_m_oe)
        traced = np.asarray(hystjax.trace(table, jnp.asarray(path), initial_increment=1.0).b)
        t, m = truth[-samples:], traced[-samples:]
        out.append(LoopArea(amplitude_oe=float(frac * h_tip), true_g_oe=_area(cycle, t),
                            traced_g_oe=_area(cycle, m), max_error_g=float(np.max(np.abs(m - t)))))
    return out


@dataclasses.dataclass(frozen=True)
class WorstSample:
    """The sample with a table's largest traced-B error over a set of measurements, and the
    branch the tracer was on there (units: Oe and G).

    Attributes:
        measurement: name of the measurement; index: the sample's index in it.
        field_oe, b_true_g, b_traced_g: the sample's field, measured (reference) B and traced B.
        depth: stack depth J there (2: on the major loop).
        direction: +1 ascending, -1 descending.
        begin, end: (H, B) of the present branch's beginning and end points (stack entries J and
            J-1).
        curves: the 1-based (lower, upper) reference curves interpolated (eq. 70), chosen by the
            beginning flux density s B_begin against the curves' a0.
        k_begin, k_end: the interpolation coefficient at the beginning and end point
            (eqs. 72, 73).
    """

    measurement: str
    index: int
    field_oe: float
    b_true_g: float
    b_traced_g: float
    depth: int
    direction: float
    begin: tuple[float, float]
    end: tuple[float, float]
    curves: tuple[int, int]
    k_begin: float
    k_end: float

    @property
    def error_g(self) -> float:
        """B_traced - B_true, G."""
        return self.b_traced_g - self.b_true_g

    def __str__(self) -> str:
        return (f"{self.measurement}, sample {self.index}: H {self.field_oe:+.4f} Oe, B {self.b_true_g:.0f} G, "
                f"error {self.error_g:+.1f} G; depth {self.depth}, "
                f"{'ascending' if self.direction > 0 else 'descending'} from ({self.begin[0]:+.4f} Oe, "
                f"{self.begin[1]:.0f} G) to ({self.end[0]:+.4f} Oe, {self.end[1]:.0f} G) between curves "
                f"{self.curves[0]} and {self.curves[1]}, k {self.k_begin:.3f} -> {self.k_end:.3f}")


def worst_sample(table, measurements, *, capacity: int = hystjax.DEFAULT_CAPACITY) -> WorstSample:
    """:class:`WorstSample` of ``table`` (Oe, G) over ``measurements``
    (:class:`fitting.joint.Measurement`): the measured sample with the largest
    |B_traced - B|, with the tracer's state there (the history is traced up to that sample and
    the branch is read from the stack, the curve pair and coefficients from
    :func:`hystjax.hysteresis.interpolation_pair`, eqs. 70, 72 and 73)."""
    best = None
    for m in measurements:
        b = np.asarray(hystjax.trace(table, jnp.asarray(m.fields_oe), initial_increment=m.initial_increment,
                                     capacity=capacity).b)
        err = np.where(m.measured, np.abs(b - np.nan_to_num(m.b_g)), -np.inf)
        i = int(np.argmax(err))
        if best is None or err[i] > best[0]:
            best = (float(err[i]), m, i, float(b[i]))
    _, m, i, b_traced = best
    run = hystjax.trace(table, jnp.asarray(m.fields_oe[: i + 1]), initial_increment=m.initial_increment,
                        capacity=capacity)
    st = run.final
    depth = int(st.depth)
    s = float(st.direction)
    hb, bb = float(st.stack_h[depth - 1]), float(st.stack_b[depth - 1])
    he, be = float(st.stack_h[depth - 2]), float(st.stack_b[depth - 2])
    lower, upper, k_begin, k_end = hysteresis.interpolation_pair(table, hb, bb, he, be, s)
    return WorstSample(measurement=m.name, index=i, field_oe=float(m.fields_oe[i]), b_true_g=float(m.b_g[i]),
                       b_traced_g=b_traced, depth=depth, direction=s, begin=(hb, bb), end=(he, be),
                       curves=(int(lower) + 1, int(upper) + 1), k_begin=float(k_begin),
                       k_end=float(k_end))
