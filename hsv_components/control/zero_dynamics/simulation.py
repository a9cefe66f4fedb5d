"""The simulation of the zero dynamics (thesis Fig. 4.2) and the reasons a run stops.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..actuator import ELEVATOR, FUEL_AIR_RATIO, channel_derivative
from ...design_model.cdm import CdmModel, compact_coefficients
from ...simulation import RunStopped, integrate_with_stops
from ...errors import OutOfDomainError, TrimError
from ...state import ETA, ETA_DOT, N_STATES, StateIndex
from ...units import DEG, FT
from .law import (DEFAULT_ALPHA_OFFSET_RAD, DEFAULT_ALPHA_THRESHOLD_RAD, DEFAULT_DURATION_S,
                  DEFAULT_SINGULAR_ALPHA_RAD, PHI_EQUATIONS, STARTS, TABLE_4_1_ALPHA_RAD,
                  ZeroDynamicsEquilibrium, default_models, law_at_state, law_quadratic,
                  zero_dynamics_equilibrium)


_S = StateIndex

# ----------------------------------------------------------------------------------------
# Simulation
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ZeroDynamicsRun:
    """Result of :func:`simulate_zero_dynamics` (SI; rows are the accepted steps)."""

    t_s: np.ndarray
    state: np.ndarray  # (n, 11) truth-model state
    inputs: np.ndarray  # (n, 2) inputs applied to the truth model (law, or actuator positions)
    commands: np.ndarray  # (n, 2) the law's delta_e, phi (equal to inputs without actuators)
    mach: np.ndarray
    gamma_rad: np.ndarray
    alpha0_rad: float
    alpha_eq_rad: float | None
    stop_reason: str  # one of STOP_REASONS
    stop_message: str
    with_actuators: bool
    start: str
    trim: object = field(repr=False)
    equilibrium: ZeroDynamicsEquilibrium | None = field(repr=False, default=None)

    @property
    def stop_time_s(self) -> float:
        """The time [s] the run reached (its last sample)."""
        return float(self.t_s[-1])

    def summary(self) -> dict:
        """JSON-able numbers of the run."""
        a = self.state[:, _S.ALPHA]
        q = self.state[:, _S.PITCH_RATE]
        tol = 1e-9  # a run stopped by an input-limit event ends on the limit to round-off
        cmd_beyond = ((self.commands[:, 0] < ELEVATOR.position_min - tol)
                      | (self.commands[:, 0] > ELEVATOR.position_max + tol)
                      | (self.commands[:, 1] < FUEL_AIR_RATIO.position_min - tol)
                      | (self.commands[:, 1] > FUEL_AIR_RATIO.position_max + tol))
        return {
            "start": self.start, "with_actuators": self.with_actuators,
            "alpha0_deg": self.alpha0_rad / DEG,
            "alpha_eq_deg": None if self.alpha_eq_rad is None else self.alpha_eq_rad / DEG,
            "stop_reason": self.stop_reason, "stop_message": self.stop_message,
            "stop_time_s": self.stop_time_s,
            "final_alpha_deg": float(a[-1]) / DEG, "final_pitch_rate_deg_s": float(q[-1]) / DEG,
            "max_abs_mach_change": float(np.max(np.abs(self.mach - self.mach[0]))),
            "max_abs_gamma_change_deg": float(np.max(np.abs(self.gamma_rad - self.gamma_rad[0]))) / DEG,
            "elevator_range_deg": [float(self.commands[:, 0].min()) / DEG,
                                   float(self.commands[:, 0].max()) / DEG],
            "fuel_air_ratio_range": [float(self.commands[:, 1].min()), float(self.commands[:, 1].max())],
            "first_command_beyond_limit_s": (float(self.t_s[np.argmax(cmd_beyond)])
                                             if cmd_beyond.any() else None),
            "time_to_alpha_change_s": {f"{d:g}_deg": self.time_to_alpha_change(d * DEG)
                                       for d in (0.1, 0.5, 1.0, 2.0, 5.0)},
        }

    def time_to_alpha_change(self, change_rad: float) -> float | None:
        """First time |alpha - alpha_0| reaches ``change_rad`` (linear interpolation), or None.

        Parameters
        ----------
        change_rad : float
            The change of angle of attack [rad], > 0.

        Returns
        -------
        float or None
            Time [s].
        """
        d = np.abs(self.state[:, _S.ALPHA] - self.alpha0_rad)
        i = np.nonzero(d >= change_rad)[0]
        if not i.size:
            return None
        k = int(i[0])
        if k == 0:
            return float(self.t_s[0])
        f = (change_rad - d[k - 1]) / (d[k] - d[k - 1])
        return float(self.t_s[k - 1] + f * (self.t_s[k] - self.t_s[k - 1]))


def simulate_zero_dynamics(*, model=None, cdm: CdmModel | None = None, trim_result=None,
                           start: str = "trim", alpha_offset_rad: float | None = None,
                           alpha_threshold_rad: float = DEFAULT_ALPHA_THRESHOLD_RAD,
                           duration_s: float = DEFAULT_DURATION_S, with_actuators: bool = False,
                           small_angle: bool = False, phi_equation: str = "gamma",
                           singular_alpha_rad: float = DEFAULT_SINGULAR_ALPHA_RAD,
                           method: str = "DOP853", rtol: float = 1e-10, atol=None,
                           max_step: float = math.inf) -> ZeroDynamicsRun:
    """Apply the zero-dynamics law to the truth model from Table 4.1 (thesis Fig. 4.2).

    Parameters
    ----------
    model : TruthModel, optional
        Parameters of the plant (default calibrated).  The plant runs with the envelope and input
        checks off; both are terminal events here (see Returns).
    cdm : CdmModel, optional
        Default: the CDM fitted to the truth model.
    trim_result : TrimResult, optional
        Default: the truth-model trim at Table 4.1 (M 10.75, h 98,859 ft, gamma 0).
    start : {"trim", "equilibrium", "thesis"}
        alpha_0 = trim alpha + offset (default), alpha_eq + offset
        (:func:`zero_dynamics_equilibrium`, with eta at its static deflection there), or the
        thesis's 0.3153 deg + offset.  V, h, gamma = 0 and Q = 0 as Table 4.1; eta of the trim
        for "trim" and "thesis".
    alpha_offset_rad : float, optional
        Default :data:`DEFAULT_ALPHA_OFFSET_RAD` for "trim"/"equilibrium", 0 for "thesis".
    alpha_threshold_rad : float
        The run ends as ``"alpha_threshold"`` when |alpha - alpha_0| reaches it.
    duration_s : float
        Longest run [s].
    with_actuators : bool
        Feed the law's commands through the actuators (position-limited, Eq. 3.6--3.7); the
        actuators start at the law's values.  Commands beyond Table 2.1 then saturate (see
        ``summary()["first_command_beyond_limit_s"]``) instead of ending the run.
    small_angle, phi_equation, singular_alpha_rad
        Options of :func:`zero_dynamics_law`.
    method, rtol, atol, max_step
        Passed to :func:`scipy.integrate.solve_ivp`.

    Returns
    -------
    ZeroDynamicsRun
        The trajectory up to the stop and ``stop_reason``: ``"alpha_threshold"``,
        ``"left_envelope"`` (M, h or alpha crossed a Table 2.2 bound), ``"input_limit"``
        (without actuators: the law's delta_e or phi crossed a Table 2.1 limit),
        ``"no_real_root"`` (B^2 - 4AC crossed 0), ``"singular_alpha"`` (|alpha| reached
        ``singular_alpha_rad``), all located by terminal events so that the trajectory ends on
        the boundary; ``"out_of_domain"`` (another truth-model domain error in a trial step,
        e.g. thermal choking: the trajectory ends at the last accepted step); ``"degenerate"``,
        ``"non_finite"``, ``"solver_failed"``, ``"completed"``.  Never raises for a physical
        stop, never returns NaN.

    Notes
    -----
    Inside the step in which the discriminant crosses zero the right-hand side uses
    sqrt(max(B^2 - 4AC, 0)), and inside the step in which |alpha| crosses ``singular_alpha_rad``
    it evaluates Eq. 4.31 as it stands (finite for alpha != 0): continuations that only the
    solver's trial stages see, since the events end the returned trajectory on the boundary.
    """
    if start not in STARTS:
        raise ValueError(f"start={start!r} is not allowed; allowed: {list(STARTS)}")
    if phi_equation not in PHI_EQUATIONS:
        raise ValueError(f"phi_equation={phi_equation!r} is not allowed; allowed: {list(PHI_EQUATIONS)}")
    if not (alpha_threshold_rad > 0.0):
        raise ValueError(f"alpha_threshold_rad={alpha_threshold_rad!r} must be > 0")
    plant, cdm, tr, atm = default_models(model, cdm, trim_result)
    p = plant.params
    opts = (small_angle, phi_equation, singular_alpha_rad)
    try:
        eq = zero_dynamics_equilibrium(plant, cdm, tr, small_angle=small_angle,
                                       phi_equation=phi_equation,
                                       singular_alpha_rad=singular_alpha_rad)
    except (TrimError, OutOfDomainError):
        eq = None
    if start == "equilibrium" and eq is None:
        raise TrimError("start='equilibrium': no equilibrium of the law on the truth model was found")
    if alpha_offset_rad is None:
        alpha_offset_rad = 0.0 if start == "thesis" else DEFAULT_ALPHA_OFFSET_RAD
    x0 = np.array(eq.state if start == "equilibrium" else tr.state, dtype=float)
    base_alpha = {"trim": tr.alpha_rad, "thesis": TABLE_4_1_ALPHA_RAD,
                  "equilibrium": eq.alpha_rad if eq else None}[start]
    gamma0 = float(tr.state[_S.PITCH_ANGLE] - tr.state[_S.ALPHA])
    alpha0 = base_alpha + alpha_offset_rad
    x0[_S.ALPHA] = alpha0
    x0[_S.PITCH_ANGLE] = gamma0 + alpha0
    x0[_S.PITCH_RATE] = 0.0
    for i in ETA_DOT:
        x0[i] = 0.0
    n = N_STATES
    de_lo, de_hi = p.elevator_range_rad
    phi_lo, phi_hi = p.fuel_air_ratio_range
    chans = (ELEVATOR, FUEL_AIR_RATIO)

    # the law at a state, cached for the event functions that share (t, y)
    cache: dict = {"key": None, "law": None}

    def law_at(y):
        key = y[:n].tobytes()
        if cache["key"] != key:
            cache["key"] = key
            cache["law"] = law_at_state(cdm, atm, y[:n], *opts)
        return cache["law"]

    def soft_inputs(y):
        """The law's inputs, with sqrt(max(D, 0)) inside the crossing step (see Notes)."""
        law = law_at(y)
        if law.status in ("no_real_root", "singular_alpha"):
            extended = _extended_law(cdm, atm, y[:n], opts)
            if extended is not None:
                return extended
        if not law.ok:
            raise RunStopped(law.status, f"zero-dynamics law: {law.status} at alpha="
                                          f"{law.alpha_rad / DEG:.6g} deg in a trial step")
        return law.elevator_rad, law.fuel_air_ratio

    def rhs(t, y):
        x = y[:n]
        if with_actuators:
            de_c, phi_c = soft_inputs(y)
            pos = y[n:n + 2]
            out = np.empty(n + 2)
            out[:n] = plant.derivatives(t, x, pos)
            out[n] = channel_derivative(chans[0], pos[0], de_c)
            out[n + 1] = channel_derivative(chans[1], pos[1], phi_c)
        else:
            out = plant.derivatives(t, x, np.array(soft_inputs(y)))
        if not np.all(np.isfinite(out)):
            raise RunStopped("non_finite", f"non-finite derivative at t={t:.6g} s")
        return out

    events, names = [], []

    def add(fn, reason, text):
        fn.terminal = True
        fn.direction = -1.0
        events.append(fn)
        names.append((reason, text))

    thr = alpha_threshold_rad
    add(lambda t, y: thr - (y[_S.ALPHA] - alpha0), "alpha_threshold",
        f"alpha - alpha_0 reached +{thr / DEG:g} deg")
    add(lambda t, y: thr + (y[_S.ALPHA] - alpha0), "alpha_threshold",
        f"alpha - alpha_0 reached -{thr / DEG:g} deg")
    m_lo, m_hi = p.mach_range
    h_lo, h_hi = p.altitude_range_m
    a_lo, a_hi = p.alpha_range_rad
    mach_of = lambda y: y[_S.VELOCITY] / atm(y[_S.ALTITUDE])[3]  # noqa: E731
    add(lambda t, y: mach_of(y) - m_lo, "left_envelope", f"left the envelope: mach < {m_lo:g}")
    add(lambda t, y: m_hi - mach_of(y), "left_envelope", f"left the envelope: mach > {m_hi:g}")
    add(lambda t, y: y[_S.ALTITUDE] - h_lo, "left_envelope",
        f"left the envelope: altitude < {h_lo / FT:.6g} ft")
    add(lambda t, y: h_hi - y[_S.ALTITUDE], "left_envelope",
        f"left the envelope: altitude > {h_hi / FT:.6g} ft")
    add(lambda t, y: y[_S.ALPHA] - a_lo, "left_envelope",
        f"left the envelope: alpha < {a_lo / DEG:g} deg")
    add(lambda t, y: a_hi - y[_S.ALPHA], "left_envelope",
        f"left the envelope: alpha > {a_hi / DEG:g} deg")

    def disc_margin(t, y):
        law = law_at(y)
        b = law.quadratic[1]
        return law.discriminant / (b * b) if b != 0.0 else law.discriminant

    add(disc_margin, "no_real_root", "the quadratic 4.30 lost its real roots (B^2 - 4AC = 0)")
    if phi_equation == "gamma":
        add(lambda t, y: abs(y[_S.ALPHA]) - singular_alpha_rad, "singular_alpha",
            f"|alpha| reached {singular_alpha_rad / DEG:g} deg, where Eq. 4.31 is 0/0")
    if not with_actuators:
        def inp(i, sign, bound):
            def g(t, y):
                law = law_at(y)
                v = law.elevator_rad if i == 0 else law.fuel_air_ratio
                if v is None:  # undefined law: its own event handles it
                    return 1.0
                return sign * (bound - v)
            return g
        add(inp(0, 1.0, de_hi), "input_limit", f"delta_e reached +{de_hi / DEG:g} deg (Table 2.1)")
        add(inp(0, -1.0, de_lo), "input_limit", f"delta_e reached {de_lo / DEG:g} deg (Table 2.1)")
        add(inp(1, 1.0, phi_hi), "input_limit", f"phi reached {phi_hi:g} (Table 2.1)")
        add(inp(1, -1.0, phi_lo), "input_limit", f"phi reached {phi_lo:g} (Table 2.1)")

    # Checks at t0 (an event needs a sign change, so a start already past a bound is caught here)
    law0 = law_at(x0)
    y0 = x0
    if with_actuators and law0.elevator_rad is not None and law0.fuel_air_ratio is not None:
        y0 = np.concatenate((x0, [min(max(law0.elevator_rad, de_lo), de_hi),
                                  min(max(law0.fuel_air_ratio, phi_lo), phi_hi)]))
    reason0 = None
    if not law0.ok:
        reason0 = (law0.status, f"zero-dynamics law: {law0.status} at the start, alpha_0="
                                f"{alpha0 / DEG:.6g} deg")
    else:
        for g, (reason, text) in zip(events, names):
            if g(0.0, y0) < 0.0:
                reason0 = (reason, f"{text} at the start (t=0)")
                break
    if reason0 is not None:
        t, y, reason, message = np.array([0.0]), np.array([y0]), reason0[0], reason0[1]
    else:
        if atol is None:
            scale = [1.0, 1e-4, 1e-4, 1.0, 1e-4, 1e-4, 1e-3, 1e-4, 1e-3, 1e-4, 1e-3]
            scale += [1e-4, 1e-4] if with_actuators else []
            atol = 1e-10 * np.array(scale)
        t, y, reason, message = integrate_with_stops(rhs, float(duration_s), y0, events, names,
                                                      method=method, rtol=rtol, atol=atol,
                                                      max_step=max_step)
    xs = y[:, :n]
    cmds = []
    for row in xs:
        law = law_at_state(cdm, atm, row, *opts)
        if law.elevator_rad is None or law.fuel_air_ratio is None:
            ext = _extended_law(cdm, atm, row, opts)
            cmds.append(ext if ext is not None else (cmds[-1] if cmds else (0.0, 0.0)))
        else:
            cmds.append((law.elevator_rad, law.fuel_air_ratio))
    cmds = np.array(cmds, dtype=float)
    inputs = y[:, n:n + 2].copy() if with_actuators and y.shape[1] > n else cmds.copy()
    vs = np.array([atm(h)[3] for h in xs[:, _S.ALTITUDE]])
    return ZeroDynamicsRun(
        t_s=np.asarray(t, dtype=float), state=xs.copy(), inputs=inputs, commands=cmds,
        mach=xs[:, _S.VELOCITY] / vs, gamma_rad=xs[:, _S.PITCH_ANGLE] - xs[:, _S.ALPHA],
        alpha0_rad=float(alpha0), alpha_eq_rad=None if eq is None else eq.alpha_rad,
        stop_reason=reason, stop_message=message, with_actuators=with_actuators, start=start,
        trim=tr, equilibrium=eq)


def _extended_law(cdm, atm, x, opts):
    """delta_e, phi continued past the law's own stops, or None where even that is undefined.

    sqrt(max(D, 0)) past B^2 - 4AC = 0, and Eq. 4.31 evaluated inside the ``singular_alpha`` band
    (finite for alpha != 0).  Only the solver's trial stages of the step in which the
    corresponding event is located see these values.
    """
    small_angle, phi_equation, singular_alpha_rad = opts
    v, alpha, h = float(x[_S.VELOCITY]), float(x[_S.ALPHA]), float(x[_S.ALTITUDE])
    mach = v / atm(h)[3]
    gamma = float(x[_S.PITCH_ANGLE]) - alpha
    eta = (float(x[ETA[0]]), float(x[ETA[1]]), float(x[ETA[2]]))
    c = compact_coefficients(cdm, mach, h, alpha, eta)
    a, b, cc = law_quadratic(c, mach, gamma, alpha, small_angle)
    q = -0.5 * (b + math.copysign(math.sqrt(max(b * b - 4.0 * a * cc, 0.0)), b))
    if q == 0.0:
        return None
    de = cc / q
    c0, c1, c2, c3, c4, c5, c6, c7 = c[:8]
    if phi_equation == "gamma":
        den = c1 * math.sin(alpha)
        if den == 0.0:
            return None
        cg = math.cos(gamma)
        phi = mach * (-c5 - c6 * de + c4 / mach * cg - c7 * mach * cg) / den
    else:
        phi = (-c0 + c2 * de + c3 * de * de + c4 * math.sin(gamma)) / (c1 * math.cos(alpha))
    return (de, phi) if math.isfinite(de) and math.isfinite(phi) else None
