"""The CDM's hot path: the coefficient groups, forces and state derivatives in scalar code, the
flat constant vector and the compiled kernel (one source, two bindings).
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Sequence

import numpy as np

from ...physics.atmosphere import parker_exponential_state, us1976_state
from ...state import ETA, ETA_DOT, N_MODES, N_STATES, InputIndex, StateIndex
if TYPE_CHECKING:  # annotations only
    from .model import CdmCoefficients, CdmModel, CdmVehicle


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


# ----------------------------------------------------------------------------------------
# Hot path
# ----------------------------------------------------------------------------------------
def groups_flexible(c: CdmCoefficients, a: float, e1: float, e2: float, e3: float):
    """Table 2.3 groups (l0, l1, d0, d1, d2, m0, m1, t0, t1) with the eta terms.

    Parameters
    ----------
    c : CdmCoefficients
        The CDM coefficients.
    a : float
        Angle of attack [rad].
    e1, e2, e3 : float
        Modal coordinates eta_1..eta_3 [m].

    Returns
    -------
    tuple of float
        ``(l0, l1, d0, d1, d2, m0, m1, t0, t1)`` [-]: C_L = l0 + l1 de, C_D = d0 + d1 de +
        d2 de^2, C_M = m0 + m1 de, C_T = t0 + t1 phi.
    """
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


def groups_rigid(c: CdmCoefficients, a: float):
    """Table 2.3 groups (l0, l1, d0, d1, d2, m0, m1, t0, t1) of the rigid model (no eta terms).

    Parameters
    ----------
    c : CdmCoefficients
        The CDM coefficients.
    a : float
        Angle of attack [rad].

    Returns
    -------
    tuple of float
        ``(l0, l1, d0, d1, d2, m0, m1, t0, t1)`` [-], as :func:`groups_flexible` with eta = 0.
    """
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
        return groups_rigid(coeffs, alpha)
    return groups_flexible(coeffs, alpha, eta[0], eta[1], eta[2])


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
        l0, l1, d0, d1, d2, m0, m1, t0, t1 = groups_rigid(coeffs, alpha)
    else:
        l0, l1, d0, d1, d2, m0, m1, t0, t1 = groups_flexible(coeffs, alpha, eta[0], eta[1], eta[2])
    qs = qbar * vehicle.reference_area_m2_m
    thrust = qs * (t0 + t1 * phi)
    moment = coeffs.z_t_m * thrust + qs * vehicle.mean_chord_m * (m0 + m1 * delta_e)
    return (qs * (l0 + l1 * delta_e), qs * (d0 + (d1 + d2 * delta_e) * delta_e), thrust, moment)


def modal_forces(coeffs: CdmCoefficients, qbar: float, alpha: float, delta_e: float,
                 eta: Sequence[float] | None = None):
    """Generalized modal forces N_1..3 of Eq. 2.6 [m/s^2] (Fiorentini form, see CdmCoefficients).

    ``N_i = qbar (n_alpha2[i] a^2 + n_alpha[i] a + n_de[i] de + n_0[i] + sum_j n_eta[i][j] eta_j)``
    with ``qbar`` [Pa], angles [rad] and ``eta`` [m] (``None``: zero).

    Parameters
    ----------
    coeffs : CdmCoefficients
        The CDM coefficients.
    qbar : float
        Dynamic pressure [Pa].
    alpha : float
        Angle of attack [rad].
    delta_e : float
        Elevator deflection [rad].
    eta : sequence of float, optional
        Modal coordinates eta_1..eta_3 [m] (None: zero).

    Returns
    -------
    tuple of float
        ``(N_1, N_2, N_3)`` [m/s^2].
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
    k = vehicle_and_coeffs.kernel_constants
    if CDM_KERNEL:
        xa = x if (type(x) is np.ndarray and x.dtype == np.float64) else np.asarray(x, dtype=float)
        ua = u if (type(u) is np.ndarray and u.dtype == np.float64) else np.asarray(u, dtype=float)
        CDM_KERNEL["cdm_derivatives_flat"](k, xa, ua, out)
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


def flat_constants(veh: "CdmVehicle", c: "CdmCoefficients") -> np.ndarray:
    """The flat constant vector of a vehicle and its coefficients (indices ``_C_*``), as the
    compiled kernels read it.

    Parameters
    ----------
    veh : CdmVehicle
        The vehicle record.
    c : CdmCoefficients
        The coefficients.

    Returns
    -------
    numpy.ndarray
        The constant vector, float, length ``_N_C``.
    """
    from ...physics.atmosphere import ATMOSPHERE_CODES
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
    on the flat constants ``k`` of a :class:`CdmModel` (plain Python or compiled).

    Parameters
    ----------
    k : numpy.ndarray
        Flat constants of :func:`flat_constants`.
    x : numpy.ndarray
        State, shape (11,) (SI); the modal entries are ignored for a rigid model.
    u : numpy.ndarray
        Input, shape (2,): elevator [rad], fuel-air ratio [-].
    out : numpy.ndarray
        Output, shape (11,), overwritten with dx/dt (the modal rows 0 for a rigid model).
    """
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
    """:func:`cdm_derivatives_flat` in the (k, aux, x, u, out) form of the integrators.

    Parameters
    ----------
    k : numpy.ndarray
        Flat constants of :func:`flat_constants`.
    aux : object
        Not used (the integrators' second constant argument).
    x, u, out : numpy.ndarray
        As in :func:`cdm_derivatives_flat`.
    """
    cdm_derivatives_flat(k, x, u, out)


def compile_cdm_kernel() -> dict:
    """Compile the CDM kernel (the derivatives and the RK4 and embedded-pair steps) with numba;
    name -> dispatcher (filled into :data:`CDM_KERNEL` on import when numba is there)."""
    from ...physics import atmosphere
    from ...integrators import rk4_advance
    from ...jit import compile_kernel
    bindings = dict(atmosphere.KERNEL_VARIANTS)
    bindings["model_derivatives"] = cdm_derivatives_aux
    from ...integrators import KERNEL_FUNCTIONS
    return compile_kernel([cdm_derivatives_flat, cdm_derivatives_aux, rk4_advance, *KERNEL_FUNCTIONS]
                          + list(atmosphere.KERNEL_HELPERS), bindings, tag="cdm")


def cdm_advance(model: "CdmModel", x, u, h_s: float, h_max_s: float | None = None) -> np.ndarray:
    """The CDM state after ``h_s`` seconds with ``u`` held (RK4 in equal steps <= ``h_max_s``,
    default :data:`hsv_components.integrators.DEFAULT_H_MAX_S`), landing exactly on ``h_s``.

    Parameters
    ----------
    model : CdmModel
        The CDM.
    x : array_like
        State, shape (11,), in the order of :data:`~hsv_components.state.STATE_NAMES` (SI).
    u : array_like
        Input held over the interval, shape (2,): elevator [rad], fuel-air ratio [-].
    h_s : float
        Interval [s], finite and > 0.
    h_max_s : float, optional
        Largest RK4 step [s].

    Returns
    -------
    numpy.ndarray
        The state after ``h_s``, shape (11,).

    Raises
    ------
    ValueError
        If ``h_s`` is not a finite number > 0.
    """
    from ...integrators import DEFAULT_H_MAX_S, bind_rk4, substeps
    if not (h_s > 0.0 and math.isfinite(h_s)):
        raise ValueError(f"cdm_advance: h_s={h_s!r} must be a finite number > 0")
    n = substeps(h_s, DEFAULT_H_MAX_S if h_max_s is None else h_max_s)
    out = np.empty(N_STATES)
    if CDM_KERNEL:
        CDM_KERNEL["rk4_advance"](model.kernel_constants, model.kernel_constants, np.array(x, dtype=float),
                                   np.array(u, dtype=float), h_s, n, out)
    else:
        res = [0.0] * N_STATES
        bind_rk4(cdm_derivatives_aux)(model.kernel_constants, None, [float(v) for v in x],
                                      [float(v) for v in u], h_s, n, res)
        out[:] = res
    return out


def cdm_advance_adaptive(model: "CdmModel", x, u, h_s: float, rtol: float = 1e-8, h_try_s: float = 0.0,
                         h_max_s: float | None = None, pair: str | None = None,
                         ) -> tuple[np.ndarray, float, tuple[int, int, int]]:
    """The CDM state after ``h_s`` with ``u`` held by the error-controlled embedded Runge--Kutta
    integrator (:mod:`hsv_components.integrators`, the truth model's too;
    ``pair`` a key of :data:`hsv_components.integrators.PAIRS`, default Dormand--Prince 5(4));
    returns (state, next step, (accepted, rejected, evaluations)).

    Parameters
    ----------
    model : CdmModel
        The CDM.
    x : array_like
        State, shape (11,), in the order of :data:`~hsv_components.state.STATE_NAMES` (SI).
    u : array_like
        Input held over the interval, shape (2,): elevator [rad], fuel-air ratio [-].
    h_s : float
        Interval [s], finite and > 0.
    rtol : float, optional
        Relative error tolerance, in (0, 1) (the absolute one is :func:`adaptive_atol`).
    h_try_s : float, optional
        First step to try [s] (0: chosen by the integrator).
    h_max_s : float, optional
        Largest step [s] (default :data:`ADAPTIVE_H_MAX_S`).
    pair : str, optional
        Embedded pair, a key of :data:`~hsv_components.integrators.PAIRS`.

    Returns
    -------
    state : numpy.ndarray
        The state after ``h_s``, shape (11,).
    h_next : float
        Step proposed for the next call [s].
    stats : tuple of int
        (accepted steps, rejected steps, derivative evaluations).

    Raises
    ------
    ValueError
        If ``h_s`` is not a finite number > 0, ``rtol`` is outside (0, 1), or ``pair`` is
        unknown.
    """
    from ...integrators import (ADAPTIVE_H_MAX_S, DEFAULT_PAIR, adaptive_atol, bind_pair,
                               embedded_pair)
    if not (h_s > 0.0 and math.isfinite(h_s)):
        raise ValueError(f"cdm_advance_adaptive: h_s={h_s!r} must be a finite number > 0")
    if not (0.0 < rtol < 1.0):
        raise ValueError(f"cdm_advance_adaptive: rtol={rtol!r} must be in (0, 1)")
    tab = embedded_pair(DEFAULT_PAIR if pair is None else pair)
    h_max = ADAPTIVE_H_MAX_S if h_max_s is None else h_max_s
    atol = adaptive_atol(rtol)
    out = np.empty(N_STATES)
    if CDM_KERNEL:
        stats = np.zeros(3)
        h_next = CDM_KERNEL[tab.function](model.kernel_constants, model.kernel_constants, np.array(x, dtype=float),
                                           np.array(u, dtype=float), h_s, rtol, atol, h_try_s, h_max, out, stats)
    else:
        res, stats = [0.0] * N_STATES, [0.0, 0.0, 0.0]
        h_next = bind_pair(cdm_derivatives_aux, tab.key)(model.kernel_constants, None, [float(v) for v in x],
                                                         [float(v) for v in u], h_s, rtol, atol.tolist(),
                                                         h_try_s, h_max, res, stats)
        out[:] = res
    return out, float(h_next), (int(stats[0]), int(stats[1]), int(stats[2]))


CDM_KERNEL: dict = {}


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
    _, _, rho, vs = model.atmosphere_state(altitude_m)
    if eta is None or not veh.flexible:
        l0, l1, d0, d1, d2, m0, m1, t0, t1 = groups_rigid(model.coefficients, alpha)
    else:
        l0, l1, d0, d1, d2, m0, m1, t0, t1 = groups_flexible(model.coefficients, alpha,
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
