"""`hystjax fit`: data files in, the GE 1964 table out, with residuals, a plot and one-line errors."""

from pathlib import Path

import numpy as np
import pytest
from analytic_loop import AnalyticLoop

import fitting
import hystjax
from fitting import ge1964
from fitting.readers import read_long_csv
from hystjax.cli import main

H_TIP, B_TIP, D_M = 0.5924, 9200.0, 1.5e-5
LOOP = AnalyticLoop()
LEVELS = np.linspace(-B_TIP, 0.9 * B_TIP, 10)[[2, 4, 6, 8]]


def ring_data():
    """Ring-sample branches (H_i = H_e - D_M B) of the analytic loop, as the report's data."""
    h = np.linspace(-H_TIP, H_TIP, 120)
    branches = [("M+", "major-ascending", h - D_M * LOOP.b_up(h), LOOP.b_up(h))]
    for i, level in enumerate(LEVELS):
        h_rev = LOOP.h_on_descending(level)
        h = np.linspace(h_rev, H_TIP, 80)
        b = LOOP.forc(h_rev, h)
        branches.append((f"A{i + 1}", "ascending", h - D_M * b, b))
    return branches


def write_long(path, branches, *, unit_line="# units: H=Oe, B=G", shuffle=True):
    rows = [(n, k, hh, bb) for n, k, h, b in branches for hh, bb in zip(h, b)]
    if shuffle:  # digitized points come in any order
        rows = [rows[i] for i in np.random.default_rng(0).permutation(len(rows))]
    text = unit_line + "\ncurve,kind,H,B\n" + "".join(f"{n},{k},{float(h)!r},{float(b)!r}\n" for n, k, h, b in rows)
    path.write_text(text)
    return path


def test_fit_command_writes_the_pipeline_table(tmp_path, capsys):
    data = write_long(tmp_path / "ring.csv", ring_data())
    out, png = tmp_path / "curves.json", tmp_path / "fit.png"
    rc = main(["fit", str(data), "--out", str(out), "--demag", "1.5e-5", "--plot", str(png)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    doc = hystjax.read_curves_file(out)
    branches = ring_data()
    direct = ge1964.build_table((branches[0][2], branches[0][3]), [(b[2], b[3]) for b in branches[1:]],
                                h_tip_oe=H_TIP - D_M * B_TIP, b_tip_g=B_TIP, d_m=D_M)
    np.testing.assert_allclose(doc.curves.coefficients, direct.coefficients, rtol=1e-7, atol=1e-6)
    assert float(doc.curves.h_tip) == pytest.approx(H_TIP, abs=1e-9)
    assert "demagnetization: H_e = H_i + 1.5e-05" in doc.provenance and "ring.csv" in doc.provenance
    assert "RMS" in captured.out and "curve" in captured.out  # the residual report
    assert hystjax.check_curves(doc.curves) == []
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_fit_command_stretch_auto_reproduces_the_report_factors(tmp_path, capsys):
    """The report's own loop (8 kG at 0.405 Oe) stretched with F = 1.15: tip 9.2 kG, 0.5924 Oe."""
    scale_h, scale_b = 0.405 / H_TIP, 8000.0 / B_TIP
    h = np.linspace(-H_TIP, H_TIP, 120)
    branches = [("M+", "major-ascending", h * scale_h, LOOP.b_up(h) * scale_b)]
    for i, level in enumerate(LEVELS):
        h_rev = LOOP.h_on_descending(level)
        hh = np.linspace(h_rev, H_TIP, 80)
        branches.append((f"A{i + 1}", "ascending", hh * scale_h, LOOP.forc(h_rev, hh) * scale_b))
    data = write_long(tmp_path / "al8kg.csv", branches)
    out = tmp_path / "stretched.json"
    assert main(["fit", str(data), "--out", str(out), "--stretch", "auto"]) == 0
    curves = hystjax.load_curves(out)
    assert float(curves.b_tip) == pytest.approx(9200.0, rel=1e-9)
    assert float(curves.h_tip) == pytest.approx(0.5924, abs=5e-5)


@pytest.mark.parametrize(
    "extra,word",
    [
        (["--format", "rig"], "--rx-ohm"),
        (["--format", "wpd"], "--h-unit"),
        (["--stretch", "banana"], "--stretch"),
        (["--stretch", "auto"], "8 kG"),
        (["--demag", "-1"], "--demag"),
        (["--degree", "40"], "--degree"),
        (["--plot", "fit.xyz"], "unknown image type 'xyz'"),
    ],
)
def test_fit_command_errors(tmp_path, capsys, extra, word):
    data = write_long(tmp_path / "ring.csv", ring_data())
    extra = [str(tmp_path / x) if x.endswith(".xyz") else x for x in extra]
    rc = main(["fit", str(data), "--out", str(tmp_path / "c.json"), *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert err[-1].startswith("hystjax: error:") and word in err[-1]
    assert not (tmp_path / "c.json").exists()


def test_fit_command_bad_file_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("# units: H=Oe, B=G\ncurve,kind,H,B\nM+,sideways,0.1,5\n")
    assert main(["fit", str(bad), "--out", str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.csv" in err and "Traceback" not in err
    only_major = write_long(tmp_path / "major.csv", ring_data()[:1])
    assert main(["fit", str(only_major), "--out", str(tmp_path / "c.json")]) == 2
    assert "ascending curve" in capsys.readouterr().err


def test_fit_command_stretch_with_another_materials_magnetization_curve(tmp_path, capsys):
    """--magnetization-curve: the analytic loop (tip 0.5924 Oe, 9.2 kG) as a material of its own,
    with tips (0.3, 7), (0.45, 8.4), (0.5924, 9.2) (Oe, kG): F = 1.1 takes the tip to 10.12 kG at
    the parabola's field there, exactly as eqs. 3-6 say."""
    data = write_long(tmp_path / "ring.csv", ring_data())
    tips = "0.2:5,0.3:7,0.45:8.4,0.5924:9.2"
    out = tmp_path / "s.json"
    rc = main(["fit", str(data), "--out", str(out), "--demag", "1.5e-5", "--stretch", "1.1",
               "--magnetization-curve", tips])
    assert rc == 0, capsys.readouterr().err
    parabola = ge1964.magnetization_parabola([(0.3, 7.0), (0.45, 8.4), (0.5924, 9.2)])
    h_new = float(ge1964.parabola_field(1.1 * 9.2, parabola))
    curves = hystjax.load_curves(out)
    assert float(curves.b_tip) == pytest.approx(1.1 * B_TIP, rel=1e-9)
    assert float(curves.h_tip) == pytest.approx(h_new, rel=1e-9)
    # a magnetization curve that does not pass near the loop's own tip is refused
    assert main(["fit", str(data), "--out", str(out), "--demag", "1.5e-5", "--stretch", "1.1",
                 "--magnetization-curve", "0.1:5,0.15:7,0.2:9.2"]) == 2
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]  # after the cleaning report
    assert last.startswith("hystjax: error:") and "not on the --magnetization-curve parabola" in last


@pytest.mark.parametrize("value, word", [("0.2:5,0.3:7", "at least three"), ("0.2:5,0.1:7,0.3:8", "increase"),
                                         ("a:b,c:d,e:f", "H:B pairs")])
def test_fit_command_bad_magnetization_curve(tmp_path, capsys, value, word):
    data = write_long(tmp_path / "ring.csv", ring_data())
    rc = main(["fit", str(data), "--out", str(tmp_path / "c.json"), "--stretch", "auto",
               "--magnetization-curve", value])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and word in err[0] and "--magnetization-curve" in err[0]


# ---------------------------------------------------------------------------------------------
# The printed residuals are those of the table written


def printed_residuals(out_text):
    """{curve: (max, RMS)} of the last column pair of the printed residual table."""
    rows = {}
    for line in out_text.splitlines():
        cells = line.split()
        if len(cells) >= 4 and cells[0].isdigit() and cells[1].isdigit():
            rows[int(cells[0])] = (float(cells[-2]), float(cells[-1]))
    return rows


def residuals_from_file(path, branches, d_m):
    """Max and RMS of B_C - B per curve, computed here from the written table and the data
    (branches: (h_i, b) arrays, curve 1 first, then the ascending curves by beginning B, each in
    increasing H), the data mapped into the table's field and stretched like it: the table's
    tip over the data's tip gives F (B) and C (H), H_e = H_i + D_M B."""
    curves = hystjax.read_curves_file(path).curves
    c = np.asarray(curves.coefficients)
    h1, b1 = branches[0]
    i_tip = int(np.argmax(h1))
    f = float(curves.b_tip) / b1[i_tip]
    cc = (h1[i_tip] + d_m * b1[i_tip]) / float(curves.h_tip)
    out = {}
    for k, (h, b) in enumerate(branches):
        he = (h + d_m * b) / cc
        row = 0 if k == 0 else 2 * k
        x = he + float(curves.h_tip) if k == 0 else he - he[0]
        err = np.polynomial.polynomial.polyval(x, c[row]) - f * b
        out[row + 1] = (np.max(np.abs(err)), np.sqrt(np.mean(err**2)))
    return out


def test_fit_command_prints_the_residuals_of_the_stretched_table_it_writes(tmp_path, capsys):
    """--stretch auto writes a table stretched by F = 1.15: the residuals printed last are that
    table's against the data stretched the same way (1.15 times the pipeline's), and the header
    names the stages."""
    scale_h, scale_b = 0.405 / H_TIP, 8000.0 / B_TIP  # the report's own 8 kG, 0.405 Oe loop
    branches = [(n, k, h * scale_h, b * scale_b) for n, k, h, b in ring_data()]
    data = write_long(tmp_path / "al8kg.csv", branches)
    out = tmp_path / "stretched.json"
    rc = main(["fit", str(data), "--out", str(out), "--demag", "1.5e-5", "--stretch", "auto"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert float(hystjax.load_curves(out).b_tip) == pytest.approx(1.15 * 8000.0)
    printed = printed_residuals(captured.out)
    ordered = [branches[0]] + sorted(branches[1:], key=lambda br: br[3][0])
    expected = residuals_from_file(out, [(h, b) for _, _, h, b in ordered], D_M)
    assert sorted(printed) == [1, 3, 5, 7, 9]
    for curve, (mx, rms) in expected.items():
        assert printed[curve] == pytest.approx((mx, rms), abs=1.5e-3), curve
    header = next(line for line in captured.out.splitlines() if line.lstrip().startswith("curve"))
    assert "pipeline fit" in header and "after stretch" in header


def noisy_surrogate(tmp_path, seed=0):
    """The shipped surrogate data set as digitized data: noise of 0.3 % of B_tip on B and
    0.003 Oe on H, rows shuffled."""
    src = Path(fitting.__file__).parent / "data" / "surrogate-al-8kg.csv"
    lines = src.read_text().splitlines()
    rows = [line.split(",") for line in lines if line and not line.startswith("#")][1:]
    b_tip = max(abs(float(r[3])) for r in rows)
    rng = np.random.default_rng(seed)
    noisy = [f"{r[0]},{r[1]},{float(r[2]) + 0.003 * rng.standard_normal()!r},"
             f"{float(r[3]) + 0.003 * b_tip * rng.standard_normal()!r}" for r in rows]
    noisy = [noisy[i] for i in rng.permutation(len(noisy))]
    path = tmp_path / "digitized.csv"
    path.write_text("curve,kind,H,B\n" + "\n".join(noisy) + "\n")
    return path


@pytest.mark.slow
def test_fit_command_joint_on_noisy_shuffled_digitized_data(tmp_path, capsys):
    """Digitized curves are noisy and unordered: the joint fit runs on the cleaned branches, does
    not trace them worse than the pipeline's table, and the residuals printed last are those of
    the joint table written."""
    data = noisy_surrogate(tmp_path)
    out = tmp_path / "joint.json"
    rc = main(["fit", str(data), "--format", "long", "--h-unit", "Oe", "--b-unit", "G",
               "--demag", "1.5e-5", "--joint", "--joint-steps", "5", "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    line = next(l for l in captured.out.splitlines() if l.startswith("joint fit"))
    before, after = line.split("max/RMS ")[1].split(" -> ")
    rms_before = float(before.split("/")[1].split()[0])
    rms_after = float(after.split("/")[1].split()[0])
    assert rms_after <= rms_before  # traced RMS error of the branches, G
    doc = hystjax.read_curves_file(out)
    assert "joint fit" in doc.provenance
    # whatever check_curves finds in the table written is said, one warning line each
    warned = [l for l in captured.err.splitlines() if l.startswith(f"hystjax: warning: {out}: ")]
    assert warned == [f"hystjax: warning: {out}: {f}" for f in hystjax.check_curves(doc.curves)]
    header = next(l for l in captured.out.splitlines() if l.lstrip().startswith("curve"))
    assert "pipeline fit" in header and "after joint fit" in header
    loops = read_long_csv(data, h_unit="Oe", b_unit="G")  # the cleaned points the fit used
    rising = sorted(loops.ascending(), key=lambda br: br.b_g[0])
    branches = [(br.h_oe, br.b_g) for br in [loops.major_ascending(), *rising]]
    expected = residuals_from_file(out, branches, D_M)
    printed = printed_residuals(captured.out)
    for curve, (mx, rms) in expected.items():
        assert printed[curve] == pytest.approx((mx, rms), abs=1.5e-3), curve


# ---------------------------------------------------------------------------------------------
# Fit input the pipeline cannot fit: one line naming the file and the curve


def wpd_text(datasets):
    n = max(len(h) for _, h, _ in datasets)
    rows = [",".join(f"{name}," for name, _, _ in datasets), ",".join("X,Y" for _ in datasets)]
    for i in range(n):
        rows.append(",".join(f"{h[i]!r},{b[i]!r}" if i < len(h) else "," for _, h, b in datasets))
    return "\n".join(rows) + "\n"


def test_fit_command_too_few_points_per_curve(tmp_path, capsys):
    """A WebPlotDigitizer file with 3 points per curve: a degree-7 fit needs 8."""
    datasets = [("major ascending", [-0.4, 0.0, 0.4], [-8000.0, 500.0, 8000.0]),
                ("ascending 1", [-0.1, 0.1, 0.4], [-6000.0, 2000.0, 8000.0])]
    path = tmp_path / "few.csv"
    path.write_text(wpd_text(datasets))
    rc = main(["fit", str(path), "--format", "wpd", "--h-unit", "Oe", "--b-unit", "G",
               "--out", str(tmp_path / "c.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and "Traceback" not in "\n".join(err)
    assert err[-1].startswith(f"hystjax: error: {path}: curve 'major ascending'")
    assert "3 distinct H values" in err[-1] and "at least 8" in err[-1]
    assert not (tmp_path / "c.json").exists()


def surrogate_rows():
    src = Path(fitting.__file__).parent / "data" / "surrogate-al-8kg.csv"
    return [line.split(",") for line in src.read_text().splitlines()
            if line and not line.startswith("#")][1:]


def _same_h(rows):
    return [[r[0], r[1], "0.01", r[3]] if r[0] == "ascending-B-0.40" else r for r in rows]


def _outside(rows):
    return [[r[0], r[1], str(float(r[2]) - 0.5), r[3]] if r[0] == "ascending-B-0.95" else r
            for r in rows]


def _half_major(rows):
    return [r for r in rows if not (r[1] == "major-ascending" and float(r[2]) > 0)]


def _same_start(rows):
    return rows + [["copy", r[1], r[2], r[3]] for r in rows if r[0] == "ascending-B-0.40"]


def _all_nan(rows):
    return [[r[0], r[1], "nan", r[3]] if r[0] == "ascending-B-0.40" else r for r in rows]


def _descending_only(rows):
    return [r for r in rows if r[1] != "major-ascending"]


@pytest.mark.parametrize("corrupt, unit_line, words", [
    (_same_h, "H=Oe, B=G", ["curve 'ascending-B-0.40'", "1 distinct H value;", "at least 8"]),
    (_outside, "H=Oe, B=G", ["curve 'ascending-B-0.95' begins at (-0.699", "outside the major loop"]),
    (_half_major, "H=Oe, B=G", ["major-ascending branch 'major-8kG-ascending'", "positive one"]),
    (_same_start, "H=Oe, B=G", ["curves 'ascending-B-0.40' and 'copy' both begin"]),
    (lambda rows: rows, "H=Oe, B=kG", ["8.0267e+06 G", "saturation", "2.45 T", "--b-unit"]),
    (_all_nan, "H=Oe, B=G", ["curve 'ascending-B-0.40' has 0 usable points"]),
    (_descending_only, "H=Oe, B=G", ["exactly one major-ascending branch, found 0"]),
], ids=["same-H", "outside-loop", "half-major", "same-start", "G-as-kG", "all-NaN", "no-major"])
def test_fit_command_bad_curves_are_one_line(tmp_path, capsys, corrupt, unit_line, words):
    path = tmp_path / "bad.csv"
    path.write_text(f"# units: {unit_line}\ncurve,kind,H,B\n"
                    + "".join(",".join(r) + "\n" for r in corrupt(surrogate_rows())))
    rc = main(["fit", str(path), "--out", str(tmp_path / "c.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and "Traceback" not in "\n".join(err)
    assert err[-1].startswith(f"hystjax: error: {path}:")
    for word in words:
        assert word in err[-1]
    assert not (tmp_path / "c.json").exists()


def test_fit_command_warns_of_an_implausibly_low_permeability(tmp_path, capsys):
    """B in T read as G: the loop's tip is 0.8 G at 0.285 Oe, B/H = 2.8; a soft magnetic rod or
    ring has a relative permeability far above 10."""
    rows = [[r[0], r[1], r[2], repr(float(r[3]) * 1e-4)] for r in surrogate_rows()]
    path = tmp_path / "tesla.csv"
    path.write_text("# units: H=Oe, B=G\ncurve,kind,H,B\n" + "".join(",".join(r) + "\n" for r in rows))
    rc = main(["fit", str(path), "--out", str(tmp_path / "c.json")])
    err = capsys.readouterr().err
    warning = [line for line in err.splitlines() if line.startswith(f"hystjax: warning: {path}:")]
    assert rc == 0 and len(warning) == 1 and "B/H = 2.82 G/Oe" in warning[0] and "--b-unit" in warning[0]


def _first_reach(coefficients, level, x_max):
    """The smallest X in [0, x_max] where the polynomial reaches ``level`` (its real roots), or
    None."""
    c = np.array(coefficients, dtype=float)
    c[0] -= level
    roots = np.polynomial.polynomial.polyroots(c)
    real = sorted(r.real for r in roots if abs(r.imag) < 1e-7 and -1e-12 <= r.real <= x_max)
    return real[0] if real else None


def test_plot_fit_shows_each_branch_numbers_the_curves_and_their_usable_ranges():
    from matplotlib.colors import to_hex

    from fitting.plots import plot_fit
    from fitting.readers import Branch

    branches = [Branch(name, kind, h, b) for name, kind, h, b in ring_data()]
    table = ge1964.build_table(branches[0], branches[1:], h_tip_oe=H_TIP - D_M * B_TIP, b_tip_g=B_TIP,
                               d_m=D_M)
    fig = plot_fit(table, branches, d_m=D_M)
    data_ax, curves_ax, residual_ax = fig.axes
    # each branch its own colour and legend entry, with the table curve that stands for it (the
    # ascending curves A1..A4 begin at increasing B: curves 3, 5, 7, 9)
    legend = data_ax.get_legend()
    assert [t.get_text() for t in legend.get_texts()] == [
        "M+: curve 1", "A1: curve 3", "A2: curve 5", "A3: curve 7", "A4: curve 9"]
    assert len({to_hex(h.get_color()) for h in legend.legend_handles}) == 5
    assert len(residual_ax.get_legend().get_texts()) == 5
    # every curve numbered, and drawn solid up to its usable range: curve 1 up to 2 H_tip, curve
    # k >= 2 up to where curve k - 1 first reaches B_tip (section 4.3.1.2), dotted beyond
    assert sorted(int(t.get_text()) for t in curves_ax.texts) == list(range(1, 12))
    coeffs = np.asarray(table.coefficients)
    h2, b_tip = 2.0 * float(table.h_tip), float(table.b_tip)
    gids = {line.get_gid(): line for line in curves_ax.get_lines() if line.get_gid()}
    solid = [gids[f"curve {k}"] for k in range(1, 12)]
    dotted = [line for gid, line in gids.items() if gid.endswith("beyond")]
    assert all(line.get_linestyle() == "-" for line in solid)
    assert all(line.get_linestyle() == ":" for line in dotted)
    for k, line in enumerate(solid):
        below = None if k < 2 else _first_reach(coeffs[k - 1], b_tip, h2)
        expected = h2 if below is None else below
        assert line.get_xdata()[0] == 0.0
        assert line.get_xdata()[-1] == pytest.approx(expected, abs=2e-3 * h2), k + 1
    assert len(dotted) == sum(line.get_xdata()[-1] < h2 * (1 - 1e-9) for line in solid)
    for line in dotted:
        assert line.get_xdata()[-1] == pytest.approx(h2)


def test_plot_rig_loops_shows_every_recording_and_its_area(curves):
    from fitting import rig
    from fitting.plots import plot_rig_loops
    from fitting.rig import RigLoop

    loops = []
    for i, amp in enumerate((0.50, 0.52, 0.55)):
        phase = np.linspace(0.0, 2 * np.pi, 200, endpoint=False)
        h = -amp * np.cos(phase)  # from the negative peak, like a folded rig cycle
        b = np.where(phase <= np.pi, LOOP.b_up(h), LOOP.b_down(h)) * (1.0 + 0.05 * i)
        loops.append(RigLoop(source=f"run{i}.csv", h_oe=h, b_g=b, i_max=100, frequency_hz=1.0, n_cycles=1,
                             pickup_sign=1, air_flux=0.0, drift_g_per_s=0.0, closure=0.0))
    fig = plot_rig_loops(curves, loops)
    loop_ax, _, area_ax = fig.axes
    texts = [t.get_text() for t in loop_ax.get_legend().get_texts()]
    for lp in loops:  # the loop integral of H dB over the closed cycle, G Oe
        hc, bc = np.r_[lp.h_oe, lp.h_oe[0]], np.r_[lp.b_g, lp.b_g[0]]
        area = float(np.sum(0.5 * (hc[1:] + hc[:-1]) * np.diff(bc)))
        assert f"{lp.source}: measured, area {area:.0f} G Oe" in texts
    bars = [p.get_height() for p in area_ax.patches if p.get_width() < 1.0]
    np.testing.assert_allclose(bars, [lp.area_g_oe for lp in loops])
    traced = [rig.predict_loop(curves, lp) for lp in loops]
    dots = next(line for line in area_ax.get_lines() if line.get_marker() == "o")
    np.testing.assert_allclose(dots.get_ydata(), [p.area_ratio * lp.area_g_oe for p, lp in zip(traced, loops)])
