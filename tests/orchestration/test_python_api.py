"""The Python API (orchestration.api): the worked example of docs/python_api.md runs, and the
records, overrides, units and campaign loading behave as documented."""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from orchestration import api
from orchestration.scenario import ScenarioError

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "python_api.md"


def _example() -> str:
    text = DOC.read_text().split("<!-- recipe: python-api -->", 1)[1]
    return text.split("```python", 1)[1].split("```", 1)[0]


@pytest.mark.integration
def test_the_documented_example_runs_and_prints_what_the_doc_shows(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    exec(compile(_example(), str(DOC), "exec"), {"__name__": "__doc_example__"})
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("True stop time reached") and "x real time" in out[0]
    climbed = float(re.search(r"climbed (\d+) ft", out[1]).group(1))
    assert abs(climbed - 4633) < 50  # the doc's figure
    assert float(out[2].split("=")[1]) < 1e-4


@pytest.mark.integration
def test_a_run_is_a_structured_array_with_units_and_a_typed_record(tmp_path):
    run = api.run_scenario("trim_hold", tmp_path / "th", scenario__stop_time_s=2.0)
    assert run.record.completed and run.record.stop_reason == "stop time reached"
    assert run.record.end_time_s == 2.0 and run.record.statistics.accepted_steps > 0
    assert run.columns[0] == "time_s" and "plant.altitude_m" in run.columns
    assert run.units["plant.altitude_m"] == "m" and run.units["plant.alpha_rad"] == "rad"
    assert run.units["plant.mach"] == "1" and run.units["time_s"] == "s"
    assert (tmp_path / "th" / "scenario.toml").read_text().count("stop_time_s = 2.0") == 1
    frame = run.to_pandas()
    assert list(frame.index[:2]) == list(run.data["time_s"][:2]) and "plant.mach" in frame.columns
    back = api.load_results(tmp_path / "th")
    assert np.array_equal(back.data["plant.mach"], run.data["plant.mach"])


def test_a_wrong_override_is_refused_by_its_name(tmp_path):
    with pytest.raises(ScenarioError, match="stop_tme_s"):
        api.run_scenario("trim_hold", tmp_path / "bad", scenario__stop_tme_s=2.0)
    with pytest.raises(ScenarioError, match="no shipped scenario"):
        api.run_scenario("no_such_scenario", tmp_path / "none")


def test_load_campaign_reads_rows_with_null_as_nan(tmp_path):
    from orchestration.campaign_store import json_row
    rows = [{"case_id": 1, "status": "passed", "passed": True, "end_time_s": 10.0, "param.k": 0.5},
            {"case_id": 0, "status": "error", "passed": False, "end_time_s": math.nan, "param.k": 0.7}]
    (tmp_path / "cases.jsonl").write_text("".join(json_row(r) + "\n" for r in rows))
    assert "NaN" not in (tmp_path / "cases.jsonl").read_text()  # strict JSON
    (tmp_path / "summary.json").write_text(json.dumps({"cases_done": 2}))
    camp = api.load_campaign(tmp_path)
    assert list(camp.cases["case_id"]) == [0, 1] and math.isnan(camp.cases["end_time_s"][0])
    assert camp.cases["passed"].dtype == np.bool_ and camp.summary == {"cases_done": 2}
    assert camp.to_pandas().loc[1, "param.k"] == 0.5
    with pytest.raises(Exception, match="not a campaign folder"):
        api.load_campaign(tmp_path / "nothing")
