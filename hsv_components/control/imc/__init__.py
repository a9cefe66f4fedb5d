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
(:func:`hsv_components.design_model.cdm.compact_derivatives`; ``k = qbar S/(m v_s)`` [1/s])::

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
positive ``delta_e`` adds lift).  The compact-form corrections live in :mod:`hsv_components.design_model.cdm`;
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
from .controller import ImcController
from .gains import (ImcGains, TABLE_4_3, DEFAULT_GAINS, OPERATING_ALPHA_RANGE_RAD, S2_BOUNDS_RAD,
                    ALPHA_REF_LIMITS_RAD, TABLE_4_2_MACH, TABLE_4_2_ALTITUDE_M, SCENARIO_MACHS)
from .fits import DriverFits, fit_driver_functions, trim_at_mach, scenario_trims, default_cdm
from .law_layout import ImcFlag, N_LAW_CONSTANTS, N_LAW_PARTS, N_LAW_OUTPUTS, N_WARM_START, P_VELOCITY
from .law import (ImcOutput, law_output, law_prepare, law_rates, law_evaluate_at, law_evaluate,
                  law_kernel_functions, law_kernels)
from .design import driver_fit_report, routh_check, closed_loop_jacobian, closed_loop_eigenvalues


__all__ = [
    "ImcGains",
    "TABLE_4_3",
    "DEFAULT_GAINS",
    "ImcFlag",
    "DriverFits",
    "ImcOutput",
    "ImcController",
    "fit_driver_functions",
    "driver_fit_report",
    "trim_at_mach",
    "scenario_trims",
    "routh_check",
    "closed_loop_jacobian",
    "closed_loop_eigenvalues",
    "OPERATING_ALPHA_RANGE_RAD",
    "S2_BOUNDS_RAD",
    "ALPHA_REF_LIMITS_RAD",
    "TABLE_4_2_MACH",
    "TABLE_4_2_ALTITUDE_M",
    "SCENARIO_MACHS",
    "default_cdm",
    "N_LAW_CONSTANTS",
    "N_LAW_PARTS",
    "N_LAW_OUTPUTS",
    "N_WARM_START",
    "P_VELOCITY",
    "law_output",
    "law_prepare",
    "law_rates",
    "law_evaluate_at",
    "law_evaluate",
    "law_kernel_functions",
    "law_kernels",
]
