"""The truth-model kernel in named stages: each a plain function of floats (compiled with the
others, or run as Python), from the free stream to the modal forces and the derivative.
"""
from __future__ import annotations

import math
from collections import namedtuple

from ..aerodynamics import plume_pressure_integrals, skin_friction_stress, turn_flow
from ..atmosphere import parker_exponential_state, us1976_state
from ...constants import GAMMA_AIR, R_AIR_J_KG_K
from ..gasdynamics import oblique_shock
from ...jit import KERNEL_OPTIONS_ATTRIBUTE
from ..propulsion import scramjet
from ...state import N_MODES
from .layout import (CONSTANTS, ERR_ALPHA, ERR_ALTITUDE, ERR_BOW, ERR_COWL, ERR_ELEVATOR, ERR_MACH,
                     ERR_PHI, ERR_VELOCITY, INPUT_LIMIT_TOLERANCE, KernelLoads, N_LOADS,
                     N_PLUME_NODES, domain_error)

#: the index constants K_<NAME> of the constant vector (K_CHECK_ENVELOPE = 0, ...), as in layout
globals().update(CONSTANTS.indices("K_"))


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

    Parameters
    ----------
    c : numpy.ndarray
        The truth model's constant vector (:data:`CONSTANTS`, indices ``K_*``).
    v : float
        Airspeed V [m/s].
    alpha : float
        Angle of attack [rad] (envelope check).
    h : float
        Geometric altitude [m].
    de : float
        Elevator deflection [rad] (input check only).
    phi : float
        Fuel-air (equivalence) ratio [-] (input check only).

    Returns
    -------
    Freestream
        T [K], p [Pa], rho [kg/m^3], a [m/s], Mach, qbar [Pa], sin and cos alpha.

    Raises
    ------
    EnvelopeError, InputLimitError, OutOfDomainError
        Mach, altitude or alpha outside the envelope, elevator or fuel-air ratio outside
        the input limits (each when checked), V <= 0, or an altitude outside the atmosphere.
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
    2005, the flexible fuselage); the elevator's incidence loses the local bending slope.

    Parameters
    ----------
    c : numpy.ndarray
        The truth model's constant vector (:data:`CONSTANTS`, indices ``K_*``).
    de : float
        Elevator deflection delta_e [rad].
    e1, e2, e3 : float
        Modal coordinates eta_1..eta_3 [m]; ignored for the rigid model.

    Returns
    -------
    BentGeometry
        Deflections at nose, corner, exit and tail [m], the five panel inclinations [rad]
        and the effective elevator deflection [rad].
    """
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
    pressure force (p_b - p_inf) L_lf (-sin psi, cos psi) at the panel mid-point.

    Parameters
    ----------
    c : numpy.ndarray
        The truth model's constant vector (:data:`CONSTANTS`, indices ``K_*``).
    fs : Freestream
        The free stream of :func:`freestream_stage`.
    geo : BentGeometry
        The bent geometry of :func:`bent_geometry_stage`.
    v : float
        Airspeed [m/s].
    alpha : float
        Angle of attack [rad].

    Returns
    -------
    Forebody
        Bow shock angle [rad], post-shock state, cowl lip position [m], capture height [m],
        captured mass flow [kg/(s m)] and the panel's force [N/m] and moment [N m/m].

    Raises
    ------
    OutOfDomainError
        When alpha - psi_lf <= 0 (no bow shock) or the cowl lip leaves its range.
    DetachedShockError
        When the bow shock detaches.
    """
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
    A_b, along the lower forebody, x thrust_multiplier, with its moment.

    Parameters
    ----------
    c : numpy.ndarray
        The truth model's constant vector (:data:`CONSTANTS`, indices ``K_*``).
    fs : Freestream
        The free stream of :func:`freestream_stage`.
    geo : BentGeometry
        The bent geometry of :func:`bent_geometry_stage`.
    fb : Forebody
        The lower forebody of :func:`forebody_stage`.
    phi : float
        Fuel-air (equivalence) ratio [-].

    Returns
    -------
    Engine
        Exit Mach, pressure [Pa], velocity [m/s] and area [m^2/m], inlet area [m^2/m], choking
        ratio, combustor Mach, and the inlet-plane force [N/m] and moment [N m/m].

    Raises
    ------
    ThermalChokingError
        When the heat release would choke the combustor (from the scramjet model).
    """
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
    x thrust_multiplier, with their moments.

    Parameters
    ----------
    c : numpy.ndarray
        The truth model's constant vector (:data:`CONSTANTS`, indices ``K_*``).
    fs : Freestream
        The free stream of :func:`freestream_stage`.
    geo : BentGeometry
        The bent geometry of :func:`bent_geometry_stage`.
    fb : Forebody
        The lower forebody of :func:`forebody_stage`.
    en : Engine
        The engine of :func:`inlet_scramjet_stage`.
    phi : float
        Fuel-air (equivalence) ratio [-] (the fuel's mass flow).

    Returns
    -------
    NozzlePlume
        Exit and plume forces [N/m] with their components and moments [N m/m].
    """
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
    -cos psi) at the panel mid-points.

    Parameters
    ----------
    c : numpy.ndarray
        The truth model's constant vector (:data:`CONSTANTS`, indices ``K_*``).
    fs : Freestream
        The free stream of :func:`freestream_stage`.
    geo : BentGeometry
        The bent geometry of :func:`bent_geometry_stage`.
    alpha : float
        Angle of attack [rad].

    Returns
    -------
    UpperSurfaces
        Mach, pressure [Pa] and temperature ratio on both panels, their forces [N/m] and
        moments [N m/m].
    """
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
    inclination psi_n, shock or expansion at alpha - psi_n, its force at the mid-point.

    Parameters
    ----------
    c : numpy.ndarray
        The truth model's constant vector (:data:`CONSTANTS`, indices ``K_*``).
    fs : Freestream
        The free stream of :func:`freestream_stage`.
    geo : BentGeometry
        The bent geometry of :func:`bent_geometry_stage`.
    fb : Forebody
        The lower forebody of :func:`forebody_stage`.
    npl : NozzlePlume
        The nozzle and plume of :func:`nozzle_plume_stage`.
    alpha : float
        Angle of attack [rad].

    Returns
    -------
    Nacelle
        Mach, pressure and temperature ratios, length [m], force [N/m], arm [m] and moment
        [N m/m] of the nacelle underside.
    """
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
    Bolender & Doman's control surface); the normal force at the hinge point.

    Parameters
    ----------
    c : numpy.ndarray
        The truth model's constant vector (:data:`CONSTANTS`, indices ``K_*``).
    fs : Freestream
        The free stream of :func:`freestream_stage`.
    geo : BentGeometry
        The bent geometry of :func:`bent_geometry_stage`.
    alpha : float
        Angle of attack [rad].

    Returns
    -------
    Elevator
        Both faces' Mach, pressure and temperature ratios, the normal force [N/m], its
        components and the moment [N m/m].
    """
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
    ``sums`` unchanged when the friction factor is 0.

    Parameters
    ----------
    c : numpy.ndarray
        The truth model's constant vector (:data:`CONSTANTS`, indices ``K_*``).
    fs : Freestream
        The free stream of :func:`freestream_stage`.
    fb : Forebody
        The lower forebody of :func:`forebody_stage`.
    up : UpperSurfaces
        The upper surfaces of :func:`upper_surfaces_stage`.
    nac : Nacelle
        The nacelle of :func:`nacelle_stage`.
    el : Elevator
        The elevator of :func:`control_surface_stage`.
    npl : NozzlePlume
        The nozzle and plume of :func:`nozzle_plume_stage`.
    sums : ForceSums
        The running force [N/m] and moment [N m/m] sums the friction is added to.

    Returns
    -------
    ForceSums
        ``sums`` plus the friction forces and moments.
    """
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
    propulsive one, ``m_prop``.

    Parameters
    ----------
    c : numpy.ndarray
        The truth model's constant vector (:data:`CONSTANTS`, indices ``K_*``).
    fs : Freestream
        The free stream of :func:`freestream_stage`.
    aero : ForceSums
        The aerodynamic force sums [N/m] and the total moment [N m/m].
    fx_prop, fz_prop : float
        Body-axis propulsive force components [N/m].
    m_prop : float
        Propulsive pitch moment [N m/m].

    Returns
    -------
    Bookkeeping
        Thrust, lift, drag [N/m], pitch moment [N m/m] and the body-axis forward and upward
        forces [N/m].
    """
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

    Parameters
    ----------
    c : numpy.ndarray
        The truth model's constant vector (:data:`CONSTANTS`, indices ``K_*``).
    cum : numpy.ndarray
        The three cumulative mode-shape integrals on the grid CUM_X0_M + j CUM_DX_M, flat and
        mode-major (one after the other).
    fs : Freestream
        The free stream of :func:`freestream_stage`.
    fb : Forebody
        The lower forebody of :func:`forebody_stage`.
    en : Engine
        The engine of :func:`inlet_scramjet_stage`.
    npl : NozzlePlume
        The nozzle and plume of :func:`nozzle_plume_stage`.
    up : UpperSurfaces
        The upper surfaces of :func:`upper_surfaces_stage`.
    nac : Nacelle
        The nacelle of :func:`nacelle_stage`.
    el : Elevator
        The elevator of :func:`control_surface_stage`.

    Returns
    -------
    ModalForces
        N_i / m_i of the three modes [m/s^2]; zeros for the rigid model.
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
    # plume gauge pressure at the nodes (N_PLUME_NODES = 6)
    g0 = pe / (1.0 + c[K_PLUME_S] * ratio) - p_inf
    g1 = pe / (1.0 + c[K_PLUME_S + 1] * ratio) - p_inf
    g2 = pe / (1.0 + c[K_PLUME_S + 2] * ratio) - p_inf
    g3 = pe / (1.0 + c[K_PLUME_S + 3] * ratio) - p_inf
    g4 = pe / (1.0 + c[K_PLUME_S + 4] * ratio) - p_inf
    g5 = pe / (1.0 + c[K_PLUME_S + 5] * ratio) - p_inf
    kc = kt * npl.cos_psi_aftbody
    # interp_table(x_lip, ...) of every mode: the index and the weight once; ``cum`` is flat,
    # mode-major (no row views: a view of a compiled array costs two atomic reference counts)
    x0, dx = c[K_CUM_X0_M], c[K_CUM_DX_M]
    x_lip = fb.cowl_lip_x_m
    n_cum = len(cum) // N_MODES
    j = int((x_lip - x0) / dx)
    if j < 0:
        j = 0
    elif j > n_cum - 2:
        j = n_cum - 2
    f = (x_lip - (x0 + j * dx)) / dx
    n1 = n2 = n3 = 0.0
    for i in range(N_MODES):
        q = (fzu_lf * c[K_MEAN_SHAPE_LOWER_FOREBODY + i] + fzu_uf * c[K_MEAN_SHAPE_UPPER_FOREBODY + i]
             + fzu_ua * c[K_MEAN_SHAPE_UPPER_AFTBODY + i] + fz_in * c[K_SHAPE_CORNER + i]
             + fz_el_n * c[K_SHAPE_ELEVATOR + i])
        jj = i * n_cum + j
        q += fzn * (c[K_CUM_SHAPE_EXIT_M + i] - (cum[jj] + f * (cum[jj + 1] - cum[jj])))
        w = K_PLUME_WEIGHT_M + i * N_PLUME_NODES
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
    free stream's sin/cos alpha).  See :func:`truth_model_loads`.

    Parameters
    ----------
    c : numpy.ndarray
        The truth model's constant vector (:data:`CONSTANTS`, indices ``K_*``).
    cum : numpy.ndarray
        The three cumulative mode-shape integrals on the grid CUM_X0_M + j CUM_DX_M, flat and
        mode-major (one after the other).
    v : float
        Airspeed V [m/s], positive.
    alpha : float
        Angle of attack [rad].
    h : float
        Geometric altitude [m].
    de : float
        Elevator deflection delta_e [rad].
    phi : float
        Fuel-air (equivalence) ratio [-].
    e1, e2, e3 : float
        Modal coordinates eta_1..eta_3 [m] (peak deflections of the bending modes).

    Returns
    -------
    tuple
        ``(KernelLoads, Freestream)``.

    Raises
    ------
    EnvelopeError, InputLimitError, OutOfDomainError
        Outside the envelope or the input limits when the model checks them, for V <= 0, or
        when a relation leaves its domain (compiled: through the error hook
        :func:`~hsv_components.physics.truth_model.layout.domain_error`).
    """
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

    Parameters
    ----------
    c : numpy.ndarray
        The truth model's constant vector (:data:`CONSTANTS`, indices ``K_*``).
    cum : numpy.ndarray
        The three cumulative mode-shape integrals on the grid CUM_X0_M + j CUM_DX_M, flat and
        mode-major (one after the other).
    v : float
        Airspeed V [m/s], positive.
    alpha : float
        Angle of attack [rad].
    h : float
        Geometric altitude [m].
    de : float
        Elevator deflection delta_e [rad].
    phi : float
        Fuel-air (equivalence) ratio [-].
    e1, e2, e3 : float
        Modal coordinates eta_1..eta_3 [m] (peak deflections of the bending modes).

    Returns
    -------
    KernelLoads
        Thrust, lift, drag [N/m], pitch moment [N m/m], modal forces [m/s^2] and the
        diagnostics of :data:`LOAD_FIELDS`.

    Raises
    ------
    EnvelopeError, InputLimitError, OutOfDomainError
        Outside the envelope or the input limits when the model checks them, for V <= 0, or
        when a relation leaves its domain (compiled: through the error hook
        :func:`~hsv_components.physics.truth_model.layout.domain_error`).
    """
    return truth_model_stages(c, cum, v, alpha, h, de, phi, e1, e2, e3)[0]


def truth_model_load_values(c, cum, v: float, alpha: float, h: float, de: float, phi: float,
                            e1: float, e2: float, e3: float) -> tuple:
    """:func:`truth_model_loads` as a plain tuple in the order of :data:`LOAD_FIELDS` (the
    Python boundary: numba returns a plain tuple to Python 0.5 us faster than a named one;
    :meth:`TruthModelLoads.from_kernel` reads it by the positions of the names).

    Parameters
    ----------
    c : numpy.ndarray
        The truth model's constant vector (:data:`CONSTANTS`, indices ``K_*``).
    cum : numpy.ndarray
        The three cumulative mode-shape integrals on the grid CUM_X0_M + j CUM_DX_M, flat and
        mode-major (one after the other).
    v : float
        Airspeed V [m/s], positive.
    alpha : float
        Angle of attack [rad].
    h : float
        Geometric altitude [m].
    de : float
        Elevator deflection delta_e [rad].
    phi : float
        Fuel-air (equivalence) ratio [-].
    e1, e2, e3 : float
        Modal coordinates eta_1..eta_3 [m] (peak deflections of the bending modes).

    Returns
    -------
    tuple of float
        The first N_LOADS values of :func:`truth_model_loads`, in the order of
        :data:`LOAD_FIELDS`.

    Raises
    ------
    EnvelopeError, InputLimitError, OutOfDomainError
        Outside the envelope or the input limits when the model checks them, for V <= 0, or
        when a relation leaves its domain (compiled: through the error hook
        :func:`~hsv_components.physics.truth_model.layout.domain_error`).
    """
    return truth_model_loads(c, cum, v, alpha, h, de, phi, e1, e2, e3)[0:N_LOADS]


def truth_model_derivatives(c, cum, x, u, out) -> None:
    """Eq. 2.1--2.6 into ``out`` (length 11) at state ``x`` and input ``u`` (kernel form).

    Parameters
    ----------
    c : numpy.ndarray
        The truth model's constant vector (:data:`CONSTANTS`, indices ``K_*``).
    cum : numpy.ndarray
        The three cumulative mode-shape integrals on the grid CUM_X0_M + j CUM_DX_M, flat and
        mode-major (one after the other).
    x : numpy.ndarray
        State, shape (11,), in the order of :data:`~hsv_components.state.STATE_NAMES` (SI).
    u : numpy.ndarray
        Input, shape (2,): elevator [rad], fuel-air ratio [-].
    out : numpy.ndarray
        Output, shape (11,), overwritten with dx/dt (units of
        :data:`~hsv_components.state.STATE_DERIVATIVE_UNITS`); the modal rows are 0 for the
        rigid model.

    Raises
    ------
    EnvelopeError, InputLimitError, OutOfDomainError
        Outside the envelope or the input limits when the model checks them, for V <= 0, or
        when a relation leaves its domain (compiled: through the error hook
        :func:`~hsv_components.physics.truth_model.layout.domain_error`).
    """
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
