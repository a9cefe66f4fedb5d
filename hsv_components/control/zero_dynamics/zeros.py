"""The divergence rate of the zero dynamics, the right-half-plane transmission zero of the
linearization, and the report of the analysis.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from ...design_model.cdm import compact_derivatives
from ...state import ETA, StateIndex
from ...units import DEG, FT
from .law import (DEFAULT_ALPHA_OFFSET_RAD, DEFAULT_ALPHA_THRESHOLD_RAD, DEFAULT_SINGULAR_ALPHA_RAD,
                  TABLE_4_1_ALTITUDE_M, TABLE_4_1_GAMMA_RAD, TABLE_4_1_MACH, default_models,
                  law_at_state, zero_dynamics_equilibrium)
from .simulation import simulate_zero_dynamics


_S = StateIndex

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

    Parameters
    ----------
    t_s : array_like
        Times [s], ascending.
    alpha_rad : array_like
        Angle of attack [rad], the same length.
    alpha_eq_rad : float
        Equilibrium angle of attack [rad].
    upper_rad : float, optional
        Largest |alpha - alpha_eq| of the window [rad].
    settle_e_folds : float, optional
        E-folding times skipped at the start.

    Returns
    -------
    DivergenceFit
        Rate [1/s] of the log-linear fit (None with fewer than 8 usable samples), the
        two-exponential rate [1/s], the window [s], samples used, rms of the fit, and whether
        the window is settled.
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

    Parameters
    ----------
    model : TruthModel, optional
        The truth model (default: the calibrated one).
    trim_result : TrimResult, optional
        The trim (default: Table 4.1).

    Returns
    -------
    zero : float
        The largest positive real zero [1/s].
    zeros : numpy.ndarray
        All transmission zeros (M, gamma) [1/s], complex.

    Raises
    ------
    ValueError
        If there is no positive real zero.
    """
    from ...operating_points.linearize import linearize
    from ...operating_points.trim import trim
    from ...physics.truth_model import TruthModel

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
        law = law_at_state(cdm, atm, y, *opts)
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
    from ...physics.truth_model import TruthModel

    model = TruthModel()
    plant, cdm, tr, atm = default_models(model, None, None)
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
    law0 = law_at_state(cdm, atm, tr.state, False, "gamma", DEFAULT_SINGULAR_ALPHA_RAD)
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
