"""Closed-loop analyses: Lyapunov regions, the reference simulation, the model mismatch.

* :mod:`~hsv_components.analysis.lyapunov` -- the Lyapunov analysis of the IMC loop;
* :mod:`~hsv_components.analysis.reference` -- the reference (non-co-simulated) closed loop;
* :mod:`~hsv_components.analysis.model_mismatch` -- the CDM against the truth model along a
  trajectory.

Layer: the top one; above :mod:`hsv_components.control`.
"""
