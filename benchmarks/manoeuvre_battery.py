"""The manoeuvre battery (scenarios/manoeuvre_*.toml) through the co-simulation master: the table.

Runs every battery scenario with the real FMUs (the controller FMU's defaults: the limit-aware
IMC) and prints, per manoeuvre, the settling times after the last command change
(|gamma - gamma_r| <= 0.02 deg, |M - M_r| <= 0.01), the overshoot, the peak and lowest alpha,
the altitude change and the limits that bound the run (and those still binding at the end).

    .venv/bin/python benchmarks/manoeuvre_battery.py [--json FILE] [--fmu-dir DIR]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    from orchestration.manoeuvres import response_metrics
    from orchestration.results import load_results
    from orchestration.run import run_scenario
    from orchestration.scenario import load_scenario
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the rows to this JSON file")
    ap.add_argument("--fmu-dir", help="folder of built FMUs (default: the build cache)")
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory(prefix="battery_") as tmp:
        for path in sorted((ROOT / "scenarios").glob("manoeuvre_*.toml")):
            t0 = time.perf_counter()
            res = run_scenario(path, Path(tmp) / path.stem, fmu_dir=Path(args.fmu_dir) if args.fmu_dir else None,
                               progress=False)
            data, meta = load_results(Path(tmp) / path.stem)
            sc, _ = load_scenario(path)
            m = response_metrics(data, sc.events)
            lim = meta.get("limits", {}).get("controller", {})
            rows.append({"scenario": path.stem, "completed": res.completed, "stop_reason": res.stop_reason,
                         "wall_s": time.perf_counter() - t0, **m.to_dict(),
                         "limits_active": sorted(lim.get("active", {})), "limits_at_end": lim.get("at_end", [])})
    print("| manoeuvre | completed | gamma settles [s] | gamma overshoot [deg] | M settles [s] | "
          "M overshoot | alpha peak / min [deg] | altitude change [ft] | limits at the end |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        def st(v):
            return "not reached" if v is None else f"{v:.1f}"
        print(f"| {r['scenario'].removeprefix('manoeuvre_')} | {'yes' if r['completed'] else 'NO'} | "
              f"{st(r['gamma_settling_time_s'])} | {r['gamma_overshoot_deg']:.3f} | {st(r['mach_settling_time_s'])} | "
              f"{r['mach_overshoot']:.4f} | {r['alpha_peak_deg']:.2f} / {r['alpha_min_deg']:.2f} | "
              f"{r['altitude_change_max_ft']:+.0f} / {r['altitude_change_min_ft']:+.0f} | "
              f"{', '.join(f for f in r['limits_at_end'] if f not in ('MACH_RATE_LIMITED', 'GAMMA_RATE_LIMITED')) or '-'} |")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2, allow_nan=False))
    return 0 if all(r["completed"] for r in rows) else 1


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    raise SystemExit(main())
