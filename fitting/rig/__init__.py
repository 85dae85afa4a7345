"""A rod's table from test-rig recordings of its major loop: the recordings turned into loops
(:mod:`fitting.rig.recordings`) and the Preisach model, table and loop predictions fitted to them
(:mod:`fitting.rig.model`)."""

from .model import (
    AMPLITUDE_TOLERANCE,
    LoopModelFit,
    LoopPrediction,
    fit_loop_model,
    predict_loop,
    rig_table,
)
from .recordings import (
    MU0,
    OUTLIER_FACTOR,
    USST_RX_OHM,
    RigLoop,
    air_flux_factor,
    estimate_frequency,
    read_rig_csv,
    read_rig_recording,
    rig_loop,
    single_sample_outliers,
    usst_rx_ohm,
)

__all__ = [
    "AMPLITUDE_TOLERANCE",
    "MU0",
    "OUTLIER_FACTOR",
    "USST_RX_OHM",
    "LoopModelFit",
    "LoopPrediction",
    "RigLoop",
    "air_flux_factor",
    "estimate_frequency",
    "fit_loop_model",
    "predict_loop",
    "read_rig_csv",
    "read_rig_recording",
    "rig_loop",
    "rig_table",
    "single_sample_outliers",
    "usst_rx_ohm",
]
