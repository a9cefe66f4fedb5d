"""The CDM's records: its coefficients, its vehicle and the model that joins them, and the
rigid coefficient set of Parker et al. (2007).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any, Callable, Mapping

import numpy as np

from ...physics.atmosphere import atmosphere_function
from ...state import N_MODES
from ...units import FT, FT2_PER_FT, LBF_PER_FT, PSF, SLUG_FT2_PER_FT, SLUG_PER_FT
from .derivatives import flat_constants


#: the record format's name (of the flat layout of the time; a name, not a module path)
_SCHEMA = "hsv_components.cdm.CdmCoefficients/1"

# ----------------------------------------------------------------------------------------
# Coefficients
# ----------------------------------------------------------------------------------------
def finite_value(name: str, value: Any) -> float:
    """``value`` as a finite float; ValueError naming ``name`` otherwise.

    Parameters
    ----------
    name : str
        Name of the quantity (in the message).
    value : Any
        The value to convert.

    Returns
    -------
    float
        The value.

    Raises
    ------
    ValueError
        If ``value`` is not a finite real number.
    """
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
    return tuple(finite_value(f"{name}[{i}]", v) for i, v in enumerate(items))  # type: ignore[return-value]


ZERO3 = (0.0, 0.0, 0.0)
ZERO33 = (ZERO3, ZERO3, ZERO3)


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
    cl_eta: tuple[float, float, float] = ZERO3
    # Drag, Eq. 2.22
    cd_alpha2: float = 0.0
    cd_alpha: float = 0.0
    cd_de2: float = 0.0
    cd_de: float = 0.0
    cd_0: float = 0.0
    cd_eta: tuple[float, float, float] = ZERO3
    # Pitching moment, Eq. 2.23
    cm_alpha2: float = 0.0
    cm_alpha: float = 0.0
    cm_de: float = 0.0
    cm_0: float = 0.0
    cm_eta: tuple[float, float, float] = ZERO3
    # Thrust, Eq. 2.24
    ct_alpha3_phi: float = 0.0
    ct_alpha2_phi: float = 0.0
    ct_alpha_phi: float = 0.0
    ct_phi: float = 0.0
    ct_alpha3: float = 0.0
    ct_alpha2: float = 0.0
    ct_alpha: float = 0.0
    ct_0: float = 0.0
    ct_eta: tuple[float, float, float] = ZERO3
    # Thrust moment arm, Eq. 2.15 [m]
    z_t_m: float = 0.0
    # Generalized modal forces, Eq. 2.6 (Fiorentini form, unverified)
    n_alpha2: tuple[float, float, float] = ZERO3
    n_alpha: tuple[float, float, float] = ZERO3
    n_de: tuple[float, float, float] = ZERO3
    n_0: tuple[float, float, float] = ZERO3
    n_eta: tuple[tuple[float, float, float], tuple[float, float, float],
                 tuple[float, float, float]] = ZERO33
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
                new = finite_value(name, value)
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

        Parameters
        ----------
        data : mapping
            The record of :meth:`to_dict` (with its ``schema`` tag, optional).

        Returns
        -------
        CdmCoefficients
            The coefficients.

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

        Parameters
        ----------
        lift_multiplier : float, optional
            Factor on C_L [-].
        drag_multiplier : float, optional
            Factor on C_D [-].
        pitch_moment_multiplier : float, optional
            Factor on C_M [-].
        thrust_multiplier : float, optional
            Factor on C_T [-].

        Returns
        -------
        CdmCoefficients
            The copy.

        Raises
        ------
        ValueError
            For a multiplier that is not a finite number > 0 (named, with its value).
        """
        k = {"cl_": positive_value("lift_multiplier", lift_multiplier),
             "cd_": positive_value("drag_multiplier", drag_multiplier),
             "cm_": positive_value("pitch_moment_multiplier", pitch_moment_multiplier),
             "ct_": positive_value("thrust_multiplier", thrust_multiplier)}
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
def positive_value(name: str, value: Any) -> float:
    """``value`` as a finite float > 0; ValueError naming ``name`` otherwise.

    Parameters
    ----------
    name : str
        Name of the quantity (in the message).
    value : Any
        The value to convert.

    Returns
    -------
    float
        The value.

    Raises
    ------
    ValueError
        If ``value`` is not a finite number > 0.
    """
    v = finite_value(name, value)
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
            s(self, name, positive_value(name, getattr(self, name)))
        g = finite_value("gravity_m_s2", self.gravity_m_s2)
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
        object.__setattr__(self, "_k", flat_constants(self.vehicle, self.coefficients))

    def atmosphere_state(self, altitude_m: float) -> tuple[float, float, float, float]:
        """(T [K], p [Pa], rho [kg/m^3], a [m/s]) of the vehicle's atmosphere model.

        Parameters
        ----------
        altitude_m : float
            Geometric altitude [m].

        Returns
        -------
        tuple of float
            ``(T, p, rho, a)``.

        Raises
        ------
        OutOfDomainError
            Outside the atmosphere's altitude range.
        """
        return self._atm(altitude_m)

    @property
    def kernel_constants(self) -> np.ndarray:
        """The model's flat constant vector, as the compiled kernels read it (do not change it)."""
        return self._k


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
