"""Composition root of a co-simulation run: scenario -> FMUs -> master -> results.

The only place that knows the scenario, the FMUs, the master and the result writer at once
(STYLE G9); the master itself is built by :mod:`orchestration.composition`.  :func:`run_scenario` validates the scenario (schema, then against the FMUs'
model descriptions), builds the built-in FMUs if needed (cached by a hash of their sources),
instantiates them, initializes the loop (initial links: the plant's trim inputs become the
actuators' initial positions), applies the scenario's events at their exact times, writes the
results while the run goes and the metadata when it ends -- however it ends.

How a run ends is recorded in ``metadata.json`` (written when the run starts, rewritten when
it ends): ``completed`` is true only when the stop time was reached; otherwise ``stop_reason``
says why it stopped -- the FMU's reason (a Discard, an envelope limit), a failed write of the
results (a full disk), an internal error (with its traceback), or ``interrupted by the user``
for a Ctrl-C, wherever it lands (in the master, in the result writer, inside an FMU's doStep,
where fmpy sees only an FMU error).  What was computed is kept in every case.

The actuators start on the trim, but the IMC controller is designed on the CDM, so at the
truth-model trim its first commands are not the trim inputs (Table 3.1 trim: the offset that
reconciles them is +0.38 deg of elevator and -0.198 of phi) and a trim hold with the thesis's
law starts with a transient (phi +0.152, alpha 0.18 deg, then a steady gamma of 0.019 deg).  The controller FMU's
``trim_offset`` option removes it (:mod:`hsv_components.control.trim_offset`): the initial
links also give it the plant's trim inputs, from which it solves, at initialization, the
offset that makes its first commands the trim inputs; ``scenarios/trim_hold.toml`` turns it on.

Building the master from the scenario (the FMUs, the connections, the initialization with the
initial links) is :mod:`orchestration.composition`, which the campaigns and the SSP export use
too.  A scenario's commands through the monolithic reference instead (``hsv-cosim reference``)
are :mod:`orchestration.scenario_reference`.
"""
from __future__ import annotations

import contextlib
import os
import platform
import signal
import socket
import threading
import time
import traceback
from dataclasses import dataclass, field
from datetime import datetime
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

from .composition import check_scenario_fmus, initialize, instantiate
from .fmi_binding import FmuInstance
from .limits_report import scenario_limits
from .master import Master, MasterError, RunStatistics, RunStopped
from .progress import ProgressBar, setup_step
from .results import (NO_STOP_REASON_YET, OutputFolderError, ResultsWriteError, ResultWriter, prepare_output_dir,
                      remove_stale_results, write_metadata)
from .scenario import Event, ScenarioError, load_scenario
from .step_control import to_ticks


@dataclass
class RunResult:
    out_dir: Path
    completed: bool
    stop_reason: str
    statistics: dict
    metadata: dict
    #: stopped by Ctrl-C (``hsv-cosim run`` exits with 130)
    interrupted: bool = False
    #: result files that could not be written (a full disk), with the reason
    problems: list[str] = field(default_factory=list)


class _Events:
    """The scenario's events as input changes at exact times (set, step, ramp).

    A ``set`` at the start time is a start value (:func:`initialize` applies it before the
    FMUs initialize) and is not applied again."""

    def __init__(self, events: list[Event], master: Master, start_time_s: float):
        self.master = master
        self.pending = sorted((e for e in events if not (e.action == "set" and e.time_s <= start_time_s)),
                              key=lambda e: e.time_s)
        self.ramps: list[tuple[Event, float, float]] = []  # (event, start value, target)

    def stop_times(self) -> list[float]:
        out = []
        for e in self.pending:
            out.append(e.time_s)
            if e.action == "ramp":
                out.append(e.time_s + e.duration_s)
        return out

    def apply(self, t_s: float) -> None:
        eps = 1e-9
        while self.pending and self.pending[0].time_s <= t_s + eps:
            e = self.pending.pop(0)
            inst, var = e.variable.split(".", 1)
            value = e.si_value()
            if e.action == "set":
                self.master.set_input(inst, var, value)
            elif e.action == "step":
                self.master.set_input(inst, var, self.master.instances[inst].get_value(var) + value)
            else:
                start = self.master.instances[inst].get_value(var)
                self.ramps.append((e, start, value))
        keep = []
        for e, start, target in self.ramps:
            inst, var = e.variable.split(".", 1)
            frac = min(1.0, max(0.0, (t_s - e.time_s) / e.duration_s))
            self.master.set_input(inst, var, start + frac * (target - start))
            if frac < 1.0:
                keep.append((e, start, target))
        self.ramps = keep


def _versions(instances: dict[str, FmuInstance]) -> dict[str, Any]:
    out = {"python": platform.python_version()}
    for pkg in ("hsv-cosim", "numpy", "scipy", "fmpy", "pythonfmu", "numba"):
        try:
            out[pkg] = importlib_metadata.version(pkg)
        except importlib_metadata.PackageNotFoundError:
            out[pkg] = None
    out["fmus"] = {n: {"path": i.path, "guid": i.md.guid, "generation_tool": i.md.generationTool,
                       "model_identifier": i.md.coSimulation.modelIdentifier} for n, i in instances.items()}
    return out


class _InterruptWatch:
    """Notes a Ctrl-C (SIGINT) wherever it lands during a run.

    In the main thread, the SIGINT handler in place (Python's, which raises KeyboardInterrupt,
    or a campaign worker's) is wrapped: the wrapper notes the signal, then calls it.  A
    KeyboardInterrupt raised inside an FMU's doStep comes back from the FMU as an error status
    (an FMI call exception or a RunStopped of the master), so the run's exception alone does
    not say that the user stopped it: the note does.  While :meth:`deferred` is active (the
    metadata being written) a Ctrl-C is only noted and takes effect when the block ends."""

    def __init__(self):
        self.seen = False
        self._prev = None
        self._defer = False
        self._pending = False

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            prev = signal.getsignal(signal.SIGINT)
            if callable(prev):  # not SIG_IGN / SIG_DFL
                self._prev = prev
                signal.signal(signal.SIGINT, self._handler)
        return self

    def _handler(self, signum, frame):
        self.seen = True
        if self._defer:
            self._pending = True
            return
        self._prev(signum, frame)

    @contextlib.contextmanager
    def deferred(self):
        self._defer = True
        try:
            yield
        finally:
            self._defer = False

    def __exit__(self, *exc):
        if self._prev is not None:
            signal.signal(signal.SIGINT, self._prev)
            if self._pending:
                self._pending = False
                self._prev(signal.SIGINT, None)  # the Ctrl-C that came while the metadata was written
        return False


def _where_interrupt_landed(master) -> str:
    """The FMU call a Ctrl-C interrupted (its FMU logged the KeyboardInterrupt as an error and
    the FMI library handed the interrupt back to the master), else "the master"."""
    for name, inst in (master.instances.items() if master is not None else ()):
        for status, text in reversed(inst.messages):
            if status >= 3 and "KeyboardInterrupt" in text:
                return f"{name}: {text}"[:400]
    return "the master"


def _mentions_interrupt(exc: BaseException) -> bool:
    """An FMU error whose logged message is a KeyboardInterrupt (outside the main thread the
    signal cannot be noted; the FMU's log still says it)."""
    return "KeyboardInterrupt" in str(exc)


def run_scenario(path: str | Path, out_dir: str | Path, fmu_dir: Path | None = None,
                 progress: bool = True, build_fmus: bool = True) -> RunResult:
    """Run a scenario file end to end; see the module docstring.

    Before anything runs, the scenario is validated against the FMUs' model descriptions and
    the output folder is created and checked for writing.  ``metadata.json`` is written then
    (``completed`` false, no stop reason yet: what a run killed with ``kill -9`` leaves) and
    rewritten when the run ends, however it ends.

    Parameters
    ----------
    path : str or pathlib.Path
        The scenario file.
    out_dir : str or pathlib.Path
        The output folder (created if needed).
    fmu_dir : pathlib.Path, optional
        Folder of the FMUs (default: the project's, built when their sources changed).
    progress : bool, optional
        Print the set-up steps and a progress bar.
    build_fmus : bool, optional
        False: run the FMUs in ``fmu_dir`` as they are, never building one (a campaign's case:
        :func:`orchestration.composition.fmu_paths`).

    Returns
    -------
    RunResult
        ``completed`` only when the stop time was reached; a run stopped by the FMUs or the
        master (``RunStopped``), by a failed write of the results or by Ctrl-C
        (``interrupted``) returns with its reason.

    Raises
    ------
    ScenarioError, OutputFolderError
        Before anything runs (nothing is written).
    RunStopped
        The FMUs could not be initialized (e.g. a plant start without a trim: ``hsv-cosim run``
        checks it before, :func:`check_initial_conditions`; a campaign counts such a case as
        failed), recorded in the metadata first.
    Exception
        Anything else (a set-up error of the master, an internal error), recorded in the
        metadata (stop reason and traceback) first.
    """
    sc, digest = load_scenario(path)
    paths = check_scenario_fmus(sc, str(path), fmu_dir, build_fmus)
    out = prepare_output_dir(out_dir)
    remove_stale_results(out, sc.outputs.file)
    t_wall = time.perf_counter()
    t0, t1 = sc.scenario.start_time_s, sc.scenario.stop_time_s
    meta: dict[str, Any] = {
        "scenario": {"name": sc.scenario.name, "file": str(path), "sha256": digest,
                     "content": Path(path).read_text()},
        "stop_reason": NO_STOP_REASON_YET, "completed": False, "interrupted": False,
        "start_time_s": t0, "stop_time_s": t1, "end_time_s": t0,
        "started_at": datetime.now().isoformat(timespec="seconds"), "host": socket.gethostname(),
        "pid": os.getpid(), "results_base": sc.outputs.file,
    }
    try:
        write_metadata(out, meta)
    except ResultsWriteError as exc:
        raise OutputFolderError(f"output folder {str(out)!r}: cannot write metadata.json ({exc.strerror})") from None
    master: Master | None = None
    writer: ResultWriter | None = None
    bar = None
    phase = "building and instantiating the FMUs"
    stop_reason, completed, interrupted = NO_STOP_REASON_YET, False, False
    error: BaseException | None = None
    caught: BaseException | None = None  # what carried a Ctrl-C (for the metadata)
    problems: list[str] = []
    with _InterruptWatch() as watch:
        try:
            try:
                with setup_step("loading and initializing the FMUs", enabled=progress, kernels=True):
                    master = instantiate(sc, paths)
                    phase = "initializing the FMUs"
                    initialize(master, sc)
                phase = "opening the result files"
                cols = sc.outputs.variables or [f"{n}.{v.name}" for n, i in master.instances.items()
                                                for v in i.md.modelVariables
                                                if v.causality == "output" and v.type in ("Real", "Integer", "Boolean")]
                read_row = master.reader(cols)  # one FMI call per FMU and type for a result row
                writer = ResultWriter(out, sc.outputs.file, cols, sc.outputs.formats)
                phase = "running"
                n_out = sc.output_rows() - 1
                out_times = [t0 + k * sc.outputs.interval_s for k in range(1, n_out + 1)]
                events = _Events(list(sc.events), master, t0)
                events.apply(t0)

                def sample(t_s: float) -> None:
                    writer.record(t_s, read_row())

                sample(t0)
                next_out = [0]
                bar = ProgressBar(t1, start=t0, unit="s", enabled=progress)

                def on_step(t_s: float, h_s: float, accepted: bool) -> None:
                    k = next_out[0]
                    if k < len(out_times) and out_times[k] <= t_s + 1e-9:
                        # a row holds the values from its time on: the events of that instant first
                        # (a controller's outputs follow its inputs at once, direct feedthrough)
                        events.apply(t_s)
                    while k < len(out_times) and out_times[k] <= t_s + 1e-9:
                        sample(out_times[k])
                        k += 1
                    next_out[0] = k
                    if bar.due():
                        el = time.perf_counter() - bar.t0  # the loop's own time, not the set-up's
                        rt = f"{(t_s - t0) / el:6.1f}x" if el >= 0.5 else "     …"  # too early to say
                        bar.update(t_s, f"{rt} real time  h {h_s:.3g} s  "
                                        f"{master.stats.accepted_steps} steps ({master.stats.rejected_steps} rejected)")

                master.run(t1, stops_s=out_times, on_step=on_step, before_step=events.apply,
                           events_s=events.stop_times())
                if master.t_ticks >= to_ticks(t1 - t0):
                    stop_reason, completed = "stop time reached", True
                else:  # pragma: no cover - the master returns only at the stop time
                    stop_reason = f"the master returned at t={master.time_s():.9g} s, before the stop time {t1:g} s"
            except RunStopped as exc:
                caught = exc
                if phase == "running":
                    stop_reason = exc.reason
                else:  # before the loop: raised after the metadata is written
                    what = "initialization failed" if phase == "initializing the FMUs" else phase
                    stop_reason, error = f"{what}: {exc.reason}", exc
            except ResultsWriteError as exc:
                caught = exc
                at = master.time_s() if master is not None else t0
                kept = (f"the rows before it are in {writer.csv_path.name}"
                        if writer is not None and "csv" in sc.outputs.formats
                        else "the rows computed are kept for the .npz")
                stop_reason = f"the results could not be written at t={at:.6g} s: {exc.strerror}; {kept}"
                problems.append(str(exc.strerror))
            except KeyboardInterrupt as exc:
                caught, interrupted = exc, True
            except Exception as exc:
                caught = exc
                stop_reason, error = f"{phase}: {type(exc).__name__}: {exc}", exc
                if not isinstance(exc, (ScenarioError, MasterError)):
                    meta["error"] = {"type": type(exc).__name__, "message": str(exc),
                                     "traceback": traceback.format_exc(limit=20)}
        finally:  # however the run ends (a Ctrl-C on the way out too): the metadata
            with watch.deferred():
                if watch.seen or interrupted or (error is not None and _mentions_interrupt(error)) \
                        or (not completed and _mentions_interrupt(stop_reason)):
                    at = master.time_s() if master is not None else t0
                    stop_reason = f"interrupted by the user (Ctrl-C) at t={at:.6g} s while {phase}"
                    interrupted, completed, error = True, False, None
                    meta.pop("error", None)
                    # where it landed: KeyboardInterrupt in the master's own code, or an FMU error
                    # (the interrupt raised inside an FMU's doStep comes back as its error status)
                    meta["interrupt_seen_as"] = (f"{type(caught).__name__}: {caught}"[:400] if caught is not None
                                                 else "no exception (noted by the signal handler)")
                    meta["interrupt_landed_in"] = _where_interrupt_landed(master)
                if bar is not None and progress:
                    with contextlib.suppress(Exception):
                        el = time.perf_counter() - bar.t0
                        bar.update(master.time_s(), f"{(master.time_s() - t0) / max(el, 1e-9):.1f}x real time  "
                                                    f"{master.stats.accepted_steps} steps", force=True)
                        bar.close()
                stats = master.stats.to_dict() if master is not None else RunStatistics().to_dict()
                meta.update({
                    "versions": _versions(master.instances if master is not None else {}),
                    "master": {"mode": sc.master.mode, "exchange": sc.master.exchange,
                               "order": master.order if master is not None else [],
                               "monitored": master.monitored_names if master is not None else []},
                    "statistics": stats,
                    "stop_reason": stop_reason, "completed": completed, "interrupted": interrupted,
                    "end_time_s": master.time_s() if master is not None else t0,
                    "wall_time_s": time.perf_counter() - t_wall,
                })
                try:
                    if writer is not None:
                        try:
                            meta["limits"] = scenario_limits(writer.as_arrays(), sc)
                        except Exception as exc:  # the report is an extra: the metadata is written anyway
                            meta["limits"] = {"error": f"{type(exc).__name__}: {exc}"}
                        writer.close(meta)
                    else:
                        write_metadata(out, meta)
                except ResultsWriteError as exc:
                    if exc.path.name == "metadata.json":
                        problems.append(f"metadata.json: {exc.strerror}")
                finally:
                    if writer is not None:
                        problems += writer.problems
                    if master is not None:
                        master.terminate()
    if error is not None:
        raise error
    return RunResult(out, completed, stop_reason, meta["statistics"], meta, interrupted, problems)
