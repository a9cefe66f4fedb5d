"""The envelope map over the grid (its sweep, its JSON file, its queries) and the cheap
ceiling lookup the limit-aware controller uses.
"""
from __future__ import annotations

import bisect
import functools
import hashlib
import json
import math
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Iterable


from ...errors import EnvelopeError, OutOfDomainError, TrimError
from ...physics.params import VehicleParameters, default_parameters
from ..trim import trim
from ...physics.truth_model import TruthModel
from ...units import DEG, FT
from .points import (ALTITUDE_TOLERANCE_M, EnvelopePoint, GRID_ALTITUDES_FT, GRID_MACHS, GridColumn,
                     MachLimits, PHI_MARGINS, POINT_FIELDS, binding_limit, describe_limit,
                     limits_of_column)


ENVELOPE_FILE = "envelope.json"
ENVELOPE_FORMAT = "hsv-cosim trimmable envelope"
ENVELOPE_VERSION = 1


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
        """The :class:`MachLimits` of a grid Mach (ValueError for another Mach).

        Parameters
        ----------
        mach : float
            A grid Mach number [-] (to 1e-9).

        Returns
        -------
        MachLimits
            Its limits.

        Raises
        ------
        ValueError
            If ``mach`` is not a grid Mach.
        """
        for lim in self.limits:
            if abs(lim.mach - mach) < 1e-9:
                return lim
        raise ValueError(f"mach={mach!r} is not a grid Mach of the map; grid: {list(self.machs)}")

    def point(self, mach: float, altitude_m: float) -> EnvelopePoint:
        """The grid point at (``mach``, ``altitude_m``) (ValueError if it is not on the grid).

        Parameters
        ----------
        mach : float
            A grid Mach number [-] (to 1e-9).
        altitude_m : float
            A grid altitude [m] (to 1e-6 m).

        Returns
        -------
        EnvelopePoint
            The point.

        Raises
        ------
        ValueError
            If (mach, altitude_m) is not a grid point.
        """
        for i, m in enumerate(self.machs):
            if abs(m - mach) < 1e-9:
                for j, h in enumerate(self.altitudes_m):
                    if abs(h - altitude_m) < 1e-6:
                        return self.points[i][j]
        raise ValueError(f"(mach={mach!r}, altitude_m={altitude_m!r}) is not a grid point of the map")

    def max_trim_altitude_m(self, mach: float) -> float:
        """The highest trimmable altitude at ``mach`` [m]: exact at the grid Machs, linear in
        Mach between them (:meth:`ceiling_table` at margin 0).

        Parameters
        ----------
        mach : float
            Mach number [-], within the grid Machs.

        Returns
        -------
        float
            Geometric altitude [m].

        Raises
        ------
        EnvelopeError
            If ``mach`` is outside the grid Machs.
        ValueError
            If a grid Mach does not trim at all.
        """
        return self.ceiling_table(0.0).altitude_m(mach)

    def ceiling_altitude_m(self, mach: float, phi_margin: float = 0.1) -> float:
        """The ceiling at ``mach`` with a thrust reserve ``phi_margin`` [m] (stored values, linear
        in Mach between the grid Machs and in the margin between the stored margins).

        Parameters
        ----------
        mach : float
            Mach number [-], within the grid Machs.
        phi_margin : float, optional
            Thrust reserve in the fuel-air ratio [-], within the stored margins.

        Returns
        -------
        float
            Geometric altitude [m].

        Raises
        ------
        EnvelopeError
            If ``mach`` is outside the grid Machs.
        ValueError
            As :meth:`ceiling_table`.
        """
        return self.ceiling_table(phi_margin).altitude_m(mach)

    def ceiling_table(self, phi_margin: float = 0.1) -> "CeilingTable":
        """A :class:`CeilingTable` at ``phi_margin`` (interpolated linearly between the two
        stored margins around it; ValueError outside the stored range).

        Parameters
        ----------
        phi_margin : float, optional
            Thrust reserve in the fuel-air ratio [-].

        Returns
        -------
        CeilingTable
            Ceiling altitude [m] against the grid Machs.

        Raises
        ------
        ValueError
            Outside the stored margins, or where the vehicle does not trim with that reserve at a
            grid Mach.
        """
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
                                     for i in range(len(self.machs))] for k in POINT_FIELDS[2:]}
        return {
            "format": ENVELOPE_FORMAT, "version": ENVELOPE_VERSION,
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
        """The map of a :meth:`to_dict` record (the format and version are checked).

        Parameters
        ----------
        d : dict
            The record (``format``, ``version``, ``machs``, ``altitudes_m``, ``grid``, ``per_mach``,
            ...).

        Returns
        -------
        EnvelopeMap
            The map.

        Raises
        ------
        ValueError
            For another format or version.
        KeyError
            For a missing entry.
        """
        if d.get("format") != ENVELOPE_FORMAT or d.get("version") != ENVELOPE_VERSION:
            raise ValueError(f"not a version-{ENVELOPE_VERSION} envelope table: format={d.get('format')!r},"
                             f" version={d.get('version')!r}")
        machs, alts = tuple(d["machs"]), tuple(d["altitudes_m"])
        grid = d["grid"]
        points = tuple(tuple(EnvelopePoint(mach=m, altitude_m=h, **{k: grid[k][i][j] for k in POINT_FIELDS[2:]})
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
    """SHA-256 of the parameter record's JSON (sorted keys): which model a table belongs to.

    Parameters
    ----------
    params : VehicleParameters
        The parameter record.

    Returns
    -------
    str
        The hexadecimal digest.
    """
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
        col = GridColumn(model, mach)
        row = []
        for j, h in enumerate(alts):
            guess = None
            if previous is not None and previous[j].trim_result is not None:
                guess = previous[j].trim_result
            if j > 0 and row[-1].trim_result is not None:
                guess = row[-1].trim_result
            row.append(col.evaluate(h, guess))
        limits.append(limits_of_column(col, list(alts), margins, tol_m))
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
    col = GridColumn(model, mach, gamma_rad)
    guess = None
    for h in alts:
        pt = col.evaluate(h, guess)
        guess = pt.trim_result or guess
    return limits_of_column(col, alts, phi_margins, tol_m)


def highest_trimmable_altitude_m(mach: float, gamma_rad: float = 0.0,
                                 params: VehicleParameters | None = None) -> float | None:
    """The highest altitude of thesis Table 2.2 where the truth model trims at ``mach`` and
    ``gamma_rad`` [m], computed (a scan at 2,500 ft and a refinement to
    :data:`ALTITUDE_TOLERANCE_M`; about 0.1 s); None if no altitude trims.  For a cheap
    lookup in level flight use ``ceiling_table(0.0).altitude_m(mach)``.

    Parameters
    ----------
    mach : float
        Mach number [-], within thesis Table 2.2.
    gamma_rad : float, optional
        Flight-path angle [rad].
    params : VehicleParameters, optional
        The vehicle (default: the calibrated record).

    Returns
    -------
    float or None
        Geometric altitude [m], or None.

    Raises
    ------
    EnvelopeError
        If ``mach`` is outside thesis Table 2.2.
    """
    return mach_limits(mach, params, gamma_rad=gamma_rad, phi_margins=(0.0,)).max_trim_altitude_m


def ceiling_altitude_m(mach: float, phi_margin: float = 0.1, params: VehicleParameters | None = None) -> float | None:
    """The ceiling at ``mach`` with a thrust reserve ``phi_margin`` in phi [m], computed (see the
    module docstring; about 0.1 s); None if the vehicle does not trim with that reserve at that
    Mach.  For a cheap lookup use :func:`ceiling_table`.

    Parameters
    ----------
    mach : float
        Mach number [-], within thesis Table 2.2.
    phi_margin : float, optional
        Thrust reserve in the fuel-air ratio [-].
    params : VehicleParameters, optional
        The vehicle (default: the calibrated record).

    Returns
    -------
    float or None
        Geometric altitude [m], or None.

    Raises
    ------
    EnvelopeError
        If ``mach`` is outside thesis Table 2.2.
    """
    lim = mach_limits(mach, params, phi_margins=(phi_margin,))
    return lim.ceilings[0].altitude_m if lim.ceilings else None


def explain_untrimmable(mach: float, altitude_m: float, gamma_rad: float = 0.0,
                        params: VehicleParameters | None = None) -> str | None:
    """Why (M, h, gamma) cannot be trimmed, in one line, or None if it can.

    The line names the binding limit (:func:`binding_limit`) and the highest trimmable
    altitude at that Mach and flight-path angle, in ft and m; for a condition outside the
    flight envelope (thesis Table 2.2) it is the envelope error.

    Parameters
    ----------
    mach : float
        Mach number [-].
    altitude_m : float
        Geometric altitude [m].
    gamma_rad : float, optional
        Flight-path angle [rad].
    params : VehicleParameters, optional
        The vehicle (default: the calibrated record).

    Returns
    -------
    str or None
        The explanation, or None when the condition trims.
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
    return f"{cond} cannot be trimmed: {describe_limit(label)}; {where}"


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

        Parameters
        ----------
        mach : float
            Mach number [-].

        Returns
        -------
        float
            Ceiling altitude [m].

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
    limit-aware controller's kernel (:mod:`hsv_components.jit`).

    Parameters
    ----------
    t : numpy.ndarray
        Flat table: at ``off`` the count n, then n Machs, n altitudes [m] and n slopes [m per
        unit Mach] (the segment starting at each Mach).
    off : int
        Offset of the table in ``t``.
    mach : float
        Mach number [-].

    Returns
    -------
    float
        Ceiling altitude [m], or NaN outside the tabulated Machs.
    """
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
    return Path(__file__).resolve().parents[2] / "data" / ENVELOPE_FILE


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

    Parameters
    ----------
    phi_margin : float, optional
        Thrust reserve in the fuel-air ratio [-], within the stored margins.

    Returns
    -------
    CeilingTable
        Ceiling altitude [m] against Mach.

    Raises
    ------
    ValueError
        If ``phi_margin`` is outside the stored margins, or the vehicle does not trim with
        that reserve at a tabulated Mach.
    """
    return load_envelope().ceiling_table(phi_margin)


def write_envelope(path: str | Path | None = None, emap: EnvelopeMap | None = None) -> Path:
    """Compute the default map (or write ``emap``) as strict JSON to ``path`` (default: the
    shipped table, :func:`envelope_path`); returns the path.

    Parameters
    ----------
    path : str or pathlib.Path, optional
        Output file (default: :func:`envelope_path`); its directory is created.
    emap : EnvelopeMap, optional
        The map to write (default: computed by :func:`trim_envelope`).

    Returns
    -------
    pathlib.Path
        The path written.
    """
    emap = emap if emap is not None else trim_envelope()
    out = Path(path) if path is not None else envelope_path()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(emap.to_json() + "\n")
    if out.resolve() == envelope_path().resolve():
        load_envelope.cache_clear()
    return out
