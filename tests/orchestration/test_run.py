"""The master on the real FMUs: a trim hold through plant + actuator + IMC controller, results kept
after a failure, and the scenario checked against the FMUs."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from orchestration.results import load_results
from orchestration.run import run_scenario
from orchestration.scenario import ScenarioError

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fmus")


def _scenario(tmp_path, text_changes: dict[str, str]) -> Path:
    text = (ROOT / "scenarios" / "trim_hold.toml").read_text()
    for a, b in text_changes.items():
        assert a in text
        text = text.replace(a, b)
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_trim_hold_through_three_fmus(tmp_path, fmu_dir):
    sc = _scenario(tmp_path, {"stop_time_s = 60.0": "stop_time_s = 5.0"})
    res = run_scenario(sc, tmp_path / "out", fmu_dir=fmu_dir, progress=False)
    assert res.completed, res.stop_reason
    data, meta = load_results(tmp_path / "out")
    t = data["time_s"]
    assert t[0] == 0.0 and t[-1] == pytest.approx(5.0, abs=1e-12)
    assert np.allclose(np.diff(t), 0.1, atol=1e-9)  # rows exactly on the output grid
    assert np.max(np.abs(data["plant.mach"] - 8.89)) < 0.01
    assert meta["statistics"]["accepted_steps"] > 0
    assert meta["scenario"]["sha256"] and meta["versions"]["fmus"]["plant"]["model_identifier"] == "HsvTruthModelPlant"
    assert (tmp_path / "out" / "results.csv").read_text().startswith("time_s,plant.mach")


def test_trim_hold_starts_without_a_transient_with_the_trim_offset(tmp_path, fmu_dir):
    """The thesis's law (limit_aware = false): the initial links give the actuators and the
    controller the plant's trim inputs; with ``trim_offset`` the first commands are the trim
    inputs and the trim holds (to the unstable short period's growth of the plant's integration
    error: the plant runs at rtol 1e-8 here, not its default 1e-6, to see it); without it the
    CDM's model error moves phi by ~0.15."""
    moved = {}
    for on in ("true", "false"):
        sc = _scenario(tmp_path, {"stop_time_s = 60.0": "stop_time_s = 5.0",
                                  "init_mach = 8.89\n": "init_mach = 8.89\nintegrator_rtol = 1e-8\n",
                                  "variant = 0\n": f"variant = 0\nlimit_aware = false\ntrim_offset = {on}\n"})
        res = run_scenario(sc, tmp_path / f"out_{on}", fmu_dir=fmu_dir, progress=False)
        assert res.completed, res.stop_reason
        d, _ = load_results(tmp_path / f"out_{on}")
        phi, de = d["actuator.fuel_air_ratio"], d["actuator.elevator_rad"]
        if on == "true":
            assert d["controller.fuel_air_ratio_cmd"][0] == pytest.approx(phi[0], abs=1e-12)
            assert d["controller.elevator_cmd_rad"][0] == pytest.approx(de[0], abs=1e-12)
        moved[on] = (float(np.max(np.abs(phi - phi[0]))), float(np.max(np.abs(d["plant.alpha_rad"]
                                                                                - d["plant.alpha_rad"][0]))))
    assert moved["true"][0] < 1e-8 and moved["true"][1] < 1e-9
    assert moved["false"][0] > 0.1 and moved["false"][1] > 1e-3


def test_a_failing_run_keeps_its_results_and_says_why(tmp_path, fmu_dir):
    """Table 4.3 gains with a small Mach step lose the vehicle (the controller tests find them
    linearly unstable): the run stops with the FMU's reason, the rows up to then are kept."""
    sc = _scenario(tmp_path, {"stop_time_s = 60.0": "stop_time_s = 40.0",
                              "variant = 0": "variant = 0\nlimit_aware = false\nk2_1_s = 7.0",
                              "value = 8.89": "value = 8.9"})
    res = run_scenario(sc, tmp_path / "out", fmu_dir=fmu_dir, progress=False)
    assert not res.completed
    assert "Discard" in res.stop_reason or "discard" in res.stop_reason
    data, meta = load_results(tmp_path / "out")
    assert meta["completed"] is False and meta["stop_reason"] == res.stop_reason
    assert 0.0 < data["time_s"][-1] < 40.0


def test_the_scenario_is_checked_against_the_fmus(tmp_path, fmu_dir):
    sc = _scenario(tmp_path, {'to = "plant.elevator_rad"': 'to = "plant.mach"'})
    with pytest.raises(ScenarioError, match=r"plant.mach' is a output, allowed: an input"):
        run_scenario(sc, tmp_path / "out", fmu_dir=fmu_dir, progress=False)


def test_a_failed_initialization_is_recorded_as_such(tmp_path, fmu_dir):
    """A controller that cannot initialize (a trim input outside the actuator travel) stops the
    run before its first step; the metadata says so, with the FMU's reason."""
    from orchestration.master import RunStopped
    sc = _scenario(tmp_path, {"variant = 0\n": "variant = 0\nlimit_aware = false\ntrim_offset = true\n"
                                                "trim_fuel_air_ratio = 1.5\n"})
    with pytest.raises(RunStopped, match="controller: initialization failed"):
        run_scenario(sc, tmp_path / "out", fmu_dir=fmu_dir, progress=False)
    meta = json.loads((tmp_path / "out" / "metadata.json").read_text())
    assert meta["completed"] is False
    assert meta["stop_reason"].startswith("initialization failed: controller: initialization failed")
    assert "trim_fuel_air_ratio=1.5" in meta["stop_reason"]


def test_the_limit_aware_trim_hold_is_on_its_manifold(tmp_path, fmu_dir):
    """The shipped trim_hold (the limit-aware law, the default): the observer started on the
    trim makes the law's references the truth model's trim, so alpha - alpha_r and Q - Q_r are
    zero to the plant integrator's tolerance (measured over 60 s with the default Dormand-Prince
    5(4) at rtol 1e-6: 9.7e-7 deg and 1.2e-6 deg/s, phi 3.3e-7; at rtol 1e-8, 1.0e-8 deg;
    1e-11 deg with RK4) and the commands are the trim inputs (issue 10: <= 0.02 deg, deg/s)."""
    sc = _scenario(tmp_path, {"stop_time_s = 60.0": "stop_time_s = 10.0"})
    res = run_scenario(sc, tmp_path / "out", fmu_dir=fmu_dir, progress=False)
    assert res.completed, res.stop_reason
    d, meta = load_results(tmp_path / "out")
    deg = np.pi / 180.0
    assert np.max(np.abs(d["plant.alpha_rad"] - d["controller.alpha_ref_rad"])) < 1e-5 * deg
    assert np.max(np.abs(d["plant.pitch_rate_rad_s"] - d["controller.q_ref_rad_s"])) < 1e-5 * deg
    assert np.max(np.abs(d["actuator.fuel_air_ratio"] - d["actuator.fuel_air_ratio"][0])) < 1e-6
    assert meta["limits"]["controller"]["active"] == {}
