"""Post-build patch of a PythonFMU ``modelDescription.xml`` (FMI 2.0), from the interface table.

PythonFMU 0.7.0 writes no units, no ``min``/``max``, no ``<InitialUnknowns>`` and no output
dependencies (PythonFMU#131), so ``fmpy.validation.validate_fmu`` reports a problem for every
PythonFMU FMU and an importer cannot see which outputs feed through.  :func:`patch` adds, from
the slave's ``VARIABLES`` table (:mod:`hsv_fmu_support.table`):

* ``<UnitDefinitions>`` with one ``<Unit>`` per unit used, its SI ``<BaseUnit>`` exponents, and
  a ``unit`` attribute on every Real whose name carries a unit suffix
  (:mod:`hsv_fmu_support.units`);
* ``min``/``max`` where the table declares a range;
* ``<DefaultExperiment>`` (replacing PythonFMU's);
* ``<ModelStructure>``: ``<Outputs>`` with ``dependencies`` (``""`` = no direct feedthrough)
  and ``<InitialUnknowns>`` listing every output with its initialization dependencies.

Standard library only (``xml.etree``); :func:`patch_fmu` rewrites the FMU zip.
"""
from __future__ import annotations

import io
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from .table import INPUTS, PARAMETERS, VarSpec, check_table
from .units import unit_for_name

MODEL_DESCRIPTION = "modelDescription.xml"
# element order of fmiModelDescription in the FMI 2.0 schema
_ORDER = ("ModelExchange", "CoSimulation", "UnitDefinitions", "TypeDefinitions", "LogCategories",
          "DefaultExperiment", "VendorAnnotations", "ModelVariables", "ModelStructure")


def _fmt(x: float) -> str:
    """A float with enough digits to round-trip (FMI asks for at least 16 significant digits)."""
    return repr(float(x))


def _expand(names, params: list[str], inputs: list[str]) -> list[str]:
    out: list[str] = []
    for n in names:
        out += params if n == PARAMETERS else inputs if n == INPUTS else [n]
    return out


def patch(xml_bytes: bytes, table: tuple[VarSpec, ...], *, start_time: float = 0.0,
          stop_time: float = 10.0, step_size: float = 0.01, tolerance: float | None = None) -> bytes:
    """The patched modelDescription (see the module docstring)."""
    check_table(table)
    root = ET.fromstring(xml_bytes)
    mv = root.find("ModelVariables")
    svs = list(mv.findall("ScalarVariable"))
    index = {sv.get("name"): i + 1 for i, sv in enumerate(svs)}  # 1-based ScalarVariable index
    specs = {s.name: s for s in table}
    missing = sorted(set(index) ^ set(specs))
    if missing:
        raise ValueError(f"modelDescription and interface table differ in {missing}")
    units: dict[str, object] = {}
    for sv in svs:
        spec = specs[sv.get("name")]
        typed = sv.find(spec.type)
        if typed is None:
            raise ValueError(f"{spec.name}: expected a <{spec.type}> element")
        if spec.type == "Real":
            unit = unit_for_name(spec.name)
            if unit is not None:
                typed.set("unit", unit.name)
                units[unit.name] = unit
        if spec.min is not None:
            typed.set("min", _fmt(spec.min) if spec.type == "Real" else str(int(spec.min)))
        if spec.max is not None:
            typed.set("max", _fmt(spec.max) if spec.type == "Real" else str(int(spec.max)))
        if spec.type == "Real" and spec.start is not None:
            typed.set("start", _fmt(spec.start))  # full precision (PythonFMU writes %.16g)

    for tag in ("UnitDefinitions", "DefaultExperiment", "ModelStructure"):
        for old in root.findall(tag):
            root.remove(old)
    if units:
        ud = ET.Element("UnitDefinitions")
        for name in sorted(units):
            u = ET.SubElement(ud, "Unit", {"name": name})
            ET.SubElement(u, "BaseUnit", units[name].base_unit_attributes())
        _insert(root, ud)
    experiment = {"startTime": _fmt(start_time), "stopTime": _fmt(stop_time), "stepSize": _fmt(step_size)}
    if tolerance is not None:
        experiment["tolerance"] = _fmt(tolerance)
    _insert(root, ET.Element("DefaultExperiment", experiment))
    params = [s.name for s in table if s.causality == "parameter"]
    inputs = [s.name for s in table if s.causality == "input"]
    ms = ET.Element("ModelStructure")
    outputs = [s for s in table if s.causality == "output"]
    if outputs:
        out_el = ET.SubElement(ms, "Outputs")
        for s in sorted(outputs, key=lambda s: index[s.name]):
            attrs = {"index": str(index[s.name])}
            if s.depends_on is not None:
                attrs["dependencies"] = " ".join(str(i) for i in sorted(index[n] for n in s.depends_on))
            ET.SubElement(out_el, "Unknown", attrs)
        init_el = ET.SubElement(ms, "InitialUnknowns")
        for s in sorted(outputs, key=lambda s: index[s.name]):
            attrs = {"index": str(index[s.name])}
            if s.initial_depends_on is not None:
                deps = sorted({index[n] for n in _expand(s.initial_depends_on, params, inputs)})
                attrs["dependencies"] = " ".join(str(i) for i in deps)
            ET.SubElement(init_el, "Unknown", attrs)
    root.append(ms)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _insert(root: ET.Element, element: ET.Element) -> None:
    """Insert ``element`` at its schema position among the children of ``root``."""
    rank = _ORDER.index(element.tag)
    for i, child in enumerate(list(root)):
        if child.tag in _ORDER and _ORDER.index(child.tag) > rank:
            root.insert(i, element)
            return
    root.append(element)


def patch_fmu(fmu_path: str | Path, table: tuple[VarSpec, ...], **experiment: float | None) -> None:
    """Rewrite the FMU zip with its modelDescription patched (other members unchanged)."""
    fmu_path = Path(fmu_path)
    with zipfile.ZipFile(fmu_path) as zin:
        members = [(info, zin.read(info)) for info in zin.infolist()]
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zout:
        for info, data in members:
            if info.filename == MODEL_DESCRIPTION:
                data = patch(data, table, **experiment)
            out = zipfile.ZipInfo(info.filename, date_time=info.date_time)
            out.external_attr = info.external_attr
            out.compress_type = zipfile.ZIP_DEFLATED
            zout.writestr(out, data)
    tmp = fmu_path.with_suffix(fmu_path.suffix + ".tmp")
    tmp.write_bytes(buf.getvalue())
    tmp.replace(fmu_path)
