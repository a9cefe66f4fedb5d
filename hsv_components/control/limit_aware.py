r"""The limit-aware IMC controller: the thesis's law, matched to the plant, inside its limits.

Beyond the thesis (every part switchable; the thesis's law is
:class:`~hsv_components.control.imc.ImcController` alone).  One controller call:

1. **design model at the measured state** (:meth:`ImcController.prepare`);
2. **model matching**: a disturbance observer (:mod:`~hsv_components.control.observer`)
   estimates the CDM's mismatch on M_dot, gamma_dot and Q_dot from the measured outputs and
   the measured actuator positions; the law inverts ``CDM + estimate``;
3. **command shaping** (:mod:`~hsv_components.control.governor`): the commands are limited
   to the envelope, the flight-path command is limited by the ceiling and the floor, and both
   pass a rate- and acceleration-limited filter whose rates are fed forward;
4. **limits in the law**: step 1's phi range is the throttle range (Table 2.1) narrowed by the
   throttle moment cap (elevator headroom) and by the engine limit, thermal choking as a
   boundary ``phi_max(M, alpha, h)`` fitted to the truth model with a margin
   (:mod:`hsv_components.operating_points.engine_limits`); alpha_r is held inside the alpha envelope with a
   margin.  With phi at a limit step 1 drops the Mach row: the flight-path angle is held and
   the Mach number follows the thrust available (the saturation-aware step 1 of
   :mod:`~hsv_components.control.imc`);
5. **report**: the limit flags say which limit binds (:class:`LimitFlag`), among them
   :attr:`LimitFlag.THRUST_LIMITED` while the shaped Mach command is above what the engine
   gives.

The controller has internal states: the observer's xi (3) and the governor's filter (4).  The
monolithic reference integrates them as an ODE with the plant (:meth:`LimitAwareImc.rhs`); a
co-simulation slave calls :meth:`LimitAwareImc.advance` then :meth:`LimitAwareImc.output` at
each communication point (the observer's exact first-order-hold update and Heun substeps of the
filter), and saves and restores :meth:`get_state`.

One call is :func:`la_step`: scalar code on flat vectors, one source with two bindings
(:mod:`hsv_components.jit`), the law's functions of :mod:`~hsv_components.control.imc`
included -- plain Python, or compiled by numba (the default where it is installed, with the
shipped ceiling table and engine limit evaluated inside; :attr:`LimitAwareImc.jit_active`).
The compiled step returns a status where the Python step raises, and the call is then re-run
in Python for the error with its details; the outputs of both are the same to the last bit
(``tests/hsv_components/test_imc_compiled.py``).  :meth:`LimitAwareImc.advance_vector` is the
FMU's step: the flat output vector, no output objects.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntFlag
from typing import Any, Callable, NamedTuple, Sequence

from ..units import DEG
import numpy as np

from ..operating_points.engine_limits import choking_phi_max
from ..operating_points.envelope import ceiling_lookup
from ..jit import JIT_ENABLED, compile_kernel
from ..thesis import ALTITUDE_RANGE_M
from .governor import (DEFAULT_GOVERNOR, CommandGovernor, GovernorFlag, GovernorSettings, climb_rate_limit,
                       governor_filter, governor_advance, governor_gamma_for_law, governor_limit_commands,
                       governor_rates)
from .imc import (N_LAW_CONSTANTS, N_LAW_OUTPUTS, N_LAW_PARTS, P_VELOCITY, ImcController, ImcFlag, ImcOutput, law_output,
                  law_evaluate_at, law_kernel_functions, law_prepare, law_rates)
from .observer import (DEFAULT_OBSERVER_BANDWIDTHS_1_S, OBSERVER_INIT_MODES, DisturbanceObserver,
                       observer_channel_advance)

__all__ = ["LimitFlag", "Measurement", "LimitAwareOutput", "LimitAwareImc",
           "LIMIT_AWARE_ALPHA_REF_LIMITS_RAD", "DEFAULT_CEILING_PHI_MARGIN", "NO_CEILING_ALTITUDE_M",
           "CONTROLLER_PARAMETERS", "build_controller"]

#: alpha_r limits of the limit-aware law [rad]: Table 2.2's -5..10 deg with 1 and 2 deg of
#: margin (alpha overshoots alpha_r in a transient; high alpha also brings choking closer)
LIMIT_AWARE_ALPHA_REF_LIMITS_RAD: tuple[float, float] = (-4.0 * DEG, 8.0 * DEG)
#: thrust reserve of the ceiling: the level trim may need at most 1.1 - this of phi
DEFAULT_CEILING_PHI_MARGIN = 0.1
#: the ceiling reported when there is none below it: Table 2.2's top altitude, 135,000 ft [m]
NO_CEILING_ALTITUDE_M = ALTITUDE_RANGE_M[1]


class LimitFlag(IntFlag):
    """Bits of :attr:`LimitAwareOutput.limit_flags` (the governor's bits, and these)."""

    NONE = 0
    MACH_COMMAND_LIMITED = int(GovernorFlag.MACH_COMMAND_LIMITED)
    CEILING_ACTIVE = int(GovernorFlag.CEILING_ACTIVE)
    FLOOR_ACTIVE = int(GovernorFlag.FLOOR_ACTIVE)
    GAMMA_RATE_LIMITED = int(GovernorFlag.GAMMA_RATE_LIMITED)
    MACH_RATE_LIMITED = int(GovernorFlag.MACH_RATE_LIMITED)
    #: phi at its upper bound while the shaped Mach reference is more than 0.01 above M: the
    #: Mach command is flown at the thrust available (gamma has priority)
    THRUST_LIMITED = 1 << 25
    #: the thermal-choking boundary is the active upper phi bound
    ENGINE_LIMIT = 1 << 26
    #: phi at its lower bound while the shaped Mach reference is more than 0.01 below M
    DRAG_LIMITED = 1 << 27
    #: alpha_r held at the limit-aware alpha limits
    ALPHA_LIMIT = 1 << 28
    #: the elevator command is beyond its travel
    ELEVATOR_LIMIT = 1 << 29


_THRUST = int(LimitFlag.THRUST_LIMITED)
_ENGINE = int(LimitFlag.ENGINE_LIMIT)
_DRAG = int(LimitFlag.DRAG_LIMITED)
_ALIM = int(LimitFlag.ALPHA_LIMIT)
_ELIM = int(LimitFlag.ELEVATOR_LIMIT)
_F_HIGH = int(ImcFlag.PHI_SATURATED_HIGH)
_F_LOW = int(ImcFlag.PHI_SATURATED_LOW)
_F_ENGINE = int(ImcFlag.ENGINE_LIMIT_ACTIVE)
_F_CLAMP = int(ImcFlag.ALPHA_REF_CLAMPED)
_F_DE = int(ImcFlag.ELEVATOR_ABOVE_LIMIT | ImcFlag.ELEVATOR_BELOW_LIMIT)


class Measurement(NamedTuple):
    """What the controller measures (SI): the plant's outputs and the actuator positions."""

    mach: float
    gamma_rad: float
    alpha_rad: float
    q_rad_s: float
    altitude_m: float
    eta_m: tuple[float, float, float]
    elevator_rad: float
    fuel_air_ratio: float


class LimitAwareOutput(NamedTuple):
    """One call of the limit-aware law."""

    law: ImcOutput
    mach_ref_shaped: float
    gamma_ref_shaped_rad: float
    mach_command_limited: float
    gamma_command_limited_rad: float
    disturbance: tuple[float, float, float]
    phi_upper_bound: float
    ceiling_altitude_m: float
    limit_flags: int


@dataclass(frozen=True)
class _Settings:
    use_observer: bool
    observer_init: str
    use_governor: bool
    use_engine_limit: bool


class LimitAwareImc:
    """The limit-aware IMC controller (see the module docstring).

    Parameters
    ----------
    law : ImcController, optional
        The IMC law; default the exact variant with the default gains and
        :data:`LIMIT_AWARE_ALPHA_REF_LIMITS_RAD`.
    observer_bandwidths_1_s : 3 floats
        (l_M, l_gamma, l_Q) of the disturbance observer [1/s].
    use_observer : bool
        Model matching on (default) or off (the law inverts the CDM alone).
    observer_init : {"steady", "zero"}
        Observer start: the plant at rest (a trim) or no mismatch.
    governor : GovernorSettings
        Command shaping and altitude protection.
    use_governor : bool
        Shaping on (default) or off (the raw commands go to the law).
    ceiling : callable ``mach -> altitude_m`` or None
        The ceiling h_c(M); default the envelope map's ceiling at
        :data:`DEFAULT_CEILING_PHI_MARGIN` (:func:`hsv_components.operating_points.envelope.ceiling_table`).
    engine_limit : object with ``phi_max(mach, alpha_rad, altitude_m)``, or None
        Default the shipped thermal-choking boundary
        (:func:`hsv_components.operating_points.engine_limits.load_choking_limit`).
    use_engine_limit : bool
        The engine limit on (default) or off.
    """

    def __init__(self, law: ImcController | None = None, *,
                 observer_bandwidths_1_s: Sequence[float] = DEFAULT_OBSERVER_BANDWIDTHS_1_S,
                 use_observer: bool = True, observer_init: str = "steady",
                 governor: GovernorSettings = DEFAULT_GOVERNOR, use_governor: bool = True,
                 ceiling: Callable[[float], float] | None = None, engine_limit: Any = None,
                 use_engine_limit: bool = True):
        if law is None:
            law = ImcController(variant="exact", alpha_ref_limits_rad=LIMIT_AWARE_ALPHA_REF_LIMITS_RAD)
        if not isinstance(law, ImcController):
            raise ValueError(f"law={law!r} is not allowed: must be an ImcController")
        if observer_init not in OBSERVER_INIT_MODES:
            raise ValueError(f"observer_init={observer_init!r} is not allowed: choose one of "
                             f"{OBSERVER_INIT_MODES}")
        self.law = law
        self.observer = DisturbanceObserver(observer_bandwidths_1_s)
        if ceiling is None and use_governor and governor.altitude_protection:
            from ..operating_points.envelope import ceiling_table
            ceiling = ceiling_table(DEFAULT_CEILING_PHI_MARGIN).altitude_m
        self.governor = CommandGovernor(governor, ceiling)
        if engine_limit is None and use_engine_limit:
            from ..operating_points.engine_limits import load_choking_limit
            engine_limit = load_choking_limit()
        self.engine_limit = engine_limit if use_engine_limit else None
        self.settings = _Settings(bool(use_observer), observer_init, bool(use_governor),
                                  bool(use_engine_limit))
        self._initialized = False
        self._setup()

    def _setup(self) -> None:
        """The constants of :func:`la_step` and, with the compiled law, its kernel."""
        s, g = self.settings, self.governor
        gs = g.settings
        el = self.engine_limit
        dom = ((0.0, 0.0), (0.0, 0.0), (0.0, 0.0)) if el is None else (
            tuple(el.mach_range), tuple(el.alpha_range_rad), tuple(el.altitude_range_m))
        self._engine_domain = dom
        ceiling = g.ceiling_m
        has_ceiling = gs.altitude_protection and ceiling is not None
        k = list(self.law.kernel_constants)
        k += [float(s.use_observer), float(s.use_governor), float(el is not None),
              *self.observer.bandwidths_1_s, *g.kernel_constants, gs.substep_s, *gs.mach_command_range,
              float(gs.altitude_protection), float(has_ceiling), gs.floor_altitude_m,
              gs.altitude_decel_m_s2, gs.altitude_hold_gain_1_s, gs.altitude_hold_limit_rad,
              *dom[0], *dom[1], *dom[2], 0.0, 0.0, 0.0, 0.0]
        assert len(k) == _L_END
        #: the constants for the plain-Python path (the ceiling and the engine limit are
        #: called as objects, their values passed in)
        self._k = k
        self._kern = None
        self._st = [0.0] * _N_S
        if self.law.jit_active:
            # the compiled path evaluates the shipped tables itself (other objects: Python)
            table = getattr(ceiling, "__self__", ceiling)
            from ..operating_points.engine_limits import ChokingLimit
            from ..operating_points.envelope import CeilingTable
            if (not has_ceiling or isinstance(table, CeilingTable)) and (
                    el is None or isinstance(el, ChokingLimit)):
                ka = list(k)
                if has_ceiling:
                    ka[_L_CEIL_INSIDE], ka[_L_CEIL_OFF] = 1.0, float(len(ka))
                    ka += table.flat
                if el is not None:
                    ka[_L_ENG_INSIDE], ka[_L_ENG_OFF] = 1.0, float(len(ka))
                    ka += el.flat
                self._kern = controller_kernels().get("la_entry")
                self._ka = np.array(ka)
                self._st = np.zeros(_N_S)
                self._kout = np.empty(_N_LA_OUT)
                self._kp = np.empty(N_LAW_PARTS)

    @property
    def jit_active(self) -> bool:
        """Whether :meth:`advance`, :meth:`output` and :meth:`rhs` run compiled (numba)."""
        return self._kern is not None

    # -- state ----------------------------------------------------------------------------
    #: length of the continuous state (observer xi, governor filter and altitude track)
    N_STATES = 8

    @property
    def _xi(self) -> list[float]:
        return [float(v) for v in self._st[_S_XI:_S_XI + 3]]

    @property
    def _gov(self) -> list[float]:
        return [float(v) for v in self._st[_S_GOV:_S_GOV + 5]]

    def initialize(self, meas: Measurement, mach_ref: float | None = None,
                   gamma_ref: float | None = None) -> None:
        """Start the internal states at a measured state: the observer by ``observer_init``,
        the filter at rest on the measured Mach and flight-path angle -- or on the command, where
        the measurement lies within the start deadband of it (a measurement's noise and bias are
        not a reference step to shape: started on a noisy gamma, the filter's ramp back to the
        command would ask for alpha at dgamma_dot / G, 0.4 deg for 0.03 deg of noise).

        Parameters
        ----------
        meas : Measurement
            The measurements (M [-], gamma [rad], alpha [rad], Q [rad/s], h [m], eta [m], elevator
            [rad], fuel-to-air ratio [-]); every value finite, M > 0.
        mach_ref : float, optional
            Mach reference [-] (None: the filter starts on the measurement).
        gamma_ref : float, optional
            Flight-path angle reference [rad] (None: the filter starts on the measurement).

        Raises
        ------
        ValueError
            For a measurement that is not finite or M <= 0.
        """
        self._check(meas)
        p = self.law.prepare(meas.mach, meas.gamma_rad, meas.alpha_rad, meas.altitude_m, meas.eta_m)
        f = self.law.rates(p, meas.elevator_rad, meas.fuel_air_ratio)
        y = (meas.mach, meas.gamma_rad, meas.q_rad_s)
        mode = self.settings.observer_init if self.settings.use_observer else "zero"
        xi = self.observer.initial_state(y, f, mode)
        g = self.governor.settings
        m0, g0 = meas.mach, meas.gamma_rad
        if mach_ref is not None and abs(m0 - mach_ref) <= g.start_deadband_mach:
            m0 = float(mach_ref)
        if gamma_ref is not None and abs(g0 - gamma_ref) <= g.start_deadband_gamma_rad:
            g0 = float(gamma_ref)
        self._st[:] = xi + self.governor.initial_state(m0, g0, meas.altitude_m) + list(y) + list(f)
        self.law.reset()
        self._initialized = True

    def state_vector(self) -> list[float]:
        """The continuous state [xi (3), filter (4), altitude track (1)]."""
        return [float(v) for v in self._st[_S_XI:_S_GOV + 5]]

    def set_state_vector(self, z: Sequence[float]) -> None:
        """Set the continuous state (the reference's integrator owns it).

        Parameters
        ----------
        z : sequence of float
            The 8 continuous states: observer xi (3), then the governor (5).
        """
        self._st[_S_XI:_S_GOV + 5] = [float(z[i]) for i in range(8)]

    def get_state(self) -> dict[str, Any]:
        """Everything the next call depends on, JSON-able (an FMU's get/setFMUstate)."""
        st = [float(v) for v in self._st]
        return {"initialized": self._initialized, "xi": st[_S_XI:_S_XI + 3],
                "governor": st[_S_GOV:_S_GOV + 5], "y0": st[_S_Y0:_S_Y0 + 3],
                "f0": st[_S_F0:_S_F0 + 3], "law": self.law.get_state()}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`get_state`.

        Parameters
        ----------
        state : dict
            A record of :meth:`get_state` (``xi``, ``governor``, ``y0``, ``f0``, ``law``,
            ``initialized``).

        Raises
        ------
        ValueError
            For a state of the wrong size or with non-finite values.
        """
        vals = list(state["xi"]) + list(state["governor"]) + list(state["y0"]) + list(state["f0"])
        if len(vals) != 14 or not all(math.isfinite(float(v)) for v in vals):
            raise ValueError(f"limit-aware IMC state={state!r} is not allowed: needs finite xi (3), "
                             "governor (5), y0 (3), f0 (3)")
        self.law.set_state(state["law"])
        self._initialized = bool(state["initialized"])
        self._st[:] = [float(v) for v in vals]

    # -- one call ----------------------------------------------------------------------------
    def _check(self, meas: Measurement) -> None:
        e = meas.eta_m
        s = (meas.mach + meas.gamma_rad + meas.alpha_rad + meas.q_rad_s + meas.altitude_m + e[0]
             + e[1] + e[2] + meas.elevator_rad + meas.fuel_air_ratio)
        if s - s != 0.0 or not meas.mach > 0.0:
            bad = [f"{k}={v!r}" for k, v in meas._asdict().items()
                   if k != "eta_m" and not math.isfinite(v)]
            bad += [f"eta{i + 1}_m={v!r}" for i, v in enumerate(e) if not math.isfinite(v)]
            if not meas.mach > 0.0:
                bad.append(f"mach={meas.mach!r} (must be > 0)")
            raise ValueError("LimitAwareImc: measurements not allowed: " + ", ".join(bad)
                             + " (every input must be finite)")

    def _engine_phi_max(self, meas: Measurement) -> float:
        """The engine limit at the measured state, held inside the fit's domain (a measurement
        a little outside the envelope is the plant's concern: it stops there)."""
        (m_lo, m_hi), (a_lo, a_hi), (h_lo, h_hi) = self._engine_domain
        m = min(max(meas.mach, m_lo), m_hi)
        a = min(max(meas.alpha_rad, a_lo), a_hi)
        h = min(max(meas.altitude_m, h_lo), h_hi)
        return self.engine_limit.phi_max(m, a, h, meas.eta_m)

    def _run(self, meas: Measurement, mach_ref: float, gamma_ref: float, h_s: float,
             mode: int) -> list:
        """One :func:`la_step` (compiled where possible, else plain Python): its output vector."""
        if not (math.isfinite(mach_ref) and math.isfinite(gamma_ref)):
            raise ValueError(f"LimitAwareImc: commands not allowed: mach_ref={mach_ref!r}, "
                             f"gamma_ref={gamma_ref!r} (must be finite)")
        e = meas.eta_m
        kern = self._kern
        if kern is not None:
            try:
                status = kern(self._ka, self.law.warm_start, self._st, self._kp, self._kout, meas.mach,
                              meas.gamma_rad, meas.alpha_rad, meas.q_rad_s, meas.altitude_m, e[0],
                              e[1], e[2], meas.elevator_rad, meas.fuel_air_ratio, mach_ref, gamma_ref,
                              h_s, mode)
            except (ArithmeticError, ValueError):
                status = 1
            if status == 0:
                return self._kout.tolist()
            # re-run in plain Python (the kernel left the state as it was): the rich error
        s = self.settings
        ceiling = math.inf
        if s.use_governor and self._k[_L_HAS_CEIL] != 0.0:
            ceiling = self.governor.ceiling_m(meas.mach)
        phi_max = self._engine_phi_max(meas) if self.engine_limit is not None else math.inf
        w, st = self.law.warm_start, self._st
        wl = w if type(w) is list else [float(v) for v in w]
        sl = st if type(st) is list else [float(v) for v in st]
        out = [0.0] * _N_LA_OUT
        la_step(self._k, wl, sl, [0.0] * N_LAW_PARTS, out, meas.mach, meas.gamma_rad, meas.alpha_rad,
                meas.q_rad_s, meas.altitude_m, e[0], e[1], e[2], meas.elevator_rad,
                meas.fuel_air_ratio, mach_ref, gamma_ref, h_s, mode, ceiling, phi_max)
        if wl is not w:
            w[:] = wl
        if sl is not st:
            st[:] = sl
        return out

    @staticmethod
    def _result(o) -> LimitAwareOutput:
        return LimitAwareOutput(law_output(o), o[14], o[15], o[16], o[17], (o[18], o[19], o[20]),
                                o[21], o[22], int(o[23]))

    def output(self, meas: Measurement, mach_ref: float, gamma_ref: float) -> LimitAwareOutput:
        """The commands at the current internal state and measurements (no state change but
        the law's warm start).

        Parameters
        ----------
        meas : Measurement
            The measurements (M [-], gamma [rad], alpha [rad], Q [rad/s], h [m], eta [m], elevator
            [rad], fuel-to-air ratio [-]); every value finite, M > 0.
        mach_ref : float
            Mach reference [-].
        gamma_ref : float
            Flight-path angle reference [rad].

        Returns
        -------
        LimitAwareOutput
            The commands and the diagnostics.

        Raises
        ------
        ValueError
            For a measurement that is not finite or M <= 0.
        """
        if not self._initialized:
            self.initialize(meas, mach_ref, gamma_ref)
        else:
            self._check(meas)
        return self._result(self._run(meas, mach_ref, gamma_ref, 0.0, _MODE_OUTPUT))

    def rhs(self, meas: Measurement, mach_ref: float, gamma_ref: float
            ) -> tuple[LimitAwareOutput, list[float]]:
        """The output and the derivative of :meth:`state_vector` (continuous form, for the
        monolithic reference).

        Parameters
        ----------
        meas : Measurement
            The measurements (M [-], gamma [rad], alpha [rad], Q [rad/s], h [m], eta [m], elevator
            [rad], fuel-to-air ratio [-]); every value finite, M > 0.
        mach_ref : float
            Mach reference [-].
        gamma_ref : float
            Flight-path angle reference [rad].

        Returns
        -------
        output : LimitAwareOutput
            The commands and the diagnostics.
        derivative : list of float
            The 8 state derivatives.

        Raises
        ------
        ValueError
            For a measurement that is not finite or M <= 0.
        """
        self._check(meas)
        o = self._run(meas, mach_ref, gamma_ref, 0.0, _MODE_RHS)
        return self._result(o), o[_N_LA_OUT - 8:]

    def advance(self, meas: Measurement, mach_ref: float, gamma_ref: float, h_s: float
                ) -> LimitAwareOutput:
        """Advance the internal states over a communication step ``h_s`` that ends at ``meas``
        (the observer with the measurements interpolated from the last call's; the filter with
        the limited commands at ``meas`` held), then the output there.

        Parameters
        ----------
        meas : Measurement
            The measurements (M [-], gamma [rad], alpha [rad], Q [rad/s], h [m], eta [m], elevator
            [rad], fuel-to-air ratio [-]); every value finite, M > 0.
        mach_ref : float
            Mach reference [-].
        gamma_ref : float
            Flight-path angle reference [rad].
        h_s : float
            The communication step [s].

        Returns
        -------
        LimitAwareOutput
            The commands and the diagnostics at ``meas``.

        Raises
        ------
        ValueError
            For a measurement that is not finite or M <= 0.
        """
        if not self._initialized:
            return self.output(meas, mach_ref, gamma_ref)
        self._check(meas)
        return self._result(self._run(meas, mach_ref, gamma_ref, h_s, _MODE_ADVANCE))

    def advance_vector(self, meas: Measurement, mach_ref: float, gamma_ref: float,
                       h_s: float | None) -> list:
        """:meth:`advance` (``h_s`` None: :meth:`output`) as the flat output vector, without
        building the output objects (the FMU's step): the 14 fields of
        :class:`~hsv_components.control.imc.ImcOutput`, then ``mach_ref_shaped``,
        ``gamma_ref_shaped_rad``, ``mach_command_limited``, ``gamma_command_limited_rad``, the
        three disturbance estimates, ``phi_upper_bound``, ``ceiling_altitude_m`` and
        ``limit_flags`` (as a float).

        Parameters
        ----------
        meas : Measurement
            The measurements (M [-], gamma [rad], alpha [rad], Q [rad/s], h [m], eta [m], elevator
            [rad], fuel-to-air ratio [-]); every value finite, M > 0.
        mach_ref : float
            Mach reference [-].
        gamma_ref : float
            Flight-path angle reference [rad].
        h_s : float or None
            The communication step [s] (None: no advance).

        Returns
        -------
        list of float
            The output vector.

        Raises
        ------
        ValueError
            For a measurement that is not finite or M <= 0.
        """
        kern = self._kern
        if kern is not None and self._initialized:
            # the compiled step checks its inputs itself (finite, M > 0): any doubt -> below
            e = meas.eta_m
            try:
                status = kern(self._ka, self.law.warm_start, self._st, self._kp, self._kout, meas.mach,
                              meas.gamma_rad, meas.alpha_rad, meas.q_rad_s, meas.altitude_m, e[0],
                              e[1], e[2], meas.elevator_rad, meas.fuel_air_ratio, mach_ref, gamma_ref,
                              0.0 if h_s is None else h_s, _MODE_OUTPUT if h_s is None else _MODE_ADVANCE)
            except (ArithmeticError, ValueError, TypeError):
                status = 1
            if status == 0:
                return self._kout.tolist()
        # initialization, or the checked path (an error with its details)
        if not self._initialized:
            self.initialize(meas, mach_ref, gamma_ref)
            h_s = None
        else:
            self._check(meas)
        if h_s is None:
            return self._run(meas, mach_ref, gamma_ref, 0.0, _MODE_OUTPUT)
        return self._run(meas, mach_ref, gamma_ref, h_s, _MODE_ADVANCE)


    def step_vector(self, mach: float, gamma_rad: float, alpha_rad: float, q_rad_s: float,
                    altitude_m: float, eta1_m: float, eta2_m: float, eta3_m: float,
                    elevator_rad: float, fuel_air_ratio: float, mach_ref: float, gamma_ref: float,
                    h_s: float | None) -> list:
        """:meth:`advance_vector` with the measurements as scalars (the FMU's inputs as they
        are; no :class:`Measurement` built on the compiled path).

        Parameters
        ----------
        mach : float
            Measured Mach number [-], > 0.
        gamma_rad : float
            Flight-path angle [rad].
        alpha_rad : float
            Angle of attack [rad].
        q_rad_s : float
            Pitch rate [rad/s].
        altitude_m : float
            Geometric altitude [m].
        eta1_m, eta2_m, eta3_m : float
            Modal coordinates [m].
        elevator_rad : float
            Measured elevator position [rad].
        fuel_air_ratio : float
            Measured fuel-to-air ratio [-].
        mach_ref : float
            Mach reference [-].
        gamma_ref : float
            Flight-path angle reference [rad].
        h_s : float or None
            The communication step [s] (None: no advance).

        Returns
        -------
        list of float
            The output vector of :meth:`advance_vector`.

        Raises
        ------
        ValueError
            For a measurement that is not finite or M <= 0.
        """
        kern = self._kern
        if kern is not None and self._initialized:
            try:
                status = kern(self._ka, self.law.warm_start, self._st, self._kp, self._kout, mach, gamma_rad,
                              alpha_rad, q_rad_s, altitude_m, eta1_m, eta2_m, eta3_m, elevator_rad,
                              fuel_air_ratio, mach_ref, gamma_ref, 0.0 if h_s is None else h_s,
                              _MODE_OUTPUT if h_s is None else _MODE_ADVANCE)
            except (ArithmeticError, ValueError, TypeError):
                status = 1
            if status == 0:
                return self._kout.tolist()
        return self.advance_vector(Measurement(mach, gamma_rad, alpha_rad, q_rad_s, altitude_m,
                                               (eta1_m, eta2_m, eta3_m), elevator_rad, fuel_air_ratio),
                                   mach_ref, gamma_ref, h_s)


# ----------------------------------------------------------------------------------------
# One step of the limit-aware law: one source, two bindings (plain Python and numba)
# ----------------------------------------------------------------------------------------
# constants: the law's (imc._K_*, 0 .. N_LAW_CONSTANTS - 1), then these
(_L_USE_OBS, _L_USE_GOV, _L_USE_ENGINE) = range(N_LAW_CONSTANTS, N_LAW_CONSTANTS + 3)
_L_LAM = N_LAW_CONSTANTS + 3  # observer bandwidths (3)
_L_G = N_LAW_CONSTANTS + 6  # CommandGovernor._g (7)
(_L_SUBSTEP, _L_MACH_LO, _L_MACH_HI, _L_PROT, _L_HAS_CEIL, _L_FLOOR, _L_DECEL, _L_HOLD_K,
 _L_HOLD_LIM) = range(N_LAW_CONSTANTS + 13, N_LAW_CONSTANTS + 22)
_L_ENG_DOM = N_LAW_CONSTANTS + 22  # (M lo, M hi, alpha lo, alpha hi, h lo, h hi) of the engine limit
#: compiled path only: the ceiling / engine tables are appended at these offsets
_L_CEIL_INSIDE, _L_CEIL_OFF, _L_ENG_INSIDE, _L_ENG_OFF = range(N_LAW_CONSTANTS + 28, N_LAW_CONSTANTS + 32)
_L_END = N_LAW_CONSTANTS + 32
# state: the observer's xi, the governor's filter and track, the last measured y and rates f
_S_XI, _S_GOV, _S_Y0, _S_F0 = 0, 3, 8, 11
_N_S = 14
_MODE_OUTPUT, _MODE_ADVANCE, _MODE_RHS = 0, 1, 2
#: the output vector: the law's 14, the limit-aware 10, the derivatives (mode rhs) 8
_N_LA_OUT = N_LAW_OUTPUTS + 10 + 8


def la_step(k, w, st, p, out, mach, gamma, alpha, q, altitude_m, e1, e2, e3, elevator_rad,
            fuel_air_ratio, mach_ref, gamma_ref, h_s, mode, ceiling_in, phi_max_in):
    """One call of the limit-aware law (see the module docstring) into ``out``.

    ``k``: the constants (:meth:`LimitAwareImc._setup`); ``w``: the law's warm start; ``st``:
    the internal states (``_S_*``); ``p``: scratch for the law's point.  ``mode``
    ``_MODE_OUTPUT``: the output at the current states; ``_MODE_ADVANCE``: advance them over
    ``h_s`` first; ``_MODE_RHS``: the output and the states' derivatives (``out[24:32]``).
    ``ceiling_in`` / ``phi_max_in``: the ceiling at the measured Mach and the engine limit at
    the measured state when the caller evaluated them (plain Python: the objects, with their
    errors); the compiled kernel evaluates the shipped tables appended to ``k`` instead.
    Returns 0, or 1 where a table was left (the ceiling's Mach range: NaN).

    Parameters
    ----------
    k : numpy.ndarray
        The law's constants (:meth:`LimitAwareImc._setup`), with the shipped tables appended
        for the compiled kernel.
    w : numpy.ndarray
        The law's warm start (updated).
    st : numpy.ndarray
        The internal states: observer (3), governor (5), last outputs (3) and rates (3).
    p : numpy.ndarray
        Scratch for the law's point.
    out : numpy.ndarray
        Output, length ``_N_LA_OUT``: the law's outputs (:func:`law_evaluate_at`) at 0..13,
        then M_s, gamma_s, the limited commands M_c and gamma_c, the mismatch estimates
        d0..d2, ..., the ceiling [m] and the flags at 14..23, and in ``_MODE_RHS`` the
        states' derivatives at the last 8 entries.
    mach : float
        Measured Mach number [-].
    gamma : float
        Measured flight-path angle [rad].
    alpha : float
        Angle of attack [rad].
    q : float
        Pitch rate [rad/s].
    altitude_m : float
        Geometric altitude [m].
    e1, e2, e3 : float
        Modal coordinates eta_1..eta_3 [m].
    elevator_rad : float
        Measured elevator position [rad].
    fuel_air_ratio : float
        Measured fuel-air ratio [-].
    mach_ref : float
        Mach reference [-].
    gamma_ref : float
        Flight-path angle reference [rad].
    h_s : float
        Interval to advance the states over [s] (``_MODE_ADVANCE``; nothing for h_s <= 0).
    mode : int
        ``_MODE_OUTPUT`` (0), ``_MODE_ADVANCE`` (1) or ``_MODE_RHS`` (2).
    ceiling_in : float
        Ceiling at the measured Mach [m] (plain Python path).
    phi_max_in : float
        Engine limit on the fuel-air ratio [-] (plain Python path).

    Returns
    -------
    int
        0, or 1 where a table was left.
    """
    law_prepare(k, p, mach, gamma, alpha, altitude_m, e1, e2, e3)
    f0, f1, f2 = law_rates(p, elevator_rad, fuel_air_ratio)
    v = p[P_VELOCITY]
    use_obs = k[_L_USE_OBS] != 0.0
    use_gov = k[_L_USE_GOV] != 0.0
    g = k[_L_G:_L_G + 7]
    # the governor's limited commands
    status = 0
    if use_gov:
        ceiling = math.inf
        has_ceiling = k[_L_PROT] != 0.0 and k[_L_HAS_CEIL] != 0.0
        if has_ceiling:
            if k[_L_CEIL_INSIDE] != 0.0:
                ceiling = ceiling_lookup(k, int(k[_L_CEIL_OFF]), mach)
                if ceiling != ceiling:
                    status = 1
            else:
                ceiling = ceiling_in
        mc, gc, gflags = governor_limit_commands(k[_L_MACH_LO], k[_L_MACH_HI], k[_L_PROT] != 0.0,
                                                 has_ceiling, ceiling, k[_L_FLOOR], g[6],
                                                 k[_L_DECEL], mach_ref, gamma_ref, altitude_m, v)
        if ceiling > NO_CEILING_ALTITUDE_M:
            ceiling = NO_CEILING_ALTITUDE_M
    else:
        mc, gc, gflags, ceiling = mach_ref, gamma_ref, 0, NO_CEILING_ALTITUDE_M
    # the internal states
    rflags = 0
    if mode == _MODE_ADVANCE:
        if h_s > 0.0:
            if use_obs:
                st[_S_XI] = observer_channel_advance(k[_L_LAM], st[_S_XI], st[_S_Y0], st[_S_F0],
                                                     mach, f0, h_s)
                st[_S_XI + 1] = observer_channel_advance(k[_L_LAM + 1], st[_S_XI + 1], st[_S_Y0 + 1],
                                                         st[_S_F0 + 1], gamma, f1, h_s)
                st[_S_XI + 2] = observer_channel_advance(k[_L_LAM + 2], st[_S_XI + 2], st[_S_Y0 + 2],
                                                         st[_S_F0 + 2], q, f2, h_s)
            if use_gov:
                s0, s1, s2, s3, s4, rflags = governor_advance(
                    g, k[_L_SUBSTEP], st[_S_GOV], st[_S_GOV + 1], st[_S_GOV + 2], st[_S_GOV + 3],
                    st[_S_GOV + 4], mc, gc, h_s, v)
                st[_S_GOV], st[_S_GOV + 1], st[_S_GOV + 2], st[_S_GOV + 3], st[_S_GOV + 4] = \
                    s0, s1, s2, s3, s4
        elif use_gov:
            rflags = governor_rates(g, st[_S_GOV], st[_S_GOV + 1], st[_S_GOV + 2], st[_S_GOV + 3],
                                    st[_S_GOV + 4], mc, gc, v)[5]
        st[_S_Y0], st[_S_Y0 + 1], st[_S_Y0 + 2] = mach, gamma, q
        st[_S_F0], st[_S_F0 + 1], st[_S_F0 + 2] = f0, f1, f2
    elif use_gov:
        r = governor_rates(g, st[_S_GOV], st[_S_GOV + 1], st[_S_GOV + 2], st[_S_GOV + 3],
                           st[_S_GOV + 4], mc, gc, v)
        rflags = r[5]
        if mode == _MODE_RHS:
            out[_N_LA_OUT - 5], out[_N_LA_OUT - 4], out[_N_LA_OUT - 3] = r[0], r[1], r[2]
            out[_N_LA_OUT - 2], out[_N_LA_OUT - 1] = r[3], r[4]
    elif mode == _MODE_RHS:
        for i in range(5):
            out[_N_LA_OUT - 5 + i] = 0.0
    # the law at the (new) states
    if use_obs:
        d0 = k[_L_LAM] * (mach - st[_S_XI])
        d1 = k[_L_LAM + 1] * (gamma - st[_S_XI + 1])
        d2 = k[_L_LAM + 2] * (q - st[_S_XI + 2])
    else:
        d0 = d1 = d2 = 0.0
    if use_gov:
        m_s, m_s_dot, g_s_dot = st[_S_GOV], st[_S_GOV + 1], st[_S_GOV + 3]
        g_s = governor_gamma_for_law(k[_L_HOLD_K], k[_L_HOLD_LIM], st[_S_GOV + 2], st[_S_GOV + 4],
                                     altitude_m, v)
    else:
        m_s, m_s_dot, g_s, g_s_dot = mc, 0.0, gc, 0.0
    phi_upper = math.inf
    if k[_L_USE_ENGINE] != 0.0:
        if k[_L_ENG_INSIDE] != 0.0:
            b = _L_ENG_DOM
            phi_upper = choking_phi_max(k, int(k[_L_ENG_OFF]), min(max(mach, k[b]), k[b + 1]),
                                        min(max(alpha, k[b + 2]), k[b + 3]),
                                        min(max(altitude_m, k[b + 4]), k[b + 5]), e1, e2, e3, True)
        else:
            phi_upper = phi_max_in
    # the filter's rates are fed forward: the law imposes M_dot = M_s_dot - K1 (M - M_s) and
    # gamma_dot = gamma_s_dot - K2 (gamma - gamma_s), i.e. the mismatch estimate minus them
    law_evaluate_at(k, p, w, q, m_s, g_s, fuel_air_ratio, d0 - m_s_dot, d1, d2, phi_upper,
                    g_s_dot, out)
    flags = gflags | rflags
    lf = int(out[13])
    if lf & _F_HIGH and m_s - mach > 0.01:
        flags |= _THRUST
    if lf & _F_LOW and mach - m_s > 0.01:
        flags |= _DRAG
    if lf & _F_ENGINE:
        flags |= _ENGINE
    if lf & _F_CLAMP:
        flags |= _ALIM
    if lf & _F_DE:
        flags |= _ELIM
    out[14] = m_s
    out[15] = g_s
    out[16] = mc
    out[17] = gc
    out[18] = d0
    out[19] = d1
    out[20] = d2
    out[21] = out[10]
    out[22] = ceiling
    out[23] = float(flags)
    if mode == _MODE_RHS:
        if use_obs:
            out[_N_LA_OUT - 8] = f0 + k[_L_LAM] * (mach - st[_S_XI])
            out[_N_LA_OUT - 7] = f1 + k[_L_LAM + 1] * (gamma - st[_S_XI + 1])
            out[_N_LA_OUT - 6] = f2 + k[_L_LAM + 2] * (q - st[_S_XI + 2])
        else:
            out[_N_LA_OUT - 8] = out[_N_LA_OUT - 7] = out[_N_LA_OUT - 6] = 0.0
    return status


def la_entry(k, w, st, p, out, mach, gamma, alpha, q, altitude_m, e1, e2, e3, elevator_rad,
             fuel_air_ratio, mach_ref, gamma_ref, h_s, mode):  # pragma: no cover (compiled)
    """The compiled entry: :func:`la_step` with the tables in ``k``; returns 0, 2 (nothing done)
    for an input that is not finite or a Mach number not > 0, or 1 (the states untouched) where
    a table was left or an output is not finite (the atmosphere's NaN): the caller re-runs in
    Python for the error.

    Parameters
    ----------
    k : numpy.ndarray
        The law's constants (:meth:`LimitAwareImc._setup`), with the shipped tables appended
        for the compiled kernel.
    w : numpy.ndarray
        The law's warm start (updated).
    st : numpy.ndarray
        The internal states: observer (3), governor (5), last outputs (3) and rates (3).
    p : numpy.ndarray
        Scratch for the law's point.
    out : numpy.ndarray
        Output, length ``_N_LA_OUT``: the law's outputs (:func:`law_evaluate_at`) at 0..13,
        then M_s, gamma_s, the limited commands M_c and gamma_c, the mismatch estimates
        d0..d2, ..., the ceiling [m] and the flags at 14..23, and in ``_MODE_RHS`` the
        states' derivatives at the last 8 entries.
    mach : float
        Measured Mach number [-].
    gamma : float
        Measured flight-path angle [rad].
    alpha : float
        Angle of attack [rad].
    q : float
        Pitch rate [rad/s].
    altitude_m : float
        Geometric altitude [m].
    e1, e2, e3 : float
        Modal coordinates eta_1..eta_3 [m].
    elevator_rad : float
        Measured elevator position [rad].
    fuel_air_ratio : float
        Measured fuel-air ratio [-].
    mach_ref : float
        Mach reference [-].
    gamma_ref : float
        Flight-path angle reference [rad].
    h_s : float
        Interval to advance the states over [s] (``_MODE_ADVANCE``; nothing for h_s <= 0).
    mode : int
        ``_MODE_OUTPUT`` (0), ``_MODE_ADVANCE`` (1) or ``_MODE_RHS`` (2).

    Returns
    -------
    int
        0 (done), 1 (states restored: re-run in Python) or 2 (nothing done).
    """
    chk = (mach + gamma + alpha + q + altitude_m + e1 + e2 + e3 + elevator_rad + fuel_air_ratio
           + mach_ref + gamma_ref + h_s)
    if chk - chk != 0.0 or not mach > 0.0:
        return 2
    wb = w.copy()
    sb = st.copy()
    status = la_step(k, w, st, p, out, mach, gamma, alpha, q, altitude_m, e1, e2, e3, elevator_rad,
                     fuel_air_ratio, mach_ref, gamma_ref, h_s, mode, 0.0, 0.0)
    if status == 0:
        for i in range(_N_LA_OUT):
            if not math.isfinite(out[i]):
                status = 1
                break
    if status != 0:
        w[:] = wb
        st[:] = sb
    return status


_LA_KERNELS: dict = {}


def controller_kernels() -> dict:
    """The compiled controllers (name -> dispatcher: ``law_evaluate`` for
    :class:`~hsv_components.control.imc.ImcController`, ``la_entry`` for
    :class:`LimitAwareImc`), compiled on first use (cached on disk, :mod:`hsv_components.jit`);
    empty without numba."""
    if not _LA_KERNELS and JIT_ENABLED:
        funcs, bindings = law_kernel_functions()
        funcs = funcs + (la_step, la_entry, ceiling_lookup, choking_phi_max, observer_channel_advance,
                         governor_limit_commands, governor_rates, governor_advance,
                         governor_gamma_for_law, climb_rate_limit, governor_filter)
        _LA_KERNELS.update(compile_kernel(funcs, bindings, tag="limit_aware"))
    return _LA_KERNELS


# ----------------------------------------------------------------------------------------
# One builder for the controller FMU and the monolithic reference
# ----------------------------------------------------------------------------------------
def _controller_defaults() -> dict[str, Any]:
    from .imc import DEFAULT_GAINS
    g, lb = DEFAULT_GOVERNOR, DEFAULT_OBSERVER_BANDWIDTHS_1_S
    return {
        "k1_1_s": DEFAULT_GAINS[0], "k2_1_s": DEFAULT_GAINS[1], "k3_1_s": DEFAULT_GAINS[2],
        "k4_1_s": DEFAULT_GAINS[3], "variant": 0, "saturation_aware": True, "moment_cap_rad": 1.0 * DEG,
        "limit_aware": True, "observer": True, "observer_init": 0,
        "observer_bandwidth_mach_1_s": lb[0], "observer_bandwidth_gamma_1_s": lb[1],
        "observer_bandwidth_q_1_s": lb[2], "command_shaping": True,
        "gamma_rate_limit_rad_s": g.gamma_rate_limit_rad_s,
        "gamma_accel_limit_rad_s2": g.gamma_accel_limit_rad_s2,
        "mach_rate_limit_1_s": g.mach_rate_limit_1_s, "mach_accel_limit_1_s2": g.mach_accel_limit_1_s2,
        "altitude_protection": True, "altitude_gain_1_s": g.altitude_gain_1_s,
        "altitude_decel_m_s2": g.altitude_decel_m_s2, "altitude_hold_gain_1_s": g.altitude_hold_gain_1_s,
        "ceiling_phi_margin": DEFAULT_CEILING_PHI_MARGIN, "engine_limit": True,
    }


#: the controller FMU's law parameters and their defaults (SI names, as the FMU declares them)
CONTROLLER_PARAMETERS: dict[str, Any] = _controller_defaults()


def build_controller(settings: dict[str, Any] | None = None, *, jit: bool | None = None
                     ) -> "ImcController | LimitAwareImc":
    """The controller the FMU ``HsvImcController`` runs, from its parameters.

    Parameters
    ----------
    settings : dict, optional
        Any of :data:`CONTROLLER_PARAMETERS` (missing ones take their defaults).
    jit : bool, optional
        The compiled law (default: when numba is available; see :class:`ImcController`).

    Returns
    -------
    LimitAwareImc (``limit_aware`` true) or ImcController (the thesis's law)

    Raises
    ------
    ValueError
        For an unknown parameter name or a value not allowed (naming it).
    """
    s = dict(CONTROLLER_PARAMETERS)
    unknown = sorted(set(settings or {}) - set(s))
    if unknown:
        raise ValueError(f"controller parameters {unknown} are not known; allowed: {sorted(s)}")
    s.update(settings or {})
    variant = int(s["variant"])
    if variant not in (0, 1):
        raise ValueError(f"controller parameter variant={s['variant']!r} is not allowed: 0 (exact) or 1 (thesis)")
    init = int(s["observer_init"])
    if init not in (0, 1):
        raise ValueError(f"controller parameter observer_init={s['observer_init']!r} is not allowed: 0 "
                         "(steady) or 1 (zero)")
    cap = float(s["moment_cap_rad"]) / DEG  # the law takes its margin in degrees
    limit_aware = bool(s["limit_aware"])
    from .imc import ALPHA_REF_LIMITS_RAD
    law = ImcController(gains=(s["k1_1_s"], s["k2_1_s"], s["k3_1_s"], s["k4_1_s"]),
                        variant="thesis" if variant == 1 else "exact",
                        saturation_aware=bool(s["saturation_aware"]),
                        moment_cap_deg=cap if cap > 0.0 else None,
                        alpha_ref_limits_rad=LIMIT_AWARE_ALPHA_REF_LIMITS_RAD if limit_aware
                        else ALPHA_REF_LIMITS_RAD, jit=jit)
    if not limit_aware:
        return law
    gov = GovernorSettings(
        gamma_rate_limit_rad_s=float(s["gamma_rate_limit_rad_s"]),
        gamma_accel_limit_rad_s2=float(s["gamma_accel_limit_rad_s2"]),
        mach_rate_limit_1_s=float(s["mach_rate_limit_1_s"]),
        mach_accel_limit_1_s2=float(s["mach_accel_limit_1_s2"]),
        altitude_gain_1_s=float(s["altitude_gain_1_s"]),
        altitude_decel_m_s2=float(s["altitude_decel_m_s2"]),
        altitude_hold_gain_1_s=float(s["altitude_hold_gain_1_s"]),
        altitude_protection=bool(s["altitude_protection"]))
    ceiling = None
    if bool(s["command_shaping"]) and bool(s["altitude_protection"]):
        from ..operating_points.envelope import ceiling_table
        ceiling = ceiling_table(float(s["ceiling_phi_margin"])).altitude_m
    return LimitAwareImc(
        law, observer_bandwidths_1_s=(s["observer_bandwidth_mach_1_s"], s["observer_bandwidth_gamma_1_s"],
                                      s["observer_bandwidth_q_1_s"]),
        use_observer=bool(s["observer"]), observer_init=("steady", "zero")[init], governor=gov,
        use_governor=bool(s["command_shaping"]), ceiling=ceiling,
        use_engine_limit=bool(s["engine_limit"]))
