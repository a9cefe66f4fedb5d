"""Runs a campaign's cases: one case in a worker (:func:`run_case`, through
:func:`orchestration.run.run_scenario`, the run's own composition), the local process pool
(:func:`run_local`, with its SIGINT handling) and a Dask cluster (:func:`run_dask`).

Local workers: a ``concurrent.futures.ProcessPoolExecutor`` with the ``spawn`` start method
(pythonfmu FMUs load a Python interpreter's state into their process; never fork after FMUs
were loaded); a worker process that dies breaks the pool, which is restarted and the cases that
were running retried (twice: an error).  Ctrl-C: the workers see the same SIGINT; a running case
stops and is not recorded (:class:`CaseInterrupted`).
"""
from __future__ import annotations

import math
import multiprocessing
import os
import shutil
import signal
import socket
import sys
import tempfile
import threading
import time
import traceback
import uuid
from collections import Counter, deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .campaign_criteria import compact_history, evaluate_criteria, run_metrics
from .campaign_plan import CampaignError, CasePlan, case_scenario, fmu_hash
from .composition import fmu_paths
from .master import RunStopped
from .progress import ProgressBar
from .results import load_results
from .run import run_scenario
from .scenario import Scenario
from .scenario_toml import scenario_to_toml


class CaseInterrupted(Exception):
    """A case stopped by Ctrl-C in its worker: not a result, it is rerun on resume."""


# ---------------------------------------------------------------------------------------
# one case in a worker
@dataclass(frozen=True)
class CaseTask:
    """Everything a worker needs for one case (picklable; no open files, no FMU)."""

    case: CasePlan
    base: Scenario
    source: str
    fmu_dir: str | None
    extra_columns: tuple[str, ...]
    history_columns: tuple[str, ...]
    #: the plan's FMU hashes (component ``fmu`` -> :func:`~orchestration.campaign_plan.fmu_hash`):
    #: every case runs the FMUs the campaign was planned with
    fmu_hashes: dict = field(default_factory=dict)


_IN_CASE = False
#: a local worker saw Ctrl-C: the running case stops, and the worker starts no other
_INTERRUPTED = False


def _on_sigint(signum, frame):  # installed in local workers (the parent sees the same Ctrl-C)
    global _INTERRUPTED
    _INTERRUPTED = True
    if _IN_CASE:
        raise KeyboardInterrupt


def _worker_init() -> None:
    signal.signal(signal.SIGINT, _on_sigint)


def _read_files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def _now() -> str:
    return datetime.now().isoformat(timespec="milliseconds")


def _base_row(case: CasePlan) -> dict:
    row: dict[str, Any] = {"case_id": case.case_id, "status": "error", "passed": False, "failed_criteria": "",
                           "stop_reason": "", "completed": False, "end_time_s": math.nan, "wall_time_s": math.nan,
                           "worker": f"{socket.gethostname()}:{os.getpid()}", "started_at": _now(),
                           "finished_at": "", "kept": False, "error": ""}
    row.update({f"param.{k}": v for k, v in case.values.items()})
    row.update({f"param.{k}": v for k, v in case.noise_seeds.items()})
    return row


def run_case(task: CaseTask) -> dict:
    """Run one case; returns ``{"row": ..., "history": {...}, "files": {...} or None}``.

    Never raises for a failing or erroring case (the error is in the row); raises
    :class:`CaseInterrupted` only when Ctrl-C stopped it.

    Parameters
    ----------
    task : CaseTask
        The case, its base scenario, the FMU folder and the columns to record.

    Returns
    -------
    dict
        ``row`` (status, criteria outcomes and margins, metrics), ``history`` (the compact
        history) and ``files``.

    Raises
    ------
    CaseInterrupted
        When Ctrl-C stopped the case (or the worker saw it before the start).
    """
    global _IN_CASE
    case, sc_base = task.case, task.base
    if _INTERRUPTED:
        raise CaseInterrupted(f"case {case.case_id}: not started, the worker saw Ctrl-C")
    camp = sc_base.campaign
    t_wall = time.perf_counter()
    row = _base_row(case)
    history: dict[str, np.ndarray] = {}
    tmp = Path(tempfile.mkdtemp(prefix=f"hsv_case_{case.case_id:04d}_"))
    t0, t1 = sc_base.scenario.start_time_s, sc_base.scenario.stop_time_s
    try:
        _IN_CASE = True
        sc = case_scenario(sc_base, case, task.extra_columns)
        (tmp / "scenario.toml").write_text(scenario_to_toml(sc))
        fmu_dir = Path(task.fmu_dir) if task.fmu_dir and Path(task.fmu_dir).is_dir() else None
        if fmu_dir is not None:
            _check_planned_fmus(sc, fmu_dir, task.fmu_hashes)
        try:
            # the campaign's FMUs as they are: a worker never builds (a source edited during the
            # campaign made every worker rebuild into the shared folder, mid-campaign)
            res = run_scenario(tmp / "scenario.toml", tmp, fmu_dir=fmu_dir, progress=False,
                               build_fmus=fmu_dir is None)
            completed, stop_reason = res.completed, res.stop_reason
            end_time_s = float(res.metadata.get("end_time_s", math.nan))
        except RunStopped as exc:  # e.g. initialization failed (an untrimmable dispersed model)
            completed, stop_reason, end_time_s = False, exc.reason, t0
        if _INTERRUPTED:
            raise CaseInterrupted(f"case {case.case_id}: interrupted by Ctrl-C")
        try:
            cols, meta = load_results(tmp)
        except (OSError, ValueError, KeyError):
            cols, meta = {"time_s": np.zeros(0)}, {}
        meta.setdefault("scenario", {}).setdefault("content", (tmp / "scenario.toml").read_text())
        t = np.asarray(cols.get("time_s", np.zeros(0)), dtype=float)
        outcomes = evaluate_criteria(camp, t, cols, completed, end_time_s, t0, t1)
        metrics = run_metrics(cols, meta, completed, stop_reason, t1)
        history = compact_history(t, cols, task.history_columns, t0, t1, camp.history_interval_s)
        passed = all(o.passed for o in outcomes)
        row.update({"status": "passed" if passed else "failed", "passed": passed,
                    "failed_criteria": ";".join(o.name for o in outcomes if not o.passed),
                    "stop_reason": stop_reason, "completed": bool(completed), "end_time_s": end_time_s})
        for o in outcomes:
            row[f"pass.{o.name}"] = o.passed
            row[f"margin.{o.name}{o.margin_unit}"] = o.margin
        details = "; ".join(f"{o.name}: {o.detail}" for o in outcomes if o.detail)
        if details:
            row["criteria_detail"] = details
        row.update(metrics)
    except (KeyboardInterrupt, CaseInterrupted):
        shutil.rmtree(tmp, ignore_errors=True)
        raise CaseInterrupted(f"case {case.case_id}: interrupted by Ctrl-C") from None
    except Exception as exc:  # a real error: a row, not a dead campaign
        if _INTERRUPTED:  # a KeyboardInterrupt inside an FMU comes back as an FMU error
            shutil.rmtree(tmp, ignore_errors=True)
            raise CaseInterrupted(f"case {case.case_id}: interrupted by Ctrl-C ({type(exc).__name__})") from None
        tb = traceback.format_exc(limit=8)
        row.update({"status": "error", "passed": False, "error": f"{type(exc).__name__}: {exc}\n{tb}"[-4000:]})
    finally:
        _IN_CASE = False
    row["wall_time_s"] = time.perf_counter() - t_wall
    row["finished_at"] = _now()
    keep = (camp.keep_failing and not row["passed"]) or (row["passed"] and case.sample)
    row["kept"] = bool(keep)
    files = _read_files(tmp) if keep else None  # the .npz only: case_scenario writes no CSV
    shutil.rmtree(tmp, ignore_errors=True)
    return {"row": row, "history": history, "files": files}


def _check_planned_fmus(sc: Scenario, fmu_dir: Path, planned: dict) -> None:
    """Refuse a case whose FMUs are not the ones its campaign was planned with (rebuilt in the
    folder since, by a run after an edit of their sources)."""
    paths = fmu_paths(sc, fmu_dir, build=False)
    for name, comp in sc.components.items():
        want = planned.get(comp.fmu)
        if want is None:
            continue
        path = Path(paths.get(comp.fmu) or comp.fmu)
        got = fmu_hash(path)
        if got != want:
            raise CampaignError(f"components.{name}: the FMU {path} is not the one this campaign was planned "
                                f"with (hash {got[:16]}, planned {want[:16]}): it was rebuilt since; "
                                "a campaign runs one build of its FMUs (start it again in a new folder)")


def _error_outcome(case: CasePlan, message: str) -> dict:
    row = _base_row(case)
    row.update({"status": "error", "error": message, "finished_at": _now(), "worker": "", "started_at": ""})
    return {"row": row, "history": {}, "files": None}


# ---------------------------------------------------------------------------------------
# executors
class CampaignProgress:
    """The campaign's progress bar and counts (passed, failed, errors, cases per minute)."""

    def __init__(self, total: int, already: int, enabled: bool):
        self.total, self.already = total, already
        self.n = already
        self.passed = 0
        self.failed = 0
        self.errors = 0
        self.t0 = time.perf_counter()
        self.bar = ProgressBar(total, start=already, unit="cases", enabled=enabled) if total > already else None

    def count(self, row: dict) -> None:
        """Count one finished case by its status.

        Parameters
        ----------
        row : dict
            The case row (``status``: ``passed``, ``failed`` or an error).
        """
        self.n += 1
        if row["status"] == "passed":
            self.passed += 1
        elif row["status"] == "failed":
            self.failed += 1
        else:
            self.errors += 1

    def rate_per_min(self) -> float:
        el = time.perf_counter() - self.t0
        return (self.n - self.already) / el * 60.0 if el > 0 else 0.0

    def show(self, running: int, force: bool = False) -> None:
        """Redraw the bar with the pass rate, the failures, the errors and the rate.

        Parameters
        ----------
        running : int
            Cases in flight.
        force : bool, optional
            Redraw even within the bar's update interval.
        """
        if self.bar is None:
            return
        done_here = self.passed + self.failed + self.errors
        rate = 100.0 * self.passed / done_here if done_here else float("nan")
        self.bar.update(self.n, f"{running} in flight  pass {rate:.1f}%  {self.failed} failed  {self.errors} errors  "
                                f"{self.rate_per_min():.2f} cases/min", force=force)

    def close(self, message: str = "") -> None:
        """End the bar (or, without one, print ``message`` to stderr).

        Parameters
        ----------
        message : str, optional
            A last line.
        """
        if self.bar is not None:
            self.bar.close(message)
        elif message:
            print(message, file=sys.stderr)


def run_local(tasks: list[CaseTask], workers: int, max_cases_per_worker: int,
               handle: Callable[[dict], None], progress: CampaignProgress) -> bool:
    """Run ``tasks`` in a spawn process pool.

    Parameters
    ----------
    tasks : list of CaseTask
        The cases to run.
    workers : int
        Worker processes.
    max_cases_per_worker : int
        Cases a worker process runs before it is replaced.
    handle : callable
        Called in this (the parent) process with each case's outcome (:func:`run_case`).
    progress : CampaignProgress
        Shown after every finished case.

    Returns
    -------
    bool
        True if interrupted (Ctrl-C); the cases finished before are handled.
    """
    ctx = multiprocessing.get_context("spawn")
    pending = deque(tasks)
    strikes: Counter[int] = Counter()
    interrupted = False
    while pending and not interrupted:
        ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                                 max_tasks_per_child=max_cases_per_worker)
        inflight: dict = {}
        abandon = False
        try:
            broken = False
            while (pending and not broken and not interrupted) or inflight:
                while pending and not broken and not interrupted and len(inflight) < workers + 1:
                    t = pending.popleft()
                    inflight[ex.submit(run_case, t)] = t
                done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
                for f in done:
                    t = inflight.pop(f)
                    if f.cancelled():
                        continue
                    exc = f.exception()
                    if exc is None:
                        handle(f.result())
                    elif isinstance(exc, BrokenProcessPool):
                        broken = True
                        strikes[t.case.case_id] += 1
                        if strikes[t.case.case_id] >= 2:
                            handle(_error_outcome(t.case, "the worker process died twice while running this case "
                                                          f"({exc}); a crash inside an FMU?"))
                        else:
                            pending.appendleft(t)
                    elif isinstance(exc, CaseInterrupted):
                        interrupted = True  # a worker saw Ctrl-C (the parent may not): stop the campaign
                        for g in inflight:
                            g.cancel()  # the cases not started yet
                    else:
                        handle(_error_outcome(t.case, f"{type(exc).__name__}: {exc}"))
                progress.show(len(inflight))
        except KeyboardInterrupt:
            interrupted = True
            for f in inflight:
                f.cancel()
            running = [f for f in inflight if not f.cancelled()]
            if running:
                print(f"\ninterrupted: stopping the {len(running)} case(s) in flight (Ctrl-C again to abandon them)",
                      file=sys.stderr, flush=True)
            try:
                for f in running:
                    try:
                        outcome = f.result()
                    except (CaseInterrupted, BrokenProcessPool):
                        continue
                    except Exception:
                        continue
                    handle(outcome)  # it finished before the interrupt reached it: a valid result
            except KeyboardInterrupt:
                abandon = True
        finally:
            ex.shutdown(wait=not abandon, cancel_futures=True)
    return interrupted


def run_dask(tasks: list[CaseTask], address: str, handle: Callable[[dict], None], progress: CampaignProgress) -> bool:
    """Run ``tasks`` on a Dask distributed cluster (each worker with one thread).

    Parameters
    ----------
    tasks : list of CaseTask
        The cases to run.
    address : str
        The scheduler's address (``tcp://host:8786``).
    handle, progress
        As for :func:`run_local`.

    Returns
    -------
    bool
        True if interrupted (Ctrl-C).

    Raises
    ------
    CampaignError
        No scheduler at ``address``, no worker, or a worker with more than one thread.
    """
    try:
        # lazy: distributed costs 0.22 s to import (measured); only --scheduler needs it
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - dask[distributed] is a dependency
        raise CampaignError(f"--scheduler needs dask[distributed] ({exc})") from None
    try:
        client = Client(address, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise CampaignError(f"--scheduler {address}: cannot connect to a Dask scheduler ({exc})") from None
    futures: dict = {}
    try:
        threads = client.nthreads()
        if not threads:
            raise CampaignError(f"--scheduler {address}: the cluster has no worker")
        many = {w: n for w, n in threads.items() if n != 1}
        if many:
            raise CampaignError(f"--scheduler {address}: workers {many} run more than one thread; each must run one "
                                "(dask worker --nthreads 1): pythonfmu FMUs share one interpreter per process")
        tag = uuid.uuid4().hex[:8]
        for t in tasks:
            futures[client.submit(run_case, t, pure=False, key=f"hsv-case-{tag}-{t.case.case_id:05d}")] = t
        for f in as_completed(list(futures)):
            t = futures.pop(f)
            try:
                outcome = f.result()
            except CaseInterrupted:
                continue
            except Exception as exc:  # KilledWorker (a crash inside an FMU?), a lost connection ...
                outcome = _error_outcome(t.case, f"{type(exc).__name__}: {exc}")
            handle(outcome)
            progress.show(len(futures))
        return False
    except KeyboardInterrupt:
        client.cancel(list(futures))
        return True
    finally:
        client.close()


# ---------------------------------------------------------------------------------------
# the composition
class sigint_deferred:
    """Hold a SIGINT (Ctrl-C) that arrives inside the block and raise it at the block's end
    (main thread only; elsewhere a no-op)."""

    def __enter__(self):
        self.active = threading.current_thread() is threading.main_thread()
        self.seen = False
        if self.active:
            self.previous = signal.signal(signal.SIGINT, self._hold)
        return self

    def _hold(self, signum, frame):
        self.seen = True

    def __exit__(self, *exc):
        if self.active:
            signal.signal(signal.SIGINT, self.previous)
            if self.seen and exc[0] is None and self.previous not in (signal.SIG_IGN, None):
                raise KeyboardInterrupt
        return False
