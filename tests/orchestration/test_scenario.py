"""The scenario schema's error table: every kind of bad input is reported with the file, the key,
the value and what is allowed -- all problems of a file at once -- and the thesis-unit keys are
converted on load.  No FMU is needed here except in the last tests (checks against the FMUs'
model descriptions)."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from hsv_components.units import DEG, FT
from orchestration.scenario import ScenarioError, check_against_fmus, load_scenario

ROOT = Path(__file__).resolve().parents[2]
BASE = (ROOT / "scenarios" / "trim_hold.toml").read_text()


def _write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _mutate(changes: dict[str, str]) -> str:
    text = BASE
    for a, b in changes.items():
        assert a in text, a
        text = text.replace(a, b, 1)
    return text


def _problems(tmp_path: Path, text: str) -> list[str]:
    path = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    err = info.value
    assert err.source == str(path)
    assert str(path) in str(err)  # the message names the file
    return err.problems


# (change to trim_hold.toml, fragments that one problem must contain: key, value, what is allowed)
ERROR_TABLE = [
    ({"stop_time_s = 60.0": "stop_time_s = 60.0\nduration_s = 3"},
     ["scenario.duration_s", "unknown key", "3"]),
    ({"stop_time_s = 60.0": "stop_time_s = -1.0"},
     ["scenario.stop_time_s", "greater than 0", "-1.0"]),
    ({"stop_time_s = 60.0": 'stop_time_s = "long"'},
     ["scenario.stop_time_s", "valid number", "'long'"]),
    ({'fmu = "actuator"': 'fmu = "servo"'},
     ["components.actuator.fmu", "'servo'", "allowed a built-in name"]),
    ({'mode = "variable"': 'mode = "adaptive"'},
     ["master.mode", "'adaptive'", "'fixed', 'variable', 'variable_embedded' or 'variable_no_rollback'"]),
    ({"[outputs]": '[master.error_estimates]\n"plant.alpha_rad" = "plant.coupling_error_alpha_rad"\n\n[outputs]'},
     ["master.error_estimates", "only for mode 'variable_embedded'", "'variable'"]),
    ({'mode = "variable"': 'mode = "variable_embedded"',
      "[outputs]": '[master.error_estimates]\n"plant.altitude_m" = "plant.coupling_error_altitude_m"\n\n[outputs]'},
     ["master.error_estimates.'plant.altitude_m'", "not a monitored variable", "plant.alpha_rad"]),
    ({'mode = "variable"': 'mode = "variable_embedded"',
      "[outputs]": '[master.error_estimates]\n"plant.alpha_rad" = "autopilot.err"\n\n[outputs]'},
     ["master.error_estimates value 'autopilot.err'", "must be 'component.variable'", "['actuator', 'controller', 'plant']"]),
    ({"h_min_s = 1e-4": "h_min_s = 0.5"},
     ["h_min_s <= h_initial_s <= h_max_s", "0.5"]),
    ({"rtol = 1e-5": "rtol = 2.0"},
     ["master.rtol", "less than or equal to 1", "2.0"]),
    ({"rtol = 1e-5": "rtol = 1e-5\nstop_stretch = 0.5"},
     ["master.stop_stretch", "greater than or equal to 1", "0.5"]),
    ({"time_s = 0.0": "time_s = 75.0"},
     ["events[0].time_s=75.0", "must lie in the run [0, 60] s"]),
    ({'action = "set"': 'action = "ramp"'},
     ["events.0", "action='ramp' needs duration_s > 0"]),
    ({'action = "set"': 'action = "pulse"'},
     ["events.0.action", "'pulse'", "'set', 'step' or 'ramp'"]),
    ({'variable = "controller.mach_ref"': 'variable = "autopilot.mach_ref"'},
     ["events[0].variable='autopilot.mach_ref'", "no component 'autopilot'", "['actuator', 'controller', 'plant']"]),
    ({'to = "plant.elevator_rad"': 'to = "plant elevator"'},
     ["connections.0.to", "'plant elevator'", "should match pattern"]),
    ({'from = "actuator.elevator_rad"': 'from = "servo.elevator_rad"'},
     ["connections[0].from='servo.elevator_rad'", "no component 'servo'"]),
    ({"interval_s = 0.1": "interval_s = 0.0"},
     ["outputs.interval_s", "greater than 0", "0.0"]),
    ({'file = "results"': 'file = "../results"'},
     ["outputs.file", "'../results'", "should match pattern"]),
    ({'monitored = ["plant.mach"': 'monitored = ["mach"'},
     ["'mach'", "must be 'component.variable'"]),
    ({"[outputs]": '[master.tolerances]\n"plant.altitude_m" = { atol = 1.0 }\n\n[outputs]'},
     ["master.tolerances.'plant.altitude_m'", "not a monitored variable", "plant.alpha_rad"]),
    ({"[outputs]": '[master.tolerances]\n"plant.mach" = { atol_deg = 1.0 }\n\n[outputs]'},
     ["master.tolerances.'plant.mach'", "atol_deg converts to '_rad'", "use atol (SI)"]),
    ({"[outputs]": '[master.tolerances]\n"plant.alpha_rad" = { atol = 1e-6, atol_deg = 1e-4 }\n\n[outputs]'},
     ["master.tolerances.plant.alpha_rad", "give one of atol"]),
    ({"[outputs]": '[master.tolerances]\n"plant.alpha_rad" = { rtol = -1e-3 }\n\n[outputs]'},
     ["master.tolerances.plant.alpha_rad.rtol", "greater than or equal to 0", "-0.001"]),
    ({"[outputs]": '[master.tolerances]\n"plant.alpha_rad" = { atl = 1e-3 }\n\n[outputs]'},
     ["master.tolerances.plant.alpha_rad.atl", "unknown key"]),
    # no coercion: a string or a boolean is not a number
    ({"stop_time_s = 60.0": 'stop_time_s = "1800"'},
     ["scenario.stop_time_s", "'1800'", "allowed a number", "nothing is coerced"]),
    ({"stop_time_s = 60.0": "stop_time_s = true"},
     ["scenario.stop_time_s", "True", "allowed a number"]),
    ({"value = 8.89": 'value = "8.89"'},
     ["events.0.value", "'8.89'", "allowed a number"]),
    ({"rtol = 1e-5": "rtol = false"},
     ["master.rtol", "False", "allowed a number"]),
    ({'fmu = "actuator"': "fmu = 3"},
     ["components.actuator.fmu", "3", "allowed a string"]),
    ({'monitored = ["plant.mach", "plant.flight_path_angle_rad", "plant.alpha_rad", "plant.pitch_rate_rad_s"]':
      'monitored = "plant.mach"'},
     ["master.monitored", "'plant.mach'", "allowed a list"]),
    ({"init_mach = 8.89": "init_mach = [8.89]"},
     ["components.plant.parameters", "init_mach=[8.89]", "allowed a number, true/false or a string"]),
    ({"init_altitude_ft = 104007.0": 'init_altitude_ft = "104007"'},
     ["components.plant.parameters", "init_altitude_ft='104007'", "needs a number"]),
    # no inf, no nan
    ({"stop_time_s = 60.0": "stop_time_s = inf"},
     ["scenario.stop_time_s", "finite number", "inf"]),
    ({"interval_s = 0.1": "interval_s = inf"},
     ["outputs.interval_s", "finite number", "inf"]),
    ({"atol = 1e-6": "atol = inf"},
     ["master.atol", "finite number", "inf"]),
    ({"h_max_s = 0.1": "h_max_s = nan"},
     ["master.h_max_s", "finite number", "nan"]),
    ({"time_s = 0.0": "time_s = inf"},
     ["events.0.time_s", "finite number"]),
    ({"[outputs]": '[master.tolerances]\n"plant.alpha_rad" = { atol = inf }\n\n[outputs]'},
     ["master.tolerances.plant.alpha_rad.atol", "finite number"]),
    # contradictory settings
    ({'file = "results"': 'file = "results"\nformats = []'},
     ["outputs.formats", "at least 1 item"]),
    ({'file = "results"': 'file = "results"\nformats = ["csv", "csv"]'},
     ["outputs.formats", "['csv'] more than once"]),
    ({"init_altitude_ft = 104007.0": "init_altitude_ft = 104007.0\ninit_altitude_m = 31701.3"},
     ["components.plant.parameters", "init_altitude_ft and init_altitude_m both set init_altitude_m",
      "give one of them"]),
    ({'mode = "variable"': 'mode = "fixed"\nfixed_step_s = 1e-12'},
     ["master", "fixed_step_s=1e-12 is below one tick of the master's clock (1e-09 s)"]),
    ({"h_min_s = 1e-4": "h_min_s = 1e-12"},
     ["master", "h_min_s=1e-12 is below one tick"]),
    ({"interval_s = 0.1": "interval_s = 1e-12"},
     ["outputs.interval_s", "interval_s=1e-12 is below one tick"]),
    ({'variable = "controller.mach_ref"': 'variable = "plant.elevator_rad"'},
     ["events[0].variable='plant.elevator_rad'", "driven by connections[0]", "'actuator.elevator_rad'",
      "allowed: an input no connection drives"]),
    ({"[master]": '[[events]]\ntime_s = 0.0\nvariable = "controller.mach_ref"\nvalue = 9.0\n\n[master]'},
     ["events[0] and events[1] both change 'controller.mach_ref' at t=0 s"]),
    ({"[master]": '[[events]]\ntime_s = 10.0\nvariable = "controller.gamma_ref_rad"\naction = "ramp"\n'
                  'duration_s = 10.0\nvalue = 0.01\n\n[[events]]\ntime_s = 15.0\n'
                  'variable = "controller.gamma_ref_rad"\nvalue = 0.0\n\n[master]'},
     ["events[2] changes 'controller.gamma_ref_rad' at t=15 s, inside the ramp of events[1] (10 to 20 s)"]),
    ({"[master]": '[[events]]\ntime_s = 0.0\nvariable = "controller.variant"\nvalue = 1.0\n\n[master]'},
     ["events[1] sets 'controller.variant' at the start time", "components.controller.parameters.variant",
      "give one of them"]),
    ({'monitored = ["plant.mach",': 'monitored = ["plant.mach", "plant.mach",'},
     ["master.monitored", "['plant.mach'] more than once"]),
    ({'variables = ["plant.mach",': 'variables = ["plant.mach", "plant.mach",'},
     ["outputs.variables", "['plant.mach'] more than once"]),
    ({'action = "set"': 'action = "ramp"\nduration_s = 0.0'},
     ["events.0.duration_s", "greater than 0"]),
    # bounded resources: the estimate and the bound
    ({"interval_s = 0.1": "interval_s = 1e-9"},
     ["outputs.interval_s=1e-09", "6e+10 output rows", "allowed at most 1e+07"]),
    ({"stop_time_s = 60.0": "stop_time_s = 1e9", "time_s = 0.0": "time_s = 0.0"},
     ["outputs.interval_s=0.1 over the run scenario.start_time_s=0.0 to stop_time_s=1000000000.0",
      "1e+10 output rows", "at most 1e+07"]),
    ({"interval_s = 0.1": "interval_s = 61.0"},
     ["outputs.interval_s=61.0 is longer than the run (60 s", "only the first row", "allowed <= 60"]),
    ({"h_min_s = 1e-4": "h_min_s = 1e-8"},
     ["master.h_min_s=1e-08", "6e+09 steps", "at most 1e+09 steps of the smallest size"]),
    ({'mode = "variable"': 'mode = "fixed"\nfixed_step_s = 1e-8'},
     ["master.fixed_step_s=1e-08", "6e+09 steps", "at most 1e+09"]),
]


@pytest.mark.parametrize("changes, fragments", ERROR_TABLE,
                         ids=[str(i) for i in range(len(ERROR_TABLE))])
def test_the_error_table(tmp_path, changes, fragments):
    problems = _problems(tmp_path, _mutate(changes))
    assert any(all(f in p for f in fragments) for p in problems), problems


def test_every_problem_of_a_file_is_reported_at_once(tmp_path):
    text = _mutate({"stop_time_s = 60.0": "stop_time_s = 60.0\ncolour = 'red'",
                    'fmu = "actuator"': 'fmu = "servo"', "interval_s = 0.1": "interval_s = -2.0"})
    problems = _problems(tmp_path, text)
    assert len(problems) == 3, problems
    joined = "\n".join(problems)
    for key in ("scenario.colour", "components.actuator.fmu", "outputs.interval_s"):
        assert key in joined


def test_cross_field_problems_are_all_reported_too(tmp_path):
    text = _mutate({"time_s = 0.0": "time_s = 99.0",
                    'from = "actuator.elevator_rad"': 'from = "servo.elevator_rad"'})
    problems = _problems(tmp_path, text)
    assert len(problems) == 2, problems


def test_not_toml_and_missing_file(tmp_path):
    problems = _problems(tmp_path, "[scenario\nname = 1")
    assert problems[0].startswith("not valid TOML")
    with pytest.raises(ScenarioError, match="cannot read the file"):
        load_scenario(tmp_path / "nope.toml")


def test_thesis_unit_keys_are_converted_on_load(tmp_path):
    text = _mutate({"[outputs]": '[master.tolerances]\n"plant.alpha_rad" = { rtol = 1e-6, atol_deg = 1e-4 }\n'
                                 '"plant.mach" = { atol = 1e-5 }\n\n[outputs]',
                    "init_altitude_ft = 104007.0": "init_altitude_ft = 104007.0\ninit_alpha_deg = 2.0"})
    sc, digest = load_scenario(_write(tmp_path, text))
    assert len(digest) == 64
    p = sc.components["plant"].si_parameters()
    assert p["init_altitude_m"] == pytest.approx(104007.0 * FT, rel=1e-15)
    assert p["init_alpha_rad"] == pytest.approx(2.0 * DEG, rel=1e-15)
    tol = sc.master.si_tolerances()
    assert tol["plant.alpha_rad"] == (1e-6, pytest.approx(1e-4 * DEG, rel=1e-15))
    assert tol["plant.mach"] == (None, 1e-5)


def test_event_values_in_thesis_units(tmp_path):
    text = _mutate({'variable = "controller.mach_ref"\naction = "set"\nvalue = 8.89':
                    'variable = "controller.gamma_ref_rad"\naction = "set"\nvalue = 0.5\nunit = "deg"'})
    sc, _ = load_scenario(_write(tmp_path, text))
    assert math.isclose(sc.events[0].si_value(), 0.5 * DEG, rel_tol=1e-15)


def test_checks_against_the_fmus_report_every_mismatch(tmp_path):
    """check_against_fmus with the variables of the FMUs' model descriptions (here as a table:
    the real FMUs are checked in test_run.py)."""
    text = _mutate({'to = "plant.elevator_rad"': 'to = "plant.fuel_air_ratio_cmd"',
                    'from = "plant.mach"': 'from = "plant.mach_number"',
                    "[outputs]": '[master.tolerances]\n"plant.alpha_rad" = { atol = 1e-6 }\n\n[outputs]'})
    sc, _ = load_scenario(_write(tmp_path, text))
    variables = {
        "plant": {"elevator_rad": ("input", "Real"), "fuel_air_ratio": ("input", "Real"),
                  "mach": ("output", "Real"), "alpha_rad": ("output", "Real"),
                  "flight_path_angle_rad": ("output", "Real"), "pitch_rate_rad_s": ("output", "Real"),
                  "altitude_m": ("output", "Real"), "eta1_m": ("output", "Real"), "eta2_m": ("output", "Real"),
                  "eta3_m": ("output", "Real"), "init_mode": ("parameter", "Integer"),
                  "init_mach": ("parameter", "Real"), "init_altitude_m": ("parameter", "Real")},
        "actuator": {"elevator_rad": ("output", "Real"), "fuel_air_ratio": ("output", "Real"),
                     "elevator_cmd_rad": ("input", "Real"), "fuel_air_ratio_cmd": ("input", "Real")},
        "controller": {n: ("input", "Real") for n in ("mach", "flight_path_angle_rad", "alpha_rad",
                                                       "pitch_rate_rad_s", "altitude_m", "eta1_m", "eta2_m",
                                                       "eta3_m", "elevator_rad", "fuel_air_ratio", "mach_ref")}
        | {"elevator_cmd_rad": ("output", "Real"), "fuel_air_ratio_cmd": ("output", "Real"),
           "alpha_ref_rad": ("output", "Real"), "q_ref_rad_s": ("output", "Real"), "flags": ("output", "Integer"),
           "limit_flags": ("output", "Integer"), "variant": ("parameter", "Integer")}
        | {n: ("output", "Real") for n in ("mach_ref_shaped", "gamma_ref_shaped_rad", "d_mach_1_s",
                                            "d_gamma_rad_s", "d_q_rad_s2", "phi_upper_bound")},
    }
    with pytest.raises(ScenarioError) as info:
        check_against_fmus(sc, variables, "s.toml")
    problems = info.value.problems
    joined = "\n".join(problems)
    assert "connections[0].to='plant.fuel_air_ratio_cmd': component 'plant' has no variable" in joined
    assert "connections[2].from='plant.mach_number': component 'plant' has no variable 'mach_number'" in joined
    assert "similar: ['mach']" in joined
    # the tolerance's variable exists: not a problem
    assert not any("tolerances" in p for p in problems)
