"""Zero dynamics of the hypersonic vehicle (thesis Section 4.2, Eq. 4.8--4.38, Table 4.1, Fig. 4.2).

The law (:func:`zero_dynamics_law`)
-----------------------------------
Inputs that hold Mach number and flight-path angle, ``M_dot = 0`` and ``gamma_dot = 0``, from
the *sign-corrected* compact CDM (:func:`hsv_components.design_model.cdm.compact_derivatives`: sign slips of
thesis Eq. 2.35, 2.41/4.8 and 4.9, re-derived from Eq. 2.2)::

    (i)  M_dot     = c0 + c1 phi cos a - c2 de - c3 de^2 - c4 sin g                 = 0
    (ii) gamma_dot = c5 + (c1/M) phi sin a + c6 de - (c4/M) cos g + c7 M cos g       = 0

(a = alpha, g = gamma, de = delta_e, c5 = q S/(m M v_s) (t0 sin a + l0)).  phi is eliminated
*exactly* by sin(a) (i) - M cos(a) (ii): its terms c1 phi cos a sin a cancel without any
small-angle step, leaving A de^2 + B de + C = 0 (Eq. 4.23) with

=====  ==============================================================  =========================
term   derived here (exact trigonometry)                               printed (4.24--4.26)
=====  ==============================================================  =========================
A      -c3 sin a                                                       c3 a
B      -(c2 sin a + M c6 cos a)                                        c2 a + c6 M
C      c0 sin a - M c5 cos a + c4 cos(a + g) - c7 M^2 cos g cos a      c0 a - c5 M + c4 cos(g + a)
                                                                       - c7 M^2 cos g
=====  ==============================================================  =========================

Corrections versus the print, each traced to one corrected equation:

* A: sign.  The elevator drag enters (i) as ``-c3 de^2`` (4.8 prints ``+``; c3 = q S d2/(m v_s)
  is a positive drag coefficient, Eq. 2.33); sin(a) (i) carries it into A unchanged.
* B, c2 term: sign, for the same reason (``-c2 de`` in (i)).
* B, c6 term: sign.  Elevator lift raises gamma_dot, ``+c6 de`` in (ii) (4.9/4.14 print ``-``);
  -M cos(a) (ii) turns it into ``-M c6 cos a``.
* C: the printed form (4.21 before the small-angle step) is right; c5 must be the corrected
  Eq. 2.35, ``t0 sin a + l0``.  The ``c4 cos(a + g)`` term collects ``-c4 sin g sin a`` (from
  sin(a) (i)) and ``+c4 cos g cos a`` (from -M cos(a) (ii)); a C written as
  ``c0 sin a - M cos a (c5 - (c4/M) cos g + c7 M cos g)`` misses ``-c4 sin g sin a`` and is
  right only at gamma = 0.
* With ``small_angle=True`` the thesis's step 4.22 is taken (sin a -> a, cos a -> 1 in A, B, C,
  ``c4 cos(g + a)`` kept as printed) with the corrected signs: A = -c3 a, B = -(c2 a + M c6),
  C = c0 a - M c5 + c4 cos(g + a) - c7 M^2 cos g.

Root.  Of the two roots the *regular* one is continuous with trim: it tends to -C/B as A -> 0
(the other runs off as -B/A).  It is computed as de = C/q, q = -(B + sign(B) sqrt(B^2 - 4AC))/2,
which has no cancellation and no singularity at A = 0.  Here A < 0 and B < 0 (c3, c6 > 0,
a > 0); multiplying the quadratic by -1 gives the thesis's convention (A > 0, B > 0), where the
regular root is the ``+`` root of 4.27/4.30 -- so the thesis's root choice survives the sign
correction.  ``B^2 - 4AC < 0`` (no real root) is reported, never a NaN.

phi (Eq. 4.29/4.31, corrected) from (ii)::

    phi = M [-c5 - c6 de + (c4/M) cos g - c7 M cos g] / (c1 sin a)

(4.29 prints ``+c6 de``).  It is 0/0 at a = 0: with the exact root the numerator equals
``-sin a (c0 - c2 de - c3 de^2 - c4 sin g)/cos a``, so phi stays finite in exact arithmetic, but
the quotient loses digits as eps/|a|.  |a| below ``singular_alpha_rad`` is reported as
``"singular_alpha"``.  ``phi_equation="mach"`` takes phi from (i) instead,
``phi = (-c0 + c2 de + c3 de^2 + c4 sin g)/(c1 cos a)`` -- the same value wherever both are
defined, and regular at a = 0 (not the thesis's choice; offered to show that the singularity
is one of Eq. 4.31, not of the zero dynamics).

The run (:func:`simulate_zero_dynamics`)
----------------------------------------
The law, with c0..c10 of the CDM fitted to the truth model (:func:`~hsv_components.design_model.cdm_fit.
fitted_cdm_model`) evaluated at the truth model's current M = V/a(h), alpha, h and eta, drives
the *truth model* directly (or through the actuators).  Because the CDM is a fit, the law is
not an exact inversion of the truth model: Mdot and gamma_dot are small but not zero, and the
equilibrium of the resulting zero dynamics, alpha_eq (:func:`zero_dynamics_equilibrium`: the
alpha where the truth model's Q_dot vanishes under the law), is not the truth-model trim alpha.
alpha and Q diverge exponentially from alpha_eq; the rate is compared with the right-half-plane
transmission zero (delta_e, phi) -> (M, gamma) of the truth model linearized at Table 4.1.
"""
from .law import (TABLE_4_1_MACH, TABLE_4_1_ALTITUDE_M, TABLE_4_1_GAMMA_RAD, TABLE_4_1_ALPHA_RAD,
                  DEFAULT_ALPHA_OFFSET_RAD, DEFAULT_ALPHA_THRESHOLD_RAD, DEFAULT_SINGULAR_ALPHA_RAD,
                  DEFAULT_DURATION_S, STOP_REASONS, LAW_STATUSES, ZeroDynamicsLaw,
                  ZeroDynamicsEquilibrium, zero_dynamics_law, zero_dynamics_equilibrium,
                  default_models, PHI_EQUATIONS, STARTS, law_at_state, law_quadratic)
from .simulation import ZeroDynamicsRun, simulate_zero_dynamics
from .zeros import DivergenceFit, divergence_rate, rhp_transmission_zero, zero_dynamics_report


__all__ = [
    "law_at_state",
    "law_quadratic",
    "TABLE_4_1_MACH",
    "TABLE_4_1_ALTITUDE_M",
    "TABLE_4_1_GAMMA_RAD",
    "TABLE_4_1_ALPHA_RAD",
    "DEFAULT_ALPHA_OFFSET_RAD",
    "DEFAULT_ALPHA_THRESHOLD_RAD",
    "DEFAULT_SINGULAR_ALPHA_RAD",
    "DEFAULT_DURATION_S",
    "STOP_REASONS",
    "LAW_STATUSES",
    "ZeroDynamicsLaw",
    "ZeroDynamicsEquilibrium",
    "ZeroDynamicsRun",
    "DivergenceFit",
    "zero_dynamics_law",
    "zero_dynamics_equilibrium",
    "simulate_zero_dynamics",
    "divergence_rate",
    "rhp_transmission_zero",
    "zero_dynamics_report",
    "default_models",
    "PHI_EQUATIONS",
    "STARTS",
]
