"""Speed of one IMC controller call: the thesis's law and the limit-aware law, compiled and not.

The controller is called along a slowly varying sequence of states, as an integrator or a
co-simulation master would call it (so the warm start of the de_zeta root is representative):
near the M 10.5 trim with M_r = M (unsaturated), and at the Table 4.2 trim with M_r = 10.5
(phi saturated at 1.1, saturation-aware step 1 active).  Prints the median (and min) per call
over repeated passes, and the mean number of fixed-point evaluations per call, for

* the thesis's law, ``ImcController.evaluate`` (variants "thesis" and "exact"; target
  <= 20 us median for "thesis");
* the limit-aware law (the FMU's default), ``LimitAwareImc.advance`` over h = 0.01 s with the
  measured actuator positions (observer, governor, engine limit, ceiling, the exact law);

each on the compiled path (numba, the default where it is installed) and on the plain-Python
path (``jit=False``, what runs without numba or with ``HSV_COSIM_JIT=0``); both give the same
numbers (tests/hsv_components/test_imc_compiled.py).
"""
from __future__ import annotations

import math
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hsv_components.control.imc import ImcController, scenario_trims# noqa: E402
from hsv_components.control.limit_aware import Measurement, build_controller# noqa: E402
from hsv_components.jit import JIT_ENABLED  # noqa: E402


def sequence(trim, mach_ref, n=400):
    """Inputs along a smooth made-up trajectory around a trim (dt = 5 ms)."""
    out = []
    for i in range(n):
        t = 0.005 * i
        out.append((trim.mach * (1.0 + 1e-4 * math.sin(0.7 * t)), 2e-4 * math.sin(1.3 * t),
                    trim.alpha_rad + 2e-3 * math.sin(2.1 * t), 5e-3 * math.cos(2.1 * t),
                    trim.altitude_m + 3.0 * t, trim.eta_m, mach_ref, 0.0))
    return out


def per_call_us(ctl, seq, repeats=9):
    ctl.reset()
    for args in seq:  # warm-up pass
        ctl.evaluate(*args)
    times = []
    iters = 0
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        for args in seq:
            ctl.evaluate(*args)
        times.append((time.perf_counter_ns() - t0) / len(seq) / 1e3)
    for args in seq:
        iters += ctl.evaluate(*args).iterations
    return statistics.median(times), min(times), iters / len(seq)


def limit_aware_per_call_us(ctl, trim, seq, h_s=0.01, repeats=9):
    """``LimitAwareImc.advance`` along ``seq`` (the measured actuators at the trim's, phi <= 1.1)."""
    meas = [Measurement(m, g, a, q, h, tuple(e), trim.elevator_rad, min(trim.fuel_air_ratio, 1.1))
            for m, g, a, q, h, e, _, _ in seq]
    mach_ref = seq[0][6]
    times = []
    iters = 0
    for r in range(repeats + 1):
        ctl.initialize(meas[0], mach_ref, 0.0)
        t0 = time.perf_counter_ns()
        for x in meas:
            ctl.advance(x, mach_ref, 0.0, h_s)
        if r:  # the first pass warms up
            times.append((time.perf_counter_ns() - t0) / len(meas) / 1e3)
    ctl.initialize(meas[0], mach_ref, 0.0)
    for x in meas:
        iters += ctl.advance(x, mach_ref, 0.0, h_s).law.iterations
    return statistics.median(times), min(times), iters / len(meas)


def main():
    base = ImcController()
    trims = scenario_trims(base.cdm)
    cases = {"near trim M 10.5, M_r = M": (trims[10.5], sequence(trims[10.5], trims[10.5].mach)),
             "Table 4.2 trim, M_r = 10.5 (phi saturated)": (trims[8.89], sequence(trims[8.89], 10.5))}
    paths = (True, False) if JIT_ENABLED else (False,)
    for jit in paths:
        path = "compiled" if jit else "Python  "
        for variant in ("thesis", "exact"):
            ctl = base.replace(variant=variant, jit=jit)
            for name, (_, seq) in cases.items():
                med, mn, it = per_call_us(ctl, seq)
                target = "  target <= 20 us" if variant == "thesis" else ""
                print(f"IMC {variant:6s} {path} | {name:44s}: median {med:5.1f} us (min {mn:5.1f}), "
                      f"{it:.2f} fixed-point evaluations/call{target}")
        ctl = build_controller(jit=jit)
        for name, (trim, seq) in cases.items():
            med, mn, it = limit_aware_per_call_us(ctl, trim, seq)
            print(f"limit-aware {path} | {name:44s}: median {med:5.1f} us (min {mn:5.1f}), "
                  f"{it:.2f} fixed-point evaluations/call (advance, h = 0.01 s)")


if __name__ == "__main__":
    main()
