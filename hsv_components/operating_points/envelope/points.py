"""The envelope's grid and points: one trim of the truth model at a grid point, why a point does
not trim, and the limits (floor, highest trim, ceilings) of one Mach column.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Callable, Iterable

from scipy.optimize import brentq

from ...errors import OutOfDomainError, ThermalChokingError, TrimError
from ...physics.params import VehicleParameters
from ..trim import TrimResult, trim
from ...physics.truth_model import TruthModel
from ...units import DEG, FT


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
# ---------------------------------------------------------------------------------------
# the binding limit of an untrimmable condition
def binding_limit(exc: Exception) -> str:
    """The limit that prevents a trim, as a short label, from the :class:`TrimError` of
    :func:`hsv_components.operating_points.trim.trim`.

    The decision uses the solver's result carried by the error (``exc.bounds``: the unknowns
    the least-squares solution ended on a bound of; ``exc.model_error``: the last model error
    met on the way), not its message.

    Parameters
    ----------
    exc : Exception
        A :class:`TrimError` (its ``bounds`` and ``model_error``) or an
        :class:`~hsv_components.errors.OutOfDomainError`.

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
def describe_limit(label: str) -> str:
    """A sentence that explains a limit label (as :func:`binding_limit` gives) to a user.

    Parameters
    ----------
    label : str
        A label of :func:`binding_limit`.

    Returns
    -------
    str
        The sentence (``"no trim: <label>"`` for a label it does not know).
    """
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
        """min(``phi_max``, the choking phi): the most throttle the engine takes here.

        Parameters
        ----------
        phi_max : float
            The throttle limit [-].

        Returns
        -------
        float or None
            The fuel-to-air ratio [-]; None for a point that does not trim.
        """
        if not self.trimmed:
            return None
        return phi_max if self.choking_fuel_air_ratio is None else min(phi_max, self.choking_fuel_air_ratio)

    def to_dict(self) -> dict:
        """The point as a JSON-able dict."""
        return {k: getattr(self, k) for k in POINT_FIELDS}


POINT_FIELDS = ("mach", "altitude_m", "alpha_rad", "elevator_rad", "fuel_air_ratio", "choking_margin",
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
        """The ceiling of a :meth:`to_dict` record.

        Parameters
        ----------
        d : dict
            The record (``phi_margin``, ``altitude_m``, ``fuel_air_ratio``, ``phi_available``,
            ``alpha_rad``, ``elevator_rad``, ``limit_above``).

        Returns
        -------
        Ceiling
            The ceiling.
        """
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
        """The stored ceiling at exactly ``phi_margin`` (ValueError if it is not stored).

        Parameters
        ----------
        phi_margin : float
            A stored margin [-] (to 1e-12).

        Returns
        -------
        Ceiling
            The ceiling.

        Raises
        ------
        ValueError
            If the margin is not stored.
        """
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
        """The limits of a :meth:`to_dict` record.

        Parameters
        ----------
        d : dict
            The record of :meth:`to_dict`.

        Returns
        -------
        MachLimits
            The limits.
        """
        return cls(mach=d["mach"], floor_altitude_m=d["floor_altitude_m"], limit_below=d["limit_below"],
                   max_trim_altitude_m=d["max_trim_altitude_m"], limit_above=d["limit_above"],
                   ceilings=tuple(Ceiling.from_dict(c) for c in d["ceilings"]))


# ---------------------------------------------------------------------------------------
# one Mach column: cached evaluations and the boundary refinement
class GridColumn:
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
        """The point at altitude ``h`` [m] (cached; the nearest evaluated trim starts the solve).

        Parameters
        ----------
        h : float
            Geometric altitude [m].
        guess : TrimResult, optional
            Starting point (default: the nearest evaluated trim).

        Returns
        -------
        EnvelopePoint
            The point.
        """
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
    """Trim at (M, h, gamma) and the choking margins (see :class:`EnvelopePoint`).

    Parameters
    ----------
    model : TruthModel
        The truth model.
    mach : float
        Mach number [-].
    altitude_m : float
        Geometric altitude [m].
    gamma_rad : float, optional
        Flight-path angle [rad].
    guess : TrimResult, optional
        Starting point of the trim.

    Returns
    -------
    EnvelopePoint
        The trim and its choking margins, or only the binding limit when it does not trim.
    """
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


def _refine(col: GridColumn, h_in: float, h_out: float, g: Callable[[EnvelopePoint], float | None],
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


def limits_of_column(col: GridColumn, grid_m: list[float], phi_margins: Iterable[float],
                      tol_m: float) -> MachLimits:
    """Floor, highest trim and ceilings of one Mach column from its grid points.

    The floor is refined below the lowest trimmed grid point when the grid point under it does
    not trim (else it is the lowest grid altitude); each ceiling between the highest known
    altitude inside it and the nearest known one above (the envelope's top altitude is tried
    when the grid stops below it).

    Parameters
    ----------
    col : GridColumn
        The Mach column (its cached points are reused and extended).
    grid_m : list of float
        The grid altitudes [m], ascending.
    phi_margins : iterable of float
        Thrust reserves of the ceilings [-].
    tol_m : float
        Width of the final altitude bracket [m].

    Returns
    -------
    MachLimits
        Floor and highest trim [m] with their binding limits, and the ceilings at
        ``phi_margins`` (those the vehicle reaches).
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
