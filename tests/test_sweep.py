"""Monte-Carlo sweeps (hystjax.sweep, ``hystjax sweep``): the same numbers whatever the chunk size,
device count or resume; draws per member from the seed; a uniform SO(3) sampler; the settling
test on series with known answers; physics of single releases; files and one-line errors.

Every sweep here is nwl for 3 orbits with a 60 s step and 16-entry stacks, so that the compiled
member program (one per padded batch shape) is shared between tests."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
import textwrap
import traceback

import jax
import numpy as np
import pytest
from scipy import stats

from hystjax import attitude, cli, presets, sweep
from hystjax.sweep import plots as sweep_plots

SMALL = {"orbits": 3, "dt_s": 60.0, "steps_per_save": 5, "capacity": 16}
CLI_SMALL = [
    "--orbits",
    "3",
    "--dt",
    "60",
    "--steps-per-save",
    "5",
    "--capacity",
    "16",
    "--no-progress",
    "--cpu-devices",
    "1",
]  # the pytest process keeps its one device
VARY = {"attitude": "so3", "rates_deg_s": "normal(0, 0.02)", "rod_moment_scale": "uniform(0.5, 2)"}
RTOL = 1e-10


def spec(**kw):
    return sweep.SweepSpec("nwl", **{"n": 6, "seed": 3, "chunk": 6, "vary": VARY, **SMALL, **kw})


def assert_same(a: dict, b: dict, rtol=RTOL, exact=False):
    assert set(a) == set(b)
    for k, value in a.items():
        x, y = np.asarray(value), np.asarray(b[k])
        assert x.shape == y.shape, k
        if exact or x.dtype.kind in "biu":
            np.testing.assert_array_equal(x, y, err_msg=k)
        else:
            np.testing.assert_allclose(x, y, rtol=rtol, atol=0, err_msg=k)


@pytest.fixture(scope="module")
def reference():
    """The 6 members in one chunk, in memory, on this process's device(s)."""
    return sweep.run_sweep(spec(), progress=False)


# ------------------------------------------------------------------------------------------------
# the --vary grammar


def test_distribution_grammar_parses_and_prints_canonically():
    cases = {
        ("rates_deg_s", "0.5"): sweep.Dist("const", (0.5,)),
        ("rates_deg_s", "const(-1)"): sweep.Dist("const", (-1.0,)),
        ("rates_deg_s", " normal( 0 , 2e-2 ) "): sweep.Dist("normal", (0.0, 0.02)),
        ("rod_moment_scale", "uniform(0.5,2)"): sweep.Dist("uniform", (0.5, 2.0)),
        ("inertia_yy_scale", "lognormal(0, 0.1)"): sweep.Dist("lognormal", (0.0, 0.1)),
        ("inertia_zz_scale", "loguniform(0.5, 2)"): sweep.Dist("loguniform", (0.5, 2.0)),
        ("attitude", "so3"): sweep.AttitudeDist("so3"),
        ("attitude", "vertical(30)"): sweep.AttitudeDist("vertical", 30.0),
    }
    for (field, text), want in cases.items():
        got = sweep.parse_dist(field, text)
        assert got == want
        assert sweep.parse_dist(field, str(got)) == got  # the manifest's canonical text parses back
    vary = sweep.parse_vary(["pitch_deg=uniform(-5,5)"])
    assert vary["attitude"] == sweep.AttitudeDist("rpy")  # rpy angles imply attitude=rpy


@pytest.mark.parametrize(
    "items, words",
    [
        (["bogus=1"], ["bogus", "unknown field"]),
        (["rates_deg_s=gauss(0,1)"], ["rates_deg_s", "gauss(0,1)"]),
        (["rates_deg_s=normal(0)"], ["normal(0)", "2 number"]),
        (["rates_deg_s=normal(0,-1)"], ["sigma", "-1"]),
        (["rates_deg_s=uniform(2,1)"], ["a <= b"]),
        (["rates_deg_s=uniform(0,x)"], ["'x'", "not a number"]),
        (["rates_deg_s=nan"], ["nan", "finite"]),
        (["inertia_xx_scale=0"], ["inertia_xx_scale", "positive"]),
        (["inertia_xx_scale=normal(1,0.5)"], ["inertia_xx_scale", "positive"]),
        (["rod_moment_scale=uniform(-1,1)"], ["rod_moment_scale", "non-negative"]),
        (["epoch_offset_days=loguniform(0,1)"], ["loguniform", "0 < a"]),
        (["attitude=vertical(200)"], ["vertical(200)", "(0, 180]"]),
        (["attitude=uniform"], ["attitude=uniform", "so3"]),
        (["attitude=so3", "roll_deg=5"], ["roll_deg", "attitude=rpy"]),
        (["rates_deg_s=1", "rates_deg_s=2"], ["rates_deg_s", "twice"]),
        (["rates_deg_s"], ["FIELD=DIST"]),
    ],
)
def test_bad_vary_specs_give_one_line_errors_naming_field_and_value(items, words):
    with pytest.raises(ValueError) as info:
        sweep.parse_vary(items)
    message = str(info.value)
    assert "\n" not in message
    for w in words:
        assert w in message, (w, message)


# ------------------------------------------------------------------------------------------------
# draws


@pytest.mark.slow
def test_draws_depend_only_on_seed_member_and_field():
    s = spec(n=600, vary={**VARY, "epoch_offset_days": "uniform(0, 365)"})
    whole = sweep.draw(s, np.arange(600))
    part = sweep.draw(s, np.arange(250, 300))  # straddles a DRAW_BLOCK boundary
    for f in dataclasses.fields(sweep.Draws):
        np.testing.assert_array_equal(getattr(part, f.name), getattr(whole, f.name)[250:300])
    again = sweep.draw(spec(n=600, vary={**VARY, "epoch_offset_days": "uniform(0, 365)"}), [7])
    np.testing.assert_array_equal(again.q_bo[0], whole.q_bo[7])
    other_seed = sweep.draw(spec(n=600, seed=4, vary=s.vary), np.arange(600))
    assert not np.any(np.all(other_seed.q_bo == whole.q_bo, axis=1))
    # varying one more field leaves the others' draws alone
    fewer = sweep.draw(spec(n=600), np.arange(600))
    np.testing.assert_array_equal(fewer.q_bo, whole.q_bo)
    np.testing.assert_array_equal(fewer.rates_deg_s, whole.rates_deg_s)
    assert np.all(fewer.epoch_offset_days == 0) and np.ptp(whole.epoch_offset_days) > 300
    # the distributions themselves
    assert 0.5 <= whole.rod_moment_scale.min() and whole.rod_moment_scale.max() <= 2.0
    assert abs(np.std(whole.rates_deg_s) - 0.02) < 0.002 and abs(np.mean(whole.rates_deg_s)) < 0.002
    np.testing.assert_allclose(np.linalg.norm(whole.q_bo, axis=1), 1.0, rtol=1e-14)
    np.testing.assert_array_equal(whole.inertia_scale, 1.0)
    np.testing.assert_array_equal(whole.residual_moment_A_m2, 0.0)  # nwl's


def _quaternion_component_cdf(x):
    """CDF of one component of a point uniform on the 3-sphere: density (2/pi) sqrt(1 - x^2)."""
    x = np.clip(x, -1, 1)
    return 0.5 + (x * np.sqrt(1 - x**2) + np.arcsin(x)) / np.pi


def _rotation_angle(q):
    return 2 * np.arccos(np.clip(np.abs(q[:, 0]), 0, 1))  # rad, in [0, pi]


def _haar_tests(q):
    """p-values of KS tests that rotations q (n, 4) are Haar-distributed: each quaternion
    component (sign-fixed), the rotation angle (density (1 - cos w) / pi), the boom direction
    (cos of its angle to the zenith uniform on [-1, 1])."""
    q = (
        q
        * np.where(q[:, :1] < 0, -1.0, 1.0)
        * np.where(np.random.default_rng(0).random((len(q), 1)) < 0.5, -1, 1)
    )
    p = [stats.kstest(q[:, i], _quaternion_component_cdf).pvalue for i in range(4)]
    p.append(stats.kstest(_rotation_angle(q), lambda w: (w - np.sin(w)) / np.pi).pvalue)
    c_bo = np.asarray(attitude.dcm(q))
    p.append(stats.kstest(c_bo[:, 0, 0], stats.uniform(-1, 2).cdf).pvalue)
    return p


def test_so3_sampler_is_uniform():
    n = 4000
    q = np.asarray(sweep.sample_so3(jax.random.key(11), (n,)))
    assert min(_haar_tests(q)) > 1e-3
    # the cap sampler at 180 deg is Haar too (an independent construction)
    qv = np.asarray(sweep.sample_vertical(jax.random.key(12), 180.0, (n,)))
    assert min(_haar_tests(qv)) > 1e-3
    # and at 30 deg the boom is uniform over the cap: cos(off-vertical) uniform on [cos 30, 1]
    q30 = np.asarray(attitude.dcm(sweep.sample_vertical(jax.random.key(13), 30.0, (n,))))
    lo = math.cos(math.radians(30))
    assert q30[:, 0, 0].min() >= lo - 1e-12
    assert stats.kstest(q30[:, 0, 0], stats.uniform(lo, 1 - lo).cdf).pvalue > 1e-3
    # the test has power: Euler angles drawn uniformly are not uniform rotations
    u = np.random.default_rng(1).random((n, 3))
    bad = attitude.quat_from_dcm(
        attitude.rpy_dcm(np.pi * (u[:, 0] - 0.5), 2 * np.pi * u[:, 1], 2 * np.pi * u[:, 2])
    )
    assert min(_haar_tests(np.asarray(bad))) < 1e-6


# ------------------------------------------------------------------------------------------------
# the settling test


def test_settling_time_on_synthetic_series():
    t = np.arange(0.0, 100.0, 1.0)  # samples every 1 s, window 10 s
    st = lambda v, thr=1.0, w=10.0: float(sweep.settling_time(t, v, thr, w))
    assert st(np.zeros_like(t)) == 0.0  # below from the start
    assert st(np.full_like(t, 2.0)) == math.inf  # never below
    # exponential decay 5 e^(-t/10) crosses 1 at t = 10 ln 5 = 16.09: the next sample, 17 s
    assert st(5.0 * np.exp(-t / 10.0)) == 17.0
    # a dip below for 5 s is not enough; a run of exactly the window is (>=)
    v = np.full_like(t, 2.0)
    v[20:25] = 0.0
    v[40:51] = 0.0  # 40..50: 10 s from first to last sample
    assert st(v) == 40.0
    v[50] = 2.0  # 40..49: 9 s only
    assert st(v) == math.inf
    # settled, then kicked out: the first settling time stands
    v = np.zeros_like(t)
    v[60:] = 5.0
    assert st(v) == 0.0
    # below only at the end, for less than a window: not settled within the series
    v = np.full_like(t, 2.0)
    v[95:] = 0.0
    assert st(v) == math.inf
    # NaN counts as above; the threshold is strict
    v = np.zeros_like(t)
    v[5] = np.nan
    assert st(v) == 6.0
    assert st(np.ones_like(t)) == math.inf


# ------------------------------------------------------------------------------------------------
# invariance: chunk size, resume, device count, seed


@pytest.mark.slow
def test_results_do_not_depend_on_chunk_size_or_resume(reference, tmp_path):
    out = tmp_path / "sweep"
    seen = []

    def stop_after_first(i, result):
        seen.append(i)
        if i == 0:
            raise KeyboardInterrupt  # the sweep is killed after its first chunk

    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(spec(chunk=4), out, progress=False, on_chunk=stop_after_first, plots=False)
    assert (out / "chunk-000000.npz").exists() and not (out / "chunk-000001.npz").exists()
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["chunks_done"] == [0] and not manifest["complete"]
    partial = sweep.load_sweep(out)  # the finished chunk is readable on its own
    assert partial.summary["n"] == 4
    with pytest.raises(ValueError) as info:  # no silent overwrite
        sweep.run_sweep(spec(chunk=4), out, progress=False)
    # the Python API's message names its own arguments, not the command line's flags
    message = str(info.value)
    assert message.startswith(f"out={out}: holds a sweep already") and "pass resume=True" in message
    assert "--" not in message.replace(str(out), "")
    with pytest.raises(ValueError) as info:
        sweep.run_sweep(spec(chunk=4, seed=9), out, resume=True, progress=False)
    message = str(info.value)
    assert message.startswith("resume=True:") and "seed is 3, requested 9" in message
    assert "another out folder" in message and "--" not in message.replace(str(out), "")
    with pytest.raises(ValueError, match=r"^resume=True: .* nothing to resume$"):
        sweep.run_sweep(spec(chunk=4), tmp_path / "none", resume=True, progress=False)

    def resume():
        seen.clear()
        return sweep.run_sweep(
            spec(chunk=4),
            out,
            resume=True,
            progress=False,
            on_chunk=lambda i, r: seen.append(i),
            plots=False,
        )

    resumed = resume()
    assert seen == [1]  # only the missing chunk ran
    assert_same(resumed.members, reference.members)  # chunk size 4 + resume == one chunk of 6

    # losing a chunk file (or a crash while writing it) costs that chunk only
    (out / "chunk-000000.npz").unlink()
    again = resume()
    assert seen == [0]
    assert_same(again.members, resumed.members, exact=True)
    assert_same(sweep.load_sweep(out).members, resumed.members, exact=True)


@pytest.mark.slow
def test_same_seed_same_numbers_other_seed_other_numbers(reference):
    again = sweep.run_sweep(spec(), progress=False)
    assert_same(again.members, reference.members, exact=True)
    other = sweep.run_sweep(spec(seed=4), progress=False)
    assert not np.any(
        other.members["final_amplitude_deg"] == reference.members["final_amplitude_deg"]
    )


@pytest.mark.slow
def test_eight_fake_cpu_devices_give_the_same_numbers(reference, tmp_path):
    script = textwrap.dedent(f"""
        import jax, numpy as np
        jax.config.update("jax_enable_x64", True)
        from hystjax import sweep
        from hystjax.sweep import sharding
        assert jax.device_count() == 8, jax.devices()
        spec = sweep.SweepSpec("nwl", n=6, seed=3, chunk=6, vary={VARY!r}, **{SMALL!r})
        result = sweep.run_sweep(spec, {str(tmp_path / "sweep8")!r}, progress=False, plots=False)
        assert result.manifest["devices"]["count"] == 8
        d = sweep.draw(spec, np.arange(6))
        setup = sweep.prepare(spec)
        out = sharding.runner(setup.static, sweep.device_mesh())(
            setup.base, jax.tree_util.tree_map(lambda x: np.concatenate([x, x[:2]]), d))
        print("shards", len(out["final_amplitude_deg"].sharding.device_set))
    """)
    env = {
        **os.environ,
        # the session's CPU settings (conftest) and eight host devices
        "XLA_FLAGS": f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count=8",
        "JAX_PLATFORMS": "cpu",
    }
    proc = subprocess.run(
        [sys.executable, "-c", script],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "shards 8" in proc.stdout  # the batch really was split over 8 devices
    eight = sweep.load_sweep(tmp_path / "sweep8")
    # one member per device compiles differently from six on one: equal to rounding
    assert_same(eight.members, reference.members)


@pytest.mark.skipif(
    not os.environ.get("HYSTJAX_TEST_MULTIPROCESS"),
    reason="two jax.distributed processes on localhost (about 20 s more); "
    "set HYSTJAX_TEST_MULTIPROCESS=1",
)
def test_two_processes_through_jax_distributed_give_the_same_numbers(reference, tmp_path):
    import socket

    with socket.socket() as sock:
        sock.bind(("localhost", 0))
        port = sock.getsockname()[1]
    script = textwrap.dedent(f"""
        import sys, jax
        jax.config.update("jax_enable_x64", True)
        jax.distributed.initialize("localhost:{port}", num_processes=2, process_id=int(sys.argv[1]))
        from hystjax import sweep
        assert jax.process_count() == 2 and jax.device_count() == 2
        spec = sweep.SweepSpec("nwl", n=6, seed=3, chunk=4, vary={VARY!r}, **{SMALL!r})
        sweep.run_sweep(spec, {str(tmp_path / "multi")!r}, progress=False, plots=False)
    """)
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    env.pop("XLA_FLAGS", None)
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", script, str(i)], env=env, stderr=subprocess.PIPE, text=True
        )
        for i in range(2)
    ]
    errs = [p.communicate(timeout=300)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], errs
    multi = sweep.load_sweep(tmp_path / "multi")
    assert multi.manifest["devices"] == {"count": 2, "platform": "cpu", "processes": 2}
    assert_same(multi.members, reference.members)


@pytest.mark.slow
def test_members_sharing_the_orbit_compute_it_once_and_get_their_own_runs():
    """Without drawn epochs the sweep takes every member's environment from the base orbit at
    the block's time, one number for all of them (``_Static.shared_orbit``); the program that
    gives each member its own orbit and reads its own time from its state gives the same
    results on the same draws, to rounding (the two programs round the block times and fuse the
    arithmetic differently)."""
    s = spec()
    setup = sweep.prepare(s)
    assert setup.static.shared_orbit and not sweep.prepare(
        spec(vary={**VARY, "epoch_offset_days": "uniform(0, 365)"})).static.shared_orbit
    d = sweep.draw(s, [0, 1, 2])
    own = setup._replace(static=dataclasses.replace(setup.static, shared_orbit=False))
    assert_same(sweep.run_members(setup, d, batch=6), sweep.run_members(own, d, batch=6), rtol=1e-8)


# ------------------------------------------------------------------------------------------------
# physics of single releases


def test_small_angle_release_stays_small_and_near_inverted_release_is_flagged():
    s = spec(angle_threshold_deg=12.0)  # thresholds are arrays: the same compiled program
    setup = sweep.prepare(s)
    d = sweep.draw(s, [0, 1, 2])
    pitches = (5.0, 178.0, 90.0)  # deg, at rest in the orbital frame
    q = [
        np.asarray(attitude.quat_from_dcm(attitude.rpy_dcm(0.0, math.radians(p), 0.0)))
        for p in pitches
    ]
    d = dataclasses.replace(d, q_bo=np.stack(q), rates_deg_s=np.zeros((3, 3)))
    m = sweep.run_members(setup, d, batch=6)
    np.testing.assert_allclose(m["initial_off_vertical_deg"], [5.0, 178.0, 90.0], atol=1e-9)
    assert not m["nonfinite"].any()
    # 5 deg: the gravity-gradient libration stays small (the 0.06 eccentricity forces a few deg)
    assert np.all(m["envelope_max_off_vertical_deg"][0] < 15.0)
    assert m["settling_time_s"][0] == 0.0 and not m["inverted"][0]
    # 178 deg: the boom hangs down and stays there, captured upside-down
    assert m["inverted"][1] and m["final_min_off_vertical_deg"][1] > 165.0
    assert m["final_amplitude_about_captured_deg"][1] < 15.0 and math.isinf(m["settling_time_s"][1])
    # 90 deg (boom horizontal): neither settled nor inverted within 3 orbits
    assert not m["inverted"][2] and math.isinf(m["settling_time_s"][2])
    # nwl turns slowly: every member's rate is below 1 deg/s all along
    assert np.all(m["rate_settling_time_s"] == 0.0) and np.all(m["envelope_max_rate_deg_s"] < 1.0)


# ------------------------------------------------------------------------------------------------
# the command line


def run_main(argv, capsys):
    tb = ""
    try:
        code = cli.main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    except Exception:  # noqa: BLE001 - a traceback is a failure, reported via err
        code, tb = "exception", traceback.format_exc()
    out, err = capsys.readouterr()
    return code, out, err + tb


def sweep_argv(out, *extra, seed=3):
    vary = [f"{k}={v}" for k, v in VARY.items()]
    return [
        "sweep",
        "--preset",
        "nwl",
        "--n",
        "6",
        "--seed",
        str(seed),
        "--chunk",
        "4",
        "--out",
        out,
        *CLI_SMALL,
        "--vary",
        *vary,
        *extra,
    ]


@pytest.mark.slow
def test_cli_writes_the_files_and_refuses_a_mismatched_resume(reference, tmp_path, capsys):
    out = tmp_path / "cli"
    code, _, err = run_main(sweep_argv(out), capsys)
    assert code == 0, err
    names = {p.name for p in out.iterdir()}
    assert {
        "manifest.json",
        "chunk-000000.npz",
        "chunk-000001.npz",
        "results.npz",
        "members.csv",
        "summary.json",
        "settling.png",
        "envelopes.png",
        "outcomes.png",
    } <= names
    assert not [n for n in names if n.endswith(".tmp")]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["complete"] and manifest["chunks_done"] == [0, 1]
    for key, value in {
        "preset": "nwl",
        "seed": 3,
        "n": 6,
        "orbits": 3,
        "chunk": 4,
        "metric": "off_vertical",
        "format": sweep.FORMAT_TAG,
    }.items():
        assert manifest[key] == value
    assert manifest["vary"]["rates_deg_s"] == "normal(0.0, 0.02)" and manifest["version"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n"] == 6 and 0.0 <= summary["fraction_inverted"] <= 1.0
    lines = [ln for ln in (out / "members.csv").read_text().splitlines() if not ln.startswith("#")]
    assert lines[0].startswith("member [1],settling_time_orbits [orbits]") and len(lines) == 7
    for png in ("settling.png", "envelopes.png", "outcomes.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with np.load(out / "results.npz") as z:
        assert_same({k: z[k] for k in z.files}, reference.members)
    assert "off-vertical below 15 deg" in err  # the default threshold

    # resuming a finished sweep with the same settings is a no-op that succeeds
    code, _, err = run_main(sweep_argv(out, "--resume"), capsys)
    assert code == 0, err
    # other settings: one line naming what differs, exit 2, nothing changed
    before = (out / "manifest.json").read_text()
    for extra, words in (
        (["--resume"], "--seed is 3, requested 9"),
        (["--resume", "--chunk", "3"], "--chunk is 4, requested 3"),
    ):
        code, _, err = run_main(sweep_argv(out, *extra, seed=9 if "seed" in words else 3), capsys)
        assert code == 2 and err.count("\n") == 1 and err.startswith("hystjax: error: --resume:"), (
            err
        )
        assert words in err and "another --out" in err and "Traceback" not in err
        assert "resume=True" not in err and "out=" not in err
    assert (out / "manifest.json").read_text() == before
    code, _, err = run_main(sweep_argv(tmp_path / "none", "--resume"), capsys)
    assert code == 2 and "nothing to resume" in err and err.count("\n") == 1
    code, _, err = run_main(sweep_argv(out), capsys)  # no --resume on a used folder
    assert code == 2 and err.count("\n") == 1, err
    assert (
        err.startswith(f"hystjax: error: --out {out}: holds a sweep already")
        and "use --resume" in err
    )


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--vary", "rates_deg_s=gauss(0,1)"], ["--vary rates_deg_s=gauss(0,1)"]),
        (["--vary", "colour=1"], ["colour"]),
        (["--n", "0"], ["--n", "0"]),
        (["--chunk", "-2"], ["--chunk", "-2"]),
        (["--threshold-deg", "120"], ["--threshold-deg", "120"]),
        (["--preset", "nope"], ["--preset", "nope"]),
        (["--orbits", "0.5"], ["--orbits 0.5", "whole orbit"]),
        (["--orbits", "nan"], ["--orbits nan", "finite"]),
        (["--orbits", "-2"], ["--orbits -2", "positive"]),
        (["--orbits", "three"], ["--orbits", "three"]),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys, extra, words):
    code, _, err = run_main(sweep_argv(tmp_path / "x", *extra), capsys)
    assert code == 2 and err.count("\n") == 1 and err.startswith("hystjax: error:"), err
    assert "Traceback" not in err
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "x").exists()


# ------------------------------------------------------------------------------------------------
# a fractional number of orbits


@pytest.fixture(scope="module")
def fractional():
    """The reference's 6 members run for 2.5 orbits (same seed, same step)."""
    return sweep.run_sweep(spec(orbits=2.5), progress=False)


@pytest.mark.slow
def test_fractional_orbits_keep_the_envelopes_of_the_whole_orbits(reference, fractional):
    setup = sweep.prepare(spec(orbits=2.5))
    assert setup.static.orbits == 2 and 2 * setup.static.tail_blocks == setup.blocks_per_orbit
    ref, part = reference.members, fractional.members
    for k in ref:
        if k.startswith("envelope_"):  # the first two orbits of the 3-orbit run, bit for bit
            assert part[k].shape[1] == 2, k
            np.testing.assert_array_equal(part[k], ref[k][:, :2], err_msg=k)
    # "final" is the last whole orbit: the second, not the partial third
    np.testing.assert_array_equal(
        part["final_amplitude_deg"], ref["envelope_max_off_vertical_deg"][:, 1]
    )
    np.testing.assert_array_equal(part["final_rate_deg_s"], ref["envelope_max_rate_deg_s"][:, 1])
    np.testing.assert_array_equal(part["initial_off_vertical_deg"], ref["initial_off_vertical_deg"])
    assert fractional.summary["orbits"] == 2.5
    # an integral number of orbits is the same sweep (manifest, digest, resume) as before
    assert spec(orbits=3.0).manifest_key() == spec().manifest_key()
    assert '"orbits": 3,' in json.dumps(spec(orbits=3.0).manifest_key())


@pytest.mark.slow
def test_settling_is_found_in_the_partial_last_orbit():
    # member 0: released at rest 15 deg off the vertical in pitch. Its largest off-vertical
    # angle over one orbit, at best, is 19.2 deg for the orbits ending by t = 2 orbits and
    # 16.8 deg for those ending by 2.5 (the simulator's samples every block): below 18 deg for
    # a whole orbit it first stays from a time between 1 and 1.5 orbits, seen only in a run
    # longer than 2 orbits
    q = attitude.quat_from_dcm(attitude.rpy_dcm(0.0, math.radians(15.0), 0.0))
    d = sweep.draw(spec(), np.arange(6))
    d = dataclasses.replace(
        d,
        q_bo=np.concatenate([np.asarray(q)[None], d.q_bo[1:]]),
        rates_deg_s=np.concatenate([np.zeros((1, 3)), d.rates_deg_s[1:]]),
        rod_moment_scale=np.concatenate([[1.0], d.rod_moment_scale[1:]]),
    )
    run = lambda orbits: sweep.run_members(
        sweep.prepare(spec(orbits=orbits, angle_threshold_deg=18.0)), d, batch=6
    )
    three, part = run(3), run(2.5)
    assert 1.0 < three["settling_time_orbits"][0] <= 1.5
    assert part["settling_time_s"][0] == three["settling_time_s"][0]
    np.testing.assert_array_equal(
        part["envelope_max_off_vertical_deg"], three["envelope_max_off_vertical_deg"][:, :2]
    )


def test_cli_accepts_fractional_orbits_and_writes_the_provenance(fractional, tmp_path, capsys):
    out = tmp_path / "cli25"
    argv = sweep_argv(out, "--orbits", "2.5", "--chunk", "6")
    code, _, err = run_main(argv, capsys)
    assert code == 0, err
    assert "6 members x 2.5 orbits" in err
    with np.load(out / "results.npz") as z:
        assert_same({k: z[k] for k in z.files}, fractional.members, exact=True)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["orbits"] == 2.5
    code, _, err = run_main(sweep_argv(out, "--orbits", "2.5", "--chunk", "6", "--resume"), capsys)
    assert code == 0, err

    # the reference-curve table's provenance, the version, preset and seed in both files
    curves = presets.PRESETS["nwl"]["spacecraft"]["curves"]
    text = presets.embedded_curves_file(curves).provenance
    from hystjax import __version__

    summary = json.loads((out / "summary.json").read_text())
    assert summary["provenance"]["curves_provenance"] == text
    assert summary["provenance"]["curves"] == curves
    assert summary["provenance"]["hystjax_version"] == __version__
    assert (summary["provenance"]["preset"], summary["provenance"]["seed"]) == ("nwl", 3)
    csv_text = (out / "members.csv").read_text()
    head, body = csv_text.split("\nmember [1],", 1)
    comments = head.splitlines()
    assert all(ln.startswith("# ") for ln in comments)
    assert f"# curves_provenance: {' '.join(text.split())}" in comments
    assert f"# hystjax_version: {__version__}" in comments
    assert "# preset: nwl" in comments and "# seed: 3" in comments
    rows = np.genfromtxt(
        out / "members.csv", delimiter=",", comments="#", skip_header=len(comments) + 1
    )
    assert rows.shape == (6, len(body.splitlines()[0].split(",")) + 1)
    np.testing.assert_array_equal(rows[:, 0], np.arange(6))
    assert sweep.load_sweep(out).summary["provenance"] == summary["provenance"]


@pytest.mark.slow
def test_cli_sweeps_rods_of_a_model_file_and_names_it(reference, tmp_path, capsys):
    """--curves FILE: every member's rods are that file's model (a Preisach table at the nwl
    table's scale); the provenance names the file and the model, and the numbers are not the
    preset table's. A file that is not a model is refused in one line."""
    from helpers import preisach_at_scale

    from hystjax import modelfile

    table = presets.build(presets.get("nwl")).params.spacecraft.rod_model
    path = tmp_path / "preisach.json"
    modelfile.save_model_file(path, preisach_at_scale(float(table.h_tip), float(table.b_tip)),
                              provenance="test: the surrogate's Everett function")
    out = tmp_path / "with-model"
    code, _, err = run_main(sweep_argv(out, "--curves", path, "--chunk", "6"), capsys)
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["provenance"]["curves"] == str(path)
    assert summary["provenance"]["rod_model"] == "preisach"
    assert summary["provenance"]["curves_provenance"] == "test: the surrogate's Everett function"
    with np.load(out / "results.npz") as z:
        assert not np.allclose(z["final_amplitude_deg"], reference.members["final_amplitude_deg"])
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "hystjax-rod-model/1", "model": "nope"}')
    code, _, err = run_main(sweep_argv(tmp_path / "y", "--curves", bad), capsys)
    assert code == 2 and err.count("\n") == 1 and str(bad) in err, err


def test_an_integer_orbits_manifest_resumes_from_the_cli(reference, tmp_path, capsys):
    out = tmp_path / "old"

    def stop(i, result):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(spec(chunk=4), out, progress=False, on_chunk=stop, plots=False)
    assert '"orbits": 3,' in (out / "manifest.json").read_text()
    inode = (out / "chunk-000000.npz").stat().st_ino
    code, _, err = run_main(sweep_argv(out, "--resume", "--no-progress"), capsys)
    assert code == 0, err
    assert (out / "chunk-000000.npz").stat().st_ino == inode  # the finished chunk was kept
    assert_same(sweep.load_sweep(out).members, reference.members)


# ------------------------------------------------------------------------------------------------
# plots


def _texts_inside(fig):
    """Draw ``fig``; its titles, axis labels, texts and legends lie inside the figure."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    box = fig.bbox
    texts = [fig._suptitle] if fig._suptitle is not None else []
    for ax in fig.axes:
        texts += [ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label]
        texts += list(ax.texts) + (ax.get_legend().get_texts() if ax.get_legend() else [])
    texts = [t for t in texts if t.get_visible() and t.get_text().strip()]
    assert texts
    for t in texts:
        e = t.get_window_extent(renderer)
        assert box.x0 - 0.5 <= e.x0 and e.x1 <= box.x1 + 0.5, t.get_text()
        assert box.y0 - 0.5 <= e.y0 and e.y1 <= box.y1 + 0.5, t.get_text()


def _visible_ticks(axis):
    lo, hi = sorted(axis.get_view_interval())
    return [x for x in axis.get_ticklocs() if lo - 1e-9 <= x <= hi + 1e-9]


def test_sweep_plots_fit_their_titles_and_count_in_integers(reference):
    long = spec(
        vary={
            **VARY,
            "epoch_offset_days": "uniform(0, 365)",
            "pitch_deg": "normal(0,5)",
            "attitude": "rpy",
            "inertia_yy_scale": "loguniform(0.8, 1.25)",
        }
    )
    members = dict(reference.members)
    members["settling_time_orbits"] = np.array([0.5, 1.2, 1.3, np.inf, 2.0, 0.1])
    summary = sweep.summarize(members, long)
    title = sweep_plots._title(summary)  # the default title: preset, size, seed and distributions
    assert len(title) > 200 and title.startswith("nwl: 6 members, 3 orbits, seed 3; attitude=rpy")
    figures = sweep.sweep_figures(members, summary)
    assert figures["envelopes.png"].axes[0].get_title().replace("\n", " ") == title
    assert set(figures) == {"settling.png", "envelopes.png", "outcomes.png"}
    for fig in figures.values():
        _texts_inside(fig)
    hist = figures["settling.png"].axes[0]
    counts = [_visible_ticks(hist.yaxis)]
    counts += [_visible_ticks(figures[n].axes[0].xaxis) for n in ("envelopes.png", "outcomes.png")]
    for ticks in counts:
        assert len(ticks) >= 2 and all(float(x).is_integer() for x in ticks), ticks
    assert _visible_ticks(figures["envelopes.png"].axes[0].xaxis) == [1.0, 2.0, 3.0]


def test_settling_plot_says_when_no_member_settled(reference, tmp_path):
    members = dict(reference.members, settling_time_orbits=np.full(6, np.inf))
    fig = sweep.sweep_figures(members, reference.summary, title="t")["settling.png"]
    _texts_inside(fig)
    hist = fig.axes[0]
    said = " ".join(" ".join(t.get_text().split()) for t in hist.texts)
    assert "no member settled within 3 orbits" in said and "15 deg" in said
    assert len(hist.get_yticks()) == 0 and not hist.patches  # no empty bars, no fake counts
    paths = sweep.plot_sweep(members, reference.summary, tmp_path, title="t")
    assert [p.name for p in paths] == ["settling.png", "envelopes.png", "outcomes.png"]


def test_envelope_plot_shows_the_nearer_vertical_the_threshold_and_a_linear_rate_decline(reference):
    members = dict(reference.members)
    # one member captured upside-down (160-175 deg off the zenith), one librating upright
    members["envelope_max_off_vertical_deg"] = members["envelope_max_off_vertical_deg"].copy()
    members["envelope_min_off_vertical_deg"] = members["envelope_min_off_vertical_deg"].copy()
    members["envelope_max_off_vertical_deg"][0] = [175.0, 174.0, 173.0]
    members["envelope_min_off_vertical_deg"][0] = [160.0, 162.0, 164.0]
    members["envelope_max_off_vertical_deg"][1] = [40.0, 35.0, 30.0]
    members["envelope_min_off_vertical_deg"][1] = [1.0, 1.0, 1.0]
    near = sweep.nearer_vertical_envelope_deg(members)
    np.testing.assert_array_equal(near[0], [20.0, 18.0, 16.0])  # 180 - min: its libration
    np.testing.assert_array_equal(near[1], [40.0, 35.0, 30.0])

    def check(fig, threshold_label):
        ax = fig.axes[0]
        _texts_inside(fig)
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert threshold_label in labels, labels
        fig.canvas.draw()
        legend = ax.get_legend().get_window_extent()
        assert legend.x0 >= ax.get_window_extent().x1  # outside the data
        return ax

    ax = check(
        sweep.sweep_figures(members, reference.summary)["envelopes.png"],
        "threshold 15 deg (settled below)",
    )
    median = next(line for line in ax.get_lines() if line.get_label() == "median")
    # the median of 6 members as summary.json's p50: the lower middle one, the 3rd smallest
    np.testing.assert_array_equal(median.get_ydata(), np.sort(near, axis=0)[2])

    # the rate metric: a 14 % decline is drawn on a linear axis from 0, a decay over two decades
    # on a log axis
    rate = dict(reference.summary, metric="rate")
    decline = 30.0 * np.linspace(1.0, 0.86, 3)[None, :] * np.linspace(0.8, 1.2, 6)[:, None]
    ax = check(
        sweep.sweep_figures(dict(members, envelope_max_rate_deg_s=decline), rate)["envelopes.png"],
        "threshold 1 deg/s (settled below)",
    )
    assert ax.get_yscale() == "linear" and ax.get_ylim()[0] == 0
    decay = 30.0 * np.array([1.0, 0.1, 0.01])[None, :] * np.ones((6, 1))
    ax = check(
        sweep.sweep_figures(dict(members, envelope_max_rate_deg_s=decay), rate)["envelopes.png"],
        "threshold 1 deg/s (settled below)",
    )
    assert ax.get_yscale() == "log"
