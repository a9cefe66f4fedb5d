"""Calibration of the uncertain truth-model parameters to the thesis's trims (issue 2).

The exact Bolender--Doman geometry is not public, so a small documented set of
parameters (:data:`~hsv_components.physics.params.CALIBRATION_RANGES`: combustion efficiency,
internal nozzle area ratio, elevator chord, c.g. station, skin-friction factor) is fitted,
inside physically plausible ranges, so that the truth model reproduces

* thesis Tables 3.1/4.2 -- M 8.89, h 104,007 ft, gamma 0: alpha 2.0397 deg,
  delta_e 10.64 deg, phi 0.7483 (targets |d alpha| <= 0.4 deg, |d delta_e| <= 1 deg,
  |d phi| <= 0.05);
* thesis Table 4.1 -- M 10.75, h 98,859 ft, gamma 0: alpha 0.3153 deg (aim |d alpha|
  <= 0.5 deg; a reported comparison, the thesis calls its trims inexact).

The objective is the sum of squares of (model - target)/tolerance, with the Table 4.1
term weighted by :data:`TABLE_4_1_WEIGHT`.  Reproduce with ``hsv-cosim calibrate --write``
(or ``python -m orchestration.tools.calibrate --write``); the result goes to
``hsv_components/data/calibration.json`` and :func:`~hsv_components.physics.params.default_parameters`
applies it.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from scipy.optimize import least_squares

from ..errors import HsvError
from ..physics.params import (CALIBRATION_FILE, CALIBRATION_RANGES, VehicleParameters,
                              nominal_parameters)
from .trim import TrimResult, trim
from ..physics.truth_model import TruthModel
from ..thesis import NOMINAL_ALTITUDE_M, NOMINAL_MACH
from ..units import DEG, FT


@dataclass(frozen=True)
class TrimTarget:
    """One thesis trim the calibration fits to: its flight condition and the published alpha,
    elevator and fuel-to-air ratio (None: not fitted).
    """
    name: str
    mach: float
    altitude_m: float
    alpha_rad: float | None
    elevator_rad: float | None
    fuel_air_ratio: float | None
    tolerance: tuple[float, float, float]  # alpha [rad], elevator [rad], phi
    weight: float = 1.0


TABLE_4_1_WEIGHT = 0.25
#: The thrust-moment coupling: at the Table 4.2 trim the effective moment arm of a throttle
#: change, (dM_y/dphi)/(dT/dphi), is fitted to the Parker et al. CDM's z_T = 8.36 ft
#: (J. Guid. Control Dyn. 30(3), 2007), with a tolerance of 4 ft.  It makes more throttle pitch the
#: nose up, as the thesis describes (Section 4.4); without it the plume lift on the aftbody
#: can reverse the sign.
THRUST_ARM_TARGET_M = 8.36 * FT
THRUST_ARM_TOLERANCE_M = 4.0 * FT
#: Full throttle must not choke the combustor where the thesis's scenario flies it (phi at
#: its upper limit from the Table 4.2 state, Section 4.4): Tt3/Tt* at phi = 1.1 at the
#: Table 4.2 trim is kept at or below this margin (a one-sided penalty, 0.01 per unit).
CHOKING_MARGIN = 0.95
#: Weight of the prior that pulls each parameter towards its nominal value, per
#: (value - nominal)/(plausible range width).  Four targets do not determine six
#: parameters; without it the optimum drifts along a valley to the range bounds.
PRIOR_WEIGHT = 0.3
TARGETS = (
    TrimTarget("thesis Tables 3.1/4.2", NOMINAL_MACH, NOMINAL_ALTITUDE_M, 2.0397 * DEG, 10.64 * DEG, 0.7483,
               (0.4 * DEG, 1.0 * DEG, 0.05)),
    TrimTarget("thesis Table 4.1", 10.75, 98_859.0 * FT, 0.3153 * DEG, None, None,
               (0.5 * DEG, 1.0 * DEG, 0.05), weight=TABLE_4_1_WEIGHT),
)
NAMES = tuple(CALIBRATION_RANGES)


def _params(base: VehicleParameters, values) -> VehicleParameters:
    return base.replace(label="calibration-trial", **{n: float(v) for n, v in zip(NAMES, values)})


def target_residuals(params: VehicleParameters, guesses: dict | None = None) -> tuple[np.ndarray, list]:
    """Scaled residuals (model - target)/tolerance of every target, and the trims.

    Parameters
    ----------
    params : VehicleParameters
        The candidate parameter record.
    guesses : dict, optional
        Starting trims by target name (:class:`TrimResult`); when given, it is updated in
        place with the new trims (warm starts for the next call).

    Returns
    -------
    residuals : numpy.ndarray
        Weighted (model - target)/tolerance of each alpha, elevator and fuel-air ratio target
        that is set, then the thrust moment arm residual and the full-throttle choking penalty
        (max(0, Tt3/Tt* - margin)/0.01) [-].
    trims : list of TrimResult
        The trims, in the order of :data:`TARGETS`.

    Raises
    ------
    TrimError
        If a target condition does not trim.
    """
    model = TruthModel(params)
    res, trims = [], []
    for tgt in TARGETS:
        g = guesses.get(tgt.name) if guesses else None
        tr = trim(model, mach=tgt.mach, altitude_m=tgt.altitude_m, guess=g)
        trims.append(tr)
        if guesses is not None:
            guesses[tgt.name] = tr
        w = tgt.weight
        if tgt.alpha_rad is not None:
            res.append(w * (tr.alpha_rad - tgt.alpha_rad) / tgt.tolerance[0])
        if tgt.elevator_rad is not None:
            res.append(w * (tr.elevator_rad - tgt.elevator_rad) / tgt.tolerance[1])
        if tgt.fuel_air_ratio is not None:
            res.append(w * (tr.fuel_air_ratio - tgt.fuel_air_ratio) / tgt.tolerance[2])
    res.append((effective_thrust_arm_m(model, trims[0]) - THRUST_ARM_TARGET_M) / THRUST_ARM_TOLERANCE_M)
    res.append(max(0.0, full_throttle_choking_ratio(model, trims[0]) - CHOKING_MARGIN) / 0.01)
    return np.array(res), trims


def full_throttle_choking_ratio(model: TruthModel, tr: TrimResult) -> float:
    """Tt3/Tt* of the combustor at the trim state with phi at its upper limit (> 1: choked).

    Parameters
    ----------
    model : TruthModel
        The truth model.
    tr : TrimResult
        The trim whose state and elevator are used.

    Returns
    -------
    float
        Tt3/Tt* [-] at the upper fuel-air limit (the error's value when it chokes).
    """
    from ..errors import ThermalChokingError
    phi_max = model.params.fuel_air_ratio_range[1]
    try:
        return model.loads(tr.state, (tr.input[0], phi_max)).choking_ratio
    except ThermalChokingError as exc:
        return float(exc.value)


def effective_thrust_arm_m(model: TruthModel, tr: TrimResult, dphi: float = 0.01) -> float:
    """(dM_y/dphi)/(dT/dphi) at a trim [m], central difference in phi; > 0 is nose up.

    Parameters
    ----------
    model : TruthModel
        The truth model.
    tr : TrimResult
        The trim (state and inputs) to differentiate at.
    dphi : float, optional
        Half-width of the central difference in the fuel-air ratio [-].

    Returns
    -------
    float
        Effective thrust moment arm [m].
    """
    de, phi = tr.input
    hi = model.loads(tr.state, (de, phi + dphi))
    lo = model.loads(tr.state, (de, phi - dphi))
    return (hi.pitch_moment_N_m_m - lo.pitch_moment_N_m_m) / (hi.thrust_N_m - lo.thrust_N_m)


def calibrate(base: VehicleParameters | None = None, start: dict | None = None,
              max_nfev: int = 200, progress: Callable[[str], None] | None = None) -> dict:
    """Fit :data:`~hsv_components.physics.params.CALIBRATION_RANGES` parameters to :data:`TARGETS`.

    Parameters
    ----------
    base : VehicleParameters, optional
        The parameters the fit starts from and keeps outside its names (default: the nominal
        ones).
    start : dict, optional
        Start values of some fitted parameters (name -> value).
    max_nfev : int
        Most evaluations of the least-squares solve.
    progress : callable, optional
        Called with one line of text per trial (the tried values and residuals, or why the
        trial failed); None: silent.

    Returns
    -------
    dict
        JSON-able: ``parameters`` (the calibrated values), ``ranges``, ``targets`` (model
        value, target and error of each), ``cost`` and bookkeeping.
    """
    base = base or nominal_parameters()
    lo = np.array([CALIBRATION_RANGES[n][0] for n in NAMES])
    hi = np.array([CALIBRATION_RANGES[n][1] for n in NAMES])
    x0 = np.array([(start or {}).get(n, getattr(base, n)) for n in NAMES], dtype=float)
    x0 = np.clip(x0, lo + 1e-6 * (hi - lo), hi - 1e-6 * (hi - lo))
    guesses: dict = {}
    t0 = time.perf_counter()

    nominal = np.array([getattr(base, n) for n in NAMES], dtype=float)

    def fun(v):
        prior = PRIOR_WEIGHT * (v - nominal) / (hi - lo)
        try:
            r, _ = target_residuals(_params(base, v), guesses)
        except HsvError as exc:
            if progress is not None:
                progress(f"  trial {dict(zip(NAMES, v))} failed: {exc}")
            return np.concatenate((np.full(6, 50.0), prior))
        if progress is not None:
            progress(f"  {np.round(v, 5)} -> {np.round(r, 4)}")
        return np.concatenate((r, prior))

    sol = least_squares(fun, x0, bounds=(lo, hi), x_scale=(hi - lo) * 0.1, diff_step=1e-4,
                        max_nfev=max_nfev, xtol=1e-10, ftol=1e-10)
    params = _params(base, sol.x)
    r, trims = target_residuals(params)
    return report(params, trims, cost=float(0.5 * np.dot(r, r)), nfev=int(sol.nfev),
                  prior_weight=PRIOR_WEIGHT, nominal={n: float(v) for n, v in zip(NAMES, nominal)},
                  wall_time_s=time.perf_counter() - t0)


def report(params: VehicleParameters, trims: list[TrimResult], **extra) -> dict:
    """The calibration record written to ``calibration.json``.

    Parameters
    ----------
    params : VehicleParameters
        The calibrated parameter record.
    trims : list of TrimResult
        The trims of the targets, in the order of :data:`TARGETS` (the first one is the Table
        4.2 condition, used for the thrust arm and the choking ratio).
    **extra
        Further entries copied into the record.

    Returns
    -------
    dict
        ``parameters``, ``ranges``, ``targets`` (model against target, angles in deg, altitude
        in ft) and ``table_4_1_weight``, plus ``extra``.
    """
    targets = []
    for tgt, tr in zip(TARGETS, trims):
        row = {"name": tgt.name, "mach": tgt.mach, "altitude_ft": tgt.altitude_m / FT}
        for key, val, tv, tol, unit in (
                ("alpha_deg", tr.alpha_rad / DEG, tgt.alpha_rad, tgt.tolerance[0], DEG),
                ("elevator_deg", tr.elevator_rad / DEG, tgt.elevator_rad, tgt.tolerance[1], DEG),
                ("fuel_air_ratio", tr.fuel_air_ratio, tgt.fuel_air_ratio, tgt.tolerance[2], 1.0)):
            row[key] = {"model": val}
            if tv is not None:
                row[key].update(target=tv / unit, error=val - tv / unit, tolerance=tol / unit)
        row["eta_m"] = list(tr.eta_m)
        targets.append(row)
    model = TruthModel(params)
    arm = effective_thrust_arm_m(model, trims[0])
    targets.append({"name": "thrust moment arm at Table 4.2 (Parker z_T)", "model_ft": arm / FT,
                    "target_ft": THRUST_ARM_TARGET_M / FT, "tolerance_ft": THRUST_ARM_TOLERANCE_M / FT})
    targets.append({"name": "full-throttle choking ratio Tt3/Tt* at Table 4.2",
                    "model": full_throttle_choking_ratio(model, trims[0]), "limit": CHOKING_MARGIN})
    out = {
        "parameters": {n: getattr(params, n) for n in NAMES},
        "ranges": {n: {"lower": CALIBRATION_RANGES[n][0], "upper": CALIBRATION_RANGES[n][1],
                       "why": CALIBRATION_RANGES[n][2]} for n in NAMES},
        "targets": targets,
        "table_4_1_weight": TABLE_4_1_WEIGHT,
    }
    out.update(extra)
    return out


def calibration_path() -> Path:
    """The path of the shipped calibration, ``hsv_components/data/calibration.json``."""
    return Path(__file__).resolve().parents[1] / "data" / CALIBRATION_FILE
