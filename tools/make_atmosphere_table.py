"""Write hystjax/data/atmosphere-nrlmsis21.json, the density table of :mod:`hystjax.atmosphere`.

    pip install pymsis && python tools/make_atmosphere_table.py

For each activity level (F10.7 daily = 81-day mean, from 65 to 250 sfu, with the daily Ap
linear in F10.7 between the pairs of ECSS-E-ST-10-04C's low, moderate and long-term high
activity),
the table holds NRLMSIS 2.1's (pymsis) total mass density at each node altitude, averaged over
the globe (area-weighted latitudes), the longitude (local time) and the year (one day every
two weeks of 2019, at 00 and 12 UT). It is the arithmetic mean: the density that a drag torque
sees on average over many orbits.
"""

import datetime
import json
import os

import numpy as np
import pymsis

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "hystjax", "data", "atmosphere-nrlmsis21.json")

#: (F10.7 sfu, daily Ap) of ECSS-E-ST-10-04C's low, moderate and long-term high activity.
ECSS = ((65.0, 0.0), (140.0, 15.0), (250.0, 45.0))
F107_SFU = (65.0, 80.0, 100.0, 120.0, 140.0, 160.0, 180.0, 200.0, 225.0, 250.0)
LEVELS = tuple((f, float(np.interp(f, [e[0] for e in ECSS], [e[1] for e in ECSS])))
               for f in F107_SFU)
ALTITUDES_KM = np.arange(100.0, 1000.0 + 1e-9, 20.0)


def global_mean(f107, ap, altitudes_km, *, lon0=0.0, lat0=0.0, day0=0):
    """NRLMSIS 2.1's area-, longitude- and year-averaged mass density, kg/m^3, at each altitude
    (km); the grid is shifted by lon0 (deg), lat0 (deg) and day0 (days) for an off-grid mean."""
    start = np.datetime64("2019-01-01T00:00") + np.timedelta64(int(day0), "D")
    dates = np.array([start + np.timedelta64(14 * k, "D") + np.timedelta64(12 * h, "h")
                      for k in range(26) for h in range(2)], dtype="datetime64[m]")
    lons = (np.arange(0.0, 360.0, 15.0) + lon0) % 360.0
    lats = np.arange(-87.5, 87.6, 5.0) + lat0
    lats = lats[np.abs(lats) < 90.0]
    n = dates.size
    out = pymsis.calculate(dates, lons, lats, np.asarray(altitudes_km, float),
                           f107s=np.full(n, f107), f107as=np.full(n, f107),
                           aps=np.full((n, 7), ap), version=2.1)
    rho = out[..., pymsis.Variable.MASS_DENSITY]  # (dates, lons, lats, alts)
    weights = np.cos(np.deg2rad(lats))
    return np.einsum("dolz,l->z", rho, weights) / (n * lons.size * weights.sum())


def main():
    log_density = [np.log(global_mean(f, ap, ALTITUDES_KM)).tolist() for f, ap in LEVELS]
    doc = {
        "format": "hystjax-atmosphere/1",
        "source": f"NRLMSIS 2.1 via pymsis {pymsis.__version__}: the arithmetic mean of the total "
                  "mass density over the globe (area-weighted), longitude and the year 2019 "
                  "(tools/make_atmosphere_table.py)",
        "made": datetime.date.today().isoformat(),
        "f107_sfu": [f for f, _ in LEVELS],
        "ap": [a for _, a in LEVELS],
        "altitude_km": ALTITUDES_KM.tolist(),
        "log_density_kg_m3": log_density,
    }
    with open(OUT + ".tmp", "w") as fh:
        json.dump(doc, fh, indent=1)
    os.replace(OUT + ".tmp", OUT)
    rho = np.exp(np.asarray(log_density))
    print(f"wrote {OUT}: {len(LEVELS)} levels x {ALTITUDES_KM.size} altitudes; "
          f"400 km: {', '.join(f'{r:.3g}' for r in rho[:, 15])} kg/m^3")
    print("Ap:", [round(a, 2) for _, a in LEVELS])


if __name__ == "__main__":
    main()
