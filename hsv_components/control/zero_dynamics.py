"""Zero dynamics of the hypersonic vehicle (thesis Section 4.2, Eq. 4.8--4.38, Table 4.1, Fig. 4.2).

The law (:func:`zero_dynamics_law`)
-----------------------------------
Inputs that hold Mach number and flight-path angle, ``M_dot = 0`` and ``gamma_dot = 0``, from
the *sign-corrected* compact CDM (:func:`hsv_components.design_model.cdm.compact_derivatives`: sign slips of
thesis Eq. 2.35, 2.41/4.8 and 4.9, re-derived from Eq. 2.2)::

    (i)  M_dot     = c0 + c1 phi cos a - c2 de - c3 de^2 - c4 sin g                 = 0
    (ii) gamma_dot = c5 + (c1/M) phi sin a + c6 de - (c4/M) cos g + c7 M cos g       = 0

(a = alpha, g = gamma, de = delta_e, c5 = q S/(m M v_s) (t0 sin a + l0)).  phi is eliminated
*exactly* by sin(a) (i) - M cos(a) (ii): its terms c1 phi cos a sin a cancel without any
small-angle step, leaving A de^2 + B de + C = 0 (Eq. 4.23) with

=====  ==============================================================  =========================
term   derived here (exact trigonometry)                               printed (4.24--4.26)
=====  ==============================================================  =========================
A      -c3 sin a                                                       c3 a
B      -(c2 sin a + M c6 cos a)                                        c2 a + c6 M
C      c0 sin a - M c5 cos a + c4 cos(a + g) - c7 M^2 cos g cos a      c0 a - c5 M + c4 cos(g + a)
                                                                       - c7 M^2 cos g
=====  ==============================================================  =========================

Corrections versus the print, each traced to one corrected equation:

* A: sign.  The elevator drag enters (i) as ``-c3 de^2`` (4.8 prints ``+``; c3 = q S d2/(m v_s)
  is a positive drag coefficient, Eq. 2.33); sin(a) (i) carries it into A unchanged.
* B, c2 term: sign, for the same reason (``-c2 de`` in (i)).
* B, c6 term: sign.  Elevator lift raises gamma_dot, ``+c6 de`` in (ii) (4.9/4.14 print ``-``);
  -M cos(a) (ii) turns it into ``-M c6 cos a``.
* C: the printed form (4.21 before the small-angle step) is right; c5 must be the corrected
  Eq. 2.35, ``t0 sin a + l0``.  The ``c4 cos(a + g)`` term collects ``-c4 sin g sin a`` (from
  sin(a) (i)) and ``+c4 cos g cos a`` (from -M cos(a) (ii)); a C written as
  ``c0 sin a - M cos a (c5 - (c4/M) cos g + c7 M cos g)`` misses ``-c4 sin g sin a`` and is
  right only at gamma = 0.
* With ``small_angle=True`` the thesis's step 4.22 is taken (sin a -> a, cos a -> 1 in A, B, C,
  ``c4 cos(g + a)`` kept as printed) with the corrected signs: A = -c3 a, B = -(c2 a + M c6),
  C = c0 a - M c5 + c4 cos(g + a) - c7 M^2 cos g.

Root.  Of the two roots the *regular* one is continuous with trim: it tends to -C/B as A -> 0
(the other runs off as -B/A).  It is computed as de = C/q, q = -(B + sign(B) sqrt(B^2 - 4AC))/2,
which has no cancellation and no singularity at A = 0.  Here A < 0 and B < 0 (c3, c6 > 0,
a > 0); multiplying the quadratic by -1 gives the thesis's convention (A > 0, B > 0), where the
regular root is the ``+`` root of 4.27/4.30 -- so the thesis's root choice survives the sign
correction.  ``B^2 - 4AC < 0`` (no real root) is reported, never a NaN.

phi (Eq. 4.29/4.31, corrected) from (ii)::

    phi = M [-c5 - c6 de + (c4/M) cos g - c7 M cos g] / (c1 sin a)

(4.29 prints ``+c6 de``).  It is 0/0 at a = 0: with the exact root the numerator equals
``-sin a (c0 - c2 de - c3 de^2 - c4 sin g)/cos a``, so phi stays finite in exact arithmetic, but
the quotient loses digits as eps/|a|.  |a| below ``singular_alpha_rad`` is reported as
``"singular_alpha"``.  ``phi_equation="mach"`` takes phi from (i) instead,
``phi = (-c0 + c2 de + c3 de^2 + c4 sin g)/(c1 cos a)`` -- the same value wherever both are
defined, and regular at a = 0 (not the thesis's choice; offered to show that the singularity
is one of Eq. 4.31, not of the zero dynamics).

The run (:func:`simulate_zero_dynamics`)
----------------------------------------
The law, with c0..c10 of the CDM fitted to the truth model (:func:`~hsv_components.design_model.cdm_fit.
fitted_cdm_model`) evaluated at the truth model's current M = V/a(h), alpha, h and eta, drives
the *truth model* directly (or through the actuators).  Because the CDM is a fit, the law is
not an exact inversion of the truth model: Mdot and gamma_dot are small but not zero, and the
equilibrium of the resulting zero dynamics, alpha_eq (:func:`zero_dynamics_equilibrium`: the
alpha where the truth model's Q_dot vanishes under the law), is not the truth-model trim alpha.
alpha and Q diverge exponentially from alpha_eq; the rate is compared with the right-half-plane
transmission zero (delta_e, phi) -> (M, gamma) of the truth model linearized at Table 4.1.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from .actuator import ELEVATOR, FUEL_AIR_RATIO, channel_derivative
from ..design_model.cdm import CdmModel, compact_coefficients, compact_derivatives
from ..simulation import RunStopped, integrate_with_stops
from ..errors import OutOfDomainError, TrimError
from ..state import ETA, ETA_DOT, N_STATES, StateIndex
from ..units import DEG, FT

_S = StateIndex

__all__ = [
    "TABLE_4_1_MACH", "TABLE_4_1_ALTITUDE_M", "TABLE_4_1_GAMMA_RAD", "TABLE_4_1_ALPHA_RAD",
    "DEFAULT_ALPHA_OFFSET_RAD", "DEFAULT_ALPHA_THRESHOLD_RAD", "DEFAULT_SINGULAR_ALPHA_RAD",
    "DEFAULT_DURATION_S", "STOP_REASONS", "LAW_STATUSES",
    "ZeroDynamicsLaw", "ZeroDynamicsEquilibrium", "ZeroDynamicsRun", "DivergenceFit",
    "zero_dynamics_law", "zero_dynamics_equilibrium", "simulate_zero_dynamics",
    "divergence_rate", "rhp_transmission_zero", "zero_dynamics_report",
]

#: Thesis Table 4.1 (the thesis's alpha_0 is offered as ``start="thesis"``).
TABLE_4_1_MACH = 10.75
TABLE_4_1_ALTITUDE_M = 98_859.0 * FT
TABLE_4_1_GAMMA_RAD = 0.0
TABLE_4_1_ALPHA_RAD = 0.3153 * DEG
#: Initial offset of alpha from the start point (trim or alpha_eq) [rad].
DEFAULT_ALPHA_OFFSET_RAD = 0.01 * DEG
#: |alpha - alpha_0| that ends a run as diverged [rad].
DEFAULT_ALPHA_THRESHOLD_RAD = 5.0 * DEG
#: |alpha| below which Eq. 4.31 is called singular [rad].
DEFAULT_SINGULAR_ALPHA_RAD = 0.01 * DEG
#: Longest run [s]; the divergence takes 1--2 s.
DEFAULT_DURATION_S = 5.0
LAW_STATUSES = ("ok", "no_real_root", "singular_alpha", "degenerate")
STOP_REASONS = ("completed", "alpha_threshold", "left_envelope", "input_limit", "no_real_root",
                "singular_alpha", "degenerate", "out_of_domain", "non_finite", "solver_failed")
PHI_EQUATIONS = ("gamma", "mach")
STARTS = ("trim", "equilibrium", "thesis")


# ----------------------------------------------------------------------------------------
# The law
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class ZeroDynamicsLaw:
    """Inputs that hold M and gamma (Eq. 4.30--4.31, sign-corrected), with their diagnostics.

    ``elevator_rad`` / ``fuel_air_ratio`` are ``None`` when the law is undefined (``status``
    says why); they are never NaN.
    """

    status: str  # one of LAW_STATUSES
    elevator_rad: float | None
    fuel_air_ratio: float | None
    quadratic: tuple[float, float, float]  # (A, B, C) of Eq. 4.23 [1/s per rad^k]
    discriminant: float  # B^2 - 4 A C
    other_root_rad: float | None  # the irregular root (None when A = 0)
    mach: float
    gamma_rad: float
    alpha_rad: float

    @property
    def ok(self) -> bool:
        """Whether the law was built (status ``"ok"``)."""
        return self.status == "ok"


def _quadratic(c, mach, gamma, alpha, small_angle):
    c0, c1, c2, c3, c4, c5, c6, c7 = c[:8]
    if small_angle:
        sa, ca = alpha, 1.0
    else:
        sa, ca = math.sin(alpha), math.cos(alpha)
    cg = math.cos(gamma)
    a = -c3 * sa
    b = -(c2 * sa + mach * c6 * ca)
    cc = c0 * sa - mach * c5 * ca + c4 * math.cos(alpha + gamma) - c7 * mach * mach * cg * ca
    return a, b, cc


def zero_dynamics_law(cdm: CdmModel, mach: float, gamma_rad: float, alpha_rad: float,
                      altitude_m: float, eta_m=None, *, small_angle: bool = False,
                      phi_equation: str = "gamma",
                      singular_alpha_rad: float = DEFAULT_SINGULAR_ALPHA_RAD) -> ZeroDynamicsLaw:
    """delta_e and phi that make the compact CDM's M_dot and gamma_dot zero (Eq. 4.23--4.31).

    Parameters
    ----------
    cdm : CdmModel
        Supplies c0..c10 (:func:`~hsv_components.design_model.cdm.compact_coefficients`).
    mach : float
        Mach number [-].
    gamma_rad, alpha_rad : float
        Flight-path angle and angle of attack [rad].
    altitude_m : float
        Altitude [m].
    eta_m : sequence of 3 float, optional
        Modal coordinates [m] (enter the c's of a flexible CDM).
    small_angle : bool
        Use the thesis's small-angle quadratic 4.22 (module docstring) instead of the exact one.
    phi_equation : {"gamma", "mach"}
        phi from the gamma_dot equation (Eq. 4.31, thesis, default) or from the M_dot equation.
    singular_alpha_rad : float
        With ``phi_equation="gamma"``, |alpha| below this is ``"singular_alpha"`` [rad].

    Returns
    -------
    ZeroDynamicsLaw
        ``status`` ``"ok"``, ``"no_real_root"`` (B^2 - 4AC < 0), ``"singular_alpha"`` (4.31 at
        alpha -> 0; ``elevator_rad`` is still given) or ``"degenerate"`` (A = B = 0, or
        c1 = 0).  Never raises for a physical state, never returns NaN.
    """
    if phi_equation not in PHI_EQUATIONS:
        raise ValueError(f"phi_equation={phi_equation!r} is not allowed; allowed: {list(PHI_EQUATIONS)}")
    c = compact_coefficients(cdm, mach, altitude_m, alpha_rad, eta_m)
    a, b, cc = _quadratic(c, mach, gamma_rad, alpha_rad, small_angle)
    disc = b * b - 4.0 * a * cc

    def out(status, de=None, phi=None, other=None):
        return ZeroDynamicsLaw(status, de, phi, (a, b, cc), disc, other, mach, gamma_rad, alpha_rad)

    if not math.isfinite(disc):
        return out("degenerate")
    if disc < 0.0:
        return out("no_real_root")
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
    if q == 0.0:
        return out("degenerate")
    de = cc / q
    other = q / a if a != 0.0 else None
    c0, c1, c2, c3, c4, c5, c6, c7 = c[:8]
    if phi_equation == "gamma":
        den = c1 * math.sin(alpha_rad)
        if abs(alpha_rad) < singular_alpha_rad or den == 0.0:
            return out("singular_alpha", de, None, other)
        cg = math.cos(gamma_rad)
        phi = mach * (-c5 - c6 * de + c4 / mach * cg - c7 * mach * cg) / den
    else:
        den = c1 * math.cos(alpha_rad)
        if den == 0.0:
            return out("degenerate", de, None, other)
        phi = (-c0 + c2 * de + c3 * de * de + c4 * math.sin(gamma_rad)) / den
    if not (math.isfinite(de) and math.isfinite(phi)):
        return out("degenerate")
    return out("ok", de, phi, other)


def _state_law(cdm, atm, x, small_angle, phi_equation, singular_alpha_rad) -> ZeroDynamicsLaw:
    """The law at a truth-model state x (M = V/a(h), gamma = theta - alpha, eta)."""
    v, alpha, h = float(x[_S.VELOCITY]), float(x[_S.ALPHA]), float(x[_S.ALTITUDE])
    mach = v / atm(h)[3]
    gamma = float(x[_S.PITCH_ANGLE]) - alpha
    eta = (float(x[ETA[0]]), float(x[ETA[1]]), float(x[ETA[2]]))
    return zero_dynamics_law(cdm, mach, gamma, alpha, h, eta, small_angle=small_angle,
                             phi_equation=phi_equation, singular_alpha_rad=singular_alpha_rad)


# ----------------------------------------------------------------------------------------
# Equilibrium of the law on the truth model
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ZeroDynamicsEquilibrium:
    """alpha_eq where the truth model's Q_dot vanishes under the law (V, h, gamma of the trim).

    ``state`` has Q = 0 and the bending coordinates at their static deflection under the law's
    inputs; ``linear_rate_rad_s`` = sqrt(d Q_dot / d alpha) there (the linearized zero-dynamics
    rate of the law on the truth model; NaN-free: None if d Q_dot/d alpha <= 0).
    """

    alpha_rad: float
    state: np.ndarray = field(repr=False)
    law: ZeroDynamicsLaw = field(repr=False)
    mach_dot_1_s: float  # V_dot / a of the truth model there (the law is not an exact inversion)
    gamma_dot_rad_s: float
    dqdot_dalpha_1_s2: float
    linear_rate_rad_s: float | None


def _static_state(model, cdm, atm, base, alpha, law_opts, iterations=40):
    """State with alpha (theta = gamma + alpha), Q = 0, eta static under the law; (x, law, xdot)."""
    x = np.array(base, dtype=float)
    gamma = float(base[_S.PITCH_ANGLE] - base[_S.ALPHA])
    x[_S.ALPHA] = alpha
    x[_S.PITCH_ANGLE] = gamma + alpha
    x[_S.PITCH_RATE] = 0.0
    for i in ETA_DOT:
        x[i] = 0.0
    w2 = [w * w for w in model.params.mode_frequencies_rad_s]
    for _ in range(iterations):
        law = _state_law(cdm, atm, x, *law_opts)
        if not law.ok:
            raise OutOfDomainError("zero_dynamics_law", alpha, context="zero-dynamics equilibrium",
                                   detail=f"law status {law.status!r} at alpha={alpha / DEG:.6g} deg")
        xd = model.derivatives(0.0, x, np.array([law.elevator_rad, law.fuel_air_ratio]))
        step = max(abs(xd[j] / w2[k]) for k, j in enumerate(ETA_DOT))
        for k, (e, j) in enumerate(zip(ETA, ETA_DOT)):
            x[e] += xd[j] / w2[k]  # eta_ddot = -w^2 eta + N(eta) = 0, fixed point
        if step < 1e-13:
            break
    law = _state_law(cdm, atm, x, *law_opts)
    xd = model.derivatives(0.0, x, np.array([law.elevator_rad, law.fuel_air_ratio]))
    return x, law, xd


def zero_dynamics_equilibrium(model=None, cdm: CdmModel | None = None, trim_result=None, *,
                              small_angle: bool = False, phi_equation: str = "gamma",
                              singular_alpha_rad: float = DEFAULT_SINGULAR_ALPHA_RAD,
                              search_half_width_rad: float = 1.0 * DEG) -> ZeroDynamicsEquilibrium:
    """The equilibrium alpha_eq of the law applied to the truth model, near the trim.

    Parameters
    ----------
    model : TruthModel, optional
        Default: the calibrated truth model (envelope and input checks are not applied here).
    cdm : CdmModel, optional
        Default :func:`~hsv_components.design_model.cdm_fit.fitted_cdm_model`.
    trim_result : TrimResult, optional
        Default: the truth-model trim at Table 4.1.
    small_angle, phi_equation, singular_alpha_rad
        Options of :func:`zero_dynamics_law`.
    search_half_width_rad : float
        alpha_eq is bracketed within this distance of the trim alpha [rad].

    Raises
    ------
    TrimError
        If Q_dot does not change sign within the search interval.
    """
    model, cdm, tr, atm = _defaults(model, cdm, trim_result)
    opts = (small_angle, phi_equation, singular_alpha_rad)

    def qdot(alpha):
        return _static_state(model, cdm, atm, tr.state, alpha, opts)[2][_S.PITCH_RATE]

    a0 = tr.alpha_rad
    grid = a0 + np.linspace(-1.0, 1.0, 41) * search_half_width_rad
    vals = []
    for a in grid:
        try:
            vals.append(qdot(a))
        except OutOfDomainError:
            vals.append(None)
    # the sign change closest to the trim alpha
    brackets = [(grid[i], grid[i + 1]) for i in range(len(grid) - 1)
                if vals[i] is not None and vals[i + 1] is not None and vals[i] * vals[i + 1] <= 0.0]
    if not brackets:
        raise TrimError(f"zero-dynamics equilibrium: Q_dot of the truth model under the law does not "
                        f"change sign within {search_half_width_rad / DEG:g} deg of the trim alpha "
                        f"{a0 / DEG:.6g} deg")
    lo, hi = min(brackets, key=lambda br: abs(0.5 * (br[0] + br[1]) - a0))
    a_eq = brentq(qdot, lo, hi, xtol=1e-15, rtol=1e-14)
    x, law, xd = _static_state(model, cdm, atm, tr.state, a_eq, opts)
    h = 1e-5
    slope = (qdot(a_eq + h) - qdot(a_eq - h)) / (2.0 * h)
    vs = atm(float(x[_S.ALTITUDE]))[3]
    return ZeroDynamicsEquilibrium(
        alpha_rad=float(a_eq), state=x, law=law, mach_dot_1_s=float(xd[_S.VELOCITY] / vs),
        gamma_dot_rad_s=float(xd[_S.PITCH_ANGLE] - xd[_S.ALPHA]), dqdot_dalpha_1_s2=float(slope),
        linear_rate_rad_s=math.sqrt(slope) if slope > 0.0 else None)


# ----------------------------------------------------------------------------------------
# Simulation
# ----------------------------------------------------------------------------------------
def _defaults(model, cdm, trim_result):
    from ..physics.atmosphere import atmosphere_function
    from ..design_model.cdm_fit import fitted_cdm_model
    from ..operating_points.trim import trim
    from ..physics.truth_model import TruthModel

    params = model.params if model is not None else None
    plant = TruthModel(params, check_envelope=False, check_inputs=False)
    cdm = cdm if cdm is not None else fitted_cdm_model(plant.params)
    tr = trim_result if trim_result is not None else trim(
        TruthModel(plant.params), mach=TABLE_4_1_MACH, altitude_m=TABLE_4_1_ALTITUDE_M,
        gamma_rad=TABLE_4_1_GAMMA_RAD)
    return plant, cdm, tr, atmosphere_function(plant.params.atmosphere)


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
        """First time |alpha - alpha_0| reaches ``change_rad`` (linear interpolation), or None."""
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
    plant, cdm, tr, atm = _defaults(model, cdm, trim_result)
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
            cache["law"] = _state_law(cdm, atm, y[:n], *opts)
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
        law = _state_law(cdm, atm, row, *opts)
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
    a, b, cc = _quadratic(c, mach, gamma, alpha, small_angle)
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


# ----------------------------------------------------------------------------------------
# Divergence rate and the transmission zero
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class DivergenceFit:
    """Exponential divergence rate of alpha - alpha_eq fitted on a run."""

    rate_rad_s: float | None  # slope of log|alpha - alpha_eq| over the window
    two_exponential_rate_rad_s: float | None  # lambda of a e^(lt) + b e^(-lt) + c, same samples
    window_s: tuple[float, float] | None
    n_samples: int
    rms_log_residual: float | None
    #: the window starts ``settle_e_folds`` e-folds after the start (False: too short a run, the
    #: log fit then includes the start transient and underestimates the rate)
    settled: bool


def divergence_rate(t_s, alpha_rad, alpha_eq_rad: float, *,
                    upper_rad: float = 1.0 * DEG, settle_e_folds: float = 3.0) -> DivergenceFit:
    """Fit the divergence rate of alpha from alpha_eq over the exponential phase of a run.

    The window keeps the samples before |alpha - alpha_eq| first exceeds ``upper_rad`` (the
    linear regime) and after ``settle_e_folds`` e-folding times of a first estimate (so that the
    decaying e^(-lambda t) partner of a start from rest, and the start transient, have died
    out); log|alpha - alpha_eq| is fitted by a straight line there, iterating the window twice.
    The two-exponential fit a e^(lambda t) + b e^(-lambda t) + c over all samples before the
    upper bound is a cross-check that needs neither the settling cut nor an exact alpha_eq.
    """
    t = np.asarray(t_s, dtype=float)
    d = np.asarray(alpha_rad, dtype=float) - alpha_eq_rad
    big = np.nonzero(np.abs(d) > upper_rad)[0]
    end = int(big[0]) if big.size else len(t)
    t, d = t[:end], d[:end]
    ok = np.abs(d) > 0.0
    rate = window = rms = None
    n_used = 0
    settled = False
    if np.count_nonzero(ok) >= 8:
        sel = ok.copy()
        for _ in range(3):
            if np.count_nonzero(sel) < 8:
                settled = False
                break
            tt, ll = t[sel], np.log(np.abs(d[sel]))
            slope, icpt = np.polyfit(tt, ll, 1)
            rate, window, n_used = float(slope), (float(tt[0]), float(tt[-1])), int(tt.size)
            rms = float(np.sqrt(np.mean((ll - (slope * tt + icpt)) ** 2)))
            if not slope > 0.0:
                break
            settled = bool(tt[0] >= t[0] + 0.9 * settle_e_folds / slope)
            sel = ok & (t >= t[0] + settle_e_folds / slope)
    lam2 = None
    if t.size >= 8 and t[-1] > t[0]:
        tt = t - t[0]

        def resid(lam):
            m = np.column_stack((np.exp(lam * tt), np.exp(-lam * tt), np.ones_like(tt)))
            coef, *_ = np.linalg.lstsq(m, d, rcond=None)
            return float(np.sum((m @ coef - d) ** 2))

        span = float(tt[-1])
        res = minimize_scalar(resid, bounds=(0.05, min(200.0, 50.0 / span)), method="bounded",
                              options={"xatol": 1e-8})
        lam2 = float(res.x)
    return DivergenceFit(rate, lam2, window, n_used, rms, settled)


def rhp_transmission_zero(model=None, trim_result=None) -> tuple[float, np.ndarray]:
    """The positive real transmission zero (delta_e, phi) -> (M, gamma) of the linearized truth model.

    Returns (zero [1/s], all zeros_mach_gamma).  Default: the calibrated truth model at Table 4.1.
    """
    from ..operating_points.linearize import linearize
    from ..operating_points.trim import trim
    from ..physics.truth_model import TruthModel

    model = model if model is not None else TruthModel()
    tr = trim_result if trim_result is not None else trim(
        model, mach=TABLE_4_1_MACH, altitude_m=TABLE_4_1_ALTITUDE_M, gamma_rad=TABLE_4_1_GAMMA_RAD)
    z = linearize(model, tr).zeros_mach_gamma
    real_pos = [float(v.real) for v in z
                if v.real > 1e-3 and abs(v.imag) <= 1e-6 * max(1.0, abs(v.real))]
    if not real_pos:
        raise ValueError(f"no positive real transmission zero among {z}")
    return max(real_pos), z


def _cdm_linear_rate(cdm, atm, x, opts, h=1e-6):
    """sqrt(d/d alpha (c8 + c9 phi + c10 de)) on the CDM under the law (state x; eta, M, gamma held)."""
    def qdot(alpha):
        y = np.array(x, dtype=float)
        gamma = float(y[_S.PITCH_ANGLE] - y[_S.ALPHA])
        y[_S.ALPHA] = alpha
        y[_S.PITCH_ANGLE] = gamma + alpha
        law = _state_law(cdm, atm, y, *opts)
        mach = float(y[_S.VELOCITY]) / atm(float(y[_S.ALTITUDE]))[3]
        eta = tuple(float(y[i]) for i in ETA)
        return compact_derivatives(cdm, mach, gamma, alpha, 0.0, float(y[_S.ALTITUDE]),
                                   law.elevator_rad, law.fuel_air_ratio, eta)[3]
    a = float(x[_S.ALPHA])
    s = (qdot(a + h) - qdot(a - h)) / (2 * h)
    return math.sqrt(s) if s > 0 else None


def zero_dynamics_report(*, offset_rad: float = DEFAULT_ALPHA_OFFSET_RAD,
                         alpha_threshold_rad: float = DEFAULT_ALPHA_THRESHOLD_RAD) -> dict:
    """The numbers of Section 4.2 on our truth model, for the notes (JSON-able).

    Runs (``*_actuators`` through the actuators, the others without): alpha_eq + offset and
    alpha_eq - offset (both directions of the divergence), trim + offset, and the thesis's
    alpha_0.  Reports alpha_eq, the fitted rates, the RHP transmission zero, their ratio (the
    headline ``divergence_rate_rad_s`` is the mean of the two equilibrium runs without
    actuators), the linearized rates of the law on the truth model and on the CDM, and each
    run's stop reason, stop time and times to |alpha - alpha_0| = 0.1, 0.5, 1, 2, 5 deg.
    """
    from ..physics.truth_model import TruthModel

    model = TruthModel()
    plant, cdm, tr, atm = _defaults(model, None, None)
    zero, zeros = rhp_transmission_zero(model, tr)
    eq = zero_dynamics_equilibrium(plant, cdm, tr)
    runs = {
        "equilibrium_plus": dict(start="equilibrium", alpha_offset_rad=offset_rad),
        "equilibrium_minus": dict(start="equilibrium", alpha_offset_rad=-offset_rad),
        "equilibrium_plus_actuators": dict(start="equilibrium", alpha_offset_rad=offset_rad,
                                           with_actuators=True),
        "equilibrium_minus_actuators": dict(start="equilibrium", alpha_offset_rad=-offset_rad,
                                            with_actuators=True),
        "trim_plus": dict(start="trim", alpha_offset_rad=offset_rad),
        "trim_plus_actuators": dict(start="trim", alpha_offset_rad=offset_rad, with_actuators=True),
        "thesis_alpha0": dict(start="thesis", alpha_offset_rad=0.0),
        "thesis_alpha0_actuators": dict(start="thesis", alpha_offset_rad=0.0, with_actuators=True),
    }
    out: dict = {
        "condition": {"mach": TABLE_4_1_MACH, "altitude_ft": TABLE_4_1_ALTITUDE_M / FT,
                      "gamma_deg": 0.0},
        "trim": {"alpha_deg": tr.alpha_rad / DEG, "elevator_deg": tr.elevator_rad / DEG,
                 "fuel_air_ratio": tr.fuel_air_ratio},
        "law_at_trim": None,
        "equilibrium": {"alpha_eq_deg": eq.alpha_rad / DEG,
                        "alpha_eq_minus_trim_deg": (eq.alpha_rad - tr.alpha_rad) / DEG,
                        "elevator_deg": eq.law.elevator_rad / DEG,
                        "fuel_air_ratio": eq.law.fuel_air_ratio,
                        "mach_dot_1_s": eq.mach_dot_1_s, "gamma_dot_deg_s": eq.gamma_dot_rad_s / DEG,
                        "linear_rate_truth_model_rad_s": eq.linear_rate_rad_s,
                        "linear_rate_cdm_rad_s": _cdm_linear_rate(cdm, atm, eq.state,
                                                                  (False, "gamma",
                                                                   DEFAULT_SINGULAR_ALPHA_RAD))},
        "rhp_transmission_zero_rad_s": zero,
        "transmission_zeros_real_rad_s": sorted(float(z.real) for z in zeros if abs(z.imag) < 1e-6),
        "runs": {},
    }
    law0 = _state_law(cdm, atm, tr.state, False, "gamma", DEFAULT_SINGULAR_ALPHA_RAD)
    out["law_at_trim"] = {"status": law0.status,
                          "elevator_deg": None if law0.elevator_rad is None else law0.elevator_rad / DEG,
                          "fuel_air_ratio": law0.fuel_air_ratio}
    rates = []
    for name, kw in runs.items():
        run = simulate_zero_dynamics(model=model, cdm=cdm, trim_result=tr,
                                     alpha_threshold_rad=alpha_threshold_rad, **kw)
        fit = divergence_rate(run.t_s, run.state[:, _S.ALPHA], eq.alpha_rad)
        s = run.summary()
        s["divergence_rate_rad_s"] = fit.rate_rad_s
        s["two_exponential_rate_rad_s"] = fit.two_exponential_rate_rad_s
        s["fit_window_s"] = fit.window_s
        s["fit_settled"] = fit.settled
        s["rate_over_zero"] = None if fit.rate_rad_s is None else fit.rate_rad_s / zero
        s["direction"] = ("up" if run.state[-1, _S.ALPHA] > eq.alpha_rad else "down")
        out["runs"][name] = s
        if name in ("equilibrium_plus", "equilibrium_minus") and fit.rate_rad_s is not None:
            rates.append(fit.rate_rad_s)
    out["divergence_rate_rad_s"] = float(np.mean(rates)) if rates else None
    out["rate_over_zero"] = None if not rates else float(np.mean(rates)) / zero
    return out
