"""The CDM trims of the thesis scenario and the driver-function fits of thesis Eq. 4.53--4.55.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.optimize import minimize_scalar

from ...design_model.cdm import CdmModel, CdmTrim, coefficient_groups, trim_cdm
from ...errors import TrimError
from .gains import (OPERATING_ALPHA_RANGE_RAD, S2_BOUNDS_RAD, SCENARIO_MACHS, TABLE_4_2_ALTITUDE_M,
                    TABLE_4_2_MACH)


# ----------------------------------------------------------------------------------------
# Trims
# ----------------------------------------------------------------------------------------
def trim_at_mach(cdm: CdmModel, mach: float, altitude_m: float, gamma_rad: float = 0.0) -> CdmTrim:
    """CDM trim at a Mach number (limits not enforced: the trim may lie outside Table 2.1).

    The CDM is a fit of the truth model and its trims move when it is refitted (one earlier fit
    trimmed the Table 4.2 condition at phi = 1.116, above the actuator range); the stability
    checks analyse the unsaturated law, which has an equilibrium there either way.

    Parameters
    ----------
    cdm : CdmModel
        The design model.
    mach : float
        Mach number [-].
    altitude_m : float
        Geometric altitude [m].
    gamma_rad : float, optional
        Flight-path angle [rad].

    Returns
    -------
    CdmTrim
        The trim.

    Raises
    ------
    TrimError
        If no trim is found (see :func:`trim_cdm`).
    """
    vs = cdm.atmosphere_state(altitude_m)[3]
    return trim_cdm(cdm, mach * vs, altitude_m, gamma_rad, enforce_limits=False)


def scenario_trims(cdm: CdmModel | None = None) -> dict[float, CdmTrim]:
    """CDM trims at the scenario Machs (:data:`SCENARIO_MACHS`) and 104,007 ft, keyed by Mach.

    Parameters
    ----------
    cdm : CdmModel, optional
        The design model (default: :func:`default_cdm`).

    Returns
    -------
    dict of float to CdmTrim
        The trims by Mach.
    """
    cdm = cdm or default_cdm()
    return {m: trim_at_mach(cdm, m, TABLE_4_2_ALTITUDE_M) for m in SCENARIO_MACHS}


def default_cdm() -> CdmModel:
    """The fitted CDM (:func:`~hsv_components.design_model.cdm_fit.fitted_cdm_model`): the default design model."""
    from ...design_model.cdm_fit import fitted_cdm_model
    return fitted_cdm_model()


# ----------------------------------------------------------------------------------------
# Driver-function fits (Eq. 4.53--4.55)
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DriverFits:
    """Fits of the coefficient driver functions, thesis Eq. 4.53--4.55 (4.55 corrected).

    ``t0 cos a - d0 ~ s1 cos(a/s2) + s3``, ``t1 ~ p4 a + p5``, ``t0 sin a + l0 ~ p6 a + p7``
    (all dimensionless, alpha in rad, s2 in rad), made over ``alpha_range_rad`` at the modal
    coordinates ``eta_m`` [m].  In the CDM the driver functions depend on alpha and eta only
    (Mach and altitude enter through qbar in the prefactor ``k``).  ``stats`` holds, per fitted
    function (``"d0_driver"``, ``"t1"``, ``"n0_driver"``): ``rms``, ``max_abs`` (errors of the
    fit) and ``range`` (peak-to-peak of the function over the range), plus
    ``"d0_small_angle"``: the error of what 4.62--4.71 actually use for D0(alpha_r), the
    constant ``s1 + s3`` (``cos(a/s2) ~ 1``).
    """

    s1: float
    s2: float
    s3: float
    p4: float
    p5: float
    p6: float
    p7: float
    alpha_range_rad: tuple[float, float]
    eta_m: tuple[float, float, float]
    s2_bounds_rad: tuple[float, float]
    s2_at_bound: bool
    stats: dict = field(default_factory=dict, compare=False)
    #: the printed (uncorrected) 4.55, fit of t0 sin a - l0: (p6, p7), for comparison only
    printed_4_55: tuple[float, float] = (math.nan, math.nan)


def _driver_samples(cdm: CdmModel, alphas: np.ndarray, eta):
    rows = np.array([coefficient_groups(cdm.coefficients, float(a), eta) for a in alphas])
    l0, _, d0, _, _, _, _, t0, t1 = rows.T
    return t0 * np.cos(alphas) - d0, t1, t0 * np.sin(alphas) + l0, t0 * np.sin(alphas) - l0


def _fit_eta(cdm: CdmModel) -> tuple[float, float, float]:
    if not cdm.vehicle.flexible:
        return (0.0, 0.0, 0.0)
    try:
        tr = trim_at_mach(cdm, TABLE_4_2_MACH, TABLE_4_2_ALTITUDE_M)
        return tuple(float(e) for e in tr.eta_m)
    except TrimError:
        return (0.0, 0.0, 0.0)


def fit_driver_functions(cdm: CdmModel | None = None,
                         alpha_range_rad: tuple[float, float] = OPERATING_ALPHA_RANGE_RAD,
                         eta_m: Sequence[float] | None = None,
                         s2_bounds_rad: tuple[float, float] = S2_BOUNDS_RAD,
                         n_points: int = 501) -> DriverFits:
    """Least-squares fits 4.53--4.55 of the CDM driver functions over an alpha range.

    Parameters
    ----------
    cdm : CdmModel, optional
        Default :func:`hsv_components.design_model.cdm_fit.fitted_cdm_model`.
    alpha_range_rad : (lo, hi)
        Fit range [rad]; default :data:`OPERATING_ALPHA_RANGE_RAD` (-1 .. 4 deg).
    eta_m : 3 floats, optional
        Modal coordinates at which t0, d0, l0 are evaluated [m].  Default: the static
        deflections of the CDM trim at the Table 4.2 condition (zeros for a rigid CDM).  With
        ``ImcController(eta_correction=True)`` the law shifts the fits by the exact (affine) eta
        terms, so this choice matters only for the uncorrected law.
    s2_bounds_rad : (lo, hi)
        Bounds of s2 (see :data:`S2_BOUNDS_RAD`).
    n_points : int
        Uniform samples over the range.

    Notes
    -----
    4.53 is separable: for fixed ``s2`` the best ``s1, s3`` are linear least squares; ``s2`` is
    found by a bounded scalar minimisation of that residual (variable projection).  4.54 and
    4.55 are straight-line least squares.
    """
    cdm = cdm or default_cdm()
    lo, hi = float(alpha_range_rad[0]), float(alpha_range_rad[1])
    if not lo < hi:
        raise ValueError(f"alpha_range_rad={alpha_range_rad!r} is not allowed: needs lo < hi")
    b_lo, b_hi = float(s2_bounds_rad[0]), float(s2_bounds_rad[1])
    if not 0.0 < b_lo < b_hi:
        raise ValueError(f"s2_bounds_rad={s2_bounds_rad!r} is not allowed: needs 0 < lo < hi")
    eta = _fit_eta(cdm) if eta_m is None else tuple(float(e) for e in eta_m)
    a = np.linspace(lo, hi, int(n_points))
    d0f, t1f, n0f, n0_printed = _driver_samples(cdm, a, eta)

    def projected(s2: float):
        x = np.column_stack((np.cos(a / s2), np.ones_like(a)))
        sol = np.linalg.lstsq(x, d0f, rcond=None)[0]
        r = x @ sol - d0f
        return float(r @ r), sol

    res = minimize_scalar(lambda s: projected(s)[0], bounds=(b_lo, b_hi), method="bounded",
                          options={"xatol": 1e-12 * b_hi, "maxiter": 500})
    s2 = float(res.x)
    # the bounded search stops just inside a bound; compare with the bounds themselves
    for cand in (b_lo, b_hi):
        if projected(cand)[0] <= projected(s2)[0]:
            s2 = cand
    s1, s3 = (float(v) for v in projected(s2)[1])
    at_bound = (s2 - b_lo) < 1e-6 * b_hi or (b_hi - s2) < 1e-6 * b_hi
    p4, p5 = (float(v) for v in np.polyfit(a, t1f, 1))
    p6, p7 = (float(v) for v in np.polyfit(a, n0f, 1))
    q6, q7 = (float(v) for v in np.polyfit(a, n0_printed, 1))

    def st(err, f):
        return {"rms": float(np.sqrt(np.mean(err * err))), "max_abs": float(np.max(np.abs(err))),
                "range": float(np.ptp(f))}

    stats = {
        "d0_driver": st(s1 * np.cos(a / s2) + s3 - d0f, d0f),
        "t1": st(p4 * a + p5 - t1f, t1f),
        "n0_driver": st(p6 * a + p7 - n0f, n0f),
        "d0_small_angle": st((s1 + s3) - d0f, d0f),
    }
    return DriverFits(s1, s2, s3, p4, p5, p6, p7, (lo, hi), eta, (b_lo, b_hi), bool(at_bound),
                      stats, (q6, q7))
