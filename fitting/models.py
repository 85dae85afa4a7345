"""Every rod model of :mod:`hystjax.rodmodel` fitted to the same measured branches, and judged by
leaving one measured curve out (:func:`fit_model`, :func:`cross_validate`, :func:`compare`).

Each measured branch is an experiment a history-dependent model can replay:

* ``major-ascending``: the rod on its major loop at the branch's first field (-tip), rising;
* ``major-descending``: on its major loop at the first field (+tip), falling;
* ``ascending``: from the major loop's positive tip down to the branch's first field, then up
  along it (a first-order reversal curve);
* ``descending``: from the negative tip up to the branch's first field, then down along it;
* ``cycle``: a steady loop: from the major loop at the cycle's smallest field, rising, the cycle
  :data:`CYCLE_REPEATS` times over, the last compared less its mean (a steady loop's level
  depends on the history before it, which a loop measurement does not record; a symmetric
  material's steady symmetric loop is centred on zero).

Every model starts where :func:`hystjax.rodmodel.init` puts it (the GE table, Preisach and
Jiles-Atherton on their major loop of the data's tip; Flatley-Henretty on its limiting loop)
and is compared with the data at the branch's own samples. The GE table comes from the report's
pipeline (:func:`fitting.workflow.fit_loops`, which uses the major ascending branch and the
ascending curves); the Preisach table from one regularised linear least-squares solve over
every branch given (:mod:`fitting.everett`: its traced B is linear in the table), with a mean
field chosen from the cycles when cycles are given (:func:`fit_model`); the other
models are fitted by L-BFGS on the mean squared traced error of every branch given, with their
parameters kept in range by the transforms below.

The cross-validation leaves out, in turn, each measured branch other than the major ascending
one (every model needs the loop's tip from it), fits the rest, and traces the one left out: its
RMS error as a fraction of B_tip is the figure a model is judged by.

Units: H in Oe (the rod's field H_e: ring data are corrected by D_M first, except for the
Preisach table, which is the material's and carries D_M), B in G.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from hystjax import FlatleyHenretty, JilesAtherton, rodmodel

from . import everett, readers, workflow
from ._optim import HostObjective, lbfgs_stepper
from ._programs import _cached_program, _fingerprint

__all__ = ["MODEL_NAMES", "CrossValidation", "Experiments", "MeanFieldWarning", "ModelFit",
           "compare", "cross_validate", "experiments", "fit_model", "replay", "traced"]


class MeanFieldWarning(readers.LoopDataWarning):
    """A Preisach fit's mean field (:func:`fit_model`) at the end of its search range: the
    cycles do not set it. The message is one line."""


#: The models ``hystjax fit --model`` fits, in the order it prints them.
MODEL_NAMES = ("ge1964", "preisach", "flatley-henretty", "jiles-atherton")
#: Field samples of the lead-in from a tip to a branch's first field.
LEAD_IN = 64
#: L-BFGS steps of a fit.
STEPS = 150
#: L-BFGS steps of each cross-validation fold, from the fit to every branch.
FOLD_STEPS = 40
#: Drive cycles a rig loop is traced for; the last is compared (:func:`rig_experiments`).
RIG_CYCLES = 3
#: Drive cycles a measured steady loop (kind ``cycle``) is traced for; the last is compared.
CYCLE_REPEATS = 3
#: The largest mean field of a Preisach fit, as |alpha| B_tip / H_tip: the coefficient alpha
#: (Oe/G) of B = P(H + alpha B) is searched in this range (:func:`fit_model`).
MEAN_FIELD_RANGE = 0.25


@dataclasses.dataclass(frozen=True)
class Experiments:
    """The branches as replayable experiments, padded to one length.

    Attributes:
        names: each branch's name.
        kinds: each branch's kind.
        fields: (E, L) the field path of each experiment, Oe (padded by repeating its last field,
            which changes no model's state).
        direction: (E,) +1 rising or -1 falling at the first field.
        measured: (E, L) the measured B where the path is at a branch sample, G (0 elsewhere).
        compared: (E, L) 1.0 at the branch samples, 0 on lead-ins and padding.
        h_tip, b_tip: the major ascending branch's point of largest H, Oe and G (for rig
            loops, :func:`rig_experiments`: the largest peak field and its loop's largest B).
        centred: (E,) 1.0 where the experiment's traced B is compared after its mean over the
            compared samples is taken off (a steady loop: a ``cycle`` branch, or a rig loop,
            whose measured B averages to zero), else 0.0; None: none is.
    """

    names: tuple[str, ...]
    kinds: tuple[str, ...]
    fields: np.ndarray
    direction: np.ndarray
    measured: np.ndarray
    compared: np.ndarray
    h_tip: float
    b_tip: float
    centred: np.ndarray | None = None

    def compare(self, b):
        """``b`` (E, L; G), traced along the experiments, as it is compared with ``measured``:
        the centred experiments less their mean over the compared samples. Traceable."""
        if self.centred is None:
            return b
        window = jnp.asarray(self.compared)
        mean = jnp.sum(window * b, axis=-1, keepdims=True) / jnp.sum(window, axis=-1, keepdims=True)
        return b - jnp.asarray(self.centred)[:, None] * mean


def experiments(branches: Sequence[readers.Branch], *, d_m: float | None = None) -> Experiments:
    """The experiments for ``branches`` (exactly one ``major-ascending``; H in Oe, the data's
    field, corrected to H_e = H_i + D_M B when ``d_m`` (Oe/G) is given; B in G)."""
    majors = [b for b in branches if b.kind == "major-ascending"]
    if len(majors) != 1:
        raise workflow.FitInputError(f"need exactly one major-ascending branch, found {len(majors)}")
    fields = [workflow.in_table_field(b, d_m) for b in branches]
    h_major, b_major = fields[branches.index(majors[0])]
    i_tip = int(np.argmax(h_major))
    h_tip, b_tip = float(h_major[i_tip]), float(b_major[i_tip])
    paths, directions, measured, compared = [], [], [], []
    for br, (h, b) in zip(branches, fields, strict=True):
        rising = br.kind in readers.ASCENDING_KINDS
        if br.kind == "cycle":  # from the major loop at its smallest field, rising, repeated
            lead = np.tile(h, CYCLE_REPEATS - 1)
            paths.append(np.concatenate([lead, h]))
            directions.append(1.0)
            measured.append(np.concatenate([np.zeros(lead.size), b]))
            compared.append(np.concatenate([np.zeros(lead.size), np.ones(h.size)]))
            continue
        if br.kind.startswith("major"):
            lead = np.zeros(0)
            start = 1.0 if rising else -1.0
        else:  # from the far tip to the branch's first field, then along it
            far = h_tip if rising else -h_tip
            lead = np.linspace(far, h[0], LEAD_IN, endpoint=False)
            start = -1.0 if rising else 1.0
        paths.append(np.concatenate([lead, h]))
        directions.append(start)
        measured.append(np.concatenate([np.zeros(lead.size), b]))
        compared.append(np.concatenate([np.zeros(lead.size), np.ones(h.size)]))
    n = max(p.size for p in paths)

    def pad(a, fill):  # to length n, by ``fill`` or (None) by repeating the last value
        return np.concatenate([a, np.full(n - a.size, a[-1] if fill is None else fill)])

    cycles = np.asarray([float(b.kind == "cycle") for b in branches])
    return Experiments(
        names=tuple(b.name for b in branches), kinds=tuple(b.kind for b in branches),
        fields=np.stack([pad(p, None) for p in paths]), direction=np.asarray(directions),
        measured=np.stack([pad(m, 0.0) for m in measured]),
        compared=np.stack([pad(c, 0.0) for c in compared]), h_tip=h_tip, b_tip=b_tip,
        centred=cycles if cycles.any() else None)


def rig_experiments(loops, *, cycles: int = RIG_CYCLES) -> Experiments:
    """Each rig recording (:class:`fitting.rig.RigLoop`: its folded cycle, H in Oe, B in G
    centred on zero) as an experiment: the cycle ``cycles`` times over, from the model's major
    loop at the drive's minimum, rising, compared on the last cycle with its mean taken off
    (the rig's flux has no absolute level). A loop must be steady after ``cycles - 1`` cycles
    for the model, as a rig's drive makes it."""
    if not loops:
        raise workflow.FitInputError("no rig loops to fit")
    paths, measured, compared = [], [], []
    for loop in loops:
        h = np.asarray(loop.h_oe, dtype=float)
        b = np.asarray(loop.b_g, dtype=float)
        paths.append(np.tile(h, cycles))
        measured.append(np.concatenate([np.zeros(h.size * (cycles - 1)), b - b.mean()]))
        compared.append(np.concatenate([np.zeros(h.size * (cycles - 1)), np.ones(h.size)]))
    n = max(p.size for p in paths)

    def pad(a, last):
        return np.concatenate([a, np.full(n - a.size, a[-1] if last else 0.0)])

    peak = [float(np.max(np.abs(p))) for p in paths]
    big = int(np.argmax(peak))
    return Experiments(
        names=tuple(Path(loop.source).name for loop in loops), kinds=("cycle",) * len(loops),
        fields=np.stack([pad(p, True) for p in paths]), direction=np.ones(len(loops)),
        measured=np.stack([pad(m, False) for m in measured]),
        compared=np.stack([pad(c, False) for c in compared]), h_tip=peak[big],
        b_tip=float(np.max(np.abs(measured[big]))), centred=np.ones(len(loops)))


@jax.jit
def traced(model, fields, direction):
    """B (G) of ``model`` along each experiment's field path, (E, L): each starts at its first
    field (:func:`hystjax.rodmodel.init` in ``direction``) and takes the rest as accepted
    steps. Traceable and differentiable in the model. Jitted, so that the calls made outside
    a compiled fit (its errors, a test's replay) compile one program per model type and shape
    instead of a new scan at each call."""

    def one(path, start):
        state = rodmodel.init(model, path[0], start)

        def step(s, h):
            s = rodmodel.update(model, s, h)
            return s, s.b

        _, b = jax.lax.scan(step, state, path[1:])
        return jnp.concatenate([state.b[None], b])

    return jax.vmap(one)(jnp.asarray(fields), jnp.asarray(direction))


def replay(model, branches: Sequence[readers.Branch]) -> list[readers.Branch]:
    """The branches ``model`` makes along the same fields: each branch's experiment
    (:func:`experiments`; H in Oe, the model's field) traced by the model, B (G) replaced by
    the traced B at the branch's samples. A known model's measurement set: the truth of a
    synthetic fit, or a prediction to compare with a measurement."""
    ex = experiments(branches)
    b = np.asarray(traced(model, ex.fields, ex.direction))
    out = []
    for i, br in enumerate(branches):
        at = np.flatnonzero(ex.compared[i] > 0)[: br.h_oe.size]
        out.append(readers.Branch(br.name, br.kind, br.h_oe.copy(), b[i][at]))
    return out


@dataclasses.dataclass(frozen=True)
class ModelFit:
    """One model fitted to some experiments.

    Attributes:
        name: the model's name (:data:`MODEL_NAMES`).
        model: the fitted model (Oe, G).
        rms_g, max_g: its traced error over the branches it was fitted to, G.
        per_branch: (branch name, RMS error in G) for every experiment, fitted or not.
        theta: the unconstrained parameters the optimiser ended at (None for the GE table).
        mean_field: the Preisach table's mean-field coefficient alpha of B = P(H + alpha B),
            Oe/G, chosen from the cycles (:func:`fit_model`); 0.0 for every other fit.
    """

    name: str
    model: object
    rms_g: float
    max_g: float
    per_branch: tuple[tuple[str, float], ...]
    theta: np.ndarray | None = None
    mean_field: float = 0.0


def _errors(model, ex: Experiments, weights):
    b = np.asarray(ex.compare(traced(model, ex.fields, ex.direction)))
    err = (b - ex.measured) * ex.compared
    w = ex.compared * weights[:, None]
    rms = float(np.sqrt(np.sum(w * err**2) / np.sum(w)))
    mx = float(np.max(np.abs(err) * (w > 0)))
    per = tuple((name, float(np.sqrt(np.sum(ex.compared[i] * err[i] ** 2) / np.sum(ex.compared[i]))))
                for i, name in enumerate(ex.names))
    return rms, mx, per


# -- parameter transforms: an unconstrained vector <-> a model ------------------------------

def _flatley_henretty(theta, h_tip):
    del h_tip
    b_s = jnp.exp(theta[0])
    return FlatleyHenretty(b_s, b_s * jax.nn.sigmoid(theta[1]), jnp.exp(theta[2]))


def _flatley_henretty_start(ex: Experiments) -> np.ndarray:
    """From the major ascending branch: Hc where it crosses B = 0, Br = -B at H = 0, and Bs a
    fifth above the tip."""
    h, b = _major(ex)
    h_c = max(float(np.interp(0.0, b, h)), 1e-3 * ex.h_tip)
    b_r = min(max(-float(np.interp(0.0, h, b)), 1e-3 * ex.b_tip), 0.9 * ex.b_tip)
    b_s = 1.2 * ex.b_tip
    return np.array([math.log(b_s), math.log(b_r / (b_s - b_r)), math.log(h_c)])


#: The upper bound of a fitted Jiles-Atherton saturation Js, G: 25 kG, above the highest
#: saturation of any soft magnetic material (iron-cobalt, 24 kG). Branches far below
#: saturation (a long thin rod's material loop: its internal field stays near the coercivity)
#: leave Js and a free to grow together without bound, Js / a fixed; the bound keeps the fit
#: a finite model.
JA_JS_MAX_G = 25_000.0


def _jiles_atherton(theta, h_tip):
    return JilesAtherton(j_s=JA_JS_MAX_G * jax.nn.sigmoid(theta[0]), a=jnp.exp(theta[1]),
                         k=jnp.exp(theta[2]), alpha=jnp.exp(theta[3]), c=jax.nn.sigmoid(theta[4]),
                         d_m=jnp.zeros_like(h_tip), h_tip=h_tip, substeps=2)


def _jiles_atherton_start(ex: Experiments) -> np.ndarray:
    """Two starts, rows: Js a tenth above the tip (below :data:`JA_JS_MAX_G`), alpha small,
    c = 0.2, and k at the coercivity; a at the coercivity (a square loop) or where the
    anhysteretic slope Js / 3a is the loop's mean slope B_tip / H_tip (a sheared rod loop, like
    a rig's)."""
    h, b = _major(ex)
    h_c = max(float(np.interp(0.0, b, h)), 1e-3 * ex.h_tip)
    j_s = min(1.1 * ex.b_tip, 0.99 * JA_JS_MAX_G)
    rows = []
    for a in (h_c, max(h_c, j_s * ex.h_tip / (3.0 * ex.b_tip))):
        rows.append([math.log(j_s / (JA_JS_MAX_G - j_s)), math.log(a), math.log(h_c),
                     math.log(1e-3 * h_c / ex.b_tip), math.log(0.2 / 0.8)])
    return np.array(rows)


_TRANSFORMS = {"flatley-henretty": (_flatley_henretty, _flatley_henretty_start),
               "jiles-atherton": (_jiles_atherton, _jiles_atherton_start)}


class _FitData(NamedTuple):
    """The arrays of a fit, passed to the jitted step (so folds that differ only in ``mask``
    share one compiled program): paths (Oe), start directions, measured B (G), the weight of
    each sample, the loss's normaliser (G^2) and the data's tip field (Oe)."""

    fields: jax.Array
    direction: jax.Array
    target: jax.Array
    mask: jax.Array
    scale: jax.Array
    h_tip: jax.Array
    window: jax.Array
    centred: jax.Array


def _objective(name: str, theta, data: _FitData):
    """The weighted mean squared traced error over B_tip^2 (dimensionless)."""
    b = traced(_TRANSFORMS[name][0](theta, data.h_tip), data.fields, data.direction)
    mean = jnp.sum(data.window * b, axis=-1, keepdims=True) / jnp.sum(data.window, axis=-1,
                                                                      keepdims=True)
    b = b - data.centred[:, None] * mean
    return jnp.sum(data.mask * (b - data.target) ** 2) / data.scale


#: The objective and its gradient, one program per model type and shapes: the optimiser's steps
#: call it, and so do the choice among starts and the final value (a gradient computed there
#: for nothing costs less than compiling the objective alone as a second program).
_value_and_grad = jax.jit(jax.value_and_grad(_objective, argnums=1), static_argnums=0)


def _value(name: str, theta, data: _FitData) -> float:
    return float(_value_and_grad(name, theta, data)[0])


def _lbfgs_stepper(name: str, data: _FitData, n: int):
    """optax L-BFGS (zoom line search) on :func:`_objective` of the (n,) parameters: ``(init,
    step)`` of :func:`fitting._optim.lbfgs_stepper`, whose step calls the one compiled
    value-and-gradient program of this model type and these shapes (:data:`_value_and_grad`,
    shared by every fold) through :class:`fitting._optim.HostObjective`."""
    objective = HostObjective(lambda theta: _value_and_grad(name, jnp.asarray(theta), data), n)
    return lbfgs_stepper(objective)


def _major(ex: Experiments) -> tuple[np.ndarray, np.ndarray]:
    """(H, B) of the major ascending branch: the measured one, or the rising half of the rig
    loop of the largest peak field."""
    if "major-ascending" in ex.kinds:
        i = ex.kinds.index("major-ascending")
        keep = ex.compared[i] > 0
        return ex.fields[i][keep], ex.measured[i][keep]
    i = int(np.argmax(np.max(np.abs(ex.fields), axis=1)))
    keep = ex.compared[i] > 0
    h, b = ex.fields[i][keep], ex.measured[i][keep]
    rising = np.gradient(h) > 0
    order = np.argsort(b[rising])  # np.interp needs increasing B for Hc
    return h[rising][order], b[rising][order]


def fit_model(name: str, branches: Sequence[readers.Branch], *, d_m: float | None = None,
              weights: Sequence[float] | None = None, steps: int = STEPS, degree: int = 7,
              ex: Experiments | None = None, start: np.ndarray | None = None,
              design: everett.Design | None = None) -> ModelFit:
    """Fit the model ``name`` (:data:`MODEL_NAMES`) to ``branches`` (H in Oe, the data's field;
    ring data with ``d_m`` in Oe/G). ``weights`` (one per branch, 0 or 1) leaves branches out
    of the fit; their errors are still reported. ``ex``: the experiments, when made already;
    ``start``: the unconstrained parameters to start from (default: from the data);
    ``design``: the Preisach fit's linear map (:func:`fitting.everett.design`) of the
    experiments in the data's field as measured, when made already (used when no cycle sets
    a mean field).

    Ring data (``d_m`` given) are fitted in the rod's field H_e, except by Preisach: its table is
    identified from the branches as measured, in the internal field, and the model carries
    D_M, so the rod solves H_i = H_e - D_M B exactly at every step (:mod:`hystjax.preisach`).
    Its errors, like every model's, are those of the rod replaying the branches in H_e. A
    fitted Jiles-Atherton Js stays below :data:`JA_JS_MAX_G`.

    The Preisach fit takes a mean field from the cycles (measured steady loops) when both
    cycles and other branches are fitted: the model B = P(H + alpha B), whose minor loops are
    not congruent as a plain Preisach model's are. It is the Preisach table identified in
    H + alpha B (with the measured B) and traced with D_M - alpha in place of D_M, by the same
    exact solve. The branches cannot choose alpha, since the table absorbs it; the cycles
    can. For each alpha of :func:`_minimise_scalar`'s search over ``|alpha| B_tip / H_tip <=``
    :data:`MEAN_FIELD_RANGE` (and D_M - alpha >= 0), the table is fitted to the branches
    alone and its steady loops are traced; the alpha whose loops are nearest the measured
    cycles (RMS, each less its mean) is kept, and the table is then fitted to every branch
    and cycle at that alpha (:attr:`ModelFit.mean_field`). An alpha at the end of the range
    means that the cycles do not set it (typically: no reversal curve covers their fields),
    and gives a :class:`MeanFieldWarning`."""
    ex = experiments(branches, d_m=d_m) if ex is None else ex

    def table(kept):
        loops = readers.LoopSet(tuple(kept), "branches", readers.CleaningReport(()))
        return workflow.fit_loops(loops, degree=degree, d_m=d_m).table

    return _fit(name, branches, ex, weights, table, steps=steps, start=start, design=design,
                field=_preisach_field(branches, d_m) if name == "preisach" else None)


def _preisach_field(branches: Sequence[readers.Branch], d_m: float | None):
    """``(alpha, cycles) -> (experiments, D_M)``: the experiments of the branches (without the
    cycles when ``cycles`` is False) in the Preisach table's field H + alpha B (H as measured:
    the internal field of ring data; alpha in Oe/G), and the D_M (Oe/G) the rod then traces
    with, ``d_m - alpha``."""
    d_m0 = float(d_m) if d_m else 0.0

    def at(alpha: float, cycles: bool = True):
        kept = [b for b in branches if cycles or b.kind != "cycle"]
        if alpha != 0.0:
            kept = [readers.Branch(b.name, b.kind, b.h_oe + alpha * b.b_g, b.b_g) for b in kept]
        return experiments(kept), d_m0 - alpha

    return at


def _minimise_scalar(f, lo: float, hi: float, *, grid: int = 11, iterations: int = 10) -> float:
    """The x in [lo, hi] of the smallest f(x) found: a uniform grid of ``grid`` points, then
    golden-section steps inside the two grid intervals around the grid's best point.
    Deterministic; f need only be unimodal near its grid minimum."""
    xs = np.linspace(lo, hi, grid)
    values = [f(float(x)) for x in xs]
    seen = list(zip(values, xs, strict=True))
    k = int(np.argmin(values))
    a, b = xs[max(k - 1, 0)], xs[min(k + 1, grid - 1)]
    r = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - r * (b - a), a + r * (b - a)
    fc, fd = f(float(c)), f(float(d))
    seen += [(fc, c), (fd, d)]
    for _ in range(iterations):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - r * (b - a)
            fc = f(float(c))
            seen.append((fc, c))
        else:
            a, c, fc = c, d, fd
            d = a + r * (b - a)
            fd = f(float(d))
            seen.append((fd, d))
    return float(min(seen, key=lambda v: (v[0], abs(v[1])))[1])


def _preisach(field, ex: Experiments, w: np.ndarray, design) -> tuple[object, float]:
    """The Preisach model fitted to the experiments ``ex`` (weights ``w``) through ``field``
    (:func:`_preisach_field`), and its mean field alpha (Oe/G): see :func:`fit_model`."""

    is_cycle = np.asarray([k == "cycle" for k in ex.kinds])

    def fitted(alpha, with_cycles=True, d=None):
        fx, d_m = field(alpha, with_cycles)
        weights = w if with_cycles else w[~is_cycle]
        d = _design(fx) if d is None else d
        model = everett.solve(d, fx.measured, fx.compared * weights[:, None], fx.b_tip)
        return dataclasses.replace(model, d_m=jnp.asarray(d_m)) if d_m else model

    cycles = is_cycle & (w > 0)
    if not cycles.any() or not (~is_cycle & (w > 0)).any():
        return fitted(0.0, d=design), 0.0
    tip, d_m0 = field(0.0, False)
    reach = MEAN_FIELD_RANGE * tip.h_tip / tip.b_tip

    def loops_error(alpha):  # the cycles predicted by the table of the other branches
        return _errors(fitted(alpha, False), ex, np.where(cycles, w, 0.0))[0]

    alpha = _minimise_scalar(loops_error, -reach, min(reach, d_m0))
    if alpha <= -reach * (1.0 - 1e-9) or alpha >= reach * (1.0 - 1e-9):
        warnings.warn(MeanFieldWarning(
            f"the mean field chosen from the cycles, alpha {alpha:.4g} Oe/G, is at the end of "
            f"its range (|alpha| B_tip / H_tip = {MEAN_FIELD_RANGE}): the other branches' table "
            "predicts the cycles no better anywhere inside it; give reversal curves that cover "
            "the fields the cycles run over"), stacklevel=2)
    return fitted(alpha), alpha


def fit_rig_model(name: str, loops, *, weights: Sequence[float] | None = None,
                  steps: int = STEPS, degree: int = 7, ex: Experiments | None = None,
                  start: np.ndarray | None = None, design: everett.Design | None = None
                  ) -> ModelFit:
    """:func:`fit_model` for rig recordings (:class:`fitting.rig.RigLoop`, the rod's steady
    loops in the applied field, Oe and G), each replayed by :func:`rig_experiments`. The GE
    table is :func:`fitting.rig.rig_table`'s (a Preisach model fitted to the loops, and the
    report's pipeline on the curves it generates)."""
    from . import rig

    ex = rig_experiments(loops) if ex is None else ex
    return _fit(name, loops, ex, weights, lambda kept: rig.rig_table(kept, degree=degree)[0],
                steps=steps, start=start, design=design)


#: The last Preisach designs made (:func:`_design`), by their experiments: the folds of a
#: cross-validation search the same mean fields over the same experiments.
_DESIGNS: collections.OrderedDict = collections.OrderedDict()
_DESIGNS_KEPT = 24


def _design(ex: Experiments) -> everett.Design:
    """The Preisach table's linear map for the experiments ``ex`` (kept for reuse)."""
    key = _fingerprint(ex.fields, ex.direction, ex.h_tip, ex.compared,
                       0.0 if ex.centred is None else ex.centred)
    return _cached_program(key, lambda: everett.design(
        traced, ex.fields, ex.direction, ex.h_tip, window=ex.compared, centred=ex.centred),
        store=_DESIGNS, kept=_DESIGNS_KEPT)


def _fit(name, items, ex: Experiments, weights, table, *, steps, start, design,
         field=None) -> ModelFit:
    """Fit ``name`` to the experiments ``ex`` of ``items`` (branches or rig loops), weighted by
    ``weights``; ``table(kept items)`` makes the GE table. ``field``: for a Preisach table of
    measured branches, :func:`_preisach_field` (None: the table is fitted to ``ex`` itself)."""
    if name not in MODEL_NAMES:
        raise workflow.FitInputError(f"unknown model {name!r}: expected one of {', '.join(MODEL_NAMES)}")
    w = np.ones(len(items)) if weights is None else np.asarray(weights, dtype=float)
    theta_end, alpha = None, 0.0
    if name == "ge1964":
        model = table([b for b, wi in zip(items, w, strict=True) if wi > 0])
    elif name == "preisach" and field is not None:
        model, alpha = _preisach(field, ex, w, design)
    elif name == "preisach":
        d = _design(ex) if design is None else design
        model = everett.solve(d, ex.measured, ex.compared * w[:, None], ex.b_tip)
    else:
        make, first = _TRANSFORMS[name]
        data = _FitData(jnp.asarray(ex.fields), jnp.asarray(ex.direction),
                        jnp.asarray(ex.measured), jnp.asarray(ex.compared * w[:, None]),
                        jnp.asarray(ex.b_tip**2 * float(np.sum(ex.compared * w[:, None]))),
                        jnp.asarray(ex.h_tip), jnp.asarray(ex.compared),
                        jnp.asarray(np.zeros(len(ex.names)) if ex.centred is None else ex.centred))
        theta = jnp.asarray(first(ex) if start is None else start)
        if theta.ndim == 2:  # several starts: the one of the lowest objective
            theta = theta[int(np.nanargmin([_value(name, t, data) for t in theta]))]
        init, step = _cached_program(("lbfgs", name, _fingerprint(data)),
                                     lambda: _lbfgs_stepper(name, data, theta.size))
        state = init(theta)
        best = (math.inf, theta)
        for _ in range(int(steps)):
            new, state, value = step(theta, state)
            if not math.isfinite(float(value)):
                break
            if float(value) < best[0]:
                best = (float(value), theta)
            theta = new
        final = _value(name, theta, data)
        if math.isfinite(final) and final < best[0]:
            best = (final, theta)
        model, theta_end = make(best[1], jnp.asarray(ex.h_tip)), np.asarray(best[1])
    rms, mx, per = _errors(model, ex, w)
    return ModelFit(name, model, rms, mx, per, theta_end, alpha)


@dataclasses.dataclass(frozen=True)
class CrossValidation:
    """One model's leave-one-curve-out errors: ``held_out`` (branch name, RMS error / B_tip)
    per fold, and their mean ``score`` (the fraction of B_tip; lower is better)."""

    name: str
    held_out: tuple[tuple[str, float], ...]

    @property
    def score(self) -> float:
        return float(np.mean([e for _, e in self.held_out]))


def cross_validate(name: str, branches: Sequence[readers.Branch], *, d_m: float | None = None,
                   steps: int = FOLD_STEPS, degree: int = 7, fit: ModelFit | None = None
                   ) -> CrossValidation:
    """Leave each branch other than the major ascending one out in turn, fit ``name`` to the
    rest, and trace the one left out (RMS error as a fraction of B_tip). Each fold starts from
    ``fit`` (the model fitted to every branch; made here when not given) and takes ``steps``
    L-BFGS steps; the GE table is refitted by the pipeline."""
    ex = experiments(branches, d_m=d_m)
    design = None
    if name == "preisach":  # the experiments it fits: in the internal field for ring data
        design = _design(experiments(branches) if d_m else ex)
    if fit is None and name not in ("ge1964", "preisach"):
        fit = fit_model(name, branches, d_m=d_m, degree=degree, ex=ex)
    folds = []
    for i, br in enumerate(branches):
        if br.kind == "major-ascending":
            continue
        if name == "ge1964" and br.kind == "ascending" and sum(
                b.kind == "ascending" for b in branches) < 2:
            continue  # the pipeline needs an ascending curve left
        weights = np.ones(len(branches))
        weights[i] = 0.0
        with warnings.catch_warnings():  # a fold's mean field is judged by its held-out error
            warnings.simplefilter("ignore", MeanFieldWarning)
            fold = fit_model(name, branches, d_m=d_m, weights=weights, steps=steps,
                             degree=degree, ex=ex, start=None if fit is None else fit.theta,
                             design=design)
        folds.append((br.name, dict(fold.per_branch)[br.name] / ex.b_tip))
    return CrossValidation(name, tuple(folds))


def compare(branches: Sequence[readers.Branch], *, d_m: float | None = None,
            names: Sequence[str] = MODEL_NAMES, steps: int = STEPS, fold_steps: int = FOLD_STEPS,
            degree: int = 7) -> tuple[list[ModelFit], list[CrossValidation]]:
    """Fit every model in ``names`` to all ``branches`` and cross-validate each; returns the
    fits and the cross-validations, in the order of ``names``."""
    fits = [fit_model(n, branches, d_m=d_m, steps=steps, degree=degree) for n in names]
    cvs = [cross_validate(n, branches, d_m=d_m, steps=fold_steps, degree=degree, fit=f)
           for n, f in zip(names, fits, strict=True)]
    return fits, cvs



def cross_validate_rig(name: str, loops, *, steps: int = FOLD_STEPS, degree: int = 7,
                       fit: ModelFit | None = None) -> CrossValidation:
    """Leave each rig loop out in turn, fit ``name`` to the others (:func:`fit_rig_model`,
    from ``fit``'s parameters), and trace the one left out: with recordings at two amplitudes,
    each fold predicts a loop whose amplitude it may not have seen. Needs two loops or more."""
    if len(loops) < 2:
        raise workflow.FitInputError("leaving a rig loop out needs at least two loops")
    ex = rig_experiments(loops)
    design = _design(ex) if name == "preisach" else None
    if fit is None and name not in ("ge1964", "preisach"):
        fit = fit_rig_model(name, loops, degree=degree, ex=ex)
    folds = []
    for i in range(len(loops)):
        weights = np.ones(len(loops))
        weights[i] = 0.0
        fold = fit_rig_model(name, loops, weights=weights, steps=steps, degree=degree, ex=ex,
                             start=None if fit is None else fit.theta, design=design)
        folds.append((ex.names[i], dict(fold.per_branch)[ex.names[i]] / ex.b_tip))
    return CrossValidation(name, tuple(folds))
