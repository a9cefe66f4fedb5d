"""The vehicle parameter record of the truth model, with the provenance of every value.

The exact Bolender--Doman geometry is not public (no parameter table of Bolender & Doman,
AIAA 2005-6255, 2005, or of the later theses could be read; the lengths and angles used are
recollections).  Every field of :class:`VehicleParameters` therefore says where its value
comes from in :data:`PROVENANCE`: a source, a recollection flagged as unverified,
an assumption with its reason, or ``calibrated`` (then :data:`CALIBRATION_RANGES`
gives the physically plausible range it was allowed to move in and
``hsv_components/data/calibration.json`` holds the calibrated value, written by
``hsv-cosim calibrate`` / :mod:`hsv_components.operating_points.calibration`).

Values are SI; the literature's ft/slug/deg values are converted here, once.
The geometry frame is: x aft from the nose, z up, origin at the nose of the
undeformed vehicle, lengths per unit width (2-D model).

Source tags in :data:`PROVENANCE`: S1 = a public MATLAB transcription of the Parker et al. (2007)
CDM (GitHub adam-yarrow/ECEN5738-Project); S4 = the HyperSIM student code with Bolender--Doman-style
components (GitHub F35-Vin-Desh/HyperSIM); S6 = Frendreis & Cesnik, "3-D Simulation of Flexible
Hypersonic Vehicles"; S8 = Fidan, Kuipers, Ioannou, Mirmirani, "Longitudinal Motion Control of
Air-Breathing Hypersonic Vehicles Based on Time-Varying Models" (AIAA).
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, fields, replace
from importlib import resources
from typing import Any

from ..constants import (EARTH_RADIUS_M, G0_M_S2, H2_LOWER_HEATING_VALUE_J_KG,
                         H2_STOICHIOMETRIC_FUEL_AIR_RATIO)
from ..thesis import (ALPHA_RANGE_RAD, ALTITUDE_RANGE_M, ELEVATOR_LIMITS_RAD, FUEL_AIR_RATIO_LIMITS,
                      MACH_RANGE)
from ..units import DEG, FT, SLUG_PER_FT


@dataclass(frozen=True, slots=True)
class VehicleParameters:
    """Geometry, mass, propulsion, structure and envelope of the truth model (SI, per unit width)."""

    # --- geometry (Bolender--Doman layout, thesis Fig. 2.1) ---
    length_m: float = 100.0 * FT
    forebody_length_m: float = 47.0 * FT
    engine_length_m: float = 20.0 * FT
    aftbody_length_m: float = 33.0 * FT
    upper_forebody_angle_rad: float = 3.0 * DEG
    lower_forebody_angle_rad: float = 6.2 * DEG
    inlet_height_m: float = 3.5 * FT
    cowl_lip_range_m: tuple[float, float] = (20.0 * FT, 62.0 * FT)
    # --- scramjet (Chavez--Schmidt quasi-1-D engine) ---
    diffuser_area_ratio: float = 1.0
    nozzle_area_ratio: float = 2.0
    combustion_efficiency: float = 0.85
    stoichiometric_fuel_air_ratio: float = H2_STOICHIOMETRIC_FUEL_AIR_RATIO
    fuel_heating_value_J_kg: float = H2_LOWER_HEATING_VALUE_J_KG
    inlet_turning_shock: bool = True
    # --- elevator (flat plate in the free stream, pivot at mid-chord) ---
    elevator_chord_m: float = 10.0 * FT
    elevator_x_m: float = 90.0 * FT
    elevator_z_m: float = -1.0 * FT
    # --- mass and inertia ---
    mass_kg_m: float = 147.9 * SLUG_PER_FT
    pitch_radius_of_gyration_m: float = math.sqrt(86_723.0 / 147.9) * FT
    cg_x_m: float = 55.0 * FT
    cg_z_m: float = 0.0
    # --- viscous model (Eckert reference temperature, turbulent flat plate) ---
    skin_friction_factor: float = 1.0
    wall_temperature_K: float = 1000.0
    # --- structure: two cantilevers clamped at the c.g. (thesis Section 2.1) ---
    mode_frequencies_rad_s: tuple[float, float, float] = (21.17, 53.92, 109.1)
    mode_damping_ratios: tuple[float, float, float] = (0.02, 0.02, 0.02)
    mode_aft_to_fore_amplitude: tuple[float, float, float] = (1.0, 1.0, 1.0)
    flexible: bool = True
    # --- environment ---
    atmosphere: str = "us1976"
    gravity_m_s2: float = G0_M_S2
    earth_radius_m: float = EARTH_RADIUS_M
    earth_curvature: bool = True
    # --- validity (thesis Tables 2.1 and 2.2) ---
    mach_range: tuple[float, float] = MACH_RANGE
    altitude_range_m: tuple[float, float] = ALTITUDE_RANGE_M
    alpha_range_rad: tuple[float, float] = ALPHA_RANGE_RAD
    elevator_range_rad: tuple[float, float] = ELEVATOR_LIMITS_RAD
    fuel_air_ratio_range: tuple[float, float] = FUEL_AIR_RATIO_LIMITS
    # --- dispersion handles of the uncertain parameters (issue 6): multipliers, nominal 1.
    # Applied by the truth model on top of the values above (docs/truth_model.md,
    # "Dispersion multipliers"); 1.0 leaves every number bit for bit as without them.
    lift_multiplier: float = 1.0
    drag_multiplier: float = 1.0
    pitch_moment_multiplier: float = 1.0
    thrust_multiplier: float = 1.0
    combustion_efficiency_multiplier: float = 1.0
    mass_multiplier: float = 1.0
    pitch_inertia_multiplier: float = 1.0
    #: free-form label of where this parameter set came from
    label: str = "nominal"

    def __post_init__(self) -> None:
        positive = ("length_m", "forebody_length_m", "engine_length_m", "aftbody_length_m",
                    "inlet_height_m", "diffuser_area_ratio", "nozzle_area_ratio",
                    "combustion_efficiency", "stoichiometric_fuel_air_ratio",
                    "fuel_heating_value_J_kg", "elevator_chord_m", "mass_kg_m",
                    "pitch_radius_of_gyration_m", "wall_temperature_K", "gravity_m_s2",
                    "earth_radius_m")
        for name in positive:
            v = getattr(self, name)
            if not (v > 0.0 and math.isfinite(v)):
                raise ValueError(f"VehicleParameters.{name}={v!r}: must be a finite number > 0")
        if not (0.0 < self.combustion_efficiency <= 1.0):
            raise ValueError(f"VehicleParameters.combustion_efficiency={self.combustion_efficiency!r}:"
                             " allowed (0, 1]")
        for name in DISPERSION_MULTIPLIERS:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    v > 0.0 and math.isfinite(v)):
                raise ValueError(f"VehicleParameters.{name}={v!r}: a dispersion multiplier must be a"
                                 " finite number > 0 (nominal 1)")
        eta_c = self.dispersed_combustion_efficiency
        if not (0.0 < eta_c <= 1.0):
            raise ValueError(f"VehicleParameters.combustion_efficiency_multiplier="
                             f"{self.combustion_efficiency_multiplier!r}: the dispersed combustion"
                             f" efficiency combustion_efficiency x combustion_efficiency_multiplier ="
                             f" {self.combustion_efficiency!r} x {self.combustion_efficiency_multiplier!r}"
                             f" = {eta_c!r} must lie in (0, 1]")
        if not (0.0 <= self.skin_friction_factor <= 10.0):
            raise ValueError(f"VehicleParameters.skin_friction_factor={self.skin_friction_factor!r}:"
                             " allowed [0, 10]")
        total = self.forebody_length_m + self.engine_length_m + self.aftbody_length_m
        if abs(total - self.length_m) > 1e-9 * self.length_m:
            raise ValueError(f"VehicleParameters: forebody + engine + aftbody lengths = {total:.6g} m"
                             f" must equal length_m = {self.length_m:.6g} m")
        if not (0.0 < self.cg_x_m < self.length_m):
            raise ValueError(f"VehicleParameters.cg_x_m={self.cg_x_m!r}: must lie inside the body"
                             f" (0, {self.length_m:.6g}) m")
        if not (self.forebody_length_m + self.engine_length_m < self.elevator_x_m < self.length_m):
            raise ValueError(f"VehicleParameters.elevator_x_m={self.elevator_x_m!r}: must lie over the"
                             f" aftbody ({self.forebody_length_m + self.engine_length_m:.6g},"
                             f" {self.length_m:.6g}) m")
        for name in ("upper_forebody_angle_rad", "lower_forebody_angle_rad"):
            v = getattr(self, name)
            if not (0.0 < v < 30.0 * DEG):
                raise ValueError(f"VehicleParameters.{name}={v!r}: allowed (0, {30 * DEG:.6g}) rad")
        for name in ("mode_frequencies_rad_s", "mode_damping_ratios", "mode_aft_to_fore_amplitude"):
            v = getattr(self, name)
            if len(v) != 3:
                raise ValueError(f"VehicleParameters.{name}={v!r}: needs exactly 3 values (modes 1-3)")
        if any(not (w > 0.0) for w in self.mode_frequencies_rad_s):
            raise ValueError(f"VehicleParameters.mode_frequencies_rad_s={self.mode_frequencies_rad_s!r}:"
                             " each must be > 0")
        if any(not (0.0 <= z < 1.0) for z in self.mode_damping_ratios):
            raise ValueError(f"VehicleParameters.mode_damping_ratios={self.mode_damping_ratios!r}:"
                             " each must lie in [0, 1)")
        from .atmosphere import ATMOSPHERE_MODELS
        if self.atmosphere not in ATMOSPHERE_MODELS:
            raise ValueError(f"VehicleParameters.atmosphere={self.atmosphere!r}: allowed"
                             f" {sorted(ATMOSPHERE_MODELS)}")
        for name in ("cowl_lip_range_m", "mach_range", "altitude_range_m", "alpha_range_rad",
                     "elevator_range_rad", "fuel_air_ratio_range"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"VehicleParameters.{name}={(lo, hi)!r}: needs lower < upper")

    @property
    def dispersed_mass_kg_m(self) -> float:
        """Mass per unit width the equations of motion use [kg/m]: ``mass_kg_m`` x ``mass_multiplier``."""
        return self.mass_kg_m * self.mass_multiplier

    @property
    def pitch_inertia_kg_m2_m(self) -> float:
        """Pitch inertia per unit width the equations of motion use [kg m^2/m]:
        I_yy = m k_y^2 x ``pitch_inertia_multiplier`` with m = :attr:`dispersed_mass_kg_m`
        (the inertia follows the calibrated and the dispersed mass)."""
        return self.dispersed_mass_kg_m * self.pitch_radius_of_gyration_m ** 2 * self.pitch_inertia_multiplier

    @property
    def dispersed_combustion_efficiency(self) -> float:
        """eta_c the scramjet uses [-]: ``combustion_efficiency`` x ``combustion_efficiency_multiplier``."""
        return self.combustion_efficiency * self.combustion_efficiency_multiplier

    @property
    def dispersed(self) -> bool:
        """True when any dispersion multiplier differs from 1."""
        return any(getattr(self, name) != 1.0 for name in DISPERSION_MULTIPLIERS)

    # -- conversions -------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict (tuples become lists)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "VehicleParameters":
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError`` naming them.

        Parameters
        ----------
        data : dict
            Field name -> value, as :meth:`to_dict` writes them (lists become tuples).

        Returns
        -------
        VehicleParameters
            The record.

        Raises
        ------
        ValueError
            For unknown keys, or values the record's checks refuse.
        """
        known = {f.name: f for f in fields(cls)}
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise ValueError(f"VehicleParameters: unknown keys {unknown}; allowed {sorted(known)}")
        kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in data.items()}
        return cls(**kw)

    def replace(self, **changes: Any) -> "VehicleParameters":
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)


#: The dispersion multipliers of :class:`VehicleParameters` (issue 6), each nominal 1.
DISPERSION_MULTIPLIERS: tuple[str, ...] = (
    "lift_multiplier", "drag_multiplier", "pitch_moment_multiplier", "thrust_multiplier",
    "combustion_efficiency_multiplier", "mass_multiplier", "pitch_inertia_multiplier")

_UNVERIFIED = ("recalled Bolender-Doman value (Bolender & Doman, AIAA 2005-6255, 2005; J. Spacecr. "
               "Rockets 44(2), 2007), UNVERIFIED: found in no public source checked")
_DISPERSION = "dispersion handle, nominal 1 (issue 6 robustness campaigns; docs/truth_model.md)"

#: Where each value of :class:`VehicleParameters` comes from.
PROVENANCE: dict[str, str] = {
    "length_m": f"100 ft: {_UNVERIFIED}; consistent with the 100-ft scaling of S1",
    "forebody_length_m": f"47 ft: {_UNVERIFIED}",
    "engine_length_m": f"20 ft: {_UNVERIFIED}",
    "aftbody_length_m": f"33 ft: {_UNVERIFIED}",
    "upper_forebody_angle_rad": f"3 deg: {_UNVERIFIED}",
    "lower_forebody_angle_rad": f"6.2 deg: {_UNVERIFIED}",
    "inlet_height_m": "3.5 ft: assumption (cowl lip below the forebody corner; not found in any "
                      "source; the guess of an earlier rigid first-principles trim check)",
    "cowl_lip_range_m": "20-62 ft: assumption, the travel of the translating cowl; a lip outside it "
                        "means the bow-shock-on-lip design (thesis Section 2.1) cannot hold",
    "diffuser_area_ratio": "1.0: assumption (A2/A1 is a model parameter, S8; the value is not public)",
    "nozzle_area_ratio": "calibrated (internal nozzle Ae/A3; not public)",
    "combustion_efficiency": "calibrated (not public; S4 uses 0.85)",
    "stoichiometric_fuel_air_ratio": "0.0291, H2-air (about 0.029 by mass, a general combustion "
                                     "value; 0.0291 as computed in the HyperSIM code, S4)",
    "fuel_heating_value_J_kg": "120 MJ/kg, H2 lower heating value (S4)",
    "inlet_turning_shock": "assumption: a second oblique shock at the forebody corner turns the "
                           "inlet flow parallel to the engine axis (as in an earlier rigid "
                           "first-principles trim check, where it moved the trim alpha by 0.1 deg "
                           "or less)",
    "elevator_chord_m": "calibrated (elevator geometry is not public)",
    "elevator_x_m": "calibrated (nominal 90 ft: the elevator pivot over the lower aftbody near the "
                    "tail; thesis Fig. 2.1 shows it aft of the engine)",
    "elevator_z_m": "-1 ft: assumption (the elevator hinge height of an earlier rigid "
                    "first-principles trim check)",
    "mass_kg_m": "calibrated between 147.9 slug/ft (recalled for the later, Fiorentini versions, "
                 "UNVERIFIED, Fiorentini 2009) and 300 slug/ft (Parker et al., J. Guid. Control "
                 "Dyn. 30(3), 2007, as in three public transcriptions)",
    "pitch_radius_of_gyration_m": "24.215 ft = sqrt(86,723 / 147.9): the radius of gyration of the "
                                  "recalled Fiorentini pair I_yy = 86,723 slug ft^2/ft, m = 147.9 slug/ft, "
                                  "UNVERIFIED (recalled for Fiorentini 2009); I_yy = m k^2 so the "
                                  "inertia follows the mass (a uniform 100-ft rod has k = 28.9 ft)",
    "cg_x_m": "calibrated (c.g. station; not public)",
    "cg_z_m": "calibrated (c.g. height above the nose reference line; not public)",
    "skin_friction_factor": "calibrated: multiplier on the Eckert reference-temperature turbulent "
                            "flat-plate skin friction (Oppenheimer et al. extension, S6); 0 gives "
                            "the inviscid 2005 model",
    "wall_temperature_K": "1000 K: assumption (radiation-cooled wall) for Eckert's reference temperature",
    "mode_frequencies_rad_s": "21.17, 53.92, 109.1 rad/s: recalled Parker/Fiorentini values, "
                              "UNVERIFIED (found in no public source checked); they are inputs, not derived "
                              "from a beam stiffness",
    "mode_damping_ratios": "0.02: recalled Parker/Fiorentini value, UNVERIFIED (found in no public "
                           "source checked)",
    "mode_aft_to_fore_amplitude": "1: assumption, each mode bends both cantilevers with equal tip "
                                  "deflection in the same direction",
    "flexible": "the truth model is flexible (thesis Section 2.1); False freezes eta at 0",
    "atmosphere": "US Standard Atmosphere 1976 (issue 2); 'parker_exponential' selectable",
    "gravity_m_s2": "standard gravity, constant (thesis Eq. 2.1-2.2 use a constant g)",
    "earth_radius_m": "6371 km mean Earth radius, r = R_E + h in Eq. 2.2",
    "earth_curvature": "the V/r term of thesis Eq. 2.2 is kept (on the rigid Parker CDM it moves "
                       "the Table 4.1 trim alpha from 0.35 to 0.13 deg)",
    "mach_range": "thesis Table 2.2",
    "altitude_range_m": "thesis Table 2.2",
    "alpha_range_rad": "thesis Table 2.2",
    "elevator_range_rad": "thesis Table 2.1",
    "fuel_air_ratio_range": "thesis Table 2.1",
    "lift_multiplier": f"{_DISPERSION}: scales the aerodynamic lift of the airframe (external "
                       "pressure and friction of every panel, nacelle underside and elevator "
                       "included; not the propulsive part) and the aerodynamic generalized forces",
    "drag_multiplier": f"{_DISPERSION}: scales the aerodynamic drag of the airframe (as lift)",
    "pitch_moment_multiplier": f"{_DISPERSION}: scales the aerodynamic pitching moment about the "
                               "c.g. (the engine's and the plume's moment scale with thrust_multiplier)",
    "thrust_multiplier": f"{_DISPERSION}: scales the propulsive force (engine internal flow from the "
                         "inlet plane to the exit, and the plume on the lower aftbody): thrust, its "
                         "body-normal part in lift/drag, its moment and its generalized forces",
    "combustion_efficiency_multiplier": f"{_DISPERSION}: scales the calibrated combustion_efficiency; "
                                        "the product must lie in (0, 1]",
    "mass_multiplier": f"{_DISPERSION}: scales the mass; the pitch inertia m k_y^2 and the modal "
                       "masses (uniform mass distribution) follow it",
    "pitch_inertia_multiplier": f"{_DISPERSION}: scales the pitch inertia on top of mass_multiplier",
    "label": "bookkeeping",
}

#: The calibrated parameters and the physically plausible range each may take.
CALIBRATION_RANGES: dict[str, tuple[float, float, str]] = {
    "mass_kg_m": (147.9 * SLUG_PER_FT, 300.0 * SLUG_PER_FT,
                  "between the two published per-width masses: 147.9 (Fiorentini, recalled) and 300 (Parker)"),
    "combustion_efficiency": (0.4, 1.0, "an efficiency is at most 1; below 0.4 a scramjet would not be flown"),
    "nozzle_area_ratio": (1.0, 4.0, "the internal nozzle must diverge; 4 keeps it inside the 20-ft nacelle"),
    "elevator_chord_m": (5.0 * FT, 20.0 * FT, "a control surface of 5-20 ft on a 100-ft vehicle"),
    "cg_x_m": (45.0 * FT, 65.0 * FT, "c.g. between 45 % and 65 % of the length, behind the inlet corner region"),
    "elevator_x_m": (80.0 * FT, 97.0 * FT, "elevator pivot over the aft 20 % of the vehicle"),
    "cg_z_m": (-2.0 * FT, 2.5 * FT, "inside the body cross-section at the c.g. station (-5.1 to +2.9 ft)"),
    "skin_friction_factor": (0.5, 2.0, "within a factor 2 of the Eckert turbulent flat-plate value"),
}

CALIBRATION_FILE = "calibration.json"


def nominal_parameters() -> VehicleParameters:
    """The parameter record before calibration (defaults of :class:`VehicleParameters`)."""
    return VehicleParameters()


def load_calibration() -> dict[str, Any] | None:
    """The stored calibration result (``hsv_components/data/calibration.json``), or None."""
    try:
        text = resources.files("hsv_components").joinpath("data", CALIBRATION_FILE).read_text()
    except (FileNotFoundError, OSError):
        return None
    return json.loads(text)


def default_parameters() -> VehicleParameters:
    """The calibrated parameter record: nominal values with the stored calibration applied.

    Falls back to :func:`nominal_parameters` when no calibration file exists
    (only while the calibration is being produced).
    """
    cal = load_calibration()
    p = nominal_parameters()
    if cal is None:
        return p
    values = cal["parameters"]
    unknown = sorted(set(values) - set(CALIBRATION_RANGES))
    if unknown:
        raise ValueError(f"{CALIBRATION_FILE}: parameters {unknown} are not calibration parameters;"
                         f" allowed {sorted(CALIBRATION_RANGES)}")
    for name, v in values.items():
        lo, hi, _ = CALIBRATION_RANGES[name]
        if not (lo <= v <= hi):
            raise ValueError(f"{CALIBRATION_FILE}: {name}={v!r} outside its plausible range [{lo}, {hi}]")
    return p.replace(label="calibrated", **values)
