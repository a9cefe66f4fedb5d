r"""Numerical check of the Lyapunov stability analysis of thesis Section 4.5 (Eq. 4.83--4.210).

The thesis proposes the candidate (4.83)::

    V = 1/2 (M - M_r)^2 + 1/2 (gamma - gamma_r)^2 + 1/2 (alpha - alpha_r)^2 + 1/2 (Q - Q_r)^2

with the derivative (4.84)::

    V_dot = (M - M_r) M_dot + (gamma - gamma_r) gamma_dot
            + (alpha - alpha_r)(alpha_dot - alpha_r_dot) + (Q - Q_r)(Q_dot - Q_r_dot)

bounds every term of V_dot by "linear bounding functions" ``term < b_k (error)`` with thirty
constants b1..b30 (4.90--4.161), collects them in a 4x4 "bound matrix" (4.174--4.210) acting on
``(|M - M_r|, |gamma - gamma_r|, |alpha - alpha_r|, |Q - Q_r|)`` and concludes (Theorems 1--3)
that gains making the matrix negative definite stabilise the loop for all initial conditions in
``D = D_M x D_gamma x D_alpha x D_Q``.  The thesis never gives D, the b's or the matrix's values.
This module computes them on the project's fitted CDM with the project's IMC controller
(:class:`hsv_components.control.imc.ImcController`, both variants), and checks the claim
independently by sampling V_dot itself.  Findings are summarised in ``docs/lyapunov.md``.

The operating region D (:data:`REGION`)
---------------------------------------
===========  =====================  ==========================================================
variable     range                  why
===========  =====================  ==========================================================
M            8.89 .. 10.5           the Mach numbers of the thesis scenario (Table 4.2 start
                                    8.89, commands 10.5 and 9.5, Fig. 4.6)
M_r          8.89 .. 10.5           the same commands; so ``|M - M_r| <= 1.61``, the 8.89 ->
                                    10.5 step of the scenario
h            104,007 ft (fixed)     Table 4.2; gamma_r = 0 holds the altitude (the independent
                                    check saw +20 / +34 ft over the scenario), so h is frozen
gamma        -0.5 .. +0.5 deg       the scenario's flight-path excursions are hundredths of a
                                    degree (+-0.026 deg in the independent check): 20x margin,
                                    and still small enough for sin(gamma) ~ gamma
gamma_r      0                      the scenario command (level flight)
alpha        -1 .. 4 deg            the controller's operating range (``OPERATING_ALPHA_RANGE_RAD``
                                    of the IMC module, over which the driver functions
                                    4.53--4.55 are fitted); it holds the scenario trims (2.23,
                                    1.88, 1.43 deg) with about 2 deg of room for the transients
Q            -2 .. +2 deg/s         the scenario's pitch rates (minimum -0.39 deg/s in the
                                    check) with 5x margin
eta          static deflection of   the modal coordinates are frozen (they move by < 2 % over
             the Table 4.2 trim     the scenario trims); the analysis is on the 4-state compact
                                    CDM of Eq. 4.8--4.12, as the thesis's is
===========  =====================  ==========================================================

alpha_r and Q_r are not coordinates of D: they are the controller's outputs at each point, so
``alpha - alpha_r`` and ``Q - Q_r`` range over whatever the controller produces (alpha_r is
clamped by the controller to -5 .. 10 deg).  The thesis's own "maximum values" (15 for
``alpha - alpha_r`` and ``gamma - gamma_r``, 4 for ``M - M_r``, in 4.142, 4.147, 4.171--4.172)
suggest it had the whole Table 2.2 envelope (alpha -5 .. 10 deg, M 8 .. 12) in mind, in degrees.

The closed loop analysed
------------------------
The sign-corrected compact CDM (:func:`hsv_components.design_model.cdm.compact_derivatives`) at the fixed h and
eta above, with the IMC law (saturation-aware step 1 and the 1 deg moment cap by default, i.e.
the controller the project flies; ``controller_options`` changes that) and either

* ``actuators="ideal"``: delta_e and phi are the law's commands (the elevator *not* clipped to
  +-15 deg, as in the thesis's analysis; phi inside [0.1, 1.1] because step 1 is
  saturation-aware), state (M, gamma, alpha, Q); or
* ``actuators="first_order"``: the lags of Eq. 3.6--3.7 (20 and 10 rad/s, position limits of
  Table 2.1, :func:`hsv_components.control.actuator.channel_derivative`), state (M, gamma, alpha, Q,
  delta_e, phi), the controller fed the actuator's phi (``phi_measured``).

alpha_r = alpha_r(M, gamma[, alpha]) and Q_r = Q_r(M, gamma, alpha[, phi]) are the controller's;
``alpha_r_dot`` and ``Q_r_dot`` are their derivatives *along the motion*, by central differences
of the controller's outputs at ``x +- dt f(x)`` (``dt`` = 1e-4 s): exact to O(dt^2) and including
every dependence (the moment cap makes alpha_r depend on alpha too).

The bounding constants (:func:`bounding_constants`)
---------------------------------------------------
Each inequality ``f_k(x) < b_k e_k(x)`` of the thesis (with the thesis's sign slips corrected,
each re-derived from the equations of motion, Eq. 2.2, as in
:func:`hsv_components.design_model.cdm.compact_derivatives`, applied to the term) is evaluated over a seeded dense
sample of D: uniform points plus points constructed on the zero sets ``M = M_r``, ``gamma = 0``,
``alpha = alpha_r`` and very close to ``alpha = alpha_r`` (where the ratio f/e tends to the
derivative).  Reported per constant:

* ``defined``: whether the term vanishes where its error does (max |f| on the zero set below 1e-6
  of max |f| over D).  If it does not, **no finite constant satisfies the inequality**: a
  non-zero quantity cannot be bounded by b times a number that can be zero (and changes sign).
  Then ``value`` is None and the term's range is reported;
* ``value`` (defined only): the smallest b with ``|f| <= b |e|`` over the sample, i.e.
  ``sup |f/e|``, raised by local maximisations (Nelder-Mead) started from the best sample
  points.  This is the form the matrix 4.174 needs (it multiplies absolute values).
  ``upper_bound`` is a mean-value-theorem certificate (``max |g'|`` over the alpha hull, or the
  closed forms for the gamma terms): the true supremum over D lies between the two;
* ``signed_interval``: ``[sup_{e>0} f/e, inf_{e<0} f/e]``, the constants satisfying the
  *literal* one-sided inequality ``f <= b e`` for both signs of e; empty (``signed_feasible``
  False) when the ratio is not constant enough -- the literal inequality then holds for no b;
* ``edge_surrogate``: ``max |f| / max |e|`` over D, the slope of a line through the origin that
  bounds |f| at the edge of D (what a "conservative bounding function" drawn over the envelope
  looks like, Fig. 4.10).  It is *not* a bound near zero error; it is used only to assemble the
  bound matrix under the ``"edge"`` policy.

The bound matrix (:func:`bound_matrix`, :func:`check_gains`, :func:`gain_search`)
------------------------------------------------------------------------------
Entries 4.175--4.210 transcribed literally (numbers 4, 8, 15, 16, 30, 60, 120, 225 included;
4.202 begins with "=", read as "+").  Undefined constants enter by a policy: ``"zero"`` (only the
defined constants: the most favourable reading) or ``"edge"`` (the edge surrogates).
:func:`gain_search` scans :data:`GAIN_GRID` for negative definite matrices and checks each set
found against the exact local form of V_dot (below); :func:`local_gain_search` scans the same
grid for gains whose exact local V_dot form is negative definite -- the local result a correct
version of the thesis's test could give.

Independent check (:func:`vdot_grid`, :func:`vdot_trajectories`, :func:`local_vdot_matrix`)
-----------------------------------------------------------------------------------------
V_dot of 4.84 on a grid of D, along closed-loop trajectories (``scipy.integrate.solve_ivp``) from
initial conditions in D, and, at each scenario equilibrium, the exact quadratic form of V_dot
of the linearised loop in error coordinates (``V_dot ~ e^T A_e e``): if the symmetric part of
``A_e`` has a positive eigenvalue, V_dot > 0 arbitrarily close to the manifold, and *no* bound
matrix that really bounds V_dot can be negative definite.

Everything is JSON-able; :func:`lyapunov_report` collects it.
"""
from .region import OperatingRegion, REGION, ClosedLoop, Signals
from .bounds import CONSTANTS, DEFINED_EXPECTED, bounding_constants, matrix_constants, bound_matrix
from .gains import check_gains, gain_search, GAIN_GRID, local_gain_search
from .vdot import vdot_grid, vdot_trajectories, local_vdot_matrix, NEAR_MANIFOLD_OFFSETS
from .report import algebra_checks, lyapunov_report


__all__ = [
    "OperatingRegion",
    "REGION",
    "ClosedLoop",
    "Signals",
    "CONSTANTS",
    "DEFINED_EXPECTED",
    "bounding_constants",
    "matrix_constants",
    "bound_matrix",
    "check_gains",
    "gain_search",
    "GAIN_GRID",
    "local_gain_search",
    "vdot_grid",
    "vdot_trajectories",
    "local_vdot_matrix",
    "algebra_checks",
    "lyapunov_report",
    "NEAR_MANIFOLD_OFFSETS",
]
