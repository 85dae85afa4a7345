"""A sweep's plots: settling times, per-orbit envelopes and outcomes, as matplotlib Figures or
PNG files (:func:`sweep_figures`, :func:`plot_sweep`).

The headline follows the summary's ``metric``: the off-vertical angle (deg) or the body rate
(deg/s).
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np


def _title(summary: dict) -> str:
    """The plots' default title: preset, members, orbits, seed and distributions of a summary."""
    vary = ", ".join(f"{k}={v}" for k, v in sorted(summary["vary"].items())) or "attitude=so3"
    return (
        f"{summary['preset']}: {summary['n']} members, {summary['orbits']} orbits, "
        f"seed {summary['seed']}; {vary}"
    )


def _wrapped(text: str, width_in: float, fontsize: float) -> str:
    """``text`` broken into lines that fit ``width_in`` inches at ``fontsize`` points (a glyph of
    the default sans-serif font is at most about 0.62 em wide on average)."""
    chars = max(20, int(width_in * 72.0 / (0.62 * fontsize)))
    return "\n".join(textwrap.wrap(text, chars)) if text else ""


#: The rate envelope is drawn on a log axis when its 95th percentile exceeds its 5th by more
#: than this factor (a decay over decades); else on a linear axis from 0, where a decline of some
#: percent shows.
RATE_LOG_AXIS_SPAN = 30.0


def nearer_vertical_envelope_deg(members: dict) -> np.ndarray:
    """(members, whole orbits) the largest angle of the boom from the nearer vertical in each whole
    orbit, deg: min(max off-vertical, 180 deg - min off-vertical). It is the libration amplitude of
    a boom captured upright or upside-down alike, and above 90 deg exactly when the boom crossed
    the horizon in that orbit (tumbling)."""
    emax = np.asarray(members["envelope_max_off_vertical_deg"], float)
    emin = np.asarray(members["envelope_min_off_vertical_deg"], float)
    return np.minimum(emax, 180.0 - emin)


def sweep_figures(members: dict, summary: dict, *, title: str | None = None) -> dict:
    """The sweep's plots as matplotlib Figures, by file name.

    * ``settling.png``: histogram and CDF of the headline settling time (orbits), or the
      statement that no member settled.
    * ``envelopes.png``: fan (median, 25-75 % and 5-95 % of the members, percentiles by numpy's
      method "lower" like :func:`summarize`'s) of each whole orbit's envelope, with the settling
      threshold drawn and named. Off-vertical metric: the largest angle from the nearer vertical
      (:func:`nearer_vertical_envelope_deg`, deg, so a boom captured upside-down counts by its
      libration, not as 180 deg), on 0-180 deg with the 90 deg line above which the boom crossed
      the horizon when the 95th percentile exceeds 60 deg, else on the libration's own range.
      Rate metric: the max |omega| (deg/s), on a linear axis from 0 unless it spans more than
      :data:`RATE_LOG_AXIS_SPAN` (then log).
    * ``outcomes.png``: fraction of the members inverted / upright within the threshold, and
      below / above the horizon, in each whole orbit.

    ``title`` defaults to the summary's preset, size, seed and distributions. Titles are wrapped
    to the figure's width, legends lie outside the data, axes of counts have integer ticks.
    """
    from matplotlib.ticker import MaxNLocator, MultipleLocator

    from ..plots import new_figure

    title = _title(summary) if title is None else title

    rate = summary["metric"] == "rate"
    thr = summary["rate_threshold_deg_s"] if rate else summary["angle_threshold_deg"]
    st = np.asarray(members["rate_settling_time_orbits" if rate else "settling_time_orbits"], float)
    orbits = float(summary["orbits"])
    n = st.size
    what = f"|omega| < {thr:g} deg/s" if rate else f"off-vertical < {thr:g} deg"
    figures = {}

    fig, (ax_h, ax_c) = new_figure(1, 2, figsize=(11, 4.2))
    fin = st[np.isfinite(st)]
    ax_h.set_xlim(0, orbits)
    if fin.size:
        ax_h.hist(
            fin,
            bins=np.linspace(0, orbits, min(40, max(math.ceil(orbits), 5)) + 1),
            color="tab:blue",
            alpha=0.8,
        )
        ax_h.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax_h.set_ylabel("members")
    else:
        ax_h.set_yticks([])
        ax_h.text(
            0.5,
            0.5,
            f"no member settled within {orbits:g} orbits\n(threshold: {what} for a whole orbit)",
            transform=ax_h.transAxes,
            ha="center",
            va="center",
            fontsize=11,
        )
    ax_h.set_xlabel("settling time [orbits]")
    ax_h.set_title(
        _wrapped(f"settling ({what} for an orbit): {fin.size}/{n} settled", 5.0, 10), fontsize=10
    )
    srt = np.sort(fin)
    ax_c.step(
        np.concatenate([[0], srt, [orbits]]),
        np.concatenate([[0], np.arange(1, srt.size + 1), [srt.size]]) / n,
        where="post",
    )
    ax_c.set_xlim(0, orbits)
    ax_c.set_ylim(0, 1)
    ax_c.set_xlabel("time [orbits]")
    ax_c.set_ylabel("fraction settled")
    ax_c.set_title("CDF (unsettled members never reach it)", fontsize=10)
    for ax in (ax_h, ax_c):
        ax.grid(alpha=0.3)
    fig.suptitle(_wrapped(title, 10.5, 9), fontsize=9)
    figures["settling.png"] = fig

    if rate:
        env = np.asarray(members["envelope_max_rate_deg_s"], float)
    else:
        env = nearer_vertical_envelope_deg(members)
    whole = env.shape[-1]
    k = np.arange(1, whole + 1)
    fig, ax = new_figure(figsize=(10, 4.8))
    # method "lower", as the summary's percentiles: every line is some member's value
    p = (
        np.nanpercentile(env, [5, 25, 50, 75, 95], axis=0, method="lower")
        if env.size
        else np.zeros((5, whole))
    )
    ax.fill_between(k, p[0], p[4], color="tab:blue", alpha=0.15, label="5-95 % of the members")
    ax.fill_between(k, p[1], p[3], color="tab:blue", alpha=0.3, label="25-75 %")
    ax.plot(k, p[2], color="tab:blue", lw=2, label="median")
    if rate:
        ax.axhline(
            thr, color="tab:red", ls="--", lw=1, label=f"threshold {thr:g} deg/s (settled below)"
        )
        ax.set_ylabel("max |omega| in the orbit [deg/s]")
        positive = p[0][p[0] > 0]
        if positive.size and np.nanmax(p[4]) > RATE_LOG_AXIS_SPAN * np.nanmin(positive):
            ax.set_yscale("log")
        else:
            ax.set_ylim(0, 1.05 * max(float(np.nanmax(p[4])) if env.size else thr, thr))
    else:
        ax.axhline(
            thr, color="tab:red", ls="--", lw=1, label=f"threshold {thr:g} deg (settled below)"
        )
        top = float(np.nanmax(p[4])) if env.size else 180.0
        if top > 60:  # the whole range, with the horizon
            ax.axhline(
                90, color="0.3", ls=":", lw=1, label="90 deg: above, the boom crossed the horizon"
            )
            ax.set_ylim(0, 180)
            ax.yaxis.set_major_locator(MultipleLocator(30))
        else:  # every member captured: the libration's own range
            ax.set_ylim(0, 5 * math.ceil(1.15 * max(top, thr) / 5))
        label = "largest angle from the nearer vertical in the orbit [deg]"
        ax.set_ylabel(_wrapped(label, 4.2, 10))
    ax.set_xlabel("orbit")
    ax.set_xlim(k[0] - 0.5 if whole else 0, k[-1] + 0.5 if whole else 1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    ax.set_title(_wrapped(title, 7.5, 9), fontsize=9)
    figures["envelopes.png"] = fig

    emin = np.asarray(members["envelope_min_off_vertical_deg"], float)
    emax = np.asarray(members["envelope_max_off_vertical_deg"], float)
    athr = summary["angle_threshold_deg"]
    fig, ax = new_figure(figsize=(10, 4.2))
    for values, style, colour, label in (
        (emin >= 180 - athr, "o-", "tab:red", f"inverted: within {athr:g} deg of nadir all orbit"),
        (emax < athr, "o-", "tab:green", f"upright: within {athr:g} deg of zenith all orbit"),
        (emin > 90, "--", "tab:red", "boom below the horizon all orbit"),
        (emax < 90, "--", "tab:green", "boom above the horizon all orbit"),
    ):
        ax.plot(
            k,
            values.mean(0),
            style,
            ms=3,
            lw=1.5 if style == "o-" else 1,
            color=colour,
            label=label,
        )
    ax.set_ylim(0, 1)
    ax.set_xlabel("orbit")
    ax.set_ylabel("fraction of members")
    ax.set_title(
        _wrapped(
            f"captured: inverted {summary['fraction_inverted']:.2f} at the end; {title}", 7.0, 9
        ),
        fontsize=9,
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    figures["outcomes.png"] = fig
    for name in ("envelopes.png", "outcomes.png"):  # orbit numbers: integer ticks
        figures[name].axes[0].xaxis.set_major_locator(MaxNLocator(integer=True))
        if not orbits.is_integer():
            figures[name].axes[0].set_xlabel(f"orbit (whole orbits only, of {orbits:g})")
    return figures


def plot_sweep(members: dict, summary: dict, out, *, title: str | None = None) -> list[Path]:
    """Write the :func:`sweep_figures` to ``out`` as PNG files (atomically); returns their
    paths."""
    from ..plots import save_figure

    figures = sweep_figures(members, summary, title=title)
    return [save_figure(fig, Path(out) / name) for name, fig in figures.items()]
