"""Tests of hsv_components.design_model.cdm: the control design model of thesis Section 2.2.

Reference numbers ("the facts" below) are the rigid CDM table of Parker et al. (2007, J. Guid.
Control Dyn. 30(3)) as coded in public MATLAB transcriptions -- S1 = GitHub
adam-yarrow/ECEN5738-Project, S2 = GitHub unm-hscl/vigsiv-CSS-L-STOC-ECF (a linearization
script and a published A, B), S3 = a third copy, HFVParams.m -- and the rigid trim, poles and
zeros recomputed from that table (not published values).  The sign corrections are slips of
thesis Eq. 2.35, 2.41/4.8, 2.42/4.4 and 4.9, re-derived from the equations of motion (Eq. 2.2).
"""
from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from hsv_components.design_model import cdm
from hsv_components import units
from hsv_components.design_model.cdm import (CdmCoefficients, CdmModel, cdm_derivatives,
                                             coefficient_groups, compact_coefficients,
                                             compact_derivatives, fit_cdm, forces, modal_forces,
                                             parker_2007_coefficients, parker_2007_model,
                                             parker_2007_vehicle, trim_cdm)
from hsv_components.constants import EARTH_RADIUS_M
from hsv_components.errors import TrimError
from hsv_components.linear import jacobians, poles, transmission_zeros
from hsv_components.state import ETA, ETA_DOT, RIGID, InputIndex, StateIndex

FT = units.FT
DEG = units.DEG
#: Parker trim condition (the rigid trim recomputed from the Parker table): V = 7702.08 ft/s,
#: h = 85,000 ft, gamma = 0, m = 300 slug/ft.
TRIM_V = 7702.08 * FT
TRIM_H = 85_000.0 * FT


@pytest.fixture(scope="module")
def parker():
    return parker_2007_model()


@pytest.fixture(scope="module")
def parker_trim(parker):
    return trim_cdm(parker, TRIM_V, TRIM_H)


def _rigid_linearization(model, x, u):
    a, b = jacobians(cdm_derivatives, x, u, model)
    r = list(RIGID)
    return a[np.ix_(r, r)], b[r]


def _gamma_output():
    """C row of gamma = theta - alpha on the rigid states [V, alpha, Q, h, theta]."""
    c = np.zeros((1, len(RIGID)))
    c[0, list(RIGID).index(StateIndex.ALPHA)] = -1.0
    c[0, list(RIGID).index(StateIndex.PITCH_ANGLE)] = 1.0
    return c


def _flexible_model(earth_radius_m=EARTH_RADIUS_M, atmosphere="us1976"):
    """Parker rigid set plus made-up eta and modal-force terms (not physical values)."""
    base = parker_2007_coefficients()
    coeffs = dataclasses.replace(
        base,
        cl_eta=(0.6, -0.25, 0.1), cd_eta=(0.05, 0.02, -0.01), cm_eta=(-0.3, 0.15, 0.05),
        ct_eta=(0.08, -0.04, 0.02),
        # Modal forces [(m/s^2)/Pa]: static deflections of order 1e-3..1e-2 m at qbar ~ 5e4 Pa;
        # the negative diagonal of n_eta adds aerodynamic stiffness.
        n_alpha2=(2e-3, -1e-3, 5e-3), n_alpha=(3e-4, 2e-4, -1e-3), n_de=(1e-4, -2e-4, 4e-4),
        n_0=(1e-4, 5e-4, -1e-3),
        n_eta=((-1e-3, 2e-4, 0.0), (1e-4, -2e-3, 3e-4), (0.0, 4e-4, -3e-3)),
        source="made-up flexible test set",
    )
    vehicle = parker_2007_vehicle(flexible=True, earth_radius_m=earth_radius_m,
                                  atmosphere=atmosphere)
    return CdmModel(vehicle, coeffs)


# ------------------------------------------------------------------ Parker reproduction
def test_parker_constants_in_si():
    """Parker-table values converted with hsv_components.units and back."""
    veh = parker_2007_vehicle()
    co = parker_2007_coefficients()
    assert veh.mass_kg_m / units.SLUG_PER_FT == pytest.approx(300.0, rel=1e-15)
    assert veh.pitch_inertia_kg_m2_m / units.SLUG_FT2_PER_FT == pytest.approx(5e5, rel=1e-15)
    assert veh.reference_area_m2_m / units.FT2_PER_FT == pytest.approx(17.0, rel=1e-15)
    assert veh.mean_chord_m / FT == pytest.approx(17.0, rel=1e-15)
    assert veh.gravity_m_s2 / FT == pytest.approx(32.174, rel=1e-15)
    assert co.z_t_m / FT == pytest.approx(8.36, rel=1e-15)
    assert co.cm_0 == 0.18979 and co.cm_de == -1.2897
    assert (veh.earth_radius_m, veh.atmosphere, veh.flexible) == (None, "parker_exponential", False)
    # C_T^(k) = beta_k / (2000 psf * 17 ft^2/ft); the units cancel, so it is beta_k / 34000.
    betas = {"ct_alpha3_phi": -3.7693e5, "ct_alpha3": -3.7225e4, "ct_alpha2_phi": 2.6814e4,
             "ct_alpha2": -1.7277e4, "ct_alpha_phi": 3.5542e4, "ct_alpha": -2.4216e3,
             "ct_phi": 6.3785e3, "ct_0": -1.0090e2}
    for name, beta in betas.items():
        assert getattr(co, name) == pytest.approx(beta / 34000.0, rel=1e-14), name
    # At qbar = 2000 psf the thrust equals the published beta polynomial [lbf/ft].
    a, phi = 0.03, 0.4
    _, _, thrust, _ = forces(co, veh, 2000.0 * units.PSF, a, 0.0, phi)
    poly = ((-3.7693e5 * phi - 3.7225e4) * a**3 + (2.6814e4 * phi - 1.7277e4) * a**2
            + (3.5542e4 * phi - 2.4216e3) * a + (6.3785e3 * phi - 1.0090e2))
    assert thrust / units.LBF_PER_FT == pytest.approx(poly, rel=1e-13)


def test_parker_trim_reproduces_facts(parker_trim):
    """Rigid trim recomputed from the Parker table: alpha 1.6446 deg, delta_e 12.540 deg, phi 0.2681.

    Reproduced with g = 32.174 ft/s^2 and the exponential density (rho = rho0 exactly at
    85,000 ft, so qbar = 2000.0 psf): alpha = 1.64457 deg, delta_e = 12.53997 deg,
    phi = 0.268088.  Tolerances as briefed: 2e-3 deg, 2e-3 deg, 2e-4.
    """
    tr = parker_trim
    assert tr.alpha_rad / DEG == pytest.approx(1.6446, abs=2e-3)
    assert tr.elevator_rad / DEG == pytest.approx(12.540, abs=2e-3)
    assert tr.fuel_air_ratio == pytest.approx(0.2681, abs=2e-4)
    assert tr.within_limits
    assert tr.dynamic_pressure_Pa / units.PSF == pytest.approx(2000.0, abs=0.02)
    xdot = np.array(tr.state_derivative)
    assert abs(xdot[StateIndex.VELOCITY]) < 1e-9
    assert abs(xdot[StateIndex.ALPHA]) < 1e-12
    assert abs(xdot[StateIndex.PITCH_RATE]) < 1e-12
    assert abs(xdot[StateIndex.ALTITUDE]) < 1e-12  # gamma = 0
    assert np.all(xdot[list(ETA) + list(ETA_DOT)] == 0.0)  # rigid: modal states frozen
    assert tr.x[StateIndex.PITCH_ANGLE] == tr.alpha_rad
    assert tr.u[InputIndex.ELEVATOR] == tr.elevator_rad


@pytest.mark.parametrize("g_ft_s2, reproduces", [(32.17, True), (32.174, True),
                                                 (32.17405, True), (32.2, False)])
def test_parker_trim_gravity_sensitivity(g_ft_s2, reproduces):
    """Which g reproduces the recomputed trim: 32.17 (S3), 32.174 and 32.17405 (S2 script) all do
    (alpha 1.64426, 1.64457, 1.64457 deg); 32.2 (S2's numeric A) gives alpha = 1.64657 deg,
    2.0e-3 deg off, just outside the tolerance.  The facts' numbers are consistent with
    g = 32.174 (|d alpha| 4e-5 deg) rather than 32.17 (3.4e-4 deg)."""
    tr = trim_cdm(parker_2007_model(gravity_m_s2=g_ft_s2 * FT), TRIM_V, TRIM_H)
    ok = (abs(tr.alpha_rad / DEG - 1.6446) <= 2e-3 and abs(tr.elevator_rad / DEG - 12.540) <= 2e-3
          and abs(tr.fuel_air_ratio - 0.2681) <= 2e-4)
    assert ok is reproduces


def test_parker_trim_with_us1976_density_also_reproduces():
    """US1976 density at 85 kft differs from rho0 by 7e-5 relative: same trim within tolerance."""
    tr = trim_cdm(parker_2007_model(atmosphere="us1976"), TRIM_V, TRIM_H)
    assert tr.alpha_rad / DEG == pytest.approx(1.6446, abs=2e-3)
    assert tr.elevator_rad / DEG == pytest.approx(12.540, abs=2e-3)
    assert tr.fuel_air_ratio == pytest.approx(0.2681, abs=2e-4)


def test_parker_poles_and_zero_at_trim(parker, parker_trim):
    """Short period +1.694 / -1.764 rad/s and the delta_e -> gamma zero +3.501 rad/s
    (recomputed from the Parker table at the rigid trim), both to 0.01."""
    a5, b5 = _rigid_linearization(parker, parker_trim.x, parker_trim.u)
    p = poles(a5)
    assert p[0].real == pytest.approx(1.694, abs=0.01) and abs(p[0].imag) == 0.0
    assert p[-1].real == pytest.approx(-1.764, abs=0.01) and abs(p[-1].imag) == 0.0
    b_de = b5[:, [InputIndex.ELEVATOR]]
    z = transmission_zeros(a5, b_de, _gamma_output(), np.zeros((1, 1)))
    assert z[0].real == pytest.approx(3.501, abs=0.01) and z[0].imag == 0.0
    assert np.any(np.abs(z - (-3.499)) < 0.01)
    # Regression values of this implementation (thrust = qbar S C_T): see the phugoid test.
    assert p[0].real == pytest.approx(1.69393, abs=1e-4)
    assert z[0].real == pytest.approx(3.50138, abs=1e-4)


def _constant_thrust_rhs(t, x, u, model):
    """Rigid V-form (flat Earth, constant g, as S1--S3) with the Parker thrust held at its
    2000-psf value, T = beta polynomial independent of qbar (as S1--S3 code it)."""
    v, a, q, h, th = (x[i] for i in RIGID)
    de, phi = u[InputIndex.ELEVATOR], u[InputIndex.FUEL_AIR_RATIO]
    veh = model.vehicle
    qbar = 0.5 * model.atmosphere_state(h)[2] * v * v
    lift, drag, thrust, moment = forces(model.coefficients, veh, qbar, a, de, phi)
    t_const = thrust * cdm.PARKER_THRUST_QBAR_PA / qbar
    moment += model.coefficients.z_t_m * (t_const - thrust)
    g, m, gam = veh.gravity_m_s2, veh.mass_kg_m, th - a
    out = np.zeros(len(x))
    out[StateIndex.VELOCITY] = (t_const * math.cos(a) - drag) / m - g * math.sin(gam)
    out[StateIndex.ALPHA] = -(t_const * math.sin(a) + lift) / (m * v) + q + g / v * math.cos(gam)
    out[StateIndex.PITCH_RATE] = moment / veh.pitch_inertia_kg_m2_m
    out[StateIndex.ALTITUDE] = v * math.sin(gam)
    out[StateIndex.PITCH_ANGLE] = q
    return out


def test_parker_phugoid_depends_on_thrust_scaling(parker, parker_trim):
    """The facts' phugoid (-8.2e-4 +- 0.0423j) needs a thrust that does NOT scale with qbar.

    The CDM here follows Eq. 2.14, T = qbar S C_T, so dT/dV = 2T/V cancels the drag
    damping at trim and the phugoid is nearly undamped: -1.80e-5 +- 0.03926j rad/s.  With
    the thrust frozen at its 2000-psf polynomial (how S1--S3 code Parker's table) the same
    trim gives -8.16e-4 +- 0.04232j and the extra small zero -3.06e-4 of the facts'
    delta_e -> gamma list, so the facts' phugoid was computed with constant thrust.
    The short period and the +3.5 zero hardly depend on this choice.
    """
    a5, _ = _rigid_linearization(parker, parker_trim.x, parker_trim.u)
    ph = [s for s in poles(a5) if abs(s.imag) > 1e-3]
    assert len(ph) == 2
    assert ph[0].real == pytest.approx(-1.80e-5, abs=1e-6)
    assert abs(ph[0].imag) == pytest.approx(0.03926, abs=1e-4)

    a, b = jacobians(_constant_thrust_rhs, parker_trim.x, parker_trim.u, parker)
    r = list(RIGID)
    a5c, b5c = a[np.ix_(r, r)], b[r]
    pc = poles(a5c)
    phc = [s for s in pc if abs(s.imag) > 1e-3]
    assert phc[0].real == pytest.approx(-8.2e-4, abs=5e-5)
    assert abs(phc[0].imag) == pytest.approx(0.0423, abs=1e-4)
    assert pc[0].real == pytest.approx(1.694, abs=0.01)
    assert pc[-1].real == pytest.approx(-1.764, abs=0.01)
    zc = transmission_zeros(a5c, b5c[:, [InputIndex.ELEVATOR]], _gamma_output(), np.zeros((1, 1)))
    assert zc[0].real == pytest.approx(3.501, abs=0.01)
    assert np.any(np.abs(zc - (-3.0e-4)) < 2e-5)


def test_parker_jacobian_at_s2_point(parker):
    """S2 linearization point (its published A, B; alpha 1.5153 deg, phi 0.2514): entries to 1 %.

    S2 orders the states [h, V, alpha, theta, Q] and the inputs [phi, delta_e], so
    A23 = dVdot/dalpha, A53 = dQdot/dalpha, B21 = dVdot/dphi, B22 = dVdot/ddelta_e,
    B52 = dQdot/ddelta_e.  ft -> m: ft/s^2 entries are multiplied by units.FT.
    """
    x = np.zeros(11)
    x[StateIndex.VELOCITY] = 7702.0808 * FT
    x[StateIndex.ALTITUDE] = 85_000.0 * FT
    x[StateIndex.ALPHA] = x[StateIndex.PITCH_ANGLE] = 1.5153 * DEG
    u = np.zeros(2)
    u[InputIndex.FUEL_AIR_RATIO] = 0.2514
    u[InputIndex.ELEVATOR] = 11.4635 * DEG
    a, b = jacobians(cdm_derivatives, x, u, parker)
    S, I = StateIndex, InputIndex
    assert a[S.VELOCITY, S.ALPHA] == pytest.approx(21.18 * FT, rel=0.01)
    assert a[S.PITCH_RATE, S.ALPHA] == pytest.approx(2.946, rel=0.01)
    assert b[S.VELOCITY, I.FUEL_AIR_RATIO] == pytest.approx(24.43 * FT, rel=0.01)
    assert b[S.VELOCITY, I.ELEVATOR] == pytest.approx(-37.22 * FT, rel=0.01)
    assert b[S.PITCH_RATE, I.ELEVATOR] == pytest.approx(-1.491, rel=0.01)
    # Further S2 entries (its published matrix): dalpha_dot/dalpha, dQdot/dphi, dalpha_dot/dde.
    assert a[S.ALPHA, S.ALPHA] == pytest.approx(-0.0696, rel=0.01)
    assert b[S.PITCH_RATE, I.FUEL_AIR_RATIO] == pytest.approx(0.123, rel=0.01)
    assert b[S.ALPHA, I.ELEVATOR] == pytest.approx(-0.01121, rel=0.01)
    # Facts: the rigid CDM is not in equilibrium there (Vdot = +0.35 ft/s^2, Qdot = +0.019).
    xdot = cdm_derivatives(0.0, x, u, parker)
    assert xdot[S.VELOCITY] / FT == pytest.approx(0.35, abs=0.01)
    assert xdot[S.PITCH_RATE] == pytest.approx(0.019, abs=0.001)


# ------------------------------------------------------------------ compact form
def _term_scales(model, x, u):
    """Magnitudes of the largest individual terms of (Mdot, gamma_dot, alpha_dot, Qdot): the
    floor of the relative comparison (a sum of O(1) terms that cancels to ~0 cannot be
    compared relatively to its own tiny value)."""
    veh = model.vehicle
    v, a, q, h = (x[StateIndex.VELOCITY], x[StateIndex.ALPHA], x[StateIndex.PITCH_RATE],
                  x[StateIndex.ALTITUDE])
    _, _, rho, vs = model.atmosphere_state(h)
    lift, drag, thrust, moment = forces(model.coefficients, veh, 0.5 * rho * v * v, a,
                                        u[0], u[1], x[list(ETA)])
    m = veh.mass_kg_m
    s_m = (abs(thrust) + abs(drag)) / (m * vs) + veh.gravity_m_s2 / vs
    s_g = (abs(thrust) + abs(lift)) / (m * v) + veh.gravity_m_s2 / v + v / EARTH_RADIUS_M
    s_q = (abs(model.coefficients.z_t_m * thrust) + abs(moment)) / veh.pitch_inertia_kg_m2_m
    return s_m, s_g, s_g + abs(q), s_q


@pytest.mark.parametrize("seed", range(20))
def test_compact_form_equals_v_form(seed):
    """Sign-corrected Eq. 2.30-2.45 vs the V-form Eq. 2.1-2.6 at random states, flexible
    terms and the V/r term on: equal to 1e-12 relative (floored by the term magnitudes)."""
    model = _flexible_model()
    rng = np.random.default_rng(seed)
    x = np.zeros(11)
    x[StateIndex.VELOCITY] = rng.uniform(2000.0, 3600.0)
    x[StateIndex.ALPHA] = rng.uniform(-5.0, 10.0) * DEG
    x[StateIndex.PITCH_RATE] = rng.uniform(-0.1, 0.1)
    x[StateIndex.ALTITUDE] = rng.uniform(26_000.0, 41_000.0)
    x[StateIndex.PITCH_ANGLE] = x[StateIndex.ALPHA] + rng.uniform(-10.0, 10.0) * DEG
    for i, j in zip(ETA, ETA_DOT):
        x[i] = rng.uniform(-0.05, 0.05)
        x[j] = rng.uniform(-0.5, 0.5)
    u = np.zeros(2)
    u[InputIndex.ELEVATOR] = rng.uniform(-15.0, 15.0) * DEG
    u[InputIndex.FUEL_AIR_RATIO] = rng.uniform(0.1, 1.1)

    xdot = cdm_derivatives(0.0, x, u, model)
    vs = model.atmosphere_state(x[StateIndex.ALTITUDE])[3]
    mach = x[StateIndex.VELOCITY] / vs
    gamma = x[StateIndex.PITCH_ANGLE] - x[StateIndex.ALPHA]
    got = compact_derivatives(model, mach, gamma, x[StateIndex.ALPHA], x[StateIndex.PITCH_RATE],
                              x[StateIndex.ALTITUDE], u[InputIndex.ELEVATOR],
                              u[InputIndex.FUEL_AIR_RATIO], x[list(ETA)])
    want = (xdot[StateIndex.VELOCITY] / vs,
            xdot[StateIndex.PITCH_ANGLE] - xdot[StateIndex.ALPHA],
            xdot[StateIndex.ALPHA],
            xdot[StateIndex.PITCH_RATE])
    for name, g, w, s in zip(("Mdot", "gamma_dot", "alpha_dot", "Qdot"), got, want,
                             _term_scales(model, x, u)):
        assert abs(g - w) <= 1e-12 * max(abs(w), s), (name, g, w)
    # The flexible terms really contribute (the test would be weak otherwise).
    rigid_got = compact_derivatives(model, mach, gamma, x[StateIndex.ALPHA],
                                    x[StateIndex.PITCH_RATE], x[StateIndex.ALTITUDE],
                                    u[InputIndex.ELEVATOR], u[InputIndex.FUEL_AIR_RATIO], None)
    assert abs(rigid_got[3] - got[3]) > 1e-6


def test_compact_coefficients_definitions():
    """c0..c10 against Eq. 2.30-2.40 written out (c5 with the corrected + sign)."""
    model = _flexible_model()
    h, mach, a = 30_000.0, 8.0, 0.03
    eta = (0.01, -0.02, 0.005)
    _, _, rho, vs = model.atmosphere_state(h)
    veh, co = model.vehicle, model.coefficients
    l0, l1, d0, d1, d2, m0, m1, t0, t1 = coefficient_groups(co, a, eta)
    qbar = 0.5 * rho * (mach * vs) ** 2
    k = qbar * veh.reference_area_m2_m / (veh.mass_kg_m * vs)
    kq = qbar * veh.reference_area_m2_m / veh.pitch_inertia_kg_m2_m
    want = (k * (t0 * math.cos(a) - d0), k * t1, k * d1, k * d2, veh.gravity_m_s2 / vs,
            k / mach * (t0 * math.sin(a) + l0), k / mach * l1, vs / (EARTH_RADIUS_M + h),
            kq * (co.z_t_m * t0 + veh.mean_chord_m * m0), kq * co.z_t_m * t1,
            kq * veh.mean_chord_m * m1)
    got = compact_coefficients(model, mach, h, a, eta)
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=0.0)
    # First forms of Eq. 2.30 and 2.35: rho M^2 v_s S/(2m) and rho M v_s S/(2m).
    s_m = veh.reference_area_m2_m / (2.0 * veh.mass_kg_m)
    assert got[1] == pytest.approx(rho * mach**2 * vs * s_m * t1, rel=1e-14)
    assert got[6] == pytest.approx(rho * mach * vs * s_m * l1, rel=1e-14)
    # Flat Earth: c7 = 0.
    assert compact_coefficients(parker_2007_model(), mach, h, a)[7] == 0.0


def _as_printed(model, mach, gamma, alpha, q, h, de, phi):
    """Compact form with the thesis's printed signs: c5 of Eq. 2.35 (t0 sin a - l0),
    Mdot of Eq. 2.41/4.8 (+c2 de + c3 de^2), gamma_dot of Eq. 4.9 (-c6 de) and alpha_dot
    of Eq. 2.42/4.4."""
    c0, c1, c2, c3, c4, _, c6, c7, c8, c9, c10 = compact_coefficients(model, mach, h, alpha)
    l0, _, _, _, _, _, _, t0, _ = coefficient_groups(model.coefficients, alpha)
    _, _, rho, vs = model.atmosphere_state(h)
    veh = model.vehicle
    qbar = 0.5 * rho * (mach * vs) ** 2
    c5 = qbar * veh.reference_area_m2_m / (veh.mass_kg_m * mach * vs) * (t0 * math.sin(alpha) - l0)
    cg = math.cos(gamma)
    mdot = c0 + c1 * phi * math.cos(alpha) + c2 * de + c3 * de * de - c4 * math.sin(gamma)
    gdot = c5 + c1 / mach * phi * math.sin(alpha) - c6 * de - c4 / mach * cg + c7 * mach * cg
    adot = (-c5 - c1 / mach * phi * math.sin(alpha) + c6 * de + q + c4 / mach * cg
            - c7 * mach * cg)
    return mdot, gdot, adot, c8 + c9 * phi + c10 * de


def test_sign_corrections_hold_trim_and_printed_signs_do_not(parker, parker_trim):
    """At the Parker trim the corrected compact form is in equilibrium; the thesis's printed
    signs are not (Mdot off by 2(c2 de + c3 de^2), gamma_dot by the c5 and c6 slips)."""
    tr = parker_trim
    args = (parker, tr.mach, tr.gamma_rad, tr.alpha_rad, 0.0, tr.altitude_m, tr.elevator_rad,
            tr.fuel_air_ratio)
    mdot, gdot, adot, qdot = compact_derivatives(*args)
    assert abs(mdot) < 1e-10 and abs(gdot) < 1e-12 and abs(adot) < 1e-12 and abs(qdot) < 1e-12
    pm, pg, pa, pq = _as_printed(*args)
    assert abs(pm) > 1e-3      # 1/s: about 0.9 m/s^2 of spurious acceleration
    assert abs(pg) > 1e-3      # rad/s
    assert abs(pa) > 1e-3      # rad/s (Eq. 2.42 as printed)
    assert abs(pq) < 1e-12     # Eq. 2.43 has no slip
    # The size of the Mdot slip is exactly twice the drag terms.
    c = compact_coefficients(parker, tr.mach, tr.altitude_m, tr.alpha_rad)
    de = tr.elevator_rad
    assert pm - mdot == pytest.approx(2.0 * (c[2] * de + c[3] * de * de), rel=1e-9)


def test_mach_zero_rejected(parker):
    with pytest.raises(ValueError, match="mach"):
        compact_coefficients(parker, 0.0, 30_000.0, 0.0)


# ------------------------------------------------------------------ groups, forces
def test_coefficient_groups_match_table_2_3():
    rng = np.random.default_rng(11)
    names = [f.name for f in dataclasses.fields(CdmCoefficients)]
    kw = {}
    for n in names:
        if n == "source":
            continue
        if n == "n_eta":
            kw[n] = tuple(tuple(rng.normal(size=3)) for _ in range(3))
        elif n.endswith("_eta") or n.startswith("n_"):
            kw[n] = tuple(rng.normal(size=3))
        else:
            kw[n] = rng.normal()
    c = CdmCoefficients(**kw)
    a = 0.07
    e = (0.02, -0.03, 0.011)
    dot = lambda v: v[0] * e[0] + v[1] * e[1] + v[2] * e[2]  # noqa: E731
    want = (c.cl_0 + c.cl_alpha * a + dot(c.cl_eta),
            c.cl_de,
            c.cd_0 + c.cd_alpha2 * a**2 + c.cd_alpha * a + dot(c.cd_eta),
            c.cd_de,
            c.cd_de2,
            c.cm_0 + c.cm_alpha2 * a**2 + c.cm_alpha * a + dot(c.cm_eta),
            c.cm_de,
            c.ct_0 + c.ct_alpha3 * a**3 + c.ct_alpha2 * a**2 + c.ct_alpha * a + dot(c.ct_eta),
            c.ct_alpha3_phi * a**3 + c.ct_alpha2_phi * a**2 + c.ct_alpha_phi * a + c.ct_phi)
    np.testing.assert_allclose(coefficient_groups(c, a, e), want, rtol=1e-14, atol=1e-15)
    rigid = coefficient_groups(c, a, None)
    np.testing.assert_allclose(rigid, coefficient_groups(c, a, (0.0, 0.0, 0.0)), rtol=1e-15)

    # Eq. 2.12-2.15 and 2.6 from the groups.
    veh = parker_2007_vehicle(flexible=True)
    qbar, de, phi = 5e4, 0.1, 0.6
    l0, l1, d0, d1, d2, m0, m1, t0, t1 = want
    qs = qbar * veh.reference_area_m2_m
    lift, drag, thrust, mom = forces(c, veh, qbar, a, de, phi, e)
    assert lift == pytest.approx(qs * (l0 + l1 * de), rel=1e-14)
    assert drag == pytest.approx(qs * (d0 + d1 * de + d2 * de**2), rel=1e-14)
    assert thrust == pytest.approx(qs * (t0 + t1 * phi), rel=1e-14)
    assert mom == pytest.approx(c.z_t_m * thrust + qs * veh.mean_chord_m * (m0 + m1 * de), rel=1e-13)
    n = modal_forces(c, qbar, a, de, e)
    for i in range(3):
        want_n = qbar * (c.n_alpha2[i] * a**2 + c.n_alpha[i] * a + c.n_de[i] * de + c.n_0[i]
                         + dot(c.n_eta[i]))
        assert n[i] == pytest.approx(want_n, rel=1e-13)
    # Rigid vehicles ignore eta in the forces.
    veh_r = parker_2007_vehicle(flexible=False)
    assert forces(c, veh_r, qbar, a, de, phi, e) == forces(c, veh_r, qbar, a, de, phi, None)


def test_modal_equations_and_rigid_freeze():
    model = _flexible_model()
    x = np.zeros(11)
    x[StateIndex.VELOCITY], x[StateIndex.ALTITUDE] = 2500.0, 30_000.0
    x[StateIndex.ALPHA] = x[StateIndex.PITCH_ANGLE] = 0.03
    x[list(ETA)] = (0.01, -0.02, 0.003)
    x[list(ETA_DOT)] = (0.1, 0.2, -0.3)
    u = np.array([0.1, 0.5])
    xdot = cdm_derivatives(0.0, x, u, model)
    qbar = 0.5 * model.atmosphere_state(30_000.0)[2] * 2500.0**2
    n = modal_forces(model.coefficients, qbar, 0.03, 0.1, x[list(ETA)])
    veh = model.vehicle
    for k, (i, j) in enumerate(zip(ETA, ETA_DOT)):
        assert xdot[i] == x[j]
        w, z = veh.omega_rad_s[k], veh.zeta[k]
        assert xdot[j] == pytest.approx(-2 * z * w * x[j] - w * w * x[i] + n[k], rel=1e-13)
    rigid = CdmModel(dataclasses.replace(veh, flexible=False), model.coefficients)
    xr = cdm_derivatives(0.0, x, u, rigid)
    assert np.all(xr[list(ETA) + list(ETA_DOT)] == 0.0)
    x0 = x.copy()
    x0[list(ETA) + list(ETA_DOT)] = 0.0
    np.testing.assert_array_equal(xr, cdm_derivatives(0.0, x0, u, rigid))
    # Lists work as well as arrays.
    np.testing.assert_array_equal(cdm_derivatives(0.0, list(x), list(u), model), xdot)


# ------------------------------------------------------------------ serialization, validation
def test_to_dict_from_dict_round_trip():
    c = _flexible_model().coefficients
    text = json.dumps(c.to_dict())
    back = CdmCoefficients.from_dict(json.loads(text))
    assert back == c
    p = parker_2007_coefficients()
    assert CdmCoefficients.from_dict(json.loads(json.dumps(p.to_dict()))) == p
    d = c.to_dict()
    d["cl_alfa"] = 1.0
    with pytest.raises(ValueError, match="cl_alfa"):
        CdmCoefficients.from_dict(d)
    d = c.to_dict()
    del d["cm_0"]
    with pytest.raises(ValueError, match="cm_0"):
        CdmCoefficients.from_dict(d)


def test_constructor_validation():
    with pytest.raises(ValueError, match=r"mass_kg_m=-1.*> 0"):
        parker_2007_vehicle(mass_kg_m=-1.0)
    with pytest.raises(ValueError, match="atmosphere='mars'.*allowed"):
        parker_2007_vehicle(atmosphere="mars")
    with pytest.raises(ValueError, match="omega_rad_s"):
        parker_2007_vehicle(omega_rad_s=(1.0, 2.0))
    with pytest.raises(ValueError, match="zeta"):
        parker_2007_vehicle(zeta=(0.02, -0.1, 0.02))
    with pytest.raises(ValueError, match="earth_radius_m"):
        parker_2007_vehicle(earth_radius_m=-5.0)
    with pytest.raises(ValueError, match="unknown CdmVehicle fields"):
        parker_2007_vehicle(mass=1.0)
    with pytest.raises(ValueError, match="cl_eta"):
        CdmCoefficients(cl_eta=(1.0, 2.0))
    with pytest.raises(ValueError, match="cd_0"):
        CdmCoefficients(cd_0=float("nan"))
    assert parker_2007_vehicle(earth_radius_m=math.inf).earth_radius_m is None


# ------------------------------------------------------------------ trim errors, flexible trim
@pytest.mark.parametrize(
    "label, overrides, v_ft_s, gamma_deg, names",
    [
        # Too steep a climb: phi = 1.27 is needed, delta_e = 14.6 deg is still allowed.
        ("steep climb", {}, 7702.08, 40.0, ["fuel_air_ratio phi"]),
        # Too slow: alpha 7.2 deg, delta_e 32.8 deg and phi 1.26 are needed.
        ("too slow", {}, 4000.0, 0.0, ["elevator delta_e", "fuel_air_ratio phi"]),
        # Steep descent: phi = 0.019 < 0.1 (thrust must nearly vanish).
        ("steep descent", {}, 7702.08, -10.0, ["fuel_air_ratio phi"]),
    ])
def test_trim_limit_errors(label, overrides, v_ft_s, gamma_deg, names):
    model = parker_2007_model(**overrides)
    free = trim_cdm(model, v_ft_s * FT, TRIM_H, gamma_deg * DEG, enforce_limits=False)
    assert not free.within_limits
    with pytest.raises(TrimError) as info:
        trim_cdm(model, v_ft_s * FT, TRIM_H, gamma_deg * DEG)
    msg = str(info.value)
    for name in names:
        assert name in msg
    if "fuel_air_ratio phi" in names:
        assert f"phi={free.fuel_air_ratio:.6g}" in msg
        assert "[0.1, 1.1]" in msg
    if "elevator delta_e" in names:
        assert f"delta_e={free.elevator_rad:.6g} rad" in msg
        assert "[-15, 15] deg" in msg
    assert "enforce_limits=False" in msg
    assert info.value.trim == free


def test_trim_error_when_no_trim_exists():
    """A vehicle with drag and no thrust cannot hold speed: TrimError, not a bogus trim."""
    model = CdmModel(parker_2007_vehicle(), CdmCoefficients(cl_alpha=4.0, cd_0=0.01, cm_alpha=-1.0,
                                                            cm_de=-1.0, source="no engine"))
    with pytest.raises(TrimError, match="did not converge"):
        trim_cdm(model, TRIM_V, TRIM_H)


def test_flexible_trim_static_deflection():
    model = _flexible_model()
    tr = trim_cdm(model, 2400.0, 28_000.0, gamma_rad=0.5 * DEG, enforce_limits=False)
    n = modal_forces(model.coefficients, tr.dynamic_pressure_Pa, tr.alpha_rad, tr.elevator_rad,
                     tr.eta_m)
    for k in range(3):
        assert tr.eta_m[k] == pytest.approx(n[k] / model.vehicle.omega_rad_s[k] ** 2, rel=1e-9)
        assert abs(tr.eta_m[k]) > 1e-4
    xdot = np.array(tr.state_derivative)
    assert np.all(np.abs(xdot[list(ETA_DOT)]) < 1e-9)
    assert abs(xdot[StateIndex.VELOCITY]) < 1e-9
    assert abs(xdot[StateIndex.PITCH_RATE]) < 1e-10
    assert abs(xdot[StateIndex.ALPHA]) < 1e-12
    assert xdot[StateIndex.ALTITUDE] == pytest.approx(2400.0 * math.sin(0.5 * DEG), rel=1e-12)
    np.testing.assert_allclose(cdm_derivatives(0.0, tr.x, tr.u, model), xdot, rtol=0, atol=0)


# ------------------------------------------------------------------ fitting
def _samples(model, n, seed, noise=0.0):
    rng = np.random.default_rng(seed)
    co, veh = model.coefficients, model.vehicle
    s = {
        "qbar_Pa": rng.uniform(2e4, 1e5, n),
        "alpha_rad": rng.uniform(-5.0, 10.0, n) * DEG,
        "elevator_rad": rng.uniform(-15.0, 15.0, n) * DEG,
        "fuel_air_ratio": rng.uniform(0.1, 1.1, n),
        "eta_m": rng.uniform(-0.05, 0.05, (n, 3)),
    }
    out = np.array([forces(co, veh, q, a, d, p, e) for q, a, d, p, e in
                    zip(s["qbar_Pa"], s["alpha_rad"], s["elevator_rad"], s["fuel_air_ratio"],
                        s["eta_m"])])
    nf = np.array([modal_forces(co, q, a, d, e) for q, a, d, e in
                   zip(s["qbar_Pa"], s["alpha_rad"], s["elevator_rad"], s["eta_m"])])
    if noise:
        out = out * (1.0 + noise * rng.standard_normal(out.shape))
        nf = nf * (1.0 + noise * rng.standard_normal(nf.shape))
    s["lift_N_m"], s["drag_N_m"], s["thrust_N_m"], s["pitch_moment_N_m_m"] = out.T
    s["modal_force_m_s2"] = nf
    return s


def _flat(c: CdmCoefficients):
    d = c.to_dict()
    vals = []
    for k, v in d.items():
        if k in ("schema", "source"):
            continue
        vals.extend(np.ravel(v).tolist())
    return np.array(vals)


def test_fit_recovers_coefficients_noise_free():
    model = _flexible_model()
    fitted, report = fit_cdm(_samples(model, 400, 1), model.vehicle)
    # atol only for the coefficients that are exactly 0 in the true set (they come out ~1e-20).
    np.testing.assert_allclose(_flat(fitted), _flat(model.coefficients), rtol=1e-8, atol=1e-15)
    assert set(report) == {"lift", "drag", "thrust", "pitch_moment", "modal_force_1",
                           "modal_force_2", "modal_force_3"}
    for name, r in report.items():
        assert r["n_samples"] == 400 and r["rank"] == r["n_parameters"], name
        assert r["r2"] > 1.0 - 1e-12, name
    assert report["lift"]["max_abs"] < 1e-6  # N/m, on forces of order 1e5 N/m


def test_fit_rigid_without_eta_keys():
    model = parker_2007_model()
    s = _samples(model, 200, 2)
    del s["eta_m"], s["modal_force_m_s2"]
    fitted, report = fit_cdm(s, model.vehicle, source="rigid test")
    np.testing.assert_allclose(_flat(fitted), _flat(model.coefficients), rtol=1e-8, atol=0.0)
    assert fitted.source == "rigid test"
    assert "modal_force_1" not in report


def test_fit_with_noise():
    model = _flexible_model()
    fitted, report = fit_cdm(_samples(model, 2000, 3, noise=1e-3), model.vehicle)
    for name, r in report.items():
        assert 0.999 < r["r2"] <= 1.0, (name, r)
        assert r["rms"] > 0.0 and r["max_abs"] >= r["rms"]
    assert fitted.z_t_m == pytest.approx(model.coefficients.z_t_m, rel=0.02)
    assert fitted.cl_alpha == pytest.approx(model.coefficients.cl_alpha, rel=1e-3)


def test_fit_input_validation():
    model = _flexible_model()
    s = _samples(model, 20, 4)
    bad = dict(s)
    del bad["thrust_N_m"]
    with pytest.raises(ValueError, match="thrust_N_m"):
        fit_cdm(bad, model.vehicle)
    bad = dict(s)
    bad["eta_m"] = bad["eta_m"][:, :2]
    with pytest.raises(ValueError, match="eta_m"):
        fit_cdm(bad, model.vehicle)
    bad = dict(s)
    bad["qbar_Pa"] = -bad["qbar_Pa"]
    with pytest.raises(ValueError, match="qbar_Pa"):
        fit_cdm(bad, model.vehicle)
