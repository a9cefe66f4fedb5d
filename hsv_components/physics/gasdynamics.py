"""Calorically perfect gas relations: isentropic flow, shocks, expansions, Rayleigh flow.

Pure scalar Python on :mod:`math` only.  The truth-model derivative calls these
about ten times per evaluation inside a budget of ~20 microseconds, so the fast
functions (:func:`oblique_shock`, :func:`prandtl_meyer_expansion`,
:func:`rayleigh_heat_addition`, :func:`mach_after_area_change`) return plain
tuples, inline their algebra and raise only on the error path.

Every function takes ``gamma`` (ratio of specific heats [-]) last, defaulting to
:data:`~hsv_components.constants.GAMMA_AIR`.  Angles are in radians, ratios are
dimensionless.  A domain violation raises an
:class:`~hsv_components.errors.OutOfDomainError` (or one of its subclasses
:class:`~hsv_components.errors.DetachedShockError`,
:class:`~hsv_components.errors.PrandtlMeyerRangeError`,
:class:`~hsv_components.errors.ThermalChokingError`) whose message names the
quantity, its value and the allowed range; NaN and infinite inputs fail the same
range checks.  No function returns NaN.

Domain of every function: ``GAMMA_MIN <= gamma <= GAMMA_MAX`` (1.05 to 5/3, the
monatomic limit) and Mach numbers up to :data:`MACH_MAX`.

Sources
-------
* Ames Research Staff, *Equations, Tables, and Charts for Compressible Flow*,
  NACA Report 1135, 1953 ("NACA 1135" below, equation numbers in parentheses).
  NACA 1135 writes the shock wave angle ``theta`` and the deflection ``delta``;
  here they are ``beta`` (wave angle) and ``theta`` / ``deflection_rad``.
* J. D. Anderson, *Modern Compressible Flow*, 3rd ed., McGraw-Hill, 2003
  ("Anderson MCF"), Sec. 3.8, for Rayleigh flow.
* G. Emanuel, *Analytical Fluid Dynamics*, 2nd ed., CRC Press, 2001, for the
  trigonometric (explicit) weak root of the theta-beta-M cubic.
* I. M. Hall, "Inversion of the Prandtl-Meyer relation", *Aeronautical
  Journal* 79 (1975) 417-418, for the initial guess of the inverse
  Prandtl-Meyer function.
"""
from __future__ import annotations

import math
from math import asin, atan, atan2, exp, expm1, log, log1p, sqrt, tan

from ..constants import GAMMA_AIR
from ..errors import (DetachedShockError, OutOfDomainError, PrandtlMeyerRangeError,
                      ThermalChokingError)

__all__ = [
    "MACH_MAX",
    "MACH_MIN",
    "GAMMA_MAX",
    "GAMMA_MIN",
    "AREA_RATIO_MAX",
    "isentropic_temperature_ratio",
    "isentropic_pressure_ratio",
    "area_mach_ratio",
    "mach_from_area_ratio",
    "mach_after_area_change",
    "normal_shock_mach",
    "normal_shock_pressure_ratio",
    "normal_shock_temperature_ratio",
    "normal_shock_density_ratio",
    "normal_shock_total_pressure_ratio",
    "max_deflection_rad",
    "oblique_shock_wave_angle_rad",
    "oblique_shock",
    "oblique_shock_flow",
    "oblique_shock_density_ratio",
    "oblique_shock_total_pressure_ratio",
    "prandtl_meyer_angle_rad",
    "max_prandtl_meyer_angle_rad",
    "mach_from_prandtl_meyer_angle",
    "prandtl_meyer_expansion",
    "prandtl_meyer_expansion_from_angle",
    "rayleigh_total_temperature_ratio",
    "rayleigh_pressure_ratio",
    "rayleigh_temperature_ratio",
    "rayleigh_mach_from_total_temperature_ratio",
    "rayleigh_heat_addition",
]

#: Largest Mach number accepted as an input [-].  Far above any continuum flow; it keeps
#: every power of M used here (up to M^8 in the oblique-shock cubic) finite in float64.
MACH_MAX: float = 1.0e6

#: Smallest positive Mach number accepted where M must be positive (A/A*, area change,
#: Rayleigh heat addition) [-]; keeps A/A* ~ 0.58/M below AREA_RATIO_MAX and M^2 normal.
MACH_MIN: float = 1.0e-100

#: Largest ratio of specific heats accepted [-] (5/3, monatomic gas).
GAMMA_MAX: float = 5.0 / 3.0

#: Smallest ratio of specific heats accepted [-].  The solvers and their initial guesses were
#: validated on [GAMMA_MIN, GAMMA_MAX], and every power such as (1 + (g-1)/2 M^2)^(g/(g-1))
#: stays finite there up to MACH_MAX (as gamma -> 1 these exponents diverge).
GAMMA_MIN: float = 1.05

#: Largest isentropic area ratio A/A* accepted or reached [-] (keeps M^2 of the subsonic
#: root, ~ (0.58/(A/A*))^2 for gamma = 1.4, a normal float).
AREA_RATIO_MAX: float = 1.0e100
_LOG_AREA_RATIO_MAX = math.log(AREA_RATIO_MAX)

_HALF_PI = 0.5 * math.pi
_INF = math.inf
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
# Error-path helpers (never called on the normal path)
# ---------------------------------------------------------------------------------------

def _gamma_error(gamma: float) -> OutOfDomainError:
    return OutOfDomainError("gamma", gamma, GAMMA_MIN, GAMMA_MAX,
                            detail="ratio of specific heats of a calorically perfect gas")


def _mach_error(mach: float, lower: float, context: str,
                detail: str = "") -> OutOfDomainError:
    return OutOfDomainError("mach", mach, lower, MACH_MAX, context=context, detail=detail)


def _check_gamma(gamma: float) -> None:
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise _gamma_error(gamma)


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
        raise _mach_error(mach, 0.0, "isentropic temperature ratio")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise _gamma_error(gamma)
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
        raise _mach_error(mach, 0.0, "isentropic pressure ratio")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise _gamma_error(gamma)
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
        raise _mach_error(mach, MACH_MIN, "isentropic area ratio", "M must be positive")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise _gamma_error(gamma)
    return (((2.0 + (gamma - 1.0) * mach * mach) / (gamma + 1.0))
            ** (0.5 * (gamma + 1.0) / (gamma - 1.0)) / mach)


def _area_hyperbola_constants(gamma: float, supersonic: bool) -> tuple[float, float, float]:
    """Constants (L0, d, p) of the initial guess of :func:`_mach_from_log_area` for ``gamma``.

    ln(A/A*) as a function of X = |ln M| is approximated by the hyperbola
    H(X) = ((p X - L0) + sqrt((p X - L0)^2 + d X^2))/2, whose three parameters match the
    sonic curvature ln(A/A*) ~ 2 X^2/(g+1) and both the slope s and the offset L_inf of
    the far asymptote ln(A/A*) ~ s X - L_inf: s = 2/(g-1), L_inf = e ln((g+1)/(g-1))
    (supersonic, M -> infinity) or s = 1, L_inf = e ln((g+1)/2) (subsonic, M -> 0), with
    e = (g+1)/(2(g-1)).  Its explicit inverse (see :func:`_mach_from_log_area`) has an error
    below 8 % of ln M on either branch for any gamma in [GAMMA_MIN, GAMMA_MAX].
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


_AREA_GUESS_AIR_SUP = _area_hyperbola_constants(GAMMA_AIR, True)
_AREA_GUESS_AIR_SUB = _area_hyperbola_constants(GAMMA_AIR, False)


def _mach_from_log_area(log_area: float, supersonic: bool, gamma: float) -> float:
    """Mach number at which ln(A/A*) = ``log_area``, in (0, ln AREA_RATIO_MAX]; no checks.

    Halley iteration on f(x) = ln(A/A*) - L in x = ln M, with
    ln(A/A*) = e log1p(r expm1(2x)) - x, r = (g-1)/(g+1), e = (g+1)/(2(g-1)),
    f' = (M^2 - 1)/(1 + (g-1)/2 M^2) and f'' = (g+1) M^2/(1 + (g-1)/2 M^2)^2, started from
    the explicit inverse of the hyperbola of :func:`_area_hyperbola_constants` (a quadratic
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
    """
    if gamma == GAMMA_AIR:
        l0, d, p = _AREA_GUESS_AIR_SUP if supersonic else _AREA_GUESS_AIR_SUB
    else:
        l0, d, p = _area_hyperbola_constants(gamma, supersonic)
    # explicit guess: inverse of the hyperbola of _area_hyperbola_constants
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
    :func:`_mach_from_log_area`).  The result is accurate
    to a few units of 1e-16 relative times the condition number of the problem,
    (1 + (g-1)/2 M^2)/|M^2 - 1|, which is large only next to M = 1 (and 1e-12 or better
    for |M - 1| > 1e-4).
    """
    if not (1.0 <= area_ratio <= AREA_RATIO_MAX):
        raise OutOfDomainError("area_ratio", area_ratio, 1.0, AREA_RATIO_MAX,
                               context="inverse isentropic area-Mach relation",
                               detail="A/A* is at least 1")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise _gamma_error(gamma)
    if area_ratio == 1.0:
        return 1.0
    return _mach_from_log_area(log(area_ratio), supersonic, gamma)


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
        raise _mach_error(mach_in, MACH_MIN, "isentropic area change", "M must be positive")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX and 0.0 < area_ratio_out_in < _INF):
        _check_gamma(gamma)
        raise _area_change_error(mach_in, area_ratio_out_in, gamma,
                                 "A_out/A_in must be positive and finite")
    m_out = _area_change_core(mach_in, area_ratio_out_in, gamma)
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


def _area_change_core(mach_in: float, area_ratio_out_in: float, gamma: float) -> float:
    """:func:`mach_after_area_change` for valid arguments without checks; NaN when
    A_out/A* falls outside [1, AREA_RATIO_MAX] (kernel-compatible core)."""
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
    return _mach_from_log_area(log_area, mach_in > 1.0, gamma)


def _area_change_error(mach_in: float, area_ratio_out_in: float, gamma: float,
                       detail: str) -> OutOfDomainError:
    """The error of :func:`mach_after_area_change`, with the admissible range of A_out/A_in."""
    a_in = area_mach_ratio(mach_in, gamma)
    return OutOfDomainError("area_ratio", area_ratio_out_in, 1.0 / a_in, AREA_RATIO_MAX / a_in,
                            context=f"isentropic area change from mach={mach_in:.6g}",
                            detail=detail)


# ---------------------------------------------------------------------------------------
# Normal shock
# ---------------------------------------------------------------------------------------

def _check_normal_shock(mach: float, gamma: float, what: str) -> None:
    if not (1.0 <= mach <= MACH_MAX):
        raise _mach_error(mach, 1.0, what, "a shock needs a supersonic upstream flow")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise _gamma_error(gamma)


def normal_shock_mach(mach: float, gamma: float = GAMMA_AIR) -> float:
    """Mach number behind a normal shock [-].

    M2^2 = ((gamma-1) M1^2 + 2) / (2 gamma M1^2 - (gamma-1)).

    Parameters
    ----------
    mach : float
        Upstream Mach number M1 [-], in [1, MACH_MAX].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        M2 [-], <= 1; exactly 1 at M1 = 1.

    Raises
    ------
    OutOfDomainError
        For M1 < 1 (an expansion shock), NaN or above MACH_MAX.

    Notes
    -----
    NACA 1135 Eq. (96).
    """
    _check_normal_shock(mach, gamma, "normal shock")
    if mach == 1.0:
        return 1.0
    m2 = mach * mach
    return sqrt(((gamma - 1.0) * m2 + 2.0) / (2.0 * gamma * m2 - (gamma - 1.0)))


def normal_shock_pressure_ratio(mach: float, gamma: float = GAMMA_AIR) -> float:
    """Static pressure ratio p2/p1 = (2 g M1^2 - (g-1))/(g+1) across a normal shock [-].

    Parameters
    ----------
    mach : float
        Upstream Mach number M1 [-], in [1, MACH_MAX].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        p2/p1 [-], >= 1.

    Raises
    ------
    OutOfDomainError
        For M1 < 1, NaN or above MACH_MAX.

    Notes
    -----
    NACA 1135 Eq. (93).
    """
    _check_normal_shock(mach, gamma, "normal shock")
    return 1.0 + 2.0 * gamma / (gamma + 1.0) * (mach - 1.0) * (mach + 1.0)


def normal_shock_density_ratio(mach: float, gamma: float = GAMMA_AIR) -> float:
    """Density ratio rho2/rho1 = (gamma+1) M1^2 / ((gamma-1) M1^2 + 2) across a normal shock [-].

    Parameters
    ----------
    mach : float
        Upstream Mach number M1 [-], in [1, MACH_MAX].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        rho2/rho1 = V1/V2 [-], in [1, (gamma+1)/(gamma-1)).

    Raises
    ------
    OutOfDomainError
        For M1 < 1, NaN or above MACH_MAX.

    Notes
    -----
    NACA 1135 Eq. (94).
    """
    _check_normal_shock(mach, gamma, "normal shock")
    m2 = mach * mach
    return (gamma + 1.0) * m2 / ((gamma - 1.0) * m2 + 2.0)


def normal_shock_temperature_ratio(mach: float, gamma: float = GAMMA_AIR) -> float:
    """Static temperature ratio T2/T1 across a normal shock [-].

    T2/T1 = (2 gamma M1^2 - (gamma-1)) ((gamma-1) M1^2 + 2) / ((gamma+1)^2 M1^2).

    Parameters
    ----------
    mach : float
        Upstream Mach number M1 [-], in [1, MACH_MAX].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        T2/T1 [-], >= 1.

    Raises
    ------
    OutOfDomainError
        For M1 < 1, NaN or above MACH_MAX.

    Notes
    -----
    NACA 1135 Eq. (95) (p2/p1 divided by rho2/rho1).
    """
    _check_normal_shock(mach, gamma, "normal shock")
    m2 = mach * mach
    return ((2.0 * gamma * m2 - (gamma - 1.0)) * ((gamma - 1.0) * m2 + 2.0)
            / ((gamma + 1.0) * (gamma + 1.0) * m2))


def normal_shock_total_pressure_ratio(mach: float, gamma: float = GAMMA_AIR) -> float:
    """Total pressure ratio p02/p01 across a normal shock [-].

    p02/p01 = [(gamma+1) M1^2/((gamma-1) M1^2 + 2)]^(gamma/(gamma-1))
              [(gamma+1)/(2 gamma M1^2 - (gamma-1))]^(1/(gamma-1)).

    Parameters
    ----------
    mach : float
        Upstream Mach number M1 [-], in [1, MACH_MAX].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        p02/p01 [-], in (0, 1] (entropy rises across the shock).

    Raises
    ------
    OutOfDomainError
        For M1 < 1, NaN or above MACH_MAX.

    Notes
    -----
    NACA 1135 Eq. (99).
    """
    _check_normal_shock(mach, gamma, "normal shock")
    m2 = mach * mach
    gm1 = gamma - 1.0
    return (((gamma + 1.0) * m2 / (gm1 * m2 + 2.0)) ** (gamma / gm1)
            * ((gamma + 1.0) / (2.0 * gamma * m2 - gm1)) ** (1.0 / gm1))


# ---------------------------------------------------------------------------------------
# Oblique shock
# ---------------------------------------------------------------------------------------

def max_deflection_rad(mach: float, gamma: float = GAMMA_AIR) -> float:
    """Largest flow deflection an attached plane oblique shock can produce at Mach ``mach`` [rad].

    Parameters
    ----------
    mach : float
        Upstream Mach number [-], in [1, MACH_MAX].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        theta_max [rad]; 0 at M = 1, 22.97 deg at M = 2 and asin(1/gamma) (45.58 deg for
        gamma = 1.4) as M -> infinity.

    Raises
    ------
    OutOfDomainError
        For M < 1, NaN or above MACH_MAX.

    Notes
    -----
    Closed form of d theta / d beta = 0 (NACA 1135 Eq. (168)):
    sin^2 beta_max = [(g+1)/4 M^2 - 1 + sqrt((g+1)((g+1)/16 M^4 + (g-1)/2 M^2 + 1))]/(g M^2),
    then theta_max from the theta-beta-M relation, NACA 1135 Eq. (138),
    tan theta = 2 cot beta (M^2 sin^2 beta - 1)/(M^2 (g + cos 2 beta) + 2).
    """
    if not (1.0 <= mach <= MACH_MAX):
        raise _mach_error(mach, 1.0, "maximum oblique-shock deflection",
                          "an oblique shock needs a supersonic upstream flow")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise _gamma_error(gamma)
    return _max_deflection_core(mach, gamma)


def _max_deflection_core(mach: float, gamma: float) -> float:
    """theta_max of :func:`max_deflection_rad` without argument checks (kernel-compatible)."""
    m2 = mach * mach
    gp1 = gamma + 1.0
    s2 = ((0.25 * gp1 * m2 - 1.0
           + sqrt(gp1 * (0.0625 * gp1 * m2 * m2 + 0.5 * (gamma - 1.0) * m2 + 1.0)))
          / (gamma * m2))
    if s2 >= 1.0:  # M = 1 (to rounding): the normal shock, no deflection
        return 0.0
    tan_theta = (2.0 * sqrt((1.0 - s2) / s2) * (m2 * s2 - 1.0)
                 / (m2 * (gp1 - 2.0 * s2) + 2.0))
    return atan(tan_theta) if tan_theta > 0.0 else 0.0


def _oblique_deflection_error(mach: float, deflection_rad: float,
                              gamma: float) -> OutOfDomainError:
    """The error for a deflection outside (0, theta_max]: detached, negative or NaN."""
    theta_max = max_deflection_rad(mach, gamma)
    context = f"oblique shock at mach={mach:.6g}"
    if deflection_rad > theta_max:  # includes +inf
        return DetachedShockError(
            "deflection_rad", deflection_rad, 0.0, theta_max, context=context,
            detail=f"exceeds the maximum deflection {math.degrees(theta_max):.6g} deg "
                   f"of an attached shock (the shock detaches)")
    return OutOfDomainError("deflection_rad", deflection_rad, 0.0, theta_max, context=context,
                            detail="a compression needs a non-negative deflection")


def oblique_shock(mach: float, deflection_rad: float,
                  gamma: float = GAMMA_AIR) -> tuple[float, float, float, float]:
    """Weak plane oblique shock: ``(wave_angle_rad, mach_downstream, p2/p1, T2/T1)``.

    Parameters
    ----------
    mach : float
        Upstream Mach number M1 [-], in (1, MACH_MAX].
    deflection_rad : float
        Flow deflection theta [rad], in [0, max_deflection_rad(M1)].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    tuple of float
        Wave angle beta [rad] (weak solution), downstream Mach M2 [-], static pressure
        ratio p2/p1 [-], static temperature ratio T2/T1 [-].  A zero deflection (or one
        below 1e-100 rad, where the shock equals the Mach wave to rounding) gives the Mach
        wave ``(asin(1/M1), M1, 1.0, 1.0)``.

    Raises
    ------
    DetachedShockError
        Quantity ``"deflection_rad"`` with the allowed range [0, theta_max], when the
        deflection exceeds :func:`max_deflection_rad` (deflections within rounding of
        the maximum are accepted and give the sonic-point solution).
    OutOfDomainError
        For M1 <= 1, a negative or NaN deflection, or an invalid gamma.

    Notes
    -----
    The theta-beta-M relation (NACA 1135 Eq. (138)) is a cubic in t = tan beta,
    ``a t^3 - (M^2-1) t^2 + T b t + 1 = 0`` with T = tan theta, a = T (1 + (g-1)/2 M^2),
    b = 1 + (g+1)/2 M^2.  Its weak root is the trigonometric solution of the cubic
    (Emanuel, *Analytical Fluid Dynamics*)::

        tan beta = (M^2 - 1 + 2 lam cos((4 pi + acos chi)/3)) / (3 (1 + (g-1)/2 M^2) T)
        lam^2 = (M^2-1)^2 - 3 (1 + (g-1)/2 M^2)(1 + (g+1)/2 M^2) T^2
        chi   = ((M^2-1)^3 - 9 (1 + (g-1)/2 M^2)(1 + (g-1)/2 M^2 + (g+1)/4 M^4) T^2) / lam^3

    evaluated here in an algebraically identical, cancellation-free form, because the
    textbook form is 0/0 as theta -> 0 (it loses ~eps/theta^2 relative accuracy).  With
    m = M^2-1, A = 1 + (g-1)/2 M^2, B = 1 + (g+1)/2 M^2, C = A + (g+1)/4 M^4, s = A T^2:

    * 1 - chi^2 = 27 s D / lam^6 with D = m^3 A + s (m^2 B^2 - 3 C^2) - s^2 B^3 (the
      discriminant of the cubic), so psi = acos chi = atan2(T sqrt(27 A D), m^3 - 9 s C);
    * 2 cos(4 pi/3 + psi/3) = -cos(psi/3) + sqrt(3) sin(psi/3) and m - lam
      = 3 s B/(m + lam), which gives, with u = tan(psi/6),
      tan beta = T B/(m + lam) + lam 2u (u + sqrt(3)) / (3 T A (1 + u^2)).

    D >= 0 exactly when theta <= theta_max (its positive root in s is the detachment
    point), so the attachment test costs nothing.  Downstream: M1n^2 = M1^2 sin^2 beta,
    p2/p1 from NACA 1135 Eq. (128), T2/T1 from Eq. (130) (p2/p1 over rho2/rho1), and M2
    from the constant total temperature, M2^2 = ((1 + (g-1)/2 M1^2) T1/T2 - 1)/((g-1)/2),
    which equals NACA 1135 Eq. (132).
    """
    if not (1.0e-100 < deflection_rad < _HALF_PI and 1.0 < mach <= MACH_MAX
            and GAMMA_MIN <= gamma <= GAMMA_MAX):
        if not (1.0 < mach <= MACH_MAX):
            raise _mach_error(mach, 1.0, "oblique shock",
                              "an oblique shock needs a supersonic upstream flow (M > 1)")
        _check_gamma(gamma)
        if 0.0 <= deflection_rad <= 1.0e-100:  # the Mach wave, to rounding
            return asin(1.0 / mach), mach, 1.0, 1.0
        raise _oblique_deflection_error(mach, deflection_rad, gamma)
    result = _oblique_shock_core(mach, deflection_rad, gamma)
    if result[0] != result[0]:
        raise _oblique_deflection_error(mach, deflection_rad, gamma)
    return result


def _oblique_shock_core(mach: float, deflection_rad: float,
                        gamma: float) -> tuple[float, float, float, float]:
    """:func:`oblique_shock` for 1 < M, 1e-100 < theta < pi/2 without argument checks.

    Returns NaNs when the shock is detached (the kernel-compatible core; see
    :mod:`hsv_components.jit`).
    """
    tb, m2, p21, t21 = _oblique_shock_tan_core(mach, deflection_rad, gamma)
    return atan(tb), m2, p21, t21


def _oblique_shock_tan_core(mach: float, deflection_rad: float,
                            gamma: float) -> tuple[float, float, float, float]:
    """:func:`_oblique_shock_core` with tan(beta) in place of beta: ``(tan_beta, M2, p2/p1,
    T2/T1)``.  The callers that need only the downstream state (:func:`oblique_shock_flow`)
    save the arctangent (a compiled caller does not inline the core, so the unused atan of
    the wave angle would otherwise be evaluated)."""
    gp1 = gamma + 1.0
    k = 0.5 * (gamma - 1.0)
    m2 = mach * mach
    mm = (mach - 1.0) * (mach + 1.0)  # M^2 - 1
    a1 = 1.0 + k * m2
    b1 = 1.0 + 0.5 * gp1 * m2
    c1 = a1 + 0.25 * gp1 * m2 * m2
    tt = tan(deflection_rad)
    s = tt * tt * a1
    mmsq = mm * mm
    sb1 = s * b1
    disc = mmsq * mm * a1 + s * (mmsq * b1 * b1 - 3.0 * c1 * c1) - sb1 * sb1 * b1
    if disc < 0.0:
        if deflection_rad > _max_deflection_core(mach, gamma):
            return _NAN, _NAN, _NAN, _NAN  # detached
        disc = 0.0  # at the maximum deflection to rounding
    lam2 = mmsq - 3.0 * sb1  # > 0 whenever disc >= 0 (three real roots)
    lam = sqrt(lam2) if lam2 > 0.0 else 0.0
    u = tan(atan2(tt * sqrt(27.0 * a1 * disc), mmsq * mm - 9.0 * s * c1) / 6.0)
    # 1.7320508075688772 = sqrt(3)
    tb = (tt * b1 / (mm + lam)
          + lam * 2.0 * u * (u + 1.7320508075688772) / (3.0 * tt * a1 * (1.0 + u * u)))
    tb2 = tb * tb
    d = 1.0 + tb2  # 1/cos^2 beta; M1n^2 = M1^2 tb2/d
    p21 = 1.0 + 2.0 * gamma / gp1 * (mm * tb2 - 1.0) / d
    t21 = p21 * (2.0 * d / (m2 * tb2) + gamma - 1.0) / gp1
    return tb, sqrt((a1 / t21 - 1.0) / k), p21, t21


def oblique_shock_flow(mach: float, deflection_rad: float,
                       gamma: float = GAMMA_AIR) -> tuple[float, float, float]:
    """The flow behind the weak oblique shock: ``(mach_downstream, p2/p1, T2/T1)``.

    The last three values of :func:`oblique_shock` (bit for bit, the same errors), without the
    wave angle; compiled (:data:`KERNEL_VARIANTS`) it skips the wave angle's arctangent.
    """
    _, m2, pr, tr = oblique_shock(mach, deflection_rad, gamma)
    return m2, pr, tr


def oblique_shock_wave_angle_rad(mach: float, deflection_rad: float,
                                 gamma: float = GAMMA_AIR) -> float:
    """Wave angle beta of the weak oblique shock turning the flow by ``deflection_rad`` [rad].

    Parameters
    ----------
    mach : float
        Upstream Mach number [-], in (1, MACH_MAX].
    deflection_rad : float
        Flow deflection theta [rad], in [0, max_deflection_rad(mach)].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        Weak-solution wave angle beta [rad], in [asin(1/M), beta_max]; the Mach angle
        asin(1/M) for a zero deflection.

    Raises
    ------
    DetachedShockError
        Quantity ``"deflection_rad"``, range [0, theta_max], for a deflection beyond
        :func:`max_deflection_rad`.
    OutOfDomainError
        For M <= 1 or a negative or NaN deflection.

    Notes
    -----
    Explicit trigonometric solution of the theta-beta-M cubic (NACA 1135 Eq. (138));
    see :func:`oblique_shock` for the formula and its cancellation-free evaluation.
    """
    return oblique_shock(mach, deflection_rad, gamma)[0]


def oblique_shock_density_ratio(mach_normal: float, gamma: float = GAMMA_AIR) -> float:
    """Density ratio rho2/rho1 across an oblique shock of upstream normal Mach ``mach_normal`` [-].

    Parameters
    ----------
    mach_normal : float
        M1 sin beta [-], in [1, MACH_MAX].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        rho2/rho1 [-].

    Notes
    -----
    NACA 1135 Eq. (129): the normal-shock relation of the normal component.
    """
    if not (1.0 <= mach_normal <= MACH_MAX):
        raise OutOfDomainError("mach_normal", mach_normal, 1.0, MACH_MAX,
                               context="oblique shock density ratio")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise _gamma_error(gamma)
    m2 = mach_normal * mach_normal
    return (gamma + 1.0) * m2 / ((gamma - 1.0) * m2 + 2.0)


def oblique_shock_total_pressure_ratio(mach_normal: float, gamma: float = GAMMA_AIR) -> float:
    """Total pressure ratio p02/p01 across an oblique shock of normal Mach ``mach_normal`` [-].

    Parameters
    ----------
    mach_normal : float
        M1 sin beta [-], in [1, MACH_MAX].
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        p02/p01 [-], in (0, 1].

    Notes
    -----
    The tangential velocity is unchanged, so the loss is that of a normal shock at
    M1 sin beta: NACA 1135 Eq. (99) with M1 replaced by M1 sin beta.
    """
    if not (1.0 <= mach_normal <= MACH_MAX):
        raise OutOfDomainError("mach_normal", mach_normal, 1.0, MACH_MAX,
                               context="oblique shock total pressure ratio")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise _gamma_error(gamma)
    m2 = mach_normal * mach_normal
    gm1 = gamma - 1.0
    return (((gamma + 1.0) * m2 / (gm1 * m2 + 2.0)) ** (gamma / gm1)
            * ((gamma + 1.0) / (2.0 * gamma * m2 - gm1)) ** (1.0 / gm1))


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
        raise _mach_error(mach, 1.0, "Prandtl-Meyer angle",
                          "the Prandtl-Meyer function is defined for M >= 1")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise _gamma_error(gamma)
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
        raise _gamma_error(gamma)
    return (sqrt((gamma + 1.0) / (gamma - 1.0)) - 1.0) * _HALF_PI


def _pm_inverse(nu: float, gamma: float, c: float, nu_max: float) -> float:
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
    :func:`_pm_inverse`).  Accurate for any M up to where nu(M) itself is resolved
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
        raise _gamma_error(gamma)
    if not (0.0 < nu_rad < nu_max):
        if nu_rad == 0.0:
            return 1.0
        raise PrandtlMeyerRangeError("nu_rad", nu_rad, 0.0, nu_max,
                                     context="inverse Prandtl-Meyer function",
                                     detail="nu must be >= 0 and below nu_max (M = infinity)")
    return _pm_inverse(nu_rad, gamma, c, nu_max)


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
        raise _mach_error(mach, 1.0, "Prandtl-Meyer expansion",
                          "the Prandtl-Meyer function is defined for M >= 1")
    if gamma == GAMMA_AIR:
        c = _PM_C_AIR
        nu_max = _PM_NU_MAX_AIR
    elif GAMMA_MIN <= gamma <= GAMMA_MAX:
        c = sqrt((gamma + 1.0) / (gamma - 1.0))
        nu_max = (c - 1.0) * _HALF_PI
    else:
        raise _gamma_error(gamma)
    result = _pm_expansion_core(mach, turn_rad, gamma, c, nu_max)
    if result[0] != result[0]:  # a negative or NaN turn, or an expansion beyond nu_max
        x = sqrt((mach - 1.0) * (mach + 1.0))
        raise PrandtlMeyerRangeError(
            "turn_rad", turn_rad, 0.0, nu_max - (c * atan(x / c) - atan(x)),
            context=f"Prandtl-Meyer expansion from mach={mach:.6g}",
            detail="the turn must be >= 0 and below nu_max - nu(M1) (expansion to vacuum)")
    return result


def _pm_expansion_core(mach: float, turn_rad: float, gamma: float, c: float,
                       nu_max: float) -> tuple[float, float, float]:
    """:func:`prandtl_meyer_expansion` for M1 >= 1 without argument checks; NaNs outside
    0 < turn < nu_max - nu(M1) (``c``, ``nu_max`` as in :func:`_pm_inverse`)."""
    x = sqrt((mach - 1.0) * (mach + 1.0))
    nu1 = c * atan(x / c) - atan(x)
    return _pm_expansion_from_angle_core(mach, nu1, turn_rad, gamma, c, nu_max)


def _pm_expansion_from_angle_core(mach: float, nu1: float, turn_rad: float, gamma: float, c: float,
                                  nu_max: float) -> tuple[float, float, float]:
    """:func:`_pm_expansion_core` with nu(M1) = ``nu1`` given (the expression of
    :func:`prandtl_meyer_angle_rad`, so that the result is the same to the bit)."""
    nu2 = nu1 + turn_rad
    if not (0.0 < turn_rad and nu2 < nu_max):
        if turn_rad == 0.0:
            return mach, 1.0, 1.0
        return _NAN, _NAN, _NAN
    m_out = _pm_inverse(nu2, gamma, c, nu_max)
    k = 0.5 * (gamma - 1.0)
    t21 = (1.0 + k * mach * mach) / (1.0 + k * m_out * m_out)
    return m_out, t21 ** (gamma / (gamma - 1.0)), t21


def prandtl_meyer_expansion_from_angle(mach: float, nu1_rad: float, turn_rad: float,
                                       gamma: float = GAMMA_AIR) -> tuple[float, float, float]:
    """:func:`prandtl_meyer_expansion` when ``nu1_rad`` = :func:`prandtl_meyer_angle_rad`
    (mach, gamma) is already known (the caller's check against the vacuum limit needs it): the
    same result to the bit and the same errors, without evaluating nu(M1) a second time.
    """
    if gamma == GAMMA_AIR and 1.0 <= mach <= MACH_MAX:
        result = _pm_expansion_from_angle_core(mach, nu1_rad, turn_rad, gamma, _PM_C_AIR,
                                               _PM_NU_MAX_AIR)
        if result[0] == result[0]:
            return result
    return prandtl_meyer_expansion(mach, turn_rad, gamma)  # other gammas, or the error


# ---------------------------------------------------------------------------------------
# Rayleigh flow (constant area, frictionless, heat addition)
# ---------------------------------------------------------------------------------------

def _check_rayleigh(mach: float, gamma: float, what: str) -> None:
    if not (0.0 <= mach <= MACH_MAX):
        raise _mach_error(mach, 0.0, what)
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise _gamma_error(gamma)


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


def _rayleigh_mach_squared(ratio: float, supersonic: bool, gamma: float) -> float:
    """M^2 with Tt/Tt* = ``ratio`` in [0, 1] on the given branch, or -1.0 if none exists.

    Tt/Tt* = r is the quadratic (1 - g^2 (1 - r)) z^2 - 2 (g + 1 - g r) z + r = 0 in
    z = M^2, whose discriminant is 4 (g+1)^2 (1 - r).  With q = g + 1 - g r >= 1 and
    w = (g+1) sqrt(1-r): subsonic z = r/(q + w) (no cancellation), supersonic
    z = (q + w)/(1 - g^2 (1 - r)), which exists only for r > (g^2-1)/g^2 (M < infinity).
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
    :func:`_rayleigh_mach_squared`).
    """
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise _gamma_error(gamma)
    if not (0.0 <= ratio <= 1.0):
        if ratio > 1.0:
            raise ThermalChokingError("total_temperature_ratio_to_choking", ratio, 0.0, 1.0,
                                      context="Rayleigh flow",
                                      detail="Tt/Tt* above 1 means thermal choking")
        raise OutOfDomainError("total_temperature_ratio_to_choking", ratio, 0.0, 1.0,
                               context="Rayleigh flow")
    z = _rayleigh_mach_squared(ratio, supersonic, gamma)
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
        raise _mach_error(mach_in, MACH_MIN, "Rayleigh heat addition", "M must be positive")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise _gamma_error(gamma)
    result = _rayleigh_heat_core(mach_in, total_temperature_ratio_out_in, gamma)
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


def _rayleigh_heat_core(mach_in: float, total_temperature_ratio_out_in: float,
                        gamma: float) -> tuple[float, float, float]:
    """:func:`rayleigh_heat_addition` for a valid ``mach_in`` and gamma without checks; NaNs
    when the flow would choke, for a non-positive or non-finite ratio, or below the
    supersonic limit (kernel-compatible core)."""
    m2 = mach_in * mach_in
    d_in = 1.0 + gamma * m2
    r_in = 2.0 * (gamma + 1.0) * m2 * (1.0 + 0.5 * (gamma - 1.0) * m2) / (d_in * d_in)
    r_out = r_in * total_temperature_ratio_out_in
    if total_temperature_ratio_out_in == 1.0:  # includes r_in rounded above 1 at M = 1
        return mach_in, 1.0, 1.0
    if not (0.0 < total_temperature_ratio_out_in < _INF and r_out <= 1.0):
        return _NAN, _NAN, _NAN
    z = _rayleigh_mach_squared(r_out, mach_in > 1.0, gamma)
    if z < 0.0:
        return _NAN, _NAN, _NAN
    p21 = d_in / (1.0 + gamma * z)
    return sqrt(z), p21, z / m2 * p21 * p21


# ---------------------------------------------------------------------------------------
# Kernel variants (hsv_components.jit): the public signatures, no argument checks, NaN on
# any failure.  The truth-model kernel is compiled with these bound to the public names;
# when it meets a NaN it is re-run in plain Python, where the public functions raise the
# error that names the quantity and its range.
# ---------------------------------------------------------------------------------------

def _kernel_oblique_shock(mach: float, deflection_rad: float,
                          gamma: float = GAMMA_AIR) -> tuple[float, float, float, float]:
    if not (1.0 < mach <= MACH_MAX and 1.0e-100 < deflection_rad < _HALF_PI):
        if 1.0 < mach <= MACH_MAX and 0.0 <= deflection_rad <= 1.0e-100:
            return asin(1.0 / mach), mach, 1.0, 1.0
        return _NAN, _NAN, _NAN, _NAN
    return _oblique_shock_core(mach, deflection_rad, gamma)


def _kernel_oblique_shock_flow(mach: float, deflection_rad: float,
                               gamma: float = GAMMA_AIR) -> tuple[float, float, float]:
    if not (1.0 < mach <= MACH_MAX and 1.0e-100 < deflection_rad < _HALF_PI):
        if 1.0 < mach <= MACH_MAX and 0.0 <= deflection_rad <= 1.0e-100:
            return mach, 1.0, 1.0
        return _NAN, _NAN, _NAN
    _, m2, pr, tr = _oblique_shock_tan_core(mach, deflection_rad, gamma)
    return m2, pr, tr


def _kernel_prandtl_meyer_angle_rad(mach: float, gamma: float = GAMMA_AIR) -> float:
    if not (1.0 <= mach <= MACH_MAX):
        return _NAN
    c = sqrt((gamma + 1.0) / (gamma - 1.0))
    x = sqrt((mach - 1.0) * (mach + 1.0))
    return c * atan(x / c) - atan(x)


def _kernel_prandtl_meyer_expansion(mach: float, turn_rad: float,
                                    gamma: float = GAMMA_AIR) -> tuple[float, float, float]:
    if not (1.0 <= mach <= MACH_MAX):
        return _NAN, _NAN, _NAN
    c = sqrt((gamma + 1.0) / (gamma - 1.0))
    return _pm_expansion_core(mach, turn_rad, gamma, c, (c - 1.0) * _HALF_PI)


def _kernel_prandtl_meyer_expansion_from_angle(mach: float, nu1_rad: float, turn_rad: float,
                                               gamma: float = GAMMA_AIR) -> tuple[float, float, float]:
    if not (1.0 <= mach <= MACH_MAX):
        return _NAN, _NAN, _NAN
    c = sqrt((gamma + 1.0) / (gamma - 1.0))
    return _pm_expansion_from_angle_core(mach, nu1_rad, turn_rad, gamma, c, (c - 1.0) * _HALF_PI)


def _kernel_mach_after_area_change(mach_in: float, area_ratio_out_in: float,
                                   gamma: float = GAMMA_AIR) -> float:
    if not (MACH_MIN <= mach_in <= MACH_MAX and 0.0 < area_ratio_out_in < _INF):
        return _NAN
    return _area_change_core(mach_in, area_ratio_out_in, gamma)


def _kernel_rayleigh_heat_addition(mach_in: float, total_temperature_ratio_out_in: float,
                                   gamma: float = GAMMA_AIR) -> tuple[float, float, float]:
    if not (MACH_MIN <= mach_in <= MACH_MAX):
        return _NAN, _NAN, _NAN
    return _rayleigh_heat_core(mach_in, total_temperature_ratio_out_in, gamma)


#: Public name -> kernel variant, for :func:`hsv_components.jit.compile_kernel`.
KERNEL_VARIANTS = {
    "oblique_shock": _kernel_oblique_shock,
    "oblique_shock_flow": _kernel_oblique_shock_flow,
    "prandtl_meyer_angle_rad": _kernel_prandtl_meyer_angle_rad,
    "prandtl_meyer_expansion": _kernel_prandtl_meyer_expansion,
    "prandtl_meyer_expansion_from_angle": _kernel_prandtl_meyer_expansion_from_angle,
    "mach_after_area_change": _kernel_mach_after_area_change,
    "rayleigh_heat_addition": _kernel_rayleigh_heat_addition,
}
#: Check-free helpers the kernel variants call (compiled along with them).
KERNEL_HELPERS = (_oblique_shock_core, _oblique_shock_tan_core, _max_deflection_core,
                  _pm_expansion_core, _pm_expansion_from_angle_core, _pm_inverse,
                  _area_change_core, _mach_from_log_area, _area_hyperbola_constants,
                  _rayleigh_heat_core,
                  _rayleigh_mach_squared)
