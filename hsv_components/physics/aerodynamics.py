"""Surface-flow building blocks of the truth model: shock-expansion panels, the plume law, skin friction.

Scalar functions on plain floats (they are called from the model derivative, the hot path).

* :func:`turn_flow` -- the shock-expansion rule (standard shock-expansion theory, applied as in
  the HyperSIM student code, GitHub F35-Vin-Desh/HyperSIM): a
  surface inclined *into* the flow by a positive angle compresses it through a weak
  oblique shock, one inclined away expands it through a Prandtl--Meyer fan.  The two
  branches are explicit and each is tested.
* :func:`plume_pressure_integrals` -- the lower aftbody under the expanding exhaust,
  p(s) = p_e / (1 + (s/L)(p_e/p_inf - 1)) (the plume law of the HyperSIM student code, GitHub
  F35-Vin-Desh/HyperSIM; its Chavez--Schmidt 1994 / Bolender--Doman lineage is recalled, not
  verified), integrated in closed form.
* :func:`skin_friction_stress` -- Eckert's reference-temperature method with the turbulent
  flat-plate average c_f = 0.074 Re*^-0.2 (Prandtl; White, *Viscous Fluid Flow*, Eq. 6-84),
  the viscous extension of Oppenheimer et al. (as described by Frendreis & Cesnik, "3-D
  Simulation of Flexible Hypersonic Vehicles").
"""
from __future__ import annotations

import math

from ..constants import GAMMA_AIR, R_AIR_J_KG_K, SUTHERLAND_BETA, SUTHERLAND_S_K
from .gasdynamics import (max_prandtl_meyer_angle_rad, oblique_shock_flow, prandtl_meyer_angle_rad,
                          prandtl_meyer_expansion_from_angle)

_G = GAMMA_AIR
_NU_MAX = max_prandtl_meyer_angle_rad(GAMMA_AIR)


def turn_flow(mach: float, turn_rad: float) -> tuple[float, float, float]:
    """State behind a surface that turns the flow by ``turn_rad``.

    Parameters
    ----------
    mach : float
        Upstream Mach number [-] (> 1).
    turn_rad : float
        Turning angle [rad]; > 0 is a compression (the surface is inclined into the
        flow), < 0 an expansion, 0 leaves the flow unchanged.

    Returns
    -------
    (mach_downstream, pressure_ratio, temperature_ratio) : tuple of float
        p2/p1 and T2/T1 across the wave.

        An expansion by more than nu_max - nu(M) (the turn of a Prandtl--Meyer fan to
        vacuum) leaves a vacuum region next to the surface: ``(inf, 0.0, 0.0)``.  This is
        the physical limit of the expansion, not a clip: it happens on the leeward face of
        the elevator at the corner of the envelope (M 12, alpha 10 deg, delta_e 15 deg).

    Raises
    ------
    DetachedShockError
        When the compression is too strong for an attached shock.
    """
    if turn_rad > 0.0:
        return oblique_shock_flow(mach, turn_rad)
    if turn_rad < 0.0:
        nu1 = prandtl_meyer_angle_rad(mach)  # once: for the vacuum limit and the expansion
        if -turn_rad >= _NU_MAX - nu1:
            return math.inf, 0.0, 0.0
        return prandtl_meyer_expansion_from_angle(mach, nu1, -turn_rad)
    return mach, 1.0, 1.0


def plume_pressure_integrals(exit_pressure_Pa: float, ambient_pressure_Pa: float,
                             length_m: float) -> tuple[float, float]:
    """Integrals of the gauge plume pressure along the lower aftbody.

    With r = p_e/p_inf and k = r - 1, the plume law p(s) = p_e/(1 + k s/L) gives

        F = integral_0^L (p - p_inf) ds = p_e L ln(r)/k - p_inf L,
        G = integral_0^L (p - p_inf) s ds = p_e L^2 (1/k - ln(r)/k^2) - p_inf L^2/2.

    Parameters
    ----------
    exit_pressure_Pa, ambient_pressure_Pa : float
        Nozzle exit pressure p_e and free-stream pressure p_inf [Pa], both > 0.
    length_m : float
        Length L of the lower aftbody surface [m].

    Returns
    -------
    (force_N_m, first_moment_N) : tuple of float
        F [N/m] (normal to the surface, per unit width) and G [N] (first moment about
        the start of the surface, per unit width).  For |k| < 1e-4 the series
        ln(r)/k = 1 - k/2 + k^2/3 and 1/k - ln(r)/k^2 = 1/2 - k/3 + k^2/4 is used.
    """
    r = exit_pressure_Pa / ambient_pressure_Pa
    k = r - 1.0
    if abs(k) < 1e-4:
        a = 1.0 - 0.5 * k + k * k / 3.0
        b = 0.5 - k / 3.0 + 0.25 * k * k
    else:
        lr = math.log(r)
        a = lr / k
        b = 1.0 / k - lr / (k * k)
    force = exit_pressure_Pa * length_m * a - ambient_pressure_Pa * length_m
    moment = (exit_pressure_Pa * b - 0.5 * ambient_pressure_Pa) * length_m * length_m
    return force, moment


def plume_pressure(exit_pressure_Pa: float, ambient_pressure_Pa: float, s_over_length: float) -> float:
    """Plume-law surface pressure p(s) [Pa] at s/L in [0, 1] (see :func:`plume_pressure_integrals`).

    Parameters
    ----------
    exit_pressure_Pa : float
        Nozzle exit-plane pressure p_e [Pa] (the plume pressure at s/L = 0).
    ambient_pressure_Pa : float
        Freestream (ambient) pressure p_inf [Pa], positive (the plume pressure at s/L = 1).
    s_over_length : float
        Position along the plume surface as a fraction of its length, s/L [-], in [0, 1].

    Returns
    -------
    float
        p(s) = p_e / (1 + (s/L)(p_e/p_inf - 1)) [Pa].
    """
    return exit_pressure_Pa / (1.0 + s_over_length * (exit_pressure_Pa / ambient_pressure_Pa - 1.0))


def skin_friction_stress(mach_edge: float, pressure_edge_Pa: float, temperature_edge_K: float,
                         length_m: float, wall_temperature_K: float) -> float:
    """Mean turbulent skin-friction stress [Pa] on a flat plate of length ``length_m``.

    Eckert's reference temperature T* = T_e (1 + 0.032 M_e^2 + 0.58 (T_w/T_e - 1))
    (Eckert 1955; Anderson, *Hypersonic and High-Temperature Gas Dynamics*, Eq. 6.120)
    sets the density and viscosity (Sutherland, US1976 Eq. 51) at which the
    incompressible turbulent average c_f* = 0.074 Re*_L^-0.2 is evaluated; the stress is
    tau = c_f* rho* u_e^2 / 2.

    Parameters
    ----------
    mach_edge, pressure_edge_Pa, temperature_edge_K : float
        Boundary-layer edge state (behind the panel's shock or expansion).
    length_m : float
        Running length of the plate [m] (> 0).
    wall_temperature_K : float
        Wall temperature [K].

    Returns
    -------
    float
        The stress tau [Pa]; 0 on a face in vacuum (``pressure_edge_Pa == 0``, see
        :func:`turn_flow`).
    """
    if pressure_edge_Pa <= 0.0:
        return 0.0
    t_ref = temperature_edge_K * (1.0 + 0.032 * mach_edge * mach_edge
                                  + 0.58 * (wall_temperature_K / temperature_edge_K - 1.0))
    rho_ref = pressure_edge_Pa / (R_AIR_J_KG_K * t_ref)
    mu_ref = SUTHERLAND_BETA * t_ref * math.sqrt(t_ref) / (t_ref + SUTHERLAND_S_K)
    u_edge = mach_edge * math.sqrt(_G * R_AIR_J_KG_K * temperature_edge_K)
    reynolds = rho_ref * u_edge * length_m / mu_ref
    cf = 0.074 * reynolds ** -0.2
    return 0.5 * cf * rho_ref * u_edge * u_edge
