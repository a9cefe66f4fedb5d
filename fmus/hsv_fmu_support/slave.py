"""The base class of the hsv-cosim slaves: table registration, phases, stepping contract,
complete FMU state, fast get/set and logging (STYLE G6, G7).

A slave script subclasses :class:`HsvSlave`, declares its interface in ``VARIABLES`` (a tuple
of :class:`~hsv_fmu_support.table.VarSpec`) and the names of its other internal attributes in
``STATE_ATTRIBUTES``, and implements two hooks:

* :meth:`HsvSlave.initialize` -- compute the internal state and the outputs at the start
  time from the parameters (and inputs); called once the parameters are final, i.e. in
  ``fmi2ExitInitializationMode`` or at the first output read in initialization mode;
* :meth:`HsvSlave.step` -- advance by one communication step with the inputs held; return
  False (``fmi2Discard``) to refuse a step that leaves the model's domain, after keeping
  the state of the last successful step.

The base class does the rest:

* **variables**: every table entry becomes an attribute of the slave and a PythonFMU
  variable (value reference = table position).  Parameters have variability ``fixed`` (or
  ``tunable`` with ``VarSpec(tunable=True)``: settable between steps, then
  :meth:`HsvSlave.on_tunable_changed` is called); Integer, Boolean and String inputs and
  outputs ``discrete`` (fmpy refuses ``continuous`` for them).  Setting a fixed parameter
  after initialization, or any output, raises ``ValueError``.
* **stepping contract** (Reference-FMUs' ``fmi2DoStep``): ``current_time`` must equal the end
  of the last accepted step (the start time at first) within :data:`CONTRACT_REL_TOL`
  relative (:data:`CONTRACT_ABS_TOL_S` absolute near t = 0), and ``step_size`` must be
  finite and > 0, and a step must not end after the stop time declared in
  ``fmi2SetupExperiment`` (same tolerance); otherwise ``ValueError`` with the expected and the
  actual values, which the FMI library turns into ``fmi2Error``.
* **FMU state**: :meth:`_get_fmu_state` returns a :class:`~hsv_fmu_support.state.Snapshot`:
  every variable's value (immutable, held by reference), deep copies of every attribute in
  ``STATE_ATTRIBUTES`` (numpy arrays included), the clock and the phase;
  :meth:`_set_fmu_state` restores fresh copies.  Serialization is JSON.
* **speed** (a master makes the same calls every step): ``get_real`` keeps one getter per
  tuple of value references (an ``operator.attrgetter``, or a slice / ``itemgetter`` of
  ``REAL_BLOCK``) and remembers the last list it was given; ``set_real`` keeps, per tuple, the
  input names it checked once in the step phase (never a tunable parameter, whose hook must
  run); ``do_step`` checks the usual exact continuation without tolerances.  Outputs a step
  writes all at once can live in ``REAL_BLOCK``: one list, written with one slice assignment
  and read back as a slice, the attributes of the same names being properties on it.
* **errors**: a Python exception in any FMI call becomes ``fmi2Error`` with its text in the
  log (the project's FMI library, ``fmus/native/hsv_fmi2.c``, which replaces PythonFMU's; it
  also keeps a C host thread's Python thread state alive between calls).
* **logging**: :meth:`log_discard`, :meth:`log_warning`, :meth:`log_info` through the FMU
  logger.  PythonFMU forwards messages to the importer only when logging is on
  (``loggingOn`` in ``fmi2Instantiate`` or ``fmi2SetDebugLogging``).
"""
from __future__ import annotations

import math
from enum import Enum
from operator import attrgetter, itemgetter
from typing import Any, Callable, ClassVar

from pythonfmu import (Boolean, DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability,
                       Integer, Real, String)
from pythonfmu.enums import Fmi2Status

from .runtime import shared_package_mismatches, use_shipped_kernel_cache
from .state import Snapshot, deep_copy, state_from_bytes, state_to_bytes
from .table import VarSpec, check_table

#: relative tolerance of the stepping contract on ``current_time``
CONTRACT_REL_TOL = 1e-12
#: absolute tolerance of the stepping contract near t = 0 [s]
CONTRACT_ABS_TOL_S = 1e-12
#: version of the FMU-state layout (refuse snapshots of another layout)
STATE_FORMAT = 1
_GETTER_CACHE_MAX = 512
_INF = math.inf
_NO_FAST_SETTERS: dict = {}  # the fast Real setters outside the step phase: none (read-only)

_PY_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_CAUSALITY = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
              "output": Fmi2Causality.output}


class Phase(str, Enum):
    """Where the slave is in the FMI 2.0 co-simulation state machine."""

    INSTANTIATED = "instantiated"
    INITIALIZATION = "initialization"
    STEP = "step"


#: the phases as module globals: reading an Enum member off its class costs ~150 ns on
#: CPython 3.11, which the per-call checks of the hot paths would pay every step
_STEP = Phase.STEP
_INITIALIZATION = Phase.INITIALIZATION


class StepClock:
    """The communication time of a slave: where the next doStep must start (and may end)."""

    __slots__ = ("t_end_s", "steps", "stop_time_s")

    def __init__(self, start_time_s: float = 0.0, steps: int = 0, stop_time_s: float | None = None):
        self.t_end_s = float(start_time_s)
        self.steps = int(steps)
        self.stop_time_s = None if stop_time_s is None else float(stop_time_s)

    def check(self, who: str, current_time: float, step_size: float) -> None:
        """Raise ``ValueError`` unless (current_time, step_size) continues the last step."""
        if not (step_size > 0.0 and math.isfinite(step_size)):
            raise ValueError(f"{who}: doStep communicationStepSize={step_size!r} must be a finite"
                             f" number > 0 (at currentCommunicationPoint={current_time!r} s)")
        expected = self.t_end_s
        if not math.isclose(current_time, expected, rel_tol=CONTRACT_REL_TOL,
                            abs_tol=CONTRACT_ABS_TOL_S):
            raise ValueError(f"{who}: doStep currentCommunicationPoint={current_time!r} s, expected"
                             f" {expected!r} s (the end of the last accepted step, relative"
                             f" tolerance {CONTRACT_REL_TOL:g}); difference"
                             f" {current_time - expected:.3e} s")
        stop = self.stop_time_s
        if stop is not None and current_time + step_size > stop and not math.isclose(
                current_time + step_size, stop, rel_tol=CONTRACT_REL_TOL, abs_tol=CONTRACT_ABS_TOL_S):
            raise ValueError(f"{who}: doStep from {current_time!r} s by {step_size!r} s ends at"
                             f" {current_time + step_size!r} s, after the stop time {stop!r} s"
                             " declared in fmi2SetupExperiment")

    def advance(self, current_time: float, step_size: float) -> None:
        self.t_end_s = current_time + step_size
        self.steps += 1

    def to_dict(self) -> dict:
        return {"t_end_s": self.t_end_s, "steps": self.steps, "stop_time_s": self.stop_time_s}

    @classmethod
    def from_dict(cls, d: dict) -> "StepClock":
        return cls(d["t_end_s"], d["steps"], d["stop_time_s"])


def _block_property(index: int, name: str) -> property:
    """The attribute ``name`` of a REAL_BLOCK output: element ``index`` of ``_real_block``."""
    def fget(self):
        return self._real_block[index]

    def fset(self, value):
        self._real_block[index] = value

    return property(fget, fset, doc=f"Real output {name} (_real_block[{index}])")


def _variability(spec: VarSpec) -> Fmi2Variability:
    if spec.causality == "parameter":
        return Fmi2Variability.tunable if spec.tunable else Fmi2Variability.fixed
    return Fmi2Variability.continuous if spec.type == "Real" else Fmi2Variability.discrete


class _StatePlan:
    """How a slave class reads and writes its variables for a :class:`Snapshot`: every variable
    by name, in an order that restores fast -- first those held in the instance's
    ``__dict__`` (one ``dict.update``), then the ``REAL_BLOCK`` outputs (one slice assignment),
    then any other (a property of the subclass: ``setattr``).  Their values are immutable
    (Real, Integer, Boolean, String), so a snapshot holds them by reference."""

    def __init__(self, cls: type):
        block = cls.REAL_BLOCK
        names = [s.name for s in cls.VARIABLES]
        descriptors = {n for n in names if n not in block and hasattr(cls, n)}
        plain = tuple(n for n in names if n not in block and n not in descriptors)
        others = tuple(n for n in names if n in descriptors)
        self.plain, self.block, self.others = plain, tuple(block), others
        self.names = plain + self.block + others
        self._n_plain, self._n_block = len(plain), len(block)
        # read as the three runs: the plain ones from __dict__ (HsvSlave.__init__ sets every
        # variable, so each is there), the block as one list copy, the others by attribute --
        # not by one attrgetter of every name, which went through the block's properties
        self._read_plain = (itemgetter(*plain) if len(plain) > 1
                            else (lambda d, n=plain[0]: (d[n],)) if plain else (lambda d: ()))
        self._read_others = (attrgetter(*others) if len(others) > 1
                             else (lambda s, n=others[0]: (getattr(s, n),)) if others else (lambda s: ()))

    def read(self, slave) -> tuple:
        block = tuple(slave._real_block) if self._n_block else ()
        return self._read_plain(slave.__dict__) + block + self._read_others(slave)

    def write(self, slave, values: tuple) -> None:
        a, b = self._n_plain, self._n_plain + self._n_block
        slave.__dict__.update(zip(self.plain, values[:a]))
        if b > a:
            slave._real_block[:] = values[a:b]
        for n, v in zip(self.others, values[b:]):
            setattr(slave, n, v)


class HsvSlave(Fmi2Slave):
    """Base of every hsv-cosim slave (not an FMU by itself: it has no ``step``)."""

    #: the interface, in value-reference order
    VARIABLES: ClassVar[tuple[VarSpec, ...]] = ()
    #: internal attributes that belong to the FMU state besides the variables
    STATE_ATTRIBUTES: ClassVar[tuple[str, ...]] = ()
    #: Real outputs held in one list, ``self._real_block``, in this order, instead of one
    #: attribute each (the attribute of the same name reads and writes its element): a step
    #: writes them with one slice assignment, and a getReal of them is a slice (their value
    #: references in this order) or one itemgetter call.  Declare them in value-reference order.
    REAL_BLOCK: ClassVar[tuple[str, ...]] = ()
    #: outputs that depend directly on inputs (a controller): after an input is set in the step
    #: phase, a get of any variable first calls refresh_outputs (FMI 2.0 direct feedthrough:
    #: the output must reflect the input without a doStep)
    FEEDTHROUGH: ClassVar[bool] = False
    author = "hsv-cosim"
    license = "MIT"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        for index, name in enumerate(cls.__dict__.get("REAL_BLOCK", ())):
            setattr(cls, name, _block_property(index, name))
        cls._STATE_PLAN = _StatePlan(cls)  # how a snapshot reads and writes this class's variables

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        table = self.VARIABLES
        check_table(table)
        block = type(self).REAL_BLOCK
        specs = {spec.name: (vr, spec) for vr, spec in enumerate(table)}
        bad = [n for n in block if n not in specs or specs[n][1].type != "Real"
               or specs[n][1].causality != "output"]
        if bad or len(set(block)) != len(block):
            raise RuntimeError(f"{type(self).__name__}.REAL_BLOCK: {bad or list(block)} must be"
                               " distinct Real outputs of VARIABLES")
        self._real_block = [0.0] * len(block)
        #: value reference -> position in _real_block
        self._block_index_by_vr = {specs[n][0]: i for i, n in enumerate(block)}
        self._phase = Phase.INSTANTIATED
        self._init_pending = True
        self._clock = StepClock(0.0)
        by_type: dict[str, dict[int, str]] = {t: {} for t in _PY_TYPES}
        settable_before: dict[str, dict[int, str]] = {t: {} for t in _PY_TYPES}
        settable_after: dict[str, dict[int, str]] = {t: {} for t in _PY_TYPES}
        self._spec_by_vr: dict[int, VarSpec] = {}
        for vr, spec in enumerate(table):
            setattr(self, spec.name, spec.initial_value)
            var = _PY_TYPES[spec.type](spec.name, causality=_CAUSALITY[spec.causality],
                                       variability=_variability(spec), description=spec.description)
            self.register_variable(var, nested=False)
            if var.value_reference != vr:
                raise RuntimeError(f"{spec.name}: value reference {var.value_reference} != table"
                                   f" position {vr}; register no variables outside VARIABLES")
            self._spec_by_vr[vr] = spec
            by_type[spec.type][vr] = spec.name
            if spec.causality in ("parameter", "input"):
                settable_before[spec.type][vr] = spec.name
            if spec.causality == "input" or spec.tunable:
                settable_after[spec.type][vr] = spec.name
        self._names_by_type = by_type
        self._settable_before = settable_before
        self._settable_after = settable_after
        self._settable = settable_before
        self._tunable_vrs = frozenset(vr for vr, sp in self._spec_by_vr.items() if sp.tunable)
        self._getter_cache: dict[tuple, Callable[[Any], list]] = {}
        # the hot paths of a master (every step): per value-reference tuple, the Real getter
        # (valid in every phase) and the Real input names (step phase, no tunable among them);
        # filled by _get/_set on the first call with that tuple
        self._real_getters: dict[tuple, Callable[[Any], list]] = {}
        self._real_setters_step: dict[tuple, tuple[str, ...]] = {}
        self._real_setters = _NO_FAST_SETTERS
        self._last_real_vrs: list | None = None
        self._last_real_getter: Callable[[Any], list] | None = None
        #: FEEDTHROUGH slaves: an input (or a tunable parameter) was set since the outputs were
        #: computed; the next get refreshes them (refresh_outputs)
        self._outputs_stale = False
        if self.resources:
            for msg in shared_package_mismatches(self.resources):
                self.log_warning(msg)
            for msg in use_shipped_kernel_cache(self.resources):
                self.log_warning(msg)

    # ---------------------------------------------------------------- hooks for subclasses
    def initialize(self) -> None:
        """Compute the internal state and the outputs at the start time (parameters final)."""
        raise NotImplementedError

    def step(self, current_time: float, step_size: float) -> bool:
        """Advance one communication step with the inputs held; False refuses it (discard)."""
        raise NotImplementedError

    def on_state_restored(self) -> None:
        """Rebuild objects derived from the parameters after :meth:`_set_fmu_state` (optional)."""

    def refresh_outputs(self) -> None:
        """FEEDTHROUGH slaves: recompute the outputs from the current inputs and internal state
        without advancing or changing that state (an input was set after the last step; the
        host reads an output that depends on it directly).  Default: nothing."""

    def on_tunable_changed(self, names: list[str]) -> None:
        """Tunable parameters ``names`` were set between steps (optional; raise to refuse)."""

    # ---------------------------------------------------------------- FMI state machine
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self._clock = StepClock(float(start_time), 0, stop_time)

    def enter_initialization_mode(self) -> None:
        self._phase = Phase.INITIALIZATION
        self._init_pending = True

    def exit_initialization_mode(self) -> None:
        if self._init_pending:
            self._initialize_now()
        self._phase = Phase.STEP
        self._settable = self._settable_after
        self._real_setters = self._real_setters_step

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._phase is not _STEP:
            raise RuntimeError(f"{self.instance_name}: doStep in the {self._phase.value} phase;"
                               " call fmi2ExitInitializationMode first")
        clock = self._clock
        stop = clock.stop_time_s
        # the usual step (exactly where the last one ended, finite, before the stop time)
        # needs no tolerance: only the other cases go through the full check
        if not (current_time == clock.t_end_s and 0.0 < step_size < _INF
                and (stop is None or current_time + step_size <= stop)):
            clock.check(self.instance_name, current_time, step_size)
        if self.step(current_time, step_size):
            clock.t_end_s = current_time + step_size
            clock.steps += 1
            self._outputs_stale = False
            return True
        return False

    def terminate(self) -> None:
        pass

    def _initialize_now(self) -> None:
        self.initialize()
        self._init_pending = False

    @property
    def phase(self) -> Phase:
        return self._phase

    @property
    def time_s(self) -> float:
        """The end of the last accepted step (the start time before the first)."""
        return self._clock.t_end_s

    # ---------------------------------------------------------------- get / set
    def _getter(self, type_name: str, vrs) -> Callable[[Any], list]:
        key = (type_name, *vrs)
        g = self._getter_cache.get(key)
        if g is None:
            names = self._names_by_type[type_name]
            try:
                attrs = [names[vr] for vr in vrs]
            except KeyError:
                bad = [vr for vr in vrs if vr not in names]
                raise TypeError(f"{self.instance_name}: valueReference(s) {bad} are not {type_name}"
                                " variables") from None
            g = self._block_getter(vrs) if type_name == "Real" else None
            if not attrs:  # nvr = 0 is a valid call
                g = lambda obj: []  # noqa: E731
            elif g is None and len(attrs) == 1:
                name = attrs[0]
                g = lambda obj: [getattr(obj, name)]  # noqa: E731
            elif g is None:
                ag = attrgetter(*attrs)
                g = lambda obj: list(ag(obj))  # noqa: E731
            if len(self._getter_cache) >= _GETTER_CACHE_MAX:
                self._getter_cache.clear()
                self._real_getters.clear()
            self._getter_cache[key] = g
            if type_name == "Real":
                self._real_getters[key[1:]] = g
        return g

    def _block_getter(self, vrs) -> Callable[[Any], list] | None:
        """The getter of ``vrs`` if all are in REAL_BLOCK: a slice of a run, else an itemgetter."""
        where = self._block_index_by_vr
        if not vrs or not all(vr in where for vr in vrs):
            return None
        idx = [where[vr] for vr in vrs]
        a, b = idx[0], idx[0] + len(idx)
        if idx == list(range(a, b)):
            return lambda obj: obj._real_block[a:b]  # a new list
        ig = itemgetter(*idx)
        if len(idx) == 1:
            return lambda obj: [ig(obj._real_block)]
        return lambda obj: list(ig(obj._real_block))

    def _get(self, type_name: str, vrs) -> list:
        if self._init_pending and self._phase is _INITIALIZATION:
            self._initialize_now()  # an initial unknown read in initialization mode
        elif self._outputs_stale:
            self._outputs_stale = False
            self.refresh_outputs()  # direct feedthrough: inputs set since the last step
        return self._getter(type_name, vrs)(self)

    def _set(self, type_name: str, vrs, values) -> None:
        names = self._settable[type_name]
        changed = False
        for vr, value in zip(vrs, values):
            name = names.get(vr)
            if name is None:
                raise ValueError(self._not_settable(type_name, vr))
            changed = changed or getattr(self, name) != value
            setattr(self, name, value)
        if self._phase is not _STEP:
            self._init_pending = True
            return
        if changed and self.FEEDTHROUGH:
            self._outputs_stale = True  # an unchanged input leaves the outputs valid
        if self._tunable_vrs and not self._tunable_vrs.isdisjoint(vrs):
            self.on_tunable_changed([names[vr] for vr in vrs if vr in self._tunable_vrs])
        elif type_name == "Real" and len(self._real_setters_step) < _GETTER_CACHE_MAX:
            # inputs only, in the step phase: set_real takes the fast path from now on
            self._real_setters_step[tuple(vrs)] = tuple(names[vr] for vr in vrs)

    def _not_settable(self, type_name: str, vr: int) -> str:
        spec = self._spec_by_vr.get(vr)
        if spec is None or spec.type != type_name:
            return f"{self.instance_name}: valueReference {vr} is not a {type_name} variable"
        if spec.causality == "output":
            return f"{self.instance_name}: {spec.name} is an output; it cannot be set"
        return (f"{self.instance_name}: parameter {spec.name} is fixed; set it before"
                " fmi2ExitInitializationMode")

    def get_real(self, vrs):
        # the hot path of a master (every output, every step): the getter of the previous list
        # of value references (one list comparison), else one cache lookup
        if vrs == self._last_real_vrs:
            g = self._last_real_getter
        else:
            g = self._real_getters.get(tuple(vrs))
            if g is not None:
                self._last_real_vrs, self._last_real_getter = list(vrs), g
        if g is None or self._outputs_stale or (self._init_pending and self._phase is _INITIALIZATION):
            return self._get("Real", vrs)
        return g(self)  # built and checked by _get; a subclass property might still raise

    def get_integer(self, vrs):
        return self._get("Integer", vrs)

    def get_boolean(self, vrs):
        return self._get("Boolean", vrs)

    def get_string(self, vrs):
        return self._get("String", vrs)

    def set_real(self, vrs, values):
        # the hot path of a master (every input, every step): one cache lookup; the names
        # were checked by _set (inputs, no tunable) and the phase is the step phase
        names = self._real_setters.get(tuple(vrs))
        if names is None:
            self._set("Real", vrs, values)
            return
        if self.FEEDTHROUGH:
            for name, value in zip(names, values):
                if getattr(self, name) != value:  # an unchanged input leaves the outputs valid
                    self._outputs_stale = True
                setattr(self, name, value)
        else:
            for name, value in zip(names, values):
                setattr(self, name, value)

    def set_integer(self, vrs, values):
        self._set("Integer", vrs, values)

    def set_boolean(self, vrs, values):
        self._set("Boolean", vrs, values)

    def set_string(self, vrs, values):
        self._set("String", vrs, values)

    # ---------------------------------------------------------------- FMU state (G7)
    def _get_fmu_state(self) -> Snapshot:
        plan = self._STATE_PLAN
        c = self._clock
        return Snapshot(type(self).__name__, STATE_FORMAT, self._phase, self._init_pending,
                        self._outputs_stale, (c.t_end_s, c.steps, c.stop_time_s), plan.names,
                        plan.read(self), self.STATE_ATTRIBUTES,
                        tuple([deep_copy(getattr(self, a)) for a in self.STATE_ATTRIBUTES]))

    def _set_fmu_state(self, state: Snapshot | dict) -> None:
        who = type(self).__name__
        plan = self._STATE_PLAN
        if isinstance(state, dict):  # the serialized layout (fmi2DeSerializeFMUstate)
            if state.get("fmu") != who or state.get("format") != STATE_FORMAT:
                detail = state.get("error") or (f"a state of {state.get('fmu')!r} (format"
                                                f" {state.get('format')!r})")
                raise ValueError(f"{self.instance_name}: cannot restore {detail} into {who}"
                                 f" (format {STATE_FORMAT})")
            try:
                state = Snapshot.from_dict(state, plan.names, self.STATE_ATTRIBUTES)
            except KeyError as exc:
                raise ValueError(f"{self.instance_name}: cannot restore into {who}: {exc.args[0]}") from None
        if (not isinstance(state, Snapshot) or state.fmu != who or state.format != STATE_FORMAT
                or state.names != plan.names or state.internal_names != self.STATE_ATTRIBUTES):
            what = (f"a state of {state.fmu!r} (format {state.format!r})" if isinstance(state, Snapshot)
                    else f"a {type(state).__name__}")
            raise ValueError(f"{self.instance_name}: cannot restore {what} into {who} (format {STATE_FORMAT})")
        plan.write(self, state.values)
        for a, v in zip(self.STATE_ATTRIBUTES, state.internal):
            setattr(self, a, deep_copy(v))
        self._phase = phase = Phase(state.phase)  # a Phase member (a str: from the serialized layout)
        self._init_pending = state.init_pending
        self._outputs_stale = state.outputs_stale
        if phase is _STEP:
            self._settable, self._real_setters = self._settable_after, self._real_setters_step
        else:
            self._settable, self._real_setters = self._settable_before, _NO_FAST_SETTERS
        self._clock = StepClock(*state.clock)
        self.on_state_restored()

    # Called on the class.  A state made by _get_fmu_state is JSON-able by construction;
    # bytes that do not parse become a marker that _set_fmu_state refuses with the reason.
    @staticmethod
    def _fmu_state_to_bytes(state: Snapshot) -> bytes:
        try:
            return state_to_bytes(state.to_dict() if isinstance(state, Snapshot) else state)
        except Exception as exc:  # noqa: BLE001
            return state_to_bytes({"fmu": None, "error": f"an FMU state that could not be"
                                   f" serialized ({exc})"})

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict:
        try:
            out = state_from_bytes(state)
            return out if isinstance(out, dict) else {"fmu": None, "error": "a serialized state"
                                                      " that is not a JSON object"}
        except Exception as exc:  # noqa: BLE001
            return {"fmu": None, "error": f"a serialized state that does not parse ({exc})"}

    # ---------------------------------------------------------------- logging
    def _stamp(self, msg: str) -> str:
        return f"{self.instance_name} t={self._clock.t_end_s:.12g} s: {msg}"

    def log_discard(self, msg: str) -> None:
        """Log why a step was refused (category logStatusDiscard)."""
        self.log(self._stamp(msg), Fmi2Status.discard)

    def log_warning(self, msg: str) -> None:
        self.log(self._stamp(msg), Fmi2Status.warning)

    def log_info(self, msg: str) -> None:
        self.log(self._stamp(msg), Fmi2Status.ok, category="logAll")
