"""The ``[campaign]`` section of a scenario file: dispersions, case count, seed, pass/fail criteria.

A campaign runs the scenario many times, each *case* with the uncertain parameters drawn from
their distributions (:mod:`orchestration.campaign` runs it).  The section is validated with the
rest of the scenario (strict: an unknown key is an error; every problem is listed at once by
:class:`orchestration.scenario.ScenarioError`), cross-checked against the scenario's components
(:meth:`CampaignSpec.problems`) and, before anything runs, against the FMUs' model descriptions
(:func:`campaign_fmu_problems`).

Schema (``scenarios/thesis_mach_tracking_campaign.toml`` is a full one)::

    [campaign]
    cases = 200                 # number of cases
    seed = 20240611             # the same seed gives the same cases
    keep_failing = true         # keep the full time histories of every failing case
    keep_sample = 10            # ... and of this many cases drawn up front (kept if they pass)
    history_interval_s = 1.0    # the compact history of every case (percentile bands)
    noise_seeds = true          # a sensor component's noise_seed per case (seed, case index)

    [[campaign.dispersions]]
    parameter = "plant.lift_multiplier"   # component.parameter (a Real parameter of its FMU)
    distribution = "truncated_normal"     # "normal" (mean, std), "uniform" (low, high),
    mean = 1.0                            # "truncated_normal" (mean, std, low, high)
    std = 0.05
    low = 0.85
    high = 1.15
    apply = "set"   # the value is the sample ("set"), base + sample ("add"), base * sample ("scale")

    [[campaign.criteria]]
    kind = "band"               # |y - target| <= tolerance for every output time in the window
    name = "mach_tracking"
    variable = "plant.mach"
    reference = "controller.mach_ref"     # or target = 10.5 (a constant)
    tolerance = 0.01
    from_time_s = 1500.0
    to_time_s = 1800.0                    # default: the stop time

    [[campaign.criteria]]
    kind = "max_duration"       # the condition holds for at most max_s contiguous seconds
    name = "phi_saturation"
    variable = "actuator.fuel_air_ratio"
    op = ">="                   # ">=", "<=", ">", "<" with value; "true"/"false" for a Boolean
    value = 1.0999
    max_s = 1500.0

    [[campaign.criteria]]
    kind = "completed"          # the run reached its stop time (envelope kept, no Discard)
    name = "completed"

Units: a dispersed parameter named in the thesis's units (``plant.init_altitude_ft``,
``..._deg``) has its ``mean``/``std``/``low``/``high`` in that unit; they are converted to SI
with the name (``plant.init_altitude_m``), as component parameters are.  With
``apply = "scale"`` the sample is a factor (no unit).  A criterion's numbers (``target``,
``tolerance``, ``value``) are in the variable's SI unit, or in ``unit = "deg"``, ``"deg/s"``,
``"ft"``, ``"ft/s"`` (as event values are).  A dispersion on a parameter the base scenario also
sets replaces that setting (``apply = "set"``) or starts from it (``"add"``, ``"scale"``, which
need the base value in the scenario).

Criteria are evaluated on the recorded output grid (``[outputs] interval_s``); see
:mod:`orchestration.campaign` for the exact rules (coverage of a band's window, how a duration
is measured).
"""
from __future__ import annotations

import math
from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .scenario_units import VALUE_UNITS, si_parameter_name, unit_suffix

_REF = r"^[A-Za-z_]\w*\.\w+$"
_NAME = r"^[A-Za-z_]\w*$"
#: the noise-seed parameter of the sensor FMU, set per case when ``noise_seeds`` is on
NOISE_SEED_PARAMETER = "noise_seed"
SENSOR_FMU = "sensor"


def _finite(name: str, v: float | None) -> None:
    if v is not None and not math.isfinite(v):
        raise ValueError(f"{name}={v} must be finite")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Dispersion(_Strict):
    """One dispersed parameter and its distribution (numbers in the unit of the name)."""

    parameter: str = Field(pattern=_REF, description="component.parameter")
    distribution: Literal["normal", "uniform", "truncated_normal"]
    mean: float | None = None
    std: float | None = None
    low: float | None = None
    high: float | None = None
    apply: Literal["set", "add", "scale"] = "set"

    @model_validator(mode="after")
    def _shape(self):
        for k in ("mean", "std", "low", "high"):
            _finite(k, getattr(self, k))
        need = {"normal": ("mean", "std"), "uniform": ("low", "high"),
                "truncated_normal": ("mean", "std", "low", "high")}[self.distribution]
        missing = [k for k in need if getattr(self, k) is None]
        extra = [k for k in ("mean", "std", "low", "high") if k not in need and getattr(self, k) is not None]
        probs = []
        if missing:
            probs.append(f"distribution={self.distribution!r} needs {', '.join(need)}; missing {', '.join(missing)}")
        if extra:
            probs.append(f"distribution={self.distribution!r} takes {', '.join(need)}, not {', '.join(extra)}")
        if self.std is not None and not self.std > 0.0:
            probs.append(f"std={self.std}: allowed std > 0")
        if self.low is not None and self.high is not None and not self.low < self.high:
            probs.append(f"low={self.low}, high={self.high}: allowed low < high")
        if (self.distribution == "truncated_normal" and not missing and self.low < self.high
                and not self.low <= self.mean <= self.high):
            probs.append(f"mean={self.mean}: a truncated normal needs low <= mean <= high "
                         f"([{self.low}, {self.high}])")
        if probs:
            raise ValueError("; ".join(probs))
        return self

    @property
    def component(self) -> str:
        return self.parameter.split(".", 1)[0]

    def si_parameter(self) -> tuple[str, float]:
        """(the SI name of the parameter, the factor from the name's unit to SI).

        ``init_altitude_ft`` -> (``init_altitude_m``, 0.3048); the rule of
        :meth:`orchestration.scenario.Component.si_parameters`."""
        return si_parameter_name(self.parameter.split(".", 1)[1])

    @property
    def si_reference(self) -> str:
        """``component.<SI parameter name>``, the name of the case values."""
        return f"{self.component}.{self.si_parameter()[0]}"

    def support_si(self) -> tuple[float, float] | None:
        """The bounds of a uniform or truncated distribution in SI (of the sample, before
        ``apply``); None for a normal one."""
        if self.low is None:
            return None
        f = 1.0 if self.apply == "scale" else self.si_parameter()[1]
        return self.low * f, self.high * f


class _Criterion(_Strict):
    name: str = Field(pattern=_NAME, description="identifier; the columns pass.<name>, margin.<name>")

    def variables(self) -> list[str]:
        return []


class _UnitMixin:
    def factor(self) -> float:
        if self.unit == "si":
            return 1.0
        return VALUE_UNITS[self.unit][1]

    def unit_suffix(self) -> str | None:
        """The SI suffix the variable must carry for ``unit`` (None: any)."""
        if self.unit == "si":
            return None
        return VALUE_UNITS[self.unit][0]


class BandCriterion(_UnitMixin, _Criterion):
    """|variable - target| <= tolerance at every output time of [from_time_s, to_time_s]."""

    kind: Literal["band"]
    variable: str = Field(pattern=_REF)
    target: float | None = None
    reference: str | None = Field(default=None, pattern=_REF)
    tolerance: float = Field(gt=0.0)
    unit: Literal["si", "deg", "deg/s", "ft", "ft/s"] = "si"
    from_time_s: float = 0.0
    to_time_s: float | None = None

    @model_validator(mode="after")
    def _one_target(self):
        _finite("target", self.target)
        _finite("tolerance", self.tolerance)
        if (self.target is None) == (self.reference is None):
            raise ValueError("give exactly one of target (a value) or reference (a variable "
                             f"'component.variable'); got target={self.target!r}, reference={self.reference!r}")
        if self.to_time_s is not None and not self.to_time_s > self.from_time_s:
            raise ValueError(f"to_time_s={self.to_time_s} must be after from_time_s={self.from_time_s}")
        return self

    def variables(self) -> list[str]:
        return [self.variable] + ([self.reference] if self.reference else [])

    def tolerance_si(self) -> float:
        return self.tolerance * self.factor()

    def target_si(self) -> float | None:
        return None if self.target is None else self.target * self.factor()


class CompletedCriterion(_Criterion):
    """The run reached its stop time (no Discard, no error)."""

    kind: Literal["completed"]


class MaxDurationCriterion(_UnitMixin, _Criterion):
    """``variable op value`` (or a Boolean ``true``/``false``) holds for at most ``max_s``
    contiguous seconds."""

    kind: Literal["max_duration"]
    variable: str = Field(pattern=_REF)
    op: Literal[">=", "<=", ">", "<", "true", "false"]
    value: float | None = None
    unit: Literal["si", "deg", "deg/s", "ft", "ft/s"] = "si"
    max_s: float = Field(ge=0.0)

    @model_validator(mode="after")
    def _value(self):
        _finite("value", self.value)
        _finite("max_s", self.max_s)
        if self.op in ("true", "false") and self.value is not None:
            raise ValueError(f"op={self.op!r} tests a Boolean and takes no value (got value={self.value})")
        if self.op not in ("true", "false") and self.value is None:
            raise ValueError(f"op={self.op!r} needs a value")
        if self.op in ("true", "false") and self.unit != "si":
            raise ValueError(f"op={self.op!r} tests a Boolean: unit={self.unit!r} is not allowed")
        return self

    def variables(self) -> list[str]:
        return [self.variable]

    def value_si(self) -> float | None:
        return None if self.value is None else self.value * self.factor()


Criterion = Annotated[Union[BandCriterion, CompletedCriterion, MaxDurationCriterion], Field(discriminator="kind")]


class CampaignSpec(_Strict):
    """The ``[campaign]`` section (see the module docstring)."""

    cases: int = Field(gt=0, le=1_000_000)
    seed: int = Field(ge=0, lt=2**63)
    dispersions: list[Dispersion] = Field(min_length=1)
    criteria: list[Criterion] = Field(min_length=1)
    keep_failing: bool = True
    keep_sample: int = Field(default=10, ge=0)
    history_interval_s: float = Field(default=1.0, gt=0.0)
    history_variables: list[str] = Field(default_factory=list, description="component.variable; "
                                         "empty: M, gamma, alpha, delta_e, phi of the vehicle loop")
    noise_seeds: bool = True
    max_cases_per_worker: int = Field(default=50, gt=0, description="a local worker process is "
                                      "replaced after this many cases (bounds memory growth)")

    def problems(self, sc) -> list[str]:
        """Problems that need the scenario but no FMU: components, duplicates, windows.

        Parameters
        ----------
        sc : Scenario
            The scenario the campaign belongs to.

        Returns
        -------
        list of str
            The problems, one message each; empty if none.
        """
        out = []
        names = set(sc.components)
        t0, t1 = sc.scenario.start_time_s, sc.scenario.stop_time_s
        seen: dict[str, int] = {}
        for i, d in enumerate(self.dispersions):
            where = f"campaign.dispersions[{i}].parameter={d.parameter!r}"
            if d.component not in names:
                out.append(f"{where}: no component {d.component!r}; components: {sorted(names)}")
                continue
            si = d.si_reference
            if si in seen:
                out.append(f"{where}: the same parameter ({si}) as campaign.dispersions[{seen[si]}]")
            seen[si] = i
            comp = sc.components[d.component]
            if d.apply != "set":
                base = comp.si_parameters().get(si.split(".", 1)[1])
                if base is None or isinstance(base, (bool, str)):
                    out.append(f"{where}: apply={d.apply!r} needs the base value of {si} in "
                               f"components.{d.component}.parameters (a number), found {base!r}")
            if (self.noise_seeds and comp.fmu == SENSOR_FMU
                    and si.split(".", 1)[1] == NOISE_SEED_PARAMETER):
                out.append(f"{where}: noise_seeds = true sets {si} per case; set noise_seeds = false to "
                           "disperse it yourself")
        crit_names: dict[str, int] = {}
        for i, c in enumerate(self.criteria):
            if c.name in crit_names:
                out.append(f"campaign.criteria[{i}].name={c.name!r}: used by campaign.criteria[{crit_names[c.name]}] too")
            crit_names[c.name] = i
            for v in c.variables():
                inst = v.split(".", 1)[0]
                if inst not in names:
                    out.append(f"campaign.criteria[{i}] ({c.name}): variable {v!r}: no component {inst!r}; "
                               f"components: {sorted(names)}")
            if isinstance(c, BandCriterion):
                end = c.to_time_s if c.to_time_s is not None else t1
                if not (t0 <= c.from_time_s < t1) or not (t0 < end <= t1):
                    out.append(f"campaign.criteria[{i}] ({c.name}): the window [{c.from_time_s:g}, {end:g}] s must "
                               f"lie in the run [{t0:g}, {t1:g}] s")
        for v in self.history_variables:
            inst = v.split(".", 1)[0]
            if "." not in v or inst not in names:
                out.append(f"campaign.history_variables: {v!r} must be 'component.variable' of a component in "
                           f"{sorted(names)}")
        return out


def campaign_fmu_problems(sc, variables: dict[str, dict[str, tuple[str, str]]],
                          ranges: dict[str, dict[str, tuple[float | None, float | None]]] | None = None) -> list[str]:
    """The campaign checked against the FMUs' variables: ``variables[instance][name] =
    (causality, type)``; ``ranges[instance][name] = (min, max)`` of Real variables (optional).

    A dispersed parameter must be a Real parameter (and a bounded distribution inside its
    declared range); a criterion's variables must be recordable (an output or an input) of the
    right type and unit; a sensor component must have the Integer ``noise_seed`` when
    ``noise_seeds`` is on.

    Parameters
    ----------
    sc : Scenario
        The validated scenario (nothing to check without a campaign).
    variables : dict
        ``variables[instance][name] = (causality, type)``.
    ranges : dict, optional
        ``ranges[instance][name] = (min, max)`` of Real variables (None: unbounded).

    Returns
    -------
    list of str
        The problems, one message each; empty if none.
    """
    camp: CampaignSpec = sc.campaign
    out: list[str] = []
    if camp is None:
        return out
    ranges = ranges or {}

    def look(ref: str):
        inst, var = ref.split(".", 1)
        table = variables.get(inst, {})
        if var not in table:
            close = sorted(n for n in table if n.split("_")[0] == var.split("_")[0])[:6]
            return None, f"component {inst!r} has no variable {var!r}" + (f" (similar: {close})" if close else "")
        return table[var], ""

    for i, d in enumerate(camp.dispersions):
        where = f"campaign.dispersions[{i}].parameter={d.parameter!r}"
        if d.component not in variables:
            continue
        v, why = look(d.si_reference)
        if v is None:
            out.append(f"{where}: {why}")
            continue
        if v[0] != "parameter":
            out.append(f"{where} is a {v[0]}, allowed: a parameter")
        elif v[1] != "Real":
            out.append(f"{where} is an {v[1]} parameter, allowed: a Real parameter")
        sup = d.support_si()
        lo, hi = ranges.get(d.component, {}).get(d.si_parameter()[0], (None, None))
        if sup is not None and d.apply == "set" and ((lo is not None and sup[0] < lo) or (hi is not None and sup[1] > hi)):
            out.append(f"{where}: the distribution's support [{sup[0]:.6g}, {sup[1]:.6g}] (SI) leaves the "
                       f"FMU's declared range [{lo}, {hi}]")
    for i, c in enumerate(camp.criteria):
        for ref in c.variables():
            if ref.split(".", 1)[0] not in variables:
                continue
            v, why = look(ref)
            where = f"campaign.criteria[{i}] ({c.name}): {ref!r}"
            if v is None:
                out.append(f"{where}: {why}")
                continue
            if v[0] not in ("output", "input"):
                out.append(f"{where} is a {v[0]}, allowed: an output or an input (recorded every output time)")
            want_bool = isinstance(c, MaxDurationCriterion) and c.op in ("true", "false")
            if want_bool and v[1] != "Boolean":
                out.append(f"{where} is {v[1]}: op={c.op!r} needs a Boolean")
            if not want_bool and v[1] not in ("Real", "Integer"):
                out.append(f"{where} is {v[1]}: allowed a Real or Integer variable"
                           + (" (use op = 'true' or 'false' for a Boolean)" if isinstance(c, MaxDurationCriterion) else ""))
            want = c.unit_suffix() if hasattr(c, "unit_suffix") else None
            if want is not None and unit_suffix(ref) != want:
                out.append(f"{where}: unit={c.unit!r} converts to {want!r} but the variable has "
                           f"{unit_suffix(ref) or 'no unit'}")
    for v in camp.history_variables:
        if v.split(".", 1)[0] in variables:
            t, why = look(v)
            if t is None:
                out.append(f"campaign.history_variables: {v!r}: {why}")
    if camp.noise_seeds:
        for name, comp in sc.components.items():
            if comp.fmu == SENSOR_FMU and name in variables:
                t = variables[name].get(NOISE_SEED_PARAMETER)
                if t is None or t[0] != "parameter" or t[1] != "Integer":
                    out.append(f"campaign.noise_seeds = true: component {name!r} (fmu='sensor') needs an Integer "
                               f"parameter {NOISE_SEED_PARAMETER!r}, found {t}")
    return out
