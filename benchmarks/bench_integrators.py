"""Which embedded Runge--Kutta pair for the plant: evaluations and wall time to a global error.

The plant's use (issue 13): the truth model advanced over communication intervals of
0.01--0.1 s with its inputs (the actuator positions) held over each interval, from the
thesis's trim (Table 4.2: M 8.89, 104,007 ft, gamma 0), in two transients:

* ``open``: 1 s open loop after an elevator step of +0.002 rad with the three bending modes'
  rates kicked (eta_i_dot = 0.05, 0.02, 0.01 1/s): every state moves, the modes ring;
* ``loop``: 10 s of the sampled-data closed loop the co-simulation runs: the thesis's IMC law
  (exact variant) commanded M_r = 10.5 from trim, evaluated at each interval start from the
  plant's state, its commands driving the first-order actuators (closed form,
  :func:`hsv_components.control.actuator.step_exact`), the actuator positions held over the interval
  (the non-minimum-phase start of thesis Fig. 4.9 excites the bending modes).

The global error of a run is the largest scaled difference max_k max_i |x_i - x_ref_i| / s_i
over the interval ends k (s: :data:`hsv_components.integrators.ADAPTIVE_STATE_SCALE`) to the
same loop with the plant integrated by scipy's DOP853 at rtol 1e-12 (atol 1e-12 s_i),
restarted at every interval exactly as the plant is.  The table lists per pair, transient,
interval and tolerance: derivative evaluations, rejected steps, the error and the plant's wall
time per interval (``TruthModel.advance_adaptive``, compiled; per interval the fastest of
``--repeats`` runs, averaged).
The summary compares the pairs at equal error: the evaluations each needs for the error
Dormand--Prince reaches at the plant's default rtol 1e-8 (log-log interpolation over rtol).

Run: ``python benchmarks/bench_integrators.py [--quick] [--repeats N]``.
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy.integrate import solve_ivp

from hsv_components.control.actuator import ELEVATOR, FUEL_AIR_RATIO, step_exact
from hsv_components.control.imc import ImcController
from hsv_components.integrators import ADAPTIVE_STATE_SCALE, PAIRS
from hsv_components.state import StateIndex as S
from hsv_components.operating_points.trim import trim
from hsv_components.physics.truth_model import TruthModel
from hsv_components.units import FT

SCALE = np.array(ADAPTIVE_STATE_SCALE)
RTOLS = (1e-6, 1e-7, 1e-8, 1e-9, 1e-10)
INTERVALS_S = (0.01, 0.02, 0.05, 0.1)
DURATION_S = {"open": 1.0, "loop": 10.0}
REFERENCE_RTOL = 1e-12


class Setup:
    """The trim, the model and the controller shared by every run."""

    def __init__(self):
        self.model = TruthModel()
        self.trim = trim(self.model, mach=8.89, altitude_m=104_007.0 * FT, gamma_rad=0.0)
        self.controller = ImcController(variant="exact")

    def start(self, case: str):
        x = np.array(self.trim.state, dtype=float)
        p = np.array(self.trim.input, dtype=float)  # actuator positions [delta_e, phi]
        if case == "open":
            p[0] += 0.002
            x[S.ETA1_DOT], x[S.ETA2_DOT], x[S.ETA3_DOT] = 0.05, 0.02, 0.01
        return x, p

    def next_input(self, case: str, x, p, h: float):
        """The actuator positions over the next interval and after it (the loop's controller)."""
        if case == "open":
            return p
        a = self.model.atmosphere_state(float(x[S.ALTITUDE]))[3]
        out = self.controller.evaluate(float(x[S.VELOCITY]) / a, float(x[S.PITCH_ANGLE] - x[S.ALPHA]),
                                       float(x[S.ALPHA]), float(x[S.PITCH_RATE]), float(x[S.ALTITUDE]),
                                       (float(x[S.ETA1]), float(x[S.ETA2]), float(x[S.ETA3])), 10.5, 0.0,
                                       phi_measured=float(p[1]))
        return np.array([step_exact(ELEVATOR, float(p[0]), out.elevator_cmd_rad, h).position,
                         step_exact(FUEL_AIR_RATIO, float(p[1]), out.fuel_air_ratio_cmd, h).position])


def run(setup: Setup, case: str, h: float, advance):
    """The states at the interval ends, the wall time of each interval's advance, the rejected
    steps and the evaluations; ``advance(x, u, h)`` -> (x_new, seconds, (rejected, evals))."""
    x, p = setup.start(case)
    n = int(round(DURATION_S[case] / h))
    xs = np.empty((n, x.size))
    walls = np.empty(n)
    rejected, evals = 0, 0
    for k in range(n):
        u = p.copy()
        x, walls[k], (rej, ev) = advance(x, u, h)
        rejected, evals = rejected + rej, evals + ev
        p = setup.next_input(case, x, u, h)
        xs[k] = x
    return xs, walls, rejected, evals


def pair_advance(setup: Setup, key: str, rtol: float):
    memory = [0.0]

    def advance(x, u, h):
        t0 = time.perf_counter()
        xn, memory[0], (_, rej, ev) = setup.model.advance_adaptive(x, u, h, rtol=rtol, h_try_s=memory[0],
                                                                   pair=key)
        return xn, time.perf_counter() - t0, (rej, ev)
    return advance


def reference_advance(setup: Setup):
    f = setup.model.derivatives

    def advance(x, u, h):
        sol = solve_ivp(f, (0.0, h), x, method="DOP853", args=(u,), rtol=REFERENCE_RTOL,
                        atol=REFERENCE_RTOL * SCALE)
        return sol.y[:, -1], 0.0, (0, sol.nfev)
    return advance


def efficiency(rows, key, case, h, target):
    """Evaluations pair ``key`` needs for the global error ``target`` (log-log interpolation)."""
    pts = sorted((r["error"], r["evals"]) for r in rows if r["pair"] == key and r["case"] == case
                 and r["h"] == h and r["error"] > 0.0)
    for (e0, n0), (e1, n1) in zip(pts[:-1], pts[1:]):
        if e0 <= target <= e1:
            w = (math.log(target) - math.log(e0)) / (math.log(e1) - math.log(e0))
            return math.exp(math.log(n0) + w * (math.log(n1) - math.log(n0)))
    return math.nan


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="intervals 0.02 and 0.1 s only")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per row (best kept)")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats {args.repeats} must be >= 1")
    intervals = (0.02, 0.1) if args.quick else INTERVALS_S
    setup = Setup()
    for key in PAIRS:  # load (or compile) the kernels before anything is timed
        run(setup, "open", 0.1, pair_advance(setup, key, 1e-8))
    rows = []
    print(f"{'pair':8s} {'case':5s} {'h [s]':>6s} {'rtol':>7s} {'evals':>8s} {'rejected':>8s} "
          f"{'error':>9s} {'us/interval':>11s}")
    for case in DURATION_S:
        for h in intervals:
            t0 = time.perf_counter()
            ref, _, _, ref_evals = run(setup, case, h, reference_advance(setup))
            print(f"# {case}, h = {h:g} s: reference DOP853 rtol {REFERENCE_RTOL:g}, {ref_evals} evaluations,"
                  f" {time.perf_counter() - t0:.1f} s")
            for key in PAIRS:
                for rtol in RTOLS:
                    best = None  # per interval, the fastest of the repeats (robust to a shared machine)
                    for _ in range(args.repeats):
                        xs, walls, rej, ev = run(setup, case, h, pair_advance(setup, key, rtol))
                        best = walls if best is None else np.minimum(best, walls)
                    best = float(np.mean(best))
                    err = float(np.max(np.abs(xs - ref) / SCALE))
                    rows.append({"pair": key, "case": case, "h": h, "rtol": rtol, "evals": ev,
                                 "rejected": rej, "error": err, "us": best * 1e6})
                    print(f"{key:8s} {case:5s} {h:6g} {rtol:7.0e} {ev:8d} {rej:8d} {err:9.2e} {best * 1e6:11.1f}")
    print("\nAt equal error (the error of dopri54 at rtol 1e-8): evaluations and wall time per pair")
    print(f"{'case':5s} {'h [s]':>6s} {'error':>9s} " + " ".join(f"{k + ' evals':>14s}" for k in PAIRS)
          + "  tsit54/dopri54 evals, us at rtol 1e-8")
    for case in DURATION_S:
        for h in intervals:
            dp = next(r for r in rows if r["pair"] == "dopri54" and r["case"] == case and r["h"] == h
                      and r["rtol"] == 1e-8)
            ts = next(r for r in rows if r["pair"] == "tsit54" and r["case"] == case and r["h"] == h
                      and r["rtol"] == 1e-8)
            need = [efficiency(rows, k, case, h, dp["error"]) for k in PAIRS]
            print(f"{case:5s} {h:6g} {dp['error']:9.2e} " + " ".join(f"{n:14.0f}" for n in need)
                  + f"  {ts['evals'] / dp['evals']:.3f}, {ts['us'] / dp['us']:.3f}")


if __name__ == "__main__":
    main()
