"""fitting.datasheet: a rod's apparent reference table from (B_s, B_r, H_c) and l/d."""

import math

import numpy as np
import pytest

from fitting.datasheet import (
    HYMU80,
    SATURATION_FIELD_FACTOR,
    demag_factor_for,
    material_params,
    rod_table,
)
from fitting.surrogate import PreisachModel
from hystjax.curves import check_curves
from hystjax.design import demag_factor_spheroid

L, D, H_TIP = 0.095, 0.001, 0.6


@pytest.fixture(scope="module")
def hymu_rod():
    return rod_table(**HYMU80, length_m=L, diameter_m=D, h_tip_oe=H_TIP)


def _table_coercivity(table):
    """H (Oe) where curve 1 (the ascending major branch, H = X - H_tip) crosses B = 0."""
    c = np.asarray(table.coefficients, dtype=float)[0]
    h_tip = float(table.h_tip)
    roots = [r.real for r in np.polynomial.polynomial.polyroots(c)
             if abs(r.imag) < 1e-9 and 0.0 < r.real < 2.0 * h_tip]
    assert len(roots) == 1
    return roots[0] - h_tip


def test_material_saturation_loop_reproduces_datasheet():
    p = material_params(**{k: HYMU80[k] for k in ("b_sat_g", "b_rem_g", "h_c_oe")})
    model = PreisachModel(p)
    h_sat = SATURATION_FIELD_FACTOR * HYMU80["h_c_oe"]
    assert model.remanence(h_sat) == pytest.approx(HYMU80["b_rem_g"], rel=1e-6)
    assert model.coercivity(h_sat) == pytest.approx(HYMU80["h_c_oe"], rel=1e-6)
    assert float(model.tip(h_sat)) - h_sat == pytest.approx(HYMU80["b_sat_g"], rel=1e-3)
    # saturated: a deeper loop changes nothing
    assert model.coercivity(2 * h_sat) == pytest.approx(HYMU80["h_c_oe"], rel=1e-4)


def test_demag_factor_spheroid_and_number():
    assert demag_factor_for(L, D) == pytest.approx(float(demag_factor_spheroid(95.0)))
    m = 95.0  # long-spheroid asymptote (ln 2m - 1) / m^2
    assert demag_factor_for(L, D) == pytest.approx((math.log(2 * m) - 1) / m**2, rel=2e-3)
    assert demag_factor_for(L, D, 1e-4) == 1e-4
    with pytest.raises(ValueError):
        demag_factor_for(L, D, "nope")


def test_hymu80_rod_tip_is_sheared(hymu_rod):
    table, info = hymu_rod
    assert float(table.h_tip) == pytest.approx(H_TIP, rel=1e-6)
    assert float(table.b_tip) == pytest.approx(info.b_tip_g, rel=1e-6)
    assert info.d_m == pytest.approx(4.707e-4, rel=1e-3)
    # the apparent loop is sheared: B_tip / H_tip close to 1 / D_M (the material is far more
    # permeable than 1/D_M ~ 2100); the internal field takes the rest, a few % of h_tip
    assert float(table.b_tip) * info.d_m / H_TIP == pytest.approx(1.0, abs=0.04)
    assert info.h_tip_internal_oe + info.d_m * info.b_tip_g == pytest.approx(H_TIP, rel=1e-9)
    assert 0.0 < info.h_tip_internal_oe < 0.05 * H_TIP
    # a minor loop of the material: far from saturation
    assert info.b_tip_g < 0.25 * HYMU80["b_sat_g"]


def test_hymu80_rod_table_has_no_findings(hymu_rod):
    table, _ = hymu_rod
    assert check_curves(table) == []


def test_apparent_coercivity_is_the_internal_loops(hymu_rod):
    table, info = hymu_rod
    # at B = 0, H_e = H_i: the shear does not move the coercivity of the loop the rod runs ...
    assert _table_coercivity(table) == pytest.approx(info.hc_oe, rel=0.01)
    # ... which is a minor loop's, below the datasheet (saturation-loop) H_c
    assert info.hc_oe < HYMU80["h_c_oe"]
    # the remanence, by contrast, is sheared far down (H_i = -D_M B on the descending branch)
    assert info.br_apparent_g < 0.05 * info.br_internal_g
    b0 = np.polynomial.polynomial.polyval(float(table.h_tip), np.asarray(table.coefficients)[0])
    assert -b0 == pytest.approx(info.br_apparent_g, rel=0.1, abs=2.0)  # ascending: B(H=0) = -Br


def test_longer_rod_wider_loop_toward_datasheet():
    infos = [rod_table(**HYMU80, length_m=L, diameter_m=L / ld, h_tip_oe=H_TIP)
             for ld in (50, 95, 150, 1000)]
    d = [i.d_m for _, i in infos]
    b = [i.b_tip_g for _, i in infos]
    hc = [i.hc_oe for _, i in infos]
    assert np.all(np.diff(d) < 0) and np.all(np.diff(b) > 0) and np.all(np.diff(hc) > 0)
    # long-rod limit: the rod is driven to saturation and runs the datasheet loop
    last = infos[-1][1]
    assert last.hc_oe == pytest.approx(HYMU80["h_c_oe"], rel=0.01)
    assert last.br_internal_g == pytest.approx(HYMU80["b_rem_g"], rel=0.01)
    assert last.b_tip_g == pytest.approx(HYMU80["b_sat_g"], rel=0.01)
    # the 50 mm-ratio rod's table is clean too
    assert check_curves(infos[0][0]) == []


def test_cylinder_model_and_bad_input():
    table, info = rod_table(**HYMU80, length_m=L, diameter_m=D, h_tip_oe=H_TIP, demag="cylinder")
    assert info.d_m < demag_factor_for(L, D)  # fluxmetric cylinder factor below the spheroid's
    assert check_curves(table) == []
    with pytest.raises(ValueError):
        material_params(b_sat_g=1000.0, b_rem_g=2000.0, h_c_oe=0.01)
    with pytest.raises(ValueError):
        rod_table(**HYMU80, length_m=L, diameter_m=D, h_tip_oe=0.0)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["preisach", "flatley-henretty", "jiles-atherton"])
def test_the_datasheet_path_makes_every_model_of_the_same_rod(hymu_rod, name):
    """Each model fitted to the rod's generated branches traces its apparent major loop within
    a few per cent of B_tip, and a satellite with two such rods (the quetzal1 preset, tumbling
    at 25 deg/s) simulates to finite rates. The sheared loop of this long thin rod is nearly a
    line, which once let a Jiles-Atherton fit trace it with Js and a both near 1e308 (their
    ratio fixed): the major loop came out right, the calibration's envelopes NaN."""
    import dataclasses

    from fitting import models
    from fitting.calibrate import simulated_envelope
    from fitting.datasheet import rod_model
    from hystjax import presets, rodmodel

    _, info = hymu_rod
    model, same = rod_model(name, **HYMU80, length_m=L, diameter_m=D, h_tip_oe=H_TIP)
    assert same.d_m == info.d_m
    ex = models.experiments(list(info.branches), d_m=info.d_m)
    b = np.asarray(models.traced(model, ex.fields, ex.direction))
    major = ex.kinds.index("major-ascending")
    err = (b[major] - ex.measured[major])[ex.compared[major] > 0]
    print(f"\n{name}: major-loop RMS {np.sqrt(np.mean(err**2)) / ex.b_tip:.4f} of B_tip")
    assert np.sqrt(np.mean(err**2)) < 0.05 * ex.b_tip
    assert rodmodel.name_of(model) == name
    params, config, initial, _ = presets.build(presets.get("quetzal1"), rod_model=model)
    config = dataclasses.replace(config, dt=0.5)
    envelope = simulated_envelope({"rod_moment_scale": 1.0}, params, config, initial, "rates",
                                  300.0, 2)
    # the rods only take energy out: no axis turns faster than the release's whole rate
    release = np.linalg.norm(presets.get("quetzal1")["initial"]["rates_orbital_deg_s"])
    assert np.all(np.isfinite(envelope)) and np.all(envelope < 1.01 * release)
