"""The least-squares fit of CDM coefficients to samples of forces and moments.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from ...state import N_MODES
from .model import CdmCoefficients, ZERO3
from .derivatives import CDM_KERNEL, compile_cdm_kernel
if TYPE_CHECKING:  # annotations only
    from .model import CdmVehicle


# ----------------------------------------------------------------------------------------
# Fitting
# ----------------------------------------------------------------------------------------
_SAMPLE_KEYS = ("qbar_Pa", "alpha_rad", "elevator_rad", "fuel_air_ratio", "eta_m",
                "lift_N_m", "drag_N_m", "thrust_N_m", "pitch_moment_N_m_m", "modal_force_m_s2")


def _lstsq(regressors: np.ndarray, target: np.ndarray):
    """Least squares with column scaling; returns (coefficients, rank)."""
    norms = np.linalg.norm(regressors, axis=0)
    norms[norms == 0.0] = 1.0
    sol, _, rank, _ = np.linalg.lstsq(regressors / norms, target, rcond=None)
    return sol / norms, int(rank)


def _stats(measured: np.ndarray, predicted: np.ndarray, n_params: int, rank: int) -> dict[str, float]:
    err = predicted - measured
    ss_res = float(np.sum(err * err))
    ss_tot = float(np.sum((measured - measured.mean()) ** 2))
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0.0 else (1.0 if ss_res == 0.0 else float("nan"))
    return {"r2": r2, "rms": math.sqrt(ss_res / measured.size), "max_abs": float(np.max(np.abs(err))),
            "n_samples": int(measured.size), "n_parameters": n_params, "rank": rank}


def fit_cdm(samples: Mapping[str, np.ndarray], vehicle: CdmVehicle,
            source: str = "fit_cdm") -> tuple[CdmCoefficients, dict[str, dict[str, float]]]:
    """Fit the CDM curve fits (Eq. 2.21--2.24, 2.15, 2.6) to force samples by linear least squares.

    Parameters
    ----------
    samples : mapping of str to ndarray
        Arrays with one row per sample (n rows):

        * ``qbar_Pa`` (n,) dynamic pressure [Pa], > 0
        * ``alpha_rad``, ``elevator_rad`` (n,) [rad]; ``fuel_air_ratio`` (n,) [-]
        * ``eta_m`` (n, 3) modal coordinates [m]
        * ``lift_N_m``, ``drag_N_m``, ``thrust_N_m`` (n,) [N/m]
        * ``pitch_moment_N_m_m`` (n,) [N m/m], about the c.g., including the thrust moment
        * ``modal_force_m_s2`` (n, 3) the N_i of Eq. 2.6 [m/s^2]

        For a rigid ``vehicle`` (``flexible=False``) ``eta_m`` and ``modal_force_m_s2`` may be
        omitted; the eta and modal-force coefficients are then 0.
    vehicle : CdmVehicle
        Supplies S and cbar (and ``flexible``).
    source : str, optional
        Stored in :attr:`CdmCoefficients.source`.

    Returns
    -------
    coefficients : CdmCoefficients
    report : dict
        For each of ``"lift"``, ``"drag"``, ``"thrust"``, ``"pitch_moment"`` and (flexible)
        ``"modal_force_1"``..``"modal_force_3"``: ``r2`` (coefficient of determination of the
        physical quantity), ``rms`` and ``max_abs`` error in physical units (N/m, N m/m,
        m/s^2), ``n_samples``, ``n_parameters`` and the numerical ``rank`` of the regressor
        matrix (below ``n_parameters`` means the samples do not excite every term; the
        minimum-norm solution is returned).

    Notes
    -----
    Each group is its own linear problem, with equal weight per sample on the
    *coefficient* (not the force):

    * ``C_L = L/(qbar S)`` on ``[a, de, 1, eta_1..3]`` (2.21)
    * ``C_D = D/(qbar S)`` on ``[a^2, a, de^2, de, 1, eta]`` (2.22)
    * ``C_T = T/(qbar S)`` on ``[a^3 phi, a^2 phi, a phi, phi, a^3, a^2, a, 1, eta]`` (2.24)
    * ``M_y/(qbar S cbar) = (z_T/cbar) C_T,sample + C_M`` on
      ``[C_T,sample, a^2, a, de, 1, eta]`` (2.15 with 2.23): z_T is fitted jointly with the
      C_M coefficients; it multiplies the *sampled* thrust coefficient, so the problem stays
      linear.
    * ``N_i/qbar`` on ``[a^2, a, de, 1, eta]`` (Fiorentini form, see CdmCoefficients).

    Columns are scaled to unit norm before :func:`numpy.linalg.lstsq` (SVD).
    """
    flex = vehicle.flexible
    need = [k for k in _SAMPLE_KEYS if flex or k not in ("eta_m", "modal_force_m_s2")]
    missing = [k for k in need if k not in samples]
    if missing:
        raise ValueError(f"samples lacks {missing}; required: {need}")
    qbar = np.asarray(samples["qbar_Pa"], dtype=float).reshape(-1)
    n = qbar.size
    if n == 0:
        raise ValueError("samples are empty")

    def col(key: str, width: int | None = None) -> np.ndarray:
        arr = np.asarray(samples[key], dtype=float)
        shape = (n,) if width is None else (n, width)
        if arr.shape != shape:
            raise ValueError(f"samples[{key!r}] has shape {arr.shape}; expected {shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"samples[{key!r}] contains non-finite values")
        return arr

    if not np.all(np.isfinite(qbar)) or np.any(qbar <= 0.0):
        raise ValueError("samples['qbar_Pa'] must be finite and > 0 everywhere")
    a = col("alpha_rad")
    de = col("elevator_rad")
    phi = col("fuel_air_ratio")
    lift, drag, thrust = col("lift_N_m"), col("drag_N_m"), col("thrust_N_m")
    moment = col("pitch_moment_N_m_m")
    s_ref = vehicle.reference_area_m2_m
    cbar = vehicle.mean_chord_m
    qs = qbar * s_ref
    one = np.ones(n)
    if flex:
        eta = col("eta_m", N_MODES)
        nforce = col("modal_force_m_s2", N_MODES)
        eta_cols = [eta[:, j] for j in range(N_MODES)]
    else:
        eta_cols = []
    ne = len(eta_cols)
    report: dict[str, dict[str, float]] = {}

    def fit(name, cols, target, scale):
        mat = np.column_stack(cols)
        sol, rank = _lstsq(mat, target)
        report[name] = _stats(target * scale, (mat @ sol) * scale, mat.shape[1], rank)
        return sol

    def eta_tuple(sol):
        return tuple(float(x) for x in sol[len(sol) - ne:]) if ne else ZERO3

    cl = fit("lift", [a, de, one] + eta_cols, lift / qs, qs)
    cd = fit("drag", [a * a, a, de * de, de, one] + eta_cols, drag / qs, qs)
    ct_sample = thrust / qs
    ct = fit("thrust", [a**3 * phi, a * a * phi, a * phi, phi, a**3, a * a, a, one] + eta_cols,
             ct_sample, qs)
    cm = fit("pitch_moment", [ct_sample, a * a, a, de, one] + eta_cols, moment / (qs * cbar),
             qs * cbar)
    kw: dict[str, Any] = dict(
        cl_alpha=cl[0], cl_de=cl[1], cl_0=cl[2], cl_eta=eta_tuple(cl),
        cd_alpha2=cd[0], cd_alpha=cd[1], cd_de2=cd[2], cd_de=cd[3], cd_0=cd[4], cd_eta=eta_tuple(cd),
        ct_alpha3_phi=ct[0], ct_alpha2_phi=ct[1], ct_alpha_phi=ct[2], ct_phi=ct[3],
        ct_alpha3=ct[4], ct_alpha2=ct[5], ct_alpha=ct[6], ct_0=ct[7], ct_eta=eta_tuple(ct),
        z_t_m=cm[0] * cbar, cm_alpha2=cm[1], cm_alpha=cm[2], cm_de=cm[3], cm_0=cm[4],
        cm_eta=eta_tuple(cm), source=source,
    )
    if flex:
        rows = []
        for i in range(N_MODES):
            rows.append(fit(f"modal_force_{i + 1}", [a * a, a, de, one] + eta_cols,
                            nforce[:, i] / qbar, qbar))
        kw.update(n_alpha2=tuple(r[0] for r in rows), n_alpha=tuple(r[1] for r in rows),
                  n_de=tuple(r[2] for r in rows), n_0=tuple(r[3] for r in rows),
                  n_eta=tuple(tuple(r[4:7]) for r in rows))
    return CdmCoefficients(**kw), report


def _init_kernel() -> None:
    from ...jit import JIT_ENABLED
    if JIT_ENABLED and not CDM_KERNEL:
        CDM_KERNEL.update(compile_cdm_kernel())


_init_kernel()
