"""The sensor FMU through fmpy: pass-through, bias, exact lag, seeded noise, state, validation."""
from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from hsv_components.control.sensor import (CHANNEL_NAMES, CHANNELS, channel_index, sample_index,
                                           standard_normal_samples)
from hsv_components.units import DEG, FT

pytestmark = pytest.mark.integration

SENSOR = "HsvSensor"
MEAS = {b + u: f"{b}_meas{u}" for b, u in CHANNELS}
TRUE = {"mach": 8.89, "flight_path_angle_rad": 0.001, "alpha_rad": 0.035, "pitch_rate_rad_s": 0.002,
        "altitude_m": 31701.3, "velocity_m_s": 2690.0, "pitch_angle_rad": 0.036, "eta1_m": 0.01,
        "eta2_m": -0.02, "eta3_m": 0.003, "fuel_air_ratio": 0.75}
NOISY = dict(alpha_noise_std_rad=0.02 * DEG, mach_noise_std=1e-3, altitude_noise_std_m=10 * FT,
             alpha_lag_time_constant_s=0.02, alpha_bias_rad=0.05 * DEG, noise_seed=17)


def _measured(h) -> dict:
    return {n: h.get(MEAS[n]) for n in CHANNEL_NAMES}


def _bits(values: dict) -> dict:
    return {k: struct.pack("<d", v) for k, v in values.items()}


def test_interface_names_units_and_dependencies(model_descriptions):
    from orchestration.scenario import unit_suffix
    md = model_descriptions[SENSOR]
    var = {v.name: v for v in md.modelVariables}
    for true, meas in MEAS.items():
        assert var[true].causality == "input" and var[meas].causality == "output"
        assert unit_suffix(meas) == unit_suffix(true) and var[meas].unit == var[true].unit
    deps = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
    assert deps == {meas: [true] for true, meas in MEAS.items()}  # each on its own input
    assert {"alpha_bias_rad", "alpha_noise_std_rad", "alpha_lag_time_constant_s", "mach_bias",
            "pitch_rate_noise_std_rad_s", "altitude_bias_m", "noise_seed",
            "noise_sample_interval_s"} <= {n for n, v in var.items() if v.causality == "parameter"}
    assert var["noise_seed"].type == "Integer"


def test_validate_fmu_finds_no_problem(fmu_paths):
    assert validate_fmu(str(fmu_paths[SENSOR])) == []


def test_all_zero_is_a_pass_through(open_fmu):
    s = open_fmu(SENSOR)
    s.fmu.setupExperiment(startTime=0.0)
    s.set(**TRUE)
    s.fmu.enterInitializationMode()
    assert _measured(s) == TRUE  # an initial unknown read in initialization mode
    s.fmu.exitInitializationMode()
    for h in (1e-4, 0.01, 0.5):
        new = {k: v * (1 + h) for k, v in TRUE.items()}
        s.set(**new)
        assert _measured(s) != new  # outputs change at the doStep (inputs held over it)
        s.step(h)
        assert _measured(s) == new


def test_bias_and_exact_lag(open_fmu):
    tau = 0.05
    s = open_fmu(SENSOR)
    s.fmu.setupExperiment(startTime=0.0)
    s.set(**TRUE)
    s.set(alpha_bias_rad=0.05 * DEG, mach_bias=-0.01, altitude_bias_m=30.0,
          alpha_lag_time_constant_s=tau, pitch_rate_lag_time_constant_s=0.01)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    m0 = _measured(s)  # lags start at the inputs: no transient
    assert m0["alpha_rad"] == TRUE["alpha_rad"] + 0.05 * DEG and m0["mach"] == TRUE["mach"] - 0.01
    assert m0["altitude_m"] == TRUE["altitude_m"] + 30.0 and m0["pitch_rate_rad_s"] == TRUE["pitch_rate_rad_s"]
    a1, q1 = TRUE["alpha_rad"] + 1 * DEG, 0.01
    s.set(alpha_rad=a1, pitch_rate_rad_s=q1)
    t = 0.0
    for h in (0.001, 0.01, 0.03, 0.2):
        s.step(h)
        t += h
        lag = a1 + (TRUE["alpha_rad"] - a1) * math.exp(-t / tau)
        assert s.get("alpha_meas_rad") == pytest.approx(lag + 0.05 * DEG, rel=1e-14)
        q = q1 + (TRUE["pitch_rate_rad_s"] - q1) * math.exp(-t / 0.01)
        assert s.get("pitch_rate_meas_rad_s") == pytest.approx(q, rel=1e-13)
        assert s.get("mach_meas") == TRUE["mach"] - 0.01


def test_seeded_noise_is_reproducible_across_instances_and_follows_the_library(open_fmu):
    def run(seed, steps, interval=0.01):
        s = open_fmu(SENSOR).initialize(**{**NOISY, "noise_seed": seed,
                                           "noise_sample_interval_s": interval}, **TRUE)
        out, t = [], 0.0
        for h in steps:
            s.step(h)
            t += h
            out.append((t, s.get("mach_meas"), s.get("altitude_meas_m")))
        return out

    steps = [0.004, 0.01, 0.013, 0.02, 0.5, 0.0001, 0.1]
    a, b = run(17, steps), run(17, steps)
    assert a == b
    c = run(18, steps)
    assert all(x[1] != y[1] and x[2] != y[2] for x, y in zip(a, c))
    for t, mach, alt in a:  # sigma * z(seed, channel, k(t)) of hsv_components.control.sensor
        z = standard_normal_samples(17, sample_index(t, 0.01))
        assert mach == TRUE["mach"] + 1e-3 * z[channel_index("mach")]
        assert alt == TRUE["altitude_m"] + 10 * FT * z[channel_index("altitude_m")]
    # other slicing, same times: the same noise
    d = run(17, [0.004, 0.006, 0.004, 0.003, 0.01, 0.01, 0.5, 0.0001, 0.05, 0.05])
    common = {round(t, 12): (m, h) for t, m, h in d}
    for t, m, h in a:
        if round(t, 12) in common:
            assert common[round(t, 12)] == (m, h)


def test_save_restore_is_bit_identical(open_fmu):
    s = open_fmu(SENSOR).initialize(**NOISY, **TRUE)
    s.set(alpha_rad=0.04, mach=8.95)
    s.step(0.013)
    t0 = s.t
    state = s.fmu.getFMUstate()
    blob = s.fmu.serializeFMUstate(state)
    path_a = []
    for h in (0.01, 0.002, 0.3):
        s.step(h)
        path_a.append(_bits(_measured(s)))
    s.fmu.setFMUstate(state)
    s.t = t0
    path_b = []
    for h in (0.01, 0.002, 0.3):
        s.step(h)
        path_b.append(_bits(_measured(s)))
    assert path_a == path_b and path_a[0] != path_a[-1]
    fresh = open_fmu(SENSOR, instance_name="fresh")
    fresh.fmu.setFMUstate(fresh.fmu.deSerializeFMUstate(blob))
    fresh.t = t0
    path_c = []
    for h in (0.01, 0.002, 0.3):
        fresh.step(h)
        path_c.append(_bits(_measured(fresh)))
    assert path_c == path_a


def test_standalone_under_simulate_fmu(unzipped):
    res = simulate_fmu(str(unzipped[SENSOR]), stop_time=1.0, output_interval=0.01,
                       start_values={**TRUE, "alpha_lag_time_constant_s": 0.1, "mach_noise_std": 1e-3,
                                     "noise_seed": 3},
                       output=["alpha_meas_rad", "mach_meas", "velocity_meas_m_s"])
    assert len(res) == 101
    assert np.all(res["alpha_meas_rad"] == TRUE["alpha_rad"])  # lag settled on the held input
    assert np.all(res["velocity_meas_m_s"] == TRUE["velocity_m_s"])
    e = res["mach_meas"] - TRUE["mach"]
    assert 0.5e-3 < e.std() < 1.5e-3 and len(set(e)) > 90  # a new sample every 0.01 s


@pytest.mark.parametrize("params, match", [
    ({"alpha_noise_std_rad": -1e-4}, "noise_std=-0.0001 must be >= 0"),
    ({"mach_lag_time_constant_s": -0.1}, "mach_lag_time_constant_s=-0.1"),
    ({"altitude_bias_m": math.inf}, "bias=inf must be finite"),
    ({"noise_sample_interval_s": 0.0}, "noise_sample_interval_s=0.0 must be finite and > 0"),
])
def test_bad_parameters(open_fmu, params, match):
    s = open_fmu(SENSOR)
    s.fmu.setupExperiment(startTime=0.0)
    s.set(**params)
    s.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        s.fmu.exitInitializationMode()
    assert match in s.text()


def test_non_finite_input_is_an_error(open_fmu):
    s = open_fmu(SENSOR).initialize(**TRUE)
    s.set(alpha_rad=math.nan)
    with pytest.raises(FMICallException) as ei:
        s.step(0.01)
    assert ei.value.status >= 3 and "not finite: {'alpha_rad': nan}" in s.text()


_LOOP = [("actuator.elevator_rad", "plant.elevator_rad"), ("actuator.fuel_air_ratio", "plant.fuel_air_ratio"),
         ("controller.elevator_cmd_rad", "actuator.elevator_cmd_rad"),
         ("controller.fuel_air_ratio_cmd", "actuator.fuel_air_ratio_cmd")]
_IMC_MEASURED = ("mach", "flight_path_angle_rad", "alpha_rad", "pitch_rate_rad_s", "altitude_m",
                 "eta1_m", "eta2_m", "eta3_m")


def _imc_loop(fmu_paths, with_sensor: bool, **sensor_parameters):
    """The IMC loop through the master, with the sensor listed first (the order must not matter)."""
    from orchestration.fmi_binding import FmuInstance
    from orchestration.master import Connection, Master, MasterOptions
    names = {"plant": "HsvTruthModelPlant", "actuator": "HsvActuator", "controller": "HsvImcController"}
    if with_sensor:
        names = {"sensor": SENSOR, **names}
        pairs = [(f"plant.{n}", f"sensor.{n}") for n in _IMC_MEASURED]
        pairs += [(f"sensor.{MEAS[n]}", f"controller.{n}") for n in _IMC_MEASURED]
        pairs += [("actuator.fuel_air_ratio", "sensor.fuel_air_ratio"),
                  ("sensor.fuel_air_ratio_meas", "controller.fuel_air_ratio")]
    else:
        pairs = [(f"plant.{n}", f"controller.{n}") for n in _IMC_MEASURED]
        pairs += [("actuator.fuel_air_ratio", "controller.fuel_air_ratio")]
    master = Master([FmuInstance(n, str(fmu_paths[m])) for n, m in names.items()],
                    [Connection.parse(a, b) for a, b in _LOOP + pairs],
                    MasterOptions(mode="fixed", fixed_step_s=0.01))
    master.initialize({"sensor": sensor_parameters, "controller": {"mach_ref": 8.95}} if with_sensor
                      else {"controller": {"mach_ref": 8.95}},
                      initial_links=[("plant", "trim_elevator_rad", "actuator", "init_elevator_rad"),
                                     ("plant", "trim_fuel_air_ratio", "actuator", "init_fuel_air_ratio")])
    return master


def test_in_the_loop_the_sensor_follows_the_plant_and_a_pass_through_changes_nothing(fmu_paths):
    with_sensor = _imc_loop(fmu_paths, True)
    without = _imc_loop(fmu_paths, False)
    try:
        order = with_sensor.order
        assert order.index("plant") < order.index("sensor") < order.index("controller")
        cols = ["plant.alpha_rad", "plant.mach", "actuator.elevator_rad", "controller.elevator_cmd_rad"]
        read_a, read_b = with_sensor.reader(cols), without.reader(cols)
        sensed = with_sensor.reader(["sensor.alpha_meas_rad", "sensor.mach_meas"])
        assert sensed() == read_a()[:2]  # initialized after the plant: the lags start on the trim
        start = read_a()
        for _ in range(30):
            with_sensor.advance(0.01)
            without.advance(0.01)
            assert read_a() == read_b()  # the zero-error sensor is bit-transparent
        assert read_a()[2] != start[2]  # the loop moved (M_r 8.95 from the 8.89 trim)
    finally:
        with_sensor.terminate()
        without.terminate()


def test_in_the_loop_noise_changes_the_run_reproducibly(fmu_paths):
    runs = []
    for seed in (4, 4, 5):
        m = _imc_loop(fmu_paths, True, alpha_noise_std_rad=0.02 * DEG, noise_seed=seed)
        try:
            read = m.reader(["plant.alpha_rad", "controller.elevator_cmd_rad"])
            for _ in range(20):
                m.advance(0.01)
            runs.append(read())
        finally:
            m.terminate()
    assert runs[0] == runs[1] and runs[0] != runs[2]


def test_the_declared_sample_interval_range_excludes_zero(model_descriptions):
    v = next(v for v in model_descriptions[SENSOR].modelVariables if v.name == "noise_sample_interval_s")
    assert float(v.min) > 0.0
