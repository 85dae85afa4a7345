"""Monte-Carlo sweeps: many releases of one satellite, vmapped in chunks, sharded over every
device, reduced on the fly, written chunk by chunk so an interrupted sweep can be resumed.

    from hystjax import sweep
    spec = sweep.SweepSpec("nwl", n=1000, orbits=30, seed=1,
                           vary={"attitude": "so3", "rates_deg_s": "normal(0, 0.02)"})
    result = sweep.run_sweep(spec, "out/sweep")
    result.members["settling_time_orbits"], result.summary["fraction_inverted"]

Modules: ``distributions`` (the ``vary`` grammar), ``settling`` (the settling test), ``spec``
(settings, provenance, the shared setup), ``members`` (one member's draws and run), ``sharding``
(a batch across devices), ``store`` (chunks, files, resume), ``summary`` (statistics, CSV),
``plots``. What is drawn, computed and written: docs/sweep.md.
"""

from .distributions import (
    FIELDS,
    AttitudeDist,
    Dist,
    parse_dist,
    parse_vary,
    sample_so3,
    sample_vertical,
)
from .members import (
    DRAW_BLOCK,
    MEMBER_FIELDS,
    Draws,
    draw,
    member_initial_state,
    member_params,
    off_vertical_deg,
    simulate_member,
)
from .plots import RATE_LOG_AXIS_SPAN, nearer_vertical_envelope_deg, plot_sweep, sweep_figures
from .settling import SettleCarry, settle_init, settle_update, settling_time
from .sharding import device_mesh, padded_size, run_members
from .spec import (
    DEFAULT_ANGLE_THRESHOLD_DEG,
    FORMAT_TAG,
    MAGNET_THRESHOLD_A_M2,
    Base,
    Setup,
    SweepSpec,
    default_metric,
    prepare,
    provenance,
)
from .store import SweepResult, chunk_ranges, load_manifest, load_sweep, run_sweep
from .summary import PERCENTILES, members_csv, summarize

__all__ = [
    "DEFAULT_ANGLE_THRESHOLD_DEG",
    "DRAW_BLOCK",
    "FIELDS",
    "FORMAT_TAG",
    "MAGNET_THRESHOLD_A_M2",
    "MEMBER_FIELDS",
    "PERCENTILES",
    "RATE_LOG_AXIS_SPAN",
    "AttitudeDist",
    "Base",
    "Dist",
    "Draws",
    "SettleCarry",
    "Setup",
    "SweepResult",
    "SweepSpec",
    "chunk_ranges",
    "default_metric",
    "device_mesh",
    "draw",
    "load_manifest",
    "load_sweep",
    "member_initial_state",
    "member_params",
    "members_csv",
    "nearer_vertical_envelope_deg",
    "off_vertical_deg",
    "padded_size",
    "parse_dist",
    "parse_vary",
    "plot_sweep",
    "prepare",
    "provenance",
    "run_members",
    "run_sweep",
    "sample_so3",
    "sample_vertical",
    "settle_init",
    "settle_update",
    "settling_time",
    "simulate_member",
    "summarize",
    "sweep_figures",
]
