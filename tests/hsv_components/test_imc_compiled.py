"""The IMC laws' compiled path (numba) and plain-Python path give the recorded outputs.

The fixture ``data/imc_trajectories.npz`` holds every output field and the internal states of
69 recorded trajectories (15,121 calls), written by the plain-Python law of commit fd4104f,
before the law's numerical core became one source with two bindings (``imc_trajectories.py``
says how; a deliberate change of the law's numbers re-records it with that script, and says
so): the thesis law (both variants, saturation-aware on/off, moment cap on/off, calm and
jumping states, singular and saturated cases, the trim offset) and the limit-aware law
(defaults, each of its parts switched off, the thesis variant, h = 0.05 s, zero steps, outputs
without a step, the continuous form ``rhs``).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hsv_components.control.imc import scenario_trims
from hsv_components.control.imc import ImcController, ImcFlag
from hsv_components.control.limit_aware import LimitFlag, Measurement, build_controller
from hsv_components.errors import EnvelopeError, OutOfDomainError
from hsv_components.jit import JIT_ENABLED

from imc_trajectories import FIXTURE, IMC_COLUMNS, LA_COLUMNS, record

needs_numba = pytest.mark.skipif(not JIT_ENABLED, reason="numba not available (or HSV_COSIM_JIT=0)")


@pytest.fixture(scope="module")
def recorded():
    with np.load(FIXTURE) as f:
        return {k: f[k] for k in f.files}


def _compare(recorded, got):
    """(cases differing, largest relative difference) of ``got`` against the recording."""
    assert sorted(got) == sorted(recorded)
    differing, worst = [], 0.0
    for name, ref in recorded.items():
        new = got[name]
        assert new.shape == ref.shape, name
        if not np.array_equal(new.view(np.int64), ref.view(np.int64)):  # bits (-0.0 != 0.0)
            diff = np.abs(new - ref) / np.maximum(np.abs(ref), 1e-300)
            diff[new == ref] = 0.0
            differing.append(name)
            worst = max(worst, float(np.max(diff)))
    return differing, worst


def test_the_fixture_covers_the_cases(recorded):
    """The recording meets saturation, clamps, fallbacks, singular cases and every limit flag."""
    imc_flags = 0
    la_flags = 0
    for name, rows in recorded.items():
        assert np.isfinite(rows).all(), f"{name}: a NaN or inf left the controller"
        imc_flags |= int(np.bitwise_or.reduce(rows[:, IMC_COLUMNS.index("flags")].astype(np.int64)))
        if name.startswith("la_"):
            la_flags |= int(np.bitwise_or.reduce(rows[:, LA_COLUMNS.index("limit_flags")].astype(np.int64)))
    for f in (ImcFlag.PHI_SATURATED_HIGH, ImcFlag.PHI_SATURATED_LOW, ImcFlag.MOMENT_CAP_ACTIVE,
              ImcFlag.MOMENT_CAP_INFEASIBLE, ImcFlag.ALPHA_REF_SINGULAR, ImcFlag.ALPHA_REF_NO_REAL_ROOT,
              ImcFlag.ALPHA_REF_CLAMPED, ImcFlag.THRUST_EFFECTIVENESS_SMALL,
              ImcFlag.FIXED_POINT_NOT_CONVERGED, ImcFlag.NEWTON_FALLBACK, ImcFlag.ELEVATOR_ABOVE_LIMIT,
              ImcFlag.ELEVATOR_BELOW_LIMIT, ImcFlag.FUEL_AIR_RATIO_ABOVE_LIMIT,
              ImcFlag.FUEL_AIR_RATIO_BELOW_LIMIT, ImcFlag.ENGINE_LIMIT_ACTIVE):
        assert imc_flags & int(f), f.name
    for f in LimitFlag:
        if f is LimitFlag.NONE:
            continue
        assert la_flags & int(f), f.name
    assert sum(len(v) for v in recorded.values()) > 15_000


def test_the_plain_python_path_gives_the_recorded_outputs_bit_for_bit(recorded):
    differing, worst = _compare(recorded, record(jit=False))
    assert differing == [], f"differing cases {differing}, largest relative difference {worst:.3g}"


@needs_numba
def test_the_compiled_path_gives_the_recorded_outputs(recorded):
    """Bit for bit on this machine; the bound 1e-13 (relative) allows a libm whose sin/cos
    differ from CPython's in the last bit."""
    assert build_controller().jit_active and build_controller({"limit_aware": False}).jit_active
    differing, worst = _compare(recorded, record(jit=True))
    assert worst <= 1e-13, f"differing cases {differing}, largest relative difference {worst:.3g}"


@pytest.fixture(scope="module")
def trim():
    return scenario_trims()[8.89]


@needs_numba
def test_a_domain_error_of_the_compiled_law_is_raised_from_python_with_the_state_kept(trim):
    law = ImcController(variant="exact")
    args = (trim.mach, 0.0, trim.alpha_rad, 0.0, trim.altitude_m, tuple(trim.eta_m), 10.5, 0.0, 0.9)
    law.evaluate(*args)
    state = law.get_state()
    bad = args[:4] + (90_000.0,) + args[5:]  # above the US 1976 atmosphere (86 km)
    with pytest.raises(OutOfDomainError, match="altitude_m"):
        law.evaluate(*bad)
    assert law.get_state() == state
    ref = law.replace(jit=False)
    ref.set_state(state)
    assert law.evaluate(*args) == ref.evaluate(*args)


@needs_numba
def test_a_domain_error_of_the_compiled_limit_aware_law_is_raised_from_python(trim):
    ctl = build_controller()
    x = (trim.mach, 0.0, trim.alpha_rad, 0.0, trim.altitude_m, tuple(trim.eta_m), trim.elevator_rad, 0.9)
    ctl.advance(Measurement(*x), 9.0, 0.0, 0.01)
    ctl.advance(Measurement(*x), 9.0, 0.0, 0.01)
    state = ctl.get_state()
    with pytest.raises(EnvelopeError, match="mach"):  # below the ceiling table's Mach range
        ctl.advance(Measurement(7.0, *x[1:]), 9.0, 0.0, 0.01)
    with pytest.raises(OutOfDomainError, match="altitude_m"):
        ctl.advance(Measurement(*x[:4], 90_000.0, *x[5:]), 9.0, 0.0, 0.01)
    assert ctl.get_state() == state


@needs_numba
def test_no_elevator_authority_is_flagged_the_same_compiled(trim):
    """C10_SMALL (|C_M^de| ~ 0: 4.79, 4.80, 4.82 floored) on a CDM without elevator moment."""
    base = ImcController(variant="exact")
    cdm = dataclasses.replace(base.cdm, coefficients=dataclasses.replace(base.cdm.coefficients, cm_de=0.0))
    for variant in ("exact", "thesis"):
        fast = ImcController(cdm, variant=variant, fits=base.fits)
        slow = fast.replace(jit=False)
        assert fast.jit_active and not slow.jit_active
        for k in range(20):
            args = (trim.mach + 0.01 * k, 0.001 * k, trim.alpha_rad, 0.0, trim.altitude_m, tuple(trim.eta_m),
                    10.5 - 0.1 * k, 0.0, 0.9)
            a, b = fast.evaluate(*args), slow.evaluate(*args)
            assert a == b
            assert a.has(ImcFlag.C10_SMALL)
            assert all(math.isfinite(v) for v in dataclasses.astuple(a))


@needs_numba
def test_a_custom_ceiling_or_engine_limit_runs_in_python_with_the_same_law(trim):
    """Objects other than the shipped tables are called from Python (the law stays compiled
    where it can: here the ImcController, not the limit-aware step)."""
    from hsv_components.control.limit_aware import LimitAwareImc
    from hsv_components.operating_points.envelope import ceiling_table
    table = ceiling_table(0.1)
    shipped = build_controller()
    custom = LimitAwareImc(shipped.law.replace(), ceiling=lambda m: table.altitude_m(m))
    assert shipped.jit_active and not custom.jit_active
    for i in range(30):
        meas = Measurement(trim.mach + 1e-4 * i, 1e-4 * math.sin(i), trim.alpha_rad, 0.0, trim.altitude_m + 5 * i,
                           tuple(trim.eta_m), trim.elevator_rad, 0.9)
        assert shipped.advance(meas, 10.5, 0.0, 0.01) == custom.advance(meas, 10.5, 0.0, 0.01)


@pytest.mark.parametrize("jit", [pytest.param(True, marks=needs_numba), False])
def test_the_fmu_step_vector_equals_the_output_objects(trim, jit):
    """LimitAwareImc.advance_vector and step_vector (the FMU's step) give advance's / output's
    values, and their compiled fast path refuses what the checked path refuses, with the same
    error."""
    a, b = build_controller(jit=jit), build_controller(jit=jit)
    for i in range(120):
        meas = Measurement(trim.mach * (1 + 1e-3 * math.sin(0.1 * i)), 1e-3 * math.sin(0.05 * i),
                           trim.alpha_rad + 0.01 * math.sin(0.2 * i), 0.0, trim.altitude_m + 3.0 * i,
                           tuple(trim.eta_m), trim.elevator_rad, 0.9)
        h_s = None if i % 17 == 3 else 0.01
        out = a.output(meas, 10.5, 0.0) if h_s is None else a.advance(meas, 10.5, 0.0, h_s)
        vec = b.advance_vector(meas, 10.5, 0.0, h_s) if i % 2 else b.step_vector(
            meas.mach, meas.gamma_rad, meas.alpha_rad, meas.q_rad_s, meas.altitude_m, *meas.eta_m,
            meas.elevator_rad, meas.fuel_air_ratio, 10.5, 0.0, h_s)
        law = out.law
        expected = [law.elevator_cmd_rad, law.fuel_air_ratio_cmd, law.elevator_cmd_clipped_rad,
                    law.fuel_air_ratio_cmd_clipped, law.alpha_ref_rad, law.q_ref_rad_s, law.delta_e_zeta_rad,
                    law.delta_e_psi_rad, law.fuel_air_ratio_unconstrained, law.phi_lower_bound,
                    law.phi_upper_bound, law.residual_4_79, law.iterations, law.flags, out.mach_ref_shaped,
                    out.gamma_ref_shaped_rad, out.mach_command_limited, out.gamma_command_limited_rad,
                    *out.disturbance, out.phi_upper_bound, out.ceiling_altitude_m, out.limit_flags]
        assert vec[:24] == expected
    assert a.get_state() == b.get_state()
    x = (trim.mach, 0.0, trim.alpha_rad, 0.0, trim.altitude_m, tuple(trim.eta_m), trim.elevator_rad, 0.9)
    for bad, match in ((Measurement(math.nan, *x[1:]), "mach=nan"), (Measurement(-1.0, *x[1:]), "must be > 0"),
                       (Measurement(*x[:3], math.inf, *x[4:]), "q_rad_s=inf")):
        with pytest.raises(ValueError, match=match):
            b.advance_vector(bad, 10.5, 0.0, 0.01)
        with pytest.raises(ValueError, match=match):
            b.step_vector(bad.mach, bad.gamma_rad, bad.alpha_rad, bad.q_rad_s, bad.altitude_m, *bad.eta_m,
                          bad.elevator_rad, bad.fuel_air_ratio, 10.5, 0.0, 0.01)
    with pytest.raises(ValueError, match="mach_ref=nan"):
        b.advance_vector(Measurement(*x), math.nan, 0.0, 0.01)
    assert a.get_state() == b.get_state()
