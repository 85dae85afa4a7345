"""``hystjax simulate`` as a new user meets it: it runs the orbits asked for and reports whole
orbits only, refuses a step too coarse for RK4 and a run too big to write, says what it kept when
interrupted and never leaves an older run's results beside a new one, stamps its CSV with the
table's provenance, judges each preset by what matters for it, and warns when JAX runs float32.

Most runs here are nwl at a 60 s step with 5 steps per save (98 steps per 5895 s orbit), so that
the compiled chunk program is shared between tests."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from hystjax import presets, run, simulator
from hystjax.cli import main
from hystjax.plots import draw_series, new_figure, plot_attitude, unwrap_deg

pytestmark = pytest.mark.slow  # notebooks, fits, end-to-end runs

FAST = ["--dt", "60", "--steps-per-save", "5", "--no-progress"]
ROOT = Path(__file__).resolve().parent.parent


def read_csv(path):
    """(comment lines, {column name without unit: values}) of a trajectory.csv."""
    lines = Path(path).read_text().splitlines()
    comments = [line for line in lines if line.startswith("#")]
    assert lines[: len(comments)] == comments  # the provenance comes first
    header = lines[len(comments)].split(",")
    data = np.array([[float(x) for x in line.split(",")] for line in lines[len(comments) + 1:]])
    return comments, {h.split(" [")[0]: data[:, i] for i, h in enumerate(header)}


def simulate(tmp_path, capsys, *argv, name="run"):
    out = tmp_path / name
    rc = main(["simulate", "--out", str(out), *FAST, *argv])
    err = capsys.readouterr().err
    return rc, err, out


def test_runs_the_orbits_asked_for_and_reports_whole_orbits_only(tmp_path, capsys):
    rc, err, out = simulate(tmp_path, capsys, "--orbits", "1.5")
    assert rc == 0, err
    summary = json.loads((out / "summary.json").read_text())
    period = summary["orbit_period_s"]
    comments, cols = read_csv(out / "trajectory.csv")
    t = cols["t"]
    # exactly the time asked for, to within half a step; the last row is the last step
    assert abs(t[-1] - 1.5 * period) <= 30.0
    assert summary["steps"] * 60.0 == pytest.approx(t[-1])
    # saves every 5 steps, then the shorter last block
    assert np.allclose(np.diff(t)[:-1], 300.0) and 0 < t[-1] - t[-2] <= 300.0
    # one whole orbit: its maximum from the samples in (0, period], nothing from the half orbit
    assert summary["whole_orbits"] == 1
    first = float(np.max(cols["off_vertical"][t <= period * (1 + 1e-12)]))
    assert summary["off_vertical_max_deg_per_orbit"] == pytest.approx([first], abs=1e-9)
    assert f"first {first:.1f} deg, last {first:.1f} deg (orbit 1)" in err
    assert summary["off_vertical_max_deg_run"] == pytest.approx(np.max(cols["off_vertical"]))


class _no_warnings:
    """Fail on any warning (numpy's 'All-NaN slice', 'Mean of empty slice', ...)."""

    def __enter__(self):
        import warnings

        self._ctx = warnings.catch_warnings()
        self._ctx.__enter__()
        warnings.simplefilter("error")

    def __exit__(self, *exc):
        self._ctx.__exit__(*exc)
        return False


def test_a_run_shorter_than_an_orbit_says_so(tmp_path, capsys):
    with _no_warnings():
        rc, err, out = simulate(tmp_path, capsys, "--orbits", "0.3")
    assert rc == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["whole_orbits"] == 0 and summary["off_vertical_max_deg_per_orbit"] == []
    assert "shorter than one orbit" in err and "nan" not in err.lower()
    assert "Warning" not in err


@pytest.mark.parametrize("argv,words", [
    (["--dt", "3000", "--orbits", "2"], ["--dt 3000", "steps per orbit", "dt <= 295 s"]),
    (["--orbits", "1e9"], ["--orbits 1e+09", "steps", "GB", "--force"]),
])
def test_refuses_a_step_too_coarse_and_a_run_too_big(tmp_path, capsys, argv, words):
    out = tmp_path / "o"
    rc = main(["simulate", "--out", str(out), "--no-progress", *argv])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and err.startswith("hystjax: error:"), err
    for word in words:
        assert word in err, err
    assert not (out / "trajectory.csv.partial").exists()


def test_trajectory_carries_the_tables_provenance(tmp_path, capsys):
    rc, err, out = simulate(tmp_path, capsys, "--orbits", "0.1")
    assert rc == 0, err
    comments, _ = read_csv(out / "trajectory.csv")
    embedded = presets.embedded_curves_file("surrogate-aem4750").provenance
    assert f"# curves_provenance: {' '.join(embedded.split())}" in comments
    assert "# preset: nwl" in comments and "# curves: surrogate-aem4750" in comments
    summary = json.loads((out / "summary.json").read_text())
    assert summary["curves_provenance"] == embedded
    assert summary["config"]["rod_update"] == "stage"


def test_a_new_run_removes_the_previous_runs_results(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    for name in ("trajectory.csv", "summary.json", "angles.png", "rates.png"):
        (out / name).write_text("an older run")
    (out / "notes.txt").write_text("the user's own file")
    rc, err, out = simulate(tmp_path, capsys, "--orbits", "0.1")
    assert rc == 0, err
    assert "removed the previous run's" in err
    assert not (out / "rates.png").exists()  # nwl writes no rates.png: the old one must go
    assert (out / "summary.json").read_text() != "an older run"
    assert (out / "notes.txt").read_text() == "the user's own file"


def test_sigint_between_chunks_says_what_was_kept(tmp_path, capsys, monkeypatch):
    """A KeyboardInterrupt in the third chunk: exit 130, the two finished chunks stay in the
    .partial file, the message names it and its row count, and nothing older looks current."""
    calls = []
    real = run._chunk_runner

    def interrupting(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(run, "_chunk_runner", interrupting)
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").write_text("an older run")
    rc = main(["simulate", "--out", str(out), *FAST, "--orbits", "25"])  # 2456 steps, 3 chunks
    err = capsys.readouterr().err
    assert rc == 130, err
    partial = out / "trajectory.csv.partial"
    _, cols = read_csv(partial)
    rows = len(cols["t"])
    assert rows == 1 + 2 * 200  # the initial row and two chunks of 200 saves
    assert f"the {rows} finished rows are in {partial}" in err
    assert "interrupted after 2000 of" in err
    assert not (out / "summary.json").exists() and not (out / "trajectory.csv").exists()


def test_sigterm_during_a_run(tmp_path):
    """A real SIGTERM to a real process: exit 143 and the same report as for SIGINT."""
    out = tmp_path / "run"
    env = dict(os.environ, HYSTJAX_NO_CACHE="1")
    proc = subprocess.Popen(
        [sys.executable, "-c", "import sys; from hystjax.cli import main; sys.exit(main())",
         "simulate", "--out", str(out), *FAST, "--orbits", "400"],
        cwd=tmp_path, env=env, stderr=subprocess.PIPE, text=True)
    partial = out / "trajectory.csv.partial"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if partial.exists() and partial.read_text().count("\n") > 300:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert f"finished rows are in {partial}" in err and "interrupted after" in err


def test_quetzal1_is_judged_by_its_rates_and_magnet(tmp_path, capsys):
    """A magnet-stabilised preset reports body rates per axis and the magnet's angle from the
    field, not a boom angle; the angle agrees with the one computed here from the field."""
    out = tmp_path / "q"
    rc = main(["simulate", "--preset", "quetzal1", "--orbits", "0.02", "--out", str(out),
               "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["judged_by"] == "rate"
    assert not any(k.startswith("off_vertical") for k in summary)
    assert "off-vertical" not in err and "max body rate" in err and "magnet-field angle" in err
    assert (out / "rates.png").exists() and not (out / "angles.png").exists()
    _, cols = read_csv(out / "trajectory.csv")
    b = np.stack([cols[f"field_body_{a}"] for a in "xyz"], axis=1)
    expected = np.degrees(np.arccos(b[:, 2] / np.linalg.norm(b, axis=1)))  # the magnet is +Z
    np.testing.assert_allclose(cols["magnet_field_angle"], expected, atol=1e-9)
    rates = np.abs(np.stack([cols[f"omega_{a}"] for a in "xyz"], axis=1))
    np.testing.assert_allclose(summary["body_rate_max_deg_s_run"], rates.max(axis=0), rtol=1e-12)


def test_every_preset_and_the_default_config_use_stage_coupling():
    """The 1964 'report' coupling is first order and takes 5 % too much energy out of the nwl
    libration at dt 10 s (benchmarks/study_rod_coupling.py); it must be asked for by name."""
    assert simulator.SimConfig().rod_update == "stage"
    for name in presets.PRESETS:
        _, config, _, _ = presets.build(presets.get(name))
        assert config.rod_update == "stage", name


def test_whole_orbits_counts_to_within_half_a_step():
    period, dt = 5895.0, 10.0
    n = run.steps_for(2.0, period, dt)
    assert abs(n * dt - 2 * period) <= dt / 2
    assert run.whole_orbits(np.array([0.0, n * dt / period]), dt, period) == 2
    assert run.whole_orbits(np.array([0.0, 1.999]), dt, period) == 1  # 6 s short: > half a step


def test_unwrap_and_bands():
    yaw = (np.arange(0, 1000, 7.0) + 180.0) % 360.0 - 180.0  # a yaw that keeps turning
    yaw[10] = np.nan
    up = unwrap_deg(yaw)
    assert np.isnan(up[10]) and np.all(np.diff(up[np.isfinite(up)]) > 0)
    assert up[-1] - up[0] == pytest.approx(np.arange(0, 1000, 7.0)[-1])
    fig, ax = new_figure()
    x = np.linspace(0, 200, 20000)
    band = draw_series(ax, x, np.sin(40 * x), color="k", label="s")
    assert band.__class__.__name__ in ("PolyCollection", "FillBetweenPolyCollection")
    lines = draw_series(ax, x[:100], np.sin(x[:100]), color="k", label="line")
    assert lines.__class__.__name__ == "Line2D"


def test_attitude_plot_names_its_angles():
    n = 50
    orbit = np.linspace(0, 2, n)
    obs = {k: np.zeros(n) for k in ("off_vertical", "roll", "pitch", "yaw", "theta1", "theta3")}
    obs["orbit"] = orbit
    fig = plot_attitude(obs, title="t", period_s=5895.0, envelope=[1.0, 2.0])
    labels = " ".join(ax.get_ylabel() + " " + ax.get_xlabel() for ax in fig.axes)
    assert "1-2-1" in labels and "5895 s" in labels and "unwrapped" in labels


def test_float32_is_warned_about_once():
    """Without float64, tracing warns once, with the line that fixes it."""
    code = textwrap.dedent("""
        import warnings
        warnings.simplefilter("always")
        import jax.numpy as jnp, hystjax
        curves = hystjax.load_curves("examples/synthetic-curves.json")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            hystjax.trace(curves, jnp.linspace(0.3, -0.2, 20))
            hystjax.trace(curves, jnp.linspace(0.3, -0.2, 20))
        found = [w for w in caught if w.category.__name__ == "PrecisionWarning"]
        print(len(found))
        print(found[0].message)
    """)
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    count, message = proc.stdout.splitlines()[:2]
    assert count == "1"
    assert 'jax.config.update("jax_enable_x64", True)' in message and "float32" in message


def test_float64_gives_no_precision_warning():
    import warnings

    from hystjax import precision

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert precision.check() is True


def test_the_main_job_shows_the_rods_capture_the_boom(tmp_path, capsys):
    """The README's main job (`hystjax simulate`, no arguments) runs long enough to show the
    damper work: the boom's largest angle from the vertical falls from 36 deg in the first orbit
    to about 5 deg in the 200th (measured 36.2 deg, and 5.5 to 6.2 deg in the 200th: which value
    it takes depends on rounding, and the last ten orbits range from 4.2 to 6.3 deg)."""
    out = tmp_path / "out"
    rc = main(["simulate", "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 0, err
    summary = json.loads((out / "summary.json").read_text())
    env = summary["off_vertical_max_deg_per_orbit"]
    assert summary["whole_orbits"] == len(env) == 200
    assert env[0] > 30.0 and max(env[-10:]) < 8.0
    assert all(summary["health"][k] == [0, 0, 0, 0] for k in ("overflow_count", "beyond_tip_count"))


def test_library_figures_show_inline_in_jupyter():
    """A Figure from hystjax.plots renders itself as PNG for IPython's display machinery
    (``_repr_png_``), so it shows inline as a cell's value or through display(), with or without
    pyplot's inline backend (checked by hand with nbconvert)."""
    fig, ax = new_figure()
    ax.plot([0, 1], [1, 0])
    png = fig._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 1000


def test_csv_rows_read_back_as_the_same_numbers():
    """trajectory.csv's text: every float reads back as the identical float64 (the shortest
    round-tripping text; NaN as "nan", infinities, -0.0 and subnormals included), integer columns
    are integer text, and the rows are the requested slice."""
    rng = np.random.default_rng(7)
    special = np.array([np.nan, np.inf, -np.inf, -0.0, 5e-324, 1e308, 0.1, 1 / 3])
    floats = np.concatenate([special, rng.standard_normal(42) * 10.0 ** rng.integers(-12, 12, 42)])
    ints = rng.integers(-3, 200, 50).astype(np.int32)
    cols = [("f", "", floats), ("i", "", ints), ("g", "", floats[::-1].copy())]
    text = run._format_rows(cols, 5, 45)
    lines = text.splitlines()
    assert len(lines) == 40 and text.endswith("\n")
    back = [line.split(",") for line in lines]
    for col, (_, _, values) in enumerate(cols):
        got = [row[col] for row in back]
        want = values[5:45]
        if col == 1:
            assert got == [str(int(v)) for v in want]
        else:
            parsed = np.array([float(g) for g in got])
            assert np.array_equal(parsed, want, equal_nan=True)
            assert np.array_equal(np.signbit(parsed), np.signbit(want))
            assert all(g == "nan" for g, v in zip(got, want) if np.isnan(v))
