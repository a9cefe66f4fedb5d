"""``hsv-cosim reference-thesis``: the thesis's scenario through the monolithic reference.

Runs :func:`hsv_components.analysis.reference.thesis_mach_tracking` with the reference's default
integrator (the plants' Dormand--Prince 5(4), :data:`hsv_components.analysis.reference.DEFAULT_METHOD`)
and scipy's DOP853 as the independent check, the Table 4.3 gains as their own case, and writes the metrics (JSON), the
time histories (.npz) and plots like thesis Figs. 4.6, 4.8 and 4.9 to the output folder.
"""
from __future__ import annotations

import json
from pathlib import Path

from hsv_components import jsonio
from hsv_components.analysis import reference as ref
from orchestration import plots


def run_thesis_reference(out_dir: Path, variant: str = "exact", check: bool = True,
                         limit_aware: bool = True) -> dict:
    """The thesis scenario through the reference: results, figures and ``reference.json`` in ``out_dir``.

    Parameters
    ----------
    out_dir : pathlib.Path
        The output folder (created if needed).
    variant : {"exact", "thesis"}, optional
        Variant of the thesis's law.
    check : bool, optional
        Also integrate with scipy's DOP853 and record the agreement.
    limit_aware : bool, optional
        The limit-aware law (True) or the thesis's law alone.

    Returns
    -------
    dict
        The record written to ``reference.json`` (metrics, non-minimum-phase start, the
        deceleration response, the integrator agreement and the Table 4.3 gains run).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    case = ref.thesis_mach_tracking(variant=variant, limit_aware=limit_aware)
    main = ref.simulate(case)
    record = {
        "case": case.name, "variant": variant, "limit_aware": limit_aware, "method": main.method,
        "stop_reason": main.stop_reason, "completed": main.completed,
        "rhs_evaluations": main.rhs_evaluations, "wall_time_s": main.wall_time_s,
        "metrics": ref.tracking_metrics(main),
        "nonminimum_phase_start": ref.nonminimum_phase_start(main),
        "deceleration_command": ref.command_response(main, ref.THESIS_SWITCH_S),
        "actuator_travel_excess": main.extra.get("actuator_travel_excess"),
    }
    if check:
        other = ref.simulate(case, method="DOP853")
        record["integrator_agreement"] = ref.compare(main, other)
        record["integrator_agreement"]["wall_time_s"] = [main.wall_time_s, other.wall_time_s]
    gains = ref.simulate(ref.thesis_gains_case(variant=variant))
    record["table_4_3_gains"] = {"stop_reason": gains.stop_reason, "completed": gains.completed,
                                 "metrics": ref.tracking_metrics(gains)}
    ref.save_result(main, out_dir / "thesis_mach_tracking.npz")
    ref.save_result(gains, out_dir / "thesis_gains.npz")
    plots.time_histories(main, out_dir / "fig4_6_time_histories.png",
                         title="Reference: M_r 8.89 -> 10.5 -> 9.5 (thesis Fig. 4.6)")
    plots.time_histories(main, out_dir / "fig4_9_first_5s.png", t_window=(0.0, 5.0),
                         title="First five seconds (thesis Fig. 4.9)")
    plots.gamma_zoom(main, out_dir / "fig4_8_gamma_at_deceleration.png", ref.THESIS_SWITCH_S,
                     window_s=60.0, title="Flight-path angle when the thrust drops (thesis Fig. 4.8)")
    plots.time_histories(gains, out_dir / "table_4_3_gains.png",
                         title="Table 4.3 gains (1, 7, 1, 4) on this truth model")
    text = jsonio.dumps(record, indent=2, default=float)
    (out_dir / "reference.json").write_text(text)
    print(text)
    return record
