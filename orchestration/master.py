"""The co-simulation master: steps FMI 2.0 co-simulation FMUs together on fmpy.

Call order (as libcosim documents its execution)::

    master = Master(instances, connections, options)   # 1. set-up: FMUs instantiated
    master.initialize(start_values)                     # 2. parameters, initialization mode, outputs
    master.run(stop_time_s, stops, observer)            # 3. the stepping loop (or advance(h_s))
    master.terminate()                                  # 4. terminate and free

Exchange: Gauss--Seidel (default) in an order derived from the declared output dependencies
(an FMU is stepped after the FMUs it takes inputs from; a cycle is cut before an FMU whose
outputs do not depend on its inputs -- a plant or an actuator; a cycle of direct feedthrough
is an algebraic loop and an error naming the variables), or Jacobi (all FMUs stepped with the
inputs of the start of the step).

Step-size modes (``MasterOptions.mode``):

* ``"fixed"``: constant communication step;
* ``"variable"``: error control with rollback.  Each macro step H is taken once and as two
  halves from the same saved states (``fmi2GetFMUstate``/``fmi2SetFMUstate`` of every FMU;
  the single step only of the FMUs the monitored values depend on,
  :meth:`Master.estimate_components`, and the first half of an FMU stepped before all it
  exchanges with only once, :meth:`Master.shared_first_half`);
  the local error of the monitored coupling variables is the Richardson estimate
  (y_H - y_H/2)/(2^p - 1) with p = 1 (the zero-order hold), its weighted RMS norm over
  (atol + rtol |y|) decides acceptance (:mod:`orchestration.step_control`); an accepted step
  keeps the two-half result, a rejected one restores the states and retries smaller.  An
  ``fmi2Discard`` from an FMU is a rejection; a Discard at h_min stops the run with the FMU's
  logged reason;
* ``"variable_embedded"``: error control with rollback in one pass, from the FMUs' own local
  error estimates (:attr:`MasterOptions.error_estimates`; by default the output
  ``coupling_error_<v>`` of each monitored variable's FMU, which the plant FMUs provide).  The
  step H is taken once; then the inputs of the FMUs that own the estimates are set to the
  outputs of the end of the step, and the estimates read: for a plant, the local error that
  holding its inputs u_0 over the step implies when they should have moved (linearly) to u_1,
  (H/2) df + (H^2/6) A df with df = f(x, u_1) - f(x, u_0), mapped onto the output -- the
  coupling error of the zero-order hold to second order, the quantity the Richardson
  difference measures in the
  project's loop (the plant, stepped first, sees in the second half only the change of its
  inputs).  Its weighted RMS decides as in ``"variable"`` (local error ~ H^2); a rejected step
  restores every FMU.  One doStep per FMU and one state save per accepted step, where the
  Richardson step takes the plant 1.5 H and the others two half steps.  It propagates the
  single step whose error it estimates, so at the same tolerance it takes more steps (1.4x on
  the test lag, 1.3x on ``thesis_mach_tracking``);
* ``"variable_no_rollback"``: for FMUs that cannot save state: the next step comes from the
  coupling defect |input held over the step - the source output at its end|, normalized the
  same way; nothing is retaken.

Steps land exactly on the stop points (events, output times, the stop time): time is an
integer number of ticks (:data:`~orchestration.step_control.TICK_S`).  After an event the
variable modes restart at ``h_initial_s`` (:meth:`Master.run`).

Error norm: the weighted RMS over the monitored variables of e_i / (atol_i + rtol_i |y_i|).
The monitored variables are ``MasterOptions.monitored``; by default the connection sources that
do not depend directly on an input of their FMU, of FMUs that no such output drives (the plant's
outputs; not the actuators' positions, driven by the controller's commands, nor the commands or a
sensor's measurements, which jump at events, noise samples and limits;
:func:`~orchestration.step_control.default_monitored` gives the rule and why).  The weights come
with ``step_control.rtol``/``atol`` for every variable unless ``MasterOptions.tolerances``
names its own (``{"plant.alpha_rad": (rtol, atol)}``, either may be None = the default): M is
of order 10 and dimensionless, gamma and alpha are a few hundredths of a radian, so one atol
does not fit every signal.  In ``variable_no_rollback`` mode the same per-variable tolerances
apply to the coupling defect of each connection, keyed by its source variable.  On the
thesis's Mach-tracking scenario the default tolerances (rtol 1e-5, atol 1e-6 on M, gamma,
alpha, Q) keep the deviations from the monolithic reference at |dM| 1.4e-5, |dgamma| 1.4e-4
deg and |dalpha| 3.5e-3 deg (targets 1e-3, 0.01 deg, 0.02 deg; ``benchmarks/bench_master.py``).

Cost of the loop.  The FMI calls of the stepping loop go straight to the FMU's shared library
through ctypes prototypes made once per FMU (:class:`~orchestration.fmi_binding.FmuInstance`), with value-reference and
value arrays built once: per FMU **one** ``fmi2GetReal`` for all its connected and monitored
outputs (:meth:`~orchestration.fmi_binding.FmuInstance.outputs`, kept until the FMU is stepped, set or restored, so a
source read by several targets is read once) and **one** ``fmi2SetReal`` for all its
connected inputs.  fmpy's per-call wrappers (argument arrays, call logging) are not on the
hot path; ``fmiCallLogger`` therefore does not see these calls.  Every FMI call is timed and
booked to its FMU (doStep, state, get/set); :class:`RunStatistics` reports the rest of the
wall time of :meth:`Master.run` as the master's own time.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Sequence

from fmpy.fmi1 import FMICallException

from .fmi_binding import FmuInstance, ValueBatch, perf_counter as _perf
from .master_errors import MasterError, RunStopped
from .step_control import StepControlParams, StepController, default_monitored, step_end, to_seconds, to_ticks, weighted_rms

__all__ = ["Connection", "FmuInstance", "Master", "MasterError", "MasterOptions", "RunStatistics", "RunStopped"]


# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Connection:
    """``source.output -> target.input`` (Real variables)."""

    source: str
    source_var: str
    target: str
    target_var: str

    @classmethod
    def parse(cls, src: str, dst: str) -> "Connection":
        """The connection ``src`` -> ``dst`` from ``"instance.variable"`` names.

        Parameters
        ----------
        src : str
            The source, ``instance.output``.
        dst : str
            The target, ``instance.input``.

        Returns
        -------
        Connection
            The connection.

        Raises
        ------
        MasterError
            If an end has no ``.``.
        """
        try:
            s, sv = src.split(".", 1)
            d, dv = dst.split(".", 1)
        except ValueError:
            raise MasterError(f"connection {src!r} -> {dst!r}: both ends must be 'instance.variable'") from None
        return cls(s, sv, d, dv)

    def __str__(self) -> str:
        return f"{self.source}.{self.source_var} -> {self.target}.{self.target_var}"


#: the step-size modes (module docstring)
MODES = ("fixed", "variable", "variable_embedded", "variable_no_rollback")
#: the output of an FMU that estimates the local error of its output ``v``, by default
#: (:attr:`MasterOptions.error_estimates`): the plant FMUs' coupling-error outputs
ERROR_ESTIMATE_PREFIX = "coupling_error_"


@dataclass(frozen=True)
class MasterOptions:
    mode: str = "variable"  # "fixed" | "variable" | "variable_embedded" | "variable_no_rollback"
    exchange: str = "gauss_seidel"  # | "jacobi"
    fixed_step_s: float = 0.01
    step_control: StepControlParams = field(default_factory=StepControlParams)
    #: monitored coupling variables "instance.variable" for the error estimate (default:
    #: :func:`~orchestration.step_control.default_monitored`)
    monitored: tuple[str, ...] = ()
    #: per-variable tolerances "instance.variable" -> (rtol, atol); None keeps the default of
    #: ``step_control``; a name must be monitored (or, in variable_no_rollback mode, a
    #: connection source)
    tolerances: dict = field(default_factory=dict)
    #: variable_embedded mode: monitored variable "instance.variable" -> the output
    #: "instance.output" that estimates its local error over the last step (default, for each
    #: monitored variable: its FMU's output ``coupling_error_<variable>``, the plants' own)
    error_estimates: dict = field(default_factory=dict)
    #: variable modes: restart the step size at ``h_initial_s`` after each event of
    #: :meth:`Master.run` (``events_s``), as an ODE solver restarts after a discontinuity
    restart_at_events: bool = True

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise MasterError(f"MasterOptions.mode={self.mode!r}: allowed {', '.join(map(repr, MODES))}")
        if self.error_estimates and self.mode != "variable_embedded":
            raise MasterError(f"MasterOptions.error_estimates={self.error_estimates!r}: only for mode "
                              f"'variable_embedded' (mode is {self.mode!r})")
        if self.exchange not in ("gauss_seidel", "jacobi"):
            raise MasterError(f"MasterOptions.exchange={self.exchange!r}: allowed 'gauss_seidel', 'jacobi'")
        if not (self.fixed_step_s > 0.0):
            raise MasterError(f"MasterOptions.fixed_step_s={self.fixed_step_s!r}: must be > 0")


@dataclass
class RunStatistics:
    """Counts and times of :meth:`Master.run` (and :meth:`Master.advance`).

    ``wall_time_s`` is the wall time inside :meth:`Master.run` / :meth:`Master.advance`;
    ``time_in_fmus_s[name]`` what of it was spent inside that FMU's FMI calls (doStep,
    get/set/free FMU state, get/set values, the observers' result reads), split in
    ``fmu_times_s[name]``; ``master_time_s`` is the rest: the master's own work and the
    observers' Python code.  ``callback_time_s`` is the wall time inside the ``before_step`` /
    ``on_step`` callbacks (their FMI reads included).
    """

    accepted_steps: int = 0
    rejected_steps: int = 0
    discards: int = 0
    smallest_step_s: float = math.inf
    largest_step_s: float = 0.0
    wall_time_s: float = 0.0
    callback_time_s: float = 0.0
    time_in_fmus_s: dict = field(default_factory=dict)
    fmu_times_s: dict = field(default_factory=dict)
    do_steps: dict = field(default_factory=dict)
    fmi_calls: dict = field(default_factory=dict)

    @property
    def master_time_s(self) -> float:
        return self.wall_time_s - sum(self.time_in_fmus_s.values())

    @property
    def master_time_fraction(self) -> float:
        return self.master_time_s / self.wall_time_s if self.wall_time_s > 0.0 else 0.0

    def to_dict(self) -> dict:
        return {"accepted_steps": self.accepted_steps, "rejected_steps": self.rejected_steps,
                "discards": self.discards,
                "smallest_step_s": self.smallest_step_s if self.accepted_steps else None,
                "largest_step_s": self.largest_step_s if self.accepted_steps else None,
                "wall_time_s": self.wall_time_s, "time_in_fmus_s": dict(self.time_in_fmus_s),
                "fmu_times_s": {k: dict(v) for k, v in self.fmu_times_s.items()},
                "master_time_s": self.master_time_s, "master_time_fraction": self.master_time_fraction,
                "callback_time_s": self.callback_time_s,
                "do_steps": dict(self.do_steps), "fmi_calls": dict(self.fmi_calls)}


class Master:
    """See the module docstring for the call order and the algorithms."""

    def __init__(self, instances: Iterable[FmuInstance], connections: Iterable[Connection],
                 options: MasterOptions | None = None, start_time_s: float = 0.0):
        self.instances = {i.name: i for i in instances}
        self.connections = list(connections)
        self.options = options or MasterOptions()
        self.start_time_s = start_time_s
        self.t_ticks = 0
        self.stats = RunStatistics()
        self._initialized = False
        self._check()
        self.order = self._exchange_order()
        mon = self.options.monitored or tuple(default_monitored(
            [(f"{c.source}.{c.source_var}", f"{c.target}.{c.target_var}") for c in self.connections],
            self._feeds_through))
        parsed_mon = []
        for m in mon:
            inst, _, var = m.partition(".")
            if inst not in self.instances:
                raise MasterError(f"monitored variable {m!r}: no component {inst!r}")
            self.instances[inst].real_refs([var])  # a Real variable, or MasterError
            parsed_mon.append((inst, var))
        self.monitored_names = list(mon)
        estimates = self._error_estimate_refs(parsed_mon)
        # the exchange batch of every FMU: its connected outputs, then its monitored ones, then
        # their error estimates (variable_embedded)
        wanted: dict[str, list[str]] = {n: [] for n in self.instances}
        for c in self.connections:
            wanted[c.source].append(c.source_var)
        for inst, var in parsed_mon + estimates:
            wanted[inst].append(var)
        pos = {n: self.instances[n].set_exchange_outputs(v) for n, v in wanted.items()}
        # per target FMU: one input batch (its connected inputs, in connection order) and, per
        # source FMU, the (position in the source's outputs, position in the batch) pairs
        self._in_batch: dict[str, ValueBatch | None] = {}
        self._in_plan: dict[str, list[tuple[FmuInstance, tuple[tuple[int, int], ...]]]] = {}
        for n, inst in self.instances.items():
            conns = [c for c in self.connections if c.target == n]
            self._in_batch[n] = inst.real_batch([c.target_var for c in conns]) if conns else None
            by_src: dict[str, list[tuple[int, int]]] = {}
            for j, c in enumerate(conns):
                by_src.setdefault(c.source, []).append((pos[c.source][c.source_var], j))
            self._in_plan[n] = [(self.instances[s], tuple(p)) for s, p in by_src.items()]
        self._monitored = [(self.instances[i], pos[i][v]) for i, v in parsed_mon]
        self._estimates = [(self.instances[i], pos[i][v]) for i, v in estimates]
        # the coupling defect of variable_no_rollback: every connection, targets in exchange
        # order, connections in their given order (the order of the sum in the error norm)
        self._defect_refs = [(self.instances[c.source], pos[c.source][c.source_var])
                             for n in self.order for c in self.connections if c.target == n]
        self._steps_in_order = [(self.instances[n], self._in_batch[n], self._in_plan[n]) for n in self.order]
        # variable_embedded: the FMUs whose estimates are read, their inputs set first to the
        # outputs of the end of the step (the estimates depend on them)
        owners = {i for i, _ in estimates}
        self._estimate_inputs = [e for e in self._steps_in_order if e[0].name in owners and e[1] is not None]
        # the full step of the Richardson estimate steps only the FMUs the monitored values
        # depend on within the step (variable mode)
        needed = set(self.estimate_components({i for i, _ in parsed_mon}))
        self._estimate_steps = [e for e in self._steps_in_order if e[0].name in needed]
        shared = set(self.shared_first_half(needed))
        self._shared_first_half = frozenset(id(self.instances[n]) for n in shared)
        self._halves_first = [e for e in self._steps_in_order if e[0].name not in shared]
        for inst in self.instances.values():
            inst.no_set_state_prior = 0 if self.options.mode in ("variable", "variable_embedded") else 1
        self.controller = StepController(self.options.step_control)
        self._mon_rtol, self._mon_atol = self._tolerances(list(mon), self._defect_names())

    def _error_estimate_refs(self, parsed_mon: list[tuple[str, str]]) -> list[tuple[str, str]]:
        """variable_embedded: the (instance, output) estimating each monitored variable's local
        error, checked (a Real output of a component); [] in the other modes."""
        if self.options.mode != "variable_embedded":
            return []
        given = dict(self.options.error_estimates)
        monitored = {f"{i}.{v}" for i, v in parsed_mon}
        stray = sorted(k for k in given if k not in monitored)
        if stray:
            raise MasterError(f"error_estimates for {stray}: not monitored; allowed: the monitored variables "
                              f"{sorted(monitored)}")
        out, problems = [], []
        for inst, var in parsed_mon:
            ref = given.get(f"{inst}.{var}", f"{inst}.{ERROR_ESTIMATE_PREFIX}{var}")
            e_inst, _, e_var = str(ref).partition(".")
            v = self.instances[e_inst].variables.get(e_var) if e_inst in self.instances else None
            if v is None or v.causality != "output" or v.type != "Real":
                what = ("no component " + repr(e_inst) if e_inst not in self.instances else
                        f"{e_inst} has no Real output {e_var!r}")
                problems.append(f"monitored {inst}.{var}: its error estimate {ref!r} does not exist ({what}); "
                                f"name an output that estimates its local error in error_estimates, or use "
                                f"mode 'variable' (Richardson)")
                continue
            out.append((e_inst, e_var))
        if problems:
            raise MasterError("mode='variable_embedded': " + "; ".join(problems))
        return out

    def estimate_components(self, owners: set[str]) -> list[str]:
        """The components whose step the outputs of ``owners`` at the end of a macro step
        depend on, in exchange order: with Jacobi exchange the owners themselves (every input
        is an output of the start of the step); with Gauss--Seidel also, recursively, every
        source that is stepped *before* a needed component (it hands over its output of the
        end of the step); a source stepped after it hands over its output of the start,
        whatever it does in the step.

        The full step of the variable mode's Richardson estimate steps only these: its other
        results are discarded by the restore, and the monitored values do not depend on
        them.  In the project's loop (actuator, plant, controller; the plant's outputs
        monitored) the controller is left out: 1 of the 3 controller steps and its restore
        per accepted step, with the same results bit for bit.

        Parameters
        ----------
        owners : set of str
            The components whose outputs are monitored.

        Returns
        -------
        list of str
            The components, in exchange order.
        """
        if self.options.exchange == "jacobi":
            return [n for n in self.order if n in owners]
        pos = {n: i for i, n in enumerate(self.order)}
        needed = set(owners)
        for n in reversed(self.order):
            if n in needed:
                needed.update(c.source for c in self.connections if c.target == n and pos[c.source] < pos[n])
        return [n for n in self.order if n in needed]

    def shared_first_half(self, estimate: set[str]) -> list[str]:
        """The components of the estimate whose first half step is the same in the full step
        and in the two halves, so the variable mode takes it once: with Gauss--Seidel
        exchange, those stepped before every component they take inputs from and before
        every component that takes their outputs (their first half sees the outputs of the
        start of the step in both, and nothing stepped before them in a first half reads
        them).  The full step takes them as two half steps with the inputs held (the same
        zero-order hold over the whole step; their state at the middle is saved), and the
        halves start their second half from that state.  In the project's loop: the plant,
        whose integration per accepted step falls from 2 H to 1.5 H.  Jacobi exchange: none
        (a restored middle state would show its outputs to the first half of the others).

        Parameters
        ----------
        estimate : set of str
            The components of the estimate (:meth:`estimate_components`).

        Returns
        -------
        list of str
            The components, in exchange order.
        """
        if self.options.exchange == "jacobi":
            return []
        pos = {n: i for i, n in enumerate(self.order)}
        out = []
        for n in self.order:
            if n not in estimate:
                continue
            linked = [c.source for c in self.connections if c.target == n and c.source != n]
            linked += [c.target for c in self.connections if c.source == n and c.target != n]
            if all(pos[m] > pos[n] for m in linked):
                out.append(n)
        return out

    def _full_step(self, t_ticks: int, h_ticks: int, half: int, mids: list) -> bool:
        """The full step of the Richardson estimate (Gauss--Seidel over the estimate's FMUs,
        Jacobi as :meth:`_macro_step`): the FMUs of the shared first half take it as two
        steps with the inputs held, their middle states appended to ``mids``; False on a
        discard."""
        if not self._shared_first_half:
            return self._macro_step(t_ticks, h_ticks, self._estimate_steps)
        t_s = self.start_time_s + to_seconds(t_ticks)
        h_s, h1_s = to_seconds(h_ticks), to_seconds(half)
        t_mid_s = self.start_time_s + to_seconds(t_ticks + half)
        h2_s = to_seconds(h_ticks - half)
        shared = self._shared_first_half
        for inst, batch, plan in self._estimate_steps:
            self._set_inputs(inst, batch, plan)
            if id(inst) in shared:
                if not inst.do_step(t_s, h1_s):
                    return False
                mids.append((inst, inst.get_state()))
                if not inst.do_step(t_mid_s, h2_s):
                    return False
            elif not inst.do_step(t_s, h_s):
                return False
        return True

    def _feeds_through(self, ref: str) -> bool:
        """Whether the output ``"instance.output"`` depends directly on an input of its FMU
        (ModelStructure; an output without declared dependencies depends on every input)."""
        inst, _, var = ref.partition(".")
        fmu = self.instances[inst]
        has_inputs = any(v.causality == "input" for v in fmu.md.modelVariables)
        for unknown in fmu.md.outputs:
            if unknown.variable.name == var:
                deps = unknown.dependencies
                return has_inputs if deps is None else any(d.causality == "input" for d in deps)
        return has_inputs  # not listed in <Outputs>: assume the worst

    def _defect_names(self) -> list[str]:
        return [f"{c.source}.{c.source_var}" for n in self.order for c in self.connections if c.target == n]

    def _tolerances(self, monitored: list[str], defect: list[str]):
        """(rtol, atol) lists of the monitored variables and of the coupling defect."""
        sc = self.options.step_control
        tol = dict(self.options.tolerances)
        allowed = set(monitored) | (set(defect) if self.options.mode == "variable_no_rollback" else set())
        bad = sorted(k for k in tol if k not in allowed)
        if bad:
            raise MasterError(f"tolerances for {bad}: not monitored; allowed: the monitored variables "
                              f"{sorted(allowed)}")
        for k, pair in tol.items():
            if not (isinstance(pair, (tuple, list)) and len(pair) == 2):
                raise MasterError(f"tolerances[{k!r}]={pair!r}: needs a pair (rtol, atol), None for the default")
            r, a = pair
            for what, v in (("rtol", r), ("atol", a)):
                if v is not None and not (math.isfinite(v) and v >= 0.0):
                    raise MasterError(f"tolerances[{k!r}].{what}={v!r}: allowed a finite number >= 0")
            if (sc.rtol if r is None else r) + (sc.atol if a is None else a) <= 0.0:
                raise MasterError(f"tolerances[{k!r}]: rtol and atol cannot both be 0")

        def lists(names):
            rt = [sc.rtol if tol.get(n, (None, None))[0] is None else float(tol[n][0]) for n in names]
            at = [sc.atol if tol.get(n, (None, None))[1] is None else float(tol[n][1]) for n in names]
            if all(r == sc.rtol for r in rt) and all(a == sc.atol for a in at):
                return sc.rtol, sc.atol  # the scalar fast path of weighted_rms
            return rt, at

        self._defect_rtol, self._defect_atol = lists(defect)
        return lists(monitored)

    # -- set-up checks -----------------------------------------------------------------------
    def _check(self) -> None:
        problems = []
        for c in self.connections:
            for inst, var, want in ((c.source, c.source_var, "output"), (c.target, c.target_var, "input")):
                if inst not in self.instances:
                    problems.append(f"connection {c}: no component {inst!r} (components: {sorted(self.instances)})")
                    continue
                v = self.instances[inst].variables.get(var)
                if v is None:
                    problems.append(f"connection {c}: {inst} has no variable {var!r}")
                elif v.causality != want:
                    problems.append(f"connection {c}: {inst}.{var} has causality {v.causality!r}, needs {want!r}")
                elif v.type != "Real":
                    problems.append(f"connection {c}: {inst}.{var} is {v.type}; only Real variables are exchanged")
        targets = [(c.target, c.target_var) for c in self.connections]
        for t in set(targets):
            if targets.count(t) > 1:
                problems.append(f"input {t[0]}.{t[1]} is connected more than once")
        mode = self.options.mode
        for inst in self.instances.values():
            if mode != "fixed" and not inst.can_handle_variable_step:
                problems.append(f"component {inst.name!r} cannot handle variable communication steps "
                                f"(canHandleVariableCommunicationStepSize=false); use mode='fixed'")
            if mode in ("variable", "variable_embedded") and not inst.can_get_set_state:
                problems.append(f"component {inst.name!r} cannot save its state (canGetAndSetFMUstate="
                                f"false): mode={mode!r} needs rollback; use 'variable_no_rollback'")
        if problems:
            raise MasterError("; ".join(problems))

    def _exchange_order(self) -> list[str]:
        names = list(self.instances)
        deps = {n: set() for n in names}  # n takes inputs from deps[n]
        for c in self.connections:
            if c.source != c.target:
                deps[c.target].add(c.source)
        # only the connected outputs matter: an output no connection carries (a plant's
        # coupling-error estimates, which depend on its inputs) cannot close a loop
        connected = {n: [c.source_var for c in self.connections if c.source == n] for n in names}
        feed = {n: self.instances[n].feedthrough_outputs(connected[n]) for n in names}
        order: list[str] = []
        remaining = list(names)
        while remaining:
            ready = [n for n in remaining if not (deps[n] & set(remaining))]
            if not ready:
                # a cycle: cut it before an FMU without direct feedthrough (it may use old inputs)
                cut = [n for n in remaining if not feed[n]]
                if not cut:
                    loop = [str(c) for c in self.connections if c.source in remaining and c.target in remaining]
                    raise MasterError("algebraic loop of direct feedthrough between "
                                      f"{sorted(remaining)}: {loop}")
                ready = [cut[0]]
            n = ready[0]
            order.append(n)
            remaining.remove(n)
        return order

    # -- initialization --------------------------------------------------------------------
    def initialize(self, start_values: dict[str, dict[str, Any]] | None = None,
                   stop_time_s: float | None = None,
                   initial_links: Sequence[tuple[str, str, str, str]] = ()) -> None:
        """Set parameters and start values, then leave initialization FMU by FMU in exchange
        order; before each leaves, its connected inputs and its *initial links* (``(source,
        output, target, parameter)``: e.g. the plant's trim elevator -> the actuator's initial
        position) are set from the FMUs already initialized.  Finally every input is set.

        Parameters
        ----------
        start_values : dict, optional
            Component -> {variable: value} set before initialization.
        stop_time_s : float, optional
            The experiment's stop time [s] (given to setupExperiment).
        initial_links : sequence of tuple of str
            ``(source, output, target, parameter)`` links.

        Raises
        ------
        MasterError
            For start values of an unknown component.
        RunStopped
            If an FMU refuses a value or fails to initialize.
        """
        start_values = start_values or {}
        for name in start_values:
            if name not in self.instances:
                raise MasterError(f"start values for an unknown component {name!r}")
        for name, inst in self.instances.items():
            try:
                inst.slave.setupExperiment(startTime=self.start_time_s, stopTime=stop_time_s)
                for var, val in start_values.get(name, {}).items():
                    inst.set_value(var, val)
                inst.slave.enterInitializationMode()
            except FMICallException as exc:  # e.g. a parameter value the FMU refuses
                raise RunStopped(f"{name}: initialization failed: {exc}; {inst.last_message()}") from None
        done: set[str] = set()
        by_target: dict[str, list[Connection]] = {n: [] for n in self.instances}
        for c in self.connections:
            by_target[c.target].append(c)
        for name in self.order:
            inst = self.instances[name]
            try:
                for sn, sv, tn, tv in initial_links:
                    if tn == name and sn in done:
                        inst.set_value(tv, self.instances[sn].get_value(sv))
                # one value at a time, through fmpy: in initialization mode an FMU may compute its
                # outputs on the first read, so nothing is cached here
                for c in by_target[name]:
                    if c.source in done:
                        inst.set_value(c.target_var, self.instances[c.source].get_value(c.source_var))
                inst.slave.exitInitializationMode()
            except FMICallException as exc:
                raise RunStopped(f"{name}: initialization failed: {exc}; {inst.last_message()}") from None
            done.add(name)
        for inst in self.instances.values():
            inst.invalidate()
        self._initialized = True
        for inst, batch, plan in self._steps_in_order:
            self._set_inputs(inst, batch, plan)

    @staticmethod
    def _set_inputs(inst: FmuInstance, batch: ValueBatch | None, plan) -> None:
        """Copy the current source outputs into ``inst``'s inputs: one fmi2SetReal."""
        if batch is None:
            return
        vals = batch.values
        for src, pairs in plan:
            out = src.outputs()
            for i, j in pairs:
                vals[j] = out[i]
        inst.set_reals(batch)

    def set_input(self, name: str, var: str, value: Any) -> None:
        """Set a scenario-driven input (not a connection target).

        Parameters
        ----------
        name : str
            The component.
        var : str
            The input.
        value : Any
            The value (converted to the variable's FMI type).

        Raises
        ------
        MasterError
            If the component has no such variable.
        """
        self.instances[name].set_value(var, value)

    def reader(self, columns: Sequence[str]) -> Callable[[], list[float]]:
        """A function returning the current values of ``columns`` (``"instance.variable"``,
        Real/Integer/Boolean) as floats, with one FMI call per FMU and type.

        Parameters
        ----------
        columns : sequence of str
            ``"instance.variable"`` names.

        Returns
        -------
        callable
            ``read() -> list of float``.

        Raises
        ------
        MasterError
            For an unknown component or variable, or one of another type.
        """
        parts: dict[str, list[tuple[int, str]]] = {}
        for j, col in enumerate(columns):
            inst, _, var = col.partition(".")
            if inst not in self.instances:
                raise MasterError(f"column {col!r}: no component {inst!r} (components: {sorted(self.instances)})")
            parts.setdefault(inst, []).append((j, var))
        plan = [(self.instances[i].reader([v for _, v in items]), [j for j, _ in items])
                for i, items in parts.items()]
        count = len(columns)

        def read() -> list[float]:
            out = [0.0] * count
            for rd, pos in plan:
                for j, v in zip(pos, rd()):
                    out[j] = v
            return out
        return read

    def time_s(self) -> float:
        return self.start_time_s + to_seconds(self.t_ticks)

    # -- one macro step ----------------------------------------------------------------------
    def _macro_step(self, t_ticks: int, h_ticks: int, steps: list | None = None) -> bool:
        """Step every FMU (or those of ``steps``, entries of ``_steps_in_order``) from t over h
        with the chosen exchange; False if one discarded."""
        t_s = self.start_time_s + to_seconds(t_ticks)
        h_s = to_seconds(h_ticks)
        if steps is None:
            steps = self._steps_in_order
        if self.options.exchange == "jacobi":
            # every input from the outputs at the start of the step, then every FMU stepped
            for inst, batch, plan in steps:
                if batch is not None:
                    vals = batch.values
                    for src, pairs in plan:
                        out = src.outputs()
                        for i, j in pairs:
                            vals[j] = out[i]
            ok = True
            for inst, batch, _ in steps:
                if batch is not None:
                    inst.set_reals(batch)
                ok = inst.do_step(t_s, h_s) and ok
            return ok
        set_inputs = self._set_inputs
        for inst, batch, plan in steps:
            set_inputs(inst, batch, plan)
            if not inst.do_step(t_s, h_s):
                return False
        return True

    def _monitored_values(self) -> list[float]:
        return [inst.outputs()[i] for inst, i in self._monitored]

    def _save(self) -> list:
        return [(i, i.get_state()) for i in self.instances.values()]

    @staticmethod
    def _restore(states: list) -> None:
        for i, s in states:
            i.set_state(s)

    @staticmethod
    def _free(states: list) -> None:
        for i, s in states:
            i.free_state(s)

    def _discard_reason(self) -> str:
        msgs = [f"{n}: {i.last_message()}" for n, i in self.instances.items() if i.messages]
        return "; ".join(msgs) if msgs else "an FMU returned fmi2Discard without a message"

    # -- the loop -----------------------------------------------------------------------------
    def run(self, stop_time_s: float, stops_s: Sequence[float] = (),
            on_step: Callable[[float, float, bool], None] | None = None,
            before_step: Callable[[float], None] | None = None,
            events_s: Sequence[float] = ()) -> None:
        """Step to ``stop_time_s``, landing exactly on every time of ``stops_s`` and ``events_s``.

        ``before_step(t_s)`` runs at every step start (scenario events at that time);
        ``on_step(t_end_s, h_s, accepted)`` after every accepted step.  ``events_s`` are the
        times of discontinuous input changes: with ``MasterOptions.restart_at_events`` the
        variable modes take the first step after each with ``h_initial_s`` again.  Why: an
        input changed at a step start reaches the plant only through the FMUs stepped after
        it (a command set on the controller reaches the actuator one communication step later),
        so the step that carries the jump is taken with the step size of the smooth flight
        before it, and the error estimate of the plant's outputs does not see the delay (a
        Mach command with h = 0.1 s cost 0.039 deg of alpha against the reference, measured;
        restarted: 0.003 deg, for 8 more steps).
        Raises :class:`RunStopped` with the reason when the run cannot go on; the master's
        time is the last accepted one.

        Parameters
        ----------
        stop_time_s : float
            End of the run [s].
        stops_s : sequence of float, optional
            Times to land on [s] (output times).
        on_step : callable, optional
            ``on_step(t_end_s, h_s, accepted)``.
        before_step : callable, optional
            ``before_step(t_s)``.
        events_s : sequence of float, optional
            Times of discontinuous input changes [s].

        Raises
        ------
        RuntimeError
            If :meth:`initialize` was not called.
        RunStopped
            When the run cannot go on (the master's time is the last accepted one).
        """
        if not self._initialized:
            raise RuntimeError("Master.run: call initialize() first")
        t_end = to_ticks(stop_time_s - self.start_time_s)
        now = self.time_s()
        stops = sorted({to_ticks(s - self.start_time_s) for s in list(stops_s) + list(events_s) if s > now}
                       | {t_end})
        restart = (frozenset(to_ticks(s - self.start_time_s) for s in events_s if s > now)
                   if self.options.restart_at_events and self.options.mode != "fixed" else frozenset())
        wall0 = _perf()
        opts = self.options
        sc = opts.step_control
        mode = opts.mode
        h_initial = self.controller.clamp(to_ticks(sc.h_initial_s))
        h = to_ticks(opts.fixed_step_s) if mode == "fixed" else h_initial
        stretch, h_max_ticks = sc.stop_stretch, self.controller.h_max_ticks
        cb_time = 0.0
        fmu0 = self._fmu_times()
        k = bisect_right(stops, self.t_ticks)  # the next stop point is stops[k]
        try:
            while self.t_ticks < t_end:
                if before_step is not None:
                    c0 = _perf()
                    before_step(self.time_s())
                    cb_time += _perf() - c0
                t_before = self.t_ticks
                if restart and t_before in restart:
                    h = h_initial
                while stops[k] <= t_before:
                    k += 1
                end = (min(t_before + h, stops[k]) if mode == "fixed"
                       else step_end(t_before, h, stops[k], stretch, h_max_ticks))
                step = end - t_before
                if mode == "fixed":
                    self._fixed_step(step)
                else:
                    if mode == "variable":
                        proposal, clean = self._variable_step(step)
                    elif mode == "variable_embedded":
                        proposal, clean = self._embedded_step(step)
                    else:
                        proposal, clean = self._no_rollback_step(step), True
                    # a step cut short to land on a stop point says nothing against the intended h
                    h = max(proposal, h) if (clean and step < h) else proposal
                if on_step is not None:
                    c0 = _perf()
                    on_step(self.time_s(), to_seconds(self.t_ticks - t_before), True)
                    cb_time += _perf() - c0
        finally:
            self.stats.wall_time_s += _perf() - wall0
            self.stats.callback_time_s += cb_time
            self._collect_times(fmu0)

    def _fmu_times(self) -> dict[str, tuple[float, float, float, int, int]]:
        return {n: (i.time_do_step_s, i.time_state_s, i.time_exchange_s, i.steps, i.calls)
                for n, i in self.instances.items()}

    def _collect_times(self, before: dict[str, tuple[float, float, float, int, int]]) -> None:
        """Add what each FMU spent since ``before`` (a :meth:`_fmu_times` snapshot)."""
        st = self.stats
        for n, now in self._fmu_times().items():
            d = [a - b for a, b in zip(now, before[n])]
            parts = st.fmu_times_s.setdefault(n, {"do_step_s": 0.0, "state_s": 0.0, "get_set_s": 0.0})
            parts["do_step_s"] += d[0]
            parts["state_s"] += d[1]
            parts["get_set_s"] += d[2]
            st.time_in_fmus_s[n] = parts["do_step_s"] + parts["state_s"] + parts["get_set_s"]
            st.do_steps[n] = st.do_steps.get(n, 0) + d[3]
            st.fmi_calls[n] = st.fmi_calls.get(n, 0) + d[4]

    def advance(self, h_s: float) -> None:
        """One macro step of ``h_s`` (rounded to ticks) with the chosen exchange and no error
        control (a fixed step); raises :class:`RunStopped` on a discard.

        Parameters
        ----------
        h_s : float
            The step [s], at least one tick (1 ns).

        Raises
        ------
        RuntimeError
            If :meth:`initialize` was not called.
        MasterError
            For a step shorter than one tick.
        RunStopped
            On a discard or an FMU error.
        """
        if not self._initialized:
            raise RuntimeError("Master.advance: call initialize() first")
        step = to_ticks(h_s)
        if step < 1:
            raise MasterError(f"Master.advance: h_s={h_s!r} is shorter than one tick")
        fmu0 = self._fmu_times()
        wall0 = _perf()
        try:
            self._fixed_step(step)
        finally:
            self.stats.wall_time_s += _perf() - wall0
            self._collect_times(fmu0)

    def _account(self, step: int) -> None:
        s = to_seconds(step)
        st = self.stats
        st.accepted_steps += 1
        if s < st.smallest_step_s:
            st.smallest_step_s = s
        if s > st.largest_step_s:
            st.largest_step_s = s

    def _fixed_step(self, step: int) -> None:
        if not self._macro_step(self.t_ticks, step):
            raise RunStopped(f"fmi2Discard at t={self.time_s():.9g} s (fixed step {to_seconds(step):.6g} s): "
                             f"{self._discard_reason()}")
        self.t_ticks += step
        self._account(step)

    def _variable_step(self, step: int) -> tuple[int, bool]:
        """Richardson step doubling with rollback; (proposed next step, accepted at first try).

        The states saved at the start serve every retry of the step (an FMU state may be set
        any number of times) and are freed once, however the step ends."""
        ctl = self.controller
        sc = self.options.step_control
        factor = 1.0 / (2.0 ** sc.order - 1.0)
        first_try = True
        t = self.t_ticks
        saved = self._save()
        stepped = {id(e[0]) for e in self._estimate_steps}
        saved_estimate = [(i, st) for i, st in saved if id(i) in stepped]
        shared = self._shared_first_half
        try:
            while True:
                half = step // 2
                if half == 0:
                    # a one-tick step (a stop point one tick ahead): no halves to compare with
                    ok = self._macro_step(t, step)
                    if ok:
                        self.t_ticks += step
                        self._account(step)
                        return step, first_try
                    self._restore(saved)
                    raise RunStopped(f"fmi2Discard at t={self.time_s():.9g} s in a one-tick step: "
                                     f"{self._discard_reason()}")
                mids: list = []
                try:
                    ok_full = self._full_step(t, step, half, mids)
                    y_full = self._monitored_values() if ok_full else None
                    # back to the start, or to the middle for the shared first half
                    self._restore(saved_estimate if not (ok_full and mids) else
                                  [(i, st) for i, st in saved_estimate if id(i) not in shared] + mids)
                    moved = False
                    if ok_full:
                        moved = True
                        ok = (self._macro_step(t, half, self._halves_first if mids else None)
                              and self._macro_step(t + half, step - half))
                    else:
                        ok = False
                finally:
                    self._free(mids)
                if ok:
                    y_half = self._monitored_values()
                    err = weighted_rms([abs(a - b) * factor for a, b in zip(y_half, y_full)], y_half,
                                       self._mon_rtol, self._mon_atol)
                    accepted, proposal = ctl.propose(err, step)
                else:
                    accepted, proposal = False, self._discarded(step, saved if moved else None)
                if accepted:
                    self.t_ticks += step
                    self._account(step)
                    return proposal, first_try
                first_try = False
                if moved:
                    self._restore(saved)
                step = self._retry_step(step, proposal)
        finally:
            self._free(saved)

    def _retry_step(self, step: int, proposal: int) -> int:
        """A rejected attempt (variable modes, the states already restored): counted; the step
        to retry with, or the run stops when it was already h_min."""
        ctl = self.controller
        self.stats.rejected_steps += 1
        if step <= ctl.h_min_ticks:
            raise RunStopped(f"the error tolerance cannot be met at t={self.time_s():.9g} s even at "
                             f"h_min_s={ctl.p.h_min_s:g} s")
        return min(step, max(proposal, ctl.h_min_ticks))

    def _discarded(self, step: int, restore: list | None) -> int:
        """An attempt an FMU discarded (variable modes): counted; at h_min the run stops with the
        FMU's reason, the states of ``restore`` (the start of the step) set back first; else the
        step to retry with."""
        ctl = self.controller
        self.stats.discards += 1
        if step <= ctl.h_min_ticks:
            if restore is not None:
                self._restore(restore)
            raise RunStopped(f"fmi2Discard at t={self.time_s():.9g} s at the smallest step "
                             f"{to_seconds(step):.6g} s: {self._discard_reason()}")
        return ctl.clamp(step // 4)

    def _embedded_step(self, step: int) -> tuple[int, bool]:
        """One pass with rollback, the error from the FMUs' own estimates; (proposed next step,
        accepted at first try).

        The step is taken once (the exchange of the mode); then the inputs of the FMUs that
        own the estimates are set to the outputs of the end of the step and the estimates read
        (for the plants: the local error that holding the inputs over the step implies, given
        the inputs they should have followed).  Their weighted RMS over the monitored values
        decides; a rejected step restores every FMU and retries smaller."""
        ctl = self.controller
        first_try = True
        t = self.t_ticks
        saved = self._save()
        set_inputs = self._set_inputs
        try:
            while True:
                if self._macro_step(t, step):
                    for inst, batch, plan in self._estimate_inputs:
                        set_inputs(inst, batch, plan)
                    err = weighted_rms([abs(inst.outputs()[i]) for inst, i in self._estimates],
                                       self._monitored_values(), self._mon_rtol, self._mon_atol)
                    accepted, proposal = ctl.propose(err, step)
                else:
                    accepted, proposal = False, self._discarded(step, saved)
                if accepted:
                    self.t_ticks += step
                    self._account(step)
                    return proposal, first_try
                first_try = False
                self._restore(saved)
                step = self._retry_step(step, proposal)
        finally:
            self._free(saved)

    def _no_rollback_step(self, step: int) -> int:
        """Step once; the next step from the a-posteriori coupling defect."""
        held = [(src, i, src.outputs()[i]) for src, i in self._defect_refs]
        if not self._macro_step(self.t_ticks, step):
            raise RunStopped(f"fmi2Discard at t={self.time_s():.9g} s (no rollback possible): "
                             f"{self._discard_reason()}")
        self.t_ticks += step
        self._account(step)
        after = [src.outputs()[i] for src, i, _ in held]
        err = weighted_rms([abs(a - b[2]) for a, b in zip(after, held)], after, self._defect_rtol,
                           self._defect_atol)
        _, proposal = self.controller.propose(err, step)
        return proposal

    def terminate(self) -> None:
        for inst in self.instances.values():
            inst.close()
