"""Micro-benchmark of the choking limit of :mod:`hsv_components.operating_points.engine_limits` (a controller calls
it at every step; the target is well under 2 us per call).

Prints the median time per call [microseconds] over 5 repeats of a loop of 20,000 calls,
over a spread of (M, alpha, h) points of the envelope.

Run from the repository root: ``python -m benchmarks.bench_engine_limits``.
"""
from __future__ import annotations

import statistics
import time

from hsv_components.operating_points.engine_limits import load_choking_limit
from hsv_components.units import DEG, FT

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


def main() -> dict[str, float]:
    """Run the benchmark, print and return the median us per call of each entry point."""
    lim = load_choking_limit()
    points = [(8.0 + 0.4 * i, (-5.0 + 1.5 * i) * DEG, (85_000.0 + 5_000.0 * i) * FT) for i in range(10)]
    eta = (0.05, 0.002, -0.001)

    def noop(*_args):
        return None

    cases = {
        "phi_max": (lim.phi_max, points),
        "phi_max(eta_m=...)": (lim.phi_max, [pt + (eta,) for pt in points]),
        "phi_max_and_alpha_derivative": (lim.phi_max_and_alpha_derivative, points),
        "choking_ratio_estimate": (lim.choking_ratio_estimate, [pt + (1.0,) for pt in points]),
        "(loop + empty call)": (noop, points),
    }
    results = {}
    print(f"{'call':<30s} {'median us/call':>15s}   ({N_CALLS} calls x {N_REPEATS} repeats)")
    for name, (func, args_list) in cases.items():
        us = _time_per_call_us(func, args_list)
        results[name] = us
        print(f"{name:<30s} {us:15.3f}")
    return results


if __name__ == "__main__":
    main()
