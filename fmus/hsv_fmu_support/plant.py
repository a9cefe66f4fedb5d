"""What the two plant FMUs share: their interface table and the adapter around a model.

:class:`PlantSlave` is the adapter logic common to the truth-model plant
(``hsv_plant_fmu.HsvTruthModelPlant``) and the CDM plant (``hsv_cdm_plant_fmu.HsvCdmPlant``):
parameters -> vehicle record, initial condition (trim or explicit state), one communication
step with the inputs held (zero-order hold), the refusal of a step that leaves the model's
domain, the outputs.  The scripts supply the model calls (:meth:`PlantSlave.build_model`,
:meth:`~PlantSlave.trim_condition`, :meth:`~PlantSlave.advance`, :meth:`~PlantSlave.evaluate`);
no equation lives here.

Interface (:func:`plant_variables`): inputs ``elevator_rad``, ``fuel_air_ratio``; outputs every
state of :data:`hsv_components.state.STATE_NAMES`, ``mach``, ``flight_path_angle_rad``,
``dynamic_pressure_Pa``, ``thrust_N_m``, ``lift_N_m``, ``drag_N_m``, ``pitch_moment_N_m_m``,
``choking_ratio``, ``in_envelope``, ``stop_code``, ``stop_reason``, ``trim_elevator_rad``,
``trim_fuel_air_ratio``; parameters ``init_mode``, ``init_mach``, ``init_altitude_m``,
``init_flight_path_angle_rad``, ``init_<state>`` (``init_altitude_m`` serves both modes),
``vehicle_parameters_json``, ``flexible``,
``internal_step_max_s``, and the dispersion multipliers ``lift_multiplier``, ``drag_multiplier``,
``pitch_moment_multiplier``, ``thrust_multiplier``, ``combustion_efficiency_multiplier``,
``mass_multiplier``, ``pitch_inertia_multiplier`` (nominal 1; ``docs/truth_model.md``).

No direct feedthrough but for the coupling-error estimates: the outputs after a doStep are the
state at the end of the step and the loads at that state with the inputs *held during the
step*; inputs set afterwards change nothing until the next doStep (``dependencies=""``).

Coupling-error estimates (``coupling_error_<output>`` for V, alpha, Q, h, theta, M, gamma;
direct feedthrough on the two inputs; the estimate of the master's ``variable_embedded``
mode).  A doStep of h holds u_0; the coupled system's input moves meanwhile, to u_1 at the end
(the value the host sets next).  With u(t + s) = u_0 + (u_1 - u_0) s / h, the state's local
error of the hold is, for the linearization x' = A x + B u over the step,

    dx = int_0^h e^(A (h - s)) B (u_1 - u_0) s / h ds = (h / 2) df + (h^2 / 6) A df + O(h^3 df),

with df = f(x, u_1) - f(x, u_0) = B (u_1 - u_0).  The second term carries the input's effect
through the states it drives first: an elevator change moves Q directly but alpha mostly
through Q (at h = 0.05 s from the trim, +0.2 deg of elevator and -0.02 of phi, the first term alone
gave 7.8e-7 rad of alpha's 9.6e-6 rad, measured).  A df
is a difference of f along d1 = (h / 2) df itself, so

    dx = d1 + (h / 3) [f(x + d1, u_0) - f(x, u_0)],

at the end state x: three evaluations of the derivative when the host reads the estimates
after setting new inputs.  dM = dV M / V, dgamma = dtheta - dalpha.  Right after a doStep
(inputs unchanged) the estimates are 0; for inputs outside the model's domain they are 0 too:
the next doStep refuses those inputs with the reason.
"""
from __future__ import annotations

import json
import math
import sys

import numpy as np

from hsv_components.errors import OutOfDomainError
from hsv_components.integrators import bind_to_model, hold_error, substeps
from hsv_components.physics.params import (DISPERSION_MULTIPLIERS, VehicleParameters,
                                           default_parameters)
from hsv_components.state import STATE_NAMES, StateIndex
from hsv_components.thesis import NOMINAL_ALTITUDE_M, NOMINAL_MACH

from .slave import HsvSlave
from .stop_codes import stop_code
from .table import INPUTS, PARAMETERS, VarSpec, boolean, integer, real, string


def _slave_derivative(slave, _aux, x, u, out) -> None:
    out[:] = slave.derivative(x, u)


#: hsv_components.integrators.hold_error on a slave's :meth:`PlantSlave.derivative`
_HOLD_ERROR_ON_SLAVE = bind_to_model(hold_error, _slave_derivative)


#: default initial condition: thesis Tables 3.1/4.2 (M 8.89, 104,007 ft, level flight)
DEFAULT_INIT_MACH = NOMINAL_MACH
DEFAULT_INIT_ALTITUDE_M = NOMINAL_ALTITUDE_M
#: largest allowed internal RK4 step [s]: RK4 is stable for omega h < 2.8; the third bending
#: mode (109.1 rad/s) needs h < 0.0257 s, so 0.02 s keeps a margin
INTERNAL_STEP_MAX_LIMIT_S = 0.02
DEFAULT_INTERNAL_STEP_MAX_S = 2.5e-3

_STATE_DESCRIPTIONS = {
    "velocity_m_s": "airspeed V [m/s] (state, thesis Eq. 2.1)",
    "alpha_rad": "angle of attack alpha [rad], positive nose above the velocity (state, Eq. 2.2)",
    "pitch_rate_rad_s": "pitch rate Q [rad/s], positive nose up (state, Eq. 2.3)",
    "altitude_m": "geometric altitude h [m] (state, Eq. 2.4)",
    "pitch_angle_rad": "pitch angle theta [rad]; gamma = theta - alpha (state, Eq. 2.5)",
    "eta1_m": "modal coordinate of bending mode 1 = its peak deflection [m] (state, Eq. 2.6)",
    "eta1_dot_m_s": "rate of the modal coordinate of bending mode 1 [m/s] (state, Eq. 2.6)",
    "eta2_m": "modal coordinate of bending mode 2 = its peak deflection [m] (state, Eq. 2.6)",
    "eta2_dot_m_s": "rate of the modal coordinate of bending mode 2 [m/s] (state, Eq. 2.6)",
    "eta3_m": "modal coordinate of bending mode 3 = its peak deflection [m] (state, Eq. 2.6)",
    "eta3_dot_m_s": "rate of the modal coordinate of bending mode 3 [m/s] (state, Eq. 2.6)",
}
#: start values of the explicit initial state (init_mode = 1): placeholders near the default
#: trim, to be set by the user
_EXPLICIT_START = {"velocity_m_s": 2700.0, "alpha_rad": 0.035, "altitude_m": DEFAULT_INIT_ALTITUDE_M,
                   "pitch_angle_rad": 0.035}

#: what each dispersion multiplier scales (the plant parameters of the same name)
_DISPERSION_DESCRIPTIONS = {
    "lift_multiplier": "dispersion multiplier of the aerodynamic lift (truth model: external"
                       " pressure and friction, elevator and nacelle included, and the aerodynamic"
                       " modal forces; CDM: C_L, Eq. 2.21)",
    "drag_multiplier": "dispersion multiplier of the aerodynamic drag (truth model: as lift; CDM: C_D,"
                       " Eq. 2.22)",
    "pitch_moment_multiplier": "dispersion multiplier of the aerodynamic pitching moment about the"
                               " c.g. (the engine's moment scales with thrust_multiplier; CDM: C_M,"
                               " Eq. 2.23)",
    "thrust_multiplier": "dispersion multiplier of the scramjet's net force (engine internal flow and"
                         " plume: thrust, its normal part, its moment and modal forces; CDM: C_T,"
                         " Eq. 2.24, and z_T T)",
    "combustion_efficiency_multiplier": "dispersion multiplier of the calibrated combustion efficiency"
                                        " eta_c (the product must lie in (0, 1]; the CDM plant has no"
                                        " combustor and refuses values other than 1)",
    "mass_multiplier": "dispersion multiplier of the mass (the pitch inertia m k_y^2 and the modal"
                       " masses follow it)",
    "pitch_inertia_multiplier": "dispersion multiplier of the pitch inertia, on top of mass_multiplier",
}


def _compile_stats():
    """:func:`hsv_components.jit.compile_stats`, or None without numba."""
    from hsv_components import jit
    return jit.compile_stats() if jit.JIT_ENABLED else None


#: the Real outputs, in value-reference order, held in HsvSlave's REAL_BLOCK list: the first
#: _N_STEP_OUTPUTS are what every step writes (the state, mach, gamma, then evaluate()'s other
#: loads), the trim is written at initialization only
_REAL_OUTPUTS = (*STATE_NAMES, "mach", "flight_path_angle_rad", "dynamic_pressure_Pa", "thrust_N_m",
                 "lift_N_m", "drag_N_m", "pitch_moment_N_m_m", "choking_ratio",
                 "trim_elevator_rad", "trim_fuel_air_ratio")
_N_STEP_OUTPUTS = len(_REAL_OUTPUTS) - 2
#: the same without choking_ratio, for a plant that has no combustor model (the CDM)
REAL_OUTPUTS_WITHOUT_CHOKING = tuple(n for n in _REAL_OUTPUTS if n != "choking_ratio")
_PITCH_ANGLE, _ALPHA = int(StateIndex.PITCH_ANGLE), int(StateIndex.ALPHA)

#: outputs whose initial value is computed with the inputs (init_mode = 1 uses the inputs set
#: at initialization; their step-mode values use the inputs held in the last doStep)
_LOAD_INITIAL_DEPS = (PARAMETERS, INPUTS)


#: the outputs that have a coupling-error estimate ``coupling_error_<name>`` (and its unit)
COUPLING_ERROR_OUTPUTS = (("velocity_m_s", "m/s"), ("alpha_rad", "rad"), ("pitch_rate_rad_s", "rad/s"),
                          ("altitude_m", "m"), ("pitch_angle_rad", "rad"), ("mach", "-"),
                          ("flight_path_angle_rad", "rad"))
COUPLING_ERROR_PREFIX = "coupling_error_"
#: (output, position in the state) of the estimates that are states
_COUPLING_STATES = tuple((COUPLING_ERROR_PREFIX + n, STATE_NAMES.index(n))
                         for n, _ in COUPLING_ERROR_OUTPUTS if n in STATE_NAMES)
_VELOCITY = int(StateIndex.VELOCITY)


def plant_variables(model_kind: str, choking: VarSpec | None,
                    input_start: tuple[float, float] = (0.0, 0.5)) -> tuple[VarSpec, ...]:
    """The plant interface table (both plants; ``choking`` is the model's choking_ratio entry,
    None for a model without a combustor, which then has no such output;
    ``input_start``: the start values of the inputs, the plant's trim inputs at its default
    initial condition, so that the plant alone holds its trim, e.g. under
    ``fmpy.simulate_fmu``)."""
    p = default_parameters()
    de_lo, de_hi = p.elevator_range_rad
    phi_lo, phi_hi = p.fuel_air_ratio_range
    m_lo, m_hi = p.mach_range
    h_lo, h_hi = p.altitude_range_m
    a_lo, a_hi = p.alpha_range_rad
    ranges = {"alpha_rad": (a_lo, a_hi), "altitude_m": (h_lo, h_hi)}
    held = " with the inputs held over the last doStep (at initialization: the trim inputs," \
           " or the inputs set, init_mode 1)"
    v: list[VarSpec] = [
        # ---- inputs
        real("elevator_rad", "input", "elevator deflection delta_e [rad], trailing edge down"
             " positive (nose-down moment); held over each doStep; outside the Table 2.1 limits"
             " the step is refused (stop_code 2); start: the trim input at the default initial"
             " condition", start=float(input_start[0]), min=de_lo, max=de_hi),
        real("fuel_air_ratio", "input", "fuel-to-air equivalence ratio phi [-]; held over each"
             " doStep; outside the Table 2.1 limits the step is refused (stop_code 2); start: the"
             " trim input at the default initial condition", start=float(input_start[1]),
             min=phi_lo, max=phi_hi),
    ]
    # ---- outputs: the state
    for name in STATE_NAMES:
        lo, hi = ranges.get(name, (None, None))
        v.append(real(name, "output", _STATE_DESCRIPTIONS[name] + " at the current time",
                      min=lo, max=hi))
    v += [
        real("mach", "output", f"flight Mach number V/a(h) [-] ({model_kind})", min=m_lo, max=m_hi),
        real("flight_path_angle_rad", "output", "flight-path angle gamma = theta - alpha [rad]"),
        real("dynamic_pressure_Pa", "output", "dynamic pressure 0.5 rho(h) V^2 [Pa]"),
        real("thrust_N_m", "output", f"thrust T along the body axis per unit width [N/m]{held}",
             initial_depends_on=_LOAD_INITIAL_DEPS),
        real("lift_N_m", "output", f"lift L per unit width [N/m]{held}",
             initial_depends_on=_LOAD_INITIAL_DEPS),
        real("drag_N_m", "output", f"drag D per unit width [N/m]{held}",
             initial_depends_on=_LOAD_INITIAL_DEPS),
        real("pitch_moment_N_m_m", "output", f"pitching moment M_y about the c.g. per unit width,"
             f" nose up positive [N m/m]{held}", initial_depends_on=_LOAD_INITIAL_DEPS),
        *([choking] if choking is not None else []),
        boolean("in_envelope", "output", "True while the last doStep stayed inside the model's"
                " domain (Table 2.2 envelope, Table 2.1 input limits, flow regimes); False after a"
                " refused (discarded) doStep, whose reason is stop_reason"),
        integer("stop_code", "output", "0 ok; why the last doStep was refused: 1 envelope,"
                " 2 input limit, 3 thermal choking, 4 detached shock, 5 Prandtl-Meyer range,"
                " 6 other out-of-domain quantity (the outputs hold the last successful step)",
                min=0, max=6),
        string("stop_reason", "output", "empty, or the error text of the refused doStep: the"
               " quantity, its value and the allowed range"),
        integer("derivative_evaluations", "output", "evaluations of the model's derivative by the"
                " integrator since initialization, on the path of accepted doSteps (part of the"
                " FMU state: a step undone by fmi2SetFMUstate is not counted)", min=0),
        *[real(COUPLING_ERROR_PREFIX + name, "output", f"local error of {name} over the last doStep"
               f" that holding the inputs implies, given the inputs now set ({unit}): for a true"
               " input moving linearly from the held value to the one now set, (h/2) df + (h^2/6) A df,"
               " df = f(x, u_now) - f(x, u_held), mapped onto the output (0 right after a doStep;"
               " 0 when the new inputs are outside the model's domain, which the next doStep"
               " refuses with its reason); the error estimate of the master's variable_embedded mode",
               depends_on=("elevator_rad", "fuel_air_ratio"))
          for name, unit in COUPLING_ERROR_OUTPUTS],
        real("trim_elevator_rad", "output", "elevator of the initial trim [rad] (init_mode 0;"
             " init_mode 1: the elevator_rad input at initialization), to start the actuator"
             " and the controller without a transient", min=de_lo, max=de_hi,
             initial_depends_on=_LOAD_INITIAL_DEPS),
        real("trim_fuel_air_ratio", "output", "fuel-to-air ratio of the initial trim [-]"
             " (init_mode 0; init_mode 1: the fuel_air_ratio input at initialization)",
             min=phi_lo, max=phi_hi, initial_depends_on=_LOAD_INITIAL_DEPS),
        # ---- parameters
        integer("init_mode", "parameter", "initial condition: 0 = trim at (init_mach,"
                " init_altitude_m, init_flight_path_angle_rad); 1 = the explicit state"
                " init_<state name>", start=0, min=0, max=1),
        real("init_mach", "parameter", "Mach number of the initial trim [-] (init_mode 0)",
             start=DEFAULT_INIT_MACH, min=m_lo, max=m_hi),
        real("init_altitude_m", "parameter", "initial altitude [m]: of the trim (init_mode 0) and"
             " the altitude_m state (init_mode 1)", start=DEFAULT_INIT_ALTITUDE_M, min=h_lo, max=h_hi),
        real("init_flight_path_angle_rad", "parameter", "flight-path angle of the initial trim"
             " [rad] (init_mode 0)", start=0.0),
    ]
    for name in STATE_NAMES:
        if name == "altitude_m":
            continue  # init_altitude_m above serves both modes
        lo, hi = ranges.get(name, (None, None))
        v.append(real("init_" + name, "parameter", "initial " + _STATE_DESCRIPTIONS[name].split(" (")[0]
                      + " (init_mode 1)", start=_EXPLICIT_START.get(name, 0.0), min=lo, max=hi))
    v += [
        string("vehicle_parameters_json", "parameter", "empty: the calibrated vehicle parameter"
               " set (hsv_components.physics.params.default_parameters); else a JSON object of"
               " VehicleParameters fields (SI) that override it, e.g. {\"mass_kg_m\": 3000}",
               start=""),
        boolean("flexible", "parameter", "True: the three bending modes are simulated; False:"
                " rigid vehicle (eta frozen); overrides vehicle_parameters_json", start=True),
        real("internal_step_max_s", "parameter", "largest internal RK4 step [s]: each doStep takes"
             " ceil(h / internal_step_max_s) equal steps landing exactly on its end",
             start=DEFAULT_INTERNAL_STEP_MAX_S, min=1e-6, max=INTERNAL_STEP_MAX_LIMIT_S),
        integer("integrator", "parameter", "1: Dormand-Prince 5(4) under error control (the"
                " default), tolerance integrator_rtol unless fmi2SetupExperiment gives one; 2:"
                " Tsitouras 5(4) under the same error control (about 10 % fewer evaluations for"
                " the same error, benchmarks/bench_integrators.py); 0: fixed-substep RK4,"
                " ceil(h / internal_step_max_s) equal steps",
                start=INTEGRATOR_DOPRI54, min=INTEGRATOR_RK4, max=INTEGRATOR_TSIT54),
        real("integrator_rtol", "parameter", "relative tolerance of integrators 1 and 2 when the host gives"
             " none in fmi2SetupExperiment (absolute: rtol x the state's typical magnitudes)",
             start=DEFAULT_INTEGRATOR_RTOL, min=1e-14, max=1e-2),
    ]
    # ---- dispersion multipliers (issue 6): VehicleParameters fields of the same name, nominal 1;
    # declared min: the smallest positive normal double (the declared form of "> 0")
    for name in DISPERSION_MULTIPLIERS:
        v.append(real(name, "parameter", _DISPERSION_DESCRIPTIONS[name] + " [-]; nominal 1, must be"
                      " finite and > 0; multiplies the value of vehicle_parameters_json (default 1);"
                      " the initial trim (init_mode 0) is that of the dispersed model",
                      start=1.0, min=sys.float_info.min))
    return tuple(v)


def vehicle_parameters(json_text: str, flexible: bool,
                       multipliers: dict[str, float] | None = None) -> VehicleParameters:
    """The calibrated parameter record with the JSON overrides and ``flexible`` applied, then the
    dispersion ``multipliers`` (plant parameters of the names in
    :data:`~hsv_components.physics.params.DISPERSION_MULTIPLIERS`) multiplied onto the record's values."""
    scale = dict(multipliers or {})
    for name, k in scale.items():
        if name not in DISPERSION_MULTIPLIERS:
            raise ValueError(f"dispersion multiplier {name!r} is unknown; allowed"
                             f" {list(DISPERSION_MULTIPLIERS)}")
        if not (k > 0.0 and math.isfinite(k)):
            raise ValueError(f"{name}={k!r}: a dispersion multiplier must be a finite number > 0"
                             " (nominal 1)")
    p = default_parameters()
    text = (json_text or "").strip()
    if text:
        try:
            overrides = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"vehicle_parameters_json is not valid JSON ({exc}): {text!r}") from None
        if not isinstance(overrides, dict):
            raise ValueError(f"vehicle_parameters_json must be a JSON object of VehicleParameters"
                             f" fields, got {type(overrides).__name__}: {text!r}")
        if "flexible" in overrides and bool(overrides["flexible"]) != bool(flexible):
            raise ValueError(f"vehicle_parameters_json sets flexible={overrides['flexible']!r} but the"
                             f" parameter flexible={bool(flexible)}; set the parameter only")
        data = p.to_dict()
        data.update(overrides)
        p = VehicleParameters.from_dict(data)
    dispersed = {name: getattr(p, name) * float(k) for name, k in scale.items() if k != 1.0}
    return p.replace(flexible=bool(flexible), **dispersed)


#: the plant's ``integrator`` parameter: fixed-substep RK4, or error-controlled Dormand-Prince 5(4)
#: or Tsitouras 5(4)
INTEGRATOR_RK4, INTEGRATOR_DOPRI54, INTEGRATOR_TSIT54 = 0, 1, 2
#: the error-controlled integrators: ``integrator`` value -> pair of hsv_components.integrators.PAIRS
ADAPTIVE_INTEGRATORS = {INTEGRATOR_DOPRI54: "dopri54", INTEGRATOR_TSIT54: "tsit54"}
#: ``integrator_rtol``'s default (the tolerance when the host gives none).  Why 1e-6: the
#: plant's integration error must sit far below what the co-simulation's coupling makes.
#: Measured (2026-12-16): on the thesis's Mach tracking (2200 s, variable-step master) the
#: results at 1e-6 and at 1e-8 differ by at most 1.8e-9 rad in alpha and 8e-10 in Mach, five
#: orders below the accuracy targets against the monolithic reference (0.02 deg = 3.5e-4 rad,
#: 1e-3); on 1 s of a perturbed trim, 1e-6 needs 812 derivative evaluations, 1e-8 1,712.
DEFAULT_INTEGRATOR_RTOL = 1e-6


class PlantSlave(HsvSlave):
    """Adapter logic of the plant FMUs (see the module docstring); subclassed by each script."""

    #: ``_h_next``: the error-controlled integrator's step-size memory (part of the FMU state, so
    #: that a restored state continues bit for bit)
    STATE_ATTRIBUTES = ("_x", "_u_held", "_h_next", "_h_last")

    REAL_BLOCK = _REAL_OUTPUTS
    #: the coupling-error outputs depend directly on the inputs (every other output does not):
    #: inputs set after a doStep make the next get recompute them (refresh_outputs)
    FEEDTHROUGH = True

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._x = np.zeros(len(STATE_NAMES))
        self._u_held = (0.0, 0.0)
        self._h_next = 0.0
        self._h_last = 0.0  # the last doStep's size (0 before the first): the coupling error's h
        self._setup_rtol: float | None = None
        self._model = None
        self._model_key = None

    # ---- model calls, supplied by the scripts
    def build_model(self, params: VehicleParameters):
        """The model object for a parameter record."""
        raise NotImplementedError

    def trim_condition(self, mach: float, altitude_m: float, gamma_rad: float):
        """(state (11,), input (2,)) of the trim at a flight condition."""
        raise NotImplementedError

    def advance(self, x: np.ndarray, u: tuple[float, float], h_s: float) -> np.ndarray:
        """The state after ``h_s`` with ``u`` held (a new array; raises OutOfDomainError)."""
        raise NotImplementedError

    def derivative(self, x: np.ndarray, u: tuple[float, float]) -> np.ndarray:
        """d x / d t at a state and input (raises OutOfDomainError outside the model's domain)."""
        raise NotImplementedError

    def hold_error(self, x: np.ndarray, u_held: tuple[float, float], u_now: tuple[float, float],
                   h_s: float) -> np.ndarray:
        """The local error of holding ``u_held`` over the last step (``h_s``, ending at ``x``)
        when the input should have moved to ``u_now`` (the module docstring): by default
        hsv_components.integrators.hold_error on :meth:`derivative`; a plant whose model has it
        compiled answers in one call (raises OutOfDomainError)."""
        out = np.empty(len(x))
        _HOLD_ERROR_ON_SLAVE(self, None, x, u_held, u_now, h_s, out)
        return out

    def evaluate(self, x: np.ndarray, u: tuple[float, float]) -> tuple[float, ...]:
        """(mach, dynamic_pressure_Pa, thrust_N_m, lift_N_m, drag_N_m, pitch_moment_N_m_m,
        choking_ratio if the class's REAL_BLOCK has it) at a state; raises OutOfDomainError
        outside the model's domain."""
        raise NotImplementedError

    # ---- adapter
    def _ensure_model(self) -> None:
        multipliers = tuple((name, float(getattr(self, name))) for name in DISPERSION_MULTIPLIERS)
        key = (self.vehicle_parameters_json, bool(self.flexible), multipliers)
        if self._model is None or self._model_key != key:
            self._model = self.build_model(vehicle_parameters(key[0], key[1], dict(multipliers)))
            self._model_key = key

    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        super().setup_experiment(start_time, stop_time, tolerance)
        self._setup_rtol = None if tolerance is None else float(tolerance)

    @property
    def rtol(self) -> float:
        """The error-controlled integrator's relative tolerance: fmi2SetupExperiment's, else
        the parameter ``integrator_rtol``."""
        return self._setup_rtol if self._setup_rtol is not None else float(self.integrator_rtol)

    def _advance(self, x: np.ndarray, u: tuple[float, float], h_s: float) -> tuple[np.ndarray, int]:
        """One communication step with the chosen integrator (its step memory kept): the new
        state and the derivative evaluations it took."""
        pair = ADAPTIVE_INTEGRATORS.get(self.integrator)
        if pair is not None:
            x_new, self._h_next, evaluations = self.advance_adaptive(x, u, h_s, self.rtol, self._h_next, pair)
            return x_new, evaluations
        return self.advance(x, u, h_s), 4 * substeps(h_s, self.internal_step_max_s)

    def advance_adaptive(self, x, u, h_s, rtol, h_try_s, pair):
        """(state, next step to try, derivative evaluations) by the error-controlled integrator
        ``pair`` (a key of hsv_components.integrators.PAIRS; raises OutOfDomainError)."""
        raise NotImplementedError

    def initialize(self) -> None:
        if self.integrator != INTEGRATOR_RK4 and self.integrator not in ADAPTIVE_INTEGRATORS:
            raise ValueError(f"{self.instance_name}: integrator={self.integrator!r} is not allowed:"
                             " 0 (RK4), 1 (Dormand-Prince 5(4)) or 2 (Tsitouras 5(4))")
        rtol = self.rtol
        if not (1e-14 <= rtol <= 1e-2):
            raise ValueError(f"{self.instance_name}: the integrator's relative tolerance {rtol!r}"
                             f" ({'fmi2SetupExperiment' if self._setup_rtol is not None else 'integrator_rtol'})"
                             " is outside the allowed range [1e-14, 0.01]")
        self._h_next = 0.0
        self._h_last = 0.0
        self._zero_coupling_errors()
        self.derivative_evaluations = 0
        compiled_before = _compile_stats()
        h_max = self.internal_step_max_s
        if not (0.0 < h_max <= INTERNAL_STEP_MAX_LIMIT_S):
            raise ValueError(f"{self.instance_name}: internal_step_max_s={h_max!r} outside the"
                             f" allowed range (0, {INTERNAL_STEP_MAX_LIMIT_S}] s (RK4 stability of"
                             " the third bending mode)")
        self._ensure_model()
        if self.init_mode == 0:
            cond = (f"init_mode=0: trim at init_mach={self.init_mach!r},"
                    f" init_altitude_m={self.init_altitude_m!r},"
                    f" init_flight_path_angle_rad={self.init_flight_path_angle_rad!r}")
            try:
                x0, u0 = self.trim_condition(self.init_mach, self.init_altitude_m,
                                             self.init_flight_path_angle_rad)
            except Exception as exc:
                raise ValueError(f"{self.instance_name}: {cond} failed: {exc}") from exc
            u = (float(u0[0]), float(u0[1]))
        elif self.init_mode == 1:
            cond = "init_mode=1: explicit initial state"
            x0 = np.array([float(getattr(self, "init_" + n)) for n in STATE_NAMES])
            u = (float(self.elevator_rad), float(self.fuel_air_ratio))
        else:
            raise ValueError(f"{self.instance_name}: init_mode={self.init_mode!r}; allowed 0 (trim)"
                             " or 1 (explicit state)")
        x0 = np.array(x0, dtype=float)
        try:
            loads = self.evaluate(x0, u)
        except OutOfDomainError as exc:
            raise ValueError(f"{self.instance_name}: {cond}: the initial condition is outside the"
                             f" model's domain: {exc}") from exc
        self._x = x0
        self._u_held = u
        self.trim_elevator_rad, self.trim_fuel_air_ratio = u
        self._write_outputs(x0, loads)
        self._set_stop(0, "")
        self._prepare_integrator(x0, u)
        self._log_compilation(compiled_before)

    def _prepare_integrator(self, x0: np.ndarray, u: tuple[float, float]) -> None:
        """Compile (or load) only the integrator that ``integrator`` selects, now rather than
        in the first doStep: one step of 1 ms from the initial state, result discarded."""
        try:
            pair = ADAPTIVE_INTEGRATORS.get(self.integrator)
            if pair is not None:
                self.advance_adaptive(x0, u, 1e-3, self.rtol, 0.0, pair)
            else:
                self.advance(x0, u, 1e-3)
        except OutOfDomainError:
            pass  # the first doStep reports it

    def _log_compilation(self, before) -> None:
        """Log (FMI logging, category logAll) when this initialization compiled model kernels."""
        if before is None:
            return
        from hsv_components import jit
        now = jit.compile_stats()
        if now.count > before.count:
            where = jit.cache_status().directory
            self.log_info(f"compiled the model kernels in {now.seconds - before.seconds:.1f} s (not"
                          " in the kernel cache: first use of these sources with this CPU and"
                          " Python); " + (f"cached in {where} for later loads" if where else
                                          "no writable kernel cache, so not kept"))

    def step(self, current_time: float, step_size: float) -> bool:
        u = (self.elevator_rad, self.fuel_air_ratio)
        h_memory = self._h_next
        try:
            x, evaluations = self._advance(self._x, u, step_size)
            loads = self.evaluate(x, u)
        except OutOfDomainError as exc:
            self._h_next = h_memory  # a refused step leaves the state, memory included, as it was
            code = stop_code(exc)
            self._set_stop(code, str(exc))
            self.log_discard(f"doStep(currentCommunicationPoint={current_time!r},"
                             f" communicationStepSize={step_size!r}) refused (stop_code {code});"
                             f" the state of the last successful step is kept: {exc}")
            return False
        self._x = x
        self._u_held = u
        self._h_last = step_size
        self.derivative_evaluations += evaluations
        self._write_outputs(x, loads)
        self._zero_coupling_errors()  # the inputs are the held ones: no defect yet
        if self.stop_code:
            self._set_stop(0, "")
        return True

    def _zero_coupling_errors(self) -> None:
        for name, _ in COUPLING_ERROR_OUTPUTS:
            setattr(self, COUPLING_ERROR_PREFIX + name, 0.0)

    def refresh_outputs(self) -> None:
        """Inputs were set after the last doStep: the coupling-error outputs for them (every
        other output is the state and loads of that step, with the inputs it held)."""
        u_now = (float(self.elevator_rad), float(self.fuel_air_ratio))
        h = self._h_last
        if h == 0.0 or u_now == self._u_held:
            self._zero_coupling_errors()
            return
        x = self._x
        try:
            dx = self.hold_error(x, self._u_held, u_now, h)
        except OutOfDomainError:
            self._zero_coupling_errors()  # the next doStep refuses these inputs, with the reason
            return
        for name, i in _COUPLING_STATES:
            setattr(self, name, float(dx[i]))
        # M = V / a(h): a's change over the altitude error (second order, well under 1 mm) is
        # left out
        self.coupling_error_mach = float(dx[_VELOCITY]) * self.mach / float(x[_VELOCITY])
        self.coupling_error_flight_path_angle_rad = float(dx[_PITCH_ANGLE] - dx[_ALPHA])

    def _set_stop(self, code: int, reason: str) -> None:
        self.stop_code = code
        self.stop_reason = reason
        self.in_envelope = code == 0

    def _write_outputs(self, x: np.ndarray, loads: tuple[float, ...]) -> None:
        values = x.tolist()  # Python floats (no numpy scalars reach the outputs)
        values.append(loads[0])  # mach
        values.append(values[_PITCH_ANGLE] - values[_ALPHA])  # flight_path_angle_rad
        values += loads[1:]
        n = len(self._real_block) - 2  # the trim outputs are written at initialization only
        if len(values) != n:
            raise RuntimeError(f"{self.instance_name}: evaluate() gave {len(loads)} values, expected"
                               f" {n - len(STATE_NAMES) - 1} (see PlantSlave.evaluate)")
        self._real_block[:n] = values  # every step output in one assignment

    def on_state_restored(self) -> None:
        if not self._init_pending:
            self._ensure_model()

    @property
    def state_vector(self) -> np.ndarray:
        """A copy of the current state (11,)."""
        return self._x.copy()

