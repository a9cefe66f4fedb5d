r"""The limit-aware IMC controller: the thesis's law, matched to the plant, inside its limits.

Beyond the thesis (every part switchable; the thesis's law is
:class:`~hsv_components.controller.imc.ImcController` alone).  One controller call:

1. **design model at the measured state** (:meth:`ImcController.prepare`);
2. **model matching**: a disturbance observer (:mod:`~hsv_components.controller.observer`)
   estimates the CDM's mismatch on M_dot, gamma_dot and Q_dot from the measured outputs and
   the measured actuator positions; the law inverts ``CDM + estimate``;
3. **command shaping** (:mod:`~hsv_components.controller.governor`): the commands are limited
   to the envelope, the flight-path command is limited by the ceiling and the floor, and both
   pass a rate- and acceleration-limited filter whose rates are fed forward;
4. **limits in the law**: step 1's phi range is the throttle range (Table 2.1) narrowed by the
   throttle moment cap (elevator headroom) and by the engine limit, thermal choking as a
   boundary ``phi_max(M, alpha, h)`` fitted to the truth model with a margin
   (:mod:`hsv_components.engine_limits`); alpha_r is held inside the alpha envelope with a
   margin.  With phi at a limit step 1 drops the Mach row: the flight-path angle is held and
   the Mach number follows the thrust available (the saturation-aware step 1 of
   :mod:`~hsv_components.controller.imc`);
5. **report**: the limit flags say which limit binds (:class:`LimitFlag`), among them
   :attr:`LimitFlag.THRUST_LIMITED` while the shaped Mach command is above what the engine
   gives.

The controller has internal states: the observer's xi (3) and the governor's filter (4).  The
monolithic reference integrates them as an ODE with the plant (:meth:`LimitAwareImc.rhs`); a
co-simulation slave calls :meth:`LimitAwareImc.advance` then :meth:`LimitAwareImc.output` at
each communication point (the observer's exact first-order-hold update and Heun substeps of the
filter), and saves and restores :meth:`get_state`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntFlag
from typing import Any, Callable, NamedTuple, Sequence

from ..units import DEG, FT
from .governor import DEFAULT_GOVERNOR, CommandGovernor, GovernorFlag, GovernorSettings
from .imc import ImcController, ImcFlag, ImcOutput
from .observer import DEFAULT_OBSERVER_BANDWIDTHS_1_S, OBSERVER_INIT_MODES, DisturbanceObserver

__all__ = ["LimitFlag", "Measurement", "LimitAwareOutput", "LimitAwareImc",
           "LIMIT_AWARE_ALPHA_REF_LIMITS_RAD", "DEFAULT_CEILING_PHI_MARGIN", "NO_CEILING_ALTITUDE_M",
           "CONTROLLER_PARAMETERS", "build_controller"]

#: alpha_r limits of the limit-aware law [rad]: Table 2.2's -5..10 deg with 1 and 2 deg of
#: margin (alpha overshoots alpha_r in a transient; high alpha also brings choking closer)
LIMIT_AWARE_ALPHA_REF_LIMITS_RAD: tuple[float, float] = (-4.0 * DEG, 8.0 * DEG)
#: thrust reserve of the ceiling: the level trim may need at most 1.1 - this of phi
DEFAULT_CEILING_PHI_MARGIN = 0.1
#: the ceiling reported when there is none below it: Table 2.2's top altitude, 135,000 ft [m]
NO_CEILING_ALTITUDE_M = 135_000.0 * FT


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
        :data:`DEFAULT_CEILING_PHI_MARGIN` (:func:`hsv_components.envelope.ceiling_table`).
    engine_limit : object with ``phi_max(mach, alpha_rad, altitude_m)``, or None
        Default the shipped thermal-choking boundary
        (:func:`hsv_components.engine_limits.load_choking_limit`).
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
            from ..envelope import ceiling_table
            ceiling = ceiling_table(DEFAULT_CEILING_PHI_MARGIN).altitude_m
        self.governor = CommandGovernor(governor, ceiling)
        if engine_limit is None and use_engine_limit:
            from ..engine_limits import load_choking_limit
            engine_limit = load_choking_limit()
        self.engine_limit = engine_limit if use_engine_limit else None
        self._engine_domain = None
        self.settings = _Settings(bool(use_observer), observer_init, bool(use_governor),
                                  bool(use_engine_limit))
        self._initialized = False
        self._xi = [0.0, 0.0, 0.0]
        self._gov = [0.0, 0.0, 0.0, 0.0, 0.0]
        self._y0 = (0.0, 0.0, 0.0)
        self._f0 = (0.0, 0.0, 0.0)

    # -- state ----------------------------------------------------------------------------
    #: length of the continuous state (observer xi, governor filter and altitude track)
    N_STATES = 8

    def initialize(self, meas: Measurement, mach_ref: float | None = None,
                   gamma_ref: float | None = None) -> None:
        """Start the internal states at a measured state: the observer by ``observer_init``,
        the filter at rest on the measured Mach and flight-path angle -- or on the command, where
        the measurement lies within the start deadband of it (a measurement's noise and bias are
        not a reference step to shape: started on a noisy gamma, the filter's ramp back to the
        command would ask for alpha at dgamma_dot / G, 0.4 deg for 0.03 deg of noise)."""
        self._check(meas)
        p = self.law.prepare(meas.mach, meas.gamma_rad, meas.alpha_rad, meas.altitude_m, meas.eta_m)
        f = self.law.rates(p, meas.elevator_rad, meas.fuel_air_ratio)
        y = (meas.mach, meas.gamma_rad, meas.q_rad_s)
        mode = self.settings.observer_init if self.settings.use_observer else "zero"
        self._xi = self.observer.initial_state(y, f, mode)
        g = self.governor.settings
        m0, g0 = meas.mach, meas.gamma_rad
        if mach_ref is not None and abs(m0 - mach_ref) <= g.start_deadband_mach:
            m0 = float(mach_ref)
        if gamma_ref is not None and abs(g0 - gamma_ref) <= g.start_deadband_gamma_rad:
            g0 = float(gamma_ref)
        self._gov = self.governor.initial_state(m0, g0, meas.altitude_m)
        self._y0, self._f0 = y, f
        self.law.reset()
        self._initialized = True

    def state_vector(self) -> list[float]:
        """The continuous state [xi (3), filter (4), altitude track (1)]."""
        return list(self._xi) + list(self._gov)

    def set_state_vector(self, z: Sequence[float]) -> None:
        """Set the continuous state (the reference's integrator owns it)."""
        self._xi = [float(z[0]), float(z[1]), float(z[2])]
        self._gov = [float(z[3]), float(z[4]), float(z[5]), float(z[6]), float(z[7])]

    def get_state(self) -> dict[str, Any]:
        """Everything the next call depends on, JSON-able (an FMU's get/setFMUstate)."""
        return {"initialized": self._initialized, "xi": list(self._xi), "governor": list(self._gov),
                "y0": list(self._y0), "f0": list(self._f0), "law": self.law.get_state()}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`get_state`."""
        vals = list(state["xi"]) + list(state["governor"]) + list(state["y0"]) + list(state["f0"])
        if len(vals) != 14 or not all(math.isfinite(float(v)) for v in vals):
            raise ValueError(f"limit-aware IMC state={state!r} is not allowed: needs finite xi (3), "
                             "governor (5), y0 (3), f0 (3)")
        self._initialized = bool(state["initialized"])
        self._xi = [float(v) for v in state["xi"]]
        self._gov = [float(v) for v in state["governor"]]
        self._y0 = tuple(float(v) for v in state["y0"])
        self._f0 = tuple(float(v) for v in state["f0"])
        self.law.set_state(state["law"])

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
        el = self.engine_limit
        lim = self._engine_domain
        if lim is None:
            lim = self._engine_domain = (tuple(el.mach_range), tuple(el.alpha_range_rad),
                                         tuple(el.altitude_range_m))
        (m_lo, m_hi), (a_lo, a_hi), (h_lo, h_hi) = lim
        m = min(max(meas.mach, m_lo), m_hi)
        a = min(max(meas.alpha_rad, a_lo), a_hi)
        h = min(max(meas.altitude_m, h_lo), h_hi)
        return el.phi_max(m, a, h, meas.eta_m)

    def _targets(self, meas: Measurement, mach_ref: float, gamma_ref: float, velocity_m_s: float):
        """The governor's limited commands ``(M_c, gamma_c, flags, ceiling_m)``."""
        if not (math.isfinite(mach_ref) and math.isfinite(gamma_ref)):
            raise ValueError(f"LimitAwareImc: commands not allowed: mach_ref={mach_ref!r}, "
                             f"gamma_ref={gamma_ref!r} (must be finite)")
        if not self.settings.use_governor:
            return mach_ref, gamma_ref, 0, NO_CEILING_ALTITUDE_M
        mc, gc, flags, ceiling = self.governor.targets(mach_ref, gamma_ref, meas.mach,
                                                       meas.altitude_m, velocity_m_s)
        return mc, gc, flags, min(ceiling, NO_CEILING_ALTITUDE_M)

    def _prepare(self, meas: Measurement):
        """The design model at the measurement: (point, rates f)."""
        law = self.law
        p = law.prepare(meas.mach, meas.gamma_rad, meas.alpha_rad, meas.altitude_m, meas.eta_m)
        return p, law.rates(p, meas.elevator_rad, meas.fuel_air_ratio)

    def _evaluate(self, meas: Measurement, p, targets, rate_flags: int) -> LimitAwareOutput:
        """The law at the current internal state, with the limited commands ``targets``."""
        y = (meas.mach, meas.gamma_rad, meas.q_rad_s)
        d = self.observer.estimate(self._xi, y) if self.settings.use_observer else (0.0, 0.0, 0.0)
        mc, gc, gflags, ceiling = targets
        if self.settings.use_governor:
            m_s, m_s_dot, g_s, g_s_dot, _ = self._gov
            g_s = self.governor.gamma_for_law(self._gov, meas.altitude_m, p.v)
        else:
            m_s, m_s_dot, g_s, g_s_dot = mc, 0.0, gc, 0.0
        phi_upper = None
        if self.engine_limit is not None:
            phi_upper = self._engine_phi_max(meas)
        # the filter's rates are fed forward: the law imposes M_dot = M_s_dot - K1 (M - M_s) and
        # gamma_dot = gamma_s_dot - K2 (gamma - gamma_s), i.e. the mismatch estimate minus them
        out = self.law.evaluate_at(p, meas.q_rad_s, m_s, g_s, meas.fuel_air_ratio, d[0] - m_s_dot,
                                   d[1], d[2], phi_upper, gamma_rate_ff=g_s_dot)
        flags = gflags | rate_flags
        lf = out.flags
        if lf & _F_HIGH and m_s - meas.mach > 0.01:
            flags |= _THRUST
        if lf & _F_LOW and meas.mach - m_s > 0.01:
            flags |= _DRAG
        if lf & _F_ENGINE:
            flags |= _ENGINE
        if lf & _F_CLAMP:
            flags |= _ALIM
        if lf & _F_DE:
            flags |= _ELIM
        return LimitAwareOutput(out, m_s, g_s, mc, gc, d, out.phi_upper_bound, ceiling, flags)

    def _governor_rates(self, targets, velocity_m_s: float) -> tuple[list[float], int]:
        if not self.settings.use_governor:
            return [0.0, 0.0, 0.0, 0.0, 0.0], 0
        return self.governor.derivatives(self._gov, targets[0], targets[1], velocity_m_s)

    def output(self, meas: Measurement, mach_ref: float, gamma_ref: float) -> LimitAwareOutput:
        """The commands at the current internal state and measurements (no state change but
        the law's warm start)."""
        if not self._initialized:
            self.initialize(meas, mach_ref, gamma_ref)
        else:
            self._check(meas)
        p, _ = self._prepare(meas)
        targets = self._targets(meas, mach_ref, gamma_ref, p.v)
        return self._evaluate(meas, p, targets, self._governor_rates(targets, p.v)[1])

    def rhs(self, meas: Measurement, mach_ref: float, gamma_ref: float
            ) -> tuple[LimitAwareOutput, list[float]]:
        """The output and the derivative of :meth:`state_vector` (continuous form, for the
        monolithic reference)."""
        self._check(meas)
        p, f = self._prepare(meas)
        targets = self._targets(meas, mach_ref, gamma_ref, p.v)
        gdot, rflags = self._governor_rates(targets, p.v)
        out = self._evaluate(meas, p, targets, rflags)
        if self.settings.use_observer:
            y = (meas.mach, meas.gamma_rad, meas.q_rad_s)
            xid = list(self.observer.derivatives(self._xi, y, f))
        else:
            xid = [0.0, 0.0, 0.0]
        return out, xid + list(gdot)

    def advance(self, meas: Measurement, mach_ref: float, gamma_ref: float, h_s: float
                ) -> LimitAwareOutput:
        """Advance the internal states over a communication step ``h_s`` that ends at ``meas``
        (the observer with the measurements interpolated from the last call's; the filter with
        the limited commands at ``meas`` held), then the output there."""
        if not self._initialized:
            return self.output(meas, mach_ref, gamma_ref)
        self._check(meas)
        p, f = self._prepare(meas)
        targets = self._targets(meas, mach_ref, gamma_ref, p.v)
        y = (meas.mach, meas.gamma_rad, meas.q_rad_s)
        rflags = 0
        if h_s > 0.0:
            if self.settings.use_observer:
                self._xi = self.observer.advance(self._xi, self._y0, self._f0, y, f, h_s)
            if self.settings.use_governor:
                self._gov, rflags = self.governor.advance(self._gov, targets[0], targets[1], h_s, p.v)
        elif self.settings.use_governor:
            rflags = self._governor_rates(targets, p.v)[1]
        self._y0, self._f0 = y, f
        return self._evaluate(meas, p, targets, rflags)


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


def build_controller(settings: dict[str, Any] | None = None) -> "ImcController | LimitAwareImc":
    """The controller the FMU ``HsvImcController`` runs, from its parameters.

    Parameters
    ----------
    settings : dict, optional
        Any of :data:`CONTROLLER_PARAMETERS` (missing ones take their defaults).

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
                        else ALPHA_REF_LIMITS_RAD)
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
        from ..envelope import ceiling_table
        ceiling = ceiling_table(float(s["ceiling_phi_margin"])).altitude_m
    return LimitAwareImc(
        law, observer_bandwidths_1_s=(s["observer_bandwidth_mach_1_s"], s["observer_bandwidth_gamma_1_s"],
                                      s["observer_bandwidth_q_1_s"]),
        use_observer=bool(s["observer"]), observer_init=("steady", "zero")[init], governor=gov,
        use_governor=bool(s["command_shaping"]), ceiling=ceiling,
        use_engine_limit=bool(s["engine_limit"]))
