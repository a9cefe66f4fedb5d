"""Truth model: physical properties, geometry identities, bookkeeping, errors."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hsv_components.physics.aerodynamics import plume_pressure, plume_pressure_integrals
from hsv_components.constants import GAMMA_AIR, R_AIR_J_KG_K
from hsv_components.errors import EnvelopeError, InputLimitError, OutOfDomainError
from hsv_components.physics.params import VehicleParameters, default_parameters
from hsv_components.state import N_STATES, StateIndex
from hsv_components.physics.truth_model import TruthModel
from hsv_components.units import DEG, FT

S = StateIndex


def state(mach=8.89, alt_ft=104_007.0, alpha_deg=2.0, eta=(0.0, 0.0, 0.0), model=None):
    model = model or TruthModel()
    a = model.atmosphere_state(alt_ft * FT)[3]
    x = np.zeros(N_STATES)
    x[S.VELOCITY] = mach * a
    x[S.ALPHA] = alpha_deg * DEG
    x[S.ALTITUDE] = alt_ft * FT
    x[S.PITCH_ANGLE] = alpha_deg * DEG
    x[S.ETA1], x[S.ETA2], x[S.ETA3] = eta
    return x


@pytest.fixture(scope="module")
def model():
    return TruthModel()


def test_derivative_finite_over_envelope_grid(model):
    """Every corner and the centre of the envelope x input box evaluates to finite numbers."""
    count = 0
    for mach in (8.0, 10.0, 12.0):
        for alt in (85_000.0, 110_000.0, 135_000.0):
            for alpha in (-5.0, 2.0, 10.0):
                for de in (-15.0, 0.0, 15.0):
                    for phi in (0.1, 0.6):
                        x = state(mach, alt, alpha, model=model)
                        xd = model.derivatives(0.0, x, [de * DEG, phi])
                        assert xd.shape == (N_STATES,)
                        assert np.all(np.isfinite(xd))
                        count += 1
    assert count == 162


def test_force_bookkeeping_matches_total_body_force(model):
    """T cos(a) - D and T sin(a) + L are the velocity-axis components of the total body force."""
    x = state(alpha_deg=3.0, eta=(0.02, -0.005, 0.001), model=model)
    ld = model.loads(x, [8 * DEG, 0.7])
    a = x[S.ALPHA]
    along = ld.force_x_forward_N_m * math.cos(a) - ld.force_z_up_N_m * math.sin(a)
    normal = ld.force_x_forward_N_m * math.sin(a) + ld.force_z_up_N_m * math.cos(a)
    assert along == pytest.approx(ld.thrust_N_m * math.cos(a) - ld.drag_N_m, rel=1e-12)
    assert normal == pytest.approx(ld.thrust_N_m * math.sin(a) + ld.lift_N_m, rel=1e-12)


def test_control_effects_have_the_physical_signs(model):
    """phi raises thrust and pitches nose up (engine below the c.g.); delta_e adds lift and pitches
    nose down; alpha adds lift; the bare airframe is statically unstable (dM/dalpha > 0)."""
    x = state(model=model)
    base = model.loads(x, [10 * DEG, 0.5])
    more_phi = model.loads(x, [10 * DEG, 0.8])
    more_de = model.loads(x, [12 * DEG, 0.5])
    more_alpha = model.loads(state(alpha_deg=2.5, model=model), [10 * DEG, 0.5])
    assert more_phi.thrust_N_m > base.thrust_N_m
    assert more_phi.pitch_moment_N_m_m > base.pitch_moment_N_m_m
    assert more_de.lift_N_m > base.lift_N_m
    assert more_de.pitch_moment_N_m_m < base.pitch_moment_N_m_m
    assert more_alpha.lift_N_m > base.lift_N_m
    assert more_alpha.pitch_moment_N_m_m > base.pitch_moment_N_m_m


def test_cowl_lip_lies_on_the_bow_shock_and_captures_the_streamtube(model):
    """The lip sits on the shock line through the nose; the captured free-stream height equals the
    stream-tube height behind the shock at the lip (mass conservation across the oblique shock,
    checked geometrically and independently of the model's own capture formula)."""
    from hsv_components.physics.gasdynamics import oblique_shock
    p = model.params
    x = state(alpha_deg=3.0, model=model)
    ld = model.loads(x, [5 * DEG, 0.5])
    alpha = x[S.ALPHA]
    beta = ld.bow_shock_angle_rad
    z_lip = model.z_cowl_m
    # on the shock line z = -x tan(beta - alpha)
    assert z_lip == pytest.approx(-ld.cowl_lip_x_m * math.tan(beta - alpha), rel=1e-12)
    t_inf, p_inf, rho, a = model.atmosphere_state(x[S.ALTITUDE])
    _, m_b, pr, tr = oblique_shock(ld.mach, alpha + p.lower_forebody_angle_rad)
    rho_b = rho * pr / tr
    u_b = m_b * math.sqrt(GAMMA_AIR * R_AIR_J_KG_K * t_inf * tr)
    # perpendicular distance from the lip to the ramp line z = -x tan(tau_1L)
    tl = p.lower_forebody_angle_rad
    dist = abs(z_lip + ld.cowl_lip_x_m * math.tan(tl)) * math.cos(tl)
    assert ld.mass_flow_kg_s_m == pytest.approx(rho_b * u_b * dist, rel=1e-9)
    assert ld.mass_flow_kg_s_m == pytest.approx(rho * x[S.VELOCITY] * ld.capture_height_m, rel=1e-12)


@pytest.mark.parametrize("pe_over_pinf", [0.3, 0.99999, 1.0, 1.00001, 4.0, 40.0])
def test_plume_integrals_match_quadrature(pe_over_pinf):
    p_inf, length = 1000.0, 10.0
    pe = pe_over_pinf * p_inf
    f, g = plume_pressure_integrals(pe, p_inf, length)
    s = np.linspace(0.0, length, 200_001)
    pg = np.array([plume_pressure(pe, p_inf, si / length) for si in s[::1000]])
    assert pg[0] == pytest.approx(pe) and pg[-1] == pytest.approx(p_inf)
    pg = pe / (1.0 + (s / length) * (pe / p_inf - 1.0)) - p_inf
    assert f == pytest.approx(np.trapezoid(pg, s), rel=1e-7, abs=1e-9 * p_inf * length)
    assert g == pytest.approx(np.trapezoid(pg * s, s), rel=1e-7, abs=1e-9 * p_inf * length ** 2)


def test_rigid_model_freezes_the_modes():
    m = TruthModel(default_parameters().replace(flexible=False))
    xd = m.derivatives(0.0, state(model=m), [10 * DEG, 0.5])
    assert np.all(xd[5:] == 0.0)


def test_bending_changes_the_loads_and_the_modal_forces_are_consistent(model):
    """A nose-up deflection steepens the lower forebody ramp: a stronger bow shock, more captured
    air and more thrust (the forebody -> inlet coupling); the modal forces change."""
    x0 = state(model=model)
    x1 = state(eta=(0.05, 0.0, 0.0), model=model)
    l0 = model.loads(x0, [10 * DEG, 0.5])
    l1 = model.loads(x1, [10 * DEG, 0.5])
    assert l1.bow_shock_angle_rad > l0.bow_shock_angle_rad
    assert l1.mass_flow_kg_s_m > l0.mass_flow_kg_s_m
    assert l1.thrust_N_m > l0.thrust_N_m
    assert l1.modal_force_m_s2 != l0.modal_force_m_s2
    # Eq. 2.6: eta_ddot = -2 zeta w eta_dot - w^2 eta + N
    xd = model.derivatives(0.0, x1, [10 * DEG, 0.5])
    w = model.params.mode_frequencies_rad_s[0]
    assert xd[S.ETA1_DOT] == pytest.approx(-w * w * 0.05 + l1.modal_force_m_s2[0], rel=1e-12)


def test_earth_curvature_term(model):
    """Eq. 2.2: switching off V/r changes alpha_dot by exactly (V/r) cos(gamma)."""
    flat = TruthModel(model.params.replace(earth_curvature=False))
    x = state(model=model)
    u = [10 * DEG, 0.5]
    d = model.derivatives(0.0, x, u)[S.ALPHA] - flat.derivatives(0.0, x, u)[S.ALPHA]
    r = model.params.earth_radius_m + x[S.ALTITUDE]
    assert d == pytest.approx(-x[S.VELOCITY] / r, rel=1e-9)


BAD = [
    ("mach", dict(mach=7.5), EnvelopeError, r"mach=7\.5 is outside the allowed range \[8, 12\]"),
    ("mach high", dict(mach=12.5), EnvelopeError, r"mach=12\.5"),
    ("altitude", dict(alt_ft=140_000.0), EnvelopeError, r"altitude_m=42672 is outside .*\[25908, 41148\]"),
    ("alpha", dict(alpha_deg=11.0), EnvelopeError, r"alpha_rad=0\.191986 is outside .*\[-0\.0872665, 0\.174533\]"),
    ("elevator", dict(de_deg=16.0), InputLimitError, r"elevator_rad=0\.279253 is outside .*\[-0\.261799, 0\.261799\]"),
    ("phi low", dict(phi=0.05), InputLimitError, r"fuel_air_ratio=0\.05 is outside .*\[0\.1, 1\.1\]"),
    ("phi nan", dict(phi=float("nan")), InputLimitError, r"fuel_air_ratio=nan"),
]


@pytest.mark.parametrize("name, kw, exc, match", BAD, ids=[b[0] for b in BAD])
def test_bad_inputs_raise_named_errors(model, name, kw, exc, match):
    de = kw.pop("de_deg", 5.0) * DEG
    phi = kw.pop("phi", 0.5)
    with pytest.raises(exc, match=match):
        model.derivatives(0.0, state(model=model, **kw), [de, phi])


def test_errors_are_value_errors_and_name_the_quantity(model):
    with pytest.raises(ValueError) as info:
        model.derivatives(0.0, state(mach=13.0, model=model), [0.0, 0.5])
    assert isinstance(info.value, OutOfDomainError)
    assert info.value.quantity == "mach" and info.value.upper == 12.0


def test_thermal_choking_is_reported_not_hidden():
    """An engine with perfect combustion and no diffuser margin chokes at full throttle at M 8."""
    from hsv_components.errors import ThermalChokingError
    m = TruthModel(default_parameters().replace(combustion_efficiency=1.0, diffuser_area_ratio=0.6),
                   check_inputs=True)
    with pytest.raises(ThermalChokingError, match="total_temperature_ratio"):
        m.derivatives(0.0, state(mach=8.0, alt_ft=85_000.0, model=m), [0.0, 1.1])


@pytest.mark.parametrize("field, value, match", [
    ("mass_kg_m", -1.0, "mass_kg_m=-1.*> 0"),
    ("cg_x_m", 40.0, "cg_x_m=40.*inside the body"),
    ("combustion_efficiency", 1.2, r"combustion_efficiency=1\.2.*\(0, 1\]"),
    ("atmosphere", "mars", "atmosphere='mars'.*parker_exponential"),
    ("mode_frequencies_rad_s", (1.0, 2.0), "exactly 3"),
])
def test_parameter_record_rejects_bad_values(field, value, match):
    with pytest.raises(ValueError, match=match):
        VehicleParameters(**{field: value})


def test_every_parameter_has_a_provenance():
    from dataclasses import fields
    from hsv_components.physics.params import PROVENANCE
    missing = [f.name for f in fields(VehicleParameters) if f.name not in PROVENANCE]
    assert missing == []


def test_advance_lands_on_the_step_and_matches_a_tight_reference(model):
    """RK4 in equal substeps <= 2.5 ms against DOP853 at rtol 1e-12 over 0.5 s with a held input."""
    from scipy.integrate import solve_ivp
    from hsv_components.operating_points.trim import trim
    tr = trim(model, mach=8.89, altitude_m=104_007 * FT)
    u = tr.input + np.array([0.2 * DEG, 0.02])
    x0 = tr.state.copy()
    x1 = model.advance(x0, u, 0.5)
    assert np.array_equal(x0, tr.state)  # not modified
    ref = solve_ivp(lambda t, x: model.derivatives(t, x, u), (0.0, 0.5), x0, method="DOP853",
                    rtol=1e-12, atol=1e-12).y[:, -1]
    # error scales: V 1 m/s, angles and rates 1e-3, h 1 m, eta 1e-3 m, eta_dot 0.1 m/s
    scale = np.array([1.0, 1e-3, 1e-3, 1.0, 1e-3] + [1e-3, 0.1] * 3)
    assert np.max(np.abs(x1 - ref) / scale) < 1e-4


def test_advance_reports_the_quantity_that_left_the_envelope(model):
    from hsv_components.operating_points.trim import trim
    tr = trim(model, mach=8.89, altitude_m=104_007 * FT)
    u = np.array([-15 * DEG, tr.fuel_air_ratio])  # full nose-up: alpha leaves [-5, 10] deg
    with pytest.raises(EnvelopeError, match="alpha_rad=.*outside the allowed range"):
        model.advance(tr.state, u, 20.0)
