"""The shipped scenarios: listed, copied out, run by name (``orchestration.shipped``)."""
from __future__ import annotations

from pathlib import Path

from orchestration.cli import main
from orchestration.shipped import copy_scenarios, resolve_scenario, shipped_dir, shipped_scenarios

ROOT = Path(__file__).resolve().parents[2]


def test_every_scenario_file_of_the_checkout_is_shipped():
    assert sorted(p.name for p in (ROOT / "scenarios").glob("*.toml")) == \
        sorted(p.name for p in shipped_scenarios().values())
    assert shipped_dir().is_dir()


def test_a_name_resolves_to_the_shipped_file_and_a_path_stays_a_path(tmp_path, monkeypatch):
    assert resolve_scenario("trim_hold") == shipped_scenarios()["trim_hold"]
    assert resolve_scenario("trim_hold.toml") == shipped_scenarios()["trim_hold"]
    own = tmp_path / "trim_hold.toml"
    own.write_text("x")
    monkeypatch.chdir(tmp_path)
    assert resolve_scenario("trim_hold.toml") == Path("trim_hold.toml")  # the user's own file wins
    assert resolve_scenario("no_such_scenario") == Path("no_such_scenario")


def test_listing_and_copying(tmp_path, capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert "thesis_mach_tracking " in out and "trim_hold " in out and f"({len(shipped_scenarios())} scenarios" in out
    dest = tmp_path / "mine"
    assert main(["scenarios", "--copy", str(dest)]) == 0
    assert sorted(p.name for p in dest.iterdir()) == sorted(p.name for p in shipped_scenarios().values())
    (dest / "trim_hold.toml").write_text("# edited\n")
    assert main(["scenarios", "--copy", str(dest)]) == 2  # nothing is overwritten without --force
    assert "pass --force" in capsys.readouterr().err
    assert (dest / "trim_hold.toml").read_text() == "# edited\n"
    copy_scenarios(dest, force=True)
    assert (dest / "trim_hold.toml").read_bytes() == shipped_scenarios()["trim_hold"].read_bytes()


def test_an_unknown_name_is_refused_with_the_shipped_names(capsys):
    assert main(["validate", "no_such_scenario", "--schema-only"]) == 2
    err = capsys.readouterr().err
    assert "no_such_scenario: no such file, and no shipped scenario of that name" in err and "trim_hold" in err


def test_validate_takes_a_shipped_name(capsys):
    assert main(["validate", "trim_hold", "--schema-only"]) == 0
