"""The truth-model plant FMU through fmpy: trim hold, exact variable steps, discard, contract."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException

from hsv_components.state import STATE_NAMES, StateIndex
from hsv_components.units import DEG

from conftest import CDM_PLANT, PLANT

pytestmark = pytest.mark.integration

STEPS = [1e-4, 0.003, 0.01, 0.25, 1.0]


def _state(h) -> np.ndarray:
    return np.array([h.get(n) for n in STATE_NAMES])


def test_plant_holds_its_trim_under_simulate_fmu(unzipped, truth_trim):
    _, tr = truth_trim
    res = simulate_fmu(str(unzipped[PLANT]), start_time=0.0, stop_time=2.0, output_interval=0.01,
                       start_values={"elevator_rad": tr.elevator_rad, "fuel_air_ratio": tr.fuel_air_ratio},
                       output=["velocity_m_s", "alpha_rad", "trim_elevator_rad", "stop_code"])
    assert len(res) == 201 and res["time"][-1] == pytest.approx(2.0)
    v0, a0 = tr.state[StateIndex.VELOCITY], tr.state[StateIndex.ALPHA]
    assert np.max(np.abs(res["velocity_m_s"] / v0 - 1.0)) < 1e-9
    assert np.max(np.abs(res["alpha_rad"] / a0 - 1.0)) < 1e-9
    assert np.all(res["trim_elevator_rad"] == tr.elevator_rad)  # the same trim, bit for bit
    assert np.all(res["stop_code"] == 0)


def test_initial_outputs_are_the_trim(open_fmu, truth_trim):
    model, tr = truth_trim
    p = open_fmu(PLANT).initialize()
    assert np.array_equal(_state(p), tr.state)
    assert (p.get("trim_elevator_rad"), p.get("trim_fuel_air_ratio")) == (tr.elevator_rad, tr.fuel_air_ratio)
    ld = model.loads(tr.state, tr.input)
    assert (p.get("thrust_N_m"), p.get("lift_N_m"), p.get("drag_N_m"), p.get("pitch_moment_N_m_m"),
            p.get("mach"), p.get("dynamic_pressure_Pa"), p.get("choking_ratio")) == (
        ld.thrust_N_m, ld.lift_N_m, ld.drag_N_m, ld.pitch_moment_N_m_m, ld.mach, ld.dynamic_pressure_Pa,
        ld.choking_ratio)
    assert p.get("flight_path_angle_rad") == tr.state[StateIndex.PITCH_ANGLE] - tr.state[StateIndex.ALPHA]
    assert (p.get("in_envelope"), p.get("stop_code"), p.get("stop_reason")) == (True, 0, "")


@pytest.mark.parametrize("h_max", [2.5e-3, 1e-3])
def test_variable_steps_land_exactly_and_equal_truth_model_advance(open_fmu, truth_trim, h_max):
    """Cross-formulation (STYLE G11): the FMU-hosted plant equals TruthModel.advance, bit for bit."""
    model, tr = truth_trim
    p = open_fmu(PLANT).initialize(internal_step_max_s=h_max, integrator=0)  # RK4, the named option
    u = np.array([tr.elevator_rad + 0.05 * DEG, tr.fuel_air_ratio - 0.005])  # off trim: the state moves
    p.set(elevator_rad=u[0], fuel_air_ratio=u[1])
    x = tr.state.copy()
    t_ref = 0.0
    for h in STEPS:
        p.step(h)  # starts exactly where the last one ended (else the contract check fails)
        t_ref += h
        x = model.advance(x, u, h, h_max)
        assert np.array_equal(_state(p), x), h
        ld = model.loads(x, u)
        assert (p.get("thrust_N_m"), p.get("pitch_moment_N_m_m")) == (ld.thrust_N_m, ld.pitch_moment_N_m_m)
    assert p.t == t_ref
    assert abs(x[StateIndex.PITCH_RATE]) > 1e-6  # the check compared a moving state
    p.step(0.01)  # the next communication point is accepted: every step landed on its end


def _outputs_but_coupling_errors(p) -> np.ndarray:
    return np.array([p.get(v.name) for v in p.md.modelVariables if v.causality == "output"
                     and v.type == "Real" and not v.name.startswith("coupling_error_")])


@pytest.mark.parametrize("fmu", [PLANT, CDM_PLANT])
def test_no_direct_feedthrough_but_for_the_coupling_errors(open_fmu, truth_trim, fmu):
    _, tr = truth_trim
    p = open_fmu(fmu).initialize(elevator_rad=tr.elevator_rad, fuel_air_ratio=tr.fuel_air_ratio)
    p.step(0.01)
    before = _outputs_but_coupling_errors(p)
    assert p.get("coupling_error_alpha_rad") == 0.0  # the inputs are the held ones
    p.set(elevator_rad=tr.elevator_rad + 0.5 * DEG, fuel_air_ratio=tr.fuel_air_ratio - 0.01)
    assert np.array_equal(_outputs_but_coupling_errors(p), before)
    assert p.get("coupling_error_alpha_rad") != 0.0 and p.get("coupling_error_pitch_rate_rad_s") != 0.0
    assert p.get("coupling_error_flight_path_angle_rad") == (p.get("coupling_error_pitch_angle_rad")
                                                             - p.get("coupling_error_alpha_rad"))
    deps = {u.variable.name: {d.name for d in (u.dependencies or [])} for u in p.md.outputs}
    assert deps["coupling_error_mach"] == {"elevator_rad", "fuel_air_ratio"}
    assert deps["alpha_rad"] == set()


def _ramp_state(model, x0, u0, u1, h, n=100):
    """The state after h with the input moving linearly from u0 to u1 (n held pieces, midpoints)."""
    x = x0.copy()
    for k in range(n):
        u = u0 + (u1 - u0) * (k + 0.5) / n
        x, _, _ = model.advance_adaptive(x, u, h / n, rtol=1e-11)
    return x


@pytest.mark.parametrize("h", [0.05, 0.01])
def test_the_coupling_errors_are_the_local_error_of_the_held_input(open_fmu, truth_trim, h):
    """From the trim, one doStep of h with the trim input held, then the inputs of a ramp's end:
    the estimates match the difference between the ramp's state and the held one (to leading
    order in h: within 12 % at 0.05 s, 3 % at 0.01 s), for V, alpha, Q and M."""
    model, tr = truth_trim
    u0 = np.array(tr.input, dtype=float)
    u1 = u0 + np.array([0.2 * DEG, -0.02])
    p = open_fmu(PLANT).initialize(integrator_rtol=1e-11)
    p.step(h)
    x_held = _state(p)
    p.set(elevator_rad=u1[0], fuel_air_ratio=u1[1])
    true = _ramp_state(model, tr.state, u0, u1, h) - x_held
    tol = 0.12 if h > 0.02 else 0.03
    for name, i in (("velocity_m_s", StateIndex.VELOCITY), ("alpha_rad", StateIndex.ALPHA),
                    ("pitch_rate_rad_s", StateIndex.PITCH_RATE)):
        assert p.get("coupling_error_" + name) == pytest.approx(true[i], rel=tol), name
    a = model.atmosphere_state(x_held[StateIndex.ALTITUDE])[3]
    assert p.get("coupling_error_mach") == pytest.approx(true[StateIndex.VELOCITY] / a, rel=tol)


def test_the_coupling_errors_are_part_of_the_fmu_state(open_fmu):
    p = open_fmu(PLANT).initialize()
    p.step(0.05)
    held = p.get("elevator_rad")
    p.set(elevator_rad=held + 0.2 * DEG)
    est = p.get("coupling_error_alpha_rad")
    assert est != 0.0
    state = p.fmu.getFMUstate()
    p.set(elevator_rad=held)
    assert p.get("coupling_error_alpha_rad") == 0.0
    p.fmu.setFMUstate(state)
    assert p.get("coupling_error_alpha_rad") == est
    p.fmu.freeFMUstate(state)


def _first_discard(p, h=0.05, t_max=20.0):
    """Step until the FMU refuses; returns (outputs before the refused step, exception)."""
    while p.t < t_max:
        before = p.outputs()
        try:
            p.step(h)
        except FMICallException as exc:
            return before, exc
    raise AssertionError(f"no discard within {t_max} s")


def test_full_nose_up_elevator_leaves_the_envelope_with_discard(open_fmu):
    p = open_fmu(PLANT).initialize()
    p.set(elevator_rad=-15 * DEG, fuel_air_ratio=p.get("trim_fuel_air_ratio"))
    before, exc = _first_discard(p)
    assert exc.status == 2  # fmi2Discard
    t_fail = p.t
    after = p.outputs()
    reason = after.pop("stop_reason")
    assert (after.pop("stop_code"), after.pop("in_envelope")) == (1, False)
    assert {k: v for k, v in before.items() if k not in ("stop_code", "in_envelope", "stop_reason")} == after
    assert "alpha_rad=" in reason and "outside the allowed range" in reason
    discards = [m for m in p.messages if m[0] == "discard"]
    assert len(discards) == 1 and discards[0][1] == "logStatusDiscard"
    assert reason in discards[0][2] and f"{t_fail!r}" in discards[0][2]
    # the state was kept: a shorter step from the same communication point is accepted
    p.step(1e-4)
    assert (p.get("stop_code"), p.get("in_envelope"), p.get("stop_reason")) == (0, True, "")


def test_input_outside_the_limits_is_refused_with_its_own_code(open_fmu):
    p = open_fmu(PLANT).initialize()
    p.set(elevator_rad=-20 * DEG, fuel_air_ratio=p.get("trim_fuel_air_ratio"))
    with pytest.raises(FMICallException) as ei:
        p.step(0.01)
    assert ei.value.status == 2
    assert p.get("stop_code") == 2 and "elevator_rad=" in p.get("stop_reason")


@pytest.mark.parametrize("t_offset, h, match", [
    (1e-3, 0.01, "expected 0.01 s"),
    (-0.01, 0.01, "expected 0.01 s"),
    (0.0, 0.0, "communicationStepSize=0.0 must be a finite number > 0"),
    (0.0, -0.01, "must be a finite number > 0"),
])
def test_stepping_contract_violations_raise_with_expected_and_actual(open_fmu, t_offset, h, match):
    p = open_fmu(PLANT).initialize()
    p.step(0.01)
    with pytest.raises(FMICallException) as ei:
        p.fmu.doStep(currentCommunicationPoint=0.01 + t_offset, communicationStepSize=h)
    assert ei.value.status >= 3  # PythonFMU maps a Python exception to fmi2Error/fmi2Fatal
    assert "ValueError" in p.text() and match in p.text()


def test_contract_tolerates_rounding_of_the_master_clock(open_fmu):
    p = open_fmu(PLANT).initialize()
    p.set(elevator_rad=p.get("trim_elevator_rad"), fuel_air_ratio=p.get("trim_fuel_air_ratio"))
    t = 0.0
    for k in range(1, 11):  # integer ticks: t_k = k h differs from t_{k-1} + h by an ulp
        p.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=0.1)
        t = k * 0.1
    assert p.get("stop_code") == 0


def test_explicit_initial_state(open_fmu, truth_trim):
    model, tr = truth_trim
    x0 = tr.state.copy()
    x0[StateIndex.PITCH_RATE] = 0.01
    x0[StateIndex.ETA1] = 0.05
    params = {"init_mode": 1, **{f"init_{n}": float(v) for n, v in zip(STATE_NAMES, x0)}}
    p = open_fmu(PLANT).initialize(elevator_rad=0.1, fuel_air_ratio=0.6, integrator=0, **params)
    assert np.array_equal(_state(p), x0)
    assert (p.get("trim_elevator_rad"), p.get("trim_fuel_air_ratio")) == (0.1, 0.6)
    assert p.get("thrust_N_m") == model.loads(x0, [0.1, 0.6]).thrust_N_m
    p.step(0.02)
    assert np.array_equal(_state(p), model.advance(x0, [0.1, 0.6], 0.02))


def test_rigid_plant_and_parameter_overrides(open_fmu, truth_trim):
    _, tr = truth_trim
    rigid = open_fmu(PLANT).initialize(flexible=False)
    rigid.set(elevator_rad=rigid.get("trim_elevator_rad"), fuel_air_ratio=rigid.get("trim_fuel_air_ratio"))
    rigid.step(0.5)
    assert [rigid.get(n) for n in ("eta1_m", "eta2_m", "eta3_m", "eta1_dot_m_s")] == [0.0] * 4
    heavy = open_fmu(PLANT).initialize(vehicle_parameters_json=json.dumps({"mass_kg_m": 3400.0}))
    assert heavy.get("trim_fuel_air_ratio") != tr.fuel_air_ratio


@pytest.mark.parametrize("params, match", [
    ({"vehicle_parameters_json": "{mass_kg_m: 1}"}, "vehicle_parameters_json is not valid JSON"),
    ({"vehicle_parameters_json": '{"mass_kgm": 1}'}, "unknown keys"),
    ({"vehicle_parameters_json": '{"flexible": false}'}, "set the parameter only"),
    ({"init_mode": 2}, "init_mode=2"),
    ({"internal_step_max_s": 0.05}, "internal_step_max_s=0.05 outside the allowed range"),
    ({"init_mach": 14.0}, "init_mode=0: trim at init_mach=14.0"),
])
def test_bad_parameters_fail_initialization_with_the_reason(open_fmu, params, match):
    p = open_fmu(PLANT)
    p.fmu.setupExperiment(startTime=0.0)
    p.set(**params)
    p.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        p.fmu.exitInitializationMode()
    assert match in p.text()


def test_fixed_parameters_and_outputs_cannot_be_set_after_initialization(open_fmu):
    p = open_fmu(PLANT).initialize()
    with pytest.raises(FMICallException):
        p.set(init_mach=9.0)
    assert "parameter init_mach is fixed" in p.text()
    with pytest.raises(FMICallException):
        p.set(mach=9.0)
    assert "mach is an output" in p.text()
    p.set(elevator_rad=0.1)  # inputs can
    assert p.get("elevator_rad") == 0.1


def test_initial_unknowns_can_be_read_in_initialization_mode(open_fmu, truth_trim):
    _, tr = truth_trim
    p = open_fmu(PLANT)
    p.fmu.setupExperiment(startTime=0.0)
    p.fmu.enterInitializationMode()
    assert p.get("trim_elevator_rad") == tr.elevator_rad  # computed on demand
    p.set(init_altitude_m=tr.altitude_m + 1000.0)  # a parameter change re-initializes
    assert p.get("altitude_m") == tr.altitude_m + 1000.0
    p.fmu.exitInitializationMode()
    assert p.get("altitude_m") == tr.altitude_m + 1000.0 and math.isfinite(p.get("thrust_N_m"))


def test_real_outputs_read_in_any_order_or_subset_agree(open_fmu, truth_trim):
    """getReal takes the block fast path (a slice or an itemgetter of the step's output list)
    for runs, permutations and subsets of the Real outputs; mixed with inputs and parameters
    it reads attributes; nvr = 0 is a valid call.  Every way gives the per-variable values."""
    _, tr = truth_trim
    p = open_fmu(PLANT).initialize()
    p.set(elevator_rad=tr.elevator_rad, fuel_air_ratio=tr.fuel_air_ratio)
    outs = [v for v in p.md.modelVariables if v.causality == "output" and v.type == "Real"]
    mixed = outs[:3] + [p.var["elevator_rad"], p.var["init_mach"]] + outs[-1:]
    for k in range(3):
        p.step(0.01)
        single = {v.name: p.get(v.name) for v in list(p.var.values()) if v.type == "Real"}
        for group in (outs, outs[::-1], outs[4:9], outs[::3], outs[-2:], [outs[7]], mixed):
            got = p.fmu.getReal([v.valueReference for v in group])
            assert got == [single[v.name] for v in group]
        assert p.fmu.getReal([]) == []
    assert single["flight_path_angle_rad"] == single["pitch_angle_rad"] - single["alpha_rad"]
    assert single["trim_elevator_rad"] == tr.elevator_rad and single["mach"] > 8.8


def test_the_error_controlled_integrator_tracks_rk4_takes_the_hosts_tolerance_and_restores_exactly(open_fmu):
    """integrator = 1 (Dormand-Prince 5(4)) and 2 (Tsitouras 5(4)): close to the fixed-substep
    RK4 over 0.5 s of an elevator step, looser with a looser fmi2SetupExperiment tolerance,
    bit-identical after a state restore (the step-size memory is part of the state); the same
    in the CDM plant."""
    names = ("velocity_m_s", "alpha_rad", "pitch_rate_rad_s", "altitude_m", "eta1_m")

    def run(integrator, h, tolerance=None, fmu=PLANT):
        p = open_fmu(fmu)
        p.fmu.setupExperiment(startTime=0.0, tolerance=tolerance)
        p.set(integrator=integrator)
        p.fmu.enterInitializationMode()
        p.fmu.exitInitializationMode()
        p.set(elevator_rad=p.get("trim_elevator_rad") + 0.0005)
        n = int(round(0.5 / h))
        for k in range(n):
            p.step(h)
            if k == n // 2:
                state, t_saved = p.fmu.getFMUstate(), p.t
        x = np.array([p.get(v) for v in names])
        p.fmu.setFMUstate(state)
        p.t = t_saved
        for _ in range(n // 2 + 1, n):
            p.step(h)
        assert np.array_equal(x, [p.get(v) for v in names])  # the restored run is the same run
        return x

    fine = run(0, 0.0005)
    scale = np.maximum(np.abs(fine), 1e-3)
    tight = np.max(np.abs(run(1, 0.05, tolerance=1e-8) - fine) / scale)
    default = np.max(np.abs(run(1, 0.05) - fine) / scale)  # integrator_rtol 1e-6
    loose = np.max(np.abs(run(1, 0.05, tolerance=1e-5) - fine) / scale)
    assert tight < 1e-7 and tight < default < loose < 1e-4  # measured 2.8e-9, 2.1e-7 and, at 1e-5, above
    assert default < 1e-6
    tsit = run(2, 0.05, tolerance=1e-8)
    assert np.max(np.abs(tsit - fine) / scale) < 1e-7 and not np.array_equal(tsit, run(1, 0.05, tolerance=1e-8))
    cdm_fine = run(0, 0.0005, fmu=CDM_PLANT)
    for integrator in (1, 2):
        cdm = np.max(np.abs(run(integrator, 0.05, fmu=CDM_PLANT) - cdm_fine) / np.maximum(np.abs(cdm_fine), 1e-3))
        assert cdm < 1e-6
    p = open_fmu(PLANT)
    p.fmu.setupExperiment(startTime=0.0)
    p.set(integrator=3)
    p.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        p.fmu.exitInitializationMode()
    assert "integrator=3 is not allowed" in p.text()


def test_derivative_evaluations_count_the_integrators_work_along_accepted_steps(open_fmu):
    """RK4: 4 per substep (h = 0.01 s with internal_step_max_s 2.5 ms: 4 substeps, 16); the
    error-controlled integrator: at least 7 per internal step, and a restored state restores
    the count (a rolled-back step is not counted)."""
    counts = {}
    for integrator in (0, 1):
        p = open_fmu(PLANT)
        p.fmu.setupExperiment(startTime=0.0)
        p.set(integrator=integrator)
        p.fmu.enterInitializationMode()
        p.fmu.exitInitializationMode()
        assert p.get("derivative_evaluations") == 0
        p.step(0.01)
        state, t_saved, first = p.fmu.getFMUstate(), p.t, p.get("derivative_evaluations")
        p.step(0.01)
        second = p.get("derivative_evaluations")
        p.fmu.setFMUstate(state)
        p.t = t_saved
        assert p.get("derivative_evaluations") == first
        p.step(0.01)
        assert p.get("derivative_evaluations") == second
        counts[integrator] = (first, second)
    assert counts[0] == (16, 32)
    assert counts[1][0] >= 7 and counts[1][1] > counts[1][0]
