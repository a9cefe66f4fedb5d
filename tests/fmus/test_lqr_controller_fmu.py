"""The LQR controller FMU: validation, declared feedthrough, the law through FMI, state save/restore."""
from __future__ import annotations

import json

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from hsv_components.control.lqr import LqrController, design_lqr
from hsv_components.state import N_STATES, StateIndex
from conftest import assert_same_trim

LQR = "HsvLqrController"
pytestmark = pytest.mark.integration
_S = StateIndex
_DESIGN_OUTPUTS = {"trim_velocity_m_s", "trim_alpha_rad", "trim_flight_path_angle_rad",
                   "trim_elevator_rad", "trim_fuel_air_ratio"}


@pytest.fixture(scope="module")
def designs():
    return {"v_alpha": design_lqr(output="v_alpha"), "v_gamma": design_lqr(output="v_gamma")}


def _inputs(tr, dv=0.0, dalpha=0.0, dq=0.0, dh=0.0, dtheta=0.0, dde=0.0, dphi=0.0, v_step=0.0,
            alpha_step=0.0, gamma_step=0.0):
    x = tr.state
    return dict(velocity_m_s=float(x[_S.VELOCITY]) + dv, alpha_rad=float(x[_S.ALPHA]) + dalpha,
                pitch_rate_rad_s=float(x[_S.PITCH_RATE]) + dq, altitude_m=float(x[_S.ALTITUDE]) + dh,
                pitch_angle_rad=float(x[_S.PITCH_ANGLE]) + dtheta,
                elevator_rad=float(tr.input[0]) + dde, fuel_air_ratio=float(tr.input[1]) + dphi,
                velocity_ref_m_s=float(x[_S.VELOCITY]) + v_step,
                alpha_ref_rad=float(x[_S.ALPHA]) + alpha_step,
                gamma_ref_rad=float(x[_S.PITCH_ANGLE] - x[_S.ALPHA]) + gamma_step)


def _x(ins) -> np.ndarray:
    x = np.zeros(N_STATES)
    for name, i in (("velocity_m_s", _S.VELOCITY), ("alpha_rad", _S.ALPHA),
                    ("pitch_rate_rad_s", _S.PITCH_RATE), ("altitude_m", _S.ALTITUDE),
                    ("pitch_angle_rad", _S.PITCH_ANGLE)):
        x[i] = ins[name]
    return x


def _refs(ctrl, ins):
    if ctrl.output == "v_alpha":
        return (ins["velocity_ref_m_s"], ins["alpha_ref_rad"]), {}
    return (ins["velocity_ref_m_s"],), {"gamma_ref_rad": ins["gamma_ref_rad"]}


def test_validates_and_declares_direct_feedthrough(fmu_paths, model_descriptions):
    assert validate_fmu(str(fmu_paths[LQR])) == []
    md = model_descriptions[LQR]
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    assert inputs == {"velocity_m_s", "alpha_rad", "pitch_rate_rad_s", "altitude_m", "pitch_angle_rad",
                      "elevator_rad", "fuel_air_ratio", "velocity_ref_m_s", "alpha_ref_rad",
                      "gamma_ref_rad"}
    seen = set()
    for unknown in md.outputs:
        name = unknown.variable.name
        seen.add(name)
        assert unknown.dependencies is not None, name
        deps = {d.name for d in unknown.dependencies}
        assert deps == (set() if name in _DESIGN_OUTPUTS else inputs), name
    assert {"elevator_cmd_rad", "fuel_air_ratio_cmd", "elevator_cmd_beyond_limit",
            "fuel_air_ratio_cmd_beyond_limit", "velocity_error_integral_m",
            "angle_error_integral_rad_sec"} | _DESIGN_OUTPUTS == seen
    kinds = {v.name: (v.type, v.variability) for v in md.modelVariables}
    assert kinds["performance_output"] == ("Integer", "fixed")
    assert kinds["elevator_cmd_beyond_limit"] == ("Boolean", "discrete")
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate


def test_defaults_command_the_table_3_1_trim(open_fmu, designs):
    """Unconnected, at its start values, the controller commands the trim of its design."""
    d = designs["v_alpha"]
    h = open_fmu(LQR).initialize()
    assert h.get("trim_velocity_m_s") == float(d.trim.state[_S.VELOCITY])
    assert h.get("trim_elevator_rad") == float(d.trim.input[0])
    assert h.get("elevator_cmd_rad") == pytest.approx(float(d.trim.input[0]), abs=1e-12)
    assert h.get("fuel_air_ratio_cmd") == pytest.approx(float(d.trim.input[1]), abs=1e-12)
    assert h.get("velocity_error_integral_m") == 0.0
    assert not h.get("elevator_cmd_beyond_limit") and not h.get("fuel_air_ratio_cmd_beyond_limit")
    h.close()


@pytest.mark.parametrize("output, code", [("v_alpha", 0), ("v_gamma", 1)])
def test_law_through_fmi_equals_the_library(open_fmu, designs, output, code):
    d = designs[output]
    ctrl = d.controller()
    ins = _inputs(d.trim, dv=-3.0, dalpha=2e-3, dq=-1e-3, dh=25.0, dtheta=1.5e-3, dde=1e-3,
                  dphi=-0.01, v_step=30.48, alpha_step=-1e-3, gamma_step=2e-3)
    h = open_fmu(LQR).initialize(performance_output=code, init_velocity_error_integral_m=1.5,
                                 **ins)
    x = _x(ins)
    pos = (ins["elevator_rad"], ins["fuel_air_ratio"])
    args, kw = _refs(ctrl, ins)
    xi = np.array([1.5, 0.0])
    direct = ctrl.evaluate(x, pos, xi, *args, **kw)
    assert h.get("elevator_cmd_rad") == direct.elevator_cmd_rad
    assert h.get("fuel_air_ratio_cmd") == direct.fuel_air_ratio_cmd
    # the held-input step: xi(t+h) = xi + h (r - z), then the law at the current inputs
    for k, step in enumerate((0.01, 0.002, 0.05)):
        ins["alpha_rad"] += 1e-4 * (k + 1)
        ins["velocity_m_s"] += 0.2
        h.set(alpha_rad=ins["alpha_rad"], velocity_m_s=ins["velocity_m_s"])
        x = _x(ins)
        xi = ctrl.advance_integrator(xi, x, *args, **kw, step_s=step)
        direct = ctrl.evaluate(x, pos, xi, *args, **kw)
        h.step(step)
        assert h.get("velocity_error_integral_m") == xi[0]
        assert h.get("angle_error_integral_rad_sec") == xi[1]
        assert h.get("elevator_cmd_rad") == direct.elevator_cmd_rad
        assert h.get("fuel_air_ratio_cmd") == direct.fuel_air_ratio_cmd
        assert h.get("elevator_cmd_beyond_limit") == direct.elevator_beyond_limit
        assert h.get("fuel_air_ratio_cmd_beyond_limit") == direct.fuel_air_ratio_beyond_limit
    h.close()


def test_raw_commands_and_beyond_limit_flags(open_fmu, designs):
    d = designs["v_alpha"]
    ins = _inputs(d.trim, v_step=3000.0)  # an absurd reference: the integrator winds up
    h = open_fmu(LQR).initialize(**ins)
    for _ in range(20):
        h.step(1.0)
    phi = h.get("fuel_air_ratio_cmd")
    assert phi > 1.1  # not clipped
    assert h.get("fuel_air_ratio_cmd_beyond_limit") is True or h.get("fuel_air_ratio_cmd_beyond_limit") == 1
    h.close()


def test_direct_feedthrough_without_a_step(open_fmu, designs):
    """After setReal of a measured input the commands follow without a doStep (FMI 2.0 direct
    feedthrough); the next step is the one of a run that did not look."""
    d = designs["v_alpha"]
    ins = _inputs(d.trim)
    moved = _inputs(d.trim, dalpha=1e-3)
    a, b = open_fmu(LQR).initialize(**ins), open_fmu(LQR).initialize(**ins)
    before = a.get("elevator_cmd_rad")
    for h in (a, b):
        h.set(**moved)
    assert a.get("elevator_cmd_rad") != before
    for h in (a, b):
        h.step(0.01)
    assert a.real_outputs().tobytes() == b.real_outputs().tobytes()
    a.close()
    b.close()


def test_controller_json_is_used_as_is(open_fmu, designs):
    law = designs["v_gamma"].controller().to_dict()
    law["gain"] = (np.array(law["gain"]) * 0.5).tolist()
    ctrl = LqrController.from_dict(law)
    ins = _inputs(designs["v_gamma"].trim, dv=2.0, gamma_step=1e-3)
    h = open_fmu(LQR).initialize(controller_json=json.dumps(law), **ins)
    args, kw = _refs(ctrl, ins)
    direct = ctrl.evaluate(_x(ins), (ins["elevator_rad"], ins["fuel_air_ratio"]), (0.0, 0.0),
                           *args, **kw)
    assert h.get("elevator_cmd_rad") == direct.elevator_cmd_rad
    h.close()


def test_state_restore_is_bit_identical(open_fmu, designs):
    ins = _inputs(designs["v_alpha"].trim, v_step=10.0, alpha_step=5e-4)
    h = open_fmu(LQR).initialize(**ins)
    h.step(0.01)
    saved = h.fmu.getFMUstate()
    blob = h.fmu.serializeFMUstate(saved)
    t_saved = h.t

    def path(handle):
        out = []
        for k in range(6):
            handle.set(alpha_rad=ins["alpha_rad"] + 1e-4 * k, velocity_m_s=ins["velocity_m_s"] + 0.1 * k)
            handle.step(0.01 + 0.001 * k)
            out.append((handle.real_outputs().tobytes(), handle.get("fuel_air_ratio_cmd_beyond_limit")))
        return out

    a = path(h)
    assert h.get("velocity_error_integral_m") != 0.0
    h.fmu.setFMUstate(saved)
    h.t = t_saved
    assert path(h) == a
    # into a fresh, only instantiated instance: the law comes from the state, not a new design
    g = open_fmu(LQR)
    g.fmu.setFMUstate(g.fmu.deSerializeFMUstate(blob))
    g.t = t_saved
    assert path(g) == a
    h.fmu.freeFMUstate(saved)
    h.close()
    g.close()


def test_docs_interface_table_covers_every_variable():
    """docs/fmus.md '### HsvLqrController' lists every variable with its causality and unit."""
    import importlib.util

    from conftest import FMUS_DIR
    from hsv_fmu_support.units import unit_for_name
    from test_docs import _section_rows
    # under a private name: the FMUs of this process must import their own script module
    spec = importlib.util.spec_from_file_location("_doc_hsv_lqr_controller_fmu",
                                                  FMUS_DIR / "hsv_lqr_controller_fmu.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    table = module.HsvLqrController.VARIABLES
    rows = _section_rows("HsvLqrController")
    assert sorted(v.name for v in table if v.name not in rows) == []
    assert sorted(set(rows) - {v.name for v in table}) == []
    for v in table:
        causality, units = rows[v.name]
        assert causality == v.causality, v.name
        unit = unit_for_name(v.name) if v.type == "Real" else None
        if unit is not None:
            assert unit.name in units, (v.name, units)


def test_start_values_are_the_table_3_1_trim():
    """The trim spelled out in the FMU script (so that importing it solves none) is the truth
    model's trim at Table 3.1, to the solver's round-off (:data:`conftest.TRIM_ULPS`)."""
    import hsv_lqr_controller_fmu as fmu
    from hsv_components.control.lqr import TABLE_3_1_ALTITUDE_M, TABLE_3_1_GAMMA_RAD, TABLE_3_1_MACH
    from hsv_components.operating_points.trim import trim
    from hsv_components.physics.truth_model import TruthModel

    tr = trim(TruthModel(), mach=TABLE_3_1_MACH, altitude_m=TABLE_3_1_ALTITUDE_M,
              gamma_rad=TABLE_3_1_GAMMA_RAD)
    assert_same_trim(tr.state, fmu.TRIM_STATE_AT_DEFAULT, "TRIM_STATE_AT_DEFAULT")
    assert_same_trim(tr.input, fmu.TRIM_INPUTS_AT_DEFAULT, "TRIM_INPUTS_AT_DEFAULT")
