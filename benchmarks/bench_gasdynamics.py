"""Micro-benchmark of the hot gas-dynamics functions of :mod:`hsv_components.physics.gasdynamics`.

Prints the median time per call [microseconds] over 5 repeats of a loop of 20,000
calls, for argument sets typical of the truth model (hypersonic forebody shock,
aft-body expansion, scramjet combustor, inlet/nozzle area change).

Run from the repository root: ``python -m benchmarks.bench_gasdynamics`` (or
``python benchmarks/bench_gasdynamics.py`` once the package is installed).
"""
from __future__ import annotations

import math
import statistics
import time

from hsv_components.physics import gasdynamics as gd

N_CALLS = 20_000
N_REPEATS = 5


def _time_per_call_us(func, args_list) -> float:
    """Median over N_REPEATS of the mean time per call [us] of ``func(*args)``."""
    n_args = len(args_list)
    calls = [args_list[i % n_args] for i in range(N_CALLS)]
    samples = []
    for _ in range(N_REPEATS):
        t0 = time.perf_counter_ns()
        for args in calls:
            func(*args)
        t1 = time.perf_counter_ns()
        samples.append((t1 - t0) / N_CALLS / 1000.0)
    return statistics.median(samples)


def _loop_overhead_us(args_list) -> float:
    """Same loop calling a do-nothing function: the harness cost to subtract mentally."""
    def noop(*_args):
        return None
    return _time_per_call_us(noop, args_list)


CASES = {
    # Mach 6-10 forebody, 3-10 deg deflection
    "oblique_shock": (gd.oblique_shock,
                      [(6.0 + 0.4 * i, math.radians(3.0 + 0.7 * i)) for i in range(10)]),
    # Mach 3-6 behind the shocks, 2-20 deg aft-body/nozzle turn
    "prandtl_meyer_expansion": (gd.prandtl_meyer_expansion,
                                [(3.0 + 0.3 * i, math.radians(2.0 + 2.0 * i)) for i in range(10)]),
    # Mach 2-3.5 combustor inflow, Tt ratio 1.05-1.5
    "rayleigh_heat_addition": (gd.rayleigh_heat_addition,
                               [(2.0 + 0.15 * i, 1.05 + 0.05 * i) for i in range(10)]),
    # supersonic nozzle/diffuser area changes, A_out/A_in 0.7-6
    "mach_after_area_change": (gd.mach_after_area_change,
                               [(2.0 + 0.3 * i, (0.7, 1.2, 2.0, 4.0, 6.0)[i % 5])
                                for i in range(10)]),
}


def main() -> dict[str, float]:
    """Run the benchmark, print and return the median us per call of each function."""
    results = {}
    overhead = _loop_overhead_us(CASES["oblique_shock"][1])
    print(f"{'function':<28s} {'median us/call':>15s}   ({N_CALLS} calls x {N_REPEATS} repeats)")
    for name, (func, args_list) in CASES.items():
        us = _time_per_call_us(func, args_list)
        results[name] = us
        print(f"{name:<28s} {us:15.3f}")
    print(f"{'(loop + empty call)':<28s} {overhead:15.3f}")
    return results


if __name__ == "__main__":
    main()
