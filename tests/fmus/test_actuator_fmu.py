"""The actuator FMU through fmpy: exact steps, position and rate limits, flags, parameters."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException

from hsv_components.control.actuator import ELEVATOR, FUEL_AIR_RATIO, step_exact
from hsv_components.units import DEG

from conftest import ACTUATOR

pytestmark = pytest.mark.integration


def test_actuator_standalone_under_simulate_fmu(unzipped):
    res = simulate_fmu(str(unzipped[ACTUATOR]), stop_time=1.0, output_interval=0.01,
                       start_values={"elevator_cmd_rad": 5 * DEG, "fuel_air_ratio_cmd": 0.8,
                                     "init_fuel_air_ratio": 0.5},
                       output=["elevator_rad", "fuel_air_ratio"])
    t = res["time"]
    assert np.allclose(res["elevator_rad"], 5 * DEG * (1 - np.exp(-20.0 * t)), rtol=0, atol=1e-15)
    assert np.allclose(res["fuel_air_ratio"], 0.8 - 0.3 * np.exp(-10.0 * t), rtol=0, atol=1e-15)


def test_variable_steps_equal_step_exact(open_fmu):
    a = open_fmu(ACTUATOR).initialize(init_elevator_rad=0.01, init_fuel_air_ratio=0.4)
    a.set(elevator_cmd_rad=-0.1, fuel_air_ratio_cmd=0.9)
    x, y = 0.01, 0.4
    for h in [1e-4, 0.003, 0.01, 0.25, 1.0]:
        a.step(h)
        rx, ry = step_exact(ELEVATOR, x, -0.1, h), step_exact(FUEL_AIR_RATIO, y, 0.9, h)
        x, y = rx.position, ry.position
        assert (a.get("elevator_rad"), a.get("elevator_rate_rad_s")) == (rx.position, rx.rate)
        assert (a.get("fuel_air_ratio"), a.get("fuel_air_ratio_rate_1_s")) == (ry.position, ry.rate)


def test_rate_limit_slope_and_flags(open_fmu):
    """Property (STYLE G11): on the rate limit the output slope equals the limit."""
    r = 30 * DEG
    a = open_fmu(ACTUATOR).initialize(elevator_rate_limit_rad_s=r, init_elevator_rad=-10 * DEG,
                                      elevator_cmd_rad=10 * DEG)
    assert a.get("elevator_rate_limited") and a.get("elevator_rate_rad_s") == r  # at t0 already
    a.step(0.1)
    assert a.get("elevator_rad") == pytest.approx(-10 * DEG + r * 0.1, rel=1e-14)
    assert a.get("elevator_rate_rad_s") == r and a.get("elevator_rate_limited")
    assert not a.get("elevator_position_saturated")
    ch = replace(ELEVATOR, rate_limit=r)
    a.step(2.0)
    assert a.get("elevator_rad") == step_exact(ch, -10 * DEG + r * 0.1, 10 * DEG, 2.0).position
    a.step(0.1)
    assert not a.get("elevator_rate_limited")  # settled, linear again


def test_position_saturation_is_flagged_and_never_exceeded(open_fmu):
    a = open_fmu(ACTUATOR).initialize(init_elevator_rad=14 * DEG, elevator_cmd_rad=40 * DEG,
                                      fuel_air_ratio_cmd=0.0)
    assert a.get("elevator_position_saturated") and a.get("fuel_air_ratio_position_saturated")
    a.step(5.0)
    assert a.get("elevator_rad") <= 15 * DEG and a.get("elevator_rad") == pytest.approx(15 * DEG)
    assert a.get("fuel_air_ratio") == pytest.approx(0.1)
    assert a.get("elevator_position_saturated") and not a.get("elevator_rate_limited")


def test_no_direct_feedthrough_of_the_command(open_fmu):
    a = open_fmu(ACTUATOR).initialize()
    a.step(0.01)
    before = a.outputs()
    a.set(elevator_cmd_rad=0.2, fuel_air_ratio_cmd=1.0)
    assert a.outputs() == before  # the new command acts from the next doStep on
    a.step(0.01)
    assert a.get("elevator_rad") > before["elevator_rad"]


def test_zero_rate_limit_means_none_and_custom_travel(open_fmu):
    a = open_fmu(ACTUATOR).initialize(elevator_min_rad=-5 * DEG, elevator_max_rad=5 * DEG,
                                      elevator_bandwidth_rad_s=40.0)
    a.set(elevator_cmd_rad=10 * DEG)
    a.step(0.05)
    assert a.get("elevator_rad") == step_exact(replace(ELEVATOR, bandwidth_rad_s=40.0, position_min=-5 * DEG,
                                                       position_max=5 * DEG), 0.0, 10 * DEG, 0.05).position
    assert not a.get("elevator_rate_limited") and a.get("elevator_position_saturated")


@pytest.mark.parametrize("params, match", [
    ({"elevator_rate_limit_rad_s": -1.0}, "elevator_rate_limit_rad_s=-1.0 must be >= 0"),
    ({"init_elevator_rad": 0.5}, "init_elevator_rad=0.5 outside the travel"),
    ({"fuel_air_ratio_bandwidth_rad_s": 0.0}, "bandwidth_rad_s=0.0"),
    ({"elevator_min_rad": 0.3}, "needs min < max"),
])
def test_bad_actuator_parameters(open_fmu, params, match):
    a = open_fmu(ACTUATOR)
    a.fmu.setupExperiment(startTime=0.0)
    a.set(**params)
    a.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        a.fmu.exitInitializationMode()
    assert match in a.text()


def test_nan_command_is_an_error(open_fmu):
    a = open_fmu(ACTUATOR).initialize()
    a.set(elevator_cmd_rad=math.nan)
    with pytest.raises(FMICallException) as ei:
        a.step(0.01)
    assert ei.value.status >= 3 and "command is NaN" in a.text()


def test_a_step_past_the_declared_stop_time_is_refused(open_fmu):
    a = open_fmu(ACTUATOR)
    a.fmu.setupExperiment(startTime=0.0, stopTime=0.3)
    a.fmu.enterInitializationMode()
    a.fmu.exitInitializationMode()
    a.step(0.1)
    a.step(0.1)
    a.step(0.1)  # lands on 0.30000000000000004: within the tolerance of the stop time
    with pytest.raises(FMICallException):
        a.step(0.01)
    assert "after the stop time 0.3 s" in a.text()


def test_declared_ranges_are_true_with_a_wider_travel(open_fmu, model_descriptions):
    """The travel is a parameter: the positions declare no min/max that a wider travel would
    break (issue 11: an elevator at 0.4 rad against a declared max of 0.2618)."""
    md = model_descriptions[ACTUATOR]
    for name in ("elevator_rad", "fuel_air_ratio"):
        v = next(v for v in md.modelVariables if v.name == name)
        assert v.min is None and v.max is None, name
    h = open_fmu(ACTUATOR).initialize(elevator_max_rad=0.4, elevator_min_rad=-0.4)
    h.set(elevator_cmd_rad=0.4)
    for _ in range(100):
        h.step(0.01)
    assert h.get("elevator_rad") == pytest.approx(0.4, abs=1e-6)
    h.close()
