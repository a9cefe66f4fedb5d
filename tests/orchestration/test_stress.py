"""The process stress test (``benchmarks/stress_processes.py``) in small: two processes of each
kind (finish, validation, envelope, SIGINT inside the run, re-instantiation with fmi2Error
calls), two at a time, under the address-space limit; every process must end as its kind
says, none on a signal or with a heap or interpreter error.  The 1000-process run is the
benchmark (docs/fmus.md, "The FMI library")."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.slow


def test_ten_processes_of_five_kinds_end_as_expected(tmp_path):
    out = tmp_path / "stress.json"
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "stress_processes.py"),
                           "--processes", "10", "--parallel", "2", "--json", str(out)],
                          capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    figures = json.loads(out.read_text())
    assert figures["totals"] == {"ok": 10}
    assert all(figures["by_kind"][k] == {"ok": 2} for k in figures["by_kind"])
