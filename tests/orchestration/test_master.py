"""The master on closed-form test slaves (``slaves/``): accuracy against the analytic solution,
rollback, Discard handling, exact landing on stop points, exchange schemes, set-up errors and
reproducibility.

The loop: the lag x' = -a x + b u (no feedthrough) and the gain y = r - k u (direct
feedthrough), connected ``lag.x -> gain.u`` and ``gain.y -> lag.u``.  With r = 0 the continuous
closed loop is x' = -(a + b k) x, so x(t) = x0 exp(-(a + b k) t); after a step of r to r1 at
t_e, x relaxes to b r1 / (a + b k) with the same rate.  The co-simulation's zero-order hold
makes it first order in the communication step.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from orchestration.fmi_binding import FmuInstance
from orchestration.master import Connection, Master, MasterError, MasterOptions, RunStopped
from orchestration.step_control import StepControlParams, to_seconds, to_ticks

pytestmark = pytest.mark.integration

A, B, K, X0 = 1.0, 1.0, 2.0, 1.0
RATE = A + B * K
LOOP = (Connection("lag", "x", "gain", "u"), Connection("gain", "y", "lag", "u"))


def analytic_x(t, r_steps=()):
    """x(t) of the continuous loop with r stepped to r1 at t_e for each (t_e, r1), in order."""
    t = np.asarray(t, dtype=float)
    out = np.empty_like(t)
    for n, ti in enumerate(t):
        x, t0, r = X0, 0.0, 0.0
        for te, r1 in r_steps:
            if te >= ti:
                break
            x_inf = B * r / RATE
            x = x_inf + (x - x_inf) * math.exp(-RATE * (te - t0))
            t0, r = te, r1
        x_inf = B * r / RATE
        out[n] = x_inf + (x - x_inf) * math.exp(-RATE * (ti - t0))
    return out


def make_master(slave_fmus, *, mode="variable", exchange="gauss_seidel", fixed_step_s=0.01,
                lag="lag", discard_above_s=0.0, monitored=(), restart_at_events=True, tolerances=None,
                error_estimates=None, **step_control) -> Master:
    sc = dict(h_min_s=1e-5, h_max_s=0.1, h_initial_s=1e-3, rtol=1e-4, atol=1e-6)
    sc.update(step_control)
    instances = [FmuInstance("lag", str(slave_fmus[lag])), FmuInstance("gain", str(slave_fmus["gain"]))]
    opts = MasterOptions(mode=mode, exchange=exchange, fixed_step_s=fixed_step_s,
                         step_control=StepControlParams(**sc), monitored=tuple(monitored),
                         restart_at_events=restart_at_events, tolerances=dict(tolerances or {}),
                         error_estimates=dict(error_estimates or {}))
    try:
        m = Master(instances, LOOP, opts)
        m.initialize({"lag": {"a_1_s": A, "b_1_s": B, "x0": X0, "discard_above_s": discard_above_s},
                      "gain": {"k": K}})
    except BaseException:
        for i in instances:
            i.close()
        raise
    return m


def run_loop(master: Master, stop_s=2.0, interval_s=0.1, events=(), columns=("lag.x", "gain.y")):
    """Run to ``stop_s`` with rows on the output grid; ``events`` = ((t_s, r), ...) on gain.r.
    Returns (t, values (n, len(columns)), steps: list of (t_end_ticks, h_ticks))."""
    read = master.reader(list(columns))
    n_out = int(round(stop_s / interval_s))
    grid = [k * interval_s for k in range(1, n_out + 1)]
    grid_ticks = [to_ticks(t) for t in grid]
    pending = sorted(events)
    rows_t, rows, steps = [0.0], [read()], []

    def before(t_s):
        while pending and to_ticks(pending[0][0]) <= to_ticks(t_s):
            master.set_input("gain", "r", pending.pop(0)[1])

    def on_step(t_s, h_s, accepted):
        steps.append((master.t_ticks, to_ticks(h_s)))
        if grid_ticks and master.t_ticks == grid_ticks[0]:
            grid_ticks.pop(0)
            rows_t.append(grid.pop(0))
            rows.append(read())

    master.run(stop_s, stops_s=grid, events_s=[e[0] for e in events], on_step=on_step, before_step=before)
    return np.array(rows_t), np.array(rows), steps


def max_error(slave_fmus, events=(), **kw) -> float:
    m = make_master(slave_fmus, **kw)
    try:
        t, y, _ = run_loop(m, events=events)
    finally:
        m.terminate()
    return float(np.max(np.abs(y[:, 0] - analytic_x(t, events))))


# ---------------------------------------------------------------------------------------
def test_the_error_falls_with_the_tolerance_in_variable_mode(slave_fmus):
    """Error per step of a first-order scheme: the local error ~ h^2 is held at the tolerance, so
    h ~ sqrt(tol) and the global error ~ h ~ sqrt(tol): a factor ~10 over two decades."""
    errs = [max_error(slave_fmus, rtol=tol, atol=tol) for tol in (1e-3, 1e-4, 1e-5)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-3
    assert errs[0] / errs[2] > 5.0


def _steps_and_error(slave_fmus, **kw):
    m = make_master(slave_fmus, **kw)
    try:
        t, y, steps = run_loop(m)
        return len(steps), float(np.max(np.abs(y[:, 0] - analytic_x(t, ()))))
    finally:
        m.terminate()


def test_per_variable_tolerances_weight_each_monitored_variable(slave_fmus):
    """Monitoring lag.x and gain.y with a loose default: a tight atol on lag.x alone takes more
    steps and a smaller error; a tolerance equal to the default changes nothing (bit for bit)."""
    mon = ("lag.x", "gain.y")
    loose = dict(monitored=mon, rtol=0.0, atol=1e-3)
    n_loose, e_loose = _steps_and_error(slave_fmus, **loose)
    n_tight, e_tight = _steps_and_error(slave_fmus, tolerances={"lag.x": (None, 1e-6)}, **loose)
    assert n_tight > 3 * n_loose
    assert e_tight < e_loose / 5
    same = _steps_and_error(slave_fmus, tolerances={"lag.x": (0.0, 1e-3), "gain.y": (None, None)}, **loose)
    assert same == (n_loose, e_loose)


@pytest.mark.parametrize("tolerances, match", [
    ({"gain.u": (None, 1e-6)}, r"tolerances for \['gain.u'\]: not monitored"),
    ({"lag.x": (None, -1.0)}, r"tolerances\['lag.x'\].atol=-1.0: allowed a finite number >= 0"),
    ({"lag.x": (0.0, 0.0)}, r"rtol and atol cannot both be 0"),
    ({"lag.x": 1e-6}, r"needs a pair \(rtol, atol\)"),
])
def test_bad_per_variable_tolerances(slave_fmus, tolerances, match):
    with pytest.raises(MasterError, match=match):
        make_master(slave_fmus, monitored=("lag.x",), tolerances=tolerances, rtol=0.0, atol=1e-6)


@pytest.mark.parametrize("exchange", ["gauss_seidel", "jacobi"])
def test_the_error_falls_with_the_step_in_fixed_mode(slave_fmus, exchange):
    hs = (0.04, 0.02, 0.01)
    errs = [max_error(slave_fmus, mode="fixed", exchange=exchange, fixed_step_s=h) for h in hs]
    assert errs[0] > errs[1] > errs[2]
    for e1, e2 in zip(errs[:-1], errs[1:]):
        assert 1.6 < e1 / e2 < 2.4  # first order in h (zero-order hold)


def test_gauss_seidel_and_jacobi_both_work_and_differ(slave_fmus):
    """Jacobi adds one step of delay on the gain's path (its output still holds the previous
    input when the lag reads it), so at the same step it is less accurate than Gauss--Seidel."""
    gs = max_error(slave_fmus, mode="fixed", exchange="gauss_seidel", fixed_step_s=0.01)
    ja = max_error(slave_fmus, mode="fixed", exchange="jacobi", fixed_step_s=0.01)
    assert gs < 0.02 and ja < 0.04
    assert gs < ja
    for exchange in ("gauss_seidel", "jacobi"):  # the norm over both coupling variables (the
        # default monitors lag.x only: gain.y feeds through), which sees Jacobi's extra delay
        assert max_error(slave_fmus, exchange=exchange, rtol=1e-5, atol=1e-5, monitored=("gain.y", "lag.x")) < 2e-3


def test_the_exchange_order_steps_the_lag_before_the_feedthrough_gain(slave_fmus):
    m = make_master(slave_fmus, mode="fixed")
    try:
        assert m.order == ["lag", "gain"]
    finally:
        m.terminate()


# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["variable", "variable_embedded"])
def test_a_rejected_step_restores_every_fmu_exactly(slave_fmus, mode):
    """A run with rejections equals, bit for bit, a replay of its accepted steps without them.

    An accepted step H of the variable mode keeps the result of its two halves; the replay
    takes exactly those halves (H // 2 and H - H // 2 ticks) as plain steps; an accepted step
    of the embedded mode is the one step H.  Every output of both FMUs, the lag's step counter
    included, must agree at every accepted step: any state left over from a rejected attempt
    or from the discarded full step would show."""
    pieces = (lambda h: (h // 2, h - h // 2)) if mode == "variable" else (lambda h: (h,))
    cols = ("lag.x", "lag.t_end_s", "lag.steps", "gain.y")
    m = make_master(slave_fmus, mode=mode, h_initial_s=0.1, h_max_s=0.1, rtol=1e-6, atol=1e-6)
    try:
        read = m.reader(list(cols))
        seen = []
        m.run(1.0, on_step=lambda t, h, ok: seen.append((to_ticks(h), read())))
        assert m.stats.rejected_steps > 0
    finally:
        m.terminate()
    r = make_master(slave_fmus, mode="fixed")
    try:
        read = r.reader(list(cols))
        for h, values in seen:
            for piece in pieces(h):
                r.advance(to_seconds(piece))
            assert read() == values
        assert r.t_ticks == to_ticks(1.0)
    finally:
        r.terminate()


@pytest.mark.parametrize("exchange, monitored, expected", [
    ("gauss_seidel", (), ["lag"]),
    ("gauss_seidel", ("gain.y",), ["lag", "gain"]),  # the gain takes the lag's end-of-step x
    ("jacobi", (), ["lag"]),
    ("jacobi", ("gain.y",), ["gain"]),  # every input from the start of the step
])
def test_the_estimate_steps_only_what_the_monitored_values_depend_on(slave_fmus, exchange, monitored,
                                                                     expected):
    m = make_master(slave_fmus, exchange=exchange, monitored=monitored)
    try:
        assert [e[0].name for e in m._estimate_steps] == expected
    finally:
        m.terminate()


@pytest.mark.parametrize("exchange, monitored", [("gauss_seidel", ()), ("gauss_seidel", ("gain.y", "lag.x")),
                                                 ("jacobi", ())])
def test_the_reduced_estimate_gives_the_results_of_the_full_one_bit_for_bit(slave_fmus, exchange, monitored):
    """Leaving out of the Richardson full step the FMUs the monitored values do not depend on
    changes nothing: same steps, same rejections, same values (with an event and rejections)."""
    out = []
    for reduced in (True, False):
        m = make_master(slave_fmus, exchange=exchange, monitored=monitored, h_initial_s=0.1, rtol=1e-6,
                        atol=1e-6)
        try:
            if not reduced:
                m._estimate_steps = list(m._steps_in_order)
            t, y, steps = run_loop(m, events=((0.55, 1.0),), columns=("lag.x", "gain.y", "lag.steps"))
            gain_in_estimate = any(e[0].name == "gain" for e in m._estimate_steps)
            out.append((y, steps, m.stats.rejected_steps, m.stats.do_steps["gain"], gain_in_estimate))
        finally:
            m.terminate()
    (y1, s1, r1, g1, e1), (y2, s2, r2, g2, _) = out
    assert r1 > 0 and np.array_equal(y1, y2) and s1 == s2 and r1 == r2
    assert e1 == bool(monitored) and (g1 == g2 if e1 else g1 < g2)


@pytest.mark.parametrize("exchange, expected", [("gauss_seidel", ["lag"]), ("jacobi", [])])
def test_the_lag_shares_its_first_half_step_under_gauss_seidel(slave_fmus, exchange, expected):
    m = make_master(slave_fmus, exchange=exchange)
    try:
        assert m.shared_first_half({"lag", "gain"}) == expected
        # the gain takes the lag's output within the step: never shared
        assert "gain" not in m.shared_first_half({"gain"})
    finally:
        m.terminate()


def test_the_shared_first_half_changes_the_estimate_only_by_the_slaves_rounding(slave_fmus):
    """The lag steps exactly (x(t + h) from the exponential), so its full step taken as two
    halves with the input held is the full step to rounding: the same accepted steps and the
    same results to 1e-12, for two thirds of the lag's doSteps' length."""
    out = []
    for share in (True, False):
        m = make_master(slave_fmus, h_initial_s=0.1, rtol=1e-6, atol=1e-6)
        try:
            if not share:
                m._shared_first_half, m._halves_first = frozenset(), list(m._steps_in_order)
            t, y, steps = run_loop(m, events=((0.55, 1.0),))
            out.append((y, steps, m.stats.rejected_steps, m.stats.do_steps["lag"]))
        finally:
            m.terminate()
    (y1, s1, r1, n1), (y2, s2, r2, n2) = out
    assert s1 == s2 and r1 == r2 > 0
    assert np.allclose(y1, y2, rtol=1e-12, atol=1e-14)
    assert n1 == n2  # three lag steps per attempt either way (half + half + half, or full + half + half)


def test_the_step_doubling_estimate_tracks_the_true_local_error(slave_fmus):
    """Richardson: full step minus two halves, over (2^1 - 1), is the local error of the halves
    to leading order.  On this loop the accepted steps therefore keep the global error below a
    small multiple of the tolerance times the number of steps."""
    m = make_master(slave_fmus, rtol=0.0, atol=1e-5)
    try:
        t, y, steps = run_loop(m)
    finally:
        m.terminate()
    err = np.max(np.abs(y[:, 0] - analytic_x(t)))
    assert err < 1e-5 * len(steps)


# ---------------------------------------------------------------------------------------
# variable_embedded: one pass, the lag's own estimate (coupling_error_x)
def test_the_error_falls_with_the_tolerance_in_embedded_mode(slave_fmus):
    """The same first-order behaviour as Richardson: global error ~ sqrt(tol).  It propagates
    the single step whose error it estimates, where Richardson keeps the more accurate halves:
    measured 1.4x Richardson's steps and error at each tolerance (1.0e-3 against 7.1e-4 at 1e-5)."""
    errs = [max_error(slave_fmus, mode="variable_embedded", rtol=tol, atol=tol) for tol in (1e-3, 1e-4, 1e-5)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 2e-3
    assert errs[0] / errs[2] > 5.0


def test_the_embedded_estimate_is_the_true_local_error_to_leading_order(slave_fmus):
    """One Gauss-Seidel step of h from x0 (r = 0): the lag holds u0 = -k x0, the continuous
    loop is x0 exp(-(a + b k) h).  The lag's estimate for the u set after the step (the gain's
    new output) must match the true local error x_exact - x_cosim, to leading order in h."""
    ratios = []
    for h in (0.02, 0.005):
        m = make_master(slave_fmus, mode="fixed")
        try:
            m.advance(h)
            x1 = m.instances["lag"].get_value("x")
            m.set_input("lag", "u", m.instances["gain"].get_value("y"))
            est = m.instances["lag"].get_value("coupling_error_x")
        finally:
            m.terminate()
        true = X0 * math.exp(-RATE * h) - x1
        ratios.append(est / true)
    assert abs(ratios[1] - 1.0) < abs(ratios[0] - 1.0) < 0.1
    assert abs(ratios[1] - 1.0) < 0.03


@pytest.mark.parametrize("mode", ["variable", "variable_embedded"])
def test_stretching_to_the_rows_saves_the_sliver_steps_and_keeps_the_accuracy(slave_fmus, mode):
    """A proposal just under the row interval costs two steps per row without the stretch (the
    step and a sliver); with the 1.1 rule it lands on the row.  Same rows, fewer steps, no
    sliver, the error within the same bound, every row exactly on the grid."""
    out = {}
    for stretch in (1.0, 1.1):
        m = make_master(slave_fmus, mode=mode, rtol=1e-3, atol=1e-3, h_max_s=0.1, stop_stretch=stretch)
        try:
            t, y, steps = run_loop(m, stop_s=4.0)
        finally:
            m.terminate()
        assert len(t) == 41 and np.array_equal(t, np.arange(41) * 0.1)
        # the smallest step after the start-up ramp (1, 2, 4, 8, 16 ms): the slivers
        out[stretch] = (len(steps), min(h for _, h in steps[5:]), float(np.max(np.abs(y[:, 0] - analytic_x(t)))))
    (n_clip, h_clip, e_clip), (n_str, h_str, e_str) = out[1.0], out[1.1]
    # measured: Richardson 61 -> 60 steps, smallest 3.3 -> 3.8 ms; embedded 69 -> 67, 0.2 -> 7.1 ms
    assert n_str < n_clip and h_str > h_clip
    assert e_str < 1.1 * e_clip


def test_the_embedded_mode_takes_one_pass_per_accepted_step(slave_fmus):
    m = make_master(slave_fmus, mode="variable_embedded", rtol=1e-4, atol=1e-6)
    try:
        run_loop(m)
        st = m.stats
    finally:
        m.terminate()
    assert st.do_steps["lag"] == st.do_steps["gain"] == st.accepted_steps + st.rejected_steps + st.discards
    v = make_master(slave_fmus, mode="variable", rtol=1e-4, atol=1e-6)
    try:
        run_loop(v)
        assert v.stats.do_steps["gain"] == 2 * (v.stats.accepted_steps + v.stats.rejected_steps)
    finally:
        v.terminate()


@pytest.mark.parametrize("kw, match", [
    (dict(monitored=("gain.y",)), r"mode='variable_embedded': monitored gain.y: its error estimate "
                                  r"'gain.coupling_error_y' does not exist \(gain has no Real output "
                                  r"'coupling_error_y'\); name an output"),
    (dict(error_estimates={"lag.x": "lag.steps"}), r"its error estimate 'lag.steps' does not exist"),
    (dict(error_estimates={"gain.y": "lag.coupling_error_x"}), r"error_estimates for \['gain.y'\]: not monitored"),
])
def test_bad_error_estimates_are_refused_with_the_variable(slave_fmus, kw, match):
    instances = [FmuInstance("lag", str(slave_fmus["lag"])), FmuInstance("gain", str(slave_fmus["gain"]))]
    try:
        with pytest.raises(MasterError, match=match):
            Master(instances, LOOP, MasterOptions(mode="variable_embedded", monitored=kw.get("monitored", ()),
                                                  error_estimates=kw.get("error_estimates", {})))
    finally:
        for i in instances:
            i.close()


def test_error_estimates_outside_the_embedded_mode_are_refused():
    with pytest.raises(MasterError, match=r"error_estimates=.*only for mode 'variable_embedded' \(mode is "
                                          r"'variable'\)"):
        MasterOptions(mode="variable", error_estimates={"lag.x": "lag.coupling_error_x"})


def test_the_embedded_mode_refuses_a_slave_that_cannot_save_its_state(slave_fmus):
    lag = FmuInstance("lag", str(slave_fmus["lag_no_state"]))
    gain = FmuInstance("gain", str(slave_fmus["gain"]))
    try:
        with pytest.raises(MasterError, match=r"mode='variable_embedded' needs rollback"):
            Master([lag, gain], LOOP, MasterOptions(mode="variable_embedded"))
    finally:
        lag.close()
        gain.close()


# ---------------------------------------------------------------------------------------
def test_a_slave_that_discards_long_steps_makes_the_master_shrink_and_succeed(slave_fmus):
    m = make_master(slave_fmus, discard_above_s=0.01, h_initial_s=0.05, rtol=1e-3, atol=1e-3)
    try:
        t, y, steps = run_loop(m)
        st = m.stats
    finally:
        m.terminate()
    assert st.discards > 0
    # the lag takes the estimate's full step as two halves (shared_first_half): a macro step
    # may be twice what it accepts
    assert st.largest_step_s <= 0.02
    assert t[-1] == 2.0
    assert np.max(np.abs(y[:, 0] - analytic_x(t))) < 0.02


def test_a_slave_that_always_discards_stops_the_run_at_h_min_with_its_reason(slave_fmus):
    m = make_master(slave_fmus, discard_above_s=1e-7, h_min_s=1e-5, h_initial_s=1e-3)
    try:
        with pytest.raises(RunStopped) as info:
            run_loop(m)
        assert m.t_ticks == 0  # nothing was accepted, the FMUs are back at the start
        assert m.instances["lag"].get_value("steps") == 0
    finally:
        m.terminate()
    reason = info.value.reason
    assert "at the smallest step 1e-05 s" in reason
    assert "longer than discard_above_s=1e-07 s" in reason  # the FMU's own logged words


def test_a_discard_in_fixed_mode_stops_the_run_with_the_reason(slave_fmus):
    m = make_master(slave_fmus, mode="fixed", fixed_step_s=0.02, discard_above_s=0.01)
    try:
        with pytest.raises(RunStopped, match=r"fmi2Discard at t=0 s \(fixed step 0.02 s\): lag: lag: step "
                                              r"0.02 s at t=0.0 s is longer than"):
            run_loop(m)
        # each FMU's messages reach its own instance (fmpy's logger proxy sent every message to
        # the FmuInstance created last: here the gain)
        assert [text for _, text in m.instances["lag"].messages] == [
            "lag: step 0.02 s at t=0.0 s is longer than discard_above_s=0.01 s"]
        assert m.instances["gain"].messages == []
    finally:
        m.terminate()


# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["fixed", "variable", "variable_embedded", "variable_no_rollback"])
def test_steps_land_exactly_on_events_output_points_and_the_stop_time(slave_fmus, mode):
    """Stop points that no step size divides: an event at 0.123456789 s, 1/3 s (not a whole
    number of ticks: rounded to the nearest), output points every 0.1 s, the stop at 1.7 s."""
    lag = "lag_no_state" if mode == "variable_no_rollback" else "lag"
    m = make_master(slave_fmus, mode=mode, lag=lag, fixed_step_s=0.03)
    starts = []
    try:
        t_event, t_third = 0.123456789, 1.0 / 3.0
        read = m.reader(["lag.t_end_s"])
        ends, fmu_ends = [], []

        def on_step(t_s, h_s, ok):
            ends.append(m.t_ticks)
            fmu_ends.append(read()[0])

        grid = [k / 10 for k in range(1, 18)]
        m.run(1.7, stops_s=[t_event, t_third] + grid, on_step=on_step, before_step=starts.append)
    finally:
        m.terminate()
    for stop in [t_event, t_third] + grid:
        assert to_ticks(stop) in ends
    assert ends[-1] == to_ticks(1.7) == 1_700_000_000
    assert to_seconds(to_ticks(t_event)) in starts  # an event is applied at its exact time
    assert all(b > a for a, b in zip(ends, ends[1:]))
    # the FMU's own clock is the master's tick time to rounding (t + h in floating point)
    assert fmu_ends == pytest.approx([to_seconds(e) for e in ends], rel=1e-15, abs=1e-15)


@pytest.mark.parametrize("restart", [True, False])
def test_the_variable_step_restarts_at_h_initial_after_an_event(slave_fmus, restart):
    m = make_master(slave_fmus, h_initial_s=1e-3, rtol=1e-3, atol=1e-3, restart_at_events=restart)
    try:
        _, _, steps = run_loop(m, events=((0.55, 1.0),))
    finally:
        m.terminate()
    first_after = next(h for end, h in steps if end > to_ticks(0.55))
    if restart:
        assert first_after == to_ticks(1e-3)
    else:
        assert first_after > 10 * to_ticks(1e-3)


def test_a_step_of_the_input_at_an_event_is_tracked(slave_fmus):
    events = ((0.55, 1.0), (1.25, -0.5))
    assert max_error(slave_fmus, events=events, rtol=1e-5, atol=1e-5) < 1e-3
    assert max_error(slave_fmus, events=events, mode="fixed", fixed_step_s=0.03) < 0.05


# ---------------------------------------------------------------------------------------
def test_an_algebraic_loop_of_two_feedthrough_gains_is_an_error_naming_the_variables(slave_fmus):
    g1, g2 = FmuInstance("g1", str(slave_fmus["gain"])), FmuInstance("g2", str(slave_fmus["gain"]))
    try:
        with pytest.raises(MasterError, match=r"algebraic loop of direct feedthrough between \['g1', 'g2'\]")  \
                as info:
            Master([g1, g2], [Connection("g1", "y", "g2", "u"), Connection("g2", "y", "g1", "u")],
                   MasterOptions(mode="fixed"))
        assert "g1.y -> g2.u" in str(info.value) and "g2.y -> g1.u" in str(info.value)
    finally:
        g1.close()
        g2.close()


def test_variable_mode_refuses_a_slave_that_cannot_save_its_state(slave_fmus):
    lag = FmuInstance("lag", str(slave_fmus["lag_no_state"]))
    gain = FmuInstance("gain", str(slave_fmus["gain"]))
    try:
        with pytest.raises(MasterError, match=r"component 'lag' cannot save its state \(canGetAndSetFMUstate="
                                              r"false\): mode='variable' needs rollback; use "
                                              r"'variable_no_rollback'"):
            Master([lag, gain], LOOP, MasterOptions(mode="variable"))
    finally:
        lag.close()
        gain.close()


def test_variable_no_rollback_accepts_a_slave_that_cannot_save_its_state(slave_fmus):
    err = max_error(slave_fmus, mode="variable_no_rollback", lag="lag_no_state", rtol=1e-4, atol=1e-4)
    assert err < 5e-3
    m = make_master(slave_fmus, mode="variable_no_rollback", lag="lag_no_state")
    try:
        run_loop(m)
        assert m.stats.rejected_steps == 0
        assert m.stats.fmu_times_s["lag"]["state_s"] == 0.0  # never saved, never restored
    finally:
        m.terminate()


@pytest.mark.parametrize("kw, match", [
    (dict(monitored=("nobody.x",)), "monitored variable 'nobody.x': no component 'nobody'"),
    (dict(monitored=("lag.steps",)), r"lag.steps is Integer; only Real variables are exchanged"),
])
def test_bad_monitored_variables(slave_fmus, kw, match):
    with pytest.raises(MasterError, match=match):
        make_master(slave_fmus, **kw)


def test_run_before_initialize_is_refused(slave_fmus):
    instances = [FmuInstance("lag", str(slave_fmus["lag"])), FmuInstance("gain", str(slave_fmus["gain"]))]
    m = Master(instances, LOOP, MasterOptions(mode="fixed"))
    try:
        with pytest.raises(RuntimeError, match=r"call initialize\(\) first"):
            m.run(1.0)
    finally:
        m.terminate()


# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["fixed", "variable", "variable_embedded", "variable_no_rollback"])
def test_reruns_are_bit_identical(slave_fmus, mode):
    lag = "lag_no_state" if mode == "variable_no_rollback" else "lag"
    out = []
    for _ in range(2):
        m = make_master(slave_fmus, mode=mode, lag=lag, fixed_step_s=0.03)
        try:
            t, y, steps = run_loop(m, events=((0.55, 1.0),))
            out.append((t, y, steps, m.stats.accepted_steps, m.stats.rejected_steps))
        finally:
            m.terminate()
    (t1, y1, s1, a1, r1), (t2, y2, s2, a2, r2) = out
    assert np.array_equal(t1, t2) and np.array_equal(y1, y2)
    assert s1 == s2 and (a1, r1) == (a2, r2)


def test_the_batched_reader_returns_what_single_reads_return(slave_fmus):
    m = make_master(slave_fmus, mode="fixed")
    try:
        for _ in range(25):
            m.advance(0.01)
        cols = ["lag.steps", "gain.y", "lag.x", "lag.t_end_s", "gain.k", "lag.u"]
        values = m.reader(cols)()
        single = [float(m.instances[c.split(".")[0]].get_value(c.split(".")[1])) for c in cols]
        assert values == single
        assert values[0] == 25.0
    finally:
        m.terminate()


def test_fmu_time_is_booked_per_fmu_and_the_rest_to_the_master(slave_fmus):
    m = make_master(slave_fmus)
    try:
        run_loop(m)
        st = m.stats
    finally:
        m.terminate()
    assert set(st.time_in_fmus_s) == {"lag", "gain"}
    for name in ("lag", "gain"):
        parts = st.fmu_times_s[name]
        assert parts["do_step_s"] > 0.0 and parts["state_s"] > 0.0 and parts["get_set_s"] > 0.0
        assert st.time_in_fmus_s[name] == pytest.approx(sum(parts.values()), rel=1e-12)
    # every accepted or rejected step costs three steps of the lag (full, two halves), and two
    # of the gain: the monitored lag.x does not depend on the gain's step within the step
    assert st.do_steps["lag"] == 3 * (st.accepted_steps + st.rejected_steps)
    assert st.do_steps["gain"] == 2 * (st.accepted_steps + st.rejected_steps)
    assert 0.0 < st.master_time_s < st.wall_time_s
    assert st.to_dict()["master_time_fraction"] == pytest.approx(st.master_time_s / st.wall_time_s)


def test_fixed_mode_never_touches_the_fmu_state(slave_fmus):
    m = make_master(slave_fmus, mode="fixed")
    try:
        run_loop(m)
        assert all(v["state_s"] == 0.0 for v in m.stats.fmu_times_s.values())
        assert m.stats.do_steps == {"lag": 200, "gain": 200}
    finally:
        m.terminate()
