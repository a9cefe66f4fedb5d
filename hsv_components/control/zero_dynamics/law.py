"""The zero-dynamics law (thesis Eq. 4.8--4.30): its conditions and defaults, the law at a state
and its equilibrium on the truth model.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from ...design_model.cdm import CdmModel, compact_coefficients
from ...errors import OutOfDomainError, TrimError
from ...state import ETA, ETA_DOT, StateIndex
from ...units import DEG, FT


_S = StateIndex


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


def law_quadratic(c, mach, gamma, alpha, small_angle):
    """(A, B, C) of Eq. 4.23, the law's quadratic in the elevator, at (M, gamma, alpha) [-, rad,
    rad] (``c``: the compact CDM coefficients; ``small_angle``: the thesis's step 4.22).

    Parameters
    ----------
    c : sequence of float
        The compact CDM coefficients (the first 8 are used).
    mach : float
        Mach number [-].
    gamma : float
        Flight-path angle [rad].
    alpha : float
        Angle of attack [rad].
    small_angle : bool
        True: sin alpha ~ alpha, cos alpha ~ 1 (step 4.22).

    Returns
    -------
    tuple of float
        The coefficients (A, B, C) of A de^2 + B de + C = 0.
    """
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
    a, b, cc = law_quadratic(c, mach, gamma_rad, alpha_rad, small_angle)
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


def law_at_state(cdm, atm, x, small_angle, phi_equation, singular_alpha_rad) -> ZeroDynamicsLaw:
    """The law at a truth-model state x (M = V/a(h), gamma = theta - alpha, eta).

    Parameters
    ----------
    cdm : CdmModel
        The design model.
    atm : callable
        Atmosphere, ``h -> (T, p, rho, a)`` (a [m/s] gives M).
    x : array_like
        Truth-model state, shape (11,) (SI).
    small_angle : bool
        The small-angle step 4.22.
    phi_equation : {"gamma", "mach"}
        Which equation gives phi (as :func:`zero_dynamics_law`).
    singular_alpha_rad : float
        Alpha band of the singular point (as :func:`zero_dynamics_law`) [rad].

    Returns
    -------
    ZeroDynamicsLaw
        The law's inputs and diagnostics.

    Raises
    ------
    ValueError
        For another ``phi_equation``.
    """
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
        law = law_at_state(cdm, atm, x, *law_opts)
        if not law.ok:
            raise OutOfDomainError("zero_dynamics_law", alpha, context="zero-dynamics equilibrium",
                                   detail=f"law status {law.status!r} at alpha={alpha / DEG:.6g} deg")
        xd = model.derivatives(0.0, x, np.array([law.elevator_rad, law.fuel_air_ratio]))
        step = max(abs(xd[j] / w2[k]) for k, j in enumerate(ETA_DOT))
        for k, (e, j) in enumerate(zip(ETA, ETA_DOT)):
            x[e] += xd[j] / w2[k]  # eta_ddot = -w^2 eta + N(eta) = 0, fixed point
        if step < 1e-13:
            break
    law = law_at_state(cdm, atm, x, *law_opts)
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
    model, cdm, tr, atm = default_models(model, cdm, trim_result)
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


def default_models(model, cdm, trim_result):
    """The plant, design model, trim and atmosphere of a run: the given ones, or the defaults
    (a truth model without envelope checks, the fitted CDM, the Table 4.1 trim).

    Parameters
    ----------
    model : TruthModel or None
        Source of the parameters (None: the calibrated record).
    cdm : CdmModel or None
        The design model (None: the fitted CDM of the parameters).
    trim_result : TrimResult or None
        The trim (None: the Table 4.1 trim of the truth model).

    Returns
    -------
    tuple
        ``(plant, cdm, trim, atmosphere)``: a :class:`TruthModel` without envelope and input
        checks, the CDM, the trim and the atmosphere's (T, p, rho, a) function.
    """
    from ...physics.atmosphere import atmosphere_function
    from ...design_model.cdm_fit import fitted_cdm_model
    from ...operating_points.trim import trim
    from ...physics.truth_model import TruthModel

    params = model.params if model is not None else None
    plant = TruthModel(params, check_envelope=False, check_inputs=False)
    cdm = cdm if cdm is not None else fitted_cdm_model(plant.params)
    tr = trim_result if trim_result is not None else trim(
        TruthModel(plant.params), mach=TABLE_4_1_MACH, altitude_m=TABLE_4_1_ALTITUDE_M,
        gamma_rad=TABLE_4_1_GAMMA_RAD)
    return plant, cdm, tr, atmosphere_function(plant.params.atmosphere)
