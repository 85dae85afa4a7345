"""Figures of a fitted reference-curve table.

* :func:`plot_fit` -- measured branches against the table's curves that stand for them, the
  table's curves over their usable ranges, and the residuals.
* :func:`plot_curves` -- a table's curves alone, numbered, over their usable ranges.
* :func:`plot_rig_loops` -- rig recordings against the steady loops a table traces at their
  amplitudes, with each loop's area (the energy per cycle, the damping).

Each function returns a :class:`matplotlib.figure.Figure` on its own Agg canvas
(:func:`hystjax.plots.new_figure`, no pyplot; a notebook with the inline backend shows it) and,
given ``path``, also writes it (:func:`hystjax.plots.save_figure`, format from the suffix).

Units: H in Oe, B in G, D_M in Oe/G.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

import hystjax
from hystjax.plots import new_figure, save_figure

from .ge1964 import demag_correct

__all__ = ["branch_curve_numbers", "plot_curves", "plot_fit", "plot_rig_loops", "usable_ranges"]

#: Colour of the curves that stand for no measured branch (interpolated curves, the top curve).
OTHER_CURVE_COLOR = "0.55"


def usable_ranges(table) -> np.ndarray:
    """The translated field X (Oe) up to which each of the table's curves is used, as
    :func:`hystjax.check_curves` takes it: curve 1 up to 2 H_tip; each curve k >= 2 up to the end
    abscissa of the curve below it (:func:`hystjax.curve_end_abscissae`; section 4.3.1.2), or
    2 H_tip where that curve never reaches B_tip."""
    h_tip = float(table.h_tip)
    ends = np.asarray(hystjax.curve_end_abscissae(table), dtype=np.float64)
    below = np.where(np.isfinite(ends[:-1]), ends[:-1], 2.0 * h_tip)
    return np.concatenate([[2.0 * h_tip], below])


def branch_curve_numbers(branches, num_curves: int) -> dict[int, int]:
    """{index in ``branches``: the 1-based table curve that stands for it}, as
    :func:`fitting.ge1964.build_table` numbers them: the major ascending branch (and the major
    descending one, curve 1 turned through 180 degrees) is curve 1; the M ascending reversal
    curves, ordered by their beginning B, are curves 3, 5, ..., 2M + 1. Descending reversal
    curves stand for no curve and are left out.

    Raises:
        ValueError: the table does not have the 2M + 3 curves that M ascending curves give.
    """
    ascending = sorted((i for i, br in enumerate(branches) if br.kind == "ascending"),
                       key=lambda i: float(branches[i].b_g[0]))
    if num_curves != 2 * len(ascending) + 3:
        raise ValueError(f"{len(ascending)} ascending curve(s) give a table of "
                         f"{2 * len(ascending) + 3} curves, not {num_curves}")
    numbers = {i: 1 for i, br in enumerate(branches) if br.kind in ("major-ascending", "major-descending")}
    numbers.update({i: 2 * n + 3 for n, i in enumerate(ascending)})
    return numbers


def _curve_on_branch(coeffs, number, kind, h_e, h_tip):
    """B (G) of table curve ``number`` along a branch at the fields ``h_e`` (Oe): curve 1 from the
    negative tip (ascending) or turned through 180 degrees (descending, B = -B_1(H_tip - H)),
    another curve from the branch's first point."""
    polyval = np.polynomial.polynomial.polyval
    if kind == "major-descending":
        return -polyval(h_tip - h_e, coeffs[0])
    x = h_e + h_tip if number == 1 else h_e - h_e[0]
    return polyval(x, coeffs[number - 1])


def _draw_curves(ax, table, colors: Mapping[int, str], labels: Mapping[int, str]):
    """Every curve of ``table`` against X (Oe): solid over its usable range (the line's gid
    "curve k"), dotted beyond it up to 2 H_tip ("curve k beyond"), its number written on it;
    ``colors`` and ``labels`` by 1-based curve number (others grey)."""
    coeffs = np.asarray(table.coefficients, dtype=np.float64)
    h_tip, b_tip = float(table.h_tip), float(table.b_tip)
    usable = usable_ranges(table)
    polyval = np.polynomial.polynomial.polyval
    for k in range(coeffs.shape[0]):
        number = k + 1
        color = colors.get(number, OTHER_CURVE_COLOR)
        x = np.linspace(0.0, usable[k], 300)
        label = f"{number}: {labels[number]}" if number in labels else None
        ax.plot(x, polyval(x, coeffs[k]), "-", color=color, lw=1.3, label=label, gid=f"curve {number}")
        if usable[k] < 2.0 * h_tip:
            beyond = np.linspace(usable[k], 2.0 * h_tip, 200)
            ax.plot(beyond, polyval(beyond, coeffs[k]), ":", color=color, lw=1.0,
                    gid=f"curve {number} beyond")
        # the number on the curve, where it is halfway from its start to B_tip (the curves
        # are spread out in X there); the top curve's near its start
        if number == coeffs.shape[0]:
            x_num = 0.04 * h_tip
        else:
            b_use = polyval(x, coeffs[k])
            above = np.nonzero(b_use >= 0.5 * (coeffs[k, 0] + b_tip))[0]
            x_num = x[above[0]] if above.size else x[-1]
        ax.text(x_num, polyval(x_num, coeffs[k]), str(number), fontsize=8, fontweight="bold",
                color=color if number in colors else "0.3", ha="center", va="center",
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": color, "lw": 0.6})
    ax.set_xlim(0.0, 2.12 * h_tip)
    ax.set_ylim(-1.12 * b_tip, 1.12 * b_tip)
    ax.axhline(b_tip, color="0.8", lw=0.6, zorder=0)
    ax.set_xlabel("translated field X [Oe]")
    ax.set_ylabel("B [G]")
    ax.grid(alpha=0.3)
    ax.plot([], [], "k-", lw=1.3, label="solid: usable range")
    ax.plot([], [], "k:", lw=1.0, label="dotted: beyond it (not used)")
    ax.legend(fontsize=7, loc="lower right")


def plot_curves(table, path=None, *, title: str | None = None):
    """The table's curves (Oe, G) against the translated field X, numbered 1..K, each in its own
    colour, solid over its usable range (:func:`usable_ranges`) and dotted beyond. Writes
    ``path`` if given; returns the Figure."""
    from matplotlib import colormaps

    fig, ax = new_figure(figsize=(7.5, 5.0))
    k = table.num_curves
    cmap = colormaps["viridis"]
    _draw_curves(ax, table, {n: cmap(0.9 * (n - 1) / max(k - 1, 1)) for n in range(1, k + 1)}, {})
    ax.set_title(title or f"reference curves 1..{table.num_curves}: tip {float(table.h_tip):.4g} Oe, "
                 f"{float(table.b_tip):.5g} G")
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_fit(table, branches: Sequence, *, d_m: float | None = None,
             traced: Mapping[str, np.ndarray] | None = None, path=None, title: str | None = None):
    """Measured branches against the table fitted to them.

    Left: each branch's data (points, one colour and legend entry per branch) in the table's
    field H_e = H_i + D_M B (eq. 1), and the table's curve that stands for it (line, same
    colour; :func:`branch_curve_numbers`). Middle: every curve of the table against the
    translated field X, numbered, solid over its usable range and dotted beyond
    (:func:`usable_ranges`), the curves that stand for measured branches in their colours, the
    others grey. Right: the residuals, table minus data, with each branch's largest.

    Args:
        table: the fitted table (Oe, G), built from exactly these branches' ascending curves.
        branches: :class:`fitting.readers.Branch` objects, H in Oe (the ring's H_i when ``d_m``
            is given, else H_e), B in G: the major ascending branch, optionally the major
            descending one, the ascending reversal curves, and descending reversal curves (no
            curve stands for those: drawn as held out, with their traced B from ``traced``).
        d_m: demagnetisation factor D_M, Oe/G, as given to the fit (None: the data are in H_e).
        traced: {branch name: B (G) traced through the table at the branch's samples} for
            held-out branches.
        path: image to write, or None.
        title: the left panel's title.

    Returns:
        The Figure.
    """
    branches = list(branches)
    traced = dict(traced or {})
    coeffs = np.asarray(table.coefficients, dtype=np.float64)
    h_tip = float(table.h_tip)
    numbers = branch_curve_numbers(branches, coeffs.shape[0])
    fig, (ax, ax_c, ax_r) = new_figure(1, 3, figsize=(16.5, 5.2))
    colors, labels = {}, {}
    for i, br in enumerate(branches):
        color = f"C{i % 10}"
        h_e = demag_correct(br.h_oe, br.b_g, 0.0 if d_m is None else float(d_m))
        if i in numbers:
            n = numbers[i]
            model = _curve_on_branch(coeffs, n, br.kind, h_e, h_tip)
            what = "curve 1, turned" if br.kind == "major-descending" else f"curve {n}"
            if br.kind != "major-descending":
                colors[n], labels[n] = color, br.name
        elif br.name in traced:
            model, what = np.asarray(traced[br.name], dtype=np.float64), "held out, traced"
        else:
            model, what = None, "not fitted"
        ax.plot(h_e, br.b_g, ".", ms=3.5, color=color, label=f"{br.name}: {what}")
        if model is not None:
            ax.plot(h_e, model, "-", color=color, lw=1.1)
            err = model - br.b_g
            ax_r.plot(h_e, err, ".-", ms=2, lw=0.8, color=color,
                      label=f"{br.name}: max {np.max(np.abs(err)):.0f} G")
    ax.set_xlabel("H_e [Oe]")
    ax.set_ylabel("B [G]")
    ax.set_title(title or "data (points) and the table's curves (lines)")
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)
    _draw_curves(ax_c, table, colors, labels)
    ax_c.set_title(f"the table's {coeffs.shape[0]} curves, numbered")
    ax_r.axhline(0.0, color="0.5", lw=0.6)
    ax_r.set_xlabel(ax.get_xlabel())
    ax_r.set_ylabel("table - data [G]")
    ax_r.set_title("residuals")
    ax_r.legend(fontsize=7)
    ax_r.grid(alpha=0.3)
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_rig_loops(table, loops: Sequence, *, predictions: Sequence | None = None, path=None,
                   title: str | None = None):
    """Rig recordings (:class:`fitting.rig.RigLoop`, applied field in Oe, B in G) against
    the steady loops ``table`` traces at their amplitudes (:func:`fitting.rig.predict_loop`,
    both with B centred on zero).

    Left: each recording's loop (points, one colour each) and its traced loop (broad pale line,
    same colour). Middle: the same near B = 0, where the loops' widths (their coercivity) differ.
    Right: each recording's loop area, measured (bar) and traced (dot), G Oe, with the measured
    mean and standard deviation, so that the run-to-run scatter shows beside the prediction.

    Args:
        table: the table (Oe, G).
        loops: the recordings.
        predictions: :func:`fitting.rig.predict_loop` of each recording (computed if None).
        path: image to write, or None.
        title: the figure's title.

    Returns:
        The Figure.
    """
    from . import rig

    loops = list(loops)
    preds = list(predictions) if predictions is not None else [rig.predict_loop(table, lp) for lp in loops]
    fig, (ax, ax_z, ax_a) = new_figure(1, 3, figsize=(16.5, 5.0),
                                       gridspec_kw={"width_ratios": (1.25, 1.0, 0.9)})
    names = [Path(lp.source).name for lp in loops]
    measured = np.array([lp.area_g_oe for lp in loops])
    traced = np.array([p.area_ratio * lp.area_g_oe for p, lp in zip(preds, loops, strict=True)])
    for i, (pred, name) in enumerate(zip(preds, names, strict=True)):
        color = f"C{i % 10}"
        h_closed = np.r_[pred.h_oe, pred.h_oe[0]]
        b_closed = np.r_[pred.b_traced_g, pred.b_traced_g[0]]
        for a in (ax, ax_z):
            a.plot(pred.h_oe, pred.b_measured_g, ".-", ms=2.5, lw=0.4, color=color, zorder=3,
                   label=f"{name}: measured, area {measured[i]:.0f} G Oe")
            a.plot(h_closed, b_closed, "-", color=color, lw=2.2, alpha=0.45, zorder=2,
                   label=f"traced, area {traced[i]:.0f} G Oe")
    ax.set(xlabel="H (applied) [Oe]", ylabel="B (centred) [G]",
           title="measured loops (points), traced through the table (lines)")
    ax.legend(fontsize=6.5, loc="upper left", ncol=1)
    ax.grid(alpha=0.3)
    # zoom: |B| below 15 % of the largest swing, the field range where B crosses that band
    b_half = 0.5 * max(p.b_range_g for p in preds)
    band = 0.15 * b_half
    inside = [p.h_oe[np.abs(p.b_measured_g) < band] for p in preds]
    h_lim = max(float(np.max(np.abs(h))) for h in inside if h.size) if any(h.size for h in inside) else None
    ax_z.set_ylim(-band, band)
    if h_lim:
        ax_z.set_xlim(-1.1 * h_lim, 1.1 * h_lim)
    ax_z.set(xlabel="H (applied) [Oe]", ylabel="B (centred) [G]", title="near B = 0: the loops' widths")
    ax_z.grid(alpha=0.3)
    pos = np.arange(len(loops))
    ax_a.bar(pos, measured, color=[f"C{i % 10}" for i in pos], alpha=0.6, label="measured")
    ax_a.plot(pos, traced, "ko", ms=5, label="traced through the table")
    ax_a.axhline(measured.mean(), color="0.3", lw=0.8, ls="--",
                 label=f"measured mean {measured.mean():.0f} +- {measured.std():.0f} G Oe (std)")
    ax_a.axhspan(measured.mean() - measured.std(), measured.mean() + measured.std(), color="0.85", zorder=0)
    ax_a.set_xticks(pos, names, rotation=30, ha="right", fontsize=7)
    ax_a.set(ylabel="loop area [G Oe]", title="loop area: energy per cycle")
    ax_a.set_ylim(0.0, 1.35 * max(measured.max(), traced.max()))  # room for the legend
    ax_a.legend(fontsize=7, loc="upper left")
    ax_a.grid(alpha=0.3, axis="y")
    if title:
        fig.suptitle(title)
    if path is not None:
        save_figure(fig, path)
    return fig
