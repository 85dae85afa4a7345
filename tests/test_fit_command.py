"""`hystjax fit`: data files in, the GE 1964 table out, with residuals, a plot and one-line errors."""

import numpy as np
import pytest

import hystjax
from analytic_loop import AnalyticLoop
from fitting import ge1964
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
    ],
)
def test_fit_command_errors(tmp_path, capsys, extra, word):
    data = write_long(tmp_path / "ring.csv", ring_data())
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


def test_fit_command_joint_refines_the_traced_error(tmp_path, capsys):
    data = write_long(tmp_path / "ring.csv", ring_data())
    out = tmp_path / "joint.json"
    rc = main(["fit", str(data), "--out", str(out), "--demag", "1.5e-5", "--joint", "--joint-steps", "150"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    line = [l for l in captured.out.splitlines() if l.startswith("joint fit")][0]
    before, after = line.split("max/RMS ")[1].split(" -> ")
    rms_before = float(before.split("/")[1].split()[0])
    rms_after = float(after.split("/")[1].split()[0])
    assert rms_after < rms_before  # the traced RMS error goes down
    doc = hystjax.read_curves_file(out)
    assert "joint fit" in doc.provenance
    assert hystjax.check_curves(doc.curves) == []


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
