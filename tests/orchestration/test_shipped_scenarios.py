"""Every shipped scenario validates (schema and cross-field checks; against the FMUs in test_run)."""
from __future__ import annotations

from pathlib import Path

import pytest

from orchestration.scenario import load_scenario

SCENARIOS = sorted((Path(__file__).resolve().parents[2] / "scenarios").glob("*.toml"))


def test_there_are_shipped_scenarios():
    names = {p.stem for p in SCENARIOS}
    assert {"thesis_mach_tracking", "trim_hold", "thesis_gains", "lqr_baseline",
            "zero_dynamics"} <= names


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_shipped_scenario_validates(path):
    sc, digest = load_scenario(path)
    assert sc.scenario.name == path.stem
    assert len(digest) == 64


# ---------------------------------------------------------------------------------------
# the documented [master] defaults run every shipped scenario
#: the shipped scenarios of a single run (not the campaigns, not the manoeuvre battery)
SINGLE_RUNS = [p for p in SCENARIOS if "campaign" not in p.stem and not p.stem.startswith("manoeuvre_")]
WINDOW_S = 60.0
#: runs that end inside the window by design (README): the zero-dynamics law drives the phi
#: command past the input limit 1.1 at about 0.89 s, and the plant refuses the step
EXPECTED_STOP = {"zero_dynamics": ("fuel_air_ratio=", "outside the allowed range [0.1, 1.1]")}


def _with_default_master(path: Path, tmp_path: Path) -> Path:
    """``path`` with its [master] table replaced by the defaults, cut to its first 60 s; an
    event after the cut is moved to the middle of the window (the thesis's Mach command at
    1800 s then falls in it)."""
    import tomllib

    from orchestration.scenario_toml import scenario_to_toml
    from orchestration.scenario import MasterSettings, Scenario
    d = tomllib.loads(path.read_text())
    d.pop("master", None)
    d.pop("campaign", None)
    stop = min(d["scenario"]["stop_time_s"], WINDOW_S)
    d["scenario"]["stop_time_s"] = stop
    for e in d.get("events", []):
        if e["time_s"] + e.get("duration_s", 0.0) > stop:
            e["time_s"] = stop / 2.0
    sc = Scenario.model_validate(d)
    assert sc.master == MasterSettings()
    out = tmp_path / f"{path.stem}_default_master.toml"
    out.write_text(scenario_to_toml(sc))
    return out


#: the sensor scenario's 60 s take about 20 s (its noise, a new sample every 10 ms, keeps the steps
#: short with its own tolerances too); the others about 15 s together
_SLOW = {"thesis_mach_tracking_sensors"}


@pytest.mark.integration
@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow) if p.stem in _SLOW else p
                                  for p in SINGLE_RUNS], ids=[p.stem for p in SINGLE_RUNS])
def test_the_default_master_runs_the_scenario(path, tmp_path, hsv_fmu_dir):
    """Validated against the FMUs and run for its first 60 s with the documented defaults of
    [master]: the default error norm monitors the plant's outputs only (the controller's
    commands and the sensor's measurements jump at events and noise samples; the actuators'
    positions follow them), so no event drives the step to h_min."""
    from orchestration.results import load_results
    from orchestration.composition import validate_scenario
    from orchestration.run import run_scenario
    sc_path = _with_default_master(path, tmp_path)
    sc, _ = validate_scenario(sc_path, hsv_fmu_dir)
    res = run_scenario(sc_path, tmp_path / "out", fmu_dir=hsv_fmu_dir, progress=False)
    monitored = res.metadata["master"]["monitored"]
    plants = {n for n, c in sc.components.items() if c.fmu in ("plant", "cdm_plant")}
    assert monitored and {m.split(".")[0] for m in monitored} == plants, monitored
    assert monitored == sorted({c.source for c in sc.connections if c.source.split(".")[0] in plants})
    if path.stem in EXPECTED_STOP:
        assert not res.completed and all(f in res.stop_reason for f in EXPECTED_STOP[path.stem]), res.stop_reason
        assert res.metadata["end_time_s"] > 0.8
    else:
        assert res.completed, res.stop_reason
        data, _ = load_results(tmp_path / "out")
        assert data["time_s"][-1] == pytest.approx(sc.scenario.stop_time_s, abs=1e-9)
