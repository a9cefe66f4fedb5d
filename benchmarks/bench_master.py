"""The co-simulation master on the thesis's Mach-tracking scenario, against the monolithic reference
(issue 13's targets), all in one run of this script.

1. The reference: :func:`hsv_components.analysis.reference.simulate` of
   :func:`~hsv_components.analysis.reference.thesis_mach_tracking` at its tight default tolerance.
2. Side by side, ``scenarios/thesis_mach_tracking.toml`` run
   * **as shipped** (mode ``variable_embedded``: one pass with rollback, the plant's own
     coupling-error estimate; the plant on its default error-controlled integrator);
   * **richardson**: the same with mode ``variable`` (Richardson step doubling with rollback,
     the default mode before ``variable_embedded``: the issue's "today's default mode");
   * **baseline**: as shipped with the plant on the fixed-substep RK4 it used before
     (``integrator = 0``: the issue's "today's plant integrator");
   * ``variable_no_rollback`` (the coupling-defect mode);
   * **fixed** steps, coarse to fine (``--fixed-steps``), until one meets the targets: the
     fastest fixed step that meets them.
   For each: steps, max |dM|, |dgamma| [deg], |dalpha| [deg] against the reference on the
   co-simulation's output grid (targets 1e-3, 0.01 deg, 0.02 deg), loop wall time and
   real-time factor, the time per FMU (doStep, state save/restore, get/set), the master's own
   time, and the plant's derivative evaluations per simulated second (its
   ``derivative_evaluations`` output, the accepted path; the variable mode integrates the second
   half of every step once more in its full step).
3. The targets: the shipped run at >= 300x real time (loop); its loop >= 2.5x faster than the
   fastest fixed step that meets the targets; the speed-up against the baseline.  The machine
   is shared: the compared runs (shipped, richardson, baseline, the fastest fixed step) are
   timed ``--rounds`` times (default 3), interleaved, and the targets use each one's median
   loop time.
4. The physical limit: the monolithic reference (one ODE) at looser tolerances, the cheapest
   that is as accurate as the shipped co-simulation (all three deviations at most its ones):
   its right-hand-side evaluations per simulated second (each one truth-model derivative and
   one controller call) against what the co-simulation spends.
5. A rerun of the shipped scenario: bit-identical results (every column, every row).

The scenario is 2200 s of flight; ``--stop-time S`` runs the first S seconds instead (the
reference is then cut to the same prefix; commands after S are dropped from the scenario).

``--trim-study`` runs, instead, the study of the trim-hold transient (issue: "the controller's
first commands and the actuator states agree with the plant's trim"): the transient of
``scenarios/trim_hold.toml`` measured on the co-simulation, and, on the monolithic reference
(no FMU change needed for a study), the IMC law at the truth-model trim against the trim inputs
and three candidate fixes -- a constant output offset u_trim - law(x_trim), the same offset as a
shift of the law's input coordinates (commands + d, measured phi - d_phi, the law's limits - d,
d solved at the trim by fixed-point iteration) and a washout of the offset (tau 20 s) -- on the
trim hold and on the thesis's Mach tracking (settling, end-of-phase errors, limit occupancy).

The figures are in the project's notes and in README.md ("Co-simulation"); the machine is a
shared 2-core VM, so only ratios measured in one run of this script are compared.  A default
run takes about 6 minutes.

Run: ``python benchmarks/bench_master.py [--stop-time 200] [--fixed-steps 0.05,0.04,0.03,0.02,0.01]
[--json OUT.json]`` or ``python benchmarks/bench_master.py --trim-study``.  Progress goes to
stderr, the summary to stdout.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hsv_components.analysis import reference as ref# noqa: E402
from hsv_components.state import StateIndex  # noqa: E402
from hsv_components.units import DEG  # noqa: E402
from orchestration.scenario_toml import document_to_toml  # noqa: E402
from orchestration.results import load_results  # noqa: E402
from orchestration.run import run_scenario  # noqa: E402

SCENARIO = ROOT / "scenarios" / "thesis_mach_tracking.toml"
TARGETS = {"max_abs_mach": 1e-3, "max_abs_gamma_deg": 0.01, "max_abs_alpha_deg": 0.02}
DEFAULT_FIXED_STEPS = (0.05, 0.04, 0.03, 0.025, 0.02, 0.01, 0.005)
#: the issue's targets for the shipped run: real-time factor of the loop, and its speed-up over
#: the fastest fixed step that meets TARGETS
REAL_TIME_TARGET = 300.0
FIXED_RATIO_TARGET = 2.5
#: tolerances of the monolithic integrators tried for the physical limit, loose to tight
LIMIT_RTOLS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6)
LIMIT_METHODS = ("dopri54", "RK45", "DOP853")


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------------------
# scenario variants (a minimal TOML writer for the scenario's own shapes)
def scenario_variant(folder: Path, name: str, stop_time_s: float | None, plant: dict | None = None,
                     **master) -> Path:
    """``thesis_mach_tracking.toml`` with another stop time (events after it dropped), other
    ``[master]`` settings and plant parameters, and the plant's ``derivative_evaluations``
    recorded, written to ``folder/name.toml``."""
    data = tomllib.loads(SCENARIO.read_text())
    if stop_time_s is not None:
        data["scenario"]["stop_time_s"] = float(stop_time_s)
        data["events"] = [e for e in data.get("events", []) if e["time_s"] <= stop_time_s]
    data["master"].update(master)
    data["components"]["plant"].setdefault("parameters", {}).update(plant or {})
    data["outputs"]["variables"].append("plant.derivative_evaluations")
    path = folder / f"{name}.toml"
    path.write_text(document_to_toml(data, f"bench_master.py variant {name!r} of {SCENARIO.name}"))
    return path


# ---------------------------------------------------------------------------------------
def deviations(run_dir: Path, reference: ref.ReferenceResult) -> dict:
    """Largest |dM|, |dgamma| [deg], |dalpha| [deg] of a run against the reference, on the run's
    output times (the reference interpolated: its grid contains the run's)."""
    data, _ = load_results(run_dir)
    t = data["time_s"]
    rt = reference.t
    sel = t <= rt[-1] + 1e-9
    t = t[sel]
    return {
        "samples": int(t.size),
        "max_abs_mach": float(np.max(np.abs(data["plant.mach"][sel] - np.interp(t, rt, reference.mach)))),
        "max_abs_gamma_deg": float(np.max(np.abs(data["plant.flight_path_angle_rad"][sel]
                                                 - np.interp(t, rt, reference.gamma_rad))) / DEG),
        "max_abs_alpha_deg": float(np.max(np.abs(data["plant.alpha_rad"][sel]
                                                 - np.interp(t, rt, reference.z[:, StateIndex.ALPHA]))) / DEG),
    }


def one_run(scenario: Path, out_dir: Path, fmu_dir: Path, reference) -> dict:
    t0 = time.perf_counter()
    res = run_scenario(scenario, out_dir, fmu_dir=fmu_dir, progress=True)
    total = time.perf_counter() - t0
    st = res.statistics
    sim_s = res.metadata["end_time_s"]
    rec = {
        "completed": res.completed, "stop_reason": res.stop_reason, "simulated_s": sim_s,
        "accepted_steps": st["accepted_steps"], "rejected_steps": st["rejected_steps"],
        "discards": st["discards"], "smallest_step_s": st["smallest_step_s"],
        "largest_step_s": st["largest_step_s"],
        "loop_wall_s": st["wall_time_s"], "total_wall_s": total,
        "real_time_factor_loop": sim_s / st["wall_time_s"] if st["wall_time_s"] else None,
        "real_time_factor_total": sim_s / total,
        "master_time_s": st["master_time_s"], "master_time_fraction": st["master_time_fraction"],
        "callback_time_s": st["callback_time_s"],
        "time_in_fmus_s": st["time_in_fmus_s"], "fmu_times_s": st["fmu_times_s"],
        "do_steps": st["do_steps"], "fmi_calls": st["fmi_calls"],
    }
    rec.update(deviations(out_dir, reference))
    data, _ = load_results(out_dir)
    evals = float(data["plant.derivative_evaluations"][-1])
    rec["plant_derivative_evaluations"] = evals
    rec["plant_evaluations_per_simulated_s"] = evals / sim_s if sim_s else None
    return rec


def _summary(label: str, r: dict) -> str:
    return (f"{label}: {r['accepted_steps']} accepted + {r['rejected_steps']} rejected steps, "
            f"h in [{r['smallest_step_s']:.3g}, {r['largest_step_s']:.3g}] s; |dM| {r['max_abs_mach']:.2e}, "
            f"|dgamma| {r['max_abs_gamma_deg']:.2e} deg, |dalpha| {r['max_abs_alpha_deg']:.2e} deg; "
            f"loop {r['loop_wall_s']:.1f} s ({r['real_time_factor_loop']:.1f}x real time), whole run "
            f"{r['total_wall_s']:.1f} s ({r['real_time_factor_total']:.1f}x); master's own time "
            f"{100 * r['master_time_fraction']:.1f} % of the loop; plant "
            f"{r['plant_evaluations_per_simulated_s']:.0f} derivative evaluations per simulated s"
            + ("" if r["completed"] else f"; STOPPED: {r['stop_reason']}"))


def same_results(dir_a: Path, dir_b: Path) -> bool:
    a, _ = load_results(dir_a)
    b, _ = load_results(dir_b)
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def _build_fmus(fmu_dir: Path) -> None:
    from fmus.build import build_all
    build_all(fmu_dir)


# ---------------------------------------------------------------------------------------
# the trim-hold transient and candidate trim offsets (--trim-study)
class _Clock:
    """The time of the reference's current right-hand-side evaluation (for the washout)."""

    t_s = 0.0


def _clocked_reference():
    """``ref.ClosedLoop.control`` recording its time in :class:`_Clock` (installed once)."""
    if getattr(ref.ClosedLoop, "_bench_clock", False):
        return
    control = ref.ClosedLoop.control

    def clocked(self, t, z, cmd=None):
        _Clock.t_s = t
        return control(self, t, z, cmd)
    ref.ClosedLoop.control = clocked
    ref.ClosedLoop._bench_clock = True


class TrimOffsetLaw:
    """The IMC law with a trim offset d = (d_elevator_rad, d_fuel_air_ratio): the candidates of
    the study.  The one chosen, ``"shifted"``, is the product now:
    :mod:`hsv_components.control.trim_offset` (the controller FMU's ``trim_offset``); the
    others (``"output"``, the washout) are kept here only to reproduce the comparison.

    ``mode`` ``"output"``: u = law(x, r) + d.  ``"shifted"``: the law works in shifted input
    coordinates, u = law(x, r; phi_measured - d_phi) + d with the law's phi and elevator limits
    shifted by -d, so that law + d still spans the actuator travel.  ``tau_s``: d(t) =
    d exp(-t / tau) (washout; limits not shifted)."""

    def __init__(self, d_elevator_rad: float, d_fuel_air_ratio: float, mode: str = "shifted",
                 tau_s: float | None = None, variant: str = "exact"):
        from hsv_components.control.actuator import ELEVATOR, FUEL_AIR_RATIO
        from hsv_components.control.imc import ImcController
        self.d = (d_elevator_rad, d_fuel_air_ratio)
        self.mode, self.tau_s = mode, tau_s
        kw = {}
        if mode == "shifted" and tau_s is None:
            kw = {"phi_limits": (FUEL_AIR_RATIO.position_min - d_fuel_air_ratio,
                                 FUEL_AIR_RATIO.position_max - d_fuel_air_ratio),
                  "elevator_limits_rad": (ELEVATOR.position_min - d_elevator_rad,
                                          ELEVATOR.position_max - d_elevator_rad)}
        self.law = ImcController(variant=variant, **kw)

    def evaluate(self, *args, phi_measured=None, **kw):
        f = 1.0 if self.tau_s is None else math.exp(-_Clock.t_s / self.tau_s)
        de, dphi = f * self.d[0], f * self.d[1]
        if self.mode == "shifted" and phi_measured is not None:
            phi_measured = phi_measured - dphi
        out = self.law.evaluate(*args, phi_measured=phi_measured, **kw)
        return dataclasses.replace(out, elevator_cmd_rad=out.elevator_cmd_rad + de,
                                   fuel_air_ratio_cmd=out.fuel_air_ratio_cmd + dphi)


def trim_offsets(case, mode: str) -> tuple[float, float, dict]:
    """d such that the law with the offset gives the trim inputs at the trim (fixed point)."""
    loop = ref.ClosedLoop(case)
    tr, z0 = loop.trim, loop.initial_state()
    cmd = ref.Command(0.0, case.mach0, 0.0)
    _, raw = loop.control(0.0, z0, cmd)
    d = [0.0, 0.0]
    for _ in range(30):
        _, out = ref.ClosedLoop(case, controller=TrimOffsetLaw(*d, mode=mode)).control(0.0, z0, cmd)
        r = (tr.elevator_rad - out.elevator_cmd_rad, tr.fuel_air_ratio - out.fuel_air_ratio_cmd)
        d = [d[0] + r[0], d[1] + r[1]]
        if max(abs(r[0]), abs(r[1])) < 1e-14:
            break
    info = {"trim_alpha_deg": tr.alpha_rad / DEG, "trim_elevator_deg": tr.elevator_rad / DEG,
            "trim_fuel_air_ratio": tr.fuel_air_ratio, "law_elevator_cmd_deg": raw.elevator_cmd_rad / DEG,
            "law_fuel_air_ratio_cmd": raw.fuel_air_ratio_cmd, "law_alpha_ref_deg": raw.alpha_ref_rad / DEG,
            "law_q_ref_deg_s": raw.q_ref_rad_s / DEG}
    return d[0], d[1], info


def hold_metrics(t, mach, gamma_rad, alpha_rad, phi, elevator_rad, altitude_m, trim) -> dict:
    return {"max_dphi": float(np.max(np.abs(phi - trim["phi"]))),
            "max_delevator_deg": float(np.max(np.abs(elevator_rad - trim["de"])) / DEG),
            "max_dalpha_deg": float(np.max(np.abs(alpha_rad - trim["alpha"])) / DEG),
            "max_dgamma_deg": float(np.max(np.abs(gamma_rad)) / DEG),
            "gamma_end_deg": float(gamma_rad[-1] / DEG),
            "max_dmach": float(np.max(np.abs(mach - trim["mach"]))),
            "altitude_change_ft": float((altitude_m[-1] - altitude_m[0]) / 0.3048)}


def _ref_hold_metrics(res, trim) -> dict:
    from hsv_components.state import N_STATES
    z = res.z
    return hold_metrics(res.t, res.mach, res.gamma_rad, z[:, StateIndex.ALPHA], z[:, N_STATES + 1],
                        z[:, N_STATES], z[:, StateIndex.ALTITUDE], trim)


def trim_study(fmu_dir: Path, work: Path) -> dict:
    _clocked_reference()
    out: dict = {}
    log("[trim 1/3] co-simulation of scenarios/trim_hold.toml (the transient as the FMUs show it)")
    run_scenario(ROOT / "scenarios" / "trim_hold.toml", work / "trim_hold", fmu_dir=fmu_dir, progress=False)
    data, _ = load_results(work / "trim_hold")
    trim = {"phi": data["actuator.fuel_air_ratio"][0], "de": data["actuator.elevator_rad"][0],
            "alpha": data["plant.alpha_rad"][0], "mach": data["plant.mach"][0]}
    out["cosim_trim_hold"] = hold_metrics(
        data["time_s"], data["plant.mach"], data["plant.flight_path_angle_rad"], data["plant.alpha_rad"],
        data["actuator.fuel_air_ratio"], data["actuator.elevator_rad"], data["plant.altitude_m"], trim)
    out["cosim_first_commands"] = {"elevator_cmd_deg": data["controller.elevator_cmd_rad"][0] / DEG,
                                   "fuel_air_ratio_cmd": data["controller.fuel_air_ratio_cmd"][0],
                                   "trim_elevator_deg": trim["de"] / DEG, "trim_fuel_air_ratio": trim["phi"]}
    log(f"          {json.dumps(out['cosim_trim_hold'])}")

    log("[trim 2/3] reference: the law at the trim, offsets, trim hold 60 s")
    hold = ref.ReferenceCase("trim_hold", commands=(ref.Command(0.0, 8.89),), stop_time_s=60.0,
                             output_interval_s=0.1, variant="exact")
    d_out = trim_offsets(hold, "output")
    d_sh = trim_offsets(hold, "shifted")
    out["law_at_trim"] = d_out[2]
    out["offsets"] = {"output": {"d_elevator_deg": d_out[0] / DEG, "d_fuel_air_ratio": d_out[1]},
                      "shifted": {"d_elevator_deg": d_sh[0] / DEG, "d_fuel_air_ratio": d_sh[1]}}
    loop = ref.ClosedLoop(hold)
    rtrim = {"phi": loop.trim.fuel_air_ratio, "de": loop.trim.elevator_rad, "alpha": loop.trim.alpha_rad,
             "mach": hold.mach0}
    candidates = {
        "none": None,
        "output_offset": lambda: TrimOffsetLaw(d_out[0], d_out[1], mode="output"),
        "shifted_offset": lambda: TrimOffsetLaw(d_sh[0], d_sh[1], mode="shifted"),
        "washout_20s": lambda: TrimOffsetLaw(d_sh[0], d_sh[1], mode="shifted", tau_s=20.0),
    }
    out["reference_trim_hold"] = {}
    for name, make in candidates.items():
        res = ref.simulate(hold, controller=make() if make else None)
        out["reference_trim_hold"][name] = _ref_hold_metrics(res, rtrim)
        log(f"          {name}: {json.dumps(out['reference_trim_hold'][name])}")

    log("[trim 3/3] reference: thesis Mach tracking with each candidate (about 30 s each)")
    th = ref.thesis_mach_tracking()
    keys = ("command_time_s", "mach_settle_time_s", "gamma_settle_time_s", "mach_error_at_end",
            "gamma_error_at_end_deg", "phi_at_upper_limit_s", "phi_at_lower_limit_s", "gamma_min_deg",
            "gamma_max_deg", "alpha_error_peak_deg")
    base = None
    out["reference_thesis"] = {}
    for name, make in candidates.items():
        res = ref.simulate(th, controller=make() if make else None)
        rec = {"stop_reason": res.stop_reason,
               "phases": [{k: p[k] for k in keys} for p in ref.tracking_metrics(res)["phases"]]}
        if base is None:
            base = res
        else:
            rec["vs_none"] = ref.compare(res, base)
        out["reference_thesis"][name] = rec
        log(f"          {name}: {json.dumps(rec, default=float)}")
    return out


# ---------------------------------------------------------------------------------------
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time", type=float, default=None,
                    help=f"simulate only the first S seconds (default: the whole {ref.THESIS_STOP_S:g} s)")
    ap.add_argument("--fixed-steps", default=",".join(str(h) for h in DEFAULT_FIXED_STEPS),
                    help="fixed steps to try, coarse to fine [s], comma-separated")
    ap.add_argument("--no-rerun", action="store_true", help="skip the bit-identity rerun")
    ap.add_argument("--rounds", type=int, default=3,
                    help="timing rounds of the compared runs, interleaved; the ratios use each run's median "
                         "loop time (default 3; 1: the first runs only)")
    ap.add_argument("--fmu-dir", default=str(Path(tempfile.gettempdir()) / "hsv_cosim_bench_fmus"))
    ap.add_argument("--work-dir", default=None, help="where the runs are written (default: a temp folder)")
    ap.add_argument("--json", default=None, help="write the record to this file")
    ap.add_argument("--trim-study", action="store_true",
                    help="only the trim-hold transient and the candidate trim offsets (see the docstring)")
    args = ap.parse_args(argv)

    fmu_dir = Path(args.fmu_dir)
    work = Path(args.work_dir) if args.work_dir else Path(tempfile.mkdtemp(prefix="bench_master_"))
    work.mkdir(parents=True, exist_ok=True)
    stop = args.stop_time if args.stop_time is not None else ref.THESIS_STOP_S
    record: dict = {"scenario": str(SCENARIO.relative_to(ROOT)), "stop_time_s": stop,
                    "prefix_only": stop < ref.THESIS_STOP_S, "targets": TARGETS,
                    "work_dir": str(work)}

    log(f"[1/6] building the FMUs into {fmu_dir} (cached)")
    _build_fmus(fmu_dir)
    if args.trim_study:
        record = trim_study(fmu_dir, work)
        print(json.dumps(record, indent=2, default=float))
        if args.json:
            Path(args.json).write_text(json.dumps(record, indent=2, default=float))
        return 0

    log(f"[2/6] reference: hsv_components.analysis.reference.simulate(thesis_mach_tracking()), first {stop:g} s")
    case = ref.thesis_mach_tracking()
    if stop < case.stop_time_s:
        case = dataclasses.replace(case, stop_time_s=stop)
    t0 = time.perf_counter()
    reference = ref.simulate(case)
    record["reference"] = {"wall_s": time.perf_counter() - t0, "stop_reason": reference.stop_reason,
                           "method": reference.method, "rtol": case.rtol,
                           "rhs_evaluations": reference.rhs_evaluations}
    log(f"      {record['reference']['wall_s']:.1f} s, {reference.stop_reason}")

    runs, scenarios = {}, {}
    log("[3/6] the scenario as shipped (variable_embedded), Richardson (mode 'variable', the default before it), "
        "the baseline (plant on RK4), variable_no_rollback")
    shipped_sc = scenario_variant(work, "shipped", stop)
    for label, sc in (("shipped", shipped_sc),
                      ("richardson", scenario_variant(work, "richardson", stop, mode="variable")),
                      ("baseline_rk4_plant", scenario_variant(work, "baseline_rk4_plant", stop, plant={"integrator": 0})),
                      ("variable_no_rollback", scenario_variant(work, "variable_no_rollback", stop,
                                                                mode="variable_no_rollback"))):
        runs[label] = one_run(sc, work / label, fmu_dir, reference)
        scenarios[label] = sc
        log("      " + _summary(label, runs[label]))
    record["runs"] = runs
    shipped = runs["shipped"]
    keys = tuple(TARGETS)

    log("[4/6] fixed steps, coarse to fine, until one meets the targets")
    record["fixed"] = []
    fastest_fixed = None
    for h in (float(x) for x in args.fixed_steps.split(",") if x.strip()):
        sc = scenario_variant(work, f"fixed_{h:g}", stop, mode="fixed", fixed_step_s=h)
        r = one_run(sc, work / f"fixed_{h:g}", fmu_dir, reference)
        r["fixed_step_s"] = h
        r["meets_targets"] = r["completed"] and all(r[k] <= v for k, v in TARGETS.items())
        record["fixed"].append(r)
        log("      " + _summary(f"fixed h={h:g} s", r) + ("  (meets the targets)" if r["meets_targets"] else ""))
        if r["meets_targets"]:
            fastest_fixed = r
            scenarios["fastest_fixed"] = sc
            break

    # the machine is shared: the compared runs again, interleaved, and each one's median loop time
    walls = {label: [r["loop_wall_s"]] for label, r in runs.items() if label != "variable_no_rollback"}
    if fastest_fixed is not None:
        walls["fastest_fixed"] = [fastest_fixed["loop_wall_s"]]
    for k in range(1, max(1, args.rounds)):
        log(f"      timing round {k + 1}/{args.rounds}: " + ", ".join(walls))
        for label in walls:
            walls[label].append(one_run(scenarios[label], work / f"{label}_round{k + 1}", fmu_dir,
                                        reference)["loop_wall_s"])
    median = {label: float(np.median(w)) for label, w in walls.items()}
    record["loop_wall_s_rounds"] = walls
    record["loop_wall_s_median"] = median

    meets = {label: r["completed"] and all(r[k] <= v for k, v in TARGETS.items()) for label, r in runs.items()}
    record["targets"] = {
        "meets_accuracy": meets,
        "rounds": max(1, args.rounds),
        "real_time_factor_loop": shipped["simulated_s"] / median["shipped"],
        "real_time_target_met": shipped["simulated_s"] / median["shipped"] >= REAL_TIME_TARGET,
        "speedup_over_baseline": median["baseline_rk4_plant"] / median["shipped"],
        "speedup_over_richardson": median["richardson"] / median["shipped"],
        "fastest_fixed_step_s": fastest_fixed["fixed_step_s"] if fastest_fixed else None,
        "speedup_over_fastest_fixed": (median["fastest_fixed"] / median["shipped"] if fastest_fixed else None),
    }
    record["targets"]["fixed_ratio_target_met"] = (record["targets"]["speedup_over_fastest_fixed"] or 0.0) >= FIXED_RATIO_TARGET

    log("[5/6] the physical limit: the monolithic reference at looser tolerances")
    record["limit"] = []
    cheapest = None
    for method in LIMIT_METHODS:
        for rtol in LIMIT_RTOLS:
            c = dataclasses.replace(case, rtol=rtol, atol_scale=rtol)
            t0 = time.perf_counter()
            res = ref.simulate(c, method=method)
            d = _reference_deviation(res, reference)
            r = {"method": method, "rtol": rtol, "wall_s": time.perf_counter() - t0,
                 "completed": res.completed, "rhs_evaluations": res.rhs_evaluations,
                 "rhs_evaluations_per_simulated_s": res.rhs_evaluations / stop, **d}
            r["as_accurate_as_shipped"] = res.completed and all(r[k] <= shipped[k] for k in keys)
            record["limit"].append(r)
            log(f"      {method} rtol {rtol:g}: {r['rhs_evaluations_per_simulated_s']:.0f} evaluations per "
                f"simulated s, |dM| {r['max_abs_mach']:.1e}, |dgamma| {r['max_abs_gamma_deg']:.1e} deg, |dalpha| "
                f"{r['max_abs_alpha_deg']:.1e} deg" + ("  (as accurate as the co-simulation)"
                                                    if r["as_accurate_as_shipped"] else ""))
            if r["as_accurate_as_shipped"]:
                if cheapest is None or r["rhs_evaluations"] < cheapest["rhs_evaluations"]:
                    cheapest = r
                break  # tighter tolerances of this method cost more
    record["limit_cheapest"] = cheapest

    if args.no_rerun:
        log("[6/6] rerun skipped")
    else:
        log("[6/6] rerun of the shipped scenario: bit-identical?")
        rerun = one_run(shipped_sc, work / "shipped_rerun", fmu_dir, reference)
        record["rerun_bit_identical"] = same_results(work / "shipped", work / "shipped_rerun")
        record["rerun_loop_wall_s"] = rerun["loop_wall_s"]
        log(f"      {record['rerun_bit_identical']}")

    print(json.dumps(record, indent=2, default=float))
    print()
    print(f"thesis_mach_tracking, first {stop:g} s{' (prefix)' if record['prefix_only'] else ''}")
    for label, r in runs.items():
        print("  " + _summary(label, r))
        print("    " + _fmu_breakdown(r))
    for r in record["fixed"]:
        print("  " + _summary(f"fixed h={r['fixed_step_s']:g} s", r))
    tg = record["targets"]
    print(f"  median loop times over {tg['rounds']} interleaved rounds: "
          + ", ".join(f"{label} {w:.2f} s" for label, w in record["loop_wall_s_median"].items()))
    print(f"  shipped: {tg['real_time_factor_loop']:.0f}x real time (target {REAL_TIME_TARGET:g}x: "
          f"{'met' if tg['real_time_target_met'] else 'NOT met'}); {tg['speedup_over_baseline']:.2f}x faster than "
          f"the baseline (plant on RK4), {tg['speedup_over_richardson']:.2f}x faster than Richardson (mode 'variable')")
    if tg["fastest_fixed_step_s"] is not None:
        print(f"  fastest fixed step that meets the targets: h = {tg['fastest_fixed_step_s']:g} s; the shipped run is "
              f"{tg['speedup_over_fastest_fixed']:.2f}x faster (target {FIXED_RATIO_TARGET:g}x: "
              f"{'met' if tg['fixed_ratio_target_met'] else 'NOT met'})")
    else:
        print("  no fixed step tried met the targets")
    if cheapest:
        co = shipped["plant_evaluations_per_simulated_s"]
        print(f"  physical limit: the monolithic {cheapest['method']} at rtol {cheapest['rtol']:g} is as accurate "
              f"with {cheapest['rhs_evaluations_per_simulated_s']:.0f} evaluations per simulated s; the co-simulation's "
              f"plant spends {co:.0f} on its accepted path (about {1.5 * co:.0f} with the full steps of the estimate,"
              " which integrate the second half of each step once more)")
    if "rerun_bit_identical" in record:
        print(f"  rerun bit-identical: {record['rerun_bit_identical']}")
    if args.json:
        Path(args.json).write_text(json.dumps(record, indent=2, default=float))
    return 0


def _fmu_breakdown(r: dict) -> str:
    """Where the loop's time went: per FMU doStep / state / get-set, the master, the callbacks."""
    parts = [f"{n} {v['do_step_s']:.2f} + {v['state_s']:.2f} + {v['get_set_s']:.2f} s"
             for n, v in r["fmu_times_s"].items()]
    return ("time (doStep + state save/restore + get/set): " + "; ".join(parts)
            + f"; master {r['master_time_s']:.2f} s (callbacks {r['callback_time_s']:.2f} s)")


def _reference_deviation(res, reference) -> dict:
    """Largest |dM|, |dgamma| [deg], |dalpha| [deg] of a reference run against the tight one,
    on the tight one's grid."""
    t = reference.t
    return {
        "max_abs_mach": float(np.max(np.abs(np.interp(t, res.t, res.mach) - reference.mach))),
        "max_abs_gamma_deg": float(np.max(np.abs(np.interp(t, res.t, res.gamma_rad) - reference.gamma_rad))) / DEG,
        "max_abs_alpha_deg": float(np.max(np.abs(np.interp(t, res.t, res.z[:, StateIndex.ALPHA])
                                                 - reference.z[:, StateIndex.ALPHA]))) / DEG,
    }


if __name__ == "__main__":
    raise SystemExit(main())
