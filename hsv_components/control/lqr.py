"""LQR baseline controller of thesis Chapter 3 (Eq. 3.1--3.17), designed on the truth model.

Design (:func:`design_lqr`)
---------------------------
1. **Plant, Eq. 3.1--3.5.**  The truth model is trimmed at thesis Table 3.1 (M 8.89,
   h 104,007 ft, gamma 0).  The thesis lists alpha = 2.0397 deg there; we use *our* truth-model
   trim (alpha 2.018 deg with the calibration of this writing), so that the linearization point
   is an equilibrium of the model the controller will fly.  The full flexible model is linearized
   there (:func:`hsv_components.operating_points.linearize.linearize`, 11 states), and the plant of the design is
   the **rigid rows and columns** of that Jacobian: A_p = A[r, r], B_p = B[r, :] with
   r = [V, alpha, Q, h, theta].  The bending coordinates eta_i are therefore held at their trim
   (static-deflection) values in the design model; their dynamics are not in it (the thesis:
   "only the rigid body plant dynamics are considered").  The flexible states still act in the
   nonlinear simulation, and :attr:`LqrDesign.closed_loop_poles_flexible` reports the loop closed
   on the full 11-state linearization with the same gain (zero gain on eta, eta_dot).
2. **Actuators, Eq. 3.6--3.12.**  First-order lags A_delta = diag(-20, -10), B_delta =
   diag(20, 10) (:mod:`hsv_components.control.actuator`) are appended:
   A_1 = [[A_p, B_p], [0, A_delta]], B_1 = [[0], [B_delta]], H_1 = [H_p, 0].
3. **Integral error states, Eq. 3.13--3.16.**  x_2_dot = -e_1 = r - z with the performance
   output z = H_1 x_1:  A = [[A_1, 0], [-H_1, 0]], B = [[B_1], [0]].  The thesis regulates
   z = (V_t, alpha) (``output="v_alpha"``, the default); ``output="v_gamma"`` regulates
   (V, gamma), gamma = theta - alpha, which is what a user commands.  For (V, gamma) the
   altitude state is left out of the design plant: with h in the plant, (V, gamma) has an
   invariant zero at s = 0 (a steady state at another altitude has the same V and gamma), so an
   integrator on gamma makes the augmented pair (A, B) unstabilizable and the Riccati equation
   has no stabilizing solution.  (V, alpha) has no zero at s = 0 and keeps h.
4. **LQR, Eq. 3.17.**  J = int(x^T Q x + u^T R u) dt on the augmented deviation state with
   Bryson's rule, Q = diag(1 / x_max^2), R = diag(1 / u_max^2); the maxima are the fields of
   :class:`BrysonMaxima`.  The Riccati equation is solved by
   :func:`scipy.linalg.solve_continuous_are` in Bryson-scaled coordinates (each state divided by
   its maximum, so Q and R are identities and the problem is well conditioned), and P and K are
   transformed back to SI.  :attr:`LqrDesign.are_residual_rel` is the relative residual of the
   Riccati equation in SI.

Control law (:class:`LqrController`)
------------------------------------
u_cmd = u_trim - K [x_d - x_d,trim ; x_act - u_trim ; xi],  xi_dot = r - z,

with x_d the design states of the measured truth-model state, x_act the actuator positions and
xi the two integrator states.  The controller holds no mutable state: the integrator states
are passed in and their derivative returned, so it runs inside an ODE right-hand side and
inside an FMU (which saves/restores ``integrator_states`` with its own state;
:meth:`LqrController.advance_integrator` is the held-measurement step).  Commands are never
clipped here: :class:`LqrCommands` holds the raw commands and flags those beyond thesis
Table 2.1; the actuator model limits them to the travel (a named physical saturation).

Nonlinear check (:func:`simulate_lqr_on_truth_model`)
------------------------------------------------------
Truth model (flexible) + actuators (travel limits of :mod:`hsv_components.control.actuator`) + LQR as
one ODE with :func:`scipy.integrate.solve_ivp`; see that function for the stop reasons.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from .actuator import ELEVATOR, FUEL_AIR_RATIO, channel_derivative
from ..simulation import RunStopped, integrate_with_stops
from ..state import N_STATES, STATE_NAMES, StateIndex
from ..thesis import NOMINAL_ALTITUDE_M, NOMINAL_FLIGHT_PATH_ANGLE_RAD, NOMINAL_MACH
from ..units import DEG, FT

_S = StateIndex

__all__ = [
    "TABLE_3_1_MACH", "TABLE_3_1_ALTITUDE_M", "TABLE_3_1_GAMMA_RAD", "PERFORMANCE_OUTPUTS",
    "DEFAULT_VELOCITY_STEP_M_S", "DEFAULT_DURATION_S",
    "BrysonMaxima", "LqrDesign", "LqrCommands", "LqrController", "LqrSimulation",
    "design_lqr", "simulate_lqr_on_truth_model", "are_residual",
]

#: Thesis Table 3.1, the linearization condition (alpha comes from our trim, not the table).
TABLE_3_1_MACH = NOMINAL_MACH
TABLE_3_1_ALTITUDE_M = NOMINAL_ALTITUDE_M
TABLE_3_1_GAMMA_RAD = NOMINAL_FLIGHT_PATH_ANGLE_RAD
#: ``"v_alpha"``: z = (V, alpha), thesis Eq. 3.3; ``"v_gamma"``: z = (V, gamma).
PERFORMANCE_OUTPUTS = ("v_alpha", "v_gamma")
#: Reference step of the nonlinear check: V + 100 ft/s.
DEFAULT_VELOCITY_STEP_M_S = 100.0 * FT
#: Duration of the nonlinear check [s]: the thrust margin at Table 3.1 (phi 0.748 of 1.1 at
#: about 3 m/s^2 per unit phi) gives at most ~1 m/s^2, so a 30 m/s step needs ~30 s at full
#: throttle; the default design is within 10 % after ~50 s and within 0.1 % at 150 s.
DEFAULT_DURATION_S = 150.0

_DESIGN_STATES = {
    "v_alpha": (_S.VELOCITY, _S.ALPHA, _S.PITCH_RATE, _S.ALTITUDE, _S.PITCH_ANGLE),
    "v_gamma": (_S.VELOCITY, _S.ALPHA, _S.PITCH_RATE, _S.PITCH_ANGLE),
}


def _check_output(output: str) -> str:
    if output not in PERFORMANCE_OUTPUTS:
        raise ValueError(f"output={output!r} is not allowed; allowed: {list(PERFORMANCE_OUTPUTS)}")
    return output


def _performance_matrix(output: str, states: tuple[int, ...]) -> np.ndarray:
    """H_p of Eq. 3.3 on the design states: rows z = (V, alpha) or (V, theta - alpha)."""
    col = {int(s): j for j, s in enumerate(states)}
    h = np.zeros((2, len(states)))
    h[0, col[_S.VELOCITY]] = 1.0
    if output == "v_alpha":
        h[1, col[_S.ALPHA]] = 1.0
    else:
        h[1, col[_S.PITCH_ANGLE]] = 1.0
        h[1, col[_S.ALPHA]] = -1.0
    return h


# ----------------------------------------------------------------------------------------
# Weights
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class BrysonMaxima:
    """Largest acceptable deviation of each state and command from trim (Bryson's rule).

    Q = diag(1 / x_max^2) over [design states, actuator positions, integrators] and
    R = diag(1 / u_max^2) over the two commands.  The defaults and why:

    ==========================  =========  ==================================================
    field                       default    reason
    ==========================  =========  ==================================================
    velocity_m_s                30 m/s     ~100 ft/s, the size of the commanded step
    alpha_rad                   0.5 deg    inlet/scramjet sensitivity; 1/30 of the envelope
    pitch_rate_rad_s            2 deg/s    a gentle attitude change for a cruise vehicle
    altitude_m                  100 m      ~330 ft (only with h in the plant, ``v_alpha``)
    pitch_angle_rad             1 deg      twice the alpha tolerance
    elevator_rad                10 deg     actuator position: 2/3 of the 15 deg travel
    fuel_air_ratio              0.3        actuator position: 0.35 of headroom above trim
    velocity_error_integral_m   150 m      30 m/s of error held for 5 s
    angle_error_integral_rad_s  2.5 deg s  0.5 deg of alpha (or gamma) error held for 5 s
    elevator_cmd_rad            10 deg     command, as the position
    fuel_air_ratio_cmd          0.3        command, as the position
    ==========================  =========  ==================================================

    With these, the +100 ft/s step keeps the throttle command below the 1.1 limit (peak 1.02 on
    the linear design model, 1.04 on the truth model, from the 0.748 trim); V is within 10 % of the
    step after about 50 s.  A tighter velocity loop (e.g. ``velocity_m_s=10``,
    ``velocity_error_integral_m=50``) saturates phi from about 4 s on.
    """

    velocity_m_s: float = 30.0
    alpha_rad: float = 0.5 * DEG
    pitch_rate_rad_s: float = 2.0 * DEG
    altitude_m: float = 100.0
    pitch_angle_rad: float = 1.0 * DEG
    elevator_rad: float = 10.0 * DEG
    fuel_air_ratio: float = 0.3
    velocity_error_integral_m: float = 150.0
    angle_error_integral_rad_s: float = 2.5 * DEG
    elevator_cmd_rad: float = 10.0 * DEG
    fuel_air_ratio_cmd: float = 0.3

    def __post_init__(self) -> None:
        for name in self.__slots__:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"BrysonMaxima.{name}={v!r} is not allowed: must be finite and > 0")

    def state_maxima(self, states: tuple[int, ...]) -> np.ndarray:
        """x_max over [design states, delta_e, phi, xi_V, xi_angle] in SI.

        Parameters
        ----------
        states : tuple of int
            The design states (:class:`~hsv_components.state.StateIndex`), a subset of the rigid
            ones.

        Returns
        -------
        numpy.ndarray
            The maxima, SI, length ``len(states) + 4``.
        """
        per_state = {_S.VELOCITY: self.velocity_m_s, _S.ALPHA: self.alpha_rad,
                     _S.PITCH_RATE: self.pitch_rate_rad_s, _S.ALTITUDE: self.altitude_m,
                     _S.PITCH_ANGLE: self.pitch_angle_rad}
        return np.array([per_state[s] for s in states]
                        + [self.elevator_rad, self.fuel_air_ratio,
                           self.velocity_error_integral_m, self.angle_error_integral_rad_s])

    def input_maxima(self) -> np.ndarray:
        """u_max over [delta_e_cmd, phi_cmd]."""
        return np.array([self.elevator_cmd_rad, self.fuel_air_ratio_cmd])


# ----------------------------------------------------------------------------------------
# Controller
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class LqrCommands:
    """One evaluation of the LQR: raw (unclipped) commands and their Table 2.1 flags."""

    elevator_cmd_rad: float
    fuel_air_ratio_cmd: float
    #: the raw command is outside thesis Table 2.1 (the actuator will saturate on it)
    elevator_beyond_limit: bool
    fuel_air_ratio_beyond_limit: bool
    #: xi_dot = r - z [m/s, rad/s]
    integrator_derivative: tuple[float, float]

    @property
    def any_beyond_limit(self) -> bool:
        """Whether either command is outside thesis Table 2.1."""
        return self.elevator_beyond_limit or self.fuel_air_ratio_beyond_limit

    def as_array(self) -> np.ndarray:
        """[elevator_cmd_rad, fuel_air_ratio_cmd]."""
        return np.array([self.elevator_cmd_rad, self.fuel_air_ratio_cmd])


class LqrController:
    """The LQR law u = u_trim - K [dx_design; dx_actuator; xi] with xi_dot = r - z.

    Parameters
    ----------
    gain : array_like, shape (2, n_d + 4)
        K over [design states (``design_states`` order), delta_e, phi positions, xi_V, xi_angle].
    design_states : sequence of int
        Indices (:class:`~hsv_components.state.StateIndex`) of the fed-back truth-model states.
    trim_state : array_like, shape (11,)
        Truth-model trim state (SI).
    trim_input : array_like, shape (2,)
        Trim [elevator_rad, fuel_air_ratio].
    output : {"v_alpha", "v_gamma"}
        Performance output z.
    elevator_limits_rad, fuel_air_ratio_limits : (float, float)
        Table 2.1 limits used for the flags (default: those of :mod:`hsv_components.control.actuator`).

    Notes
    -----
    Stateless: the integrator states belong to the caller (ODE state vector, FMU state).
    """

    n_integrators = 2

    def __init__(self, gain, design_states, trim_state, trim_input, output: str = "v_alpha", *,
                 elevator_limits_rad=(ELEVATOR.position_min, ELEVATOR.position_max),
                 fuel_air_ratio_limits=(FUEL_AIR_RATIO.position_min, FUEL_AIR_RATIO.position_max)):
        self.output = _check_output(output)
        self.design_states = tuple(int(s) for s in design_states)
        self.gain = np.array(gain, dtype=float)
        nd = len(self.design_states)
        if self.gain.shape != (2, nd + 4):
            raise ValueError(f"gain has shape {self.gain.shape}; allowed: (2, {nd + 4}) for "
                             f"{nd} design states + 2 actuators + 2 integrators")
        if not np.all(np.isfinite(self.gain)):
            raise ValueError("gain has non-finite entries")
        self.trim_state = np.array(trim_state, dtype=float).reshape(N_STATES)
        self.trim_input = np.array(trim_input, dtype=float).reshape(2)
        self.elevator_limits_rad = (float(elevator_limits_rad[0]), float(elevator_limits_rad[1]))
        self.fuel_air_ratio_limits = (float(fuel_air_ratio_limits[0]), float(fuel_air_ratio_limits[1]))
        self._idx = np.array(self.design_states, dtype=int)
        self._kx = self.gain[:, :nd]
        self._ka = self.gain[:, nd:nd + 2]
        self._ki = self.gain[:, nd + 2:]
        self._x_trim_d = self.trim_state[self._idx]

    # -- the performance output and the integrators ---------------------------------------
    def performance_output(self, x_measured) -> tuple[float, float]:
        """z = (V [m/s], alpha [rad]) or (V, gamma = theta - alpha [rad]).

        Parameters
        ----------
        x_measured : array_like
            Measured truth-model state, shape (11,) (SI).

        Returns
        -------
        tuple of float
            z.
        """
        v = float(x_measured[_S.VELOCITY])
        a = float(x_measured[_S.ALPHA])
        if self.output == "v_alpha":
            return v, a
        return v, float(x_measured[_S.PITCH_ANGLE]) - a

    def _angle_ref(self, alpha_ref_rad, gamma_ref_rad) -> float:
        if self.output == "v_alpha":
            if alpha_ref_rad is None or gamma_ref_rad is not None:
                raise ValueError("this controller regulates (V, alpha): give alpha_ref_rad, not "
                                 "gamma_ref_rad")
            return float(alpha_ref_rad)
        if gamma_ref_rad is None or alpha_ref_rad is not None:
            raise ValueError("this controller regulates (V, gamma): give gamma_ref_rad, not "
                             "alpha_ref_rad")
        return float(gamma_ref_rad)

    def integrator_derivative(self, x_measured, v_ref_m_s: float, alpha_ref_rad: float | None = None,
                              *, gamma_ref_rad: float | None = None) -> np.ndarray:
        """xi_dot = r - z (thesis x_2_dot = -e_1, Eq. 3.15) [m/s, rad/s].

        Parameters
        ----------
        x_measured : array_like, shape (11,)
            Measured truth-model state (SI); only the rigid states are used.
        v_ref_m_s : float
            Velocity reference [m/s].
        alpha_ref_rad : float, optional
            Angle-of-attack reference [rad] (``output="v_alpha"``).
        gamma_ref_rad : float, optional
            Flight-path-angle reference [rad] (``output="v_gamma"``), keyword only.
        """
        r2 = self._angle_ref(alpha_ref_rad, gamma_ref_rad)
        v, z2 = self.performance_output(x_measured)
        return np.array([float(v_ref_m_s) - v, r2 - z2])

    def advance_integrator(self, integrator_states, x_measured, v_ref_m_s: float,
                           alpha_ref_rad: float | None = None, *, gamma_ref_rad: float | None = None,
                           step_s: float) -> np.ndarray:
        """Integrator states after ``step_s`` with the measurement and reference held (FMU step).

        xi(t + h) = xi(t) + h (r - z): exact for a zero-order-held measurement.

        Parameters
        ----------
        integrator_states : array_like
            xi(t), 2 values ([m], [rad]).
        x_measured : array_like
            Measured truth-model state, shape (11,) (SI).
        v_ref_m_s : float
            Velocity reference [m/s].
        alpha_ref_rad : float, optional
            Angle-of-attack reference [rad] (``output="v_alpha"``).
        gamma_ref_rad : float, optional
            Flight-path-angle reference [rad] (``output="v_gamma"``).
        step_s : float
            Step [s], >= 0.

        Returns
        -------
        numpy.ndarray
            xi(t + h), shape (2,).

        Raises
        ------
        ValueError
            For a negative or NaN step, or a missing reference.
        """
        if not (step_s >= 0.0):
            raise ValueError(f"step_s={step_s!r} must be >= 0")
        xi = np.array(integrator_states, dtype=float).reshape(2)
        return xi + step_s * self.integrator_derivative(x_measured, v_ref_m_s, alpha_ref_rad,
                                                        gamma_ref_rad=gamma_ref_rad)

    # -- the law ---------------------------------------------------------------------------
    def evaluate(self, x_measured, actuator_positions, integrator_states, v_ref_m_s: float,
                 alpha_ref_rad: float | None = None, *, gamma_ref_rad: float | None = None
                 ) -> LqrCommands:
        """Raw commands u = u_trim - K [x_d - x_d,trim; x_act - u_trim; xi] and their flags.

        Parameters
        ----------
        x_measured : array_like, shape (11,)
            Measured truth-model state (SI).
        actuator_positions : array_like, shape (2,)
            [elevator_rad, fuel_air_ratio] actually applied (actuator states).
        integrator_states : array_like, shape (2,)
            xi = int (r - z) dt [m, rad s].
        v_ref_m_s, alpha_ref_rad, gamma_ref_rad : float
            References, see :meth:`integrator_derivative`.

        Returns
        -------
        LqrCommands
            Never clipped; ``*_beyond_limit`` flags a raw command outside thesis Table 2.1.

        Raises
        ------
        ValueError
            For a non-finite input (NaN is never propagated into a command).
        """
        x = np.asarray(x_measured, dtype=float)
        pos = np.asarray(actuator_positions, dtype=float).reshape(2)
        xi = np.asarray(integrator_states, dtype=float).reshape(2)
        dxd = x[self._idx] - self._x_trim_d
        if not (np.all(np.isfinite(dxd)) and np.all(np.isfinite(pos)) and np.all(np.isfinite(xi))):
            raise ValueError("LqrController.evaluate: non-finite state, actuator position or "
                             "integrator state")
        u = self.trim_input - self._kx @ dxd - self._ka @ (pos - self.trim_input) - self._ki @ xi
        de, phi = float(u[0]), float(u[1])
        xi_dot = self.integrator_derivative(x, v_ref_m_s, alpha_ref_rad, gamma_ref_rad=gamma_ref_rad)
        lo_e, hi_e = self.elevator_limits_rad
        lo_p, hi_p = self.fuel_air_ratio_limits
        return LqrCommands(de, phi, not (lo_e <= de <= hi_e), not (lo_p <= phi <= hi_p),
                           (float(xi_dot[0]), float(xi_dot[1])))

    # -- persistence -----------------------------------------------------------------------
    def to_dict(self) -> dict:
        """JSON-able record of the law (gain, design states, trim, output, limits)."""
        return {"schema": "hsv_components.controller.lqr.LqrController/1", "output": self.output,
                "design_states": [STATE_NAMES[i] for i in self.design_states],
                "gain": self.gain.tolist(), "trim_state": self.trim_state.tolist(),
                "trim_input": self.trim_input.tolist(),
                "elevator_limits_rad": list(self.elevator_limits_rad),
                "fuel_air_ratio_limits": list(self.fuel_air_ratio_limits)}

    @classmethod
    def from_dict(cls, data: dict) -> "LqrController":
        """Inverse of :meth:`to_dict`.

        Parameters
        ----------
        data : dict
            The record of :meth:`to_dict`.

        Returns
        -------
        LqrController
            The controller.
        """
        names = list(STATE_NAMES)
        return cls(data["gain"], [names.index(n) for n in data["design_states"]], data["trim_state"],
                   data["trim_input"], data["output"],
                   elevator_limits_rad=data["elevator_limits_rad"],
                   fuel_air_ratio_limits=data["fuel_air_ratio_limits"])


# ----------------------------------------------------------------------------------------
# Design
# ----------------------------------------------------------------------------------------
def are_residual(a, b, q, r, p) -> float:
    """Relative residual of A^T P + P A - P B R^-1 B^T P + Q = 0.

    ||res||_F / (||A^T P||_F + ||P A||_F + ||P B R^-1 B^T P||_F + ||Q||_F).

    Parameters
    ----------
    a : numpy.ndarray
        A, shape (n, n).
    b : numpy.ndarray
        B, shape (n, m).
    q : numpy.ndarray
        Q, shape (n, n).
    r : numpy.ndarray
        R, shape (m, m), invertible.
    p : numpy.ndarray
        The candidate solution P, shape (n, n).

    Returns
    -------
    float
        The relative residual [-].
    """
    pbr = p @ b @ np.linalg.solve(r, b.T @ p)
    res = a.T @ p + p @ a - pbr + q
    scale = (np.linalg.norm(a.T @ p) + np.linalg.norm(p @ a) + np.linalg.norm(pbr)
             + np.linalg.norm(q))
    return float(np.linalg.norm(res) / scale)


@dataclass(frozen=True)
class LqrDesign:
    """Everything :func:`design_lqr` computes (SI; matrices in the thesis's block layout)."""

    output: str
    trim: object = field(repr=False)  # hsv_components.operating_points.trim.TrimResult
    design_states: tuple[int, ...]
    state_names: tuple[str, ...]  # names of the augmented state
    A_p: np.ndarray = field(repr=False)  # Eq. 3.4 (rigid rows/columns of the full Jacobian)
    B_p: np.ndarray = field(repr=False)  # Eq. 3.5
    H_p: np.ndarray = field(repr=False)  # Eq. 3.3
    A_delta: np.ndarray = field(repr=False)  # Eq. 3.7
    B_delta: np.ndarray = field(repr=False)
    A_1: np.ndarray = field(repr=False)  # Eq. 3.12
    B_1: np.ndarray = field(repr=False)
    H_1: np.ndarray = field(repr=False)
    A: np.ndarray = field(repr=False)  # Eq. 3.15
    B: np.ndarray = field(repr=False)
    Q: np.ndarray = field(repr=False)  # Eq. 3.17, Bryson
    R: np.ndarray = field(repr=False)
    P: np.ndarray = field(repr=False)  # Riccati solution
    K: np.ndarray = field(repr=False)  # R^-1 B^T P
    maxima: BrysonMaxima
    are_residual_rel: float
    open_loop_poles: np.ndarray  # of A (augmented, open loop)
    closed_loop_poles: np.ndarray  # of A - B K, the design model
    closed_loop_poles_flexible: np.ndarray  # same K on the 11-state flexible linearization
    full_jacobian: tuple[np.ndarray, np.ndarray] = field(repr=False)  # (A, B) of the flexible TM

    def controller(self) -> LqrController:
        """The :class:`LqrController` of this design."""
        return LqrController(self.K, self.design_states, self.trim.state, self.trim.input,
                             self.output)

    def to_dict(self) -> dict:
        """The design as a JSON-able dict (trim, gains, closed-loop poles as [re, im] pairs)."""
        c = lambda z: [[float(v.real), float(v.imag)] for v in z]  # noqa: E731
        return {"output": self.output, "trim": self.trim.to_dict(),
                "state_names": list(self.state_names), "K": self.K.tolist(),
                "Q_diag": np.diag(self.Q).tolist(), "R_diag": np.diag(self.R).tolist(),
                "maxima": {k: getattr(self.maxima, k) for k in self.maxima.__slots__},
                "are_residual_rel": self.are_residual_rel,
                "open_loop_poles": c(self.open_loop_poles),
                "closed_loop_poles": c(self.closed_loop_poles),
                "closed_loop_poles_flexible": c(self.closed_loop_poles_flexible)}


def design_lqr(model=None, *, output: str = "v_alpha", maxima: BrysonMaxima | None = None,
               mach: float = TABLE_3_1_MACH, altitude_m: float = TABLE_3_1_ALTITUDE_M,
               gamma_rad: float = TABLE_3_1_GAMMA_RAD, trim_result=None) -> LqrDesign:
    """Design the Chapter 3 LQR at a truth-model trim (default thesis Table 3.1).

    Parameters
    ----------
    model : TruthModel, optional
        Default: the calibrated truth model.
    output : {"v_alpha", "v_gamma"}
        Performance output z (module docstring, item 3).
    maxima : BrysonMaxima, optional
        Bryson maxima (defaults documented on the class).
    mach, altitude_m, gamma_rad : float
        Trim condition [-, m, rad].
    trim_result : TrimResult, optional
        A trim to use instead of trimming again.

    Returns
    -------
    LqrDesign

    Raises
    ------
    TrimError
        If the condition is untrimmable.
    numpy.linalg.LinAlgError, ValueError
        If the Riccati equation has no stabilizing solution.
    """
    # The design needs the truth model; the controller itself (above) does not.
    from ..operating_points.linearize import linearize
    from ..operating_points.trim import trim
    from ..physics.truth_model import TruthModel

    _check_output(output)
    maxima = maxima if maxima is not None else BrysonMaxima()
    model = model if model is not None else TruthModel()
    tr = trim_result if trim_result is not None else trim(model, mach=mach, altitude_m=altitude_m,
                                                          gamma_rad=gamma_rad)
    lin = linearize(model, tr)
    states = _DESIGN_STATES[output]
    r = [int(s) for s in states]
    nd = len(r)
    a_p = lin.A[np.ix_(r, r)]
    b_p = lin.B[r, :]
    h_p = _performance_matrix(output, states)
    a_d = np.diag([-ELEVATOR.bandwidth_rad_s, -FUEL_AIR_RATIO.bandwidth_rad_s])
    b_d = np.diag([ELEVATOR.bandwidth_rad_s, FUEL_AIR_RATIO.bandwidth_rad_s])
    a_1 = np.block([[a_p, b_p], [np.zeros((2, nd)), a_d]])
    b_1 = np.vstack((np.zeros((nd, 2)), b_d))
    h_1 = np.hstack((h_p, np.zeros((2, 2))))
    n1 = nd + 2
    a = np.block([[a_1, np.zeros((n1, 2))], [-h_1, np.zeros((2, 2))]])
    b = np.vstack((b_1, np.zeros((2, 2))))
    x_max = maxima.state_maxima(states)
    u_max = maxima.input_maxima()
    q = np.diag(1.0 / x_max**2)
    rr = np.diag(1.0 / u_max**2)
    # Bryson-scaled coordinates x = S x_s, u = T u_s: Q_s = R_s = I.
    s_inv = 1.0 / x_max
    a_s = (s_inv[:, None] * a) * x_max[None, :]
    b_s = (s_inv[:, None] * b) * u_max[None, :]
    p_s = scipy.linalg.solve_continuous_are(a_s, b_s, np.eye(len(x_max)), np.eye(2))
    p = (s_inv[:, None] * p_s) * s_inv[None, :]
    p = 0.5 * (p + p.T)
    k = np.linalg.solve(rr, b.T @ p)
    res = are_residual(a, b, q, rr, p)
    cl = scipy.linalg.eigvals(a - b @ k)
    # Same gain on the full flexible linearization (eta, eta_dot with zero gain).
    n_full = lin.A.shape[0]
    a_full = np.block([[lin.A, lin.B, np.zeros((n_full, 2))],
                       [np.zeros((2, n_full)), a_d, np.zeros((2, 2))],
                       [np.zeros((2, n_full + 4))]])
    h_full = np.zeros((2, n_full))
    h_full[:, r] = h_p
    a_full[n_full + 2:, :n_full] = -h_full
    b_full = np.vstack((np.zeros((n_full, 2)), b_d, np.zeros((2, 2))))
    k_full = np.zeros((2, n_full + 4))
    k_full[:, r] = k[:, :nd]
    k_full[:, n_full:] = k[:, nd:]
    cl_full = scipy.linalg.eigvals(a_full - b_full @ k_full)
    names = tuple(STATE_NAMES[i] for i in r) + ("elevator_rad", "fuel_air_ratio",
                                                "velocity_error_integral_m",
                                                ("alpha" if output == "v_alpha" else "gamma")
                                                + "_error_integral_rad_s")
    srt = lambda z: z[np.lexsort((-z.imag, -z.real))]  # noqa: E731
    return LqrDesign(output=output, trim=tr, design_states=tuple(r), state_names=names,
                     A_p=a_p, B_p=b_p, H_p=h_p, A_delta=a_d, B_delta=b_d, A_1=a_1, B_1=b_1, H_1=h_1,
                     A=a, B=b, Q=q, R=rr, P=p, K=k, maxima=maxima, are_residual_rel=res,
                     open_loop_poles=srt(scipy.linalg.eigvals(a)), closed_loop_poles=srt(cl),
                     closed_loop_poles_flexible=srt(cl_full), full_jacobian=(lin.A, lin.B))


# ----------------------------------------------------------------------------------------
# Nonlinear check
# ----------------------------------------------------------------------------------------
def _envelope_events(params, atm, ix_v, ix_a, ix_h):
    """Terminal events at the Table 2.2 bounds (M, h, alpha): (functions, (reason, message))."""
    out, names = [], []

    def add(fn, text):
        fn.terminal = True
        fn.direction = -1.0
        out.append(fn)
        names.append(("left_envelope", text))

    m_lo, m_hi = params.mach_range
    h_lo, h_hi = params.altitude_range_m
    a_lo, a_hi = params.alpha_range_rad

    def mach(y):
        return y[ix_v] / atm(y[ix_h])[3]

    add(lambda t, y: mach(y) - m_lo, f"left the envelope: mach < {m_lo:g} (Table 2.2)")
    add(lambda t, y: m_hi - mach(y), f"left the envelope: mach > {m_hi:g} (Table 2.2)")
    add(lambda t, y: y[ix_h] - h_lo, f"left the envelope: altitude_m < {h_lo:.6g} (Table 2.2)")
    add(lambda t, y: h_hi - y[ix_h], f"left the envelope: altitude_m > {h_hi:.6g} (Table 2.2)")
    add(lambda t, y: y[ix_a] - a_lo, f"left the envelope: alpha < {a_lo / DEG:g} deg (Table 2.2)")
    add(lambda t, y: a_hi - y[ix_a], f"left the envelope: alpha > {a_hi / DEG:g} deg (Table 2.2)")
    return out, names


@dataclass(frozen=True)
class LqrSimulation:
    """Result of :func:`simulate_lqr_on_truth_model` (SI; rows are the accepted steps)."""

    t_s: np.ndarray
    state: np.ndarray  # (n, 11) truth-model state
    actuator_positions: np.ndarray  # (n, 2)
    integrator_states: np.ndarray  # (n, 2)
    commands: np.ndarray  # (n, 2) raw LQR commands
    elevator_beyond_limit: np.ndarray  # (n,) bool
    fuel_air_ratio_beyond_limit: np.ndarray  # (n,) bool
    v_ref_m_s: float
    angle_ref_rad: float
    output: str
    stop_reason: str  # "completed" | "left_envelope" | "out_of_domain" | "solver_failed"
    stop_message: str
    duration_s: float
    trim: object = field(repr=False)

    @property
    def stop_time_s(self) -> float:
        """The time [s] the simulation reached (its last sample)."""
        return float(self.t_s[-1])

    def summary(self) -> dict:
        """The numbers that say whether the loop held (JSON-able)."""
        x0 = self.trim.state
        v = self.state[:, _S.VELOCITY]
        a = self.state[:, _S.ALPHA]
        th = self.state[:, _S.PITCH_ANGLE]
        z2 = a if self.output == "v_alpha" else th - a
        sat_e = self.elevator_beyond_limit
        sat_p = self.fuel_air_ratio_beyond_limit
        first = lambda m: float(self.t_s[np.argmax(m)]) if m.any() else None  # noqa: E731
        v_err = float(v[-1] - self.v_ref_m_s)
        z2_err = float(z2[-1] - self.angle_ref_rad)
        return {
            "stop_reason": self.stop_reason, "stop_message": self.stop_message,
            "stop_time_s": self.stop_time_s, "duration_s": self.duration_s,
            "final_velocity_error_m_s": v_err,
            "final_angle_error_deg": z2_err / DEG,
            "max_abs_alpha_change_deg": float(np.max(np.abs(a - x0[_S.ALPHA]))) / DEG,
            "max_abs_pitch_change_deg": float(np.max(np.abs(th - x0[_S.PITCH_ANGLE]))) / DEG,
            "final_pitch_change_deg": float(th[-1] - x0[_S.PITCH_ANGLE]) / DEG,
            "altitude_change_m": float(self.state[-1, _S.ALTITUDE] - x0[_S.ALTITUDE]),
            "elevator_cmd_range_deg": [float(self.commands[:, 0].min()) / DEG,
                                       float(self.commands[:, 0].max()) / DEG],
            "fuel_air_ratio_cmd_range": [float(self.commands[:, 1].min()),
                                         float(self.commands[:, 1].max())],
            "max_actuator_travel_excess": float(max(
                0.0, np.max(self.actuator_positions[:, 0]) - ELEVATOR.position_max,
                ELEVATOR.position_min - np.min(self.actuator_positions[:, 0]),
                np.max(self.actuator_positions[:, 1]) - FUEL_AIR_RATIO.position_max,
                FUEL_AIR_RATIO.position_min - np.min(self.actuator_positions[:, 1]))),
            "first_elevator_beyond_limit_s": first(sat_e),
            "first_fuel_air_ratio_beyond_limit_s": first(sat_p),
            "held": self.held(),
        }

    def held(self, velocity_tol_m_s: float = 0.1 * DEFAULT_VELOCITY_STEP_M_S,
             angle_tol_rad: float = 0.1 * DEG) -> bool:
        """True if the run completed and ended within the tolerances of both references.

        Parameters
        ----------
        velocity_tol_m_s : float, optional
            Tolerance on V [m/s].
        angle_tol_rad : float, optional
            Tolerance on alpha or gamma [rad].

        Returns
        -------
        bool
            Whether the references are held.
        """
        if self.stop_reason != "completed":
            return False
        a = self.state[-1, _S.ALPHA]
        z2 = a if self.output == "v_alpha" else self.state[-1, _S.PITCH_ANGLE] - a
        return bool(abs(self.state[-1, _S.VELOCITY] - self.v_ref_m_s) <= velocity_tol_m_s
                    and abs(z2 - self.angle_ref_rad) <= angle_tol_rad)


def simulate_lqr_on_truth_model(design: LqrDesign | None = None, *, model=None,
                                velocity_step_m_s: float = DEFAULT_VELOCITY_STEP_M_S,
                                angle_step_rad: float = 0.0,
                                duration_s: float = DEFAULT_DURATION_S, method: str = "DOP853",
                                rtol: float = 1e-9, atol=None, max_step: float = math.inf
                                ) -> LqrSimulation:
    """Fly the LQR on the nonlinear flexible truth model with actuators, from the design trim.

    One ODE, state [truth model (11), actuator positions (2), integrators (2)], integrated by
    :func:`scipy.integrate.solve_ivp`.  At t = 0 the state is the trim (actuators at the trim
    inputs, integrators at 0) and the references step to V_trim + ``velocity_step_m_s`` and
    angle_trim + ``angle_step_rad`` (alpha or gamma, as the design's output).

    Parameters
    ----------
    design : LqrDesign, optional
        Default :func:`design_lqr` ``()`` (Table 3.1, z = (V, alpha)).
    model : TruthModel, optional
        Parameters of the plant (default those of the design's trim, i.e. calibrated).
    velocity_step_m_s : float
        Velocity reference step [m/s] (default 100 ft/s).
    angle_step_rad : float
        Step of the alpha (or gamma) reference [rad].
    duration_s : float
        Simulated time [s] (default :data:`DEFAULT_DURATION_S`).
    method, rtol, atol, max_step
        Passed to solve_ivp; ``atol`` defaults to per-state values 1e-9 times the Bryson-like
        scales (1 m/s, 1e-3 rad, 1 m, 1e-4 m for eta, ...).

    Returns
    -------
    LqrSimulation
        With ``stop_reason``:

        * ``"completed"`` -- reached ``duration_s``;
        * ``"left_envelope"`` -- M, h or alpha crossed a thesis Table 2.2 bound (located by a
          terminal event; the plant runs with ``check_envelope=False`` so that the solver's trial
          stages may step slightly past the bound, and the trajectory ends on it);
        * ``"out_of_domain"`` -- another truth-model domain error (thermal choking, detached
          shock, cowl lip off its travel): the trajectory ends at the last accepted step;
        * ``"non_finite"`` -- a non-finite state or derivative (never propagated);
        * ``"solver_failed"``.

    Notes
    -----
    The actuators limit the commands to the Table 2.1 travel (:func:`~hsv_components.control.actuator.
    channel_derivative`), so the plant inputs never leave Table 2.1; the raw commands and their
    flags are returned for every step.
    """
    from ..physics.atmosphere import atmosphere_function
    from ..physics.truth_model import TruthModel

    design = design if design is not None else design_lqr()
    ctrl = design.controller()
    tr = design.trim
    params = model.params if model is not None else None
    # The envelope is an event (see Returns).  The input check is off because the actuator
    # states are the plant inputs and the actuator law keeps them on the travel; an explicit
    # solver's trial stages can overshoot a saturated position by O(step error) (1e-4 seen),
    # which is a property of the integrator, not of the vehicle (summary() reports the largest
    # excess on the accepted steps).
    plant = TruthModel(params, check_envelope=False, check_inputs=False)
    params = plant.params
    atm = atmosphere_function(params.atmosphere)
    n = N_STATES
    v_ref = float(tr.state[_S.VELOCITY]) + velocity_step_m_s
    z0 = ctrl.performance_output(tr.state)
    angle_ref = z0[1] + angle_step_rad
    if design.output == "v_alpha":
        refs = ((v_ref, angle_ref), {})
    else:
        refs = ((v_ref,), {"gamma_ref_rad": angle_ref})
    chans = (ELEVATOR, FUEL_AIR_RATIO)

    def rhs(t, y):
        x = y[:n]
        pos = y[n:n + 2]
        xi = y[n + 2:]
        try:
            cmd = ctrl.evaluate(x, pos, xi, *refs[0], **refs[1])
        except ValueError as exc:
            raise RunStopped("non_finite", str(exc)) from None
        out = np.empty(n + 4)
        out[:n] = plant.derivatives(t, x, pos)
        out[n] = channel_derivative(chans[0], pos[0], cmd.elevator_cmd_rad)
        out[n + 1] = channel_derivative(chans[1], pos[1], cmd.fuel_air_ratio_cmd)
        out[n + 2:] = cmd.integrator_derivative
        if not np.all(np.isfinite(out)):
            raise RunStopped("non_finite", f"non-finite derivative at t={t:.6g} s")
        return out

    y0 = np.concatenate((tr.state, tr.input, np.zeros(2)))
    if atol is None:
        scale = np.array([1.0, 1e-3, 1e-3, 1.0, 1e-3, 1e-4, 1e-3, 1e-4, 1e-3, 1e-4, 1e-3,
                          1e-3, 1e-3, 1.0, 1e-3])
        atol = 1e-9 * scale
    events, names = _envelope_events(params, atm, _S.VELOCITY, _S.ALPHA, _S.ALTITUDE)
    t, y, reason, message = integrate_with_stops(rhs, float(duration_s), y0, events, names,
                                                  method=method, rtol=rtol, atol=atol,
                                                  max_step=max_step)
    cmds = [ctrl.evaluate(row[:n], row[n:n + 2], row[n + 2:], *refs[0], **refs[1]) for row in y]
    return LqrSimulation(
        t_s=np.asarray(t), state=y[:, :n].copy(), actuator_positions=y[:, n:n + 2].copy(),
        integrator_states=y[:, n + 2:].copy(),
        commands=np.array([c.as_array() for c in cmds]),
        elevator_beyond_limit=np.array([c.elevator_beyond_limit for c in cmds]),
        fuel_air_ratio_beyond_limit=np.array([c.fuel_air_ratio_beyond_limit for c in cmds]),
        v_ref_m_s=v_ref, angle_ref_rad=angle_ref, output=design.output, stop_reason=reason,
        stop_message=message, duration_s=float(duration_s), trim=tr)
