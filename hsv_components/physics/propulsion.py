"""Scramjet of the truth model: quasi-1-D engine of the Chavez--Schmidt type (thesis Section 2.1, Fig. 2.2).

Stations: b = behind the bow shock at the inlet plane (flow parallel to the lower
forebody), 1 = behind the inlet turning shock (flow parallel to the engine axis),
2 = diffuser exit (isentropic, A2/A1 = ``diffuser_area_ratio``), 3 = combustor exit
(constant-area Rayleigh flow, heat from the fuel-to-air ratio), e = internal nozzle
exit (isentropic, Ae/A3 = ``nozzle_area_ratio``).

Heat addition raises the total temperature by
dTt = eta_c f_st phi H_f / (c_p (1 + f_st phi)) (the standard heat-addition form; the
Rayleigh combustor block as in the HyperSIM student code, GitHub F35-Vin-Desh/HyperSIM);
more heat than the flow can take chokes it thermally, which is a regime exit
(:class:`~hsv_components.errors.ThermalChokingError`), not something the model hides.
Calorically perfect air (gamma = 1.4) throughout, as the Bolender--Doman 2005 model.

The engine force is a momentum balance of the internal flow between the inlet plane
b and the exit e (the forebody ramp ahead of b is integrated as an external panel,
so the forebody pressure drag is not counted twice, as the usual form
T = mdot ((1 + f) V_e - V) + (p_e - p_inf) A_e would; an earlier rigid first-principles trim
check found this and used the same balance).
"""
from __future__ import annotations

import math

from ..constants import CP_AIR_J_KG_K, GAMMA_AIR, R_AIR_J_KG_K
from ..errors import ThermalChokingError
from .gasdynamics import mach_after_area_change, oblique_shock_flow, rayleigh_heat_addition

_G = GAMMA_AIR
_GM1H = 0.5 * (GAMMA_AIR - 1.0)
_EXP_P = GAMMA_AIR / (GAMMA_AIR - 1.0)


def choking_error(choking_ratio: float, fuel_air_ratio: float, combustor_mach: float,
                  unused: float) -> None:
    """Raise the :class:`ThermalChokingError` of the combustor (error hook of the kernel).

    Parameters
    ----------
    choking_ratio : float
        Total-temperature ratio to choking of the combustor [-] (reported as the quantity
        ``total_temperature_ratio_to_choking`` against the range [0, 1]).
    fuel_air_ratio : float
        Fuel-air ratio of the combustor [-] (in the error's context).
    combustor_mach : float
        Mach number at the combustor entry [-] (in the error's context).
    unused : float
        Not used (keeps the signature of the kernel's error hook).

    Raises
    ------
    ThermalChokingError
        Always.
    """
    raise ThermalChokingError("total_temperature_ratio_to_choking", choking_ratio, 0.0, 1.0,
                              context=f"scramjet combustor at fuel_air_ratio={fuel_air_ratio:.6g},"
                                      f" combustor entry mach={combustor_mach:.6g}",
                              detail="the heat release would choke the constant-area combustor")


def scramjet(mach_b: float, pressure_b_Pa: float, temperature_b_K: float, mass_flow_kg_s_m: float,
             fuel_air_ratio: float, inlet_turn_rad: float, diffuser_area_ratio: float,
             nozzle_area_ratio: float, combustion_efficiency: float, stoich_fuel_air_ratio: float,
             heating_value_J_kg: float) -> tuple[float, float, float, float, float, float, float]:
    """Run the engine from the inlet-plane state to the nozzle exit.

    Parameters
    ----------
    mach_b, pressure_b_Pa, temperature_b_K : float
        Flow state behind the bow shock at the inlet plane.
    mass_flow_kg_s_m : float
        Captured air mass flow per unit width [kg/(s m)].
    fuel_air_ratio : float
        Equivalence ratio phi [-].
    inlet_turn_rad : float
        Turning of the inlet flow onto the engine axis [rad] (0: no inlet shock).
    diffuser_area_ratio, nozzle_area_ratio : float
        A2/A1 and Ae/A3 [-].
    combustion_efficiency, stoich_fuel_air_ratio, heating_value_J_kg : float
        eta_c [-], f_st [-], H_f [J/kg].

    Returns
    -------
    (exit_mach, exit_pressure_Pa, exit_velocity_m_s, exit_area_m2_m, inlet_area_m2_m,
     choking_ratio, combustor_mach) : tuple of float
        ``inlet_area_m2_m`` is the stream-tube height at plane b, ``exit_area_m2_m`` the
        nozzle exit height per unit width; ``choking_ratio`` = Tt3/Tt* (< 1 unchoked).

    Raises
    ------
    ThermalChokingError
        If the heat addition would choke the combustor (Tt3/Tt* > 1).
    DetachedShockError, OutOfDomainError
        From the inlet shock or the area changes.
    """
    # inlet turning shock (b -> 1)
    if inlet_turn_rad > 0.0:
        m1, pr, tr = oblique_shock_flow(mach_b, inlet_turn_rad)
        p1 = pressure_b_Pa * pr
        t1 = temperature_b_K * tr
    else:
        m1, p1, t1 = mach_b, pressure_b_Pa, temperature_b_K
    # stream-tube height at b from mass conservation (exact behind an oblique shock)
    rho_b = pressure_b_Pa / (R_AIR_J_KG_K * temperature_b_K)
    u_b = mach_b * math.sqrt(_G * R_AIR_J_KG_K * temperature_b_K)
    area_b = mass_flow_kg_s_m / (rho_b * u_b)
    rho_1 = p1 / (R_AIR_J_KG_K * t1)
    area_1 = mass_flow_kg_s_m / (rho_1 * m1 * math.sqrt(_G * R_AIR_J_KG_K * t1))
    # diffuser (1 -> 2), isentropic
    m2 = mach_after_area_change(m1, diffuser_area_ratio)
    f1 = 1.0 + _GM1H * m1 * m1
    f2 = 1.0 + _GM1H * m2 * m2
    t2 = t1 * f1 / f2
    r12 = f1 / f2
    # 1 ** y is exactly 1: without diffusion (A2/A1 = 1, the calibrated engine) no power is needed
    p2 = p1 * r12 ** _EXP_P if r12 != 1.0 else p1
    # combustor (2 -> 3), Rayleigh
    fuel = stoich_fuel_air_ratio * fuel_air_ratio
    tt2 = t2 * f2
    d_tt = combustion_efficiency * fuel * heating_value_J_kg / (CP_AIR_J_KG_K * (1.0 + fuel))
    tt_ratio = 1.0 + d_tt / tt2
    # choking margin Tt3/Tt* (Rayleigh Tt/Tt* at the combustor entry times the heating)
    m2s = m2 * m2
    ray2 = 2.0 * (_G + 1.0) * m2s * (1.0 + _GM1H * m2s) / ((1.0 + _G * m2s) ** 2)
    choking_ratio = tt_ratio * ray2
    if not (choking_ratio <= 1.0):
        choking_error(choking_ratio, fuel_air_ratio, m2, 0.0)
    m3, pr3, tr3 = rayleigh_heat_addition(m2, tt_ratio)
    p3 = p2 * pr3
    t3 = t2 * tr3
    # internal nozzle (3 -> e), isentropic
    me = mach_after_area_change(m3, nozzle_area_ratio)
    f3 = 1.0 + _GM1H * m3 * m3
    fe = 1.0 + _GM1H * me * me
    te = t3 * f3 / fe
    pe = p3 * (f3 / fe) ** _EXP_P
    ue = me * math.sqrt(_G * R_AIR_J_KG_K * te)
    area_e = nozzle_area_ratio * diffuser_area_ratio * area_1
    return me, pe, ue, area_e, area_b, choking_ratio, m3
