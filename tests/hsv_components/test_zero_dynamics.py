"""Zero dynamics (thesis Section 4.2): the sign-corrected law 4.30-4.31 and its run on the truth model."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hsv_components.design_model.cdm import compact_coefficients, compact_derivatives
from hsv_components.state import StateIndex as S
from hsv_components.units import DEG
from hsv_components.control.zero_dynamics import (DEFAULT_ALPHA_OFFSET_RAD,
                                                  DEFAULT_SINGULAR_ALPHA_RAD, default_models, law_at_state,
                                                  divergence_rate, rhp_transmission_zero,
                                                  simulate_zero_dynamics, zero_dynamics_equilibrium,
                                                  zero_dynamics_law, zero_dynamics_report)

#: a run diverged and was ended by one of these (a physical or envelope limit, never an exception)
DIVERGED = {"alpha_threshold", "left_envelope", "input_limit", "singular_alpha", "no_real_root"}


@pytest.fixture(scope="module")
def setup():
    plant, cdm, tr, atm = default_models(None, None, None)
    return plant, cdm, tr, atm


@pytest.fixture(scope="module")
def equilibrium(setup):
    plant, cdm, tr, _ = setup
    return zero_dynamics_equilibrium(plant, cdm, tr)


@pytest.fixture(scope="module")
def runs(setup):
    plant, cdm, tr, _ = setup
    out = {}
    for sign in (+1, -1):
        for act in (False, True):
            out[(sign, act)] = simulate_zero_dynamics(
                model=plant, cdm=cdm, trim_result=tr, start="equilibrium",
                alpha_offset_rad=sign * DEFAULT_ALPHA_OFFSET_RAD, with_actuators=act)
    return out


def _flight(tr, atm, alpha, gamma):
    x = tr.state
    mach = x[S.VELOCITY] / atm(x[S.ALTITUDE])[3]
    return mach, gamma, alpha, float(x[S.ALTITUDE]), tuple(x[i] for i in (S.ETA1, S.ETA2, S.ETA3))


# --------------------------------------------------------------------------- the law on the CDM
@pytest.mark.parametrize("phi_equation", ["gamma", "mach"])
@pytest.mark.parametrize("d_alpha_deg, gamma_deg", [(0.0, 0.0), (-0.5, 0.0), (1.5, 0.0), (0.3, 1.0),
                                                     (2.0, -2.0)])
def test_law_makes_compact_cdm_mach_and_gamma_rates_zero(setup, phi_equation, d_alpha_deg, gamma_deg):
    """On the CDM itself the law is an exact inversion: M_dot = gamma_dot = 0 to round-off.

    gamma != 0 exercises c4 cos(alpha + gamma) in C (a C without -c4 sin g sin a fails there).
    """
    _, cdm, tr, atm = setup
    mach, gamma, alpha, h, eta = _flight(tr, atm, tr.alpha_rad + d_alpha_deg * DEG, gamma_deg * DEG)
    law = zero_dynamics_law(cdm, mach, gamma, alpha, h, eta, phi_equation=phi_equation)
    assert law.status == "ok"
    m_dot, g_dot, _, _ = compact_derivatives(cdm, mach, gamma, alpha, 0.0, h, law.elevator_rad,
                                             law.fuel_air_ratio, eta)
    assert abs(m_dot) < 1e-10
    assert abs(g_dot) < 1e-10


def test_both_phi_equations_give_the_same_phi(setup):
    _, cdm, tr, atm = setup
    args = _flight(tr, atm, tr.alpha_rad, 0.0)
    a = zero_dynamics_law(cdm, *args, phi_equation="gamma")
    b = zero_dynamics_law(cdm, *args, phi_equation="mach")
    assert a.elevator_rad == b.elevator_rad
    assert a.fuel_air_ratio == pytest.approx(b.fuel_air_ratio, rel=1e-11)


def test_quadratic_coefficients_are_the_corrected_ones(setup):
    """A = -c3 sin a, B = -(c2 sin a + M c6 cos a), C = c0 sin a - M c5 cos a + c4 cos(a+g)
    - c7 M^2 cos g cos a; recomputed here from c0..c10 independently of the module."""
    _, cdm, tr, atm = setup
    mach, gamma, alpha, h, eta = _flight(tr, atm, tr.alpha_rad, 0.7 * DEG)
    c0, c1, c2, c3, c4, c5, c6, c7, *_ = compact_coefficients(cdm, mach, h, alpha, eta)
    sa, ca = math.sin(alpha), math.cos(alpha)
    expect = (-c3 * sa, -(c2 * sa + mach * c6 * ca),
              c0 * sa - mach * c5 * ca + c4 * math.cos(alpha + gamma)
              - c7 * mach**2 * math.cos(gamma) * ca)
    law = zero_dynamics_law(cdm, mach, gamma, alpha, h, eta)
    assert law.quadratic == pytest.approx(expect, rel=1e-14)
    a, b, c = law.quadratic
    assert a < 0.0 and b < 0.0  # c3, c6 > 0 at alpha > 0 (so the thesis's "+" root is the regular one)


def test_regular_root_is_the_one_continuous_with_trim(setup):
    _, cdm, tr, atm = setup
    law = zero_dynamics_law(cdm, *_flight(tr, atm, tr.alpha_rad, 0.0))
    a, b, c = law.quadratic
    # regular root -> -C/B as A -> 0; the other one runs off as -B/A
    assert law.elevator_rad == pytest.approx(-c / b, rel=0.05)
    assert abs(law.other_root_rad) > 10.0  # rad: far outside any elevator travel (-36 rad here)
    # the thesis's "+" root in its sign convention (A' = -A > 0, B' = -B > 0, C' = -C)
    ap, bp, cp = -a, -b, -c
    plus = (-bp + math.sqrt(bp * bp - 4 * ap * cp)) / (2 * ap)
    assert law.elevator_rad == pytest.approx(plus, rel=1e-9)
    # and it is within the elevator travel near trim, like the truth-model trim elevator
    assert abs(law.elevator_rad) < 15 * DEG


def test_small_angle_variant_is_close_but_not_exact(setup):
    _, cdm, tr, atm = setup
    mach, gamma, alpha, h, eta = _flight(tr, atm, tr.alpha_rad, 0.0)
    law = zero_dynamics_law(cdm, mach, gamma, alpha, h, eta, small_angle=True)
    exact = zero_dynamics_law(cdm, mach, gamma, alpha, h, eta)
    m_dot, g_dot, _, _ = compact_derivatives(cdm, mach, gamma, alpha, 0.0, h, law.elevator_rad,
                                             law.fuel_air_ratio, eta)
    assert law.elevator_rad == pytest.approx(exact.elevator_rad, abs=0.05 * DEG)
    assert 1e-12 < abs(m_dot) + abs(g_dot) < 1e-3


# --------------------------------------------------------------------------- singular cases
def test_alpha_zero_is_flagged_singular_and_the_mach_equation_is_regular(setup):
    _, cdm, tr, atm = setup
    for alpha in (0.0, 1e-6, -0.5 * DEFAULT_SINGULAR_ALPHA_RAD):
        law = zero_dynamics_law(cdm, *_flight(tr, atm, alpha, 0.0))
        assert law.status == "singular_alpha"
        assert law.fuel_air_ratio is None
        assert math.isfinite(law.elevator_rad)  # the quadratic itself is regular at A = 0
        regular = zero_dynamics_law(cdm, *_flight(tr, atm, alpha, 0.0), phi_equation="mach")
        assert regular.status == "ok" and math.isfinite(regular.fuel_air_ratio)


def test_no_real_root_is_flagged(setup):
    _, cdm, tr, atm = setup
    # B^2 - 4AC changes sign between 10 and 12.5 deg at Table 4.1 (outside the alpha envelope)
    law = zero_dynamics_law(cdm, *_flight(tr, atm, 15 * DEG, 0.0))
    assert law.status == "no_real_root"
    assert law.discriminant < 0.0
    assert law.elevator_rad is None and law.fuel_air_ratio is None


@pytest.mark.parametrize("alpha0_deg, reason", [(0.005, "singular_alpha"), (15.0, "no_real_root")])
def test_runs_started_where_the_law_is_undefined_stop_at_once(setup, alpha0_deg, reason):
    plant, cdm, tr, _ = setup
    run = simulate_zero_dynamics(model=plant, cdm=cdm, trim_result=tr, start="trim",
                                 alpha_offset_rad=alpha0_deg * DEG - tr.alpha_rad)
    assert run.stop_reason == reason
    assert run.stop_time_s == 0.0
    assert np.all(np.isfinite(run.state))


def test_thesis_alpha0_start_is_reported_not_crashed(setup):
    """The thesis's alpha_0 = 0.3153 deg is 0.8 deg below our trim; the law there asks for a phi
    beyond Table 2.1, so without actuators the run must stop at t = 0 with input_limit."""
    plant, cdm, tr, atm = setup
    x = tr.state.copy()
    x[S.ALPHA] = x[S.PITCH_ANGLE] = 0.3153 * DEG
    phi = law_at_state(cdm, atm, x, False, "gamma", DEFAULT_SINGULAR_ALPHA_RAD).fuel_air_ratio
    run = simulate_zero_dynamics(model=plant, cdm=cdm, trim_result=tr, start="thesis")
    if phi > 1.1:
        assert run.stop_reason == "input_limit" and run.stop_time_s == 0.0
    else:
        assert run.stop_reason in DIVERGED
    with_act = simulate_zero_dynamics(model=plant, cdm=cdm, trim_result=tr, start="thesis",
                                      with_actuators=True)
    assert with_act.stop_reason in DIVERGED
    assert with_act.stop_time_s < 2.0


# --------------------------------------------------------------------------- the runs
def test_equilibrium_is_a_zero_of_q_dot_and_close_to_trim(setup, equilibrium):
    plant, cdm, tr, _ = setup
    eq = equilibrium
    xd = plant.derivatives(0.0, eq.state, np.array([eq.law.elevator_rad, eq.law.fuel_air_ratio]))
    assert abs(xd[S.PITCH_RATE]) < 1e-9
    assert max(abs(xd[i]) for i in (S.ETA1_DOT, S.ETA2_DOT, S.ETA3_DOT)) < 1e-6  # static bending
    # the CDM law is not an exact inversion of the truth model: alpha_eq is off the trim, and
    # M, gamma drift slowly there (fit error), but only slowly
    assert abs(eq.alpha_rad - tr.alpha_rad) < 0.5 * DEG
    assert abs(eq.mach_dot_1_s) < 0.005
    assert abs(eq.gamma_dot_rad_s) < 0.1 * DEG


@pytest.mark.parametrize("sign", [+1, -1])
@pytest.mark.parametrize("with_actuators", [False, True])
def test_alpha_diverges_in_the_direction_of_the_offset(runs, equilibrium, sign, with_actuators):
    run = runs[(sign, with_actuators)]
    d_end = run.state[-1, S.ALPHA] - equilibrium.alpha_rad
    assert run.stop_reason in DIVERGED, run.stop_message
    assert np.sign(d_end) == sign
    assert abs(d_end) > 25 * DEFAULT_ALPHA_OFFSET_RAD  # grew by more than e^3
    assert run.stop_time_s < 2.0  # "within about 1-2 s" (Fig. 4.2)
    assert np.sign(run.state[-1, S.PITCH_RATE]) == sign  # Q diverges with alpha
    # M and gamma held approximately meanwhile (not exactly: the CDM is a fit)
    assert np.max(np.abs(run.mach - run.mach[0])) < 0.005
    assert np.max(np.abs(run.gamma_rad - run.gamma_rad[0])) < 0.05 * DEG
    for arr in (run.t_s, run.state, run.inputs, run.commands):
        assert np.all(np.isfinite(arr))
    assert np.all(np.diff(run.t_s) > 0.0)


def test_stop_reasons_of_the_runs_are_the_computed_limits(runs):
    """What ends each run, located on the boundary by an event (computed, so asserted exactly)."""
    for (sign, act), run in runs.items():
        if run.stop_reason == "input_limit":  # without actuators: the law's input hits Table 2.1
            assert not act
            de, phi = run.commands[-1]
            hit = min(abs(de - 15 * DEG), abs(de + 15 * DEG), abs(phi - 1.1), abs(phi - 0.1))
            assert hit < 1e-9
        elif run.stop_reason == "alpha_threshold":
            assert abs(abs(run.state[-1, S.ALPHA] - run.alpha0_rad) - 5 * DEG) < 1e-9
        elif run.stop_reason == "singular_alpha":
            assert abs(abs(run.state[-1, S.ALPHA]) - DEFAULT_SINGULAR_ALPHA_RAD) < 1e-9
        elif run.stop_reason == "left_envelope":
            a = run.state[-1, S.ALPHA]
            assert min(abs(a + 5 * DEG), abs(a - 10 * DEG)) < 1e-9 or "alpha" not in run.stop_message
    # through the actuators the inputs saturate instead of ending the run: the commands leave
    # Table 2.1 but the applied inputs never do
    for sign in (+1, -1):
        run = runs[(sign, True)]
        assert run.summary()["first_command_beyond_limit_s"] is not None
        assert np.all(np.abs(run.inputs[:, 0]) <= 15 * DEG + 1e-9)
        assert np.all((run.inputs[:, 1] >= 0.1 - 1e-9) & (run.inputs[:, 1] <= 1.1 + 1e-9))


def test_divergence_rate_matches_the_rhp_transmission_zero(setup, runs, equilibrium):
    """The fitted rate vs the positive transmission zero (delta_e, phi) -> (M, gamma).

    Tolerance: the CDM law on the truth model is not the truth model's exact inversion, so its
    zero dynamics is the truth model's only to the accuracy of the CDM fit.  Measured: fitted rates
    7.10 and 7.17 1/s (both directions), the law's linearized rate on the truth model 7.13 1/s, on
    the CDM 7.53 1/s, the zero 6.84 1/s: ratio 1.04-1.05.  15 % on the zero covers the CDM's own
    rate (1.10) with margin; the trajectory must reproduce the law's own linearized rate to 3 %.
    """
    plant, _, tr, _ = setup
    zero, _ = rhp_transmission_zero(plant, tr)
    for sign in (+1, -1):
        run = runs[(sign, False)]
        fit = divergence_rate(run.t_s, run.state[:, S.ALPHA], equilibrium.alpha_rad)
        assert fit.settled and fit.n_samples >= 20
        assert fit.rms_log_residual < 0.02  # a clean exponential phase
        assert fit.rate_rad_s / zero == pytest.approx(1.0, abs=0.15)
        assert fit.rate_rad_s == pytest.approx(equilibrium.linear_rate_rad_s, rel=0.03)
        assert fit.two_exponential_rate_rad_s == pytest.approx(fit.rate_rad_s, rel=0.03)


def test_divergence_rate_recovers_a_known_exponential():
    lam = 6.0
    t = np.linspace(0.0, 1.0, 400)
    alpha = 0.02 + 1e-4 * np.cosh(lam * t)
    fit = divergence_rate(t, alpha, 0.02, upper_rad=1.0)
    assert fit.settled
    assert fit.rate_rad_s == pytest.approx(lam, rel=1e-3)
    assert fit.two_exponential_rate_rad_s == pytest.approx(lam, rel=1e-6)


def test_report_has_the_numbers_for_the_notes():
    rep = zero_dynamics_report()
    assert rep["rhp_transmission_zero_rad_s"] > 0.0
    assert rep["rate_over_zero"] == pytest.approx(1.0, abs=0.15)
    for name in ("equilibrium_plus", "equilibrium_minus", "trim_plus", "thesis_alpha0"):
        r = rep["runs"][name]
        assert r["stop_reason"] in DIVERGED
        assert r["stop_time_s"] < 2.0
    assert rep["runs"]["equilibrium_plus"]["direction"] == "up"
    assert rep["runs"]["equilibrium_minus"]["direction"] == "down"


@pytest.mark.parametrize("kwargs, match", [
    (dict(start="nowhere"), "start='nowhere'"),
    (dict(phi_equation="theta"), "phi_equation='theta'"),
    (dict(alpha_threshold_rad=0.0), "alpha_threshold_rad=0.0"),
])
def test_bad_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        simulate_zero_dynamics(**kwargs)
