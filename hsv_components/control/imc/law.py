"""The IMC law's numerical core: its flags and output, and the scalar functions on three flat
vectors (constants, point, warm start) compiled by numba or run as plain Python.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntFlag

import numpy as np

from ...physics.atmosphere import parker_exponential_state, us1976_state


class ImcFlag(IntFlag):
    """Bits of :attr:`ImcOutput.flags` (an ``int``; ``ImcFlag(out.flags)`` names them)."""

    NONE = 0
    #: step 1 saturation-aware branch active: phi clipped at its upper bound (phi_limits or
    #: the moment cap), the M_dot equation dropped
    PHI_SATURATED_HIGH = 1 << 0
    #: the same at the lower bound
    PHI_SATURATED_LOW = 1 << 1
    #: the moment cap set the active phi bound (narrower than phi_limits)
    MOMENT_CAP_ACTIVE = 1 << 2
    #: no phi in phi_limits keeps the balancing elevator inside the cap; phi pinned at the
    #: actuator bound nearest to feasibility
    MOMENT_CAP_INFEASIBLE = 1 << 3
    #: the denominator of 4.70 (thesis) or dF/d alpha_r (exact) is near zero: alpha_r is
    #: ill-conditioned (floored, never inf/NaN)
    ALPHA_REF_SINGULAR = 1 << 4
    #: step 1 has no real root for alpha_r (negative discriminant of the saturated quadratic,
    #: or no sign change of F/G over the alpha_r limits); the least-residual point is used
    ALPHA_REF_NO_REAL_ROOT = 1 << 5
    #: alpha_r clamped to alpha_ref_limits_rad
    ALPHA_REF_CLAMPED = 1 << 6
    #: the thrust effectiveness k t1(alpha_r) (denominator of 4.71) is near zero (floored)
    THRUST_EFFECTIVENESS_SMALL = 1 << 7
    #: |c10| near zero: the elevator has no moment authority (4.79, 4.80, 4.82 floored)
    C10_SMALL = 1 << 8
    #: the de_zeta root was not found to tol (best point returned)
    FIXED_POINT_NOT_CONVERGED = 1 << 9
    #: the Newton solve of alpha_r (exact variant) needed its bracketing fallback
    NEWTON_FALLBACK = 1 << 10
    #: elevator command above / below the actuator travel (Table 2.1)
    ELEVATOR_ABOVE_LIMIT = 1 << 11
    ELEVATOR_BELOW_LIMIT = 1 << 12
    #: fuel-to-air ratio command above / below the actuator range (only without
    #: saturation-aware step 1)
    FUEL_AIR_RATIO_ABOVE_LIMIT = 1 << 13
    FUEL_AIR_RATIO_BELOW_LIMIT = 1 << 14
    #: |alpha_r| < 1e-6 rad: where the printed gamma-row forms of phi (4.49/4.57, like 4.29/4.31
    #: of the zero dynamics) divide by sin(alpha_r) = 0.  Information only: this law takes phi
    #: from the M row (4.60/4.62, cos alpha_r) and alpha_r from the phi-free combination, so it
    #: stays regular there
    ALPHA_REF_NEAR_ZERO = 1 << 15
    #: beyond the thesis: the engine limit (``phi_upper`` of :meth:`ImcController.evaluate`,
    #: thermal choking) set the active upper phi bound
    ENGINE_LIMIT_ACTIVE = 1 << 16


_F = ImcFlag
_PHI_HIGH = int(_F.PHI_SATURATED_HIGH)
_PHI_LOW = int(_F.PHI_SATURATED_LOW)
_CAP = int(_F.MOMENT_CAP_ACTIVE)
_CAP_INF = int(_F.MOMENT_CAP_INFEASIBLE)
_SING = int(_F.ALPHA_REF_SINGULAR)
_NOROOT = int(_F.ALPHA_REF_NO_REAL_ROOT)
_CLAMP = int(_F.ALPHA_REF_CLAMPED)
_T1 = int(_F.THRUST_EFFECTIVENESS_SMALL)
_C10 = int(_F.C10_SMALL)
_NOCONV = int(_F.FIXED_POINT_NOT_CONVERGED)
_NEWTON_FB = int(_F.NEWTON_FALLBACK)
_DE_HI = int(_F.ELEVATOR_ABOVE_LIMIT)
_DE_LO = int(_F.ELEVATOR_BELOW_LIMIT)
_PHI_HI_LIM = int(_F.FUEL_AIR_RATIO_ABOVE_LIMIT)
_PHI_LO_LIM = int(_F.FUEL_AIR_RATIO_BELOW_LIMIT)
_AR_ZERO = int(_F.ALPHA_REF_NEAR_ZERO)
_ENGINE = int(_F.ENGINE_LIMIT_ACTIVE)

#: relative size of a denominator (of its nominal value) below which it is flagged singular
_SINGULAR_REL = 1e-3
#: relative floor of a denominator (never divide by ~0)
_FLOOR_REL = 1e-12


# ----------------------------------------------------------------------------------------
# Output
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ImcOutput:
    """One evaluation of the IMC law (SI).

    Attributes
    ----------
    elevator_cmd_rad : float
        delta_e of Eq. 4.82 (raw: may exceed the elevator travel, then flagged).
    fuel_air_ratio_cmd : float
        phi of step 1 (4.71 or exact; with saturation-aware step 1 already inside the admissible
        range, flagged when clipped; otherwise raw and flagged when outside).
    elevator_cmd_clipped_rad, fuel_air_ratio_cmd_clipped : float
        The same clipped to the actuator limits: the actuator-feasible command, for a plant
        without actuator models.
    alpha_ref_rad : float
        alpha_r of step 1 [rad].
    q_ref_rad_s : float
        Q_r of Eq. 4.75 (corrected) [rad/s].
    delta_e_zeta_rad, delta_e_psi_rad : float
        Interim elevators of Eq. 4.79 and 4.80 [rad].
    fuel_air_ratio_unconstrained : float
        phi of step 1 before the saturation-aware clip (equals ``fuel_air_ratio_cmd`` when no
        clip; with a clip it is the value 4.71 would have given).
    phi_lower_bound, phi_upper_bound : float
        The admissible phi range of step 1 (phi_limits narrowed by the moment cap).
    residual_4_79 : float
        ``de_zeta(alpha_r, phi) - de_zeta`` at the returned point [rad].
    iterations : int
        Evaluations of the fixed-point map (step 1 + 4.79).
    flags : int
        Bit field of :class:`ImcFlag`.
    """

    elevator_cmd_rad: float
    fuel_air_ratio_cmd: float
    elevator_cmd_clipped_rad: float
    fuel_air_ratio_cmd_clipped: float
    alpha_ref_rad: float
    q_ref_rad_s: float
    delta_e_zeta_rad: float
    delta_e_psi_rad: float
    fuel_air_ratio_unconstrained: float
    phi_lower_bound: float
    phi_upper_bound: float
    residual_4_79: float
    iterations: int
    flags: int

    @property
    def flag_set(self) -> ImcFlag:
        """The flags as an :class:`ImcFlag` (names)."""
        return ImcFlag(self.flags)

    def has(self, flag: ImcFlag) -> bool:
        """Whether every bit of ``flag`` is set."""
        f = int(flag)
        return (self.flags & f) == f


_new = object.__new__
_setattr = object.__setattr__


def _make_output(de, phi, de_c, phi_c, ar, qr, dz, dpsi, phi_u, lo, hi, res, n, flags) -> ImcOutput:
    """Fast constructor of the frozen :class:`ImcOutput` (one dict instead of 14 frozen
    ``__setattr__`` calls: about 1.2 us less per controller call); same object as
    ``ImcOutput(...)``."""
    o = _new(ImcOutput)
    _setattr(o, "__dict__", {
        "elevator_cmd_rad": de, "fuel_air_ratio_cmd": phi, "elevator_cmd_clipped_rad": de_c,
        "fuel_air_ratio_cmd_clipped": phi_c, "alpha_ref_rad": ar, "q_ref_rad_s": qr,
        "delta_e_zeta_rad": dz, "delta_e_psi_rad": dpsi, "fuel_air_ratio_unconstrained": phi_u,
        "phi_lower_bound": lo, "phi_upper_bound": hi, "residual_4_79": res, "iterations": n,
        "flags": flags})
    return o


# ----------------------------------------------------------------------------------------
# The law's numerical core: one source, two bindings (plain Python and numba)
# ----------------------------------------------------------------------------------------
# Scalar functions on three flat vectors, written in the subset numba compiles
# (hsv_components.jit): the constants ``c`` (indices _K_*, built by ImcController._setup),
# the per-call point ``p`` (_P_*: the CDM coefficients at the measured state and the
# constants of step 1) and the warm start ``w`` (_W_*).  In plain Python they are lists; the
# compiled law (:func:`law_evaluate`) gets arrays.  No NaN is produced on purpose: the Python
# path raises where the state is outside the models (the atmosphere), the compiled path then
# returns NaN, the caller sees it and re-runs the call in Python for the error.

# constants c: the CDM (0..25, as the expressions below index them), its eta terms, the fits
(_K_SM, _K_SI, _K_CBAR, _K_GRAV, _K_RE, _K_CD_DE, _K_CD_DE2, _K_CL_DE, _K_CM_DE, _K_ZT,
 _K_CT0, _K_CTA, _K_CTA2, _K_CTA3, _K_CTP, _K_CTAP, _K_CTA2P, _K_CTA3P,
 _K_CM0, _K_CMA, _K_CMA2, _K_CL0, _K_CLA, _K_CD0, _K_CDA, _K_CDA2) = range(26)
_K_TE, _K_DE, _K_LE, _K_ME = 26, 29, 32, 35  # C_T^eta, C_D^eta, C_L^eta, C_M^eta (3 each)
_K_S1, _K_S3, _K_P4, _K_P5, _K_P6, _K_P7, _K_FIT_ETA = 38, 39, 40, 41, 42, 43, 44  # eta: 3
_K_GAIN = 47  # K1..K4
_K_PHI_LO, _K_PHI_HI, _K_DE_LO, _K_DE_HI, _K_AR_LO, _K_AR_HI = 51, 52, 53, 54, 55, 56
(_K_HAS_CAP, _K_CAP, _K_EXACT, _K_SAT, _K_ETAC, _K_FLEX, _K_TOL, _K_MAXIT, _K_ATM, _K_CURV,
 _K_DIRECT) = range(57, 68)
#: length of the law's constant vector (:attr:`ImcController.kernel_constants`)
N_LAW_CONSTANTS = 68
# the point p
(_P_MACH, _P_GAMMA, _P_ALPHA, _P_K, _P_V, _P_SG, _P_CG, _P_C2, _P_C3, _P_C4, _P_C6, _P_C7,
 _P_KZT, _P_C10, _P_INV, _P_E1, _P_E2, _P_E3, _P_CT0E, _P_CD0E, _P_CL0E, _P_Q0, _P_Q1, _P_Q2,
 _P_Q3, _P_T0A, _P_T1A, _P_D0A, _P_L0A, _P_C8A, _P_C9A, _P_FLAGS, _P_LO, _P_HI, _P_CAP_LO,
 _P_CAP_HI, _P_ENGINE_HI, _P_BASE1, _P_BASE2, _P_MC6, _P_DQ, _P_KS1, _P_KP4, _P_KP5, _P_KP6,
 _P_DEN_SMALL, _P_DEN_FLOOR, _P_T1_SMALL, _P_T1_FLOOR, _P_FP_SMALL) = range(50)
#: length of the law's point vector (:func:`law_prepare`)
N_LAW_PARTS = 50
#: index of the velocity [m/s] in a point (the limit-aware law's governor needs it)
P_VELOCITY = _P_V
#: the warm start w: indices of its entries and its length
W_WARM, W_DZ, W_SLOPE, W_AR, W_ARF = range(5)
N_WARM_START = 5
#: length of the law's output vector (the fields of ImcOutput in order)
N_LAW_OUTPUTS = 14


def law_output(o) -> ImcOutput:
    """The :class:`ImcOutput` of an output vector (floats; iterations and flags as floats)."""
    return _make_output(o[0], o[1], o[2], o[3], o[4], o[5], o[6], o[7], o[8], o[9], o[10], o[11],
                        int(o[12]), int(o[13]))


def law_prepare(c, p, mach, gamma, alpha, altitude_m, e1, e2, e3):
    """Fill the point ``p`` at a measured state (the CDM coefficients; step 0)."""
    if c[_K_FLEX] == 0.0:
        e1 = e2 = e3 = 0.0
    if c[_K_ATM] == 0.0:
        atm = us1976_state(altitude_m)
    else:
        atm = parker_exponential_state(altitude_m)
    rho, vs = atm[2], atm[3]
    v = mach * vs
    qbar = 0.5 * rho * v * v
    k = qbar * c[_K_SM] / vs  # qbar S / (m v_s) [1/s]
    kq = qbar * c[_K_SI]  # qbar S / I_yy
    p[_P_MACH] = mach
    p[_P_GAMMA] = gamma
    p[_P_ALPHA] = alpha
    p[_P_K] = k
    p[_P_V] = v
    p[_P_SG] = math.sin(gamma)
    p[_P_CG] = math.cos(gamma)
    p[_P_C2] = k * c[_K_CD_DE]
    p[_P_C3] = k * c[_K_CD_DE2]
    p[_P_C4] = c[_K_GRAV] / vs
    p[_P_C6] = k * c[_K_CL_DE] / mach
    p[_P_C7] = 0.0 if c[_K_CURV] == 0.0 else vs / (c[_K_RE] + altitude_m)
    kzt = kq * c[_K_ZT]
    p[_P_KZT] = kzt
    kcb = kq * c[_K_CBAR]
    c10 = kcb * c[_K_CM_DE]
    flags = 0
    c10_mag = abs(c10)
    if c10_mag < 1e-6 * kcb or c10_mag == 0.0:  # |C_M^de| < 1e-6: no elevator authority
        flags |= _C10
        floor = max(_FLOOR_REL * kcb, 1e-300)
        if c10_mag < floor:
            c10 = -floor if c10 <= 0.0 else floor
    p[_P_C10] = c10
    p[_P_INV] = -1.0 / c10  # de = (c8 + c9 phi) * inv balances the moment
    if c[_K_FLEX] != 0.0:
        dt = c[_K_TE] * e1 + c[_K_TE + 1] * e2 + c[_K_TE + 2] * e3
        dd = c[_K_DE] * e1 + c[_K_DE + 1] * e2 + c[_K_DE + 2] * e3
        dl = c[_K_LE] * e1 + c[_K_LE + 1] * e2 + c[_K_LE + 2] * e3
        dm = c[_K_ME] * e1 + c[_K_ME + 1] * e2 + c[_K_ME + 2] * e3
    else:
        dt = dd = dl = dm = 0.0
    p[_P_E1] = e1
    p[_P_E2] = e2
    p[_P_E3] = e3
    ct0e = c[_K_CT0] + dt
    cd0e = c[_K_CD0] + dd
    cl0e = c[_K_CL0] + dl
    p[_P_CT0E] = ct0e
    p[_P_CD0E] = cd0e
    p[_P_CL0E] = cl0e
    cta, cta2, cta3 = c[_K_CTA], c[_K_CTA2], c[_K_CTA3]
    # c8(a) = kq (z_T t0(a) + cbar m0(a)) = q0 + q1 a + q2 a^2 + q3 a^3   (2.38)
    q0 = kzt * ct0e + kcb * (c[_K_CM0] + dm)
    q1 = kzt * cta + kcb * c[_K_CMA]
    q2 = kzt * cta2 + kcb * c[_K_CMA2]
    q3 = kzt * cta3
    p[_P_Q0] = q0
    p[_P_Q1] = q1
    p[_P_Q2] = q2
    p[_P_Q3] = q3
    # driver functions at the current alpha: t0, t1 (thrust), d0 (drag), l0 (lift)
    a = alpha
    p[_P_T0A] = ct0e + a * (cta + a * (cta2 + a * cta3))
    t1a = c[_K_CTP] + a * (c[_K_CTAP] + a * (c[_K_CTA2P] + a * c[_K_CTA3P]))
    p[_P_T1A] = t1a
    p[_P_D0A] = cd0e + a * (c[_K_CDA] + a * c[_K_CDA2])
    p[_P_L0A] = cl0e + c[_K_CLA] * a
    p[_P_C8A] = q0 + a * (q1 + a * (q2 + a * q3))
    p[_P_C9A] = kzt * t1a  # c9(a) = kq z_T t1(a)   (2.39)
    p[_P_FLAGS] = float(flags)


def law_rates(p, elevator_rad, phi):
    """The design model's ``(M_dot, gamma_dot, Q_dot)`` at a prepared point and inputs.

    The sign-corrected compact form (:func:`hsv_components.design_model.cdm.compact_derivatives`, which
    it equals to rounding)::

        M_dot     = k D0(a) + k t1(a) phi cos a - c2 de - c3 de^2 - c4 sin g
        gamma_dot = (k/M) (N0(a) + t1(a) phi sin a) + c6 de - (c4/M) cos g + c7 M cos g
        Q_dot     = c8(a) + c9(a) phi + c10 de
    """
    a = p[_P_ALPHA]
    sa, ca = math.sin(a), math.cos(a)
    k, m, de = p[_P_K], p[_P_MACH], elevator_rad
    t0a, t1a = p[_P_T0A], p[_P_T1A]
    mdot = (k * (t0a * ca - p[_P_D0A] + t1a * phi * ca) - de * (p[_P_C2] + p[_P_C3] * de)
            - p[_P_C4] * p[_P_SG])
    gdot = (k * (t0a * sa + p[_P_L0A] + t1a * phi * sa) / m + p[_P_C6] * de
            + (p[_P_C7] * m - p[_P_C4] / m) * p[_P_CG])
    return mdot, gdot, p[_P_C8A] + p[_P_C9A] * phi + p[_P_C10] * de


def law_evaluate_at(c, p, w, q, mach_ref, gamma_ref, phi_measured, d_mach, d_gamma, d_q,
                    phi_upper, gamma_rate_ff, out):
    """The law at a prepared point into ``out`` (the fields of :class:`ImcOutput`).

    ``phi_measured`` NaN: none (the step-1 phi in steps 2 and 3); ``phi_upper`` inf: no engine
    limit.  Updates the warm start ``w``."""
    _phi_range(c, p, phi_upper)
    _step1_bases(c, p, mach_ref, gamma_ref, d_mach, d_gamma - gamma_rate_ff, d_q)
    if c[_K_EXACT] != 0.0 and c[_K_DIRECT] != 0.0:
        r = _solve_exact_direct(c, p, w)
    else:
        r = (False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0)
    if r[0]:
        dz, res, ar, phi, phi_u, fl, n = r[1], r[2], r[3], r[4], r[5], r[6], r[7]
    else:
        dz, res, ar, phi, phi_u, fl, n = _solve_delta_e_zeta(c, p, w)
    flags = int(p[_P_FLAGS]) | fl
    if -1e-6 < ar < 1e-6:
        flags |= _AR_ZERO
    if not abs(res) <= c[_K_TOL]:
        flags |= _NOCONV
    ph = phi if phi_measured != phi_measured else phi_measured
    dpsi, qr, de = _pitch_steps(c, p, ar, ph, q, d_gamma, d_q)
    de_c, phi_c, lim = _actuator_flags(c, de, phi)
    w[W_WARM] = 1.0
    w[W_DZ] = dz
    w[W_AR] = ar
    out[0] = de
    out[1] = phi
    out[2] = de_c
    out[3] = phi_c
    out[4] = ar
    out[5] = qr
    out[6] = dz
    out[7] = dpsi
    out[8] = phi_u
    out[9] = p[_P_LO]
    out[10] = p[_P_HI]
    out[11] = res
    out[12] = float(n)
    out[13] = float(flags | lim)


def law_evaluate(c, w, out, mach, gamma, alpha, q, altitude_m, e1, e2, e3, mach_ref, gamma_ref,
                 phi_measured, d_mach, d_gamma, d_q, phi_upper):  # pragma: no cover (compiled)
    """The compiled entry of :meth:`ImcController.evaluate`: prepare + the law into ``out``.

    Returns 0, or 1 (warm start untouched) where an output is not finite -- the state is
    outside a model's domain (the atmosphere's NaN); the caller re-runs in Python for the error.
    """
    w0, w1, w2, w3, w4 = w[0], w[1], w[2], w[3], w[4]
    p = np.empty(N_LAW_PARTS)
    law_prepare(c, p, mach, gamma, alpha, altitude_m, e1, e2, e3)
    law_evaluate_at(c, p, w, q, mach_ref, gamma_ref, phi_measured, d_mach, d_gamma, d_q,
                    phi_upper, 0.0, out)
    for i in range(N_LAW_OUTPUTS):
        if not math.isfinite(out[i]):
            w[0], w[1], w[2], w[3], w[4] = w0, w1, w2, w3, w4
            return 1
    return 0


def _phi_range(c, p, phi_upper):
    """Admissible phi range of step 1: the actuator range (Table 2.1), narrowed by the
    throttle moment cap (the balancing elevator at the current alpha stays ``moment_cap``
    inside the travel) and by an engine limit ``phi_upper`` (inf: none)."""
    phi_lo, phi_hi = c[_K_PHI_LO], c[_K_PHI_HI]
    lo, hi = phi_lo, phi_hi
    flags = 0
    if c[_K_HAS_CAP] != 0.0:
        cap = c[_K_CAP]
        dlo = c[_K_DE_LO] + cap
        dhi = c[_K_DE_HI] - cap
        b0 = p[_P_C8A] * p[_P_INV]  # balancing elevator at phi = 0
        b1 = p[_P_C9A] * p[_P_INV]  # its slope in phi
        if b1 != 0.0:
            pa = (dlo - b0) / b1
            pb = (dhi - b0) / b1
            if pa > pb:
                pa, pb = pb, pa
            if pa > lo:
                lo = pa
            if pb < hi:
                hi = pb
            if lo > hi:  # cap interval entirely outside the actuator range
                flags |= _CAP_INF
                lo = hi = phi_lo if pb < phi_lo else phi_hi
        elif not dlo <= b0 <= dhi:
            flags |= _CAP_INF
    p[_P_CAP_LO] = 1.0 if lo > phi_lo else 0.0
    p[_P_CAP_HI] = 1.0 if hi < phi_hi else 0.0
    p[_P_ENGINE_HI] = 0.0
    if phi_upper < hi:
        hi = phi_upper if phi_upper > lo else lo
        p[_P_ENGINE_HI] = 1.0
        p[_P_CAP_HI] = 0.0
    p[_P_LO] = lo
    p[_P_HI] = hi
    p[_P_FLAGS] = float(int(p[_P_FLAGS]) | flags)


def _step1_bases(c, p, mach_ref, gamma_ref, d_mach, d_gamma, d_q):
    # d_mach and d_gamma here: the mismatch estimates less the references' feed-forward
    """The de_zeta-free parts of z1 and z2: 4.45 (M row) and M x 4.46 (gamma row) of the
    corrected compact form with M_dot = -K1 (M - M_r) (4.43), gamma_dot = -K2 (g - g_r)
    (4.44), the estimated mismatch moved to the right-hand side."""
    k1, k2 = c[_K_GAIN], c[_K_GAIN + 1]
    m = p[_P_MACH]
    p[_P_BASE1] = -k1 * (m - mach_ref) + p[_P_C4] * p[_P_SG] - d_mach
    p[_P_BASE2] = (m * (-k2 * (p[_P_GAMMA] - gamma_ref) - d_gamma) + p[_P_C4] * p[_P_CG]
                   - m * m * p[_P_C7] * p[_P_CG])
    p[_P_MC6] = m * p[_P_C6]
    p[_P_DQ] = d_q
    _variant_prepare(c, p)


def _variant_prepare(c, p):
    """Per-call constants of the variant's step 1."""
    k = p[_P_K]
    if c[_K_EXACT] == 0.0:
        s1, s3, p4, p5, p6, p7 = c[_K_S1], c[_K_S3], c[_K_P4], c[_K_P5], c[_K_P6], c[_K_P7]
        if c[_K_FLEX] != 0.0 and c[_K_ETAC] != 0.0:
            x1 = p[_P_E1] - c[_K_FIT_ETA]
            x2 = p[_P_E2] - c[_K_FIT_ETA + 1]
            x3 = p[_P_E3] - c[_K_FIT_ETA + 2]
            dte = c[_K_TE] * x1 + c[_K_TE + 1] * x2 + c[_K_TE + 2] * x3
            s3 = s3 + dte - (c[_K_DE] * x1 + c[_K_DE + 1] * x2 + c[_K_DE + 2] * x3)
            p6 = p6 + dte
            p7 = p7 + c[_K_LE] * x1 + c[_K_LE + 1] * x2 + c[_K_LE + 2] * x3
        # PREFACTOR 4.50--4.52: thesis qbar S/(m M^2 v_s); corrected k = qbar S/(m v_s) for
        # the c0 and c1 drivers and k/M for c5 (Eq. 2.30, 2.31, 2.35); M c5 = k N0 in z2.
        # SIGN 4.55: the fit is of N0 = t0 sin a + l0 (thesis: t0 sin a - l0), from c5.
        p[_P_BASE1] = p[_P_BASE1] - k * s3  # 4.58: - qbar S/(m v_s) s3
        p[_P_BASE2] = p[_P_BASE2] - k * p7  # 4.59: - qbar S/(m v_s) p7
        kp5, kp6 = k * p5, k * p6
        p[_P_KS1] = k * s1
        p[_P_KP4] = k * p4
        p[_P_KP5] = kp5
        p[_P_KP6] = kp6
        p[_P_DEN_SMALL] = _SINGULAR_REL * abs(kp6) if kp6 != 0.0 else _SINGULAR_REL * k
        p[_P_DEN_FLOOR] = max(_FLOOR_REL * abs(kp6), 1e-300)
        p[_P_T1_SMALL] = _SINGULAR_REL * abs(kp5) if kp5 != 0.0 else _SINGULAR_REL * k
        p[_P_T1_FLOOR] = max(_FLOOR_REL * abs(kp5), 1e-300)
    else:
        cla, ctp = c[_K_CLA], c[_K_CTP]
        p[_P_FP_SMALL] = _SINGULAR_REL * k * abs(cla) if cla != 0.0 else _SINGULAR_REL * k
        p[_P_T1_SMALL] = _SINGULAR_REL * k * abs(ctp) if ctp != 0.0 else _SINGULAR_REL * k
        p[_P_T1_FLOOR] = max(_FLOOR_REL * k * abs(ctp), 1e-300)


def _t1_at(c, a):
    """Thrust driver t1(a) (the phi coefficient of C_T)."""
    return c[_K_CTP] + a * (c[_K_CTAP] + a * (c[_K_CTA2P] + a * c[_K_CTA3P]))


def _step1(c, p, w, d):
    """Step 1 + Eq. 4.79 as a scalar map of ``d = de_zeta``: returns ``(g(d), alpha_r, phi,
    phi_unconstrained, flags)`` with ``g(d) = de_zeta(alpha_r(d), phi(d)) - d``."""
    # SIGN 4.58: thesis "- c2 de_z - c3 de_z^2", corrected "+ c2 de_z + c3 de_z^2": M_dot has
    # "- c2 de - c3 de^2" (elevator drag, c2, c3 > 0), moved to the left.
    z1 = p[_P_BASE1] + d * (p[_P_C2] + p[_P_C3] * d)
    # SIGN 4.59: thesis "+ M c6 de_z", corrected "- M c6 de_z": gamma_dot has "+ c6 de"
    # (elevator lift raises gamma), moved to the left.
    z2 = p[_P_BASE2] - p[_P_MC6] * d
    ar, phi_u, fl = _solve_both_rows(c, p, w, z1, z2)
    phi = phi_u
    if phi > p[_P_HI] or phi < p[_P_LO]:
        if phi > p[_P_HI]:
            phi = p[_P_HI]
            guard = (_CAP if p[_P_CAP_HI] != 0.0 else 0) | (_ENGINE if p[_P_ENGINE_HI] != 0.0 else 0)
            hit = _PHI_HIGH
        else:
            phi = p[_P_LO]
            guard = _CAP if p[_P_CAP_LO] != 0.0 else 0
            hit = _PHI_LOW
        fl |= guard
        if c[_K_SAT] != 0.0:
            # the M_dot equation is dropped: alpha_r from the gamma row with the clipped phi
            fl = (fl | hit) & ~(_CLAMP | _NOROOT)  # the two-row solution is discarded
            ar, fl2 = _solve_gamma_row(c, p, w, z2, phi)
            fl |= fl2
        elif not guard:
            # without saturation awareness phi leaves the range only through a protection
            phi = phi_u
    t1r = _t1_at(c, ar)
    dz = (p[_P_Q0] + ar * (p[_P_Q1] + ar * (p[_P_Q2] + ar * p[_P_Q3]))
          + p[_P_KZT] * t1r * phi + p[_P_DQ]) * p[_P_INV]  # 4.79 (+ mismatch)
    return dz - d, ar, phi, phi_u, fl


def _solve_delta_e_zeta(c, p, w):
    """Secant on ``g(d) = de_zeta(d) - d``, warm-started, bracketing fallback; returns
    ``(de_zeta, g, alpha_r, phi, phi_unconstrained, flags, evaluations)``."""
    tol = c[_K_TOL]
    maxit = int(c[_K_MAXIT])
    xa = w[W_DZ] if w[W_WARM] != 0.0 else (p[_P_C8A] + p[_P_DQ]) * p[_P_INV]
    ra = _step1(c, p, w, xa)
    n = 1
    best_x, best = xa, ra
    if abs(ra[0]) <= tol:
        return best_x, best[0], best[1], best[2], best[3], best[4], n
    # first step: Newton with the previous call's secant slope of g (a fixed-point step,
    # slope -1, when there is none)
    xb = xa - ra[0] / w[W_SLOPE]
    rb = _step1(c, p, w, xb)
    n = 2
    if abs(rb[0]) < abs(best[0]):
        best_x, best = xb, rb
    while abs(rb[0]) > tol and n < maxit:
        dg = rb[0] - ra[0]
        if dg == 0.0:
            break
        xc = xb - rb[0] * (xb - xa) / dg
        xa, ra = xb, rb
        xb = xc
        rb = _step1(c, p, w, xb)
        n += 1
        if abs(rb[0]) < abs(best[0]):
            best_x, best = xb, rb
    if not abs(best[0]) <= tol:
        best_x, best, n2 = _bracket_root(c, p, w, best_x, best, tol)
        n += n2
    elif xb != xa:
        sl = (rb[0] - ra[0]) / (xb - xa)
        if -10.0 < sl < -0.1:  # g' = h' - 1 with h' ~ -0.5 on the fitted CDM
            w[W_SLOPE] = sl
    return best_x, best[0], best[1], best[2], best[3], best[4], n


def _solve_exact_direct(c, p, w):
    """Exact variant: step 1 and 4.79 as one system, by Newton from the warm start.

    The circular dependency is removed by substitution rather than iterated: with
    ``de(a, phi) = (c8(a) + c9(a) phi + d_Q) inv`` (4.79) inside z1 and z2, the two rows::

        R1(a, phi) = k (t0 cos a - d0 + t1 phi cos a) - z1(de(a, phi))     (M row, 4.45)
        R2(a, phi) = k (t0 sin a + l0 + t1 phi sin a) - z2(de(a, phi))     (M x gamma row, 4.46)

    are solved for (alpha_r, phi) with their analytic Jacobian (:func:`_direct_both_rows`);
    with phi beyond a bound, the gamma row alone, ``R2(a, phi_bound) = 0``, for alpha_r, and
    the two-row phi at the resulting de_zeta confirms the saturation
    (:func:`_direct_saturated`).  These are the secant's equations
    (:func:`_solve_delta_e_zeta`): the root is the same to rounding, at a few cheap
    evaluations per call instead of three secant steps each with its Newton solves.  The
    order of the two tries follows the warm start (saturated last time: alpha_r differs from
    the two-row root).  Returns ``(False, ...)`` -- the secant path then runs, with all its
    guards, and the result is the secant's exactly -- when a solve does not converge in a few
    steps, leaves the alpha_r limits, meets a guarded case (tiny Jacobian or thrust
    effectiveness, an empty cap interval, no saturation awareness), or finds a two-row phi more
    than 1 outside its range (where the system has more than one root); else
    ``(True, de_zeta, g, alpha_r, phi, phi_unconstrained, flags, evaluations)``.
    """
    if c[_K_SAT] == 0.0 or int(p[_P_FLAGS]) & _CAP_INF:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
    if w[W_WARM] != 0.0 and w[W_AR] != w[W_ARF]:
        r = _direct_saturated(c, p, w)
        if not r[0]:
            r = _direct_both_rows(c, p, w)
        return r
    r = _direct_both_rows(c, p, w)
    if not r[0]:
        r = _direct_saturated(c, p, w)
    return r


def _direct_both_rows(c, p, w):
    """Both rows with de_zeta substituted (unsaturated): ``(found, ...)`` as
    :func:`_solve_exact_direct`."""
    cta, cta2, cta3, ctp, ctap, cta2p, cta3p = c[11], c[12], c[13], c[14], c[15], c[16], c[17]
    cla, cda, cda2 = c[22], c[24], c[25]
    k, inv, kzt = p[_P_K], p[_P_INV], p[_P_KZT]
    q0, q1, q2, q3 = p[_P_Q0], p[_P_Q1], p[_P_Q2], p[_P_Q3]
    c2, c3, mc6, b1, b2, dq = p[_P_C2], p[_P_C3], p[_P_MC6], p[_P_BASE1], p[_P_BASE2], p[_P_DQ]
    ct0e, cd0e, cl0e = p[_P_CT0E], p[_P_CD0E], p[_P_CL0E]
    a_lo, a_hi = c[_K_AR_LO], c[_K_AR_HI]
    warm = w[W_WARM] != 0.0
    # warm start: alpha from the last two-row root, phi from the M row there
    a = w[W_ARF] if warm else p[_P_ALPHA]
    d0v = w[W_DZ] if warm else (p[_P_C8A] + dq) * inv
    t1a = ctp + a * (ctap + a * (cta2p + a * cta3p))
    t0a = ct0e + a * (cta + a * (cta2 + a * cta3))
    den = k * t1a * math.cos(a)
    if abs(den) < p[_P_T1_SMALL]:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
    ph = (b1 + d0v * (c2 + c3 * d0v) - k * (t0a * math.cos(a) - (cd0e + a * (cda + a * cda2)))) / den
    converged = False
    n = 0
    for n in range(1, 9):
        s_, co = math.sin(a), math.cos(a)
        t0 = ct0e + a * (cta + a * (cta2 + a * cta3))
        t0p = cta + a * (2.0 * cta2 + 3.0 * a * cta3)
        t1 = ctp + a * (ctap + a * (cta2p + a * cta3p))
        t1p = ctap + a * (2.0 * cta2p + 3.0 * a * cta3p)
        d0 = cd0e + a * (cda + a * cda2)
        l0 = cl0e + cla * a
        de = (q0 + a * (q1 + a * (q2 + a * q3)) + kzt * t1 * ph + dq) * inv
        de_a = (q1 + a * (2.0 * q2 + 3.0 * a * q3) + kzt * t1p * ph) * inv
        de_p = kzt * t1 * inv
        dz1 = c2 + 2.0 * c3 * de
        r1 = k * (t0 * co - d0 + t1 * ph * co) - (b1 + de * (c2 + c3 * de))
        r2 = k * (t0 * s_ + l0 + t1 * ph * s_) - (b2 - mc6 * de)
        j11 = k * (t0p * co - t0 * s_ - cda - 2.0 * cda2 * a + ph * (t1p * co - t1 * s_)) - dz1 * de_a
        j12 = k * t1 * co - dz1 * de_p
        j21 = k * (t0p * s_ + t0 * co + cla + ph * (t1p * s_ + t1 * co)) + mc6 * de_a
        j22 = k * t1 * s_ + mc6 * de_p
        det = j11 * j22 - j12 * j21
        if not abs(det) > 1e-12 * (abs(j11 * j22) + abs(j12 * j21)):
            return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
        da = (r1 * j22 - r2 * j12) / det
        dp = (j11 * r2 - j21 * r1) / det
        a -= da
        ph -= dp
        if -_NEWTON_STEP_TOL < da < _NEWTON_STEP_TOL and -1e-8 < dp < 1e-8:
            converged = True
            break
    if not converged:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
    if not (a_lo <= a <= a_hi and p[_P_LO] <= ph <= p[_P_HI]):
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0  # NaN included; saturated or clamped
    # the guards of the secant path at the root (thrust effectiveness, dF/da)
    dz = (q0 + a * (q1 + a * (q2 + a * q3)) + kzt * (ctp + a * (ctap + a * (cta2p + a * cta3p))) * ph
          + dq) * inv  # 4.79
    z1 = b1 + dz * (c2 + c3 * dz)
    z2 = b2 - mc6 * dz
    if abs(k * (ctp + a * (ctap + a * (cta2p + a * cta3p))) * math.cos(a)) < p[_P_T1_SMALL] or \
            abs(_f_mg(a, c, p, z1, z2)[1]) < p[_P_FP_SMALL]:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
    w[W_ARF] = a
    return True, dz, 0.0, a, ph, ph, 0, n


def _direct_saturated(c, p, w):
    """The gamma row at a phi bound with de_zeta substituted, the saturation confirmed by
    the two-row phi at that de_zeta: ``(found, ...)`` as :func:`_solve_exact_direct`."""
    cta, cta2, cta3, ctp, ctap, cta2p, cta3p = c[11], c[12], c[13], c[14], c[15], c[16], c[17]
    cla = c[22]
    k, inv, kzt = p[_P_K], p[_P_INV], p[_P_KZT]
    q0, q1, q2, q3 = p[_P_Q0], p[_P_Q1], p[_P_Q2], p[_P_Q3]
    mc6, b2, dq = p[_P_MC6], p[_P_BASE2], p[_P_DQ]
    ct0e, cl0e = p[_P_CT0E], p[_P_CL0E]
    a_lo, a_hi = c[_K_AR_LO], c[_K_AR_HI]
    lo, hi = p[_P_LO], p[_P_HI]
    warm = w[W_WARM] != 0.0
    # which bound: the two-row phi at the warm de_zeta
    d0v = w[W_DZ] if warm else (p[_P_C8A] + dq) * inv
    r0 = _two_row_phi(c, p, w, d0v)
    if not r0[0]:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
    phi_u0 = r0[2]
    if lo <= phi_u0 <= hi:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
    high = phi_u0 > hi
    phi = hi if high else lo
    a = w[W_AR] if warm and a_lo <= w[W_AR] <= a_hi else r0[1]
    converged = False
    n = 0
    for n in range(1, 9):
        s_, co = math.sin(a), math.cos(a)
        t0 = ct0e + a * (cta + a * (cta2 + a * cta3))
        t0p = cta + a * (2.0 * cta2 + 3.0 * a * cta3)
        t1 = ctp + a * (ctap + a * (cta2p + a * cta3p))
        t1p = ctap + a * (2.0 * cta2p + 3.0 * a * cta3p)
        l0 = cl0e + cla * a
        de = (q0 + a * (q1 + a * (q2 + a * q3)) + kzt * t1 * phi + dq) * inv
        de_a = (q1 + a * (2.0 * q2 + 3.0 * a * q3) + kzt * t1p * phi) * inv
        r2 = k * (t0 * s_ + l0 + t1 * phi * s_) - (b2 - mc6 * de)
        j = k * (t0p * s_ + t0 * co + cla + phi * (t1p * s_ + t1 * co)) + mc6 * de_a
        if not abs(j) > p[_P_FP_SMALL]:
            return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
        st = r2 / j
        a -= st
        if -_NEWTON_STEP_TOL < st < _NEWTON_STEP_TOL:
            converged = True
            break
    if not converged:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
    if not (a_lo <= a <= a_hi):
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0  # NaN included; the clamp is the secant path's
    dz = (q0 + a * (q1 + a * (q2 + a * q3)) + kzt * (ctp + a * (ctap + a * (cta2p + a * cta3p))) * phi
          + dq) * inv  # 4.79
    r1 = _two_row_phi(c, p, w, dz)  # confirms the saturation at the root
    if not r1[0] or (r1[2] > hi) != high or (r1[2] < lo) == high:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
    if high:
        fl = _PHI_HIGH | (_CAP if p[_P_CAP_HI] != 0.0 else 0) | (_ENGINE if p[_P_ENGINE_HI] != 0.0 else 0)
    else:
        fl = _PHI_LOW | (_CAP if p[_P_CAP_LO] != 0.0 else 0)
    w[W_AR] = a
    return True, dz, 0.0, a, phi, r1[2], fl, n + r0[3] + r1[3]


def _two_row_phi(c, p, w, d):
    """``(found, alpha, phi, evaluations)`` of both rows of step 1 at a given de_zeta (the
    secant path's :func:`_solve_both_rows`); not found where it would raise a flag."""
    z1 = p[_P_BASE1] + d * (p[_P_C2] + p[_P_C3] * d)
    z2 = p[_P_BASE2] - p[_P_MC6] * d
    ar, fl, fp = _newton(0, c, p, z1, z2, w[W_ARF], c[_K_AR_LO], c[_K_AR_HI])
    if fl != 0 or abs(fp) < p[_P_FP_SMALL]:
        return False, 0.0, 0.0, 0
    co = math.cos(ar)
    t0 = p[_P_CT0E] + ar * (c[11] + ar * (c[12] + ar * c[13]))
    d0 = p[_P_CD0E] + ar * (c[24] + ar * c[25])
    tt = p[_P_K] * (c[14] + ar * (c[15] + ar * (c[16] + ar * c[17]))) * co
    if abs(tt) < p[_P_T1_SMALL]:
        return False, 0.0, 0.0, 0
    w[W_ARF] = ar
    return True, ar, (z1 - p[_P_K] * (t0 * co - d0)) / tt, 1


def _pitch_steps(c, p, ar, phi, q, d_gamma, d_q):
    """Steps 2 and 3 at the current alpha with the real phi: ``(de_psi, Q_r, de)``."""
    k3, k4 = c[_K_GAIN + 2], c[_K_GAIN + 3]
    a = p[_P_ALPHA]
    inv, m, cg = p[_P_INV], p[_P_MACH], p[_P_CG]
    dpsi = (p[_P_C8A] + p[_P_C9A] * phi + d_q) * inv  # 4.80 (+ mismatch)
    sa = math.sin(a)
    # gamma_dot(alpha, phi, de_psi) = c5 + (c1/M) phi sin a + c6 de_psi - (c4/M) cos g
    #                                 + c7 M cos g  (+ the estimated mismatch)
    gdot = (p[_P_K] * (p[_P_T0A] * sa + p[_P_L0A] + p[_P_T1A] * phi * sa) / m + p[_P_C6] * dpsi
            - p[_P_C4] / m * cg + p[_P_C7] * m * cg + d_gamma)
    # SIGN 4.75: thesis "Q_r = c5 + ... - c6 de_psi - ...", corrected "+ c6 de_psi": Q_r is
    # gamma_dot(alpha, phi, de_psi) - K3 (alpha - alpha_r) (from 4.73, alpha_dot = Q -
    # gamma_dot) and gamma_dot has "+ c6 de" (4.9 corrected).
    qr = gdot - k3 * (a - ar)
    de = dpsi + k4 * (q - qr) * inv  # 4.82: (-K4 (Q - Q_r) - c8 - c9 phi - d_Q) / c10
    return dpsi, qr, de


def _actuator_flags(c, de, phi):
    """The commands clipped to Table 2.1 and the flags of what was beyond it."""
    de_lo, de_hi = c[_K_DE_LO], c[_K_DE_HI]
    phi_lo, phi_hi = c[_K_PHI_LO], c[_K_PHI_HI]
    flags = 0
    de_c = de
    if de > de_hi:
        flags |= _DE_HI
        de_c = de_hi
    elif de < de_lo:
        flags |= _DE_LO
        de_c = de_lo
    phi_c = phi
    if phi > phi_hi:
        flags |= _PHI_HI_LIM
        phi_c = phi_hi
    elif phi < phi_lo:
        flags |= _PHI_LO_LIM
        phi_c = phi_lo
    return de_c, phi_c, flags


def _solve_both_rows(c, p, w, z1, z2):
    """alpha_r and phi from both rows of step 1: ``(alpha_r, phi, flags)``."""
    a_lo, a_hi = c[_K_AR_LO], c[_K_AR_HI]
    if c[_K_EXACT] == 0.0:
        fl = 0
        num = z1 - p[_P_KS1]
        den = num + p[_P_KP6]  # denominator of 4.70
        if -p[_P_DEN_SMALL] < den < p[_P_DEN_SMALL]:
            fl |= _SING
            if -p[_P_DEN_FLOOR] < den < p[_P_DEN_FLOOR]:
                den = -p[_P_DEN_FLOOR] if den < 0.0 else p[_P_DEN_FLOOR]
        ar = z2 / den  # 4.70
        if ar < a_lo:
            ar, fl = a_lo, fl | _CLAMP
        elif ar > a_hi:
            ar, fl = a_hi, fl | _CLAMP
        tt = p[_P_KP4] * ar + p[_P_KP5]  # k t1(alpha_r), denominator of 4.71
        if -p[_P_T1_SMALL] < tt < p[_P_T1_SMALL]:
            fl |= _T1
            if -p[_P_T1_FLOOR] < tt < p[_P_T1_FLOOR]:
                tt = -p[_P_T1_FLOOR] if tt < 0.0 else p[_P_T1_FLOOR]
        return ar, num / tt, fl  # 4.71
    # exact: F(a_r) = 0 (phi eliminated), then phi from the M row (4.45)
    ar, fl, fp = _newton(0, c, p, z1, z2, w[W_ARF], a_lo, a_hi)
    w[W_ARF] = ar
    if abs(fp) < p[_P_FP_SMALL]:
        fl |= _SING
    co = math.cos(ar)
    t0 = p[_P_CT0E] + ar * (c[11] + ar * (c[12] + ar * c[13]))
    d0 = p[_P_CD0E] + ar * (c[24] + ar * c[25])
    tt = p[_P_K] * _t1_at(c, ar) * co
    if abs(tt) < p[_P_T1_SMALL]:
        fl |= _T1
        if abs(tt) < p[_P_T1_FLOOR]:
            tt = -p[_P_T1_FLOOR] if tt < 0.0 else p[_P_T1_FLOOR]
    return ar, (z1 - p[_P_K] * (t0 * co - d0)) / tt, fl  # 4.45 solved for phi


def _solve_gamma_row(c, p, w, z2, phi):
    """alpha_r from the gamma row alone with a given (saturated) phi: ``(alpha_r, flags)``."""
    a_lo, a_hi = c[_K_AR_LO], c[_K_AR_HI]
    if c[_K_EXACT] == 0.0:
        # with the fits and small angles: k p4 phi a^2 + k (p6 + p5 phi) a - z2 = 0
        fl = 0
        qa = p[_P_KP4] * phi
        qb = p[_P_KP6] + p[_P_KP5] * phi
        disc = qb * qb + 4.0 * qa * z2
        if disc >= 0.0:
            sq = math.sqrt(disc)
            dd = qb + sq if qb >= 0.0 else qb - sq
            if dd != 0.0:
                ar = 2.0 * z2 / dd
            else:
                ar, fl = 0.0, fl | _SING
        else:
            fl |= _NOROOT
            ar = -qb / (2.0 * qa)
        if ar < a_lo:
            ar, fl = a_lo, fl | _CLAMP
        elif ar > a_hi:
            ar, fl = a_hi, fl | _CLAMP
        return ar, fl
    ar, fl, _ = _newton(1, c, p, z2, phi, w[W_AR], a_lo, a_hi)
    w[W_AR] = ar
    return ar, fl


def _f_mg(x, c, p, z1, z2):
    """F = z1' sin a - z2' cos a + k (d0 sin a + l0 cos a) and dF/da: the M and gamma rows of
    step 1 with phi eliminated (exact variant)."""
    s, co = math.sin(x), math.cos(x)
    cda, cda2, cla = c[24], c[25], c[22]
    d0 = p[_P_CD0E] + x * (cda + x * cda2)
    l0 = p[_P_CL0E] + cla * x
    k = p[_P_K]
    f = z1 * s - z2 * co + k * (d0 * s + l0 * co)
    fp = z1 * co + z2 * s + k * ((cda + 2.0 * x * cda2) * s + d0 * co + cla * co - l0 * s)
    return f, fp


def _f_g(x, c, p, z2, phi):
    """G = k N0(a) + k t1(a) phi sin a - z2' and dG/da: the gamma row (M times 4.46
    corrected) with a given phi (exact variant)."""
    s, co = math.sin(x), math.cos(x)
    cta, cta2, cta3, ctp, ctap, cta2p, cta3p, cla = c[11], c[12], c[13], c[14], c[15], c[16], c[17], c[22]
    t0 = p[_P_CT0E] + x * (cta + x * (cta2 + x * cta3))
    t0p = cta + x * (2.0 * cta2 + 3.0 * x * cta3)
    t1 = ctp + x * (ctap + x * (cta2p + x * cta3p))
    t1p = ctap + x * (2.0 * cta2p + 3.0 * x * cta3p)
    l0 = p[_P_CL0E] + cla * x
    k = p[_P_K]
    f = k * (t0 * s + l0 + t1 * phi * s) - z2
    fp = k * (t0p * s + t0 * co + cla + phi * (t1p * s + t1 * co))
    return f, fp


def _fun(kind, x, c, p, za, zb):
    """``kind`` 0: :func:`_f_mg` (za, zb = z1, z2); 1: :func:`_f_g` (za, zb = z2, phi)."""
    if kind == 0:
        return _f_mg(x, c, p, za, zb)
    return _f_g(x, c, p, za, zb)


#: a Newton step this small [rad] ends the solve (see :func:`_newton`)
_NEWTON_STEP_TOL = 1e-8


def _newton(kind, c, p, za, zb, x0, lo, hi, maxit=40):
    """Newton on ``_fun(kind, x, c, p, za, zb) -> (f, f')`` from ``x0``; bracketing fallback
    over [lo, hi].

    Returns (x, flags, f'(x)).  The root is clamped to [lo, hi] (flagged); no real root in
    [lo, hi] gives the least-|f| end (flagged).  Never NaN.

    Stop: a Newton step below ``_NEWTON_STEP_TOL`` [rad] is taken and accepted without another
    evaluation: the error after it is about ``|f''/(2 f')| st^2``, below 1e-16 rad for these
    smooth driver functions (|f''/f'| of order 1 per rad).  Along a trajectory the warm start is
    that close after one step, so a solve costs one evaluation.
    """
    x = x0 if lo - 0.2 <= x0 <= hi + 0.2 else 0.5 * (lo + hi)
    fp = 0.0
    for _ in range(maxit):
        f, fp = _fun(kind, x, c, p, za, zb)
        if fp == 0.0 or fp - fp != 0.0:
            break
        st = f / fp
        if st > 0.1:
            st = 0.1
        elif st < -0.1:
            st = -0.1
        x -= st
        if -_NEWTON_STEP_TOL < st < _NEWTON_STEP_TOL:
            if x < lo:
                return lo, _CLAMP, _fun(kind, lo, c, p, za, zb)[1]
            if x > hi:
                return hi, _CLAMP, _fun(kind, hi, c, p, za, zb)[1]
            return x, 0, fp
        if not (lo - 0.5 <= x <= hi + 0.5):
            break
    # fallback: bracket over the alpha_r limits (Illinois regula falsi to machine precision)
    fl = _NEWTON_FB
    fa = _fun(kind, lo, c, p, za, zb)[0]
    fb = _fun(kind, hi, c, p, za, zb)[0]
    if fa == 0.0:
        return lo, fl, _fun(kind, lo, c, p, za, zb)[1]
    if fb == 0.0:
        return hi, fl, _fun(kind, hi, c, p, za, zb)[1]
    if (fa > 0.0) == (fb > 0.0):
        x = lo if abs(fa) <= abs(fb) else hi
        return x, fl | _NOROOT | _CLAMP, _fun(kind, x, c, p, za, zb)[1]
    a, b = lo, hi
    side = 0
    for _ in range(200):
        x = (a * fb - b * fa) / (fb - fa)
        fx, fp = _fun(kind, x, c, p, za, zb)
        if fx == 0.0 or abs(b - a) < 1e-15:
            break
        if (fx > 0.0) == (fb > 0.0):
            b, fb = x, fx
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = x, fx
            if side == 1:
                fb *= 0.5
            side = 1
    return x, fl, fp


def _bracket_root(c, p, w, x0, r0, tol):
    """Fallback for the de_zeta root: expanding bracket around x0, then Illinois regula falsi.

    Returns (x, result, evaluations) of the best point found (result: :func:`_step1`'s).
    """
    n = 0
    best_x, best = x0, r0
    width = 0.01
    lo_x, lo_r = x0, r0
    hi_x, hi_r = x0, r0
    found = False
    while width <= 4.0:
        lo_x, hi_x = x0 - width, x0 + width
        lo_r, hi_r = _step1(c, p, w, lo_x), _step1(c, p, w, hi_x)
        n += 2
        if abs(lo_r[0]) < abs(best[0]):
            best_x, best = lo_x, lo_r
        if abs(hi_r[0]) < abs(best[0]):
            best_x, best = hi_x, hi_r
        if (lo_r[0] > 0.0) != (hi_r[0] > 0.0):
            found = True
            break
        width *= 2.0
    if not found:
        return best_x, best, n
    a, fa, b, fb = lo_x, lo_r[0], hi_x, hi_r[0]
    side = 0
    for _ in range(300):
        x = (a * fb - b * fa) / (fb - fa)
        r = _step1(c, p, w, x)
        n += 1
        if abs(r[0]) < abs(best[0]):
            best_x, best = x, r
        if abs(r[0]) <= tol or abs(b - a) < 1e-16:
            break
        if (r[0] > 0.0) == (fb > 0.0):
            b, fb = x, r[0]
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = x, r[0]
            if side == 1:
                fb *= 0.5
            side = 1
    return best_x, best, n


_LAW_FUNCTIONS = (law_prepare, law_rates, law_evaluate_at, law_evaluate, _phi_range, _step1_bases,
                  _variant_prepare, _t1_at, _step1, _solve_delta_e_zeta, _solve_exact_direct,
                  _direct_both_rows, _direct_saturated, _two_row_phi, _pitch_steps, _actuator_flags,
                  _solve_both_rows, _solve_gamma_row, _f_mg, _f_g, _fun, _newton, _bracket_root)
def law_kernel_functions() -> tuple:
    """The functions of the law's kernel and their bindings (for a larger kernel that calls
    them, such as the limit-aware law's): ``(functions, bindings)``."""
    from ...physics import atmosphere
    return (_LAW_FUNCTIONS + tuple(atmosphere.KERNEL_HELPERS), dict(atmosphere.KERNEL_VARIANTS))


def law_kernels() -> dict:
    """The compiled law (name -> dispatcher), compiled on first use together with the
    limit-aware law's step (one kernel, one compilation:
    :func:`hsv_components.control.limit_aware.controller_kernels`); empty without numba."""
    from ..limit_aware import controller_kernels
    return controller_kernels()
