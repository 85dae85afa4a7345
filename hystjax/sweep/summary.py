"""A sweep's summary statistics and its per-member CSV table.

Settling times in orbits, amplitudes in deg, rates in deg/s, as the keys say.
"""

from __future__ import annotations

import numpy as np

from ..fieldio import comment_lines
from .members import MEMBER_FIELDS
from .spec import SweepSpec, provenance

PERCENTILES = (5, 25, 50, 75, 95)


def _percentiles(values) -> dict:
    v = np.asarray(values, float)
    if v.size == 0:
        return {f"p{p}": None for p in PERCENTILES}
    # inf (never settled) sorts last: a percentile that falls on it is reported as null
    return {f"p{p}": float(np.percentile(v, p, method="lower")) for p in PERCENTILES}


def summarize(members: dict, spec: SweepSpec | None, *, manifest: dict | None = None) -> dict:
    """Statistics of a sweep: its settings and :func:`provenance` (from ``spec``, else the
    manifest's), fractions settled and inverted, percentiles (method "lower", so an unsettled inf
    member makes the upper ones null in JSON) of the settling times (orbits), final amplitudes and
    rates, health totals."""
    meta = manifest if spec is None else spec.manifest_key()
    origin = provenance(spec) if spec is not None else meta.get("provenance")
    n = int(np.asarray(members["member"]).size)
    st = np.asarray(members["settling_time_orbits"], float)
    rst = np.asarray(members["rate_settling_time_orbits"], float)
    inverted = np.asarray(members["inverted"], bool)
    bad = np.asarray(members["nonfinite"], bool)
    settled = np.isfinite(st)
    upright_settled = settled & ~inverted
    return {
        "preset": meta["preset"],
        "n": n,
        "orbits": meta["orbits"],
        "seed": meta["seed"],
        "metric": meta["metric"],
        "vary": meta["vary"],
        "angle_threshold_deg": meta["angle_threshold_deg"],
        "rate_threshold_deg_s": meta["rate_threshold_deg_s"],
        "provenance": origin,
        "fraction_settled": float(settled.mean()),
        "fraction_inverted": float(inverted.mean()),
        "fraction_upright_settled": float(upright_settled.mean()),
        "fraction_rate_settled": float(np.isfinite(rst).mean()),
        "settling_time_orbits": _percentiles(st),
        "settling_time_orbits_median_of_settled": float(np.median(st[settled]))
        if settled.any()
        else None,
        "rate_settling_time_orbits": _percentiles(rst),
        "final_amplitude_deg": _percentiles(members["final_amplitude_deg"]),
        "final_amplitude_about_captured_deg": _percentiles(
            members["final_amplitude_about_captured_deg"]
        ),
        "final_rate_deg_s": _percentiles(members["final_rate_deg_s"]),
        "health": {
            "members_nonfinite": int(bad.sum()),
            "members_with_overflow": int((np.asarray(members["overflow_count"]).sum(-1) > 0).sum()),
            "members_beyond_tip": int((np.asarray(members["beyond_tip_count"]).sum(-1) > 0).sum()),
            "deepest_stack": int(np.max(members["max_stack_depth"])),
        },
    }


_CSV_COLUMNS = (
    "member",
    "settling_time_orbits",
    "rate_settling_time_orbits",
    "final_amplitude_deg",
    "final_amplitude_about_captured_deg",
    "inverted",
    "final_rate_deg_s",
    "initial_off_vertical_deg",
    "initial_rate_deg_s",
    "rod_moment_scale",
    "epoch_offset_days",
    "nonfinite",
)


def members_csv(members: dict, comments: dict | None = None) -> str:
    """The scalar per-member results as CSV text: ``comments`` as ``# key: value`` lines
    (:func:`hystjax.fieldio.comment_lines`; the sweep writes its :func:`provenance`), then the
    header (name [unit]) and one row per member. Read it with ``comment="#"``."""
    cols = list(_CSV_COLUMNS)
    head = ",".join(f"{c} [{MEMBER_FIELDS[c][0]}]" for c in cols)
    cols_v = [np.asarray(members[c]) for c in cols]
    rows = []
    for k in range(cols_v[0].shape[0]):
        rows.append(",".join(_fmt(v[k]) for v in cols_v))
    return comment_lines(comments or {}) + head + "\n" + "".join(r + "\n" for r in rows)


def _fmt(x) -> str:
    if isinstance(x, (np.bool_, bool)):
        return "1" if x else "0"
    if isinstance(x, (np.integer, int)):
        return str(int(x))
    return repr(float(x))
