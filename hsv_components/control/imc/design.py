"""The checks that choose the IMC gains: the driver-fit report, the reduced Routh check and the
closed-loop Jacobian and eigenvalues.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..actuator import ELEVATOR, FUEL_AIR_RATIO
from ...design_model.cdm import (CdmModel, CdmTrim, cdm_derivatives, compact_coefficients,
                                 compact_derivatives)
from ...linear import jacobians, poles
from ...state import N_STATES, STATE_NAMES, StateIndex
from ...units import DEG
from .controller import ImcController
from .fits import default_cdm, trim_at_mach


_S = StateIndex

def driver_fit_report(fits: "DriverFits | ImcController") -> dict[str, Any]:
    """The fit constants and their quality as a JSON-able dict (alpha range also in degrees).

    Parameters
    ----------
    fits : DriverFits or ImcController
        The fits, or a controller whose fits to report.

    Returns
    -------
    dict
        Alpha range [rad] and [deg], eta [m], and the constants and fit statistics of
        Eq. 4.53, 4.54 and 4.55 (corrected and as printed).
    """
    f = fits.fits if isinstance(fits, ImcController) else fits
    return {
        "alpha_range_rad": list(f.alpha_range_rad),
        "alpha_range_deg": [f.alpha_range_rad[0] / DEG, f.alpha_range_rad[1] / DEG],
        "eta_m": list(f.eta_m),
        "eq_4_53": {"s1": f.s1, "s2_rad": f.s2, "s3": f.s3, "s2_bounds_rad": list(f.s2_bounds_rad),
                    "s2_at_bound": f.s2_at_bound, **f.stats.get("d0_driver", {})},
        "eq_4_53_small_angle_s1_plus_s3": {"value": f.s1 + f.s3,
                                           **f.stats.get("d0_small_angle", {})},
        "eq_4_54": {"p4": f.p4, "p5": f.p5, **f.stats.get("t1", {})},
        "eq_4_55_corrected": {"p6": f.p6, "p7": f.p7, **f.stats.get("n0_driver", {})},
        "eq_4_55_as_printed": {"p6": f.printed_4_55[0], "p7": f.printed_4_55[1]},
    }

# ----------------------------------------------------------------------------------------
# Stability checks
# ----------------------------------------------------------------------------------------
def routh_check(gains: Sequence[float], cdm: CdmModel | None, mach: float, altitude_m: float,
                trim: CdmTrim | None = None) -> dict[str, Any]:
    """Reduced Routh check of the IMC loop of thesis Section 4.3 (it shows the Table 4.3 gains unstable).

    Linearize at the CDM trim (gamma = 0) with M frozen, phi constant and ideal actuators.  With
    ``G = d gamma_dot / d alpha`` along the moment-trimming elevator
    ``de(a) = -(c8(a) + c9(a) phi)/c10`` and ``eps = c6/c10``, steps 1--3 give (re-derived:
    ``alpha_r = -K2 gamma / G``, ``Q_r = (G - K3) alpha + K3 alpha_r``, ``Q_dot = -K4 (Q - Q_r)``,
    ``gamma_dot = G alpha - eps K4 (Q - Q_r)``, ``alpha_dot = Q - gamma_dot``)::

        s^3 + a2 s^2 + K3 K4 s + K2 K3 K4,   a2 = G + K4 [1 + eps (G - K3 + K2 K3 / G)]

    stable (Routh-Hurwitz, positive gains) iff ``a2 > K2``.

    Parameters
    ----------
    gains : 4 floats
        (K1, K2, K3, K4); K1 does not enter.
    cdm : CdmModel or None
        None: the fitted CDM.
    mach, altitude_m : float
        Trim condition (gamma = 0).
    trim : CdmTrim, optional
        A precomputed trim at that condition.

    Returns
    -------
    dict
        ``G_1_s``, ``epsilon``, ``a2``, ``K2``, ``margin`` (a2 - K2), ``stable``, ``roots`` (of the
        cubic, complex list), ``max_real_part``, and the trim (``alpha_trim_rad``,
        ``elevator_trim_rad``, ``fuel_air_ratio_trim``, ``trim_within_limits``).
    """
    cdm = cdm or default_cdm()
    k1, k2, k3, k4 = (float(x) for x in gains)
    tr = trim or trim_at_mach(cdm, mach, altitude_m)
    eta = tr.eta_m
    phi = tr.fuel_air_ratio
    a0 = tr.alpha_rad

    def gdot(a):
        c = compact_coefficients(cdm, mach, altitude_m, a, eta)
        de = -(c[8] + c[9] * phi) / c[10]
        return compact_derivatives(cdm, mach, 0.0, a, 0.0, altitude_m, de, phi, eta)[1]

    h = 1e-5
    big_g = (gdot(a0 + h) - gdot(a0 - h)) / (2.0 * h)
    c = compact_coefficients(cdm, mach, altitude_m, a0, eta)
    eps = c[6] / c[10]
    a2 = big_g + k4 * (1.0 + eps * (big_g - k3 + k2 * k3 / big_g))
    roots = np.roots([1.0, a2, k3 * k4, k2 * k3 * k4])
    return {
        "mach": mach, "altitude_m": altitude_m, "gains": [k1, k2, k3, k4],
        "G_1_s": big_g, "epsilon": eps, "a2": a2, "K2": k2, "margin": a2 - k2,
        "stable": bool(a2 > k2 and k2 > 0.0 and k3 > 0.0 and k4 > 0.0),
        "roots": [complex(r) for r in roots], "max_real_part": float(np.max(roots.real)),
        "alpha_trim_rad": a0, "elevator_trim_rad": tr.elevator_rad,
        "fuel_air_ratio_trim": phi, "trim_within_limits": tr.within_limits,
    }


def closed_loop_jacobian(controller: ImcController, cdm: CdmModel | None, trim_state,
                         *, mach_ref: float | None = None, gamma_ref: float = 0.0,
                         actuators: bool = True,
                         elevator_bandwidth_rad_s: float = ELEVATOR.bandwidth_rad_s,
                         phi_bandwidth_rad_s: float = FUEL_AIR_RATIO.bandwidth_rad_s,
                         include_altitude: bool = False, unsaturated: bool = True,
                         ) -> tuple[np.ndarray, list[str]]:
    """Jacobian of the closed loop CDM + IMC (+ first-order actuators) at a trim.

    The closed-loop state is the CDM state (11, :mod:`hsv_components.state`) followed, with
    ``actuators``, by the elevator and phi actuator positions (Eq. 3.6--3.7, linear lags
    ``x_dot = w (u - x)`` with w = 20 and 10 rad/s, no position limit: a linear analysis).  The
    controller sees M = V / v_s(h), gamma = theta - alpha, alpha, Q, h, eta and, with actuators,
    ``phi_measured`` = the phi actuator position.  Central differences
    (:func:`hsv_components.linear.jacobians`); the controller's warm start is restored before
    every evaluation, so the right-hand side is a function of the state only (to ``tol``).

    Parameters
    ----------
    controller : ImcController
        The controller (a copy is linearized; its warm start is not changed).
    cdm : CdmModel or None
        The plant (None: the controller's CDM).
    trim_state : CdmTrim or array (11,)
        Linearization point; with an array the actuators start at the controller's command.
    mach_ref : float, optional
        Default: the trim Mach number.
    gamma_ref : float, optional
        Flight-path angle reference [rad].
    actuators : bool, optional
        Include the two first-order actuators in the state (True, default).
    elevator_bandwidth_rad_s : float, optional
        Bandwidth of the elevator's lag [rad/s].
    phi_bandwidth_rad_s : float, optional
        Bandwidth of the fuel-air ratio's lag [rad/s].
    include_altitude : bool
        False (default): the altitude row and column are removed (h frozen, as in thesis
        Eq. 4.1); True keeps them (gamma = 0 is regulated but h is not: a zero eigenvalue).
    unsaturated : bool
        True (default): linearize the unsaturated law (a copy of the controller with
        ``saturation_aware=False, moment_cap_deg=None``).  Needed at a trim whose phi is
        outside the actuator range (the fitted CDM at M 8.89: phi = 1.116), where the
        saturated law has no equilibrium.

    Returns
    -------
    (A, names) : ndarray (n, n), list of str
    """
    cdm = cdm or controller.cdm
    ctl = controller.replace(saturation_aware=False, moment_cap_deg=None) if unsaturated else \
        controller.replace()
    if isinstance(trim_state, CdmTrim):
        x0 = np.array(trim_state.state, dtype=float)
    else:
        x0 = np.array(trim_state, dtype=float).reshape(-1)
        if x0.size != N_STATES:
            raise ValueError(f"trim_state has {x0.size} entries; expected {N_STATES}")
    iv, ia, iq, ih, ith = (int(_S.VELOCITY), int(_S.ALPHA), int(_S.PITCH_RATE),
                           int(_S.ALTITUDE), int(_S.PITCH_ANGLE))
    ie = (int(_S.ETA1), int(_S.ETA2), int(_S.ETA3))
    vs0 = cdm.atmosphere_state(float(x0[ih]))[3]
    m_ref = float(x0[iv]) / vs0 if mach_ref is None else float(mach_ref)

    def command(x, phi_meas):
        h = float(x[ih])
        vs = cdm.atmosphere_state(h)[3]
        return ctl.evaluate(float(x[iv]) / vs, float(x[ith] - x[ia]), float(x[ia]), float(x[iq]), h,
                            (float(x[ie[0]]), float(x[ie[1]]), float(x[ie[2]])), m_ref, gamma_ref,
                            phi_measured=phi_meas)

    ctl.reset()
    out0 = command(x0, None)
    if isinstance(trim_state, CdmTrim):
        u_act = np.array(trim_state.inputs, dtype=float)
    else:
        u_act = np.array([out0.elevator_cmd_rad, out0.fuel_air_ratio_cmd])
    if actuators:
        out0 = command(x0, float(u_act[1]))
    state0 = ctl.get_state()
    n = N_STATES + (2 if actuators else 0)
    z0 = np.concatenate((x0, u_act)) if actuators else x0
    w_e, w_p = float(elevator_bandwidth_rad_s), float(phi_bandwidth_rad_s)

    def rhs(t, z, u, params):
        ctl.set_state(state0)
        x = z[:N_STATES]
        if actuators:
            out = command(x, float(z[N_STATES + 1]))
            up = z[N_STATES:]
            xd = cdm_derivatives(0.0, x, up, cdm)
            return np.concatenate((xd, [w_e * (out.elevator_cmd_rad - z[N_STATES]),
                                        w_p * (out.fuel_air_ratio_cmd - z[N_STATES + 1])]))
        out = command(x, None)
        return cdm_derivatives(0.0, x, [out.elevator_cmd_rad, out.fuel_air_ratio_cmd], cdm)

    typical = np.ones(n)
    typical[iv] = 1.0
    typical[ia] = typical[iq] = typical[ith] = 1e-2
    typical[ih] = 10.0
    for i in ie:
        typical[i] = 1e-3
    for i in (int(_S.ETA1_DOT), int(_S.ETA2_DOT), int(_S.ETA3_DOT)):
        typical[i] = 1e-2
    if actuators:
        typical[N_STATES] = 1e-2
        typical[N_STATES + 1] = 1e-2
    a_mat, _ = jacobians(rhs, z0, np.zeros(0), None, abs_step=typical)
    ctl.set_state(state0)
    names = list(STATE_NAMES)
    if actuators:
        names += ["elevator_actuator_rad", "fuel_air_ratio_actuator"]
    if not include_altitude:
        keep = [i for i in range(n) if i != ih]
        a_mat = a_mat[np.ix_(keep, keep)]
        names = [names[i] for i in keep]
    return a_mat, names


def closed_loop_eigenvalues(controller: ImcController, cdm: CdmModel | None, trim_state,
                            **kwargs: Any) -> np.ndarray:
    """Eigenvalues [1/s] of :func:`closed_loop_jacobian` (same arguments), largest real part
    first.

    Parameters
    ----------
    controller : ImcController
        The controller.
    cdm : CdmModel or None
        The plant (None: the controller's CDM).
    trim_state : CdmTrim or array_like
        Linearization point (a state of shape (11,)).
    **kwargs
        The keyword arguments of :func:`closed_loop_jacobian`.

    Returns
    -------
    numpy.ndarray
        Complex eigenvalues [1/s].
    """
    a_mat, _ = closed_loop_jacobian(controller, cdm, trim_state, **kwargs)
    return poles(a_mat)
