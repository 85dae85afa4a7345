"""Write examples/nwl-envelope.csv, the example OBS.csv of ``hystjax calibrate`` (README).

    python tools/make_example_observations.py

SYNTHETIC observations with a known answer: the nwl preset simulated at dt 20 s with its rods'
moment scaled by 0.7, the largest off-vertical angle in each quarter orbit for 6 orbits, plus
Gaussian noise of 0.2 deg (seed 0). Calibrating ``rod_moment_scale`` against it should give
0.7 within its 1-sigma uncertainty.
"""

import dataclasses
import os
import sys

import jax

jax.config.update("jax_enable_x64", True)

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))

import numpy as np  # noqa: E402

from fitting import calibrate as cal  # noqa: E402
from hystjax import presets  # noqa: E402

TRUE_SCALE = 0.7
NOISE_DEG = 0.2
DT_S = 20.0
INTERVALS = 24
PATH = os.path.join(HERE, "..", "examples", "nwl-envelope.csv")


def main():
    params, config, initial, _ = presets.build(presets.get("nwl"))
    config = dataclasses.replace(config, dt=DT_S)
    interval = round(float(params.orbit.period) / 4 / DT_S) * DT_S
    probe = cal.Observations("off_vertical", interval, np.arange(INTERVALS), np.ones((INTERVALS, 1)))
    setup = cal.make_setup(config, probe, sample_s=60.0)
    truth = {"rod_moment_scale": TRUE_SCALE}
    clean = np.asarray(jax.jit(lambda v: cal.predict(v, params, initial, setup, probe.segment))(truth))
    noisy = clean + np.random.default_rng(0).normal(0.0, NOISE_DEG, clean.shape)
    obs = cal.Observations("off_vertical", interval, probe.segment, noisy, NOISE_DEG, "example")
    comment = (f"SYNTHETIC example for hystjax calibrate, made by tools/make_example_observations.py:\n"
               f"the nwl preset at dt {DT_S:g} s with rod_moment_scale {TRUE_SCALE:g}, the max "
               f"off-vertical angle per quarter orbit ({interval:g} s), plus {NOISE_DEG:g} deg "
               "Gaussian noise (seed 0).\n"
               f"Known answer: rod_moment_scale = {TRUE_SCALE:g}.")
    cal.write_observations(PATH, obs, time_unit="h", comment=comment)
    print(f"wrote {os.path.normpath(PATH)}: {INTERVALS} intervals of {interval:g} s")


if __name__ == "__main__":
    main()
