"""Robustness campaigns: the [campaign] schema, the plan, and real campaigns through the real FMUs
(local process pool, resume after an interruption, a Dask LocalCluster, Ctrl-C, plots)."""
from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from orchestration.campaign import (VOLATILE_FIELDS, CampaignError, CasePlan, CaseTask, load_cases, run_campaign,
                                    run_case, sample_plan)
from orchestration.campaign_schema import campaign_fmu_problems
from orchestration.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parents[2]

#: thesis_mach_tracking shortened to 5 s (the 9.5 command at 3 s)
_SHORT = {"stop_time_s = 2200.0": "stop_time_s = 5.0", "time_s = 1800.0": "time_s = 3.0"}

#: 4 cases: lift and moment multipliers, an initial altitude error; alpha within 0.5 deg of
#: alpha_r from 1 s fails for some of them (peak errors 0.3 .. 0.9 deg, measured)
CAMPAIGN = """
[campaign]
cases = 4
seed = 7
keep_sample = 1

[[campaign.dispersions]]
parameter = "plant.lift_multiplier"
distribution = "truncated_normal"
mean = 1.0
std = 0.05
low = 0.85
high = 1.15

[[campaign.dispersions]]
parameter = "plant.init_altitude_ft"
distribution = "normal"
mean = 0.0
std = 500.0
apply = "add"

[[campaign.criteria]]
kind = "completed"
name = "completed"

[[campaign.criteria]]
kind = "band"
name = "alpha_track"
variable = "plant.alpha_rad"
reference = "controller.alpha_ref_rad"
# tight enough that some of the 4 cases fail (peak |alpha - alpha_r| 0.23-0.38 deg in the first
# seconds of the limit-aware law's Mach step): the bookkeeping of both outcomes is tested
tolerance = 0.35
unit = "deg"
from_time_s = 1.0

[[campaign.criteria]]
kind = "max_duration"
name = "phi_full"
variable = "actuator.fuel_air_ratio"
op = ">="
value = 1.0999
max_s = 10.0
"""


def _scenario_text(campaign: str = CAMPAIGN, changes: dict[str, str] | None = None) -> str:
    text = (ROOT / "scenarios" / "thesis_mach_tracking.toml").read_text()
    for a, b in {**_SHORT, **(changes or {})}.items():
        assert a in text
        text = text.replace(a, b)
    return text + campaign


def _write(tmp_path: Path, text: str, name: str = "camp.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _stable(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in VOLATILE_FIELDS} for r in rows]


# ---------------------------------------------------------------------------------------
# schema (no FMU)
@pytest.mark.parametrize("snippet, message", [
    ('[[campaign.dispersions]]\nparameter = "plant.drag_multiplier"\ndistribution = "normal"\nmean = 1.0\n',
     r"campaign.dispersions.2: distribution='normal' needs mean, std; missing std"),
    ('[[campaign.dispersions]]\nparameter = "plant.drag_multiplier"\ndistribution = "normal"\nmean = 1.0\nstd = -0.1\n',
     r"std=-0.1: allowed std > 0"),
    ('[[campaign.dispersions]]\nparameter = "plant.drag_multiplier"\ndistribution = "uniform"\nlow = 1.1\nhigh = 0.9\n',
     r"low=1.1, high=0.9: allowed low < high"),
    ('[[campaign.dispersions]]\nparameter = "plant.drag_multiplier"\ndistribution = "truncated_normal"\n'
     'mean = 1.3\nstd = 0.1\nlow = 0.9\nhigh = 1.1\n', r"mean=1.3: a truncated normal needs low <= mean <= high"),
    ('[[campaign.dispersions]]\nparameter = "plant.drag_multiplier"\ndistribution = "uniform"\nlow = 0.9\n'
     'high = 1.1\nmean = 1.0\n', r"distribution='uniform' takes low, high, not mean"),
    ('[[campaign.dispersions]]\nparameter = "plant.drag_multiplier"\ndistribution = "lognormal"\nmean = 1.0\n',
     r"campaign.dispersions.2.distribution: Input should be 'normal', 'uniform' or 'truncated_normal' "
     r"\(value 'lognormal'\)"),
    ('[[campaign.dispersions]]\nparameter = "plant.drag_multiplier"\ndistribution = "normal"\nmean = 1.0\n'
     'std = 0.1\nsigma = 0.1\n', r"campaign.dispersions.2.sigma: unknown key \(not part of the schema\) \(value 0.1\)"),
    ('[[campaign.dispersions]]\nparameter = "plnt.drag_multiplier"\ndistribution = "normal"\nmean = 1.0\nstd = 0.1\n',
     r"campaign.dispersions\[2\].parameter='plnt.drag_multiplier': no component 'plnt'"),
    ('[[campaign.dispersions]]\nparameter = "plant.init_altitude_m"\ndistribution = "normal"\nmean = 31700.0\n'
     'std = 10.0\n', r"campaign.dispersions\[2\].parameter='plant.init_altitude_m': the same parameter "
     r"\(plant.init_altitude_m\) as campaign.dispersions\[1\]"),
    ('[[campaign.dispersions]]\nparameter = "plant.drag_multiplier"\ndistribution = "normal"\nmean = 0.0\n'
     'std = 0.1\napply = "add"\n', r"apply='add' needs the base value of plant.drag_multiplier in "
     r"components.plant.parameters \(a number\), found None"),
    ('[[campaign.criteria]]\nkind = "band"\nname = "m"\nvariable = "plant.mach"\ntarget = 10.5\n'
     'reference = "controller.mach_ref"\ntolerance = 0.01\n', r"give exactly one of target \(a value\) or reference"),
    ('[[campaign.criteria]]\nkind = "band"\nname = "m"\nvariable = "plant.mach"\ntarget = 10.5\ntolerance = 0.01\n'
     'from_time_s = 9.0\n', r"campaign.criteria\[3\] \(m\): the window \[9, 5\] s must lie in the run \[0, 5\] s"),
    ('[[campaign.criteria]]\nkind = "settling"\nname = "m"\n',
     r"campaign.criteria.3: Input tag 'settling' found using 'kind' does not match any of the expected tags"),
    ('[[campaign.criteria]]\nkind = "completed"\nname = "completed"\n',
     r"campaign.criteria\[3\].name='completed': used by campaign.criteria\[0\] too"),
    ('[[campaign.criteria]]\nkind = "max_duration"\nname = "sat"\nvariable = "actuator.fuel_air_ratio"\n'
     'op = ">="\nmax_s = 3.0\n', r"op='>=' needs a value"),
])
def test_a_bad_campaign_is_refused_naming_the_key_and_value(tmp_path, snippet, message):
    p = _write(tmp_path, _scenario_text(CAMPAIGN + "\n" + snippet))
    with pytest.raises(ScenarioError, match=message):
        load_scenario(p)


def test_every_problem_of_a_campaign_is_listed_at_once(tmp_path):
    bad = CAMPAIGN.replace("std = 0.05", "std = 0.0").replace("cases = 4", "cases = 0") \
        .replace('reference = "controller.alpha_ref_rad"', 'reference = "contrller.alpha_ref_rad"')
    with pytest.raises(ScenarioError) as err:
        load_scenario(_write(tmp_path, _scenario_text(bad)))
    text = str(err.value)
    assert "campaign.cases: Input should be greater than 0 (value 0)" in text
    assert "std=0.0: allowed std > 0" in text
    assert "camp.toml" in text and len(err.value.problems) == 2  # pydantic errors first, cross checks after
    with pytest.raises(ScenarioError, match=r"variable 'contrller.alpha_ref_rad': no component 'contrller'"):
        load_scenario(_write(tmp_path, _scenario_text(CAMPAIGN.replace(
            'reference = "controller.alpha_ref_rad"', 'reference = "contrller.alpha_ref_rad"'))))


def test_the_campaign_is_checked_against_the_fmu_variables(tmp_path):
    """Against model-description tables (what prepare() reads from the built FMUs)."""
    extra = ('\n[[campaign.dispersions]]\nparameter = "plant.init_mode"\ndistribution = "uniform"\nlow = 0.0\n'
             'high = 1.0\n\n[[campaign.dispersions]]\nparameter = "plant.mach"\ndistribution = "uniform"\n'
             'low = 0.0\nhigh = 1.0\n\n[[campaign.dispersions]]\nparameter = "plant.pitch_moment_multiplier"\n'
             'distribution = "uniform"\nlow = -0.5\nhigh = 1.5\n\n[[campaign.criteria]]\nkind = "band"\n'
             'name = "m"\nvariable = "plant.mach"\ntarget = 10.0\ntolerance = 0.1\nunit = "deg"\n')
    sc, _ = load_scenario(_write(tmp_path, _scenario_text(CAMPAIGN + extra)))
    variables = {
        "plant": {"lift_multiplier": ("parameter", "Real"), "init_altitude_m": ("parameter", "Real"),
                  "init_mode": ("parameter", "Integer"), "mach": ("output", "Real"),
                  "alpha_rad": ("output", "Real"), "pitch_moment_multiplier": ("parameter", "Real")},
        "controller": {"alpha_ref_rad": ("output", "Real")},
        "actuator": {"fuel_air_ratio": ("output", "Real")},
    }
    ranges = {"plant": {"pitch_moment_multiplier": (1e-300, None)}}
    probs = campaign_fmu_problems(sc, variables, ranges)
    assert "campaign.dispersions[2].parameter='plant.init_mode' is an Integer parameter, allowed: a Real parameter" in probs
    assert "campaign.dispersions[3].parameter='plant.mach' is a output, allowed: a parameter" in probs
    assert any("dispersions[4]" in p and "support [-0.5, 1.5] (SI) leaves the FMU's declared range" in p for p in probs)
    assert "campaign.criteria[3] (m): 'plant.mach': unit='deg' converts to '_rad' but the variable has no unit" in probs
    assert len(probs) == 4


# ---------------------------------------------------------------------------------------
# the plan (no FMU)
def _plan_scenario(tmp_path, seed=7, cases=4):
    text = _scenario_text(CAMPAIGN.replace("seed = 7", f"seed = {seed}").replace("cases = 4", f"cases = {cases}"))
    return load_scenario(_write(tmp_path, text, f"plan_{seed}_{cases}.toml"))[0]


def test_the_same_seed_gives_the_same_plan_and_another_seed_another(tmp_path):
    a = sample_plan(_plan_scenario(tmp_path, 7))
    b = sample_plan(_plan_scenario(tmp_path, 7))
    c = sample_plan(_plan_scenario(tmp_path, 8))
    assert [x.to_json() for x in a.cases] == [x.to_json() for x in b.cases]
    assert a.fingerprint == b.fingerprint != c.fingerprint
    assert all(x.values != y.values for x, y in zip(a.cases, c.cases))


def test_case_i_does_not_depend_on_how_many_cases_are_run(tmp_path):
    """--cases N runs the first N cases of the file's plan (and keeps its sample choice)."""
    sc = _plan_scenario(tmp_path, 7, cases=40)
    full = sample_plan(sc)
    few = sample_plan(sc, 5)
    assert [x.to_json() for x in few.cases] == [x.to_json() for x in full.cases[:5]]
    assert few.fingerprint == full.fingerprint  # the case count is not part of the fingerprint
    assert sum(c.sample for c in full.cases) == 1


def test_the_samples_follow_their_distributions(tmp_path):
    sc = _plan_scenario(tmp_path, 11, cases=4000)
    plan = sample_plan(sc)
    lift = np.array([c.values["plant.lift_multiplier"] for c in plan.cases])
    alt = np.array([c.values["plant.init_altitude_m"] for c in plan.cases])
    assert lift.min() >= 0.85 and lift.max() <= 1.15
    assert lift.mean() == pytest.approx(1.0, abs=0.003) and lift.std() == pytest.approx(0.05, rel=0.05)
    base_m = 104007.0 * 0.3048
    assert (alt - base_m).mean() == pytest.approx(0.0, abs=0.05 * 500 * 0.3048)
    assert (alt - base_m).std() == pytest.approx(500 * 0.3048, rel=0.05)  # the ft dispersion, in m


def test_a_sensor_gets_a_noise_seed_per_case(tmp_path):
    text = (ROOT / "scenarios" / "thesis_mach_tracking_sensors.toml").read_text() + CAMPAIGN
    sc, _ = load_scenario(_write(tmp_path, text, "sensors.toml"))
    plan = sample_plan(sc)
    seeds = [c.noise_seeds["sensor.noise_seed"] for c in plan.cases]
    assert len(set(seeds)) == 4 and all(0 <= s < 2**31 for s in seeds)
    assert seeds == [c.noise_seeds["sensor.noise_seed"] for c in sample_plan(sc).cases]


# ---------------------------------------------------------------------------------------
# real campaigns (plant, actuator and IMC controller FMUs through the master)
@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("campaign_fmus")


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory):
    return _write(tmp_path_factory.mktemp("campaign_scenario"), _scenario_text())


@pytest.fixture(scope="module")
def local_run(tmp_path_factory, scenario_file, fmu_dir):
    out = tmp_path_factory.mktemp("campaign_local")
    res = run_campaign(scenario_file, out, workers=2, fmu_dir=fmu_dir, progress=False)
    return out, res


@pytest.mark.integration
def test_a_small_campaign_on_two_local_workers(local_run, scenario_file):
    out, res = local_run
    assert (res.done, res.total, res.errors, res.interrupted) == (4, 4, 0, False)
    rows = load_cases(out)
    assert [r["case_id"] for r in rows] == [0, 1, 2, 3]
    plan = sample_plan(load_scenario(scenario_file)[0])
    for r, c in zip(rows, plan.cases):  # the rows carry the plan's values
        assert r["param.plant.lift_multiplier"] == c.values["plant.lift_multiplier"]
        assert r["param.plant.init_altitude_m"] == c.values["plant.init_altitude_m"]
        assert r["completed"] is True and r["end_time_s"] == pytest.approx(5.0)
        # a case passes exactly when every criterion does, and a criterion exactly when its margin >= 0
        assert r["passed"] == all(r[f"pass.{n}"] for n in ("completed", "alpha_track", "phi_full"))
        assert r["pass.alpha_track"] == (r["margin.alpha_track_rad"] >= 0.0)
        assert r["pass.phi_full"] == (r["margin.phi_full_s"] >= 0.0)
        assert r["metric.cmd_at_0s.alpha_error_peak_deg"] > 0.0
    statuses = {r["status"] for r in rows}
    assert statuses == {"passed", "failed"}, statuses
    assert len({r["worker"] for r in rows}) == 2  # two processes
    # histories: compact for every case, full for the failing ones and the sample
    for r, c in zip(rows, plan.cases):
        h = np.load(out / "histories" / f"case_{r['case_id']:04d}.npz")
        assert np.allclose(h["time_s"], np.arange(6.0)) and np.all(np.isfinite(h["plant.mach"]))
        kept = (out / "cases" / f"case_{r['case_id']:04d}" / "results.npz").is_file()
        assert kept == r["kept"] == (r["status"] != "passed" or c.sample)
    failing = next(r for r in rows if r["status"] == "failed")
    case_dir = out / "cases" / f"case_{failing['case_id']:04d}"
    sc_case, _ = load_scenario(case_dir / "scenario.toml")  # the case alone, runnable with hsv-cosim run
    assert sc_case.components["plant"].si_parameters()["lift_multiplier"] == failing["param.plant.lift_multiplier"]
    assert "init_altitude_ft" not in sc_case.components["plant"].parameters  # replaced by its SI key
    csv_text = (out / "cases.csv").read_text().splitlines()
    assert csv_text[0].startswith("case_id,status,passed,failed_criteria,stop_reason") and len(csv_text) == 5
    summary = json.loads((out / "summary.json").read_text())
    assert summary["cases_done"] == 4 and summary["criteria"]["completed"]["pass_rate"] == 1.0


@pytest.mark.integration
def test_the_campaign_plots_are_written(local_run):
    out, _ = local_run
    for name in ("percentile_bands.png", "metric_histograms.png", "pass_rate_vs_parameters.png"):
        p = out / "plots" / name
        assert p.is_file() and p.stat().st_size > 10_000, name


@pytest.mark.integration
def test_an_interrupted_campaign_resumes_without_redoing_finished_cases(tmp_path, local_run, scenario_file, fmu_dir):
    out = tmp_path / "resumed"
    first = run_campaign(scenario_file, out, workers=2, fmu_dir=fmu_dir, progress=False, max_new_cases=2, plots=False)
    assert first.interrupted and first.done == 2
    before = {r["case_id"]: r for r in load_cases(out)}
    second = run_campaign(scenario_file, out, workers=2, fmu_dir=fmu_dir, progress=False, plots=False)
    assert (second.done, second.ran_now, second.interrupted) == (4, 2, False)
    after = {r["case_id"]: r for r in load_cases(out)}
    for cid, r in before.items():  # not rerun: the same row, timestamps included
        assert after[cid] == r
    assert sum(1 for _ in open(out / "cases.jsonl")) == 4
    assert _stable(load_cases(out)) == _stable(load_cases(local_run[0]))  # = the uninterrupted campaign
    # the scenario changed since: refused, naming what changed
    changed = _write(tmp_path, scenario_file.read_text().replace("seed = 7", "seed = 8"), "changed.toml")
    with pytest.raises(CampaignError, match=r"another plan \(changed since it started: \[campaign\]"):
        run_campaign(changed, out, fmu_dir=fmu_dir, progress=False)


@pytest.mark.integration
def test_a_campaign_on_a_dask_local_cluster(tmp_path, local_run, scenario_file, fmu_dir):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        res = run_campaign(scenario_file, tmp_path / "dask", scheduler=cluster.scheduler_address,
                           fmu_dir=fmu_dir, progress=False, plots=False)
    assert (res.done, res.errors) == (4, 0)
    rows = load_cases(tmp_path / "dask")
    assert _stable(rows) == _stable(load_cases(local_run[0]))  # the same cases, the same results
    assert all(not r["worker"].endswith(f":{os.getpid()}") for r in rows)


@pytest.mark.integration
def test_ctrl_c_keeps_the_finished_cases_and_says_how_to_resume(tmp_path, fmu_dir):
    """SIGINT to the process group (what Ctrl-C does in a terminal) after the first case."""
    p = _write(tmp_path, _scenario_text(CAMPAIGN.replace("cases = 4", "cases = 12"),
                                        {"stop_time_s = 2200.0": "stop_time_s = 60.0",
                                         "time_s = 1800.0": "time_s = 30.0"}))
    out = tmp_path / "ctrl_c"
    proc = subprocess.Popen([sys.executable, "-m", "orchestration.cli", "campaign", str(p), "-o", str(out),
                             "--workers", "2", "--fmu-dir", str(fmu_dir), "--no-plots"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,  # its own process group, as a terminal's job
                            # Python ignores SIGINT if it starts with it ignored (a background job)
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 120 and not (out / "cases.jsonl").is_file() and proc.poll() is None:
            time.sleep(0.2)
        assert proc.poll() is None and (out / "cases.jsonl").is_file(), "no case finished"
        os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 3, stderr[-2000:]
    assert "resume with the same command" in stderr and "INTERRUPTED" in stdout
    rows = load_cases(out)
    assert 1 <= len(rows) < 12 and all(r["status"] in ("passed", "failed") for r in rows)
    assert all(r["completed"] for r in rows)  # no case cut short by the interrupt was recorded


@pytest.mark.integration
def test_a_case_that_raises_is_an_error_row(tmp_path, scenario_file):
    """A real exception (here: an FMU file that does not exist) is a row with its error, not a crash."""
    sc, _ = load_scenario(_write(tmp_path, scenario_file.read_text().replace('fmu = "actuator"',
                                                                              'fmu = "missing/Actuator.fmu"')))
    out = run_case(CaseTask(CasePlan(3, {"plant.lift_multiplier": 1.0}, {}, False), sc, "t", None, (), ()))
    row = out["row"]
    assert row["status"] == "error" and row["passed"] is False and row["case_id"] == 3
    assert "components.actuator.fmu='missing/Actuator.fmu': no such file" in row["error"]
    assert row["kept"] is True and math.isnan(row["end_time_s"])


def _copied_fmus(src: Path, dest: Path, plant_hash: str) -> Path:
    """The campaign's FMU folder copied, its plant's recorded source hash set to ``plant_hash``
    (as after an edit of the plant's sources: a building run would now rebuild it)."""
    shutil.copytree(src, dest)
    stamp = dest / "HsvTruthModelPlant.fmu.build.json"
    record = json.loads(stamp.read_text())
    record["source_hash"] = plant_hash
    stamp.write_text(json.dumps(record))
    return dest


@pytest.mark.integration
def test_a_case_runs_the_campaigns_fmus_as_they_are_and_builds_none(tmp_path, scenario_file, fmu_dir, local_run):
    """A case never builds: its FMUs are the ones the campaign planned with, even when their
    sources have changed since (a worker that rebuilt into the shared folder after an edit made
    every later case an error: PythonFMU's builder, in a process that has loaded an FMU, finds
    that FMU's copy of its package, without the binaries)."""
    folder = _copied_fmus(fmu_dir, tmp_path / "fmus", "0" * 64)
    plant = folder / "HsvTruthModelPlant.fmu"
    before = (plant.stat().st_mtime_ns, plant.read_bytes())
    sc, _ = load_scenario(scenario_file)
    planned = {"plant": "0" * 64}
    out = run_case(CaseTask(sample_plan(sc).cases[0], sc, "t", str(folder), (), (), planned))
    assert out["row"]["status"] in ("passed", "failed"), out["row"].get("error")
    assert out["row"]["completed"] is True
    assert (plant.stat().st_mtime_ns, plant.read_bytes()) == before
    assert json.loads((folder / "HsvTruthModelPlant.fmu.build.json").read_text())["source_hash"] == "0" * 64


@pytest.mark.integration
def test_a_case_refuses_fmus_rebuilt_since_its_campaign_was_planned(tmp_path, scenario_file, fmu_dir, local_run):
    folder = _copied_fmus(fmu_dir, tmp_path / "fmus", "1" * 64)
    sc, _ = load_scenario(scenario_file)
    out = run_case(CaseTask(sample_plan(sc).cases[0], sc, "t", str(folder), (), (), {"plant": "0" * 64}))
    row = out["row"]
    assert row["status"] == "error" and row["passed"] is False
    assert (f"components.plant: the FMU {folder / 'HsvTruthModelPlant.fmu'} is not the one this campaign was "
            "planned with (hash 1111111111111111, planned 0000000000000000): it was rebuilt since") in row["error"]


@pytest.mark.slow
def test_the_first_case_of_the_shipped_robustness_campaign_passes_every_criterion(tmp_path, fmu_dir):
    """``scenarios/thesis_mach_tracking_campaign.toml``, case 0 (2200 s, dispersed, sensor in the
    loop) passes each of its criteria: the windows fit the scenario's phases (a band that closed
    at the 9.5 command's own row compared the 10.5 phase's Mach number with the new command and
    failed every case)."""
    res = run_campaign(ROOT / "scenarios" / "thesis_mach_tracking_campaign.toml", tmp_path / "c", workers=1,
                       cases=1, fmu_dir=fmu_dir, progress=False, plots=False)
    assert res.done == 1 and res.errors == 0
    (row,) = load_cases(tmp_path / "c")
    assert row["completed"] in (True, "True") and row["failed_criteria"] in ("", None), row.get("criteria_detail")
    assert row["passed"] in (True, "True")
