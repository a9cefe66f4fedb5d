"""FMU state snapshots: complete copies of a slave's internal state (STYLE G7).

PythonFMU's default ``_get_fmu_state`` holds the *registered* variables by reference and
forgets everything else.  A rollback-capable slave must copy all of its internal state, and
``fmi2SerializeFMUstate`` needs it serializable.

Two forms:

* in memory, :class:`Snapshot` (what ``fmi2GetFMUstate`` hands out): the variables' values by
  reference (they are immutable Python scalars and strings), the other internal attributes
  as deep copies (:func:`deep_copy`: fresh numpy arrays, lists and dicts, so restoring one
  snapshot twice never aliases the slave's objects with it).  A variable-step master saves
  and restores every FMU at every communication step; the JSON form cost the IMC controller
  48 us per save + restore, the snapshot 5 us (measured, 2026-12-16);
* serialized (``fmi2SerializeFMUstate``): JSON.  :func:`to_jsonable` turns values into JSON
  types (numpy arrays become tagged lists of Python floats, which JSON round-trips exactly);
  :func:`from_jsonable` rebuilds them.
"""
from __future__ import annotations

import json
from typing import Any

import numpy as np

_ARRAY_TAG = "__ndarray__"
_IMMUTABLE = (float, int, bool, str, type(None))
_SCALARS = frozenset(_IMMUTABLE)
_TUPLE_TAG = "__tuple__"


def to_jsonable(value: Any) -> Any:
    """A deep copy of ``value`` built from JSON types only (exact for float64 arrays)."""
    if isinstance(value, np.ndarray):
        return {_ARRAY_TAG: value.tolist(), "dtype": value.dtype.str, "shape": list(value.shape)}
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, tuple):
        return {_TUPLE_TAG: [to_jsonable(v) for v in value]}
    if isinstance(value, list):
        return [to_jsonable(v) for v in value]
    if isinstance(value, dict):
        bad = [k for k in value if not isinstance(k, str)]
        if bad:
            raise TypeError(f"FMU state: dict keys must be str, got {bad!r}")
        return {k: to_jsonable(v) for k, v in value.items()}
    raise TypeError(f"FMU state: cannot snapshot a {type(value).__name__} ({value!r})")


def from_jsonable(value: Any) -> Any:
    """Inverse of :func:`to_jsonable`: fresh arrays, tuples, lists and dicts."""
    if isinstance(value, dict):
        if _ARRAY_TAG in value:
            arr = np.array(value[_ARRAY_TAG], dtype=np.dtype(value["dtype"]))
            return arr.reshape(value["shape"])
        if _TUPLE_TAG in value:
            return tuple(from_jsonable(v) for v in value[_TUPLE_TAG])
        return {k: from_jsonable(v) for k, v in value.items()}
    if isinstance(value, list):
        return [from_jsonable(v) for v in value]
    return value


def state_to_bytes(state: dict) -> bytes:
    """JSON bytes of a snapshot (NaN and inf are kept, as Python's JSON writes them)."""
    return json.dumps(state, allow_nan=True, separators=(",", ":")).encode("utf-8")


def state_from_bytes(data: bytes) -> dict:
    """Inverse of :func:`state_to_bytes`."""
    return json.loads(bytes(data).decode("utf-8"))


def deep_copy(value: Any) -> Any:
    """A deep copy of a state value that keeps its types (arrays, tuples, lists, dicts of
    scalars); scalars, strings and tuples of them are immutable and returned as they are."""
    t = type(value)
    if t in _SCALARS:
        return value
    if t is list:
        return [v if type(v) in _SCALARS else deep_copy(v) for v in value]
    if t is dict:
        return {k: (v if type(v) in _SCALARS else deep_copy(v)) for k, v in value.items()}
    if t is tuple:
        for v in value:
            if type(v) not in _SCALARS:
                return tuple([deep_copy(v) for v in value])
        return value
    if t is np.ndarray:
        return value.copy()
    if isinstance(value, _IMMUTABLE):  # subclasses of the scalars (an IntEnum, a str Enum)
        return value
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"FMU state: cannot snapshot a {t.__name__} ({value!r})")


class Snapshot:
    """One FMU state in memory (see the module docstring); :meth:`to_dict` / :meth:`from_dict`
    convert to and from the serialized (JSON) layout."""

    __slots__ = ("fmu", "format", "phase", "init_pending", "outputs_stale", "clock", "names",
                 "values", "internal_names", "internal")

    def __init__(self, fmu: str, format: int, phase: Any, init_pending: bool, outputs_stale: bool,
                 clock: tuple, names: tuple[str, ...], values: tuple, internal_names: tuple[str, ...],
                 internal: tuple):
        self.fmu, self.format, self.phase = fmu, format, phase
        self.init_pending, self.outputs_stale, self.clock = init_pending, outputs_stale, clock
        self.names, self.values = names, values
        self.internal_names, self.internal = internal_names, internal

    def to_dict(self) -> dict:
        """The serialized layout: JSON types only."""
        t_end_s, steps, stop_time_s = self.clock
        return {
            "fmu": self.fmu, "format": self.format, "phase": getattr(self.phase, "value", self.phase),
            "init_pending": self.init_pending, "outputs_stale": self.outputs_stale,
            "clock": {"t_end_s": t_end_s, "steps": steps, "stop_time_s": stop_time_s},
            "variables": {n: to_jsonable(v) for n, v in zip(self.names, self.values)},
            "internal": {n: to_jsonable(v) for n, v in zip(self.internal_names, self.internal)},
        }

    @classmethod
    def from_dict(cls, d: dict, names: tuple[str, ...], internal_names: tuple[str, ...]) -> "Snapshot":
        """A snapshot from the serialized layout, for a slave with these variable and internal
        attribute names; ``KeyError`` names what is missing."""
        variables, internal = d["variables"], d["internal"]
        missing = [n for n in names if n not in variables] + [n for n in internal_names if n not in internal]
        if missing:
            raise KeyError(f"the FMU state lacks {missing}")
        c = d["clock"]
        return cls(d["fmu"], d["format"], d["phase"], bool(d["init_pending"]), bool(d.get("outputs_stale", False)),
                   (c["t_end_s"], c["steps"], c["stop_time_s"]), names,
                   tuple(from_jsonable(variables[n]) for n in names), internal_names,
                   tuple(from_jsonable(internal[n]) for n in internal_names))
