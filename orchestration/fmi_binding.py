"""The FMI 2.0 binding beneath the master: one FMU instance on fmpy, with the calls of the
stepping loop bound through ctypes.

fmpy loads, instantiates and initializes the FMU (:class:`FmuInstance`); the calls of the
stepping loop (``fmi2DoStep``, ``fmi2GetReal``/``fmi2SetReal`` of whole batches of variables,
``fmi2Get/Set/FreeFMUstate``) go straight to the FMU's shared library through ctypes prototypes
made once per FMU, with value-reference and value arrays built once (:class:`ValueBatch`).
fmpy's per-call wrappers (argument arrays, call logging) are not on the hot path; every call is
timed and booked to its FMU.  The algorithm that steps the FMUs together is
:class:`orchestration.master.Master`.
"""
from __future__ import annotations

import ctypes
import shutil
import time
from ctypes import POINTER, byref, c_double, c_int, c_size_t, c_uint, c_void_p
from typing import Any, Callable, Sequence

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, defaultCallbacks

from .master_errors import MasterError, RunStopped

#: fmi2Status values the loop tests (fmi2Functions.h)
FMI_OK, FMI_WARNING, FMI_DISCARD = 0, 1, 2
#: the clock every FMI call of the loop is timed with
perf_counter = time.perf_counter
_perf = perf_counter
_OK, _WARNING, _DISCARD = FMI_OK, FMI_WARNING, FMI_DISCARD


# ctypes prototypes of the FMI 2.0 functions of the stepping loop (fmi2Functions.h)
_GET_REAL = ctypes.CFUNCTYPE(c_int, c_void_p, POINTER(c_uint), c_size_t, POINTER(c_double))
_SET_REAL = _GET_REAL
_GET_INT = ctypes.CFUNCTYPE(c_int, c_void_p, POINTER(c_uint), c_size_t, POINTER(c_int))
_DO_STEP = ctypes.CFUNCTYPE(c_int, c_void_p, c_double, c_double, c_int)
_GET_STATE = ctypes.CFUNCTYPE(c_int, c_void_p, POINTER(c_void_p))
_SET_STATE = ctypes.CFUNCTYPE(c_int, c_void_p, c_void_p)
_FREE_STATE = _GET_STATE


class ValueBatch:
    """Value references and a value buffer for one fmi2Get/SetReal (or Integer) of a set of
    variables; ``values`` is a ctypes array reused by every call."""

    __slots__ = ("names", "n", "vrs", "values")

    def __init__(self, names: Sequence[str], vrs: Sequence[int], ctype=c_double):
        self.names = tuple(names)
        self.n = len(vrs)
        self.vrs = (c_uint * self.n)(*vrs)
        self.values = (ctype * self.n)()


# ---------------------------------------------------------------------------------------
class FmuInstance:
    """One FMU instance on fmpy's FMU2Slave, with its variables by name and its log.

    fmpy loads, instantiates and initializes the FMU; the calls of the stepping loop
    (:meth:`do_step`, :meth:`outputs`, :meth:`set_reals`, the FMU state) go through ctypes
    prototypes bound once to the FMU's library, each timed into :attr:`time_do_step_s`,
    :attr:`time_state_s` or :attr:`time_exchange_s`.

    Parameters
    ----------
    name : str
        The instance name (the scenario's component name).
    path : str or Path
        The FMU file (extracted to a temporary folder, removed by :meth:`close`).
    logging_on : bool
        fmi2Instantiate's loggingOn; the messages are kept in :attr:`messages`.

    Raises
    ------
    MasterError
        The FMU is not a co-simulation FMU.
    """

    def __init__(self, name: str, path: str, *, logging_on: bool = True):
        self.name = name
        self.path = str(path)
        self.md = read_model_description(self.path, validate=True)
        cs = self.md.coSimulation
        if cs is None:
            raise MasterError(f"component {name!r}: {path} is not a co-simulation FMU")
        self.can_handle_variable_step = bool(cs.canHandleVariableCommunicationStepSize)
        self.can_get_set_state = bool(cs.canGetAndSetFMUstate)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.unzip_dir = extract(self.path)
        self.messages: list[tuple[int, str]] = []
        # This instance's own logger, kept alive with the instance (the FMU keeps a pointer to
        # the callback struct until fmi2FreeInstance).  Not fmpy.logging.addLoggerProxy: that
        # proxy formats printf-style arguments but keeps ONE process-wide logger, the last one
        # registered: every FMU's messages went to the FmuInstance created last (a plant's
        # Discard reason was reported as the controller's), and once that instance is
        # garbage-collected an FMU that logs would call a freed ctypes thunk.  The project's FMI
        # library passes complete messages as printf formats with '%' doubled (no arguments);
        # an FMU that does pass arguments shows its format string here.
        self._callbacks = fmi2CallbackFunctions()
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        self._callbacks.logger = self._logger
        self._callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self._callbacks.freeMemory = defaultCallbacks.freeMemory
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip_dir,
                               modelIdentifier=cs.modelIdentifier, instanceName=name)
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
        self._c = self.slave.component
        dll = self.slave.dll
        # independent foreign-function objects (fmpy's own, with its wrappers, stay untouched)
        self._get_real = _GET_REAL(("fmi2GetReal", dll))
        self._set_real = _SET_REAL(("fmi2SetReal", dll))
        self._get_integer = _GET_INT(("fmi2GetInteger", dll))
        self._get_boolean = _GET_INT(("fmi2GetBoolean", dll))
        self._do_step = _DO_STEP(("fmi2DoStep", dll))
        self._get_state = _GET_STATE(("fmi2GetFMUstate", dll))
        self._set_state = _SET_STATE(("fmi2SetFMUstate", dll))
        self._free_state = _FREE_STATE(("fmi2FreeFMUstate", dll))
        #: time spent in doStep / get-set-free state / get-set values of this FMU [s]
        self.time_do_step_s = 0.0
        self.time_state_s = 0.0
        self.time_exchange_s = 0.0
        #: doStep's noSetFMUStatePriorToCurrentPoint: 0 when the master may roll back (set by
        #: :class:`Master` for the variable mode)
        self.no_set_state_prior = 1
        #: doStep calls (accepted or not) and FMI calls of the loop
        self.steps = 0
        self.calls = 0
        # the exchange batch: every output a connection or the error estimate reads
        self._out: ValueBatch | None = None
        self._out_pos: dict[str, int] = {}
        self._out_fresh = False

    def _log(self, env, instance_name, status, category, message):
        try:
            text = message.decode("utf-8", "replace").replace("%%", "%") if message else ""
        except Exception:  # pragma: no cover
            text = str(message)
        self.messages.append((int(status), text))

    @property
    def time_in_fmu_s(self) -> float:
        """Everything spent inside this FMU's FMI calls of the loop [s]."""
        return self.time_do_step_s + self.time_state_s + self.time_exchange_s

    # -- variables ------------------------------------------------------------------------
    def variable(self, var: str):
        """fmpy's ScalarVariable ``var``; raises :class:`MasterError` naming the variables if none.

        Parameters
        ----------
        var : str
            The variable's name.

        Returns
        -------
        fmpy.model_description.ScalarVariable
            The variable.
        """
        try:
            return self.variables[var]
        except KeyError:
            raise MasterError(f"component {self.name!r} has no variable {var!r}; it has "
                              f"{sorted(self.variables)}") from None

    def set_value(self, var: str, value: Any) -> None:
        """Set one variable by name (any type; fmpy's wrappers: not for the hot path).

        Parameters
        ----------
        var : str
            The variable's name.
        value : Any
            The value (converted to the variable's FMI type).

        Raises
        ------
        MasterError
            If the component has no such variable.
        FMICallException
            If the FMU refuses the value.
        """
        v = self.variable(var)
        vr = [v.valueReference]
        self._out_fresh = False
        if v.type == "Real":
            self.slave.setReal(vr, [float(value)])
        elif v.type == "Integer" or v.type == "Enumeration":
            self.slave.setInteger(vr, [int(value)])
        elif v.type == "Boolean":
            self.slave.setBoolean(vr, [bool(value)])
        elif v.type == "String":
            self.slave.setString(vr, [str(value)])
        else:  # pragma: no cover
            raise MasterError(f"{self.name}.{var}: unsupported type {v.type}")

    def get_value(self, var: str) -> Any:
        """Get one variable by name (any type; fmpy's wrappers: not for the hot path).

        Parameters
        ----------
        var : str
            The variable's name.

        Returns
        -------
        float or int or bool or str
            The value, in the variable's FMI type.

        Raises
        ------
        MasterError
            If the component has no such variable.
        """
        v = self.variable(var)
        vr = [v.valueReference]
        if v.type == "Real":
            return self.slave.getReal(vr)[0]
        if v.type in ("Integer", "Enumeration"):
            return self.slave.getInteger(vr)[0]
        if v.type == "Boolean":
            return bool(self.slave.getBoolean(vr)[0])
        s = self.slave.getString(vr)[0]
        return s.decode() if isinstance(s, bytes) else s

    def real_refs(self, names: Sequence[str]) -> list[int]:
        """The value references of Real variables; raises :class:`MasterError` for another type.

        Parameters
        ----------
        names : sequence of str
            Variable names.

        Returns
        -------
        list of int
            Their value references, in order.

        Raises
        ------
        MasterError
            For an unknown variable or one that is not Real.
        """
        out = []
        for n in names:
            v = self.variable(n)
            if v.type != "Real":
                raise MasterError(f"{self.name}.{n} is {v.type}; only Real variables are exchanged")
            out.append(v.valueReference)
        return out

    def feedthrough_outputs(self, names: Sequence[str] | None = None) -> bool:
        """Whether any output (of ``names``, default all) depends directly on an input (from
        ModelStructure/Outputs).

        Parameters
        ----------
        names : sequence of str, optional
            The outputs to look at (e.g. the connected ones); default every output.

        Returns
        -------
        bool
            True if one of them depends directly on an input.
        """
        inputs = {v.name for v in self.md.modelVariables if v.causality == "input"}
        wanted = None if names is None else set(names)
        for unknown in self.md.outputs:
            if wanted is not None and unknown.variable.name not in wanted:
                continue
            deps = unknown.dependencies
            if deps is None:  # not declared: assume the worst (FMI 2.0, 3.4)
                if inputs:
                    return True
                continue
            if any(d.causality == "input" for d in deps):
                return True
        return False

    # -- batched values -------------------------------------------------------------------
    def real_batch(self, names: Sequence[str]) -> ValueBatch:
        """A reusable batch of Real variables for :meth:`get_reals` / :meth:`set_reals`.

        Parameters
        ----------
        names : sequence of str
            Real variable names.

        Returns
        -------
        ValueBatch
            The batch.

        Raises
        ------
        MasterError
            For an unknown variable or one that is not Real.
        """
        return ValueBatch(names, self.real_refs(names))

    def set_exchange_outputs(self, names: Sequence[str]) -> dict[str, int]:
        """Declare the outputs :meth:`outputs` reads in one call; returns name -> position.

        Parameters
        ----------
        names : sequence of str
            Real output names (duplicates kept once).

        Returns
        -------
        dict of str to int
            Name -> position in the batch.

        Raises
        ------
        MasterError
            For an unknown variable or one that is not Real.
        """
        uniq = list(dict.fromkeys(names))
        self._out = self.real_batch(uniq) if uniq else None
        self._out_pos = {n: i for i, n in enumerate(uniq)}
        self._out_fresh = False
        return dict(self._out_pos)

    def outputs(self):
        """The exchange outputs (a ctypes array, index by :meth:`set_exchange_outputs`'s
        positions): one fmi2GetReal, reused until the FMU is stepped, set or restored."""
        if not self._out_fresh:
            self.get_reals(self._out)
            self._out_fresh = True
        return self._out.values

    def invalidate(self) -> None:
        """Forget the cached exchange outputs (after anything that may change them)."""
        self._out_fresh = False

    def get_reals(self, batch: ValueBatch):
        """One fmi2GetReal of ``batch`` into ``batch.values`` (returned).

        Parameters
        ----------
        batch : ValueBatch
            A batch of :meth:`real_batch`.

        Returns
        -------
        ctypes array
            ``batch.values``.

        Raises
        ------
        RunStopped
            If the FMU returns an error or fatal status.
        """
        t0 = _perf()
        status = self._get_real(self._c, batch.vrs, batch.n, batch.values)
        self.time_exchange_s += _perf() - t0
        self.calls += 1
        if status > _WARNING:
            self._failed("fmi2GetReal", status, f"of {list(batch.names)}")
        return batch.values

    def set_reals(self, batch: ValueBatch) -> None:
        """One fmi2SetReal of ``batch.values``.

        Parameters
        ----------
        batch : ValueBatch
            A batch of :meth:`real_batch` with the values to set.

        Raises
        ------
        RunStopped
            If the FMU returns an error or fatal status.
        """
        t0 = _perf()
        status = self._set_real(self._c, batch.vrs, batch.n, batch.values)
        self.time_exchange_s += _perf() - t0
        self.calls += 1
        self._out_fresh = False
        if status > _WARNING:
            self._failed("fmi2SetReal", status, f"of {list(batch.names)}")

    def reader(self, names: Sequence[str]) -> Callable[[], list[float]]:
        """A function returning the current values of ``names`` (Real, Integer, Boolean) as
        floats, in order, with one FMI call per type (for result rows).

        Parameters
        ----------
        names : sequence of str
            Variable names (Real, Integer, Enumeration or Boolean).

        Returns
        -------
        callable
            ``read() -> list of float``; it raises :class:`RunStopped` on an FMU error.

        Raises
        ------
        MasterError
            For an unknown variable or one of another type.
        """
        groups: dict[str, list[tuple[int, str]]] = {}
        for j, n in enumerate(names):
            t = self.variable(n).type
            t = "Integer" if t == "Enumeration" else t
            if t not in ("Real", "Integer", "Boolean"):
                raise MasterError(f"{self.name}.{n} is a {t}; only Real, Integer and Boolean are recorded")
            groups.setdefault(t, []).append((j, n))
        plan = []
        for t, items in groups.items():
            vrs = [self.variable(n).valueReference for _, n in items]
            batch = ValueBatch([n for _, n in items], vrs, c_double if t == "Real" else c_int)
            fn = {"Real": self._get_real, "Integer": self._get_integer, "Boolean": self._get_boolean}[t]
            pos = [j for j, _ in items]
            # the usual case, the names of one type side by side: one slice assignment
            run = slice(pos[0], pos[-1] + 1) if pos == list(range(pos[0], pos[-1] + 1)) else None
            plan.append((t, fn, batch, pos, run))
        count = len(names)

        def read() -> list[float]:
            out = [0.0] * count
            for t, fn, batch, pos, run in plan:
                t0 = _perf()
                status = fn(self._c, batch.vrs, batch.n, batch.values)
                self.time_exchange_s += _perf() - t0
                self.calls += 1
                if status > _WARNING:
                    self._failed(f"fmi2Get{t}", status, f"of {list(batch.names)}")
                vals = batch.values[:]  # Python floats (Real) or ints
                if t == "Integer":
                    vals = [float(v) for v in vals]
                elif t == "Boolean":
                    vals = [float(bool(v)) for v in vals]
                if run is not None:
                    out[run] = vals
                else:
                    for i, j in enumerate(pos):
                        out[j] = vals[i]
            return out
        return read

    def _failed(self, function: str, status: int, what: str = ""):
        raise RunStopped(f"{self.name}: {FMICallException(function, status)} {what}".rstrip()
                         + f"; {self.last_message()}")

    # -- stepping -------------------------------------------------------------------------
    def do_step(self, t_s: float, h_s: float) -> bool:
        """One doStep; False on fmi2Discard, raises RunStopped on error or fatal.

        Parameters
        ----------
        t_s : float
            Start of the step [s].
        h_s : float
            Step [s].

        Returns
        -------
        bool
            True if the step was taken, False on fmi2Discard.

        Raises
        ------
        RunStopped
            On an error or fatal status.
        """
        t0 = _perf()
        status = self._do_step(self._c, t_s, h_s, self.no_set_state_prior)
        self.time_do_step_s += _perf() - t0
        self.steps += 1
        self.calls += 1
        self._out_fresh = False
        if status <= _WARNING:
            return True
        if status == _DISCARD:
            return False
        raise RunStopped(f"{self.name}: doStep at t={t_s:.9g} s, h={h_s:.6g} s failed: "
                         f"{FMICallException('fmi2DoStep', status)}; {self.last_message()}")

    def last_message(self) -> str:
        """The FMU's last logged message (its reason for a Discard or an error)."""
        return self.messages[-1][1] if self.messages else "(the FMU logged nothing)"

    def get_state(self) -> c_void_p:
        """fmi2GetFMUstate: a new FMU state (free it with :meth:`free_state`)."""
        state = c_void_p()
        t0 = _perf()
        status = self._get_state(self._c, byref(state))
        self.time_state_s += _perf() - t0
        self.calls += 1
        if status > _WARNING:
            self._failed("fmi2GetFMUstate", status)
        return state

    def set_state(self, state: c_void_p) -> None:
        """fmi2SetFMUstate: restore ``state``.

        Parameters
        ----------
        state : ctypes.c_void_p
            A state of fmi2GetFMUstate.

        Raises
        ------
        RunStopped
            If the FMU returns an error or fatal status.
        """
        t0 = _perf()
        status = self._set_state(self._c, state)
        self.time_state_s += _perf() - t0
        self.calls += 1
        self._out_fresh = False
        if status > _WARNING:
            self._failed("fmi2SetFMUstate", status)

    def free_state(self, state: c_void_p) -> None:
        """fmi2FreeFMUstate of ``state``.

        Parameters
        ----------
        state : ctypes.c_void_p
            A state of fmi2GetFMUstate (not to be used afterwards).

        Raises
        ------
        RunStopped
            If the FMU returns an error or fatal status.
        """
        t0 = _perf()
        status = self._free_state(self._c, byref(state))
        self.time_state_s += _perf() - t0
        self.calls += 1
        if status > _WARNING:
            self._failed("fmi2FreeFMUstate", status)

    def close(self) -> None:
        """Terminate and free the instance (errors ignored) and remove its extracted folder."""
        try:
            self.slave.terminate()
        except Exception:
            pass
        try:
            self.slave.freeInstance()
        except Exception:
            pass
        shutil.rmtree(self.unzip_dir, ignore_errors=True)
