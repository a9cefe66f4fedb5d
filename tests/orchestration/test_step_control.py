"""Step controller units (no FMUs): acceptance, shrink after rejection, bounds, landing on stops."""
from __future__ import annotations

import math

import pytest
from hypothesis import given, strategies as st

from orchestration.step_control import (StepControlParams, StepController, next_stop, step_end, to_seconds,
                                        to_ticks, weighted_rms)


def test_accepts_at_or_below_one_and_rejects_above():
    c = StepController(StepControlParams())
    h = to_ticks(0.01)
    assert c.propose(0.5, h)[0] is True
    assert c.propose(1.0, h)[0] is True
    assert c.propose(1.0001, h)[0] is False


@given(err=st.floats(1.0000001, 1e6), h_s=st.floats(1e-4, 1.0))
def test_a_rejection_always_shrinks(err, h_s):
    c = StepController(StepControlParams())
    h = to_ticks(h_s)
    accepted, nxt = c.propose(err, h)
    assert not accepted
    assert nxt < h or nxt == c.h_min_ticks


@given(err=st.one_of(st.floats(0.0, 1e9), st.just(math.inf), st.just(math.nan)), h_s=st.floats(1e-4, 1.0))
def test_the_proposal_never_leaves_the_bounds(err, h_s):
    p = StepControlParams(h_min_s=1e-4, h_max_s=0.5, h_initial_s=1e-3)
    c = StepController(p)
    _, nxt = c.propose(err, to_ticks(h_s))
    assert to_ticks(p.h_min_s) <= nxt <= to_ticks(p.h_max_s)


def test_growth_and_shrink_are_limited():
    p = StepControlParams(grow_max=2.0, shrink_min=0.2, h_max_s=10.0)
    c = StepController(p)
    h = to_ticks(0.01)
    assert c.propose(0.0, h)[1] == 2 * h
    assert c.propose(1e-12, h)[1] == 2 * h
    assert c.propose(1e12, h)[1] == int(0.2 * h)
    assert c.propose(math.nan, h) == (False, int(0.2 * h))


def test_steps_land_exactly_on_stop_points():
    stops = [to_ticks(t) for t in (0.1, 0.25, 1.0)]
    t = 0
    visited = []
    while t < stops[-1]:
        t = next_stop(t, to_ticks(0.07), stops)
        visited.append(t)
    assert stops[0] in visited and stops[1] in visited and visited[-1] == stops[-1]
    assert to_seconds(visited[-1]) == 1.0


def test_a_step_just_short_of_a_stop_is_stretched_to_it_within_the_stretch_and_h_max():
    """The 1.1 rule: the stop within 1.1 h is taken; farther, or beyond h_max, the step is h;
    past the stop it is clipped; stretch 1 (the fixed-step master's) clips only."""
    t, stop = to_ticks(5.0), to_ticks(5.1)
    assert step_end(t, to_ticks(0.0988), stop, 1.1, to_ticks(0.1)) == stop
    assert step_end(t, to_ticks(0.0910), stop, 1.1, to_ticks(0.1)) == stop  # 0.1 <= 1.1 * 0.091
    assert step_end(t, to_ticks(0.0900), stop, 1.1, to_ticks(0.1)) == t + to_ticks(0.09)
    assert step_end(t, to_ticks(0.0988), stop, 1.1, to_ticks(0.095)) == t + to_ticks(0.0988)
    assert step_end(t, to_ticks(0.0988), stop, 1.0, to_ticks(0.1)) == t + to_ticks(0.0988)
    assert step_end(t, to_ticks(0.5), stop, 1.0) == step_end(t, to_ticks(0.5), stop, 1.1) == stop
    assert next_stop(t, to_ticks(0.0988), [to_ticks(1.0), stop], 1.1) == stop
    assert next_stop(stop, to_ticks(0.05), [to_ticks(1.0), stop], 1.1) == stop + to_ticks(0.05)


def test_ticks_are_exact_integers():
    assert to_ticks(0.1) * 3 == to_ticks(0.3)
    assert to_seconds(to_ticks(2200.0)) == 2200.0


def test_weighted_rms():
    assert weighted_rms([1e-6, 2e-6], [0.0, 0.0], rtol=0.0, atol=1e-6) == pytest.approx(math.sqrt(2.5))
    assert weighted_rms([], [], 1e-3, 1e-6) == 0.0


def test_weighted_rms_with_per_variable_tolerances():
    e, y = [1e-6, 2e-3], [0.0, 10.0]
    # variable 0 weighted by atol 1e-6 only, variable 1 by 1e-6 + 1e-4 * 10
    want = math.sqrt(((1e-6 / 1e-6) ** 2 + (2e-3 / (1e-6 + 1e-3)) ** 2) / 2)
    assert weighted_rms(e, y, rtol=[0.0, 1e-4], atol=[1e-6, 1e-6]) == pytest.approx(want, rel=1e-15)
    # a scalar and a list mix; equal per-variable values give the scalar result bit for bit
    assert weighted_rms(e, y, rtol=1e-4, atol=[1e-6, 1e-6]) == weighted_rms(e, y, 1e-4, 1e-6)
    with pytest.raises(ValueError, match="2 errors but 3 rtol"):
        weighted_rms(e, y, rtol=[1e-4] * 3, atol=1e-6)


@pytest.mark.parametrize("kw, match", [
    (dict(h_min_s=0.0), "h_min_s"),
    (dict(h_min_s=0.1, h_initial_s=0.01), "h_min_s <= h_initial_s"),
    (dict(rtol=0.0, atol=0.0), "not both 0"),
    (dict(safety=1.5), "safety=1.5"),
    (dict(shrink_min=1.0), "shrink_min=1.0"),
    (dict(stop_stretch=0.9), r"stop_stretch=0.9: allowed \[1, 2\] \(1: never stretch\)"),
    (dict(stop_stretch=2.5), "stop_stretch=2.5"),
])
def test_bad_parameters(kw, match):
    with pytest.raises(ValueError, match=match):
        StepControlParams(**kw)


def test_default_monitored_takes_the_states_no_jumping_signal_drives():
    """The rule of the default error norm on the loops of the shipped scenarios: plant ->
    (sensor ->) controller -> actuator -> plant monitors the plant's outputs only; the
    zero-dynamics loop (controller -> plant directly) still the plant's; every source only if
    every source feeds through."""
    from orchestration.step_control import default_monitored
    feed = {"controller.elevator_cmd_rad", "sensor.mach_meas"}.__contains__
    loop = [("actuator.elevator_rad", "plant.elevator_rad"), ("plant.mach", "sensor.mach"),
            ("sensor.mach_meas", "controller.mach"), ("actuator.elevator_rad", "controller.elevator_rad"),
            ("controller.elevator_cmd_rad", "actuator.elevator_cmd_rad")]
    assert default_monitored(loop, feed) == ["plant.mach"]
    zero_dynamics = [("controller.elevator_cmd_rad", "plant.elevator_rad"), ("plant.mach", "controller.mach")]
    assert default_monitored(zero_dynamics, feed) == ["plant.mach"]
    algebraic = [("controller.elevator_cmd_rad", "sensor.mach"), ("sensor.mach_meas", "controller.mach")]
    assert default_monitored(algebraic, feed) == ["controller.elevator_cmd_rad", "sensor.mach_meas"]
