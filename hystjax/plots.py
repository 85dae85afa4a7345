"""Plots of a simulation a user wants to look at. Each function returns a matplotlib Figure (a
notebook shows it) and, given a path, also writes it atomically as an image."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np


def _figure_class():
    from matplotlib.figure import Figure

    class NotebookFigure(Figure):
        """A matplotlib Figure that shows itself in Jupyter as a PNG (``_repr_png_``) whether or
        not pyplot's inline backend is active."""

        def _repr_png_(self):
            import io

            buf = io.BytesIO()
            self.savefig(buf, format="png", dpi=FIGURE_DPI)
            return buf.getvalue()

    return NotebookFigure


#: Resolution of saved and displayed figures, dots per inch.
FIGURE_DPI = 110


def new_figure(rows: int = 1, cols: int = 1, *, figsize=(8.0, 4.5), **subplot_kw):
    """A figure on its own Agg canvas and its axes (``squeeze``d like ``plt.subplots``), without
    touching pyplot, so that library plots never change a notebook's backend. The figure shows
    inline in Jupyter as the value of a cell or through ``display(fig)``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    global _NOTEBOOK_FIGURE
    if _NOTEBOOK_FIGURE is None:
        _NOTEBOOK_FIGURE = _figure_class()
    fig = _NOTEBOOK_FIGURE(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(rows, cols, **subplot_kw)


_NOTEBOOK_FIGURE = None


def save_figure(fig, path) -> Path:
    """Save a figure as an image (format from the suffix) through a temporary file in the same
    folder and an atomic rename; returns the path."""
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix or ".png",
                               dir=target.resolve().parent)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=FIGURE_DPI)
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


#: Above this many samples a time series is drawn as its min-max band over :data:`BAND_BINS`
#: equal time bins (a line of thousands of oscillations is a solid block).
BAND_SAMPLES = 1500
BAND_BINS = 400


def unwrap_deg(values) -> np.ndarray:
    """An angle series (deg) without its +-180 deg jumps: each step is taken the short way round,
    so a yaw that keeps turning grows past 180 deg. NaN samples (the singular case of the
    classical Euler angles) stay NaN and the series continues across them."""
    y = np.array(values, dtype=np.float64)
    ok = np.isfinite(y)
    if np.count_nonzero(ok) > 1:
        y[ok] = np.unwrap(y[ok], period=360.0)
    return y


def draw_series(ax, x, y, *, color, label=None, lw=0.8):
    """A line, or for more than :data:`BAND_SAMPLES` samples the min-max band of ``y`` over
    :data:`BAND_BINS` equal bins of ``x`` (NaNs ignored), in ``color``; returns the artist for a
    legend."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if x.size <= BAND_SAMPLES:
        return ax.plot(x, y, lw=lw, label=label, color=color)[0]
    edges = np.linspace(x[0], x[-1], BAND_BINS + 1)
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, BAND_BINS - 1)
    lo = np.full(BAND_BINS, np.nan)
    hi = np.full(BAND_BINS, np.nan)
    ok = np.isfinite(y)
    np.fmin.at(lo, idx[ok], y[ok])
    np.fmax.at(hi, idx[ok], y[ok])
    mid = 0.5 * (edges[:-1] + edges[1:])
    band = ax.fill_between(mid, lo, hi, color=color, alpha=0.4, lw=0,
                           label=None if label is None else f"{label} (range)")
    ax.plot(mid, hi, lw=0.5, color=color)
    ax.plot(mid, lo, lw=0.5, color=color)
    return band


def _orbit_label(period_s) -> str:
    return f"orbits since release (time / Keplerian period of {period_s:.0f} s)"


def _envelope_x(envelope) -> np.ndarray:
    """Orbit k's maximum plotted at the orbit's end, k + 1."""
    return np.arange(1, len(envelope) + 1)


def plot_attitude(obs: dict, path=None, *, title: str = "", period_s: float, envelope=None):
    """A gravity-gradient (boom) satellite's attitude against orbits: the boom's angle from the
    local vertical with its per-orbit maximum (``envelope``, whole orbits), roll and pitch, yaw
    (unwrapped), and the report's classical Euler angles (section 4.1.14: the 1-2-1 sequence,
    theta1 about the local vertical R, then theta2 about the displaced P axis, the boom's angle
    from the vertical, then theta3 about the boom X), theta1 and theta3 unwrapped. Long runs are
    drawn as min-max bands (:func:`draw_series`). Writes ``path`` if given; returns the Figure."""
    orbit = obs["orbit"]
    fig, axes = new_figure(4, 1, figsize=(10, 10.5), sharex=True)
    draw_series(axes[0], orbit, obs["off_vertical"], color="0.25", label="boom (+X) off vertical")
    if envelope is not None and len(envelope):
        axes[0].plot(_envelope_x(envelope), envelope, "o-", ms=2.5, lw=0.9, color="tab:red",
                     label="max in each whole orbit")
    axes[0].set_ylabel("boom off vertical [deg]")
    axes[0].set_ylim(bottom=0)
    for name, color in (("roll", "tab:blue"), ("pitch", "tab:orange")):
        draw_series(axes[1], orbit, obs[name], label=name, color=color)
    axes[1].set_ylabel("roll, pitch [deg]\n(orbital frame)")
    draw_series(axes[2], orbit, unwrap_deg(obs["yaw"]), label="yaw", color="tab:green")
    axes[2].set_ylabel("yaw about the vertical [deg]\n(unwrapped)")
    for name, color in (("theta1", "tab:blue"), ("theta3", "tab:orange")):
        draw_series(axes[3], orbit, unwrap_deg(obs[name]), label=name, color=color)
    axes[3].set_ylabel("classical Euler angles,\n1-2-1 sequence (unwrapped) [deg]")
    axes[3].set_xlabel(_orbit_label(period_s))
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[0].set_title(title)
    return _finish(fig, path)


def plot_rates(obs: dict, path=None, *, title: str = "", period_s: float):
    """A magnet-stabilised satellite against orbits: the body rates per axis (inertial, body
    axes) and the angle between its fixed magnetic moment and the geomagnetic field (0: the
    magnet lies along the field). Long runs are drawn as min-max bands. Writes ``path`` if given;
    returns the Figure."""
    fig, axes = new_figure(2, 1, figsize=(10, 7.5), sharex=True)
    _draw_rates_and_magnet(axes[0], axes[1], obs, period_s)
    axes[0].set_title(title)
    return _finish(fig, path)


def _draw_rates_and_magnet(ax_rates, ax_magnet, obs: dict, period_s: float):
    """The body rates per axis (deg/s) on ``ax_rates`` and the magnet-field angle (deg) on
    ``ax_magnet``, the bottom panel, with the orbit axis label; both with grids and legends."""
    orbit = obs["orbit"]
    omega = np.asarray(obs["omega"])
    for i, (axis, color) in enumerate(zip("xyz", ("tab:blue", "tab:orange", "tab:green"))):
        draw_series(ax_rates, orbit, omega[:, i], label=f"omega_{axis}", color=color)
    ax_rates.set_ylabel("body rate [deg/s]")
    draw_series(ax_magnet, orbit, obs["magnet_field_angle"], color="tab:purple",
                label="fixed moment to field")
    ax_magnet.set_ylabel("angle between magnet\nand field [deg]")
    ax_magnet.set_ylim(0, 180)
    ax_magnet.set_xlabel(_orbit_label(period_s))
    for ax in (ax_rates, ax_magnet):
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)


def plot_ram(obs: dict, ram_deg, path=None, *, title: str = "", period_s: float, axis_name: str,
             envelope=None):
    """A satellite held by the air against orbits: the angle ``ram_deg`` (deg) between its ram
    axis (``axis_name``, e.g. "+Z") and the air-relative velocity
    (:func:`hystjax.run.ram_angle_deg`) with its per-orbit maximum (``envelope``, whole
    orbits), the body rates, and the angle between its fixed magnetic moment and the field.
    Long runs are drawn as min-max bands. Writes ``path`` if given; returns the Figure."""
    fig, axes = new_figure(3, 1, figsize=(10, 9.5), sharex=True)
    draw_series(axes[0], obs["orbit"], ram_deg, color="0.25", label=f"{axis_name} to the air stream")
    if envelope is not None and len(envelope):
        axes[0].plot(_envelope_x(envelope), envelope, "o-", ms=2.5, lw=0.9, color="tab:red",
                     label="max in each whole orbit")
    axes[0].set_ylabel(f"angle between {axis_name} and\nair-relative velocity [deg]")
    axes[0].set_ylim(0, 180)
    axes[0].grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    _draw_rates_and_magnet(axes[1], axes[2], obs, period_s)
    axes[0].set_title(title)
    return _finish(fig, path)


#: Torque outputs drawn by :func:`plot_torques`: name, label, colour.
_TORQUES = (("torque_gg", "gravity gradient", "tab:green"), ("torque_mag", "magnetic", "tab:purple"),
            ("torque_srp", "solar pressure", "tab:orange"), ("torque_aero", "aerodynamic", "tab:blue"))


def plot_torques(obs: dict, path=None, *, title: str = "", period_s: float):
    """The magnitude of each source's torque (N m, log scale) against orbits: gravity gradient,
    magnetic (rods and fixed moment), solar pressure and aerodynamic, each with its rms in the
    legend; a source that is off (zero throughout) is named there as off, and zero samples (the
    Earth's shadow) are gaps. Long runs are drawn as min-max bands. Writes
    ``path`` if given; returns the Figure."""
    orbit = obs["orbit"]
    fig, ax = new_figure(figsize=(10, 4.8))
    for name, label, color in _TORQUES:
        m = np.linalg.norm(np.asarray(obs[name], np.float64), axis=-1)
        if not np.any(m > 0):
            ax.plot([], [], color=color, label=f"{label}: off")
            continue
        rms = float(np.sqrt(np.mean(m**2)))
        # zero (the solar pressure in the Earth's shadow) has no place on a log axis: a gap
        draw_series(ax, orbit, np.where(m > 0, m, np.nan), color=color,
                    label=f"{label}, rms {rms:.2g} N m")
    ax.set_yscale("log")
    ax.set_ylabel("torque magnitude [N m]")
    ax.set_xlabel(_orbit_label(period_s))
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title)
    return _finish(fig, path)


def plot_envelope(envelope, path=None, *, title: str = "", ylabel: str, labels=None):
    """A per-orbit envelope (one value, or one per axis with ``labels``, for each whole orbit),
    plotted at each orbit's end. Writes ``path`` if given; returns the Figure."""
    fig, ax = new_figure(figsize=(8, 4.5))
    values = np.asarray(envelope, dtype=np.float64)
    k = _envelope_x(values)
    if values.ndim == 1:
        ax.plot(k, values, "o-", ms=3)
    else:
        for i in range(values.shape[1]):
            ax.plot(k, values[:, i], "o-", ms=3, label=None if labels is None else labels[i])
        ax.legend(fontsize=8)
    if not values.size:
        ax.text(0.5, 0.5, "the run is shorter than one orbit: no whole orbit to show",
                ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("orbit (plotted at its end)")
    ax.set_ylabel(ylabel)
    ax.set_ylim(bottom=0)
    ax.set_xlim(0.5, max(len(k), 1) + 0.5)  # whole orbits, one point or many
    if len(k) <= 10:
        ax.set_xticks(k)
    else:
        ax.xaxis.set_major_locator(_integer_locator())
    ax.grid(alpha=0.3)
    ax.set_title(title or "envelope")
    return _finish(fig, path)


def _integer_locator():
    from matplotlib.ticker import MaxNLocator

    return MaxNLocator(integer=True)


def _finish(fig, path):
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_rods(obs: dict, rod_model, path=None, *, title: str = ""):
    """Each rod's traced B-H path over the rod model's major loop (for a GE table, curve 1
    ascending, and its mirror image descending; :func:`hystjax.rodmodel.major_loop`). Writes
    ``path`` if given; returns the Figure."""
    import jax

    from . import rodmodel

    h_rod, b_rod = obs["rod_H"], obs["rod_B"]
    n = h_rod.shape[1]
    cols = min(n, 2)
    rows = int(np.ceil(n / cols))
    fig, axes = new_figure(rows, cols, figsize=(5.5 * cols, 4.2 * rows), squeeze=False)
    h_tip, b_tip = (float(v) for v in rodmodel.tip(rod_model))
    h = np.linspace(-h_tip, h_tip, 400)
    up = np.asarray(jax.jit(rodmodel.major_loop)(rod_model, h))  # one program, not one per operation
    for i in range(n):
        ax = axes[i // cols][i % cols]
        ax.plot(h, up, color="0.6", lw=1, label="the model's major loop")
        ax.plot(-h, -up, color="0.6", lw=1)
        ax.plot(h_rod[:, i], b_rod[:, i], lw=0.7, label="traced")
        ax.set_title(f"rod {i + 1}")
        ax.set_xlabel("H along rod [Oe]")
        ax.set_ylabel("B [G]")
        ax.set_xlim(-1.05 * h_tip, 1.05 * h_tip)
        ax.set_ylim(-1.05 * b_tip, 1.05 * b_tip)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    for j in range(n, rows * cols):
        axes[j // cols][j % cols].axis("off")
    fig.suptitle(title)
    return _finish(fig, path)
