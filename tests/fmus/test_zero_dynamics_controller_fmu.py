"""The zero-dynamics controller FMU through fmpy: validation, declared feedthrough, the law of the
library at the same inputs, the flags, the hold of the last valid command, state save/restore."""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from hsv_components.design_model.cdm_fit import fitted_cdm_model
from hsv_components.units import DEG
from hsv_components.control.zero_dynamics import TABLE_4_1_ALTITUDE_M, zero_dynamics_law

ZD = "HsvZeroDynamicsController"
pytestmark = pytest.mark.integration
#: the inputs the law uses, in the FMU's and the library's order
USED = ("mach", "flight_path_angle_rad", "alpha_rad", "altitude_m", "eta1_m", "eta2_m", "eta3_m")
ETA = (0.0529, 0.00315, -0.00145)  # near the static deflection at the Table 4.1 equilibrium
STATUS = {"ok": 0, "no_real_root": 1, "singular_alpha": 2, "degenerate": 3}


def _inputs(alpha_deg, mach=10.75, gamma_deg=0.0):
    return dict(mach=mach, flight_path_angle_rad=gamma_deg * DEG, alpha_rad=alpha_deg * DEG,
                pitch_rate_rad_s=0.0, altitude_m=TABLE_4_1_ALTITUDE_M, eta1_m=ETA[0], eta2_m=ETA[1],
                eta3_m=ETA[2], fuel_air_ratio=0.5)


def _library(ins, **options):
    return zero_dynamics_law(fitted_cdm_model(), ins["mach"], ins["flight_path_angle_rad"],
                             ins["alpha_rad"], ins["altitude_m"],
                             (ins["eta1_m"], ins["eta2_m"], ins["eta3_m"]), **options)


def _all_finite(h):
    return bool(np.all(np.isfinite(h.real_outputs())))


def test_validates_and_declares_feedthrough_from_the_used_inputs(fmu_paths, model_descriptions):
    assert validate_fmu(str(fmu_paths[ZD])) == []
    md = model_descriptions[ZD]
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    assert inputs == set(USED) | {"pitch_rate_rad_s", "fuel_air_ratio"}  # the IMC FMU's measurements
    assert {u.variable.name for u in md.outputs} >= {"elevator_cmd_rad", "fuel_air_ratio_cmd"}
    for unknown in md.outputs:
        assert {d.name for d in unknown.dependencies} == set(USED), unknown.variable.name


@pytest.mark.parametrize("options", [{}, {"phi_equation": 1}, {"small_angle": True}],
                         ids=["exact_gamma", "exact_mach", "small_angle"])
def test_commands_equal_the_library_law(open_fmu, options):
    lib_options = {"small_angle": options.get("small_angle", False),
                   "phi_equation": ("gamma", "mach")[options.get("phi_equation", 0)]}
    ins = _inputs(0.9545)
    h = open_fmu(ZD).initialize(**ins, **options)
    for alpha_deg, gamma_deg, mach in [(0.9545, 0.0, 10.75), (2.0, 0.5, 10.7), (-1.0, -1.0, 11.0)]:
        ins = _inputs(alpha_deg, mach, gamma_deg)
        if (alpha_deg, gamma_deg) != (0.9545, 0.0):
            h.set(**ins)
            h.step(0.01)
        law = _library(ins, **lib_options)
        assert law.ok
        assert h.get("elevator_cmd_rad") == pytest.approx(law.elevator_rad, rel=1e-12, abs=1e-15)
        assert h.get("fuel_air_ratio_cmd") == pytest.approx(law.fuel_air_ratio, rel=1e-12, abs=1e-15)
        assert h.get("law_status") == 0 and not h.get("singular")
        a, b, c = law.quadratic
        assert h.get("discriminant_ratio") == pytest.approx(law.discriminant / (b * b + 4 * abs(a * c)),
                                                            rel=1e-12)
        assert 0.0 < h.get("discriminant_ratio") <= 1.0
    # the unused inputs change nothing
    before = h.real_outputs()
    h.set(pitch_rate_rad_s=0.3, fuel_air_ratio=1.0)
    h.step(0.01)
    assert np.array_equal(h.real_outputs(), before)


def test_beyond_limit_flags_do_not_clip(open_fmu):
    h = open_fmu(ZD).initialize(**_inputs(0.9545))
    assert not h.get("elevator_cmd_beyond_limit") and not h.get("fuel_air_ratio_cmd_beyond_limit")
    for alpha_deg, de_beyond, phi_beyond in [(5.0, False, True), (8.0, True, True), (-3.0, True, True)]:
        ins = _inputs(alpha_deg)
        h.set(**ins)
        h.step(0.01)
        law = _library(ins)
        assert h.get("law_status") == 0
        assert h.get("elevator_cmd_rad") == pytest.approx(law.elevator_rad, rel=1e-12)  # not clipped
        assert h.get("fuel_air_ratio_cmd") == pytest.approx(law.fuel_air_ratio, rel=1e-12)
        assert bool(h.get("elevator_cmd_beyond_limit")) is de_beyond, alpha_deg
        assert bool(h.get("fuel_air_ratio_cmd_beyond_limit")) is phi_beyond, alpha_deg


@pytest.mark.parametrize("alpha_deg, status", [(12.0, "no_real_root"), (0.005, "singular_alpha")])
def test_undefined_law_holds_the_last_valid_command_and_flags_it(open_fmu, alpha_deg, status):
    h = open_fmu(ZD).initialize(**_inputs(0.9545))
    h.set(**_inputs(3.0))
    h.step(0.01)
    valid = (h.get("elevator_cmd_rad"), h.get("fuel_air_ratio_cmd"))
    assert _library(_inputs(alpha_deg)).status == status
    h.set(**_inputs(alpha_deg))
    for _ in range(2):
        h.step(0.01)
        assert h.get("law_status") == STATUS[status]
        assert bool(h.get("singular")) is True
        assert bool(h.get("no_real_root")) is (status == "no_real_root")
        assert bool(h.get("singular_alpha")) is (status == "singular_alpha")
        assert (h.get("elevator_cmd_rad"), h.get("fuel_air_ratio_cmd")) == valid
        assert _all_finite(h)
    if status == "no_real_root":
        assert -1.0 <= h.get("discriminant_ratio") < 0.0
    assert any(s == "warning" and "holding the last valid" in m for s, _, m in h.messages)
    # defined again: the commands follow the law
    h.set(**_inputs(1.5))
    h.step(0.01)
    assert h.get("law_status") == 0 and not h.get("singular")
    assert h.get("elevator_cmd_rad") == pytest.approx(_library(_inputs(1.5)).elevator_rad, rel=1e-12)


def test_singular_alpha_is_regular_with_the_mach_equation(open_fmu):
    h = open_fmu(ZD).initialize(**_inputs(0.005), phi_equation=1)
    law = _library(_inputs(0.005), phi_equation="mach")
    assert h.get("law_status") == 0
    assert h.get("fuel_air_ratio_cmd") == pytest.approx(law.fuel_air_ratio, rel=1e-12)


@pytest.mark.parametrize("change, text", [
    ({"alpha_rad": 12.0 * DEG}, "no_real_root"),
    ({"alpha_rad": 0.0}, "singular_alpha"),
    ({"alpha_rad": math.nan}, "alpha_rad=nan"),
    ({"phi_equation": 2}, "phi_equation=2"),
    ({"singular_alpha_rad": -1.0}, "singular_alpha_rad=-1.0"),
])
def test_initialization_refuses_an_undefined_law_or_bad_values(open_fmu, change, text):
    h = open_fmu(ZD)
    with pytest.raises(FMICallException):
        h.initialize(**{**_inputs(0.9545), **change})
    assert text in h.text(), h.text()


def test_a_non_finite_input_during_stepping_is_refused(open_fmu):
    h = open_fmu(ZD).initialize(**_inputs(0.9545))
    h.set(mach=math.inf)
    with pytest.raises(FMICallException):
        h.step(0.01)
    assert "mach=inf" in h.text()


def test_state_restore_is_bit_identical_also_across_a_hold(open_fmu):
    h = open_fmu(ZD).initialize(**_inputs(0.9545))
    h.step(0.01)
    saved = h.fmu.getFMUstate()
    blob = h.fmu.serializeFMUstate(saved)
    t_saved = h.t
    path_alphas = (1.0, 2.0, 12.0, 13.0, 1.2)  # through a no-real-root hold and back

    def path(handle):
        out = []
        for a in path_alphas:
            handle.set(**_inputs(a))
            handle.step(0.01)
            out.append((handle.real_outputs().tobytes(), handle.get("law_status"), handle.get("singular")))
        return out

    first = path(h)
    h.fmu.setFMUstate(saved)
    h.t = t_saved
    assert path(h) == first
    # restored in the middle of the hold: the held command comes back with it
    h.fmu.setFMUstate(saved)
    h.t = t_saved
    for a in path_alphas[:3]:
        h.set(**_inputs(a))
        h.step(0.01)
    held = h.fmu.getFMUstate()
    held_outputs = h.real_outputs().tobytes()
    h.set(**_inputs(1.0))
    h.step(0.01)
    h.fmu.setFMUstate(held)
    assert h.real_outputs().tobytes() == held_outputs and h.get("singular")
    h.fmu.freeFMUstate(held)
    h.fmu.freeFMUstate(saved)
    # deserialized into a fresh, only instantiated instance
    fresh = open_fmu(ZD, "fresh")
    state = fresh.fmu.deSerializeFMUstate(blob)
    fresh.fmu.setFMUstate(state)
    fresh.fmu.freeFMUstate(state)
    fresh.t = t_saved
    assert path(fresh) == first
