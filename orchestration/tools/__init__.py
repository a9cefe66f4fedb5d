"""Command-line tools that refit the library's shipped data (``hsv_components/data``).

The fits themselves are library functions; these modules are their command-line faces (argument
parsing, printing, writing the shipped files), run by ``hsv-cosim calibrate``, ``hsv-cosim
cdm-fit`` and ``hsv-cosim cdm-validate``, or as ``python -m orchestration.tools.NAME``:

* :mod:`~orchestration.tools.calibrate` -- the truth-model calibration
  (:func:`hsv_components.operating_points.calibration.calibrate`);
* :mod:`~orchestration.tools.cdm_fit` -- the CDM fit and its Table 2.4 validation
  (:mod:`hsv_components.design_model.cdm_fit`);
* :mod:`~orchestration.tools.choking_limit` -- the thermal-choking boundary fit
  (:func:`hsv_components.operating_points.engine_limits.fit_choking_limit`).
"""
