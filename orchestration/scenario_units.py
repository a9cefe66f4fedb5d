"""The units of a scenario file's names and values, shared by the scenario schema
(:mod:`orchestration.scenario`) and the campaign schema (:mod:`orchestration.campaign_schema`).

A parameter key in thesis units stands for its SI parameter (:func:`si_parameter_name`:
``init_altitude_ft`` -> ``init_altitude_m``); an event or criterion value may carry a unit
(:data:`VALUE_UNITS`); a variable name ends with its SI unit (:func:`unit_suffix`).
"""
from __future__ import annotations

from hsv_components.units import DEG, FT

#: parameter-key suffixes in thesis units -> (the SI suffix, the factor to SI), longest first
UNIT_KEY_SUFFIXES = (("_ft_s", "_m_s", FT), ("_ft", "_m", FT), ("_deg_s2", "_rad_s2", DEG),
                     ("_deg_s", "_rad_s", DEG), ("_deg", "_rad", DEG))
#: the units a value may be given in -> (the SI suffix of the variable it applies to, the factor to SI)
VALUE_UNITS = {"deg": ("_rad", DEG), "deg/s": ("_rad_s", DEG), "ft": ("_m", FT), "ft/s": ("_m_s", FT)}
#: SI unit suffixes recognized in variable names (longest first); used to match connections
UNIT_SUFFIXES = ("_rad_sec", "_rad_s2", "_rad_s", "_rad", "_m_s2", "_m_s", "_m2_m", "_m", "_N_m_m", "_N_m", "_Pa", "_K",
                 "_kg_s_m", "_kg_m", "_kg", "_s")


def si_parameter_name(name: str) -> tuple[str, float]:
    """The SI name a parameter key stands for, and the factor from its unit to SI.

    Parameters
    ----------
    name : str
        A component parameter key (``init_altitude_ft``).

    Returns
    -------
    (str, float)
        ``init_altitude_ft`` -> (``init_altitude_m``, 0.3048); a name without a thesis-unit
        suffix -> (itself, 1.0).
    """
    for suf, si, factor in UNIT_KEY_SUFFIXES:
        if name.endswith(suf):
            return name[: -len(suf)] + si, factor
    return name, 1.0


def unit_suffix(name: str) -> str:
    """The SI unit suffix of a variable name ('' for a dimensionless one).

    Parameters
    ----------
    name : str
        The variable name (e.g. ``plant.altitude_m``).

    Returns
    -------
    str
        The suffix (of :data:`UNIT_SUFFIXES`, e.g. ``"_m"``), or ``""``.
    """
    for s in UNIT_SUFFIXES:
        if name.endswith(s):
            return s
    return ""
