"""FMU ``HsvActuator``: elevator and fuel-to-air-ratio actuators (thesis Eq. 3.6--3.7, Table 2.1).

A thin adapter (STYLE G6) around :mod:`hsv_components.control.actuator`: two first-order channels
x_dot = clip(w (clip(u, x_min, x_max) - x), -r, r), advanced over each communication step in
closed form by :func:`hsv_components.control.actuator.step_exact_values` (exact for any step size, so every
step lands exactly; no substeps).

Inputs (held over each doStep)
    ``elevator_cmd_rad`` [rad], ``fuel_air_ratio_cmd`` [-]: commands; outside the travel they
    are limited to it (a physical saturation, reported by the ``*_position_saturated`` flags)
Outputs (at the end of the last step; no direct feedthrough)
    ``elevator_rad`` [rad], ``fuel_air_ratio`` [-] (positions), ``elevator_rate_rad_s`` [rad/s],
    ``fuel_air_ratio_rate_1_s`` [1/s] (rates at the end of the step, with the held command),
    ``elevator_position_saturated``, ``elevator_rate_limited``,
    ``fuel_air_ratio_position_saturated``, ``fuel_air_ratio_rate_limited`` (Boolean: the
    saturation was active during the last step)
Parameters
    ``elevator_bandwidth_rad_s`` (20), ``fuel_air_ratio_bandwidth_rad_s`` (10) [rad/s] (Eq. 3.7);
    ``elevator_min_rad``/``elevator_max_rad`` (+-15 deg), ``fuel_air_ratio_min``/``_max``
    ([0.1, 1.1]) (Table 2.1); ``elevator_rate_limit_rad_s`` [rad/s] and
    ``fuel_air_ratio_rate_limit_1_s`` [1/s]: **0 means no rate limit** (the thesis's
    Chapter 4 has none; an FMI 2.0 XML start value cannot portably be infinite);
    ``init_elevator_rad``, ``init_fuel_air_ratio``: initial positions (set them to the plant's
    ``trim_elevator_rad``/``trim_fuel_air_ratio`` to start without a transient).
"""
from __future__ import annotations

import math

from hsv_components.control.actuator import (ELEVATOR, FUEL_AIR_RATIO, ActuatorChannel,
                                             channel_derivative, limited_command, step_exact_values)
from hsv_fmu_support.slave import HsvSlave
from hsv_fmu_support.table import INPUTS, PARAMETERS, boolean, real

_DE, _PHI = ELEVATOR, FUEL_AIR_RATIO
_INIT_DEPS = (PARAMETERS, INPUTS)  # rates and flags at t0 use the command set at initialization


class HsvActuator(HsvSlave):
    """Actuator FMU (see the module docstring)."""

    description = ("hsv-cosim actuators: elevator (20 rad/s) and fuel-to-air ratio (10 rad/s)"
                   " first-order lags with position and optional rate limits, thesis Eq. 3.6-3.7"
                   " and Table 2.1; exact closed-form step for any communication step size")
    VARIABLES = (
        real("elevator_cmd_rad", "input", "elevator command [rad]; limited to"
             " [elevator_min_rad, elevator_max_rad] (elevator_position_saturated)", start=0.0),
        real("fuel_air_ratio_cmd", "input", "fuel-to-air ratio command [-]; limited to"
             " [fuel_air_ratio_min, fuel_air_ratio_max] (fuel_air_ratio_position_saturated)",
             start=0.5),
        # no declared min/max: the positions stay inside [elevator_min_rad, elevator_max_rad] and
        # [fuel_air_ratio_min, fuel_air_ratio_max], parameters (Table 2.1 by default) that a
        # model description cannot tie a range to
        real("elevator_rad", "output", "elevator position [rad], inside [elevator_min_rad,"
             " elevator_max_rad]"),
        real("fuel_air_ratio", "output", "fuel-to-air ratio position [-], inside"
             " [fuel_air_ratio_min, fuel_air_ratio_max]"),
        real("elevator_rate_rad_s", "output", "elevator rate [rad/s] at the end of the step with the"
             " held command", initial_depends_on=_INIT_DEPS),
        real("fuel_air_ratio_rate_1_s", "output", "fuel-to-air ratio rate [1/s] at the end of the"
             " step with the held command", initial_depends_on=_INIT_DEPS),
        boolean("elevator_position_saturated", "output", "the elevator command was outside the"
                " travel during the last step (limited to it)", initial_depends_on=_INIT_DEPS),
        boolean("elevator_rate_limited", "output", "the elevator rate limit was active during the"
                " last step", initial_depends_on=_INIT_DEPS),
        boolean("fuel_air_ratio_position_saturated", "output", "the fuel-to-air ratio command was"
                " outside the travel during the last step (limited to it)",
                initial_depends_on=_INIT_DEPS),
        boolean("fuel_air_ratio_rate_limited", "output", "the fuel-to-air ratio rate limit was"
                " active during the last step", initial_depends_on=_INIT_DEPS),
        real("elevator_bandwidth_rad_s", "parameter", "elevator actuator bandwidth w [rad/s], > 0"
             " (Eq. 3.7)", start=_DE.bandwidth_rad_s),
        real("fuel_air_ratio_bandwidth_rad_s", "parameter", "fuel-to-air ratio actuator bandwidth"
             " w [rad/s], > 0 (Eq. 3.7)", start=_PHI.bandwidth_rad_s),
        real("elevator_min_rad", "parameter", "lower end of the elevator travel [rad] (Table 2.1)",
             start=_DE.position_min),
        real("elevator_max_rad", "parameter", "upper end of the elevator travel [rad] (Table 2.1)",
             start=_DE.position_max),
        real("fuel_air_ratio_min", "parameter", "lower end of the fuel-to-air ratio travel [-]"
             " (Table 2.1)", start=_PHI.position_min),
        real("fuel_air_ratio_max", "parameter", "upper end of the fuel-to-air ratio travel [-]"
             " (Table 2.1)", start=_PHI.position_max),
        real("elevator_rate_limit_rad_s", "parameter", "elevator rate limit [rad/s]; 0 = no rate"
             " limit", start=0.0, min=0.0),
        real("fuel_air_ratio_rate_limit_1_s", "parameter", "fuel-to-air ratio rate limit [1/s];"
             " 0 = no rate limit", start=0.0, min=0.0),
        real("init_elevator_rad", "parameter", "initial elevator position [rad], inside the travel",
             start=0.0),
        real("init_fuel_air_ratio", "parameter", "initial fuel-to-air ratio position [-], inside"
             " the travel", start=0.5),
    )
    STATE_ATTRIBUTES = ()  # positions, rates and flags are all outputs; the channels are derived

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._channels: tuple[ActuatorChannel, ActuatorChannel] | None = None

    def _build_channels(self) -> None:
        def rate(value: float, name: str) -> float:
            if value == 0.0 or value == math.inf:
                return math.inf
            if not value > 0.0:
                raise ValueError(f"{self.instance_name}: {name}={value!r} must be >= 0 (0: no limit)")
            return value
        self._channels = (
            ActuatorChannel("elevator_rad", self.elevator_bandwidth_rad_s, self.elevator_min_rad,
                            self.elevator_max_rad,
                            rate(self.elevator_rate_limit_rad_s, "elevator_rate_limit_rad_s")),
            ActuatorChannel("fuel_air_ratio", self.fuel_air_ratio_bandwidth_rad_s,
                            self.fuel_air_ratio_min, self.fuel_air_ratio_max,
                            rate(self.fuel_air_ratio_rate_limit_1_s, "fuel_air_ratio_rate_limit_1_s")))

    def initialize(self) -> None:
        self._build_channels()
        de, phi = self._channels
        for ch, x0, name in ((de, self.init_elevator_rad, "init_elevator_rad"),
                             (phi, self.init_fuel_air_ratio, "init_fuel_air_ratio")):
            if not (ch.position_min <= x0 <= ch.position_max):
                raise ValueError(f"{self.instance_name}: {name}={x0!r} outside the travel"
                                 f" [{ch.position_min!r}, {ch.position_max!r}]")
        self.elevator_rad, self.fuel_air_ratio = self.init_elevator_rad, self.init_fuel_air_ratio
        # rates and flags at t0 from the command set at initialization (no step taken yet)
        self.elevator_rate_rad_s = channel_derivative(de, self.elevator_rad, self.elevator_cmd_rad)
        self.fuel_air_ratio_rate_1_s = channel_derivative(phi, self.fuel_air_ratio,
                                                          self.fuel_air_ratio_cmd)
        self.elevator_position_saturated = limited_command(de, self.elevator_cmd_rad)[1]
        self.fuel_air_ratio_position_saturated = limited_command(phi, self.fuel_air_ratio_cmd)[1]
        self.elevator_rate_limited = abs(self.elevator_rate_rad_s) >= de.rate_limit
        self.fuel_air_ratio_rate_limited = abs(self.fuel_air_ratio_rate_1_s) >= phi.rate_limit

    def step(self, current_time: float, step_size: float) -> bool:
        de, phi = self._channels
        (self.elevator_rad, self.elevator_rate_rad_s, self.elevator_position_saturated,
         self.elevator_rate_limited) = step_exact_values(de, self.elevator_rad, self.elevator_cmd_rad,
                                                         step_size)
        (self.fuel_air_ratio, self.fuel_air_ratio_rate_1_s, self.fuel_air_ratio_position_saturated,
         self.fuel_air_ratio_rate_limited) = step_exact_values(phi, self.fuel_air_ratio,
                                                               self.fuel_air_ratio_cmd, step_size)
        return True

    def on_state_restored(self) -> None:
        if not self._init_pending:
            self._build_channels()
