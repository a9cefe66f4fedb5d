"""Units of FMU variables, derived from the unit suffix of their names (STYLE G3).

Every Real variable of the hsv-cosim FMUs carries its SI unit as a name suffix
(``altitude_m``, ``pitch_rate_rad_s``, ``thrust_N_m``).  PythonFMU 0.7.0 cannot write
``unit`` attributes, so the build derives them from the suffix here and declares each
unit once in ``<UnitDefinitions>`` with its SI base-unit exponents (FMI 2.0 section 2.2.2).

Per-unit-width quantities of the 2-D vehicle model: ``_N_m`` is a force per unit width
(N/m) and ``_N_m_m`` a moment per unit width (N m/m), as in
:class:`hsv_components.physics.truth_model.TruthModelLoads`.  Names without a known suffix
(``mach``, ``fuel_air_ratio``, ``choking_ratio``) are dimensionless and get no unit.
"""
from __future__ import annotations

from typing import NamedTuple


class UnitDefinition(NamedTuple):
    """An FMI unit: its name and the exponents of the SI base units (plus rad)."""

    name: str
    kg: int = 0
    m: int = 0
    s: int = 0
    K: int = 0
    rad: int = 0

    def base_unit_attributes(self) -> dict[str, str]:
        """The non-zero exponents as the attributes of a ``<BaseUnit>`` element."""
        return {k: str(v) for k, v in zip(("kg", "m", "s", "K", "rad"),
                                          (self.kg, self.m, self.s, self.K, self.rad)) if v}


#: name suffix -> unit.  Matched longest first, so ``_rad_s2`` wins over ``_s2`` and ``_rad_s``
#: over ``_s``.
SUFFIX_UNITS: dict[str, UnitDefinition] = {
    "_m": UnitDefinition("m", m=1),
    "_m_s": UnitDefinition("m/s", m=1, s=-1),
    "_m_s2": UnitDefinition("m/s2", m=1, s=-2),
    "_rad": UnitDefinition("rad", rad=1),
    "_rad_s": UnitDefinition("rad/s", rad=1, s=-1),
    "_rad_s2": UnitDefinition("rad/s2", rad=1, s=-2),
    "_rad_sec": UnitDefinition("rad.s", rad=1, s=1),  # an angle integrated over time (LQR)
    "_s": UnitDefinition("s", s=1),
    "_1_s": UnitDefinition("1/s", s=-1),
    "_1_s2": UnitDefinition("1/s2", s=-2),
    "_Pa": UnitDefinition("Pa", kg=1, m=-1, s=-2),
    "_N": UnitDefinition("N", kg=1, m=1, s=-2),
    "_N_m": UnitDefinition("N/m", kg=1, s=-2),          # force per unit width
    "_N_m_m": UnitDefinition("N.m/m", kg=1, m=1, s=-2),  # moment per unit width
    "_K": UnitDefinition("K", K=1),
    "_kg": UnitDefinition("kg", kg=1),
    "_kg_m": UnitDefinition("kg/m", kg=1, m=-1),
    "_kg_m3": UnitDefinition("kg/m3", kg=1, m=-3),
    "_kg_s": UnitDefinition("kg/s", kg=1, s=-1),
    "_J_kg": UnitDefinition("J/kg", m=2, s=-2),
}

_BY_LENGTH = sorted(SUFFIX_UNITS.items(), key=lambda kv: -len(kv[0]))


def unit_for_name(name: str) -> UnitDefinition | None:
    """The unit named by the suffix of ``name``, or None for a dimensionless name.

    >>> unit_for_name("pitch_rate_rad_s").name
    'rad/s'
    >>> unit_for_name("mach") is None
    True
    """
    for suffix, unit in _BY_LENGTH:
        if name.endswith(suffix) and len(name) > len(suffix):
            return unit
    return None
