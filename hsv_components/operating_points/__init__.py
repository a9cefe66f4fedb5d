"""The operating points of the truth model: trim, linearization, envelope and engine limits.

* :mod:`~hsv_components.operating_points.trim` -- the trim solve;
* :mod:`~hsv_components.operating_points.linearize` -- the linearization at a trim;
* :mod:`~hsv_components.operating_points.envelope` -- the trimmable envelope and its map;
* :mod:`~hsv_components.operating_points.engine_limits` -- the thermal-choking limit fit;
* :mod:`~hsv_components.operating_points.calibration` -- the calibration of the uncertain
  parameters to the thesis trims.

Layer: above :mod:`hsv_components.physics`.
"""
