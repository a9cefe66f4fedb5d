"""Fixtures of the FMU tests: the FMUs are built ONCE per session into a temporary folder.

``fmu_paths`` builds every FMU of ``fmus/build.py`` (about 1 s); ``unzipped`` extracts each
once (fmpy accepts the folder everywhere a ``.fmu`` is accepted, and one folder per FMU keeps
numba's kernel cache warm); ``open_fmu`` instantiates an :class:`FmuHandle` through fmpy's
``FMU2Slave`` with a logger that records the FMU's messages.  Everything here goes through
fmpy, as an importer would; the slave classes are never called directly.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
FMUS_DIR = ROOT / "fmus"
if str(FMUS_DIR) not in sys.path:
    sys.path.insert(0, str(FMUS_DIR))

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,  # noqa: E402
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy import calloc, free  # noqa: E402

PLANT, CDM_PLANT, ACTUATOR = "HsvTruthModelPlant", "HsvCdmPlant", "HsvActuator"
ALL_FMUS = (PLANT, CDM_PLANT, ACTUATOR)  # the plant-like FMUs; the controller has its own tests
STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal"}


class FmuHandle:
    """One fmpy ``FMU2Slave`` instance with name-based get/set and a message log."""

    def __init__(self, name: str, unzip_dir: Path, md, instance_name: str, logging: bool = True):
        self.name = name
        self.md = md
        self.var = {v.name: v for v in md.modelVariables}
        self.messages: list[tuple[str, str | None, str]] = []

        def logger(component, instance, status, category, message):
            self.messages.append((STATUS.get(status, str(status)),
                                  category.decode() if category else None,
                                  message.decode() if message else ""))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = cb  # keep the ctypes callbacks alive as long as the instance
        self._logger = logger
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzip_dir),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance_name)
        self.fmu.instantiate(callbacks=cb, loggingOn=logging)
        self.t = 0.0
        self._open = True

    # -- names -> FMI calls
    def vr(self, name: str) -> int:
        return self.var[name].valueReference

    def set(self, **values) -> None:
        for name, value in values.items():
            v = self.var[name]
            {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean,
             "String": self.fmu.setString}[v.type]([v.valueReference], [value])

    def get(self, name: str):
        v = self.var[name]
        out = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger, "Boolean": self.fmu.getBoolean,
               "String": self.fmu.getString}[v.type]([v.valueReference])[0]
        return out.decode() if isinstance(out, bytes) else out

    def outputs(self) -> dict:
        """Every output, by name (Real, Integer, Boolean and String)."""
        return {v.name: self.get(v.name) for v in self.md.modelVariables if v.causality == "output"}

    def real_outputs(self) -> np.ndarray:
        vrs = [v.valueReference for v in self.md.modelVariables
               if v.causality == "output" and v.type == "Real"]
        return np.array(self.fmu.getReal(vrs))

    def initialize(self, start_time: float = 0.0, **parameters) -> "FmuHandle":
        self.fmu.setupExperiment(startTime=start_time)
        self.set(**parameters)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.t = start_time
        return self

    def step(self, h: float) -> None:
        """doStep from the current time; the time advances only if the step was accepted."""
        self.fmu.doStep(currentCommunicationPoint=self.t, communicationStepSize=h)
        self.t += h

    def text(self) -> str:
        return "\n".join(m[2] for m in self.messages)

    def close(self) -> None:
        if self._open:
            try:
                self.fmu.terminate()
            except Exception:  # noqa: BLE001  (a failed instance may refuse terminate)
                pass
            self.fmu.freeInstance()
            self._open = False


#: how far a trim may lie from the one spelled in an FMU script, in units in the last place of
#: each value: the trim solver's least-squares steps run on LAPACK, whose OpenBLAS kernel is
#: chosen by CPU at run time, so the converged trim differs by a few ULP from one machine to the
#: next (measured with OPENBLAS_CORETYPE: SkylakeX, Zen, Haswell and Sandybridge kernels spread
#: alpha over 6 ULP, the elevator over 7 and phi over 2); equal bit for bit on a machine with the kernel it
#: was solved with (Zen, AMD EPYC)
TRIM_ULPS = 16


def assert_same_trim(solved, spelled, what: str) -> None:
    """``solved`` equals ``spelled`` to :data:`TRIM_ULPS` units in the last place, value by value."""
    for i, (a, b) in enumerate(zip(solved, spelled, strict=True)):
        a, b = float(a), float(b)
        assert abs(a - b) <= TRIM_ULPS * math.ulp(max(abs(a), abs(b))), (
            f"{what}[{i}]: solved {a!r}, spelled {b!r} ({abs(a - b) / math.ulp(max(abs(a), abs(b))):.0f} ULP)")


def load_build_module():
    """:mod:`fmus.build` (an installed package of hsv-cosim)."""
    import fmus.build
    return fmus.build


@pytest.fixture(scope="session")
def fmu_paths(tmp_path_factory) -> dict[str, Path]:
    return load_build_module().build_all(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def unzipped(fmu_paths, tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("unzipped")
    return {name: Path(extract(str(path), unzipdir=str(root / name))) for name, path in fmu_paths.items()}


@pytest.fixture(scope="session")
def model_descriptions(fmu_paths) -> dict:
    return {name: read_model_description(str(path)) for name, path in fmu_paths.items()}


@pytest.fixture
def open_fmu(unzipped, model_descriptions):
    """Factory: ``open_fmu(name, instance_name=None, logging=True) -> FmuHandle`` (freed at the end)."""
    handles: list[FmuHandle] = []

    def _open(name: str, instance_name: str | None = None, logging: bool = True) -> FmuHandle:
        h = FmuHandle(name, unzipped[name], model_descriptions[name],
                      instance_name or f"{name}_{len(handles)}", logging)
        handles.append(h)
        return h

    yield _open
    for h in handles:
        h.close()


_LIBRARY_PROBLEM = (
    "the compiled stepping of hsv_components (TruthModel.advance / cdm_advance) fails with"
    " ReferenceError before any FMU is involved: a corrupt numba cache (NUMBA_CACHE_DIR, default"
    " ~/.cache/hsv-cosim/numba), e.g. the integrators.rk4_advance__kernel* index written before"
    " commit ea3a10d. Remove those files or run with a fresh NUMBA_CACHE_DIR (docs/fmus.md,"
    " 'Known problems')."
)


@pytest.fixture(scope="session")
def library_problem() -> str | None:
    """None, or why the library's compiled stepping is broken in this environment."""
    from hsv_components.design_model.cdm import cdm_advance
    from hsv_components.design_model.cdm_fit import fitted_cdm_model
    from hsv_components.physics.truth_model import TruthModel
    x = np.array([2692.0, 0.035, 0.0, 31701.0, 0.035, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    u = np.array([0.19, 0.75])
    try:
        TruthModel().advance(x, u, 0.01)
        cdm_advance(fitted_cdm_model(), x, u, 0.01)
    except ReferenceError:
        return _LIBRARY_PROBLEM
    return None


@pytest.fixture(autouse=True)
def _fail_early_on_a_broken_library(request):
    """An FMU test on a broken library would fail with an anonymous fmi2Fatal: say why instead."""
    if request.node.get_closest_marker("integration") is not None:
        problem = request.getfixturevalue("library_problem")
        if problem:
            pytest.fail(problem, pytrace=False)


@pytest.fixture(scope="session")
def truth_trim():
    """The truth-model trim at the plant FMU's default condition (M 8.89, 104,007 ft, level)."""
    from hsv_components.operating_points.trim import trim
    from hsv_components.physics.truth_model import TruthModel
    from hsv_fmu_support.plant import DEFAULT_INIT_ALTITUDE_M, DEFAULT_INIT_MACH
    model = TruthModel()
    tr = trim(model, mach=DEFAULT_INIT_MACH, altitude_m=DEFAULT_INIT_ALTITUDE_M, gamma_rad=0.0)
    return model, tr
