"""The trimmable envelope of the truth model, measured (issue 10, item 4).

The flight envelope of the thesis (Table 2.2: M 8--12, 85,000--135,000 ft, alpha -5..10 deg)
is larger than the set of conditions where the vehicle can be *trimmed* in level flight with
the inputs of Table 2.1 (delta_e +-15 deg, phi 0.1..1.1).  This module measures that set:

* :func:`trim_envelope` -- a grid over M x h (default M 8--12 in steps of 0.25, 85,000--135,000 ft
  in steps of 2,500 ft), level flight.  At each point: the trim (alpha, delta_e, phi) or the
  limit that prevents it (:func:`binding_limit`), the choking margin 1 - Tt3/Tt* at the trim and
  at full throttle (phi = 1.1 with the trim alpha and delta_e), and the phi at which that
  combustor would choke.  Neighbouring trims are the solver's starting points.
* Per Mach (:class:`MachLimits`, refined by a safeguarded secant/bisection on altitude, not
  the grid resolution): the lowest and the highest trimmable altitude, and the **ceiling** at
  each phi margin m (:data:`PHI_MARGINS`): the highest altitude where

      phi_trim(h) <= phi_available(h) - m,
      phi_available(h) = min(1.1, phi at thermal choking with the trim alpha and delta_e),

  i.e. where the vehicle still holds its Mach at full throttle with a thrust reserve of m in phi.
  phi_available is the Table 2.1 limit 1.1 wherever full throttle does not choke the combustor
  (on this model from about M 8.5 up, see ``docs/truth_model.md``, "The trimmable envelope");
  below, thermal choking caps the throttle before 1.1 (at M 8 it chokes near phi 0.98 at the
  highest trims) and the ceiling counts the reserve to it.  At m = 0 the ceiling is the highest
  trimmable altitude.
* The table ``hsv_components/data/envelope.json`` (:func:`write_envelope`, ``hsv-cosim envelope
  --write``), read by :func:`load_envelope`, and :class:`CeilingTable`, a pure-Python
  piecewise-linear altitude(M) cheap enough for every controller step (:func:`ceiling_table`).
* :func:`highest_trimmable_altitude_m` and :func:`explain_untrimmable` (the one-line reason a
  condition cannot be trimmed, used by ``hsv-cosim validate`` for a scenario's start).

Measured on the calibrated model: nothing trims above 112,831 ft (M 12) at any Mach; phi binds
from M 8.5 up, thermal choking below (``docs/truth_model.md`` has the table).
"""
from .points import (ALTITUDE_TOLERANCE_M, EnvelopePoint, Ceiling, GRID_ALTITUDES_FT, GRID_MACHS,
                     MachLimits, PHI_MARGINS, binding_limit, evaluate_point)
from .map import (CeilingTable, ENVELOPE_FILE, EnvelopeMap, ceiling_altitude_m, ceiling_table,
                  envelope_path, explain_untrimmable, highest_trimmable_altitude_m, load_envelope,
                  mach_limits, parameters_digest, trim_envelope, write_envelope, ceiling_lookup)

__all__ = [
    "ALTITUDE_TOLERANCE_M",
    "CeilingTable",
    "ENVELOPE_FILE",
    "EnvelopeMap",
    "EnvelopePoint",
    "Ceiling",
    "GRID_ALTITUDES_FT",
    "GRID_MACHS",
    "MachLimits",
    "PHI_MARGINS",
    "binding_limit",
    "ceiling_altitude_m",
    "ceiling_table",
    "envelope_path",
    "explain_untrimmable",
    "highest_trimmable_altitude_m",
    "load_envelope",
    "mach_limits",
    "parameters_digest",
    "trim_envelope",
    "write_envelope",
    "ceiling_lookup",
    "evaluate_point",
]
