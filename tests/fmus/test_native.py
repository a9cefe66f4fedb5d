"""The FMUs' FMI library (``fmus/native/hsv_fmi2.c``), through fmpy as an importer uses it.

It replaces PythonFMU 0.7.0's prebuilt library, which released a borrowed reference to the
slave module's ``__dict__`` at every ``fmi2Instantiate`` (the interpreter-exit abort), turned
every Python exception into fmi2Fatal, and logged with NULL categories.  These tests fail on
that library.
"""
from __future__ import annotations

import ctypes
import gc
import signal
import subprocess
import sys
import zipfile

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2FMUstate

from conftest import ACTUATOR, CDM_PLANT, PLANT

pytestmark = pytest.mark.integration

def test_library_compiles_without_a_warning(tmp_path):
    from fmus.native_build import CFLAGS, SOURCE, _compiler, _python_include
    out = tmp_path / "lib.so"
    proc = subprocess.run([_compiler(), *CFLAGS, "-Werror", f"-I{_python_include()}", "-o", str(out),
                           str(SOURCE), "-lpthread"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    nm = subprocess.run(["nm", "-D", "--defined-only", str(out)], capture_output=True, text=True)
    exported = {line.split()[-1] for line in nm.stdout.splitlines() if " T " in line}
    assert {"fmi2Instantiate", "fmi2DoStep", "fmi2GetFMUstate", "fmi2SerializeFMUstate"} <= exported
    assert all(name.startswith("fmi2") for name in exported), sorted(exported)


@pytest.mark.parametrize("name", [PLANT, CDM_PLANT, ACTUATOR])
def test_fmu_carries_the_projects_library_and_its_guid(fmu_paths, model_descriptions, name, tmp_path):
    from fmus.native_build import build_library
    md = model_descriptions[name]
    with zipfile.ZipFile(fmu_paths[name]) as z:
        names = z.namelist()
        so = z.read(f"binaries/linux64/{md.coSimulation.modelIdentifier}.so")
        guid = z.read("resources/fmu_guid.txt").decode().strip()
    assert not [n for n in names if n.startswith("binaries/") and "/linux64/" not in n]
    assert so == build_library(fmu_paths[name].parent / ".native").read_bytes()
    assert guid == md.guid


def test_instances_leave_the_module_namespace_intact(open_fmu):
    """PythonFMU's library released the module's __dict__ once per instance and re-executed the
    script: the count fell below the dict's holders and grew with new functions each time."""
    counts = []
    for k in range(5):
        h = open_fmu(ACTUATOR, f"ns_{k}").initialize()
        h.step(0.01)
        h.close()
        gc.collect()
        d = sys.modules["hsv_actuator_fmu"].__dict__
        holders = len(gc.get_referrers(d))
        counts.append(sys.getrefcount(d) - 1)  # minus getrefcount's own argument
        assert counts[-1] >= holders, (counts, holders)
    assert len(set(counts[1:])) == 1, counts  # the script is imported once, not run per instance


def test_a_caller_error_is_fmi2error_and_the_instance_goes_on(open_fmu):
    h = open_fmu(ACTUATOR).initialize()
    state = h.fmu.getFMUstate()
    with pytest.raises(FMICallException) as ei:
        h.fmu.setReal([h.vr("elevator_rad")], [0.1])  # an output
    assert ei.value.status == 3  # fmi2Error, not fmi2Fatal
    status, category, text = h.messages[-1]
    assert (status, category) == ("error", "logStatusError")
    assert "fmi2SetReal" in text and "elevator_rad is an output" in text
    with pytest.raises(FMICallException) as ei:
        h.fmu.doStep(currentCommunicationPoint=5.0, communicationStepSize=0.01)  # not continuing
    assert ei.value.status == 3 and "expected 0.0 s" in h.messages[-1][2]
    h.fmu.setFMUstate(state)  # restart from a state stored before the error (FMI 2.0, 2.1.3)
    h.step(0.01)
    h.fmu.freeFMUstate(state)


def test_messages_carry_a_category_and_their_percent_signs_are_escaped(open_fmu):
    h = open_fmu(ACTUATOR, "act%s%d").initialize()
    with pytest.raises(FMICallException):
        h.fmu.setReal([h.vr("elevator_rad")], [0.1])
    assert h.messages and all(category for _, category, _ in h.messages)
    assert "act%%s%%d: elevator_rad is an output" in h.messages[-1][2]  # a printf format


def test_errors_are_logged_with_logging_off(open_fmu):
    h = open_fmu(ACTUATOR, logging=False).initialize()
    h.step(0.01)
    assert h.messages == []  # nothing below an error without logging
    with pytest.raises(FMICallException):
        h.fmu.setReal([h.vr("elevator_rad")], [0.1])
    assert [m[:2] for m in h.messages] == [("error", "logStatusError")]


def test_a_guid_of_another_build_is_refused(unzipped, model_descriptions):
    md = model_descriptions[ACTUATOR]
    fmu = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=str(unzipped[ACTUATOR]),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="wrong_guid")
    seen = []
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: seen.append(msg.decode()))
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(callbacks=cb, loggingOn=False)
    assert any("does not match this FMU's guid " + md.guid in m for m in seen), seen
    fmu.freeLibrary()


def test_a_state_passed_in_is_overwritten_and_reset_gives_a_fresh_slave(open_fmu):
    h = open_fmu(ACTUATOR).initialize(elevator_cmd_rad=0.1)
    state = fmi2FMUstate()
    assert h.fmu.fmi2GetFMUstate(h.fmu.component, ctypes.byref(state)) == 0
    first = state.value
    h.step(0.01)
    moved = h.get("elevator_rad")
    assert h.fmu.fmi2GetFMUstate(h.fmu.component, ctypes.byref(state)) == 0  # overwrite: the old one is freed
    h.step(0.01)
    h.fmu.setFMUstate(state)
    assert h.get("elevator_rad") == moved and state.value is not None and first is not None
    h.fmu.freeFMUstate(state)
    h.fmu.reset()  # a new slave: back to the start values
    h.initialize()
    assert h.get("elevator_rad") == float(h.var["init_elevator_rad"].start) == h.get("init_elevator_rad")
    h.step(0.01)


def test_a_keyboard_interrupt_inside_a_step_is_handed_back_to_the_host(open_fmu, monkeypatch):
    h = open_fmu(ACTUATOR).initialize()
    cls = sys.modules["hsv_actuator_fmu"].HsvActuator

    def interrupted(self, current_time, step_size):
        raise KeyboardInterrupt

    monkeypatch.setattr(cls, "step", interrupted)
    statuses = []
    # the library hands the interrupt back with PyErr_SetInterrupt, which Python ignores while
    # SIGINT is ignored -- as in a process a shell started in the background (nohup ... &)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            try:
                h.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
            except FMICallException as exc:
                statuses.append(exc.status)
            for _ in range(10_000):  # the interrupt is raised at the next check of the interpreter
                pass
    finally:
        signal.signal(signal.SIGINT, previous)
    assert statuses in ([], [3])
    assert any("fmi2DoStep: KeyboardInterrupt()" in m[2] for m in h.messages), h.messages
    monkeypatch.undo()
    h.step(0.01)  # the instance is usable afterwards
