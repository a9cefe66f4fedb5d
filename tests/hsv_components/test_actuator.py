"""Actuators (thesis Eq. 3.6-3.7, Table 2.1): exact step response, rate limit, position limit."""
from __future__ import annotations

import math
from dataclasses import replace

import pytest
from hypothesis import given, strategies as st
from scipy.integrate import solve_ivp

from hsv_components.control.actuator import (ELEVATOR, FUEL_AIR_RATIO, channel_derivative,
                                             limited_command, step_exact, step_exact_values)
from hsv_components.units import DEG


def test_first_order_step_response_is_exact():
    r = step_exact(ELEVATOR, 0.0, 10 * DEG, 0.05)
    assert r.position == pytest.approx(10 * DEG * (1 - math.exp(-20 * 0.05)), rel=1e-14)
    assert not r.position_saturated and not r.rate_limited
    r = step_exact(FUEL_AIR_RATIO, 0.2, 0.9, 0.3)
    assert r.position == pytest.approx(0.9 - 0.7 * math.exp(-3.0), rel=1e-14)


@given(x0=st.floats(-0.2, 0.2), u=st.floats(-0.5, 0.5), h1=st.floats(0.0, 0.5), h2=st.floats(0.0, 0.5),
       rate=st.sampled_from([math.inf, 0.5, 0.05]))
def test_two_steps_equal_one_step(x0, u, h1, h2, rate):
    """Exactness: stepping h1 then h2 equals stepping h1 + h2 (any step sizes, with rate limits)."""
    ch = replace(ELEVATOR, rate_limit=rate)
    a = step_exact(ch, step_exact(ch, x0, u, h1).position, u, h2).position
    b = step_exact(ch, x0, u, h1 + h2).position
    assert a == pytest.approx(b, abs=1e-12)


@given(x0=st.floats(-0.3, 0.3), u=st.floats(-0.6, 0.6), h=st.floats(0.0, 0.5),
       rate=st.sampled_from([math.inf, 0.5, 0.05]))
def test_the_tuple_step_is_the_step(x0, u, h, rate):
    """The FMU's step (step_exact_values, a plain tuple) gives exactly step_exact's fields:
    the lag, the rate limit and the position limit."""
    ch = replace(ELEVATOR, rate_limit=rate)
    r = step_exact(ch, x0, u, h)
    assert step_exact_values(ch, x0, u, h) == (r.position, r.rate, r.position_saturated, r.rate_limited)
    with pytest.raises(ValueError, match="step_s=-0.1 must be >= 0"):
        step_exact_values(ch, x0, u, -0.1)


def test_rate_limited_slope_equals_the_limit_and_matches_the_ode():
    ch = replace(ELEVATOR, rate_limit=30 * DEG)
    r = step_exact(ch, -10 * DEG, 10 * DEG, 0.2)
    assert r.rate_limited
    assert r.position == pytest.approx(-10 * DEG + 30 * DEG * 0.2, rel=1e-14)  # still on the limit
    assert r.rate == pytest.approx(30 * DEG)
    sol = solve_ivp(lambda t, x: [channel_derivative(ch, x[0], 10 * DEG)], (0, 1.0), [-10 * DEG],
                    rtol=1e-12, atol=1e-14, max_step=1e-3)
    assert step_exact(ch, -10 * DEG, 10 * DEG, 1.0).position == pytest.approx(sol.y[0, -1], abs=1e-9)


def test_position_limit_is_reported_and_never_exceeded():
    r = step_exact(ELEVATOR, 14 * DEG, 40 * DEG, 10.0)
    assert r.position_saturated
    assert r.position <= 15 * DEG
    assert r.position == pytest.approx(15 * DEG, rel=1e-9)
    assert limited_command(FUEL_AIR_RATIO, 0.05) == (0.1, True)
    assert limited_command(FUEL_AIR_RATIO, 0.5) == (0.5, False)


@pytest.mark.parametrize("call, match", [
    (lambda: step_exact(ELEVATOR, 0.0, float("nan"), 0.1), "command is NaN"),
    (lambda: step_exact(ELEVATOR, 0.0, 0.1, -0.1), "step_s=-0.1 must be >= 0"),
    (lambda: replace(ELEVATOR, bandwidth_rad_s=0.0), "bandwidth_rad_s=0.0"),
    (lambda: replace(ELEVATOR, rate_limit=-1.0), "rate_limit=-1.0"),
])
def test_bad_actuator_inputs(call, match):
    with pytest.raises(ValueError, match=match):
        call()
