"""IMC controller of thesis Section 4.3 (hsv_components.control.imc) on the fitted CDM.

What is checked, and to what accuracy:

* the resolved de_zeta <-> (z1, z2) <-> (alpha_r, phi) dependency satisfies 4.79 to < 1e-12 rad;
* Q_dot = -K4 (Q - Q_r) at any state (CDM compact derivatives with the controller's delta_e and
  phi, ideal actuators, the elevator unsaturated), both variants, also with a measured phi;
* alpha_dot = -K3 (alpha - alpha_r) wherever Q = Q_r;
* on the manifold alpha = alpha_r, Q = Q_r: M_dot = -K1 (M - M_r) and gamma_dot = -K2 (gamma -
  gamma_r), to ~1e-12 for the "exact" variant; for the "thesis" variant to the accuracy of its
  fits and small-angle steps, bounded from the fit statistics (M_dot: k [max |D0 - (s1 + s3)| +
  phi (max |t1 - fit| + t1 (1 - cos a_r))], about 1e-3 1/s on the fitted CDM; gamma_dot about
  1e-6 rad/s);
* each corrected sign: the printed form breaks the identity, the corrected one holds;
* the Routh / eigenvalue check: Table 4.3 unstable, the defaults stable with margin;
* singular cases give flags, never NaN;
* trim holding of the exact variant.

No expected value is a hard-coded number from a run: everything is computed from the CDM
(which is a fit that may be regenerated).
"""
from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import fsolve

from hsv_components.design_model.cdm import (CdmModel, cdm_derivatives, coefficient_groups,
                                             compact_coefficients, compact_derivatives,
                                             parker_2007_model, trim_cdm)
from hsv_components.design_model.cdm_fit import fitted_cdm_model
from hsv_components.control.imc import (DEFAULT_GAINS, TABLE_4_3, ImcController, ImcFlag, ImcOutput,
                                        closed_loop_eigenvalues, driver_fit_report,
                                        fit_driver_functions, routh_check, scenario_trims)
from hsv_components.state import StateIndex
from hsv_components.units import DEG, FT

F = ImcFlag


@pytest.fixture(scope="module")
def cdm():
    return fitted_cdm_model()


@pytest.fixture(scope="module")
def trims(cdm):
    return scenario_trims(cdm)


@pytest.fixture(scope="module")
def fits(cdm):
    return fit_driver_functions(cdm)


def _ctl(cdm, fits, **kw):
    return ImcController(cdm, fits=fits, **kw)


def _states(trims, n=40, seed=7, spread=1.0, mach_spread=None, gamma_spread_deg=None):
    """Seeded states around the scenario trims (Mach, gamma, alpha, Q, eta, refs).

    Mach and M_r lie within ``mach_spread`` (default ``0.01 spread``) of the trim Mach: the
    throttle authority is small (phi of 0.1 changes M_dot by ~5e-4 1/s), so with K1 = 1 a Mach
    error above ~1e-3 saturates phi.  Likewise gamma and gamma_r within ``gamma_spread_deg``
    (default ``0.3 spread`` deg): a gamma error of 0.3 deg with K2 = 1 asks alpha_r to move by
    ~4 deg."""
    ms = 0.01 * spread if mach_spread is None else mach_spread
    gs = (0.3 * spread if gamma_spread_deg is None else gamma_spread_deg) * DEG
    rng = np.random.default_rng(seed)
    out = []
    trs = list(trims.values())
    for i in range(n):
        tr = trs[i % len(trs)]
        eta = tuple(e + spread * d for e, d in zip(tr.eta_m, rng.normal(0, [5e-3, 1e-3, 5e-4])))
        out.append(dict(mach=tr.mach + rng.uniform(-ms, ms),
                        gamma=rng.uniform(-gs, gs),
                        alpha=tr.alpha_rad + spread * rng.uniform(-1.0, 1.0) * DEG,
                        q=spread * rng.uniform(-2.0, 2.0) * DEG,
                        altitude_m=tr.altitude_m + spread * rng.uniform(-300.0, 300.0),
                        eta=eta, mach_ref=tr.mach + rng.uniform(-ms, ms),
                        gamma_ref=rng.uniform(-gs, gs) / 6.0))
    return out


def _manifold_point(ctl, s, iterations=60):
    """(alpha, Q) with alpha = alpha_r and Q = Q_r for the given (M, gamma, h, eta, refs)."""
    a = s["alpha"]
    for _ in range(iterations):
        out = ctl.evaluate(s["mach"], s["gamma"], a, 0.0, s["altitude_m"], s["eta"], s["mach_ref"],
                           s["gamma_ref"])
        if abs(out.alpha_ref_rad - a) <= 1e-16:
            break
        a = out.alpha_ref_rad
    q = out.q_ref_rad_s  # Q_r does not depend on Q
    out = ctl.evaluate(s["mach"], s["gamma"], a, q, s["altitude_m"], s["eta"], s["mach_ref"],
                       s["gamma_ref"])
    return a, q, out


def _cdm_rates(cdm, s, alpha, q, out, phi=None):
    return compact_derivatives(cdm, s["mach"], s["gamma"], alpha, q, s["altitude_m"],
                               out.elevator_cmd_rad,
                               out.fuel_air_ratio_cmd if phi is None else phi, s["eta"])


def _finite(out: ImcOutput) -> bool:
    return all(math.isfinite(v) for v in (
        out.elevator_cmd_rad, out.fuel_air_ratio_cmd, out.elevator_cmd_clipped_rad,
        out.fuel_air_ratio_cmd_clipped, out.alpha_ref_rad, out.q_ref_rad_s, out.delta_e_zeta_rad,
        out.delta_e_psi_rad, out.fuel_air_ratio_unconstrained, out.phi_lower_bound,
        out.phi_upper_bound, out.residual_4_79))


# ----------------------------------------------------------------------------------------
# Driver-function fits
# ----------------------------------------------------------------------------------------
def test_driver_fit_report_is_complete_and_consistent(cdm, fits):
    rep = driver_fit_report(fits)
    json.dumps(rep)  # JSON-able
    assert rep["alpha_range_deg"] == pytest.approx([-1.0, 4.0])
    lo, hi = rep["eq_4_53"]["s2_bounds_rad"]
    assert lo <= rep["eq_4_53"]["s2_rad"] <= hi
    for key in ("eq_4_53", "eq_4_54", "eq_4_55_corrected"):
        r = rep[key]
        assert 0.0 < r["rms"] <= r["max_abs"] < r["range"], key
        assert r["rms"] < 0.1 * r["range"], key
    # the fits reproduce the driver functions at a point inside the range
    a = 2.0 * DEG
    l0, _, d0, _, _, _, _, t0, t1 = coefficient_groups(cdm.coefficients, a, fits.eta_m)
    assert fits.s1 * math.cos(a / fits.s2) + fits.s3 == pytest.approx(
        t0 * math.cos(a) - d0, abs=rep["eq_4_53"]["max_abs"])
    assert fits.p4 * a + fits.p5 == pytest.approx(t1, abs=rep["eq_4_54"]["max_abs"])
    assert fits.p6 * a + fits.p7 == pytest.approx(t0 * math.sin(a) + l0,
                                                  abs=rep["eq_4_55_corrected"]["max_abs"])


def test_eq_4_55_printed_driver_function_has_the_wrong_slope_and_breaks_gamma_dot(cdm, fits, trims):
    """4.55 prints t0 sin a - l0: its slope is about -C_L^alpha (p6 < 0), and with it the
    compact gamma_dot disagrees with the equations of motion; t0 sin a + l0 agrees."""
    assert fits.p6 > 0.0 > fits.printed_4_55[0]
    tr = trims[10.5]
    x = np.array(tr.state)
    x[StateIndex.ALPHA] += 0.5 * DEG
    x[StateIndex.PITCH_ANGLE] += 0.3 * DEG
    de, phi = tr.elevator_rad + 1.0 * DEG, tr.fuel_air_ratio + 0.1
    xd = cdm_derivatives(0.0, x, [de, phi], cdm)
    gamma_dot_eom = xd[StateIndex.PITCH_ANGLE] - xd[StateIndex.ALPHA]
    a, h, v = x[StateIndex.ALPHA], x[StateIndex.ALTITUDE], x[StateIndex.VELOCITY]
    gam = x[StateIndex.PITCH_ANGLE] - a
    eta = tuple(x[i] for i in (StateIndex.ETA1, StateIndex.ETA2, StateIndex.ETA3))
    _, _, rho, vs = cdm.atmosphere_state(h)
    mach = v / vs
    c = compact_coefficients(cdm, mach, h, a, eta)
    l0, l1, d0, _, _, _, _, t0, t1 = coefficient_groups(cdm.coefficients, a, eta)
    k = 0.5 * rho * v * v * cdm.vehicle.reference_area_m2_m / (cdm.vehicle.mass_kg_m * vs)
    rest = c[1] / mach * phi * math.sin(a) + c[6] * de - c[4] / mach * math.cos(gam) \
        + c[7] * mach * math.cos(gam)
    corrected = k / mach * (t0 * math.sin(a) + l0) + rest
    printed = k / mach * (t0 * math.sin(a) - l0) + rest
    assert corrected == pytest.approx(gamma_dot_eom, rel=1e-12, abs=1e-15)
    assert abs(printed - gamma_dot_eom) > 0.1 * abs(corrected - printed) > 1e-4


def test_eq_4_50_to_4_52_prefactors(cdm, trims):
    """4.50--4.52 print qbar S/(m M^2 v_s); Eq. 2.30/2.31/2.35 (and the equations of motion) need
    qbar S/(m v_s) for c0, c1 and qbar S/(m M v_s) for c5."""
    tr = trims[9.5]
    a, h, eta = tr.alpha_rad, tr.altitude_m, tr.eta_m
    _, _, rho, vs = cdm.atmosphere_state(h)
    m = tr.mach
    qs = 0.5 * rho * (m * vs) ** 2 * cdm.vehicle.reference_area_m2_m
    l0, _, d0, _, _, _, _, t0, t1 = coefficient_groups(cdm.coefficients, a, eta)
    c = compact_coefficients(cdm, m, h, a, eta)
    k = qs / (cdm.vehicle.mass_kg_m * vs)
    assert c[0] == pytest.approx(k * (t0 * math.cos(a) - d0), rel=1e-12)
    assert c[1] == pytest.approx(k * t1, rel=1e-12)
    assert c[5] == pytest.approx(k / m * (t0 * math.sin(a) + l0), rel=1e-12)
    printed = k / m**2
    assert c[1] != pytest.approx(printed * t1, rel=0.5)
    assert c[5] != pytest.approx(printed * (t0 * math.sin(a) - l0), rel=0.5)


def test_compact_form_signs_against_the_equations_of_motion(cdm, trims):
    """The compact form the law is derived from (2.41/4.8: -c2 de - c3 de^2; 4.9: +c6 de) agrees
    with Eq. 2.1--2.2; the printed signs do not."""
    tr = trims[8.89]
    x = np.array(tr.state)
    de, phi = tr.elevator_rad + 2.0 * DEG, tr.fuel_air_ratio
    xd = cdm_derivatives(0.0, x, [de, phi], cdm)
    a, h = x[StateIndex.ALPHA], x[StateIndex.ALTITUDE]
    vs = cdm.atmosphere_state(h)[3]
    mach = x[StateIndex.VELOCITY] / vs
    c = compact_coefficients(cdm, mach, h, a, tr.eta_m)
    mdot, gdot, _, _ = compact_derivatives(cdm, mach, 0.0, a, 0.0, h, de, phi, tr.eta_m)
    assert mdot == pytest.approx(xd[StateIndex.VELOCITY] / vs, rel=1e-10, abs=1e-14)
    gdot_eom = xd[StateIndex.PITCH_ANGLE] - xd[StateIndex.ALPHA]
    assert gdot == pytest.approx(gdot_eom, rel=1e-10, abs=1e-14)
    mdot_printed = mdot + 2.0 * (c[2] * de + c[3] * de * de)
    gdot_printed = gdot - 2.0 * c[6] * de
    assert abs(mdot_printed - xd[StateIndex.VELOCITY] / vs) > 1e-4
    assert abs(gdot_printed - gdot_eom) > 1e-4


# ----------------------------------------------------------------------------------------
# The circular dependency, Eq. 4.79
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("variant", ["thesis", "exact"])
def test_resolved_dependency_satisfies_4_79(cdm, fits, trims, variant):
    ctl = _ctl(cdm, fits, variant=variant)
    for s in _states(trims, n=30) + _states(trims, n=10, seed=3, spread=8.0):
        out = ctl.evaluate(**s)
        assert abs(out.residual_4_79) < 1e-12
        assert 1 <= out.iterations <= 12
        assert not out.has(F.FIXED_POINT_NOT_CONVERGED)
        # 4.79 recomputed independently from the compact coefficients at alpha_r
        c = compact_coefficients(cdm, s["mach"], s["altitude_m"], out.alpha_ref_rad, s["eta"])
        dz = -(c[8] + c[9] * out.fuel_air_ratio_cmd) / c[10]
        assert out.delta_e_zeta_rad == pytest.approx(dz, abs=1e-12)


def test_warm_start_state_round_trip(cdm, fits, trims):
    ctl = _ctl(cdm, fits)
    seq = _states(trims, n=6)
    for s in seq[:4]:
        ctl.evaluate(**s)
    saved = ctl.get_state()
    json.dumps(saved)
    a = ctl.evaluate(**seq[4])
    ctl.evaluate(**seq[5])
    ctl.set_state(saved)
    b = ctl.evaluate(**seq[4])
    assert a == b  # bit-identical after restoring the state
    ctl.reset()
    c = ctl.evaluate(**seq[4])  # cold start: same answer to tol
    assert c.elevator_cmd_rad == pytest.approx(a.elevator_cmd_rad, abs=1e-12)
    assert c.fuel_air_ratio_cmd == pytest.approx(a.fuel_air_ratio_cmd, abs=1e-11)
    with pytest.raises(ValueError):
        ctl.set_state({"warm": True})


def test_reference_commands_are_inputs_of_every_call(cdm, fits, trims):
    tr = trims[8.89]
    ctl = _ctl(cdm, fits)
    args = (tr.mach, 0.0, tr.alpha_rad, 0.0, tr.altitude_m, tr.eta_m)
    up = ctl.evaluate(*args, 10.5, 0.0)
    down = ctl.evaluate(*args, tr.mach - 1.0, 0.0)
    hold = ctl.evaluate(*args, tr.mach, 0.0)
    assert up.fuel_air_ratio_cmd > hold.fuel_air_ratio_cmd > down.fuel_air_ratio_cmd
    climb = ctl.evaluate(*args, tr.mach, 0.5 * DEG)
    assert climb.alpha_ref_rad > hold.alpha_ref_rad


# ----------------------------------------------------------------------------------------
# The designed error dynamics
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("variant", ["thesis", "exact"])
@pytest.mark.parametrize("measured", [False, True])
def test_q_dot_error_dynamics_hold_at_any_state(cdm, fits, trims, variant, measured):
    ctl = _ctl(cdm, fits, variant=variant)
    k4 = ctl.gains.k4
    rng = np.random.default_rng(11)
    for s in _states(trims, n=30, spread=3.0):
        phi_m = float(rng.uniform(0.1, 1.1)) if measured else None
        out = ctl.evaluate(**s, phi_measured=phi_m)
        qdot = _cdm_rates(cdm, s, s["alpha"], s["q"], out, phi=phi_m)[3]
        assert qdot == pytest.approx(-k4 * (s["q"] - out.q_ref_rad_s), rel=1e-10, abs=1e-12)


@pytest.mark.parametrize("variant", ["thesis", "exact"])
def test_alpha_dot_error_dynamics_hold_where_q_equals_q_ref(cdm, fits, trims, variant):
    ctl = _ctl(cdm, fits, variant=variant)
    k3 = ctl.gains.k3
    for s in _states(trims, n=20, spread=2.0):
        q_ref = ctl.evaluate(**s).q_ref_rad_s
        s2 = dict(s, q=q_ref)
        out = ctl.evaluate(**s2)
        assert out.q_ref_rad_s == pytest.approx(q_ref, abs=1e-15)
        adot = _cdm_rates(cdm, s2, s["alpha"], q_ref, out)[2]
        assert adot == pytest.approx(-k3 * (s["alpha"] - out.alpha_ref_rad), rel=1e-10, abs=1e-13)


def test_exact_variant_on_the_manifold(cdm, fits, trims):
    """alpha = alpha_r, Q = Q_r: M_dot = -K1 dM, gamma_dot = -K2 dgamma, alpha_dot = 0 (= -K3 *
    0) to ~1e-12 where phi is not saturated; with phi saturated the M_dot equation is dropped
    (saturation-aware step 1) and only gamma_dot follows its law."""
    ctl = _ctl(cdm, fits, variant="exact", moment_cap_deg=None)
    k1, k2, k3, _ = ctl.gains
    n_unsat = n_sat = 0
    states = (_states(trims, n=24, mach_spread=3e-4, gamma_spread_deg=0.02)
              + _states(trims, n=12, seed=5, spread=2.0, mach_spread=0.2))
    for s in states:
        a, q, out = _manifold_point(ctl, s)
        assert a == pytest.approx(out.alpha_ref_rad, abs=1e-15)
        assert q == pytest.approx(out.q_ref_rad_s, abs=1e-15)
        if out.flags & (F.ALPHA_REF_CLAMPED | F.ALPHA_REF_NO_REAL_ROOT):
            continue
        mdot, gdot, adot, qdot = _cdm_rates(cdm, s, a, q, out)
        assert gdot == pytest.approx(-k2 * (s["gamma"] - s["gamma_ref"]), abs=1e-12)
        assert adot == pytest.approx(-k3 * (a - out.alpha_ref_rad), abs=1e-12)
        if out.flags & (F.PHI_SATURATED_HIGH | F.PHI_SATURATED_LOW):
            n_sat += 1
            assert abs(mdot + k1 * (s["mach"] - s["mach_ref"])) > 1e-6
        else:
            n_unsat += 1
            assert mdot == pytest.approx(-k1 * (s["mach"] - s["mach_ref"]), abs=1e-12)
    assert n_unsat >= 10 and n_sat >= 3


def test_thesis_variant_on_the_manifold_to_the_accuracy_of_its_fits(cdm, fits, trims):
    """The thesis variant replaces D0(a_r) by s1 + s3 (cos(a_r/s2) ~ 1), t1 by p4 a_r + p5,
    N0 by p6 a_r + p7 and sin a_r by a_r: the manifold identities hold to the resulting bounds
    (computed from the fit statistics, not assumed)."""
    ctl = _ctl(cdm, fits, variant="thesis", moment_cap_deg=None)
    k1, k2, k3, _ = ctl.gains
    st_ = fits.stats
    worst_m = worst_g = 0.0
    lo, hi = fits.alpha_range_rad
    n = 0
    for s in _states(trims, n=24, mach_spread=3e-4, gamma_spread_deg=0.02):
        a, q, out = _manifold_point(ctl, s)
        if out.flags & (F.PHI_SATURATED_HIGH | F.PHI_SATURATED_LOW | F.ALPHA_REF_CLAMPED):
            continue
        if not lo <= a <= hi:  # the fit statistics hold over the fit range only
            continue
        n += 1
        mdot, gdot, adot, _ = _cdm_rates(cdm, s, a, q, out)
        _, _, rho, vs = cdm.atmosphere_state(s["altitude_m"])
        k = 0.5 * rho * (s["mach"] * vs) ** 2 * cdm.vehicle.reference_area_m2_m / (
            cdm.vehicle.mass_kg_m * vs)
        t1 = coefficient_groups(cdm.coefficients, a, s["eta"])[8]
        phi = out.fuel_air_ratio_cmd
        bound_m = k * (st_["d0_small_angle"]["max_abs"]
                       + phi * (st_["t1"]["max_abs"] + abs(t1) * (1.0 - math.cos(a))))
        bound_g = k / s["mach"] * (st_["n0_driver"]["max_abs"]
                                   + phi * (st_["t1"]["max_abs"] * abs(a)
                                            + abs(t1) * abs(math.sin(a) - a)))
        em = abs(mdot + k1 * (s["mach"] - s["mach_ref"]))
        eg = abs(gdot + k2 * (s["gamma"] - s["gamma_ref"]))
        assert em <= 1.01 * bound_m
        assert eg <= 1.01 * bound_g
        assert adot == pytest.approx(-k3 * (a - out.alpha_ref_rad), abs=1e-12)
        worst_m, worst_g = max(worst_m, em), max(worst_g, eg)
    # the size of the thesis variant's error on this CDM (stated in the module docstring)
    assert n >= 10
    assert worst_m < 1e-2 and worst_g < 1e-5


@pytest.mark.parametrize("mach", [8.89, 10.5, 9.5])
def test_exact_variant_holds_the_cdm_trim(cdm, fits, trims, mach):
    """At the CDM trim with M_r = M, gamma_r = 0 the exact law returns the trim: alpha_r =
    alpha_trim, phi = phi_trim, delta_e = delta_e_trim, Q_r = 0.  (If the trim's phi is outside
    the actuator range the saturation-aware step cannot hold it; the unsaturated law is used and
    the limit is flagged.)"""
    tr = trims[mach]
    inside = tr.within_limits
    ctl = _ctl(cdm, fits, variant="exact", saturation_aware=inside)
    out = ctl.evaluate(tr.mach, 0.0, tr.alpha_rad, 0.0, tr.altitude_m, tr.eta_m, tr.mach, 0.0)
    assert out.alpha_ref_rad == pytest.approx(tr.alpha_rad, abs=1e-9)
    assert out.fuel_air_ratio_cmd == pytest.approx(tr.fuel_air_ratio, rel=1e-8)
    assert out.elevator_cmd_rad == pytest.approx(tr.elevator_rad, abs=1e-9)
    assert out.delta_e_zeta_rad == pytest.approx(tr.elevator_rad, abs=1e-9)
    assert out.delta_e_psi_rad == pytest.approx(tr.elevator_rad, abs=1e-9)
    assert out.q_ref_rad_s == pytest.approx(0.0, abs=1e-10)
    if inside:
        assert out.flags == 0
    else:
        assert out.has(F.FUEL_AIR_RATIO_ABOVE_LIMIT) or out.has(F.FUEL_AIR_RATIO_BELOW_LIMIT)


def test_thesis_variant_near_the_trim(cdm, fits, trims):
    """The thesis variant does not hold the trim exactly: its phi is off by the error of the
    constant s1 + s3 that replaces D0(alpha_r) (phi error = that error / t1), its alpha_r only
    slightly (the N0 fit is accurate)."""
    for tr in trims.values():
        ctl = _ctl(cdm, fits, variant="thesis", saturation_aware=False)
        out = ctl.evaluate(tr.mach, 0.0, tr.alpha_rad, 0.0, tr.altitude_m, tr.eta_m, tr.mach, 0.0)
        assert out.alpha_ref_rad == pytest.approx(tr.alpha_rad, abs=0.05 * DEG)
        l0, _, d0, _, _, _, _, t0, t1 = coefficient_groups(cdm.coefficients, tr.alpha_rad, tr.eta_m)
        d0_err = (fits.s1 + fits.s3) - (t0 * math.cos(tr.alpha_rad) - d0)
        assert abs(out.fuel_air_ratio_cmd - tr.fuel_air_ratio) <= 1.5 * abs(d0_err) / t1 + 0.02


# ----------------------------------------------------------------------------------------
# Each corrected sign of the controller equations
# ----------------------------------------------------------------------------------------
def _reference_step1(cdm, s, gains, mdot_de_sign, gdot_de_sign, guess):
    """Independent step 1 + 4.79 by fsolve on (alpha_r, phi, de_zeta) with the delta_e terms of
    M_dot (z1, Eq. 4.45/4.58) and gamma_dot (z2, Eq. 4.46/4.59) signed as given: corrected
    (-1, +1) or printed (+1, -1)."""
    k1, k2 = gains[0], gains[1]
    m, g, h, eta = s["mach"], s["gamma"], s["altitude_m"], s["eta"]

    def eqs(z):
        ar, phi, dz = z
        c = compact_coefficients(cdm, m, h, ar, eta)
        mdot = (c[0] + c[1] * phi * math.cos(ar) + mdot_de_sign * (c[2] * dz + c[3] * dz * dz)
                - c[4] * math.sin(g))
        gdot = (c[5] + c[1] / m * phi * math.sin(ar) + gdot_de_sign * c[6] * dz
                - c[4] / m * math.cos(g) + c[7] * m * math.cos(g))
        return [mdot + k1 * (m - s["mach_ref"]), (gdot + k2 * (g - s["gamma_ref"])) * m,
                dz + (c[8] + c[9] * phi) / c[10]]

    z, _, ier, msg = fsolve(eqs, guess, full_output=True, xtol=1e-14)
    assert max(abs(r) for r in eqs(z)) < 1e-13, msg  # ier 3 = "no further improvement" is fine
    return z


def test_z1_z2_signs_4_58_4_59(cdm, fits, trims):
    """With the corrected z1 (+c2 de + c3 de^2) and z2 (-M c6 de) the exact law equals an
    independent solve of 4.45/4.46/4.79 and the CDM follows M_dot = -K1 dM, gamma_dot = -K2 dg on
    the manifold; the printed z1 breaks M_dot, the printed z2 breaks gamma_dot."""
    ctl = _ctl(cdm, fits, variant="exact", moment_cap_deg=None)
    k1, k2 = ctl.gains.k1, ctl.gains.k2
    for s in _states(trims, n=6, seed=21, mach_spread=3e-4, gamma_spread_deg=0.02):
        a, q, out = _manifold_point(ctl, s)
        assert out.flags == 0  # unsaturated: the reference solve has no limits
        guess = [out.alpha_ref_rad, out.fuel_air_ratio_cmd, out.delta_e_zeta_rad]
        ref = _reference_step1(cdm, s, ctl.gains, -1.0, +1.0, guess)
        assert ref == pytest.approx(guess, abs=1e-11)
        dm, dg = s["mach"] - s["mach_ref"], s["gamma"] - s["gamma_ref"]
        for signs, broken in (((+1.0, +1.0), "mach"), ((-1.0, -1.0), "gamma")):
            ar, phi, dz = _reference_step1(cdm, s, ctl.gains, *signs, guess)
            # the plant (corrected CDM) on that manifold point, with the elevator trimming it
            mdot, gdot, _, _ = compact_derivatives(cdm, s["mach"], s["gamma"], ar, 0.0,
                                                   s["altitude_m"], dz, phi, s["eta"])
            if broken == "mach":
                assert abs(mdot + k1 * dm) > 1e-5
            else:
                assert abs(gdot + k2 * dg) > 1e-6


def test_q_ref_sign_4_75(cdm, fits, trims):
    """Q_r = gamma_dot(a, phi, de_psi) - K3 (a - a_r) needs +c6 de_psi (4.75 prints -c6 de_psi):
    at Q = Q_r the printed Q_r gives alpha_dot != -K3 (a - a_r), the corrected one the law."""
    ctl = _ctl(cdm, fits, variant="exact")
    k3 = ctl.gains.k3
    for s in _states(trims, n=6, seed=4):
        out = ctl.evaluate(**s)
        c = compact_coefficients(cdm, s["mach"], s["altitude_m"], s["alpha"], s["eta"])
        q_printed = out.q_ref_rad_s - 2.0 * c[6] * out.delta_e_psi_rad
        for q_ref, holds in ((out.q_ref_rad_s, True), (q_printed, False)):
            # at Q = Q_r the law's elevator is de_psi (4.82 with Q - Q_r = 0)
            adot = compact_derivatives(cdm, s["mach"], s["gamma"], s["alpha"], q_ref,
                                       s["altitude_m"], out.delta_e_psi_rad,
                                       out.fuel_air_ratio_cmd, s["eta"])[2]
            err = abs(adot + k3 * (s["alpha"] - out.alpha_ref_rad))
            if holds:
                assert err < 1e-12
            else:
                assert err > 1e-4


# ----------------------------------------------------------------------------------------
# Gains: Routh and eigenvalues
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("mach", [8.89, 10.5, 9.5])
def test_table_4_3_gains_are_unstable_and_the_defaults_stable(cdm, fits, trims, mach):
    tr = trims[mach]
    r43 = routh_check(TABLE_4_3, cdm, tr.mach, tr.altitude_m, trim=tr)
    rdef = routh_check(DEFAULT_GAINS, cdm, tr.mach, tr.altitude_m, trim=tr)
    # reduced Routh check: a2 > K2
    assert r43["stable"] is (r43["a2"] > TABLE_4_3.k2)
    assert not r43["stable"] and r43["max_real_part"] > 0.0
    assert rdef["stable"] and rdef["margin"] > 1.0 and rdef["max_real_part"] < -0.2
    # the cubic's roots are the roots of s^3 + a2 s^2 + K3 K4 s + K2 K3 K4
    k1, k2, k3, k4 = TABLE_4_3
    for root in r43["roots"]:
        assert abs(root**3 + r43["a2"] * root**2 + k3 * k4 * root + k2 * k3 * k4) < 1e-8
    for variant in ("thesis", "exact"):
        ev43 = closed_loop_eigenvalues(_ctl(cdm, fits, gains=TABLE_4_3, variant=variant), cdm, tr)
        evd = closed_loop_eigenvalues(_ctl(cdm, fits, variant=variant), cdm, tr)
        assert ev43[0].real > 0.0  # unstable, as Routh predicts
        assert evd[0].real < -0.2  # the chosen margin (first-order actuators 20 / 10 rad/s)
        ev_ideal = closed_loop_eigenvalues(_ctl(cdm, fits, variant=variant), cdm, tr,
                                           actuators=False)
        assert ev_ideal[0].real < -0.2
        assert len(evd) == len(ev_ideal) + 2


def test_closed_loop_eigenvalues_with_altitude_have_the_neutral_altitude_mode(cdm, fits, trims):
    tr = trims[10.5]
    ev = closed_loop_eigenvalues(_ctl(cdm, fits), cdm, tr, include_altitude=True)
    assert min(abs(ev)) < 1e-3  # h is not regulated (only gamma): a zero eigenvalue
    assert sorted(ev.real)[-2] < -0.2


# ----------------------------------------------------------------------------------------
# Saturation-aware step 1 and the moment cap
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("variant", ["thesis", "exact"])
def test_saturation_aware_step_1(cdm, fits, trims, variant):
    tr = trims[8.89]
    args = (tr.mach, 0.0, tr.alpha_rad, 0.0, tr.altitude_m, tr.eta_m)
    ctl = _ctl(cdm, fits, variant=variant)
    up = ctl.evaluate(*args, 10.5, 0.0)
    assert up.has(F.PHI_SATURATED_HIGH) and not up.has(F.FUEL_AIR_RATIO_ABOVE_LIMIT)
    assert up.fuel_air_ratio_cmd == pytest.approx(ctl.phi_limits[1], abs=1e-15)
    assert up.fuel_air_ratio_unconstrained > ctl.phi_limits[1]
    down = ctl.evaluate(*args, 7.5, 0.0)
    assert down.has(F.PHI_SATURATED_LOW)
    assert down.fuel_air_ratio_cmd == pytest.approx(ctl.phi_limits[0], abs=1e-15)
    for out in (up, down):
        assert _finite(out) and abs(out.residual_4_79) < 1e-12
    raw = _ctl(cdm, fits, variant=variant, saturation_aware=False).evaluate(*args, 10.5, 0.0)
    assert raw.fuel_air_ratio_cmd > ctl.phi_limits[1]
    assert raw.has(F.FUEL_AIR_RATIO_ABOVE_LIMIT) and not raw.has(F.PHI_SATURATED_HIGH)
    assert raw.fuel_air_ratio_cmd_clipped == pytest.approx(ctl.phi_limits[1], abs=1e-15)


@pytest.mark.parametrize("variant", ["thesis", "exact"])
def test_moment_cap_keeps_the_balancing_elevator_inside_the_margin(variant):
    """On the published Parker CDM (thrust moment arm 8.36 ft) full throttle would need more
    elevator than the cap allows: phi stops where the balancing elevator is 1 deg inside."""
    pm = parker_2007_model()
    tr = trim_cdm(pm, 7702.08 * FT, 85_000.0 * FT)
    ctl = ImcController(pm, variant=variant)
    out = ctl.evaluate(tr.mach, 0.0, tr.alpha_rad, 0.0, tr.altitude_m, None, tr.mach + 1.0, 0.0)
    assert out.has(F.MOMENT_CAP_ACTIVE | F.PHI_SATURATED_HIGH)
    assert out.phi_upper_bound < ctl.phi_limits[1]
    assert out.fuel_air_ratio_cmd == pytest.approx(out.phi_upper_bound, abs=1e-15)
    c = compact_coefficients(pm, tr.mach, tr.altitude_m, tr.alpha_rad)
    balance = -(c[8] + c[9] * out.fuel_air_ratio_cmd) / c[10]
    assert balance == pytest.approx(ctl.elevator_limits_rad[1] - 1.0 * DEG, abs=1e-12)
    off = ImcController(pm, variant=variant, moment_cap_deg=None)
    o2 = off.evaluate(tr.mach, 0.0, tr.alpha_rad, 0.0, tr.altitude_m, None, tr.mach + 1.0, 0.0)
    assert not o2.has(F.MOMENT_CAP_ACTIVE)
    assert o2.fuel_air_ratio_cmd == pytest.approx(off.phi_limits[1], abs=1e-15)


# ----------------------------------------------------------------------------------------
# Singular cases: flags, never NaN
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("variant", ["thesis", "exact"])
def test_no_elevator_authority_c10_zero(cdm, trims, variant):
    coeffs = dataclasses.replace(cdm.coefficients, cm_de=0.0)
    flat = CdmModel(cdm.vehicle, coeffs)
    ctl = ImcController(flat, variant=variant)
    tr = trims[10.5]
    out = ctl.evaluate(tr.mach, 0.0, tr.alpha_rad, 0.0, tr.altitude_m, tr.eta_m, tr.mach, 0.0)
    assert out.has(F.C10_SMALL) and _finite(out)
    assert out.has(F.ELEVATOR_ABOVE_LIMIT) or out.has(F.ELEVATOR_BELOW_LIMIT)
    lo, hi = ctl.elevator_limits_rad
    assert lo <= out.elevator_cmd_clipped_rad <= hi


@pytest.mark.parametrize("saturation_aware", [False, True])
def test_denominator_of_4_70_through_zero(cdm, fits, trims, saturation_aware):
    """A deceleration command makes the 4.70 denominator z1 - k s1 + k p6 change sign (about
    M_r = M - k p6).  The denominator is recomputed here from the law's own de_zeta; bisection
    on M_r finds its zero.  Saturation-aware: the denominator passes through zero continuously
    and alpha_r is flagged singular there.  Literal law (no saturation awareness): alpha_r = z2/den
    runs to +-inf, is clamped, de_zeta jumps by radians and the fixed point jumps over the
    singularity (two clamped fixed points on either side): flagged clamped.  Always finite."""
    tr = trims[8.89]  # eta = fits.eta_m: no eta correction of s3
    assert tuple(tr.eta_m) == pytest.approx(fits.eta_m, abs=1e-12)
    ctl = _ctl(cdm, fits, variant="thesis", saturation_aware=saturation_aware)
    k1 = ctl.gains.k1
    c = compact_coefficients(cdm, tr.mach, tr.altitude_m, tr.alpha_rad, tr.eta_m)
    _, _, rho, vs = cdm.atmosphere_state(tr.altitude_m)
    k = 0.5 * rho * (tr.mach * vs) ** 2 * cdm.vehicle.reference_area_m2_m / (
        cdm.vehicle.mass_kg_m * vs)

    def den(m_ref):
        ctl.reset()
        out = ctl.evaluate(tr.mach, 0.0, tr.alpha_rad, 0.0, tr.altitude_m, tr.eta_m, m_ref, 0.0)
        assert _finite(out)
        d = out.delta_e_zeta_rad
        z1 = -k1 * (tr.mach - m_ref) - k * fits.s3 + c[2] * d + c[3] * d * d  # gamma = 0
        return z1 - k * fits.s1 + k * fits.p6, out

    lo, hi = tr.mach - 3.0, tr.mach
    assert den(lo)[0] < 0.0 < den(hi)[0]
    flagged = []
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        d, out = den(mid)
        if abs(d) < 1e-3 * k * fits.p6:
            assert out.has(F.ALPHA_REF_SINGULAR)
            flagged.append(out)
        if d < 0.0:
            lo = mid
        else:
            hi = mid
    if saturation_aware:
        assert len(flagged) > 5
    else:
        for m_ref in (lo, hi):
            out = den(m_ref)[1]
            assert out.has(F.ALPHA_REF_CLAMPED) or out.has(F.ALPHA_REF_SINGULAR)
            assert abs(out.residual_4_79) < 1e-12


def test_no_real_root_of_the_saturated_quadratic(cdm, fits, trims):
    """The saturated thesis step 1 solves k p4 phi a^2 + k (p6 + p5 phi) a - z2 = 0; a (synthetic)
    strongly alpha-dependent thrust fit and a large gamma error make its discriminant negative:
    the vertex is used and flagged."""
    tr = trims[10.5]
    steep = dataclasses.replace(fits, p4=100.0)
    ctl = ImcController(cdm, fits=steep, variant="thesis", phi_limits=(0.5, 1.1))
    out = ctl.evaluate(tr.mach, 3.0 * DEG, tr.alpha_rad, 0.0, tr.altitude_m, tr.eta_m, tr.mach, 0.0)
    assert out.has(F.ALPHA_REF_NO_REAL_ROOT) and _finite(out)
    assert out.has(F.PHI_SATURATED_LOW) or out.has(F.PHI_SATURATED_HIGH)


@pytest.mark.parametrize("variant", ["thesis", "exact"])
def test_alpha_and_alpha_ref_at_zero(cdm, fits, trims, variant):
    """alpha = 0 and alpha_r -> 0 (where 4.29/4.31 and 4.49/4.57 divide by sin alpha): finite,
    alpha_r = 0 flagged as information, the identities still hold."""
    tr = trims[10.5]
    ctl = _ctl(cdm, fits, variant=variant, moment_cap_deg=None)
    args = dict(mach=tr.mach, gamma=0.0, alpha=0.0, q=0.0, altitude_m=tr.altitude_m,
                eta=tr.eta_m, mach_ref=tr.mach)
    lo, hi = -2.0 * DEG, 0.0  # gamma_r for which alpha_r crosses 0
    assert ctl.evaluate(**args, gamma_ref=lo).alpha_ref_rad < 0.0
    assert ctl.evaluate(**args, gamma_ref=hi).alpha_ref_rad > 0.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if ctl.evaluate(**args, gamma_ref=mid).alpha_ref_rad < 0.0:
            lo = mid
        else:
            hi = mid
    out = ctl.evaluate(**args, gamma_ref=hi)
    assert abs(out.alpha_ref_rad) < 1e-6
    assert out.has(F.ALPHA_REF_NEAR_ZERO) and _finite(out)
    qdot = compact_derivatives(cdm, tr.mach, 0.0, 0.0, 0.0, tr.altitude_m, out.elevator_cmd_rad,
                               out.fuel_air_ratio_cmd, tr.eta_m)[3]
    assert qdot == pytest.approx(-ctl.gains.k4 * (0.0 - out.q_ref_rad_s), rel=1e-10, abs=1e-13)


def test_commands_beyond_the_limits_are_flagged_not_clipped(cdm, fits, trims):
    tr = trims[9.5]
    ctl = _ctl(cdm, fits)
    args = (tr.mach, 0.0, tr.alpha_rad, 0.0, tr.altitude_m, tr.eta_m, tr.mach, 0.0)
    base = ctl.evaluate(*args)
    lo, hi = ctl.elevator_limits_rad
    # c10 < 0: a positive pitch-rate error asks for more (nose-down) elevator
    for q, flag, bound in ((3.0, F.ELEVATOR_ABOVE_LIMIT, hi), (-3.0, F.ELEVATOR_BELOW_LIMIT, lo)):
        out = ctl.evaluate(tr.mach, 0.0, tr.alpha_rad, q, tr.altitude_m, tr.eta_m, tr.mach, 0.0)
        assert out.has(flag) and _finite(out)
        assert out.elevator_cmd_rad != pytest.approx(bound, abs=1e-3)  # raw, not clipped
        assert out.elevator_cmd_clipped_rad == pytest.approx(bound, abs=1e-15)
        # the raw command is the law's value: Q_dot = -K4 (Q - Q_r) with it
        qdot = compact_derivatives(cdm, tr.mach, 0.0, tr.alpha_rad, q, tr.altitude_m,
                                   out.elevator_cmd_rad, out.fuel_air_ratio_cmd, tr.eta_m)[3]
        assert qdot == pytest.approx(-ctl.gains.k4 * (q - out.q_ref_rad_s), rel=1e-10)
    assert base.elevator_cmd_clipped_rad == base.elevator_cmd_rad


@settings(max_examples=150, deadline=None)
@given(mach=st.floats(0.5, 25.0), gamma=st.floats(-1.0, 1.0), alpha=st.floats(-1.0, 1.0),
       q=st.floats(-5.0, 5.0), h=st.floats(20_000.0, 45_000.0), e1=st.floats(-0.5, 0.5),
       mach_ref=st.floats(0.5, 25.0), gamma_ref=st.floats(-1.0, 1.0),
       phi_m=st.one_of(st.none(), st.floats(-1.0, 3.0)),
       variant=st.sampled_from(["thesis", "exact"]), sat=st.booleans(),
       cap=st.sampled_from([None, 1.0, 5.0]))
def test_never_nan(mach, gamma, alpha, q, h, e1, mach_ref, gamma_ref, phi_m, variant, sat, cap):
    ctl = _never_nan_ctl(variant, sat, cap)
    out = ctl.evaluate(mach, gamma, alpha, q, h, (e1, 0.0, 0.0), mach_ref, gamma_ref,
                       phi_measured=phi_m)
    assert _finite(out)
    assert isinstance(out.flags, int) and out.iterations >= 1


_CACHE: dict = {}


def _never_nan_ctl(variant, sat, cap):
    key = (variant, sat, cap)
    if key not in _CACHE:
        base = _CACHE.get("base")
        if base is None:
            base = _CACHE["base"] = ImcController()
        _CACHE[key] = base.replace(variant=variant, saturation_aware=sat, moment_cap_deg=cap)
    return _CACHE[key]


def test_non_finite_inputs_are_rejected(cdm, fits, trims):
    tr = trims[10.5]
    ctl = _ctl(cdm, fits)
    good = (tr.mach, 0.0, tr.alpha_rad, 0.0, tr.altitude_m, tr.eta_m, tr.mach, 0.0)
    for i in (0, 1, 2, 3, 6, 7):
        bad = list(good)
        bad[i] = math.nan
        with pytest.raises(ValueError, match="finite"):
            ctl.evaluate(*bad)
    with pytest.raises(ValueError, match="mach"):
        ctl.evaluate(0.0, *good[1:])
    with pytest.raises(ValueError):
        ctl.evaluate(*good, phi_measured=math.inf)


def test_constructor_validation(cdm, fits):
    with pytest.raises(ValueError, match="variant"):
        ImcController(cdm, fits=fits, variant="literal")
    with pytest.raises(ValueError, match="gains"):
        ImcController(cdm, fits=fits, gains=(1.0, -1.0, 1.0, 4.0))
    with pytest.raises(ValueError, match="moment_cap_deg"):
        ImcController(cdm, fits=fits, moment_cap_deg=-1.0)
    with pytest.raises(ValueError, match="unknown"):
        ImcController(cdm, fits=fits).replace(colour="red")
    assert ImcController(cdm, fits=fits, gains=TABLE_4_3).gains == TABLE_4_3


def test_flags_have_names():
    out_flags = int(F.PHI_SATURATED_HIGH | F.MOMENT_CAP_ACTIVE)
    names = ImcFlag(out_flags).name
    assert "PHI_SATURATED_HIGH" in names and "MOMENT_CAP_ACTIVE" in names
    values = [int(f) for f in ImcFlag if int(f)]
    assert len(values) == len(set(values))
    assert all(v & (v - 1) == 0 for v in values)  # one bit each
