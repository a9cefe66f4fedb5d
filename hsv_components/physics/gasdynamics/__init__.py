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
from .limits import MACH_MAX, MACH_MIN, GAMMA_MAX, GAMMA_MIN, AREA_RATIO_MAX
from .isentropic import (isentropic_temperature_ratio, isentropic_pressure_ratio, area_mach_ratio,
                         mach_from_area_ratio, mach_after_area_change)
from .shocks import (normal_shock_mach, normal_shock_pressure_ratio, normal_shock_temperature_ratio,
                     normal_shock_density_ratio, normal_shock_total_pressure_ratio,
                     max_deflection_rad, oblique_shock_wave_angle_rad, oblique_shock,
                     oblique_shock_flow, oblique_shock_density_ratio,
                     oblique_shock_total_pressure_ratio)
from .expansion import (prandtl_meyer_angle_rad, max_prandtl_meyer_angle_rad,
                        mach_from_prandtl_meyer_angle, prandtl_meyer_expansion,
                        prandtl_meyer_expansion_from_angle)
from .rayleigh import (rayleigh_total_temperature_ratio, rayleigh_pressure_ratio,
                       rayleigh_temperature_ratio, rayleigh_mach_from_total_temperature_ratio,
                       rayleigh_heat_addition)

from .kernel import KERNEL_HELPERS, KERNEL_VARIANTS

__all__ = [
    "KERNEL_VARIANTS",
    "KERNEL_HELPERS",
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

