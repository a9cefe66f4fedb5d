"""How a run ends, however it ends, on the real FMUs: Ctrl-C at different moments (a subprocess
and SIGINT, as a terminal sends it), ``kill -9`` in the middle, a full disk while writing, a
read-only output folder, an internal error.  ``metadata.json`` says ``completed`` only when the
stop time was reached, the rows computed are kept and readable, the exit status is not 0."""
from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from orchestration import cli
from orchestration.results import NO_STOP_REASON_YET, ResultWriter, load_results
from orchestration.run import run_scenario

ROOT = Path(__file__).resolve().parents[2]
BASE = (ROOT / "scenarios" / "trim_hold.toml").read_text()
pytestmark = pytest.mark.integration


def _scenario(tmp_path: Path, stop_time_s: float, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(BASE.replace("stop_time_s = 60.0", f"stop_time_s = {stop_time_s}"))
    return p


def _start(scenario: Path, out: Path, fmu_dir: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "orchestration.cli", "run", str(scenario), "-o", str(out),
                             "--fmu-dir", str(fmu_dir), "--quiet"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,  # its own process group, as a terminal's job
                            # Python ignores SIGINT if it starts with it ignored (a background job)
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _csv_rows(path: Path) -> int:
    try:
        return max(0, path.read_text().count("\n") - 1)
    except FileNotFoundError:
        return 0


def _wait(proc: subprocess.Popen, what, timeout_s: float = 120.0) -> None:
    t0 = time.monotonic()
    while not what():
        assert proc.poll() is None, f"the run ended first: {proc.communicate()}"
        assert time.monotonic() - t0 < timeout_s, "timed out"
        time.sleep(0.02)


def _finish(proc: subprocess.Popen, timeout_s: float = 60.0) -> tuple[str, str]:
    try:
        return proc.communicate(timeout=timeout_s)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()


def _metadata(out: Path) -> dict:
    return json.loads((out / "metadata.json").read_text())


# ---------------------------------------------------------------------------------------
# Ctrl-C
@pytest.mark.parametrize("moment", ["instantiating", "running", "running_twice"])
def test_ctrl_c_is_recorded_as_interrupted_by_the_user(tmp_path, hsv_fmu_dir, moment):
    """SIGINT to the process group (what Ctrl-C does) at different moments: while the FMUs are
    instantiated (the first metadata is there, no result row yet), in the middle of the run
    (most of the loop's time is inside the FMUs' doStep, where fmpy sees the interrupt only
    as an FMU error), and twice in a row.  Always: exit 130, one line saying so, no
    traceback, ``completed`` false, the reason ``interrupted by the user``, the rows kept."""
    sc = _scenario(tmp_path, 600.0)
    out = tmp_path / "out"
    proc = _start(sc, out, hsv_fmu_dir)
    try:
        if moment == "instantiating":
            _wait(proc, lambda: (out / "metadata.json").is_file())
        else:
            _wait(proc, lambda: _csv_rows(out / "results.csv") >= 3)  # a flush in the middle of the run
        os.killpg(proc.pid, signal.SIGINT)
        if moment == "running_twice":
            time.sleep(0.05)
            os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = _finish(proc)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, (stdout, stderr[-3000:])
    assert "Traceback" not in stderr, stderr[-3000:]
    assert "interrupted by the user" in stderr
    meta = _metadata(out)
    assert meta["completed"] is False and meta["interrupted"] is True
    assert meta["stop_reason"].startswith("interrupted by the user (Ctrl-C) at t="), meta["stop_reason"]
    assert "error" not in meta
    if moment == "instantiating":  # before the first row (the FMUs load their libraries for a second or more)
        assert meta["stop_reason"].endswith(("while building and instantiating the FMUs", "while initializing the FMUs"))
        assert not (out / "results.csv").exists()
    else:
        data, _ = load_results(out)
        assert "while running" in meta["stop_reason"]
        t = data["time_s"]
        assert t.size >= 3 and 0.0 < meta["end_time_s"] < 600.0
        assert t[-1] <= meta["end_time_s"] + 1e-9 and np.allclose(np.diff(t), 0.1, atol=1e-9)
        assert (out / "results.npz").is_file()  # everything computed, also what the CSV had not flushed


# ---------------------------------------------------------------------------------------
# kill -9: nothing can be recorded, what was flushed is readable
def test_kill_9_in_the_middle_leaves_a_readable_folder(tmp_path, hsv_fmu_dir):
    sc = _scenario(tmp_path, 600.0)
    out = tmp_path / "out"
    proc = _start(sc, out, hsv_fmu_dir)
    try:
        _wait(proc, lambda: _csv_rows(out / "results.csv") >= 3)
        time.sleep(0.3)
        os.killpg(proc.pid, signal.SIGKILL)
        _finish(proc)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL
    on_disk = _csv_rows(out / "results.csv")
    data, meta = load_results(out)  # the metadata of the start, the CSV up to its last complete row
    assert meta["completed"] is False and meta["stop_reason"] == NO_STOP_REASON_YET
    t = data["time_s"]
    assert on_disk - 1 <= t.size <= on_disk and t.size >= 3
    assert t[0] == 0.0 and np.allclose(np.diff(t), 0.1, atol=1e-9)
    assert np.all(np.abs(data["plant.mach"] - 8.89) < 1e-3)  # real values, not a cut-off number
    assert not (out / "results.npz").exists()
    # the folder works with the other commands
    assert cli.main(["compare", str(out), str(out), "--json"]) == 0


def test_a_row_cut_by_a_kill_is_left_out(tmp_path):
    """What a kill in the middle of a write leaves: the last row without its end (cut inside a
    number, or after a whole number but not the whole row)."""
    w = ResultWriter(tmp_path, "results", ["a_rad", "b"], formats=("csv",))
    for k in range(5):
        w.record(0.1 * k, [1.0 / 3.0 + k, 2.0 * k])
    w.flush()
    text = (tmp_path / "results.csv").read_text()
    (tmp_path / "metadata.json").write_text(json.dumps({"results_base": "results", "completed": False}))
    for cut in (3, 8, len(text.splitlines()[-1]) + 1):  # inside the last number ... the line end only
        (tmp_path / "results.csv").write_text(text[:-cut])
        data, _ = load_results(tmp_path)
        assert data["time_s"].size == 4, cut
        assert data["a_rad"][-1] == 1.0 / 3.0 + 3
    (tmp_path / "results.csv").write_text(text.replace("\n", "\n1.0,2.0\n", 1))  # a short row inside: damage
    with pytest.raises(ValueError, match="results.csv, line 2: 2 fields, expected 3 numbers"):
        load_results(tmp_path)


# ---------------------------------------------------------------------------------------
# a full disk while writing
class _FullDisk:
    """The CSV file object of a disk that fills up after ``budget`` bytes (ENOSPC)."""

    def __init__(self, f, budget: int):
        self.f, self.budget = f, budget

    def write(self, text: str) -> int:
        if len(text) > self.budget:
            self.f.write(text[: self.budget])  # a write(2) that does not fit stops where the disk is full
            self.budget = 0
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.budget -= len(text)
        return self.f.write(text)

    def flush(self) -> None:
        self.f.flush()

    def close(self) -> None:
        self.f.close()


def test_a_full_disk_stops_the_run_and_says_so(tmp_path, hsv_fmu_dir, monkeypatch, capsys):
    real_open = ResultWriter._open_csv
    monkeypatch.setattr(ResultWriter, "_open_csv", lambda self, path: _FullDisk(real_open(self, path), 30_000))
    monkeypatch.setattr(ResultWriter, "FLUSH_INTERVAL_S", 0.0)  # every row goes to the file at once
    sc = _scenario(tmp_path, 20.0)
    out = tmp_path / "out"
    code = cli.main(["run", str(sc), "-o", str(out), "--fmu-dir", str(hsv_fmu_dir), "--quiet"])
    printed = capsys.readouterr()
    assert code == 3
    assert "Traceback" not in printed.err
    assert printed.out.startswith("STOPPED: the results could not be written at t=")
    meta = _metadata(out)
    assert meta["completed"] is False and meta["interrupted"] is False
    assert "No space left on device" in meta["stop_reason"] and "results.csv" in meta["stop_reason"]
    assert 0.0 < meta["end_time_s"] < 20.0
    # the rows before the failure are in the CSV; every row computed is in the .npz
    data, _ = load_results(out)
    t = data["time_s"]
    assert t[-1] == pytest.approx(meta["end_time_s"], abs=1e-9) and np.allclose(np.diff(t), 0.1, atol=1e-9)
    (out / "results.npz").unlink()
    from_csv, _ = load_results(out)
    assert 0 < from_csv["time_s"].size < t.size
    assert np.array_equal(from_csv["plant.alpha_rad"], data["plant.alpha_rad"][: from_csv["time_s"].size])


def test_an_internal_error_is_recorded_with_its_traceback(tmp_path, hsv_fmu_dir, monkeypatch, capsys):
    """Any exception (here one raised by the result writer after 5 rows) ends the run with its
    reason in the metadata, the traceback there, the rows kept, and exit status 1."""
    real_record = ResultWriter.record

    def record(self, t_s, values):
        if self.n_rows == 5:
            raise RuntimeError("the writer broke")
        real_record(self, t_s, values)

    monkeypatch.setattr(ResultWriter, "record", record)
    sc = _scenario(tmp_path, 20.0)
    out = tmp_path / "out"
    code = cli.main(["run", str(sc), "-o", str(out), "--fmu-dir", str(hsv_fmu_dir), "--quiet"])
    printed = capsys.readouterr()
    assert code == 1
    (line,) = printed.err.splitlines()
    assert "internal error: RuntimeError: the writer broke" in line and "metadata.json" in line
    meta = _metadata(out)
    assert meta["completed"] is False and meta["stop_reason"] == "running: RuntimeError: the writer broke"
    assert "raise RuntimeError" in meta["error"]["traceback"]
    data, _ = load_results(out)
    assert data["time_s"].size == 5


def test_completed_only_at_the_stop_time(tmp_path, hsv_fmu_dir):
    res = run_scenario(_scenario(tmp_path, 2.0), tmp_path / "out", fmu_dir=hsv_fmu_dir, progress=False)
    meta = _metadata(tmp_path / "out")
    assert res.completed and meta["completed"] is True and meta["stop_reason"] == "stop time reached"
    assert meta["end_time_s"] == pytest.approx(2.0, abs=1e-9) and meta["interrupted"] is False


# ---------------------------------------------------------------------------------------
# a read-only output folder: refused before anything runs
@pytest.fixture
def read_only_dir(tmp_path):
    d = tmp_path / "read_only"
    d.mkdir()
    d.chmod(0o555)
    immutable = False
    if os.access(d, os.W_OK):  # root writes anyway: make the folder immutable
        chattr = shutil.which("chattr")
        if chattr is None or subprocess.run([chattr, "+i", str(d)], capture_output=True).returncode != 0:
            d.chmod(0o755)
            pytest.skip("cannot make a folder read-only for this user (root without chattr +i)")
        immutable = True
    try:
        yield d
    finally:
        if immutable:
            subprocess.run([shutil.which("chattr"), "-i", str(d)], check=True)
        d.chmod(0o755)


@pytest.mark.parametrize("sub", ["", "run1"])
def test_a_read_only_output_folder_is_refused_before_the_run(tmp_path, hsv_fmu_dir, read_only_dir, capsys, sub):
    out = read_only_dir / sub if sub else read_only_dir
    t0 = time.perf_counter()
    code = cli.main(["run", str(_scenario(tmp_path, 60.0)), "-o", str(out), "--fmu-dir", str(hsv_fmu_dir), "--quiet"])
    printed = capsys.readouterr()
    assert code == 2 and printed.out == ""
    (line,) = printed.err.splitlines()
    assert line.startswith(f"hsv-cosim run: output folder '{out}': cannot write the results there (")
    assert "allowed: a folder this user can create and write to" in line
    assert list(read_only_dir.iterdir()) == []
    assert time.perf_counter() - t0 < 30.0  # refused, not run (the run is 60 s of flight)


def test_the_files_of_an_earlier_run_are_replaced(tmp_path, hsv_fmu_dir):
    """A second run into the same folder (CSV only, shorter) is what the folder then holds: the
    earlier .npz, which load_results would prefer, is gone."""
    out = tmp_path / "out"
    assert run_scenario(_scenario(tmp_path, 2.0), out, fmu_dir=hsv_fmu_dir, progress=False).completed
    assert (out / "results.npz").is_file()
    csv_only = tmp_path / "csv_only.toml"
    csv_only.write_text(_scenario(tmp_path, 1.0).read_text().replace('file = "results"',
                                                                    'file = "results"\nformats = ["csv"]'))
    assert run_scenario(csv_only, out, fmu_dir=hsv_fmu_dir, progress=False).completed
    assert not (out / "results.npz").exists()
    data, meta = load_results(out)
    assert data["time_s"][-1] == pytest.approx(1.0) and data["time_s"].size == 11 and meta["stop_time_s"] == 1.0


def test_ctrl_c_in_the_reference_is_recorded(tmp_path):
    """``hsv-cosim reference`` integrates the whole run before it writes a row: a Ctrl-C there
    is recorded in the metadata (interrupted, not completed) with exit 130 and no traceback."""
    sc = _scenario(tmp_path, 600.0)
    out = tmp_path / "ref"
    proc = subprocess.Popen([sys.executable, "-m", "orchestration.cli", "reference", str(sc), "-o", str(out)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        _wait(proc, lambda: (out / "metadata.json").is_file())
        time.sleep(0.5)
        os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = _finish(proc)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130 and "Traceback" not in stderr, stderr[-3000:]
    meta = _metadata(out)
    assert meta["completed"] is False and meta["interrupted"] is True
    assert meta["stop_reason"].startswith("interrupted by the user (Ctrl-C)")
