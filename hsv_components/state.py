"""The one definition of the state and input vectors (thesis Eq. 2.1--2.6).

State x (11) and input u (2) of the truth model and of the CDM, in SI:

===  ==================  =========  ==================================================
idx  name                unit       meaning
===  ==================  =========  ==================================================
0    velocity_m_s        m/s        airspeed V (flight-path frame), Eq. 2.1
1    alpha_rad           rad        angle of attack, positive nose above the velocity
2    pitch_rate_rad_s    rad/s      Q, positive nose up, Eq. 2.3
3    altitude_m          m          geometric altitude h, Eq. 2.4
4    pitch_angle_rad     rad        theta; flight-path angle gamma = theta - alpha
5    eta1_m              m          modal coordinate of bending mode 1 (Eq. 2.6); the mode
                                    shape is scaled to a peak deflection of 1, so eta is the
                                    peak deflection of that mode [m]
6    eta1_dot_m_s        m/s        its rate
7    eta2_m, 8 eta2_dot_m_s, 9 eta3_m, 10 eta3_dot_m_s: modes 2 and 3
===  ==================  =========  ==================================================

Inputs: 0 ``elevator_rad`` (delta_e, trailing edge down positive, so positive
delta_e adds lift behind the c.g. and a nose-down moment); 1 ``fuel_air_ratio``
(phi, the equivalence ratio of the thesis, dimensionless).

Every module indexes through :class:`StateIndex` / :class:`InputIndex`; never
``x[3]``.
"""
from __future__ import annotations

from enum import IntEnum


class StateIndex(IntEnum):
    """Positions of the truth model's states in a state vector (thesis Eq. 2.1--2.6: V, alpha, Q,
    h, theta, then eta_i and eta_i dot).
    """
    VELOCITY = 0
    ALPHA = 1
    PITCH_RATE = 2
    ALTITUDE = 3
    PITCH_ANGLE = 4
    ETA1 = 5
    ETA1_DOT = 6
    ETA2 = 7
    ETA2_DOT = 8
    ETA3 = 9
    ETA3_DOT = 10


class InputIndex(IntEnum):
    """Positions of the control inputs in an input vector: the elevator [rad], the fuel-to-air
    ratio [-].
    """
    ELEVATOR = 0
    FUEL_AIR_RATIO = 1


STATE_NAMES: tuple[str, ...] = (
    "velocity_m_s", "alpha_rad", "pitch_rate_rad_s", "altitude_m", "pitch_angle_rad",
    "eta1_m", "eta1_dot_m_s", "eta2_m", "eta2_dot_m_s", "eta3_m", "eta3_dot_m_s",
)
STATE_DERIVATIVE_UNITS: tuple[str, ...] = (
    "m/s2", "rad/s", "rad/s2", "m/s", "rad/s", "m/s", "m/s2", "m/s", "m/s2", "m/s", "m/s2",
)
INPUT_NAMES: tuple[str, ...] = ("elevator_rad", "fuel_air_ratio")
N_STATES = len(STATE_NAMES)
N_INPUTS = len(INPUT_NAMES)
N_MODES = 3
#: Indices of the rigid-body states [V, alpha, Q, h, theta].
RIGID = (StateIndex.VELOCITY, StateIndex.ALPHA, StateIndex.PITCH_RATE,
         StateIndex.ALTITUDE, StateIndex.PITCH_ANGLE)
#: Indices of the modal coordinates eta_i and of their rates.
ETA = (StateIndex.ETA1, StateIndex.ETA2, StateIndex.ETA3)
ETA_DOT = (StateIndex.ETA1_DOT, StateIndex.ETA2_DOT, StateIndex.ETA3_DOT)
