"""hystjax.design against the worked numbers of its two sources.

Glass = M. S. Glass, "Principles of Design of Magnetic Devices for Attitude Control of
Satellites", Bell System Technical Journal, 1967 (equation, table and section numbers are his).
GE = the 1964 General Electric HYSTOR report, section 3 and Appendix I.

Expected values are the numbers printed in the sources, cited where they appear. "To the
printed precision" means within half a unit of the last printed digit (``agrees``). Where a
printed number cannot be reproduced from the source's own formula and printed inputs, the test
says so, shows what the formula gives, and asserts the size of the discrepancy, so that the
discrepancy stays documented rather than hidden by a loose tolerance.
"""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

from hystjax import design
from hystjax.design import demag, spheres
from hystjax.design.conversions import INCH_M, MU0


def agrees(value: float, printed: float, unit: float) -> bool:
    """``value`` rounds to ``printed`` whose last printed digit has the place value ``unit``."""
    return abs(value - printed) <= 0.5 * unit * (1.0 + 1e-9)


# ------------------------------------------------------------------ Table I (conversions) ----


def test_table_i_conversion_factors():
    # Glass Table I: 1 Oe = 10^3/(4 pi) A-turn/m = 2.02 A-turn/in
    assert design.convert(1.0, "Oe", "A/m") == pytest.approx(1e3 / (4 * math.pi), rel=1e-14)
    assert agrees(design.convert(1.0, "Oe", "A-turn/in"), 2.02, 0.01)
    # 1 weber-meter = 10^10/(4 pi) emu = 8.85e3/(4 pi) lb-in per oersted
    assert design.convert(1.0, "Wb m", "emu") == pytest.approx(1e10 / (4 * math.pi), rel=1e-12)
    assert agrees(design.convert(1.0, "Wb m", "lb-in/Oe") * 4 * math.pi, 8.85e3, 0.01e3)
    # 1 newton-meter = 10^7 dyne-cm = 8.85 lb-in
    assert design.convert(1.0, "N m", "dyne cm") == pytest.approx(1e7, rel=1e-14)
    assert agrees(design.convert(1.0, "N m", "lb-in"), 8.85, 0.01)


def test_convert_refuses_mixed_quantities_and_unknown_units():
    with pytest.raises(
        ValueError, match=r"cannot convert 'lb-in' \(torque\) to 'A m\^2' \(magnetic moment\)"
    ):
        design.convert(1.0, "lb-in", "A m^2")
    with pytest.raises(ValueError, match="unknown from unit 'inch'"):
        design.convert(1.0, "inch", "m")
    with pytest.raises(ValueError, match="value must be finite"):
        design.convert(float("nan"), "in", "m")
    # round trips and a few exact definitions
    assert design.convert(
        design.convert(3.7, "lb-in/Oe", "A m^2"), "A m^2", "lb-in/Oe"
    ) == pytest.approx(3.7)
    assert design.convert(1.0, "in", "m") == 0.0254
    assert design.convert(1.0, "abohm cm", "ohm m") == pytest.approx(1e-11)
    assert design.convert(1.0, "dyne cm/Oe", "A m^2") == pytest.approx(1e-3)
    assert design.quantity_of("lb/in^3") == "density"


def test_moment_unit_is_torque_per_field():
    # 1 lb-in/Oe is the moment that feels 1 lb-in in a perpendicular field of 1 Oe: T = mu0 m H
    m = design.convert(1.0, "lb-in/Oe", "A m^2")
    torque = MU0 * m * design.convert(1.0, "Oe", "A/m")
    assert torque == pytest.approx(design.convert(1.0, "lb-in", "N m"), rel=1e-12)


# ------------------------------------------------------- section II: air-core coil, eq. 2 ----


def test_equatorial_coil_worked_example():
    # Glass section IV: 45 in spherical satellite, 0.2 lb-in/Oe, equatorial coil
    area = design.circle_area_in2(45.0)
    assert agrees(area, 1590.0, 1.0)  # "A = (pi/4)(45)^2 = 1590 in^2"
    ni = design.coil_ampere_turns(moment_lb_in_per_oe=0.2, area_in2=1590.0)
    assert agrees(ni, 210.0, 1.0)  # "NI = 1.667e6 / 1.590e3 x 0.2 = 210"
    p = design.mean_turn_length_in(45.0)
    assert agrees(p, 141.0, 1.0)  # "45 pi = 141 inches"
    # "power x weight = 0.119e-6 (141)^2 (210)^2 = 105": reproduced with the unrounded turn
    # length 45 pi = 141.37 in (104.9); the rounded 141 in would give 104.3.
    pw = design.winding_power_weight_w_lb(
        design.GLASS_ALUMINIUM, ampere_turns=210.0, mean_turn_length_in=p
    )
    assert agrees(pw, 105.0, 1.0)
    assert not agrees(
        design.winding_power_weight_w_lb(
            design.GLASS_ALUMINIUM, ampere_turns=210.0, mean_turn_length_in=141.0
        ),
        105.0,
        1.0,
    )
    # "power = 105/9 = 11.7 watts"
    assert agrees(105.0 / 9.0, 11.7, 0.1)
    power = design.winding_power_for_weight_w(
        design.GLASS_ALUMINIUM, ampere_turns=210.0, mean_turn_length_in=p, weight_lb=9.0
    )
    assert agrees(power, 11.7, 0.1)
    assert power < 12.0  # "within the permitted 12 watts"


def test_eq2_constant_is_not_the_one_table_i_gives():
    # Eq. 2 prints 1.667e6; Glass's own Table I (1 N m = 8.85 lb-in) and eq. 1 give
    # 1e7 / 8.85e3 x (39.37 in/m)^2 = 1.751e6, and the exact conversion 1.7513e6.
    from_table_i = 1e7 / 8.85e3 * (1.0 / INCH_M) ** 2
    assert design.EQ2_COEFF_EXACT == pytest.approx(from_table_i, rel=1e-3)
    assert design.GLASS_EQ2_COEFF / design.EQ2_COEFF_EXACT == pytest.approx(0.952, abs=0.001)
    # The exact constant is the SI physics: NIA [A m^2] is the moment.
    ni = design.coil_ampere_turns(
        moment_lb_in_per_oe=0.2, area_in2=1590.0, coefficient=design.EQ2_COEFF_EXACT
    )
    moment = design.coil_moment_a_m2(ampere_turns=ni, area_m2=1590.0 * INCH_M**2)
    assert moment == pytest.approx(design.convert(0.2, "lb-in/Oe", "A m^2"), rel=1e-12)
    # ... with which the equatorial coil needs 220 ampere-turns and 12.8 W for a 9 lb winding,
    # over Glass's 12 W allowance: his "feasible" conclusion rests on the printed 1.667e6.
    assert round(ni) == 220
    power = design.winding_power_for_weight_w(
        design.GLASS_ALUMINIUM,
        ampere_turns=ni,
        mean_turn_length_in=design.mean_turn_length_in(45.0),
        weight_lb=9.0,
    )
    assert power == pytest.approx(12.8, abs=0.05)


# ---------------------------------------------------------------- Table II: windings ----


def test_table_ii_aluminium_column_is_consistent():
    al = design.GLASS_ALUMINIUM
    # the printed power x weight coefficient is the product of the printed resistivity and density
    assert agrees(al.resistivity_ohm_in * al.density_lb_per_in3 * 1e6, 0.119, 0.001)
    assert al.power_weight_coeff == 0.119e-6


def test_table_ii_copper_column_derivation():
    cu, al = design.GLASS_COPPER, design.GLASS_ALUMINIUM
    # the legible copper weight entry "321 AP" is handbook copper, 8.89 g/cm^3
    assert agrees(design.convert(8.89, "g/cm^3", "lb/in^3"), 0.321, 0.001)
    # Glass's aluminium resistivity is EC aluminium at about 42 C; copper at that temperature
    assert design.GLASS_EQUIVALENT_TEMPERATURE_C == pytest.approx(41.7, abs=0.05)
    assert design.handbook_material(
        "aluminium", design.GLASS_EQUIVALENT_TEMPERATURE_C
    ).resistivity_ohm_in == (pytest.approx(al.resistivity_ohm_in, rel=1e-12))
    assert agrees(cu.resistivity_ohm_in * 1e6, 0.737, 0.001)
    # Glass: "copper has the advantage in lower power consumption, but aluminum offers a greater
    # advantage in weight reduction ... aluminum has a factor-of-two advantage over copper" in
    # power x weight
    assert cu.resistivity_ohm_in < al.resistivity_ohm_in
    assert cu.density_lb_per_in3 > al.density_lb_per_in3
    assert cu.power_weight_coeff / al.power_weight_coeff == pytest.approx(2.0, abs=0.05)


def test_table_ii_formulas_follow_from_ohms_law():
    # N turns of wire of section A/N and length N P: R = rho N P / (A/N), in SI
    mat = design.handbook_material("copper")
    n, p_in, a_in2, ni = 300.0, 5.0, 0.4, 1200.0
    rho_si = design.convert(mat.resistivity_ohm_in, "ohm in", "ohm m")
    r_si = rho_si * (n * p_in * INCH_M) / (a_in2 * INCH_M**2 / n)
    r = design.winding_resistance_ohm(
        mat, turns=n, mean_turn_length_in=p_in, winding_area_in2=a_in2
    )
    assert r == pytest.approx(r_si, rel=1e-12)
    i = ni / n
    assert design.winding_power_w(
        mat, ampere_turns=ni, mean_turn_length_in=p_in, winding_area_in2=a_in2
    ) == pytest.approx(i * i * r, rel=1e-12)
    assert design.winding_voltage_v(
        mat, turns=n, ampere_turns=ni, mean_turn_length_in=p_in, winding_area_in2=a_in2
    ) == pytest.approx(i * r, rel=1e-12)
    w = design.winding_weight_lb(mat, mean_turn_length_in=p_in, winding_area_in2=a_in2)
    assert w == pytest.approx(design.convert(mat.density_lb_per_in3 * p_in * a_in2, "lb", "lb"))
    pw = design.winding_power_weight_w_lb(mat, ampere_turns=ni, mean_turn_length_in=p_in)
    assert pw == pytest.approx(i * i * r * w, rel=1e-12)
    a_back = design.winding_area_for_weight_in2(mat, mean_turn_length_in=p_in, weight_lb=w)
    assert a_back == pytest.approx(a_in2, rel=1e-12)


# --------------------------------------------- section III: bars, eqs. 6-7, 11-12, 13-19 ----


def test_eq6_and_eq7_constants():
    # eq. 7's 0.866e6 is 1/1.155e-6 (eqs. 11, 27); eq. 6 prints 1.55e-6, a misprint: with it
    # eq. 7 would be 34 % off.
    assert agrees(1.0 / design.GLASS_EQ7_COEFF * 1e6, 1.155, 0.001)
    assert design.GLASS_EQ6_COEFF == 1.155e-6
    assert 1.55e-6 * design.GLASS_EQ7_COEFF == pytest.approx(1.34, abs=0.01)
    # from the definitions (eq. 4 in emu, 1 in^3 = 16.387 cm^3, 1 lb-in = 1.12985e6 dyne cm):
    # 1.1542e-6, 0.07 % below Glass's rounding
    assert design.EQ6_COEFF_EXACT == pytest.approx(1.1542e-6, rel=1e-4)
    moment_emu = design.bar_moment_emu(
        intrinsic_induction_g=1.0, area_cm2=2.54**2, pole_distance_cm=2.54
    )
    assert design.convert(moment_emu, "emu", "lb-in/Oe") == pytest.approx(
        design.EQ6_COEFF_EXACT, rel=1e-12
    )


def test_electromagnet_core_volume_and_weight():
    # Glass section IV: "vol = 0.866e6 / 1e4 x 0.2 = 17.32 in^3"; "the core will weigh 4.5 pounds"
    vol = design.bar_volume_in3(moment_lb_in_per_oe=0.2, intrinsic_induction_g=1e4)
    assert agrees(vol, 17.32, 0.01)
    assert agrees(design.magnet_weight_lb(volume_in3=vol, density_lb_per_in3=0.26), 4.5, 0.1)
    # eq. 6 inverts eq. 7 (to the rounding 0.866e6 x 1.155e-6 = 1.00023)
    m = design.bar_moment_lb_in_per_oe(
        intrinsic_induction_g=1e4, area_in2=vol / 10.0, length_in=10.0, shortening_ratio=1.0
    )
    assert m == pytest.approx(0.2, rel=3e-4)


def test_ten_inch_electromagnet():
    # "(pi/4)(10) d^2 = 17.32; d = 1.485''; l/d = 6.73; F_a = 0.1"
    d = design.cylinder_diameter_in(volume_in3=17.32, length_in=10.0)
    assert agrees(d, 1.485, 0.001)
    assert agrees(10.0 / d, 6.73, 0.01)
    # "NI = 1.9e6 / (17.32)^(2/3) (0.2)(0.1) = 5640": NOT reproduced -- eq. 19 with these
    # printed inputs gives 5677, 0.65 % higher (17.32^(2/3) = 6.695; 5640 needs 6.738).
    ni = design.electromagnet_ampere_turns_for_moment(
        moment_lb_in_per_oe=0.2, core_volume_in3=17.32, aspect_ratio_factor=0.1
    )
    assert ni == pytest.approx(1.9e6 * 0.2 * 0.1 / 6.6945, rel=1e-4)
    assert not agrees(ni, 5640.0, 10.0)
    assert ni / 5640.0 - 1.0 == pytest.approx(0.0065, abs=0.0005)
    # "average diameter of the winding is 1.6 inches then ... P = 5.05 inches": NOT reproduced,
    # pi x 1.6 = 5.03 in; the next step uses the printed 5.05.
    assert agrees(design.mean_turn_length_in(1.6), 5.03, 0.01)
    # "power x weight = 0.119e-6 (5.05)^2 (5.64)^2 x 1e6 = 97"
    pw = design.winding_power_weight_w_lb(
        design.GLASS_ALUMINIUM, ampere_turns=5640.0, mean_turn_length_in=5.05
    )
    assert agrees(pw, 97.0, 1.0)
    # "the winding weigh 4.5 pounds ... the power requirement is 21.5 watts" (from the unrounded
    # 96.5 W lb; 97/4.5 would be 21.6)
    power = design.winding_power_for_weight_w(
        design.GLASS_ALUMINIUM, ampere_turns=5640.0, mean_turn_length_in=5.05, weight_lb=4.5
    )
    assert agrees(power, 21.5, 0.1)
    assert power > 12.0  # "cannot satisfy the requirements"


def test_forty_five_inch_electromagnet():
    # "(pi/4)(45) d^2 = 17.32; d = 0.7''; l/d = 64; F_a = 0.012"
    d = design.cylinder_diameter_in(volume_in3=17.32, length_in=45.0)
    assert agrees(d, 0.7, 0.1)
    assert agrees(45.0 / d, 64.0, 1.0)
    # "NI = 1.9e6 / (17.32)^(2/3) (0.2)(0.012) = 680"
    ni = design.electromagnet_ampere_turns_for_moment(
        moment_lb_in_per_oe=0.2, core_volume_in3=17.32, aspect_ratio_factor=0.012
    )
    assert agrees(ni, 680.0, 10.0)
    # "average diameter of the winding is 0.85 inch, then ... P = 2.67 inches"
    p = design.mean_turn_length_in(0.85)
    assert agrees(p, 2.67, 0.01)
    # "power x weight = 0.119e-6 (2.67)^2 (680)^2 = 0.39"
    pw = design.winding_power_weight_w_lb(
        design.GLASS_ALUMINIUM, ampere_turns=680.0, mean_turn_length_in=2.67
    )
    assert agrees(pw, 0.39, 0.01)
    # "0.5 pound of winding ... the required power will be only 0.78 watt"
    power = design.winding_power_for_weight_w(
        design.GLASS_ALUMINIUM, ampere_turns=680.0, mean_turn_length_in=2.67, weight_lb=0.5
    )
    assert agrees(power, 0.78, 0.01)
    assert agrees(
        design.magnet_weight_lb(volume_in3=17.32, density_lb_per_in3=0.26) + 0.5, 5.0, 0.1
    )


def test_aspect_ratio_factors_read_from_fig6_differ_from_eq18():
    # Glass read F_a = 0.1 (l/d = 6.73) and 0.012 (l/d = 64) from his lost Fig. 6. Eq. 18 with
    # the infinitely permeable cylinder's D_B and R_s gives 0.123 and 0.0180 (23 % and 50 %
    # higher); his values are close to D_B (l/d)^(2/3) without the 1/R_s (0.095 and 0.0128).
    fa = design.aspect_ratio_factor(np.array([6.73, 64.0]))
    assert fa[0] == pytest.approx(0.1233, rel=3e-3)
    assert fa[1] == pytest.approx(0.0180, rel=3e-3)
    no_rs = design.demag_factor(np.array([6.73, 64.0])) * np.array([6.73, 64.0]) ** (2 / 3)
    assert no_rs == pytest.approx([0.1, 0.012], rel=0.07)
    # with GE eq. 10 instead the mismatch is larger still
    assert design.aspect_ratio_factor(64.0, "ge-eq10") > fa[1]
    # for an infinitely permeable core F_a = N_m (l/d)^(2/3) (D_B / R_s = N_m)
    for g in (6.73, 64.0):
        f = design.cylinder_demag_factors_infinite_mu(g)
        assert design.aspect_ratio_factor(g) == pytest.approx(
            f.magnetometric * g ** (2 / 3), rel=1e-12
        )


def test_eq17_constant_and_eq19_follow_from_eqs_13_to_16():
    # 2.02 (pi/4)^(-1/3) / 1.155e-6 = 1.896e6, printed "1.9e6"
    assert agrees(design.EQ19_COEFF_FROM_EQS / 1e6, 1.9, 0.1)
    # eq. 16: l / (A l)^(1/3) = (l/d)^(2/3) (pi/4)^(-1/3)
    ell, d = 12.0, 0.8
    area = math.pi / 4 * d * d
    assert ell / (area * ell) ** (1 / 3) == pytest.approx(
        (ell / d) ** (2 / 3) * (math.pi / 4) ** (-1 / 3)
    )
    # eq. 14 with (B - H) from eq. 6 equals eq. 19 with eq. 18's F_a
    d_b, r_s, moment = 0.01, 0.75, 0.05
    j = moment / (design.GLASS_EQ6_COEFF * area * ell * r_s)
    ni14 = design.electromagnet_ampere_turns(
        length_in=ell, demag_factor=d_b, intrinsic_induction_g=j
    )
    f_a = d_b / r_s * (ell / d) ** (2 / 3)
    ni19 = design.electromagnet_ampere_turns_for_moment(
        moment_lb_in_per_oe=moment,
        core_volume_in3=area * ell,
        aspect_ratio_factor=f_a,
        coefficient=design.EQ19_COEFF_FROM_EQS,
    )
    assert ni19 == pytest.approx(ni14, rel=1e-12)
    # eq. 13 is eq. 14's field: H_o = NI / (2.02 l) = D_B (B - H)
    assert design.applied_field_oe(ampere_turns=ni14, length_in=ell) == pytest.approx(d_b * j)


def test_eq12_torque_to_weight():
    # Glass eq. 12: Alnico 5 at l/d = 4, (B - H) ~ 10,000 G, rho = 0.26: T/(W H) = 3.6e-2.
    # Glass's R_s (from Okoshi's lost Fig. 1) is not printed; 3.6e-2 implies 0.799 to 0.822.
    # The infinitely permeable cylinder's R_s(4) = 0.799 gives 3.55e-2, 1.4 % low: at the edge
    # of, and just outside, the printed precision.
    r_s = design.shortening_ratio(4.0)
    assert r_s == pytest.approx(0.799, abs=0.001)
    tw = design.torque_to_weight_cylinder(
        intrinsic_induction_g=1e4, density_lb_per_in3=0.26, shortening_ratio=r_s
    )
    assert tw == pytest.approx(3.6e-2, rel=0.02)
    assert tw / 3.6e-2 - 1 == pytest.approx(-0.014, abs=0.002)
    # with R_s = 0.81 (the value eq. 12 implies) eq. 11 gives the printed figure
    assert agrees(
        design.torque_to_weight_cylinder(
            intrinsic_induction_g=1e4, density_lb_per_in3=0.26, shortening_ratio=0.81
        ),
        3.6e-2,
        0.1e-2,
    )


# ------------------------------------------------------ demagnetising factors (eqs. 8-9) ----


def test_load_factor_values_quoted_by_glass():
    # "at l/d = 4, U ~ 17.5"; "l/d ~ 33 so that the loading factor U ~ 400" (Okoshi's curve)
    u_inf = design.load_factor(np.array([4.0, 33.0]))
    assert u_inf == pytest.approx([17.5, 400.0], rel=0.08)  # 18.9 and 416
    u_ge = design.load_factor(np.array([4.0, 33.0]), "ge-eq10")
    assert u_ge == pytest.approx([17.5, 400.0], rel=0.11)  # 17.2 and 357


def test_ge_eq10_formula_and_range():
    # GE section 3.1 eq. 10: N/4 pi = (4.62 log10(l/d) - 0.92) / (2 (l/d)^2)
    assert design.demag_factor_ge_eq10(100.0) == pytest.approx((4.62 * 2 - 0.92) / 2e4, rel=1e-14)
    with pytest.raises(ValueError, match=r"l_over_d must be in \[4, inf\]"):
        design.demag_factor_ge_eq10(2.0)
    # Glass: the sources "agree upon the value of D_B for long slender magnets": eq. 10 is within
    # 21 % of the exact infinitely permeable cylinder from l/d = 4 up, 7 % at the GE rods' 545
    for g in (4.0, 10.0, 33.0, 100.0, 545.4545):
        ratio = (
            design.demag_factor_ge_eq10(g) / design.cylinder_demag_factors_infinite_mu(g).fluxmetric
        )
        assert 1.0 < ratio < 1.22
    ratio = (
        design.demag_factor_ge_eq10(545.4545)
        / design.cylinder_demag_factors_infinite_mu(545.4545).fluxmetric
    )
    assert ratio == pytest.approx(1.077, abs=0.003)


def test_ge_rod_demag_factor_is_not_the_reports_d_m():
    # GE section 4.3.1.1: "For the rod dimensions used, the demagnetization factor, D_M, is
    # 1.5 x 10^-5 oersteds per gauss." Eq. 10 at l/d = 60/0.11 gives 1.97e-5: NOT reproduced;
    # the report presumably read Bozorth's tables at the rods' finite permeability (not in the
    # report). The infinite-permeability factor (1.83e-5) is no closer.
    d_m = design.rod_demag_factor_ge(length_m=60 * INCH_M, diameter_m=0.11 * INCH_M)
    assert agrees(d_m * 1e5, 1.97, 0.01)
    assert d_m / 1.5e-5 == pytest.approx(1.31, abs=0.01)


def test_spheroid_factor():
    assert design.demag_factor_spheroid(1.0) == pytest.approx(1 / 3, rel=1e-14)
    # continuous through the sphere
    near = design.demag_factor_spheroid(np.array([1 - 2e-5, 1 - 5e-6, 1 + 5e-6, 1 + 2e-5]))
    assert np.all(np.diff(near) < 0)
    assert near == pytest.approx(1 / 3 - 4 / 15 * np.array([-2e-5, -5e-6, 5e-6, 2e-5]), abs=1e-10)
    # long prolate: N ~ (ln 2m - 1) / m^2; flat oblate: N -> 1 - (pi/2) m
    m = 1e4
    assert design.demag_factor_spheroid(m) == pytest.approx((math.log(2 * m) - 1) / m**2, rel=1e-6)
    assert design.demag_factor_spheroid(1e-6) == pytest.approx(1 - math.pi / 2 * 1e-6, rel=1e-9)
    # the tabulated prolate value for l/d = 2 (Osborn 1945: 0.1736)
    assert agrees(design.demag_factor_spheroid(2.0), 0.1736, 0.0001)


def test_boundary_elements_reproduce_exact_spheroids():
    # the infinite-permeability solver applied to spheroids (uniform magnetisation, exact N)
    for m in (0.5, 1.0, 3.0, 20.0):
        theta = np.linspace(0.0, math.pi / 2, 301)
        rho, z = np.sin(theta), m * np.cos(theta)
        pole_upper, moment = demag._solve_axisymmetric(rho, z)
        exact = design.demag_factor_spheroid(m)
        n_f = 1.0 / (pole_upper / math.pi)
        n_m = (4 / 3 * math.pi * m) / moment
        assert n_f == pytest.approx(exact, rel=2e-4)
        assert n_m == pytest.approx(exact, rel=2e-4)


def test_boundary_elements_converge_for_cylinders():
    for g in (0.3, 4.0, 100.0):
        coarse = demag._infinite_mu(g)
        fine = demag._infinite_mu(g, 1e-4, 1.08, 8.0)
        assert coarse.fluxmetric == pytest.approx(fine.fluxmetric, rel=1e-3)
        assert coarse.magnetometric == pytest.approx(fine.magnetometric, rel=1e-3)


def test_infinite_mu_cylinder_limits_and_ordering():
    thin = design.cylinder_demag_factors_infinite_mu(0.05)
    assert 0.8 < thin.fluxmetric < thin.magnetometric < 1.0
    for g in (0.5, 1.0, 5.0, 50.0, 500.0):
        f = design.cylinder_demag_factors_infinite_mu(g)
        u = design.cylinder_demag_factors_uniform(g)
        # more permeable -> flux concentrates at the middle: N_f < N_m, R_s < 1
        assert f.fluxmetric < f.magnetometric
        # a long uniformly magnetised rod has point-like end poles (N_f ~ (d/l)^2 / 2); an
        # infinitely permeable one spreads its poles along the rod (N_f ~ ln(l/d) (d/l)^2)
        if g >= 5.0:
            assert f.fluxmetric > 2.0 * u.fluxmetric
    # Bozorth & Chapin: the effective poles "about 0.7 of the distance from the middle to the
    # ends" for high permeability; the GE report uses 0.73 for its l/d = 545 rods
    assert design.shortening_ratio(545.4545) == pytest.approx(0.70, abs=0.015)
    r = design.shortening_ratio(np.array([1.0, 10.0, 100.0, 1000.0]))
    assert np.all(np.diff(r) < 0)


def test_uniform_cylinder_factors():
    # limits: thin disc -> 1; long rod: N_f -> (d/l)^2 / 2, N_m -> 4 d / (3 pi l) - (d/l)^2 / 8
    thin = design.cylinder_demag_factors_uniform(0.05)
    assert thin.fluxmetric > 0.85 and thin.magnetometric > 0.85
    g = 1000.0
    long = design.cylinder_demag_factors_uniform(g)
    assert long.fluxmetric == pytest.approx(1 / (2 * g * g) * (1 - 1.5 / (4 * g * g)), rel=1e-6)
    assert long.magnetometric == pytest.approx(4 / (3 * math.pi * g) - 1 / (8 * g * g), rel=1e-6)
    # the cylinder with l/d = 0.9065 has the sphere's magnetometric factor 1/3
    assert design.cylinder_demag_factors_uniform(0.9065).magnetometric == pytest.approx(
        1 / 3, abs=2e-5
    )


def test_uniform_cylinder_fluxmetric_by_direct_quadrature():
    # independent check: the median-plane average of the field of the two end faces, from the
    # solid angle each face subtends, N_f = <Omega> / (2 pi), by plain Gauss quadrature
    x, w = np.polynomial.legendre.leggauss(48)
    for g in (0.7, 2.0):
        h = g  # face height above the median plane, in units of the radius a = 1
        r = 0.5 * (x + 1)
        wr = 0.5 * w
        phi = math.pi * (x + 1)
        wphi = math.pi * w
        rf, rs, ph = np.meshgrid(r, r, phi, indexing="ij")
        wf, ws, wp = np.meshgrid(wr, wr, wphi, indexing="ij")
        dist2 = h * h + rf * rf + rs * rs - 2 * rf * rs * np.cos(ph)
        omega_at = (h / dist2**1.5 * rs * ws * wp).sum(axis=(1, 2))  # solid angle at radius rf
        mean_omega = (omega_at * 2 * r * wr).sum()  # average over the median disc
        assert design.cylinder_demag_factors_uniform(g).fluxmetric == pytest.approx(
            mean_omega / (2 * math.pi), rel=1e-6
        )


def test_demag_factor_models_and_errors():
    g = np.array([5.0, 50.0])
    assert design.demag_factor(g, "spheroid") == pytest.approx(design.demag_factor_spheroid(g))
    assert design.demag_factor(g, "ge-eq10") == pytest.approx(design.demag_factor_ge_eq10(g))
    assert (
        design.demag_factor(5.0, "cylinder-uniform")
        == design.cylinder_demag_factors_uniform(5.0).fluxmetric
    )
    assert design.load_factor(g) == pytest.approx(1 / design.demag_factor(g))
    assert design.shortening_ratio(3.0, "spheroid") == pytest.approx(2 / 3)
    with pytest.raises(ValueError, match="unknown model 'okoshi'"):
        design.demag_factor(4.0, "okoshi")
    with pytest.raises(ValueError, match="unknown shape 'cube'"):
        design.shortening_ratio(4.0, "cube")
    with pytest.raises(ValueError, match=r"l_over_d must be in \[0.05, 2000\]"):
        design.cylinder_demag_factors_infinite_mu(5000.0)
    with pytest.raises(ValueError, match="l_over_d must be a number"):
        design.load_factor("long")


# ------------------------------------------------------------------ load-line operating point ----


def test_load_line_operating_point_on_a_straight_curve():
    # B = B_r + mu_r H; the load line B - H = -U H meets it at H = -B_r / (U + mu_r - 1)
    b_r, mu_r, u = 4000.0, 1.1, 3.0
    h = np.linspace(-3000.0, 0.0, 7)
    op = design.load_line_operating_point(h_oe=h, b_g=b_r + mu_r * h, load_factor=u)
    assert op.h_oe == pytest.approx(-b_r / (u + mu_r - 1), rel=1e-12)
    assert op.intrinsic_induction_g == pytest.approx(-u * op.h_oe, rel=1e-12)
    # an electromagnet core (H_o > 0): (B - H) = U (H_o - H) on B = mu H
    mu, h0 = 5000.0, 0.5
    h = np.linspace(0.0, 1.0, 11)
    op = design.load_line_operating_point(
        h_oe=h, b_g=mu * h, load_factor=400.0, applied_field_oe=h0
    )
    assert op.h_oe == pytest.approx(400.0 * h0 / (mu - 1 + 400.0), rel=1e-12)


def test_load_line_operating_point_errors():
    h = np.linspace(-1000.0, 0.0, 5)
    with pytest.raises(ValueError, match="does not cross"):
        design.load_line_operating_point(h_oe=h, b_g=1e5 + 0 * h, load_factor=2.0)
    with pytest.raises(ValueError, match="h_oe must be strictly increasing"):
        design.load_line_operating_point(h_oe=h[::-1], b_g=h, load_factor=2.0)
    with pytest.raises(ValueError, match="b_g must have the shape"):
        design.load_line_operating_point(h_oe=h, b_g=h[:3], load_factor=2.0)
    with pytest.raises(ValueError, match="load_factor must be > 0"):
        design.load_line_operating_point(h_oe=h, b_g=h, load_factor=-1.0)


def test_material_curves():
    for mat in design.MATERIALS.values():
        # the exact hyperbola solution agrees with the sampled-curve solver
        h = np.linspace(-mat.intrinsic_coercivity_oe, 0.0, 20001)
        b = mat.intrinsic_induction_g(h) + h
        for u in (1.0, 3.0, 17.5, 400.0):
            exact = mat.operating_point(u)
            sampled = design.load_line_operating_point(h_oe=h, b_g=b, load_factor=u)
            assert sampled.h_oe == pytest.approx(exact.h_oe, rel=1e-6)
            assert exact.intrinsic_induction_g == pytest.approx(
                mat.intrinsic_induction_g(exact.h_oe), rel=1e-12
            )
    # calibration points (by construction)
    assert design.ALNICO_5.operating_point(17.5).intrinsic_induction_g == pytest.approx(1e4)
    assert design.ALNICO_9.operating_point(3.0).intrinsic_induction_g == pytest.approx(4600.0)
    assert design.CERAMIC.operating_point(3.0).intrinsic_induction_g == pytest.approx(3700.0)
    # cross-check of the illustrative Alnico 5 curve, calibrated only at eq. 12's point: at the
    # sphere's U = 3 it gives 1,940 G against Table III's 1,900 G (2 %)
    assert design.ALNICO_5.operating_point(3.0).intrinsic_induction_g == pytest.approx(
        1900.0, rel=0.025
    )
    with pytest.raises(ValueError, match="no squareness"):
        design.calibrate_squareness(
            remanence_g=1e4,
            intrinsic_coercivity_oe=600.0,
            load_factor=20.0,
            intrinsic_induction_g=100.0,
        )


def test_torque_to_weight_shape_of_fig5():
    # Glass: above some l/d the torque-weight ratio is essentially constant; below it falls off
    # rapidly; "this value of l/d is large for magnets having low coercivity, and small for
    # magnets having high coercivity"
    g = np.geomspace(0.5, 100.0, 25)
    knee = {}
    for key, mat in design.MATERIALS.items():
        tw = mat.torque_to_weight(g)
        knee[key] = g[np.argmax(tw >= 0.9 * tw.max())]
    assert knee["alnico5"] > knee["alnico9"] > knee["ceramic"]
    assert design.ALNICO_5.torque_to_weight(4.0) == pytest.approx(3.6e-2, rel=0.05)


# ---------------------------------------------- sections V-VI: limiting spheres, Table III ----


def test_printed_constants_of_eqs_20_to_31():
    dv = spheres.DERIVED
    assert agrees(dv["eq20"] * 1e6, 0.91, 0.01)  # 1.155e-6 pi/4 = 0.907e-6
    assert agrees(dv["eq22"] * 1e6, 42.6, 0.1)  # pi / (192 x 384)
    assert agrees(
        spheres.GLASS_EQ22_COEFF / spheres.GLASS_EQ20_COEFF, 46.8, 0.1
    )  # eq. 23 = 42.6 / 0.91
    assert agrees(dv["eq26"] * 1e6, 1.733, 0.001)
    assert agrees(dv["eq30"], 150.0, 1.0)
    assert agrees(dv["eq31"] / math.pi, 24.5, 0.1)
    assert agrees(2 * math.pi * math.sqrt(150.0) / math.pi, 24.5, 0.1)
    # eq. 25 = 2 pi sqrt(46.8) = 42.98, printed 42.8: NOT reproduced (0.4 %)
    assert agrees(2 * math.pi * math.sqrt(46.8), 43.0, 0.1)
    assert not agrees(2 * math.pi * math.sqrt(46.8), spheres.GLASS_EQ25_COEFF, 0.1)


def test_eqs_21_and_22_agree():
    for ell, d in [(2.0, 1.0), (1.0, 2.0), (5.0, 0.5)]:
        mi = design.cylinder_moment_of_inertia_lb_in_s2(
            length_in=ell, diameter_in=d, density_lb_per_in3=0.26
        )
        big_d = math.hypot(ell, d)
        per = design.inertia_per_sphere_volume(l_over_d=ell / d, density_lb_per_in3=0.26)
        assert per == pytest.approx(mi / big_d**5, rel=3e-4)  # 42.6e-6 vs 42.61e-6


def test_eqs_20_23_25_chain():
    x, rho, j, r_s = 1.5, 0.26, 4600.0, 0.85
    m = design.moment_per_sphere_volume(l_over_d=x, intrinsic_induction_g=j, shortening_ratio=r_s)
    mi = design.inertia_per_sphere_volume(l_over_d=x, density_lb_per_in3=rho)
    ratio = design.normalized_inertia_cylinder(
        l_over_d=x, density_lb_per_in3=rho, intrinsic_induction_g=j, shortening_ratio=r_s
    )
    assert ratio == pytest.approx(mi / m, rel=1e-3)
    # eq. 24 with eq. 23, against eq. 25 (whose 42.8 is 0.4 % below 2 pi sqrt(46.8))
    tau = design.normalized_period_cylinder(
        l_over_d=x, density_lb_per_in3=rho, intrinsic_induction_g=j, shortening_ratio=r_s
    )
    assert tau == pytest.approx(2 * math.pi * math.sqrt(ratio), rel=5e-3)


def test_period_of_a_sphere_in_a_field():
    # eq. 24 with eqs. 27 and 29 for a 1 in Alnico 5 sphere in 0.3 Oe, against eq. 31
    d, rho, j, h = 1.0, 0.26, 1900.0, 0.3
    mi = design.sphere_moment_of_inertia_lb_in_s2(diameter_in=d, density_lb_per_in3=rho)
    m = design.sphere_moment_lb_in_per_oe(diameter_in=d, intrinsic_induction_g=j)
    tau = design.oscillation_period_s(
        moment_of_inertia_lb_in_s2=mi, moment_lb_in_per_oe=m, field_oe=h
    )
    norm = design.sphere_normalized_period(density_lb_per_in3=rho, intrinsic_induction_g=j)
    assert tau * math.sqrt(h) / d == pytest.approx(norm, rel=1e-3)
    assert mi * 1 / m == pytest.approx(
        design.sphere_normalized_inertia(
            diameter_in=d, density_lb_per_in3=rho, intrinsic_induction_g=j
        ),
        rel=3e-3,
    )
    # the SI form, with the sphere's true mass (rho V in lb -> kg) and I = 0.1 M D^2
    tau_si = design.oscillation_period_si_s(
        inertia_kg_m2=0.1
        * design.convert(rho * math.pi / 6 * d**3, "lb", "kg")
        * (d * INCH_M) ** 2,
        moment_a_m2=design.convert(m, "lb-in/Oe", "A m^2"),
        flux_density_t=MU0 * design.convert(h, "Oe", "A/m"),
    )
    # Glass's mass W/g with g = 384 in/s^2 (standard 386.09) is 0.54 % high, so his periods are
    # 0.27 % long
    assert tau_si / tau == pytest.approx(
        math.sqrt(384.0 / design.conversions.STANDARD_GRAVITY_IN_S2), rel=1e-9
    )


# Glass Table III: material, rho (lb/in^3), (B - H) (G), T/(W H), T/(H D^3), tau sqrt(H)/D
TABLE_III = [
    ("ceramic", 0.15, 3700.0, 3.81e-2, 3.0e-3, 0.514),
    ("alnico9", 0.26, 4600.0, 2.73e-2, 3.74e-3, 0.613),
    ("alnico5", 0.26, 1900.0, 1.13e-2, 1.54e-3, 0.955),
]


@pytest.mark.parametrize("name,rho,j,tw,md,tau", TABLE_III)
def test_table_iii(name, rho, j, tw, md, tau):
    row = design.sphere_characteristics(density_lb_per_in3=rho, intrinsic_induction_g=j)
    # eq. 26 with R_s = 0.89: 3.805e-2 (ceramic, printed 3.81e-2: within one unit), 2.729e-2,
    # 1.127e-2
    assert abs(row.torque_to_weight_in_per_oe - tw) <= 0.01e-2 * 0.55
    # eq. 28 (0.81e-6 (B - H)): 3.0e-3, 3.726e-3 (alnico 9, printed 3.74e-3: see below), 1.539e-3
    # eq. 31: 0.5195 (ceramic, printed 0.514: see below), 0.6134, 0.9544 (printed 0.955: one unit)
    if name == "alnico9":
        assert agrees(
            row.moment_per_volume_lb_in_per_oe_in3, 3.73e-3, 0.01e-3
        )  # NOT the printed 3.74e-3
        assert agrees(row.normalized_period_s_oe05_per_in, tau, 0.001)
    elif name == "ceramic":
        assert agrees(row.moment_per_volume_lb_in_per_oe_in3, md, 0.1e-3)
        assert row.normalized_period_s_oe05_per_in / tau - 1 == pytest.approx(
            0.0107, abs=0.001
        )  # NOT reproduced
    else:
        assert agrees(row.moment_per_volume_lb_in_per_oe_in3, md, 0.01e-3)
        assert abs(row.normalized_period_s_oe05_per_in - tau) <= 0.001 * 0.65


def test_table_iii_discrepancies_and_the_sphere_shortening_ratio():
    # Glass's sphere R_s is not printed: eq. 28's 0.81e-6 = 1.155e-6 (pi/4) R_s gives 0.893
    # (0.888 to 0.898); Table III's torque-weight column gives 0.890 to 0.892.
    assert 0.81e-6 / (1.155e-6 * math.pi / 4) == pytest.approx(0.893, abs=0.001)
    for _, rho, j, tw, _, _ in TABLE_III:
        assert tw * rho / (1.733e-6 * j) == pytest.approx(0.891, abs=0.0015)
    # Two entries are not reproduced at any R_s consistent with the other columns:
    # alnico 9 T/(H D^3) needs 0.813e-6 in eq. 28 (3.74e-3 / 4600); ceramic tau needs
    # R_s (B - H) / rho 7.5 % higher than the other rows.
    assert 3.74e-3 / 4600 / 1e-6 == pytest.approx(0.813, abs=0.001)
    # A uniformly magnetised sphere has R_s = 2/3 exactly (M = (B - H) V / 4 pi); Glass's 0.89
    # is the infinitely permeable cylinder at l/d = 1 (0.878), and overstates a sphere's moment
    # by 1.34
    assert design.shortening_ratio(1.0) == pytest.approx(
        design.GLASS_SPHERE_SHORTENING_RATIO, abs=0.015
    )
    m_glass = design.sphere_moment_lb_in_per_oe(diameter_in=1.0, intrinsic_induction_g=1900.0)
    m_exact_emu = 1900.0 / (4 * math.pi) * math.pi / 6 * 2.54**3
    assert m_glass / design.convert(m_exact_emu, "emu", "lb-in/Oe") == pytest.approx(
        0.89 / (2 / 3), rel=1e-3
    )
    exact_row = design.sphere_characteristics(
        density_lb_per_in3=0.26,
        intrinsic_induction_g=1900.0,
        shortening_ratio=design.UNIFORM_SPHEROID_SHORTENING_RATIO,
    )
    assert exact_row.moment_per_volume_lb_in_per_oe_in3 == pytest.approx(
        design.convert(m_exact_emu, "emu", "lb-in/Oe"), rel=1e-3
    )


# ---------------------------------------------------- section 7.1: Telstar coil array ----


def _biot_savart(loop, point, segments=4000):
    """Independent reference: the loop as straight segments, dB = mu0 I dl x r / (4 pi r^3),
    Richardson-extrapolated from ``segments`` and twice as many (the polygon's error ~ 1/n^2)."""
    return (4.0 * _polygon(loop, point, 2 * segments) - _polygon(loop, point, segments)) / 3.0


def _polygon(loop, point, segments):
    phi = np.linspace(0.0, 2 * math.pi, segments + 1)
    pts = np.stack(
        [loop.radius_m * np.cos(phi), loop.radius_m * np.sin(phi), np.full_like(phi, loop.z_m)], 1
    )
    mid = 0.5 * (pts[1:] + pts[:-1])
    dl = pts[1:] - pts[:-1]
    r = np.asarray(point) - mid
    dist = np.linalg.norm(r, axis=1)[:, None]
    return (MU0 * loop.ampere_turns / (4 * math.pi) * np.cross(dl, r) / dist**3).sum(0)


def test_loop_field_against_biot_savart_segments():
    loop = design.Loop(0.7, 0.1, 3.0)
    for rho, z in [(0.0, 0.3), (0.2, 0.5), (0.5, -0.4), (1.3, 0.1), (0.69, 0.12), (1e-6, 0.2)]:
        ref = _biot_savart(loop, [rho, 0.0, z])
        b_rho, b_z = design.loop_field_t(loop, rho, z)
        scale = np.linalg.norm(ref)
        assert b_rho == pytest.approx(ref[0], abs=2e-6 * scale)
        assert b_z == pytest.approx(ref[2], abs=2e-6 * scale)
    # on the axis: mu0 NI a^2 / (2 (a^2 + z^2)^(3/2))
    assert design.loop_field_t(loop, 0.0, 0.5)[1] == pytest.approx(
        MU0 * 3.0 * 0.49 / (2 * (0.49 + 0.16) ** 1.5), rel=1e-13
    )
    with pytest.raises(ValueError, match="on a loop's wire"):
        design.loop_field_t(loop, 0.7, 0.1)


def test_helmholtz_and_telstar_axial_field():
    def d2(loops):
        h = 1e-3
        b = design.on_axis_field_t(loops, np.array([-h, 0.0, h]))
        return (b[0] - 2 * b[1] + b[2]) / (h * h) / b[1]

    assert abs(d2(design.helmholtz_pair(1.0))) < 1e-5
    cancel = design.second_order_cancelling_ratio()
    assert cancel == pytest.approx(2.288, abs=0.001)
    assert abs(d2(design.telstar_array(1.0, outer_ratio=cancel))) < 1e-5
    # Glass's 7/3 leaves a small positive curvature
    assert 0.0 < d2(design.telstar_array(1.0)) < 0.03
    # the centre field of the array: 2 x (1 + 7/3 / 2^(3/2) x 1.0625^(3/2)) times one inner loop's
    loops = design.telstar_array(0.5, ampere_turns=10.0)
    b0 = design.field_t(loops, 0.0, 0.0)[1]
    inner = MU0 * 10.0 / (2 * 0.5 * (1 + 1 / 16) ** 1.5)
    outer = MU0 * 10.0 * 7 / 3 / (2 * 0.5 * 2**1.5)
    assert b0 == pytest.approx(2 * (inner + outer), rel=1e-12)


def test_uniform_region_of_the_telstar_array():
    # Glass 7.1: the uniform region is "a spherical volume, the radius of which is roughly two
    # thirds the radius of the coils" (measured, tolerance not stated), and "if a conventional
    # Helmholtz array were used the coils would have to be about 10 feet in diameter" where the
    # array's are five feet. At a 1 % tolerance both statements hold: 0.64 r, and a Helmholtz
    # pair of the same radius reaches 0.31 R, so it needs coils 2.04 times larger.
    r_arr = design.uniform_field_radius_m(design.telstar_array(1.0), tolerance=0.01)
    r_hh = design.uniform_field_radius_m(design.helmholtz_pair(1.0), tolerance=0.01)
    assert r_arr == pytest.approx(2 / 3, abs=0.04)
    assert r_arr / r_hh == pytest.approx(10.0 / 5.0, rel=0.05)
    # scale-free, and the array beats the Helmholtz pair at every tolerance
    assert design.uniform_field_radius_m(
        design.telstar_array(0.762), tolerance=0.01
    ) == pytest.approx(0.762 * r_arr, rel=1e-5)
    for tol in (1e-3, 1e-2, 5e-2):
        assert design.uniform_field_radius_m(
            design.telstar_array(1.0), tolerance=tol
        ) > design.uniform_field_radius_m(design.helmholtz_pair(1.0), tolerance=tol)
    # the sphere of that radius really is uniform, and a slightly larger one is not
    t = np.linspace(0, math.pi, 721)
    loops = design.telstar_array(1.0)
    assert design.field_deviation(loops, r_arr * np.sin(t), r_arr * np.cos(t)).max() <= 0.01
    assert (
        design.field_deviation(loops, 1.01 * r_arr * np.sin(t), 1.01 * r_arr * np.cos(t)).max()
        > 0.01
    )


# ------------------------------------------------ GE hysteresis rods (section 3.3) ----

GE_L, GE_D = (
    60 * INCH_M,
    0.11 * INCH_M,
)  # "Each of the rods used is 60 inches long and .11 inches in diameter"


def test_ge_rod_volume_and_moment_constant():
    # "The volume is 2.974 pi cubic centimeters"
    assert agrees(design.rod_volume_cm3(GE_L, GE_D) / math.pi, 2.974, 0.001)
    # "the ratio of the magnetic moment to the flux density at the center of the rod is
    # therefore .5428 dyne-centimeters per oersted-gauss"
    m = design.rod_moment_per_gauss(GE_L, GE_D)
    assert agrees(design.convert(m, "A m^2", "emu"), 0.5428, 0.0001)
    # the 0.73 is the report's, and the moment is 0.73 B V / (4 pi)
    assert design.GE_POLE_FACTOR == 0.73


def test_ge_program_constant():
    # "This number is doubled for two rods ... The value is then 80.067 x 10^-6 foot-pounds per
    # oersted-kilogauss". The exact dimensions give 80.070e-6: 4e-5 relative (3 units of the
    # last printed digit) above the print, from the report's intermediate rounding.
    h_dc = design.ge_program_constant_ft_lb_per_oe_kg(length_m=GE_L, diameter_m=GE_D)
    assert h_dc == pytest.approx(80.067e-6, rel=1e-4)
    assert not agrees(h_dc * 1e6, 80.067, 0.001)
    assert h_dc * 1e6 == pytest.approx(80.070, abs=0.001)
    # from the rounded 0.5428 the conversion alone gives 80.070e-6 too
    assert 2 * 0.5428 * 1e3 * design.convert(1.0, "dyne cm", "ft-lb") * 1e6 == pytest.approx(
        80.070, abs=0.001
    )
    assert h_dc == pytest.approx(
        2 * design.a_m2_per_gauss_to_ft_lb_per_oe_kg(design.rod_moment_per_gauss(GE_L, GE_D))
    )


def test_ge_appendix_i_eddy_current_check():
    # "R is 0.14 cm., L is 152.5 cm., and rho is 50,000 abohm-cm ... omega ... 0.00203 radians
    # per second. The peak flux density, B_m, is 9,200 gauss."
    check = design.eddy_current_check(
        radius_cm=0.14,
        length_cm=152.5,
        resistivity_abohm_cm=5e4,
        angular_rate_rad_s=0.00203,
        peak_flux_density_g=9200.0,
        peak_field_oe=0.592,
    )
    # "The peak torque is then 0.080 dyne-centimeters per rod": NOT reproduced -- eq. I-4 gives
    # 0.0791 (1.2 % lower) from the printed inputs
    assert check.eddy_torque_dyne_cm == pytest.approx(
        math.pi * 0.14**4 * 152.5 * 0.00203 * 9200**2 / 4e5, rel=1e-12
    )
    assert agrees(check.eddy_torque_dyne_cm, 0.079, 0.001)
    assert not agrees(check.eddy_torque_dyne_cm, 0.080, 0.001)
    # "the peak value of the magnetic moment of one rod is 5,020 dyne-centimeters per oersted"
    assert agrees(check.moment_dyne_cm_per_oe, 5020.0, 10.0)
    # "This occurs for an applied field of 0.592 oersted. The peak torque is therefore 2,980
    # dyne-centimeters": NOT reproduced -- 5,019 x 0.592 = 2,971 (0.3 % lower)
    assert agrees(check.hysteresis_torque_dyne_cm, 2970.0, 10.0)
    assert check.hysteresis_torque_dyne_cm / 2980.0 - 1 == pytest.approx(-0.003, abs=0.0005)
    # "more than four orders of magnitude greater than the peak value of the eddy-current torque"
    assert check.ratio > 1e4
    # with the exact 0.11 in x 60 in instead of the rounded R and L the moment is 4,994
    exact = design.rod_peak_moment_dyne_cm_per_oe(
        radius_cm=0.11 * 2.54 / 2, length_cm=60 * 2.54, center_flux_density_g=9200.0
    )
    assert exact == pytest.approx(
        design.convert(design.rod_moment_per_gauss(GE_L, GE_D), "A m^2", "emu") * 9200
    )
    assert round(exact) == 4994


def test_eddy_torque_is_the_dissipated_power_over_omega_in_si():
    # eq. I-3 in SI: P = pi R^4 L Bdot^2 / (8 rho), torque = P / omega at the peak Bdot = omega B_m
    r, ell, rho_si, w, b = 0.0014, 1.525, 5e-7, 0.00203, 0.92
    power = math.pi * r**4 * ell * (w * b) ** 2 / (8 * rho_si)
    t = design.eddy_peak_torque_dyne_cm(
        radius_cm=r * 100,
        length_cm=ell * 100,
        resistivity_abohm_cm=design.convert(rho_si, "ohm m", "abohm cm"),
        angular_rate_rad_s=w,
        peak_flux_density_g=b * 1e4,
    )
    assert design.convert(t, "dyne cm", "N m") == pytest.approx(power / w, rel=1e-12)


# -------------------------------------------------------------- API hygiene: units, errors ----


def _public_functions():
    for name in design.__all__:
        obj = getattr(design, name)
        if inspect.isfunction(obj):
            yield name, obj
        elif inspect.isclass(obj) and obj.__module__.startswith("hystjax.design"):
            for mname, meth in vars(obj).items():
                if inspect.isfunction(meth) and not mname.startswith("_"):
                    yield f"{name}.{mname}", meth


def test_every_public_function_documents_every_argument():
    seen = 0
    for name, fn in _public_functions():
        doc = inspect.getdoc(fn)
        assert doc, f"{name} has no docstring"
        for p in inspect.signature(fn).parameters:
            if p in ("self", "cls"):
                continue
            assert p in doc, f"{name}: argument {p!r} is not described in the docstring"
        seen += 1
    assert seen > 60


def test_multi_quantity_functions_take_keywords_only():
    with pytest.raises(TypeError):
        design.coil_ampere_turns(0.2, 1590.0)  # which is the moment and which the area?
    with pytest.raises(TypeError):
        design.bar_volume_in3(0.2, 1e4)
    with pytest.raises(TypeError):
        design.eddy_peak_torque_dyne_cm(0.14, 152.5, 5e4, 0.00203, 9200.0)


@pytest.mark.parametrize(
    "call,argname",
    [
        (
            lambda: design.coil_ampere_turns(moment_lb_in_per_oe=-0.2, area_in2=1590.0),
            "moment_lb_in_per_oe",
        ),
        (
            lambda: design.coil_ampere_turns(moment_lb_in_per_oe=0.2, area_in2=float("nan")),
            "area_in2",
        ),
        (
            lambda: design.bar_volume_in3(moment_lb_in_per_oe=0.2, intrinsic_induction_g="10 kG"),
            "intrinsic_induction_g",
        ),
        (
            lambda: design.bar_moment_lb_in_per_oe(
                intrinsic_induction_g=1e4, area_in2=1.0, length_in=1.0, shortening_ratio=1.2
            ),
            "shortening_ratio",
        ),
        (
            lambda: design.winding_power_w(
                "aluminium", ampere_turns=1.0, mean_turn_length_in=1.0, winding_area_in2=1.0
            ),
            "material",
        ),
        (lambda: design.handbook_material("silver"), "material"),
        (
            lambda: design.ge_program_constant_ft_lb_per_oe_kg(
                length_m=1.0, diameter_m=0.01, rods=0
            ),
            "rods",
        ),
        (
            lambda: design.eddy_peak_torque_dyne_cm(
                radius_cm=0.0,
                length_cm=1.0,
                resistivity_abohm_cm=1.0,
                angular_rate_rad_s=1.0,
                peak_flux_density_g=1.0,
            ),
            "radius_cm",
        ),
        (
            lambda: design.uniform_field_radius_m(design.helmholtz_pair(1.0), tolerance=0.0),
            "tolerance",
        ),
        (lambda: design.uniform_field_radius_m([], tolerance=0.01), "loops"),
        (lambda: design.telstar_array(-1.0), "radius_m"),
        (
            lambda: design.sphere_normalized_period(
                density_lb_per_in3=0.26, intrinsic_induction_g=-5.0
            ),
            "intrinsic_induction_g",
        ),
        (
            lambda: design.oscillation_period_s(
                moment_of_inertia_lb_in_s2=1.0, moment_lb_in_per_oe=1.0, field_oe=0.0
            ),
            "field_oe",
        ),
        (lambda: design.PermanentMagnetMaterial("x", 1e4, 500.0, 1.5, 0.26), "squareness"),
        (lambda: design.WindingMaterial("x", -1.0, 0.1), "resistivity_ohm_in"),
    ],
)
def test_bad_input_is_a_one_line_value_error_naming_the_argument(call, argname):
    with pytest.raises(ValueError) as info:
        call()
    message = str(info.value)
    assert argname in message and "\n" not in message


def test_existing_rod_functions_unchanged():
    # hystjax.presets builds its rod constants from these; their results must not move
    assert design.rod_volume_cm3(1.0, 0.001) == math.pi * 0.05**2 * 100.0
    # by hand: 0.5 x (pi 0.05^2 cm^2 x 100 cm) / (4 pi) emu/G = 0.5 x 0.0625 x 1e-3 A m^2/G
    assert design.rod_moment_per_gauss(1.0, 0.001, 0.5) == pytest.approx(3.125e-5, rel=1e-12)
    assert design.a_m2_per_gauss_to_ft_lb_per_oe_kg(1e-3) == 1.0 * 1e3 * (1e-7 / 1.3558179483314004)


# ------------------------------------------------------------------------------ plots ----


def _is_png(path):
    with open(path, "rb") as fh:
        return fh.read(8) == b"\x89PNG\r\n\x1a\n"


def test_design_plots(tmp_path):
    from matplotlib.figure import Figure

    from hystjax import design_plots

    g = np.array([0.5, 2.0, 10.0, 60.0])
    outs = [
        design_plots.plot_demag_factors(tmp_path / "demag.png", l_over_d=g),
        design_plots.plot_aspect_ratio_factor(tmp_path / "fa.png", l_over_d=g),
        design_plots.plot_torque_to_weight(tmp_path / "tw.png", l_over_d=g),
        design_plots.plot_coil_array_uniformity(tmp_path / "coils.png", grid_points=21),
    ]
    for fig, name in zip(outs, ("demag.png", "fa.png", "tw.png", "coils.png")):
        out = tmp_path / name
        assert isinstance(fig, Figure) and fig.axes  # a notebook shows it inline
        assert out.exists() and _is_png(out) and out.stat().st_size > 10_000
    assert isinstance(design_plots.plot_aspect_ratio_factor(l_over_d=g), Figure)  # no file
    assert not (tmp_path / "None").exists()
    curves = design_plots.demag_curves(g)
    assert np.isnan(curves["ge_eq10"][:2]).all() and np.isfinite(curves["ge_eq10"][2:]).all()
    assert curves["shortening_ratio"] == pytest.approx(design.shortening_ratio(g))
    with pytest.raises(ValueError, match="path must end in .png"):
        design_plots.plot_demag_factors(tmp_path / "demag.pdf", l_over_d=g)
    with pytest.raises(ValueError, match="l_over_d values must be in"):
        design_plots.plot_demag_factors(tmp_path / "x.png", l_over_d=[1.0, 5000.0])
