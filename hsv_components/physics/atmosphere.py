"""Atmosphere models: US Standard Atmosphere 1976 and the Parker et al. exponential density.

Both return the free-stream temperature, pressure, density and speed of sound
at a *geometric* altitude.

* :func:`us1976` -- U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562), the seven
  geopotential layers below 86 km (its Table 4), hydrostatic pressure (Eq. 33a/33b),
  ideal-gas density, a = sqrt(gamma R T) (Eq. 50).
* :func:`parker_exponential` -- density rho0 exp(-(h - h0)/hs) with rho0 = 6.7429e-5 slug/ft^3,
  h0 = 85,000 ft, hs = 21,358.8 ft (Parker, Serrani, Yurkovich, Bolender, Doman 2007, as
  transcribed in public MATLAB codes, e.g. GitHub adam-yarrow/ECEN5738-Project).  That model
  gives density only; temperature and speed of sound are taken from US1976 and pressure from
  the ideal-gas law p = rho R T, so that the shock relations see a consistent free stream.

A functional interface is used on purpose: the truth-model derivative calls
:func:`us1976_state` once per evaluation and a tuple is cheaper than a record.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from ..constants import GAMMA_AIR, R_AIR_J_KG_K, US1976_EARTH_RADIUS_M, G0_M_S2
from ..errors import OutOfDomainError
from ..units import FT, SLUG_PER_FT3

# US1976 Table 4: geopotential base altitude [m], base temperature [K], lapse rate [K/m].
_LAYER_BASE_H_M = (0.0, 11_000.0, 20_000.0, 32_000.0, 47_000.0, 51_000.0, 71_000.0)
_LAYER_BASE_T_K = (288.15, 216.65, 216.65, 228.65, 270.65, 270.65, 214.65)
_LAYER_LAPSE_K_M = (-6.5e-3, 0.0, 1.0e-3, 2.8e-3, 0.0, -2.8e-3, -2.0e-3)
_SEA_LEVEL_PRESSURE_PA = 101_325.0
_TOP_GEOPOTENTIAL_M = 84_852.0
#: Geometric altitude range over which :func:`us1976` is defined [m].
US1976_ALTITUDE_RANGE_M = (0.0, 86_000.0)
_TOP_GEOMETRIC_M = US1976_ALTITUDE_RANGE_M[1]


def _layer_base_pressures() -> tuple[float, ...]:
    """Base pressures of the layers, integrated from sea level (US1976 Eq. 33a/33b)."""
    gmr = G0_M_S2 / R_AIR_J_KG_K
    p = [_SEA_LEVEL_PRESSURE_PA]
    for i in range(len(_LAYER_BASE_H_M) - 1):
        tb, lb = _LAYER_BASE_T_K[i], _LAYER_LAPSE_K_M[i]
        dh = _LAYER_BASE_H_M[i + 1] - _LAYER_BASE_H_M[i]
        if lb == 0.0:
            p.append(p[-1] * math.exp(-gmr * dh / tb))
        else:
            p.append(p[-1] * (tb / (tb + lb * dh)) ** (gmr / lb))
    return tuple(p)


_LAYER_BASE_P_PA = _layer_base_pressures()
_GMR = G0_M_S2 / R_AIR_J_KG_K


@dataclass(frozen=True, slots=True)
class AtmosphereState:
    """Free-stream state at one altitude (SI)."""

    temperature_K: float
    pressure_Pa: float
    density_kg_m3: float
    speed_of_sound_m_s: float


def geopotential_altitude_m(altitude_m: float) -> float:
    """Geopotential altitude H = r0 h / (r0 + h) [m] of a geometric altitude h [m] (US1976 Eq. 18).

    Parameters
    ----------
    altitude_m : float
        Geometric altitude h [m].

    Returns
    -------
    float
        Geopotential altitude H [m].
    """
    return US1976_EARTH_RADIUS_M * altitude_m / (US1976_EARTH_RADIUS_M + altitude_m)


def us1976_state(altitude_m: float) -> tuple[float, float, float, float]:
    """US1976 (T [K], p [Pa], rho [kg/m^3], a [m/s]) at geometric altitude [m], as a tuple.

    Parameters
    ----------
    altitude_m : float
        Geometric altitude [m], in [0, 86 000].

    Returns
    -------
    tuple of float
        ``(T, p, rho, a)``: temperature [K], pressure [Pa], density [kg/m^3] and speed of
        sound [m/s].

    Raises
    ------
    OutOfDomainError
        If the altitude is outside [0, 86 km] (the layers of US1976 Table 4).
    """
    if not (0.0 <= altitude_m <= US1976_ALTITUDE_RANGE_M[1]):
        raise OutOfDomainError("altitude_m", altitude_m, *US1976_ALTITUDE_RANGE_M,
                               context="US Standard Atmosphere 1976")
    return _us1976_core(altitude_m)


def _us1976_core(altitude_m: float) -> tuple[float, float, float, float]:
    """:func:`us1976_state` without the range check; NaNs outside [0, 86 km] (kernel core)."""
    if not (0.0 <= altitude_m <= _TOP_GEOMETRIC_M):
        return math.nan, math.nan, math.nan, math.nan
    h = US1976_EARTH_RADIUS_M * altitude_m / (US1976_EARTH_RADIUS_M + altitude_m)
    i = 6
    while h < _LAYER_BASE_H_M[i]:
        i -= 1
    tb = _LAYER_BASE_T_K[i]
    lb = _LAYER_LAPSE_K_M[i]
    dh = h - _LAYER_BASE_H_M[i]
    if lb == 0.0:
        t = tb
        p = _LAYER_BASE_P_PA[i] * math.exp(-_GMR * dh / tb)
    else:
        t = tb + lb * dh
        p = _LAYER_BASE_P_PA[i] * (tb / t) ** (_GMR / lb)
    rho = p / (R_AIR_J_KG_K * t)
    return t, p, rho, math.sqrt(GAMMA_AIR * R_AIR_J_KG_K * t)


def us1976(altitude_m: float) -> AtmosphereState:
    """US Standard Atmosphere 1976 at geometric altitude ``altitude_m`` [m]; see :func:`us1976_state`.

    Parameters
    ----------
    altitude_m : float
        Geometric altitude [m], in [0, 86 000].

    Returns
    -------
    AtmosphereState
        Temperature [K], pressure [Pa], density [kg/m^3] and speed of sound [m/s].

    Raises
    ------
    OutOfDomainError
        If the altitude is outside [0, 86 km] (from :func:`us1976_state`).
    """
    return AtmosphereState(*us1976_state(altitude_m))


#: Parker et al. (2007) exponential density fit constants (as in three public MATLAB transcriptions).
PARKER_RHO0_KG_M3 = 6.7429e-5 * SLUG_PER_FT3
PARKER_H0_M = 85_000.0 * FT
PARKER_HS_M = 21_358.8 * FT


def parker_exponential_state(altitude_m: float) -> tuple[float, float, float, float]:
    """Exponential density of Parker et al. with US1976 temperature; (T, p, rho, a) tuple.

    Parameters
    ----------
    altitude_m : float
        Geometric altitude [m], within the US1976 range [0, 86 000].

    Returns
    -------
    tuple of float
        ``(T, p, rho, a)``: temperature [K], pressure [Pa], density [kg/m^3] and speed of
        sound [m/s]; T and a are those of US1976, rho is the exponential density.

    Raises
    ------
    OutOfDomainError
        If the altitude is outside the US1976 range (the temperature comes from it).
    """
    t, _, _, a = us1976_state(altitude_m)
    return _parker_from_us1976(altitude_m, t, a)


def _parker_exponential_core(altitude_m: float) -> tuple[float, float, float, float]:
    """:func:`parker_exponential_state` without the range check; NaNs outside (kernel core)."""
    t, _, _, a = _us1976_core(altitude_m)
    return _parker_from_us1976(altitude_m, t, a)


def _parker_from_us1976(altitude_m: float, t: float, a: float) -> tuple[float, float, float, float]:
    rho = PARKER_RHO0_KG_M3 * math.exp(-(altitude_m - PARKER_H0_M) / PARKER_HS_M)
    return t, rho * R_AIR_J_KG_K * t, rho, a


def parker_exponential(altitude_m: float) -> AtmosphereState:
    """Parker et al. exponential atmosphere at ``altitude_m`` [m]; see :func:`parker_exponential_state`.

    Parameters
    ----------
    altitude_m : float
        Geometric altitude [m], within the US1976 range [0, 86 000].

    Returns
    -------
    AtmosphereState
        Temperature [K], pressure [Pa], density [kg/m^3] and speed of sound [m/s].

    Raises
    ------
    OutOfDomainError
        If the altitude is outside the US1976 range (from :func:`parker_exponential_state`).
    """
    return AtmosphereState(*parker_exponential_state(altitude_m))


ATMOSPHERE_MODELS: dict[str, Callable[[float], tuple[float, float, float, float]]] = {
    "us1976": us1976_state,
    "parker_exponential": parker_exponential_state,
}


def atmosphere_function(name: str) -> Callable[[float], tuple[float, float, float, float]]:
    """The (T, p, rho, a) tuple function of the atmosphere model called ``name``.

    Parameters
    ----------
    name : str
        A key of :data:`ATMOSPHERE_MODELS`.

    Returns
    -------
    callable
        ``f(altitude_m) -> (T [K], p [Pa], rho [kg/m^3], a [m/s])``.

    Raises
    ------
    ValueError
        For a name that is not one of :data:`ATMOSPHERE_MODELS`.
    """
    try:
        return ATMOSPHERE_MODELS[name]
    except KeyError:
        raise ValueError(f"atmosphere={name!r} is not a known model; allowed: "
                         f"{sorted(ATMOSPHERE_MODELS)}") from None


#: Atmosphere model codes of the compiled truth-model kernel (see hsv_components.jit).
ATMOSPHERE_CODES = {"us1976": 0, "parker_exponential": 1}
KERNEL_VARIANTS = {"us1976_state": _us1976_core, "parker_exponential_state": _parker_exponential_core}
KERNEL_HELPERS = (_parker_from_us1976,)
