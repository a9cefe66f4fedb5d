"""The control design model fitted to the truth model, and its validation (thesis Sections 2.2--2.3).

* :func:`sample_truth_model` -- truth-model forces, moment and modal forces on a seeded
  Latin-hypercube sample of the Table 2.2 envelope (M, h, alpha) x the Table 2.1 inputs
  (delta_e, phi) x the bending coordinates seen in flight.
* :func:`fit_truth_model_cdm` -- least squares of the curve-fit forms 2.21--2.24 (flexible terms
  included), the thrust moment arm z_T and the Fiorentini modal forces, through
  :func:`hsv_components.design_model.cdm.fit_cdm`; the result (coefficients and per-quantity fit quality)
  is stored in ``hsv_components/data/cdm_coefficients.json`` and loaded by
  :func:`fitted_cdm_model`.
* :func:`validate` -- thesis Table 2.4: 99 truth-model trims spanning the envelope (11 per
  Mach number at 9 Mach numbers), the average state derivatives of the truth model and of
  the CDM at those trims.  The trims span the *trimmable* band of each Mach, 85,000 ft to
  about 111,000--112,500 ft, not the 135,000 ft of Table 2.2: above it phi would pass 1.1
  (or the combustor choke, at M 8); the result and the printout state the band and the limit
  (:mod:`hsv_components.operating_points.envelope`, ``docs/truth_model.md``, "The trimmable envelope").

Reference geometry: S = 17 ft^2/ft and cbar = 17 ft, the reference values of the Parker et al.
CDM (J. Guid. Control Dyn. 30(3), 2007); they only scale the coefficients.
"""
from __future__ import annotations

import json
import time
from importlib import resources
from pathlib import Path

import numpy as np

from .cdm import CdmCoefficients, CdmModel, CdmVehicle, cdm_derivatives, fit_cdm
from ..errors import OutOfDomainError, TrimError
from ..physics.params import VehicleParameters, default_parameters
from ..state import N_STATES, StateIndex
from ..operating_points.trim import trim
from ..physics.truth_model import TruthModel
from ..units import DEG, FT, FT2_PER_FT

_S = StateIndex
CDM_FILE = "cdm_coefficients.json"
REFERENCE_AREA_M2_M = 17.0 * FT2_PER_FT
MEAN_CHORD_M = 17.0 * FT
#: ranges of the bending coordinates in the fit sample [m] (about 3x the trim deflections)
ETA_SAMPLE_RANGE_M = ((-0.05, 0.25), (-0.03, 0.03), (-0.01, 0.01))
DEFAULT_SAMPLES = 6000
DEFAULT_SEED = 20261213


def cdm_vehicle(p: VehicleParameters) -> CdmVehicle:
    """The CDM vehicle record matching a truth-model parameter record (with its dispersed mass
    and pitch inertia: ``mass_multiplier``, ``pitch_inertia_multiplier``).

    Parameters
    ----------
    p : VehicleParameters
        The truth-model parameter record.

    Returns
    -------
    CdmVehicle
        Mass [kg/m], pitch inertia [kg m^2/m], reference area [m^2/m] and chord [m], gravity
        [m/s^2], earth radius [m] (None without curvature), atmosphere, modal frequencies
        [rad/s] and damping ratios, flexibility.
    """
    return CdmVehicle(mass_kg_m=p.dispersed_mass_kg_m, pitch_inertia_kg_m2_m=p.pitch_inertia_kg_m2_m,
                      reference_area_m2_m=REFERENCE_AREA_M2_M, mean_chord_m=MEAN_CHORD_M,
                      gravity_m_s2=p.gravity_m_s2,
                      earth_radius_m=p.earth_radius_m if p.earth_curvature else None,
                      atmosphere=p.atmosphere, omega_rad_s=tuple(p.mode_frequencies_rad_s),
                      zeta=tuple(p.mode_damping_ratios), flexible=p.flexible)


#: half-widths of the near-trim sample around each anchor trim: Mach, altitude [m], alpha [rad],
#: delta_e [rad], phi, eta [m]
NEAR_TRIM_HALF_WIDTH = (0.3, 2000.0 * FT, 1.5 * DEG, 3.0 * DEG, 0.15, 0.02, 0.005, 0.002)
NEAR_TRIM_FRACTION = 0.9


def _anchor_trims(model: TruthModel) -> list:
    """Truth-model trims on a coarse grid of the envelope (the untrimmable points are skipped)."""
    p = model.params
    out = []
    for mach in np.linspace(*p.mach_range, 5):
        for h in np.linspace(*p.altitude_range_m, 7):
            try:
                out.append(trim(model, mach=float(mach), altitude_m=float(h)))
            except (TrimError, OutOfDomainError):
                pass
    return out


def sample_truth_model(model: TruthModel, n: int = DEFAULT_SAMPLES, seed: int = DEFAULT_SEED,
                       near_trim_fraction: float = NEAR_TRIM_FRACTION) -> dict:
    """Evaluate the truth model on a seeded sample; skipped points are counted.

    A share ``1 - near_trim_fraction`` is a Latin hypercube over the whole Table 2.2 envelope,
    the Table 2.1 inputs and :data:`ETA_SAMPLE_RANGE_M`; the rest is drawn uniformly within
    :data:`NEAR_TRIM_HALF_WIDTH` of truth-model trims on a coarse grid of the envelope (clipped
    to the envelope and the input limits), so that the fit is accurate where the vehicle flies
    as well as over the whole box.  Points where the truth model leaves a flow regime
    (thermal choking at high phi and low Mach, a cowl lip outside its travel) are not part of
    the model's domain and are skipped; ``samples["skipped"]`` lists how many and why.

    Parameters
    ----------
    model : TruthModel
        The truth model.
    n : int, optional
        Number of points drawn (before the skipped ones).
    seed : int, optional
        Seed of the random generator.
    near_trim_fraction : float, optional
        Share of the points drawn near trims, in [0, 1].

    Returns
    -------
    dict
        Arrays over the points kept: ``qbar_Pa``, ``alpha_rad``, ``elevator_rad``,
        ``fuel_air_ratio``, ``eta_m`` (n, 3), ``lift_N_m``, ``drag_N_m``, ``thrust_N_m``,
        ``pitch_moment_N_m_m``, ``modal_force_m_s2`` (n, 3), ``mach``, ``altitude_m``; and
        ``skipped``, the count of skipped points per quantity.
    """
    p = model.params
    rng = np.random.default_rng(seed)
    bounds = [p.mach_range, p.altitude_range_m, p.alpha_range_rad, p.elevator_range_rad,
              p.fuel_air_ratio_range, *ETA_SAMPLE_RANGE_M]
    dim = len(bounds)
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    n_near = int(round(near_trim_fraction * n))
    n_box = n - n_near
    u = (rng.permuted(np.tile(np.arange(n_box), (dim, 1)), axis=1).T + rng.random((n_box, dim))) / n_box
    z = lo + u * (hi - lo)
    if n_near:
        anchors = _anchor_trims(model)
        centre = np.array([[a.mach, a.altitude_m, a.alpha_rad, a.elevator_rad, a.fuel_air_ratio, *a.eta_m]
                           for a in anchors])
        pick = centre[rng.integers(0, len(anchors), n_near)]
        near = pick + (2.0 * rng.random((n_near, dim)) - 1.0) * np.array(NEAR_TRIM_HALF_WIDTH)
        z = np.vstack((z, np.clip(near, lo, hi)))
    out = {k: [] for k in ("qbar_Pa", "alpha_rad", "elevator_rad", "fuel_air_ratio", "eta_m",
                           "lift_N_m", "drag_N_m", "thrust_N_m", "pitch_moment_N_m_m",
                           "modal_force_m_s2", "mach", "altitude_m")}
    skipped: dict[str, int] = {}
    for mach, h, a, de, phi, e1, e2, e3 in z:
        sos = model.atmosphere_state(h)[3]
        x = np.zeros(N_STATES)
        x[_S.VELOCITY], x[_S.ALPHA], x[_S.ALTITUDE], x[_S.PITCH_ANGLE] = mach * sos, a, h, a
        x[_S.ETA1], x[_S.ETA2], x[_S.ETA3] = e1, e2, e3
        try:
            ld = model.loads(x, (de, phi))
        except OutOfDomainError as exc:
            skipped[exc.quantity] = skipped.get(exc.quantity, 0) + 1
            continue
        for k, v in (("qbar_Pa", ld.dynamic_pressure_Pa), ("alpha_rad", a), ("elevator_rad", de),
                     ("fuel_air_ratio", phi), ("eta_m", (e1, e2, e3)), ("lift_N_m", ld.lift_N_m),
                     ("drag_N_m", ld.drag_N_m), ("thrust_N_m", ld.thrust_N_m),
                     ("pitch_moment_N_m_m", ld.pitch_moment_N_m_m),
                     ("modal_force_m_s2", ld.modal_force_m_s2), ("mach", mach), ("altitude_m", h)):
            out[k].append(v)
    res = {k: np.asarray(v, dtype=float) for k, v in out.items()}
    res["skipped"] = skipped
    return res


def fit_truth_model_cdm(params: VehicleParameters | None = None, n: int = DEFAULT_SAMPLES,
                        seed: int = DEFAULT_SEED) -> tuple[CdmModel, dict]:
    """Fit the CDM to the truth model; returns the model and a JSON-able record.

    Parameters
    ----------
    params : VehicleParameters, optional
        The truth model's parameters (default: the calibrated record).
    n : int, optional
        Number of samples requested (:func:`sample_truth_model`).
    seed : int, optional
        Seed of the sample.

    Returns
    -------
    model : CdmModel
        The fitted CDM.
    record : dict
        ``coefficients``, ``fit_report``, ``samples`` (requested, used, seed, skipped, ...),
        ``truth_model_parameters`` and ``wall_time_s`` [s].
    """
    p = params or default_parameters()
    t0 = time.perf_counter()
    samples = sample_truth_model(TruthModel(p), n, seed)
    vehicle = cdm_vehicle(p)
    coeffs, report = fit_cdm(samples, vehicle, source=f"least squares on {len(samples['qbar_Pa'])} "
                                                      f"truth-model samples (seed {seed}, parameters "
                                                      f"'{p.label}')")
    record = {
        "coefficients": coeffs.to_dict(),
        "fit_report": report,
        "samples": {"requested": n, "used": int(len(samples["qbar_Pa"])), "seed": seed,
                    "near_trim_fraction": NEAR_TRIM_FRACTION,
                    "near_trim_half_width": list(NEAR_TRIM_HALF_WIDTH),
                    "skipped": samples["skipped"],
                    "eta_range_m": [list(r) for r in ETA_SAMPLE_RANGE_M]},
        "truth_model_parameters": p.to_dict(),
        "wall_time_s": time.perf_counter() - t0,
    }
    return CdmModel(vehicle, coeffs), record


def cdm_path() -> Path:
    """The path of the shipped CDM coefficients, ``hsv_components/data/cdm_coefficients.json``."""
    return Path(__file__).resolve().parents[1] / "data" / CDM_FILE


def load_cdm_record() -> dict | None:
    """The shipped CDM fit record, or None when the file is missing."""
    try:
        return json.loads(resources.files("hsv_components").joinpath("data", CDM_FILE).read_text())
    except (FileNotFoundError, OSError):
        return None


def fitted_cdm_model(params: VehicleParameters | None = None) -> CdmModel:
    """The stored CDM fit (``cdm_coefficients.json``) with the vehicle of ``params``.

    The dispersion multipliers of ``params`` (issue 6) apply as in the truth model where the
    CDM has the quantity: ``lift_multiplier``, ``drag_multiplier``, ``pitch_moment_multiplier``
    and ``thrust_multiplier`` scale C_L, C_D, C_M and C_T (Eq. 2.21--2.24,
    :meth:`CdmCoefficients.dispersed`; the fits do not separate the propulsive normal force
    from the aerodynamic lift, so the whole fitted lift scales, and the fitted modal forces are
    kept), ``mass_multiplier`` and ``pitch_inertia_multiplier`` the vehicle (:func:`cdm_vehicle`).

    Parameters
    ----------
    params : VehicleParameters, optional
        The vehicle and its dispersion multipliers (default: the calibrated record).

    Returns
    -------
    CdmModel
        The stored fit, dispersed, with the vehicle of ``params``.

    Raises
    ------
    FileNotFoundError
        If no fit is stored (run ``hsv-cosim cdm-fit --write``).
    ValueError
        For ``combustion_efficiency_multiplier`` != 1: the CDM has no combustor.
    """
    rec = load_cdm_record()
    if rec is None:
        raise FileNotFoundError(f"hsv_components/data/{CDM_FILE} is missing: run 'hsv-cosim cdm-fit --write'")
    p = params or default_parameters()
    if p.combustion_efficiency_multiplier != 1.0:
        raise ValueError(f"combustion_efficiency_multiplier={p.combustion_efficiency_multiplier!r} is"
                         " not allowed for the control design model: it has no combustor (its thrust"
                         " is the curve fit 2.24); allowed 1 (disperse thrust_multiplier instead)")
    coeffs = CdmCoefficients.from_dict(rec["coefficients"]).dispersed(
        lift_multiplier=p.lift_multiplier, drag_multiplier=p.drag_multiplier,
        pitch_moment_multiplier=p.pitch_moment_multiplier, thrust_multiplier=p.thrust_multiplier)
    return CdmModel(cdm_vehicle(p), coeffs)


# ---------------------------------------------------------------------------------------
VALIDATION_MACHS = tuple(np.linspace(8.0, 12.0, 9))
TRIMS_PER_MACH = 11


def validation_trims(model: TruthModel, machs=VALIDATION_MACHS, per_mach: int = TRIMS_PER_MACH,
                     scan: int = 41) -> list:
    """Truth-model trims spanning the envelope: at each Mach, ``per_mach`` altitudes spread evenly
    over the band of the Table 2.2 altitudes where the vehicle is trimmable (found by a scan).

    Parameters
    ----------
    model : TruthModel
        The truth model.
    machs : sequence of float, optional
        The Mach numbers [-].
    per_mach : int, optional
        Trims per Mach.
    scan : int, optional
        Number of altitudes of the scan for the trimmable band.

    Returns
    -------
    list of TrimResult
        The trims, Mach by Mach.

    Raises
    ------
    TrimError
        If fewer than two scanned altitudes trim at a Mach.
    """
    return _validation_trims(model, machs, per_mach, scan)[0]


def _validation_trims(model: TruthModel, machs, per_mach: int, scan: int) -> tuple[list, list]:
    """:func:`validation_trims` and, per Mach, the band sampled: its lowest and highest altitude
    and the limits that end it (:func:`hsv_components.operating_points.envelope.binding_limit` of the nearest
    untrimmable scanned altitude beyond it; None at the Table 2.2 limit)."""
    from ..operating_points.envelope import binding_limit
    p = model.params
    h_lo, h_hi = p.altitude_range_m
    out, bands = [], []
    for mach in machs:
        ok, failed = [], {}
        for h in np.linspace(h_lo, h_hi, scan):
            try:
                trim(model, mach=float(mach), altitude_m=float(h))
                ok.append(float(h))
            except (TrimError, OutOfDomainError) as exc:
                failed[float(h)] = binding_limit(exc)
        if len(ok) < 2:
            raise TrimError(f"validation: at mach={mach:.6g} fewer than 2 of {scan} altitudes in "
                            f"[{h_lo:.6g}, {h_hi:.6g}] m are trimmable")
        lo, hi = min(ok), max(ok)
        above = [h for h in failed if h > hi]
        below = [h for h in failed if h < lo]
        bands.append({"mach": float(mach), "lowest_altitude_ft": lo / FT, "highest_altitude_ft": hi / FT,
                      "limit_below": failed[max(below)] if below else None,
                      "limit_above": failed[min(above)] if above else None})
        guess = None
        for h in np.linspace(lo, hi, per_mach):
            tr = trim(model, mach=float(mach), altitude_m=float(h), guess=guess)
            guess = tr
            out.append(tr)
    return out, bands


def _sampled_range(bands: list, scan: int) -> dict:
    """The altitude range the validation trims span, and why it is not Table 2.2's."""
    lo = min(b["lowest_altitude_ft"] for b in bands)
    hi = max(b["highest_altitude_ft"] for b in bands)
    limits = {}
    for b in bands:
        if b["limit_above"] is not None:
            limits.setdefault(b["limit_above"], []).append(b["mach"])
    why = "; ".join(f"{name} at M {', '.join(f'{m:g}' for m in ms)}" for name, ms in limits.items())
    return {
        "lowest_altitude_ft": lo, "highest_altitude_ft": hi,
        "why": ("the trims span, per Mach, the altitudes of Table 2.2 where the truth model trims in"
                f" level flight (a scan of {scan} altitudes from 85,000 to 135,000 ft); above the band no"
                f" trim exists ({why or 'none'}): the trimmable envelope, docs/truth_model.md"),
    }


def validate(params: VehicleParameters | None = None, cdm: CdmModel | None = None) -> dict:
    """Thesis Table 2.4: mean state derivatives of the TM and the CDM at the TM trims.

    Parameters
    ----------
    params : VehicleParameters, optional
        The vehicle (default: the calibrated record).
    cdm : CdmModel, optional
        The CDM to validate (default: :func:`fitted_cdm_model` of ``params``).

    Returns
    -------
    dict
        ``n_trims``, ``machs``, the altitude bands, the ``trims`` (ft, deg), ``table_2_4``
        (mean, mean absolute and maximum absolute derivatives of TM and CDM in ft/s^2, deg/s,
        deg/s^2, ft/s) with its ``targets``, and ``wall_time_s`` [s].

    Raises
    ------
    TrimError
        If fewer than two scanned altitudes trim at a validation Mach.
    FileNotFoundError, ValueError
        From :func:`fitted_cdm_model` when no ``cdm`` is given.
    """
    p = params or default_parameters()
    model = TruthModel(p)
    cdm = cdm or fitted_cdm_model(p)
    t0 = time.perf_counter()
    trims, bands = _validation_trims(model, VALIDATION_MACHS, TRIMS_PER_MACH, 41)
    tm = np.array([model.derivatives(0.0, tr.state, tr.input) for tr in trims])
    cd = np.array([cdm_derivatives(0.0, tr.state, tr.input, cdm) for tr in trims])
    units = {"V_dot_ft_s2": (_S.VELOCITY, 1 / FT), "alpha_dot_deg_s": (_S.ALPHA, 1 / DEG),
             "Q_dot_deg_s2": (_S.PITCH_RATE, 1 / DEG), "h_dot_ft_s": (_S.ALTITUDE, 1 / FT),
             "theta_dot_deg_s": (_S.PITCH_ANGLE, 1 / DEG)}
    table = {}
    for name, (i, k) in units.items():
        table[name] = {"tm_mean": float(np.mean(tm[:, i]) * k), "cdm_mean": float(np.mean(cd[:, i]) * k),
                       "tm_mean_abs": float(np.mean(np.abs(tm[:, i])) * k),
                       "cdm_mean_abs": float(np.mean(np.abs(cd[:, i])) * k),
                       "cdm_max_abs": float(np.max(np.abs(cd[:, i])) * k)}
    return {
        "n_trims": len(trims),
        "machs": [float(m) for m in VALIDATION_MACHS],
        "sampled_altitude_range": _sampled_range(bands, 41),
        "altitude_bands": bands,
        "trims": [{"mach": tr.mach, "altitude_ft": tr.altitude_m / FT, "alpha_deg": tr.alpha_rad / DEG,
                   "elevator_deg": tr.elevator_rad / DEG, "fuel_air_ratio": tr.fuel_air_ratio}
                  for tr in trims],
        "table_2_4": table,
        "targets": {"V_dot_ft_s2": 5.0, "alpha_dot_deg_s": 0.1, "Q_dot_deg_s2": 3.0},
        "wall_time_s": time.perf_counter() - t0,
    }
