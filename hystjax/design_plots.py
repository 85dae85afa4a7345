"""Plots a designer wants from :mod:`hystjax.design` (matplotlib Agg, PNG files).

* :func:`plot_demag_factors` -- demagnetising factor D_B, load factor U and shortening ratio R_s
  against l/d (Glass Figs. 1-2 redrawn from the cited formulas);
* :func:`plot_aspect_ratio_factor` -- Glass's F_a against l/d (his Fig. 6);
* :func:`plot_torque_to_weight` -- T_o/(W_m H_a) against l/d for several magnet materials (his
  Fig. 5);
* :func:`plot_coil_array_uniformity` -- the Telstar coil array against a Helmholtz pair: axial
  field (his Fig. 10) and the region of uniform field.

Each function returns the matplotlib Figure (a notebook shows it inline) and, given a path, also
writes it as a PNG (atomically). The figures are drawn with the object-oriented matplotlib API on
an Agg canvas, so importing this module or calling it never changes the user's pyplot backend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import design
from .plots import new_figure, save_figure

#: Default l/d grid of the plots (log-spaced, 0.5 to 1000).
DEFAULT_L_OVER_D = np.geomspace(0.5, 1000.0, 41)


def _figure(ncols: int, width: float = 5.0, height: float = 4.2):
    fig, axes = new_figure(1, ncols, figsize=(width * ncols, height), squeeze=False)
    return fig, list(axes[0])


def _save(fig, path):
    """Write ``fig`` to ``path`` (a .png in an existing folder) if a path is given; return ``fig``."""
    if path is None:
        return fig
    target = Path(path)
    if target.suffix.lower() != ".png":
        raise ValueError(f"path must end in .png, got {str(path)!r}")
    parent = target.resolve().parent
    if not parent.is_dir():
        raise ValueError(f"folder {str(parent)!r} of path does not exist")
    save_figure(fig, target)
    return fig


def _grid(l_over_d, low: float = 0.05, high: float = 2.0e3) -> np.ndarray:
    g = DEFAULT_L_OVER_D if l_over_d is None else np.asarray(l_over_d, dtype=float)
    if g.ndim != 1 or g.size < 2:
        raise ValueError("l_over_d must be a 1-d array of at least 2 values")
    if not np.all(np.isfinite(g)) or np.any(g < low) or np.any(g > high):
        raise ValueError(f"l_over_d values must be in [{low:g}, {high:g}]")
    return np.sort(g)


def demag_curves(l_over_d=None) -> dict[str, np.ndarray]:
    """The curves of :func:`plot_demag_factors`, dimensionless, keyed by name; NaN where a
    formula does not apply (GE eq. 10 below l/d = 4)."""
    g = _grid(l_over_d)
    inf_mu = [design.cylinder_demag_factors_infinite_mu(float(x)) for x in g]
    uni = [design.cylinder_demag_factors_uniform(float(x)) for x in g]
    ge = np.full_like(g, np.nan)
    ok = g >= design.demag.GE_EQ10_MIN_L_OVER_D
    ge[ok] = design.demag_factor_ge_eq10(g[ok])
    return {
        "l_over_d": g,
        "cylinder_infinite_mu_fluxmetric": np.array([f.fluxmetric for f in inf_mu]),
        "cylinder_infinite_mu_magnetometric": np.array([f.magnetometric for f in inf_mu]),
        "cylinder_uniform_fluxmetric": np.array([f.fluxmetric for f in uni]),
        "cylinder_uniform_magnetometric": np.array([f.magnetometric for f in uni]),
        "ge_eq10": ge,
        "spheroid": design.demag_factor_spheroid(g),
        "shortening_ratio": np.array([f.shortening_ratio for f in inf_mu]),
    }


def plot_demag_factors(path=None, *, l_over_d=None):
    """Demagnetising factor D_B, load factor U = 1/D_B and shortening ratio R_s against l/d:
    cylinder of infinite permeability (fluxmetric, magnetometric), uniformly magnetised cylinder,
    GE eq. 10 and the exact spheroid, with Glass's quoted points (U ~ 17.5 at l/d = 4, U ~ 400 at
    l/d ~ 33; R_s implied by his eq. 12 and Table III) and the GE report's 0.73 at l/d = 545.

    Args:
        path: PNG file to write (optional).
        l_over_d: l/d values (default :data:`DEFAULT_L_OVER_D`).
    """
    c = demag_curves(l_over_d)
    g = c["l_over_d"]
    fig, (ax1, ax2, ax3) = _figure(3)
    styles = [
        (
            "cylinder_infinite_mu_fluxmetric",
            "cylinder, mu = inf, fluxmetric (Glass D_B)",
            "C0",
            "-",
        ),
        ("cylinder_infinite_mu_magnetometric", "cylinder, mu = inf, magnetometric", "C0", "--"),
        ("cylinder_uniform_fluxmetric", "cylinder, uniform M, fluxmetric", "C1", "-"),
        ("cylinder_uniform_magnetometric", "cylinder, uniform M, magnetometric", "C1", "--"),
        ("ge_eq10", "GE eq. 10 (Bozorth & Chapin)", "C2", ":"),
        ("spheroid", "spheroid (exact)", "C3", "-."),
    ]
    for key, label, color, ls in styles:
        ax1.loglog(g, c[key], color=color, ls=ls, label=label)
        ax2.loglog(g, 1.0 / c[key], color=color, ls=ls, label=label)
    ax2.loglog([4.0, 33.0], [17.5, 400.0], "ks", label="Glass (Okoshi): U ~ 17.5, ~ 400")
    ax1.set(xlabel="l/d", ylabel="demagnetising factor D_B", title="Demagnetising factor (eq. 8)")
    ax2.set(xlabel="l/d", ylabel="load factor U = 1/D_B", title="Load factor (eq. 9)")
    ax1.legend(fontsize=7)
    ax2.legend(fontsize=7)
    ax3.semilogx(g, c["shortening_ratio"], "C0-", label="cylinder, mu = inf: N_f / N_m")
    ax3.axhline(2.0 / 3.0, color="C3", ls="-.", label="spheroid (uniform M): 2/3")
    ax3.plot(
        [1.0, 4.0],
        [design.GLASS_SPHERE_SHORTENING_RATIO, 0.81],
        "ks",
        label="implied by Glass Table III, eq. 12",
    )
    ax3.plot([60.0 / 0.11], [design.GE_POLE_FACTOR], "k^", label="GE report 0.73 (60 in x 0.11 in)")
    ax3.set(
        xlabel="l/d",
        ylabel="shortening ratio R_s = S/l",
        title="Shortening ratio (eq. 5)",
        ylim=(0.5, 1.02),
    )
    ax3.legend(fontsize=7)
    for ax in (ax1, ax2, ax3):
        ax.grid(True, which="both", alpha=0.3)
    return _save(fig, path)


def plot_aspect_ratio_factor(path=None, *, l_over_d=None):
    """Glass's aspect-ratio factor F_a = D_B R_s^-1 (l/d)^(2/3) (eq. 18, his Fig. 6) for the
    infinitely permeable cylinder and with GE eq. 10, with the two values his worked examples
    read from Fig. 6 (0.1 at l/d = 6.73, 0.012 at l/d = 64).

    Args:
        path: PNG file to write (optional).
        l_over_d: l/d values (default 1 to 1000).
    """
    g = _grid(np.geomspace(1.0, 1000.0, 31) if l_over_d is None else l_over_d)
    fig, (ax,) = _figure(1, width=6.0)
    ax.loglog(
        g, design.aspect_ratio_factor(g), "C0-", label="eq. 18, cylinder mu = inf (D_B and R_s)"
    )
    ok = g >= design.demag.GE_EQ10_MIN_L_OVER_D
    if np.any(ok):
        ax.loglog(
            g[ok],
            design.aspect_ratio_factor(g[ok], "ge-eq10"),
            "C2:",
            label="eq. 18 with GE eq. 10 D_B",
        )
    ax.loglog([6.73, 64.0], [0.1, 0.012], "ks", label="Glass's worked examples (Fig. 6)")
    ax.set(
        xlabel="l/d",
        ylabel="aspect-ratio factor F_a",
        title="Electromagnet aspect-ratio factor (eq. 18)",
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def torque_to_weight_curves(materials=None, l_over_d=None) -> dict[str, np.ndarray]:
    """T_o/(W_m H_a), in/Oe, against l/d for each material (keyed by name) and the l/d grid."""
    mats = list(design.MATERIALS.values()) if materials is None else list(materials)
    for m in mats:
        if not isinstance(m, design.PermanentMagnetMaterial):
            raise ValueError(f"materials must be PermanentMagnetMaterial objects, got {m!r}")
    g = _grid(np.geomspace(0.5, 100.0, 31) if l_over_d is None else l_over_d)
    out = {"l_over_d": g}
    for m in mats:
        out[m.name] = m.torque_to_weight(g)
    return out


def plot_torque_to_weight(path=None, *, materials=None, l_over_d=None):
    """Normalised torque-to-weight ratio of cylindrical permanent magnets against l/d (Glass
    eq. 11 and Fig. 5): operating point on the load line U(l/d) of the infinitely permeable
    cylinder, R_s(l/d) of the same, for each material's (illustrative) intrinsic curve, with
    Glass's eq. 12 point (3.6e-2 in/Oe for Alnico 5 at l/d = 4).

    Args:
        path: PNG file to write (optional).
        materials: :class:`~hystjax.design.PermanentMagnetMaterial` objects (default: Alnico 5,
            Alnico 9, ceramic).
        l_over_d: l/d values (default 0.5 to 100).
    """
    c = torque_to_weight_curves(materials, l_over_d)
    g = c.pop("l_over_d")
    fig, (ax,) = _figure(1, width=6.0)
    colors = {}
    for name, tw in c.items():
        colors[name] = ax.semilogx(g, tw * 1e2, label=name)[0].get_color()
    alnico5 = design.ALNICO_5.name
    ax.plot([4.0], [3.6], "s", color=colors.get(alnico5, "k"), mec="k",
            label="Glass eq. 12: Alnico 5 at l/d = 4")
    if alnico5 in colors:
        here = float(design.ALNICO_5.torque_to_weight(4.0))
        ax.annotate(
            f"Glass eq. 12: 3.6 for Alnico 5 at l/d = 4 (his U = 17.5, R_s = 0.81);\n"
            f"this Alnico 5 curve there: {here * 1e2:.2f} (U = {design.load_factor(4.0):.1f}, "
            f"R_s = {design.shortening_ratio(4.0):.2f});\nthe Alnico 9 curve crosses it there",
            xy=(4.0, 3.6), xytext=(0.03, 0.83), textcoords="axes fraction", fontsize=7,
            color=colors[alnico5], arrowprops={"arrowstyle": "->", "color": colors[alnico5]})
    ax.set(
        xlabel="l/d",
        ylabel="T_o / (W_m H_a)  [1e-2 in/Oe]",
        title="Torque-to-weight of cylindrical magnets (eq. 11)",
    )
    ax.set_ylim(0.0, 1.35 * max(float(np.max(tw)) for tw in c.values()) * 1e2)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return _save(fig, path)


def plot_coil_array_uniformity(path=None, *, tolerance: float = 0.01, grid_points: int = 121):
    """The Telstar coil array (radius r; N I at +-r/4, 7/3 N I at +-r) against a Helmholtz pair
    of the same radius: the axial field normalised to the centre (Glass Fig. 10), and maps of
    the relative deviation |B - B_0| / |B_0| in the meridian plane with the sphere of uniform
    field at ``tolerance``.

    Args:
        path: PNG file to write (optional).
        tolerance: relative deviation defining the uniform region (dimensionless, e.g. 0.01).
        grid_points: points per side of the deviation maps (>= 11).
    """
    if isinstance(grid_points, bool) or not isinstance(grid_points, int) or grid_points < 11:
        raise ValueError(f"grid_points must be an integer >= 11, got {grid_points!r}")
    arrays = {
        "Telstar array": design.telstar_array(1.0),
        "Helmholtz pair": design.helmholtz_pair(1.0),
    }
    radii = {k: design.uniform_field_radius_m(v, tolerance=tolerance) for k, v in arrays.items()}
    fig, axes = _figure(3, width=4.6)
    z = np.linspace(-1.5, 1.5, 601)
    for name, loops in arrays.items():
        b = design.on_axis_field_t(loops, z)
        axes[0].plot(z, b / design.on_axis_field_t(loops, 0.0), label=name)
    axes[0].axhspan(1 - tolerance, 1 + tolerance, color="0.85", label=f"+-{tolerance:g}")
    axes[0].set(xlabel="z / r", ylabel="B_z / B_z(0)", title="Field on the axis", ylim=(0.5, 1.2))
    axes[0].legend(fontsize=8)
    rho = np.linspace(0.0, 0.95, grid_points)
    zz = np.linspace(-0.95, 0.95, 2 * grid_points - 1)
    rr, zg = np.meshgrid(rho, zz)
    levels = [1e-4, 1e-3, 1e-2, 1e-1]
    for ax, (name, loops) in zip(axes[1:], arrays.items()):
        dev = design.field_deviation(loops, rr, zg)
        cs = ax.contour(rr, zg, dev, levels=levels, colors="k", linewidths=0.8)
        ax.clabel(cs, fmt=lambda v: f"{v:g}", fontsize=7)
        t = np.linspace(-np.pi / 2, np.pi / 2, 200)
        r0 = radii[name]
        ax.plot(
            r0 * np.cos(t), r0 * np.sin(t), "C3-", label=f"uniform to {tolerance:g}: {r0:.2f} r"
        )
        for lp in loops:
            ax.plot([lp.radius_m], [lp.z_m], "ko")
        ax.set(
            xlabel="rho / r",
            ylabel="z / r",
            title=f"{name}: |B - B0| / |B0|",
            aspect="equal",
            xlim=(0, 1.05),
            ylim=(-1.05, 1.05),
        )
        ax.legend(fontsize=7, loc="lower left")
    return _save(fig, path)
