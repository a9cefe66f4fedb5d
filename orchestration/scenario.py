"""Scenario files: a strict, unit-explicit TOML schema, validated before anything runs.

A scenario names the components (which FMU, its parameters), the connections, the events, the
master settings, the outputs and the plots.  Keys carry their units (``stop_time_s``,
``init_altitude_m``); the thesis's units are accepted where the key says so and converted on
load: a parameter ``<name>_ft`` sets ``<name>_m`` (also ``_ft_s`` -> ``_m_s``), ``<name>_deg``
sets ``<name>_rad`` (``_deg_s`` -> ``_rad_s``); an event's ``value`` may carry ``unit = "deg"``,
``"ft"`` or ``"ft/s"``.

Validation collects every problem and raises one :class:`ScenarioError` that lists them with
the file, the key, the value and what is allowed: unknown keys, wrong types, values out of
range, events outside the run, and -- against the FMUs' model descriptions
(:func:`check_against_fmus`) -- unknown variables, connections that are not output -> input,
connections whose unit suffixes differ, events on variables that are not inputs or parameters.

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
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from hsv_components.units import DEG, FT

from .campaign_schema import CampaignSpec  # (it imports this module only inside functions)

BUILTIN_FMUS = ("plant", "cdm_plant", "actuator", "imc_controller", "lqr_controller",
                "zero_dynamics_controller", "sensor")
_UNIT_KEY_SUFFIXES = (("_ft_s", "_m_s", FT), ("_ft", "_m", FT), ("_deg_s2", "_rad_s2", DEG),
                      ("_deg_s", "_rad_s", DEG), ("_deg", "_rad", DEG))
_VALUE_UNITS = {"deg": ("_rad", DEG), "deg/s": ("_rad_s", DEG), "ft": ("_m", FT), "ft/s": ("_m_s", FT)}
#: SI unit suffixes recognized in variable names (longest first); used to match connections
UNIT_SUFFIXES = ("_rad_s2", "_rad_s", "_rad", "_m_s2", "_m_s", "_m2_m", "_m", "_N_m_m", "_N_m", "_Pa", "_K",
                 "_kg_s_m", "_kg_m", "_kg", "_s")


def si_parameter_name(name: str) -> tuple[str, float]:
    """(the SI name a parameter key stands for, the factor from its unit to SI):
    ``init_altitude_ft`` -> (``init_altitude_m``, 0.3048); a name without a thesis-unit
    suffix -> (itself, 1.0)."""
    for suf, si, factor in _UNIT_KEY_SUFFIXES:
        if name.endswith(suf):
            return name[: -len(suf)] + si, factor
    return name, 1.0


class ScenarioError(ValueError):
    """Every problem of a scenario file, one per line."""

    def __init__(self, source: str, problems: list[str]):
        self.source = source
        self.problems = problems
        super().__init__(f"{source}: {len(problems)} problem(s):\n" + "\n".join(f"  - {p}" for p in problems))


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ScenarioInfo(_Strict):
    name: str = Field(min_length=1)
    description: str = ""
    start_time_s: float = 0.0
    stop_time_s: float = Field(gt=0.0)

    @model_validator(mode="after")
    def _times(self):
        if not (math.isfinite(self.start_time_s) and math.isfinite(self.stop_time_s)
                and self.stop_time_s > self.start_time_s):
            raise ValueError(f"stop_time_s={self.stop_time_s} must be finite and after "
                             f"start_time_s={self.start_time_s}")
        return self


class Component(_Strict):
    fmu: str = Field(min_length=1, description="a built-in FMU name or a path to an .fmu file")
    parameters: dict[str, float | int | bool | str] = Field(default_factory=dict)

    @field_validator("fmu")
    @classmethod
    def _fmu(cls, v: str) -> str:
        if v not in BUILTIN_FMUS and not v.endswith(".fmu"):
            raise ValueError(f"fmu={v!r}: allowed a built-in name {list(BUILTIN_FMUS)} or a path ending in .fmu")
        return v

    def si_parameters(self) -> dict[str, Any]:
        """Parameters with thesis-unit keys converted to SI (``_ft`` -> ``_m`` ...)."""
        out: dict[str, Any] = {}
        for k, v in self.parameters.items():
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                k, factor = si_parameter_name(k)
                v = float(v) * factor if factor != 1.0 else v
            out[k] = v
        return out


class ConnectionSpec(_Strict):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)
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
        if not math.isfinite(self.value):
            raise ValueError(f"value={self.value} must be finite")
        return self

    def si_value(self) -> float:
        if self.unit == "si":
            return self.value
        suffix, factor = _VALUE_UNITS[self.unit]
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
        for k in ("rtol", "atol", *_ATOL_UNITS):
            v = getattr(self, k)
            if v is not None and not math.isfinite(v):
                raise ValueError(f"{k}={v}: must be finite")
        return self

    def si(self, variable: str) -> tuple[float | None, float | None]:
        """(rtol, atol in SI) for ``variable``; raises ValueError on a unit that does not fit."""
        for k, (suffix, factor) in _ATOL_UNITS.items():
            v = getattr(self, k)
            if v is not None:
                if unit_suffix(variable) != suffix:
                    raise ValueError(f"{k} converts to {suffix!r} but {variable!r} has "
                                     f"{unit_suffix(variable) or 'no unit'}; use atol (SI)")
                return self.rtol, v * factor
        return self.rtol, self.atol


class MasterSettings(_Strict):
    mode: Literal["fixed", "variable", "variable_no_rollback"] = "variable"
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
    monitored: list[str] = Field(default_factory=list)
    #: per-variable tolerances of monitored variables, e.g.
    #: ``[master.tolerances] "plant.alpha_rad" = { rtol = 1e-5, atol_deg = 1e-4 }``
    tolerances: dict[str, VariableTolerance] = Field(default_factory=dict)

    def si_tolerances(self) -> dict[str, tuple[float | None, float | None]]:
        return {k: v.si(k) for k, v in self.tolerances.items()}

    @model_validator(mode="after")
    def _steps(self):
        if not (self.h_min_s <= self.h_initial_s <= self.h_max_s):
            raise ValueError(f"need h_min_s <= h_initial_s <= h_max_s, got {self.h_min_s}, "
                             f"{self.h_initial_s}, {self.h_max_s}")
        if self.rtol == 0.0 and self.atol == 0.0:
            raise ValueError("rtol and atol cannot both be 0")
        return self


class Outputs(_Strict):
    interval_s: float = Field(default=0.1, gt=0.0)
    variables: list[str] = Field(default_factory=list, description="instance.variable; empty: every output")
    file: str = Field(default="results", pattern=r"^[\w.-]+$")
    formats: list[Literal["csv", "npz"]] = Field(default_factory=lambda: ["csv", "npz"])


class Plots(_Strict):
    figures: list[Literal["time_histories", "first_5s", "gamma_after_commands"]] = Field(
        default_factory=lambda: ["time_histories", "first_5s", "gamma_after_commands"])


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

    def problems(self) -> list[str]:
        """Cross-field problems that need no FMU: events in the run, known instances."""
        out = []
        t0, t1 = self.scenario.start_time_s, self.scenario.stop_time_s
        names = set(self.components)
        for i, e in enumerate(self.events):
            end = e.time_s + (e.duration_s or 0.0)
            if not (t0 <= e.time_s <= t1) or end > t1:
                out.append(f"events[{i}].time_s={e.time_s}: the event (ending at {end:g} s) must lie in "
                           f"the run [{t0:g}, {t1:g}] s")
            inst = e.variable.split(".", 1)[0]
            if inst not in names:
                out.append(f"events[{i}].variable={e.variable!r}: no component {inst!r}; components: {sorted(names)}")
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
        allowed = set(self.master.monitored) or sources
        if self.master.mode == "variable_no_rollback":
            allowed = allowed | sources  # the coupling defect of every connection
        for k, tol in self.master.tolerances.items():
            if k not in allowed:
                out.append(f"master.tolerances.{k!r}: not a monitored variable; allowed: {sorted(allowed)} "
                           "(master.monitored, or every connection source if it is empty; in "
                           "variable_no_rollback mode also every connection source)")
            try:
                tol.si(k)
            except ValueError as exc:
                out.append(f"master.tolerances.{k!r}: {exc}")
        if self.campaign is not None:
            out += self.campaign.problems(self)
        return out


def _format_pydantic(err: ValidationError) -> list[str]:
    out = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"])
        val = e.get("input")
        shown = repr(val) if not isinstance(val, dict) else "{...}"
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown key (not part of the schema)"
        out.append(f"{loc}: {msg} (value {shown})")
    return out


def load_scenario(path: str | Path) -> tuple[Scenario, str]:
    """Parse and validate a scenario file; returns it and the SHA-256 of its bytes.

    Raises
    ------
    ScenarioError
        With every problem found (TOML syntax, schema, cross-field), file and key named.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(str(path), [f"cannot read the file: {exc}"]) from None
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


def unit_suffix(name: str) -> str:
    """The SI unit suffix of a variable name ('' for a dimensionless one)."""
    for s in UNIT_SUFFIXES:
        if name.endswith(s):
            return s
    return ""


def check_against_fmus(sc: Scenario, variables: dict[str, dict[str, tuple[str, str]]], source: str) -> None:
    """Check the scenario against the FMUs' variables: ``variables[instance][name] = (causality, type)``.

    Raises
    ------
    ScenarioError
        Listing unknown variables, connections that are not output -> input or whose unit suffixes
        differ, events on variables that are neither inputs nor tunable parameters, unknown parameters.
    """
    probs = []

    def look(where: str, ref: str):
        inst, var = ref.split(".", 1)
        table = variables.get(inst, {})
        if var not in table:
            close = sorted(n for n in table if n.split("_")[0] == var.split("_")[0])[:6]
            probs.append(f"{where}={ref!r}: component {inst!r} has no variable {var!r}"
                         + (f" (similar: {close})" if close else ""))
            return None
        return table[var]

    for i, c in enumerate(sc.connections):
        a = look(f"connections[{i}].from", c.source)
        b = look(f"connections[{i}].to", c.target)
        if a and a[0] != "output":
            probs.append(f"connections[{i}].from={c.source!r} is a {a[0]}, allowed: an output")
        if b and b[0] != "input":
            probs.append(f"connections[{i}].to={c.target!r} is a {b[0]}, allowed: an input")
        if a and b and unit_suffix(c.source) != unit_suffix(c.target):
            probs.append(f"connections[{i}]: unit mismatch {c.source!r} ({unit_suffix(c.source) or 'dimensionless'})"
                         f" -> {c.target!r} ({unit_suffix(c.target) or 'dimensionless'})")
    for i, e in enumerate(sc.events):
        v = look(f"events[{i}].variable", e.variable)
        if v and v[0] not in ("input", "parameter"):
            probs.append(f"events[{i}].variable={e.variable!r} is a {v[0]}, allowed: an input or a parameter")
        if v and e.unit != "si":
            want = _VALUE_UNITS[e.unit][0]
            if unit_suffix(e.variable) != want:
                probs.append(f"events[{i}]: unit={e.unit!r} converts to {want!r} but {e.variable!r} has "
                             f"{unit_suffix(e.variable) or 'no unit'}")
    for name, comp in sc.components.items():
        for k in comp.si_parameters():
            v = look(f"components.{name}.parameters", f"{name}.{k}")
            if v and v[0] != "parameter":
                probs.append(f"components.{name}.parameters.{k} is a {v[0]}, allowed: a parameter")
    for v in sc.outputs.variables + sc.master.monitored + list(sc.master.tolerances):
        look("outputs/monitored/tolerances", v)
    if probs:
        raise ScenarioError(source, probs)
