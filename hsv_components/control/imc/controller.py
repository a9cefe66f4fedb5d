"""The IMC controller: :class:`ImcController`, the law set up on a CDM with its gains and fits,
evaluated in plain Python or compiled (:mod:`~hsv_components.control.imc.law`,
:mod:`~hsv_components.control.imc.step1`).
"""
from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from ..actuator import ELEVATOR, FUEL_AIR_RATIO
from ...physics.atmosphere import ATMOSPHERE_CODES
from ...design_model.cdm import CdmModel
from ...jit import JIT_ENABLED
from ...units import DEG
from .gains import ALPHA_REF_LIMITS_RAD, DEFAULT_GAINS, ImcGains
from .fits import DriverFits, default_cdm, fit_driver_functions
from .law import ImcOutput, law_evaluate_at, law_kernels, law_output, law_prepare, law_rates
from .law_layout import (N_LAW_CONSTANTS, N_LAW_OUTPUTS, N_LAW_PARTS, N_WARM_START, W_AR, W_ARF, W_DZ,
                         W_SLOPE, W_WARM)


# ----------------------------------------------------------------------------------------
# Controller
# ----------------------------------------------------------------------------------------
_VARIANTS = ("thesis", "exact")


class ImcController:
    """The IMC law of thesis Section 4.3 on a CDM (see the module docstring).

    Parameters
    ----------
    cdm : CdmModel, optional
        Design model; default :func:`hsv_components.design_model.cdm_fit.fitted_cdm_model`.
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
        Exact variant: solve step 1 and 4.79 as one system first
        (:func:`~hsv_components.control.imc.step1.solve_exact_direct`, default); False runs
        the secant iteration of the thesis's algorithm at every call (for comparison; the
        results agree to rounding).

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
        self.cdm = cdm if cdm is not None else default_cdm()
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
        assert len(k) == N_LAW_CONSTANTS
        #: the law's constants (indices K_* of :mod:`~hsv_components.control.imc.law_layout`):
        #: a list for the plain-Python path ...
        self._k = [float(v) for v in k]
        kern = law_kernels() if self.jit else {}
        self._kern = kern.get("law_evaluate")
        #: ... and an array for the compiled one
        self._ka = np.array(self._k) if self._kern is not None else None
        self._kout = np.empty(N_LAW_OUTPUTS) if self._kern is not None else None
        self._w = np.zeros(N_WARM_START) if self._kern is not None else [0.0] * N_WARM_START

    @property
    def jit_active(self) -> bool:
        """Whether :meth:`evaluate` runs the compiled law (numba; see :mod:`hsv_components.jit`)."""
        return self._kern is not None

    @property
    def kernel_constants(self) -> list[float]:
        """The law's constant vector (:data:`N_LAW_CONSTANTS` floats), as the kernels read it.

        The limit-aware law (:mod:`hsv_components.control.limit_aware`) extends it with its own
        constants; it is the object itself, not a copy: do not change it.
        """
        return self._k

    @property
    def warm_start(self):
        """The law's warm-start workspace (a list, or an array for the compiled law).

        Shared with the limit-aware law that wraps this one; changed by every evaluation.
        """
        return self._w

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
        w[W_WARM] = 0.0
        w[W_DZ] = 0.0  # de_zeta root of the last call [rad]
        w[W_SLOPE] = -1.0  # last secant slope of g(d) = de_zeta(d) - d [-]
        w[W_AR] = 0.0  # alpha_r of the last call [rad]
        w[W_ARF] = 0.0  # exact variant: last root of F (both rows, unconstrained) [rad]

    _STATE_KEYS = ("warm", "delta_e_zeta_rad", "secant_slope", "alpha_ref_rad",
                   "alpha_ref_unconstrained_rad")

    def get_state(self) -> dict[str, Any]:
        """The warm-start state as a JSON-able dict (keys ``warm``, ``delta_e_zeta_rad``,
        ``secant_slope``, ``alpha_ref_rad``, ``alpha_ref_unconstrained_rad``)."""
        w = self._w
        return {"warm": bool(w[W_WARM] != 0.0), "delta_e_zeta_rad": float(w[W_DZ]),
                "secant_slope": float(w[W_SLOPE]), "alpha_ref_rad": float(w[W_AR]),
                "alpha_ref_unconstrained_rad": float(w[W_ARF])}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`get_state`.

        Parameters
        ----------
        state : dict
            A record of :meth:`get_state` (``warm`` and the four finite warm-start values; the
            secant slope in (-10, -0.1)).

        Raises
        ------
        ValueError
            For a missing key, a non-finite value or a slope outside (-10, -0.1).
        """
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
        w[W_WARM] = 1.0 if bool(state["warm"]) else 0.0
        w[W_DZ], w[W_SLOPE], w[W_AR], w[W_ARF] = vals

    # -- the law ----------------------------------------------------------------------------
    def prepare(self, mach: float, gamma: float, alpha: float, altitude_m: float,
                eta: Sequence[float] | None) -> list:
        """The CDM coefficients at a measured state (step 0 of :meth:`evaluate`): a point
        (a list indexed by the ``P_*`` constants of :mod:`~hsv_components.control.imc.law_layout`,
        :func:`law_prepare`).

        One point serves the law (:meth:`evaluate_at`) and the design model's rates
        (:meth:`rates`, used by the disturbance observer), so the coefficients are computed once
        per controller call.  ``mach`` must be > 0 and every input finite (checked by
        :meth:`evaluate`).

        Parameters
        ----------
        mach : float
            Measured Mach number [-], > 0.
        gamma : float
            Flight-path angle [rad].
        alpha : float
            Angle of attack [rad].
        altitude_m : float
            Geometric altitude [m].
        eta : sequence of 3 float or None
            Modal coordinates [m] (None: zero).

        Returns
        -------
        list of float
            The prepared point, length ``N_LAW_PARTS``.
        """
        p = [0.0] * N_LAW_PARTS
        if eta is None:
            law_prepare(self._k, p, mach, gamma, alpha, altitude_m, 0.0, 0.0, 0.0)
        else:
            law_prepare(self._k, p, mach, gamma, alpha, altitude_m, eta[0], eta[1], eta[2])
        return p

    @staticmethod
    def rates(p, elevator_rad: float, phi: float) -> tuple[float, float, float]:
        """The design model's ``(M_dot, gamma_dot, Q_dot)`` at a prepared state and inputs
        (:func:`law_rates`).

        Parameters
        ----------
        p : list of float
            A point of :meth:`prepare`.
        elevator_rad : float
            Elevator [rad].
        phi : float
            Fuel-to-air ratio [-].

        Returns
        -------
        tuple of float
            M_dot [1/s], gamma_dot [rad/s], Q_dot [rad/s^2].
        """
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
            (:mod:`hsv_components.control.observer`).  None: zeros (the thesis's law).
        phi_upper : float, optional
            Beyond the thesis: a further upper bound of step 1's phi range (an engine limit,
            :mod:`hsv_components.operating_points.engine_limits`); flagged :attr:`ImcFlag.ENGINE_LIMIT_ACTIVE`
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
                return law_output(self._kout.tolist())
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
        reference; a Mach feed-forward is ``-d_mach``).

        Parameters
        ----------
        p : list of float
            A point of :meth:`prepare`.
        q : float
            Pitch rate [rad/s].
        mach_ref : float
            Mach reference [-].
        gamma_ref : float
            Flight-path angle reference [rad].
        phi_measured : float, optional
            Measured fuel-to-air ratio [-].
        d_mach, d_gamma, d_q : float, optional
            Disturbance estimates added to the model's rates ([1/s], [rad/s], [rad/s^2]).
        phi_upper : float, optional
            An upper bound on the fuel-to-air ratio [-] (e.g. the engine limit; None: none).
        gamma_rate_ff : float, optional
            Feed-forward of the reference's rate [rad/s].

        Returns
        -------
        ImcOutput
            The commands and the law's diagnostics.
        """
        out = [0.0] * N_LAW_OUTPUTS
        w = self._w
        wl = w if type(w) is list else [float(v) for v in w]
        law_evaluate_at(self._k, p, wl, q, mach_ref, gamma_ref,
                        math.nan if phi_measured is None else phi_measured, d_mach, d_gamma, d_q,
                        math.inf if phi_upper is None else phi_upper, gamma_rate_ff, out)
        if wl is not w:
            w[:] = wl
        return law_output(out)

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
