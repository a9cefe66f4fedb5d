"""``hsv-cosim report``: the truth model's standard study, end to end, with plots.

Trims at the thesis conditions (Tables 3.1/4.2 and 4.1), the linearization of Section 4.1
(poles and transmission zeros, like thesis Fig. 4.1), the CDM fit (like Fig. 2.3) and the
Table 2.4 validation on 99 trims (like Fig. 2.5).  Everything goes to ``-o DIR``: a JSON
record, a text summary and PNG plots in the thesis's units.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hsv_components import jsonio
from hsv_components.design_model.cdm import forces
from hsv_components.design_model.cdm_fit import fitted_cdm_model, validate
from orchestration.tools.cdm_fit import print_table
from hsv_components.operating_points.linearize import linearize
from hsv_components.physics.params import default_parameters, load_calibration
from hsv_components.state import StateIndex
from hsv_components.operating_points.trim import trim
from hsv_components.physics.truth_model import TruthModel
from hsv_components.units import DEG, FT


def run_report(out_dir: Path) -> dict:
    """The truth model's standard study (trims, linearization, CDM validation) with its figures.

    Parameters
    ----------
    out_dir : pathlib.Path
        The output folder (created if needed): ``report.json``, the PNG figures and
        ``summary.txt``.

    Returns
    -------
    dict
        The record written to ``report.json``.

    Raises
    ------
    TrimError
        If a thesis trim condition does not trim.
    """
    # lazy: matplotlib.pyplot costs 0.36 s to import (measured, -X importtime); only the plotting
    # functions need it, not the modules that import this one for its data helpers
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: as matplotlib above

    out_dir.mkdir(parents=True, exist_ok=True)
    p = default_parameters()
    model = TruthModel(p)
    t42 = trim(model, mach=8.89, altitude_m=104_007 * FT)
    t41 = trim(model, mach=10.75, altitude_m=98_859 * FT)
    lin = linearize(model, t42)
    val = validate(p)
    cdm = fitted_cdm_model(p)
    record = {"calibration": load_calibration(), "trim_table_4_2": t42.to_dict(),
              "trim_table_4_1": t41.to_dict(), "linearization_table_3_1": lin.to_dict(),
              "cdm_validation": val}
    (out_dir / "report.json").write_text(jsonio.dumps(record, indent=2, default=float))

    # Fig. 4.1: poles and zeros of the linearized truth model
    fig, ax = plt.subplots(figsize=(7, 5))
    ax.plot(lin.poles.real, lin.poles.imag, "x", ms=9, label="poles")
    ax.plot(lin.zeros_mach_gamma.real, lin.zeros_mach_gamma.imag, "o", mfc="none", ms=9,
            label=r"transmission zeros $(\delta_e,\phi)\to(M,\gamma)$")
    ax.axvline(0.0, color="k", lw=0.5)
    ax.set_xlabel("real [1/s]")
    ax.set_ylabel("imaginary [rad/s]")
    ax.set_title("Truth model at M 8.89, h 104,007 ft (thesis Fig. 4.1)")
    ax.legend()
    ax.grid(True, alpha=0.3)
    fig.savefig(out_dir / "poles_zeros.png", dpi=120, bbox_inches="tight")
    plt.close(fig)

    # Fig. 2.5: the 99 validation trims
    tr = val["trims"]
    fig, axs = plt.subplots(1, 3, figsize=(13, 4))
    for ax, key, lab in zip(axs, ("alpha_deg", "elevator_deg", "fuel_air_ratio"),
                            (r"$\alpha$ [deg]", r"$\delta_e$ [deg]", r"$\phi$ [-]")):
        sc = ax.scatter([t["mach"] for t in tr], [t[key] for t in tr],
                        c=[t["altitude_ft"] / 1000 for t in tr], cmap="viridis", s=18)
        ax.set_xlabel("Mach")
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
    fig.colorbar(sc, ax=axs, label="altitude [kft]")
    fig.suptitle("Truth-model trims of the Table 2.4 validation (thesis Fig. 2.5)")
    fig.savefig(out_dir / "validation_trims.png", dpi=120, bbox_inches="tight")
    plt.close(fig)

    # Fig. 2.3: C_L of the truth model and of the CDM fit over alpha and delta_e
    fig, ax = plt.subplots(figsize=(7, 5))
    alphas = np.linspace(-4.0, 9.0, 14)
    s_ref = cdm.vehicle.reference_area_m2_m
    for de in (-10.0, 0.0, 10.0):
        tm_cl, cdm_cl = [], []
        for a in alphas:
            x = t42.state.copy()
            x[StateIndex.ALPHA] = a * DEG
            ld = model.loads(x, (de * DEG, t42.fuel_air_ratio))
            q = ld.dynamic_pressure_Pa
            tm_cl.append(ld.lift_N_m / (q * s_ref))
            lift = forces(cdm.coefficients, cdm.vehicle, q, a * DEG, de * DEG, t42.fuel_air_ratio,
                          t42.eta_m)[0]
            cdm_cl.append(lift / (q * s_ref))
        line, = ax.plot(alphas, tm_cl, "o", label=rf"TM, $\delta_e$ = {de:g} deg")
        ax.plot(alphas, cdm_cl, "-", color=line.get_color(), label=rf"CDM fit, $\delta_e$ = {de:g} deg")
    ax.set_xlabel(r"$\alpha$ [deg]")
    ax.set_ylabel(r"$C_L$ [-] (S = 17 ft$^2$/ft)")
    ax.set_title("Lift coefficient at M 8.89, h 104,007 ft (thesis Fig. 2.3)")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.savefig(out_dir / "cl_fit.png", dpi=120, bbox_inches="tight")
    plt.close(fig)

    cls = lin.classify()
    lines = [
        "hsv-cosim report: truth model, trim, linearization, CDM",
        f"Table 4.2 trim: alpha {t42.alpha_rad / DEG:.4f} deg (thesis 2.0397), delta_e "
        f"{t42.elevator_rad / DEG:.4f} deg (10.64), phi {t42.fuel_air_ratio:.4f} (0.7483)",
        f"Table 4.1 trim: alpha {t41.alpha_rad / DEG:.4f} deg (thesis 0.3153)",
        f"Section 4.1: short-period poles {[round(float(v), 4) for v in cls['short_period_rad_s']]} 1/s, "
        f"RHP zero de->gamma {[round(float(v), 4) for v in cls['rhp_zero_elevator_gamma_rad_s']]} 1/s, "
        f"phugoid {[complex(round(z.real, 6), round(z.imag, 5)) for z in cls['phugoid_rad_s']]}, "
        f"flexible {[complex(round(z.real, 3), round(z.imag, 3)) for z in cls['flexible_rad_s']]}",
    ]
    (out_dir / "summary.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print_table(val)
    print(f"written: {out_dir}/report.json, summary.txt, poles_zeros.png, validation_trims.png, cl_fit.png")
    return record
