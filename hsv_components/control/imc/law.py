"""The IMC law's numerical core: its output (:class:`ImcOutput`) and the entry points on three
flat vectors (constants, point, warm start; layouts in
:mod:`~hsv_components.control.imc.law_layout`), step 0 (:func:`law_prepare`), the per-call
parts of step 1 and steps 2 and 3 (:func:`law_evaluate_at`; step 1's solvers in
:mod:`~hsv_components.control.imc.step1`), compiled by numba or run as plain Python.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...physics.atmosphere import parker_exponential_state, us1976_state
from .law_layout import (AR_ZERO, C10, CAP_INF, DE_HI, DE_LO, FLOOR_REL, K_ATM, K_CAP, K_CBAR, K_CD_DE,
                         K_CD_DE2, K_CDA, K_CDA2, K_CD0, K_CL0, K_CL_DE, K_CLA, K_CM0, K_CM_DE, K_CMA, K_CMA2,
                         K_CT0, K_CTA, K_CTA2, K_CTA2P, K_CTA3, K_CTA3P, K_CTAP, K_CTP, K_CURV, K_DE,
                         K_DE_HI, K_DE_LO, K_DIRECT, K_ETAC, K_EXACT, K_FIT_ETA, K_FLEX, K_GAIN, K_GRAV,
                         K_HAS_CAP, K_LE, K_ME, K_P4, K_P5, K_P6, K_P7, K_PHI_HI, K_PHI_LO, K_RE, K_S1,
                         K_S3, K_SI, K_SM, K_TE, K_TOL, K_ZT, N_LAW_OUTPUTS, N_LAW_PARTS, NOCONV, P_ALPHA,
                         P_BASE1, P_BASE2, P_C2, P_C3, P_C4, P_C6, P_C7, P_C8A, P_C9A, P_C10, P_CAP_HI,
                         P_CAP_LO, P_CD0E, P_CG, P_CL0E, P_CT0E, P_D0A, P_DEN_FLOOR, P_DEN_SMALL, P_DQ,
                         P_E1, P_E2, P_E3, P_ENGINE_HI, P_FLAGS, P_FP_SMALL, P_GAMMA, P_HI, P_INV, P_K,
                         P_KP4, P_KP5, P_KP6, P_KS1, P_KZT, P_L0A, P_LO, P_MACH, P_MC6, P_Q0, P_Q1, P_Q2,
                         P_Q3, P_SG, P_T0A, P_T1_FLOOR, P_T1_SMALL, P_T1A, P_V, PHI_HI_LIM, PHI_LO_LIM,
                         SINGULAR_REL, ImcFlag, W_AR, W_DZ, W_WARM)
from .step1 import STEP1_FUNCTIONS, solve_delta_e_zeta, solve_exact_direct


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
        """Whether every bit of ``flag`` is set.

        Parameters
        ----------
        flag : ImcFlag
            One flag or several or-ed together.

        Returns
        -------
        bool
            True when all of them are set in :attr:`flags`.
        """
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
# The scalar functions on the vectors of law_layout (step 1's solvers: step1.py).
def law_output(o) -> ImcOutput:
    """The :class:`ImcOutput` of an output vector.

    Parameters
    ----------
    o : sequence of float
        The law's output vector (the fields of :class:`ImcOutput` in order; the iterations and
        the flags as floats), as :func:`law_evaluate_at` writes it.

    Returns
    -------
    ImcOutput
    """
    return _make_output(o[0], o[1], o[2], o[3], o[4], o[5], o[6], o[7], o[8], o[9], o[10], o[11],
                        int(o[12]), int(o[13]))


def law_prepare(c, p, mach, gamma, alpha, altitude_m, e1, e2, e3):
    """Fill the point ``p`` at a measured state (the CDM coefficients; step 0).

    Parameters
    ----------
    c : array of float
        The law's constant vector (``K_*`` of :mod:`.law_layout`).
    p : array of float
        The point vector to fill (``P_*`` of :mod:`.law_layout`), written in place.
    mach : float
        Measured Mach number [-].
    gamma : float
        Measured flight-path angle [rad].
    alpha : float
        Measured angle of attack [rad].
    altitude_m : float
        Measured altitude [m].
    e1, e2, e3 : float
        Measured modal coordinates of the three bending modes [m] (ignored by a rigid design
        model).
    """
    if c[K_FLEX] == 0.0:
        e1 = e2 = e3 = 0.0
    if c[K_ATM] == 0.0:
        atm = us1976_state(altitude_m)
    else:
        atm = parker_exponential_state(altitude_m)
    rho, vs = atm[2], atm[3]
    v = mach * vs
    qbar = 0.5 * rho * v * v
    k = qbar * c[K_SM] / vs  # qbar S / (m v_s) [1/s]
    kq = qbar * c[K_SI]  # qbar S / I_yy
    p[P_MACH] = mach
    p[P_GAMMA] = gamma
    p[P_ALPHA] = alpha
    p[P_K] = k
    p[P_V] = v
    p[P_SG] = math.sin(gamma)
    p[P_CG] = math.cos(gamma)
    p[P_C2] = k * c[K_CD_DE]
    p[P_C3] = k * c[K_CD_DE2]
    p[P_C4] = c[K_GRAV] / vs
    p[P_C6] = k * c[K_CL_DE] / mach
    p[P_C7] = 0.0 if c[K_CURV] == 0.0 else vs / (c[K_RE] + altitude_m)
    kzt = kq * c[K_ZT]
    p[P_KZT] = kzt
    kcb = kq * c[K_CBAR]
    c10 = kcb * c[K_CM_DE]
    flags = 0
    c10_mag = abs(c10)
    if c10_mag < 1e-6 * kcb or c10_mag == 0.0:  # |C_M^de| < 1e-6: no elevator authority
        flags |= C10
        floor = max(FLOOR_REL * kcb, 1e-300)
        if c10_mag < floor:
            c10 = -floor if c10 <= 0.0 else floor
    p[P_C10] = c10
    p[P_INV] = -1.0 / c10  # de = (c8 + c9 phi) * inv balances the moment
    if c[K_FLEX] != 0.0:
        dt = c[K_TE] * e1 + c[K_TE + 1] * e2 + c[K_TE + 2] * e3
        dd = c[K_DE] * e1 + c[K_DE + 1] * e2 + c[K_DE + 2] * e3
        dl = c[K_LE] * e1 + c[K_LE + 1] * e2 + c[K_LE + 2] * e3
        dm = c[K_ME] * e1 + c[K_ME + 1] * e2 + c[K_ME + 2] * e3
    else:
        dt = dd = dl = dm = 0.0
    p[P_E1] = e1
    p[P_E2] = e2
    p[P_E3] = e3
    ct0e = c[K_CT0] + dt
    cd0e = c[K_CD0] + dd
    cl0e = c[K_CL0] + dl
    p[P_CT0E] = ct0e
    p[P_CD0E] = cd0e
    p[P_CL0E] = cl0e
    cta, cta2, cta3 = c[K_CTA], c[K_CTA2], c[K_CTA3]
    # c8(a) = kq (z_T t0(a) + cbar m0(a)) = q0 + q1 a + q2 a^2 + q3 a^3   (2.38)
    q0 = kzt * ct0e + kcb * (c[K_CM0] + dm)
    q1 = kzt * cta + kcb * c[K_CMA]
    q2 = kzt * cta2 + kcb * c[K_CMA2]
    q3 = kzt * cta3
    p[P_Q0] = q0
    p[P_Q1] = q1
    p[P_Q2] = q2
    p[P_Q3] = q3
    # driver functions at the current alpha: t0, t1 (thrust), d0 (drag), l0 (lift)
    a = alpha
    p[P_T0A] = ct0e + a * (cta + a * (cta2 + a * cta3))
    t1a = c[K_CTP] + a * (c[K_CTAP] + a * (c[K_CTA2P] + a * c[K_CTA3P]))
    p[P_T1A] = t1a
    p[P_D0A] = cd0e + a * (c[K_CDA] + a * c[K_CDA2])
    p[P_L0A] = cl0e + c[K_CLA] * a
    p[P_C8A] = q0 + a * (q1 + a * (q2 + a * q3))
    p[P_C9A] = kzt * t1a  # c9(a) = kq z_T t1(a)   (2.39)
    p[P_FLAGS] = float(flags)


def law_rates(p, elevator_rad, phi):
    """The design model's ``(M_dot, gamma_dot, Q_dot)`` at a prepared point and inputs.

    The sign-corrected compact form (:func:`hsv_components.design_model.cdm.compact_derivatives`, which
    it equals to rounding)::

        M_dot     = k D0(a) + k t1(a) phi cos a - c2 de - c3 de^2 - c4 sin g
        gamma_dot = (k/M) (N0(a) + t1(a) phi sin a) + c6 de - (c4/M) cos g + c7 M cos g
        Q_dot     = c8(a) + c9(a) phi + c10 de

    Parameters
    ----------
    p : array of float
        A point filled by :func:`law_prepare`.
    elevator_rad : float
        Elevator deflection [rad].
    phi : float
        Fuel-to-air ratio [-].

    Returns
    -------
    tuple of float
        ``(M_dot [1/s], gamma_dot [rad/s], Q_dot [rad/s^2])``.
    """
    a = p[P_ALPHA]
    sa, ca = math.sin(a), math.cos(a)
    k, m, de = p[P_K], p[P_MACH], elevator_rad
    t0a, t1a = p[P_T0A], p[P_T1A]
    mdot = (k * (t0a * ca - p[P_D0A] + t1a * phi * ca) - de * (p[P_C2] + p[P_C3] * de)
            - p[P_C4] * p[P_SG])
    gdot = (k * (t0a * sa + p[P_L0A] + t1a * phi * sa) / m + p[P_C6] * de
            + (p[P_C7] * m - p[P_C4] / m) * p[P_CG])
    return mdot, gdot, p[P_C8A] + p[P_C9A] * phi + p[P_C10] * de


def law_evaluate_at(c, p, w, q, mach_ref, gamma_ref, phi_measured, d_mach, d_gamma, d_q,
                    phi_upper, gamma_rate_ff, out):
    """The law at a prepared point into ``out`` (the fields of :class:`ImcOutput`).

    Parameters
    ----------
    c : array of float
        The law's constant vector.
    p : array of float
        A point filled by :func:`law_prepare`.
    w : array of float
        The warm start (``W_*``), updated.
    q : float
        Measured pitch rate [rad/s].
    mach_ref : float
        Mach number command [-].
    gamma_ref : float
        Flight-path angle command [rad].
    phi_measured : float
        The actuator's fuel-to-air ratio [-] for steps 2 and 3; NaN: none (the step-1 phi).
    d_mach, d_gamma, d_q : float
        Model-mismatch estimates added to the design model's M_dot [1/s], gamma_dot [rad/s]
        and Q_dot [rad/s^2] (0: none).
    phi_upper : float
        Upper bound of step 1's fuel-to-air ratio [-] (inf: no engine limit).
    gamma_rate_ff : float
        Feed-forward of the flight-path reference's rate [rad/s] (0: none).
    out : array of float
        The output vector (the fields of :class:`ImcOutput`), written in place.
    """
    _phi_range(c, p, phi_upper)
    _step1_bases(c, p, mach_ref, gamma_ref, d_mach, d_gamma - gamma_rate_ff, d_q)
    if c[K_EXACT] != 0.0 and c[K_DIRECT] != 0.0:
        r = solve_exact_direct(c, p, w)
    else:
        r = (False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0)
    if r[0]:
        dz, res, ar, phi, phi_u, fl, n = r[1], r[2], r[3], r[4], r[5], r[6], r[7]
    else:
        dz, res, ar, phi, phi_u, fl, n = solve_delta_e_zeta(c, p, w)
    flags = int(p[P_FLAGS]) | fl
    if -1e-6 < ar < 1e-6:
        flags |= AR_ZERO
    if not abs(res) <= c[K_TOL]:
        flags |= NOCONV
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
    out[9] = p[P_LO]
    out[10] = p[P_HI]
    out[11] = res
    out[12] = float(n)
    out[13] = float(flags | lim)


def law_evaluate(c, w, out, mach, gamma, alpha, q, altitude_m, e1, e2, e3, mach_ref, gamma_ref,
                 phi_measured, d_mach, d_gamma, d_q, phi_upper):  # pragma: no cover (compiled)
    """The compiled entry of :meth:`ImcController.evaluate`: prepare + the law into ``out``.

    Parameters
    ----------
    c, w, out : array of float
        The constant vector, the warm start (updated) and the output vector (written).
    mach, gamma, alpha, q, altitude_m, e1, e2, e3 : float
        The measured state: Mach number [-], flight-path angle [rad], angle of attack [rad],
        pitch rate [rad/s], altitude [m], modal coordinates [m].
    mach_ref, gamma_ref : float
        The commands: Mach number [-] and flight-path angle [rad].
    phi_measured : float
        The actuator's fuel-to-air ratio [-]; NaN: none.
    d_mach, d_gamma, d_q : float
        Model-mismatch estimates [1/s], [rad/s], [rad/s^2].
    phi_upper : float
        Upper bound of step 1's fuel-to-air ratio [-] (inf: none).

    Returns
    -------
    int
        0, or 1 (warm start untouched) where an output is not finite -- the state is outside
        a model's domain (the atmosphere's NaN); the caller re-runs in Python for the error.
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
    phi_lo, phi_hi = c[K_PHI_LO], c[K_PHI_HI]
    lo, hi = phi_lo, phi_hi
    flags = 0
    if c[K_HAS_CAP] != 0.0:
        cap = c[K_CAP]
        dlo = c[K_DE_LO] + cap
        dhi = c[K_DE_HI] - cap
        b0 = p[P_C8A] * p[P_INV]  # balancing elevator at phi = 0
        b1 = p[P_C9A] * p[P_INV]  # its slope in phi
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
                flags |= CAP_INF
                lo = hi = phi_lo if pb < phi_lo else phi_hi
        elif not dlo <= b0 <= dhi:
            flags |= CAP_INF
    p[P_CAP_LO] = 1.0 if lo > phi_lo else 0.0
    p[P_CAP_HI] = 1.0 if hi < phi_hi else 0.0
    p[P_ENGINE_HI] = 0.0
    if phi_upper < hi:
        hi = phi_upper if phi_upper > lo else lo
        p[P_ENGINE_HI] = 1.0
        p[P_CAP_HI] = 0.0
    p[P_LO] = lo
    p[P_HI] = hi
    p[P_FLAGS] = float(int(p[P_FLAGS]) | flags)


def _step1_bases(c, p, mach_ref, gamma_ref, d_mach, d_gamma, d_q):
    # d_mach and d_gamma here: the mismatch estimates less the references' feed-forward
    """The de_zeta-free parts of z1 and z2: 4.45 (M row) and M x 4.46 (gamma row) of the
    corrected compact form with M_dot = -K1 (M - M_r) (4.43), gamma_dot = -K2 (g - g_r)
    (4.44), the estimated mismatch moved to the right-hand side."""
    k1, k2 = c[K_GAIN], c[K_GAIN + 1]
    m = p[P_MACH]
    p[P_BASE1] = -k1 * (m - mach_ref) + p[P_C4] * p[P_SG] - d_mach
    p[P_BASE2] = (m * (-k2 * (p[P_GAMMA] - gamma_ref) - d_gamma) + p[P_C4] * p[P_CG]
                   - m * m * p[P_C7] * p[P_CG])
    p[P_MC6] = m * p[P_C6]
    p[P_DQ] = d_q
    _variant_prepare(c, p)


def _variant_prepare(c, p):
    """Per-call constants of the variant's step 1."""
    k = p[P_K]
    if c[K_EXACT] == 0.0:
        s1, s3, p4, p5, p6, p7 = c[K_S1], c[K_S3], c[K_P4], c[K_P5], c[K_P6], c[K_P7]
        if c[K_FLEX] != 0.0 and c[K_ETAC] != 0.0:
            x1 = p[P_E1] - c[K_FIT_ETA]
            x2 = p[P_E2] - c[K_FIT_ETA + 1]
            x3 = p[P_E3] - c[K_FIT_ETA + 2]
            dte = c[K_TE] * x1 + c[K_TE + 1] * x2 + c[K_TE + 2] * x3
            s3 = s3 + dte - (c[K_DE] * x1 + c[K_DE + 1] * x2 + c[K_DE + 2] * x3)
            p6 = p6 + dte
            p7 = p7 + c[K_LE] * x1 + c[K_LE + 1] * x2 + c[K_LE + 2] * x3
        # PREFACTOR 4.50--4.52: thesis qbar S/(m M^2 v_s); corrected k = qbar S/(m v_s) for
        # the c0 and c1 drivers and k/M for c5 (Eq. 2.30, 2.31, 2.35); M c5 = k N0 in z2.
        # SIGN 4.55: the fit is of N0 = t0 sin a + l0 (thesis: t0 sin a - l0), from c5.
        p[P_BASE1] = p[P_BASE1] - k * s3  # 4.58: - qbar S/(m v_s) s3
        p[P_BASE2] = p[P_BASE2] - k * p7  # 4.59: - qbar S/(m v_s) p7
        kp5, kp6 = k * p5, k * p6
        p[P_KS1] = k * s1
        p[P_KP4] = k * p4
        p[P_KP5] = kp5
        p[P_KP6] = kp6
        p[P_DEN_SMALL] = SINGULAR_REL * abs(kp6) if kp6 != 0.0 else SINGULAR_REL * k
        p[P_DEN_FLOOR] = max(FLOOR_REL * abs(kp6), 1e-300)
        p[P_T1_SMALL] = SINGULAR_REL * abs(kp5) if kp5 != 0.0 else SINGULAR_REL * k
        p[P_T1_FLOOR] = max(FLOOR_REL * abs(kp5), 1e-300)
    else:
        cla, ctp = c[K_CLA], c[K_CTP]
        p[P_FP_SMALL] = SINGULAR_REL * k * abs(cla) if cla != 0.0 else SINGULAR_REL * k
        p[P_T1_SMALL] = SINGULAR_REL * k * abs(ctp) if ctp != 0.0 else SINGULAR_REL * k
        p[P_T1_FLOOR] = max(FLOOR_REL * k * abs(ctp), 1e-300)


def _pitch_steps(c, p, ar, phi, q, d_gamma, d_q):
    """Steps 2 and 3 at the current alpha with the real phi: ``(de_psi, Q_r, de)``."""
    k3, k4 = c[K_GAIN + 2], c[K_GAIN + 3]
    a = p[P_ALPHA]
    inv, m, cg = p[P_INV], p[P_MACH], p[P_CG]
    dpsi = (p[P_C8A] + p[P_C9A] * phi + d_q) * inv  # 4.80 (+ mismatch)
    sa = math.sin(a)
    # gamma_dot(alpha, phi, de_psi) = c5 + (c1/M) phi sin a + c6 de_psi - (c4/M) cos g
    #                                 + c7 M cos g  (+ the estimated mismatch)
    gdot = (p[P_K] * (p[P_T0A] * sa + p[P_L0A] + p[P_T1A] * phi * sa) / m + p[P_C6] * dpsi
            - p[P_C4] / m * cg + p[P_C7] * m * cg + d_gamma)
    # SIGN 4.75: thesis "Q_r = c5 + ... - c6 de_psi - ...", corrected "+ c6 de_psi": Q_r is
    # gamma_dot(alpha, phi, de_psi) - K3 (alpha - alpha_r) (from 4.73, alpha_dot = Q -
    # gamma_dot) and gamma_dot has "+ c6 de" (4.9 corrected).
    qr = gdot - k3 * (a - ar)
    de = dpsi + k4 * (q - qr) * inv  # 4.82: (-K4 (Q - Q_r) - c8 - c9 phi - d_Q) / c10
    return dpsi, qr, de


def _actuator_flags(c, de, phi):
    """The commands clipped to Table 2.1 and the flags of what was beyond it."""
    de_lo, de_hi = c[K_DE_LO], c[K_DE_HI]
    phi_lo, phi_hi = c[K_PHI_LO], c[K_PHI_HI]
    flags = 0
    de_c = de
    if de > de_hi:
        flags |= DE_HI
        de_c = de_hi
    elif de < de_lo:
        flags |= DE_LO
        de_c = de_lo
    phi_c = phi
    if phi > phi_hi:
        flags |= PHI_HI_LIM
        phi_c = phi_hi
    elif phi < phi_lo:
        flags |= PHI_LO_LIM
        phi_c = phi_lo
    return de_c, phi_c, flags


#: the functions of the law's kernel: the entry points, their steps and step 1's solvers
_LAW_FUNCTIONS = (law_prepare, law_rates, law_evaluate_at, law_evaluate, _phi_range, _step1_bases,
                  _variant_prepare, _pitch_steps, _actuator_flags) + STEP1_FUNCTIONS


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
