"""Physical constants: the single source, each with its reference.

No other module in :mod:`hsv_components` may spell these numbers as literals
(``tests/test_layering.py`` checks for bare ``9.80665``, ``287.05`` and
``1.4``).
"""
from __future__ import annotations

from .units import G0_M_S2 as _G0

#: Standard gravity [m/s^2] (CGPM 1901; US Standard Atmosphere 1976, Table 2).
G0_M_S2: float = _G0

#: Ratio of specific heats of air, calorically perfect (NACA Report 1135 uses 1.4).
GAMMA_AIR: float = 1.4

#: Specific gas constant of dry air [J/(kg K)]: R* / M0 of US1976 (8314.32 / 28.9644).
R_AIR_J_KG_K: float = 8314.32 / 28.9644

#: Specific heat at constant pressure of air [J/(kg K)] for GAMMA_AIR, cp = gamma R/(gamma-1).
CP_AIR_J_KG_K: float = GAMMA_AIR * R_AIR_J_KG_K / (GAMMA_AIR - 1.0)

#: Earth radius used in the V/r term of Eq. 2.2 [m]: the mean radius 6371 km (IUGG),
#: i.e. 20,902,231 ft.
EARTH_RADIUS_M: float = 6_371_000.0

#: Earth radius of US Standard Atmosphere 1976 for geopotential altitude [m] (r0 = 6356.766 km).
US1976_EARTH_RADIUS_M: float = 6_356_766.0

#: Sutherland's law constants for air (US1976 Eq. 51): beta [kg/(m s K^0.5)] and S [K].
SUTHERLAND_BETA: float = 1.458e-6
SUTHERLAND_S_K: float = 110.4

#: Hydrogen--air: stoichiometric fuel-to-air mass ratio (2 H2 + O2 with 23.2 % O2 by mass:
#: 4.032/(32.0/0.2314) = 0.0292; the HyperSIM student code, GitHub F35-Vin-Desh/HyperSIM, gives 0.0291).
H2_STOICHIOMETRIC_FUEL_AIR_RATIO: float = 0.0291

#: Lower heating value of hydrogen [J/kg] (120 MJ/kg, as in the HyperSIM student code,
#: GitHub F35-Vin-Desh/HyperSIM).
H2_LOWER_HEATING_VALUE_J_KG: float = 120.0e6
