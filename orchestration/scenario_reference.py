"""A scenario's commands through the monolithic reference, in the run result format
(``hsv-cosim reference``).

:func:`reference_setup` turns a scenario into a :class:`hsv_components.analysis.reference.ReferenceCase`
and the controller (refusing what the reference cannot follow); :func:`run_reference` integrates
it and writes the result files of a run (CSV/.npz with the co-simulation's column names,
metadata.json), so that ``hsv-cosim compare`` and ``hsv-cosim plot`` work on it.  The
co-simulation of a scenario is :mod:`orchestration.run`; the thesis's own reference study
(``hsv-cosim reference-thesis``) is :mod:`orchestration.reference_run`.
"""
from __future__ import annotations

import os
import socket
import time
import traceback
from datetime import datetime
from pathlib import Path
from typing import Any

from hsv_components.control.imc import DEFAULT_GAINS
from hsv_components.control.limit_aware import CONTROLLER_PARAMETERS, build_controller
from hsv_components.analysis.reference import Command, ReferenceCase, simulate, with_trim_offset
from hsv_components.state import N_STATES, STATE_NAMES

from .limits_report import scenario_limits
from .results import NO_STOP_REASON_YET, OutputFolderError, ResultsWriteError, ResultWriter, prepare_output_dir, \
    remove_stale_results, write_metadata
from .run import RunResult
from .scenario import Scenario, ScenarioError, load_scenario

#: plant parameters the reference can follow (the rest of the plant is the default truth model)
_REFERENCE_PLANT_PARAMETERS = ("init_mode", "init_mach", "init_altitude_m", "init_flight_path_angle_rad",
                               "internal_step_max_s")
def _reference_controller_parameters() -> tuple[str, ...]:
    return tuple(CONTROLLER_PARAMETERS) + ("trim_offset",)


def reference_setup(sc: Scenario, source: str):
    """The scenario as a :class:`hsv_components.analysis.reference.ReferenceCase` and the controller.

    The reference is the truth model + the Table 2.1 actuators + the IMC controller as one ODE,
    started on the trim: it follows the plant's ``init_mach``/``init_altitude_m`` (trim,
    ``init_mode = 0``, level flight), the controller's gains, ``variant``,
    ``saturation_aware``, ``moment_cap_rad`` (``moment_cap_deg`` in the file) and ``trim_offset``, and the ``set``/``step`` events of the
    controller's ``mach_ref`` and ``gamma_ref_rad`` (before the first one: M_r = the trim Mach,
    gamma_r = 0; the controller FMU's own start value of ``mach_ref`` is 8.89, so a scenario
    that trims elsewhere should set ``mach_ref`` at 0 s, as the project's scenarios do).
    ``internal_step_max_s`` is the plant FMU's numerics and has no counterpart.  Anything else
    it cannot follow is refused.

    Parameters
    ----------
    sc : Scenario
        The validated scenario.
    source : str
        The scenario's file name (in the messages).

    Returns
    -------
    (ReferenceCase, ImcController, names)
        ``names`` maps ``"plant"``, ``"actuator"``, ``"controller"`` to the instance names.

    Raises
    ------
    ScenarioError
        Listing every setting the reference cannot reproduce.
    """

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
        controller = with_trim_offset(case, controller)
    return case, controller, names


def reference_columns(res, names: dict[str, str]) -> dict[str, Any]:
    """The reference's time histories under the co-simulation's column names.

    Parameters
    ----------
    res : hsv_components.analysis.reference.ReferenceResult
        What :func:`hsv_components.analysis.reference.simulate` returned.
    names : dict
        ``"plant"``, ``"actuator"``, ``"controller"`` -> instance names (:func:`reference_setup`).

    Returns
    -------
    dict
        ``instance.variable`` -> array over the reference's output times.
    """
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
    (:func:`hsv_components.analysis.reference.simulate`, see :func:`reference_setup`; ``method``: the
    plants' ``"dopri54"`` (the default) or ``"tsit54"``, or a scipy method such as ``"DOP853"``), written in the
    result format of a run (CSV/.npz with the same column names, metadata.json), so that
    ``hsv-cosim compare`` and ``hsv-cosim plot`` work on it.  Columns of the scenario's
    output selection the reference has no counterpart for are listed in the metadata.

    The output folder is checked before the reference runs; the metadata is written when it
    starts and when it ends.  The reference returns its rows only when it ends (a model error
    ends it with the rows computed before; a Ctrl-C keeps nothing of it: ``interrupted``, with
    the reason in the metadata); any other exception is recorded and raised.

    Parameters
    ----------
    path : str or pathlib.Path
        The scenario file.
    out_dir : str or pathlib.Path
        The output folder (created if needed).
    method : str, optional
        The integrator.

    Returns
    -------
    RunResult
        The folder, whether it completed, the stop reason, the statistics and the metadata.

    Raises
    ------
    ScenarioError
        For the scenario's problems or a setting the reference cannot reproduce.
    OutputFolderError
        If the output folder cannot be written.
    Exception
        An error of the reference's integration, recorded in the metadata first.
    """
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
    meta["limits"] = scenario_limits(writer.as_arrays(), sc)
    meta["interrupted"] = res.stop_reason.startswith("interrupted by the user")
    problems = []
    try:
        writer.close(meta)
    except ResultsWriteError as exc:
        problems = writer.problems + ([f"metadata.json: {exc.strerror}"] if exc.path.name == "metadata.json" else [])
    interrupted = meta["interrupted"]  # (a reference that keeps its rows when interrupted says so)
    return RunResult(out, res.completed, res.stop_reason, {}, meta, interrupted=interrupted, problems=problems)
