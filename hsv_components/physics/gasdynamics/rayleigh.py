"""Rayleigh flow (constant area, frictionless, heat addition): the ratios to the choked state and
the flow after adding heat.
"""
from __future__ import annotations

import math
from math import sqrt

from ...constants import GAMMA_AIR
from ...errors import OutOfDomainError, ThermalChokingError

from .limits import GAMMA_MAX, GAMMA_MIN, MACH_MAX, MACH_MIN, gamma_error, mach_error


_INF = math.inf
_NAN = math.nan
# ---------------------------------------------------------------------------------------
# Rayleigh flow (constant area, frictionless, heat addition)
# ---------------------------------------------------------------------------------------

def _check_rayleigh(mach: float, gamma: float, what: str) -> None:
    if not (0.0 <= mach <= MACH_MAX):
        raise mach_error(mach, 0.0, what)
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise gamma_error(gamma)


def rayleigh_total_temperature_ratio(mach: float, gamma: float = GAMMA_AIR) -> float:
    """Rayleigh-flow total temperature ratio Tt/Tt* (Tt* at M = 1) [-].

    Tt/Tt* = 2 (g+1) M^2 (1 + (g-1)/2 M^2) / (1 + g M^2)^2.

    Parameters
    ----------
    mach : float
        Mach number [-], in [0, MACH_MAX].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        Tt/Tt* [-], in [0, 1]; 1 at M = 1 (thermal choking), (g^2-1)/g^2 as M -> infinity.

    Notes
    -----
    Anderson MCF Eq. (3.89).
    """
    _check_rayleigh(mach, gamma, "Rayleigh flow")
    m2 = mach * mach
    d = 1.0 + gamma * m2
    return 2.0 * (gamma + 1.0) * m2 * (1.0 + 0.5 * (gamma - 1.0) * m2) / (d * d)


def rayleigh_pressure_ratio(mach: float, gamma: float = GAMMA_AIR) -> float:
    """Rayleigh-flow static pressure ratio p/p* = (1 + g)/(1 + g M^2) [-].

    Parameters
    ----------
    mach : float
        Mach number [-], in [0, MACH_MAX].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        p/p* [-].

    Notes
    -----
    Anderson MCF Eq. (3.85).
    """
    _check_rayleigh(mach, gamma, "Rayleigh flow")
    return (1.0 + gamma) / (1.0 + gamma * mach * mach)


def rayleigh_temperature_ratio(mach: float, gamma: float = GAMMA_AIR) -> float:
    """Rayleigh-flow static temperature ratio T/T* = M^2 ((1 + g)/(1 + g M^2))^2 [-].

    Parameters
    ----------
    mach : float
        Mach number [-], in [0, MACH_MAX].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        T/T* [-].

    Notes
    -----
    Anderson MCF Eq. (3.86).
    """
    _check_rayleigh(mach, gamma, "Rayleigh flow")
    p = (1.0 + gamma) / (1.0 + gamma * mach * mach)
    return mach * mach * p * p


def rayleigh_mach_squared(ratio: float, supersonic: bool, gamma: float) -> float:
    """M^2 with Tt/Tt* = ``ratio`` in [0, 1] on the given branch, or -1.0 if none exists.

    Tt/Tt* = r is the quadratic (1 - g^2 (1 - r)) z^2 - 2 (g + 1 - g r) z + r = 0 in
    z = M^2, whose discriminant is 4 (g+1)^2 (1 - r).  With q = g + 1 - g r >= 1 and
    w = (g+1) sqrt(1-r): subsonic z = r/(q + w) (no cancellation), supersonic
    z = (q + w)/(1 - g^2 (1 - r)), which exists only for r > (g^2-1)/g^2 (M < infinity).

    Parameters
    ----------
    ratio : float
        Tt/Tt* [-], in [0, 1].
    supersonic : bool
        True for the supersonic root, False for the subsonic one.
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        M^2 [-], or -1.0 when the supersonic root does not exist.
    """
    q = gamma + 1.0 - gamma * ratio
    w = (gamma + 1.0) * sqrt(1.0 - ratio)
    if not supersonic:
        return ratio / (q + w)
    a = 1.0 - gamma * gamma * (1.0 - ratio)
    if not a > 0.0:
        return -1.0
    return (q + w) / a


def rayleigh_mach_from_total_temperature_ratio(ratio: float, supersonic: bool = True,
                                               gamma: float = GAMMA_AIR) -> float:
    """Mach number of a Rayleigh flow at total temperature ratio Tt/Tt* = ``ratio`` [-].

    Parameters
    ----------
    ratio : float
        Tt/Tt* [-], in [0, 1] (subsonic) or ((g^2-1)/g^2, 1] (supersonic).
    supersonic : bool
        True for the supersonic root, False for the subsonic root.
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        Mach number [-] (1 at ``ratio == 1``).

    Raises
    ------
    ThermalChokingError
        Quantity ``"total_temperature_ratio_to_choking"``, range [0, 1], for ratio > 1.
    OutOfDomainError
        Same quantity for a negative or NaN ratio, and for a supersonic ratio at or below
        the M -> infinity limit (g^2-1)/g^2 (0.4898 for gamma = 1.4).

    Notes
    -----
    Closed-form inverse of Anderson MCF Eq. (3.89), a quadratic in M^2 (see
    :func:`rayleigh_mach_squared`).
    """
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise gamma_error(gamma)
    if not (0.0 <= ratio <= 1.0):
        if ratio > 1.0:
            raise ThermalChokingError("total_temperature_ratio_to_choking", ratio, 0.0, 1.0,
                                      context="Rayleigh flow",
                                      detail="Tt/Tt* above 1 means thermal choking")
        raise OutOfDomainError("total_temperature_ratio_to_choking", ratio, 0.0, 1.0,
                               context="Rayleigh flow")
    z = rayleigh_mach_squared(ratio, supersonic, gamma)
    if z < 0.0:
        limit = 1.0 - 1.0 / (gamma * gamma)
        raise OutOfDomainError("total_temperature_ratio_to_choking", ratio, limit, 1.0,
                               context="supersonic Rayleigh flow",
                               detail=f"no supersonic state below the M -> infinity limit "
                                      f"{limit:.6g}")
    return sqrt(z)


def rayleigh_heat_addition(mach_in: float, total_temperature_ratio_out_in: float,
                           gamma: float = GAMMA_AIR) -> tuple[float, float, float]:
    """Constant-area frictionless heat addition: ``(mach_out, p_out/p_in, T_out/T_in)``.

    Parameters
    ----------
    mach_in : float
        Inflow Mach number [-], in [MACH_MIN, MACH_MAX].  Supersonic inflow (the scramjet
        combustor) stays supersonic; a subsonic inflow (``mach_in <= 1``) stays subsonic.
    total_temperature_ratio_out_in : float
        Tt_out/Tt_in [-], positive and finite (> 1 heats, < 1 cools).
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    tuple of float
        Outflow Mach number [-], static pressure ratio p_out/p_in [-] and static
        temperature ratio T_out/T_in [-]; ``(mach_in, 1.0, 1.0)`` for a ratio of 1.

    Raises
    ------
    ThermalChokingError
        Quantity ``"total_temperature_ratio_to_choking"`` (the Tt/Tt* the outflow would
        reach), range [0, 1], when the heat addition would choke the flow; the detail
        gives the largest admissible Tt_out/Tt_in, 1/(Tt_in/Tt*).
    OutOfDomainError
        For an invalid ``mach_in``, a non-positive or non-finite ratio, or a supersonic
        cooling beyond the M -> infinity limit.

    Notes
    -----
    Tt_out/Tt* = (Tt_in/Tt*) (Tt_out/Tt_in) with Anderson MCF Eq. (3.89), inverted in
    closed form on the inflow's branch; p_out/p_in = (1 + g M_in^2)/(1 + g M_out^2)
    (Eq. (3.85)) and T_out/T_in = (M_out/M_in)^2 (p_out/p_in)^2 (Eq. (3.86)).
    """
    if not (MACH_MIN <= mach_in <= MACH_MAX):
        raise mach_error(mach_in, MACH_MIN, "Rayleigh heat addition", "M must be positive")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise gamma_error(gamma)
    result = rayleigh_heat_core(mach_in, total_temperature_ratio_out_in, gamma)
    if result[0] == result[0]:
        return result
    m2 = mach_in * mach_in
    d_in = 1.0 + gamma * m2
    r_in = 2.0 * (gamma + 1.0) * m2 * (1.0 + 0.5 * (gamma - 1.0) * m2) / (d_in * d_in)
    r_out = r_in * total_temperature_ratio_out_in
    if not (0.0 < total_temperature_ratio_out_in < _INF):
        raise OutOfDomainError("total_temperature_ratio_out_in",
                               total_temperature_ratio_out_in, 0.0, _INF,
                               context="Rayleigh heat addition",
                               detail="Tt_out/Tt_in must be positive and finite")
    if r_out > 1.0:
        raise ThermalChokingError(
            "total_temperature_ratio_to_choking", r_out, 0.0, 1.0,
            context=f"Rayleigh heat addition at mach_in={mach_in:.6g}",
            detail=(f"Tt_out/Tt_in={total_temperature_ratio_out_in:.6g} would raise Tt/Tt* "
                    f"from {r_in:.6g} to {r_out:.6g}, above the choking limit 1; the "
                    f"largest admissible Tt_out/Tt_in is {1.0 / r_in:.6g}"))
    limit = 1.0 - 1.0 / (gamma * gamma)
    raise OutOfDomainError(
        "total_temperature_ratio_out_in", total_temperature_ratio_out_in,
        limit / r_in, 1.0 / r_in, context=f"Rayleigh cooling at mach_in={mach_in:.6g}",
        detail=f"Tt/Tt* would fall to {r_out:.6g}, below the supersonic M -> infinity "
               f"limit {limit:.6g}")


def rayleigh_heat_core(mach_in: float, total_temperature_ratio_out_in: float,
                        gamma: float) -> tuple[float, float, float]:
    """:func:`rayleigh_heat_addition` for a valid ``mach_in`` and gamma without checks; NaNs
    when the flow would choke, for a non-positive or non-finite ratio, or below the
    supersonic limit (kernel-compatible core).

    Parameters
    ----------
    mach_in : float
        Inlet Mach number [-]; its side of M = 1 selects the branch.
    total_temperature_ratio_out_in : float
        Tt_out/Tt_in [-], positive and finite.
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    tuple of float
        ``(M_out, p_out/p_in, T_out/T_in)``; ``(mach_in, 1, 1)`` for a ratio of 1, NaNs
        otherwise outside the range.
    """
    m2 = mach_in * mach_in
    d_in = 1.0 + gamma * m2
    r_in = 2.0 * (gamma + 1.0) * m2 * (1.0 + 0.5 * (gamma - 1.0) * m2) / (d_in * d_in)
    r_out = r_in * total_temperature_ratio_out_in
    if total_temperature_ratio_out_in == 1.0:  # includes r_in rounded above 1 at M = 1
        return mach_in, 1.0, 1.0
    if not (0.0 < total_temperature_ratio_out_in < _INF and r_out <= 1.0):
        return _NAN, _NAN, _NAN
    z = rayleigh_mach_squared(r_out, mach_in > 1.0, gamma)
    if z < 0.0:
        return _NAN, _NAN, _NAN
    p21 = d_in / (1.0 + gamma * z)
    return sqrt(z), p21, z / m2 * p21 * p21
