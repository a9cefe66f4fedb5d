"""Checks of single steps of the thesis's algebra and the report that collects the analysis.
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from ...design_model.cdm import (CdmModel, coefficient_groups, compact_coefficients,
                                compact_derivatives)
from ...control.imc import (DEFAULT_GAINS, TABLE_4_3, ImcController, ImcGains,
                            closed_loop_eigenvalues)
from .region import (ClosedLoop, FLAG_PHI_HIGH, FLAG_PHI_LOW, FLAG_PHI_SATURATED, OperatingRegion,
                     REGION, default_cdm, driver_fits_for, scenario_trims_for)
from .bounds import MATRIX_POLICIES, bounding_constants, value_stats
from .gains import check_gains, gain_search, local_gain_search
from .vdot import local_vdot_matrix, vdot_grid, vdot_trajectories


# ----------------------------------------------------------------------------------------
# Checks of single steps of the thesis's algebra
# ----------------------------------------------------------------------------------------
def algebra_checks(gains: Sequence[float] = DEFAULT_GAINS, variant: str = "thesis", *,
                   cdm: CdmModel | None = None, region: OperatingRegion = REGION,
                   n_samples: int = 2000, seed: int = 12,
                   controller_options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Numerical checks of individual steps of Section 4.5 over a sample of D.

    Parameters
    ----------
    gains, variant, cdm, region, n_samples, seed, controller_options
        As for :func:`bounding_constants`.

    Returns
    -------
    dict
        * ``manifold_identities``: the residuals of the identities the decomposition assumes --
          ``M_dot_rho + K1 (M - M_r)`` (4.88), ``gamma_dot_rho + K2 (gamma - gamma_r)`` (4.98),
          ``alpha_dot_rho + K3 (alpha - alpha_r)`` (4.108), ``Q_dot + K4 (Q - Q_r)`` (4.152),
          with ``X_rho`` the rate at alpha = alpha_r, delta_e = delta_e_zeta (same phi);
          max |.| over D, over the phi-unsaturated samples, and the fraction of D where phi is
          saturated (there the first two identities fail by design of the saturated step 1);
        * ``eq_4_124_minus_8K2``: ``-M K2 e_g <= -8 K2 e_g`` fails for e_g < 0; the largest
          violation over D;
        * ``eq_4_121_dropped_term``: range of ``c4 sin(gamma)`` (a term of z1 without a constant);
        * ``throttle_against_mach_error``: of the samples with |M - M_r| > 0.01, the fraction
          where step 1 saturates phi at the bound that drives M *away* from M_r (upper bound
          with M > M_r or lower bound with M < M_r).  With the "thesis" variant this happens
          where the denominator of 4.70 has changed sign (alpha_r of 4.70 then clamps and the
          t1 fit of 4.71 changes sign);
        * ``alpha_ref_denominator``: the true denominator of 4.70, ``z1 - k s1 + k p6`` (fits,
          corrected signs) over D, against the thesis's bound form
          ``(-K1 + b11 + b12 + b13 + b18)(M - M_r)``, which vanishes at M = M_r; the fraction of
          D where the true one changes sign relative to its value at M = M_r (4.70 singular);
        * ``partials``: the controller's true partial derivatives over D (central differences):
          d alpha_r/dM, d alpha_r/d gamma, d Q_r/d alpha (thesis 4.156: -K3), d Q_r/dM,
          d Q_r/d gamma.
    """
    loop = ClosedLoop(gains, variant, cdm, region=region, controller_options=controller_options)
    k1, k2, k3, k4 = loop.gains
    c = loop.cdm
    h, eta = loop.altitude_m, loop.eta
    fits = loop.fits
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(int(n_samples)):
        m, mr = rng.uniform(*region.mach), rng.uniform(*region.mach_ref)
        g = rng.uniform(*region.gamma_rad)
        a = rng.uniform(*region.alpha_rad)
        q = rng.uniform(*region.q_rad_s)
        x = np.array([m, g, a, q])
        s = loop.evaluate(x, mr)
        md_r, gd_r, _, _ = compact_derivatives(c, m, g, s.alpha_ref, q, h, s.delta_e_zeta, s.phi,
                                               eta)
        # alpha_dot with Q = Q_r (delta_e -> delta_e_psi), the "alpha_dot_rho" of 4.106
        _, _, ad_r, _ = compact_derivatives(c, m, g, a, s.q_ref, h, s.delta_e_psi, s.phi, eta)
        cc = compact_coefficients(c, m, h, a, eta)
        k = cc[1] / coefficient_groups(c.coefficients, a, eta)[8]  # qbar S/(m v_s)
        z1 = -k1 * (m - mr) - k * fits.s3 + cc[2] * s.delta_e_zeta + cc[3] * s.delta_e_zeta**2 \
            + cc[4] * math.sin(g)
        den = z1 - k * fits.s1 + k * fits.p6
        z1_0 = z1 + k1 * (m - mr)  # the same at M = M_r (de_zeta held)
        den_0 = z1_0 - k * fits.s1 + k * fits.p6
        # partial derivatives of the controller's references (central differences)
        part = []
        for j, hj in ((0, 1e-5), (1, 1e-6), (2, 1e-6)):
            dx = np.zeros(4)
            dx[j] = hj
            sp, sm = loop.evaluate(x + dx, mr), loop.evaluate(x - dx, mr)
            part.append(((sp.alpha_ref - sm.alpha_ref) / (2 * hj),
                         (sp.q_ref - sm.q_ref) / (2 * hj)))
        rows.append((m - mr, g, a - s.alpha_ref, q - s.q_ref,
                     md_r + k1 * (m - mr), gd_r + k2 * (g - loop.gamma_ref),
                     ad_r + k3 * (a - s.alpha_ref), s.rates[3] + k4 * (q - s.q_ref),
                     (s.flags & FLAG_PHI_SATURATED) != 0, cc[4] * math.sin(g), den, den_0,
                     part[0][0], part[1][0], part[2][0], part[0][1], part[1][1], part[2][1],
                     (m - 8.0) * k2 * (g - loop.gamma_ref),
                     float((s.flags & FLAG_PHI_HIGH) != 0) - float((s.flags & FLAG_PHI_LOW) != 0)))
    r = np.array(rows, dtype=float)
    sat = r[:, 8] != 0.0
    uns = ~sat

    def mx(col, sel=None):
        v = r[:, col] if sel is None else r[sel, col]
        return float(np.max(np.abs(v))) if v.size else None

    viol = np.where(r[:, 1] < 0.0, -r[:, 18], 0.0)  # (-M K2 e) - (-8 K2 e) = -(M - 8) K2 e > 0
    big = np.abs(r[:, 0]) > 0.01
    against = big & (((r[:, 0] > 0.0) & (r[:, 19] > 0.0)) | ((r[:, 0] < 0.0) & (r[:, 19] < 0.0)))
    den, den0 = r[:, 10], r[:, 11]
    return {
        "gains": list(loop.gains), "variant": variant, "n": int(r.shape[0]),
        "manifold_identities": {
            "fraction_phi_saturated": float(np.mean(sat)),
            "M_dot_rho_plus_K1_eM": {"max_abs": mx(4), "max_abs_unsaturated": mx(4, uns)},
            "gamma_dot_rho_plus_K2_eg": {"max_abs": mx(5), "max_abs_unsaturated": mx(5, uns)},
            "alpha_dot_rho_plus_K3_ea": {"max_abs": mx(6), "max_abs_unsaturated": mx(6, uns)},
            "Q_dot_plus_K4_eQ": {"max_abs": mx(7), "max_abs_unsaturated": mx(7, uns)},
        },
        "eq_4_124_minus_8K2": {"fraction_violated": float(np.mean(viol > 0.0)),
                               "max_violation": float(np.max(viol))},
        "eq_4_121_dropped_term": value_stats(r[:, 9]),
        "throttle_against_mach_error": {
            "fraction": float(np.mean(against[big])) if big.any() else 0.0,
            "n_samples_abs_mach_error_above_0_01": int(big.sum())},
        "alpha_ref_denominator": {"true": value_stats(den), "at_mach_equals_ref": value_stats(den0),
                                  "fraction_sign_differs_from_mach_equals_ref":
                                      float(np.mean(np.sign(den) != np.sign(den0)))},
        "partials": {"d_alpha_ref_d_mach": value_stats(r[:, 12]),
                     "d_alpha_ref_d_gamma": value_stats(r[:, 13]),
                     "d_alpha_ref_d_alpha": value_stats(r[:, 14]), "d_q_ref_d_mach": value_stats(r[:, 15]),
                     "d_q_ref_d_gamma": value_stats(r[:, 16]), "d_q_ref_d_alpha": value_stats(r[:, 17]),
                     "thesis_4_156_d_q_ref_d_alpha": -k3},
    }


# ----------------------------------------------------------------------------------------
# Report
# ----------------------------------------------------------------------------------------
def _linear_eigs(gains, variant, cdm) -> dict[str, Any]:
    out = {}
    for mach, tr in scenario_trims_for(cdm).items():
        ctl = ImcController(cdm, gains=gains, variant=variant, fits=driver_fits_for(cdm))
        ev = closed_loop_eigenvalues(ctl, cdm, tr)
        out[f"{mach:g}"] = {"max_real_part": float(ev[0].real),
                            "dominant": [float(ev[0].real), float(ev[0].imag)]}
    return {"per_mach": out,
            "stable_everywhere": all(v["max_real_part"] < 0.0 for v in out.values())}


def lyapunov_report(gains: Sequence[float] = DEFAULT_GAINS, variant: str = "thesis", *,
                    cdm: CdmModel | None = None, region: OperatingRegion = REGION,
                    n_samples: int = 6000, seed: int = 4590, grid_points: int = 5,
                    trajectories: bool = True, search: bool = True, actuators: str = "ideal",
                    n_region_trajectories: int = 4) -> dict[str, Any]:
    """Every number of this check for one gain set and controller variant.

    Parameters
    ----------
    gains : 4 floats
        (K1, K2, K3, K4) [1/s]; e.g. :data:`~hsv_components.control.imc.DEFAULT_GAINS` or
        :data:`~hsv_components.control.imc.TABLE_4_3`.
    variant : {"thesis", "exact"}
    cdm : CdmModel, optional
    region : OperatingRegion
    n_samples, seed : int
        Sample of :func:`bounding_constants`.
    grid_points : int
        Points per axis of :func:`vdot_grid`.
    trajectories : bool
        Run :func:`vdot_trajectories`.
    search : bool
        Run :func:`gain_search` (both policies; the best set re-checked with its own b's) and
        :func:`local_gain_search`.
    actuators : {"ideal", "first_order"}
        Of the trajectories.
    n_region_trajectories : int

    Returns
    -------
    dict
        ``region``, ``gains``, ``variant``, ``constants`` (:func:`bounding_constants`),
        ``bound_matrix`` (:func:`check_gains`), ``bound_matrix_other`` (the same for the other
        gain set of {defaults, Table 4.3}, with its own b's), ``gain_search``,
        ``local_gain_search``, ``algebra``
        (:func:`algebra_checks`), ``local_vdot`` (per scenario Mach, :func:`local_vdot_matrix`),
        ``vdot_grid``, ``vdot_trajectories``, ``linear`` (closed-loop eigenvalues with
        first-order actuators at the scenario trims).
    """
    cdm = cdm if cdm is not None else default_cdm()
    g = ImcGains(*(float(v) for v in gains))
    consts = bounding_constants(g, variant, cdm=cdm, region=region, n_samples=n_samples, seed=seed)
    other = TABLE_4_3 if tuple(g) != tuple(TABLE_4_3) else DEFAULT_GAINS
    consts_other = bounding_constants(other, variant, cdm=cdm, region=region, n_samples=n_samples,
                                      seed=seed)
    rep: dict[str, Any] = {
        "region": region.to_dict(), "gains": list(g), "variant": variant,
        "constants": consts,
        "bound_matrix": check_gains(g, consts, cdm=cdm),
        "bound_matrix_other": check_gains(other, consts_other, cdm=cdm),
        "algebra": algebra_checks(g, variant, cdm=cdm, region=region),
        "local_vdot": {f"{m:g}": local_vdot_matrix(g, variant, m, cdm=cdm, region=region)
                       for m in scenario_trims_for(cdm)},
        "vdot_grid": vdot_grid(g, variant, cdm=cdm, region=region, n_per_axis=grid_points,
                               constants=consts),
        "linear": _linear_eigs(g, variant, cdm),
    }
    if search:
        gs = {p: gain_search(consts, policy=p, cdm=cdm) for p in MATRIX_POLICIES}
        best = gs["zero"]["best"]
        if best is not None:
            own = bounding_constants(best["gains"], variant, cdm=cdm, region=region,
                                     n_samples=n_samples, seed=seed)
            gs["zero"]["best_recheck_with_own_constants"] = check_gains(best["gains"], own, cdm=cdm,
                                                                         linear=False)
        rep["gain_search"] = gs
        rep["local_gain_search"] = local_gain_search(variant=variant, cdm=cdm)
    if trajectories:
        rep["vdot_trajectories"] = vdot_trajectories(g, variant, cdm=cdm, region=region,
                                                     actuators=actuators,
                                                     n_region=n_region_trajectories)
    return rep
