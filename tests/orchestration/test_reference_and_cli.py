"""``hsv-cosim reference``, ``compare`` and ``plot``: the scenario through the monolithic reference
in the run result format, deviations per column, and the plots of a run folder.  Also the
co-simulation of the same scenario against the reference."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hsv_components.units import DEG
from orchestration import cli
from orchestration.plots import run_series
from orchestration.results import compare_runs, comparison_table, load_results
from orchestration.scenario_reference import reference_setup
from orchestration.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parents[2]


def _scenario(tmp_path: Path, changes: dict[str, str], name: str = "s.toml") -> Path:
    text = (ROOT / "scenarios" / "trim_hold.toml").read_text()
    for a, b in changes.items():
        assert a in text
        text = text.replace(a, b)
    p = tmp_path / name
    p.write_text(text)
    return p


_EVENT = '''[[events]]
time_s = 2.0
variable = "controller.mach_ref"
action = "set"
value = 8.95

[master]'''


@pytest.fixture(scope="module")
def short_reference(tmp_path_factory):
    """trim_hold cut to 4 s, with a Mach command at 2 s, through ``hsv-cosim reference``."""
    tmp = tmp_path_factory.mktemp("reference")
    sc = _scenario(tmp, {"stop_time_s = 60.0": "stop_time_s = 4.0", "[master]": _EVENT})
    out = tmp / "ref"
    assert cli.main(["reference", str(sc), "-o", str(out)]) == 0
    return sc, out


def test_the_reference_writes_the_run_result_format(short_reference):
    sc_path, out = short_reference
    sc, _ = load_scenario(sc_path)
    data, meta = load_results(out)
    assert list(data) == ["time_s"] + list(sc.outputs.variables)  # the run's columns, in order
    assert meta["completed"] is True and meta["columns_not_available"] == []
    assert meta["reference"]["commands"] == [[0.0, 8.89, 0.0], [2.0, 8.95, 0.0]]
    t = data["time_s"]
    assert t[0] == 0.0 and t[-1] == pytest.approx(4.0) and np.allclose(np.diff(t), 0.1)
    assert data["plant.mach"][0] == pytest.approx(8.89, abs=1e-9)  # starts on the trim
    assert (out / "results.csv").read_text().startswith("time_s,plant.mach")


def test_reference_setup_follows_the_controller_settings(tmp_path):
    sc_path = _scenario(tmp_path, {"variant = 0": "variant = 1\nk2_1_s = 2.5\nmoment_cap_deg = 0.0"})
    sc, _ = load_scenario(sc_path)
    case, controller, names = reference_setup(sc, str(sc_path))
    assert names == {"plant": "plant", "actuator": "actuator", "controller": "controller"}
    # the limit-aware law (the default) around the thesis's law with these settings
    assert case.limit_aware and case.variant == "thesis" and controller.law.variant == "thesis"
    assert case.gains == (1.0, 2.5, 1.0, 4.0) and controller.law.gains == (1.0, 2.5, 1.0, 4.0)
    assert controller.law.moment_cap_deg is None
    sc_path = _scenario(tmp_path, {"variant = 0": "variant = 0\nlimit_aware = false\nobserver = false\n"
                                                  "gamma_rate_limit_deg_s = 0.2"}, "s2.toml")
    sc, _ = load_scenario(sc_path)
    case, controller, _ = reference_setup(sc, str(sc_path))
    assert not case.limit_aware and controller.variant == "exact"
    assert case.mach0 == 8.89 and case.altitude0_m == pytest.approx(104007.0 * 0.3048)
    assert case.stop_time_s == 60.0 and case.output_interval_s == 0.1


@pytest.mark.parametrize("changes, match", [
    ({"[components.actuator]\nfmu = \"actuator\"":
      "[components.actuator]\nfmu = \"actuator\"\n[components.actuator.parameters]\nelevator_bandwidth_rad_s = 5.0"},
     r"actuator.parameters.elevator_bandwidth_rad_s: the reference uses the Table 2.1 actuators"),
    ({"init_mode = 0": "init_mode = 1"}, r"init_mode=1: the reference starts on the trim"),
    ({"init_mach = 8.89": "init_mach = 8.89\nflexible = false"},
     r"plant.parameters.flexible: not followed by the reference"),
])
def test_reference_setup_refuses_what_it_cannot_follow(tmp_path, changes, match):
    sc_path = _scenario(tmp_path, changes)
    sc, _ = load_scenario(sc_path)
    with pytest.raises(ScenarioError, match=match):
        reference_setup(sc, str(sc_path))


def test_the_reference_follows_ramps_as_the_master_does(tmp_path):
    """A ramp event becomes piecewise-linear commands (value and rate at each breakpoint); the
    reference and the co-simulation then agree on a ramped flight-path command."""
    ramp = ('[[events]]\ntime_s = 1.0\nvariable = "controller.gamma_ref_rad"\naction = "ramp"\n'
            'duration_s = 2.0\nvalue = 0.2\nunit = "deg"\n\n[master]')
    sc_path = _scenario(tmp_path, {"stop_time_s = 60.0": "stop_time_s = 6.0", "[master]": ramp})
    sc, _ = load_scenario(sc_path)
    case, _, _ = reference_setup(sc, str(sc_path))
    g = 0.2 * np.pi / 180.0
    assert [(c.time_s, c.gamma_rad, c.gamma_rate_rad_s) for c in case.commands] == [
        (0.0, 0.0, 0.0), (1.0, 0.0, pytest.approx(g / 2.0)), (3.0, pytest.approx(g), 0.0)]
    assert case.commands[1].at(2.0)[1] == pytest.approx(g / 2.0)
    ref_out, run_out = tmp_path / "ref", tmp_path / "run"
    assert cli.main(["reference", str(sc_path), "-o", str(ref_out)]) == 0
    assert cli.main(["run", str(sc_path), "-o", str(run_out), "--quiet"]) == 0
    a, _ = load_results(ref_out)
    b, _ = load_results(run_out)
    gam = "plant.flight_path_angle_rad"
    assert np.max(np.abs(a[gam] - b[gam])) < 1e-3 * np.pi / 180.0
    assert np.max(b[gam]) > 0.02 * np.pi / 180.0  # the ramp moved the vehicle


def test_compare_of_a_run_with_itself_is_zero(short_reference, capsys):
    _, out = short_reference
    assert cli.main(["compare", str(out), str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    rows = rep["columns"]
    assert {r["column"] for r in rows} >= {"plant.mach", "plant.alpha_rad"}
    assert all(r["max_abs_diff"] == 0.0 for r in rows)
    assert rep["ranges_differ"] is False and rep["time_range_s"]["common"] == [0.0, pytest.approx(4.0)]


def _run_folder(path: Path, t_end_s: float, completed: bool, stop_reason: str) -> Path:
    from orchestration.results import ResultWriter
    w = ResultWriter(path, "results", ["plant.alpha_rad", "plant.mach"])
    for k in range(int(round(t_end_s / 0.5)) + 1):
        w.record(0.5 * k, [0.01 * k, 8.89])
    w.close({"results_base": "results", "completed": completed, "stop_reason": stop_reason})
    return path


def test_compare_flags_runs_whose_time_ranges_differ(tmp_path, capsys):
    """A run that stopped at 2 s against one that reached 4 s: compared on [0, 2] s, said so with
    both ranges and why the short one stopped, exit status 3 (also with --json)."""
    a = _run_folder(tmp_path / "a", 4.0, True, "stop time reached")
    b = _run_folder(tmp_path / "b", 2.0, False, "fmi2Discard at t=2.1 s: alpha outside the envelope")
    assert cli.main(["compare", str(a), str(b)]) == 3
    printed = capsys.readouterr()
    err = printed.err.splitlines()
    assert err[0] == (f"hsv-cosim compare: the time ranges differ: {a} [0, 4] s, {b} [0, 2] s; compared on the "
                      "common range [0, 2] s only")
    assert err[1] == f"  {b} did not complete: fmi2Discard at t=2.1 s: alpha outside the envelope"
    assert "in [0, 2] s" in printed.out and "plant.alpha_rad" in printed.out
    assert cli.main(["compare", str(b), str(a), "--json"]) == 3
    rep = json.loads(capsys.readouterr().out)
    assert rep["ranges_differ"] is True and rep["time_range_s"] == {"a": [0.0, 2.0], "b": [0.0, 4.0],
                                                                    "common": [0.0, 2.0]}
    assert rep["completed"] == {"a": False, "b": True}
    assert {r["column"]: r["max_abs_diff"] for r in rep["columns"]} == {"plant.alpha_rad": 0.0, "plant.mach": 0.0}


def test_compare_refuses_what_is_not_a_run_folder(tmp_path, capsys):
    a = _run_folder(tmp_path / "a", 1.0, True, "stop time reached")
    assert cli.main(["compare", str(a), str(tmp_path / "nothing")]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line == f"hsv-cosim compare: {tmp_path / 'nothing'}: no metadata.json: not a run folder (hsv-cosim run/reference -o DIR)"


def test_compare_runs_only_where_both_have_values():
    a = {"time_s": np.array([0.0, 1.0, 2.0, 3.0]), "x_rad": np.array([0.0, 1.0, 2.0, 30.0]),
         "only_a": np.zeros(4)}
    b = {"time_s": np.array([0.0, 2.0]), "x_rad": np.array([0.0, 2.5])}
    assert compare_runs(a, b) == {"x_rad": 0.5}  # t = 3 is after b's end: not extrapolated
    (row,) = comparison_table(a, b)
    assert row["at_time_s"] == 2.0 and row["thesis_unit"] == "deg"
    assert row["max_abs_diff_thesis_units"] == pytest.approx(0.5 / DEG)


def test_plot_writes_the_scenario_figures(short_reference, tmp_path, capsys):
    _, out = short_reference
    assert cli.main(["plot", str(out), "-o", str(tmp_path / "plots")]) == 0
    names = sorted(p.name for p in (tmp_path / "plots").iterdir())
    assert names == ["first_5s.png", "gamma_after_command_0s.png", "gamma_after_command_2s.png",
                     "time_histories.png"]
    assert all((tmp_path / "plots" / n).stat().st_size > 10_000 for n in names)


def test_run_series_maps_the_columns_and_the_commands(short_reference):
    _, out = short_reference
    data, meta = load_results(out)
    res = run_series(data, meta)
    assert np.array_equal(res.mach, data["plant.mach"])
    assert np.array_equal(res.z[:, 1], data["plant.alpha_rad"])
    assert np.isnan(res.z[:, 0]).all()  # velocity was not recorded
    assert res.command_times_s == (0.0, 2.0)
    assert res.mach_ref[res.t < 2.0 - 1e-9] == pytest.approx(8.89)
    assert res.mach_ref[res.t >= 2.0] == pytest.approx(8.95)


# ---------------------------------------------------------------------------------------
@pytest.mark.integration
def test_the_cosimulation_agrees_with_the_reference(short_reference, tmp_path, hsv_fmu_dir):
    """Plant + actuator + IMC FMUs on the variable-step master against the one-ODE reference:
    the same scenario (a Mach command at 2 s), the default tolerances."""
    from orchestration.run import run_scenario
    sc, ref_out = short_reference
    res = run_scenario(sc, tmp_path / "run", fmu_dir=hsv_fmu_dir, progress=False)
    assert res.completed, res.stop_reason
    a, _ = load_results(tmp_path / "run")
    b, _ = load_results(ref_out)
    d = compare_runs(a, b)
    assert d["plant.mach"] < 1e-4
    assert d["plant.alpha_rad"] / DEG < 0.02
    assert d["plant.flight_path_angle_rad"] / DEG < 0.01
    # the rows at the command's instant (2 s) are written the same way: the values from then on
    # (the limit-aware law's "Mach command limited" flag is set from 2 s on in both)
    k = int(np.flatnonzero(np.isclose(a["time_s"], 2.0))[0])
    assert a["controller.limit_flags"][k] == b["controller.limit_flags"][k] != a["controller.limit_flags"][k - 1]
    assert d["controller.limit_flags"] == 0.0
