"""The truth model (TM): first-principles flexible longitudinal model of the Bolender--Doman class.

Thesis Section 2.1 and Eq. 2.1--2.6; each block is standard gas dynamics, laid out as the
components of Bolender & Doman (AIAA 2005-6255, 2005) and of the public HyperSIM student code,
GitHub F35-Vin-Desh/HyperSIM (form only: the real Bolender--Doman geometry is
not public, see :mod:`hsv_components.physics.params`).

Geometry (frame: x aft from the nose, z up, origin at the undeformed nose; per unit width)::

             upper forebody (tau_1U)      upper aftbody (tau_1U)
    nose  o-------------------------------+--------------------------o tail
           \\  lower forebody (tau_1L)     c.g.                  __/ /
            \\___________________ corner                  __/ lower aftbody (plume)
              bow shock  .        |==== engine ====| exit /     elevator ===
                     .  cowl lip  |________________|
                                   nacelle / cowl

Surfaces and their pressures:

* lower forebody: weak oblique bow shock at alpha + tau_1L (flex-corrected);
* upper forebody and upper aftbody: shock or Prandtl--Meyer expansion at
  tau_1U - alpha, then the turn between the two panels (shock-expansion theory);
* inlet: a translating cowl whose lip sits exactly on the bow shock (no spillage,
  thesis Section 2.1); the captured mass flow is the free-stream tube between the
  nose and the lip, m_dot = rho V (x_lip sin alpha + (z_nose - z_lip) cos alpha);
* scramjet (:mod:`hsv_components.physics.propulsion`): inlet turning shock, diffuser,
  Rayleigh combustor, internal nozzle; force by a momentum balance of the internal flow;
* nacelle (cowl underside): shock or expansion at alpha, from the lip to the exit;
* lower aftbody under the expanding exhaust: the plume law of
  :func:`~hsv_components.physics.aerodynamics.plume_pressure_integrals`;
* elevator: a flat plate in the free stream at alpha + delta_e, shock on one face and
  expansion on the other;
* skin friction on the wetted panels: Eckert reference temperature (optional).

Force bookkeeping.  Thrust T is the forward body-axis component of the propulsive
force (engine internal flow + plume on the aftbody).  Lift L and drag D are the
wind-axis components of everything else *plus* the body-normal part of the
propulsive force (the inlet turning force and the plume lift), so that Eq. 2.1--2.2
hold exactly with T along the body axis.  M_y is the total pitching moment about the
c.g. (nose up positive).

Dispersion multipliers (``VehicleParameters.*_multiplier``, issue 6, nominal 1):
``thrust_multiplier`` scales the propulsive force (engine internal flow and plume) at its
source, hence T, its normal part in L and D, its moment and its generalized forces;
``lift_multiplier``, ``drag_multiplier`` and ``pitch_moment_multiplier`` add (k - 1) times the
aerodynamic (external-panel) lift, drag and moment, so L = k_L L_aero + L_prop etc.; the
aerodynamic generalized forces scale with ``lift_multiplier``; eta_c, the mass (with the
inertia and the modal masses) and the inertia scale by theirs.  At k = 1 every increment is
exactly 0 and every multiplication exact: the nominal numbers are bit-identical
(``docs/truth_model.md``, "Dispersion multipliers").

Structure (:mod:`hsv_components.physics.structure`): the bending deflection
w(x) = sum phi_i(x) eta_i tilts the panels (the forebody tilt changes the bow shock,
the cowl and the inlet; the aftbody tilt changes the plume surface and the elevator's
local incidence).  Forces act at the undeformed panel positions (small deflection).
Generalized forces N_i integrate the vertical surface loads against phi_i (Eq. 2.6).

Kernel: one evaluation is a sequence of named stages (:data:`STAGES`, from
:func:`freestream_stage` to :func:`modal_forces_stage`, run by :func:`truth_model_stages`), each
a compiled function of its own returning a named tuple; the constants are read from one vector
whose layout (:data:`CONSTANTS`) and index constants ``K_*`` are generated from named fields,
and the loads come back as the named tuple :class:`KernelLoads` (``docs/truth_model.md``, "The
kernel").

Assumptions the literature leaves open are listed in ``docs/truth_model.md``.
"""
from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass
from dataclasses import fields as dataclass_fields

import numpy as np

from .aerodynamics import plume_pressure_integrals, skin_friction_stress, turn_flow
from .atmosphere import (ATMOSPHERE_CODES, atmosphere_function, parker_exponential_state,
                         us1976_state)
from ..constants import GAMMA_AIR, R_AIR_J_KG_K
from ..errors import EnvelopeError, InputLimitError, OutOfDomainError
from .gasdynamics import oblique_shock
from ..integrators import (ADAPTIVE_H_MAX_S, ADAPTIVE_STATE_SCALE, DEFAULT_H_MAX_S, DEFAULT_PAIR,
                           KERNEL_FUNCTIONS, PAIRS, adaptive_atol, bind_pair, bind_rk4,
                           embedded_pair, rk4_advance, substeps)
from ..jit import (JIT_ENABLED, KERNEL_OPTIONS_ATTRIBUTE, KernelDomainError, compile_kernel,
                   error_hook_kernel)
from ..kernel_layout import FieldLayout
from .params import VehicleParameters, default_parameters
from .propulsion import scramjet
from ..state import N_STATES, InputIndex, StateIndex
from .structure import modal_model

_S = StateIndex
_I = InputIndex
_N_PLUME_NODES = 6
#: Tolerance on the input limits: finite-difference linearization at a trim exactly on a
#: limit may step this far beyond it.
INPUT_LIMIT_TOLERANCE = 1e-6


# ---------------------------------------------------------------------------------------
# The result layout: the kernel returns the named tuple KernelLoads (numba compiles named
# tuples to plain structs, so a field is read by name at no cost); TruthModelLoads is the
# public record made from it (the three modal forces as one tuple).
# ---------------------------------------------------------------------------------------
#: the kernel's results, in order (SI, per unit width)
LOAD_FIELDS = ("thrust_N_m", "lift_N_m", "drag_N_m", "pitch_moment_N_m_m", "modal_force_1_m_s2",
               "modal_force_2_m_s2", "modal_force_3_m_s2", "mach", "dynamic_pressure_Pa",
               "speed_of_sound_m_s", "bow_shock_angle_rad", "cowl_lip_x_m", "capture_height_m",
               "mass_flow_kg_s_m", "choking_ratio", "combustor_mach", "nozzle_exit_mach",
               "nozzle_exit_pressure_Pa", "force_x_forward_N_m", "force_z_up_N_m")
KernelLoads = namedtuple("KernelLoads", LOAD_FIELDS)
#: number of values returned by the loads kernel
N_LOADS = len(LOAD_FIELDS)
_MODAL_FORCE_FIELDS = ("modal_force_1_m_s2", "modal_force_2_m_s2", "modal_force_3_m_s2")


@dataclass(frozen=True, slots=True)
class TruthModelLoads:
    """Everything one evaluation of the truth model computes (SI, per unit width)."""

    thrust_N_m: float
    lift_N_m: float
    drag_N_m: float
    pitch_moment_N_m_m: float
    modal_force_m_s2: tuple[float, float, float]
    mach: float
    dynamic_pressure_Pa: float
    speed_of_sound_m_s: float
    bow_shock_angle_rad: float
    cowl_lip_x_m: float
    capture_height_m: float
    mass_flow_kg_s_m: float
    choking_ratio: float
    combustor_mach: float
    nozzle_exit_mach: float
    nozzle_exit_pressure_Pa: float
    #: total body-axis force (x forward, z up) and its propulsive part
    force_x_forward_N_m: float
    force_z_up_N_m: float

    @classmethod
    def from_kernel(cls, r) -> "TruthModelLoads":
        """The record of the kernel's :class:`KernelLoads` (or of its values in the order of
        :data:`LOAD_FIELDS`); the fields are matched by name (:func:`_modal_slice`)."""
        return cls(*r[:_MODAL_SLICE.start], r[_MODAL_SLICE], *r[_MODAL_SLICE.stop:])


def _modal_slice() -> slice:
    """Where the modal forces sit in :data:`LOAD_FIELDS`; checks that every other field of
    :class:`TruthModelLoads` has the kernel field of its name at its position."""
    start = LOAD_FIELDS.index(_MODAL_FORCE_FIELDS[0])
    modal = slice(start, start + len(_MODAL_FORCE_FIELDS))
    public = [f.name for f in dataclass_fields(TruthModelLoads)]
    expected = list(LOAD_FIELDS[:modal.start]) + ["modal_force_m_s2"] + list(LOAD_FIELDS[modal.stop:])
    if LOAD_FIELDS[modal] != _MODAL_FORCE_FIELDS or public != expected:
        raise RuntimeError(f"TruthModelLoads fields {public} do not match LOAD_FIELDS {LOAD_FIELDS}")
    return modal


_MODAL_SLICE = _modal_slice()

# ---------------------------------------------------------------------------------------
# The constant layout: every geometric, modal and physical constant the evaluation needs,
# computed once per parameter record (TruthModel.__init__) and packed by name; the index
# constants K_<NAME> are generated from this one declaration (hsv_components.kernel_layout).
# Flags are 1.0 / 0.0; a field of size n > 1 holds n values (mode-major where 2-D).
# ---------------------------------------------------------------------------------------
_N_MODES = 3
CONSTANTS = FieldLayout("truth-model constant vector", (
    # checks and options
    ("CHECK_ENVELOPE", 1), ("CHECK_INPUTS", 1), ("ATMOSPHERE_CODE", 1), ("FLEXIBLE", 1),
    ("INLET_SHOCK", 1), ("EARTH_CURVATURE", 1),
    # envelope (thesis Table 2.2) and input limits (Table 2.1)
    ("MACH_LO", 1), ("MACH_HI", 1), ("ALTITUDE_LO_M", 1), ("ALTITUDE_HI_M", 1),
    ("ALPHA_LO_RAD", 1), ("ALPHA_HI_RAD", 1), ("ELEVATOR_LO_RAD", 1), ("ELEVATOR_HI_RAD", 1),
    ("FUEL_AIR_LO", 1), ("FUEL_AIR_HI", 1),
    # geometry (frame of the module docstring)
    ("FOREBODY_LENGTH_M", 1), ("ENGINE_LENGTH_M", 1), ("LENGTH_M", 1), ("TAU_UPPER_RAD", 1),
    ("TAU_LOWER_RAD", 1), ("CG_X_M", 1), ("COWL_Z_M", 1), ("EXIT_X_M", 1), ("AFT_ANGLE_RAD", 1),
    ("AFT_SURFACE_LENGTH_M", 1), ("LOWER_FOREBODY_PANEL_M", 1), ("UPPER_FOREBODY_PANEL_M", 1),
    ("UPPER_AFTBODY_PANEL_M", 1), ("LIP_LO_M", 1), ("LIP_HI_M", 1), ("ELEVATOR_CHORD_M", 1),
    # moment arms of the panels and forces, relative to the c.g. (x aft, z up)
    ("ARM_LOWER_FOREBODY_X_M", 1), ("ARM_LOWER_FOREBODY_Z_M", 1),
    ("ARM_UPPER_FOREBODY_X_M", 1), ("ARM_UPPER_FOREBODY_Z_M", 1),
    ("ARM_UPPER_AFTBODY_X_M", 1), ("ARM_UPPER_AFTBODY_Z_M", 1),
    ("ARM_INLET_X_M", 1), ("ARM_INLET_Z_M", 1), ("ARM_EXIT_X_M", 1), ("ARM_EXIT_Z_M", 1),
    ("ARM_AFTBODY_START_X_M", 1), ("ARM_AFTBODY_START_Z_M", 1),
    ("ARM_ELEVATOR_X_M", 1), ("ARM_ELEVATOR_Z_M", 1), ("ARM_COWL_Z_M", 1),
    # scramjet
    ("DIFFUSER_AREA_RATIO", 1), ("NOZZLE_AREA_RATIO", 1), ("COMBUSTION_EFFICIENCY", 1),
    ("STOICH_FUEL_AIR_RATIO", 1), ("HEATING_VALUE_J_KG", 1),
    # skin friction
    ("SKIN_FRICTION_FACTOR", 1), ("WALL_TEMPERATURE_K", 1),
    # rigid-body dynamics (dispersed mass and inertia)
    ("INV_MASS_M_KG", 1), ("INV_PITCH_INERTIA_1_KG_M", 1), ("GRAVITY_M_S2", 1), ("EARTH_RADIUS_M", 1),
    # structure: mode shapes at the stations, panel means, cumulative integrals, dynamics
    ("CUM_X0_M", 1), ("CUM_DX_M", 1),
    ("SHAPE_NOSE", _N_MODES), ("SHAPE_CORNER", _N_MODES), ("SHAPE_EXIT", _N_MODES),
    ("SHAPE_TAIL", _N_MODES), ("SHAPE_ELEVATOR", _N_MODES), ("SLOPE_ELEVATOR_1_M", _N_MODES),
    ("MEAN_SHAPE_LOWER_FOREBODY", _N_MODES), ("MEAN_SHAPE_UPPER_FOREBODY", _N_MODES),
    ("MEAN_SHAPE_UPPER_AFTBODY", _N_MODES), ("CUM_SHAPE_EXIT_M", _N_MODES),
    ("INV_MODAL_MASS_M_KG", _N_MODES), ("OMEGA2_RAD2_S2", _N_MODES), ("TWO_ZETA_OMEGA_RAD_S", _N_MODES),
    # plume: Gauss nodes (s/L) on the lower aftbody and weight x L/2 x phi_i(x_j), mode-major
    ("PLUME_S", _N_PLUME_NODES), ("PLUME_WEIGHT_M", _N_MODES * _N_PLUME_NODES),
    # dispersion multipliers: thrust and lift themselves, (k - 1) of lift, drag, moment
    ("THRUST_MULTIPLIER", 1), ("LIFT_MULTIPLIER", 1), ("LIFT_INCREMENT", 1), ("DRAG_INCREMENT", 1),
    ("MOMENT_INCREMENT", 1),
))
globals().update(CONSTANTS.indices("K_"))  # K_CHECK_ENVELOPE = 0, ... (module constants)
N_CONSTANTS = CONSTANTS.size

# error codes of :func:`domain_error` (the quantity, its exception and its context)
ERR_MACH, ERR_ALTITUDE, ERR_ALPHA, ERR_ELEVATOR, ERR_PHI, ERR_VELOCITY, ERR_BOW, ERR_COWL = range(8)
_ERRORS = {
    ERR_MACH: ("mach", EnvelopeError, "truth-model flight envelope (Table 2.2)"),
    ERR_ALTITUDE: ("altitude_m", EnvelopeError, "truth-model flight envelope (Table 2.2)"),
    ERR_ALPHA: ("alpha_rad", EnvelopeError, "truth-model flight envelope (Table 2.2)"),
    ERR_ELEVATOR: ("elevator_rad", InputLimitError, "input limits (Table 2.1)"),
    ERR_PHI: ("fuel_air_ratio", InputLimitError, "input limits (Table 2.1)"),
    ERR_VELOCITY: ("velocity_m_s", OutOfDomainError, "truth model"),
    ERR_BOW: ("lower_forebody_deflection_rad", OutOfDomainError,
              "bow shock: the lower forebody must compress the flow (alpha + tau_1L > 0)"),
    ERR_COWL: ("cowl_lip_x_m", OutOfDomainError, "translating cowl on the bow shock"),
}


def domain_error(code: int, value: float, lower: float, upper: float) -> None:
    """Raise the error ``code`` of the truth model (the kernel's error hook)."""
    quantity, exc, context = _ERRORS[code]
    raise exc(quantity, value, lower, upper, context=context)


def _interp(x: float, x0: float, dx: float, ys) -> float:
    """Linear interpolation in an equispaced table ys(x0 + j dx) (clamped at the ends)."""
    n = len(ys)
    j = int((x - x0) / dx)
    if j < 0:
        j = 0
    elif j > n - 2:
        j = n - 2
    f = (x - (x0 + j * dx)) / dx
    return ys[j] + f * (ys[j + 1] - ys[j])


# ---------------------------------------------------------------------------------------
# The kernel in named stages.  Each stage is a plain function of floats (compiled with the
# others, hsv_components.jit) returning a named tuple; the stages run in this order, which is
# the order of the domain checks (the plain-Python re-run raises the first error) and of the
# force and moment sums (floating-point addition is not associative: the running sums are
# formed exactly as one function formed them before the split, so the results are the same
# to the bit; tests/hsv_components/test_truth_kernel_stages.py).  Force components are per
# unit width, body axes x aft and z up unless named otherwise; a stage's moment is about the
# c.g., nose up positive.
# ---------------------------------------------------------------------------------------
Freestream = namedtuple("Freestream", (
    "temperature_K", "pressure_Pa", "density_kg_m3", "speed_of_sound_m_s", "mach",
    "dynamic_pressure_Pa", "sin_alpha", "cos_alpha"))
BentGeometry = namedtuple("BentGeometry", (
    "w_nose_m", "w_corner_m", "w_exit_m", "w_tail_m", "psi_lower_forebody_rad",
    "psi_upper_forebody_rad", "psi_upper_aftbody_rad", "psi_nacelle_rad", "psi_aftbody_rad",
    "elevator_effective_rad"))
Forebody = namedtuple("Forebody", (
    "bow_shock_angle_rad", "mach", "pressure_Pa", "temperature_K", "velocity_m_s",
    "gauge_pressure_Pa", "cowl_lip_x_m", "capture_height_m", "mass_flow_kg_s_m",
    "sin_psi", "cos_psi", "panel_force_N_m", "fx_N_m", "fz_N_m", "moment_N_m_m"))
Engine = namedtuple("Engine", (
    "exit_mach", "exit_pressure_Pa", "exit_velocity_m_s", "exit_area_m2_m", "inlet_area_m2_m",
    "choking_ratio", "combustor_mach", "inlet_force_N_m", "fx_inlet_N_m", "fz_inlet_N_m",
    "moment_inlet_N_m_m"))
NozzlePlume = namedtuple("NozzlePlume", (
    "exit_force_N_m", "fx_exit_N_m", "fz_exit_N_m", "moment_exit_N_m_m", "sin_psi_nacelle",
    "cos_psi_nacelle", "plume_force_N_m", "sin_psi_aftbody", "cos_psi_aftbody", "fx_plume_N_m",
    "fz_plume_N_m", "moment_plume_N_m_m"))
UpperSurfaces = namedtuple("UpperSurfaces", (
    "forebody_mach", "forebody_pressure_Pa", "forebody_temperature_ratio", "aftbody_mach",
    "aftbody_pressure_Pa", "aftbody_temperature_ratio", "forebody_force_N_m", "aftbody_force_N_m",
    "sin_psi_forebody", "cos_psi_forebody", "sin_psi_aftbody", "cos_psi_aftbody",
    "fx_forebody_N_m", "fz_forebody_N_m", "moment_forebody_N_m_m",
    "fx_aftbody_N_m", "fz_aftbody_N_m", "moment_aftbody_N_m_m"))
Nacelle = namedtuple("Nacelle", (
    "mach", "pressure_ratio", "temperature_ratio", "length_m", "force_N_m", "arm_x_m",
    "fx_N_m", "fz_N_m", "moment_N_m_m"))
Elevator = namedtuple("Elevator", (
    "lower_mach", "lower_pressure_ratio", "lower_temperature_ratio", "upper_mach",
    "upper_pressure_ratio", "upper_temperature_ratio", "normal_force_N_m", "sin_deflection",
    "cos_deflection", "fx_N_m", "fz_N_m", "moment_N_m_m"))
ForceSums = namedtuple("ForceSums", ("fx_N_m", "fz_N_m", "moment_N_m_m"))
Bookkeeping = namedtuple("Bookkeeping", (
    "thrust_N_m", "lift_N_m", "drag_N_m", "pitch_moment_N_m_m", "force_x_forward_N_m",
    "force_z_up_N_m"))
ModalForces = namedtuple("ModalForces", ("n1_m_s2", "n2_m_s2", "n3_m_s2"))


def freestream_stage(c, v: float, alpha: float, h: float, de: float, phi: float) -> Freestream:
    """Free stream and the envelope and input checks (thesis Table 2.1, 2.2).

    US1976 or the Parker et al. exponential density (:mod:`hsv_components.physics.atmosphere`);
    M = V/a, qbar = rho V^2 / 2.  Raises (compiled: the error hook) outside the envelope or the
    input limits when the model checks them, or for V <= 0.
    """
    if c[K_ATMOSPHERE_CODE] == 0.0:
        t_inf, p_inf, rho, a_inf = us1976_state(h)
    else:
        t_inf, p_inf, rho, a_inf = parker_exponential_state(h)
    if not (v > 0.0):
        domain_error(ERR_VELOCITY, v, 0.0, math.inf)
    mach = v / a_inf
    if c[K_CHECK_ENVELOPE] != 0.0:
        if not (c[K_MACH_LO] <= mach <= c[K_MACH_HI]):
            domain_error(ERR_MACH, mach, c[K_MACH_LO], c[K_MACH_HI])
        if not (c[K_ALTITUDE_LO_M] <= h <= c[K_ALTITUDE_HI_M]):
            domain_error(ERR_ALTITUDE, h, c[K_ALTITUDE_LO_M], c[K_ALTITUDE_HI_M])
        if not (c[K_ALPHA_LO_RAD] <= alpha <= c[K_ALPHA_HI_RAD]):
            domain_error(ERR_ALPHA, alpha, c[K_ALPHA_LO_RAD], c[K_ALPHA_HI_RAD])
    if c[K_CHECK_INPUTS] != 0.0:
        tol = INPUT_LIMIT_TOLERANCE
        if not (c[K_ELEVATOR_LO_RAD] - tol <= de <= c[K_ELEVATOR_HI_RAD] + tol):
            domain_error(ERR_ELEVATOR, de, c[K_ELEVATOR_LO_RAD], c[K_ELEVATOR_HI_RAD])
        if not (c[K_FUEL_AIR_LO] - tol <= phi <= c[K_FUEL_AIR_HI] + tol):
            domain_error(ERR_PHI, phi, c[K_FUEL_AIR_LO], c[K_FUEL_AIR_HI])
    return Freestream(t_inf, p_inf, rho, a_inf, mach, 0.5 * rho * v * v, math.sin(alpha),
                      math.cos(alpha))


def bent_geometry_stage(c, de: float, e1: float, e2: float, e3: float) -> BentGeometry:
    """Bending deflections w = sum phi_i eta_i at the stations that shape the flow and the
    panel inclinations (positive: rising aft) they tilt (thesis Eq. 2.6; Bolender & Doman
    2005, the flexible fuselage); the elevator's incidence loses the local bending slope."""
    if c[K_FLEXIBLE] != 0.0:
        w_nose = c[K_SHAPE_NOSE] * e1 + c[K_SHAPE_NOSE + 1] * e2 + c[K_SHAPE_NOSE + 2] * e3
        w_corner = c[K_SHAPE_CORNER] * e1 + c[K_SHAPE_CORNER + 1] * e2 + c[K_SHAPE_CORNER + 2] * e3
        w_exit = c[K_SHAPE_EXIT] * e1 + c[K_SHAPE_EXIT + 1] * e2 + c[K_SHAPE_EXIT + 2] * e3
        w_tail = c[K_SHAPE_TAIL] * e1 + c[K_SHAPE_TAIL + 1] * e2 + c[K_SHAPE_TAIL + 2] * e3
        slope_elev = (c[K_SLOPE_ELEVATOR_1_M] * e1 + c[K_SLOPE_ELEVATOR_1_M + 1] * e2
                      + c[K_SLOPE_ELEVATOR_1_M + 2] * e3)
    else:
        w_nose = w_corner = w_exit = w_tail = slope_elev = 0.0
    xcg = c[K_CG_X_M]
    psi_lf = -c[K_TAU_LOWER_RAD] + (w_corner - w_nose) / c[K_FOREBODY_LENGTH_M]
    psi_uf = c[K_TAU_UPPER_RAD] - w_nose / xcg
    psi_ua = c[K_TAU_UPPER_RAD] + w_tail / (c[K_LENGTH_M] - xcg)
    psi_n = (w_exit - w_corner) / c[K_ENGINE_LENGTH_M]
    psi_a = c[K_AFT_ANGLE_RAD] + (w_tail - w_exit) / (c[K_LENGTH_M] - c[K_EXIT_X_M])
    return BentGeometry(w_nose, w_corner, w_exit, w_tail, psi_lf, psi_uf, psi_ua, psi_n, psi_a,
                        de - slope_elev)


def forebody_stage(c, fs: Freestream, geo: BentGeometry, v: float, alpha: float) -> Forebody:
    """Lower forebody: the weak oblique bow shock at alpha - psi_lf (thesis Section 2.1), the
    translating cowl whose lip sits on the shock (no spillage), the captured stream tube
    m_dot = rho V (x_lip sin alpha + (z_nose - z_lip) cos alpha), and the lower forebody's
    pressure force (p_b - p_inf) L_lf (-sin psi, cos psi) at the panel mid-point."""
    bow_turn = alpha - geo.psi_lower_forebody_rad
    if not (bow_turn > 0.0):
        domain_error(ERR_BOW, bow_turn, 0.0, 0.5 * math.pi)
    beta, m_b, pr_b, tr_b = oblique_shock(fs.mach, bow_turn)
    p_b = fs.pressure_Pa * pr_b
    t_b = fs.temperature_K * tr_b
    sigma = beta - alpha  # shock inclination below the body axis
    z_lip = c[K_COWL_Z_M] + geo.w_corner_m
    dz_lip = geo.w_nose_m - z_lip  # > 0: the lip is below the nose
    tan_sigma = math.tan(sigma)
    lip_lo, lip_hi = c[K_LIP_LO_M], c[K_LIP_HI_M]
    if not (tan_sigma > dz_lip / lip_hi):
        domain_error(ERR_COWL, dz_lip / tan_sigma if tan_sigma > 0.0 else math.inf, lip_lo, lip_hi)
    x_lip = dz_lip / tan_sigma
    if x_lip < lip_lo:
        domain_error(ERR_COWL, x_lip, lip_lo, lip_hi)
    capture = x_lip * fs.sin_alpha + dz_lip * fs.cos_alpha
    mdot = fs.density_kg_m3 * v * capture
    u_b = m_b * math.sqrt(GAMMA_AIR * R_AIR_J_KG_K * t_b)
    pbg = p_b - fs.pressure_Pa
    psi_lf = geo.psi_lower_forebody_rad
    slf, clf = math.sin(psi_lf), math.cos(psi_lf)
    flf = pbg * c[K_LOWER_FOREBODY_PANEL_M]
    fx, fz = -flf * slf, flf * clf
    moment = c[K_ARM_LOWER_FOREBODY_Z_M] * fx - c[K_ARM_LOWER_FOREBODY_X_M] * fz
    return Forebody(beta, m_b, p_b, t_b, u_b, pbg, x_lip, capture, mdot, slf, clf, flf, fx, fz,
                    moment)


def inlet_scramjet_stage(c, fs: Freestream, geo: BentGeometry, fb: Forebody, phi: float) -> Engine:
    """Inlet and scramjet (:func:`~hsv_components.physics.propulsion.scramjet`, thesis Section 2.1,
    Fig. 2.2): the inlet turning shock onto the engine axis, diffuser, Rayleigh combustor,
    internal nozzle; and the momentum entering at the inlet plane, m_dot u_b + (p_b - p_inf)
    A_b, along the lower forebody, x thrust_multiplier, with its moment."""
    inlet_turn = (geo.psi_nacelle_rad - geo.psi_lower_forebody_rad
                  if c[K_INLET_SHOCK] != 0.0 else 0.0)
    me, pe, ue, area_e, area_b, choke, m3 = scramjet(
        fb.mach, fb.pressure_Pa, fb.temperature_K, fb.mass_flow_kg_s_m, phi, inlet_turn,
        c[K_DIFFUSER_AREA_RATIO], c[K_NOZZLE_AREA_RATIO], c[K_COMBUSTION_EFFICIENCY],
        c[K_STOICH_FUEL_AIR_RATIO], c[K_HEATING_VALUE_J_KG])
    f_in = c[K_THRUST_MULTIPLIER] * (fb.mass_flow_kg_s_m * fb.velocity_m_s
                                     + fb.gauge_pressure_Pa * area_b)
    fx_in, fz_in = f_in * fb.cos_psi, f_in * fb.sin_psi
    moment = c[K_ARM_INLET_Z_M] * fx_in - c[K_ARM_INLET_X_M] * fz_in
    return Engine(me, pe, ue, area_e, area_b, choke, m3, f_in, fx_in, fz_in, moment)


def nozzle_plume_stage(c, fs: Freestream, geo: BentGeometry, fb: Forebody, en: Engine,
                       phi: float) -> NozzlePlume:
    """Nozzle exit and plume: the momentum leaving the exit, m_dot (1 + f_st phi) u_e +
    (p_e - p_inf) A_e along the engine axis, and the exhaust's pressure on the lower aftbody by
    the plume law (:func:`~hsv_components.physics.aerodynamics.plume_pressure_integrals`), both
    x thrust_multiplier, with their moments."""
    kt = c[K_THRUST_MULTIPLIER]
    p_inf = fs.pressure_Pa
    f_out = kt * (fb.mass_flow_kg_s_m * (1.0 + c[K_STOICH_FUEL_AIR_RATIO] * phi) * en.exit_velocity_m_s
                  + (en.exit_pressure_Pa - p_inf) * en.exit_area_m2_m)
    psi_n = geo.psi_nacelle_rad
    sn, cn = math.sin(psi_n), math.cos(psi_n)
    fx_out, fz_out = -f_out * cn, -f_out * sn
    m_out = c[K_ARM_EXIT_Z_M] * fx_out - c[K_ARM_EXIT_X_M] * fz_out
    f_pl, g_pl = plume_pressure_integrals(en.exit_pressure_Pa, p_inf, c[K_AFT_SURFACE_LENGTH_M])
    f_pl *= kt
    g_pl *= kt
    psi_a = geo.psi_aftbody_rad
    spa, cpa = math.sin(psi_a), math.cos(psi_a)
    fx_pl, fz_pl = -f_pl * spa, f_pl * cpa
    m_pl = -f_pl * (c[K_ARM_AFTBODY_START_Z_M] * spa + c[K_ARM_AFTBODY_START_X_M] * cpa) - g_pl
    return NozzlePlume(f_out, fx_out, fz_out, m_out, sn, cn, f_pl, spa, cpa, fx_pl, fz_pl, m_pl)


def upper_surfaces_stage(c, fs: Freestream, geo: BentGeometry, alpha: float) -> UpperSurfaces:
    """Upper forebody and aftbody by shock-expansion theory
    (:func:`~hsv_components.physics.aerodynamics.turn_flow`): the turn psi_uf - alpha from the free
    stream, then psi_ua - psi_uf between the two panels; forces (p - p_inf) L (sin psi,
    -cos psi) at the panel mid-points."""
    p_inf = fs.pressure_Pa
    psi_uf, psi_ua = geo.psi_upper_forebody_rad, geo.psi_upper_aftbody_rad
    m_uf, pr_uf, tr_uf = turn_flow(fs.mach, psi_uf - alpha)
    m_ua, pr_ua, tr_ua = turn_flow(m_uf, psi_ua - psi_uf)
    p_uf = p_inf * pr_uf
    p_ua = p_uf * pr_ua
    fuf = (p_uf - p_inf) * c[K_UPPER_FOREBODY_PANEL_M]
    fua = (p_ua - p_inf) * c[K_UPPER_AFTBODY_PANEL_M]
    suf, cuf = math.sin(psi_uf), math.cos(psi_uf)
    sua, cua = math.sin(psi_ua), math.cos(psi_ua)
    fx_f, fz_f = fuf * suf, -fuf * cuf
    m_f = c[K_ARM_UPPER_FOREBODY_Z_M] * fx_f - c[K_ARM_UPPER_FOREBODY_X_M] * fz_f
    fx_a, fz_a = fua * sua, -fua * cua
    m_a = c[K_ARM_UPPER_AFTBODY_Z_M] * fx_a - c[K_ARM_UPPER_AFTBODY_X_M] * fz_a
    return UpperSurfaces(m_uf, p_uf, tr_uf, m_ua, p_ua, tr_ua, fuf, fua, suf, cuf, sua, cua,
                         fx_f, fz_f, m_f, fx_a, fz_a, m_a)


def nacelle_stage(c, fs: Freestream, geo: BentGeometry, fb: Forebody, npl: NozzlePlume,
                  alpha: float) -> Nacelle:
    """Nacelle underside (cowl), from the lip to the engine exit: a lower surface of
    inclination psi_n, shock or expansion at alpha - psi_n, its force at the mid-point."""
    m_n, pr_n, tr_n = turn_flow(fs.mach, alpha - geo.psi_nacelle_rad)
    x_exit = c[K_EXIT_X_M]
    len_n = x_exit - fb.cowl_lip_x_m
    fn = (pr_n - 1.0) * fs.pressure_Pa * len_n
    fx, fz = -fn * npl.sin_psi_nacelle, fn * npl.cos_psi_nacelle
    rx_n = 0.5 * (fb.cowl_lip_x_m + x_exit) - c[K_CG_X_M]
    moment = c[K_ARM_COWL_Z_M] * fx - rx_n * fz
    return Nacelle(m_n, pr_n, tr_n, len_n, fn, rx_n, fx, fz, moment)


def control_surface_stage(c, fs: Freestream, geo: BentGeometry, alpha: float) -> Elevator:
    """Elevator: a flat plate at incidence alpha + delta_e (minus the local bending slope),
    chord angle -delta_e; a shock on one face, an expansion on the other (thesis Section 2.1,
    Bolender & Doman's control surface); the normal force at the hinge point."""
    de_eff = geo.elevator_effective_rad
    inc = alpha + de_eff
    m_lo, pr_lo, tr_lo = turn_flow(fs.mach, inc)
    m_up, pr_up, tr_up = turn_flow(fs.mach, -inc)
    n_el = (pr_lo - pr_up) * fs.pressure_Pa * c[K_ELEVATOR_CHORD_M]
    s_de, c_de = math.sin(de_eff), math.cos(de_eff)
    fx, fz = n_el * s_de, n_el * c_de
    moment = c[K_ARM_ELEVATOR_Z_M] * fx - c[K_ARM_ELEVATOR_X_M] * fz
    return Elevator(m_lo, pr_lo, tr_lo, m_up, pr_up, tr_up, n_el, s_de, c_de, fx, fz, moment)


def skin_friction_stage(c, fs: Freestream, fb: Forebody, up: UpperSurfaces, nac: Nacelle,
                        el: Elevator, npl: NozzlePlume, sums: ForceSums) -> ForceSums:
    """Skin friction along each wetted panel (aft), Eckert's reference temperature
    (:func:`~hsv_components.physics.aerodynamics.skin_friction_stress`; the viscous extension of
    Bolender--Doman by Oppenheimer et al.), added to the running sums ``sums`` panel by panel
    in the order lower forebody, upper forebody, upper aftbody, nacelle, elevator.  Returns
    ``sums`` unchanged when the friction factor is 0."""
    k_cf = c[K_SKIN_FRICTION_FACTOR]
    fx_a, fz_a, m_y = sums.fx_N_m, sums.fz_N_m, sums.moment_N_m_m
    if k_cf > 0.0:
        tw = c[K_WALL_TEMPERATURE_K]
        t_inf, p_inf = fs.temperature_K, fs.pressure_Pa
        len_lf = c[K_LOWER_FOREBODY_PANEL_M]
        ft = k_cf * skin_friction_stress(fb.mach, fb.pressure_Pa, fb.temperature_K, len_lf, tw) * len_lf
        fx, fz = ft * fb.cos_psi, ft * fb.sin_psi
        m_y += c[K_ARM_LOWER_FOREBODY_Z_M] * fx - c[K_ARM_LOWER_FOREBODY_X_M] * fz
        fx_a += fx
        fz_a += fz
        len_uf = c[K_UPPER_FOREBODY_PANEL_M]
        ft = k_cf * skin_friction_stress(up.forebody_mach, up.forebody_pressure_Pa,
                                         t_inf * up.forebody_temperature_ratio, len_uf, tw) * len_uf
        fx, fz = ft * up.cos_psi_forebody, ft * up.sin_psi_forebody
        m_y += c[K_ARM_UPPER_FOREBODY_Z_M] * fx - c[K_ARM_UPPER_FOREBODY_X_M] * fz
        fx_a += fx
        fz_a += fz
        len_ua = c[K_UPPER_AFTBODY_PANEL_M]
        ft = (k_cf * skin_friction_stress(up.aftbody_mach, up.aftbody_pressure_Pa,
                                          t_inf * up.forebody_temperature_ratio * up.aftbody_temperature_ratio,
                                          len_ua, tw) * len_ua)
        fx, fz = ft * up.cos_psi_aftbody, ft * up.sin_psi_aftbody
        m_y += c[K_ARM_UPPER_AFTBODY_Z_M] * fx - c[K_ARM_UPPER_AFTBODY_X_M] * fz
        fx_a += fx
        fz_a += fz
        len_n = nac.length_m
        ft = k_cf * skin_friction_stress(nac.mach, p_inf * nac.pressure_ratio, t_inf * nac.temperature_ratio,
                                         len_n, tw) * len_n
        fx, fz = ft * npl.cos_psi_nacelle, ft * npl.sin_psi_nacelle
        m_y += c[K_ARM_COWL_Z_M] * fx - nac.arm_x_m * fz
        fx_a += fx
        fz_a += fz
        chord = c[K_ELEVATOR_CHORD_M]
        ft = k_cf * chord * (
            skin_friction_stress(el.lower_mach, p_inf * el.lower_pressure_ratio,
                                 t_inf * el.lower_temperature_ratio, chord, tw)
            + skin_friction_stress(el.upper_mach, p_inf * el.upper_pressure_ratio,
                                   t_inf * el.upper_temperature_ratio, chord, tw))
        fx, fz = ft * el.cos_deflection, -ft * el.sin_deflection
        m_y += c[K_ARM_ELEVATOR_Z_M] * fx - c[K_ARM_ELEVATOR_X_M] * fz
        fx_a += fx
        fz_a += fz
    return ForceSums(fx_a, fz_a, m_y)


def bookkeeping_stage(c, fs: Freestream, aero: ForceSums, fx_prop: float, fz_prop: float,
                      m_prop: float) -> Bookkeeping:
    """Thrust along the body axis, lift and drag in wind axes (Eq. 2.1--2.2 with T along the
    body axis: the body-normal part of the propulsive force goes into L and D), and the
    dispersion of the aerodynamic parts, + (k - 1) x (aerodynamic lift, drag, moment), exactly
    0 at the nominal k = 1.  ``aero`` is the aerodynamic force sum; its moment includes the
    propulsive one, ``m_prop``."""
    sa, ca = fs.sin_alpha, fs.cos_alpha
    fx_a, fz_a, m_y = aero.fx_N_m, aero.fz_N_m, aero.moment_N_m_m
    thrust = -fx_prop
    x_fwd = -fx_a
    z_up = fz_a + fz_prop
    lift = x_fwd * sa + z_up * ca
    drag = -x_fwd * ca + z_up * sa
    d_lift = c[K_LIFT_INCREMENT] * (x_fwd * sa + fz_a * ca)
    d_drag = c[K_DRAG_INCREMENT] * (-x_fwd * ca + fz_a * sa)
    lift += d_lift
    drag += d_drag
    m_y += c[K_MOMENT_INCREMENT] * (m_y - m_prop)
    x_fwd += d_lift * sa - d_drag * ca
    z_up += d_lift * ca + d_drag * sa
    return Bookkeeping(thrust, lift, drag, m_y, thrust + x_fwd, z_up)


def modal_forces_stage(c, cum, fs: Freestream, fb: Forebody, en: Engine, npl: NozzlePlume,
                       up: UpperSurfaces, nac: Nacelle, el: Elevator) -> ModalForces:
    """Generalized forces N_i / m_i (thesis Eq. 2.6): the vertical surface loads against the
    mode shapes; aerodynamic loads x lift_multiplier, propulsive (inlet force, plume) x
    thrust_multiplier.  Panel pressures use the panel-mean shapes, the nacelle load is spread
    uniformly over [x_lip, x_exit] (cumulative shape integrals), the plume pressure is
    integrated at Gauss nodes.  0 for the rigid model.

    The plume pressures at the nodes and the interpolation weight at x_lip are the same for
    the three modes and are formed once (the same operations as per mode, so the same bits).
    """
    if c[K_FLEXIBLE] == 0.0:
        return ModalForces(0.0, 0.0, 0.0)
    kl = c[K_LIFT_MULTIPLIER]
    kt = c[K_THRUST_MULTIPLIER]
    p_inf = fs.pressure_Pa
    pe = en.exit_pressure_Pa
    fzu_lf = kl * fb.panel_force_N_m * fb.cos_psi
    fzu_uf = -kl * up.forebody_force_N_m * up.cos_psi_forebody
    fzu_ua = -kl * up.aftbody_force_N_m * up.cos_psi_aftbody
    fzn = kl * nac.force_N_m * npl.cos_psi_nacelle / nac.length_m
    fz_el_n = kl * el.fz_N_m
    fz_in = en.fz_inlet_N_m
    ratio = pe / p_inf - 1.0
    # plume gauge pressure at the nodes (_N_PLUME_NODES = 6)
    g0 = pe / (1.0 + c[K_PLUME_S] * ratio) - p_inf
    g1 = pe / (1.0 + c[K_PLUME_S + 1] * ratio) - p_inf
    g2 = pe / (1.0 + c[K_PLUME_S + 2] * ratio) - p_inf
    g3 = pe / (1.0 + c[K_PLUME_S + 3] * ratio) - p_inf
    g4 = pe / (1.0 + c[K_PLUME_S + 4] * ratio) - p_inf
    g5 = pe / (1.0 + c[K_PLUME_S + 5] * ratio) - p_inf
    kc = kt * npl.cos_psi_aftbody
    # _interp(x_lip, ...) of every mode: the index and the weight once; ``cum`` is flat,
    # mode-major (no row views: a view of a compiled array costs two atomic reference counts)
    x0, dx = c[K_CUM_X0_M], c[K_CUM_DX_M]
    x_lip = fb.cowl_lip_x_m
    n_cum = len(cum) // _N_MODES
    j = int((x_lip - x0) / dx)
    if j < 0:
        j = 0
    elif j > n_cum - 2:
        j = n_cum - 2
    f = (x_lip - (x0 + j * dx)) / dx
    n1 = n2 = n3 = 0.0
    for i in range(_N_MODES):
        q = (fzu_lf * c[K_MEAN_SHAPE_LOWER_FOREBODY + i] + fzu_uf * c[K_MEAN_SHAPE_UPPER_FOREBODY + i]
             + fzu_ua * c[K_MEAN_SHAPE_UPPER_AFTBODY + i] + fz_in * c[K_SHAPE_CORNER + i]
             + fz_el_n * c[K_SHAPE_ELEVATOR + i])
        jj = i * n_cum + j
        q += fzn * (c[K_CUM_SHAPE_EXIT_M + i] - (cum[jj] + f * (cum[jj + 1] - cum[jj])))
        w = K_PLUME_WEIGHT_M + i * _N_PLUME_NODES
        acc = 0.0
        acc += c[w] * g0
        acc += c[w + 1] * g1
        acc += c[w + 2] * g2
        acc += c[w + 3] * g3
        acc += c[w + 4] * g4
        acc += c[w + 5] * g5
        q += kc * acc
        q *= c[K_INV_MODAL_MASS_M_KG + i]
        if i == 0:
            n1 = q
        elif i == 1:
            n2 = q
        else:
            n3 = q
    return ModalForces(n1, n2, n3)


def truth_model_stages(c, cum, v: float, alpha: float, h: float, de: float, phi: float,
                       e1: float, e2: float, e3: float):
    """All the stages at one state: ``(KernelLoads, Freestream)`` (the derivative reuses the
    free stream's sin/cos alpha).  See :func:`truth_model_loads`."""
    fs = freestream_stage(c, v, alpha, h, de, phi)
    geo = bent_geometry_stage(c, de, e1, e2, e3)
    fb = forebody_stage(c, fs, geo, v, alpha)
    en = inlet_scramjet_stage(c, fs, geo, fb, phi)
    npl = nozzle_plume_stage(c, fs, geo, fb, en, phi)
    # the propulsive moment and force (inlet plane, exit, plume), summed in this order
    m_prop = en.moment_inlet_N_m_m
    m_prop += npl.moment_exit_N_m_m
    m_prop += npl.moment_plume_N_m_m
    fx_prop = en.fx_inlet_N_m + npl.fx_exit_N_m + npl.fx_plume_N_m
    fz_prop = en.fz_inlet_N_m + npl.fz_exit_N_m + npl.fz_plume_N_m
    # the external aerodynamic panels, summed in this order
    up = upper_surfaces_stage(c, fs, geo, alpha)
    nac = nacelle_stage(c, fs, geo, fb, npl, alpha)
    el = control_surface_stage(c, fs, geo, alpha)
    m_y = m_prop
    m_y += fb.moment_N_m_m
    m_y += up.moment_forebody_N_m_m
    m_y += up.moment_aftbody_N_m_m
    m_y += nac.moment_N_m_m
    m_y += el.moment_N_m_m
    fx_a = fb.fx_N_m
    fx_a += up.fx_forebody_N_m
    fx_a += up.fx_aftbody_N_m
    fx_a += nac.fx_N_m
    fx_a += el.fx_N_m
    fz_a = fb.fz_N_m
    fz_a += up.fz_forebody_N_m
    fz_a += up.fz_aftbody_N_m
    fz_a += nac.fz_N_m
    fz_a += el.fz_N_m
    aero = skin_friction_stage(c, fs, fb, up, nac, el, npl, ForceSums(fx_a, fz_a, m_y))
    bk = bookkeeping_stage(c, fs, aero, fx_prop, fz_prop, m_prop)
    mf = modal_forces_stage(c, cum, fs, fb, en, npl, up, nac, el)
    if not (bk.thrust_N_m == bk.thrust_N_m and bk.lift_N_m == bk.lift_N_m
            and bk.drag_N_m == bk.drag_N_m and bk.pitch_moment_N_m_m == bk.pitch_moment_N_m_m
            and mf.n1_m_s2 == mf.n1_m_s2 and mf.n2_m_s2 == mf.n2_m_s2 and mf.n3_m_s2 == mf.n3_m_s2):
        # a relation left its domain somewhere (compiled kernel variants return NaN):
        # the plain-Python re-run raises the error that names it
        domain_error(ERR_VELOCITY, math.nan, 0.0, math.inf)
    loads = KernelLoads(bk.thrust_N_m, bk.lift_N_m, bk.drag_N_m, bk.pitch_moment_N_m_m,
                        mf.n1_m_s2, mf.n2_m_s2, mf.n3_m_s2, fs.mach, fs.dynamic_pressure_Pa,
                        fs.speed_of_sound_m_s, fb.bow_shock_angle_rad, fb.cowl_lip_x_m,
                        fb.capture_height_m, fb.mass_flow_kg_s_m, en.choking_ratio,
                        en.combustor_mach, en.exit_mach, en.exit_pressure_Pa,
                        bk.force_x_forward_N_m, bk.force_z_up_N_m)
    return loads, fs


def truth_model_loads(c, cum, v: float, alpha: float, h: float, de: float, phi: float,
                      e1: float, e2: float, e3: float) -> KernelLoads:
    """Forces, moment, modal forces and diagnostics at one state: the hot path.

    ``c`` is the constant vector (:data:`CONSTANTS`, indices ``K_*``), ``cum`` the three
    cumulative mode-shape integrals on the grid CUM_X0_M + j CUM_DX_M, one after the other.  Plain Python or compiled (:mod:`hsv_components.jit`);
    returns the named tuple :class:`KernelLoads` (fields :data:`LOAD_FIELDS`).
    """
    return truth_model_stages(c, cum, v, alpha, h, de, phi, e1, e2, e3)[0]


def truth_model_load_values(c, cum, v: float, alpha: float, h: float, de: float, phi: float,
                            e1: float, e2: float, e3: float) -> tuple:
    """:func:`truth_model_loads` as a plain tuple in the order of :data:`LOAD_FIELDS` (the
    Python boundary: numba returns a plain tuple to Python 0.5 us faster than a named one;
    :meth:`TruthModelLoads.from_kernel` reads it by the positions of the names)."""
    return truth_model_loads(c, cum, v, alpha, h, de, phi, e1, e2, e3)[0:N_LOADS]


def truth_model_derivatives(c, cum, x, u, out) -> None:
    """Eq. 2.1--2.6 into ``out`` (length 11) at state ``x`` and input ``u`` (kernel form)."""
    v = x[0]
    alpha = x[1]
    q = x[2]
    h = x[3]
    theta = x[4]
    e1 = x[5]
    e1d = x[6]
    e2 = x[7]
    e2d = x[8]
    e3 = x[9]
    e3d = x[10]
    ld, fs = truth_model_stages(c, cum, v, alpha, h, u[0], u[1], e1, e2, e3)
    thrust, lift, drag, m_y = ld.thrust_N_m, ld.lift_N_m, ld.drag_N_m, ld.pitch_moment_N_m_m
    gamma = theta - alpha
    sa, ca = fs.sin_alpha, fs.cos_alpha
    inv_m = c[K_INV_MASS_M_KG]
    g = c[K_GRAVITY_M_S2]
    cg = math.cos(gamma)
    out[0] = (thrust * ca - drag) * inv_m - g * math.sin(gamma)
    vr = v / (c[K_EARTH_RADIUS_M] + h) if c[K_EARTH_CURVATURE] != 0.0 else 0.0
    out[1] = -(lift + thrust * sa) * inv_m / v + q + (g / v - vr) * cg
    out[2] = m_y * c[K_INV_PITCH_INERTIA_1_KG_M]
    out[3] = v * math.sin(gamma)
    out[4] = q
    if c[K_FLEXIBLE] != 0.0:
        out[5] = e1d
        out[6] = -c[K_TWO_ZETA_OMEGA_RAD_S] * e1d - c[K_OMEGA2_RAD2_S2] * e1 + ld.modal_force_1_m_s2
        out[7] = e2d
        out[8] = -c[K_TWO_ZETA_OMEGA_RAD_S + 1] * e2d - c[K_OMEGA2_RAD2_S2 + 1] * e2 + ld.modal_force_2_m_s2
        out[9] = e3d
        out[10] = -c[K_TWO_ZETA_OMEGA_RAD_S + 2] * e3d - c[K_OMEGA2_RAD2_S2 + 2] * e3 + ld.modal_force_3_m_s2
    else:
        for i in range(5, 11):
            out[i] = 0.0


#: the stages in the order truth_model_stages runs them (each compiled, each tested)
STAGES = (freestream_stage, bent_geometry_stage, forebody_stage, inlet_scramjet_stage,
          nozzle_plume_stage, upper_surfaces_stage, nacelle_stage, control_surface_stage,
          skin_friction_stage, bookkeeping_stage, modal_forces_stage)
# each stage is compiled on its own (and tested so) and, at numba's IR level, into
# truth_model_stages: no call, no copy of the named tuples (measured: 1.39 -> 1.22 us per
# derivative in DOPRI5; truth_model_stages itself stays a call, inlining it gained nothing
# measurable and cost 8 s more of first compilation)
for _stage in STAGES:
    setattr(_stage, KERNEL_OPTIONS_ATTRIBUTE, {"inline": "always"})
_KERNELS: dict = {}
_PY_RK4 = bind_rk4(truth_model_derivatives)
_PY_PAIRS = {key: bind_pair(truth_model_derivatives, key) for key in PAIRS}


def _compiled_kernels() -> dict:
    """The compiled truth-model kernels (built on first use; empty without numba)."""
    if not _KERNELS and JIT_ENABLED:
        from . import aerodynamics, atmosphere, gasdynamics, propulsion
        bindings = dict(gasdynamics.KERNEL_VARIANTS)
        bindings.update(atmosphere.KERNEL_VARIANTS)
        bindings["domain_error"] = error_hook_kernel
        bindings["choking_error"] = error_hook_kernel
        bindings["model_derivatives"] = truth_model_derivatives
        funcs = list(gasdynamics.KERNEL_HELPERS) + list(atmosphere.KERNEL_HELPERS) + [
            aerodynamics.turn_flow, aerodynamics.plume_pressure_integrals,
            aerodynamics.skin_friction_stress, propulsion.scramjet, _interp, *STAGES,
            truth_model_stages, truth_model_loads, truth_model_load_values, truth_model_derivatives,
            rk4_advance, *KERNEL_FUNCTIONS]
        _KERNELS.update(compile_kernel(funcs, bindings, tag="truth_model"))
    return _KERNELS


class TruthModel:
    """The truth model for one parameter record; call :meth:`derivatives` as ``f(t, x, u)``.

    Parameters
    ----------
    params : VehicleParameters, optional
        Defaults to :func:`~hsv_components.physics.params.default_parameters` (the calibrated set).
    check_envelope : bool
        Raise :class:`~hsv_components.errors.EnvelopeError` outside thesis Table 2.2
        (default True).
    check_inputs : bool
        Raise :class:`~hsv_components.errors.InputLimitError` for inputs outside Table 2.1
        (default True).  Never clipped.
    jit : bool, optional
        Use the compiled kernel (default: when numba is available, :data:`JIT_ENABLED`).
        The plain-Python path gives the same numbers and raises the same errors.
    """

    def __init__(self, params: VehicleParameters | None = None, *, check_envelope: bool = True,
                 check_inputs: bool = True, jit: bool | None = None):
        p = params if params is not None else default_parameters()
        self.params = p
        self.check_envelope = check_envelope
        self.check_inputs = check_inputs
        self._atmosphere = atmosphere_function(p.atmosphere)
        L, lf, ln = p.length_m, p.forebody_length_m, p.engine_length_m
        tu, tl = p.upper_forebody_angle_rad, p.lower_forebody_angle_rad
        xcg, zcg = p.cg_x_m, p.cg_z_m
        self.z_corner_m = -lf * math.tan(tl)
        self.x_exit_m = lf + ln
        self.z_tail_m = L * math.tan(tu)
        self.z_cowl_m = self.z_corner_m - p.inlet_height_m
        self.z_engine_m = self.z_corner_m - 0.5 * p.inlet_height_m
        dx_aft = L - self.x_exit_m
        dz_aft = self.z_tail_m - self.z_corner_m
        #: lower aftbody inclination to the body axis (closed tail) [rad]
        self.aft_angle_rad = math.atan2(dz_aft, dx_aft)
        self.aft_surface_length_m = math.hypot(dx_aft, dz_aft)
        #: tau_2 of Bolender--Doman: the aftbody angle relative to the upper surface
        self.tau2_rad = self.aft_angle_rad - tu
        z_upper_cg = xcg * math.tan(tu)
        mm = modal_model(p)
        self.modal = mm
        shape = [[float(mm.shape(i, xs_)) for i in range(_N_MODES)]
                 for xs_ in (0.0, lf, self.x_exit_m, L, p.elevator_x_m)]
        tabs = [mm.cumulative_table(i) for i in range(_N_MODES)]
        xs = tabs[0][0]
        cum_x0, cum_dx = float(xs[0]), float(xs[1] - xs[0])
        cum = [[float(v) for v in t[1]] for t in tabs]
        nodes, weights = np.polynomial.legendre.leggauss(_N_PLUME_NODES)
        s_frac = 0.5 * (nodes + 1.0)
        x_nodes = self.x_exit_m + s_frac * dx_aft
        # weight_j * phi_i(x_j) * (ds = L_s/2 d(node)) folded together, mode-major
        plume_w = [float(0.5 * self.aft_surface_length_m * weights[j] * mm.shape(i, x_nodes[j]))
                   for i in range(_N_MODES) for j in range(_N_PLUME_NODES)]
        omega = p.mode_frequencies_rad_s
        zeta = p.mode_damping_ratios
        record = dict(
            CHECK_ENVELOPE=1.0 if check_envelope else 0.0,
            CHECK_INPUTS=1.0 if check_inputs else 0.0,
            ATMOSPHERE_CODE=float(ATMOSPHERE_CODES[p.atmosphere]),
            FLEXIBLE=1.0 if p.flexible else 0.0,
            INLET_SHOCK=1.0 if p.inlet_turning_shock else 0.0,
            EARTH_CURVATURE=1.0 if p.earth_curvature else 0.0,
            MACH_LO=p.mach_range[0], MACH_HI=p.mach_range[1],
            ALTITUDE_LO_M=p.altitude_range_m[0], ALTITUDE_HI_M=p.altitude_range_m[1],
            ALPHA_LO_RAD=p.alpha_range_rad[0], ALPHA_HI_RAD=p.alpha_range_rad[1],
            ELEVATOR_LO_RAD=p.elevator_range_rad[0], ELEVATOR_HI_RAD=p.elevator_range_rad[1],
            FUEL_AIR_LO=p.fuel_air_ratio_range[0], FUEL_AIR_HI=p.fuel_air_ratio_range[1],
            FOREBODY_LENGTH_M=lf, ENGINE_LENGTH_M=ln, LENGTH_M=L, TAU_UPPER_RAD=tu,
            TAU_LOWER_RAD=tl, CG_X_M=xcg, COWL_Z_M=self.z_cowl_m, EXIT_X_M=self.x_exit_m,
            AFT_ANGLE_RAD=self.aft_angle_rad, AFT_SURFACE_LENGTH_M=self.aft_surface_length_m,
            LOWER_FOREBODY_PANEL_M=lf / math.cos(tl),
            UPPER_FOREBODY_PANEL_M=xcg / math.cos(tu),
            UPPER_AFTBODY_PANEL_M=(L - xcg) / math.cos(tu),
            LIP_LO_M=p.cowl_lip_range_m[0], LIP_HI_M=p.cowl_lip_range_m[1],
            ELEVATOR_CHORD_M=p.elevator_chord_m,
            # panel reference points relative to the c.g.
            ARM_LOWER_FOREBODY_X_M=0.5 * lf - xcg, ARM_LOWER_FOREBODY_Z_M=0.5 * self.z_corner_m - zcg,
            ARM_UPPER_FOREBODY_X_M=0.5 * xcg - xcg, ARM_UPPER_FOREBODY_Z_M=0.5 * z_upper_cg - zcg,
            ARM_UPPER_AFTBODY_X_M=0.5 * (xcg + L) - xcg,
            ARM_UPPER_AFTBODY_Z_M=0.5 * (z_upper_cg + self.z_tail_m) - zcg,
            ARM_INLET_X_M=lf - xcg, ARM_INLET_Z_M=self.z_engine_m - zcg,
            ARM_EXIT_X_M=self.x_exit_m - xcg, ARM_EXIT_Z_M=self.z_engine_m - zcg,
            ARM_AFTBODY_START_X_M=self.x_exit_m - xcg, ARM_AFTBODY_START_Z_M=self.z_corner_m - zcg,
            ARM_ELEVATOR_X_M=p.elevator_x_m - xcg, ARM_ELEVATOR_Z_M=p.elevator_z_m - zcg,
            ARM_COWL_Z_M=self.z_cowl_m - zcg,
            DIFFUSER_AREA_RATIO=p.diffuser_area_ratio, NOZZLE_AREA_RATIO=p.nozzle_area_ratio,
            COMBUSTION_EFFICIENCY=p.dispersed_combustion_efficiency,
            STOICH_FUEL_AIR_RATIO=p.stoichiometric_fuel_air_ratio,
            HEATING_VALUE_J_KG=p.fuel_heating_value_J_kg,
            SKIN_FRICTION_FACTOR=p.skin_friction_factor, WALL_TEMPERATURE_K=p.wall_temperature_K,
            # the dispersed mass and inertia (mass_multiplier, pitch_inertia_multiplier)
            INV_MASS_M_KG=1.0 / p.dispersed_mass_kg_m,
            INV_PITCH_INERTIA_1_KG_M=1.0 / p.pitch_inertia_kg_m2_m,
            GRAVITY_M_S2=p.gravity_m_s2, EARTH_RADIUS_M=p.earth_radius_m,
            CUM_X0_M=cum_x0, CUM_DX_M=cum_dx,
            SHAPE_NOSE=shape[0], SHAPE_CORNER=shape[1], SHAPE_EXIT=shape[2], SHAPE_TAIL=shape[3],
            SHAPE_ELEVATOR=shape[4],
            SLOPE_ELEVATOR_1_M=[float(mm.slope(i, p.elevator_x_m)) for i in range(_N_MODES)],
            MEAN_SHAPE_LOWER_FOREBODY=[mm.mean_shape(i, 0.0, lf) for i in range(_N_MODES)],
            MEAN_SHAPE_UPPER_FOREBODY=[mm.mean_shape(i, 0.0, xcg) for i in range(_N_MODES)],
            MEAN_SHAPE_UPPER_AFTBODY=[mm.mean_shape(i, xcg, L) for i in range(_N_MODES)],
            CUM_SHAPE_EXIT_M=[_interp(self.x_exit_m, cum_x0, cum_dx, cum[i]) for i in range(_N_MODES)],
            INV_MODAL_MASS_M_KG=[1.0 / mm.modal_mass_kg_m[i] for i in range(_N_MODES)],
            OMEGA2_RAD2_S2=[omega[i] * omega[i] for i in range(_N_MODES)],
            TWO_ZETA_OMEGA_RAD_S=[2.0 * zeta[i] * omega[i] for i in range(_N_MODES)],
            PLUME_S=[float(v) for v in s_frac], PLUME_WEIGHT_M=plume_w,
            THRUST_MULTIPLIER=p.thrust_multiplier, LIFT_MULTIPLIER=p.lift_multiplier,
            LIFT_INCREMENT=p.lift_multiplier - 1.0, DRAG_INCREMENT=p.drag_multiplier - 1.0,
            MOMENT_INCREMENT=p.pitch_moment_multiplier - 1.0,
        )
        c = CONSTANTS.pack(record)
        self._c = c
        self._cum = [v for row in cum for v in row]  # flat, mode-major
        self._c_arr = np.array(c)
        self._cum_arr = np.array(self._cum)
        kernels = _compiled_kernels() if (JIT_ENABLED if jit is None else jit) else {}
        if jit and not kernels:
            raise ValueError("TruthModel(jit=True): numba is not available (or HSV_COSIM_JIT=0)")
        self.jit = bool(kernels)
        self._k_loads = kernels.get("truth_model_load_values")
        self._k_deriv = kernels.get("truth_model_derivatives")
        self._k_rk4 = kernels.get("rk4_advance")
        self._k_pairs = {key: kernels.get(p.function) for key, p in PAIRS.items()} if kernels else {}

    # ------------------------------------------------------------------------------------

    def atmosphere_state(self, altitude_m: float) -> tuple[float, float, float, float]:
        """The state of the vehicle's atmosphere model at an altitude.

        Parameters
        ----------
        altitude_m : float
            Geometric altitude [m].

        Returns
        -------
        tuple of float
            (T [K], p [Pa], rho [kg/m^3], a [m/s]): temperature, pressure, density and speed
            of sound of the model named by ``params.atmosphere``.
        """
        return self._atmosphere(altitude_m)
    def check_state(self, velocity_m_s: float, alpha_rad: float, altitude_m: float,
                    speed_of_sound_m_s: float) -> None:
        """Raise :class:`EnvelopeError` if (M, h, alpha) is outside thesis Table 2.2."""
        p = self.params
        mach = velocity_m_s / speed_of_sound_m_s
        for code, value, (lo, hi) in ((ERR_MACH, mach, p.mach_range),
                                      (ERR_ALTITUDE, altitude_m, p.altitude_range_m),
                                      (ERR_ALPHA, alpha_rad, p.alpha_range_rad)):
            if not (lo <= value <= hi):
                domain_error(code, value, lo, hi)

    def check_input(self, elevator_rad: float, fuel_air_ratio: float) -> None:
        """Raise :class:`InputLimitError` if an input is outside thesis Table 2.1 (never clipped)."""
        p = self.params
        tol = INPUT_LIMIT_TOLERANCE
        for code, value, (lo, hi) in ((ERR_ELEVATOR, elevator_rad, p.elevator_range_rad),
                                      (ERR_PHI, fuel_air_ratio, p.fuel_air_ratio_range)):
            if not (lo - tol <= value <= hi + tol):
                domain_error(code, value, lo, hi)

    # ------------------------------------------------------------------------------------
    def _evaluate(self, v: float, alpha: float, h: float, de: float, phi: float,
                  e1: float, e2: float, e3: float) -> tuple:
        """The loads in the order of :data:`LOAD_FIELDS`: :func:`truth_model_load_values`
        compiled, or :func:`truth_model_loads` in plain Python (which raises the named error)."""
        if self._k_loads is not None:
            try:
                return self._k_loads(self._c_arr, self._cum_arr, v, alpha, h, de, phi, e1, e2, e3)
            except (KernelDomainError, ZeroDivisionError):
                pass  # re-run in Python for the error that names the quantity
        return truth_model_loads(self._c, self._cum, v, alpha, h, de, phi, e1, e2, e3)

    def loads(self, x, u) -> TruthModelLoads:
        """All forces and diagnostics at state ``x`` and input ``u`` (see :class:`TruthModelLoads`)."""
        r = self._evaluate(float(x[_S.VELOCITY]), float(x[_S.ALPHA]), float(x[_S.ALTITUDE]),
                           float(u[_I.ELEVATOR]), float(u[_I.FUEL_AIR_RATIO]),
                           float(x[_S.ETA1]), float(x[_S.ETA2]), float(x[_S.ETA3]))
        return TruthModelLoads.from_kernel(r)

    def derivatives(self, t: float, x, u, params=None) -> np.ndarray:
        """State derivative of thesis Eq. 2.1--2.6 (python-control's ``f(t, x, u, params)``).

        Parameters
        ----------
        t : float
            Time [s] (the model is autonomous).
        x : array_like, shape (11,)
            State, see :mod:`hsv_components.state`.
        u : array_like, shape (2,)
            [elevator_rad, fuel_air_ratio].
        params : ignored
            The parameter record is bound at construction.

        Returns
        -------
        numpy.ndarray, shape (11,)
            d x / d t in SI.

        Raises
        ------
        EnvelopeError, InputLimitError, OutOfDomainError
            Outside the envelope, the input limits or a flow regime; never NaN.
        """
        out = np.empty(N_STATES)
        if self._k_deriv is not None:
            xa = x if (type(x) is np.ndarray and x.dtype == np.float64) else np.asarray(x, dtype=float)
            ua = u if (type(u) is np.ndarray and u.dtype == np.float64) else np.asarray(u, dtype=float)
            try:
                self._k_deriv(self._c_arr, self._cum_arr, xa, ua, out)
                return out
            except (KernelDomainError, ZeroDivisionError):
                pass  # re-run in Python for the error that names the quantity
        xs = [float(v) for v in x]
        us = [float(v) for v in u]
        truth_model_derivatives(self._c, self._cum, xs, us, out)
        return out

    __call__ = derivatives

    def advance_adaptive(self, x, u, h_s: float, rtol: float = 1e-8, h_try_s: float = 0.0,
                         h_max_s: float = ADAPTIVE_H_MAX_S, pair: str = DEFAULT_PAIR,
                         ) -> tuple[np.ndarray, float, tuple[int, int, int]]:
        """The state after ``h_s`` with ``u`` held by an embedded Runge--Kutta pair under error
        control (``pair`` a key of :data:`hsv_components.integrators.PAIRS`: ``"dopri54"``,
        Dormand--Prince 5(4), the default, :func:`~hsv_components.integrators.dopri54_advance`;
        ``"tsit54"``, Tsitouras 5(4), :func:`~hsv_components.integrators.tsit54_advance`; absolute
        tolerance rtol x :data:`ADAPTIVE_STATE_SCALE`), landing exactly on ``h_s``.

        Returns
        -------
        (state, h_next_s, (accepted, rejected, evaluations))
            ``h_next_s`` is the step to start the next call with (``h_try_s``).

        Raises the model's named error where a step leaves the model's domain.
        """
        if not (h_s > 0.0 and math.isfinite(h_s)):
            raise ValueError(f"advance_adaptive: h_s={h_s!r} must be a finite number > 0")
        if not (0.0 < rtol < 1.0):
            raise ValueError(f"advance_adaptive: rtol={rtol!r} must be in (0, 1)")
        tab = embedded_pair(pair)
        atol = adaptive_atol(rtol)
        kernel = self._k_pairs.get(tab.key)
        if kernel is not None:
            xa = np.array(x, dtype=float)
            ua = np.array(u, dtype=float)
            out = np.empty(N_STATES)
            stats = np.zeros(3)
            try:
                h_next = kernel(self._c_arr, self._cum_arr, xa, ua, h_s, rtol, atol, h_try_s, h_max_s, out,
                                stats)
                return out, float(h_next), (int(stats[0]), int(stats[1]), int(stats[2]))
            except (KernelDomainError, ZeroDivisionError):
                pass  # re-run in Python for the error that names the quantity
        out = [0.0] * N_STATES
        stats = [0.0, 0.0, 0.0]
        h_next = _PY_PAIRS[tab.key](self._c, self._cum, [float(v) for v in x], [float(v) for v in u], h_s,
                                    rtol, atol.tolist(), h_try_s, h_max_s, out, stats)
        return np.array(out), float(h_next), (int(stats[0]), int(stats[1]), int(stats[2]))

    def advance(self, x, u, h_s: float, h_max_s: float = DEFAULT_H_MAX_S) -> np.ndarray:
        """The state after ``h_s`` seconds with ``u`` held: RK4 in equal steps <= ``h_max_s``
        (:mod:`hsv_components.integrators`), landing exactly on ``h_s``.

        Raises the model's named error if any internal step leaves the envelope, the input
        limits or a flow regime; ``x`` is not modified.
        """
        if not (h_s > 0.0 and math.isfinite(h_s)):
            raise ValueError(f"advance: h_s={h_s!r} must be a finite number > 0")
        n = substeps(h_s, h_max_s)
        if self._k_rk4 is not None:
            xa = np.array(x, dtype=float)
            ua = np.array(u, dtype=float)
            out = np.empty(N_STATES)
            try:
                self._k_rk4(self._c_arr, self._cum_arr, xa, ua, h_s, n, out)
                return out
            except (KernelDomainError, ZeroDivisionError):
                pass  # re-run in Python for the error that names the quantity
        out = [0.0] * N_STATES
        _PY_RK4(self._c, self._cum, [float(v) for v in x], [float(v) for v in u], h_s, n, out)
        return np.array(out)
