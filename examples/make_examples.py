"""Regenerate the example files in this folder.

    python examples/make_examples.py

* ``synthetic-curves.json``: the SYNTHETIC 11-curve table of tests/analytic_loop.py (degree-7 fits
  to an arctan-type analytic loop, tip 0.5924 Oe / 9200 G). It is not a material measurement;
  real tables come from digitized loops with the fitting tools (``hystjax fit``).
* ``orbit-field.csv``: 20 orbits of the field along a Y rod (benchmarks/orbit_field.py), H in Oe,
  200 accepted steps per orbit.
* ``ja-rod-loops.csv``: the SYNTHETIC loops a Jiles-Atherton rod makes (the truth of
  benchmarks/study_rod_models.py, Js 10 kG, a 0.06 Oe, k 0.04 Oe, alpha 0, c 0.25, tip 0.4 Oe;
  its ``ja_rod_branches``): the major loop both ways, four reversal curves from the descending
  branch, one from the ascending branch (60 samples each) and the steady loop at 0.15 of the
  tip (120 samples), in the rod's field (no demagnetisation). A known truth of another family than Preisach's, for
  ``hystjax fit --model preisach|all`` and its mean field.
"""

import os
import sys

import jax

jax.config.update("jax_enable_x64", True)

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, "..", "tests"), os.path.join(HERE, "..", "benchmarks")]

import numpy as np
from analytic_loop import PROVENANCE, make_curves
from orbit_field import orbit_field
from study_rod_models import ja_rod_branches

import hystjax
from fitting import surrogate
from hystjax.fieldio import write_columns_csv


def main():
    hystjax.save_curves(os.path.join(HERE, "synthetic-curves.json"), make_curves(), provenance=PROVENANCE)
    steps_per_orbit = 200
    h = orbit_field(20, steps_per_orbit, seed=2, libration_deg=(40.0, 10.0))[:, 0]
    write_columns_csv(
        os.path.join(HERE, "orbit-field.csv"),
        {"orbit": np.arange(h.size) / steps_per_orbit, "H": np.round(h, 6)},
    )
    surrogate.write_long_csv(os.path.join(HERE, "ja-rod-loops.csv"), ja_rod_branches(cycle=0.15),
                             provenance=[
        ("SYNTHETIC: the loops of a Jiles-Atherton rod (Js 10 kG, a 0.06 Oe, k 0.04 Oe, alpha 0, "
         "c 0.25; major loop tip 0.4 Oe), traced by hystjax.JilesAtherton in the rod's field "
         "(examples/make_examples.py)"),
        ("kinds: the major loop both ways, reversal curves, and one steady loop (cycle) at 0.15 "
         "of the tip, in time order")])


if __name__ == "__main__":
    main()
