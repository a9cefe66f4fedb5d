"""Recorded trajectories of the IMC laws (thesis and limit-aware), for the equality tests.

:func:`record` runs every case of :data:`CASES` and returns ``{case: float array}``: each row
is one controller call, every output field (flags and iteration counts as floats, exact) and
the controller's internal state after the call.  The fixture ``data/imc_trajectories.npz`` was
written by ``python tests/hsv_components/imc_trajectories.py`` from the plain-Python law of
commit fd4104f (before the compiled path existed); ``test_imc_compiled.py`` checks that the
plain-Python path still gives it bit for bit and the compiled path to 1e-13 relative.

``make`` keyword ``jit`` (None: the controllers' default) selects the path where the
controller has one; the recording ran without it.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from hsv_components.control.imc import scenario_trims# noqa: E402
from hsv_components.control.imc import ImcController# noqa: E402
from hsv_components.control.limit_aware import Measurement, build_controller# noqa: E402
from hsv_components.control.trim_offset import solve_trim_offset# noqa: E402
from hsv_components.units import DEG, FT  # noqa: E402

FIXTURE = Path(__file__).parent / "data" / "imc_trajectories.npz"

_IMC_FIELDS = ("elevator_cmd_rad", "fuel_air_ratio_cmd", "elevator_cmd_clipped_rad",
               "fuel_air_ratio_cmd_clipped", "alpha_ref_rad", "q_ref_rad_s", "delta_e_zeta_rad",
               "delta_e_psi_rad", "fuel_air_ratio_unconstrained", "phi_lower_bound", "phi_upper_bound",
               "residual_4_79", "iterations", "flags")
#: columns of an ImcController row: the output, then the warm start after the call
IMC_COLUMNS = _IMC_FIELDS + ("warm", "dz_prev", "slope", "ar_prev", "ar_f_prev")
#: columns of a LimitAwareImc row (a ``_rhs`` case: then the 8 derivatives of LimitAwareImc.rhs)
LA_COLUMNS = _IMC_FIELDS + ("mach_ref_shaped", "gamma_ref_shaped_rad", "mach_command_limited",
                            "gamma_command_limited_rad", "d_mach", "d_gamma", "d_q", "la_phi_upper_bound",
                            "ceiling_altitude_m", "limit_flags") + tuple(f"z{i}" for i in range(8)) + (
    "warm", "dz_prev", "slope", "ar_prev", "ar_f_prev")


def _imc_row(out, state) -> list[float]:
    return [float(getattr(out, n)) for n in _IMC_FIELDS] + [
        float(state["warm"]), state["delta_e_zeta_rad"], state["secant_slope"], state["alpha_ref_rad"],
        state["alpha_ref_unconstrained_rad"]]


def _la_row(out, ctl) -> list[float]:
    st = ctl.law.get_state()
    return [float(getattr(out.law, n)) for n in _IMC_FIELDS] + [
        out.mach_ref_shaped, out.gamma_ref_shaped_rad, out.mach_command_limited,
        out.gamma_command_limited_rad, *out.disturbance, out.phi_upper_bound, out.ceiling_altitude_m,
        float(out.limit_flags)] + [float(v) for v in ctl.state_vector()] + [
        float(st["warm"]), st["delta_e_zeta_rad"], st["secant_slope"], st["alpha_ref_rad"],
        st["alpha_ref_unconstrained_rad"]]


def _random_calls(rng, trims, n, wild):
    """Jumping states around the scenario trims (``wild``: far from them, singular cases)."""
    calls = []
    for k in range(n):
        t = trims[(8.89, 10.5, 9.5)[k % 3]]
        s = 3.0 if wild else 1.0
        args = (t.mach * (1 + 0.02 * s * rng.standard_normal()), 0.01 * s * rng.standard_normal(),
                t.alpha_rad + 0.02 * s * rng.standard_normal(), 0.01 * s * rng.standard_normal(),
                t.altitude_m + 500 * s * rng.standard_normal(),
                tuple(float(v) for v in np.array(t.eta_m) * (1 + 0.3 * rng.standard_normal(3))))
        dm = float(rng.choice([0.0, 0.005, -0.005, 1.0, -1.0, 3.0, -3.0] if wild else [0.0, 0.005, -0.005, 1.0, -1.0]))
        refs = (args[0] + dm, float(rng.choice([0.0, 0.002, -0.002, 0.05, -0.05] if wild else [0.0, 0.002, -0.002])))
        phi = float(np.clip(t.fuel_air_ratio + 0.2 * rng.standard_normal(), 0.1, 1.1))
        if wild and k % 7 == 0:
            phi = None
        d = tuple(float(v) for v in rng.standard_normal(3) * [1e-3, 1e-4, 0.05] * (5.0 if wild else 1.0))
        pu = None if k % 2 else float(rng.uniform(0.2, 1.3))
        calls.append((args, refs, phi, d, pu))
    return calls


def _smooth_calls(trim, mach_ref, n=300):
    out = []
    for i in range(n):
        t = 0.005 * i
        out.append(((trim.mach * (1.0 + 1e-4 * math.sin(0.7 * t)), 2e-4 * math.sin(1.3 * t),
                     trim.alpha_rad + 2e-3 * math.sin(2.1 * t), 5e-3 * math.cos(2.1 * t),
                     trim.altitude_m + 3.0 * t, tuple(trim.eta_m)), (mach_ref, 0.0),
                    min(trim.fuel_air_ratio, 1.1), (0.0, 0.0, 0.0), None))
    return out


def _imc_case(make, trims, calls, **kw):
    ctl = make(**kw)
    rows = []
    for args, refs, phi, d, pu in calls:
        out = ctl.evaluate(*args, *refs, phi, disturbance=d, phi_upper=pu)
        rows.append(_imc_row(out, ctl.get_state()))
    return np.array(rows)


def _la_case(make_la, trims, mach_ref, gamma_ref, settings, n=300, h_s=0.01, jumps=False,
             alpha_offset_rad=0.0, altitude_m=None):
    ctl = make_la(settings)
    t = trims[8.89]
    rows, rhs_rows = [], []
    rng = np.random.default_rng(11)
    for i in range(n):
        tt = h_s * i
        mach = t.mach * (1.0 + 2e-4 * math.sin(0.7 * tt)) + (0.02 * rng.standard_normal() if jumps else 0.0)
        meas = Measurement(mach, 2e-4 * math.sin(1.3 * tt) + 1e-3 * (i > 150),
                           t.alpha_rad + alpha_offset_rad + 2e-3 * math.sin(2.1 * tt), 5e-3 * math.cos(2.1 * tt),
                           (t.altitude_m if altitude_m is None else altitude_m) + 30.0 * tt
                           + (600.0 * rng.standard_normal() if jumps else 0.0),
                           tuple(t.eta_m), t.elevator_rad + 1e-3 * math.sin(tt),
                           min(t.fuel_air_ratio, 1.1) - 0.05 * math.sin(0.3 * tt))
        mr = mach_ref if i > 20 else t.mach
        if i % 50 == 49:
            out = ctl.output(meas, mr, gamma_ref)  # an output without a step
        elif i % 37 == 36:
            out = ctl.advance(meas, mr, gamma_ref, 0.0)  # a zero step
        else:
            out = ctl.advance(meas, mr, gamma_ref, h_s)
        rows.append(_la_row(out, ctl))
        if i % 10 == 5:  # the continuous form (the monolithic reference's), at the same state
            out, zdot = ctl.rhs(meas, mr, gamma_ref)
            rhs_rows.append(_la_row(out, ctl) + [float(v) for v in zdot])
    return np.array(rows), np.array(rhs_rows)


def record(jit=None) -> dict[str, np.ndarray]:
    """Every case: ``{name: rows}`` (see the module docstring)."""
    kwj = {} if jit is None else {"jit": jit}

    def make(**kw):
        return ImcController(**kw, **kwj)

    def make_la(settings):
        return build_controller(settings, **kwj)

    base = make()
    trims = scenario_trims(base.cdm)
    rng = np.random.default_rng(20261216)
    calm = _random_calls(rng, trims, 240, wild=False)
    wild = _random_calls(rng, trims, 240, wild=True)
    smooth_sat = _smooth_calls(trims[8.89], 10.5)
    smooth_uns = _smooth_calls(trims[10.5], trims[10.5].mach)
    cases: dict[str, np.ndarray] = {}
    for variant in ("thesis", "exact"):
        for sat in (True, False):
            for cap in (1.0, None):
                kw = dict(variant=variant, saturation_aware=sat, moment_cap_deg=cap)
                tag = f"imc_{variant}_sat{int(sat)}_cap{int(cap is not None)}"
                for name, calls in (("calm", calm), ("wild", wild), ("smooth_sat", smooth_sat),
                                    ("smooth_uns", smooth_uns)):
                    cases[f"{tag}_{name}"] = _imc_case(make, trims, calls, **kw)
    # the thesis law with the trim offset (the FMU's trim_offset)
    t = trims[8.89]
    law = make(variant="exact")
    ctl = solve_trim_offset(law, t.mach, 0.0, t.alpha_rad, 0.0, t.altitude_m, tuple(t.eta_m),
                            0.9 * t.elevator_rad, 0.6)
    rows = []
    for args, refs, phi, _, _ in smooth_sat + calm:
        out = ctl.evaluate(*args, *refs, phi)
        rows.append(_imc_row(out, ctl.get_state()))
    cases["trim_offset"] = np.array(rows + [[ctl.offset.elevator_rad, ctl.offset.fuel_air_ratio,
                                             float(ctl.offset.iterations), ctl.offset.residual]
                                            + [0.0] * (len(IMC_COLUMNS) - 4)])
    # the limit-aware law
    la = {
        "la_default_hold": ({}, 8.89, 0.0, {}),
        "la_default_mach_step": ({}, 10.5, 0.0, {}),
        "la_default_gamma_step": ({}, 8.89, 0.5 * DEG, {}),
        "la_default_jumps": ({}, 9.6, -0.002, {"jumps": True}),
        "la_default_h0p05": ({}, 10.5, 0.001, {"h_s": 0.05}),
        "la_thesis_variant": ({"variant": 1}, 10.5, 0.0, {}),
        "la_no_saturation_aware": ({"saturation_aware": False}, 10.5, 0.0, {}),
        "la_no_cap": ({"moment_cap_rad": 0.0}, 10.5, 0.0, {}),
        "la_no_observer": ({"observer": False}, 10.5, 0.0, {}),
        "la_observer_zero": ({"observer_init": 1}, 10.5, 0.002, {}),
        "la_no_shaping": ({"command_shaping": False}, 10.5, 0.0, {}),
        "la_no_protection": ({"altitude_protection": False}, 9.0, 0.01, {}),
        "la_no_engine_limit": ({"engine_limit": False}, 10.5, 0.0, {}),
        "la_no_hold": ({"altitude_hold_gain_1_s": 0.0}, 9.0, 0.003, {}),
        "la_table_4_3_gains": ({"k2_1_s": 7.0}, 9.5, 0.0, {}),
        "la_engine_limit": ({"moment_cap_rad": 0.0}, 10.5, 0.0, {"alpha_offset_rad": 5.0 * DEG}),
        "la_mach_command_limited": ({}, 12.5, 0.0, {}),
        "la_floor": ({}, 8.89, -0.02, {"altitude_m": 86_500.0 * FT}),
    }
    for name, (settings, mr, gr, kw) in la.items():
        cases[name], cases[name + "_rhs"] = _la_case(make_la, trims, mr, gr, settings, **kw)
    return cases


if __name__ == "__main__":
    FIXTURE.parent.mkdir(parents=True, exist_ok=True)
    data = record()
    np.savez_compressed(FIXTURE, **data)
    print(f"wrote {FIXTURE}: {len(data)} cases, {sum(len(v) for v in data.values())} calls")
