"""Thermal-choking boundary phi_max(M, alpha, h) (hsv_components.operating_points.engine_limits) against the truth model:
the structure the fit relies on, the shipped fit reproduces, conservative on fresh points, binding
at high alpha, not binding at the Table 4.2 trim, named errors."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hsv_components.design_model.cdm_fit import ETA_SAMPLE_RANGE_M
from hsv_components.operating_points.engine_limits import (DEFAULT_MARGIN, ETA_BOX_M, ChokingLimit,
                                                           fit_choking_limit, load_choking_limit,
                                                           load_choking_limit_record,
                                                           sample_choking_ratio)
from hsv_components.errors import OutOfDomainError, ThermalChokingError
from hsv_components.physics.params import default_parameters
from hsv_components.state import N_STATES, StateIndex
from hsv_components.operating_points.trim import trim
from hsv_components.physics.truth_model import TruthModel
from hsv_components.units import DEG, FT

S = StateIndex
#: a phi_max above the throttle limit is checked on the truth model with the input check off
PHI_LIMIT = 1.1
#: fresh points may exceed the sample's worst error by this much (ratio units)
FRESH_TOLERANCE = 1e-4


@pytest.fixture(scope="module")
def limit() -> ChokingLimit:
    return load_choking_limit()


@pytest.fixture(scope="module")
def model() -> TruthModel:
    return TruthModel(default_parameters(), check_inputs=False)


@pytest.fixture(scope="module")
def trim42():
    return trim(TruthModel(default_parameters()), mach=8.89, altitude_m=104_007.0 * FT)


def _state(model: TruthModel, mach: float, alpha_rad: float, altitude_m: float, eta_m=(0.0, 0.0, 0.0)):
    x = np.zeros(N_STATES)
    x[S.VELOCITY] = mach * model.atmosphere_state(altitude_m)[-1]
    x[S.ALPHA] = x[S.PITCH_ANGLE] = alpha_rad
    x[S.ALTITUDE] = altitude_m
    x[S.ETA1], x[S.ETA2], x[S.ETA3] = eta_m
    return x


def _choking_ratio(model: TruthModel, x, elevator_rad: float, phi: float) -> float:
    try:
        return model.loads(x, (elevator_rad, phi)).choking_ratio
    except ThermalChokingError as exc:
        return float(exc.value)


# --------------------------------------------------------------------------------------------
def test_truth_model_structure_the_fit_relies_on(model):
    """choking_ratio = a(M, alpha, eta) (1 + r(M, h) g(phi)): affine in g = phi/(1 + f_st phi),
    a independent of h, no elevator or thrust/lift/drag/moment/mass/inertia-multiplier effect."""
    fst = model.params.stoichiometric_fuel_air_ratio
    other = TruthModel(default_parameters().replace(
        thrust_multiplier=1.2, lift_multiplier=0.8, drag_multiplier=1.2, pitch_moment_multiplier=0.8,
        mass_multiplier=1.1, pitch_inertia_multiplier=0.9), check_inputs=False)
    for mach, alpha_deg, h_ft, eta in ((8.0, 10.0, 85_000.0, (0.25, 0.03, -0.01)),
                                       (10.5, -3.0, 120_000.0, (0.0, 0.0, 0.0)),
                                       (12.0, 4.0, 135_000.0, (-0.05, -0.02, 0.01))):
        x = _state(model, mach, alpha_deg * DEG, h_ft * FT, eta)
        phis = (0.1, 0.6, 1.1)
        cr = [_choking_ratio(model, x, 0.0, f) for f in phis]
        g = [f / (1.0 + fst * f) for f in phis]
        slope = (cr[2] - cr[0]) / (g[2] - g[0])
        assert cr[1] == pytest.approx(cr[0] + slope * (g[1] - g[0]), abs=1e-13)
        for de in (-15.0 * DEG, 15.0 * DEG):
            assert _choking_ratio(model, x, de, 1.1) == cr[2]
        assert _choking_ratio(other, x, 0.0, 1.1) == cr[2]
        a_here, _ = sample_choking_ratio(model, [mach], [alpha_deg * DEG], [h_ft * FT], [eta])
        a_there, _ = sample_choking_ratio(model, [mach], [alpha_deg * DEG], [100_000.0 * FT], [eta])
        assert a_here[0] == pytest.approx(a_there[0], rel=1e-12)


def test_shipped_fit_is_reproduced_by_a_fresh_fit():
    rec = load_choking_limit_record()
    assert rec["truth_model_parameters"] == default_parameters().to_dict(), \
        "the calibration changed: refit with 'python -m orchestration.tools.choking_limit --write'"
    smp = rec["samples"]
    fresh = fit_choking_limit(n=smp["fit_random"], seed=smp["seed"], margin=rec["margin"],
                              corner_fraction=smp["corner_fraction"])
    for key in ("coefficients", "eta_coefficients", "worst_case_eta_m"):
        np.testing.assert_allclose(fresh["intercept"][key], rec["intercept"][key], rtol=1e-8, atol=1e-11)
    np.testing.assert_allclose(fresh["inverse_temperature_table"]["inverse_temperature_per_K"],
                               rec["inverse_temperature_table"]["inverse_temperature_per_K"], rtol=1e-12)
    assert fresh["fit_errors"]["allowance"] == pytest.approx(rec["fit_errors"]["allowance"], rel=1e-6)
    for mach, row in rec["binding_alpha_deg"].items():
        for alt, alpha_deg in row.items():
            other = fresh["binding_alpha_deg"][mach][alt]
            assert (other is None) == (alpha_deg is None)
            if alpha_deg is not None:
                assert other == pytest.approx(alpha_deg, abs=2e-3)
    assert rec["margin"] == DEFAULT_MARGIN
    assert 0.0 < rec["fit_errors"]["allowance"] < 0.005


def test_eta_box_is_the_cdm_fit_range():
    assert ETA_BOX_M == ETA_SAMPLE_RANGE_M


def test_conservative_on_fresh_truth_model_points(limit, model):
    """At phi = phi_max the truth model stays at choking_ratio <= 1 - margin (never chokes),
    for any bending in the box (eta-free boundary) and at the given bending (eta boundary)."""
    rng = np.random.default_rng(97)
    n = 400
    lo = np.array([b[0] for b in ETA_BOX_M])
    hi = np.array([b[1] for b in ETA_BOX_M])
    worst_free = worst_eta = -math.inf
    for i in range(n):
        mach = float(rng.uniform(*limit.mach_range))
        alpha = float(rng.uniform(*limit.alpha_range_rad))
        h = float(rng.uniform(*limit.altitude_range_m))
        eta = rng.uniform(lo, hi) if i % 4 else np.where(rng.random(3) < 0.5, lo, hi)
        de = float(rng.uniform(-15.0, 15.0)) * DEG
        x = _state(model, mach, alpha, h, tuple(eta))
        phi_free = limit.phi_max(mach, alpha, h)
        phi_eta = limit.phi_max(mach, alpha, h, tuple(eta))
        assert 0.1 < phi_free <= phi_eta * (1.0 + 1e-3)
        worst_free = max(worst_free, _choking_ratio(model, x, de, phi_free))
        worst_eta = max(worst_eta, _choking_ratio(model, x, de, phi_eta))
    bound = 1.0 - limit.margin + FRESH_TOLERANCE
    assert worst_free <= bound
    assert worst_eta <= bound
    assert worst_eta > 1.0 - limit.margin - 0.01  # the eta boundary is tight, not just safe


def test_estimate_reaches_the_threshold_at_phi_max(limit):
    for args in ((8.0, -5.0 * DEG, 85_000.0 * FT), (9.3, 7.0 * DEG, 118_000.0 * FT),
                 (12.0, 10.0 * DEG, 135_000.0 * FT)):
        for eta in (None, (0.1, -0.01, 0.005)):
            phi = limit.phi_max(*args, eta_m=eta)
            assert limit.choking_ratio_estimate(*args, phi, eta_m=eta) == pytest.approx(limit.threshold,
                                                                                        rel=1e-12)
    assert limit.threshold == pytest.approx((1.0 - limit.margin) / (1.0 + limit.fit_allowance))


def test_binds_at_high_alpha(limit, model):
    """At M 8.89, 104,007 ft and alpha 10 deg full throttle chokes; phi_max is below 1.1 and safe."""
    mach, alpha, h = 8.89, 10.0 * DEG, 104_007.0 * FT
    x = _state(model, mach, alpha, h, (0.05, 0.0, 0.0))
    with pytest.raises(ThermalChokingError):
        model.loads(x, (0.0, PHI_LIMIT))
    phi = limit.phi_max(mach, alpha, h)
    assert 0.8 < phi < PHI_LIMIT
    assert model.loads(x, (0.0, phi)).choking_ratio <= 1.0 - limit.margin
    a_bind = limit.binding_alpha_rad(mach, h)
    assert 2.0 * DEG < a_bind < 10.0 * DEG
    assert limit.phi_max(mach, a_bind, h) == pytest.approx(PHI_LIMIT, abs=1e-9)
    assert limit.binding_alpha_rad(12.0, h) is None  # not binding at high Mach


def test_not_binding_at_table_4_2(limit, model, trim42):
    tr = trim42
    full = model.loads(tr.state, (tr.elevator_rad, PHI_LIMIT)).choking_ratio
    assert full == pytest.approx(0.950, abs=1e-3)
    args = (tr.mach, tr.alpha_rad, tr.altitude_m)
    assert limit.choking_ratio_estimate(*args, PHI_LIMIT, eta_m=tr.eta_m) == pytest.approx(full, abs=2e-3)
    assert limit.choking_ratio_estimate(*args, PHI_LIMIT) >= full  # the eta-free upper bound
    assert PHI_LIMIT < limit.phi_max(*args) <= limit.phi_max(*args, eta_m=tr.eta_m)


def test_alpha_derivative(limit):
    for args, eta in (((8.89, 2.0 * DEG, 104_007.0 * FT), None),
                      ((10.0, 8.0 * DEG, 90_000.0 * FT), (0.2, 0.02, -0.005))):
        phi, dphi = limit.phi_max_and_alpha_derivative(*args, eta_m=eta)
        assert phi == pytest.approx(limit.phi_max(*args, eta_m=eta), rel=1e-14)
        m, a, h = args
        d = 1e-6
        fd = (limit.phi_max(m, a + d, h, eta) - limit.phi_max(m, a - d, h, eta)) / (2 * d)
        assert dphi == pytest.approx(fd, rel=1e-6)
        assert dphi < 0.0


def test_combustion_efficiency_dispersion(limit, model):
    """A lower eta_c (the campaign's 0.9..1.0) lowers the ratio at the nominal phi_max:
    conservative; an upward one is covered exactly by ``adjusted``."""
    mach, alpha, h, eta = 8.89, 6.0 * DEG, 104_007.0 * FT, (0.05, 0.0, 0.0)
    x = _state(model, mach, alpha, h, eta)
    phi = limit.phi_max(mach, alpha, h, eta)
    nominal = _choking_ratio(model, x, 0.0, phi)
    low = TruthModel(default_parameters().replace(combustion_efficiency_multiplier=0.9), check_inputs=False)
    assert _choking_ratio(low, x, 0.0, phi) < nominal - 0.03
    high = TruthModel(default_parameters().replace(combustion_efficiency_multiplier=1.05),
                      check_inputs=False)
    up = _choking_ratio(high, x, 0.0, phi)
    assert 0.015 < up - nominal < 0.025  # about 0.004 per % of eta_c at the boundary
    lim_high = limit.adjusted(combustion_efficiency_multiplier=1.05)
    phi_high = lim_high.phi_max(mach, alpha, h, eta)
    assert phi_high < phi
    assert _choking_ratio(high, x, 0.0, phi_high) == pytest.approx(nominal, abs=2e-3)


def test_margin_override(limit):
    args = (9.0, 5.0 * DEG, 100_000.0 * FT)
    tight = limit.adjusted(margin=0.05)
    assert tight.margin == 0.05 and limit.margin == DEFAULT_MARGIN
    assert tight.phi_max(*args) < limit.phi_max(*args)
    assert load_choking_limit(margin=0.0).threshold == pytest.approx(1.0 / (1.0 + limit.fit_allowance))


@pytest.mark.parametrize("index", [0, 1, 2])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_arguments_are_named(limit, index, bad):
    args = [9.0, 2.0 * DEG, 100_000.0 * FT]
    args[index] = bad
    name = ("mach", "alpha_rad", "altitude_m")[index]
    for call in (lambda: limit.phi_max(*args), lambda: limit.phi_max_and_alpha_derivative(*args),
                 lambda: limit.choking_ratio_estimate(*args, 1.0)):
        with pytest.raises(OutOfDomainError, match=rf"^{name}=.*allowed range.*finite"):
            call()


def test_out_of_domain_and_bad_phi_or_eta(limit):
    with pytest.raises(OutOfDomainError, match=r"^mach=7\.9 is outside the allowed range \[8, 12\]"):
        limit.phi_max(7.9, 0.0, 100_000.0 * FT)
    with pytest.raises(OutOfDomainError, match=r"^alpha_rad=0\.2 is outside"):
        limit.phi_max(9.0, 0.2, 100_000.0 * FT)
    with pytest.raises(OutOfDomainError, match=r"^altitude_m=20000 is outside"):
        limit.phi_max(9.0, 0.0, 20_000.0)
    with pytest.raises(OutOfDomainError, match=r"^eta_m=nan"):
        limit.phi_max(9.0, 0.0, 100_000.0 * FT, (0.0, math.nan, 0.0))
    for phi in (-0.1, math.nan, math.inf):
        with pytest.raises(OutOfDomainError, match=r"^fuel_air_ratio="):
            limit.choking_ratio_estimate(9.0, 0.0, 100_000.0 * FT, phi)
    with pytest.raises(ValueError, match="margin=0.6"):
        limit.adjusted(margin=0.6)
    with pytest.raises(ValueError, match="combustion_efficiency_multiplier=0"):
        limit.adjusted(combustion_efficiency_multiplier=0.0)
