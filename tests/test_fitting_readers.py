"""fitting.readers: long CSV, WebPlotDigitizer CSV and raw rig recordings; cleaning; errors."""

import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED, shared_path

from fitting.readers import (
    B_SATURATION_MAX_G,
    Branch,
    LoopDataWarning,
    LoopFileError,
    classify_name,
    clean_branch,
    read_long_csv,
    read_wpd_csv,
)
from fitting.rig import (
    MU0,
    air_flux_factor,
    estimate_frequency,
    read_rig_csv,
    read_rig_recording,
    rig_loop,
)

A_PER_M_PER_OE = 1000.0 / (4.0 * math.pi)


def _write(tmp_path, text, name="loops.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _branch_points():
    """Two major branches and one ascending reversal curve of a tanh loop (Oe, G)."""
    h = np.linspace(-2.0, 2.0, 21)
    up = 10000.0 * np.tanh((h - 0.4) / 0.6)
    down = 10000.0 * np.tanh((h + 0.4) / 0.6)
    hr = np.linspace(-0.5, 2.0, 11)
    rev = np.interp(hr, h, up) + 0.5 * (np.interp(-0.5, h, down) - np.interp(-0.5, h, up)) * (
        1 - (hr + 0.5) / 2.5)
    return [("M+", "major-ascending", h, up), ("M-", "major-descending", h, down),
            ("r1", "ascending", hr, rev)]


def _long_csv(curves, header="curve,kind,H,B", units_line="# units: H=Oe, B=G",
              h_scale=1.0, b_scale=1.0):
    lines = ([units_line] if units_line else []) + [header]
    for name, kind, h, b in curves:
        lines += [f"{name},{kind},{float(x * h_scale)!r},{float(y * b_scale)!r}" for x, y in zip(h, b)]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------- long CSV


def test_long_csv_round_trip_with_units_from_header(tmp_path):
    curves = _branch_points()
    # file in A/m and kG
    text = _long_csv(curves, units_line="# units: H=A/m, B=kG", h_scale=A_PER_M_PER_OE,
                     b_scale=1e-3)
    ls = read_long_csv(_write(tmp_path, text))
    assert [b.kind for b in ls.branches] == ["major-ascending", "major-descending", "ascending"]
    for (name, kind, h, b), got in zip(curves, ls.branches):
        assert got.name == name and got.kind == kind
        np.testing.assert_allclose(got.h_oe, h if kind in ("major-ascending", "ascending")
                                   else h[::-1], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got.b_g, b if kind != "major-descending" else b[::-1],
                                   rtol=1e-12)
    assert ls.major_ascending().name == "M+" and ls.major_descending().name == "M-"
    assert [b.name for b in ls.ascending()] == ["r1"] and ls.descending() == ()
    assert ls.report.n_dropped == 0
    assert str(ls.report).splitlines() == ["M+ (major-ascending): kept 21 of 21",
                                           "M- (major-descending): kept 21 of 21",
                                           "r1 (ascending): kept 11 of 11"]


def test_unit_conversions_by_hand(tmp_path):
    # 1 Oe = 1000/(4 pi) A/m = 79.5775 A/m; 1 kG = 1000 G; 1 T = 10000 G
    text = ("curve,kind,H,B\n" "c,major-ascending,-79.5774715459,-1\n"
            "c,major-ascending,0,0\n" "c,major-ascending,159.154943092,2\n")
    p = _write(tmp_path, text)
    br = read_long_csv(p, h_unit="A/m", b_unit="T").major_ascending()
    np.testing.assert_allclose(br.h_oe, [-1.0, 0.0, 2.0], rtol=1e-10)
    np.testing.assert_allclose(br.b_g, [-1e4, 0.0, 2e4])
    br = read_long_csv(p, h_unit="Oe", b_unit="kG").major_ascending()
    np.testing.assert_allclose(br.h_oe, [-79.5774715459, 0.0, 159.154943092])
    np.testing.assert_allclose(br.b_g, [-1e3, 0.0, 2e3])


def test_cleaning_shuffled_duplicated_noisy_is_deterministic_and_reported(tmp_path):
    rng = np.random.default_rng(0)
    curves = _branch_points()
    rows = []
    for name, kind, h, b in curves:
        b = b + rng.normal(0.0, 20.0, b.shape)  # noise, 0.1 % of the range: kept
        pts = list(zip(h, b))
        pts += pts[3:5]  # exact duplicates
        pts.append((float("nan"), 1.0))
        if kind == "major-ascending":
            pts.append((0.05, 9000.0))  # a wild point, far above the branch
        rows += [(name, kind, x, y) for x, y in pts]
    order = rng.permutation(len(rows))
    text = "# units: H=Oe, B=G\ncurve,kind,H,B\n" + "".join(
        f"{rows[i][0]},{rows[i][1]},{float(rows[i][2])!r},{float(rows[i][3])!r}\n" for i in order)
    p = _write(tmp_path, text)
    a, b = read_long_csv(p), read_long_csv(p)
    assert str(a.report) == str(b.report)
    for x, y in zip(a.branches, b.branches):
        np.testing.assert_array_equal(x.h_oe, y.h_oe)
        np.testing.assert_array_equal(x.b_g, y.b_g)
    rep = {c.name: c for c in a.report.curves}
    reasons = sorted(d.reason.split(":")[0] for d in rep["M+"].dropped)
    assert reasons == ["duplicate", "duplicate", "non-finite", "non-monotonic"]
    assert rep["M+"].kept == 21 and rep["M-"].kept == 21 and rep["r1"].kept == 11
    wild = next(d for d in rep["M+"].dropped if d.reason.startswith("non-monotonic"))
    assert (wild.h, wild.b) == (0.05, 9000.0)
    # the reported row is the file's line holding the wild point
    assert p.read_text().splitlines()[wild.row - 1].endswith(",0.05,9000.0")
    for br in a.branches:
        step = np.diff(br.h_oe) if br.kind in ("major-ascending", "ascending") else -np.diff(br.h_oe)
        assert np.all(step > 0)
    line = str(a.report).splitlines()[0]
    assert line.startswith("M+ (major-ascending): kept 21 of 25; dropped ")
    assert "1 non-monotonic" in line and "2 duplicate" in line


def test_clean_branch_descending_order_and_tolerance():
    h = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    b = np.array([0.0, 10.0, 19.0, 18.5, 40.0])  # a dip of 0.5 G: 1.25 % of the range
    br, rep = clean_branch("d", "descending", h, b, b_tol=0.02)
    np.testing.assert_array_equal(br.h_oe, h[::-1])
    assert rep.kept == 5
    br, rep = clean_branch("d", "descending", h, b, b_tol=0.001)
    assert rep.kept == 4 and rep.dropped[0].reason.startswith("non-monotonic")
    with pytest.raises(LoopFileError, match="curve 'd' has 2 usable points"):
        clean_branch("d", "ascending", [0, 1, np.nan], [0, 1, 2])
    with pytest.raises(ValueError, match="unknown kind"):
        Branch("x", "sideways", h, b)


@pytest.mark.parametrize("text, h_unit, match", [
    ("", None, "empty file"),
    ("# only a comment\n", None, "empty file"),
    ("# units: H=Oe, B=G\ncurve,kind,H,B\n", None, "no data rows"),
    ("# units: H=Oe, B=G\ncurve,kind,H\nc,ascending,1\n", None, "line 2: missing column 'B'"),
    ("# units: H=Oe, B=G\ncurve,kind,H,B\nc,sideways,1,2\n", None, "line 3: unknown kind"),
    ("# units: H=Oe, B=G\ncurve,kind,H,B\nc,ascending,1,2\nc,ascending,x1,3\n", None,
     "line 4, column H: non-numeric cell 'x1'"),
    ("# units: H=Oe, B=G\ncurve,kind,H,B\nc,ascending,1,2\nc,ascending,2,3\n", None,
     "curve 'c' has 2 usable points"),
    ("# units: H=Oe, B=G\ncurve,kind,H,B\nc,ascending,1,2\nc,descending,2,3\n", None,
     "line 4: curve 'c' is descending here but ascending earlier"),
    ("# units: H=Oe, B=G\ncurve,kind,H,B\nc,ascending,1,2\n", "A/m",
     "line 1: unit conflict: the file says H=Oe but h_unit='A/m'"),
    ("curve,kind,H,B\nc,ascending,1,2\n", None, "units of H not given"),
    ("# units: H=mT, B=G\ncurve,kind,H,B\nc,ascending,1,2\nc,ascending,2,3\nc,ascending,3,4\n",
     None, "unknown H unit 'mT'"),
    ("# units: H=Oe, B=G\ncurve,kind,H,B\n" + "".join(
        f"{c},major-ascending,{x},{x}\n" for c in "ab" for x in range(3)), None,
     "curves 'a' and 'b' are both major-ascending"),
])
def test_long_csv_errors(tmp_path, text, h_unit, match):
    p = _write(tmp_path, text, "bad.csv")
    with pytest.raises(LoopFileError, match=match) as err:
        read_long_csv(p, h_unit=h_unit)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(str(p))


def test_a_cycle_keeps_its_time_order_from_its_smallest_field(tmp_path):
    """A steady loop is not sorted: its points stay in time order, the period starting at its
    first point of smallest H (rows follow their points), with non-finite points and
    consecutive duplicates dropped and reported."""
    phase = np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False) + 1.0  # starts mid-period
    h = -0.1 * np.cos(phase)
    b = -2000.0 * np.cos(phase - 0.5)
    h, b = np.insert(h, 3, np.nan), np.insert(b, 3, 0.0)
    h, b = np.insert(h, 6, h[5]), np.insert(b, 6, b[5])
    path = _write(tmp_path, _long_csv([*_branch_points(), ("c1", "cycle", h, b)]))
    loops = read_long_csv(path)
    (cycle,) = loops.cycles()
    finite = np.isfinite(h) & (np.arange(h.size) != 6)
    start = int(np.argmin(np.where(finite, h, np.inf)))
    order = [i for i in np.r_[start:h.size, 0:start] if finite[i]]
    np.testing.assert_array_equal(cycle.h_oe, h[order])
    np.testing.assert_array_equal(cycle.b_g, b[order])
    report = next(c for c in loops.report.curves if c.name == "c1")
    assert (report.n_in, report.kept) == (14, 12)
    first = 3 + 21 + 21 + 11  # the cycle's first line: after the units, header and branches
    assert [d.row for d in report.dropped] == [first + 3, first + 6]
    assert [d.reason.split(":")[0] for d in report.dropped] == ["non-finite", "duplicate"]
    assert loops.branches[-1].kind == "cycle"  # after the branches, in KINDS order


def test_a_cycle_whose_field_turns_back_is_refused_in_one_line(tmp_path):
    h = np.r_[np.linspace(-0.1, 0.1, 6), np.linspace(0.08, 0.0, 3), np.linspace(0.05, -0.08, 4)]
    b = 1e4 * h
    path = _write(tmp_path, _long_csv([*_branch_points(), ("c2", "cycle", h, b)]))
    with pytest.raises(LoopFileError) as err:
        read_long_csv(path)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(str(path))
    assert "curve 'c2' (cycle): H turns back at row 64" in msg


def test_missing_file_is_a_loop_file_error(tmp_path):
    with pytest.raises(LoopFileError, match="cannot read"):
        read_long_csv(tmp_path / "nope.csv", h_unit="Oe", b_unit="G")


# ---------------------------------------------------------------------------- WebPlotDigitizer


@pytest.mark.parametrize("name, kind", [
    ("major ascending", "major-ascending"), ("Major-Descending", "major-descending"),
    ("MAJOR_ASC", "major-ascending"), ("ascending 3", "ascending"),
    ("descending minor 1", "descending"), ("reversal curve desc 2", "descending"),
    ("Dataset 1", None), ("ascending descending", None), ("major minor ascending", None),
    ("ascend", None), ("cycle 0.1 Oe", "cycle"), ("major cycle", None),
    ("ascending cycle", "ascending"),
])
def test_classify_name(name, kind):
    assert classify_name(name) == kind


def _wpd_text(datasets):
    n = max(len(h) for _, h, _ in datasets)
    rows = [",".join(f"{name}," for name, _, _ in datasets), ",".join("X,Y" for _ in datasets)]
    for i in range(n):
        rows.append(",".join(f"{float(h[i])!r},{float(b[i])!r}" if i < len(h) else "," for _, h, b in datasets))
    return "\n".join(rows) + "\n"


def test_wpd_round_trip_units_and_ragged_columns(tmp_path):
    curves = _branch_points()
    rng = np.random.default_rng(1)
    datasets = []
    for (name, kind, h, b), label in zip(curves, ["major ascending", "Major-descending",
                                                  "ascending 3"]):
        perm = rng.permutation(len(h))  # digitized points come unsorted
        datasets.append((label, h[perm] * A_PER_M_PER_OE, b[perm] * 1e-4))
    p = _write(tmp_path, _wpd_text(datasets), "wpd.csv")
    ls = read_wpd_csv(p, h_unit="A/m", b_unit="T")
    assert [(b.name, b.kind) for b in ls.branches] == [
        ("major ascending", "major-ascending"), ("Major-descending", "major-descending"),
        ("ascending 3", "ascending")]
    for (name, kind, h, b), got in zip(curves, ls.branches):
        sl = slice(None) if kind != "major-descending" else slice(None, None, -1)
        np.testing.assert_allclose(got.h_oe, h[sl], atol=1e-12)
        np.testing.assert_allclose(got.b_g, b[sl], rtol=1e-12, atol=1e-9)
    assert ls.report.curves[2].n_in == 11  # the short dataset's blank cells are not points


@pytest.mark.parametrize("text, match", [
    ("", "empty file"),
    ("major ascending,\nX,Z\n1,2\n", "row 2, columns 1-2: expected 'X,Y'"),
    ("major ascending,,Dataset 2,\nX,Y,X,Y\n1,2,1,2\n2,3,2,3\n3,4,3,4\n",
     "row 1, column 3: cannot tell the kind of dataset 'Dataset 2'"),
    ("major ascending,\nX,Y\n1,2\n2,oops\n3,4\n", "row 4, dataset 'major ascending': non-numeric"),
    ("major ascending,\nX,Y\n1,2\n2,\n3,4\n", "row 4, dataset 'major ascending': X given but Y"),
    ("major ascending,,ascending 1,\nX,Y,X,Y\n1,2,1,2\n2,3,2,3\n3,4,,\n",
     "dataset 'ascending 1' has 2 points"),
])
def test_wpd_errors(tmp_path, text, match):
    p = _write(tmp_path, text, "wpd.csv")
    with pytest.raises(LoopFileError, match=match) as err:
        read_wpd_csv(p, h_unit="Oe", b_unit="G")
    assert "\n" not in str(err.value) and str(p) in str(err.value)


# ---------------------------------------------------------------------------- rig, synthetic

N_TURNS, RX, N2, R = 1.0e4, 456.0, 2929.0, 0.5e-3


def _synthetic(f=10.3, cycles=5.7, dt=2e-4, h_amp=80.0, b_amp=0.5, lag=0.3, v2_offset=3e-3,
               noise=0.0, seed=0):
    """An elliptical loop B = b_amp sin(w t - lag) under H = h_amp sin(w t), as the scope sees
    it: V1 = Rx H / n + offset, V2 = -N2 A dB/dt + offset (+ noise)."""
    t = np.arange(0.0, cycles / f, dt) - 0.123
    w = 2 * math.pi * f
    v1 = RX * h_amp * np.sin(w * t) / N_TURNS + 0.05
    v2 = -N2 * math.pi * R**2 * b_amp * w * np.cos(w * t - lag) + v2_offset
    v2 = v2 + noise * np.random.default_rng(seed).normal(size=t.shape)
    return t, v1, v2


def test_rig_loop_matches_an_analytic_ellipse():
    h_amp, b_amp, lag = 80.0, 0.5, 0.3
    loop = rig_loop(*_synthetic(h_amp=h_amp, b_amp=b_amp, lag=lag, noise=2e-3), rx_ohm=RX)
    h_oe, b_g = h_amp / A_PER_M_PER_OE, b_amp * 1e4
    assert loop.frequency_hz == pytest.approx(10.3, rel=1e-4)
    assert loop.n_cycles == 5 and loop.pickup_sign == -1
    assert loop.h_amplitude_oe == pytest.approx(h_oe, rel=5e-3)
    assert loop.coercivity_oe == pytest.approx(h_oe * math.sin(lag), rel=1e-2)
    assert loop.remanence_g == pytest.approx(b_g * math.sin(lag), rel=1e-2)
    assert loop.area_g_oe == pytest.approx(math.pi * h_oe * b_g * math.sin(lag), rel=1e-2)
    assert loop.closure < 0.01
    ha, _ = loop.ascending_branch
    hd, _ = loop.descending_branch
    assert ha[0] == pytest.approx(-h_oe, rel=1e-2) and ha[-1] == pytest.approx(h_oe, rel=1e-2)
    assert hd[0] == pytest.approx(h_oe, rel=1e-2) and hd[-1] == pytest.approx(-h_oe, rel=1e-2)
    ls = loop.loopset()
    assert ls.major_ascending().kind == "major-ascending"
    assert np.all(np.diff(ls.major_ascending().h_oe) > 0)


def test_rig_offsets_and_drift_are_removed_and_sign_and_air_flux_options():
    t, v1, v2 = _synthetic(v2_offset=0.0)
    clean = rig_loop(t, v1, v2, rx_ohm=RX)
    span = np.ptp(clean.b_g)
    # constant offsets on both channels (a 4 % V2 offset integrates to 30 x the loop's B range
    # over the record) leave the loop as it was
    shifted = rig_loop(t, v1 - 0.3, v2 + 3e-3, rx_ohm=RX)
    assert np.abs(shifted.b_g - clean.b_g).max() < 0.01 * span
    np.testing.assert_allclose(shifted.h_oe, clean.h_oe, atol=1e-9)
    # the V2 mean removal alone does it (without the detrend that would also catch a constant)
    alone = rig_loop(t, v1, v2 + 3e-3, rx_ohm=RX, detrend=False)
    assert np.abs(alone.b_g - clean.b_g).max() < 0.01 * span
    # a drifting V2 offset (a ramp of 5 % of the V2 amplitude): the loop moves by under 2 %
    drift = rig_loop(t, v1, v2 + 4e-3 * (t - t[0]) / (t[-1] - t[0]), rx_ohm=RX)
    assert np.abs(drift.b_g - clean.b_g).max() < 0.02 * span
    assert drift.closure < 0.01
    forced = rig_loop(t, v1, v2, rx_ohm=RX, pickup_sign=1)
    assert forced.pickup_sign == 1 and forced.area_g_oe == pytest.approx(-clean.area_g_oe)
    # air_flux=1 subtracts mu0 H, i.e. H in Oe from B in G
    air = rig_loop(t, v1, v2, rx_ohm=RX, air_flux=1.0)
    np.testing.assert_allclose(air.b_g, clean.b_g - clean.h_oe, atol=1e-9)
    # and a no-rod loop B = k mu0 H gives back k
    no_rod = rig_loop(*_synthetic(b_amp=37.0 * MU0 * 80.0, lag=0.0), rx_ohm=RX)
    assert air_flux_factor(no_rod) == pytest.approx(37.0, rel=1e-3)


@pytest.mark.parametrize("cycles", [1.01, 5.7])
def test_frequency_estimate_on_short_records(cycles):
    # one cycle is too few for FFT bins (1 / record length = 10 Hz here); the sine fit is exact
    t, v1, _ = _synthetic(cycles=cycles)
    v1 = v1 + 1e-3 * np.random.default_rng(2).normal(size=t.shape)
    assert estimate_frequency(t, v1) == pytest.approx(10.3, rel=1e-4)
    loop = rig_loop(*_synthetic(cycles=cycles), rx_ohm=RX)
    assert loop.n_cycles == int(cycles)


def test_rig_file_errors(tmp_path):
    t, v1, v2 = _synthetic()
    body = "".join(f"{a:.6E},{b:+.6E},{c:+.6E}\n" for a, b, c in zip(t, v1, v2))
    good = _write(tmp_path, "x-axis,1,2\nsecond,Volt,Volt\n" + body, "scope_1.csv")
    loop = read_rig_csv(good, rx_ohm=RX)
    assert loop.frequency_hz == pytest.approx(10.3, rel=1e-4)
    bad = _write(tmp_path, "time,1,2\nsecond,Volt,Volt\n" + body, "h.csv")
    with pytest.raises(LoopFileError, match="line 1: wrong header"):
        read_rig_recording(bad)
    short = _write(tmp_path, "x-axis,1,2\nsecond,Volt,Volt\n" + "".join(body.splitlines(True)[:400]),
                   "s.csv")
    with pytest.raises(LoopFileError, match="too short to contain a whole cycle"):
        read_rig_csv(short, rx_ohm=RX)
    with pytest.raises(LoopFileError, match="Rx of folder"):
        read_rig_csv(good)
    trunc = _write(tmp_path, "x-axis,1,2\nsecond,Volt,Volt\n" + body + "1.0,,\n2.0,,\n", "t.csv")
    assert len(read_rig_recording(trunc)[0]) == len(t)
    gap = _write(tmp_path, "x-axis,1,2\nsecond,Volt,Volt\n1,,\n" + body, "g.csv")
    with pytest.raises(LoopFileError, match="numbers after the blank row at line 3"):
        read_rig_recording(gap)
    nonnum = _write(tmp_path, "x-axis,1,2\nsecond,Volt,Volt\n1,2,3\n2,x,3\n", "n.csv")
    with pytest.raises(LoopFileError, match="line 4: non-numeric cell 'x'"):
        read_rig_recording(nonnum)


# ---------------------------------------------------------------------------- rig, real data
# Measured on the USST-RADSAT recordings (../shared/data/usst-rod-loops), defaults n = 1e4 /m,
# N2 = 2929, r = 0.5 mm, pickup_sign="auto", air_flux=0:
#   data-2021-11-27/scope_101 (rod, 10 Hz, Rx 45.9): f 9.9996 Hz, 5 cycles, pickup sign -1
#     (the readme's formula; Initial_Data and 2021-11-26 need +1: wired the other way),
#     H amplitude 2.990 Oe (238 A/m), B peak-to-peak 9677 G, Hc 0.134 Oe, Br 178 G,
#     area (loop integral of H dB) 1593 G Oe, closure 3e-4.
#   data-2021-11-26/scope_1 (rod, 10 Hz, Rx 178.2): H amplitude 1.761 Oe, Bpp 5963 G,
#     Hc 0.690 Oe, Br 1278 G, area 6636 G Oe, closure 2.7e-3.
#   Initial_Data/scope_17 (no rod, 10 Hz, Rx 456): f 10.0002 Hz, 10 cycles, H amplitude
#     0.897 Oe, B amplitude 125 G, Hc 0.43 Oe, Br 54 G, area 162 G Oe, closure 8e-3.
#     Its B is 118 mu0 H, not mu0 H: the pickup coil is wound around the generator coil (rig
#     readme), so it encloses about 118 pi (0.5 mm)^2, an effective radius of 5.4 mm; and the
#     loop is not thin (Hc/H_amp = 0.47: a ~28 degree lag between the channels in that
#     set-up, seen equally on the rod runs of Initial_Data and 2021-11-26).

RIG = ("data", "usst-rod-loops")


def _by_hand_h_amplitude_oe(path, rx):
    _, v1, _ = read_rig_recording(path)
    return 0.5 * np.ptp(v1) * N_TURNS / rx / A_PER_M_PER_OE


@pytest.mark.parametrize("folder, file, rx", [("data-2021-11-27", "scope_101.csv", 45.9),
                                              ("data-2021-11-26", "scope_1.csv", 178.2)])
def test_real_rod_runs(folder, file, rx):
    path = shared_path(*RIG, folder, file)
    loop = read_rig_csv(path)
    assert loop.frequency_hz == pytest.approx(10.0, rel=1e-3)
    assert loop.n_cycles == 5
    assert loop.closure < 0.01  # the folded cycle closes after drift removal
    # H amplitude by hand from the raw V1 extremes (noise makes those a few % larger)
    assert loop.h_amplitude_oe == pytest.approx(_by_hand_h_amplitude_oe(path, rx), rel=0.04)
    assert loop.coercivity_oe > 0.02 * loop.h_amplitude_oe
    assert loop.remanence_g > 0.01 * np.ptp(loop.b_g)
    assert loop.area_g_oe > 0
    # a soft rod: far more flux than air (mu0 H in G is H in Oe)
    assert np.ptp(loop.b_g) > 1000 * np.ptp(loop.h_oe)
    ls = loop.loopset()
    assert len(ls.branches) == 2 and len(str(ls.report).splitlines()) == 2


def test_real_no_rod_run_is_air_flux():
    rod = read_rig_csv(shared_path(*RIG, "Initial_Data", "scope_1.csv"))
    air = read_rig_csv(shared_path(*RIG, "Initial_Data", "scope_17.csv"))
    assert air.n_cycles == 10 and air.closure < 0.02
    # same drive, an order of magnitude less flux without the rod
    assert air.h_amplitude_oe == pytest.approx(rod.h_amplitude_oe, rel=0.02)
    assert np.ptp(air.b_g) < 0.12 * np.ptp(rod.b_g)
    # B = k mu0 H with k ~ 118 (pickup area ~118 times pi r^2, see the comment above)
    k = air_flux_factor(air)
    assert 60 < k < 250
    # removing the in-phase air flux leaves less than half of the no-rod B
    rest = read_rig_csv(shared_path(*RIG, "Initial_Data", "scope_17.csv"), air_flux=k)
    assert np.ptp(rest.b_g) < 0.7 * np.ptp(air.b_g)


def test_real_truncated_recording_is_too_short():
    # Initial_Data/scope_7 stops after 0.833 s of a 1 Hz drive (blank cells to the end)
    path = shared_path(*RIG, "Initial_Data", "scope_7.csv")
    with pytest.raises(LoopFileError, match="too short to contain a whole cycle"):
        read_rig_csv(path)


# ---------------------------------------------------------------------------------------------
# rig: corrupted recordings (a cut number, swapped channels)


def _scope_file(path, t, v1, v2):
    path.write_text("x-axis,1,2\nsecond,Volt,Volt\n"
                    + "".join(f"{a:+.6E},{b:+.6E},{c:+.6E}\n" for a, b, c in zip(t, v1, v2)))
    return path


def _variant(src, dst, edit):
    """Copy the recording ``src`` to ``dst`` with ``edit(rows)`` applied to its data rows (lists of
    the three cells)."""
    lines = Path(src).read_text().splitlines()
    rows = edit([line.split(",") for line in lines[2:]])
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text("\n".join(lines[:2] + [",".join(r) for r in rows]) + "\n")
    return dst


def _cut_last_ch2(rows):
    """The last row's CH2 cell loses its exponent, '-5.0E-03' -> '-5.0' (a truncated export)."""
    assert re.search(r"E-0[1-9]$", rows[-1][2])
    rows[-1][2] = re.sub(r"E[+-]\d+$", "", rows[-1][2])
    return rows


def _swap(rows):
    return [[r[0], r[2], r[1]] for r in rows]


def _recordings(tmp_path):
    """(name, recording, Rx): a synthetic one made here, and the real scope_153 when ../shared
    is there."""
    out = [("synthetic", _scope_file(tmp_path / "synthetic.csv", *_synthetic(noise=2e-3)), RX)]
    path = SHARED.joinpath(*RIG, "data-2021-11-29", "scope_153.csv")
    if path.exists():
        out.append(("real", path, 9.9))
    return out


def test_rig_cut_last_row_is_dropped_with_a_warning(tmp_path):
    """A last row cut from millivolts to volts: dropped, with a warning naming the line; the loop
    is the one of the recording without that row (the file with the row deleted)."""
    for name, src, rx in _recordings(tmp_path):
        n_lines = len(Path(src).read_text().splitlines())
        cut = _variant(src, tmp_path / name / "cut.csv", _cut_last_ch2)
        deleted = _variant(src, tmp_path / name / "deleted.csv", lambda rows: rows[:-1])
        with pytest.warns(LoopDataWarning, match=rf"cut\.csv: line {n_lines}, CH2: .* row dropped"):
            got = read_rig_csv(cut, rx_ohm=rx)
        want = read_rig_csv(deleted, rx_ohm=rx)
        np.testing.assert_allclose(got.b_g, want.b_g, rtol=0, atol=1e-9 * np.ptp(want.b_g))
        np.testing.assert_allclose(got.h_oe, want.h_oe, rtol=0, atol=1e-12)


def test_rig_interior_spike_is_bridged_and_many_are_refused(tmp_path):
    src = _scope_file(tmp_path / "clean.csv", *_synthetic(noise=2e-3))
    _, v1, v2 = read_rig_recording(src)
    i = 300

    def spike(rows):
        rows[i][2] = "3.7"
        return rows

    with pytest.warns(LoopDataWarning, match=rf"line {i + 3}, CH2: 3.7 V .* replaced by the line"):
        _, w1, w2 = read_rig_recording(_variant(src, tmp_path / "spike.csv", spike))
    assert w2[i] == pytest.approx(0.5 * (v2[i - 1] + v2[i + 1]), abs=1e-12)
    np.testing.assert_array_equal(np.delete(w2, i), np.delete(v2, i))
    np.testing.assert_array_equal(w1, v1)

    def many(rows):
        for k in range(10, len(rows) - 10, 40):  # 2.5 % of the samples
            rows[k][2] = "3.7"
        return rows

    with pytest.raises(LoopFileError, match=r"many\.csv: CH2: \d+ single-sample outliers"):
        read_rig_recording(_variant(src, tmp_path / "many.csv", many))


def test_rig_swapped_channels_are_refused(tmp_path):
    """CH1 and CH2 swapped under an unchanged header: the pickup EMF read as the drive gives a
    B swing of tens of tesla, beyond any soft magnetic material's saturation."""
    for name, src, rx in _recordings(tmp_path):
        swapped = _variant(src, tmp_path / name / "swapped.csv", _swap)
        with pytest.raises(LoopFileError, match=r"swapped\.csv: B swings by .*\(2\.45 T.*swapped") as err:
            read_rig_csv(swapped, rx_ohm=rx)
        assert "\n" not in str(err.value)


@pytest.mark.parametrize("channel, words", [(1, "CH1 is constant at 0.05 V (the drive"),
                                             (2, "CH2 is constant at 0 V (the pickup EMF")])
def test_rig_constant_channel_is_refused(channel, words):
    t, v1, v2 = _synthetic()
    v1, v2 = (np.full_like(v1, 0.05), v2) if channel == 1 else (v1, np.zeros_like(v2))
    with pytest.raises(LoopFileError, match=re.escape(f"scope.csv: {words}")):
        rig_loop(t, v1, v2, rx_ohm=RX, source="scope.csv")


def test_real_recordings_have_no_outliers_and_a_plausible_swing():
    """None of the USST-RADSAT recordings has a sample the outlier test flags (the highest score
    there is 11, against the threshold of 50), and none swings beyond saturation."""
    folder = shared_path(*RIG)
    n = 0
    with warnings.catch_warnings():
        warnings.simplefilter("error", LoopDataWarning)
        for path in sorted(folder.glob("*/scope_*.csv")):
            try:
                loop = read_rig_csv(path)
            except LoopFileError as exc:
                assert "too short" in str(exc)
                continue
            assert 0.5 * np.ptp(loop.b_g) < 0.5 * B_SATURATION_MAX_G
            n += 1
    assert n > 80
