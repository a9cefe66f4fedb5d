"""The operating region D of the Lyapunov analysis and the closed loop on it (compact CDM + IMC at
fixed altitude and bending coordinates), with the cached design model, fits and trims.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Mapping, NamedTuple, Sequence

import numpy as np

from ...control.actuator import ELEVATOR, FUEL_AIR_RATIO, channel_derivative
from ...design_model.cdm import CdmModel, compact_derivatives
from ...control.imc import (DEFAULT_GAINS, TABLE_4_2_ALTITUDE_M, ImcController, ImcFlag,
                            fit_driver_functions, scenario_trims)
from ...thesis import NOMINAL_MACH, SCENARIO_MACH_COMMANDS
from ...units import DEG, FT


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
        """Whether a state (M, gamma [rad], alpha [rad], Q [rad/s]) lies in D.

        Parameters
        ----------
        mach : float
            Mach number [-].
        gamma : float
            Flight-path angle [rad].
        alpha : float
            Angle of attack [rad].
        q : float
            Pitch rate [rad/s].

        Returns
        -------
        bool
            True inside the closed box D.
        """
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
FLAG_PHI_HIGH = int(ImcFlag.PHI_SATURATED_HIGH)
FLAG_PHI_LOW = int(ImcFlag.PHI_SATURATED_LOW)
FLAG_PHI_SATURATED = FLAG_PHI_HIGH | FLAG_PHI_LOW
FLAG_NOT_CONVERGED = int(ImcFlag.FIXED_POINT_NOT_CONVERGED)
FLAG_ALPHA_REF_CLAMPED = int(ImcFlag.ALPHA_REF_CLAMPED)
FLAG_ELEVATOR_OUT = int(ImcFlag.ELEVATOR_ABOVE_LIMIT | ImcFlag.ELEVATOR_BELOW_LIMIT)


class ClosedLoop:
    """The compact CDM (Eq. 4.8--4.12, sign-corrected) closed by the IMC law at fixed h and eta.

    Parameters
    ----------
    gains : ImcGains or 4 floats
        (K1, K2, K3, K4) [1/s].
    variant : {"thesis", "exact"}
        Controller variant (:class:`~hsv_components.control.imc.ImcController`).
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
        self.cdm = cdm if cdm is not None else default_cdm()
        self.fits = fits if fits is not None else driver_fits_for(self.cdm)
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
        """Closed-loop state derivative (``solve_ivp`` form; t unused).

        Parameters
        ----------
        t : float
            Time [s] (unused).
        x : sequence of 4 or 6 float
            (M, gamma [rad], alpha [rad], Q [rad/s]) and, with first-order actuators, the elevator
            [rad] and phi positions.
        mach_ref : float
            M_r [-].

        Returns
        -------
        numpy.ndarray
            dx/dt, the shape of ``x``.
        """
        s = self.evaluate(x, mach_ref)
        if self.actuators == "ideal":
            return np.array(s.rates)
        return np.array((*s.rates, channel_derivative(ELEVATOR, float(x[4]), s.elevator_cmd),
                         channel_derivative(FUEL_AIR_RATIO, float(x[5]), s.phi_cmd)))

    def errors(self, x: Sequence[float], mach_ref: float,
               signals: Signals | None = None) -> np.ndarray:
        """(M - M_r, gamma - gamma_r, alpha - alpha_r, Q - Q_r) at ``x`` [-, rad, rad, rad/s].

        Parameters
        ----------
        x : sequence of 4 or 6 float
            (M, gamma [rad], alpha [rad], Q [rad/s]) and, with first-order actuators, the elevator
            [rad] and phi positions.
        mach_ref : float
            M_r [-].
        signals : Signals, optional
            :meth:`evaluate` at ``x`` when already known.

        Returns
        -------
        numpy.ndarray
            The four errors, shape (4,).
        """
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


def default_cdm() -> CdmModel:
    """The fitted CDM (:func:`~hsv_components.design_model.cdm_fit.fitted_cdm_model`), built once."""
    if "cdm" not in _CACHE:
        from ...design_model.cdm_fit import fitted_cdm_model
        _CACHE["cdm"] = fitted_cdm_model()
    return _CACHE["cdm"]


def driver_fits_for(cdm: CdmModel):
    """The driver-function fits of a CDM, computed once per model.

    Parameters
    ----------
    cdm : CdmModel
        The design model (cached by identity).

    Returns
    -------
    DriverFits
        The fits of :func:`fit_driver_functions`.
    """
    key = ("fits", id(cdm))
    if key not in _CACHE:
        _CACHE[key] = (cdm, fit_driver_functions(cdm))
    return _CACHE[key][1]


def scenario_trims_for(cdm: CdmModel):
    """The CDM trims of the thesis scenario (per Mach command), computed once per model.

    Parameters
    ----------
    cdm : CdmModel
        The design model (cached by identity).

    Returns
    -------
    dict of float to CdmTrim
        The trims by Mach.

    Raises
    ------
    TrimError
        If a scenario trim fails.
    """
    key = ("trims", id(cdm))
    if key not in _CACHE:
        _CACHE[key] = (cdm, scenario_trims(cdm))
    return _CACHE[key][1]


def nearest_trim_alpha(cdm: CdmModel, mach: float) -> float:
    """The trim angle of attack [rad] of the scenario Mach number nearest to ``mach``.

    Parameters
    ----------
    cdm : CdmModel
        The design model.
    mach : float
        Mach number [-].

    Returns
    -------
    float
        Angle of attack [rad].
    """
    trims = scenario_trims_for(cdm)
    m = min(trims, key=lambda k: abs(k - mach))
    return trims[m].alpha_rad
