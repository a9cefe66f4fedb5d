"""LQR baseline (thesis Chapter 3): augmented design model, Riccati solution, closed loop, nonlinear run."""
from __future__ import annotations

import numpy as np
import pytest

from hsv_components.control.lqr import (DEFAULT_VELOCITY_STEP_M_S, BrysonMaxima, LqrController,
                                        are_residual, design_lqr, simulate_lqr_on_truth_model)
from hsv_components.state import RIGID, StateIndex as S
from hsv_components.units import DEG, FT

#: how a nonlinear run may end (never by an exception)
STOPS = {"completed", "left_envelope", "out_of_domain", "non_finite", "solver_failed"}


@pytest.fixture(scope="module")
def design():
    return design_lqr()


@pytest.fixture(scope="module")
def design_gamma(design):
    return design_lqr(output="v_gamma", trim_result=design.trim)


@pytest.fixture(scope="module")
def nominal_run(design):
    return simulate_lqr_on_truth_model(design)


# --------------------------------------------------------------------------- design model
def test_plant_is_the_rigid_part_of_the_flexible_jacobian(design):
    a_full, b_full = design.full_jacobian
    r = list(RIGID)
    assert a_full.shape == (11, 11)
    np.testing.assert_array_equal(design.A_p, a_full[np.ix_(r, r)])
    np.testing.assert_array_equal(design.B_p, b_full[r, :])
    # the trim is our truth-model trim at Table 3.1 (flexible, with static bending)
    assert design.trim.mach == pytest.approx(8.89)
    assert design.trim.gamma_rad == 0.0
    assert max(abs(e) for e in design.trim.eta_m) > 0.0


@pytest.mark.parametrize("which", ["v_alpha", "v_gamma"])
def test_augmented_matrices_have_the_block_structure_of_3_12_and_3_15(design, design_gamma, which):
    d = design if which == "v_alpha" else design_gamma
    nd = len(d.design_states)
    n1 = nd + 2
    # Eq. 3.7
    np.testing.assert_array_equal(d.A_delta, np.diag([-20.0, -10.0]))
    np.testing.assert_array_equal(d.B_delta, np.diag([20.0, 10.0]))
    # Eq. 3.12
    np.testing.assert_array_equal(d.A_1[:nd, :nd], d.A_p)
    np.testing.assert_array_equal(d.A_1[:nd, nd:], d.B_p)
    np.testing.assert_array_equal(d.A_1[nd:, :nd], 0.0)
    np.testing.assert_array_equal(d.A_1[nd:, nd:], d.A_delta)
    np.testing.assert_array_equal(d.B_1[:nd], 0.0)
    np.testing.assert_array_equal(d.B_1[nd:], d.B_delta)
    np.testing.assert_array_equal(d.H_1[:, :nd], d.H_p)
    np.testing.assert_array_equal(d.H_1[:, nd:], 0.0)
    # Eq. 3.15
    assert d.A.shape == (n1 + 2, n1 + 2) and d.B.shape == (n1 + 2, 2)
    np.testing.assert_array_equal(d.A[:n1, :n1], d.A_1)
    np.testing.assert_array_equal(d.A[:n1, n1:], 0.0)
    np.testing.assert_array_equal(d.A[n1:, :n1], -d.H_1)
    np.testing.assert_array_equal(d.A[n1:, n1:], 0.0)
    np.testing.assert_array_equal(d.B[:n1], d.B_1)
    np.testing.assert_array_equal(d.B[n1:], 0.0)
    # Eq. 3.3: z = (V, alpha) or (V, theta - alpha) on the design states
    col = {s: j for j, s in enumerate(d.design_states)}
    expect = np.zeros((2, nd))
    expect[0, col[S.VELOCITY]] = 1.0
    if which == "v_alpha":
        expect[1, col[S.ALPHA]] = 1.0
        assert d.design_states == tuple(int(s) for s in RIGID)
    else:
        expect[1, col[S.PITCH_ANGLE]] = 1.0
        expect[1, col[S.ALPHA]] = -1.0
        assert S.ALTITUDE not in d.design_states  # see the module docstring, item 3
    np.testing.assert_array_equal(d.H_p, expect)


def test_bryson_weights(design):
    m = BrysonMaxima()
    x_max = m.state_maxima(design.design_states)
    np.testing.assert_allclose(np.diag(design.Q), 1.0 / x_max**2, rtol=1e-15)
    np.testing.assert_allclose(np.diag(design.R), 1.0 / m.input_maxima()**2, rtol=1e-15)
    assert np.count_nonzero(design.Q - np.diag(np.diag(design.Q))) == 0
    with pytest.raises(ValueError, match="alpha_rad"):
        BrysonMaxima(alpha_rad=0.0)


# --------------------------------------------------------------------------- Riccati and poles
@pytest.mark.parametrize("which", ["v_alpha", "v_gamma"])
def test_riccati_solution_satisfies_the_are(design, design_gamma, which):
    d = design if which == "v_alpha" else design_gamma
    assert d.are_residual_rel < 1e-8
    assert are_residual(d.A, d.B, d.Q, d.R, d.P) == d.are_residual_rel
    np.testing.assert_allclose(d.P, d.P.T, rtol=0, atol=1e-12 * np.max(np.abs(d.P)))
    assert np.min(np.linalg.eigvalsh(d.P)) > 0.0
    np.testing.assert_allclose(d.K, np.linalg.solve(d.R, d.B.T @ d.P), rtol=1e-10, atol=0)


@pytest.mark.parametrize("which", ["v_alpha", "v_gamma"])
def test_closed_loop_is_stable(design, design_gamma, which):
    d = design if which == "v_alpha" else design_gamma
    assert np.max(d.open_loop_poles.real) > 1.0  # the unstable short period (~ +3 1/s)
    assert np.all(d.closed_loop_poles.real < 0.0)
    assert np.allclose(np.sort_complex(d.closed_loop_poles),
                       np.sort_complex(np.linalg.eigvals(d.A - d.B @ d.K)))
    if which == "v_alpha":
        # same gain on the flexible 11-state linearization: still stable
        assert np.all(d.closed_loop_poles_flexible.real < 0.0)
    else:
        # h is not fed back for (V, gamma): the altitude stays a neutral mode (pole ~ 0)
        assert np.max(d.closed_loop_poles_flexible.real) < 1e-8
        assert np.sort(d.closed_loop_poles_flexible.real)[-2] < 0.0


def test_v_alpha_with_h_is_stabilizable_but_v_gamma_with_h_is_not(design):
    """The reason h leaves the (V, gamma) design: with h in the plant (V, gamma) has a zero at 0."""
    from hsv_components.linear import transmission_zeros
    hp = np.zeros((2, 5))
    hp[0, 0] = 1.0
    hp[1, 4], hp[1, 1] = 1.0, -1.0
    z = transmission_zeros(design.A_p, design.B_p, hp, np.zeros((2, 2)))
    assert np.min(np.abs(z)) < 1e-9
    z_va = transmission_zeros(design.A_p, design.B_p, design.H_p, np.zeros((2, 2)))
    assert np.min(np.abs(z_va)) > 1e-3


# --------------------------------------------------------------------------- the controller
def test_controller_at_trim_commands_the_trim_and_flags_nothing(design):
    c = design.controller()
    tr = design.trim
    cmd = c.evaluate(tr.state, tr.input, np.zeros(2), tr.velocity_m_s, tr.alpha_rad)
    assert cmd.elevator_cmd_rad == pytest.approx(tr.elevator_rad, abs=1e-15)
    assert cmd.fuel_air_ratio_cmd == pytest.approx(tr.fuel_air_ratio, abs=1e-15)
    assert not cmd.any_beyond_limit
    assert cmd.integrator_derivative == (0.0, 0.0)


def test_saturation_flags_appear_when_commands_exceed_the_limits(design):
    c = design.controller()
    tr = design.trim
    k = design.K
    nd = len(design.design_states)
    # a velocity-error integral that drives phi_cmd to 1.5 (beyond 1.1), raw and unclipped
    xi_v = (1.5 - tr.fuel_air_ratio) / -k[1, nd + 2]
    cmd = c.evaluate(tr.state, tr.input, [xi_v, 0.0], tr.velocity_m_s, tr.alpha_rad)
    assert cmd.fuel_air_ratio_cmd == pytest.approx(1.5, rel=1e-12)
    assert cmd.fuel_air_ratio_beyond_limit and cmd.any_beyond_limit
    # an alpha-error integral that drives delta_e_cmd to -40 deg
    xi_a = (-40 * DEG - tr.elevator_rad) / -k[0, nd + 3]
    cmd = c.evaluate(tr.state, tr.input, [0.0, xi_a], tr.velocity_m_s, tr.alpha_rad)
    assert cmd.elevator_cmd_rad == pytest.approx(-40 * DEG, rel=1e-12)
    assert cmd.elevator_beyond_limit
    assert cmd.fuel_air_ratio_beyond_limit == (not 0.1 <= cmd.fuel_air_ratio_cmd <= 1.1)


def test_integrator_and_references(design, design_gamma):
    c = design.controller()
    tr = design.trim
    xi_dot = c.integrator_derivative(tr.state, tr.velocity_m_s + 3.0, tr.alpha_rad - 0.01)
    np.testing.assert_allclose(xi_dot, [3.0, -0.01], rtol=1e-12)
    xi = c.advance_integrator([1.0, 2.0], tr.state, tr.velocity_m_s + 3.0, tr.alpha_rad - 0.01,
                              step_s=0.5)
    np.testing.assert_allclose(xi, [2.5, 1.995], rtol=1e-12)
    with pytest.raises(ValueError, match="gamma_ref_rad"):
        design_gamma.controller().evaluate(tr.state, tr.input, [0, 0], 1.0, 0.0)
    with pytest.raises(ValueError, match="alpha_ref_rad"):
        c.evaluate(tr.state, tr.input, [0, 0], 1.0, gamma_ref_rad=0.0)
    with pytest.raises(ValueError, match="non-finite"):
        c.evaluate(tr.state, [np.nan, 0.5], [0, 0], 1.0, 0.0)
    with pytest.raises(ValueError, match="output='v_h'"):
        design_lqr(output="v_h")


def test_controller_record_round_trip(design):
    c = design.controller()
    c2 = LqrController.from_dict(c.to_dict())
    tr = design.trim
    x = tr.state.copy()
    x[S.VELOCITY] += 2.0
    x[S.PITCH_RATE] = 0.01
    a = c.evaluate(x, tr.input, [3.0, -0.1], tr.velocity_m_s, tr.alpha_rad)
    b = c2.evaluate(x, tr.input, [3.0, -0.1], tr.velocity_m_s, tr.alpha_rad)
    assert a == b


# --------------------------------------------------------------------------- nonlinear run
def test_nonlinear_run_returns_a_trajectory_and_a_stop_reason(design, nominal_run):
    run = nominal_run
    assert run.stop_reason in STOPS
    assert np.all(np.diff(run.t_s) > 0.0) and run.t_s[0] == 0.0
    for arr in (run.state, run.actuator_positions, run.integrator_states, run.commands):
        assert np.all(np.isfinite(arr))
        assert len(arr) == len(run.t_s)
    s = run.summary()
    # What it did (computed): with the default design the +100 ft/s step is flown to the end,
    # unlike the thesis ("the initial change in pitch was never recovered").
    assert run.stop_reason == "completed" and run.stop_time_s == pytest.approx(run.duration_s)
    assert run.held()
    assert abs(s["final_velocity_error_m_s"]) < 0.1 * DEFAULT_VELOCITY_STEP_M_S
    assert s["max_abs_pitch_change_deg"] < 1.0
    assert abs(s["final_pitch_change_deg"]) < 0.05  # the pitch change is recovered
    assert s["max_actuator_travel_excess"] < 1e-9
    # no saturation for this design and step
    assert not run.elevator_beyond_limit.any() and not run.fuel_air_ratio_beyond_limit.any()


def test_aggressive_design_saturates_and_the_flags_show_it(design):
    """Halving the velocity-integral allowance (Bryson) drives phi_cmd beyond 1.1: flagged, raw."""
    d = design_lqr(maxima=BrysonMaxima(velocity_m_s=10.0, velocity_error_integral_m=50.0),
                   trim_result=design.trim)
    assert np.all(d.closed_loop_poles.real < 0.0)
    run = simulate_lqr_on_truth_model(d, duration_s=15.0)
    assert run.stop_reason in STOPS
    assert run.fuel_air_ratio_beyond_limit.any()
    i = np.argmax(run.fuel_air_ratio_beyond_limit)
    assert run.commands[i, 1] > 1.1
    # the actuator (not the controller) limits the applied phi to the travel
    assert np.max(run.actuator_positions[:, 1]) <= 1.1 + 1e-9


def test_leaving_the_envelope_ends_the_run_cleanly_on_the_bound(design):
    """An alpha reference outside the envelope (-5.5 deg): the vehicle sinks out of Table 2.2."""
    run = simulate_lqr_on_truth_model(design, velocity_step_m_s=0.0, angle_step_rad=-7.5 * DEG,
                                      duration_s=60.0)
    assert run.stop_reason == "left_envelope", run.stop_message
    assert "altitude_m <" in run.stop_message and "Table 2.2" in run.stop_message
    h_lo = 85_000.0 * FT
    assert run.state[-1, S.ALTITUDE] == pytest.approx(h_lo, abs=1e-6)  # located by the event
    assert run.stop_time_s < 60.0
    assert np.all(np.isfinite(run.state))


def test_a_flow_regime_error_ends_the_run_and_keeps_the_trajectory(design):
    """An +8.5 deg alpha step chokes the scramjet (phi at 1.1, low combustor Mach): out_of_domain."""
    run = simulate_lqr_on_truth_model(design, velocity_step_m_s=0.0, angle_step_rad=8.5 * DEG,
                                      duration_s=60.0)
    assert run.stop_reason == "out_of_domain", run.stop_message
    assert "ThermalChokingError" in run.stop_message
    assert 0.5 < run.stop_time_s < 60.0 and len(run.t_s) > 10
    assert np.all(np.isfinite(run.state))
    assert run.elevator_beyond_limit.any()  # the raw elevator command ran far past 15 deg
