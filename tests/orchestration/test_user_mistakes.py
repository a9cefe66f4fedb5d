"""The user-mistake table: every command that takes a path, against a missing path, a file where
a folder is expected, an empty folder, an output that cannot be made, an output that exists as a
file and a wrong extension.  Each must give exit status 2 and one line saying what to do, never
a traceback, and nothing is written where the mistake points."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from orchestration.cli import main

ROOT = Path(__file__).resolve().parents[2]
UNMAKEABLE = "/proc/hsv_cosim_out"  # no one, root included, can create a folder there

MISTAKES = [
    # a missing path
    ("run", "nope.toml"), ("validate", "nope.toml"), ("reference", "nope.toml"), ("export-ssp", "nope.toml"),
    ("campaign", "nope.toml", "-o", "camp"), ("plot", "nope"), ("compare", "nope", "nope"),
    ("campaign-plot", "nope"),
    # a folder where a file is expected, a file where a folder is expected, an empty folder
    ("run", "empty"), ("validate", "empty"), ("plot", "afile.txt"), ("compare", "afile.txt", "afile.txt"),
    ("campaign-plot", "afile.txt"), ("plot", "empty"), ("compare", "empty", "empty"), ("campaign-plot", "empty"),
    ("export-ssp", "th.toml", "-o", "empty"),
    # an output that exists as a file
    ("run", "th.toml", "-o", "afile.txt"), ("reference", "th.toml", "-o", "afile.txt"),
    ("campaign", "th.toml", "-o", "afile.txt"), ("scenarios", "--copy", "afile.txt"),
    ("build-fmus", "-o", "afile.txt"), ("report", "-o", "afile.txt"), ("reference-thesis", "-o", "afile.txt"),
    ("envelope", "-o", "afile.txt"), ("compare-laws", "-o", "afile.txt"),
    # an output that cannot be made
    ("run", "th.toml", "-o", UNMAKEABLE), ("build-fmus", "-o", UNMAKEABLE), ("scenarios", "--copy", UNMAKEABLE),
    ("report", "-o", UNMAKEABLE), ("campaign", "th.toml", "-o", UNMAKEABLE),
    # a wrong extension
    ("run", "afile.txt"), ("validate", "afile.txt"), ("export-ssp", "th.toml", "-o", "out.txt"),
]


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    (tmp_path / "empty").mkdir()
    (tmp_path / "afile.txt").write_text("not a scenario\n")
    shutil.copyfile(ROOT / "scenarios" / "trim_hold.toml", tmp_path / "th.toml")
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize("argv", MISTAKES, ids=lambda a: " ".join(a))
def test_a_mistake_gives_exit_2_and_one_line(workdir, capsys, argv):
    before = sorted(p.name for p in workdir.iterdir())
    assert main(list(argv)) == 2
    captured = capsys.readouterr()
    lines = [ln for ln in captured.err.splitlines() if ln.strip()]
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"hsv-cosim {argv[0]}: ") and "Traceback" not in captured.err + captured.out
    assert (workdir / "afile.txt").read_text() == "not a scenario\n"  # never overwritten
    assert not list((workdir / "empty").iterdir())
    created = sorted(set(p.name for p in workdir.iterdir()) - set(before))
    assert created == [] and not (workdir / "out.txt").exists()


def test_plots_draw_round_off_as_a_deviation_and_zoom_until_the_recovery():
    import numpy as np

    from orchestration.plots import flat_shift, recovery_window_s

    y = 10.65525742 + 1e-12 * np.sin(np.linspace(0.0, 6.0, 50))
    assert flat_shift(y) == y[0]  # round-off around a constant: drawn as its deviation
    assert flat_shift(np.linspace(0.0, 1.0, 50)) == 0.0

    class Res:
        t = np.linspace(0.0, 400.0, 4001)
        gamma_ref = np.where(t >= 100.0, 0.5, 0.0) * np.pi / 180.0
        gamma_rad = gamma_ref - np.where(t >= 100.0, 0.5 * np.exp(-(t - 100.0) / 40.0), 0.0) * np.pi / 180.0

    window = recovery_window_s(Res(), 100.0, 60.0)
    # |error| = 0.5 exp(-t/40) deg falls below 0.02 deg after 40 ln 25 = 128.8 s; then 10 s more
    assert 138.0 < window < 140.0
    assert recovery_window_s(Res(), 100.0, 60.0, t_next=150.0) == 50.0  # never past the next command


def test_every_option_of_every_command_has_help_text():
    import argparse

    from orchestration.cli import build_parser
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    missing = [f"{name} {'/'.join(a.option_strings)}" for name, p in sub.choices.items()
               for a in p._actions if a.option_strings and a.help is None and not isinstance(a, argparse._HelpAction)]
    assert missing == []
