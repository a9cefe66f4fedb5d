"""Export a scenario as an SSP 1.0 archive for independent co-simulation tools (libcosim, ecos).

:func:`export_ssp` writes ``<name>.ssp``, a zip with

* ``SystemStructure.ssd`` (SSP 1.0 namespaces ``ssd``/``ssc``/``ssv``, plus ``osp`` declared on
  the root element): one ``ssd:Component`` per scenario component, ``source`` =
  ``resources/<file>.fmu``, with an ``ssd:Connector`` for every connected variable and every
  bound one (``kind`` = the FMI causality, the FMI type as ``ssc:Real``/``ssc:Integer``/...);
  per component an ``ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues`` holding
  an **inline** ``ssv:ParameterSet`` named :data:`PARAMETER_SET_NAME` (the scenario's parameters
  in SI, the scenario's start-time ``set``/``step`` events on inputs and parameters as start
  values, and the initial links below); the ``ssd:Connections``; an ``ssd:DefaultExperiment``
  (the scenario's start and stop time) with the Open Simulation Platform annotation
  ``osp:Algorithm/osp:FixedStepAlgorithm baseStepSize=...``; and an ``ssd:Annotations`` entry of
  type :data:`ANNOTATION_TYPE` that records what the export computed or left out;
* ``resources/*.fmu``: the FMUs (the built-in ones built by ``fmus/build.py``, cached).

What SSP cannot say, and what the export does instead:

* **Initial links** (:data:`orchestration.composition.DEFAULT_INITIAL_LINKS`: the plant's
  ``trim_elevator_rad``/``trim_fuel_air_ratio`` outputs -> the actuator's
  ``init_elevator_rad``/``init_fuel_air_ratio`` parameters, so a run starts on the trim).  An
  SSP connection joins an output to an input during the run; it cannot feed an output computed
  at initialization into a parameter.  The export computes the plant's trim in Python
  (``hsv_components.operating_points.trim.trim`` for the truth-model plant, ``hsv_components.design_model.cdm.trim_cdm`` for
  the CDM plant, at the plant's ``init_mach``/``init_altitude_m``/``init_flight_path_angle_rad``
  with its ``vehicle_parameters_json``/``flexible``, exactly as the plant FMU does) and writes
  the values into the actuator's parameter set (``description`` says where they come from).
  With ``init_mode = 1`` the plant's "trim" is its input at initialization: the start value of
  ``elevator_rad``/``fuel_air_ratio`` (or a start-time event on it).  A link whose target the
  scenario sets explicitly is not applied (as in :func:`orchestration.composition.initialize`).
* **Events after the start time**, and ``ramp`` events, have no SSP form: they are left out and
  listed in the annotation (:attr:`SspContent.dropped_events`; ``hsv-cosim export-ssp`` prints
  them).
* **The master settings** (variable step, error control, Gauss--Seidel) have no SSP form
  either: the OSP annotation asks for libcosim's fixed-step algorithm, which steps every FMU
  over the same step with the inputs of the start of the step and exchanges after all have
  stepped (Jacobi).  The project's master gives the same numbers with ``mode = "fixed"``,
  ``exchange = "jacobi"`` (``tests/fmus/test_libcosim.py``).
* **Outputs and plots** are the importer's business.

libcosim reads the inline parameter set of each component (``ssd:ParameterValues``) and applies
the first one by default; ``ecos simulate`` applies it with ``--parameterSet scenario``.  The
element prefixes ``ssd:``/``ssc:``/``ssv:``/``osp:`` are fixed (libcosim matches the prefixed
names literally), and ``xmlns:osp`` must be on the root element (declared on ``osp:Algorithm``
libcosim fails with ``Unknown algorithm: <xmlattr>``).
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fmpy import read_model_description

from fmus.hsv_fmu_support.plant import vehicle_parameters
from hsv_components.design_model.cdm import trim_cdm
from hsv_components.design_model.cdm_fit import fitted_cdm_model
from hsv_components.physics.params import DISPERSION_MULTIPLIERS
from hsv_components.operating_points.trim import trim
from hsv_components.physics.truth_model import TruthModel

from .composition import DEFAULT_INITIAL_LINKS, fmu_paths
from .scenario import Scenario, ScenarioError, check_against_fmus, load_scenario, variable_table

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
HSV_NS = "urn:hsv-cosim:ssp-export"
#: the name of every component's inline parameter set (``ecos simulate --parameterSet scenario``)
PARAMETER_SET_NAME = "scenario"
#: type of the annotation that records the export's notes
ANNOTATION_TYPE = "org.hsv-cosim.ssp-export"
SSD_NAME = "SystemStructure.ssd"
_TICK_S = 1e-9  # libcosim's time resolution (and the project master's)

_PREFIXES = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS, "osp": OSP_NS, "hsv": HSV_NS}
_KINDS = {"input": "input", "output": "output", "parameter": "parameter",
          "calculatedParameter": "calculatedParameter"}
_TYPES = ("Real", "Integer", "Boolean", "String")


def _q(prefix: str, tag: str) -> str:
    return f"{{{_PREFIXES[prefix]}}}{tag}"


@dataclass(frozen=True)
class InitialLinkValue:
    """An initial link computed by the export: ``target.parameter = value`` (from ``source``)."""

    source: str  # "plant.trim_elevator_rad"
    target: str  # "actuator.init_elevator_rad"
    value: float
    how: str  # how the value was computed


@dataclass
class SspContent:
    """What :func:`export_ssp` writes (also for inspection and tests)."""

    ssd: str  # the SystemStructure.ssd text
    resources: dict[str, Path]  # archive member name -> FMU file
    parameters: dict[str, dict[str, Any]]  # component -> {variable: value} of the parameter set
    initial_links: list[InitialLinkValue] = field(default_factory=list)
    dropped_events: list[str] = field(default_factory=list)


# ---------------------------------------------------------------------------------------
def _fmus(sc: Scenario, source: str, fmu_dir: Path | None) -> dict[str, Path]:
    """component name -> FMU file (built-in FMUs built or taken from the cache)."""
    built = fmu_paths(sc, fmu_dir)
    base = Path(source).resolve().parent
    out: dict[str, Path] = {}
    problems = []
    for name, comp in sc.components.items():
        p = built.get(comp.fmu)
        if p is None:
            p = Path(comp.fmu)
            if not p.is_absolute() and not p.exists():
                p = base / p
        if not Path(p).is_file():
            problems.append(f"components.{name}.fmu={comp.fmu!r}: no such file")
        out[name] = Path(p)
    if problems:
        raise ScenarioError(source, problems)
    return out


def _check_step(step_size_s: float) -> int:
    if not (isinstance(step_size_s, (int, float)) and math.isfinite(step_size_s) and step_size_s > 0):
        raise ValueError(f"step_size_s={step_size_s!r}: must be a finite number > 0")
    ticks = int(round(step_size_s / _TICK_S))
    if ticks < 1 or not math.isclose(ticks * _TICK_S, step_size_s, rel_tol=1e-12):
        raise ValueError(f"step_size_s={step_size_s!r}: must be a whole number of nanoseconds"
                         " (libcosim's time resolution)")
    return ticks


def _fmt(value: Any, type_name: str, where: str) -> str:
    if type_name == "Real":
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(f"{where}={value!r}: an SSP Real value must be finite")
        return repr(v)
    if type_name == "Integer":
        if isinstance(value, bool) or int(value) != value:
            raise ValueError(f"{where}={value!r}: the variable is an Integer")
        return str(int(value))
    if type_name == "Boolean":
        if not isinstance(value, (bool, int)) or value not in (0, 1, True, False):
            raise ValueError(f"{where}={value!r}: the variable is a Boolean")
        return "true" if value else "false"
    return str(value)


def _start_value(md_var) -> Any:
    """The start value of a model-description variable as a Python value (None if none)."""
    s = md_var.start
    if s is None:
        return None
    if md_var.type == "Real":
        return float(s)
    if md_var.type == "Integer":
        return int(s)
    if md_var.type == "Boolean":
        return s in (True, "true", "1", 1)
    return s


def _plant_trim(kind: str, values: dict[str, Any]) -> tuple[float, float, str]:
    """(trim elevator, trim fuel-to-air ratio, how) of a plant with these parameter values."""
    mode = int(values["init_mode"])
    if mode == 1:
        de, phi = float(values["elevator_rad"]), float(values["fuel_air_ratio"])
        return de, phi, ("init_mode=1: the plant's trim outputs are its inputs at initialization"
                         " (their start values)")
    if mode != 0:
        raise ValueError(f"plant init_mode={mode!r}: allowed 0 (trim) or 1 (explicit state)")
    params = vehicle_parameters(values["vehicle_parameters_json"], bool(values["flexible"]),
                                {n: float(values[n]) for n in DISPERSION_MULTIPLIERS if n in values})
    mach, h, gamma = (float(values["init_mach"]), float(values["init_altitude_m"]),
                      float(values["init_flight_path_angle_rad"]))
    cond = f"init_mach={mach!r}, init_altitude_m={h!r}, init_flight_path_angle_rad={gamma!r}"
    if kind == "plant":
        tr = trim(TruthModel(params), mach=mach, altitude_m=h, gamma_rad=gamma)
        u = tr.input
        how = f"hsv_components.operating_points.trim.trim of the truth model at {cond}"
    else:
        model = fitted_cdm_model(params)
        tr = trim_cdm(model, mach * model.atmosphere_state(h)[3], h, gamma)
        u = tr.u
        how = f"hsv_components.design_model.cdm.trim_cdm of the fitted CDM at {cond}"
    return float(u[0]), float(u[1]), how


def ssp_content(scenario_path: str | Path, fmu_dir: str | Path | None = None,
                step_size_s: float = 0.01) -> SspContent:
    """Everything :func:`export_ssp` writes, without writing it (see the module docstring).

    Parameters
    ----------
    scenario_path : str or pathlib.Path
        The scenario file.
    fmu_dir : str or pathlib.Path, optional
        Folder of the FMUs (default: the project's, built when needed).
    step_size_s : float, optional
        The fixed step of the exported algorithm [s], a whole number of nanoseconds.

    Returns
    -------
    SspContent
        The SSD text, the FMUs to pack, the initial links and the events not exported.

    Raises
    ------
    ScenarioError
        For the scenario's problems, against the FMUs too.
    ValueError
        For a step that is not a finite positive whole number of nanoseconds.
    """
    source = str(scenario_path)
    sc, digest = load_scenario(scenario_path)
    _check_step(step_size_s)
    paths = _fmus(sc, source, Path(fmu_dir) if fmu_dir is not None else None)
    mds = {name: read_model_description(str(p), validate=False) for name, p in paths.items()}
    variables = {name: {v.name: v for v in md.modelVariables} for name, md in mds.items()}
    check_against_fmus(sc, {name: variable_table(md) for name, md in mds.items()}, source)

    # -- the parameter sets: scenario parameters, start-time events, initial links
    params: dict[str, dict[str, Any]] = {n: dict(c.si_parameters()) for n, c in sc.components.items()}
    descriptions: dict[tuple[str, str], str] = {}
    dropped: list[str] = []
    t0 = sc.scenario.start_time_s
    for e in sorted(sc.events, key=lambda e: e.time_s):
        inst, var = e.variable.split(".", 1)
        if e.time_s <= t0 and e.action in ("set", "step"):
            if e.action == "set":
                params[inst][var] = e.si_value()
            else:
                base = params[inst].get(var, _start_value(variables[inst][var]))
                params[inst][var] = float(base) + e.si_value()
            descriptions[(inst, var)] = f"the scenario's {e.action} event at t={e.time_s:g} s"
        else:
            extra = f" over {e.duration_s:g} s" if e.action == "ramp" else ""
            dropped.append(f"{e.action} {e.variable} = {e.si_value()!r} (SI) at t={e.time_s:g} s{extra}")

    links: list[InitialLinkValue] = []
    kinds = {n: c.fmu for n, c in sc.components.items()}
    trims: dict[str, tuple[float, float, str]] = {}
    for (sk, sv), (tk, tv) in DEFAULT_INITIAL_LINKS:
        for sn, skind in kinds.items():
            for tn, tkind in kinds.items():
                if skind != sk or tkind != tk or tv in sc.components[tn].si_parameters():
                    continue
                if sn not in trims:
                    values = {v.name: _start_value(v) for v in mds[sn].modelVariables
                              if v.causality in ("parameter", "input")}
                    values.update(params[sn])
                    trims[sn] = _plant_trim(skind, values)
                de, phi, how = trims[sn]
                value = de if sv == "trim_elevator_rad" else phi
                params[tn][tv] = value
                descriptions[(tn, tv)] = f"initial link from {sn}.{sv}: {how}"
                links.append(InitialLinkValue(f"{sn}.{sv}", f"{tn}.{tv}", value, how))

    # -- the SSD
    for prefix, uri in _PREFIXES.items():
        ET.register_namespace(prefix, uri)
    root = ET.Element(_q("ssd", "SystemStructureDescription"),
                      {"version": "1.0", "name": sc.scenario.name,
                       "generationTool": "hsv-cosim orchestration.ssp"})
    system = ET.SubElement(root, _q("ssd", "System"), {"name": sc.scenario.name})
    if sc.scenario.description:
        system.set("description", sc.scenario.description)
    elements = ET.SubElement(system, _q("ssd", "Elements"))
    connected: dict[str, set[str]] = {n: set() for n in sc.components}
    for c in sc.connections:
        for end in (c.source, c.target):
            inst, var = end.split(".", 1)
            connected[inst].add(var)
    resources: dict[str, Path] = {}
    by_file: dict[Path, str] = {}
    for name in sc.components:
        path = paths[name].resolve()
        member = by_file.get(path)
        if member is None:
            stem = f"resources/{path.name}"
            member, k = stem, 1
            while member in resources:  # two different files with one name
                k += 1
                member = f"resources/{path.stem}_{k}{path.suffix}"
            resources[member] = path
            by_file[path] = member
        comp = ET.SubElement(elements, _q("ssd", "Component"),
                             {"name": name, "type": "application/x-fmu-sharedlibrary",
                              "source": member})
        bound = params[name]
        names = [v.name for v in mds[name].modelVariables
                 if v.name in connected[name] or v.name in bound]  # model-description order
        conns = ET.SubElement(comp, _q("ssd", "Connectors"))
        for vname in names:
            v = variables[name][vname]
            if v.type not in _TYPES:
                raise ValueError(f"{name}.{vname}: type {v.type} has no SSP connector type here")
            kind = _KINDS.get(v.causality)
            if kind is None:
                raise ValueError(f"{name}.{vname}: causality {v.causality!r} cannot be a connector")
            conn = ET.SubElement(conns, _q("ssd", "Connector"), {"name": vname, "kind": kind})
            ET.SubElement(conn, _q("ssc", v.type))
        if bound:
            pbs = ET.SubElement(comp, _q("ssd", "ParameterBindings"))
            pb = ET.SubElement(pbs, _q("ssd", "ParameterBinding"))
            pv = ET.SubElement(pb, _q("ssd", "ParameterValues"))
            ps = ET.SubElement(pv, _q("ssv", "ParameterSet"),
                               {"version": "1.0", "name": PARAMETER_SET_NAME})
            plist = ET.SubElement(ps, _q("ssv", "Parameters"))
            for vname in [n for n in names if n in bound]:
                v = variables[name][vname]
                attrs = {"name": vname}
                if (name, vname) in descriptions:
                    attrs["description"] = descriptions[(name, vname)]
                p = ET.SubElement(plist, _q("ssv", "Parameter"), attrs)
                ET.SubElement(p, _q("ssv", v.type),
                              {"value": _fmt(bound[vname], v.type, f"{name}.{vname}")})
    if sc.connections:
        cel = ET.SubElement(system, _q("ssd", "Connections"))
        for c in sc.connections:
            si, sv = c.source.split(".", 1)
            ti, tv = c.target.split(".", 1)
            ET.SubElement(cel, _q("ssd", "Connection"), {"startElement": si, "startConnector": sv,
                                                         "endElement": ti, "endConnector": tv})
    de = ET.SubElement(root, _q("ssd", "DefaultExperiment"),
                       {"startTime": repr(float(sc.scenario.start_time_s)),
                        "stopTime": repr(float(sc.scenario.stop_time_s))})
    ann = ET.SubElement(ET.SubElement(de, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                        {"type": "com.opensimulationplatform"})
    alg = ET.SubElement(ann, _q("osp", "Algorithm"))  # no attributes here (libcosim, see above)
    ET.SubElement(alg, _q("osp", "FixedStepAlgorithm"), {"baseStepSize": repr(float(step_size_s))})
    notes = ET.SubElement(ET.SubElement(root, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                          {"type": ANNOTATION_TYPE})
    exp = ET.SubElement(notes, _q("hsv", "Export"), {"scenario": Path(source).name,
                                                    "scenarioSha256": digest,
                                                    "parameterSet": PARAMETER_SET_NAME})
    for link in links:
        ET.SubElement(exp, _q("hsv", "InitialLink"), {"from": link.source, "to": link.target,
                                                      "value": repr(link.value), "how": link.how})
    for text in dropped:
        ET.SubElement(exp, _q("hsv", "DroppedEvent"), {"event": text,
                                                       "why": "SSP 1.0 has no events"})
    ET.SubElement(exp, _q("hsv", "Master"), {
        "scenarioMode": sc.master.mode, "scenarioExchange": sc.master.exchange,
        "exported": f"libcosim fixed-step (Jacobi) at {step_size_s!r} s"})
    ET.indent(root, space="  ")
    text = '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
    return SspContent(ssd=text, resources=resources, parameters=params, initial_links=links,
                      dropped_events=dropped)


def write_ssp(content: SspContent, out_path: str | Path) -> Path:
    """Write an :class:`SspContent` as an ``.ssp`` zip (atomically: a partial file never stays).

    Parameters
    ----------
    content : SspContent
        What to write.
    out_path : str or pathlib.Path
        The ``.ssp`` file (its folder is created).

    Returns
    -------
    pathlib.Path
        The file.
    """
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial")
    try:
        with zipfile.ZipFile(partial, "w") as z:
            z.writestr(zipfile.ZipInfo(SSD_NAME, date_time=(1980, 1, 1, 0, 0, 0)), content.ssd,
                       compress_type=zipfile.ZIP_DEFLATED)
            for member, path in content.resources.items():
                z.write(path, member, compress_type=zipfile.ZIP_STORED)  # an FMU is a zip already
        partial.replace(out)
    finally:
        if partial.exists():
            partial.unlink()
    return out


def export_ssp(scenario_path: str | Path, out_path: str | Path, fmu_dir: str | Path | None = None,
               step_size_s: float = 0.01) -> Path:
    """Export a scenario as an SSP 1.0 archive (see the module docstring); returns its path.

    Parameters
    ----------
    scenario_path : path
        The scenario file (validated, also against the FMUs).
    out_path : path
        The ``.ssp`` file to write.
    fmu_dir : path, optional
        Where the built-in FMUs are built and cached (default: the per-user FMU cache,
        :func:`fmus.build.default_fmu_dir`).
    step_size_s : float
        ``baseStepSize`` of the OSP fixed-step algorithm [s], a whole number of nanoseconds.

    Raises
    ------
    ScenarioError
        A scenario problem (also against the FMUs' model descriptions).
    ValueError
        A value SSP cannot hold (non-finite Real), a bad step size, an untrimmable plant.
    """
    return write_ssp(ssp_content(scenario_path, fmu_dir, step_size_s), out_path)

