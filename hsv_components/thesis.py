"""The thesis's facts, spelled once: its input limits, its envelope and its nominal condition.

Every module and FMU that needs one of these numbers imports it from here (a project-rules test
keeps the literals out of the rest of the library and the FMU scripts).  The source is the
thesis *Control Design for a Non-Minimum Phase Hypersonic Vehicle Model* (McKenna, MS thesis,
UW, 2016), Chapters 2--4.

Table 2.1, the control inputs
    :data:`ELEVATOR_LIMITS_RAD` (-15 .. 15 deg) and :data:`FUEL_AIR_RATIO_LIMITS` (0.1 .. 1.1).
Table 2.2, the envelope of the truth model and of the CDM fit
    :data:`MACH_RANGE` (8 .. 12), :data:`ALTITUDE_RANGE_M` (85,000 .. 135,000 ft) and
    :data:`ALPHA_RANGE_RAD` (-5 .. 10 deg).
Tables 3.1 and 4.2, the nominal condition
    :data:`NOMINAL_MACH` (8.89) at :data:`NOMINAL_ALTITUDE_M` (104,007 ft = 31,701.33 m), level
    flight (:data:`NOMINAL_FLIGHT_PATH_ANGLE_RAD`): the linearization condition of the LQR design
    (Table 3.1) and the initial condition of the closed-loop scenario (Table 4.2).
Fig. 4.6, the scenario
    :data:`SCENARIO_MACH_COMMANDS` (8.89 -> 10.5 -> 9.5, gamma_r 0).
"""
from __future__ import annotations

from .units import DEG, FT

__all__ = [
    "ELEVATOR_LIMITS_RAD", "FUEL_AIR_RATIO_LIMITS", "MACH_RANGE", "ALTITUDE_RANGE_M",
    "ALPHA_RANGE_RAD", "NOMINAL_MACH", "NOMINAL_ALTITUDE_FT", "NOMINAL_ALTITUDE_M",
    "NOMINAL_FLIGHT_PATH_ANGLE_RAD", "SCENARIO_MACH_COMMANDS",
]

# --- Table 2.1: the control inputs -------------------------------------------------------
#: elevator deflection delta_e [rad]: -15 .. 15 deg
ELEVATOR_LIMITS_RAD: tuple[float, float] = (-15.0 * DEG, 15.0 * DEG)
#: fuel-to-air equivalence ratio phi [-]
FUEL_AIR_RATIO_LIMITS: tuple[float, float] = (0.1, 1.1)

# --- Table 2.2: the envelope ----------------------------------------------------------------
#: Mach number [-]
MACH_RANGE: tuple[float, float] = (8.0, 12.0)
#: altitude [m]: 85,000 .. 135,000 ft
ALTITUDE_RANGE_M: tuple[float, float] = (85_000.0 * FT, 135_000.0 * FT)
#: angle of attack [rad]: -5 .. 10 deg
ALPHA_RANGE_RAD: tuple[float, float] = (-5.0 * DEG, 10.0 * DEG)

# --- Tables 3.1 and 4.2: the nominal condition ----------------------------------------------
#: Mach number [-]
NOMINAL_MACH: float = 8.89
#: altitude [ft], as the thesis gives it
NOMINAL_ALTITUDE_FT: float = 104_007.0
#: altitude [m] (31,701.33 m)
NOMINAL_ALTITUDE_M: float = NOMINAL_ALTITUDE_FT * FT
#: flight-path angle [rad]: level flight
NOMINAL_FLIGHT_PATH_ANGLE_RAD: float = 0.0

# --- Fig. 4.6: the scenario ---------------------------------------------------------------
#: the Mach commands of the closed-loop scenario: the start, then 10.5, then 9.5 [-]
SCENARIO_MACH_COMMANDS: tuple[float, float, float] = (NOMINAL_MACH, 10.5, 9.5)
