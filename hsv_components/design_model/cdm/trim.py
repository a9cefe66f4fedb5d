"""The trim of the CDM: the inputs and angle of attack that hold a flight condition.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np
import scipy.optimize

from ...errors import TrimError
from ...state import ETA, N_MODES, N_STATES, InputIndex, StateIndex
from ...thesis import ELEVATOR_LIMITS_RAD, FUEL_AIR_RATIO_LIMITS
from ...units import DEG
from .model import finite_value, positive_value
from .derivatives import cdm_derivatives, groups_flexible, groups_rigid, modal_forces
if TYPE_CHECKING:  # annotations only
    from .model import CdmModel


# plain-int state/input indices
_V, _A, _H, _TH = (int(i) for i in (StateIndex.VELOCITY, StateIndex.ALPHA, StateIndex.ALTITUDE,
                                     StateIndex.PITCH_ANGLE))
_E1, _E2, _E3 = (int(i) for i in ETA)
_DE, _PHI = int(InputIndex.ELEVATOR), int(InputIndex.FUEL_AIR_RATIO)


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
    v = positive_value("velocity_m_s", velocity_m_s)
    h = finite_value("altitude_m", altitude_m)
    gam = finite_value("gamma_rad", gamma_rad)
    _, _, rho, vs = model.atmosphere_state(h)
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
            l0, l1, d0, d1, d2, m0, m1, t0, t1 = groups_flexible(c, a, *eta)
        else:
            l0, l1, d0, d1, d2, m0, m1, t0, t1 = groups_rigid(c, a)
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
