"""A user's Gauss coefficients from a file (hystjax.shc): the packaged IGRF-14 written out as an
IAGA SHC file flies the packaged field; a one-epoch degree-1 file is the user's dipole of the
same coefficients; bad files and flags are named in one line."""

from __future__ import annotations

import dataclasses
import importlib.resources
import json

import jax.numpy as jnp
import numpy as np
import pytest

from hystjax import environment, geomag, presets, shc, simulator


def _igrf14_as_shc(path):
    """The packaged IGRF-14 in SHC form, as IAGA distributes it: the definitive epochs, then a
    last column predicted five years on from the secular variation."""
    doc = json.loads((importlib.resources.files("hystjax") / "data" / "igrf14.json").read_text())
    epochs = list(doc["epochs"])
    g, h = np.asarray(doc["g"]), np.asarray(doc["h"])
    end = epochs[-1] + 5.0
    g = np.concatenate([g, (g[-1] + 5.0 * np.asarray(doc["g_sv"]))[None]])
    h = np.concatenate([h, (h[-1] + 5.0 * np.asarray(doc["h_sv"]))[None]])
    times = epochs + [end]
    n_max = g.shape[-1] - 1
    lines = ["# IGRF-14 written back from hystjax/data/igrf14.json",
             f"1 {n_max} {len(times)} 2 1 {times[0]} {end}", " ".join(f"{t:.1f}" for t in times)]
    for n in range(1, n_max + 1):
        for m in range(n + 1):
            lines.append(f"{n} {m} " + " ".join(repr(float(v)) for v in g[:, n, m]))
            if m:
                lines.append(f"{n} {-m} " + " ".join(repr(float(v)) for v in h[:, n, m]))
    path.write_text("\n".join(lines) + "\n")
    return path


def test_the_packaged_igrf_written_as_shc_is_the_packaged_field(tmp_path):
    coeffs = shc.read_gauss_file(_igrf14_as_shc(tmp_path / "igrf14.shc"))
    assert coeffs.degree == 13
    rng = np.random.default_rng(2)
    x = rng.normal(size=(20, 3))
    x *= (6371.2 + rng.uniform(200, 2000, (20, 1))) / np.linalg.norm(x, axis=1, keepdims=True)
    for year in (1965.0, 2003.7, 2027.5, 2032.0):  # the last two after the last definitive epoch
        ours = geomag.igrf_field_ecef(x, year, coeffs=coeffs)
        packaged = geomag.igrf_field_ecef(x, year)
        np.testing.assert_allclose(ours, packaged, rtol=1e-11, atol=1e-9)  # nT


def test_a_one_epoch_degree_one_file_is_the_users_dipole(tmp_path):
    g10, g11, h11 = -29350.0, -1410.0, 4545.0
    path = tmp_path / "dipole.shc"
    path.write_text(f"1 1 1 2 0\n2020.0\n1 0 {g10}\n1 1 {g11}\n1 -1 {h11}\n")
    params, config, _, _ = presets.build(presets.get("quetzal1"))
    from_file = dataclasses.replace(config, field="igrf", field_file=str(path))
    dipole = dataclasses.replace(config, field="dipole", dipole_gauss_nT=(g10, g11, h11))
    t = jnp.linspace(0.0, 86400.0 * 400, 7)  # over a year: constant coefficients
    b_file = environment.at(simulator.environment_plan(params, from_file), t).b_eci
    b_dipole = environment.at(simulator.environment_plan(params, dipole), t).b_eci
    np.testing.assert_allclose(b_file, b_dipole, rtol=1e-10, atol=1e-18)  # T


@pytest.mark.parametrize("text, words", [
    ("2 13 2 2 1\n2020 2025\n", "not an SHC file"),
    ("2 1 1 2 0\n2020.0\n1 0 -29350\n1 1 -1410\n1 -1 4545\n", "N_MIN must be 1"),
    ("1 1 2 2 0\n2020.0 2025.0\n1 0 -29350\n1 1 -1410\n1 -1 4545\n",
     "line 3: 1 coefficients, expected 2 finite numbers"),
    ("1 1 1 2 0\n2020.0\n1 0 -29350\n1 1 -1410\n1 2 4545\n", "line 5: (n, m) = (1, 2) is outside"),
    ("1 1 1 2 0\n2020.0\n1 0 -29350\n1 1 -1410\n", "2 coefficients, expected 3 for degree 1"),
    ("1 1 1 2 0\n2020.0\n1 0 -29350\n1 1 x\n1 -1 4545\n", "line 4: expected 'n m' and 1 numbers"),
    ('{"format": "other"}', "format 'other', expected 'hystjax-igrf/1'"),
])
def test_bad_coefficient_files_are_named_in_one_line(tmp_path, text, words):
    path = tmp_path / "bad.shc"
    path.write_text(text)
    with pytest.raises(shc.GaussFileError) as info:
        shc.read_gauss_file(path)
    message = str(info.value)
    assert message.startswith(str(path)) and words in message and "\n" not in message


def test_the_file_goes_with_the_igrf_field_and_its_degree(tmp_path):
    path = tmp_path / "dipole.shc"
    path.write_text("1 1 1 2 0\n2020.0\n1 0 -29350\n1 1 -1410\n1 -1 4545\n")
    with pytest.raises(ValueError, match="field_file applies to the 'igrf' field only"):
        simulator.SimConfig(field="dipole", field_file=str(path))
    with pytest.raises(ValueError, match="field_degree 3: .*dipole.shc goes to degree 1"):
        simulator.SimConfig(field="igrf", field_degree=3, field_file=str(path))


def test_simulate_names_a_bad_gauss_file_flag(tmp_path, capsys):
    from hystjax.cli import main

    good = tmp_path / "dipole.shc"
    good.write_text("1 1 1 2 0\n2020.0\n1 0 -29350\n1 1 -1410\n1 -1 4545\n")
    bad = tmp_path / "bad.shc"
    bad.write_text("1 1 1 2 0\n2020.0\n1 0 -29350\n")
    for argv, words in ((["--gauss-file", str(good)], "applies to --field igrf only"),
                        (["--field", "igrf", "--gauss-file", str(bad)], "1 coefficients, expected 3"),
                        (["--field", "igrf", "--field-degree", "2", "--gauss-file", str(good)],
                         "goes to degree 1")):
        rc = main(["simulate", "--preset", "quetzal1", *argv, "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err
        assert rc == 2 and words in err and err.count("\n") == 1, err
