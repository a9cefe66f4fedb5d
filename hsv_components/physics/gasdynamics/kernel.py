"""The kernel variants of the relations (:mod:`hsv_components.jit`): the public signatures, no
argument checks, NaN on a domain error; and the helpers they call.
"""
from __future__ import annotations

import math
from math import asin, atan, sqrt

from ...constants import GAMMA_AIR

from .limits import MACH_MAX, MACH_MIN
from .isentropic import area_change_core, area_hyperbola_constants, mach_from_log_area
from .shocks import max_deflection_core, oblique_shock_core, oblique_shock_tan_core
from .expansion import pm_expansion_core, pm_expansion_from_angle_core, pm_inverse
from .rayleigh import rayleigh_heat_core, rayleigh_mach_squared


_HALF_PI = 0.5 * math.pi
_INF = math.inf
_NAN = math.nan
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
    return oblique_shock_core(mach, deflection_rad, gamma)


def _kernel_oblique_shock_flow(mach: float, deflection_rad: float,
                               gamma: float = GAMMA_AIR) -> tuple[float, float, float]:
    if not (1.0 < mach <= MACH_MAX and 1.0e-100 < deflection_rad < _HALF_PI):
        if 1.0 < mach <= MACH_MAX and 0.0 <= deflection_rad <= 1.0e-100:
            return mach, 1.0, 1.0
        return _NAN, _NAN, _NAN
    _, m2, pr, tr = oblique_shock_tan_core(mach, deflection_rad, gamma)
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
    return pm_expansion_core(mach, turn_rad, gamma, c, (c - 1.0) * _HALF_PI)


def _kernel_prandtl_meyer_expansion_from_angle(mach: float, nu1_rad: float, turn_rad: float,
                                               gamma: float = GAMMA_AIR) -> tuple[float, float, float]:
    if not (1.0 <= mach <= MACH_MAX):
        return _NAN, _NAN, _NAN
    c = sqrt((gamma + 1.0) / (gamma - 1.0))
    return pm_expansion_from_angle_core(mach, nu1_rad, turn_rad, gamma, c, (c - 1.0) * _HALF_PI)


def _kernel_mach_after_area_change(mach_in: float, area_ratio_out_in: float,
                                   gamma: float = GAMMA_AIR) -> float:
    if not (MACH_MIN <= mach_in <= MACH_MAX and 0.0 < area_ratio_out_in < _INF):
        return _NAN
    return area_change_core(mach_in, area_ratio_out_in, gamma)


def _kernel_rayleigh_heat_addition(mach_in: float, total_temperature_ratio_out_in: float,
                                   gamma: float = GAMMA_AIR) -> tuple[float, float, float]:
    if not (MACH_MIN <= mach_in <= MACH_MAX):
        return _NAN, _NAN, _NAN
    return rayleigh_heat_core(mach_in, total_temperature_ratio_out_in, gamma)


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
KERNEL_HELPERS = (oblique_shock_core, oblique_shock_tan_core, max_deflection_core,
                  pm_expansion_core, pm_expansion_from_angle_core, pm_inverse,
                  area_change_core, mach_from_log_area, area_hyperbola_constants,
                  rayleigh_heat_core,
                  rayleigh_mach_squared)
