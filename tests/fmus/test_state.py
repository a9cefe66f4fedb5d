"""FMU state (STYLE G7) through fmpy: get/set and serialize/deserialize give bit-identical runs.

Pattern of PythonFMU's ``test_integration_get_state`` and CoFMPy's ``test_rollback``: step,
save, step (path A), restore, step again (path B): B must equal A bit for bit, for all three
FMUs, for a state restored twice, for a serialized state, and in a fresh instance.
"""
from __future__ import annotations

import math
import struct

import pytest

from hsv_components.units import DEG

from conftest import ACTUATOR, ALL_FMUS, CDM_PLANT, PLANT

pytestmark = pytest.mark.integration

PATH = [0.01, 0.03, 0.2, 0.002]
SENSOR = "HsvSensor"
#: the sensor with noise (a new sample every 5 ms) and lags: its outputs move along PATH
SENSOR_SETUP = dict(alpha_noise_std_rad=0.02 * DEG, mach_noise_std=1e-3, altitude_noise_std_m=3.0,
                    alpha_lag_time_constant_s=0.02, pitch_rate_lag_time_constant_s=0.05,
                    alpha_bias_rad=0.05 * DEG, noise_seed=5, noise_sample_interval_s=0.005)


def _bits(outputs: dict) -> dict:
    """Outputs with floats as their bit patterns (so NaN == NaN and -0.0 != 0.0)."""
    return {k: struct.pack("<d", v) if isinstance(v, float) else v for k, v in outputs.items()}


def _setup(open_fmu, name, instance=None):
    h = open_fmu(name, instance_name=instance).initialize(**(SENSOR_SETUP if name == SENSOR else {}))
    if name == SENSOR:
        h.set(alpha_rad=0.04, pitch_rate_rad_s=0.01, mach=8.95)
    elif name == ACTUATOR:
        h.set(elevator_cmd_rad=-8 * DEG, fuel_air_ratio_cmd=0.9)
    else:  # off trim: every state moves
        h.set(elevator_rad=h.get("trim_elevator_rad") + 0.05 * DEG,
              fuel_air_ratio=h.get("trim_fuel_air_ratio") - 0.005)
    for step in (0.01, 0.1, 0.003):
        h.step(step)
    return h


def _run(h) -> list[dict]:
    out = []
    for step in PATH:
        h.step(step)
        out.append(_bits(h.outputs()))
    return out


@pytest.mark.parametrize("name", ALL_FMUS + (SENSOR,))
def test_get_set_state_gives_bit_identical_runs(open_fmu, name):
    h = _setup(open_fmu, name)
    t_saved = h.t
    saved_outputs = _bits(h.outputs())
    state = h.fmu.getFMUstate()
    path_a = _run(h)
    assert path_a[-1] != saved_outputs  # the path moved
    for _ in range(2):  # restoring the same state twice: no aliasing with the snapshot
        h.fmu.setFMUstate(state)
        h.t = t_saved
        assert _bits(h.outputs()) == saved_outputs
        assert _run(h) == path_a
    h.fmu.freeFMUstate(state)


@pytest.mark.parametrize("name", ALL_FMUS + (SENSOR,))
def test_serialized_state_restores_in_the_same_and_in_a_fresh_instance(open_fmu, name):
    h = _setup(open_fmu, name)
    t_saved = h.t
    state = h.fmu.getFMUstate()
    data = h.fmu.serializeFMUstate(state)
    h.fmu.freeFMUstate(state)
    path_a = _run(h)
    assert data[:1] == b"{"  # JSON
    restored = h.fmu.deSerializeFMUstate(data)
    h.fmu.setFMUstate(restored)
    h.t = t_saved
    assert _run(h) == path_a
    # a fresh instance that was only instantiated: the snapshot carries everything
    fresh = open_fmu(name, instance_name=f"{name}_fresh")
    fresh.fmu.setFMUstate(fresh.fmu.deSerializeFMUstate(data))
    fresh.t = t_saved
    assert _run(fresh) == path_a


def test_state_holds_the_time_contract_and_the_stop_code(open_fmu):
    h = open_fmu(PLANT).initialize()
    h.set(elevator_rad=-15 * DEG, fuel_air_ratio=h.get("trim_fuel_air_ratio"))
    h.step(0.1)
    state = h.fmu.getFMUstate()
    t_saved = h.t
    while h.get("stop_code") == 0:  # fly out of the envelope
        try:
            h.step(0.1)
        except Exception:  # noqa: BLE001  (the discard)
            break
    assert h.get("stop_code") == 1
    h.fmu.setFMUstate(state)  # roll back to before the discard
    assert (h.get("stop_code"), h.get("in_envelope"), h.get("stop_reason")) == (0, True, "")
    h.t = t_saved
    h.step(0.01)  # the restored clock accepts the saved communication point
    assert h.get("stop_code") == 0


def test_a_state_of_another_fmu_is_refused(open_fmu):
    plant = _setup(open_fmu, PLANT)
    act = _setup(open_fmu, ACTUATOR)
    data = plant.fmu.serializeFMUstate(plant.fmu.getFMUstate())
    with pytest.raises(Exception):  # noqa: B017  (FMICallException, fatal)
        act.fmu.setFMUstate(act.fmu.deSerializeFMUstate(data))
    assert "cannot restore a state of 'HsvTruthModelPlant'" in act.text()
    with pytest.raises(Exception):  # noqa: B017
        act.fmu.setFMUstate(act.fmu.deSerializeFMUstate(b"not json"))
    assert "a serialized state that does not parse" in act.text()
    act.step(0.01)  # the instance is still usable after the refusals
    assert math.isfinite(act.get("elevator_rad"))


def test_cdm_plant_has_no_choking_ratio_and_its_restored_outputs_are_finite(open_fmu):
    h = _setup(open_fmu, CDM_PLANT)
    assert "choking_ratio" not in {v.name for v in h.md.modelVariables}  # no combustor model
    data = h.fmu.serializeFMUstate(h.fmu.getFMUstate())
    assert b"NaN" not in data
    h.fmu.setFMUstate(h.fmu.deSerializeFMUstate(data))
    reals = [v.name for v in h.md.modelVariables if v.type == "Real" and v.causality == "output"]
    assert all(math.isfinite(h.get(n)) for n in reals)


@pytest.mark.parametrize("name", [PLANT, ACTUATOR, SENSOR])
def test_reset_gives_a_fresh_instance(open_fmu, name):
    h = _setup(open_fmu, name)
    h.fmu.reset()  # PythonFMU re-creates the slave: back to the instantiated state
    h.initialize()
    fresh = open_fmu(name, instance_name=f"{name}_other").initialize()
    assert _bits(h.outputs()) == _bits(fresh.outputs())
