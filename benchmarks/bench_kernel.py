"""Cost of the truth-model kernel (issue 13, part 4): per derivative evaluation inside the
compiled integrators, per call from Python, per stage of the kernel and per building block.

* inside the integrator: ``dopri54_advance`` compiled (the plants' default), 1 s of flight
  after an elevator step from the Table 4.2 trim at rtol 1e-8, time / evaluations
  (``stats[2]``); and ``rk4_advance`` at 2.5 ms, time / (4 x steps);
* from Python: ``TruthModel.derivatives(0, x, u)`` and ``TruthModel.loads(x, u)``;
* per stage (the named stages of :mod:`hsv_components.physics.truth_model`, when the kernel has
  them) and per building block (atmosphere, oblique shock, turn_flow, scramjet, skin
  friction): a compiled loop of ``n`` calls at inputs that change every call, divided by n.

Every figure is the min and the median of ``--repeats`` runs (the machine is shared).  The
script runs unchanged against an older checkout (``PYTHONPATH=<checkout>``); what that
checkout lacks (the stages) is skipped.

    PYTHONPATH=. python benchmarks/bench_kernel.py [--repeats 7] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from hsv_components import integrators
from hsv_components.physics import truth_model as tm
from hsv_components.operating_points.trim import trim
from hsv_components.units import FT


def _stats(values):
    return {"min_us": min(values), "median_us": statistics.median(values)}


def _trimmed_case():
    model = tm.TruthModel()
    tr = trim(model, mach=8.89, altitude_m=104_007 * FT)
    x0 = np.array(tr.state, dtype=float)
    u = np.array(tr.input, dtype=float) + np.array([0.002, 0.0])  # an elevator step: all modes move
    return model, x0, u


def integrator_cost(model, x0, u, repeats):
    """Per-evaluation cost [us] of the derivative inside the compiled DOPRI5 and RK4."""
    atol = np.asarray(integrators.adaptive_atol(1e-8))
    out = np.empty(11)
    res = {}
    dp = []
    dopri54 = model._k_pairs["dopri54"]  # the plants' default pair, compiled
    for _ in range(repeats + 1):
        stats = np.zeros(3)
        x, h_next = x0.copy(), 0.0
        t0 = time.perf_counter_ns()
        for _ in range(100):  # 100 communication steps of 10 ms
            h_next = dopri54(model._c_arr, model._cum_arr, x, u, 0.01, 1e-8, atol, h_next,
                             integrators.ADAPTIVE_H_MAX_S, out, stats)
            x[:] = out
        dp.append((time.perf_counter_ns() - t0) / 1e3 / stats[2])
    res["dopri54_per_evaluation"] = _stats(dp[1:])
    res["dopri54_evaluations"] = int(stats[2])
    rk = []
    for _ in range(repeats + 1):
        x = x0.copy()
        t0 = time.perf_counter_ns()
        for _ in range(100):  # 100 communication steps of 10 ms, 4 substeps each
            model._k_rk4(model._c_arr, model._cum_arr, x, u, 0.01, 4, out)
            x[:] = out
        rk.append((time.perf_counter_ns() - t0) / 1e3 / (100 * 4 * 4))
    res["rk4_per_evaluation"] = _stats(rk[1:])
    return res


def python_cost(model, x0, u, repeats, n=5000):
    x = x0.copy()
    x[6] = 0.01
    res = {}
    for name, fn in (("derivatives_from_python", lambda: model.derivatives(0.0, x, u)),
                     ("loads_from_python", lambda: model.loads(x, u))):
        fn()
        values = []
        for _ in range(repeats):
            t0 = time.perf_counter_ns()
            for _ in range(n):
                fn()
            values.append((time.perf_counter_ns() - t0) / n / 1e3)
        res[name] = _stats(values)
    return res


def _loop_timer(numba, fn, args, nudge, is_tuple):
    """A compiled loop calling ``fn(*args)`` n times, float argument ``nudge`` changed every call
    (so that nothing is hoisted), adding up every float of the result (so that nothing is
    dead code)."""
    names = [f"a{i}" for i in range(len(args))]
    call = ", ".join(f"x" if i == nudge else n for i, n in enumerate(names))
    body = ("        for y in r:\n            acc += y\n" if is_tuple else "        acc += r\n")
    src = (f"def loop(n, {', '.join(names)}):\n"
           f"    acc = 0.0\n"
           f"    for j in range(n):\n"
           f"        x = a{nudge} * (1.0 + 1e-9 * (j & 7))\n"
           f"        r = fn({call})\n"
           f"{body}"
           f"    return acc\n")
    ns = {"fn": fn}
    exec(src, ns)  # noqa: S102 - a benchmark harness
    return numba.njit(ns["loop"])


def _stage_cases(model, x0, u):
    """(compiled stage, its arguments at the bench state, the float argument to nudge) of every
    stage of the kernel (:data:`hsv_components.physics.truth_model.STAGES`), if it has them."""
    if not hasattr(tm, "STAGES"):
        return {}
    k = tm.compiled_kernels()
    c, cum = model._c_arr, model._cum_arr
    v, alpha, h, de, phi = (float(x0[0]), float(x0[1]), float(x0[3]), float(u[0]), float(u[1]))
    e1, e2, e3 = float(x0[5]), float(x0[7]), float(x0[9])
    fs = tm.freestream_stage(c, v, alpha, h, de, phi)
    geo = tm.bent_geometry_stage(c, de, e1, e2, e3)
    fb = tm.forebody_stage(c, fs, geo, v, alpha)
    en = tm.inlet_scramjet_stage(c, fs, geo, fb, phi)
    npl = tm.nozzle_plume_stage(c, fs, geo, fb, en, phi)
    up = tm.upper_surfaces_stage(c, fs, geo, alpha)
    nac = tm.nacelle_stage(c, fs, geo, fb, npl, alpha)
    el = tm.control_surface_stage(c, fs, geo, alpha)
    sums = tm.ForceSums(0.0, 0.0, 0.0)
    aero = tm.skin_friction_stage(c, fs, fb, up, nac, el, npl, sums)
    cases = {
        "freestream": ((c, v, alpha, h, de, phi), 1),
        "bent_geometry": ((c, de, e1, e2, e3), 2),
        "forebody": ((c, fs, geo, v, alpha), 3),
        "inlet_scramjet": ((c, fs, geo, fb, phi), 4),
        "nozzle_plume": ((c, fs, geo, fb, en, phi), 5),
        "upper_surfaces": ((c, fs, geo, alpha), 3),
        "nacelle": ((c, fs, geo, fb, npl, alpha), 5),
        "control_surface": ((c, fs, geo, alpha), 3),
        "skin_friction": ((c, fs, fb, up, nac, el, npl, sums), None),
        "bookkeeping": ((c, fs, aero, float(en.fx_inlet_N_m), float(en.fz_inlet_N_m), 1.0), 3),
        "modal_forces": ((c, cum, fs, fb, en, npl, up, nac, el), None),
    }
    return {name: (k[f"{name}_stage"], args, nudge) for name, (args, nudge) in cases.items()}


def block_cost(model, x0, u, repeats, n=20000):
    """Cost [us] of the building blocks (and of the stages, when the kernel has them) compiled."""
    import numba
    k = tm.compiled_kernels()
    c, cum = model._c_arr, model._cum_arr
    ld = model.loads(x0, u)
    p = model.params
    mach, h = ld.mach, float(x0[3])
    alpha = float(x0[1])
    cases = {
        "atmosphere us1976": (k["us1976_state"], (h,), 0),
        "oblique shock (bow)": (k["oblique_shock"], (mach, alpha + p.lower_forebody_angle_rad, 1.4), 0),
        "turn_flow compression": (k["turn_flow"], (mach, 0.05), 0),
        "turn_flow expansion": (k["turn_flow"], (mach, -0.05), 0),
        "scramjet": (k["scramjet"], (5.0, 2.0e4, 600.0, 50.0, float(u[1]), 0.05, p.diffuser_area_ratio,
                                     p.nozzle_area_ratio, p.dispersed_combustion_efficiency,
                                     p.stoichiometric_fuel_air_ratio, p.fuel_heating_value_J_kg), 0),
        "skin friction": (k["skin_friction_stress"], (mach, 2000.0, 250.0, 10.0, p.wall_temperature_K), 0),
        "plume integrals": (k["plume_pressure_integrals"], (5.0e3, 1.0e3, 20.0), 0),
        "loads kernel (all stages)": (k["truth_model_loads"], (c, cum, float(x0[0]), alpha, h, float(u[0]),
                                                              float(u[1]), float(x0[5]), float(x0[7]),
                                                              float(x0[9])), 2),
    }
    for name, case in _stage_cases(model, x0, u).items():
        cases["stage " + name] = case
    res = {}
    for name, (fn, args, nudge) in cases.items():
        if nudge is None:  # no float argument: nudge nothing (the stage cannot be hoisted: it may raise)
            nudge_fn = fn
            args = args + (1.0,)
            fn = _ignore_last(numba, nudge_fn, len(args) - 1)
            nudge = len(args) - 1
        is_tuple = isinstance(fn(*args), tuple)
        loop = _loop_timer(numba, fn, args, nudge, is_tuple)
        loop(10, *args)
        values = []
        for _ in range(repeats):
            t0 = time.perf_counter_ns()
            loop(n, *args)
            values.append((time.perf_counter_ns() - t0) / n / 1e3)
        res[name] = _stats(values)
    return res


def _ignore_last(numba, fn, nargs):
    names = [f"a{i}" for i in range(nargs)]
    src = f"def g({', '.join(names)}, extra):\n    return fn({', '.join(names)})\n"
    ns = {"fn": fn}
    exec(src, ns)  # noqa: S102 - a benchmark harness
    return numba.njit(ns["g"])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", help="write the figures to this file")
    ap.add_argument("--no-blocks", action="store_true", help="skip the per-stage/per-block loops")
    args = ap.parse_args(argv)
    model, x0, u = _trimmed_case()
    res = {"checkout": tm.__file__}
    res.update(integrator_cost(model, x0, u, args.repeats))
    res.update(python_cost(model, x0, u, args.repeats))
    if not args.no_blocks:
        res["blocks"] = block_cost(model, x0, u, args.repeats)
    print(f"kernel: {res['checkout']}")
    for key in ("dopri54_per_evaluation", "rk4_per_evaluation", "derivatives_from_python",
                "loads_from_python"):
        print(f"  {key:34s} min {res[key]['min_us']:7.3f} us  median {res[key]['median_us']:7.3f} us")
    print(f"  (dopri54: {res['dopri54_evaluations']} evaluations for 1 s of flight)")
    for name, s in res.get("blocks", {}).items():
        print(f"  {name:34s} min {s['min_us']:7.3f} us  median {s['median_us']:7.3f} us")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main()
