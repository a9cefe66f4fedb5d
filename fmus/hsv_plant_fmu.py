"""FMU ``HsvTruthModelPlant``: the truth-model plant (thesis Section 2.1, Eq. 2.1--2.6).

A thin adapter (STYLE G6) around :class:`hsv_components.physics.truth_model.TruthModel`; the
interface and the adapter logic are shared with the CDM plant
(:mod:`hsv_fmu_support.plant`).

Inputs (held over each doStep, zero-order hold)
    ``elevator_rad`` [rad], ``fuel_air_ratio`` [-]
Outputs (at the end of the last step; no direct feedthrough but for the coupling errors)
    the 11 states ``velocity_m_s`` [m/s], ``alpha_rad`` [rad], ``pitch_rate_rad_s`` [rad/s],
    ``altitude_m`` [m], ``pitch_angle_rad`` [rad], ``eta{1,2,3}_m`` [m],
    ``eta{1,2,3}_dot_m_s`` [m/s]; ``mach`` [-], ``flight_path_angle_rad`` [rad],
    ``dynamic_pressure_Pa`` [Pa], ``thrust_N_m``, ``lift_N_m``, ``drag_N_m`` [N/m],
    ``pitch_moment_N_m_m`` [N m/m], ``choking_ratio`` [-] (combustor Tt3/Tt*, < 1),
    ``in_envelope`` (Boolean), ``stop_code`` (Integer), ``stop_reason`` (String),
    ``trim_elevator_rad`` [rad], ``trim_fuel_air_ratio`` [-], ``derivative_evaluations``
    (Integer); ``coupling_error_<name>`` for velocity_m_s, alpha_rad, pitch_rate_rad_s,
    altitude_m, pitch_angle_rad, mach, flight_path_angle_rad: the local error of holding the
    inputs over the last doStep, given the inputs now set (direct feedthrough;
    :mod:`hsv_fmu_support.plant`)
Parameters
    ``init_mode`` (0 trim, 1 explicit state), ``init_mach`` [-], ``init_altitude_m`` [m],
    ``init_flight_path_angle_rad`` [rad], ``init_<state>``, ``vehicle_parameters_json``,
    ``flexible``, ``internal_step_max_s`` [s]; the dispersion multipliers ``lift_multiplier``,
    ``drag_multiplier``, ``pitch_moment_multiplier``, ``thrust_multiplier``,
    ``combustion_efficiency_multiplier``, ``mass_multiplier``, ``pitch_inertia_multiplier``
    [-] (nominal 1, applied on top of ``vehicle_parameters_json``; the trim of init_mode 0 is
    that of the dispersed model)
Equations
    x_dot = f(x, u) of :meth:`TruthModel.derivatives` (Eq. 2.1--2.6), integrated over each
    communication step h with u held by ``TruthModel.advance``: ceil(h / internal_step_max_s)
    equal classical RK4 steps, landing exactly on t + h (``integrator = 0``); or, with
    ``integrator = 1`` (the default), by ``TruthModel.advance_adaptive``: Dormand-Prince 5(4)
    steps under error control (``integrator = 2``: Tsitouras 5(4), same control), at the
    tolerance of fmi2SetupExperiment or else ``integrator_rtol`` (default 1e-6), landing
    exactly on t + h, the step-size memory part of the FMU state.  A step that leaves the
    envelope (Table 2.2), the input limits (Table 2.1) or a flow regime is refused:
    fmi2Discard, the state of the last successful step kept, ``stop_code``/``stop_reason`` set
    and logged.
"""
from __future__ import annotations

import numpy as np

from hsv_fmu_support.plant import PlantSlave, plant_variables
from hsv_fmu_support.table import INPUTS, PARAMETERS, real


#: the truth model's trim inputs (elevator_rad, fuel_air_ratio) at the default initial condition
#: (M 8.89, 104,007 ft, level; hsv_components.operating_points.trim.trim): the inputs' start
#: values, so that the plant alone holds its trim.  Solved on an AMD EPYC; the solver's LAPACK
#: kernel is chosen by CPU, so another machine solves it a few ULP away (a test checks 16 ULP).
TRIM_INPUTS_AT_DEFAULT = (0.18596932466798996, 0.7482571337180587)


class HsvTruthModelPlant(PlantSlave):
    """Truth-model plant FMU (see the module docstring)."""

    description = ("hsv-cosim truth-model plant: flexible Bolender-Doman class hypersonic vehicle,"
                   " thesis Eq. 2.1-2.6; each doStep takes ceil(h/internal_step_max_s) RK4 substeps"
                   " with the inputs held and lands exactly on t+h; leaving the envelope gives"
                   " fmi2Discard with the state kept")
    VARIABLES = plant_variables("truth model", real(
        "choking_ratio", "output", "combustor thermal-choking ratio Tt3/Tt* [-] (the step is"
        " refused at 1, stop_code 3), with the inputs held over the last doStep", min=0.0, max=1.0,
        initial_depends_on=(PARAMETERS, INPUTS)), input_start=TRIM_INPUTS_AT_DEFAULT)

    def build_model(self, params):
        from hsv_components.physics.truth_model import TruthModel
        return TruthModel(params)

    def trim_condition(self, mach, altitude_m, gamma_rad):
        from hsv_components.operating_points.trim import trim
        tr = trim(self._model, mach=mach, altitude_m=altitude_m, gamma_rad=gamma_rad)
        return tr.state, tr.input

    def advance(self, x, u, h_s) -> np.ndarray:
        return self._model.advance(x, u, h_s, self.internal_step_max_s)

    def advance_adaptive(self, x, u, h_s, rtol, h_try_s, pair):
        x_new, h_next, (_, _, evaluations) = self._model.advance_adaptive(x, u, h_s, rtol=rtol, h_try_s=h_try_s,
                                                                          pair=pair)
        return x_new, h_next, evaluations

    def derivative(self, x, u):
        return self._model.derivatives(0.0, x, u)

    def hold_error(self, x, u_held, u_now, h_s):
        return self._model.hold_error(x, u_held, u_now, h_s)

    def evaluate(self, x, u):
        ld = self._model.loads(x, u)
        return (ld.mach, ld.dynamic_pressure_Pa, ld.thrust_N_m, ld.lift_N_m, ld.drag_N_m,
                ld.pitch_moment_N_m_m, ld.choking_ratio)
