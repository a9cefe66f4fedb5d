"""Isentropic flow: temperature, pressure and area ratios, the Mach number of an area ratio and
after an area change.
"""
from __future__ import annotations

import math
from math import exp, expm1, log, log1p, sqrt

from ...constants import GAMMA_AIR
from ...errors import OutOfDomainError

from .limits import (AREA_RATIO_MAX, GAMMA_MAX, GAMMA_MIN, MACH_MAX, MACH_MIN, check_gamma,
                     gamma_error, mach_error)


_LOG_AREA_RATIO_MAX = math.log(AREA_RATIO_MAX)

_INF = math.inf
_NAN = math.nan
# ---------------------------------------------------------------------------------------
# Isentropic flow
# ---------------------------------------------------------------------------------------

def isentropic_temperature_ratio(mach: float, gamma: float = GAMMA_AIR) -> float:
    """Total-to-static temperature ratio T0/T = 1 + (gamma-1)/2 M^2 [-].

    Parameters
    ----------
    mach : float
        Mach number [-], in [0, MACH_MAX].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        T0/T [-].

    Notes
    -----
    NACA 1135 Eq. (43) (which gives the reciprocal T/T0).
    """
    if not (0.0 <= mach <= MACH_MAX):
        raise mach_error(mach, 0.0, "isentropic temperature ratio")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise gamma_error(gamma)
    return 1.0 + 0.5 * (gamma - 1.0) * mach * mach


def isentropic_pressure_ratio(mach: float, gamma: float = GAMMA_AIR) -> float:
    """Total-to-static pressure ratio p0/p = (1 + (gamma-1)/2 M^2)^(gamma/(gamma-1)) [-].

    Parameters
    ----------
    mach : float
        Mach number [-], in [0, MACH_MAX].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        p0/p [-].

    Notes
    -----
    NACA 1135 Eq. (44) (which gives the reciprocal p/p0).
    """
    if not (0.0 <= mach <= MACH_MAX):
        raise mach_error(mach, 0.0, "isentropic pressure ratio")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise gamma_error(gamma)
    return (1.0 + 0.5 * (gamma - 1.0) * mach * mach) ** (gamma / (gamma - 1.0))


def area_mach_ratio(mach: float, gamma: float = GAMMA_AIR) -> float:
    """Isentropic area ratio A/A* of a stream tube at Mach ``mach`` [-].

    A/A* = (1/M) [(2 + (gamma-1) M^2)/(gamma+1)]^((gamma+1)/(2(gamma-1))).

    Parameters
    ----------
    mach : float
        Mach number [-], in [MACH_MIN, MACH_MAX].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        A/A* [-], >= 1, equal to 1 at M = 1.

    Notes
    -----
    NACA 1135 Eq. (80) (which gives the reciprocal A*/A).
    """
    if not (MACH_MIN <= mach <= MACH_MAX):
        raise mach_error(mach, MACH_MIN, "isentropic area ratio", "M must be positive")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise gamma_error(gamma)
    return (((2.0 + (gamma - 1.0) * mach * mach) / (gamma + 1.0))
            ** (0.5 * (gamma + 1.0) / (gamma - 1.0)) / mach)


def area_hyperbola_constants(gamma: float, supersonic: bool) -> tuple[float, float, float]:
    """Constants (L0, d, p) of the initial guess of :func:`mach_from_log_area` for ``gamma``.

    ln(A/A*) as a function of X = |ln M| is approximated by the hyperbola
    H(X) = ((p X - L0) + sqrt((p X - L0)^2 + d X^2))/2, whose three parameters match the
    sonic curvature ln(A/A*) ~ 2 X^2/(g+1) and both the slope s and the offset L_inf of
    the far asymptote ln(A/A*) ~ s X - L_inf: s = 2/(g-1), L_inf = e ln((g+1)/(g-1))
    (supersonic, M -> infinity) or s = 1, L_inf = e ln((g+1)/2) (subsonic, M -> 0), with
    e = (g+1)/(2(g-1)).  Its explicit inverse (see :func:`mach_from_log_area`) has an error
    below 8 % of ln M on either branch for any gamma in [GAMMA_MIN, GAMMA_MAX].

    Parameters
    ----------
    gamma : float
        Ratio of specific heats [-], in [GAMMA_MIN, GAMMA_MAX].
    supersonic : bool
        True for the supersonic branch (M > 1), False for the subsonic one.

    Returns
    -------
    tuple of float
        ``(L0, d, p)``, the hyperbola's constants [-].
    """
    e = 0.5 * (gamma + 1.0) / (gamma - 1.0)
    a = 2.0 / (gamma + 1.0)
    if supersonic:
        slope = 2.0 / (gamma - 1.0)
        l_inf = e * log((gamma + 1.0) / (gamma - 1.0))
    else:
        slope = 1.0
        l_inf = e * log(0.5 * (gamma + 1.0))
    l0 = l_inf * slope * slope / (slope * slope - a * l_inf)
    d = 4.0 * a * l0
    return l0, d, slope - d / (4.0 * slope)


_AREA_GUESS_AIR_SUP = area_hyperbola_constants(GAMMA_AIR, True)
_AREA_GUESS_AIR_SUB = area_hyperbola_constants(GAMMA_AIR, False)


def mach_from_log_area(log_area: float, supersonic: bool, gamma: float) -> float:
    """Mach number at which ln(A/A*) = ``log_area``, in (0, ln AREA_RATIO_MAX]; no checks.

    Halley iteration on f(x) = ln(A/A*) - L in x = ln M, with
    ln(A/A*) = e log1p(r expm1(2x)) - x, r = (g-1)/(g+1), e = (g+1)/(2(g-1)),
    f' = (M^2 - 1)/(1 + (g-1)/2 M^2) and f'' = (g+1) M^2/(1 + (g-1)/2 M^2)^2, started from
    the explicit inverse of the hyperbola of :func:`area_hyperbola_constants` (a quadratic
    in X = |x|), X = 2 L (L + L0)/(p L + sqrt(p^2 L^2 + d L (L + L0))), which is within 8 %
    of x and exact to leading order at both ends; for gamma = 1.4 on the supersonic branch
    a degree-6 polynomial in s = sqrt(L/(L + L0)) (least-squares Chebyshev fit of the
    exact x/X - 1 on 400 nodes, max error 7.3e-4) corrects it, so that two steps always
    suffice there.  Halley's method converges cubically:
    the first step leaves at most 1.3e-4 relative error in x and the second one nearly
    reaches the rounding level; the iteration stops after the step that is below
    3e-5 |x| (two steps, three near the largest guess errors), which leaves a relative
    error in M below ~2e-14 (checked against 40-digit arithmetic for gamma in [1.05, 5/3],
    1e-8 < |ln M| and A/A* <= 1e100).  The log1p/expm1 form keeps ln(A/A*) ~ 2 x^2/(g+1)
    accurate next to M = 1, where its two terms cancel.

    Parameters
    ----------
    log_area : float
        ln(A/A*) [-], in (0, ln AREA_RATIO_MAX].
    supersonic : bool
        True for the supersonic root (M > 1), False for the subsonic one.
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        Mach number [-].
    """
    if gamma == GAMMA_AIR:
        l0, d, p = _AREA_GUESS_AIR_SUP if supersonic else _AREA_GUESS_AIR_SUB
    else:
        l0, d, p = area_hyperbola_constants(gamma, supersonic)
    # explicit guess: inverse of the hyperbola of area_hyperbola_constants
    x = (2.0 * log_area * (log_area + l0)
         / (p * log_area + sqrt(p * p * log_area * log_area + d * log_area * (log_area + l0))))
    if not supersonic:
        x = -x
    elif gamma == GAMMA_AIR:
        # fitted correction of the supersonic guess (error 7 % -> 7e-4), which saves one
        # Halley step on the hot path
        sv = sqrt(log_area / (log_area + l0))
        x *= 1.0 + (-0.00034189911494749564 + sv * (0.2434417467944871 + sv * (
            -0.32914677819020277 + sv * (1.527914283074763 + sv * (
                -4.193644039369288 + sv * (3.85856464010623 - 1.1062258063142558 * sv))))))
    k = 0.5 * (gamma - 1.0)
    e = 0.5 * (gamma + 1.0) / (gamma - 1.0)
    r = (gamma - 1.0) / (gamma + 1.0)
    for _ in range(20):
        qm1 = expm1(x + x)
        q = 1.0 + qm1
        f = e * log1p(r * qm1) - x - log_area
        den = 1.0 + k * q
        fp = qm1 / den
        dx = -f / fp
        dx = -f / (fp + (1.0 + k) * q / (den * den) * dx)
        x += dx
        if abs(dx) <= 3.0e-5 * abs(x):
            break
    return exp(x)


def mach_from_area_ratio(area_ratio: float, supersonic: bool = True,
                         gamma: float = GAMMA_AIR) -> float:
    """Mach number at which the isentropic area ratio A/A* equals ``area_ratio`` [-].

    Parameters
    ----------
    area_ratio : float
        A/A* [-], in [1, AREA_RATIO_MAX].
    supersonic : bool
        True for the supersonic root (M >= 1), False for the subsonic root (M <= 1).
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        Mach number [-]; exactly 1.0 for ``area_ratio == 1``.

    Raises
    ------
    OutOfDomainError
        Quantity ``"area_ratio"`` for A/A* < 1, above AREA_RATIO_MAX, or NaN.

    Notes
    -----
    Inverse of NACA 1135 Eq. (80): Halley iterations (normally two) on ln(A/A*) in the
    variable ln M from an explicit approximation exact at both ends (see
    :func:`mach_from_log_area`).  The result is accurate
    to a few units of 1e-16 relative times the condition number of the problem,
    (1 + (g-1)/2 M^2)/|M^2 - 1|, which is large only next to M = 1 (and 1e-12 or better
    for |M - 1| > 1e-4).
    """
    if not (1.0 <= area_ratio <= AREA_RATIO_MAX):
        raise OutOfDomainError("area_ratio", area_ratio, 1.0, AREA_RATIO_MAX,
                               context="inverse isentropic area-Mach relation",
                               detail="A/A* is at least 1")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise gamma_error(gamma)
    if area_ratio == 1.0:
        return 1.0
    return mach_from_log_area(log(area_ratio), supersonic, gamma)


def mach_after_area_change(mach_in: float, area_ratio_out_in: float,
                           gamma: float = GAMMA_AIR) -> float:
    """Mach number after an isentropic area change A_out/A_in, on the inflow's branch [-].

    Parameters
    ----------
    mach_in : float
        Inflow Mach number [-], in [MACH_MIN, MACH_MAX].  The flow stays supersonic if
        ``mach_in > 1`` and subsonic otherwise (``mach_in == 1`` counts as subsonic).
    area_ratio_out_in : float
        A_out/A_in [-], positive and finite.
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        Outflow Mach number [-]; exactly ``mach_in`` for ``area_ratio_out_in == 1`` and
        exactly 1.0 when A_out/A* rounds to 1.

    Raises
    ------
    OutOfDomainError
        Quantity ``"area_ratio"``, with the allowed range [A*/A_in, AREA_RATIO_MAX A*/A_in],
        when A_out/A* = (A_in/A*) (A_out/A_in) < 1, i.e. the flow would have to pass
        through M = 1 to get there (or above AREA_RATIO_MAX); also for a non-positive or
        non-finite ratio; quantity ``"mach"`` for an invalid ``mach_in``.

    Notes
    -----
    NACA 1135 Eq. (80) at both stations with A* constant (isentropic flow), solved as in
    :func:`mach_from_area_ratio` with (A_out/A*)^(1/e) = 2 (1 + (g-1)/2 M_in^2)/(g+1)
    (A_out/A_in / M_in)^(1/e), e = (g+1)/(2(g-1)), formed directly.  Accuracy: a few
    units of 1e-16 times the condition number (1 + (g-1)/2 M_out^2)/|M_out^2 - 1| times
    |ln(A_in/A*)| + |ln(A_out/A*)| + 1 (the inflow state is itself rounded).
    """
    if not (MACH_MIN <= mach_in <= MACH_MAX):
        raise mach_error(mach_in, MACH_MIN, "isentropic area change", "M must be positive")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX and 0.0 < area_ratio_out_in < _INF):
        check_gamma(gamma)
        raise _area_change_error(mach_in, area_ratio_out_in, gamma,
                                 "A_out/A_in must be positive and finite")
    m_out = area_change_core(mach_in, area_ratio_out_in, gamma)
    if m_out == m_out:
        return m_out
    ie = 2.0 * (gamma - 1.0) / (gamma + 1.0)  # 1/e
    b = ((1.0 + 0.5 * (gamma - 1.0) * mach_in * mach_in) * 2.0 / (gamma + 1.0)
         * (area_ratio_out_in / mach_in) ** ie)
    log_area = log(b) / ie if b > 0.0 else -_INF
    # the core found A_out/A* outside [1, AREA_RATIO_MAX]
    raise _area_change_error(
        mach_in, area_ratio_out_in, gamma,
        f"A_out/A* would be {exp(log_area) if log_area < 709.0 else _INF:.6g}, outside "
        f"[1, {AREA_RATIO_MAX:.6g}]"
        + ("; below 1 the flow would have to pass through M = 1" if log_area < 0.0
           else ""))


def area_change_core(mach_in: float, area_ratio_out_in: float, gamma: float) -> float:
    """:func:`mach_after_area_change` for valid arguments without checks; NaN when
    A_out/A* falls outside [1, AREA_RATIO_MAX] (kernel-compatible core).

    Parameters
    ----------
    mach_in : float
        Inlet Mach number [-]; its side of M = 1 selects the branch.
    area_ratio_out_in : float
        Area ratio A_out/A_in [-].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        Outlet Mach number [-]; ``mach_in`` for an area ratio of 1, 1.0 at A_out/A* = 1,
        NaN when A_out/A* is outside [1, AREA_RATIO_MAX].
    """
    if area_ratio_out_in == 1.0:
        return mach_in
    ie = 2.0 * (gamma - 1.0) / (gamma + 1.0)  # 1/e
    b = ((1.0 + 0.5 * (gamma - 1.0) * mach_in * mach_in) * 2.0 / (gamma + 1.0)
         * (area_ratio_out_in / mach_in) ** ie)
    log_area = log(b) / ie if b > 0.0 else -_INF
    if not (0.0 < log_area <= _LOG_AREA_RATIO_MAX):
        if log_area == 0.0:
            return 1.0
        return _NAN
    return mach_from_log_area(log_area, mach_in > 1.0, gamma)


def _area_change_error(mach_in: float, area_ratio_out_in: float, gamma: float,
                       detail: str) -> OutOfDomainError:
    """The error of :func:`mach_after_area_change`, with the admissible range of A_out/A_in."""
    a_in = area_mach_ratio(mach_in, gamma)
    return OutOfDomainError("area_ratio", area_ratio_out_in, 1.0 / a_in, AREA_RATIO_MAX / a_in,
                            context=f"isentropic area change from mach={mach_in:.6g}",
                            detail=detail)
