"""FMU ``HsvCdmPlant``: the control design model as a plant (thesis Section 2.2).

A thin adapter (STYLE G6) around the CDM fitted to the truth model
(:func:`hsv_components.design_model.cdm_fit.fitted_cdm_model`), with the *same interface* as
``HsvTruthModelPlant`` (:mod:`hsv_fmu_support.plant`), so a scenario can swap the plants.

Inputs (held over each doStep, zero-order hold)
    ``elevator_rad`` [rad], ``fuel_air_ratio`` [-]
Outputs (at the end of the last step; no direct feedthrough but for the coupling errors)
    the 11 states, ``mach`` [-], ``flight_path_angle_rad`` [rad], ``dynamic_pressure_Pa`` [Pa],
    ``thrust_N_m``, ``lift_N_m``, ``drag_N_m`` [N/m] and ``pitch_moment_N_m_m`` [N m/m] of the
    curve fits (Eq. 2.12--2.15), ``in_envelope``, ``stop_code``, ``stop_reason``, ``trim_elevator_rad``, ``trim_fuel_air_ratio``,
    ``derivative_evaluations``, the coupling-error estimates ``coupling_error_<name>``
    (:mod:`hsv_fmu_support.plant`)
Parameters
    as the truth-model plant, without ``choking_ratio``: the CDM has no combustor model, so
    it declares no thermal-choking output (a scenario that records one is refused by name);
    ``vehicle_parameters_json`` and ``flexible`` give the CDM vehicle
    (mass, inertia, modes, atmosphere) through :func:`hsv_components.design_model.cdm_fit.cdm_vehicle`;
    the fitted coefficients are the stored ones.  The dispersion multipliers scale C_L, C_D, C_M,
    C_T (Eq. 2.21--2.24), the mass and the inertia (:func:`hsv_components.design_model.cdm_fit.fitted_cdm_model`);
    ``combustion_efficiency_multiplier`` other than 1 is refused (the CDM has no combustor).
Equations
    Eq. 2.1--2.6 with the CDM forces (:func:`hsv_components.design_model.cdm.cdm_derivatives`), integrated
    over each step h with u held by :func:`hsv_components.design_model.cdm.cdm_advance`
    (ceil(h / internal_step_max_s) RK4 steps landing on t + h); the initial trim is
    :func:`hsv_components.design_model.cdm.trim_cdm` at V = init_mach a(h), inputs within Table 2.1.
    Domain: the CDM formulas themselves raise nothing, so the adapter applies the truth
    model's checks (:meth:`TruthModel.check_input` before the step, :meth:`TruthModel.check_state`
    on the state at its end: Table 2.1 and 2.2); a step that fails them is refused
    (fmi2Discard, state kept).  Unlike the truth model, the substeps are not checked one by one.
"""
from __future__ import annotations

import math

import numpy as np

from hsv_components.errors import OutOfDomainError
from hsv_components.state import StateIndex as S
from hsv_fmu_support.plant import REAL_OUTPUTS_WITHOUT_CHOKING, PlantSlave, plant_variables


#: the CDM's trim inputs (elevator_rad, fuel_air_ratio) at the default initial condition (M 8.89,
#: 104,007 ft, level; hsv_components.design_model.cdm.trim_cdm), bit for bit (a test checks them)
TRIM_INPUTS_AT_DEFAULT = (0.1950596253882765, 0.9532531243417034)


class HsvCdmPlant(PlantSlave):
    """CDM plant FMU (see the module docstring)."""

    description = ("hsv-cosim CDM plant: the control design model fitted to the truth model,"
                   " thesis Section 2.2, same interface as HsvTruthModelPlant; each doStep takes"
                   " ceil(h/internal_step_max_s) RK4 substeps with the inputs held and lands exactly"
                   " on t+h; leaving the envelope gives fmi2Discard with the state kept")
    VARIABLES = plant_variables("control design model", None, input_start=TRIM_INPUTS_AT_DEFAULT)
    REAL_BLOCK = REAL_OUTPUTS_WITHOUT_CHOKING

    def build_model(self, params):
        from hsv_components.design_model.cdm_fit import fitted_cdm_model
        from hsv_components.physics.truth_model import TruthModel
        # the truth model (plain Python, never integrated) only supplies the domain checks
        self._checker = TruthModel(params, jit=False)
        return fitted_cdm_model(params)

    def trim_condition(self, mach, altitude_m, gamma_rad):
        from hsv_components.design_model.cdm import trim_cdm
        speed_of_sound = self._model.atmosphere_state(altitude_m)[3]
        tr = trim_cdm(self._model, mach * speed_of_sound, altitude_m, gamma_rad)
        return tr.x, tr.u

    def advance(self, x, u, h_s) -> np.ndarray:
        from hsv_components.design_model.cdm import cdm_advance
        self._checker.check_input(u[0], u[1])
        x_new = cdm_advance(self._model, x, u, h_s, self.internal_step_max_s)
        if not np.all(np.isfinite(x_new)):
            bad = [S(i).name.lower() for i in np.flatnonzero(~np.isfinite(x_new))]
            raise OutOfDomainError("cdm_state", math.nan, context="control design model step",
                                   detail=f"non-finite state components {bad} (atmosphere or fit"
                                   " out of range)")
        return x_new

    def advance_adaptive(self, x, u, h_s, rtol, h_try_s, pair):
        from hsv_components.design_model.cdm import cdm_advance_adaptive
        self._checker.check_input(u[0], u[1])
        x_new, h_next, (_, _, evaluations) = cdm_advance_adaptive(self._model, x, u, h_s, rtol=rtol,
                                                                  h_try_s=h_try_s, pair=pair)
        if not np.all(np.isfinite(x_new)):
            bad = [S(i).name.lower() for i in np.flatnonzero(~np.isfinite(x_new))]
            raise OutOfDomainError("cdm_state", math.nan, context="control design model step",
                                   detail=f"non-finite state components {bad} (atmosphere or fit"
                                   " out of range)")
        return x_new, h_next, evaluations

    def derivative(self, x, u):
        from hsv_components.design_model.cdm import cdm_derivatives
        self._checker.check_input(u[0], u[1])
        return cdm_derivatives(0.0, x, u, self._model)

    def evaluate(self, x, u):
        from hsv_components.design_model.cdm import forces
        v, alpha, h = float(x[S.VELOCITY]), float(x[S.ALPHA]), float(x[S.ALTITUDE])
        _, _, rho, speed_of_sound = self._model.atmosphere_state(h)
        self._checker.check_state(v, alpha, h, speed_of_sound)
        self._checker.check_input(u[0], u[1])
        qbar = 0.5 * rho * v * v  # definition of the dynamic pressure
        eta = (float(x[S.ETA1]), float(x[S.ETA2]), float(x[S.ETA3]))
        lift, drag, thrust, moment = forces(self._model.coefficients, self._model.vehicle, qbar,
                                            alpha, u[0], u[1], eta)
        return (v / speed_of_sound, qbar, thrust, lift, drag, moment)
