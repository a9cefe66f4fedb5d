"""Response metrics of a run: settling, overshoot, peak angle of attack, altitude change.

For a run folder's time histories and the scenario's commands (``set`` events of the
controller's ``mach_ref`` and ``gamma_ref_rad``): per channel, the settling time after the last
command change (``|gamma - gamma_r| <= 0.02 deg`` and ``|M - M_r| <= 0.01`` from then on, the
bands of the manoeuvre battery of issue 10), the overshoot beyond the last step (in the step's
direction), the peak and lowest angle of attack, the altitude change, and whether the command
was reached; where it was not, the limits report (:mod:`orchestration.limits_report`) says which
limit bound it.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Mapping

import numpy as np

from hsv_components.units import DEG, FT

__all__ = ["GAMMA_BAND_RAD", "MACH_BAND", "ResponseMetrics", "response_metrics"]

#: settling bands of the manoeuvre battery
GAMMA_BAND_RAD = 0.02 * DEG
MACH_BAND = 0.01


@dataclass(frozen=True)
class ResponseMetrics:
    """The metrics of one run (thesis units where a person reads them)."""

    gamma_command_deg: float
    gamma_command_time_s: float
    gamma_settling_time_s: float | None
    gamma_overshoot_deg: float
    gamma_final_error_deg: float
    mach_command: float
    mach_command_time_s: float
    mach_settling_time_s: float | None
    mach_overshoot: float
    mach_final_error: float
    alpha_peak_deg: float
    alpha_min_deg: float
    altitude_change_max_ft: float
    altitude_change_min_ft: float
    gamma_reached: bool
    mach_reached: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-able (None for a channel that never settled)."""
        return asdict(self)


def _settle(t: np.ndarray, err: np.ndarray, band: float, t_from: float) -> float | None:
    sel = t >= t_from
    tt, ee = t[sel], np.abs(err[sel])
    if tt.size == 0:
        return None
    outside = np.nonzero(ee > band)[0]
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    return None if last + 1 >= tt.size else float(tt[last + 1] - t_from)


def _last_command(events, variable: str, start: float) -> tuple[float, float, float]:
    """(value, time of the last change, value before it) of a ``set`` command."""
    value, prev, t_cmd = start, start, 0.0
    for e in sorted(events, key=lambda e: e.time_s):
        if e.variable == variable and e.action == "set":
            v = e.si_value()
            if v != value:
                prev, value, t_cmd = value, v, e.time_s
    return value, t_cmd, prev


def response_metrics(columns: Mapping[str, np.ndarray], events, plant: str = "plant",
                     controller: str = "controller") -> ResponseMetrics:
    """The metrics of the module docstring.

    Parameters
    ----------
    columns : mapping
        ``time_s`` and the plant's ``mach``, ``flight_path_angle_rad``, ``alpha_rad``,
        ``altitude_m`` columns (``<plant>.<name>``).
    events : sequence of scenario events
        The scenario's ``[[events]]`` (their ``set`` actions on ``<controller>.mach_ref`` and
        ``<controller>.gamma_ref_rad`` are the commands).
    plant : str, optional
        Instance name of the plant (the columns' prefix).
    controller : str, optional
        Instance name of the controller (the events' prefix).

    Returns
    -------
    ResponseMetrics
        The last gamma and Mach commands with their settling times [s] (None if not
        settled), overshoots and final errors (gamma in deg), and the alpha extrema [deg].

    Raises
    ------
    ValueError
        If a needed column was not recorded or the run has no rows.
    """
    need = [f"{plant}.{n}" for n in ("mach", "flight_path_angle_rad", "alpha_rad", "altitude_m")]
    missing = [c for c in need if c not in columns]
    if missing:
        raise ValueError(f"response metrics need the columns {missing} (not recorded in this run)")
    t = np.asarray(columns["time_s"], dtype=float)
    m = np.asarray(columns[need[0]], dtype=float)
    g = np.asarray(columns[need[1]], dtype=float)
    a = np.asarray(columns[need[2]], dtype=float)
    h = np.asarray(columns[need[3]], dtype=float)
    if t.size == 0:
        raise ValueError("response metrics: the run has no rows")
    g_cmd, g_t, g_prev = _last_command(events, f"{controller}.gamma_ref_rad", 0.0)
    m_cmd, m_t, m_prev = _last_command(events, f"{controller}.mach_ref", float(m[0]))

    def overshoot(x, cmd, prev, t_from):
        sel = t >= t_from
        sgn = 1.0 if cmd >= prev else -1.0
        return max(0.0, float(np.max(sgn * (x[sel] - cmd)))) if np.any(sel) else 0.0

    tg = _settle(t, g - g_cmd, GAMMA_BAND_RAD, g_t)
    tm = _settle(t, m - m_cmd, MACH_BAND, m_t)
    return ResponseMetrics(
        gamma_command_deg=g_cmd / DEG, gamma_command_time_s=g_t, gamma_settling_time_s=tg,
        gamma_overshoot_deg=overshoot(g, g_cmd, g_prev, g_t) / DEG,
        gamma_final_error_deg=float(g[-1] - g_cmd) / DEG,
        mach_command=m_cmd, mach_command_time_s=m_t, mach_settling_time_s=tm,
        mach_overshoot=overshoot(m, m_cmd, m_prev, m_t), mach_final_error=float(m[-1] - m_cmd),
        alpha_peak_deg=float(np.max(a)) / DEG, alpha_min_deg=float(np.min(a)) / DEG,
        altitude_change_max_ft=float(np.max(h) - h[0]) / FT,
        altitude_change_min_ft=float(np.min(h) - h[0]) / FT,
        gamma_reached=tg is not None and math.isfinite(tg),
        mach_reached=tm is not None and math.isfinite(tm))
