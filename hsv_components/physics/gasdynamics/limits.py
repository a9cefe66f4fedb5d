"""The domain of the gas-dynamics relations (Mach number, ratio of specific heats, area ratio)
and the errors raised outside it.
"""
from __future__ import annotations


from ...errors import OutOfDomainError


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
# ---------------------------------------------------------------------------------------
# Error-path helpers (never called on the normal path)
# ---------------------------------------------------------------------------------------

def gamma_error(gamma: float) -> OutOfDomainError:
    """The error for a ratio of specific heats outside [GAMMA_MIN, GAMMA_MAX].

    Parameters
    ----------
    gamma : float
        The offending ratio of specific heats [-].

    Returns
    -------
    OutOfDomainError
        The error (not raised), quantity ``"gamma"``, range [GAMMA_MIN, GAMMA_MAX].
    """
    return OutOfDomainError("gamma", gamma, GAMMA_MIN, GAMMA_MAX,
                            detail="ratio of specific heats of a calorically perfect gas")


def mach_error(mach: float, lower: float, context: str,
                detail: str = "") -> OutOfDomainError:
    """The error for a Mach number outside [``lower``, MACH_MAX] (``context``: the relation).

    Parameters
    ----------
    mach : float
        The offending Mach number [-].
    lower : float
        Lower end of the allowed range [-].
    context : str
        The relation that was evaluated (in the message).
    detail : str, optional
        Further explanation for the message.

    Returns
    -------
    OutOfDomainError
        The error (not raised), quantity ``"mach"``, range [``lower``, MACH_MAX].
    """
    return OutOfDomainError("mach", mach, lower, MACH_MAX, context=context, detail=detail)


def check_gamma(gamma: float) -> None:
    """Raise :func:`gamma_error` unless GAMMA_MIN <= ``gamma`` <= GAMMA_MAX.

    Parameters
    ----------
    gamma : float
        Ratio of specific heats [-].

    Raises
    ------
    OutOfDomainError
        If ``gamma`` is outside [GAMMA_MIN, GAMMA_MAX] (or NaN).
    """
    if not (GAMMA_MIN <= gamma <= GAMMA_MAX):
        raise gamma_error(gamma)
