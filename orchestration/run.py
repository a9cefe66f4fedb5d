"""Composition root of a co-simulation run: scenario -> FMUs -> master -> results.

The only place that knows the scenario, the FMUs, the master and the result writer at once
(STYLE G9).  :func:`run_scenario` validates the scenario (schema, then against the FMUs'
model descriptions), builds the built-in FMUs if needed (cached by a hash of their sources),
instantiates them, initializes the loop (initial links: the plant's trim inputs become the
actuators' initial positions), applies the scenario's events at their exact times, writes the
results while the run goes and the metadata when it ends -- however it ends.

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

import json
import math
import platform
import sys
import time
from dataclasses import dataclass
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

from .master import Connection, FmuInstance, Master, MasterError, MasterOptions, RunStopped
from .progress import ProgressBar
from .results import ResultWriter
from .scenario import Event, Scenario, ScenarioError, check_against_fmus, load_scenario
from .step_control import StepControlParams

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


def _fmu_paths(sc: Scenario, fmu_dir: Path | None) -> dict[str, Path]:
    need = {c.fmu for c in sc.components.values() if c.fmu in BUILTIN_MODEL_IDENTIFIERS}
    paths: dict[str, Path] = {}
    if need:
        root = Path(__file__).resolve().parents[1]
        if str(root / "fmus") not in sys.path:
            sys.path.insert(0, str(root / "fmus"))
        # fmus/build.py by path, as `hsv-cosim build-fmus` loads it (a console script does not
        # have the project root on sys.path, so `import fmus.build` fails there)
        build = sys.modules.get("hsv_fmus_build")
        if build is None:
            import importlib.util
            spec = importlib.util.spec_from_file_location("hsv_fmus_build", root / "fmus" / "build.py")
            build = importlib.util.module_from_spec(spec)
            sys.modules[spec.name] = build
            spec.loader.exec_module(build)
        DEFAULT_DEST, FMUS, build_fmu = build.DEFAULT_DEST, build.FMUS, build.build_fmu
        dest = fmu_dir or DEFAULT_DEST
        by_id = {s.model_identifier: s for s in FMUS}
        for kind in sorted(need):
            spec = by_id.get(BUILTIN_MODEL_IDENTIFIERS[kind])
            if spec is None:
                raise MasterError(f"fmu={kind!r}: the FMU {BUILTIN_MODEL_IDENTIFIERS[kind]} is not part of "
                                  f"this build (available: {sorted(by_id)})")
            paths[kind] = build_fmu(spec, dest).path
    return paths


def _variables_table(inst: FmuInstance) -> dict[str, tuple[str, str]]:
    return {v.name: (v.causality, v.type) for v in inst.md.modelVariables}


class _Events:
    """The scenario's events as input changes at exact times (set, step, ramp)."""

    def __init__(self, events: list[Event], master: Master):
        self.master = master
        self.pending = sorted(events, key=lambda e: e.time_s)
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


def build_master(sc: Scenario, source: str, fmu_dir: Path | None = None) -> Master:
    """Instantiate the scenario's FMUs, check the scenario against them, make the master."""
    paths = _fmu_paths(sc, fmu_dir)
    instances = []
    try:
        for name, comp in sc.components.items():
            path = paths.get(comp.fmu) or Path(comp.fmu)
            if not Path(path).exists():
                raise ScenarioError(source, [f"components.{name}.fmu={comp.fmu!r}: no such file"])
            instances.append(FmuInstance(name, str(path)))
        check_against_fmus(sc, {i.name: _variables_table(i) for i in instances}, source)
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
    root = Path(__file__).resolve().parents[1]
    if str(root / "fmus") not in sys.path:
        sys.path.insert(0, str(root / "fmus"))
    from hsv_fmu_support import plant
    return plant


def initial_condition_problems(sc: Scenario) -> list[str]:
    """The problems of the plants' initial conditions that need no FMU: a truth-model plant
    (``fmu = "plant"``) with ``init_mode = 0`` starts on the trim at its ``init_mach``,
    ``init_altitude_m`` and ``init_flight_path_angle_rad`` (with its ``vehicle_parameters_json``,
    ``flexible`` and dispersion multipliers, as the plant FMU trims); a condition without a trim
    is reported with the binding limit and the highest trimmable altitude at that Mach
    (:func:`hsv_components.envelope.explain_untrimmable`).  Parameters of a wrong type are left
    to the check against the FMU."""
    from hsv_components.envelope import explain_untrimmable
    from hsv_components.params import DISPERSION_MULTIPLIERS
    probs = []
    for name, comp in sc.components.items():
        if comp.fmu != "plant":
            continue
        values = comp.si_parameters()
        plant = _plant_support()
        try:
            if int(values.get("init_mode", 0)) != 0:
                continue
            mach = float(values.get("init_mach", plant.DEFAULT_INIT_MACH))
            h = float(values.get("init_altitude_m", plant.DEFAULT_INIT_ALTITUDE_M))
            gamma = float(values.get("init_flight_path_angle_rad", 0.0))
            multipliers = {n: float(values[n]) for n in DISPERSION_MULTIPLIERS if n in values}
            json_text = values.get("vehicle_parameters_json", "")
            if not isinstance(json_text, str):
                continue
        except (TypeError, ValueError):
            continue  # a parameter of the wrong type: check_against_fmus names it
        try:
            params = plant.vehicle_parameters(json_text, bool(values.get("flexible", True)), multipliers)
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


def run_scenario(path: str | Path, out_dir: str | Path, fmu_dir: Path | None = None,
                 progress: bool = True) -> RunResult:
    """Run a scenario file end to end; see the module docstring.

    A plant start without a trim stops the run at initialization (``RunStopped``, recorded in
    the metadata; a campaign counts such a case as failed).  ``hsv-cosim run`` checks it before
    (:func:`check_initial_conditions`) and refuses the scenario with the reason."""
    sc, digest = load_scenario(path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_wall = time.perf_counter()
    master = build_master(sc, str(path), fmu_dir)
    stop_reason, completed = "not started", False
    writer = None
    try:
        try:
            initialize(master, sc)
        except RunStopped as exc:
            stop_reason = f"initialization failed: {exc.reason}"
            raise
        except BaseException as exc:
            stop_reason = f"initialization failed: {type(exc).__name__}: {exc}"
            raise
        cols = sc.outputs.variables or [f"{n}.{v.name}" for n, i in master.instances.items()
                                        for v in i.md.modelVariables
                                        if v.causality == "output" and v.type in ("Real", "Integer", "Boolean")]
        read_row = master.reader(cols)  # one FMI call per FMU and type for a result row
        writer = ResultWriter(out, sc.outputs.file, cols, sc.outputs.formats)
        t0, t1 = sc.scenario.start_time_s, sc.scenario.stop_time_s
        n_out = int(math.floor((t1 - t0) / sc.outputs.interval_s + 1e-9))
        out_times = [t0 + k * sc.outputs.interval_s for k in range(1, n_out + 1)]
        events = _Events(list(sc.events), master)
        events.apply(t0)

        def sample(t_s: float) -> None:
            writer.record(t_s, read_row())

        sample(t0)
        next_out = [0]
        bar = ProgressBar(t1, start=t0, unit="s", enabled=progress)

        def on_step(t_s: float, h_s: float, accepted: bool) -> None:
            k = next_out[0]
            while k < len(out_times) and out_times[k] <= t_s + 1e-9:
                sample(out_times[k])
                k += 1
            next_out[0] = k
            if bar.due():
                el = time.perf_counter() - t_wall
                bar.update(t_s, f"{(t_s - t0) / max(el, 1e-9):6.1f}x real time  h {h_s:.3g} s  "
                                f"{master.stats.accepted_steps} steps ({master.stats.rejected_steps} rejected)")

        stop_reason, completed = "stop time reached", True
        try:
            master.run(t1, stops_s=out_times, on_step=on_step, before_step=events.apply,
                       events_s=events.stop_times())
        except RunStopped as exc:
            stop_reason, completed = exc.reason, False
        except KeyboardInterrupt:
            stop_reason, completed = f"interrupted by the user (Ctrl-C) at t={master.time_s():.6g} s", False
        if progress:
            bar.update(master.time_s(), f"{master.stats.accepted_steps} steps", force=True)
            bar.close()
    finally:
        meta = {
            "scenario": {"name": sc.scenario.name, "file": str(path), "sha256": digest,
                         "content": Path(path).read_text()},
            "versions": _versions(master.instances),
            "master": {"mode": sc.master.mode, "exchange": sc.master.exchange,
                       "order": master.order, "monitored": master.monitored_names},
            "statistics": master.stats.to_dict(),
            "stop_reason": stop_reason, "completed": completed,
            "end_time_s": master.time_s(),
            "wall_time_s": time.perf_counter() - t_wall,
            "results_base": sc.outputs.file,
        }
        if writer is not None:
            meta["limits"] = _limits(writer.as_arrays(), sc)
            writer.close(meta)
        else:
            (out / "metadata.json").write_text(json.dumps(meta, indent=2, default=str))
        master.terminate()
    return RunResult(out, completed, stop_reason, master.stats.to_dict(), meta)


def _limits(columns: dict, sc: Scenario) -> dict:
    """The limit-aware controllers' limit report (:mod:`orchestration.limits_report`)."""
    from orchestration.limits_report import limits_summary
    return limits_summary(columns, [n for n, c in sc.components.items() if c.fmu == "imc_controller"])


# ---------------------------------------------------------------------------------------
# the same scenario through the monolithic reference (hsv-cosim reference)
#: plant parameters the reference can follow (the rest of the plant is the default truth model)
_REFERENCE_PLANT_PARAMETERS = ("init_mode", "init_mach", "init_altitude_m", "init_flight_path_angle_rad",
                               "internal_step_max_s")
#: (the scenario's unit rule turns a ``moment_cap_deg`` key into ``moment_cap_rad``; both are taken)
def _reference_controller_parameters() -> tuple[str, ...]:
    from hsv_components.controller.limit_aware import CONTROLLER_PARAMETERS
    return tuple(CONTROLLER_PARAMETERS) + ("moment_cap_rad", "trim_offset")


def reference_setup(sc: Scenario, source: str):
    """The scenario as a :class:`hsv_components.reference.ReferenceCase` and the controller.

    The reference is the truth model + the Table 2.1 actuators + the IMC controller as one ODE,
    started on the trim: it follows the plant's ``init_mach``/``init_altitude_m`` (trim,
    ``init_mode = 0``, level flight), the controller's gains, ``variant``,
    ``saturation_aware``, ``moment_cap_deg`` and ``trim_offset``, and the ``set``/``step`` events of the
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
    from hsv_components.controller.imc import DEFAULT_GAINS, ImcController
    from hsv_components.reference import Command, ReferenceCase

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
    values = {"mach_ref": mach0, "gamma_ref_rad": 0.0}
    times: dict[float, dict[str, float]] = {}
    for i, e in sorted(enumerate(sc.events), key=lambda ie: ie[1].time_s):
        inst, var = e.variable.split(".", 1)
        if inst != ctrl or var not in values:
            probs.append(f"events[{i}] on {e.variable!r}: the reference only follows {ctrl}.mach_ref and "
                         f"{ctrl}.gamma_ref_rad")
            continue
        if e.action == "ramp":
            probs.append(f"events[{i}]: action='ramp' is not followed by the reference (only set and step)")
            continue
        values[var] = e.si_value() if e.action == "set" else values[var] + e.si_value()
        times[e.time_s] = dict(values)
    if probs:
        raise ScenarioError(source, probs)
    commands = tuple(Command(t, v["mach_ref"], v["gamma_ref_rad"]) for t, v in sorted(times.items()))
    gains = tuple(float(ctrl_p.get(f"k{j}_1_s", DEFAULT_GAINS[j - 1])) for j in (1, 2, 3, 4))
    variant = "thesis" if int(ctrl_p.get("variant", 0)) == 1 else "exact"
    from hsv_components.controller.limit_aware import CONTROLLER_PARAMETERS, build_controller
    from hsv_components.units import DEG
    settings = {k: v for k, v in ctrl_p.items() if k in CONTROLLER_PARAMETERS}
    if "moment_cap_rad" in ctrl_p:
        settings["moment_cap_deg"] = float(ctrl_p["moment_cap_rad"]) / DEG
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
        from hsv_components.reference import with_trim_offset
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


def run_reference(path: str | Path, out_dir: str | Path, method: str = "DOP853") -> RunResult:
    """The scenario's commands through the monolithic reference
    (:func:`hsv_components.reference.simulate`, see :func:`reference_setup`), written in the
    result format of a run (CSV/.npz with the same column names, metadata.json), so that
    ``hsv-cosim compare`` and ``hsv-cosim plot`` work on it.  Columns of the scenario's
    output selection the reference has no counterpart for are listed in the metadata."""
    from hsv_components.reference import simulate
    sc, digest = load_scenario(path)
    case, controller, names = reference_setup(sc, str(path))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_wall = time.perf_counter()
    res = simulate(case, method=method, controller=controller)
    cols = reference_columns(res, names)
    wanted = list(sc.outputs.variables) or list(cols)
    missing = [c for c in wanted if c not in cols]
    keep = [c for c in wanted if c in cols]
    writer = ResultWriter(out, sc.outputs.file, keep, sc.outputs.formats)
    data = [cols[c] for c in keep]
    for i, t in enumerate(res.t):
        writer.record(float(t), [float(d[i]) for d in data])
    meta = {
        "scenario": {"name": sc.scenario.name, "file": str(path), "sha256": digest,
                     "content": Path(path).read_text()},
        "reference": {"method": res.method, "rtol": case.rtol, "atol_scale": case.atol_scale,
                      "rhs_evaluations": res.rhs_evaluations, "wall_time_s": res.wall_time_s,
                      "gains": list(case.gains), "variant": case.variant,
                      "commands": [[c.time_s, c.mach, c.gamma_rad] for c in case.commands],
                      "actuator_travel_excess": res.extra.get("actuator_travel_excess")},
        "columns_not_available": missing,
        "stop_reason": res.stop_reason, "completed": res.completed,
        "end_time_s": float(res.t[-1]) if res.t.size else 0.0,
        "wall_time_s": time.perf_counter() - t_wall,
        "results_base": sc.outputs.file,
    }
    meta["limits"] = _limits(writer.as_arrays(), sc)
    writer.close(meta)
    return RunResult(out, res.completed, res.stop_reason, {}, meta)
