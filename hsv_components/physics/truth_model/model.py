"""The truth model: :class:`TruthModel`, its parameters packed into the constant vector, its
derivative, loads and integration steps, plain Python or compiled.
"""
from __future__ import annotations

import math

import numpy as np

from ..atmosphere import ATMOSPHERE_CODES, atmosphere_function
from ...integrators import (ADAPTIVE_H_MAX_S, DEFAULT_H_MAX_S, DEFAULT_PAIR, KERNEL_FUNCTIONS, PAIRS,
                            adaptive_atol, bind_pair, bind_rk4, bind_to_model, embedded_pair, hold_error,
                            rk4_advance, substeps)
from ...jit import JIT_ENABLED, KernelDomainError, compile_kernel, error_hook_kernel
from ..params import VehicleParameters, default_parameters
from ...state import N_MODES, N_STATES, InputIndex, StateIndex
from ..structure import modal_model
from .layout import (CONSTANTS, ERR_ALPHA, ERR_ALTITUDE, ERR_ELEVATOR, ERR_MACH, ERR_PHI,
                     INPUT_LIMIT_TOLERANCE, N_PLUME_NODES, TruthModelLoads, domain_error,
                     interp_table)
from .stages import (STAGES, truth_model_derivatives, truth_model_load_values, truth_model_loads,
                     truth_model_stages)

_S = StateIndex
_I = InputIndex
_KERNELS: dict = {}
_PY_RK4 = bind_rk4(truth_model_derivatives)
_PY_PAIRS = {key: bind_pair(truth_model_derivatives, key) for key in PAIRS}
_PY_HOLD_ERROR = bind_to_model(hold_error, truth_model_derivatives)


def compiled_kernels() -> dict:
    """The compiled truth-model kernels (built on first use; empty without numba)."""
    if not _KERNELS and JIT_ENABLED:
        from .. import aerodynamics, atmosphere, gasdynamics, propulsion
        bindings = dict(gasdynamics.KERNEL_VARIANTS)
        bindings.update(atmosphere.KERNEL_VARIANTS)
        bindings["domain_error"] = error_hook_kernel
        bindings["choking_error"] = error_hook_kernel
        bindings["model_derivatives"] = truth_model_derivatives
        funcs = list(gasdynamics.KERNEL_HELPERS) + list(atmosphere.KERNEL_HELPERS) + [
            aerodynamics.turn_flow, aerodynamics.plume_pressure_integrals,
            aerodynamics.skin_friction_stress, propulsion.scramjet, interp_table, *STAGES,
            truth_model_stages, truth_model_loads, truth_model_load_values, truth_model_derivatives,
            rk4_advance, *KERNEL_FUNCTIONS]
        _KERNELS.update(compile_kernel(funcs, bindings, tag="truth_model"))
    return _KERNELS


class TruthModel:
    """The truth model for one parameter record; call :meth:`derivatives` as ``f(t, x, u)``.

    Parameters
    ----------
    params : VehicleParameters, optional
        Defaults to :func:`~hsv_components.physics.params.default_parameters` (the calibrated set).
    check_envelope : bool
        Raise :class:`~hsv_components.errors.EnvelopeError` outside thesis Table 2.2
        (default True).
    check_inputs : bool
        Raise :class:`~hsv_components.errors.InputLimitError` for inputs outside Table 2.1
        (default True).  Never clipped.
    jit : bool, optional
        Use the compiled kernel (default: when numba is available, :data:`JIT_ENABLED`).
        The plain-Python path gives the same numbers and raises the same errors.
    """

    def __init__(self, params: VehicleParameters | None = None, *, check_envelope: bool = True,
                 check_inputs: bool = True, jit: bool | None = None):
        p = params if params is not None else default_parameters()
        self.params = p
        self.check_envelope = check_envelope
        self.check_inputs = check_inputs
        self._atmosphere = atmosphere_function(p.atmosphere)
        L, lf, ln = p.length_m, p.forebody_length_m, p.engine_length_m
        tu, tl = p.upper_forebody_angle_rad, p.lower_forebody_angle_rad
        xcg, zcg = p.cg_x_m, p.cg_z_m
        self.z_corner_m = -lf * math.tan(tl)
        self.x_exit_m = lf + ln
        self.z_tail_m = L * math.tan(tu)
        self.z_cowl_m = self.z_corner_m - p.inlet_height_m
        self.z_engine_m = self.z_corner_m - 0.5 * p.inlet_height_m
        dx_aft = L - self.x_exit_m
        dz_aft = self.z_tail_m - self.z_corner_m
        #: lower aftbody inclination to the body axis (closed tail) [rad]
        self.aft_angle_rad = math.atan2(dz_aft, dx_aft)
        self.aft_surface_length_m = math.hypot(dx_aft, dz_aft)
        #: tau_2 of Bolender--Doman: the aftbody angle relative to the upper surface
        self.tau2_rad = self.aft_angle_rad - tu
        z_upper_cg = xcg * math.tan(tu)
        mm = modal_model(p)
        self.modal = mm
        shape = [[float(mm.shape(i, xs_)) for i in range(N_MODES)]
                 for xs_ in (0.0, lf, self.x_exit_m, L, p.elevator_x_m)]
        tabs = [mm.cumulative_table(i) for i in range(N_MODES)]
        xs = tabs[0][0]
        cum_x0, cum_dx = float(xs[0]), float(xs[1] - xs[0])
        cum = [[float(v) for v in t[1]] for t in tabs]
        nodes, weights = np.polynomial.legendre.leggauss(N_PLUME_NODES)
        s_frac = 0.5 * (nodes + 1.0)
        x_nodes = self.x_exit_m + s_frac * dx_aft
        # weight_j * phi_i(x_j) * (ds = L_s/2 d(node)) folded together, mode-major
        plume_w = [float(0.5 * self.aft_surface_length_m * weights[j] * mm.shape(i, x_nodes[j]))
                   for i in range(N_MODES) for j in range(N_PLUME_NODES)]
        omega = p.mode_frequencies_rad_s
        zeta = p.mode_damping_ratios
        record = dict(
            CHECK_ENVELOPE=1.0 if check_envelope else 0.0,
            CHECK_INPUTS=1.0 if check_inputs else 0.0,
            ATMOSPHERE_CODE=float(ATMOSPHERE_CODES[p.atmosphere]),
            FLEXIBLE=1.0 if p.flexible else 0.0,
            INLET_SHOCK=1.0 if p.inlet_turning_shock else 0.0,
            EARTH_CURVATURE=1.0 if p.earth_curvature else 0.0,
            MACH_LO=p.mach_range[0], MACH_HI=p.mach_range[1],
            ALTITUDE_LO_M=p.altitude_range_m[0], ALTITUDE_HI_M=p.altitude_range_m[1],
            ALPHA_LO_RAD=p.alpha_range_rad[0], ALPHA_HI_RAD=p.alpha_range_rad[1],
            ELEVATOR_LO_RAD=p.elevator_range_rad[0], ELEVATOR_HI_RAD=p.elevator_range_rad[1],
            FUEL_AIR_LO=p.fuel_air_ratio_range[0], FUEL_AIR_HI=p.fuel_air_ratio_range[1],
            FOREBODY_LENGTH_M=lf, ENGINE_LENGTH_M=ln, LENGTH_M=L, TAU_UPPER_RAD=tu,
            TAU_LOWER_RAD=tl, CG_X_M=xcg, COWL_Z_M=self.z_cowl_m, EXIT_X_M=self.x_exit_m,
            AFT_ANGLE_RAD=self.aft_angle_rad, AFT_SURFACE_LENGTH_M=self.aft_surface_length_m,
            LOWER_FOREBODY_PANEL_M=lf / math.cos(tl),
            UPPER_FOREBODY_PANEL_M=xcg / math.cos(tu),
            UPPER_AFTBODY_PANEL_M=(L - xcg) / math.cos(tu),
            LIP_LO_M=p.cowl_lip_range_m[0], LIP_HI_M=p.cowl_lip_range_m[1],
            ELEVATOR_CHORD_M=p.elevator_chord_m,
            # panel reference points relative to the c.g.
            ARM_LOWER_FOREBODY_X_M=0.5 * lf - xcg, ARM_LOWER_FOREBODY_Z_M=0.5 * self.z_corner_m - zcg,
            ARM_UPPER_FOREBODY_X_M=0.5 * xcg - xcg, ARM_UPPER_FOREBODY_Z_M=0.5 * z_upper_cg - zcg,
            ARM_UPPER_AFTBODY_X_M=0.5 * (xcg + L) - xcg,
            ARM_UPPER_AFTBODY_Z_M=0.5 * (z_upper_cg + self.z_tail_m) - zcg,
            ARM_INLET_X_M=lf - xcg, ARM_INLET_Z_M=self.z_engine_m - zcg,
            ARM_EXIT_X_M=self.x_exit_m - xcg, ARM_EXIT_Z_M=self.z_engine_m - zcg,
            ARM_AFTBODY_START_X_M=self.x_exit_m - xcg, ARM_AFTBODY_START_Z_M=self.z_corner_m - zcg,
            ARM_ELEVATOR_X_M=p.elevator_x_m - xcg, ARM_ELEVATOR_Z_M=p.elevator_z_m - zcg,
            ARM_COWL_Z_M=self.z_cowl_m - zcg,
            DIFFUSER_AREA_RATIO=p.diffuser_area_ratio, NOZZLE_AREA_RATIO=p.nozzle_area_ratio,
            COMBUSTION_EFFICIENCY=p.dispersed_combustion_efficiency,
            STOICH_FUEL_AIR_RATIO=p.stoichiometric_fuel_air_ratio,
            HEATING_VALUE_J_KG=p.fuel_heating_value_J_kg,
            SKIN_FRICTION_FACTOR=p.skin_friction_factor, WALL_TEMPERATURE_K=p.wall_temperature_K,
            # the dispersed mass and inertia (mass_multiplier, pitch_inertia_multiplier)
            INV_MASS_M_KG=1.0 / p.dispersed_mass_kg_m,
            INV_PITCH_INERTIA_1_KG_M=1.0 / p.pitch_inertia_kg_m2_m,
            GRAVITY_M_S2=p.gravity_m_s2, EARTH_RADIUS_M=p.earth_radius_m,
            CUM_X0_M=cum_x0, CUM_DX_M=cum_dx,
            SHAPE_NOSE=shape[0], SHAPE_CORNER=shape[1], SHAPE_EXIT=shape[2], SHAPE_TAIL=shape[3],
            SHAPE_ELEVATOR=shape[4],
            SLOPE_ELEVATOR_1_M=[float(mm.slope(i, p.elevator_x_m)) for i in range(N_MODES)],
            MEAN_SHAPE_LOWER_FOREBODY=[mm.mean_shape(i, 0.0, lf) for i in range(N_MODES)],
            MEAN_SHAPE_UPPER_FOREBODY=[mm.mean_shape(i, 0.0, xcg) for i in range(N_MODES)],
            MEAN_SHAPE_UPPER_AFTBODY=[mm.mean_shape(i, xcg, L) for i in range(N_MODES)],
            CUM_SHAPE_EXIT_M=[interp_table(self.x_exit_m, cum_x0, cum_dx, cum[i]) for i in range(N_MODES)],
            INV_MODAL_MASS_M_KG=[1.0 / mm.modal_mass_kg_m[i] for i in range(N_MODES)],
            OMEGA2_RAD2_S2=[omega[i] * omega[i] for i in range(N_MODES)],
            TWO_ZETA_OMEGA_RAD_S=[2.0 * zeta[i] * omega[i] for i in range(N_MODES)],
            PLUME_S=[float(v) for v in s_frac], PLUME_WEIGHT_M=plume_w,
            THRUST_MULTIPLIER=p.thrust_multiplier, LIFT_MULTIPLIER=p.lift_multiplier,
            LIFT_INCREMENT=p.lift_multiplier - 1.0, DRAG_INCREMENT=p.drag_multiplier - 1.0,
            MOMENT_INCREMENT=p.pitch_moment_multiplier - 1.0,
        )
        c = CONSTANTS.pack(record)
        self._c = c
        self._cum = [v for row in cum for v in row]  # flat, mode-major
        self._c_arr = np.array(c)
        self._cum_arr = np.array(self._cum)
        kernels = compiled_kernels() if (JIT_ENABLED if jit is None else jit) else {}
        if jit and not kernels:
            raise ValueError("TruthModel(jit=True): numba is not available (or HSV_COSIM_JIT=0)")
        self.jit = bool(kernels)
        self._k_loads = kernels.get("truth_model_load_values")
        self._k_deriv = kernels.get("truth_model_derivatives")
        self._k_rk4 = kernels.get("rk4_advance")
        self._k_hold = kernels.get("hold_error")
        self._k_pairs = {key: kernels.get(p.function) for key, p in PAIRS.items()} if kernels else {}

    # ------------------------------------------------------------------------------------

    def atmosphere_state(self, altitude_m: float) -> tuple[float, float, float, float]:
        """The state of the vehicle's atmosphere model at an altitude.

        Parameters
        ----------
        altitude_m : float
            Geometric altitude [m].

        Returns
        -------
        tuple of float
            (T [K], p [Pa], rho [kg/m^3], a [m/s]): temperature, pressure, density and speed
            of sound of the model named by ``params.atmosphere``.
        """
        return self._atmosphere(altitude_m)
    def check_state(self, velocity_m_s: float, alpha_rad: float, altitude_m: float,
                    speed_of_sound_m_s: float) -> None:
        """Raise :class:`EnvelopeError` if (M, h, alpha) is outside thesis Table 2.2.

        Parameters
        ----------
        velocity_m_s : float
            Airspeed [m/s].
        alpha_rad : float
            Angle of attack [rad].
        altitude_m : float
            Geometric altitude [m].
        speed_of_sound_m_s : float
            Speed of sound at ``altitude_m`` [m/s] (gives M).

        Raises
        ------
        EnvelopeError
            For Mach, altitude or alpha outside thesis Table 2.2.
        """
        p = self.params
        mach = velocity_m_s / speed_of_sound_m_s
        for code, value, (lo, hi) in ((ERR_MACH, mach, p.mach_range),
                                      (ERR_ALTITUDE, altitude_m, p.altitude_range_m),
                                      (ERR_ALPHA, alpha_rad, p.alpha_range_rad)):
            if not (lo <= value <= hi):
                domain_error(code, value, lo, hi)

    def check_input(self, elevator_rad: float, fuel_air_ratio: float) -> None:
        """Raise :class:`InputLimitError` if an input is outside thesis Table 2.1 (never clipped).

        Parameters
        ----------
        elevator_rad : float
            Elevator deflection [rad].
        fuel_air_ratio : float
            Fuel-air ratio [-].

        Raises
        ------
        InputLimitError
            For an input outside thesis Table 2.1 (beyond the input tolerance).
        """
        p = self.params
        tol = INPUT_LIMIT_TOLERANCE
        for code, value, (lo, hi) in ((ERR_ELEVATOR, elevator_rad, p.elevator_range_rad),
                                      (ERR_PHI, fuel_air_ratio, p.fuel_air_ratio_range)):
            if not (lo - tol <= value <= hi + tol):
                domain_error(code, value, lo, hi)

    # ------------------------------------------------------------------------------------
    def _evaluate(self, v: float, alpha: float, h: float, de: float, phi: float,
                  e1: float, e2: float, e3: float) -> tuple:
        """The loads in the order of :data:`LOAD_FIELDS`: :func:`truth_model_load_values`
        compiled, or :func:`truth_model_loads` in plain Python (which raises the named error)."""
        if self._k_loads is not None:
            try:
                return self._k_loads(self._c_arr, self._cum_arr, v, alpha, h, de, phi, e1, e2, e3)
            except (KernelDomainError, ZeroDivisionError):
                pass  # re-run in Python for the error that names the quantity
        return truth_model_loads(self._c, self._cum, v, alpha, h, de, phi, e1, e2, e3)

    def loads(self, x, u) -> TruthModelLoads:
        """All forces and diagnostics at state ``x`` and input ``u`` (see :class:`TruthModelLoads`).

        Parameters
        ----------
        x : array_like
            State, shape (11,), in the order of :data:`~hsv_components.state.STATE_NAMES` (SI).
        u : array_like
            Input, shape (2,): elevator [rad], fuel-air ratio [-].

        Returns
        -------
        TruthModelLoads
            Thrust, lift, drag [N/m], pitch moment [N m/m], modal forces [m/s^2] and the
            diagnostics.

        Raises
        ------
        EnvelopeError, InputLimitError, OutOfDomainError
            Where the state or the input leaves the envelope, the input limits or a flow regime
            (when the model checks them), with the quantity named.
        """
        r = self._evaluate(float(x[_S.VELOCITY]), float(x[_S.ALPHA]), float(x[_S.ALTITUDE]),
                           float(u[_I.ELEVATOR]), float(u[_I.FUEL_AIR_RATIO]),
                           float(x[_S.ETA1]), float(x[_S.ETA2]), float(x[_S.ETA3]))
        return TruthModelLoads.from_kernel(r)

    def derivatives(self, t: float, x, u, params=None) -> np.ndarray:
        """State derivative of thesis Eq. 2.1--2.6 (python-control's ``f(t, x, u, params)``).

        Parameters
        ----------
        t : float
            Time [s] (the model is autonomous).
        x : array_like, shape (11,)
            State, see :mod:`hsv_components.state`.
        u : array_like, shape (2,)
            [elevator_rad, fuel_air_ratio].
        params : ignored
            The parameter record is bound at construction.

        Returns
        -------
        numpy.ndarray, shape (11,)
            d x / d t in SI.

        Raises
        ------
        EnvelopeError, InputLimitError, OutOfDomainError
            Outside the envelope, the input limits or a flow regime; never NaN.
        """
        out = np.empty(N_STATES)
        if self._k_deriv is not None:
            xa = x if (type(x) is np.ndarray and x.dtype == np.float64) else np.asarray(x, dtype=float)
            ua = u if (type(u) is np.ndarray and u.dtype == np.float64) else np.asarray(u, dtype=float)
            try:
                self._k_deriv(self._c_arr, self._cum_arr, xa, ua, out)
                return out
            except (KernelDomainError, ZeroDivisionError):
                pass  # re-run in Python for the error that names the quantity
        xs = [float(v) for v in x]
        us = [float(v) for v in u]
        truth_model_derivatives(self._c, self._cum, xs, us, out)
        return out

    __call__ = derivatives

    def hold_error(self, x, u_held, u_now, h_s: float) -> np.ndarray:
        """The local error of holding ``u_held`` over the step of ``h_s`` that ended at ``x``,
        when the input should have moved linearly to ``u_now``
        (:func:`hsv_components.integrators.hold_error`: three derivative evaluations in one
        compiled call).

        Parameters
        ----------
        x : array_like
            State at the end of the step, shape (11,) (SI).
        u_held, u_now : array_like
            The input held over the step and the input now, shape (2,).
        h_s : float
            The step [s].

        Returns
        -------
        numpy.ndarray
            The error per state, shape (11,) (SI).

        Raises
        ------
        EnvelopeError, InputLimitError, OutOfDomainError
            Where a derivative leaves the envelope, the input limits or a flow regime; never NaN.
        """
        out = np.empty(N_STATES)
        if self._k_hold is not None:
            try:
                # x is not modified (the kernel works on copies): no copy of a float64 array
                self._k_hold(self._c_arr, self._cum_arr, np.asarray(x, dtype=float), np.asarray(u_held, dtype=float),
                             np.asarray(u_now, dtype=float), float(h_s), out)
                return out
            except (KernelDomainError, ZeroDivisionError):
                pass  # re-run in Python for the error that names the quantity
        res = [0.0] * N_STATES
        _PY_HOLD_ERROR(self._c, self._cum, [float(v) for v in x], [float(v) for v in u_held],
                       [float(v) for v in u_now], float(h_s), res)
        out[:] = res
        return out

    def advance_adaptive(self, x, u, h_s: float, rtol: float = 1e-8, h_try_s: float = 0.0,
                         h_max_s: float = ADAPTIVE_H_MAX_S, pair: str = DEFAULT_PAIR,
                         ) -> tuple[np.ndarray, float, tuple[int, int, int]]:
        """The state after ``h_s`` with ``u`` held by an embedded Runge--Kutta pair under error
        control (``pair`` a key of :data:`hsv_components.integrators.PAIRS`: ``"dopri54"``,
        Dormand--Prince 5(4), the default, :func:`~hsv_components.integrators.dopri54_advance`;
        ``"tsit54"``, Tsitouras 5(4), :func:`~hsv_components.integrators.tsit54_advance`; absolute
        tolerance rtol x :data:`~hsv_components.integrators.ADAPTIVE_STATE_SCALE`), landing exactly on ``h_s``.

        Parameters
        ----------
        x : array_like
            State, shape (11,), in the order of :data:`~hsv_components.state.STATE_NAMES` (SI).
        u : array_like
            Input, shape (2,): elevator [rad], fuel-air ratio [-].
        h_s : float
            Interval [s], finite and > 0.
        rtol : float, optional
            Relative tolerance, in (0, 1).
        h_try_s : float, optional
            First step to try [s] (<= 0: chosen by the integrator).
        h_max_s : float, optional
            Largest step [s].
        pair : str, optional
            The embedded pair, a key of :data:`~hsv_components.integrators.PAIRS`.

        Returns
        -------
        (state, h_next_s, (accepted, rejected, evaluations))
            ``h_next_s`` is the step to start the next call with (``h_try_s``).

        Raises the model's named error where a step leaves the model's domain.
        """
        if not (h_s > 0.0 and math.isfinite(h_s)):
            raise ValueError(f"advance_adaptive: h_s={h_s!r} must be a finite number > 0")
        if not (0.0 < rtol < 1.0):
            raise ValueError(f"advance_adaptive: rtol={rtol!r} must be in (0, 1)")
        tab = embedded_pair(pair)
        atol = adaptive_atol(rtol)
        kernel = self._k_pairs.get(tab.key)
        if kernel is not None:
            xa = np.array(x, dtype=float)
            ua = np.array(u, dtype=float)
            out = np.empty(N_STATES)
            stats = np.zeros(3)
            try:
                h_next = kernel(self._c_arr, self._cum_arr, xa, ua, h_s, rtol, atol, h_try_s, h_max_s, out,
                                stats)
                return out, float(h_next), (int(stats[0]), int(stats[1]), int(stats[2]))
            except (KernelDomainError, ZeroDivisionError):
                pass  # re-run in Python for the error that names the quantity
        out = [0.0] * N_STATES
        stats = [0.0, 0.0, 0.0]
        h_next = _PY_PAIRS[tab.key](self._c, self._cum, [float(v) for v in x], [float(v) for v in u], h_s,
                                    rtol, atol.tolist(), h_try_s, h_max_s, out, stats)
        return np.array(out), float(h_next), (int(stats[0]), int(stats[1]), int(stats[2]))

    def advance(self, x, u, h_s: float, h_max_s: float = DEFAULT_H_MAX_S) -> np.ndarray:
        """The state after ``h_s`` seconds with ``u`` held: RK4 in equal steps <= ``h_max_s``
        (:mod:`hsv_components.integrators`), landing exactly on ``h_s``.

        Raises the model's named error if any internal step leaves the envelope, the input
        limits or a flow regime; ``x`` is not modified.

        Parameters
        ----------
        x : array_like
            State, shape (11,), in the order of :data:`~hsv_components.state.STATE_NAMES` (SI).
        u : array_like
            Input, shape (2,): elevator [rad], fuel-air ratio [-].
        h_s : float
            Interval [s], finite and > 0.
        h_max_s : float, optional
            Largest RK4 step [s].

        Returns
        -------
        numpy.ndarray
            The state after ``h_s``, shape (11,).

        Raises
        ------
        ValueError
            If ``h_s`` is not a finite number > 0.
        EnvelopeError, InputLimitError, OutOfDomainError
            Where the state or the input leaves the envelope, the input limits or a flow regime
            (when the model checks them), with the quantity named.
        """
        if not (h_s > 0.0 and math.isfinite(h_s)):
            raise ValueError(f"advance: h_s={h_s!r} must be a finite number > 0")
        n = substeps(h_s, h_max_s)
        if self._k_rk4 is not None:
            xa = np.array(x, dtype=float)
            ua = np.array(u, dtype=float)
            out = np.empty(N_STATES)
            try:
                self._k_rk4(self._c_arr, self._cum_arr, xa, ua, h_s, n, out)
                return out
            except (KernelDomainError, ZeroDivisionError):
                pass  # re-run in Python for the error that names the quantity
        out = [0.0] * N_STATES
        _PY_RK4(self._c, self._cum, [float(v) for v in x], [float(v) for v in u], h_s, n, out)
        return np.array(out)
