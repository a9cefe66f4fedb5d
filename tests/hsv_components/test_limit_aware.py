"""The limit-aware IMC's parts: the observer, the governor, the direct step-1 solve, the whole law.

Library level (no FMI); the FMU is tested in tests/fmus/test_imc_controller_fmu.py, the
closed loop through the master in tests/orchestration/test_manoeuvres.py.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from hsv_components.control.imc import scenario_trims
from hsv_components.control.governor import CommandGovernor, GovernorFlag, GovernorSettings
from hsv_components.control.imc import ImcController
from hsv_components.control.limit_aware import (LimitAwareImc, LimitFlag, Measurement,
                                                build_controller)
from hsv_components.control.observer import DisturbanceObserver
from hsv_components.operating_points.trim import trim
from hsv_components.physics.truth_model import TruthModel
from hsv_components.units import DEG, FT


# ---------------------------------------------------------------------------------------------
# observer
def test_observer_first_order_hold_is_exact_for_a_linear_input():
    """xi_dot = -l xi + w(t), w linear over the step: the closed form equals a fine RK4."""
    obs = DisturbanceObserver((0.7, 1.3, 3.0))
    xi0 = [0.2, -0.1, 0.05]
    y0, f0 = (8.9, 0.001, 0.002), (0.01, -0.02, 0.3)
    y1, f1 = (8.95, 0.003, -0.001), (0.03, 0.01, -0.2)
    h = 0.37
    got = obs.advance(xi0, y0, f0, y1, f1, h)

    def w(i, t):
        lam = obs.bandwidths_1_s[i]
        a, b = f0[i] + lam * y0[i], f1[i] + lam * y1[i]
        return a + (b - a) * t / h

    for i in range(3):
        lam, x, n = obs.bandwidths_1_s[i], xi0[i], 4000
        dt = h / n
        for k in range(n):
            t = k * dt
            k1 = -lam * x + w(i, t)
            k2 = -lam * (x + 0.5 * dt * k1) + w(i, t + 0.5 * dt)
            k3 = -lam * (x + 0.5 * dt * k2) + w(i, t + 0.5 * dt)
            k4 = -lam * (x + dt * k3) + w(i, t + dt)
            x += dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        assert got[i] == pytest.approx(x, rel=1e-12, abs=1e-14)


def test_observer_estimates_a_constant_mismatch_with_its_bandwidth():
    """y_dot = f + d with constant d: d_hat = L (y - xi) follows d as 1 - exp(-l t)."""
    lam = (0.5, 0.5, 2.0)
    obs = DisturbanceObserver(lam)
    d = (1e-3, -2e-4, 0.05)
    f = (0.0, 0.0, 0.0)
    y = [8.9, 0.0, 0.0]
    xi = obs.initial_state(y, f, "zero")  # no mismatch known at the start
    h, t = 0.01, 0.0
    for _ in range(200):  # 2 s
        y1 = [y[i] + h * (f[i] + d[i]) for i in range(3)]
        xi = obs.advance(xi, y, f, y1, f, h)
        y, t = y1, t + h
    est = obs.estimate(xi, y)
    for i in range(3):
        assert est[i] == pytest.approx(d[i] * (1.0 - math.exp(-lam[i] * t)), rel=1e-9)


def test_observer_steady_start_and_bad_settings():
    obs = DisturbanceObserver()
    xi = obs.initial_state((8.9, 0.0, 0.0), (0.01, -0.002, 0.3), "steady")
    assert obs.estimate(xi, (8.9, 0.0, 0.0)) == pytest.approx((-0.01, 0.002, -0.3), rel=1e-12)
    with pytest.raises(ValueError, match=r"bandwidths_1_s=\(0.5, 0.0, 2.0\)"):
        DisturbanceObserver((0.5, 0.0, 2.0))
    with pytest.raises(ValueError, match="observer init mode='warm' is not allowed"):
        obs.initial_state((1, 2, 3), (0, 0, 0), "warm")


# ---------------------------------------------------------------------------------------------
# governor
def test_the_filter_ramps_at_its_limits_and_lands_without_overshoot():
    gov = CommandGovernor(GovernorSettings(), ceiling_m=None)
    s = gov.initial_state(8.89, 0.0, 31700.0)
    target = 1.0 * DEG
    peak, rates, t = 0.0, [], 0.0
    for _ in range(6000):  # 60 s
        s, fl = gov.advance(s, 8.89, target, 0.01, 2680.0)
        peak = max(peak, s[2])
        rates.append(s[3])
        t += 0.01
    assert max(rates) <= 0.1 * DEG * (1 + 1e-12)  # the rate limit
    assert max(np.diff(rates)) / 0.01 <= 0.05 * DEG * (1 + 1e-9)  # the acceleration limit
    assert peak <= target * (1 + 1e-9)  # no overshoot
    assert s[2] == target and s[3] == 0.0  # landed exactly
    # the altitude track integrated the shaped climb
    assert s[4] > 31700.0 + 2680.0 * math.sin(target) * (60.0 - 15.0)


def test_the_ceiling_levels_a_climb_off_and_the_floor_a_descent():
    gov = CommandGovernor(GovernorSettings(), ceiling_m=lambda m: 33000.0)
    v = 2680.0
    mc, gc, fl, ceiling = gov.targets(8.89, 1.0 * DEG, 8.89, 31700.0, v)
    assert ceiling == 33000.0 and gc == pytest.approx(1.0 * DEG)  # far below: not limited
    mc, gc, fl, _ = gov.targets(8.89, 1.0 * DEG, 8.89, 32950.0, v)
    assert fl & GovernorFlag.CEILING_ACTIVE and 0.0 < gc < 1.0 * DEG
    assert gc == pytest.approx(min(0.1 * 50.0, math.sqrt(2 * 2.0 * 50.0)) / v)
    _, gc, fl, _ = gov.targets(8.89, 0.0, 8.89, 33100.0, v)  # above it: brought back down
    assert fl & GovernorFlag.CEILING_ACTIVE and gc == pytest.approx(-0.1 * 100.0 / v)
    _, gc, fl, _ = gov.targets(8.89, -2.0 * DEG, 8.89, 86_000.0 * FT + 10.0, v)
    assert fl & GovernorFlag.FLOOR_ACTIVE and gc > -2.0 * DEG
    mc, _, fl, _ = gov.targets(12.5, 0.0, 8.89, 31700.0, v)
    assert mc == 11.95 and fl & GovernorFlag.MACH_COMMAND_LIMITED


def test_the_altitude_track_bounds_the_drift_of_a_flight_path_bias():
    """Kinematics only: the law holds the measured gamma on the reference it is given; a sensor
    bias b makes the true gamma that minus b.  Without the track the altitude drifts at V b;
    with it the offset settles at V b / k_a."""
    v, b = 2680.0, 0.03 * DEG
    for ka, bounded in ((0.0, False), (0.01, True)):
        gov = CommandGovernor(GovernorSettings(altitude_hold_gain_1_s=ka), ceiling_m=None)
        s = gov.initial_state(8.89, 0.0, 31700.0)
        h = 31700.0
        for _ in range(2200 * 10):
            gamma_law = gov.gamma_for_law(s, h, v)
            h += 0.1 * v * math.sin(gamma_law - b)
            s, _ = gov.advance(s, 8.89, 0.0, 0.1, v)
        if bounded:
            assert h - 31700.0 == pytest.approx(-v * b / ka, rel=0.02)
        else:
            assert h - 31700.0 == pytest.approx(-v * b * 2200.0, rel=1e-3)


def test_governor_settings_are_checked():
    with pytest.raises(ValueError, match="governor mach_rate_limit_1_s=0.0 is not allowed"):
        GovernorSettings(mach_rate_limit_1_s=0.0)
    with pytest.raises(ValueError, match="governor altitude_hold_gain_1_s=-1.0 is not allowed"):
        GovernorSettings(altitude_hold_gain_1_s=-1.0)


# ---------------------------------------------------------------------------------------------
# the direct step-1 solve equals the secant iteration
def test_the_direct_solve_equals_the_secant_iteration():
    rng = np.random.default_rng(5)
    direct = ImcController(variant="exact")
    secant = ImcController(variant="exact", direct_solve=False)  # the secant path of the thesis's algorithm
    trims = scenario_trims()
    used_direct = 0
    for k in range(400):
        t = trims[[8.89, 10.5, 9.5][k % 3]]
        args = (t.mach * (1 + 0.02 * rng.standard_normal()), 0.01 * rng.standard_normal(),
                t.alpha_rad + 0.02 * rng.standard_normal(), 0.01 * rng.standard_normal(),
                t.altitude_m + 500 * rng.standard_normal(),
                tuple(np.array(t.eta_m) * (1 + 0.3 * rng.standard_normal(3))))
        refs = (args[0] + rng.choice([0.0, 0.005, -0.005, 1.0, -1.0]), rng.choice([0.0, 0.002, -0.002]))
        phi = float(np.clip(t.fuel_air_ratio + 0.2 * rng.standard_normal(), 0.1, 1.1))
        d = tuple(rng.standard_normal(3) * [1e-3, 1e-4, 0.05])
        a = direct.evaluate(*args, *refs, phi, disturbance=d)
        b = secant.evaluate(*args, *refs, phi, disturbance=d)
        assert a.flags == b.flags
        for name in ("elevator_cmd_rad", "fuel_air_ratio_cmd", "alpha_ref_rad", "q_ref_rad_s"):
            assert getattr(a, name) == pytest.approx(getattr(b, name), rel=1e-10, abs=1e-12), name
        used_direct += a.residual_4_79 == 0.0
    assert used_direct > 200  # the direct path is the common one (random, jumping states: 261 of 400)


# ---------------------------------------------------------------------------------------------
# the whole law
@pytest.fixture(scope="module")
def trim_state():
    tr = trim(TruthModel(), mach=8.89, altitude_m=104_007.0 * FT)
    x = tr.state
    return tr, Measurement(tr.mach, 0.0, float(x[1]), 0.0, float(x[3]), (float(x[5]), float(x[7]), float(x[9])),
                           float(tr.elevator_rad), float(tr.fuel_air_ratio))


def test_on_the_truth_model_trim_the_references_are_the_trim(trim_state):
    tr, m = trim_state
    c = build_controller()
    c.initialize(m)
    for _ in range(3):
        out = c.advance(m, tr.mach, 0.0, 0.05)
        assert out.law.alpha_ref_rad == pytest.approx(m.alpha_rad, abs=1e-13)
        assert out.law.q_ref_rad_s == pytest.approx(0.0, abs=1e-13)
        assert out.law.elevator_cmd_rad == pytest.approx(tr.elevator_rad, abs=1e-12)
        assert out.law.fuel_air_ratio_cmd == pytest.approx(tr.fuel_air_ratio, abs=1e-12)
        assert out.limit_flags == 0
    thesis = ImcController(variant="exact").evaluate(m.mach, 0.0, m.alpha_rad, 0.0, m.altitude_m, m.eta_m,
                                                      tr.mach, 0.0, m.fuel_air_ratio)
    assert abs(thesis.alpha_ref_rad - m.alpha_rad) > 0.1 * DEG  # the thesis's law is off the trim


def test_the_advance_of_the_slave_follows_the_continuous_law(trim_state):
    """advance() over small steps and rhs() integrated (Euler at the same points) agree on the
    internal states to first order in the step."""
    tr, m = trim_state
    a, b = build_controller(), build_controller()
    a.initialize(m)
    b.initialize(m)
    h = 1e-3
    for k in range(1, 201):
        mk = m._replace(mach=m.mach + 1e-4 * k * h, q_rad_s=1e-3 * math.sin(k * h))
        a.advance(mk, 10.5, 0.3 * DEG, h)
        _, zdot = b.rhs(mk, 10.5, 0.3 * DEG)
        z = b.state_vector()
        b.set_state_vector([z[i] + h * zdot[i] for i in range(len(z))])
    za, zb = a.state_vector(), b.state_vector()
    assert za[5] > 0.0  # the flight-path reference moved
    for i in range(len(za)):
        assert za[i] == pytest.approx(zb[i], rel=1e-2, abs=1e-9), i  # Euler: O(h/t), 0.5 %


def test_state_round_trip_and_bad_inputs(trim_state):
    tr, m = trim_state
    c = build_controller()
    c.initialize(m)
    c.advance(m._replace(alpha_rad=m.alpha_rad + 1e-3), 10.5, 0.0, 0.01)
    saved = c.get_state()
    o1 = c.advance(m, 10.5, 0.0, 0.02)
    c.set_state(saved)
    o2 = c.advance(m, 10.5, 0.0, 0.02)
    assert o1 == o2
    with pytest.raises(ValueError, match=r"measurements not allowed: alpha_rad=nan"):
        c.advance(m._replace(alpha_rad=float("nan")), 10.5, 0.0, 0.01)
    with pytest.raises(ValueError, match=r"commands not allowed: mach_ref=inf"):
        c.advance(m, float("inf"), 0.0, 0.01)
    with pytest.raises(ValueError, match=r"controller parameters \['k5_1_s'\] are not known"):
        build_controller({"k5_1_s": 1.0})
    with pytest.raises(ValueError, match="limit-aware IMC state="):
        c.set_state({**saved, "governor": [0.0, 0.0]})


def test_a_flight_path_step_is_shaped_and_flagged(trim_state):
    tr, m = trim_state
    c = build_controller()
    c.initialize(m)
    out = c.advance(m, tr.mach, 1.0 * DEG, 0.5)
    assert 0.0 < out.gamma_ref_shaped_rad < 0.05 * DEG  # 0.5 s into the shaped step
    assert out.gamma_command_limited_rad == pytest.approx(1.0 * DEG)
    assert isinstance(c, LimitAwareImc) and not out.limit_flags & LimitFlag.CEILING_ACTIVE


def test_the_filter_starts_on_the_command_within_the_measurement_deadband(trim_state):
    """A measured flight-path angle 0.03 deg off a 0 command (sensor noise) is not a step to
    shape: the filter starts on the command (and no alpha is asked for); 0.3 deg off it is."""
    tr, m = trim_state
    c = build_controller()
    c.initialize(m._replace(gamma_rad=0.03 * DEG, mach=m.mach + 0.004), tr.mach, 0.0)
    s = c.state_vector()
    assert s[5] == 0.0 and s[3] == tr.mach
    c.initialize(m._replace(gamma_rad=0.3 * DEG), tr.mach, 0.0)
    assert c.state_vector()[5] == pytest.approx(0.3 * DEG)
