"""The control design model (CDM, thesis Section 2.3): the model, its fit and its validation.

* :mod:`~hsv_components.design_model.cdm` -- the curve-fitted model and its trim;
* :mod:`~hsv_components.design_model.cdm_fit` -- its fit to the truth model and the Table 2.4
  validation.

Layer: above :mod:`hsv_components.operating_points` (the fit samples truth-model trims).
"""
