"""The trimmable envelope of the truth model, measured (issue 10, item 4).

The flight envelope of the thesis (Table 2.2: M 8--12, 85,000--135,000 ft, alpha -5..10 deg)
is larger than the set of conditions where the vehicle can be *trimmed* in level flight with
the inputs of Table 2.1 (delta_e +-15 deg, phi 0.1..1.1).  This module measures that set:

* :func:`trim_envelope` -- a grid over M x h (default M 8--12 in steps of 0.25, 85,000--135,000 ft
  in steps of 2,500 ft), level flight.  At each point: the trim (alpha, delta_e, phi) or the
  limit that prevents it (:func:`binding_limit`), the choking margin 1 - Tt3/Tt* at the trim and
  at full throttle (phi = 1.1 with the trim alpha and delta_e), and the phi at which that
  combustor would choke.  Neighbouring trims are the solver's starting points.
* Per Mach (:class:`MachLimits`, refined by a safeguarded secant/bisection on altitude, not
  the grid resolution): the lowest and the highest trimmable altitude, and the **ceiling** at
  each phi margin m (:data:`PHI_MARGINS`): the highest altitude where

      phi_trim(h) <= phi_available(h) - m,
      phi_available(h) = min(1.1, phi at thermal choking with the trim alpha and delta_e),

  i.e. where the vehicle still holds its Mach at full throttle with a thrust reserve of m in phi.
  phi_available is the Table 2.1 limit 1.1 wherever full throttle does not choke the combustor
  (on this model from about M 8.5 up, see ``docs/truth_model.md``, "The trimmable envelope");
  below, thermal choking caps the throttle before 1.1 (at M 8 it chokes near phi 0.98 at the
  highest trims) and the ceiling counts the reserve to it.  At m = 0 the ceiling is the highest
  trimmable altitude.
* The table ``hsv_components/data/envelope.json`` (:func:`write_envelope`, ``hsv-cosim envelope
  --write``), read by :func:`load_envelope`, and :class:`CeilingTable`, a pure-Python
  piecewise-linear altitude(M) cheap enough for every controller step (:func:`ceiling_table`).
* :func:`highest_trimmable_altitude_m` and :func:`explain_untrimmable` (the one-line reason a
  condition cannot be trimmed, used by ``hsv-cosim validate`` for a scenario's start).

Measured on the calibrated model: nothing trims above 112,831 ft (M 12) at any Mach; phi binds
from M 8.5 up, thermal choking below (``docs/truth_model.md`` has the table).
"""
from __future__ import annotations

import bisect
import functools
import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Iterable

from scipy.optimize import brentq

from ..errors import EnvelopeError, OutOfDomainError, ThermalChokingError, TrimError
from ..physics.params import VehicleParameters, default_parameters
from .trim import TrimResult, trim
from ..physics.truth_model import TruthModel
from ..units import DEG, FT

__all__ = [
    "ALTITUDE_TOLERANCE_M", "CeilingTable", "ENVELOPE_FILE", "EnvelopeMap", "EnvelopePoint",
    "Ceiling", "GRID_ALTITUDES_FT", "GRID_MACHS", "MachLimits", "PHI_MARGINS", "binding_limit",
    "ceiling_altitude_m", "ceiling_table", "envelope_path", "explain_untrimmable",
    "highest_trimmable_altitude_m", "load_envelope", "mach_limits", "parameters_digest",
    "trim_envelope", "write_envelope",
]

#: Mach numbers of the grid: thesis Table 2.2, M 8--12, step 0.25
GRID_MACHS = tuple(8.0 + 0.25 * k for k in range(17))
#: altitudes of the grid [ft]: thesis Table 2.2, 85,000--135,000 ft, step 2,500 ft
GRID_ALTITUDES_FT = tuple(85_000.0 + 2_500.0 * k for k in range(21))
#: the thrust reserves (in phi) at which the ceiling is computed and stored
PHI_MARGINS = (0.0, 0.05, 0.1, 0.15, 0.2)
#: width of the final altitude bracket of the refinement [m]
ALTITUDE_TOLERANCE_M = 0.05
#: the refinement also stops when the inside point is this close to the boundary (in phi)
_G_TOLERANCE = 1e-9
ENVELOPE_FILE = "envelope.json"
_FORMAT = "hsv-cosim trimmable envelope"
_VERSION = 1


# ---------------------------------------------------------------------------------------
# the binding limit of an untrimmable condition
def binding_limit(exc: Exception) -> str:
    """The limit that prevents a trim, as a short label, from the :class:`TrimError` of
    :func:`hsv_components.operating_points.trim.trim`.

    The decision uses the solver's result carried by the error (``exc.bounds``: the unknowns
    the least-squares solution ended on a bound of; ``exc.model_error``: the last model error
    met on the way), not its message.

    Returns
    -------
    str
        ``"fuel_air_ratio > 1.1"`` / ``"fuel_air_ratio < 0.1"`` (Table 2.1),
        ``"elevator > 15 deg"`` / ``"elevator < -15 deg"`` (Table 2.1),
        ``"alpha > 10 deg"`` / ``"alpha < -5 deg"`` (Table 2.2), ``"eta1_m > 1 m"`` (a modal
        coordinate at the solver's box), ``"thermal choking"`` (the heat release would choke
        the combustor before the thrust balances the drag), ``"<quantity> out of range"`` for
        another regime exit, ``"no convergence"`` otherwise; an
        :class:`~hsv_components.errors.OutOfDomainError` (the condition itself outside the
        envelope) gives ``"<quantity> out of range"``.
    """
    if isinstance(exc, OutOfDomainError):
        return _domain_label(exc)
    bounds = getattr(exc, "bounds", None)
    if bounds:
        # the inputs first: a trim that needs more throttle or elevator than there is
        order = {"fuel_air_ratio": 0, "elevator_rad": 1, "alpha_rad": 2}
        name, side, _, lo, hi = sorted(bounds, key=lambda b: order.get(b[0], 3))[0]
        op, lim = (">", hi) if side == "upper" else ("<", lo)
        if name == "fuel_air_ratio":
            return f"fuel_air_ratio {op} {lim:g}"
        if name in ("elevator_rad", "alpha_rad"):
            return f"{name[:-4]} {op} {lim / DEG:g} deg"
        return f"{name} {op} {lim:g} m"
    model_error = getattr(exc, "model_error", None)
    if model_error is not None:
        return _domain_label(model_error)
    return "no convergence"


def _domain_label(err: OutOfDomainError) -> str:
    if isinstance(err, ThermalChokingError):
        return "thermal choking"
    return f"{err.quantity} out of range"


#: what each label means, for the one-line messages
def _describe(label: str) -> str:
    if label.startswith("fuel_air_ratio >"):
        return (f"the trim needs {label} (more throttle than the input limit, thesis Table 2.1: the"
                " thrust cannot balance the drag)")
    if label.startswith("fuel_air_ratio <"):
        return f"the trim needs {label} (less throttle than the input limit, thesis Table 2.1)"
    if label.startswith("elevator"):
        return f"the trim needs {label} (beyond the elevator limit, thesis Table 2.1)"
    if label.startswith("alpha"):
        return f"the trim needs {label} (beyond the alpha range, thesis Table 2.2)"
    if label == "thermal choking":
        return ("thermal choking (the heat release of the trim throttle would choke the combustor,"
                " Tt3/Tt* > 1, before the thrust balances the drag)")
    return f"no trim: {label}"


# ---------------------------------------------------------------------------------------
# one point
@dataclass(frozen=True)
class EnvelopePoint:
    """One level-flight condition of the envelope (SI; None where it does not apply).

    Attributes
    ----------
    mach, altitude_m : float
        The condition.
    alpha_rad, elevator_rad, fuel_air_ratio : float or None
        The trim, or None where no trim exists.
    choking_margin : float or None
        1 - Tt3/Tt* at the trim (> 0: unchoked).
    full_throttle_choking_margin : float or None
        1 - Tt3/Tt* at phi = 1.1 with the trim alpha and delta_e (< 0: full throttle chokes).
    choking_fuel_air_ratio : float or None
        The phi at which the combustor chokes with the trim alpha and delta_e, where that is
        below the Table 2.1 limit (None: full throttle does not choke).
    binding_limit : str or None
        Where no trim exists: the limit that prevents it (:func:`binding_limit`).
    """

    mach: float
    altitude_m: float
    alpha_rad: float | None = None
    elevator_rad: float | None = None
    fuel_air_ratio: float | None = None
    choking_margin: float | None = None
    full_throttle_choking_margin: float | None = None
    choking_fuel_air_ratio: float | None = None
    binding_limit: str | None = None
    trim_result: TrimResult | None = field(default=None, repr=False, compare=False)

    @property
    def trimmed(self) -> bool:
        """Whether the truth model trims at this point."""
        return self.fuel_air_ratio is not None

    def phi_available(self, phi_max: float) -> float | None:
        """min(``phi_max``, the choking phi): the most throttle the engine takes here."""
        if not self.trimmed:
            return None
        return phi_max if self.choking_fuel_air_ratio is None else min(phi_max, self.choking_fuel_air_ratio)

    def to_dict(self) -> dict:
        """The point as a JSON-able dict."""
        return {k: getattr(self, k) for k in _POINT_FIELDS}


_POINT_FIELDS = ("mach", "altitude_m", "alpha_rad", "elevator_rad", "fuel_air_ratio", "choking_margin",
                 "full_throttle_choking_margin", "choking_fuel_air_ratio", "binding_limit")


@dataclass(frozen=True)
class Ceiling:
    """The ceiling at one phi margin: the highest altitude with phi_trim <= phi_available - margin.

    ``fuel_air_ratio``, ``alpha_rad``, ``elevator_rad`` are the trim there, ``phi_available`` the
    throttle available there (1.1, or less where full throttle chokes), ``limit_above`` what
    stops it: ``"phi margin"`` or, where the trim ends first, the binding limit above.
    """

    phi_margin: float
    altitude_m: float
    fuel_air_ratio: float
    phi_available: float
    alpha_rad: float
    elevator_rad: float
    limit_above: str | None

    def to_dict(self) -> dict:
        """The ceiling as a JSON-able dict (altitudes in m and ft)."""
        return {"phi_margin": self.phi_margin, "altitude_m": self.altitude_m,
                "altitude_ft": self.altitude_m / FT, "fuel_air_ratio": self.fuel_air_ratio,
                "phi_available": self.phi_available, "alpha_rad": self.alpha_rad,
                "elevator_rad": self.elevator_rad, "limit_above": self.limit_above}

    @classmethod
    def from_dict(cls, d: dict) -> "Ceiling":
        """The ceiling of a :meth:`to_dict` record."""
        return cls(**{k: d[k] for k in ("phi_margin", "altitude_m", "fuel_air_ratio", "phi_available",
                                         "alpha_rad", "elevator_rad", "limit_above")})


@dataclass(frozen=True)
class MachLimits:
    """The altitude limits of level-flight trim at one Mach number (SI, refined).

    Attributes
    ----------
    mach : float
    floor_altitude_m, max_trim_altitude_m : float or None
        The lowest and the highest trimmable altitude (None: nothing trims at this Mach).  The
        floor is the envelope's 85,000 ft where the trim exists there.
    limit_below, limit_above : str or None
        The binding limit just below the floor / above the highest trim (None: the envelope's
        own altitude limit).
    ceilings : tuple of Ceiling
        One per phi margin, in increasing margin.
    """

    mach: float
    floor_altitude_m: float | None
    limit_below: str | None
    max_trim_altitude_m: float | None
    limit_above: str | None
    ceilings: tuple[Ceiling, ...]

    def ceiling(self, phi_margin: float) -> Ceiling:
        """The stored ceiling at exactly ``phi_margin`` (ValueError if it is not stored)."""
        for c in self.ceilings:
            if abs(c.phi_margin - phi_margin) < 1e-12:
                return c
        raise ValueError(f"phi_margin={phi_margin!r} is not stored at mach={self.mach:g}; stored:"
                         f" {[c.phi_margin for c in self.ceilings]}")

    def to_dict(self) -> dict:
        """The limits as a JSON-able dict (altitudes in m and ft)."""
        ft = lambda h: None if h is None else h / FT  # noqa: E731
        return {"mach": self.mach, "floor_altitude_m": self.floor_altitude_m,
                "floor_altitude_ft": ft(self.floor_altitude_m), "limit_below": self.limit_below,
                "max_trim_altitude_m": self.max_trim_altitude_m,
                "max_trim_altitude_ft": ft(self.max_trim_altitude_m), "limit_above": self.limit_above,
                "ceilings": [c.to_dict() for c in self.ceilings]}

    @classmethod
    def from_dict(cls, d: dict) -> "MachLimits":
        """The limits of a :meth:`to_dict` record."""
        return cls(mach=d["mach"], floor_altitude_m=d["floor_altitude_m"], limit_below=d["limit_below"],
                   max_trim_altitude_m=d["max_trim_altitude_m"], limit_above=d["limit_above"],
                   ceilings=tuple(Ceiling.from_dict(c) for c in d["ceilings"]))


# ---------------------------------------------------------------------------------------
# one Mach column: cached evaluations and the boundary refinement
class _Column:
    """Evaluations at one Mach (and flight-path angle), cached by altitude, with neighbouring
    trims as starting points."""

    def __init__(self, model: TruthModel, mach: float, gamma_rad: float = 0.0):
        self.model = model
        self.mach = float(mach)
        self.gamma_rad = float(gamma_rad)
        self.points: dict[float, EnvelopePoint] = {}
        self.trims = 0

    def _guess(self, h: float, guess: TrimResult | None) -> TrimResult | None:
        best, dist = guess, math.inf if guess is None else abs(guess.altitude_m - h)
        for hh, pt in self.points.items():
            if pt.trim_result is not None and abs(hh - h) < dist:
                best, dist = pt.trim_result, abs(hh - h)
        return best

    def evaluate(self, h: float, guess: TrimResult | None = None) -> EnvelopePoint:
        h = float(h)
        pt = self.points.get(h)
        if pt is None:
            pt = evaluate_point(self.model, self.mach, h, self.gamma_rad, self._guess(h, guess))
            self.trims += 1
            self.points[h] = pt
        return pt


def _choking_ratio(model: TruthModel, x, elevator_rad: float, phi: float) -> float:
    """Tt3/Tt* at state ``x`` and (delta_e, phi); above 1 read from the ThermalChokingError."""
    try:
        return model.loads(x, (elevator_rad, phi)).choking_ratio
    except ThermalChokingError as exc:
        return float(exc.value)


def evaluate_point(model: TruthModel, mach: float, altitude_m: float, gamma_rad: float = 0.0,
                   guess: TrimResult | None = None) -> EnvelopePoint:
    """Trim at (M, h, gamma) and the choking margins (see :class:`EnvelopePoint`)."""
    try:
        tr = trim(model, mach=mach, altitude_m=altitude_m, gamma_rad=gamma_rad, guess=guess)
    except (TrimError, OutOfDomainError) as exc:
        return EnvelopePoint(mach=float(mach), altitude_m=float(altitude_m),
                             binding_limit=binding_limit(exc))
    phi_max = model.params.fuel_air_ratio_range[1]
    x, de = tr.state, tr.elevator_rad
    try:
        r_full = _choking_ratio(model, x, de, phi_max)
    except OutOfDomainError:  # another regime exit at full throttle: no margin to report
        r_full = None
    phi_choke = None
    if r_full is not None and r_full > 1.0:
        phi_choke = float(brentq(lambda f: _choking_ratio(model, x, de, f) - 1.0, tr.fuel_air_ratio,
                                 phi_max, xtol=1e-12, rtol=1e-14))
    return EnvelopePoint(mach=float(mach), altitude_m=float(altitude_m), alpha_rad=tr.alpha_rad,
                         elevator_rad=tr.elevator_rad, fuel_air_ratio=tr.fuel_air_ratio,
                         choking_margin=1.0 - tr.loads.choking_ratio,
                         full_throttle_choking_margin=None if r_full is None else 1.0 - r_full,
                         choking_fuel_air_ratio=phi_choke,
                         trim_result=tr)


def _g(pt: EnvelopePoint, params: VehicleParameters, margin: float) -> float | None:
    """The boundary function of the ceiling at ``margin``: None where untrimmed, else

        max((phi - (phi_available - margin)) / dphi, -(smallest normalized slack to a limit))

    with the slacks of phi to 0.1 and to phi_available, of delta_e to +-15 deg and of alpha to
    -5..10 deg, each divided by its range; <= 0 inside the ceiling, -> 0 at whichever limit
    ends it (at margin 0 the highest trim)."""
    if not pt.trimmed:
        return None
    phi_lo, phi_hi = params.fuel_air_ratio_range
    de_lo, de_hi = params.elevator_range_rad
    a_lo, a_hi = params.alpha_range_rad
    dphi, dde, da = phi_hi - phi_lo, de_hi - de_lo, a_hi - a_lo
    phi, de, a = pt.fuel_air_ratio, pt.elevator_rad, pt.alpha_rad
    avail = pt.phi_available(phi_hi)
    slack = min((phi - phi_lo) / dphi, (avail - phi) / dphi, (de_hi - de) / dde, (de - de_lo) / dde,
                (a_hi - a) / da, (a - a_lo) / da)
    return max((phi - avail + margin) / dphi, -slack)


def _refine(col: _Column, h_in: float, h_out: float, g: Callable[[EnvelopePoint], float | None],
            tol_m: float = ALTITUDE_TOLERANCE_M) -> tuple[EnvelopePoint, EnvelopePoint]:
    """The boundary between ``h_in`` (inside: g <= 0) and ``h_out`` (outside: untrimmed or
    g > 0), either order, by a safeguarded secant on g.

    Where both ends have a value: regula falsi with the Illinois modification; where the outer
    end does not trim: extrapolation of g from the two inside points nearest the boundary,
    aimed at a tenth of the nearer one's value (so that it lands inside); bisection after a
    step that left the trimmable set, and whenever two steps did not halve the bracket.

    Returns
    -------
    (EnvelopePoint, EnvelopePoint)
        The inside and the outside end of the final bracket: its width is <= ``tol_m``, or the
        inside end is within :data:`_G_TOLERANCE` of g = 0.
    """
    p_in, p_out = col.evaluate(h_in), col.evaluate(h_out)
    g_in, g_out = g(p_in), g(p_out)
    inner: list[tuple[float, float]] = [(h_in, g_in)]
    kept_out = 0            # Illinois: steps in a row that kept the outside end
    widths = [abs(h_out - h_in)]
    bisect_next = False
    while abs(h_out - h_in) > tol_m and g_in < -_G_TOLERANCE:
        width = abs(h_out - h_in)
        h = math.nan
        if not bisect_next:
            if g_out is not None:
                gw = g_out * 0.5 ** max(0, kept_out - 1)
                h = h_in + (h_out - h_in) * g_in / (g_in - gw)
            elif len(inner) >= 2 and inner[-1][1] != inner[-2][1]:
                (h1, g1), (h2, g2) = inner[-2], inner[-1]
                h = h2 + (0.1 * g2 - g2) * (h2 - h1) / (g2 - g1)
        if len(widths) >= 3 and width > 0.5 * widths[-3]:
            h = math.nan  # two steps without halving the bracket
        lo, hi = min(h_in, h_out), max(h_in, h_out)
        guard = min(0.25 * width, max(0.4 * tol_m, 1e-3 * width))
        h = 0.5 * (lo + hi) if not math.isfinite(h) else min(max(h, lo + guard), hi - guard)
        pt = col.evaluate(h)
        gv = g(pt)
        bisect_next = False
        if gv is not None and gv <= 0.0:
            h_in, g_in, p_in = h, gv, pt
            inner.append((h, gv))
            kept_out += 1
        else:
            h_out, g_out, p_out = h, gv, pt
            kept_out = 0
            bisect_next = gv is None
        widths.append(abs(h_out - h_in))
    return p_in, p_out


def _limits_of_column(col: _Column, grid_m: list[float], phi_margins: Iterable[float],
                      tol_m: float) -> MachLimits:
    """Floor, highest trim and ceilings of one Mach column from its grid points.

    The floor is refined below the lowest trimmed grid point when the grid point under it does
    not trim (else it is the lowest grid altitude); each ceiling between the highest known
    altitude inside it and the nearest known one above (the envelope's top altitude is tried
    when the grid stops below it).
    """
    p = col.model.params
    h_top = p.altitude_range_m[1]
    pts = [col.evaluate(h) for h in grid_m]
    ok = [i for i, pt in enumerate(pts) if pt.trimmed]
    if not ok:
        return MachLimits(col.mach, None, pts[0].binding_limit, None, pts[-1].binding_limit, ())
    g0 = functools.partial(_g, params=p, margin=0.0)
    if ok[0] == 0:
        floor, below = grid_m[0], None
    else:
        p_floor, p_below = _refine(col, grid_m[ok[0]], grid_m[ok[0] - 1], g0, tol_m)
        floor, below = p_floor.altitude_m, p_below.binding_limit
    margins = sorted(float(m) for m in phi_margins)
    ceilings = []
    for margin in sorted(set(margins) | {0.0}):
        g = functools.partial(_g, params=p, margin=margin)

        def inside(h):
            v = g(col.points[h])
            return v is not None and v <= 0.0

        known = [h for h in col.points if h >= floor - 1e-9 and inside(h)]
        if not known:
            break  # no trim with this reserve at this Mach (nor with a larger one)
        h_in = max(known)
        above = [h for h in col.points if h > h_in]
        if not above and h_in < h_top:
            col.evaluate(h_top)
            above = [] if inside(h_top) else [h_top]
            h_in = h_top if not above else h_in
        if above:
            p_in, p_out = _refine(col, h_in, min(above), g, tol_m)
            stop = "phi margin" if p_out.trimmed else p_out.binding_limit
        else:
            p_in, stop = col.points[h_in], None
        ceilings.append(Ceiling(phi_margin=margin, altitude_m=p_in.altitude_m,
                                fuel_air_ratio=p_in.fuel_air_ratio,
                                phi_available=p_in.phi_available(p.fuel_air_ratio_range[1]),
                                alpha_rad=p_in.alpha_rad, elevator_rad=p_in.elevator_rad,
                                limit_above=stop))
    top = ceilings[0]  # margin 0: the highest trim
    return MachLimits(col.mach, floor, below, top.altitude_m, top.limit_above,
                      tuple(c for c in ceilings if c.phi_margin in margins))


# ---------------------------------------------------------------------------------------
# the map
@dataclass(frozen=True)
class EnvelopeMap:
    """The measured trimmable envelope (see the module docstring).

    Attributes
    ----------
    machs, altitudes_m : tuple of float
        The grid axes.
    points : tuple of tuple of EnvelopePoint
        ``points[i][j]`` at ``machs[i]``, ``altitudes_m[j]``.
    limits : tuple of MachLimits
        Per Mach of the grid, refined.
    phi_margins : tuple of float
    phi_max : float
        The Table 2.1 upper throttle limit (1.1).
    parameters_label, parameters_sha256 : str
        The vehicle parameter record it was measured on (:func:`parameters_digest`).
    trims, wall_time_s : int, float
        The trims solved and the time it took.
    """

    machs: tuple[float, ...]
    altitudes_m: tuple[float, ...]
    points: tuple[tuple[EnvelopePoint, ...], ...]
    limits: tuple[MachLimits, ...]
    phi_margins: tuple[float, ...]
    phi_max: float
    parameters_label: str
    parameters_sha256: str
    trims: int = 0
    wall_time_s: float = 0.0

    @property
    def altitudes_ft(self) -> tuple[float, ...]:
        """The grid's altitudes [ft]."""
        return tuple(h / FT for h in self.altitudes_m)

    def limits_at(self, mach: float) -> MachLimits:
        """The :class:`MachLimits` of a grid Mach (ValueError for another Mach)."""
        for lim in self.limits:
            if abs(lim.mach - mach) < 1e-9:
                return lim
        raise ValueError(f"mach={mach!r} is not a grid Mach of the map; grid: {list(self.machs)}")

    def point(self, mach: float, altitude_m: float) -> EnvelopePoint:
        """The grid point at (``mach``, ``altitude_m``) (ValueError if it is not on the grid)."""
        for i, m in enumerate(self.machs):
            if abs(m - mach) < 1e-9:
                for j, h in enumerate(self.altitudes_m):
                    if abs(h - altitude_m) < 1e-6:
                        return self.points[i][j]
        raise ValueError(f"(mach={mach!r}, altitude_m={altitude_m!r}) is not a grid point of the map")

    def max_trim_altitude_m(self, mach: float) -> float:
        """The highest trimmable altitude at ``mach`` [m]: exact at the grid Machs, linear in
        Mach between them (:meth:`ceiling_table` at margin 0)."""
        return self.ceiling_table(0.0).altitude_m(mach)

    def ceiling_altitude_m(self, mach: float, phi_margin: float = 0.1) -> float:
        """The ceiling at ``mach`` with a thrust reserve ``phi_margin`` [m] (stored values, linear
        in Mach between the grid Machs and in the margin between the stored margins)."""
        return self.ceiling_table(phi_margin).altitude_m(mach)

    def ceiling_table(self, phi_margin: float = 0.1) -> "CeilingTable":
        """A :class:`CeilingTable` at ``phi_margin`` (interpolated linearly between the two
        stored margins around it; ValueError outside the stored range)."""
        ms = sorted(self.phi_margins)
        if not (ms[0] - 1e-12 <= phi_margin <= ms[-1] + 1e-12):
            raise ValueError(f"phi_margin={phi_margin!r} is outside the stored margins"
                             f" [{ms[0]:g}, {ms[-1]:g}]")
        k = min(max(bisect.bisect_right(ms, phi_margin) - 1, 0), len(ms) - 2)
        m0, m1 = ms[k], ms[k + 1]
        w = (phi_margin - m0) / (m1 - m0)
        if abs(w) < 1e-12:
            w = 0.0
        elif abs(w - 1.0) < 1e-12:
            w = 1.0
        machs, alts = [], []
        for lim in self.limits:
            stored = {round(c.phi_margin, 12): c.altitude_m for c in lim.ceilings}
            a0, a1 = stored.get(round(m0, 12)), stored.get(round(m1, 12))
            if a0 is None or (a1 is None and w > 0.0):
                raise ValueError(f"no ceiling at mach={lim.mach:g} with phi_margin={phi_margin:g}:"
                                 f" the vehicle does not trim with that reserve there")
            machs.append(lim.mach)
            alts.append(a0 if w == 0.0 else (1.0 - w) * a0 + w * a1)
        return CeilingTable(machs, alts, phi_margin=phi_margin)

    def to_dict(self) -> dict:
        """Strict-JSON-able (None, never NaN) dict: the axes, per-Mach limits and the grid."""
        grid: dict[str, list] = {k: [[getattr(self.points[i][j], k) for j in range(len(self.altitudes_m))]
                                     for i in range(len(self.machs))] for k in _POINT_FIELDS[2:]}
        return {
            "format": _FORMAT, "version": _VERSION,
            "generated_by": "hsv_components.operating_points.envelope.write_envelope (hsv-cosim envelope --write)",
            "definition": ("level-flight trim of the truth model; ceiling(margin): the highest altitude"
                           " with trim phi <= phi_available - margin, phi_available = min(phi_max,"
                           " the phi that chokes the combustor at the trim alpha and elevator)"),
            "parameters_label": self.parameters_label, "parameters_sha256": self.parameters_sha256,
            "phi_max": self.phi_max, "phi_margins": list(self.phi_margins),
            "altitude_tolerance_m": ALTITUDE_TOLERANCE_M,
            "trims": self.trims, "wall_time_s": self.wall_time_s,
            "machs": list(self.machs), "altitudes_m": list(self.altitudes_m),
            "altitudes_ft": list(self.altitudes_ft),
            "per_mach": [lim.to_dict() for lim in self.limits],
            "grid": grid,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "EnvelopeMap":
        """The map of a :meth:`to_dict` record (the format and version are checked)."""
        if d.get("format") != _FORMAT or d.get("version") != _VERSION:
            raise ValueError(f"not a version-{_VERSION} envelope table: format={d.get('format')!r},"
                             f" version={d.get('version')!r}")
        machs, alts = tuple(d["machs"]), tuple(d["altitudes_m"])
        grid = d["grid"]
        points = tuple(tuple(EnvelopePoint(mach=m, altitude_m=h, **{k: grid[k][i][j] for k in _POINT_FIELDS[2:]})
                             for j, h in enumerate(alts)) for i, m in enumerate(machs))
        return cls(machs=machs, altitudes_m=alts, points=points,
                   limits=tuple(MachLimits.from_dict(x) for x in d["per_mach"]),
                   phi_margins=tuple(d["phi_margins"]), phi_max=d["phi_max"],
                   parameters_label=d["parameters_label"], parameters_sha256=d["parameters_sha256"],
                   trims=d.get("trims", 0), wall_time_s=d.get("wall_time_s", 0.0))

    def to_json(self) -> str:
        """Strict JSON (``allow_nan=False``, None for a missing value), rounded to 10 significant
        digits; one line per Mach of ``per_mach`` and per grid row."""
        d = _rounded(self.to_dict())
        dump = functools.partial(json.dumps, allow_nan=False)
        parts = []
        for k, v in d.items():
            if k == "per_mach":
                body = ",\n".join("  " + dump(x) for x in v)
                parts.append(f' {dump(k)}: [\n{body}\n ]')
            elif k == "grid":
                fields = []
                for name, rows in v.items():
                    body = ",\n".join("   " + dump(r) for r in rows)
                    fields.append(f'  {dump(name)}: [\n{body}\n  ]')
                parts.append(f' {dump(k)}: {{\n' + ",\n".join(fields) + "\n }")
            else:
                parts.append(f" {dump(k)}: {dump(v)}")
        return "{\n" + ",\n".join(parts) + "\n}"


def _rounded(obj: Any) -> Any:
    if isinstance(obj, float):
        if not math.isfinite(obj):
            raise ValueError(f"non-finite value {obj!r} in the envelope table")
        return float(f"{obj:.10g}")
    if isinstance(obj, dict):
        return {k: _rounded(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_rounded(v) for v in obj]
    return obj


def parameters_digest(params: VehicleParameters) -> str:
    """SHA-256 of the parameter record's JSON (sorted keys): which model a table belongs to."""
    return hashlib.sha256(json.dumps(params.to_dict(), sort_keys=True).encode()).hexdigest()


def _check_grid(machs, altitudes_m, params: VehicleParameters) -> None:
    m_lo, m_hi = params.mach_range
    h_lo, h_hi = params.altitude_range_m
    for name, vals, lo, hi, k, least in (("mach", machs, m_lo, m_hi, 1.0, 1),
                                         ("altitude_ft", altitudes_m, h_lo, h_hi, FT, 2)):
        if len(vals) < least or any(b <= a for a, b in zip(vals, vals[1:])):
            raise ValueError(f"{name}: the grid needs at least {least} strictly increasing value(s), got"
                             f" {[v / k for v in vals]}")
        for v in vals:
            if not (lo - 1e-9 <= v <= hi + 1e-9):
                raise ValueError(f"{name}={v / k:.6g} is outside the flight envelope (thesis Table 2.2)"
                                 f" [{lo / k:.6g}, {hi / k:.6g}]")


def trim_envelope(machs: Iterable[float] = GRID_MACHS, altitudes_ft: Iterable[float] = GRID_ALTITUDES_FT,
                  params: VehicleParameters | None = None, phi_margins: Iterable[float] = PHI_MARGINS,
                  tol_m: float = ALTITUDE_TOLERANCE_M) -> EnvelopeMap:
    """Measure the trimmable envelope on a grid of (M, h) in level flight.

    Parameters
    ----------
    machs : iterable of float
        Mach numbers, strictly increasing, inside thesis Table 2.2 (default :data:`GRID_MACHS`).
    altitudes_ft : iterable of float
        Altitudes [ft], strictly increasing, inside Table 2.2 (default :data:`GRID_ALTITUDES_FT`).
    params : VehicleParameters, optional
        The vehicle (default: the calibrated record, :func:`~hsv_components.physics.params.default_parameters`).
    phi_margins : iterable of float
        Thrust reserves in phi at which the ceiling is refined (default :data:`PHI_MARGINS`).
    tol_m : float
        Width of the final altitude bracket of the refinement [m].

    Returns
    -------
    EnvelopeMap

    Notes
    -----
    At each Mach the altitudes are trimmed bottom-up, each from the trim below it (or, for the
    first, from the trim at the same altitude of the previous Mach).  The refinement of the
    floor, the highest trim and the ceilings reuses every evaluation of the column.
    """
    p = params if params is not None else default_parameters()
    machs = tuple(float(m) for m in machs)
    alts = tuple(float(h) * FT for h in altitudes_ft)
    _check_grid(machs, alts, p)
    margins = tuple(sorted(float(m) for m in phi_margins))
    if any(not (0.0 <= m < p.fuel_air_ratio_range[1] - p.fuel_air_ratio_range[0]) for m in margins):
        raise ValueError(f"phi_margins={list(margins)}: each must lie in [0, "
                         f"{p.fuel_air_ratio_range[1] - p.fuel_air_ratio_range[0]:g})")
    if not (tol_m > 0.0 and math.isfinite(tol_m)):
        raise ValueError(f"tol_m={tol_m!r} must be a finite number > 0")
    t0 = time.perf_counter()
    model = TruthModel(p)
    rows, limits, n_trims = [], [], 0
    previous: tuple[EnvelopePoint, ...] | None = None
    for i, mach in enumerate(machs):
        col = _Column(model, mach)
        row = []
        for j, h in enumerate(alts):
            guess = None
            if previous is not None and previous[j].trim_result is not None:
                guess = previous[j].trim_result
            if j > 0 and row[-1].trim_result is not None:
                guess = row[-1].trim_result
            row.append(col.evaluate(h, guess))
        limits.append(_limits_of_column(col, list(alts), margins, tol_m))
        n_trims += col.trims
        previous = tuple(row)
        rows.append(tuple(row))
    return EnvelopeMap(machs=machs, altitudes_m=alts, points=tuple(rows), limits=tuple(limits),
                       phi_margins=margins, phi_max=p.fuel_air_ratio_range[1],
                       parameters_label=p.label, parameters_sha256=parameters_digest(p),
                       trims=n_trims, wall_time_s=time.perf_counter() - t0)


def mach_limits(mach: float, params: VehicleParameters | None = None, *, gamma_rad: float = 0.0,
                phi_margins: Iterable[float] = PHI_MARGINS, altitudes_ft: Iterable[float] = GRID_ALTITUDES_FT,
                tol_m: float = ALTITUDE_TOLERANCE_M, model: TruthModel | None = None) -> MachLimits:
    """The refined floor, highest trim and ceilings at one Mach (any Mach of Table 2.2), from a
    fresh scan of ``altitudes_ft`` at flight-path angle ``gamma_rad``.

    Parameters
    ----------
    mach : float
    params : VehicleParameters, optional
        The vehicle (default the calibrated record); ignored when ``model`` is given.
    gamma_rad : float
        Flight-path angle of the trims [rad] (the envelope map is level flight).
    phi_margins : iterable of float
        The thrust reserves of the ceilings (margin 0, the highest trim, is always computed).
    altitudes_ft : iterable of float
        The scan that brackets the limits [ft].
    tol_m : float
        Width of the final altitude bracket [m].
    model : TruthModel, optional
        A model to reuse.

    Returns
    -------
    MachLimits

    Raises
    ------
    EnvelopeError
        If ``mach`` is outside thesis Table 2.2.
    """
    model = model if model is not None else TruthModel(params if params is not None else default_parameters())
    p = model.params
    lo, hi = p.mach_range
    if not (lo <= mach <= hi):
        raise EnvelopeError("mach", mach, lo, hi, context="truth-model flight envelope (Table 2.2)")
    alts = [float(h) * FT for h in altitudes_ft]
    _check_grid([lo, hi], alts, p)
    col = _Column(model, mach, gamma_rad)
    guess = None
    for h in alts:
        pt = col.evaluate(h, guess)
        guess = pt.trim_result or guess
    return _limits_of_column(col, alts, phi_margins, tol_m)


def highest_trimmable_altitude_m(mach: float, gamma_rad: float = 0.0,
                                 params: VehicleParameters | None = None) -> float | None:
    """The highest altitude of thesis Table 2.2 where the truth model trims at ``mach`` and
    ``gamma_rad`` [m], computed (a scan at 2,500 ft and a refinement to
    :data:`ALTITUDE_TOLERANCE_M`; about 0.1 s); None if no altitude trims.  For a cheap
    lookup in level flight use ``ceiling_table(0.0).altitude_m(mach)``."""
    return mach_limits(mach, params, gamma_rad=gamma_rad, phi_margins=(0.0,)).max_trim_altitude_m


def ceiling_altitude_m(mach: float, phi_margin: float = 0.1, params: VehicleParameters | None = None) -> float | None:
    """The ceiling at ``mach`` with a thrust reserve ``phi_margin`` in phi [m], computed (see the
    module docstring; about 0.1 s); None if the vehicle does not trim with that reserve at that
    Mach.  For a cheap lookup use :func:`ceiling_table`."""
    lim = mach_limits(mach, params, phi_margins=(phi_margin,))
    return lim.ceilings[0].altitude_m if lim.ceilings else None


def explain_untrimmable(mach: float, altitude_m: float, gamma_rad: float = 0.0,
                        params: VehicleParameters | None = None) -> str | None:
    """Why (M, h, gamma) cannot be trimmed, in one line, or None if it can.

    The line names the binding limit (:func:`binding_limit`) and the highest trimmable
    altitude at that Mach and flight-path angle, in ft and m; for a condition outside the
    flight envelope (thesis Table 2.2) it is the envelope error.
    """
    p = params if params is not None else default_parameters()
    model = TruthModel(p)
    cond = f"M {mach:.6g}, {altitude_m / FT:,.0f} ft ({altitude_m:,.1f} m), gamma {gamma_rad / DEG:.6g} deg"
    try:
        trim(model, mach=mach, altitude_m=altitude_m, gamma_rad=gamma_rad)
        return None
    except OutOfDomainError as exc:  # the condition itself
        return f"{cond} is outside the truth model's domain: {exc}"
    except TrimError as exc:
        label = binding_limit(exc)
    top = mach_limits(mach, gamma_rad=gamma_rad, phi_margins=(0.0,), model=model)
    if top.max_trim_altitude_m is None:
        where = f"no altitude of the flight envelope trims at M {mach:.6g}"
    else:
        h = top.max_trim_altitude_m
        where = (f"the highest trimmable altitude at M {mach:.6g} is {h / FT:,.0f} ft ({h:,.1f} m)"
                 + (f", the lowest {top.floor_altitude_m / FT:,.0f} ft ({top.floor_altitude_m:,.1f} m)"
                    if top.limit_below is not None else ""))
    return f"{cond} cannot be trimmed: {_describe(label)}; {where}"


# ---------------------------------------------------------------------------------------
# the shipped table and the cheap lookup
class CeilingTable:
    """A piecewise-linear altitude(Mach) [m], in plain Python (about 1 us a call).

    Parameters
    ----------
    machs : sequence of float
        Strictly increasing Mach numbers (at least 2).
    altitudes_m : sequence of float
        The altitude at each [m] (finite).
    phi_margin : float, optional
        The thrust reserve the table belongs to (bookkeeping).

    Notes
    -----
    :meth:`altitude_m` interpolates linearly between the tabulated Machs and raises
    :class:`~hsv_components.errors.EnvelopeError` outside them (nothing is extrapolated
    silently).
    """

    __slots__ = ("machs", "altitudes_m", "phi_margin", "_m", "_h", "_s", "_lo", "_hi", "flat")

    def __init__(self, machs, altitudes_m, phi_margin: float | None = None):
        m = [float(v) for v in machs]
        h = [float(v) for v in altitudes_m]
        if len(m) < 2 or len(m) != len(h):
            raise ValueError(f"CeilingTable: need at least 2 Machs and one altitude per Mach, got"
                             f" {len(m)} Machs and {len(h)} altitudes")
        if any(b <= a for a, b in zip(m, m[1:])) or not all(math.isfinite(v) for v in m + h):
            raise ValueError(f"CeilingTable: the Machs must be finite and strictly increasing and the"
                             f" altitudes finite, got machs={m}, altitudes_m={h}")
        self.machs = tuple(m)
        self.altitudes_m = tuple(h)
        self.phi_margin = phi_margin
        self._m, self._h = m, h
        self._s = [(h[k + 1] - h[k]) / (m[k + 1] - m[k]) for k in range(len(m) - 1)]
        self._lo, self._hi = m[0], m[-1]
        #: the table as one flat vector ``[n, machs (n), altitudes (n), slopes (n - 1)]``, for
        #: :func:`ceiling_lookup` (and a compiled caller of it)
        self.flat = [float(len(m))] + m + h + self._s

    def altitude_m(self, mach: float) -> float:
        """The tabulated altitude at ``mach`` [m], linear between the tabulated Machs.

        Raises
        ------
        EnvelopeError
            If ``mach`` is outside the tabulated range (or NaN).
        """
        if not (self._lo <= mach <= self._hi):
            raise EnvelopeError("mach", mach, self._lo, self._hi, context="ceiling table")
        return ceiling_lookup(self.flat, 0, mach)

    __call__ = altitude_m

    def __repr__(self) -> str:
        return (f"CeilingTable(phi_margin={self.phi_margin!r}, machs {self._lo:g}..{self._hi:g},"
                f" {len(self._m)} points)")


def ceiling_lookup(t, off: int, mach: float) -> float:
    """The altitude of the flat ceiling table ``t[off:]`` (:attr:`CeilingTable.flat`) at ``mach``
    [m], linear between the tabulated Machs; NaN outside them (the caller,
    :meth:`CeilingTable.altitude_m`, raises there first).  Plain scalar code, compiled into the
    limit-aware controller's kernel (:mod:`hsv_components.jit`)."""
    n = int(t[off])
    m0 = off + 1
    if not (t[m0] <= mach <= t[m0 + n - 1]):
        return math.nan
    k = 0
    while k < n - 2 and t[m0 + k + 1] <= mach:  # the last tabulated Mach at or below mach
        k += 1
    return t[m0 + n + k] + t[m0 + 2 * n + k] * (mach - t[m0 + k])


def envelope_path() -> Path:
    """Where the shipped table lives (``hsv_components/data/envelope.json``)."""
    return Path(__file__).resolve().parents[1] / "data" / ENVELOPE_FILE


@functools.lru_cache(maxsize=1)
def load_envelope() -> EnvelopeMap:
    """The shipped table ``hsv_components/data/envelope.json`` (cached).

    Raises
    ------
    FileNotFoundError
        If it is missing (``hsv-cosim envelope --write`` writes it).
    """
    try:
        text = resources.files("hsv_components").joinpath("data", ENVELOPE_FILE).read_text()
    except (FileNotFoundError, OSError):
        raise FileNotFoundError(f"hsv_components/data/{ENVELOPE_FILE} is missing: run"
                                " 'hsv-cosim envelope --write'") from None
    return EnvelopeMap.from_dict(json.loads(text))


def ceiling_table(phi_margin: float = 0.1) -> CeilingTable:
    """The ceiling at ``phi_margin`` from the shipped table, as a :class:`CeilingTable`.

    The table stores the margins :data:`PHI_MARGINS` (0 to 0.2); another margin in that range
    is interpolated linearly between the two stored ones around it (per Mach), one outside it
    is a ValueError.  ``phi_margin = 0`` is the highest trimmable altitude.
    """
    return load_envelope().ceiling_table(phi_margin)


def write_envelope(path: str | Path | None = None, emap: EnvelopeMap | None = None) -> Path:
    """Compute the default map (or write ``emap``) as strict JSON to ``path`` (default: the
    shipped table, :func:`envelope_path`); returns the path."""
    emap = emap if emap is not None else trim_envelope()
    out = Path(path) if path is not None else envelope_path()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(emap.to_json() + "\n")
    if out.resolve() == envelope_path().resolve():
        load_envelope.cache_clear()
    return out
