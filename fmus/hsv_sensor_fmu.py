"""FMU ``HsvSensor``: the sensors between plant and controller -- bias, seeded white noise, lag.

A thin adapter (STYLE G6) around :class:`hsv_components.control.sensor.SensorModel`.  One channel per
measured quantity (:data:`hsv_components.control.sensor.CHANNELS`: the plant's ``mach``,
``flight_path_angle_rad``, ``alpha_rad``, ``pitch_rate_rad_s``, ``altitude_m``,
``velocity_m_s``, ``pitch_angle_rad``, ``eta1_m``..``eta3_m`` and the actuator's
``fuel_air_ratio``: every measured input of the IMC and LQR controllers).  Per channel

    measured(t) = y(t) + bias + noise_std * z(k(t)),    lag_time_constant_s * y' = true - y,

the lag integrated exactly over each doStep with the true value held (y = true when the time
constant is 0), z(k) a standard normal that is a function of (``noise_seed``, channel, k) only,
held on [k T, (k + 1) T), T = ``noise_sample_interval_s``, time from t = 0 s (counter-based
Philox, see :mod:`hsv_components.control.sensor`): the outputs are a function of time and of the lag
state only, never of how the master slices time, of retaken steps or of state restores.  The
noise's two-sided PSD is sigma^2 T (sigma = sqrt(PSD / T)).  All parameters 0 = a pass-through.

Inputs (held over each doStep)
    the true values, with the plant's names: ``mach`` [-], ``flight_path_angle_rad`` [rad],
    ``alpha_rad`` [rad], ``pitch_rate_rad_s`` [rad/s], ``altitude_m`` [m], ``velocity_m_s``
    [m/s], ``pitch_angle_rad`` [rad], ``eta1_m``, ``eta2_m``, ``eta3_m`` [m],
    ``fuel_air_ratio`` [-]; non-finite values are an error.
Outputs (after a doStep from t over h: the measurement at t + h)
    ``<base>_meas<unit>``, the unit suffix kept last so a connection's two ends match:
    ``mach_meas``, ``flight_path_angle_meas_rad``, ``alpha_meas_rad``,
    ``pitch_rate_meas_rad_s``, ``altitude_meas_m``, ``velocity_meas_m_s``,
    ``pitch_angle_meas_rad``, ``eta1_meas_m``..``eta3_meas_m``, ``fuel_air_ratio_meas``.
    Each declares a direct dependency on its own input (as the controller FMUs do): it is
    computed in doStep from the input held over the step (with no lag it *is* that input plus
    bias and noise), so a Gauss--Seidel master steps the sensor after the plant -- whatever the
    order of the components in the scenario -- and the controller after the sensor
    (plant -> sensor -> controller -> actuator -> plant is cut at the plant or the actuator, which
    have no feedthrough).  Setting an input changes the outputs only at the next doStep.
Parameters (fixed)
    ``<base>_bias<unit>`` (additive constant, any finite value), ``<base>_noise_std<unit>``
    (>= 0), ``<base>_lag_time_constant_s`` (>= 0; 0 = no lag), for every channel (e.g.
    ``alpha_bias_rad``, ``alpha_noise_std_rad``, ``alpha_lag_time_constant_s``, ``mach_bias``);
    ``noise_seed`` (Integer, default 0), ``noise_sample_interval_s`` (> 0, default 0.01 s).
Initialization
    the lag states start at the inputs' values at initialization (a trimmed loop starts without
    a transient); the outputs at the start time are those values + bias + noise(t0).
"""
from __future__ import annotations

from operator import attrgetter

from hsv_components.control.sensor import (CHANNELS, DEFAULT_NOISE_SAMPLE_INTERVAL_S, ChannelErrors,
                                           SensorModel, SensorParameters)
from hsv_fmu_support.plant import DEFAULT_INIT_ALTITUDE_M, DEFAULT_INIT_MACH
from hsv_fmu_support.slave import HsvSlave
from hsv_fmu_support.table import PARAMETERS, integer, real

#: (true value, measured output, bias, noise std, lag time constant) names per channel
NAMES = tuple((b + u, f"{b}_meas{u}", f"{b}_bias{u}", f"{b}_noise_std{u}", f"{b}_lag_time_constant_s")
              for b, u in CHANNELS)
_UNIT_WORDS = {"": "[-]", "_rad": "[rad]", "_rad_s": "[rad/s]", "_m": "[m]", "_m_s": "[m/s]"}
#: start values of the true-value inputs (used only when an input is not connected)
_START = {"mach": DEFAULT_INIT_MACH, "alpha_rad": 0.035, "altitude_m": DEFAULT_INIT_ALTITUDE_M,
          "velocity_m_s": 2700.0, "pitch_angle_rad": 0.035, "fuel_air_ratio": 0.5}


def _table():
    inputs, outputs, params = [], [], []
    for (base, unit), (true, meas, bias, std, tau) in zip(CHANNELS, NAMES):
        words = _UNIT_WORDS[unit]
        inputs.append(real(true, "input", f"true {base.replace('_', ' ')} {words}",
                           start=_START.get(true, 0.0)))
        outputs.append(real(meas, "output", f"measured {base.replace('_', ' ')} {words}: lagged"
                            f" {true} + {bias} + noise", depends_on=(true,),
                            initial_depends_on=(true, PARAMETERS)))
        params += [
            real(bias, "parameter", f"bias of the {base.replace('_', ' ')} measurement {words}"
                 " (additive constant)", start=0.0),
            real(std, "parameter", f"standard deviation of the {base.replace('_', ' ')} noise"
                 f" {words}, >= 0 (two-sided PSD = std^2 * noise_sample_interval_s)", start=0.0,
                 min=0.0),
            real(tau, "parameter", f"time constant of the first-order lag of the"
                 f" {base.replace('_', ' ')} measurement [s], >= 0; 0 = no lag", start=0.0, min=0.0),
        ]
    params += [
        integer("noise_seed", "parameter", "seed of the noise (the Philox key); the same seed gives"
                " the same noise sequence", start=0),
        real("noise_sample_interval_s", "parameter", "hold time T of the noise samples [s], > 0;"
             " sample k holds on [k T, (k + 1) T)", start=DEFAULT_NOISE_SAMPLE_INTERVAL_S,
             min=1e-6),  # the declared range excludes the 0 the sensor refuses
    ]
    return tuple(inputs + outputs + params)


class HsvSensor(HsvSlave):
    """Sensor FMU (see the module docstring)."""

    description = ("hsv-cosim sensors of the measured states: bias, seeded band-limited white noise"
                   " (counter-based, a function of time only) and an exact first-order lag per"
                   " channel; all zero = pass-through")
    VARIABLES = _table()
    STATE_ATTRIBUTES = ("_lag_state",)

    _true_values = attrgetter(*(n[0] for n in NAMES))

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._model: SensorModel | None = None
        self._lag_state: list[float] = []
        self._built_with: tuple = ()

    def _build(self) -> None:
        channels = {}
        for true, _, bias, std, tau in NAMES:
            errors = ChannelErrors(getattr(self, bias), getattr(self, std), getattr(self, tau))
            try:
                errors.check(true)
            except ValueError as exc:  # name the FMU parameters, not the library's fields
                raise ValueError(f"{self.instance_name}: {exc} (parameters {bias}={errors.bias!r},"
                                 f" {std}={errors.noise_std!r},"
                                 f" {tau}={errors.lag_time_constant_s!r})") from None
            channels[true] = errors
        try:
            params = SensorParameters(channels, int(self.noise_seed), self.noise_sample_interval_s)
        except ValueError as exc:
            raise ValueError(f"{self.instance_name}: {exc}") from None
        self._model = SensorModel(params)
        self._built_with = self._settings()

    def _publish(self, t_s: float) -> None:
        for (_, meas, _, _, _), value in zip(NAMES, self._model.measure(self._lag_state, t_s)):
            setattr(self, meas, value)

    def _inputs(self) -> tuple[float, ...]:
        return self._true_values(self)

    def initialize(self) -> None:
        self._build()
        try:
            self._lag_state = self._model.initial_state(self._inputs())
        except ValueError as exc:
            raise ValueError(f"{self.instance_name} at initialization: {exc}") from None
        self._publish(self.time_s)

    def step(self, current_time: float, step_size: float) -> bool:
        try:
            self._lag_state = self._model.advance(self._lag_state, self._inputs(), step_size)
        except ValueError as exc:
            raise ValueError(f"{self.instance_name} in the doStep from t={current_time!r} s: {exc}") from None
        self._publish(current_time + step_size)
        return True

    def _settings(self) -> tuple:
        return (tuple(getattr(self, n) for names in NAMES for n in names[2:]), int(self.noise_seed),
                self.noise_sample_interval_s)

    def on_state_restored(self) -> None:
        # rebuild only if the restored parameters differ from those the model was built with
        # (a variable-step master restores the state at every communication step)
        if not self._init_pending and (self._model is None or self._built_with != self._settings()):
            self._build()
