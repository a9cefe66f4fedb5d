"""FMU ``HsvLqrController``: the LQR baseline controller of thesis Chapter 3 (Eq. 3.1--3.17).

A thin adapter (STYLE G6) around :mod:`hsv_components.control.lqr`.  At initialization the
law is designed from the parameters (:func:`~hsv_components.control.lqr.design_lqr` at the
truth-model trim of (``design_mach``, ``design_altitude_m``, ``design_flight_path_angle_rad``),
thesis Table 3.1 by default), or read from ``controller_json`` (a
:meth:`LqrController.to_dict` record, no design).  The law is evaluated from the inputs present
at each doStep (direct feedthrough: the outputs declare their dependency on the inputs), as in
the IMC controller FMU.

Law (per doStep from t over h, inputs held)
    xi(t + h) = xi(t) + h (r - z)     (:meth:`LqrController.advance_integrator`, exact for held
    inputs; z = (V, alpha) or (V, gamma = theta - alpha), r = the references), then
    u = u_trim - K [x_d - x_d,trim; x_act - u_trim; xi(t + h)]   (:meth:`LqrController.evaluate`)
    -- the outputs are the law at the current inputs and the current integrator state.  At
    initialization xi = (``init_velocity_error_integral_m``, ``init_angle_error_integral_rad_sec``)
    and u is the law at the inputs set then.
Inputs
    ``velocity_m_s`` [m/s], ``alpha_rad`` [rad], ``pitch_rate_rad_s`` [rad/s], ``altitude_m`` [m],
    ``pitch_angle_rad`` [rad] (the measured rigid states; the law has no gain on the bending
    states, so they are not inputs; ``altitude_m`` is unused by the ``v_gamma`` law, whose design
    plant has no altitude), ``elevator_rad`` [rad], ``fuel_air_ratio`` [-] (the actuator
    positions), ``velocity_ref_m_s`` [m/s], ``alpha_ref_rad`` [rad] (used by ``v_alpha``),
    ``gamma_ref_rad`` [rad] (used by ``v_gamma``).  Start values: the Table 3.1 trim, so an
    unconnected controller at its defaults commands the trim, and a scenario's ``step`` event
    on a reference steps it from the trim.
Outputs
    ``elevator_cmd_rad`` [rad], ``fuel_air_ratio_cmd`` [-]: the raw commands, never clipped
    (``elevator_cmd_beyond_limit`` / ``fuel_air_ratio_cmd_beyond_limit`` say when they are
    outside thesis Table 2.1: the actuator limits them); ``velocity_error_integral_m`` [m],
    ``angle_error_integral_rad_sec`` [rad s]: the integrator states (part of the FMU state, saved
    and restored exactly); ``trim_velocity_m_s``, ``trim_alpha_rad``,
    ``trim_flight_path_angle_rad``, ``trim_elevator_rad``, ``trim_fuel_air_ratio``: the design
    point (no input dependency).  The angle integrator is in rad s: it is named
    ``..._rad_sec`` (``_rad_s`` means rad/s), which declares the FMI unit ``rad.s``.
Parameters
    ``performance_output`` (Integer: 0 = ``"v_alpha"``, thesis Eq. 3.3, default; 1 =
    ``"v_gamma"``), ``design_mach`` [-], ``design_altitude_m`` [m],
    ``design_flight_path_angle_rad`` [rad], ``vehicle_parameters_json`` and ``flexible`` (the
    design model, as for the plant), ``bryson_maxima_json`` (a JSON object of
    :class:`~hsv_components.control.lqr.BrysonMaxima` fields overriding the defaults),
    ``controller_json`` (non-empty: use this law instead of designing one),
    ``init_velocity_error_integral_m`` [m], ``init_angle_error_integral_rad_sec`` [rad s].
"""
from __future__ import annotations

import json

import numpy as np

from hsv_components.control.lqr import (PERFORMANCE_OUTPUTS, TABLE_3_1_ALTITUDE_M,
                                        TABLE_3_1_GAMMA_RAD, TABLE_3_1_MACH, BrysonMaxima,
                                        LqrController, design_lqr)
from hsv_components.state import N_STATES, StateIndex
from hsv_fmu_support.plant import vehicle_parameters
from hsv_fmu_support.slave import HsvSlave
from hsv_fmu_support.table import INPUTS, PARAMETERS, boolean, integer, real, string

_S = StateIndex
_MEASURED = (("velocity_m_s", _S.VELOCITY), ("alpha_rad", _S.ALPHA),
             ("pitch_rate_rad_s", _S.PITCH_RATE), ("altitude_m", _S.ALTITUDE),
             ("pitch_angle_rad", _S.PITCH_ANGLE))
_INPUT_NAMES = tuple(n for n, _ in _MEASURED) + ("elevator_rad", "fuel_air_ratio",
                                                 "velocity_ref_m_s", "alpha_ref_rad",
                                                 "gamma_ref_rad")
_INIT = (PARAMETERS, INPUTS)


#: the truth model's trim at Table 3.1 (hsv_components.operating_points.trim.trim of a default TruthModel at
#: TABLE_3_1_MACH, TABLE_3_1_ALTITUDE_M, TABLE_3_1_GAMMA_RAD): the inputs' start values.  Spelled
#: here so that importing this module solves no trim.  Solved on an AMD EPYC; the solver's LAPACK
#: kernel is chosen by CPU, so another machine solves it a few ULP away (a test checks 16 ULP).
TRIM_STATE_AT_DEFAULT = (2692.1484912448173, 0.03521208722142119, 0.0, TABLE_3_1_ALTITUDE_M,
                         0.03521208722142119, 0.05207439282123504, 0.0, 0.0016388822598030837, 0.0,
                         -0.0007727907767050869, 0.0)
TRIM_INPUTS_AT_DEFAULT = (0.18596932466798996, 0.7482571337180587)
_X0, _U0 = np.array(TRIM_STATE_AT_DEFAULT), np.array(TRIM_INPUTS_AT_DEFAULT)


def _out(name: str, description: str, **kw):
    return real(name, "output", description, depends_on=_INPUT_NAMES, initial_depends_on=_INIT, **kw)


def _design_out(name: str, description: str):
    return real(name, "output", description + " of the design trim (depends on the parameters only)",
                depends_on=(), initial_depends_on=(PARAMETERS,))


def _json_object(text: str, name: str) -> dict:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{name} is not valid JSON ({exc}): {text!r}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{name} must be a JSON object, got {type(data).__name__}: {text!r}")
    return data


class HsvLqrController(HsvSlave):
    """LQR controller FMU (see the module docstring)."""

    description = ("hsv-cosim LQR baseline controller (thesis Chapter 3, Eq. 3.1-3.17): rigid-body"
                   " design on the truth-model linearization with actuators and two integral-error"
                   " states, Bryson weights; direct feedthrough, raw (unclipped) commands")
    VARIABLES = (
        real("velocity_m_s", "input", "measured airspeed V [m/s]", start=_X0[_S.VELOCITY]),
        real("alpha_rad", "input", "measured angle of attack alpha [rad]", start=_X0[_S.ALPHA]),
        real("pitch_rate_rad_s", "input", "measured pitch rate Q [rad/s]", start=_X0[_S.PITCH_RATE]),
        real("altitude_m", "input", "measured altitude h [m] (unused by the v_gamma law)",
             start=_X0[_S.ALTITUDE]),
        real("pitch_angle_rad", "input", "measured pitch angle theta [rad]", start=_X0[_S.PITCH_ANGLE]),
        real("elevator_rad", "input", "elevator position (actuator state) [rad]", start=_U0[0]),
        real("fuel_air_ratio", "input", "fuel-to-air ratio position (actuator state) [-]", start=_U0[1]),
        real("velocity_ref_m_s", "input", "airspeed reference V_r [m/s] (start: the Table 3.1 trim)",
             start=_X0[_S.VELOCITY]),
        real("alpha_ref_rad", "input", "angle-of-attack reference [rad] (performance_output 0,"
             " v_alpha; start: the Table 3.1 trim)", start=_X0[_S.ALPHA]),
        real("gamma_ref_rad", "input", "flight-path-angle reference [rad] (performance_output 1,"
             " v_gamma; start: the Table 3.1 trim, 0)", start=float(_X0[_S.PITCH_ANGLE] - _X0[_S.ALPHA])),
        _out("elevator_cmd_rad", "elevator command u_trim - K x [rad], not clipped"),
        _out("fuel_air_ratio_cmd", "fuel-to-air ratio command u_trim - K x [-], not clipped"),
        boolean("elevator_cmd_beyond_limit", "output", "the elevator command is outside Table 2.1",
                depends_on=_INPUT_NAMES, initial_depends_on=_INIT),
        boolean("fuel_air_ratio_cmd_beyond_limit", "output", "the fuel-to-air ratio command is"
                " outside Table 2.1", depends_on=_INPUT_NAMES, initial_depends_on=_INIT),
        _out("velocity_error_integral_m", "integrator state xi_V = int (V_r - V) dt [m]"),
        _out("angle_error_integral_rad_sec", "integrator state xi_2 = int (alpha_r - alpha) dt"
             " (v_alpha) or int (gamma_r - gamma) dt (v_gamma) [rad s]"),
        _design_out("trim_velocity_m_s", "airspeed [m/s]"),
        _design_out("trim_alpha_rad", "angle of attack [rad]"),
        _design_out("trim_flight_path_angle_rad", "flight-path angle [rad]"),
        _design_out("trim_elevator_rad", "elevator [rad]"),
        _design_out("trim_fuel_air_ratio", "fuel-to-air ratio [-]"),
        integer("performance_output", "parameter", "regulated output z: 0 = (V, alpha), thesis"
                " Eq. 3.3 (default); 1 = (V, gamma)", start=0, min=0, max=1),
        real("design_mach", "parameter", "Mach number of the design trim [-] (Table 3.1: 8.89)",
             start=TABLE_3_1_MACH),
        real("design_altitude_m", "parameter", "altitude of the design trim [m] (Table 3.1:"
             " 104,007 ft)", start=TABLE_3_1_ALTITUDE_M),
        real("design_flight_path_angle_rad", "parameter", "flight-path angle of the design trim"
             " [rad] (Table 3.1: 0)", start=TABLE_3_1_GAMMA_RAD),
        string("vehicle_parameters_json", "parameter", "design model: empty = the calibrated"
               " vehicle parameters; else a JSON object of VehicleParameters fields (SI) that"
               " override them (as the plant's parameter)", start=""),
        boolean("flexible", "parameter", "design model: True flexible (default), False rigid (as"
                " the plant's parameter)", start=True),
        string("bryson_maxima_json", "parameter", "empty: the default Bryson maxima; else a JSON"
               " object of BrysonMaxima fields (SI) that override them", start=""),
        string("controller_json", "parameter", "empty: design the law from the parameters above;"
               " else an LqrController.to_dict() JSON record used as is (no design)", start=""),
        real("init_velocity_error_integral_m", "parameter", "initial integrator state xi_V [m]",
             start=0.0),
        real("init_angle_error_integral_rad_sec", "parameter", "initial integrator state xi_2 [rad s]",
             start=0.0),
    )
    STATE_ATTRIBUTES = ("_law",)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._law: dict = {}
        self._ctrl: LqrController | None = None
        self._x = np.zeros(N_STATES)

    # ---- the law
    def _design(self) -> LqrController:
        text = (self.controller_json or "").strip()
        if text:
            return LqrController.from_dict(_json_object(text, "controller_json"))
        if self.performance_output not in (0, 1):
            raise ValueError(f"{self.instance_name}: performance_output={self.performance_output!r};"
                             " allowed 0 (v_alpha) or 1 (v_gamma)")
        from hsv_components.physics.truth_model import TruthModel
        maxima_text = (self.bryson_maxima_json or "").strip()
        maxima = BrysonMaxima(**_json_object(maxima_text, "bryson_maxima_json")) if maxima_text else None
        model = TruthModel(vehicle_parameters(self.vehicle_parameters_json, self.flexible))
        try:
            design = design_lqr(model, output=PERFORMANCE_OUTPUTS[self.performance_output],
                                maxima=maxima, mach=self.design_mach,
                                altitude_m=self.design_altitude_m,
                                gamma_rad=self.design_flight_path_angle_rad)
        except Exception as exc:
            raise ValueError(f"{self.instance_name}: LQR design at design_mach={self.design_mach!r},"
                             f" design_altitude_m={self.design_altitude_m!r}, design_flight_path_"
                             f"angle_rad={self.design_flight_path_angle_rad!r} failed: {exc}") from exc
        return design.controller()

    def _measured(self) -> np.ndarray:
        x = self._x
        x[:] = 0.0
        for name, i in _MEASURED:
            x[i] = getattr(self, name)
        return x

    def _refs(self) -> tuple[tuple, dict]:
        if self._ctrl.output == "v_alpha":
            return (self.velocity_ref_m_s, self.alpha_ref_rad), {}
        return (self.velocity_ref_m_s,), {"gamma_ref_rad": self.gamma_ref_rad}

    def _evaluate(self, x: np.ndarray) -> None:
        args, kw = self._refs()
        xi = (self.velocity_error_integral_m, self.angle_error_integral_rad_sec)
        cmd = self._ctrl.evaluate(x, (self.elevator_rad, self.fuel_air_ratio), xi, *args, **kw)
        self.elevator_cmd_rad = cmd.elevator_cmd_rad
        self.fuel_air_ratio_cmd = cmd.fuel_air_ratio_cmd
        self.elevator_cmd_beyond_limit = bool(cmd.elevator_beyond_limit)
        self.fuel_air_ratio_cmd_beyond_limit = bool(cmd.fuel_air_ratio_beyond_limit)

    def _write_design(self) -> None:
        c = self._ctrl
        self.trim_velocity_m_s = float(c.trim_state[_S.VELOCITY])
        self.trim_alpha_rad = float(c.trim_state[_S.ALPHA])
        self.trim_flight_path_angle_rad = float(c.trim_state[_S.PITCH_ANGLE] - c.trim_state[_S.ALPHA])
        self.trim_elevator_rad = float(c.trim_input[0])
        self.trim_fuel_air_ratio = float(c.trim_input[1])

    # ---- HsvSlave hooks
    def initialize(self) -> None:
        self._ctrl = self._design()
        self._law = self._ctrl.to_dict()
        self._write_design()
        self.velocity_error_integral_m = float(self.init_velocity_error_integral_m)
        self.angle_error_integral_rad_sec = float(self.init_angle_error_integral_rad_sec)
        self._evaluate(self._measured())

    FEEDTHROUGH = True

    def refresh_outputs(self) -> None:
        """Direct feedthrough: the commands at the current inputs and integrator state."""
        if self._ctrl is not None:
            self._evaluate(self._measured())

    def step(self, current_time: float, step_size: float) -> bool:
        x = self._measured()
        args, kw = self._refs()
        xi = self._ctrl.advance_integrator((self.velocity_error_integral_m,
                                            self.angle_error_integral_rad_sec), x, *args, **kw,
                                           step_s=step_size)
        self.velocity_error_integral_m, self.angle_error_integral_rad_sec = float(xi[0]), float(xi[1])
        self._evaluate(x)
        return True

    def on_state_restored(self) -> None:
        # the law of the restored state (exact: to_dict/from_dict round-trip the floats)
        self._ctrl = LqrController.from_dict(self._law) if self._law else None
