"""The envelope on the command line: ``hsv-cosim envelope``, the untrimmable start of a scenario
(``validate``/``run`` exit 2 with the reason), ``linearize`` on the boundary and the sampled range
of ``cdm-validate``.  Through ``orchestration.cli.main`` with the real models."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from orchestration.tools import cdm_fit as cdm_fit_tool
from hsv_components.operating_points.envelope import load_envelope, mach_limits
from hsv_components.units import FT
from orchestration import cli
from orchestration.composition import initial_condition_problems
from orchestration.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))


def _strict(text: str):
    def refuse(name):
        raise AssertionError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=refuse)


def test_envelope_json_and_output_folder(tmp_path, capsys):
    out = tmp_path / "env"
    assert cli.main(["envelope", "--json", "-o", str(out)]) == 0
    cap = capsys.readouterr()
    data = _strict(cap.out)
    assert len(data["machs"]) == 17 and len(data["altitudes_ft"]) == 21
    assert data["wall_time_s"] < 60.0
    top = {row["mach"]: row for row in data["per_mach"]}
    assert top[8.0]["limit_above"] == "thermal choking"
    assert top[10.0]["limit_above"] == "fuel_air_ratio > 1.1"
    assert 110_000.0 < top[10.0]["max_trim_altitude_ft"] < 113_000.0
    assert _strict((out / "envelope.json").read_text()) == data
    png = (out / "envelope.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    assert "written:" in cap.err


def test_envelope_table(capsys):
    assert cli.main(["envelope"]) == 0
    out = capsys.readouterr().out
    assert "Trimmable envelope of the truth model" in out
    shipped = load_envelope()
    lim = shipped.limits_at(9.0)
    line = next(row for row in out.splitlines() if row.strip().startswith("9.00 "))
    assert f"{lim.max_trim_altitude_m / FT:,.0f}" in line and "fuel_air_ratio > 1.1" in line
    assert f"{lim.ceiling(0.1).altitude_m / FT:,.0f}" in line
    assert "the shipped table hsv_components/data/envelope.json agrees" in out


def test_envelope_help_describes_every_option(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["envelope", "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    for option in ("--json", "-o DIR, --output DIR", "--write"):
        assert option in text
    assert "strict JSON" in text and "envelope.png" in text and "hsv_components/data/envelope.json" in text


@pytest.fixture()
def high_start(tmp_path) -> Path:
    """scenarios/trim_hold.toml started at 120,000 ft, where no trim exists."""
    text = (ROOT / "scenarios" / "trim_hold.toml").read_text()
    assert "init_altitude_ft = 104007.0" in text
    path = tmp_path / "trim_hold_120kft.toml"
    path.write_text(text.replace("init_altitude_ft = 104007.0", "init_altitude_ft = 120000.0"))
    return path


@pytest.mark.parametrize("command", ["validate", "run"])
def test_untrimmable_start_exits_2_with_the_reason(high_start, tmp_path, capsys, command):
    extra = ["-o", str(tmp_path / "out"), "--quiet"] if command == "run" else []
    assert cli.main([command, str(high_start), *extra]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert str(high_start) in err
    assert "init_altitude_ft=120000.0" in err
    assert "fuel_air_ratio > 1.1" in err
    h = mach_limits(8.89, phi_margins=(0.0,)).max_trim_altitude_m
    assert f"the highest trimmable altitude at M 8.89 is {h / FT:,.0f} ft ({h:,.1f} m)" in err
    assert not (tmp_path / "out").exists()  # refused before anything ran


def test_shipped_scenarios_start_on_a_trim(capsys):
    for path in SCENARIOS:
        sc, _ = load_scenario(path)
        assert initial_condition_problems(sc) == [], path.name
    assert cli.main(["validate", str(ROOT / "scenarios" / "trim_hold.toml")]) == 0
    assert ": valid (" in capsys.readouterr().out


def test_linearize_on_the_highest_trim(capsys):
    """At the highest trimmable altitude at M 9 phi is on its limit: linearize succeeds with a
    one-sided difference in phi and says so."""
    h = mach_limits(9.0, phi_margins=(0.0,)).max_trim_altitude_m
    assert cli.main(["linearize", "--mach", "9", "--altitude-ft", repr(h / FT), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["trim"]["fuel_air_ratio"] == pytest.approx(1.1, abs=1e-6)
    assert d["one_sided_differences"] == {"fuel_air_ratio": "backward"}
    assert d["short_period_rad_s"] and d["short_period_rad_s"][0] > 0.0
    assert cli.main(["linearize", "--mach", "9", "--altitude-ft", repr(h / FT)]) == 0
    assert "one-sided differences (on the edge of the model's domain): fuel_air_ratio backward" in \
        capsys.readouterr().out


def test_cdm_validate_states_the_sampled_range(capsys):
    assert cli.main(["cdm-validate", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    rng = res["sampled_altitude_range"]
    assert rng["lowest_altitude_ft"] == pytest.approx(85_000.0)
    assert rng["highest_altitude_ft"] == pytest.approx(112_500.0)
    assert "fuel_air_ratio > 1.1" in rng["why"] and "thermal choking at M 8" in rng["why"]
    assert "trimmable envelope" in rng["why"]
    bands = {b["mach"]: b for b in res["altitude_bands"]}
    assert bands[8.0]["limit_above"] == "thermal choking"
    assert bands[10.0]["limit_above"] == "fuel_air_ratio > 1.1"
    cdm_fit_tool.print_table(res)  # the text of 'hsv-cosim cdm-validate'
    text = capsys.readouterr().out
    assert "trims sampled at 85,000-112,500 ft, not up to 135,000 ft" in text
    assert "(above: thermal choking)" in text


@pytest.mark.parametrize("command, shipped", [("envelope", "envelope.json"), ("calibrate", "calibration.json"),
                                              ("cdm-fit", "cdm_coefficients.json")])
def test_write_refuses_to_overwrite_shipped_data_without_force(command, shipped, capsys):
    from pathlib import Path
    data = Path(__file__).resolve().parents[2] / "hsv_components" / "data" / shipped
    before = data.read_bytes()
    assert cli.main([command, "--write"]) == 2
    err = capsys.readouterr().err
    assert "--write overwrites the shipped" in err and shipped in err and "--force" in err
    assert data.read_bytes() == before
