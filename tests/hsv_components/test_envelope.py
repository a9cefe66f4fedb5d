"""The trimmable envelope (hsv_components/operating_points/envelope/): the map, the refined limits, the shipped
table and its cheap lookup, the reasons a condition does not trim, and linearization on the
envelope's boundary.  Real truth model throughout."""
from __future__ import annotations

import json
import math
import timeit

import numpy as np
import pytest

from hsv_components.operating_points.envelope import (GRID_ALTITUDES_FT, GRID_MACHS, PHI_MARGINS,
                                                      CeilingTable, EnvelopeMap, binding_limit,
                                                      ceiling_altitude_m, ceiling_table,
                                                      envelope_path, explain_untrimmable,
                                                      highest_trimmable_altitude_m, load_envelope,
                                                      mach_limits, parameters_digest, trim_envelope)
from hsv_components.errors import EnvelopeError, InputLimitError, TrimError
from hsv_components.linear import jacobians
from hsv_components.operating_points.linearize import TYPICAL_MAGNITUDES, linearize
from hsv_components.physics.params import default_parameters
from hsv_components.operating_points.trim import trim
from hsv_components.physics.truth_model import TruthModel
from hsv_components.units import DEG, FT

#: thesis Table 4.2 (and 3.1): M 8.89, 104,007 ft, level flight
TABLE_4_2 = (8.89, 104_007.0 * FT)
#: the shipped table agrees with a fresh computation to this [m] (the refinement brackets the
#: boundary to 0.05 m, i.e. phi to about 1e-5; the file keeps 10 significant digits)
SHIPPED_TOLERANCE_M = 0.5


@pytest.fixture(scope="module")
def small_map() -> EnvelopeMap:
    """A small map with the Table 4.2 point on its grid (M 8.89 is not on the 0.25 grid)."""
    return trim_envelope(machs=(8.89, 9.5), altitudes_ft=(85_000.0, 104_007.0, 112_500.0, 120_000.0))


@pytest.fixture(scope="module")
def shipped() -> EnvelopeMap:
    return load_envelope()


def test_table_4_2_point_trims_in_the_map(small_map):
    pt = small_map.point(*TABLE_4_2)
    assert pt.trimmed and pt.binding_limit is None
    assert pt.alpha_rad / DEG == pytest.approx(2.02, abs=0.01)
    assert pt.elevator_rad / DEG == pytest.approx(10.66, abs=0.01)
    assert pt.fuel_air_ratio == pytest.approx(0.748, abs=0.001)
    assert 0.0 < pt.choking_margin < 1.0
    # full throttle does not choke there (calibration target, docs/truth_model.md)
    assert pt.full_throttle_choking_margin > 0.0 and pt.choking_fuel_air_ratio is None


def test_no_trim_at_120000_ft_phi_binds(small_map):
    for mach in small_map.machs:
        pt = small_map.point(mach, 120_000.0 * FT)
        assert not pt.trimmed and pt.alpha_rad is None and pt.choking_margin is None
        assert pt.binding_limit == "fuel_air_ratio > 1.1"
        assert small_map.limits_at(mach).limit_above == "fuel_air_ratio > 1.1"


def test_ceiling_at_8_89_between_table_4_2_and_the_highest_trim(small_map, shipped):
    lim = small_map.limits_at(8.89)
    top = lim.max_trim_altitude_m
    for c in lim.ceilings[1:]:
        assert TABLE_4_2[1] < c.altitude_m < top
        assert c.fuel_air_ratio == pytest.approx(1.1 - c.phi_margin, abs=2e-5)  # phi binds at M 8.89
        assert c.limit_above == "phi margin"
    # the cheap table (interpolated between M 8.75 and 9) and a fresh computation agree
    fresh = ceiling_altitude_m(8.89, 0.1)
    assert fresh == pytest.approx(lim.ceiling(0.1).altitude_m, abs=SHIPPED_TOLERANCE_M)
    assert TABLE_4_2[1] < ceiling_table(0.1).altitude_m(8.89) < top
    assert ceiling_table(0.1).altitude_m(8.89) == pytest.approx(fresh, abs=30.0)


def test_refined_highest_trim_is_the_boundary(shipped):
    """At each Mach: the trim exists at the stored highest altitude (phi on 1.1 where phi
    binds) and not 1 m above it, with the stored limit."""
    model = TruthModel()
    for lim in shipped.limits:
        h = lim.max_trim_altitude_m
        tr = trim(model, mach=lim.mach, altitude_m=h)
        if lim.limit_above == "fuel_air_ratio > 1.1":
            assert tr.fuel_air_ratio == pytest.approx(1.1, abs=2e-5)
        else:
            assert lim.limit_above == "thermal choking"
            assert 1.0 - tr.loads.choking_ratio < 1e-4
        with pytest.raises(TrimError) as info:
            trim(model, mach=lim.mach, altitude_m=h + 1.0, guess=tr)
        assert binding_limit(info.value) == lim.limit_above


def test_shipped_table_matches_a_fresh_computation(shipped):
    assert shipped.parameters_sha256 == parameters_digest(default_parameters())
    assert shipped.machs == GRID_MACHS
    assert shipped.altitudes_ft == pytest.approx(GRID_ALTITUDES_FT)
    assert shipped.phi_margins == PHI_MARGINS
    for mach in (8.0, 9.0, 12.0):
        fresh, stored = mach_limits(mach), shipped.limits_at(mach)
        assert fresh.limit_above == stored.limit_above
        assert fresh.max_trim_altitude_m == pytest.approx(stored.max_trim_altitude_m, abs=SHIPPED_TOLERANCE_M)
        assert fresh.floor_altitude_m == pytest.approx(stored.floor_altitude_m, abs=SHIPPED_TOLERANCE_M)
        for a, b in zip(fresh.ceilings, stored.ceilings, strict=True):
            assert (a.phi_margin, a.limit_above) == (b.phi_margin, b.limit_above)
            assert a.altitude_m == pytest.approx(b.altitude_m, abs=SHIPPED_TOLERANCE_M)
            assert a.fuel_air_ratio == pytest.approx(b.fuel_air_ratio, abs=1e-5)


def test_measured_facts_of_the_calibrated_model(shipped):
    """Nothing trims above about 112,500 ft; phi binds from M 8.5 up, thermal choking below
    (full throttle chokes there, docs/truth_model.md); the floor is the envelope's 85,000 ft."""
    tops = [lim.max_trim_altitude_m / FT for lim in shipped.limits]
    assert 110_000.0 < min(tops) and max(tops) < 113_000.0
    for i, lim in enumerate(shipped.limits):
        assert lim.floor_altitude_m == pytest.approx(85_000.0 * FT) and lim.limit_below is None
        assert lim.limit_above == ("thermal choking" if lim.mach < 8.5 else "fuel_air_ratio > 1.1")
        chokes = [pt.choking_fuel_air_ratio is not None for pt in shipped.points[i] if pt.trimmed]
        assert all(chokes) if lim.mach < 8.5 else not any(chokes)
        for pt in shipped.points[i]:
            if pt.altitude_m >= 115_000.0 * FT:
                assert not pt.trimmed and pt.binding_limit is not None


def test_monotonic_properties(shipped):
    """What the physics implies and the map must show:

    * along a Mach, the trimmed altitudes are one interval from the floor (no islands), and alpha
      and phi grow with altitude (less dynamic pressure at the same Mach: more alpha for the
      lift, more drag for the air the inlet captures);
    * along an altitude, alpha falls with Mach (more dynamic pressure);
    * the ceilings fall as the thrust reserve grows (each is the top of a smaller set) and lie
      below the highest trim; along them phi = phi_available - margin where the margin binds.
    """
    for i, lim in enumerate(shipped.limits):
        row = shipped.points[i]
        flags = [pt.trimmed for pt in row]
        k = flags.index(False)
        assert all(flags[:k]) and not any(flags[k:])
        assert row[k - 1].altitude_m <= lim.max_trim_altitude_m < row[k].altitude_m
        phi = [pt.fuel_air_ratio for pt in row[:k]]
        alpha = [pt.alpha_rad for pt in row[:k]]
        assert np.all(np.diff(phi) > 0.0) and np.all(np.diff(alpha) > 0.0)
        assert all(pt.choking_margin > 0.0 for pt in row[:k])
        hs = [c.altitude_m for c in lim.ceilings]
        assert [c.phi_margin for c in lim.ceilings] == list(PHI_MARGINS)
        assert hs[0] == lim.max_trim_altitude_m and np.all(np.diff(hs) < 0.0)
        for c in lim.ceilings[1:]:
            assert c.limit_above == "phi margin"
            assert c.fuel_air_ratio == pytest.approx(c.phi_available - c.phi_margin, abs=2e-5)
    for j in range(len(shipped.altitudes_m)):
        alpha = [row[j].alpha_rad for row in shipped.points if row[j].trimmed]
        assert np.all(np.diff(alpha) < 0.0)


def test_floor_and_other_limits_with_tighter_input_limits():
    """A floor where phi would drop below a raised lower limit, and an elevator limit that ends
    the trims (and every ceiling) before phi does."""
    p = default_parameters().replace(fuel_air_ratio_range=(0.45, 1.1))
    emap = trim_envelope(machs=(8.89,), altitudes_ft=(85_000.0, 95_000.0, 105_000.0, 115_000.0), params=p)
    lim = emap.limits_at(8.89)
    assert lim.limit_below == "fuel_air_ratio < 0.45"
    assert emap.point(8.89, 85_000.0 * FT).binding_limit == "fuel_air_ratio < 0.45"
    assert 85_000.0 * FT < lim.floor_altitude_m < 95_000.0 * FT
    assert trim(TruthModel(p), mach=8.89, altitude_m=lim.floor_altitude_m).fuel_air_ratio == pytest.approx(0.45, abs=1e-6)
    p = default_parameters().replace(elevator_range_rad=(-15.0 * DEG, 11.0 * DEG))
    emap = trim_envelope(machs=(8.89,), altitudes_ft=(85_000.0, 95_000.0, 105_000.0, 115_000.0), params=p)
    lim = emap.limits_at(8.89)
    assert lim.limit_above == "elevator > 11 deg"
    assert TABLE_4_2[1] < lim.max_trim_altitude_m < 110_000.0 * FT
    for c in lim.ceilings:  # phi stays below 0.9 up to there: the elevator ends every ceiling
        assert c.altitude_m == lim.max_trim_altitude_m and c.limit_above == "elevator > 11 deg"
        assert c.elevator_rad == pytest.approx(11.0 * DEG, abs=1e-6)


def test_binding_limit_from_the_solver_result():
    model = TruthModel()
    with pytest.raises(TrimError) as info:
        trim(model, mach=8.89, altitude_m=120_000.0 * FT)
    assert info.value.bounds[0][:2] == ("fuel_air_ratio", "upper")
    assert binding_limit(info.value) == "fuel_air_ratio > 1.1"
    with pytest.raises(TrimError) as info:
        trim(model, mach=8.0, altitude_m=120_000.0 * FT)
    assert info.value.bounds == [] and info.value.model_error.quantity == "total_temperature_ratio_to_choking"
    assert binding_limit(info.value) == "thermal choking"
    assert binding_limit(EnvelopeError("mach", 13.0, 8.0, 12.0)) == "mach out of range"


def test_explain_untrimmable():
    h_top = highest_trimmable_altitude_m(8.89)
    msg = explain_untrimmable(8.89, 120_000.0 * FT)
    assert "\n" not in msg
    assert "120,000 ft" in msg and "fuel_air_ratio > 1.1" in msg
    assert f"{h_top / FT:,.0f} ft ({h_top:,.1f} m)" in msg
    assert explain_untrimmable(*TABLE_4_2) is None
    assert "thermal choking" in explain_untrimmable(8.0, 115_000.0 * FT)
    assert "outside" in explain_untrimmable(13.0, TABLE_4_2[1])
    # the exact highest trim at M 8.89 sits between the table's neighbours' values
    t = ceiling_table(0.0)
    assert abs(h_top - t.altitude_m(8.89)) < 30.0


def test_ceiling_table_is_continuous_exact_at_the_nodes_and_interpolates_margins(shipped):
    for margin in PHI_MARGINS:
        t = ceiling_table(margin)
        for lim in shipped.limits:
            assert t.altitude_m(lim.mach) == pytest.approx(lim.ceiling(margin).altitude_m, abs=1e-9)
        for m in shipped.machs[1:-1]:  # continuity at every node
            assert abs(t.altitude_m(m - 1e-9) - t.altitude_m(m + 1e-9)) < 1e-3
        dense = np.linspace(8.0, 12.0, 4001)
        h = np.array([t(m) for m in dense])
        assert np.max(np.abs(np.diff(h))) < 5.0  # 0.001 apart in Mach: no jump
    lo, mid, hi = ceiling_table(0.1), ceiling_table(0.125), ceiling_table(0.15)
    for m in (8.0, 8.89, 10.3, 12.0):
        assert mid(m) == pytest.approx(0.5 * (lo(m) + hi(m)), abs=1e-6)
    assert ceiling_table(0.0).altitude_m(10.0) == pytest.approx(shipped.limits_at(10.0).max_trim_altitude_m)
    assert shipped.max_trim_altitude_m(10.0) == pytest.approx(shipped.limits_at(10.0).max_trim_altitude_m)
    with pytest.raises(ValueError, match="phi_margin=0.25"):
        ceiling_table(0.25)
    with pytest.raises(EnvelopeError, match=r"mach=12\.5 is outside the allowed range \[8, 12\]"):
        lo.altitude_m(12.5)
    with pytest.raises(EnvelopeError):
        lo.altitude_m(math.nan)
    with pytest.raises(ValueError, match="strictly increasing"):
        CeilingTable([8.0, 8.0], [1.0, 2.0])


def test_ceiling_table_is_cheap():
    t = ceiling_table(0.1)
    f = t.altitude_m
    n = 20000
    best = min(timeit.repeat(lambda: f(9.37), number=n, repeat=5)) / n
    assert best < 2e-6  # about 0.2 us measured; a controller step can afford it


def test_shipped_file_is_strict_json_and_round_trips(shipped):
    text = envelope_path().read_text()

    def refuse(name):
        raise AssertionError(f"non-standard JSON constant {name} in envelope.json")

    data = json.loads(text, parse_constant=refuse)
    assert data["grid"]["fuel_air_ratio"][0][-1] is None  # untrimmed at M 8, 135,000 ft
    assert data["per_mach"][0]["limit_above"] == "thermal choking"
    again = EnvelopeMap.from_dict(json.loads(shipped.to_json(), parse_constant=refuse))
    assert again.limits == shipped.limits and again.points == shipped.points


def test_grid_arguments_are_checked():
    with pytest.raises(ValueError, match=r"mach=13 is outside the flight envelope"):
        trim_envelope(machs=(8.0, 13.0), altitudes_ft=(85_000.0, 90_000.0))
    with pytest.raises(ValueError, match=r"altitude_ft=80000 is outside"):
        trim_envelope(machs=(8.0, 9.0), altitudes_ft=(80_000.0, 90_000.0))
    with pytest.raises(ValueError, match="strictly increasing"):
        trim_envelope(machs=(9.0, 8.0), altitudes_ft=(85_000.0, 90_000.0))
    with pytest.raises(EnvelopeError):
        mach_limits(7.5)


# ---------------------------------------------------------------------------------------
# linearization on the boundary of the envelope
def _f(model):
    return lambda t, x, u, p: model.derivatives(t, x, u)


def test_linearize_at_the_highest_trim_uses_an_inward_step():
    """At the highest trimmable altitude at M 8.89 phi is on its 1.1 limit: a central step in phi
    leaves the input limits (the model raises); linearize steps phi backward and agrees with
    the central differences of the same model without the input check, and with a central
    linearization 30 m lower, inside the envelope."""
    model = TruthModel()
    h = highest_trimmable_altitude_m(8.89)
    tr = trim(model, mach=8.89, altitude_m=h)
    assert tr.fuel_air_ratio == pytest.approx(1.1, abs=1e-8)
    with pytest.raises(InputLimitError, match="fuel_air_ratio"):
        jacobians(_f(model), tr.state, tr.input, abs_step=TYPICAL_MAGNITUDES)
    lin = linearize(model, tr)
    assert lin.one_sided == {"fuel_air_ratio": "backward"}
    assert lin.to_dict()["one_sided_differences"] == {"fuel_air_ratio": "backward"}
    a_c, b_c = jacobians(_f(TruthModel(check_inputs=False)), tr.state, tr.input, abs_step=TYPICAL_MAGNITUDES)
    np.testing.assert_array_equal(lin.A, a_c)  # the state columns are central in both
    np.testing.assert_allclose(lin.B, b_c, rtol=1e-6, atol=1e-9 * np.max(np.abs(b_c)))
    inner = linearize(model, trim(model, mach=8.89, altitude_m=h - 30.0, guess=tr))
    assert inner.one_sided == {}
    np.testing.assert_allclose(lin.B, inner.B, rtol=1e-2, atol=1e-3 * np.max(np.abs(inner.B)))
    np.testing.assert_allclose(lin.rigid_poles, inner.rigid_poles, rtol=1e-2)


def test_linearize_on_the_choking_and_mach_limits():
    """At M 8, the highest trim is on the thermal-choking limit and on the Mach limit of Table
    2.2: V steps forward, the components that would choke the combustor step inward."""
    model = TruthModel()
    lim = load_envelope().limits_at(8.0)
    tr = trim(model, mach=8.0, altitude_m=lim.max_trim_altitude_m)
    with pytest.raises(EnvelopeError, match="mach"):
        jacobians(_f(model), tr.state, tr.input, abs_step=TYPICAL_MAGNITUDES)
    lin = linearize(model, tr)
    assert lin.one_sided["velocity_m_s"] == "forward"
    assert lin.one_sided["fuel_air_ratio"] == "backward"
    assert np.all(np.isfinite(lin.A)) and np.all(np.isfinite(lin.B))
    inner = linearize(model, trim(model, mach=8.001, altitude_m=lim.max_trim_altitude_m - 20.0))
    assert inner.one_sided == {}
    # the short-period pair and the phugoid within 1 %.  Not the slow altitude pole (about
    # -0.002 1/s, 5 % apart): on the choking limit the combustor exit Mach number goes as the
    # square root of the choking margin (Rayleigh flow), so the derivatives of the thrust have a
    # square-root singularity there and any finite difference is an average over the step
    keep = [0, 1, 2, 4]
    np.testing.assert_allclose(lin.rigid_poles[keep], inner.rigid_poles[keep], rtol=0.01)
