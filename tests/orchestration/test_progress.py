"""The progress bar of ``hsv-cosim run`` / ``campaign``: in place on a terminal, plain lines
elsewhere, with the fraction done, the caller's fields and the time left."""
from __future__ import annotations

import io

import pytest

from orchestration.progress import ProgressBar


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_on_a_terminal_the_bar_is_redrawn_in_place():
    out = _Tty()
    bar = ProgressBar(100.0, unit="s", stream=out, width=10, interval_s=0.0)
    bar.update(25.0, "85.0x real time  h 0.01 s")
    bar.update(50.0, "85.0x real time  h 0.02 s")
    bar.close("stop time reached")
    text = out.getvalue()
    assert text.count("\r") == 2 and text.endswith("\nstop time reached\n")
    assert "[##--------]  25.0%  25/100 s  85.0x real time  h 0.01 s" in text
    assert "[#####-----]  50.0%  50/100 s" in text and "left" in text


def test_in_a_log_one_plain_line_per_interval():
    out = io.StringIO()
    bar = ProgressBar(2200.0, unit="s", stream=out, log_interval_s=3600.0)
    bar.update(1.0, "a")        # the first update draws
    bar.update(2.0, "b")        # within the interval: skipped
    assert not bar.due()
    bar.update(3.0, "c", force=True)
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and "\r" not in out.getvalue()
    assert "1/2200 s  a  elapsed" in lines[0] and "  left " in lines[0]
    assert "3/2200 s  c" in lines[1]


def test_fraction_is_kept_in_0_1_and_a_start_offset_is_honoured():
    bar = ProgressBar(20.0, start=10.0, enabled=False)
    assert bar.fraction(15.0) == 0.5 and bar.fraction(5.0) == 0.0 and bar.fraction(30.0) == 1.0
    assert not bar.due()  # disabled: never draws


def test_a_bar_with_nothing_to_do_is_refused():
    with pytest.raises(ValueError, match="total=1.0 must be greater than start=1.0"):
        ProgressBar(1.0, start=1.0)


def test_no_time_left_is_guessed_from_the_first_moments():
    import io
    bar = ProgressBar(2200.0, stream=io.StringIO())
    assert bar.line(0.001).endswith("left …")  # 5e-7 of the run after a few microseconds
    bar.t0 -= 3.0  # three seconds in: an estimate
    assert not bar.line(0.001).endswith("left …")


def test_setup_steps_are_announced_with_their_duration():
    import io
    from orchestration.progress import setup_step
    out = io.StringIO()
    with setup_step("building the FMUs", stream=out):
        pass
    assert out.getvalue().startswith("building the FMUs… ") and out.getvalue().endswith(" s\n")
    quiet = io.StringIO()
    with setup_step("building the FMUs", enabled=False, stream=quiet):
        pass
    assert quiet.getvalue() == ""
