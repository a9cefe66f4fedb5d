"""The thesis scenario flown by the thesis's law and by the limit-aware law: one table, one figure.

``hsv-cosim compare-laws [-o DIR] [--json]`` runs :func:`hsv_components.analysis.reference.thesis_mach_tracking`
(Table 4.2 start, M_r 8.89 -> 10.5 -> 9.5, gamma_r 0, default gains, exact variant) through the
monolithic reference twice -- ``limit_aware = false`` (today's law of thesis Section 4.3,
sign-corrected and saturation-aware) and ``limit_aware = true`` (the default) -- and reports,
per law: when M 10.5 is reached, the altitude excursion, the final Mach and flight-path errors,
the time on the manifold, the throttle's time at its limits and the non-minimum-phase start as a
signed sequence (elevator, pitch rate, flight-path angle).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from hsv_components.analysis import reference as ref
from hsv_components.state import N_STATES, StateIndex
from hsv_components.units import DEG, FT

__all__ = ["LAWS", "law_metrics", "compare_laws", "table_lines", "plot_comparison"]

_S = StateIndex
#: the two laws: (key, label, limit_aware)
LAWS = (("thesis_law", "thesis law (Section 4.3, sign-corrected, saturation-aware)", False),
        ("limit_aware", "limit-aware law (observer, shaping, limits; default)", True))


def law_metrics(res) -> dict[str, Any]:
    """The comparison's metrics of one reference result (thesis units).

    Parameters
    ----------
    res : ReferenceResult
        A result of ``thesis_mach_tracking`` (:func:`hsv_components.analysis.reference.simulate`).

    Returns
    -------
    dict
        ``completed``, ``stop_reason``, the time M 10.5 is reached [s], altitude changes [ft],
        final errors (M; gamma [deg]), the fraction on the manifold, alpha [deg] and Q [deg/s]
        errors, time at the phi limits [s], the non-minimum-phase start and the response to
        the 9.5 command.
    """
    t, m, g = res.t, res.mach, res.gamma_rad
    alpha, q = res.z[:, _S.ALPHA], res.z[:, _S.PITCH_RATE]
    h = res.z[:, _S.ALTITUDE] / FT
    phi = res.z[:, N_STATES + 1]
    switch = ref.THESIS_SWITCH_S
    acc = t < switch
    t_105 = ref.settle_time(t[acc], m[acc] - 10.5, 0.01)
    ea = np.abs(alpha - res.alpha_ref_rad) / DEG
    eq = np.abs(q - res.q_ref_rad_s) / DEG
    on = (ea <= 0.1) & (eq <= 0.1)
    tail = t >= t[-1] - 100.0
    dt = np.diff(t, append=t[-1])
    nmp = ref.nonminimum_phase_start(res)
    resp = ref.command_response(res, switch)
    return {
        "completed": bool(res.completed), "stop_reason": res.stop_reason,
        "mach_10p5_reached_s": None if not np.isfinite(t_105) else float(t_105),
        "altitude_change_max_ft": float(np.max(h) - h[0]), "altitude_change_min_ft": float(np.min(h) - h[0]),
        "final_mach_error": float(m[-1] - 9.5), "final_gamma_deg": float(g[-1] / DEG),
        "manifold_fraction_0p1": float(np.mean(on)),
        "last_100_s_alpha_error_max_deg": float(np.max(ea[tail])),
        "last_100_s_q_error_max_deg_s": float(np.max(eq[tail])),
        "alpha_error_peak_deg": float(np.max(ea)),
        "phi_at_upper_limit_s": float(np.sum(dt[phi >= 1.1 - 1e-6])),
        "phi_at_lower_limit_s": float(np.sum(dt[phi <= 0.1 + 1e-6])),
        "nmp_start": {  # signed sequence of the first seconds after the 10.5 command
            "elevator_peak_change_deg": nmp["elevator_peak_change_deg"],
            "elevator_peak_time_s": nmp["elevator_peak_time_s"],
            "pitch_rate_peak_deg_s": nmp["pitch_rate_peak_deg_s"],
            "pitch_rate_peak_time_s": nmp["pitch_rate_peak_time_s"],
            "gamma_max_deg": nmp["gamma_max_deg"], "gamma_max_time_s": nmp["gamma_max_time_s"],
            "gamma_min_deg": nmp["gamma_min_deg"], "gamma_min_time_s": nmp["gamma_min_time_s"]},
        "gamma_after_9p5_command": resp,
    }


def compare_laws(output_interval_s: float = 0.5) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run both laws; returns (metrics per law, results per law).

    Parameters
    ----------
    output_interval_s : float, optional
        Output interval of the references [s].

    Returns
    -------
    metrics : dict
        :func:`law_metrics` per law key (``thesis_law``, ``limit_aware``).
    results : dict
        The :class:`ReferenceResult` per law key.
    """
    metrics, results = {}, {}
    for key, _, limit_aware in LAWS:
        case = ref.thesis_mach_tracking("exact", output_interval_s=output_interval_s, limit_aware=limit_aware)
        res = ref.simulate(case)
        results[key] = res
        metrics[key] = law_metrics(res)
    return metrics, results


def _fmt(v, spec: str) -> str:
    return "never" if v is None else format(v, spec)


def table_lines(metrics: dict[str, Any]) -> list[str]:
    """The comparison as a Markdown table.

    Parameters
    ----------
    metrics : dict
        The metrics per law key (:func:`compare_laws`).

    Returns
    -------
    list of str
        The table's lines.
    """
    rows = [("M 10.5 reached (\\|M - M_r\\| < 0.01 from)", "mach_10p5_reached_s", ".0f", " s"),
            ("altitude change, max / min", None, None, " ft"),
            ("final M - 9.5", "final_mach_error", "+.2e", ""),
            ("final gamma", "final_gamma_deg", "+.2e", " deg"),
            ("on the manifold (\\|alpha - alpha_r\\|, \\|Q - Q_r\\| <= 0.1)", "manifold_fraction_0p1", ".1%", ""),
            ("last 100 s: max \\|alpha - alpha_r\\|", "last_100_s_alpha_error_max_deg", ".2e", " deg"),
            ("last 100 s: max \\|Q - Q_r\\|", "last_100_s_q_error_max_deg_s", ".2e", " deg/s"),
            ("peak \\|alpha - alpha_r\\|", "alpha_error_peak_deg", ".2f", " deg"),
            ("phi at 1.1 / at 0.1", None, None, " s")]
    keys = [k for k, _, _ in LAWS]
    out = ["| | " + " | ".join(label for _, label, _ in LAWS) + " |", "|---|" + "---|" * len(keys)]
    for title, key, spec, unit in rows:
        cells = []
        for k in keys:
            m = metrics[k]
            if title.startswith("altitude"):
                cells.append(f"{m['altitude_change_max_ft']:+.0f} / {m['altitude_change_min_ft']:+.0f}{unit}")
            elif title.startswith("phi"):
                cells.append(f"{m['phi_at_upper_limit_s']:.0f} / {m['phi_at_lower_limit_s']:.0f}{unit}")
            else:
                cells.append(_fmt(m[key], spec) + ("" if m[key] is None else unit))
        out.append(f"| {title} | " + " | ".join(cells) + " |")
    cells = []
    for k in keys:
        n = metrics[k]["nmp_start"]
        cells.append(f"delta_e {n['elevator_peak_change_deg']:+.2f} deg at {n['elevator_peak_time_s']:.1f} s, "
                     f"Q {n['pitch_rate_peak_deg_s']:+.3f} deg/s at {n['pitch_rate_peak_time_s']:.1f} s, "
                     f"gamma {n['gamma_max_deg']:+.4f} deg at {n['gamma_max_time_s']:.1f} s")
    out.append("| non-minimum-phase start (first 5 s) | " + " | ".join(cells) + " |")
    return out


def plot_comparison(results: dict[str, Any], path: Path) -> Path:
    """M, gamma, alpha (with the law's alpha_r), altitude, phi and delta_e of both laws.

    Parameters
    ----------
    results : dict
        The :class:`ReferenceResult` per law key (both keys of ``LAWS``).
    path : pathlib.Path
        The PNG file.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    # lazy: matplotlib.pyplot costs 0.36 s to import (measured, -X importtime); only the plotting
    # functions need it, not the modules that import this one for its data helpers
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: as matplotlib above
    fig, axes = plt.subplots(3, 2, figsize=(12, 9), sharex=True)
    styles = {"thesis_law": dict(color="tab:gray", lw=1.2), "limit_aware": dict(color="tab:blue", lw=1.2)}
    for key, label, _ in LAWS:
        r = results[key]
        st = styles[key]
        axes[0, 0].plot(r.t, r.mach, label=label, **st)
        axes[0, 1].plot(r.t, r.gamma_rad / DEG, **st)
        axes[1, 0].plot(r.t, r.z[:, _S.ALPHA] / DEG, **st)
        axes[1, 0].plot(r.t, r.alpha_ref_rad / DEG, ls=":", color=st["color"], lw=1.0)
        axes[1, 1].plot(r.t, (r.z[:, _S.ALTITUDE] - r.z[0, _S.ALTITUDE]) / FT, **st)
        axes[2, 0].plot(r.t, r.z[:, N_STATES + 1], **st)
        axes[2, 1].plot(r.t, r.z[:, N_STATES] / DEG, **st)
    r0 = results["limit_aware"]
    axes[0, 0].plot(r0.t, r0.mach_ref, color="k", ls="--", lw=0.8, label="M_r (command)")
    labels = [("Mach [-]", "flight-path angle gamma [deg]"),
              ("alpha [deg] (dotted: the law's alpha_r)", "altitude change [ft]"),
              ("fuel-to-air ratio phi [-]", "elevator delta_e [deg]")]
    for i in range(3):
        for j in range(2):
            axes[i, j].set_ylabel(labels[i][j])
            axes[i, j].grid(True, alpha=0.3)
    for ax in axes[2]:
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(loc="lower right", fontsize=8)
    fig.suptitle("thesis_mach_tracking (reference): the thesis's law against the limit-aware law")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_comparison(out_dir: Path, output_interval_s: float = 0.5) -> dict[str, Any]:
    """Run, then write ``law_comparison.json``, ``law_comparison.md`` and ``law_comparison.png``.

    Parameters
    ----------
    out_dir : pathlib.Path
        The output folder (created if needed).
    output_interval_s : float, optional
        Output interval of the references [s].

    Returns
    -------
    dict
        The metrics per law (:func:`compare_laws`).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    metrics, results = compare_laws(output_interval_s)
    (out_dir / "law_comparison.json").write_text(json.dumps(metrics, indent=2, allow_nan=False))
    (out_dir / "law_comparison.md").write_text("\n".join(table_lines(metrics)) + "\n")
    plot_comparison(results, out_dir / "law_comparison.png")
    return metrics
