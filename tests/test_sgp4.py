"""hystjax.sgp4 against the reference ``sgp4`` package (Vallado's code, the AIAA 2006-6753
revision) on the near-Earth element sets of its verification file SGP4-VER.TLE, the element-set
readers (TLE, and OMM in JSON, CSV and XML as the package's exporter writes them), gradients
against finite differences, and bad files named in one line."""

from __future__ import annotations

import itertools
import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hystjax import sgp4

sgp4_ref = pytest.importorskip("sgp4", reason="the reference sgp4 package ([test] extra)")
from sgp4.api import WGS72, Satrec  # noqa: E402

VERIFICATION = os.path.join(os.path.dirname(sgp4_ref.__file__), "SGP4-VER.TLE")
CBERS2 = ("1 28057U 03049A   06177.78615833  .00000060  00000-0  35940-4 0  1836",
          "2 28057  98.4283 247.6961 0000884  88.1964 271.9322 14.35478080140550")


def _verification_sets():
    """(line 1, line 2) of every set in SGP4-VER.TLE with a valid checksum (line 2 carries the
    verification run's start, stop and step after column 69)."""
    with open(VERIFICATION) as fh:
        lines = [line.rstrip("\n") for line in fh if not line.startswith("#") and line.strip()]
    sets = []
    for a, b in itertools.pairwise(lines):
        if a.startswith("1 ") and b.startswith("2 "):
            sets.append((a[:69], b[:69]))
    return sets


def test_near_earth_sets_agree_with_the_sgp4_package_to_a_millimetre_over_a_day():
    near, deep = 0, 0
    t = np.linspace(0.0, 86400.0, 145)  # every 10 min
    run = jax.jit(lambda c: sgp4.position_velocity(c, t))
    for line1, line2 in _verification_sets():
        try:
            elements = sgp4.parse_tle(line1, line2)
        except sgp4.ElementSetError as exc:
            if "deep-space" in str(exc):
                deep += 1
                continue
            assert "checksum" in str(exc)  # the file's deliberately broken cases
            continue
        near += 1
        sat = Satrec.twoline2rv(line1, line2, WGS72)
        assert float(elements.epoch) == pytest.approx(
            sat.jdsatepoch - 2451545.0 + sat.jdsatepochF, abs=1e-9)  # days: 0.1 ms
        r, v = (np.asarray(x) for x in run(sgp4.initialize(elements)))
        checked = 0
        for k, tk in enumerate(t):
            error, r_ref, v_ref = sat.sgp4_tsince(tk / 60.0)
            if error:  # decayed or beyond the model: ours is NaN there
                assert np.all(np.isnan(r[k])), (line1[2:7], tk, error)
                continue
            assert np.linalg.norm(r[k] - np.asarray(r_ref) * 1e3) < 1e-3, (line1[2:7], tk)
            assert np.linalg.norm(v[k] - np.asarray(v_ref) * 1e3) < 1e-6, (line1[2:7], tk)
            checked += 1
        assert checked >= 10, line1[2:7]
    assert near == 9 and deep >= 20  # 00005 06251 22312 28057 28350 28872 29141 29238 88888


def test_tle_omm_json_csv_and_xml_give_the_same_elements(tmp_path):
    from sgp4 import exporter

    sat = Satrec.twoline2rv(*CBERS2)
    record = exporter.export_omm(sat, "CBERS 2")
    (tmp_path / "c.tle").write_text("CBERS 2\n" + "\n".join(CBERS2) + "\n")
    (tmp_path / "c.json").write_text(json.dumps([record]))
    keys = list(record)
    (tmp_path / "c.csv").write_text(",".join(keys) + "\n" + ",".join(str(record[k]) for k in keys) + "\n")
    body = "".join(f"<{k}>{record[k]}</{k}>" for k in keys)
    (tmp_path / "c.xml").write_text(f'<?xml version="1.0"?><ndm><omm><body><segment><data>{body}'
                                    "</data></segment></body></omm></ndm>")
    reference, name = sgp4.read(tmp_path / "c.tle")
    assert name == "CBERS 2"
    for suffix in ("json", "csv", "xml"):
        elements, name = sgp4.read(tmp_path / f"c.{suffix}")
        assert name == "CBERS 2", suffix
        for field in ("mean_motion", "eccentricity", "inclination", "raan", "arg_perigee",
                      "mean_anomaly", "bstar"):
            assert float(getattr(elements, field)) == pytest.approx(
                float(getattr(reference, field)), rel=1e-12), (suffix, field)
        assert float(elements.epoch) == pytest.approx(float(reference.epoch), abs=1e-10)


def test_the_position_has_the_gradient_of_its_finite_differences():
    """d r / d (B*, mean motion, eccentricity) six hours on, forward and reverse mode."""
    base = sgp4.parse_tle(*CBERS2)

    def x_at_6h(theta):
        el = base.__class__(**{**base.__dict__, "bstar": theta[0], "mean_motion": theta[1],
                               "eccentricity": theta[2]})
        return sgp4.position_velocity(sgp4.initialize(el), 21600.0)[0][0]

    theta = jnp.array([float(base.bstar) * 100, float(base.mean_motion), 0.01])
    grad = jax.grad(x_at_6h)(theta)
    fwd = jax.jacfwd(x_at_6h)(theta)
    np.testing.assert_allclose(grad, fwd, rtol=1e-10)
    for i, h in enumerate((1e-4, 1e-9, 1e-6)):
        e = np.zeros(3)
        e[i] = h
        fd = (x_at_6h(theta + e) - x_at_6h(theta - e)) / (2 * h)
        assert float(grad[i]) == pytest.approx(float(fd), rel=1e-5), i


def test_vmap_over_element_sets_is_each_set_alone():
    sets = [sgp4.parse_tle(a, b) for a, b in _verification_sets()[:40]
            if not _is_deep_or_broken(a, b)]
    batch = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *sets)
    r, _ = jax.vmap(lambda el: sgp4.position_velocity(sgp4.initialize(el), 3600.0))(batch)
    for k, el in enumerate(sets):
        np.testing.assert_allclose(r[k], sgp4.position_velocity(sgp4.initialize(el), 3600.0)[0],
                                   rtol=1e-13)


def _is_deep_or_broken(a, b):
    try:
        sgp4.parse_tle(a, b)
        return False
    except sgp4.ElementSetError:
        return True


@pytest.mark.parametrize("text, words", [
    ("1 28057U 03049A   06177.78615833  .00000060  00000-0  35940-4 0  1837\n" + CBERS2[1],
     "line 1 checksum is 7, the line sums to 6"),
    ("1 28057U\n2 28057", "line 1 must be 69 characters"),
    ("nothing here\n", "no two-line element set"),
    ('{"EPOCH": "2006-06-26T18:52:04", "MEAN_MOTION": 14.35}', "missing ECCENTRICITY"),
    (('[{"EPOCH": "2006-06-26", "MEAN_MOTION": "fast", "ECCENTRICITY": 0, "INCLINATION": 98, '
      '"RA_OF_ASC_NODE": 0, "ARG_OF_PERICENTER": 0, "MEAN_ANOMALY": 0, "BSTAR": 0}]'),
     "a field is not a number"),
    (('{"EPOCH": "2006-06-26", "MEAN_MOTION": 2.0, "ECCENTRICITY": 0.7, "INCLINATION": 63, '
      '"RA_OF_ASC_NODE": 0, "ARG_OF_PERICENTER": 270, "MEAN_ANOMALY": 0, "BSTAR": 0}'),
     "period 720.0 min (mean motion 2 rev/day) needs the deep-space model SDP4"),
    ("{not json", "not JSON"),
])
def test_bad_element_files_are_named_in_one_line(tmp_path, text, words):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(sgp4.ElementSetError) as info:
        sgp4.read(path)
    message = str(info.value)
    assert message.startswith(str(path)) and words in message and "\n" not in message


ISS = ("ISS (ZARYA)",
       "1 25544U 98067A   20119.50000000  .00001264  00000-0  30780-4 0  9993",
       "2 25544  51.6445 190.2093 0001363 264.4587  95.6274 15.49349755224384")


@pytest.mark.slow
def test_simulate_flies_a_tle_from_its_epoch_as_the_sgp4_package_does(tmp_path, capsys):
    from hystjax.cli import main

    tle = tmp_path / "iss.tle"
    tle.write_text("\n".join(ISS) + "\n")
    out = tmp_path / "run"
    rc = main(["simulate", "--preset", "quetzal1", "--orbits", "0.02", "--tle", str(tle),
               "--no-progress", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["preset"]["orbit"]["epoch_utc"] == "2020-04-28T12:00:00"
    assert summary["preset"]["orbit"]["t_counts_from"] == "the element set's epoch"
    lines = [line for line in (out / "trajectory.csv").read_text().splitlines()
             if not line.startswith("#")]
    header = lines[0].split(",")
    rows = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    t = rows[:, header.index("t [s]")]
    r = rows[:, [header.index(f"position_eci_{a} [m]") for a in "xyz"]]
    sat = Satrec.twoline2rv(ISS[1], ISS[2], WGS72)
    for tk, rk in zip(t, r):
        _, r_ref, _ = sat.sgp4_tsince(tk / 60.0)
        assert np.linalg.norm(rk - np.asarray(r_ref) * 1e3) < 1e-3


def test_simulate_names_a_bad_element_file(tmp_path, capsys):
    from hystjax.cli import main

    bad = tmp_path / "bad.tle"
    bad.write_text(ISS[0] + "\n" + ISS[1][:-1] + "0\n" + ISS[2] + "\n")
    for argv, words in ((["--tle", str(bad)], f"--tle {bad}: line 1 checksum is 0"),
                        (["--omm", str(bad)], f"--omm {bad}: missing EPOCH, MEAN_MOTION"),
                        (["--tle", str(tmp_path / "none.tle")], "cannot be read")):
        rc = main(["simulate", "--preset", "quetzal1", *argv, "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err
        assert rc == 2 and words in err and err.count("\n") == 1, err


def test_an_element_set_is_plain_preset_data_that_builds_the_same_orbit(tmp_path):
    from hystjax import environment, presets, simulator

    elements = sgp4.parse_tle(*ISS[1:])
    preset = presets.get("quetzal1")
    preset["orbit"] = {"sgp4": sgp4.to_dict(elements)}
    assert json.loads(json.dumps(preset)) == preset
    params, config, _, _ = presets.build(preset)
    t = jnp.linspace(0.0, 86400.0, 9)
    r, v = environment.state_eci(simulator.environment_plan(params, config), t)
    r_ref, v_ref = sgp4.position_velocity(sgp4.initialize(elements), t)
    np.testing.assert_allclose(r, r_ref, rtol=1e-13, atol=1e-6)  # m: the numbers round-trip
    np.testing.assert_allclose(v, v_ref, rtol=1e-13, atol=1e-9)
    with pytest.raises(sgp4.ElementSetError, match="orbit.sgp4: missing eccentricity"):
        presets.build({**preset, "orbit": {"sgp4": {k: 0.0 for k in sgp4.DICT_UNITS
                                                    if k != "eccentricity"}}})


@pytest.mark.slow
def test_a_sweep_flies_a_tle(tmp_path, capsys):
    from hystjax.cli import main

    tle = tmp_path / "iss.tle"
    tle.write_text("\n".join(ISS) + "\n")
    out = tmp_path / "sweep"
    rc = main(["sweep", "--preset", "quetzal1", "--n", "2", "--orbits", "1", "--dt", "2",
               "--tle", str(tle), "--no-progress", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 0, err
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["preset_data"]["orbit"]["object_name"] == "ISS (ZARYA)"
    assert manifest["preset_data"]["orbit"]["sgp4"]["mean_motion_rev_day"] == pytest.approx(
        15.49349755, rel=1e-12)
