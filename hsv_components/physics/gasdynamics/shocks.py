"""Normal and oblique shocks: the state behind a shock, the wave angle and the detachment limit.
"""
from __future__ import annotations

import math
from math import asin, atan, atan2, sqrt, tan

from ...constants import GAMMA_AIR
from ...errors import DetachedShockError, OutOfDomainError

from .limits import GAMMA_MAX, GAMMA_MIN, MACH_MAX, check_gamma, gamma_error, mach_error


_HALF_PI = 0.5 * math.pi
_NAN = math.nan
# ---------------------------------------------------------------------------------------
# Normal shock
# ---------------------------------------------------------------------------------------

def _check_normal_shock(mach: float, gamma: float, what: str) -> None:
    if not (1.0 <= mach <= MACH_MAX):
        raise mach_error(mach, 1.0, what, "a shock needs a supersonic upstream flow")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise gamma_error(gamma)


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
        raise mach_error(mach, 1.0, "maximum oblique-shock deflection",
                          "an oblique shock needs a supersonic upstream flow")
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise gamma_error(gamma)
    return max_deflection_core(mach, gamma)


def max_deflection_core(mach: float, gamma: float) -> float:
    """theta_max of :func:`max_deflection_rad` without argument checks (kernel-compatible).

    Parameters
    ----------
    mach : float
        Upstream Mach number M1 >= 1.
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    float
        Maximum deflection theta_max [rad] for an attached shock; 0.0 at M1 = 1.
    """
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
            raise mach_error(mach, 1.0, "oblique shock",
                              "an oblique shock needs a supersonic upstream flow (M > 1)")
        check_gamma(gamma)
        if 0.0 <= deflection_rad <= 1.0e-100:  # the Mach wave, to rounding
            return asin(1.0 / mach), mach, 1.0, 1.0
        raise _oblique_deflection_error(mach, deflection_rad, gamma)
    result = oblique_shock_core(mach, deflection_rad, gamma)
    if result[0] != result[0]:
        raise _oblique_deflection_error(mach, deflection_rad, gamma)
    return result


def oblique_shock_core(mach: float, deflection_rad: float,
                        gamma: float) -> tuple[float, float, float, float]:
    """:func:`oblique_shock` for 1 < M, 1e-100 < theta < pi/2 without argument checks.

    Returns NaNs when the shock is detached (the kernel-compatible core; see
    :mod:`hsv_components.jit`).

    Parameters
    ----------
    mach : float
        Upstream Mach number M1 > 1.
    deflection_rad : float
        Flow deflection theta [rad], in (1e-100, pi/2).
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    tuple of float
        ``(beta [rad], M2, p2/p1, T2/T1)`` of the weak shock; NaNs when detached.
    """
    tb, m2, p21, t21 = oblique_shock_tan_core(mach, deflection_rad, gamma)
    return atan(tb), m2, p21, t21


def oblique_shock_tan_core(mach: float, deflection_rad: float,
                            gamma: float) -> tuple[float, float, float, float]:
    """:func:`oblique_shock_core` with tan(beta) in place of beta: ``(tan_beta, M2, p2/p1,
    T2/T1)``.  The callers that need only the downstream state (:func:`oblique_shock_flow`)
    save the arctangent (a compiled caller does not inline the core, so the unused atan of
    the wave angle would otherwise be evaluated).

    Parameters
    ----------
    mach : float
        Upstream Mach number M1 > 1.
    deflection_rad : float
        Flow deflection theta [rad], in (1e-100, pi/2).
    gamma : float
        Ratio of specific heats [-].

    Returns
    -------
    tuple of float
        ``(tan(beta), M2, p2/p1, T2/T1)`` of the weak shock; NaNs when detached.
    """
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
        if deflection_rad > max_deflection_core(mach, gamma):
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

    Parameters
    ----------
    mach : float
        Upstream Mach number M1 > 1.
    deflection_rad : float
        Flow deflection theta [rad], in [0, theta_max].
    gamma : float, optional
        Ratio of specific heats [-] (default: air, 1.4).

    Returns
    -------
    tuple of float
        ``(M2, p2/p1, T2/T1)``.

    Raises
    ------
    DetachedShockError
        When the deflection exceeds :func:`max_deflection_rad` (as :func:`oblique_shock`).
    OutOfDomainError
        For M1 <= 1, a negative or NaN deflection, or an invalid gamma.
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
        raise gamma_error(gamma)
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
        raise gamma_error(gamma)
    m2 = mach_normal * mach_normal
    gm1 = gamma - 1.0
    return (((gamma + 1.0) * m2 / (gm1 * m2 + 2.0)) ** (gamma / gm1)
            * ((gamma + 1.0) / (2.0 * gamma * m2 - gm1)) ** (1.0 / gm1))
