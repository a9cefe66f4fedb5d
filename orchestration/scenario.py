"""Scenario files: a strict, unit-explicit TOML schema, validated before anything runs.

A scenario names the components (which FMU, its parameters), the connections, the events, the
master settings, the outputs and the plots.  Keys carry their units (``stop_time_s``,
``init_altitude_m``); the thesis's units are accepted where the key says so and converted on
load: a parameter ``<name>_ft`` sets ``<name>_m`` (also ``_ft_s`` -> ``_m_s``), ``<name>_deg``
sets ``<name>_rad`` (``_deg_s`` -> ``_rad_s``); an event's ``value`` may carry ``unit = "deg"``,
``"ft"`` or ``"ft/s"``.

Validation collects every problem and raises one :class:`ScenarioError` that lists them with
the file, the key, the value and what is allowed: unknown keys, wrong types (strict: nothing is
coerced, no inf or nan), values out of range, events outside the run, contradictory settings
(an event on an input a connection drives, two keys for one SI name, two events on a variable
at once, steps below the master's tick, no output format), runs beyond the bounds of
:data:`MAX_OUTPUT_ROWS` and :data:`MAX_MIN_SIZE_STEPS`, and -- against the FMUs' model
descriptions (:func:`check_against_fmus`) -- unknown variables, connections that are not Real
output -> Real input, connections whose unit suffixes differ, events on variables that are not
inputs or parameters or on fixed parameters after the start, parameter values that do not fit
the FMI type or the declared range.

Example (``scenarios/thesis_mach_tracking.toml`` is the full one)::

    [scenario]
    name = "trim_hold"
    stop_time_s = 60.0

    [components.plant]
    fmu = "plant"
    [components.plant.parameters]
    init_mach = 8.89
    init_altitude_ft = 104007.0

    [[connections]]
    from = "actuator.elevator_rad"
    to = "plant.elevator_rad"

    [[events]]
    time_s = 0.0
    variable = "controller.mach_ref"
    action = "set"
    value = 10.5
"""
from __future__ import annotations

import hashlib
import math
import tomllib
from pathlib import Path
from typing import Any, Literal, NamedTuple

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from hsv_components.units import DEG, FT

from .campaign_schema import CampaignSpec
from .scenario_units import VALUE_UNITS, si_parameter_name, unit_suffix
from .step_control import TICK_S, default_monitored

BUILTIN_FMUS = ("plant", "cdm_plant", "actuator", "imc_controller", "lqr_controller",
                "zero_dynamics_controller", "sensor")
#: bounds of what a scenario may ask for, refused at validation with the estimate (a run that
#: would fill the memory or the disk, or never end, is a mistake in the file):
#: output rows ``floor((stop - start) / interval_s) + 1``
MAX_OUTPUT_ROWS = 10_000_000
#: output values ``rows x (columns + 1)`` (float64 in memory while the run goes: 0.8 GB)
MAX_OUTPUT_VALUES = 100_000_000
#: steps of the smallest size: ``(stop - start) / fixed_step_s`` (fixed mode) or
#: ``(stop - start) / h_min_s`` (the variable modes)
MAX_MIN_SIZE_STEPS = 1_000_000_000


class ScenarioError(ValueError):
    """Every problem of a scenario file, one per line."""

    def __init__(self, source: str, problems: list[str]):
        self.source = source
        self.problems = problems
        super().__init__(f"{source}: {len(problems)} problem(s):\n" + "\n".join(f"  - {p}" for p in problems))

    def lines(self) -> list[str]:
        """One self-contained line per problem: ``<file>: <problem>``."""
        return [f"{self.source}: {p}" for p in self.problems]


class _Strict(BaseModel):
    # strict: nothing is coerced (a string "1800" or a boolean is not a number, a float is not
    # an integer); no inf or nan anywhere
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class ScenarioInfo(_Strict):
    name: str = Field(min_length=1)
    description: str = ""
    start_time_s: float = 0.0
    stop_time_s: float = Field(gt=0.0)

    @model_validator(mode="after")
    def _times(self):
        if not self.stop_time_s > self.start_time_s:
            raise ValueError(f"stop_time_s={self.stop_time_s} must be after start_time_s={self.start_time_s}")
        return self


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class Component(_Strict):
    fmu: str = Field(min_length=1, description="a built-in FMU name or a path to an .fmu file")
    #: values: numbers, booleans, strings (checked against the FMU's variable types later)
    parameters: dict[str, Any] = Field(default_factory=dict)

    @field_validator("fmu")
    @classmethod
    def _fmu(cls, v: str) -> str:
        if v not in BUILTIN_FMUS and not v.endswith(".fmu"):
            raise ValueError(f"fmu={v!r}: allowed a built-in name {list(BUILTIN_FMUS)} or a path ending in .fmu")
        return v

    @field_validator("parameters")
    @classmethod
    def _parameters(cls, v: dict[str, Any]) -> dict[str, Any]:
        probs = []
        by_si: dict[str, list[str]] = {}
        for k, x in v.items():
            si, factor = si_parameter_name(k)
            by_si.setdefault(si, []).append(k)
            if not isinstance(x, (bool, int, float, str)):
                probs.append(f"{k}={x!r}: allowed a number, true/false or a string")
            elif isinstance(x, float) and not math.isfinite(x):
                probs.append(f"{k}={x!r}: allowed a finite number")
            elif factor != 1.0 and not _is_number(x):
                probs.append(f"{k}={x!r}: a key in the thesis's units (converted to {si}) needs a number")
        for si, keys in by_si.items():
            if len(keys) > 1:
                probs.append(f"{' and '.join(keys)} both set {si}: give one of them")
        if probs:
            raise ValueError("; ".join(probs))
        return v

    def si_parameters(self) -> dict[str, Any]:
        """Parameters with thesis-unit keys converted to SI (``_ft`` -> ``_m`` ...)."""
        out: dict[str, Any] = {}
        for k, v in self.parameters.items():
            if _is_number(v):
                k, factor = si_parameter_name(k)
                v = float(v) * factor if factor != 1.0 else v
            out[k] = v
        return out

    def si_keys(self) -> dict[str, str]:
        """SI parameter name -> the key the file used (``init_altitude_m`` -> ``init_altitude_ft``)."""
        return {(si_parameter_name(k)[0] if _is_number(v) else k): k for k, v in self.parameters.items()}


class ConnectionSpec(_Strict):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, strict=True, allow_inf_nan=False)
    source: str = Field(alias="from", pattern=r"^[A-Za-z_]\w*\.\w+$")
    target: str = Field(alias="to", pattern=r"^[A-Za-z_]\w*\.\w+$")


class Event(_Strict):
    time_s: float
    variable: str = Field(pattern=r"^[A-Za-z_]\w*\.\w+$")
    action: Literal["set", "step", "ramp"] = "set"
    value: float
    unit: Literal["si", "deg", "deg/s", "ft", "ft/s"] = "si"
    duration_s: float | None = Field(default=None, gt=0.0)

    @model_validator(mode="after")
    def _ramp(self):
        if self.action == "ramp" and self.duration_s is None:
            raise ValueError("action='ramp' needs duration_s > 0")
        if self.action != "ramp" and self.duration_s is not None:
            raise ValueError(f"duration_s is only allowed with action='ramp', not {self.action!r}")
        return self

    @property
    def end_s(self) -> float:
        """When the event is over (a ramp's end; the event time otherwise)."""
        return self.time_s + (self.duration_s or 0.0)

    def si_value(self) -> float:
        if self.unit == "si":
            return self.value
        suffix, factor = VALUE_UNITS[self.unit]
        return self.value * factor


#: thesis-unit atol keys of [master.tolerances] -> (the variable's SI suffix, factor to SI)
_ATOL_UNITS = {"atol_deg": ("_rad", DEG), "atol_deg_s": ("_rad_s", DEG), "atol_ft": ("_m", FT),
               "atol_ft_s": ("_m_s", FT)}


class VariableTolerance(_Strict):
    """Tolerances of one monitored variable (``[master.tolerances."plant.alpha_rad"]``).

    ``atol`` is in the variable's SI unit; ``atol_deg`` / ``atol_deg_s`` / ``atol_ft`` /
    ``atol_ft_s`` give it in the thesis's units for a variable named ``*_rad`` / ``*_rad_s`` /
    ``*_m`` / ``*_m_s``.  A missing value keeps the master's ``rtol`` / ``atol``."""

    rtol: float | None = Field(default=None, ge=0.0, le=1.0)
    atol: float | None = Field(default=None, ge=0.0)
    atol_deg: float | None = Field(default=None, ge=0.0)
    atol_deg_s: float | None = Field(default=None, ge=0.0)
    atol_ft: float | None = Field(default=None, ge=0.0)
    atol_ft_s: float | None = Field(default=None, ge=0.0)

    @model_validator(mode="after")
    def _one_atol(self):
        given = [k for k in ("atol", *_ATOL_UNITS) if getattr(self, k) is not None]
        if len(given) > 1:
            raise ValueError(f"give one of atol, atol_deg, atol_deg_s, atol_ft, atol_ft_s, not {given}")
        return self

    def si(self, variable: str) -> tuple[float | None, float | None]:
        """(rtol, atol in SI) for ``variable``; raises ValueError on a unit that does not fit.

        Parameters
        ----------
        variable : str
            The monitored variable (its unit suffix must match a unit-specific atol).

        Returns
        -------
        tuple
            ``(rtol, atol)``, either None when not set; atol in the variable's SI unit.
        """
        for k, (suffix, factor) in _ATOL_UNITS.items():
            v = getattr(self, k)
            if v is not None:
                if unit_suffix(variable) != suffix:
                    raise ValueError(f"{k} converts to {suffix!r} but {variable!r} has "
                                     f"{unit_suffix(variable) or 'no unit'}; use atol (SI)")
                return self.rtol, v * factor
        return self.rtol, self.atol


def _unique(what: str, items: list) -> list:
    twice = sorted({x for x in items if items.count(x) > 1})
    if twice:
        raise ValueError(f"{what} lists {twice} more than once; each may appear once")
    return items


class MasterSettings(_Strict):
    mode: Literal["fixed", "variable", "variable_embedded", "variable_no_rollback"] = "variable"
    exchange: Literal["gauss_seidel", "jacobi"] = "gauss_seidel"
    fixed_step_s: float = Field(default=0.01, gt=0.0, le=10.0)
    h_min_s: float = Field(default=1e-4, gt=0.0)
    h_max_s: float = Field(default=0.1, gt=0.0, le=10.0)
    h_initial_s: float = Field(default=1e-3, gt=0.0)
    rtol: float = Field(default=1e-4, ge=0.0, le=1.0)
    atol: float = Field(default=1e-6, ge=0.0)
    safety: float = Field(default=0.9, gt=0.0, le=1.0)
    grow_max: float = Field(default=2.0, ge=1.0, le=10.0)
    shrink_min: float = Field(default=0.2, gt=0.0, lt=1.0)
    stop_stretch: float = Field(default=1.1, ge=1.0, le=2.0)
    monitored: list[str] = Field(default_factory=list)
    #: per-variable tolerances of monitored variables, e.g.
    #: ``[master.tolerances] "plant.alpha_rad" = { rtol = 1e-5, atol_deg = 1e-4 }``
    tolerances: dict[str, VariableTolerance] = Field(default_factory=dict)
    #: variable_embedded: monitored variable -> the output estimating its local error, e.g.
    #: ``[master.error_estimates] "plant.alpha_rad" = "plant.coupling_error_alpha_rad"`` (the
    #: default for every monitored variable "c.v": "c.coupling_error_v")
    error_estimates: dict[str, str] = Field(default_factory=dict)

    def si_tolerances(self) -> dict[str, tuple[float | None, float | None]]:
        return {k: v.si(k) for k, v in self.tolerances.items()}

    @field_validator("monitored")
    @classmethod
    def _monitored_once(cls, v: list[str]) -> list[str]:
        return _unique("monitored", v)

    @model_validator(mode="after")
    def _steps(self):
        probs = []
        for k in ("fixed_step_s", "h_min_s"):
            v = getattr(self, k)
            if v < TICK_S:
                probs.append(f"{k}={v!r} is below one tick of the master's clock ({TICK_S:g} s); allowed >= {TICK_S:g}")
        if not (self.h_min_s <= self.h_initial_s <= self.h_max_s):
            probs.append(f"need h_min_s <= h_initial_s <= h_max_s, got {self.h_min_s}, "
                         f"{self.h_initial_s}, {self.h_max_s}")
        if self.rtol == 0.0 and self.atol == 0.0:
            probs.append("rtol and atol cannot both be 0")
        if probs:
            raise ValueError("; ".join(probs))
        return self


class Outputs(_Strict):
    interval_s: float = Field(default=0.1, gt=0.0)
    variables: list[str] = Field(default_factory=list, description="instance.variable; empty: every output")
    file: str = Field(default="results", pattern=r"^[\w.-]+$")
    formats: list[Literal["csv", "npz"]] = Field(default_factory=lambda: ["csv", "npz"], min_length=1)

    @field_validator("interval_s")
    @classmethod
    def _interval(cls, v: float) -> float:
        if v < TICK_S:
            raise ValueError(f"interval_s={v!r} is below one tick of the master's clock ({TICK_S:g} s); "
                             f"allowed >= {TICK_S:g}")
        return v

    @field_validator("variables")
    @classmethod
    def _variables_once(cls, v: list[str]) -> list[str]:
        return _unique("variables", v)

    @field_validator("formats")
    @classmethod
    def _formats_once(cls, v: list[str]) -> list[str]:
        return _unique("formats", v)


class Plots(_Strict):
    figures: list[Literal["time_histories", "first_5s", "gamma_after_commands"]] = Field(
        default_factory=lambda: ["time_histories", "first_5s", "gamma_after_commands"])

    @field_validator("figures")
    @classmethod
    def _figures_once(cls, v: list[str]) -> list[str]:
        return _unique("figures", v)


class Scenario(_Strict):
    scenario: ScenarioInfo
    components: dict[str, Component] = Field(min_length=1)
    connections: list[ConnectionSpec] = Field(default_factory=list)
    events: list[Event] = Field(default_factory=list)
    master: MasterSettings = Field(default_factory=MasterSettings)
    outputs: Outputs = Field(default_factory=Outputs)
    plots: Plots = Field(default_factory=Plots)
    #: robustness campaign (``hsv-cosim campaign``; :mod:`orchestration.campaign_schema`)
    campaign: CampaignSpec | None = None

    @field_validator("components")
    @classmethod
    def _names(cls, v: dict[str, Component]) -> dict[str, Component]:
        bad = [k for k in v if not k.isidentifier()]
        if bad:
            raise ValueError(f"component names {bad} must be identifiers (letters, digits, _)")
        return v

    def output_rows(self) -> int:
        """The number of output rows the run writes (the start and every interval after it)."""
        t0, t1 = self.scenario.start_time_s, self.scenario.stop_time_s
        return int(math.floor((t1 - t0) / self.outputs.interval_s + 1e-9)) + 1

    def problems(self) -> list[str]:
        """Cross-field problems that need no FMU: events in the run and not contradicting each
        other or a connection, known instances, bounded output and step counts."""
        out = []
        t0, t1 = self.scenario.start_time_s, self.scenario.stop_time_s
        names = set(self.components)
        driven = {c.target: i for i, c in enumerate(self.connections)}
        for i, e in enumerate(self.events):
            if not (t0 <= e.time_s <= t1) or e.end_s > t1:
                out.append(f"events[{i}].time_s={e.time_s}: the event (ending at {e.end_s:g} s) must lie in "
                           f"the run [{t0:g}, {t1:g}] s")
            inst, var = e.variable.split(".", 1)
            if inst not in names:
                out.append(f"events[{i}].variable={e.variable!r}: no component {inst!r}; components: {sorted(names)}")
            if e.variable in driven:
                out.append(f"events[{i}].variable={e.variable!r}: the input is driven by connections[{driven[e.variable]}] "
                           f"(from {self.connections[driven[e.variable]].source!r}); allowed: an input no "
                           "connection drives, or a parameter")
            if inst in names and e.action == "set" and e.time_s <= t0:
                keys = self.components[inst].si_keys()
                if var in keys:
                    out.append(f"events[{i}] sets {e.variable!r} at the start time and components.{inst}.parameters."
                               f"{keys[var]} sets it too: give one of them")
        # two events on one variable at once, or one inside a ramp of the same variable
        for i, a in enumerate(self.events):
            for j in range(i + 1, len(self.events)):
                b = self.events[j]
                if a.variable != b.variable:
                    continue
                first, second, fi, si = (a, b, i, j) if a.time_s <= b.time_s else (b, a, j, i)
                if first.time_s == second.time_s:
                    out.append(f"events[{fi}] and events[{si}] both change {a.variable!r} at t={a.time_s:g} s: "
                               "their order would decide; give one event per variable and time")
                elif first.action == "ramp" and second.time_s < first.end_s:
                    out.append(f"events[{si}] changes {a.variable!r} at t={second.time_s:g} s, inside the ramp of "
                               f"events[{fi}] ({first.time_s:g} to {first.end_s:g} s), which sets it at every step: "
                               "start it after the ramp's end")
        for i, c in enumerate(self.connections):
            for key, end in (("from", c.source), ("to", c.target)):
                inst = end.split(".", 1)[0]
                if inst not in names:
                    out.append(f"connections[{i}].{key}={end!r}: no component {inst!r}; components: {sorted(names)}")
        for i, v in enumerate(self.outputs.variables + self.master.monitored + list(self.master.tolerances)):
            inst = v.split(".", 1)[0]
            if inst not in names or "." not in v:
                out.append(f"outputs/monitored/tolerances variable {v!r}: must be 'component.variable' of a "
                           f"component in {sorted(names)}")
        sources = {c.source for c in self.connections}
        allowed = set(self.master.monitored) or sources  # the default: a subset, narrowed against the FMUs
        if self.master.mode == "variable_no_rollback":
            allowed = allowed | sources  # the coupling defect of every connection
        for k, tol in self.master.tolerances.items():
            if k not in allowed:
                out.append(f"master.tolerances.{k!r}: not a monitored variable; allowed: {sorted(allowed)} "
                           "(master.monitored, or the default monitored connection sources if it is empty; in "
                           "variable_no_rollback mode also every connection source)")
            try:
                tol.si(k)
            except ValueError as exc:
                out.append(f"master.tolerances.{k!r}: {exc}")
        if self.master.error_estimates and self.master.mode != "variable_embedded":
            out.append(f"master.error_estimates: only for mode 'variable_embedded' (mode is {self.master.mode!r})")
        for k, v in self.master.error_estimates.items():
            for what, ref in (("key", k), ("value", v)):
                if ref.split(".", 1)[0] not in names or "." not in ref:
                    out.append(f"master.error_estimates {what} {ref!r}: must be 'component.variable' of a "
                               f"component in {sorted(names)}")
            if k not in allowed:
                out.append(f"master.error_estimates.{k!r}: not a monitored variable; allowed: {sorted(allowed)}")
        out += self._resource_problems()
        if self.campaign is not None:
            out += self.campaign.problems(self)
        return out

    def _resource_problems(self) -> list[str]:
        t0, t1 = self.scenario.start_time_s, self.scenario.stop_time_s
        out = []
        span = t1 - t0
        rows = span / self.outputs.interval_s + 1.0
        run = f"over the run scenario.start_time_s={t0!r} to stop_time_s={t1!r}"
        if rows > MAX_OUTPUT_ROWS:
            out.append(f"outputs.interval_s={self.outputs.interval_s!r} {run}: {rows:.3g} output rows; allowed at "
                       f"most {MAX_OUTPUT_ROWS:.0e} (a longer interval_s or a shorter run)")
        if self.outputs.interval_s > span * (1.0 + 1e-12):
            out.append(f"outputs.interval_s={self.outputs.interval_s!r} is longer than the run ({span:g} s, "
                       f"scenario.start_time_s={t0!r} to stop_time_s={t1!r}): only the first row would be written; "
                       f"allowed <= {span:g}")
        m = self.master
        key, h = ("fixed_step_s", m.fixed_step_s) if m.mode == "fixed" else ("h_min_s", m.h_min_s)
        steps = span / h
        if steps > MAX_MIN_SIZE_STEPS:
            out.append(f"master.{key}={h!r} {run}: up to {steps:.3g} steps; allowed at most "
                       f"{MAX_MIN_SIZE_STEPS:.0e} steps of the smallest size (a larger {key} or a shorter run)")
        return out


_TYPE_HINTS = {
    "float_type": "allowed a number (nothing is coerced: not a string, not true/false)",
    "int_type": "allowed an integer (nothing is coerced: not 0.7, not a string, not true/false)",
    "bool_type": "allowed true or false (nothing is coerced: not a string, not 0/1)",
    "string_type": "allowed a string in quotes",
    "list_type": "allowed a list [...]",
    "dict_type": "allowed a table",
    "finite_number": "allowed a finite number (not inf or nan)",
}


def _format_pydantic(err: ValidationError) -> list[str]:
    out = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"])
        val = e.get("input")
        shown = repr(val) if not isinstance(val, dict) else "{...}"
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown key (not part of the schema)"
        elif e["type"] in _TYPE_HINTS:
            msg = f"{msg}: {_TYPE_HINTS[e['type']]}"
        elif e["type"] == "value_error":
            msg = msg.removeprefix("Value error, ")
            if isinstance(val, (dict, list)):  # the message names the keys and values
                out.append(f"{loc}: {msg}" if loc else msg)
                continue
        out.append(f"{loc}: {msg} (value {shown})" if loc else f"{msg} (value {shown})")
    return out


def load_scenario(path: str | Path) -> tuple[Scenario, str]:
    """Parse and validate a scenario file; returns it and the SHA-256 of its bytes.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.toml`` file.

    Returns
    -------
    scenario : Scenario
        The validated scenario.
    sha256 : str
        Hexadecimal SHA-256 of the file's bytes.

    Raises
    ------
    ScenarioError
        With every problem found (TOML syntax, schema, cross-field), file and key named.
    """
    path = Path(path)
    if path.is_dir():
        raise ScenarioError(str(path), ["is a folder, not a scenario file (give a .toml file, or a"
                                        " shipped scenario's name: hsv-cosim scenarios)"])
    if path.suffix != ".toml":
        raise ScenarioError(str(path), [f"has the extension {path.suffix or '(none)'!r}: a scenario"
                                        " file is a .toml file (hsv-cosim scenarios lists the shipped ones)"])
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(str(path), [f"cannot read the file: {exc.strerror or exc}"]) from None
    digest = hashlib.sha256(raw).hexdigest()
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(str(path), [f"not valid TOML: {exc}"]) from None
    try:
        sc = Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(str(path), _format_pydantic(exc)) from None
    probs = sc.problems()
    if probs:
        raise ScenarioError(str(path), probs)
    return sc, digest


class VarInfo(NamedTuple):
    """What the checks need of one FMU variable (from its model description)."""

    causality: str
    type: str
    #: ``"constant"``, ``"fixed"``, ``"tunable"``, ``"discrete"``, ``"continuous"``; None: unknown
    variability: str | None = None
    #: an output that depends directly on an input (ModelStructure); None: not an output / unknown
    feedthrough: bool | None = None
    #: the declared range (``min``/``max`` attributes); None: not declared
    min: float | None = None
    max: float | None = None


def variable_table(md) -> dict[str, VarInfo]:
    """``name -> VarInfo`` of an FMU's model description (fmpy's ``read_model_description``).

    Parameters
    ----------
    md : fmpy.model_description.ModelDescription
        The model description.

    Returns
    -------
    dict of str to VarInfo
        Causality, type, variability, feed-through (outputs) and the Real bounds per variable.
    """
    has_inputs = any(v.causality == "input" for v in md.modelVariables)
    feed = {}
    for unknown in md.outputs:
        deps = unknown.dependencies
        feed[unknown.variable.name] = has_inputs if deps is None else any(d.causality == "input" for d in deps)
    def bound(x):
        return None if x is None else float(x)
    return {v.name: VarInfo(v.causality, v.type, v.variability, feed.get(v.name), bound(v.min), bound(v.max))
            for v in md.modelVariables}


def _info(t) -> VarInfo:
    return t if isinstance(t, VarInfo) else VarInfo(*t)


#: FMI type -> (does a TOML value fit, what is allowed)
def _fits(value: Any, fmi_type: str) -> tuple[bool, str]:
    if fmi_type == "Boolean":
        return isinstance(value, bool), "true or false"
    if fmi_type in ("Integer", "Enumeration"):
        return isinstance(value, int) and not isinstance(value, bool), "an integer (no decimal point)"
    if fmi_type == "Real":
        return _is_number(value), "a number"
    if fmi_type == "String":
        return isinstance(value, str), "a string in quotes"
    return False, f"nothing (type {fmi_type} is not supported)"


def _outside(value: float, info: VarInfo) -> str | None:
    """What is allowed, if ``value`` is outside the variable's declared range."""
    if (info.min is not None and value < info.min) or (info.max is not None and value > info.max):
        lo = "-inf" if info.min is None else f"{info.min:g}"
        hi = "inf" if info.max is None else f"{info.max:g}"
        return f"allowed [{lo}, {hi}] (the range the FMU declares)"
    return None


def _shown(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def check_against_fmus(sc: Scenario, variables: dict[str, dict[str, tuple]], source: str) -> None:
    """Check the scenario against the FMUs' variables: ``variables[instance][name]`` is a
    :class:`VarInfo` (:func:`variable_table`) or a ``(causality, type)`` pair (then
    variabilities and output dependencies are not checked).

    Parameters
    ----------
    sc : Scenario
        The validated scenario.
    variables : dict
        ``variables[instance][name]``: a :class:`VarInfo` or a ``(causality, type)`` pair.
    source : str
        The scenario's file name (in the messages).

    Raises
    ------
    ScenarioError
        Listing unknown variables, connections that are not Real output -> Real input or whose
        unit suffixes differ, events on variables that are neither inputs nor parameters, on a
        fixed parameter after the start, on a type they cannot set or with a value that does
        not fit it, parameters that are not parameters or whose value does not fit the FMI
        type (no coercion), outputs that cannot be recorded, monitored variables that are not
        Real outputs, tolerances of variables that are not monitored, and output sizes beyond
        :data:`MAX_OUTPUT_VALUES`.
    """
    probs = []
    tables = {inst: {k: _info(v) for k, v in t.items()} for inst, t in variables.items()}
    t0 = sc.scenario.start_time_s

    def look(where: str, ref: str, what: str | None = None) -> VarInfo | None:
        inst, var = ref.split(".", 1)
        table = tables.get(inst, {})
        if var not in table:
            close = sorted(n for n in table if n.split("_")[0] == var.split("_")[0])[:6]
            probs.append(f"{what or f'{where}={ref!r}'}: component {inst!r} has no variable {var!r}"
                         + (f" (similar: {close})" if close else ""))
            return None
        return table[var]

    for i, c in enumerate(sc.connections):
        a = look(f"connections[{i}].from", c.source)
        b = look(f"connections[{i}].to", c.target)
        if a and a.causality != "output":
            probs.append(f"connections[{i}].from={c.source!r} is a {a.causality}, allowed: an output")
        if b and b.causality != "input":
            probs.append(f"connections[{i}].to={c.target!r} is a {b.causality}, allowed: an input")
        for key, ref, v in (("from", c.source, a), ("to", c.target, b)):
            if v and v.type != "Real":
                probs.append(f"connections[{i}].{key}={ref!r} is {v.type}; allowed: a Real variable (only Real "
                             "variables are exchanged)")
        if a and b and unit_suffix(c.source) != unit_suffix(c.target):
            probs.append(f"connections[{i}]: unit mismatch {c.source!r} ({unit_suffix(c.source) or 'dimensionless'})"
                         f" -> {c.target!r} ({unit_suffix(c.target) or 'dimensionless'})")
    for i, e in enumerate(sc.events):
        v = look(f"events[{i}].variable", e.variable)
        if v is None:
            continue
        if v.causality not in ("input", "parameter"):
            probs.append(f"events[{i}].variable={e.variable!r} is a {v.causality}, allowed: an input or a parameter")
            continue
        at_start = e.action == "set" and e.time_s <= t0
        if v.causality == "parameter" and v.variability in ("fixed", "constant") and not at_start:
            probs.append(f"events[{i}].variable={e.variable!r} (action={e.action!r} at t={e.time_s:g} s) is a "
                         f"parameter with variability={v.variability!r}: FMI allows no change after "
                         "initialization; allowed: an input, a tunable parameter, or a 'set' at the start time")
        if v.type in ("Integer", "Enumeration"):
            if e.action == "ramp" or not float(e.value).is_integer() or e.unit != "si":
                probs.append(f"events[{i}].variable={e.variable!r} is an Integer: allowed action 'set' or 'step' "
                             f"with a whole value in SI, got action={e.action!r}, value={e.value!r}, unit={e.unit!r}")
        elif v.type != "Real":
            probs.append(f"events[{i}].variable={e.variable!r} is a {v.type}; allowed: a Real or Integer variable "
                         f"(set a {v.type} parameter in components.{e.variable.split('.', 1)[0]}.parameters)")
        if e.unit != "si":
            want = VALUE_UNITS[e.unit][0]
            if unit_suffix(e.variable) != want:
                probs.append(f"events[{i}]: unit={e.unit!r} converts to {want!r} but {e.variable!r} has "
                             f"{unit_suffix(e.variable) or 'no unit'}")
        if e.action in ("set", "ramp"):  # (a step's result depends on the value then)
            allowed = _outside(e.si_value(), v)
            if allowed:
                probs.append(f"events[{i}].value={e.value!r} ({e.si_value():.6g} SI) for {e.variable!r}: {allowed}")
    for name, comp in sc.components.items():
        for key, value in comp.parameters.items():
            si, factor = si_parameter_name(key) if _is_number(value) else (key, 1.0)
            v = look(f"components.{name}.parameters", f"{name}.{si}",
                     f"components.{name}.parameters.{key}" + (f" (in SI: {si})" if si != key else ""))
            if v is None:
                continue
            if v.causality != "parameter":
                probs.append(f"components.{name}.parameters.{key} is a {v.causality}, allowed: a parameter")
                continue
            ok, allowed = _fits(value, v.type)
            if factor != 1.0 and v.type != "Real":
                ok, allowed = False, f"an {v.type} parameter takes no thesis-unit key; use {si}"
            if not ok:
                probs.append(f"components.{name}.parameters.{key}={_shown(value)}: {name}.{si} is a {v.type} "
                             f"parameter; allowed {allowed}")
            elif _is_number(value):
                allowed = _outside(float(value) * factor, v)
                if allowed:
                    probs.append(f"components.{name}.parameters.{key}={_shown(value)}"
                                 + (f" ({float(value) * factor:.6g} {unit_suffix(si)[1:]})" if factor != 1.0 else "")
                                 + f": {allowed}")
    for v in sc.outputs.variables:
        info = look("outputs.variables", v)
        if info and info.type not in ("Real", "Integer", "Boolean"):
            probs.append(f"outputs.variables: {v!r} is a {info.type}; allowed: Real, Integer or Boolean variables")
    for v in sc.master.monitored:
        info = look("master.monitored", v)
        if info and (info.causality != "output" or info.type != "Real"):
            probs.append(f"master.monitored: {v!r} is a {info.type} {info.causality}; allowed: a Real output")
    for v in sc.master.tolerances:
        look("master.tolerances", v)
    for v in sc.master.error_estimates.values():
        info = look("master.error_estimates", v)
        if info and (info.causality != "output" or info.type != "Real"):
            probs.append(f"master.error_estimates: {v!r} is a {info.type} {info.causality}; allowed: a Real output")
    # the tolerances of the default monitored variables, now that the dependencies are known
    if not sc.master.monitored and sc.master.tolerances:
        sources = [c.source for c in sc.connections]
        infos = {s: tables.get(s.split(".", 1)[0], {}).get(s.split(".", 1)[1]) for s in sources}
        if all(i is not None and i.feedthrough is not None for i in infos.values()):
            allowed = set(default_monitored([(c.source, c.target) for c in sc.connections],
                                            lambda s: infos[s].feedthrough))
            if sc.master.mode == "variable_no_rollback":
                allowed |= set(sources)
            for k in sc.master.tolerances:
                if k in infos and k not in allowed:
                    probs.append(f"master.tolerances.{k!r}: not monitored by default (the default monitors "
                                 "the states no jumping signal drives, see docs/scenarios.md); monitored by default: "
                                 f"{sorted(allowed)}; name it in master.monitored to monitor it")
    n_cols = len(sc.outputs.variables) or sum(1 for t in tables.values() for i in t.values()
                                              if i.causality == "output" and i.type in ("Real", "Integer", "Boolean"))
    values = sc.output_rows() * (n_cols + 1)
    if values > MAX_OUTPUT_VALUES:
        probs.append(f"outputs: {sc.output_rows()} rows x {n_cols + 1} columns = {values:.3g} values; allowed at most "
                     f"{MAX_OUTPUT_VALUES:.0e} (fewer outputs.variables, a longer interval_s or a shorter run)")
    if probs:
        raise ScenarioError(source, probs)
