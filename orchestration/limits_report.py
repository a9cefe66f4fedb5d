"""Which limits bound a run: the limit-aware IMC controller's ``limit_flags``, summarized.

A command that the vehicle cannot fly (a Mach number beyond the thrust available, a climb
into the ceiling) is flown to the limit by the controller
(:mod:`hsv_components.control.limit_aware`) and reported here, in the run's metadata
(``"limits"``) and in the summary the command line prints: for every limit that was active,
how long and when, and for the end of the run which commands were not reached and why.
"""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from hsv_components.control.limit_aware import LimitFlag

__all__ = ["limits_summary", "limits_lines"]

#: the flags that make a command unreachable while they hold, and what they mean
_UNREACHED = {
    "THRUST_LIMITED": "the Mach command is above what full thrust (throttle or thermal-choking limit) gives here",
    "DRAG_LIMITED": "the Mach command is below what the lowest throttle gives here",
    "CEILING_ACTIVE": "the flight-path command would climb above the ceiling (the vehicle could no longer "
                      "hold its Mach at full throttle): levelled off",
    "FLOOR_ACTIVE": "the flight-path command would descend below the floor of the envelope: levelled off",
    "MACH_COMMAND_LIMITED": "the Mach command is outside the envelope's Mach range: limited to it",
}


def limits_summary(columns: Mapping[str, np.ndarray], controllers: list[str]) -> dict[str, Any]:
    """Per controller instance with a recorded ``limit_flags`` column: the active limits.

    Parameters
    ----------
    columns : mapping
        ``time_s`` and the recorded columns (``<instance>.limit_flags`` among them).
    controllers : list of str
        The IMC controller instances of the scenario.

    Returns
    -------
    dict
        ``{instance: {"active": {FLAG: {"duration_s", "first_s", "last_s"}}, "at_end": [FLAG, ...],
        "not_reached": [message, ...]}}``; an instance whose flags were not recorded is absent.
    """
    out: dict[str, Any] = {}
    t = np.asarray(columns.get("time_s", np.zeros(0)), dtype=float)
    for c in controllers:
        key = f"{c}.limit_flags"
        if key not in columns or t.size == 0:
            continue
        flags = np.asarray(columns[key], dtype=float).astype(np.int64)
        dt = np.diff(t, append=t[-1])
        active = {}
        for flag in LimitFlag:
            if flag.value == 0:
                continue
            on = (flags & int(flag.value)) != 0
            if np.any(on):
                active[flag.name] = {"duration_s": float(np.sum(dt[on])), "first_s": float(t[on][0]),
                                     "last_s": float(t[on][-1])}
        at_end = [f.name for f in LimitFlag if f.value and flags[-1] & int(f.value)]
        out[c] = {"active": active, "at_end": at_end,
                  "not_reached": [f"{name}: {_UNREACHED[name]}" for name in at_end if name in _UNREACHED]}
    return out


def limits_lines(summary: Mapping[str, Any]) -> list[str]:
    """One line per controller for the command line's run summary (empty: nothing bound).

    Parameters
    ----------
    summary : mapping
        Controller -> ``{"active": {limit: {"duration_s": ...}}, "not_reached": [messages]}``
        (the metadata's ``limits``).

    Returns
    -------
    list of str
        The lines.
    """
    lines = []
    for c, s in summary.items():
        if s["active"]:
            parts = ", ".join(f"{k} {v['duration_s']:.1f} s" for k, v in s["active"].items())
            lines.append(f"{c}: limits active: {parts}")
        for msg in s["not_reached"]:
            lines.append(f"{c}: command not reached at the end: {msg}")
    return lines


def scenario_limits(columns: Mapping[str, np.ndarray], sc) -> dict[str, Any]:
    """:func:`limits_summary` of a run's columns for the scenario's limit-aware controllers
    (its components with ``fmu = "imc_controller"``).

    Parameters
    ----------
    columns : mapping
        The run's columns by name (``time_s`` and ``instance.variable``).
    sc : orchestration.scenario.Scenario
        The scenario that was run.

    Returns
    -------
    dict
        The report of :func:`limits_summary`.
    """
    return limits_summary(columns, [n for n, c in sc.components.items() if c.fmu == "imc_controller"])
