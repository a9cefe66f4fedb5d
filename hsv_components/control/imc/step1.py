"""Step 1 of the IMC law (thesis Eq. 4.39--4.71) with Eq. 4.79, on the law's flat vectors
(:mod:`~hsv_components.control.imc.law_layout`): the de_zeta fixed point by secant with its
bracketing fallback (:func:`solve_delta_e_zeta`), the exact variant's direct solve
(:func:`solve_exact_direct`), the two-row and gamma-row solves for alpha_r and phi, Newton with
its bracketing fallback and the residual functions it solves.  Compiled by numba together with
the law (:func:`~hsv_components.control.imc.law.law_kernel_functions`) or run as plain Python.
"""
from __future__ import annotations

import math

from .law_layout import (CAP, CAP_INF, CLAMP, ENGINE, K_AR_HI, K_AR_LO, K_CTA2P, K_CTA3P, K_CTAP,
                         K_CTP, K_EXACT, K_MAXIT, K_SAT, K_TOL, NEWTON_FB, NOROOT, P_ALPHA, P_BASE1,
                         P_BASE2, P_C2, P_C3, P_C8A, P_CAP_HI, P_CAP_LO, P_CD0E, P_CL0E, P_CT0E, P_DEN_FLOOR,
                         P_DEN_SMALL, P_DQ, P_ENGINE_HI, P_FLAGS, P_FP_SMALL, P_HI, P_INV, P_K, P_KP4,
                         P_KP5, P_KP6, P_KS1, P_KZT, P_LO, P_MC6, P_Q0, P_Q1, P_Q2, P_Q3, P_T1_FLOOR,
                         P_T1_SMALL, PHI_HIGH, PHI_LOW, SING, T1, W_AR, W_ARF, W_DZ, W_SLOPE, W_WARM)


def _t1_at(c, a):
    """Thrust driver t1(a) (the phi coefficient of C_T)."""
    return c[K_CTP] + a * (c[K_CTAP] + a * (c[K_CTA2P] + a * c[K_CTA3P]))


def _step1(c, p, w, d):
    """Step 1 + Eq. 4.79 as a scalar map of ``d = de_zeta``: returns ``(g(d), alpha_r, phi,
    phi_unconstrained, flags)`` with ``g(d) = de_zeta(alpha_r(d), phi(d)) - d``."""
    # SIGN 4.58: thesis "- c2 de_z - c3 de_z^2", corrected "+ c2 de_z + c3 de_z^2": M_dot has
    # "- c2 de - c3 de^2" (elevator drag, c2, c3 > 0), moved to the left.
    z1 = p[P_BASE1] + d * (p[P_C2] + p[P_C3] * d)
    # SIGN 4.59: thesis "+ M c6 de_z", corrected "- M c6 de_z": gamma_dot has "+ c6 de"
    # (elevator lift raises gamma), moved to the left.
    z2 = p[P_BASE2] - p[P_MC6] * d
    ar, phi_u, fl = _solve_both_rows(c, p, w, z1, z2)
    phi = phi_u
    if phi > p[P_HI] or phi < p[P_LO]:
        if phi > p[P_HI]:
            phi = p[P_HI]
            guard = (CAP if p[P_CAP_HI] != 0.0 else 0) | (ENGINE if p[P_ENGINE_HI] != 0.0 else 0)
            hit = PHI_HIGH
        else:
            phi = p[P_LO]
            guard = CAP if p[P_CAP_LO] != 0.0 else 0
            hit = PHI_LOW
        fl |= guard
        if c[K_SAT] != 0.0:
            # the M_dot equation is dropped: alpha_r from the gamma row with the clipped phi
            fl = (fl | hit) & ~(CLAMP | NOROOT)  # the two-row solution is discarded
            ar, fl2 = _solve_gamma_row(c, p, w, z2, phi)
            fl |= fl2
        elif not guard:
            # without saturation awareness phi leaves the range only through a protection
            phi = phi_u
    t1r = _t1_at(c, ar)
    dz = (p[P_Q0] + ar * (p[P_Q1] + ar * (p[P_Q2] + ar * p[P_Q3]))
          + p[P_KZT] * t1r * phi + p[P_DQ]) * p[P_INV]  # 4.79 (+ mismatch)
    return dz - d, ar, phi, phi_u, fl


def solve_delta_e_zeta(c, p, w):
    """Secant on ``g(d) = de_zeta(d) - d``, warm-started, bracketing fallback.

    Parameters
    ----------
    c : array of float
        The law's constant vector.
    p : array of float
        A point filled by :func:`~.law.law_prepare` and the step-1 bases.
    w : array of float
        The warm start, updated.

    Returns
    -------
    tuple
        ``(de_zeta [rad], g [rad], alpha_r [rad], phi [-], phi_unconstrained [-], flags,
        evaluations)``.
    """
    tol = c[K_TOL]
    maxit = int(c[K_MAXIT])
    xa = w[W_DZ] if w[W_WARM] != 0.0 else (p[P_C8A] + p[P_DQ]) * p[P_INV]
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


def solve_exact_direct(c, p, w):
    """Exact variant: step 1 and 4.79 as one system, by Newton from the warm start.

    The circular dependency is removed by substitution rather than iterated: with
    ``de(a, phi) = (c8(a) + c9(a) phi + d_Q) inv`` (4.79) inside z1 and z2, the two rows::

        R1(a, phi) = k (t0 cos a - d0 + t1 phi cos a) - z1(de(a, phi))     (M row, 4.45)
        R2(a, phi) = k (t0 sin a + l0 + t1 phi sin a) - z2(de(a, phi))     (M x gamma row, 4.46)

    are solved for (alpha_r, phi) with their analytic Jacobian (:func:`_direct_both_rows`);
    with phi beyond a bound, the gamma row alone, ``R2(a, phi_bound) = 0``, for alpha_r, and
    the two-row phi at the resulting de_zeta confirms the saturation
    (:func:`_direct_saturated`).  These are the secant's equations
    (:func:`solve_delta_e_zeta`): the root is the same to rounding, at a few cheap
    evaluations per call instead of three secant steps each with its Newton solves.  The
    order of the two tries follows the warm start (saturated last time: alpha_r differs from
    the two-row root).  Returns ``(False, ...)`` -- the secant path then runs, with all its
    guards, and the result is the secant's exactly -- when a solve does not converge in a few
    steps, leaves the alpha_r limits, meets a guarded case (tiny Jacobian or thrust
    effectiveness, an empty cap interval, no saturation awareness), or finds a two-row phi more
    than 1 outside its range (where the system has more than one root); else
    ``(True, de_zeta, g, alpha_r, phi, phi_unconstrained, flags, evaluations)``.

    Parameters
    ----------
    c : array of float
        The law's constant vector.
    p : array of float
        A point filled by :func:`~.law.law_prepare` and the step-1 bases.
    w : array of float
        The warm start, updated when the solve succeeds.
    """
    if c[K_SAT] == 0.0 or int(p[P_FLAGS]) & CAP_INF:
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
    :func:`solve_exact_direct`."""
    cta, cta2, cta3, ctp, ctap, cta2p, cta3p = c[11], c[12], c[13], c[14], c[15], c[16], c[17]
    cla, cda, cda2 = c[22], c[24], c[25]
    k, inv, kzt = p[P_K], p[P_INV], p[P_KZT]
    q0, q1, q2, q3 = p[P_Q0], p[P_Q1], p[P_Q2], p[P_Q3]
    c2, c3, mc6, b1, b2, dq = p[P_C2], p[P_C3], p[P_MC6], p[P_BASE1], p[P_BASE2], p[P_DQ]
    ct0e, cd0e, cl0e = p[P_CT0E], p[P_CD0E], p[P_CL0E]
    a_lo, a_hi = c[K_AR_LO], c[K_AR_HI]
    warm = w[W_WARM] != 0.0
    # warm start: alpha from the last two-row root, phi from the M row there
    a = w[W_ARF] if warm else p[P_ALPHA]
    d0v = w[W_DZ] if warm else (p[P_C8A] + dq) * inv
    t1a = ctp + a * (ctap + a * (cta2p + a * cta3p))
    t0a = ct0e + a * (cta + a * (cta2 + a * cta3))
    den = k * t1a * math.cos(a)
    if abs(den) < p[P_T1_SMALL]:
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
    if not (a_lo <= a <= a_hi and p[P_LO] <= ph <= p[P_HI]):
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0  # NaN included; saturated or clamped
    # the guards of the secant path at the root (thrust effectiveness, dF/da)
    dz = (q0 + a * (q1 + a * (q2 + a * q3)) + kzt * (ctp + a * (ctap + a * (cta2p + a * cta3p))) * ph
          + dq) * inv  # 4.79
    z1 = b1 + dz * (c2 + c3 * dz)
    z2 = b2 - mc6 * dz
    if abs(k * (ctp + a * (ctap + a * (cta2p + a * cta3p))) * math.cos(a)) < p[P_T1_SMALL] or \
            abs(_f_mg(a, c, p, z1, z2)[1]) < p[P_FP_SMALL]:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
    w[W_ARF] = a
    return True, dz, 0.0, a, ph, ph, 0, n


def _direct_saturated(c, p, w):
    """The gamma row at a phi bound with de_zeta substituted, the saturation confirmed by
    the two-row phi at that de_zeta: ``(found, ...)`` as :func:`solve_exact_direct`."""
    cta, cta2, cta3, ctp, ctap, cta2p, cta3p = c[11], c[12], c[13], c[14], c[15], c[16], c[17]
    cla = c[22]
    k, inv, kzt = p[P_K], p[P_INV], p[P_KZT]
    q0, q1, q2, q3 = p[P_Q0], p[P_Q1], p[P_Q2], p[P_Q3]
    mc6, b2, dq = p[P_MC6], p[P_BASE2], p[P_DQ]
    ct0e, cl0e = p[P_CT0E], p[P_CL0E]
    a_lo, a_hi = c[K_AR_LO], c[K_AR_HI]
    lo, hi = p[P_LO], p[P_HI]
    warm = w[W_WARM] != 0.0
    # which bound: the two-row phi at the warm de_zeta
    d0v = w[W_DZ] if warm else (p[P_C8A] + dq) * inv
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
        if not abs(j) > p[P_FP_SMALL]:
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
        fl = PHI_HIGH | (CAP if p[P_CAP_HI] != 0.0 else 0) | (ENGINE if p[P_ENGINE_HI] != 0.0 else 0)
    else:
        fl = PHI_LOW | (CAP if p[P_CAP_LO] != 0.0 else 0)
    w[W_AR] = a
    return True, dz, 0.0, a, phi, r1[2], fl, n + r0[3] + r1[3]


def _two_row_phi(c, p, w, d):
    """``(found, alpha, phi, evaluations)`` of both rows of step 1 at a given de_zeta (the
    secant path's :func:`_solve_both_rows`); not found where it would raise a flag."""
    z1 = p[P_BASE1] + d * (p[P_C2] + p[P_C3] * d)
    z2 = p[P_BASE2] - p[P_MC6] * d
    ar, fl, fp = _newton(0, c, p, z1, z2, w[W_ARF], c[K_AR_LO], c[K_AR_HI])
    if fl != 0 or abs(fp) < p[P_FP_SMALL]:
        return False, 0.0, 0.0, 0
    co = math.cos(ar)
    t0 = p[P_CT0E] + ar * (c[11] + ar * (c[12] + ar * c[13]))
    d0 = p[P_CD0E] + ar * (c[24] + ar * c[25])
    tt = p[P_K] * (c[14] + ar * (c[15] + ar * (c[16] + ar * c[17]))) * co
    if abs(tt) < p[P_T1_SMALL]:
        return False, 0.0, 0.0, 0
    w[W_ARF] = ar
    return True, ar, (z1 - p[P_K] * (t0 * co - d0)) / tt, 1


def _solve_both_rows(c, p, w, z1, z2):
    """alpha_r and phi from both rows of step 1: ``(alpha_r, phi, flags)``."""
    a_lo, a_hi = c[K_AR_LO], c[K_AR_HI]
    if c[K_EXACT] == 0.0:
        fl = 0
        num = z1 - p[P_KS1]
        den = num + p[P_KP6]  # denominator of 4.70
        if -p[P_DEN_SMALL] < den < p[P_DEN_SMALL]:
            fl |= SING
            if -p[P_DEN_FLOOR] < den < p[P_DEN_FLOOR]:
                den = -p[P_DEN_FLOOR] if den < 0.0 else p[P_DEN_FLOOR]
        ar = z2 / den  # 4.70
        if ar < a_lo:
            ar, fl = a_lo, fl | CLAMP
        elif ar > a_hi:
            ar, fl = a_hi, fl | CLAMP
        tt = p[P_KP4] * ar + p[P_KP5]  # k t1(alpha_r), denominator of 4.71
        if -p[P_T1_SMALL] < tt < p[P_T1_SMALL]:
            fl |= T1
            if -p[P_T1_FLOOR] < tt < p[P_T1_FLOOR]:
                tt = -p[P_T1_FLOOR] if tt < 0.0 else p[P_T1_FLOOR]
        return ar, num / tt, fl  # 4.71
    # exact: F(a_r) = 0 (phi eliminated), then phi from the M row (4.45)
    ar, fl, fp = _newton(0, c, p, z1, z2, w[W_ARF], a_lo, a_hi)
    w[W_ARF] = ar
    if abs(fp) < p[P_FP_SMALL]:
        fl |= SING
    co = math.cos(ar)
    t0 = p[P_CT0E] + ar * (c[11] + ar * (c[12] + ar * c[13]))
    d0 = p[P_CD0E] + ar * (c[24] + ar * c[25])
    tt = p[P_K] * _t1_at(c, ar) * co
    if abs(tt) < p[P_T1_SMALL]:
        fl |= T1
        if abs(tt) < p[P_T1_FLOOR]:
            tt = -p[P_T1_FLOOR] if tt < 0.0 else p[P_T1_FLOOR]
    return ar, (z1 - p[P_K] * (t0 * co - d0)) / tt, fl  # 4.45 solved for phi


def _solve_gamma_row(c, p, w, z2, phi):
    """alpha_r from the gamma row alone with a given (saturated) phi: ``(alpha_r, flags)``."""
    a_lo, a_hi = c[K_AR_LO], c[K_AR_HI]
    if c[K_EXACT] == 0.0:
        # with the fits and small angles: k p4 phi a^2 + k (p6 + p5 phi) a - z2 = 0
        fl = 0
        qa = p[P_KP4] * phi
        qb = p[P_KP6] + p[P_KP5] * phi
        disc = qb * qb + 4.0 * qa * z2
        if disc >= 0.0:
            sq = math.sqrt(disc)
            dd = qb + sq if qb >= 0.0 else qb - sq
            if dd != 0.0:
                ar = 2.0 * z2 / dd
            else:
                ar, fl = 0.0, fl | SING
        else:
            fl |= NOROOT
            ar = -qb / (2.0 * qa)
        if ar < a_lo:
            ar, fl = a_lo, fl | CLAMP
        elif ar > a_hi:
            ar, fl = a_hi, fl | CLAMP
        return ar, fl
    ar, fl, _ = _newton(1, c, p, z2, phi, w[W_AR], a_lo, a_hi)
    w[W_AR] = ar
    return ar, fl


def _f_mg(x, c, p, z1, z2):
    """F = z1' sin a - z2' cos a + k (d0 sin a + l0 cos a) and dF/da: the M and gamma rows of
    step 1 with phi eliminated (exact variant)."""
    s, co = math.sin(x), math.cos(x)
    cda, cda2, cla = c[24], c[25], c[22]
    d0 = p[P_CD0E] + x * (cda + x * cda2)
    l0 = p[P_CL0E] + cla * x
    k = p[P_K]
    f = z1 * s - z2 * co + k * (d0 * s + l0 * co)
    fp = z1 * co + z2 * s + k * ((cda + 2.0 * x * cda2) * s + d0 * co + cla * co - l0 * s)
    return f, fp


def _f_g(x, c, p, z2, phi):
    """G = k N0(a) + k t1(a) phi sin a - z2' and dG/da: the gamma row (M times 4.46
    corrected) with a given phi (exact variant)."""
    s, co = math.sin(x), math.cos(x)
    cta, cta2, cta3, ctp, ctap, cta2p, cta3p, cla = c[11], c[12], c[13], c[14], c[15], c[16], c[17], c[22]
    t0 = p[P_CT0E] + x * (cta + x * (cta2 + x * cta3))
    t0p = cta + x * (2.0 * cta2 + 3.0 * x * cta3)
    t1 = ctp + x * (ctap + x * (cta2p + x * cta3p))
    t1p = ctap + x * (2.0 * cta2p + 3.0 * x * cta3p)
    l0 = p[P_CL0E] + cla * x
    k = p[P_K]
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
                return lo, CLAMP, _fun(kind, lo, c, p, za, zb)[1]
            if x > hi:
                return hi, CLAMP, _fun(kind, hi, c, p, za, zb)[1]
            return x, 0, fp
        if not (lo - 0.5 <= x <= hi + 0.5):
            break
    # fallback: bracket over the alpha_r limits (Illinois regula falsi to machine precision)
    fl = NEWTON_FB
    fa = _fun(kind, lo, c, p, za, zb)[0]
    fb = _fun(kind, hi, c, p, za, zb)[0]
    if fa == 0.0:
        return lo, fl, _fun(kind, lo, c, p, za, zb)[1]
    if fb == 0.0:
        return hi, fl, _fun(kind, hi, c, p, za, zb)[1]
    if (fa > 0.0) == (fb > 0.0):
        x = lo if abs(fa) <= abs(fb) else hi
        return x, fl | NOROOT | CLAMP, _fun(kind, x, c, p, za, zb)[1]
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


#: every function of step 1, for the law's kernel
#: (:func:`~hsv_components.control.imc.law.law_kernel_functions`)
STEP1_FUNCTIONS = (_t1_at, _step1, solve_delta_e_zeta, solve_exact_direct, _direct_both_rows,
                   _direct_saturated, _two_row_phi, _solve_both_rows, _solve_gamma_row, _f_mg, _f_g,
                   _fun, _newton, _bracket_root)
