"""Prandtl--Meyer expansions: the Prandtl--Meyer angle, its inverse (I. M. Hall's approximation
with a correction for air) and the flow after an expansion.
"""
from __future__ import annotations

import math
from math import atan, sqrt

from ...constants import GAMMA_AIR
from ...errors import PrandtlMeyerRangeError
from .limits import GAMMA_MAX, GAMMA_MIN, MACH_MAX, gamma_error, mach_error


_HALF_PI = 0.5 * math.pi
_NAN = math.nan

# I. M. Hall (1975) rational approximation of the inverse Prandtl-Meyer function for
# gamma = 1.4: M ~ (1 + A y + B y^2 + C y^3) / (1 + D y + E y^2), y = (nu / nu_max)^(2/3),
# maximum relative error about 5e-4.
_HALL_A = 1.3604
_HALL_B = 0.0962
_HALL_C = -0.5127
_HALL_D = -0.6722
_HALL_E = -0.3278
#: dM/dy of Hall's fit at y = 0 (A - D) and its coefficient of 1/(1 - y) as y -> 1.
_HALL_SLOPE_SONIC = _HALL_A - _HALL_D
_HALL_COEF_INF = (1.0 + _HALL_A + _HALL_B + _HALL_C) / (1.0 - _HALL_E)
#: Correction of Hall's fit for gamma = 1.4: (M - 1)/(M_Hall - 1) - 1 ~ sum_i P[i] y^i,
#: least-squares Chebyshev fit (degree 10, 600 nodes on [0, 1]) of the exact inverse
#: computed in 30-digit arithmetic, converted to the power basis; max error 2.6e-9.
_PM_AIR_CORRECTION = (
    2.2485457481489837e-05, 1.3707076338253951e-05, -3.994346866335093e-05,
    -0.016782744680280563, 0.04914299448859506, -0.03897820472448406,
    -0.004008943031213978, 0.03349302642706999, -0.03901963458186795,
    0.021827258624862383, -0.005664320054707723,
)
_PM_AIR_CORRECTION_REVERSED_TAIL = _PM_AIR_CORRECTION[9::-1]
_PM_C_AIR = math.sqrt((GAMMA_AIR + 1.0) / (GAMMA_AIR - 1.0))
_PM_NU_MAX_AIR = (_PM_C_AIR - 1.0) * 0.5 * math.pi


# ---------------------------------------------------------------------------------------
# Prandtl-Meyer expansion
# ---------------------------------------------------------------------------------------

def prandtl_meyer_angle_rad(mach: float, gamma: float = GAMMA_AIR) -> float:
    """Prandtl-Meyer angle nu(M) [rad].

    nu = sqrt((g+1)/(g-1)) atan(sqrt((g-1)/(g+1) (M^2-1))) - atan(sqrt(M^2-1)).

    Parameters
    ----------
    mach : float
        Mach number [-], in [1, MACH_MAX].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        nu [rad]; 0 at M = 1, increasing towards :func:`max_prandtl_meyer_angle_rad`.

    Raises
    ------
    OutOfDomainError
        For M < 1, NaN or above MACH_MAX.

    Notes
    -----
    NACA 1135 Eq. (171c).
    """
    if not (1.0 <= mach <= MACH_MAX):
        raise mach_error(mach, 1.0, "Prandtl-Meyer angle",
                          "the Prandtl-Meyer function is defined for M >= 1")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise gamma_error(gamma)
    c = sqrt((gamma + 1.0) / (gamma - 1.0))
    x = sqrt((mach - 1.0) * (mach + 1.0))
    return c * atan(x / c) - atan(x)


def max_prandtl_meyer_angle_rad(gamma: float = GAMMA_AIR) -> float:
    """Prandtl-Meyer angle of an infinite Mach number, (sqrt((g+1)/(g-1)) - 1) pi/2 [rad].

    Parameters
    ----------
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        nu_max [rad] (130.45 deg for gamma = 1.4).

    Notes
    -----
    Limit of NACA 1135 Eq. (171c) as M -> infinity.
    """
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise gamma_error(gamma)
    return (sqrt((gamma + 1.0) / (gamma - 1.0)) - 1.0) * _HALF_PI


def pm_inverse(nu: float, gamma: float, c: float, nu_max: float) -> float:
    """Mach number of the Prandtl-Meyer angle ``nu`` in (0, nu_max); no argument checks.

    ``c`` = sqrt((g+1)/(g-1)) and ``nu_max`` = (c - 1) pi/2 are passed in by the caller.

    Initial guess: Hall's (1975) rational fit in y = (nu/nu_max)^(2/3), with M - 1
    rescaled by a factor linear in y so that both of its asymptotes are exact for any
    gamma: M - 1 ~ (3 (g+1) nu / 2)^(2/3) / 2 as nu -> 0 and M ~ (2/(g-1))/(nu_max - nu)
    as nu -> nu_max (the factor is 1 + 2e-5 for gamma = 1.4, where the fit's maximum
    relative error is 5e-4; it is below 5 % for any gamma in [GAMMA_MIN, GAMMA_MAX]).

    For gamma = 1.4 the remaining error of Hall's fit is removed by a degree-10
    polynomial in y, M - 1 = (M_Hall - 1)(1 + P(y)) (:data:`_PM_AIR_CORRECTION`), which
    leaves a relative error below 3e-9 in M - 1, so that one Newton step reaches the
    rounding level.

    Newton iteration on nu(M) = nu, with dnu/dM = sqrt(M^2-1)/(M (1 + (g-1)/2 M^2)),
    taken in the variable u = 1/M (du = -dM/M^2): nu is convex and decreasing in u on
    (0, 1) for every gamma in [1.0001, 5/3] (checked numerically), so from the first step on
    the iterates approach the root monotonically from above in M, and M -> infinity is
    a linear regime (nu_max - nu ~ 2u/(g-1)) instead of a flat one.  The iteration stops
    once the step is below 1e-7 of min(u, 1-u), which leaves a relative error in M below
    about 3e-14 (quadratic convergence, verified against 40-digit arithmetic).
    For gamma = 1.4 this takes one iteration, for other gammas two to four.

    Parameters
    ----------
    nu : float
        Prandtl-Meyer angle [rad], in (0, nu_max).
    gamma : float
        Ratio of specific heats [-].
    c : float
        sqrt((gamma + 1)/(gamma - 1)) [-].
    nu_max : float
        (c - 1) pi/2 [rad], the angle of expansion to vacuum.

    Returns
    -------
    float
        Mach number M >= 1 with nu(M) = ``nu``.
    """
    k = 0.5 * (gamma - 1.0)
    y = (nu / nu_max) ** (2.0 / 3.0)
    m = ((1.0 + y * (_HALL_A + y * (_HALL_B + _HALL_C * y)))
         / (1.0 + y * (_HALL_D + _HALL_E * y)))
    if gamma == GAMMA_AIR:
        p = _PM_AIR_CORRECTION[10]
        for coef in _PM_AIR_CORRECTION_REVERSED_TAIL:
            p = p * y + coef
        m = 1.0 + (m - 1.0) * (1.0 + p)
    else:
        slope = 0.5 * (1.5 * (gamma + 1.0) * nu_max) ** (2.0 / 3.0) / _HALL_SLOPE_SONIC
        coef = 2.0 / (1.5 * (gamma - 1.0) * nu_max) / _HALL_COEF_INF
        m = 1.0 + (m - 1.0) * (slope + (coef - slope) * y)
    if m - 1.0 < 1.0e-8:
        # Sonic limit nu ~ (2 (M-1))^(3/2) 2/(3 (g+1)): its inverse is exact
        # to O((M-1)^2) <= 1e-16, and Newton would divide by sqrt(M^2-1) ~ 0.
        return 1.0 + 0.5 * (1.5 * (gamma + 1.0) * nu) ** (2.0 / 3.0)
    u = 1.0 / m
    for _ in range(60):
        x = sqrt((m - 1.0) * (m + 1.0))
        du = (c * atan(x / c) - atan(x) - nu) * (1.0 + k * m * m) / (m * x)
        u_new = u + du
        if not (0.0 < u_new < 1.0):  # safeguard (not reached from the fitted guess)
            u_new = 0.5 * u if u_new <= 0.0 else 0.5 * (1.0 + u)
        tol = u_new if u_new < 0.5 else 1.0 - u_new
        if -1.0e-7 * tol <= du <= 1.0e-7 * tol:
            return 1.0 / u_new
        u = u_new
        m = 1.0 / u
    return m  # pragma: no cover


def mach_from_prandtl_meyer_angle(nu_rad: float, gamma: float = GAMMA_AIR) -> float:
    """Mach number whose Prandtl-Meyer angle is ``nu_rad`` [-] (inverse of nu(M)).

    Parameters
    ----------
    nu_rad : float
        Prandtl-Meyer angle [rad], in [0, nu_max).
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        Mach number [-], >= 1 (exactly 1.0 for ``nu_rad == 0``).

    Raises
    ------
    PrandtlMeyerRangeError
        Quantity ``"nu_rad"``, range [0, nu_max], for nu < 0, nu >= nu_max or NaN.

    Notes
    -----
    Inverse of NACA 1135 Eq. (171c): Hall's (1975) explicit approximation as the
    initial guess, refined by Newton iterations to about 1e-14 relative (see
    :func:`pm_inverse`).  Accurate for any M up to where nu(M) itself is resolved
    in float64 (nu_max - nu ~ 5/M for gamma = 1.4, so the relative error grows like
    (g-1)/2 M eps: 1e-14 up to M = 100, ~1.5e-12 at M = 1e4).
    """
    if gamma == GAMMA_AIR:
        c = _PM_C_AIR
        nu_max = _PM_NU_MAX_AIR
    elif GAMMA_MIN <= gamma <= GAMMA_MAX:
        c = sqrt((gamma + 1.0) / (gamma - 1.0))
        nu_max = (c - 1.0) * _HALF_PI
    else:
        raise gamma_error(gamma)
    if not (0.0 < nu_rad < nu_max):
        if nu_rad == 0.0:
            return 1.0
        raise PrandtlMeyerRangeError("nu_rad", nu_rad, 0.0, nu_max,
                                     context="inverse Prandtl-Meyer function",
                                     detail="nu must be >= 0 and below nu_max (M = infinity)")
    return pm_inverse(nu_rad, gamma, c, nu_max)


def prandtl_meyer_expansion(mach: float, turn_rad: float,
                            gamma: float = GAMMA_AIR) -> tuple[float, float, float]:
    """Isentropic Prandtl-Meyer expansion by ``turn_rad``: ``(mach_downstream, p2/p1, T2/T1)``.

    Parameters
    ----------
    mach : float
        Upstream Mach number M1 [-], in [1, MACH_MAX].
    turn_rad : float
        Expansion (turning) angle [rad], in [0, nu_max - nu(M1)).
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    tuple of float
        Downstream Mach M2 [-], static pressure ratio p2/p1 [-] (<= 1) and static
        temperature ratio T2/T1 [-] (<= 1); ``(M1, 1.0, 1.0)`` for a zero turn.

    Raises
    ------
    PrandtlMeyerRangeError
        Quantity ``"turn_rad"``, range [0, nu_max - nu(M1)), for a negative or NaN turn
        or one that would need nu(M2) >= nu_max (expansion to vacuum).
    OutOfDomainError
        For M1 < 1, NaN or above MACH_MAX.

    Notes
    -----
    nu(M2) = nu(M1) + turn (NACA 1135 Eq. (171c)), inverted by
    :func:`mach_from_prandtl_meyer_angle`; T2/T1 = (1 + (g-1)/2 M1^2)/(1 + (g-1)/2 M2^2)
    and p2/p1 = (T2/T1)^(g/(g-1)) (NACA 1135 Eqs. (43), (44) at constant total state).
    """
    if not (1.0 <= mach <= MACH_MAX):
        raise mach_error(mach, 1.0, "Prandtl-Meyer expansion",
                          "the Prandtl-Meyer function is defined for M >= 1")
    if gamma == GAMMA_AIR:
        c = _PM_C_AIR
        nu_max = _PM_NU_MAX_AIR
    elif GAMMA_MIN <= gamma <= GAMMA_MAX:
        c = sqrt((gamma + 1.0) / (gamma - 1.0))
        nu_max = (c - 1.0) * _HALF_PI
    else:
        raise gamma_error(gamma)
    result = pm_expansion_core(mach, turn_rad, gamma, c, nu_max)
    if result[0] != result[0]:  # a negative or NaN turn, or an expansion beyond nu_max
        x = sqrt((mach - 1.0) * (mach + 1.0))
        raise PrandtlMeyerRangeError(
            "turn_rad", turn_rad, 0.0, nu_max - (c * atan(x / c) - atan(x)),
            context=f"Prandtl-Meyer expansion from mach={mach:.6g}",
            detail="the turn must be >= 0 and below nu_max - nu(M1) (expansion to vacuum)")
    return result


def pm_expansion_core(mach: float, turn_rad: float, gamma: float, c: float,
                       nu_max: float) -> tuple[float, float, float]:
    """:func:`prandtl_meyer_expansion` for M1 >= 1 without argument checks; NaNs outside
    0 < turn < nu_max - nu(M1) (``c``, ``nu_max`` as in :func:`pm_inverse`).

    Parameters
    ----------
    mach : float
        Upstream Mach number M1 >= 1.
    turn_rad : float
        Expansion (turning) angle [rad].
    gamma : float
        Ratio of specific heats [-].
    c : float
        sqrt((gamma + 1)/(gamma - 1)) [-].
    nu_max : float
        (c - 1) pi/2 [rad].

    Returns
    -------
    tuple of float
        ``(M2, p2/p1, T2/T1)``; ``(M1, 1, 1)`` for a zero turn, NaNs outside the range.
    """
    x = sqrt((mach - 1.0) * (mach + 1.0))
    nu1 = c * atan(x / c) - atan(x)
    return pm_expansion_from_angle_core(mach, nu1, turn_rad, gamma, c, nu_max)


def pm_expansion_from_angle_core(mach: float, nu1: float, turn_rad: float, gamma: float, c: float,
                                  nu_max: float) -> tuple[float, float, float]:
    """:func:`pm_expansion_core` with nu(M1) = ``nu1`` given (the expression of
    :func:`prandtl_meyer_angle_rad`, so that the result is the same to the bit).

    Parameters
    ----------
    mach : float
        Upstream Mach number M1 >= 1.
    nu1 : float
        Prandtl-Meyer angle nu(M1) [rad].
    turn_rad : float
        Expansion (turning) angle [rad]; valid in 0 < turn < nu_max - nu1.
    gamma : float
        Ratio of specific heats [-].
    c : float
        sqrt((gamma + 1)/(gamma - 1)) [-].
    nu_max : float
        (c - 1) pi/2 [rad].

    Returns
    -------
    tuple of float
        ``(M2, p2/p1, T2/T1)``; ``(M1, 1, 1)`` for a zero turn, NaNs otherwise outside the
        range.
    """
    nu2 = nu1 + turn_rad
    if not (0.0 < turn_rad and nu2 < nu_max):
        if turn_rad == 0.0:
            return mach, 1.0, 1.0
        return _NAN, _NAN, _NAN
    m_out = pm_inverse(nu2, gamma, c, nu_max)
    k = 0.5 * (gamma - 1.0)
    t21 = (1.0 + k * mach * mach) / (1.0 + k * m_out * m_out)
    return m_out, t21 ** (gamma / (gamma - 1.0)), t21


def prandtl_meyer_expansion_from_angle(mach: float, nu1_rad: float, turn_rad: float,
                                       gamma: float = GAMMA_AIR) -> tuple[float, float, float]:
    """:func:`prandtl_meyer_expansion` when ``nu1_rad`` = :func:`prandtl_meyer_angle_rad`
    (mach, gamma) is already known (the caller's check against the vacuum limit needs it): the
    same result to the bit and the same errors, without evaluating nu(M1) a second time.

    Parameters
    ----------
    mach : float
        Upstream Mach number M1, in [1, MACH_MAX].
    nu1_rad : float
        Prandtl-Meyer angle nu(M1) [rad] from :func:`prandtl_meyer_angle_rad`.
    turn_rad : float
        Expansion (turning) angle [rad], in [0, nu_max - nu(M1)).
    gamma : float, optional
        Ratio of specific heats [-] (default: air, 1.4).

    Returns
    -------
    tuple of float
        ``(M2, p2/p1, T2/T1)``.

    Raises
    ------
    PrandtlMeyerRangeError
        For a negative or NaN turn or an expansion to vacuum (as
        :func:`prandtl_meyer_expansion`).
    OutOfDomainError
        For M1 < 1, NaN or above MACH_MAX, or an invalid gamma.
    """
    if gamma == GAMMA_AIR and 1.0 <= mach <= MACH_MAX:
        result = pm_expansion_from_angle_core(mach, nu1_rad, turn_rad, gamma, _PM_C_AIR,
                                               _PM_NU_MAX_AIR)
        if result[0] == result[0]:
            return result
    return prandtl_meyer_expansion(mach, turn_rad, gamma)  # other gammas, or the error
