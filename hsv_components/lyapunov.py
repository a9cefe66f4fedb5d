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
(:class:`hsv_components.controller.imc.ImcController`, both variants), and checks the claim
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
The sign-corrected compact CDM (:func:`hsv_components.cdm.compact_derivatives`) at the fixed h and
eta above, with the IMC law (saturation-aware step 1 and the 1 deg moment cap by default, i.e.
the controller the project flies; ``controller_options`` changes that) and either

* ``actuators="ideal"``: delta_e and phi are the law's commands (the elevator *not* clipped to
  +-15 deg, as in the thesis's analysis; phi inside [0.1, 1.1] because step 1 is
  saturation-aware), state (M, gamma, alpha, Q); or
* ``actuators="first_order"``: the lags of Eq. 3.6--3.7 (20 and 10 rad/s, position limits of
  Table 2.1, :func:`hsv_components.actuator.channel_derivative`), state (M, gamma, alpha, Q,
  delta_e, phi), the controller fed the actuator's phi (``phi_measured``).

alpha_r = alpha_r(M, gamma[, alpha]) and Q_r = Q_r(M, gamma, alpha[, phi]) are the controller's;
``alpha_r_dot`` and ``Q_r_dot`` are their derivatives *along the motion*, by central differences
of the controller's outputs at ``x +- dt f(x)`` (``dt`` = 1e-4 s): exact to O(dt^2) and including
every dependence (the moment cap makes alpha_r depend on alpha too).

The bounding constants (:func:`bounding_constants`)
---------------------------------------------------
Each inequality ``f_k(x) < b_k e_k(x)`` of the thesis (with the thesis's sign slips corrected,
each re-derived from the equations of motion, Eq. 2.2, as in
:func:`hsv_components.cdm.compact_derivatives`, applied to the term) is evaluated over a seeded dense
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
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Mapping, NamedTuple, Sequence

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve, minimize

from .actuator import ELEVATOR, FUEL_AIR_RATIO, channel_derivative
from .cdm import CdmModel, coefficient_groups, compact_coefficients, compact_derivatives
from .controller.imc import (DEFAULT_GAINS, TABLE_4_2_ALTITUDE_M, TABLE_4_3, ImcController,
                             ImcFlag, ImcGains, closed_loop_eigenvalues, fit_driver_functions,
                             routh_check, scenario_trims)
from .thesis import NOMINAL_MACH, SCENARIO_MACH_COMMANDS
from .units import DEG, FT

__all__ = [
    "OperatingRegion", "REGION", "ClosedLoop", "Signals", "CONSTANTS", "DEFINED_EXPECTED",
    "bounding_constants", "matrix_constants", "bound_matrix", "check_gains", "gain_search",
    "GAIN_GRID", "local_gain_search", "vdot_grid", "vdot_trajectories", "local_vdot_matrix",
    "algebra_checks", "lyapunov_report", "NEAR_MANIFOLD_OFFSETS",
]


# ----------------------------------------------------------------------------------------
# The operating region
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class OperatingRegion:
    """The operating region D of Theorem 1 (see the module docstring for the reasons).

    Attributes
    ----------
    mach, mach_ref : (lo, hi)
        Mach number and Mach command [-].
    gamma_rad : (lo, hi)
        Flight-path angle [rad].
    alpha_rad : (lo, hi)
        Angle of attack [rad].
    q_rad_s : (lo, hi)
        Pitch rate [rad/s].
    gamma_ref_rad : float
        Flight-path command [rad] (fixed).
    altitude_m : float
        Altitude [m] (fixed).
    """

    mach: tuple[float, float] = (NOMINAL_MACH, SCENARIO_MACH_COMMANDS[1])
    mach_ref: tuple[float, float] = (NOMINAL_MACH, SCENARIO_MACH_COMMANDS[1])
    gamma_rad: tuple[float, float] = (-0.5 * DEG, 0.5 * DEG)
    alpha_rad: tuple[float, float] = (-1.0 * DEG, 4.0 * DEG)
    q_rad_s: tuple[float, float] = (-2.0 * DEG, 2.0 * DEG)
    gamma_ref_rad: float = 0.0
    altitude_m: float = TABLE_4_2_ALTITUDE_M

    def __post_init__(self) -> None:
        for name in ("mach", "mach_ref", "gamma_rad", "alpha_rad", "q_rad_s"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"OperatingRegion.{name}={getattr(self, name)!r} is not allowed: "
                                 f"needs finite (lo, hi) with lo < hi")
        if not self.mach[0] > 0.0:
            raise ValueError(f"OperatingRegion.mach={self.mach!r} is not allowed: must be > 0")

    def contains(self, mach: float, gamma: float, alpha: float, q: float) -> bool:
        """Whether a state (M, gamma [rad], alpha [rad], Q [rad/s]) lies in D."""
        return (self.mach[0] <= mach <= self.mach[1]
                and self.gamma_rad[0] <= gamma <= self.gamma_rad[1]
                and self.alpha_rad[0] <= alpha <= self.alpha_rad[1]
                and self.q_rad_s[0] <= q <= self.q_rad_s[1])

    def to_dict(self) -> dict[str, Any]:
        """The region in SI and in degrees (JSON-able)."""
        d = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}
        d.update(gamma_deg=[v / DEG for v in self.gamma_rad],
                 alpha_deg=[v / DEG for v in self.alpha_rad],
                 q_deg_s=[v / DEG for v in self.q_rad_s], altitude_ft=self.altitude_m / FT,
                 max_abs_mach_error=max(abs(self.mach[1] - self.mach_ref[0]),
                                        abs(self.mach_ref[1] - self.mach[0])))
        return d


#: The region of this analysis: the thesis scenario (see the module docstring).
REGION = OperatingRegion()


# ----------------------------------------------------------------------------------------
# Closed loop: compact CDM + IMC at fixed altitude and eta
# ----------------------------------------------------------------------------------------
class Signals(NamedTuple):
    """The controller's signals and the plant's rates at one state (SI)."""

    alpha_ref: float  # alpha_r [rad]
    q_ref: float  # Q_r [rad/s]
    elevator: float  # delta_e applied to the plant [rad]
    phi: float  # phi applied to the plant [-]
    elevator_cmd: float  # delta_e of Eq. 4.82 [rad] (raw)
    phi_cmd: float  # phi of step 1 [-]
    delta_e_zeta: float  # 4.79 [rad]
    delta_e_psi: float  # 4.80 [rad]
    flags: int  # ImcFlag bits
    rates: tuple[float, float, float, float]  # (M_dot, gamma_dot, alpha_dot, Q_dot)


_ACTUATORS = ("ideal", "first_order")
_PHI_HIGH = int(ImcFlag.PHI_SATURATED_HIGH)
_PHI_LOW = int(ImcFlag.PHI_SATURATED_LOW)
_PHI_SAT = _PHI_HIGH | _PHI_LOW
_NOCONV = int(ImcFlag.FIXED_POINT_NOT_CONVERGED)
_CLAMP = int(ImcFlag.ALPHA_REF_CLAMPED)
_DE_OUT = int(ImcFlag.ELEVATOR_ABOVE_LIMIT | ImcFlag.ELEVATOR_BELOW_LIMIT)


class ClosedLoop:
    """The compact CDM (Eq. 4.8--4.12, sign-corrected) closed by the IMC law at fixed h and eta.

    Parameters
    ----------
    gains : ImcGains or 4 floats
        (K1, K2, K3, K4) [1/s].
    variant : {"thesis", "exact"}
        Controller variant (:class:`~hsv_components.controller.imc.ImcController`).
    cdm : CdmModel, optional
        Plant and design model; default the fitted CDM.
    region : OperatingRegion
        Supplies the altitude and gamma_r.
    eta_m : 3 floats, optional
        Frozen modal coordinates [m]; default the driver fits' ``eta_m`` (static deflection of
        the Table 4.2 trim).
    actuators : {"ideal", "first_order"}
        See the module docstring.
    controller_options : dict, optional
        Further :class:`ImcController` arguments (e.g. ``saturation_aware=False``).
    fits : DriverFits, optional
        Shared driver fits (default: fitted once for the CDM).

    Notes
    -----
    The controller's warm start makes consecutive evaluations cheaper; its result does not
    depend on it beyond the controller's tolerance (1e-13 rad).
    """

    def __init__(self, gains: Sequence[float] = DEFAULT_GAINS, variant: str = "thesis",
                 cdm: CdmModel | None = None, *, region: OperatingRegion = REGION,
                 eta_m: Sequence[float] | None = None, actuators: str = "ideal",
                 controller_options: Mapping[str, Any] | None = None, fits=None):
        if actuators not in _ACTUATORS:
            raise ValueError(f"actuators={actuators!r} is not allowed: choose one of {_ACTUATORS}")
        self.cdm = cdm if cdm is not None else _default_cdm()
        self.fits = fits if fits is not None else _fits_for(self.cdm)
        self.controller = ImcController(self.cdm, gains=gains, variant=variant, fits=self.fits,
                                        **dict(controller_options or {}))
        self.gains = self.controller.gains
        self.variant = variant
        self.region = region
        self.altitude_m = float(region.altitude_m)
        self.gamma_ref = float(region.gamma_ref_rad)
        self.eta = tuple(float(e) for e in (self.fits.eta_m if eta_m is None else eta_m))
        self.actuators = actuators
        self.n_states = 4 if actuators == "ideal" else 6

    def evaluate(self, x: Sequence[float], mach_ref: float) -> Signals:
        """Controller signals and plant rates at state ``x`` for the command ``mach_ref``.

        Parameters
        ----------
        x : 4 or 6 floats
            (M, gamma [rad], alpha [rad], Q [rad/s]) and, with first-order actuators, the
            elevator [rad] and phi positions.
        mach_ref : float
            M_r [-].

        Returns
        -------
        Signals
        """
        m, g, a, q = float(x[0]), float(x[1]), float(x[2]), float(x[3])
        if self.actuators == "ideal":
            out = self.controller.evaluate(m, g, a, q, self.altitude_m, self.eta, mach_ref,
                                           self.gamma_ref)
            de, phi = out.elevator_cmd_rad, out.fuel_air_ratio_cmd
        else:
            de, phi = float(x[4]), float(x[5])
            out = self.controller.evaluate(m, g, a, q, self.altitude_m, self.eta, mach_ref,
                                           self.gamma_ref, phi_measured=phi)
        rates = compact_derivatives(self.cdm, m, g, a, q, self.altitude_m, de, phi, self.eta)
        return Signals(out.alpha_ref_rad, out.q_ref_rad_s, de, phi, out.elevator_cmd_rad,
                       out.fuel_air_ratio_cmd, out.delta_e_zeta_rad, out.delta_e_psi_rad,
                       out.flags, rates)

    def rhs(self, t: float, x: Sequence[float], mach_ref: float) -> np.ndarray:
        """Closed-loop state derivative (``solve_ivp`` form; t unused)."""
        s = self.evaluate(x, mach_ref)
        if self.actuators == "ideal":
            return np.array(s.rates)
        return np.array((*s.rates, channel_derivative(ELEVATOR, float(x[4]), s.elevator_cmd),
                         channel_derivative(FUEL_AIR_RATIO, float(x[5]), s.phi_cmd)))

    def errors(self, x: Sequence[float], mach_ref: float,
               signals: Signals | None = None) -> np.ndarray:
        """(M - M_r, gamma - gamma_r, alpha - alpha_r, Q - Q_r) at ``x`` [-, rad, rad, rad/s]."""
        s = signals if signals is not None else self.evaluate(x, mach_ref)
        return np.array((x[0] - mach_ref, x[1] - self.gamma_ref, x[2] - s.alpha_ref,
                         x[3] - s.q_ref))

    def vdot(self, x: Sequence[float], mach_ref: float, dt: float = 1e-4) -> dict[str, Any]:
        """V (4.83) and V_dot (4.84) at ``x``, with alpha_r_dot, Q_r_dot along the motion.

        Parameters
        ----------
        x : 4 or 6 floats
            State (see :meth:`evaluate`).
        mach_ref : float
            M_r [-].
        dt : float
            Time step of the central difference along the closed-loop vector field [s].

        Returns
        -------
        dict
            ``V``, ``V_dot`` (angles in rad), ``V_dot_deg`` (the same candidate with the angle
            errors in degrees), ``terms`` (the four products of 4.84), ``errors``,
            ``error_rates``, ``alpha_ref_dot``, ``q_ref_dot``, ``signals``.
        """
        x = np.asarray(x, dtype=float)
        s = self.evaluate(x, mach_ref)
        f = self.rhs(0.0, x, mach_ref)
        e = self.errors(x, mach_ref, s)
        sp = self.evaluate(x + dt * f, mach_ref)
        sm = self.evaluate(x - dt * f, mach_ref)
        ard = (sp.alpha_ref - sm.alpha_ref) / (2.0 * dt)
        qrd = (sp.q_ref - sm.q_ref) / (2.0 * dt)
        ed = np.array((f[0], f[1], f[2] - ard, f[3] - qrd))
        terms = e * ed
        w = np.array((1.0, DEG**-2, DEG**-2, DEG**-2))
        return {"V": 0.5 * float(e @ e), "V_dot": float(terms.sum()),
                "V_dot_deg": float((w * terms).sum()), "terms": terms, "errors": e,
                "error_rates": ed, "alpha_ref_dot": ard, "q_ref_dot": qrd, "signals": s}


_CACHE: dict = {}


def _default_cdm() -> CdmModel:
    if "cdm" not in _CACHE:
        from .cdm_fit import fitted_cdm_model
        _CACHE["cdm"] = fitted_cdm_model()
    return _CACHE["cdm"]


def _fits_for(cdm: CdmModel):
    key = ("fits", id(cdm))
    if key not in _CACHE:
        _CACHE[key] = (cdm, fit_driver_functions(cdm))
    return _CACHE[key][1]


def _trims_for(cdm: CdmModel):
    key = ("trims", id(cdm))
    if key not in _CACHE:
        _CACHE[key] = (cdm, scenario_trims(cdm))
    return _CACHE[key][1]


def _nearest_trim_alpha(cdm: CdmModel, mach: float) -> float:
    trims = _trims_for(cdm)
    m = min(trims, key=lambda k: abs(k - mach))
    return trims[m].alpha_rad


# ----------------------------------------------------------------------------------------
# The bounding constants b1..b30
# ----------------------------------------------------------------------------------------
class _Constant(NamedTuple):
    equation: str
    printed: str  # the term as the thesis prints it
    evaluated: str  # the term evaluated here (sign-corrected)
    error: str  # "M", "gamma", "alpha": the error on the right-hand side
    note: str


#: The thirty inequalities: equation, printed term, evaluated (sign-corrected) term, error.
CONSTANTS: dict[int, _Constant] = {
    1: _Constant("4.90", "c0(a,M) - c0(a_r,M)", "c0(a) - c0(a_r)", "alpha", ""),
    2: _Constant("4.91", "c1(a,M) phi cos a - c1(a_r,M) phi cos a_r",
                 "c1(a) phi cos a - c1(a_r) phi cos a_r", "alpha", ""),
    3: _Constant("4.92", "[c2 de - c2 de_z] + [c3 de^2 - c3 de_z^2]",
                 "-c2 (de - de_z) - c3 (de^2 - de_z^2)", "alpha",
                 "SIGN 4.89: M_dot has -c2 de - c3 de^2. "
                 "de - de_z = (de_psi - de_z) - K4 (Q - Q_r)/c10 depends on Q - Q_r (and on K4): "
                 "it does not vanish at alpha = alpha_r"),
    4: _Constant("4.100", "c5(a) - c5(a_r)", "c5(a) - c5(a_r) (c5 with t0 sin a + l0)", "alpha",
                 ""),
    5: _Constant("4.101", "c1(a)/M phi sin a - c1(a_r)/M phi sin a_r",
                 "c1(a)/M phi sin a - c1(a_r)/M phi sin a_r", "alpha", ""),
    6: _Constant("4.102", "-c6 de + c6 de_z", "+c6 (de - de_z)", "alpha",
                 "SIGN 4.99: gamma_dot has +c6 de. Depends on Q - Q_r through de"),
    7: _Constant("4.110", "c6 de - c6 de_psi", "-c6 (de - de_psi) = c6 K4 (Q - Q_r)/c10", "alpha",
                 "SIGN 4.109: alpha_dot has -c6 de. The term is exactly proportional to Q - Q_r "
                 "and independent of alpha - alpha_r"),
    8: _Constant("4.117", "-rho M v_s S p7 / m", "-rho M v_s S p7 / m", "M",
                 "d(-k p7)/dM; a non-zero constant at fixed M"),
    9: _Constant("4.118", "c6 de_z rho v_s S l1 / (2 m)", "-c6 de_z rho v_s S l1 / (2 m)", "M",
                 "SIGN 4.59 (z2 has -M c6 de_z). Dimensionally not "
                 "d(M c6 de_z)/dM = rho M v_s S l1 de_z / m"),
    10: _Constant("4.119", "-2 M c7 cos(gamma)", "-2 M c7 cos(gamma)", "M", "d(-M^2 c7 cos g)/dM"),
    11: _Constant("4.121", "-qbar S s3 / (m v_s)  [term of z1]", "-k s3", "M", ""),
    12: _Constant("4.121", "-c2 de_z  [term of z1]", "+c2 de_z", "M", "SIGN 4.58"),
    13: _Constant("4.121", "-c3 de_z^2  [term of z1]", "+c3 de_z^2", "M",
                  "SIGN 4.58. z1's fourth term, c4 sin(gamma), has no constant: 4.121 drops it"),
    14: _Constant("4.124", "-qbar S p7 / (m v_s)  [term of z2]", "-k p7", "M", ""),
    15: _Constant("4.124", "+M c6 de_z  [term of z2]", "-M c6 de_z", "M", "SIGN 4.59"),
    16: _Constant("4.124", "c4 cos(gamma)  [term of z2]", "c4 cos(gamma)", "gamma", ""),
    17: _Constant("4.124", "-M^2 c7 cos(gamma)  [term of z2]", "-M^2 c7 cos(gamma)", "M", ""),
    18: _Constant("4.126", "-qbar S s1/(m v_s) + qbar S p6/(m v_s)", "k (p6 - s1)", "M",
                  "the constant part of the denominator of 4.70"),
    19: _Constant("4.127", "-rho M v_s S s3 / m", "-rho M v_s S s3 / m", "M", "d(-k s3)/dM"),
    20: _Constant("4.128", "-rho M v_s S d1 de_z / m", "+rho M v_s S d1 de_z / m", "M",
                  "SIGN 4.58"),
    21: _Constant("4.129", "-rho M v_s S d2 de_z^2 / m", "+rho M v_s S d2 de_z^2 / m", "M",
                  "SIGN 4.58"),
    22: _Constant("4.130", "-rho M v_s S s1 / m + rho M v_s S p6 / m", "rho M v_s S (p6 - s1) / m",
                  "M", ""),
    23: _Constant("4.131", "-c4 sin(gamma)", "-c4 sin(gamma)", "gamma",
                  "vanishes at gamma = 0 only because gamma_r = 0"),
    24: _Constant("4.132", "M^2 c7 sin(gamma)", "M^2 c7 sin(gamma)", "gamma", "as b23"),
    25: _Constant("4.133", "-c4 cos(gamma)", "-c4 cos(gamma)", "gamma", ""),
    26: _Constant("4.157", "-M^-2 c1 phi sin a", "-M^-2 c1(a) phi sin a", "alpha",
                  "a function of alpha, not of alpha - alpha_r"),
    27: _Constant("4.158", "rho v_s S t1 phi sin a / m", "rho v_s S t1(a) phi sin a / m", "alpha",
                  "a function of alpha, not of alpha - alpha_r"),
    28: _Constant("4.159", "rho v_s S l1 de_psi / (2 m)", "rho v_s S l1 de_psi / (2 m)", "M",
                  "4.154 prints it with '-' (from -c6 de_psi in 4.75); SIGN 4.75 makes it '+', "
                  "as 4.159"),
    29: _Constant("4.160", "M^-2 c4 cos(gamma) + c7 cos(gamma)",
                  "M^-2 c4 cos(gamma) + c7 cos(gamma)", "M", ""),
    30: _Constant("4.161", "c4/M sin(gamma) - c7 M sin(gamma)", "(c4/M - c7 M) sin(gamma)", "gamma",
                  "as b23"),
}

#: The constants that can be defined at all (their term vanishes with its error), as derived in
#: the module docstring; :func:`bounding_constants` decides it numerically and the tests compare.
DEFINED_EXPECTED: tuple[int, ...] = (1, 2, 4, 5, 23, 24, 30)

_ERR_INDEX = {"M": 0, "gamma": 1, "alpha": 2}
_DEFINED_REL = 1e-6  # max |f| on the zero set / max |f| over D below which f "vanishes"
_E_TINY = 1e-9  # |e| below which a sample does not enter the ratios


def _sample_region(loop: ClosedLoop, n: int, seed: int) -> dict[str, np.ndarray]:
    """Seeded sample of D with the controller's signals (see :func:`bounding_constants`)."""
    reg = loop.region
    rng = np.random.default_rng(seed)
    groups = ("uniform", "mach_equals_ref", "gamma_zero", "alpha_equals_ref", "near_alpha_ref")
    cols = {k: [] for k in ("M", "Mr", "g", "a", "q", "ar", "qr", "de", "dz", "dpsi", "phi",
                            "flags", "group")}
    ctl = loop.controller
    h, eta, gr = loop.altitude_m, loop.eta, loop.gamma_ref
    for i in range(n):
        grp = i % len(groups)
        m = rng.uniform(*reg.mach)
        mr = rng.uniform(*reg.mach_ref)
        g = rng.uniform(*reg.gamma_rad)
        a = rng.uniform(*reg.alpha_rad)
        q = rng.uniform(*reg.q_rad_s)
        if grp == 1:
            mr = min(max(m, reg.mach_ref[0]), reg.mach_ref[1])
            m = mr
        elif grp == 2:
            g = 0.0 if reg.gamma_rad[0] <= 0.0 <= reg.gamma_rad[1] else g
        if grp in (3, 4):
            # alpha = alpha_r(M, gamma, alpha): fixed point (the moment cap makes alpha_r depend
            # on alpha); kept only where it converges inside D_alpha
            aa = a
            ok = False
            for _ in range(12):
                out = ctl.evaluate(m, g, aa, q, h, eta, mr, gr)
                if abs(out.alpha_ref_rad - aa) < 1e-13:
                    ok = True
                    break
                aa = out.alpha_ref_rad
            if ok and reg.alpha_rad[0] <= aa <= reg.alpha_rad[1]:
                if grp == 3:
                    a = aa
                else:
                    a = aa + rng.choice((-1.0, 1.0)) * 10.0 ** rng.uniform(-6.0, -2.5)
                    a = min(max(a, reg.alpha_rad[0]), reg.alpha_rad[1])
            else:
                grp = 0
        _append_point(loop, cols, m, mr, g, a, q, grp)
    return _finish_sample(loop, cols)


_COLUMNS = ("M", "Mr", "g", "a", "q", "ar", "qr", "de", "dz", "dpsi", "phi", "flags", "group")


def _append_point(loop: ClosedLoop, cols: dict, m, mr, g, a, q, grp) -> None:
    out = loop.controller.evaluate(m, g, a, q, loop.altitude_m, loop.eta, mr, loop.gamma_ref)
    for k, v in zip(_COLUMNS, (m, mr, g, a, q, out.alpha_ref_rad, out.q_ref_rad_s,
                               out.elevator_cmd_rad, out.delta_e_zeta_rad, out.delta_e_psi_rad,
                               out.fuel_air_ratio_cmd, out.flags, grp)):
        cols[k].append(v)


def _finish_sample(loop: ClosedLoop, cols: dict) -> dict[str, np.ndarray]:
    h, eta = loop.altitude_m, loop.eta
    s = {k: np.array(v) for k, v in cols.items()}
    s["flags"] = s["flags"].astype(np.int64)
    s["group"] = s["group"].astype(np.int64)
    # CDM quantities at alpha and at alpha_r
    ca = np.array([compact_coefficients(loop.cdm, m, h, a, eta) for m, a in zip(s["M"], s["a"])])
    cr = np.array([compact_coefficients(loop.cdm, m, h, a, eta) for m, a in zip(s["M"], s["ar"])])
    s["c_a"], s["c_ar"] = ca.reshape(-1, 11), cr.reshape(-1, 11)
    s["t1_a"] = np.array([coefficient_groups(loop.cdm.coefficients, a, eta)[8] for a in s["a"]])
    return s


def _point_ratio(loop: ClosedLoop, kk: int, z: np.ndarray) -> float:
    """|f_k / e_k| at the point z = (M, M_r, gamma, alpha, Q) clipped to D (0 where |e| tiny)."""
    reg = loop.region
    lo = (reg.mach[0], reg.mach_ref[0], reg.gamma_rad[0], reg.alpha_rad[0], reg.q_rad_s[0])
    hi = (reg.mach[1], reg.mach_ref[1], reg.gamma_rad[1], reg.alpha_rad[1], reg.q_rad_s[1])
    m, mr, g, a, q = (min(max(float(v), l_), h_) for v, l_, h_ in zip(z, lo, hi))
    cols = {k: [] for k in _COLUMNS}
    _append_point(loop, cols, m, mr, g, a, q, 0)
    f, e = _terms(loop, _finish_sample(loop, cols))[kk]
    return float(abs(f[0] / e[0])) if abs(e[0]) > _E_TINY else 0.0


def _refine_sup(loop: ClosedLoop, kk: int, s: Mapping[str, np.ndarray], ratio: np.ndarray,
                idx: np.ndarray, starts: int) -> float:
    """Local maximisation (Nelder-Mead) of |f_k/e_k| from the best sample points."""
    reg = loop.region
    scale = np.array([np.ptp(reg.mach), np.ptp(reg.mach_ref), np.ptp(reg.gamma_rad),
                      np.ptp(reg.alpha_rad), np.ptp(reg.q_rad_s)])
    best = 0.0
    for j in idx[np.argsort(-ratio)[:starts]]:
        z0 = np.array([s["M"][j], s["Mr"][j], s["g"][j], s["a"][j], s["q"][j]])
        res = minimize(lambda u: -_point_ratio(loop, kk, z0 + u * scale), np.zeros(5),
                       method="Nelder-Mead",
                       options={"initial_simplex": np.vstack([np.zeros(5), 0.02 * np.eye(5)]),
                                "maxfev": 250, "xatol": 1e-7, "fatol": 1e-12})
        best = max(best, -float(res.fun))
    return best


def _terms(loop: ClosedLoop,
           s: Mapping[str, np.ndarray]) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """(f_k, e_k) arrays of the thirty inequalities (sign-corrected terms) over a sample."""
    cdm = loop.cdm
    veh, co = cdm.vehicle, cdm.coefficients
    _, _, rho, vs = cdm.atmosphere_state(loop.altitude_m)
    s_m = veh.reference_area_m2_m / veh.mass_kg_m  # S / m
    f = loop.fits
    m, g, a = s["M"], s["g"], s["a"]
    ca, cr = s["c_a"], s["c_ar"]
    de, dz, dpsi, phi = s["de"], s["dz"], s["dpsi"], s["phi"]
    c = [ca[:, i] for i in range(11)]
    k = 0.5 * rho * (m * vs) ** 2 * s_m / vs  # qbar S / (m v_s)
    rmvs = rho * m * vs * s_m  # rho M v_s S / m  = dk/dM
    e_m = m - s["Mr"]
    e_g = g - loop.gamma_ref
    e_a = a - s["ar"]
    c4, c7 = c[4], c[7]
    cg, sg = np.cos(g), np.sin(g)
    out = {
        1: (ca[:, 0] - cr[:, 0], e_a),
        2: (ca[:, 1] * phi * np.cos(a) - cr[:, 1] * phi * np.cos(s["ar"]), e_a),
        3: (-c[2] * (de - dz) - c[3] * (de * de - dz * dz), e_a),
        4: (ca[:, 5] - cr[:, 5], e_a),
        5: (ca[:, 1] / m * phi * np.sin(a) - cr[:, 1] / m * phi * np.sin(s["ar"]), e_a),
        6: (c[6] * (de - dz), e_a),
        7: (-c[6] * (de - dpsi), e_a),
        8: (-rmvs * f.p7, e_m),
        9: (-c[6] * dz * rho * vs * s_m * co.cl_de / 2.0, e_m),
        10: (-2.0 * m * c7 * cg, e_m),
        11: (-k * f.s3, e_m),
        12: (c[2] * dz, e_m),
        13: (c[3] * dz * dz, e_m),
        14: (-k * f.p7, e_m),
        15: (-m * c[6] * dz, e_m),
        16: (c4 * cg, e_g),
        17: (-m * m * c7 * cg, e_m),
        18: (k * (f.p6 - f.s1), e_m),
        19: (-rmvs * f.s3, e_m),
        20: (rmvs * co.cd_de * dz, e_m),
        21: (rmvs * co.cd_de2 * dz * dz, e_m),
        22: (rmvs * (f.p6 - f.s1), e_m),
        23: (-c4 * sg, e_g),
        24: (m * m * c7 * sg, e_g),
        25: (-c4 * cg, e_g),
        26: (-c[1] * phi * np.sin(a) / (m * m), e_a),
        27: (rho * vs * s_m * s["t1_a"] * phi * np.sin(a), e_a),
        28: (rho * vs * s_m * co.cl_de * dpsi / 2.0, e_m),
        29: (c4 * cg / (m * m) + c7 * cg, e_m),
        30: ((c4 / m - c7 * m) * sg, e_g),
    }
    return {kk: (np.asarray(v[0], dtype=float) * np.ones_like(m), np.asarray(v[1], dtype=float))
            for kk, v in out.items()}


def _mean_value_bounds(loop: ClosedLoop, s: Mapping[str, np.ndarray]) -> dict[int, float]:
    """Upper bounds of the defined constants by the mean value theorem (certificates).

    For ``f = g(a) - g(a_r)`` (times phi for b2, b5), ``|f/e| <= max |g'| (x phi_max)`` over
    the convex hull of alpha and the sampled alpha_r, on a grid of M (33) x alpha (601); for
    the gamma terms the closed forms ``c4`` (b23), ``max M^2 c7`` (b24),
    ``max |c4/M - c7 M|`` (b30).  The sampled value lies between 0.5x and 1x of these when
    the sample is dense (tested).
    """
    reg = loop.region
    cdm, h, eta = loop.cdm, loop.altitude_m, loop.eta
    a_lo = min(reg.alpha_rad[0], float(np.min(s["ar"])))
    a_hi = max(reg.alpha_rad[1], float(np.max(s["ar"])))
    alphas = np.linspace(a_lo, a_hi, 601)
    machs = np.linspace(reg.mach[0], reg.mach[1], 33)
    phi_max = float(np.max(np.abs(s["phi"])))
    slopes = {1: 0.0, 2: 0.0, 4: 0.0, 5: 0.0}
    c4 = c7 = 0.0
    m2c7 = b30 = 0.0
    for m in machs:
        c = np.array([compact_coefficients(cdm, m, h, a, eta) for a in alphas])
        da = np.diff(alphas)
        for k, g in ((1, c[:, 0]), (2, c[:, 1] * np.cos(alphas)), (4, c[:, 5]),
                     (5, c[:, 1] / m * np.sin(alphas))):
            slopes[k] = max(slopes[k], float(np.max(np.abs(np.diff(g) / da))))
        c4, c7 = float(c[0, 4]), float(c[0, 7])
        m2c7 = max(m2c7, m * m * c7)
        b30 = max(b30, abs(c4 / m - c7 * m))
    # the grid slope is a chord slope; 1 % covers its difference from the true max |g'|
    return {1: 1.01 * slopes[1], 2: 1.01 * slopes[2] * phi_max, 4: 1.01 * slopes[4],
            5: 1.01 * slopes[5] * phi_max, 23: c4, 24: m2c7, 30: b30}


def _stats(x: np.ndarray) -> dict[str, float]:
    return {"min": float(np.min(x)), "max": float(np.max(x)), "max_abs": float(np.max(np.abs(x)))}


def bounding_constants(gains: Sequence[float] = DEFAULT_GAINS, variant: str = "thesis", *,
                       cdm: CdmModel | None = None, region: OperatingRegion = REGION,
                       n_samples: int = 6000, seed: int = 4590, refine: int = 4,
                       controller_options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Numerical estimates of the bounding constants b1..b30 of thesis Eq. 4.90--4.161.

    Parameters
    ----------
    gains : 4 floats
        (K1, K2, K3, K4) [1/s] of the controller whose signals enter the terms.
    variant : {"thesis", "exact"}
        Controller variant.
    cdm : CdmModel, optional
        Default the fitted CDM.
    region : OperatingRegion
        D.
    n_samples : int
        Sample size (a fifth each: uniform, M = M_r, gamma = 0, alpha = alpha_r, alpha within
        1e-6 .. 3e-3 rad of alpha_r).
    seed : int
        Seed of the sample (the result is a deterministic function of the arguments).
    refine : int
        For each defined constant, local maximisations (Nelder-Mead over the five coordinates
        of D, 250 evaluations each) of |f/e| started from this many best sample points; 0: the
        sample supremum only.
    controller_options : dict, optional
        Further controller arguments.

    Returns
    -------
    dict
        ``constants``: ``{"b1": {...}, ...}`` with ``equation``, ``printed``, ``evaluated``,
        ``error``, ``note``, ``defined``, ``value`` (sup |f/e| over the sample and the
        refinement, None if not defined), ``value_sample`` (the sample's alone),
        ``signed_interval``, ``signed_feasible``, ``term_range`` (min/max/max_abs of f over D),
        ``max_abs_at_zero_error``, ``zero_set_samples``, ``edge_surrogate``, ``upper_bound``
        (defined constants: a mean-value-theorem certificate >= the true supremum, see
        :func:`_mean_value_bounds`; None otherwise), ``reason``; ``defined`` and
        ``not_defined`` (lists of k); ``sample`` (sizes, fraction of samples with phi saturated,
        alpha_r clamped, the elevator command beyond +-15 deg, the fixed point not converged;
        ranges of the errors); ``gains``, ``variant``, ``region``.
    """
    loop = ClosedLoop(gains, variant, cdm, region=region, controller_options=controller_options)
    s = _sample_region(loop, int(n_samples), int(seed))
    terms = _terms(loop, s)
    e_all = {"M": s["M"] - s["Mr"], "gamma": s["g"] - loop.gamma_ref, "alpha": s["a"] - s["ar"]}
    e_max = {"M": region.to_dict()["max_abs_mach_error"],
             "gamma": max(abs(region.gamma_rad[0] - loop.gamma_ref),
                          abs(region.gamma_rad[1] - loop.gamma_ref)),
             "alpha": float(np.max(np.abs(e_all["alpha"])))}
    certified = _mean_value_bounds(loop, s)
    consts: dict[str, Any] = {}
    defined, not_defined = [], []
    for kk, (fk, ek) in terms.items():
        meta = CONSTANTS[kk]
        zero = np.abs(ek) < 1e-13
        fmax = float(np.max(np.abs(fk)))
        fz = float(np.max(np.abs(fk[zero]))) if zero.any() else math.nan
        is_def = bool(zero.any() and fz <= _DEFINED_REL * max(fmax, 1e-300))
        use = np.abs(ek) > _E_TINY
        r = fk[use] / ek[use]
        pos, neg = ek[use] > 0.0, ek[use] < 0.0
        lo = float(np.max(r[pos])) if pos.any() else -math.inf
        hi = float(np.min(r[neg])) if neg.any() else math.inf
        sup_sample = float(np.max(np.abs(r))) if is_def else None
        value = sup_sample
        if is_def and refine > 0:
            value = max(sup_sample,
                        _refine_sup(loop, kk, s, np.abs(r), np.flatnonzero(use), refine))
        entry = {
            "equation": meta.equation, "printed": meta.printed, "evaluated": meta.evaluated,
            "error": meta.error, "note": meta.note, "defined": is_def,
            "value": value, "value_sample": sup_sample,
            "signed_interval": [lo, hi], "signed_feasible": bool(is_def and lo <= hi),
            "term_range": _stats(fk), "max_abs_at_zero_error": fz,
            "zero_set_samples": int(zero.sum()),
            "edge_surrogate": fmax / e_max[meta.error],
            "upper_bound": certified.get(kk),
            "reason": (f"vanishes with {meta.error} - {meta.error}_r; "
                       f"value = sup |f/e| over the sample"
                       if is_def else
                       f"does not vanish where {meta.error} - {meta.error}_r = 0 (max |term| there "
                       f"{fz:.3g}, term range [{float(np.min(fk)):.3g}, {float(np.max(fk)):.3g}]): "
                       f"no finite constant satisfies the inequality"),
        }
        consts[f"b{kk}"] = entry
        (defined if is_def else not_defined).append(kk)
    fl = s["flags"]
    sample = {
        "n": int(len(s["M"])),
        "groups": {g: int(np.sum(s["group"] == i)) for i, g in enumerate(
            ("uniform", "mach_equals_ref", "gamma_zero", "alpha_equals_ref", "near_alpha_ref"))},
        "phi_saturated_fraction": float(np.mean((fl & _PHI_SAT) != 0)),
        "alpha_ref_clamped_fraction": float(np.mean((fl & _CLAMP) != 0)),
        "elevator_beyond_limits_fraction": float(np.mean((fl & _DE_OUT) != 0)),
        "fixed_point_not_converged": int(np.sum((fl & _NOCONV) != 0)),
        "error_ranges": {"M": _stats(e_all["M"]), "gamma_rad": _stats(e_all["gamma"]),
                         "alpha_rad": _stats(e_all["alpha"]), "q_rad_s": _stats(s["q"] - s["qr"])},
        "alpha_ref_rad": _stats(s["ar"]), "error_maxima_used_for_edge": e_max,
    }
    return {"gains": list(loop.gains), "variant": variant, "region": region.to_dict(),
            "controller": _controller_summary(loop.controller), "constants": consts,
            "defined": defined, "not_defined": not_defined, "sample": sample, "seed": int(seed)}


def _controller_summary(ctl: ImcController) -> dict[str, Any]:
    return {"gains": list(ctl.gains), "variant": ctl.variant,
            "saturation_aware": ctl.saturation_aware, "moment_cap_deg": ctl.moment_cap_deg,
            "phi_limits": list(ctl.phi_limits),
            "alpha_ref_limits_rad": list(ctl.alpha_ref_limits_rad)}


# ----------------------------------------------------------------------------------------
# The bound matrix 4.175--4.210
# ----------------------------------------------------------------------------------------
_POLICIES = ("zero", "edge")


def matrix_constants(constants: Mapping[str, Any], policy: str = "zero") -> dict[int, float]:
    """The thirty numbers entering the bound matrix under a policy for the undefined ones.

    Parameters
    ----------
    constants : dict
        :func:`bounding_constants` result (or its ``"constants"`` entry).
    policy : {"zero", "edge"}
        ``"zero"``: undefined constants are 0 (the matrix with the defined constants only);
        ``"edge"``: undefined constants are their ``edge_surrogate``.

    Returns
    -------
    dict
        ``{k: b_k}`` for k = 1..30.
    """
    if policy not in _POLICIES:
        raise ValueError(f"policy={policy!r} is not allowed: choose one of {_POLICIES}")
    c = constants.get("constants", constants)
    out = {}
    for kk in range(1, 31):
        e = c[f"b{kk}"]
        if e["defined"]:
            out[kk] = float(e["value"])
        else:
            out[kk] = 0.0 if policy == "zero" else float(e["edge_surrogate"])
    return out


def bound_matrix(gains: Sequence[float], b: Mapping[int, float]) -> np.ndarray:
    """The bound matrix of thesis Eq. 4.175--4.210, transcribed literally.

    Parameters
    ----------
    gains : 4 floats
        (K1, K2, K3, K4) [1/s].
    b : mapping k -> b_k
        All thirty constants (see :func:`matrix_constants`).

    Returns
    -------
    ndarray (4, 4)
        Symmetric; order (M, gamma, alpha, Q).  Entries not listed by the thesis are 0.

    Notes
    -----
    ``D = -K1 + b11 + b12 + b13 + b18`` is the thesis's bound on the (denominator of alpha_r) /
    (M - M_r); it appears in denominators.  The M-alpha coupling ``(b1 + b2 + b3)/2`` of 4.95 is
    put by the thesis at (2, 1), the M-gamma position (4.176); transcribed as printed.  4.202
    starts with "=", read as "+".
    """
    k1, k2, k3, k4 = (float(v) for v in gains)
    missing = [kk for kk in range(1, 31) if kk not in b]
    if missing:
        raise ValueError(f"b lacks constants {missing}: all of b1..b30 are needed")
    bb = {kk: float(b[kk]) for kk in range(1, 31)}
    if not all(math.isfinite(v) for v in bb.values()):
        raise ValueError("b has non-finite entries: choose a policy for the undefined constants")
    b123 = bb[1] + bb[2] + bb[3]
    b456 = bb[4] + bb[5] + bb[6]
    b810 = bb[8] + bb[10]
    b14 = bb[14] + bb[15] + bb[17]
    b19 = bb[19] + bb[20] + bb[21] + bb[22]
    b2324 = bb[23] + bb[24]
    b7, b9, b16, b25 = bb[7], bb[9], bb[16], bb[25]
    b26, b27, b28, b29, b30 = bb[26], bb[27], bb[28], bb[29], bb[30]
    d = -k1 + bb[11] + bb[12] + bb[13] + bb[18]
    d2 = d * d
    m = np.zeros((4, 4))
    m[0, 0] = -k1  # 4.175
    m[1, 0] = m[0, 1] = b123 / 2.0  # 4.176-4.177
    m[1, 1] = -k2  # 4.178
    m[0, 2] = m[2, 0] = (  # 4.179-4.184
        -b810 * (4.0 * k1**2 - 30.0 * k1 * b123 - k1 * b9) / (2.0 * d)
        + k1**2 * (b16 - 8.0 * k2) / (32.0 * d2) - k1**2 * b14 / (8.0 * d2)
        - 4.0 * k1**2 * b14 * b19 / (2.0 * d2)
        + 15.0 * k1 * b123 * b14 * b19 / d2
        + 8.0 * k2 * d / (32.0 * d2))
    m[1, 2] = m[2, 1] = (  # 4.185-4.195
        b456 / 2.0 - (4.0 * k1 * k2 - 15.0 * k2 * b123) / (8.0 * d)
        - 4.0 * k1**2 * (8.0 * k2 + b16) * b19 / (2.0 * d2)
        + 15.0 * k1 * (8.0 * k2 + b16) * b19 * b123 / (2.0 * d2)
        - 15.0 * (8.0 * k2 + b16) * b19 * b123 / (8.0 * d2)
        + 15.0 * k2 * b2324 * d / (8.0 * d2)
        - 15.0 * b456 * b2324 * d / (8.0 * d2)
        + 225.0 * k2 * b25 * (-8.0 * k2 + b16) / (32.0 * d2)
        - 225.0 * b25 * b456 * (-8.0 * k2 + b16) / (32.0 * d2)
        + 15.0 * k2 * b25 * b14 / (8.0 * d2)
        - 15.0 * b25 * b456 * b14 / (8.0 * d2))
    m[2, 2] = (  # 4.196-4.200
        -k3 + b7 - (15.0 * b810 * b123**2 + b9 * b123) / (2.0 * d)
        - k1 * (b16 - 8.0 * k2) * b123 / (32.0 * d2) + k1 * b14 * b123 / (8.0 * d2)
        - 15.0 * b123**2 * b14 * b19 / (2.0 * d2)
        - b123 * 15.0 * b26 + k1 * b26 + 120.0 * k1 * b27 * b123
        + 225.0 * b27 * b123**2 - 60.0 * b28 * b123**2 - 4.0 * b29 * b123)
    m[0, 3] = m[3, 0] = ((-60.0 * k1**2 * b27 - 16.0 * k1**2 * b28) / 2.0  # 4.201-4.203
                         + 60.0 * k1 * b28 * b123 + 4.0 * k1 * b29 / 2.0)
    m[1, 3] = m[3, 1] = -225.0 * k2**2 * b30 / 2.0 + 225.0 * k2 * b30 * b456  # 4.204-4.205
    m[2, 3] = m[3, 2] = (  # 4.206-4.209
        0.5 - (b123 * 15.0 * b26 + k1 * b26 + 120.0 * k1 * b27 * b123) / 2.0
        + (225.0 * b27 * b123**2 - 60.0 * b28 * b123**2 - 4.0 * b29 * b123) / 2.0
        - 225.0 * b30 * b456**2 / 2.0 - (k3**2 - k3 * b7) / 2.0)
    m[3, 3] = -k4 - k3  # 4.210
    return m


def _matrix_summary(gains, b) -> dict[str, Any]:
    mat = bound_matrix(gains, b)
    ev = np.linalg.eigvalsh(0.5 * (mat + mat.T))
    d = -float(gains[0]) + b[11] + b[12] + b[13] + b[18]
    return {"matrix": mat.tolist(), "eigenvalues": [float(v) for v in ev],
            "max_eigenvalue": float(ev[-1]), "negative_definite": bool(ev[-1] < 0.0),
            "symmetric": bool(np.array_equal(mat, mat.T)), "denominator_D": d}


def _routh_margins(gains, cdm: CdmModel) -> dict[str, Any]:
    out = {}
    for mach, tr in _trims_for(cdm).items():
        r = routh_check(gains, cdm, tr.mach, tr.altitude_m, trim=tr)
        out[f"{mach:g}"] = {"a2_minus_K2": r["margin"], "stable": r["stable"],
                            "max_real_part": r["max_real_part"]}
    return {"per_mach": out, "stable_everywhere": all(v["stable"] for v in out.values())}


def check_gains(gains: Sequence[float], constants: Mapping[str, Any] | None = None, *,
                variant: str = "thesis", policy: str = "zero", cdm: CdmModel | None = None,
                n_samples: int = 6000, seed: int = 4590, linear: bool = True) -> dict[str, Any]:
    """The thesis's gain test: is the bound matrix (4.175--4.210) negative definite?

    Parameters
    ----------
    gains : 4 floats
        (K1, K2, K3, K4) [1/s].
    constants : dict, optional
        :func:`bounding_constants` result; default: computed for these gains and variant (the
        b's depend on the gains through the controller's signals).
    variant : {"thesis", "exact"}
        Used when ``constants`` is computed here.
    policy : {"zero", "edge"}
        The policy of the top-level entries; both are always reported under ``"policies"``.
    cdm : CdmModel, optional
    n_samples, seed : int
        Passed to :func:`bounding_constants` when ``constants`` is computed here.
    linear : bool
        Also report the reduced Routh check (:func:`~hsv_components.controller.imc.routh_check`)
        at the scenario trims, the truth the matrix should agree with.

    Returns
    -------
    dict
        ``gains``, ``policy``, ``matrix``, ``eigenvalues`` (ascending), ``max_eigenvalue``,
        ``negative_definite``, ``symmetric``, ``denominator_D``, ``policies`` (the same per
        policy), ``constants_gains`` (the gains the b's were computed with) and ``linear``.
    """
    if policy not in _POLICIES:
        raise ValueError(f"policy={policy!r} is not allowed: choose one of {_POLICIES}")
    cdm = cdm if cdm is not None else _default_cdm()
    if constants is None:
        constants = bounding_constants(gains, variant, cdm=cdm, n_samples=n_samples, seed=seed)
    pol = {p: _matrix_summary(gains, matrix_constants(constants, p)) for p in _POLICIES}
    out = {"gains": [float(v) for v in gains], "policy": policy, **pol[policy], "policies": pol,
           "constants_gains": constants.get("gains")}
    if linear:
        out["linear"] = _routh_margins(gains, cdm)
    return out


#: Gain grid of :func:`gain_search`: each of K1..K4 over these values [1/s] (2401 sets): a
#: factor-of-two ladder from 1/4 to 16, which spans the thesis's Table 4.3 (1, 7, 1, 4) and the
#: project's defaults (1, 1, 1, 4) with a decade of room either way.
GAIN_GRID: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)


def gain_search(constants: Mapping[str, Any], values: Sequence[float] = GAIN_GRID, *,
                policy: str = "zero", cdm: CdmModel | None = None, top: int = 10,
                linear: bool = True, local: bool = True,
                local_mach: float = NOMINAL_MACH) -> dict[str, Any]:
    """Grid search over K1..K4 for a negative definite bound matrix.

    Parameters
    ----------
    constants : dict
        :func:`bounding_constants` result; the b's are held fixed over the grid (the thesis
        treats them as gain-independent; :func:`lyapunov_report` re-checks the best set with
        its own b's).
    values : floats
        Grid values of each gain [1/s].
    policy : {"zero", "edge"}
    cdm : CdmModel, optional
        For the linear check of the gain sets found.
    top : int
        How many sets (most negative largest eigenvalue first) to return.
    linear : bool
        Also run the reduced Routh check on the sets found.
    local : bool
        Also compute the exact local quadratic form of V_dot (:func:`local_vdot_matrix`, the
        constants' variant, at ``local_mach``) for *every* negative definite set.
    local_mach : float
        Equilibrium of the local check.

    Returns
    -------
    dict
        ``grid``, ``policy``, ``n_candidates``, ``n_negative_definite``, ``found`` (list of
        ``{"gains", "max_eigenvalue", "linear"...}``), ``best`` (or None), and, with ``linear``,
        ``n_found_linearly_unstable``: how many of the *returned* sets the Routh check calls
        unstable (a negative definite matrix that certifies an unstable loop is no bound);
        with ``local``, ``local_check``: of all negative definite sets, how many have an
        indefinite exact local V_dot form (``n_local_vdot_indefinite``: the matrix claims
        V_dot < 0 where it is not) and how many are linearly unstable.
    """
    b = matrix_constants(constants, policy)
    vals = [float(v) for v in values]
    rows = []
    n = 0
    for k1 in vals:
        for k2 in vals:
            for k3 in vals:
                for k4 in vals:
                    n += 1
                    mat = bound_matrix((k1, k2, k3, k4), b)
                    ev = np.linalg.eigvalsh(mat)
                    if ev[-1] < 0.0:
                        rows.append(([k1, k2, k3, k4], float(ev[-1])))
    rows.sort(key=lambda r: r[1])
    cdm = cdm if cdm is not None else _default_cdm()
    found = []
    for g, mx in rows[:max(0, int(top))]:
        item = {"gains": g, "max_eigenvalue": mx}
        if linear:
            item["linear"] = _routh_margins(g, cdm)
        found.append(item)
    out = {"grid": vals, "policy": policy, "n_candidates": n, "n_negative_definite": len(rows),
           "found": found, "best": found[0] if found else None,
           "constants_gains": constants.get("gains")}
    if linear:
        out["n_found_linearly_unstable"] = sum(not f["linear"]["stable_everywhere"] for f in found)
    if local and rows:
        # is the "certified" V_dot really negative near the equilibrium? (exact local form)
        variant = constants.get("variant", "thesis")
        lv = [local_vdot_matrix(g, variant, local_mach, cdm=cdm) for g, _ in rows]
        out["local_check"] = {
            "mach_ref": local_mach, "variant": variant,
            "n_local_vdot_indefinite": sum(not r["V_dot_negative_definite"] for r in lv),
            "n_linearly_unstable": sum(not r["linearly_stable"] for r in lv),
            "n_checked": len(lv)}
    return out


def local_gain_search(values: Sequence[float] = GAIN_GRID, variant: str = "exact", *,
                      mach_refs: Sequence[float] = (NOMINAL_MACH, SCENARIO_MACH_COMMANDS[2], SCENARIO_MACH_COMMANDS[1]), cdm: CdmModel | None = None,
                      top: int = 10) -> dict[str, Any]:
    """Grid search over K1..K4 for gains making V_dot *really* negative definite near the manifold.

    The exact local quadratic form of V_dot (:func:`local_vdot_matrix`) is computed at the first
    of ``mach_refs`` for every set of the grid; the sets where it is negative definite are then
    checked at the others.  This is what a correct local version of the thesis's test would find.

    Parameters
    ----------
    values : floats
        Grid values of each gain [1/s].
    variant : {"thesis", "exact"}
        Controller variant (with "thesis" the equilibrium is not at e = 0, see
        :func:`local_vdot_matrix`).
    mach_refs : floats
        Equilibria (trim Machs) checked.
    cdm : CdmModel, optional
    top : int
        How many sets (most negative largest eigenvalue first) to return.

    Returns
    -------
    dict
        ``n_candidates``, ``n_linearly_stable`` (this 4-state loop, ideal actuators, first Mach),
        ``n_negative_definite`` (rad) and ``n_negative_definite_deg`` (angle errors in degrees),
        both at the first Mach; ``n_negative_definite_all_machs``; ``found`` (the best sets with
        their largest eigenvalue per Mach), ``best`` (or None).
    """
    cdm = cdm if cdm is not None else _default_cdm()
    vals = [float(v) for v in values]
    m0 = float(mach_refs[0])
    rows = []
    n = n_st = n_deg = 0
    for k1 in vals:
        for k2 in vals:
            for k3 in vals:
                for k4 in vals:
                    n += 1
                    r = local_vdot_matrix((k1, k2, k3, k4), variant, m0, cdm=cdm)
                    n_st += r["linearly_stable"]
                    n_deg += r["V_dot_negative_definite_deg"]
                    if r["V_dot_negative_definite"]:
                        rows.append(([k1, k2, k3, k4], r["symmetric_part_eigenvalues"][-1]))
    rows.sort(key=lambda r: r[1])
    found = []
    for g, mx in rows:
        per = {f"{m0:g}": mx}
        for m in mach_refs[1:]:
            per[f"{float(m):g}"] = local_vdot_matrix(g, variant, float(m), cdm=cdm)[
                "symmetric_part_eigenvalues"][-1]
        found.append({"gains": g, "max_eigenvalue": per,
                      "all_negative": all(v < 0.0 for v in per.values())})
    good = [f for f in found if f["all_negative"]]
    return {"grid": vals, "variant": variant, "mach_refs": [float(m) for m in mach_refs],
            "n_candidates": n, "n_linearly_stable": int(n_st), "n_negative_definite": len(rows),
            "n_negative_definite_deg": int(n_deg), "n_negative_definite_all_machs": len(good),
            "found": found[:max(0, int(top))], "best": good[0] if good else None}


# ----------------------------------------------------------------------------------------
# Independent check: V_dot on a grid, along trajectories, and its local quadratic form
# ----------------------------------------------------------------------------------------
def _bound_value(mat: np.ndarray, e: np.ndarray) -> float:
    a = np.abs(e)
    return float(a @ mat @ a)


_FLAG_NAMES = ("PHI_SATURATED_HIGH", "PHI_SATURATED_LOW", "MOMENT_CAP_ACTIVE",
               "MOMENT_CAP_INFEASIBLE", "ALPHA_REF_CLAMPED", "ELEVATOR_ABOVE_LIMIT",
               "ELEVATOR_BELOW_LIMIT")


def _flag_shares(flags: np.ndarray, pos: np.ndarray) -> dict[str, Any]:
    out = {}
    for name in _FLAG_NAMES:
        f = (flags & int(ImcFlag[name])) != 0
        out[name] = {"overall": float(np.mean(f)),
                     "where_positive": float(np.mean(f[pos])) if pos.any() else None}
    return out


def _fraction(x: np.ndarray, sel: np.ndarray) -> float | None:
    return float(np.mean(x[sel])) if sel.any() else None


def _where_positive(rows: np.ndarray, pos: np.ndarray, sat: np.ndarray,
                    terms: np.ndarray) -> dict[str, Any]:
    """Where V_dot > 0: by |M - M_r| band, phi saturation and the largest positive term."""
    em = np.abs(rows[:, 0])
    bands = [0.0, 1e-3, 1e-2, 0.1, 0.5, 1.0, np.inf]
    by_band = {}
    for lo, hi in zip(bands[:-1], bands[1:]):
        sel = (em >= lo) & (em < hi)
        if sel.any():
            by_band[f"{lo:g}..{hi:g}"] = {"n": int(sel.sum()),
                                          "fraction_positive": float(np.mean(pos[sel]))}
    names = ("M", "gamma", "alpha", "Q")
    dom = {}
    if pos.any():
        idx = np.argmax(terms[pos], axis=1)
        dom = {names[i]: float(np.mean(idx == i)) for i in range(4)}
    return {
        "by_abs_mach_error": by_band,
        "phi_saturated": {"n": int(sat.sum()), "fraction_positive": _fraction(pos, sat)},
        "phi_unsaturated": {"n": int((~sat).sum()), "fraction_positive": _fraction(pos, ~sat)},
        "largest_term_where_positive": dom,
        "mach_error_sign_where_positive": {"positive": _fraction(rows[:, 0] > 0, pos)},
    }


def vdot_grid(gains: Sequence[float] = DEFAULT_GAINS, variant: str = "thesis", *,
              cdm: CdmModel | None = None, region: OperatingRegion = REGION, n_per_axis: int = 5,
              constants: Mapping[str, Any] | None = None,
              controller_options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """V_dot (4.84) of the closed loop (ideal actuators) on a grid of D.

    Parameters
    ----------
    gains : 4 floats
    variant : {"thesis", "exact"}
    cdm : CdmModel, optional
    region : OperatingRegion
    n_per_axis : int
        Points per axis of (M, M_r, gamma, alpha, Q), end points included (n^5 points).
    constants : dict, optional
        :func:`bounding_constants` result: when given, the bound |e|^T B |e| (policy "zero") is
        compared with V_dot at every point (``bound_violated_fraction``).
    controller_options : dict, optional

    Returns
    -------
    dict
        ``n``, ``fraction_positive`` (rad), ``fraction_positive_deg`` (angle errors in degrees),
        ``max_V_dot``, ``min_V_dot``, ``where`` (see the source), ``flags`` (share of each
        controller flag overall and where V_dot > 0), ``example_positive`` (the state
        of the largest V_dot), ``fraction_phi_saturated``, ``fraction_elevator_beyond_limits``
        and, with ``constants``, ``bound_violated_fraction`` (V_dot above the bound) and the same
        over the phi-unsaturated points.
    """
    loop = ClosedLoop(gains, variant, cdm, region=region, controller_options=controller_options)
    n = max(2, int(n_per_axis))
    ax = [np.linspace(*rng, n) for rng in (region.mach, region.mach_ref, region.gamma_rad,
                                            region.alpha_rad, region.q_rad_s)]
    mat = None
    if constants is not None:
        mat = bound_matrix(loop.gains, matrix_constants(constants, "zero"))
    rows, vd, vdd, terms, sat, deo, viol, flags = [], [], [], [], [], [], [], []
    for m in ax[0]:
        for mr in ax[1]:
            for g in ax[2]:
                for a in ax[3]:
                    for q in ax[4]:
                        r = loop.vdot((m, g, a, q), mr)
                        rows.append(r["errors"])
                        vd.append(r["V_dot"])
                        vdd.append(r["V_dot_deg"])
                        terms.append(r["terms"])
                        fl = r["signals"].flags
                        flags.append(fl)
                        sat.append((fl & _PHI_SAT) != 0)
                        deo.append((fl & _DE_OUT) != 0)
                        if mat is not None:
                            viol.append(r["V_dot"] > _bound_value(mat, r["errors"]))
    rows, vd, vdd = np.array(rows), np.array(vd), np.array(vdd)
    terms, sat = np.array(terms), np.array(sat)
    pos = vd > 0.0
    i = int(np.argmax(vd))
    out = {
        "gains": list(loop.gains), "variant": variant, "n_per_axis": n, "n": int(vd.size),
        "fraction_positive": float(np.mean(pos)),
        "fraction_positive_deg": float(np.mean(vdd > 0.0)),
        "max_V_dot": float(vd.max()), "min_V_dot": float(vd.min()),
        "where": _where_positive(rows, pos, sat, terms),
        "flags": _flag_shares(np.array(flags, dtype=np.int64), pos),
        "example_positive": {"errors": rows[i].tolist(), "V_dot": float(vd[i]),
                             "terms": terms[i].tolist()},
        "fraction_phi_saturated": float(np.mean(sat)),
        "fraction_elevator_beyond_limits": float(np.mean(deo)),
    }
    if mat is not None:
        viol = np.array(viol)
        out["bound_violated_fraction"] = float(np.mean(viol))
        out["bound_violated_fraction_unsaturated"] = _fraction(viol, ~sat)
    return out


def _on_manifold(loop: ClosedLoop, mach: float, gamma: float, mach_ref: float,
                 alpha0: float) -> tuple[float, float]:
    """(alpha, Q) with alpha = alpha_r and Q = Q_r at (M, gamma) (fixed point in alpha)."""
    a = alpha0
    extra = (0.0, 0.5) if loop.n_states == 6 else ()
    for _ in range(60):
        s = loop.evaluate((mach, gamma, a, 0.0) + extra, mach_ref)
        if abs(s.alpha_ref - a) < 1e-15:
            break
        a = s.alpha_ref
    return a, s.q_ref


#: Initial offsets of the near-manifold trajectories: (M - M_r, gamma [rad], alpha - alpha_r
#: [rad], Q - Q_r [rad/s]).  Mach errors stay below the throttle headroom (~1e-3 at M 8.89, where
#: the trim phi is 0.95 of at most 1.1), so phi is not saturated at the start.
NEAR_MANIFOLD_OFFSETS: tuple[tuple[float, float, float, float], ...] = (
    (3e-4, 0.02 * DEG, 0.05 * DEG, 0.05 * DEG),
    (-3e-4, -0.02 * DEG, -0.05 * DEG, 0.05 * DEG),
    (3e-4, -0.02 * DEG, 0.05 * DEG, -0.05 * DEG),
    (-3e-4, 0.02 * DEG, -0.05 * DEG, -0.05 * DEG),
)


def _trajectory(loop: ClosedLoop, x0: np.ndarray, mach_ref: float, t_end: float, n_out: int,
                rtol: float) -> dict[str, Any]:
    def leave(t, x, mr):
        # a wide envelope (Table 2.2 alpha, 5x the region's gamma and Q): the run ends there
        return min(x[2] - (-5.0 * DEG), 10.0 * DEG - x[2], 2.5 * DEG - abs(x[1]),
                   10.0 * DEG - abs(x[3]))

    leave.terminal = True
    t_eval = np.linspace(0.0, t_end, n_out)
    scale = np.array([1e-4, 1e-5, 1e-5, 1e-5, 1e-5, 1e-4][:loop.n_states])
    sol = solve_ivp(loop.rhs, (0.0, t_end), x0, method="RK45", t_eval=t_eval, args=(mach_ref,),
                    rtol=rtol, atol=scale * 1e-3, events=leave, max_step=0.5)
    v, vd, inside = [], [], []
    for k in range(sol.t.size):
        x = sol.y[:, k]
        r = loop.vdot(x, mach_ref)
        v.append(r["V"])
        vd.append(r["V_dot"])
        inside.append(loop.region.contains(x[0], x[1], x[2], x[3]))
    v, vd = np.array(v), np.array(vd)
    pos = vd > 0.0
    # increments of V below 1e-12 V(0) are the integrator's and round-off noise (V -> 1e-20)
    dv = np.diff(v)
    dv = np.where(np.abs(dv) <= 1e-12 * v[0], 0.0, dv)
    first_pos = float(sol.t[np.argmax(pos)]) if pos.any() else None
    return {
        "t_end_s": float(sol.t[-1]), "completed": bool(sol.status == 0),
        "left_envelope": bool(sol.status == 1), "nfev": int(sol.nfev),
        "V0": float(v[0]), "V_end": float(v[-1]),
        "V_ratio": float(v[-1] / v[0]) if v[0] > 0 else None,
        "V_max": float(v.max()), "fraction_V_dot_positive": float(np.mean(pos)),
        "max_V_dot": float(vd.max()), "first_time_V_dot_positive_s": first_pos,
        "V_monotone_decreasing": bool(np.all(dv <= 0.0)),
        "fraction_steps_V_increases": float(np.mean(dv > 0.0)) if dv.size else 0.0,
        "left_region": bool(not all(inside)),
        "final_errors": loop.errors(sol.y[:, -1], mach_ref).tolist(),
    }


def vdot_trajectories(gains: Sequence[float] = DEFAULT_GAINS, variant: str = "thesis", *,
                      cdm: CdmModel | None = None, region: OperatingRegion = REGION,
                      actuators: str = "ideal", mach_refs: Sequence[float] = (8.9, 9.5, 10.49),
                      offsets: Sequence[Sequence[float]] = NEAR_MANIFOLD_OFFSETS,
                      n_region: int = 4, seed: int = 84, t_end_s: float = 20.0,
                      t_end_region_s: float = 60.0, n_out: int = 401, rtol: float = 1e-8,
                      controller_options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """V and V_dot along closed-loop trajectories of the compact CDM + IMC.

    Two families: from the manifold (alpha = alpha_r, Q = Q_r at M_r + dM, gamma) plus the
    small ``offsets`` at each ``mach_refs``; and ``n_region`` seeded uniform initial states of D
    with seeded commands M_r in D (up to the full 1.61 step).

    Parameters
    ----------
    gains : 4 floats
    variant : {"thesis", "exact"}
    cdm : CdmModel, optional
    region : OperatingRegion
    actuators : {"ideal", "first_order"}
    mach_refs : floats
        Commands of the near-manifold family (default just inside D_M, so that the offset
        starts lie in D).
    offsets : 4-tuples
        (M - M_r, gamma, alpha - alpha_r, Q - Q_r) at the start [-, rad, rad, rad/s].
    n_region : int
        Number of uniform initial states of D.
    seed : int
    t_end_s, t_end_region_s : float
        Horizons of the two families [s].
    n_out : int
        Output points per trajectory (V, V_dot are evaluated there).
    rtol : float
        Relative tolerance of ``solve_ivp`` (RK45).
    controller_options : dict, optional

    Returns
    -------
    dict
        ``near_manifold`` and ``region``: lists of per-trajectory summaries (``V0``, ``V_end``,
        ``V_ratio``, ``fraction_V_dot_positive``, ``max_V_dot``, ``V_monotone_decreasing``,
        ``left_envelope``, ``left_region``, ...) and ``summary`` per family.
    """
    loop = ClosedLoop(gains, variant, cdm, region=region, actuators=actuators,
                      controller_options=controller_options)
    near = []
    for mr in mach_refs:
        a0 = _nearest_trim_alpha(loop.cdm, mr)
        for off in offsets:
            m0 = mr + off[0]
            g0 = loop.gamma_ref + off[1]
            a_m, q_m = _on_manifold(loop, m0, g0, mr, a0)
            x0 = [m0, g0, a_m + off[2], q_m + off[3]]
            if loop.n_states == 6:
                s = loop.evaluate(x0 + [0.0, 0.5], mr)
                x0 += [s.elevator_cmd, s.phi_cmd]
                s = loop.evaluate(x0, mr)
                x0[4] = s.elevator_cmd
            r = _trajectory(loop, np.array(x0, dtype=float), mr, t_end_s, n_out, rtol)
            r.update(mach_ref=mr, offset=list(off))
            near.append(r)
    rng = np.random.default_rng(seed)
    far = []
    for _ in range(int(n_region)):
        x0 = [rng.uniform(*region.mach), rng.uniform(*region.gamma_rad),
              rng.uniform(*region.alpha_rad), rng.uniform(*region.q_rad_s)]
        mr = float(rng.uniform(*region.mach_ref))
        if loop.n_states == 6:
            s = loop.evaluate(x0 + [0.0, 0.5], mr)
            x0 += [min(max(s.elevator_cmd, ELEVATOR.position_min), ELEVATOR.position_max),
                   min(max(s.phi_cmd, FUEL_AIR_RATIO.position_min), FUEL_AIR_RATIO.position_max)]
        r = _trajectory(loop, np.array(x0, dtype=float), mr, t_end_region_s, n_out, rtol)
        r.update(mach_ref=mr, initial_state=list(x0))
        far.append(r)

    def summary(rs):
        if not rs:
            return {}
        return {"n": len(rs), "all_V_decrease": all(r["V_monotone_decreasing"] for r in rs),
                "n_V_monotone_decreasing": sum(r["V_monotone_decreasing"] for r in rs),
                "n_V_end_below_V0": sum(r["V_end"] < r["V0"] for r in rs),
                "n_left_envelope": sum(r["left_envelope"] for r in rs),
                "n_left_region": sum(r["left_region"] for r in rs),
                "fraction_V_dot_positive": float(np.mean([r["fraction_V_dot_positive"]
                                                           for r in rs])),
                "max_V_ratio": max((r["V_ratio"] or 0.0) for r in rs)}

    return {"gains": list(loop.gains), "variant": variant, "actuators": actuators,
            "near_manifold": near, "region": far,
            "summary": {"near_manifold": summary(near), "region": summary(far)}}


def local_vdot_matrix(gains: Sequence[float] = DEFAULT_GAINS, variant: str = "thesis",
                      mach_ref: float = NOMINAL_MACH, *, cdm: CdmModel | None = None,
                      region: OperatingRegion = REGION,
                      controller_options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The exact local quadratic form of V_dot at the closed-loop equilibrium (ideal actuators).

    With x the state, e(x) the errors (a triangular change of coordinates with unit diagonal),
    ``A = df/dx`` and ``T = de/dx`` at the equilibrium x*, the error dynamics are
    ``e_dot ~ A_e (e - e*)`` with ``A_e = T A T^-1``, so near x* with e* = 0,
    ``V_dot ~ e^T A_e e``: negative definite only if the symmetric part of ``A_e`` is.

    Parameters
    ----------
    gains : 4 floats
    variant : {"thesis", "exact"}
    mach_ref : float
        Command (and trim) Mach number.
    cdm : CdmModel, optional
    region : OperatingRegion
    controller_options : dict, optional

    Returns
    -------
    dict
        ``equilibrium`` (state), ``equilibrium_errors`` (e*: non-zero for the fitted law),
        ``equilibrium_residual``, ``eigenvalues_A`` (linear stability of this 4-state loop),
        ``A_e``, ``symmetric_part_eigenvalues`` (angles in rad) and ``_deg`` (angle errors in
        degrees in V), ``V_dot_negative_definite`` / ``_deg``, ``worst_direction`` (unit error
        vector of the largest eigenvalue).
    """
    loop = ClosedLoop(gains, variant, cdm, region=region, controller_options=controller_options)
    a0 = _nearest_trim_alpha(loop.cdm, mach_ref)

    def f(x):
        return loop.rhs(0.0, x, mach_ref)

    sc = np.array([1e-3, 1e-4, 1e-4, 1e-4])
    sol = fsolve(lambda z: f(z * sc) / sc, np.array([mach_ref, 0.0, a0, 0.0]) / sc, xtol=1e-13,
                 full_output=True)
    xs = sol[0] * sc
    res = f(xs)
    h = np.array([1e-6, 1e-7, 1e-7, 1e-7])
    a_mat = np.zeros((4, 4))
    t_mat = np.zeros((4, 4))
    for j in range(4):
        dx = np.zeros(4)
        dx[j] = h[j]
        a_mat[:, j] = (f(xs + dx) - f(xs - dx)) / (2.0 * h[j])
        t_mat[:, j] = (loop.errors(xs + dx, mach_ref)
                       - loop.errors(xs - dx, mach_ref)) / (2.0 * h[j])
    a_e = t_mat @ a_mat @ np.linalg.inv(t_mat)
    sym = 0.5 * (a_e + a_e.T)
    w = np.diag([1.0, DEG**-2, DEG**-2, DEG**-2])
    sym_deg = 0.5 * (w @ a_e + (w @ a_e).T)
    ev, vec = np.linalg.eigh(sym)
    ev_deg = np.linalg.eigvalsh(sym_deg)
    ea = np.linalg.eigvals(a_mat)
    ea = ea[np.argsort(-ea.real)]
    return {
        "gains": list(loop.gains), "variant": variant, "mach_ref": mach_ref,
        "equilibrium": xs.tolist(), "equilibrium_errors": loop.errors(xs, mach_ref).tolist(),
        "equilibrium_residual": float(np.max(np.abs(res / sc))),
        "eigenvalues_A": [[float(z.real), float(z.imag)] for z in ea],
        "linearly_stable": bool(ea[0].real < 0.0),
        "A_e": a_e.tolist(), "T": t_mat.tolist(),
        "symmetric_part_eigenvalues": [float(v) for v in ev],
        "symmetric_part_eigenvalues_deg": [float(v) for v in ev_deg],
        "V_dot_negative_definite": bool(ev[-1] < 0.0),
        "V_dot_negative_definite_deg": bool(ev_deg[-1] < 0.0),
        "worst_direction": vec[:, -1].tolist(),
    }


# ----------------------------------------------------------------------------------------
# Checks of single steps of the thesis's algebra
# ----------------------------------------------------------------------------------------
def algebra_checks(gains: Sequence[float] = DEFAULT_GAINS, variant: str = "thesis", *,
                   cdm: CdmModel | None = None, region: OperatingRegion = REGION,
                   n_samples: int = 2000, seed: int = 12,
                   controller_options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Numerical checks of individual steps of Section 4.5 over a sample of D.

    Parameters
    ----------
    gains, variant, cdm, region, n_samples, seed, controller_options
        As for :func:`bounding_constants`.

    Returns
    -------
    dict
        * ``manifold_identities``: the residuals of the identities the decomposition assumes --
          ``M_dot_rho + K1 (M - M_r)`` (4.88), ``gamma_dot_rho + K2 (gamma - gamma_r)`` (4.98),
          ``alpha_dot_rho + K3 (alpha - alpha_r)`` (4.108), ``Q_dot + K4 (Q - Q_r)`` (4.152),
          with ``X_rho`` the rate at alpha = alpha_r, delta_e = delta_e_zeta (same phi);
          max |.| over D, over the phi-unsaturated samples, and the fraction of D where phi is
          saturated (there the first two identities fail by design of the saturated step 1);
        * ``eq_4_124_minus_8K2``: ``-M K2 e_g <= -8 K2 e_g`` fails for e_g < 0; the largest
          violation over D;
        * ``eq_4_121_dropped_term``: range of ``c4 sin(gamma)`` (a term of z1 without a constant);
        * ``throttle_against_mach_error``: of the samples with |M - M_r| > 0.01, the fraction
          where step 1 saturates phi at the bound that drives M *away* from M_r (upper bound
          with M > M_r or lower bound with M < M_r).  With the "thesis" variant this happens
          where the denominator of 4.70 has changed sign (alpha_r of 4.70 then clamps and the
          t1 fit of 4.71 changes sign);
        * ``alpha_ref_denominator``: the true denominator of 4.70, ``z1 - k s1 + k p6`` (fits,
          corrected signs) over D, against the thesis's bound form
          ``(-K1 + b11 + b12 + b13 + b18)(M - M_r)``, which vanishes at M = M_r; the fraction of
          D where the true one changes sign relative to its value at M = M_r (4.70 singular);
        * ``partials``: the controller's true partial derivatives over D (central differences):
          d alpha_r/dM, d alpha_r/d gamma, d Q_r/d alpha (thesis 4.156: -K3), d Q_r/dM,
          d Q_r/d gamma.
    """
    loop = ClosedLoop(gains, variant, cdm, region=region, controller_options=controller_options)
    k1, k2, k3, k4 = loop.gains
    c = loop.cdm
    h, eta = loop.altitude_m, loop.eta
    fits = loop.fits
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(int(n_samples)):
        m, mr = rng.uniform(*region.mach), rng.uniform(*region.mach_ref)
        g = rng.uniform(*region.gamma_rad)
        a = rng.uniform(*region.alpha_rad)
        q = rng.uniform(*region.q_rad_s)
        x = np.array([m, g, a, q])
        s = loop.evaluate(x, mr)
        md_r, gd_r, _, _ = compact_derivatives(c, m, g, s.alpha_ref, q, h, s.delta_e_zeta, s.phi,
                                               eta)
        # alpha_dot with Q = Q_r (delta_e -> delta_e_psi), the "alpha_dot_rho" of 4.106
        _, _, ad_r, _ = compact_derivatives(c, m, g, a, s.q_ref, h, s.delta_e_psi, s.phi, eta)
        cc = compact_coefficients(c, m, h, a, eta)
        k = cc[1] / coefficient_groups(c.coefficients, a, eta)[8]  # qbar S/(m v_s)
        z1 = -k1 * (m - mr) - k * fits.s3 + cc[2] * s.delta_e_zeta + cc[3] * s.delta_e_zeta**2 \
            + cc[4] * math.sin(g)
        den = z1 - k * fits.s1 + k * fits.p6
        z1_0 = z1 + k1 * (m - mr)  # the same at M = M_r (de_zeta held)
        den_0 = z1_0 - k * fits.s1 + k * fits.p6
        # partial derivatives of the controller's references (central differences)
        part = []
        for j, hj in ((0, 1e-5), (1, 1e-6), (2, 1e-6)):
            dx = np.zeros(4)
            dx[j] = hj
            sp, sm = loop.evaluate(x + dx, mr), loop.evaluate(x - dx, mr)
            part.append(((sp.alpha_ref - sm.alpha_ref) / (2 * hj),
                         (sp.q_ref - sm.q_ref) / (2 * hj)))
        rows.append((m - mr, g, a - s.alpha_ref, q - s.q_ref,
                     md_r + k1 * (m - mr), gd_r + k2 * (g - loop.gamma_ref),
                     ad_r + k3 * (a - s.alpha_ref), s.rates[3] + k4 * (q - s.q_ref),
                     (s.flags & _PHI_SAT) != 0, cc[4] * math.sin(g), den, den_0,
                     part[0][0], part[1][0], part[2][0], part[0][1], part[1][1], part[2][1],
                     (m - 8.0) * k2 * (g - loop.gamma_ref),
                     float((s.flags & _PHI_HIGH) != 0) - float((s.flags & _PHI_LOW) != 0)))
    r = np.array(rows, dtype=float)
    sat = r[:, 8] != 0.0
    uns = ~sat

    def mx(col, sel=None):
        v = r[:, col] if sel is None else r[sel, col]
        return float(np.max(np.abs(v))) if v.size else None

    viol = np.where(r[:, 1] < 0.0, -r[:, 18], 0.0)  # (-M K2 e) - (-8 K2 e) = -(M - 8) K2 e > 0
    big = np.abs(r[:, 0]) > 0.01
    against = big & (((r[:, 0] > 0.0) & (r[:, 19] > 0.0)) | ((r[:, 0] < 0.0) & (r[:, 19] < 0.0)))
    den, den0 = r[:, 10], r[:, 11]
    return {
        "gains": list(loop.gains), "variant": variant, "n": int(r.shape[0]),
        "manifold_identities": {
            "fraction_phi_saturated": float(np.mean(sat)),
            "M_dot_rho_plus_K1_eM": {"max_abs": mx(4), "max_abs_unsaturated": mx(4, uns)},
            "gamma_dot_rho_plus_K2_eg": {"max_abs": mx(5), "max_abs_unsaturated": mx(5, uns)},
            "alpha_dot_rho_plus_K3_ea": {"max_abs": mx(6), "max_abs_unsaturated": mx(6, uns)},
            "Q_dot_plus_K4_eQ": {"max_abs": mx(7), "max_abs_unsaturated": mx(7, uns)},
        },
        "eq_4_124_minus_8K2": {"fraction_violated": float(np.mean(viol > 0.0)),
                               "max_violation": float(np.max(viol))},
        "eq_4_121_dropped_term": _stats(r[:, 9]),
        "throttle_against_mach_error": {
            "fraction": float(np.mean(against[big])) if big.any() else 0.0,
            "n_samples_abs_mach_error_above_0_01": int(big.sum())},
        "alpha_ref_denominator": {"true": _stats(den), "at_mach_equals_ref": _stats(den0),
                                  "fraction_sign_differs_from_mach_equals_ref":
                                      float(np.mean(np.sign(den) != np.sign(den0)))},
        "partials": {"d_alpha_ref_d_mach": _stats(r[:, 12]),
                     "d_alpha_ref_d_gamma": _stats(r[:, 13]),
                     "d_alpha_ref_d_alpha": _stats(r[:, 14]), "d_q_ref_d_mach": _stats(r[:, 15]),
                     "d_q_ref_d_gamma": _stats(r[:, 16]), "d_q_ref_d_alpha": _stats(r[:, 17]),
                     "thesis_4_156_d_q_ref_d_alpha": -k3},
    }


# ----------------------------------------------------------------------------------------
# Report
# ----------------------------------------------------------------------------------------
def _linear_eigs(gains, variant, cdm) -> dict[str, Any]:
    out = {}
    for mach, tr in _trims_for(cdm).items():
        ctl = ImcController(cdm, gains=gains, variant=variant, fits=_fits_for(cdm))
        ev = closed_loop_eigenvalues(ctl, cdm, tr)
        out[f"{mach:g}"] = {"max_real_part": float(ev[0].real),
                            "dominant": [float(ev[0].real), float(ev[0].imag)]}
    return {"per_mach": out,
            "stable_everywhere": all(v["max_real_part"] < 0.0 for v in out.values())}


def lyapunov_report(gains: Sequence[float] = DEFAULT_GAINS, variant: str = "thesis", *,
                    cdm: CdmModel | None = None, region: OperatingRegion = REGION,
                    n_samples: int = 6000, seed: int = 4590, grid_points: int = 5,
                    trajectories: bool = True, search: bool = True, actuators: str = "ideal",
                    n_region_trajectories: int = 4) -> dict[str, Any]:
    """Every number of this check for one gain set and controller variant.

    Parameters
    ----------
    gains : 4 floats
        (K1, K2, K3, K4) [1/s]; e.g. :data:`~hsv_components.controller.imc.DEFAULT_GAINS` or
        :data:`~hsv_components.controller.imc.TABLE_4_3`.
    variant : {"thesis", "exact"}
    cdm : CdmModel, optional
    region : OperatingRegion
    n_samples, seed : int
        Sample of :func:`bounding_constants`.
    grid_points : int
        Points per axis of :func:`vdot_grid`.
    trajectories : bool
        Run :func:`vdot_trajectories`.
    search : bool
        Run :func:`gain_search` (both policies; the best set re-checked with its own b's) and
        :func:`local_gain_search`.
    actuators : {"ideal", "first_order"}
        Of the trajectories.
    n_region_trajectories : int

    Returns
    -------
    dict
        ``region``, ``gains``, ``variant``, ``constants`` (:func:`bounding_constants`),
        ``bound_matrix`` (:func:`check_gains`), ``bound_matrix_other`` (the same for the other
        gain set of {defaults, Table 4.3}, with its own b's), ``gain_search``,
        ``local_gain_search``, ``algebra``
        (:func:`algebra_checks`), ``local_vdot`` (per scenario Mach, :func:`local_vdot_matrix`),
        ``vdot_grid``, ``vdot_trajectories``, ``linear`` (closed-loop eigenvalues with
        first-order actuators at the scenario trims).
    """
    cdm = cdm if cdm is not None else _default_cdm()
    g = ImcGains(*(float(v) for v in gains))
    consts = bounding_constants(g, variant, cdm=cdm, region=region, n_samples=n_samples, seed=seed)
    other = TABLE_4_3 if tuple(g) != tuple(TABLE_4_3) else DEFAULT_GAINS
    consts_other = bounding_constants(other, variant, cdm=cdm, region=region, n_samples=n_samples,
                                      seed=seed)
    rep: dict[str, Any] = {
        "region": region.to_dict(), "gains": list(g), "variant": variant,
        "constants": consts,
        "bound_matrix": check_gains(g, consts, cdm=cdm),
        "bound_matrix_other": check_gains(other, consts_other, cdm=cdm),
        "algebra": algebra_checks(g, variant, cdm=cdm, region=region),
        "local_vdot": {f"{m:g}": local_vdot_matrix(g, variant, m, cdm=cdm, region=region)
                       for m in _trims_for(cdm)},
        "vdot_grid": vdot_grid(g, variant, cdm=cdm, region=region, n_per_axis=grid_points,
                               constants=consts),
        "linear": _linear_eigs(g, variant, cdm),
    }
    if search:
        gs = {p: gain_search(consts, policy=p, cdm=cdm) for p in _POLICIES}
        best = gs["zero"]["best"]
        if best is not None:
            own = bounding_constants(best["gains"], variant, cdm=cdm, region=region,
                                     n_samples=n_samples, seed=seed)
            gs["zero"]["best_recheck_with_own_constants"] = check_gains(best["gains"], own, cdm=cdm,
                                                                         linear=False)
        rep["gain_search"] = gs
        rep["local_gain_search"] = local_gain_search(variant=variant, cdm=cdm)
    if trajectories:
        rep["vdot_trajectories"] = vdot_trajectories(g, variant, cdm=cdm, region=region,
                                                     actuators=actuators,
                                                     n_region=n_region_trajectories)
    return rep
