"""The CDM plant FMU through fmpy: trim hold, cdm_advance cross-check, domain checks."""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException

from hsv_components.design_model.cdm import cdm_advance, forces, trim_cdm
from hsv_components.design_model.cdm_fit import fitted_cdm_model
from hsv_components.state import STATE_NAMES, StateIndex
from hsv_components.units import DEG

from conftest import CDM_PLANT

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def cdm_trim():
    from hsv_fmu_support.plant import DEFAULT_INIT_ALTITUDE_M, DEFAULT_INIT_MACH
    model = fitted_cdm_model()
    a = model.atmosphere_state(DEFAULT_INIT_ALTITUDE_M)[3]
    return model, trim_cdm(model, DEFAULT_INIT_MACH * a, DEFAULT_INIT_ALTITUDE_M, 0.0)


def _state(h) -> np.ndarray:
    return np.array([h.get(n) for n in STATE_NAMES])


def test_cdm_plant_holds_its_trim_under_simulate_fmu(unzipped, cdm_trim):
    _, tr = cdm_trim
    res = simulate_fmu(str(unzipped[CDM_PLANT]), start_time=0.0, stop_time=2.0, output_interval=0.01,
                       start_values={"elevator_rad": tr.elevator_rad, "fuel_air_ratio": tr.fuel_air_ratio},
                       output=["velocity_m_s", "alpha_rad", "trim_fuel_air_ratio"])
    assert len(res) == 201
    assert np.max(np.abs(res["velocity_m_s"] / tr.velocity_m_s - 1.0)) < 1e-9
    assert np.max(np.abs(res["alpha_rad"] / tr.alpha_rad - 1.0)) < 1e-9
    assert np.all(res["trim_fuel_air_ratio"] == tr.fuel_air_ratio)


def test_steps_equal_cdm_advance_and_loads_equal_the_curve_fits(open_fmu, cdm_trim):
    model, tr = cdm_trim
    p = open_fmu(CDM_PLANT).initialize(integrator=0)  # RK4, the named option: cdm_advance bit for bit
    assert np.array_equal(_state(p), tr.x)
    u = np.array([tr.elevator_rad + 0.05 * DEG, tr.fuel_air_ratio - 0.005])
    p.set(elevator_rad=u[0], fuel_air_ratio=u[1])
    x = tr.x
    for h in [1e-4, 0.003, 0.01, 0.25, 1.0]:
        p.step(h)
        x = cdm_advance(model, x, u, h)
        assert np.array_equal(_state(p), x), h
    _, _, rho, a = model.atmosphere_state(x[StateIndex.ALTITUDE])
    v = x[StateIndex.VELOCITY]
    qbar = 0.5 * rho * v * v  # the definition, evaluated as the adapter does
    lift, drag, thrust, moment = forces(model.coefficients, model.vehicle, qbar, x[StateIndex.ALPHA], u[0], u[1],
                                        x[[StateIndex.ETA1, StateIndex.ETA2, StateIndex.ETA3]])
    assert (p.get("lift_N_m"), p.get("drag_N_m"), p.get("thrust_N_m"), p.get("pitch_moment_N_m_m")) == (
        lift, drag, thrust, moment)
    assert p.get("mach") == x[StateIndex.VELOCITY] / a and p.get("dynamic_pressure_Pa") == qbar


def test_cdm_plant_refuses_a_step_outside_the_envelope(open_fmu):
    p = open_fmu(CDM_PLANT).initialize()
    p.set(elevator_rad=-15 * DEG, fuel_air_ratio=p.get("trim_fuel_air_ratio"))
    with pytest.raises(FMICallException) as ei:
        for _ in range(400):
            p.step(0.05)
    assert ei.value.status == 2
    assert p.get("stop_code") == 1 and not p.get("in_envelope")
    assert "alpha_rad=" in p.get("stop_reason") and p.get("stop_reason") in p.text()
    assert p.get("alpha_rad") <= 10 * DEG  # the kept state is the last one inside


def test_cdm_plant_refuses_inputs_outside_the_limits(open_fmu):
    p = open_fmu(CDM_PLANT).initialize()
    p.set(elevator_rad=0.0, fuel_air_ratio=1.3)
    with pytest.raises(FMICallException) as ei:
        p.step(0.01)
    assert ei.value.status == 2 and p.get("stop_code") == 2
    assert "fuel_air_ratio=1.3" in p.get("stop_reason")
