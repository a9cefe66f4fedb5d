"""Result writing of a co-simulation run: streamed CSV, a binary .npz, and a metadata file.

The CSV is written row by row while the run goes, flushed in whole rows every second of wall
time, so a run stopped by an error, by Ctrl-C or killed (``kill -9``, a power cut) keeps
everything computed up to its last flush; the .npz and the final metadata (scenario and its
hash, package and FMU versions, master statistics, the stop reason) are written when the run
ends, however it ends, each to a temporary name first and then renamed, so that neither is ever
half written.  A run writes a first metadata file when it starts (``completed: false``, no stop
reason yet): a folder whose run was killed is still a run folder, whose CSV
:func:`load_results` reads up to its last complete row.  Every row's time is the time at which
its values hold.  Columns are ``<instance>.<variable_with_unit_suffix>``.

A write that fails (a full disk: ``ENOSPC``; a file size limit) raises
:class:`ResultsWriteError`, which names the file; the run stops and says so.  An output folder
that cannot be written to is refused before the run starts (:func:`prepare_output_dir`).
"""
from __future__ import annotations

import csv
import io
import json
import os
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from hsv_components import jsonio
from hsv_components.units import DEG, FT

#: the stop reason of the metadata a run writes when it starts (replaced when it ends)
NO_STOP_REASON_YET = ("no stop reason recorded: the run is still going, or its process was killed (kill -9, a "
                      "power cut) before it could record one; the rows written up to then are in the CSV")
#: rows per block of the in-memory copy of the results (float64)
_BLOCK_ROWS = 4096


class OutputFolderError(ValueError):
    """The output folder cannot be created or written to (refused before the run starts)."""


class ResultsWriteError(OSError):
    """Writing a result file failed (a full disk, a size limit, ...); ``path`` is the file."""

    def __init__(self, path: Path, exc: OSError):
        super().__init__(exc.errno, f"cannot write {path}: {exc.strerror or exc}")
        self.path = Path(path)
        self.cause = exc


class RunFolderError(ValueError):
    """A folder that is not a readable run folder (``hsv-cosim compare``, ``plot``)."""


def prepare_output_dir(out_dir: str | Path) -> Path:
    """Create ``out_dir`` (and its parents) and check that a file can be written there.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The output folder.

    Returns
    -------
    pathlib.Path
        The folder.

    Raises
    ------
    OutputFolderError
        With the folder and the operating system's reason (read-only, not a folder, ...).
    """
    out = Path(out_dir)
    probe = out / f".hsv-cosim-write-test-{os.getpid()}"
    try:
        out.mkdir(parents=True, exist_ok=True)
        with open(probe, "w") as f:
            f.write("x")
        probe.unlink()
    except OSError as exc:
        raise OutputFolderError(f"output folder {str(out)!r}: cannot write the results there "
                                f"({exc.strerror or exc}); allowed: a folder this user can create and write to") from None
    return out


def check_output_dir(out_dir: str | Path) -> None:
    """:func:`prepare_output_dir` as a check: raise its :class:`OutputFolderError` if ``out_dir``
    cannot be made and written, and leave nothing behind (the folders it had to create are
    removed again), so that a command refused later for another reason wrote nothing.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The output folder.

    Raises
    ------
    OutputFolderError
        If the folder cannot be made and written.
    """
    out = Path(out_dir)
    missing = []
    p = out
    while not p.exists() and p != p.parent:
        missing.append(p)
        p = p.parent
    prepare_output_dir(out)
    for folder in missing:  # deepest first
        try:
            folder.rmdir()
        except OSError:
            break


def remove_stale_results(out_dir: Path, base: str) -> None:
    """Delete the result files of an earlier run in ``out_dir`` (a stale .npz would otherwise be
    read in place of the new run's CSV).

    Parameters
    ----------
    out_dir : pathlib.Path
        The output folder.
    base : str
        Base name of the result files (``<base>.csv``, ``<base>.npz``).

    Raises
    ------
    OutputFolderError
        If a file exists and cannot be removed.
    """
    for name in (f"{base}.csv", f"{base}.npz", "metadata.json"):
        try:
            (Path(out_dir) / name).unlink()
        except FileNotFoundError:
            pass
        except OSError as exc:
            raise OutputFolderError(f"output folder {str(out_dir)!r}: cannot replace the earlier {name} "
                                    f"({exc.strerror or exc})") from None


def write_atomic(path: Path, data: bytes | str) -> None:
    """Write ``path`` through a temporary file in the same folder and a rename (never half written).

    Parameters
    ----------
    path : pathlib.Path
        The file.
    data : bytes or str
        The content (a str is UTF-8 encoded).

    Raises
    ------
    ResultsWriteError
        If the file cannot be written (the temporary file is removed).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise ResultsWriteError(path, exc) from None


def write_metadata(out_dir: Path, metadata: dict[str, Any]) -> None:
    """Write ``metadata.json`` (strict JSON, atomically) into ``out_dir``.

    Parameters
    ----------
    out_dir : pathlib.Path
        The run folder.
    metadata : dict
        The record.

    Raises
    ------
    ResultsWriteError
        If the file cannot be written.
    """
    write_atomic(Path(out_dir) / "metadata.json", jsonio.dumps(metadata, indent=2, default=_jsonable))


class ResultWriter:
    """Observer of a run: ``record(t_s, values)`` for each output row, ``close(metadata)``."""

    #: wall time between two flushes of the CSV [s]
    FLUSH_INTERVAL_S = 1.0

    def __init__(self, out_dir: Path, base: str, columns: list[str], formats=("csv", "npz")):
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.base = base
        self.columns = list(columns)
        self.formats = tuple(formats)
        self._width = len(self.columns) + 1
        self._blocks: list[np.ndarray] = []
        self._block = np.empty((_BLOCK_ROWS, self._width))
        self._n_in_block = 0
        self._csv_file = None
        self._pending: list[str] = []
        self._last_flush = time.monotonic()
        #: problems of the result files (a failed write), for the metadata
        self.problems: list[str] = []
        self.csv_path = self.out_dir / f"{base}.csv"
        if "csv" in self.formats:
            try:
                self._csv_file = self._open_csv(self.csv_path)
                self._csv_file.write(self._line(["time_s"] + self.columns))
                self._csv_file.flush()
            except OSError as exc:
                raise ResultsWriteError(self.csv_path, exc) from None

    def _open_csv(self, path: Path):
        """The CSV file object (a seam for the full-disk test)."""
        return open(path, "w", newline="")

    @staticmethod
    def _line(fields) -> str:
        buf = io.StringIO()
        csv.writer(buf).writerow(fields)
        return buf.getvalue()

    @property
    def n_rows(self) -> int:
        return len(self._blocks) * _BLOCK_ROWS + self._n_in_block

    def record(self, t_s: float, values: list[float]) -> None:
        """Add one output row (the CSV is flushed every ``FLUSH_INTERVAL_S``).

        Parameters
        ----------
        t_s : float
            Time [s].
        values : list of float
            The values of the columns, in the writer's order (SI).

        Raises
        ------
        ResultsWriteError
            If a flush of the CSV fails.
        """
        row = [t_s] + [float(v) for v in values]
        self._block[self._n_in_block] = row
        self._n_in_block += 1
        if self._n_in_block == _BLOCK_ROWS:
            self._blocks.append(self._block)
            self._block = np.empty((_BLOCK_ROWS, self._width))
            self._n_in_block = 0
        if self._csv_file is not None:
            self._pending.append(",".join(map(repr, row)) + "\r\n")
            now = time.monotonic()
            if now - self._last_flush > self.FLUSH_INTERVAL_S:
                self.flush()
                self._last_flush = now

    def flush(self) -> None:
        """Write the pending CSV rows (whole rows) and flush them to the operating system."""
        if self._csv_file is None or not self._pending:
            return
        text = "".join(self._pending)
        self._pending = []
        try:
            self._csv_file.write(text)
            self._csv_file.flush()
        except OSError as exc:
            self._abandon_csv()
            raise ResultsWriteError(self.csv_path, exc) from None

    def _abandon_csv(self) -> None:
        f, self._csv_file = self._csv_file, None
        try:
            f.close()
        except OSError:
            pass

    def as_arrays(self) -> dict[str, np.ndarray]:
        data = np.vstack(self._blocks + [self._block[:self._n_in_block]])
        out = {"time_s": data[:, 0]}
        for j, c in enumerate(self.columns):
            out[c] = data[:, j + 1]
        return out

    def close(self, metadata: dict[str, Any]) -> None:
        """Finish the CSV, write the .npz and the metadata.  Each is tried even if another
        failed; a failure is listed in ``metadata["result_files_problems"]`` (when the
        metadata itself can still be written) and then raised as :class:`ResultsWriteError`.

        Parameters
        ----------
        metadata : dict
            The run's metadata.
        """
        first: ResultsWriteError | None = None
        if self._csv_file is not None:
            try:
                self.flush()
                f, self._csv_file = self._csv_file, None
                f.close()
            except ResultsWriteError as exc:
                first = exc
            except OSError as exc:
                first = ResultsWriteError(self.csv_path, exc)
            if first is not None:
                self.problems.append(f"{self.csv_path.name}: {first.strerror}")
        if "npz" in self.formats:
            path = self.out_dir / f"{self.base}.npz"
            buf = io.BytesIO()
            np.savez_compressed(buf, **self.as_arrays())
            try:
                write_atomic(path, buf.getvalue())
            except ResultsWriteError as exc:
                first = first or exc
                self.problems.append(f"{path.name}: {exc.strerror}")
        if self.problems:
            metadata = dict(metadata, result_files_problems=list(self.problems))
        try:
            write_metadata(self.out_dir, metadata)
        except ResultsWriteError as exc:
            first = first or exc
        if first is not None:
            raise first


def _jsonable(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return str(v)


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    """The CSV's columns; an incomplete last row (a run killed while it wrote) is left out."""
    with open(path, newline="") as f:
        text = f.read()
    lines = text.splitlines(keepends=True)
    if not lines:
        raise RunFolderError(f"{path}: empty (not even the header row)")
    head = next(csv.reader([lines[0]]))
    rows = []
    for i, line in enumerate(lines[1:], start=2):
        complete = line.endswith("\n")
        fields = line.strip().split(",")
        try:
            values = [float(x) for x in fields]
        except ValueError:
            values = None
        if values is None or len(values) != len(head):
            if i == len(lines) and not complete:
                break  # the last row of a killed run, cut by the kill
            raise RunFolderError(f"{path}, line {i}: {len(fields)} fields, expected {len(head)} numbers")
        if i == len(lines) and not complete:
            break  # a last row without its line end may be cut inside a number
        rows.append(values)
    data = np.array(rows, dtype=float) if rows else np.zeros((0, len(head)))
    return {h: data[:, j] for j, h in enumerate(head)}


def load_results(run_dir: Path) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays (from the .npz, else the CSV) and the metadata of a run folder.

    A folder whose run was killed has the metadata of its start (``completed`` false, the stop
    reason :data:`NO_STOP_REASON_YET`) and its CSV up to the last flushed row.

    Parameters
    ----------
    run_dir : pathlib.Path
        The run or reference folder.

    Returns
    -------
    columns : dict of str to numpy.ndarray
        ``time_s`` [s] and each recorded variable (SI).
    metadata : dict
        The contents of ``metadata.json``.

    Raises
    ------
    RunFolderError
        The folder has no metadata.json or no readable result file.
    """
    run_dir = Path(run_dir)
    try:
        meta = json.loads((run_dir / "metadata.json").read_text())
    except FileNotFoundError:
        raise RunFolderError(f"{run_dir}: no metadata.json: not a run folder (hsv-cosim run/reference -o DIR)") from None
    except (OSError, ValueError) as exc:
        raise RunFolderError(f"{run_dir}/metadata.json: cannot be read ({exc})") from None
    base = meta.get("results_base", "results")
    npz = run_dir / f"{base}.npz"
    if npz.exists():
        try:
            with np.load(npz) as d:
                return {k: d[k] for k in d.files}, meta
        except (OSError, ValueError, zipfile.BadZipFile):
            pass  # unreadable: the CSV has the same rows
    path = run_dir / f"{base}.csv"
    if not path.exists():
        raise RunFolderError(f"{run_dir}: neither {base}.npz nor {base}.csv (stop reason: "
                             f"{meta.get('stop_reason', '-')})")
    return _read_csv(path), meta


#: times closer than this are the same time [s] (the master's times are whole ticks of 1 ns)
TIME_TOL_S = 1e-9


def time_range(a: dict[str, np.ndarray]) -> tuple[float, float] | None:
    """The first and last time of a run's columns [s], or None without rows.

    Parameters
    ----------
    a : dict of str to numpy.ndarray
        The run's columns (``time_s`` [s]).

    Returns
    -------
    tuple of float or None
        ``(first, last)`` [s].
    """
    t = a["time_s"]
    return (float(t[0]), float(t[-1])) if t.size else None


def common_range(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> tuple[float, float] | None:
    """The time range both runs cover, or None.

    Parameters
    ----------
    a, b : dict of str to numpy.ndarray
        The two runs' columns (``time_s`` [s] and the variables).

    Returns
    -------
    tuple of float or None
        ``(start, end)`` [s].
    """
    ra, rb = time_range(a), time_range(b)
    if ra is None or rb is None:
        return None
    lo, hi = max(ra[0], rb[0]), min(ra[1], rb[1])
    return (lo, hi) if lo <= hi + TIME_TOL_S else None


def ranges_differ(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> bool:
    """Whether the two runs' time ranges differ (beyond ``TIME_TOL_S`` at either end).

    Parameters
    ----------
    a, b : dict of str to numpy.ndarray
        The two runs' columns (``time_s`` [s] and the variables).

    Returns
    -------
    bool
        True if they differ (or only one run has rows).
    """
    ra, rb = time_range(a), time_range(b)
    if ra is None or rb is None:
        return ra != rb
    return abs(ra[0] - rb[0]) > TIME_TOL_S or abs(ra[1] - rb[1]) > TIME_TOL_S


def compare_runs(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> dict[str, float]:
    """Largest absolute difference of every common column, on ``a``'s times (b interpolated).

    Only ``a``'s times inside the common time range count (no extrapolation: a run that stopped
    early is compared where it has values; :func:`ranges_differ` says whether the ranges
    differ, :func:`common_range` what was compared); a column with no such time is left out.

    Parameters
    ----------
    a, b : dict of str to numpy.ndarray
        The two runs' columns (``time_s`` [s] and the variables).

    Returns
    -------
    dict of str to float
        Column -> largest absolute difference (in the column's SI unit).
    """
    out = {}
    ta, tb = a["time_s"], b["time_s"]
    if ta.size == 0 or tb.size == 0:
        return out
    sel = (ta >= tb[0] - TIME_TOL_S) & (ta <= tb[-1] + TIME_TOL_S)
    if not np.any(sel):
        return out
    ts = ta[sel]
    for k in sorted(set(a) & set(b) - {"time_s"}):
        bi = np.interp(ts, tb, np.asarray(b[k], dtype=float))
        out[k] = float(np.max(np.abs(np.asarray(a[k], dtype=float)[sel] - bi)))
    return out


def comparison_table(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> list[dict]:
    """:func:`compare_runs` with, per column, where the largest difference is and its size in
    the thesis's units (deg for ``_rad``, deg/s for ``_rad_s``, ft for ``_m``, ft/s for ``_m_s``),
    sorted by column name.

    Parameters
    ----------
    a, b : dict of str to numpy.ndarray
        The two runs' columns (``time_s`` [s] and the variables).

    Returns
    -------
    list of dict
        ``column``, ``max_abs_diff`` (SI), ``at_time_s`` [s], ``max_abs_diff_thesis_units`` and
        ``thesis_unit`` (empty for a column kept in SI).
    """
    scale = (("_rad_s", DEG, "deg/s"), ("_rad", DEG, "deg"), ("_m_s", FT, "ft/s"), ("_m", FT, "ft"))
    ta, tb = a["time_s"], b["time_s"]
    rows = []
    diffs = compare_runs(a, b)
    if not diffs:
        return rows
    sel = (ta >= tb[0] - TIME_TOL_S) & (ta <= tb[-1] + TIME_TOL_S)
    ts = ta[sel]
    for k, d in diffs.items():
        dev = np.abs(np.asarray(a[k], dtype=float)[sel] - np.interp(ts, tb, np.asarray(b[k], dtype=float)))
        i = int(np.nanargmax(dev)) if np.any(np.isfinite(dev)) else 0
        factor, unit = 1.0, ""
        for suffix, f, u in scale:
            if k.endswith(suffix):
                factor, unit = f, u
                break
        rows.append({"column": k, "max_abs_diff": d, "at_time_s": float(ts[i]),
                     "max_abs_diff_thesis_units": d / factor, "thesis_unit": unit})
    return rows


def comparison_report(a: dict[str, np.ndarray], meta_a: dict, b: dict[str, np.ndarray], meta_b: dict) -> dict:
    """Everything ``hsv-cosim compare`` says: the columns' deviations on the common time range,
    the two ranges, whether they differ, the runs' stop reasons, the columns of only one run.

    Parameters
    ----------
    a : dict of str to numpy.ndarray
        The first run's columns.
    meta_a : dict
        Its metadata.
    b : dict of str to numpy.ndarray
        The second run's columns.
    meta_b : dict
        Its metadata.

    Returns
    -------
    dict
        ``time_range_s``, ``ranges_differ``, ``completed``, ``stop_reason``, ``only_in_a``,
        ``only_in_b`` and ``columns`` (:func:`comparison_table`).
    """
    ra, rb, rc = time_range(a), time_range(b), common_range(a, b)
    return {
        "time_range_s": {"a": list(ra) if ra else None, "b": list(rb) if rb else None,
                         "common": list(rc) if rc else None},
        "ranges_differ": ranges_differ(a, b),
        "completed": {"a": meta_a.get("completed"), "b": meta_b.get("completed")},
        "stop_reason": {"a": meta_a.get("stop_reason"), "b": meta_b.get("stop_reason")},
        "only_in_a": sorted(set(a) - set(b)), "only_in_b": sorted(set(b) - set(a)),
        "columns": comparison_table(a, b),
    }
