"""The conditions, ranges and gains of the IMC controller (thesis Tables 4.2 and 4.3).
"""
from __future__ import annotations

from typing import NamedTuple


from ...thesis import ALPHA_RANGE_RAD, NOMINAL_ALTITUDE_M, NOMINAL_MACH, SCENARIO_MACH_COMMANDS
from ...units import DEG


# ----------------------------------------------------------------------------------------
# Conditions, ranges, gains
# ----------------------------------------------------------------------------------------
#: Flight condition of thesis Table 4.2 (initial condition of the closed-loop simulation).
TABLE_4_2_MACH: float = NOMINAL_MACH
TABLE_4_2_ALTITUDE_M: float = NOMINAL_ALTITUDE_M
#: Mach commands of the thesis scenario (Fig. 4.6: 8.89 -> 10.5 -> 9.5).  The vehicle holds
#: gamma_r = 0 throughout, so it stays at the Table 4.2 altitude (the check on the published
#: model saw +20 ft / +34 ft of altitude change); their trims are taken at 104,007 ft.
SCENARIO_MACHS: tuple[float, float, float] = SCENARIO_MACH_COMMANDS

#: Operating range of the angle of attack over which the driver functions are fitted [rad]:
#: -1 .. 4 deg.  It contains the CDM trims of the scenario (2.25 deg at M 8.89, 1.89 deg at
#: M 9.5, 1.43 deg at M 10.5, all at 104,007 ft) with about 2 deg of room for the transients.
#: The thesis fits over the whole Table 2.2 envelope (-5 .. 10 deg); the independent check
#: found the sinusoid degenerate there and the fits poor where the vehicle flies.
OPERATING_ALPHA_RANGE_RAD: tuple[float, float] = (-1.0 * DEG, 4.0 * DEG)
#: Bounds of s2 [rad] in the sinusoid fit 4.53.  D0(alpha) is nearly a parabola, for which the
#: least-squares optimum runs to s2 -> inf with s1/s2^2 fixed (degenerate); s2 is bounded above
#: at 1 rad (alpha/s2 <= 0.07 over the range, i.e. the sinusoid is then its parabola) and below
#: at 0.05 rad (one half period over the range at most).
S2_BOUNDS_RAD: tuple[float, float] = (0.05, 1.0)
#: Clamp of alpha_r [rad]: the truth-model envelope of thesis Table 2.2 (-5 .. 10 deg).
ALPHA_REF_LIMITS_RAD: tuple[float, float] = ALPHA_RANGE_RAD


class ImcGains(NamedTuple):
    """Gains of the IMC error dynamics [1/s]: 4.43 (K1, Mach), 4.44 (K2, gamma), 4.72 (K3,
    alpha), 4.76 (K4, Q)."""

    k1: float
    k2: float
    k3: float
    k4: float


#: Thesis Table 4.3.  Linearly UNSTABLE on the fitted CDM at every scenario trim (reduced
#: Routh condition a2 > K2 fails: a2 ~ 3 < 7; see routh_check and the tests).  Kept as a
#: named parameter set for the honest reproduction.
TABLE_4_3 = ImcGains(1.0, 7.0, 1.0, 4.0)
#: Default gains, chosen with margin by the linear stability check at the three scenario trims
#: (M 8.89, 9.5, 10.5 at 104,007 ft; fitted CDM with its bending modes, first-order actuators
#: 20 and 10 rad/s, altitude frozen; :func:`routh_check`, :func:`closed_loop_eigenvalues`).  At
#: the time of writing: reduced Routh a2 - K2 = +2.95 .. +3.00 and the largest closed-loop real
#: part -0.53 .. -0.56 rad/s (the rigid pair, -0.53 +- 1.24j at M 8.89) for either variant,
#: against a target of < -0.2; Table 4.3 gives a2 - K2 = -3.8 .. -3.6 and +0.69 .. +0.72
#: +- 2.77j.  Only K2 changes from Table 4.3 (7 -> 1), as the Routh condition a2 > K2 asks
#: (a2 ~ G + K4 (1 + eps K2 K3 / G) with G ~ 0.08 1/s, eps ~ -0.002); K2 = 2 is stable but
#: with only -0.16 .. -0.20, K2 = 3 is unstable with the actuators.  (1, 1, 2, 4) has more
#: margin (-0.82 .. -0.90) and is a reasonable alternative; the chosen set keeps K1, K3, K4 of
#: the thesis.  The CDM is a fit that may be regenerated: the tests re-check the margin.
DEFAULT_GAINS = ImcGains(1.0, 1.0, 1.0, 4.0)
