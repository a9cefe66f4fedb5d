r"""Indirect Manifold Construction (IMC) controller of thesis Section 4.3, on the CDM.

The controller tracks a Mach number ``M_r`` and a flight-path angle ``gamma_r`` with the
fuel-to-air ratio ``phi`` and the elevator ``delta_e`` in three nested steps:

* **step 1** (Eq. 4.39--4.71): with the internal states assumed settled (``alpha = alpha_r``,
  ``Q = Q_r``, elevator ``delta_e_zeta`` balancing the moment at ``alpha_r``) impose
  ``M_dot = -K1 (M - M_r)`` (4.43) and ``gamma_dot = -K2 (gamma - gamma_r)`` (4.44) and solve
  the two equations for ``alpha_r`` and ``phi``;
* **step 2** (Eq. 4.72--4.75): impose ``alpha_dot = -K3 (alpha - alpha_r)`` and solve for the
  pitch-rate reference ``Q_r`` (with ``delta_e_psi`` balancing the moment at ``alpha``, 4.80);
* **step 3** (Eq. 4.76--4.82): impose ``Q_dot = -K4 (Q - Q_r)`` and solve for ``delta_e``.

Everything is derived again here from the **sign-corrected compact CDM**
(:func:`hsv_components.cdm.compact_derivatives`; ``k = qbar S/(m v_s)`` [1/s])::

    M_dot     = c0 + c1 phi cos a - c2 de - c3 de^2 - c4 sin g
    gamma_dot = c5 + (c1/M) phi sin a + c6 de - (c4/M) cos g + c7 M cos g
    alpha_dot = Q - gamma_dot
    Q_dot     = c8 + c9 phi + c10 de

    c0 = k D0(a),  D0 = t0 cos a - d0      (driver function of c0, Eq. 4.53)
    c1 = k t1                              (driver function of c1, Eq. 4.54)
    c5 = (k/M) N0(a),  N0 = t0 sin a + l0  (driver function of c5, Eq. 4.55 corrected)

Step 1 at ``alpha = alpha_r``, ``de = de_zeta`` (Eq. 4.45 and M times Eq. 4.46, corrected)::

    k t1(a_r) phi cos a_r = z1 - k [D0(a_r) - s3]          (from M_dot = -K1 (M - M_r))
    k t1(a_r) phi sin a_r = z2 - k [N0(a_r) - p7]          (from gamma_dot = -K2 (g - g_r))
    z1 = -K1 (M - M_r) - k s3 + c2 de_z + c3 de_z^2 + c4 sin g                     (4.58 corr.)
    z2 = -M K2 (g - g_r) - k p7 - M c6 de_z + c4 cos g - M^2 c7 cos g              (4.59 corr.)

* variant ``"thesis"``: the fits ``D0 ~ s1 cos(a/s2) + s3``, ``t1 ~ p4 a + p5``,
  ``N0 ~ p6 a + p7`` and the small-angle steps ``cos a_r ~ cos(a_r/s2) ~ 1``,
  ``sin a_r ~ a_r`` (4.62/4.63) give the closed forms::

      alpha_r = z2 / (z1 - k s1 + k p6)                                             (4.70)
      phi     = (z1 - k s1) / (k (p4 alpha_r + p5))                                 (4.71)

* variant ``"exact"``: the unsimplified algebra with the true CDM driver functions (at the
  measured eta).  Eliminating ``phi`` (sin x first row - cos x second row; ``t0`` cancels
  because the thrust acts along the body axis)::

      F(a_r) = z1' sin a_r - z2' cos a_r + k (d0(a_r) sin a_r + l0(a_r) cos a_r) = 0
      z1' = z1 + k s3,  z2' = z2 + k p7   (the same expressions without the fit constants)

  solved by Newton in ``alpha_r`` (warm-started, bracketing fallback), then
  ``phi = (z1' - k D0(a_r)) / (k t1(a_r) cos a_r)`` (no division by ``sin a_r``).

Steps 2 and 3 (same for both variants; the true CDM coefficients at the current alpha and
eta, and ``phi`` = the measured fuel-to-air ratio when given, else the step-1 value)::

    de_zeta = -(c8(a_r) + c9(a_r) phi) / c10                                        (4.79)
    de_psi  = -(c8(a) + c9(a) phi) / c10                                            (4.80)
    Q_r     = c5(a) + (c1(a)/M) phi sin a + c6 de_psi - (c4/M) cos g + c7 M cos g
              - K3 (a - a_r)                                                        (4.75 corr.)
    de      = (-K4 (Q - Q_r) - c8(a) - c9(a) phi) / c10                             (4.82)

so that, with ideal actuators and the same ``phi``, ``Q_dot = -K4 (Q - Q_r)`` holds at *every*
state, ``alpha_dot = -K3 (alpha - alpha_r)`` wherever ``Q = Q_r``, and ``M_dot = -K1 (M - M_r)``,
``gamma_dot = -K2 (gamma - gamma_r)`` on the manifold ``alpha = alpha_r, Q = Q_r`` (exactly for
``"exact"``, to the accuracy of the fits and of the small-angle steps for ``"thesis"``).

Accuracy of the ``"thesis"`` variant.  Its small-angle step ``cos(a_r/s2) ~ 1`` replaces D0(a_r)
by the constant ``s1 + s3`` (the fit's value at alpha = 0), whatever s2 is: the alpha dependence
of D0 (range ~0.05 over -1..4 deg on the fitted CDM) is dropped.  On the manifold this leaves
``M_dot + K1 (M - M_r)`` of order ``k |D0(a_r) - (s1 + s3)|`` ~ 1e-3 1/s (a steady Mach offset
of that order / K1 in closed loop) and a phi some 25 % below the trim phi at the scenario trims;
the N0 and t1 fits are good, so ``gamma_dot + K2 (gamma - gamma_r)`` is ~1e-6 rad/s and alpha_r
is within ~0.01 deg of the trim.  The ``"exact"`` variant has none of this.

Sign corrections against the printed thesis
-------------------------------------------
Each was re-derived from the equations of motion 2.1--2.6 (thesis Eq. 2.2 has ``-L`` and
``-T sin a`` in ``alpha_dot``; drag ``d1``, ``d2`` are positive drag coefficients, Eq. 2.32--2.33;
positive ``delta_e`` adds lift).  The compact-form corrections live in :mod:`hsv_components.cdm`;
this module inherits them and corrects the controller equations built on them:

==================  =====================================  =====================================
Eq.                 thesis prints                          corrected (why)
==================  =====================================  =====================================
2.35 (c5)           ``t0 sin a - l0``                      ``t0 sin a + l0``: both are parts of
                                                           the normal force ``T sin a + L``
                                                           (Eq. 2.2); cdm.py
2.41/4.3/4.8/4.45   ``+ c2 de + c3 de^2`` in ``M_dot``     ``- c2 de - c3 de^2``: drag terms
4.9/4.14/4.40/4.46  ``- c6 de`` in ``gamma_dot``           ``+ c6 de``: elevator lift raises
                    (2.42/4.4: ``+ c6 de`` in alpha_dot)   gamma (so ``- c6 de`` in alpha_dot)
4.50--4.52          prefactor ``qbar S/(m M^2 v_s)``       ``qbar S/(m v_s)`` for c0, c1 and
                                                           ``qbar S/(m M v_s)`` for c5 (as
                                                           2.30, 2.31, 2.35 define them)
4.55                fit of ``t0 sin a - l0``               fit of ``t0 sin a + l0`` (c5 above;
                                                           the printed form has p6 < 0)
4.58 (z1)           ``- c2 de_z - c3 de_z^2``              ``+ c2 de_z + c3 de_z^2``: moved
                                                           from the corrected ``M_dot``
4.59 (z2)           ``+ M c6 de_z``                        ``- M c6 de_z``: moved from the
                                                           corrected ``gamma_dot``
4.74/4.75 (Q_r)     ``- c6 de_psi`` in ``Q_r``             ``+ c6 de_psi``: ``Q_r`` is
                                                           ``gamma_dot(a, phi, de_psi)
                                                           - K3 (a - a_r)``
==================  =====================================  =====================================

The tests (tests/hsv_components/test_imc.py) show for each row that the printed form breaks
the identity it is meant to produce and that the corrected form satisfies it.

The circular dependency (Eq. 4.58/4.59 need ``de_zeta``, 4.79 needs ``alpha_r`` and ``phi``)
-------------------------------------------------------------------------------------------
It is resolved as a scalar root ``g(d) = de_zeta(alpha_r(d), phi(d)) - d = 0`` in
``d = de_zeta``: secant iterations started from the previous call's ``de_zeta``
(warm start; the first call starts from the moment balance at the current alpha), the second
point being a Newton step with the previous call's secant slope (a fixed-point step on the
first call).  The map ``d -> de_zeta`` is a contraction but not a strong one: its slope is
about ``(c8'/c10) (M c6 / den_4.70)`` ~ -0.5 on the fitted CDM (the elevator lift in z2 moves
alpha_r, which moves the balancing elevator), so a plain fixed-point iteration would need ~45
steps to 1e-13; the secant needs 3 evaluations per call along a trajectory (1--6 cold).
Convergence: ``|g| <= tol`` (default 1e-13 rad).  If the secant fails
(stagnation or ``max_iterations``) an expanding bracket around the best point and Illinois
regula falsi take over; if that fails too, the best point is returned with
:attr:`ImcFlag.FIXED_POINT_NOT_CONVERGED`.  The residual of 4.79 and the number of
evaluations of ``g`` are outputs (:attr:`ImcOutput.residual_4_79`, :attr:`ImcOutput.iterations`).

Beyond the thesis (all documented, all switchable)
--------------------------------------------------
* **Saturation-aware step 1** (``saturation_aware=True``): when the ``phi`` of 4.71 (or of the
  exact solution) lies outside the admissible range (``phi_limits``, narrowed by the moment
  cap), ``phi`` is clipped and the ``M_dot`` equation is dropped; ``alpha_r`` then comes from
  the ``gamma_dot`` equation with the clipped ``phi``: with the fits and small angles the
  quadratic ``k p4 phi a^2 + k (p6 + p5 phi) a - z2 = 0`` (root nearest ``z2/(k (p6 + p5 phi))``),
  exactly ``k N0(a) + k t1(a) phi sin a - z2' = 0`` (Newton).  The switch is continuous at the
  bound.  The check on the published model found the literal 4.70/4.71 to ask for ``phi`` ~ 100
  on a Mach step; its fixed point then has no solution.
* **Throttle moment cap** (``moment_cap_deg``, ``None`` = off): ``phi`` is limited so that the
  elevator that balances the moment at the *current* alpha, ``-(c8(a) + c9(a) phi)/c10``, stays
  ``moment_cap_deg`` inside the elevator limits.  With ``saturation_aware`` it narrows the
  step-1 range; without it, it clips the ``phi`` of 4.71 afterwards (``alpha_r`` is then not
  recomputed).  When no phi in the range keeps the balancing elevator inside the margin (the
  current alpha alone needs more), phi is pinned at the range end nearest to feasibility and
  :attr:`ImcFlag.MOMENT_CAP_INFEASIBLE` is set.  How often the cap acts depends on the thrust
  moment arm ``z_T`` of the CDM (a fitted quantity: |z_T| < 1 m on the fitted CDM, 8.36 ft on
  the published Parker model, where the independent check needed the cap to avoid elevator
  saturation).
* **eta correction of the fits** (``eta_correction=True``, variant ``"thesis"``): the driver
  functions are affine in the modal coordinates, so the fits made at ``fits.eta_m`` are shifted
  by the exact eta terms, consistently with the small-angle steps: ``s3 += (C_T^eta - C_D^eta)
  d_eta``, ``p6 += C_T^eta d_eta``, ``p7 += C_L^eta d_eta`` with ``d_eta = eta - fits.eta_m``.
* **alpha_r clamp** to ``alpha_ref_limits_rad`` (default the Table 2.2 envelope, -5..10 deg),
  flagged.
* Singular cases are guarded and flagged, never NaN (:class:`ImcFlag`): the 4.70 denominator
  (and its exact analogue dF/d alpha_r) -> 0, the thrust effectiveness of 4.71 -> 0, c10 -> 0
  (no elevator moment authority), no real root for alpha_r, alpha_r -> 0 (where the printed
  gamma-row forms 4.49/4.57 -- like 4.29/4.31 of the zero dynamics -- divide by sin alpha_r; this
  law never divides by sin alpha or sin alpha_r), commands beyond the limits, a fixed point not
  found.  The zero-dynamics law of Section 4.2 itself (4.23--4.31) is not part of the controller.

Commands are *not* clipped silently: ``elevator_cmd_rad`` and ``fuel_air_ratio_cmd`` are the law's
values (with saturation-aware step 1 the law's ``phi`` is the clipped one, by design, flagged);
the flags say when they exceed the actuator limits, and the actuator-feasible (clipped) pair is
returned alongside in ``elevator_cmd_clipped_rad`` / ``fuel_air_ratio_cmd_clipped``.

Hot path: scalar code with :mod:`math` on three flat vectors (the constants, the per-call
point, the warm start; :func:`law_prepare`, :func:`law_evaluate_at`), one source with two
bindings (:mod:`hsv_components.jit`): plain Python on lists, and the same functions compiled by
numba on arrays (:func:`law_evaluate`, the default path of :meth:`ImcController.evaluate` when
numba is available).  The compiled path returns a flag where the Python path raises (an
altitude outside the atmosphere model); the call is then re-run in Python for the error.  The
two paths agree to the last bit on the recorded trajectories of
``tests/hsv_components/test_imc_compiled.py`` (libm's sin/cos are the same functions).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntFlag
from typing import Any, NamedTuple, Sequence

import numpy as np
from scipy.optimize import minimize_scalar

from ..actuator import ELEVATOR, FUEL_AIR_RATIO
from ..atmosphere import ATMOSPHERE_CODES, parker_exponential_state, us1976_state
from ..cdm import (CdmModel, CdmTrim, cdm_derivatives, coefficient_groups, compact_coefficients,
                   compact_derivatives, trim_cdm)
from ..errors import TrimError
from ..jit import JIT_ENABLED
from ..linear import jacobians, poles
from ..state import N_STATES, STATE_NAMES, StateIndex
from ..thesis import ALPHA_RANGE_RAD, NOMINAL_ALTITUDE_M, NOMINAL_MACH, SCENARIO_MACH_COMMANDS
from ..units import DEG

__all__ = [
    "ImcGains", "TABLE_4_3", "DEFAULT_GAINS", "ImcFlag", "DriverFits", "ImcOutput",
    "ImcController", "fit_driver_functions", "driver_fit_report",
    "trim_at_mach", "scenario_trims", "routh_check", "closed_loop_jacobian",
    "closed_loop_eigenvalues", "OPERATING_ALPHA_RANGE_RAD", "S2_BOUNDS_RAD",
    "ALPHA_REF_LIMITS_RAD", "TABLE_4_2_MACH", "TABLE_4_2_ALTITUDE_M", "SCENARIO_MACHS",
]

_S = StateIndex

# ----------------------------------------------------------------------------------------
# Conditions, ranges, gains
# ----------------------------------------------------------------------------------------
#: Flight condition of thesis Table 4.2 (initial condition of the closed-loop simulation).
TABLE_4_2_MACH: float = NOMINAL_MACH
TABLE_4_2_ALTITUDE_M: float = NOMINAL_ALTITUDE_M
#: Mach commands of the thesis scenario (Fig. 4.6: 8.89 -> 10.5 -> 9.5).  The vehicle holds
#: gamma_r = 0 throughout, so it stays at the Table 4.2 altitude (the check on the published
#: model saw +20 ft / +34 ft of altitude change); their trims are taken at 104,007 ft.
SCENARIO_MACHS: tuple[float, float, float] = SCENARIO_MACH_COMMANDS

#: Operating range of the angle of attack over which the driver functions are fitted [rad]:
#: -1 .. 4 deg.  It contains the CDM trims of the scenario (2.25 deg at M 8.89, 1.89 deg at
#: M 9.5, 1.43 deg at M 10.5, all at 104,007 ft) with about 2 deg of room for the transients.
#: The thesis fits over the whole Table 2.2 envelope (-5 .. 10 deg); the independent check
#: found the sinusoid degenerate there and the fits poor where the vehicle flies.
OPERATING_ALPHA_RANGE_RAD: tuple[float, float] = (-1.0 * DEG, 4.0 * DEG)
#: Bounds of s2 [rad] in the sinusoid fit 4.53.  D0(alpha) is nearly a parabola, for which the
#: least-squares optimum runs to s2 -> inf with s1/s2^2 fixed (degenerate); s2 is bounded above
#: at 1 rad (alpha/s2 <= 0.07 over the range, i.e. the sinusoid is then its parabola) and below
#: at 0.05 rad (one half period over the range at most).
S2_BOUNDS_RAD: tuple[float, float] = (0.05, 1.0)
#: Clamp of alpha_r [rad]: the truth-model envelope of thesis Table 2.2 (-5 .. 10 deg).
ALPHA_REF_LIMITS_RAD: tuple[float, float] = ALPHA_RANGE_RAD


class ImcGains(NamedTuple):
    """Gains of the IMC error dynamics [1/s]: 4.43 (K1, Mach), 4.44 (K2, gamma), 4.72 (K3,
    alpha), 4.76 (K4, Q)."""

    k1: float
    k2: float
    k3: float
    k4: float


#: Thesis Table 4.3.  Linearly UNSTABLE on the fitted CDM at every scenario trim (reduced
#: Routh condition a2 > K2 fails: a2 ~ 3 < 7; see routh_check and the tests).  Kept as a
#: named parameter set for the honest reproduction.
TABLE_4_3 = ImcGains(1.0, 7.0, 1.0, 4.0)
#: Default gains, chosen with margin by the linear stability check at the three scenario trims
#: (M 8.89, 9.5, 10.5 at 104,007 ft; fitted CDM with its bending modes, first-order actuators
#: 20 and 10 rad/s, altitude frozen; :func:`routh_check`, :func:`closed_loop_eigenvalues`).  At
#: the time of writing: reduced Routh a2 - K2 = +2.95 .. +3.00 and the largest closed-loop real
#: part -0.53 .. -0.56 rad/s (the rigid pair, -0.53 +- 1.24j at M 8.89) for either variant,
#: against a target of < -0.2; Table 4.3 gives a2 - K2 = -3.8 .. -3.6 and +0.69 .. +0.72
#: +- 2.77j.  Only K2 changes from Table 4.3 (7 -> 1), as the Routh condition a2 > K2 asks
#: (a2 ~ G + K4 (1 + eps K2 K3 / G) with G ~ 0.08 1/s, eps ~ -0.002); K2 = 2 is stable but
#: with only -0.16 .. -0.20, K2 = 3 is unstable with the actuators.  (1, 1, 2, 4) has more
#: margin (-0.82 .. -0.90) and is a reasonable alternative; the chosen set keeps K1, K3, K4 of
#: the thesis.  The CDM is a fit that may be regenerated: the tests re-check the margin.
DEFAULT_GAINS = ImcGains(1.0, 1.0, 1.0, 4.0)


class ImcFlag(IntFlag):
    """Bits of :attr:`ImcOutput.flags` (an ``int``; ``ImcFlag(out.flags)`` names them)."""

    NONE = 0
    #: step 1 saturation-aware branch active: phi clipped at its upper bound (phi_limits or
    #: the moment cap), the M_dot equation dropped
    PHI_SATURATED_HIGH = 1 << 0
    #: the same at the lower bound
    PHI_SATURATED_LOW = 1 << 1
    #: the moment cap set the active phi bound (narrower than phi_limits)
    MOMENT_CAP_ACTIVE = 1 << 2
    #: no phi in phi_limits keeps the balancing elevator inside the cap; phi pinned at the
    #: actuator bound nearest to feasibility
    MOMENT_CAP_INFEASIBLE = 1 << 3
    #: the denominator of 4.70 (thesis) or dF/d alpha_r (exact) is near zero: alpha_r is
    #: ill-conditioned (floored, never inf/NaN)
    ALPHA_REF_SINGULAR = 1 << 4
    #: step 1 has no real root for alpha_r (negative discriminant of the saturated quadratic,
    #: or no sign change of F/G over the alpha_r limits); the least-residual point is used
    ALPHA_REF_NO_REAL_ROOT = 1 << 5
    #: alpha_r clamped to alpha_ref_limits_rad
    ALPHA_REF_CLAMPED = 1 << 6
    #: the thrust effectiveness k t1(alpha_r) (denominator of 4.71) is near zero (floored)
    THRUST_EFFECTIVENESS_SMALL = 1 << 7
    #: |c10| near zero: the elevator has no moment authority (4.79, 4.80, 4.82 floored)
    C10_SMALL = 1 << 8
    #: the de_zeta root was not found to tol (best point returned)
    FIXED_POINT_NOT_CONVERGED = 1 << 9
    #: the Newton solve of alpha_r (exact variant) needed its bracketing fallback
    NEWTON_FALLBACK = 1 << 10
    #: elevator command above / below the actuator travel (Table 2.1)
    ELEVATOR_ABOVE_LIMIT = 1 << 11
    ELEVATOR_BELOW_LIMIT = 1 << 12
    #: fuel-to-air ratio command above / below the actuator range (only without
    #: saturation-aware step 1)
    FUEL_AIR_RATIO_ABOVE_LIMIT = 1 << 13
    FUEL_AIR_RATIO_BELOW_LIMIT = 1 << 14
    #: |alpha_r| < 1e-6 rad: where the printed gamma-row forms of phi (4.49/4.57, like 4.29/4.31
    #: of the zero dynamics) divide by sin(alpha_r) = 0.  Information only: this law takes phi
    #: from the M row (4.60/4.62, cos alpha_r) and alpha_r from the phi-free combination, so it
    #: stays regular there
    ALPHA_REF_NEAR_ZERO = 1 << 15
    #: beyond the thesis: the engine limit (``phi_upper`` of :meth:`ImcController.evaluate`,
    #: thermal choking) set the active upper phi bound
    ENGINE_LIMIT_ACTIVE = 1 << 16


_F = ImcFlag
_PHI_HIGH = int(_F.PHI_SATURATED_HIGH)
_PHI_LOW = int(_F.PHI_SATURATED_LOW)
_CAP = int(_F.MOMENT_CAP_ACTIVE)
_CAP_INF = int(_F.MOMENT_CAP_INFEASIBLE)
_SING = int(_F.ALPHA_REF_SINGULAR)
_NOROOT = int(_F.ALPHA_REF_NO_REAL_ROOT)
_CLAMP = int(_F.ALPHA_REF_CLAMPED)
_T1 = int(_F.THRUST_EFFECTIVENESS_SMALL)
_C10 = int(_F.C10_SMALL)
_NOCONV = int(_F.FIXED_POINT_NOT_CONVERGED)
_NEWTON_FB = int(_F.NEWTON_FALLBACK)
_DE_HI = int(_F.ELEVATOR_ABOVE_LIMIT)
_DE_LO = int(_F.ELEVATOR_BELOW_LIMIT)
_PHI_HI_LIM = int(_F.FUEL_AIR_RATIO_ABOVE_LIMIT)
_PHI_LO_LIM = int(_F.FUEL_AIR_RATIO_BELOW_LIMIT)
_AR_ZERO = int(_F.ALPHA_REF_NEAR_ZERO)
_ENGINE = int(_F.ENGINE_LIMIT_ACTIVE)

#: relative size of a denominator (of its nominal value) below which it is flagged singular
_SINGULAR_REL = 1e-3
#: relative floor of a denominator (never divide by ~0)
_FLOOR_REL = 1e-12


# ----------------------------------------------------------------------------------------
# Trims
# ----------------------------------------------------------------------------------------
def trim_at_mach(cdm: CdmModel, mach: float, altitude_m: float, gamma_rad: float = 0.0) -> CdmTrim:
    """CDM trim at a Mach number (limits not enforced: the trim may lie outside Table 2.1).

    The CDM is a fit of the truth model and its trims move when it is refitted (one earlier fit
    trimmed the Table 4.2 condition at phi = 1.116, above the actuator range); the stability
    checks analyse the unsaturated law, which has an equilibrium there either way.
    """
    vs = cdm.atmosphere_state(altitude_m)[3]
    return trim_cdm(cdm, mach * vs, altitude_m, gamma_rad, enforce_limits=False)


def scenario_trims(cdm: CdmModel | None = None) -> dict[float, CdmTrim]:
    """CDM trims at the scenario Machs (:data:`SCENARIO_MACHS`) and 104,007 ft, keyed by Mach."""
    cdm = cdm or _default_cdm()
    return {m: trim_at_mach(cdm, m, TABLE_4_2_ALTITUDE_M) for m in SCENARIO_MACHS}


def _default_cdm() -> CdmModel:
    from ..cdm_fit import fitted_cdm_model
    return fitted_cdm_model()


# ----------------------------------------------------------------------------------------
# Driver-function fits (Eq. 4.53--4.55)
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DriverFits:
    """Fits of the coefficient driver functions, thesis Eq. 4.53--4.55 (4.55 corrected).

    ``t0 cos a - d0 ~ s1 cos(a/s2) + s3``, ``t1 ~ p4 a + p5``, ``t0 sin a + l0 ~ p6 a + p7``
    (all dimensionless, alpha in rad, s2 in rad), made over ``alpha_range_rad`` at the modal
    coordinates ``eta_m`` [m].  In the CDM the driver functions depend on alpha and eta only
    (Mach and altitude enter through qbar in the prefactor ``k``).  ``stats`` holds, per fitted
    function (``"d0_driver"``, ``"t1"``, ``"n0_driver"``): ``rms``, ``max_abs`` (errors of the
    fit) and ``range`` (peak-to-peak of the function over the range), plus
    ``"d0_small_angle"``: the error of what 4.62--4.71 actually use for D0(alpha_r), the
    constant ``s1 + s3`` (``cos(a/s2) ~ 1``).
    """

    s1: float
    s2: float
    s3: float
    p4: float
    p5: float
    p6: float
    p7: float
    alpha_range_rad: tuple[float, float]
    eta_m: tuple[float, float, float]
    s2_bounds_rad: tuple[float, float]
    s2_at_bound: bool
    stats: dict = field(default_factory=dict, compare=False)
    #: the printed (uncorrected) 4.55, fit of t0 sin a - l0: (p6, p7), for comparison only
    printed_4_55: tuple[float, float] = (math.nan, math.nan)


def _driver_samples(cdm: CdmModel, alphas: np.ndarray, eta):
    rows = np.array([coefficient_groups(cdm.coefficients, float(a), eta) for a in alphas])
    l0, _, d0, _, _, _, _, t0, t1 = rows.T
    return t0 * np.cos(alphas) - d0, t1, t0 * np.sin(alphas) + l0, t0 * np.sin(alphas) - l0


def _fit_eta(cdm: CdmModel) -> tuple[float, float, float]:
    if not cdm.vehicle.flexible:
        return (0.0, 0.0, 0.0)
    try:
        tr = trim_at_mach(cdm, TABLE_4_2_MACH, TABLE_4_2_ALTITUDE_M)
        return tuple(float(e) for e in tr.eta_m)
    except TrimError:
        return (0.0, 0.0, 0.0)


def fit_driver_functions(cdm: CdmModel | None = None,
                         alpha_range_rad: tuple[float, float] = OPERATING_ALPHA_RANGE_RAD,
                         eta_m: Sequence[float] | None = None,
                         s2_bounds_rad: tuple[float, float] = S2_BOUNDS_RAD,
                         n_points: int = 501) -> DriverFits:
    """Least-squares fits 4.53--4.55 of the CDM driver functions over an alpha range.

    Parameters
    ----------
    cdm : CdmModel, optional
        Default :func:`hsv_components.cdm_fit.fitted_cdm_model`.
    alpha_range_rad : (lo, hi)
        Fit range [rad]; default :data:`OPERATING_ALPHA_RANGE_RAD` (-1 .. 4 deg).
    eta_m : 3 floats, optional
        Modal coordinates at which t0, d0, l0 are evaluated [m].  Default: the static
        deflections of the CDM trim at the Table 4.2 condition (zeros for a rigid CDM).  With
        ``ImcController(eta_correction=True)`` the law shifts the fits by the exact (affine) eta
        terms, so this choice matters only for the uncorrected law.
    s2_bounds_rad : (lo, hi)
        Bounds of s2 (see :data:`S2_BOUNDS_RAD`).
    n_points : int
        Uniform samples over the range.

    Notes
    -----
    4.53 is separable: for fixed ``s2`` the best ``s1, s3`` are linear least squares; ``s2`` is
    found by a bounded scalar minimisation of that residual (variable projection).  4.54 and
    4.55 are straight-line least squares.
    """
    cdm = cdm or _default_cdm()
    lo, hi = float(alpha_range_rad[0]), float(alpha_range_rad[1])
    if not lo < hi:
        raise ValueError(f"alpha_range_rad={alpha_range_rad!r} is not allowed: needs lo < hi")
    b_lo, b_hi = float(s2_bounds_rad[0]), float(s2_bounds_rad[1])
    if not 0.0 < b_lo < b_hi:
        raise ValueError(f"s2_bounds_rad={s2_bounds_rad!r} is not allowed: needs 0 < lo < hi")
    eta = _fit_eta(cdm) if eta_m is None else tuple(float(e) for e in eta_m)
    a = np.linspace(lo, hi, int(n_points))
    d0f, t1f, n0f, n0_printed = _driver_samples(cdm, a, eta)

    def projected(s2: float):
        x = np.column_stack((np.cos(a / s2), np.ones_like(a)))
        sol = np.linalg.lstsq(x, d0f, rcond=None)[0]
        r = x @ sol - d0f
        return float(r @ r), sol

    res = minimize_scalar(lambda s: projected(s)[0], bounds=(b_lo, b_hi), method="bounded",
                          options={"xatol": 1e-12 * b_hi, "maxiter": 500})
    s2 = float(res.x)
    # the bounded search stops just inside a bound; compare with the bounds themselves
    for cand in (b_lo, b_hi):
        if projected(cand)[0] <= projected(s2)[0]:
            s2 = cand
    s1, s3 = (float(v) for v in projected(s2)[1])
    at_bound = (s2 - b_lo) < 1e-6 * b_hi or (b_hi - s2) < 1e-6 * b_hi
    p4, p5 = (float(v) for v in np.polyfit(a, t1f, 1))
    p6, p7 = (float(v) for v in np.polyfit(a, n0f, 1))
    q6, q7 = (float(v) for v in np.polyfit(a, n0_printed, 1))

    def st(err, f):
        return {"rms": float(np.sqrt(np.mean(err * err))), "max_abs": float(np.max(np.abs(err))),
                "range": float(np.ptp(f))}

    stats = {
        "d0_driver": st(s1 * np.cos(a / s2) + s3 - d0f, d0f),
        "t1": st(p4 * a + p5 - t1f, t1f),
        "n0_driver": st(p6 * a + p7 - n0f, n0f),
        "d0_small_angle": st((s1 + s3) - d0f, d0f),
    }
    return DriverFits(s1, s2, s3, p4, p5, p6, p7, (lo, hi), eta, (b_lo, b_hi), bool(at_bound),
                      stats, (q6, q7))


def driver_fit_report(fits: "DriverFits | ImcController") -> dict[str, Any]:
    """The fit constants and their quality as a JSON-able dict (alpha range also in degrees)."""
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
# Output
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ImcOutput:
    """One evaluation of the IMC law (SI).

    Attributes
    ----------
    elevator_cmd_rad : float
        delta_e of Eq. 4.82 (raw: may exceed the elevator travel, then flagged).
    fuel_air_ratio_cmd : float
        phi of step 1 (4.71 or exact; with saturation-aware step 1 already inside the admissible
        range, flagged when clipped; otherwise raw and flagged when outside).
    elevator_cmd_clipped_rad, fuel_air_ratio_cmd_clipped : float
        The same clipped to the actuator limits: the actuator-feasible command, for a plant
        without actuator models.
    alpha_ref_rad : float
        alpha_r of step 1 [rad].
    q_ref_rad_s : float
        Q_r of Eq. 4.75 (corrected) [rad/s].
    delta_e_zeta_rad, delta_e_psi_rad : float
        Interim elevators of Eq. 4.79 and 4.80 [rad].
    fuel_air_ratio_unconstrained : float
        phi of step 1 before the saturation-aware clip (equals ``fuel_air_ratio_cmd`` when no
        clip; with a clip it is the value 4.71 would have given).
    phi_lower_bound, phi_upper_bound : float
        The admissible phi range of step 1 (phi_limits narrowed by the moment cap).
    residual_4_79 : float
        ``de_zeta(alpha_r, phi) - de_zeta`` at the returned point [rad].
    iterations : int
        Evaluations of the fixed-point map (step 1 + 4.79).
    flags : int
        Bit field of :class:`ImcFlag`.
    """

    elevator_cmd_rad: float
    fuel_air_ratio_cmd: float
    elevator_cmd_clipped_rad: float
    fuel_air_ratio_cmd_clipped: float
    alpha_ref_rad: float
    q_ref_rad_s: float
    delta_e_zeta_rad: float
    delta_e_psi_rad: float
    fuel_air_ratio_unconstrained: float
    phi_lower_bound: float
    phi_upper_bound: float
    residual_4_79: float
    iterations: int
    flags: int

    @property
    def flag_set(self) -> ImcFlag:
        """The flags as an :class:`ImcFlag` (names)."""
        return ImcFlag(self.flags)

    def has(self, flag: ImcFlag) -> bool:
        """Whether every bit of ``flag`` is set."""
        f = int(flag)
        return (self.flags & f) == f


_new = object.__new__
_setattr = object.__setattr__


def _make_output(de, phi, de_c, phi_c, ar, qr, dz, dpsi, phi_u, lo, hi, res, n, flags) -> ImcOutput:
    """Fast constructor of the frozen :class:`ImcOutput` (one dict instead of 14 frozen
    ``__setattr__`` calls: about 1.2 us less per controller call); same object as
    ``ImcOutput(...)``."""
    o = _new(ImcOutput)
    _setattr(o, "__dict__", {
        "elevator_cmd_rad": de, "fuel_air_ratio_cmd": phi, "elevator_cmd_clipped_rad": de_c,
        "fuel_air_ratio_cmd_clipped": phi_c, "alpha_ref_rad": ar, "q_ref_rad_s": qr,
        "delta_e_zeta_rad": dz, "delta_e_psi_rad": dpsi, "fuel_air_ratio_unconstrained": phi_u,
        "phi_lower_bound": lo, "phi_upper_bound": hi, "residual_4_79": res, "iterations": n,
        "flags": flags})
    return o


# ----------------------------------------------------------------------------------------
# Controller
# ----------------------------------------------------------------------------------------
_VARIANTS = ("thesis", "exact")


class ImcController:
    """The IMC law of thesis Section 4.3 on a CDM (see the module docstring).

    Parameters
    ----------
    cdm : CdmModel, optional
        Design model; default :func:`hsv_components.cdm_fit.fitted_cdm_model`.
    gains : ImcGains or 4 floats
        (K1, K2, K3, K4) [1/s], all > 0.  Default :data:`DEFAULT_GAINS`; the thesis's
        :data:`TABLE_4_3` is unstable on the fitted CDM.
    variant : {"thesis", "exact"}
        ``"thesis"``: fits + small-angle closed forms 4.62--4.71; ``"exact"``: 4.45/4.46 with the
        true CDM driver functions (Newton in alpha_r).
    saturation_aware : bool
        Saturation-aware step 1 (beyond the thesis).
    moment_cap_deg : float or None
        Elevator margin [deg] of the throttle moment cap (beyond the thesis); None: off.
    fits : DriverFits, optional
        Default :func:`fit_driver_functions` (``cdm``, operating range).
    phi_limits : (lo, hi)
        Admissible fuel-to-air ratio of step 1; default the actuator range of Table 2.1.
    elevator_limits_rad : (lo, hi)
        Elevator travel (Table 2.1), for the moment cap, the flags and the clipped outputs.
    alpha_ref_limits_rad : (lo, hi)
        Clamp of alpha_r (default the Table 2.2 envelope).
    eta_correction : bool
        Shift the fits by the exact eta terms (variant "thesis"; beyond the thesis).
    tol : float
        Tolerance on |residual of 4.79| [rad] (default 1e-13).
    max_iterations : int
        Secant evaluations before the bracketing fallback.
    jit : bool, optional
        Run :meth:`evaluate` compiled (numba, :mod:`hsv_components.jit`; the same functions as
        the plain-Python path, :func:`law_evaluate_at`).  Default: when numba is available
        (:data:`hsv_components.jit.JIT_ENABLED`); True without numba raises ValueError.
        :meth:`evaluate_at` always runs in Python.
    direct_solve : bool
        Exact variant: solve step 1 and 4.79 as one system first (:func:`_solve_exact_direct`,
        default); False runs the secant iteration of the thesis's algorithm at every call (for
        comparison; the results agree to rounding).

    Warm start
    ----------
    The controller keeps the previous ``de_zeta`` and ``alpha_r`` as starting points;
    :meth:`get_state` / :meth:`set_state` save and restore them (an FMU's get/setFMUstate),
    :meth:`reset` forgets them.  The result does not depend on the warm start beyond ``tol``.
    """

    def __init__(self, cdm: CdmModel | None = None, gains: Sequence[float] = DEFAULT_GAINS,
                 variant: str = "thesis", saturation_aware: bool = True,
                 moment_cap_deg: float | None = 1.0, *, fits: DriverFits | None = None,
                 phi_limits: tuple[float, float] = (FUEL_AIR_RATIO.position_min,
                                                    FUEL_AIR_RATIO.position_max),
                 elevator_limits_rad: tuple[float, float] = (ELEVATOR.position_min,
                                                             ELEVATOR.position_max),
                 alpha_ref_limits_rad: tuple[float, float] = ALPHA_REF_LIMITS_RAD,
                 eta_correction: bool = True, tol: float = 1e-13, max_iterations: int = 30,
                 jit: bool | None = None, direct_solve: bool = True):
        self.cdm = cdm if cdm is not None else _default_cdm()
        if not isinstance(self.cdm, CdmModel):
            raise ValueError(f"cdm={cdm!r} is not allowed: must be a CdmModel")
        g = tuple(float(k) for k in gains)
        if len(g) != 4 or not all(k > 0.0 and math.isfinite(k) for k in g):
            raise ValueError(f"gains={gains!r} is not allowed: need 4 finite gains > 0 (K1..K4)")
        self.gains = ImcGains(*g)
        if variant not in _VARIANTS:
            raise ValueError(f"variant={variant!r} is not allowed: choose one of {_VARIANTS}")
        self.variant = variant
        self.saturation_aware = bool(saturation_aware)
        if moment_cap_deg is not None:
            moment_cap_deg = float(moment_cap_deg)
            if not (moment_cap_deg >= 0.0 and math.isfinite(moment_cap_deg)):
                raise ValueError(f"moment_cap_deg={moment_cap_deg!r} is not allowed: must be >= 0 "
                                 f"or None (off)")
        self.moment_cap_deg = moment_cap_deg
        self.fits = fits if fits is not None else fit_driver_functions(self.cdm)
        for name, lim in (("phi_limits", phi_limits), ("elevator_limits_rad", elevator_limits_rad),
                          ("alpha_ref_limits_rad", alpha_ref_limits_rad)):
            if not (len(lim) == 2 and float(lim[0]) < float(lim[1])):
                raise ValueError(f"{name}={lim!r} is not allowed: needs (lo, hi) with lo < hi")
        self.phi_limits = (float(phi_limits[0]), float(phi_limits[1]))
        self.elevator_limits_rad = (float(elevator_limits_rad[0]), float(elevator_limits_rad[1]))
        self.alpha_ref_limits_rad = (float(alpha_ref_limits_rad[0]), float(alpha_ref_limits_rad[1]))
        if moment_cap_deg is not None and 2.0 * moment_cap_deg * DEG >= (
                self.elevator_limits_rad[1] - self.elevator_limits_rad[0]):
            raise ValueError(f"moment_cap_deg={moment_cap_deg!r} leaves no elevator range")
        self.eta_correction = bool(eta_correction)
        if not (tol > 0.0):
            raise ValueError(f"tol={tol!r} is not allowed: must be > 0")
        self.tol = float(tol)
        self.max_iterations = max(3, int(max_iterations))
        if jit and not JIT_ENABLED:
            raise ValueError("ImcController(jit=True): numba is not available (or HSV_COSIM_JIT=0)")
        self.jit = JIT_ENABLED if jit is None else bool(jit)
        self.direct_solve = bool(direct_solve)
        self._setup()
        self.reset()

    # -- construction helpers -------------------------------------------------------------
    def _setup(self) -> None:
        veh = self.cdm.vehicle
        c = self.cdm.coefficients
        f = self.fits
        self._flex = bool(veh.flexible)
        r_e = veh.earth_radius_m
        cap = self.moment_cap_deg
        k = [veh.reference_area_m2_m / veh.mass_kg_m,
             veh.reference_area_m2_m / veh.pitch_inertia_kg_m2_m,
             veh.mean_chord_m, veh.gravity_m_s2, 0.0 if r_e is None else r_e,
             c.cd_de, c.cd_de2, c.cl_de, c.cm_de, c.z_t_m,
             c.ct_0, c.ct_alpha, c.ct_alpha2, c.ct_alpha3,
             c.ct_phi, c.ct_alpha_phi, c.ct_alpha2_phi, c.ct_alpha3_phi,
             c.cm_0, c.cm_alpha, c.cm_alpha2, c.cl_0, c.cl_alpha,
             c.cd_0, c.cd_alpha, c.cd_alpha2]
        k += [*c.ct_eta, *c.cd_eta, *c.cl_eta, *c.cm_eta]
        k += [f.s1, f.s3, f.p4, f.p5, f.p6, f.p7, *f.eta_m]
        k += [*self.gains, *self.phi_limits, *self.elevator_limits_rad, *self.alpha_ref_limits_rad]
        k += [0.0 if cap is None else 1.0, 0.0 if cap is None else cap * DEG,
              1.0 if self.variant == "exact" else 0.0, float(self.saturation_aware),
              float(self.eta_correction), float(self._flex), self.tol, float(self.max_iterations),
              float(ATMOSPHERE_CODES[veh.atmosphere]), 0.0 if r_e is None else 1.0,
              1.0 if self.direct_solve else 0.0]
        assert len(k) == _N_K
        #: the law's constants (indices _K_*): a list for the plain-Python path ...
        self._k = [float(v) for v in k]
        kern = _law_kernels() if self.jit else {}
        self._kern = kern.get("law_evaluate")
        #: ... and an array for the compiled one
        self._ka = np.array(self._k) if self._kern is not None else None
        self._kout = np.empty(_N_OUT) if self._kern is not None else None
        self._w = np.zeros(_N_W) if self._kern is not None else [0.0] * _N_W

    @property
    def jit_active(self) -> bool:
        """Whether :meth:`evaluate` runs the compiled law (numba; see :mod:`hsv_components.jit`)."""
        return self._kern is not None

    def replace(self, **changes: Any) -> "ImcController":
        """A new controller with some constructor arguments changed (cold warm-start)."""
        kw: dict[str, Any] = dict(cdm=self.cdm, gains=self.gains, variant=self.variant,
                                  saturation_aware=self.saturation_aware,
                                  moment_cap_deg=self.moment_cap_deg, fits=self.fits,
                                  phi_limits=self.phi_limits,
                                  elevator_limits_rad=self.elevator_limits_rad,
                                  alpha_ref_limits_rad=self.alpha_ref_limits_rad,
                                  eta_correction=self.eta_correction, tol=self.tol,
                                  max_iterations=self.max_iterations, jit=self.jit,
                                  direct_solve=self.direct_solve)
        unknown = sorted(set(changes) - set(kw))
        if unknown:
            raise ValueError(f"unknown ImcController arguments {unknown}; allowed: {sorted(kw)}")
        kw.update(changes)
        return ImcController(**kw)

    # -- warm-start state -------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the warm start (the next call starts cold)."""
        w = self._w
        w[_W_WARM] = 0.0
        w[_W_DZ] = 0.0  # de_zeta root of the last call [rad]
        w[_W_SLOPE] = -1.0  # last secant slope of g(d) = de_zeta(d) - d [-]
        w[_W_AR] = 0.0  # alpha_r of the last call [rad]
        w[_W_ARF] = 0.0  # exact variant: last root of F (both rows, unconstrained) [rad]

    _STATE_KEYS = ("warm", "delta_e_zeta_rad", "secant_slope", "alpha_ref_rad",
                   "alpha_ref_unconstrained_rad")

    def get_state(self) -> dict[str, Any]:
        """The warm-start state as a JSON-able dict (keys ``warm``, ``delta_e_zeta_rad``,
        ``secant_slope``, ``alpha_ref_rad``, ``alpha_ref_unconstrained_rad``)."""
        w = self._w
        return {"warm": bool(w[_W_WARM] != 0.0), "delta_e_zeta_rad": float(w[_W_DZ]),
                "secant_slope": float(w[_W_SLOPE]), "alpha_ref_rad": float(w[_W_AR]),
                "alpha_ref_unconstrained_rad": float(w[_W_ARF])}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`get_state`."""
        missing = [k for k in self._STATE_KEYS if k not in state]
        if missing:
            raise ValueError(f"state lacks {missing}; expected the keys {list(self._STATE_KEYS)}")
        vals = [float(state[k]) for k in self._STATE_KEYS[1:]]
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"state={state!r} is not allowed: values must be finite")
        if not -10.0 < vals[1] < -0.1:
            raise ValueError(f"state secant_slope={vals[1]!r} is not allowed: must lie in "
                             f"(-10, -0.1)")
        w = self._w
        w[_W_WARM] = 1.0 if bool(state["warm"]) else 0.0
        w[_W_DZ], w[_W_SLOPE], w[_W_AR], w[_W_ARF] = vals

    # -- the law ----------------------------------------------------------------------------
    def prepare(self, mach: float, gamma: float, alpha: float, altitude_m: float,
                eta: Sequence[float] | None) -> list:
        """The CDM coefficients at a measured state (step 0 of :meth:`evaluate`): a point
        (a list indexed by the ``_P_*`` constants, :func:`law_prepare`).

        One point serves the law (:meth:`evaluate_at`) and the design model's rates
        (:meth:`rates`, used by the disturbance observer), so the coefficients are computed once
        per controller call.  ``mach`` must be > 0 and every input finite (checked by
        :meth:`evaluate`).
        """
        p = [0.0] * _N_P
        if eta is None:
            law_prepare(self._k, p, mach, gamma, alpha, altitude_m, 0.0, 0.0, 0.0)
        else:
            law_prepare(self._k, p, mach, gamma, alpha, altitude_m, eta[0], eta[1], eta[2])
        return p

    @staticmethod
    def rates(p, elevator_rad: float, phi: float) -> tuple[float, float, float]:
        """The design model's ``(M_dot, gamma_dot, Q_dot)`` at a prepared state and inputs
        (:func:`law_rates`)."""
        return law_rates(p, elevator_rad, phi)

    def evaluate(self, mach: float, gamma: float, alpha: float, q: float, altitude_m: float,
                 eta: Sequence[float] | None, mach_ref: float, gamma_ref: float,
                 phi_measured: float | None = None, *,
                 disturbance: Sequence[float] | None = None,
                 phi_upper: float | None = None) -> ImcOutput:
        """Evaluate the IMC law.

        Parameters
        ----------
        mach : float
            Mach number V / v_s(h) [-], > 0.
        gamma : float
            Flight-path angle theta - alpha [rad].
        alpha : float
            Angle of attack [rad].
        q : float
            Pitch rate [rad/s].
        altitude_m : float
            Altitude [m] (gives qbar and v_s; inside the atmosphere model's range).
        eta : 3 floats or None
            Modal coordinates [m] (None: zeros; ignored for a rigid CDM).
        mach_ref, gamma_ref : float
            Reference commands M_r [-] and gamma_r [rad] (inputs of every call).
        phi_measured : float, optional
            The actual fuel-to-air ratio (actuator output), used in steps 2 and 3 (4.75, 4.80,
            4.82) so that Q_dot = -K4 (Q - Q_r) holds with the real phi.  None: the step-1 phi.
        disturbance : 3 floats, optional
            Beyond the thesis: the estimated model mismatch ``(d_M [1/s], d_gamma [rad/s],
            d_Q [rad/s^2])`` added to the design model's M_dot, gamma_dot and Q_dot in every
            inversion (4.43/4.44 in step 1, 4.73/4.75 in step 2, 4.76--4.82 in step 3), so that
            the imposed error dynamics hold on the plant rather than on the CDM
            (:mod:`hsv_components.controller.observer`).  None: zeros (the thesis's law).
        phi_upper : float, optional
            Beyond the thesis: a further upper bound of step 1's phi range (an engine limit,
            :mod:`hsv_components.engine_limits`); flagged :attr:`ImcFlag.ENGINE_LIMIT_ACTIVE`
            when it binds.

        Returns
        -------
        ImcOutput

        Raises
        ------
        ValueError
            For a non-finite input or mach <= 0.
        OutOfDomainError
            From the atmosphere model for an altitude outside its range.
        """
        if disturbance is None:
            dmach = dgam = dq = 0.0
        else:
            dmach, dgam, dq = disturbance[0], disturbance[1], disturbance[2]
        e = (0.0, 0.0, 0.0) if eta is None else eta
        chk = (mach + gamma + alpha + q + altitude_m + mach_ref + gamma_ref + e[0] + e[1] + e[2]
               + dmach + dgam + dq)
        if chk - chk != 0.0 or not mach > 0.0 or (
                phi_measured is not None and phi_measured - phi_measured != 0.0) or (
                phi_upper is not None and phi_upper - phi_upper != 0.0):
            self._bad_input(mach, gamma, alpha, q, altitude_m, e, mach_ref, gamma_ref,
                            phi_measured, (dmach, dgam, dq), phi_upper)
        kern = self._kern
        if kern is not None:
            try:
                status = kern(self._ka, self._w, self._kout, mach, gamma, alpha, q, altitude_m,
                              e[0], e[1], e[2], mach_ref, gamma_ref,
                              math.nan if phi_measured is None else phi_measured, dmach, dgam, dq,
                              math.inf if phi_upper is None else phi_upper)
            except (ArithmeticError, ValueError):  # a domain error: the details from Python
                status = 1
            if status == 0:
                return _output_of(self._kout.tolist())
            # re-run in plain Python: raises the rich error (the kernel left the state as it was)
        p = self.prepare(mach, gamma, alpha, altitude_m, eta)
        return self.evaluate_at(p, q, mach_ref, gamma_ref, phi_measured, dmach, dgam, dq,
                                phi_upper)

    def evaluate_at(self, p, q: float, mach_ref: float, gamma_ref: float,
                    phi_measured: float | None = None, d_mach: float = 0.0,
                    d_gamma: float = 0.0, d_q: float = 0.0,
                    phi_upper: float | None = None, gamma_rate_ff: float = 0.0) -> ImcOutput:
        """The law at a prepared state (:meth:`prepare`); inputs as :meth:`evaluate` (not
        checked again), in plain Python (:func:`law_evaluate_at`).  ``gamma_rate_ff``
        [rad/s]: a feed-forward of the flight-path reference's rate (step 1 imposes
        ``gamma_dot = gamma_rate_ff - K2 (gamma - gamma_r)``; beyond the thesis, for a shaped
        reference; a Mach feed-forward is ``-d_mach``)."""
        out = [0.0] * _N_OUT
        w = self._w
        wl = w if type(w) is list else [float(v) for v in w]
        law_evaluate_at(self._k, p, wl, q, mach_ref, gamma_ref,
                        math.nan if phi_measured is None else phi_measured, d_mach, d_gamma, d_q,
                        math.inf if phi_upper is None else phi_upper, gamma_rate_ff, out)
        if wl is not w:
            w[:] = wl
        return _output_of(out)

    # -- errors ----------------------------------------------------------------------------
    @staticmethod
    def _bad_input(mach, gamma, alpha, q, altitude_m, eta, mach_ref, gamma_ref, phi_measured,
                   disturbance=(0.0, 0.0, 0.0), phi_upper=None):
        named = dict(mach=mach, gamma=gamma, alpha=alpha, q=q, altitude_m=altitude_m,
                     eta1=eta[0], eta2=eta[1], eta3=eta[2], mach_ref=mach_ref, gamma_ref=gamma_ref,
                     phi_measured=phi_measured, d_mach=disturbance[0], d_gamma=disturbance[1],
                     d_q=disturbance[2], phi_upper=phi_upper)
        bad = [f"{n}={v!r}" for n, v in named.items()
               if v is not None and not math.isfinite(v)]
        if not mach > 0.0:
            bad.append(f"mach={mach!r} (must be > 0)")
        raise ValueError("ImcController.evaluate: inputs not allowed: " + ", ".join(bad)
                         + " (every input must be finite)")


# ----------------------------------------------------------------------------------------
# The law's numerical core: one source, two bindings (plain Python and numba)
# ----------------------------------------------------------------------------------------
# Scalar functions on three flat vectors, written in the subset numba compiles
# (hsv_components.jit): the constants ``c`` (indices _K_*, built by ImcController._setup),
# the per-call point ``p`` (_P_*: the CDM coefficients at the measured state and the
# constants of step 1) and the warm start ``w`` (_W_*).  In plain Python they are lists; the
# compiled law (:func:`law_evaluate`) gets arrays.  No NaN is produced on purpose: the Python
# path raises where the state is outside the models (the atmosphere), the compiled path then
# returns NaN, the caller sees it and re-runs the call in Python for the error.

# constants c: the CDM (0..25, as the expressions below index them), its eta terms, the fits
(_K_SM, _K_SI, _K_CBAR, _K_GRAV, _K_RE, _K_CD_DE, _K_CD_DE2, _K_CL_DE, _K_CM_DE, _K_ZT,
 _K_CT0, _K_CTA, _K_CTA2, _K_CTA3, _K_CTP, _K_CTAP, _K_CTA2P, _K_CTA3P,
 _K_CM0, _K_CMA, _K_CMA2, _K_CL0, _K_CLA, _K_CD0, _K_CDA, _K_CDA2) = range(26)
_K_TE, _K_DE, _K_LE, _K_ME = 26, 29, 32, 35  # C_T^eta, C_D^eta, C_L^eta, C_M^eta (3 each)
_K_S1, _K_S3, _K_P4, _K_P5, _K_P6, _K_P7, _K_FIT_ETA = 38, 39, 40, 41, 42, 43, 44  # eta: 3
_K_GAIN = 47  # K1..K4
_K_PHI_LO, _K_PHI_HI, _K_DE_LO, _K_DE_HI, _K_AR_LO, _K_AR_HI = 51, 52, 53, 54, 55, 56
(_K_HAS_CAP, _K_CAP, _K_EXACT, _K_SAT, _K_ETAC, _K_FLEX, _K_TOL, _K_MAXIT, _K_ATM, _K_CURV,
 _K_DIRECT) = range(57, 68)
_N_K = 68
# the point p
(_P_MACH, _P_GAMMA, _P_ALPHA, _P_K, _P_V, _P_SG, _P_CG, _P_C2, _P_C3, _P_C4, _P_C6, _P_C7,
 _P_KZT, _P_C10, _P_INV, _P_E1, _P_E2, _P_E3, _P_CT0E, _P_CD0E, _P_CL0E, _P_Q0, _P_Q1, _P_Q2,
 _P_Q3, _P_T0A, _P_T1A, _P_D0A, _P_L0A, _P_C8A, _P_C9A, _P_FLAGS, _P_LO, _P_HI, _P_CAP_LO,
 _P_CAP_HI, _P_ENGINE_HI, _P_BASE1, _P_BASE2, _P_MC6, _P_DQ, _P_KS1, _P_KP4, _P_KP5, _P_KP6,
 _P_DEN_SMALL, _P_DEN_FLOOR, _P_T1_SMALL, _P_T1_FLOOR, _P_FP_SMALL) = range(50)
_N_P = 50
#: index of the velocity [m/s] in a point (the limit-aware law's governor needs it)
P_VELOCITY = _P_V
# the warm start w
_W_WARM, _W_DZ, _W_SLOPE, _W_AR, _W_ARF = range(5)
_N_W = 5
#: length of the law's output vector (the fields of ImcOutput in order)
_N_OUT = 14


def _output_of(o) -> ImcOutput:
    """The :class:`ImcOutput` of an output vector (floats; iterations and flags as floats)."""
    return _make_output(o[0], o[1], o[2], o[3], o[4], o[5], o[6], o[7], o[8], o[9], o[10], o[11],
                        int(o[12]), int(o[13]))


def law_prepare(c, p, mach, gamma, alpha, altitude_m, e1, e2, e3):
    """Fill the point ``p`` at a measured state (the CDM coefficients; step 0)."""
    if c[_K_FLEX] == 0.0:
        e1 = e2 = e3 = 0.0
    if c[_K_ATM] == 0.0:
        atm = us1976_state(altitude_m)
    else:
        atm = parker_exponential_state(altitude_m)
    rho, vs = atm[2], atm[3]
    v = mach * vs
    qbar = 0.5 * rho * v * v
    k = qbar * c[_K_SM] / vs  # qbar S / (m v_s) [1/s]
    kq = qbar * c[_K_SI]  # qbar S / I_yy
    p[_P_MACH] = mach
    p[_P_GAMMA] = gamma
    p[_P_ALPHA] = alpha
    p[_P_K] = k
    p[_P_V] = v
    p[_P_SG] = math.sin(gamma)
    p[_P_CG] = math.cos(gamma)
    p[_P_C2] = k * c[_K_CD_DE]
    p[_P_C3] = k * c[_K_CD_DE2]
    p[_P_C4] = c[_K_GRAV] / vs
    p[_P_C6] = k * c[_K_CL_DE] / mach
    p[_P_C7] = 0.0 if c[_K_CURV] == 0.0 else vs / (c[_K_RE] + altitude_m)
    kzt = kq * c[_K_ZT]
    p[_P_KZT] = kzt
    kcb = kq * c[_K_CBAR]
    c10 = kcb * c[_K_CM_DE]
    flags = 0
    c10_mag = abs(c10)
    if c10_mag < 1e-6 * kcb or c10_mag == 0.0:  # |C_M^de| < 1e-6: no elevator authority
        flags |= _C10
        floor = max(_FLOOR_REL * kcb, 1e-300)
        if c10_mag < floor:
            c10 = -floor if c10 <= 0.0 else floor
    p[_P_C10] = c10
    p[_P_INV] = -1.0 / c10  # de = (c8 + c9 phi) * inv balances the moment
    if c[_K_FLEX] != 0.0:
        dt = c[_K_TE] * e1 + c[_K_TE + 1] * e2 + c[_K_TE + 2] * e3
        dd = c[_K_DE] * e1 + c[_K_DE + 1] * e2 + c[_K_DE + 2] * e3
        dl = c[_K_LE] * e1 + c[_K_LE + 1] * e2 + c[_K_LE + 2] * e3
        dm = c[_K_ME] * e1 + c[_K_ME + 1] * e2 + c[_K_ME + 2] * e3
    else:
        dt = dd = dl = dm = 0.0
    p[_P_E1] = e1
    p[_P_E2] = e2
    p[_P_E3] = e3
    ct0e = c[_K_CT0] + dt
    cd0e = c[_K_CD0] + dd
    cl0e = c[_K_CL0] + dl
    p[_P_CT0E] = ct0e
    p[_P_CD0E] = cd0e
    p[_P_CL0E] = cl0e
    cta, cta2, cta3 = c[_K_CTA], c[_K_CTA2], c[_K_CTA3]
    # c8(a) = kq (z_T t0(a) + cbar m0(a)) = q0 + q1 a + q2 a^2 + q3 a^3   (2.38)
    q0 = kzt * ct0e + kcb * (c[_K_CM0] + dm)
    q1 = kzt * cta + kcb * c[_K_CMA]
    q2 = kzt * cta2 + kcb * c[_K_CMA2]
    q3 = kzt * cta3
    p[_P_Q0] = q0
    p[_P_Q1] = q1
    p[_P_Q2] = q2
    p[_P_Q3] = q3
    # driver functions at the current alpha: t0, t1 (thrust), d0 (drag), l0 (lift)
    a = alpha
    p[_P_T0A] = ct0e + a * (cta + a * (cta2 + a * cta3))
    t1a = c[_K_CTP] + a * (c[_K_CTAP] + a * (c[_K_CTA2P] + a * c[_K_CTA3P]))
    p[_P_T1A] = t1a
    p[_P_D0A] = cd0e + a * (c[_K_CDA] + a * c[_K_CDA2])
    p[_P_L0A] = cl0e + c[_K_CLA] * a
    p[_P_C8A] = q0 + a * (q1 + a * (q2 + a * q3))
    p[_P_C9A] = kzt * t1a  # c9(a) = kq z_T t1(a)   (2.39)
    p[_P_FLAGS] = float(flags)


def law_rates(p, elevator_rad, phi):
    """The design model's ``(M_dot, gamma_dot, Q_dot)`` at a prepared point and inputs.

    The sign-corrected compact form (:func:`hsv_components.cdm.compact_derivatives`, which
    it equals to rounding)::

        M_dot     = k D0(a) + k t1(a) phi cos a - c2 de - c3 de^2 - c4 sin g
        gamma_dot = (k/M) (N0(a) + t1(a) phi sin a) + c6 de - (c4/M) cos g + c7 M cos g
        Q_dot     = c8(a) + c9(a) phi + c10 de
    """
    a = p[_P_ALPHA]
    sa, ca = math.sin(a), math.cos(a)
    k, m, de = p[_P_K], p[_P_MACH], elevator_rad
    t0a, t1a = p[_P_T0A], p[_P_T1A]
    mdot = (k * (t0a * ca - p[_P_D0A] + t1a * phi * ca) - de * (p[_P_C2] + p[_P_C3] * de)
            - p[_P_C4] * p[_P_SG])
    gdot = (k * (t0a * sa + p[_P_L0A] + t1a * phi * sa) / m + p[_P_C6] * de
            + (p[_P_C7] * m - p[_P_C4] / m) * p[_P_CG])
    return mdot, gdot, p[_P_C8A] + p[_P_C9A] * phi + p[_P_C10] * de


def law_evaluate_at(c, p, w, q, mach_ref, gamma_ref, phi_measured, d_mach, d_gamma, d_q,
                    phi_upper, gamma_rate_ff, out):
    """The law at a prepared point into ``out`` (the fields of :class:`ImcOutput`).

    ``phi_measured`` NaN: none (the step-1 phi in steps 2 and 3); ``phi_upper`` inf: no engine
    limit.  Updates the warm start ``w``."""
    _phi_range(c, p, phi_upper)
    _step1_bases(c, p, mach_ref, gamma_ref, d_mach, d_gamma - gamma_rate_ff, d_q)
    if c[_K_EXACT] != 0.0 and c[_K_DIRECT] != 0.0:
        r = _solve_exact_direct(c, p, w)
    else:
        r = (False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0)
    if r[0]:
        dz, res, ar, phi, phi_u, fl, n = r[1], r[2], r[3], r[4], r[5], r[6], r[7]
    else:
        dz, res, ar, phi, phi_u, fl, n = _solve_delta_e_zeta(c, p, w)
    flags = int(p[_P_FLAGS]) | fl
    if -1e-6 < ar < 1e-6:
        flags |= _AR_ZERO
    if not abs(res) <= c[_K_TOL]:
        flags |= _NOCONV
    ph = phi if phi_measured != phi_measured else phi_measured
    dpsi, qr, de = _pitch_steps(c, p, ar, ph, q, d_gamma, d_q)
    de_c, phi_c, lim = _actuator_flags(c, de, phi)
    w[_W_WARM] = 1.0
    w[_W_DZ] = dz
    w[_W_AR] = ar
    out[0] = de
    out[1] = phi
    out[2] = de_c
    out[3] = phi_c
    out[4] = ar
    out[5] = qr
    out[6] = dz
    out[7] = dpsi
    out[8] = phi_u
    out[9] = p[_P_LO]
    out[10] = p[_P_HI]
    out[11] = res
    out[12] = float(n)
    out[13] = float(flags | lim)


def law_evaluate(c, w, out, mach, gamma, alpha, q, altitude_m, e1, e2, e3, mach_ref, gamma_ref,
                 phi_measured, d_mach, d_gamma, d_q, phi_upper):  # pragma: no cover (compiled)
    """The compiled entry of :meth:`ImcController.evaluate`: prepare + the law into ``out``.

    Returns 0, or 1 (warm start untouched) where an output is not finite -- the state is
    outside a model's domain (the atmosphere's NaN); the caller re-runs in Python for the error.
    """
    w0, w1, w2, w3, w4 = w[0], w[1], w[2], w[3], w[4]
    p = np.empty(_N_P)
    law_prepare(c, p, mach, gamma, alpha, altitude_m, e1, e2, e3)
    law_evaluate_at(c, p, w, q, mach_ref, gamma_ref, phi_measured, d_mach, d_gamma, d_q,
                    phi_upper, 0.0, out)
    for i in range(_N_OUT):
        if not math.isfinite(out[i]):
            w[0], w[1], w[2], w[3], w[4] = w0, w1, w2, w3, w4
            return 1
    return 0


def _phi_range(c, p, phi_upper):
    """Admissible phi range of step 1: the actuator range (Table 2.1), narrowed by the
    throttle moment cap (the balancing elevator at the current alpha stays ``moment_cap``
    inside the travel) and by an engine limit ``phi_upper`` (inf: none)."""
    phi_lo, phi_hi = c[_K_PHI_LO], c[_K_PHI_HI]
    lo, hi = phi_lo, phi_hi
    flags = 0
    if c[_K_HAS_CAP] != 0.0:
        cap = c[_K_CAP]
        dlo = c[_K_DE_LO] + cap
        dhi = c[_K_DE_HI] - cap
        b0 = p[_P_C8A] * p[_P_INV]  # balancing elevator at phi = 0
        b1 = p[_P_C9A] * p[_P_INV]  # its slope in phi
        if b1 != 0.0:
            pa = (dlo - b0) / b1
            pb = (dhi - b0) / b1
            if pa > pb:
                pa, pb = pb, pa
            if pa > lo:
                lo = pa
            if pb < hi:
                hi = pb
            if lo > hi:  # cap interval entirely outside the actuator range
                flags |= _CAP_INF
                lo = hi = phi_lo if pb < phi_lo else phi_hi
        elif not dlo <= b0 <= dhi:
            flags |= _CAP_INF
    p[_P_CAP_LO] = 1.0 if lo > phi_lo else 0.0
    p[_P_CAP_HI] = 1.0 if hi < phi_hi else 0.0
    p[_P_ENGINE_HI] = 0.0
    if phi_upper < hi:
        hi = phi_upper if phi_upper > lo else lo
        p[_P_ENGINE_HI] = 1.0
        p[_P_CAP_HI] = 0.0
    p[_P_LO] = lo
    p[_P_HI] = hi
    p[_P_FLAGS] = float(int(p[_P_FLAGS]) | flags)


def _step1_bases(c, p, mach_ref, gamma_ref, d_mach, d_gamma, d_q):
    # d_mach and d_gamma here: the mismatch estimates less the references' feed-forward
    """The de_zeta-free parts of z1 and z2: 4.45 (M row) and M x 4.46 (gamma row) of the
    corrected compact form with M_dot = -K1 (M - M_r) (4.43), gamma_dot = -K2 (g - g_r)
    (4.44), the estimated mismatch moved to the right-hand side."""
    k1, k2 = c[_K_GAIN], c[_K_GAIN + 1]
    m = p[_P_MACH]
    p[_P_BASE1] = -k1 * (m - mach_ref) + p[_P_C4] * p[_P_SG] - d_mach
    p[_P_BASE2] = (m * (-k2 * (p[_P_GAMMA] - gamma_ref) - d_gamma) + p[_P_C4] * p[_P_CG]
                   - m * m * p[_P_C7] * p[_P_CG])
    p[_P_MC6] = m * p[_P_C6]
    p[_P_DQ] = d_q
    _variant_prepare(c, p)


def _variant_prepare(c, p):
    """Per-call constants of the variant's step 1."""
    k = p[_P_K]
    if c[_K_EXACT] == 0.0:
        s1, s3, p4, p5, p6, p7 = c[_K_S1], c[_K_S3], c[_K_P4], c[_K_P5], c[_K_P6], c[_K_P7]
        if c[_K_FLEX] != 0.0 and c[_K_ETAC] != 0.0:
            x1 = p[_P_E1] - c[_K_FIT_ETA]
            x2 = p[_P_E2] - c[_K_FIT_ETA + 1]
            x3 = p[_P_E3] - c[_K_FIT_ETA + 2]
            dte = c[_K_TE] * x1 + c[_K_TE + 1] * x2 + c[_K_TE + 2] * x3
            s3 = s3 + dte - (c[_K_DE] * x1 + c[_K_DE + 1] * x2 + c[_K_DE + 2] * x3)
            p6 = p6 + dte
            p7 = p7 + c[_K_LE] * x1 + c[_K_LE + 1] * x2 + c[_K_LE + 2] * x3
        # PREFACTOR 4.50--4.52: thesis qbar S/(m M^2 v_s); corrected k = qbar S/(m v_s) for
        # the c0 and c1 drivers and k/M for c5 (Eq. 2.30, 2.31, 2.35); M c5 = k N0 in z2.
        # SIGN 4.55: the fit is of N0 = t0 sin a + l0 (thesis: t0 sin a - l0), from c5.
        p[_P_BASE1] = p[_P_BASE1] - k * s3  # 4.58: - qbar S/(m v_s) s3
        p[_P_BASE2] = p[_P_BASE2] - k * p7  # 4.59: - qbar S/(m v_s) p7
        kp5, kp6 = k * p5, k * p6
        p[_P_KS1] = k * s1
        p[_P_KP4] = k * p4
        p[_P_KP5] = kp5
        p[_P_KP6] = kp6
        p[_P_DEN_SMALL] = _SINGULAR_REL * abs(kp6) if kp6 != 0.0 else _SINGULAR_REL * k
        p[_P_DEN_FLOOR] = max(_FLOOR_REL * abs(kp6), 1e-300)
        p[_P_T1_SMALL] = _SINGULAR_REL * abs(kp5) if kp5 != 0.0 else _SINGULAR_REL * k
        p[_P_T1_FLOOR] = max(_FLOOR_REL * abs(kp5), 1e-300)
    else:
        cla, ctp = c[_K_CLA], c[_K_CTP]
        p[_P_FP_SMALL] = _SINGULAR_REL * k * abs(cla) if cla != 0.0 else _SINGULAR_REL * k
        p[_P_T1_SMALL] = _SINGULAR_REL * k * abs(ctp) if ctp != 0.0 else _SINGULAR_REL * k
        p[_P_T1_FLOOR] = max(_FLOOR_REL * k * abs(ctp), 1e-300)


def _t1_at(c, a):
    """Thrust driver t1(a) (the phi coefficient of C_T)."""
    return c[_K_CTP] + a * (c[_K_CTAP] + a * (c[_K_CTA2P] + a * c[_K_CTA3P]))


def _step1(c, p, w, d):
    """Step 1 + Eq. 4.79 as a scalar map of ``d = de_zeta``: returns ``(g(d), alpha_r, phi,
    phi_unconstrained, flags)`` with ``g(d) = de_zeta(alpha_r(d), phi(d)) - d``."""
    # SIGN 4.58: thesis "- c2 de_z - c3 de_z^2", corrected "+ c2 de_z + c3 de_z^2": M_dot has
    # "- c2 de - c3 de^2" (elevator drag, c2, c3 > 0), moved to the left.
    z1 = p[_P_BASE1] + d * (p[_P_C2] + p[_P_C3] * d)
    # SIGN 4.59: thesis "+ M c6 de_z", corrected "- M c6 de_z": gamma_dot has "+ c6 de"
    # (elevator lift raises gamma), moved to the left.
    z2 = p[_P_BASE2] - p[_P_MC6] * d
    ar, phi_u, fl = _solve_both_rows(c, p, w, z1, z2)
    phi = phi_u
    if phi > p[_P_HI] or phi < p[_P_LO]:
        if phi > p[_P_HI]:
            phi = p[_P_HI]
            guard = (_CAP if p[_P_CAP_HI] != 0.0 else 0) | (_ENGINE if p[_P_ENGINE_HI] != 0.0 else 0)
            hit = _PHI_HIGH
        else:
            phi = p[_P_LO]
            guard = _CAP if p[_P_CAP_LO] != 0.0 else 0
            hit = _PHI_LOW
        fl |= guard
        if c[_K_SAT] != 0.0:
            # the M_dot equation is dropped: alpha_r from the gamma row with the clipped phi
            fl = (fl | hit) & ~(_CLAMP | _NOROOT)  # the two-row solution is discarded
            ar, fl2 = _solve_gamma_row(c, p, w, z2, phi)
            fl |= fl2
        elif not guard:
            # without saturation awareness phi leaves the range only through a protection
            phi = phi_u
    t1r = _t1_at(c, ar)
    dz = (p[_P_Q0] + ar * (p[_P_Q1] + ar * (p[_P_Q2] + ar * p[_P_Q3]))
          + p[_P_KZT] * t1r * phi + p[_P_DQ]) * p[_P_INV]  # 4.79 (+ mismatch)
    return dz - d, ar, phi, phi_u, fl


def _solve_delta_e_zeta(c, p, w):
    """Secant on ``g(d) = de_zeta(d) - d``, warm-started, bracketing fallback; returns
    ``(de_zeta, g, alpha_r, phi, phi_unconstrained, flags, evaluations)``."""
    tol = c[_K_TOL]
    maxit = int(c[_K_MAXIT])
    xa = w[_W_DZ] if w[_W_WARM] != 0.0 else (p[_P_C8A] + p[_P_DQ]) * p[_P_INV]
    ra = _step1(c, p, w, xa)
    n = 1
    best_x, best = xa, ra
    if abs(ra[0]) <= tol:
        return best_x, best[0], best[1], best[2], best[3], best[4], n
    # first step: Newton with the previous call's secant slope of g (a fixed-point step,
    # slope -1, when there is none)
    xb = xa - ra[0] / w[_W_SLOPE]
    rb = _step1(c, p, w, xb)
    n = 2
    if abs(rb[0]) < abs(best[0]):
        best_x, best = xb, rb
    while abs(rb[0]) > tol and n < maxit:
        dg = rb[0] - ra[0]
        if dg == 0.0:
            break
        xc = xb - rb[0] * (xb - xa) / dg
        xa, ra = xb, rb
        xb = xc
        rb = _step1(c, p, w, xb)
        n += 1
        if abs(rb[0]) < abs(best[0]):
            best_x, best = xb, rb
    if not abs(best[0]) <= tol:
        best_x, best, n2 = _bracket_root(c, p, w, best_x, best, tol)
        n += n2
    elif xb != xa:
        sl = (rb[0] - ra[0]) / (xb - xa)
        if -10.0 < sl < -0.1:  # g' = h' - 1 with h' ~ -0.5 on the fitted CDM
            w[_W_SLOPE] = sl
    return best_x, best[0], best[1], best[2], best[3], best[4], n


def _solve_exact_direct(c, p, w):
    """Exact variant: step 1 and 4.79 as one system, by Newton from the warm start.

    The circular dependency is removed by substitution rather than iterated: with
    ``de(a, phi) = (c8(a) + c9(a) phi + d_Q) inv`` (4.79) inside z1 and z2, the two rows::

        R1(a, phi) = k (t0 cos a - d0 + t1 phi cos a) - z1(de(a, phi))     (M row, 4.45)
        R2(a, phi) = k (t0 sin a + l0 + t1 phi sin a) - z2(de(a, phi))     (M x gamma row, 4.46)

    are solved for (alpha_r, phi) with their analytic Jacobian (:func:`_direct_both_rows`);
    with phi beyond a bound, the gamma row alone, ``R2(a, phi_bound) = 0``, for alpha_r, and
    the two-row phi at the resulting de_zeta confirms the saturation
    (:func:`_direct_saturated`).  These are the secant's equations
    (:func:`_solve_delta_e_zeta`): the root is the same to rounding, at a few cheap
    evaluations per call instead of three secant steps each with its Newton solves.  The
    order of the two tries follows the warm start (saturated last time: alpha_r differs from
    the two-row root).  Returns ``(False, ...)`` -- the secant path then runs, with all its
    guards, and the result is the secant's exactly -- when a solve does not converge in a few
    steps, leaves the alpha_r limits, meets a guarded case (tiny Jacobian or thrust
    effectiveness, an empty cap interval, no saturation awareness), or finds a two-row phi more
    than 1 outside its range (where the system has more than one root); else
    ``(True, de_zeta, g, alpha_r, phi, phi_unconstrained, flags, evaluations)``.
    """
    if c[_K_SAT] == 0.0 or int(p[_P_FLAGS]) & _CAP_INF:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
    if w[_W_WARM] != 0.0 and w[_W_AR] != w[_W_ARF]:
        r = _direct_saturated(c, p, w)
        if not r[0]:
            r = _direct_both_rows(c, p, w)
        return r
    r = _direct_both_rows(c, p, w)
    if not r[0]:
        r = _direct_saturated(c, p, w)
    return r


def _direct_both_rows(c, p, w):
    """Both rows with de_zeta substituted (unsaturated): ``(found, ...)`` as
    :func:`_solve_exact_direct`."""
    cta, cta2, cta3, ctp, ctap, cta2p, cta3p = c[11], c[12], c[13], c[14], c[15], c[16], c[17]
    cla, cda, cda2 = c[22], c[24], c[25]
    k, inv, kzt = p[_P_K], p[_P_INV], p[_P_KZT]
    q0, q1, q2, q3 = p[_P_Q0], p[_P_Q1], p[_P_Q2], p[_P_Q3]
    c2, c3, mc6, b1, b2, dq = p[_P_C2], p[_P_C3], p[_P_MC6], p[_P_BASE1], p[_P_BASE2], p[_P_DQ]
    ct0e, cd0e, cl0e = p[_P_CT0E], p[_P_CD0E], p[_P_CL0E]
    a_lo, a_hi = c[_K_AR_LO], c[_K_AR_HI]
    warm = w[_W_WARM] != 0.0
    # warm start: alpha from the last two-row root, phi from the M row there
    a = w[_W_ARF] if warm else p[_P_ALPHA]
    d0v = w[_W_DZ] if warm else (p[_P_C8A] + dq) * inv
    t1a = ctp + a * (ctap + a * (cta2p + a * cta3p))
    t0a = ct0e + a * (cta + a * (cta2 + a * cta3))
    den = k * t1a * math.cos(a)
    if abs(den) < p[_P_T1_SMALL]:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
    ph = (b1 + d0v * (c2 + c3 * d0v) - k * (t0a * math.cos(a) - (cd0e + a * (cda + a * cda2)))) / den
    converged = False
    n = 0
    for n in range(1, 9):
        s_, co = math.sin(a), math.cos(a)
        t0 = ct0e + a * (cta + a * (cta2 + a * cta3))
        t0p = cta + a * (2.0 * cta2 + 3.0 * a * cta3)
        t1 = ctp + a * (ctap + a * (cta2p + a * cta3p))
        t1p = ctap + a * (2.0 * cta2p + 3.0 * a * cta3p)
        d0 = cd0e + a * (cda + a * cda2)
        l0 = cl0e + cla * a
        de = (q0 + a * (q1 + a * (q2 + a * q3)) + kzt * t1 * ph + dq) * inv
        de_a = (q1 + a * (2.0 * q2 + 3.0 * a * q3) + kzt * t1p * ph) * inv
        de_p = kzt * t1 * inv
        dz1 = c2 + 2.0 * c3 * de
        r1 = k * (t0 * co - d0 + t1 * ph * co) - (b1 + de * (c2 + c3 * de))
        r2 = k * (t0 * s_ + l0 + t1 * ph * s_) - (b2 - mc6 * de)
        j11 = k * (t0p * co - t0 * s_ - cda - 2.0 * cda2 * a + ph * (t1p * co - t1 * s_)) - dz1 * de_a
        j12 = k * t1 * co - dz1 * de_p
        j21 = k * (t0p * s_ + t0 * co + cla + ph * (t1p * s_ + t1 * co)) + mc6 * de_a
        j22 = k * t1 * s_ + mc6 * de_p
        det = j11 * j22 - j12 * j21
        if not abs(det) > 1e-12 * (abs(j11 * j22) + abs(j12 * j21)):
            return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
        da = (r1 * j22 - r2 * j12) / det
        dp = (j11 * r2 - j21 * r1) / det
        a -= da
        ph -= dp
        if -_NEWTON_STEP_TOL < da < _NEWTON_STEP_TOL and -1e-8 < dp < 1e-8:
            converged = True
            break
    if not converged:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
    if not (a_lo <= a <= a_hi and p[_P_LO] <= ph <= p[_P_HI]):
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0  # NaN included; saturated or clamped
    # the guards of the secant path at the root (thrust effectiveness, dF/da)
    dz = (q0 + a * (q1 + a * (q2 + a * q3)) + kzt * (ctp + a * (ctap + a * (cta2p + a * cta3p))) * ph
          + dq) * inv  # 4.79
    z1 = b1 + dz * (c2 + c3 * dz)
    z2 = b2 - mc6 * dz
    if abs(k * (ctp + a * (ctap + a * (cta2p + a * cta3p))) * math.cos(a)) < p[_P_T1_SMALL] or \
            abs(_f_mg(a, c, p, z1, z2)[1]) < p[_P_FP_SMALL]:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
    w[_W_ARF] = a
    return True, dz, 0.0, a, ph, ph, 0, n


def _direct_saturated(c, p, w):
    """The gamma row at a phi bound with de_zeta substituted, the saturation confirmed by
    the two-row phi at that de_zeta: ``(found, ...)`` as :func:`_solve_exact_direct`."""
    cta, cta2, cta3, ctp, ctap, cta2p, cta3p = c[11], c[12], c[13], c[14], c[15], c[16], c[17]
    cla = c[22]
    k, inv, kzt = p[_P_K], p[_P_INV], p[_P_KZT]
    q0, q1, q2, q3 = p[_P_Q0], p[_P_Q1], p[_P_Q2], p[_P_Q3]
    mc6, b2, dq = p[_P_MC6], p[_P_BASE2], p[_P_DQ]
    ct0e, cl0e = p[_P_CT0E], p[_P_CL0E]
    a_lo, a_hi = c[_K_AR_LO], c[_K_AR_HI]
    lo, hi = p[_P_LO], p[_P_HI]
    warm = w[_W_WARM] != 0.0
    # which bound: the two-row phi at the warm de_zeta
    d0v = w[_W_DZ] if warm else (p[_P_C8A] + dq) * inv
    r0 = _two_row_phi(c, p, w, d0v)
    if not r0[0]:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
    phi_u0 = r0[2]
    if lo <= phi_u0 <= hi:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
    high = phi_u0 > hi
    phi = hi if high else lo
    a = w[_W_AR] if warm and a_lo <= w[_W_AR] <= a_hi else r0[1]
    converged = False
    n = 0
    for n in range(1, 9):
        s_, co = math.sin(a), math.cos(a)
        t0 = ct0e + a * (cta + a * (cta2 + a * cta3))
        t0p = cta + a * (2.0 * cta2 + 3.0 * a * cta3)
        t1 = ctp + a * (ctap + a * (cta2p + a * cta3p))
        t1p = ctap + a * (2.0 * cta2p + 3.0 * a * cta3p)
        l0 = cl0e + cla * a
        de = (q0 + a * (q1 + a * (q2 + a * q3)) + kzt * t1 * phi + dq) * inv
        de_a = (q1 + a * (2.0 * q2 + 3.0 * a * q3) + kzt * t1p * phi) * inv
        r2 = k * (t0 * s_ + l0 + t1 * phi * s_) - (b2 - mc6 * de)
        j = k * (t0p * s_ + t0 * co + cla + phi * (t1p * s_ + t1 * co)) + mc6 * de_a
        if not abs(j) > p[_P_FP_SMALL]:
            return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
        st = r2 / j
        a -= st
        if -_NEWTON_STEP_TOL < st < _NEWTON_STEP_TOL:
            converged = True
            break
    if not converged:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
    if not (a_lo <= a <= a_hi):
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0  # NaN included; the clamp is the secant path's
    dz = (q0 + a * (q1 + a * (q2 + a * q3)) + kzt * (ctp + a * (ctap + a * (cta2p + a * cta3p))) * phi
          + dq) * inv  # 4.79
    r1 = _two_row_phi(c, p, w, dz)  # confirms the saturation at the root
    if not r1[0] or (r1[2] > hi) != high or (r1[2] < lo) == high:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0
    if high:
        fl = _PHI_HIGH | (_CAP if p[_P_CAP_HI] != 0.0 else 0) | (_ENGINE if p[_P_ENGINE_HI] != 0.0 else 0)
    else:
        fl = _PHI_LOW | (_CAP if p[_P_CAP_LO] != 0.0 else 0)
    w[_W_AR] = a
    return True, dz, 0.0, a, phi, r1[2], fl, n + r0[3] + r1[3]


def _two_row_phi(c, p, w, d):
    """``(found, alpha, phi, evaluations)`` of both rows of step 1 at a given de_zeta (the
    secant path's :func:`_solve_both_rows`); not found where it would raise a flag."""
    z1 = p[_P_BASE1] + d * (p[_P_C2] + p[_P_C3] * d)
    z2 = p[_P_BASE2] - p[_P_MC6] * d
    ar, fl, fp = _newton(0, c, p, z1, z2, w[_W_ARF], c[_K_AR_LO], c[_K_AR_HI])
    if fl != 0 or abs(fp) < p[_P_FP_SMALL]:
        return False, 0.0, 0.0, 0
    co = math.cos(ar)
    t0 = p[_P_CT0E] + ar * (c[11] + ar * (c[12] + ar * c[13]))
    d0 = p[_P_CD0E] + ar * (c[24] + ar * c[25])
    tt = p[_P_K] * (c[14] + ar * (c[15] + ar * (c[16] + ar * c[17]))) * co
    if abs(tt) < p[_P_T1_SMALL]:
        return False, 0.0, 0.0, 0
    w[_W_ARF] = ar
    return True, ar, (z1 - p[_P_K] * (t0 * co - d0)) / tt, 1


def _pitch_steps(c, p, ar, phi, q, d_gamma, d_q):
    """Steps 2 and 3 at the current alpha with the real phi: ``(de_psi, Q_r, de)``."""
    k3, k4 = c[_K_GAIN + 2], c[_K_GAIN + 3]
    a = p[_P_ALPHA]
    inv, m, cg = p[_P_INV], p[_P_MACH], p[_P_CG]
    dpsi = (p[_P_C8A] + p[_P_C9A] * phi + d_q) * inv  # 4.80 (+ mismatch)
    sa = math.sin(a)
    # gamma_dot(alpha, phi, de_psi) = c5 + (c1/M) phi sin a + c6 de_psi - (c4/M) cos g
    #                                 + c7 M cos g  (+ the estimated mismatch)
    gdot = (p[_P_K] * (p[_P_T0A] * sa + p[_P_L0A] + p[_P_T1A] * phi * sa) / m + p[_P_C6] * dpsi
            - p[_P_C4] / m * cg + p[_P_C7] * m * cg + d_gamma)
    # SIGN 4.75: thesis "Q_r = c5 + ... - c6 de_psi - ...", corrected "+ c6 de_psi": Q_r is
    # gamma_dot(alpha, phi, de_psi) - K3 (alpha - alpha_r) (from 4.73, alpha_dot = Q -
    # gamma_dot) and gamma_dot has "+ c6 de" (4.9 corrected).
    qr = gdot - k3 * (a - ar)
    de = dpsi + k4 * (q - qr) * inv  # 4.82: (-K4 (Q - Q_r) - c8 - c9 phi - d_Q) / c10
    return dpsi, qr, de


def _actuator_flags(c, de, phi):
    """The commands clipped to Table 2.1 and the flags of what was beyond it."""
    de_lo, de_hi = c[_K_DE_LO], c[_K_DE_HI]
    phi_lo, phi_hi = c[_K_PHI_LO], c[_K_PHI_HI]
    flags = 0
    de_c = de
    if de > de_hi:
        flags |= _DE_HI
        de_c = de_hi
    elif de < de_lo:
        flags |= _DE_LO
        de_c = de_lo
    phi_c = phi
    if phi > phi_hi:
        flags |= _PHI_HI_LIM
        phi_c = phi_hi
    elif phi < phi_lo:
        flags |= _PHI_LO_LIM
        phi_c = phi_lo
    return de_c, phi_c, flags


def _solve_both_rows(c, p, w, z1, z2):
    """alpha_r and phi from both rows of step 1: ``(alpha_r, phi, flags)``."""
    a_lo, a_hi = c[_K_AR_LO], c[_K_AR_HI]
    if c[_K_EXACT] == 0.0:
        fl = 0
        num = z1 - p[_P_KS1]
        den = num + p[_P_KP6]  # denominator of 4.70
        if -p[_P_DEN_SMALL] < den < p[_P_DEN_SMALL]:
            fl |= _SING
            if -p[_P_DEN_FLOOR] < den < p[_P_DEN_FLOOR]:
                den = -p[_P_DEN_FLOOR] if den < 0.0 else p[_P_DEN_FLOOR]
        ar = z2 / den  # 4.70
        if ar < a_lo:
            ar, fl = a_lo, fl | _CLAMP
        elif ar > a_hi:
            ar, fl = a_hi, fl | _CLAMP
        tt = p[_P_KP4] * ar + p[_P_KP5]  # k t1(alpha_r), denominator of 4.71
        if -p[_P_T1_SMALL] < tt < p[_P_T1_SMALL]:
            fl |= _T1
            if -p[_P_T1_FLOOR] < tt < p[_P_T1_FLOOR]:
                tt = -p[_P_T1_FLOOR] if tt < 0.0 else p[_P_T1_FLOOR]
        return ar, num / tt, fl  # 4.71
    # exact: F(a_r) = 0 (phi eliminated), then phi from the M row (4.45)
    ar, fl, fp = _newton(0, c, p, z1, z2, w[_W_ARF], a_lo, a_hi)
    w[_W_ARF] = ar
    if abs(fp) < p[_P_FP_SMALL]:
        fl |= _SING
    co = math.cos(ar)
    t0 = p[_P_CT0E] + ar * (c[11] + ar * (c[12] + ar * c[13]))
    d0 = p[_P_CD0E] + ar * (c[24] + ar * c[25])
    tt = p[_P_K] * _t1_at(c, ar) * co
    if abs(tt) < p[_P_T1_SMALL]:
        fl |= _T1
        if abs(tt) < p[_P_T1_FLOOR]:
            tt = -p[_P_T1_FLOOR] if tt < 0.0 else p[_P_T1_FLOOR]
    return ar, (z1 - p[_P_K] * (t0 * co - d0)) / tt, fl  # 4.45 solved for phi


def _solve_gamma_row(c, p, w, z2, phi):
    """alpha_r from the gamma row alone with a given (saturated) phi: ``(alpha_r, flags)``."""
    a_lo, a_hi = c[_K_AR_LO], c[_K_AR_HI]
    if c[_K_EXACT] == 0.0:
        # with the fits and small angles: k p4 phi a^2 + k (p6 + p5 phi) a - z2 = 0
        fl = 0
        qa = p[_P_KP4] * phi
        qb = p[_P_KP6] + p[_P_KP5] * phi
        disc = qb * qb + 4.0 * qa * z2
        if disc >= 0.0:
            sq = math.sqrt(disc)
            dd = qb + sq if qb >= 0.0 else qb - sq
            if dd != 0.0:
                ar = 2.0 * z2 / dd
            else:
                ar, fl = 0.0, fl | _SING
        else:
            fl |= _NOROOT
            ar = -qb / (2.0 * qa)
        if ar < a_lo:
            ar, fl = a_lo, fl | _CLAMP
        elif ar > a_hi:
            ar, fl = a_hi, fl | _CLAMP
        return ar, fl
    ar, fl, _ = _newton(1, c, p, z2, phi, w[_W_AR], a_lo, a_hi)
    w[_W_AR] = ar
    return ar, fl


def _f_mg(x, c, p, z1, z2):
    """F = z1' sin a - z2' cos a + k (d0 sin a + l0 cos a) and dF/da: the M and gamma rows of
    step 1 with phi eliminated (exact variant)."""
    s, co = math.sin(x), math.cos(x)
    cda, cda2, cla = c[24], c[25], c[22]
    d0 = p[_P_CD0E] + x * (cda + x * cda2)
    l0 = p[_P_CL0E] + cla * x
    k = p[_P_K]
    f = z1 * s - z2 * co + k * (d0 * s + l0 * co)
    fp = z1 * co + z2 * s + k * ((cda + 2.0 * x * cda2) * s + d0 * co + cla * co - l0 * s)
    return f, fp


def _f_g(x, c, p, z2, phi):
    """G = k N0(a) + k t1(a) phi sin a - z2' and dG/da: the gamma row (M times 4.46
    corrected) with a given phi (exact variant)."""
    s, co = math.sin(x), math.cos(x)
    cta, cta2, cta3, ctp, ctap, cta2p, cta3p, cla = c[11], c[12], c[13], c[14], c[15], c[16], c[17], c[22]
    t0 = p[_P_CT0E] + x * (cta + x * (cta2 + x * cta3))
    t0p = cta + x * (2.0 * cta2 + 3.0 * x * cta3)
    t1 = ctp + x * (ctap + x * (cta2p + x * cta3p))
    t1p = ctap + x * (2.0 * cta2p + 3.0 * x * cta3p)
    l0 = p[_P_CL0E] + cla * x
    k = p[_P_K]
    f = k * (t0 * s + l0 + t1 * phi * s) - z2
    fp = k * (t0p * s + t0 * co + cla + phi * (t1p * s + t1 * co))
    return f, fp


def _fun(kind, x, c, p, za, zb):
    """``kind`` 0: :func:`_f_mg` (za, zb = z1, z2); 1: :func:`_f_g` (za, zb = z2, phi)."""
    if kind == 0:
        return _f_mg(x, c, p, za, zb)
    return _f_g(x, c, p, za, zb)


#: a Newton step this small [rad] ends the solve (see :func:`_newton`)
_NEWTON_STEP_TOL = 1e-8


def _newton(kind, c, p, za, zb, x0, lo, hi, maxit=40):
    """Newton on ``_fun(kind, x, c, p, za, zb) -> (f, f')`` from ``x0``; bracketing fallback
    over [lo, hi].

    Returns (x, flags, f'(x)).  The root is clamped to [lo, hi] (flagged); no real root in
    [lo, hi] gives the least-|f| end (flagged).  Never NaN.

    Stop: a Newton step below ``_NEWTON_STEP_TOL`` [rad] is taken and accepted without another
    evaluation: the error after it is about ``|f''/(2 f')| st^2``, below 1e-16 rad for these
    smooth driver functions (|f''/f'| of order 1 per rad).  Along a trajectory the warm start is
    that close after one step, so a solve costs one evaluation.
    """
    x = x0 if lo - 0.2 <= x0 <= hi + 0.2 else 0.5 * (lo + hi)
    fp = 0.0
    for _ in range(maxit):
        f, fp = _fun(kind, x, c, p, za, zb)
        if fp == 0.0 or fp - fp != 0.0:
            break
        st = f / fp
        if st > 0.1:
            st = 0.1
        elif st < -0.1:
            st = -0.1
        x -= st
        if -_NEWTON_STEP_TOL < st < _NEWTON_STEP_TOL:
            if x < lo:
                return lo, _CLAMP, _fun(kind, lo, c, p, za, zb)[1]
            if x > hi:
                return hi, _CLAMP, _fun(kind, hi, c, p, za, zb)[1]
            return x, 0, fp
        if not (lo - 0.5 <= x <= hi + 0.5):
            break
    # fallback: bracket over the alpha_r limits (Illinois regula falsi to machine precision)
    fl = _NEWTON_FB
    fa = _fun(kind, lo, c, p, za, zb)[0]
    fb = _fun(kind, hi, c, p, za, zb)[0]
    if fa == 0.0:
        return lo, fl, _fun(kind, lo, c, p, za, zb)[1]
    if fb == 0.0:
        return hi, fl, _fun(kind, hi, c, p, za, zb)[1]
    if (fa > 0.0) == (fb > 0.0):
        x = lo if abs(fa) <= abs(fb) else hi
        return x, fl | _NOROOT | _CLAMP, _fun(kind, x, c, p, za, zb)[1]
    a, b = lo, hi
    side = 0
    for _ in range(200):
        x = (a * fb - b * fa) / (fb - fa)
        fx, fp = _fun(kind, x, c, p, za, zb)
        if fx == 0.0 or abs(b - a) < 1e-15:
            break
        if (fx > 0.0) == (fb > 0.0):
            b, fb = x, fx
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = x, fx
            if side == 1:
                fb *= 0.5
            side = 1
    return x, fl, fp


def _bracket_root(c, p, w, x0, r0, tol):
    """Fallback for the de_zeta root: expanding bracket around x0, then Illinois regula falsi.

    Returns (x, result, evaluations) of the best point found (result: :func:`_step1`'s).
    """
    n = 0
    best_x, best = x0, r0
    width = 0.01
    lo_x, lo_r = x0, r0
    hi_x, hi_r = x0, r0
    found = False
    while width <= 4.0:
        lo_x, hi_x = x0 - width, x0 + width
        lo_r, hi_r = _step1(c, p, w, lo_x), _step1(c, p, w, hi_x)
        n += 2
        if abs(lo_r[0]) < abs(best[0]):
            best_x, best = lo_x, lo_r
        if abs(hi_r[0]) < abs(best[0]):
            best_x, best = hi_x, hi_r
        if (lo_r[0] > 0.0) != (hi_r[0] > 0.0):
            found = True
            break
        width *= 2.0
    if not found:
        return best_x, best, n
    a, fa, b, fb = lo_x, lo_r[0], hi_x, hi_r[0]
    side = 0
    for _ in range(300):
        x = (a * fb - b * fa) / (fb - fa)
        r = _step1(c, p, w, x)
        n += 1
        if abs(r[0]) < abs(best[0]):
            best_x, best = x, r
        if abs(r[0]) <= tol or abs(b - a) < 1e-16:
            break
        if (r[0] > 0.0) == (fb > 0.0):
            b, fb = x, r[0]
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = x, r[0]
            if side == 1:
                fb *= 0.5
            side = 1
    return best_x, best, n


_LAW_FUNCTIONS = (law_prepare, law_rates, law_evaluate_at, law_evaluate, _phi_range, _step1_bases,
                  _variant_prepare, _t1_at, _step1, _solve_delta_e_zeta, _solve_exact_direct,
                  _direct_both_rows, _direct_saturated, _two_row_phi, _pitch_steps, _actuator_flags,
                  _solve_both_rows, _solve_gamma_row, _f_mg, _f_g, _fun, _newton, _bracket_root)
def law_kernel_functions() -> tuple:
    """The functions of the law's kernel and their bindings (for a larger kernel that calls
    them, such as the limit-aware law's): ``(functions, bindings)``."""
    from .. import atmosphere
    return (_LAW_FUNCTIONS + tuple(atmosphere.KERNEL_HELPERS), dict(atmosphere.KERNEL_VARIANTS))


def _law_kernels() -> dict:
    """The compiled law (name -> dispatcher), compiled on first use together with the
    limit-aware law's step (one kernel, one compilation:
    :func:`hsv_components.controller.limit_aware.controller_kernels`); empty without numba."""
    from .limit_aware import controller_kernels
    return controller_kernels()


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
    cdm = cdm or _default_cdm()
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
    cdm : CdmModel or None
        The plant (None: the controller's CDM).
    trim_state : CdmTrim or array (11,)
        Linearization point; with an array the actuators start at the controller's command.
    mach_ref : float, optional
        Default: the trim Mach number.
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
    first."""
    a_mat, _ = closed_loop_jacobian(controller, cdm, trim_state, **kwargs)
    return poles(a_mat)
