"""Speed of the truth-model derivative, the CDM derivative and one trim (issue 2 targets:
<= 20 us, <= 3 us and <= 0.5 s median).  Prints medians of repeated timed loops."""
from __future__ import annotations

import statistics
import time

import numpy as np

from hsv_components.design_model.cdm import cdm_derivatives
from hsv_components.design_model.cdm_fit import fitted_cdm_model
from hsv_components.operating_points.trim import trim
from hsv_components.physics.truth_model import TruthModel
from hsv_components.units import FT


def per_call_us(fn, n=5000, repeats=7):
    fn()
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        for _ in range(n):
            fn()
        out.append((time.perf_counter_ns() - t0) / n / 1e3)
    return statistics.median(out), min(out)


def main():
    model = TruthModel()
    tr = trim(model, mach=8.89, altitude_m=104_007 * FT)
    x, u = tr.state.copy(), tr.input.copy()
    x[6] = 0.01  # a moving mode, so nothing is special about the point
    cdm = fitted_cdm_model()
    tm_med, tm_min = per_call_us(lambda: model.derivatives(0.0, x, u))
    cdm_med, cdm_min = per_call_us(lambda: cdm_derivatives(0.0, x, u, cdm))
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        trim(model, mach=8.89, altitude_m=104_007 * FT)
        times.append(time.perf_counter() - t0)
    print(f"truth-model derivative: median {tm_med:.1f} us (min {tm_min:.1f})  target <= 20 us")
    print(f"CDM derivative:         median {cdm_med:.2f} us (min {cdm_min:.2f})  target <= 3 us")
    print(f"one trim:               median {statistics.median(times) * 1e3:.1f} ms  target <= 500 ms")


if __name__ == "__main__":
    main()
