"""The FMUs ship the model kernels compiled at their build (``resources/kernel_cache``): a first
load in a fresh process with an empty (or an unwritable) home does not compile, and a load
that does compile says so through FMI logging.

The loads run in fresh processes with their own home and temporary folder; what they compiled
is read from ``hsv_components.jit.compile_stats()`` (numba's compile events), not wall time.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

from hsv_components import jit
from hsv_components.analysis import kernels

from conftest import ACTUATOR, CDM_PLANT, PLANT

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(not jit.JIT_ENABLED, reason="numba not available or HSV_COSIM_JIT=0")]

#: load a plant FMU (or its unzipped folder): instantiate with logging, initialize, 10 doSteps,
#: then new inputs and the coupling-error estimate
LOAD = textwrap.dedent("""
    import json, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    path = sys.argv[1]
    md = read_model_description(path)
    folder = path if not path.endswith(".fmu") else extract(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plant")
    fmu.instantiate(loggingOn=True)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.setReal([vr["elevator_rad"], vr["fuel_air_ratio"]],
                fmu.getReal([vr["trim_elevator_rad"], vr["trim_fuel_air_ratio"]]))
    for k in range(10):
        fmu.doStep(currentCommunicationPoint=k * 0.01, communicationStepSize=0.01)
    alpha = fmu.getReal([vr["alpha_rad"]])[0]
    # what variable_embedded reads after a step: new inputs, then the coupling-error estimate
    u = fmu.getReal([vr["elevator_rad"], vr["fuel_air_ratio"]])
    fmu.setReal([vr["elevator_rad"], vr["fuel_air_ratio"]], [u[0] + 1e-3, u[1] - 1e-3])
    estimate = fmu.getReal([vr["coupling_error_alpha_rad"]])[0]
    assert estimate != 0.0, estimate
    fmu.terminate()
    fmu.freeInstance()
    jit = sys.modules["hsv_components.jit"]
    print(json.dumps({"compiled": jit.compile_stats().count, "alpha_rad": alpha,
                      "library": sys.modules["hsv_components"].__file__,
                      "cache": jit.cache_status().directory}))
""")


def _load(fmu: Path, tmp_path: Path, name: str, home: Path | None = None) -> tuple[dict, str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME", jit.CACHE_PATH_ENV, "PYTHONPATH",
                        "HSV_COSIM_FMU_LIBRARY_DIR")}
    home = home if home is not None else tmp_path / f"home_{name}"
    if home.parent.is_dir():
        home.mkdir(exist_ok=True)
    tmp = tmp_path / f"tmp_{name}"
    tmp.mkdir(exist_ok=True)
    env.update(HOME=str(home), TMPDIR=str(tmp))
    proc = subprocess.run([sys.executable, "-c", LOAD, str(fmu)], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1]), proc.stdout + proc.stderr


def test_the_fmus_that_run_kernels_ship_their_compiled_cache(fmu_paths):
    from hsv_components.control.limit_aware import controller_kernels
    from hsv_components.physics.truth_model import TruthModel
    TruthModel()  # the truth-model kernel's folder name is known once it is set up
    controller_kernels()  # and the controller's (the thesis law and the limit-aware step)
    expected = sorted(jit.KERNEL_FOLDERS[t] for t in kernels.KERNEL_TAGS)
    for name in (PLANT, CDM_PLANT):
        with zipfile.ZipFile(fmu_paths[name]) as z:
            names = z.namelist()
            manifest = json.loads(z.read("resources/hsv_fmu_manifest.json"))
        assert manifest["kernel_cache"] == expected, name
        # the library's archives, one per supported Python, each with the current kernels
        assert manifest["kernel_archives"] == ["cp311.tar.xz", "cp312.tar.xz", "cp313.tar.xz"], name
        for archive in manifest["kernel_archives"]:
            assert f"resources/kernel_archives/{archive}" in names, (name, archive)
        for folder in expected:
            files = [n for n in names if n.startswith(f"resources/kernel_cache/{folder}/")]
            assert any(n.endswith(".nbi") for n in files) and any(n.endswith(".nbc") for n in files)
    with zipfile.ZipFile(fmu_paths[ACTUATOR]) as z:
        assert not any("kernel_cache" in n for n in z.namelist())
    assert sorted(p.name for p in (fmu_paths[PLANT].parent / ".kernel_cache").iterdir()) == expected


@pytest.mark.slow
def test_a_first_load_with_an_empty_home_does_not_compile(fmu_paths, tmp_path):
    res, log = _load(fmu_paths[PLANT], tmp_path, "fresh")
    assert "/resources/" not in res["library"]  # the stable copy, somewhere new
    assert res["compiled"] == 0, log
    assert "compiled the model kernels" not in log


@pytest.mark.slow
def test_an_unwritable_home_does_not_compile_on_any_load(fmu_paths, tmp_path):
    """HOME below a regular file: the library is imported from the fresh unzip folder every
    time (no stable copy), and the shipped kernels still serve; a one-line warning names the
    fallback cache (stderr and FMI logging)."""
    (tmp_path / "a_file").write_text("")
    blocked = tmp_path / "a_file" / "home"
    for k in (1, 2):
        res, log = _load(fmu_paths[PLANT], tmp_path, "blocked", home=blocked)
        assert "/resources/" in res["library"], res
        assert res["compiled"] == 0, log
        assert f"using {res['cache']} instead" in log and "cannot be written" in log


@pytest.mark.slow
def test_the_fmus_kernel_archive_serves_where_its_build_cache_does_not(fmu_paths, tmp_path):
    """What an FMU does under another supported Python than its build's (whose numba entries
    in resources/kernel_cache do not apply): the archive of the running Python in
    resources/kernel_archives serves.  Shown here with the build's cache removed: an empty home
    loads and steps the plant without compiling, with the same result."""
    folder = tmp_path / "unzipped"
    with zipfile.ZipFile(fmu_paths[PLANT]) as z:
        z.extractall(folder)
    shutil.rmtree(folder / "resources" / "kernel_cache")
    res, log = _load(folder, tmp_path, "archive_only")
    assert res["compiled"] == 0, log
    assert "compiled the model kernels" not in log
    full, _ = _load(fmu_paths[PLANT], tmp_path, "full")
    assert res["alpha_rad"] == full["alpha_rad"]


@pytest.mark.slow
def test_a_load_that_compiles_says_so_in_the_fmu_log(fmu_paths, tmp_path):
    """Without the shipped cache (an FMU unzipped and stripped of it) and with an empty home,
    the load compiles, only the integrator selected by ``integrator`` (Dormand-Prince by
    default) besides the trim's kernels, and logs it through FMI logging."""
    folder = tmp_path / "unzipped"
    with zipfile.ZipFile(fmu_paths[CDM_PLANT]) as z:
        z.extractall(folder)
    shutil.rmtree(folder / "resources" / "kernel_cache")
    shutil.rmtree(folder / "resources" / "kernel_archives")
    res, log = _load(folder, tmp_path, "stripped")
    assert res["compiled"] > 0
    lines = [ln for ln in log.splitlines() if "compiled the model kernels" in ln]
    assert len(lines) == 1, log
    assert f"cached in {res['cache']} for later loads" in lines[0]
    again, log = _load(folder, tmp_path, "stripped")  # the same home: cached now
    assert again["compiled"] == 0 and "compiled the model kernels" not in log
    assert again["alpha_rad"] == res["alpha_rad"]
