"""Elevator and fuel-to-air-ratio actuators (thesis Eq. 3.6--3.7, limits of Table 2.1).

Each channel is a first-order lag x_dot = w (u - x) (w = 20 rad/s for the elevator and 10 rad/s
for phi, Eq. 3.7) with two physical saturations that are part of the model, named and reported:

* **position**: the command is limited to the actuator's travel [x_min, x_max] (Table 2.1)
  before it drives the lag, so the position never leaves the travel;
* **rate** (optional, the "control input derivative limiter" of thesis Chapter 5): |x_dot| is
  limited to ``rate_limit`` (inf: none).

x_dot = clip(w (clip(u, x_min, x_max) - x), -r, r).

:func:`step_exact` advances one channel over a step with the command held, in closed form
(linear at the rate limit until the error is r/w, then exponential), so an FMU stepping it is
exact for any step size.  :func:`channel_derivative` is the same law as an ODE right-hand
side (for the monolithic reference simulation).  The flags say which saturation is active.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..thesis import ELEVATOR_LIMITS_RAD, FUEL_AIR_RATIO_LIMITS


@dataclass(frozen=True, slots=True)
class ActuatorChannel:
    """One first-order actuator channel."""

    name: str
    bandwidth_rad_s: float
    position_min: float
    position_max: float
    rate_limit: float = math.inf  # [unit/s], inf: no rate limit

    def __post_init__(self) -> None:
        if not (self.bandwidth_rad_s > 0.0 and math.isfinite(self.bandwidth_rad_s)):
            raise ValueError(f"ActuatorChannel {self.name}: bandwidth_rad_s={self.bandwidth_rad_s!r}"
                             " must be finite and > 0")
        if not (self.position_min < self.position_max):
            raise ValueError(f"ActuatorChannel {self.name}: position range [{self.position_min!r},"
                             f" {self.position_max!r}] needs min < max")
        if not (self.rate_limit > 0.0):
            raise ValueError(f"ActuatorChannel {self.name}: rate_limit={self.rate_limit!r} must be > 0"
                             " (inf for none)")


#: Eq. 3.7 and Table 2.1; the rate limits are off by default (the thesis's Chapter 4 has none).
ELEVATOR = ActuatorChannel("elevator_rad", 20.0, *ELEVATOR_LIMITS_RAD)
FUEL_AIR_RATIO = ActuatorChannel("fuel_air_ratio", 10.0, *FUEL_AIR_RATIO_LIMITS)


@dataclass(frozen=True, slots=True)
class ChannelStep:
    """Result of one exact step."""

    position: float
    rate: float  # x_dot at the end of the step
    position_saturated: bool  # the command was outside the travel during the step
    rate_limited: bool  # the rate limit was active during some part of the step


def limited_command(ch: ActuatorChannel, command: float) -> tuple[float, bool]:
    """The command limited to the travel, and whether it had to be (never NaN: a NaN raises).

    Parameters
    ----------
    ch : ActuatorChannel
        The channel (travel [position_min, position_max], bandwidth [rad/s], rate limit
        [unit/s]).
    command : float
        The command [unit of the channel].

    Returns
    -------
    position : float
        The command clipped to the travel.
    limited : bool
        True if it was outside the travel.

    Raises
    ------
    ValueError
        If the command is NaN.
    """
    if command != command:
        raise ValueError(f"actuator {ch.name}: command is NaN")
    if command > ch.position_max:
        return ch.position_max, True
    if command < ch.position_min:
        return ch.position_min, True
    return command, False


def channel_derivative(ch: ActuatorChannel, position: float, command: float) -> float:
    """x_dot = clip(w (clip(u) - x), -r, r).

    Parameters
    ----------
    ch : ActuatorChannel
        The channel (travel [position_min, position_max], bandwidth [rad/s], rate limit
        [unit/s]).
    position : float
        Current position x [unit].
    command : float
        Command u [unit] (clipped to the travel).

    Returns
    -------
    float
        x_dot [unit/s].

    Raises
    ------
    ValueError
        If the command is NaN.
    """
    target, _ = limited_command(ch, command)
    rate = ch.bandwidth_rad_s * (target - position)
    r = ch.rate_limit
    return r if rate > r else (-r if rate < -r else rate)


def step_exact(ch: ActuatorChannel, position: float, command: float, step_s: float) -> ChannelStep:
    """Advance one channel by ``step_s`` with the command held (closed form, any step size):
    :func:`step_exact_values` as a :class:`ChannelStep`.

    Parameters
    ----------
    ch : ActuatorChannel
        The channel (travel [position_min, position_max], bandwidth [rad/s], rate limit
        [unit/s]).
    position : float
        Position at the start of the step [unit].
    command : float
        The held command [unit] (clipped to the travel).
    step_s : float
        Step [s], >= 0.

    Returns
    -------
    ChannelStep
        Position and rate at the end of the step, whether the command was saturated and
        whether the rate limit acted.

    Raises
    ------
    ValueError
        If ``step_s`` is negative or NaN, or the command is NaN.
    """
    return ChannelStep(*step_exact_values(ch, position, command, step_s))


def step_exact_values(ch: ActuatorChannel, position: float, command: float,
                      step_s: float) -> tuple[float, float, bool, bool]:
    """:func:`step_exact` as a plain tuple (position, rate, position_saturated, rate_limited),
    for the actuator FMU's step: building the frozen :class:`ChannelStep` costs more than the
    step itself (0.9 us against 0.5 us, CPython 3.11).

    Parameters
    ----------
    ch : ActuatorChannel
        The channel.
    position : float
        Position at the start of the step [unit].
    command : float
        The held command [unit] (clipped to the travel).
    step_s : float
        Step [s], >= 0.

    Returns
    -------
    (float, float, bool, bool)
        As the fields of :class:`ChannelStep`.

    Raises
    ------
    ValueError
        If ``step_s`` is negative or NaN, or the command is NaN.
    """
    if not (step_s >= 0.0):
        raise ValueError(f"actuator {ch.name}: step_s={step_s!r} must be >= 0")
    target, sat = limited_command(ch, command)
    w, r = ch.bandwidth_rad_s, ch.rate_limit
    err = target - position
    band = r / w  # |error| below which the lag is linear
    rate_limited = False
    t_lin = 0.0
    if abs(err) > band:
        rate_limited = True
        t_lin = (abs(err) - band) / r
        sgn = 1.0 if err > 0.0 else -1.0
        if step_s <= t_lin:
            x = position + sgn * r * step_s
            return x, sgn * r, sat, True
        position = target - sgn * band
        err = sgn * band
    x = target - err * math.exp(-w * (step_s - t_lin))
    return x, w * (target - x), sat, rate_limited
