"""The truth-model kernel's layouts: the named result tuple, the constant vector generated from
named fields (and its index constants ``K_<NAME>``) and the domain errors of the kernel.
"""
from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass
from dataclasses import fields as dataclass_fields


from ...errors import EnvelopeError, InputLimitError, OutOfDomainError
from ...kernel_layout import FieldLayout
from ...state import N_MODES


N_PLUME_NODES = 6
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
        :data:`LOAD_FIELDS`); the fields are matched by name (:func:`_modal_slice`).

        Parameters
        ----------
        r : KernelLoads or sequence of float
            The kernel's loads, in the order of :data:`LOAD_FIELDS`.

        Returns
        -------
        TruthModelLoads
            The record (the three modal forces as one tuple).
        """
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
# (the number of bending modes: hsv_components.state.N_MODES)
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
    ("SHAPE_NOSE", N_MODES), ("SHAPE_CORNER", N_MODES), ("SHAPE_EXIT", N_MODES),
    ("SHAPE_TAIL", N_MODES), ("SHAPE_ELEVATOR", N_MODES), ("SLOPE_ELEVATOR_1_M", N_MODES),
    ("MEAN_SHAPE_LOWER_FOREBODY", N_MODES), ("MEAN_SHAPE_UPPER_FOREBODY", N_MODES),
    ("MEAN_SHAPE_UPPER_AFTBODY", N_MODES), ("CUM_SHAPE_EXIT_M", N_MODES),
    ("INV_MODAL_MASS_M_KG", N_MODES), ("OMEGA2_RAD2_S2", N_MODES), ("TWO_ZETA_OMEGA_RAD_S", N_MODES),
    # plume: Gauss nodes (s/L) on the lower aftbody and weight x L/2 x phi_i(x_j), mode-major
    ("PLUME_S", N_PLUME_NODES), ("PLUME_WEIGHT_M", N_MODES * N_PLUME_NODES),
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
    """Raise the error ``code`` of the truth model (the kernel's error hook).

    Parameters
    ----------
    code : int
        Error code ``ERR_*`` (a key of the module's error table: Mach, altitude, alpha,
        elevator, fuel-air ratio, velocity, bow shock, cowl lip).
    value : float
        The offending value (in the units of the quantity the code names).
    lower, upper : float
        The allowed range of that quantity.

    Raises
    ------
    EnvelopeError, InputLimitError, OutOfDomainError
        Always: the class that belongs to ``code``.
    """
    quantity, exc, context = _ERRORS[code]
    raise exc(quantity, value, lower, upper, context=context)


def interp_table(x: float, x0: float, dx: float, ys) -> float:
    """Linear interpolation in an equispaced table ys(x0 + j dx) (clamped at the ends).

    Parameters
    ----------
    x : float
        Abscissa (outside the table the end segments are extrapolated linearly).
    x0 : float
        Abscissa of the first entry.
    dx : float
        Table spacing, positive.
    ys : sequence of float
        Table values ys[j] at x0 + j dx, at least two.

    Returns
    -------
    float
        The interpolated value.
    """
    n = len(ys)
    j = int((x - x0) / dx)
    if j < 0:
        j = 0
    elif j > n - 2:
        j = n - 2
    f = (x - (x0 + j * dx)) / dx
    return ys[j] + f * (ys[j + 1] - ys[j])
