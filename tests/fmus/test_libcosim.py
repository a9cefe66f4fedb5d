"""SSP export, and two independent importers against the project's master.

* ``orchestration.ssp.export_ssp``: the archive layout, the schema (fmpy's SSD validation), the
  OSP annotation with ``xmlns:osp`` on the root, the parameter sets (scenario parameters,
  start-time events, the initial links computed in Python) and ``hsv-cosim export-ssp``.
* **libcosim** (libcosimpy 0.0.6, C++ engine) runs the exported ``trim_hold`` (5 s, fixed step
  0.01 s) in a subprocess (libcosim segfaults when an FMU fails to instantiate; the subprocess
  uses this interpreter, so the FMUs find numpy/scipy/numba).  The project's master runs the same
  scenario with ``mode = "fixed"``, ``fixed_step_s = 0.01``, ``exchange = "jacobi"`` -- libcosim's
  fixed-step algorithm steps all simulators, waits for all, then transfers
  (``fixed_step_algorithm.cpp``: ``calculate_and_transfer()`` after
  ``wait_for_tasks_to_finish()``), i.e. Jacobi.  Same algorithm, so the tolerance is rounding:
  libcosim passes the step as ``double(t + h) - double(t)`` (integer-nanosecond clock,
  ``cosim/time.hpp``), which differs from the master's constant 0.01 by an ulp in most steps;
  measured: identical to the bit up to t = 0.02 s, at most ~2e-13 relative after 500 steps.
  Asserted: 1e-10 relative (and 1e-13 absolute).  A Gauss--Seidel run differs from Jacobi by
  ~5e-3 relative, which the test also checks, so the comparison resolves the exchange scheme.
* **ecos** (the ``ecos`` C++ CLI of ecospy, a non-Python host: LD_PRELOAD of libpython, the
  environment's ``python3`` first on PATH) runs the same SSP; its CSV has 6 decimals, so the
  tolerance is the print rounding, 5e-7 absolute (plus 1e-12 relative).
* The docs/fmus.md recipes ``libcosim`` and ``ecos`` run as written.
"""
from __future__ import annotations

import csv
import ctypes.util
import importlib.util
import json
import os
import re
import subprocess
import sys
import sysconfig
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT

pytestmark = pytest.mark.integration

HOST = Path(__file__).resolve().parent / "libcosim_host.py"
DOC = ROOT / "docs" / "fmus.md"
SCENARIO = ROOT / "scenarios" / "trim_hold.toml"
STOP_S, STEP_S = 5.0, 0.01
COMPARED = ("plant.mach", "plant.alpha_rad", "actuator.elevator_rad", "actuator.fuel_air_ratio")
#: libcosim vs master (same algorithm; see the module docstring)
RTOL, ATOL = 1e-10, 1e-13
#: ecos vs master: its CSV prints 6 decimals
ECOS_ATOL = 5e-7 + 1e-12


def _scenario_text(exchange: str, trim_offset: bool = False) -> str:
    """trim_hold with a 5 s stop, the thesis's law (limit_aware = false) without the trim offset
    (with it, or with the limit-aware law, the trim
    holds exactly and the exchange schemes could not be told apart; libcosim does not apply an
    SSP start value to an *input* such as mach_ref, so a command cannot move the loop instead),
    the fixed-step master and an output every step."""
    text = SCENARIO.read_text()
    assert "variant = 0\n" in text
    text = text.replace("variant = 0\n", f"variant = 0\nlimit_aware = false\n"
                                          f"trim_offset = {'true' if trim_offset else 'false'}\n")
    text = re.sub(r"(?m)^stop_time_s = 60\.0$", f"stop_time_s = {STOP_S}", text)
    head, rest = text.split("[master]", 1)
    rest = rest[rest.index("[outputs]"):]
    master = f'[master]\nmode = "fixed"\nfixed_step_s = {STEP_S}\nexchange = "{exchange}"\n\n'
    text = head + master + rest.replace("interval_s = 0.1", f"interval_s = {STEP_S}")
    assert f"stop_time_s = {STOP_S}" in text and f"interval_s = {STEP_S}" in text
    return text


def _env(tmp: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env["TMPDIR"] = str(tmp)  # libcosim/ecos unzip folders (and leftovers after a crash) go here
    return env


def _libcosim_problem() -> str | None:
    if importlib.util.find_spec("libcosimpy") is None:
        return "libcosimpy is not installed (pip install libcosimpy==0.0.6)"
    proc = subprocess.run([sys.executable, "-c", "import libcosimpy.CosimExecution"],
                          capture_output=True, text=True, timeout=120)
    if proc.returncode != 0:
        return f"libcosimpy cannot be imported: {proc.stderr.strip().splitlines()[-1:]}"
    return None


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("ssp")


@pytest.fixture(scope="module")
def scenario_5s(work) -> Path:
    p = work / "trim_hold_5s.toml"
    p.write_text(_scenario_text("jacobi"))
    return p


@pytest.fixture(scope="module")
def ssp_path(fmu_paths, scenario_5s, work) -> Path:
    from orchestration.ssp import export_ssp
    return export_ssp(scenario_5s, work / "trim_hold_5s.ssp", fmu_dir=next(iter(fmu_paths.values())).parent,
                      step_size_s=STEP_S)


def _master(fmu_paths, scenario: Path, out: Path) -> dict[str, np.ndarray]:
    from orchestration.run import run_scenario
    res = run_scenario(scenario, out, fmu_dir=next(iter(fmu_paths.values())).parent, progress=False)
    assert res.completed, res.stop_reason
    with np.load(out / "results.npz") as z:
        return {k: z[k].copy() for k in z.files}


@pytest.fixture(scope="module")
def master_jacobi(fmu_paths, scenario_5s, work) -> dict[str, np.ndarray]:
    return _master(fmu_paths, scenario_5s, work / "master_jacobi")


@pytest.fixture(scope="module")
def libcosim_run(ssp_path, work) -> dict:
    problem = _libcosim_problem()
    if problem:
        pytest.skip(problem)
    proc = subprocess.run([sys.executable, str(HOST), str(ssp_path), str(STOP_S), *COMPARED],
                          cwd=work, env=_env(work), capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, (f"libcosim host failed (rc {proc.returncode}; 139 = segfault):\n"
                                  f"{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}")
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("LIBCOSIM_RESULT ")]
    assert line, proc.stdout[-2000:]
    return json.loads(line[-1].split(" ", 1)[1])


# ---------------------------------------------------------------------------------------
# the export
def _ssd(path: Path) -> tuple[str, ET.Element]:
    with zipfile.ZipFile(path) as z:
        text = z.read("SystemStructure.ssd").decode()
    return text, ET.fromstring(text)


_NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
       "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
       "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
       "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}


def _parameter_set(root: ET.Element, component: str) -> dict[str, str]:
    comp = root.find(f".//ssd:Component[@name='{component}']", _NS)
    ps = comp.find("ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues/ssv:ParameterSet", _NS)
    assert ps.get("name") == "scenario" and ps.get("version") == "1.0"
    return {p.get("name"): p[0].get("value") for p in ps.find("ssv:Parameters", _NS)}


def test_export_layout_schema_and_parameter_sets(ssp_path, truth_trim):
    from fmpy.ssp.ssd import read_ssd
    with zipfile.ZipFile(ssp_path) as z:
        names = sorted(z.namelist())
    assert names == ["SystemStructure.ssd", "resources/HsvActuator.fmu", "resources/HsvImcController.fmu",
                     "resources/HsvTruthModelPlant.fmu"]
    ssd = read_ssd(str(ssp_path))  # validates against the SSP 1.0 schema
    assert [e.name for e in ssd.system.elements] == ["plant", "actuator", "controller"]
    text, root = _ssd(ssp_path)
    root_tag = text[text.index("<ssd:SystemStructureDescription"):].split(">", 1)[0]
    assert 'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"' in root_tag
    assert "<osp:Algorithm>" in text  # no attribute (xmlns) on osp:Algorithm
    fixed = root.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation/osp:Algorithm/"
                      "osp:FixedStepAlgorithm", _NS)
    assert float(fixed.get("baseStepSize")) == STEP_S
    de = root.find("ssd:DefaultExperiment", _NS)
    assert (float(de.get("startTime")), float(de.get("stopTime"))) == (0.0, STOP_S)
    assert len(root.findall("ssd:System/ssd:Connections/ssd:Connection", _NS)) == 14
    # parameters in SI, the t=0 event as a start value, the initial links from the Python trim
    assert _parameter_set(root, "plant") == {"init_mode": "0", "init_mach": "8.89",
                                             "init_altitude_m": repr(104007.0 * 0.3048)}
    _, tr = truth_trim
    assert _parameter_set(root, "controller") == {"mach_ref": "8.89", "variant": "0", "limit_aware": "false",
                                                  "trim_offset": "false",
                                                  "trim_elevator_rad": repr(float(tr.input[0])),
                                                  "trim_fuel_air_ratio": repr(float(tr.input[1]))}
    act = _parameter_set(root, "actuator")
    assert act == {"init_elevator_rad": repr(float(tr.input[0])),
                   "init_fuel_air_ratio": repr(float(tr.input[1]))}


def test_initial_links_equal_the_plant_fmu_trim(ssp_path, open_fmu):
    """The trim written into the SSP is the plant FMU's own trim output, to the bit."""
    _, root = _ssd(ssp_path)
    act = _parameter_set(root, "actuator")
    plant = open_fmu("HsvTruthModelPlant").initialize(init_mach=8.89, init_altitude_m=104007.0 * 0.3048)
    assert float(act["init_elevator_rad"]) == plant.get("trim_elevator_rad")
    assert float(act["init_fuel_air_ratio"]) == plant.get("trim_fuel_air_ratio")


def test_cli_export_ssp_reports_dropped_events(fmu_paths, work, capsys):
    from orchestration.cli import main
    out = work / "cli" / "thesis.ssp"
    rc = main(["export-ssp", str(ROOT / "scenarios" / "thesis_mach_tracking.toml"), "-o", str(out),
               "--fmu-dir", str(next(iter(fmu_paths.values())).parent)])
    cap = capsys.readouterr()
    assert rc == 0 and out.is_file()
    assert "initial link plant.trim_elevator_rad -> actuator.init_elevator_rad" in cap.out
    assert "event not exported" in cap.err and "controller.mach_ref = 9.5" in cap.err
    text, root = _ssd(out)
    assert "DroppedEvent" in text
    assert _parameter_set(root, "controller")["mach_ref"] == "10.5"  # the t=0 set event
    assert main(["export-ssp", str(SCENARIO), "-o", str(work / "bad.ssp"), "--step-size-s", "1e-10",
                 "--fmu-dir", str(next(iter(fmu_paths.values())).parent)]) == 2
    assert "whole number of nanoseconds" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------
# libcosim vs the master
def _aligned(series: dict, master: dict, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times, libcosim values, master values) at every step end (the master writes every step)."""
    lut = dict(zip(series["time_ns"], series["value"]))
    t = master["time_s"][1:]  # libcosim's series starts with the first step
    keys = [int(round(x * 1e9)) for x in t]
    assert all(k in lut for k in keys), f"{name}: libcosim has no sample at some output times"
    return t, np.array([lut[k] for k in keys]), master[name][1:]


def test_libcosim_equals_the_master_with_the_same_algorithm(libcosim_run, master_jacobi):
    assert libcosim_run["ok"] and libcosim_run["stop_time_s"] == pytest.approx(STOP_S, abs=1e-12)
    report = []
    for name in COMPARED:
        t, lc, ms = _aligned(libcosim_run["series"][name], master_jacobi, name)
        assert len(t) == int(round(STOP_S / STEP_S))
        rel = np.abs(lc - ms) / np.maximum(np.abs(ms), 1e-300)
        report.append(f"{name}: max rel {rel.max():.2e}, final libcosim {lc[-1]!r} master {ms[-1]!r}")
        np.testing.assert_allclose(lc, ms, rtol=RTOL, atol=ATOL, err_msg=name)
        assert libcosim_run["last"][name] == lc[-1]
        assert np.array_equal(lc[:2], ms[:2]), f"{name}: not bit-identical up to t = 0.02 s"
    print("\n".join(report))


def test_the_comparison_resolves_the_exchange_scheme(fmu_paths, master_jacobi, work):
    """Gauss--Seidel differs from Jacobi by far more than the libcosim tolerance."""
    p = work / "trim_hold_5s_gs.toml"
    p.write_text(_scenario_text("gauss_seidel"))
    gs = _master(fmu_paths, p, work / "master_gs")
    worst = max(float(np.max(np.abs(gs[n] - master_jacobi[n]) / np.abs(master_jacobi[n])))
                for n in COMPARED)
    assert worst > 1e4 * RTOL, worst


# ---------------------------------------------------------------------------------------
# ecos: a non-Python host
def _libpython() -> Path | None:
    libdir, name = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME")
    if not (libdir and name and sysconfig.get_config_var("Py_ENABLE_SHARED")):
        return None
    p = Path(libdir) / name
    return p if p.is_file() else None


def _ecos_problem() -> str | None:
    if not sys.platform.startswith("linux"):
        return f"the ecos recipe is for Linux (this is {sys.platform})"
    spec = importlib.util.find_spec("ecospy")
    if spec is None:
        return "ecospy is not installed (pip install ecospy==0.7.2)"
    exe = Path(spec.origin).parent / "binaries" / "ecos"
    if not exe.is_file():
        return f"ecospy has no ecos binary at {exe}"
    if ctypes.util.find_library("tbb") is None:
        return "libtbb.so.12 not found (ecos needs it: apt-get install libtbb12)"
    if _libpython() is None:
        return (f"no shared libpython for {sys.executable} (Py_ENABLE_SHARED="
                f"{sysconfig.get_config_var('Py_ENABLE_SHARED')}); a pythonfmu FMU needs it preloaded in a"
                " non-Python host")
    return None


def _read_ecos_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f, skipinitialspace=True))
    header, out = rows[0], {}
    for j, h in enumerate(header):
        m = re.fullmatch(r"(\w+)::(\w+)\[REAL\]", h)
        if m or h == "iterations":
            out[h if h == "iterations" else f"{m.group(1)}.{m.group(2)}"] = np.array(
                [float(r[j]) for r in rows[1:]])
    return out


def _compare_ecos(data: dict, master: dict) -> list[str]:
    steps = data["iterations"].astype(int)
    assert steps[0] == 0 and steps[-1] == int(round(STOP_S / STEP_S))
    report = []
    for name in COMPARED + ("plant.altitude_m", "plant.pitch_rate_rad_s", "controller.elevator_cmd_rad"):
        ms = master[name][steps]  # the master writes every step (interval = step)
        diff = np.abs(data[name] - ms)
        report.append(f"{name}: max abs diff {diff.max():.2e}")
        assert np.all(diff <= ECOS_ATOL + 1e-12 * np.abs(ms)), (name, float(diff.max()))
    return report


def _recipe(kind: str, lang: str) -> str:
    m = re.search(rf"<!-- recipe: {kind} -->\s*```{lang}\n(.*?)```", DOC.read_text(), re.S)
    assert m is not None, f"docs/fmus.md has no '<!-- recipe: {kind} -->' {lang} block"
    return m.group(1)


@pytest.fixture(scope="module")
def recipe_dir(fmu_paths, work) -> Path:
    """A folder with build/ssp/trim_hold.ssp, exported from the unchanged scenario file."""
    from orchestration.ssp import export_ssp
    d = work / "recipe"
    export_ssp(SCENARIO, d / "build" / "ssp" / "trim_hold.ssp",
               fmu_dir=next(iter(fmu_paths.values())).parent)
    return d


@pytest.fixture(scope="module")
def master_recipe(fmu_paths, work) -> dict[str, np.ndarray]:
    """The master on what the recipes run: trim_hold as shipped (with the controller's trim
    offset, so the trim holds exactly -- in libcosim and ecos too, which shows that they hand
    the plant's outputs to the controller during initialization), fixed step, Jacobi."""
    p = work / "trim_hold_5s_recipe.toml"
    p.write_text(_scenario_text("jacobi", trim_offset=True))
    return _master(fmu_paths, p, work / "master_recipe")


def test_the_ecos_recipe_runs_and_agrees_with_the_master(recipe_dir, master_recipe, work):
    problem = _ecos_problem()
    if problem:
        pytest.skip(problem)
    script = recipe_dir / "ecos_recipe.sh"
    script.write_text("set -euo pipefail\n" + _recipe("ecos", "bash"))
    env = _env(work)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"  # python3 = this one
    proc = subprocess.run(["bash", str(script)], cwd=recipe_dir, env=env, capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, (f"ecos recipe failed (rc {proc.returncode}; 139 = segfault):\n"
                                  f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    data = _read_ecos_csv(recipe_dir / "trim_hold.csv")
    print("\n".join(_compare_ecos(data, master_recipe)))


def test_the_libcosim_recipe_runs_and_agrees_with_the_master(recipe_dir, master_recipe, work):
    problem = _libcosim_problem()
    if problem:
        pytest.skip(problem)
    script = recipe_dir / "libcosim_recipe.py"
    script.write_text(_recipe("libcosim", "python"))
    proc = subprocess.run([sys.executable, str(script)], cwd=recipe_dir, env=_env(work),
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, (f"libcosim recipe failed (rc {proc.returncode}):\n"
                                  f"{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}")
    values = dict(re.findall(r"^(\w+\.\w+) = (\S+)$", proc.stdout, re.M))
    assert sorted(values) == sorted(COMPARED), proc.stdout[-2000:]
    for name in COMPARED:
        assert float(values[name]) == pytest.approx(master_recipe[name][-1], rel=RTOL, abs=ATOL), name

