"""Tests of hsv_components.physics.atmosphere: US Standard Atmosphere 1976 and the Parker exponential.

Oracles
-------
* U.S. Standard Atmosphere 1976, NOAA-S/T 76-1562, Table I (geometric altitude):
  temperature, pressure, density, speed of sound.
* An independent re-derivation of the seven-layer model (US1976 Table 4, Eqs. 18, 23,
  33a/33b, 42, 50) written out below with its own constants.
* Parker, Serrani, Yurkovich, Bolender and Doman (2007): rho = rho0 exp(-(h - h0)/hs),
  rho0 = 6.7429e-5 slug/ft^3, h0 = 85,000 ft, hs = 21,358.8 ft.
"""
from __future__ import annotations

import math

import pytest

from hsv_components.physics import atmosphere as atm
from hsv_components.errors import OutOfDomainError
from hsv_components.units import FT, SLUG_PER_FT3

# ---------------------------------------------------------------------------------------
# US1976 Table I values, geometric altitude
# ---------------------------------------------------------------------------------------

# altitude [m], T [K], p [Pa], rho [kg/m^3], a [m/s]  (NOAA-S/T 76-1562, Table I)
US1976_TABLE_I = [
    (0.0, 288.150, 101_325.0, 1.2250, 340.294),
    (11_000.0, 216.774, 22_699.9, 0.36480, 295.154),
    (20_000.0, 216.650, 5_529.3, 0.088910, 295.069),
    (30_000.0, 226.509, 1_197.0, 0.018410, 301.709),
    (40_000.0, 250.350, 287.14, 0.0039957, 317.189),
]


@pytest.mark.parametrize("altitude_m, t_k, p_pa, rho, a", US1976_TABLE_I)
def test_us1976_table_values(altitude_m, t_k, p_pa, rho, a):
    t, p, d, c = atm.us1976_state(altitude_m)
    assert t == pytest.approx(t_k, rel=1e-4)
    assert p == pytest.approx(p_pa, rel=2e-4)
    assert d == pytest.approx(rho, rel=2e-4)
    assert c == pytest.approx(a, rel=1e-4)


def test_us1976_record_matches_tuple():
    state = atm.us1976(25_000.0)
    t, p, d, c = atm.us1976_state(25_000.0)
    assert state.temperature_K == pytest.approx(t, rel=0.0)
    assert state.pressure_Pa == pytest.approx(p, rel=0.0)
    assert state.density_kg_m3 == pytest.approx(d, rel=0.0)
    assert state.speed_of_sound_m_s == pytest.approx(c, rel=0.0)


# ---------------------------------------------------------------------------------------
# Independent re-derivation
# ---------------------------------------------------------------------------------------

_R_STAR = 8314.32  # J/(kmol K), US1976
_M0 = 28.9644  # kg/kmol, US1976 sea-level molecular weight
_G0 = 9.80665  # m/s^2
_R0 = 6_356_766.0  # m, US1976 effective Earth radius
_GAMMA = 1.4
# US1976 Table 4: base geopotential altitude [m], lapse rate [K/m]
_LAYERS = [(0.0, -6.5e-3), (11_000.0, 0.0), (20_000.0, 1.0e-3), (32_000.0, 2.8e-3),
           (47_000.0, 0.0), (51_000.0, -2.8e-3), (71_000.0, -2.0e-3)]


def reference_us1976(altitude_m: float) -> tuple[float, float, float, float]:
    """US1976 below 86 km from the equations, integrating the layers from sea level."""
    r = _R_STAR / _M0
    h = _R0 * altitude_m / (_R0 + altitude_m)  # Eq. 18
    t_base, p_base = 288.15, 101_325.0
    for i, (h_base, lapse) in enumerate(_LAYERS):
        h_top = _LAYERS[i + 1][0] if i + 1 < len(_LAYERS) else math.inf
        dh = min(h, h_top) - h_base
        t_top = t_base + lapse * dh  # Eq. 23
        if lapse == 0.0:
            p_top = p_base * math.exp(-_G0 * dh / (r * t_base))  # Eq. 33b
        else:
            p_top = p_base * (t_base / t_top) ** (_G0 / (r * lapse))  # Eq. 33a
        if h <= h_top:
            return t_top, p_top, p_top / (r * t_top), math.sqrt(_GAMMA * r * t_top)
        t_base, p_base = t_top, p_top
    raise AssertionError("unreachable")


def geometric_of_geopotential(h_m: float) -> float:
    """Geometric altitude of a geopotential altitude (inverse of US1976 Eq. 18)."""
    return _R0 * h_m / (_R0 - h_m)


BREAKPOINTS_GEOPOTENTIAL = [11_000.0, 20_000.0, 32_000.0, 47_000.0, 51_000.0, 71_000.0]
CHECK_ALTITUDES = (
    [0.0, 86_000.0]
    + [geometric_of_geopotential(h) for h in BREAKPOINTS_GEOPOTENTIAL]
    + [geometric_of_geopotential(0.5 * (a + b))  # mid-layer
       for a, b in zip([0.0] + BREAKPOINTS_GEOPOTENTIAL, BREAKPOINTS_GEOPOTENTIAL + [84_852.0])]
)


@pytest.mark.parametrize("altitude_m", CHECK_ALTITUDES)
def test_us1976_matches_independent_derivation(altitude_m):
    t_ref, p_ref, rho_ref, a_ref = reference_us1976(altitude_m)
    t, p, rho, a = atm.us1976_state(altitude_m)
    assert t == pytest.approx(t_ref, rel=1e-12)
    assert p == pytest.approx(p_ref, rel=1e-11)
    assert rho == pytest.approx(rho_ref, rel=1e-11)
    assert a == pytest.approx(a_ref, rel=1e-12)


@pytest.mark.parametrize("h_geopotential", BREAKPOINTS_GEOPOTENTIAL)
def test_us1976_is_continuous_at_layer_boundaries(h_geopotential):
    z = geometric_of_geopotential(h_geopotential)
    below = atm.us1976_state(z * (1.0 - 1e-12))
    above = atm.us1976_state(z * (1.0 + 1e-12))
    assert below[0] == pytest.approx(above[0], rel=1e-9)
    assert below[1] == pytest.approx(above[1], rel=1e-9)


def test_geopotential_altitude():
    assert atm.geopotential_altitude_m(0.0) == pytest.approx(0.0, abs=0.0)
    assert atm.geopotential_altitude_m(11_000.0) == pytest.approx(
        6_356_766.0 * 11_000.0 / 6_367_766.0, rel=1e-15)


def test_us1976_hydrostatic_and_ideal_gas():
    # dp/dz = -rho g(z), g = g0 (r0/(r0 + z))^2, checked by a central difference
    for z in (5_000.0, 15_000.0, 35_000.0, 60_000.0):
        dz = 1.0
        dpdz = (atm.us1976_state(z + dz)[1] - atm.us1976_state(z - dz)[1]) / (2.0 * dz)
        t, p, rho, _ = atm.us1976_state(z)
        g = _G0 * (_R0 / (_R0 + z)) ** 2
        assert dpdz == pytest.approx(-rho * g, rel=1e-6)
        assert p == pytest.approx(rho * (_R_STAR / _M0) * t, rel=1e-14)


@pytest.mark.parametrize("altitude_m", [-1.0, 90_000.0, math.nan, math.inf])
def test_us1976_range_error(altitude_m):
    with pytest.raises(OutOfDomainError, match=f"altitude_m={altitude_m:.6g}") as info:
        atm.us1976_state(altitude_m)
    assert info.value.lower == pytest.approx(0.0, abs=0.0)
    assert info.value.upper == pytest.approx(86_000.0, rel=0.0)
    with pytest.raises(OutOfDomainError):
        atm.parker_exponential_state(altitude_m)


# ---------------------------------------------------------------------------------------
# Parker et al. exponential density
# ---------------------------------------------------------------------------------------

RHO0_SLUG_FT3 = 6.7429e-5
H0_FT = 85_000.0
HS_FT = 21_358.8


def test_parker_reference_density_at_85000_ft():
    rho = atm.parker_exponential_state(H0_FT * FT)[2]
    assert rho / SLUG_PER_FT3 == pytest.approx(RHO0_SLUG_FT3, rel=1e-14)
    assert atm.PARKER_RHO0_KG_M3 == pytest.approx(RHO0_SLUG_FT3 * SLUG_PER_FT3, rel=1e-15)


@pytest.mark.parametrize("altitude_ft", [70_000.0, 85_000.0, 100_000.0, 110_000.0, 130_000.0])
def test_parker_scale_height(altitude_ft):
    rho = atm.parker_exponential_state(altitude_ft * FT)[2]
    rho_up = atm.parker_exponential_state((altitude_ft + HS_FT) * FT)[2]
    assert rho_up / rho == pytest.approx(math.exp(-1.0), rel=1e-13)
    expected = RHO0_SLUG_FT3 * math.exp(-(altitude_ft - H0_FT) / HS_FT)
    assert rho / SLUG_PER_FT3 == pytest.approx(expected, rel=1e-13)


def test_parker_temperature_and_pressure_are_consistent():
    z = 100_000.0 * FT
    t, p, rho, a = atm.parker_exponential_state(z)
    t_std, _, _, a_std = atm.us1976_state(z)
    assert t == pytest.approx(t_std, rel=0.0)
    assert a == pytest.approx(a_std, rel=0.0)
    assert p == pytest.approx(rho * (_R_STAR / _M0) * t, rel=1e-14)
    state = atm.parker_exponential(z)
    assert state.density_kg_m3 == pytest.approx(rho, rel=0.0)


# ---------------------------------------------------------------------------------------
# Model selection
# ---------------------------------------------------------------------------------------

def test_atmosphere_function_lookup():
    assert atm.atmosphere_function("us1976") is atm.us1976_state
    assert atm.atmosphere_function("parker_exponential") is atm.parker_exponential_state


def test_atmosphere_function_unknown_name_lists_the_models():
    with pytest.raises(ValueError, match=r"'nope'.*parker_exponential.*us1976"):
        atm.atmosphere_function("nope")
