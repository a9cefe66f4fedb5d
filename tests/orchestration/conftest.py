"""Fixtures of the master tests: the closed-form test slaves of ``slaves/``, built once per session.

``slave_fmus`` builds, with PythonFMU's builder into a temporary folder (never the CWD):

* ``lag``: ``OrchTestLag`` (x' = -a x + b u, exact zero-order-hold step; no feedthrough), with
  ``canGetAndSetFMUstate``;
* ``lag_no_state``: the same script without ``canGetAndSetFMUstate`` (the capability checks);
* ``gain``: ``OrchTestGain`` (y = r - k u, direct feedthrough), with ``canGetAndSetFMUstate``.

PythonFMU 0.7.0 writes no output dependencies and no ``<InitialUnknowns>``; each FMU's
modelDescription is patched from a :class:`hsv_fmu_support.table.VarSpec` table with
``hsv_fmu_support.model_description.patch_fmu`` (the project's own post-build step), so the master
sees which outputs feed through, and ``fmpy.validation.validate_fmu`` finds no problem.

``hsv_fmu_dir`` builds the project's own FMUs (``fmus/build.py``) once per session.
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SLAVES = Path(__file__).resolve().parent / "slaves"
FMUS_DIR = ROOT / "fmus"
if str(FMUS_DIR) not in sys.path:
    sys.path.insert(0, str(FMUS_DIR))
# Imported now, from the checkout: FMUs run in this process put their unzip folder's copy of
# hsv_fmu_support on sys.path and into sys.modules; once such a folder is deleted, a submodule
# not imported yet (the builders' model_description) could no longer be found.
import hsv_fmu_support.model_description  # noqa: E402,F401
import hsv_fmu_support.table  # noqa: E402,F401

_OPTIONS = {"needsExecutionTool": False}


def _lag_table():
    from hsv_fmu_support.table import PARAMETERS, integer, real
    return (
        real("a_1_s", "parameter", "rate a [1/s]", start=1.0),
        real("b_1_s", "parameter", "gain b [1/s]", start=1.0),
        real("x0", "parameter", "x at the start [-]", start=1.0),
        real("discard_above_s", "parameter", "refuse steps longer than this [s]; 0: never", start=0.0),
        real("u", "input", "input u [-]", start=0.0),
        real("x", "output", "state x [-]", depends_on=(), initial_depends_on=(PARAMETERS,)),
        real("t_end_s", "output", "end of the last accepted step [s]", depends_on=(),
             initial_depends_on=()),
        integer("steps", "output", "accepted doSteps", depends_on=(), initial_depends_on=()),
        real("coupling_error_x", "output", "local error of x from holding u over the last step [-]",
             depends_on=("u",), initial_depends_on=()),
    )


def _gain_table():
    from hsv_fmu_support.table import INPUTS, PARAMETERS, real
    return (
        real("k", "parameter", "gain k [-]", start=1.0),
        real("u", "input", "input u [-]", start=0.0),
        real("r", "input", "offset r [-]", start=0.0),
        real("y", "output", "y = r - k u [-]", depends_on=("u", "r"), initial_depends_on=(PARAMETERS, INPUTS)),
    )


def _build(script: Path, dest: Path, table, **options) -> Path:
    from fmpy.validation import validate_fmu
    from pythonfmu.builder import FmuBuilder

    from hsv_fmu_support.model_description import patch_fmu

    fmu = FmuBuilder.build_FMU(script, dest=dest, **_OPTIONS, **options)
    patch_fmu(fmu, table, start_time=0.0, stop_time=10.0, step_size=0.01)
    problems = validate_fmu(str(fmu))
    if problems:
        raise RuntimeError(f"{fmu.name}: {problems}")
    return Path(fmu)


@pytest.fixture(scope="session")
def slave_fmus(tmp_path_factory) -> dict[str, Path]:
    dest = tmp_path_factory.mktemp("orchestration_slaves")
    saved_path = list(sys.path)
    try:  # the builder puts the script's folder on sys.path; take it off again
        return {
            "lag": _build(SLAVES / "orch_test_lag.py", dest / "OrchTestLag.fmu", _lag_table(),
                          canGetAndSetFMUstate=True),
            "lag_no_state": _build(SLAVES / "orch_test_lag.py", dest / "OrchTestLagNoState.fmu",
                                   _lag_table()),
            "gain": _build(SLAVES / "orch_test_gain.py", dest / "OrchTestGain.fmu", _gain_table(),
                           canGetAndSetFMUstate=True),
        }
    finally:
        sys.path[:] = saved_path


@pytest.fixture(scope="session")
def hsv_fmu_dir(tmp_path_factory) -> Path:
    """The project's FMUs (plant, CDM plant, actuator, IMC controller), built once per session."""
    import fmus.build as mod
    dest = tmp_path_factory.mktemp("hsv_fmus")
    mod.build_all(dest)
    return dest
