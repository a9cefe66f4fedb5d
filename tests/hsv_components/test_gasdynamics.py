"""Tests of hsv_components.physics.gasdynamics: table values, identities, properties, bad inputs.

Oracles
-------
* NACA Report 1135 (Ames Research Staff, 1953), gamma = 1.4: Table I (subsonic flow),
  Table II (supersonic flow: isentropic ratios, A/A*, nu, and the normal-shock columns),
  Chart 2 (maximum deflection) and the oblique-shock charts (weak wave angles, read to
  0.01 deg).  Tabulated numbers are compared to within half a unit of their last digit.
* Anderson, *Modern Compressible Flow*, Table A.3 (Rayleigh flow), four decimals.
* Independent re-derivations inside this file (bisection on the implicit
  theta-beta-M relation, golden-section maximisation of theta(beta)).
"""
from __future__ import annotations

import math
import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hsv_components.physics import gasdynamics as gd
from hsv_components.errors import (
    DetachedShockError,
    OutOfDomainError,
    PrandtlMeyerRangeError,
    ThermalChokingError,
)

G = 1.4  # gamma of every NACA 1135 table
DEG = math.pi / 180.0
PROPERTY = settings(max_examples=300, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


def half_unit(decimals: int) -> float:
    """Half a unit of the last digit of a number tabulated with ``decimals`` decimals."""
    return 0.5 * 10.0 ** (-decimals) * (1.0 + 1e-9)


def tan_deflection_implicit(mach: float, beta: float, gamma: float = G) -> float:
    """tan(theta) from the theta-beta-M relation, NACA 1135 Eq. (138)."""
    return (2.0 / math.tan(beta) * (mach * mach * math.sin(beta) ** 2 - 1.0)
            / (mach * mach * (gamma + math.cos(2.0 * beta)) + 2.0))


def beta_max_golden(mach: float, gamma: float = G) -> float:
    """Wave angle of maximum deflection by golden-section search on theta(beta)."""
    a, b = math.asin(1.0 / mach), 0.5 * math.pi
    inv_phi = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(200):
        c = b - inv_phi * (b - a)
        d = a + inv_phi * (b - a)
        if tan_deflection_implicit(mach, c, gamma) < tan_deflection_implicit(mach, d, gamma):
            a = c
        else:
            b = d
    return 0.5 * (a + b)


def beta_weak_bisection(mach: float, deflection: float, gamma: float = G) -> float:
    """Weak wave angle by bisection of the implicit relation on [mu, beta_max]."""
    lo, hi = math.asin(1.0 / mach), beta_max_golden(mach, gamma)
    target = math.tan(deflection)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if tan_deflection_implicit(mach, mid, gamma) < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def rayleigh_tt_textbook(mach: float, gamma: float = G) -> float:
    """Anderson MCF Eq. (3.89), written out independently."""
    m2 = mach * mach
    return (gamma + 1.0) * m2 / (1.0 + gamma * m2) ** 2 * (2.0 + (gamma - 1.0) * m2)


# ---------------------------------------------------------------------------------------
# Literal table values
# ---------------------------------------------------------------------------------------

# (function, mach, tabulated value, decimals of the table entry)
NACA_TABLE_VALUES = [
    # NACA 1135 Table I, subsonic flow, M = 0.50: p/pt = 0.84302, A/A* = 1.3398
    (lambda m: 1.0 / gd.isentropic_pressure_ratio(m), 0.5, 0.84302, 5),
    (gd.area_mach_ratio, 0.5, 1.3398, 4),
    # NACA 1135 Table II, supersonic flow, M = 1.50
    (gd.area_mach_ratio, 1.5, 1.1762, 4),
    (lambda m: gd.prandtl_meyer_angle_rad(m) / DEG, 1.5, 11.905, 3),
    (gd.normal_shock_mach, 1.5, 0.70109, 5),
    (gd.normal_shock_pressure_ratio, 1.5, 2.4583, 4),
    (gd.normal_shock_total_pressure_ratio, 1.5, 0.92979, 5),
    # NACA 1135 Table II, M = 2.00
    (lambda m: 1.0 / gd.isentropic_pressure_ratio(m), 2.0, 0.12780, 5),
    (lambda m: 1.0 / gd.isentropic_temperature_ratio(m), 2.0, 0.55556, 5),
    (gd.area_mach_ratio, 2.0, 1.6875, 4),
    (lambda m: gd.prandtl_meyer_angle_rad(m) / DEG, 2.0, 26.380, 3),
    (gd.normal_shock_mach, 2.0, 0.57735, 5),
    (gd.normal_shock_pressure_ratio, 2.0, 4.5000, 4),
    (gd.normal_shock_density_ratio, 2.0, 2.6667, 4),
    (gd.normal_shock_temperature_ratio, 2.0, 1.6875, 4),
    (gd.normal_shock_total_pressure_ratio, 2.0, 0.72087, 5),
    # NACA 1135 Table II, M = 3.00
    (lambda m: 1.0 / gd.isentropic_pressure_ratio(m), 3.0, 0.027224, 6),
    (gd.area_mach_ratio, 3.0, 4.2346, 4),
    (lambda m: gd.prandtl_meyer_angle_rad(m) / DEG, 3.0, 49.757, 3),
    (gd.normal_shock_mach, 3.0, 0.47519, 5),
    (gd.normal_shock_pressure_ratio, 3.0, 10.333, 3),
    (gd.normal_shock_density_ratio, 3.0, 3.8571, 4),
    (gd.normal_shock_temperature_ratio, 3.0, 2.6790, 4),
    (gd.normal_shock_total_pressure_ratio, 3.0, 0.32834, 5),
    # NACA 1135 Table II, M = 5.00
    (gd.area_mach_ratio, 5.0, 25.000, 3),
    (lambda m: gd.prandtl_meyer_angle_rad(m) / DEG, 5.0, 76.920, 3),
    (gd.normal_shock_mach, 5.0, 0.41523, 5),
    (gd.normal_shock_pressure_ratio, 5.0, 29.000, 3),
    (gd.normal_shock_temperature_ratio, 5.0, 5.8000, 4),
    (gd.normal_shock_total_pressure_ratio, 5.0, 0.061716, 6),
    # Anderson MCF Table A.3, Rayleigh flow
    (gd.rayleigh_total_temperature_ratio, 0.5, 0.6914, 4),
    (gd.rayleigh_pressure_ratio, 0.5, 1.7778, 4),
    (gd.rayleigh_temperature_ratio, 0.5, 0.7901, 4),
    (gd.rayleigh_total_temperature_ratio, 2.0, 0.7934, 4),
    (gd.rayleigh_pressure_ratio, 2.0, 0.3636, 4),
    (gd.rayleigh_temperature_ratio, 2.0, 0.5289, 4),
    (gd.rayleigh_total_temperature_ratio, 3.0, 0.6540, 4),
    (gd.rayleigh_pressure_ratio, 3.0, 0.1765, 4),
    (gd.rayleigh_temperature_ratio, 3.0, 0.2803, 4),
]


@pytest.mark.parametrize("func, mach, expected, decimals", NACA_TABLE_VALUES)
def test_tabulated_values(func, mach, expected, decimals):
    assert func(mach) == pytest.approx(expected, abs=half_unit(decimals))


# NACA 1135 Chart 2: maximum deflection of an attached shock [deg] (gamma = 1.4).
@pytest.mark.parametrize("mach, theta_max_deg", [(2.0, 22.97), (3.0, 34.07), (1.0e6, 45.58)])
def test_max_deflection_chart_values(mach, theta_max_deg):
    assert gd.max_deflection_rad(mach) / DEG == pytest.approx(theta_max_deg,
                                                              abs=half_unit(2))


def test_max_deflection_hypersonic_limit_is_asin_inverse_gamma():
    # M -> infinity: sin^2 beta_max -> (g+1)/(2g) and theta_max -> asin(1/g).
    for gamma in (1.1, 1.3, 1.4, 5.0 / 3.0):
        assert gd.max_deflection_rad(1.0e6, gamma) == pytest.approx(math.asin(1.0 / gamma),
                                                                    abs=1e-9)


# NACA 1135 oblique-shock charts, weak wave angle [deg] read to 0.01 deg.
@pytest.mark.parametrize("mach, deflection_deg, beta_deg",
                         [(2.0, 10.0, 39.31), (3.0, 10.0, 27.38), (5.0, 20.0, 29.80)])
def test_oblique_wave_angle_chart_values(mach, deflection_deg, beta_deg):
    beta = gd.oblique_shock_wave_angle_rad(mach, deflection_deg * DEG)
    assert beta / DEG == pytest.approx(beta_deg, abs=half_unit(2))
    # and to full precision against an independent bisection of the implicit relation
    assert beta == pytest.approx(beta_weak_bisection(mach, deflection_deg * DEG), abs=1e-12)
    assert tan_deflection_implicit(mach, beta) == pytest.approx(math.tan(deflection_deg * DEG),
                                                                abs=1e-14)


def test_oblique_closed_form_matches_textbook_trigonometric_form():
    # The textbook form (Anderson MCF / Emanuel), evaluated literally where it is
    # well conditioned, equals the cancellation-free evaluation of the module.
    for mach, deflection_deg in [(2.0, 10.0), (3.0, 20.0), (6.0, 12.0), (10.0, 30.0)]:
        theta = deflection_deg * DEG
        m2 = mach * mach
        a1 = 1.0 + 0.5 * (G - 1.0) * m2
        t2 = math.tan(theta) ** 2
        lam = math.sqrt((m2 - 1.0) ** 2 - 3.0 * a1 * (1.0 + 0.5 * (G + 1.0) * m2) * t2)
        chi = ((m2 - 1.0) ** 3 - 9.0 * a1 * (a1 + 0.25 * (G + 1.0) * m2 * m2) * t2) / lam ** 3
        tan_beta = ((m2 - 1.0 + 2.0 * lam * math.cos((4.0 * math.pi + math.acos(chi)) / 3.0))
                    / (3.0 * a1 * math.tan(theta)))
        assert gd.oblique_shock_wave_angle_rad(mach, theta) == pytest.approx(
            math.atan(tan_beta), rel=1e-12)


def test_oblique_downstream_state_textbook_values():
    # Anderson MCF Table A.2 / NACA 1135 charts: M = 2, theta = 10 deg:
    # M2 = 1.64, p2/p1 = 1.707; M = 2, theta = 20 deg: beta = 53.42 deg, M2 = 1.21.
    beta, m_down, p21, t21 = gd.oblique_shock(2.0, 10.0 * DEG)
    assert m_down == pytest.approx(1.64, abs=half_unit(2))
    assert p21 == pytest.approx(1.707, abs=half_unit(3))
    beta, m_down, p21, t21 = gd.oblique_shock(2.0, 20.0 * DEG)
    assert beta / DEG == pytest.approx(53.42, abs=half_unit(2))
    assert m_down == pytest.approx(1.21, abs=half_unit(2))


def test_max_prandtl_meyer_angle_value():
    # NACA 1135: nu_max = 130.45 deg for gamma = 1.4
    assert gd.max_prandtl_meyer_angle_rad() / DEG == pytest.approx(130.45, abs=half_unit(2))
    assert gd.max_prandtl_meyer_angle_rad(G) == pytest.approx(
        (math.sqrt(6.0) - 1.0) * math.pi / 2.0, rel=1e-15)


# ---------------------------------------------------------------------------------------
# Identities and limits
# ---------------------------------------------------------------------------------------

def test_normal_shock_at_mach_one_is_identity():
    for gamma in (1.1, 1.4, 5.0 / 3.0):
        assert gd.normal_shock_mach(1.0, gamma) == pytest.approx(1.0, abs=1e-15)
        assert gd.normal_shock_pressure_ratio(1.0, gamma) == pytest.approx(1.0, abs=1e-15)
        assert gd.normal_shock_temperature_ratio(1.0, gamma) == pytest.approx(1.0, abs=1e-15)
        assert gd.normal_shock_density_ratio(1.0, gamma) == pytest.approx(1.0, abs=1e-15)
        assert gd.normal_shock_total_pressure_ratio(1.0, gamma) == pytest.approx(1.0,
                                                                                 abs=1e-15)


def test_normal_shock_ratios_are_mutually_consistent():
    for mach in (1.2, 2.0, 4.5, 12.0):
        p21 = gd.normal_shock_pressure_ratio(mach)
        rho21 = gd.normal_shock_density_ratio(mach)
        assert gd.normal_shock_temperature_ratio(mach) == pytest.approx(p21 / rho21, rel=1e-14)
        # total pressure ratio = (p2/p1) (p02/p2)/(p01/p1)
        m2 = gd.normal_shock_mach(mach)
        expected = p21 * gd.isentropic_pressure_ratio(m2) / gd.isentropic_pressure_ratio(mach)
        assert gd.normal_shock_total_pressure_ratio(mach) == pytest.approx(expected, rel=1e-13)
        # total temperature is conserved
        t21 = gd.normal_shock_temperature_ratio(mach)
        assert t21 * gd.isentropic_temperature_ratio(m2) == pytest.approx(
            gd.isentropic_temperature_ratio(mach), rel=1e-14)


def test_oblique_shock_normal_component_is_a_normal_shock():
    # With beta = 90 deg the oblique relations are the normal-shock ones: every
    # oblique ratio equals the normal-shock ratio of M1 sin(beta).
    for mach, deflection_deg in [(1.5, 5.0), (2.0, 10.0), (4.0, 25.0), (8.0, 35.0)]:
        theta = deflection_deg * DEG
        beta, m_down, p21, t21 = gd.oblique_shock(mach, theta)
        mn = mach * math.sin(beta)
        assert p21 == pytest.approx(gd.normal_shock_pressure_ratio(mn), rel=1e-13)
        assert t21 == pytest.approx(gd.normal_shock_temperature_ratio(mn), rel=1e-13)
        assert gd.oblique_shock_density_ratio(mn) == pytest.approx(p21 / t21, rel=1e-13)
        assert m_down * math.sin(beta - theta) == pytest.approx(gd.normal_shock_mach(mn),
                                                                rel=1e-12)
    for mach in (1.3, 3.0, 9.0):
        assert gd.oblique_shock_density_ratio(mach) == pytest.approx(
            gd.normal_shock_density_ratio(mach), rel=1e-15)
        assert gd.oblique_shock_total_pressure_ratio(mach) == pytest.approx(
            gd.normal_shock_total_pressure_ratio(mach), rel=1e-15)


def test_zero_deflection_gives_the_mach_wave():
    for mach in (1.01, 2.0, 7.5, 30.0):
        beta, m_down, p21, t21 = gd.oblique_shock(mach, 0.0)
        assert beta == pytest.approx(math.asin(1.0 / mach), rel=1e-15)
        assert m_down == pytest.approx(mach, rel=1e-15)
        assert p21 == pytest.approx(1.0, abs=0.0)
        assert t21 == pytest.approx(1.0, abs=0.0)
        # continuity: a tiny deflection gives nearly the Mach angle
        assert gd.oblique_shock_wave_angle_rad(mach, 1e-10) == pytest.approx(
            math.asin(1.0 / mach), abs=1e-8)


def test_tiny_deflection_is_accurate():
    # The textbook trigonometric form loses ~eps/theta^2; the module must not.
    for mach in (1.2, 3.0, 10.0):
        for theta in (1e-12, 1e-8, 1e-5):
            beta = gd.oblique_shock_wave_angle_rad(mach, theta)
            assert tan_deflection_implicit(mach, beta) == pytest.approx(math.tan(theta),
                                                                        abs=1e-15)
            assert beta > math.asin(1.0 / mach)


def test_max_deflection_matches_numerical_maximum():
    for gamma in (1.2, 1.4, 5.0 / 3.0):
        for mach in (1.1, 1.5, 2.0, 3.0, 6.0, 20.0):
            beta_star = beta_max_golden(mach, gamma)
            theta_numeric = math.atan(tan_deflection_implicit(mach, beta_star, gamma))
            assert gd.max_deflection_rad(mach, gamma) == pytest.approx(theta_numeric,
                                                                       abs=1e-12)


def test_attached_up_to_the_maximum_deflection_and_detached_just_beyond():
    for mach in (1.2, 2.0, 3.0, 10.0):
        theta_max = gd.max_deflection_rad(mach)
        beta, m_down, p21, t21 = gd.oblique_shock(mach, theta_max)
        assert beta == pytest.approx(beta_max_golden(mach), abs=1e-6)  # double root
        with pytest.raises(DetachedShockError):
            gd.oblique_shock(mach, theta_max * (1.0 + 1e-9))


def test_max_deflection_at_mach_one_is_zero():
    assert gd.max_deflection_rad(1.0) == pytest.approx(0.0, abs=1e-15)


def test_prandtl_meyer_limits():
    assert gd.prandtl_meyer_angle_rad(1.0) == pytest.approx(0.0, abs=0.0)
    assert gd.mach_from_prandtl_meyer_angle(0.0) == pytest.approx(1.0, abs=0.0)
    assert gd.prandtl_meyer_angle_rad(1.0e6) == pytest.approx(gd.max_prandtl_meyer_angle_rad(),
                                                              abs=1e-5)
    # nu ~ 2 (2 (M-1))^(3/2) / (3 (g+1)) next to M = 1
    for dm in (1e-6, 1e-9, 1e-12):
        nu = 2.0 * (2.0 * dm) ** 1.5 / (3.0 * (G + 1.0))
        assert gd.mach_from_prandtl_meyer_angle(nu) == pytest.approx(1.0 + dm, rel=1e-14)


def test_prandtl_meyer_accuracy_up_to_high_mach():
    for mach in (1.0001, 1.5, 3.0, 10.0, 25.0, 60.0, 100.0):
        for gamma in (1.4, 1.2, 5.0 / 3.0):
            nu = gd.prandtl_meyer_angle_rad(mach, gamma)
            assert gd.mach_from_prandtl_meyer_angle(nu, gamma) == pytest.approx(mach, rel=1e-12)


def test_prandtl_meyer_expansion_consistency():
    assert gd.prandtl_meyer_expansion(2.5, 0.0)[0] == pytest.approx(2.5, abs=0.0)
    assert gd.prandtl_meyer_expansion(2.5, 0.0)[1] == pytest.approx(1.0, abs=0.0)
    assert gd.prandtl_meyer_expansion(2.5, 0.0)[2] == pytest.approx(1.0, abs=0.0)
    for mach, turn_deg in [(1.0, 10.0), (2.0, 5.0), (3.0, 20.0), (6.0, 30.0)]:
        turn = turn_deg * DEG
        m_down, p21, t21 = gd.prandtl_meyer_expansion(mach, turn)
        assert gd.prandtl_meyer_angle_rad(m_down) - gd.prandtl_meyer_angle_rad(mach) == \
            pytest.approx(turn, abs=1e-14)
        assert p21 == pytest.approx(gd.isentropic_pressure_ratio(mach)
                                    / gd.isentropic_pressure_ratio(m_down), rel=1e-13)
        assert t21 == pytest.approx(gd.isentropic_temperature_ratio(mach)
                                    / gd.isentropic_temperature_ratio(m_down), rel=1e-14)
    # NACA 1135 Table II: from M = 2 (nu = 26.380 deg) a 23.377 deg turn reaches M = 3
    m_down, _, _ = gd.prandtl_meyer_expansion(2.0, (49.757 - 26.380) * DEG)
    assert m_down == pytest.approx(3.0, abs=2e-4)


def test_area_ratio_limits():
    assert gd.mach_from_area_ratio(1.0) == pytest.approx(1.0, abs=0.0)
    assert gd.mach_from_area_ratio(1.0, supersonic=False) == pytest.approx(1.0, abs=0.0)
    assert gd.area_mach_ratio(1.0) == pytest.approx(1.0, abs=1e-15)
    # NACA 1135 Table II: A/A* = 4.2346 at M = 3 and 1.6875 (exactly 27/16) at M = 2
    assert gd.mach_from_area_ratio(27.0 / 16.0) == pytest.approx(2.0, rel=1e-14)
    assert gd.mach_from_area_ratio(4.2346) == pytest.approx(3.0, abs=1e-4)
    # M -> 0: A/A* ~ (2/(g+1))^((g+1)/(2(g-1))) / M
    assert gd.mach_from_area_ratio(1e8, supersonic=False) == pytest.approx(
        (2.0 / (G + 1.0)) ** 3 / 1e8, rel=1e-12)


def test_area_change_consistency():
    assert gd.mach_after_area_change(2.3, 1.0) == pytest.approx(2.3, abs=0.0)
    for mach_in, ratio in [(2.0, 2.5), (3.0, 0.5), (5.0, 10.0), (0.3, 1.5), (0.5, 0.8),
                           (1.0, 2.0)]:
        m_out = gd.mach_after_area_change(mach_in, ratio)
        assert (m_out > 1.0) == (mach_in > 1.0)
        assert gd.area_mach_ratio(m_out) / gd.area_mach_ratio(mach_in) == pytest.approx(
            ratio, rel=1e-13)
    # contracting exactly to the throat gives M = 1
    assert gd.mach_after_area_change(2.0, 16.0 / 27.0) == pytest.approx(1.0, abs=1e-7)


def test_rayleigh_limits_and_monotonicity():
    assert gd.rayleigh_total_temperature_ratio(1.0) == pytest.approx(1.0, abs=1e-15)
    assert gd.rayleigh_pressure_ratio(1.0) == pytest.approx(1.0, abs=1e-15)
    assert gd.rayleigh_temperature_ratio(1.0) == pytest.approx(1.0, abs=1e-15)
    assert gd.rayleigh_mach_from_total_temperature_ratio(1.0) == pytest.approx(1.0, abs=0.0)
    assert gd.rayleigh_mach_from_total_temperature_ratio(1.0, supersonic=False) == \
        pytest.approx(1.0, abs=0.0)
    assert gd.rayleigh_total_temperature_ratio(1.0e4) == pytest.approx(1.0 - 1.0 / G ** 2,
                                                                       rel=1e-7)
    subsonic = [gd.rayleigh_total_temperature_ratio(0.01 * i) for i in range(101)]
    supersonic = [gd.rayleigh_total_temperature_ratio(1.0 + 0.05 * i) for i in range(400)]
    assert all(a < b for a, b in zip(subsonic, subsonic[1:]))
    assert all(a > b for a, b in zip(supersonic, supersonic[1:]))
    for mach in (0.2, 0.7, 1.6, 4.0):
        assert gd.rayleigh_total_temperature_ratio(mach) == pytest.approx(
            rayleigh_tt_textbook(mach), rel=1e-14)
        assert gd.rayleigh_temperature_ratio(mach) == pytest.approx(
            mach ** 2 * gd.rayleigh_pressure_ratio(mach) ** 2, rel=1e-14)


def test_rayleigh_heat_addition_consistency():
    m, p, t = gd.rayleigh_heat_addition(2.5, 1.0)
    assert m == pytest.approx(2.5, abs=0.0)
    assert p == pytest.approx(1.0, abs=0.0)
    assert t == pytest.approx(1.0, abs=0.0)
    for mach_in, ratio in [(2.0, 1.1), (3.0, 1.4), (6.0, 1.5), (0.3, 2.0), (2.5, 0.9)]:
        m_out, p21, t21 = gd.rayleigh_heat_addition(mach_in, ratio)
        assert (m_out > 1.0) == (mach_in > 1.0)
        assert gd.rayleigh_total_temperature_ratio(m_out) / \
            gd.rayleigh_total_temperature_ratio(mach_in) == pytest.approx(ratio, rel=1e-12)
        assert p21 == pytest.approx(gd.rayleigh_pressure_ratio(m_out)
                                    / gd.rayleigh_pressure_ratio(mach_in), rel=1e-13)
        assert t21 == pytest.approx(gd.rayleigh_temperature_ratio(m_out)
                                    / gd.rayleigh_temperature_ratio(mach_in), rel=1e-13)
        # total temperature: T0_out/T0_in = (T_out/T_in)(1 + k M_out^2)/(1 + k M_in^2)
        assert t21 * gd.isentropic_temperature_ratio(m_out) / \
            gd.isentropic_temperature_ratio(mach_in) == pytest.approx(ratio, rel=1e-12)
    # heating supersonic flow slows it down; heating right up to choking gives M = 1
    assert gd.rayleigh_heat_addition(3.0, 1.2)[0] < 3.0
    limit = 1.0 / gd.rayleigh_total_temperature_ratio(2.0)
    assert gd.rayleigh_heat_addition(2.0, limit)[0] == pytest.approx(1.0, abs=1e-7)


def test_other_gamma_closed_forms():
    gamma = 1.3
    for mach, deflection_deg in [(2.0, 8.0), (4.0, 30.0), (12.0, 40.0)]:
        theta = deflection_deg * DEG
        beta = gd.oblique_shock_wave_angle_rad(mach, theta, gamma)
        assert tan_deflection_implicit(mach, beta, gamma) == pytest.approx(math.tan(theta),
                                                                           rel=1e-12)
    assert gd.area_mach_ratio(2.0, gamma) == pytest.approx(
        ((2.0 + (gamma - 1.0) * 4.0) / (gamma + 1.0)) ** ((gamma + 1.0) / (2.0 * (gamma - 1.0)))
        / 2.0, rel=1e-14)


# ---------------------------------------------------------------------------------------
# Property tests
# ---------------------------------------------------------------------------------------

gammas = st.floats(min_value=1.05, max_value=5.0 / 3.0)


@PROPERTY
@given(mach=st.floats(min_value=1.0001, max_value=50.0), gamma=gammas)
def test_prandtl_meyer_round_trip(mach, gamma):
    nu = gd.prandtl_meyer_angle_rad(mach, gamma)
    assert gd.mach_from_prandtl_meyer_angle(nu, gamma) == pytest.approx(mach, rel=1e-10)


@PROPERTY
@given(mach=st.floats(min_value=1.0001, max_value=50.0))
def test_prandtl_meyer_round_trip_air(mach):
    nu = gd.prandtl_meyer_angle_rad(mach)
    assert gd.mach_from_prandtl_meyer_angle(nu) == pytest.approx(mach, rel=1e-10)


@PROPERTY
@given(mach=st.floats(min_value=1.001, max_value=50.0), gamma=gammas)
def test_area_ratio_round_trip_supersonic(mach, gamma):
    area = gd.area_mach_ratio(mach, gamma)
    assert gd.mach_from_area_ratio(area, True, gamma) == pytest.approx(mach, rel=1e-10)


@PROPERTY
@given(mach=st.floats(min_value=0.001, max_value=0.999), gamma=gammas)
def test_area_ratio_round_trip_subsonic(mach, gamma):
    area = gd.area_mach_ratio(mach, gamma)
    assert gd.mach_from_area_ratio(area, False, gamma) == pytest.approx(mach, rel=1e-10)


@PROPERTY
@given(mach_in=st.floats(min_value=1.01, max_value=20.0),
       mach_out=st.floats(min_value=1.01, max_value=20.0))
def test_area_change_round_trip_supersonic(mach_in, mach_out):
    ratio = gd.area_mach_ratio(mach_out) / gd.area_mach_ratio(mach_in)
    assert gd.mach_after_area_change(mach_in, ratio) == pytest.approx(mach_out, rel=1e-10)


@PROPERTY
@given(mach_in=st.floats(min_value=0.01, max_value=0.99),
       mach_out=st.floats(min_value=0.01, max_value=0.99))
def test_area_change_round_trip_subsonic(mach_in, mach_out):
    ratio = gd.area_mach_ratio(mach_out) / gd.area_mach_ratio(mach_in)
    assert gd.mach_after_area_change(mach_in, ratio) == pytest.approx(mach_out, rel=1e-10)


@PROPERTY
@given(mach=st.floats(min_value=1.001, max_value=30.0), gamma=gammas)
def test_rayleigh_round_trip_supersonic(mach, gamma):
    ratio = gd.rayleigh_total_temperature_ratio(mach, gamma)
    assert gd.rayleigh_mach_from_total_temperature_ratio(ratio, True, gamma) == \
        pytest.approx(mach, rel=1e-10)


@PROPERTY
@given(mach=st.floats(min_value=1e-6, max_value=0.999), gamma=gammas)
def test_rayleigh_round_trip_subsonic(mach, gamma):
    ratio = gd.rayleigh_total_temperature_ratio(mach, gamma)
    assert gd.rayleigh_mach_from_total_temperature_ratio(ratio, False, gamma) == \
        pytest.approx(mach, rel=1e-10)


@PROPERTY
@given(mach=st.floats(min_value=1.05, max_value=30.0),
       fraction=st.floats(min_value=0.0, max_value=0.999), gamma=gammas)
def test_oblique_closed_form_satisfies_implicit_relation(mach, fraction, gamma):
    theta = fraction * gd.max_deflection_rad(mach, gamma)
    beta = gd.oblique_shock_wave_angle_rad(mach, theta, gamma)
    assert math.asin(1.0 / mach) * (1.0 - 1e-15) <= beta < 0.5 * math.pi
    assert tan_deflection_implicit(mach, beta, gamma) == pytest.approx(math.tan(theta),
                                                                       abs=1e-10)


@PROPERTY
@given(mach=st.floats(min_value=1.05, max_value=30.0),
       fraction=st.floats(min_value=0.0, max_value=1.0))
def test_oblique_shock_physics(mach, fraction):
    theta = fraction * gd.max_deflection_rad(mach)
    beta, m_down, p21, t21 = gd.oblique_shock(mach, theta)
    assert m_down <= mach * (1.0 + 1e-13)
    if fraction <= 0.9:  # weak solution is supersonic except close to theta_max
        assert m_down > 1.0
    assert p21 >= 1.0 - 1e-13  # rounding of (M^2-1) tan^2(beta) - 1 at tiny deflections
    assert t21 >= 1.0 - 1e-13
    mach_normal = max(1.0, mach * math.sin(beta))
    # entropy never decreases
    assert gd.oblique_shock_total_pressure_ratio(mach_normal) <= 1.0 + 1e-15


@PROPERTY
@given(mach=st.floats(min_value=1.0, max_value=1.0e3), gamma=gammas)
def test_normal_shock_entropy_rises(mach, gamma):
    assert gd.normal_shock_total_pressure_ratio(mach, gamma) <= 1.0 + 1e-15
    assert gd.normal_shock_mach(mach, gamma) <= 1.0 + 1e-15


@PROPERTY
@given(mach=st.floats(min_value=1.0, max_value=20.0),
       fraction=st.floats(min_value=0.0, max_value=0.99))
def test_prandtl_meyer_expansion_properties(mach, fraction):
    turn = fraction * (gd.max_prandtl_meyer_angle_rad() - gd.prandtl_meyer_angle_rad(mach))
    m_down, p21, t21 = gd.prandtl_meyer_expansion(mach, turn)
    assert m_down >= mach * (1.0 - 1e-13)
    assert 0.0 < p21 <= 1.0 + 1e-13
    assert 0.0 < t21 <= 1.0 + 1e-13


# Every public function either returns finite numbers or raises OutOfDomainError,
# whatever floats it is given (NaN, infinities, zeros, huge and tiny values).
any_float = st.floats(allow_nan=True, allow_infinity=True)
FUZZ_CASES = {
    "isentropic_temperature_ratio": (gd.isentropic_temperature_ratio, 1),
    "isentropic_pressure_ratio": (gd.isentropic_pressure_ratio, 1),
    "area_mach_ratio": (gd.area_mach_ratio, 1),
    "mach_from_area_ratio": (gd.mach_from_area_ratio, 1),
    "mach_after_area_change": (gd.mach_after_area_change, 2),
    "normal_shock_mach": (gd.normal_shock_mach, 1),
    "normal_shock_pressure_ratio": (gd.normal_shock_pressure_ratio, 1),
    "normal_shock_temperature_ratio": (gd.normal_shock_temperature_ratio, 1),
    "normal_shock_density_ratio": (gd.normal_shock_density_ratio, 1),
    "normal_shock_total_pressure_ratio": (gd.normal_shock_total_pressure_ratio, 1),
    "max_deflection_rad": (gd.max_deflection_rad, 1),
    "oblique_shock_wave_angle_rad": (gd.oblique_shock_wave_angle_rad, 2),
    "oblique_shock": (gd.oblique_shock, 2),
    "oblique_shock_density_ratio": (gd.oblique_shock_density_ratio, 1),
    "oblique_shock_total_pressure_ratio": (gd.oblique_shock_total_pressure_ratio, 1),
    "prandtl_meyer_angle_rad": (gd.prandtl_meyer_angle_rad, 1),
    "max_prandtl_meyer_angle_rad": (gd.max_prandtl_meyer_angle_rad, 0),
    "mach_from_prandtl_meyer_angle": (gd.mach_from_prandtl_meyer_angle, 1),
    "prandtl_meyer_expansion": (gd.prandtl_meyer_expansion, 2),
    "rayleigh_total_temperature_ratio": (gd.rayleigh_total_temperature_ratio, 1),
    "rayleigh_pressure_ratio": (gd.rayleigh_pressure_ratio, 1),
    "rayleigh_temperature_ratio": (gd.rayleigh_temperature_ratio, 1),
    "rayleigh_mach_from_total_temperature_ratio":
        (gd.rayleigh_mach_from_total_temperature_ratio, 1),
    "rayleigh_heat_addition": (gd.rayleigh_heat_addition, 2),
}


@pytest.mark.parametrize("name", sorted(FUZZ_CASES))
@settings(max_examples=150, deadline=None)
@given(x=any_float, y=any_float, gamma=st.one_of(st.just(G), any_float))
def test_never_nan_only_domain_errors(name, x, y, gamma):
    func, n_args = FUZZ_CASES[name]
    args = (x, y)[:n_args]
    try:
        result = func(*args, gamma=gamma)
    except OutOfDomainError:
        return
    values = result if isinstance(result, tuple) else (result,)
    assert all(math.isfinite(v) for v in values), (name, args, gamma, result)


@PROPERTY
@given(x=st.floats(min_value=1.0, max_value=1.0e6), y=st.floats(min_value=0.0, max_value=2.0))
def test_never_nan_in_range_inputs(x, y):
    for func in (gd.oblique_shock, gd.prandtl_meyer_expansion, gd.rayleigh_heat_addition,
                 gd.mach_after_area_change):
        try:
            result = func(x, y)
        except OutOfDomainError:
            continue
        assert all(math.isfinite(v) for v in (result if isinstance(result, tuple)
                                              else (result,)))


# ---------------------------------------------------------------------------------------
# Bad inputs
# ---------------------------------------------------------------------------------------

def message_for(quantity: str, value: float) -> str:
    """Regex the error message must contain: the quantity, its value and a range."""
    return re.escape(f"{quantity}={value:.6g} is outside the allowed range [")


NAN = math.nan
BAD_INPUTS = [
    # detached shocks
    (gd.oblique_shock, (2.0, 25.0 * DEG), DetachedShockError,
     message_for("deflection_rad", 25.0 * DEG)),
    (gd.oblique_shock_wave_angle_rad, (3.0, 40.0 * DEG), DetachedShockError,
     message_for("deflection_rad", 40.0 * DEG)),
    (gd.oblique_shock, (10.0, 2.0), DetachedShockError, message_for("deflection_rad", 2.0)),
    # negative deflection
    (gd.oblique_shock, (2.0, -0.1), OutOfDomainError, message_for("deflection_rad", -0.1)),
    # subsonic or sonic where supersonic flow is needed
    (gd.oblique_shock, (0.8, 0.1), OutOfDomainError, message_for("mach", 0.8)),
    (gd.oblique_shock, (1.0, 0.0), OutOfDomainError, message_for("mach", 1.0)),
    (gd.normal_shock_pressure_ratio, (0.5,), OutOfDomainError, message_for("mach", 0.5)),
    (gd.normal_shock_total_pressure_ratio, (0.99,), OutOfDomainError,
     message_for("mach", 0.99)),
    (gd.max_deflection_rad, (0.7,), OutOfDomainError, message_for("mach", 0.7)),
    (gd.prandtl_meyer_angle_rad, (0.9,), OutOfDomainError, message_for("mach", 0.9)),
    (gd.prandtl_meyer_expansion, (0.9, 0.1), OutOfDomainError, message_for("mach", 0.9)),
    (gd.area_mach_ratio, (0.0,), OutOfDomainError, message_for("mach", 0.0)),
    (gd.area_mach_ratio, (1e-300,), OutOfDomainError, message_for("mach", 1e-300)),
    (gd.rayleigh_heat_addition, (0.0, 1.1), OutOfDomainError, message_for("mach", 0.0)),
    (gd.isentropic_temperature_ratio, (-1.0,), OutOfDomainError, message_for("mach", -1.0)),
    # NaN and infinite inputs
    (gd.oblique_shock, (NAN, 0.1), OutOfDomainError, message_for("mach", NAN)),
    (gd.oblique_shock, (2.0, NAN), OutOfDomainError, message_for("deflection_rad", NAN)),
    (gd.normal_shock_mach, (NAN,), OutOfDomainError, message_for("mach", NAN)),
    (gd.isentropic_pressure_ratio, (math.inf,), OutOfDomainError,
     message_for("mach", math.inf)),
    (gd.prandtl_meyer_expansion, (2.0, NAN), PrandtlMeyerRangeError,
     message_for("turn_rad", NAN)),
    (gd.mach_from_prandtl_meyer_angle, (NAN,), PrandtlMeyerRangeError,
     message_for("nu_rad", NAN)),
    (gd.mach_from_area_ratio, (NAN,), OutOfDomainError, message_for("area_ratio", NAN)),
    (gd.mach_after_area_change, (2.0, NAN), OutOfDomainError, message_for("area_ratio", NAN)),
    (gd.rayleigh_heat_addition, (2.0, NAN), OutOfDomainError,
     message_for("total_temperature_ratio_out_in", NAN)),
    (gd.rayleigh_mach_from_total_temperature_ratio, (NAN,), OutOfDomainError,
     message_for("total_temperature_ratio_to_choking", NAN)),
    (gd.isentropic_temperature_ratio, (2.0, NAN), OutOfDomainError, message_for("gamma", NAN)),
    (gd.isentropic_temperature_ratio, (2.0, 1.0), OutOfDomainError, message_for("gamma", 1.0)),
    # over-expansion past nu_max
    (gd.prandtl_meyer_expansion, (2.0, 2.0), PrandtlMeyerRangeError,
     message_for("turn_rad", 2.0)),
    (gd.prandtl_meyer_expansion, (2.0, -0.01), PrandtlMeyerRangeError,
     message_for("turn_rad", -0.01)),
    (gd.mach_from_prandtl_meyer_angle, (2.3,), PrandtlMeyerRangeError,
     message_for("nu_rad", 2.3)),
    (gd.mach_from_prandtl_meyer_angle, (-0.1,), PrandtlMeyerRangeError,
     message_for("nu_rad", -0.1)),
    # thermal choking
    (gd.rayleigh_mach_from_total_temperature_ratio, (1.2,), ThermalChokingError,
     message_for("total_temperature_ratio_to_choking", 1.2)),
    (gd.rayleigh_heat_addition, (2.0, 1.5), ThermalChokingError,
     message_for("total_temperature_ratio_to_choking",
                 1.5 * gd.rayleigh_total_temperature_ratio(2.0))),
    (gd.rayleigh_heat_addition, (0.5, 1.5), ThermalChokingError,
     message_for("total_temperature_ratio_to_choking",
                 1.5 * gd.rayleigh_total_temperature_ratio(0.5))),
    (gd.rayleigh_mach_from_total_temperature_ratio, (0.45,), OutOfDomainError,
     message_for("total_temperature_ratio_to_choking", 0.45)),
    # area ratio below 1 and area changes through M = 1
    (gd.mach_from_area_ratio, (0.9,), OutOfDomainError, message_for("area_ratio", 0.9)),
    (gd.mach_after_area_change, (2.0, 0.5), OutOfDomainError, message_for("area_ratio", 0.5)),
    (gd.mach_after_area_change, (0.5, 0.5), OutOfDomainError, message_for("area_ratio", 0.5)),
    (gd.mach_after_area_change, (2.0, -1.0), OutOfDomainError,
     message_for("area_ratio", -1.0)),
]


@pytest.mark.parametrize("func, args, exc, match", BAD_INPUTS)
def test_bad_inputs_raise_named_errors(func, args, exc, match):
    with pytest.raises(exc, match=match):
        func(*args)


def test_detached_shock_error_carries_the_maximum_deflection():
    with pytest.raises(DetachedShockError) as info:
        gd.oblique_shock(2.0, 25.0 * DEG)
    assert info.value.quantity == "deflection_rad"
    assert info.value.value == pytest.approx(25.0 * DEG, rel=0.0)
    assert info.value.lower == pytest.approx(0.0, abs=0.0)
    assert info.value.upper == pytest.approx(gd.max_deflection_rad(2.0), rel=1e-15)
    assert "22.9735" in str(info.value)  # theta_max in degrees, named in the detail


def test_thermal_choking_message_names_the_ratio_reached_and_the_limit():
    r_in = gd.rayleigh_total_temperature_ratio(2.0)
    with pytest.raises(ThermalChokingError) as info:
        gd.rayleigh_heat_addition(2.0, 1.5)
    text = str(info.value)
    assert info.value.value == pytest.approx(1.5 * r_in, rel=1e-15)
    assert info.value.upper == pytest.approx(1.0, abs=0.0)
    assert f"{1.5 * r_in:.6g}" in text
    assert "[0, 1]" in text
    assert f"{1.0 / r_in:.6g}" in text  # largest admissible Tt_out/Tt_in


def test_area_change_error_gives_the_admissible_range():
    with pytest.raises(OutOfDomainError) as info:
        gd.mach_after_area_change(2.0, 0.5)
    assert info.value.quantity == "area_ratio"
    assert info.value.lower == pytest.approx(16.0 / 27.0, rel=1e-12)  # A*/A_in at M = 2
    assert "M = 1" in str(info.value)


def test_prandtl_meyer_error_gives_the_remaining_turn():
    with pytest.raises(PrandtlMeyerRangeError) as info:
        gd.prandtl_meyer_expansion(2.0, 2.0)
    assert info.value.upper == pytest.approx(
        gd.max_prandtl_meyer_angle_rad() - gd.prandtl_meyer_angle_rad(2.0), rel=1e-14)


def test_public_api_is_complete():
    names = {"isentropic_temperature_ratio", "isentropic_pressure_ratio", "area_mach_ratio",
             "mach_from_area_ratio", "mach_after_area_change", "normal_shock_mach",
             "normal_shock_pressure_ratio", "normal_shock_temperature_ratio",
             "normal_shock_density_ratio", "normal_shock_total_pressure_ratio",
             "max_deflection_rad", "oblique_shock_wave_angle_rad", "oblique_shock",
             "oblique_shock_density_ratio", "oblique_shock_total_pressure_ratio",
             "prandtl_meyer_angle_rad", "max_prandtl_meyer_angle_rad",
             "mach_from_prandtl_meyer_angle", "prandtl_meyer_expansion",
             "rayleigh_total_temperature_ratio", "rayleigh_pressure_ratio",
             "rayleigh_temperature_ratio", "rayleigh_mach_from_total_temperature_ratio",
             "rayleigh_heat_addition"}
    missing = names - set(gd.__all__)
    assert not missing, missing
    for name in names:
        assert callable(getattr(gd, name)), name
