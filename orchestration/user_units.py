"""Messages in the units a command-line user speaks: the thesis's ft and deg, SI in brackets.

The library reports a quantity by its SI name and value (``altitude_m=18288 is outside the
allowed range [25908, 41148]``).  The command line takes ft and deg (``--altitude-ft``,
``--gamma-deg``), so :func:`thesis_units` rewrites such a message:
``altitude_ft=60000 (altitude_m=18288) is outside the allowed range [85000, 135000] ft
([25908, 41148] m)``.  :func:`orchestration.cli.main` applies it to every model error it reports.  Only the suffixes below are rewritten; every other name is kept.
"""
from __future__ import annotations

import re

from hsv_components.units import DEG, FT

#: SI suffix -> (thesis suffix, thesis unit, SI value per thesis unit, SI unit)
_RULES = (("_rad_s", "_deg_s", "deg/s", DEG, "rad/s"), ("_m_s", "_ft_s", "ft/s", FT, "m/s"),
          ("_rad", "_deg", "deg", DEG, "rad"), ("_m", "_ft", "ft", FT, "m"))
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_QUANTITY = re.compile(rf"\b([a-z][a-z0-9_]*?)(_rad_s|_m_s|_rad|_m)=({_NUMBER})"
                       rf"(?P<range> is outside the allowed range \[({_NUMBER}), ({_NUMBER})\])?")


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def thesis_units(message: str) -> str:
    """``message`` with each ``name_<SI suffix>=value`` (and its allowed range) in thesis units.

    Parameters
    ----------
    message : str
        The message (e.g. of an :class:`~hsv_components.errors.OutOfDomainError`).

    Returns
    -------
    str
        The message with each SI quantity also in thesis units (SI kept in brackets).
    """
    def repl(m: re.Match) -> str:
        base, suffix, value = m.group(1), m.group(2), float(m.group(3))
        rule = next(r for r in _RULES if r[0] == suffix)
        _, thesis_suffix, unit, per, si_unit = rule
        out = f"{base}{thesis_suffix}={_fmt(value / per)} ({base}{suffix}={m.group(3)})"
        if m.group("range"):
            lo, hi = float(m.group(5)), float(m.group(6))
            out += (f" is outside the allowed range [{_fmt(lo / per)}, {_fmt(hi / per)}] {unit}"
                    f" ([{m.group(5)}, {m.group(6)}] {si_unit})")
        return out
    return _QUANTITY.sub(repl, message)
