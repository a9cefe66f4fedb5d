"""The build: fmpy validation, capability flags, the patched modelDescription, the cache."""
from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
import zipfile

import pytest
from fmpy.validation import validate_fmu

from conftest import ACTUATOR, ALL_FMUS, CDM_PLANT, PLANT, load_build_module

pytestmark = pytest.mark.integration

DEG = math.pi / 180.0


def _xml(path) -> ET.Element:
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


@pytest.mark.parametrize("name", ALL_FMUS)
def test_validate_fmu_finds_no_problem(fmu_paths, name):
    assert validate_fmu(str(fmu_paths[name])) == []


@pytest.mark.parametrize("name", ALL_FMUS)
def test_capability_flags(model_descriptions, name):
    cs = model_descriptions[name].coSimulation
    assert cs.modelIdentifier == name
    assert (cs.needsExecutionTool, cs.canGetAndSetFMUstate, cs.canSerializeFMUstate,
            cs.canHandleVariableCommunicationStepSize) == (False, True, True, True)


@pytest.mark.parametrize("name", ALL_FMUS)
def test_every_variable_has_a_description_and_known_variability(model_descriptions, name):
    for v in model_descriptions[name].modelVariables:
        assert v.description and len(v.description) > 10, v.name
        if v.type != "Real":
            assert v.variability in ("discrete", "fixed"), v.name
        if v.causality == "parameter":
            assert v.variability == "fixed", v.name


def test_units_are_declared_with_si_base_units(fmu_paths):
    root = _xml(fmu_paths[PLANT])
    units = {u.get("name"): u.find("BaseUnit").attrib for u in root.find("UnitDefinitions")}
    assert units["m/s"] == {"m": "1", "s": "-1"}
    assert units["rad/s"] == {"s": "-1", "rad": "1"}
    assert units["Pa"] == {"kg": "1", "m": "-1", "s": "-2"}
    assert units["N/m"] == {"kg": "1", "s": "-2"}
    assert units["N.m/m"] == {"kg": "1", "m": "1", "s": "-2"}
    assert units["s"] == {"s": "1"}
    reals = {sv.get("name"): sv.find("Real") for sv in root.iter("ScalarVariable") if sv.find("Real") is not None}
    expect = {"velocity_m_s": "m/s", "alpha_rad": "rad", "pitch_rate_rad_s": "rad/s", "altitude_m": "m",
              "eta1_dot_m_s": "m/s", "dynamic_pressure_Pa": "Pa", "thrust_N_m": "N/m",
              "pitch_moment_N_m_m": "N.m/m", "internal_step_max_s": "s", "init_mach": None,
              "mach": None, "fuel_air_ratio": None, "choking_ratio": None}
    assert {n: reals[n].get("unit") for n in expect} == expect
    used = {r.get("unit") for r in reals.values()} - {None}
    assert used <= set(units)
    act = _xml(fmu_paths[ACTUATOR])
    areals = {sv.get("name"): sv.find("Real") for sv in act.iter("ScalarVariable") if sv.find("Real") is not None}
    assert areals["fuel_air_ratio_rate_1_s"].get("unit") == "1/s"
    assert areals["elevator_rate_rad_s"].get("unit") == "rad/s"


def _range(v):
    return (float(v.min) if v.min is not None else None, float(v.max) if v.max is not None else None)


def test_ranges_where_limits_exist(model_descriptions):
    v = {x.name: _range(x) for x in model_descriptions[PLANT].modelVariables}
    assert v["elevator_rad"] == pytest.approx((-15 * DEG, 15 * DEG), rel=1e-15)
    assert v["trim_elevator_rad"] == v["elevator_rad"]
    assert v["fuel_air_ratio"] == (0.1, 1.1)
    assert v["mach"] == (8.0, 12.0)
    assert v["alpha_rad"] == pytest.approx((-5 * DEG, 10 * DEG), rel=1e-15)
    assert v["altitude_m"] == pytest.approx((85_000 * 0.3048, 135_000 * 0.3048), rel=1e-15)
    assert v["init_mode"] == (0, 1)
    assert v["internal_step_max_s"][1] == 0.02
    assert v["choking_ratio"] == (0.0, 1.0)
    assert v["velocity_m_s"] == (None, None)
    a = {x.name: _range(x) for x in model_descriptions[ACTUATOR].modelVariables}
    # the actuator's positions declare no range: their travel is a parameter
    assert a["elevator_rad"] == (None, None) and a["fuel_air_ratio"] == (None, None)
    assert a["elevator_rate_limit_rad_s"] == (0.0, None)


@pytest.mark.parametrize("name", ALL_FMUS)
def test_model_structure_declares_no_direct_feedthrough(fmu_paths, model_descriptions, name):
    """No output depends on an input directly, but for the plants' coupling-error estimates,
    which depend on both inputs (and no connection carries them)."""
    md = model_descriptions[name]
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert {u.variable.name for u in md.outputs} == outputs
    estimates = [u for u in md.outputs if u.variable.name.startswith("coupling_error_")]
    assert len(estimates) == (7 if name in (PLANT, CDM_PLANT) else 0)
    assert all(u.dependencies == [] for u in md.outputs if u not in estimates)  # dependencies="" (not omitted)
    assert all({d.name for d in u.dependencies} == {"elevator_rad", "fuel_air_ratio"} for u in estimates)
    assert {u.variable.name for u in md.initialUnknowns} == outputs
    params = {v.name for v in md.modelVariables if v.causality == "parameter"}
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    for u in md.initialUnknowns:
        deps = {d.name for d in u.dependencies}
        assert params <= deps <= params | inputs, u.variable.name
    root = _xml(fmu_paths[name])
    de = root.find("DefaultExperiment").attrib
    assert (float(de["startTime"]), float(de["stepSize"])) == (0.0, 0.01)


def test_initial_dependencies_name_the_inputs_where_they_matter(model_descriptions):
    md = model_descriptions[PLANT]
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.initialUnknowns}
    assert "elevator_rad" in deps["thrust_N_m"] and "elevator_rad" in deps["trim_elevator_rad"]
    assert "elevator_rad" not in deps["velocity_m_s"] and "elevator_rad" not in deps["mach"]
    act = {u.variable.name: {d.name for d in u.dependencies} for u in model_descriptions[ACTUATOR].initialUnknowns}
    assert "elevator_cmd_rad" in act["elevator_rate_rad_s"] and "elevator_cmd_rad" not in act["elevator_rad"]


def test_plants_share_one_interface(model_descriptions):
    """By name: the CDM plant has every variable of the truth-model plant but choking_ratio
    (it has no combustor model), with the same type, causality, variability and unit."""
    def interface(md):
        return [(v.name, v.type, v.causality, v.variability, v.unit) for v in md.modelVariables]
    truth = [row for row in interface(model_descriptions[PLANT]) if row[0] != "choking_ratio"]
    assert len(truth) == len(interface(model_descriptions[PLANT])) - 1
    assert interface(model_descriptions[CDM_PLANT]) == truth


@pytest.mark.parametrize("name", ALL_FMUS)
def test_fmu_ships_the_library_the_plumbing_and_the_pins(fmu_paths, name):
    with zipfile.ZipFile(fmu_paths[name]) as z:
        names = set(z.namelist())
        req = z.read("resources/requirements.txt").decode()
        manifest = json.loads(z.read("resources/hsv_fmu_manifest.json"))
    assert {"resources/hsv_components/physics/truth_model/model.py", "resources/hsv_components/data/calibration.json",
            "resources/hsv_components/data/cdm_coefficients.json", "resources/hsv_fmu_support/slave.py",
            "resources/slavemodule.txt", f"binaries/linux64/{name}.so"} <= names
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
    assert [line.split("==")[0] for line in req.split()] == ["numpy", "scipy", "numba", "llvmlite"]
    assert all("==" in line for line in req.split())
    assert manifest["model_identifier"] == name and len(manifest["hsv_components_sha256"]) == 64


def test_build_is_cached_by_source_hash(fmu_paths, tmp_path):
    build = load_build_module()
    spec = next(s for s in build.FMUS if s.model_identifier == PLANT)
    stored = json.loads((fmu_paths[PLANT].parent / f"{PLANT}.fmu.build.json").read_text())
    assert stored["pythonfmu"] == "0.7.0" and len(stored["source_hash"]) == 64
    first = build.build_fmu(spec, tmp_path)
    assert first.rebuilt and validate_fmu(str(first.path)) == []
    mtime = first.path.stat().st_mtime_ns
    second = build.build_fmu(spec, tmp_path)
    # other people edit hsv_components in this checkout: a changed hash must rebuild
    assert second.rebuilt == (second.source_hash != first.source_hash)
    if not second.rebuilt:
        assert first.path.stat().st_mtime_ns == mtime
        assert json.loads((tmp_path / f"{PLANT}.fmu.build.json").read_text())["source_hash"] == first.source_hash
    forced = build.build_fmu(spec, tmp_path, force=True)
    assert forced.rebuilt and forced.path.stat().st_mtime_ns != mtime


#: load an FMU (its copy of PythonFMU is then the ``pythonfmu`` of the process), then build one
LOAD_THEN_BUILD = """
import json, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
src, dest = sys.argv[1], sys.argv[2]
md = read_model_description(src)
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(src), modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName="loaded")
fmu.instantiate()
import fmus.build as build
spec = next(s for s in build.FMUS if s.model_identifier == "HsvActuator")
r = build.build_fmu(spec, dest)
print(json.dumps({"rebuilt": r.rebuilt, "path": str(r.path), "pythonfmu": sys.modules["pythonfmu"].__file__}))
"""


@pytest.mark.integration
def test_a_process_that_has_loaded_an_fmu_still_builds_one(fmu_paths, tmp_path):
    """An FMU loaded in this process puts its own copy of PythonFMU (no ``resources/binaries``)
    in place of the package; its builder wrote FMUs without a library ("PythonFMU wrote no
    binaries/linux64/...", every case of a campaign whose sources were edited while it ran).
    The build then runs in a fresh process and gives a valid FMU."""
    import subprocess
    import sys
    dest = tmp_path / "built"
    proc = subprocess.run([sys.executable, "-c", LOAD_THEN_BUILD, str(fmu_paths[ACTUATOR]), str(dest)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    assert "/resources/pythonfmu/" in res["pythonfmu"]  # the loaded FMU's copy was the package
    assert res["rebuilt"] and validate_fmu(res["path"]) == []
    with zipfile.ZipFile(res["path"]) as z:
        assert f"binaries/linux64/{ACTUATOR}.so" in z.namelist()


def test_source_hash_covers_pythonfmu_version_and_library(monkeypatch):
    build = load_build_module()
    spec = build.FMUS[0]
    names = {n for n, _ in build.source_files(spec)}
    assert {"hsv_plant_fmu.py", "build.py", "hsv_fmu_support/slave.py", "hsv_components/physics/truth_model/model.py",
            "hsv_components/data/calibration.json"} <= names
    h0 = build.source_hash(spec)
    monkeypatch.setattr(build, "_pythonfmu_version", lambda: "0.7.1")
    assert build.source_hash(spec) != h0
