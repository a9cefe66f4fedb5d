"""FMU ``HsvImcController``: the Indirect Manifold Construction controller (thesis Section 4.3).

Two laws (parameter ``limit_aware``):

* ``true`` (default, beyond the thesis): the limit-aware IMC,
  :class:`hsv_components.control.limit_aware.LimitAwareImc` -- the thesis's law with a
  disturbance observer that matches the design model to the plant (``observer*``), command
  shaping with ceiling and floor protection (``*_limit_*``, ``altitude_*``), and the thermal
  choking boundary in step 1 (``engine_limit``).  It has internal states (the observer and the
  reference filter), advanced over each communication step and kept in the FMU state; it
  needs the actuator positions ``elevator_rad`` and ``fuel_air_ratio`` connected.
* ``false``: the thesis's law alone (today's ``ImcController``; static, feedthrough only).

A thin adapter (STYLE G6) around :class:`hsv_components.control.imc.ImcController`,
designed on the CDM fitted to the truth model.  The law is evaluated from the inputs present
at each doStep (direct feedthrough: the outputs declare their dependency on the inputs), so a
Gauss--Seidel master that steps the plant first gives the controller the plant's outputs at
the end of the step.

Inputs
    ``mach`` [-], ``flight_path_angle_rad``, ``alpha_rad`` [rad], ``pitch_rate_rad_s`` [rad/s],
    ``altitude_m`` [m], ``eta1_m``..``eta3_m`` [m] (measured states); ``fuel_air_ratio`` [-]
    (the actuator's position, used in steps 2 and 3); ``mach_ref`` [-] and ``gamma_ref_rad``
    [rad] (the reference commands, changeable at any time).
Outputs (computed from the current inputs)
    ``elevator_cmd_rad`` [rad] (Eq. 4.82) and ``fuel_air_ratio_cmd`` [-] (step 1): the law's
    values, not clipped -- ``elevator_cmd_beyond_limit`` / ``fuel_air_ratio_cmd_beyond_limit``
    say when they exceed Table 2.1 (the actuator limits them); ``alpha_ref_rad``,
    ``q_ref_rad_s``, ``delta_e_zeta_rad``, ``delta_e_psi_rad``, ``residual_4_79_rad``,
    ``iterations``, ``flags`` (bit field of :class:`~hsv_components.control.imc.ImcFlag`),
    ``singular`` (any singular case flagged).
Parameters
    ``k1_1_s``..``k4_1_s`` (tunable gains, default the checked defaults; Table 4.3 is (1, 7, 1,
    4)), ``variant`` (0 = exact algebra, 1 = thesis small-angle fits), ``saturation_aware``,
    ``moment_cap_rad`` (0 disables the throttle moment cap); ``trim_offset`` (beyond the
    thesis, default off: at initialization solve the offset d that makes the commands equal the
    plant's trim inputs ``trim_elevator_rad`` / ``trim_fuel_air_ratio`` at the measured trim,
    and run the law in CDM input coordinates, see
    :mod:`hsv_components.control.trim_offset`; the master links both parameters from the
    plant's trim outputs); outputs ``trim_offset_elevator_rad`` / ``trim_offset_fuel_air_ratio``
    report d (0 when off).  d is captured once, at initialization, and kept in the FMU state;
    a later gain change keeps it.
"""
from __future__ import annotations

from operator import attrgetter

from hsv_components.control.governor import DEFAULT_GOVERNOR
from hsv_components.control.imc import DEFAULT_GAINS, ImcController, ImcFlag
from hsv_components.control.limit_aware import (CONTROLLER_PARAMETERS, DEFAULT_CEILING_PHI_MARGIN,
                                                NO_CEILING_ALTITUDE_M, Measurement,
                                                build_controller)
from hsv_components.control.observer import DEFAULT_OBSERVER_BANDWIDTHS_1_S
from hsv_components.control.trim_offset import TrimOffset, TrimOffsetImc, solve_trim_offset
from hsv_components.thesis import ELEVATOR_LIMITS_RAD, FUEL_AIR_RATIO_LIMITS, NOMINAL_ALTITUDE_M, NOMINAL_MACH
from hsv_fmu_support.slave import HsvSlave
from hsv_fmu_support.table import INPUTS, PARAMETERS, boolean, integer, real

_MEASURED = ("mach", "flight_path_angle_rad", "alpha_rad", "pitch_rate_rad_s", "altitude_m",
             "eta1_m", "eta2_m", "eta3_m", "elevator_rad", "fuel_air_ratio", "mach_ref", "gamma_ref_rad")
_DEPS = _MEASURED
_INIT = (PARAMETERS, INPUTS)
#: the flags of a singular case of the law (handled, never NaN)
_SINGULAR = int(ImcFlag.ALPHA_REF_SINGULAR | ImcFlag.ALPHA_REF_NO_REAL_ROOT | ImcFlag.C10_SMALL
                | ImcFlag.THRUST_EFFECTIVENESS_SMALL | ImcFlag.FIXED_POINT_NOT_CONVERGED)




def _out(name: str, description: str, **kw):
    return real(name, "output", description, depends_on=_DEPS, initial_depends_on=_INIT, **kw)


def _int_out(name: str, description: str):
    return integer(name, "output", description, depends_on=_DEPS, initial_depends_on=_INIT)


def _fixed(name: str, description: str, start: float, **kw):
    return real(name, "parameter", description, start=float(start), **kw)


#: the Real outputs every step writes, in value-reference order (HsvSlave.REAL_BLOCK)
_STEP_REALS = ("elevator_cmd_rad", "fuel_air_ratio_cmd", "alpha_ref_rad", "q_ref_rad_s", "delta_e_zeta_rad",
               "delta_e_psi_rad", "residual_4_79_rad", "mach_ref_shaped", "gamma_ref_shaped_rad",
               "mach_command_limited", "gamma_command_limited_rad", "d_mach_1_s", "d_gamma_rad_s", "d_q_rad_s2",
               "phi_upper_bound", "ceiling_altitude_m")
_N_STEP_REALS = len(_STEP_REALS)
#: the law's parameters of this FMU, read in one call (checked at every state restore)
_read_parameters = attrgetter(*CONTROLLER_PARAMETERS)
_ELEVATOR_TRAVEL_RAD = ELEVATOR_LIMITS_RAD[1]
_PHI_LO, _PHI_HI = FUEL_AIR_RATIO_LIMITS
_G = DEFAULT_GOVERNOR
_L = DEFAULT_OBSERVER_BANDWIDTHS_1_S


class HsvImcController(HsvSlave):
    """IMC controller FMU (see the module docstring)."""

    description = ("hsv-cosim Indirect Manifold Construction controller (thesis Section 4.3), "
                   "sign-corrected, saturation-aware, designed on the CDM fitted to the truth model; "
                   "by default limit-aware (disturbance observer, command shaping, engine limit)")
    VARIABLES = (
        real("mach", "input", "measured Mach number [-]", start=NOMINAL_MACH),
        real("flight_path_angle_rad", "input", "measured flight-path angle gamma [rad]", start=0.0),
        real("alpha_rad", "input", "measured angle of attack [rad]", start=0.035),
        real("pitch_rate_rad_s", "input", "measured pitch rate Q [rad/s]", start=0.0),
        real("altitude_m", "input", "measured altitude [m]", start=NOMINAL_ALTITUDE_M),
        real("eta1_m", "input", "measured modal coordinate of bending mode 1 [m]", start=0.0),
        real("eta2_m", "input", "measured modal coordinate of bending mode 2 [m]", start=0.0),
        real("eta3_m", "input", "measured modal coordinate of bending mode 3 [m]", start=0.0),
        real("elevator_rad", "input", "measured elevator position (actuator output) [rad]; used by the"
             " limit-aware law's observer", start=0.18597),
        real("fuel_air_ratio", "input", "measured fuel-to-air ratio (actuator position) [-]", start=0.75),
        real("mach_ref", "input", "Mach number command M_r [-]", start=NOMINAL_MACH),
        real("gamma_ref_rad", "input", "flight-path angle command gamma_r [rad]", start=0.0),
        _out("elevator_cmd_rad", "elevator command of Eq. 4.82 [rad], not clipped"),
        _out("fuel_air_ratio_cmd", "fuel-to-air ratio command of step 1 [-], not clipped"),
        _out("alpha_ref_rad", "alpha_r of step 1 [rad]"),
        _out("q_ref_rad_s", "Q_r of Eq. 4.75 (corrected) [rad/s]"),
        _out("delta_e_zeta_rad", "interim elevator delta_e_zeta of Eq. 4.79 [rad]"),
        _out("delta_e_psi_rad", "interim elevator delta_e_psi of Eq. 4.80 [rad]"),
        _out("residual_4_79_rad", "residual of the resolved dependency delta_e_zeta (Eq. 4.79) [rad]"),
        _out("mach_ref_shaped", "the Mach reference the law tracks (shaped command; the command itself"
             " for the thesis law) [-]"),
        _out("gamma_ref_shaped_rad", "the flight-path reference the law tracks [rad]"),
        _out("mach_command_limited", "the Mach command limited to the envelope [-]"),
        _out("gamma_command_limited_rad", "the flight-path command after the ceiling/floor protection [rad]"),
        _out("d_mach_1_s", "observer: estimated mismatch of the design model's M_dot [1/s]"),
        _out("d_gamma_rad_s", "observer: estimated mismatch of the design model's gamma_dot [rad/s]"),
        _out("d_q_rad_s2", "observer: estimated mismatch of the design model's Q_dot [rad/s2]"),
        _out("phi_upper_bound", "the active upper bound of step 1's fuel-to-air ratio (throttle, moment"
             " cap, thermal choking) [-]"),
        _out("ceiling_altitude_m", "the ceiling of the altitude protection at the measured Mach [m]"
             " (Table 2.2's top altitude when there is none)"),
        _int_out("iterations", "evaluations of the step-1 fixed-point map in the last call"),
        _int_out("flags", "bit field of ImcFlag (saturation, moment cap, singular cases)"),
        _int_out("limit_flags", "bit field of LimitFlag: which limit binds (ceiling, floor, rate limits,"
                 " thrust-limited Mach, engine limit, alpha limit, elevator limit)"),
        boolean("elevator_cmd_beyond_limit", "output", "the elevator command is outside Table 2.1",
                depends_on=_DEPS, initial_depends_on=_INIT),
        boolean("fuel_air_ratio_cmd_beyond_limit", "output", "the fuel-to-air ratio command is outside"
                " Table 2.1 (before the saturation-aware clip)", depends_on=_DEPS, initial_depends_on=_INIT),
        boolean("singular", "output", "a singular case of the law was met and handled (flags says which)",
                depends_on=_DEPS, initial_depends_on=_INIT),
        real("k1_1_s", "parameter", "gain K1 of the Mach loop [1/s]", start=float(DEFAULT_GAINS[0]), min=0.0, tunable=True),
        real("k2_1_s", "parameter", "gain K2 of the flight-path loop [1/s]", start=float(DEFAULT_GAINS[1]), min=0.0, tunable=True),
        real("k3_1_s", "parameter", "gain K3 of the alpha loop [1/s]", start=float(DEFAULT_GAINS[2]), min=0.0, tunable=True),
        real("k4_1_s", "parameter", "gain K4 of the pitch-rate loop [1/s]", start=float(DEFAULT_GAINS[3]), min=0.0, tunable=True),
        integer("variant", "parameter", "0 = exact algebra (default), 1 = the thesis's small-angle fits",
                start=0, min=0, max=1),
        boolean("saturation_aware", "parameter", "solve step 1 with phi limited to its range", start=True),
        real("moment_cap_rad", "parameter", "elevator margin of the throttle moment cap [rad] (a"
             " scenario may give moment_cap_deg); 0: off", start=float(CONTROLLER_PARAMETERS["moment_cap_rad"]),
             min=0.0),
        boolean("limit_aware", "parameter", "beyond the thesis: the limit-aware law (observer, command shaping,"
                " altitude protection, engine limit); false: the thesis's law alone", start=True),
        boolean("observer", "parameter", "limit-aware law: model matching by the disturbance observer", start=True),
        integer("observer_init", "parameter", "limit-aware law: 0 = the observer starts on a plant at rest"
                " (a trim), 1 = with no mismatch", start=0, min=0, max=1),
        _fixed("observer_bandwidth_mach_1_s", "observer bandwidth of the Mach channel [1/s]", _L[0], min=1e-6),
        _fixed("observer_bandwidth_gamma_1_s", "observer bandwidth of the flight-path channel [1/s]", _L[1], min=1e-6),
        _fixed("observer_bandwidth_q_1_s", "observer bandwidth of the pitch-rate channel [1/s]", _L[2], min=1e-6),
        boolean("command_shaping", "parameter", "limit-aware law: rate/acceleration-limited references and"
                " the altitude protection", start=True),
        _fixed("gamma_rate_limit_rad_s", "rate limit of the flight-path reference [rad/s]",
               _G.gamma_rate_limit_rad_s, min=1e-9),
        _fixed("gamma_accel_limit_rad_s2", "acceleration limit of the flight-path reference [rad/s2]",
               _G.gamma_accel_limit_rad_s2, min=1e-9),
        _fixed("mach_rate_limit_1_s", "rate limit of the Mach reference [1/s]", _G.mach_rate_limit_1_s, min=1e-9),
        _fixed("mach_accel_limit_1_s2", "acceleration limit of the Mach reference [1/s2]",
               _G.mach_accel_limit_1_s2, min=1e-9),
        boolean("altitude_protection", "parameter", "limit-aware law: level off below the ceiling (the"
                " vehicle can still hold its Mach at full throttle) and above the floor", start=True),
        _fixed("altitude_gain_1_s", "gain of the altitude protection (levels off with 1/gain) [1/s]",
               _G.altitude_gain_1_s, min=1e-9),
        _fixed("altitude_hold_gain_1_s", "gain of the altitude track (drift-free flight-path command;"
               " 0: off) [1/s]", _G.altitude_hold_gain_1_s, min=0.0),
        _fixed("altitude_decel_m_s2", "vertical deceleration the altitude protection plans with [m/s2]",
               _G.altitude_decel_m_s2, min=1e-9),
        _fixed("ceiling_phi_margin", "thrust reserve of the ceiling: the level trim there needs 1.1 minus"
               " this fuel-to-air ratio [-]", DEFAULT_CEILING_PHI_MARGIN, min=0.0, max=0.2),
        boolean("engine_limit", "parameter", "limit-aware law: the thermal-choking boundary phi_max(M, alpha, h)"
                " bounds step 1's fuel-to-air ratio", start=True),
        boolean("trim_offset", "parameter", "thesis law only (limit_aware = false): at initialization, offset the"
                " law (in CDM input coordinates) so that its commands equal trim_elevator_rad /"
                " trim_fuel_air_ratio at the measured trim", start=False),
        real("trim_elevator_rad", "parameter", "the plant's trim elevator [rad] (used with trim_offset;"
             " the master links it from the plant's trim_elevator_rad)", start=0.0),
        real("trim_fuel_air_ratio", "parameter", "the plant's trim fuel-to-air ratio [-] (used with"
             " trim_offset; the master links it from the plant's trim_fuel_air_ratio)", start=0.75),
        real("trim_offset_elevator_rad", "output", "the captured elevator offset d_e [rad] (0: off)",
             depends_on=(), initial_depends_on=_INIT),
        real("trim_offset_fuel_air_ratio", "output", "the captured fuel-to-air ratio offset d_phi [-] (0: off)",
             depends_on=(), initial_depends_on=_INIT),
    )
    STATE_ATTRIBUTES = ("_warm", "_offset")
    FEEDTHROUGH = True
    REAL_BLOCK = _STEP_REALS + ("trim_offset_elevator_rad", "trim_offset_fuel_air_ratio")

    @property
    def _warm(self) -> dict:
        """The law's state (warm start; observer and filter of the limit-aware law), read only
        when the FMU state is saved: not copied at every step."""
        return self._ctrl.get_state() if self._ctrl is not None else self._restored_warm

    @_warm.setter
    def _warm(self, state: dict) -> None:
        self._restored_warm = state

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._ctrl = None
        self._built_with: tuple = ()
        #: a state restored by setFMUstate, until the law takes it (on_state_restored)
        self._restored_warm: dict = {}
        #: the captured trim offset (d_elevator_rad, d_fuel_air_ratio, iterations, residual), None: off
        self._offset: tuple | None = None

    def _settings(self) -> tuple:
        """What the law was built from (a change rebuilds it)."""
        return _read_parameters(self) + (self._offset,)

    def _law_settings(self) -> dict:
        return {n: getattr(self, n) for n in CONTROLLER_PARAMETERS}

    def _imc(self) -> ImcController:
        """The thesis's law with this FMU's settings (for the trim offset)."""
        return build_controller({**self._law_settings(), "limit_aware": False})

    def _build(self) -> None:
        if self.limit_aware:
            if self.trim_offset:
                raise ValueError("trim_offset=true applies to the thesis law only (limit_aware=false): the"
                                 " limit-aware law's observer removes the start transient itself")
            law = build_controller(self._law_settings())
        else:
            law = self._imc()
            if self._offset is not None:
                law = TrimOffsetImc(law, TrimOffset(*self._offset))
        self._ctrl = law
        self._built_with = self._settings()
        self.trim_offset_elevator_rad = 0.0 if self._offset is None else float(self._offset[0])
        self.trim_offset_fuel_air_ratio = 0.0 if self._offset is None else float(self._offset[1])

    def _capture_offset(self) -> None:
        """Solve the trim offset at the inputs present at initialization (the trim)."""
        c = solve_trim_offset(self._imc(), self.mach, self.flight_path_angle_rad, self.alpha_rad,
                              self.pitch_rate_rad_s, self.altitude_m, (self.eta1_m, self.eta2_m, self.eta3_m),
                              self.trim_elevator_rad, self.trim_fuel_air_ratio)
        self._offset = (c.offset.elevator_rad, c.offset.fuel_air_ratio, c.offset.iterations, c.offset.residual)
        self.log_info(f"trim offset captured: d_elevator {c.offset.elevator_rad:.6g} rad, d_fuel_air_ratio "
                      f"{c.offset.fuel_air_ratio:.6g} ({c.offset.iterations} iterations, residual "
                      f"{c.offset.residual:.2g})")

    def _measurement(self) -> Measurement:
        return Measurement(self.mach, self.flight_path_angle_rad, self.alpha_rad, self.pitch_rate_rad_s,
                           self.altitude_m, (self.eta1_m, self.eta2_m, self.eta3_m), self.elevator_rad,
                           self.fuel_air_ratio)

    def _evaluate(self, step_size: float | None) -> None:
        """Outputs from the current inputs; with the limit-aware law, ``step_size`` None: at the
        internal state (initialization), else after advancing it over the step."""
        c = self._ctrl
        if self.limit_aware:
            # the flat output vector (LimitAwareImc.step_vector): no output objects per step
            o = c.step_vector(self.mach, self.flight_path_angle_rad, self.alpha_rad, self.pitch_rate_rad_s,
                              self.altitude_m, self.eta1_m, self.eta2_m, self.eta3_m, self.elevator_rad,
                              self.fuel_air_ratio, self.mach_ref, self.gamma_ref_rad, step_size)
            self._real_block[:_N_STEP_REALS] = (o[0], o[1], o[4], o[5], o[6], o[7], o[11], o[14], o[15],
                                                o[16], o[17], o[18], o[19], o[20], o[10], o[22])
            self.limit_flags = int(o[23])
            flags = int(o[13])
            self.iterations = int(o[12])
            self.flags = flags
            self.elevator_cmd_beyond_limit = abs(o[0]) > _ELEVATOR_TRAVEL_RAD
            self.fuel_air_ratio_cmd_beyond_limit = not (_PHI_LO <= o[8] <= _PHI_HI)
            self.singular = bool(flags & _SINGULAR)
            return
        out = c.evaluate(self.mach, self.flight_path_angle_rad, self.alpha_rad, self.pitch_rate_rad_s,
                         self.altitude_m, (self.eta1_m, self.eta2_m, self.eta3_m), self.mach_ref,
                         self.gamma_ref_rad, phi_measured=self.fuel_air_ratio)
        self.limit_flags = 0
        # every step output in one assignment (REAL_BLOCK order)
        self._real_block[:_N_STEP_REALS] = (
            out.elevator_cmd_rad, out.fuel_air_ratio_cmd, out.alpha_ref_rad, out.q_ref_rad_s,
            out.delta_e_zeta_rad, out.delta_e_psi_rad, out.residual_4_79, self.mach_ref, self.gamma_ref_rad,
            self.mach_ref, self.gamma_ref_rad, 0.0, 0.0, 0.0, out.phi_upper_bound, NO_CEILING_ALTITUDE_M)
        self.iterations = int(out.iterations)
        self.flags = int(out.flags)
        self.elevator_cmd_beyond_limit = abs(out.elevator_cmd_rad) > _ELEVATOR_TRAVEL_RAD
        self.fuel_air_ratio_cmd_beyond_limit = not (_PHI_LO <= out.fuel_air_ratio_unconstrained <= _PHI_HI)
        self.singular = bool(out.flags & _SINGULAR)

    def refresh_outputs(self) -> None:
        """Direct feedthrough: the outputs at the current inputs and internal state, the state
        (warm start, observer, filter) left as it was."""
        if self._ctrl is None:
            return
        saved = self._ctrl.get_state()
        self._evaluate(None)
        self._ctrl.set_state(saved)

    def initialize(self) -> None:
        self._offset = None
        if self.trim_offset and not self.limit_aware:
            self._capture_offset()
        self._build()
        if self.limit_aware:
            self._ctrl.initialize(self._measurement(), self.mach_ref, self.gamma_ref_rad)
        self._evaluate(None)

    def step(self, current_time: float, step_size: float) -> bool:
        if self._ctrl is None:
            self._build()
        self._evaluate(step_size)
        return True

    def on_tunable_changed(self, names: list[str]) -> None:
        """A gain was changed between steps: rebuild the law, keep its state."""
        if self._ctrl is not None:
            warm = self._ctrl.get_state()  # the captured trim offset is kept
            self._build()
            self._ctrl.set_state(warm)

    def on_state_restored(self) -> None:
        # rebuild (refit the driver functions, ~7 ms) only if the restored gains or options
        # differ from those the law was built with: a variable-step master restores the state
        # at every communication step
        if self._ctrl is None or self._built_with != self._settings():
            self._build()
        self._ctrl.set_state(self._restored_warm)
