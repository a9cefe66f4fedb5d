"""Dispersion multipliers of the uncertain parameters (issue 6): nominal bit-identical, each one
scales the component it names and only it, the trim follows, bad values are refused."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hsv_components.design_model.cdm import CdmCoefficients, forces, trim_cdm
from hsv_components.design_model.cdm_fit import fitted_cdm_model, load_cdm_record
from hsv_components.physics.params import (DISPERSION_MULTIPLIERS, PROVENANCE, VehicleParameters,
                                           default_parameters, nominal_parameters)
from hsv_components.state import StateIndex
from hsv_components.operating_points.trim import trim
from hsv_components.physics.truth_model import TruthModel
from hsv_components.units import DEG, FT

S = StateIndex
#: a flexible, off-trim state (bending and pitch rate non-zero) and input
X = np.array([2650.0, 2.5 * DEG, 0.01, 104_007 * FT, 2.2 * DEG, 0.05, 0.3, -0.004, 0.05, 0.001, -0.02])
U = np.array([9.0 * DEG, 0.7])
#: TruthModel(nominal_parameters()).derivatives(0, X, U) and its (T, L, D, M_y, N_1..3), recorded
#: with the pre-split kernel of commit fd4104f (which gives the values first recorded, with the
#: multipliers' introduction in 6b17ebc, bit for bit), compiled and plain Python alike, once its
#: modal quadratures were exactly rounded sums (``structure._exact_dot``: OpenBLAS's CPU-chosen
#: ``ddot`` had made N_2 and the eta_2 acceleration differ in the last bit between machines);
#: a deliberate change of the physics has to record them again
GOLDEN_DERIVATIVE = [
    "0x1.d9a09f0006e67p+1", "0x1.47519699bfc3ap-7", "0x1.c664bf9d10664p-2", "-0x1.bc027ddb0a01bp+3",
    "0x1.47ae147ae147bp-7", "0x1.3333333333333p-2", "0x1.ef0ef2ce31300p-3", "0x1.999999999999ap-5",
    "0x1.f8a04a03c77a0p-2", "-0x1.47ae147ae147bp-6", "-0x1.e0f0dd9a9c6eap+3"]
GOLDEN_LOADS = [
    "0x1.45af2b9e7ca95p+15", "0x1.d544c177cab77p+15", "0x1.ee03eeb54fbd9p+13", "0x1.4e55fa5084916p+17",
    "0x1.6e77a7c4add56p+4", "-0x1.60ec25db79f88p+3", "-0x1.9b602ceefda5dp+1"]
TABLE_4_2 = dict(mach=8.89, altitude_m=104_007 * FT)


def _loads(p: VehicleParameters, x=X, u=U) -> np.ndarray:
    ld = TruthModel(p).loads(x, u)
    return np.array([ld.thrust_N_m, ld.lift_N_m, ld.drag_N_m, ld.pitch_moment_N_m_m,
                     *ld.modal_force_m_s2])


T, L, D, M, N1, N2, N3 = range(7)


@pytest.fixture(scope="module")
def base():
    return default_parameters()


@pytest.fixture(scope="module")
def parts(base):
    """Nominal loads and their propulsive part (thrust_multiplier 2 minus 1: the loads are linear
    in it) and aerodynamic part (the rest)."""
    nom = _loads(base)
    prop = _loads(base.replace(thrust_multiplier=2.0)) - nom
    return nom, prop, nom - prop


@pytest.mark.parametrize("jit", [True, False])
def test_nominal_multipliers_leave_the_model_bit_identical(jit):
    m = TruthModel(nominal_parameters(), jit=jit)
    assert [v.hex() for v in m.derivatives(0.0, X, U)] == GOLDEN_DERIVATIVE
    ld = m.loads(X, U)
    assert [v.hex() for v in (ld.thrust_N_m, ld.lift_N_m, ld.drag_N_m, ld.pitch_moment_N_m_m,
                              *ld.modal_force_m_s2)] == GOLDEN_LOADS
    explicit = nominal_parameters().replace(**{n: 1.0 for n in DISPERSION_MULTIPLIERS})
    assert not explicit.dispersed
    assert np.array_equal(TruthModel(explicit, jit=jit).advance(X, U, 0.01), m.advance(X, U, 0.01))


def test_compiled_and_python_kernels_agree_when_dispersed(base):
    p = base.replace(**{n: 1.0 + 0.01 * (i + 1) for i, n in enumerate(DISPERSION_MULTIPLIERS)})
    fast, slow = TruthModel(p, jit=True), TruthModel(p, jit=False)
    assert np.array_equal(fast.derivatives(0.0, X, U), slow.derivatives(0.0, X, U))
    # the compiled RK4 inlines the derivative: it must run the dispersed model too (a stale
    # numba cache of rk4_advance once ran the model from before the multipliers)
    assert np.array_equal(fast.advance(X, U, 0.01), slow.advance(X, U, 0.01))


def test_multipliers_are_parameters_with_provenance():
    for name in DISPERSION_MULTIPLIERS:
        assert getattr(VehicleParameters(), name) == 1.0
        assert PROVENANCE[name].startswith("dispersion handle, nominal 1")


def test_lift_multiplier_scales_the_aerodynamic_lift_only(base, parts):
    nom, prop, aero = parts
    d = _loads(base.replace(lift_multiplier=1.1))
    assert d[L] == pytest.approx(nom[L] + 0.1 * aero[L], rel=1e-13)
    assert (d[T], d[D], d[M]) == (nom[T], nom[D], nom[M])
    np.testing.assert_allclose(d[N1:], nom[N1:] + 0.1 * aero[N1:], rtol=1e-12)  # aero modal loads
    assert prop[L] != 0.0 and abs(aero[L]) > 10.0 * abs(prop[L])  # the split is not trivial
    # with the propulsive force scaled alike, the whole lift and the modal forces scale by 1.1
    both = _loads(base.replace(lift_multiplier=1.1, thrust_multiplier=1.1))
    assert both[L] == pytest.approx(1.1 * nom[L], rel=1e-13)
    np.testing.assert_allclose(both[N1:], 1.1 * nom[N1:], rtol=1e-12)


def test_drag_and_pitch_moment_multipliers_scale_their_component_only(base, parts):
    nom, prop, aero = parts
    d = _loads(base.replace(drag_multiplier=0.8))
    assert d[D] == pytest.approx(nom[D] - 0.2 * aero[D], rel=1e-13)
    assert (d[T], d[L], d[M]) == (nom[T], nom[L], nom[M]) and np.array_equal(d[N1:], nom[N1:])
    m = _loads(base.replace(pitch_moment_multiplier=1.2))
    assert m[M] == pytest.approx(nom[M] + 0.2 * aero[M], rel=1e-12)
    assert (m[T], m[L], m[D]) == (nom[T], nom[L], nom[D]) and np.array_equal(m[N1:], nom[N1:])


def test_thrust_multiplier_scales_the_propulsive_force_and_its_moment(base, parts):
    nom, prop, aero = parts
    t = _loads(base.replace(thrust_multiplier=0.9))
    assert t[T] == pytest.approx(0.9 * nom[T], rel=1e-13)
    assert aero[T] == pytest.approx(0.0, abs=1e-9 * nom[T])  # thrust is all propulsive
    for k in (L, D, M, N1, N2, N3):
        assert t[k] == pytest.approx(nom[k] - 0.1 * prop[k], rel=1e-12, abs=1e-12 * abs(nom[k]))
    # all four force multipliers alike = every load scaled (the pressures scaled consistently)
    k = 1.07
    every = _loads(base.replace(lift_multiplier=k, drag_multiplier=k, pitch_moment_multiplier=k,
                                thrust_multiplier=k))
    np.testing.assert_allclose(every, k * nom, rtol=1e-12)


def test_force_bookkeeping_holds_when_dispersed(base):
    """The total body force still decomposes into T along the body axis and L, D in wind axes."""
    ld = TruthModel(base.replace(lift_multiplier=1.2, drag_multiplier=0.7, thrust_multiplier=1.1)).loads(X, U)
    a = X[S.ALPHA]
    along = ld.force_x_forward_N_m * math.cos(a) - ld.force_z_up_N_m * math.sin(a)
    normal = ld.force_x_forward_N_m * math.sin(a) + ld.force_z_up_N_m * math.cos(a)
    assert along == pytest.approx(ld.thrust_N_m * math.cos(a) - ld.drag_N_m, rel=1e-12)
    assert normal == pytest.approx(ld.thrust_N_m * math.sin(a) + ld.lift_N_m, rel=1e-12)


def test_combustion_efficiency_multiplier_is_the_product_on_eta_c(base):
    k = 0.9
    disp = TruthModel(base.replace(combustion_efficiency_multiplier=k))
    same = TruthModel(base.replace(combustion_efficiency=base.combustion_efficiency * k))
    assert np.array_equal(disp.derivatives(0.0, X, U), same.derivatives(0.0, X, U))
    assert disp.loads(X, U).thrust_N_m < TruthModel(base).loads(X, U).thrust_N_m


def test_derivatives_follow_the_multipliers(base, parts):
    nom, prop, aero = parts
    xd0 = TruthModel(base).derivatives(0.0, X, U)
    g, v, gamma = base.gravity_m_s2, X[S.VELOCITY], X[S.PITCH_ANGLE] - X[S.ALPHA]
    # lift: only alpha_dot and the modal accelerations change; alpha_dot by -dL/(m V)
    xd = TruthModel(base.replace(lift_multiplier=1.1)).derivatives(0.0, X, U)
    assert xd[S.ALPHA] - xd0[S.ALPHA] == pytest.approx(-0.1 * aero[L] / (base.mass_kg_m * v), rel=1e-8)
    assert (xd[S.VELOCITY], xd[S.PITCH_RATE]) == (xd0[S.VELOCITY], xd0[S.PITCH_RATE])
    # mass: the force terms scale by 1/1.05 (translation, pitch with the inertia, modes)
    km = 1.05
    xd = TruthModel(base.replace(mass_multiplier=km)).derivatives(0.0, X, U)
    assert xd[S.VELOCITY] + g * math.sin(gamma) == pytest.approx(
        (xd0[S.VELOCITY] + g * math.sin(gamma)) / km, rel=1e-12)
    assert xd[S.PITCH_RATE] == pytest.approx(xd0[S.PITCH_RATE] / km, rel=1e-12)
    omega2, tzw = np.square(base.mode_frequencies_rad_s), 2 * np.multiply(base.mode_damping_ratios,
                                                                          base.mode_frequencies_rad_s)
    for i, (e, ed) in enumerate([(S.ETA1, S.ETA1_DOT), (S.ETA2, S.ETA2_DOT), (S.ETA3, S.ETA3_DOT)]):
        elastic = -tzw[i] * X[ed] - omega2[i] * X[e]  # xd[ed] is the modal acceleration
        assert xd[ed] - elastic == pytest.approx((xd0[ed] - elastic) / km, rel=1e-9)
    # pitch inertia: only Q_dot, by 1/1.3
    xd = TruthModel(base.replace(pitch_inertia_multiplier=1.3)).derivatives(0.0, X, U)
    assert xd[S.PITCH_RATE] == pytest.approx(xd0[S.PITCH_RATE] / 1.3, rel=1e-12)
    rest = [i for i in range(len(X)) if i != S.PITCH_RATE]
    assert np.array_equal(xd[rest], xd0[rest])


def test_trim_uses_the_dispersed_model(base):
    nom = trim(TruthModel(base), **TABLE_4_2)
    drag = trim(TruthModel(base.replace(drag_multiplier=1.1)), **TABLE_4_2)
    heavy = trim(TruthModel(base.replace(mass_multiplier=1.05)), **TABLE_4_2)
    assert drag.fuel_air_ratio > nom.fuel_air_ratio + 0.05      # 0.748 -> 0.840
    assert heavy.alpha_rad > nom.alpha_rad + 0.05 * DEG          # 2.02 deg -> 2.13 deg
    # the dispersed trim is a trim of the dispersed model only
    xd = TruthModel(base.replace(drag_multiplier=1.1)).derivatives(0.0, drag.state, drag.input)
    assert abs(xd[S.VELOCITY]) < 1e-6
    assert abs(TruthModel(base).derivatives(0.0, drag.state, drag.input)[S.VELOCITY]) > 1e-2


@pytest.mark.parametrize("name", DISPERSION_MULTIPLIERS)
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf, "1.1", True])
def test_bad_multipliers_are_refused_with_the_name_and_value(name, value):
    with pytest.raises(ValueError, match=rf"VehicleParameters\.{name}=.*finite number > 0"):
        VehicleParameters(**{name: value})


def test_combustion_efficiency_product_must_stay_at_most_one(base):
    k = 1.5
    eta = base.combustion_efficiency * k
    with pytest.raises(ValueError, match=rf"combustion_efficiency_multiplier=1\.5.*= {eta!r} must lie"
                                         r" in \(0, 1\]"):
        base.replace(combustion_efficiency_multiplier=k)
    assert base.replace(combustion_efficiency_multiplier=1.0 / base.combustion_efficiency) \
        .dispersed_combustion_efficiency == pytest.approx(1.0, rel=1e-15)


# ---- the control design model (Eq. 2.21--2.24)
def test_cdm_nominal_is_the_stored_fit_bit_for_bit(base):
    stored = CdmCoefficients.from_dict(load_cdm_record()["coefficients"])
    assert fitted_cdm_model(base).coefficients == stored
    assert fitted_cdm_model(base).vehicle.pitch_inertia_kg_m2_m == base.mass_kg_m * \
        base.pitch_radius_of_gyration_m ** 2


def test_cdm_multipliers_scale_its_coefficients(base):
    nom = fitted_cdm_model(base)
    disp = fitted_cdm_model(base.replace(lift_multiplier=1.1, drag_multiplier=0.9,
                                         pitch_moment_multiplier=1.2, thrust_multiplier=0.95,
                                         mass_multiplier=1.05, pitch_inertia_multiplier=1.1))
    eta = (0.05, -0.004, 0.001)
    l0, d0, t0, m0 = forces(nom.coefficients, nom.vehicle, 50_000.0, 2.5 * DEG, 9 * DEG, 0.7, eta)
    l1, d1, t1, m1 = forces(disp.coefficients, disp.vehicle, 50_000.0, 2.5 * DEG, 9 * DEG, 0.7, eta)
    zt = nom.coefficients.z_t_m
    assert (l1 / l0, d1 / d0, t1 / t0) == pytest.approx((1.1, 0.9, 0.95), rel=1e-13)
    assert m1 - zt * t1 == pytest.approx(1.2 * (m0 - zt * t0), rel=1e-12)  # aerodynamic C_M part
    assert disp.coefficients.n_0 == nom.coefficients.n_0 and disp.coefficients.z_t_m == zt
    assert disp.vehicle.mass_kg_m == pytest.approx(1.05 * nom.vehicle.mass_kg_m, rel=1e-15)
    assert disp.vehicle.pitch_inertia_kg_m2_m == pytest.approx(
        1.05 * 1.1 * nom.vehicle.pitch_inertia_kg_m2_m, rel=1e-15)
    a = nom.atmosphere_state(TABLE_4_2["altitude_m"])[3]
    v = TABLE_4_2["mach"] * a
    tr0 = trim_cdm(nom, v, TABLE_4_2["altitude_m"], 0.0)
    tr1 = trim_cdm(fitted_cdm_model(base.replace(drag_multiplier=1.1)), v, TABLE_4_2["altitude_m"], 0.0)
    assert tr1.u[1] > tr0.u[1]


def test_cdm_refuses_a_combustion_efficiency_multiplier(base):
    with pytest.raises(ValueError, match=r"combustion_efficiency_multiplier=0\.9 is not allowed for"
                                         r" the control design model: it has no combustor"):
        fitted_cdm_model(base.replace(combustion_efficiency_multiplier=0.9))
    with pytest.raises(ValueError, match=r"lift_multiplier=0\.0 is not allowed"):
        CdmCoefficients().dispersed(lift_multiplier=0.0)
