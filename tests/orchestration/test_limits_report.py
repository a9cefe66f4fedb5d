"""Commands the vehicle cannot fly are flown to the limit and reported (issue 10, item 3).

Through the co-simulation master and the real FMUs: a Mach command beyond the envelope is
limited to it, an acceleration the engine cannot finish in the time given ends thrust-limited,
and both say so in the run's metadata (``"limits"``) and in the command line's summary.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from orchestration import cli
from orchestration.limits_report import limits_lines, limits_summary
from orchestration.results import load_results
from orchestration.run import run_scenario

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fmus")


def _scenario(tmp_path: Path, base: str, changes: dict[str, str]) -> Path:
    text = (ROOT / "scenarios" / base).read_text()
    for a, b in changes.items():
        assert a in text, a
        text = text.replace(a, b)
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_a_mach_command_beyond_the_envelope_is_limited_and_reported(tmp_path, fmu_dir):
    sc = _scenario(tmp_path, "trim_hold.toml", {"stop_time_s = 60.0": "stop_time_s = 20.0",
                                                "value = 8.89": "value = 12.5",
                                                '"controller.flags",': '"controller.flags", "controller.mach_command_limited",'})
    res = run_scenario(sc, tmp_path / "out", fmu_dir=fmu_dir, progress=False)
    assert res.completed, res.stop_reason
    data, meta = load_results(tmp_path / "out")
    assert np.all(data["controller.mach_command_limited"][1:] == 11.95)
    lim = meta["limits"]["controller"]
    assert "MACH_COMMAND_LIMITED" in lim["at_end"]
    assert any("outside the envelope's Mach range" in m for m in lim["not_reached"])
    # the shaped reference ramps at its rate limit, the vehicle accelerates and stays in the envelope
    assert data["controller.mach_ref_shaped"][-1] > 8.89 + 0.05
    assert data["plant.mach"][-1] > 8.89


def test_an_acceleration_the_engine_cannot_finish_is_reported_thrust_limited(tmp_path, fmu_dir, capsys):
    sc = _scenario(tmp_path, "thesis_mach_tracking.toml", {"stop_time_s = 2200.0": "stop_time_s = 60.0",
                                                          "time_s = 1800.0": "time_s = 59.0",
                                                          "value = 9.5": "value = 10.5"})
    assert cli.main(["run", str(sc), "-o", str(tmp_path / "out"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "command not reached at the end: THRUST_LIMITED" in out
    data, meta = load_results(tmp_path / "out")
    lim = meta["limits"]["controller"]
    assert "THRUST_LIMITED" in lim["at_end"] and lim["active"]["THRUST_LIMITED"]["duration_s"] > 30.0
    # flown at the limit: phi at 1.1, the flight path held, the vehicle accelerating
    assert data["actuator.fuel_air_ratio"][-1] == pytest.approx(1.1, abs=1e-9)
    assert abs(np.degrees(data["plant.flight_path_angle_rad"][-1])) < 0.01
    assert data["plant.mach"][-1] > data["plant.mach"][0] + 0.1


def test_the_summary_of_recorded_flags():
    """limits_summary on hand-made columns: durations, first/last times, the end state."""
    t = np.arange(0.0, 5.0, 1.0)
    from hsv_components.control.limit_aware import LimitFlag
    f = np.array([0, int(LimitFlag.CEILING_ACTIVE), int(LimitFlag.CEILING_ACTIVE | LimitFlag.THRUST_LIMITED),
                  int(LimitFlag.CEILING_ACTIVE), int(LimitFlag.CEILING_ACTIVE)], dtype=float)
    s = limits_summary({"time_s": t, "c.limit_flags": f}, ["c", "absent"])
    assert list(s) == ["c"]
    assert s["c"]["active"]["CEILING_ACTIVE"] == {"duration_s": 3.0, "first_s": 1.0, "last_s": 4.0}
    assert s["c"]["active"]["THRUST_LIMITED"]["duration_s"] == 1.0
    assert s["c"]["at_end"] == ["CEILING_ACTIVE"]
    lines = limits_lines(s)
    assert lines[0].startswith("c: limits active: CEILING_ACTIVE 3.0 s")
    assert "levelled off" in lines[1]
