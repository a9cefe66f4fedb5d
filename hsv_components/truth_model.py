"""The truth model (TM): first-principles flexible longitudinal model of the Bolender--Doman class.

Thesis Section 2.1 and Eq. 2.1--2.6; each block is standard gas dynamics, laid out as the
components of Bolender & Doman (AIAA 2005-6255, 2005) and of the public HyperSIM student code,
GitHub F35-Vin-Desh/HyperSIM (form only: the real Bolender--Doman geometry is
not public, see :mod:`hsv_components.params`).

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
* scramjet (:mod:`hsv_components.propulsion`): inlet turning shock, diffuser,
  Rayleigh combustor, internal nozzle; force by a momentum balance of the internal flow;
* nacelle (cowl underside): shock or expansion at alpha, from the lip to the exit;
* lower aftbody under the expanding exhaust: the plume law of
  :func:`~hsv_components.aerodynamics.plume_pressure_integrals`;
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

Structure (:mod:`hsv_components.structure`): the bending deflection
w(x) = sum phi_i(x) eta_i tilts the panels (the forebody tilt changes the bow shock,
the cowl and the inlet; the aftbody tilt changes the plume surface and the elevator's
local incidence).  Forces act at the undeformed panel positions (small deflection).
Generalized forces N_i integrate the vertical surface loads against phi_i (Eq. 2.6).

Assumptions the literature leaves open are listed in ``docs/truth_model.md``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .aerodynamics import plume_pressure_integrals, skin_friction_stress, turn_flow
from .atmosphere import (ATMOSPHERE_CODES, atmosphere_function, parker_exponential_state,
                         us1976_state)
from .constants import GAMMA_AIR, R_AIR_J_KG_K
from .errors import EnvelopeError, InputLimitError, OutOfDomainError
from .gasdynamics import oblique_shock
from .integrators import (ADAPTIVE_H_MAX_S, ADAPTIVE_STATE_SCALE, DEFAULT_H_MAX_S, DEFAULT_PAIR,  # noqa: F401
                          KERNEL_FUNCTIONS, PAIRS, adaptive_atol, bind_pair, bind_rk4, embedded_pair,
                          rk4_advance, substeps)
from .jit import JIT_ENABLED, KernelDomainError, compile_kernel, error_hook_kernel
from .params import VehicleParameters, default_parameters
from .propulsion import scramjet
from .state import N_STATES, InputIndex, StateIndex
from .structure import modal_model

_S = StateIndex
_I = InputIndex
_N_PLUME_NODES = 6
#: Tolerance on the input limits: finite-difference linearization at a trim exactly on a
#: limit may step this far beyond it.
INPUT_LIMIT_TOLERANCE = 1e-6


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



# ---------------------------------------------------------------------------------------
# The constant vector of the kernel: every geometric, modal and physical constant the
# evaluation needs, computed once per parameter record (TruthModel.__init__).
# ---------------------------------------------------------------------------------------
(K_CHECK_ENV, K_CHECK_INP, K_ATM, K_MACH_LO, K_MACH_HI, K_H_LO, K_H_HI, K_A_LO, K_A_HI,
 K_DE_LO, K_DE_HI, K_PHI_LO, K_PHI_HI, K_LF, K_LN, K_L, K_TAU_U, K_TAU_L, K_XCG, K_Z_COWL,
 K_X_EXIT, K_AFT_ANGLE, K_AFT_LEN, K_LF_LEN, K_UF_LEN, K_UA_LEN, K_R_LF_X, K_R_LF_Z,
 K_R_UF_X, K_R_UF_Z, K_R_UA_X, K_R_UA_Z, K_R_IN_X, K_R_IN_Z, K_R_EX_X, K_R_EX_Z, K_R_A0_X,
 K_R_A0_Z, K_R_EL_X, K_R_EL_Z, K_COWL_RZ, K_LIP_LO, K_LIP_HI, K_INLET_SHOCK, K_AD, K_AN,
 K_ETA_C, K_FST, K_HF, K_CHORD_E, K_KCF, K_TW, K_FLEX, K_INV_M, K_INV_I, K_G, K_RE, K_CURV,
 K_CUM_X0, K_CUM_DX) = range(60)
K_PHI_NOSE = 60        # 3 values each from here on
K_PHI_CORNER = 63
K_PHI_EXIT = 66
K_PHI_TAIL = 69
K_PHI_ELEV = 72
K_DPHI_ELEV = 75
K_MEAN_LF = 78
K_MEAN_UF = 81
K_MEAN_UA = 84
K_CUM_EXIT = 87
K_INV_MM = 90
K_OMEGA2 = 93
K_TZW = 96
K_PLUME_S = 99         # _N_PLUME_NODES values
K_PLUME_W = 99 + _N_PLUME_NODES  # 3 x _N_PLUME_NODES values, mode-major
# dispersion multipliers (VehicleParameters.*_multiplier): the thrust and lift multipliers
# themselves, and (k - 1) of lift, drag and pitching moment (exactly 0 at the nominal k = 1)
K_KT = K_PLUME_W + 3 * _N_PLUME_NODES
K_KL = K_KT + 1
K_DKL = K_KT + 2
K_DKD = K_KT + 3
K_DKM = K_KT + 4
N_CONSTANTS = K_KT + 5
#: number of values returned by the loads kernel
N_LOADS = 20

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


def truth_model_loads(c, cum, v: float, alpha: float, h: float, de: float, phi: float,
                      e1: float, e2: float, e3: float):
    """Forces, moment, modal forces and diagnostics at one state: the hot path.

    ``c`` is the constant vector (indices ``K_*``), ``cum`` the three cumulative mode-shape
    integrals.  Plain Python or compiled (:mod:`hsv_components.jit`); returns a tuple of
    :data:`N_LOADS` floats in the field order of :class:`TruthModelLoads`.
    """
    if c[K_ATM] == 0.0:
        t_inf, p_inf, rho, a_inf = us1976_state(h)
    else:
        t_inf, p_inf, rho, a_inf = parker_exponential_state(h)
    if not (v > 0.0):
        domain_error(ERR_VELOCITY, v, 0.0, math.inf)
    mach = v / a_inf
    if c[K_CHECK_ENV] != 0.0:
        if not (c[K_MACH_LO] <= mach <= c[K_MACH_HI]):
            domain_error(ERR_MACH, mach, c[K_MACH_LO], c[K_MACH_HI])
        if not (c[K_H_LO] <= h <= c[K_H_HI]):
            domain_error(ERR_ALTITUDE, h, c[K_H_LO], c[K_H_HI])
        if not (c[K_A_LO] <= alpha <= c[K_A_HI]):
            domain_error(ERR_ALPHA, alpha, c[K_A_LO], c[K_A_HI])
    if c[K_CHECK_INP] != 0.0:
        tol = INPUT_LIMIT_TOLERANCE
        if not (c[K_DE_LO] - tol <= de <= c[K_DE_HI] + tol):
            domain_error(ERR_ELEVATOR, de, c[K_DE_LO], c[K_DE_HI])
        if not (c[K_PHI_LO] - tol <= phi <= c[K_PHI_HI] + tol):
            domain_error(ERR_PHI, phi, c[K_PHI_LO], c[K_PHI_HI])
    qbar = 0.5 * rho * v * v
    # ---- bending deflections at the stations that shape the flow
    flex = c[K_FLEX] != 0.0
    if flex:
        w_nose = c[K_PHI_NOSE] * e1 + c[K_PHI_NOSE + 1] * e2 + c[K_PHI_NOSE + 2] * e3
        w_corner = c[K_PHI_CORNER] * e1 + c[K_PHI_CORNER + 1] * e2 + c[K_PHI_CORNER + 2] * e3
        w_exit = c[K_PHI_EXIT] * e1 + c[K_PHI_EXIT + 1] * e2 + c[K_PHI_EXIT + 2] * e3
        w_tail = c[K_PHI_TAIL] * e1 + c[K_PHI_TAIL + 1] * e2 + c[K_PHI_TAIL + 2] * e3
        slope_elev = c[K_DPHI_ELEV] * e1 + c[K_DPHI_ELEV + 1] * e2 + c[K_DPHI_ELEV + 2] * e3
    else:
        w_nose = w_corner = w_exit = w_tail = slope_elev = 0.0
    lf = c[K_LF]
    xcg = c[K_XCG]
    x_exit = c[K_X_EXIT]
    # surface inclinations (positive: rising aft) including the bending tilt
    psi_lf = -c[K_TAU_L] + (w_corner - w_nose) / lf
    psi_uf = c[K_TAU_U] - w_nose / xcg
    psi_ua = c[K_TAU_U] + w_tail / (c[K_L] - xcg)
    psi_n = (w_exit - w_corner) / c[K_LN]
    psi_a = c[K_AFT_ANGLE] + (w_tail - w_exit) / (c[K_L] - x_exit)
    de_eff = de - slope_elev

    # ---- lower forebody: the bow shock
    bow_turn = alpha - psi_lf
    if not (bow_turn > 0.0):
        domain_error(ERR_BOW, bow_turn, 0.0, 0.5 * math.pi)
    beta, m_b, pr_b, tr_b = oblique_shock(mach, bow_turn)
    p_b = p_inf * pr_b
    t_b = t_inf * tr_b
    # ---- translating cowl on the bow shock, captured mass flow
    sigma = beta - alpha  # shock inclination below the body axis
    z_lip = c[K_Z_COWL] + w_corner
    dz_lip = w_nose - z_lip  # > 0: the lip is below the nose
    tan_sigma = math.tan(sigma)
    lip_lo, lip_hi = c[K_LIP_LO], c[K_LIP_HI]
    if not (tan_sigma > dz_lip / lip_hi):
        domain_error(ERR_COWL, dz_lip / tan_sigma if tan_sigma > 0.0 else math.inf, lip_lo, lip_hi)
    x_lip = dz_lip / tan_sigma
    if x_lip < lip_lo:
        domain_error(ERR_COWL, x_lip, lip_lo, lip_hi)
    sa, ca = math.sin(alpha), math.cos(alpha)
    capture = x_lip * sa + dz_lip * ca
    mdot = rho * v * capture
    # ---- scramjet
    inlet_turn = psi_n - psi_lf if c[K_INLET_SHOCK] != 0.0 else 0.0
    me, pe, ue, area_e, area_b, choke, m3 = scramjet(
        m_b, p_b, t_b, mdot, phi, inlet_turn, c[K_AD], c[K_AN], c[K_ETA_C], c[K_FST], c[K_HF])
    u_b = m_b * math.sqrt(GAMMA_AIR * R_AIR_J_KG_K * t_b)
    pbg = p_b - p_inf
    # the propulsive force (inlet plane to exit, and the plume below) x thrust_multiplier
    kt = c[K_KT]
    f_in = kt * (mdot * u_b + pbg * area_b)
    f_out = kt * (mdot * (1.0 + c[K_FST] * phi) * ue + (pe - p_inf) * area_e)
    slf, clf = math.sin(psi_lf), math.cos(psi_lf)
    sn, cn = math.sin(psi_n), math.cos(psi_n)
    fx_in, fz_in = f_in * clf, f_in * slf
    fx_out, fz_out = -f_out * cn, -f_out * sn
    m_y = c[K_R_IN_Z] * fx_in - c[K_R_IN_X] * fz_in
    m_y += c[K_R_EX_Z] * fx_out - c[K_R_EX_X] * fz_out
    # ---- plume on the lower aftbody
    f_pl, g_pl = plume_pressure_integrals(pe, p_inf, c[K_AFT_LEN])
    f_pl *= kt
    g_pl *= kt
    spa, cpa = math.sin(psi_a), math.cos(psi_a)
    fx_pl, fz_pl = -f_pl * spa, f_pl * cpa
    m_y += -f_pl * (c[K_R_A0_Z] * spa + c[K_R_A0_X] * cpa) - g_pl
    m_prop = m_y  # the propulsive moment; the aerodynamic panels follow
    fx_prop = fx_in + fx_out + fx_pl
    fz_prop = fz_in + fz_out + fz_pl

    # ---- external aerodynamic panels: force = p_g * length * (-sin psi, cos psi) on a lower
    # surface, (sin psi, -cos psi) on an upper surface; at the panel mid-points
    flf = pbg * c[K_LF_LEN]
    fx_a, fz_a = -flf * slf, flf * clf
    m_y += c[K_R_LF_Z] * fx_a - c[K_R_LF_X] * fz_a
    # upper forebody and aftbody
    m_uf, pr_uf, tr_uf = turn_flow(mach, psi_uf - alpha)
    m_ua, pr_ua, tr_ua = turn_flow(m_uf, psi_ua - psi_uf)
    p_uf = p_inf * pr_uf
    p_ua = p_uf * pr_ua
    fuf = (p_uf - p_inf) * c[K_UF_LEN]
    fua = (p_ua - p_inf) * c[K_UA_LEN]
    suf, cuf = math.sin(psi_uf), math.cos(psi_uf)
    sua, cua = math.sin(psi_ua), math.cos(psi_ua)
    fx, fz = fuf * suf, -fuf * cuf
    m_y += c[K_R_UF_Z] * fx - c[K_R_UF_X] * fz
    fx_a += fx
    fz_a += fz
    fx, fz = fua * sua, -fua * cua
    m_y += c[K_R_UA_Z] * fx - c[K_R_UA_X] * fz
    fx_a += fx
    fz_a += fz
    # nacelle underside, from the cowl lip to the engine exit (lower surface, inclination psi_n)
    m_n, pr_n, tr_n = turn_flow(mach, alpha - psi_n)
    len_n = x_exit - x_lip
    fn = (pr_n - 1.0) * p_inf * len_n
    fx, fz = -fn * sn, fn * cn
    rx_n = 0.5 * (x_lip + x_exit) - xcg
    m_y += c[K_COWL_RZ] * fx - rx_n * fz
    fx_a += fx
    fz_a += fz
    # elevator: flat plate at incidence alpha + delta_e, chord angle psi_e = -delta_e
    inc = alpha + de_eff
    m_lo, pr_lo, tr_lo = turn_flow(mach, inc)
    m_up, pr_up, tr_up = turn_flow(mach, -inc)
    chord = c[K_CHORD_E]
    n_el = (pr_lo - pr_up) * p_inf * chord
    s_de, c_de = math.sin(de_eff), math.cos(de_eff)
    fx_el, fz_el = n_el * s_de, n_el * c_de
    m_y += c[K_R_EL_Z] * fx_el - c[K_R_EL_X] * fz_el
    fx_a += fx_el
    fz_a += fz_el
    # ---- skin friction, along each wetted panel (aft), Eckert reference temperature
    k_cf = c[K_KCF]
    if k_cf > 0.0:
        tw = c[K_TW]
        ft = k_cf * skin_friction_stress(m_b, p_b, t_b, c[K_LF_LEN], tw) * c[K_LF_LEN]
        fx, fz = ft * clf, ft * slf
        m_y += c[K_R_LF_Z] * fx - c[K_R_LF_X] * fz
        fx_a += fx
        fz_a += fz
        ft = k_cf * skin_friction_stress(m_uf, p_uf, t_inf * tr_uf, c[K_UF_LEN], tw) * c[K_UF_LEN]
        fx, fz = ft * cuf, ft * suf
        m_y += c[K_R_UF_Z] * fx - c[K_R_UF_X] * fz
        fx_a += fx
        fz_a += fz
        ft = (k_cf * skin_friction_stress(m_ua, p_ua, t_inf * tr_uf * tr_ua, c[K_UA_LEN], tw)
              * c[K_UA_LEN])
        fx, fz = ft * cua, ft * sua
        m_y += c[K_R_UA_Z] * fx - c[K_R_UA_X] * fz
        fx_a += fx
        fz_a += fz
        ft = k_cf * skin_friction_stress(m_n, p_inf * pr_n, t_inf * tr_n, len_n, tw) * len_n
        fx, fz = ft * cn, ft * sn
        m_y += c[K_COWL_RZ] * fx - rx_n * fz
        fx_a += fx
        fz_a += fz
        ft = k_cf * chord * (skin_friction_stress(m_lo, p_inf * pr_lo, t_inf * tr_lo, chord, tw)
                             + skin_friction_stress(m_up, p_inf * pr_up, t_inf * tr_up, chord, tw))
        fx, fz = ft * c_de, -ft * s_de
        m_y += c[K_R_EL_Z] * fx - c[K_R_EL_X] * fz
        fx_a += fx
        fz_a += fz

    # ---- bookkeeping: thrust along the body axis, lift/drag in wind axes
    thrust = -fx_prop
    x_fwd = -fx_a
    z_up = fz_a + fz_prop
    lift = x_fwd * sa + z_up * ca
    drag = -x_fwd * ca + z_up * sa
    # ---- dispersion of the aerodynamic parts: + (k - 1) x (aerodynamic lift, drag, moment),
    # i.e. k x aerodynamic + propulsive; the increments are exactly 0 at the nominal k = 1
    d_lift = c[K_DKL] * (x_fwd * sa + fz_a * ca)
    d_drag = c[K_DKD] * (-x_fwd * ca + fz_a * sa)
    lift += d_lift
    drag += d_drag
    m_y += c[K_DKM] * (m_y - m_prop)
    x_fwd += d_lift * sa - d_drag * ca
    z_up += d_lift * ca + d_drag * sa

    # ---- generalized forces (vertical loads against the mode shapes), Eq. 2.6
    n1 = n2 = n3 = 0.0
    if flex:
        # aerodynamic loads x lift_multiplier, propulsive (inlet force, plume) x thrust_multiplier
        kl = c[K_KL]
        fzu_lf, fzu_uf, fzu_ua = kl * flf * clf, -kl * fuf * cuf, -kl * fua * cua
        fzn = kl * fn * cn / len_n
        fz_el_n = kl * fz_el
        ratio = pe / p_inf - 1.0
        for i in range(3):
            q = (fzu_lf * c[K_MEAN_LF + i] + fzu_uf * c[K_MEAN_UF + i] + fzu_ua * c[K_MEAN_UA + i]
                 + fz_in * c[K_PHI_CORNER + i] + fz_el_n * c[K_PHI_ELEV + i])
            # nacelle load spread uniformly over [x_lip, x_exit]
            q += fzn * (c[K_CUM_EXIT + i] - _interp(x_lip, c[K_CUM_X0], c[K_CUM_DX], cum[i]))
            # plume pressure at the Gauss nodes of the lower aftbody
            acc = 0.0
            for j in range(_N_PLUME_NODES):
                acc += c[K_PLUME_W + i * _N_PLUME_NODES + j] * (
                    pe / (1.0 + c[K_PLUME_S + j] * ratio) - p_inf)
            q += kt * cpa * acc
            q *= c[K_INV_MM + i]
            if i == 0:
                n1 = q
            elif i == 1:
                n2 = q
            else:
                n3 = q
    if not (thrust == thrust and lift == lift and drag == drag and m_y == m_y
            and n1 == n1 and n2 == n2 and n3 == n3):
        # a relation left its domain somewhere (compiled kernel variants return NaN):
        # the plain-Python re-run raises the error that names it
        domain_error(ERR_VELOCITY, math.nan, 0.0, math.inf)
    return (thrust, lift, drag, m_y, n1, n2, n3, mach, qbar, a_inf, beta, x_lip, capture, mdot,
            choke, m3, me, pe, thrust + x_fwd, z_up)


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
    ld = truth_model_loads(c, cum, v, alpha, h, u[0], u[1], e1, e2, e3)
    thrust, lift, drag, m_y = ld[0], ld[1], ld[2], ld[3]
    gamma = theta - alpha
    sa, ca = math.sin(alpha), math.cos(alpha)
    inv_m = c[K_INV_M]
    g = c[K_G]
    cg = math.cos(gamma)
    out[0] = (thrust * ca - drag) * inv_m - g * math.sin(gamma)
    vr = v / (c[K_RE] + h) if c[K_CURV] != 0.0 else 0.0
    out[1] = -(lift + thrust * sa) * inv_m / v + q + (g / v - vr) * cg
    out[2] = m_y * c[K_INV_I]
    out[3] = v * math.sin(gamma)
    out[4] = q
    if c[K_FLEX] != 0.0:
        out[5] = e1d
        out[6] = -c[K_TZW] * e1d - c[K_OMEGA2] * e1 + ld[4]
        out[7] = e2d
        out[8] = -c[K_TZW + 1] * e2d - c[K_OMEGA2 + 1] * e2 + ld[5]
        out[9] = e3d
        out[10] = -c[K_TZW + 2] * e3d - c[K_OMEGA2 + 2] * e3 + ld[6]
    else:
        for i in range(5, 11):
            out[i] = 0.0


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
            aerodynamics.skin_friction_stress, propulsion.scramjet, _interp,
            truth_model_loads, truth_model_derivatives, rk4_advance, *KERNEL_FUNCTIONS]
        _KERNELS.update(compile_kernel(funcs, bindings, tag="truth_model"))
    return _KERNELS


class TruthModel:
    """The truth model for one parameter record; call :meth:`derivatives` as ``f(t, x, u)``.

    Parameters
    ----------
    params : VehicleParameters, optional
        Defaults to :func:`~hsv_components.params.default_parameters` (the calibrated set).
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
        c = [0.0] * N_CONSTANTS
        c[K_CHECK_ENV] = 1.0 if check_envelope else 0.0
        c[K_CHECK_INP] = 1.0 if check_inputs else 0.0
        c[K_ATM] = float(ATMOSPHERE_CODES[p.atmosphere])
        c[K_MACH_LO], c[K_MACH_HI] = p.mach_range
        c[K_H_LO], c[K_H_HI] = p.altitude_range_m
        c[K_A_LO], c[K_A_HI] = p.alpha_range_rad
        c[K_DE_LO], c[K_DE_HI] = p.elevator_range_rad
        c[K_PHI_LO], c[K_PHI_HI] = p.fuel_air_ratio_range
        c[K_LF], c[K_LN], c[K_L] = lf, ln, L
        c[K_TAU_U], c[K_TAU_L], c[K_XCG] = tu, tl, xcg
        c[K_Z_COWL], c[K_X_EXIT] = self.z_cowl_m, self.x_exit_m
        c[K_AFT_ANGLE], c[K_AFT_LEN] = self.aft_angle_rad, self.aft_surface_length_m
        c[K_LF_LEN] = lf / math.cos(tl)
        c[K_UF_LEN] = xcg / math.cos(tu)
        c[K_UA_LEN] = (L - xcg) / math.cos(tu)
        # panel reference points relative to the c.g.
        c[K_R_LF_X], c[K_R_LF_Z] = 0.5 * lf - xcg, 0.5 * self.z_corner_m - zcg
        c[K_R_UF_X], c[K_R_UF_Z] = 0.5 * xcg - xcg, 0.5 * z_upper_cg - zcg
        c[K_R_UA_X], c[K_R_UA_Z] = 0.5 * (xcg + L) - xcg, 0.5 * (z_upper_cg + self.z_tail_m) - zcg
        c[K_R_IN_X], c[K_R_IN_Z] = lf - xcg, self.z_engine_m - zcg
        c[K_R_EX_X], c[K_R_EX_Z] = self.x_exit_m - xcg, self.z_engine_m - zcg
        c[K_R_A0_X], c[K_R_A0_Z] = self.x_exit_m - xcg, self.z_corner_m - zcg
        c[K_R_EL_X], c[K_R_EL_Z] = p.elevator_x_m - xcg, p.elevator_z_m - zcg
        c[K_COWL_RZ] = self.z_cowl_m - zcg
        c[K_LIP_LO], c[K_LIP_HI] = p.cowl_lip_range_m
        c[K_INLET_SHOCK] = 1.0 if p.inlet_turning_shock else 0.0
        c[K_AD], c[K_AN] = p.diffuser_area_ratio, p.nozzle_area_ratio
        c[K_ETA_C], c[K_FST] = p.dispersed_combustion_efficiency, p.stoichiometric_fuel_air_ratio
        c[K_HF], c[K_CHORD_E] = p.fuel_heating_value_J_kg, p.elevator_chord_m
        c[K_KCF], c[K_TW] = p.skin_friction_factor, p.wall_temperature_K
        c[K_FLEX] = 1.0 if p.flexible else 0.0
        # the dispersed mass and inertia (mass_multiplier, pitch_inertia_multiplier)
        c[K_INV_M], c[K_INV_I] = 1.0 / p.dispersed_mass_kg_m, 1.0 / p.pitch_inertia_kg_m2_m
        c[K_G], c[K_RE] = p.gravity_m_s2, p.earth_radius_m
        c[K_CURV] = 1.0 if p.earth_curvature else 0.0
        # structure: mode shapes at the stations, panel means, cumulative integrals
        for i in range(3):
            c[K_PHI_NOSE + i] = float(mm.shape(i, 0.0))
            c[K_PHI_CORNER + i] = float(mm.shape(i, lf))
            c[K_PHI_EXIT + i] = float(mm.shape(i, self.x_exit_m))
            c[K_PHI_TAIL + i] = float(mm.shape(i, L))
            c[K_PHI_ELEV + i] = float(mm.shape(i, p.elevator_x_m))
            c[K_DPHI_ELEV + i] = float(mm.slope(i, p.elevator_x_m))
            c[K_MEAN_LF + i] = mm.mean_shape(i, 0.0, lf)
            c[K_MEAN_UF + i] = mm.mean_shape(i, 0.0, xcg)
            c[K_MEAN_UA + i] = mm.mean_shape(i, xcg, L)
            c[K_INV_MM + i] = 1.0 / mm.modal_mass_kg_m[i]
            w, z = p.mode_frequencies_rad_s[i], p.mode_damping_ratios[i]
            c[K_OMEGA2 + i] = w * w
            c[K_TZW + i] = 2.0 * z * w
        tabs = [mm.cumulative_table(i) for i in range(3)]
        xs = tabs[0][0]
        c[K_CUM_X0], c[K_CUM_DX] = float(xs[0]), float(xs[1] - xs[0])
        cum = [[float(v) for v in t[1]] for t in tabs]
        for i in range(3):
            c[K_CUM_EXIT + i] = _interp(self.x_exit_m, c[K_CUM_X0], c[K_CUM_DX], cum[i])
        nodes, weights = np.polynomial.legendre.leggauss(_N_PLUME_NODES)
        s_frac = 0.5 * (nodes + 1.0)
        x_nodes = self.x_exit_m + s_frac * dx_aft
        for j in range(_N_PLUME_NODES):
            c[K_PLUME_S + j] = float(s_frac[j])
            for i in range(3):
                # weight_j * phi_i(x_j) * (ds = L_s/2 d(node)) folded together
                c[K_PLUME_W + i * _N_PLUME_NODES + j] = float(
                    0.5 * self.aft_surface_length_m * weights[j] * mm.shape(i, x_nodes[j]))
        c[K_KT], c[K_KL] = p.thrust_multiplier, p.lift_multiplier
        c[K_DKL] = p.lift_multiplier - 1.0
        c[K_DKD] = p.drag_multiplier - 1.0
        c[K_DKM] = p.pitch_moment_multiplier - 1.0
        self._c = c
        self._cum = cum
        self._c_arr = np.array(c)
        self._cum_arr = np.array(cum)
        kernels = _compiled_kernels() if (JIT_ENABLED if jit is None else jit) else {}
        if jit and not kernels:
            raise ValueError("TruthModel(jit=True): numba is not available (or HSV_COSIM_JIT=0)")
        self.jit = bool(kernels)
        self._k_loads = kernels.get("truth_model_loads")
        self._k_deriv = kernels.get("truth_model_derivatives")
        self._k_rk4 = kernels.get("rk4_advance")
        self._k_pairs = {key: kernels.get(p.function) for key, p in PAIRS.items()} if kernels else {}

    # ------------------------------------------------------------------------------------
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
        """:func:`truth_model_loads` compiled, or in plain Python (which raises the named error)."""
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
        return TruthModelLoads(
            thrust_N_m=r[0], lift_N_m=r[1], drag_N_m=r[2], pitch_moment_N_m_m=r[3],
            modal_force_m_s2=(r[4], r[5], r[6]), mach=r[7], dynamic_pressure_Pa=r[8],
            speed_of_sound_m_s=r[9], bow_shock_angle_rad=r[10], cowl_lip_x_m=r[11],
            capture_height_m=r[12], mass_flow_kg_s_m=r[13], choking_ratio=r[14],
            combustor_mach=r[15], nozzle_exit_mach=r[16], nozzle_exit_pressure_Pa=r[17],
            force_x_forward_N_m=r[18], force_z_up_N_m=r[19])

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
