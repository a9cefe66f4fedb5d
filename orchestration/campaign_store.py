"""A campaign's output folder: the plan, the case rows (``cases.jsonl``, ``cases.csv``), the
compact histories and the kept cases' files; what a resume reads back.  The parent process is the
only writer (:mod:`orchestration.campaign`)."""
from __future__ import annotations

import csv
import json
import math
import os
import shutil
from pathlib import Path
from typing import Iterable

import numpy as np

from hsv_components import jsonio

from .campaign_plan import CampaignError, Plan

#: the files and folders of a campaign in its output folder (``restart`` deletes these only)
CAMPAIGN_FILES = ("plan.json", "cases.jsonl", "cases.csv", "summary.json")
CAMPAIGN_DIRS = ("histories", "cases", "plots")
#: the fixed leading columns of a case row
ROW_FIELDS = ("case_id", "status", "passed", "failed_criteria", "stop_reason", "completed", "end_time_s",
              "wall_time_s", "worker", "started_at", "finished_at", "kept", "error")
#: columns that differ between two runs of the same case (compare the rest)
VOLATILE_FIELDS = ("wall_time_s", "worker", "started_at", "finished_at")


# ---------------------------------------------------------------------------------------
# the campaign folder
def case_name(case_id: int) -> str:
    """The name of a case's files and folder (``case_0007``).

    Parameters
    ----------
    case_id : int
        The case number, >= 0.

    Returns
    -------
    str
        The name.
    """
    return f"case_{case_id:04d}"


def jsonable(v):
    """``default`` of :func:`json.dumps` for numpy scalars (their Python value).

    Parameters
    ----------
    v : object
        The object json could not convert.

    Returns
    -------
    bool or int or float
        The Python value of a numpy scalar.

    Raises
    ------
    TypeError
        For any other object.
    """
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    raise TypeError(f"not JSON: {type(v).__name__}")


def json_row(row: dict) -> str:
    """A case row as one line of strict JSON (a non-finite value is null, read back as NaN).

    Parameters
    ----------
    row : dict
        The case row.

    Returns
    -------
    str
        One line of JSON (no newline).
    """
    return jsonio.dumps(row, default=jsonable)


def _row_from_json(row: dict) -> dict:
    """A row of cases.jsonl as written: null (a non-finite number) back to NaN."""
    return {k: (math.nan if v is None else v) for k, v in row.items()}


class CampaignStore:
    """The campaign's files in its output folder; the parent process is the only writer."""

    def __init__(self, out_dir: str | Path):
        self.dir = Path(out_dir)

    def clear(self) -> None:
        for name in CAMPAIGN_FILES:
            (self.dir / name).unlink(missing_ok=True)
        for name in CAMPAIGN_DIRS:
            shutil.rmtree(self.dir / name, ignore_errors=True)

    def read_plan(self) -> dict | None:
        p = self.dir / "plan.json"
        if not p.is_file():
            return None
        try:
            return json.loads(p.read_text())
        except ValueError as exc:
            raise CampaignError(f"{p}: not a readable plan ({exc}); use --restart to start over") from None

    def write_plan(self, plan: Plan, source: str, digest: str) -> None:
        """Write ``plan.json`` (through a temporary file and a rename).

        Parameters
        ----------
        plan : Plan
            The plan.
        source : str
            The scenario file.
        digest : str
            Its SHA-256.
        """
        self.dir.mkdir(parents=True, exist_ok=True)
        tmp = self.dir / "plan.json.partial"
        tmp.write_text(json.dumps(plan.to_json(source, digest), indent=1))
        tmp.replace(self.dir / "plan.json")

    def read_rows(self) -> tuple[dict[int, dict], int]:
        """(finished rows by case id, number of unreadable lines ignored)."""
        p = self.dir / "cases.jsonl"
        rows: dict[int, dict] = {}
        bad = 0
        if not p.is_file():
            return rows, bad
        for line in p.read_text().splitlines():
            if not line.strip():
                continue
            try:
                r = _row_from_json(json.loads(line))
                rows[int(r["case_id"])] = r
            except (ValueError, KeyError, TypeError):
                bad += 1  # a line torn by a kill during its write: that case is rerun
        return rows, bad

    def record(self, outcome: dict) -> dict:
        """Write a finished case: its compact history, its kept files, then its row.

        Parameters
        ----------
        outcome : dict
            :func:`~orchestration.campaign_executor.run_case`'s result: ``row``, ``history`` and
            ``files`` (None: no files kept).

        Returns
        -------
        dict
            The row.
        """
        row = outcome["row"]
        name = case_name(int(row["case_id"]))
        hist = outcome.get("history") or {}
        if hist:
            d = self.dir / "histories"
            d.mkdir(parents=True, exist_ok=True)
            tmp = d / f"{name}.partial.npz"
            np.savez_compressed(tmp, **hist)
            tmp.replace(d / f"{name}.npz")
        files = outcome.get("files")
        if files is not None:
            d = self.dir / "cases" / name
            shutil.rmtree(d, ignore_errors=True)
            d.mkdir(parents=True)
            for fname, data in files.items():
                (d / fname).write_bytes(data)
            (d / "case.json").write_text(jsonio.dumps(row, indent=1, default=jsonable))
        with open(self.dir / "cases.jsonl", "a") as f:
            f.write(json_row(row) + "\n")
            f.flush()
            os.fsync(f.fileno())
        return row

    def write_csv(self, rows: dict[int, dict]) -> Path:
        """Write ``cases.csv`` (through a temporary file and a rename), the rows sorted by case.

        Parameters
        ----------
        rows : dict of int to dict
            Case id -> row.

        Returns
        -------
        pathlib.Path
            The file.
        """
        cols = table_columns(rows.values())
        p = self.dir / "cases.csv"
        tmp = self.dir / "cases.csv.partial"
        with open(tmp, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(cols)
            for cid in sorted(rows):
                r = rows[cid]
                w.writerow([_csv_cell(r.get(c, "")) for c in cols])
        tmp.replace(p)
        return p


def _csv_cell(v) -> str:
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return v.replace("\n", " | ")
    return str(v)


def table_columns(rows: Iterable[dict]) -> list[str]:
    """The columns of ``cases.csv`` for these rows.

    Parameters
    ----------
    rows : iterable of dict
        The case rows.

    Returns
    -------
    list of str
        :data:`ROW_FIELDS` present, then ``param.*``, ``pass.*``, ``margin.*``, ``metric.*``
        (each sorted), then the rest.
    """
    keys: set[str] = set()
    for r in rows:
        keys.update(r)
    fixed = [k for k in ROW_FIELDS if k in keys] if keys else list(ROW_FIELDS)
    groups = []
    for prefix in ("param.", "pass.", "margin.", "metric."):
        groups += sorted(k for k in keys if k.startswith(prefix))
    rest = sorted(keys - set(fixed) - set(groups))
    return fixed + groups + rest


def load_cases(out_dir: str | Path) -> list[dict]:
    """The finished rows of a campaign folder.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The campaign folder.

    Returns
    -------
    list of dict
        The rows of ``cases.jsonl``, sorted by case (a torn last line ignored).
    """
    rows, _ = CampaignStore(out_dir).read_rows()
    return [rows[k] for k in sorted(rows)]
