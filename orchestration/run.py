"""Composition root of a co-simulation run: scenario -> FMUs -> master -> results.

The only place that knows the scenario, the FMUs, the master and the result writer at once
(STYLE G9).  :func:`run_scenario` validates the scenario (schema, then against the FMUs'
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
``trim_offset`` option removes it (:mod:`hsv_components.controller.trim_offset`): the initial
links also give it the plant's trim inputs, from which it solves, at initialization, the
offset that makes its first commands the trim inputs; ``scenarios/trim_hold.toml`` turns it on.

:func:`run_reference` runs a scenario's commands through the monolithic reference instead
(``hsv-cosim reference``), in the same result format.
"""
from __future__ import annotations

import contextlib
import math
import os
import platform
import signal
import socket
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field
from datetime import datetime
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

from .master import Connection, FmuInstance, Master, MasterError, MasterOptions, RunStatistics, RunStopped
from .progress import ProgressBar, setup_step
from .results import (NO_STOP_REASON_YET, OutputFolderError, ResultsWriteError, ResultWriter, prepare_output_dir,
                      remove_stale_results, write_metadata)
from .scenario import Event, Scenario, ScenarioError, check_against_fmus, load_scenario, variable_table
from .step_control import StepControlParams, to_ticks

#: scenario component ``fmu`` names -> model identifiers of the project's FMUs
BUILTIN_MODEL_IDENTIFIERS = {
    "plant": "HsvTruthModelPlant", "cdm_plant": "HsvCdmPlant", "actuator": "HsvActuator",
    "imc_controller": "HsvImcController", "lqr_controller": "HsvLqrController",
    "zero_dynamics_controller": "HsvZeroDynamicsController",
    "sensor": "HsvSensor",
}
#: initial links applied for the built-in FMUs when the scenario does not say otherwise:
#: (source component kind, output) -> (target component kind, parameter)
DEFAULT_INITIAL_LINKS = (
    (("plant", "trim_elevator_rad"), ("actuator", "init_elevator_rad")),
    (("plant", "trim_fuel_air_ratio"), ("actuator", "init_fuel_air_ratio")),
    (("cdm_plant", "trim_elevator_rad"), ("actuator", "init_elevator_rad")),
    (("cdm_plant", "trim_fuel_air_ratio"), ("actuator", "init_fuel_air_ratio")),
    # the IMC controller's trim offset (used when its parameter trim_offset is true)
    (("plant", "trim_elevator_rad"), ("imc_controller", "trim_elevator_rad")),
    (("plant", "trim_fuel_air_ratio"), ("imc_controller", "trim_fuel_air_ratio")),
    (("cdm_plant", "trim_elevator_rad"), ("imc_controller", "trim_elevator_rad")),
    (("cdm_plant", "trim_fuel_air_ratio"), ("imc_controller", "trim_fuel_air_ratio")),
)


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


def _fmu_paths(sc: Scenario, fmu_dir: Path | None) -> dict[str, Path]:
    need = {c.fmu for c in sc.components.values() if c.fmu in BUILTIN_MODEL_IDENTIFIERS}
    paths: dict[str, Path] = {}
    if need:
        from fmus.build import FMUS, build_fmu, default_fmu_dir
        dest = fmu_dir or default_fmu_dir()
        by_id = {s.model_identifier: s for s in FMUS}
        for kind in sorted(need):
            spec = by_id.get(BUILTIN_MODEL_IDENTIFIERS[kind])
            if spec is None:
                raise MasterError(f"fmu={kind!r}: the FMU {BUILTIN_MODEL_IDENTIFIERS[kind]} is not part of "
                                  f"this build (available: {sorted(by_id)})")
            paths[kind] = build_fmu(spec, dest).path
    return paths


def component_fmus(sc: Scenario, source: str, fmu_dir: Path | None = None) -> dict[str, tuple[Path, Any]]:
    """Each component's FMU file and model description (the built-in FMUs built if their
    sources changed; nothing is instantiated).

    Raises
    ------
    ScenarioError
        Naming each component whose FMU file does not exist or is not a readable FMU.
    """
    from fmpy import read_model_description
    paths = _fmu_paths(sc, fmu_dir)
    out, probs = {}, []
    for name, comp in sc.components.items():
        path = Path(paths.get(comp.fmu) or comp.fmu)
        if not path.is_file():
            probs.append(f"components.{name}.fmu={comp.fmu!r}: no such file")
            continue
        try:
            out[name] = (path, read_model_description(str(path), validate=True))
        except Exception as exc:  # a zip without a valid modelDescription.xml
            probs.append(f"components.{name}.fmu={comp.fmu!r}: not a readable FMU ({type(exc).__name__}: {exc})")
    if probs:
        raise ScenarioError(source, probs)
    return out


def check_scenario_fmus(sc: Scenario, source: str, fmu_dir: Path | None = None) -> dict[str, Path]:
    """:func:`component_fmus`, then the scenario checked against the model descriptions
    (:func:`~orchestration.scenario.check_against_fmus`); returns each component's FMU file."""
    fmus = component_fmus(sc, source, fmu_dir)
    check_against_fmus(sc, {n: variable_table(md) for n, (_, md) in fmus.items()}, source)
    return {n: p for n, (p, _) in fmus.items()}


def validate_scenario(path: str | Path, fmu_dir: Path | None = None, schema_only: bool = False):
    """Everything ``hsv-cosim validate`` checks, every problem at once: the schema and the
    cross-field rules (:func:`~orchestration.scenario.load_scenario`), the FMUs' model
    descriptions (unless ``schema_only``; the built-in FMUs are built if needed) and the plants'
    initial conditions (:func:`initial_condition_problems`).  Returns (Scenario, sha256).

    Raises
    ------
    ScenarioError
    """
    sc, digest = load_scenario(path)
    probs = []
    if not schema_only:
        try:
            check_scenario_fmus(sc, str(path), fmu_dir)
        except ScenarioError as exc:
            probs += exc.problems
    # a component whose parameters the FMU check refused is not trimmed as well (one mistake, one line)
    refused = {p.split(".", 2)[1] for p in probs if p.startswith("components.")}
    probs += [p for p in initial_condition_problems(sc) if p.split(".", 2)[1].split(" ")[0] not in refused]
    if probs:
        raise ScenarioError(str(path), probs)
    return sc, digest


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


def _instantiate(sc: Scenario, paths: dict[str, Path]) -> Master:
    instances = []
    try:
        for name in sc.components:
            instances.append(FmuInstance(name, str(paths[name])))
        m = sc.master
        options = MasterOptions(mode=m.mode, exchange=m.exchange, fixed_step_s=m.fixed_step_s,
                                step_control=StepControlParams(
                                    h_min_s=m.h_min_s, h_max_s=m.h_max_s, h_initial_s=m.h_initial_s,
                                    rtol=m.rtol, atol=m.atol, safety=m.safety, grow_max=m.grow_max,
                                    shrink_min=m.shrink_min),
                                monitored=tuple(m.monitored), tolerances=m.si_tolerances())
        conns = [Connection.parse(c.source, c.target) for c in sc.connections]
        return Master(instances, conns, options, start_time_s=sc.scenario.start_time_s)
    except BaseException:
        for i in instances:
            i.close()
        raise


def build_master(sc: Scenario, source: str, fmu_dir: Path | None = None) -> Master:
    """Check the scenario against the FMUs' model descriptions, instantiate them, make the master."""
    return _instantiate(sc, check_scenario_fmus(sc, source, fmu_dir))


def initialize(master: Master, sc: Scenario) -> None:
    """Parameters, then initialization in exchange order with the initial links applied."""
    kinds = {n: c.fmu for n, c in sc.components.items()}
    links = []
    for (sk, sv), (tk, tv) in DEFAULT_INITIAL_LINKS:
        for sn, skind in kinds.items():
            for tn, tkind in kinds.items():
                if skind == sk and tkind == tk and tv not in sc.components[tn].si_parameters():
                    links.append((sn, sv, tn, tv))
    start = {n: c.si_parameters() for n, c in sc.components.items()}
    for e in sorted(sc.events, key=lambda e: e.time_s):
        if e.time_s <= sc.scenario.start_time_s and e.action == "set":
            inst, var = e.variable.split(".", 1)
            start.setdefault(inst, {})[var] = e.si_value()
    master.initialize(start, stop_time_s=sc.scenario.stop_time_s, initial_links=links)


def _plant_support():
    """``fmus/hsv_fmu_support/plant.py``: the plant FMU's parameter record and start values."""
    from fmus.hsv_fmu_support import plant
    return plant


def initial_condition_problems(sc: Scenario) -> list[str]:
    """The problems of the plants' initial conditions that need no FMU: a truth-model plant
    (``fmu = "plant"``) with ``init_mode = 0`` starts on the trim at its ``init_mach``,
    ``init_altitude_m`` and ``init_flight_path_angle_rad`` (with its ``vehicle_parameters_json``,
    ``flexible`` and dispersion multipliers, as the plant FMU trims); a condition without a trim
    is reported with the binding limit and the highest trimmable altitude at that Mach
    (:func:`hsv_components.envelope.explain_untrimmable`).  Parameters of a wrong type are left
    to the check against the FMU (nothing is coerced here either)."""
    from hsv_components.operating_points.envelope import explain_untrimmable
    from hsv_components.physics.params import DISPERSION_MULTIPLIERS

    def number(v) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    probs = []
    for name, comp in sc.components.items():
        if comp.fmu != "plant":
            continue
        values = comp.si_parameters()
        plant = _plant_support()
        mode = values.get("init_mode", 0)
        reals = ["init_mach", "init_altitude_m", "init_flight_path_angle_rad"] + [
            n for n in DISPERSION_MULTIPLIERS if n in values]
        if (not isinstance(mode, int) or isinstance(mode, bool)
                or any(k in values and not number(values[k]) for k in reals)
                or not isinstance(values.get("flexible", True), bool)
                or not isinstance(values.get("vehicle_parameters_json", ""), str)):
            continue  # a parameter of the wrong type: check_against_fmus names it
        if mode != 0:
            continue
        mach = float(values.get("init_mach", plant.DEFAULT_INIT_MACH))
        h = float(values.get("init_altitude_m", plant.DEFAULT_INIT_ALTITUDE_M))
        gamma = float(values.get("init_flight_path_angle_rad", 0.0))
        multipliers = {n: float(values[n]) for n in DISPERSION_MULTIPLIERS if n in values}
        json_text = values.get("vehicle_parameters_json", "")
        try:
            params = plant.vehicle_parameters(json_text, values.get("flexible", True), multipliers)
        except ValueError as exc:  # what the plant FMU would refuse at initialization
            probs.append(f"components.{name}.parameters: {exc}")
            continue
        msg = explain_untrimmable(mach, h, gamma, params=params)  # None: it trims
        if msg is None:
            continue
        given = ", ".join(f"{k}={v!r}" for k, v in comp.parameters.items()
                          if k.startswith(("init_mach", "init_altitude", "init_flight_path_angle")))
        probs.append(f"components.{name}.parameters ({given or 'the default start'}; init_mode = 0 starts"
                     f" the plant on the trim): {msg}")
    return probs


def check_initial_conditions(sc: Scenario, source: str) -> None:
    """Raise :class:`ScenarioError` listing :func:`initial_condition_problems`, if any."""
    probs = initial_condition_problems(sc)
    if probs:
        raise ScenarioError(source, probs)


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
                 progress: bool = True) -> RunResult:
    """Run a scenario file end to end; see the module docstring.

    Before anything runs, the scenario is validated against the FMUs' model descriptions and
    the output folder is created and checked for writing.  ``metadata.json`` is written then
    (``completed`` false, no stop reason yet: what a run killed with ``kill -9`` leaves) and
    rewritten when the run ends, however it ends.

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
    paths = check_scenario_fmus(sc, str(path), fmu_dir)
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
                with setup_step("loading and initializing the FMUs (a first run compiles the model"
                                " kernels: about 10 s)", enabled=progress):
                    master = _instantiate(sc, paths)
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
                            meta["limits"] = _limits(writer.as_arrays(), sc)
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


def _limits(columns: dict, sc: Scenario) -> dict:
    """The limit-aware controllers' limit report (:mod:`orchestration.limits_report`)."""
    from orchestration.limits_report import limits_summary
    return limits_summary(columns, [n for n, c in sc.components.items() if c.fmu == "imc_controller"])


# ---------------------------------------------------------------------------------------
# the same scenario through the monolithic reference (hsv-cosim reference)
#: plant parameters the reference can follow (the rest of the plant is the default truth model)
_REFERENCE_PLANT_PARAMETERS = ("init_mode", "init_mach", "init_altitude_m", "init_flight_path_angle_rad",
                               "internal_step_max_s")
def _reference_controller_parameters() -> tuple[str, ...]:
    from hsv_components.control.limit_aware import CONTROLLER_PARAMETERS
    return tuple(CONTROLLER_PARAMETERS) + ("trim_offset",)


def reference_setup(sc: Scenario, source: str):
    """The scenario as a :class:`hsv_components.reference.ReferenceCase` and the controller.

    The reference is the truth model + the Table 2.1 actuators + the IMC controller as one ODE,
    started on the trim: it follows the plant's ``init_mach``/``init_altitude_m`` (trim,
    ``init_mode = 0``, level flight), the controller's gains, ``variant``,
    ``saturation_aware``, ``moment_cap_rad`` (``moment_cap_deg`` in the file) and ``trim_offset``, and the ``set``/``step`` events of the
    controller's ``mach_ref`` and ``gamma_ref_rad`` (before the first one: M_r = the trim Mach,
    gamma_r = 0; the controller FMU's own start value of ``mach_ref`` is 8.89, so a scenario
    that trims elsewhere should set ``mach_ref`` at 0 s, as the project's scenarios do).
    ``internal_step_max_s`` is the plant FMU's numerics and has no counterpart.  Anything else
    it cannot follow is refused.

    Returns
    -------
    (ReferenceCase, ImcController, names)
        ``names`` maps ``"plant"``, ``"actuator"``, ``"controller"`` to the instance names.

    Raises
    ------
    ScenarioError
        Listing every setting the reference cannot reproduce.
    """
    from hsv_components.control.imc import DEFAULT_GAINS, ImcController
    from hsv_components.analysis.reference import Command, ReferenceCase

    probs = []
    kinds: dict[str, list[str]] = {}
    for name, comp in sc.components.items():
        kinds.setdefault(comp.fmu, []).append(name)
    names = {}
    for role, kind in (("plant", "plant"), ("actuator", "actuator"), ("controller", "imc_controller")):
        found = kinds.get(kind, [])
        if len(found) != 1:
            probs.append(f"the reference needs exactly one component with fmu={kind!r}, found {found}")
        else:
            names[role] = found[0]
    others = sorted(n for n, c in sc.components.items() if c.fmu not in ("plant", "actuator", "imc_controller"))
    if others:
        probs.append(f"components {others} have no counterpart in the reference (truth model, actuators, IMC)")
    if sc.scenario.start_time_s != 0.0:
        probs.append(f"scenario.start_time_s={sc.scenario.start_time_s}: the reference starts at 0 s")
    if probs:
        raise ScenarioError(source, probs)
    plant_p = sc.components[names["plant"]].si_parameters()
    ctrl_p = sc.components[names["controller"]].si_parameters()
    act_p = sc.components[names["actuator"]].si_parameters()
    for k in sorted(set(plant_p) - set(_REFERENCE_PLANT_PARAMETERS)):
        probs.append(f"components.{names['plant']}.parameters.{k}: not followed by the reference")
    for k in sorted(set(ctrl_p) - set(_reference_controller_parameters())):
        probs.append(f"components.{names['controller']}.parameters.{k}: not followed by the reference")
    for k in sorted(act_p):
        probs.append(f"components.{names['actuator']}.parameters.{k}: the reference uses the Table 2.1 actuators")
    if int(plant_p.get("init_mode", 0)) != 0:
        probs.append(f"components.{names['plant']}.parameters.init_mode={plant_p['init_mode']}: the reference "
                     "starts on the trim (init_mode = 0)")
    if float(plant_p.get("init_flight_path_angle_rad", 0.0)) != 0.0:
        probs.append(f"components.{names['plant']}.parameters.init_flight_path_angle_rad="
                     f"{plant_p['init_flight_path_angle_rad']}: the reference trims in level flight")
    ctrl = names["controller"]
    mach0 = float(plant_p.get("init_mach", 8.89))
    # each command as a piecewise-linear function of time: (value, rate) from each breakpoint on
    # (set and step: a jump, rate 0; ramp: the rate to the target, then 0 from its end on)
    pieces: dict[str, list[tuple[float, float, float]]] = {"mach_ref": [(0.0, mach0, 0.0)],
                                                            "gamma_ref_rad": [(0.0, 0.0, 0.0)]}

    def value_at(var: str, t: float) -> float:
        t0, v0, r0 = [p for p in pieces[var] if p[0] <= t][-1]
        return v0 + r0 * (t - t0)

    for i, e in sorted(enumerate(sc.events), key=lambda ie: ie[1].time_s):
        inst, var = e.variable.split(".", 1)
        if inst != ctrl or var not in pieces:
            probs.append(f"events[{i}] on {e.variable!r}: the reference only follows {ctrl}.mach_ref and "
                         f"{ctrl}.gamma_ref_rad")
            continue
        now = value_at(var, e.time_s)
        lst = [p for p in pieces[var] if p[0] < e.time_s]
        if e.action == "ramp":
            rate = (e.si_value() - now) / e.duration_s
            lst += [(e.time_s, now, rate), (e.time_s + e.duration_s, e.si_value(), 0.0)]
        else:
            lst.append((e.time_s, e.si_value() if e.action == "set" else now + e.si_value(), 0.0))
        pieces[var] = lst
    if probs:
        raise ScenarioError(source, probs)

    def rate_at(var: str, t: float) -> float:
        return [p for p in pieces[var] if p[0] <= t][-1][2]

    breaks = sorted({p[0] for lst in pieces.values() for p in lst})
    commands = tuple(Command(t, value_at("mach_ref", t), value_at("gamma_ref_rad", t), rate_at("mach_ref", t),
                             rate_at("gamma_ref_rad", t)) for t in breaks)
    gains = tuple(float(ctrl_p.get(f"k{j}_1_s", DEFAULT_GAINS[j - 1])) for j in (1, 2, 3, 4))
    variant = "thesis" if int(ctrl_p.get("variant", 0)) == 1 else "exact"
    from hsv_components.control.limit_aware import CONTROLLER_PARAMETERS, build_controller
    settings = {k: v for k, v in ctrl_p.items() if k in CONTROLLER_PARAMETERS}
    limit_aware = bool(settings.get("limit_aware", CONTROLLER_PARAMETERS["limit_aware"]))
    if limit_aware and bool(ctrl_p.get("trim_offset", False)):
        raise ScenarioError(source, [f"components.{ctrl}.parameters.trim_offset=true applies to the thesis "
                                     "law only (limit_aware = false)"])
    try:
        controller = build_controller(settings)
    except ValueError as exc:
        raise ScenarioError(source, [f"components.{ctrl}.parameters: {exc}"]) from None
    case = ReferenceCase(sc.scenario.name, mach0=mach0,
                         altitude0_m=float(plant_p.get("init_altitude_m", ReferenceCase.altitude0_m)),
                         commands=commands, stop_time_s=sc.scenario.stop_time_s,
                         output_interval_s=sc.outputs.interval_s, gains=gains, variant=variant,
                         limit_aware=limit_aware)
    if bool(ctrl_p.get("trim_offset", False)):
        from hsv_components.analysis.reference import with_trim_offset
        controller = with_trim_offset(case, controller)
    return case, controller, names


def reference_columns(res, names: dict[str, str]) -> dict[str, Any]:
    """The reference's time histories under the co-simulation's column names."""
    from hsv_components.state import N_STATES, STATE_NAMES
    p, a, c = names["plant"], names["actuator"], names["controller"]
    cols: dict[str, Any] = {f"{p}.{n}": res.z[:, i] for i, n in enumerate(STATE_NAMES)}
    cols.update({f"{p}.mach": res.mach, f"{p}.flight_path_angle_rad": res.gamma_rad,
                 f"{a}.elevator_rad": res.z[:, N_STATES], f"{a}.fuel_air_ratio": res.z[:, N_STATES + 1],
                 f"{c}.elevator_cmd_rad": res.elevator_cmd_rad, f"{c}.fuel_air_ratio_cmd": res.fuel_air_ratio_cmd,
                 f"{c}.alpha_ref_rad": res.alpha_ref_rad, f"{c}.q_ref_rad_s": res.q_ref_rad_s,
                 f"{c}.flags": res.flags, f"{c}.mach_ref": res.mach_ref, f"{c}.gamma_ref_rad": res.gamma_ref})
    cols.update({f"{c}.{k}": v for k, v in res.extra.get("controller", {}).items()})
    return cols


def run_reference(path: str | Path, out_dir: str | Path, method: str = "dopri54") -> RunResult:
    """The scenario's commands through the monolithic reference
    (:func:`hsv_components.reference.simulate`, see :func:`reference_setup`; ``method``: the
    plants' ``"dopri54"`` (the default) or ``"tsit54"``, or a scipy method such as ``"DOP853"``), written in the
    result format of a run (CSV/.npz with the same column names, metadata.json), so that
    ``hsv-cosim compare`` and ``hsv-cosim plot`` work on it.  Columns of the scenario's
    output selection the reference has no counterpart for are listed in the metadata.

    The output folder is checked before the reference runs; the metadata is written when it
    starts and when it ends.  The reference returns its rows only when it ends (a model error
    ends it with the rows computed before; a Ctrl-C keeps nothing of it: ``interrupted``, with
    the reason in the metadata); any other exception is recorded and raised."""
    from hsv_components.analysis.reference import simulate
    sc, digest = load_scenario(path)
    case, controller, names = reference_setup(sc, str(path))
    out = prepare_output_dir(out_dir)
    remove_stale_results(out, sc.outputs.file)
    t_wall = time.perf_counter()
    meta: dict[str, Any] = {
        "scenario": {"name": sc.scenario.name, "file": str(path), "sha256": digest,
                     "content": Path(path).read_text()},
        "stop_reason": NO_STOP_REASON_YET, "completed": False, "interrupted": False,
        "start_time_s": sc.scenario.start_time_s, "stop_time_s": sc.scenario.stop_time_s,
        "end_time_s": sc.scenario.start_time_s, "results_base": sc.outputs.file,
        "started_at": datetime.now().isoformat(timespec="seconds"), "host": socket.gethostname(), "pid": os.getpid(),
    }
    try:
        write_metadata(out, meta)
    except ResultsWriteError as exc:
        raise OutputFolderError(f"output folder {str(out)!r}: cannot write metadata.json ({exc.strerror})") from None
    try:
        res = simulate(case, method=method, controller=controller)
    except KeyboardInterrupt:
        reason = "interrupted by the user (Ctrl-C) while the reference integrated (it keeps its rows only at its end)"
        meta.update(stop_reason=reason, interrupted=True, wall_time_s=time.perf_counter() - t_wall)
        write_metadata(out, meta)
        return RunResult(out, False, reason, {}, meta, interrupted=True)
    except Exception as exc:
        meta.update(stop_reason=f"the reference failed: {type(exc).__name__}: {exc}",
                    wall_time_s=time.perf_counter() - t_wall,
                    error={"type": type(exc).__name__, "message": str(exc), "traceback": traceback.format_exc(limit=20)})
        write_metadata(out, meta)
        raise
    cols = reference_columns(res, names)
    wanted = list(sc.outputs.variables) or list(cols)
    missing = [c for c in wanted if c not in cols]
    keep = [c for c in wanted if c in cols]
    writer = ResultWriter(out, sc.outputs.file, keep, sc.outputs.formats)
    data = [cols[c] for c in keep]
    for i, t in enumerate(res.t):
        writer.record(float(t), [float(d[i]) for d in data])
    meta.update({
        "reference": {"method": res.method, "rtol": case.rtol, "atol_scale": case.atol_scale,
                      "rhs_evaluations": res.rhs_evaluations, "wall_time_s": res.wall_time_s,
                      "gains": list(case.gains), "variant": case.variant,
                      "commands": [[c.time_s, c.mach, c.gamma_rad] for c in case.commands],
                      "actuator_travel_excess": res.extra.get("actuator_travel_excess")},
        "columns_not_available": missing,
        "stop_reason": res.stop_reason, "completed": res.completed,
        "end_time_s": float(res.t[-1]) if res.t.size else 0.0,
        "wall_time_s": time.perf_counter() - t_wall,
    })
    meta["limits"] = _limits(writer.as_arrays(), sc)
    meta["interrupted"] = res.stop_reason.startswith("interrupted by the user")
    problems = []
    try:
        writer.close(meta)
    except ResultsWriteError as exc:
        problems = writer.problems + ([f"metadata.json: {exc.strerror}"] if exc.path.name == "metadata.json" else [])
    interrupted = meta["interrupted"]  # (a reference that keeps its rows when interrupted says so)
    return RunResult(out, res.completed, res.stop_reason, {}, meta, interrupted=interrupted, problems=problems)
