"""The fit: :func:`calibrate` and what it returns (:class:`CalibrationResult`, saved as JSON).

The objective is ``0.5 mean(r^2)`` with ``r = (predicted - observed) / sigma`` over the
observed entries (sigma from the file, else 1 in the observation's unit). It is minimised with
optax: Adam, then L-BFGS (``optax.lbfgs`` with its zoom line search) from Adam's best point;
optionally from the best of a scan of starting points in the free coordinates.

Derivatives (``derivative=``):

* ``"forward"``: residuals and their Jacobian in one forward-mode pass (``jax.jacfwd``, one
  tangent per parameter); no memory beyond a forward run. ``"auto"`` picks it: it also gives
  the Jacobian that the uncertainty needs, and on a 2-core machine it was faster than reverse
  mode at every parameter count measured, 1 to 12 (an Adam step of the nwl problem of
  ``benchmarks/bench_calibration_derivatives.py``: 140 against 378 ms with 8 parameters, 284
  against 471 ms with 12; docs/calibration.md).
* ``"reverse"``: ``jax.value_and_grad`` through the two-level checkpointed run (memory ~ sqrt
  of the steps), for parameter counts beyond those; the uncertainty still takes one
  forward-mode Jacobian at the end.
* ``"secant"``: central differences with a finite step ``secant_step`` in the free
  coordinates, the 2n + 1 runs vmapped in one call. For **tumbling** spacecraft over long
  horizons: the exact derivative of one trajectory then measures how the phase of the tumble
  moves (it grows like t^2 and changes sign from one interval to the next), not how the decay
  trend moves; a finite step measures the trend. The AD derivatives remain exact derivatives
  of the simulated envelope; they are the right tool for librating (gravity-gradient) and
  short runs.

Uncertainty (Gauss-Newton at the optimum): J = d predicted / d value (physical units), W =
diag(1 / sigma^2), covariance = (J^T W J)^-1 chi^2 / (m - n) (the residual variance scales it, as
``scipy.optimize.curve_fit`` does by default), 1-sigma = sqrt of its diagonal; correlations
from it. A near-singular J^T W J (parameters that the observable cannot tell apart) is reported
as infinite sigma with a note. ``rod_moment_scale`` and ``flux_stretch`` change the simulation
identically; fitting both is refused.

The envelope is a piecewise-smooth function of the parameters: it has a kink wherever an event
(a rod's field turning, an interval's largest sample moving to the next one) moves from one
step to another, and a least-squares optimum is drawn to kinks (the steep side holds it). There
the exact derivative is one side's, and so would be the uncertainty. With AD derivatives the
Jacobian at the optimum is therefore checked against central differences with a step of
:data:`CENTRAL_STEP` in the free coordinates: 2n more calls of the residual-and-Jacobian program
the fit compiled already (its Jacobians there go unused; a residual-only program would be one
more compile, which costs more than those calls for the few parameters a calibration has);
where they differ by more than :data:`KINK_TOLERANCE` (relative to the largest entry), the
uncertainty uses the central differences, the mean slope across the kink, and a note gives the
one-sided figure too. Measured on nwl (tests/test_calibrate.py): the README's example ends 1e-12 from a kink
(one-sided and central entries differ by up to 11 %), the two-parameter recovery test 5e-8 from
one (slopes 1.03 and 10.2 deg on either side in one interval).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
import types
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

from hystjax import longrun
from hystjax.simulator import SimConfig, SimParams
from hystjax.textfiles import read_text_file, write_text_atomic

from .._optim import HostObjective, lbfgs_stepper
from .._programs import _cached_program, _fingerprint
from .model import make_setup, predict
from .observations import Observations
from .parameters import PARAMETERS, Parameter

#: Step of the central differences that check the AD Jacobian at the optimum, free coordinates
#: (for a scale, a relative change of 1e-6).
CENTRAL_STEP = 1e-6
#: Largest difference between the AD Jacobian and the central differences, relative to the
#: largest entry, taken as agreement. Smooth problems agree to about 1e-7 at that step (measured
#: on nwl); the kink of the README's calibrate example differs by 11 %.
KINK_TOLERANCE = 1e-3


@dataclasses.dataclass(frozen=True)
class CalibrationResult:
    """What :func:`calibrate` found.

    Attributes:
        names: the fitted parameters, in order.
        values: fitted values (physical units, :data:`PARAMETERS`).
        sigma: 1-sigma Gauss-Newton uncertainties (inf where not identifiable).
        correlation: (n, n) correlation matrix (NaN where not identifiable).
        initial: starting values.
        cost: (evaluations,) objective 0.5 mean(r^2) at every optimiser step.
        stages: what ran, e.g. ("adam", "lbfgs"), or ("scan", "adam", "lbfgs").
        predicted, observed, sigma_obs: (M, q) at the optimum, in the observation's unit.
        jacobian: (m, n) d predicted / d value over the observed entries.
        rms: RMS of predicted - observed over the observed entries (observation's unit).
        dof: observed entries minus parameters.
        derivative: how the derivatives were computed.
        seconds: wall time including compilation.
        notes: warnings (not identifiable, stopped early).
        quantity, unit: the observable.
        scan: ((values, cost), ...) of the scanned starting points (empty without ``scan``); the
            optimisers started from the lowest.
    """

    names: tuple
    values: dict
    sigma: dict
    correlation: np.ndarray
    initial: dict
    cost: np.ndarray
    stages: tuple
    predicted: np.ndarray
    observed: np.ndarray
    sigma_obs: np.ndarray
    jacobian: np.ndarray
    rms: float
    dof: int
    derivative: str
    seconds: float
    notes: tuple
    quantity: str
    unit: str
    scan: tuple = ()

    def report(self) -> str:
        """A plain-text table of the fitted values with their 1-sigma uncertainty."""
        lines = [(f"calibration of the {self.quantity} envelope ({self.unit}): "
                  f"{len(self.cost)} steps ({' + '.join(self.stages) or 'none'}), derivatives "
                  f"{self.derivative}, {self.seconds:.1f} s"),
                 f"{'parameter':22s} {'unit':7s} {'initial':>12s} {'fitted':>12s} {'1-sigma':>11s}"]
        for n in self.names:
            s = self.sigma[n]
            lines.append(f"{n:22s} {PARAMETERS[n][0]:7s} {self.initial[n]:12.6g} {self.values[n]:12.6g} "
                         f"{s:11.3g}")
        lines.append(f"residual RMS {self.rms:.4g} {self.unit} over {self.dof + len(self.names)} "
                     f"observed values ({self.dof} degrees of freedom); cost "
                     f"{self.cost[0]:.4g} -> {self.cost.min():.4g}")
        if len(self.names) > 1:
            lines.append("correlations: " + ", ".join(
                f"{self.names[i]}/{self.names[j]} {self.correlation[i, j]:+.2f}"
                for i in range(len(self.names)) for j in range(i + 1, len(self.names))))
        if self.scan:
            best = min(self.scan, key=lambda vc: vc[1])
            lines.append(f"scan of {len(self.scan)} starting points: costs {min(c for _, c in self.scan):.4g} "
                         f"... {max(c for _, c in self.scan):.4g}, lowest at "
                         + ", ".join(f"{k} {v:.6g}" for k, v in best[0].items()))
        lines.extend(f"note: {n}" for n in self.notes)
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        f = lambda a: np.where(np.isfinite(a), a, None).tolist()
        return {
            "quantity": self.quantity, "unit": self.unit, "names": list(self.names),
            "values": self.values, "sigma": {k: (v if math.isfinite(v) else None) for k, v in self.sigma.items()},
            "correlation": f(self.correlation), "initial": self.initial, "cost": self.cost.tolist(),
            "stages": list(self.stages), "predicted": f(self.predicted), "observed": f(self.observed),
            "sigma_obs": f(self.sigma_obs), "jacobian": f(self.jacobian),
            "rms": self.rms, "dof": self.dof, "derivative": self.derivative, "seconds": self.seconds,
            "notes": list(self.notes),
            "scan": [{"values": v, "cost": c if math.isfinite(c) else None} for v, c in self.scan],
        }

    @classmethod
    def from_dict(cls, d: Mapping) -> CalibrationResult:
        """The result that :meth:`to_dict` wrote (e.g. read back from its JSON file), so that a
        finished calibration is reused instead of run again. ``None`` reads back as NaN in the
        arrays and as inf in ``sigma`` (not identifiable)."""
        a = lambda v: np.array(v if v is not None else [], dtype=np.float64)  # None -> nan
        try:
            names = tuple(d["names"])
            return cls(
                names=names, values={k: float(v) for k, v in d["values"].items()},
                sigma={k: (math.inf if v is None else float(v)) for k, v in d["sigma"].items()},
                correlation=a(d["correlation"]).reshape(len(names), len(names)),
                initial={k: float(v) for k, v in d["initial"].items()}, cost=a(d["cost"]),
                stages=tuple(d["stages"]), predicted=a(d["predicted"]), observed=a(d["observed"]),
                sigma_obs=a(d["sigma_obs"]), jacobian=a(d["jacobian"]).reshape(-1, len(names)),
                rms=float(d["rms"]), dof=int(d["dof"]), derivative=str(d["derivative"]),
                seconds=float(d["seconds"]), notes=tuple(d["notes"]), quantity=str(d["quantity"]),
                unit=str(d["unit"]),
                scan=tuple((dict(s["values"]), math.inf if s["cost"] is None else float(s["cost"]))
                           for s in d["scan"]))
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"not a calibration result written by CalibrationResult.to_dict: {e!r}") from None


def save_result(path: str | os.PathLike, result: CalibrationResult, inputs: Mapping | None = None) -> None:
    """Write ``result`` as JSON to ``path`` (atomically: a reader never sees half a file), with
    ``inputs``, a JSON-ready description of what the fit was computed from, for
    :func:`load_result` to compare."""
    text = json.dumps({"inputs": _json_normal(inputs), "result": result.to_dict()}, indent=1)
    write_text_atomic(path, text + "\n")


def load_result(path: str | os.PathLike, inputs: Mapping | None = None) -> CalibrationResult | None:
    """The result :func:`save_result` wrote to ``path`` if it was computed from the same
    ``inputs`` (compared as JSON), else ``None`` (no file, or other inputs: fit again).

    Raises:
        ValueError: the file exists but is not such a result (the message names it).
    """
    path = Path(path)
    if not path.exists():
        return None
    try:
        saved = json.loads(read_text_file(path, ValueError))
        if not (isinstance(saved, dict) and "result" in saved):
            raise ValueError("not a calibration result written by save_result (no 'result' entry)")
        if saved.get("inputs") != _json_normal(inputs):
            return None
        return CalibrationResult.from_dict(saved["result"])
    except ValueError as e:
        raise ValueError(f"{path}: {e}; delete it to fit again") from None


def _json_normal(tree):
    """``tree`` as JSON reads it back (tuples as lists, numpy arrays as lists of numbers)."""
    return json.loads(json.dumps(tree, default=lambda o: o.tolist() if hasattr(o, "tolist") else float(o)))


def _gauss_newton(jac, res, wv, names):
    """1-sigma (dict), correlation (n, n) and a note ("" or why the uncertainty is infinite) of
    the weighted least-squares fit with Jacobian ``jac`` (m, n) in physical units, residuals
    ``res`` (m,) and weights ``wv`` = 1 / sigma_obs (m,): covariance (J^T W J)^-1 chi^2 / (m - n)."""
    n, m = len(names), len(res)
    sigma = {nm: math.inf for nm in names}
    corr = np.full((n, n), np.nan)
    if m <= n:
        return sigma, corr, ""
    jw = jac * wv[:, None]
    info = jw.T @ jw
    evals = np.linalg.eigvalsh(info) if n else np.zeros(0)
    if not (evals.size and evals[0] > 1e-12 * max(evals[-1], 1e-300)):
        return sigma, corr, ("J^T J is singular at the optimum: the observations cannot tell "
                             "these parameters apart (uncertainty infinite)")
    cov = np.linalg.inv(info) * float(np.sum((res * wv) ** 2)) / (m - n)
    sd = np.sqrt(np.diag(cov))
    return {nm: float(sd[i]) for i, nm in enumerate(names)}, cov / np.outer(sd, sd), ""


def _central_differences(residuals, u, step: float) -> np.ndarray:
    """(m, n) central differences of ``residuals`` (free coordinates u (n,) -> (m,)) at ``u``."""
    columns = []
    for i in range(len(u)):
        e = np.zeros(len(u))
        e[i] = step
        columns.append((np.asarray(residuals(u + e)) - np.asarray(residuals(u - e))) / (2 * step))
    return np.stack(columns, axis=1)


def _halton(count: int, dims: int) -> np.ndarray:
    """The first ``count`` points (from index 1) of the Halton sequence in [0, 1)^dims."""
    primes = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61, 67, 71]
    if dims > len(primes):
        raise ValueError(f"a scan handles at most {len(primes)} parameters, got {dims}")
    out = np.zeros((count, dims))
    for d in range(dims):
        base = primes[d]
        for i in range(count):
            f, r, k = 1.0, 0.0, i + 1
            while k > 0:
                f /= base
                r += f * (k % base)
                k //= base
            out[i, d] = r
    return out


def _scan_offsets(count: int, dims: int) -> np.ndarray:
    """(count, dims) offsets in [-1, 1]^dims: evenly spaced for one dimension, else the
    origin and count - 1 Halton points."""
    if dims == 1:
        return np.linspace(-1.0, 1.0, count)[:, None] if count > 1 else np.zeros((1, 1))
    return np.concatenate([np.zeros((1, dims)), 2.0 * _halton(count - 1, dims) - 1.0])


def _check_parameters(parameters: Sequence[Parameter]) -> tuple[Parameter, ...]:
    parameters = tuple(parameters)
    if not parameters:
        raise ValueError("calibrate needs at least one parameter to fit")
    names = [p.name for p in parameters]
    for n in names:
        if names.count(n) > 1:
            raise ValueError(f"parameter {n} given twice")
    if "rod_moment_scale" in names and "flux_stretch" in names:
        raise ValueError("rod_moment_scale and flux_stretch cannot be fitted together: the rod moment "
                         "is their product (the simulation depends on it alone)")
    return parameters


def _calibration_programs(parameters, setup, derivative, secant_step, base, initial, segments, obs_j,
                          w_j, m):
    """The jitted functions of one calibration, of the free coordinates u: weighted residuals
    (m_all,) with d r / d u (m_all, n) (secant or forward mode), the cost 0.5 sum(r^2) / m, and
    the cost with its reverse-mode gradient."""
    n = len(parameters)
    if derivative == "secant":  # the 2n + 1 runs are vmapped: one rod path for all (SimConfig)
        setup = dataclasses.replace(setup, config=dataclasses.replace(setup.config,
                                                                      rod_branching=False))

    def values_of(u):
        return {p.name: p.to_value(u[i]) for i, p in enumerate(parameters)}

    def weighted_residuals(u):
        pred = predict(values_of(u), base, initial, setup, segments)
        return ((pred - obs_j) * w_j).ravel()

    def cost_of(r):
        return 0.5 * jnp.sum(r**2) / m

    def residuals_and_jacobian(u):
        if derivative == "secant":
            pts = jnp.concatenate([u[None], u + jnp.eye(n) * secant_step, u - jnp.eye(n) * secant_step])
            r = jax.vmap(weighted_residuals)(pts)
            return r[0], (r[1:n + 1] - r[n + 1:]).T / (2 * secant_step)
        return longrun.value_and_jacfwd(weighted_residuals, u)

    return types.SimpleNamespace(
        residuals_and_jacobian=jax.jit(residuals_and_jacobian),
        cost=jax.jit(lambda u: cost_of(weighted_residuals(u))),
        value_and_grad=jax.jit(jax.value_and_grad(lambda u: cost_of(weighted_residuals(u)))),
    )


def calibrate(
    base: SimParams,
    config: SimConfig,
    initial: Mapping,
    observations: Observations,
    parameters: Sequence[Parameter],
    *,
    adam_steps: int = 30,
    learning_rate: float = 0.05,
    lbfgs_steps: int = 20,
    derivative: str = "auto",
    secant_step: float = 0.05,
    sample_s: float = 5.0,
    tol: float = 1e-9,
    log_path: str | os.PathLike | None = None,
    progress: Callable | None = None,
    scan: int = 0,
    scan_span: float = 1.0,
    scan_starts: int = 1,
) -> CalibrationResult:
    """Fit ``parameters`` so that the simulated envelope matches ``observations``.

    Args:
        base: the simulation parameters the fitted values are applied to.
        config: simulator settings (``dt`` in s; ``steps_per_save`` is replaced, see
            :func:`make_setup`).
        initial: keyword arguments of :func:`hystjax.simulator.initial_state` (rad, rad/s).
        observations: the observed envelope (:class:`Observations`).
        parameters: :class:`Parameter` specs (see :func:`parameter` for the defaults).
        adam_steps, learning_rate: the Adam stage (learning rate in free coordinates, which
            are O(1): log of a scale, logit of a bounded value).
        lbfgs_steps: iterations of optax.lbfgs after Adam (0: none); stops early when the
            cost changes by less than ``tol`` (relative).
        derivative: ``"auto"``, ``"forward"``, ``"reverse"`` or ``"secant"`` (module docstring).
        secant_step: finite step in the free coordinates for ``"secant"``.
        sample_s: sampling interval of the envelope, s.
        log_path: if given, a JSON file rewritten atomically after every step with the history
            so far (an interrupted long calibration keeps its progress).
        progress: optional ``progress(stage, step, cost, values)`` callback.
        scan: if > 0, first evaluate the cost at this many starting points and start the
            optimisers from the best (a guard against local minima: an envelope misfit is not
            convex in the parameters). The points lie in the box ``initial +- scan_span`` in the
            free coordinates (log of a scale: ``scan_span`` 1 is a factor e = 2.7 either way;
            logit of a bounded value): for one parameter evenly spaced (the initial value
            included when ``scan`` is odd), for more a Halton sequence plus the initial value.
            Each point costs one simulation; the costs are in ``CalibrationResult.scan``.
        scan_span: half-width of the scanned box in the free coordinates (> 0).
        scan_starts: run the optimisers from this many of the best scanned points and keep the
            lowest end (the envelope misfit can have local minima closer together than the
            scan's spacing; measured on nwl: minima at rod_moment_scale 0.70, 0.82, 0.86, 1.24 and 1.28).

    Returns:
        :class:`CalibrationResult`.
    """
    t_start = time.perf_counter()
    parameters = _check_parameters(parameters)
    if derivative not in ("auto", "forward", "reverse", "secant"):
        raise ValueError(f"derivative must be auto, forward, reverse or secant, got {derivative!r}")
    if derivative == "auto":
        derivative = "forward"
    if not (secant_step > 0):
        raise ValueError(f"secant_step must be positive, got {secant_step!r}")
    if not (isinstance(scan_starts, int) and scan_starts >= 1):
        raise ValueError(f"scan_starts must be a positive integer, got {scan_starts!r}")
    if not (isinstance(scan_span, (int, float)) and math.isfinite(scan_span) and scan_span > 0):
        raise ValueError(f"scan_span must be a positive number, got {scan_span!r}")
    for name, v in (("adam_steps", adam_steps), ("lbfgs_steps", lbfgs_steps), ("scan", scan),
                    ("scan_starts", scan_starts)):
        if not (isinstance(v, int) and v >= 0):
            raise ValueError(f"{name} must be a non-negative integer, got {v!r}")
    setup = make_setup(config, observations, sample_s=sample_s)
    names = tuple(p.name for p in parameters)
    n = len(names)
    observed = observations.values
    mask = np.isfinite(observed)
    sig = observations.sigma if observations.sigma is not None else np.ones_like(observed)
    m = int(mask.sum())
    obs_j = jnp.asarray(np.where(mask, observed, 0.0))
    w_j = jnp.asarray(np.where(mask, 1.0 / np.where(mask, sig, 1.0), 0.0))
    segments = observations.segment
    initial = dict(initial)

    key = ("calibrate", parameters, setup, derivative, float(secant_step), m,
           _fingerprint(base, initial, segments, obs_j, w_j))
    programs = _cached_program(key, lambda: _calibration_programs(
        parameters, setup, derivative, float(secant_step), base, initial, segments, obs_j, w_j, m))
    rj_memo: dict = {}

    def rj(u):
        key = np.asarray(u, np.float64).tobytes()
        if key not in rj_memo:
            rj_memo.clear()  # keep the last one: the optimum is usually the last evaluated
            rj_memo[key] = tuple(np.asarray(a)
                                 for a in programs.residuals_and_jacobian(jnp.asarray(u)))
        return rj_memo[key]
    if derivative == "reverse":
        def vg(u):
            v, g = programs.value_and_grad(jnp.asarray(u))
            return float(v), np.asarray(g)
    else:
        def vg(u):
            r, jac = rj(u)
            return float(0.5 * np.sum(r**2) / m), jac.T @ r / m

    history: list[dict] = []
    u0 = np.array([p.to_free(p.initial) for p in parameters])

    def phys(u):
        return {p.name: float(p.to_value(float(u[i]))) for i, p in enumerate(parameters)}

    def log(stage, step, u, cost):
        history.append({"stage": stage, "step": step, "cost": cost, "values": phys(u)})
        if progress is not None:
            progress(stage, step, cost, history[-1]["values"])
        if log_path is not None:
            write_text_atomic(log_path, json.dumps({"names": names, "derivative": derivative,
                                                    "history": history}, indent=1) + "\n")

    notes = []
    scanned = []
    if scan:
        points = u0[None, :] + scan_span * _scan_offsets(scan, n)
        for i, point in enumerate(points):
            c = float(programs.cost(jnp.asarray(point)))
            scanned.append((phys(point), c))
            log("scan", i, point, c)
        finite = [i for i, (_, c) in enumerate(scanned) if math.isfinite(c)]
        if not finite:
            raise ValueError("every scanned starting point gave a non-finite cost: narrow scan_span "
                             "or change the initial values")
        order = sorted(finite, key=lambda i: scanned[i][1])
        starts = [points[i].copy() for i in order[:scan_starts]]
    else:
        starts = [u0]

    objective = HostObjective(vg, n)

    def optimise(u0):
        """Adam, then L-BFGS, from u0: (best cost, best u), the costs, the stages."""
        best = (math.inf, u0)
        costs = []
        u = u0.copy()
        adam = optax.adam(learning_rate)
        state = adam.init(jnp.asarray(u))
        for i in range(adam_steps):
            v, g = objective.host(u)
            if not (math.isfinite(v) and np.all(np.isfinite(g))):
                notes.append(f"Adam stopped at step {i}: non-finite cost or gradient")
                break
            costs.append(float(v))
            if v < best[0]:
                best = (float(v), u.copy())
            log("adam", i, u, float(v))
            updates, state = adam.update(jnp.asarray(g), state, jnp.asarray(u))
            u = np.asarray(optax.apply_updates(jnp.asarray(u), updates))
        stages = ("adam",) if adam_steps else ()
        if lbfgs_steps:
            v, _ = objective.host(u)
            if math.isfinite(v) and v < best[0]:
                best = (float(v), u.copy())
            u = best[1].copy()
            lbfgs_init, lbfgs_step = lbfgs_stepper(objective)
            st = lbfgs_init(jnp.asarray(u))
            x = jnp.asarray(u)
            previous = math.inf
            for i in range(lbfgs_steps):
                new, st, value = lbfgs_step(x, st)
                value = float(value)
                if not math.isfinite(value):
                    notes.append(f"L-BFGS stopped at step {i}: non-finite cost")
                    break
                costs.append(value)
                if value < best[0]:
                    best = (value, np.asarray(x).copy())
                log("lbfgs", i, np.asarray(x), value)
                if abs(previous - value) <= tol * max(abs(value), 1e-300):
                    break
                previous = value
                x = new
            vx, _ = objective.host(np.asarray(x))
            if math.isfinite(vx) and vx < best[0]:
                best = (float(vx), np.asarray(x).copy())
            stages = stages + ("lbfgs",)
        if not costs:
            costs.append(float(objective.host(best[1])[0]))
        return best, costs, stages

    runs = [optimise(u) for u in starts]
    chosen = min(range(len(runs)), key=lambda i: runs[i][0][0])
    best, costs, stages = runs[chosen]
    if len(runs) > 1:
        notes.append(f"{len(runs)} local fits from the best scanned points ended at costs "
                     + ", ".join(f"{r[0][0]:.4g}" for r in runs) + f"; kept fit {chosen + 1}")
    u_best = best[1]

    # Gauss-Newton at the optimum, in physical units: J_x = J_u / (d value / d u)
    x_best = np.array([float(p.to_value(float(u_best[i]))) for i, p in enumerate(parameters)])
    du = np.array([float(jax.grad(p.to_value)(float(u_best[i]))) for i, p in enumerate(parameters)])
    r_w, jac_u = rj(u_best)
    w_flat = np.asarray(w_j).ravel()
    pred = np.where(mask.ravel(), r_w / np.where(w_flat > 0, w_flat, 1.0) + np.asarray(obs_j).ravel(), np.nan)
    pred = pred.reshape(observed.shape)
    flat_mask = mask.ravel()
    res = (pred - np.where(mask, observed, 0.0)).ravel()[flat_mask]
    wv = (1.0 / np.where(mask, sig, 1.0)).ravel()[flat_mask]
    dof = m - n

    def physical(jac_free):  # d predicted / d value over the observed entries
        return (jac_free / np.where(w_flat > 0, w_flat, 1.0)[:, None] / du[None, :])[flat_mask]

    jac = physical(jac_u)
    sigma, corr, why = _gauss_newton(jac, res, wv, names)
    if derivative in ("forward", "reverse") and n and dof > 0:
        jac_c = _central_differences(lambda u: rj(u)[0], u_best, CENTRAL_STEP)
        gap = float(np.max(np.abs(jac_c - jac_u)) / max(float(np.max(np.abs(jac_c))), 1e-300))
        if gap > KINK_TOLERANCE:
            ad_sigma = sigma
            jac = physical(jac_c)
            sigma, corr, why = _gauss_newton(jac, res, wv, names)
            notes.append(
                f"the envelope has a kink at the optimum (within {CENTRAL_STEP:g} of it in the "
                "free coordinates an event, such as a rod's field turning, moves to another "
                f"step): its {derivative}-mode Jacobian and central differences differ by up to "
                f"{100 * gap:.2g} % of the largest entry; the uncertainty uses the central "
                "differences (with the one-sided Jacobian: "
                + ", ".join(f"{nm} {ad_sigma[nm]:.4g}" for nm in names) + ")")
    if dof <= 0:
        notes.append(f"{m} observed values for {n} parameters: no degrees of freedom left for an uncertainty")
    elif why:
        notes.append(why)
    return CalibrationResult(
        names=names,
        values={nm: float(x_best[i]) for i, nm in enumerate(names)},
        sigma=sigma,
        correlation=corr,
        initial={p.name: float(p.initial) for p in parameters},
        cost=np.asarray(costs),
        stages=(("scan",) if scanned else ()) + stages,
        predicted=pred,
        observed=observed,
        sigma_obs=sig,
        jacobian=jac,
        rms=float(np.sqrt(np.mean(res**2))),
        dof=dof,
        derivative=derivative,
        seconds=time.perf_counter() - t_start,
        notes=tuple(notes),
        quantity=observations.quantity,
        unit=observations.unit,
        scan=tuple(scanned),
    )
