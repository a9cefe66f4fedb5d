"""The vector layouts of the IMC law's numerical core (:mod:`~hsv_components.control.imc.law`,
:mod:`~hsv_components.control.imc.step1`): the flags of its output (:class:`ImcFlag` and the
same bits as plain ints, which the compiled code reads), the indices of the constants ``c``
(``K_*``), of the per-call point ``p`` (``P_*``) and of the warm start ``w`` (``W_*``), the
vectors' lengths and the relative guards of the denominators.

Scalar functions on three flat vectors, written in the subset numba compiles
(:mod:`hsv_components.jit`): the constants ``c`` (indices ``K_*``, built by
``ImcController._setup``), the per-call point ``p`` (``P_*``: the CDM coefficients at the
measured state and the constants of step 1) and the warm start ``w`` (``W_*``).  In plain
Python they are lists; the compiled law (:func:`~hsv_components.control.imc.law.law_evaluate`)
gets arrays.  No NaN is produced on purpose: the Python path raises where the state is outside
the models (the atmosphere), the compiled path then returns NaN, the caller sees it and re-runs
the call in Python for the error.
"""
from __future__ import annotations

from enum import IntFlag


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


# the bits of ImcFlag as ints (the compiled code reads these)
_F = ImcFlag
PHI_HIGH = int(_F.PHI_SATURATED_HIGH)
PHI_LOW = int(_F.PHI_SATURATED_LOW)
CAP = int(_F.MOMENT_CAP_ACTIVE)
CAP_INF = int(_F.MOMENT_CAP_INFEASIBLE)
SING = int(_F.ALPHA_REF_SINGULAR)
NOROOT = int(_F.ALPHA_REF_NO_REAL_ROOT)
CLAMP = int(_F.ALPHA_REF_CLAMPED)
T1 = int(_F.THRUST_EFFECTIVENESS_SMALL)
C10 = int(_F.C10_SMALL)
NOCONV = int(_F.FIXED_POINT_NOT_CONVERGED)
NEWTON_FB = int(_F.NEWTON_FALLBACK)
DE_HI = int(_F.ELEVATOR_ABOVE_LIMIT)
DE_LO = int(_F.ELEVATOR_BELOW_LIMIT)
PHI_HI_LIM = int(_F.FUEL_AIR_RATIO_ABOVE_LIMIT)
PHI_LO_LIM = int(_F.FUEL_AIR_RATIO_BELOW_LIMIT)
AR_ZERO = int(_F.ALPHA_REF_NEAR_ZERO)
ENGINE = int(_F.ENGINE_LIMIT_ACTIVE)

#: relative size of a denominator (of its nominal value) below which it is flagged singular
SINGULAR_REL = 1e-3
#: relative floor of a denominator (never divide by ~0)
FLOOR_REL = 1e-12

# ----------------------------------------------------------------------------------------
# The vectors
# ----------------------------------------------------------------------------------------
# constants c: the CDM (0..25, as the expressions below index them), its eta terms, the fits
(K_SM, K_SI, K_CBAR, K_GRAV, K_RE, K_CD_DE, K_CD_DE2, K_CL_DE, K_CM_DE, K_ZT,
 K_CT0, K_CTA, K_CTA2, K_CTA3, K_CTP, K_CTAP, K_CTA2P, K_CTA3P,
 K_CM0, K_CMA, K_CMA2, K_CL0, K_CLA, K_CD0, K_CDA, K_CDA2) = range(26)
K_TE, K_DE, K_LE, K_ME = 26, 29, 32, 35  # C_T^eta, C_D^eta, C_L^eta, C_M^eta (3 each)
K_S1, K_S3, K_P4, K_P5, K_P6, K_P7, K_FIT_ETA = 38, 39, 40, 41, 42, 43, 44  # eta: 3
K_GAIN = 47  # K1..K4
K_PHI_LO, K_PHI_HI, K_DE_LO, K_DE_HI, K_AR_LO, K_AR_HI = 51, 52, 53, 54, 55, 56
(K_HAS_CAP, K_CAP, K_EXACT, K_SAT, K_ETAC, K_FLEX, K_TOL, K_MAXIT, K_ATM, K_CURV,
 K_DIRECT) = range(57, 68)
#: length of the law's constant vector (:attr:`ImcController.kernel_constants`)
N_LAW_CONSTANTS = 68
# the point p
(P_MACH, P_GAMMA, P_ALPHA, P_K, P_V, P_SG, P_CG, P_C2, P_C3, P_C4, P_C6, P_C7,
 P_KZT, P_C10, P_INV, P_E1, P_E2, P_E3, P_CT0E, P_CD0E, P_CL0E, P_Q0, P_Q1, P_Q2,
 P_Q3, P_T0A, P_T1A, P_D0A, P_L0A, P_C8A, P_C9A, P_FLAGS, P_LO, P_HI, P_CAP_LO,
 P_CAP_HI, P_ENGINE_HI, P_BASE1, P_BASE2, P_MC6, P_DQ, P_KS1, P_KP4, P_KP5, P_KP6,
 P_DEN_SMALL, P_DEN_FLOOR, P_T1_SMALL, P_T1_FLOOR, P_FP_SMALL) = range(50)
#: length of the law's point vector (:func:`~hsv_components.control.imc.law.law_prepare`)
N_LAW_PARTS = 50
#: index of the velocity [m/s] in a point (the limit-aware law's governor needs it)
P_VELOCITY = P_V
#: the warm start w: indices of its entries and its length
W_WARM, W_DZ, W_SLOPE, W_AR, W_ARF = range(5)
N_WARM_START = 5
#: length of the law's output vector (the fields of ImcOutput in order)
N_LAW_OUTPUTS = 14
