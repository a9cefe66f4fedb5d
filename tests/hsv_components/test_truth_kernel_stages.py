"""The truth-model kernel in named stages (issue 13, part 4): each stage against the values the
pre-split kernel computed (its local variables, recorded), the whole kernel and the integrators
bit for bit against the recorded results, and the constant and result layouts generated from
their field names.  Recorded data: ``kernel_golden.py``, ``data/truth_kernel_golden.json``."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hsv_components.physics import truth_model as tm
from hsv_components.physics.truth_model import layout as tm_layout
from hsv_components.jit import JIT_ENABLED
from hsv_components.kernel_layout import FieldLayout

from kernel_golden import GOLDEN_PATH, LOAD_NAMES, VARIANTS, loads_as_list, model_for, unhex

GOLDEN = json.loads(GOLDEN_PATH.read_text())
KINDS = ["python"] + (["compiled"] if JIT_ENABLED else [])


@pytest.fixture(scope="module")
def models():
    return {(v, kind): model_for(v, jit=(kind == "compiled")) for v in VARIANTS for kind in KINDS}


def _stages(kind):
    """name -> the stage function, plain Python or compiled."""
    if kind == "python":
        return {f.__name__: f for f in tm.STAGES}
    k = tm.compiled_kernels()
    return {f.__name__: k[f.__name__] for f in tm.STAGES}


def _constants(model, kind):
    return (model._c, model._cum) if kind == "python" else (model._c_arr, model._cum_arr)


# ---------------------------------------------------------------------------------------
# the layouts
# ---------------------------------------------------------------------------------------

def test_every_constant_has_its_own_slots_and_the_index_constants_are_generated():
    layout = tm.CONSTANTS
    owner = [None] * layout.size
    for name, size in layout.fields:
        off = layout.offsets[name]
        assert getattr(tm_layout, "K_" + name) == off
        for i in range(off, off + size):
            assert owner[i] is None, f"slot {i} of {name} already belongs to {owner[i]}"
            owner[i] = name
    assert None not in owner and tm.N_CONSTANTS == layout.size == 128
    assert len(set(layout.offsets.values())) == len(layout.fields)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_packing_round_trips(variant):
    model = model_for(variant, jit=False)
    record = tm.CONSTANTS.unpack(model._c)
    assert tm.CONSTANTS.pack(record) == model._c
    assert record["FLEXIBLE"] == (0.0 if variant == "rigid" else 1.0)
    assert record["CG_X_M"] == model.params.cg_x_m
    assert record["INV_MASS_M_KG"] == 1.0 / model.params.dispersed_mass_kg_m
    assert len(record["PLUME_WEIGHT_M"]) == 3 * 6


def test_packing_refuses_a_missing_unknown_wrongly_sized_or_nan_field():
    layout = FieldLayout("test vector", (("A_M", 1), ("B", 3)))
    assert layout.pack({"A_M": 1.0, "B": (2.0, 3.0, 4.0)}) == [1.0, 2.0, 3.0, 4.0]
    assert layout.indices("K_") == {"K_A_M": 0, "K_B": 1}
    with pytest.raises(ValueError, match=r"missing fields \['B'\]"):
        layout.pack({"A_M": 1.0})
    with pytest.raises(ValueError, match=r"unknown fields \['C'\]"):
        layout.pack({"A_M": 1.0, "B": (2.0, 3.0, 4.0), "C": 0.0})
    with pytest.raises(ValueError, match="field B has 2 values, expected 3"):
        layout.pack({"A_M": 1.0, "B": (2.0, 3.0)})
    with pytest.raises(ValueError, match="field A_M is NaN"):
        layout.pack({"A_M": math.nan, "B": (2.0, 3.0, 4.0)})
    with pytest.raises(ValueError, match="not a new identifier"):
        FieldLayout("bad", (("A", 1), ("A", 2)))
    with pytest.raises(ValueError, match="size 0"):
        FieldLayout("bad", (("A", 0),))


def test_the_loads_are_read_by_name():
    assert tm.KernelLoads._fields == tm.LOAD_FIELDS == LOAD_NAMES and tm.N_LOADS == 20
    r = tm.KernelLoads(*(float(i) for i in range(tm.N_LOADS)))
    ld = tm.TruthModelLoads.from_kernel(r)
    for name in tm.LOAD_FIELDS:
        if name.startswith("modal_force_"):
            assert ld.modal_force_m_s2[int(name[12]) - 1] == getattr(r, name)
        else:
            assert getattr(ld, name) == getattr(r, name)


# ---------------------------------------------------------------------------------------
# the whole kernel, bit for bit against the recorded results
# ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", KINDS)
def test_derivative_and_loads_are_bit_identical_to_the_recorded_kernel(models, kind):
    assert len(GOLDEN["cases"]) >= 60
    for case in GOLDEN["cases"]:
        model = models[(case["variant"], kind)]
        x, u = unhex(case["x"]), unhex(case["u"])
        np.testing.assert_array_equal(model.derivatives(0.0, x, u), unhex(case["derivative"]))
        assert loads_as_list(model.loads(x, u)) == list(unhex(case["loads"]))


@pytest.mark.parametrize("kind", KINDS)
def test_rk4_and_dopri54_transients_are_bit_identical_to_the_recorded_kernel(models, kind):
    for t in GOLDEN["transients"][:3] if kind == "python" else GOLDEN["transients"]:
        model = models[(t["variant"], kind)]
        x0, u = unhex(t["x0"]), unhex(t["u"])
        x = x0.copy()
        for _ in range(10):
            x = model.advance(x, u, 0.02)
        np.testing.assert_array_equal(x, unhex(t["rk4_10x20ms"]))
        xa, h_next, evals = x0.copy(), 0.0, 0
        for _ in range(20):
            xa, h_next, (_, _, ev) = model.advance_adaptive(xa, u, 0.01, rtol=1e-8, h_try_s=h_next)
            evals += ev
        np.testing.assert_array_equal(xa, unhex(t["dopri54_20x10ms"]))
        assert h_next == float.fromhex(t["dopri54_h_next"]) and evals == t["dopri54_evaluations"]


# ---------------------------------------------------------------------------------------
# each stage against the pre-split kernel's intermediate values
# ---------------------------------------------------------------------------------------

def _run_stages(model, kind, case):
    """Every stage's result at a recorded case, and the recorded locals (floats by name)."""
    st = _stages(kind)
    c, cum = _constants(model, kind)
    x, u = unhex(case["x"]), unhex(case["u"])
    v, alpha, h, de, phi = float(x[0]), float(x[1]), float(x[3]), float(u[0]), float(u[1])
    e1, e2, e3 = float(x[5]), float(x[7]), float(x[9])
    r = {"fs": st["freestream_stage"](c, v, alpha, h, de, phi),
         "geo": st["bent_geometry_stage"](c, de, e1, e2, e3)}
    r["fb"] = st["forebody_stage"](c, r["fs"], r["geo"], v, alpha)
    r["en"] = st["inlet_scramjet_stage"](c, r["fs"], r["geo"], r["fb"], phi)
    r["npl"] = st["nozzle_plume_stage"](c, r["fs"], r["geo"], r["fb"], r["en"], phi)
    r["up"] = st["upper_surfaces_stage"](c, r["fs"], r["geo"], alpha)
    r["nac"] = st["nacelle_stage"](c, r["fs"], r["geo"], r["fb"], r["npl"], alpha)
    r["el"] = st["control_surface_stage"](c, r["fs"], r["geo"], alpha)
    loc = {k: float.fromhex(val) for k, val in case["locals"].items()}
    return st, c, cum, r, loc


CASES = GOLDEN["intermediates"]


def _check(result, loc, pairs):
    for field, name in pairs:
        assert getattr(result, field) == loc[name], f"{type(result).__name__}.{field} != {name}"


@pytest.fixture(scope="module", params=KINDS)
def staged(request, models):
    kind = request.param
    return [(case, _run_stages(models[(case["variant"], kind)], kind, case)) for case in CASES]


def test_freestream_stage(staged):
    for _, (_, _, _, r, loc) in staged:
        _check(r["fs"], loc, [("temperature_K", "t_inf"), ("pressure_Pa", "p_inf"),
                              ("density_kg_m3", "rho"), ("speed_of_sound_m_s", "a_inf"),
                              ("mach", "mach"), ("dynamic_pressure_Pa", "qbar"),
                              ("sin_alpha", "sa"), ("cos_alpha", "ca")])
        assert r["fs"].mach * r["fs"].speed_of_sound_m_s == pytest.approx(loc["v"], rel=1e-15)


def test_bent_geometry_stage(staged):
    for case, (_, _, _, r, loc) in staged:
        _check(r["geo"], loc, [("w_nose_m", "w_nose"), ("w_corner_m", "w_corner"), ("w_exit_m", "w_exit"),
                               ("w_tail_m", "w_tail"), ("psi_lower_forebody_rad", "psi_lf"),
                               ("psi_upper_forebody_rad", "psi_uf"), ("psi_upper_aftbody_rad", "psi_ua"),
                               ("psi_nacelle_rad", "psi_n"), ("psi_aftbody_rad", "psi_a"),
                               ("elevator_effective_rad", "de_eff")])
        if case["variant"] == "rigid":
            assert r["geo"].w_nose_m == r["geo"].w_tail_m == r["geo"].psi_nacelle_rad == 0.0


def test_forebody_stage(staged):
    for _, (_, _, _, r, loc) in staged:
        fb = r["fb"]
        _check(fb, loc, [("bow_shock_angle_rad", "beta"), ("mach", "m_b"), ("pressure_Pa", "p_b"),
                         ("temperature_K", "t_b"), ("velocity_m_s", "u_b"), ("gauge_pressure_Pa", "pbg"),
                         ("cowl_lip_x_m", "x_lip"), ("capture_height_m", "capture"),
                         ("mass_flow_kg_s_m", "mdot"), ("sin_psi", "slf"), ("cos_psi", "clf"),
                         ("panel_force_N_m", "flf")])
        assert fb.fx_N_m == -loc["flf"] * loc["slf"] and fb.fz_N_m == loc["flf"] * loc["clf"]
        # the cowl lip sits on the bow shock
        assert fb.cowl_lip_x_m * math.tan(loc["sigma"]) == pytest.approx(loc["dz_lip"], rel=1e-14)


def test_inlet_scramjet_stage(staged):
    for _, (_, _, _, r, loc) in staged:
        _check(r["en"], loc, [("exit_mach", "me"), ("exit_pressure_Pa", "pe"), ("exit_velocity_m_s", "ue"),
                              ("exit_area_m2_m", "area_e"), ("inlet_area_m2_m", "area_b"),
                              ("choking_ratio", "choke"), ("combustor_mach", "m3"),
                              ("inlet_force_N_m", "f_in"), ("fx_inlet_N_m", "fx_in"),
                              ("fz_inlet_N_m", "fz_in")])
        assert 0.0 < r["en"].choking_ratio < 1.0


def test_nozzle_plume_stage(staged):
    for _, (_, _, _, r, loc) in staged:
        npl = r["npl"]
        _check(npl, loc, [("exit_force_N_m", "f_out"), ("fx_exit_N_m", "fx_out"), ("fz_exit_N_m", "fz_out"),
                          ("sin_psi_nacelle", "sn"), ("cos_psi_nacelle", "cn"), ("plume_force_N_m", "f_pl"),
                          ("sin_psi_aftbody", "spa"), ("cos_psi_aftbody", "cpa"), ("fx_plume_N_m", "fx_pl"),
                          ("fz_plume_N_m", "fz_pl")])
        m_prop = r["en"].moment_inlet_N_m_m
        m_prop += npl.moment_exit_N_m_m
        m_prop += npl.moment_plume_N_m_m
        assert m_prop == loc["m_prop"]
        assert r["en"].fx_inlet_N_m + npl.fx_exit_N_m + npl.fx_plume_N_m == loc["fx_prop"]
        assert npl.fx_exit_N_m < 0.0  # the exhaust pushes forward (x is aft)


def test_upper_surfaces_stage(staged):
    for _, (_, _, _, r, loc) in staged:
        _check(r["up"], loc, [("forebody_mach", "m_uf"), ("forebody_pressure_Pa", "p_uf"),
                              ("forebody_temperature_ratio", "tr_uf"), ("aftbody_mach", "m_ua"),
                              ("aftbody_pressure_Pa", "p_ua"), ("aftbody_temperature_ratio", "tr_ua"),
                              ("forebody_force_N_m", "fuf"), ("aftbody_force_N_m", "fua"),
                              ("sin_psi_forebody", "suf"), ("cos_psi_forebody", "cuf"),
                              ("sin_psi_aftbody", "sua"), ("cos_psi_aftbody", "cua")])


def test_nacelle_stage(staged):
    for _, (_, _, _, r, loc) in staged:
        _check(r["nac"], loc, [("mach", "m_n"), ("pressure_ratio", "pr_n"), ("temperature_ratio", "tr_n"),
                               ("length_m", "len_n"), ("force_N_m", "fn"), ("arm_x_m", "rx_n")])
        assert r["nac"].length_m > 0.0


def test_control_surface_stage(staged):
    for _, (_, _, _, r, loc) in staged:
        el = r["el"]
        _check(el, loc, [("lower_mach", "m_lo"), ("lower_pressure_ratio", "pr_lo"),
                         ("lower_temperature_ratio", "tr_lo"), ("upper_mach", "m_up"),
                         ("upper_pressure_ratio", "pr_up"), ("upper_temperature_ratio", "tr_up"),
                         ("normal_force_N_m", "n_el"), ("sin_deflection", "s_de"),
                         ("cos_deflection", "c_de"), ("fx_N_m", "fx_el"), ("fz_N_m", "fz_el")])
        # the face turned into the flow carries the higher pressure
        assert (el.lower_pressure_ratio > el.upper_pressure_ratio) == (loc["inc"] > 0.0)


def _aero_sums(r):
    fb, up, nac, el = r["fb"], r["up"], r["nac"], r["el"]
    m_y = r["en"].moment_inlet_N_m_m
    for term in (r["npl"].moment_exit_N_m_m, r["npl"].moment_plume_N_m_m, fb.moment_N_m_m,
                 up.moment_forebody_N_m_m, up.moment_aftbody_N_m_m, nac.moment_N_m_m, el.moment_N_m_m):
        m_y += term
    fx = fb.fx_N_m
    fz = fb.fz_N_m
    for a, b in ((up.fx_forebody_N_m, up.fz_forebody_N_m), (up.fx_aftbody_N_m, up.fz_aftbody_N_m),
                 (nac.fx_N_m, nac.fz_N_m), (el.fx_N_m, el.fz_N_m)):
        fx += a
        fz += b
    return tm.ForceSums(fx, fz, m_y)


def test_skin_friction_stage(staged):
    for case, (st, c, _, r, loc) in staged:
        sums = _aero_sums(r)
        out = st["skin_friction_stage"](c, r["fs"], r["fb"], r["up"], r["nac"], r["el"], r["npl"], sums)
        # the pre-split kernel's final aerodynamic sums (no moment dispersion in these variants)
        assert (out.fx_N_m, out.fz_N_m, out.moment_N_m_m) == (loc["fx_a"], loc["fz_a"], loc["m_y"])
        alone = st["skin_friction_stage"](c, r["fs"], r["fb"], r["up"], r["nac"], r["el"], r["npl"],
                                          tm.ForceSums(0.0, 0.0, 0.0))
        if case["variant"] == "inviscid_no_inlet_shock":
            assert tuple(out) == tuple(sums) and tuple(alone) == (0.0, 0.0, 0.0)
        else:
            assert alone.fx_N_m > 0.0  # friction drags aft


def test_bookkeeping_stage(staged):
    for _, (st, c, _, r, loc) in staged:
        aero = tm.ForceSums(loc["fx_a"], loc["fz_a"], loc["m_y"])
        bk = st["bookkeeping_stage"](c, r["fs"], aero, loc["fx_prop"], loc["fz_prop"], loc["m_prop"])
        _check(bk, loc, [("thrust_N_m", "thrust"), ("lift_N_m", "lift"), ("drag_N_m", "drag"),
                         ("pitch_moment_N_m_m", "m_y"), ("force_z_up_N_m", "z_up")])
        assert bk.force_x_forward_N_m == loc["thrust"] + loc["x_fwd"]


def test_modal_forces_stage(staged):
    for case, (st, c, cum, r, loc) in staged:
        mf = st["modal_forces_stage"](c, cum, r["fs"], r["fb"], r["en"], r["npl"], r["up"], r["nac"], r["el"])
        assert tuple(mf) == (loc["n1"], loc["n2"], loc["n3"])
        if case["variant"] == "rigid":
            assert tuple(mf) == (0.0, 0.0, 0.0)
        else:
            assert all(math.isfinite(n) and n != 0.0 for n in mf)


def test_every_stage_is_compiled_and_tested():
    tested = {name[len("test_"):] for name in globals() if name.startswith("test_") and name.endswith("_stage")}
    assert {f.__name__ for f in tm.STAGES} == tested
    if JIT_ENABLED:
        k = tm.compiled_kernels()
        assert all(hasattr(k[f.__name__], "py_func") for f in tm.STAGES)
    if JIT_ENABLED:
        assert all(k[f.__name__].targetoptions.get("inline") == "always" for f in tm.STAGES)


# ---------------------------------------------------------------------------------------
# the gas-dynamics entry points the kernel's cuts use: the same bits and errors as the full ones
# ---------------------------------------------------------------------------------------

def test_oblique_shock_flow_is_oblique_shock_without_the_wave_angle():
    from hsv_components.physics import gasdynamics as gd
    from hsv_components.errors import DetachedShockError
    variant = gd.KERNEL_VARIANTS["oblique_shock_flow"]
    for mach in (1.5, 3.0, 8.89, 12.0):
        for theta in (1e-120, 1e-6, 0.02, 0.2, 0.35):
            try:
                full = gd.oblique_shock(mach, theta)
            except DetachedShockError:
                with pytest.raises(DetachedShockError):
                    gd.oblique_shock_flow(mach, theta)
                assert all(math.isnan(v) for v in variant(mach, theta))
                continue
            assert gd.oblique_shock_flow(mach, theta) == full[1:] == variant(mach, theta)


def test_prandtl_meyer_expansion_from_angle_is_prandtl_meyer_expansion():
    from hsv_components.physics import gasdynamics as gd
    from hsv_components.errors import PrandtlMeyerRangeError
    variant = gd.KERNEL_VARIANTS["prandtl_meyer_expansion_from_angle"]
    for mach in (1.0, 1.2, 4.0, 8.89, 12.0):
        nu1 = gd.prandtl_meyer_angle_rad(mach)
        room = gd.max_prandtl_meyer_angle_rad() - nu1
        for turn in (0.0, 1e-9, 0.05, 0.5 * room, 0.999 * room):
            full = gd.prandtl_meyer_expansion(mach, turn)
            assert gd.prandtl_meyer_expansion_from_angle(mach, nu1, turn) == full
            assert variant(mach, nu1, turn) == full
        beyond = room + 0.01  # expansion to vacuum and beyond
        with pytest.raises(PrandtlMeyerRangeError):
            gd.prandtl_meyer_expansion_from_angle(mach, nu1, beyond)
        assert all(math.isnan(v) for v in variant(mach, nu1, beyond))
    assert gd.prandtl_meyer_expansion_from_angle(3.0, gd.prandtl_meyer_angle_rad(3.0, 1.3), 0.1, 1.3) \
        == gd.prandtl_meyer_expansion(3.0, 0.1, 1.3)
