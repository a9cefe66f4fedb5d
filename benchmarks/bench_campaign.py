"""Campaign throughput: the same N dispersed cases with 1 and with 2 local workers, in one run.

The cases: ``scenarios/thesis_mach_tracking.toml`` cut to ``--flight-s`` seconds of flight (the
9.5 command at half of it), with the lift, drag, moment and thrust multipliers (truncated normal,
1 +- 5 %, cut at +-15 %) and the initial Mach number (+- 0.01) dispersed, criterion ``completed``.
The FMUs are built once before the timing; a warm-up campaign of one case (one worker) loads the
file caches (numba's compiled kernels, the FMU archives).  Then the campaign runs with 1 worker
and with 2, each into a fresh folder, each timed from the call to :func:`run_campaign` to its
return -- process start-up (spawn, imports, the first FMU load in each worker, ~3 s) included --
and, as the steady state, from the end of each worker's first case to the last case.  Both
campaigns must give the same rows (the plan does not depend on the worker count).

Target: 2 workers at least 1.7x the cases per minute of 1 worker.  The machine is a 2-core VM,
shared: a loaded machine (other jobs on the cores) pulls the ratio down.

Measured on the project's 2-core VM, shared with other jobs (so the numbers move with its load),
8 cases of 400 s, one run of this script: 1 worker 13.5 cases/min (35.7 s; a case 4.4 s), 2
workers 24.0 cases/min (20.0 s; a case 4.8 s): **ratio 1.78** (steady state 14.0 -> 26.8, 1.92);
both gave the same rows.  The same script a minute earlier, with another job on the second core:
13.1 and 13.4 cases/min (ratio 1.02: the two workers' cases took 8.6 s each against 4.5 s).  Two
independent 60-s runs in parallel take 2.43/2.46 s against 2.31 s alone on a quiet machine.

Why 400 s of flight (about 5 s of wall time a case): each worker's first case also pays ~3 s of
start-up, once per run with 1 worker and once per run with 2, which caps the wall-time ratio at
(8 t + 3) / (4 t + 3) for cases of t seconds: 1.43 for 120-s cases (t 1.7 s), 1.83 for 400-s
ones.  The steady-state ratio leaves the start-up out.

``--baseline`` also runs the 2-worker campaign as it ran before issue 13 (the plant on its
fixed-substep RK4, ``integrator = 0``, and the Richardson master, mode ``variable``), and
``--richardson`` with the Richardson master alone, and print the speed-up of the default over
each, in the same run.

Run: ``python benchmarks/bench_campaign.py [--cases 8] [--flight-s 400] [--fmu-dir DIR]
[--baseline] [--richardson] [--json OUT.json]`` (about 1.5 minutes on an idle 2-core machine).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestration.campaign import VOLATILE_FIELDS, load_cases, run_campaign  # noqa: E402

_CAMPAIGN = """
[campaign]
cases = {cases}
seed = 1234
keep_failing = false
keep_sample = 0
"""
_MULTIPLIER = """
[[campaign.dispersions]]
parameter = "plant.{name}"
distribution = "truncated_normal"
mean = 1.0
std = 0.05
low = 0.85
high = 1.15
"""
_REST = """
[[campaign.dispersions]]
parameter = "plant.init_mach"
distribution = "normal"
mean = 0.0
std = 0.01
apply = "add"

[[campaign.criteria]]
kind = "completed"
name = "completed"
"""


def scenario_text(cases: int, flight_s: float, plant_integrator: int | None = None, mode: str | None = None) -> str:
    """The campaign file; ``plant_integrator`` sets the plant's ``integrator`` parameter (0: the
    fixed-substep RK4 of the baseline), ``mode`` the master's mode (default: the scenario's)."""
    text = (ROOT / "scenarios" / "thesis_mach_tracking.toml").read_text()
    if mode is not None:
        shipped = '\nmode = "variable_embedded"\n'
        if shipped not in text:
            raise RuntimeError(f"thesis_mach_tracking.toml: no line {shipped.strip()!r} to replace")
        text = text.replace(shipped, f'\nmode = "{mode}"\n', 1)
    if plant_integrator is not None:
        text = text.replace("init_flight_path_angle_deg = 0.0\n",
                            f"init_flight_path_angle_deg = 0.0\nintegrator = {int(plant_integrator)}\n", 1)
    text = text.replace("stop_time_s = 2200.0", f"stop_time_s = {flight_s!r}")
    text = text.replace("time_s = 1800.0", f"time_s = {flight_s / 2!r}")
    text = text.replace('name = "thesis_mach_tracking"', 'name = "bench_campaign"')
    text += _CAMPAIGN.format(cases=cases)
    for name in ("lift_multiplier", "drag_multiplier", "pitch_moment_multiplier", "thrust_multiplier"):
        text += _MULTIPLIER.format(name=name)
    return text + _REST


def _stamp(s: str) -> float:
    return datetime.strptime(s, "%Y-%m-%dT%H:%M:%S.%f").timestamp()


def steady_rate(rows: list[dict]) -> float:
    """Cases per minute after every worker finished its first case (NaN if too few)."""
    by_worker: dict[str, list[dict]] = {}
    for r in rows:
        by_worker.setdefault(r["worker"], []).append(r)
    firsts = [min(rs, key=lambda r: _stamp(r["finished_at"])) for rs in by_worker.values()]
    t_start = max(_stamp(r["finished_at"]) for r in firsts)
    later = [r for r in rows if _stamp(r["finished_at"]) > t_start]
    if not later:
        return float("nan")
    t_end = max(_stamp(r["finished_at"]) for r in later)
    return len(later) / (t_end - t_start) * 60.0 if t_end > t_start else float("nan")


def timed_campaign(scenario: Path, folder: Path, workers: int, fmu_dir: Path) -> tuple[dict, list[dict]]:
    """Run the campaign of ``scenario`` into ``folder`` and time it, from the call to
    :func:`run_campaign` to its return; (figures, the case rows)."""
    t0 = time.perf_counter()
    res = run_campaign(scenario, folder, workers=workers, fmu_dir=fmu_dir, progress=False, plots=False)
    wall = time.perf_counter() - t0
    rows = load_cases(folder)
    return {"wall_s": wall, "cases_per_min": res.done / wall * 60.0, "steady_cases_per_min": steady_rate(rows),
            "case_wall_s_mean": sum(r["wall_time_s"] for r in rows) / len(rows), "errors": res.errors,
            "done": res.done}, rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=8)
    ap.add_argument("--flight-s", type=float, default=400.0)
    ap.add_argument("--fmu-dir", default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument("--baseline", action="store_true",
                    help="also run the 2-worker campaign as before issue 13 (the plant on its fixed-substep RK4,"
                         " integrator = 0, and the Richardson master, mode 'variable') and report the speed-up")
    ap.add_argument("--richardson", action="store_true",
                    help="also run the 2-worker campaign with the Richardson master (mode 'variable', the default"
                         " before variable_embedded) and report the speed-up")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_campaign_") as tmp:
        tmp = Path(tmp)
        fmu_dir = Path(args.fmu_dir) if args.fmu_dir else tmp / "fmus"
        sc = tmp / "bench_campaign.toml"
        sc.write_text(scenario_text(args.cases, args.flight_s))
        print(f"warm-up: 1 case, FMUs into {fmu_dir}", file=sys.stderr)
        run_campaign(sc, tmp / "warmup", workers=1, cases=1, fmu_dir=fmu_dir, progress=False, plots=False)
        out = {"cases": args.cases, "flight_s": args.flight_s, "cpu_count": os.cpu_count(),
               "load_average_before": os.getloadavg()}
        tables = {}
        for workers in (1, 2):
            out[f"workers_{workers}"], rows = timed_campaign(sc, tmp / f"w{workers}", workers, fmu_dir)
            tables[workers] = [{k: v for k, v in r.items() if k not in VOLATILE_FIELDS} for r in rows]
            w = out[f"workers_{workers}"]
            print(f"{workers} worker(s): {w['done']} cases in {w['wall_s']:.1f} s = {w['cases_per_min']:.2f} cases/min "
                  f"(steady state {w['steady_cases_per_min']:.2f}); mean case {w['case_wall_s_mean']:.2f} s",
                  file=sys.stderr)
        others = []
        if args.richardson:
            others.append(("richardson", "Richardson master (mode 'variable')", {"mode": "variable"}))
        if args.baseline:
            others.append(("baseline", "baseline (plant on RK4, Richardson master)",
                           {"plant_integrator": 0, "mode": "variable"}))
        for key, label, kw in others:
            path = tmp / f"bench_campaign_{key}.toml"
            path.write_text(scenario_text(args.cases, args.flight_s, **kw))
            b, _ = timed_campaign(path, tmp / key, 2, fmu_dir)
            out[f"{key}_workers_2"] = b
            out[f"speedup_over_{key}"] = out["workers_2"]["cases_per_min"] / b["cases_per_min"]
            print(f"{label}, 2 workers: {b['done']} cases in {b['wall_s']:.1f} s = {b['cases_per_min']:.2f} "
                  f"cases/min; the default is {out[f'speedup_over_{key}']:.2f}x faster", file=sys.stderr)
        out["load_average_after"] = os.getloadavg()
        out["ratio"] = out["workers_2"]["cases_per_min"] / out["workers_1"]["cases_per_min"]
        out["steady_ratio"] = out["workers_2"]["steady_cases_per_min"] / out["workers_1"]["steady_cases_per_min"]
        out["same_results"] = tables[1] == tables[2]
    print(json.dumps(out, indent=2))
    print(f"ratio 2 workers / 1 worker: {out['ratio']:.2f} (steady state {out['steady_ratio']:.2f}; target >= 1.7); "
          f"same results: {out['same_results']}; load average before {out['load_average_before'][0]:.2f}, "
          f"after {out['load_average_after'][0]:.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0 if out["same_results"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
