"""The FMUs driven from a C host (``benchmarks/fmi_host_bench.c``, compiled with gcc).

A C program has no Python thread state on its thread; PythonFMU 0.7.0's library created and
deleted one around every FMI call.  The project's FMI library (``fmus/native/hsv_fmi2.c``) keeps
a state for each such thread: the C host must get the same values as fmpy, a step must cost it
less than fmpy's own ``setReal``/``doStep``/``getReal`` (measured: actuator ~4.5 us per step
from C, ~11 us through fmpy, ~28 us from C without the kept state), and it must exit cleanly.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

import pytest

from conftest import ACTUATOR, ROOT

pytestmark = pytest.mark.integration

H_S, STEPS, REPEATS = 0.01, 50, 15
COMMANDS = {"elevator_cmd_rad": 0.1, "fuel_air_ratio_cmd": 0.6}


@pytest.fixture(scope="module")
def c_host(tmp_path_factory) -> Path:
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("no gcc on PATH")
    exe = tmp_path_factory.mktemp("c_host") / "fmi_host_bench"
    subprocess.run([gcc, "-O2", "-Wall", "-o", str(exe), str(ROOT / "benchmarks" / "fmi_host_bench.c"),
                    "-ldl"], check=True, capture_output=True)
    return exe


def _run_c_host(exe: Path, unzip_dir: Path, md, inputs: dict, outs: list[int]) -> tuple[float, dict]:
    libpython = Path(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    args = [str(exe), str(libpython),
            str(unzip_dir / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"),
            (unzip_dir / "resources").as_uri(), md.guid, repr(H_S), str(STEPS), str(REPEATS),
            str(len(inputs))]
    for name, value in inputs.items():
        args += [str(vr[name]), repr(value)]
    args += [str(len(outs)), *map(str, outs)]
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=600)
    lines = proc.stdout.splitlines()
    best = [float(ln.split()[1]) for ln in lines if ln.startswith("best_us_per_step ")]
    # PythonFMU's library ran Py_Finalize at the exit of a bare C host and crashed there (numpy
    # and scipy teardown, exit -6 / -11); the project's FMI library never finalizes
    assert best and proc.returncode == 0, f"C host failed (exit status {proc.returncode}):\n{proc.stderr[-2000:]}"
    last = {int(ln.split()[1]): float(ln.split()[2]) for ln in lines if ln.startswith("last_output ")}
    return best[0], last


def test_actuator_from_a_c_host_matches_fmpy_and_steps_cheaply(c_host, unzipped, model_descriptions,
                                                                open_fmu):
    md = model_descriptions[ACTUATOR]
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    c_us, c_last = _run_c_host(c_host, unzipped[ACTUATOR], md, COMMANDS, outs)

    a = open_fmu(ACTUATOR).initialize()
    a.set(**COMMANDS)
    state0 = a.fmu.getFMUstate()
    vrs_in = [a.vr(n) for n in COMMANDS]
    values_in = list(COMMANDS.values())
    fmpy_us = float("inf")
    for _ in range(REPEATS):
        a.fmu.setFMUstate(state0)
        t0 = time.perf_counter()
        for k in range(STEPS):
            a.fmu.setReal(vrs_in, values_in)
            a.fmu.doStep(currentCommunicationPoint=k * H_S, communicationStepSize=H_S)
            fmpy_last = a.fmu.getReal(outs)
        fmpy_us = min(fmpy_us, (time.perf_counter() - t0) / STEPS * 1e6)
    assert [c_last[vr] for vr in outs] == fmpy_last  # the same steps from both hosts, bit for bit
    assert c_us < fmpy_us, (f"a C-host step costs {c_us:.1f} us, more than fmpy's {fmpy_us:.1f} us:"
                            " is the thread state created and deleted at every FMI call again?")
