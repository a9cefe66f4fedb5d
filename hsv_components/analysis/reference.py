"""Closed-loop reference simulation (no FMI): truth model + actuators + controller as one ODE.

This is the reference the co-simulation master is measured against (issue 3).  The state is
z = [x (11 truth-model states), delta_e actuator position, phi actuator position]; the
controller (:class:`~hsv_components.control.imc.ImcController`) is evaluated inside the
right-hand side from the current plant state, the current reference commands and the measured
(actuator) phi; its commands drive the first-order actuators of Eq. 3.6--3.7 (position limits of
Table 2.1 applied to the command, :mod:`hsv_components.control.actuator`), whose positions drive the
plant.

Integration (``simulate(method=...)``), piecewise between command switches, at the case's
tolerance (rtol 1e-9):

* by default the plants' own error-controlled integrator, one source with them: the stepping
  function of :mod:`hsv_components.integrators` (``"dopri54"``, Dormand--Prince 5(4), the
  plants' default; ``"tsit54"``, Tsitouras 5(4)) bound in plain Python to this closed loop,
  with the time as an extra state (derivative 1) so that command ramps enter.  Each call lands
  exactly on the next output time (or command switch) and the step-size memory carries on; the
  envelope of Table 2.2 is checked at every output time and a crossing located by bisection to
  :data:`EVENT_RESOLUTION_S` (1e-6 s; an excursion that leaves and re-enters the envelope
  between two output times is not seen); a model error keeps every output row before it;
* scipy ``solve_ivp`` (:data:`SCIPY_METHODS`: DOP853, Radau, LSODA, ...) as an independent
  cross-check: chunks of :data:`CHUNK_S` evaluated on the output grid, the envelope watched by
  scipy's terminal events.

The plant runs with ``check_envelope=False`` so that trial stages just beyond the envelope do
not raise; any other regime error of the plant ends the run with its message.  What was
computed before a stop is kept.  Measured on :func:`thesis_mach_tracking` (2,200 s, output every
0.05 s, limit-aware law; 2026-12-16, on a 2-core machine shared with other jobs): ``"dopri54"``
839,702 right-hand-side evaluations in 82.0 s against DOP853's 703,316 in 65.6 s back to back
(``hsv-cosim reference-thesis``; 88 and 85 s against 58 and 105 s in separate sessions),
``"tsit54"`` 838,754 in 81 s; largest differences to DOP853 |dM| 1.5e-10, |dgamma| 7.3e-10
deg, |dalpha| 1.0e-8 deg (Dormand--Prince; Tsitouras 9.1e-11, 5.7e-10 deg, 7.2e-9 deg): far
below the master's targets (1e-3, 0.01 deg, 0.02 deg).  The default takes 1.19x DOP853's
evaluations (the 5th-order pair ~18 % more than the 8th-order one at this tolerance, landing
on every output time ~17 % more; the Python stepping is ~8 % of the time) and 1.25x its wall
time, but it is the integrator the plants use; DOP853 stays one argument away.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from ..control.actuator import ELEVATOR, FUEL_AIR_RATIO, ActuatorChannel, channel_derivative
from ..errors import HsvError
from ..integrators import DEFAULT_PAIR, PAIRS, bind_pair
from ..physics.params import VehicleParameters, default_parameters
from ..state import N_STATES, StateIndex
from ..operating_points.trim import trim
from ..physics.truth_model import TruthModel
from ..thesis import NOMINAL_ALTITUDE_M, NOMINAL_MACH
from ..units import DEG

_S = StateIndex
N_Z = N_STATES + 2
#: first trial step after a command switch [s] (the default guess can be a second or more)
FIRST_STEP_S = 1e-3
#: longest stretch integrated in one solve_ivp call [s]
CHUNK_S = 5.0
#: a chunk whose integration meets a model error is integrated again in halves down to this
#: length [s]: a run that stops on a model error keeps its rows up to at most this before it
#: (scipy's methods; the project's keep every output row before the error)
MIN_CHUNK_S = 0.01
#: the project's error-controlled integrators (:data:`hsv_components.integrators.PAIRS`, the
#: plants' stepping functions bound to the closed loop)
PROJECT_METHODS = tuple(PAIRS)
#: scipy ``solve_ivp`` methods, kept as independent cross-checks
SCIPY_METHODS = ("DOP853", "Radau", "LSODA", "BDF", "RK45")
#: the reference's default: the plants' default pair (one source with the plants)
DEFAULT_METHOD = DEFAULT_PAIR
#: an envelope crossing found on the output grid is located by bisection to this [s]
EVENT_RESOLUTION_S = 1e-6
#: largest step of the project's integrators in the reference [s] (their error control, not
#: this bound, sets the step; the output grid bounds it anyway)
PROJECT_MAX_STEP_S = CHUNK_S


@dataclass(frozen=True)
class Command:
    """A reference command from ``time_s`` on: the values at ``time_s`` and their rates (a
    ramp; 0: held)."""

    time_s: float
    mach: float
    gamma_rad: float = 0.0
    mach_rate_1_s: float = 0.0
    gamma_rate_rad_s: float = 0.0

    def at(self, t: float) -> tuple[float, float]:
        """(M_r, gamma_r) at time ``t`` (>= ``time_s``).

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        tuple of float
            M_r [-] and gamma_r [rad], ramped at the command's rates from ``time_s`` on.
        """
        dt = t - self.time_s
        return self.mach + self.mach_rate_1_s * dt, self.gamma_rad + self.gamma_rate_rad_s * dt


@dataclass(frozen=True)
class ReferenceCase:
    """One closed-loop case: initial trim, commands, duration, controller set-up."""

    name: str
    mach0: float = NOMINAL_MACH
    altitude0_m: float = NOMINAL_ALTITUDE_M
    commands: tuple[Command, ...] = (Command(0.0, 10.5), )
    stop_time_s: float = 300.0
    output_interval_s: float = 0.02
    gains: tuple[float, float, float, float] | None = None  # None: the controller's defaults
    variant: str = "thesis"
    rtol: float = 1e-9
    atol_scale: float = 1e-9
    #: the limit-aware IMC (observer, command shaping, engine limit; beyond the thesis) instead
    #: of the thesis's law
    limit_aware: bool = False


@dataclass
class ReferenceResult:
    """Time histories on the output grid (SI) and the stop reason."""

    case: ReferenceCase
    t: np.ndarray
    z: np.ndarray  # (n, 13): plant states, delta_e position, phi position
    mach: np.ndarray
    mach_ref: np.ndarray
    gamma_ref: np.ndarray
    elevator_cmd_rad: np.ndarray
    fuel_air_ratio_cmd: np.ndarray
    alpha_ref_rad: np.ndarray
    q_ref_rad_s: np.ndarray
    flags: np.ndarray
    stop_reason: str
    completed: bool
    method: str
    rhs_evaluations: int
    wall_time_s: float
    extra: dict = field(default_factory=dict)

    @property
    def gamma_rad(self) -> np.ndarray:
        """The flight-path angle theta - alpha [rad] at every sample."""
        return self.z[:, _S.PITCH_ANGLE] - self.z[:, _S.ALPHA]


class ClosedLoop:
    """Right-hand side of plant + actuators + controller (``f(t, z)``)."""

    def __init__(self, case: ReferenceCase, params: VehicleParameters | None = None,
                 controller=None, elevator: ActuatorChannel = ELEVATOR,
                 fuel: ActuatorChannel = FUEL_AIR_RATIO):
        from ..control.imc import ImcController
        self.case = case
        self.params = params or default_parameters()
        self.plant = TruthModel(self.params, check_envelope=False)
        if controller is None:
            kw = {"variant": case.variant}
            if case.gains is not None:
                kw["gains"] = case.gains
            if case.limit_aware:
                from ..control.limit_aware import LIMIT_AWARE_ALPHA_REF_LIMITS_RAD, LimitAwareImc
                controller = LimitAwareImc(ImcController(
                    alpha_ref_limits_rad=LIMIT_AWARE_ALPHA_REF_LIMITS_RAD, **kw))
            else:
                controller = ImcController(**kw)
        self.controller = controller
        self.elevator = elevator
        self.fuel = fuel
        self.evaluations = 0
        self.last_t = 0.0
        self.trim = trim(TruthModel(self.params), mach=case.mach0, altitude_m=case.altitude0_m)
        self._cmds = sorted(case.commands, key=lambda c: c.time_s)
        #: a controller with internal states (the limit-aware IMC: observer and command filter)
        #: adds them to z after the actuator positions
        self.n_controller = int(getattr(controller, "N_STATES", 0))
        self.n_z = N_Z + self.n_controller
        #: the last stateful controller output (LimitAwareOutput) of control()
        self.last_output = None

    def command(self, t: float) -> Command:
        """The command in force at time ``t`` [s] (the last one at or before it).

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        Command
            The command (before the first one: the case's start Mach, gamma 0).
        """
        cmd = Command(0.0, self.case.mach0, 0.0)
        for c in self._cmds:
            if c.time_s <= t:
                cmd = c
        return cmd

    def initial_state(self) -> np.ndarray:
        """The closed loop's initial state: the trim, the actuators at the trim inputs, the
        controller initialized.
        """
        z = np.empty(self.n_z)
        z[:N_STATES] = self.trim.state
        z[N_STATES] = self.trim.elevator_rad
        z[N_STATES + 1] = self.trim.fuel_air_ratio
        if self.n_controller:
            self.controller.initialize(self.measurement(z), *self.command(0.0).at(0.0))
            z[N_Z:] = self.controller.state_vector()
        return z

    def measurement(self, z: np.ndarray):
        """What a stateful controller measures at z (the plant's outputs and the actuator
        positions, limited to their travel as the plant sees them).

        Parameters
        ----------
        z : numpy.ndarray
            Closed-loop state: plant (11), elevator [rad] and fuel-to-air ratio positions, then the
            controller's states (if any).

        Returns
        -------
        Measurement
            M [-], gamma, alpha [rad], Q [rad/s], h [m], eta [m], and the actuator positions.
        """
        from ..control.limit_aware import Measurement
        x = z[:N_STATES]
        a = self.plant.atmosphere_state(float(x[_S.ALTITUDE]))[3]
        de = min(max(float(z[N_STATES]), self.elevator.position_min), self.elevator.position_max)
        phi = min(max(float(z[N_STATES + 1]), self.fuel.position_min), self.fuel.position_max)
        return Measurement(float(x[_S.VELOCITY]) / a, float(x[_S.PITCH_ANGLE] - x[_S.ALPHA]),
                           float(x[_S.ALPHA]), float(x[_S.PITCH_RATE]), float(x[_S.ALTITUDE]),
                           (float(x[_S.ETA1]), float(x[_S.ETA2]), float(x[_S.ETA3])), de, phi)

    def control(self, t: float, z: np.ndarray, cmd: Command | None = None):
        """The Mach number and the controller's output at time ``t`` [s] and state ``z``.

        Parameters
        ----------
        t : float
            Time [s].
        z : numpy.ndarray
            Closed-loop state: plant (11), elevator [rad] and fuel-to-air ratio positions, then the
            controller's states (if any).
        cmd : Command, optional
            The command (default: the one in force at ``t``).

        Returns
        -------
        tuple
            ``(M [-], the law's output)``.
        """
        cmd = cmd or self.command(t)
        if self.n_controller:
            out, _ = self.controller_rhs(z, cmd, t)
            return self.measurement(z).mach, out.law
        x = z[:N_STATES]
        a = self.plant.atmosphere_state(float(x[_S.ALTITUDE]))[3]
        mach = float(x[_S.VELOCITY]) / a
        gamma = float(x[_S.PITCH_ANGLE] - x[_S.ALPHA])
        out = self.controller.evaluate(mach, gamma, float(x[_S.ALPHA]), float(x[_S.PITCH_RATE]),
                                       float(x[_S.ALTITUDE]),
                                       (float(x[_S.ETA1]), float(x[_S.ETA2]), float(x[_S.ETA3])),
                                       *cmd.at(t), phi_measured=float(z[N_STATES + 1]))
        return mach, out

    def controller_rhs(self, z: np.ndarray, cmd: Command, t: float):
        """A stateful controller's output and state derivative at z.

        Parameters
        ----------
        z : numpy.ndarray
            Closed-loop state: plant (11), elevator [rad] and fuel-to-air ratio positions, then the
            controller's states (if any).
        cmd : Command
            The command in force.
        t : float
            Time [s] (the command's ramp).

        Returns
        -------
        tuple
            ``(LimitAwareOutput, the controller's state derivative)``.
        """
        self.controller.set_state_vector(z[N_Z:])
        out, zc_dot = self.controller.rhs(self.measurement(z), *cmd.at(t))
        self.last_output = out
        return out, zc_dot

    def rhs(self, t: float, z: np.ndarray, cmd: Command) -> np.ndarray:
        """The closed loop's state derivative at time ``t`` [s] and state ``z`` (plant, actuators,
        controller).

        Parameters
        ----------
        t : float
            Time [s].
        z : numpy.ndarray
            Closed-loop state: plant (11), elevator [rad] and fuel-to-air ratio positions, then the
            controller's states (if any).
        cmd : Command
            The command in force.

        Returns
        -------
        numpy.ndarray
            dz/dt, the shape of ``z``.

        Raises
        ------
        EnvelopeError, InputLimitError, OutOfDomainError
            Where the plant leaves its domain (when it checks it).
        """
        self.evaluations += 1
        self.last_t = t
        dz = np.empty(self.n_z)
        if self.n_controller:
            full, zc_dot = self.controller_rhs(z, cmd, t)
            out = full.law
            dz[N_Z:] = zc_dot
        else:
            _, out = self.control(t, z, cmd)
        # The actuator positions never leave their travel (the command is limited and the lag
        # moves towards it), but a Runge--Kutta trial stage extrapolates them and can step past a
        # limit the position is resting on.  The plant sees the trial position limited to the
        # travel; accepted states are checked against the travel in simulate().
        de = min(max(float(z[N_STATES]), self.elevator.position_min), self.elevator.position_max)
        phi = min(max(float(z[N_STATES + 1]), self.fuel.position_min), self.fuel.position_max)
        dz[:N_STATES] = self.plant.derivatives(t, z[:N_STATES], (de, phi))
        dz[N_STATES] = channel_derivative(self.elevator, float(z[N_STATES]), out.elevator_cmd_rad)
        dz[N_STATES + 1] = channel_derivative(self.fuel, float(z[N_STATES + 1]), out.fuel_air_ratio_cmd)
        return dz

    def envelope_events(self):
        """The terminal events of the integration: leaving the Mach and altitude envelope."""
        p = self.params
        plant = self.plant

        def mk(fun, name):
            fun.terminal = True
            fun.name = name
            return fun

        def mach_lo(t, z):
            return z[_S.VELOCITY] / plant.atmosphere_state(float(z[_S.ALTITUDE]))[3] - p.mach_range[0]

        def mach_hi(t, z):
            return p.mach_range[1] - z[_S.VELOCITY] / plant.atmosphere_state(float(z[_S.ALTITUDE]))[3]
        return [
            mk(lambda t, z, *a: z[_S.ALPHA] - p.alpha_range_rad[0], "alpha_rad below -5 deg"),
            mk(lambda t, z, *a: p.alpha_range_rad[1] - z[_S.ALPHA], "alpha_rad above 10 deg"),
            mk(lambda t, z, *a: z[_S.ALTITUDE] - p.altitude_range_m[0], "altitude_m below 85,000 ft"),
            mk(lambda t, z, *a: p.altitude_range_m[1] - z[_S.ALTITUDE], "altitude_m above 135,000 ft"),
            mk(lambda t, z, *a: mach_lo(t, z), "mach below 8"),
            mk(lambda t, z, *a: mach_hi(t, z), "mach above 12"),
        ]


#: the limit-aware controller's outputs the reference records (extra["controller"]), named as
#: the controller FMU's outputs
_CONTROLLER_COLUMNS = ("mach_ref_shaped", "gamma_ref_shaped_rad", "d_mach_1_s", "d_gamma_rad_s",
                       "d_q_rad_s2", "phi_upper_bound", "ceiling_altitude_m", "limit_flags")


def with_trim_offset(case: ReferenceCase, law, params: VehicleParameters | None = None):
    """``law`` with the trim offset solved at the case's trim
    (:func:`hsv_components.control.trim_offset.solve_trim_offset`), as the controller FMU's
    ``trim_offset`` option solves it at initialization.

    Parameters
    ----------
    case : ReferenceCase
        The case (its start and first command).
    law : ImcController
        The law as designed.
    params : VehicleParameters, optional
        The plant's parameters (default: the calibrated record).

    Returns
    -------
    TrimOffsetImc
        The law with its trim offset.

    Raises
    ------
    ValueError
        If the offset cannot be solved (see :func:`solve_trim_offset`).
    """
    from ..control.trim_offset import solve_trim_offset
    loop = ClosedLoop(case, params, law)
    z = loop.initial_state()
    x = z[:N_STATES]
    mach, _ = loop.control(0.0, z, Command(0.0, case.mach0, 0.0))
    return solve_trim_offset(law, mach, float(x[_S.PITCH_ANGLE] - x[_S.ALPHA]), float(x[_S.ALPHA]),
                             float(x[_S.PITCH_RATE]), float(x[_S.ALTITUDE]),
                             (float(x[_S.ETA1]), float(x[_S.ETA2]), float(x[_S.ETA3])),
                             loop.trim.elevator_rad, loop.trim.fuel_air_ratio)


def _integrate_scipy(loop: ClosedLoop, case: ReferenceCase, method: str, z, edges, grid, atol):
    """scipy ``solve_ivp`` piecewise between the command switches, in chunks of at most
    :data:`CHUNK_S` (integrated again in halves down to :data:`MIN_CHUNK_S` when one meets a
    model error), terminal envelope events located by scipy."""
    # segments between command switches, cut into chunks so that a failure keeps what came before
    bounds = [0.0]
    for a, b in zip(edges[:-1], edges[1:]):
        n = max(1, int(math.ceil((b - a) / CHUNK_S)))
        bounds += [a + (b - a) * (i + 1) / n for i in range(n)]
        bounds[-1] = b
    ts, zs = [], []
    events = loop.envelope_events()
    stop_reason, completed = "stop time reached", True
    chunks = list(zip(bounds[:-1], bounds[1:]))
    while chunks:
        a, b = chunks.pop(0)
        cmd = loop.command(a)
        pts = grid[(grid >= a) & (grid <= b)]
        if ts and pts.size and pts[0] <= ts[-1][-1]:
            pts = pts[1:]
        try:
            sol = solve_ivp(loop.rhs, (a, b), z, method=method, t_eval=pts, args=(cmd,), rtol=case.rtol,
                            atol=atol, events=events, first_step=FIRST_STEP_S)
        except HsvError as exc:
            if b - a > MIN_CHUNK_S:
                # keep what can be kept: integrate the chunk again in halves, up to the error
                m = 0.5 * (a + b)
                chunks[:0] = [(a, m), (m, b)]
                continue
            stop_reason = (f"plant or controller error at t={loop.last_t:.6g} s "
                           f"(in a trial step after t={ts[-1][-1] if ts else a:.6g} s): {exc}")
            completed = False
            break
        if sol.t.size:
            ts.append(sol.t)
            zs.append(sol.y.T)
        if sol.status == 1:  # a terminal event
            for ev, te in zip(events, sol.t_events):
                if te.size:
                    stop_reason = f"left the envelope at t={te[0]:.6g} s: {ev.name}"
            completed = False
            break
        if sol.status < 0:
            stop_reason, completed = f"integrator failed after t={a:.6g} s: {sol.message}", False
            break
        z = sol.y[:, -1] if sol.y.size else z
        # the state at the segment end, for the next segment (integrate to b exactly)
        if not sol.t.size or sol.t[-1] < b:
            tail = solve_ivp(loop.rhs, (sol.t[-1] if sol.t.size else a, b), z, method=method,
                             args=(cmd,), rtol=case.rtol, atol=atol, first_step=FIRST_STEP_S)
            z = tail.y[:, -1]
    return ts, zs, stop_reason, completed


def _integrate_project(loop: ClosedLoop, case: ReferenceCase, method: str, z, edges, grid, atol, extra):
    """The plants' error-controlled pair ``method`` on the closed loop: piecewise between the
    command switches, each call of the stepping function ending exactly on the next output
    time (or switch), its step-size memory carried on within a segment; the envelope of Table
    2.2 checked at every output time, a crossing located by bisection to
    :data:`EVENT_RESOLUTION_S`; a model error keeps every output row before it."""
    step_fn = _LOOP_STEPPERS[method]
    n = loop.n_z
    atol_t = atol.tolist() + [1.0]  # the time state: its error estimate is rounding
    rtol = case.rtol
    events = loop.envelope_events()
    stats = [0.0, 0.0, 0.0]
    ts, zs = [np.array([0.0])], [z.reshape(1, -1).copy()]
    rows_t, rows_z = [], []
    t, zl = 0.0, z.tolist()
    stop_reason, completed = "stop time reached", True

    def advance(z_from, t_from, h, h_try, cmd):
        out = [0.0] * (n + 1)
        h_next = step_fn(loop, cmd, z_from + [0.0], [t_from], h, rtol, atol_t, h_try, PROJECT_MAX_STEP_S,
                         out, stats)
        return out[:n], h_next

    def outside(t_at, z_at):
        za = np.array(z_at)
        values = [ev(t_at, za) for ev in events]
        worst = int(np.argmin(values))
        return values[worst] < 0.0, events[worst].name

    for a, b in zip(edges[:-1], edges[1:]):
        cmd = loop.command(a)
        eps = 1e-9 * max(1.0, abs(b))
        pts = grid[(grid > t + eps) & (grid <= b + eps)]
        targets = [(min(float(p), b), float(p)) for p in pts]  # (integrate to, record as)
        if not targets or targets[-1][0] < b - eps:
            targets.append((b, math.nan))  # a switch between output times: not recorded
        h_try = FIRST_STEP_S
        for target, t_row in targets:
            h = target - t
            if h <= 0.0:
                continue
            try:
                z_new, h_next = advance(zl, t, h, h_try, cmd)
            except HsvError as exc:
                stop_reason = (f"plant or controller error at t={loop.last_t:.6g} s "
                               f"(in a trial step after t={t:.6g} s): {exc}")
                completed = False
                break
            except ValueError as exc:  # the step controller gave up
                stop_reason, completed = f"integrator failed after t={t:.6g} s: {exc}", False
                break
            left, name = outside(target, z_new)
            if left:  # bisect the crossing: [t, t + lo] inside, t + hi outside
                lo, hi = 0.0, h
                while hi - lo > EVENT_RESOLUTION_S:
                    mid = 0.5 * (lo + hi)
                    try:
                        z_mid, _ = advance(zl, t, mid, h_try, cmd)
                        left_mid, name_mid = outside(t + mid, z_mid)
                    except HsvError:  # a trial stage beyond a regime limit: beyond the crossing
                        left_mid, name_mid = True, name
                    if left_mid:
                        hi, name = mid, name_mid
                    else:
                        lo = mid
                stop_reason = f"left the envelope at t={t + hi:.6g} s: {name}"
                completed = False
                break
            t, zl, h_try = target, z_new, h_next
            if t_row == t_row:
                rows_t.append(t_row)
                rows_z.append(z_new)
        if not completed:
            break
    if rows_t:
        ts.append(np.array(rows_t))
        zs.append(np.array(rows_z))
    extra["steps_accepted"], extra["steps_rejected"] = int(stats[0]), int(stats[1])
    return ts, zs, stop_reason, completed


def _loop_derivatives(loop, cmd, x, u, out) -> None:
    """The closed loop in the integrators' ``f(k, aux, x, u, out)`` form: ``k`` the
    :class:`ClosedLoop`, ``aux`` the command, ``x`` = [z, time since ``u[0]``] (the time as a
    state with derivative 1, so that the autonomous stepping functions of the plants integrate
    the command ramps too; the stages' times are exact up to rounding)."""
    n = len(x) - 1
    dz = loop.rhs(u[0] + x[n], np.array(x[:n]), cmd)
    out[:n] = dz.tolist()
    out[n] = 1.0


#: the plants' stepping functions bound to the closed loop (plain Python: the controller is)
_LOOP_STEPPERS = {key: bind_pair(_loop_derivatives, key) for key in PAIRS}


def simulate(case: ReferenceCase, method: str = DEFAULT_METHOD, params: VehicleParameters | None = None,
             controller=None) -> ReferenceResult:
    """Integrate one case; see the module docstring.

    ``method``: one of :data:`PROJECT_METHODS` (the plants' error-controlled pairs, default
    ``"dopri54"``) or :data:`SCIPY_METHODS` (scipy ``solve_ivp``, the cross-check).

    Parameters
    ----------
    case : ReferenceCase
        The case.
    method : str, optional
        The integrator.
    params : VehicleParameters, optional
        The plant's parameters (default: the calibrated record).
    controller : optional
        The control law (default: the one the case builds).

    Returns
    -------
    ReferenceResult
        Time histories on the case's output grid (SI), the stop reason and the statistics.

    Raises
    ------
    ValueError
        For an unknown ``method``.
    """
    if method not in PROJECT_METHODS and method not in SCIPY_METHODS:
        raise ValueError(f"simulate: method={method!r} is not allowed; the project's integrators "
                         f"{', '.join(PROJECT_METHODS)} or scipy's {', '.join(SCIPY_METHODS)}")
    t0w = time.perf_counter()
    loop = ClosedLoop(case, params, controller)
    z = loop.initial_state()
    switch = sorted({c.time_s for c in case.commands if 0.0 < c.time_s < case.stop_time_s})
    edges = [0.0] + switch + [case.stop_time_s]
    n_out = int(round(case.stop_time_s / case.output_interval_s))
    grid = np.linspace(0.0, case.stop_time_s, n_out + 1)
    atol = case.atol_scale * np.array([100.0, 1e-2, 1e-2, 100.0, 1e-2] + [1e-2, 1.0] * 3 + [1e-2, 1e-2]
                                      + [1e-2, 1e-2, 1e-2, 1e-2, 1e-2, 1e-2, 1e-2, 100.0][:loop.n_controller])
    extra: dict = {}
    if method in PROJECT_METHODS:
        ts, zs, stop_reason, completed = _integrate_project(loop, case, method, z, edges, grid, atol, extra)
    else:
        ts, zs, stop_reason, completed = _integrate_scipy(loop, case, method, z, edges, grid, atol)
    t = np.concatenate(ts) if ts else np.zeros(0)
    zz = np.vstack(zs) if zs else np.zeros((0, loop.n_z))
    travel_excess = 0.0
    for j, ch in ((N_STATES, loop.elevator), (N_STATES + 1, loop.fuel)):
        if zz.size:
            travel_excess = max(travel_excess, float(np.max(zz[:, j] - ch.position_max)),
                                float(np.max(ch.position_min - zz[:, j])))
    mach = np.empty(t.size)
    de_c, phi_c, ar, qr, fl, mr, gr = (np.empty(t.size) for _ in range(7))
    fl = np.zeros(t.size, dtype=np.int64)
    ctrl_cols = {k: np.empty(t.size) for k in _CONTROLLER_COLUMNS} if loop.n_controller else {}
    for i, (ti, zi) in enumerate(zip(t, zz)):
        cmd = loop.command(ti)
        m, out = loop.control(ti, zi, cmd)
        mach[i], de_c[i], phi_c[i] = m, out.elevator_cmd_rad, out.fuel_air_ratio_cmd
        ar[i], qr[i], fl[i] = out.alpha_ref_rad, out.q_ref_rad_s, out.flags
        mr[i], gr[i] = cmd.at(ti)
        if ctrl_cols:
            lo = loop.last_output
            for k, v in zip(_CONTROLLER_COLUMNS, (lo.mach_ref_shaped, lo.gamma_ref_shaped_rad,
                                                  lo.disturbance[0], lo.disturbance[1], lo.disturbance[2],
                                                  lo.phi_upper_bound, lo.ceiling_altitude_m, lo.limit_flags)):
                ctrl_cols[k][i] = v
    return ReferenceResult(case=case, t=t, z=zz, mach=mach, mach_ref=mr, gamma_ref=gr,
                           elevator_cmd_rad=de_c, fuel_air_ratio_cmd=phi_c, alpha_ref_rad=ar,
                           q_ref_rad_s=qr, flags=fl, stop_reason=stop_reason, completed=completed,
                           method=method, rhs_evaluations=loop.evaluations,
                           wall_time_s=time.perf_counter() - t0w,
                           extra={"actuator_travel_excess": travel_excess, "controller": ctrl_cols, **extra})


# ---------------------------------------------------------------------------------------
def settle_time(t: np.ndarray, err: np.ndarray, band: float, t_from: float = 0.0) -> float:
    """First time after ``t_from`` from which |err| stays below ``band`` to the end (nan if never).

    Parameters
    ----------
    t : numpy.ndarray
        Times [s], ascending.
    err : numpy.ndarray
        Error, the same shape.
    band : float
        Band on |err|, in the unit of ``err``.
    t_from : float, optional
        Start of the search [s].

    Returns
    -------
    float
        Settling time [s] (absolute, not relative to ``t_from``), or NaN.
    """
    sel = t >= t_from
    tt, ee = t[sel], np.abs(err[sel])
    outside = np.nonzero(ee >= band)[0]
    if outside.size == 0:
        return float(tt[0]) if tt.size else math.nan
    last = outside[-1]
    return float(tt[last + 1]) if last + 1 < tt.size else math.nan


def tracking_metrics(res: ReferenceResult) -> dict:
    """Settling of M (0.01) and gamma (0.01 deg) per command, limit occupancy, NMP extrema.

    Parameters
    ----------
    res : ReferenceResult
        The result of :func:`simulate`.

    Returns
    -------
    dict
        ``stop_reason``, ``completed`` and ``phases``: per command, settling times [s], end
        errors (M; gamma in deg), time at the throttle and elevator limits [s], gamma extrema
        [deg] and the peak alpha error [deg].
    """
    t = res.t
    g = res.gamma_rad
    alpha = res.z[:, _S.ALPHA]
    phi = res.z[:, N_STATES + 1]
    de = res.z[:, N_STATES]
    cmds = sorted(res.case.commands, key=lambda c: c.time_s)
    out = {"stop_reason": res.stop_reason, "completed": res.completed, "phases": []}
    for i, c in enumerate(cmds):
        t_end = cmds[i + 1].time_s if i + 1 < len(cmds) else res.case.stop_time_s
        sel = (t >= c.time_s) & (t < t_end)
        if not np.any(sel):
            continue
        tm = settle_time(t[sel], res.mach[sel] - c.mach, 0.01, c.time_s)
        tg = settle_time(t[sel], g[sel] - c.gamma_rad, 0.01 * DEG, c.time_s)
        dt = np.diff(t[sel], append=t[sel][-1])
        out["phases"].append({
            "command_time_s": c.time_s, "mach_ref": c.mach,
            "mach_settle_time_s": tm - c.time_s, "gamma_settle_time_s": tg - c.time_s,
            "mach_error_at_end": float(res.mach[sel][-1] - c.mach),
            "gamma_error_at_end_deg": float((g[sel][-1] - c.gamma_rad) / DEG),
            "phi_at_upper_limit_s": float(np.sum(dt[phi[sel] >= FUEL_AIR_RATIO.position_max - 1e-6])),
            "phi_at_lower_limit_s": float(np.sum(dt[phi[sel] <= FUEL_AIR_RATIO.position_min + 1e-6])),
            "elevator_at_limit_s": float(np.sum(dt[np.abs(de[sel]) >= ELEVATOR.position_max - 1e-6])),
            "gamma_min_deg": float(np.min(g[sel]) / DEG), "gamma_max_deg": float(np.max(g[sel]) / DEG),
            "alpha_error_peak_deg": float(np.max(np.abs(alpha[sel] - res.alpha_ref_rad[sel])) / DEG),
        })
    return out


def compare(a: ReferenceResult, b: ReferenceResult) -> dict:
    """Largest differences of M, gamma [deg] and alpha [deg] on the common output times.

    Parameters
    ----------
    a, b : ReferenceResult
        The two results.

    Returns
    -------
    dict
        ``samples``, ``max_abs_mach``, ``max_abs_gamma_deg`` [deg], ``max_abs_alpha_deg``
        [deg] and the two ``methods``.

    Raises
    ------
    ValueError
        If the output times differ (beyond 1e-9 s) or one result is empty.
    """
    n = min(a.t.size, b.t.size)
    if n == 0 or not np.allclose(a.t[:n], b.t[:n], rtol=0.0, atol=1e-9):
        raise ValueError("compare: the two results have no common output grid")
    return {
        "samples": n,
        "max_abs_mach": float(np.max(np.abs(a.mach[:n] - b.mach[:n]))),
        "max_abs_gamma_deg": float(np.max(np.abs(a.gamma_rad[:n] - b.gamma_rad[:n])) / DEG),
        "max_abs_alpha_deg": float(np.max(np.abs(a.z[:n, _S.ALPHA] - b.z[:n, _S.ALPHA])) / DEG),
        "methods": [a.method, b.method],
    }


def nonminimum_phase_start(res: ReferenceResult, window_s: float = 5.0) -> dict:
    """Signed extrema of the first seconds after the first command (thesis Fig. 4.9): the
    elevator's first move, the pitch rate's first extremum and the flight-path angle's first
    excursions, with their times.

    Parameters
    ----------
    res : ReferenceResult
        The result of :func:`simulate`.
    window_s : float, optional
        Window from t = 0 [s].

    Returns
    -------
    dict
        Elevator change [deg], pitch rate peak [deg/s] and gamma change extrema [deg] relative
        to the start, each with its time [s].
    """
    sel = res.t <= window_s
    t = res.t[sel]
    de = res.z[sel, N_STATES] - res.z[0, N_STATES]
    q = res.z[sel, _S.PITCH_RATE]
    g = res.gamma_rad[sel] - res.gamma_rad[0]
    i_de = int(np.argmax(np.abs(de)))
    i_q = int(np.argmax(np.abs(q)))
    i_gmax, i_gmin = int(np.argmax(g)), int(np.argmin(g))
    return {
        "elevator_peak_change_deg": float(de[i_de] / DEG), "elevator_peak_time_s": float(t[i_de]),
        "pitch_rate_peak_deg_s": float(q[i_q] / DEG), "pitch_rate_peak_time_s": float(t[i_q]),
        "gamma_max_deg": float(g[i_gmax] / DEG), "gamma_max_time_s": float(t[i_gmax]),
        "gamma_min_deg": float(g[i_gmin] / DEG), "gamma_min_time_s": float(t[i_gmin]),
    }


def command_response(res: ReferenceResult, command_time_s: float, window_s: float = 10.0) -> dict:
    """Signed flight-path extrema in the window after a command (thesis Fig. 4.8).

    Parameters
    ----------
    res : ReferenceResult
        The result of :func:`simulate`.
    command_time_s : float
        Time of the command [s].
    window_s : float, optional
        Window after the command [s].

    Returns
    -------
    dict
        Gamma change extrema [deg] relative to the window's start and their times after the
        command [s].
    """
    sel = (res.t >= command_time_s) & (res.t <= command_time_s + window_s)
    t = res.t[sel]
    g = res.gamma_rad[sel] - res.gamma_rad[sel][0]
    i_min, i_max = int(np.argmin(g)), int(np.argmax(g))
    return {"gamma_min_deg": float(g[i_min] / DEG), "gamma_min_time_s": float(t[i_min] - command_time_s),
            "gamma_max_deg": float(g[i_max] / DEG), "gamma_max_time_s": float(t[i_max] - command_time_s)}


# ---------------------------------------------------------------------------------------
# The thesis's Section 4.4 scenario on our truth model
# ---------------------------------------------------------------------------------------
#: Command switch and stop times of the Mach-tracking scenario, derived from the truth model
#: with the default gains and the exact variant of the thesis's law: its acceleration
#: 8.89 -> 10.5 settles (|M - M_r| < 0.01 and stays) after 1316 s with phi at 1.1 for 1331 s,
#: so the 9.5 command comes at 1800 s (36 % margin); the deceleration settles in 153 s (M) and
#: 298 s (|gamma| < 0.01 deg), so the run ends at 2200 s.  The thesis's law is that slow because
#: it climbs 6,650 ft with phi saturated, where the full-throttle thrust margin is about 6x
#: smaller; the limit-aware law holds the altitude and settles after 532 s (docs/controller.md).
THESIS_SWITCH_S = 1800.0
THESIS_STOP_S = 2200.0


def thesis_mach_tracking(variant: str = "exact", gains=None, output_interval_s: float = 0.05,
                         limit_aware: bool = True) -> ReferenceCase:
    """Table 4.2 start, M_r 8.89 -> 10.5 at 0 s -> 9.5 at :data:`THESIS_SWITCH_S`, gamma_r 0;
    by default with the limit-aware law (the controller FMU's default), ``limit_aware=False``:
    the thesis's law alone.

    Parameters
    ----------
    variant : {"thesis", "exact"}, optional
        Variant of the thesis's law.
    gains : tuple of float, optional
        The law's gains (None: the controller's defaults).
    output_interval_s : float, optional
        Output interval [s].
    limit_aware : bool, optional
        Whether the limit-aware law is used.

    Returns
    -------
    ReferenceCase
        The case.
    """
    return ReferenceCase("thesis_mach_tracking", commands=(Command(0.0, 10.5), Command(THESIS_SWITCH_S, 9.5)),
                         stop_time_s=THESIS_STOP_S, output_interval_s=output_interval_s, gains=gains,
                         variant=variant, limit_aware=limit_aware)


def thesis_gains_case(variant: str = "exact", mach_ref: float = 8.9) -> ReferenceCase:
    """The Table 4.2 start with the Table 4.3 gains (1, 7, 1, 4), 60 s, and a Mach command small
    enough to keep the throttle off its limit (0.01 above trim): the unsaturated loop, whose
    linearization the gain check finds unstable.  (With the 10.5 command the throttle saturates,
    step 1 drops the Mach row, and the remaining loop happens to be stable for these gains.)

    Parameters
    ----------
    variant : {"thesis", "exact"}, optional
        Variant of the thesis's law.
    mach_ref : float, optional
        The Mach command [-].

    Returns
    -------
    ReferenceCase
        The case.
    """
    from ..control.imc import TABLE_4_3
    return ReferenceCase("thesis_gains", commands=(Command(0.0, mach_ref),), stop_time_s=60.0,
                         output_interval_s=0.02, gains=tuple(TABLE_4_3), variant=variant)


def save_result(res: ReferenceResult, path) -> None:
    """Time histories to a compressed .npz with named columns (SI).

    Parameters
    ----------
    res : ReferenceResult
        The result of :func:`simulate`.
    path : str or path-like
        The output file (numpy adds ``.npz`` when missing).
    """
    from ..state import STATE_NAMES
    np.savez_compressed(path, t_s=res.t, z=res.z, columns=np.array(list(STATE_NAMES) + [
        "elevator_position_rad", "fuel_air_ratio_position"]), mach=res.mach, mach_ref=res.mach_ref,
        gamma_ref_rad=res.gamma_ref, elevator_cmd_rad=res.elevator_cmd_rad,
        fuel_air_ratio_cmd=res.fuel_air_ratio_cmd, alpha_ref_rad=res.alpha_ref_rad,
        q_ref_rad_s=res.q_ref_rad_s, flags=res.flags)
