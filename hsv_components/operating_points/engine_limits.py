"""Engine limit of the truth model: thermal choking as a boundary phi_max(M, alpha, h).

The scramjet of the truth model (:func:`hsv_components.physics.propulsion.scramjet`) chokes
thermally when the combustor exit total temperature reaches the Rayleigh choking value,
``choking_ratio`` = Tt3/Tt* > 1 (:class:`~hsv_components.errors.ThermalChokingError`).
The throttle limit of thesis Table 2.1 (phi <= 1.1) does not keep the engine out of that
regime at high angle of attack, low Mach number and low altitude.  :class:`ChokingLimit`
gives the fuel-to-air ratio at which the engine would come within a stated margin of
choking, cheaply enough for a controller to evaluate at every step; the caller flies
``min(phi_max, 1.1)``.

Structure (measured on the truth model, exact to round-off)
-----------------------------------------------------------
The heat addition raises the total temperature by eta_c f_st phi H_f / (c_p (1 + f_st phi))
and the total temperature at the combustor entry is the free-stream one (adiabatic shocks,
isentropic diffuser), Tt_inf = T(h) (1 + (gamma - 1)/2 M^2).  Hence::

    choking_ratio = a(M, alpha, eta) * (1 + r(M, h) * g(phi)),
    g(phi) = phi / (1 + f_st phi),     r(M, h) = K / (T(h) (1 + (gamma - 1)/2 M^2)),
    K = eta_c f_st H_f / c_p [K],      a = Tt/Tt*(M_2), the Rayleigh function at the combustor entry.

It is affine in g(phi) (affine in phi itself to 1.6e-3 in the ratio over phi = 0.1..1.1);
the intercept ``a`` depends only on the Mach number and the flow turning ahead of the
combustor (alpha and the forebody tilt of the bending coordinates eta), not on the
altitude, the elevator, the thrust/lift/drag/moment/mass/inertia multipliers; the altitude
enters only through T(h) in r.  The combustion efficiency enters only through K.

Fit form
--------
* ``a`` is fitted (least squares of the relative error) on a seeded sample of the truth model
  as ``P(x, y) + sum_i eta_i (q_i0 + q_ix x + q_iy y)``, P of total degree 4 in the normalized
  x = (M - 10)/2, y = (alpha - 2.5 deg)/7.5 deg (24 coefficients).
* ``1/T(h)`` is a piecewise-linear table of the model's own atmosphere (500-ft knots);
  ``K`` and f_st are taken from the parameters.
* Without ``eta_m`` the bending is a bounded disturbance: ``a`` is taken at the corner of the
  eta box :data:`ETA_BOX_M` (the range of the CDM fit sample, about 3x the trim deflections)
  that maximizes it; the q_i have one sign over the whole domain, so that corner is the same
  everywhere and is folded into the polynomial (no extra cost).  With ``eta_m`` (a measured or
  estimated bending state) the affine eta terms are used.

Boundary
--------
``phi_max`` solves ``choking_ratio_estimate(M, alpha, h, phi) = threshold`` with
``threshold = (1 - margin) / (1 + fit_allowance)``: ``margin`` (default
:data:`DEFAULT_MARGIN` = 0.02 on the ratio) is the stated headroom against what the map
does not know -- an upward error of the calibrated combustion efficiency (+1 % of eta_c
raises the ratio at the boundary by about 0.004, so 0.02 covers about +4.5 %), sensor
errors (d ratio / d alpha = 0.006..0.012 per degree at full throttle, d ratio / d M about
-0.1 per unit Mach), bending beyond the box and the alpha change during one control step;
``fit_allowance`` is 1.5 x the worst relative error of the estimate (truth/estimate - 1,
intercept and slope, either eta mode) over the fit and validation samples, so that on those
samples the truth model stays at choking_ratio <= 1 - margin at phi <= phi_max.  For the
shipped fit the worst relative error is +1.1e-3 (fit) and +0.9e-3 (validation), the
allowance 1.7e-3 and the threshold 0.978 (record ``fit_errors``); the eta-free estimate is
up to 2.5 % above the truth where the bending is not at the worst corner.  A lower
combustion efficiency (the campaign's dispersion, multiplier 0.9..1.0) lowers the ratio and
moves the choking phi up: the nominal boundary is then conservative.

Where it binds: ``phi_max`` decreases with alpha and increases with the Mach number and the
altitude (T(h) rises through 85,000--135,000 ft, so the same heat is a smaller fraction of
Tt); above 1.1 it is not binding but is returned anyway.  The eta-free boundary (shipped
fit) binds over the whole alpha range at M 8 up to 110,000 ft (from -4.1 deg at 135,000 ft),
from alpha 3.1/4.5/8.9 deg at M 8.89 (85,000/104,007/135,000 ft), from 4.5/5.7/9.8 deg at
M 9, from 9.4 deg at M 9.5 and 85,000 ft only, and nowhere from M 10 up: about 17 % of the
(M, alpha, h) box.  Its lowest value in the box is 0.73 (M 8, alpha 10 deg, 85,000 ft).  At
the Table 4.2 trim (M 8.89, 104,007 ft, alpha 2.02 deg) the full-throttle ratio is 0.950 and
phi_max is 1.15 (1.18 with the trim bending given): not binding.  The alpha above which full
throttle is limited is tabulated in the record (``binding_alpha_deg``, see
:meth:`ChokingLimit.binding_alpha_rad`).

No inlet limit is modelled because the truth model has none the inputs can reach inside the
envelope: its other inlet regime errors (bow shock must compress: alpha + tau_1L > 0, i.e.
alpha > -6.2 deg; cowl lip on the bow shock within its travel, left only below about M 3;
a detached bow or inlet shock, not reached up to alpha 30 deg at M 8.89) lie outside
Table 2.2, and neither the elevator nor phi changes the inlet flow.  The model has no
unstart criterion of its own (the lip is always on the shock, A2/A1 = 1).

Files: the shipped fit is ``hsv_components/data/choking_limit.json``, produced by
:func:`fit_choking_limit` (``python -m orchestration.tools.choking_limit --write``) and loaded by
:func:`load_choking_limit`.
"""
from __future__ import annotations

import datetime
import json
import math
import time
from importlib import resources
from pathlib import Path
from typing import Sequence

import numpy as np

from ..constants import CP_AIR_J_KG_K, GAMMA_AIR
from ..errors import OutOfDomainError, ThermalChokingError
from ..physics.params import VehicleParameters, default_parameters
from ..thesis import (ALPHA_RANGE_RAD, ALTITUDE_RANGE_M, FUEL_AIR_RATIO_LIMITS, MACH_RANGE,
                      NOMINAL_ALTITUDE_FT, NOMINAL_MACH)
from ..units import DEG, FT

CHOKING_LIMIT_FILE = "choking_limit.json"
FORMAT = "hsv-cosim choking limit 1"
#: Default headroom on the choking ratio (see the module docstring for its budget).
DEFAULT_MARGIN = 0.02
#: The fit allowance is this factor times the worst relative error seen on the samples.
ALLOWANCE_SAFETY_FACTOR = 1.5
#: Bending box of the fit [m] per mode (the ``ETA_SAMPLE_RANGE_M`` of the CDM fit sample,
#: about 3x the trim deflections; the Table 4.2 trim has eta = 0.052, 0.0016, -0.0008 m).
ETA_BOX_M = ((-0.05, 0.25), (-0.03, 0.03), (-0.01, 0.01))
#: Fit domain: thesis Table 2.2.
#: Knot spacing of the 1/T(h) table [m].
TEMPERATURE_TABLE_STEP_M = 500.0 * FT
#: Total degree of the intercept polynomial P(x, y) (the evaluation is written out for it).
POLYNOMIAL_DEGREE = 4
#: Exponents (i, j) of x^i y^j of P, in the order of the coefficients (Horner in y, then x).
POLYNOMIAL_TERMS = tuple((i, j) for j in range(POLYNOMIAL_DEGREE + 1)
                         for i in range(POLYNOMIAL_DEGREE + 1 - j))
DEFAULT_SAMPLES = 4000
DEFAULT_SEED = 20260811
#: Fraction of the random samples with eta at a random corner of the box.
CORNER_FRACTION = 0.2
#: (M, alpha) grid added to the fit sample at three bending states (worst, best, centre).
GRID_POINTS = 11
#: Fuel-to-air ratios at which the truth model is evaluated (affine in g(phi): two suffice).
_PHI_SAMPLES = FUEL_AIR_RATIO_LIMITS
_GM1H = 0.5 * (GAMMA_AIR - 1.0)
_CONTEXT = "choking-limit fit domain (thesis Table 2.2)"


def _g(phi: float, fst: float) -> float:
    return phi / (1.0 + fst * phi)


# positions in ChokingLimit.flat
_CL_XC, _CL_XS, _CL_YC, _CL_YS, _CL_P, _CL_PW, _CL_Q = 0, 1, 2, 3, 4, 19, 34
_CL_H0, _CL_INV_DH, _CL_K, _CL_FST, _CL_THRESHOLD, _CL_NTAB, _CL_TAB = 43, 44, 45, 46, 47, 48, 49


def choking_phi_max(t, off: int, mach: float, alpha_rad: float, altitude_m: float, e1: float,
                    e2: float, e3: float, with_eta: bool) -> float:
    """:meth:`ChokingLimit.phi_max` on the flat constants ``t[off:]`` (:attr:`ChokingLimit.flat`),
    the arguments in the fit domain (not checked here); ``with_eta`` False: the worst case over
    the bending box.  Plain scalar code, compiled into the limit-aware controller's kernel
    (:mod:`hsv_components.jit`).

    Parameters
    ----------
    t : numpy.ndarray
        Flat constants that hold the limit's fit from ``off`` on.
    off : int
        Offset of the limit in ``t``.
    mach : float
        Mach number [-].
    alpha_rad : float
        Angle of attack [rad].
    altitude_m : float
        Geometric altitude [m].
    e1, e2, e3 : float
        Modal coordinates eta_1..eta_3 [m] (used only when ``with_eta``).
    with_eta : bool
        True: the fit with the modal coordinates; False: the worst case over the bending box.

    Returns
    -------
    float
        The largest fuel-air ratio [-] before thermal choking; inf when no ratio chokes.
    """
    x = (mach - t[off + _CL_XC]) * t[off + _CL_XS]
    y = (alpha_rad - t[off + _CL_YC]) * t[off + _CL_YS]
    # the hot path, written out (P of total degree 4 in Horner form)
    b = off + (_CL_P if with_eta else _CL_PW)
    a = (t[b] + x * (t[b + 1] + x * (t[b + 2] + x * (t[b + 3] + x * t[b + 4])))
         + y * (t[b + 5] + x * (t[b + 6] + x * (t[b + 7] + x * t[b + 8]))
                + y * (t[b + 9] + x * (t[b + 10] + x * t[b + 11])
                       + y * (t[b + 12] + x * t[b + 13] + y * t[b + 14]))))
    if with_eta:
        q = off + _CL_Q
        a += (e1 * (t[q] + t[q + 1] * x + t[q + 2] * y) + e2 * (t[q + 3] + t[q + 4] * x + t[q + 5] * y)
              + e3 * (t[q + 6] + t[q + 7] * x + t[q + 8] * y))
    s = (altitude_m - t[off + _CL_H0]) * t[off + _CL_INV_DH]
    j = int(s)
    n_tab = int(t[off + _CL_NTAB])
    if j > n_tab - 2:
        j = n_tab - 2
    tb = off + _CL_TAB
    r = t[off + _CL_K] * (t[tb + j] + (s - j) * (t[tb + j + 1] - t[tb + j])) / (1.0 + _GM1H * mach * mach)
    gs = (t[off + _CL_THRESHOLD] / a - 1.0) / r
    d = 1.0 - t[off + _CL_FST] * gs
    return gs / d if d > 0.0 else math.inf


class ChokingLimit:
    """Fuel-to-air ratio at which the truth-model combustor comes within ``margin`` of choking.

    Build it with :func:`load_choking_limit` (the shipped fit) or
    ``ChokingLimit(fit_choking_limit(params))``.  All calls are plain scalar Python.

    Parameters
    ----------
    record : dict
        The fit record of :func:`fit_choking_limit` (the content of ``choking_limit.json``).
    margin : float, optional
        Headroom on the choking ratio, in [0, 0.5); default: the record's.
    combustion_efficiency_multiplier : float
        Scales the fitted combustion efficiency (exact: eta_c enters only the slope), for a
        vehicle whose efficiency is known to differ from the calibrated one (default 1).

    Attributes
    ----------
    margin, fit_allowance, threshold : float
        ``threshold = (1 - margin) / (1 + fit_allowance)``, the choking ratio the estimate
        reaches at ``phi_max``.
    mach_range, alpha_range_rad, altitude_range_m : tuple of float
        The fit domain; arguments outside raise :class:`OutOfDomainError` (clamp before the
        call if noisy measurements may stray out).
    eta_box_m : tuple of 3 (lower, upper)
        Bending box the eta-free calls are conservative over.
    worst_case_eta_m : tuple of 3 float
        The corner of the box the eta-free calls assume.
    record : dict
    """

    __slots__ = ("record", "margin", "fit_allowance", "threshold", "mach_range",
                 "alpha_range_rad", "altitude_range_m", "eta_box_m", "worst_case_eta_m",
                 "combustion_efficiency_multiplier", "_m_lo", "_m_hi", "_a_lo", "_a_hi",
                 "_h_lo", "_h_hi", "_xc", "_xs", "_yc", "_ys", "_p", "_pw", "_q", "_h0",
                 "_inv_dh", "_n_tab", "_tab", "_k", "_fst", "flat")

    def __init__(self, record: dict, *, margin: float | None = None,
                 combustion_efficiency_multiplier: float = 1.0):
        if record.get("format") != FORMAT:
            raise ValueError(f"ChokingLimit: record format={record.get('format')!r}, expected {FORMAT!r}")
        poly = record["intercept"]
        if poly["total_degree"] != POLYNOMIAL_DEGREE or [tuple(t) for t in poly["terms"]] != list(
                POLYNOMIAL_TERMS):
            raise ValueError(f"ChokingLimit: intercept polynomial terms {poly['terms']!r} do not match"
                             f" the evaluation (total degree {POLYNOMIAL_DEGREE}, {POLYNOMIAL_TERMS})")
        m = record["margin"] if margin is None else float(margin)
        if not (0.0 <= m < 0.5):
            raise ValueError(f"ChokingLimit: margin={m!r} is outside the allowed range [0, 0.5)")
        k = float(combustion_efficiency_multiplier)
        if not (k > 0.0 and math.isfinite(k)):
            raise ValueError(f"ChokingLimit: combustion_efficiency_multiplier={k!r} must be a finite"
                             " number > 0")
        self.record = record
        self.margin = m
        self.combustion_efficiency_multiplier = k
        self.fit_allowance = float(record["fit_errors"]["allowance"])
        self.threshold = (1.0 - m) / (1.0 + self.fit_allowance)
        dom = record["domain"]
        self.mach_range = tuple(dom["mach"])
        self.alpha_range_rad = tuple(dom["alpha_rad"])
        self.altitude_range_m = tuple(dom["altitude_m"])
        self.eta_box_m = tuple(tuple(b) for b in dom["eta_box_m"])
        self.worst_case_eta_m = tuple(poly["worst_case_eta_m"])
        self._m_lo, self._m_hi = self.mach_range
        self._a_lo, self._a_hi = self.alpha_range_rad
        self._h_lo, self._h_hi = self.altitude_range_m
        nrm = poly["normalization"]
        self._xc, self._xs = nrm["mach_center"], 1.0 / nrm["mach_half_width"]
        self._yc, self._ys = nrm["alpha_center_rad"], 1.0 / nrm["alpha_half_width_rad"]
        self._p = tuple(float(c) for c in poly["coefficients"])
        self._q = tuple(tuple(float(c) for c in row) for row in poly["eta_coefficients"])
        self._pw = _worst_case_coefficients(self._p, self._q, self.worst_case_eta_m)
        tab = record["inverse_temperature_table"]
        self._h0 = float(tab["altitude_start_m"])
        self._inv_dh = 1.0 / float(tab["altitude_step_m"])
        self._tab = tuple(float(v) for v in tab["inverse_temperature_per_K"])
        self._n_tab = len(self._tab)
        eng = record["engine"]
        self._k = float(eng["heat_parameter_K"]) * k
        self._fst = float(eng["stoichiometric_fuel_air_ratio"])
        #: the evaluation constants as one flat vector (indices _CL_*), for
        #: :func:`choking_phi_max` (and a compiled caller of it)
        self.flat = ([self._xc, self._xs, self._yc, self._ys, *self._p, *self._pw,
                      *(v for row in self._q for v in row), self._h0, self._inv_dh, self._k,
                      self._fst, self.threshold, float(self._n_tab), *self._tab])

    # ------------------------------------------------------------------------------------
    def adjusted(self, *, margin: float | None = None,
                 combustion_efficiency_multiplier: float | None = None) -> "ChokingLimit":
        """A copy with another margin and/or combustion-efficiency multiplier.

        Parameters
        ----------
        margin : float, optional
            The new margin (None: keep it).
        combustion_efficiency_multiplier : float, optional
            The new multiplier (None: keep it).

        Returns
        -------
        ChokingLimit
            The copy.
        """
        return ChokingLimit(self.record, margin=self.margin if margin is None else margin,
                            combustion_efficiency_multiplier=(
                                self.combustion_efficiency_multiplier
                                if combustion_efficiency_multiplier is None
                                else combustion_efficiency_multiplier))

    def _domain_error(self, mach: float, alpha_rad: float, altitude_m: float) -> None:
        for name, v, lo, hi in (("mach", mach, self._m_lo, self._m_hi),
                                ("alpha_rad", alpha_rad, self._a_lo, self._a_hi),
                                ("altitude_m", altitude_m, self._h_lo, self._h_hi)):
            if not (lo <= v <= hi):
                raise OutOfDomainError(name, v, lo, hi, context=_CONTEXT,
                                       detail="" if math.isfinite(v) else "must be a finite number")
        raise AssertionError("unreachable")  # pragma: no cover

    def _intercept(self, x: float, y: float, eta_m) -> tuple[float, float]:
        """a and da/dy at the normalized point (x, y)."""
        c = self._pw if eta_m is None else self._p
        p0 = c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * c[4])))
        p1 = c[5] + x * (c[6] + x * (c[7] + x * c[8]))
        p2 = c[9] + x * (c[10] + x * c[11])
        p3 = c[12] + x * c[13]
        p4 = c[14]
        a = p0 + y * (p1 + y * (p2 + y * (p3 + y * p4)))
        da = p1 + y * (2.0 * p2 + y * (3.0 * p3 + 4.0 * y * p4))
        if eta_m is not None:
            e1, e2, e3 = eta_m
            e1, e2, e3 = float(e1), float(e2), float(e3)
            if not (math.isfinite(e1) and math.isfinite(e2) and math.isfinite(e3)):
                raise OutOfDomainError("eta_m", next(v for v in (e1, e2, e3) if not math.isfinite(v)),
                                       context=_CONTEXT, detail="must be finite numbers")
            q1, q2, q3 = self._q
            a += (e1 * (q1[0] + q1[1] * x + q1[2] * y) + e2 * (q2[0] + q2[1] * x + q2[2] * y)
                  + e3 * (q3[0] + q3[1] * x + q3[2] * y))
            da += e1 * q1[2] + e2 * q2[2] + e3 * q3[2]
        return a, da

    def _slope_ratio(self, mach: float, altitude_m: float) -> float:
        """r(M, h) = K / (T(h) (1 + (gamma - 1)/2 M^2))."""
        s = (altitude_m - self._h0) * self._inv_dh
        j = int(s)
        if j > self._n_tab - 2:
            j = self._n_tab - 2
        tab = self._tab
        inv_t = tab[j] + (s - j) * (tab[j + 1] - tab[j])
        return self._k * inv_t / (1.0 + _GM1H * mach * mach)

    # ------------------------------------------------------------------------------------
    def phi_max(self, mach: float, alpha_rad: float, altitude_m: float,
                eta_m: Sequence[float] | None = None) -> float:
        """The fuel-to-air ratio at which the estimated choking ratio reaches :attr:`threshold`.

        Parameters
        ----------
        mach : float
            Free-stream Mach number V/a(h) [-], in :attr:`mach_range`.
        alpha_rad : float
            Angle of attack [rad], in :attr:`alpha_range_rad`.
        altitude_m : float
            Geometric altitude [m], in :attr:`altitude_range_m`.
        eta_m : 3 floats, optional
            Bending coordinates [m]; None: the worst case over :attr:`eta_box_m`.

        Returns
        -------
        float
            phi_max [-]; may exceed the throttle limit 1.1 (then it does not bind: take
            ``min(phi_max, 1.1)``); ``inf`` if no finite phi reaches the threshold, < 0 if
            even phi = 0 is beyond it (neither happens in the fit domain: 0.73..2.7 there).

        Raises
        ------
        OutOfDomainError
            For an argument outside the fit domain or not finite (naming it).
        """
        mach, alpha_rad, altitude_m = float(mach), float(alpha_rad), float(altitude_m)
        if not (self._m_lo <= mach <= self._m_hi and self._a_lo <= alpha_rad <= self._a_hi
                and self._h_lo <= altitude_m <= self._h_hi):
            self._domain_error(mach, alpha_rad, altitude_m)
        if eta_m is None:
            return choking_phi_max(self.flat, 0, mach, alpha_rad, altitude_m, 0.0, 0.0, 0.0, False)
        e1, e2, e3 = eta_m
        e1, e2, e3 = float(e1), float(e2), float(e3)
        chk = e1 + e2 + e3
        if chk - chk != 0.0:  # a nan or an inf
            self._intercept(0.0, 0.0, (e1, e2, e3))  # raises the error naming eta_m
        return choking_phi_max(self.flat, 0, mach, alpha_rad, altitude_m, e1, e2, e3, True)

    def phi_max_and_alpha_derivative(self, mach: float, alpha_rad: float, altitude_m: float,
                                     eta_m: Sequence[float] | None = None) -> tuple[float, float]:
        """:meth:`phi_max` and its partial derivative with respect to alpha [1/rad].

        Same arguments and errors as :meth:`phi_max`; the derivative is that of the fitted
        boundary (< 0 over the domain: more alpha, less fuel).  ``(inf, 0.0)`` where the
        boundary is infinite.

        Parameters
        ----------
        mach : float
            Free-stream Mach number [-], in :attr:`mach_range`.
        alpha_rad : float
            Angle of attack [rad], in :attr:`alpha_range_rad`.
        altitude_m : float
            Geometric altitude [m], in :attr:`altitude_range_m`.
        eta_m : sequence of 3 float, optional
            Bending coordinates [m]; None: the worst case over :attr:`eta_box_m`.

        Returns
        -------
        phi_max : float
            As :meth:`phi_max` [-].
        dphi_dalpha : float
            d phi_max / d alpha [1/rad].

        Raises
        ------
        OutOfDomainError
            For an argument outside the fit domain or not finite (naming it).
        """
        mach, alpha_rad, altitude_m = float(mach), float(alpha_rad), float(altitude_m)
        if not (self._m_lo <= mach <= self._m_hi and self._a_lo <= alpha_rad <= self._a_hi
                and self._h_lo <= altitude_m <= self._h_hi):
            self._domain_error(mach, alpha_rad, altitude_m)
        a, da_dy = self._intercept((mach - self._xc) * self._xs, (alpha_rad - self._yc) * self._ys,
                                   eta_m)
        r = self._slope_ratio(mach, altitude_m)
        gs = (self.threshold / a - 1.0) / r
        d = 1.0 - self._fst * gs
        if not (d > 0.0):
            return math.inf, 0.0
        dg_da = -self.threshold / (a * a * r)
        return gs / d, dg_da * da_dy * self._ys / (d * d)

    def choking_ratio_estimate(self, mach: float, alpha_rad: float, altitude_m: float, phi: float,
                               eta_m: Sequence[float] | None = None) -> float:
        """Estimated Tt3/Tt* of the combustor at fuel-to-air ratio ``phi`` (> 1: choked).

        With ``eta_m`` None the estimate is the upper bound over :attr:`eta_box_m` (the one
        :meth:`phi_max` uses); with ``eta_m`` the estimate at that bending state.  Its error
        against the truth model is within :attr:`fit_allowance` (relative, on the samples).

        Parameters
        ----------
        mach : float
            Free-stream Mach number [-], in :attr:`mach_range`.
        alpha_rad : float
            Angle of attack [rad], in :attr:`alpha_range_rad`.
        altitude_m : float
            Geometric altitude [m], in :attr:`altitude_range_m`.
        phi : float
            Fuel-to-air ratio [-], finite and >= 0.
        eta_m : sequence of 3 float, optional
            Bending coordinates [m]; None: the upper bound over :attr:`eta_box_m`.

        Returns
        -------
        float
            Estimated Tt3/Tt* [-].

        Raises
        ------
        OutOfDomainError
            For (M, alpha, h) outside the fit domain, or ``phi`` not a finite number >= 0.
        """
        mach, alpha_rad, altitude_m = float(mach), float(alpha_rad), float(altitude_m)
        if not (self._m_lo <= mach <= self._m_hi and self._a_lo <= alpha_rad <= self._a_hi
                and self._h_lo <= altitude_m <= self._h_hi):
            self._domain_error(mach, alpha_rad, altitude_m)
        phi = float(phi)
        if not (0.0 <= phi < math.inf):
            raise OutOfDomainError("fuel_air_ratio", phi, 0.0, math.inf, context="choking-limit estimate")
        a, _ = self._intercept((mach - self._xc) * self._xs, (alpha_rad - self._yc) * self._ys, eta_m)
        return a * (1.0 + self._slope_ratio(mach, altitude_m) * _g(phi, self._fst))

    def binding_alpha_rad(self, mach: float, altitude_m: float, fuel_air_ratio: float = 1.1,
                          eta_m: Sequence[float] | None = None) -> float | None:
        """The angle of attack above which ``phi_max < fuel_air_ratio`` (not for the hot path).

        Returns the lower alpha bound if it binds over the whole alpha range, None if it
        binds nowhere in it (phi_max decreases monotonically with alpha).

        Parameters
        ----------
        mach : float
            Free-stream Mach number [-], in :attr:`mach_range`.
        altitude_m : float
            Geometric altitude [m], in :attr:`altitude_range_m`.
        fuel_air_ratio : float, optional
            The fuel-to-air ratio [-] to compare phi_max with.
        eta_m : sequence of 3 float, optional
            Bending coordinates [m]; None: the worst case over :attr:`eta_box_m`.

        Returns
        -------
        float or None
            The angle of attack [rad] (bisection to rounding), the lower alpha bound, or None.

        Raises
        ------
        OutOfDomainError
            For an argument outside the fit domain or not finite (naming it).
        """
        lo, hi = self._a_lo, self._a_hi
        if self.phi_max(mach, hi, altitude_m, eta_m) >= fuel_air_ratio:
            return None
        if self.phi_max(mach, lo, altitude_m, eta_m) < fuel_air_ratio:
            return lo
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if self.phi_max(mach, mid, altitude_m, eta_m) >= fuel_air_ratio:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)


def _worst_case_coefficients(p: tuple, q: tuple, eta: Sequence[float]) -> tuple[float, ...]:
    """P with the affine eta terms at a fixed eta folded in (terms 1, x, y)."""
    out = list(p)
    i_1, i_x, i_y = POLYNOMIAL_TERMS.index((0, 0)), POLYNOMIAL_TERMS.index((1, 0)), \
        POLYNOMIAL_TERMS.index((0, 1))
    for e, row in zip(eta, q):
        out[i_1] += e * row[0]
        out[i_x] += e * row[1]
        out[i_y] += e * row[2]
    return tuple(out)


# ---------------------------------------------------------------------------------------
# The fit
# ---------------------------------------------------------------------------------------
def _normalized(mach, alpha_rad):
    return (np.asarray(mach) - 0.5 * sum(MACH_RANGE)) / (0.5 * (MACH_RANGE[1] - MACH_RANGE[0])), \
        (np.asarray(alpha_rad) - 0.5 * sum(ALPHA_RANGE_RAD)) / (0.5 * (ALPHA_RANGE_RAD[1] - ALPHA_RANGE_RAD[0]))


def _design_matrix(mach, alpha_rad, eta) -> np.ndarray:
    x, y = _normalized(mach, alpha_rad)
    cols = [x ** i * y ** j for (i, j) in POLYNOMIAL_TERMS]
    for k in range(3):
        cols += [eta[:, k], eta[:, k] * x, eta[:, k] * y]
    return np.column_stack(cols)


def sample_choking_ratio(model, mach, alpha_rad, altitude_m, eta_m) -> tuple[np.ndarray, np.ndarray]:
    """Truth-model intercept ``a`` and slope ``c`` of choking_ratio = a + c g(phi) at each point.

    Evaluated at phi = 0.1 and 1.1 (elevator 0: it does not enter the engine); a choked point
    gives its ratio through the :class:`ThermalChokingError` it raises.

    Parameters
    ----------
    model : TruthModel
        The truth model.
    mach, alpha_rad, altitude_m : array_like
        Mach [-], angle of attack [rad] and geometric altitude [m] of the points, shape (n,).
    eta_m : array_like
        Modal coordinates [m], shape (n, 3).

    Returns
    -------
    a, c : numpy.ndarray
        Intercept and slope [-], shape (n,), with g(phi) = phi/(1 + f_st phi).
    """
    from ..state import N_STATES, StateIndex as S

    fst = model.params.stoichiometric_fuel_air_ratio
    g1, g2 = (_g(f, fst) for f in _PHI_SAMPLES)
    n = len(mach)
    a_out, c_out = np.empty(n), np.empty(n)
    x = np.zeros(N_STATES)
    for i in range(n):
        h = float(altitude_m[i])
        x[S.VELOCITY] = float(mach[i]) * model.atmosphere_state(h)[-1]
        x[S.ALPHA] = x[S.PITCH_ANGLE] = float(alpha_rad[i])
        x[S.ALTITUDE] = h
        x[S.ETA1], x[S.ETA2], x[S.ETA3] = (float(v) for v in eta_m[i])
        cr = []
        for phi in _PHI_SAMPLES:
            try:
                cr.append(model.loads(x, (0.0, phi)).choking_ratio)
            except ThermalChokingError as exc:
                cr.append(float(exc.value))
        c_out[i] = (cr[1] - cr[0]) / (g2 - g1)
        a_out[i] = cr[0] - c_out[i] * g1
    return a_out, c_out


def _random_points(rng, n: int, corner_fraction: float):
    mach = rng.uniform(*MACH_RANGE, n)
    alpha = rng.uniform(*ALPHA_RANGE_RAD, n)
    h = rng.uniform(*ALTITUDE_RANGE_M, n)
    lo = np.array([b[0] for b in ETA_BOX_M])
    hi = np.array([b[1] for b in ETA_BOX_M])
    eta = rng.uniform(lo, hi, (n, 3))
    nc = int(round(corner_fraction * n))
    eta[:nc] = np.where(rng.random((nc, 3)) < 0.5, lo, hi)
    return mach, alpha, h, eta


def _inverse_temperature_table(atmosphere) -> dict:
    h0, h1 = ALTITUDE_RANGE_M
    n = int(round((h1 - h0) / TEMPERATURE_TABLE_STEP_M)) + 1
    hs = np.linspace(h0, h1, n)
    return {"altitude_start_m": float(h0), "altitude_step_m": float(hs[1] - hs[0]),
            "inverse_temperature_per_K": [1.0 / atmosphere(float(h))[0] for h in hs]}


def fit_choking_limit(params: VehicleParameters | None = None, n: int = DEFAULT_SAMPLES,
                      seed: int = DEFAULT_SEED, margin: float = DEFAULT_MARGIN,
                      corner_fraction: float = CORNER_FRACTION, date: str | None = None) -> dict:
    """Fit the choking boundary to the truth model; returns the record of ``choking_limit.json``.

    Parameters
    ----------
    params : VehicleParameters, optional
        The vehicle (default: the calibrated :func:`default_parameters`).  Its
        ``combustion_efficiency_multiplier`` is part of the fitted K.
    n : int
        Random fit samples (and as many validation samples, seed + 1); the fit sample also
        holds a GRID_POINTS^2 (M, alpha) grid at three bending states.
    seed : int
    margin : float
        Default headroom stored in the record.
    corner_fraction : float
        Fraction of the random samples with eta at a corner of :data:`ETA_BOX_M`.
    date : str, optional
        ISO date stored as metadata (default: today, UTC).

    Raises
    ------
    ValueError
        If an eta coefficient changes sign over the domain (no single worst-case corner).
    """
    from ..physics.truth_model import TruthModel

    t0 = time.perf_counter()
    p = params if params is not None else default_parameters()
    if not (n >= 100):
        raise ValueError(f"fit_choking_limit: n={n!r} samples is outside the allowed range [100, inf)")
    if not (0.0 <= margin < 0.5):
        raise ValueError(f"fit_choking_limit: margin={margin!r} is outside the allowed range [0, 0.5)")
    model = TruthModel(p)
    rng = np.random.default_rng(seed)
    mach, alpha, h, eta = _random_points(rng, n, corner_fraction)
    # the (M, alpha) grid, at the box corner of most and of least compression and the centre
    box = np.array(ETA_BOX_M)
    gm, ga = np.meshgrid(np.linspace(*MACH_RANGE, GRID_POINTS), np.linspace(*ALPHA_RANGE_RAD, GRID_POINTS))
    ng = gm.size
    eta_states = (np.array([box[0, 1], box[1, 1], box[2, 0]]), np.array([box[0, 0], box[1, 0], box[2, 1]]),
                  box.mean(axis=1))
    mach = np.concatenate([mach] + [gm.ravel()] * 3)
    alpha = np.concatenate([alpha] + [ga.ravel()] * 3)
    h = np.concatenate([h, rng.uniform(*ALTITUDE_RANGE_M, 3 * ng)])
    eta = np.vstack([eta] + [np.tile(e, (ng, 1)) for e in eta_states])
    a_t, c_t = sample_choking_ratio(model, mach, alpha, h, eta)
    # least squares of the relative error of the intercept
    B = _design_matrix(mach, alpha, eta)
    coef, *_ = np.linalg.lstsq(B / a_t[:, None], np.ones_like(a_t), rcond=None)
    npoly = len(POLYNOMIAL_TERMS)
    p_coef = [float(v) for v in coef[:npoly]]
    q_coef = [[float(v) for v in coef[npoly + 3 * k: npoly + 3 * k + 3]] for k in range(3)]
    # one worst-case corner: each eta coefficient (affine in x, y) keeps its sign
    worst = []
    for k, row in enumerate(q_coef):
        corners = [row[0] + row[1] * sx + row[2] * sy for sx in (-1, 1) for sy in (-1, 1)]
        if min(corners) > 0.0:
            worst.append(ETA_BOX_M[k][1])
        elif max(corners) < 0.0:
            worst.append(ETA_BOX_M[k][0])
        else:
            raise ValueError(f"fit_choking_limit: the eta{k + 1} coefficient changes sign over the"
                             f" domain (corners {corners}); no single worst-case bending corner")
    eng = {"heat_parameter_K": p.dispersed_combustion_efficiency * p.stoichiometric_fuel_air_ratio
           * p.fuel_heating_value_J_kg / CP_AIR_J_KG_K,
           "combustion_efficiency": p.dispersed_combustion_efficiency,
           "stoichiometric_fuel_air_ratio": p.stoichiometric_fuel_air_ratio,
           "fuel_heating_value_J_kg": p.fuel_heating_value_J_kg}
    record = {
        "format": FORMAT,
        "description": "thermal-choking boundary of the truth-model scramjet: choking_ratio ="
                       " a(M, alpha, eta) (1 + r(M, h) g(phi)), g = phi/(1 + f_st phi),"
                       " r = K/(T(h)(1 + (gamma-1)/2 M^2)); a fitted, T(h) tabulated;"
                       " phi_max solves the estimate = (1 - margin)/(1 + fit_allowance)",
        "domain": {"mach": list(MACH_RANGE), "alpha_rad": list(ALPHA_RANGE_RAD),
                   "altitude_m": list(ALTITUDE_RANGE_M), "eta_box_m": [list(b) for b in ETA_BOX_M]},
        "margin": float(margin),
        "intercept": {
            "total_degree": POLYNOMIAL_DEGREE,
            "normalization": {"mach_center": 0.5 * sum(MACH_RANGE),
                              "mach_half_width": 0.5 * (MACH_RANGE[1] - MACH_RANGE[0]),
                              "alpha_center_rad": 0.5 * sum(ALPHA_RANGE_RAD),
                              "alpha_half_width_rad": 0.5 * (ALPHA_RANGE_RAD[1] - ALPHA_RANGE_RAD[0])},
            "terms": [list(t) for t in POLYNOMIAL_TERMS],
            "coefficients": p_coef,
            "eta_coefficients": q_coef,
            "eta_terms": ["1", "x", "y"],
            "worst_case_eta_m": worst,
        },
        "inverse_temperature_table": _inverse_temperature_table(model.atmosphere_state),
        "engine": eng,
        "fit_errors": {},
        "samples": {"fit_random": n, "fit_grid": 3 * ng, "validation": n, "seed": seed,
                    "corner_fraction": corner_fraction, "fuel_air_ratios": list(_PHI_SAMPLES)},
        "generated": {"date": date or datetime.datetime.now(datetime.timezone.utc).date().isoformat(),
                      "by": "hsv_components.operating_points.engine_limits.fit_choking_limit",
                      "command": "python -m orchestration.tools.choking_limit --write"},
        "truth_model_parameters": p.to_dict(),
    }
    record["fit_errors"] = {"allowance": 0.0}
    lim = ChokingLimit(record)
    errs_fit = _relative_errors(lim, mach, alpha, h, eta, a_t, c_t)
    vm, va, vh, ve = _random_points(np.random.default_rng(seed + 1), n, corner_fraction)
    va_t, vc_t = sample_choking_ratio(model, vm, va, vh, ve)
    errs_val = _relative_errors(lim, vm, va, vh, ve, va_t, vc_t)
    worst_err = max(errs_fit["eta_given_max"], errs_fit["worst_case_eta_max"],
                    errs_val["eta_given_max"], errs_val["worst_case_eta_max"], 0.0)
    record["fit_errors"] = {
        "allowance": ALLOWANCE_SAFETY_FACTOR * worst_err,
        "allowance_rule": f"{ALLOWANCE_SAFETY_FACTOR} x the worst relative error (truth/estimate - 1"
                          " of intercept and slope) over the fit and validation samples",
        "definition": "relative error truth/estimate - 1 of the choking ratio; max over intercept"
                      " and slope bounds it at every phi >= 0",
        "fit": errs_fit, "validation": errs_val,
    }
    lim = ChokingLimit(record)
    record["binding_alpha_deg"] = _binding_table(lim)
    record["generated"]["wall_time_s"] = time.perf_counter() - t0
    return record


def _relative_errors(lim: ChokingLimit, mach, alpha, h, eta, a_t, c_t) -> dict:
    """Extreme relative errors (truth/estimate - 1) of the two estimates on a sample.

    Per point the larger (for the max) or smaller (for the min) of the intercept and the slope
    ratio: the ratio of the choking ratios at any phi >= 0 lies between the two.
    """
    ext = {"eta_given": [math.inf, -math.inf], "worst_case_eta": [math.inf, -math.inf]}
    for i in range(len(mach)):
        m, al, hh = float(mach[i]), float(alpha[i]), float(h[i])
        r = lim._slope_ratio(m, hh)
        x, y = (m - lim._xc) * lim._xs, (al - lim._yc) * lim._ys
        for name, mode in (("eta_given", (float(eta[i, 0]), float(eta[i, 1]), float(eta[i, 2]))),
                           ("worst_case_eta", None)):
            a_e, _ = lim._intercept(x, y, mode)
            ra, rc = a_t[i] / a_e - 1.0, c_t[i] / (a_e * r) - 1.0
            e = ext[name]
            e[0] = min(e[0], ra, rc)
            e[1] = max(e[1], ra, rc)
    out = {}
    for name, (lo, hi) in ext.items():
        out[f"{name}_min"] = float(lo)
        out[f"{name}_max"] = float(hi)
    out["n"] = int(len(mach))
    return out


def _binding_table(lim: ChokingLimit) -> dict:
    """The alpha [deg] above which phi_max < 1.1 (eta-free boundary); None: nowhere."""
    machs = [8.0, 8.5, NOMINAL_MACH, 9.0, 9.5, 10.0, 11.0, 12.0]
    alts_ft = [ALTITUDE_RANGE_M[0] / FT, NOMINAL_ALTITUDE_FT, 110_000.0, ALTITUDE_RANGE_M[1] / FT]
    rows = {}
    for m in machs:
        row = {}
        for hf in alts_ft:
            a = lim.binding_alpha_rad(m, hf * FT)
            row[f"{hf:.0f}_ft"] = None if a is None else round(a / DEG, 3)
        rows[f"mach_{m:g}"] = row
    return rows


# ---------------------------------------------------------------------------------------
def choking_limit_path() -> Path:
    """Where the shipped fit lives in the source tree."""
    return Path(__file__).resolve().parents[1] / "data" / CHOKING_LIMIT_FILE


def load_choking_limit_record() -> dict:
    """The shipped fit record (``hsv_components/data/choking_limit.json``).

    Raises
    ------
    FileNotFoundError
        If it is missing (run ``python -m orchestration.tools.choking_limit --write``).
    """
    try:
        text = resources.files("hsv_components").joinpath("data", CHOKING_LIMIT_FILE).read_text()
    except (FileNotFoundError, OSError):
        raise FileNotFoundError(f"hsv_components/data/{CHOKING_LIMIT_FILE} is missing: run"
                                " 'python -m orchestration.tools.choking_limit --write'") from None
    return json.loads(text)


def load_choking_limit(*, margin: float | None = None,
                       combustion_efficiency_multiplier: float = 1.0) -> ChokingLimit:
    """The shipped choking limit (fitted to the calibrated default parameters).

    ``margin`` overrides the stored default (:data:`DEFAULT_MARGIN`);
    ``combustion_efficiency_multiplier`` rescales the calibrated efficiency (exact).
    For a vehicle with another geometry or engine, fit anew with :func:`fit_choking_limit`.
    """
    return ChokingLimit(load_choking_limit_record(), margin=margin,
                        combustion_efficiency_multiplier=combustion_efficiency_multiplier)
