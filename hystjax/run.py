"""Running a simulation for a user: in chunks with a progress bar, finished rows written as they
complete, health checked and raised after the run, outputs (CSV, summary.json, plots) written
atomically."""

from __future__ import annotations

import json
import math
import os
import sys
import warnings
from pathlib import Path

import jax
import numpy as np

from . import simulator
from .simulator import OUTPUT_UNITS, SimConfig, SimParams, SimState
from .textfiles import write_text_atomic

_AXES = ("x", "y", "z")
_QUATERNION = ("s", "x", "y", "z")  # scalar first


_chunk_runner = jax.jit(simulator.simulate, static_argnames=("config", "num_saves"))
_observe = jax.jit(simulator.observe, static_argnums=1)
_initial_state = jax.jit(simulator.initial_state, static_argnums=1)


def _layout(shapes: dict) -> list[tuple[str, str, str, int | None]]:
    """(column name, unit, output name, index or None) of every CSV column, from the outputs'
    shapes (one row: scalars, or (n,) per rod or per axis)."""
    cols = []
    for name, (unit, _) in OUTPUT_UNITS.items():
        shape = tuple(shapes[name])
        if not shape:
            cols.append((name, unit, name, None))
        elif name.startswith("rod_") or name in ("overflow_count", "beyond_tip_count"):
            base = name[4:] if name.startswith("rod_") else name
            cols.extend((f"rod{i + 1}_{base}", unit, name, i) for i in range(shape[0]))
        else:
            labels = _QUATERNION if name == "quaternion" else _AXES
            cols.extend((f"{name}_{labels[i]}", unit, name, i) for i in range(shape[0]))
    return cols


def columns_of(obs: dict) -> list[tuple[str, str, np.ndarray]]:
    """Flatten observations (a leading time axis) into (column name, unit, values) with one
    column per quantity."""
    arrays = {name: np.asarray(obs[name]) for name in OUTPUT_UNITS}
    layout = _layout({name: a.shape[1:] for name, a in arrays.items()})
    return [(col, unit, arrays[name] if i is None else arrays[name][:, i])
            for col, unit, name, i in layout]


def start(params: SimParams, config: SimConfig, **initial) -> SimState:
    """The state at t = 0: :func:`hystjax.simulator.initial_state` (angles in rad, rates in
    rad/s), jitted once for the process, so that :func:`column_count` and this call trace it
    once between them."""
    return _initial_state(params, config, **initial)


def column_count(params: SimParams, config: SimConfig, **initial) -> int:
    """The number of columns of ``trajectory.csv`` for these parameters and initial conditions
    (keyword arguments of :func:`start`); shapes only, nothing is computed. It traces the same
    jitted functions that :func:`start` and :func:`run` call, which then reuse the traces."""
    state = jax.eval_shape(_initial_state, params, config, **initial)
    shapes = jax.eval_shape(_observe, params, config, state)
    return len(_layout({name: shapes[name].shape for name in OUTPUT_UNITS}))


def _format_rows(cols, start, stop) -> str:
    """Rows ``start`` to ``stop`` of the columns as CSV text: integers as integers, everything
    else as the shortest text that reads back as the same float64 (``repr``), NaN as "nan".
    Formatted a column at a time from Python lists, which is several times faster than a
    value at a time from numpy scalars, with the same text."""
    texts = [_fmt_column(np.asarray(c[2])[start:stop]) for c in cols]
    return "".join(",".join(row) + "\n" for row in zip(*texts))


def _fmt_column(values: np.ndarray) -> list[str]:
    if np.issubdtype(values.dtype, np.integer):
        return [str(v) for v in values.tolist()]
    return [repr(float(v)) for v in values.tolist()]  # repr(nan) is "nan"


class RunInterrupted(Exception):
    """A run stopped by SIGINT or SIGTERM between two chunks.

    Attributes:
        steps_done: accepted steps finished (and written, with ``csv_path``).
        rows_written: data rows in the ``.partial`` CSV (the initial state included).
        partial_path: the ``.partial`` CSV holding them, or None without ``csv_path``.
    """

    def __init__(self, steps_done: int, rows_written: int, partial_path: Path | None):
        super().__init__(f"interrupted after {steps_done} steps")
        self.steps_done = steps_done
        self.rows_written = rows_written
        self.partial_path = partial_path


def run(
    params: SimParams,
    config: SimConfig,
    state: SimState,
    num_steps: int,
    *,
    chunk_saves: int | None = None,
    progress: bool = True,
    csv_path: str | os.PathLike | None = None,
    comments: dict | None = None,
):
    """Run exactly ``num_steps`` accepted steps in chunks, saving every ``config.steps_per_save``
    steps and after the last step (a shorter last block when ``steps_per_save`` does not divide
    ``num_steps``).

    With ``csv_path``, each finished chunk's rows are appended to ``csv_path + ".partial"`` as soon
    as the chunk completes, after the ``# key: value`` lines of ``comments``
    (:func:`hystjax.fieldio.comment_lines`) and the header, and the file is renamed to
    ``csv_path`` at the end. A SIGINT (KeyboardInterrupt) between chunks raises
    :class:`RunInterrupted`, and the ``.partial`` file keeps every finished row.

    Returns ``(final_state, observations)`` with numpy arrays (initial state first, so each has
    ``ceil(num_steps / steps_per_save) + 1`` rows).
    """
    from .fieldio import comment_lines

    k = config.steps_per_save
    num_steps = int(num_steps)
    if num_steps < 1:
        raise ValueError(f"num_steps must be at least 1, got {num_steps}")
    num_saves = math.ceil(num_steps / k)
    if chunk_saves is None:
        chunk_saves = max(1, min(num_saves, 200))
    chunk_steps = chunk_saves * k
    chunks = math.ceil(num_steps / chunk_steps)
    first = jax.tree_util.tree_map(lambda x: np.asarray(x)[None], _observe(params, config, state))
    pieces = [first]
    cols_header = columns_of(first)
    partial = None
    rows = 1
    if csv_path is not None:
        partial = Path(str(csv_path) + ".partial")
        header = ",".join(f"{n} [{u}]" for n, u, _ in cols_header)
        partial.write_text(comment_lines(comments or {}) + header + "\n"
                           + _format_rows(cols_header, 0, 1))
    bar = _progress(chunks, progress)

    def launch(state, start):
        n_valid = min(chunk_steps, num_steps - start)
        return n_valid, _chunk_runner(params, config, state, num_saves=chunk_saves,
                                      num_valid=n_valid)

    done = 0
    stop = False
    try:
        pending = launch(state, 0)
        for c in range(chunks):
            n_valid, (next_state, obs) = pending
            if c + 1 < chunks:
                # queue the next chunk first: XLA runs it while this one's rows are copied out
                # and written (JAX dispatches asynchronously)
                try:
                    pending = launch(next_state, done + n_valid)
                except KeyboardInterrupt:
                    stop = True  # write the chunk in hand, then stop
            state = next_state
            n_rows = math.ceil(n_valid / k)
            obs = jax.tree_util.tree_map(lambda x: np.asarray(x)[:n_rows], obs)
            pieces.append(obs)
            done += n_valid
            if partial is not None:
                with partial.open("a") as fh:
                    fh.write(_format_rows(columns_of(obs), 0, n_rows))
                    fh.flush()
                    os.fsync(fh.fileno())
            rows += n_rows
            bar.update(1)
            if stop:
                raise KeyboardInterrupt
            if not np.all(np.isfinite(np.asarray(state.omega))):
                break  # no point in integrating NaNs; the health check reports it
    except KeyboardInterrupt:
        bar.close()
        raise RunInterrupted(done, rows, partial) from None
    bar.close()
    if partial is not None:
        os.replace(partial, csv_path)
    observations = {k: np.concatenate([p[k] for p in pieces]) for k in first}
    return state, observations


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def _progress(total, enabled):
    if not enabled:
        return _NoBar()
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return _NoBar()
    return tqdm(total=total, unit="chunk", desc="simulating", file=sys.stderr, leave=False)


def health(final: SimState) -> dict:
    """Health counters of a finished run: overflow and beyond-tip counts per rod, non-finite."""
    finite = all(bool(np.all(np.isfinite(np.asarray(x)))) for x in
                 (final.q, final.omega, *jax.tree_util.tree_leaves(final.rods)))
    counts = {
        "overflow_count": [int(x) for x in np.asarray(final.rods.overflow_count)],
        "beyond_tip_count": [int(x) for x in np.asarray(final.rods.beyond_tip_count)],
        "nonfinite_state": not finite,
    }
    if hasattr(final.rods, "coarse_step_count"):
        counts["coarse_step_count"] = [int(x) for x in np.asarray(final.rods.coarse_step_count)]
    return counts


def raise_health(h: dict) -> None:
    """Raise ``FloatingPointError`` for a non-finite state; warn for tripped counters."""
    if h["nonfinite_state"]:
        raise FloatingPointError(
            "the simulation state became non-finite (NaN or inf): the step is probably too large "
            "for the body rates; reduce dt")
    if any(h["overflow_count"]):
        warnings.warn(f"rod reversal stacks overflowed {h['overflow_count']} times (per rod); the "
                      "innermost minor loops were forgotten. Raise the capacity to keep them.",
                      RuntimeWarning, stacklevel=2)
    if any(h.get("coarse_step_count", ())):
        warnings.warn(f"the field along the rods moved too far in {h['coarse_step_count']} "
                      "accepted steps (per rod) for the rod model's sub-steps (more than k / 4 "
                      "each); raise the model's substeps setting or shorten dt.",
                      RuntimeWarning, stacklevel=2)
    if any(h["beyond_tip_count"]):
        warnings.warn(f"the field along the rods reached the major-loop tip on {h['beyond_tip_count']} "
                      "accepted steps (per rod); B was held at +/-B_tip there. The reference curves "
                      "do not cover the orbit's field.", RuntimeWarning, stacklevel=2)


def steps_for(orbits: float, period_s: float, dt_s: float) -> int:
    """The number of accepted steps of ``dt_s`` (s) closest to ``orbits`` orbit periods of
    ``period_s`` (s), at least 1: the run ends within half a step of the time asked for."""
    return max(1, int(round(orbits * period_s / dt_s)))


def whole_orbits(orbit_number: np.ndarray, dt_s: float, period_s: float) -> int:
    """The number of whole orbits a run covers: orbit k (the samples with orbit number in
    (k, k+1]) counts when the run reaches k + 1 to within half a step of ``dt_s`` (s) in orbits
    of ``period_s`` (s), the rounding of :func:`steps_for`."""
    last = float(np.asarray(orbit_number)[-1])
    return int(math.floor(last + 0.5 * dt_s / period_s + 1e-9))


def per_orbit_max(orbit_number: np.ndarray, values: np.ndarray, orbits: int | None = None) -> list[float]:
    """The largest value within each orbit k, the samples with orbit number in (k, k+1] (the
    first orbit also takes the initial sample), for k < ``orbits`` (default: every orbit with a
    sample; pass :func:`whole_orbits` so that a partial last orbit, whose maximum is not an
    orbit's maximum, is left out)."""
    k = np.maximum(np.ceil(np.asarray(orbit_number) - 1e-9) - 1, 0).astype(int)
    n = int(k.max()) + 1 if orbits is None else int(orbits)
    values = np.asarray(values)
    return [float(np.nanmax(values[k == i], axis=0)) if values.ndim == 1 else
            np.nanmax(values[k == i], axis=0).tolist() for i in range(n) if np.any(k == i)]


def ram_angle_deg(obs: dict, axis_body, *, earth_rotation: bool = True) -> np.ndarray:
    """The angle (deg, 0 to 180) between the body axis ``axis_body`` (body axes, any length)
    and the satellite's velocity relative to the air, at each sample of ``obs`` (from its
    ``quaternion``, ``position_eci`` in m and ``velocity_eci`` in m/s). The air turns with the
    Earth (:func:`hystjax.aerodynamics.air_relative_velocity`), or stands still in ECI with
    ``earth_rotation`` False, as the simulator's aerodynamic torque has it."""
    from . import aerodynamics, attitude
    from .orbit import EARTH_ROTATION_RATE

    axis = np.asarray(axis_body, np.float64)
    rate = EARTH_ROTATION_RATE if earth_rotation else 0.0
    v_air = np.asarray(aerodynamics.air_relative_velocity(
        np.asarray(obs["position_eci"]), np.asarray(obs["velocity_eci"]), rate))
    c_bi = np.asarray(jax.vmap(attitude.dcm)(np.asarray(obs["quaternion"], np.float64)))
    v_body = np.einsum("nij,nj->ni", c_bi, v_air)
    cos = v_body @ axis / (np.linalg.norm(v_body, axis=1) * np.linalg.norm(axis))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


#: The torque outputs by source, as summary.json names them.
TORQUE_SOURCES = {"gravity_gradient": "torque_gg", "magnetic": "torque_mag",
                  "solar_pressure": "torque_srp", "aerodynamic": "torque_aero"}


def torque_rms(obs: dict) -> dict:
    """The root-mean-square magnitude of each source's torque over the samples of ``obs``, N m
    (:data:`TORQUE_SOURCES`; zero for a source that is switched off)."""
    return {source: float(np.sqrt(np.mean(np.sum(np.asarray(obs[name]) ** 2, axis=-1))))
            for source, name in TORQUE_SOURCES.items()}


def envelopes(obs: dict, metric: str, whole: int, *, ram_axis_body=None,
              earth_rotation: bool = True) -> dict:
    """The per-orbit figures that judge a run, over its ``whole`` orbits (:func:`whole_orbits`):
    for ``metric`` "off_vertical" the largest boom off-vertical angle in each orbit (deg); for
    "rate" the largest |omega| per body axis in each orbit (deg/s) and the mean angle between
    the fixed moment and the field in each orbit (deg); for "ram" the largest angle in each
    orbit between ``ram_axis_body`` and the air-relative velocity (deg, :func:`ram_angle_deg`
    with ``earth_rotation``); each also over the whole run."""
    orbit = np.asarray(obs["orbit"])
    if metric == "off_vertical":
        values = np.asarray(obs["off_vertical"])
        return {"off_vertical_max_deg_per_orbit": per_orbit_max(orbit, values, whole),
                "off_vertical_max_deg_run": float(np.nanmax(values))}
    if metric == "ram":
        if ram_axis_body is None:
            raise ValueError("metric 'ram' needs ram_axis_body, the body axis that faces the air")
        values = ram_angle_deg(obs, ram_axis_body, earth_rotation=earth_rotation)
        return {"ram_axis_body": [float(x) for x in ram_axis_body],
                "ram_angle_max_deg_per_orbit": per_orbit_max(orbit, values, whole),
                "ram_angle_max_deg_run": float(np.nanmax(values))}
    if metric != "rate":
        raise ValueError(f"metric must be 'off_vertical', 'rate' or 'ram', got {metric!r}")
    rates = np.abs(np.asarray(obs["omega"]))
    angle = np.asarray(obs["magnet_field_angle"])
    k = np.maximum(np.ceil(orbit - 1e-9) - 1, 0).astype(int)
    return {"body_rate_max_deg_s_per_orbit": per_orbit_max(orbit, rates, whole),
            "magnet_field_angle_mean_deg_per_orbit": [float(np.nanmean(angle[k == i]))
                                                      for i in range(whole) if np.any(k == i)],
            "body_rate_max_deg_s_run": np.nanmax(rates, axis=0).tolist(),
            "magnet_field_angle_mean_deg_run": float(np.nanmean(angle))}


def headline(obs: dict, metric: str, judged: dict) -> str:
    """One line that says how the run went (from :func:`envelopes`): first and last whole orbit."""
    span = f"{float(np.asarray(obs['orbit'])[-1]):.2f} orbits"
    if metric == "ram":
        env = judged["ram_angle_max_deg_per_orbit"]
        axis = axis_name(judged["ram_axis_body"])
        if not env:
            return (f"the run ({span}) is shorter than one orbit; max angle between {axis} and "
                    f"the air-relative velocity over it {judged['ram_angle_max_deg_run']:.1f} deg")
        return (f"max angle between {axis} and the air-relative velocity per whole orbit: first "
                f"{env[0]:.1f} deg, last {env[-1]:.1f} deg (orbit {len(env)})")
    if metric == "off_vertical":
        env = judged["off_vertical_max_deg_per_orbit"]
        if not env:
            return (f"the run ({span}) is shorter than one orbit; max off-vertical angle over it "
                    f"{judged['off_vertical_max_deg_run']:.1f} deg")
        return (f"max off-vertical angle per whole orbit: first {env[0]:.1f} deg, last "
                f"{env[-1]:.1f} deg (orbit {len(env)})")
    env = judged["body_rate_max_deg_s_per_orbit"]
    fmt = lambda v: ", ".join(f"{x:.2f}" for x in v)  # noqa: E731
    if not env:
        return (f"the run ({span}) is shorter than one orbit; max body rate over it (x, y, z) "
                f"{fmt(judged['body_rate_max_deg_s_run'])} deg/s; magnet-field angle, mean over "
                f"it: {judged['magnet_field_angle_mean_deg_run']:.1f} deg")
    angle = judged["magnet_field_angle_mean_deg_per_orbit"]
    return (f"max body rate per whole orbit (x, y, z): first {fmt(env[0])} deg/s, last "
            f"{fmt(env[-1])} deg/s (orbit {len(env)}); magnet-field angle, mean over the last "
            f"orbit: {angle[-1]:.1f} deg")


def axis_name(axis) -> str:
    """"+Z" for (0, 0, 1) and the like; the components otherwise."""
    v = [float(x) for x in axis]
    for i, name in enumerate("XYZ"):
        if all(v[j] == 0 for j in range(3) if j != i) and v[i] != 0:
            return ("+" if v[i] > 0 else "-") + name
    return "the body axis (" + ", ".join(f"{x:.3g}" for x in v) + ")"


def write_summary(path, summary: dict) -> None:
    """summary.json, atomically."""
    write_text_atomic(path, json.dumps(summary, indent=1, default=_json_default) + "\n")


def _json_default(x):
    if isinstance(x, (np.ndarray, jax.Array)):
        return np.asarray(x).tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(type(x))
