"""The CLI table test: ``hsv-cosim validate`` on mutations of ``scenarios/trim_hold.toml``.

A user's mistake gives exit status 2 and, per problem, ONE line naming the file, the key or the
variable, the value and what is allowed -- never a traceback (an exception escaping ``main``
fails the test).  The table is the schema's error table of ``test_scenario.py`` (every entry,
here through the command line) plus the mistakes only the FMUs' model descriptions reveal
(``validate`` checks against them by default; ``--schema-only`` skips them), and a list of
variations that must be accepted (nothing refused that is right)."""
from __future__ import annotations

from pathlib import Path

import pytest

from orchestration import cli

from test_scenario import ERROR_TABLE  # noqa: E402 (pytest puts this folder on sys.path)

ROOT = Path(__file__).resolve().parents[2]
BASE = (ROOT / "scenarios" / "trim_hold.toml").read_text()
pytestmark = pytest.mark.integration

_EVENT = '[[events]]\ntime_s = {t}\nvariable = "{var}"\naction = "{action}"\nvalue = {value}\n{extra}\n[master]'


def _event(var: str, t: float = 10.0, action: str = "set", value: str = "1.0", extra: str = "") -> dict[str, str]:
    return {"[master]": _EVENT.format(t=t, var=var, action=action, value=value, extra=extra)}


# (change to trim_hold.toml, fragments that the one line must contain: key/variable, value, what is allowed)
FMU_ERROR_TABLE = [
    # no coercion: the TOML value's type against the FMI type of the parameter
    ({"init_mach = 8.89": 'init_mach = 8.89\nflexible = "false"'},
     ["components.plant.parameters.flexible='false'", "plant.flexible is a Boolean parameter", "allowed true or false"]),
    ({"init_mode = 0": "init_mode = 0.7"},
     ["components.plant.parameters.init_mode=0.7", "Integer parameter", "allowed an integer (no decimal point)"]),
    ({"init_mode = 0": "init_mode = true"},
     ["components.plant.parameters.init_mode=true", "Integer parameter", "allowed an integer"]),
    ({"init_mach = 8.89": "init_mach = true"},
     ["components.plant.parameters.init_mach=true", "Real parameter", "allowed a number"]),
    ({"init_mach = 8.89": 'init_mach = "8.89"'},
     ["components.plant.parameters.init_mach='8.89'", "Real parameter", "allowed a number"]),
    ({"variant = 0": "variant = 0\nsaturation_aware = 1"},
     ["components.controller.parameters.saturation_aware=1", "Boolean parameter", "allowed true or false"]),
    ({"init_mach = 8.89": "init_mach = 8.89\nvehicle_parameters_json = 5"},
     ["components.plant.parameters.vehicle_parameters_json=5", "String parameter", "allowed a string in quotes"]),
    ({"variant = 0": "variant = 0\nobserver_init_deg = 1.0"},
     ["components.controller.parameters.observer_init_deg (in SI: observer_init_rad): component 'controller' has "
      "no variable 'observer_init_rad'"]),
    ({"init_mach = 8.89": "init_mach = 8.89\ninit_machh = 8.9"},
     ["components.plant.parameters.init_machh: component 'plant' has no variable 'init_machh'", "similar: ["]),
    ({"init_mach = 8.89": "init_mach = 8.89\nmach = 8.9"},
     ["components.plant.parameters.mach is a output", "allowed: a parameter"]),
    # events: inputs or tunable parameters after the start; types they can set
    (_event("actuator.elevator_bandwidth_rad_s", value="30.0"),
     ["events[1].variable='actuator.elevator_bandwidth_rad_s'", "variability='fixed'",
      "allowed: an input, a tunable parameter, or a 'set' at the start time"]),
    (_event("plant.mach", value="9.0"),
     ["events[1].variable='plant.mach' is a output", "allowed: an input or a parameter"]),
    (_event("controller.limit_aware", t=0.0, value="1.0"),
     ["events[1].variable='controller.limit_aware' is a Boolean", "allowed: a Real or Integer variable",
      "components.controller.parameters"]),
    ({"variant = 0\n": ""} | _event("controller.variant", t=0.0, value="0.5"),
     ["events[1].variable='controller.variant' is an Integer", "whole value", "value=0.5"]),
    ({'action = "set"\nvalue = 8.89': 'action = "set"\nvalue = 8.89\nunit = "deg"'},
     ["events[0]: unit='deg' converts to '_rad'", "'controller.mach_ref' has no unit"]),
    # connections, monitored, outputs: what can be exchanged, monitored, recorded
    ({'from = "plant.mach"\nto = "controller.mach"': 'from = "plant.stop_code"\nto = "controller.mach"'},
     ["connections[2].from='plant.stop_code' is Integer", "allowed: a Real variable"]),
    ({'to = "plant.elevator_rad"': 'to = "plant.init_alpha_rad"'},
     ["connections[0].to='plant.init_alpha_rad' is a parameter", "allowed: an input"]),
    ({'monitored = ["plant.mach"': 'monitored = ["plant.init_mach"'},
     ["master.monitored: 'plant.init_mach' is a Real parameter", "allowed: a Real output"]),
    ({'variables = ["plant.mach",': 'variables = ["plant.mach", "plant.stop_reason",'},
     ["outputs.variables: 'plant.stop_reason' is a String", "allowed: Real, Integer or Boolean"]),
    ({'monitored = ["plant.mach", "plant.flight_path_angle_rad", "plant.alpha_rad", "plant.pitch_rate_rad_s"]\n':
      '[master.tolerances]\n"controller.elevator_cmd_rad" = { atol = 1e-6 }\n'},
     ["master.tolerances.'controller.elevator_cmd_rad'", "not monitored by default", "plant.mach",
      "name it in master.monitored"]),
    # the ranges the FMUs declare
    ({"init_mach = 8.89": "init_mach = 12.5"},
     ["components.plant.parameters.init_mach=12.5", "allowed [8, 12] (the range the FMU declares)"]),
    ({"init_altitude_ft = 104007.0": "init_altitude_ft = 150000.0"},
     ["components.plant.parameters.init_altitude_ft=150000.0 (45720 m)", "allowed [25908, 41148]"]),
    (_event("controller.k2_1_s", value="-1.0"),
     ["events[1].value=-1.0", "'controller.k2_1_s'", "allowed [0, inf]"]),
    # bounded resources: rows x columns
    ({"interval_s = 0.1": "interval_s = 1e-5"},
     ["outputs: 6000001 rows x 23 columns", "1.38e+08 values", "allowed at most 1e+08"]),
    # the plant's start and the FMU files
    ({"init_altitude_ft = 104007.0": "init_altitude_ft = 120000.0"},
     ["components.plant.parameters (init_mach=8.89, init_altitude_ft=120000.0", "cannot be trimmed",
      "fuel_air_ratio > 1.1", "highest trimmable altitude at M 8.89 is 112,192 ft"]),
    ({'fmu = "actuator"': 'fmu = "missing/Actuator.fmu"'},
     ["components.actuator.fmu='missing/Actuator.fmu': no such file"]),
]

# variations that are right and must be accepted (a number given as an integer is a number)
ACCEPTED = [
    {"stop_time_s = 60.0": "stop_time_s = 60"},
    {"init_altitude_ft = 104007.0": "init_altitude_ft = 104007"},
    {"value = 8.89": "value = 9"},
    {"init_mach = 8.89": "init_mach = 8.89\nflexible = true"},
    {"variant = 0": "variant = 1"},
    _event("controller.k1_1_s", action="step", value="0.5"),
    _event("controller.gamma_ref_rad", action="ramp", value="0.1", extra='unit = "deg"\nduration_s = 5.0'),
    {'mode = "variable"': 'mode = "fixed"\nfixed_step_s = 1e-3'},
    {'monitored = ["plant.mach", "plant.flight_path_angle_rad", "plant.alpha_rad", "plant.pitch_rate_rad_s"]\n': ""},
    {'file = "results"': 'file = "results"\nformats = ["csv"]'},
]


def _write(tmp_path: Path, changes: dict[str, str], name: str = "s.toml") -> Path:
    text = BASE
    for a, b in changes.items():
        assert a in text, a
        text = text.replace(a, b, 1)
    p = tmp_path / name
    p.write_text(text)
    return p


def _validate(path: Path, fmu_dir: Path, capsys, *extra: str) -> tuple[int, list[str], str]:
    code = cli.main(["validate", str(path), "--fmu-dir", str(fmu_dir), *extra])
    out = capsys.readouterr()
    assert "Traceback" not in out.err + out.out
    return code, [line for line in out.err.splitlines() if line.strip()], out.out


def _one_pointed_line(path: Path, lines: list[str], fragments: list[str]) -> None:
    assert len(lines) == 1, lines
    (line,) = lines
    assert line.startswith(f"hsv-cosim validate: {path}: "), line  # the command and the file
    for f in fragments:
        assert f in line, (f, line)


@pytest.mark.parametrize("changes, fragments", FMU_ERROR_TABLE, ids=[str(i) for i in range(len(FMU_ERROR_TABLE))])
def test_mistakes_the_fmus_reveal(tmp_path, hsv_fmu_dir, capsys, changes, fragments):
    path = _write(tmp_path, changes)
    code, lines, _ = _validate(path, hsv_fmu_dir, capsys)
    assert code == 2
    _one_pointed_line(path, lines, fragments)


#: entries of the schema table that are one mistake with two consequences (two lines)
_TWO_PROBLEMS = {i for i, (changes, _) in enumerate(ERROR_TABLE) if "stop_time_s = 1e9" in changes.values()}


@pytest.mark.parametrize("changes, fragments", ERROR_TABLE, ids=[str(i) for i in range(len(ERROR_TABLE))])
def test_the_schema_table_through_the_command_line(tmp_path, hsv_fmu_dir, capsys, changes, fragments):
    path = _write(tmp_path, changes)
    code, lines, _ = _validate(path, hsv_fmu_dir, capsys)
    assert code == 2
    i = ERROR_TABLE.index((changes, fragments))
    if i in _TWO_PROBLEMS:  # 1e10 rows and 1e13 smallest steps: both are named
        assert len(lines) == 2 and all(line.startswith(f"hsv-cosim validate: {path}: ") for line in lines)
        assert any(all(f in line for f in fragments) for line in lines), lines
    else:
        _one_pointed_line(path, lines, fragments)


@pytest.mark.parametrize("changes", ACCEPTED, ids=[str(i) for i in range(len(ACCEPTED))])
def test_right_variations_are_accepted(tmp_path, hsv_fmu_dir, capsys, changes):
    path = _write(tmp_path, changes)
    code, lines, out = _validate(path, hsv_fmu_dir, capsys)
    assert code == 0 and lines == [], lines
    assert out.startswith(f"{path}: valid (against the FMUs' model descriptions;")


def test_schema_only_skips_the_fmus(tmp_path, hsv_fmu_dir, capsys):
    """``--schema-only`` does not read the FMUs: a Boolean given as a string passes it, and is
    refused by the default validation."""
    path = _write(tmp_path, {"init_mach = 8.89": 'init_mach = 8.89\nflexible = "false"'})
    code, lines, out = _validate(path, hsv_fmu_dir, capsys, "--schema-only")
    assert code == 0 and out.startswith(f"{path}: valid (schema only;")
    code, lines, _ = _validate(path, hsv_fmu_dir, capsys)
    assert code == 2 and "flexible='false'" in lines[0]


def test_every_problem_of_a_file_is_one_line_each(tmp_path, hsv_fmu_dir, capsys):
    """Schema problems stop before the FMUs; the FMU and start problems come all at once."""
    path = _write(tmp_path, {"init_mode = 0": "init_mode = 0.7", "init_mach = 8.89": 'init_mach = 8.89\nflexible = "no"',
                             'monitored = ["plant.mach"': 'monitored = ["plant.init_mach"'})
    code, lines, _ = _validate(path, hsv_fmu_dir, capsys)
    assert code == 2 and len(lines) == 3, lines
    joined = "\n".join(lines)
    for key in ("parameters.init_mode=0.7", "parameters.flexible='no'", "master.monitored: 'plant.init_mach'"):
        assert key in joined
