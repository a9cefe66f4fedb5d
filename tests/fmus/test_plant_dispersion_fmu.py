"""The plants' dispersion multipliers (issue 6) through fmpy: parameters of the same name as the
VehicleParameters fields, applied on top of vehicle_parameters_json, and the trim follows."""
from __future__ import annotations

import json

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from hsv_components.physics.params import DISPERSION_MULTIPLIERS, default_parameters
from hsv_components.state import STATE_NAMES
from hsv_components.operating_points.trim import trim
from hsv_components.physics.truth_model import TruthModel

from conftest import CDM_PLANT, PLANT

pytestmark = pytest.mark.integration


def _state(h) -> np.ndarray:
    return np.array([h.get(n) for n in STATE_NAMES])


def test_multipliers_are_declared_parameters(model_descriptions):
    for name in (PLANT, CDM_PLANT):
        var = {v.name: v for v in model_descriptions[name].modelVariables}
        for m in DISPERSION_MULTIPLIERS:
            v = var[m]
            assert (v.causality, v.type, v.variability, float(v.start)) == ("parameter", "Real", "fixed", 1.0)
            assert 0.0 < float(v.min) < 1e-300 and v.description


@pytest.mark.parametrize("name, value, check", [
    ("drag_multiplier", 1.1, lambda d, n: d["trim_fuel_air_ratio"] > n["trim_fuel_air_ratio"] + 0.05),
    ("mass_multiplier", 1.05, lambda d, n: d["alpha_rad"] > n["alpha_rad"] + 1e-3),
    ("lift_multiplier", 0.95, lambda d, n: d["alpha_rad"] > n["alpha_rad"]),
])
def test_dispersed_plant_starts_on_its_own_trim(open_fmu, truth_trim, name, value, check):
    _, tr = truth_trim
    p = open_fmu(PLANT).initialize(**{name: value})
    params = default_parameters().replace(**{name: value})
    model = TruthModel(params)
    ref = trim(model, mach=tr.mach, altitude_m=tr.altitude_m, gamma_rad=0.0)
    assert np.array_equal(_state(p), ref.state)  # the same call as in Python, bit for bit
    assert (p.get("trim_elevator_rad"), p.get("trim_fuel_air_ratio")) == tuple(ref.input)
    ld = model.loads(ref.state, ref.input)
    assert (p.get("thrust_N_m"), p.get("lift_N_m"), p.get("drag_N_m"), p.get("pitch_moment_N_m_m")) == (
        ld.thrust_N_m, ld.lift_N_m, ld.drag_N_m, ld.pitch_moment_N_m_m)
    nominal = {"trim_fuel_air_ratio": tr.fuel_air_ratio, "alpha_rad": tr.alpha_rad}
    assert check({"trim_fuel_air_ratio": p.get("trim_fuel_air_ratio"), "alpha_rad": p.get("alpha_rad")},
                 nominal)
    p.set(elevator_rad=p.get("trim_elevator_rad"), fuel_air_ratio=p.get("trim_fuel_air_ratio"))
    p.step(0.5)
    assert abs(p.get("alpha_rad") / ref.alpha_rad - 1.0) < 1e-8  # holds its own trim


def test_outputs_reflect_the_multipliers_at_a_fixed_state(open_fmu, truth_trim):
    """At the nominal trim state (init_mode 1) the load outputs carry the multipliers."""
    model, tr = truth_trim
    explicit = {"init_mode": 1, **{f"init_{n}": float(v) for n, v in zip(STATE_NAMES, tr.state)
                                   if n != "altitude_m"}, "init_altitude_m": tr.altitude_m,
                "elevator_rad": tr.elevator_rad, "fuel_air_ratio": tr.fuel_air_ratio}
    nom = open_fmu(PLANT).initialize(**explicit)
    thr = open_fmu(PLANT).initialize(thrust_multiplier=1.1, **explicit)
    drag = open_fmu(PLANT).initialize(drag_multiplier=1.1, **explicit)
    assert thr.get("thrust_N_m") == pytest.approx(1.1 * nom.get("thrust_N_m"), rel=1e-13)
    assert drag.get("drag_N_m") > 1.05 * nom.get("drag_N_m")
    assert (drag.get("thrust_N_m"), drag.get("lift_N_m")) == (nom.get("thrust_N_m"), nom.get("lift_N_m"))


def test_multiplier_applies_on_top_of_the_json(open_fmu):
    both = open_fmu(PLANT).initialize(vehicle_parameters_json=json.dumps({"mass_multiplier": 1.02}),
                                      mass_multiplier=1.03)
    once = open_fmu(PLANT).initialize(vehicle_parameters_json=json.dumps({"mass_multiplier": 1.02 * 1.03}))
    assert np.array_equal(_state(both), _state(once))


def test_cdm_plant_takes_the_force_multipliers(open_fmu):
    nom = open_fmu(CDM_PLANT).initialize()
    drag = open_fmu(CDM_PLANT).initialize(drag_multiplier=1.1)
    assert drag.get("trim_fuel_air_ratio") > nom.get("trim_fuel_air_ratio")


@pytest.mark.parametrize("fmu, params, match", [
    (PLANT, {"lift_multiplier": 0.0}, "lift_multiplier=0.0: a dispersion multiplier must be a finite number > 0"),
    (PLANT, {"mass_multiplier": -1.0}, "mass_multiplier=-1.0: a dispersion multiplier"),
    (PLANT, {"thrust_multiplier": float("nan")}, "thrust_multiplier=nan: a dispersion multiplier"),
    (PLANT, {"combustion_efficiency_multiplier": 1.5}, "must lie in (0, 1]"),
    (CDM_PLANT, {"combustion_efficiency_multiplier": 0.9}, "it has no combustor"),
])
def test_bad_multipliers_fail_initialization_with_the_reason(open_fmu, fmu, params, match):
    p = open_fmu(fmu)
    p.fmu.setupExperiment(startTime=0.0)
    p.set(**params)
    p.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        p.fmu.exitInitializationMode()
    assert match in p.text()
