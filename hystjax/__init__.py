"""hystjax: a differentiable JAX simulator of satellite attitude motion damped by magnetic
hysteresis rods, built on the curve-tracing model of General Electric's HYSTOR subroutine (1964).

Units: the hysteresis model works in oersted (H) and gauss (B); see :mod:`hystjax.units`.
"""

from . import attitude, design, geomag, orbit, overrides, presets, rodmodel, simulator, units
from .curves import (
    CurvesFile,
    CurvesFileError,
    ReferenceCurves,
    check_curves,
    curve_end_abscissae,
    load_curves,
    read_curves_file,
    save_curves,
)
from .flatley_henretty import FlatleyHenretty
from .hysteresis import (
    DEFAULT_CAPACITY,
    RodState,
    curve_flux_density,
    init_rod,
    peek_flux_density,
    update_rod,
)
from .jiles_atherton import JilesAtherton
from .preisach import Preisach
from .modelfile import ModelFile, ModelFileError, read_model_file, save_model_file
from .orbit import Orbit
from .simulator import SimConfig, SimParams, SimState, Spacecraft, initial_state, observe, simulate, step
from .tracing import TraceResult, health_messages, initial_increment_of, trace, trace_from, warn_health

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_CAPACITY",
    "FlatleyHenretty",
    "JilesAtherton",
    "Preisach",
    "ModelFile",
    "ModelFileError",
    "Orbit",
    "SimConfig",
    "SimParams",
    "SimState",
    "Spacecraft",
    "attitude",
    "design",
    "geomag",
    "initial_state",
    "observe",
    "orbit",
    "overrides",
    "presets",
    "read_model_file",
    "rodmodel",
    "save_model_file",
    "simulate",
    "simulator",
    "step",
    "CurvesFile",
    "CurvesFileError",
    "ReferenceCurves",
    "RodState",
    "TraceResult",
    "check_curves",
    "curve_end_abscissae",
    "curve_flux_density",
    "health_messages",
    "init_rod",
    "initial_increment_of",
    "load_curves",
    "peek_flux_density",
    "read_curves_file",
    "save_curves",
    "trace",
    "trace_from",
    "units",
    "update_rod",
    "warn_health",
]
