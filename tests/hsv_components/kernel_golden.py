"""Recorded truth-model kernel results (``data/truth_kernel_golden.json``) and their recorder.

The file holds, as float.hex, the inputs and the outputs of the truth model (derivative, the 20
loads, an RK4 and a Dormand--Prince transient) over trims at several Mach numbers and altitudes,
perturbed states and dispersed / rigid / alternative-atmosphere parameter records, recorded with
the kernel *before* it was split into named stages (commit fd4104f, one 222-line function).
``tests/hsv_components/test_truth_kernel_stages.py`` asserts the staged kernel gives them bit for
bit.  The file also holds (``"intermediates"``) the local variables of that one function at the
48 nominal, rigid and inviscid states, by their names there (``t_inf``, ``beta``, ``x_lip``,
...), recorded once by running its source with ``return locals()`` added; each stage's test
compares its named results with them.

Re-recorded once (2026-12-25) with that same pre-split kernel after the modal quadratures became
exactly rounded sums (``structure._exact_dot``; OpenBLAS's CPU-chosen ``ddot`` had made N_2, N_3
and the eta accelerations differ in the last bit between machines): unchanged, the fd4104f
kernel reproduced every recorded value bit for bit under ``OPENBLAS_CORETYPE=SkylakeX`` and 138 of
them differently under ``Zen``; with the exact sums it gives the same bits under SkylakeX, Zen and
Haswell, and those are the values here (56 results and the intermediate ``n2`` changed).

Record the results again (a deliberate change of the
physics) with::

    PYTHONPATH=. python tests/hsv_components/kernel_golden.py

which keeps the recorded intermediates (the one function they came from no longer exists).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

GOLDEN_PATH = Path(__file__).with_name("data") / "truth_kernel_golden.json"
#: the loads in the order of the recorded lists (the kernel's 20 results)
LOAD_NAMES = ("thrust_N_m", "lift_N_m", "drag_N_m", "pitch_moment_N_m_m", "modal_force_1_m_s2",
              "modal_force_2_m_s2", "modal_force_3_m_s2", "mach", "dynamic_pressure_Pa",
              "speed_of_sound_m_s", "bow_shock_angle_rad", "cowl_lip_x_m", "capture_height_m",
              "mass_flow_kg_s_m", "choking_ratio", "combustor_mach", "nozzle_exit_mach",
              "nozzle_exit_pressure_Pa", "force_x_forward_N_m", "force_z_up_N_m")
#: parameter variants: name -> VehicleParameters.replace(**changes) of default_parameters()
VARIANTS = {
    "nominal": {},
    "dispersed": dict(thrust_multiplier=1.07, lift_multiplier=0.93, drag_multiplier=1.11,
                      pitch_moment_multiplier=0.9, combustion_efficiency_multiplier=0.97,
                      mass_multiplier=1.04, pitch_inertia_multiplier=0.96),
    "rigid": dict(flexible=False),
    "parker": dict(atmosphere="parker_exponential"),
    "inviscid_no_inlet_shock": dict(skin_friction_factor=0.0, inlet_turning_shock=False,
                                    earth_curvature=False),
}
#: (mach, altitude_ft, flight-path angle rad) of the trims (those a variant cannot trim are skipped)
TRIMS = ((8.2, 86_000.0, 0.0), (8.89, 104_007.0, 0.0), (9.5, 100_000.0, 0.01),
         (10.0, 110_000.0, 0.0))


def loads_as_list(ld) -> list[float]:
    """The 20 loads of a :class:`~hsv_components.physics.truth_model.TruthModelLoads`, recorded order."""
    return [ld.thrust_N_m, ld.lift_N_m, ld.drag_N_m, ld.pitch_moment_N_m_m, *ld.modal_force_m_s2,
            ld.mach, ld.dynamic_pressure_Pa, ld.speed_of_sound_m_s, ld.bow_shock_angle_rad,
            ld.cowl_lip_x_m, ld.capture_height_m, ld.mass_flow_kg_s_m, ld.choking_ratio,
            ld.combustor_mach, ld.nozzle_exit_mach, ld.nozzle_exit_pressure_Pa,
            ld.force_x_forward_N_m, ld.force_z_up_N_m]


def hexes(values) -> list[str]:
    return [float(v).hex() for v in values]


def unhex(values) -> np.ndarray:
    return np.array([float.fromhex(v) for v in values])


def model_for(variant: str, jit=None):
    from hsv_components.physics.params import default_parameters
    from hsv_components.physics.truth_model import TruthModel
    return TruthModel(default_parameters().replace(**VARIANTS[variant]), jit=jit)


def record() -> dict:
    """Evaluate the current kernel over the golden cases (see the module docstring)."""
    from hsv_components.errors import OutOfDomainError, TrimError
    from hsv_components.operating_points.trim import trim
    from hsv_components.units import FT
    rng = np.random.default_rng(2026)
    cases, transients = [], []
    for variant in VARIANTS:
        model = model_for(variant)
        for mach, alt_ft, gamma in TRIMS:
            try:
                tr = trim(model, mach=mach, altitude_m=alt_ft * FT, gamma_rad=gamma)
            except TrimError:
                continue
            x0, u0 = np.array(tr.state, dtype=float), np.array(tr.input, dtype=float)
            points = [(x0, u0)]
            while len(points) < 4:
                dx = rng.normal(size=11) * np.array([20.0, 0.01, 0.02, 50.0, 0.01, 0.01, 0.1, 0.003,
                                                     0.05, 0.001, 0.02])
                du = rng.normal(size=2) * np.array([0.03, 0.03])
                try:  # a perturbation out of the envelope is drawn again
                    model.derivatives(0.0, x0 + dx, u0 + du)
                except OutOfDomainError:
                    continue
                points.append((x0 + dx, u0 + du))
            for x, u in points:
                cases.append({"variant": variant, "x": hexes(x), "u": hexes(u),
                              "derivative": hexes(model.derivatives(0.0, x, u)),
                              "loads": hexes(loads_as_list(model.loads(x, u)))})
            if variant in ("nominal", "dispersed") or mach == 8.89:
                u = u0 + np.array([0.002, 0.01])  # an elevator and throttle step
                x = x0.copy()
                for _ in range(10):
                    x = model.advance(x, u, 0.02)
                xa, h_next, evals = x0.copy(), 0.0, 0
                for _ in range(20):
                    xa, h_next, (_, _, ev) = model.advance_adaptive(xa, u, 0.01, rtol=1e-8, h_try_s=h_next)
                    evals += ev
                transients.append({"variant": variant, "x0": hexes(x0), "u": hexes(u),
                                   "rk4_10x20ms": hexes(x), "dopri54_20x10ms": hexes(xa),
                                   "dopri54_h_next": float(h_next).hex(), "dopri54_evaluations": evals})
    return {"cases": cases, "transients": transients}


if __name__ == "__main__":
    data = record()
    if GOLDEN_PATH.exists():
        data["intermediates"] = json.loads(GOLDEN_PATH.read_text()).get("intermediates", [])
    GOLDEN_PATH.parent.mkdir(exist_ok=True)
    GOLDEN_PATH.write_text(json.dumps(data, indent=0) + "\n")
    print(f"{len(data['cases'])} cases, {len(data['transients'])} transients -> {GOLDEN_PATH}")
