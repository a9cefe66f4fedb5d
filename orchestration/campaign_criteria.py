"""A campaign case's verdict: the pass/fail criteria, the tracking metrics and the compact
history, all evaluated on one run's recorded output grid (see :mod:`orchestration.campaign`
for the criteria's definitions)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Iterable

import numpy as np

from hsv_components.analysis.reference import tracking_metrics

from .campaign_schema import BandCriterion, CampaignSpec, CompletedCriterion, MaxDurationCriterion
from .plots import run_series
from .scenario_units import unit_suffix


# ---------------------------------------------------------------------------------------
# criteria, metrics, compact history
@dataclass(frozen=True)
class CriterionOutcome:
    name: str
    passed: bool
    margin: float
    margin_unit: str  # the SI suffix of the margin's column ('' dimensionless, '_s' ...)
    detail: str


def _column(cols: dict[str, np.ndarray], name: str, n: int) -> np.ndarray:
    v = cols.get(name)
    if v is None:
        if n == 0:
            return np.zeros(0)
        raise ValueError(f"the criterion's variable {name!r} was not recorded (recorded: {sorted(cols)[:8]}...)")
    return np.asarray(v, dtype=float)


def evaluate_criteria(camp: CampaignSpec, t: np.ndarray, cols: dict[str, np.ndarray], completed: bool,
                      end_time_s: float, start_time_s: float, stop_time_s: float) -> list[CriterionOutcome]:
    """The campaign's criteria on one run's recorded outputs.

    Parameters
    ----------
    camp : CampaignSpec
        The campaign, with its criteria.
    t : ndarray
        The output times of the run [s].
    cols : dict
        The recorded columns by name.
    completed : bool
        Whether the run reached its stop time.
    end_time_s, start_time_s, stop_time_s : float
        Where the run ended, and the scenario's start and stop times.

    Returns
    -------
    list of CriterionOutcome
        One per criterion, in the campaign's order (see :mod:`orchestration.campaign` for each
        criterion's rule and margin).
    """
    eps = 1e-9
    t = np.asarray(t, dtype=float)
    n = t.size
    last = float(t[-1]) if n else start_time_s
    out = []
    for c in camp.criteria:
        if isinstance(c, CompletedCriterion):
            out.append(CriterionOutcome(c.name, bool(completed), end_time_s - stop_time_s, "_s",
                                        "" if completed else f"the run ended at t={end_time_s:.6g} s"))
        elif isinstance(c, BandCriterion):
            y = _column(cols, c.variable, n)
            target = _column(cols, c.reference, n) if c.reference else np.full(n, c.target_si())
            hi = c.to_time_s if c.to_time_s is not None else stop_time_s
            sel = (t >= c.from_time_s - eps) & (t <= hi + eps)
            tol = c.tolerance_si()
            suffix = unit_suffix(c.variable)
            if not np.any(sel):
                out.append(CriterionOutcome(c.name, False, math.nan, suffix,
                                            f"no output in [{c.from_time_s:g}, {hi:g}] s (the run ended at "
                                            f"t={last:.6g} s)"))
                continue
            dev = np.abs(y[sel] - target[sel])
            k = int(np.nanargmax(dev)) if np.any(np.isfinite(dev)) else 0
            peak = float(dev[k]) if np.all(np.isfinite(dev)) else math.inf
            covered = last >= hi - eps
            ok = covered and peak <= tol
            detail = ""
            if not covered:
                detail = f"the run ended at t={last:.6g} s, before the window's end {hi:g} s"
            elif not ok:
                detail = (f"|{c.variable} - {c.reference or repr(c.target_si())}| = {peak:.6g} > {tol:.6g} "
                          f"at t={float(t[sel][k]):.6g} s")
            out.append(CriterionOutcome(c.name, bool(ok), tol - peak, suffix, detail))
        elif isinstance(c, MaxDurationCriterion):
            y = _column(cols, c.variable, n)
            if c.op == "true":
                cond = y > 0.5
            elif c.op == "false":
                cond = ~(y > 0.5)
            else:
                v = c.value_si()
                cond = {">=": y >= v, "<=": y <= v, ">": y > v, "<": y < v}[c.op]
            longest, at = 0.0, math.nan
            i = 0
            while i < n:
                if cond[i]:
                    j = i
                    while j + 1 < n and cond[j + 1]:
                        j += 1
                    dur = float(t[j + 1] - t[i]) if j + 1 < n else float(t[j] - t[i])
                    if math.isnan(at) or dur > longest:
                        longest, at = dur, float(t[i])
                    i = j + 1
                else:
                    i += 1
            ok = longest <= c.max_s
            out.append(CriterionOutcome(c.name, bool(ok), c.max_s - longest, "_s",
                                        "" if ok else f"{c.variable} {c.op} {c.value if c.value is not None else ''}"
                                        f" for {longest:.6g} s > {c.max_s:g} s from t={at:.6g} s"))
    return out


def run_metrics(cols: dict[str, np.ndarray], metadata: dict, completed: bool, stop_reason: str,
                stop_time_s: float) -> dict[str, float]:
    """Tracking metrics per command (:func:`hsv_components.analysis.reference.tracking_metrics` on the
    run's columns).

    Parameters
    ----------
    cols : dict of str to numpy.ndarray
        The run's columns (``time_s`` and the recorded variables, SI).
    metadata : dict
        The run's metadata (the scenario and its connections).
    completed : bool
        Whether the run reached its stop time.
    stop_reason : str
        Why the run stopped.
    stop_time_s : float
        The scenario's stop time [s].

    Returns
    -------
    dict
        ``metric.cmd_at_<t>s.<metric>`` -> value; empty if the scenario has no vehicle loop with
        M and alpha references.
    """
    if "time_s" not in cols or np.asarray(cols["time_s"]).size == 0:
        return {}
    rs = run_series(cols, metadata)
    if rs.mach_ref is None or rs.alpha_ref_rad is None or np.all(np.isnan(rs.mach)):
        return {}
    commands = []
    for tc in rs.command_times_s:
        k = int(np.searchsorted(rs.t, tc - 1e-9))
        if k < rs.t.size:
            commands.append(SimpleNamespace(time_s=tc, mach=float(rs.mach_ref[k]), gamma_rad=float(rs.gamma_ref[k])))
    res = SimpleNamespace(t=rs.t, z=rs.z, mach=rs.mach, gamma_rad=rs.gamma_rad, alpha_ref_rad=rs.alpha_ref_rad,
                          case=SimpleNamespace(commands=commands, stop_time_s=stop_time_s),
                          stop_reason=stop_reason, completed=completed)
    flat = {}
    for ph in tracking_metrics(res)["phases"]:
        tag = f"cmd_at_{ph['command_time_s']:g}s"
        for k, v in ph.items():
            if k not in ("command_time_s", "mach_ref") and isinstance(v, (int, float)):
                flat[f"metric.{tag}.{k}"] = float(v)
    return flat


def history_grid(start_time_s: float, stop_time_s: float, interval_s: float) -> np.ndarray:
    """The compact history's times: ``start_time_s`` to ``stop_time_s`` every ``interval_s``.

    Parameters
    ----------
    start_time_s : float
        First time [s].
    stop_time_s : float
        Last time [s].
    interval_s : float
        Spacing [s], > 0.

    Returns
    -------
    ndarray
        The grid [s], ``start_time_s`` included, the last point at or before ``stop_time_s``.
    """
    n = int(math.floor((stop_time_s - start_time_s) / interval_s + 1e-9))
    return start_time_s + interval_s * np.arange(n + 1)


def compact_history(t: np.ndarray, cols: dict[str, np.ndarray], names: Iterable[str], start_time_s: float,
                    stop_time_s: float, interval_s: float) -> dict[str, np.ndarray]:
    """``names`` interpolated onto the campaign's history grid.

    Parameters
    ----------
    t : numpy.ndarray
        The record's times [s], ascending.
    cols : dict of str to numpy.ndarray
        The recorded columns.
    names : iterable of str
        The columns to keep.
    start_time_s, stop_time_s : float
        Span of the grid [s].
    interval_s : float
        Spacing of the grid [s].

    Returns
    -------
    dict
        ``time_s`` (:func:`history_grid`) and each of ``names`` on it (NaN past the record's end
        or where the column was not recorded).
    """
    grid = history_grid(start_time_s, stop_time_s, interval_s)
    t = np.asarray(t, dtype=float)
    out = {"time_s": grid}
    inside = grid <= (t[-1] + 1e-9 if t.size else -np.inf)
    for name in names:
        y = np.full(grid.size, np.nan)
        if t.size and name in cols:
            y[inside] = np.interp(grid[inside], t, np.asarray(cols[name], dtype=float))
        out[name] = y
    return out
