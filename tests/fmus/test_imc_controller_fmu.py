"""The IMC controller FMU: validation, declared feedthrough, the law through FMI (the thesis's law
and the limit-aware law), state, tunable gains."""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from hsv_components.control.imc import ImcController, TABLE_4_3
from hsv_components.control.limit_aware import LimitFlag, Measurement, build_controller

IMC = "HsvImcController"
pytestmark = pytest.mark.integration


def _inputs(model_and_trim, mach_ref):
    tr = model_and_trim[1]
    x = tr.state
    return dict(mach=tr.mach, flight_path_angle_rad=float(x[4] - x[1]), alpha_rad=float(x[1]),
                pitch_rate_rad_s=float(x[2]), altitude_m=float(x[3]), eta1_m=float(x[5]),
                eta2_m=float(x[7]), eta3_m=float(x[9]), fuel_air_ratio=float(tr.fuel_air_ratio),
                elevator_rad=float(tr.elevator_rad), mach_ref=mach_ref, gamma_ref_rad=0.0)


def _measurement(ins):
    return Measurement(ins["mach"], ins["flight_path_angle_rad"], ins["alpha_rad"], ins["pitch_rate_rad_s"],
                       ins["altitude_m"], (ins["eta1_m"], ins["eta2_m"], ins["eta3_m"]), ins["elevator_rad"],
                       ins["fuel_air_ratio"])


def test_validates_and_declares_direct_feedthrough(fmu_paths, model_descriptions):
    assert validate_fmu(str(fmu_paths[IMC])) == []
    md = model_descriptions[IMC]
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    for unknown in md.outputs:
        assert unknown.dependencies is not None
        if unknown.variable.name.startswith("trim_offset_"):  # fixed at initialization
            assert unknown.dependencies == [], unknown.variable.name
        else:
            assert {d.name for d in unknown.dependencies} == inputs, unknown.variable.name


def test_law_through_fmi_equals_the_library(open_fmu, truth_trim):
    ins = _inputs(truth_trim, 10.5)
    h = open_fmu(IMC).initialize(limit_aware=False, **ins)
    direct = ImcController(variant="exact").evaluate(
        ins["mach"], ins["flight_path_angle_rad"], ins["alpha_rad"], ins["pitch_rate_rad_s"],
        ins["altitude_m"], (ins["eta1_m"], ins["eta2_m"], ins["eta3_m"]), 10.5, 0.0,
        phi_measured=ins["fuel_air_ratio"])
    assert h.get("elevator_cmd_rad") == pytest.approx(direct.elevator_cmd_rad, rel=1e-9, abs=1e-12)
    assert h.get("fuel_air_ratio_cmd") == pytest.approx(direct.fuel_air_ratio_cmd, rel=1e-9, abs=1e-12)
    assert h.get("flags") == direct.flags
    assert math.isfinite(h.get("alpha_ref_rad"))
    h.step(0.01)
    assert h.get("elevator_cmd_rad") == pytest.approx(direct.elevator_cmd_rad, rel=1e-9, abs=1e-12)
    h.close()


def test_state_restore_is_bit_identical_and_gains_are_tunable(open_fmu, truth_trim):
    ins = _inputs(truth_trim, 8.95)
    h = open_fmu(IMC).initialize(limit_aware=False, **ins)
    h.step(0.01)
    saved = h.fmu.getFMUstate()
    t_saved = h.t

    def path():
        out = []
        for k in range(5):
            h.set(alpha_rad=ins["alpha_rad"] + 1e-4 * k, mach=ins["mach"] + 1e-3 * k)
            h.step(0.01)
            out.append(h.real_outputs().tobytes())
        return out

    a = path()
    h.fmu.setFMUstate(saved)
    h.t = t_saved
    assert path() == a
    before = h.get("elevator_cmd_rad")
    h.set(k2_1_s=float(TABLE_4_3[1]))  # a tunable parameter, between steps
    h.set(flight_path_angle_rad=1e-3)
    h.step(0.01)
    other = ImcController(variant="exact").evaluate(
        ins["mach"] + 4e-3, 1e-3, ins["alpha_rad"] + 4e-4, ins["pitch_rate_rad_s"], ins["altitude_m"],
        (ins["eta1_m"], ins["eta2_m"], ins["eta3_m"]), 8.95, 0.0, phi_measured=ins["fuel_air_ratio"])
    assert h.get("elevator_cmd_rad") != before
    assert h.get("elevator_cmd_rad") != pytest.approx(other.elevator_cmd_rad, rel=1e-6)  # K2 changed
    h.fmu.freeFMUstate(saved)
    h.close()


def test_trim_offset_makes_the_first_commands_the_trim_inputs(open_fmu, truth_trim):
    """With trim_offset the FMU solves the offset at initialization (from the trim inputs it is
    given) and keeps it through steps and a state restore; the library gives the same offset."""
    from hsv_components.control.trim_offset import solve_trim_offset
    tr = truth_trim[1]
    ins = _inputs(truth_trim, 10.5)  # the first command already asks for a new Mach: d ignores it
    h = open_fmu(IMC).initialize(limit_aware=False, trim_offset=True, trim_elevator_rad=float(tr.elevator_rad),
                                 trim_fuel_air_ratio=float(tr.fuel_air_ratio), **ins)
    lib = solve_trim_offset(ImcController(variant="exact"), ins["mach"], ins["flight_path_angle_rad"],
                            ins["alpha_rad"], ins["pitch_rate_rad_s"], ins["altitude_m"],
                            (ins["eta1_m"], ins["eta2_m"], ins["eta3_m"]), float(tr.elevator_rad),
                            float(tr.fuel_air_ratio))
    assert h.get("trim_offset_elevator_rad") == lib.offset.elevator_rad != 0.0
    assert h.get("trim_offset_fuel_air_ratio") == lib.offset.fuel_air_ratio != 0.0
    saved = h.fmu.getFMUstate()
    h.set(mach_ref=ins["mach"])  # the command that holds the trim
    h.step(0.01)
    assert h.get("elevator_cmd_rad") == pytest.approx(tr.elevator_rad, abs=1e-12)
    assert h.get("fuel_air_ratio_cmd") == pytest.approx(tr.fuel_air_ratio, abs=1e-12)
    first = h.real_outputs().tobytes()
    h.fmu.setFMUstate(saved)
    h.t = 0.0
    h.set(mach_ref=ins["mach"])
    h.step(0.01)
    assert h.real_outputs().tobytes() == first
    h.fmu.freeFMUstate(saved)
    h.close()
    off = open_fmu(IMC).initialize(limit_aware=False, **ins)
    assert off.get("trim_offset_elevator_rad") == 0.0 and off.get("trim_offset_fuel_air_ratio") == 0.0
    off.close()


def test_trim_offset_with_a_trim_input_outside_the_travel_fails_initialization(open_fmu, truth_trim):
    ins = _inputs(truth_trim, 8.89)
    h = open_fmu(IMC)
    with pytest.raises(Exception):
        h.initialize(limit_aware=False, trim_offset=True, trim_elevator_rad=0.0, trim_fuel_air_ratio=1.5, **ins)
    assert any("trim_fuel_air_ratio=1.5" in m[2] for m in h.messages), h.messages
    h.close()


# ---------------------------------------------------------------------------------------------
# the limit-aware law (the FMU's default)
def _steps(ins, n, dt=0.01):
    """A made-up measured path off the trim (the internal states move), with the commands."""
    out = []
    for k in range(1, n + 1):
        d = dict(ins)
        d.update(alpha_rad=ins["alpha_rad"] + 2e-4 * math.sin(0.9 * k), mach=ins["mach"] + 1e-4 * k,
                 pitch_rate_rad_s=1e-3 * math.cos(1.1 * k), flight_path_angle_rad=5e-5 * k,
                 elevator_rad=ins["elevator_rad"] + 1e-3 * math.sin(0.5 * k))
        out.append((d, dt * (1.0 + 0.5 * (k % 3))))  # variable step sizes
    return out


def test_limit_aware_law_through_fmi_equals_the_library(open_fmu, truth_trim):
    """Initialization and variable steps through FMI give the library's LimitAwareImc exactly."""
    ins = _inputs(truth_trim, 10.5)
    ins["gamma_ref_rad"] = 0.3 * math.pi / 180.0
    h = open_fmu(IMC).initialize(**ins)
    lib = build_controller()
    lib.initialize(_measurement(ins), 10.5, ins["gamma_ref_rad"])
    out = lib.output(_measurement(ins), 10.5, ins["gamma_ref_rad"])
    assert h.get("elevator_cmd_rad") == out.law.elevator_cmd_rad
    assert h.get("fuel_air_ratio_cmd") == out.law.fuel_air_ratio_cmd
    assert h.get("limit_flags") == out.limit_flags
    for d, dt in _steps(ins, 12):
        h.set(**{k: v for k, v in d.items() if k != "mach_ref"})
        h.step(dt)
        out = lib.advance(_measurement(d), 10.5, d["gamma_ref_rad"], dt)
        assert h.get("elevator_cmd_rad") == out.law.elevator_cmd_rad
        assert h.get("fuel_air_ratio_cmd") == out.law.fuel_air_ratio_cmd
        assert h.get("gamma_ref_shaped_rad") == out.gamma_ref_shaped_rad
        assert h.get("d_q_rad_s2") == out.disturbance[2]
    # the command filter moved the flight-path reference at its rate limit, towards 0.3 deg
    assert 0.0 < h.get("gamma_ref_shaped_rad") < ins["gamma_ref_rad"]
    assert h.get("limit_flags") & int(LimitFlag.GAMMA_RATE_LIMITED)
    h.close()


def test_limit_aware_state_restore_is_bit_identical(open_fmu, truth_trim):
    """The observer's and the filter's states are in the FMU state: a restore repeats the path
    bit for bit (a variable-step master rolls back at every step)."""
    ins = _inputs(truth_trim, 10.5)
    ins["gamma_ref_rad"] = -0.5 * math.pi / 180.0
    h = open_fmu(IMC).initialize(**ins)
    path = _steps(ins, 8)
    for d, dt in path[:3]:
        h.set(**d)
        h.step(dt)
    saved = h.fmu.getFMUstate()
    t_saved = h.t

    def rest():
        out = []
        for d, dt in path[3:]:
            h.set(**d)
            h.step(dt)
            out.append(h.real_outputs().tobytes())
            d_q.append(h.get("d_q_rad_s2"))
        return out

    d_q = []
    a = rest()
    h.fmu.setFMUstate(saved)
    h.t = t_saved
    assert rest() == a
    # a changed gain rebuilds the law and keeps the internal states
    h.fmu.setFMUstate(saved)
    h.t = t_saved
    h.set(k3_1_s=2.0)
    d, dt = path[3]
    h.set(**d)
    h.step(dt)
    assert h.real_outputs().tobytes() != a[0]
    # the observer's estimate depends on the measurements only: the same after the restore
    assert h.get("d_q_rad_s2") == d_q[0]
    h.fmu.freeFMUstate(saved)
    h.close()


def test_limit_aware_holds_the_truth_model_trim_on_its_manifold(open_fmu, truth_trim):
    """At the truth model's trim the observer (started on a plant at rest) makes the law's
    references the trim itself: alpha_r = alpha, Q_r = 0, and the commands are the trim inputs,
    although the design model is off there (the thesis's law alone is not)."""
    tr = truth_trim[1]
    ins = _inputs(truth_trim, float(truth_trim[1].mach))
    h = open_fmu(IMC).initialize(**ins)
    for _ in range(3):
        h.step(0.05)
        assert h.get("alpha_ref_rad") == pytest.approx(ins["alpha_rad"], abs=1e-12)
        assert h.get("q_ref_rad_s") == pytest.approx(0.0, abs=1e-12)
        assert h.get("elevator_cmd_rad") == pytest.approx(tr.elevator_rad, abs=1e-11)
        assert h.get("fuel_air_ratio_cmd") == pytest.approx(tr.fuel_air_ratio, abs=1e-11)
    assert h.get("d_q_rad_s2") != 0.0  # the design model's mismatch there, estimated
    h.close()
    thesis = open_fmu(IMC).initialize(limit_aware=False, **ins)
    assert abs(thesis.get("alpha_ref_rad") - ins["alpha_rad"]) > 1e-3  # about 0.2 deg off
    thesis.close()


def test_limit_aware_refuses_the_trim_offset(open_fmu, truth_trim):
    ins = _inputs(truth_trim, 8.89)
    h = open_fmu(IMC)
    with pytest.raises(Exception):
        h.initialize(trim_offset=True, **ins)
    assert any("trim_offset=true applies to the thesis law only" in m[2] for m in h.messages), h.messages
    h.close()


@pytest.mark.parametrize("name, value, fragment", [
    ("gamma_rate_limit_rad_s", 0.0, "gamma_rate_limit_rad_s=0.0 is not allowed: must be finite and > 0"),
    ("observer_bandwidth_q_1_s", -1.0, "observer bandwidths_1_s="),
    ("ceiling_phi_margin", 0.5, "0.5"),
    ("altitude_hold_gain_1_s", -0.1, "altitude_hold_gain_1_s=-0.1 is not allowed"),
])
def test_limit_aware_settings_out_of_range_fail_initialization_with_the_name(open_fmu, truth_trim, name, value,
                                                                             fragment):
    ins = _inputs(truth_trim, 8.89)
    h = open_fmu(IMC)
    with pytest.raises(Exception):
        h.initialize(**{name: value}, **ins)
    assert any(fragment in m[2] for m in h.messages), h.messages
    h.close()


@pytest.mark.parametrize("limit_aware", [True, False])
def test_direct_feedthrough_without_a_step_and_without_a_trace(open_fmu, truth_trim, limit_aware):
    """FMI 2.0 direct feedthrough: after setReal of a command, getReal of the elevator command
    gives the new value without a doStep (a host that evaluates outputs between steps gets no
    stale command); the peek leaves no trace: the next step is bit for bit the one of a run that
    did not look."""
    ins = _inputs(truth_trim, float(truth_trim[1].mach))
    a = open_fmu(IMC).initialize(limit_aware=limit_aware, **ins)
    b = open_fmu(IMC).initialize(limit_aware=limit_aware, **ins)
    for h in (a, b):
        h.step(0.01)
    before = a.get("elevator_cmd_rad")
    # a measured input: the law answers at once (a changed mach_ref would not move the
    # limit-aware law's commands before a step: its reference filter has to integrate first)
    a.set(alpha_rad=ins["alpha_rad"] + 1e-3)
    b.set(alpha_rad=ins["alpha_rad"] + 1e-3)
    peeked = a.get("elevator_cmd_rad")
    assert peeked != before  # the new command, no doStep
    # the library's law at the new inputs and the state after the step
    moved = dict(ins, alpha_rad=ins["alpha_rad"] + 1e-3)
    if limit_aware:
        lib = build_controller()
        lib.initialize(_measurement(ins), ins["mach_ref"], ins["gamma_ref_rad"])
        lib.advance(_measurement(ins), ins["mach_ref"], 0.0, 0.01)
        expected = lib.output(_measurement(moved), ins["mach_ref"], 0.0).law.elevator_cmd_rad
    else:
        lib = ImcController(variant="exact")
        lib.evaluate(ins["mach"], 0.0, ins["alpha_rad"], 0.0, ins["altitude_m"],
                     (ins["eta1_m"], ins["eta2_m"], ins["eta3_m"]), ins["mach_ref"], 0.0, ins["fuel_air_ratio"])
        expected = lib.evaluate(ins["mach"], 0.0, moved["alpha_rad"], 0.0, ins["altitude_m"],
                                (ins["eta1_m"], ins["eta2_m"], ins["eta3_m"]), ins["mach_ref"], 0.0,
                                ins["fuel_air_ratio"]).elevator_cmd_rad
    assert peeked == pytest.approx(expected, abs=1e-12)
    for h in (a, b):
        h.step(0.01)
    assert a.real_outputs().tobytes() == b.real_outputs().tobytes()
    a.close()
    b.close()
