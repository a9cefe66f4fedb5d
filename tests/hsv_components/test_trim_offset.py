"""The IMC controller's trim offset (beyond the thesis): its commands equal the truth model's
trim inputs at the trim, a trim hold then starts without a transient, and the law's limits are
shifted so that the commands still span exactly the Table 2.1 travel."""
from __future__ import annotations

import numpy as np
import pytest

from hsv_components.analysis import reference as ref
from hsv_components.control.actuator import ELEVATOR, FUEL_AIR_RATIO
from hsv_components.control.imc import ImcController
from hsv_components.control.trim_offset import solve_trim_offset
from hsv_components.state import N_STATES, StateIndex as S
from hsv_components.units import DEG


@pytest.fixture(scope="module")
def hold():
    case = ref.ReferenceCase("trim_hold", commands=(ref.Command(0.0, 8.89),), stop_time_s=20.0,
                             output_interval_s=0.1, variant="exact")
    return case, ref.ClosedLoop(case)


def _trim_args(loop):
    z = loop.initial_state()
    x = z[:N_STATES]
    mach, _ = loop.control(0.0, z)
    return (mach, float(x[S.PITCH_ANGLE] - x[S.ALPHA]), float(x[S.ALPHA]), float(x[S.PITCH_RATE]),
            float(x[S.ALTITUDE]), (float(x[S.ETA1]), float(x[S.ETA2]), float(x[S.ETA3])))


def test_the_offset_makes_the_commands_the_trim_inputs(hold):
    case, loop = hold
    args = _trim_args(loop)
    law = ImcController(variant="exact")
    raw = law.evaluate(*args, args[0], args[1], phi_measured=loop.trim.fuel_air_ratio)
    # the design model's error at the truth-model trim (what the offset removes)
    assert abs(raw.fuel_air_ratio_cmd - loop.trim.fuel_air_ratio) > 0.1
    ctrl = solve_trim_offset(law, *args, loop.trim.elevator_rad, loop.trim.fuel_air_ratio)
    assert ctrl.offset.iterations <= 10 and ctrl.offset.residual <= 1e-13
    out = ctrl.evaluate(*args, args[0], args[1], phi_measured=loop.trim.fuel_air_ratio)
    assert out.elevator_cmd_rad == pytest.approx(loop.trim.elevator_rad, abs=1e-13)
    assert out.fuel_air_ratio_cmd == pytest.approx(loop.trim.fuel_air_ratio, abs=1e-13)
    # the same through the reference helper the scenario's reference uses
    again = ref.with_trim_offset(case, ImcController(variant="exact"))
    assert again.offset.elevator_rad == ctrl.offset.elevator_rad
    assert again.offset.fuel_air_ratio == ctrl.offset.fuel_air_ratio


def test_a_trim_hold_with_the_offset_has_no_transient(hold):
    case, loop = hold
    moved = {}
    for name, c in (("offset", ref.with_trim_offset(case, ImcController(variant="exact"))), ("thesis", None)):
        res = ref.simulate(case, controller=c)
        assert res.completed, res.stop_reason
        moved[name] = (float(np.max(np.abs(res.z[:, N_STATES + 1] - loop.trim.fuel_air_ratio))),
                       float(np.max(np.abs(res.z[:, S.ALPHA] - loop.trim.alpha_rad))) / DEG)
    assert moved["offset"][0] < 1e-8 and moved["offset"][1] < 1e-9
    assert moved["thesis"][0] > 0.1 and moved["thesis"][1] > 0.1


def test_commands_with_the_offset_still_span_exactly_the_actuator_travel(hold):
    """A large Mach command saturates step 1: the command sits on the Table 2.1 limit, not on
    the limit shifted by the offset."""
    case, loop = hold
    args = _trim_args(loop)
    ctrl = ref.with_trim_offset(case, ImcController(variant="exact"))
    hi = ctrl.evaluate(*args, args[0] + 1.5, 0.0, phi_measured=loop.trim.fuel_air_ratio)
    lo = ctrl.evaluate(*args, args[0] - 1.5, 0.0, phi_measured=loop.trim.fuel_air_ratio)
    assert hi.fuel_air_ratio_cmd <= FUEL_AIR_RATIO.position_max + 1e-12
    assert lo.fuel_air_ratio_cmd >= FUEL_AIR_RATIO.position_min - 1e-12
    assert hi.phi_upper_bound <= FUEL_AIR_RATIO.position_max + 1e-12
    assert ctrl.law.elevator_limits_rad[1] + ctrl.offset.elevator_rad == pytest.approx(ELEVATOR.position_max)
    # the warm start is the wrapped law's
    st = ctrl.get_state()
    ctrl.set_state(st)
    assert ctrl.get_state() == st


@pytest.mark.parametrize("de, phi, match", [
    (0.0, 1.5, r"trim_fuel_air_ratio=1.5: the trim input must lie in the actuator range \[0.1, 1.1\]"),
    (float("nan"), 0.7, r"trim_elevator_rad=nan"),
])
def test_bad_trim_inputs_are_refused(hold, de, phi, match):
    _, loop = hold
    with pytest.raises(ValueError, match=match):
        solve_trim_offset(ImcController(variant="exact"), *_trim_args(loop), de, phi)
