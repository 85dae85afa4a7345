"""IGRF-14 main-field throughput: hystjax.geomag against ppigrf (the test extra's reference)
and, where it is installed, chaosmagpy, on the same points in the same run. Prints its figures;
asserts nothing about timings.

    python benchmarks/bench_igrf.py [--points 100000] [--degree 13]

Points: random Earth-fixed positions between 6,500 and 8,000 km from the centre, at one date
(2025-07-02). hystjax: ``jax.jit`` of :func:`hystjax.geomag.igrf_field_ecef` on all points at once
(float64), compile time and points per second; ppigrf: ``ppigrf.igrf_gc`` (numpy, vectorised) on
the same points in geocentric spherical coordinates; chaosmagpy: ``chaosmagpy.model_utils.
synth_values`` with the same IGRF coefficients. Before any timing the script prints the largest
difference between hystjax and ppigrf, nT.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from hystjax import geomag  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import best_of  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=int, default=100_000)
    parser.add_argument("--degree", type=int, default=13)
    args = parser.parse_args()
    n = args.points
    rng = np.random.default_rng(0)
    r = rng.uniform(6500.0, 8000.0, n)
    theta = np.arccos(rng.uniform(-1.0, 1.0, n))
    phi = rng.uniform(-np.pi, np.pi, n)
    pos = np.stack([r * np.sin(theta) * np.cos(phi), r * np.sin(theta) * np.sin(phi),
                    r * np.cos(theta)], -1)
    year = 2025.0 + 182.0 / 365.0  # 2025-07-02 as ppigrf counts it (days / days in the year)
    print(f"{n:,d} points, degree {args.degree}, {year:.4f}; float64; jax {jax.__version__} "
          f"({jax.devices()[0].platform})")

    field = jax.jit(lambda p: geomag.igrf_field_ecef(p, year, max_degree=args.degree))
    t0 = time.perf_counter()
    compiled = field.lower(jnp.asarray(pos)).compile()
    compile_s = time.perf_counter() - t0
    ours = np.asarray(compiled(jnp.asarray(pos)))
    rate = n / best_of(compiled, jnp.asarray(pos))

    import datetime

    import ppigrf

    date = datetime.datetime(2025, 7, 2)
    def run_ppigrf():
        return ppigrf.igrf_gc(r, np.rad2deg(theta), np.rad2deg(phi), date)

    br, bt, bp = (np.asarray(x).ravel() for x in run_ppigrf())
    basis = geomag.spherical_basis(theta, phi)
    ours_sph = [np.sum(ours * np.asarray(e), -1) for e in basis]
    diff = max(np.max(np.abs(a - b)) for a, b in zip(ours_sph, (br, bt, bp)))
    print(f"largest difference from ppigrf: {diff:.2e} nT")
    t0 = time.perf_counter()
    run_ppigrf()
    rate_pp = n / (time.perf_counter() - t0)
    print(f"  hystjax     compile {compile_s:5.1f} s  {rate:12,.0f} points/s")
    print(f"  ppigrf                      {rate_pp:12,.0f} points/s   hystjax / ppigrf {rate / rate_pp:.2f}")
    try:
        from chaosmagpy import model_utils
    except ImportError:
        print("  chaosmagpy: not installed")
        return
    g, h = (np.asarray(x) for x in geomag.igrf_coefficients(year))
    coeffs = []
    for deg in range(1, args.degree + 1):
        for m in range(deg + 1):
            coeffs.append(g[deg, m])
            if m:
                coeffs.append(h[deg, m])
    t0 = time.perf_counter()
    theirs = model_utils.synth_values(np.asarray(coeffs), r, np.rad2deg(theta), np.rad2deg(phi))
    rate_c = n / (time.perf_counter() - t0)
    diff_c = max(np.max(np.abs(a - np.asarray(b))) for a, b in zip(ours_sph, theirs))
    print(f"  chaosmagpy                  {rate_c:12,.0f} points/s   hystjax / chaosmagpy "
          f"{rate / rate_c:.2f}   (largest difference {diff_c:.1e} nT)")


if __name__ == "__main__":
    main()
