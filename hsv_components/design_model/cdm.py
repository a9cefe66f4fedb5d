"""Control design model (CDM) of the flexible air-breathing hypersonic vehicle (thesis Section 2.2).

The CDM keeps the equations of motion of the truth model (thesis Eq. 2.1--2.6) and
replaces the aerodynamic and propulsive forces, the pitching moment and the generalized
modal forces by curve fits in the angle of attack ``alpha``, the elevator ``delta_e``, the
fuel-to-air (equivalence) ratio ``phi`` and the modal coordinates ``eta_i`` (Eq. 2.12--2.15,
fits 2.21--2.24).

SI inside, per unit width of the 2-D vehicle: mass kg/m, inertia kg m^2/m, forces N/m,
moments N m/m, reference area m^2/m; angles in rad; the modal coordinates in m (state.py).

Contents

* :class:`CdmCoefficients` -- every curve-fit coefficient (Eq. 2.21--2.24, z_T of Eq. 2.15,
  generalized modal forces of Eq. 2.6), JSON-able.
* :class:`CdmVehicle` -- mass properties, reference geometry, gravity, Earth radius,
  atmosphere, structural modes.
* :class:`CdmModel` -- both together; the ``params`` argument of :func:`cdm_derivatives`.
* :func:`coefficient_groups` (Table 2.3), :func:`forces` (Eq. 2.12--2.15),
  :func:`modal_forces` (Eq. 2.6), :func:`cdm_derivatives` (Eq. 2.1--2.6, V-form),
  :func:`compact_coefficients` (Eq. 2.30--2.40), :func:`compact_derivatives`
  (sign-corrected Eq. 2.41--2.45 / 4.8--4.9).
* :func:`parker_2007_coefficients`, :func:`parker_2007_vehicle`, :func:`parker_2007_model` --
  the published rigid Parker et al. (2007, J. Guid. Control Dyn. 30(3)) set, as transcribed in
  public MATLAB codes.
* :func:`trim_cdm` -> :class:`CdmTrim`; :func:`fit_cdm` (linear least squares on samples).

The functions on the hot path (:func:`coefficient_groups`, :func:`forces`,
:func:`modal_forces`, :func:`cdm_derivatives`, :func:`compact_coefficients`,
:func:`compact_derivatives`) are scalar ``math`` code; the only allocation is the returned
``xdot`` array of :func:`cdm_derivatives`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import scipy.optimize

from ..physics.atmosphere import atmosphere_function, parker_exponential_state, us1976_state
from ..errors import TrimError
from ..state import ETA, ETA_DOT, N_MODES, N_STATES, InputIndex, StateIndex
from ..thesis import ELEVATOR_LIMITS_RAD, FUEL_AIR_RATIO_LIMITS
from ..units import DEG, FT, FT2_PER_FT, LBF_PER_FT, PSF, SLUG_FT2_PER_FT, SLUG_PER_FT

__all__ = [
    "CdmCoefficients", "CdmVehicle", "CdmModel", "CdmTrim",
    "coefficient_groups", "forces", "modal_forces", "cdm_derivatives",
    "compact_coefficients", "compact_derivatives",
    "parker_2007_coefficients", "parker_2007_vehicle", "parker_2007_model",
    "trim_cdm", "fit_cdm",
    "ELEVATOR_LIMITS_RAD", "FUEL_AIR_RATIO_LIMITS",
]


# Plain-int state/input indices (from StateIndex/InputIndex) for the scalar hot paths.
_V = int(StateIndex.VELOCITY)
_A = int(StateIndex.ALPHA)
_Q = int(StateIndex.PITCH_RATE)
_H = int(StateIndex.ALTITUDE)
_TH = int(StateIndex.PITCH_ANGLE)
_E1, _E2, _E3 = (int(i) for i in ETA)
_ED1, _ED2, _ED3 = (int(i) for i in ETA_DOT)
_DE = int(InputIndex.ELEVATOR)
_PHI = int(InputIndex.FUEL_AIR_RATIO)

#: the record format's name (of the flat layout of the time; a name, not a module path)
_SCHEMA = "hsv_components.cdm.CdmCoefficients/1"


# ----------------------------------------------------------------------------------------
# Coefficients
# ----------------------------------------------------------------------------------------
def _finite(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r} is not allowed: must be a finite real number") from None
    if not math.isfinite(v):
        raise ValueError(f"{name}={value!r} is not allowed: must be a finite real number")
    return v


def _triple(name: str, value: Any) -> tuple[float, float, float]:
    try:
        items = tuple(value)
    except TypeError:
        raise ValueError(f"{name}={value!r} is not allowed: must be a sequence of "
                         f"{N_MODES} finite numbers (one per mode)") from None
    if len(items) != N_MODES:
        raise ValueError(f"{name}={value!r} is not allowed: must have {N_MODES} entries "
                         f"(one per mode), got {len(items)}")
    return tuple(_finite(f"{name}[{i}]", v) for i, v in enumerate(items))  # type: ignore[return-value]


_ZERO3 = (0.0, 0.0, 0.0)
_ZERO33 = (_ZERO3, _ZERO3, _ZERO3)


@dataclass(frozen=True, slots=True)
class CdmCoefficients:
    """Curve-fit coefficients of the CDM (thesis Eq. 2.21--2.24, 2.15 and 2.6).

    All force and moment coefficients are dimensionless, referred to the reference area
    ``S`` [m^2/m] and the mean chord ``cbar`` [m] of :class:`CdmVehicle`, with ``alpha`` and
    ``delta_e`` in rad and ``eta_j`` in m (so ``C^eta`` is per m).  The names are the
    thesis's superscripts in snake case (``C_L^alpha`` -> ``cl_alpha``,
    ``C_D^{delta_e^2}`` -> ``cd_de2``, ``C_T^{alpha^3 phi}`` -> ``ct_alpha3_phi``).

    Fit forms::

        C_L = cl_alpha a + cl_de de + cl_0 + sum_j cl_eta[j] eta_j                     (2.21)
        C_D = cd_alpha2 a^2 + cd_alpha a + cd_de2 de^2 + cd_de de + cd_0 + sum cd_eta eta (2.22)
        C_M = cm_alpha2 a^2 + cm_alpha a + cm_de de + cm_0 + sum cm_eta eta            (2.23)
        C_T = (ct_alpha3_phi a^3 + ct_alpha2_phi a^2 + ct_alpha_phi a + ct_phi) phi
              + ct_alpha3 a^3 + ct_alpha2 a^2 + ct_alpha a + ct_0 + sum ct_eta eta    (2.24)
        M_y = z_t_m T + qbar S cbar C_M                                               (2.15)
        N_i = qbar (n_alpha2[i] a^2 + n_alpha[i] a + n_de[i] de + n_0[i]
                    + sum_j n_eta[i][j] eta_j)                                         (2.6)

    ``z_t_m`` [m] is the thrust moment arm: a positive value gives a nose-up moment for a
    positive thrust.

    The generalized modal forces ``N_i`` [m/s^2 for eta in m] of Eq. 2.6 are not printed
    in the thesis.  The form above follows Fiorentini (2009) *as recalled*
    (curve fits in alpha, delta_e and the eta's; a recollection found in no public source,
    UNVERIFIED); it is an assumption of this project,
    not a verified transcription.  Units: ``n_alpha2``, ``n_alpha``, ``n_de``, ``n_0`` in
    (m/s^2)/Pa per unit of their regressor, ``n_eta`` in (m/s^2)/(Pa m).

    ``source`` is free text saying where the numbers come from.  Sequences given to the
    constructor are stored as tuples of floats; every entry must be finite.
    """

    # Lift, Eq. 2.21
    cl_alpha: float = 0.0
    cl_de: float = 0.0
    cl_0: float = 0.0
    cl_eta: tuple[float, float, float] = _ZERO3
    # Drag, Eq. 2.22
    cd_alpha2: float = 0.0
    cd_alpha: float = 0.0
    cd_de2: float = 0.0
    cd_de: float = 0.0
    cd_0: float = 0.0
    cd_eta: tuple[float, float, float] = _ZERO3
    # Pitching moment, Eq. 2.23
    cm_alpha2: float = 0.0
    cm_alpha: float = 0.0
    cm_de: float = 0.0
    cm_0: float = 0.0
    cm_eta: tuple[float, float, float] = _ZERO3
    # Thrust, Eq. 2.24
    ct_alpha3_phi: float = 0.0
    ct_alpha2_phi: float = 0.0
    ct_alpha_phi: float = 0.0
    ct_phi: float = 0.0
    ct_alpha3: float = 0.0
    ct_alpha2: float = 0.0
    ct_alpha: float = 0.0
    ct_0: float = 0.0
    ct_eta: tuple[float, float, float] = _ZERO3
    # Thrust moment arm, Eq. 2.15 [m]
    z_t_m: float = 0.0
    # Generalized modal forces, Eq. 2.6 (Fiorentini form, unverified)
    n_alpha2: tuple[float, float, float] = _ZERO3
    n_alpha: tuple[float, float, float] = _ZERO3
    n_de: tuple[float, float, float] = _ZERO3
    n_0: tuple[float, float, float] = _ZERO3
    n_eta: tuple[tuple[float, float, float], tuple[float, float, float],
                 tuple[float, float, float]] = _ZERO33
    source: str = ""

    def __post_init__(self) -> None:
        for f in fields(self):
            name = f.name
            value = getattr(self, name)
            if name == "source":
                if not isinstance(value, str):
                    raise ValueError(f"source={value!r} is not allowed: must be a str")
                continue
            if name == "n_eta":
                try:
                    rows = tuple(value)
                except TypeError:
                    rows = None
                if rows is None or len(rows) != N_MODES:
                    raise ValueError(f"n_eta={value!r} is not allowed: must be a {N_MODES}x"
                                     f"{N_MODES} nested sequence (row i = mode i, column j = eta_j)")
                new = tuple(_triple(f"n_eta[{i}]", r) for i, r in enumerate(rows))
            elif name.endswith("_eta") or name.startswith("n_"):
                new = _triple(name, value)
            else:
                new = _finite(name, value)
            object.__setattr__(self, name, new)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict (floats, lists, str) of every field plus a ``"schema"`` tag."""
        out: dict[str, Any] = {"schema": _SCHEMA}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "n_eta":
                out[f.name] = [list(r) for r in v]
            elif isinstance(v, tuple):
                out[f.name] = list(v)
            else:
                out[f.name] = v
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "CdmCoefficients":
        """Inverse of :meth:`to_dict`.

        Raises
        ------
        ValueError
            For an unknown schema tag, an unknown key (a typo must not silently become a
            zero coefficient) or a missing key.
        """
        d = dict(data)
        schema = d.pop("schema", _SCHEMA)
        if schema != _SCHEMA:
            raise ValueError(f"schema={schema!r} is not allowed: expected {_SCHEMA!r}")
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(d) - set(names))
        if unknown:
            raise ValueError(f"unknown CdmCoefficients keys {unknown}; allowed: {names}")
        missing = [n for n in names if n not in d]
        if missing:
            raise ValueError(f"missing CdmCoefficients keys {missing}")
        return cls(**d)

    def dispersed(self, *, lift_multiplier: float = 1.0, drag_multiplier: float = 1.0,
                  pitch_moment_multiplier: float = 1.0,
                  thrust_multiplier: float = 1.0) -> "CdmCoefficients":
        """A copy with C_L, C_D, C_M and C_T scaled (dispersion multipliers, issue 6).

        Every coefficient of Eq. 2.21 (``cl_*``), 2.22 (``cd_*``), 2.23 (``cm_*``) and 2.24
        (``ct_*``) is multiplied by its multiplier, so that L, D, the aerodynamic moment
        qbar S cbar C_M and T (with its moment z_T T of Eq. 2.15) scale by it; ``z_t_m`` and the
        generalized modal forces ``n_*`` are kept (their fit does not separate the aerodynamic
        from the propulsive loads).  Multipliers of 1 return the same numbers bit for bit.

        Raises
        ------
        ValueError
            For a multiplier that is not a finite number > 0 (named, with its value).
        """
        k = {"cl_": _positive("lift_multiplier", lift_multiplier),
             "cd_": _positive("drag_multiplier", drag_multiplier),
             "cm_": _positive("pitch_moment_multiplier", pitch_moment_multiplier),
             "ct_": _positive("thrust_multiplier", thrust_multiplier)}
        changes: dict[str, Any] = {}
        for f in fields(self):
            m = k.get(f.name[:3])
            if m is None:
                continue
            v = getattr(self, f.name)
            changes[f.name] = tuple(m * e for e in v) if isinstance(v, tuple) else m * v
        return replace(self, **changes)


# ----------------------------------------------------------------------------------------
# Vehicle and model
# ----------------------------------------------------------------------------------------
def _positive(name: str, value: Any) -> float:
    v = _finite(name, value)
    if v <= 0.0:
        raise ValueError(f"{name}={value!r} is not allowed: must be a finite number > 0")
    return v


@dataclass(frozen=True, slots=True)
class CdmVehicle:
    """Mass properties, reference geometry and environment of the CDM.

    Parameters
    ----------
    mass_kg_m : float
        Mass per unit width m [kg/m], > 0.
    pitch_inertia_kg_m2_m : float
        Pitch moment of inertia per unit width I_yy [kg m^2/m], > 0.
    reference_area_m2_m : float
        Reference area per unit width S [m^2/m], > 0.
    mean_chord_m : float
        Mean aerodynamic chord cbar [m], > 0.
    gravity_m_s2 : float
        Constant gravitational acceleration g [m/s^2], >= 0 (flat-Earth gravity, Eq. 2.1-2.2).
    earth_radius_m : float or None
        Earth radius R_E [m] of the ``V/r`` term of Eq. 2.2 with ``r = R_E + h``; ``None``
        or ``inf`` drops the term (flat Earth, as in Parker et al.).
    atmosphere : str
        Name of the atmosphere model for :func:`hsv_components.physics.atmosphere.atmosphere_function`
        (``"us1976"`` or ``"parker_exponential"``).
    omega_rad_s : sequence of 3 float
        Natural frequencies omega_i of the three bending modes [rad/s], > 0 (Eq. 2.6).
    zeta : sequence of 3 float
        Modal damping ratios zeta_i [-], >= 0 (Eq. 2.6).
    flexible : bool, optional
        If False (rigid CDM) the modal states are frozen at zero: their derivatives are 0
        and the ``eta`` terms do not enter the coefficients.  Default True.
    """

    mass_kg_m: float
    pitch_inertia_kg_m2_m: float
    reference_area_m2_m: float
    mean_chord_m: float
    gravity_m_s2: float
    earth_radius_m: float | None
    atmosphere: str
    omega_rad_s: tuple[float, float, float]
    zeta: tuple[float, float, float]
    flexible: bool = True

    def __post_init__(self) -> None:
        s = object.__setattr__
        for name in ("mass_kg_m", "pitch_inertia_kg_m2_m", "reference_area_m2_m", "mean_chord_m"):
            s(self, name, _positive(name, getattr(self, name)))
        g = _finite("gravity_m_s2", self.gravity_m_s2)
        if g < 0.0:
            raise ValueError(f"gravity_m_s2={self.gravity_m_s2!r} is not allowed: must be >= 0")
        s(self, "gravity_m_s2", g)
        re = self.earth_radius_m
        if re is not None:
            try:
                ref = float(re)
            except (TypeError, ValueError):
                ref = float("nan")
            if math.isnan(ref) or ref <= 0.0:
                raise ValueError(f"earth_radius_m={re!r} is not allowed: must be None, inf "
                                 f"(flat Earth, no V/r term) or a number > 0")
            s(self, "earth_radius_m", None if math.isinf(ref) else ref)
        if not isinstance(self.atmosphere, str):
            raise ValueError(f"atmosphere={self.atmosphere!r} is not allowed: must be a model name")
        atmosphere_function(self.atmosphere)  # ValueError naming atmosphere and the allowed names
        om = _triple("omega_rad_s", self.omega_rad_s)
        if any(w <= 0.0 for w in om):
            raise ValueError(f"omega_rad_s={self.omega_rad_s!r} is not allowed: every entry must be > 0")
        s(self, "omega_rad_s", om)
        ze = _triple("zeta", self.zeta)
        if any(z < 0.0 for z in ze):
            raise ValueError(f"zeta={self.zeta!r} is not allowed: every entry must be >= 0")
        s(self, "zeta", ze)
        if not isinstance(self.flexible, (bool, np.bool_)):
            raise ValueError(f"flexible={self.flexible!r} is not allowed: must be True or False")
        s(self, "flexible", bool(self.flexible))


@dataclass(frozen=True, slots=True)
class CdmModel:
    """A :class:`CdmVehicle` and its :class:`CdmCoefficients`: the ``params`` of :func:`cdm_derivatives`."""

    vehicle: CdmVehicle
    coefficients: CdmCoefficients
    _atm: Callable[[float], tuple[float, float, float, float]] = field(
        init=False, repr=False, compare=False)
    _k: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.vehicle, CdmVehicle):
            raise ValueError(f"vehicle={self.vehicle!r} is not allowed: must be a CdmVehicle")
        if not isinstance(self.coefficients, CdmCoefficients):
            raise ValueError(f"coefficients={self.coefficients!r} is not allowed: "
                             f"must be a CdmCoefficients")
        object.__setattr__(self, "_atm", atmosphere_function(self.vehicle.atmosphere))
        object.__setattr__(self, "_k", _flat_constants(self.vehicle, self.coefficients))

    def atmosphere_state(self, altitude_m: float) -> tuple[float, float, float, float]:
        """(T [K], p [Pa], rho [kg/m^3], a [m/s]) of the vehicle's atmosphere model."""
        return self._atm(altitude_m)


# ----------------------------------------------------------------------------------------
# Hot path
# ----------------------------------------------------------------------------------------
def _groups(c: CdmCoefficients, a: float, e1: float, e2: float, e3: float):
    """Table 2.3 groups (l0, l1, d0, d1, d2, m0, m1, t0, t1) with the eta terms."""
    a2 = a * a
    a3 = a2 * a
    ce = c.cl_eta
    l0 = c.cl_0 + c.cl_alpha * a + ce[0] * e1 + ce[1] * e2 + ce[2] * e3
    ce = c.cd_eta
    d0 = c.cd_0 + c.cd_alpha2 * a2 + c.cd_alpha * a + ce[0] * e1 + ce[1] * e2 + ce[2] * e3
    ce = c.cm_eta
    m0 = c.cm_0 + c.cm_alpha2 * a2 + c.cm_alpha * a + ce[0] * e1 + ce[1] * e2 + ce[2] * e3
    ce = c.ct_eta
    t0 = (c.ct_0 + c.ct_alpha3 * a3 + c.ct_alpha2 * a2 + c.ct_alpha * a
          + ce[0] * e1 + ce[1] * e2 + ce[2] * e3)
    t1 = c.ct_alpha3_phi * a3 + c.ct_alpha2_phi * a2 + c.ct_alpha_phi * a + c.ct_phi
    return l0, c.cl_de, d0, c.cd_de, c.cd_de2, m0, c.cm_de, t0, t1


def _groups_rigid(c: CdmCoefficients, a: float):
    a2 = a * a
    a3 = a2 * a
    return (c.cl_0 + c.cl_alpha * a, c.cl_de,
            c.cd_0 + c.cd_alpha2 * a2 + c.cd_alpha * a, c.cd_de, c.cd_de2,
            c.cm_0 + c.cm_alpha2 * a2 + c.cm_alpha * a, c.cm_de,
            c.ct_0 + c.ct_alpha3 * a3 + c.ct_alpha2 * a2 + c.ct_alpha * a,
            c.ct_alpha3_phi * a3 + c.ct_alpha2_phi * a2 + c.ct_alpha_phi * a + c.ct_phi)


def coefficient_groups(coeffs: CdmCoefficients, alpha: float, eta: Sequence[float] | None = None):
    """The short-hand groups of thesis Table 2.3.

    Parameters
    ----------
    coeffs : CdmCoefficients
    alpha : float
        Angle of attack [rad].
    eta : sequence of 3 float or None
        Modal coordinates eta_1..3 [m]; ``None`` means all zero (rigid).

    Returns
    -------
    tuple of 9 float
        ``(l0, l1, d0, d1, d2, m0, m1, t0, t1)`` [-], so that ``C_L = l0 + l1 de``,
        ``C_D = d0 + d1 de + d2 de^2``, ``C_M = m0 + m1 de``, ``C_T = t0 + t1 phi``::

            l0 = C_L^0 + C_L^a a + sum C_L^eta_j eta_j,           l1 = C_L^de
            d0 = C_D^0 + C_D^a2 a^2 + C_D^a a + sum C_D^eta eta,  d1 = C_D^de, d2 = C_D^de2
            m0 = C_M^0 + C_M^a2 a^2 + C_M^a a + sum C_M^eta eta,  m1 = C_M^de
            t0 = C_T^0 + C_T^a3 a^3 + C_T^a2 a^2 + C_T^a a + sum C_T^eta eta
            t1 = C_T^a3phi a^3 + C_T^a2phi a^2 + C_T^aphi a + C_T^phi
    """
    if eta is None:
        return _groups_rigid(coeffs, alpha)
    return _groups(coeffs, alpha, eta[0], eta[1], eta[2])


def forces(coeffs: CdmCoefficients, vehicle: CdmVehicle, qbar: float, alpha: float,
           delta_e: float, phi: float, eta: Sequence[float] | None = None):
    """Lift, drag, thrust and pitching moment of the CDM (thesis Eq. 2.12--2.15).

    Parameters
    ----------
    coeffs : CdmCoefficients
    vehicle : CdmVehicle
        Supplies S, cbar and ``flexible`` (rigid vehicles ignore ``eta``).
    qbar : float
        Dynamic pressure 0.5 rho V^2 [Pa].
    alpha, delta_e : float
        Angle of attack and elevator deflection [rad].
    phi : float
        Fuel-to-air (equivalence) ratio [-].
    eta : sequence of 3 float or None
        Modal coordinates [m].

    Returns
    -------
    (lift_N_m, drag_N_m, thrust_N_m, pitch_moment_N_m_m) : tuple of float
        ``L = qbar S C_L`` (2.12), ``D = qbar S C_D`` (2.13), ``T = qbar S C_T`` (2.14),
        ``M_y = z_T T + qbar S cbar C_M`` (2.15), per unit width.
    """
    if eta is None or not vehicle.flexible:
        l0, l1, d0, d1, d2, m0, m1, t0, t1 = _groups_rigid(coeffs, alpha)
    else:
        l0, l1, d0, d1, d2, m0, m1, t0, t1 = _groups(coeffs, alpha, eta[0], eta[1], eta[2])
    qs = qbar * vehicle.reference_area_m2_m
    thrust = qs * (t0 + t1 * phi)
    moment = coeffs.z_t_m * thrust + qs * vehicle.mean_chord_m * (m0 + m1 * delta_e)
    return (qs * (l0 + l1 * delta_e), qs * (d0 + (d1 + d2 * delta_e) * delta_e), thrust, moment)


def modal_forces(coeffs: CdmCoefficients, qbar: float, alpha: float, delta_e: float,
                 eta: Sequence[float] | None = None):
    """Generalized modal forces N_1..3 of Eq. 2.6 [m/s^2] (Fiorentini form, see CdmCoefficients).

    ``N_i = qbar (n_alpha2[i] a^2 + n_alpha[i] a + n_de[i] de + n_0[i] + sum_j n_eta[i][j] eta_j)``
    with ``qbar`` [Pa], angles [rad] and ``eta`` [m] (``None``: zero).
    """
    a2 = alpha * alpha
    na2, na, nd, n0, ne = coeffs.n_alpha2, coeffs.n_alpha, coeffs.n_de, coeffs.n_0, coeffs.n_eta
    if eta is None:
        e1 = e2 = e3 = 0.0
    else:
        e1, e2, e3 = eta[0], eta[1], eta[2]
    out = []
    for i in range(N_MODES):
        r = ne[i]
        out.append(qbar * (na2[i] * a2 + na[i] * alpha + nd[i] * delta_e + n0[i]
                           + r[0] * e1 + r[1] * e2 + r[2] * e3))
    return out[0], out[1], out[2]


def cdm_derivatives(t: float, x, u, vehicle_and_coeffs: CdmModel) -> np.ndarray:
    """State derivative of the CDM, thesis Eq. 2.1--2.6 with the CDM forces (V-form).

    Parameters
    ----------
    t : float
        Time [s] (unused: the model is autonomous; python-control ``f(t, x, u, params)``).
    x : array_like, shape (11,)
        State, see :mod:`hsv_components.state` (V m/s, alpha rad, Q rad/s, h m, theta rad,
        eta_i m, eta_i_dot m/s).
    u : array_like, shape (2,)
        Inputs ``[elevator_rad, fuel_air_ratio]``.
    vehicle_and_coeffs : CdmModel

    Returns
    -------
    ndarray, shape (11,)
        With ``gamma = theta - alpha``, ``qbar = 0.5 rho(h) V^2`` and ``r = R_E + h``::

            V_dot     = (T cos a - D)/m - g sin(gamma)                               (2.1)
            alpha_dot = -(T sin a + L)/(m V) + Q + (g/V - V/r) cos(gamma)            (2.2)
            Q_dot     = M_y / I_yy                                                    (2.3)
            h_dot     = V sin(gamma)                                                  (2.4)
            theta_dot = Q                                                             (2.5)
            eta_i_ddot = -2 zeta_i w_i eta_i_dot - w_i^2 eta_i + N_i                  (2.6)

        The ``V/r`` term is absent when ``earth_radius_m`` is None.  For a rigid vehicle
        (``flexible=False``) the six modal derivatives are 0 and eta does not enter
        the forces.
    """
    out = np.empty(N_STATES)
    k = vehicle_and_coeffs._k
    if _CDM_KERNEL:
        xa = x if (type(x) is np.ndarray and x.dtype == np.float64) else np.asarray(x, dtype=float)
        ua = u if (type(u) is np.ndarray and u.dtype == np.float64) else np.asarray(u, dtype=float)
        _CDM_KERNEL["cdm_derivatives_flat"](k, xa, ua, out)
    else:
        cdm_derivatives_flat(k, [float(v) for v in x], [float(v) for v in u], out)
    return out


# Flat constant vector of a CdmModel (indices _C_*), for the one-source compiled kernel
# (hsv_components.jit): the same arithmetic in plain Python or compiled.
(_C_S, _C_CBAR, _C_M, _C_I, _C_G, _C_RE, _C_CURV, _C_FLEX, _C_ATM, _C_CL_A, _C_CL_DE, _C_CL_0,
 _C_CD_A2, _C_CD_A, _C_CD_DE2, _C_CD_DE, _C_CD_0, _C_CM_A2, _C_CM_A, _C_CM_DE, _C_CM_0,
 _C_CT_A3P, _C_CT_A2P, _C_CT_AP, _C_CT_P, _C_CT_A3, _C_CT_A2, _C_CT_A, _C_CT_0, _C_ZT) = range(30)
_C_CL_ETA, _C_CD_ETA, _C_CM_ETA, _C_CT_ETA = 30, 33, 36, 39
_C_N_A2, _C_N_A, _C_N_DE, _C_N_0, _C_N_ETA = 42, 45, 48, 51, 54  # N_ETA: 9 values, row-major
_C_OMEGA, _C_ZETA = 63, 66
_N_C = 69


def _flat_constants(veh: "CdmVehicle", c: "CdmCoefficients") -> np.ndarray:
    from ..physics.atmosphere import ATMOSPHERE_CODES
    k = [0.0] * _N_C
    k[_C_S], k[_C_CBAR] = veh.reference_area_m2_m, veh.mean_chord_m
    k[_C_M], k[_C_I], k[_C_G] = veh.mass_kg_m, veh.pitch_inertia_kg_m2_m, veh.gravity_m_s2
    k[_C_RE] = veh.earth_radius_m if veh.earth_radius_m is not None else 1.0
    k[_C_CURV] = 1.0 if veh.earth_radius_m is not None else 0.0
    k[_C_FLEX] = 1.0 if veh.flexible else 0.0
    k[_C_ATM] = float(ATMOSPHERE_CODES[veh.atmosphere])
    scalars = (c.cl_alpha, c.cl_de, c.cl_0, c.cd_alpha2, c.cd_alpha, c.cd_de2, c.cd_de, c.cd_0,
               c.cm_alpha2, c.cm_alpha, c.cm_de, c.cm_0, c.ct_alpha3_phi, c.ct_alpha2_phi,
               c.ct_alpha_phi, c.ct_phi, c.ct_alpha3, c.ct_alpha2, c.ct_alpha, c.ct_0, c.z_t_m)
    k[_C_CL_A:_C_ZT + 1] = scalars
    for base, vals in ((_C_CL_ETA, c.cl_eta), (_C_CD_ETA, c.cd_eta), (_C_CM_ETA, c.cm_eta),
                       (_C_CT_ETA, c.ct_eta), (_C_N_A2, c.n_alpha2), (_C_N_A, c.n_alpha),
                       (_C_N_DE, c.n_de), (_C_N_0, c.n_0), (_C_OMEGA, veh.omega_rad_s),
                       (_C_ZETA, veh.zeta)):
        k[base:base + 3] = vals
    k[_C_N_ETA:_C_N_ETA + 9] = [v for row in c.n_eta for v in row]
    return np.array(k)


def cdm_derivatives_flat(k, x, u, out) -> None:
    """Eq. 2.1--2.6 with the CDM forces into ``out``: the arithmetic of :func:`cdm_derivatives`
    on the flat constants ``k`` of a :class:`CdmModel` (plain Python or compiled)."""
    v = x[_V]
    a = x[_A]
    q = x[_Q]
    h = x[_H]
    gam = x[_TH] - a
    de = u[_DE]
    phi = u[_PHI]
    if k[_C_ATM] == 0.0:
        rho = us1976_state(h)[2]
    else:
        rho = parker_exponential_state(h)[2]
    qbar = 0.5 * rho * v * v
    a2 = a * a
    a3 = a2 * a
    flex = k[_C_FLEX] != 0.0
    if flex:
        e1, e2, e3 = x[_E1], x[_E2], x[_E3]
    else:
        e1 = e2 = e3 = 0.0
    l0 = (k[_C_CL_0] + k[_C_CL_A] * a + k[_C_CL_ETA] * e1 + k[_C_CL_ETA + 1] * e2
          + k[_C_CL_ETA + 2] * e3)
    d0 = (k[_C_CD_0] + k[_C_CD_A2] * a2 + k[_C_CD_A] * a + k[_C_CD_ETA] * e1
          + k[_C_CD_ETA + 1] * e2 + k[_C_CD_ETA + 2] * e3)
    m0 = (k[_C_CM_0] + k[_C_CM_A2] * a2 + k[_C_CM_A] * a + k[_C_CM_ETA] * e1
          + k[_C_CM_ETA + 1] * e2 + k[_C_CM_ETA + 2] * e3)
    t0 = (k[_C_CT_0] + k[_C_CT_A3] * a3 + k[_C_CT_A2] * a2 + k[_C_CT_A] * a
          + k[_C_CT_ETA] * e1 + k[_C_CT_ETA + 1] * e2 + k[_C_CT_ETA + 2] * e3)
    t1 = k[_C_CT_A3P] * a3 + k[_C_CT_A2P] * a2 + k[_C_CT_AP] * a + k[_C_CT_P]
    qs = qbar * k[_C_S]
    thrust = qs * (t0 + t1 * phi)
    drag = qs * (d0 + (k[_C_CD_DE] + k[_C_CD_DE2] * de) * de)
    lift = qs * (l0 + k[_C_CL_DE] * de)
    moment = k[_C_ZT] * thrust + qs * k[_C_CBAR] * (m0 + k[_C_CM_DE] * de)
    m = k[_C_M]
    g = k[_C_G]
    sa = math.sin(a)
    ca = math.cos(a)
    sg = math.sin(gam)
    cg = math.cos(gam)
    grav = g / v
    if k[_C_CURV] != 0.0:
        grav -= v / (k[_C_RE] + h)
    out[_V] = (thrust * ca - drag) / m - g * sg
    out[_A] = -(thrust * sa + lift) / (m * v) + q + grav * cg
    out[_Q] = moment / k[_C_I]
    out[_H] = v * sg
    out[_TH] = q
    if flex:
        for i in range(3):
            j = _C_N_ETA + 3 * i
            n = qbar * (k[_C_N_A2 + i] * a2 + k[_C_N_A + i] * a + k[_C_N_DE + i] * de
                        + k[_C_N_0 + i] + k[j] * e1 + k[j + 1] * e2 + k[j + 2] * e3)
            w = k[_C_OMEGA + i]
            ed = x[_ED1 + 2 * i]
            out[_E1 + 2 * i] = ed
            out[_ED1 + 2 * i] = -2.0 * k[_C_ZETA + i] * w * ed - w * w * x[_E1 + 2 * i] + n
    else:
        for i in range(5, 11):
            out[i] = 0.0


def cdm_derivatives_aux(k, aux, x, u, out) -> None:
    """:func:`cdm_derivatives_flat` in the (k, aux, x, u, out) form of the integrators."""
    cdm_derivatives_flat(k, x, u, out)


def _compile_cdm_kernel() -> dict:
    from ..physics import atmosphere
    from ..integrators import rk4_advance
    from ..jit import compile_kernel
    bindings = dict(atmosphere.KERNEL_VARIANTS)
    bindings["model_derivatives"] = cdm_derivatives_aux
    from ..integrators import KERNEL_FUNCTIONS
    return compile_kernel([cdm_derivatives_flat, cdm_derivatives_aux, rk4_advance, *KERNEL_FUNCTIONS]
                          + list(atmosphere.KERNEL_HELPERS), bindings, tag="cdm")


def cdm_advance(model: "CdmModel", x, u, h_s: float, h_max_s: float | None = None) -> np.ndarray:
    """The CDM state after ``h_s`` seconds with ``u`` held (RK4 in equal steps <= ``h_max_s``,
    default :data:`hsv_components.integrators.DEFAULT_H_MAX_S`), landing exactly on ``h_s``."""
    from ..integrators import DEFAULT_H_MAX_S, bind_rk4, substeps
    if not (h_s > 0.0 and math.isfinite(h_s)):
        raise ValueError(f"cdm_advance: h_s={h_s!r} must be a finite number > 0")
    n = substeps(h_s, DEFAULT_H_MAX_S if h_max_s is None else h_max_s)
    out = np.empty(N_STATES)
    if _CDM_KERNEL:
        _CDM_KERNEL["rk4_advance"](model._k, model._k, np.array(x, dtype=float),
                                   np.array(u, dtype=float), h_s, n, out)
    else:
        res = [0.0] * N_STATES
        bind_rk4(cdm_derivatives_aux)(model._k, None, [float(v) for v in x],
                                      [float(v) for v in u], h_s, n, res)
        out[:] = res
    return out


def cdm_advance_adaptive(model: "CdmModel", x, u, h_s: float, rtol: float = 1e-8, h_try_s: float = 0.0,
                         h_max_s: float | None = None, pair: str | None = None,
                         ) -> tuple[np.ndarray, float, tuple[int, int, int]]:
    """The CDM state after ``h_s`` with ``u`` held by the error-controlled embedded Runge--Kutta
    integrator (:mod:`hsv_components.integrators`, the truth model's too;
    ``pair`` a key of :data:`hsv_components.integrators.PAIRS`, default Dormand--Prince 5(4));
    returns (state, next step, (accepted, rejected, evaluations))."""
    from ..integrators import (ADAPTIVE_H_MAX_S, DEFAULT_PAIR, adaptive_atol, bind_pair,
                               embedded_pair)
    if not (h_s > 0.0 and math.isfinite(h_s)):
        raise ValueError(f"cdm_advance_adaptive: h_s={h_s!r} must be a finite number > 0")
    if not (0.0 < rtol < 1.0):
        raise ValueError(f"cdm_advance_adaptive: rtol={rtol!r} must be in (0, 1)")
    tab = embedded_pair(DEFAULT_PAIR if pair is None else pair)
    h_max = ADAPTIVE_H_MAX_S if h_max_s is None else h_max_s
    atol = adaptive_atol(rtol)
    out = np.empty(N_STATES)
    if _CDM_KERNEL:
        stats = np.zeros(3)
        h_next = _CDM_KERNEL[tab.function](model._k, model._k, np.array(x, dtype=float),
                                           np.array(u, dtype=float), h_s, rtol, atol, h_try_s, h_max, out, stats)
    else:
        res, stats = [0.0] * N_STATES, [0.0, 0.0, 0.0]
        h_next = bind_pair(cdm_derivatives_aux, tab.key)(model._k, None, [float(v) for v in x],
                                                         [float(v) for v in u], h_s, rtol, atol.tolist(),
                                                         h_try_s, h_max, res, stats)
        out[:] = res
    return out, float(h_next), (int(stats[0]), int(stats[1]), int(stats[2]))


_CDM_KERNEL: dict = {}


def compact_coefficients(model: CdmModel, mach: float, altitude_m: float, alpha: float,
                         eta: Sequence[float] | None = None):
    """The variables c0..c10 of the compact CDM, thesis Eq. 2.30--2.40 (c5 sign-corrected).

    Parameters
    ----------
    model : CdmModel
    mach : float
        Mach number M = V / v_s [-], > 0.
    altitude_m : float
        Altitude h [m]; gives rho and the speed of sound v_s of the model's atmosphere.
    alpha : float
        Angle of attack [rad].
    eta : sequence of 3 float or None
        Modal coordinates [m] (ignored for a rigid vehicle).

    Returns
    -------
    tuple of 11 float
        With ``qbar = 0.5 rho (M v_s)^2``, ``k = qbar S/(m v_s)`` [1/s] and
        ``kq = qbar S / I_yy`` [1/(m s^2)]::

            c0 = k (t0 cos a - d0)     (2.30)    c1 = k t1        (2.31)
            c2 = k d1                  (2.32)    c3 = k d2        (2.33)
            c4 = g / v_s               (2.34)
            c5 = k/M (t0 sin a + l0)   (2.35, CORRECTED: the thesis prints t0 sin a - l0)
            c6 = k/M l1                (2.36)    c7 = v_s / r     (2.37), r = R_E + h
            c8 = kq (z_T t0 + cbar m0) (2.38)    c9 = kq z_T t1   (2.39)
            c10 = kq cbar m1           (2.40)

        ``c7 = 0`` when ``earth_radius_m`` is None (flat Earth).

    Notes
    -----
    Correction of Eq. 2.35 (inherited from Eq. 2.26, which writes ``+L`` in alpha_dot):
    lift raises the flight-path angle and lowers ``alpha_dot`` (Eq. 2.2 has ``-L``), and
    ``t0 sin a`` and ``l0`` are both parts of the same normal force ``T sin a + L``; with
    ``t0 sin a - l0`` the compact form disagrees with Eq. 2.2
    (a sign slip of the printed Eq. 2.35, re-derived here from Eq. 2.2).  The thesis calls c4 and
    c7 constant and c5 a function of alpha only; here v_s = v_s(h), so c4 varies with altitude,
    c7 with ``r = R_E + h``, and c5, c6 (proportional to qbar/M) also with Mach and altitude.
    """
    veh = model.vehicle
    if not mach > 0.0:
        raise ValueError(f"mach={mach!r} is not allowed: must be > 0")
    _, _, rho, vs = model._atm(altitude_m)
    if eta is None or not veh.flexible:
        l0, l1, d0, d1, d2, m0, m1, t0, t1 = _groups_rigid(model.coefficients, alpha)
    else:
        l0, l1, d0, d1, d2, m0, m1, t0, t1 = _groups(model.coefficients, alpha,
                                                     eta[0], eta[1], eta[2])
    v = mach * vs
    qs = 0.5 * rho * v * v * veh.reference_area_m2_m
    k = qs / (veh.mass_kg_m * vs)
    km = k / mach
    kq = qs / veh.pitch_inertia_kg_m2_m
    zt = model.coefficients.z_t_m
    cbar = veh.mean_chord_m
    c7 = 0.0 if veh.earth_radius_m is None else vs / (veh.earth_radius_m + altitude_m)
    return (k * (t0 * math.cos(alpha) - d0), k * t1, k * d1, k * d2, veh.gravity_m_s2 / vs,
            km * (t0 * math.sin(alpha) + l0), km * l1, c7,
            kq * (zt * t0 + cbar * m0), kq * zt * t1, kq * cbar * m1)


def compact_derivatives(model: CdmModel, mach: float, gamma: float, alpha: float, q: float,
                        altitude_m: float, delta_e: float, phi: float,
                        eta: Sequence[float] | None = None):
    """Sign-corrected compact CDM (thesis Eq. 2.41--2.43 and 4.8--4.9).

    Parameters
    ----------
    model : CdmModel
    mach : float
        Mach number [-].
    gamma : float
        Flight-path angle theta - alpha [rad].
    alpha : float
        Angle of attack [rad].
    q : float
        Pitch rate Q [rad/s].
    altitude_m : float
        Altitude [m].
    delta_e : float
        Elevator [rad].
    phi : float
        Fuel-to-air ratio [-].
    eta : sequence of 3 float or None
        Modal coordinates [m].

    Returns
    -------
    (mach_dot [1/s], gamma_dot [rad/s], alpha_dot [rad/s], q_dot [rad/s^2])
        ::

            M_dot     = c0 + c1 phi cos a - c2 de - c3 de^2 - c4 sin(gamma)
            gamma_dot = c5 + (c1/M) phi sin a + c6 de - (c4/M) cos(gamma) + c7 M cos(gamma)
            alpha_dot = Q - gamma_dot
            Q_dot     = c8 + c9 phi + c10 de

    Notes
    -----
    Corrections against the thesis (sign slips, each re-derived from the equations of motion, Eq. 2.2):

    * Eq. 2.41 / 4.3 / 4.8 print ``+c2 de + c3 de^2``; these are drag terms with c2, c3
      defined as positive drag coefficients (2.32--2.33), so they enter with ``-``.
    * Eq. 4.9 prints ``-c6 de``; elevator lift raises gamma_dot, so ``+c6 de``
      (equivalently Eq. 2.42 / 4.4 print ``+c6 de`` in alpha_dot where it must be ``-``).
    * c5 uses ``t0 sin a + l0`` (Eq. 2.35, see :func:`compact_coefficients`).

    ``M_dot = V_dot / v_s`` treats the speed of sound as constant, as Eq. 2.7 does: the
    term ``-M (dv_s/dh) h_dot / v_s`` of the exact derivative of ``V / v_s(h)`` is omitted.
    """
    c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10 = compact_coefficients(
        model, mach, altitude_m, alpha, eta)
    cg = math.cos(gamma)
    mach_dot = c0 + c1 * phi * math.cos(alpha) - c2 * delta_e - c3 * delta_e * delta_e \
        - c4 * math.sin(gamma)
    gamma_dot = (c5 + c1 / mach * phi * math.sin(alpha) + c6 * delta_e - c4 / mach * cg
                 + c7 * mach * cg)
    return mach_dot, gamma_dot, q - gamma_dot, c8 + c9 * phi + c10 * delta_e


# ----------------------------------------------------------------------------------------
# Parker et al. (2007) rigid set
# Parker, Serrani, Yurkovich, Bolender, Doman, J. Guid. Control Dyn. 30(3), 2007, as transcribed in
# public MATLAB codes: S1 = GitHub adam-yarrow/ECEN5738-Project, S2 = GitHub
# unm-hscl/vigsiv-CSS-L-STOC-ECF (with a published linearization), S3 = a third copy, HFVParams.m.
# ----------------------------------------------------------------------------------------
#: Dynamic pressure at which the Parker thrust polynomial is given [Pa]: 2000 psf
#: (the nominal operating point of the Parker table, h = 85,000 ft and V = 7702.08 ft/s, as in S2).
PARKER_THRUST_QBAR_PA: float = 2000.0 * PSF
#: Reference area of the Parker CDM [m^2/m]: 17 ft^2/ft (S1--S3).
PARKER_REFERENCE_AREA_M2_M: float = 17.0 * FT2_PER_FT


def parker_2007_coefficients() -> CdmCoefficients:
    """The rigid CDM coefficients of Parker et al. (2007), SI, as transcribed in S1--S3.

    Aerodynamic coefficients (dimensionless, per rad^k) as tabulated there, with
    ``C_M^0 = +0.18979`` (S1, S2; S3's minus sign is the outlier, see its table) and
    ``c_e = C_M^de = -1.2897``.  The thrust fit is published as a force per unit width,
    ``T = (b1 phi + b2) a^3 + (b3 phi + b4) a^2 + (b5 phi + b6) a + (b7 phi + b8)`` [lbf/ft]
    at the nominal ``qbar = 2000 psf``; it is turned into coefficients ``C_T = T /(qbar S)``
    with ``qbar = 2000 psf`` and ``S = 17 ft^2/ft``, i.e. ``C_T^(k) = b_k / 34000``::

        ct_alpha3_phi = b1, ct_alpha3 = b2, ct_alpha2_phi = b3, ct_alpha2 = b4,
        ct_alpha_phi = b5, ct_alpha = b6, ct_phi = b7, ct_0 = b8   (each / (qbar_ref S))

    so that the CDM thrust scales with the dynamic pressure away from 2000 psf, as Eq. 2.14
    has it (an assumption: Parker's betas depend on the flight condition, and the public
    transcriptions S1--S3 keep T at its 2000-psf value instead).  At the 2000-psf trim both
    give the same forces, trim and short-period/zero values, but not the same phugoid: with
    ``T = qbar S C_T`` the thrust-speed derivative cancels the drag damping (phugoid
    -1.8e-5 +- 0.0393j rad/s), with constant thrust it is -8.2e-4 +- 0.0423j, the value of
    a recomputation of the rigid Parker trim (see tests/hsv_components/test_cdm.py).
    ``z_T = 8.36 ft`` (S1--S3).  All eta and modal-force coefficients are 0 (rigid).
    """
    betas_lbf_ft = (-3.7693e5, -3.7225e4, 2.6814e4, -1.7277e4,  # b1..b4, Parker table
                    3.5542e4, -2.4216e3, 6.3785e3, -1.0090e2)  # b5..b8
    norm = PARKER_THRUST_QBAR_PA * PARKER_REFERENCE_AREA_M2_M  # N/m
    b = [bk * LBF_PER_FT / norm for bk in betas_lbf_ft]
    return CdmCoefficients(
        cl_alpha=4.6773,       # Parker:    C_L^alpha [1/rad]
        cl_de=0.76224,         # Parker:    C_L^de [1/rad]
        cl_0=-0.018714,        # Parker:    C_L^0
        cd_alpha2=5.8224,      # Parker:    C_D^alpha^2 [1/rad^2]
        cd_alpha=-0.045315,    # Parker:    C_D^alpha [1/rad]
        cd_de2=0.81993,        # Parker:    C_D^de^2 [1/rad^2]
        cd_de=2.7699e-4,       # Parker:    C_D^de [1/rad]
        cd_0=0.010131,         # Parker:    C_D^0
        cm_alpha2=6.2926,      # Parker:    C_M^alpha^2 [1/rad^2]
        cm_alpha=2.1335,       # Parker:    C_M^alpha [1/rad]
        cm_de=-1.2897,         # Parker:    c_e [1/rad]
        cm_0=0.18979,          # Parker:    C_M^0 (+ sign, S1 and S2)
        ct_alpha3_phi=b[0], ct_alpha3=b[1], ct_alpha2_phi=b[2], ct_alpha2=b[3],
        ct_alpha_phi=b[4], ct_alpha=b[5], ct_phi=b[6], ct_0=b[7],
        z_t_m=8.36 * FT,       # Parker: z_T = 8.36 ft
        source=("Parker, Serrani, Yurkovich, Bolender, Doman 2007 rigid CDM as transcribed in "
                "public MATLAB codes (GitHub adam-yarrow/ECEN5738-Project, "
                "unm-hscl/vigsiv-CSS-L-STOC-ECF; C_M^0 = +0.18979); thrust betas divided by "
                "qbar = 2000 psf and S = 17 ft^2/ft"),
    )


def parker_2007_vehicle(**overrides: Any) -> CdmVehicle:
    """The Parker et al. (2007) CDM vehicle in SI (the values of the transcriptions S1--S3).

    Defaults: ``m = 300 slug/ft`` (S1--S3), ``I_yy = 5e5 slug ft^2/ft`` (S1; S2's published
    matrices need it), ``S = 17 ft^2/ft`` and ``cbar = 17 ft`` (S1--S3), ``g = 32.174 ft/s^2``
    (S1--S3 use 32.17, 32.17405 and 32.2; see the tests for the sensitivity), flat
    Earth (``earth_radius_m=None``, as in S1--S3), the exponential density
    ``"parker_exponential"`` (S1--S3), rigid (``flexible=False``).  The mode data are
    only placeholders for a rigid vehicle: ``omega = 21.17, 53.92, 109.1 rad/s`` and
    ``zeta = 0.02`` are UNVERIFIED recollections of the Parker/Fiorentini values.

    Parameters
    ----------
    **overrides
        Any :class:`CdmVehicle` field, e.g. ``mass_kg_m=147.9 * units.SLUG_PER_FT``.
    """
    kwargs: dict[str, Any] = dict(
        mass_kg_m=300.0 * SLUG_PER_FT,
        pitch_inertia_kg_m2_m=5.0e5 * SLUG_FT2_PER_FT,
        reference_area_m2_m=PARKER_REFERENCE_AREA_M2_M,
        mean_chord_m=17.0 * FT,
        gravity_m_s2=32.174 * FT,
        earth_radius_m=None,
        atmosphere="parker_exponential",
        omega_rad_s=(21.17, 53.92, 109.1),
        zeta=(0.02, 0.02, 0.02),
        flexible=False,
    )
    allowed = [f.name for f in fields(CdmVehicle)]
    unknown = sorted(set(overrides) - set(allowed))
    if unknown:
        raise ValueError(f"unknown CdmVehicle fields {unknown}; allowed: {allowed}")
    kwargs.update(overrides)
    return CdmVehicle(**kwargs)


def parker_2007_model(**vehicle_overrides: Any) -> CdmModel:
    """``CdmModel(parker_2007_vehicle(**vehicle_overrides), parker_2007_coefficients())``."""
    return CdmModel(parker_2007_vehicle(**vehicle_overrides), parker_2007_coefficients())


# ----------------------------------------------------------------------------------------
# Trim
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class CdmTrim:
    """A trim of the CDM (steady flight at constant V and gamma, Q = 0).

    Attributes
    ----------
    velocity_m_s, altitude_m, gamma_rad : float
        The requested condition [m/s, m, rad].
    alpha_rad, elevator_rad, fuel_air_ratio : float
        Trim angle of attack [rad], elevator [rad], fuel-to-air ratio [-].
    eta_m : tuple of 3 float
        Static modal deflections N_i / omega_i^2 [m] (zeros for a rigid vehicle).
    mach : float
        V / v_s(h) [-].
    dynamic_pressure_Pa : float
        0.5 rho V^2 [Pa].
    state : tuple of 11 float
        The trim state (theta = alpha + gamma, Q = 0, modal rates 0).
    inputs : tuple of 2 float
        ``(elevator_rad, fuel_air_ratio)``.
    state_derivative : tuple of 11 float
        :func:`cdm_derivatives` at the trim: all ~0 except ``h_dot = V sin(gamma)``.
    scaled_residual : float
        Max-norm of the scaled residuals the solver drove to zero (see :func:`trim_cdm`).
    within_limits : bool
        Whether the inputs are inside thesis Table 2.1.
    nfev : int
        Residual evaluations used.
    """

    velocity_m_s: float
    altitude_m: float
    gamma_rad: float
    alpha_rad: float
    elevator_rad: float
    fuel_air_ratio: float
    eta_m: tuple[float, float, float]
    mach: float
    dynamic_pressure_Pa: float
    state: tuple[float, ...]
    inputs: tuple[float, float]
    state_derivative: tuple[float, ...]
    scaled_residual: float
    within_limits: bool
    nfev: int

    @property
    def x(self) -> np.ndarray:
        """The trim state as a new numpy array (11,)."""
        return np.array(self.state)

    @property
    def u(self) -> np.ndarray:
        """The trim input as a new numpy array (2,)."""
        return np.array(self.inputs)


def _limit_violations(delta_e: float, phi: float) -> list[tuple[str, float, float, float, str]]:
    """The inputs outside thesis Table 2.1 as (name, value, lower, upper, sentence) tuples."""
    out = []
    lo, hi = ELEVATOR_LIMITS_RAD
    if not lo <= delta_e <= hi:
        out.append(("elevator_rad", delta_e, lo, hi,
                    f"elevator delta_e={delta_e:.6g} rad ({delta_e / DEG:.6g} deg), outside the "
                    f"allowed range [{lo / DEG:g}, {hi / DEG:g}] deg = [{lo:.6g}, {hi:.6g}] rad"))
    lo, hi = FUEL_AIR_RATIO_LIMITS
    if not lo <= phi <= hi:
        out.append(("fuel_air_ratio", phi, lo, hi,
                    f"fuel_air_ratio phi={phi:.6g}, outside the allowed range [{lo:g}, {hi:g}]"))
    return out


def trim_cdm(model: CdmModel, velocity_m_s: float, altitude_m: float, gamma_rad: float = 0.0,
             enforce_limits: bool = True, initial_guess: Sequence[float] | None = None,
             tol: float = 1e-10) -> CdmTrim:
    """Trim the CDM at airspeed, altitude and flight-path angle (Q = 0, modal rates 0).

    Unknowns: ``alpha``, ``delta_e``, ``phi`` and, for a flexible vehicle, the static
    ``eta_i``.  Scaled residuals (all dimensionless or in m, of order one for an order-one
    imbalance), solved with :func:`scipy.optimize.least_squares` (Levenberg--Marquardt)::

        V_dot / g,   gamma_dot V / g,   Q_dot I_yy / (qbar S cbar),
        eta_i - N_i / omega_i^2  [m]   (flexible only)

    Parameters
    ----------
    model : CdmModel
    velocity_m_s : float
        Airspeed V [m/s], > 0.
    altitude_m : float
        Altitude h [m] (inside the atmosphere model's range).
    gamma_rad : float, optional
        Flight-path angle [rad].
    enforce_limits : bool, optional
        If True (default) raise :class:`TrimError` when the trim inputs are outside thesis
        Table 2.1 (delta_e in [-15, 15] deg, phi in [0.1, 1.1]).  The solve itself never
        uses the limits.
    initial_guess : (alpha_rad, elevator_rad, fuel_air_ratio), optional
        Starting point; by default alpha from the lift balance, delta_e from the
        aerodynamic moment balance and phi = 0.5.
    tol : float, optional
        Required max-norm of the scaled residuals.

    Returns
    -------
    CdmTrim

    Raises
    ------
    TrimError
        If the solver does not reach ``tol`` (no trim found) or ends at |alpha| >= 90 deg,
        or with ``enforce_limits``
        if an input is outside its range (the message names it, its value and the range).
    ValueError
        For a non-positive velocity.
    """
    veh = model.vehicle
    c = model.coefficients
    v = _positive("velocity_m_s", velocity_m_s)
    h = _finite("altitude_m", altitude_m)
    gam = _finite("gamma_rad", gamma_rad)
    _, _, rho, vs = model._atm(h)
    qbar = 0.5 * rho * v * v
    qs = qbar * veh.reference_area_m2_m
    m = veh.mass_kg_m
    g = veh.gravity_m_s2
    gscale = g if g > 0.0 else 1.0
    grav = g / v - (0.0 if veh.earth_radius_m is None else v / (veh.earth_radius_m + h))
    flex = veh.flexible
    w2 = [w * w for w in veh.omega_rad_s]
    sg, cg = math.sin(gam), math.cos(gam)
    cbar = veh.mean_chord_m

    def residual(z):
        a, de, phi = z[0], z[1], z[2]
        if flex:
            eta = (z[3], z[4], z[5])
            l0, l1, d0, d1, d2, m0, m1, t0, t1 = _groups(c, a, *eta)
        else:
            l0, l1, d0, d1, d2, m0, m1, t0, t1 = _groups_rigid(c, a)
        thrust = qs * (t0 + t1 * phi)
        drag = qs * (d0 + (d1 + d2 * de) * de)
        lift = qs * (l0 + l1 * de)
        moment = c.z_t_m * thrust + qs * cbar * (m0 + m1 * de)
        vdot = (thrust * math.cos(a) - drag) / m - g * sg
        gdot = (thrust * math.sin(a) + lift) / (m * v) - grav * cg
        out = [vdot / gscale, gdot * v / gscale, moment / (qs * cbar)]
        if flex:
            n = modal_forces(c, qbar, a, de, eta)
            out += [eta[i] - n[i] / w2[i] for i in range(N_MODES)]
        return out

    if initial_guess is None:
        cl_need = (m * (grav * cg) * v) / qs if qs > 0.0 else 0.0
        a0 = (cl_need - c.cl_0) / c.cl_alpha if c.cl_alpha != 0.0 else 0.02
        a0 = min(max(a0, -0.2), 0.2)
        m0 = c.cm_0 + c.cm_alpha2 * a0 * a0 + c.cm_alpha * a0
        de0 = -m0 / c.cm_de if c.cm_de != 0.0 else 0.0
        de0 = min(max(de0, -0.5), 0.5)
        z0 = [a0, de0, 0.5]
    else:
        if len(initial_guess) != 3:
            raise ValueError(f"initial_guess={initial_guess!r} is not allowed: must be "
                             f"(alpha_rad, elevator_rad, fuel_air_ratio)")
        z0 = [float(initial_guess[0]), float(initial_guess[1]), float(initial_guess[2])]
    x_scale = [0.01, 0.01, 0.1]
    if flex:
        z0 += [0.0, 0.0, 0.0]
        x_scale += [1e-3, 1e-3, 1e-3]
    condition = f"V={v:.6g} m/s, h={h:.6g} m, gamma={gam:.6g} rad"
    try:
        sol = scipy.optimize.least_squares(residual, z0, method="lm", x_scale=x_scale,
                                           xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
    except (ValueError, ArithmeticError) as exc:
        raise TrimError(f"CDM trim failed at {condition}: {exc}") from exc
    res = float(np.max(np.abs(sol.fun)))
    if not (np.all(np.isfinite(sol.x)) and res <= tol):
        raise TrimError(f"CDM trim did not converge at {condition}: max scaled residual "
                        f"{res:.3g} > tol={tol:.3g} after {sol.nfev} evaluations "
                        f"({sol.message}); last alpha={sol.x[0]:.6g} rad, "
                        f"delta_e={sol.x[1]:.6g} rad, phi={sol.x[2]:.6g}")
    a, de, phi = (float(val) for val in sol.x[:3])
    if not abs(a) < 0.5 * math.pi:
        raise TrimError(f"CDM trim at {condition} converged to a non-physical angle of attack "
                        f"alpha={a:.6g} rad (allowed: |alpha| < pi/2); try initial_guess")
    eta = tuple(float(val) for val in sol.x[3:6]) if flex else (0.0, 0.0, 0.0)
    state = [0.0] * N_STATES
    state[_V] = v
    state[_A] = a
    state[_H] = h
    state[_TH] = a + gam
    state[_E1], state[_E2], state[_E3] = eta
    inputs = [0.0, 0.0]
    inputs[_DE] = de
    inputs[_PHI] = phi
    xdot = cdm_derivatives(0.0, state, inputs, model)
    violations = _limit_violations(de, phi)
    trim = CdmTrim(velocity_m_s=v, altitude_m=h, gamma_rad=gam, alpha_rad=a, elevator_rad=de,
                   fuel_air_ratio=phi, eta_m=eta, mach=v / vs, dynamic_pressure_Pa=qbar,
                   state=tuple(state), inputs=(inputs[0], inputs[1]),
                   state_derivative=tuple(xdot.tolist()), scaled_residual=res,
                   within_limits=not violations, nfev=int(sol.nfev))
    if enforce_limits and violations:
        err = TrimError(f"CDM trim at {condition} needs "
                        + " and ".join(item[4] for item in violations)
                        + " (input limits of thesis Table 2.1); pass enforce_limits=False to "
                        "accept it")
        # Machine-readable details: the first violated input, and all of them.
        err.quantity, err.value, err.lower, err.upper = violations[0][:4]  # type: ignore[attr-defined]
        err.violations = [item[:4] for item in violations]  # type: ignore[attr-defined]
        err.trim = trim  # type: ignore[attr-defined]
        raise err
    return trim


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
        return tuple(float(x) for x in sol[len(sol) - ne:]) if ne else _ZERO3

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
    from ..jit import JIT_ENABLED
    if JIT_ENABLED and not _CDM_KERNEL:
        _CDM_KERNEL.update(_compile_cdm_kernel())


_init_kernel()
