"""fitting.fit_loops: one rule for the branches, the curve order and the tip, the stages with their
residuals, and one-line errors that name the setting; `hystjax fit` writes what it returns."""

import numpy as np
import pytest
from test_fit_command import B_TIP, D_M, H_TIP, ring_data, write_long

import fitting
from fitting import ge1964
from fitting.readers import read_long_csv
from hystjax.cli import main


@pytest.fixture(scope="module")
def ring_file(tmp_path_factory):
    return write_long(tmp_path_factory.mktemp("ring") / "ring.csv", ring_data())


def test_the_tip_is_the_major_branchs_largest_field(ring_file):
    """The analytic loop's tip is (0.5924 Oe, 9200 G) in the rod's field; the ring data hold it at
    H_i = H_e - D_M B: the result keeps the data's tip, the table the rod's."""
    fit = fitting.fit_loops(read_long_csv(ring_file), d_m=D_M)
    assert fit.b_tip_g == pytest.approx(B_TIP, rel=1e-12)
    assert fit.h_tip_oe == pytest.approx(H_TIP - D_M * B_TIP, rel=1e-12)
    assert float(fit.table.h_tip) == pytest.approx(H_TIP, rel=1e-12)
    assert float(fit.table.b_tip) == pytest.approx(B_TIP, rel=1e-12)
    assert [label for label, _ in fit.stages] == ["pipeline fit"]
    assert fit.table is fit.fitted is fit.pipeline and fit.joint is None and fit.stretch is None


def test_curve_order_does_not_depend_on_files_or_their_order(tmp_path, ring_file):
    """The ascending curves are numbered 3, 5, 7, 9 by their first B wherever they come from: the
    branches split over two files, given in reverse, fit the same table as one file."""
    branches = ring_data()
    a = write_long(tmp_path / "a.csv", [branches[0], *branches[3:]], shuffle=False)
    b = write_long(tmp_path / "b.csv", branches[1:3][::-1], shuffle=False)
    one = fitting.fit_loops(read_long_csv(ring_file), d_m=D_M)
    two = fitting.fit_loops([read_long_csv(b), read_long_csv(a)], d_m=D_M)
    assert one.curve_numbers == two.curve_numbers == (1, 3, 5, 7, 9)
    first_b = [float(br.b_g[0]) for br in two.ascending]
    assert first_b == sorted(first_b)
    np.testing.assert_allclose(np.asarray(two.table.coefficients), np.asarray(one.table.coefficients),
                               rtol=1e-12, atol=1e-12 * B_TIP)
    assert [br.name for br in two.ascending] == ["A1", "A2", "A3", "A4"]
    assert two.sources == (str(a), str(b), str(b), str(a), str(a))


def test_stretch_auto_is_the_reports_factor_and_its_residuals_are_the_stretched_tables(ring_file):
    """stretch="auto": F = 1.15 (eq. 6, the report's); the last stage is the table returned, its
    residuals against the data stretched like the table (B -> F B, H_e -> H_e / C)."""
    tips = [(0.3, 7.0), (0.45, 8.4), (0.5924, 9.2)]
    fit = fitting.fit_loops(read_long_csv(ring_file), d_m=D_M, stretch="auto", magnetization_curve=tips)
    assert fit.stretch.flux_factor == 1.15
    assert float(fit.table.b_tip) == pytest.approx(1.15 * B_TIP, rel=1e-9)
    parabola = ge1964.magnetization_parabola(tips)
    assert float(fit.table.h_tip) == pytest.approx(float(ge1964.parabola_field(1.15 * 9.2, parabola)),
                                                   rel=1e-9)
    label, report = fit.stages[-1]
    expected = ge1964.residual_report(
        [fitting.workflow.in_table_field(br, D_M, fit.stretch) for br in fit.branches], fit.table,
        curve_numbers=fit.curve_numbers)
    assert label == "after stretch" and report.rows == expected.rows
    assert fit.fitted is fit.pipeline  # the table before the stretch


@pytest.mark.parametrize("settings, plain, flag", [
    ({"degree": 40}, "degree 40: must be between 2 and 12", "--degree 40"),
    ({"d_m": -1.0}, "d_m -1.0: must be a non-negative", "--demag -1.0"),
    ({"stretch": "banana"}, "stretch 'banana': expected none, auto", "--stretch 'banana'"),
    ({"stretch": None, "magnetization_curve": [(0.1, 5.0)] * 3},
     "magnetization_curve is used only with stretch", "--magnetization-curve is used only with --stretch"),
])
def test_bad_settings_name_the_setting(ring_file, settings, plain, flag):
    loops = read_long_csv(ring_file)
    with pytest.raises(fitting.FitInputError) as info:
        fitting.fit_loops(loops, **settings)
    flags = {"degree": "--degree", "d_m": "--demag", "stretch": "--stretch",
             "magnetization_curve": "--magnetization-curve"}
    assert plain in str(info.value) and "\n" not in str(info.value)
    assert flag in info.value.spelled(flags.get)


def test_missing_branches_name_the_file(tmp_path):
    only_major = write_long(tmp_path / "major.csv", ring_data()[:1])
    with pytest.raises(fitting.FitInputError, match=r"major\.csv: need at least one ascending curve"):
        fitting.fit_loops(read_long_csv(only_major))


def test_fit_command_writes_what_fit_loops_returns(tmp_path, ring_file, capsys):
    """`hystjax fit` is the workflow and a file writer: its table file is byte for byte the one
    FitResult.save writes, and it prints FitResult.residual_table."""
    out = tmp_path / "cli.json"
    assert main(["fit", str(ring_file), "--out", str(out), "--demag", str(D_M), "--stretch", "auto"]) == 0
    printed = capsys.readouterr().out
    fit = fitting.fit_loops(read_long_csv(ring_file), d_m=D_M, stretch="auto")
    mine = tmp_path / "lib.json"
    fit.save(mine, inputs=f"long file(s) {ring_file}")
    assert mine.read_bytes() == out.read_bytes()
    assert fit.residual_table(out) in printed
