"""Lyapunov check of thesis Section 4.5 (hsv_components.analysis.lyapunov) on the fitted CDM.

What is checked:

* the region D is the documented scenario region;
* the bounding constants b1..b30 are computed, reproducible, finite exactly where the term
  vanishes with its error (the set of defined constants is derived in the module docstring),
  and the defined ones agree with closed forms or mean-value bounds of the CDM;
* the terms behind undefined constants really do not vanish at zero error (b7: an identity);
* the bound matrix is the literal transcription (a hand-evaluated case), symmetric, and
  check_gains / gain_search return consistent eigenvalues;
* the independent V_dot check: the sampled V_dot matches dV/dt along a solution and the exact
  local quadratic form; on gains where that form is negative definite (found by the search), V
  decreases monotonically along trajectories started near the manifold; on the default gains V
  decays but not monotonically, as the form's positive eigenvalue says; on Table 4.3 it grows.

No expected value is a number copied from a run: everything is computed from the CDM.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hsv_components.analysis import lyapunov as L
from hsv_components.design_model.cdm import compact_coefficients
from hsv_components.design_model.cdm_fit import fitted_cdm_model
from hsv_components.control.imc import DEFAULT_GAINS, TABLE_4_3
from hsv_components.units import DEG, FT

N = 1500  # sample size of the constants in the tests (the report uses 6000)


@pytest.fixture(scope="module")
def cdm():
    return fitted_cdm_model()


@pytest.fixture(scope="module")
def consts(cdm):
    return {(g, v): L.bounding_constants(g, v, cdm=cdm, n_samples=N, seed=3)
            for g in (DEFAULT_GAINS, TABLE_4_3) for v in ("thesis", "exact")}


def test_region_is_the_documented_scenario_region():
    r = L.REGION
    assert r.mach == (8.89, 10.5) and r.mach_ref == (8.89, 10.5)
    assert r.gamma_rad == pytest.approx((-0.5 * DEG, 0.5 * DEG))
    assert r.alpha_rad == pytest.approx((-1.0 * DEG, 4.0 * DEG))
    assert r.q_rad_s == pytest.approx((-2.0 * DEG, 2.0 * DEG))
    assert r.gamma_ref_rad == 0.0 and r.altitude_m == pytest.approx(104_007.0 * FT)
    d = r.to_dict()
    assert d["max_abs_mach_error"] == pytest.approx(10.5 - 8.89)
    assert json.loads(json.dumps(d)) == d
    assert r.contains(9.0, 0.0, 2.0 * DEG, 0.0) and not r.contains(9.0, 0.0, 5.0 * DEG, 0.0)
    with pytest.raises(ValueError, match="alpha_rad"):
        L.OperatingRegion(alpha_rad=(1.0, 0.0))


@pytest.mark.parametrize("variant", ["thesis", "exact"])
@pytest.mark.parametrize("gains", [DEFAULT_GAINS, TABLE_4_3])
def test_constants_are_finite_exactly_where_defined(consts, gains, variant):
    c = consts[(gains, variant)]
    assert sorted(c["defined"]) == list(L.DEFINED_EXPECTED)
    assert sorted(c["defined"] + c["not_defined"]) == list(range(1, 31))
    for k in range(1, 31):
        e = c["constants"][f"b{k}"]
        assert e["zero_set_samples"] > 0
        rng = e["term_range"]
        assert all(math.isfinite(v) for v in rng.values())
        if e["defined"]:
            assert math.isfinite(e["value"]) and e["value"] > 0.0
            # below the mean-value certificate (for the terms without a phi factor, whose
            # certificate is a product of maxima, also not far below it)
            assert e["value_sample"] <= e["value"] <= e["upper_bound"] * (1 + 1e-9)
            if k in (1, 4, 23, 24, 30):
                assert e["value"] >= 0.7 * e["upper_bound"]
            # the Lipschitz constant dominates both one-sided ratios
            lo, hi = e["signed_interval"]
            assert e["value"] >= max(abs(lo), abs(hi)) * (1 - 1e-12)
            assert e["signed_feasible"] is (lo <= hi)
            assert e["max_abs_at_zero_error"] <= 1e-6 * rng["max_abs"]
        else:
            assert e["value"] is None and e["signed_feasible"] is False
            assert e["upper_bound"] is None and "no finite constant" in e["reason"]
            # a term that does not vanish where its error does: no finite constant
            assert e["max_abs_at_zero_error"] > 1e-6 * rng["max_abs"]
        assert math.isfinite(e["edge_surrogate"]) and e["edge_surrogate"] >= 0.0


def test_constants_are_reproducible(cdm, consts):
    again = L.bounding_constants(DEFAULT_GAINS, "thesis", cdm=cdm, n_samples=N, seed=3)
    assert again == consts[(DEFAULT_GAINS, "thesis")]
    other = L.bounding_constants(DEFAULT_GAINS, "thesis", cdm=cdm, n_samples=N, seed=4)
    for k in L.DEFINED_EXPECTED:  # another sample: the same constants to a few per cent
        a, b = other["constants"][f"b{k}"]["value"], again["constants"][f"b{k}"]["value"]
        assert a == pytest.approx(b, rel=0.05)


def test_defined_constants_against_the_cdm(cdm, consts):
    """b23, b24, b30 in closed form; b1, b4 below the mean-value (derivative) bound."""
    c = consts[(DEFAULT_GAINS, "exact")]["constants"]
    reg = L.REGION
    h = reg.altitude_m
    eta = L.ClosedLoop(DEFAULT_GAINS, "exact", cdm).eta
    machs = np.linspace(*reg.mach, 41)
    cc = np.array([compact_coefficients(cdm, m, h, 0.02, eta) for m in machs])
    c4, c7 = cc[0, 4], cc[0, 7]
    # sup |c4 sin g / g| -> c4 as g -> 0.  The signed ratio is -c4 sin(g)/g on both sides:
    # sup over g > 0 is -c4 sin(g_max)/g_max > inf over g < 0 ~ -c4, so the literal one-sided
    # inequality holds for no b (by a relative 1e-5: g^2/6 at 0.5 deg)
    assert c["b23"]["value"] == pytest.approx(c4, rel=1e-6)
    lo, hi = c["b23"]["signed_interval"]
    assert lo == pytest.approx(-c4, rel=1e-4) and hi == pytest.approx(-c4, rel=1e-6)
    assert lo > hi and c["b23"]["signed_feasible"] is False
    assert c["b24"]["value"] <= reg.mach[1] ** 2 * c7 * (1 + 1e-12)
    assert c["b24"]["value"] >= (0.97 * reg.mach[1]) ** 2 * c7
    b30_max = np.max(np.abs(c4 / machs - c7 * machs))
    assert b30_max * 0.99 <= c["b30"]["value"] <= b30_max * (1 + 1e-9)
    # mean value theorem: |c(a) - c(a_r)| <= max |dc/da| |a - a_r| over the hull of alpha, a_r
    s = consts[(DEFAULT_GAINS, "exact")]["sample"]
    a_lo = min(reg.alpha_rad[0], s["alpha_ref_rad"]["min"])
    a_hi = max(reg.alpha_rad[1], s["alpha_ref_rad"]["max"])
    alphas = np.linspace(a_lo, a_hi, 801)
    for k, idx in ((1, 0), (4, 5)):
        slope = 0.0
        for m in machs:
            v = np.array([compact_coefficients(cdm, m, h, a, eta)[idx] for a in alphas])
            slope = max(slope, float(np.max(np.abs(np.diff(v) / np.diff(alphas)))))
        assert c[f"b{k}"]["value"] <= slope * 1.01
        assert c[f"b{k}"]["value"] >= 0.5 * slope  # the sample reaches near the worst slope


def test_b7_term_is_proportional_to_the_pitch_rate_error(cdm):
    """4.110: -c6 (de - de_psi) = c6 K4 (Q - Q_r) / c10 exactly, also at alpha = alpha_r."""
    loop = L.ClosedLoop(DEFAULT_GAINS, "exact", cdm)
    k4 = loop.gains.k4
    for mach, mr, a, q in ((9.0, 9.0, 2.0 * DEG, 0.5 * DEG), (10.2, 10.0, 1.0 * DEG, -1.0 * DEG)):
        s = loop.evaluate((mach, 0.0, a, q), mr)
        # move alpha onto alpha_r (fixed point): the alpha error vanishes, the term does not
        for _ in range(30):
            a = s.alpha_ref
            s = loop.evaluate((mach, 0.0, a, q), mr)
        assert abs(a - s.alpha_ref) < 1e-12
        c = compact_coefficients(cdm, mach, loop.altitude_m, a, loop.eta)
        term = -c[6] * (s.elevator - s.delta_e_psi)
        assert term == pytest.approx(c[6] * k4 * (q - s.q_ref) / c[10], rel=1e-9)
        assert abs(term) > 0.0


def test_bound_matrix_is_the_literal_transcription():
    """With every b = 0 the entries reduce by hand: D = -K1 and
    (1,3) = K1^2 (-8 K2)/(32 K1^2) + 8 K2 (-K1)/(32 K1^2) = -K2/4 - K2/(4 K1),
    (2,3) = -(4 K1 K2)/(8 (-K1)) = K2/2, (3,3) = -K3, (3,4) = 1/2 - K3^2/2, (4,4) = -K4 - K3."""
    k1, k2, k3, k4 = 2.0, 3.0, 5.0, 7.0
    m = L.bound_matrix((k1, k2, k3, k4), {k: 0.0 for k in range(1, 31)})
    expect = np.zeros((4, 4))
    expect[0, 0], expect[1, 1], expect[2, 2], expect[3, 3] = -k1, -k2, -k3, -k4 - k3
    expect[0, 2] = expect[2, 0] = -k2 / 4 - k2 / (4 * k1)
    expect[1, 2] = expect[2, 1] = k2 / 2
    expect[2, 3] = expect[3, 2] = 0.5 - k3**2 / 2
    assert m == pytest.approx(expect, abs=1e-14)
    # 4.176: the M-alpha coupling (b1 + b2 + b3)/2 of 4.95 sits at the M-gamma position
    b = {k: 0.0 for k in range(1, 31)}
    b[1] = 2.0
    m = L.bound_matrix((k1, k2, k3, k4), b)
    assert m[0, 1] == m[1, 0] == pytest.approx(1.0)
    rng = np.random.default_rng(1)
    m = L.bound_matrix((1.0, 1.0, 1.0, 4.0), {k: float(rng.uniform(0, 1)) for k in range(1, 31)})
    assert np.array_equal(m, m.T)
    with pytest.raises(ValueError, match="b lacks"):
        L.bound_matrix((1, 1, 1, 1), {1: 0.0})
    with pytest.raises(ValueError, match="non-finite"):
        L.bound_matrix((1, 1, 1, 1), {k: math.nan for k in range(1, 31)})


@pytest.mark.parametrize("gains", [DEFAULT_GAINS, TABLE_4_3])
def test_check_gains_returns_eigenvalues(cdm, consts, gains):
    r = L.check_gains(gains, consts[(gains, "thesis")], cdm=cdm)
    assert r["symmetric"] is True
    for p in ("zero", "edge"):
        q = r["policies"][p]
        mat = np.array(q["matrix"])
        assert np.array_equal(mat, mat.T)
        ev = np.linalg.eigvalsh(mat)
        assert q["eigenvalues"] == pytest.approx(list(ev), rel=1e-12, abs=1e-12)
        assert q["negative_definite"] is bool(ev[-1] < 0.0)
    assert r["eigenvalues"] == r["policies"]["zero"]["eigenvalues"]
    # the reduced Routh check: Table 4.3 unstable, the defaults stable (test_imc checks why)
    assert r["linear"]["stable_everywhere"] is (tuple(gains) == tuple(DEFAULT_GAINS))
    with pytest.raises(ValueError, match="policy"):
        L.check_gains(gains, consts[(gains, "thesis")], policy="max", cdm=cdm)


def test_gain_search_returns_negative_definite_sets(cdm, consts):
    c = consts[(DEFAULT_GAINS, "exact")]
    values = (0.5, 1.0, 2.0, 16.0)
    r = L.gain_search(c, values, cdm=cdm, top=5)
    assert r["n_candidates"] == len(values) ** 4
    assert 0 <= r["n_negative_definite"] <= r["n_candidates"]
    b = L.matrix_constants(c, "zero")
    for f in r["found"]:
        ev = np.linalg.eigvalsh(L.bound_matrix(f["gains"], b))
        assert ev[-1] == pytest.approx(f["max_eigenvalue"])
        assert f["max_eigenvalue"] < 0.0
    if r["n_negative_definite"]:
        lc = r["local_check"]
        assert lc["n_checked"] == r["n_negative_definite"]
        assert 0 <= lc["n_local_vdot_indefinite"] <= lc["n_checked"]


def test_local_vdot_form_matches_the_sampled_vdot(cdm):
    """V_dot(x* + T^-1 eps d) / eps^2 -> the largest eigenvalue of sym(A_e) along its vector d."""
    lv = L.local_vdot_matrix(DEFAULT_GAINS, "exact", 9.5, cdm=cdm)
    assert lv["equilibrium_residual"] < 1e-8
    assert np.max(np.abs(lv["equilibrium_errors"])) < 1e-9  # the exact law: e* = 0
    loop = L.ClosedLoop(DEFAULT_GAINS, "exact", cdm)
    xs, t, d = (np.array(lv[k]) for k in ("equilibrium", "T", "worst_direction"))
    lam = lv["symmetric_part_eigenvalues"][-1]
    eps = 1e-5
    r = loop.vdot(xs + np.linalg.solve(t, eps * d), 9.5)
    assert r["V_dot"] / eps**2 == pytest.approx(lam, rel=0.02)


def test_sampled_vdot_is_dv_dt_along_a_solution(cdm):
    loop = L.ClosedLoop(DEFAULT_GAINS, "exact", cdm)
    a0, q0 = 2.0 * DEG, 0.0
    x0 = np.array([9.5 + 2e-4, 0.02 * DEG, a0, q0])
    sol = solve_ivp(loop.rhs, (0.0, 4.0), x0, args=(9.5,), method="DOP853", rtol=1e-10,
                    atol=1e-13, dense_output=True)
    for t in (0.5, 1.5, 3.0):
        h = 1e-3
        vp = 0.5 * np.sum(loop.errors(sol.sol(t + h), 9.5) ** 2)
        vm = 0.5 * np.sum(loop.errors(sol.sol(t - h), 9.5) ** 2)
        vd = loop.vdot(sol.sol(t), 9.5)["V_dot"]
        assert (vp - vm) / (2 * h) == pytest.approx(vd, rel=1e-3, abs=1e-12)


def test_v_decreases_near_the_manifold_where_the_local_form_is_negative_definite(cdm):
    """The local search finds gains making sym(A_e) negative definite; V then decreases
    monotonically along every near-manifold trajectory."""
    s = L.local_gain_search((0.25, 1.0, 2.0, 16.0), "exact", cdm=cdm)
    assert s["n_negative_definite"] > 0 and s["best"] is not None
    assert s["n_negative_definite"] <= s["n_linearly_stable"]
    g = s["best"]["gains"]
    r = L.vdot_trajectories(g, "exact", cdm=cdm, n_region=0, t_end_s=15.0, n_out=151)
    near = r["near_manifold"]
    assert len(near) == len(L.NEAR_MANIFOLD_OFFSETS) * 3
    for x in near:
        assert x["completed"] and not x["left_region"]
        assert x["V_monotone_decreasing"] and x["fraction_V_dot_positive"] == 0.0
        assert x["V_end"] < 1e-3 * x["V0"]


def test_default_gains_v_decays_but_not_monotonically(cdm):
    """Default gains: linearly stable, but sym(A_e) has a positive eigenvalue, so V_dot > 0
    somewhere along every near-manifold trajectory while V still decays."""
    lv = L.local_vdot_matrix(DEFAULT_GAINS, "exact", 9.5, cdm=cdm)
    assert lv["linearly_stable"] and lv["symmetric_part_eigenvalues"][-1] > 0.0
    r = L.vdot_trajectories(DEFAULT_GAINS, "exact", cdm=cdm, n_region=0, mach_refs=(9.5,),
                            t_end_s=20.0, n_out=201)
    for x in r["near_manifold"]:
        assert x["completed"]
        assert x["V_end"] < 1e-3 * x["V0"]
        assert x["fraction_V_dot_positive"] > 0.0 and not x["V_monotone_decreasing"]


def test_thesis_variant_v_tends_to_its_offset_equilibrium(cdm):
    """The fitted law's equilibrium has M != M_r, so V tends to 1/2 |e*|^2 > 0, not to 0."""
    lv = L.local_vdot_matrix(DEFAULT_GAINS, "thesis", 9.5, cdm=cdm)
    e_star = np.array(lv["equilibrium_errors"])
    v_star = 0.5 * float(e_star @ e_star)
    assert abs(e_star[0]) > 1e-5
    r = L.vdot_trajectories(DEFAULT_GAINS, "thesis", cdm=cdm, n_region=0, mach_refs=(9.5,),
                            t_end_s=30.0, n_out=61)
    for x in r["near_manifold"]:
        assert x["V_end"] == pytest.approx(v_star, rel=0.02)


def test_table_4_3_v_grows_near_the_manifold(cdm):
    lv = L.local_vdot_matrix(TABLE_4_3, "exact", 9.5, cdm=cdm)
    assert not lv["linearly_stable"]
    r = L.vdot_trajectories(TABLE_4_3, "exact", cdm=cdm, n_region=0, mach_refs=(9.5,),
                            t_end_s=10.0, n_out=101)
    for x in r["near_manifold"]:
        assert x["V_max"] > 100.0 * x["V0"] and x["fraction_V_dot_positive"] > 0.0


def test_vdot_grid_against_the_bound(cdm, consts):
    c = consts[(DEFAULT_GAINS, "thesis")]
    r = L.vdot_grid(DEFAULT_GAINS, "thesis", cdm=cdm, n_per_axis=3, constants=c)
    assert r["n"] == 3**5
    for k in ("fraction_positive", "fraction_positive_deg", "bound_violated_fraction",
              "fraction_phi_saturated"):
        assert 0.0 <= r[k] <= 1.0
    assert r["min_V_dot"] <= r["max_V_dot"]
    assert (r["max_V_dot"] > 0.0) is (r["fraction_positive"] > 0.0)
    # a negative definite bound matrix bounds V_dot by a negative number: every V_dot > 0 point
    # violates it
    if L.check_gains(DEFAULT_GAINS, c, cdm=cdm, linear=False)["negative_definite"]:
        assert r["bound_violated_fraction"] >= r["fraction_positive"]


@pytest.mark.parametrize("variant", ["thesis", "exact"])
def test_algebra_checks(cdm, variant):
    a = L.algebra_checks(DEFAULT_GAINS, variant, cdm=cdm, n_samples=400)
    mi = a["manifold_identities"]
    # by construction of Q_r and delta_e (ideal actuators): alpha and Q identities everywhere
    assert mi["alpha_dot_rho_plus_K3_ea"]["max_abs"] < 1e-12
    assert mi["Q_dot_plus_K4_eQ"]["max_abs"] < 1e-12
    # the M identity fails wherever phi saturates (most of D: |M - M_r| up to 1.61)
    assert mi["fraction_phi_saturated"] > 0.5
    assert mi["M_dot_rho_plus_K1_eM"]["max_abs"] > 0.1
    un = mi["M_dot_rho_plus_K1_eM"]["max_abs_unsaturated"]
    if un is not None:
        if variant == "exact":
            assert un < 1e-10
        else:
            assert un > 1e-5  # the fits' error (thesis Eq. 4.53-4.55, 4.62)
    v = a["eq_4_124_minus_8K2"]
    assert 0.0 < v["fraction_violated"] < 1.0 and v["max_violation"] > 0.0
    assert a["alpha_ref_denominator"]["at_mach_equals_ref"]["min"] > 0.0
    assert a["partials"]["thesis_4_156_d_q_ref_d_alpha"] == -DEFAULT_GAINS.k3


def test_lyapunov_report_is_complete_and_json(cdm):
    rep = L.lyapunov_report(DEFAULT_GAINS, "thesis", cdm=cdm, n_samples=300, grid_points=2,
                            trajectories=False, search=False)
    for k in ("region", "constants", "bound_matrix", "bound_matrix_other", "algebra", "local_vdot",
              "vdot_grid", "linear"):
        assert k in rep
    assert rep["bound_matrix_other"]["gains"] == list(TABLE_4_3)
    assert set(rep["local_vdot"]) == {"8.89", "9.5", "10.5"}
    assert rep["linear"]["stable_everywhere"] is True
    json.dumps(rep)
