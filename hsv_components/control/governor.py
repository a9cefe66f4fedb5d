r"""Command shaping and envelope protection for the IMC law: feasible M_r and gamma_r.

Beyond the thesis.  The thesis feeds its Mach and flight-path commands to the law as steps.
On this vehicle a flight-path step is not flyable: the law's angle-of-attack reference moves
by ``dalpha_r/dgamma = -K2/G`` with ``G = d gamma_dot / d alpha ~ 0.08 1/s`` at the Table 4.2
condition, so a +0.5 deg step asks for about 6 deg more alpha at once; the scramjet chokes and
the elevator saturates within a second (measured on main 54907d1).  And a command held long
enough climbs out of the region where the vehicle can hold its Mach: at M 8.89 a gamma of 1 deg
climbs 154 ft/s.

What.  Each command passes through

1. **the envelope** (Table 2.2): ``M_r`` is limited to the Mach range with a margin
   (flagged :attr:`GovernorFlag.MACH_COMMAND_LIMITED`);
2. **altitude protection** on gamma_r: with the measured altitude h, speed V and Mach, the
   ceiling ``h_c(M)`` (the highest altitude where the level trim needs at most
   ``1.1 - phi_margin`` of fuel-to-air ratio: the vehicle can still hold its Mach at full
   throttle, :mod:`hsv_components.operating_points.envelope`) and the floor ``h_f`` (Table 2.2's lowest
   altitude plus a margin)::

       hdot_max(dh) = min(k_h dh, sqrt(2 a_v dh))  (dh >= 0),  k_h dh  (dh < 0)
       gamma_max = hdot_max(h_c - h) / V,   gamma_min = -hdot_max(h - h_f) / V,
       gamma_c = min(max(gamma_r, gamma_min), gamma_max)

   so that a climb is slowed with at most the vertical deceleration a_v and levels off
   towards the ceiling with the time constant ``1/k_h`` (flagged
   :attr:`GovernorFlag.CEILING_ACTIVE` / :attr:`GovernorFlag.FLOOR_ACTIVE`); a vehicle above
   the ceiling (or below the floor) is brought back with ``k_h``;
3. **a rate- and acceleration-limited second-order filter** (per channel, state (r, r_dot))::

       v_des = sat(k_p (c - r), rate_limit),   r_ddot = sat(k_v (v_des - r_dot), accel_limit)

   whose linear part is ``s^2 + k_v s + k_v k_p`` (default k_v = 2, k_p = 0.5: a double pole
   at -1 1/s, no overshoot).  The law gets r as its reference and r_dot as a feed-forward of
   the imposed error dynamics (``gamma_dot = gamma_r_dot - K2 (gamma - gamma_r)``).

Default limits: gamma 0.1 deg/s and 0.05 deg/s^2 (an alpha excursion of about 0.1/G ~ 1.3 deg
at the Table 4.2 condition), Mach 0.01 1/s and 0.002 1/s^2 (above what the vehicle can do at
full throttle, about 0.003 1/s, so a Mach step still meets the throttle limit, where the law
gives the flight-path angle priority; see :mod:`hsv_components.control.limit_aware`).

4. **a drift-free altitude track** (beyond the thesis's flight-path command): the governor
   integrates the altitude the shaped command flies, ``h_r_dot = V sin(gamma_s)`` from the
   altitude at the start, and the law gets ``gamma_s + k_a (h_r - h) / V`` (limited to
   +-``altitude_hold_limit_rad``).  A flight-path command alone lets the altitude drift with any
   flight-path error the loop cannot see: a sensor bias b holds the measured gamma on gamma_r
   and the vehicle climbs at V b (at M 8.89, 0.01 deg of bias is 1.5 ft/s: 3,300 ft over the
   thesis's 2,200 s, into the ceiling).  With the track the drift is bounded to ``V b / k_a``
   (480 ft for 0.03 deg of bias at the default k_a = 0.01 1/s, a 100-s time constant), and
   without a bias h follows h_r, the commanded profile.

The filter is an ODE (:meth:`CommandGovernor.derivatives`) that the monolithic reference
integrates with the plant; a co-simulation slave integrates it with :meth:`advance` (Heun
substeps of at most ``substep_s``, the measured altitude and speed held over the step).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntFlag
from typing import Callable

from ..units import DEG, FT

__all__ = ["GovernorFlag", "GovernorSettings", "CommandGovernor", "DEFAULT_GOVERNOR"]


class GovernorFlag(IntFlag):
    """Bits of the governor's part of the limit flags."""

    NONE = 0
    #: M_r outside the Mach range (with margin): limited to it
    MACH_COMMAND_LIMITED = 1 << 20
    #: gamma_r above gamma_max: the ceiling protection levels the vehicle off
    CEILING_ACTIVE = 1 << 21
    #: gamma_r below gamma_min: the floor protection
    FLOOR_ACTIVE = 1 << 22
    #: the shaped gamma reference moves at its rate limit
    GAMMA_RATE_LIMITED = 1 << 23
    #: the shaped Mach reference moves at its rate limit
    MACH_RATE_LIMITED = 1 << 24


@dataclass(frozen=True)
class GovernorSettings:
    """Limits and gains of :class:`CommandGovernor` (SI)."""

    gamma_rate_limit_rad_s: float = 0.1 * DEG
    gamma_accel_limit_rad_s2: float = 0.05 * DEG
    mach_rate_limit_1_s: float = 0.01
    mach_accel_limit_1_s2: float = 0.002
    #: position gain k_p and rate gain k_v of the filter [1/s]
    position_gain_1_s: float = 0.5
    rate_gain_1_s: float = 2.0
    #: altitude protection gain k_h [1/s] (levels off with the time constant 1/k_h)
    altitude_gain_1_s: float = 0.1
    #: the vertical deceleration a_v [m/s^2] the altitude protection plans with (2 m/s^2 is a
    #: flight-path rate of 0.043 deg/s at M 8.89, inside the filter's rate limit)
    altitude_decel_m_s2: float = 2.0
    #: Mach range of the commands (Table 2.2's 8..12, 0.05 inside it)
    mach_command_range: tuple[float, float] = (8.05, 11.95)
    #: floor: Table 2.2's lowest altitude, 1,000 ft above it [m]
    floor_altitude_m: float = 86_000.0 * FT
    #: on/off of the altitude protection (ceiling and floor)
    altitude_protection: bool = True
    #: longest Heun substep of :meth:`CommandGovernor.advance` [s]
    substep_s: float = 0.01
    #: start deadbands: a measured Mach / flight-path angle this close to the command at the
    #: start is taken as on it (the noise and bias of a measurement are no step to shape)
    start_deadband_mach: float = 0.01
    start_deadband_gamma_rad: float = 0.1 * DEG
    #: gain k_a of the altitude track [1/s]; 0: off (the thesis's flight-path command alone)
    altitude_hold_gain_1_s: float = 0.01
    #: largest flight-path correction of the altitude track [rad]
    altitude_hold_limit_rad: float = 0.2 * DEG

    def __post_init__(self):
        for name in ("gamma_rate_limit_rad_s", "gamma_accel_limit_rad_s2", "mach_rate_limit_1_s",
                     "mach_accel_limit_1_s2", "position_gain_1_s", "rate_gain_1_s",
                     "altitude_gain_1_s", "altitude_decel_m_s2", "substep_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"governor {name}={v!r} is not allowed: must be finite and > 0")
        for name in ("altitude_hold_gain_1_s", "altitude_hold_limit_rad", "start_deadband_mach",
                     "start_deadband_gamma_rad"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"governor {name}={v!r} is not allowed: must be finite and >= 0")
        lo, hi = self.mach_command_range
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"governor mach_command_range={self.mach_command_range!r} is not "
                             "allowed: needs finite lo < hi")


DEFAULT_GOVERNOR = GovernorSettings()
_MLIM = int(GovernorFlag.MACH_COMMAND_LIMITED)
_CEIL = int(GovernorFlag.CEILING_ACTIVE)
_FLOOR = int(GovernorFlag.FLOOR_ACTIVE)
_GRATE = int(GovernorFlag.GAMMA_RATE_LIMITED)
_MRATE = int(GovernorFlag.MACH_RATE_LIMITED)


class CommandGovernor:
    """The command shaping of the module docstring.

    State ``s = [M_s, M_s_dot, gamma_s, gamma_s_dot, h_r]`` (the shaped references, their
    rates, and the altitude track).

    Parameters
    ----------
    settings : GovernorSettings
    ceiling_m : callable ``mach -> altitude_m`` or None
        The ceiling h_c(M); None: no ceiling (the floor still acts when protection is on).
    """

    def __init__(self, settings: GovernorSettings = DEFAULT_GOVERNOR,
                 ceiling_m: Callable[[float], float] | None = None):
        self.settings = settings
        self.ceiling_m = ceiling_m
        s = settings
        self._g = (s.position_gain_1_s, s.rate_gain_1_s, s.gamma_rate_limit_rad_s,
                   s.gamma_accel_limit_rad_s2, s.mach_rate_limit_1_s, s.mach_accel_limit_1_s2,
                   s.altitude_gain_1_s)

    @property
    def kernel_constants(self) -> tuple[float, ...]:
        """The governor's constants as its kernels read them (gains and limits, 7 floats)."""
        return self._g

    @staticmethod
    def initial_state(mach_ref: float, gamma_ref: float, altitude_m: float) -> list[float]:
        """The filter at rest on the given references, the track at the altitude.

        Parameters
        ----------
        mach_ref : float
            Mach reference [-].
        gamma_ref : float
            Flight-path angle reference [rad].
        altitude_m : float
            Geometric altitude [m].

        Returns
        -------
        list of float
            ``[M_s, 0, gamma_s, 0, h_r]``.
        """
        return [float(mach_ref), 0.0, float(gamma_ref), 0.0, float(altitude_m)]

    def gamma_for_law(self, state, altitude_m: float, velocity_m_s: float) -> float:
        """The flight-path reference the law tracks: ``gamma_s`` plus the altitude track's
        correction (step 4).

        Parameters
        ----------
        state : sequence of float
            The governor state ``[M_s, M_s_dot, gamma_s, gamma_s_dot, h_r]`` ([-], [1/s], [rad],
            [rad/s], [m]).
        altitude_m : float
            Measured geometric altitude [m].
        velocity_m_s : float
            Airspeed [m/s], > 0.

        Returns
        -------
        float
            The flight-path angle reference [rad].
        """
        return governor_gamma_for_law(self.settings.altitude_hold_gain_1_s,
                                      self.settings.altitude_hold_limit_rad, state[2], state[4],
                                      altitude_m, velocity_m_s)

    def targets(self, mach_ref: float, gamma_ref: float, mach: float, altitude_m: float,
                velocity_m_s: float) -> tuple[float, float, int, float]:
        """The limited commands ``(M_c, gamma_c, flags, ceiling_m)`` (steps 1 and 2).

        Parameters
        ----------
        mach_ref : float
            Mach reference [-].
        gamma_ref : float
            Flight-path angle reference [rad].
        mach : float
            Measured Mach number [-] (the ceiling is looked up there).
        altitude_m : float
            Measured geometric altitude [m].
        velocity_m_s : float
            Airspeed [m/s], > 0.

        Returns
        -------
        tuple
            ``(M_c [-], gamma_c [rad], flags (int), ceiling [m], inf without one)``.

        Raises
        ------
        EnvelopeError
            From the ceiling lookup, for a Mach outside its table.
        """
        s = self.settings
        has_ceiling = s.altitude_protection and self.ceiling_m is not None
        ceiling = self.ceiling_m(mach) if has_ceiling else math.inf
        mc, gc, flags = governor_limit_commands(
            s.mach_command_range[0], s.mach_command_range[1], s.altitude_protection, has_ceiling,
            ceiling, s.floor_altitude_m, self._g[6], s.altitude_decel_m_s2, mach_ref, gamma_ref,
            altitude_m, velocity_m_s)
        return mc, gc, flags, ceiling

    def _climb_rate_limit(self, dh: float) -> float:
        """hdot_max(dh) [m/s] towards a limit dh away (negative: beyond it)."""
        return climb_rate_limit(self._g[6], self.settings.altitude_decel_m_s2, dh)

    def derivatives(self, state, mach_c: float, gamma_c: float, velocity_m_s: float
                    ) -> tuple[list[float], int]:
        """``(s_dot, rate flags)`` for the limited commands (steps 3 and 4).

        Parameters
        ----------
        state : sequence of float
            The governor state ``[M_s, M_s_dot, gamma_s, gamma_s_dot, h_r]`` ([-], [1/s], [rad],
            [rad/s], [m]).
        mach_c : float
            Limited Mach command [-].
        gamma_c : float
            Limited flight-path angle command [rad].
        velocity_m_s : float
            Airspeed [m/s].

        Returns
        -------
        tuple
            The five state derivatives and the rate flags (int).
        """
        d0, d1, d2, d3, d4, fl = governor_rates(self._g, state[0], state[1], state[2], state[3],
                                                state[4], mach_c, gamma_c, velocity_m_s)
        return [d0, d1, d2, d3, d4], fl

    def at_rest(self, state, mach_c: float, gamma_c: float) -> bool:
        """The filter sits on its targets (only the track moves, at a constant rate).

        Parameters
        ----------
        state : sequence of float
            The governor state ``[M_s, M_s_dot, gamma_s, gamma_s_dot, h_r]`` ([-], [1/s], [rad],
            [rad/s], [m]).
        mach_c : float
            Limited Mach command [-].
        gamma_c : float
            Limited flight-path angle command [rad].

        Returns
        -------
        bool
            True at rest.
        """
        return (state[0] == mach_c and state[2] == gamma_c and state[1] == 0.0
                and state[3] == 0.0)

    def advance(self, state, mach_c: float, gamma_c: float, h_s: float, velocity_m_s: float
                ) -> tuple[list[float], int]:
        """``(state after h_s, rate flags at its end)`` with the limited commands and the speed
        held (Heun substeps of at most ``substep_s``).

        Parameters
        ----------
        state : sequence of float
            The governor state ``[M_s, M_s_dot, gamma_s, gamma_s_dot, h_r]`` ([-], [1/s], [rad],
            [rad/s], [m]).
        mach_c : float
            Limited Mach command [-].
        gamma_c : float
            Limited flight-path angle command [rad].
        h_s : float
            Interval [s] (nothing happens for h_s <= 0).
        velocity_m_s : float
            Airspeed [m/s].

        Returns
        -------
        tuple
            The state after ``h_s`` (list of 5 floats) and the rate flags (int).
        """
        s0, s1, s2, s3, s4, fl = governor_advance(self._g, self.settings.substep_s, state[0],
                                                  state[1], state[2], state[3], state[4], mach_c,
                                                  gamma_c, h_s, velocity_m_s)
        return [s0, s1, s2, s3, s4], fl


# ----------------------------------------------------------------------------------------
# Scalar functions (one source: called by the class above in plain Python, compiled into the
# limit-aware controller's kernel, hsv_components.jit).  ``g`` is CommandGovernor._g:
# (k_p, k_v, gamma rate, gamma accel, Mach rate, Mach accel, k_h).
# ----------------------------------------------------------------------------------------
def governor_gamma_for_law(hold_gain_1_s, hold_limit_rad, gamma_s, h_r, altitude_m, velocity_m_s):
    """``gamma_s`` plus the altitude track's correction, limited (step 4).

    Parameters
    ----------
    hold_gain_1_s : float
        Altitude-hold gain [1/s] (0: no correction).
    hold_limit_rad : float
        Largest correction [rad].
    gamma_s : float
        Shaped flight-path angle [rad].
    h_r : float
        Altitude track [m].
    altitude_m : float
        Measured geometric altitude [m].
    velocity_m_s : float
        Airspeed [m/s], > 0.

    Returns
    -------
    float
        gamma_s + clip(k (h_r - h) / V, -limit, limit) [rad].
    """
    if hold_gain_1_s == 0.0:
        return gamma_s
    corr = hold_gain_1_s * (h_r - altitude_m) / velocity_m_s
    if corr > hold_limit_rad:
        corr = hold_limit_rad
    elif corr < -hold_limit_rad:
        corr = -hold_limit_rad
    return gamma_s + corr


def climb_rate_limit(kh, decel_m_s2, dh):
    """hdot_max(dh) [m/s] towards a limit dh away (negative: beyond it).

    Parameters
    ----------
    kh : float
        Altitude gain [1/s].
    decel_m_s2 : float
        Vertical deceleration available [m/s^2].
    dh : float
        Distance to the limit [m].

    Returns
    -------
    float
        min(kh dh, sqrt(2 decel dh)) [m/s] for dh > 0, kh dh otherwise.
    """
    lin = kh * dh
    if dh <= 0.0:
        return lin
    root = math.sqrt(2.0 * decel_m_s2 * dh)
    return lin if lin < root else root


def governor_limit_commands(mach_lo, mach_hi, protection, has_ceiling, ceiling_m, floor_m, kh,
                            decel_m_s2, mach_ref, gamma_ref, altitude_m, velocity_m_s):
    """Steps 1 and 2: ``(M_c, gamma_c, flags)`` with the ceiling ``ceiling_m`` at the measured
    Mach (used when ``protection`` and ``has_ceiling``).

    Parameters
    ----------
    mach_lo, mach_hi : float
        Mach command range [-].
    protection : bool
        Whether the ceiling and floor protection acts.
    has_ceiling : bool
        Whether there is a ceiling.
    ceiling_m : float
        The ceiling at the measured Mach [m].
    floor_m : float
        The floor altitude [m].
    kh : float
        Altitude gain [1/s].
    decel_m_s2 : float
        Vertical deceleration available [m/s^2].
    mach_ref : float
        Mach reference [-].
    gamma_ref : float
        Flight-path angle reference [rad].
    altitude_m : float
        Measured geometric altitude [m].
    velocity_m_s : float
        Airspeed [m/s], > 0.

    Returns
    -------
    mach_c : float
        The limited Mach command [-].
    gamma_c : float
        The limited flight-path angle command [rad].
    flags : int
        :class:`GovernorFlag` bits (Mach limited, ceiling, floor).
    """
    flags = 0
    mc = mach_ref
    if mc > mach_hi:
        mc, flags = mach_hi, flags | _MLIM
    elif mc < mach_lo:
        mc, flags = mach_lo, flags | _MLIM
    gc = gamma_ref
    if protection:
        if has_ceiling:
            gmax = climb_rate_limit(kh, decel_m_s2, ceiling_m - altitude_m) / velocity_m_s
            if gc > gmax:
                gc, flags = gmax, flags | _CEIL
        gmin = -climb_rate_limit(kh, decel_m_s2, altitude_m - floor_m) / velocity_m_s
        if gc < gmin:
            gc, flags = gmin, flags | _FLOOR
    return mc, gc, flags


def governor_filter(g, r, rd, c, rate, accel):
    """One rate- and acceleration-limited second-order filter step of a command (kernel code;
    ``g``: :attr:`CommandGovernor.kernel_constants`); returns the filtered derivative and
    whether a limit acted.

    Parameters
    ----------
    g : sequence of float
        :attr:`CommandGovernor.kernel_constants`: position gain [1/s], rate gain [1/s], gamma
        rate [rad/s] and acceleration [rad/s^2] limits, Mach rate [1/s] and acceleration
        [1/s^2] limits, altitude gain [1/s].
    r : float
        Filtered command.
    rd : float
        Its rate.
    c : float
        The command.
    rate : float
        Rate limit (units of ``c`` per s).
    accel : float
        Acceleration limit (units of ``c`` per s^2).

    Returns
    -------
    accel : float
        The filtered command's second derivative.
    limited : bool
        True if the rate limit acted.
    """
    kp, kv = g[0], g[1]
    v = kp * (c - r)
    limited = False
    if v > rate:
        v, limited = rate, True
    elif v < -rate:
        v, limited = -rate, True
    a = kv * (v - rd)
    if a > accel:
        a = accel
    elif a < -accel:
        a = -accel
    return a, limited


def governor_rates(g, s0, s1, s2, s3, s4, mach_c, gamma_c, velocity_m_s):
    """The filter's and the track's derivatives and the rate flags (steps 3 and 4):
    ``(s0_dot, .., s4_dot, flags)``.

    Parameters
    ----------
    g : sequence of float
        :attr:`CommandGovernor.kernel_constants`: position gain [1/s], rate gain [1/s], gamma
        rate [rad/s] and acceleration [rad/s^2] limits, Mach rate [1/s] and acceleration
        [1/s^2] limits, altitude gain [1/s].
    s0, s1, s2, s3, s4 : float
        The governor state: shaped Mach M_s [-], its rate [1/s], shaped flight-path angle
        gamma_s [rad], its rate [rad/s], altitude track h_r [m].
    mach_c : float
        Mach command [-].
    gamma_c : float
        Flight-path angle command [rad].
    velocity_m_s : float
        Airspeed [m/s].

    Returns
    -------
    tuple
        The five state derivatives and the rate flags (int, :class:`GovernorFlag` bits).
    """
    am, lm = governor_filter(g, s0, s1, mach_c, g[4], g[5])
    ag, lg = governor_filter(g, s2, s3, gamma_c, g[2], g[3])
    return s1, am, s3, ag, velocity_m_s * math.sin(s2), (_MRATE if lm else 0) | (_GRATE if lg else 0)


def governor_advance(g, substep_s, s0, s1, s2, s3, s4, mach_c, gamma_c, h_s, velocity_m_s):
    """:meth:`CommandGovernor.advance` on scalars: ``(s0, .., s4, rate flags)``.

    Parameters
    ----------
    g : sequence of float
        :attr:`CommandGovernor.kernel_constants`: position gain [1/s], rate gain [1/s], gamma
        rate [rad/s] and acceleration [rad/s^2] limits, Mach rate [1/s] and acceleration
        [1/s^2] limits, altitude gain [1/s].
    substep_s : float
        Largest internal (Heun) step [s].
    s0, s1, s2, s3, s4 : float
        The governor state: shaped Mach M_s [-], its rate [1/s], shaped flight-path angle
        gamma_s [rad], its rate [rad/s], altitude track h_r [m].
    mach_c : float
        Mach command [-].
    gamma_c : float
        Flight-path angle command [rad].
    h_s : float
        Interval [s] (nothing is done for h_s <= 0).
    velocity_m_s : float
        Airspeed [m/s], held over the interval.

    Returns
    -------
    tuple
        The five states after ``h_s`` and the rate flags at the end (int).
    """
    if not h_s > 0.0:
        return s0, s1, s2, s3, s4, 0
    if s0 == mach_c and s2 == gamma_c and s1 == 0.0 and s3 == 0.0:  # at rest
        s4 += h_s * velocity_m_s * math.sin(s2)  # exact: gamma_s constant
        return s0, s1, s2, s3, s4, 0
    n = max(1, int(math.ceil(h_s / substep_s - 1e-9)))
    dt = h_s / n
    v = velocity_m_s
    for _ in range(n):
        a0, a1, a2, a3, a4, _f = governor_rates(g, s0, s1, s2, s3, s4, mach_c, gamma_c, v)
        b0, b1, b2, b3, b4, _f = governor_rates(g, s0 + dt * a0, s1 + dt * a1, s2 + dt * a2,
                                                s3 + dt * a3, s4 + dt * a4, mach_c, gamma_c, v)
        h2 = 0.5 * dt
        s0 = s0 + h2 * (a0 + b0)
        s1 = s1 + h2 * (a1 + b1)
        s2 = s2 + h2 * (a2 + b2)
        s3 = s3 + h2 * (a3 + b3)
        s4 = s4 + h2 * (a4 + b4)
    # land exactly on a reached target (no endless creep of the last ulp)
    if abs(s0 - mach_c) < 1e-12 and abs(s1) < 1e-12:
        s0, s1 = mach_c, 0.0
    if abs(s2 - gamma_c) < 1e-14 and abs(s3) < 1e-14:
        s2, s3 = gamma_c, 0.0
    return s0, s1, s2, s3, s4, governor_rates(g, s0, s1, s2, s3, s4, mach_c, gamma_c, v)[5]
