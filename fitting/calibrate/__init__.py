"""Damping calibration: fit chosen spacecraft parameters so that the simulated libration envelope
or body-rate decay matches an observed one.

* :mod:`fitting.calibrate.parameters` -- what can be fitted, its bounds, applying it to SimParams.
* :mod:`fitting.calibrate.observations` -- the observed envelope and its CSV file.
* :mod:`fitting.calibrate.model` -- the simulated envelope for given parameter values.
* :mod:`fitting.calibrate.fit` -- :func:`calibrate`, its result, and saving and loading that.

The method and the file format: ``docs/calibration.md``. A worked case:
:mod:`fitting.cases.quetzal1`.
"""

from .fit import CalibrationResult, calibrate, load_result, save_result
from .model import Setup, make_setup, predict, simulated_envelope
from .observations import (
    ObservationFileError,
    Observations,
    observations_csv_text,
    read_observations,
    write_observations,
)
from .parameters import PARAMETERS, Parameter, apply_parameters, parameter

__all__ = [
    "PARAMETERS",
    "CalibrationResult",
    "ObservationFileError",
    "Observations",
    "Parameter",
    "Setup",
    "apply_parameters",
    "calibrate",
    "load_result",
    "make_setup",
    "observations_csv_text",
    "parameter",
    "predict",
    "read_observations",
    "save_result",
    "simulated_envelope",
    "write_observations",
]
