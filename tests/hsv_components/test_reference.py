"""Closed-loop reference simulation (issue 3): the thesis's scenario on the truth model."""
from __future__ import annotations

import numpy as np
import pytest

from hsv_components.analysis import reference as ref
from hsv_components.units import DEG


@pytest.fixture(scope="module")
def scenario():
    return ref.simulate(ref.thesis_mach_tracking(output_interval_s=0.1))


def test_two_integrators_agree_on_the_first_100_s():
    """The default (the plants' Dormand--Prince 5(4)), DOP853 and LSODA (rtol 1e-9) agree to
    ~1e-7: four orders of magnitude below the accuracy the co-simulation master is asked for
    against this reference (1e-3 in M, 0.01 deg)."""
    case = ref.ReferenceCase("probe", stop_time_s=100.0, variant="exact", commands=(ref.Command(0.0, 10.5),))
    a = ref.simulate(case, method="DOP853")
    b = ref.simulate(case, method="LSODA")
    c = ref.simulate(case)
    assert c.method == ref.DEFAULT_METHOD == "dopri54" and c.completed
    for d in (ref.compare(a, b), ref.compare(c, a)):
        assert d["max_abs_mach"] < 1e-6
        assert d["max_abs_gamma_deg"] < 1e-5
        assert d["max_abs_alpha_deg"] < 1e-5


@pytest.mark.parametrize("method", ref.PROJECT_METHODS)
def test_the_plants_integrators_agree_with_dop853_and_rerun_bit_for_bit(method):
    """20 s of the thesis's start with a ramp command (the time enters the right-hand side) and
    a command switch between two output times: the project's pairs (rtol 1e-9) agree with
    scipy's DOP853 far below the reference's accuracy needs (measured |dM| ~1e-12), land on
    the output grid, and a second run is identical."""
    case = ref.ReferenceCase("probe", stop_time_s=20.0, variant="exact", output_interval_s=0.05,
                             commands=(ref.Command(0.0, 10.5), ref.Command(7.03, 10.0, 0.0, 0.01)))
    a = ref.simulate(case, method=method)
    b = ref.simulate(case, method="DOP853")
    assert a.completed and a.method == method and a.extra["steps_accepted"] > 0
    assert np.array_equal(a.t, b.t) and a.t.size == 401
    d = ref.compare(a, b)
    assert d["max_abs_mach"] < 1e-8 and d["max_abs_gamma_deg"] < 1e-7 and d["max_abs_alpha_deg"] < 1e-7
    again = ref.simulate(case, method=method)
    assert np.array_equal(a.z, again.z) and a.rhs_evaluations == again.rhs_evaluations


def test_an_unknown_method_is_refused_naming_the_allowed_ones():
    with pytest.raises(ValueError, match="'rk4'.*dopri54, tsit54.*DOP853"):
        ref.simulate(ref.ReferenceCase("probe", stop_time_s=1.0), method="rk4")


@pytest.mark.slow
def test_thesis_scenario_tracks_both_commands(scenario):
    """M within 0.01 and gamma within 0.01 deg of the command before the next command; phi at
    its upper limit for most of the acceleration (thesis Section 4.4)."""
    assert scenario.completed, scenario.stop_reason
    m = ref.tracking_metrics(scenario)
    acc, dec = m["phases"]
    assert acc["mach_settle_time_s"] < ref.THESIS_SWITCH_S
    assert acc["gamma_settle_time_s"] < ref.THESIS_SWITCH_S
    assert dec["mach_settle_time_s"] < ref.THESIS_STOP_S - ref.THESIS_SWITCH_S
    assert dec["gamma_settle_time_s"] < ref.THESIS_STOP_S - ref.THESIS_SWITCH_S
    assert acc["phi_at_upper_limit_s"] > 0.5 * acc["mach_settle_time_s"]
    assert dec["phi_at_lower_limit_s"] > 0.0
    assert scenario.extra["actuator_travel_excess"] <= 1e-9


@pytest.mark.slow
def test_nonminimum_phase_start_and_the_dip_when_thrust_drops(scenario):
    """Fig. 4.9 as signed extrema: the elevator moves to pitch the nose down, the nose goes down
    (Q < 0) while the flight path rises (the wrong way for a nose-down pitch), and the flight
    path later comes back; Fig. 4.8: gamma dips when the thrust drops at the 9.5 command."""
    nmp = ref.nonminimum_phase_start(scenario)
    assert nmp["elevator_peak_change_deg"] > 0.0 and nmp["elevator_peak_time_s"] < 2.0
    t = scenario.t
    q = scenario.z[:, 2]
    g = scenario.gamma_rad
    early = t <= 5.0
    i_qmin = int(np.argmin(np.where(early, q, np.inf)))
    assert q[i_qmin] < 0.0 and t[i_qmin] > nmp["elevator_peak_time_s"]
    assert g[i_qmin] > 0.0  # flight path up while the nose pitches down
    acc = t < ref.THESIS_SWITCH_S
    i_gmax = int(np.argmax(np.where(acc, g, -np.inf)))
    assert g[acc][-1] < 0.2 * g[i_gmax]  # then it comes back
    dip = ref.command_response(scenario, ref.THESIS_SWITCH_S, window_s=60.0)
    assert dip["gamma_min_deg"] < 0.0


@pytest.mark.slow
def test_internal_and_flexible_states_stay_bounded(scenario):
    z = scenario.z
    assert np.max(np.abs(z[:, 1] - scenario.alpha_ref_rad)) < 3.0 * DEG
    assert np.max(np.abs(z[:, 2])) < 2.0 * DEG
    assert np.max(np.abs(z[:, 5])) < 0.3 and np.max(np.abs(z[:, 7])) < 0.05 and np.max(np.abs(z[:, 9])) < 0.05


def test_table_4_3_gains_lose_the_vehicle():
    """The Table 4.3 gains are linearly unstable on this model (controller tests); run as their own
    case the loop diverges: the run ends with the vehicle out of the envelope or a regime error,
    at the same time with the default integrator (crossing bisected to 1e-6 s) as with DOP853
    (scipy's event location)."""
    res = ref.simulate(ref.thesis_gains_case())
    assert not res.completed
    assert ("left the envelope" in res.stop_reason) or ("error" in res.stop_reason)
    assert res.t[-1] < 60.0
    other = ref.simulate(ref.thesis_gains_case(), method="DOP853")
    assert other.stop_reason.split(":")[0][:12] == res.stop_reason.split(":")[0][:12]
    t_stop = [float(r.stop_reason.split("t=")[1].split(" s")[0]) for r in (res, other)]
    assert abs(t_stop[0] - t_stop[1]) < 1e-3, (res.stop_reason, other.stop_reason)
    assert np.array_equal(res.t, other.t)


def test_a_run_that_stops_on_a_model_error_keeps_its_rows():
    """The thesis's law with a +0.5 deg flight-path step chokes the scramjet within a second
    (the failure issue 10 started from): the result keeps every output row up to the error
    (the chunk it happened in is integrated again in halves), and says why it stopped."""
    case = ref.ReferenceCase("nmp_step", commands=(ref.Command(0.0, 8.89, 0.5 * DEG),), stop_time_s=5.0,
                             output_interval_s=0.01, variant="exact")
    for method in (ref.DEFAULT_METHOD, "DOP853"):
        r = ref.simulate(case, method=method)
        assert not r.completed and "choking" in r.stop_reason
        t_err = float(r.stop_reason.split("t=")[1].split(" s")[0])
        assert 0.5 < t_err < 2.0
        assert r.t.size > 10 and t_err - r.t[-1] <= ref.MIN_CHUNK_S + case.output_interval_s
        assert np.allclose(np.diff(r.t), case.output_interval_s)
        if method != "DOP853":  # the project's integrators keep every row before the error
            assert t_err - r.t[-1] <= case.output_interval_s
