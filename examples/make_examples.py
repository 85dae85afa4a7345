"""Regenerate the example files in this folder.

    python examples/make_examples.py

* ``synthetic-curves.json``: the SYNTHETIC 11-curve table of tests/analytic_loop.py (degree-7 fits
  to an arctan-type analytic loop, tip 0.5924 Oe / 9200 G). It is not a material measurement;
  real tables come from digitized loops with the fitting tools (``hystjax fit``).
* ``orbit-field.csv``: 20 orbits of the field along a Y rod (benchmarks/orbit_field.py), H in Oe,
  200 accepted steps per orbit.
"""

import os
import sys

import jax

jax.config.update("jax_enable_x64", True)

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", "tests"), os.path.join(HERE, "..", "benchmarks")]

import numpy as np  # noqa: E402

import hystjax  # noqa: E402
from analytic_loop import PROVENANCE, make_curves  # noqa: E402
from hystjax.fieldio import write_columns_csv  # noqa: E402
from orbit_field import orbit_field  # noqa: E402


def main():
    hystjax.save_curves(os.path.join(HERE, "synthetic-curves.json"), make_curves(), provenance=PROVENANCE)
    steps_per_orbit = 200
    h = orbit_field(20, steps_per_orbit, seed=2, libration_deg=(40.0, 10.0))[:, 0]
    write_columns_csv(
        os.path.join(HERE, "orbit-field.csv"),
        {"orbit": np.arange(h.size) / steps_per_orbit, "H": np.round(h, 6)},
    )


if __name__ == "__main__":
    main()
