"""The FMUs run in a process that knows nothing of this checkout (the embedded copies only)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from hsv_components.state import STATE_NAMES

from conftest import ACTUATOR, CDM_PLANT, PLANT, assert_same_trim

pytestmark = pytest.mark.integration

SCRIPT = textwrap.dedent("""
    import json, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    out = {}
    for name, path in json.loads(sys.argv[1]).items():
        md = read_model_description(path)
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=name,
                        instanceName=name)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        vr = {v.name: v.valueReference for v in md.modelVariables}
        if name != "HsvActuator":
            fmu.setReal([vr["elevator_rad"], vr["fuel_air_ratio"]],
                        fmu.getReal([vr["trim_elevator_rad"], vr["trim_fuel_air_ratio"]]))
        for k in range(10):
            fmu.doStep(currentCommunicationPoint=k * 0.01, communicationStepSize=0.01)
        names = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        out[name] = dict(zip(names, fmu.getReal([vr[n] for n in names])))
        fmu.terminate()
        fmu.freeInstance()
    mods = {m: sys.modules[m].__file__ for m in ("hsv_components", "hsv_fmu_support", "pythonfmu",
                                                   "hsv_plant_fmu", "hsv_actuator_fmu")}
    print(json.dumps({"outputs": out, "modules": mods}))
""")


def test_fmus_run_from_their_own_resources_in_a_clean_process(fmu_paths, open_fmu, tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env.update(HSV_COSIM_JIT="0",  # plain Python: no compile in the child (the numbers are the same)
               HSV_COSIM_FMU_LIBRARY_DIR=str(tmp_path / "library"))
    paths = {n: str(fmu_paths[n]) for n in (PLANT, CDM_PLANT, ACTUATOR)}
    proc = subprocess.run([sys.executable, "-c", SCRIPT, json.dumps(paths)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    mods = res["modules"]
    assert mods["hsv_components"].startswith(str(tmp_path / "library"))  # the stable copy
    for m in ("hsv_fmu_support", "pythonfmu", "hsv_plant_fmu", "hsv_actuator_fmu"):
        assert "/resources/" in mods[m] and not mods[m].startswith(str(fmu_paths[PLANT].parents[2])), m
    # the same run in this process (compiled kernels): the same numbers
    for name in (PLANT, CDM_PLANT):
        h = open_fmu(name).initialize()
        h.set(elevator_rad=h.get("trim_elevator_rad"), fuel_air_ratio=h.get("trim_fuel_air_ratio"))
        for _ in range(10):
            h.step(0.01)
        here = np.array([h.get(n) for n in STATE_NAMES])
        there = np.array([res["outputs"][name][n] for n in STATE_NAMES])
        assert np.allclose(there, here, rtol=1e-12, atol=1e-15), name


@pytest.mark.parametrize("name", [PLANT, CDM_PLANT])
def test_input_start_values_are_the_default_trim_and_the_plant_alone_holds_it(fmu_paths, open_fmu, name):
    """Issue 11: the inputs' start values are the plant's trim inputs at its default initial
    condition (to the trim solver's round-off, :data:`conftest.TRIM_ULPS`), so ``fmpy.simulate_fmu`` of the plant alone, with nothing
    connected, holds the trim over its DefaultExperiment (0..10 s) instead of leaving the
    envelope.  The short period is unstable (+3.3 1/s: e^33 over the 10 s), so what alpha does
    is round-off amplified about 1e14 times: 3.8e-3 rad with the default Dormand-Prince 5(4)
    (its steps of a whole communication step), 3.1e-4 rad with RK4 at 2.5 ms, whatever the
    tolerance (1e-8 to 1e-12 give the same)."""
    from fmpy import read_model_description, simulate_fmu
    md = read_model_description(str(fmu_paths[name]))
    start = {v.name: float(v.start) for v in md.modelVariables if v.causality == "input"}
    h = open_fmu(name).initialize()
    assert_same_trim((h.get("trim_elevator_rad"), h.get("trim_fuel_air_ratio")),
                     (start["elevator_rad"], start["fuel_air_ratio"]), "input start values")
    h.close()
    res = simulate_fmu(str(fmu_paths[name]), output=["alpha_rad", "mach", "in_envelope"])
    assert res["time"][-1] == pytest.approx(float(md.defaultExperiment.stopTime))
    assert np.all(res["in_envelope"])
    assert np.max(np.abs(res["alpha_rad"] - res["alpha_rad"][0])) < 1e-2
    assert np.max(np.abs(res["mach"] - 8.89)) < 1e-4
